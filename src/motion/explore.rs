//! Frontier exploration over what the server has seen (pure: values in, values out).
//!
//! A [`CoverageMap`] is a grid over the platform's traversable area (the whole-scene area arrives
//! from the start, cmu-platform.md section 1: `/traversable_area`). A traversable cell is *seen* once
//! some pose on the robot's path had it within [`ExploreParams::view_range_m`] and in line of sight
//! at sensor height; line of sight is blocked by *occluder* cells, marked from terrain-map returns
//! whose height above ground lies in the sensor-height band. Only what the server receives is used
//! (odometry poses, the terrain map, the traversable area): never the scene (invariant 6).
//!
//! A *frontier* is a cluster of unseen traversable cells next to seen ones. [`CoverageMap::choose`]
//! picks the frontier with the most expected new coverage (unseen traversable cells in view from it,
//! through the occluders known so far) over travel cost (a shortest path through traversable cells
//! that stays out of every keep-out), and returns the path as legs the waypoint converter accepts.
//!
//! ```
//! use embodied_nav_mcp::geometry::Vec2;
//! use embodied_nav_mcp::motion::explore::{CoverageMap, ExploreParams};
//! // A 10 m x 2 m corridor, seen from its west end only.
//! let pts = (0..200).flat_map(|i| (0..40).map(move |j| Vec2::new(i as f64 * 0.05, j as f64 * 0.05)));
//! let mut map = CoverageMap::new(pts, ExploreParams::default());
//! map.observe(Vec2::new(0.5, 1.0));
//! let c = map.choose(Vec2::new(0.5, 1.0), &[], &[]).expect("a frontier to the east");
//! assert!(c.goal.x > 4.0 && c.goal.x < 6.5);
//! ```

use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

use crate::geometry::{KeepOut, Vec2};

/// Thresholds of exploration; the configuration's `[explore]` section. Defaults: the coverage
/// criterion of issue #6 (5 m, line of sight at sensor height) and the converter's leg length
/// (cmu-platform.md: waypoints within ~2-3 m); the rest are ours.
#[derive(
    Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(default, deny_unknown_fields)]
pub struct ExploreParams {
    /// Edge of a coverage cell (m). 0.25: ours.
    pub cell_m: f64,
    /// A cell within this horizontal distance of a pose, in line of sight, is seen (m). 5: issue
    /// #6's coverage criterion.
    pub view_range_m: f64,
    /// Terrain returns this high above ground or higher occlude the sensor-height line of sight (m):
    /// a little under the 0.75 m sensor height (`vehicleHeight`). 0.5.
    pub occluder_min_m: f64,
    /// ... and at most this high (m): above it, a return (a wall-mounted TV) leaves the ray free.
    /// 1.0: ours.
    pub occluder_max_m: f64,
    /// Frontier clusters smaller than this many cells are dropped before their gain is judged.
    /// 1: ours. A doorway's frontier is only as wide as the strip of traversable points the
    /// clearance (0.34 m each side) leaves in it, one or two cells; a larger floor here dropped
    /// the one way into the next room (issue #17). Noise is judged by [`Self::min_gain_m2`].
    pub frontier_min_cells: usize,
    /// Legs of a path are at most this long (m): the converter re-plans within 2.5 m of the robot
    /// (`searchDisThre 2.5`).
    pub leg_m: f64,
    /// Added to every path length in the score, so a frontier under the robot's feet does not win
    /// by division by almost nothing (m). 1.0: ours.
    pub travel_cost_offset_m: f64,
    /// A frontier expected to add less than this much seen area is not worth the drive (m^2). 1.0:
    /// ours.
    pub min_gain_m2: f64,
    /// A goal that failed (stalled, unreachable) excludes frontier goals within this radius (m).
    /// 1.0: ours.
    pub failed_goal_radius_m: f64,
    /// Frontier visits per explore call (the step budget). 3: ours.
    pub max_steps: u32,
    /// Platform time one explore call may use (s). 120: ours.
    pub call_budget_s: f64,
    /// Coverage plateau: the call stops when the last visit added less than this (m^2). 0.5: ours.
    pub plateau_gain_m2: f64,
    /// Refresh the coverage after moving this far (m): the camera and lidar see all round. 0.25:
    /// one coverage cell.
    pub observe_step_m: f64,
    /// Arrival at an intermediate leg of a path (m): the next leg is sent from this close. 1.0:
    /// ours.
    pub leg_tolerance_m: f64,
}

