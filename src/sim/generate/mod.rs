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
//!
//! Parts: [`layout`] (the data: dimensions, scene and room kinds, floor plans, colour words),
//! `builder` (the seeded scene under construction and its placement rules), `shell` (walls,
//! doorways, floor and ceiling), `rooms` (which furniture each room kind gets), `home` and
//! `office` (one function per room kind).

use std::path::PathBuf;

mod builder;
mod home;
pub mod layout;
mod office;
mod rooms;
mod shell;

use self::builder::{Builder, round_mm};
use self::layout::floor_plan;
use self::rooms::furnish;
use self::shell::build_shell;
use super::scene::{Scene, Spawn};
use super::scene_io::save_scene;

pub use self::layout::{
    DOOR_HEIGHT_M, DOORWAY_APPROACH_M, DOORWAY_MAX_M, DOORWAY_MIN_M, EXTERIOR_WALL_M,
    FRAME_HEIGHT_M, INTERIOR_WALL_M, JAMB_M, MAX_OBJECTS, NARROW_GAP_M, SPAWN_CLEAR_M, SceneKind,
    WALL_HEIGHT_M,
};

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

/// Make a scene of `kind`, deterministically from `seed`.
pub fn generate(kind: SceneKind, seed: u64) -> Scene {
    let mut b = Builder::new(seed);
    let (rooms, doors, front) = floor_plan(kind, |s| round_mm(b.range(-s, s)));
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
