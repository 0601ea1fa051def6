//! The scene under construction and its placement rules: furniture against a wall, in front of or
//! beside another piece, small things on surfaces, pillows, chairs round a table, things hung on
//! walls, windows and the narrow gap pair. Every random choice goes through the one seeded
//! `Builder::rng`, in call order, which is what makes a seed's scene reproducible.

use std::collections::BTreeMap;
use std::f64::consts::{FRAC_PI_2, PI};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::layout::{
    EXTERIOR_WALL_M, MAX_OBJECTS, NARROW_GAP_M, Room, SMALL, SPAWN_CLEAR_M, Side, side_frame,
};
use crate::geometry::{OrientedBox, Vec2, Vec3};
use crate::sim::colours::{colour_of_word, nearest_colour_word};
use crate::sim::scene::{
    MOUNTING_KEY, MOUNTING_WALL, Rgb, SceneObject, Structure, StructureKind, footprints_overlap,
    is_obstacle_box,
};

/// Clearance kept between free-standing pieces of furniture.
const FURNITURE_MARGIN_M: f64 = 0.08;
/// Gap between furniture and the wall it stands against.
const WALL_GAP_M: f64 = 0.03;

/// A placed piece: its box, and the wall it stands against if any.
#[derive(Debug, Clone, Copy)]
pub(super) struct Placed {
    pub(super) bbox: OrientedBox,
    pub(super) side: Option<Side>,
}

pub(super) fn obox(c: Vec2, z_min: f64, size: [f64; 3], heading: f64) -> OrientedBox {
    OrientedBox::new(
        Vec3::new(c.x, c.y, z_min + size[2] / 2.0),
        Vec3::new(size[0], size[1], size[2]),
        heading,
    )
}

pub(super) fn round_mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The scene under construction.
pub(super) struct Builder {
    pub(super) rng: ChaCha8Rng,
    pub(super) objects: Vec<SceneObject>,
    pub(super) structures: Vec<Structure>,
    pub(super) next_id: u32,
    /// Footprints furniture may not overlap: walls, door parts, doorway approaches, the spawn.
    pub(super) keep_out: Vec<OrientedBox>,
    /// Footprints of floor-standing furniture (obstacles), kept apart by [`FURNITURE_MARGIN_M`].
    pub(super) furniture: Vec<OrientedBox>,
    /// Footprints of small things already resting on surfaces.
    pub(super) on_top: Vec<OrientedBox>,
    /// Things hung on walls (paintings, windows), kept apart.
    pub(super) wall_decor: Vec<OrientedBox>,
    pub(super) notes: Vec<String>,
}

impl Builder {
    pub(super) fn new(seed: u64) -> Self {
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

    pub(super) fn full(&self) -> bool {
        self.objects.len() >= MAX_OBJECTS
    }

    pub(super) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        if hi <= lo {
            lo
        } else {
            self.rng.random_range(lo..hi)
        }
    }

    pub(super) fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.rng.random_range(0..items.len())]
    }

    /// A colour near one of `words`' reference colours, with its colour word.
    pub(super) fn colour(&mut self, words: &[&str]) -> (Rgb, String) {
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
    pub(super) fn add(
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

    pub(super) fn structure(&mut self, kind: StructureKind, b: &OrientedBox) {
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
    pub(super) fn fits(&self, b: &OrientedBox, margin: f64) -> bool {
        self.fits_beside(b, margin, None)
    }

    /// [`Self::fits`], except that it may touch `anchor` (chairs tucked under their desk, a stove
    /// flush with its counter).
    pub(super) fn fits_beside(
        &self,
        b: &OrientedBox,
        margin: f64,
        anchor: Option<&OrientedBox>,
    ) -> bool {
        let grown = b.grown_xy(margin);
        !self.keep_out.iter().any(|k| footprints_overlap(b, k))
            && !self
                .furniture
                .iter()
                .filter(|f| Some(*f) != anchor)
                .any(|f| footprints_overlap(&grown, f))
    }

    /// Add floor-standing furniture if it fits.
    pub(super) fn add_furniture(
        &mut self,
        label: &str,
        b: OrientedBox,
        words: &[&str],
        material: Option<&str>,
    ) -> Option<Placed> {
        self.add_furniture_by(None, label, b, words, material)
    }

    /// Add floor-standing furniture that may touch `anchor`, if it fits.
    pub(super) fn add_furniture_by(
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
    pub(super) fn against_wall(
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
    pub(super) fn in_front(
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
    pub(super) fn beside(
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
    pub(super) fn on(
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
    pub(super) fn pillows(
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
    pub(super) fn chairs_around(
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
    pub(super) fn on_wall(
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
    pub(super) fn mark_wall_mounted(&mut self, id: u32) {
        if let Some(o) = self.objects.iter_mut().find(|o| o.id == id) {
            o.attributes
                .insert(MOUNTING_KEY.to_string(), MOUNTING_WALL.to_string());
        }
    }

    /// A window set into an exterior wall (within its thickness).
    pub(super) fn window(&mut self, room: &Room, side: Side, width_m: f64) {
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
    pub(super) fn gap_pair(
        &mut self,
        room: &Room,
        label: &str,
        size: [f64; 3],
        words: &[&str],
    ) -> bool {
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

pub(super) fn scatter(
    b: &mut Builder,
    surface: &OrientedBox,
    things: &[(&str, [f64; 3])],
    count: usize,
) {
    for _ in 0..count {
        let (label, size) = *b.pick(things);
        b.on(surface, label, size, SMALL);
    }
}
