//! Terrain analysis: makes `/terrain_map` from registered scans the way the challenge's
//! `terrainAnalysis` node does (cmu-platform.md section 1.4, `terrain_analysis.launch`). The local
//! planner reads only this map: a terrain point whose intensity (height above the local ground)
//! exceeds 0.15 m is an obstacle to it.
//!
//! Each [`TerrainAnalysis::update`]:
//! 1. crops the scan to `z - sensorZ` in `(minRelZ - disRatioZ*d, maxRelZ + disRatioZ*d)` and to the
//!    rolling grid's reach ([`TerrainParams::keep_radius_m`]), `d` the horizontal distance;
//! 2. folds it into the accumulated cloud, down-sampled on a `scanVoxelSize` 0.05 m voxel grid: each
//!    voxel keeps the centroid of its returns and the stamp it was last seen;
//! 3. drops voxels last seen `decayTime` 2.0 s ago or earlier unless within `noDecayDis` 4.0 m of the
//!    vehicle, and those leaving the crop band of step 1 around the current pose;
//! 4. estimates the ground of each 0.2 m planar cell of the 51 x 51 window (about +-5.1 m): every point
//!    with `z - sensorZ` in `(minRelZ, maxRelZ)` adds its z to the 3 x 3 cells around its own, and
//!    the ground is the `quantileZ` 0.25 quantile of those samples;
//! 5. outputs each accumulated point with `z - sensorZ` in `(minRelZ, maxRelZ)`, `0 <= z - ground <
//!    vehicleHeight` (1.5 m) in a cell with at least `minBlockPointNum` 10 samples, with
//!    intensity = `z - ground`.
//!
//! Not imitated: `/map_clearing`; the platform's lazy re-down-sampling of a 1 m terrain voxel
//! (only after 100 new points or 2 s), which the exact per-update decay above replaces; and
//! dynamic-obstacle clearing (`clearDyObs`). Clearing has effects in a static scene too. It hides a
//! 0.2 m cell whose stored points lie in the lidar's vertical field (+-16 degrees, or within 0.2 m
//! of sensor height) and above `minDyObsRelZ` when the current sweep has no return above that
//! height in the cell: surfaces occluded now, and anything within `minDyObsDis` 0.3 m that the
//! lidar cannot see there (below about 0.68 m at 0.25 m range). It does not thin the noise in
//! front of a surface, because the surface's own returns keep its cell. Leaving it out keeps low
//! obstacles near the robot in the map where the platform would forget them.
//!
//! Cost: flat arrays and one hash map keyed by the packed integer voxel (`geometry::voxel`), with a
//! small cache of recently touched voxels in front of it; each point's z is written once into its cell's run of a
//! reused buffer and each cell gathers its neighbours' runs, so an update allocates nothing per
//! point and reads its buffers in order.
//!
//! ```
//! use embodied_nav_mcp::contract::{PointXyzi, RegisteredScan};
//! use embodied_nav_mcp::geometry::Pose;
//! use embodied_nav_mcp::sim::terrain::{TerrainAnalysis, TerrainParams};
//! let mut terrain = TerrainAnalysis::new(TerrainParams::default());
//! // A 2 m x 2 m patch of floor 1 m ahead, 0.05 m apart.
//! let points = (0..1600)
//!     .map(|k| PointXyzi { x: 1.0 + (k % 40) as f32 * 0.05, y: -1.0 + (k / 40) as f32 * 0.05,
//!                          z: 0.0, intensity: 0.0 })
//!     .collect();
//! let map = terrain.update(&RegisteredScan { points }, &Pose::new(0.0, 0.0, 0.75, 0.0), 0);
//! assert!(!map.points.is_empty());
//! assert!(map.points.iter().all(|p| p.intensity.abs() < 1e-6)); // flat floor: height 0
//! ```

use crate::contract::{PointXyzi, RegisteredScan, TerrainMap};
use crate::geometry::Pose;
use crate::geometry::order::{f32_from_key, f32_key};
use crate::geometry::voxel::{RecentSlots, VoxelMap, floor_i64, pack_voxel_key};

