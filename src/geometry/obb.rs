//! Yaw-oriented boxes (the challenge's object boxes: centre, length along the heading, width, height,
//! heading): containment, distances, the ray-box slab test, and fitting a box to lidar points.

use serde::{Deserialize, Serialize};

use super::order::{f64_from_key, f64_key};
use super::vec::{Vec2, Vec3};

/// A box rotated about +z. `size.x` is the length along `yaw_rad`, `size.y` the width across it,
/// `size.z` the height; `centre.z` is the box's vertical centre (as in `object_list.txt`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrientedBox {
    pub centre: Vec3,
    pub size: Vec3,
    pub yaw_rad: f64,
}

impl OrientedBox {
    pub const fn new(centre: Vec3, size: Vec3, yaw_rad: f64) -> Self {
        Self {
            centre,
            size,
            yaw_rad,
        }
    }
    pub fn z_min(&self) -> f64 {
        self.centre.z - self.size.z / 2.0
    }
    pub fn z_max(&self) -> f64 {
        self.centre.z + self.size.z / 2.0
    }
    /// Unit vector of the length axis.
    pub fn axis_x(&self) -> Vec2 {
        Vec2::new(self.yaw_rad.cos(), self.yaw_rad.sin())
    }
    /// A map-frame horizontal point in the box's own frame (origin at the centre).
    pub fn to_local_xy(&self, p: Vec2) -> Vec2 {
        (p - self.centre.xy()).rotated(-self.yaw_rad)
    }
    /// Footprint corners, counter-clockwise.
    pub fn corners_xy(&self) -> [Vec2; 4] {
        let (hl, hw) = (self.size.x / 2.0, self.size.y / 2.0);
        let c = self.centre.xy();
        [
            Vec2::new(hl, hw),
            Vec2::new(-hl, hw),
            Vec2::new(-hl, -hw),
            Vec2::new(hl, -hw),
        ]
        .map(|v| c + v.rotated(self.yaw_rad))
    }
    pub fn contains_xy(&self, p: Vec2) -> bool {
        let l = self.to_local_xy(p);
        l.x.abs() <= self.size.x / 2.0 && l.y.abs() <= self.size.y / 2.0
    }
    pub fn contains(&self, p: Vec3) -> bool {
        self.contains_xy(p.xy()) && p.z >= self.z_min() && p.z <= self.z_max()
    }
    /// Horizontal distance from `p` to the footprint; 0 inside.
    pub fn distance_xy(&self, p: Vec2) -> f64 {
        let l = self.to_local_xy(p);
        let dx = (l.x.abs() - self.size.x / 2.0).max(0.0);
        let dy = (l.y.abs() - self.size.y / 2.0).max(0.0);
        dx.hypot(dy)
    }
    /// Signed horizontal distance: negative inside (depth to the nearest edge).
    pub fn signed_distance_xy(&self, p: Vec2) -> f64 {
        let l = self.to_local_xy(p);
        let dx = l.x.abs() - self.size.x / 2.0;
        let dy = l.y.abs() - self.size.y / 2.0;
        if dx <= 0.0 && dy <= 0.0 {
            dx.max(dy)
        } else {
            dx.max(0.0).hypot(dy.max(0.0))
        }
    }
    /// The nearest footprint point to `p` (p itself when inside).
    pub fn closest_point_xy(&self, p: Vec2) -> Vec2 {
        let l = self.to_local_xy(p);
        let q = Vec2::new(
            l.x.clamp(-self.size.x / 2.0, self.size.x / 2.0),
            l.y.clamp(-self.size.y / 2.0, self.size.y / 2.0),
        );
        self.centre.xy() + q.rotated(self.yaw_rad)
    }
    /// The same box with its footprint grown by `margin_m` on every side (height unchanged).
    pub fn grown_xy(&self, margin_m: f64) -> Self {
        let mut b = *self;
        b.size.x += 2.0 * margin_m;
        b.size.y += 2.0 * margin_m;
        b
    }
    pub fn volume(&self) -> f64 {
        self.size.x * self.size.y * self.size.z
    }
    /// Ray-box intersection (slab test in the box frame). Returns the entry distance along `dir`
    /// (which need not be unit length; distances are in units of `dir`), or `None` if the ray misses
    /// or the box lies behind. A ray starting inside returns its exit distance.
    pub fn ray_hit(&self, origin: Vec3, dir: Vec3) -> Option<f64> {
        let o = self.to_local_xy(origin.xy());
        let d = dir.xy().rotated(-self.yaw_rad);
        let oz = origin.z - self.centre.z;
        let half = [self.size.x / 2.0, self.size.y / 2.0, self.size.z / 2.0];
        slab([o.x, o.y, oz], [d.x, d.y, dir.z], half)
    }
}

