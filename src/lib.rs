//! embodied-nav-mcp: an MCP tool server that lets a vision-language model drive a robot to follow
//! navigation instructions and find objects, under one rule: **the VLM proposes semantics; geometry
//! decides metrics.** Every tool input is a phrase or a server-minted handle, never a number.
//!
//! The design, its layout and its invariants are in `../shared/ARCHITECTURE.md`. Modules:
//!
//! - [`geometry`]: pure primitives (poses, oriented boxes, 3D IoU, camera models, metric definitions);
//! - [`contract`]: what crosses between platform and server (sensor frames, Pose2D, VLM box format);
//! - [`nav`]: the navigation core, [`nav::Navigator`]: one robot session behind the ten tools, with
//!   phrases and handles in, domain outcomes or a [`nav::NavError`] out; it knows nothing of MCP;
//! - [`mcp`]: the face: the MCP tool server over the navigator (dispatch, arguments, results);
//! - [`perception`], [`motion`], [`world`]: the ground pipeline and the perception process, the
//!   controller models and the drive / explore / orbit executors, what the server believes;
//! - [`sim`]: the simulated challenge platform (scenes, renderer, lidar, terrain, controller, sim VLM).
//!   Architecture invariant 6: nothing outside `sim/` uses it except `main.rs` and `eval/`.

pub mod config;
pub mod contract;
pub mod eval;
pub mod geometry;
pub mod handle;
pub mod mcp;
pub mod motion;
pub mod nav;
pub mod perception;
pub mod platform;
pub mod sim;
pub mod world;
