//! The model's prediction: where the CMU stack brings the robot to rest for one waypoint request.
//!
//! The waypoint converter is modelled here (the 5 m drop rule, the sub-goal it chases, the 0.2 m
//! push); [`CmuWaypointModel::screen`] marches straight for the converter's target, cheaply, and
//! [`CmuWaypointModel::rollout`] imitates the stack at 5 Hz. Both rollouts run one cycle loop,
//! `CmuWaypointModel::roll`: the converter's sub-goal, the reach latch, the planner's obstacles
//! and choice of path, the dithering test; what the robot does between two plans is a `Vehicle`:
//! `Kinematic` (turned to the chosen path at once, a step a cycle) or `FollowerDynamics` (the path
//! follower of `follower.rs`).

use crate::geometry::{Pose, Vec2, wrap_angle};
use crate::motion::params::MotionParams;
use crate::world::state::WorldState;

use super::CmuWaypointModel;
use super::follower::{Follower, turn_in_place};
use crate::motion::model::{Prediction, RestKind};
use crate::motion::occupancy::ObstacleGrid;
use crate::motion::pathset::{Choice, PathSet};

impl CmuWaypointModel {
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
    /// (`FollowerDynamics`), else the robot turns at once and moves a step a cycle (`Kinematic`).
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
        let m = &self.params;
        if m.rollout_follower_dynamics {
            self.roll(
                world,
                grid,
                w,
                nearest_w,
                FollowerDynamics::new(from, from_yaw_rad, m),
            )
        } else {
            self.roll(
                world,
                grid,
                w,
                nearest_w,
                Kinematic::new(from, from_yaw_rad, m),
            )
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

    /// The 5 Hz cycle both rollouts share: the converter (with its moving sub-goal), the reach
    /// latch, the planner's obstacles, then `robot`'s plan and motion until the next cycle, until
    /// reached, stopped, dithering or out of cycles. `nearest_w`: the area's point nearest `w`.
    fn roll<V: Vehicle>(
        &self,
        world: &WorldState,
        grid: &ObstacleGrid,
        w: Vec2,
        nearest_w: Vec2,
        mut robot: V,
    ) -> Prediction {
        let m = &self.params;
        let set = self.path_set();
        let mut path = vec![robot.position()];
        let mut target = w;
        let mut adjusting = false;
        let (dither_cycles, dither_m) = robot.dither_window(m);
        let mut obstacles: Vec<(Vec2, u32)> = Vec::new();
        let mut obstacles_at: Option<Vec2> = None;
        let ending = |kind: RestKind, rest: Vec2, target: Vec2, path: Vec<Vec2>| Prediction {
            rest,
            kind,
            converter_target: Some(target),
            path,
        };
        for _ in 0..m.rollout_max_steps {
            let p = robot.position();
            if !adjusting && p.distance(target) < m.adj_dis_thre_m {
                adjusting = true;
            }
            if adjusting && let Some(t) = self.sub_goal(world, p, w, nearest_w) {
                target = t;
            }
            if p.distance(target) < m.reach_m {
                if robot.halt(m) {
                    path.push(robot.position());
                }
                return ending(RestKind::Reached, robot.position(), target, path);
            }
            if obstacles_at.is_none_or(|q| q.distance(p) > V::OBSTACLES_KEPT_WITHIN_M) {
                obstacles = grid.planner_obstacles(p, m.path_range_m);
                obstacles_at = Some(p);
            }
            match robot.cycle(&set, &obstacles, target, path.len() == 1, m) {
                Cycle::Turned => {}
                Cycle::Coasted => path.push(robot.position()),
                Cycle::Ends { kind, moved } => {
                    if moved {
                        path.push(robot.position());
                    }
                    return ending(kind, robot.position(), target, path);
                }
                Cycle::Drove => {
                    let q = robot.position();
                    path.push(q);
                    if path.len() > dither_cycles
                        && q.distance(path[path.len() - 1 - dither_cycles]) < dither_m
                    {
                        // Dithering in front of clutter: the planner never commits, the robot
                        // stays about.
                        return ending(RestKind::StoppedShort, q, target, path);
                    }
                }
            }
        }
        ending(RestKind::Unfinished, robot.position(), target, path)
    }
}

/// What one cycle of a [`Vehicle`] came to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cycle {
    /// The robot drove: its position joins the path and the dithering test applies.
    Drove,
    /// It turned in place: the path is unchanged.
    Turned,
    /// No free path: it coasted towards a stop (its position joins the path) and the planner
    /// retries next cycle.
    Coasted,
    /// The rollout ends here with `kind`; `moved`: the robot's last position joins the path.
    Ends { kind: RestKind, moved: bool },
}

