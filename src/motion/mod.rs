//! Motion: where to send the robot. [`model`] holds the `ControllerModel` seam (predict where the
//! platform's own controller will bring the robot to rest for a waypoint) and its implementations;
//! [`watch`] judges a drive from odometry alone (arrived, moved, stalled). Arrival is a distance test,
//! never a model's judgement. [`explore`] chooses frontiers over the seen area; [`orbit`] lays out
//! an arc of viewpoints round an object.

pub mod explore;
pub mod model;
pub mod orbit;
pub mod watch;
