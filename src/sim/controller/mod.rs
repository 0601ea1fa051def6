//! The simulated robot's controller: an imitation of the challenge's waypoint converter, local
//! planner and path follower (cmu-platform.md section 2), chained as on the platform:
//!
//! ```text
//! Pose2D --send_waypoint--> converter (5 Hz) --/way_point, /speed--> planner (every terrain map)
//!        --/path--> follower (100 Hz) --/cmd_vel--> Command (the world integrates it at 200 Hz)
//! ```
//!
//! The world ([`super::world`]) calls [`Controller::send_waypoint`] when a Pose2D arrives,
//! [`Controller::on_terrain`] on every `/terrain_map` (~5 Hz) and [`Controller::tick`] every 10 ms;
//! [`Controller::status`] reports what the chain is doing (for tests and `sim drive`).
//! There is no collision physics on the platform: this chain is all that keeps the robot out of
//! the furniture.
//!
//! Parts: [`converter`] (waypoint converter and the traversable-point grid), [`paths`] (the path
//! library and its correspondence grid), [`planner`] (local planner), [`follower`] (path follower).
//! Every threshold is a named field of [`ControllerParams`] with the launch file's value as default.
//!
//! ```
//! use embodied_nav_mcp::contract::{Pose2D, TerrainMap};
//! use embodied_nav_mcp::geometry::{Pose, Vec2};
//! use embodied_nav_mcp::sim::controller::Controller;
//! let floor: Vec<Vec2> = (0..100).map(|i| Vec2::new(i as f64 * 0.05, 0.0)).collect();
//! let mut c = Controller::new(floor);
//! let pose = Pose::new(0.0, 0.0, 0.75, 0.0);
//! c.send_waypoint(Pose2D { x: 3.0, y: 0.0, theta: 0.0 }, &pose, 0);
//! c.tick(&pose, 0);
//! c.on_terrain(&TerrainMap::default(), &pose, 0);
//! let cmd = c.tick(&pose, 10_000_000);
//! assert!(cmd.yaw_rate_rps.abs() < 1e-9);
//! assert!(c.status().path_found);
//! ```

pub mod converter;
pub mod follower;
pub mod paths;
pub mod planner;
#[cfg(test)]
mod testbed;

use std::sync::Arc;

use crate::contract::{Pose2D, TerrainMap};
use crate::geometry::{Pose, Vec2};

pub use converter::{ConverterParams, TraversableGrid, WaypointConverter};
pub use follower::{DriveDirection, FollowerParams, PathFollower};
pub use paths::{PathLibrary, PathLibraryParams};
pub use planner::{LocalPlanner, Plan, PlannerParams};

/// Velocity command from the path follower (`/cmd_vel`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    pub speed_mps: f64,
    pub yaw_rate_rps: f64,
}

/// Every parameter of the chain; defaults are the challenge's launch values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerParams {
    pub converter: ConverterParams,
    pub planner: PlannerParams,
    pub follower: FollowerParams,
    pub paths: PathLibraryParams,
}

/// What the chain is doing, for tests and the CLI.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerStatus {
    /// The accepted request (x, y), heading ignored.
    pub waypoint: Option<Vec2>,
    /// The converter's current target (`/way_point`), map frame.
    pub target: Option<Vec2>,
    /// The converter's reached flag (latched until the next accepted waypoint).
    pub reached: bool,
    /// The converter's adjusting flag (within 5 m: the target follows the traversable area).
    pub adjusting: bool,
    /// `/speed`: 1 while navigating, 0 after arrival.
    pub speed_setpoint: f64,
    /// Requests dropped so far (farther than 5 m from the traversable area).
    pub dropped_waypoints: usize,
    /// Whether the latest request was dropped.
    pub last_waypoint_dropped: bool,
    /// Path scale of the last plan's final attempt.
    pub path_scale: f64,
    /// Path range of the last plan's final attempt, metres.
    pub path_range_m: f64,
    /// Whether the last plan found a free path.
    pub path_found: bool,
    /// Points in the last published path (1 = stop).
    pub path_points: usize,
    /// Rotation of the last chosen path group, degrees.
    pub path_rotation_deg: Option<f64>,
    /// How many plans have been made.
    pub plans: u64,
    /// Forward or reverse driving.
    pub direction: DriveDirection,
    /// The follower's speed state, m/s (negative in reverse).
    pub follower_speed_mps: f64,
}

