//! Agents: real MCP clients of `embodied-nav-mcp serve`, launched as a subprocess, so the
//! instrument exercises exactly what a user's agent does. [`plan`] is what the scripted agent's
//! parser makes of a question.

pub mod llm;
pub mod parse;
pub mod plan;
pub mod scripted;
pub mod session;

use crate::eval::episode::{Answer, Ending};
use plan::Plan;
use session::AgentSession;

/// Which agent answers.
#[derive(Debug, Clone, PartialEq)]
pub enum AgentKind {
    /// The grammar agent ([`scripted`]).
    Scripted,
    /// A language model over its HTTP API ([`llm`]).
    Llm(llm::LlmParams),
}

/// What an agent did with a question.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentOutcome {
    pub answer: Answer,
    pub ending: Ending,
    /// The scripted agent's parse of the question.
    pub plan: Option<Plan>,
}

/// Run `agent` on `question` through `session` until it ends or the budget does.
pub async fn run_agent(
    agent: &AgentKind,
    session: &mut AgentSession,
    question: &str,
) -> AgentOutcome {
    match agent {
        AgentKind::Scripted => scripted::run(session, question).await,
        AgentKind::Llm(params) => llm::run(session, question, params).await,
    }
}