/// Parameters of terrain analysis; defaults are the challenge's `terrain_analysis.launch` values.
#[derive(Debug, Clone, PartialEq)]
pub struct TerrainParams {
    /// Down-sampling voxel of the accumulated cloud (m), `scanVoxelSize` 0.05.
    pub scan_voxel_size_m: f64,
    /// Points not seen for this long are dropped (s), `decayTime` 2.0 ...
    pub decay_time_s: f64,
    /// ... unless within this horizontal distance of the vehicle (m), `noDecayDis` 4.0.
    pub no_decay_dis_m: f64,
    /// Horizontal reach of the accumulated cloud (m): the rolling grid of 21 x 21 terrain voxels of
    /// `terrainVoxelSize` 1.0 m keeps points closer than `terrainVoxelSize * (terrainVoxelHalfWidth
    /// + 1)` = 11.0 m.
    pub keep_radius_m: f64,
    /// Planar cell of the ground estimate (m), `planarVoxelSize` 0.2.
    pub planar_voxel_size_m: f64,
    /// Cells each side of the vehicle's cell, `planarVoxelHalfWidth` 25 (51 x 51 cells, +-5.1 m).
    pub planar_voxel_half_width: usize,
    /// Quantile of the 3 x 3 neighbourhood's z samples taken as ground, `quantileZ` 0.25.
    pub quantile_z: f64,
    /// A cell needs this many z samples to output points, `minBlockPointNum` 10.
    pub min_block_point_num: usize,
    /// Points this far or farther above the ground are not output (m), `vehicleHeight` 1.5.
    pub vehicle_height_m: f64,
    /// Lower bound of `z - sensorZ` (m), `minRelZ` -1.5.
    pub min_rel_z_m: f64,
    /// Upper bound of `z - sensorZ` (m), `maxRelZ` 0.5.
    pub max_rel_z_m: f64,
    /// Widening of the input crop band per metre of horizontal distance, `disRatioZ` 0.2.
    pub dis_ratio_z: f64,
}

impl Default for TerrainParams {
    fn default() -> Self {
        TerrainParams {
            scan_voxel_size_m: 0.05,
            decay_time_s: 2.0,
            no_decay_dis_m: 4.0,
            keep_radius_m: 11.0,
            planar_voxel_size_m: 0.2,
            planar_voxel_half_width: 25,
            quantile_z: 0.25,
            min_block_point_num: 10,
            vehicle_height_m: 1.5,
            min_rel_z_m: -1.5,
            max_rel_z_m: 0.5,
            dis_ratio_z: 0.2,
        }
    }
}

/// One down-sampled voxel of the accumulated cloud.
#[derive(Debug, Clone, Copy)]
struct VoxelPoint {
    key: u64,
    /// Centroid of the returns merged into this voxel (map frame, m).
    x: f32,
    y: f32,
    z: f32,
    returns: u32,
    last_seen_ns: u64,
    /// False once decayed: the slot waits to be revived by a new return or compacted away.
    alive: bool,
}

/// Entries of the voxel lookup cache (2^15: 512 KiB), about the voxels one sweep touches.
const RECENT_BITS: u32 = 15;

/// Marks a point outside the output band or the planar window in the per-update cell list.
const NO_CELL: u32 = u32::MAX;

/// The rolling terrain state: the accumulated, down-sampled cloud and reusable ground buffers.
#[derive(Debug, Clone)]
pub struct TerrainAnalysis {
    params: TerrainParams,
    /// Accumulated voxels in the order they were first seen (which makes the output order
    /// deterministic whatever the hash map does). Decayed voxels stay as tombstones until they are
    /// more than the live ones, so decay costs no hash-map work.
    points: Vec<VoxelPoint>,
    /// Packed voxel index -> position in `points` (tombstones included).
    index: VoxelMap<u32>,
    /// Tombstones in `points`.
    dead: usize,
    /// Slots of recently looked-up voxels, in cache where `index` is not; cleared when compaction
    /// moves the slots.
    recent: RecentSlots,
    /// Per point of this update: its planar cell in the window, or [`NO_CELL`].
    point_cell: Vec<u32>,
    /// Per cell of the window widened by one cell each side: where the z of the points lying in it
    /// start in `own_samples` (one entry more than cells).
    own_start: Vec<u32>,
    /// Write cursor per widened cell while filling `own_samples`.
    own_fill: Vec<u32>,
    /// The z of the points in the output band, widened cell after widened cell.
    own_samples: Vec<f32>,
    /// One window cell's 3 x 3 neighbourhood of samples as [`f32_key`]s, gathered for the
    /// quantile.
    gathered: Vec<i32>,
    /// Per planar cell: how many z samples its 3 x 3 neighbourhood holds.
    cell_count: Vec<u32>,
    /// Per planar cell: the ground estimate of this update.
    cell_ground: Vec<f32>,
}