/// The whole chain from Pose2D to velocity command.
#[derive(Debug, Clone)]
pub struct Controller {
    converter: WaypointConverter,
    planner: LocalPlanner,
    follower: PathFollower,
    last_plan: Option<Plan>,
    plans: u64,
    /// Next platform time of the converter's 5 Hz cycle; `None` until the first tick.
    next_converter_ns: Option<u64>,
    /// Next platform time of a follower cycle; `None` until the first tick.
    next_follower_ns: Option<u64>,
}

impl Default for Controller {
    fn default() -> Self {
        Self::new(Vec::new())
    }
}

impl Controller {
    /// The chain with the challenge's parameters over the scene's traversable points (z dropped).
    pub fn new(traversable: Vec<Vec2>) -> Self {
        Self::with_params(traversable, ControllerParams::default())
    }

    /// The chain with chosen parameters. The default path library is shared across controllers.
    pub fn with_params(traversable: Vec<Vec2>, params: ControllerParams) -> Self {
        let library = if params.paths == PathLibraryParams::default() {
            PathLibrary::shared_default()
        } else {
            Arc::new(PathLibrary::generate(params.paths.clone()))
        };
        Self {
            converter: WaypointConverter::new(traversable, params.converter),
            planner: LocalPlanner::new(params.planner, library),
            follower: PathFollower::new(params.follower),
            last_plan: None,
            plans: 0,
            next_converter_ns: None,
            next_follower_ns: None,
        }
    }

    /// A Pose2D arrives on `/way_point_with_heading`. Returns false when it was dropped.
    pub fn send_waypoint(&mut self, waypoint: Pose2D, _pose: &Pose, _now_ns: u64) -> bool {
        self.converter.receive(waypoint)
    }

    /// A new `/terrain_map` arrives: the local planner re-plans towards the converter's target
    /// and hands the path to the follower. Before the first accepted waypoint there is no goal
    /// and nothing is planned (the platform's initial goal is the start position).
    pub fn on_terrain(&mut self, terrain: &TerrainMap, pose: &Pose, _now_ns: u64) {
        let Some(goal) = self.converter.published_target() else {
            return;
        };
        let plan = self
            .planner
            .plan(terrain, pose, goal, self.converter.speed());
        self.follower.set_path(plan.path.clone(), pose);
        self.plans += 1;
        self.last_plan = Some(plan);
    }

    /// Advance the converter (5 Hz) and follower (100 Hz) to `now_ns`; returns the command to hold.
    pub fn tick(&mut self, pose: &Pose, now_ns: u64) -> Command {
        let converter_period_ns = period_ns(self.converter.params.frame_rate_hz);
        let next = self.next_converter_ns.get_or_insert(now_ns);
        if now_ns >= *next {
            self.converter.cycle(pose);
            // `/speed` reaches the follower at the converter's rate.
            self.follower.set_speed(self.converter.speed());
            while *next <= now_ns {
                *next += converter_period_ns;
            }
        }
        let follower_period_ns = period_ns(self.follower.params.rate_hz);
        let next = self.next_follower_ns.get_or_insert(now_ns);
        while *next <= now_ns {
            self.follower.cycle(pose, *next);
            *next += follower_period_ns;
        }
        self.follower.command()
    }

    /// What the chain is doing now.
    pub fn status(&self) -> ControllerStatus {
        let (dropped, last_dropped) = self.converter.dropped();
        let plan = self.last_plan.as_ref();
        ControllerStatus {
            waypoint: self.converter.waypoint(),
            target: self.converter.published_target(),
            reached: self.converter.reached(),
            adjusting: self.converter.adjusting(),
            speed_setpoint: self.converter.speed(),
            dropped_waypoints: dropped,
            last_waypoint_dropped: last_dropped,
            path_scale: plan.map_or(0.0, |p| p.path_scale),
            path_range_m: plan.map_or(0.0, |p| p.path_range_m),
            path_found: plan.is_some_and(|p| p.found),
            path_points: plan.map_or(0, |p| p.path.len()),
            path_rotation_deg: plan.and_then(|p| p.rotation_deg),
            plans: self.plans,
            direction: self.follower.direction(),
            follower_speed_mps: self.follower.speed_state_mps(),
        }
    }

