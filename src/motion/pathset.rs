//! The local planner's choice of path, predicted: a path set of the shape the challenge's
//! `localPlanner` evaluates (cmu-platform.md 2.2, items 3-7) and the choice it makes among the free
//! paths, for the controller model's rollout ([`super::cmu`]).
//!
//! The set, at scale 1: 7 *groups* whose first metre bends `start_bend_deg` (27) to each side in
//! `bend_step_deg` (9) steps; each group fans into 7 x 7 paths (the second and third metre bend
//! within a range shrunk by `bend_scale` 0.65 per metre, as `path_generator.m` builds them): 343
//! paths, 3 m long. A path is written in polar form `(r cos phi(r), r sin phi(r))` with `phi`
//! linear over the first metre and a cubic spline through the bends at r = 1, 2, 3 m beyond. A correspondence grid lists, for each 5 cm cell of
//! the fan-shaped region ahead of the vehicle (`grid_reach_m` 3.2 forward, +-0.45 wide at the
//! vehicle widening to +-4.5, as the platform's grid), the paths passing within `searchRadius` 0.45
//! of it, so blocking a rotation costs one lookup per obstacle.
//!
//! The choice ([`PathSet::choose`]): obstacle cells within the path range and nearer than the goal
//! (`pathCropByGoal`), turned into each of the 36 rotations (10 deg apart, relative to the vehicle's
//! yaw) within `dirThre` 90 deg of the goal bearing and divided by the path scale, block a path with
//! `pointPerPathThre` 2 hits; free paths score `(1 - (dirWeight * d)^(1/4)) * w^4` (d: degrees
//! between the goal bearing and the path's end direction, twice the bearing of its end point; w: 10
//! along the fore-aft axis down to 1 sideways), summed per (rotation, group); the best group's first
//! metre is what the robot follows. With nothing free: scale 0.75 -> 0.5 (range 2 m), then the range
//! shrinks by 0.5 m to 1 m; then the robot stops.
//!
//! Written from the platform facts only; it shares no code with `sim::controller` (invariant 6).
//!
//! ```
//! use embodied_nav_mcp::geometry::Vec2;
//! use embodied_nav_mcp::motion::pathset::{PathSet, PathSetParams};
//! let set = PathSet::new(&PathSetParams::default());
//! assert_eq!(set.path_count(), 343);
//! // Open floor: the robot heads straight for a goal ahead.
//! let c = set.choose(&[], Vec2::new(0.0, 0.0), 0.0, Vec2::new(3.0, 0.0)).expect("free");
//! assert!(c.heading_rad.abs() < 0.2);
//! ```

use crate::geometry::{Vec2, wrap_angle};

/// The planner's path set and its choice. Defaults are `local_planner.launch` and
/// `path_generator.m` values (cmu-platform.md 2.2).
#[derive(Debug, Clone, PartialEq)]
pub struct PathSetParams {
    /// Largest bend of a group's first metre, degrees (start paths -27..+27).
    pub start_bend_deg: f64,
    /// Bend step of the first metre, degrees (9).
    pub bend_step_deg: f64,
    /// Shrink of the bend range and step per further metre (`path_generator.m` scale 0.65).
    pub bend_scale: f64,
    /// Path length at scale 1 (m).
    pub length_m: f64,
    /// Paths within this of an obstacle (scale-1 units) are hit (`searchRadius 0.45`).
    pub search_radius_m: f64,
    /// Forward reach of the correspondence grid, scale-1 units (`offsetX 3.2`).
    pub grid_reach_m: f64,
    /// Lateral half-width of the correspondence grid at its forward reach, scale-1 units
    /// (`offsetY 4.5`). The grid is a fan (`localPlanner.cpp`, `path_generator.m`): at distance x
    /// ahead its lateral coordinates are scaled by `x / offsetX + searchRadius / offsetY *
    /// (offsetX - x) / offsetX`, from 0.1 at the vehicle (+-0.45) to 1 at `offsetX` (+-4.5), so an
    /// obstacle beside the vehicle, outside the fan, blocks no path of that rotation.
    pub grid_offset_y_m: f64,
    /// A path is blocked by this many obstacle cells (`pointPerPathThre 2`).
    pub point_per_path: u32,
    /// Angle between the library's rotations, degrees (36 rotations).
    pub rotation_step_deg: f64,
    /// Only rotations within this of the goal bearing are evaluated (`dirThre 90`).
    pub dir_thre_deg: f64,
    /// Direction weight of the score (`dirWeight 0.02`).
    pub dir_weight: f64,
    /// Path scale while navigating (`pathScale 0.75`) ...
    pub path_scale: f64,
    /// ... shrunk down to this when nothing is free (`minPathScale 0.5`) ...
    pub min_path_scale: f64,
    /// ... in steps of this (`pathScaleStep 0.25`).
    pub path_scale_step: f64,
    /// Obstacles are counted within this range at `path_scale` (`adjacentRange 3.0`) ...
    pub path_range_m: f64,
    /// ... shrunk at the smallest scale by this (`pathRangeStep 0.5`) ...
    pub path_range_step_m: f64,
    /// ... down to this (`minPathRange 1.0`).
    pub min_path_range_m: f64,
}

