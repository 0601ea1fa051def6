//! Furniture for the rooms of homes and hotels, one function per room kind, and the sets several of
//! them share: the lounge (sofa, coffee table, TV), the bedroom set, the kitchenette (also the
//! office's break room), the coat corner by a front door. Each function's calls draw from the
//! seeded builder in order: reordering them changes every scene made after the change.

use std::f64::consts::FRAC_PI_2;

use rand::Rng;

use super::builder::{Builder, obox, round_mm, scatter};
use super::layout::{
    DINING_TABLE_TOP, EXTERIOR_WALL_M, FABRICS, Room, SIDEBOARD_TOP, SIDES, SMALL, Side, TABLE_TOP,
    WALL_HEIGHT_M, WOODS, opposite, side_frame,
};
use crate::geometry::Vec2;

/// A living room: the lounge, a sideboard and an ottoman.
pub(super) fn living_room(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
    lounge(b, room);
    if let Some(s) = b.against_wall(
        room,
        all,
        "sideboard",
        [1.4, 0.45, 0.8],
        0.0,
        WOODS,
        Some("wood"),
    ) {
        scatter(b, &s.bbox, SIDEBOARD_TOP, 2);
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

/// A studio's one room: the lounge, a bed without the bedroom's extras, and a kitchenette.
pub(super) fn studio_room(b: &mut Builder, room: &Room) {
    lounge(b, room);
    bedroom_set(b, room, false);
    kitchenette(b, room, false);
}

/// A bedroom: the full bedroom set, a laundry basket and a painting.
pub(super) fn bedroom(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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

/// A hotel bedroom: the bedroom set, armchairs, a desk, a TV on a dresser, a luggage rack and a mini
/// fridge.
pub(super) fn hotel_bedroom(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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

/// A bathroom: toilet, vanity with sink and mirror, bathtub (or a shower if it does not fit), towel
/// rack, bin and bath mat.
pub(super) fn bathroom(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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

/// An entry: the coat corner and a light switch.
pub(super) fn entry(b: &mut Builder, room: &Room) {
    coat_corner(b, room);
    light_switch(b, room);
}

/// A corridor: the coat corner, a console table, a plant, pictures, a smoke detector and a light
/// switch.
pub(super) fn corridor(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
    coat_corner(b, room);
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
    light_switch(b, room);
}

/// A study: desk and chair, bookshelves, an armchair, a globe and a painting.
pub(super) fn study(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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

/// A laundry room: washer, dryer, basket, ironing board and a storage shelf.
pub(super) fn laundry_room(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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

/// The living area both living rooms and studios have: sofa with pillows, coffee table, rug, side
/// table, floor lamp, TV cabinet, a narrow-gap pair of armchairs, bookshelf, plants, paintings, a
/// clock and the ceiling light.
fn lounge(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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
pub(super) fn kitchenette(b: &mut Builder, room: &Room, dining: bool) {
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
                scatter(b, &table, DINING_TABLE_TOP, 4);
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

/// What stands by any front door: a shoe rack with shoes, a coat rack and an umbrella stand.
fn coat_corner(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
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
}

/// The light switch by a hall's door.
fn light_switch(b: &mut Builder, room: &Room) {
    let all = &SIDES[..];
    b.on_wall(
        room,
        all,
        "light switch",
        [0.08, 0.02, 0.12],
        1.14,
        &["white"],
    );
}
