//! The obstacle grid in the server's view: what the challenge's local planner treats as an obstacle
//! (terrain points higher than `obstacleHeightThre` 0.15 m above the ground and no higher than the
//! terrain map reaches, cmu-platform.md 1.4 and 2.2), rasterised from the latest terrain map and the
//! accumulated registered scan around the robot, with each cell's clearance (the Euclidean distance
//! to the nearest obstacle cell) and a mask of the traversable area.
//!
//! Built from a [`WorldState`] only (invariant 6: never from the scene). Pure: values in, a grid out.
//!
//! ```
//! use embodied_nav_mcp::geometry::Vec2;
//! use embodied_nav_mcp::motion::occupancy::{GridParams, ObstacleGrid};
//! // One obstacle point column at (2, 0).
//! let pts = (0..4).map(|k| [2.0f32, 0.0, 0.3 + 0.1 * k as f32]);
//! let g = ObstacleGrid::from_points(Vec2::new(0.0, 0.0), &GridParams::default(), 0.0, pts, []);
//! assert!((g.clearance(Vec2::new(1.0, 0.0)) - 1.0).abs() < 0.11);
//! assert!(g.clearance(Vec2::new(2.0, 0.0)) < 0.06);
//! ```

use crate::geometry::Vec2;
use crate::world::state::WorldState;

/// How the grid is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridParams {
    /// Cell edge (m).
    pub step_m: f64,
    /// Half edge of the square window around the robot (m).
    pub half_extent_m: f64,
    /// Obstacle: height above the ground strictly above this (m) ...
    pub obstacle_height_m: f64,
    /// ... and below this (m).
    pub max_obstacle_height_m: f64,
    /// Sensor height above the ground (m): the ground is the sensor's z minus this.
    pub sensor_height_m: f64,
    /// Returns a cell needs to be an obstacle.
    pub min_points: u32,
    /// The local planner's voxel edge (`terrainVoxelSize 0.2`): obstacle returns are layered in
    /// height by this, and [`ObstacleGrid::obstacle_points`] merges cells into voxels of it.
    pub voxel_m: f64,
    /// Half edge of the latest terrain map's square around the robot (m): terrain analysis
    /// outputs its 51 x 51 planar cells of 0.2 m (`planarVoxelHalfWidth 25`), +-5.1 m. Inside it
    /// the planner's obstacles are the terrain map's own points ([`ObstacleGrid::planner_obstacles`]).
    pub terrain_half_extent_m: f64,
}

impl Default for GridParams {
    fn default() -> Self {
        Self {
            step_m: 0.1,
            half_extent_m: 15.0,
            obstacle_height_m: 0.15,
            max_obstacle_height_m: 1.25,
            sensor_height_m: 0.75,
            min_points: 2,
            voxel_m: 0.2,
            terrain_half_extent_m: 5.1,
        }
    }
}

/// A square grid around the robot: obstacle returns per cell, clearance, traversable mask.
#[derive(Debug, Clone)]
pub struct ObstacleGrid {
    x0_m: f64,
    y0_m: f64,
    step_m: f64,
    n: usize,
    clearance_m: Vec<f32>,
    traversable: Vec<bool>,
    /// Per cell, a bit per `voxel_m` height layer holding obstacle returns (occupied cells only).
    layers: Vec<u8>,
    voxel_m: f64,
    /// The latest terrain map's obstacle points as the planner down-samples them: one centroid per
    /// `voxel_m` 3-D voxel of the points higher than `obstacle_height_m` above their local ground.
    terrain_voxels: Vec<Vec2>,
    /// The square the terrain map covers (centre, half edge); `None` without a terrain map.
    terrain_window: Option<(Vec2, f64)>,
}