impl Default for ExploreParams {
    fn default() -> Self {
        Self {
            cell_m: 0.25,
            view_range_m: 5.0,
            occluder_min_m: 0.5,
            occluder_max_m: 1.0,
            frontier_min_cells: 1,
            leg_m: 2.5,
            travel_cost_offset_m: 1.0,
            min_gain_m2: 1.0,
            failed_goal_radius_m: 1.0,
            max_steps: 3,
            call_budget_s: 120.0,
            plateau_gain_m2: 0.5,
            observe_step_m: 0.25,
            leg_tolerance_m: 1.0,
        }
    }
}

/// A frontier chosen to visit.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontierChoice {
    /// The traversable point to drive to (a cell centre of the frontier).
    pub goal: Vec2,
    /// Waypoints along the shortest traversable path, each at most `leg_m` after the previous; the
    /// last is `goal`.
    pub legs: Vec<Vec2>,
    /// Expected new seen area from the goal (m^2).
    pub gain_m2: f64,
    /// Path length (m).
    pub cost_m: f64,
    /// Frontiers that were candidates (for diagnostics).
    pub frontiers: usize,
}

/// Why a frontier cluster was or was not a candidate ([`CoverageMap::candidates`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// A candidate: reachable, away from failed goals, enough expected gain.
    Kept,
    /// No cell of the cluster is reachable outside the keep-outs.
    Unreachable,
    /// Its goal lies within `failed_goal_radius_m` of a goal that failed.
    NearFailedGoal,
    /// Less than `min_gain_m2` of unseen area in view from its goal.
    SmallGain,
}

/// A frontier cluster as judged from one pose.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontierCandidate {
    /// Unseen cells in the cluster.
    pub cells: usize,
    pub centroid: Vec2,
    /// The goal cell (index, centre), when some cell is reachable.
    goal: Option<(usize, Vec2)>,
    /// Path length to the goal (m); infinite when unreachable.
    pub cost_m: f64,
    /// Expected new seen area from the goal (m^2).
    pub gain_m2: f64,
    pub verdict: Verdict,
}

impl FrontierCandidate {
    /// The goal's centre, when some cell of the cluster is reachable.
    pub fn goal(&self) -> Option<Vec2> {
        self.goal.map(|(_, p)| p)
    }
}

/// Seen area figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coverage {
    pub seen_m2: f64,
    pub traversable_m2: f64,
}

impl Coverage {
    pub fn fraction(&self) -> f64 {
        if self.traversable_m2 > 0.0 {
            self.seen_m2 / self.traversable_m2
        } else {
            0.0
        }
    }
}

/// The coverage grid.
#[derive(Debug, Clone)]
pub struct CoverageMap {
    params: ExploreParams,
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    traversable: Vec<bool>,
    seen: Vec<bool>,
    occluder: Vec<bool>,
    traversable_cells: usize,
    seen_cells: usize,
    /// Per cell: traversable with a non-traversable 8-neighbour (the area's rim). A cell is
    /// traversable when any platform point lies in it, so a rim cell may be mostly wall or jamb.
    rim: Vec<bool>,
}

