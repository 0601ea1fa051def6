//! Reference trajectories for generated instruction-following questions: a shortest path on the
//! scene's traversable grid (the simulator's `traversable_area`, [`crate::sim::traversable`]),
//! 8-connected (a diagonal step only where both side cells are free), from the spawn through the
//! constraints in order, never in a keep-out, ending where a person would stop.
//!
//! - destinations (`go_to`, `go_near`, `stop_at`): the cells nearest the object's footprint
//!   (footprint distance, [`footprint_distance`]) within [`PathParams::stop_slack_m`] of the
//!   nearest, which must be within the scoring tolerance; of those, the one the path reaches first;
//! - `pass_between`: through the passage ([`passage_segment`]): from a point
//!   [`PathParams::side_m`] to one side of its middle, through the free cell at the middle, to the
//!   point as far to the other side (the nearer side first), so the path crosses the segment;
//! - `pass_near`: the first cell within the tolerance of the object's footprint;
//! - keep-outs (`avoid_between`, `avoid_near`: [`KeepOut`], corridor half width and near margin as
//!   in `[geometry]`) hold for the whole path; cells within one grid step of them are refused too,
//!   so the straight segments between cells stay out.
//!
//! The path is given as `[x, y]` points: the spawn, then the cells where the direction changes
//! (straight runs collapsed), rounded to the millimetre so the corpus bytes are stable.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use super::Constraint;
use crate::geometry::{KeepOut, Passage, Vec2, footprint_distance, passage_segment};
use crate::sim::scene::Scene;
use crate::sim::traversable::{TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M, compute};

/// How reference paths are made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PathParams {
    /// A destination is reached within this footprint distance (m). 1.25: `[score] tolerance_m`.
    pub tolerance_m: f64,
    /// "Avoid the path between": corridor half width (m). 0.5: `[geometry] corridor_half_width_m`.
    pub corridor_half_width_m: f64,
    /// "Avoid the X": footprint grown by this (m). 1.0: `[geometry] near_margin_m`.
    pub near_margin_m: f64,
    /// Clearance of the traversable grid from obstacles (m). 0.34: the simulator's.
    pub clearance_m: f64,
    /// Grid spacing (m). 0.05: the simulator's traversable area.
    pub resolution_m: f64,
    /// A person stops at a cell this much (m) farther from the footprint than the nearest free
    /// cell at most, whichever the path reaches first. 0.25: ours.
    pub stop_slack_m: f64,
    /// "Pass between": the path goes from this far (m) on one side of the passage's middle to as
    /// far on the other. 0.6: ours.
    pub side_m: f64,
    /// ... each of those three points snapped to a free cell at most this far away (m). 0.3: ours.
    pub snap_m: f64,
}

impl Default for PathParams {
    fn default() -> Self {
        let g = crate::config::GeometrySection::default();
        Self {
            tolerance_m: 1.25,
            corridor_half_width_m: g.corridor_half_width_m,
            near_margin_m: g.near_margin_m,
            clearance_m: TRAVERSABLE_CLEARANCE_M,
            resolution_m: TRAVERSABLE_RESOLUTION_M,
            stop_slack_m: 0.25,
            side_m: 0.6,
            snap_m: 0.3,
        }
    }
}

/// The traversable area as a grid of free cells.
#[derive(Debug, Clone)]
pub struct NavGrid {
    res: f64,
    i0: i64,
    j0: i64,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
    /// The cell the robot starts in (the free cell nearest the spawn).
    pub start: Option<usize>,
    pub spawn: Vec2,
}

impl NavGrid {
    pub fn new(scene: &Scene, params: &PathParams) -> Self {
        let res = params.resolution_m;
        let area = compute(scene, params.clearance_m, res);
        let cells: Vec<(i64, i64)> = area
            .points
            .iter()
            .map(|p| {
                (
                    (f64::from(p.x) / res).round() as i64,
                    (f64::from(p.y) / res).round() as i64,
                )
            })
            .collect();
        let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
        let i0 = cells.iter().map(|c| c.0).min().unwrap_or(0);
        let j0 = cells.iter().map(|c| c.1).min().unwrap_or(0);
        let nx = cells.iter().map(|c| c.0 - i0 + 1).max().unwrap_or(0) as usize;
        let ny = cells.iter().map(|c| c.1 - j0 + 1).max().unwrap_or(0) as usize;
        let mut free = vec![false; nx * ny];
        for (i, j) in &cells {
            free[(j - j0) as usize * nx + (i - i0) as usize] = true;
        }
        let mut g = NavGrid {
            res,
            i0,
            j0,
            nx,
            ny,
            free,
            start: None,
            spawn,
        };
        g.start = g.nearest_cell(spawn, f64::INFINITY, &g.free.clone());
        g
    }

