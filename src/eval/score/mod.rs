//! Scoring, pure: a question's truth, the scene's boxes and what the episode did in, a score out.
//! Every metric is one of ARCHITECTURE.md's definitions from `geometry/` (footprint distance, the
//! passage, the keep-outs, 3D IoU); the thresholds are [`ScoreParams`] (`[score]` in the config),
//! because the paper notes that both the tolerance and the matching rule move the result.

mod types;

pub use types::*;

pub mod instruction;
pub mod ndtw;
pub mod numerical;
pub mod reference;

use crate::config::GeometrySection;
use crate::eval::corpus::{Question, Truth};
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
