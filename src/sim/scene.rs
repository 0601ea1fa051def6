//! The scene: what the simulated world is made of. Objects (things a question can name) and
//! structure (walls, door parts, floor, ceiling) are oriented boxes in the map frame, as in the
//! challenge's `object_list.txt`. Scene files are JSON (`schemas/scene.schema.json`, `docs/scene.md`).
//!
//! Roles follow the platform: a box whose top is under [`FLOOR_TOP_MAX_M`] is floor (the local planner
//! drives over it); one whose bottom is above [`OVERHEAD_BOTTOM_MIN_M`] is no obstacle for the robot
//! (the terrain map never holds points that high). An object carrying the attribute
//! [`MOUNTING_KEY`]` = "wall"` (a light switch, a window, a mirror on a wall face) is no obstacle
//! either: it sits within the wall's own clearance, so the wall already keeps the robot off it.
//!
//! **Physical form.** An object's box is what a question names and what the detector and the VLM
//! see as one thing; what the sensors hit and the robot must avoid is its [`SceneObject::solid_boxes`]:
//! the box itself unless the attribute [`FORM_KEY`] says otherwise. Two forms are not solid:
//! - [`FORM_STAIRS`]: a flight of steps rising toward the side [`RISES_TOWARD_KEY`] names. Each step
//!   is a tread slab one rise thick (rise = box height / n, n chosen so a rise is near
//!   [`STAIR_RISE_TARGET_M`] and always above the planner's 0.15 m obstacle height), so the flight is
//!   one connected sawtooth band: the low steps reach the floor and block as steps do, and where a
//!   step's underside is above [`OVERHEAD_BOTTOM_MIN_M`] the space under the high end is free.
//! - [`FORM_STAIR_RAIL`]: a rail (banister, handrail) beside a flight, following its slope: one
//!   segment per tread, [`STAIR_RAIL_HEIGHT_M`] deep, above the line the steps rise along.
//!
//! Every other object is a solid box on purpose: a table, a desk or a chair is solid to the robot
//! (the lidar sees its top or seat inside the planner's band, so the platform's terrain map blocks
//! its whole footprint); railings, fences and balustrades on an upper level are overhead already
//! (their bottom is above 1.25 m). Forms are set by `levels::resolve` on import, or written by hand.

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::geometry::{OrientedBox, Vec2, Vec3};
pub use crate::geometry::{footprint_gap_m, footprints_overlap};

/// Boxes whose top is below this are floor: driven over (obstacleHeightThre 0.15 m).
pub const FLOOR_TOP_MAX_M: f64 = 0.15;
/// Boxes whose bottom is above this are not obstacles (terrain map ceiling ~1.25 m above ground).
pub const OVERHEAD_BOTTOM_MIN_M: f64 = 1.25;

/// Attribute naming how an object is fixed; the value [`MOUNTING_WALL`] marks wall-mounted things.
pub const MOUNTING_KEY: &str = "mounting";
pub const MOUNTING_WALL: &str = "wall";

/// Attribute naming an object's physical form when its box is not one solid block; absent (or
/// [`FORM_SOLID`]) means solid. Values: [`FORM_SOLID`], [`FORM_STAIRS`], [`FORM_STAIR_RAIL`].
pub const FORM_KEY: &str = "form";
pub const FORM_SOLID: &str = "solid";
pub const FORM_STAIRS: &str = "stairs";
pub const FORM_STAIR_RAIL: &str = "stair_rail";
/// Attribute naming the side of the box a rising form climbs toward: `+length`, `-length`, `+width`
/// or `-width` (the box's own axes: length along the heading, width to its left).
pub const RISES_TOWARD_KEY: &str = "rises_toward";

