//! Furniture for the rooms of offices, one function per room kind: the open office (a cluster of
//! desks in the floor, desks along the walls) and the meeting room. The break room is a
//! kitchenette ([`super::home::kitchenette`]). Calls draw from the seeded builder in order.

use std::f64::consts::{FRAC_PI_2, PI};

use rand::Rng;

use super::builder::{Builder, obox};
use super::layout::{DESK_EXTRAS, EXTERIOR_WALL_M, Room, SIDES, SMALL, WOODS};
use crate::geometry::Vec2;

/// An open office: a desk cluster, desks along the walls, filing cabinets with the narrow gap,
/// shelves, printer, water cooler, plants and wall things.
pub(super) fn open_office(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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
            let extra = *b.pick(DESK_EXTRAS);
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

/// A meeting room: a conference table with chairs round it, a projector screen, a plant and a
/// credenza.
pub(super) fn meeting_room(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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
    if b.fits(&table, 0.9)
        && let Some(t) = b.add("conference table", &table, WOODS, Some("wood"))
    {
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