impl ObstacleGrid {
    /// The grid around `pose_xy` from the server's world: the latest terrain map (intensity is the
    /// height above the local ground) and the accumulated scan (height from the robot's ground).
    pub fn build(world: &WorldState, pose_xy: Vec2, ground_z_m: f64, params: &GridParams) -> Self {
        let h = params.half_extent_m;
        let scan =
            world
                .scan_map
                .points_in(pose_xy.x - h, pose_xy.y - h, pose_xy.x + h, pose_xy.y + h);
        let terrain = world
            .terrain
            .iter()
            .flat_map(|(_, t)| t.points.iter())
            .filter(|p| {
                (p.intensity as f64) > params.obstacle_height_m
                    && (p.intensity as f64) < params.max_obstacle_height_m
            })
            // A terrain point is placed at the ground height it was measured at plus its
            // intensity; re-expressed relative to the robot's ground so one filter serves both.
            .map(move |p| [p.x, p.y, (ground_z_m + p.intensity as f64) as f32]);
        let mut g = Self::from_points(pose_xy, params, ground_z_m, scan.chain(terrain), []);
        g.mark_traversable(world, pose_xy, params);
        if let Some((_, t)) = &world.terrain {
            g.terrain_voxels = voxel_centroids(
                t.points
                    .iter()
                    .filter(|p| (p.intensity as f64) > params.obstacle_height_m)
                    .map(|p| [p.x, p.y, p.z]),
                params.voxel_m,
            );
            g.terrain_window = Some((pose_xy, params.terrain_half_extent_m));
        }
        g
    }

    /// The grid from map-frame points (`ground_z_m`: the floor's z) and traversable points.
    pub fn from_points(
        centre: Vec2,
        params: &GridParams,
        ground_z_m: f64,
        points: impl IntoIterator<Item = [f32; 3]>,
        traversable: impl IntoIterator<Item = Vec2>,
    ) -> Self {
        let step = params.step_m.max(0.01);
        let n = ((2.0 * params.half_extent_m / step).ceil() as usize).max(1);
        let x0 = ((centre.x - params.half_extent_m) / step).floor() * step;
        let y0 = ((centre.y - params.half_extent_m) / step).floor() * step;
        let mut counts = vec![0u32; n * n];
        let mut g = ObstacleGrid {
            x0_m: x0,
            y0_m: y0,
            step_m: step,
            n,
            clearance_m: Vec::new(),
            traversable: vec![false; n * n],
            layers: vec![0; n * n],
            voxel_m: params.voxel_m.max(0.01),
            terrain_voxels: Vec::new(),
            terrain_window: None,
        };
        for p in points {
            let height = p[2] as f64 - ground_z_m;
            if height <= params.obstacle_height_m || height >= params.max_obstacle_height_m {
                continue;
            }
            if let Some(i) = g.index(Vec2::new(p[0] as f64, p[1] as f64)) {
                counts[i] = counts[i].saturating_add(1);
                let layer = ((height / g.voxel_m).floor() as i64).clamp(0, 7);
                g.layers[i] |= 1u8 << layer;
            }
        }
        let occupied: Vec<bool> = counts.iter().map(|&c| c >= params.min_points).collect();
        for (l, &o) in g.layers.iter_mut().zip(&occupied) {
            if !o {
                *l = 0;
            }
        }
        g.clearance_m = distance_transform(&occupied, n, step);
        for p in traversable {
            if let Some(i) = g.index(p) {
                g.traversable[i] = true;
            }
        }
        g
    }

    fn mark_traversable(&mut self, world: &WorldState, centre: Vec2, params: &GridParams) {
        let r = params.half_extent_m * std::f64::consts::SQRT_2;
        for p in world.traversable.within(centre, r) {
            if let Some(i) = self.index(p) {
                self.traversable[i] = true;
            }
        }
    }

    /// Cells per side.
    pub fn side(&self) -> usize {
        self.n
    }

    pub fn step_m(&self) -> f64 {
        self.step_m
    }

    /// The cell index of `p`, or `None` outside the window.
    pub fn index(&self, p: Vec2) -> Option<usize> {
        let (i, j) = self.cell(p)?;
        Some(j * self.n + i)
    }

    /// The (column, row) of `p`, or `None` outside the window.
    pub fn cell(&self, p: Vec2) -> Option<(usize, usize)> {
        let fi = ((p.x - self.x0_m) / self.step_m).floor();
        let fj = ((p.y - self.y0_m) / self.step_m).floor();
        if fi < 0.0 || fj < 0.0 || fi >= self.n as f64 || fj >= self.n as f64 {
            return None;
        }
        Some((fi as usize, fj as usize))
    }

    /// The centre of cell `index`.
    pub fn centre(&self, index: usize) -> Vec2 {
        let (i, j) = (index % self.n, index / self.n);
        Vec2::new(
            self.x0_m + (i as f64 + 0.5) * self.step_m,
            self.y0_m + (j as f64 + 0.5) * self.step_m,
        )
    }

    /// Distance from `p` to the nearest obstacle cell's centre (m); outside the window nothing is
    /// known, which the planner treats as free (`noDataObstacle false`).
    pub fn clearance(&self, p: Vec2) -> f64 {
        self.index(p)
            .map_or(f64::INFINITY, |i| self.clearance_m[i] as f64)
    }

