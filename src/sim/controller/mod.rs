//! The simulated robot's controller: an imitation of the challenge's waypoint converter, local
//! planner and path follower (cmu-platform.md section 2), chained as on the platform:
//!
//! ```text
//! Pose2D --send_waypoint--> converter (5 Hz) --/way_point, /speed--> planner (every terrain map)
//!        --/path--> follower (100 Hz) --/cmd_vel--> Command (the world integrates it at 200 Hz)
//! ```
//!
//! The world ([`super::world`]) calls [`Controller::send_waypoint`] when a Pose2D arrives,
//! [`Controller::on_terrain`] on every `/terrain_map` (~5 Hz) and [`Controller::tick`] every 10 ms;
//! [`Controller::status`] reports what the chain is doing (for tests and `sim drive`).
//! There is no collision physics on the platform: this chain is all that keeps the robot out of
//! the furniture.
//!
//! Parts: [`converter`] (waypoint converter and the traversable-point grid), [`paths`] (the path
//! library and its correspondence grid), [`planner`] (local planner), [`follower`] (path follower).
//! Every threshold is a named field of [`ControllerParams`] with the launch file's value as default.
//!
//! ```
//! use embodied_nav_mcp::contract::{Pose2D, TerrainMap};
//! use embodied_nav_mcp::geometry::{Pose, Vec2};
//! use embodied_nav_mcp::sim::controller::Controller;
//! let floor: Vec<Vec2> = (0..100).map(|i| Vec2::new(i as f64 * 0.05, 0.0)).collect();
//! let mut c = Controller::new(floor);
//! let pose = Pose::new(0.0, 0.0, 0.75, 0.0);
//! c.send_waypoint(Pose2D { x: 3.0, y: 0.0, theta: 0.0 }, &pose, 0);
//! c.tick(&pose, 0);
//! c.on_terrain(&TerrainMap::default(), &pose, 0);
//! let cmd = c.tick(&pose, 10_000_000);
//! assert!(cmd.yaw_rate_rps.abs() < 1e-9);
//! assert!(c.status().path_found);
//! ```

pub mod converter;
pub mod follower;
pub mod paths;
pub mod planner;

use std::sync::Arc;

use crate::contract::{Pose2D, TerrainMap};
use crate::geometry::{Pose, Vec2};

pub use converter::{ConverterParams, TraversableGrid, WaypointConverter};
pub use follower::{DriveDirection, FollowerParams, PathFollower};
pub use paths::{PathLibrary, PathLibraryParams};
pub use planner::{LocalPlanner, Plan, PlannerParams};

/// Velocity command from the path follower (`/cmd_vel`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    pub speed_mps: f64,
    pub yaw_rate_rps: f64,
}

/// Every parameter of the chain; defaults are the challenge's launch values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerParams {
    pub converter: ConverterParams,
    pub planner: PlannerParams,
    pub follower: FollowerParams,
    pub paths: PathLibraryParams,
}

/// What the chain is doing, for tests and the CLI.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerStatus {
    /// The accepted request (x, y), heading ignored.
    pub waypoint: Option<Vec2>,
    /// The converter's current target (`/way_point`), map frame.
    pub target: Option<Vec2>,
    /// The converter's reached flag (latched until the next accepted waypoint).
    pub reached: bool,
    /// The converter's adjusting flag (within 5 m: the target follows the traversable area).
    pub adjusting: bool,
    /// `/speed`: 1 while navigating, 0 after arrival.
    pub speed_setpoint: f64,
    /// Requests dropped so far (farther than 5 m from the traversable area).
    pub dropped_waypoints: usize,
    /// Whether the latest request was dropped.
    pub last_waypoint_dropped: bool,
    /// Path scale of the last plan's final attempt.
    pub path_scale: f64,
    /// Path range of the last plan's final attempt, metres.
    pub path_range_m: f64,
    /// Whether the last plan found a free path.
    pub path_found: bool,
    /// Points in the last published path (1 = stop).
    pub path_points: usize,
    /// Rotation of the last chosen path group, degrees.
    pub path_rotation_deg: Option<f64>,
    /// How many plans have been made.
    pub plans: u64,
    /// Forward or reverse driving.
    pub direction: DriveDirection,
    /// The follower's speed state, m/s (negative in reverse).
    pub follower_speed_mps: f64,
}

/// The whole chain from Pose2D to velocity command.
#[derive(Debug, Clone)]
pub struct Controller {
    converter: WaypointConverter,
    planner: LocalPlanner,
    follower: PathFollower,
    last_plan: Option<Plan>,
    plans: u64,
    /// Next platform time of the converter's 5 Hz cycle; `None` until the first tick.
    next_converter_ns: Option<u64>,
    /// Next platform time of a follower cycle; `None` until the first tick.
    next_follower_ns: Option<u64>,
}

