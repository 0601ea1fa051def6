//! Routes and legs: a shortest-path field from the robot over the obstacle grid's traversable cells
//! minus the keep-outs (Dijkstra, 8-connected), the route to any cell, and the route cut into legs
//! the waypoint converter accepts (each waypoint a traversable point at most `leg_length_m` along
//! the route, the straight move to it clear and out of every keep-out).
//!
//! Off the traversable area the route may only skirt it (`max_off_area_m`): the scan has not seen
//! every wall, and a wall the lidar never saw is free space in the obstacle grid, but it is never
//! in the area (the platform's area keeps its clearance from every box), so the area's own gaps
//! are where the doors are. A route through an unseen wall sends the robot into it, where the
//! local planner stops it for good.
//!
//! Why legs: the converter accepts any waypoint within 5 m of the traversable area, but the local
//! planner only looks 3 m ahead and stops for good behind clutter ("setting the waypoint too far
//! can cause the vehicle to stuck at a dead end", cmu-platform.md 2.1), and a keep-out is only
//! honoured if the path is chosen for it.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::geometry::{KeepOut, Segment2, Vec2};

use super::model::segment_enters;
use super::occupancy::ObstacleGrid;

/// Costs of the route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteParams {
    /// Cells closer than this to an obstacle are impassable (the squeezed path clearance).
    pub min_clearance_m: f64,
    /// Cells closer than twice this cost extra (the unsqueezed path clearance).
    pub clearance_m: f64,
    /// Extra cost factor near obstacles.
    pub obstacle_cost: f64,
    /// Extra cost factor off the traversable area (the area is conservative, issue #15).
    pub off_area_cost: f64,
    /// Keep-outs are grown by this for the route.
    pub keep_out_margin_m: f64,
    /// Cells farther than this from every traversable cell are impassable (walls and furniture,
    /// seen or not); a robot standing farther out may move within its own distance.
    pub max_off_area_m: f64,
}

/// The shortest-path field from one start.
#[derive(Debug, Clone)]
pub struct RouteField {
    dist_m: Vec<f32>,
    parent: Vec<u32>,
    start: Option<usize>,
    /// Per cell: farther off the traversable area than the route may go.
    off_area: Vec<bool>,
}

#[derive(Clone, Copy, PartialEq)]
struct Entry(f32, u32);
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Whether `p` is inside a keep-out grown by `margin_m`.
pub fn in_keep_out(keep_outs: &[KeepOut], p: Vec2, margin_m: f64) -> bool {
    keep_outs.iter().any(|k| match k {
        KeepOut::Corridor {
            segment,
            half_width_m,
        } => segment.distance_to(p) <= half_width_m + margin_m,
        KeepOut::Zone { footprint } => footprint.distance_xy(p) <= margin_m,
    })
}

