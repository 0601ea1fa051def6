//! Evaluation: driving the server as an agent would and scoring what happened. The corpus of
//! questions with their truth ([`corpus`]), scoring ([`score`]), the agents ([`agent`]), what an
//! episode keeps ([`episode`]), and the MCP client that launches `serve` as a subprocess
//! ([`client`]). `eval/` may name the simulator (ARCHITECTURE invariant 6) to score against ground
//! truth.

pub mod agent;
pub mod arms;
pub mod bench;
pub mod cli;
pub mod client;
pub mod corpus;
pub mod demo;
pub mod episode;
pub mod motion_bench;
pub mod perception_bench;
pub mod plot;
pub mod report;
pub mod runner;
pub mod score;
pub mod stats;
pub mod wiring;