impl Default for PathSetParams {
    fn default() -> Self {
        Self {
            start_bend_deg: 27.0,
            bend_step_deg: 9.0,
            bend_scale: 0.65,
            length_m: 3.0,
            search_radius_m: 0.45,
            grid_reach_m: 3.2,
            grid_offset_y_m: 4.5,
            point_per_path: 2,
            rotation_step_deg: 10.0,
            dir_thre_deg: 90.0,
            dir_weight: 0.02,
            path_scale: 0.75,
            min_path_scale: 0.5,
            path_scale_step: 0.25,
            path_range_m: 3.0,
            path_range_step_m: 0.5,
            min_path_range_m: 1.0,
        }
    }
}

/// The planner's choice for one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    /// Map-frame rotation of the chosen library (vehicle yaw plus the rotation), radians.
    pub rotation_rad: f64,
    /// Bend of the chosen group's first metre (polar angle at 1 m, scale 1), radians.
    pub bend_rad: f64,
    /// The path scale it was found at.
    pub scale: f64,
    /// Map-frame heading of the first metre's chord, radians.
    pub heading_rad: f64,
}

impl Choice {
    /// The point `dist_m` along the chosen start path from `from` (map frame): the path
    /// `(r cos(b r), r sin(b r))` for r in scale-1 metres, scaled and rotated.
    pub fn point_along(&self, from: Vec2, dist_m: f64) -> Vec2 {
        let r = (dist_m / self.scale).clamp(0.0, 1.0);
        let phi = self.bend_rad * r;
        from + Vec2::new(r * phi.cos(), r * phi.sin()).rotated(self.rotation_rad) * self.scale
    }
}

/// A path's polar angle (degrees) at `u` segments out, through the bends `s` at 1, 2 and 3
/// segments. `path_generator.m` fits a cubic spline through the start path's points (`s1 u`, its
/// first metre: the angle grows linearly) and the knots (2, `s2`), (2.999, `s3`), (3, `s3`): beyond
/// the first metre the angle leaves with the start path's slope and arrives at `s3` level. Here
/// that is a clamped cubic spline on the knots 1, 2, 3 (slope `s1` at 1, 0 at 3, smooth at 2).
fn bend_deg(u: f64, s: [f64; 3]) -> f64 {
    if u <= 1.0 {
        return s[0] * u.max(0.0);
    }
    let (d1, d3) = (s[0], 0.0);
    // Clamped spline, unit spacing: d1 + 4 d2 + d3 = 3 (s3 - s1).
    let d2 = (3.0 * (s[2] - s[0]) - d1 - d3) / 4.0;
    let hermite = |t: f64, p0: f64, m0: f64, p1: f64, m1: f64| {
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * p0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * p1
            + (t3 - t2) * m1
    };
    if u <= 2.0 {
        hermite(u - 1.0, s[0], d1, s[1], d2)
    } else {
        hermite((u - 2.0).min(1.0), s[1], d2, s[2], d3)
    }
}

/// The correspondence grid's fan: its lateral scale at a distance ahead.
#[derive(Debug, Clone, Copy)]
struct Fan {
    offset_x_m: f64,
    offset_y_m: f64,
    search_radius_m: f64,
}

