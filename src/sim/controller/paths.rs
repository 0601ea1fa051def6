//! The local planner's path library and its voxel -> path correspondence grid, generated in code in
//! the spirit of the challenge's `paths/path_generator.m` (cmu-platform.md 2.2, item 3).
//!
//! A path is written in polar form, `(r cos phi(r), r sin phi(r))` for `r` in `0..3 m` at scale 1,
//! with `phi` passing through the bends `(0, 0)`, `(1, s1)`, `(2, s2)`, `(3, s3)` (degrees). The 7
//! *start groups* have `s1` in -27..+27 degrees in 9 degree steps; each group continues with 49 paths
//! (`s2` within +-17.55 of `s1` in 5.85 degree steps, `s3` within +-11.41 of `s2` in 3.80 degree
//! steps: the generator's `scale 0.65` per segment): 343 paths. The first
//! metre of every path of a group is exactly the group's *start path* (`phi = s1 * r`), which is
//! what the planner publishes, so blocking a start segment blocks the whole group.
//!
//! The [`CorrespondenceGrid`] lists, for each voxel of the platform's fan-shaped grid (161 x 451
//! voxels of 0.02 from x = 0 to 3.2 forward, widening from +-0.45 to +-4.5 sideways), the paths
//! passing within `searchRadius` 0.45 of the voxel's centre, as bitsets: blocking is a lookup. As
//! on the platform, an obstacle behind the start of a rotated library is off the grid and blocks
//! nothing in that rotation, even within the search radius of the start.
//!
//! ```
//! use embodied_nav_mcp::sim::controller::paths::{PathLibrary, PathLibraryParams};
//! let lib = PathLibrary::shared_default();
//! assert_eq!(lib.paths.len(), 343);
//! assert_eq!(lib.start_paths.len(), 7);
//! assert_eq!(PathLibraryParams::default().search_radius, 0.45);
//! ```

use std::sync::{Arc, OnceLock};

use crate::geometry::Vec2;

/// How the library is generated. Defaults are the challenge's (`path_generator.m`).
#[derive(Debug, Clone, PartialEq)]
pub struct PathLibraryParams {
    /// Largest bend of a segment, degrees (`angle 27`).
    pub max_bend_deg: f64,
    /// Bend step, degrees (`deltaAngle = angle / 3` = 9).
    pub bend_step_deg: f64,
    /// Shrink of the bend range and step per segment (`scale 0.65`): the second segment bends
    /// within +-17.55 degrees of the first in 5.85 degree steps, the third within +-11.41 of the
    /// second in 3.80 degree steps, so no path ends more than 56 degrees off the axis.
    pub bend_scale: f64,
    /// Length of one segment at scale 1, metres (`dis 1.0`); a path has three.
    pub segment_length_m: f64,
    /// Sample spacing of the full paths used for blocking, metres (scale 1).
    pub sample_spacing_m: f64,
    /// Sample spacing of the start paths that are published, metres (`0 : 0.01 : dis`).
    pub start_sample_spacing_m: f64,
    /// A voxel marks every path passing within this distance of it, scale-1 metres (`searchRadius 0.45`).
    pub search_radius: f64,
    /// Voxel edge of the correspondence grid in its own (fan) coordinates (`voxelSize 0.02`).
    pub voxel_m: f64,
    /// Forward reach of the grid, scale-1 metres (`offsetX 3.2`): voxel rows sit at
    /// `x = offsetX - voxel * i` for `i` in `0..=offsetX / voxel` (161 rows, x = 3.2 down to 0), so
    /// **points behind the start of a rotated library (x < -voxel/2) block none of its paths**.
    pub grid_offset_x_m: f64,
    /// Lateral half-width of the grid at `offsetX`, scale-1 metres (`offsetY 4.5`, 451 columns). The
    /// grid is a fan: a column's lateral coordinate is scaled by `scaleY = x / offsetX +
    /// searchRadius / offsetY * (offsetX - x) / offsetX`, from 0.1 at the vehicle (+-0.45 m) to 1 at
    /// `offsetX` (+-4.5 m), as in `path_generator.m` and `localPlanner.cpp`.
    pub grid_offset_y_m: f64,
}

impl Default for PathLibraryParams {
    fn default() -> Self {
        Self {
            max_bend_deg: 27.0,
            bend_step_deg: 9.0,
            bend_scale: 0.65,
            segment_length_m: 1.0,
            sample_spacing_m: 0.05,
            start_sample_spacing_m: 0.01,
            search_radius: 0.45,
            voxel_m: 0.02,
            grid_offset_x_m: 3.2,
            grid_offset_y_m: 4.5,
        }
    }
}

