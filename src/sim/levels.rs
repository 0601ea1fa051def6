//! Levels of a scene and the physical form of objects whose box is not solid (issue #17), as pure
//! functions over a [`Scene`]; the importer calls [`resolve`] on every scene it makes.
//!
//! A scene has one **ground floor** (the Floor structures the robot drives on) and may have
//! **upper floors**: Floor slabs whose bottom is above `OVERHEAD_BOTTOM_MIN_M` (1.25 m)
//! ([`Structure::is_upper_floor`]), overhead to the robot, which never leaves the ground floor.
//!
//! [`resolve`] gives physical forms (the attribute `form`, see [`super::scene`]):
//! - a **staircase** (labels [`STAIRS_LABELS`] after [`normalise_label`]) becomes a flight of steps
//!   rising toward the upper floor its high end meets: the end of its long axis from which, a
//!   [`STAIR_SLAB_REACH_M`] step further out, one stands on an upper floor slab whose top is within
//!   [`STAIR_SLAB_MAX_DZ_M`] of the staircase's top ([`find_high_end`]). When no slab qualifies it
//!   rises toward the end nearer any upper floor; with no upper floor at all it stays a solid box
//!   (with a warning). A form already written in the scene is kept.
//! - a **stair rail** (labels [`RAIL_LABELS`]) standing beside a resolved flight
//!   ([`STAIR_RAIL_MAX_GAP_M`]), parallel to its rise ([`STAIR_RAIL_MAX_AXIS_DIFF_RAD`]) and
//!   starting near its foot, follows the flight's slope. Any other railing keeps its box: on an
//!   upper level it is overhead by the 1.25 m rule, on the ground floor it blocks as a rail does.
//!
//! What stays solid on purpose is in [`super::scene`]'s module doc (tables, chairs, desks).

use crate::geometry::{OrientedBox, Vec2};

use super::scene::{
    FORM_KEY, FORM_STAIR_RAIL, FORM_STAIRS, ObjectForm, RISES_TOWARD_KEY, RiseSide, Scene,
    SceneObject, Structure, footprint_gap_m,
};

/// Labels of staircases, after [`normalise_label`].
pub const STAIRS_LABELS: &[&str] = &[
    "stairs",
    "stair",
    "staircase",
    "staircases",
    "steps",
    "stairway",
    "stairways",
    "stair case",
    "stair way",
];

/// Labels of rails that may run beside a flight, after [`normalise_label`].
pub const RAIL_LABELS: &[&str] = &[
    "stair rail",
    "stair rails",
    "stair railing",
    "stair railings",
    "banister",
    "banisters",
    "bannister",
    "bannisters",
    "handrail",
    "handrails",
    "hand rail",
    "hand rails",
    "railing",
    "railings",
    "rail",
    "rails",
    "balustrade",
    "balustrades",
    // HM3D's names: a handrail is a "stair handle", a rail of the flight a "stairs railing".
    "stair handle",
    "stair handles",
    "stairs handle",
    "stairs handles",
    "stairs railing",
    "stairs railings",
    "stairs rail",
    "stairs rails",
];

/// How far beyond a staircase's end (m) the upper floor slab it meets may begin. Ours: object
/// lists put the two boxes edge to edge give or take a few centimetres; 0.3 m allows a landing gap
/// without reaching a slab across a room.
pub const STAIR_SLAB_REACH_M: f64 = 0.3;

/// The slab's top is at most this far (m) from the staircase box's top. Ours: a staircase box ends
/// at the landing, or a rail's height above it.
pub const STAIR_SLAB_MAX_DZ_M: f64 = 1.0;

/// A stair rail's footprint is at most this far (m) from the flight's.
pub const STAIR_RAIL_MAX_GAP_M: f64 = 0.3;

/// A stair rail's long axis is within this angle of the flight's rise axis (15 degrees).
pub const STAIR_RAIL_MAX_AXIS_DIFF_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// A stair rail starts at most this high (m) above the flight's foot: it rises from the floor
/// beside the first steps (its posts in the box), or its box starts at the handrail itself, a
/// handrail's height over the first tread (ours: building codes ask 0.86-0.97 m, plus one rise;
/// scanned layouts box the handrail alone, 0.9 m up).
pub const STAIR_RAIL_MAX_FOOT_DZ_M: f64 = 1.2;