impl Fan {
    fn new(p: &PathSetParams) -> Self {
        Self {
            offset_x_m: p.grid_reach_m.max(1e-3),
            offset_y_m: p.grid_offset_y_m.max(1e-3),
            search_radius_m: p.search_radius_m,
        }
    }

    /// Lateral scale at `x_m` ahead (scale-1 units).
    fn scale_y(&self, x_m: f64) -> f64 {
        let f = self;
        (x_m / f.offset_x_m
            + f.search_radius_m / f.offset_y_m * (f.offset_x_m - x_m) / f.offset_x_m)
            .max(1e-3)
    }
}

/// One library path: its group and end direction (degrees, vehicle frame of its rotation).
#[derive(Debug, Clone, Copy)]
struct PathInfo {
    group: usize,
    end_dir_deg: f64,
}

/// The path set and its correspondence grid.
#[derive(Debug, Clone)]
pub struct PathSet {
    params: PathSetParams,
    paths: Vec<PathInfo>,
    group_bends_rad: Vec<f64>,
    words: usize,
    cell_m: f64,
    nx: usize,
    ny: usize,
    half_y_m: f64,
    /// Per cell, `words` u64: the paths within the search radius.
    bits: Vec<u64>,
}

impl PathSet {
    pub fn new(p: &PathSetParams) -> Self {
        let step1 = p.bend_step_deg.max(0.1);
        let n1 = (p.start_bend_deg / step1).round() as i64;
        let (range2, step2) = (p.start_bend_deg * p.bend_scale, step1 * p.bend_scale);
        let (range3, step3) = (range2 * p.bend_scale, step2 * p.bend_scale);
        let n2 = (range2 / step2).round() as i64;
        let n3 = (range3 / step3).round() as i64;
        let mut paths = Vec::new();
        let mut polylines: Vec<Vec<Vec2>> = Vec::new();
        let mut group_bends_rad = Vec::new();
        let seg = p.length_m / 3.0;
        for (g, a) in (-n1..=n1).enumerate() {
            let s1 = a as f64 * step1;
            group_bends_rad.push(s1.to_radians());
            for b in -n2..=n2 {
                let s2 = s1 + b as f64 * step2;
                for c in -n3..=n3 {
                    let s3 = s2 + c as f64 * step3;
                    let samples = (p.length_m / 0.05).ceil() as usize;
                    let line: Vec<Vec2> = (0..=samples)
                        .map(|k| {
                            let r = p.length_m * k as f64 / samples as f64;
                            let phi = bend_deg(r / seg, [s1, s2, s3]).to_radians();
                            Vec2::new(r * phi.cos(), r * phi.sin())
                        })
                        .collect();
                    let end = line.last().copied().unwrap_or_default();
                    // The platform reads a path's end direction as twice its end point's bearing.
                    paths.push(PathInfo {
                        group: g,
                        end_dir_deg: 2.0 * end.y.atan2(end.x).to_degrees(),
                    });
                    polylines.push(line);
                }
            }
        }
        let words = paths.len().div_ceil(64).max(1);
        let cell_m = 0.05;
        let half_y_m = p.grid_offset_y_m;
        let nx = (p.grid_reach_m / cell_m).ceil() as usize + 1;
        let ny = (2.0 * half_y_m / cell_m).ceil() as usize + 1;
        let mut bits = vec![0u64; nx * ny * words];
        let rad = p.search_radius_m;
        let fan = Fan::new(p);
        for (id, line) in polylines.iter().enumerate() {
            for q in line {
                // Rows within the search radius of the sample, and in each the columns whose
                // (fan-scaled) centres are.
                let i0 = ((q.x - rad) / cell_m).ceil().max(0.0) as usize;
                let i1 = (((q.x + rad) / cell_m).floor().max(-1.0) + 1.0) as usize;
                for i in i0..i1.min(nx) {
                    let x = i as f64 * cell_m;
                    let dy2 = rad * rad - (x - q.x) * (x - q.x);
                    if dy2 < 0.0 {
                        continue;
                    }
                    let dy = dy2.sqrt();
                    let sy = fan.scale_y(x);
                    let j0 = (((q.y - dy) / sy + half_y_m) / cell_m).ceil().max(0.0) as usize;
                    let j1 =
                        ((((q.y + dy) / sy + half_y_m) / cell_m).floor().max(-1.0) + 1.0) as usize;
                    for j in j0..j1.min(ny) {
                        let cell = i * ny + j;
                        bits[cell * words + id / 64] |= 1u64 << (id % 64);
                    }
                }
            }
        }
        PathSet {
            params: p.clone(),
            paths,
            group_bends_rad,
            words,
            cell_m,
            nx,
            ny,
            half_y_m,
            bits,
        }
    }

