//! Refusals: every way a tool can decline, as an `isError` result with a stable snake_case `code`,
//! a `message` saying what happened, and a `hint` the model can act on (ARCHITECTURE invariant 3).

use rmcp::model::{CallToolResult, ContentBlock};
use schemars::JsonSchema;
use serde::Serialize;

use crate::handle::HandleError;

/// A tool's refusal.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Refusal {
    pub code: &'static str,
    pub message: String,
    pub hint: String,
}

impl Refusal {
    pub fn new(code: &'static str, message: impl Into<String>, hint: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
            hint: hint.into(),
        }
    }

    /// A tool that a later part of the project builds.
    pub fn not_built(tool: &str, instead: &str) -> Self {
        Refusal::new(
            "not_built",
            format!("{tool} is not available in this build of the server"),
            instead.to_string(),
        )
    }

    /// The `isError` result: structured content plus a text copy.
    pub fn into_result(self) -> CallToolResult {
        let text = format!("[{}] {} Hint: {}", self.code, self.message, self.hint);
        let mut r = CallToolResult::error(vec![ContentBlock::text(text)]);
        r.structured_content = serde_json::to_value(&self).ok();
        r
    }
}

impl From<HandleError> for Refusal {
    fn from(e: HandleError) -> Self {
        let hint = match &e {
            HandleError::Malformed(_) => {
                "Use a handle exactly as a result gave it (obj_N or psg_N); call ground with a phrase to get object handles."
            }
            HandleError::Unknown(_) => {
                "Only handles this server returned are valid; call ground to find the object and use the handle it returns."
            }
            HandleError::Stale(_) => {
                "That handle belonged to an earlier question; call ground again to get a current handle."
            }
            HandleError::WrongKind { want_kind, .. } if *want_kind == "object" => {
                "This argument takes an object handle (obj_N) from ground, nearest or farthest."
            }
            HandleError::WrongKind { .. } => {
                "This argument takes a passage handle (psg_N) from between."
            }
        };
        Refusal::new(e.code(), e.to_string(), hint)
    }
}
