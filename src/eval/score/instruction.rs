//! Instruction following: the challenge score over constraints, nDTW and the length ratio.
//! (Interface placeholder: the scoring branch replaces this body.)

use super::{InstructionScore, Sample, ScoreParams};
use crate::config::GeometrySection;
use crate::eval::corpus::Constraint;
use crate::sim::scene::Scene;

pub fn score(
    _constraints: &[Constraint],
    _reference_path: &[[f64; 2]],
    _scene: &Scene,
    _trajectory: &[Sample],
    _params: &ScoreParams,
    _geometry: &GeometrySection,
) -> InstructionScore {
    unimplemented!("scoring branch")
}
