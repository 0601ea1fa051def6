//! The scripted agent. (Interface placeholder: the agent's branch replaces this body.)

use super::AgentOutcome;
use super::session::AgentSession;

pub async fn run(_session: &mut AgentSession, _question: &str) -> AgentOutcome {
    unimplemented!("scripted agent branch")
}