impl TerrainAnalysis {
    pub fn new(params: TerrainParams) -> Self {
        let cells = params.planar_width() * params.planar_width();
        let widened = (params.planar_width() + 2) * (params.planar_width() + 2);
        TerrainAnalysis {
            points: Vec::new(),
            index: VoxelMap::default(),
            dead: 0,
            recent: RecentSlots::new(RECENT_BITS),
            point_cell: Vec::new(),
            own_start: vec![0; widened + 1],
            own_fill: vec![0; widened],
            own_samples: Vec::new(),
            gathered: Vec::new(),
            cell_count: vec![0; cells],
            cell_ground: vec![0.0; cells],
            params,
        }
    }

    pub fn params(&self) -> &TerrainParams {
        &self.params
    }

    /// Number of down-sampled points accumulated (after the last update's decay).
    pub fn accumulated_len(&self) -> usize {
        self.points.len() - self.dead
    }

    /// Fold in one registered scan taken at sensor pose `pose` at platform time `stamp_ns` and
    /// return the new terrain map (points within the planar window, intensity = height above the
    /// local ground).
    pub fn update(&mut self, scan: &RegisteredScan, pose: &Pose, stamp_ns: u64) -> TerrainMap {
        self.accumulate(scan, pose, stamp_ns);
        self.decay(pose, stamp_ns);
        self.estimate_ground(pose);
        self.output()
    }

    /// Whether `z - sensorZ` lies in the input crop band at squared horizontal distance `dis2`.
    fn in_crop_band(&self, rel_z_m: f64, dis2_m2: f64) -> bool {
        let p = &self.params;
        if dis2_m2 >= p.keep_radius_m * p.keep_radius_m {
            return false;
        }
        let dis_m = dis2_m2.sqrt();
        rel_z_m > p.min_rel_z_m - p.dis_ratio_z * dis_m
            && rel_z_m < p.max_rel_z_m + p.dis_ratio_z * dis_m
    }

    fn accumulate(&mut self, scan: &RegisteredScan, pose: &Pose, stamp_ns: u64) {
        let inv_voxel = 1.0 / self.params.scan_voxel_size_m;
        // The previous return's voxel and slot.
        let mut last: Option<(u64, u32)> = None;
        for q in &scan.points {
            if !(q.x.is_finite() && q.y.is_finite() && q.z.is_finite()) {
                continue;
            }
            let (x, y, z) = (f64::from(q.x), f64::from(q.y), f64::from(q.z));
            let (dx, dy) = (x - pose.x, y - pose.y);
            if !self.in_crop_band(z - pose.z, dx * dx + dy * dy) {
                continue;
            }
            let Some(key) = pack_voxel_key(
                floor_i64(x * inv_voxel),
                floor_i64(y * inv_voxel),
                floor_i64(z * inv_voxel),
            ) else {
                continue;
            };
            let fresh = VoxelPoint {
                key,
                x: q.x,
                y: q.y,
                z: q.z,
                returns: 1,
                last_seen_ns: stamp_ns,
                alive: true,
            };
            // Consecutive returns along a ring often share a voxel: the previous one's slot
            // answers those without a lookup. A sweep from about the same place hits the last
            // sweep's voxels: the recent slots answer those without the map.
            let repeat = last.is_some_and(|(k, _)| k == key);
            let slot = match last {
                Some((_, slot)) if repeat => Some(slot),
                _ => self
                    .recent
                    .get(key)
                    .or_else(|| self.index.get(&key).copied()),
            };
            match slot {
                Some(slot) => {
                    let v = &mut self.points[slot as usize];
                    if v.alive {
                        v.returns = v.returns.saturating_add(1);
                        let w = 1.0 / v.returns as f32;
                        v.x += (q.x - v.x) * w;
                        v.y += (q.y - v.y) * w;
                        v.z += (q.z - v.z) * w;
                        v.last_seen_ns = stamp_ns;
                    } else {
                        // A decayed voxel seen again starts afresh, as a new point would.
                        *v = fresh;
                        self.dead -= 1;
                    }
                    if !repeat {
                        self.recent.put(key, slot);
                    }
                    last = Some((key, slot));
                }
                None => {
                    let slot = self.points.len() as u32;
                    self.index.insert(key, slot);
                    self.points.push(fresh);
                    self.recent.put(key, slot);
                    last = Some((key, slot));
                }
            }
        }
    }

