//! The evaluation corpus: per scene, questions of the challenge's three kinds (instruction
//! following, object reference, numerical) with truth a program can check. The format is
//! `schemas/corpus.schema.json` (generated from these types) and is described in `docs/corpus.md`.
//!
//! A corpus is a folder of `*.json` files, one per scene, read in file-name order. Each names its
//! scene by a path relative to the file (a scene JSON or a challenge `object_list.txt`), or by the
//! name of a built-in scene (`builtin:flat`). Object ids in the truth are the scene's own
//! `SceneObject::id`s.

pub mod generate;
pub mod reference_path;
pub mod relations;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The three kinds of challenge question (cmu-platform.md section 3.2).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum QuestionKind {
    /// A series of waypoints, scored on the trajectory followed (0 to 6 points).
    InstructionFollowing,
    /// One object's box on `/selected_object_marker`, scored by 3D IoU with the truth.
    ObjectReference,
    /// One integer on `/numerical_response`, scored by exact match.
    Numerical,
}

impl QuestionKind {
    pub const ALL: [QuestionKind; 3] = [
        QuestionKind::InstructionFollowing,
        QuestionKind::ObjectReference,
        QuestionKind::Numerical,
    ];

    pub fn name(self) -> &'static str {
        match self {
            QuestionKind::InstructionFollowing => "instruction_following",
            QuestionKind::ObjectReference => "object_reference",
            QuestionKind::Numerical => "numerical",
        }
    }
}

/// One constraint of an instruction-following question, in the order the instruction gives them.
/// Object ids are the scene's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Constraint {
    /// "Go to the X": the trajectory comes within the tolerance of X's footprint.
    GoTo { object: u32 },
    /// "Go near the X": as `go_to` (the challenge scores both as a destination reached).
    GoNear { object: u32 },
    /// "Stop at the X": where the robot comes to rest at the end is within the tolerance of X.
    StopAt { object: u32 },
    /// "Take the path between A and B": the trajectory crosses the passage between them.
    PassBetween { a: u32, b: u32 },
    /// "Take the path near X": the trajectory comes within the tolerance of X on the way.
    PassNear { object: u32 },
    /// "Avoid the path between A and B": the trajectory never enters the passage's corridor.
    AvoidBetween { a: u32, b: u32 },
    /// "Avoid the X" / "avoid the path near X": the trajectory never enters X's grown footprint.
    AvoidNear { object: u32 },
}

impl Constraint {
    /// Whether this is a keep-out (scored by a deduction when entered, not by points when met).
    pub fn is_keep_out(&self) -> bool {
        matches!(
            self,
            Constraint::AvoidBetween { .. } | Constraint::AvoidNear { .. }
        )
    }

    /// The object ids it names.
    pub fn objects(&self) -> Vec<u32> {
        match *self {
            Constraint::GoTo { object }
            | Constraint::GoNear { object }
            | Constraint::StopAt { object }
            | Constraint::PassNear { object }
            | Constraint::AvoidNear { object } => vec![object],
            Constraint::PassBetween { a, b } | Constraint::AvoidBetween { a, b } => vec![a, b],
        }
    }
}

/// What a question's answer must be.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Truth {
    InstructionFollowing {
        /// In the instruction's order.
        constraints: Vec<Constraint>,
        /// A path a person would drive (x, y in `map`, metres): for generated questions, a
        /// shortest path on the traversable grid through the constraints, outside the keep-outs,
        /// ending where a person would stop. nDTW and the length ratio are measured against it.
        reference_path: Vec<[f64; 2]>,
    },
    ObjectReference {
        /// The one object the question refers to.
        target: u32,
    },
    Numerical {
        /// The right answer.
        count: u32,
        /// The objects counted (so a wrong count can be explained).
        counted: Vec<u32>,
    },
}

impl Truth {
    pub fn kind(&self) -> QuestionKind {
        match self {
            Truth::InstructionFollowing { .. } => QuestionKind::InstructionFollowing,
            Truth::ObjectReference { .. } => QuestionKind::ObjectReference,
            Truth::Numerical { .. } => QuestionKind::Numerical,
        }
    }
}

