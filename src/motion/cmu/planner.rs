//! The drive planner: which waypoints to send for a target. [`CmuWaypointModel::plan_on`] screens
//! the candidate requests of [`crate::motion::search`] along a route field
//! ([`crate::motion::legs`]) that avoids the keep-outs, rolls out the best few from the end of
//! their route's legs, and keeps the plan of least cost (`plan_cost`); when no routed goal is
//! predicted to rest well it also rolls out the best goals as one direct waypoint
//! (`direct_rollout_count`), since the route field closes gaps the platform's planner passes.

use crate::geometry::{KeepOut, Pose, Segment2, Vec2};
use crate::world::state::WorldState;

use super::{CmuWaypointModel, leg};
use crate::motion::legs::{RouteField, in_keep_out, split_legs};
use crate::motion::model::{DrivePlan, Leg, Prediction, RestKind, Target, segment_enters};
use crate::motion::occupancy::ObstacleGrid;
use crate::motion::search::{candidates, rest_cost, view_blocked};

/// A candidate waypoint scored by the screen.
#[derive(Debug, Clone, Copy)]
struct Scored {
    waypoint: Vec2,
    target: Vec2,
    cost: f64,
}

impl CmuWaypointModel {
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

/// Whether a predicted path stays out of every keep-out.
fn path_keeps_out(path: &[Vec2], keep_outs: &[KeepOut]) -> bool {
    path.windows(2).all(|s| {
        !keep_outs
            .iter()
            .any(|k| segment_enters(k, Segment2::new(s[0], s[1])))
    })
}
