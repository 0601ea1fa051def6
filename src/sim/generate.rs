//! Procedural scenes like the challenge's Unity scenes: rooms with walls, floor and ceiling (2.7 m),
//! doorways of at least 0.9 m between rooms (jambs, lintel, an open door leaf), furniture against the
//! walls, chairs around tables, small objects on surfaces (cups, books, remotes on tables; pillows on
//! sofas and beds), repeated classes told apart by colour, things on walls above the robot, and one
//! 0.5 m gap between two obstacles (named in the scene's `description`).
//!
//! Deterministic: [`generate`] draws every choice from one `ChaCha8Rng` seeded with the seed, so the
//! same kind and seed give byte-identical JSON. The robot spawns at the origin facing +x, as in the
//! challenge, with at least [`SPAWN_CLEAR_M`] of free floor around it.
//!
//! ```
//! use embodied_nav_mcp::sim::generate::{SceneKind, generate};
//! let a = generate(SceneKind::LivingRoom, 7);
//! assert_eq!(a, generate(SceneKind::LivingRoom, 7));
//! assert!(a.objects.len() >= 15);
//! ```

use std::collections::BTreeMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::colours::{colour_of_word, nearest_colour_word};
use super::scene::{
    MOUNTING_KEY, MOUNTING_WALL, Rgb, Scene, SceneObject, Spawn, Structure, StructureKind,
    footprints_overlap, is_obstacle_box,
};
use super::scene_io::save_scene;
use crate::geometry::{OrientedBox, Vec2, Vec3};

/// Wall height (floor to ceiling underside), metres: the challenge's rooms are about 2.7 m.
pub const WALL_HEIGHT_M: f64 = 2.7;
/// Exterior and interior wall thickness, metres (0.15 and 0.12 in the sample flat).
pub const EXTERIOR_WALL_M: f64 = 0.15;
pub const INTERIOR_WALL_M: f64 = 0.12;
/// Clear doorway width range, metres (at least 0.9 m between rooms).
pub const DOORWAY_MIN_M: f64 = 0.9;
pub const DOORWAY_MAX_M: f64 = 1.0;
/// Door leaf and frame: leaf height, frame height, jamb thickness along the wall.
pub const DOOR_HEIGHT_M: f64 = 2.1;
pub const FRAME_HEIGHT_M: f64 = 2.2;
pub const JAMB_M: f64 = 0.05;
/// Furniture keeps out of this depth on each side of a doorway (so doorways stay passable).
pub const DOORWAY_APPROACH_M: f64 = 1.0;
/// Free floor around the spawn (no obstacle within this horizontal distance of the origin).
pub const SPAWN_CLEAR_M: f64 = 0.8;
/// The narrow gap every scene holds between two obstacles, metres (too narrow for the platform's
/// 0.34 m path-clearance radius, so a test of stalling has one).
pub const NARROW_GAP_M: f64 = 0.5;
/// Scenes stop adding objects at this count (the fixtures' limit is 120).
pub const MAX_OBJECTS: usize = 118;
/// Clearance kept between free-standing pieces of furniture.
const FURNITURE_MARGIN_M: f64 = 0.08;
/// Gap between furniture and the wall it stands against.
const WALL_GAP_M: f64 = 0.03;

/// Which kind of scene to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum SceneKind {
    Apartment,
    LivingRoom,
    Studio,
    Office,
    HotelRoom,
}

impl SceneKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SceneKind::Apartment => "apartment",
            SceneKind::LivingRoom => "living_room",
            SceneKind::Studio => "studio",
            SceneKind::Office => "office",
            SceneKind::HotelRoom => "hotel_room",
        }
    }
}

/// Arguments of `sim generate`.
#[derive(clap::Args, Debug)]
pub struct GenerateArgs {
    /// Seed of the layout and every choice in it.
    #[arg(long)]
    pub seed: u64,
    /// What to make.
    #[arg(long, value_enum)]
    pub kind: SceneKind,
    /// Where to write the scene JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// Scene name (defaults to `<kind>_<seed>`).
    #[arg(long)]
    pub name: Option<String>,
}

pub fn run(args: &GenerateArgs) -> anyhow::Result<()> {
    let mut scene = generate(args.kind, args.seed);
    if let Some(n) = &args.name {
        scene.name = n.clone();
    }
    save_scene(&args.out, &scene)?;
    tracing::info!(
        objects = scene.objects.len(),
        structures = scene.structures.len(),
        out = %args.out.display(),
        "generated scene"
    );
    Ok(())
}

/// What a room is for: decides its furniture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RoomKind {
    Living,
    Kitchen,
    Bedroom,
    Bathroom,
    Entry,
    Corridor,
    OpenOffice,
    Meeting,
    BreakRoom,
    StudioMain,
    Study,
    Laundry,
    HotelBedroom,
}

impl RoomKind {
    fn name(self) -> &'static str {
        match self {
            RoomKind::Living => "living room",
            RoomKind::Kitchen => "kitchen",
            RoomKind::Bedroom => "bedroom",
            RoomKind::Bathroom => "bathroom",
            RoomKind::Entry => "entry",
            RoomKind::Corridor => "corridor",
            RoomKind::OpenOffice => "open office",
            RoomKind::Meeting => "meeting room",
            RoomKind::BreakRoom => "break room",
            RoomKind::StudioMain => "studio room",
            RoomKind::Study => "study",
            RoomKind::Laundry => "laundry room",
            RoomKind::HotelBedroom => "hotel bedroom",
        }
    }
}

/// An axis-aligned rectangle, metres (x0 < x1, y0 < y1).
#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Rect {
    fn shrunk(&self, m: f64) -> Rect {
        Rect {
            x0: self.x0 + m,
            y0: self.y0 + m,
            x1: self.x1 - m,
            y1: self.y1 - m,
        }
    }
}

#[derive(Debug, Clone)]
struct Room {
    kind: RoomKind,
    /// Wall centre lines.
    rect: Rect,
}

/// One of a room's four inner walls, walked counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    South,
    East,
    North,
    West,
}

const SIDES: [Side; 4] = [Side::South, Side::East, Side::North, Side::West];

/// A side's frame: start corner, direction along it, the inward normal, its length, the heading
/// of a box standing against it (its length edge along the wall).
struct SideFrame {
    start: Vec2,
    along: Vec2,
    inward: Vec2,
    len: f64,
    heading: f64,
}

fn side_frame(r: &Rect, side: Side) -> SideFrame {
    let (start, along, len, heading) = match side {
        Side::South => (Vec2::new(r.x0, r.y0), Vec2::new(1.0, 0.0), r.x1 - r.x0, 0.0),
        Side::East => (
            Vec2::new(r.x1, r.y0),
            Vec2::new(0.0, 1.0),
            r.y1 - r.y0,
            FRAC_PI_2,
        ),
        Side::North => (Vec2::new(r.x1, r.y1), Vec2::new(-1.0, 0.0), r.x1 - r.x0, PI),
        Side::West => (
            Vec2::new(r.x0, r.y1),
            Vec2::new(0.0, -1.0),
            r.y1 - r.y0,
            -FRAC_PI_2,
        ),
    };
    SideFrame {
        start,
        along,
        inward: along.perp(),
        len,
        heading,
    }
}

/// A placed piece: its box, and the wall it stands against if any.
#[derive(Debug, Clone, Copy)]
struct Placed {
    bbox: OrientedBox,
    side: Option<Side>,
}

fn obox(c: Vec2, z_min: f64, size: [f64; 3], heading: f64) -> OrientedBox {
    OrientedBox::new(
        Vec3::new(c.x, c.y, z_min + size[2] / 2.0),
        Vec3::new(size[0], size[1], size[2]),
        heading,
    )
}

fn round_mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The scene under construction.
struct Builder {
    rng: ChaCha8Rng,
    objects: Vec<SceneObject>,
    structures: Vec<Structure>,
    next_id: u32,
    /// Footprints furniture may not overlap: walls, door parts, doorway approaches, the spawn.
    keep_out: Vec<OrientedBox>,
    /// Footprints of floor-standing furniture (obstacles), kept apart by [`FURNITURE_MARGIN_M`].
    furniture: Vec<OrientedBox>,
    /// Footprints of small things already resting on surfaces.
    on_top: Vec<OrientedBox>,
    /// Things hung on walls (paintings, windows), kept apart.
    wall_decor: Vec<OrientedBox>,
    notes: Vec<String>,
}