/// Target height of one step (m). Ours: the middle of the usual 0.17-0.19 m riser of house stairs
/// (building codes allow up to about 0.19-0.20 m).
pub const STAIR_RISE_TARGET_M: f64 = 0.18;
/// A flight never has more steps than this (a taller box is a list error; its steps get higher).
pub const MAX_STAIR_STEPS: usize = 64;
/// Height of a stair rail above the line of the step nosings (m). Ours: building codes ask
/// 0.86-0.97 m for a handrail.
pub const STAIR_RAIL_HEIGHT_M: f64 = 0.9;

/// An sRGB colour, 0-255 a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
pub struct Rgb(pub u8, pub u8, pub u8);

/// A thing a question can name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    /// Object id, unique in the scene (the `object_list.txt` id when imported).
    pub id: u32,
    /// Class label, as in `object_list.txt` ("potted plant", "TV cabinet").
    pub label: String,
    /// Box centre (x, y, z) in the map frame, metres; z is the vertical centre.
    pub centre: [f64; 3],
    /// Length (along the heading), width, height, metres.
    pub size: [f64; 3],
    /// Yaw of the length edge, radians.
    #[serde(default)]
    pub heading_rad: f64,
    /// The object's real colour; the renderer draws a shade close to it.
    pub colour: Rgb,
    /// A colour word ("blue", "black") when the scene knows one; else derived from `colour`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colour_name: Option<String>,
    /// Free attributes such as `material`. Two keys have physical meaning: `mounting: wall` (on a
    /// wall face, no obstacle) and `form` (`solid` by default; `stairs` or `stair_rail`, with
    /// `rises_toward`: `+length`, `-length`, `+width` or `-width`; see `docs/scene.md`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub attributes: BTreeMap<String, String>,
}

/// Which side of its box a rising form climbs toward, in the box's own frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RiseSide {
    PlusLength,
    MinusLength,
    PlusWidth,
    MinusWidth,
}

impl RiseSide {
    pub const ALL: [RiseSide; 4] = [
        RiseSide::PlusLength,
        RiseSide::MinusLength,
        RiseSide::PlusWidth,
        RiseSide::MinusWidth,
    ];
    /// The attribute value (`+length`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            RiseSide::PlusLength => "+length",
            RiseSide::MinusLength => "-length",
            RiseSide::PlusWidth => "+width",
            RiseSide::MinusWidth => "-width",
        }
    }
    pub fn parse(s: &str) -> Option<RiseSide> {
        RiseSide::ALL.into_iter().find(|r| r.as_str() == s.trim())
    }
    /// Unit direction of the rise in the box frame.
    pub fn local_dir(self) -> Vec2 {
        match self {
            RiseSide::PlusLength => Vec2::new(1.0, 0.0),
            RiseSide::MinusLength => Vec2::new(-1.0, 0.0),
            RiseSide::PlusWidth => Vec2::new(0.0, 1.0),
            RiseSide::MinusWidth => Vec2::new(0.0, -1.0),
        }
    }
    /// Whether the rise runs along the length axis.
    pub fn along_length(self) -> bool {
        matches!(self, RiseSide::PlusLength | RiseSide::MinusLength)
    }
}

/// An object's physical form (attribute [`FORM_KEY`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectForm {
    Solid,
    Stairs(RiseSide),
    StairRail(RiseSide),
}

/// Why an object's form attributes do not name a form.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FormError {
    #[error("unknown form `{0}` (known: solid, stairs, stair_rail)")]
    UnknownForm(String),
    #[error("form `{form}` needs `rises_toward` (+length, -length, +width or -width), got {got:?}")]
    BadRise { form: String, got: Option<String> },
}

/// Number of steps of a flight `height_m` high: the count whose rise is nearest
/// [`STAIR_RISE_TARGET_M`], fewer when that would make a rise no higher than the planner's
/// [`FLOOR_TOP_MAX_M`], at most [`MAX_STAIR_STEPS`], at least 1.
pub fn stair_step_count(height_m: f64) -> usize {
    if !(height_m.is_finite() && height_m > 0.0) {
        return 1;
    }
    let mut n = ((height_m / STAIR_RISE_TARGET_M).round() as usize).clamp(1, MAX_STAIR_STEPS);
    while n > 1 && height_m / n as f64 <= FLOOR_TOP_MAX_M {
        n -= 1;
    }
    n
}

