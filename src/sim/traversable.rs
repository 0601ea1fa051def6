//! The traversable area: the simulator's stand-in for the challenge's `traversable_area.ply`, which
//! the waypoint converter searches to accept and adjust waypoints and which the platform re-publishes
//! on `/traversable_area` at 1 Hz with z flattened to 0 (cmu-platform.md sections 1.1 and 2.1).
//!
//! [`compute`] samples the scene's floor on a square grid ([`TRAVERSABLE_RESOLUTION_M`], 0.05 m) and
//! keeps the grid points that are
//! 1. inside the floor: the footprint of the `Floor` structures when the scene has any, else the
//!    bounding box of its walls, else the bounding box of all its boxes;
//! 2. farther than `clearance_m` ([`TRAVERSABLE_CLEARANCE_M`], 0.34 m) from the footprint of every
//!    obstacle ([`Scene::obstacle_boxes`]: boxes reaching above 0.15 m whose bottom is below 1.25 m,
//!    structure included);
//! 3. 4-connected to the spawn's grid point, so that, like the challenge's file, the area is the floor
//!    the robot can reach. When the spawn point itself is blocked, the component of the free point
//!    nearest to it is taken.
//!
//! When the scene carries its own points (`Scene::traversable`, e.g. imported from the challenge),
//! those are published unchanged.
//!
//! **Multi-level scenes** (issue #17). The floor of 1. is the ground floor only: `Floor` structures
//! that are not an upper floor's slab ([`Structure::is_upper_floor`], bottom above 1.25 m). That
//! is [`compute`], the area the simulator's own motion uses (its waypoint converter, collisions),
//! since the robot never leaves the ground floor. What the platform *publishes* follows the
//! challenge's convention instead (cmu-platform.md, "Multi-floor scenes": z flattened, the floors'
//! points mixed): [`compute_published`] is [`compute`] plus, for each upper floor slab, its free
//! points (farther than the clearance from every obstacle standing on that slab,
//! [`Scene::obstacle_boxes_above`]), flattened onto the same grid. A published point over
//! ground-floor furniture is then no promise to the server that the ground there is free: its own
//! obstacle grid (terrain map and scan) keeps the robot off the furniture.
//!
//! Cost: each obstacle's grown footprint is rasterised onto the grid over its own bounding rectangle
//! only, so the work is the grid size plus the summed areas of the grown boxes, not points x boxes.
//!
//! ```
//! use embodied_nav_mcp::sim::scene::{Scene, Spawn, Structure, StructureKind};
//! use embodied_nav_mcp::sim::traversable::{compute, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M};
//! let floor = Structure {
//!     kind: StructureKind::Floor, centre: [0.0, 0.0, -0.05], size: [4.0, 4.0, 0.1],
//!     heading_rad: 0.0, synthesised: false,
//! };
//! let scene = Scene {
//!     name: "empty".into(), description: None, spawn: Spawn::default(),
//!     objects: vec![], structures: vec![floor], traversable: None,
//! };
//! let area = compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
//! assert_eq!(area.points.len(), 81 * 81); // -2.0..=2.0 in 0.05 m steps, no obstacle
//! ```

use std::collections::{BTreeSet, VecDeque};

use crate::contract::{PointXyzi, TraversableArea};
use crate::geometry::{OrientedBox, Vec2};

use super::scene::{Scene, Structure, StructureKind};

/// Clearance from every obstacle footprint (m): the local planner's corridor radius, `searchRadius`
/// 0.45 scaled by `pathScale` 0.75 (cmu-platform.md section 2.2, step 4). A point closer than this to
/// an obstacle is one the planner would not drive through.
pub const TRAVERSABLE_CLEARANCE_M: f64 = 0.34;

/// Grid spacing of the computed area (m).
pub const TRAVERSABLE_RESOLUTION_M: f64 = 0.05;

/// Grids larger than this many points are refused (a malformed scene with a kilometre-long wall must
/// not exhaust memory); 64 M points is a 400 m x 400 m floor at 0.05 m.
pub const MAX_GRID_POINTS: usize = 64 * 1024 * 1024;

