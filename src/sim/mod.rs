//! The simulated challenge platform (`SimPlatform` in a later issue): a stand-in for the CMU VLA
//! challenge's Unity simulator and autonomy stack that imitates its sensors, frames and controller
//! (`../shared/reference/cmu-platform.md`).
//!
//! **Architecture invariant 6**: this module knows only `geometry` and `contract`. It never names the
//! server's world, motion, perception or mcp modules, and nothing outside it names it except
//! `main.rs` and `eval/`. Its controller imitates the CMU stack; the server's controller model
//! predicts it from the same published facts, and the two share no code.
//!
//! **Invariant 8**: platform time advances only when the world is stepped; renders happen on demand.
//!
//! Parts: [`scene`] (the scene model), [`scene_io`] (loading and validation), [`import`] (the
//! challenge's `object_list.txt`), [`generate`] (procedural scenes), [`palette`] and [`render`] (the
//! 360 camera), [`lidar`], [`terrain`] (terrain analysis), [`traversable`], [`controller`] (waypoint
//! converter, local planner, path follower), [`detector`] (the palette detector), [`world`] (robot, clock, sensor schedule), [`vlm`] (the
//! simulated VLM over HTTP), [`topdown`] (maps), [`builtin`] (the fixture scenes compiled in), [`cli`]
//! and [`bench`].

pub mod bench;
pub mod builtin;
pub mod cli;
pub mod colours;
pub mod controller;
pub mod detector;
pub mod drive;
pub mod generate;
pub mod import;
pub mod levels;
pub mod lidar;
pub mod palette;
pub mod platform;
pub mod raycast;
pub mod render;
pub mod ros;
pub mod scene;
pub mod scene_io;
pub mod terrain;
pub mod topdown;
pub mod traversable;
pub mod vlm;
pub mod world;
