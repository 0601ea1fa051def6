//! The waypoint converter: `/way_point_with_heading` (Pose2D) in, the local planner's goal
//! (`/way_point`) and speed (`/speed`) out, as the challenge's `waypointConverter` does with its
//! launch parameters (cmu-platform.md 2.1).
//!
//! - On receipt: a waypoint whose nearest traversable point is more than `adjDisThre` 5.0 m away is
//!   dropped and the previous goal stays; otherwise it pre-empts the old goal. The heading is
//!   ignored (`yawConfig -1`).
//! - At 5 Hz ([`WaypointConverter::cycle`]): within 0.15 m of the current target the waypoint is
//!   *reached* (latched): the target becomes 0.5 m ahead of the robot and the speed 0, so the robot
//!   parks. Within 5.0 m it is *adjusting* (latched): the target is the traversable point within
//!   2.5 m of the robot nearest the requested waypoint, pushed 0.2 m further from the waypoint.
//!
//! The reached test measures the distance to the *current* target (the request until the first
//! adjustment, then the adjusted sub-goal), so a request inside furniture ends reached at its
//! parking spot rather than chased for ever (cmu-platform.md 2.5: "the converter declares arrival
//! at 0.15 m from its (possibly adjusted) target").
//!
//! The traversable area is indexed by a [`TraversableGrid`] (a uniform bucket grid), because it is
//! large: a 0.05 m lattice over a whole apartment.

use crate::contract::Pose2D;
use crate::geometry::{Pose, Vec2};

/// Converter parameters; defaults are `waypoint_converter.launch` of the challenge.
#[derive(Debug, Clone, PartialEq)]
pub struct ConverterParams {
    /// Reached when the robot is this close to the current target (`waypointXYRadius 0.15`).
    pub waypoint_xy_radius_m: f64,
    /// After arrival the target is projected this far ahead of the robot (`waypointProjDis 0.5`).
    pub waypoint_proj_dis_m: f64,
    /// Rate of the pose callback that updates the target (`frameRate 5.0`).
    pub frame_rate_hz: f64,
    /// Reject waypoints away from the traversable area (`checkTravArea true`).
    pub check_trav_area: bool,
    /// Move waypoints into the traversable area (`waypointTravAdj true`).
    pub waypoint_trav_adj: bool,
    /// Acceptance distance to the area, and the adjusting radius, when adjusting (`adjDisThre 5.0`).
    pub adj_dis_thre_m: f64,
    /// Traversable points are searched this close to the robot (`searchDisThre 2.5`).
    pub search_dis_thre_m: f64,
    /// Acceptance distance when not adjusting (`travDisThre 0.1`).
    pub trav_dis_thre_m: f64,
    /// The adjusted target is pushed this far beyond the traversable point (`extDis 0.2`).
    pub ext_dis_m: f64,
    /// `/speed` while navigating (`speed 1.0`).
    pub speed: f64,
    /// Bucket edge of the traversable-point grid (an implementation choice, not a platform value).
    pub grid_cell_m: f64,
}

impl Default for ConverterParams {
    fn default() -> Self {
        Self {
            waypoint_xy_radius_m: 0.15,
            waypoint_proj_dis_m: 0.5,
            frame_rate_hz: 5.0,
            check_trav_area: true,
            waypoint_trav_adj: true,
            adj_dis_thre_m: 5.0,
            search_dis_thre_m: 2.5,
            trav_dis_thre_m: 0.1,
            ext_dis_m: 0.2,
            speed: 1.0,
            grid_cell_m: 0.5,
        }
    }
}

/// A uniform bucket grid over the traversable points for nearest-point queries.
#[derive(Debug, Clone, Default)]
pub struct TraversableGrid {
    cell_m: f64,
    x0_m: f64,
    y0_m: f64,
    nx: i64,
    ny: i64,
    /// Start of each cell's run in `points` (length nx*ny+1), points sorted by cell.
    starts: Vec<usize>,
    points: Vec<Vec2>,
}