/// A box of `b` cut along the rise axis: the part between `from` and `to` (fractions 0..1 of the
/// run, 0 at the low end) and between heights `z0` and `z1` (map frame).
fn run_slice(b: &OrientedBox, rise: RiseSide, from: f64, to: f64, z0: f64, z1: f64) -> OrientedBox {
    let run = if rise.along_length() {
        b.size.x
    } else {
        b.size.y
    };
    let d = rise.local_dir();
    // Offset of the slice centre from the box centre, along the rise direction.
    let along = (-0.5 + (from + to) / 2.0) * run;
    let offset = (d * along).rotated(b.yaw_rad);
    let part = (to - from) * run;
    let size = if rise.along_length() {
        Vec3::new(part, b.size.y, z1 - z0)
    } else {
        Vec3::new(b.size.x, part, z1 - z0)
    };
    OrientedBox::new(
        Vec3::new(
            b.centre.x + offset.x,
            b.centre.y + offset.y,
            (z0 + z1) / 2.0,
        ),
        size,
        b.yaw_rad,
    )
}

/// The tread slabs of a flight filling `b` and rising toward `rise`, lowest first: step k covers
/// the k-th of n equal parts of the run and the heights from k to k + 1 rises above the box bottom.
pub fn stair_steps(b: &OrientedBox, rise: RiseSide) -> Vec<OrientedBox> {
    let n = stair_step_count(b.size.z);
    let r = b.size.z / n as f64;
    let z0 = b.z_min();
    (0..n)
        .map(|k| {
            let (f0, f1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            run_slice(b, rise, f0, f1, z0 + k as f64 * r, z0 + (k + 1) as f64 * r)
        })
        .collect()
}

/// The segments of a rail filling `b` beside a flight rising toward `rise`: one per tread,
/// [`STAIR_RAIL_HEIGHT_M`] deep, climbing by one rise per segment so the last one ends at the box
/// top. A box no taller than the rail is solid.
pub fn stair_rail_segments(b: &OrientedBox, rise: RiseSide) -> Vec<OrientedBox> {
    let climb = b.size.z - STAIR_RAIL_HEIGHT_M;
    if climb <= FLOOR_TOP_MAX_M {
        return vec![*b];
    }
    let n = stair_step_count(climb);
    let r = climb / n as f64;
    let z0 = b.z_min();
    (0..n)
        .map(|k| {
            let (f0, f1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            let lo = z0 + (k + 1) as f64 * r;
            run_slice(b, rise, f0, f1, lo, lo + STAIR_RAIL_HEIGHT_M)
        })
        .collect()
}

/// What a structural box is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StructureKind {
    Floor,
    Ceiling,
    Wall,
    /// A side post of a door frame.
    Jamb,
    /// The beam over a door opening.
    Lintel,
    /// A door leaf (closed in its frame, or standing open).
    Door,
    Other,
}

/// Walls, door parts, floor and ceiling: drawn in greys, hit by the lidar, never named by questions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Structure {
    pub kind: StructureKind,
    pub centre: [f64; 3],
    pub size: [f64; 3],
    #[serde(default)]
    pub heading_rad: f64,
    /// True when the importer made this box up (perimeter walls for a list without walls).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub synthesised: bool,
}

/// Where and how the robot starts. The challenge spawns at the origin facing +x.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Spawn {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub yaw_rad: f64,
}

impl Default for Spawn {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            yaw_rad: 0.0,
        }
    }
}

