//! Numerical: exact match of the published count with the truth (the challenge scores 0 or 1).

use super::types::NumericalScore;

/// Exact when a count was published and it equals `truth`; no count is never exact.
pub fn score(truth: u32, answer: Option<i64>) -> NumericalScore {
    NumericalScore {
        answer,
        truth,
        exact: answer == Some(i64::from(truth)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_exact_count_scores() {
        assert!(score(3, Some(3)).exact);
        assert!(!score(3, Some(4)).exact);
        assert!(!score(3, Some(2)).exact);
        assert!(!score(3, None).exact);
        assert!(score(0, Some(0)).exact);
        assert!(!score(0, Some(-1)).exact);
        let s = score(7, Some(5));
        assert_eq!((s.truth, s.answer), (7, Some(5)));
    }
}
