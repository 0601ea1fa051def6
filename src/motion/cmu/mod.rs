//! `CmuWaypointModel`: the challenge stack's controller, predicted from the platform facts
//! (cmu-platform.md section 2) and the server's own view (traversable area, terrain map,
//! accumulated scan, odometry), never the scene. It shares no code with `sim::controller`
//! (invariant 6): both are written from the same facts, so a prediction error measures something.
//!
//! What it models, for a Pose2D request `w`:
//! - the **5 m drop rule**: a request farther than `adjDisThre` 5 m from every traversable point is
//!   dropped and the robot stays where it is;
//! - the **converter's adjustment**: within 5 m of its target the converter chases, among the
//!   traversable points within `searchDisThre` 2.5 m of the robot, the one nearest `w`, pushed
//!   `extDis` 0.2 m further from `w`; at rest this is the traversable point nearest `w`, pushed;
//! - the **local planner**: obstacles are terrain points 0.15 m above the ground; the rollout's
//!   planner counts the latest terrain map's own points inside its +-5.1 m window (the planner
//!   reads only `/terrain_map`) and the accumulated scan's grid beyond it
//!   ([`super::occupancy::ObstacleGrid::planner_obstacles`]); it chooses among the platform's path
//!   set ([`super::pathset`]: 343 spline paths, the fan-shaped correspondence grid, 36 rotations,
//!   scale and range shrink), obstacles beyond the goal not counting; with no free path the robot
//!   stops short and stays;
//! - the **reach and parking**: reached at 0.15 m from the converter's target, then parked where it
//!   is (`rest_short_m` before the target along the approach).
//!
//! Two levels: [`CmuWaypointModel::screen`] (straight march, cheap: many candidates) and
//! [`CmuWaypointModel::rollout`] (a 5 Hz imitation of the converter and planner: the best few;
//! with `rollout_follower_dynamics` the path follower's turning in place, acceleration and two-way
//! drive are imitated between plans, else the robot turns to the chosen path at once; with
//! `rollout_turn_from_rest` it first turns in place from rest until aligned, as the follower does).
//! [`ControllerModel::plan_drive`] searches the candidates of [`super::search`] over a route field
//! ([`super::legs`]) that avoids the keep-outs, and cuts the route into legs; when no routed goal
//! is predicted to rest well it also rolls out the best goals as one direct waypoint
//! (`direct_rollout_count`), since the route field closes gaps the planner passes.
//!
//! The parts: this file holds the model, its settings and the [`ControllerModel`] face;
//! `rollout.rs` the prediction for one waypoint (the converter, the screen, the 5 Hz cycle) and
//! `follower.rs` the path follower's dynamics it may imitate; `planner.rs` the choice of
//! waypoints (candidates, route legs, plan cost).

mod follower;
mod planner;
mod rollout;

use crate::contract::Pose2D;
use crate::geometry::{KeepOut, Pose, Vec2};
use crate::motion::params::MotionParams;
use crate::world::state::WorldState;

use super::legs::RouteParams;
use super::model::{ControllerModel, DrivePlan, Leg, Plan, Prediction, Target};
use super::occupancy::{GridParams, ObstacleGrid};
use super::pathset::{PathSet, PathSetParams};
use super::search::CandidateParams;
use std::sync::{Arc, OnceLock};

/// The challenge stack's controller model.
#[derive(Debug, Clone, Default)]
pub struct CmuWaypointModel {
    pub params: MotionParams,
    /// The planner's path set, built on first use for non-default parameters.
    path_set: OnceLock<Arc<PathSet>>,
}

impl CmuWaypointModel {
    pub fn new(params: MotionParams) -> Self {
        Self {
            params,
            path_set: OnceLock::new(),
        }
    }