impl Builder {
    fn new(seed: u64) -> Self {
        let mut b = Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            objects: Vec::new(),
            structures: Vec::new(),
            next_id: 0,
            keep_out: Vec::new(),
            furniture: Vec::new(),
            on_top: Vec::new(),
            wall_decor: Vec::new(),
            notes: Vec::new(),
        };
        // Free floor around the spawn, with a margin for the furniture's own clearance.
        let d = 2.0 * (SPAWN_CLEAR_M + 0.1);
        b.keep_out
            .push(obox(Vec2::new(0.0, 0.0), 0.0, [d, d, 2.0], 0.0));
        b
    }

    fn full(&self) -> bool {
        self.objects.len() >= MAX_OBJECTS
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        if hi <= lo {
            lo
        } else {
            self.rng.random_range(lo..hi)
        }
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.rng.random_range(0..items.len())]
    }

    /// A colour near one of `words`' reference colours, with its colour word.
    fn colour(&mut self, words: &[&str]) -> (Rgb, String) {
        let word = *self.pick(words);
        let base = colour_of_word(word).unwrap_or(Rgb(128, 128, 128));
        let mut j = |c: u8| (c as i32 + self.rng.random_range(-12..=12)).clamp(0, 255) as u8;
        let rgb = Rgb(j(base.0), j(base.1), j(base.2));
        // Keep the jitter only when it still reads as the intended word.
        if nearest_colour_word(rgb) == nearest_colour_word(base) {
            (rgb, nearest_colour_word(rgb).to_string())
        } else {
            (base, nearest_colour_word(base).to_string())
        }
    }

    /// Add an object; `None` once the scene is full.
    fn add(
        &mut self,
        label: &str,
        b: &OrientedBox,
        words: &[&str],
        material: Option<&str>,
    ) -> Option<u32> {
        if self.full() {
            return None;
        }
        let (colour, name) = self.colour(words);
        let id = self.next_id;
        self.next_id += 1;
        let mut attributes = BTreeMap::new();
        if let Some(m) = material {
            attributes.insert("material".to_string(), m.to_string());
        }
        self.objects.push(SceneObject {
            id,
            label: label.to_string(),
            centre: [
                round_mm(b.centre.x),
                round_mm(b.centre.y),
                round_mm(b.centre.z),
            ],
            size: [round_mm(b.size.x), round_mm(b.size.y), round_mm(b.size.z)],
            heading_rad: (b.yaw_rad * 1e4).round() / 1e4,
            colour,
            colour_name: Some(name),
            attributes,
        });
        Some(id)
    }

    fn structure(&mut self, kind: StructureKind, b: &OrientedBox) {
        self.structures.push(Structure {
            kind,
            centre: [
                round_mm(b.centre.x),
                round_mm(b.centre.y),
                round_mm(b.centre.z),
            ],
            size: [round_mm(b.size.x), round_mm(b.size.y), round_mm(b.size.z)],
            heading_rad: (b.yaw_rad * 1e4).round() / 1e4,
            synthesised: false,
        });
    }

    /// Whether a floor-standing box fits: off walls, doorways and the spawn, and clear of furniture.
    fn fits(&self, b: &OrientedBox, margin: f64) -> bool {
        self.fits_beside(b, margin, None)
    }

    /// [`Self::fits`], except that it may touch `anchor` (chairs tucked under their desk, a stove
    /// flush with its counter).
    fn fits_beside(&self, b: &OrientedBox, margin: f64, anchor: Option<&OrientedBox>) -> bool {
        let grown = b.grown_xy(margin);
        !self.keep_out.iter().any(|k| footprints_overlap(b, k))
            && !self
                .furniture
                .iter()
                .filter(|f| Some(*f) != anchor)
                .any(|f| footprints_overlap(&grown, f))
    }

    /// Add floor-standing furniture if it fits.
    fn add_furniture(
        &mut self,
        label: &str,
        b: OrientedBox,
        words: &[&str],
        material: Option<&str>,
    ) -> Option<Placed> {
        self.add_furniture_by(None, label, b, words, material)
    }

    /// Add floor-standing furniture that may touch `anchor`, if it fits.
    fn add_furniture_by(
        &mut self,
        anchor: Option<&OrientedBox>,
        label: &str,
        b: OrientedBox,
        words: &[&str],
        material: Option<&str>,
    ) -> Option<Placed> {
        if !self.fits_beside(&b, FURNITURE_MARGIN_M, anchor) {
            return None;
        }
        self.add(label, &b, words, material)?;
        if is_obstacle_box(&b) {
            self.furniture.push(b);
        }
        Some(Placed {
            bbox: b,
            side: None,
        })
    }

    /// Stand a box against a wall of `room` (its length along the wall, its depth into the room),
    /// trying random sides from `sides` and positions along them.
    #[allow(clippy::too_many_arguments)]
    fn against_wall(
        &mut self,
        room: &Room,
        sides: &[Side],
        label: &str,
        size: [f64; 3],
        z_min: f64,
        words: &[&str],
        material: Option<&str>,
    ) -> Option<Placed> {
        let inner = room.rect.shrunk(EXTERIOR_WALL_M / 2.0);
        for _ in 0..40 {
            let side = *self.pick(sides);
            let f = side_frame(&inner, side);
            if f.len < size[0] + 0.1 {
                continue;
            }
            let t = self.range(size[0] / 2.0 + 0.05, f.len - size[0] / 2.0 - 0.05);
            let c = f.start + f.along * t + f.inward * (size[1] / 2.0 + WALL_GAP_M);
            let b = obox(c, z_min, size, f.heading);
            if let Some(mut p) = self.add_furniture(label, b, words, material) {
                p.side = Some(side);
                return Some(p);
            }
        }
        None
    }

    /// A box in front of `anchor` (on the room side of a wall-standing piece), `gap_m` away.
    #[allow(clippy::too_many_arguments)]
    fn in_front(
        &mut self,
        anchor: &Placed,
        room: &Room,
        label: &str,
        size: [f64; 3],
        gap_m: f64,
        words: &[&str],
        material: Option<&str>,
    ) -> Option<Placed> {
        let side = anchor.side?;
        let inward = side_frame(&room.rect, side).inward;
        let c =
            anchor.bbox.centre.xy() + inward * (anchor.bbox.size.y / 2.0 + gap_m + size[1] / 2.0);
        self.add_furniture_by(
            Some(&anchor.bbox),
            label,
            obox(c, 0.0, size, anchor.bbox.yaw_rad),
            words,
            material,
        )
    }

    /// Next to `anchor` along its wall (`dir` +1 or -1 along the length edge), `gap_m` away.
    #[allow(clippy::too_many_arguments)]
    fn beside(
        &mut self,
        anchor: &Placed,
        dir: f64,
        label: &str,
        size: [f64; 3],
        gap_m: f64,
        words: &[&str],
        material: Option<&str>,
    ) -> Option<Placed> {
        let a = anchor.bbox;
        let u = a.axis_x();
        let v = u.perp();
        // Keep the back against the same wall: shift by the depth difference.
        let back = a.centre.xy() - v * (a.size.y / 2.0);
        let c = back + u * (dir * (a.size.x / 2.0 + gap_m + size[0] / 2.0)) + v * (size[1] / 2.0);
        let mut p = self.add_furniture_by(
            Some(&a),
            label,
            obox(c, 0.0, size, a.yaw_rad),
            words,
            material,
        )?;
        p.side = anchor.side;
        Some(p)
    }

    /// A small thing resting on the top of `surface`, clear of other small things.
    fn on(
        &mut self,
        surface: &OrientedBox,
        label: &str,
        size: [f64; 3],
        words: &[&str],
    ) -> Option<u32> {
        for _ in 0..20 {
            let r = 0.5 * size[0].hypot(size[1]);
            let hx = (surface.size.x / 2.0 - r - 0.02).max(0.0);
            let hy = (surface.size.y / 2.0 - r - 0.02).max(0.0);
            let local = Vec2::new(self.range(-hx, hx), self.range(-hy, hy));
            let c = surface.centre.xy() + local.rotated(surface.yaw_rad);
            let yaw = surface.yaw_rad + self.range(-0.6, 0.6);
            let b = obox(c, surface.z_max(), size, yaw);
            if self
                .on_top
                .iter()
                .any(|o| footprints_overlap(&b.grown_xy(0.02), o))
            {
                continue;
            }
            let id = self.add(label, &b, words, None)?;
            self.on_top.push(b);
            return Some(id);
        }
        None
    }

    /// Pillows along the back of a sofa or the head of a bed (`back` = -1 along the box's width
    /// axis for a wall-standing piece).
    fn pillows(
        &mut self,
        seat: &OrientedBox,
        count: usize,
        size: [f64; 3],
        seat_top_m: f64,
        back_offset_m: f64,
        words: &[&str],
    ) {
        let u = seat.axis_x();
        let v = u.perp();
        let usable = seat.size.x - 0.3;
        let first = self.rng.random_range(0..words.len());
        for k in 0..count {
            let t = if count == 1 {
                0.0
            } else {
                -usable / 2.0 + usable * k as f64 / (count - 1) as f64
            };
            let t = t.clamp(
                -(seat.size.x - size[0]) / 2.0,
                (seat.size.x - size[0]) / 2.0,
            );
            let c = seat.centre.xy() + u * t - v * back_offset_m;
            let yaw = seat.yaw_rad + self.range(-0.2, 0.2);
            let b = obox(c, seat_top_m, size, yaw);
            // Neighbouring pillows differ in colour, as a question may tell them apart.
            let word = words[(first + k) % words.len()];
            if self.add("pillow", &b, &[word], Some("fabric")).is_none() {
                return;
            }
        }
    }

    /// Chairs around a table (the table box already placed, not yet in `furniture`): along both
    /// long sides and at the ends when there is room, tucked a little under the edge as in real lists.
    fn chairs_around(
        &mut self,
        table: &OrientedBox,
        label: &str,
        size: [f64; 3],
        per_side: usize,
        ends: bool,
        colour_sets: &[&[&str]],
    ) -> usize {
        let u = table.axis_x();
        let v = u.perp();
        let mut seats = Vec::new();
        for s in [-1.0, 1.0] {
            for k in 0..per_side {
                let t = (k as f64 + 0.5) / per_side as f64 - 0.5;
                let c = table.centre.xy()
                    + u * (t * table.size.x)
                    + v * (s * (table.size.y / 2.0 + size[1] / 2.0 - 0.12));
                seats.push((c, table.yaw_rad + if s > 0.0 { PI } else { 0.0 }));
            }
        }
        if ends {
            for s in [-1.0, 1.0] {
                let c = table.centre.xy() + u * (s * (table.size.x / 2.0 + size[1] / 2.0 - 0.12));
                seats.push((c, table.yaw_rad + s * FRAC_PI_2));
            }
        }
        let mut placed = 0;
        for (k, (c, yaw)) in seats.into_iter().enumerate() {
            let b = obox(c, 0.0, size, yaw + self.range(-0.1, 0.1));
            let words = colour_sets[k % colour_sets.len()];
            if self.add_furniture(label, b, words, Some("wood")).is_some() {
                placed += 1;
            }
        }
        placed
    }

    /// Something hung on a wall of `room` (bottom at `z_min`), kept off doorways and other decor
    /// and not behind tall furniture.
    fn on_wall(
        &mut self,
        room: &Room,
        sides: &[Side],
        label: &str,
        size: [f64; 3],
        z_min: f64,
        words: &[&str],
    ) -> Option<u32> {
        let inner = room.rect.shrunk(EXTERIOR_WALL_M / 2.0);
        for _ in 0..30 {
            let side = *self.pick(sides);
            let f = side_frame(&inner, side);
            if f.len < size[0] + 0.4 {
                continue;
            }
            let t = self.range(size[0] / 2.0 + 0.2, f.len - size[0] / 2.0 - 0.2);
            let c = f.start + f.along * t + f.inward * (size[1] / 2.0 + 0.005);
            let b = obox(c, z_min, size, f.heading);
            let probe = b.grown_xy(0.1);
            let blocked = self
                .keep_out
                .iter()
                .skip(1)
                .any(|k| footprints_overlap(&probe, k))
                || self
                    .wall_decor
                    .iter()
                    .any(|d| footprints_overlap(&probe, d))
                || self
                    .furniture
                    .iter()
                    .any(|o| o.z_max() > z_min && footprints_overlap(&probe, o));
            if blocked {
                continue;
            }
            let id = self.add(label, &b, words, None)?;
            self.mark_wall_mounted(id);
            self.wall_decor.push(b);
            return Some(id);
        }
        None
    }

    /// Hung on a wall face: no obstacle (the wall keeps the robot off it).
    fn mark_wall_mounted(&mut self, id: u32) {
        if let Some(o) = self.objects.iter_mut().find(|o| o.id == id) {
            o.attributes
                .insert(MOUNTING_KEY.to_string(), MOUNTING_WALL.to_string());
        }
    }

    /// A window set into an exterior wall (within its thickness).
    fn window(&mut self, room: &Room, side: Side, width_m: f64) {
        let f = side_frame(&room.rect, side);
        for _ in 0..10 {
            let t = self.range(width_m / 2.0 + 0.3, f.len - width_m / 2.0 - 0.3);
            let b = obox(f.start + f.along * t, 0.9, [width_m, 0.1, 1.2], f.heading);
            let probe = b.grown_xy(0.3);
            if self
                .keep_out
                .iter()
                .skip(1)
                .any(|k| footprints_overlap(&probe, k))
                || self
                    .wall_decor
                    .iter()
                    .any(|d| footprints_overlap(&probe, d))
            {
                continue;
            }
            if self
                .add("window", &b, &["white", "grey"], Some("glass"))
                .is_some()
            {
                self.wall_decor.push(b);
            }
            return;
        }
    }

    /// Two obstacles standing free with exactly [`NARROW_GAP_M`] between them, clear all round.
    fn gap_pair(&mut self, room: &Room, label: &str, size: [f64; 3], words: &[&str]) -> bool {
        let inner = room.rect.shrunk(EXTERIOR_WALL_M / 2.0 + 0.9);
        for _ in 0..80 {
            let yaw = if self.rng.random_bool(0.5) {
                0.0
            } else {
                FRAC_PI_2
            };
            let c = Vec2::new(
                self.range(inner.x0, inner.x1),
                self.range(inner.y0, inner.y1),
            );
            let u = Vec2::new(yaw.cos(), yaw.sin());
            let off = size[0] / 2.0 + NARROW_GAP_M / 2.0;
            let (a, b) = (
                obox(c - u * off, 0.0, size, yaw),
                obox(c + u * off, 0.0, size, yaw),
            );
            let whole = obox(
                c,
                0.0,
                [2.0 * size[0] + NARROW_GAP_M, size[1], size[2]],
                yaw,
            );
            if !self.fits(&whole, 0.6) {
                continue;
            }
            // Two colours, so "the blue armchair" names one of them.
            let first = self.rng.random_range(0..words.len());
            let (wa, wb) = (words[first], words[(first + 1) % words.len()]);
            let (Some(ia), Some(ib)) = (
                self.add(label, &a, &[wa], Some("fabric")),
                self.add(label, &b, &[wb], Some("fabric")),
            ) else {
                return false;
            };
            self.furniture.push(a);
            self.furniture.push(b);
            self.notes.push(format!(
                "{NARROW_GAP_M} m gap between the {label}s {ia} and {ib} in the {} around ({:.2}, {:.2})",
                room.kind.name(),
                c.x,
                c.y
            ));
            return true;
        }
        false
    }
}