/// Rounding slack (m) so a floor edge lying exactly on a grid line keeps its points.
const FLOOR_EDGE_SLACK_M: f64 = 1e-9;

/// The traversable area of `scene`, published like `/traversable_area` (points, z = 0, intensity 0),
/// in row-major grid order (y outer, x inner) so the output is deterministic.
///
/// `clearance_m` is the minimum distance from any obstacle footprint ([`TRAVERSABLE_CLEARANCE_M`]);
/// `resolution_m` the grid spacing ([`TRAVERSABLE_RESOLUTION_M`]). Grid points sit at integer
/// multiples of `resolution_m`, so the challenge spawn (0, 0) is a grid point.
pub fn compute(scene: &Scene, clearance_m: f64, resolution_m: f64) -> TraversableArea {
    if let Some(given) = &scene.traversable {
        return TraversableArea {
            points: given
                .iter()
                .map(|p| flat_point(Vec2::new(p[0], p[1])))
                .collect(),
        };
    }
    let Some(grid) = Grid::for_scene(scene, resolution_m) else {
        return TraversableArea::default();
    };
    let free = grid.free_cells(&scene.obstacle_boxes(), clearance_m);
    let reachable = grid.component_near(&free, Vec2::new(scene.spawn.x, scene.spawn.y));
    let points = reachable
        .iter()
        .enumerate()
        .filter(|&(_, &r)| r)
        .map(|(k, _)| flat_point(grid.point(k)))
        .collect();
    TraversableArea { points }
}

/// The traversable area as the platform publishes it (module doc, "Multi-level scenes"): the
/// ground floor's [`compute`] plus every upper floor slab's free points, flattened (z = 0) onto the
/// same grid, each grid point once, in row-major grid order. A scene with no upper floor publishes
/// exactly [`compute`]; a scene's own points are published unchanged.
pub fn compute_published(scene: &Scene, clearance_m: f64, resolution_m: f64) -> TraversableArea {
    let ground = compute(scene, clearance_m, resolution_m);
    let uppers: Vec<&Structure> = scene
        .structures
        .iter()
        .filter(|s| s.is_upper_floor())
        .collect();
    if scene.traversable.is_some() || uppers.is_empty() {
        return ground;
    }
    let key = |p: Vec2| {
        (
            (p.y / resolution_m).round() as i64,
            (p.x / resolution_m).round() as i64,
        )
    };
    let mut cells: BTreeSet<(i64, i64)> = points_xy(&ground).into_iter().map(key).collect();
    for slab in uppers {
        let b = slab.bbox();
        let Some(grid) = Grid::over_floors(vec![b], resolution_m) else {
            continue;
        };
        let free = grid.free_cells(&scene.obstacle_boxes_above(b.z_max()), clearance_m);
        cells.extend(
            free.iter()
                .enumerate()
                .filter(|&(_, &f)| f)
                .map(|(k, _)| key(grid.point(k))),
        );
    }
    TraversableArea {
        points: cells
            .into_iter()
            .map(|(j, i)| flat_point(Vec2::new(i as f64 * resolution_m, j as f64 * resolution_m)))
            .collect(),
    }
}

/// The horizontal (x, y) of each traversable point: what the waypoint converter searches.
pub fn points_xy(area: &TraversableArea) -> Vec<Vec2> {
    area.points
        .iter()
        .map(|p| Vec2::new(f64::from(p.x), f64::from(p.y)))
        .collect()
}

fn flat_point(p: Vec2) -> PointXyzi {
    PointXyzi {
        x: p.x as f32,
        y: p.y as f32,
        z: 0.0,
        intensity: 0.0,
    }
}

/// Where the floor is, before obstacles are taken away.
enum FloorShape {
    /// Only points inside one of these footprints are floor.
    Footprints(Vec<OrientedBox>),
    /// The whole grid rectangle is floor.
    Rectangle,
}