/// The convex hull of the points' horizontal positions (Andrew's monotone chain; collinear points
/// dropped), as the points themselves so extents computed over it equal those over all points.
fn convex_hull_xy(points: &[Vec3]) -> Vec<Vec2> {
    let mut p: Vec<Vec2> = points.iter().map(|q| q.xy()).collect();
    if p.len() < 4 {
        return p;
    }
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut hull: Vec<Vec2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let pts: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in pts {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    if hull.is_empty() {
        return p;
    }
    hull
}

/// Which end of a yaw search's key wins.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Best {
    Least,
    Most,
}

/// The box yaw a rectangle fit searches for: 0..90 degrees in 1 degree steps, then refined to 0.1
/// degree round the best (a rectangle repeats every 90 degrees). Ties go as `min_by` / `max_by`
/// break them.
fn search_yaw(mut key: impl FnMut(f64) -> f64, best: Best) -> f64 {
    let mut pick = |yaws: &mut dyn Iterator<Item = f64>, fallback: f64| {
        let scored = yaws.map(|y| (y, key(y)));
        match best {
            Best::Least => scored.min_by(|a, b| a.1.total_cmp(&b.1)),
            Best::Most => scored.max_by(|a, b| a.1.total_cmp(&b.1)),
        }
        .map_or(fallback, |t| t.0)
    };
    let coarse = pick(&mut (0..90).map(|d| (d as f64).to_radians()), 0.0);
    pick(
        &mut (-10..=10).map(|k| coarse + (k as f64 * 0.1).to_radians()),
        coarse,
    )
}

/// Oriented box of a point set: yaw from the footprint's minimum-area rectangle (searched over
/// 0..90 degrees in 1 degree steps, then refined to 0.1 degree), height from the points.
pub fn fit_box(points: &[Vec3]) -> OrientedBox {
    // The rectangle's extents at any yaw are those of the footprint's convex hull: search over
    // its few vertices, not every point (the search runs 111 yaws on every observation).
    let hull = convex_hull_xy(points);
    let extents = |yaw: f64| {
        let (mut lo, mut hi) = (
            Vec2::new(f64::INFINITY, f64::INFINITY),
            Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for p in &hull {
            let q = p.rotated(-yaw);
            lo = Vec2::new(lo.x.min(q.x), lo.y.min(q.y));
            hi = Vec2::new(hi.x.max(q.x), hi.y.max(q.y));
        }
        (lo, hi)
    };
    let area = |yaw: f64| {
        let (lo, hi) = extents(yaw);
        (hi.x - lo.x) * (hi.y - lo.y)
    };
    let yaw = search_yaw(area, Best::Least);
    let (lo, hi) = extents(yaw);
    let (zlo, zhi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.z), b.max(p.z))
        });
    let c = ((lo + hi) * 0.5).rotated(yaw);
    // A face seen edge-on has no depth; give it the voxel size so volumes stay positive.
    let min_extent = 0.05;
    let (mut l, mut w) = ((hi.x - lo.x).max(min_extent), (hi.y - lo.y).max(min_extent));
    let mut yaw = yaw;
    if w > l {
        // Keep the length along the heading, as object lists do.
        std::mem::swap(&mut l, &mut w);
        yaw += std::f64::consts::FRAC_PI_2;
    }
    OrientedBox::new(
        Vec3::new(c.x, c.y, (zlo + zhi) / 2.0),
        Vec3::new(l, w, (zhi - zlo).max(min_extent)),
        super::vec::wrap_angle(yaw),
    )
}

/// Closeness below this counts as on the edge (m): about the lidar's range noise (Zhang et al.'s
/// d0 is 1 cm).
const CLOSENESS_FLOOR_M: f64 = 0.02;