/// Rooms, the pairs of rooms joined by doorways, and the room and side of a closed front door.
type Layout = (Vec<Room>, Vec<(usize, usize)>, Option<(usize, Side)>);

/// Rooms of each kind of scene and the pairs joined by doorways; the last entry, if any, is a
/// closed front door on an exterior side of a room. Split lines are jittered by the seed.
fn layout(kind: SceneKind, b: &mut Builder) -> Layout {
    let mut j = |s: f64| round_mm(b.range(-s, s));
    let r = |x0: f64, y0: f64, x1: f64, y1: f64| Rect { x0, y0, x1, y1 };
    use RoomKind as K;
    match kind {
        SceneKind::LivingRoom => {
            let (w, s, e, n) = (-1.6 + j(0.2), -3.0 + j(0.3), 9.0 + j(0.5), 3.0 + j(0.3));
            let x = 5.3 + j(0.4);
            (
                vec![
                    Room {
                        kind: K::Living,
                        rect: r(w, s, x, n),
                    },
                    Room {
                        kind: K::Kitchen,
                        rect: r(x, s, e, n),
                    },
                ],
                vec![(0, 1)],
                None,
            )
        }
        SceneKind::Studio => {
            let (w, s, e, n) = (-1.6 + j(0.2), -2.7 + j(0.2), 8.6 + j(0.3), 2.7 + j(0.2));
            let (x, y) = (6.0 + j(0.3), 0.4 + j(0.3));
            (
                vec![
                    Room {
                        kind: K::StudioMain,
                        rect: r(w, s, x, n),
                    },
                    Room {
                        kind: K::Bathroom,
                        rect: r(x, y, e, n),
                    },
                    Room {
                        kind: K::Entry,
                        rect: r(x, s, e, y),
                    },
                ],
                vec![(0, 1), (0, 2)],
                Some((2, Side::East)),
            )
        }
        SceneKind::Office => {
            let (w, s, e, n) = (-1.8 + j(0.2), -3.2 + j(0.2), 12.0 + j(0.4), 3.6 + j(0.2));
            let (x, y) = (8.0 + j(0.4), 0.9 + j(0.3));
            (
                vec![
                    Room {
                        kind: K::OpenOffice,
                        rect: r(w, s, x, n),
                    },
                    Room {
                        kind: K::Meeting,
                        rect: r(x, s, e, y),
                    },
                    Room {
                        kind: K::BreakRoom,
                        rect: r(x, y, e, n),
                    },
                ],
                vec![(0, 1), (0, 2)],
                Some((0, Side::West)),
            )
        }
        SceneKind::HotelRoom => {
            let (w, s, e, n) = (-1.6 + j(0.2), -2.4 + j(0.2), 7.4 + j(0.3), 2.4 + j(0.2));
            let (x, y) = (4.6 + j(0.3), 0.2 + j(0.2));
            (
                vec![
                    Room {
                        kind: K::HotelBedroom,
                        rect: r(w, s, x, n),
                    },
                    Room {
                        kind: K::Entry,
                        rect: r(x, s, e, y),
                    },
                    Room {
                        kind: K::Bathroom,
                        rect: r(x, y, e, n),
                    },
                ],
                vec![(0, 1), (1, 2)],
                Some((1, Side::East)),
            )
        }
        SceneKind::Apartment => {
            let (w, s, e, n) = (-2.0 + j(0.2), -3.8 + j(0.2), 12.0 + j(0.3), 7.6 + j(0.2));
            let (c0, c1) = (2.0 + j(0.2), 3.4 + j(0.2));
            let (xa, xb, yb) = (5.4 + j(0.3), 9.0 + j(0.3), -0.8 + j(0.3));
            let (xc, xd) = (4.0 + j(0.3), 8.4 + j(0.3));
            (
                vec![
                    Room {
                        kind: K::Corridor,
                        rect: r(w, c0, e, c1),
                    },
                    Room {
                        kind: K::Living,
                        rect: r(w, s, xa, c0),
                    },
                    Room {
                        kind: K::Kitchen,
                        rect: r(xa, s, xb, c0),
                    },
                    Room {
                        kind: K::Bathroom,
                        rect: r(xb, yb, e, c0),
                    },
                    Room {
                        kind: K::Laundry,
                        rect: r(xb, s, e, yb),
                    },
                    Room {
                        kind: K::Bedroom,
                        rect: r(w, c1, xc, n),
                    },
                    Room {
                        kind: K::Bedroom,
                        rect: r(xc, c1, xd, n),
                    },
                    Room {
                        kind: K::Study,
                        rect: r(xd, c1, e, n),
                    },
                ],
                vec![
                    (0, 1),
                    (0, 2),
                    (0, 3),
                    (0, 5),
                    (0, 6),
                    (0, 7),
                    (1, 2),
                    (2, 4),
                ],
                Some((0, Side::West)),
            )
        }
    }
}

