//! The accumulated registered scan: every lidar return the server has received, voxel-deduplicated,
//! in a horizontal column grid so that a **cone query** (the returns within a narrow cone about a
//! bearing, and their median range) visits only the cells the cone passes through, never every point.
//!
//! The cone median is the lift's range (paper, Methodology "Perception"): the median, so that
//! foreground and background surfaces inside one cone cannot average into a plausible wrong number.
//!
//! ```
//! use embodied_nav_mcp::geometry::Vec3;
//! use embodied_nav_mcp::world::{ConeQuery, ScanMap, ScanMapParams};
//! let mut map = ScanMap::new(ScanMapParams::default());
//! // A wall of returns 4 m ahead.
//! for j in -20..=20 {
//!     for k in 0..30 {
//!         map.insert([4.0, j as f32 * 0.05, k as f32 * 0.05]);
//!     }
//! }
//! let q = ConeQuery { origin: Vec3::new(0.0, 0.0, 0.75), azimuth_rad: 0.0, elevation_rad: 0.0,
//!                     half_angle_rad: 2f64.to_radians(), max_range_m: 30.0 };
//! let r = map.cone_returns(&q);
//! assert!((r.median_range_m().unwrap() - 4.0).abs() < 0.02);
//! ```

use crate::geometry::Vec3;
use crate::geometry::voxel::{
    RecentSlots, VoxelMap, VoxelSet, floor_i64, pack_cell_key, pack_voxel_key,
};

/// Parameters of the accumulated scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMapParams {
    /// Voxel edge for de-duplication (m). 0.05 m is the terrain analysis' `scanVoxelSize`.
    pub voxel_m: f64,
    /// Edge of the horizontal column cells that index the points (m).
    pub cell_m: f64,
}

impl Default for ScanMapParams {
    fn default() -> Self {
        Self {
            voxel_m: 0.05,
            cell_m: 0.5,
        }
    }
}

/// A cone about a bearing from `origin` (map frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeQuery {
    pub origin: Vec3,
    pub azimuth_rad: f64,
    pub elevation_rad: f64,
    pub half_angle_rad: f64,
    pub max_range_m: f64,
}

/// The returns inside a cone: their ranges from the origin, and the points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConeReturns {
    pub ranges_m: Vec<f64>,
    pub points: Vec<Vec3>,
}

impl ConeReturns {
    pub fn len(&self) -> usize {
        self.ranges_m.len()
    }
    pub fn is_empty(&self) -> bool {
        self.ranges_m.is_empty()
    }
    /// The median range (the lower middle for an even count), or `None` for an empty cone.
    pub fn median_range_m(&self) -> Option<f64> {
        if self.ranges_m.is_empty() {
            return None;
        }
        let mut r = self.ranges_m.clone();
        let mid = (r.len() - 1) / 2;
        let (_, m, _) = r.select_nth_unstable_by(mid, f64::total_cmp);
        Some(*m)
    }
}

type Cell = (i32, i32);