/// The `k`-th smallest and `k`-th largest of the floats whose [`f64_key`]s `keys` holds (reorders
/// `keys`, which must not be empty): the values a selection with `f64::total_cmp` finds.
fn trimmed_range(keys: &mut [i64], k: usize) -> (f64, f64) {
    let n = keys.len();
    let k = k.min((n - 1) / 2);
    let lo = *keys.select_nth_unstable(k).1;
    let hi = *keys.select_nth_unstable(n - 1 - k).1;
    (f64_from_key(lo), f64_from_key(hi))
}

/// Oriented box of a point set that a few stray points cannot stretch: as [`fit_box`], but every
/// extent (and the area the yaw search minimises) runs from the `trim_fraction` quantile to the
/// `1 - trim_fraction` quantile instead of the minimum to the maximum. Lidar range noise and the
/// odd return from a neighbour or the wall behind sit in those tails; an object's faces do not.
/// With fewer than `min_points` points, or no trim, it is [`fit_box`].
pub fn fit_box_trimmed(points: &[Vec3], trim_fraction: f64, min_points: usize) -> OrientedBox {
    let n = points.len();
    if n < min_points.max(2) || trim_fraction <= 0.0 {
        return fit_box(points);
    }
    let k = ((n as f64) * trim_fraction.min(0.25)).floor() as usize;
    // The yaw search sees at most this many points (evenly strided): the area's minimum does not
    // move with more, and the search runs on every observation.
    const YAW_SAMPLE: usize = 800;
    let stride = n.div_ceil(YAW_SAMPLE).max(1);
    let sample: Vec<Vec2> = points.iter().step_by(stride).map(|p| p.xy()).collect();
    let ks = ((sample.len() as f64) * trim_fraction.min(0.25)).floor() as usize;
    let mut u = vec![0.0; sample.len()];
    let mut w = vec![0.0; sample.len()];
    let (mut us, mut ws) = (
        Vec::with_capacity(sample.len()),
        Vec::with_capacity(sample.len()),
    );
    // The yaw whose rectangle the points hug: each point scores by its nearness to the nearest
    // edge ("closeness", Zhang et al. 2017, L-shape fitting), the edges at the trimmed quantiles.
    // A minimum-area search prefers the diagonal of a partly seen L (its trimmed area ties or
    // wins there); closeness puts the edges on the faces the lidar saw.
    let score = |yaw: f64| {
        let (c, s) = (yaw.cos(), yaw.sin());
        for (i, p) in sample.iter().enumerate() {
            u[i] = p.x * c + p.y * s;
            w[i] = -p.x * s + p.y * c;
        }
        us.clear();
        us.extend(u.iter().map(|&x| f64_key(x)));
        ws.clear();
        ws.extend(w.iter().map(|&y| f64_key(y)));
        let (a, b) = trimmed_range(&mut us, ks);
        let (e, f) = trimmed_range(&mut ws, ks);
        u.iter()
            .zip(&w)
            .map(|(x, y)| {
                let d = (x - a)
                    .abs()
                    .min((b - x).abs())
                    .min((y - e).abs())
                    .min((f - y).abs());
                1.0 / d.max(CLOSENESS_FLOOR_M)
            })
            .sum::<f64>()
    };
    let yaw = search_yaw(score, Best::Most);
    let (c, s) = (yaw.cos(), yaw.sin());
    let mut u: Vec<i64> = points.iter().map(|p| f64_key(p.x * c + p.y * s)).collect();
    let mut w: Vec<i64> = points.iter().map(|p| f64_key(-p.x * s + p.y * c)).collect();
    let mut z: Vec<i64> = points.iter().map(|p| f64_key(p.z)).collect();
    let (u0, u1) = trimmed_range(&mut u, k);
    let (w0, w1) = trimmed_range(&mut w, k);
    let (z0, z1) = trimmed_range(&mut z, k);
    let centre = Vec2::new((u0 + u1) / 2.0, (w0 + w1) / 2.0).rotated(yaw);
    let min_extent = 0.05;
    let (mut l, mut wd) = ((u1 - u0).max(min_extent), (w1 - w0).max(min_extent));
    let mut yaw = yaw;
    if wd > l {
        std::mem::swap(&mut l, &mut wd);
        yaw += std::f64::consts::FRAC_PI_2;
    }
    OrientedBox::new(
        Vec3::new(centre.x, centre.y, (z0 + z1) / 2.0),
        Vec3::new(l, wd, (z1 - z0).max(min_extent)),
        super::vec::wrap_angle(yaw),
    )
}