/// One candidate path at scale 1 in the library frame (x forward, y left).
#[derive(Debug, Clone, PartialEq)]
pub struct LibraryPath {
    /// Index of its start group (0 = rightmost bend).
    pub group: usize,
    /// Samples from the origin to the end, scale-1 metres.
    pub points: Vec<Vec2>,
    /// End direction as the platform reads it from `pathList.ply`: twice the bearing of the end
    /// point (`endDirPathList = 2 atan2(endY, endX)`, the end tangent of a circular arc), degrees.
    pub end_dir_deg: f64,
}

/// For each voxel of the platform's fan-shaped grid over the scale-1 library frame, the set of
/// paths passing within the search radius of the voxel's centre (`correspondences.txt`).
#[derive(Clone, PartialEq)]
pub struct CorrespondenceGrid {
    offset_x_m: f64,
    offset_y_m: f64,
    search_radius: f64,
    voxel_m: f64,
    nx: usize,
    ny: usize,
    words: usize,
    bits: Vec<u64>,
}

impl std::fmt::Debug for CorrespondenceGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CorrespondenceGrid")
            .field("voxel_m", &self.voxel_m)
            .field("nx", &self.nx)
            .field("ny", &self.ny)
            .field("words", &self.words)
            .finish_non_exhaustive()
    }
}

impl CorrespondenceGrid {
    /// Number of `u64` words in one path bitset.
    pub fn words(&self) -> usize {
        self.words
    }
    /// Lateral scale of the fan at forward coordinate `x_m` (`scaleY` of `localPlanner.cpp`).
    fn scale_y(&self, x_m: f64) -> f64 {
        x_m / self.offset_x_m
            + self.search_radius / self.offset_y_m * (self.offset_x_m - x_m) / self.offset_x_m
    }

    /// Centre of voxel (`ix`, `iy`) in the scale-1 library frame.
    fn voxel_centre(&self, ix: usize, iy: usize) -> Vec2 {
        let x = self.offset_x_m - self.voxel_m * ix as f64;
        Vec2::new(
            x,
            self.scale_y(x) * (self.offset_y_m - self.voxel_m * iy as f64),
        )
    }

    /// The bitset of paths passing near the scale-1 library-frame point `p`, if `p` is on the grid.
    /// The index arithmetic is the platform's, C `int` truncation included: a point maps to the
    /// voxel row `int((offsetX + voxel/2 - x) / voxel)`, so only `x` in about (-0.01, 3.22] is on the
    /// grid, and laterally `int((offsetY + voxel/2 - y / scaleY) / voxel)`.
    pub fn paths_near(&self, p: Vec2) -> Option<&[u64]> {
        let fx = (self.offset_x_m + self.voxel_m / 2.0 - p.x) / self.voxel_m;
        let scale_y = self.scale_y(p.x);
        let fy = (self.offset_y_m + self.voxel_m / 2.0 - p.y / scale_y) / self.voxel_m;
        // `trunc` is C's float-to-int conversion; (-1, 0) truncates to row/column 0 as there.
        let (ix, iy) = (fx.trunc(), fy.trunc());
        if !(fx > -1.0 && fy > -1.0 && ix < self.nx as f64 && iy < self.ny as f64) {
            return None;
        }
        let cell = ix as usize * self.ny + iy as usize;
        Some(&self.bits[cell * self.words..(cell + 1) * self.words])
    }
}

/// The generated library: 343 paths in 7 groups, the 7 start paths and the correspondence grid.
#[derive(Debug, Clone, PartialEq)]
pub struct PathLibrary {
    pub params: PathLibraryParams,
    pub paths: Vec<LibraryPath>,
    /// The published first segment of each group, scale 1, finely sampled.
    pub start_paths: Vec<Vec<Vec2>>,
    pub grid: CorrespondenceGrid,
}

/// Cubic Hermite interpolation on `[0, 1]`.
fn hermite(t: f64, p0: f64, m0: f64, p1: f64, m1: f64) -> f64 {
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * p0
        + (t3 - 2.0 * t2 + t) * m0
        + (-2.0 * t3 + 3.0 * t2) * p1
        + (t3 - t2) * m1
}

/// Polar angle (degrees) of a path at radius `r_m`, bends `s` (degrees) at 1, 2 and 3 segments.
/// The first segment is the start path's straight-in-angle `s1 r`; the rest is C1 cubic Hermite with
/// zero slope at the end (the generator repeats its last knot to the same effect).
fn bend_angle_deg(r_m: f64, seg_m: f64, s: [f64; 3]) -> f64 {
    let u = r_m / seg_m;
    if u <= 1.0 {
        return s[0] * u;
    }
    let m1 = s[0];
    let m2 = (s[2] - s[0]) / 2.0;
    if u <= 2.0 {
        hermite(u - 1.0, s[0], m1, s[1], m2)
    } else {
        hermite((u - 2.0).min(1.0), s[1], m2, s[2], 0.0)
    }
}