    /// Drop stale points (`decayTime` unless within `noDecayDis`) and points that left the crop
    /// band. Dropped points become tombstones; when they outnumber the live ones the cloud is
    /// compacted (keeping order) and the index rebuilt, so the amortised cost stays per point.
    fn decay(&mut self, pose: &Pose, stamp_ns: u64) {
        let decay_ns = (self.params.decay_time_s * 1e9).max(0.0) as u64;
        let no_decay2 = self.params.no_decay_dis_m * self.params.no_decay_dis_m;
        for k in 0..self.points.len() {
            let v = self.points[k];
            if !v.alive {
                continue;
            }
            let (dx, dy) = (f64::from(v.x) - pose.x, f64::from(v.y) - pose.y);
            let dis2 = dx * dx + dy * dy;
            let fresh = stamp_ns.saturating_sub(v.last_seen_ns) < decay_ns || dis2 < no_decay2;
            if !(fresh && self.in_crop_band(f64::from(v.z) - pose.z, dis2)) {
                self.points[k].alive = false;
                self.dead += 1;
            }
        }
        if self.dead > self.points.len() - self.dead {
            self.points.retain(|v| v.alive);
            self.dead = 0;
            self.index.clear();
            self.recent.clear();
            for (slot, v) in self.points.iter().enumerate() {
                self.index.insert(v.key, slot as u32);
            }
        }
    }

    /// Ground per planar cell: every live point in the output band adds its z to the 3 x 3 cells
    /// around its own; the ground is the `quantileZ` quantile of a cell's samples. Each point's z
    /// is written once, into its own cell's run of one flat buffer (a counting sort over the window
    /// widened by a cell each side); a window cell then gathers its nine neighbours' runs, which
    /// reads memory in order where writing nine copies would scatter. The gathered samples are the
    /// same multiset as a per-cell list's, so the selected quantile is the same value.
    fn estimate_ground(&mut self, pose: &Pose) {
        let width = self.params.planar_width() as i64;
        let wide = width + 2;
        let size = self.params.planar_voxel_size_m;
        let half = self.params.planar_voxel_half_width as i64;
        let (min_rel, max_rel) = (self.params.min_rel_z_m, self.params.max_rel_z_m);
        let widened = (wide * wide) as usize;
        // Pass 1: each point's cell (possibly just outside the window) and the counts per cell.
        self.point_cell.clear();
        let counts = &mut self.own_fill;
        counts.iter_mut().for_each(|c| *c = 0);
        for v in &self.points {
            let rel = f64::from(v.z) - pose.z;
            if !(v.alive && rel > min_rel && rel < max_rel) {
                self.point_cell.push(NO_CELL);
                continue;
            }
            let ix = floor_i64((f64::from(v.x) - pose.x + size / 2.0) / size) + half;
            let iy = floor_i64((f64::from(v.y) - pose.y + size / 2.0) / size) + half;
            // Points up to one cell outside the window still feed the edge cells, as on the platform.
            if ix < -1 || iy < -1 || ix > width || iy > width {
                self.point_cell.push(NO_CELL);
                continue;
            }
            // Packed with an offset of 1 so the cells just outside stay representable.
            let packed = ((ix + 1) * wide + iy + 1) as u32;
            self.point_cell.push(packed);
            counts[packed as usize] += 1;
        }
        let mut total = 0u32;
        for (c, start) in self.own_start.iter_mut().take(widened).enumerate() {
            *start = total;
            total += counts[c];
            counts[c] = *start;
        }
        self.own_start[widened] = total;
        // Pass 2: each point's z into its own cell's run; `own_fill` holds the write cursors.
        self.own_samples.clear();
        self.own_samples.resize(total as usize, 0.0);
        for (v, &packed) in self.points.iter().zip(&self.point_cell) {
            if packed == NO_CELL {
                continue;
            }
            let cursor = &mut self.own_fill[packed as usize];
            self.own_samples[*cursor as usize] = v.z;
            *cursor += 1;
        }
        // Pass 3: per window cell, its 3 x 3 neighbours' runs (widened cells ix .. ix + 2).
        let quantile = self.params.quantile_z;
        for ix in 0..width {
            for iy in 0..width {
                let c = (ix * width + iy) as usize;
                self.gathered.clear();
                for nx in ix..ix + 3 {
                    let row = (nx * wide) as usize;
                    let (a, b) = (
                        self.own_start[row + iy as usize] as usize,
                        self.own_start[row + iy as usize + 3] as usize,
                    );
                    self.gathered
                        .extend(self.own_samples[a..b].iter().map(|&z| f32_key(z)));
                }
                let n = self.gathered.len();
                self.cell_count[c] = n as u32;
                if n == 0 {
                    continue;
                }
                // The platform sorts and takes element int(quantileZ * n); selection gives the same.
                let at = ((quantile * n as f64) as usize).min(n - 1);
                let (_, q, _) = self.gathered.select_nth_unstable(at);
                self.cell_ground[c] = f32_from_key(*q);
            }
        }
    }

