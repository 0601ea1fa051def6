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
    /// Print each call and its result's text to stdout as it happens (`demo`).
    pub echo: bool,
}

impl AgentSession {
    pub fn new(server: SpawnedServer, options: AgentOptions) -> Self {
        Self {
            server,
            calls: Vec::new(),
            options,
            echo: false,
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
            // The refusal's shape on the wire (code, message, hint), as the server would send it.
            let (code, message, hint) = (
                "arm_forbids",
                format!("{tool} is not available to this agent (arm no_tools)"),
                "answer with ground, the comparatives, drive_to and publish",
            );
            let mut r = CallToolResult::error(vec![rmcp::model::ContentBlock::text(format!(
                "[{code}] {message} Hint: {hint}"
            ))]);
            r.structured_content =
                Some(serde_json::json!({ "code": code, "message": message, "hint": hint }));
            return Ok(r);
        }
        let result = self.server.call(tool, arguments.clone()).await;
        if self.echo {
            echo(tool, &arguments, &result);
        }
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

/// A call and its result as the model sees them: the arguments, then the text blocks.
fn echo(tool: &str, arguments: &Value, result: &anyhow::Result<CallToolResult>) {
    println!("\n>>> {tool} {arguments}");
    match result {
        Ok(r) => {
            let status = if r.is_error == Some(true) {
                "isError"
            } else {
                "ok"
            };
            println!("<<< {status}: {}", crate::eval::client::result_text(r));
            let images = crate::eval::client::image_count(r);
            if images > 0 {
                println!("    (+ {images} image of the camera face)");
            }
        }
        Err(e) => println!("<<< transport error: {e}"),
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
