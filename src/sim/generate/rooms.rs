//! Which furniture each kind of room gets: windows in its exterior walls, then the function of
//! its kind ([`super::home`] for homes and hotels, [`super::office`] for offices).

use super::builder::{Builder, round_mm};
use super::home::{
    bathroom, bedroom, corridor, entry, hotel_bedroom, kitchenette, laundry_room, living_room,
    studio_room, study,
};
use super::layout::{Room, RoomKind, exterior_sides};
use super::office::{meeting_room, open_office};

/// Windows in a room's exterior walls, then the furniture of its kind.
pub(super) fn furnish(b: &mut Builder, room: &Room, rooms: &[Room]) {
    use RoomKind as K;
    let ext = exterior_sides(room, rooms);
    for s in ext.clone() {
        if room.kind != K::Corridor && room.kind != K::Bathroom {
            let w = b.range(1.0, 1.6);
            b.window(room, s, round_mm(w));
        }
    }
    match room.kind {
        K::Living => living_room(b, room),
        K::StudioMain => studio_room(b, room),
        K::Kitchen => kitchenette(b, room, true),
        K::Bedroom => bedroom(b, room),
        K::HotelBedroom => hotel_bedroom(b, room),
        K::Bathroom => bathroom(b, room),
        K::Entry => entry(b, room),
        K::Corridor => corridor(b, room),
        K::OpenOffice => open_office(b, room),
        K::Meeting => meeting_room(b, room),
        K::BreakRoom => kitchenette(b, room, false),
        K::Study => study(b, room),
        K::Laundry => laundry_room(b, room),
    }
}
