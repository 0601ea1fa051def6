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

use crate::contract::Pose2D;
use crate::geometry::{KeepOut, Pose, Segment2, Vec2};
use crate::world::state::WorldState;

use super::legs::{RouteField, RouteParams, in_keep_out, split_legs};
use super::model::{
    ControllerModel, DrivePlan, Leg, Plan, Prediction, RestKind, Target, segment_enters,
};
use super::occupancy::{GridParams, ObstacleGrid};
use super::params::MotionParams;
use super::pathset::{PathSet, PathSetParams};
use super::search::{CandidateParams, candidates, rest_cost, view_blocked};
use std::sync::{Arc, OnceLock};

/// The challenge stack's controller model.
#[derive(Debug, Clone, Default)]
pub struct CmuWaypointModel {
    pub params: MotionParams,
    /// The planner's path set, built on first use for non-default parameters.
    path_set: OnceLock<Arc<PathSet>>,
}

/// A candidate waypoint scored by the screen.
#[derive(Debug, Clone, Copy)]
struct Scored {
    waypoint: Vec2,
    target: Vec2,
    cost: f64,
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

    fn push(&self, q: Vec2, w: Vec2) -> Vec2 {
        let d = q - w;
        let n = d.norm();
        if n < 1e-9 {
            // The converter divides by this distance; a coincident point is left where it is.
            return q;
        }
        q + d * (self.params.ext_dis_m / n)
    }

    /// The converter's target once the robot is near `w`: the traversable point nearest `w`
    /// pushed 0.2 m from it; `None` when the converter drops `w` (5 m rule).
    pub fn converter_target(&self, world: &WorldState, w: Vec2) -> Option<Vec2> {
        let q = world.traversable.nearest(w, self.params.adj_dis_thre_m)?;
        Some(self.push(q, w))
    }

