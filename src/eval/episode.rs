//! What one episode did, as the runner keeps it (`episodes/<id>.json` under `--out`): the question,
//! the arm, every tool call and its result's code, the answer published, the trajectory driven (from
//! the server's trace), where each drive_to aimed and where the robot settled, and how it ended.
//! Scoring reads only this and the corpus, so a finished run can be re-scored without re-running.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::contract::ModelFile;

pub use super::score::{Answer, AnswerBox};
use super::score::{Sample, Score};

/// One tool call as the agent made it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CallRecord {
    pub tool: String,
    pub arguments: serde_json::Value,
    /// `None` when the call succeeded; else the refusal's stable code (`budget_exhausted`, ...), or
    /// `transport` when the call itself failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
}

/// Where a drive_to aimed (the controller model's predicted rest) and where the robot settled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Settle {
    pub predicted: [f64; 2],
    pub settled: [f64; 2],
    /// Distance between the two (m).
    pub gap_m: f64,
}

/// How the episode ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "by", rename_all = "snake_case")]
pub enum Ending {
    /// The agent finished (after `publish` for object reference and numerical).
    Agent,
    /// The question's budget ran out (the server refused further calls).
    Budget,
    /// The agent could not make sense of the question; nothing was sent.
    Unparsed { error: String },
    /// The agent gave up: a referring expression never resolved, or a call failed.
    GaveUp { reason: String },
}

/// The label matcher the server ran (its trace's `matcher` event): part of the instrument, since
/// two matchers place phrases on different classes and so run different episodes.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct MatcherRecord {
    /// "minilm", "lexical", ...
    pub name: String,
    /// The model file a learned matcher runs, by name and SHA-256; `None` for a rule-based one.
    pub model: Option<ModelFile>,
}

impl std::fmt::Display for MatcherRecord {
    /// `minilm (minilm-l6-v2-int8.onnx, sha256 1a2b3c4d5e6f)`, or the bare name.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.model {
            Some(m) => write!(
                f,
                "{} ({}, sha256 {})",
                self.name,
                m.file,
                m.sha256.get(..12).unwrap_or(&m.sha256)
            ),
            None => write!(f, "{}", self.name),
        }
    }
}

/// One episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    pub question: String,
    pub scene: String,
    pub arm: String,
    pub repeat: u32,
    /// The seed the server ran with (the simulator's noise and the simulated VLM).
    pub seed: u64,
    pub calls: Vec<CallRecord>,
    pub answer: Answer,
    pub trajectory: Vec<Sample>,
    pub waypoints: Vec<[f64; 2]>,
    pub settles: Vec<Settle>,
    /// Platform time the episode used (s).
    pub platform_s: f64,
    /// The label matcher the server ran; `None` in records made before the trace named it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matcher: Option<MatcherRecord>,
    pub ending: Ending,
    pub score: Score,
}

/// Write `bytes` to `path` whole: a temporary file beside it, then a rename, so an interrupted
/// write never leaves a file that looks finished.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}