/// Saturating, as `f64 as i32` is.
fn to_i32(v: i64) -> i32 {
    v.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

/// The accumulated scan.
#[derive(Debug, Clone)]
pub struct ScanMap {
    params: ScanMapParams,
    /// Packed voxel keys of the points held.
    voxels: VoxelSet,
    /// Points by column cell ([`pack_cell_key`]).
    cells: VoxelMap<Vec<[f32; 3]>>,
    len: usize,
    /// Voxels recently found or put in `voxels` (which only grows, so an entry never goes stale):
    /// the next sweep from about the same place hits these, in cache.
    recent: RecentSlots,
}

/// Entries of the scan map's recent-voxel cache (2^15: 512 KiB of keys and slots).
const RECENT_BITS: u32 = 15;

impl ScanMap {
    pub fn new(params: ScanMapParams) -> Self {
        Self {
            params,
            voxels: VoxelSet::default(),
            cells: VoxelMap::default(),
            len: 0,
            recent: RecentSlots::new(RECENT_BITS),
        }
    }

    pub fn params(&self) -> &ScanMapParams {
        &self.params
    }

    /// Number of points held (one per occupied voxel).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn cell_of(&self, x: f64, y: f64) -> Cell {
        (
            to_i32(floor_i64(x / self.params.cell_m)),
            to_i32(floor_i64(y / self.params.cell_m)),
        )
    }

    /// Every point held (in no particular order).
    pub fn points(&self) -> impl Iterator<Item = &[f32; 3]> {
        self.cells.values().flatten()
    }

    /// Add one map-frame point; a point in an occupied voxel is dropped, as is a non-finite one or
    /// one beyond the packed key's reach (2^20 voxels from the map origin: 52 km at 0.05 m).
    /// Returns whether it was new.
    pub fn insert(&mut self, p: [f32; 3]) -> bool {
        if !p.iter().all(|v| v.is_finite()) {
            return false;
        }
        let v = self.params.voxel_m;
        let Some(key) = pack_voxel_key(
            floor_i64(p[0] as f64 / v),
            floor_i64(p[1] as f64 / v),
            floor_i64(p[2] as f64 / v),
        ) else {
            return false;
        };
        if self.recent.get(key).is_some() {
            return false;
        }
        self.recent.put(key, 0);
        if !self.voxels.insert(key) {
            return false;
        }
        let (i, j) = self.cell_of(p[0] as f64, p[1] as f64);
        self.cells.entry(pack_cell_key(i, j)).or_default().push(p);
        self.len += 1;
        true
    }

    /// Add many points.
    pub fn extend<I: IntoIterator<Item = [f32; 3]>>(&mut self, points: I) -> usize {
        points.into_iter().filter(|p| self.insert(*p)).count()
    }

    /// Every point whose (x, y) lies in the axis-aligned rectangle `[x0, x1] x [y0, y1]` (the motion
    /// model's obstacle grid reads the scan around the robot).
    pub fn points_in(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> impl Iterator<Item = [f32; 3]> {
        let (lo, hi) = (self.cell_of(x0, y0), self.cell_of(x1, y1));
        (lo.0..=hi.0)
            .flat_map(move |i| (lo.1..=hi.1).map(move |j| (i, j)))
            .filter_map(|(i, j)| self.cells.get(&pack_cell_key(i, j)))
            .flatten()
            .copied()
            .filter(move |p| {
                let (x, y) = (p[0] as f64, p[1] as f64);
                x >= x0 && x <= x1 && y >= y0 && y <= y1
            })
    }

    /// Every point within the cone. Visits only the column cells that the cone's horizontal
    /// footprint passes through (marching along the axis in half-cell steps).
    pub fn cone_returns(&self, q: &ConeQuery) -> ConeReturns {
        let mut out = ConeReturns::default();
        let (se, ce) = q.elevation_rad.sin_cos();
        let (sa, ca) = q.azimuth_rad.sin_cos();
        let axis = Vec3::new(ce * ca, ce * sa, se);
        let cos_half = q.half_angle_rad.cos();
        let tan_half = q.half_angle_rad.tan().max(0.0);
        // Horizontal extent of the axis per unit range; a steep cone still covers its base.
        let step = self.params.cell_m * 0.5;
        let mut visited = VoxelSet::default();
        let mut r = 0.0;
        while r <= q.max_range_m + step {
            let c = q.origin + axis * r;
            let radius = r * tan_half + self.params.cell_m * 0.5;
            let (lo, hi) = (
                self.cell_of(c.x - radius, c.y - radius),
                self.cell_of(c.x + radius, c.y + radius),
            );
            for i in lo.0..=hi.0 {
                for j in lo.1..=hi.1 {
                    if !visited.insert(pack_cell_key(i, j)) {
                        continue;
                    }
                    let Some(points) = self.cells.get(&pack_cell_key(i, j)) else {
                        continue;
                    };
                    for p in points {
                        let d = Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - q.origin;
                        let range = d.norm();
                        if range <= 1e-9 || range > q.max_range_m {
                            continue;
                        }
                        if d.dot(axis) >= cos_half * range {
                            out.ranges_m.push(range);
                            out.points
                                .push(Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                        }
                    }
                }
            }
            r += step;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cone(az: f64, el: f64) -> ConeQuery {
        ConeQuery {
            origin: Vec3::new(0.0, 0.0, 1.0),
            azimuth_rad: az,
            elevation_rad: el,
            half_angle_rad: 2f64.to_radians(),
            max_range_m: 50.0,
        }
    }

    #[test]
    fn voxel_dedup() {
        let mut m = ScanMap::new(ScanMapParams::default());
        assert!(m.insert([1.0, 1.0, 1.0]));
        assert!(!m.insert([1.01, 1.01, 1.01]));
        assert!(!m.insert([f32::NAN, 0.0, 0.0]));
        assert_eq!(m.len(), 1);
    }

    #[test]
    fn median_ignores_a_minority_foreground() {
        let mut m = ScanMap::new(ScanMapParams::default());
        // Background wall at 6 m behind a thin pole at 3 m that covers a minority of the cone.
        for j in -10..=10 {
            for k in -10..=10 {
                m.insert([6.0, j as f32 * 0.02, 1.0 + k as f32 * 0.02]);
            }
        }
        for k in -10..=10 {
            m.insert([3.0, 0.0, 1.0 + k as f32 * 0.02]);
        }
        let r = m.cone_returns(&cone(0.0, 0.0));
        assert!(r.len() > 20);
        assert!((r.median_range_m().unwrap_or(0.0) - 6.0).abs() < 0.05);
    }

    #[test]
    fn cone_misses_points_off_axis_and_behind() {
        let mut m = ScanMap::new(ScanMapParams::default());
        m.insert([5.0, 1.0, 1.0]); // 11 degrees off axis
        m.insert([-5.0, 0.0, 1.0]); // behind
        m.insert([5.0, 0.05, 1.0]); // inside
        let r = m.cone_returns(&cone(0.0, 0.0));
        assert_eq!(r.len(), 1);
        // Any bearing finds what lies along it, across cell boundaries.
        let mut m = ScanMap::new(ScanMapParams::default());
        for k in 0..36 {
            let a = k as f64 * 10f64.to_radians();
            m.insert([(7.3 * a.cos()) as f32, (7.3 * a.sin()) as f32, 1.0]);
        }
        for k in 0..36 {
            let r = m.cone_returns(&cone(k as f64 * 10f64.to_radians(), 0.0));
            assert_eq!(r.len(), 1, "bearing {k}0 deg");
            assert!((r.ranges_m[0] - 7.3).abs() < 0.05);
        }
    }
}
