//! Evaluation: driving the server as an agent would and scoring what happened. For now the MCP
//! client that launches `serve` as a subprocess ([`client`]) and the scripted [`demo`]; scoring,
//! agents and the corpus runner come with the evaluation issues. `eval/` may name the simulator
//! (ARCHITECTURE invariant 6) to score against ground truth.

pub mod bench;
pub mod client;
pub mod demo;
pub mod motion_bench;
pub mod perception_bench;
pub mod wiring;