/// A wall line: vertical (at x = coord, spanning y) or horizontal (at y = coord, spanning x).
type LineKey = (bool, i64);

fn key(vertical: bool, coord: f64) -> LineKey {
    (vertical, (coord * 1000.0).round() as i64)
}

/// Build walls with doorways from the rooms, plus floor and ceiling.
fn build_shell(
    b: &mut Builder,
    rooms: &[Room],
    doors: &[(usize, usize)],
    front: Option<(usize, Side)>,
) {
    let bx0 = rooms
        .iter()
        .map(|r| r.rect.x0)
        .fold(f64::INFINITY, f64::min);
    let by0 = rooms
        .iter()
        .map(|r| r.rect.y0)
        .fold(f64::INFINITY, f64::min);
    let bx1 = rooms
        .iter()
        .map(|r| r.rect.x1)
        .fold(f64::NEG_INFINITY, f64::max);
    let by1 = rooms
        .iter()
        .map(|r| r.rect.y1)
        .fold(f64::NEG_INFINITY, f64::max);
    let (cx, cy) = ((bx0 + bx1) / 2.0, (by0 + by1) / 2.0);
    let (lx, ly) = (bx1 - bx0 + EXTERIOR_WALL_M, by1 - by0 + EXTERIOR_WALL_M);
    b.structure(
        StructureKind::Floor,
        &obox(Vec2::new(cx, cy), -0.13, [lx, ly, 0.13], 0.0),
    );
    b.structure(
        StructureKind::Ceiling,
        &obox(Vec2::new(cx, cy), WALL_HEIGHT_M, [lx, ly, 0.1], 0.0),
    );

    // Union of room edges per line.
    let mut lines: BTreeMap<LineKey, Vec<(f64, f64)>> = BTreeMap::new();
    for r in rooms {
        let q = r.rect;
        for (v, c, lo, hi) in [
            (true, q.x0, q.y0, q.y1),
            (true, q.x1, q.y0, q.y1),
            (false, q.y0, q.x0, q.x1),
            (false, q.y1, q.x0, q.x1),
        ] {
            lines.entry(key(v, c)).or_default().push((lo, hi));
        }
    }
    // Doorway cuts: (centre along the line, clear width, closed?, which side the leaf swings to).
    let mut cuts: BTreeMap<LineKey, Vec<(f64, f64, bool, f64)>> = BTreeMap::new();
    let mut add_cut = |b: &mut Builder, v: bool, c: f64, lo: f64, hi: f64, closed: bool| {
        let w = round_mm(b.range(DOORWAY_MIN_M, DOORWAY_MAX_M));
        let frame = w + 2.0 * JAMB_M;
        let (a0, a1) = (lo + 0.3 + frame / 2.0, hi - 0.3 - frame / 2.0);
        let s = if a0 < a1 {
            round_mm(b.range(a0, a1))
        } else {
            (lo + hi) / 2.0
        };
        let swing = if b.rng.random_bool(0.5) { 1.0 } else { -1.0 };
        cuts.entry(key(v, c))
            .or_default()
            .push((s, w, closed, swing));
    };
    for &(ia, ib) in doors {
        let (a, c) = (rooms[ia].rect, rooms[ib].rect);
        let shared = if (a.x1 - c.x0).abs() < 1e-6 || (a.x0 - c.x1).abs() < 1e-6 {
            let x = if (a.x1 - c.x0).abs() < 1e-6 {
                a.x1
            } else {
                a.x0
            };
            (true, x, a.y0.max(c.y0), a.y1.min(c.y1))
        } else {
            let y = if (a.y1 - c.y0).abs() < 1e-6 {
                a.y1
            } else {
                a.y0
            };
            (false, y, a.x0.max(c.x0), a.x1.min(c.x1))
        };
        add_cut(b, shared.0, shared.1, shared.2, shared.3, false);
    }
    if let Some((ir, side)) = front {
        let q = rooms[ir].rect;
        let (v, c, lo, hi) = match side {
            Side::South => (false, q.y0, q.x0, q.x1),
            Side::North => (false, q.y1, q.x0, q.x1),
            Side::West => (true, q.x0, q.y0, q.y1),
            Side::East => (true, q.x1, q.y0, q.y1),
        };
        add_cut(b, v, c, lo, hi, true);
    }

    for (k, spans) in &lines {
        let (vertical, coord) = (k.0, k.1 as f64 / 1000.0);
        let exterior = if vertical {
            (coord - bx0).abs() < 1e-6 || (coord - bx1).abs() < 1e-6
        } else {
            (coord - by0).abs() < 1e-6 || (coord - by1).abs() < 1e-6
        };
        let t = if exterior {
            EXTERIOR_WALL_M
        } else {
            INTERIOR_WALL_M
        };
        let heading = if vertical { FRAC_PI_2 } else { 0.0 };
        let at = |s: f64| {
            if vertical {
                Vec2::new(coord, s)
            } else {
                Vec2::new(s, coord)
            }
        };
        let normal = if vertical {
            Vec2::new(1.0, 0.0)
        } else {
            Vec2::new(0.0, 1.0)
        };
        let mut spans = spans.clone();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for (lo, hi) in spans {
            match merged.last_mut() {
                Some(last) if lo <= last.1 + 1e-6 => last.1 = last.1.max(hi),
                _ => merged.push((lo, hi)),
            }
        }
        let mut my_cuts = cuts.get(k).cloned().unwrap_or_default();
        my_cuts.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (lo, hi) in merged {
            // Walls overlap at corners by half a thickness so no gap shows.
            let mut s = lo - EXTERIOR_WALL_M / 2.0;
            let end = hi + EXTERIOR_WALL_M / 2.0;
            for &(c, w, closed, swing) in my_cuts.iter().filter(|c| c.0 > lo && c.0 < hi) {
                let frame = w + 2.0 * JAMB_M;
                let (c0, c1) = (c - frame / 2.0, c + frame / 2.0);
                if c0 > s {
                    b.structure(
                        StructureKind::Wall,
                        &obox(at((s + c0) / 2.0), 0.0, [c0 - s, t, WALL_HEIGHT_M], heading),
                    );
                }
                s = c1;
                let depth = t + 0.04;
                b.structure(
                    StructureKind::Wall,
                    &obox(
                        at(c),
                        FRAME_HEIGHT_M,
                        [frame, t, WALL_HEIGHT_M - FRAME_HEIGHT_M],
                        heading,
                    ),
                );
                for e in [-1.0, 1.0] {
                    b.structure(
                        StructureKind::Jamb,
                        &obox(
                            at(c + e * (frame - JAMB_M) / 2.0),
                            0.0,
                            [JAMB_M, depth, FRAME_HEIGHT_M],
                            heading,
                        ),
                    );
                }
                b.structure(
                    StructureKind::Lintel,
                    &obox(
                        at(c),
                        DOOR_HEIGHT_M,
                        [w, depth, FRAME_HEIGHT_M - DOOR_HEIGHT_M],
                        heading,
                    ),
                );
                let approach = obox(
                    at(c),
                    0.0,
                    [frame + 0.4, t + 2.0 * DOORWAY_APPROACH_M, FRAME_HEIGHT_M],
                    heading,
                );
                b.keep_out.push(approach);
                if closed {
                    b.structure(
                        StructureKind::Door,
                        &obox(at(c), 0.0, [w, 0.05, DOOR_HEIGHT_M], heading),
                    );
                    b.notes.push(format!(
                        "closed front door at ({:.2}, {:.2})",
                        at(c).x,
                        at(c).y
                    ));
                } else {
                    // Open leaf hinged at one jamb and swung right round, flat against the wall
                    // beside the opening: a leaf standing out at 90 degrees narrows a corridor
                    // below the planner's 0.68 m corridor (0.34 m each side). The other side is
                    // used when it would crowd the spawn.
                    let mut hinge_side = swing;
                    for _ in 0..2 {
                        let n = normal * hinge_side;
                        let leaf = obox(
                            at(c + hinge_side * (frame / 2.0 + w / 2.0)) + n * (t / 2.0 + 0.03),
                            0.0,
                            [w, 0.04, DOOR_HEIGHT_M],
                            heading,
                        );
                        if leaf.distance_xy(Vec2::new(0.0, 0.0)) > SPAWN_CLEAR_M + 0.2 {
                            b.structure(StructureKind::Door, &leaf);
                            break;
                        }
                        hinge_side = -hinge_side;
                    }
                }
            }
            if end > s {
                b.structure(
                    StructureKind::Wall,
                    &obox(
                        at((s + end) / 2.0),
                        0.0,
                        [end - s, t, WALL_HEIGHT_M],
                        heading,
                    ),
                );
            }
        }
    }
    // Walls and door leaves are keep-out for furniture too.
    let solid: Vec<OrientedBox> = b
        .structures
        .iter()
        .filter(|s| {
            matches!(
                s.kind,
                StructureKind::Wall | StructureKind::Jamb | StructureKind::Door
            )
        })
        .map(Structure::bbox)
        .collect();
    b.keep_out.extend(solid);
}