    /// Clearance of cell `index`.
    pub fn clearance_at(&self, index: usize) -> f64 {
        self.clearance_m[index] as f64
    }

    /// The obstacles as the local planner sees them within `radius_m` of `p`: the occupied cells
    /// merged into `voxel_m` voxels (map-aligned), one point per voxel at the mean of its cells'
    /// centres, with the number of height layers holding returns (the planner down-samples in 3-D,
    /// so a tall thin leg is several points and a low edge one).
    pub fn obstacle_points(&self, p: Vec2, radius_m: f64) -> Vec<(Vec2, u32)> {
        let v = self.voxel_m;
        let k = (radius_m / v).ceil() as i64 + 1;
        let (vx0, vy0) = ((p.x / v).floor() as i64 - k, (p.y / v).floor() as i64 - k);
        let side = (2 * k + 1) as usize;
        // Per voxel: sum of cell centres, cell count, layer mask.
        let mut acc: Vec<(Vec2, u32, u8)> = vec![(Vec2::default(), 0, 0); side * side];
        let kc = (radius_m / self.step_m).ceil() as i64 + 1;
        // The cell of `p`, possibly outside the window (the loops clamp to it).
        let ci = ((p.x - self.x0_m) / self.step_m).floor() as i64;
        let cj = ((p.y - self.y0_m) / self.step_m).floor() as i64;
        for j in (cj - kc).max(0)..=(cj + kc).min(self.n as i64 - 1) {
            for i in (ci - kc).max(0)..=(ci + kc).min(self.n as i64 - 1) {
                let idx = j as usize * self.n + i as usize;
                if self.layers[idx] == 0 {
                    continue;
                }
                let c = self.centre(idx);
                if c.distance(p) > radius_m + v {
                    continue;
                }
                let (vx, vy) = (
                    (c.x / v).floor() as i64 - vx0,
                    (c.y / v).floor() as i64 - vy0,
                );
                if vx < 0 || vy < 0 || vx >= side as i64 || vy >= side as i64 {
                    continue;
                }
                let a = &mut acc[vy as usize * side + vx as usize];
                a.0 = a.0 + c;
                a.1 += 1;
                a.2 |= self.layers[idx];
            }
        }
        acc.into_iter()
            .filter(|a| a.1 > 0)
            .map(|(sum, n, mask)| (sum * (1.0 / n as f64), mask.count_ones()))
            .filter(|(c, _)| c.distance(p) <= radius_m)
            .collect()
    }

    /// The lower edge of the highest `voxel_m` layer holding obstacle returns in cell `index`
    /// (m above the ground), `None` for a free cell.
    pub fn top_layer_m(&self, index: usize) -> Option<f64> {
        let l = self.layers[index];
        (l != 0).then(|| (7 - l.leading_zeros()) as f64 * self.voxel_m)
    }

    /// The obstacles the local planner counts within `radius_m` of `p`, each standing for one
    /// point: inside the latest terrain map's square its own points, down-sampled in 3-D as the
    /// planner does (the planner reads only `/terrain_map`, cmu-platform.md 2.2: a surface whose
    /// local ground is its own top, such as a bed's middle, is no obstacle to it); outside, where
    /// the robot has no terrain map yet, the accumulated scan's [`ObstacleGrid::obstacle_points`].
    pub fn planner_obstacles(&self, p: Vec2, radius_m: f64) -> Vec<(Vec2, u32)> {
        let Some((c, h)) = self.terrain_window else {
            return self.obstacle_points(p, radius_m);
        };
        let inside = |q: Vec2| (q.x - c.x).abs() <= h && (q.y - c.y).abs() <= h;
        let mut out: Vec<(Vec2, u32)> = self
            .terrain_voxels
            .iter()
            .filter(|q| q.distance(p) < radius_m)
            .map(|q| (*q, 1))
            .collect();
        if !(inside(p + Vec2::new(-radius_m, -radius_m))
            && inside(p + Vec2::new(radius_m, radius_m)))
        {
            out.extend(
                self.obstacle_points(p, radius_m)
                    .into_iter()
                    .filter(|(q, _)| !inside(*q)),
            );
        }
        out
    }

    /// Whether cell `index` holds traversable points.
    pub fn traversable_at(&self, index: usize) -> bool {
        self.traversable[index]
    }
}

