//! The `[motion]` section of the configuration: the controller model's platform facts (the CMU
//! stack's launch-file values, cmu-platform.md section 2) and `drive_to`'s candidate search, with
//! the arm that picks the controller model. [`super::cmu::CmuWaypointModel`] derives its obstacle
//! grid, path set, route and candidate parameters from these.

use serde::{Deserialize, Serialize};

/// Which controller model chooses the waypoints (an ablation arm is configuration, never a fork).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ControllerArm {
    /// `CmuWaypointModel`: predict the challenge stack's resting place (the paper's full system).
    #[default]
    Cmu,
    /// `NullModel`: send the target itself (the paper's "w/o platform model" arm).
    Null,
}

/// The controller model's platform facts and drive_to's search; the configuration's `[motion]`
/// section. Platform values are quoted from cmu-platform.md section 2 (launch files of the
/// challenge); the others are ours and say so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct MotionParams {
    /// `cmu` or `null`.
    pub controller_model: ControllerArm,
    /// Converter: a waypoint farther than this from every traversable point is dropped, and within
    /// this distance of the robot the converter starts adjusting (`adjDisThre 5.0`).
    pub adj_dis_thre_m: f64,
    /// Converter: traversable points are searched this close to the robot (`searchDisThre 2.5`).
    pub search_dis_thre_m: f64,
    /// Converter: the adjusted target is pushed this far from the request (`extDis 0.2`).
    pub ext_dis_m: f64,
    /// Converter: reached within this distance of its target, then parks (`waypointXYRadius 0.15`).
    pub reach_m: f64,
    /// Where the robot comes to rest short of the converter's target along its approach: the
    /// follower stops `stopDisThre` 0.1 m before the path end and the reached latch is 0.15 m.
    pub rest_short_m: f64,
    /// Local planner: terrain points higher than this above the ground are obstacles
    /// (`obstacleHeightThre 0.15`).
    pub obstacle_height_m: f64,
    /// Terrain map: nothing higher than this above the ground reaches the planner (`maxRelZ 0.5`
    /// above the 0.75 m sensor).
    pub max_obstacle_height_m: f64,
    /// Sensor height above the ground (`vehicleHeight 0.75`).
    pub sensor_height_m: f64,
    /// Local planner: clearance of a path at `pathScale` 0.75 (0.45 x 0.75).
    pub clearance_m: f64,
    /// Local planner: clearance when squeezed to `minPathScale` 0.5 (0.45 x 0.5).
    pub squeezed_clearance_m: f64,
    /// Local planner: obstacles are considered this far (`adjacentRange 3.0`) ...
    pub path_range_m: f64,
    /// ... and, when no path is free, down to this range (`minPathRange 1.0`).
    pub min_path_range_m: f64,
    /// Rollout: a heading more than this off the goal bearing is never chosen (the planner
    /// evaluates its library in the rotations within `dirThre` 90 deg of the goal bearing).
    pub max_heading_deviation_deg: f64,
    /// Rollout: the planner's direction weight in its path score (`dirWeight 0.02`): paths
    /// ending 50 deg or more off the goal score nothing.
    pub dir_weight: f64,
    /// Rollout: distance moved per converter cycle (1.0 m/s at 5 Hz).
    pub rollout_step_m: f64,
    /// Rollout: at most this many cycles (a prediction that long says `unfinished`).
    pub rollout_max_steps: usize,
    /// Obstacle grid: cell edge (m).
    pub grid_step_m: f64,
    /// Obstacle grid: half edge of the square window around the robot (m).
    pub grid_half_extent_m: f64,
    /// Obstacle grid: a cell is an obstacle with this many returns in it (`pointPerPathThre 2`).
    pub grid_min_points: u32,
    /// Obstacle grid: the local planner's voxel edge (`terrainVoxelSize 0.2`), m: obstacle returns
    /// are layered in height by this.
    pub grid_voxel_m: f64,
    /// Obstacle grid: half edge of the latest terrain map's square around the robot (m): terrain
    /// analysis outputs 51 x 51 planar cells of 0.2 m (`planarVoxelHalfWidth 25`), +-5.1 m.
    pub terrain_half_extent_m: f64,
    /// Candidate search: ring distances beyond the object's footprint (m).
    pub ring_radii_m: Vec<f64>,
    /// Candidate search: waypoints per ring.
    pub ring_count: usize,
    /// Candidate search: grid spacing of the candidates around the object (m) ...
    pub candidate_grid_step_m: f64,
    /// ... over the footprint grown by this (m).
    pub candidate_grid_margin_m: f64,
    /// Candidate search: the footprint distance a good resting place has (reference trajectories
    /// end 0.5-1.0 m from object centres: cmu-platform.md 2.5).
    pub standoff_m: f64,
    /// Candidate search: the best this many candidates of the screen get a full rollout.
    pub rollout_count: usize,
    /// Candidate search: when no routed candidate is predicted to rest well (within the arrival
    /// tolerance, in view), this many more, the best by their goal alone (within
    /// `adj_dis_thre_m`), are rolled out as one waypoint from the pose, whatever the route field
    /// says: the field closes gaps the planner's sparser terrain voxels leave open (not a platform
    /// value). 2: ours (docs/experiments.md, "Settings"); 0 turns the fallback off.
    pub direct_rollout_count: usize,
    /// Legs: no leg's waypoint lies farther than this along the route ("prefer intermediate
    /// waypoints within ~2-3 m along traversable points", cmu-platform.md 6.5).
    pub leg_length_m: f64,
    /// Legs: the next leg is sent once the robot is this close to the current leg's resting place.
    pub leg_switch_m: f64,
    /// Routing: the route keeps this far outside keep-outs (tracking error and the converter's
    /// 0.2 m push).
    pub keep_out_margin_m: f64,
    /// Routing: extra cost per metre driven within `clearance_m` x 2 of an obstacle. 2: ours.
    pub route_obstacle_cost: f64,
    /// Routing: extra cost per metre driven off the traversable area (the area is conservative:
    /// issue #15). 3: ours.
    pub route_off_area_cost: f64,
    /// drive_to: at most this many plans (a replan follows a leg that stalled or fell short).
    pub max_replans: usize,
    /// Rollout: the follower steers for the point this far along the chosen path
    /// (`lookAheadDis 0.5`).
    pub look_ahead_m: f64,
    /// Routing: a route may leave the traversable area by at most this (m). The area keeps the
    /// planner's 0.34 m clearance from every box (cmu-platform.md 2.2), so a wall is a band of
    /// at least 0.8 m without points, its middle more than 0.3 m from the area, seen or not;
    /// the area's own gaps (issue #15's conservative spots) are narrower than 0.6 m.
    pub route_max_off_area_m: f64,
    /// Goal poses: an obstacle between a resting place and the object hides it from the camera
    /// (0.985 m above the ground) when its returns reach this high, or the object's top if that
    /// is lower (m); such a resting place is a view from behind a wall, not a viewpoint.
    pub view_block_height_m: f64,
    /// Rollout: the planner re-plans on every terrain map and the converter cycles at this period
    /// (both 5 Hz: `frameRate 5.0`, one `/terrain_map` per registered scan), seconds.
    pub rollout_cycle_s: f64,
    /// Rollout: the follower's control period (its 100 Hz loop), seconds.
    pub follower_period_s: f64,
    /// Follower: yaw rate per radian of heading error (`yawRateGain 3.0`, `stopYawRateGain 3.0`).
    pub yaw_rate_gain: f64,
    /// Follower: yaw-rate limit (`maxYawRate 60.0`), degrees per second.
    pub max_yaw_rate_deg_s: f64,
    /// Follower: top speed while navigating (`maxSpeed 1.0` x `/speed` 1.0), m/s.
    pub max_speed_mps: f64,
    /// Follower: acceleration and deceleration (`maxAccel 1.5`), m/s^2.
    pub max_accel_mps2: f64,
    /// Follower: speed builds up only while the heading error is below this (`dirDiffThre 0.1`),
    /// radians: the robot turns in place until aligned.
    pub dir_diff_thre_rad: f64,
    /// Follower: ... and the look-ahead point is farther than this (`stopDisThre 0.1`), m.
    pub stop_dis_thre_m: f64,
    /// Follower: the speed scales down within this distance of the path's end
    /// (`slowDwnDisThre 0.75`), m.
    pub slow_dwn_dis_thre_m: f64,
    /// Follower: least time between forward and reverse driving (`switchTimeThre 1.0`,
    /// `twoWayDrive true`), seconds.
    pub switch_time_thre_s: f64,
    /// Rollout: a robot that moved less than `rollout_stall_m` in this long is dithering in
    /// front of clutter and predicted to stay about there (seconds; not a platform value: the
    /// platform retries for ever, so this only bounds the prediction).
    pub rollout_stall_s: f64,
    /// Rollout: see `rollout_stall_s` (m).
    pub rollout_stall_m: f64,
    /// Rollout: imitate the path follower between plans (turning in place, acceleration, two-way
    /// drive) rather than turning the robot to the chosen path at once and stepping
    /// `rollout_step_m` a cycle.
    pub rollout_follower_dynamics: bool,
    /// Rollout (kinematic): from rest the robot first turns in place, re-planning every cycle,
    /// until its look-ahead point lies within `dir_diff_thre_rad` (the follower builds no speed
    /// before), instead of driving off along the path chosen in its starting frame. On
    /// (docs/experiments.md, "Settings").
    pub rollout_turn_from_rest: bool,
}