    /// The converter's sub-goal with the robot at `p`: among the traversable points within 2.5 m
    /// of the robot, the one nearest `w`, pushed; unchanged (`None`) when there is none.
    fn sub_goal(&self, world: &WorldState, p: Vec2, w: Vec2, nearest_w: Vec2) -> Option<Vec2> {
        let r = self.params.search_dis_thre_m;
        if nearest_w.distance(p) <= r {
            return Some(self.push(nearest_w, w));
        }
        let pts = world.traversable.within(p, r);
        let q = pts.into_iter().min_by(|a, b| {
            a.distance(w)
                .total_cmp(&b.distance(w))
                .then(a.x.total_cmp(&b.x))
                .then(a.y.total_cmp(&b.y))
        })?;
        Some(self.push(q, w))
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

    /// The cheap screen: the converter's target, reached along the straight line from `from` unless
    /// an obstacle blocks it, in which case the robot stops a planner range short of the block.
    pub fn screen(
        &self,
        world: &WorldState,
        grid: &ObstacleGrid,
        from: Vec2,
        w: Vec2,
    ) -> Prediction {
        let Some(g) = self.converter_target(world, w) else {
            return Prediction {
                rest: from,
                kind: RestKind::Dropped,
                converter_target: None,
                path: vec![from],
            };
        };
        let d = from.distance(g);
        if d < self.params.reach_m {
            return Prediction {
                rest: from,
                kind: RestKind::Reached,
                converter_target: Some(g),
                path: vec![from],
            };
        }
        let dir = (g - from) * (1.0 / d);
        let ds = grid.step_m();
        let mut s = ds;
        while s < d - self.params.squeezed_clearance_m {
            if grid.clearance(from + dir * s) < self.params.squeezed_clearance_m {
                let back = (s - self.params.min_path_range_m).max(0.0);
                let rest = from + dir * back;
                return Prediction {
                    rest,
                    kind: RestKind::StoppedShort,
                    converter_target: Some(g),
                    path: vec![from, rest],
                };
            }
            s += ds;
        }
        let rest = g - dir * self.params.rest_short_m.min(d);
        Prediction {
            rest,
            kind: RestKind::Reached,
            converter_target: Some(g),
            path: vec![from, rest],
        }
    }

    /// The finer rollout from `from` (yaw `from_yaw_rad`) for the request `w`: with
    /// `rollout_follower_dynamics` the follower's turning and speed are imitated between plans
    /// ([`Self::rollout_dynamic`]), else the robot turns at once and moves a step a cycle.
    pub fn rollout(
        &self,
        world: &WorldState,
        grid: &ObstacleGrid,
        from: Vec2,
        from_yaw_rad: f64,
        w: Vec2,
    ) -> Prediction {
        // 5 m drop rule (waypoint converter): a request this far from the area is never accepted.
        let Some(nearest_w) = world.traversable.nearest(w, self.params.adj_dis_thre_m) else {
            return Prediction {
                rest: from,
                kind: RestKind::Dropped,
                converter_target: None,
                path: vec![from],
            };
        };
        if self.params.rollout_follower_dynamics {
            self.rollout_dynamic(world, grid, from, from_yaw_rad, w, nearest_w)
        } else {
            self.rollout_kinematic(world, grid, from, from_yaw_rad, w, nearest_w)
        }
    }

    /// The kinematic rollout: the converter (5 Hz, with its moving sub-goal) and the planner's
    /// choice of a free heading, the robot turned to it at once and moved one `rollout_step_m` per
    /// cycle, until reached, stopped or out of steps. `nearest_w`: the area's point nearest `w`.
    fn rollout_kinematic(
        &self,
        world: &WorldState,
        grid: &ObstacleGrid,
        from: Vec2,
        from_yaw_rad: f64,
        w: Vec2,
        nearest_w: Vec2,
    ) -> Prediction {
        let m = &self.params;
        let set = self.path_set();
        let mut p = from;
        let mut path = vec![p];
        let mut target = w;
        let mut adjusting = false;
        let mut yaw = from_yaw_rad;
        let window = 25usize;
        // The robot rests when the waypoint comes; it turns in place before it first drives
        // (`rollout_turn_from_rest`), for at most the time of a full turn at the yaw-rate limit.
        let mut starting = m.rollout_turn_from_rest;
        let mut turn_cycles = 0usize;
        let mut last_choice = None;
        let max_turn_cycles =
            (360.0 / m.max_yaw_rate_deg_s.max(1.0) / m.rollout_cycle_s.max(1e-3)).ceil() as usize;
        for _ in 0..m.rollout_max_steps {
            if !adjusting && p.distance(target) < m.adj_dis_thre_m {
                adjusting = true;
            }
            if adjusting && let Some(t) = self.sub_goal(world, p, w, nearest_w) {
                target = t;
            }
            let d = p.distance(target);
            if d < m.reach_m {
                return Prediction {
                    rest: p,
                    kind: RestKind::Reached,
                    converter_target: Some(target),
                    path,
                };
            }
            let obs = grid.planner_obstacles(p, m.path_range_m);
            // Mid-turn the last free path is held: the turn is sampled a cycle apart here, so a
            // heading between two free ones is not taken for a block.
            let held = last_choice.filter(|_| starting && turn_cycles > 0);
            let Some(choice) = set.choose(&obs, p, yaw, target).or(held) else {
                return Prediction {
                    rest: p,
                    kind: RestKind::StoppedShort,
                    converter_target: Some(target),
                    path,
                };
            };
            last_choice = Some(choice);
            if d <= m.rollout_step_m {
                // The final approach: parked short of the target along the way it came.
                p = target - (target - p) * (m.rest_short_m.min(d) / d);
                path.push(p);
                return Prediction {
                    rest: p,
                    kind: RestKind::Reached,
                    converter_target: Some(target),
                    path,
                };
            }
            // The follower turns to its look-ahead point on the chosen start path (or drives
            // backwards when that lies behind: twoWayDrive), then moves one cycle along it.
            let ahead = choice.point_along(p, m.look_ahead_m);
            let heading = (ahead - p).angle();
            let facing =
                if crate::geometry::wrap_angle(heading - yaw).abs() > std::f64::consts::FRAC_PI_2 {
                    heading + std::f64::consts::PI
                } else {
                    heading
                };
            if starting && turn_cycles < max_turn_cycles {
                // From rest the follower builds no speed until aligned within `dirDiffThre`: it
                // turns in place for a cycle while the planner re-plans in the turned frame.
                let diff = crate::geometry::wrap_angle(facing - yaw);
                if diff.abs() > m.dir_diff_thre_rad {
                    yaw = turn_in_place(yaw, diff, m);
                    turn_cycles += 1;
                    continue;
                }
            }
            starting = false;
            yaw = facing;
            p = choice.point_along(p, m.rollout_step_m.min(d));
            path.push(p);
            if path.len() > window && p.distance(path[path.len() - 1 - window]) < 0.3 {
                // Dithering in front of clutter: the planner never commits, the robot stays about.
                return Prediction {
                    rest: p,
                    kind: RestKind::StoppedShort,
                    converter_target: Some(target),
                    path,
                };
            }
        }
        Prediction {
            rest: p,
            kind: RestKind::Unfinished,
            converter_target: Some(target),
            path,
        }
    }

    /// The dynamic rollout: the converter (5 Hz, with its moving sub-goal), the planner's choice of
    /// a free path on every cycle, and the path follower's dynamics between plans (turn in place
    /// until aligned within `dirDiffThre`, 60 deg/s, 1.5 m/s^2 to 1 m/s, slow-down near the path's
    /// end, reverse driving for a path behind), until reached, stopped, dithering or out of cycles.
    fn rollout_dynamic(
        &self,
        world: &WorldState,
        grid: &ObstacleGrid,
        from: Vec2,
        from_yaw_rad: f64,
        w: Vec2,
        nearest_w: Vec2,
    ) -> Prediction {
        let m = &self.params;
        let set = self.path_set();
        let mut robot = Follower::new(from, from_yaw_rad);
        let mut path = vec![from];
        let mut target = w;
        let mut adjusting = false;
        let substeps = (m.rollout_cycle_s / m.follower_period_s.max(1e-4))
            .round()
            .max(1.0) as usize;
        let stall_cycles = (m.rollout_stall_s / m.rollout_cycle_s.max(1e-3)).ceil() as usize;
        let mut obs: Vec<(Vec2, u32)> = Vec::new();
        let mut obs_at: Option<Vec2> = None;
        let mut blocked_cycles = 0usize;
        for _ in 0..m.rollout_max_steps {
            let p = robot.p;
            if !adjusting && p.distance(target) < m.adj_dis_thre_m {
                adjusting = true;
            }
            if adjusting && let Some(t) = self.sub_goal(world, p, w, nearest_w) {
                target = t;
            }
            if p.distance(target) < m.reach_m {
                // Reached: `/speed` 0, the robot coasts to a stop.
                robot.coast(m);
                path.push(robot.p);
                return Prediction {
                    rest: robot.p,
                    kind: RestKind::Reached,
                    converter_target: Some(target),
                    path,
                };
            }
            if obs_at.is_none_or(|q| q.distance(p) > 0.02) {
                obs = grid.planner_obstacles(p, m.path_range_m);
                obs_at = Some(p);
            }
            // The robot rests parked (`/speed` 0 after arrival) when the waypoint comes: the first
            // plan is made at that speed, the later ones at full speed.
            let joy = if path.len() == 1 { 0.0 } else { 1.0 };
            let planned = set
                .choose_at_speed(&obs, p, robot.yaw_rad, target, joy)
                .map(|c| {
                    let goal_dis = p.distance(target);
                    // The start segment, scale-1 points 1 cm apart, cut at the goal distance.
                    let mut pts: Vec<Vec2> = (0..=100)
                        .map(|k| c.point_along(p, c.scale * k as f64 / 100.0))
                        .take_while(|q| q.distance(p) <= goal_dis)
                        .collect();
                    if pts.is_empty() {
                        pts.push(p);
                    }
                    pts
                });
            let Some(pts) = planned else {
                // No free path: a single-point path, the follower stops and the planner retries.
                robot.coast(m);
                path.push(robot.p);
                blocked_cycles += 1;
                if blocked_cycles >= 2 {
                    return Prediction {
                        rest: robot.p,
                        kind: RestKind::StoppedShort,
                        converter_target: Some(target),
                        path,
                    };
                }
                continue;
            };
            blocked_cycles = 0;
            robot.follow(&pts, substeps, m);
            path.push(robot.p);
            if path.len() > stall_cycles
                && robot.p.distance(path[path.len() - 1 - stall_cycles]) < m.rollout_stall_m
            {
                // Dithering in front of clutter: the planner never commits, the robot stays about.
                return Prediction {
                    rest: robot.p,
                    kind: RestKind::StoppedShort,
                    converter_target: Some(target),
                    path,
                };
            }
        }
        Prediction {
            rest: robot.p,
            kind: RestKind::Unfinished,
            converter_target: Some(target),
            path,
        }
    }

    /// The rollout from the robot's pose (what `predict` answers).
    pub fn predict_with(
        &self,
        world: &WorldState,
        grid: &ObstacleGrid,
        pose: &Pose,
        w: Vec2,
    ) -> Prediction {
        self.rollout(world, grid, pose.xy(), pose.yaw_rad, w)
    }

    fn candidate_params(&self) -> CandidateParams {
        CandidateParams {
            ring_radii_m: self.params.ring_radii_m.clone(),
            ring_count: self.params.ring_count,
            grid_step_m: self.params.candidate_grid_step_m,
            grid_margin_m: self.params.candidate_grid_margin_m,
        }
    }

    /// The goal-pose cost of a resting place for `target`.
    fn goal_cost(&self, grid: &ObstacleGrid, ground_z_m: f64, rest: Vec2, target: &Target) -> f64 {
        match target {
            Target::Footprint { bbox, tolerance_m } => {
                let m = &self.params;
                let hidden = view_blocked(grid, rest, bbox, ground_z_m, m.view_block_height_m);
                rest_cost(rest, bbox, *tolerance_m, m.standoff_m) + if hidden { 3.0 } else { 0.0 }
            }
            _ => rest.distance(target.point()),
        }
    }

    /// The whole search on a prebuilt grid (the bench times this).
    pub fn plan_on(
        &self,
        world: &WorldState,
        grid: &ObstacleGrid,
        pose: &Pose,
        target: &Target,
        keep_outs: &[KeepOut],
    ) -> DrivePlan {
        let m = &self.params;
        let start = pose.xy();
        let ground_z_m = pose.z - m.sensor_height_m;
        let field = RouteField::new(grid, start, keep_outs, &self.route_params());
        let requests: Vec<Vec2> = match target {
            Target::Footprint { bbox, .. } => candidates(bbox, &self.candidate_params()),
            other => vec![other.point()],
        };
        let screened = requests.len();
        // Screen: the converter's target, reached along the route field.
        let mut scored: Vec<Scored> = requests
            .iter()
            .filter_map(|&w| {
                let g = self.converter_target(world, w)?;
                let route_m = field.cost(grid, g);
                if !route_m.is_finite() {
                    return None;
                }
                let approach = field.approach_from(grid, g, 1.0).unwrap_or(start);
                let back = approach - g;
                let rest = if back.norm() > 1e-9 {
                    g + back * (m.rest_short_m / back.norm())
                } else {
                    g
                };
                if in_keep_out(keep_outs, rest, 0.0) {
                    return None;
                }
                Some(Scored {
                    waypoint: w,
                    target: g,
                    cost: self.goal_cost(grid, ground_z_m, rest, target) + 0.01 * route_m,
                })
            })
            .collect();
        scored.sort_by(|a, b| a.cost.total_cmp(&b.cost));
        scored.truncate(m.rollout_count.max(1));
        // Rollout the best few from the end of their route's legs.
        let mut best: Option<(f64, DrivePlan)> = None;
        for s in &scored {
            let route = field.route(grid, s.target);
            let points = split_legs(
                grid,
                &field,
                &route,
                m.leg_length_m,
                m.squeezed_clearance_m,
                keep_outs,
            );
            let mut legs: Vec<Leg> = Vec::with_capacity(points.len() + 1);
            let mut origin = start;
            let mut axis = pose.yaw_rad;
            let mut keeps_out = true;
            for q in points {
                let rest = self.converter_target(world, q).unwrap_or(q);
                keeps_out &= !keep_outs
                    .iter()
                    .any(|k| segment_enters(k, Segment2::new(origin, rest)));
                legs.push(leg(q, rest));
                if rest.distance(origin) > 1e-6 {
                    axis = (rest - origin).angle();
                }
                origin = rest;
            }
            let pred = self.rollout(world, grid, origin, axis, s.waypoint);
            keeps_out &= path_keeps_out(&pred.path, keep_outs);
            legs.push(leg(s.waypoint, pred.rest));
            legs.extend(self.crossing_leg(world, target, origin));
            let cost = self.plan_cost(
                grid,
                ground_z_m,
                &pred,
                target,
                field.cost(grid, s.target),
                keeps_out,
            );
            let plan = DrivePlan {
                legs,
                keeps_out,
                candidates_screened: screened,
            };
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, plan));
            }
        }
        // Direct, when no routed plan rests well (`POOR_REST_COST`): the best few requests by
        // their goal alone, each sent as one waypoint from the pose. The route field is
        // conservative (the accumulated scan's cells, the squeezed clearance) while the platform's
        // planner reads the terrain map's sparser voxels and may pass a gap the field closes; the
        // rollout, which reads what the planner reads, decides.
        if m.direct_rollout_count > 0 && best.as_ref().is_none_or(|(c, _)| *c >= POOR_REST_COST) {
            let mut direct: Vec<Scored> = requests
                .iter()
                .filter(|w| !scored.iter().any(|s| s.waypoint == **w))
                .filter_map(|&w| {
                    let g = self.converter_target(world, w)?;
                    let d = g.distance(start);
                    if d > m.adj_dis_thre_m {
                        return None;
                    }
                    let rest = if d > 1e-9 {
                        g + (start - g) * (m.rest_short_m.min(d) / d)
                    } else {
                        g
                    };
                    Some(Scored {
                        waypoint: w,
                        target: g,
                        cost: self.goal_cost(grid, ground_z_m, rest, target),
                    })
                })
                .collect();
            direct.sort_by(|a, b| a.cost.total_cmp(&b.cost));
            direct.truncate(m.direct_rollout_count);
            for s in &direct {
                let pred = self.rollout(world, grid, start, pose.yaw_rad, s.waypoint);
                let keeps_out = path_keeps_out(&pred.path, keep_outs);
                let route_m = start.distance(s.target);
                let cost = self.plan_cost(grid, ground_z_m, &pred, target, route_m, keeps_out);
                if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                    let mut legs = vec![leg(s.waypoint, pred.rest)];
                    legs.extend(self.crossing_leg(world, target, start));
                    let plan = DrivePlan {
                        legs,
                        keeps_out,
                        candidates_screened: screened,
                    };
                    best = Some((cost, plan));
                }
            }
        }
        if let Some((_, plan)) = best {
            return plan;
        }
        // Nothing reachable on the route field nor near enough to send: the rollout from the pose
        // decides alone.
        let w = requests.first().copied().unwrap_or(start);
        let pred = self.rollout(world, grid, start, pose.yaw_rad, w);
        DrivePlan {
            legs: vec![leg(w, pred.rest)],
            keeps_out: path_keeps_out(&pred.path, keep_outs),
            candidates_screened: screened,
        }
    }

    /// A plan's cost: its predicted rest's goal cost, a little per metre of route, 100 for
    /// entering a keep-out, 1 for not reaching the converter's target.
    fn plan_cost(
        &self,
        grid: &ObstacleGrid,
        ground_z_m: f64,
        pred: &Prediction,
        target: &Target,
        route_m: f64,
        keeps_out: bool,
    ) -> f64 {
        let mut cost = self.goal_cost(grid, ground_z_m, pred.rest, target) + 0.01 * route_m;
        if !keeps_out {
            cost += 100.0;
        }
        if pred.kind != RestKind::Reached {
            cost += 1.0;
        }
        cost
    }

    /// For a passage, the last leg: a waypoint beyond it, on the far side from `origin`.
    fn crossing_leg(&self, world: &WorldState, target: &Target, origin: Vec2) -> Option<Leg> {
        let Target::Crossing { at, segment } = target else {
            return None;
        };
        let dir = (segment.b - segment.a).perp().normalized();
        let side = (origin - *at).dot(dir);
        let beyond = *at + dir * if side > 0.0 { -0.8 } else { 0.8 };
        let rest = self.converter_target(world, beyond).unwrap_or(beyond);
        Some(leg(beyond, rest))
    }
}