/// Sides of a room on the scene's outer boundary (windows go there).
fn exterior_sides(room: &Room, rooms: &[Room]) -> Vec<Side> {
    let bx0 = rooms
        .iter()
        .map(|r| r.rect.x0)
        .fold(f64::INFINITY, f64::min);
    let by0 = rooms
        .iter()
        .map(|r| r.rect.y0)
        .fold(f64::INFINITY, f64::min);
    let bx1 = rooms
        .iter()
        .map(|r| r.rect.x1)
        .fold(f64::NEG_INFINITY, f64::max);
    let by1 = rooms
        .iter()
        .map(|r| r.rect.y1)
        .fold(f64::NEG_INFINITY, f64::max);
    let q = room.rect;
    let mut out = Vec::new();
    if (q.y0 - by0).abs() < 1e-6 {
        out.push(Side::South);
    }
    if (q.x1 - bx1).abs() < 1e-6 {
        out.push(Side::East);
    }
    if (q.y1 - by1).abs() < 1e-6 {
        out.push(Side::North);
    }
    if (q.x0 - bx0).abs() < 1e-6 {
        out.push(Side::West);
    }
    out
}

fn opposite(s: Side) -> Side {
    match s {
        Side::South => Side::North,
        Side::North => Side::South,
        Side::East => Side::West,
        Side::West => Side::East,
    }
}

const WOODS: &[&str] = &["brown", "beige", "black", "white"];
const FABRICS: &[&str] = &["grey", "blue", "green", "beige", "red", "brown"];
const SMALL: &[&str] = &[
    "white", "red", "blue", "yellow", "green", "black", "orange", "pink", "purple",
];

/// Table-top things for tables in living spaces.
const TABLE_TOP: &[(&str, [f64; 3])] = &[
    ("cup", [0.09, 0.09, 0.11]),
    ("book", [0.22, 0.16, 0.04]),
    ("tv remote", [0.18, 0.05, 0.02]),
    ("magazine", [0.28, 0.21, 0.01]),
    ("candle", [0.08, 0.08, 0.12]),
    ("vase", [0.14, 0.14, 0.25]),
    ("coaster", [0.1, 0.1, 0.01]),
    ("mug", [0.1, 0.09, 0.1]),
];

fn scatter(b: &mut Builder, surface: &OrientedBox, things: &[(&str, [f64; 3])], count: usize) {
    for _ in 0..count {
        let (label, size) = *b.pick(things);
        b.on(surface, label, size, SMALL);
    }
}