    /// Points of the window whose cell has enough samples and whose height above its ground is in
    /// `[0, vehicleHeight)`.
    fn output(&self) -> TerrainMap {
        let width = self.params.planar_width() as i64;
        let vehicle_height = self.params.vehicle_height_m as f32;
        let mut points = Vec::with_capacity(self.accumulated_len());
        for (v, &packed) in self.points.iter().zip(&self.point_cell) {
            if packed == NO_CELL {
                continue;
            }
            let (ix, iy) = unpack_cell(packed, width);
            if !((0..width).contains(&ix) && (0..width).contains(&iy)) {
                continue;
            }
            let cell = (ix * width + iy) as usize;
            if (self.cell_count[cell] as usize) < self.params.min_block_point_num {
                continue;
            }
            let height = v.z - self.cell_ground[cell];
            if (0.0..vehicle_height).contains(&height) {
                points.push(PointXyzi {
                    x: v.x,
                    y: v.y,
                    z: v.z,
                    intensity: height,
                });
            }
        }
        TerrainMap { points }
    }
}

/// The planar cell (column, row) packed by `estimate_ground`, which may lie one cell outside.
fn unpack_cell(packed: u32, width: i64) -> (i64, i64) {
    let p = i64::from(packed);
    (p / (width + 2) - 1, p % (width + 2) - 1)
}