/// What one view saw of an object, for completing a box fitted to the visible surfaces alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewExtent {
    /// Where the camera stood (map frame, horizontal).
    pub viewer: Vec2,
    /// Bottom and top of the object as the image's box spans them at the measured range (m):
    /// the lidar's rings are sparse at range, the pixels are not.
    pub z_min: f64,
    pub z_max: f64,
}

/// Complete a box fitted to what a lidar saw from one side: its vertical extent widened to the
/// image's (floor-clamped), and, when the visible points have almost no depth along the line of
/// sight (a face seen head-on), a depth equal to the visible width (at most `max_depth_m`) added on
/// the far side. A later view from another side measures the depth and replaces the guess.
pub fn complete_box(
    b: &OrientedBox,
    view: &ViewExtent,
    min_depth_m: f64,
    max_depth_m: f64,
    floor_z: f64,
) -> OrientedBox {
    let mut out = *b;
    let (z0, z1) = (
        b.z_min().min(view.z_min).max(floor_z),
        b.z_max().max(view.z_max),
    );
    if z1 > z0 {
        out.centre.z = (z0 + z1) / 2.0;
        out.size.z = z1 - z0;
    }
    // Thin in one horizontal axis: a face seen from one side (the lidar returns lie on it, and a
    // slightly oblique view adds only the little depth the face's width projects). Extend that axis
    // away from the viewer.
    let d = (b.centre.xy() - view.viewer).normalized();
    let (ax, ay) = (b.axis_x(), b.axis_x().perp());
    let (cx, cy) = (d.dot(ax), d.dot(ay));
    if b.size.x.min(b.size.y) < min_depth_m {
        if b.size.x < b.size.y {
            let target = b.size.y.min(max_depth_m).max(b.size.x);
            let sign = if cx == 0.0 { 1.0 } else { cx.signum() };
            let shift = ax * ((target - b.size.x) / 2.0 * sign);
            out.size.x = target;
            out.centre = Vec3::new(out.centre.x + shift.x, out.centre.y + shift.y, out.centre.z);
        } else {
            let target = b.size.x.min(max_depth_m).max(b.size.y);
            let sign = if cy == 0.0 { 1.0 } else { cy.signum() };
            let shift = ay * ((target - b.size.y) / 2.0 * sign);
            out.size.y = target;
            out.centre = Vec3::new(out.centre.x + shift.x, out.centre.y + shift.y, out.centre.z);
        }
        if out.size.y > out.size.x {
            std::mem::swap(&mut out.size.x, &mut out.size.y);
            out.yaw_rad = super::vec::wrap_angle(out.yaw_rad + std::f64::consts::FRAC_PI_2);
        }
    }
    out
}

/// Slab test against an axis-aligned box centred at the origin with half extents `half`.
pub(crate) fn slab(o: [f64; 3], d: [f64; 3], half: [f64; 3]) -> Option<f64> {
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k].abs() > half[k] {
                return None;
            }
        } else {
            let inv = 1.0 / d[k];
            let (a, b) = ((-half[k] - o[k]) * inv, (half[k] - o[k]) * inv);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(a);
            t1 = t1.min(b);
            if t0 > t1 {
                return None;
            }
        }
    }
    if t1 < 0.0 {
        None
    } else if t0 >= 0.0 {
        Some(t0)
    } else {
        Some(t1)
    }
}

#[cfg(test)]
mod tests {
    use super::super::vec::wrap_angle;
    use super::*;

