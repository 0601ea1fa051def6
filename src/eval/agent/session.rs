//! The agent's side of one episode: the served child and every call made through it, recorded for
//! the episode file. Both agents call tools only through [`AgentSession::call`], so the record is
//! complete and the agent-side arms (`no_tools`) are enforced in one place.

use rmcp::model::CallToolResult;
use serde_json::Value;

use crate::eval::client::SpawnedServer;
use crate::eval::episode::CallRecord;

/// Agent-side arm options (ARCHITECTURE "Ablation arms": options of the agent, not the server).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AgentOptions {
    /// `no_tools`: free-text navigation and answer, no explore / expand_vocab / verify_present.
    pub no_tools: bool,
    /// `model_metric`: the object-reference answer is a fixed-size cube where the model put the
    /// object (the handle's bearing at the model's own distance), not the graph's box.
    pub model_metric: bool,
}

/// The tools `no_tools` takes away.
pub const SEARCH_TOOLS: [&str; 3] = ["explore", "expand_vocab", "verify_present"];

/// One episode's MCP session.
pub struct AgentSession {
    pub server: SpawnedServer,
    pub calls: Vec<CallRecord>,
    pub options: AgentOptions,
}

impl AgentSession {
    pub fn new(server: SpawnedServer, options: AgentOptions) -> Self {
        Self {
            server,
            calls: Vec::new(),
            options,
        }
    }

    /// Whether the arm lets the agent use `tool`.
    pub fn allows(&self, tool: &str) -> bool {
        !(self.options.no_tools && SEARCH_TOOLS.contains(&tool))
    }

    /// Call a tool and record it. A tool the arm forbids is not sent: the call is recorded as
    /// refused with `arm_forbids` and a refusal-shaped result is returned.
    pub async fn call(&mut self, tool: &str, arguments: Value) -> anyhow::Result<CallToolResult> {
        if !self.allows(tool) {
            self.calls.push(CallRecord {
                tool: tool.to_string(),
                arguments,
                refused: Some("arm_forbids".into()),
            });
            return Ok(crate::mcp::refusal::Refusal::new(
                "arm_forbids",
                format!("{tool} is not available to this agent (arm no_tools)"),
                "answer with ground, the comparatives, drive_to and publish",
            )
            .into_result());
        }
        let result = self.server.call(tool, arguments.clone()).await;
        let refused = match &result {
            Ok(r) if r.is_error == Some(true) => Some(refusal_code(r)),
            Ok(_) => None,
            Err(_) => Some("transport".to_string()),
        };
        self.calls.push(CallRecord {
            tool: tool.to_string(),
            arguments,
            refused,
        });
        result
    }
}

/// A refusal's stable code (`unknown` when the result carries none).
pub fn refusal_code(r: &CallToolResult) -> String {
    r.structured_content
        .as_ref()
        .and_then(|v| v.get("code"))
        .and_then(Value::as_str)
        .unwrap_or("unknown")
        .to_string()
}