impl RouteField {
    /// Dijkstra from `start` over `grid`. A keep-out the robot stands in is left at 10 x cost; one
    /// whose margin it stands in keeps its core closed.
    pub fn new(grid: &ObstacleGrid, start: Vec2, keep_outs: &[KeepOut], p: &RouteParams) -> Self {
        let n = grid.side();
        let area_m = area_distance(grid);
        let mut f = RouteField {
            dist_m: vec![f32::INFINITY; n * n],
            parent: vec![u32::MAX; n * n],
            start: grid.index(start),
            off_area: vec![false; n * n],
        };
        let Some(s) = f.start else {
            return f;
        };
        let reach_m = p.max_off_area_m.max(area_m[s] as f64) as f32;
        for (o, &d) in f.off_area.iter_mut().zip(&area_m) {
            *o = d > reach_m;
        }
        // A keep-out whose margin the robot stands in is soft (10 x cost), so the robot may leave
        // it; its core stays closed unless the robot stands inside it (never cut through what it
        // was told to keep out of). The rest are closed with their margins.
        let (soft, blocking): (Vec<KeepOut>, Vec<KeepOut>) = keep_outs
            .iter()
            .copied()
            .partition(|k| in_keep_out(std::slice::from_ref(k), start, p.keep_out_margin_m));
        let closed_cores: Vec<KeepOut> = soft
            .iter()
            .filter(|k| !k.contains(start))
            .copied()
            .collect();
        // Per-cell step factor; infinity = impassable.
        let factor: Vec<f32> = (0..n * n)
            .map(|i| {
                let c = grid.centre(i);
                let clear = grid.clearance_at(i);
                if clear < p.min_clearance_m
                    || f.off_area[i]
                    || in_keep_out(&blocking, c, p.keep_out_margin_m)
                    || in_keep_out(&closed_cores, c, 0.0)
                {
                    return f32::INFINITY;
                }
                let mut k = 1.0;
                if clear < 2.0 * p.clearance_m {
                    k += p.obstacle_cost * (2.0 * p.clearance_m - clear) / (2.0 * p.clearance_m);
                }
                if !grid.traversable_at(i) {
                    k += p.off_area_cost;
                }
                if in_keep_out(&soft, c, p.keep_out_margin_m) {
                    k *= 10.0;
                }
                k as f32
            })
            .collect();
        let step = grid.step_m() as f32;
        let mut heap = BinaryHeap::new();
        f.dist_m[s] = 0.0;
        heap.push(Entry(0.0, s as u32));
        const NB: [(i32, i32, f32); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f32::consts::SQRT_2),
            (1, -1, std::f32::consts::SQRT_2),
            (-1, 1, std::f32::consts::SQRT_2),
            (-1, -1, std::f32::consts::SQRT_2),
        ];
        while let Some(Entry(d, u)) = heap.pop() {
            let u = u as usize;
            if d > f.dist_m[u] {
                continue;
            }
            let (ui, uj) = ((u % n) as i32, (u / n) as i32);
            for (di, dj, len) in NB {
                let (vi, vj) = (ui + di, uj + dj);
                if vi < 0 || vj < 0 || vi >= n as i32 || vj >= n as i32 {
                    continue;
                }
                let v = vj as usize * n + vi as usize;
                let k = factor[v];
                if !k.is_finite() {
                    continue;
                }
                let nd = d + step * len * k;
                if nd < f.dist_m[v] {
                    f.dist_m[v] = nd;
                    f.parent[v] = u as u32;
                    heap.push(Entry(nd, v as u32));
                }
            }
        }
        f
    }

    /// Whether `p` lies farther off the traversable area than a route may go (inside a wall or a
    /// piece of furniture, seen or not); off the grid nothing is known, so no.
    pub fn off_area(&self, grid: &ObstacleGrid, p: Vec2) -> bool {
        grid.index(p).is_some_and(|i| self.off_area[i])
    }

    /// Route cost to the cell of `p` (m, weighted), infinity when unreachable or off the grid.
    pub fn cost(&self, grid: &ObstacleGrid, p: Vec2) -> f64 {
        grid.index(p)
            .map_or(f64::INFINITY, |i| self.dist_m[i] as f64)
    }

    /// The route's cell centres from the start to the cell of `p` (empty when unreachable).
    pub fn route(&self, grid: &ObstacleGrid, p: Vec2) -> Vec<Vec2> {
        let Some(mut i) = grid.index(p) else {
            return Vec::new();
        };
        if !self.dist_m[i].is_finite() {
            return Vec::new();
        }
        let mut out = vec![grid.centre(i)];
        while Some(i) != self.start {
            let pi = self.parent[i];
            if pi == u32::MAX {
                break;
            }
            i = pi as usize;
            out.push(grid.centre(i));
        }
        out.reverse();
        out
    }

    /// The last route point before `p` at least `back_m` from it (the approach direction).
    pub fn approach_from(&self, grid: &ObstacleGrid, p: Vec2, back_m: f64) -> Option<Vec2> {
        let mut i = grid.index(p)?;
        if !self.dist_m[i].is_finite() {
            return None;
        }
        loop {
            let c = grid.centre(i);
            if c.distance(p) >= back_m || Some(i) == self.start {
                return Some(c);
            }
            let pi = self.parent[i];
            if pi == u32::MAX {
                return Some(c);
            }
            i = pi as usize;
        }
    }
}

/// Distance from each cell's centre to the nearest traversable cell's centre (m; a two-pass
/// chamfer transform, within 8% of Euclidean), infinity on a grid without traversable cells.
fn area_distance(grid: &ObstacleGrid) -> Vec<f32> {
    let n = grid.side();
    let step = grid.step_m() as f32;
    let diag = step * std::f32::consts::SQRT_2;
    let mut d: Vec<f32> = (0..n * n)
        .map(|i| {
            if grid.traversable_at(i) {
                0.0
            } else {
                f32::INFINITY
            }
        })
        .collect();
    let relax = |d: &mut Vec<f32>, i: usize, j: usize, di: i64, dj: i64, w: f32| {
        let (a, b) = (i as i64 + di, j as i64 + dj);
        if a >= 0 && b >= 0 && a < n as i64 && b < n as i64 {
            let v = d[b as usize * n + a as usize] + w;
            let u = &mut d[j * n + i];
            if v < *u {
                *u = v;
            }
        }
    };
    for j in 0..n {
        for i in 0..n {
            relax(&mut d, i, j, -1, 0, step);
            relax(&mut d, i, j, 0, -1, step);
            relax(&mut d, i, j, -1, -1, diag);
            relax(&mut d, i, j, 1, -1, diag);
        }
    }
    for j in (0..n).rev() {
        for i in (0..n).rev() {
            relax(&mut d, i, j, 1, 0, step);
            relax(&mut d, i, j, 0, 1, step);
            relax(&mut d, i, j, 1, 1, diag);
            relax(&mut d, i, j, -1, 1, diag);
        }
    }
    d
}