    pub fn params(&self) -> &PathSetParams {
        &self.params
    }

    pub fn path_count(&self) -> usize {
        self.paths.len()
    }

    /// The paths near a scale-1 point of a rotated library's frame; `None` off the grid (behind the
    /// vehicle or beyond its reach: such an obstacle blocks nothing in that rotation).
    fn paths_near(&self, q: Vec2) -> Option<&[u64]> {
        let i = (q.x / self.cell_m).round();
        let j = ((q.y / Fan::new(&self.params).scale_y(q.x.max(0.0)) + self.half_y_m)
            / self.cell_m)
            .round();
        if q.x < -0.01 || i < 0.0 || j < 0.0 || i >= self.nx as f64 || j >= self.ny as f64 {
            return None;
        }
        let cell = i as usize * self.ny + j as usize;
        Some(&self.bits[cell * self.words..(cell + 1) * self.words])
    }

    /// The planner's choice from `p` with the vehicle's yaw `yaw_rad` towards `goal`, given the
    /// obstacle points `obstacles` (map frame, each with how many points it stands for: the
    /// planner's voxels stacked in height); `None` when no path is free at any scale and range.
    pub fn choose(
        &self,
        obstacles: &[(Vec2, u32)],
        p: Vec2,
        yaw_rad: f64,
        goal: Vec2,
    ) -> Option<Choice> {
        self.choose_at_speed(obstacles, p, yaw_rad, goal, 1.0)
    }

