//! The fixture scenes compiled into the binary, so that `bench` (and anything else that needs a
//! known scene) runs from any directory of an installed binary, not only inside its source tree.
//! Each is parsed through the normal scene loader ([`parse_scene_json`]) when asked for, so a bad
//! fixture is a [`SceneError`] naming it, never a panic.
//!
//! ```
//! use embodied_nav_mcp::sim::builtin::BuiltinScene;
//! let flat = BuiltinScene::named("flat").expect("the flat is built in");
//! assert!(!flat.scene()?.objects.is_empty());
//! # Ok::<(), embodied_nav_mcp::sim::scene_io::SceneError>(())
//! ```

use super::scene::Scene;
use super::scene_io::{SceneError, parse_scene_json};

/// One compiled-in scene: the fixture's file stem and its JSON text.
#[derive(Debug, Clone, Copy)]
pub struct BuiltinScene {
    pub name: &'static str,
    pub json: &'static str,
}

/// Every scene under `fixtures/scenes/` (a test keeps the list complete).
pub const BUILTIN_SCENES: &[BuiltinScene] = &[
    BuiltinScene {
        name: "apartment",
        json: include_str!("../../fixtures/scenes/apartment.json"),
    },
    BuiltinScene {
        name: "flat",
        json: include_str!("../../fixtures/scenes/flat.json"),
    },
    BuiltinScene {
        name: "hotel_room",
        json: include_str!("../../fixtures/scenes/hotel_room.json"),
    },
    BuiltinScene {
        name: "living_room",
        json: include_str!("../../fixtures/scenes/living_room.json"),
    },
    BuiltinScene {
        name: "living_room_2",
        json: include_str!("../../fixtures/scenes/living_room_2.json"),
    },
    BuiltinScene {
        name: "office",
        json: include_str!("../../fixtures/scenes/office.json"),
    },
    BuiltinScene {
        name: "studio",
        json: include_str!("../../fixtures/scenes/studio.json"),
    },
    BuiltinScene {
        name: "two_level",
        json: include_str!("../../fixtures/scenes/two_level.json"),
    },
];

impl BuiltinScene {
    /// The built-in scene of that name, if there is one.
    pub fn named(name: &str) -> Option<&'static BuiltinScene> {
        BUILTIN_SCENES.iter().find(|s| s.name == name)
    }

    /// How errors and reports name it (there is no file to point at).
    pub fn origin(&self) -> String {
        format!("built-in scene {}", self.name)
    }

    /// Parse and validate it through the scene loader.
    pub fn scene(&self) -> Result<Scene, SceneError> {
        parse_scene_json(self.json, &self.origin())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene_io::load_scene;

    /// The list holds every fixture scene, each the same scene as its file.
    #[test]
    fn every_fixture_scene_is_built_in_and_equal_to_its_file() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
        let mut stems: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        stems.sort();
        let names: Vec<&str> = BUILTIN_SCENES.iter().map(|s| s.name).collect();
        assert_eq!(names, stems);
        for s in BUILTIN_SCENES {
            let from_file = load_scene(&dir.join(format!("{}.json", s.name))).unwrap();
            assert_eq!(s.scene().unwrap(), from_file, "{}", s.name);
        }
    }

    #[test]
    fn an_unknown_name_is_none() {
        assert!(BuiltinScene::named("castle").is_none());
    }
}
