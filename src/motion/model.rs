//! The controller-model seam. On the challenge platform a waypoint is a request: the converter snaps
//! it into the traversable area and pushes it back 0.2 m, the local planner stops short when no path
//! is free (cmu-platform.md section 2). A `ControllerModel` predicts the resting place for a
//! candidate waypoint and chooses the waypoint to send; porting to another robot means another
//! model and nothing above it.
//!
//! [`NullModel`] sends the target itself and predicts that the robot stops there: the paper's
//! "w/o platform model" arm; [`super::cmu::CmuWaypointModel`] predicts the challenge stack.
//!
//! Two questions are asked of a model: [`ControllerModel::predict`] (one waypoint from the robot's
//! pose: where does the robot come to rest?) and [`ControllerModel::plan_drive`] (a target and
//! keep-outs: which waypoints to send, in legs, and where each should end).

use crate::contract::Pose2D;
use crate::geometry::{KeepOut, OrientedBox, Pose, Segment2, Vec2};
use crate::world::state::WorldState;

/// What to drive to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// An object's footprint centre; arrival is footprint distance within the tolerance.
    Object { centre: Vec2 },
    /// A point to pass through (a passage's accessible midpoint, or a bearing step).
    Point { at: Vec2 },
    /// A measured object: rest inside the arrival tolerance of its footprint, outside it.
    Footprint { bbox: OrientedBox, tolerance_m: f64 },
    /// A passage: reach its accessible midpoint and cross the segment.
    Crossing { at: Vec2, segment: Segment2 },
}

impl Target {
    pub fn point(&self) -> Vec2 {
        match self {
            Target::Object { centre } => *centre,
            Target::Point { at } | Target::Crossing { at, .. } => *at,
            Target::Footprint { bbox, .. } => bbox.centre.xy(),
        }
    }
}

/// How a predicted drive ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestKind {
    /// The converter declares it reached and parks.
    Reached,
    /// The local planner finds no free path and the robot stays stopped.
    StoppedShort,
    /// The converter drops the waypoint (more than 5 m from the traversable area): the robot stays.
    Dropped,
    /// The prediction ran out of steps with the robot still moving.
    Unfinished,
}

/// Where one waypoint brings the robot to rest, with the predicted path (map frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub rest: Vec2,
    pub kind: RestKind,
    /// The converter's final target (the request snapped and pushed), when accepted.
    pub converter_target: Option<Vec2>,
    pub path: Vec<Vec2>,
}

/// One waypoint of a drive and where the model expects it to end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    pub waypoint: Pose2D,
    pub predicted_rest: Vec2,
}

/// A whole drive: legs in order (never empty); the last one ends at the target.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivePlan {
    pub legs: Vec<Leg>,
    /// Whether every leg's predicted path stays out of the keep-outs.
    pub keeps_out: bool,
    /// Waypoints screened, for diagnostics.
    pub candidates_screened: usize,
}

impl DrivePlan {
    pub fn predicted_rest(&self) -> Vec2 {
        self.legs
            .last()
            .map_or(Vec2::default(), |l| l.predicted_rest)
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
    /// Where the robot comes to rest if `waypoint` is sent now from `pose`.
    fn predict(&self, world: &WorldState, pose: &Pose, waypoint: Vec2) -> Prediction;
    /// The legs of a drive to `target` that stay out of `keep_outs`. The default sends the single
    /// waypoint of [`ControllerModel::plan`].
    fn plan_drive(
        &self,
        world: &WorldState,
        pose: &Pose,
        target: &Target,
        keep_outs: &[KeepOut],
    ) -> DrivePlan {
        let p = self.plan(world, pose, target);
        let path = [pose.xy(), p.predicted_rest];
        DrivePlan {
            legs: vec![Leg {
                waypoint: p.waypoint,
                predicted_rest: p.predicted_rest,
            }],
            keeps_out: !keep_outs
                .iter()
                .any(|k| segment_enters(k, Segment2::new(path[0], path[1]))),
            candidates_screened: 1,
        }
    }
}

/// Whether a straight move enters a keep-out (sampled every 5 cm).
pub fn segment_enters(k: &KeepOut, s: Segment2) -> bool {
    let n = (s.length() / 0.05).ceil().max(1.0) as usize;
    (0..=n).any(|i| k.contains(s.a + (s.b - s.a) * (i as f64 / n as f64)))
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
    fn predict(&self, _world: &WorldState, pose: &Pose, waypoint: Vec2) -> Prediction {
        Prediction {
            rest: waypoint,
            kind: RestKind::Reached,
            converter_target: Some(waypoint),
            path: vec![pose.xy(), waypoint],
        }
    }
}
