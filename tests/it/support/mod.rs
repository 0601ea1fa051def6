//! Helpers shared by the in-process suites (the MCP suites' helpers are in `common`).

pub mod coverage;
pub mod graph_score;
pub mod tour;