impl TraversableGrid {
    /// Index `points` in buckets of `cell_m`.
    pub fn new(points: Vec<Vec2>, cell_m: f64) -> Self {
        let finite: Vec<Vec2> = points
            .into_iter()
            .filter(|p| p.x.is_finite() && p.y.is_finite())
            .collect();
        if finite.is_empty() {
            return Self {
                cell_m,
                ..Self::default()
            };
        }
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in &finite {
            x0 = x0.min(p.x);
            y0 = y0.min(p.y);
            x1 = x1.max(p.x);
            y1 = y1.max(p.y);
        }
        let nx = ((x1 - x0) / cell_m).floor() as i64 + 1;
        let ny = ((y1 - y0) / cell_m).floor() as i64 + 1;
        let cell_of = |p: &Vec2| {
            let ix = ((p.x - x0) / cell_m).floor() as i64;
            let iy = ((p.y - y0) / cell_m).floor() as i64;
            (ix.clamp(0, nx - 1) * ny + iy.clamp(0, ny - 1)) as usize
        };
        let mut keyed: Vec<(usize, Vec2)> = finite.iter().map(|p| (cell_of(p), *p)).collect();
        // Stable sort keeps the input order within a cell, so ties resolve deterministically.
        keyed.sort_by_key(|(c, _)| *c);
        let mut starts = vec![0usize; (nx * ny) as usize + 1];
        for (c, _) in &keyed {
            starts[c + 1] += 1;
        }
        for i in 1..starts.len() {
            starts[i] += starts[i - 1];
        }
        Self {
            cell_m,
            x0_m: x0,
            y0_m: y0,
            nx,
            ny,
            starts,
            points: keyed.into_iter().map(|(_, p)| p).collect(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    fn cell_points(&self, ix: i64, iy: i64) -> &[Vec2] {
        let c = (ix * self.ny + iy) as usize;
        &self.points[self.starts[c]..self.starts[c + 1]]
    }

    /// Squared distance from `q` to the nearest point of cell (ix, iy)'s square.
    fn cell_dist2(&self, ix: i64, iy: i64, q: Vec2) -> f64 {
        let lo_x = self.x0_m + ix as f64 * self.cell_m;
        let lo_y = self.y0_m + iy as f64 * self.cell_m;
        let dx = (lo_x - q.x).max(0.0).max(q.x - (lo_x + self.cell_m));
        let dy = (lo_y - q.y).max(0.0).max(q.y - (lo_y + self.cell_m));
        dx * dx + dy * dy
    }

    /// The traversable point nearest `query` among those within `radius_m` of `centre`
    /// (`centre = query` and a large radius gives the plain nearest point).
    pub fn nearest_within(&self, query: Vec2, centre: Vec2, radius_m: f64) -> Option<Vec2> {
        if self.points.is_empty() || !radius_m.is_finite() {
            return None;
        }
        let r2 = radius_m * radius_m;
        let to_ix = |x: f64| (((x - self.x0_m) / self.cell_m).floor() as i64).clamp(0, self.nx - 1);
        let to_iy = |y: f64| (((y - self.y0_m) / self.cell_m).floor() as i64).clamp(0, self.ny - 1);
        let (ix0, ix1) = (to_ix(centre.x - radius_m), to_ix(centre.x + radius_m));
        let (iy0, iy1) = (to_iy(centre.y - radius_m), to_iy(centre.y + radius_m));
        // Visit candidate cells nearest-to-query first so the bound prunes most of them.
        let mut cells: Vec<(f64, i64, i64)> = Vec::new();
        for ix in ix0..=ix1 {
            for iy in iy0..=iy1 {
                if self.cell_dist2(ix, iy, centre) <= r2 {
                    cells.push((self.cell_dist2(ix, iy, query), ix, iy));
                }
            }
        }
        cells.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut best: Option<(f64, Vec2)> = None;
        for (d2_cell, ix, iy) in cells {
            if best.is_some_and(|(d2, _)| d2_cell > d2) {
                break;
            }
            for p in self.cell_points(ix, iy) {
                let dc = *p - centre;
                if dc.dot(dc) > r2 {
                    continue;
                }
                let dq = *p - query;
                let d2 = dq.dot(dq);
                if best.is_none_or(|(b, _)| d2 < b) {
                    best = Some((d2, *p));
                }
            }
        }
        best.map(|(_, p)| p)
    }

    /// Distance from `query` to the nearest traversable point, if it is within `max_m`.
    pub fn nearest_distance(&self, query: Vec2, max_m: f64) -> Option<f64> {
        self.nearest_within(query, query, max_m)
            .map(|p| p.distance(query))
    }
}

/// The converter's state.
#[derive(Debug, Clone)]
pub struct WaypointConverter {
    pub params: ConverterParams,
    grid: TraversableGrid,
    /// The accepted request (heading ignored).
    waypoint: Option<Vec2>,
    /// What the reached test measures against: the request until the first adjustment.
    target: Option<Vec2>,
    /// The last `/way_point` published at the 5 Hz cycle.
    published: Option<Vec2>,
    speed: f64,
    reached: bool,
    adjusting: bool,
    dropped: usize,
    last_dropped: bool,
}

impl WaypointConverter {
    pub fn new(traversable: Vec<Vec2>, params: ConverterParams) -> Self {
        let grid = TraversableGrid::new(traversable, params.grid_cell_m);
        Self {
            params,
            grid,
            waypoint: None,
            target: None,
            published: None,
            speed: 0.0,
            reached: false,
            adjusting: false,
            dropped: 0,
            last_dropped: false,
        }
    }

    /// A Pose2D arrives. Returns false when it was dropped (too far from the traversable area);
    /// the previous goal then stays. With no traversable area at all every waypoint is accepted
    /// and none is adjusted (a scene without an area has nothing to check against).
    pub fn receive(&mut self, waypoint: Pose2D) -> bool {
        let w = Vec2::new(waypoint.x, waypoint.y);
        if !w.x.is_finite() || !w.y.is_finite() {
            self.dropped += 1;
            self.last_dropped = true;
            return false;
        }
        if self.params.check_trav_area && !self.grid.is_empty() {
            let threshold = if self.params.waypoint_trav_adj {
                self.params.adj_dis_thre_m
            } else {
                self.params.trav_dis_thre_m
            };
            if self.grid.nearest_distance(w, threshold).is_none() {
                tracing::info!(x = w.x, y = w.y, "waypoint not in traversable area, skip");
                self.dropped += 1;
                self.last_dropped = true;
                return false;
            }
        }
        self.waypoint = Some(w);
        self.target = Some(w);
        self.reached = false;
        self.adjusting = false;
        self.last_dropped = false;
        true
    }

    /// The 5 Hz pose callback: update reached/adjusting and publish target and speed.
    pub fn cycle(&mut self, pose: &Pose) {
        let (Some(w), Some(target)) = (self.waypoint, self.target) else {
            return;
        };
        let robot = pose.xy();
        let d = robot.distance(target);
        if d < self.params.waypoint_xy_radius_m {
            self.reached = true;
        }
        if d < self.params.adj_dis_thre_m {
            self.adjusting = true;
        }
        if self.reached {
            // yawConfig -1: project 0.5 m along the current yaw and stop (the robot parks).
            let ahead = Vec2::new(pose.yaw_rad.cos(), pose.yaw_rad.sin());
            self.target = Some(robot + ahead * self.params.waypoint_proj_dis_m);
            self.speed = 0.0;
        } else {
            if self.adjusting
                && self.params.waypoint_trav_adj
                && let Some(p) = self
                    .grid
                    .nearest_within(w, robot, self.params.search_dis_thre_m)
            {
                let away = p - w;
                let n = away.norm();
                // The platform divides by n unguarded (NaN when the point is the waypoint);
                // here a coincident point is taken as it is.
                let pushed = if n > 1e-9 {
                    p + away * (self.params.ext_dis_m / n)
                } else {
                    p
                };
                self.target = Some(pushed);
            }
            self.speed = self.params.speed;
        }
        self.published = self.target;
    }

    /// The goal the local planner sees (`/way_point`), once a waypoint has been accepted.
    pub fn published_target(&self) -> Option<Vec2> {
        self.published
    }
    /// The accepted request, if any.
    pub fn waypoint(&self) -> Option<Vec2> {
        self.waypoint
    }
    /// `/speed`: 1.0 while navigating, 0 after arrival.
    pub fn speed(&self) -> f64 {
        self.speed
    }
    pub fn reached(&self) -> bool {
        self.reached
    }
    pub fn adjusting(&self) -> bool {
        self.adjusting
    }
    /// How many requests were dropped so far, and whether the latest one was.
    pub fn dropped(&self) -> (usize, bool) {
        (self.dropped, self.last_dropped)
    }
    pub fn grid(&self) -> &TraversableGrid {
        &self.grid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 0.05 m lattice over [x0, x1] x [y0, y1].
    fn lattice(x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<Vec2> {
        let mut v = Vec::new();
        let nx = ((x1 - x0) / 0.05).round() as i64;
        let ny = ((y1 - y0) / 0.05).round() as i64;
        for i in 0..=nx {
            for j in 0..=ny {
                v.push(Vec2::new(x0 + i as f64 * 0.05, y0 + j as f64 * 0.05));
            }
        }
        v
    }

    fn brute_nearest(points: &[Vec2], q: Vec2, c: Vec2, r: f64) -> Option<Vec2> {
        points
            .iter()
            .filter(|p| p.distance(c) <= r)
            .min_by(|a, b| a.distance(q).total_cmp(&b.distance(q)))
            .copied()
    }

    #[test]
    fn grid_nearest_matches_brute_force() {
        let mut pts = lattice(-3.0, 3.0, -2.0, 2.0);
        pts.retain(|p| !(p.x > 0.5 && p.x < 1.5 && p.y.abs() < 1.0)); // a hole: a table
        let grid = TraversableGrid::new(pts.clone(), 0.5);
        for (q, c, r) in [
            (Vec2::new(1.0, 0.0), Vec2::new(-1.0, 0.3), 2.5),
            (Vec2::new(9.0, 9.0), Vec2::new(0.0, 0.0), 1.0),
            (Vec2::new(1.1, 0.2), Vec2::new(1.1, 0.2), 5.0),
            (Vec2::new(-2.0, 1.0), Vec2::new(2.9, -1.9), 0.3),
        ] {
            let got = grid.nearest_within(q, c, r);
            let want = brute_nearest(&pts, q, c, r);
            match (got, want) {
                (Some(g), Some(w)) => assert!((g.distance(q) - w.distance(q)).abs() < 1e-12),
                (None, None) => {}
                other => panic!("mismatch {other:?}"),
            }
        }
    }

    fn pose(x: f64, y: f64, yaw: f64) -> Pose {
        Pose::new(x, y, 0.75, yaw)
    }

    fn wp(x: f64, y: f64) -> Pose2D {
        Pose2D { x, y, theta: 0.0 }
    }

    #[test]
    fn waypoint_far_from_area_is_dropped_and_previous_goal_kept() {
        let mut c =
            WaypointConverter::new(lattice(-2.0, 2.0, -2.0, 2.0), ConverterParams::default());
        assert!(c.receive(wp(1.0, 1.0)));
        c.cycle(&pose(0.0, 0.0, 0.0));
        let before = c.published_target();
        assert!(!c.receive(wp(8.0, 0.0)), "6 m from the area: dropped");
        c.cycle(&pose(0.0, 0.0, 0.0));
        assert_eq!(c.waypoint(), Some(Vec2::new(1.0, 1.0)));
        assert_eq!(c.published_target(), before);
        assert_eq!(c.dropped(), (1, true));
        // 4.9 m outside is still accepted.
        assert!(c.receive(wp(6.9, 0.0)));
    }

    #[test]
    fn waypoint_inside_obstacle_becomes_nearest_point_pushed_back() {
        // Area with a hole (a table) over x in (1, 2).
        let mut pts = lattice(-2.0, 4.0, -2.0, 2.0);
        pts.retain(|p| !(p.x > 1.0 + 1e-9 && p.x < 2.0 - 1e-9 && p.y.abs() < 1.0));
        let mut c = WaypointConverter::new(pts, ConverterParams::default());
        assert!(c.receive(wp(1.4, 0.0)));
        c.cycle(&pose(0.0, 0.0, 0.0));
        assert!(c.adjusting());
        // Nearest traversable point to (1.4, 0) within 2.5 m of the robot: (1.0, 0), pushed 0.2 m
        // away from the waypoint: (0.8, 0).
        let t = c.published_target().unwrap();
        assert!(t.distance(Vec2::new(0.8, 0.0)) < 1e-9, "{t:?}");
        assert_eq!(c.speed(), 1.0);
        // Arrive: reached latches, the target goes 0.5 m ahead and the speed to 0.
        c.cycle(&pose(0.7, 0.05, 0.0));
        assert!(c.reached());
        assert_eq!(c.speed(), 0.0);
        let t = c.published_target().unwrap();
        assert!(t.distance(Vec2::new(1.2, 0.05)) < 1e-9);
        c.cycle(&pose(0.0, 0.0, 0.0));
        assert!(c.reached(), "reached is latched");
    }

    #[test]
    fn far_waypoint_is_chased_directly_until_within_adjusting_distance() {
        let mut c =
            WaypointConverter::new(lattice(-1.0, 10.0, -1.0, 1.0), ConverterParams::default());
        assert!(c.receive(wp(8.0, 0.0)));
        c.cycle(&pose(0.0, 0.0, 0.0));
        assert!(!c.adjusting());
        assert_eq!(c.published_target(), Some(Vec2::new(8.0, 0.0)));
        c.cycle(&pose(3.51, 0.0, 0.0));
        assert!(c.adjusting());
        // Search disc of 2.5 m around the robot: the point nearest (8, 0) is (6.0, 0), pushed
        // 0.2 m away from the waypoint.
        let t = c.published_target().unwrap();
        assert!(t.distance(Vec2::new(5.8, 0.0)) < 1e-9, "{t:?}");
    }
}
