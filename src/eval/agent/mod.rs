//! Agents: real MCP clients of `embodied-nav-mcp serve`, launched as a subprocess, so the
//! instrument exercises exactly what a user's agent does. [`plan`] is what the scripted agent's
//! parser makes of a question.

pub mod llm;
mod outcome;
pub mod parse;
pub mod plan;
pub mod scripted;
pub mod session;

pub use outcome::AgentOutcome;
use session::AgentSession;

/// Which agent answers.
#[derive(Debug, Clone, PartialEq)]
pub enum AgentKind {
    /// The grammar agent ([`scripted`]).
    Scripted,
    /// A language model over its HTTP API ([`llm`]).
    Llm(llm::LlmParams),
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
