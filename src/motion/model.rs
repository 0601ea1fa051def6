//! The controller-model seam. On the challenge platform a waypoint is a request: the converter snaps
//! it into the traversable area and pushes it back 0.2 m, the local planner stops short when no path
//! is free (cmu-platform.md section 2). A `ControllerModel` predicts the resting place for a
//! candidate waypoint and chooses the waypoint to send; porting to another robot means another
//! model and nothing above it.
//!
//! [`NullModel`] sends the target itself and predicts that the robot stops there: the paper's
//! "w/o platform model" arm. The CMU model comes with the motion issue.

use crate::contract::Pose2D;
use crate::geometry::{Pose, Vec2};
use crate::world::state::WorldState;

/// What to drive to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// An object's footprint centre; arrival is footprint distance within the tolerance.
    Object { centre: Vec2 },
    /// A point to pass through (a passage's accessible midpoint, or a bearing step).
    Point { at: Vec2 },
}

impl Target {
    pub fn point(&self) -> Vec2 {
        match self {
            Target::Object { centre } => *centre,
            Target::Point { at } => *at,
        }
    }
}

/// A chosen waypoint and where the model expects the robot to come to rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    pub waypoint: Pose2D,
    pub predicted_rest: Vec2,
}

/// Predicts the platform controller's resting place and picks the waypoint to send.
pub trait ControllerModel: Send + Sync {
    fn name(&self) -> &'static str;
    fn plan(&self, world: &WorldState, pose: &Pose, target: &Target) -> Plan;
}

/// Sends the target itself (the "w/o platform model" arm).
#[derive(Debug, Clone, Copy, Default)]
pub struct NullModel;

impl ControllerModel for NullModel {
    fn name(&self) -> &'static str {
        "null"
    }
    fn plan(&self, _world: &WorldState, pose: &Pose, target: &Target) -> Plan {
        let p = target.point();
        let theta = (p - pose.xy()).angle();
        Plan {
            waypoint: Pose2D {
                x: p.x,
                y: p.y,
                theta,
            },
            predicted_rest: p,
        }
    }
}
