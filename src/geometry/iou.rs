//! The 3D IoU of two yaw-oriented boxes, the overlap measure of tracking and scoring: the
//! footprints' intersection times the height overlap, over the union of the volumes.

use super::obb::OrientedBox;
use super::vec::Vec2;

/// Area of a simple polygon (counter-clockwise positive).
fn polygon_area(p: &[Vec2]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].cross(p[(i + 1) % n])).sum::<f64>() / 2.0
}

/// Sutherland-Hodgman clip of `subject` by the convex counter-clockwise polygon `clip`.
///
/// Hand-written, not parry2d's `convex_polygons_intersection_points`: on two identical
/// axis-aligned footprints (every edge shared: a box against itself or an unchanged copy) parry
/// 0.31 returns no intersection, so the IoU came out 0 instead of 1 (`cargo bench --bench
/// geometry`, "footprint IoU"; `docs/experiments.md`).
fn clip_convex(subject: &[Vec2], clip: &[Vec2]) -> Vec<Vec2> {
    let mut out: Vec<Vec2> = subject.to_vec();
    for i in 0..clip.len() {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[i], clip[(i + 1) % clip.len()]);
        let edge = b - a;
        let inside = |p: Vec2| edge.cross(p - a) >= -1e-12;
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (pi, qi) = (inside(p), inside(q));
            if pi {
                out.push(p);
            }
            if pi != qi {
                let d = q - p;
                let denom = edge.cross(d);
                if denom.abs() > 1e-15 {
                    let t = edge.cross(a - p) / denom;
                    out.push(p + d * t);
                }
            }
        }
    }
    out
}

/// Footprint intersection area of two oriented boxes.
fn footprint_intersection_area(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let clipped = clip_convex(&a.corners_xy(), &b.corners_xy());
    if clipped.len() < 3 {
        0.0
    } else {
        polygon_area(&clipped).abs()
    }
}

/// The volume two yaw-oriented boxes share: footprint polygon intersection times height overlap.
pub fn intersection_volume(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let h = (a.z_max().min(b.z_max()) - a.z_min().max(b.z_min())).max(0.0);
    if h <= 0.0 {
        return 0.0;
    }
    footprint_intersection_area(a, b) * h
}

/// 3D IoU of yaw-oriented boxes: footprint polygon intersection times height overlap, over the union.
pub fn iou_3d(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let inter = intersection_volume(a, b);
    if inter <= 0.0 {
        return 0.0;
    }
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

    #[test]
    fn identical_axis_aligned_boxes_overlap_fully() {
        let b = OrientedBox::new(Vec3::new(1.0, 2.0, 0.4), Vec3::new(1.2, 0.6, 0.8), 0.0);
        assert!((iou_3d(&b, &b) - 1.0).abs() < 1e-12);
    }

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