    #[test]
    fn the_hull_holds_the_extreme_points_and_interior_points_change_no_fit() {
        // A rotated 2 m x 1 m rectangle's outline, then the same with points inside it.
        let outline: Vec<Vec3> = (0..40)
            .flat_map(|i| {
                let t = i as f64 / 40.0;
                [
                    Vec2::new(-1.0 + 2.0 * t, -0.5),
                    Vec2::new(-1.0 + 2.0 * t, 0.5),
                    Vec2::new(-1.0, -0.5 + t),
                    Vec2::new(1.0, -0.5 + t),
                ]
            })
            .map(|p| {
                let q = p.rotated(0.4);
                Vec3::new(q.x + 3.0, q.y - 1.0, 0.2)
            })
            .collect();
        let hull = convex_hull_xy(&outline);
        // Rounding leaves a few edge points a hair off their edge: kept, still few.
        assert!(
            hull.len() >= 4 && hull.len() <= outline.len() / 4,
            "{}",
            hull.len()
        );
        let mut filled = outline.clone();
        filled.extend((0..200).map(|i| {
            let q =
                Vec2::new((i % 20) as f64 / 12.0 - 0.8, (i / 20) as f64 / 12.0 - 0.4).rotated(0.4);
            Vec3::new(q.x + 3.0, q.y - 1.0, 0.9)
        }));
        let (a, b) = (fit_box(&outline), fit_box(&filled));
        assert!((a.yaw_rad - b.yaw_rad).abs() < 1e-12 && (a.size.x - b.size.x).abs() < 1e-12);
        assert!(
            (a.size.x - 2.0).abs() < 0.06 && (a.size.y - 1.0).abs() < 0.06,
            "{a:?}"
        );
    }

    #[test]
    fn a_trimmed_fit_ignores_stray_points_and_squares_up_on_a_partly_seen_l() {
        // Two faces of a 0.6 x 0.6 m chair rotated 20 degrees, seen from one corner: an L of
        // returns, 2 cm apart, plus three strays half a metre off (a neighbour, the wall behind).
        let chair = OrientedBox::new(Vec3::new(2.0, 1.0, 0.5), Vec3::new(0.6, 0.6, 1.0), 0.35);
        let mut pts = Vec::new();
        for i in 0..=30 {
            for k in 0..=10 {
                let t = -0.3 + i as f64 * 0.02;
                let z = k as f64 * 0.1;
                for local in [Vec2::new(t, -0.3), Vec2::new(-0.3, t)] {
                    let p = chair.centre.xy() + local.rotated(chair.yaw_rad);
                    pts.push(Vec3::new(p.x, p.y, z));
                }
            }
        }
        pts.extend([
            Vec3::new(2.9, 1.0, 0.5),
            Vec3::new(2.0, 1.7, 0.4),
            Vec3::new(1.3, 0.4, 0.6),
        ]);
        let plain = fit_box(&pts);
        let trimmed = fit_box_trimmed(&pts, 0.02, 50);
        assert!(
            plain.size.x > 0.9,
            "min/max stretched by the strays: {plain:?}"
        );
        assert!(
            (trimmed.size.x - 0.6).abs() < 0.05 && (trimmed.size.y - 0.6).abs() < 0.05,
            "{trimmed:?}"
        );
        // Square with the faces (modulo a quarter turn), not on the L's diagonal.
        let off = wrap_angle((trimmed.yaw_rad - chair.yaw_rad) * 4.0) / 4.0;
        assert!(off.abs() < 2f64.to_radians(), "yaw off by {off}");
        // A support this small is left to the plain fit.
        assert_eq!(fit_box_trimmed(&pts[..20], 0.02, 50), fit_box(&pts[..20]));
    }

    #[test]
    fn footprint_distance_and_ray_hit() {
        let b = OrientedBox::new(Vec3::new(2.0, 0.0, 0.5), Vec3::new(1.0, 2.0, 1.0), 0.0);
        assert!((b.distance_xy(Vec2::new(0.0, 0.0)) - 1.5).abs() < 1e-12);
        assert_eq!(b.distance_xy(Vec2::new(2.1, 0.3)), 0.0);
        let t = b.ray_hit(Vec3::new(0.0, 0.0, 0.5), Vec3::new(1.0, 0.0, 0.0));
        assert!((t.unwrap_or(0.0) - 1.5).abs() < 1e-12);
        assert!(
            b.ray_hit(Vec3::new(0.0, 0.0, 0.5), Vec3::new(-1.0, 0.0, 0.0))
                .is_none()
        );
        assert!(
            b.ray_hit(Vec3::new(0.0, 0.0, 2.0), Vec3::new(1.0, 0.0, 0.0))
                .is_none()
        );
    }
}
