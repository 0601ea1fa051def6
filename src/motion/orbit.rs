//! An arc of viewpoints around an object (pure): `orbit` drives to each in turn so that perception
//! sees the object from every side and its record's box grows from a single face to the whole
//! object.
//!
//! Viewpoints lie on a circle about the footprint's centre, evenly spaced, starting from the
//! robot's own bearing and going round counter-clockwise; the radius is the configured one, or more
//! where the footprint is large (a viewpoint never lies inside the footprint grown by the
//! clearance). Each heading faces the object. Whether a viewpoint is reachable is the caller's
//! question (traversable area, controller model).
//!
//! ```
//! use embodied_nav_mcp::geometry::{OrientedBox, Vec2, Vec3};
//! use embodied_nav_mcp::motion::orbit::{OrbitParams, viewpoints};
//! let table = OrientedBox::new(Vec3::new(0.0, 0.0, 0.4), Vec3::new(1.0, 1.0, 0.8), 0.0);
//! let v = viewpoints(&table, Vec2::new(3.0, 0.0), &OrbitParams::default());
//! assert_eq!(v.len(), OrbitParams::default().count - 1);
//! assert!(v.iter().all(|p| (p.at.norm() - 2.0).abs() < 1e-9));
//! ```

use crate::geometry::{OrientedBox, Vec2, wrap_angle};

/// The arc's shape and how it is driven; the configuration's `[orbit]` section. Defaults are ours.
#[derive(
    Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(default, deny_unknown_fields)]
pub struct OrbitParams {
    /// Viewpoints on the full circle, the robot's own included (6: one every 60 degrees, so every
    /// face of a box is seen head-on from at least one).
    pub count: usize,
    /// Distance of the viewpoints from the footprint's centre (m): 2.0 keeps a 1 m object inside a
    /// 90 degree camera face and the robot clear of its planner's 0.34 m clearance.
    pub radius_m: f64,
    /// At least this far from the footprint itself (m), for objects larger than the radius allows.
    /// 0.8: ours.
    pub min_clearance_m: f64,
    /// A viewpoint is skipped when the controller model predicts a rest farther than this from it
    /// (m). 1.0: ours.
    pub max_predicted_error_m: f64,
    /// Arrival at a viewpoint (m). 0.6: ours.
    pub viewpoint_tolerance_m: f64,
    /// A viewpoint off the traversable area moves to the nearest traversable point within this (m).
    /// 1.2: ours.
    pub viewpoint_search_m: f64,
}

impl Default for OrbitParams {
    fn default() -> Self {
        Self {
            count: 6,
            radius_m: 2.0,
            min_clearance_m: 0.8,
            max_predicted_error_m: 1.0,
            viewpoint_tolerance_m: 0.6,
            viewpoint_search_m: 1.2,
        }
    }
}

/// One viewpoint: where to stand and the heading that faces the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewpoint {
    pub at: Vec2,
    pub yaw_rad: f64,
}

/// The viewpoints round `object` from `robot`, the robot's own position excluded, in the order to
/// visit them (counter-clockwise from the robot's bearing).
pub fn viewpoints(object: &OrientedBox, robot: Vec2, p: &OrbitParams) -> Vec<Viewpoint> {
    let c = object.centre.xy();
    let half_diag = (object.size.x.hypot(object.size.y)) / 2.0;
    let r = p.radius_m.max(half_diag + p.min_clearance_m);
    let start = (robot - c).angle();
    let n = p.count.max(2);
    (1..n)
        .map(|k| {
            let a = wrap_angle(start + std::f64::consts::TAU * k as f64 / n as f64);
            let at = c + Vec2::new(a.cos(), a.sin()) * r;
            Viewpoint {
                at,
                yaw_rad: wrap_angle(a + std::f64::consts::PI),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    #[test]
    fn the_arc_goes_round_from_the_robot_and_faces_the_object() {
        let sofa = OrientedBox::new(Vec3::new(1.0, 1.0, 0.4), Vec3::new(3.0, 1.0, 0.8), 0.3);
        let p = OrbitParams::default();
        let v = viewpoints(&sofa, Vec2::new(1.0, -2.0), &p);
        assert_eq!(v.len(), 5);
        // A large footprint pushes the circle out: never closer than the clearance.
        for w in &v {
            assert!(sofa.distance_xy(w.at) >= p.min_clearance_m - 1e-9, "{w:?}");
            let to = sofa.centre.xy() - w.at;
            assert!(wrap_angle(to.angle() - w.yaw_rad).abs() < 1e-9);
        }
        // Counter-clockwise from the robot's bearing (-90 deg): the first is at -30 deg.
        let first = (v[0].at - sofa.centre.xy()).angle();
        assert!((first - (-30f64).to_radians()).abs() < 1e-9, "{first}");
    }
}
