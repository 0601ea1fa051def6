//! Scoring, pure: a question's truth, the scene's boxes and what the episode did in, a score out.
//! Every metric is one of ARCHITECTURE.md's definitions from `geometry/` (footprint distance, the
//! passage, the keep-outs, 3D IoU); the thresholds are [`ScoreParams`] (`[score]` in the config),
//! because the paper notes that both the tolerance and the matching rule move the result.

use serde::{Deserialize, Serialize};

/// `[score]`: how episodes are scored (read by `eval`; `serve` ignores it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ScoreParams {
    /// Points an instruction-following question is worth. 6: the challenge's.
    pub instruction_points: f64,
    /// A destination or "pass near" is met when the trajectory's footprint distance to the object
    /// comes within this (m). 1.25: the paper's tolerance.
    pub tolerance_m: f64,
    /// Share of a constraint's worth kept when it is met out of order. 0.5: the challenge's.
    pub out_of_order_share: f64,
    /// How "pass between" is met: `crossing` (the trajectory crosses the passage segment, the
    /// design's definition) or `tolerance` (comes within `tolerance_m` of the passage's middle).
    pub between_rule: BetweenRule,
    /// nDTW's distance threshold (m). 3.0: the paper's.
    pub ndtw_threshold_m: f64,
    /// Both paths are resampled to this spacing (m) before DTW, so the score does not depend on
    /// how often odometry was logged. 0.25: ours.
    pub ndtw_spacing_m: f64,
    /// An object-reference answer is a hit at 3D IoU at or above this. 0.1: the paper's.
    pub iou_hit: f64,
}

/// How "pass between" is judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BetweenRule {
    Crossing,
    Tolerance,
}

impl Default for ScoreParams {
    fn default() -> Self {
        Self {
            instruction_points: 6.0,
            tolerance_m: 1.25,
            out_of_order_share: 0.5,
            between_rule: BetweenRule::Crossing,
            ndtw_threshold_m: 3.0,
            ndtw_spacing_m: 0.25,
            iou_hit: 0.1,
        }
    }
}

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

pub mod instruction;
pub mod ndtw;
pub mod numerical;
pub mod reference;

use crate::config::GeometrySection;
use crate::eval::corpus::{Question, Truth};
use crate::eval::episode::Answer;
use crate::sim::scene::Scene;

/// Score one episode of `question` on `scene`: the answer it published and the trajectory driven.
pub fn score_question(
    question: &Question,
    scene: &Scene,
    answer: &Answer,
    trajectory: &[Sample],
    params: &ScoreParams,
    geometry: &GeometrySection,
) -> Score {
    match &question.truth {
        Truth::InstructionFollowing {
            constraints,
            reference_path,
        } => Score::InstructionFollowing(instruction::score(
            constraints,
            reference_path,
            scene,
            trajectory,
            params,
            geometry,
        )),
        Truth::ObjectReference { target } => {
            Score::ObjectReference(reference::score(*target, scene, answer.marker, params))
        }
        Truth::Numerical { count, .. } => Score::Numerical(numerical::score(*count, answer.count)),
    }
}

/// Hand-made scenes and trajectories for the scoring tests.
#[cfg(test)]
pub(crate) mod testing {
    use super::Sample;
    use crate::sim::scene::{Rgb, Scene, SceneObject, Spawn};

    /// A 1 x 1 x 1 m box standing on the floor at (x, y), axis-aligned.
    pub fn unit_object(id: u32, x: f64, y: f64) -> SceneObject {
        object(id, [x, y, 0.5], [1.0, 1.0, 1.0], 0.0)
    }

    pub fn object(id: u32, centre: [f64; 3], size: [f64; 3], heading_rad: f64) -> SceneObject {
        SceneObject {
            id,
            label: format!("thing {id}"),
            centre,
            size,
            heading_rad,
            colour: Rgb(128, 128, 128),
            colour_name: None,
            attributes: Default::default(),
        }
    }

    pub fn scene(objects: Vec<SceneObject>) -> Scene {
        Scene {
            name: "score_test".into(),
            description: None,
            spawn: Spawn::default(),
            objects,
            structures: Vec::new(),
            traversable: None,
        }
    }

    /// Samples from (x, y, t_s) triples.
    pub fn path(points: &[(f64, f64, f64)]) -> Vec<Sample> {
        points
            .iter()
            .map(|&(x, y, t_s)| Sample { t_s, x, y })
            .collect()
    }
}
