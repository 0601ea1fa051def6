//! Agents: real MCP clients of `embodied-nav-mcp serve`, launched as a subprocess, so the
//! instrument exercises exactly what a user's agent does. [`plan`] is what the scripted agent's
//! parser makes of a question.

pub mod plan;
pub mod session;
