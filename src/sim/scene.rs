//! The scene: what the simulated world is made of. Objects (things a question can name) and
//! structure (walls, door parts, floor, ceiling) are oriented boxes in the map frame, as in the
//! challenge's `object_list.txt`. Scene files are JSON (`schemas/scene.schema.json`, `docs/scene.md`).
//!
//! Roles follow the platform: a box whose top is under [`FLOOR_TOP_MAX_M`] is floor (the local planner
//! drives over it); one whose bottom is above [`OVERHEAD_BOTTOM_MIN_M`] is no obstacle for the robot
//! (the terrain map never holds points that high). An object carrying the attribute
//! [`MOUNTING_KEY`]` = "wall"` (a light switch, a window, a mirror on a wall face) is no obstacle
//! either: it sits within the wall's own clearance, so the wall already keeps the robot off it.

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
    /// Free attributes such as `material`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub attributes: BTreeMap<String, String>,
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
    /// Whether the local planner must avoid it: not floor, not overhead, not on a wall face.
    pub fn is_obstacle(&self) -> bool {
        !self.is_wall_mounted() && is_obstacle_box(&self.bbox())
    }
}

impl Structure {
    pub fn bbox(&self) -> OrientedBox {
        to_box(self.centre, self.size, self.heading_rad)
    }
    pub fn is_obstacle(&self) -> bool {
        !matches!(self.kind, StructureKind::Floor | StructureKind::Ceiling)
            && is_obstacle_box(&self.bbox())
    }
}

/// The platform's notion of an obstacle box: top at or above 0.15 m and bottom at or below 1.25 m.
pub fn is_obstacle_box(b: &OrientedBox) -> bool {
    b.z_max() >= FLOOR_TOP_MAX_M && b.z_min() <= OVERHEAD_BOTTOM_MIN_M
}

impl Scene {
    /// Footprints of every obstacle, objects and structure.
    pub fn obstacle_boxes(&self) -> Vec<OrientedBox> {
        self.objects
            .iter()
            .filter(|o| o.is_obstacle())
            .map(SceneObject::bbox)
            .chain(
                self.structures
                    .iter()
                    .filter(|s| s.is_obstacle())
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