fn furnish(b: &mut Builder, room: &Room, rooms: &[Room]) {
    use RoomKind as K;
    let all = &SIDES[..];
    let ext = exterior_sides(room, rooms);
    for s in ext.clone() {
        if room.kind != K::Corridor && room.kind != K::Bathroom {
            let w = b.range(1.0, 1.6);
            b.window(room, s, round_mm(w));
        }
    }
    match room.kind {
        K::Living | K::StudioMain => {
            let sofa_w = round_mm(b.range(1.9, 2.4));
            let sofa = b.against_wall(
                room,
                all,
                "sofa",
                [sofa_w, 0.9, 0.85],
                0.0,
                FABRICS,
                Some("fabric"),
            );
            if let Some(sofa) = sofa {
                b.pillows(
                    &sofa.bbox,
                    3,
                    [0.45, 0.18, 0.4],
                    0.45,
                    0.25,
                    &["yellow", "red", "white", "blue", "orange"],
                );
                if let Some(t) = b.in_front(
                    &sofa,
                    room,
                    "coffee table",
                    [1.1, 0.6, 0.42],
                    0.45,
                    WOODS,
                    Some("wood"),
                ) {
                    let rug = obox(t.bbox.centre.xy(), 0.0, [2.2, 1.6, 0.02], t.bbox.yaw_rad);
                    b.add("rug", &rug, &["red", "beige", "grey", "blue"], Some("wool"));
                    scatter(b, &t.bbox, TABLE_TOP, 3);
                }
                if let Some(st) = b.beside(
                    &sofa,
                    1.0,
                    "side table",
                    [0.45, 0.45, 0.55],
                    0.1,
                    WOODS,
                    Some("wood"),
                ) {
                    b.on(
                        &st.bbox,
                        "table lamp",
                        [0.3, 0.3, 0.5],
                        &["white", "beige", "yellow"],
                    );
                }
                b.beside(
                    &sofa,
                    -1.0,
                    "floor lamp",
                    [0.35, 0.35, 1.6],
                    0.15,
                    &["black", "white", "grey"],
                    Some("metal"),
                );
                if let Some(side) = sofa.side {
                    let opp = [opposite(side)];
                    if let Some(tv) = b.against_wall(
                        room,
                        &opp,
                        "TV cabinet",
                        [1.8, 0.45, 0.55],
                        0.0,
                        WOODS,
                        Some("wood"),
                    ) {
                        let screen = obox(
                            tv.bbox.centre.xy(),
                            tv.bbox.z_max(),
                            [1.2, 0.08, 0.7],
                            tv.bbox.yaw_rad,
                        );
                        b.add("tv", &screen, &["black"], None);
                        b.on_top.push(screen);
                        b.on(
                            &tv.bbox,
                            "game console",
                            [0.3, 0.25, 0.06],
                            &["white", "black"],
                        );
                        b.on(&tv.bbox, "speaker", [0.15, 0.15, 0.3], &["black", "grey"]);
                    }
                }
            }
            b.gap_pair(
                room,
                "armchair",
                [0.8, 0.8, 0.9],
                &["blue", "black", "green", "red"],
            );
            if let Some(shelf) = b.against_wall(
                room,
                all,
                "bookshelf",
                [0.9, 0.35, 1.8],
                0.0,
                WOODS,
                Some("wood"),
            ) {
                for level in [0.45, 0.85, 1.25] {
                    let c = shelf.bbox.centre.xy() + shelf.bbox.axis_x() * b.range(-0.2, 0.2);
                    b.add(
                        "book",
                        &obox(c, level, [0.3, 0.22, 0.25], shelf.bbox.yaw_rad),
                        SMALL,
                        Some("paper"),
                    );
                }
            }
            for _ in 0..2 {
                b.against_wall(
                    room,
                    all,
                    "potted plant",
                    [0.4, 0.4, 1.0],
                    0.0,
                    &["green"],
                    None,
                );
            }
            b.on_wall(
                room,
                all,
                "painting",
                [1.0, 0.04, 0.7],
                1.45,
                &["yellow", "blue", "red", "green"],
            );
            b.on_wall(
                room,
                all,
                "painting",
                [0.6, 0.04, 0.8],
                1.4,
                &["purple", "orange", "beige"],
            );
            b.on_wall(
                room,
                all,
                "wall clock",
                [0.35, 0.05, 0.35],
                1.9,
                &["black", "white"],
            );
            let c = Vec2::new(
                (room.rect.x0 + room.rect.x1) / 2.0,
                (room.rect.y0 + room.rect.y1) / 2.0,
            );
            b.add(
                "ceiling light",
                &obox(c, WALL_HEIGHT_M - 0.15, [0.5, 0.5, 0.15], 0.0),
                &["white"],
                None,
            );
            if room.kind == K::StudioMain {
                bedroom_set(b, room, false);
                kitchenette(b, room, false);
            } else {
                if let Some(s) = b.against_wall(
                    room,
                    all,
                    "sideboard",
                    [1.4, 0.45, 0.8],
                    0.0,
                    WOODS,
                    Some("wood"),
                ) {
                    let things = [
                        ("vase", [0.14, 0.14, 0.3]),
                        ("picture frame", [0.2, 0.05, 0.25]),
                        ("bowl", [0.22, 0.22, 0.08]),
                    ];
                    scatter(b, &s.bbox, &things, 2);
                }
                b.against_wall(
                    room,
                    all,
                    "ottoman",
                    [0.6, 0.6, 0.42],
                    0.0,
                    FABRICS,
                    Some("fabric"),
                );
            }
        }
        K::Kitchen => kitchenette(b, room, true),
        K::Bedroom => {
            bedroom_set(b, room, true);
            b.against_wall(
                room,
                all,
                "laundry basket",
                [0.45, 0.35, 0.55],
                0.0,
                &["white", "beige"],
                Some("wicker"),
            );
            b.on_wall(
                room,
                all,
                "painting",
                [0.8, 0.04, 0.6],
                1.5,
                &["blue", "green", "orange"],
            );
        }
        K::HotelBedroom => {
            bedroom_set(b, room, true);
            b.gap_pair(
                room,
                "armchair",
                [0.75, 0.75, 0.85],
                &["red", "blue", "beige"],
            );
            if let Some(d) = b.against_wall(
                room,
                all,
                "desk",
                [1.2, 0.55, 0.75],
                0.0,
                WOODS,
                Some("wood"),
            ) {
                b.in_front(
                    &d,
                    room,
                    "office chair",
                    [0.55, 0.55, 0.95],
                    -0.15,
                    &["black", "grey"],
                    Some("leather"),
                );
                b.on(&d.bbox, "desk lamp", [0.2, 0.2, 0.4], &["black", "white"]);
                b.on(&d.bbox, "telephone", [0.2, 0.18, 0.08], &["black", "white"]);
            }
            if let Some(t) = b.against_wall(
                room,
                all,
                "dresser",
                [1.4, 0.5, 0.8],
                0.0,
                WOODS,
                Some("wood"),
            ) {
                let screen = obox(
                    t.bbox.centre.xy(),
                    t.bbox.z_max(),
                    [1.0, 0.08, 0.6],
                    t.bbox.yaw_rad,
                );
                b.add("tv", &screen, &["black"], None);
                b.on_top.push(screen);
            }
            if let Some(l) = b.against_wall(
                room,
                all,
                "luggage rack",
                [0.7, 0.45, 0.5],
                0.0,
                &["brown", "black"],
                Some("metal"),
            ) {
                b.on(
                    &l.bbox,
                    "suitcase",
                    [0.6, 0.38, 0.25],
                    &["blue", "red", "black"],
                );
            }
            b.against_wall(
                room,
                all,
                "mini fridge",
                [0.5, 0.5, 0.85],
                0.0,
                &["black", "white"],
                None,
            );
            b.on_wall(
                room,
                all,
                "painting",
                [1.0, 0.04, 0.6],
                1.5,
                &["blue", "yellow"],
            );
        }
        K::Bathroom => {
            b.against_wall(
                room,
                all,
                "toilet",
                [0.4, 0.65, 0.75],
                0.0,
                &["white"],
                Some("ceramic"),
            );
            if let Some(v) = b.against_wall(
                room,
                all,
                "vanity cabinet",
                [0.9, 0.5, 0.85],
                0.0,
                WOODS,
                Some("wood"),
            ) {
                b.on(&v.bbox, "sink", [0.5, 0.4, 0.15], &["white"]);
                b.on(
                    &v.bbox,
                    "soap dispenser",
                    [0.08, 0.08, 0.18],
                    &["pink", "blue", "white"],
                );
                let f = side_frame(
                    &room.rect.shrunk(EXTERIOR_WALL_M / 2.0),
                    v.side.unwrap_or(Side::South),
                );
                let m = obox(
                    v.bbox.centre.xy() - f.inward * (v.bbox.size.y / 2.0 - 0.02),
                    1.35,
                    [0.7, 0.03, 0.8],
                    v.bbox.yaw_rad,
                );
                b.add("mirror", &m, &["grey"], Some("glass"));
            }
            let tub = b.against_wall(
                room,
                all,
                "bathtub",
                [1.6, 0.75, 0.6],
                0.0,
                &["white"],
                Some("ceramic"),
            );
            if tub.is_none() {
                b.against_wall(
                    room,
                    all,
                    "shower",
                    [0.9, 0.9, 2.1],
                    0.0,
                    &["white", "grey"],
                    Some("glass"),
                );
            }
            b.on_wall(room, all, "towel rack", [0.6, 0.12, 0.1], 1.35, &["grey"]);
            b.against_wall(
                room,
                all,
                "trash can",
                [0.25, 0.25, 0.35],
                0.0,
                &["grey", "white"],
                Some("plastic"),
            );
            let c = Vec2::new(
                (room.rect.x0 + room.rect.x1) / 2.0,
                (room.rect.y0 + room.rect.y1) / 2.0,
            );
            b.add(
                "bath mat",
                &obox(c, 0.0, [0.8, 0.5, 0.01], 0.0),
                &["blue", "white", "green"],
                Some("cotton"),
            );
        }
        K::Entry | K::Corridor => {
            if let Some(s) = b.against_wall(
                room,
                all,
                "shoe rack",
                [0.8, 0.3, 0.5],
                0.0,
                WOODS,
                Some("wood"),
            ) {
                b.on(&s.bbox, "boot", [0.3, 0.12, 0.25], &["brown", "black"]);
                b.on(
                    &s.bbox,
                    "sneaker",
                    [0.3, 0.11, 0.12],
                    &["white", "red", "blue"],
                );
            }
            b.against_wall(
                room,
                all,
                "coat rack",
                [0.45, 0.45, 1.75],
                0.0,
                &["black", "brown"],
                Some("metal"),
            );
            b.against_wall(
                room,
                all,
                "umbrella stand",
                [0.25, 0.25, 0.55],
                0.0,
                &["black", "grey", "blue"],
                None,
            );
            if room.kind == K::Corridor {
                if let Some(t) = b.against_wall(
                    room,
                    all,
                    "console table",
                    [1.0, 0.3, 0.8],
                    0.0,
                    WOODS,
                    Some("wood"),
                ) {
                    b.on(&t.bbox, "key bowl", [0.18, 0.18, 0.06], SMALL);
                    b.on(&t.bbox, "vase", [0.12, 0.12, 0.3], SMALL);
                }
                b.against_wall(
                    room,
                    all,
                    "potted plant",
                    [0.35, 0.35, 0.8],
                    0.0,
                    &["green"],
                    None,
                );
                for _ in 0..2 {
                    b.on_wall(
                        room,
                        all,
                        "picture frame",
                        [0.5, 0.03, 0.6],
                        1.45,
                        &["black", "white", "brown"],
                    );
                }
                b.on_wall(
                    room,
                    all,
                    "smoke detector",
                    [0.12, 0.12, 0.05],
                    2.6,
                    &["white"],
                );
            }
            b.on_wall(
                room,
                all,
                "light switch",
                [0.08, 0.02, 0.12],
                1.14,
                &["white"],
            );
        }
        K::OpenOffice => {
            desk_cluster(b, room);
            let n_desks = 4;
            let chair_sets: [&[&str]; 2] = [&["black"], &["blue"]];
            for k in 0..n_desks {
                if let Some(d) = b.against_wall(
                    room,
                    all,
                    "desk",
                    [1.4, 0.7, 0.75],
                    0.0,
                    &["white", "beige", "grey"],
                    Some("wood"),
                ) {
                    b.in_front(
                        &d,
                        room,
                        "office chair",
                        [0.6, 0.6, 1.0],
                        -0.2,
                        chair_sets[k % 2],
                        Some("mesh"),
                    );
                    b.on(&d.bbox, "monitor", [0.55, 0.2, 0.4], &["black"]);
                    b.on(&d.bbox, "keyboard", [0.44, 0.14, 0.03], &["black", "white"]);
                    let extra = *b.pick(&[
                        ("laptop", [0.34, 0.24, 0.02]),
                        ("desk lamp", [0.18, 0.18, 0.4]),
                        ("mug", [0.1, 0.09, 0.1]),
                        ("stapler", [0.16, 0.05, 0.06]),
                    ]);
                    b.on(&d.bbox, extra.0, extra.1, SMALL);
                }
            }
            b.gap_pair(
                room,
                "filing cabinet",
                [0.5, 0.6, 1.0],
                &["grey", "black", "white"],
            );
            for _ in 0..2 {
                if let Some(s) = b.against_wall(
                    room,
                    all,
                    "bookshelf",
                    [0.9, 0.35, 1.8],
                    0.0,
                    WOODS,
                    Some("wood"),
                ) {
                    let c = s.bbox.centre.xy();
                    b.add(
                        "binder",
                        &obox(c, 1.1, [0.3, 0.08, 0.3], s.bbox.yaw_rad),
                        SMALL,
                        Some("plastic"),
                    );
                }
            }
            if let Some(p) = b.against_wall(
                room,
                all,
                "printer stand",
                [0.7, 0.5, 0.7],
                0.0,
                &["grey", "black"],
                Some("metal"),
            ) {
                b.on(&p.bbox, "printer", [0.5, 0.4, 0.3], &["white", "grey"]);
            }
            b.against_wall(
                room,
                all,
                "water cooler",
                [0.35, 0.35, 1.2],
                0.0,
                &["white", "blue"],
                Some("plastic"),
            );
            for _ in 0..3 {
                b.against_wall(
                    room,
                    all,
                    "potted plant",
                    [0.45, 0.45, 1.2],
                    0.0,
                    &["green"],
                    None,
                );
            }
            b.against_wall(
                room,
                all,
                "trash can",
                [0.3, 0.3, 0.45],
                0.0,
                &["grey", "black"],
                Some("plastic"),
            );
            b.on_wall(room, all, "whiteboard", [1.8, 0.03, 1.1], 1.3, &["white"]);
            b.on_wall(
                room,
                all,
                "wall clock",
                [0.35, 0.05, 0.35],
                2.0,
                &["black", "white"],
            );
            b.on_wall(
                room,
                all,
                "painting",
                [1.2, 0.04, 0.8],
                1.4,
                &["blue", "orange"],
            );
        }
        K::Meeting => {
            let c = Vec2::new(
                (room.rect.x0 + room.rect.x1) / 2.0,
                (room.rect.y0 + room.rect.y1) / 2.0,
            );
            let along_x = room.rect.x1 - room.rect.x0 >= room.rect.y1 - room.rect.y0;
            let table = obox(
                c,
                0.0,
                [2.4, 1.1, 0.75],
                if along_x { 0.0 } else { FRAC_PI_2 },
            );
            if b.fits(&table, 0.9) {
                if let Some(t) = b.add("conference table", &table, WOODS, Some("wood")) {
                    let _ = t;
                    b.chairs_around(
                        &table,
                        "office chair",
                        [0.6, 0.6, 1.0],
                        3,
                        false,
                        &[&["black"], &["red"]],
                    );
                    b.furniture.push(table);
                    b.on(&table, "conference phone", [0.25, 0.25, 0.06], &["black"]);
                    b.on(&table, "laptop", [0.34, 0.24, 0.02], &["grey", "black"]);
                    b.on(
                        &table,
                        "water bottle",
                        [0.07, 0.07, 0.22],
                        &["blue", "white"],
                    );
                }
            }
            b.on_wall(
                room,
                all,
                "projector screen",
                [1.8, 0.05, 1.2],
                1.3,
                &["white"],
            );
            b.against_wall(
                room,
                all,
                "potted plant",
                [0.4, 0.4, 1.1],
                0.0,
                &["green"],
                None,
            );
            b.against_wall(
                room,
                all,
                "credenza",
                [1.4, 0.45, 0.75],
                0.0,
                WOODS,
                Some("wood"),
            );
        }
        K::BreakRoom => kitchenette(b, room, false),
        K::Study => {
            if let Some(d) = b.against_wall(
                room,
                all,
                "desk",
                [1.4, 0.7, 0.75],
                0.0,
                WOODS,
                Some("wood"),
            ) {
                b.in_front(
                    &d,
                    room,
                    "office chair",
                    [0.6, 0.6, 1.0],
                    -0.2,
                    &["black", "red"],
                    Some("leather"),
                );
                b.on(&d.bbox, "monitor", [0.55, 0.2, 0.4], &["black"]);
                b.on(&d.bbox, "laptop", [0.34, 0.24, 0.02], &["grey"]);
                b.on(&d.bbox, "pencil holder", [0.08, 0.08, 0.1], SMALL);
            }
            for _ in 0..2 {
                if let Some(s) = b.against_wall(
                    room,
                    all,
                    "bookshelf",
                    [0.9, 0.35, 1.9],
                    0.0,
                    WOODS,
                    Some("wood"),
                ) {
                    for level in [0.5, 1.3] {
                        b.add(
                            "book",
                            &obox(s.bbox.centre.xy(), level, [0.3, 0.22, 0.25], s.bbox.yaw_rad),
                            SMALL,
                            Some("paper"),
                        );
                    }
                }
            }
            b.against_wall(
                room,
                all,
                "armchair",
                [0.8, 0.8, 0.9],
                0.0,
                &["green", "brown"],
                Some("leather"),
            );
            b.against_wall(room, all, "globe", [0.4, 0.4, 0.9], 0.0, &["blue"], None);
            b.on_wall(
                room,
                all,
                "painting",
                [0.9, 0.04, 0.6],
                1.5,
                &["red", "yellow"],
            );
        }
        K::Laundry => {
            b.against_wall(
                room,
                all,
                "washing machine",
                [0.6, 0.6, 0.85],
                0.0,
                &["white"],
                Some("metal"),
            );
            b.against_wall(
                room,
                all,
                "dryer",
                [0.6, 0.6, 0.85],
                0.0,
                &["white", "grey"],
                Some("metal"),
            );
            b.against_wall(
                room,
                all,
                "laundry basket",
                [0.5, 0.35, 0.5],
                0.0,
                &["blue", "white"],
                Some("plastic"),
            );
            b.against_wall(
                room,
                all,
                "ironing board",
                [1.2, 0.35, 0.9],
                0.0,
                &["grey", "blue"],
                Some("metal"),
            );
            if let Some(s) = b.against_wall(
                room,
                all,
                "storage shelf",
                [1.0, 0.4, 1.8],
                0.0,
                &["grey", "white"],
                Some("metal"),
            ) {
                b.add(
                    "detergent bottle",
                    &obox(s.bbox.centre.xy(), 1.2, [0.15, 0.1, 0.3], s.bbox.yaw_rad),
                    &["orange", "blue"],
                    Some("plastic"),
                );
            }
        }
    }
}

