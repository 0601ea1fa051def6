//! Object reference: 3D IoU of the published box with the target's (`geometry::iou_3d`, oriented
//! footprints times height overlap over the union), a hit at `[score] iou_hit` (0.1, the paper's),
//! the distance between the two centres, and which scene object the published box overlaps most
//! (the wrong chair, or nothing), to explain a miss.
//!
//! No box published: not answered, IoU 0, no hit. A target id the scene lacks (the corpus loader
//! refuses such files): IoU 0, no hit, no centre distance.

use super::types::{AnswerBox, ReferenceScore, ScoreParams};
use crate::geometry::{OrientedBox, Vec3, iou_3d};
use crate::sim::scene::Scene;

/// The published box as an oriented box: the Marker's centre, scale (length along the heading,
/// width, height) and yaw, published in degrees.
pub fn answer_box(b: &AnswerBox) -> OrientedBox {
    OrientedBox::new(
        Vec3::new(b.centre[0], b.centre[1], b.centre[2]),
        Vec3::new(b.size[0], b.size[1], b.size[2]),
        b.yaw_deg.to_radians(),
    )
}

pub fn score(
    target: u32,
    scene: &Scene,
    published: Option<AnswerBox>,
    params: &ScoreParams,
) -> ReferenceScore {
    let Some(published) = published else {
        return ReferenceScore {
            answered: false,
            iou: 0.0,
            hit: false,
            centre_distance_m: None,
            overlaps_object: None,
        };
    };
    let answer = answer_box(&published);
    let truth = scene.object(target).map(|o| o.bbox());
    let iou = truth.map_or(0.0, |t| iou_3d(&answer, &t));
    // The object overlapped most; the first in scene order wins a tie.
    let overlaps_object = scene
        .objects
        .iter()
        .map(|o| (o.id, iou_3d(&answer, &o.bbox())))
        .filter(|&(_, v)| v > 0.0)
        .fold(None, |best: Option<(u32, f64)>, (id, v)| match best {
            Some((_, bv)) if bv >= v => best,
            _ => Some((id, v)),
        })
        .map(|(id, _)| id);
    ReferenceScore {
        answered: true,
        iou,
        hit: iou >= params.iou_hit,
        centre_distance_m: truth.map(|t| (answer.centre - t.centre).norm()),
        overlaps_object,
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{object, scene, unit_object};
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    /// Target 1: a unit cube at (0, 0); object 2 the same at (3, 0); object 3 a 2 x 1 x 1 m box at
    /// (0, 5), its length along x.
    fn the_scene() -> Scene {
        scene(vec![
            unit_object(1, 0.0, 0.0),
            unit_object(2, 3.0, 0.0),
            object(3, [0.0, 5.0, 0.5], [2.0, 1.0, 1.0], 0.0),
        ])
    }

    fn cube_at(x: f64, y: f64) -> Option<AnswerBox> {
        Some(AnswerBox {
            centre: [x, y, 0.5],
            size: [1.0, 1.0, 1.0],
            yaw_deg: 0.0,
        })
    }

    fn run(target: u32, b: Option<AnswerBox>) -> ReferenceScore {
        score(target, &the_scene(), b, &ScoreParams::default())
    }

    #[test]
    fn the_target_itself_is_a_hit() {
        let s = run(1, cube_at(0.0, 0.0));
        assert!(s.answered && s.hit);
        close(s.iou, 1.0);
        close(s.centre_distance_m.unwrap(), 0.0);
        assert_eq!(s.overlaps_object, Some(1));
    }

    #[test]
    fn a_shifted_box_is_a_hit_until_the_overlap_falls_under_a_tenth() {
        // Shifted 0.5 m: intersection 0.5 m^3, union 1 + 1 - 0.5 = 1.5: IoU 1/3 >= 0.1, hit.
        let s = run(1, cube_at(0.5, 0.0));
        close(s.iou, 1.0 / 3.0);
        assert!(s.hit);
        close(s.centre_distance_m.unwrap(), 0.5);
        // Shifted 0.8 m: 0.2 / 1.8 = 0.111: still a hit. Shifted 0.85 m: 0.15 / 1.85 = 0.081:
        // a miss, though it still overlaps the target most.
        let s = run(1, cube_at(0.8, 0.0));
        close(s.iou, 0.2 / 1.8);
        assert!(s.hit);
        let s = run(1, cube_at(0.85, 0.0));
        close(s.iou, 0.15 / 1.85);
        assert!(!s.hit);
        assert_eq!(s.overlaps_object, Some(1));
        // The hit threshold is config: at 0.5, a third is a miss.
        let strict = ScoreParams {
            iou_hit: 0.5,
            ..ScoreParams::default()
        };
        assert!(!score(1, &the_scene(), cube_at(0.5, 0.0), &strict).hit);
    }

    #[test]
    fn the_wrong_object_overlaps_it_not_the_target() {
        // The cube at (3, 0): object 2 exactly, nothing of the target; centres 3 m apart.
        let s = run(1, cube_at(3.0, 0.0));
        assert!(s.answered && !s.hit);
        close(s.iou, 0.0);
        close(s.centre_distance_m.unwrap(), 3.0);
        assert_eq!(s.overlaps_object, Some(2));
        // Between the two, nearer object 2: (2.2, 0) overlaps the target 0 (its face at 0.5, the
        // box's at 1.7) and object 2 by 0.2 / 1.8.
        let s = run(1, cube_at(2.2, 0.0));
        assert_eq!(s.overlaps_object, Some(2));
        // In empty space: overlaps nothing.
        let s = run(1, cube_at(10.0, 10.0));
        assert_eq!(s.overlaps_object, None);
        close(s.centre_distance_m.unwrap(), 200f64.sqrt());
    }

    #[test]
    fn the_published_yaw_is_in_degrees() {
        // Object 3 is 2 m along x. Published as length 1, width 2 turned 90 degrees: the same
        // footprint, IoU 1. (Read as 90 radians it would be turned ~116.6 degrees: IoU < 1.)
        let turned = Some(AnswerBox {
            centre: [0.0, 5.0, 0.5],
            size: [1.0, 2.0, 1.0],
            yaw_deg: 90.0,
        });
        close(run(3, turned).iou, 1.0);
        // Length 2 along a 90-degree heading: a 1 x 2 m footprint across a 2 x 1 m one:
        // intersection 1 x 1 x 1 = 1, union 2 + 2 - 1 = 3: IoU 1/3.
        let crossed = Some(AnswerBox {
            centre: [0.0, 5.0, 0.5],
            size: [2.0, 1.0, 1.0],
            yaw_deg: 90.0,
        });
        close(run(3, crossed).iou, 1.0 / 3.0);
    }

    #[test]
    fn no_box_is_not_answered() {
        let s = run(1, None);
        assert!(!s.answered && !s.hit);
        close(s.iou, 0.0);
        assert!(s.centre_distance_m.is_none() && s.overlaps_object.is_none());
        // A target the scene lacks scores 0 without a centre distance.
        let s = run(99, cube_at(0.0, 0.0));
        assert!(s.answered && !s.hit);
        close(s.iou, 0.0);
        assert!(s.centre_distance_m.is_none());
        assert_eq!(s.overlaps_object, Some(1));
    }
}