/// The robot between two plans: what the two rollouts do differently; `CmuWaypointModel::roll`
/// runs the cycle they share.
trait Vehicle {
    /// The planner's obstacles are read again only once the robot has moved farther than this
    /// from where they were last read (the grid is the same; this saves reading it again).
    const OBSTACLES_KEPT_WITHIN_M: f64;

    fn position(&self) -> Vec2;

    /// The reach latch: `/speed` 0. Whether the robot moved on while stopping (its position
    /// joins the path).
    fn halt(&mut self, m: &MotionParams) -> bool;

    /// One cycle: the planner's choice of path among `obstacles` towards `target` (`first_plan`:
    /// no cycle has run yet), then the robot's motion until the next plan.
    fn cycle(
        &mut self,
        set: &PathSet,
        obstacles: &[(Vec2, u32)],
        target: Vec2,
        first_plan: bool,
        m: &MotionParams,
    ) -> Cycle;

    /// Dithering: a robot that moved less than `.1` m over the last `.0` cycles.
    fn dither_window(&self, m: &MotionParams) -> (usize, f64);
}

/// The kinematic rollout's robot: turned to the chosen free heading at once and moved one
/// `rollout_step_m` a cycle; with `rollout_turn_from_rest` it first turns in place from rest
/// until aligned, for at most the time of a full turn at the yaw-rate limit.
#[derive(Debug, Clone, Copy)]
struct Kinematic {
    p: Vec2,
    yaw_rad: f64,
    /// At rest when the waypoint comes, until it first drives.
    starting: bool,
    turn_cycles: usize,
    max_turn_cycles: usize,
    last_choice: Option<Choice>,
}

impl Kinematic {
    fn new(p: Vec2, yaw_rad: f64, m: &MotionParams) -> Self {
        Self {
            p,
            yaw_rad,
            starting: m.rollout_turn_from_rest,
            turn_cycles: 0,
            max_turn_cycles: (360.0 / m.max_yaw_rate_deg_s.max(1.0) / m.rollout_cycle_s.max(1e-3))
                .ceil() as usize,
            last_choice: None,
        }
    }
}

impl Vehicle for Kinematic {
    // Read every cycle the robot moved: a turn in place keeps the same position, and so the same
    // obstacles.
    const OBSTACLES_KEPT_WITHIN_M: f64 = 0.0;

    fn position(&self) -> Vec2 {
        self.p
    }

    fn halt(&mut self, _m: &MotionParams) -> bool {
        false
    }