/// Four desks back to back in the open floor, each with an office chair, a monitor and a keyboard.
fn desk_cluster(b: &mut Builder, room: &Room) {
    let (desk, chair) = ([1.4, 0.7, 0.75], [0.6, 0.6, 1.0]);
    let r = room.rect.shrunk(EXTERIOR_WALL_M / 2.0 + 2.2);
    for _ in 0..40 {
        let c = Vec2::new(b.range(r.x0, r.x1), b.range(r.y0, r.y1));
        let yaw = if b.rng.random_bool(0.5) {
            0.0
        } else {
            FRAC_PI_2
        };
        // The block of desks plus chair room on both long sides.
        let block = obox(
            c,
            0.0,
            [2.0 * desk[0], 2.0 * desk[1] + 2.0 * chair[1], 0.75],
            yaw,
        );
        if !b.fits(&block, 0.8) {
            continue;
        }
        let (u, v) = (
            Vec2::new(yaw.cos(), yaw.sin()),
            Vec2::new(-yaw.sin(), yaw.cos()),
        );
        for (i, (su, sv)) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)]
            .into_iter()
            .enumerate()
        {
            let dc = c + u * (su * desk[0]) + v * (sv * desk[1]);
            let d = obox(dc, 0.0, desk, yaw + if sv > 0.0 { PI } else { 0.0 });
            if b.add("desk", &d, &["white", "grey"], Some("wood"))
                .is_none()
            {
                return;
            }
            let cc = dc + v * (sv * (desk[1] / 2.0 + chair[1] / 2.0 - 0.15));
            let words: &[&str] = if i % 2 == 0 { &["black"] } else { &["blue"] };
            b.add_furniture(
                "office chair",
                obox(cc, 0.0, chair, d.yaw_rad),
                words,
                Some("mesh"),
            );
            b.furniture.push(d);
            b.on(&d, "monitor", [0.55, 0.2, 0.4], &["black"]);
            b.on(&d, "keyboard", [0.44, 0.14, 0.03], &["black", "white"]);
        }
        b.notes.push(format!(
            "a cluster of four desks around ({:.2}, {:.2})",
            c.x, c.y
        ));
        return;
    }
}