/// A plan's cost at or above this rests hidden behind an obstacle (3), inside the footprint (5) or
/// outside the arrival tolerance (5 and more): see `goal_cost` and [`rest_cost`].
const POOR_REST_COST: f64 = 3.0;

/// The path follower's state in the rollout (cmu-platform.md 2.3): pose, signed speed, drive
/// direction, the time since its last forward/reverse switch.
#[derive(Debug, Clone, Copy)]
struct Follower {
    p: Vec2,
    yaw_rad: f64,
    speed_mps: f64,
    forward: bool,
    since_switch_s: f64,
}

impl Follower {
    fn new(p: Vec2, yaw_rad: f64) -> Self {
        // At rest for longer than the switch time (the drive before ended still).
        Self {
            p,
            yaw_rad,
            speed_mps: 0.0,
            forward: true,
            since_switch_s: f64::INFINITY,
        }
    }

    fn accel_step(m: &MotionParams) -> f64 {
        m.max_accel_mps2 * m.follower_period_s
    }

    /// Integrate one control period with speed state and yaw rate.
    fn integrate(&mut self, yaw_rate_rps: f64, m: &MotionParams) {
        let dt = m.follower_period_s;
        // Speeds within one acceleration step are output as 0.
        let v = if self.speed_mps.abs() <= Self::accel_step(m) {
            0.0
        } else {
            self.speed_mps
        };
        self.p = self.p + Vec2::new(self.yaw_rad.cos(), self.yaw_rad.sin()) * (v * dt);
        self.yaw_rad = crate::geometry::wrap_angle(self.yaw_rad + yaw_rate_rps * dt);
        self.since_switch_s += dt;
    }

