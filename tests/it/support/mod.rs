//! Helpers shared by the in-process suites (the MCP suites' helpers are in `common`).

pub mod tour;