/// A scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name, e.g. "living_room_1".
    pub name: String,
    /// Optional description for people.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    #[serde(default)]
    pub spawn: Spawn,
    pub objects: Vec<SceneObject>,
    #[serde(default)]
    pub structures: Vec<Structure>,
    /// Traversable points (x, y), like the challenge's `traversable_area.ply`. When absent the
    /// simulator computes them from the boxes (`traversable_clearance_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traversable: Option<Vec<[f64; 2]>>,
}

fn to_box(centre: [f64; 3], size: [f64; 3], heading_rad: f64) -> OrientedBox {
    OrientedBox::new(
        Vec3::new(centre[0], centre[1], centre[2]),
        Vec3::new(size[0], size[1], size[2]),
        heading_rad,
    )
}

impl SceneObject {
    pub fn bbox(&self) -> OrientedBox {
        to_box(self.centre, self.size, self.heading_rad)
    }
    /// Whether it hangs on a wall face (attribute `mounting: wall`).
    pub fn is_wall_mounted(&self) -> bool {
        self.attributes.get(MOUNTING_KEY).map(String::as_str) == Some(MOUNTING_WALL)
    }
    /// Its physical form from the attributes [`FORM_KEY`] and [`RISES_TOWARD_KEY`].
    pub fn parse_form(&self) -> Result<ObjectForm, FormError> {
        let Some(form) = self.attributes.get(FORM_KEY) else {
            return Ok(ObjectForm::Solid);
        };
        let rise = || {
            let got = self.attributes.get(RISES_TOWARD_KEY);
            got.and_then(|r| RiseSide::parse(r))
                .ok_or_else(|| FormError::BadRise {
                    form: form.clone(),
                    got: got.cloned(),
                })
        };
        match form.trim() {
            FORM_SOLID => Ok(ObjectForm::Solid),
            FORM_STAIRS => rise().map(ObjectForm::Stairs),
            FORM_STAIR_RAIL => rise().map(ObjectForm::StairRail),
            other => Err(FormError::UnknownForm(other.to_string())),
        }
    }
    /// Its physical form; attributes that name none give a solid box (`levels::form_problems`
    /// reports them).
    pub fn form(&self) -> ObjectForm {
        self.parse_form().unwrap_or(ObjectForm::Solid)
    }
    /// The boxes the sensors hit and the robot must avoid: the box itself, or the steps of a flight
    /// or the segments of a stair rail (module doc). Every part lies inside [`Self::bbox`].
    pub fn solid_boxes(&self) -> Vec<OrientedBox> {
        let b = self.bbox();
        match self.form() {
            ObjectForm::Solid => vec![b],
            ObjectForm::Stairs(rise) => stair_steps(&b, rise),
            ObjectForm::StairRail(rise) => stair_rail_segments(&b, rise),
        }
    }
    /// The solid parts the local planner must avoid: not floor, not overhead; none for a thing on
    /// a wall face.
    pub fn obstacle_parts(&self) -> Vec<OrientedBox> {
        self.obstacle_parts_above(0.0)
    }
    /// [`Self::obstacle_parts`] for a robot standing on a floor whose top is `ground_z_m`.
    pub fn obstacle_parts_above(&self, ground_z_m: f64) -> Vec<OrientedBox> {
        if self.is_wall_mounted() {
            return Vec::new();
        }
        let mut parts = self.solid_boxes();
        parts.retain(|b| is_obstacle_box_above(b, ground_z_m));
        parts
    }
    /// Whether the local planner must avoid some part of it: not floor, not overhead, not on a
    /// wall face.
    pub fn is_obstacle(&self) -> bool {
        !self.obstacle_parts().is_empty()
    }
}