    /// Decelerate to a stop without turning (a one-point path, or `/speed` 0 after arrival).
    fn coast(&mut self, m: &MotionParams) {
        let step = Self::accel_step(m);
        for _ in 0..1000 {
            if self.speed_mps.abs() <= step {
                self.speed_mps = 0.0;
                return;
            }
            self.speed_mps -= step * self.speed_mps.signum();
            self.integrate(0.0, m);
        }
    }

    /// Track `pts` (map frame, from the robot's position when planned) for `substeps` periods.
    fn follow(&mut self, pts: &[Vec2], substeps: usize, m: &MotionParams) {
        use std::f64::consts::{FRAC_PI_2, PI};
        let step = Self::accel_step(m);
        let max_yaw = m.max_yaw_rate_deg_s.to_radians();
        let end = pts.last().copied().unwrap_or(self.p);
        let mut id = 0usize;
        for _ in 0..substeps {
            if pts.len() <= 1 {
                self.coast(m);
                return;
            }
            while id + 1 < pts.len() && pts[id].distance(self.p) < m.look_ahead_m {
                id += 1;
            }
            let look = pts[id] - self.p;
            let dis = look.norm();
            let mut dir_diff = crate::geometry::wrap_angle(self.yaw_rad - look.angle());
            let may_switch = self.since_switch_s > m.switch_time_thre_s;
            if may_switch && self.forward == (dir_diff.abs() > FRAC_PI_2) {
                self.forward = !self.forward;
                self.since_switch_s = 0.0;
            }
            let mut top = m.max_speed_mps;
            if !self.forward {
                dir_diff = crate::geometry::wrap_angle(dir_diff + PI);
                top = -top;
            }
            let end_ratio = end.distance(self.p) / m.slow_dwn_dis_thre_m.max(1e-6);
            if end_ratio < 1.0 {
                top *= end_ratio;
            }
            if dir_diff.abs() < m.dir_diff_thre_rad && dis > m.stop_dis_thre_m {
                if self.speed_mps < top {
                    self.speed_mps += step;
                } else if self.speed_mps > top {
                    self.speed_mps -= step;
                }
            } else if self.speed_mps.abs() > 0.0 {
                self.speed_mps -= step.min(self.speed_mps.abs()) * self.speed_mps.signum();
            }
            let yaw_rate = (-m.yaw_rate_gain * dir_diff).clamp(-max_yaw, max_yaw);
            self.integrate(yaw_rate, m);
        }
    }
}