    pub fn len(&self) -> usize {
        self.free.len()
    }

    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }

    pub fn point(&self, k: usize) -> Vec2 {
        let (i, j) = (k % self.nx, k / self.nx);
        Vec2::new(
            (self.i0 + i as i64) as f64 * self.res,
            (self.j0 + j as i64) as f64 * self.res,
        )
    }

    /// Free cells, in grid order.
    pub fn free_cells(&self) -> impl Iterator<Item = usize> + '_ {
        self.free
            .iter()
            .enumerate()
            .filter(|(_, f)| **f)
            .map(|(k, _)| k)
    }

    /// The allowed cell nearest `p`, no farther than `within` (first in grid order on a tie).
    fn nearest_cell(&self, p: Vec2, within: f64, allowed: &[bool]) -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        for k in (0..allowed.len()).filter(|&k| allowed[k]) {
            let d = self.point(k).distance(p);
            if d <= within && best.is_none_or(|(b, _)| d < b) {
                best = Some((d, k));
            }
        }
        best.map(|(_, k)| k)
    }

    /// The smallest footprint distance any free cell has to the object's box.
    pub fn closest_approach(&self, b: &crate::geometry::OrientedBox) -> f64 {
        self.free_cells()
            .map(|k| {
                let p = self.point(k);
                footprint_distance(p.x, p.y, b)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Dijkstra from `start` over `allowed` cells until a cell with `goal` is settled; the cells
    /// from start to it. Costs are integers (1000 a side step, 1414 a diagonal) so ties break by
    /// cell index, deterministically.
    fn search(
        &self,
        allowed: &[bool],
        start: usize,
        goal: impl Fn(usize) -> bool,
    ) -> Option<Vec<usize>> {
        let n = allowed.len();
        let mut dist = vec![u64::MAX; n];
        let mut prev = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        dist[start] = 0;
        heap.push(Reverse((0u64, start)));
        while let Some(Reverse((d, k))) = heap.pop() {
            if d > dist[k] {
                continue;
            }
            if goal(k) {
                let mut path = vec![k];
                let mut c = k;
                while prev[c] != usize::MAX {
                    c = prev[c];
                    path.push(c);
                }
                path.reverse();
                return Some(path);
            }
            let (i, j) = ((k % self.nx) as i64, (k / self.nx) as i64);
            for (di, dj) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (ni, nj) = (i + di, j + dj);
                if ni < 0 || nj < 0 || ni >= self.nx as i64 || nj >= self.ny as i64 {
                    continue;
                }
                let nk = nj as usize * self.nx + ni as usize;
                if !allowed[nk] {
                    continue;
                }
                let diagonal = di != 0 && dj != 0;
                if diagonal {
                    let side_a = j as usize * self.nx + ni as usize;
                    let side_b = nj as usize * self.nx + i as usize;
                    if !allowed[side_a] || !allowed[side_b] {
                        continue;
                    }
                }
                let nd = d + if diagonal { 1414 } else { 1000 };
                if nd < dist[nk] {
                    dist[nk] = nd;
                    prev[nk] = k;
                    heap.push(Reverse((nd, nk)));
                }
            }
        }
        None
    }
}

/// The keep-outs a constraint list holds, as the scorer reads them.
pub fn keep_outs(scene: &Scene, constraints: &[Constraint], params: &PathParams) -> Vec<KeepOut> {
    keep_outs_grown(scene, constraints, params, 0.0)
}

fn keep_outs_grown(
    scene: &Scene,
    constraints: &[Constraint],
    params: &PathParams,
    extra_m: f64,
) -> Vec<KeepOut> {
    constraints
        .iter()
        .filter_map(|c| match *c {
            Constraint::AvoidBetween { a, b } => {
                let (a, b) = (scene.object(a)?.bbox(), scene.object(b)?.bbox());
                Some(KeepOut::corridor(
                    &passage_segment(&a, &b),
                    params.corridor_half_width_m + extra_m,
                ))
            }
            Constraint::AvoidNear { object } => Some(KeepOut::near(
                &scene.object(object)?.bbox(),
                params.near_margin_m + extra_m,
            )),
            _ => None,
        })
        .collect()
}

/// Why no reference path was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Unreachable(pub String);

fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0 + 0.0
}