/// Cut `route` (start first) into leg end points: each at most `leg_length_m` along the route from
/// the previous one, the straight move to it keeping `clearance_m` from obstacles, on or near the
/// traversable area (`field`'s reach: the converter chases its sub-goal in a straight line, and
/// an unseen wall is no obstacle in the grid) and out of the keep-outs. The route's own end is not
/// included (the caller's final waypoint follows).
pub fn split_legs(
    grid: &ObstacleGrid,
    field: &RouteField,
    route: &[Vec2],
    leg_length_m: f64,
    clearance_m: f64,
    keep_outs: &[KeepOut],
) -> Vec<Vec2> {
    let mut out = Vec::new();
    if route.len() < 2 {
        return out;
    }
    // Cumulative length along the route.
    let mut along = vec![0.0; route.len()];
    for i in 1..route.len() {
        along[i] = along[i - 1] + route[i].distance(route[i - 1]);
    }
    let clear_move = |a: Vec2, b: Vec2| {
        let s = Segment2::new(a, b);
        let n = (s.length() / (grid.step_m() * 0.5)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let q = a + (b - a) * (k as f64 / n as f64);
            grid.clearance(q) >= clearance_m && (k == 0 || !field.off_area(grid, q))
        }) && !keep_outs.iter().any(|k| segment_enters(k, s))
    };
    let last = route.len() - 1;
    let mut from = 0usize;
    loop {
        if along[last] - along[from] <= leg_length_m && clear_move(route[from], route[last]) {
            return out;
        }
        // The farthest route point within a leg that a straight move reaches.
        let mut best = from + 1;
        for k in (from + 1..=last).rev() {
            if along[k] - along[from] <= leg_length_m && clear_move(route[from], route[k]) {
                best = k;
                break;
            }
        }
        if best >= last {
            return out;
        }
        out.push(route[best]);
        from = best;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{OrientedBox, Vec3};
    use crate::motion::occupancy::GridParams;

    fn params() -> RouteParams {
        RouteParams {
            min_clearance_m: 0.225,
            clearance_m: 0.34,
            obstacle_cost: 2.0,
            off_area_cost: 3.0,
            keep_out_margin_m: 0.4,
            max_off_area_m: 0.3,
        }
    }

    /// A 10 m x 10 m floor with a wall from y = -3 to 3 at x = 5.
    fn walled() -> ObstacleGrid {
        let wall = (-30..=30)
            .flat_map(|j| (0..5).map(move |k| [5.0f32, j as f32 * 0.1, 0.3 + k as f32 * 0.1]));
        let floor = (0..200)
            .flat_map(|i| (0..200).map(move |j| Vec2::new(i as f64 * 0.05, j as f64 * 0.05 - 5.0)));
        let gp = GridParams {
            half_extent_m: 6.0,
            ..GridParams::default()
        };
        ObstacleGrid::from_points(Vec2::new(5.0, 0.0), &gp, 0.0, wall, floor)
    }

    #[test]
    fn route_goes_round_the_wall_and_legs_keep_clear() {
        let g = walled();
        let f = RouteField::new(&g, Vec2::new(2.0, 0.0), &[], &params());
        let r = f.route(&g, Vec2::new(8.0, 0.0));
        assert!(!r.is_empty());
        assert!(
            r.iter().any(|p| p.y.abs() > 3.0),
            "the route passes an end of the wall"
        );
        assert!(f.cost(&g, Vec2::new(8.0, 0.0)) > 8.0);
        let legs = split_legs(&g, &f, &r, 3.0, 0.3, &[]);
        assert!(legs.len() >= 2, "{legs:?}");
        let mut prev = Vec2::new(2.0, 0.0);
        for l in legs.iter().chain([&Vec2::new(8.0, 0.0)]) {
            assert!(prev.distance(*l) <= 3.2, "{prev:?} -> {l:?}");
            prev = *l;
        }
    }

    #[test]
    fn a_wall_the_scan_has_not_seen_is_routed_round_by_the_area_gap() {
        // No wall returns at all; the area has a band without points at x = 4.6..5.4, |y| < 3
        // (the wall and its clearance), open at both ends.
        let floor = (0..200)
            .flat_map(|i| (0..200).map(move |j| Vec2::new(i as f64 * 0.05, j as f64 * 0.05 - 5.0)))
            .filter(|p| !((4.6..5.4).contains(&p.x) && p.y.abs() < 3.0));
        let gp = GridParams {
            half_extent_m: 6.0,
            ..GridParams::default()
        };
        let g = ObstacleGrid::from_points(Vec2::new(5.0, 0.0), &gp, 0.0, [], floor);
        let f = RouteField::new(&g, Vec2::new(2.0, 0.0), &[], &params());
        let r = f.route(&g, Vec2::new(8.0, 0.0));
        // Within 0.3 m of the area's rows at |y| = 3 the corner may be cut.
        assert!(
            r.iter().any(|p| p.y.abs() > 2.65),
            "the route passes an end of the band: {r:?}"
        );
        assert!(f.off_area(&g, Vec2::new(5.0, 0.0)));
        let legs = split_legs(&g, &f, &r, 3.0, 0.3, &[]);
        let mut prev = Vec2::new(2.0, 0.0);
        for l in legs.iter().chain([&Vec2::new(8.0, 0.0)]) {
            let s = Segment2::new(prev, *l);
            assert!(
                (0..=20).all(|k| !f.off_area(&g, s.a + (s.b - s.a) * (k as f64 / 20.0))),
                "{prev:?} -> {l:?} crosses the band"
            );
            prev = *l;
        }
        // A robot standing inside the band may leave it.
        let inside = RouteField::new(&g, Vec2::new(5.0, 0.0), &[], &params());
        assert!(inside.cost(&g, Vec2::new(2.0, 0.0)).is_finite());
    }

    #[test]
    fn a_corridor_keep_out_closes_the_short_way() {
        let g = walled();
        let open = RouteField::new(&g, Vec2::new(2.0, 0.0), &[], &params());
        let keep = [KeepOut::Corridor {
            segment: Segment2::new(Vec2::new(5.0, 3.0), Vec2::new(5.0, 5.0)),
            half_width_m: 0.5,
        }];
        let f = RouteField::new(&g, Vec2::new(2.0, 0.0), &keep, &params());
        let r = f.route(&g, Vec2::new(8.0, 0.0));
        assert!(r.iter().all(|p| !keep[0].contains(*p)));
        assert!(
            r.iter().any(|p| p.y < -3.0),
            "the route takes the other end"
        );
        assert!(f.cost(&g, Vec2::new(8.0, 0.0)) >= open.cost(&g, Vec2::new(8.0, 0.0)));
    }

    #[test]
    fn a_robot_in_a_keep_outs_margin_leaves_it_without_cutting_through() {
        // An open floor; a thin keep-out 0.2 m ahead of the robot, closed to the floor's edge at
        // y = -5 and open past y = 4. Through it at 10 x cost is cheaper than round it.
        let floor = (0..200)
            .flat_map(|i| (0..200).map(move |j| Vec2::new(i as f64 * 0.05, j as f64 * 0.05 - 5.0)));
        let gp = GridParams {
            half_extent_m: 6.0,
            ..GridParams::default()
        };
        let g = ObstacleGrid::from_points(Vec2::new(5.0, 0.0), &gp, 0.0, [], floor);
        let zone = OrientedBox::new(Vec3::new(2.45, -0.75, 0.5), Vec3::new(0.1, 9.5, 1.0), 0.0);
        let keep = [KeepOut::near(&zone, 0.0)];
        let (start, goal) = (Vec2::new(2.2, 0.0), Vec2::new(4.0, 0.0));
        assert!(in_keep_out(&keep, start, params().keep_out_margin_m) && !keep[0].contains(start));
        let f = RouteField::new(&g, start, &keep, &params());
        let r = f.route(&g, goal);
        assert!(!r.is_empty(), "a way round");
        assert!(r.iter().all(|p| !keep[0].contains(*p)), "{r:?}");
        assert!(r.iter().any(|p| p.y > 4.0), "round the open end: {r:?}");
        // Standing inside it, the robot may cross it.
        let inside = RouteField::new(&g, Vec2::new(2.45, 0.0), &keep, &params());
        assert!(inside.cost(&g, goal).is_finite());
        assert!(inside.cost(&g, goal) < f.cost(&g, goal));
    }
}
