//! What one episode did, as the runner keeps it (`episodes/<id>.json` under `--out`): the question,
//! the arm, every tool call and its result's code, the answer published, the trajectory driven (from
//! the server's trace), where each drive_to aimed and where the robot settled, and how it ended.
//! Scoring reads only this and the corpus, so a finished run can be re-scored without re-running.

use serde::{Deserialize, Serialize};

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

/// A box as published (the Marker's pose and scale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnswerBox {
    pub centre: [f64; 3],
    pub size: [f64; 3],
    pub yaw_deg: f64,
}

/// What the episode answered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Answer {
    /// Object reference: the box published (or, for the `model_metric` arm, the agent's own cube).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub marker: Option<AnswerBox>,
    /// Numerical: the count published.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count: Option<i64>,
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
    pub ending: Ending,
    pub score: Score,
}