    fn cycle(
        &mut self,
        set: &PathSet,
        obstacles: &[(Vec2, u32)],
        target: Vec2,
        _first_plan: bool,
        m: &MotionParams,
    ) -> Cycle {
        let p = self.p;
        let d = p.distance(target);
        // Mid-turn the last free path is held: the turn is sampled a cycle apart here, so a
        // heading between two free ones is not taken for a block.
        let held = self
            .last_choice
            .filter(|_| self.starting && self.turn_cycles > 0);
        let Some(choice) = set.choose(obstacles, p, self.yaw_rad, target).or(held) else {
            return Cycle::Ends {
                kind: RestKind::StoppedShort,
                moved: false,
            };
        };
        self.last_choice = Some(choice);
        if d <= m.rollout_step_m {
            // The final approach: parked short of the target along the way it came.
            self.p = target - (target - p) * (m.rest_short_m.min(d) / d);
            return Cycle::Ends {
                kind: RestKind::Reached,
                moved: true,
            };
        }
        // The follower turns to its look-ahead point on the chosen start path (or drives
        // backwards when that lies behind: twoWayDrive), then moves one cycle along it.
        let ahead = choice.point_along(p, m.look_ahead_m);
        let heading = (ahead - p).angle();
        let facing = if wrap_angle(heading - self.yaw_rad).abs() > std::f64::consts::FRAC_PI_2 {
            heading + std::f64::consts::PI
        } else {
            heading
        };
        if self.starting && self.turn_cycles < self.max_turn_cycles {
            // From rest the follower builds no speed until aligned within `dirDiffThre`: it
            // turns in place for a cycle while the planner re-plans in the turned frame.
            let diff = wrap_angle(facing - self.yaw_rad);
            if diff.abs() > m.dir_diff_thre_rad {
                self.yaw_rad = turn_in_place(self.yaw_rad, diff, m);
                self.turn_cycles += 1;
                return Cycle::Turned;
            }
        }
        self.starting = false;
        self.yaw_rad = facing;
        self.p = choice.point_along(p, m.rollout_step_m.min(d));
        Cycle::Drove
    }

    fn dither_window(&self, _m: &MotionParams) -> (usize, f64) {
        (25, 0.3)
    }
}

/// The dynamic rollout's robot: the path follower's dynamics between plans (turn in place until
/// aligned within `dirDiffThre`, 60 deg/s, 1.5 m/s^2 to 1 m/s, slow-down near the path's end,
/// reverse driving for a path behind), over the follower's control periods of one cycle.
#[derive(Debug, Clone, Copy)]
struct FollowerDynamics {
    follower: Follower,
    /// Follower control periods per planning cycle.
    substeps: usize,
    /// Consecutive cycles without a free path.
    blocked_cycles: usize,
}

impl FollowerDynamics {
    fn new(p: Vec2, yaw_rad: f64, m: &MotionParams) -> Self {
        Self {
            follower: Follower::new(p, yaw_rad),
            substeps: (m.rollout_cycle_s / m.follower_period_s.max(1e-4))
                .round()
                .max(1.0) as usize,
            blocked_cycles: 0,
        }
    }
}

impl Vehicle for FollowerDynamics {
    // The follower creeps while it brakes or turns; under 2 cm the planner's view is taken as
    // unchanged.
    const OBSTACLES_KEPT_WITHIN_M: f64 = 0.02;

    fn position(&self) -> Vec2 {
        self.follower.p
    }

    fn halt(&mut self, m: &MotionParams) -> bool {
        // Reached: `/speed` 0, the robot coasts to a stop.
        self.follower.coast(m);
        true
    }

    fn cycle(
        &mut self,
        set: &PathSet,
        obstacles: &[(Vec2, u32)],
        target: Vec2,
        first_plan: bool,
        m: &MotionParams,
    ) -> Cycle {
        let p = self.follower.p;
        // The robot rests parked (`/speed` 0 after arrival) when the waypoint comes: the first
        // plan is made at that speed, the later ones at full speed.
        let joy = if first_plan { 0.0 } else { 1.0 };
        let planned = set
            .choose_at_speed(obstacles, p, self.follower.yaw_rad, target, joy)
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
            self.follower.coast(m);
            self.blocked_cycles += 1;
            if self.blocked_cycles >= 2 {
                return Cycle::Ends {
                    kind: RestKind::StoppedShort,
                    moved: true,
                };
            }
            return Cycle::Coasted;
        };
        self.blocked_cycles = 0;
        self.follower.follow(&pts, self.substeps, m);
        Cycle::Drove
    }

    fn dither_window(&self, m: &MotionParams) -> (usize, f64) {
        let cycles = (m.rollout_stall_s / m.rollout_cycle_s.max(1e-3)).ceil() as usize;
        (cycles, m.rollout_stall_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Segment2;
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
