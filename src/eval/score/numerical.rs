//! Numerical: exact match.
//! (Interface placeholder: the scoring branch replaces this body.)

use super::NumericalScore;

pub fn score(_truth: u32, _answer: Option<i64>) -> NumericalScore {
    unimplemented!("scoring branch")
}