    fn grid_params(&self) -> GridParams {
        let m = &self.params;
        GridParams {
            step_m: m.grid_step_m,
            half_extent_m: m.grid_half_extent_m,
            obstacle_height_m: m.obstacle_height_m,
            max_obstacle_height_m: m.max_obstacle_height_m,
            sensor_height_m: m.sensor_height_m,
            min_points: m.grid_min_points,
            voxel_m: m.grid_voxel_m,
            terrain_half_extent_m: m.terrain_half_extent_m,
        }
    }

    fn route_params(&self) -> RouteParams {
        RouteParams {
            min_clearance_m: self.params.squeezed_clearance_m,
            clearance_m: self.params.clearance_m,
            obstacle_cost: self.params.route_obstacle_cost,
            off_area_cost: self.params.route_off_area_cost,
            keep_out_margin_m: self.params.keep_out_margin_m,
            max_off_area_m: self.params.route_max_off_area_m,
        }
    }

    /// The obstacle grid around the robot in the server's view.
    pub fn grid(&self, world: &WorldState, pose: &Pose) -> ObstacleGrid {
        let ground_z = pose.z - self.params.sensor_height_m;
        ObstacleGrid::build(world, pose.xy(), ground_z, &self.grid_params())
    }

    /// The planner's path set for these parameters (the default one is built once per process).
    fn path_set(&self) -> Arc<PathSet> {
        let p = self.path_set_params();
        if p == PathSetParams::default() {
            static DEFAULT: OnceLock<Arc<PathSet>> = OnceLock::new();
            return DEFAULT
                .get_or_init(|| Arc::new(PathSet::new(&PathSetParams::default())))
                .clone();
        }
        self.path_set
            .get_or_init(|| Arc::new(PathSet::new(&p)))
            .clone()
    }

    /// The path set's parameters from `[motion]`: the scales are the clearances over the search
    /// radius (0.3375 / 0.45 = `pathScale` 0.75, 0.225 / 0.45 = `minPathScale` 0.5).
    fn path_set_params(&self) -> PathSetParams {
        let m = &self.params;
        let d = PathSetParams::default();
        PathSetParams {
            path_scale: m.clearance_m / d.search_radius_m,
            min_path_scale: m.squeezed_clearance_m / d.search_radius_m,
            path_range_m: m.path_range_m,
            min_path_range_m: m.min_path_range_m,
            dir_weight: m.dir_weight,
            dir_thre_deg: m.max_heading_deviation_deg,
            ..d
        }
    }

    fn candidate_params(&self) -> CandidateParams {
        CandidateParams {
            ring_radii_m: self.params.ring_radii_m.clone(),
            ring_count: self.params.ring_count,
            grid_step_m: self.params.candidate_grid_step_m,
            grid_margin_m: self.params.candidate_grid_margin_m,
        }
    }
}

/// A leg: the waypoint sent and where the robot is predicted to rest for it.
fn leg(w: Vec2, rest: Vec2) -> Leg {
    Leg {
        waypoint: Pose2D {
            x: w.x,
            y: w.y,
            theta: 0.0,
        },
        predicted_rest: rest,
    }
}

impl ControllerModel for CmuWaypointModel {
    fn name(&self) -> &'static str {
        "cmu"
    }

    fn plan(&self, world: &WorldState, pose: &Pose, target: &Target) -> Plan {
        let p = self.plan_drive(world, pose, target, &[]);
        let last = p.legs.last().copied().unwrap_or(leg(pose.xy(), pose.xy()));
        Plan {
            waypoint: last.waypoint,
            predicted_rest: last.predicted_rest,
        }
    }

    fn predict(&self, world: &WorldState, pose: &Pose, waypoint: Vec2) -> Prediction {
        let grid = self.grid(world, pose);
        self.predict_with(world, &grid, pose, waypoint)
    }

    fn plan_drive(
        &self,
        world: &WorldState,
        pose: &Pose,
        target: &Target,
        keep_outs: &[KeepOut],
    ) -> DrivePlan {
        let grid = self.grid(world, pose);
        self.plan_on(world, &grid, pose, target, keep_outs)
    }
}