/// One cycle of turning in place towards a heading `diff_rad` off `yaw_rad` (held fixed in the map
/// over the cycle): the follower's yaw rate, `yawRateGain` x the error up to `maxYawRate`,
/// integrated over its control periods.
fn turn_in_place(yaw_rad: f64, diff_rad: f64, m: &MotionParams) -> f64 {
    let max_yaw = m.max_yaw_rate_deg_s.to_radians();
    let dt = m.follower_period_s.max(1e-4);
    let periods = (m.rollout_cycle_s / dt).round().max(1.0) as usize;
    let mut left = diff_rad;
    for _ in 0..periods {
        left -= (m.yaw_rate_gain * left).clamp(-max_yaw, max_yaw) * dt;
    }
    crate::geometry::wrap_angle(yaw_rad + diff_rad - left)
}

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

fn path_keeps_out(path: &[Vec2], keep_outs: &[KeepOut]) -> bool {
    path.windows(2).all(|s| {
        !keep_outs
            .iter()
            .any(|k| segment_enters(k, Segment2::new(s[0], s[1])))
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::state::StateParams;
    use crate::world::traversable::TraversableMap;

    /// An open floor, 10 m square, all of it traversable, nothing on it.
    fn open_floor() -> WorldState {
        let mut w = WorldState::new(StateParams::default());
        let pts = (-40..=40)
            .flat_map(|i| (-40..=40).map(move |j| Vec2::new(i as f64 * 0.125, j as f64 * 0.125)));
        w.traversable = TraversableMap::new(pts, 0.25);
        w
    }

    fn stray(path: &[Vec2]) -> f64 {
        let (Some(&a), Some(&b)) = (path.first(), path.last()) else {
            return 0.0;
        };
        let seg = Segment2::new(a, b);
        path.iter().map(|q| seg.distance_to(*q)).fold(0.0, f64::max)
    }

    /// A goal far off the robot's heading: the follower turns in place before it builds speed, so
    /// the robot drives a straight line; driving off along the path chosen in the starting frame
    /// (the bent start path the planner prefers near the fore-aft axis) swings wide.
    #[test]
    fn from_rest_the_robot_turns_in_place_then_drives_straight() {
        let world = open_floor();
        let pose = Pose::new(0.0, 0.0, 0.0, 0.0);
        let w = Vec2::new(0.4, -1.8); // 77 deg right of the heading
        let turning = CmuWaypointModel::new(MotionParams {
            rollout_turn_from_rest: true,
            ..MotionParams::default()
        });
        let grid = turning.grid(&world, &pose);
        let p = turning.predict_with(&world, &grid, &pose, w);
        assert_eq!(p.kind, RestKind::Reached);
        assert!(
            stray(&p.path) < 0.12,
            "near straight after the turn: strays {:.2} m",
            stray(&p.path)
        );
        let target = p.converter_target.expect("accepted");
        assert!(p.rest.distance(target) < 0.2, "rests at its target");

        let driving_off = CmuWaypointModel::new(MotionParams {
            rollout_turn_from_rest: false,
            ..MotionParams::default()
        });
        let q = driving_off.predict_with(&world, &grid, &pose, w);
        assert!(
            stray(&q.path) > 0.15,
            "the path of the starting frame swings wide: strays {:.2} m",
            stray(&q.path)
        );
    }
}