impl TerrainParams {
    /// Planar cells per side of the window (51).
    pub fn planar_width(&self) -> usize {
        2 * self.planar_voxel_half_width + 1
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    const SENSOR: Pose = Pose::new(0.0, 0.0, 0.75, 0.0);
    const S: u64 = 1_000_000_000;

    fn pt(x: f64, y: f64, z: f64) -> PointXyzi {
        PointXyzi {
            x: x as f32,
            y: y as f32,
            z: z as f32,
            intensity: 0.0,
        }
    }

    /// Floor points 0.05 m apart (voxel centres, so each is its own voxel) over `x0..x1, y0..y1`.
    fn floor(x0: f64, x1: f64, y0: f64, y1: f64, z: f64) -> Vec<PointXyzi> {
        let step = 0.05;
        let nx = ((x1 - x0) / step).round() as i64;
        let ny = ((y1 - y0) / step).round() as i64;
        let mut out = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                out.push(pt(
                    x0 + (i as f64 + 0.5) * step,
                    y0 + (j as f64 + 0.5) * step,
                    z + 0.01,
                ));
            }
        }
        out
    }

    fn scan(points: Vec<PointXyzi>) -> RegisteredScan {
        RegisteredScan { points }
    }

    fn near(map: &TerrainMap, x: f64, y: f64, r: f64) -> Vec<PointXyzi> {
        map.points
            .iter()
            .copied()
            .filter(|p| (f64::from(p.x) - x).hypot(f64::from(p.y) - y) < r)
            .collect()
    }

    #[test]
    fn flat_floor_has_zero_height_and_nothing_above_the_band() {
        let mut t = TerrainAnalysis::new(TerrainParams::default());
        let mut points = floor(-6.0, 6.0, -6.0, 6.0, 0.0);
        // Above maxRelZ (0.5 m over the sensor): in the crop band far out, never in the output.
        points.push(pt(4.0, 0.0, 0.75 + 0.6));
        points.push(pt(4.0, 1.0, 0.75 + 1.2));
        let map = t.update(&scan(points), &SENSOR, 0);
        assert!(map.points.len() > 40_000, "{}", map.points.len());
        assert!(map.points.iter().all(|p| p.intensity.abs() < 1e-6));
        assert!(map.points.iter().all(|p| f64::from(p.z) - 0.75 < 0.5));
        // The window is the 51 x 51 cells of 0.2 m: [-5.1, 5.1).
        assert!(
            map.points
                .iter()
                .all(|p| p.x.abs() <= 5.1 && p.y.abs() <= 5.1)
        );
        assert!(map.points.iter().any(|p| p.x > 5.0) && map.points.iter().any(|p| p.x < -5.0));
    }

    #[test]
    fn a_box_side_reads_as_its_height_above_the_floor() {
        let mut t = TerrainAnalysis::new(TerrainParams::default());
        // Floor everywhere but under a 1 m x 1 m x 0.8 m box at x 2..3, whose near face the lidar sees.
        let mut points: Vec<PointXyzi> = floor(-3.0, 5.0, -3.0, 3.0, 0.0)
            .into_iter()
            .filter(|p| !(p.x > 2.0 && p.x < 3.0 && p.y.abs() < 0.5))
            .collect();
        for iy in 0..20 {
            for iz in 0..16 {
                points.push(pt(2.0, -0.475 + iy as f64 * 0.05, 0.035 + iz as f64 * 0.05));
            }
        }
        let map = t.update(&scan(points), &SENSOR, 0);
        let face = near(&map, 2.0, 0.0, 0.45);
        let top = face.iter().map(|p| p.intensity).fold(0.0f32, f32::max);
        assert!((top - 0.8).abs() < 0.06, "face top reads {top}");
        // Every face point reads its own height above the floor (z = 0.01).
        for p in face.iter().filter(|p| p.x > 1.99) {
            assert!((p.intensity - (p.z - 0.01)).abs() < 1e-4, "{p:?}");
        }
        // Away from the box the floor is flat.
        assert!(
            near(&map, -1.0, 0.0, 0.5)
                .iter()
                .all(|p| p.intensity.abs() < 1e-6)
        );
    }

    #[test]
    fn stale_points_decay_beyond_no_decay_distance_only() {
        let mut t = TerrainAnalysis::new(TerrainParams::default());
        let mut points = floor(1.7, 2.3, -0.3, 0.3, 0.0); // within 4 m
        points.extend(floor(4.3, 4.9, -0.3, 0.3, 0.0)); // beyond 4 m, inside the window
        let map = t.update(&scan(points), &SENSOR, 0);
        assert!(!near(&map, 2.0, 0.0, 0.2).is_empty());
        assert!(!near(&map, 4.6, 0.0, 0.2).is_empty());
        // 1.8 s later both are still there (decayTime 2.0 s).
        let map = t.update(&scan(vec![]), &SENSOR, 18 * S / 10);
        assert!(!near(&map, 4.6, 0.0, 0.2).is_empty());
        // 2.2 s after they were seen the far one is gone, the near one stays.
        let map = t.update(&scan(vec![]), &SENSOR, 22 * S / 10);
        assert!(near(&map, 4.6, 0.0, 0.5).is_empty());
        assert!(!near(&map, 2.0, 0.0, 0.2).is_empty());
        // Seen again, a point is fresh again.
        let map = t.update(&scan(floor(4.3, 4.9, -0.3, 0.3, 0.0)), &SENSOR, 3 * S);
        assert!(!near(&map, 4.6, 0.0, 0.2).is_empty());
    }

    #[test]
    fn cells_with_fewer_than_ten_samples_give_nothing() {
        let mut t = TerrainAnalysis::new(TerrainParams::default());
        // Nine distinct voxels inside one 0.2 m cell (x, y in 1.9..2.1), far from anything else.
        let cluster: Vec<PointXyzi> = (0..9)
            .map(|k| {
                pt(
                    1.925 + (k % 3) as f64 * 0.05,
                    -0.075 + (k / 3) as f64 * 0.05,
                    0.3,
                )
            })
            .collect();
        let map = t.update(&scan(cluster.clone()), &SENSOR, 0);
        assert!(map.points.is_empty(), "{:?}", map.points);
        // A tenth voxel in the same cell reaches minBlockPointNum.
        let mut ten = cluster;
        ten.push(pt(2.075, 0.075, 0.3));
        let mut t = TerrainAnalysis::new(TerrainParams::default());
        let map = t.update(&scan(ten), &SENSOR, 0);
        assert_eq!(map.points.len(), 10);
    }

    #[test]
    fn input_is_cropped_by_a_distance_widened_band_and_voxelised() {
        let mut t = TerrainAnalysis::new(TerrainParams::default());
        let points = vec![
            // d = 1 m: band is (-1.7, 0.7) around the sensor.
            pt(1.0, 0.0, 0.75 - 1.8),  // below: dropped
            pt(1.0, 0.1, 0.75 + 0.65), // kept (stored; above the output band)
            // d = 3 m: band is (-2.1, 1.1).
            pt(3.0, 0.0, 0.75 - 1.8), // kept
            // Two returns in one 0.05 m voxel merge into one.
            pt(2.01, 2.01, 0.02),
            pt(2.03, 2.04, 0.04),
            // Beyond the 11 m reach.
            pt(11.5, 0.0, 0.0),
        ];
        t.update(&scan(points), &SENSOR, 0);
        assert_eq!(t.accumulated_len(), 3);
        let merged = t.points.iter().find(|v| v.x > 1.5 && v.y > 1.5).copied();
        let merged = merged.map(|v| (v.x, v.y, v.z, v.returns));
        assert_eq!(merged.map(|m| m.3), Some(2));
        let (x, y, z, _) = merged.unwrap_or_default();
        assert!((x - 2.02).abs() < 1e-5 && (y - 2.025).abs() < 1e-5 && (z - 0.03).abs() < 1e-5);
    }

    #[test]
    fn points_leaving_the_band_as_the_vehicle_moves_are_dropped() {
        let mut t = TerrainAnalysis::new(TerrainParams::default());
        t.update(&scan(floor(-1.0, 1.0, -1.0, 1.0, 0.0)), &SENSOR, 0);
        let n = t.accumulated_len();
        assert_eq!(n, 1600);
        // 12 m away the patch is beyond the rolling grid's reach.
        t.update(&scan(vec![]), &Pose::new(12.0, 0.0, 0.75, 0.0), S / 5);
        assert_eq!(t.accumulated_len(), 0);
    }

    #[test]
    fn updates_are_deterministic() {
        let points = floor(-6.0, 6.0, -6.0, 6.0, 0.0);
        let run = || {
            let mut t = TerrainAnalysis::new(TerrainParams::default());
            let a = t.update(&scan(points.clone()), &SENSOR, 0);
            let b = t.update(
                &scan(points.clone()),
                &Pose::new(0.5, 0.2, 0.75, 0.3),
                S / 5,
            );
            (a, b)
        };
        assert_eq!(run(), run());
    }

    /// The same semantics written the plain way (a map that forgets decayed voxels, a sorted list per
    /// cell): the fast implementation's tombstones, compaction and counting sort must not change a
    /// single output bit over a drive with decay, revival and compaction.
    fn reference_update(
        state: &mut HashMap<u64, VoxelPoint>,
        p: &TerrainParams,
        scan: &RegisteredScan,
        pose: &Pose,
        stamp_ns: u64,
    ) -> Vec<PointXyzi> {
        let band = |rel: f64, d: f64| {
            d < p.keep_radius_m
                && rel > p.min_rel_z_m - p.dis_ratio_z * d
                && rel < p.max_rel_z_m + p.dis_ratio_z * d
        };
        let dist = |x: f32, y: f32| (f64::from(x) - pose.x).hypot(f64::from(y) - pose.y);
        for q in &scan.points {
            if !band(f64::from(q.z) - pose.z, dist(q.x, q.y)) {
                continue;
            }
            let v = 1.0 / p.scan_voxel_size_m;
            let key = pack_voxel_key(
                (f64::from(q.x) * v).floor() as i64,
                (f64::from(q.y) * v).floor() as i64,
                (f64::from(q.z) * v).floor() as i64,
            )
            .unwrap_or(0);
            let e = state.entry(key).or_insert(VoxelPoint {
                key,
                x: q.x,
                y: q.y,
                z: q.z,
                returns: 0,
                last_seen_ns: stamp_ns,
                alive: true,
            });
            e.returns += 1;
            if e.returns > 1 {
                let w = 1.0 / e.returns as f32;
                e.x += (q.x - e.x) * w;
                e.y += (q.y - e.y) * w;
                e.z += (q.z - e.z) * w;
            }
            e.last_seen_ns = stamp_ns;
        }
        let decay_ns = (p.decay_time_s * 1e9) as u64;
        state.retain(|_, v| {
            let d = dist(v.x, v.y);
            (stamp_ns - v.last_seen_ns < decay_ns || d < p.no_decay_dis_m)
                && band(f64::from(v.z) - pose.z, d)
        });
        let w = p.planar_width() as i64;
        let half = p.planar_voxel_half_width as i64;
        let size = p.planar_voxel_size_m;
        let cell = |v: &VoxelPoint| {
            (
                ((f64::from(v.x) - pose.x + size / 2.0) / size).floor() as i64 + half,
                ((f64::from(v.y) - pose.y + size / 2.0) / size).floor() as i64 + half,
            )
        };
        let in_out = |v: &VoxelPoint| {
            let rel = f64::from(v.z) - pose.z;
            rel > p.min_rel_z_m && rel < p.max_rel_z_m
        };
        let mut elev = vec![Vec::<f32>::new(); (w * w) as usize];
        for v in state.values().filter(|v| in_out(v)) {
            let (ix, iy) = cell(v);
            for nx in ix - 1..=ix + 1 {
                for ny in iy - 1..=iy + 1 {
                    if (0..w).contains(&nx) && (0..w).contains(&ny) {
                        elev[(nx * w + ny) as usize].push(v.z);
                    }
                }
            }
        }
        for e in &mut elev {
            e.sort_by(f32::total_cmp);
        }
        let mut out = Vec::new();
        for v in state.values().filter(|v| in_out(v)) {
            let (ix, iy) = cell(v);
            if !((0..w).contains(&ix) && (0..w).contains(&iy)) {
                continue;
            }
            let e = &elev[(ix * w + iy) as usize];
            if e.len() < p.min_block_point_num {
                continue;
            }
            let ground = e[((p.quantile_z * e.len() as f64) as usize).min(e.len() - 1)];
            let h = v.z - ground;
            if h >= 0.0 && h < p.vehicle_height_m as f32 {
                out.push(PointXyzi {
                    x: v.x,
                    y: v.y,
                    z: v.z,
                    intensity: h,
                });
            }
        }
        out
    }

    fn sorted(mut points: Vec<PointXyzi>) -> Vec<[u32; 4]> {
        let mut bits: Vec<[u32; 4]> = points
            .drain(..)
            .map(|p| {
                [
                    p.x.to_bits(),
                    p.y.to_bits(),
                    p.z.to_bits(),
                    p.intensity.to_bits(),
                ]
            })
            .collect();
        bits.sort_unstable();
        bits
    }

    #[test]
    fn matches_a_plain_reference_over_a_drive() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let params = TerrainParams::default();
        let mut fast = TerrainAnalysis::new(params.clone());
        let mut reference = HashMap::new();
        let mut compactions = 0;
        for k in 0..40u64 {
            // Out 6 m and back along x, the scan covering a moving 8 m patch: points decay behind
            // the robot and are seen again on the way back.
            let x = if k < 20 {
                0.3 * k as f64
            } else {
                0.3 * (40 - k) as f64
            };
            let pose = Pose::new(x, 0.1 * k as f64 % 0.5, 0.75, 0.0);
            let mut points = Vec::new();
            for _ in 0..3000 {
                let px: f64 = x + rng.random_range(-1.0..7.0);
                let py: f64 = rng.random_range(-4.0..4.0);
                // Floor, with a few boxes standing on it.
                let z = if (px.rem_euclid(2.0) < 0.4) && py.abs() < 1.0 {
                    rng.random_range(0.0..0.9)
                } else {
                    rng.random_range(-0.02..0.02)
                };
                points.push(pt(px, py, z));
            }
            let s = scan(points);
            let stamp = k * S / 5;
            let before = fast.points.len();
            let got = fast.update(&s, &pose, stamp);
            if fast.points.len() < before {
                compactions += 1;
            }
            let want = reference_update(&mut reference, &params, &s, &pose, stamp);
            assert!(!want.is_empty());
            assert_eq!(fast.accumulated_len(), reference.len(), "update {k}");
            assert_eq!(sorted(got.points), sorted(want), "update {k}");
        }
        assert!(compactions > 0, "the drive should compact the tombstones");
    }
}
