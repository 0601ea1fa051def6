//! The way to one viewpoint of an orbit. The viewpoints themselves are laid out by
//! [`crate::motion::orbit::viewpoints`]; the navigator visits them in turn, drives each route
//! with [`follow_legs`](super::drive::follow_legs) and looks from there. A viewpoint off the
//! traversable area moves to the nearest traversable point; one the controller model predicts it
//! would miss, or with no path round the object, is skipped.

use crate::geometry::{KeepOut, OrientedBox, Vec2};
use crate::motion::model::Target;
use crate::motion::orbit::Viewpoint;
use crate::motion::seen_area::SeenArea;

use super::{DriveError, Vehicle, current_pose};

/// What became of one viewpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewpointOutcome {
    /// Reached, and the object looked at from there.
    Viewed,
    /// No traversable point near it, or no path to it round the object.
    SkippedUnreachable,
    /// The controller model predicts the robot would come to rest too far from it.
    SkippedPrediction,
    /// The robot stalled on the way.
    Stalled,
}

impl ViewpointOutcome {
    /// Its snake_case name (the word a result reports).
    pub fn as_str(self) -> &'static str {
        match self {
            ViewpointOutcome::Viewed => "viewed",
            ViewpointOutcome::SkippedUnreachable => "skipped_unreachable",
            ViewpointOutcome::SkippedPrediction => "skipped_prediction",
            ViewpointOutcome::Stalled => "stalled",
        }
    }
}

/// How far a viewpoint may move and miss (`[orbit]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewpointLimits {
    /// A viewpoint off the traversable area moves to the nearest traversable point within this (m).
    pub search_m: f64,
    /// Skip a viewpoint the model predicts a rest farther than this from (m).
    pub max_predicted_error_m: f64,
}

/// The legs from the robot to viewpoint `v` round `object` (kept out of its footprint), or why the
/// viewpoint is skipped.
pub fn viewpoint_route(
    vehicle: &dyn Vehicle,
    seen: &mut SeenArea,
    object: &OrientedBox,
    v: &Viewpoint,
    limits: &ViewpointLimits,
) -> Result<Result<Vec<Vec2>, ViewpointOutcome>, DriveError> {
    let Some(target) = vehicle.world().traversable.nearest(v.at, limits.search_m) else {
        return Ok(Err(ViewpointOutcome::SkippedUnreachable));
    };
    let (_, pose) = current_pose(vehicle)?;
    let plan = vehicle
        .model()
        .plan(vehicle.world(), &pose, &Target::Point { at: target });
    if plan.predicted_rest.distance(target) > limits.max_predicted_error_m {
        return Ok(Err(ViewpointOutcome::SkippedPrediction));
    }
    seen.fold(vehicle.world(), false);
    match seen.path(pose.xy(), target, &[KeepOut::near(object, 0.0)]) {
        Some(legs) => Ok(Ok(legs)),
        None => Ok(Err(ViewpointOutcome::SkippedUnreachable)),
    }
}
