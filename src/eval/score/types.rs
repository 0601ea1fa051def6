//! The types scoring reads and writes: what an episode answered, its trajectory, and the scores.

use serde::{Deserialize, Serialize};

pub use crate::config::{BetweenRule, ScoreParams};

/// A trajectory sample: platform time since the question began (s) and the sensor's position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub t_s: f64,
    pub x: f64,
    pub y: f64,
}

/// How one constraint fared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Met {
    /// Met after the constraints before it: full worth.
    InOrder,
    /// Met, but not after the ones before it: `out_of_order_share` of its worth.
    OutOfOrder,
    /// Never met.
    Missed,
    /// A keep-out the trajectory stayed out of.
    Avoided,
    /// A keep-out the trajectory entered: one constraint's worth subtracted.
    Entered,
}

/// One constraint's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintOutcome {
    /// The constraint's `type` in the corpus (`go_near`, `pass_between`, ...).
    pub constraint: String,
    pub met: Met,
    /// Points this constraint added (negative for an entered keep-out).
    pub points: f64,
    /// When it was first met or entered (s), if ever.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_s: Option<f64>,
    /// Destinations, "pass near" and "avoid near": the closest the trajectory came to the
    /// object's footprint (m). "Stop at": the resting distance. "Between" (pass and avoid): the
    /// closest to the passage segment (under the tolerance rule, to its midpoint).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub closest_m: Option<f64>,
}

/// An instruction-following episode's score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InstructionScore {
    /// The challenge score, 0 to `instruction_points`, floored at 0.
    pub points: f64,
    pub max_points: f64,
    pub constraints: Vec<ConstraintOutcome>,
    /// Normalised dynamic time warping against the reference path, 0 to 1.
    pub ndtw: f64,
    /// Driven length / reference length.
    pub length_ratio: f64,
    pub driven_m: f64,
    pub reference_m: f64,
}

/// An object-reference episode's score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceScore {
    /// Whether a box was published at all.
    pub answered: bool,
    /// 3D IoU of the published box with the target's (0 when none was published).
    pub iou: f64,
    /// IoU at or above `iou_hit`.
    pub hit: bool,
    /// Distance between the published box's centre and the target's (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centre_distance_m: Option<f64>,
    /// The scene object the published box overlaps most, when any (explains a miss: the wrong
    /// chair, or nothing).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overlaps_object: Option<u32>,
}

/// A numerical episode's score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NumericalScore {
    pub answer: Option<i64>,
    pub truth: u32,
    pub exact: bool,
}

/// A scored episode, by kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Score {
    InstructionFollowing(InstructionScore),
    ObjectReference(ReferenceScore),
    Numerical(NumericalScore),
}

impl Score {
    /// The headline figure as a fraction of the question's worth: points / max, IoU hit, exact.
    pub fn fraction(&self) -> f64 {
        match self {
            Score::InstructionFollowing(s) if s.max_points > 0.0 => s.points / s.max_points,
            Score::InstructionFollowing(_) => 0.0,
            Score::ObjectReference(s) => f64::from(u8::from(s.hit)),
            Score::Numerical(s) => f64::from(u8::from(s.exact)),
        }
    }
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