/// A square grid of points `(i0 + i) * res, (j0 + j) * res` over the floor's bounding rectangle.
struct Grid {
    res_m: f64,
    i0: i64,
    j0: i64,
    nx: usize,
    ny: usize,
    floor: FloorShape,
}

impl Grid {
    fn for_scene(scene: &Scene, res_m: f64) -> Option<Self> {
        if !(res_m.is_finite() && res_m > 0.0) {
            tracing::error!(res_m, "traversable area: resolution must be positive");
            return None;
        }
        // The ground floor: upper floors' slabs are overhead (module doc).
        let floors: Vec<OrientedBox> = scene
            .structures
            .iter()
            .filter(|s| s.kind == StructureKind::Floor && !s.is_upper_floor())
            .map(|s| s.bbox())
            .collect();
        let walls: Vec<OrientedBox> = scene
            .structures
            .iter()
            .filter(|s| s.kind == StructureKind::Wall)
            .map(|s| s.bbox())
            .collect();
        let (extent, floor) = if !floors.is_empty() {
            (bounds(&floors), FloorShape::Footprints(floors))
        } else if !walls.is_empty() {
            (bounds(&walls), FloorShape::Rectangle)
        } else {
            let all: Vec<OrientedBox> = scene
                .objects
                .iter()
                .map(|o| o.bbox())
                .chain(scene.structures.iter().map(|s| s.bbox()))
                .collect();
            (bounds(&all), FloorShape::Rectangle)
        };
        Self::over(extent?, floor, res_m)
    }

    /// A grid over the footprints `floors` (an upper floor's slab).
    fn over_floors(floors: Vec<OrientedBox>, res_m: f64) -> Option<Self> {
        if !(res_m.is_finite() && res_m > 0.0) {
            return None;
        }
        Self::over(bounds(&floors)?, FloorShape::Footprints(floors), res_m)
    }

    /// The grid points inside the rectangle `lo..hi`, where `floor` is.
    fn over((lo, hi): (Vec2, Vec2), floor: FloorShape, res_m: f64) -> Option<Self> {
        let eps = FLOOR_EDGE_SLACK_M;
        let i0 = ((lo.x - eps) / res_m).ceil() as i64;
        let j0 = ((lo.y - eps) / res_m).ceil() as i64;
        let i1 = ((hi.x + eps) / res_m).floor() as i64;
        let j1 = ((hi.y + eps) / res_m).floor() as i64;
        if i1 < i0 || j1 < j0 {
            return None;
        }
        let (nx, ny) = ((i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize);
        if nx.saturating_mul(ny) > MAX_GRID_POINTS {
            tracing::error!(
                nx,
                ny,
                "traversable area: floor too large for the grid, publishing none"
            );
            return None;
        }
        Some(Grid {
            res_m,
            i0,
            j0,
            nx,
            ny,
            floor,
        })
    }

    fn point(&self, k: usize) -> Vec2 {
        let (i, j) = (k % self.nx, k / self.nx);
        Vec2::new(
            (self.i0 + i as i64) as f64 * self.res_m,
            (self.j0 + j as i64) as f64 * self.res_m,
        )
    }

    /// Grid index ranges (inclusive) of the points inside the rectangle `lo..hi`, clipped to the grid.
    fn index_range(&self, lo: Vec2, hi: Vec2) -> Option<(usize, usize, usize, usize)> {
        let clip = |v: i64, n: usize| v.clamp(0, n as i64 - 1) as usize;
        let ia = (lo.x / self.res_m).ceil() as i64 - self.i0;
        let ib = (hi.x / self.res_m).floor() as i64 - self.i0;
        let ja = (lo.y / self.res_m).ceil() as i64 - self.j0;
        let jb = (hi.y / self.res_m).floor() as i64 - self.j0;
        if ib < 0 || jb < 0 || ia >= self.nx as i64 || ja >= self.ny as i64 || ib < ia || jb < ja {
            return None;
        }
        Some((
            clip(ia, self.nx),
            clip(ib, self.nx),
            clip(ja, self.ny),
            clip(jb, self.ny),
        ))
    }

    /// Floor points farther than `clearance_m` from every footprint of `obstacles`.
    fn free_cells(&self, obstacles: &[OrientedBox], clearance_m: f64) -> Vec<bool> {
        let mut free = match &self.floor {
            FloorShape::Rectangle => vec![true; self.nx * self.ny],
            FloorShape::Footprints(boxes) => {
                let mut inside = vec![false; self.nx * self.ny];
                for b in boxes {
                    self.rasterise(b, FLOOR_EDGE_SLACK_M, |k, p| {
                        if b.distance_xy(p) <= FLOOR_EDGE_SLACK_M {
                            inside[k] = true;
                        }
                    });
                }
                inside
            }
        };
        for b in obstacles {
            self.rasterise(b, clearance_m, |k, p| {
                if free[k] && b.distance_xy(p) <= clearance_m {
                    free[k] = false;
                }
            });
        }
        free
    }

    /// Visit every grid point inside the bounding rectangle of `b`'s footprint grown by `margin_m`.
    fn rasterise(&self, b: &OrientedBox, margin_m: f64, mut visit: impl FnMut(usize, Vec2)) {
        let corners = b.corners_xy();
        let lo = corners
            .iter()
            .fold(Vec2::new(f64::INFINITY, f64::INFINITY), |a, c| {
                Vec2::new(a.x.min(c.x), a.y.min(c.y))
            });
        let hi = corners
            .iter()
            .fold(Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY), |a, c| {
                Vec2::new(a.x.max(c.x), a.y.max(c.y))
            });
        let pad = Vec2::new(margin_m, margin_m);
        let Some((ia, ib, ja, jb)) = self.index_range(lo - pad, hi + pad) else {
            return;
        };
        for j in ja..=jb {
            for i in ia..=ib {
                let k = j * self.nx + i;
                visit(k, self.point(k));
            }
        }
    }