/// The reference path for `constraints` (in order) on `grid`.
pub fn plan_reference_path(
    scene: &Scene,
    grid: &NavGrid,
    constraints: &[Constraint],
    params: &PathParams,
) -> Result<Vec<[f64; 2]>, Unreachable> {
    let no = Unreachable;
    let start = grid.start.ok_or_else(|| no("no traversable cell".into()))?;
    let zones = keep_outs_grown(scene, constraints, params, params.resolution_m);
    let allowed: Vec<bool> = (0..grid.len())
        .map(|k| grid.free[k] && !zones.iter().any(|z| z.contains(grid.point(k))))
        .collect();
    if !allowed[start] {
        return Err(no("the spawn is inside a keep-out".into()));
    }
    let object = |id: u32| {
        scene
            .object(id)
            .map(|o| o.bbox())
            .ok_or_else(|| no(format!("no object {id}")))
    };
    let mut cells = vec![start];
    let mut at = start;
    let leg = |cells: &mut Vec<usize>, at: &mut usize, goal: &dyn Fn(usize) -> bool, what: &str| {
        let path = grid
            .search(&allowed, *at, goal)
            .ok_or_else(|| no(format!("{what} cannot be reached")))?;
        cells.extend_from_slice(&path[1..]);
        *at = *path.last().unwrap_or(at);
        Ok::<(), Unreachable>(())
    };
    for c in constraints {
        match *c {
            Constraint::GoTo { object: id }
            | Constraint::GoNear { object: id }
            | Constraint::StopAt { object: id } => {
                let b = object(id)?;
                let fd: Vec<f64> = (0..grid.len())
                    .map(|k| {
                        if allowed[k] {
                            let p = grid.point(k);
                            footprint_distance(p.x, p.y, &b)
                        } else {
                            f64::INFINITY
                        }
                    })
                    .collect();
                let best = fd.iter().copied().fold(f64::INFINITY, f64::min);
                if best > params.tolerance_m {
                    return Err(no(format!(
                        "object {id}: the nearest free cell is {best:.2} m from it"
                    )));
                }
                let limit = (best + params.stop_slack_m).min(params.tolerance_m);
                leg(
                    &mut cells,
                    &mut at,
                    &|k| fd[k] <= limit,
                    &format!("object {id}"),
                )?;
            }
            Constraint::PassNear { object: id } => {
                let b = object(id)?;
                let tol = params.tolerance_m;
                leg(
                    &mut cells,
                    &mut at,
                    &|k| {
                        let p = grid.point(k);
                        footprint_distance(p.x, p.y, &b) <= tol
                    },
                    &format!("near object {id}"),
                )?;
            }
            Constraint::PassBetween { a, b } => {
                let passage = passage_segment(&object(a)?, &object(b)?);
                let seg = passage.segment;
                if seg.length() <= 1e-6 {
                    return Err(no(format!("objects {a} and {b} leave no passage")));
                }
                let mid = seg.midpoint();
                let n = (seg.b - seg.a).normalized().perp();
                let snap = |p: Vec2| grid.nearest_cell(p, params.snap_m, &allowed);
                let m = snap(mid).ok_or_else(|| no(format!("passage {a}-{b}: middle blocked")))?;
                let s1 = snap(mid + n * params.side_m);
                let s2 = snap(mid - n * params.side_m);
                let (Some(s1), Some(s2)) = (s1, s2) else {
                    return Err(no(format!("passage {a}-{b}: a side is blocked")));
                };
                let here = grid.point(at);
                let (first, last) =
                    if grid.point(s1).distance(here) <= grid.point(s2).distance(here) {
                        (s1, s2)
                    } else {
                        (s2, s1)
                    };
                for target in [first, m, last] {
                    leg(
                        &mut cells,
                        &mut at,
                        &|k| k == target,
                        &format!("passage {a}-{b}"),
                    )?;
                }
            }
            Constraint::AvoidBetween { .. } | Constraint::AvoidNear { .. } => {}
        }
    }
    Ok(simplify(grid, &cells))
}

/// The spawn, then each cell where the step direction changes, and the last cell; mm-rounded.
fn simplify(grid: &NavGrid, cells: &[usize]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = vec![[round_mm(grid.spawn.x), round_mm(grid.spawn.y)]];
    let mut push = |p: Vec2| {
        let q = [round_mm(p.x), round_mm(p.y)];
        if out.last() != Some(&q) {
            out.push(q);
        }
    };
    let dir = |a: usize, b: usize| {
        let (pa, pb) = (grid.point(a), grid.point(b));
        (
            ((pb.x - pa.x) / grid.res).round() as i64,
            ((pb.y - pa.y) / grid.res).round() as i64,
        )
    };
    for (n, &k) in cells.iter().enumerate() {
        let keep = n == 0 || n + 1 == cells.len() || dir(cells[n - 1], k) != dir(k, cells[n + 1]);
        if keep {
            push(grid.point(k));
        }
    }
    out
}

