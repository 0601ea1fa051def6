//! The render palette: one exact, distinct colour per object, close to its real colour; greys for
//! structure. Decoding a pixel's colour gives back the object id exactly (the sim's palette detector
//! and the tests rely on it).
//!
//! Scheme:
//! - **Structure is grey** (r = g = b): walls [`WALL_GREY`], floor (the implicit plane and Floor
//!   boxes) [`FLOOR_GREY`], ceiling [`CEILING_GREY`], door leaves [`DOOR_GREY`], jambs and lintels
//!   [`DOOR_FRAME_GREY`], other structure [`OTHER_STRUCTURE_GREY`], and no hit (sky) [`SKY`] black.
//! - **Objects are never grey.** Objects are taken in ascending id order; each gets its own
//!   `colour` when that is not grey and not taken yet, else the nearest free non-grey colour: the
//!   candidates `colour + (dr, dg, db)` are tried in growing cubic shells `max(|d|) = 1, 2, ...`,
//!   within a shell by squared distance and then by `(dr, dg, db)`, skipping channels outside
//!   0..=255. So a white object (240, 240, 240) is drawn (239, 240, 240), two objects of one
//!   colour differ by one step, and the order (hence the palette) depends only on the scene.
//!
//! Flat colours with no shading keep every pixel exactly one palette entry.

use std::collections::{BTreeMap, HashMap, HashSet};

use super::raycast::Surface;
use super::scene::{Rgb, Scene, StructureKind};

/// Walls: light grey.
pub const WALL_GREY: Rgb = Rgb(200, 200, 200);
/// The floor, implicit plane or Floor box: mid grey.
pub const FLOOR_GREY: Rgb = Rgb(128, 128, 128);
/// Ceiling: lighter than the walls.
pub const CEILING_GREY: Rgb = Rgb(225, 225, 225);
/// Door leaves.
pub const DOOR_GREY: Rgb = Rgb(160, 160, 160);
/// Door jambs and lintels.
pub const DOOR_FRAME_GREY: Rgb = Rgb(180, 180, 180);
/// Structure of kind Other.
pub const OTHER_STRUCTURE_GREY: Rgb = Rgb(100, 100, 100);
/// A ray that hits nothing.
pub const SKY: Rgb = Rgb(0, 0, 0);

/// The grey drawn for a kind of structure.
pub fn structure_grey(kind: StructureKind) -> Rgb {
    match kind {
        StructureKind::Floor => FLOOR_GREY,
        StructureKind::Ceiling => CEILING_GREY,
        StructureKind::Wall => WALL_GREY,
        StructureKind::Jamb | StructureKind::Lintel => DOOR_FRAME_GREY,
        StructureKind::Door => DOOR_GREY,
        StructureKind::Other => OTHER_STRUCTURE_GREY,
    }
}

fn is_grey(c: Rgb) -> bool {
    c.0 == c.1 && c.1 == c.2
}

/// Colour assignment for one scene.
#[derive(Debug, Clone, Default)]
pub struct Palette {
    by_id: BTreeMap<u32, Rgb>,
    by_colour: HashMap<Rgb, u32>,
    /// The grey of each `scene.structures[i]`.
    structure: Vec<Rgb>,
}

impl Palette {
    pub fn new(scene: &Scene) -> Self {
        let mut ids: Vec<(u32, Rgb)> = scene.objects.iter().map(|o| (o.id, o.colour)).collect();
        ids.sort_by_key(|(id, _)| *id);
        ids.dedup_by_key(|(id, _)| *id);
        let mut used = HashSet::new();
        let mut by_id = BTreeMap::new();
        let mut by_colour = HashMap::new();
        for (id, colour) in ids {
            if let Some(c) = nearest_free(colour, &used) {
                used.insert(c);
                by_id.insert(id, c);
                by_colour.insert(c, id);
            }
        }
        Palette {
            by_id,
            by_colour,
            structure: scene
                .structures
                .iter()
                .map(|s| structure_grey(s.kind))
                .collect(),
        }
    }
    /// The exact colour drawn for object `id`.
    pub fn colour_of(&self, id: u32) -> Option<Rgb> {
        self.by_id.get(&id).copied()
    }
    /// The object drawn in exactly this colour.
    pub fn object_at(&self, rgb: Rgb) -> Option<u32> {
        self.by_colour.get(&rgb).copied()
    }
    /// The colour drawn for a ray's surface; `scene` must be the one the palette was made from
    /// (an object or structure it does not know is drawn as sky).
    pub fn colour_of_surface(&self, scene: &Scene, surface: Surface) -> Rgb {
        match surface {
            Surface::Nothing => SKY,
            Surface::Floor => FLOOR_GREY,
            Surface::Object(i) => scene
                .objects
                .get(i as usize)
                .and_then(|o| self.colour_of(o.id))
                .unwrap_or(SKY),
            Surface::Structure(i) => self.structure.get(i as usize).copied().unwrap_or(SKY),
        }
    }
    /// Number of objects with a colour.
    pub fn len(&self) -> usize {
        self.by_id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }
}

