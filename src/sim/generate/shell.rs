//! The shell of a generated scene: floor, ceiling and walls from the rooms' outlines, cut by
//! doorways (jambs, lintel, header above the frame, an open leaf swung flat against the wall, or a
//! closed front door), and the keep-out footprints that stop furniture blocking them.

use std::collections::BTreeMap;
use std::f64::consts::FRAC_PI_2;

use rand::Rng;

use super::builder::{Builder, obox, round_mm};
use super::layout::{
    DOOR_HEIGHT_M, DOORWAY_APPROACH_M, DOORWAY_MAX_M, DOORWAY_MIN_M, EXTERIOR_WALL_M,
    FRAME_HEIGHT_M, INTERIOR_WALL_M, JAMB_M, Room, SPAWN_CLEAR_M, Side, WALL_HEIGHT_M, bounds,
};
use crate::geometry::{OrientedBox, Vec2};
use crate::sim::scene::{Structure, StructureKind};

/// A wall line: vertical (at x = coord, spanning y) or horizontal (at y = coord, spanning x).
type LineKey = (bool, i64);

fn key(vertical: bool, coord: f64) -> LineKey {
    (vertical, (coord * 1000.0).round() as i64)
}

/// Build walls with doorways from the rooms, plus floor and ceiling.
pub(super) fn build_shell(
    b: &mut Builder,
    rooms: &[Room],
    doors: &[(usize, usize)],
    front: Option<(usize, Side)>,
) {
    let (bx0, by0, bx1, by1) = bounds(rooms);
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
