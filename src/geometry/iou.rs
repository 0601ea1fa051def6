//! The 3D IoU of two yaw-oriented boxes, the overlap measure of tracking and scoring: the
//! footprints' intersection (parry2d's convex polygon intersection) times the height overlap, over
//! the union of the volumes.

use parry2d_f64::math::Vector;

use super::obb::OrientedBox;

/// Area of a simple polygon (counter-clockwise positive).
fn polygon_area(p: &[Vector]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>() / 2.0
}

/// Footprint intersection area of two oriented boxes: parry2d's convex polygon intersection
/// (O'Rourke's edge chase) of the two footprints, then its area.
fn footprint_intersection_area(a: &OrientedBox, b: &OrientedBox) -> f64 {
    // Two quadrilaterals meet in at most an octagon.
    let mut clipped = Vec::with_capacity(8);
    parry2d_f64::transformation::convex_polygons_intersection_points(
        &a.footprint_polygon(),
        &b.footprint_polygon(),
        &mut clipped,
    );
    if clipped.len() < 3 {
        0.0
    } else {
        polygon_area(&clipped).abs()
    }
}

/// 3D IoU of yaw-oriented boxes: footprint polygon intersection times height overlap, over the union.
pub fn iou_3d(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let h = (a.z_max().min(b.z_max()) - a.z_min().max(b.z_min())).max(0.0);
    if h <= 0.0 {
        return 0.0;
    }
    let inter = footprint_intersection_area(a, b) * h;
    let union = a.volume() + b.volume() - inter;
    if union <= 0.0 {
        0.0
    } else {
        (inter / union).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::obb::{ViewExtent, complete_box};
    use crate::geometry::vec::{Vec2, Vec3};

    fn unit(x: f64, y: f64, yaw: f64) -> OrientedBox {
        OrientedBox::new(Vec3::new(x, y, 0.5), Vec3::new(1.0, 1.0, 1.0), yaw)
    }

    #[test]
    fn iou_of_identical_boxes_is_one_and_disjoint_zero() {
        assert!((iou_3d(&unit(0.0, 0.0, 0.3), &unit(0.0, 0.0, 0.3)) - 1.0).abs() < 1e-9);
        assert_eq!(iou_3d(&unit(0.0, 0.0, 0.0), &unit(3.0, 0.0, 0.0)), 0.0);
    }

    #[test]
    fn iou_of_half_shifted_boxes_is_one_third() {
        let v = iou_3d(&unit(0.0, 0.0, 0.0), &unit(0.5, 0.0, 0.0));
        assert!((v - 1.0 / 3.0).abs() < 1e-9, "{v}");
    }

    #[test]
    fn iou_is_invariant_to_a_quarter_turn_of_a_square() {
        let v = iou_3d(
            &unit(0.0, 0.0, 0.0),
            &unit(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        assert!((v - 1.0).abs() < 1e-9);
        // 45 degrees: intersection of a square and its rotated copy is a regular octagon.
        let v = iou_3d(
            &unit(0.0, 0.0, 0.0),
            &unit(0.0, 0.0, std::f64::consts::FRAC_PI_4),
        );
        let octagon = 2.0 * (2.0f64.sqrt() - 1.0);
        assert!((v - octagon / (2.0 - octagon)).abs() < 1e-9, "{v}");
    }

    #[test]
    fn a_face_seen_head_on_gets_depth_away_from_the_viewer_and_the_image_height() {
        // The front face of a 0.5 m chair at x = 3.75..4.25, seen from the origin.
        let face = OrientedBox::new(
            Vec3::new(3.75, 0.0, 0.5),
            Vec3::new(0.5, 0.04, 0.6),
            std::f64::consts::FRAC_PI_2,
        );
        let view = ViewExtent {
            viewer: Vec2::new(0.0, 0.0),
            z_min: 0.0,
            z_max: 0.96,
        };
        let c = complete_box(&face, &view, 0.15, 1.0, 0.0);
        let chair = OrientedBox::new(Vec3::new(4.0, 0.0, 0.48), Vec3::new(0.5, 0.5, 0.96), 0.0);
        assert!(iou_3d(&c, &chair) > 0.8, "{c:?} iou {}", iou_3d(&c, &chair));
        // A box with real depth keeps it.
        let c2 = complete_box(&chair, &view, 0.15, 1.0, 0.0);
        assert!((c2.size.x - 0.5).abs() < 1e-9 && (c2.size.y - 0.5).abs() < 1e-9);
    }
}
