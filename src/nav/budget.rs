//! The question's clock and budgets, in platform time since the question began: the navigation
//! cutoff (motion tools refuse after it), the question's budget (only `publish` is served after it),
//! and the phrases asked about (explore stops when a new record matches one). The challenge's rules:
//! 10 minutes a question, navigation within 540 s (`[budget]`).

use crate::config::BudgetSection;
use crate::perception::vocab::class_phrases;
use crate::world::graph::normalise_label;

use super::error::NavError;

/// The question being answered: when it began, and the phrases asked about since.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Question {
    /// Platform time the question began (ns).
    start_ns: u64,
    /// Normalised phrases passed to ground, expand_vocab and verify_present.
    phrases: Vec<String>,
}

impl Question {
    /// A question beginning at `start_ns`, nothing asked yet.
    pub fn starting_at(start_ns: u64) -> Self {
        Self {
            start_ns,
            phrases: Vec::new(),
        }
    }

    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// The normalised phrases asked about so far.
    pub fn phrases(&self) -> &[String] {
        &self.phrases
    }

    /// Remember the class phrases of `phrase` (normalised, each once).
    pub fn note_phrase(&mut self, phrase: &str) {
        for part in class_phrases(phrase) {
            let p = normalise_label(&part);
            if !p.is_empty() && !self.phrases.contains(&p) {
                self.phrases.push(p);
            }
        }
    }

    /// Platform time when motion stops being served (ns).
    pub fn navigation_cutoff_ns(&self, budget: &BudgetSection) -> u64 {
        self.start_ns + (budget.navigation_cutoff_s * 1e9) as u64
    }

    /// Motion refuses at or after the navigation cutoff.
    pub fn check_navigation_cutoff(
        &self,
        now_ns: u64,
        budget: &BudgetSection,
    ) -> Result<(), NavError> {
        if now_ns >= self.navigation_cutoff_ns(budget) {
            return Err(NavError::NavigationCutoff {
                cutoff_s: budget.navigation_cutoff_s,
            });
        }
        Ok(())
    }

    /// Everything but `publish` refuses once the question's budget is spent.
    pub fn check_question_budget(
        &self,
        now_ns: u64,
        budget: &BudgetSection,
    ) -> Result<(), NavError> {
        if now_ns.saturating_sub(self.start_ns) as f64 >= budget.question_s * 1e9 {
            return Err(NavError::QuestionBudgetSpent {
                budget_s: budget.question_s,
            });
        }
        Ok(())
    }
}

/// The think time charged before a tool call (ns): the model's latency in platform time
/// (simulation); none when unset, zero, negative or not finite.
pub fn think_time_ns(budget: &BudgetSection) -> Option<u64> {
    let s = budget.think_time_s.unwrap_or(0.0);
    (s > 0.0 && s.is_finite()).then_some((s * 1e9) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cutoff_and_the_budget_count_from_the_question_start() {
        let budget = BudgetSection::default();
        let q = Question::starting_at(10_000_000_000);
        let cutoff = q.navigation_cutoff_ns(&budget);
        assert_eq!(cutoff, 10_000_000_000 + 540_000_000_000);
        assert!(q.check_navigation_cutoff(cutoff - 1, &budget).is_ok());
        assert_eq!(
            q.check_navigation_cutoff(cutoff, &budget)
                .map_err(|e| e.code()),
            Err("navigation_cutoff")
        );
        let spent = 10_000_000_000 + 600_000_000_000;
        assert!(q.check_question_budget(spent - 1, &budget).is_ok());
        assert_eq!(
            q.check_question_budget(spent, &budget)
                .map_err(|e| e.code()),
            Err("question_budget_spent")
        );
    }

    #[test]
    fn phrases_are_noted_once_each_normalised() {
        let mut q = Question::starting_at(0);
        q.note_phrase("Chairs");
        q.note_phrase("chair");
        assert_eq!(q.phrases(), ["chair".to_string()]);
    }
}