    /// The last plan in full (path in the vehicle frame of the pose it was made at).
    pub fn last_plan(&self) -> Option<&Plan> {
        self.last_plan.as_ref()
    }

    /// The traversable-point grid the converter searches.
    pub fn traversable(&self) -> &TraversableGrid {
        self.converter.grid()
    }
}

/// Period of a rate in nanoseconds (at least 1 ns).
fn period_ns(rate_hz: f64) -> u64 {
    if rate_hz > 0.0 {
        ((1e9 / rate_hz).round() as u64).max(1)
    } else {
        u64::MAX / 4
    }
}

#[cfg(test)]
mod rate_tests {
    use super::*;

    fn line(n: usize) -> Vec<Vec2> {
        (0..n).map(|i| Vec2::new(i as f64 * 0.05, 0.0)).collect()
    }

    #[test]
    fn converter_runs_at_5_hz_and_nothing_moves_before_the_first_waypoint() {
        let mut c = Controller::new(line(200));
        let at = |x: f64| Pose::new(x, 0.0, 0.75, 0.0);
        c.on_terrain(&TerrainMap::default(), &at(0.0), 0);
        assert_eq!(c.tick(&at(0.0), 0), Command::default());
        assert_eq!(c.status().plans, 0, "no goal, no plan");
        assert!(c.send_waypoint(
            Pose2D {
                x: 8.0,
                y: 0.0,
                theta: 0.0
            },
            &at(0.0),
            0
        ));
        c.tick(&at(0.0), 10_000_000);
        assert_eq!(c.status().target, None, "published at the next 5 Hz cycle");
        c.tick(&at(0.0), 200_000_000);
        assert_eq!(c.status().target, Some(Vec2::new(8.0, 0.0)));
        // 4 m on, within 5 m: adjusting, but only at the cycle 200 ms after the last one.
        c.tick(&at(4.0), 300_000_000);
        assert!(!c.status().adjusting);
        c.tick(&at(4.0), 400_000_000);
        assert!(c.status().adjusting);
        let t = c.status().target.unwrap();
        assert!(t.x < 8.0 && t.x > 6.0, "{t:?}");
    }
}

#[cfg(test)]
mod closed_loop_tests {
    //! The behaviours of issue #3 on the synthetic testbed (ideal terrain, no lidar); the same
    //! behaviours are checked on the simulated world in `tests/it/controller.rs`.
    use super::testbed::{Testbed, floor_box, room};
    use super::{ControllerStatus, DriveDirection};
    use crate::contract::Pose2D;
    use crate::geometry::{OrientedBox, Pose, Vec2};
    use crate::sim::drive::{DriveOptions, DriveReport, DriveWorld, Outcome, drive_waypoints};

    const CLEARANCE_M: f64 = 0.35;

    fn bed(boxes: Vec<OrientedBox>, bounds: (f64, f64, f64, f64)) -> Testbed {
        Testbed::new(boxes, bounds, CLEARANCE_M, Pose::new(0.0, 0.0, 0.75, 0.0))
    }

    fn pose2d(x: f64, y: f64) -> Pose2D {
        Pose2D { x, y, theta: 0.0 }
    }

    /// Drive, asserting after every step that the centre stays out of every obstacle box;
    /// `observe` sees the pose and status after each step.
    fn drive(
        bed: &mut Testbed,
        wps: &[(f64, f64)],
        mut observe: impl FnMut(&Pose, &ControllerStatus),
    ) -> DriveReport {
        let wps: Vec<Pose2D> = wps.iter().map(|&(x, y)| pose2d(x, y)).collect();
        let mut inside = None;
        let report = drive_waypoints(bed, &wps, &DriveOptions::default(), |w| {
            if inside.is_none() && w.inside_obstacle() {
                inside = Some(w.pose());
            }
            observe(&w.pose(), &w.controller_status());
        });
        assert_eq!(inside, None, "the robot's centre entered an obstacle");
        report
    }