impl Default for MotionParams {
    fn default() -> Self {
        Self {
            controller_model: ControllerArm::Cmu,
            adj_dis_thre_m: 5.0,
            search_dis_thre_m: 2.5,
            ext_dis_m: 0.2,
            reach_m: 0.15,
            rest_short_m: 0.12,
            obstacle_height_m: 0.15,
            max_obstacle_height_m: 1.25,
            sensor_height_m: 0.75,
            clearance_m: 0.3375,
            squeezed_clearance_m: 0.225,
            path_range_m: 3.0,
            min_path_range_m: 1.0,
            max_heading_deviation_deg: 90.0,
            dir_weight: 0.02,
            rollout_step_m: 0.2,
            rollout_max_steps: 400,
            grid_step_m: 0.1,
            grid_half_extent_m: 15.0,
            grid_min_points: 2,
            grid_voxel_m: 0.2,
            terrain_half_extent_m: 5.1,
            ring_radii_m: vec![0.3, 0.6, 0.9],
            ring_count: 16,
            candidate_grid_step_m: 0.5,
            candidate_grid_margin_m: 1.5,
            standoff_m: 0.6,
            rollout_count: 5,
            direct_rollout_count: 2,
            leg_length_m: 3.0,
            leg_switch_m: 0.3,
            keep_out_margin_m: 0.4,
            route_obstacle_cost: 2.0,
            route_off_area_cost: 3.0,
            max_replans: 4,
            look_ahead_m: 0.5,
            route_max_off_area_m: 0.3,
            view_block_height_m: 1.0,
            rollout_cycle_s: 0.2,
            follower_period_s: 0.01,
            yaw_rate_gain: 3.0,
            max_yaw_rate_deg_s: 60.0,
            max_speed_mps: 1.0,
            max_accel_mps2: 1.5,
            dir_diff_thre_rad: 0.1,
            stop_dis_thre_m: 0.1,
            slow_dwn_dis_thre_m: 0.75,
            switch_time_thre_s: 1.0,
            rollout_stall_s: 5.0,
            rollout_stall_m: 0.3,
            rollout_follower_dynamics: false,
            rollout_turn_from_rest: true,
        }
    }
}