/// One centroid (x, y) per `voxel_m` 3-D voxel of `points`, in a fixed order (sorted by voxel).
fn voxel_centroids(points: impl Iterator<Item = [f32; 3]>, voxel_m: f64) -> Vec<Vec2> {
    let v = voxel_m.max(0.01);
    let mut keyed: Vec<((i64, i64, i64), Vec2)> = points
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .map(|p| {
            let q = Vec2::new(p[0] as f64, p[1] as f64);
            let key = (
                (q.x / v).floor() as i64,
                (q.y / v).floor() as i64,
                (p[2] as f64 / v).floor() as i64,
            );
            (key, q)
        })
        .collect();
    keyed.sort_unstable_by_key(|a| a.0);
    let mut out = Vec::new();
    let mut i = 0;
    while i < keyed.len() {
        let key = keyed[i].0;
        let (mut sum, mut n) = (Vec2::default(), 0usize);
        while i < keyed.len() && keyed[i].0 == key {
            sum = sum + keyed[i].1;
            n += 1;
            i += 1;
        }
        out.push(sum * (1.0 / n as f64));
    }
    out
}

/// Exact Euclidean distance transform (Felzenszwalb and Huttenlocher), in metres, to the nearest
/// occupied cell; all-free grids give infinity.
fn distance_transform(occupied: &[bool], n: usize, step_m: f64) -> Vec<f32> {
    // Larger than any squared distance in cells, small enough that q^2 still counts next to it.
    const INF: f64 = 1e10;
    let mut f: Vec<f64> = occupied
        .iter()
        .map(|&o| if o { 0.0 } else { INF })
        .collect();
    let mut line = vec![0.0; n];
    let mut out = vec![0.0; n];
    let mut v = vec![0usize; n];
    let mut z = vec![0.0; n + 1];
    // Columns, then rows.
    for i in 0..n {
        for j in 0..n {
            line[j] = f[j * n + i];
        }
        edt_1d(&line, &mut out, &mut v, &mut z);
        for j in 0..n {
            f[j * n + i] = out[j];
        }
    }
    for j in 0..n {
        line.copy_from_slice(&f[j * n..(j + 1) * n]);
        edt_1d(&line, &mut out, &mut v, &mut z);
        f[j * n..(j + 1) * n].copy_from_slice(&out);
    }
    f.iter()
        .map(|&d2| {
            if d2 >= INF / 2.0 {
                f32::INFINITY
            } else {
                (d2.sqrt() * step_m) as f32
            }
        })
        .collect()
}

/// Squared distance transform of one line (lower envelope of parabolas).
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let s_of =
            |p: usize| ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
        let mut s = s_of(v[k]);
        // z[0] is -inf, so the loop ends at k = 0 at the latest.
        while s <= z[k] {
            k -= 1;
            s = s_of(v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_transform_matches_brute_force() {
        let n = 23;
        let mut occ = vec![false; n * n];
        for &(i, j) in &[(3usize, 4usize), (17, 2), (10, 20), (11, 11)] {
            occ[j * n + i] = true;
        }
        let d = distance_transform(&occ, n, 0.1);
        for j in 0..n {
            for i in 0..n {
                let brute = occ
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| **o)
                    .map(|(k, _)| {
                        let (a, b) = ((k % n) as f64, (k / n) as f64);
                        ((a - i as f64).powi(2) + (b - j as f64).powi(2)).sqrt() * 0.1
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!((d[j * n + i] as f64 - brute).abs() < 1e-5, "{i},{j}");
            }
        }
        assert!(distance_transform(&[false; 4], 2, 0.1)[0].is_infinite());
    }

    #[test]
    fn floor_and_ceiling_returns_are_not_obstacles() {
        let p = GridParams::default();
        let pts = [
            [1.0f32, 0.0, 0.05],
            [1.0, 0.0, 0.06],
            [1.0, 0.0, 2.4],
            [1.0, 0.0, 2.45],
        ];
        let g = ObstacleGrid::from_points(Vec2::new(0.0, 0.0), &p, 0.0, pts, []);
        assert!(g.clearance(Vec2::new(1.0, 0.0)).is_infinite());
        let one = [[1.0f32, 0.0, 0.5]];
        let g = ObstacleGrid::from_points(Vec2::new(0.0, 0.0), &p, 0.0, one, []);
        assert!(
            g.clearance(Vec2::new(1.0, 0.0)).is_infinite(),
            "one return is noise (pointPerPathThre 2)"
        );
    }
}
