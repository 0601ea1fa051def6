//! Motion: where to send the robot. [`model`] holds the `ControllerModel` seam (predict where the
//! platform's own controller will bring the robot to rest for a waypoint) and [`model::NullModel`];
//! [`cmu`] is the challenge stack's model (its rollout predicts the resting place for one waypoint,
//! its drive planner chooses the waypoints to send), on the obstacle grid of [`occupancy`], the
//! path set of [`pathset`], the candidate waypoints of [`search`] and the routes and legs of
//! [`legs`]; [`watch`] judges a drive from odometry alone (arrived, moved, stalled). Arrival is a
//! distance test, never a model's judgement. [`explore`] chooses frontiers over the seen area
//! ([`seen_area`] keeps it current); [`orbit`] lays out an arc of viewpoints round an object.
//! [`executor`] holds the loops that move the robot (`drive_to`, `explore`, the orbit's routes)
//! over a [`executor::Vehicle`]. [`params`] is the `[motion]` section the controller model is
//! built from.

pub mod cmu;
pub mod executor;
pub mod explore;
pub mod legs;
pub mod model;
pub mod occupancy;
pub mod orbit;
pub mod params;
pub mod pathset;
pub mod search;
pub mod seen_area;
pub mod watch;

/// The controller model the configuration selects (`[motion] controller_model`): ablation arms are
/// configuration, never code forks.
pub fn controller_model(params: &params::MotionParams) -> Box<dyn model::ControllerModel> {
    match params.controller_model {
        params::ControllerArm::Cmu => Box::new(cmu::CmuWaypointModel::new(params.clone())),
        params::ControllerArm::Null => Box::new(model::NullModel),
    }
}
