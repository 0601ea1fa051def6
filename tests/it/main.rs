//! The integration tests, one binary with each suite a module (issue #14: as twenty binaries, each
//! linking the whole crate with debug info, they made the test build most of CI's time).
//!
//! A suite's tests are named `SUITE::TEST`: `cargo test --test it perception::` runs one suite,
//! `cargo test --test it perception::the_graph` one test. A new suite is a file here and a `mod`
//! line below, never a file directly under `tests/` (that would be a binary of its own; `.ci/run`
//! refuses one). Shared helpers: `common` (launching the real binary over MCP stdio) and `support`.

mod common;
mod support;

mod controller;
mod corpus;
mod eval_llm;
mod eval_parse;
mod eval_runner;
mod eval_scripted;
mod import;
mod imports;
mod invariants;
mod label_matcher;
mod lift_accuracy;
mod mcp_cancel;
mod mcp_flow;
mod mcp_python;
mod mcp_refusals;
mod mcp_replay;
mod motion_drive;
mod motion_tools;
mod netns;
mod onnx_detector;
mod perception;
mod prediction;
mod questions;
mod real_layouts;
mod recording;
mod render;
mod ros2;
mod ros2_isolation;
mod ros2_rclpy;
mod scenes;
mod schemas;
mod sim_vlm;
mod vlm_client;
mod world;
