//! Candidate waypoints for an object goal and the score of a resting place, for the drive planner
//! of [`super::cmu::CmuWaypointModel`] (`plan_on`). The candidates are bounded: the footprint's
//! centre, rings at fixed distances beyond the footprint, and a grid over the footprint grown by a
//! margin. A resting place is good when it is inside the arrival tolerance of the footprint,
//! outside the footprint, near the preferred stand-off, and (so the robot faces the object with a
//! clear view) not behind an obstacle from it.
//!
//! ```
//! use embodied_nav_mcp::geometry::{OrientedBox, Vec2, Vec3};
//! use embodied_nav_mcp::motion::search::{CandidateParams, candidates, rest_cost};
//! let table = OrientedBox::new(Vec3::new(3.0, 0.0, 0.4), Vec3::new(1.0, 1.0, 0.8), 0.0);
//! let c = candidates(&table, &CandidateParams::default());
//! assert!(c.len() > 50 && c.len() < 200);
//! assert!(rest_cost(Vec2::new(1.9, 0.0), &table, 1.25, 0.6) < rest_cost(Vec2::new(0.0, 0.0), &table, 1.25, 0.6));
//! ```

use crate::geometry::{OrientedBox, Vec2};

use super::occupancy::ObstacleGrid;

/// Where candidates are placed.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateParams {
    pub ring_radii_m: Vec<f64>,
    pub ring_count: usize,
    pub grid_step_m: f64,
    pub grid_margin_m: f64,
}

impl Default for CandidateParams {
    fn default() -> Self {
        Self {
            ring_radii_m: vec![0.3, 0.6, 0.9],
            ring_count: 16,
            grid_step_m: 0.5,
            grid_margin_m: 1.5,
        }
    }
}

/// The candidate waypoints around `b` (map frame), the centre first.
pub fn candidates(b: &OrientedBox, p: &CandidateParams) -> Vec<Vec2> {
    let c = b.centre.xy();
    let (hx, hy) = (b.size.x / 2.0, b.size.y / 2.0);
    let mut out = vec![c];
    let count = p.ring_count.max(1);
    for &r in &p.ring_radii_m {
        for k in 0..count {
            // The ray from the centre leaves the footprint grown by r (a rectangle) here.
            let a = k as f64 * std::f64::consts::TAU / count as f64;
            let (dx, dy) = (a.cos(), a.sin());
            let tx = if dx.abs() > 1e-9 {
                (hx + r) / dx.abs()
            } else {
                f64::INFINITY
            };
            let ty = if dy.abs() > 1e-9 {
                (hy + r) / dy.abs()
            } else {
                f64::INFINITY
            };
            let t = tx.min(ty);
            out.push(c + Vec2::new(dx * t, dy * t).rotated(b.yaw_rad));
        }
    }
    let step = p.grid_step_m.max(0.05);
    let (gx, gy) = (hx + p.grid_margin_m, hy + p.grid_margin_m);
    let (nx, ny) = ((gx / step).floor() as i64, (gy / step).floor() as i64);
    for i in -nx..=nx {
        for j in -ny..=ny {
            if i == 0 && j == 0 {
                continue;
            }
            // Offset by a quarter step so no candidate sits exactly on the 0.05 m traversable
            // lattice (the converter's push divides by the distance to its nearest point).
            let local = Vec2::new(i as f64 * step + 0.013, j as f64 * step + 0.007);
            out.push(c + local.rotated(b.yaw_rad));
        }
    }
    out
}

/// Cost of resting at `rest` for object `b`: 0 at the stand-off, growing with the distance from it,
/// steeply outside the arrival tolerance and inside the footprint.
pub fn rest_cost(rest: Vec2, b: &OrientedBox, tolerance_m: f64, standoff_m: f64) -> f64 {
    let d = b.distance_xy(rest);
    let mut cost = (d - standoff_m).abs();
    if d > tolerance_m {
        cost += 10.0 * (d - tolerance_m) + 5.0;
    }
    if b.contains_xy(rest) {
        cost += 5.0;
    }
    cost
}

/// Whether an obstacle the server has seen stands between `rest` and `b`: a cell of `grid` on the
/// straight line from `rest` to the footprint's nearest point, outside the footprint grown by a
/// cell, whose returns reach `block_height_m` above the ground (`ground_z_m`) or the object's top
/// if that is lower. A wall hides everything; a counter does not hide the microwave on it.
pub fn view_blocked(
    grid: &ObstacleGrid,
    rest: Vec2,
    b: &OrientedBox,
    ground_z_m: f64,
    block_height_m: f64,
) -> bool {
    let to = b.closest_point_xy(rest);
    let height = (b.z_max() - ground_z_m).min(block_height_m);
    let grown = b.grown_xy(grid.step_m());
    let n = (rest.distance(to) / (grid.step_m() * 0.5)).ceil() as usize;
    (1..n).any(|k| {
        let q = rest + (to - rest) * (k as f64 / n as f64);
        !grown.contains_xy(q)
            && grid
                .index(q)
                .and_then(|i| grid.top_layer_m(i))
                .is_some_and(|top| top >= height)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use crate::motion::occupancy::GridParams;

    /// Returns of a column at `x`, |y| < 2, from `z0` to `z1`.
    fn column(x: f32, z0: f32, z1: f32) -> impl Iterator<Item = [f32; 3]> {
        (-20..=20).flat_map(move |j| {
            let n = ((z1 - z0) / 0.05) as i32;
            (0..=n).map(move |k| [x, j as f32 * 0.1, z0 + k as f32 * 0.05])
        })
    }

    #[test]
    fn a_wall_hides_an_object_and_a_low_counter_does_not() {
        let gp = GridParams::default();
        let cup = OrientedBox::new(Vec3::new(3.0, 0.0, 0.95), Vec3::new(0.2, 0.2, 0.1), 0.0);
        // A wall at x = 2.0 between the robot and the cup.
        let g = ObstacleGrid::from_points(Vec2::default(), &gp, 0.0, column(2.0, 0.2, 1.2), []);
        assert!(view_blocked(&g, Vec2::new(1.0, 0.0), &cup, 0.0, 1.0));
        assert!(!view_blocked(&g, Vec2::new(2.5, 0.0), &cup, 0.0, 1.0));
        // A 0.85 m counter under and in front of it.
        let g = ObstacleGrid::from_points(Vec2::default(), &gp, 0.0, column(2.6, 0.2, 0.85), []);
        assert!(!view_blocked(&g, Vec2::new(1.5, 0.0), &cup, 0.0, 1.0));
    }
}