    #[test]
    fn five_metres_straight_take_5_5_to_7_5_s() {
        let mut b = bed(room(-2.0, 8.0, -3.0, 3.0), (-2.0, 8.0, -3.0, 3.0));
        let r = drive(&mut b, &[(5.0, 0.0)], |_, _| {});
        let w = &r.waypoints[0];
        assert_eq!(w.outcome, Outcome::Reached);
        assert!(w.time_s > 5.5 && w.time_s < 7.5, "{}", w.time_s);
    }

    #[test]
    fn goal_60_degrees_aside_starts_with_an_in_place_turn_of_a_second() {
        let mut b = bed(room(-4.0, 4.0, -4.0, 4.0), (-4.0, 4.0, -4.0, 4.0));
        let a = 60f64.to_radians();
        let r = drive(&mut b, &[(3.0 * a.cos(), 3.0 * a.sin())], |_, _| {});
        let w = &r.waypoints[0];
        assert_eq!(w.outcome, Outcome::Reached);
        let turn_s = w.time_to_first_motion_s.unwrap();
        assert!(turn_s >= 1.0, "{turn_s}");
        // The yaw at first motion: most of the 60 degrees already turned, in place.
        let row = r.trajectory.iter().find(|t| t[0] >= turn_s).unwrap();
        assert!(
            row[1].hypot(row[2]) < 0.02 && row[3].to_degrees() > 30.0,
            "{row:?}"
        );
    }

    #[test]
    fn goal_behind_is_approached_in_reverse() {
        let mut b = bed(room(-4.0, 4.0, -4.0, 4.0), (-4.0, 4.0, -4.0, 4.0));
        let mut reverse_seen = false;
        let r = drive(&mut b, &[(-3.0, 0.0)], |_, s| {
            reverse_seen |= s.direction == DriveDirection::Reverse;
        });
        let w = &r.waypoints[0];
        assert_eq!(w.outcome, Outcome::Reached);
        assert!(reverse_seen);
        assert!(w.reversed_m > 0.9 * w.driven_m && w.driven_m > 2.5, "{w:?}");
        assert!(
            w.rest_pose.yaw_rad.abs() < 0.1,
            "no turn round: {}",
            w.rest_pose.yaw_rad
        );
    }

    #[test]
    fn waypoint_at_a_table_centre_rests_outside_it_035_to_075_from_its_edge() {
        let table = floor_box(3.0, 0.0, 1.2, 0.8, 0.75, 0.0);
        let mut boxes = room(-2.0, 6.0, -3.0, 3.0);
        boxes.push(table);
        let mut b = bed(boxes, (-2.0, 6.0, -3.0, 3.0));
        let r = drive(&mut b, &[(3.0, 0.0)], |_, _| {});
        let w = &r.waypoints[0];
        assert_eq!(w.outcome, Outcome::Reached);
        let d = table.distance_xy(Vec2::new(w.rest_pose.x, w.rest_pose.y));
        assert!(d > 0.35 && d < 0.75, "{d}");
    }

    /// A wall across x = 3 with a centred gap of `gap_m`; returns the bed.
    fn gap_scene(gap_m: f64) -> Testbed {
        let h = gap_m / 2.0;
        let mut boxes = room(-2.0, 6.0, -3.0, 3.0);
        boxes.push(floor_box(3.0, (h + 3.0) / 2.0, 0.1, 3.0 - h, 1.0, 0.0));
        boxes.push(floor_box(3.0, -(h + 3.0) / 2.0, 0.1, 3.0 - h, 1.0, 0.0));
        bed(boxes, (-2.0, 6.0, -3.0, 3.0))
    }

