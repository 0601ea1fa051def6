//! Object reference: 3D IoU of the published box with the target's.
//! (Interface placeholder: the scoring branch replaces this body.)

use super::{ReferenceScore, ScoreParams};
use crate::eval::episode::AnswerBox;
use crate::sim::scene::Scene;

pub fn score(
    _target: u32,
    _scene: &Scene,
    _published: Option<AnswerBox>,
    _params: &ScoreParams,
) -> ReferenceScore {
    unimplemented!("scoring branch")
}