/// Dijkstra's queue entry (min-heap on cost).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    cost: f64,
    cell: usize,
}
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        o.cost.total_cmp(&self.cost).then(o.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl CoverageMap {
    /// A grid over `traversable` points (the platform's area), nothing seen yet.
    pub fn new(traversable: impl IntoIterator<Item = Vec2>, params: ExploreParams) -> Self {
        let pts: Vec<Vec2> = traversable
            .into_iter()
            .filter(|p| p.x.is_finite() && p.y.is_finite())
            .collect();
        let cell = params.cell_m;
        let (mut lo, mut hi) = (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN));
        for p in &pts {
            lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        if pts.is_empty() {
            lo = Vec2::new(0.0, 0.0);
            hi = lo;
        }
        // One cell of margin round the area, so every traversable cell has all eight neighbours.
        let x0 = ((lo.x / cell).floor() - 1.0) * cell;
        let y0 = ((lo.y / cell).floor() - 1.0) * cell;
        let nx = (((hi.x - x0) / cell).floor() as usize + 2).max(1);
        let ny = (((hi.y - y0) / cell).floor() as usize + 2).max(1);
        let mut m = CoverageMap {
            params,
            x0,
            y0,
            nx,
            ny,
            traversable: vec![false; nx * ny],
            seen: vec![false; nx * ny],
            occluder: vec![false; nx * ny],
            traversable_cells: 0,
            seen_cells: 0,
            rim: vec![false; nx * ny],
        };
        for p in &pts {
            if let Some(i) = m.index(*p)
                && !m.traversable[i]
            {
                m.traversable[i] = true;
                m.traversable_cells += 1;
            }
        }
        m.rim = (0..nx * ny)
            .map(|k| m.traversable[k] && m.neighbours(k).any(|(n, _)| !m.traversable[n]))
            .collect();
        m
    }

    pub fn params(&self) -> &ExploreParams {
        &self.params
    }

    pub fn is_empty(&self) -> bool {
        self.traversable_cells == 0
    }

    fn index(&self, p: Vec2) -> Option<usize> {
        let i = ((p.x - self.x0) / self.params.cell_m).floor();
        let j = ((p.y - self.y0) / self.params.cell_m).floor();
        if i < 0.0 || j < 0.0 || i >= self.nx as f64 || j >= self.ny as f64 {
            return None;
        }
        Some(j as usize * self.nx + i as usize)
    }

    fn centre(&self, k: usize) -> Vec2 {
        let (i, j) = (k % self.nx, k / self.nx);
        Vec2::new(
            self.x0 + (i as f64 + 0.5) * self.params.cell_m,
            self.y0 + (j as f64 + 0.5) * self.params.cell_m,
        )
    }

    fn cell_area_m2(&self) -> f64 {
        self.params.cell_m * self.params.cell_m
    }

    /// Whether `p` lies in a seen traversable cell.
    pub fn is_seen(&self, p: Vec2) -> bool {
        self.index(p).is_some_and(|k| self.seen[k])
    }

    /// Every cell that is traversable or an occluder: (centre, traversable, seen, occluder), for
    /// diagnostics (a rendering of the grid).
    pub fn cells(&self) -> impl Iterator<Item = (Vec2, bool, bool, bool)> + '_ {
        (0..self.traversable.len())
            .filter(|&k| self.traversable[k] || self.occluder[k])
            .map(|k| {
                (
                    self.centre(k),
                    self.traversable[k],
                    self.seen[k],
                    self.occluder[k],
                )
            })
    }

    /// Mark occluders from terrain returns: (x, y) and height above ground (m).
    pub fn mark_occluders(&mut self, returns: impl IntoIterator<Item = (Vec2, f64)>) {
        for (p, h) in returns {
            if h >= self.params.occluder_min_m
                && h <= self.params.occluder_max_m
                && let Some(k) = self.index(p)
            {
                self.occluder[k] = true;
            }
        }
    }

    /// Whether the segment from cell `a` to cell `b` crosses an occluder cell other than its ends.
    fn blocked(&self, from: Vec2, a: usize, b: usize) -> bool {
        let to = self.centre(b);
        let d = to - from;
        let len = d.norm();
        // Half-cell steps: no occluder cell is jumped over diagonally by more than a corner.
        let steps = (len / (self.params.cell_m * 0.5)).ceil() as usize;
        for s in 1..steps {
            let p = from + d * (s as f64 / steps as f64);
            if let Some(k) = self.index(p)
                && k != a
                && k != b
                && self.occluder[k]
            {
                return true;
            }
        }
        false
    }

    /// Traversable cells within view of `from` through the known occluders, as indices.
    fn visible_cells(&self, from: Vec2, unseen_only: bool) -> Vec<usize> {
        let Some(a) = self.index(from) else {
            return Vec::new();
        };
        let r = self.params.view_range_m;
        let c = self.params.cell_m;
        let (ilo, jlo) = (
            (((from.x - r - self.x0) / c).floor().max(0.0)) as usize,
            (((from.y - r - self.y0) / c).floor().max(0.0)) as usize,
        );
        let (ihi, jhi) = (
            (((from.x + r - self.x0) / c).ceil() as usize).min(self.nx - 1),
            (((from.y + r - self.y0) / c).ceil() as usize).min(self.ny - 1),
        );
        let mut out = Vec::new();
        for j in jlo..=jhi {
            for i in ilo..=ihi {
                let k = j * self.nx + i;
                if !self.traversable[k] || (unseen_only && self.seen[k]) {
                    continue;
                }
                if self.centre(k).distance(from) > r {
                    continue;
                }
                if !self.blocked(from, a, k) {
                    out.push(k);
                }
            }
        }
        out
    }

    /// Mark what is in view from `from`; returns the number of newly seen cells.
    pub fn observe(&mut self, from: Vec2) -> usize {
        let cells = self.visible_cells(from, true);
        for &k in &cells {
            self.seen[k] = true;
        }
        self.seen_cells += cells.len();
        cells.len()
    }

    pub fn coverage(&self) -> Coverage {
        Coverage {
            seen_m2: self.seen_cells as f64 * self.cell_area_m2(),
            traversable_m2: self.traversable_cells as f64 * self.cell_area_m2(),
        }
    }

    fn neighbours(&self, k: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (i, j) = ((k % self.nx) as i64, (k / self.nx) as i64);
        let c = self.params.cell_m;
        [
            (-1, 0),
            (1, 0),
            (0, -1),
            (0, 1),
            (-1, -1),
            (-1, 1),
            (1, -1),
            (1, 1),
        ]
        .into_iter()
        .filter_map(move |(di, dj): (i64, i64)| {
            let (a, b) = (i + di, j + dj);
            if a < 0 || b < 0 || a >= self.nx as i64 || b >= self.ny as i64 {
                return None;
            }
            let step = if di != 0 && dj != 0 {
                c * std::f64::consts::SQRT_2
            } else {
                c
            };
            Some((b as usize * self.nx + a as usize, step))
        })
    }

    /// Frontier clusters: unseen traversable cells with a seen traversable 8-neighbour (the
    /// route's own connectivity: a passage that runs diagonally across the grid touches the seen
    /// area only at a corner), grouped by 8-connectivity; clusters under `frontier_min_cells`
    /// dropped.
    fn frontiers(&self) -> Vec<Vec<usize>> {
        let is_frontier = |k: usize| {
            self.traversable[k]
                && !self.seen[k]
                && self
                    .neighbours(k)
                    .any(|(n, _)| self.traversable[n] && self.seen[n])
        };
        let mut visited = vec![false; self.traversable.len()];
        let mut out = Vec::new();
        for k in 0..self.traversable.len() {
            if visited[k] || !is_frontier(k) {
                continue;
            }
            let mut cluster = Vec::new();
            let mut queue = VecDeque::from([k]);
            visited[k] = true;
            while let Some(c) = queue.pop_front() {
                cluster.push(c);
                for (n, _) in self.neighbours(c) {
                    if !visited[n] && is_frontier(n) {
                        visited[n] = true;
                        queue.push_back(n);
                    }
                }
            }
            if cluster.len() >= self.params.frontier_min_cells {
                out.push(cluster);
            }
        }
        out
    }

    /// The traversable cell nearest `p` (the robot may stand just off the indexed area).
    fn nearest_traversable(&self, p: Vec2) -> Option<usize> {
        if let Some(k) = self.index(p)
            && self.traversable[k]
        {
            return Some(k);
        }
        (0..self.traversable.len())
            .filter(|&k| self.traversable[k])
            .min_by(|&a, &b| {
                self.centre(a)
                    .distance(p)
                    .total_cmp(&self.centre(b).distance(p))
            })
    }

    /// Shortest paths through traversable cells outside every keep-out (the start cell excepted:
    /// a robot inside a zone may leave it). Returns (cost, parent) per cell.
    fn shortest_paths(&self, start: usize, keep_outs: &[KeepOut]) -> (Vec<f64>, Vec<usize>) {
        let n = self.traversable.len();
        let passable: Vec<bool> = (0..n)
            .map(|k| {
                self.traversable[k]
                    && (k == start || !keep_outs.iter().any(|z| z.contains(self.centre(k))))
            })
            .collect();
        let mut cost = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        cost[start] = 0.0;
        heap.push(Entry {
            cost: 0.0,
            cell: start,
        });
        while let Some(Entry { cost: c, cell }) = heap.pop() {
            if c > cost[cell] {
                continue;
            }
            for (nb, step) in self.neighbours(cell) {
                if !passable[nb] {
                    continue;
                }
                let nc = c + step;
                if nc < cost[nb] {
                    cost[nb] = nc;
                    parent[nb] = cell;
                    heap.push(Entry { cost: nc, cell: nb });
                }
            }
        }
        (cost, parent)
    }

    /// Cut a cell path into legs, ending at the goal: each leg is a straight segment over
    /// traversable cells outside the keep-outs, at most `leg_m` long. A leg that cut a corner (a
    /// doorway entered at an angle) sends the local planner, which only looks a few metres ahead
    /// along its own straight-ish paths, into the wall beside the door: the robot stalled there
    /// (the apartment, issue #17).
    fn legs(&self, path: &[usize], keep_outs: &[KeepOut]) -> Vec<Vec2> {
        let mut out = Vec::new();
        let Some((&first, rest)) = path.split_first() else {
            return out;
        };
        let mut anchor = self.centre(first);
        let mut prev = first;
        for &k in rest {
            let c = self.centre(k);
            if (c.distance(anchor) > self.params.leg_m
                || !self.straight_passable(anchor, c, first, keep_outs))
                && prev != first
            {
                let p = self.centre(prev);
                if p != anchor {
                    out.push(p);
                    anchor = p;
                }
            }
            prev = k;
        }
        let g = self.centre(prev);
        if out.last() != Some(&g) && (prev != first || out.is_empty()) {
            out.push(g);
        }
        out
    }

    /// Whether the segment from `a` to `b` runs over traversable cells only, outside the
    /// keep-outs (the cell `start` excepted: a robot inside a zone may leave it), and off the
    /// area's rim except in the cells of its own ends. A rim cell holds some platform point but may
    /// be mostly jamb: a straight leg through a doorway's rim cells cut past the jamb, and the
    /// local planner stalled against it (the apartment's bathroom door, issue #17); through the
    /// rim the legs follow the cell path instead.
    fn straight_passable(&self, a: Vec2, b: Vec2, start: usize, keep_outs: &[KeepOut]) -> bool {
        let d = b - a;
        let ends = (self.index(a), self.index(b));
        // Quarter-cell steps: a corner of a cell off the area is not stepped over.
        let steps = (d.norm() / (self.params.cell_m * 0.25)).ceil().max(1.0) as usize;
        (0..=steps).all(|s| {
            let p = a + d * (s as f64 / steps as f64);
            self.index(p).is_some_and(|k| {
                self.traversable[k]
                    && (!self.rim[k] || ends.0 == Some(k) || ends.1 == Some(k))
                    && (k == start || !keep_outs.iter().any(|z| z.contains(self.centre(k))))
            })
        })
    }

    /// A traversable path from `from` to `to` (outside the keep-outs), as legs; `None` when `to` is
    /// not reachable.
    pub fn path(&self, from: Vec2, to: Vec2, keep_outs: &[KeepOut]) -> Option<(Vec<Vec2>, f64)> {
        let start = self.nearest_traversable(from)?;
        let goal = self.nearest_traversable(to)?;
        let (cost, parent) = self.shortest_paths(start, keep_outs);
        if !cost[goal].is_finite() {
            return None;
        }
        let mut path = vec![goal];
        while let Some(&k) = path.last()
            && k != start
        {
            path.push(parent[k]);
        }
        path.reverse();
        Some((self.legs(&path, keep_outs), cost[goal]))
    }

    /// Unseen traversable area reachable from `from` outside the keep-outs (m^2): what an
    /// explore that stops is leaving behind.
    pub fn unseen_reachable_m2(&self, from: Vec2, keep_outs: &[KeepOut]) -> f64 {
        let Some(start) = self.nearest_traversable(from) else {
            return 0.0;
        };
        let (cost, _) = self.shortest_paths(start, keep_outs);
        let n = (0..cost.len())
            .filter(|&k| cost[k].is_finite() && !self.seen[k])
            .count();
        n as f64 * self.cell_area_m2()
    }

    /// Every frontier cluster as a candidate from `from`, with why it was kept or dropped (the
    /// diagnostics behind [`CoverageMap::choose`]; the explore trace and tests print them).
    pub fn candidates(
        &self,
        from: Vec2,
        keep_outs: &[KeepOut],
        failed_goals: &[Vec2],
    ) -> Vec<FrontierCandidate> {
        let Some(start) = self.nearest_traversable(from) else {
            return Vec::new();
        };
        let (cost, _) = self.shortest_paths(start, keep_outs);
        self.frontiers()
            .iter()
            .map(|cluster| self.candidate(cluster, &cost, failed_goals))
            .collect()
    }

    /// One cluster judged: its goal (the reachable cluster cell nearest the cluster's centroid),
    /// travel cost, expected gain and verdict.
    fn candidate(
        &self,
        cluster: &[usize],
        cost: &[f64],
        failed_goals: &[Vec2],
    ) -> FrontierCandidate {
        let centroid = cluster
            .iter()
            .fold(Vec2::new(0.0, 0.0), |s, &k| s + self.centre(k))
            * (1.0 / cluster.len() as f64);
        let mut c = FrontierCandidate {
            cells: cluster.len(),
            centroid,
            goal: None,
            cost_m: f64::INFINITY,
            gain_m2: 0.0,
            verdict: Verdict::Unreachable,
        };
        let Some(&goal) = cluster
            .iter()
            .filter(|&&k| cost[k].is_finite())
            .min_by(|&&a, &&b| {
                self.centre(a)
                    .distance(centroid)
                    .total_cmp(&self.centre(b).distance(centroid))
                    .then(a.cmp(&b))
            })
        else {
            return c;
        };
        let at = self.centre(goal);
        c.goal = Some((goal, at));
        c.cost_m = cost[goal];
        if failed_goals
            .iter()
            .any(|f| f.distance(at) <= self.params.failed_goal_radius_m)
        {
            c.verdict = Verdict::NearFailedGoal;
            return c;
        }
        c.gain_m2 = self.visible_cells(at, true).len() as f64 * self.cell_area_m2();
        c.verdict = if c.gain_m2 < self.params.min_gain_m2 {
            Verdict::SmallGain
        } else {
            Verdict::Kept
        };
        c
    }

    /// The best frontier to visit from `from`: most expected new coverage per metre of travel,
    /// reachable outside the keep-outs, not near a goal that failed before. `None` when no frontier
    /// is expected to add at least `min_gain_m2`.
    pub fn choose(
        &self,
        from: Vec2,
        keep_outs: &[KeepOut],
        failed_goals: &[Vec2],
    ) -> Option<FrontierChoice> {
        let start = self.nearest_traversable(from)?;
        let (cost, parent) = self.shortest_paths(start, keep_outs);
        let frontiers = self.frontiers();
        let count = frontiers.len();
        let mut best: Option<(f64, usize, f64)> = None;
        for cluster in &frontiers {
            let c = self.candidate(cluster, &cost, failed_goals);
            let (Verdict::Kept, Some((goal, _))) = (c.verdict, c.goal) else {
                continue;
            };
            let score = c.gain_m2 / (c.cost_m + self.params.travel_cost_offset_m);
            if best.is_none_or(|(s, g, _)| score > s || (score == s && goal < g)) {
                best = Some((score, goal, c.gain_m2));
            }
        }
        let (_, goal, gain_m2) = best?;
        let mut path = vec![goal];
        while let Some(&k) = path.last()
            && k != start
        {
            path.push(parent[k]);
        }
        path.reverse();
        Some(FrontierChoice {
            goal: self.centre(goal),
            legs: self.legs(&path, keep_outs),
            gain_m2,
            cost_m: cost[goal],
            frontiers: count,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{OrientedBox, Vec3};

    /// Two 4 m x 4 m rooms joined by a 1 m door in a wall at x = 4; like the platform's area, the
    /// traversable points keep a clearance from the wall (0.4 m here).
    fn two_rooms() -> (Vec<Vec2>, Vec<(Vec2, f64)>) {
        let mut pts = Vec::new();
        for i in 0..160 {
            for j in 0..80 {
                let p = Vec2::new(i as f64 * 0.05 + 0.025, j as f64 * 0.05 + 0.025);
                let in_wall = (3.6..4.4).contains(&p.x);
                let in_door = (1.5..2.5).contains(&p.y);
                if !in_wall || in_door {
                    pts.push(p);
                }
            }
        }
        let wall: Vec<(Vec2, f64)> = (0..80)
            .map(|j| Vec2::new(4.0, j as f64 * 0.05))
            .filter(|p| !(1.5..2.5).contains(&p.y))
            .map(|p| (p, 0.75))
            .collect();
        (pts, wall)
    }

    #[test]
    fn walls_occlude_and_the_door_is_the_frontier() {
        let (pts, wall) = two_rooms();
        let mut m = CoverageMap::new(pts, ExploreParams::default());
        m.mark_occluders(wall);
        m.observe(Vec2::new(1.0, 0.5));
        // Behind the wall, out of the door's line, nothing is seen.
        assert!(!m.is_seen(Vec2::new(5.0, 3.5)));
        assert!(m.is_seen(Vec2::new(3.0, 3.5)));
        let c = m.choose(Vec2::new(1.0, 0.5), &[], &[]).expect("frontier");
        assert!(c.goal.x > 3.5 && (1.2..2.8).contains(&c.goal.y), "{c:?}");
        // Legs are short enough for the converter and end at the goal.
        assert_eq!(c.legs.last(), Some(&c.goal));
        let mut prev = Vec2::new(1.0, 0.5);
        for l in &c.legs {
            assert!(l.distance(prev) <= 2.5 + 0.6, "{l:?} after {prev:?}");
            prev = *l;
        }
        // Once the second room is seen from the door, nothing is left worth the drive.
        m.observe(Vec2::new(4.5, 2.0));
        m.observe(Vec2::new(6.5, 2.0));
        assert!(m.coverage().fraction() > 0.95, "{:?}", m.coverage());
        assert_eq!(m.choose(Vec2::new(6.5, 2.0), &[], &[]), None);
    }

    #[test]
    fn keep_outs_close_the_way_and_failed_goals_are_skipped() {
        let (pts, wall) = two_rooms();
        let mut m = CoverageMap::new(pts, ExploreParams::default());
        m.mark_occluders(wall);
        m.observe(Vec2::new(1.0, 0.5));
        let door = KeepOut::near(
            &OrientedBox::new(Vec3::new(4.0, 2.0, 0.5), Vec3::new(0.2, 1.0, 1.0), 0.0),
            0.3,
        );
        let c = m.choose(Vec2::new(1.0, 0.5), &[door], &[]);
        // The only frontier left of the wall is closed off; anything chosen stays out of the zone.
        if let Some(c) = &c {
            assert!(c.legs.iter().all(|l| !door.contains(*l)), "{c:?}");
            assert!(c.goal.x < 3.6, "{c:?}");
        }
        let open = m.choose(Vec2::new(1.0, 0.5), &[], &[]).expect("frontier");
        let again = m.choose(Vec2::new(1.0, 0.5), &[], &[open.goal]);
        assert!(again.is_none_or(|a| a.goal.distance(open.goal) > 1.0));
        assert!(
            m.path(Vec2::new(1.0, 0.5), Vec2::new(6.0, 2.0), &[door])
                .is_none()
        );
        assert!(
            m.path(Vec2::new(1.0, 0.5), Vec2::new(6.0, 2.0), &[])
                .is_some()
        );
    }

    /// Mark every traversable cell whose centre satisfies `f` as seen (a hand-made view).
    fn see_where(m: &mut CoverageMap, f: impl Fn(Vec2) -> bool) {
        for k in 0..m.traversable.len() {
            if m.traversable[k] && !m.seen[k] && f(m.centre(k)) {
                m.seen[k] = true;
                m.seen_cells += 1;
            }
        }
    }

    /// Points on the 0.05 m lattice (cell centres of the platform's area) inside `[x0, x1) x [y0, y1)`.
    fn block(x0: f64, x1: f64, y0: f64, y1: f64) -> impl Iterator<Item = Vec2> {
        (0..400).flat_map(move |i| {
            (0..400).filter_map(move |j| {
                let p = Vec2::new(i as f64 * 0.05 + 0.025, j as f64 * 0.05 + 0.025);
                ((x0..x1).contains(&p.x) && (y0..y1).contains(&p.y)).then_some(p)
            })
        })
    }

    /// Issue #17: a doorway whose traversable strip is one cell wide (a 0.9 m door less the
    /// clearance each side) leaves a frontier of one cell; it is the only way on and must be a
    /// frontier, judged by what lies behind it, not dropped as noise for its size.
    #[test]
    fn a_one_cell_doorway_is_a_frontier() {
        let pts: Vec<Vec2> = block(0.0, 3.6, 0.0, 4.0)
            .chain(block(3.6, 4.4, 2.0, 2.25))
            .chain(block(4.4, 8.0, 0.0, 4.0))
            .collect();
        let wall: Vec<(Vec2, f64)> = (0..80)
            .map(|j| Vec2::new(4.0, j as f64 * 0.05))
            .filter(|p| !(2.0..2.25).contains(&p.y))
            .map(|p| (p, 0.75))
            .collect();
        let mut m = CoverageMap::new(pts, ExploreParams::default());
        m.mark_occluders(wall);
        see_where(&mut m, |p| p.x < 3.75);
        let from = Vec2::new(1.0, 1.0);
        let cands = m.candidates(from, &[], &[]);
        assert_eq!(cands.len(), 1, "{cands:?}");
        assert_eq!(cands[0].cells, 1, "{cands:?}");
        let c = m.choose(from, &[], &[]).expect("the doorway");
        assert!((3.6..4.4).contains(&c.goal.x), "{c:?}");
        assert!(c.gain_m2 >= 2.0, "{c:?}");
        assert!(m.unseen_reachable_m2(from, &[]) > 10.0);
    }

    /// A passage that meets the seen area only at a cell's corner (it runs diagonally across the
    /// grid) is still a frontier: the route goes through corners, so must the frontier test.
    #[test]
    fn a_diagonal_passage_is_a_frontier() {
        let pts: Vec<Vec2> = block(0.0, 2.0, 0.0, 2.0)
            .chain(block(2.0, 4.0, 2.0, 4.0))
            .collect();
        let mut m = CoverageMap::new(pts, ExploreParams::default());
        see_where(&mut m, |p| p.x < 2.0 && p.y < 2.0);
        let from = Vec2::new(0.5, 0.5);
        let c = m.choose(from, &[], &[]).expect("the corner");
        assert!(c.goal.x > 2.0 && c.goal.y > 2.0, "{c:?}");
        assert!(c.gain_m2 >= 3.0, "{c:?}");
    }

    /// Every leg is a straight run over traversable cells from the one before (the first from the
    /// robot): a leg that cut the corner of a doorway stalled the robot against the wall.
    #[test]
    fn legs_do_not_cut_corners() {
        let (pts, wall) = two_rooms();
        let mut m = CoverageMap::new(pts, ExploreParams::default());
        m.mark_occluders(wall);
        let from = Vec2::new(1.0, 0.5);
        let (legs, _) = m
            .path(from, Vec2::new(6.0, 3.5), &[])
            .expect("through the door");
        assert!(legs.len() >= 2, "{legs:?}");
        let start = m.nearest_traversable(from).expect("start");
        let mut prev = m.centre(start);
        for l in &legs {
            assert!(
                m.straight_passable(prev, *l, start, &[]),
                "{prev:?} -> {l:?}"
            );
            assert!(l.distance(prev) <= 2.5 + 1e-9, "{prev:?} -> {l:?}");
            prev = *l;
        }
        assert_eq!(
            legs.last().map(|l| l.distance(Vec2::new(6.0, 3.5)) < 0.2),
            Some(true)
        );
    }

    /// Issue #17 (the apartment's bathroom door): no straight leg crosses a rim cell of the area
    /// (a cell with a non-traversable neighbour, possibly mostly jamb) except at its own ends, so
    /// through a one-cell doorway the legs follow the cell path; across open floor they stay long.
    #[test]
    fn legs_keep_off_the_rim_between_their_ends() {
        let pts: Vec<Vec2> = block(0.0, 3.6, 0.0, 4.0)
            .chain(block(3.6, 4.4, 2.0, 2.25))
            .chain(block(4.4, 8.0, 0.0, 4.0))
            .collect();
        let m = CoverageMap::new(pts, ExploreParams::default());
        let from = Vec2::new(1.0, 0.5);
        let (legs, _) = m
            .path(from, Vec2::new(6.5, 3.0), &[])
            .expect("through the doorway");
        let start = m.nearest_traversable(from).expect("start");
        let mut prev = m.centre(start);
        for l in &legs {
            let (a, b) = (m.index(prev), m.index(*l));
            let d = *l - prev;
            let n = (d.norm() / 0.05).ceil().max(1.0) as usize;
            for s in 0..=n {
                let k = m.index(prev + d * (s as f64 / n as f64));
                assert!(
                    k.is_some_and(
                        |k| m.traversable[k] && (!m.rim[k] || Some(k) == a || Some(k) == b)
                    ),
                    "{prev:?} -> {l:?} crosses the rim"
                );
            }
            prev = *l;
        }
        // The doorway's cells (x 3.6..4.4) are each a leg end; the open floor before it is one leg.
        let in_door = legs.iter().filter(|l| (3.6..4.4).contains(&l.x)).count();
        assert!(in_door >= 3, "{legs:?}");
        assert!(legs.len() <= 12, "{legs:?}");
    }
}
