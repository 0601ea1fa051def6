//! The simulated robot's controller: an imitation of the challenge's waypoint converter, local
//! planner and path follower (cmu-platform.md section 2).

use crate::contract::{Pose2D, TerrainMap};
use crate::geometry::{Pose, Vec2};

/// Velocity command from the path follower (`/cmd_vel`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    pub speed_mps: f64,
    pub yaw_rate_rps: f64,
}

/// The whole chain from Pose2D to velocity command.
#[derive(Debug, Clone, Default)]
pub struct Controller {}

impl Controller {
    pub fn new(_traversable: Vec<Vec2>) -> Self {
        Controller {}
    }
    /// A Pose2D arrives on `/way_point_with_heading`.
    pub fn send_waypoint(&mut self, _waypoint: Pose2D, _pose: &Pose, _now_ns: u64) {}
    /// A new `/terrain_map` arrives: the local planner re-plans.
    pub fn on_terrain(&mut self, _terrain: &TerrainMap, _pose: &Pose, _now_ns: u64) {}
    /// Advance the converter (5 Hz) and follower (100 Hz) to `now_ns`; returns the command to hold.
    pub fn tick(&mut self, _pose: &Pose, _now_ns: u64) -> Command {
        Command::default()
    }
}