/// The nearest colour to `c` that is neither grey nor in `used` (see the module doc for the order).
fn nearest_free(c: Rgb, used: &HashSet<Rgb>) -> Option<Rgb> {
    let ok = |x: Rgb| !is_grey(x) && !used.contains(&x);
    if ok(c) {
        return Some(c);
    }
    for k in 1i32..=255 {
        let mut shell: Vec<(i32, i32, i32)> = Vec::new();
        for dr in -k..=k {
            for dg in -k..=k {
                for db in -k..=k {
                    if dr.abs().max(dg.abs()).max(db.abs()) == k {
                        shell.push((dr, dg, db));
                    }
                }
            }
        }
        shell.sort_by_key(|&(dr, dg, db)| (dr * dr + dg * dg + db * db, dr, dg, db));
        for (dr, dg, db) in shell {
            let ch = |v: u8, d: i32| u8::try_from(v as i32 + d).ok();
            if let (Some(r), Some(g), Some(b)) = (ch(c.0, dr), ch(c.1, dg), ch(c.2, db)) {
                let x = Rgb(r, g, b);
                if ok(x) {
                    return Some(x);
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::{SceneObject, Structure};

    fn crowded_scene(count: u32) -> Scene {
        // Many objects share a handful of colours, greys among them, to force the search.
        let colours = [
            Rgb(240, 240, 240),
            Rgb(25, 25, 25),
            Rgb(128, 128, 128),
            Rgb(200, 200, 200),
            Rgb(120, 75, 40),
            Rgb(40, 80, 200),
        ];
        let objects = (0..count)
            .map(|i| SceneObject {
                id: 1000 - 3 * i,
                label: "chair".into(),
                centre: [i as f64 * 0.1, 0.0, 0.4],
                size: [0.5, 0.5, 0.8],
                heading_rad: 0.0,
                colour: colours[i as usize % colours.len()],
                colour_name: None,
                attributes: Default::default(),
            })
            .collect();
        let kinds = [
            StructureKind::Wall,
            StructureKind::Floor,
            StructureKind::Ceiling,
            StructureKind::Door,
            StructureKind::Jamb,
            StructureKind::Lintel,
            StructureKind::Other,
        ];
        Scene {
            name: "crowded".into(),
            description: None,
            spawn: Default::default(),
            objects,
            structures: kinds
                .iter()
                .map(|&kind| Structure {
                    kind,
                    centre: [0.0, 0.0, 1.0],
                    size: [1.0, 1.0, 1.0],
                    heading_rad: 0.0,
                    synthesised: false,
                })
                .collect(),
            traversable: None,
        }
    }

    #[test]
    fn decode_is_exact_and_collision_free_on_120_objects() {
        let scene = crowded_scene(120);
        let p = Palette::new(&scene);
        assert_eq!(p.len(), 120);
        let mut seen = HashSet::new();
        for o in &scene.objects {
            let c = p.colour_of(o.id).expect("every object has a colour");
            assert!(!is_grey(c), "object {} drawn grey {c:?}", o.id);
            assert!(seen.insert(c), "colour {c:?} used twice");
            assert_eq!(p.object_at(c), Some(o.id));
            // Close to the real colour: 120 objects over 6 colours need at most a couple of steps.
            let d = |a: u8, b: u8| (a as i32 - b as i32).abs();
            let step = d(c.0, o.colour.0)
                .max(d(c.1, o.colour.1))
                .max(d(c.2, o.colour.2));
            assert!(step <= 2, "object {} moved {step} steps", o.id);
        }
        for s in &scene.structures {
            let g = structure_grey(s.kind);
            assert!(is_grey(g));
            assert_eq!(p.object_at(g), None);
        }
        assert_eq!(p.object_at(SKY), None);
        assert_eq!(p.object_at(FLOOR_GREY), None);
    }

    #[test]
    fn palette_is_deterministic_and_keeps_free_real_colours() {
        let scene = crowded_scene(40);
        let a = Palette::new(&scene);
        let b = Palette::new(&scene);
        for o in &scene.objects {
            assert_eq!(a.colour_of(o.id), b.colour_of(o.id));
        }
        // The lowest id of a non-grey colour keeps that colour exactly.
        let brown_low = scene
            .objects
            .iter()
            .filter(|o| o.colour == Rgb(120, 75, 40))
            .map(|o| o.id)
            .min()
            .expect("a brown object");
        assert_eq!(a.colour_of(brown_low), Some(Rgb(120, 75, 40)));
        // White is grey, so even the first white object moves off the grey axis, by one step.
        let white_low = scene
            .objects
            .iter()
            .filter(|o| o.colour == Rgb(240, 240, 240))
            .map(|o| o.id)
            .min()
            .expect("a white object");
        assert_eq!(a.colour_of(white_low), Some(Rgb(239, 240, 240)));
    }
}