/// Bed with pillows and blanket, nightstands with lamps, wardrobe; `full` adds a mirror and a rug.
fn bedroom_set(b: &mut Builder, room: &Room, full: bool) {
    let all = &SIDES[..];
    let bed_w = round_mm(b.range(1.4, 1.8));
    let Some(bed) = b.against_wall(
        room,
        all,
        "bed",
        [bed_w, 2.05, 0.55],
        0.0,
        &["white", "beige", "grey"],
        Some("fabric"),
    ) else {
        return;
    };
    b.pillows(
        &bed.bbox,
        2,
        [0.55, 0.35, 0.18],
        0.55,
        0.8,
        &["white", "blue", "yellow"],
    );
    let blanket = obox(
        bed.bbox.centre.xy() + bed.bbox.axis_x().perp() * 0.25,
        0.55,
        [bed_w - 0.1, 1.3, 0.05],
        bed.bbox.yaw_rad,
    );
    b.add(
        "blanket",
        &blanket,
        &["blue", "red", "green", "purple", "grey"],
        Some("wool"),
    );
    // Nightstands at the head end, one each side.
    for dir in [-1.0, 1.0] {
        let a = bed.bbox;
        let u = a.axis_x();
        let v = u.perp();
        let back = a.centre.xy() - v * (a.size.y / 2.0);
        let c = back + u * (dir * (a.size.x / 2.0 + 0.08 + 0.225)) + v * 0.2;
        if let Some(n) = b.add_furniture_by(
            Some(&a),
            "nightstand",
            obox(c, 0.0, [0.45, 0.4, 0.55], a.yaw_rad),
            WOODS,
            Some("wood"),
        ) {
            b.on(
                &n.bbox,
                "table lamp",
                [0.25, 0.25, 0.45],
                &["white", "yellow", "beige"],
            );
            if dir > 0.0 {
                b.on(&n.bbox, "alarm clock", [0.12, 0.06, 0.1], &["black", "red"]);
            }
        }
    }
    if let Some(w) = b.against_wall(
        room,
        all,
        "wardrobe",
        [1.6, 0.6, 2.0],
        0.0,
        WOODS,
        Some("wood"),
    ) {
        let _ = w;
    }
    if full {
        if let Some(d) = b.against_wall(
            room,
            all,
            "dresser",
            [1.2, 0.5, 0.8],
            0.0,
            WOODS,
            Some("wood"),
        ) {
            b.on(
                &d.bbox,
                "jewelry box",
                [0.2, 0.14, 0.1],
                &["red", "black", "purple"],
            );
            b.on(
                &d.bbox,
                "perfume bottle",
                [0.06, 0.06, 0.12],
                &["pink", "purple"],
            );
        }
        let side = bed.bbox.centre.xy() + bed.bbox.axis_x() * (bed_w / 2.0 + 0.6);
        let rug = obox(side, 0.0, [0.8, 1.4, 0.02], bed.bbox.yaw_rad);
        b.add("rug", &rug, &["beige", "grey", "pink"], Some("wool"));
        b.against_wall(
            room,
            all,
            "potted plant",
            [0.35, 0.35, 0.9],
            0.0,
            &["green"],
            None,
        );
    }
}

/// Counter run with sink, stove, fridge and appliances; `dining` adds a dining table with chairs.
fn kitchenette(b: &mut Builder, room: &Room, dining: bool) {
    let all = &SIDES[..];
    if let Some(c) = b.against_wall(
        room,
        all,
        "kitchen counter",
        [2.4, 0.6, 0.9],
        0.0,
        &["white", "grey", "beige"],
        Some("stone"),
    ) {
        b.on(&c.bbox, "microwave", [0.5, 0.38, 0.3], &["black", "white"]);
        b.on(
            &c.bbox,
            "coffee machine",
            [0.25, 0.35, 0.38],
            &["black", "red"],
        );
        b.on(
            &c.bbox,
            "kettle",
            [0.2, 0.16, 0.25],
            &["white", "black", "red"],
        );
        b.on(
            &c.bbox,
            "cutting board",
            [0.4, 0.28, 0.02],
            &["brown", "beige"],
        );
        b.beside(
            &c,
            1.0,
            "refrigerator",
            [0.75, 0.7, 1.8],
            0.05,
            &["white", "grey", "black"],
            Some("metal"),
        );
        b.beside(
            &c,
            -1.0,
            "stove",
            [0.6, 0.6, 0.9],
            0.02,
            &["black", "grey"],
            Some("metal"),
        );
    }
    b.against_wall(
        room,
        all,
        "trash can",
        [0.35, 0.35, 0.65],
        0.0,
        &["grey", "black"],
        Some("metal"),
    );
    if dining {
        let r = room.rect.shrunk(EXTERIOR_WALL_M / 2.0 + 1.2);
        for _ in 0..30 {
            let c = Vec2::new(b.range(r.x0, r.x1), b.range(r.y0, r.y1));
            let yaw = if b.rng.random_bool(0.5) {
                0.0
            } else {
                FRAC_PI_2
            };
            let table = obox(c, 0.0, [1.6, 0.9, 0.76], yaw);
            if !b.fits(&table, 0.75) {
                continue;
            }
            if b.add("dining table", &table, WOODS, Some("wood")).is_some() {
                b.chairs_around(
                    &table,
                    "chair",
                    [0.45, 0.5, 0.95],
                    2,
                    true,
                    &[&["blue"], &["black"]],
                );
                b.furniture.push(table);
                scatter(
                    b,
                    &table,
                    &[
                        ("plate", [0.26, 0.26, 0.02]),
                        ("bowl", [0.2, 0.2, 0.08]),
                        ("cup", [0.09, 0.09, 0.11]),
                        ("fruit bowl", [0.3, 0.3, 0.12]),
                        ("wine glass", [0.08, 0.08, 0.2]),
                    ],
                    4,
                );
            }
            break;
        }
        b.on_wall(
            room,
            all,
            "wall clock",
            [0.3, 0.05, 0.3],
            1.9,
            &["red", "white"],
        );
    } else {
        let r = room.rect.shrunk(EXTERIOR_WALL_M / 2.0 + 1.0);
        for _ in 0..30 {
            let c = Vec2::new(b.range(r.x0, r.x1), b.range(r.y0, r.y1));
            let table = obox(c, 0.0, [0.8, 0.8, 0.75], 0.0);
            if !b.fits(&table, 0.7) {
                continue;
            }
            if b.add("round table", &table, WOODS, Some("wood")).is_some() {
                b.chairs_around(
                    &table,
                    "bar stool",
                    [0.4, 0.4, 0.75],
                    1,
                    false,
                    &[&["red"], &["grey"]],
                );
                b.furniture.push(table);
                b.on(&table, "cup", [0.09, 0.09, 0.11], SMALL);
            }
            break;
        }
        b.against_wall(
            room,
            all,
            "vending machine",
            [0.9, 0.8, 1.8],
            0.0,
            &["red", "blue"],
            Some("metal"),
        );
    }
}

/// Make a scene of `kind`, deterministically from `seed`.
pub fn generate(kind: SceneKind, seed: u64) -> Scene {
    let mut b = Builder::new(seed);
    let (rooms, doors, front) = layout(kind, &mut b);
    build_shell(&mut b, &rooms, &doors, front);
    // The spawn's room first, so its furniture gets the pick of the walls.
    for room in &rooms {
        furnish(&mut b, room, &rooms);
    }
    // Every scene holds a narrow gap; rooms without a pair get one in the first room that fits.
    if !b.notes.iter().any(|n| n.contains(" m gap ")) {
        for room in &rooms {
            if b.gap_pair(room, "potted plant", [0.45, 0.45, 1.0], &["green"]) {
                break;
            }
        }
    }
    let room_list: Vec<&str> = rooms.iter().map(|r| r.kind.name()).collect();
    let description = format!(
        "Generated {} (seed {seed}): {}; doorways of {DOORWAY_MIN_M}-{DOORWAY_MAX_M} m between rooms; {}.",
        kind.as_str().replace('_', " "),
        room_list.join(", "),
        b.notes.join("; ")
    );
    Scene {
        name: format!("{}_{seed}", kind.as_str()),
        description: Some(description),
        spawn: Spawn::default(),
        objects: b.objects,
        structures: b.structures,
        traversable: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene_io::validate_scene;

    #[test]
    fn every_kind_is_valid_and_deterministic() {
        for kind in [
            SceneKind::Apartment,
            SceneKind::LivingRoom,
            SceneKind::Studio,
            SceneKind::Office,
            SceneKind::HotelRoom,
        ] {
            let s = generate(kind, 3);
            assert!(
                validate_scene(&s).is_empty(),
                "{kind:?}: {:?}",
                validate_scene(&s)
            );
            assert_eq!(s, generate(kind, 3));
            assert_ne!(s, generate(kind, 4));
        }
    }
}