/// A label lower-cased, underscores and runs of whitespace made single spaces, trimmed.
pub fn normalise_label(label: &str) -> String {
    label
        .replace('_', " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

pub fn is_stairs_label(label: &str) -> bool {
    STAIRS_LABELS.contains(&normalise_label(label).as_str())
}

pub fn is_rail_label(label: &str) -> bool {
    RAIL_LABELS.contains(&normalise_label(label).as_str())
}

/// The upper floor slabs of `scene`.
pub fn upper_floors(scene: &Scene) -> Vec<&Structure> {
    scene
        .structures
        .iter()
        .filter(|s| s.is_upper_floor())
        .collect()
}

/// How far (m) an object's bottom may sit under an upper slab's top and still stand on it. Ours:
/// object lists put a thing's box on the slab give or take a few centimetres.
pub const ON_SLAB_SLACK_M: f64 = 0.05;

/// Whether `o` stands on an upper floor: its footprint centre is over an upper floor slab and its
/// bottom at or above that slab's top (less [`ON_SLAB_SLACK_M`]). The robot on the ground floor
/// never reaches it, and the slab hides it from below.
pub fn stands_on_upper_floor(scene: &Scene, o: &SceneObject) -> bool {
    let b = o.bbox();
    upper_floors(scene).iter().any(|s| {
        let slab = s.bbox();
        slab.contains_xy(b.centre.xy()) && b.z_min() >= slab.z_max() - ON_SLAB_SLACK_M
    })
}

/// Map-frame unit direction of `side` for box `b`.
fn world_dir(b: &OrientedBox, side: RiseSide) -> Vec2 {
    side.local_dir().rotated(b.yaw_rad)
}

/// Half the box's extent along `side`.
fn half_run(b: &OrientedBox, side: RiseSide) -> f64 {
    if side.along_length() {
        b.size.x / 2.0
    } else {
        b.size.y / 2.0
    }
}

/// The centre of the box's end face on `side`.
fn end_centre(b: &OrientedBox, side: RiseSide) -> Vec2 {
    b.centre.xy() + world_dir(b, side) * half_run(b, side)
}

/// The sides of the box's long axis (length first when the footprint is square).
fn long_axis_sides(b: &OrientedBox) -> [RiseSide; 2] {
    if b.size.x >= b.size.y {
        [RiseSide::PlusLength, RiseSide::MinusLength]
    } else {
        [RiseSide::PlusWidth, RiseSide::MinusWidth]
    }
}

/// How a staircase's high end was found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HighEnd {
    /// The end meets the edge of `scene.structures[slab]`.
    MeetsSlab { side: RiseSide, slab: usize },
    /// No slab edge within reach: the end nearer an upper floor (`scene.structures[slab]`).
    NearerUpperFloor { side: RiseSide, slab: usize },
    /// The scene has no upper floor.
    None,
}

/// The high end of staircase box `b` (module doc): along its long axis, the end from which a step
/// of [`STAIR_SLAB_REACH_M`] outward lands on an upper floor slab whose top is within
/// [`STAIR_SLAB_MAX_DZ_M`] of `b`'s top, while the step inward is not on it (the flight runs up
/// to the slab's edge, not under it); when both ends qualify, or neither, the end nearer an upper
/// floor's footprint.
pub fn find_high_end(scene: &Scene, b: &OrientedBox) -> HighEnd {
    let slabs: Vec<(usize, OrientedBox)> = scene
        .structures
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_upper_floor())
        .map(|(i, s)| (i, s.bbox()))
        .collect();
    if slabs.is_empty() {
        return HighEnd::None;
    }
    let sides = long_axis_sides(b);
    let meets = |side: RiseSide| -> Option<usize> {
        let e = end_centre(b, side);
        let d = world_dir(b, side);
        let step = STAIR_SLAB_REACH_M.min(half_run(b, side));
        slabs
            .iter()
            .filter(|(_, s)| (s.z_max() - b.z_max()).abs() <= STAIR_SLAB_MAX_DZ_M)
            .filter(|(_, s)| s.contains_xy(e + d * step) && !s.contains_xy(e - d * step))
            .map(|(i, s)| (*i, s.distance_xy(e)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    };
    let nearest = |side: RiseSide| -> (usize, f64) {
        let e = end_centre(b, side);
        slabs
            .iter()
            .map(|(i, s)| (*i, s.distance_xy(e)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f64::INFINITY))
    };
    match (meets(sides[0]), meets(sides[1])) {
        (Some(slab), None) => HighEnd::MeetsSlab {
            side: sides[0],
            slab,
        },
        (None, Some(slab)) => HighEnd::MeetsSlab {
            side: sides[1],
            slab,
        },
        _ => {
            let (a, b) = (nearest(sides[0]), nearest(sides[1]));
            let (side, (slab, _)) = if a.1 <= b.1 {
                (sides[0], a)
            } else {
                (sides[1], b)
            };
            HighEnd::NearerUpperFloor { side, slab }
        }
    }
}

fn set_form(o: &mut SceneObject, form: &str, side: RiseSide) {
    o.attributes.insert(FORM_KEY.to_string(), form.to_string());
    o.attributes
        .insert(RISES_TOWARD_KEY.to_string(), side.as_str().to_string());
}

/// Give staircases and the rails beside them their physical form (module doc). Objects that
/// already carry a `form` attribute are left as they are. Returns one warning line per staircase
/// whose high end had to be guessed or that stays solid, and per object whose form attributes
/// name no form ([`form_problems`]); the caller logs them.
pub fn resolve(scene: &mut Scene) -> Vec<String> {
    let mut warnings = Vec::new();
    for k in 0..scene.objects.len() {
        let o = &scene.objects[k];
        if !is_stairs_label(&o.label) || o.attributes.contains_key(FORM_KEY) {
            continue;
        }
        let (id, label, b) = (o.id, o.label.clone(), o.bbox());
        match find_high_end(scene, &b) {
            HighEnd::MeetsSlab { side, .. } => {
                set_form(&mut scene.objects[k], FORM_STAIRS, side);
            }
            HighEnd::NearerUpperFloor { side, slab } => {
                warnings.push(format!(
                    "object {id} ({label}): staircase meets no upper floor's edge; rising toward \
                     its {} end, the one nearer upper floor structure {slab}",
                    side.as_str()
                ));
                set_form(&mut scene.objects[k], FORM_STAIRS, side);
            }
            HighEnd::None => {
                warnings.push(format!(
                    "object {id} ({label}): staircase in a scene with no upper floor; kept as a \
                     solid box"
                ));
            }
        }
    }
    // Flights resolved above (or written by hand): rails beside them follow their slope.
    let flights: Vec<(OrientedBox, Vec2)> = scene
        .objects
        .iter()
        .filter_map(|o| match o.form() {
            ObjectForm::Stairs(side) => Some((o.bbox(), world_dir(&o.bbox(), side))),
            _ => None,
        })
        .collect();
    for o in &mut scene.objects {
        if !is_rail_label(&o.label) || o.attributes.contains_key(FORM_KEY) {
            continue;
        }
        let r = o.bbox();
        let side = flights.iter().find_map(|(f, up)| {
            let beside = footprint_gap_m(&r, f) <= STAIR_RAIL_MAX_GAP_M
                && (r.z_min() - f.z_min()) <= STAIR_RAIL_MAX_FOOT_DZ_M;
            let side = long_axis_sides(&r).into_iter().max_by(|a, b| {
                world_dir(&r, *a)
                    .dot(*up)
                    .total_cmp(&world_dir(&r, *b).dot(*up))
            })?;
            let parallel = world_dir(&r, side).dot(*up) >= STAIR_RAIL_MAX_AXIS_DIFF_RAD.cos();
            (beside && parallel).then_some(side)
        });
        if let Some(side) = side {
            set_form(o, FORM_STAIR_RAIL, side);
        }
    }
    warnings.extend(form_problems(scene));
    warnings
}

/// Objects whose form attributes name no form (they are solid boxes), one line each.
pub fn form_problems(scene: &Scene) -> Vec<String> {
    scene
        .objects
        .iter()
        .filter_map(|o| {
            o.parse_form()
                .err()
                .map(|e| format!("object {} ({}): {e}; treated as a solid box", o.id, o.label))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::sim::scene::{
        OVERHEAD_BOTTOM_MIN_M, Rgb, Spawn, StructureKind, is_obstacle_box, stair_step_count,
    };

    fn object(id: u32, label: &str, centre: [f64; 3], size: [f64; 3], yaw: f64) -> SceneObject {
        SceneObject {
            id,
            label: label.into(),
            centre,
            size,
            heading_rad: yaw,
            colour: Rgb(120, 90, 60),
            colour_name: None,
            attributes: BTreeMap::new(),
        }
    }

    fn slab(centre: [f64; 2], size: [f64; 2], top: f64, yaw: f64) -> Structure {
        Structure {
            kind: StructureKind::Floor,
            centre: [centre[0], centre[1], top - 0.05],
            size: [size[0], size[1], 0.1],
            heading_rad: yaw,
            synthesised: false,
        }
    }

    fn scene(objects: Vec<SceneObject>, structures: Vec<Structure>) -> Scene {
        Scene {
            name: "levels".into(),
            description: None,
            spawn: Spawn::default(),
            objects,
            structures,
            traversable: None,
        }
    }

    /// A yawed staircase whose high end meets a yawed slab: the flight rises toward the slab
    /// whichever way its heading points, and rotating the whole scene changes nothing.
    #[test]
    fn the_high_end_is_the_one_meeting_a_yawed_slab() {
        for scene_yaw in [0.0, 0.5, 2.0, -2.8] {
            for flip in [0.0, std::f64::consts::PI] {
                let rot = |x: f64, y: f64| Vec2::new(x, y).rotated(scene_yaw);
                // Staircase along +x from x = -1.8 to 1.8; the slab starts at x = 1.85.
                let c = rot(0.0, 0.0);
                let s = rot(4.85, 0.0);
                let stairs = object(
                    1,
                    "Stair_Case",
                    [c.x, c.y, 1.45],
                    [3.6, 1.1, 2.9],
                    scene_yaw + flip,
                );
                // The slab yawed 0.3 rad off the staircase: its edge still crosses the landing.
                let mut sc = scene(
                    vec![stairs],
                    vec![
                        slab([0.0, 0.0], [20.0, 20.0], 0.0, 0.0),
                        slab([s.x, s.y], [6.0, 6.0], 2.9, scene_yaw + 0.3),
                    ],
                );
                let b = sc.objects[0].bbox();
                let high = find_high_end(&sc, &b);
                let HighEnd::MeetsSlab { side, slab } = high else {
                    panic!("yaw {scene_yaw} flip {flip}: {high:?}");
                };
                assert_eq!(slab, 1);
                // The chosen end points toward the slab.
                let dir = world_dir(&b, side);
                assert!(dir.dot(rot(1.0, 0.0)) > 0.99, "{scene_yaw} {flip} {side:?}");
                assert!(resolve(&mut sc).is_empty());
                let ObjectForm::Stairs(r) = sc.objects[0].form() else {
                    panic!("not stairs")
                };
                assert_eq!(r, side);
                // The highest step is the one next to the slab.
                let steps = sc.objects[0].solid_boxes();
                let top = steps.last().unwrap();
                assert!(top.centre.xy().distance(s) < steps[0].centre.xy().distance(s));
            }
        }
    }

    #[test]
    fn a_staircase_without_a_slab_edge_rises_toward_the_nearer_upper_floor_or_stays_solid() {
        // The slab is 2 m beyond the -x end: out of reach, but the nearer one.
        let stairs = object(1, "steps", [0.0, 0.0, 1.45], [3.6, 1.1, 2.9], 0.0);
        let mut sc = scene(
            vec![stairs.clone()],
            vec![slab([-6.8, 0.0], [6.0, 6.0], 2.9, 0.0)],
        );
        assert!(matches!(
            find_high_end(&sc, &sc.objects[0].bbox()),
            HighEnd::NearerUpperFloor {
                side: RiseSide::MinusLength,
                slab: 0
            }
        ));
        let warnings = resolve(&mut sc);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(warnings[0].contains("object 1 (steps)") && warnings[0].contains("-length"));
        assert_eq!(
            sc.objects[0].form(),
            ObjectForm::Stairs(RiseSide::MinusLength)
        );
        // No upper floor: solid.
        let mut sc = scene(vec![stairs], vec![slab([0.0, 0.0], [9.0, 9.0], 0.0, 0.0)]);
        let warnings = resolve(&mut sc);
        assert!(warnings.len() == 1 && warnings[0].contains("kept as a solid box"));
        assert_eq!(sc.objects[0].form(), ObjectForm::Solid);
        assert_eq!(sc.objects[0].solid_boxes(), vec![sc.objects[0].bbox()]);
    }

    #[test]
    fn labels_are_matched_after_normalising() {
        for l in [
            "Stairs",
            "STAIRCASE",
            "stair_case",
            "  steps ",
            "Stairways",
            "stair",
        ] {
            assert!(is_stairs_label(l), "{l}");
        }
        for l in ["step stool", "stairs lamp", "chair"] {
            assert!(!is_stairs_label(l), "{l}");
        }
        assert!(is_rail_label("Stair_Rail"));
        assert!(is_rail_label("banister"));
    }

    /// The flight of the two-level fixture's staircase (3.6 m run, 2.9 m rise): every step higher
    /// than the planner's obstacle height, the low end blocking from the floor up, the space under
    /// the high end free (overhead), and the steps filling the box's top surface.
    #[test]
    fn step_geometry() {
        let stairs = {
            let mut o = object(
                1,
                "stairs",
                [2.45, -0.3, 1.45],
                [3.6, 1.1, 2.9],
                std::f64::consts::FRAC_PI_2,
            );
            o.attributes.insert(FORM_KEY.into(), FORM_STAIRS.into());
            o.attributes
                .insert(RISES_TOWARD_KEY.into(), "+length".into());
            o
        };
        let steps = stairs.solid_boxes();
        assert_eq!(steps.len(), stair_step_count(2.9));
        assert_eq!(steps.len(), 16);
        let rise = steps[0].z_max() - steps[0].z_min();
        assert!(rise > 0.15 && (0.17..=0.19).contains(&rise), "{rise}");
        for w in steps.windows(2) {
            // Each step one rise above the previous, and one tread further up (+y here).
            assert!((w[1].z_max() - w[0].z_max() - rise).abs() < 1e-9);
            assert!(
                (w[1].z_min() - w[0].z_max()).abs() < 1e-9,
                "a connected band"
            );
            assert!(w[1].centre.y > w[0].centre.y);
        }
        assert!(
            steps[0].z_min().abs() < 1e-9,
            "the first step stands on the floor"
        );
        assert!((steps.last().unwrap().z_max() - 2.9).abs() < 1e-9);
        // Inside the box, and covering its whole footprint.
        let b = stairs.bbox();
        let area: f64 = steps.iter().map(|s| s.size.x * s.size.y).sum();
        assert!((area - 3.6 * 1.1).abs() < 1e-9);
        for s in &steps {
            for c in s.corners_xy() {
                assert!(b.distance_xy(c) < 1e-9);
            }
        }
        // The low end blocks: a point on the floor 0.2 m in from the low end is under an obstacle
        // step; the high end's last 1.5 m are overhead (free to the planner).
        let under = |y: f64| -> Vec<&OrientedBox> {
            steps
                .iter()
                .filter(|s| s.contains_xy(Vec2::new(2.45, y)))
                .collect()
        };
        assert!(under(-2.0).iter().all(|s| is_obstacle_box(s)) && !under(-2.0).is_empty());
        for y in [0.0, 0.5, 1.0, 1.45] {
            let over = under(y);
            assert!(!over.is_empty());
            assert!(
                over.iter().all(|s| s.z_min() > OVERHEAD_BOTTOM_MIN_M),
                "{y}"
            );
        }
        let obstacle_parts = stairs.obstacle_parts();
        assert!(obstacle_parts.len() >= 6 && obstacle_parts.len() < steps.len());
        assert!(stairs.is_obstacle());
    }

    #[test]
    fn a_rail_beside_a_flight_follows_its_slope_and_an_upper_railing_is_overhead() {
        let stairs = object(1, "stairs", [0.0, 0.0, 1.45], [3.6, 1.1, 2.9], 0.0);
        // Beside the flight, along it, from the floor to 0.9 m over the top.
        let rail = object(2, "banister", [0.0, -0.6, 1.9], [3.6, 0.05, 3.8], 0.0);
        // Along the slab's edge, up on the upper level.
        let railing = object(3, "railing", [4.0, 3.0, 3.4], [0.05, 4.0, 1.0], 0.0);
        let mut sc = scene(
            vec![stairs, rail, railing],
            vec![
                slab([0.0, 0.0], [20.0, 20.0], 0.0, 0.0),
                slab([4.8, 0.0], [6.0, 8.0], 2.9, 0.0),
            ],
        );
        assert!(resolve(&mut sc).is_empty());
        assert_eq!(
            sc.objects[0].form(),
            ObjectForm::Stairs(RiseSide::PlusLength)
        );
        assert_eq!(
            sc.objects[1].form(),
            ObjectForm::StairRail(RiseSide::PlusLength)
        );
        assert_eq!(sc.objects[2].form(), ObjectForm::Solid);
        assert!(!sc.objects[2].is_obstacle(), "overhead by the 1.25 m rule");
        let segs = sc.objects[1].solid_boxes();
        assert!(segs.iter().all(|s| (s.size.z - 0.9).abs() < 1e-9));
        // The rail's foot blocks, its high end is overhead like the steps beside it.
        assert!(is_obstacle_box(&segs[0]));
        assert!(segs.last().unwrap().z_min() > OVERHEAD_BOTTOM_MIN_M);
        assert!((segs.last().unwrap().z_max() - 3.8).abs() < 1e-9);
    }

    /// HM3D boxes the handrail alone: a `stair handle` from 0.9 m over the first tread to 0.9 m
    /// over the landing, beside the flight. It follows the flight's slope (its 6 m box as a solid
    /// block 0.9 m up would wall off the free space under the high end).
    #[test]
    fn a_scanned_stair_handle_starting_at_handrail_height_follows_the_flight() {
        let stairs = object(1, "stair", [0.0, 0.0, 1.45], [3.6, 1.1, 2.9], 0.0);
        let handle = object(2, "Stair Handle", [0.0, 0.5, 2.35], [3.6, 0.12, 2.9], 3.1);
        let mut sc = scene(
            vec![stairs, handle],
            vec![
                slab([0.0, 0.0], [20.0, 20.0], 0.0, 0.0),
                slab([4.8, 0.0], [6.0, 8.0], 2.9, 0.0),
            ],
        );
        assert!(resolve(&mut sc).is_empty());
        let ObjectForm::StairRail(side) = sc.objects[1].form() else {
            panic!("{:?}", sc.objects[1].attributes)
        };
        // Its heading is reversed (3.1 rad): it rises toward its own -length, the flight's +x.
        assert_eq!(side, RiseSide::MinusLength);
        let segs = sc.objects[1].solid_boxes();
        assert!(segs.last().unwrap().z_min() > OVERHEAD_BOTTOM_MIN_M);
        assert!(segs.last().unwrap().centre.x > segs[0].centre.x);
    }

    #[test]
    fn things_on_an_upper_slab_stand_on_it_and_a_hanging_lamp_does_not() {
        let bed = object(1, "bed", [0.0, 0.0, 3.2], [2.0, 1.6, 0.6], 0.0);
        let lamp = object(2, "lamp", [5.0, 0.0, 2.0], [0.3, 0.3, 0.4], 0.0);
        let under = object(3, "table", [0.0, 0.0, 0.38], [1.8, 0.9, 0.76], 0.0);
        let sc = scene(
            vec![bed, lamp, under],
            vec![
                slab([0.0, 0.0], [20.0, 20.0], 0.0, 0.0),
                slab([0.0, 0.0], [4.0, 4.0], 2.9, 0.0),
            ],
        );
        let on: Vec<bool> = sc
            .objects
            .iter()
            .map(|o| stands_on_upper_floor(&sc, o))
            .collect();
        assert_eq!(on, vec![true, false, false]);
    }

    #[test]
    fn bad_form_attributes_are_reported_and_solid() {
        let mut o = object(1, "stairs", [0.0, 0.0, 1.0], [3.0, 1.0, 2.0], 0.0);
        o.attributes.insert(FORM_KEY.into(), "stiars".into());
        let mut p = o.clone();
        p.attributes.insert(FORM_KEY.into(), FORM_STAIRS.into());
        p.attributes.insert(RISES_TOWARD_KEY.into(), "up".into());
        let sc = scene(vec![o, p], vec![]);
        let problems = form_problems(&sc);
        assert_eq!(problems.len(), 2, "{problems:?}");
        assert!(problems[0].contains("unknown form `stiars`"));
        assert!(problems[1].contains("rises_toward"));
        assert!(sc.objects.iter().all(|o| o.form() == ObjectForm::Solid));
    }
}