    #[test]
    fn half_metre_gap_is_crossed_only_by_squeezing_to_scale_05() {
        let mut b = gap_scene(0.5);
        // The plans in effect while the centre is between the wall's faces (x = 2.95..3.05).
        let mut scales_in_gap = Vec::new();
        let r = drive(&mut b, &[(5.0, 0.0)], |p, s| {
            if (p.x - 3.0).abs() <= 0.05 {
                scales_in_gap.push(s.path_scale);
            }
        });
        assert_eq!(
            r.waypoints[0].outcome,
            Outcome::Reached,
            "{:?}",
            r.waypoints[0]
        );
        assert!(!scales_in_gap.is_empty());
        assert!(scales_in_gap.iter().all(|s| *s == 0.5), "{scales_in_gap:?}");
    }

    #[test]
    fn fifth_of_a_metre_gap_is_never_crossed() {
        let mut b = gap_scene(0.2);
        let mut max_x = f64::MIN;
        let r = drive(&mut b, &[(5.0, 0.0)], |p, _| max_x = max_x.max(p.x));
        assert_ne!(r.waypoints[0].outcome, Outcome::Reached);
        assert!(max_x < 3.0 - 0.05 - 0.1, "{max_x}");
    }

    #[test]
    fn waypoint_behind_a_dead_end_stops_short_and_stays_still_for_a_minute() {
        // A corridor 1.2 m wide closed at x = 3 by a wall; the waypoint is behind it.
        let mut boxes = room(-2.0, 6.0, -0.6, 0.6);
        boxes.push(floor_box(3.05, 0.0, 0.1, 1.2, 2.0, 0.0));
        let mut b = bed(boxes, (-2.0, 6.0, -0.6, 0.6));
        let r = drive(&mut b, &[(4.5, 0.0)], |_, _| {});
        let w = &r.waypoints[0];
        assert_eq!(w.outcome, Outcome::StoppedShort, "{w:?}");
        assert!(w.rest_pose.x < 3.0);
        let rest = b.pose();
        for _ in 0..6000 {
            b.step();
            assert!(!b.inside_obstacle());
        }
        let now = b.pose();
        assert!(now.xy().distance(rest.xy()) < 1e-3 && (now.yaw_rad - rest.yaw_rad).abs() < 1e-3);
        assert!(!b.controller_status().reached);
    }

    #[test]
    fn waypoint_far_from_the_traversable_area_is_ignored_and_the_goal_kept() {
        let mut b = bed(room(-2.0, 8.0, -3.0, 3.0), (-2.0, 8.0, -3.0, 3.0));
        assert!(b.send_waypoint(pose2d(4.0, 0.0)));
        for _ in 0..100 {
            b.step();
        }
        // 5.1 m beyond the area's edge at x = 7.65.
        assert!(!b.send_waypoint(pose2d(12.8, 0.0)));
        let r = drive(&mut b, &[], |_, _| {});
        assert!(r.waypoints.is_empty());
        for _ in 0..1000 {
            b.step();
        }
        let s = b.controller_status();
        assert!(s.reached && s.last_waypoint_dropped);
        assert_eq!(s.waypoint, Some(Vec2::new(4.0, 0.0)));
        assert!(b.pose().xy().distance(Vec2::new(4.0, 0.0)) < 0.4);
    }

    #[test]
    fn obstacle_beyond_the_sub_goal_does_not_stop_the_robot() {
        // A wall across the room 0.6 m beyond the waypoint: counted, it would block every path
        // (3 m long at scale 1) long before the robot gets there.
        let mut boxes = room(-2.0, 6.0, -3.0, 3.0);
        boxes.push(floor_box(3.15, 0.0, 0.1, 6.0, 1.0, 0.0));
        let mut b = bed(boxes, (-2.0, 6.0, -3.0, 3.0));
        let r = drive(&mut b, &[(2.5, 0.0)], |_, _| {});
        let w = &r.waypoints[0];
        assert_eq!(w.outcome, Outcome::Reached, "{w:?}");
        assert!(w.distance_to_request_m < 0.4, "{w:?}");
        assert!(w.time_s < 6.0, "{w:?}");
    }
}