    /// The 4-connected component of free points containing the point nearest to `seed`.
    fn component_near(&self, free: &[bool], seed: Vec2) -> Vec<bool> {
        let mut reached = vec![false; free.len()];
        let Some(start) = self.nearest_free(free, seed) else {
            return reached;
        };
        let mut queue = VecDeque::from([start]);
        reached[start] = true;
        while let Some(k) = queue.pop_front() {
            let (i, j) = (k % self.nx, k / self.nx);
            let mut push = |n: usize| {
                if free[n] && !reached[n] {
                    reached[n] = true;
                    queue.push_back(n);
                }
            };
            if i > 0 {
                push(k - 1);
            }
            if i + 1 < self.nx {
                push(k + 1);
            }
            if j > 0 {
                push(k - self.nx);
            }
            if j + 1 < self.ny {
                push(k + self.nx);
            }
        }
        reached
    }

    /// The free point at `seed`'s grid point, or else the free point nearest to `seed` (the first in
    /// grid order on a tie).
    fn nearest_free(&self, free: &[bool], seed: Vec2) -> Option<usize> {
        let i = (seed.x / self.res_m).round() as i64 - self.i0;
        let j = (seed.y / self.res_m).round() as i64 - self.j0;
        if (0..self.nx as i64).contains(&i) && (0..self.ny as i64).contains(&j) {
            let k = j as usize * self.nx + i as usize;
            if free[k] {
                return Some(k);
            }
        }
        let mut best: Option<(f64, usize)> = None;
        for (k, _) in free.iter().enumerate().filter(|&(_, &f)| f) {
            let d2 = {
                let d = self.point(k) - seed;
                d.dot(d)
            };
            if best.is_none_or(|(b, _)| d2 < b) {
                best = Some((d2, k));
            }
        }
        best.map(|(_, k)| k)
    }
}