impl Default for Controller {
    fn default() -> Self {
        Self::new(Vec::new())
    }
}

impl Controller {
    /// The chain with the challenge's parameters over the scene's traversable points (z dropped).
    pub fn new(traversable: Vec<Vec2>) -> Self {
        Self::with_params(traversable, ControllerParams::default())
    }

    /// The chain with chosen parameters. The default path library is shared across controllers.
    pub fn with_params(traversable: Vec<Vec2>, params: ControllerParams) -> Self {
        let library = if params.paths == PathLibraryParams::default() {
            PathLibrary::shared_default()
        } else {
            Arc::new(PathLibrary::generate(params.paths.clone()))
        };
        Self {
            converter: WaypointConverter::new(traversable, params.converter),
            planner: LocalPlanner::new(params.planner, library),
            follower: PathFollower::new(params.follower),
            last_plan: None,
            plans: 0,
            next_converter_ns: None,
            next_follower_ns: None,
        }
    }

    /// A Pose2D arrives on `/way_point_with_heading`. Returns false when it was dropped.
    pub fn send_waypoint(&mut self, waypoint: Pose2D, _pose: &Pose, _now_ns: u64) -> bool {
        self.converter.receive(waypoint)
    }

    /// A new `/terrain_map` arrives: the local planner re-plans towards the converter's target
    /// and hands the path to the follower. Before the first accepted waypoint there is no goal
    /// and nothing is planned (the platform's initial goal is the start position).
    pub fn on_terrain(&mut self, terrain: &TerrainMap, pose: &Pose, _now_ns: u64) {
        let Some(goal) = self.converter.published_target() else {
            return;
        };
        let plan = self
            .planner
            .plan(terrain, pose, goal, self.converter.speed());
        self.follower.set_path(plan.path.clone(), pose);
        self.plans += 1;
        self.last_plan = Some(plan);
    }

    /// Advance the converter (5 Hz) and follower (100 Hz) to `now_ns`; returns the command to hold.
    pub fn tick(&mut self, pose: &Pose, now_ns: u64) -> Command {
        let converter_period_ns = period_ns(self.converter.params.frame_rate_hz);
        let next = self.next_converter_ns.get_or_insert(now_ns);
        if now_ns >= *next {
            self.converter.cycle(pose);
            // `/speed` reaches the follower at the converter's rate.
            self.follower.set_speed(self.converter.speed());
            while *next <= now_ns {
                *next += converter_period_ns;
            }
        }
        let follower_period_ns = period_ns(self.follower.params.rate_hz);
        let next = self.next_follower_ns.get_or_insert(now_ns);
        while *next <= now_ns {
            self.follower.cycle(pose, *next);
            *next += follower_period_ns;
        }
        self.follower.command()
    }

    /// What the chain is doing now.
    pub fn status(&self) -> ControllerStatus {
        let (dropped, last_dropped) = self.converter.dropped();
        let plan = self.last_plan.as_ref();
        ControllerStatus {
            waypoint: self.converter.waypoint(),
            target: self.converter.published_target(),
            reached: self.converter.reached(),
            adjusting: self.converter.adjusting(),
            speed_setpoint: self.converter.speed(),
            dropped_waypoints: dropped,
            last_waypoint_dropped: last_dropped,
            path_scale: plan.map_or(0.0, |p| p.path_scale),
            path_range_m: plan.map_or(0.0, |p| p.path_range_m),
            path_found: plan.is_some_and(|p| p.found),
            path_points: plan.map_or(0, |p| p.path.len()),
            path_rotation_deg: plan.and_then(|p| p.rotation_deg),
            plans: self.plans,
            direction: self.follower.direction(),
            follower_speed_mps: self.follower.speed_state_mps(),
        }
    }

    /// The last plan in full (path in the vehicle frame of the pose it was made at).
    pub fn last_plan(&self) -> Option<&Plan> {
        self.last_plan.as_ref()
    }

    /// The traversable-point grid the converter searches.
    pub fn traversable(&self) -> &TraversableGrid {
        self.converter.grid()
    }
}

/// Period of a rate in nanoseconds (at least 1 ns).
fn period_ns(rate_hz: f64) -> u64 {
    if rate_hz > 0.0 {
        ((1e9 / rate_hz).round() as u64).max(1)
    } else {
        u64::MAX / 4
    }
}
