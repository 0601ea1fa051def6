//! The data of a generated scene: the dimensions every scene shares (walls, doorways, the spawn's
//! free floor, the narrow gap), the kinds of scene and of room, each scene kind's floor plan (rooms,
//! the doorways joining them, the front door), and the colour words and small-object sets that
//! furniture draws from. No placement logic lives here: [`super::builder`] places, [`super::rooms`]
//! furnishes, [`super::shell`] builds walls and doorways.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::geometry::Vec2;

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

/// What a room is for: decides its furniture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum RoomKind {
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
    pub(super) fn name(self) -> &'static str {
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
pub(super) struct Rect {
    pub(super) x0: f64,
    pub(super) y0: f64,
    pub(super) x1: f64,
    pub(super) y1: f64,
}

impl Rect {
    pub(super) fn shrunk(&self, m: f64) -> Rect {
        Rect {
            x0: self.x0 + m,
            y0: self.y0 + m,
            x1: self.x1 - m,
            y1: self.y1 - m,
        }
    }
}

/// A room of a floor plan: what it is for, and its outline.
#[derive(Debug, Clone)]
pub(super) struct Room {
    pub(super) kind: RoomKind,
    /// Wall centre lines.
    pub(super) rect: Rect,
}

/// One of a room's four inner walls, walked counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    South,
    East,
    North,
    West,
}

pub(super) const SIDES: [Side; 4] = [Side::South, Side::East, Side::North, Side::West];

/// A side's frame: start corner, direction along it, the inward normal, its length, the heading
/// of a box standing against it (its length edge along the wall).
pub(super) struct SideFrame {
    pub(super) start: Vec2,
    pub(super) along: Vec2,
    pub(super) inward: Vec2,
    pub(super) len: f64,
    pub(super) heading: f64,
}

pub(super) fn side_frame(r: &Rect, side: Side) -> SideFrame {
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

/// Rooms, the pairs of rooms joined by doorways, and the room and side of a closed front door.
pub(super) type Layout = (Vec<Room>, Vec<(usize, usize)>, Option<(usize, Side)>);

/// Rooms of each kind of scene and the pairs joined by doorways; the last entry, if any, is a
/// closed front door on an exterior side of a room. Split lines are moved by `j(s)`, a jitter in
/// [-s, s] drawn from the scene's seed.
pub(super) fn floor_plan(kind: SceneKind, mut j: impl FnMut(f64) -> f64) -> Layout {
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

/// The rooms' bounding rectangle: (x0, y0, x1, y1).
pub(super) fn bounds(rooms: &[Room]) -> (f64, f64, f64, f64) {
    rooms.iter().fold(
        (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ),
        |(x0, y0, x1, y1), r| {
            (
                x0.min(r.rect.x0),
                y0.min(r.rect.y0),
                x1.max(r.rect.x1),
                y1.max(r.rect.y1),
            )
        },
    )
}

/// Sides of a room on the scene's outer boundary (windows go there).
pub(super) fn exterior_sides(room: &Room, rooms: &[Room]) -> Vec<Side> {
    let (bx0, by0, bx1, by1) = bounds(rooms);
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

pub(super) fn opposite(s: Side) -> Side {
    match s {
        Side::South => Side::North,
        Side::North => Side::South,
        Side::East => Side::West,
        Side::West => Side::East,
    }
}

/// Colour words of wooden furniture (tables, shelves, cabinets).
pub(super) const WOODS: &[&str] = &["brown", "beige", "black", "white"];
/// Colour words of upholstery (sofas, ottomans).
pub(super) const FABRICS: &[&str] = &["grey", "blue", "green", "beige", "red", "brown"];
/// Colour words of small things (books, cups, binders): bright, so repeats are told apart.
pub(super) const SMALL: &[&str] = &[
    "white", "red", "blue", "yellow", "green", "black", "orange", "pink", "purple",
];

/// Table-top things for tables in living spaces.
pub(super) const TABLE_TOP: &[(&str, [f64; 3])] = &[
    ("cup", [0.09, 0.09, 0.11]),
    ("book", [0.22, 0.16, 0.04]),
    ("tv remote", [0.18, 0.05, 0.02]),
    ("magazine", [0.28, 0.21, 0.01]),
    ("candle", [0.08, 0.08, 0.12]),
    ("vase", [0.14, 0.14, 0.25]),
    ("coaster", [0.1, 0.1, 0.01]),
    ("mug", [0.1, 0.09, 0.1]),
];

/// What a living room's sideboard holds (two of them).
pub(super) const SIDEBOARD_TOP: &[(&str, [f64; 3])] = &[
    ("vase", [0.14, 0.14, 0.3]),
    ("picture frame", [0.2, 0.05, 0.25]),
    ("bowl", [0.22, 0.22, 0.08]),
];

/// What a kitchen's dining table holds (four of them).
pub(super) const DINING_TABLE_TOP: &[(&str, [f64; 3])] = &[
    ("plate", [0.26, 0.26, 0.02]),
    ("bowl", [0.2, 0.2, 0.08]),
    ("cup", [0.09, 0.09, 0.11]),
    ("fruit bowl", [0.3, 0.3, 0.12]),
    ("wine glass", [0.08, 0.08, 0.2]),
];

/// The one extra thing on each office desk beside its monitor and keyboard.
pub(super) const DESK_EXTRAS: &[(&str, [f64; 3])] = &[
    ("laptop", [0.34, 0.24, 0.02]),
    ("desk lamp", [0.18, 0.18, 0.4]),
    ("mug", [0.1, 0.09, 0.1]),
    ("stapler", [0.16, 0.05, 0.06]),
];
