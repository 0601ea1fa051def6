//! The face of the server: an MCP tool server over stdio (rmcp) with the ten handle-typed tools,
//! refusals as `isError` results, resources (`nav://question`, `nav://graph`, `nav://panorama`) and
//! the `challenge` prompt. Only this module derives `JsonSchema` for tool arguments and results.
//!
//! [`server::NavServer`] parses arguments inside the handler (so a bad argument is a result the model
//! can correct), then calls the [`session::Session`], which does the work.

pub mod args;
pub mod refusal;
pub mod results;
pub mod server;
pub mod session;
pub mod tools;
pub mod trace;
