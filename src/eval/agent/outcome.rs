//! What an agent hands back at the end of an episode.

use super::plan::Plan;
use crate::eval::episode::{Answer, Ending};

/// What an agent did with a question.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentOutcome {
    pub answer: Answer,
    pub ending: Ending,
    /// The scripted agent's parse of the question.
    pub plan: Option<Plan>,
}