fn polar_point(r_m: f64, phi_deg: f64) -> Vec2 {
    let phi = phi_deg.to_radians();
    Vec2::new(r_m * phi.cos(), r_m * phi.sin())
}

fn sample_radii(length_m: f64, spacing_m: f64) -> Vec<f64> {
    let n = (length_m / spacing_m).round().max(1.0) as usize;
    (0..=n).map(|i| length_m * i as f64 / n as f64).collect()
}

impl PathLibrary {
    /// Generate the library and its correspondence grid.
    pub fn generate(params: PathLibraryParams) -> Self {
        let steps = (params.max_bend_deg / params.bend_step_deg).round() as i32;
        let bends: Vec<f64> = (-steps..=steps)
            .map(|k| k as f64 * params.bend_step_deg)
            .collect();
        let seg = params.segment_length_m;
        let radii = sample_radii(3.0 * seg, params.sample_spacing_m);
        let start_radii = sample_radii(seg, params.start_sample_spacing_m);
        let mut paths = Vec::with_capacity(bends.len().pow(3));
        let mut start_paths = Vec::with_capacity(bends.len());
        for (group, &s1) in bends.iter().enumerate() {
            start_paths.push(
                start_radii
                    .iter()
                    .map(|&r| polar_point(r, bend_angle_deg(r, seg, [s1, s1, s1])))
                    .collect(),
            );
            let k = params.bend_scale;
            for &d2 in &bends {
                for &d3 in &bends {
                    let s = [s1, s1 + d2 * k, s1 + d2 * k + d3 * k * k];
                    let points: Vec<Vec2> = radii
                        .iter()
                        .map(|&r| polar_point(r, bend_angle_deg(r, seg, s)))
                        .collect();
                    let end = points.last().copied().unwrap_or_default();
                    paths.push(LibraryPath {
                        group,
                        points,
                        end_dir_deg: 2.0 * end.y.atan2(end.x).to_degrees(),
                    });
                }
            }
        }
        let grid = Self::correspondences(&paths, &params);
        Self {
            params,
            paths,
            start_paths,
            grid,
        }
    }

    /// The library with default parameters, generated once per process.
    pub fn shared_default() -> Arc<PathLibrary> {
        static LIB: OnceLock<Arc<PathLibrary>> = OnceLock::new();
        LIB.get_or_init(|| Arc::new(PathLibrary::generate(PathLibraryParams::default())))
            .clone()
    }

    /// Number of start groups (7).
    pub fn group_count(&self) -> usize {
        self.start_paths.len()
    }