impl Structure {
    pub fn bbox(&self) -> OrientedBox {
        to_box(self.centre, self.size, self.heading_rad)
    }
    pub fn is_obstacle(&self) -> bool {
        self.is_obstacle_above(0.0)
    }
    /// [`Self::is_obstacle`] for a robot standing on a floor whose top is `ground_z_m`.
    pub fn is_obstacle_above(&self, ground_z_m: f64) -> bool {
        !matches!(self.kind, StructureKind::Floor | StructureKind::Ceiling)
            && is_obstacle_box_above(&self.bbox(), ground_z_m)
    }
    /// A floor slab of an upper level: a Floor whose bottom is above [`OVERHEAD_BOTTOM_MIN_M`], so
    /// it is overhead to the robot on the ground floor and adds no ground-floor area.
    pub fn is_upper_floor(&self) -> bool {
        self.kind == StructureKind::Floor && self.bbox().z_min() > OVERHEAD_BOTTOM_MIN_M
    }
}

/// The platform's notion of an obstacle box: top at or above 0.15 m and bottom at or below 1.25 m.
pub fn is_obstacle_box(b: &OrientedBox) -> bool {
    is_obstacle_box_above(b, 0.0)
}

/// [`is_obstacle_box`] with heights measured from a floor top at `ground_z_m` (an upper level).
pub fn is_obstacle_box_above(b: &OrientedBox, ground_z_m: f64) -> bool {
    b.z_max() - ground_z_m >= FLOOR_TOP_MAX_M && b.z_min() - ground_z_m <= OVERHEAD_BOTTOM_MIN_M
}

impl Scene {
    /// Every obstacle box for the robot on the ground floor: the objects' solid parts that are
    /// obstacles ([`SceneObject::obstacle_parts`]) and the obstacle structures.
    pub fn obstacle_boxes(&self) -> Vec<OrientedBox> {
        self.obstacle_boxes_above(0.0)
    }
    /// [`Self::obstacle_boxes`] for a floor whose top is `ground_z_m` (an upper level's slab).
    pub fn obstacle_boxes_above(&self, ground_z_m: f64) -> Vec<OrientedBox> {
        self.objects
            .iter()
            .flat_map(|o| o.obstacle_parts_above(ground_z_m))
            .chain(
                self.structures
                    .iter()
                    .filter(|s| s.is_obstacle_above(ground_z_m))
                    .map(Structure::bbox),
            )
            .collect()
    }
    pub fn object(&self, id: u32) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.id == id)
    }
    /// Structures of one kind.
    pub fn structures_of(&self, kind: StructureKind) -> impl Iterator<Item = &Structure> {
        self.structures.iter().filter(move |s| s.kind == kind)
    }
    /// Horizontal distance from a point to the nearest obstacle footprint (infinite when none).
    pub fn obstacle_clearance_m(&self, p: Vec2) -> f64 {
        self.obstacle_boxes()
            .iter()
            .map(|b| b.distance_xy(p))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: f64, y: f64, l: f64, w: f64, yaw: f64) -> OrientedBox {
        OrientedBox::new(Vec3::new(x, y, 0.5), Vec3::new(l, w, 1.0), yaw)
    }

    #[test]
    fn gap_between_footprints() {
        assert!(
            (footprint_gap_m(&b(0.0, 0.0, 1.0, 1.0, 0.0), &b(1.5, 0.0, 1.0, 1.0, 0.0)) - 0.5).abs()
                < 1e-9
        );
        assert_eq!(
            footprint_gap_m(&b(0.0, 0.0, 1.0, 1.0, 0.0), &b(0.9, 0.0, 1.0, 1.0, 0.7)),
            0.0
        );
        // A diamond whose corner points at a square's edge.
        let d = footprint_gap_m(
            &b(0.0, 0.0, 1.0, 1.0, 0.0),
            &b(
                1.5,
                0.0,
                2f64.sqrt() / 2.0,
                2f64.sqrt() / 2.0,
                std::f64::consts::FRAC_PI_4,
            ),
        );
        assert!((d - 0.5).abs() < 1e-9, "{d}");
        assert!(!footprints_overlap(
            &b(0.0, 0.0, 1.0, 1.0, 0.0),
            &b(1.2, 1.2, 1.0, 0.2, 0.785)
        ));
    }
}