/// Points along the path, at most `step_m` apart (every vertex kept).
pub fn densify(path: &[[f64; 2]], step_m: f64) -> Vec<Vec2> {
    let mut out = Vec::new();
    for w in path.windows(2) {
        let (a, b) = (Vec2::new(w[0][0], w[0][1]), Vec2::new(w[1][0], w[1][1]));
        let n = (a.distance(b) / step_m).ceil().max(1.0) as usize;
        for s in 0..n {
            out.push(a + (b - a) * (s as f64 / n as f64));
        }
    }
    if let Some(l) = path.last() {
        out.push(Vec2::new(l[0], l[1]));
    }
    out
}

/// Whether `path` satisfies the constraints as the scorer reads them: it starts at the spawn,
/// never enters a keep-out, meets every destination, pass-near and pass-between in order
/// (destinations and pass-near within the tolerance of the footprint, pass-between by crossing
/// the passage), and ends within the tolerance of a final `stop_at`.
pub fn check_reference_path(
    scene: &Scene,
    constraints: &[Constraint],
    path: &[[f64; 2]],
    params: &PathParams,
) -> Result<(), String> {
    let first = path.first().ok_or("empty path")?;
    if Vec2::new(first[0], first[1]).distance(Vec2::new(scene.spawn.x, scene.spawn.y)) > 1e-3 {
        return Err(format!("starts at {first:?}, not the spawn"));
    }
    let pts = densify(path, 0.02);
    for z in keep_outs(scene, constraints, params) {
        if let Some(p) = pts.iter().find(|p| z.contains(**p)) {
            return Err(format!("enters a keep-out at {p:?}"));
        }
    }
    let goals: Vec<&Constraint> = constraints.iter().filter(|c| !c.is_keep_out()).collect();
    let mut next = 0;
    for (n, p) in pts.iter().enumerate() {
        while let Some(c) = goals.get(next) {
            let met = match **c {
                Constraint::GoTo { object }
                | Constraint::GoNear { object }
                | Constraint::StopAt { object }
                | Constraint::PassNear { object } => {
                    let b = scene.object(object).ok_or("unknown object")?.bbox();
                    footprint_distance(p.x, p.y, &b) <= params.tolerance_m
                }
                Constraint::PassBetween { a, b } => {
                    let (a, b) = (
                        scene.object(a).ok_or("unknown object")?.bbox(),
                        scene.object(b).ok_or("unknown object")?.bbox(),
                    );
                    let passage: Passage = passage_segment(&a, &b);
                    n > 0 && passage.crossed_by(pts[n - 1], *p)
                }
                _ => false,
            };
            if !met {
                break;
            }
            next += 1;
        }
    }
    if next < goals.len() {
        return Err(format!(
            "constraint {next} ({:?}) not met in order",
            goals[next]
        ));
    }
    if let Some(Constraint::StopAt { object }) = goals.last() {
        let b = scene.object(*object).ok_or("unknown object")?.bbox();
        let end = pts.last().ok_or("empty path")?;
        let d = footprint_distance(end.x, end.y, &b);
        if d > params.tolerance_m {
            return Err(format!("ends {d:.2} m from the stop object"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::{Rgb, SceneObject, Spawn, Structure, StructureKind};

    fn obj(id: u32, c: [f64; 2], s: [f64; 2]) -> SceneObject {
        SceneObject {
            id,
            label: format!("o{id}"),
            centre: [c[0], c[1], 0.4],
            size: [s[0], s[1], 0.8],
            heading_rad: 0.0,
            colour: Rgb(100, 100, 100),
            colour_name: None,
            attributes: Default::default(),
        }
    }

    /// An 8 m x 4 m floor (x -1..7, y -2..2), no walls; two boxes with a 1.2 m gap between them
    /// at x = 3 (y -1.6..-0.6 and 0.6..1.6), and a 0.4 m box at x = 6.
    fn scene() -> Scene {
        Scene {
            name: "strip".into(),
            description: None,
            spawn: Spawn::default(),
            objects: vec![
                obj(1, [3.0, -1.1], [0.4, 1.0]),
                obj(2, [3.0, 1.1], [0.4, 1.0]),
                obj(3, [6.0, 0.0], [0.4, 0.4]),
            ],
            structures: vec![Structure {
                kind: StructureKind::Floor,
                centre: [3.0, 0.0, -0.05],
                size: [8.0, 4.0, 0.1],
                heading_rad: 0.0,
                synthesised: false,
            }],
            traversable: None,
        }
    }

    /// The defaults with a stop slack that puts the stop cell off any rounding edge.
    fn params() -> PathParams {
        PathParams {
            stop_slack_m: 0.27,
            ..PathParams::default()
        }
    }

    fn len(path: &[[f64; 2]]) -> f64 {
        path.windows(2)
            .map(|w| Vec2::new(w[0][0], w[0][1]).distance(Vec2::new(w[1][0], w[1][1])))
            .sum()
    }

    #[test]
    fn straight_to_a_destination_collapses_to_two_points() {
        let s = scene();
        let p = params();
        let g = NavGrid::new(&s, &p);
        let c = [Constraint::StopAt { object: 3 }];
        let path = plan_reference_path(&s, &g, &c, &p).unwrap();
        // Along y = 0 through the gap, to the first cell within 0.27 m of the nearest free cell's
        // distance: box 3's face is x = 5.8; the nearest free cells (0.35 m) are at x = 5.45, so
        // the path stops at x = 5.2 (0.6 m), the first cell within 0.35 + 0.27.
        assert_eq!(path, vec![[0.0, 0.0], [5.2, 0.0]]);
        check_reference_path(&s, &c, &path, &p).unwrap();
    }

    #[test]
    fn avoiding_the_gap_goes_round() {
        let s = scene();
        let p = PathParams::default();
        let g = NavGrid::new(&s, &p);
        let c = [
            Constraint::GoTo { object: 3 },
            Constraint::AvoidBetween { a: 1, b: 2 },
        ];
        // The only other way is round a box, along the floor's edge (y = +-1.95, 0.35 m from it).
        let path = plan_reference_path(&s, &g, &c, &p).unwrap();
        check_reference_path(&s, &c, &path, &p).unwrap();
        assert!(path.iter().any(|q| q[1].abs() >= 1.9), "{path:?}");
        assert!(len(&path) > 6.0, "{}", len(&path));
        // A path straight through the gap enters the corridor: the checker says so.
        let straight = vec![[0.0, 0.0], [5.2, 0.0]];
        assert!(check_reference_path(&s, &c, &straight, &p).is_err());
    }

    #[test]
    fn pass_between_crosses_the_passage() {
        let s = scene();
        let p = params();
        let g = NavGrid::new(&s, &p);
        let c = [
            Constraint::PassBetween { a: 1, b: 2 },
            Constraint::StopAt { object: 3 },
        ];
        let path = plan_reference_path(&s, &g, &c, &p).unwrap();
        check_reference_path(&s, &c, &path, &p).unwrap();
        // Straight along y = 0: the passage is x = 3, side points 2.4 and 3.6.
        assert_eq!(path, vec![[0.0, 0.0], [5.2, 0.0]]);
        assert!((len(&path) - 5.2).abs() < 1e-9);
        // A path that stops short of the passage misses it.
        let short = vec![[0.0, 0.0], [2.5, 0.0]];
        assert!(check_reference_path(&s, &c, &short, &p).is_err());
    }

    #[test]
    fn checker_wants_order_spawn_and_stop() {
        let s = scene();
        let p = PathParams::default();
        let c = [
            Constraint::GoTo { object: 3 },
            Constraint::StopAt { object: 1 },
        ];
        // Out to box 3, back to box 1: in order.
        let ok = vec![[0.0, 0.0], [5.2, 0.0], [3.0, 0.0]];
        check_reference_path(&s, &c, &ok, &p).unwrap();
        // Ending at box 3 only (box 1 passed on the way, before box 3): the stop is out of order.
        let bad = vec![[0.0, 0.0], [5.2, 0.0]];
        assert!(check_reference_path(&s, &c, &bad, &p).is_err());
        // Not from the spawn.
        let off = vec![[0.5, 0.0], [5.2, 0.0], [3.0, 0.0]];
        assert!(check_reference_path(&s, &c, &off, &p).is_err());
        // Avoid box 3 (grown 1 m: x >= 4.8 within y +-1.2) and stop at box 1.
        let c = [
            Constraint::AvoidNear { object: 3 },
            Constraint::StopAt { object: 1 },
        ];
        let g = NavGrid::new(&s, &p);
        let path = plan_reference_path(&s, &g, &c, &p).unwrap();
        check_reference_path(&s, &c, &path, &p).unwrap();
        assert!(check_reference_path(&s, &c, &ok, &p).is_err());
    }
}