    /// The correspondence grid: for each path sample, the fan voxels whose centres lie within the
    /// search radius of it (the generator's range search, done from the path side).
    fn correspondences(paths: &[LibraryPath], params: &PathLibraryParams) -> CorrespondenceGrid {
        let voxel = params.voxel_m;
        let nx = (params.grid_offset_x_m / voxel).round() as usize + 1;
        let ny = (2.0 * params.grid_offset_y_m / voxel).round() as usize + 1;
        let words = paths.len().div_ceil(64);
        let mut grid = CorrespondenceGrid {
            offset_x_m: params.grid_offset_x_m,
            offset_y_m: params.grid_offset_y_m,
            search_radius: params.search_radius,
            voxel_m: voxel,
            nx,
            ny,
            words,
            bits: vec![0u64; nx * ny * words],
        };
        let radius = params.search_radius;
        let r2 = radius * radius;
        for (id, path) in paths.iter().enumerate() {
            let (word, bit) = (id / 64, 1u64 << (id % 64));
            for p in &path.points {
                // Rows whose x lies within the radius of the sample.
                let row = |x: f64| (grid.offset_x_m - x) / voxel;
                let ix_lo = row(p.x + radius).floor().max(0.0) as usize;
                let ix_hi = (row(p.x - radius).ceil().max(0.0) as usize).min(nx - 1);
                for ix in ix_lo..=ix_hi {
                    let x = grid.offset_x_m - voxel * ix as f64;
                    let dx = x - p.x;
                    let half = r2 - dx * dx;
                    if half < 0.0 {
                        continue;
                    }
                    let half = half.sqrt();
                    let scale_y = grid.scale_y(x);
                    let col = |y: f64| (grid.offset_y_m - y / scale_y) / voxel;
                    let iy_lo = col(p.y + half).floor().max(0.0) as usize;
                    let iy_hi = (col(p.y - half).ceil().max(0.0) as usize).min(ny - 1);
                    for iy in iy_lo..=iy_hi {
                        let c = grid.voxel_centre(ix, iy);
                        let (ddx, ddy) = (c.x - p.x, c.y - p.y);
                        if ddx * ddx + ddy * ddy <= r2 {
                            let cell = ix * ny + iy;
                            grid.bits[cell * words + word] |= bit;
                        }
                    }
                }
            }
        }
        grid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_set(bits: &[u64], id: usize) -> bool {
        bits[id / 64] & (1u64 << (id % 64)) != 0
    }

    #[test]
    fn library_has_343_paths_of_three_metres_in_seven_groups() {
        let lib = PathLibrary::shared_default();
        assert_eq!(lib.paths.len(), 343);
        for g in 0..7 {
            assert_eq!(lib.paths.iter().filter(|p| p.group == g).count(), 49);
        }
        for p in &lib.paths {
            let end = *p.points.last().unwrap();
            assert!((end.norm() - 3.0).abs() < 1e-9, "end radius {}", end.norm());
        }
        // Start segments end 1 m out at their bend: -27..27 degrees.
        for (g, s) in lib.start_paths.iter().enumerate() {
            let end = *s.last().unwrap();
            assert!((end.norm() - 1.0).abs() < 1e-9);
            let bend = end.y.atan2(end.x).to_degrees();
            assert!((bend - (-27.0 + 9.0 * g as f64)).abs() < 1e-9);
            assert_eq!(s.len(), 101);
        }
    }

    #[test]
    fn every_path_starts_with_its_groups_start_path() {
        let lib = PathLibrary::shared_default();
        for p in &lib.paths {
            let start = &lib.start_paths[p.group];
            // Path samples every 0.05 m: compare those within the first metre.
            for q in p.points.iter().filter(|q| q.norm() <= 1.0 + 1e-9) {
                let nearest = start
                    .iter()
                    .map(|s| s.distance(*q))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    nearest < 1e-9,
                    "path sample off its start path by {nearest}"
                );
            }
        }
    }

    #[test]
    fn correspondence_marks_paths_within_search_radius_only() {
        let lib = PathLibrary::shared_default();
        // Straight path: group 3 (s1 = 0), continuations 0 and 0: index 3*49 + 3*7 + 3.
        let straight = 3 * 49 + 3 * 7 + 3;
        assert!(lib.paths[straight].points.iter().all(|p| p.y.abs() < 1e-9));
        let near = lib.grid.paths_near(Vec2::new(1.5, 0.40)).unwrap();
        assert!(is_set(near, straight));
        let far = lib.grid.paths_near(Vec2::new(1.5, 0.52)).unwrap();
        assert!(!is_set(far, straight));
        // Behind the start, even within the radius of it: off the platform's grid, no path at all.
        assert!(lib.grid.paths_near(Vec2::new(-0.6, 0.0)).is_none());
        assert!(lib.grid.paths_near(Vec2::new(-0.05, 0.1)).is_none());
        // Level with the start, within the radius: every path (they all start at the origin).
        let beside = lib.grid.paths_near(Vec2::new(0.0, 0.4)).unwrap();
        assert!((0..lib.paths.len()).all(|i| is_set(beside, i)));
        let wide = lib.grid.paths_near(Vec2::new(0.0, 0.5));
        assert!(wide.is_none_or(|b| !is_set(b, straight)));
        // A point on the left is nowhere near the rightmost group.
        let left = lib.grid.paths_near(Vec2::new(1.0, 1.2)).unwrap();
        assert!((0..49).all(|i| !is_set(left, i)));
        assert!((0..lib.paths.len()).any(|i| is_set(left, i)));
        // The fan narrows towards the vehicle: (0.5, 1.2) is off the platform's grid.
        assert!(lib.grid.paths_near(Vec2::new(0.5, 1.2)).is_none());
    }

    #[test]
    fn end_direction_is_twice_the_end_bearing() {
        let lib = PathLibrary::shared_default();
        let p = &lib.paths[0];
        // s1 = -27, s2 = -44.55, s3 = -55.96 degrees (scale 0.65): end direction -111.9.
        let end = -(27.0 + 27.0 * 0.65 + 27.0 * 0.65 * 0.65);
        assert!(
            (p.end_dir_deg - 2.0 * end).abs() < 1e-6,
            "{}",
            p.end_dir_deg
        );
    }
}
