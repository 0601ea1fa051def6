//! The motion executors: the loops that move the robot. [`drive::drive_to`] drives to a goal in
//! legs the controller model chooses, replanning after a stall; [`drive::follow_legs`] drives a
//! path of legs (explore's and orbit's); [`explore::explore`] visits frontiers of the seen area;
//! [`orbit::viewpoint_route`] finds the way to one viewpoint of an orbit. Every loop advances
//! platform time in poll-sized steps through a [`Vehicle`] (so perception runs through every move),
//! judges progress with the odometry [`DriveWatch`](crate::motion::watch::DriveWatch), and consults
//! a [`DriveControl`] for cancellation (the robot then holds position) and to report progress.
//!
//! The executors know the platform only through [`Vehicle`]; the navigation core (`crate::nav`)
//! implements it over the `Platform`, the world state and the trace.

pub mod drive;
pub mod explore;
pub mod orbit;

use crate::contract::{PlatformError, Pose2D};
use crate::geometry::Pose;
use crate::motion::model::ControllerModel;
use crate::motion::watch::WatchParams;
use crate::world::state::WorldState;

/// The robot as the executors drive it: a clock, waypoints, and a world kept current.
pub trait Vehicle {
    /// Platform time now (ns).
    fn now_ns(&self) -> u64;
    /// What the server believes, folded up to the last [`Vehicle::sync`].
    fn world(&self) -> &WorldState;
    /// Chooses waypoints and predicts where the platform's controller brings the robot to rest.
    fn model(&self) -> &dyn ControllerModel;
    /// Send one waypoint to the platform.
    fn send_waypoint(&mut self, waypoint: Pose2D) -> Result<(), PlatformError>;
    /// Let `duration_ns` of platform time pass, then fold in every frame it produced.
    fn pass(&mut self, duration_ns: u64);
    /// Fold in the frames produced so far, letting no time pass.
    fn sync(&mut self);
    /// Record an event in the session's trace (platform time only).
    fn trace(&mut self, kind: &str, body: serde_json::Value);
}

/// What a long motion call consults while it runs: cancellation, and a sink for progress.
/// The MCP layer implements it over the request's cancellation token and progress token.
pub trait DriveControl {
    /// Whether the client cancelled the call; the drive then stops the robot and returns.
    fn cancelled(&self) -> bool {
        false
    }
    /// Progress so far (`done` of `total`, monotone) with a short message.
    fn progress(&mut self, _done: f64, _total: Option<f64>, _message: &str) {}
}

/// No cancellation and no progress (tests, the CLI).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoControl;
impl DriveControl for NoControl {}

/// Why an executor stopped short of an outcome.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriveError {
    #[error("no odometry has arrived from the robot yet")]
    NoOdometry,
    #[error("{0}")]
    Waypoint(PlatformError),
}

/// How the executors pace and judge a drive: the poll step and the watch's thresholds (its
/// arrival tolerance is each goal's own). The navigator builds it from `[drive]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacing {
    /// Platform time between two looks at odometry (ns).
    pub poll_ns: u64,
    pub watch: WatchParams,
}

impl Pacing {
    /// The watch's thresholds for a goal with `arrival_tolerance_m`.
    pub fn watch_for(&self, arrival_tolerance_m: f64) -> WatchParams {
        WatchParams {
            arrival_tolerance_m,
            ..self.watch
        }
    }
}

/// The robot's newest pose, or the refusal to move without one.
pub fn current_pose(v: &dyn Vehicle) -> Result<(u64, Pose), DriveError> {
    v.world().pose().ok_or(DriveError::NoOdometry)
}

/// Hold position: a waypoint at the robot's current pose (cancellation, shutdown). A platform that
/// refuses it has nothing more to be told.
pub fn hold_position(v: &mut dyn Vehicle) {
    v.sync();
    if let Some((_, p)) = v.world().pose() {
        let _ = v.send_waypoint(Pose2D {
            x: p.x,
            y: p.y,
            theta: p.yaw_rad,
        });
    }
}