    /// [`PathSet::choose`] with the speed factor `joySpeed` (`/speed` over `maxSpeed`, 0..1): the
    /// first scale and range are `pathScale` and `adjacentRange` times it, no less than
    /// `minPathScale` and `minPathRange` (`pathScaleBySpeed`, `pathRangeBySpeed`): a robot parked
    /// after arrival (`/speed` 0) plans its first cycle at scale 0.5 over 1 m.
    pub fn choose_at_speed(
        &self,
        obstacles: &[(Vec2, u32)],
        p: Vec2,
        yaw_rad: f64,
        goal: Vec2,
        joy_speed: f64,
    ) -> Option<Choice> {
        let s = &self.params;
        let goal_dis = p.distance(goal);
        let bearing_deg = wrap_angle((goal - p).angle() - yaw_rad).to_degrees();
        let rotations = (360.0 / s.rotation_step_deg.max(1.0)).round() as usize;
        let rot_deg = |r: usize| s.rotation_step_deg * r as f64 - 180.0;
        let considered: Vec<usize> = (0..rotations)
            .filter(|&r| {
                wrap_angle((bearing_deg - rot_deg(r)).to_radians())
                    .abs()
                    .to_degrees()
                    <= s.dir_thre_deg + 1e-6
            })
            .collect();
        // Obstacles in the vehicle frame (yaw only), with their distance.
        let local: Vec<(Vec2, f64, u32)> = obstacles
            .iter()
            .map(|&(o, k)| ((o - p).rotated(-yaw_rad), o.distance(p), k))
            .collect();
        let groups = self.group_bends_rad.len();
        let words = self.words;
        let joy = joy_speed.clamp(0.0, 1.0);
        let (mut scale, mut range) = (
            (s.path_scale * joy).max(s.min_path_scale),
            (s.path_range_m * joy).max(s.min_path_range_m),
        );
        let mut once = vec![0u64; words];
        let mut twice = vec![0u64; words];
        while scale >= s.min_path_scale - 1e-6 && range >= s.min_path_range_m - 1e-6 {
            let near: Vec<(Vec2, u32)> = local
                .iter()
                .filter(|(_, d, _)| *d < range && *d <= goal_dis)
                .map(|(q, _, k)| (*q * (1.0 / scale), *k))
                .collect();
            let mut best: Option<(f64, usize, usize)> = None;
            for &r in &considered {
                let rot = rot_deg(r);
                once.iter_mut().for_each(|w| *w = 0);
                twice.iter_mut().for_each(|w| *w = 0);
                let (c, sn) = ((-rot).to_radians().cos(), (-rot).to_radians().sin());
                for (q, k) in &near {
                    let lq = Vec2::new(q.x * c - q.y * sn, q.x * sn + q.y * c);
                    let Some(b) = self.paths_near(lq) else {
                        continue;
                    };
                    for w in 0..words {
                        twice[w] |= if *k >= 2 { b[w] } else { once[w] & b[w] };
                        once[w] |= b[w];
                    }
                }
                let hits = if s.point_per_path >= 2 { &twice } else { &once };
                // w: 10 along the fore-aft axis (0 or 180 deg) down to 1 sideways.
                let w = 1.0 + (rot.abs() - 90.0).abs() / s.rotation_step_deg;
                let w4 = w.powi(4);
                let mut scores = vec![0.0f64; groups];
                for (id, path) in self.paths.iter().enumerate() {
                    if s.point_per_path > 0 && hits[id / 64] & (1u64 << (id % 64)) != 0 {
                        continue;
                    }
                    let d = wrap_angle((bearing_deg - path.end_dir_deg - rot).to_radians())
                        .abs()
                        .to_degrees();
                    let score = (1.0 - (s.dir_weight * d).sqrt().sqrt()) * w4;
                    if score > 0.0 {
                        scores[path.group] += score;
                    }
                }
                for (g, &sc) in scores.iter().enumerate() {
                    if sc > best.map_or(0.0, |b| b.0) {
                        best = Some((sc, r, g));
                    }
                }
            }
            if let Some((_, r, g)) = best {
                let rotation_rad = yaw_rad + rot_deg(r).to_radians();
                let bend_rad = self.group_bends_rad[g];
                return Some(Choice {
                    rotation_rad,
                    bend_rad,
                    scale,
                    heading_rad: rotation_rad + bend_rad,
                });
            }
            if scale >= s.min_path_scale + s.path_scale_step - 1e-6 {
                scale -= s.path_scale_step;
                range = s.path_range_m * scale / s.path_scale;
            } else {
                range -= s.path_range_step_m;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_goal_behind_is_taken_with_the_library_turned_round() {
        let set = PathSet::new(&PathSetParams::default());
        let c = set
            .choose(&[], Vec2::new(0.0, 0.0), 0.0, Vec2::new(-3.0, 0.0))
            .expect("free");
        assert!(wrap_angle(c.heading_rad - std::f64::consts::PI).abs() < 0.2);
    }

    #[test]
    fn an_obstacle_beyond_the_goal_blocks_nothing() {
        let set = PathSet::new(&PathSetParams::default());
        let wall: Vec<(Vec2, u32)> = (-20..=20)
            .map(|k| (Vec2::new(1.5, k as f64 * 0.1), 3))
            .collect();
        let c = set.choose(&wall, Vec2::new(0.0, 0.0), 0.0, Vec2::new(1.2, 0.0));
        assert!(c.is_some_and(|c| c.heading_rad.abs() < 0.2));
    }

    #[test]
    fn a_post_ahead_is_passed_to_one_side() {
        let set = PathSet::new(&PathSetParams::default());
        let post: Vec<(Vec2, u32)> = (-2..=2)
            .flat_map(|i| {
                (-2..=2).map(move |j| (Vec2::new(1.2 + i as f64 * 0.1, j as f64 * 0.1), 3))
            })
            .collect();
        let c = set
            .choose(&post, Vec2::new(0.0, 0.0), 0.0, Vec2::new(4.0, 0.0))
            .expect("a way round");
        assert!(c.heading_rad.abs() > 0.2, "{c:?}");
        let q = c.point_along(Vec2::new(0.0, 0.0), 0.75);
        assert!(q.distance(Vec2::new(1.2, 0.0)) > 0.5, "{q:?}");
    }
}