/// The axis-aligned bounding rectangle of the boxes' footprints.
fn bounds(boxes: &[OrientedBox]) -> Option<(Vec2, Vec2)> {
    let mut corners = boxes.iter().flat_map(|b| b.corners_xy());
    let first = corners.next()?;
    Some(corners.fold((first, first), |(lo, hi), c| {
        (
            Vec2::new(lo.x.min(c.x), lo.y.min(c.y)),
            Vec2::new(hi.x.max(c.x), hi.y.max(c.y)),
        )
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::{Rgb, SceneObject, Spawn, Structure};

    fn structure(kind: StructureKind, centre: [f64; 3], size: [f64; 3], yaw: f64) -> Structure {
        Structure {
            kind,
            centre,
            size,
            heading_rad: yaw,
            synthesised: false,
        }
    }

    fn object(id: u32, centre: [f64; 3], size: [f64; 3], yaw: f64) -> SceneObject {
        SceneObject {
            id,
            label: format!("thing {id}"),
            centre,
            size,
            heading_rad: yaw,
            colour: Rgb(120, 80, 40),
            colour_name: None,
            attributes: Default::default(),
        }
    }

    /// A 10 m x 8 m room (walls 0.1 m thick), a floor slab, a closed 1.6 m x 1.6 m closet of walls in
    /// one corner, a rotated sofa, a table, a rug (too low to block), a hanging lamp (too high to
    /// block) and a shelf.
    fn room() -> Scene {
        let h = 2.5;
        let mut structures = vec![
            structure(
                StructureKind::Floor,
                [0.0, 0.0, -0.05],
                [10.0, 8.0, 0.1],
                0.0,
            ),
            structure(StructureKind::Wall, [5.0, 0.0, h / 2.0], [0.1, 8.0, h], 0.0),
            structure(
                StructureKind::Wall,
                [-5.0, 0.0, h / 2.0],
                [0.1, 8.0, h],
                0.0,
            ),
            structure(
                StructureKind::Wall,
                [0.0, 4.0, h / 2.0],
                [10.0, 0.1, h],
                0.0,
            ),
            structure(
                StructureKind::Wall,
                [0.0, -4.0, h / 2.0],
                [10.0, 0.1, h],
                0.0,
            ),
            structure(
                StructureKind::Ceiling,
                [0.0, 0.0, h + 0.05],
                [10.0, 8.0, 0.1],
                0.0,
            ),
        ];
        // Closet in the (+x, +y) corner: two more walls close it off.
        structures.push(structure(
            StructureKind::Wall,
            [3.4, 3.2, h / 2.0],
            [0.1, 1.6, h],
            0.0,
        ));
        structures.push(structure(
            StructureKind::Wall,
            [4.2, 2.4, h / 2.0],
            [1.6, 0.1, h],
            0.0,
        ));
        let objects = vec![
            object(1, [2.0, -1.5, 0.4], [2.0, 0.9, 0.8], 0.6),
            object(2, [-2.5, 1.0, 0.38], [1.2, 0.8, 0.76], 0.0),
            object(3, [0.0, 2.0, 0.01], [2.0, 1.5, 0.02], 0.0),
            object(4, [-1.0, -1.0, 1.8], [0.4, 0.4, 0.5], 0.0),
            object(5, [-4.6, -2.0, 0.9], [0.5, 1.5, 1.8], 0.0),
        ];
        Scene {
            name: "room".into(),
            description: None,
            spawn: Spawn::default(),
            objects,
            structures,
            traversable: None,
        }
    }

    fn xy(area: &TraversableArea) -> Vec<Vec2> {
        points_xy(area)
    }

    #[test]
    fn no_point_inside_or_near_an_obstacle() {
        let scene = room();
        let area = compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        assert!(area.points.len() > 10_000, "{} points", area.points.len());
        let obstacles = scene.obstacle_boxes();
        // Walls (6 + closet 2 - floor/ceiling excluded) and the sofa, table, shelf.
        assert_eq!(obstacles.len(), 9);
        for p in xy(&area) {
            for b in &obstacles {
                // f32 output: allow the rounding of a 10 m coordinate.
                assert!(
                    b.distance_xy(p) > TRAVERSABLE_CLEARANCE_M - 1e-5,
                    "point {p:?} within {} m of {b:?}",
                    b.distance_xy(p)
                );
            }
        }
        assert!(area.points.iter().all(|p| p.z == 0.0));
    }

    #[test]
    fn low_and_overhead_boxes_do_not_block() {
        let area = compute(&room(), TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        let has = |x: f64, y: f64| {
            xy(&area)
                .iter()
                .any(|p| (p.x - x).abs() < 1e-4 && (p.y - y).abs() < 1e-4)
        };
        assert!(has(0.0, 2.0), "the rug's centre is drivable");
        assert!(has(-1.0, -1.0), "under the hanging lamp is drivable");
        assert!(!has(2.0, -1.5), "the sofa's centre is not");
    }

    /// Every point is reachable from the spawn by 4-neighbour steps, and the closed closet, free
    /// floor as it is, is not part of the area.
    #[test]
    fn area_is_the_component_of_the_spawn() {
        let scene = room();
        let res = TRAVERSABLE_RESOLUTION_M;
        let area = compute(&scene, TRAVERSABLE_CLEARANCE_M, res);
        let cells: std::collections::HashSet<(i64, i64)> = xy(&area)
            .iter()
            .map(|p| ((p.x / res).round() as i64, (p.y / res).round() as i64))
            .collect();
        assert!(cells.contains(&(0, 0)), "spawn is traversable");
        let mut seen = std::collections::HashSet::from([(0i64, 0i64)]);
        let mut stack = vec![(0i64, 0i64)];
        while let Some((i, j)) = stack.pop() {
            for n in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] {
                if cells.contains(&n) && seen.insert(n) {
                    stack.push(n);
                }
            }
        }
        assert_eq!(
            seen.len(),
            cells.len(),
            "every point connected to the spawn"
        );
        // The closet interior (x 3.45..4.95, y 2.45..3.95) has free floor at its centre.
        let closet_centre = Vec2::new(4.2, 3.2);
        assert!(
            scene
                .obstacle_boxes()
                .iter()
                .all(|b| b.distance_xy(closet_centre) > TRAVERSABLE_CLEARANCE_M)
        );
        assert!(
            xy(&area).iter().all(|p| !(p.x > 3.4 && p.y > 2.4)),
            "the closed closet is not reachable"
        );
    }

    #[test]
    fn blocked_spawn_takes_the_nearest_component() {
        let mut scene = room();
        // Spawn inside the closed closet: its interior is the only area.
        scene.spawn = Spawn {
            x: 4.2,
            y: 3.2,
            yaw_rad: 0.0,
        };
        let area = compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        assert!(!area.points.is_empty());
        assert!(xy(&area).iter().all(|p| p.x > 3.4 && p.y > 2.4));
        // Spawn on the table: the main room, not the closet.
        scene.spawn = Spawn {
            x: -2.5,
            y: 1.0,
            yaw_rad: 0.0,
        };
        let area = compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        let pts = xy(&area);
        assert!(pts.iter().any(|p| p.distance(Vec2::new(0.0, 0.0)) < 1e-4));
        assert!(pts.iter().all(|p| !(p.x > 3.4 && p.y > 2.4)));
    }

    #[test]
    fn clearance_is_a_parameter() {
        let scene = room();
        let wide = compute(&scene, 0.6, TRAVERSABLE_RESOLUTION_M);
        let narrow = compute(&scene, 0.1, TRAVERSABLE_RESOLUTION_M);
        assert!(wide.points.len() < narrow.points.len());
        for p in xy(&wide) {
            for b in scene.obstacle_boxes() {
                assert!(b.distance_xy(p) > 0.6 - 1e-5);
            }
        }
    }

    #[test]
    fn floor_footprint_limits_the_area_and_walls_stand_in_without_one() {
        let mut scene = room();
        // A rotated floor slab: nothing outside its footprint.
        scene.structures[0] = structure(
            StructureKind::Floor,
            [0.0, 0.0, -0.05],
            [6.0, 3.0, 0.1],
            0.3,
        );
        let floor = scene.structures[0].bbox();
        let area = compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        assert!(!area.points.is_empty());
        assert!(xy(&area).iter().all(|p| floor.distance_xy(*p) < 1e-5));
        // No floor: the walls' bounding box; the same as the full slab, which matched it.
        let mut no_floor = room();
        no_floor.structures.remove(0);
        let with_floor = compute(&room(), TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        let without = compute(&no_floor, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        assert_eq!(with_floor, without);
    }

    #[test]
    fn given_points_are_used_as_they_are() {
        let mut scene = room();
        scene.traversable = Some(vec![[1.0, 2.0], [3.5, -0.25]]);
        let area = compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        assert_eq!(xy(&area), vec![Vec2::new(1.0, 2.0), Vec2::new(3.5, -0.25)]);
    }

    /// The room with a mezzanine slab (top 2.9 m) over its west half (the table under it), a bed
    /// on the slab, and a railing along the slab's edge.
    fn room_with_mezzanine() -> Scene {
        let mut scene = room();
        scene.structures.push(structure(
            StructureKind::Floor,
            [-2.5, 0.0, 2.85],
            [5.0, 8.0, 0.1],
            0.0,
        ));
        let mut bed = object(10, [-3.5, -2.5, 3.2], [2.0, 1.6, 0.6], 0.0);
        bed.label = "bed".into();
        scene.objects.push(bed);
        scene
            .objects
            .push(object(11, [0.0, 0.0, 3.4], [0.05, 8.0, 1.0], 0.0));
        scene
    }

    /// The ground floor's area ignores the upper slab (it adds no floor and blocks nothing; the
    /// bed on it is overhead); the published area is the ground's plus the slab's free points
    /// (over the table too, clear of the bed and the railing), each grid point once, z = 0.
    #[test]
    fn an_upper_floor_is_published_but_not_driven() {
        let plain = room();
        let scene = room_with_mezzanine();
        let ground = compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        assert_eq!(
            ground,
            compute(&plain, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M)
        );
        assert_eq!(
            compute_published(&plain, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M),
            ground,
            "one level: published = driven"
        );
        let published =
            compute_published(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
        let (g, p) = (xy(&ground), xy(&published));
        let key = |v: &Vec2| ((v.x / 0.05).round() as i64, (v.y / 0.05).round() as i64);
        let keys: std::collections::BTreeSet<_> = p.iter().map(key).collect();
        assert_eq!(keys.len(), p.len(), "each point once");
        assert!(
            g.iter().all(|v| keys.contains(&key(v))),
            "the ground's all in"
        );
        assert!(published.points.iter().all(|q| q.z == 0.0));
        let table = scene.objects[1].bbox();
        let bed = scene.objects[5].bbox();
        let railing = scene.objects[6].bbox();
        assert!(
            g.iter()
                .all(|v| table.distance_xy(*v) > TRAVERSABLE_CLEARANCE_M - 1e-5)
        );
        assert!(
            p.iter().any(|v| table.contains_xy(*v)),
            "the slab over the table"
        );
        // The slab's own points (not the ground's, which run under the bed) keep clear of what
        // stands on it.
        let ground_keys: std::collections::BTreeSet<_> = g.iter().map(key).collect();
        for v in p.iter().filter(|v| !ground_keys.contains(&key(v))) {
            assert!(
                bed.distance_xy(*v) > TRAVERSABLE_CLEARANCE_M - 1e-5,
                "{v:?}"
            );
            assert!(
                railing.distance_xy(*v) > TRAVERSABLE_CLEARANCE_M - 1e-5,
                "{v:?}"
            );
        }
        // Row-major order (y outer, x inner), like the ground's.
        assert!(p.windows(2).all(|w| (w[0].y, w[0].x) < (w[1].y, w[1].x)));
    }

    #[test]
    fn empty_scene_has_no_area() {
        let scene = Scene {
            name: "void".into(),
            description: None,
            spawn: Spawn::default(),
            objects: vec![],
            structures: vec![],
            traversable: None,
        };
        assert!(compute(&scene, 0.34, 0.05).points.is_empty());
    }
}