/// One question.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Question {
    /// Unique within the corpus (`<scene>-<n>`): episodes, resumption and the report key on it.
    pub id: String,
    /// The question as the challenge would publish it on `/challenge_question`.
    pub text: String,
    pub truth: Truth,
    /// Platform time the question may take (s); unset: the server's `[budget] question_s` (600,
    /// the challenge's 10 minutes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget_s: Option<f64>,
    /// How the generator made it (template, relation), for reading the report; not scored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub form: Option<String>,
}

/// One scene's questions: one file of a corpus folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CorpusScene {
    /// The scene: a path relative to this file, or `builtin:NAME` for a compiled-in scene.
    pub scene: String,
    /// Where the questions came from: `generated` (with `seed`) or `hand-written`.
    pub source: String,
    /// The generator's seed, when generated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    pub questions: Vec<Question>,
}

/// A corpus file as loaded: where it was, and what it says.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    pub file: PathBuf,
    pub corpus: CorpusScene,
}

impl LoadedScene {
    /// The scene's file, when it names one (not a built-in).
    pub fn scene_path(&self) -> Option<PathBuf> {
        if self.corpus.scene.starts_with(BUILTIN_PREFIX) {
            return None;
        }
        let dir = self.file.parent().unwrap_or(Path::new("."));
        Some(dir.join(&self.corpus.scene))
    }

    /// The built-in scene's name, when it names one.
    pub fn builtin_name(&self) -> Option<&str> {
        self.corpus.scene.strip_prefix(BUILTIN_PREFIX)
    }

    /// The scene itself.
    pub fn load_scene(&self) -> Result<crate::sim::scene::Scene, CorpusError> {
        let scene = match self.builtin_name() {
            Some(name) => crate::sim::builtin::BuiltinScene::named(name)
                .ok_or_else(|| CorpusError::Invalid {
                    file: self.file.display().to_string(),
                    message: format!("no built-in scene is called {name:?}"),
                })?
                .scene(),
            None => {
                let dir = self.file.parent().unwrap_or(Path::new("."));
                crate::sim::scene_io::load_scene(&dir.join(&self.corpus.scene))
            }
        };
        scene.map_err(|e| CorpusError::Invalid {
            file: self.file.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// `builtin:NAME` names a compiled-in scene.
pub const BUILTIN_PREFIX: &str = "builtin:";

/// Why a corpus could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}

/// Read a corpus: every `*.json` directly in `dir`, in file-name order. Question ids must be unique
/// across the corpus, and every truth must name objects the scene has.
pub fn load_corpus(dir: &Path) -> Result<Vec<LoadedScene>, CorpusError> {
    let io = |source| CorpusError::Io {
        path: dir.display().to_string(),
        source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    let mut ids = std::collections::BTreeSet::new();
    for file in files {
        let shown = file.display().to_string();
        let text = std::fs::read_to_string(&file).map_err(|source| CorpusError::Io {
            path: shown.clone(),
            source,
        })?;
        let mut de = serde_json::Deserializer::from_str(&text);
        let corpus: CorpusScene =
            serde_path_to_error::deserialize(&mut de).map_err(|e| CorpusError::Invalid {
                file: shown.clone(),
                message: e.to_string(),
            })?;
        let loaded = LoadedScene { file, corpus };
        let scene = loaded.load_scene()?;
        for q in &loaded.corpus.questions {
            if !ids.insert(q.id.clone()) {
                return Err(CorpusError::Invalid {
                    file: shown,
                    message: format!("question id {:?} is used twice in the corpus", q.id),
                });
            }
            for id in truth_objects(&q.truth) {
                if !scene.objects.iter().any(|o| o.id == id) {
                    return Err(CorpusError::Invalid {
                        file: shown,
                        message: format!(
                            "question {:?} names object {id}, which the scene lacks",
                            q.id
                        ),
                    });
                }
            }
        }
        out.push(loaded);
    }
    if out.is_empty() {
        return Err(CorpusError::Invalid {
            file: dir.display().to_string(),
            message: "no corpus files (*.json) in this folder".into(),
        });
    }
    Ok(out)
}

/// Every object id a truth names.
pub fn truth_objects(t: &Truth) -> Vec<u32> {
    match t {
        Truth::InstructionFollowing { constraints, .. } => {
            constraints.iter().flat_map(Constraint::objects).collect()
        }
        Truth::ObjectReference { target } => vec![*target],
        Truth::Numerical { counted, .. } => counted.clone(),
    }
}
