//! Refusals: every way a tool can decline, as an `isError` result with a stable snake_case `code`,
//! a `message` saying what happened, and a `hint` the model can act on (ARCHITECTURE invariant 3).
//! The navigation core's errors carry their code and hint (`crate::nav::NavError`); this file adds
//! the refusals of the face itself (bad arguments, tools not built) and the `isError` shape.

use rmcp::model::{CallToolResult, ContentBlock};
use schemars::JsonSchema;
use serde::Serialize;

use crate::handle::HandleError;
use crate::nav::NavError;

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

impl From<NavError> for Refusal {
    fn from(e: NavError) -> Self {
        Refusal::new(e.code(), e.to_string(), e.hint())
    }
}

impl From<HandleError> for Refusal {
    fn from(e: HandleError) -> Self {
        Refusal::from(NavError::from(e))
    }
}
