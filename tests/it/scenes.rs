//! Scenes (issue #2): the sample flat imports drivable (a passable interior doorway, a closed front
//! door, floor and wall-mounted things no obstacles); scene files give errors that name the file,
//! the line or JSON path, and what is wrong; attribute colours apply; a list without walls gets
//! synthesised walls; the fixtures and generated scenes look like the challenge's rooms; the
//! committed schema is current (`UPDATE_SCHEMAS=1` regenerates it).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use embodied_nav_mcp::geometry::{Vec2, Vec3};
use embodied_nav_mcp::sim::generate::{SceneKind, generate};
use embodied_nav_mcp::sim::import::import_object_list;
use embodied_nav_mcp::sim::scene::{Rgb, Scene, SceneObject, StructureKind, footprint_gap_m};
use embodied_nav_mcp::sim::scene_io::{load_scene, scene_to_json, validate_scene};

const BIN: &str = env!("CARGO_BIN_EXE_embodied-nav-mcp");
const FIXTURES: &[&str] = &[
    "living_room",
    "living_room_2",
    "studio",
    "office",
    "hotel_room",
    "apartment",
    "flat",
];

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn samples() -> Option<PathBuf> {
    match std::env::var_os("EMBODIED_NAV_SHARED_SAMPLES") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            eprintln!("skipped: set EMBODIED_NAV_SHARED_SAMPLES to ../shared/reference/samples");
            None
        }
    }
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("scenes-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Whether any obstacle box (objects or structures) contains the point.
fn blocked(scene: &Scene, p: Vec3) -> bool {
    scene.obstacle_boxes().iter().any(|b| b.contains(p))
}

fn flat() -> Option<Scene> {
    let dir = samples()?;
    Some(load_scene(&dir.join("flat_object_list.txt")).unwrap())
}

#[test]
fn flat_interior_doorway_is_passable() {
    let Some(s) = flat() else { return };
    // The interior wall at x~6 with the door frame at y~0.6 and an open door: nothing blocks the
    // line through the opening's centre, across the wall, at any robot height.
    for k in 0..=40 {
        let x = 5.0 + k as f64 * 0.05;
        for z in [0.2, 0.5, 0.75, 1.2] {
            assert!(
                !blocked(&s, Vec3::new(x, 0.602, z)),
                "blocked at ({x}, 0.602, {z})"
            );
        }
    }
    // ... while the wall either side of the opening still blocks.
    assert!(blocked(&s, Vec3::new(6.0, -1.0, 0.5)));
    assert!(blocked(&s, Vec3::new(6.0, 2.0, 0.5)));
    // The open door stands where the list put it.
    assert!(
        s.structures_of(StructureKind::Door)
            .any(|d| (d.centre[0] - 6.348).abs() < 0.01 && (d.centre[1] - 1.048).abs() < 0.01)
    );
    // The opening is at least 0.9 m wide: jambs at both ends, lintel over it.
    let lintel = s
        .structures_of(StructureKind::Lintel)
        .find(|l| (l.centre[0] - 6.0).abs() < 0.05)
        .unwrap();
    assert!(lintel.size[0] >= 0.9, "{lintel:?}");
    assert!(
        s.structures_of(StructureKind::Jamb)
            .filter(|j| (j.centre[0] - 6.0).abs() < 0.05)
            .count()
            == 2
    );
}

#[test]
fn flat_front_door_is_closed() {
    let Some(s) = flat() else { return };
    // The frame at y~-3.05 with a closed door: a Door structure fills the opening.
    let p = Vec3::new(2.0, -3.05, 0.5);
    let door = s
        .structures_of(StructureKind::Door)
        .find(|d| d.bbox().contains(p))
        .expect("a door fills the front opening");
    assert!(door.is_obstacle());
    assert!(door.size[0] >= 0.9);
    for y in [-3.07, -3.05, -3.03] {
        assert!(
            blocked(&s, Vec3::new(2.0, y, 0.75)),
            "front opening open at y={y}"
        );
    }
}

#[test]
fn flat_floor_carpet_and_wall_things_are_no_obstacles() {
    let Some(s) = flat() else { return };
    let floor = s.structures_of(StructureKind::Floor).next().unwrap();
    assert!(!floor.is_obstacle());
    assert!(s.structures_of(StructureKind::Ceiling).count() == 1);
    fn by_label<'a>(s: &'a Scene, l: &'a str) -> impl Iterator<Item = &'a SceneObject> + 'a {
        s.objects.iter().filter(move |o| o.label == l)
    }
    let carpet = by_label(&s, "carpet")
        .next()
        .expect("carpet stays an object");
    assert!(!carpet.is_obstacle());
    for l in ["painting", "wall lamp", "light switch"] {
        let mut n = 0;
        for o in by_label(&s, l) {
            assert!(!o.is_obstacle(), "{l} {} is an obstacle", o.id);
            n += 1;
        }
        assert!(n > 0, "no {l}");
    }
    // Furniture is still furniture.
    assert!(by_label(&s, "sofa").all(|o| o.is_obstacle()));
    assert!(by_label(&s, "chair").count() == 5 && by_label(&s, "chair").all(|o| o.is_obstacle()));
    assert_eq!(s.objects.len(), 44);
}

#[test]
fn json_syntax_error_names_file_and_line() {
    let d = scratch("syntax");
    let f = d.join("broken.json");
    std::fs::write(
        &f,
        "{\n  \"name\": \"x\",\n  \"objects\": [\n    {\"id\": 1,,}\n  ]\n}\n",
    )
    .unwrap();
    let e = load_scene(&f).unwrap_err().to_string();
    let shown = f.display().to_string();
    assert!(e.starts_with(&format!("{shown}:4:")), "{e}");
    assert!(e.contains("syntax error"), "{e}");
    assert!(e.contains("key must be a string"), "{e}");
}

#[test]
fn json_wrong_type_names_file_and_path() {
    let d = scratch("type");
    let f = d.join("typed.json");
    std::fs::write(
        &f,
        r#"{"name": "x", "objects": [
  {"id": 1, "label": "chair", "centre": [0, 2, 0.4], "size": [0.5, 0.5, 0.9], "colour": [1, 2, 3]},
  {"id": 2, "label": "lamp", "centre": [0, "far", 0.4], "size": [0.5, 0.5, 0.9], "colour": [1, 2, 3]}
]}"#,
    )
    .unwrap();
    let e = load_scene(&f).unwrap_err().to_string();
    assert!(e.starts_with(&f.display().to_string()), "{e}");
    assert!(e.contains(":3:"), "{e}");
    assert!(e.contains("`objects[1].centre[1]`"), "{e}");
    assert!(
        e.contains("invalid type: string \"far\", expected f64"),
        "{e}"
    );
}

#[test]
fn json_duplicate_id_names_file_and_path() {
    let d = scratch("dup");
    let f = d.join("dup.json");
    std::fs::write(
        &f,
        r#"{"name": "x", "objects": [
  {"id": 4, "label": "chair", "centre": [0, 2, 0.4], "size": [0.5, 0.5, 0.9], "colour": [1, 2, 3]},
  {"id": 4, "label": "", "centre": [0, 3, 0.4], "size": [0.5, 0, 0.9], "colour": [1, 2, 3]}
]}"#,
    )
    .unwrap();
    let e = load_scene(&f).unwrap_err().to_string();
    assert!(e.starts_with(&f.display().to_string()), "{e}");
    assert!(
        e.contains("at `objects[1].id`: duplicate object id 4 (first at objects[0])"),
        "{e}"
    );
    assert!(e.contains("at `objects[1].label`: empty label"), "{e}");
    assert!(
        e.contains("at `objects[1].size[1]`: size must be positive and finite, got 0"),
        "{e}"
    );
}

#[test]
fn object_list_errors_name_file_and_line() {
    let d = scratch("listerr");
    let f = d.join("object_list.txt");
    std::fs::write(
        &f,
        "0 1 1 0.5 1 1 1 0 \"sofa\"\n1 2 2 0.5 1 one 1 0 \"chair\"\n",
    )
    .unwrap();
    let e = load_scene(&f).unwrap_err().to_string();
    assert_eq!(
        e,
        format!("{}: line 2: width `one` is not a number", f.display())
    );
    let out = Command::new(BIN)
        .args(["sim", "import"])
        .arg(&f)
        .arg("--out")
        .arg(d.join("o.json"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("{}: line 2:", f.display())),
        "{stderr}"
    );
}

#[test]
fn attribute_colours_are_applied_by_the_cli() {
    let d = scratch("attrs");
    let list = d.join("object_list.txt");
    std::fs::write(
        &list,
        "0 4 0 -0.06 10 8 0.13 0 \"floor\"\n5 1 1 0.45 0.5 0.5 0.9 0 \"chair\"\n6 2 1 0.45 0.5 0.5 0.9 0 \"chair\"\n7 3 1 0.45 0.5 0.5 0.9 0 \"chair\"\n",
    )
    .unwrap();
    let csv = d.join("flat_object_result.csv");
    std::fs::write(
        &csv,
        "object_color_scheme1,object_id,nyu_label,object_color_r1,object_color_g1,object_color_b1\nblue,5,chair,30,60,190\n_,6,chair,20,20,20\n_,7,chair,_,_,_\n",
    )
    .unwrap();
    let out = d.join("scene.json");
    let status = Command::new(BIN)
        .args(["sim", "import"])
        .arg(&list)
        .arg("--out")
        .arg(&out)
        .arg("--attributes")
        .arg(&csv)
        .args(["--name", "attrs"])
        .status()
        .unwrap();
    assert!(status.success());
    let s = load_scene(&out).unwrap();
    assert_eq!(s.name, "attrs");
    let o = |id| s.object(id).unwrap();
    assert_eq!(o(5).colour, Rgb(30, 60, 190));
    assert_eq!(o(5).colour_name.as_deref(), Some("blue"));
    assert_eq!(o(6).colour, Rgb(20, 20, 20));
    assert_eq!(o(6).colour_name, None);
    // No colour in the file: the class default.
    assert_eq!(
        o(7).colour,
        embodied_nav_mcp::sim::import::default_class_colour("chair")
    );

    // A bad number is an error naming the attribute file and its line.
    std::fs::write(
        &csv,
        "object_id,object_color_r1,object_color_g1,object_color_b1\n5,30,sixty,190\n",
    )
    .unwrap();
    let res = Command::new(BIN)
        .args(["sim", "import"])
        .arg(&list)
        .arg("--out")
        .arg(&out)
        .arg("--attributes")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(!res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        stderr.contains(&format!(
            "{}: attribute file line 2: object_color_g1 `sixty` is not a number",
            csv.display()
        )),
        "{stderr}"
    );
}

#[test]
fn list_without_walls_gets_synthesised_perimeter() {
    let text = "0 4 1 -0.065 10 6 0.13 0 \"floor\"\n1 4 1 2.75 10 6 0.1 0 \"ceiling\"\n2 2 1 0.45 0.5 0.5 0.9 0 \"chair\"\n3 7 3 0.4 1 2 0.8 0.3 \"bed\"\n";
    let s = import_object_list(text, None, "nowalls").unwrap();
    let walls: Vec<_> = s.structures_of(StructureKind::Wall).collect();
    assert_eq!(walls.len(), 4);
    assert!(walls.iter().all(|w| w.synthesised));
    // As tall as the ceiling's underside, standing on the floor box's edges.
    assert!(walls.iter().all(|w| (w.size[2] - 2.7).abs() < 1e-9));
    let inside = |p: Vec2| walls.iter().all(|w| w.bbox().distance_xy(p) > 0.0);
    assert!(inside(Vec2::new(4.0, 1.0)));
    // Nothing leaves the enclosure: a ray from the centre hits a wall in every direction.
    for k in 0..16 {
        let a = k as f64 * std::f64::consts::PI / 8.0;
        let dir = Vec3::new(a.cos(), a.sin(), 0.0);
        assert!(
            walls
                .iter()
                .any(|w| w.bbox().ray_hit(Vec3::new(4.0, 1.0, 1.0), dir).is_some())
        );
    }
    // Lists with walls get none.
    let flat = "0 0 0 1.35 6 0.15 2.7 0 \"wall\"\n1 1 1 0.45 0.5 0.5 0.9 0 \"chair\"\n";
    let s = import_object_list(flat, None, "walls").unwrap();
    assert!(s.structures.iter().all(|w| !w.synthesised));
}

/// Gap between two obstacle objects closest to 0.5 m, with their ids.
fn narrowest_gap_near_half_metre(s: &Scene) -> Option<(f64, u32, u32)> {
    let obs: Vec<_> = s.objects.iter().filter(|o| o.is_obstacle()).collect();
    let mut best: Option<(f64, u32, u32)> = None;
    for (i, a) in obs.iter().enumerate() {
        for b in &obs[i + 1..] {
            let g = footprint_gap_m(&a.bbox(), &b.bbox());
            if (g - 0.5).abs() <= 0.03
                && best.is_none_or(|(bg, _, _)| (g - 0.5).abs() < (bg - 0.5).abs())
            {
                best = Some((g, a.id, b.id));
            }
        }
    }
    best
}

/// The qualities every fixture and generated scene must have.
fn check_room_like(s: &Scene, imported: bool) {
    let name = &s.name;
    assert!(
        validate_scene(s).is_empty(),
        "{name}: {:?}",
        validate_scene(s)
    );
    let n = s.objects.len();
    assert!((15..=120).contains(&n), "{name}: {n} objects");
    assert_eq!(
        (s.spawn.x, s.spawn.y, s.spawn.yaw_rad),
        (0.0, 0.0, 0.0),
        "{name}"
    );
    let clear = s.obstacle_clearance_m(Vec2::new(0.0, 0.0));
    assert!(clear >= 0.8, "{name}: spawn clearance {clear}");
    for k in [
        StructureKind::Wall,
        StructureKind::Floor,
        StructureKind::Ceiling,
    ] {
        assert!(s.structures_of(k).count() > 0, "{name}: no {k:?}");
    }
    let ceiling = s.structures_of(StructureKind::Ceiling).next().unwrap();
    let h = ceiling.bbox().z_min();
    assert!((2.5..=3.0).contains(&h), "{name}: ceiling at {h}");
    // Repeated classes, told apart by colour.
    let mut by_label: BTreeMap<&str, BTreeSet<String>> = BTreeMap::new();
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for o in &s.objects {
        *counts.entry(&o.label).or_default() += 1;
        by_label.entry(&o.label).or_default().insert(
            o.colour_name
                .clone()
                .unwrap_or_else(|| format!("{:?}", o.colour)),
        );
    }
    assert!(
        counts.values().filter(|c| **c >= 2).count() >= 3,
        "{name}: {counts:?}"
    );
    assert!(
        by_label.values().any(|c| c.len() >= 2),
        "{name}: no class in two colours"
    );
    // Small things resting on furniture.
    let resting = s
        .objects
        .iter()
        .filter(|t| {
            s.objects.iter().any(|f| {
                f.id != t.id
                    && f.is_obstacle()
                    && (t.bbox().z_min() - f.bbox().z_max()).abs() < 0.02
                    && f.bbox().contains_xy(t.bbox().centre.xy())
            })
        })
        .count();
    assert!(resting >= 3, "{name}: {resting} things on furniture");
    if imported {
        return;
    }
    // Doorways at least 0.9 m wide, passable unless a door closes them.
    let mut open = 0;
    for l in s.structures_of(StructureKind::Lintel) {
        assert!(l.size[0] >= 0.9, "{name}: doorway {l:?}");
        let p = Vec3::new(l.centre[0], l.centre[1], 0.5);
        let closed = s
            .structures_of(StructureKind::Door)
            .any(|d| d.bbox().contains(p));
        if !closed {
            assert!(!blocked(s, p), "{name}: doorway at {p:?} blocked");
            open += 1;
        }
    }
    assert!(open >= 1, "{name}: no open doorway");
    let desc = s.description.clone().unwrap_or_default();
    assert!(
        desc.contains("0.5 m gap"),
        "{name}: description lacks the gap: {desc}"
    );
    let (_, a, b) = narrowest_gap_near_half_metre(s)
        .unwrap_or_else(|| panic!("{name}: no 0.5 m gap between obstacles"));
    assert!(
        desc.contains(&format!(" {a} and {b} ")),
        "{name}: the gap between {a} and {b} is not the one described: {desc}"
    );
}

#[test]
fn every_fixture_loads_and_looks_like_a_room() {
    for f in FIXTURES {
        let path = repo().join("fixtures/scenes").join(format!("{f}.json"));
        let s = load_scene(&path).unwrap_or_else(|e| panic!("{e}"));
        check_room_like(&s, *f == "flat");
        eprintln!(
            "{f}: {} objects, {} structures",
            s.objects.len(),
            s.structures.len()
        );
    }
    let apartment = load_scene(&repo().join("fixtures/scenes/apartment.json")).unwrap();
    assert!(
        apartment.objects.len() >= 100,
        "the apartment is the largest"
    );
}

#[test]
fn fixture_labels_are_one_fifth_outside_the_prior_vocabulary() {
    let vocab_text = std::fs::read_to_string(repo().join("data/vocab_prior100.txt")).unwrap();
    let vocab: BTreeSet<&str> = vocab_text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    assert_eq!(vocab.len(), 100, "prior100.txt holds 100 distinct classes");
    assert!(vocab.iter().all(|w| *w == w.to_lowercase()));
    let mut labels = BTreeSet::new();
    for f in FIXTURES {
        let s = load_scene(&repo().join("fixtures/scenes").join(format!("{f}.json"))).unwrap();
        labels.extend(s.objects.iter().map(|o| o.label.to_lowercase()));
    }
    let outside: Vec<_> = labels
        .iter()
        .filter(|l| !vocab.contains(l.as_str()))
        .collect();
    let share = outside.len() as f64 / labels.len() as f64;
    eprintln!(
        "{} of {} distinct labels outside the prior: {outside:?}",
        outside.len(),
        labels.len()
    );
    assert!(share >= 0.2, "only {share:.2} outside the prior vocabulary");
}

#[test]
fn generator_is_deterministic_per_seed() {
    let d = scratch("gen");
    let run = |seed: u64, out: &Path| {
        let st = Command::new(BIN)
            .args([
                "sim",
                "generate",
                "--seed",
                &seed.to_string(),
                "--kind",
                "apartment",
                "--out",
            ])
            .arg(out)
            .status()
            .unwrap();
        assert!(st.success());
        std::fs::read(out).unwrap()
    };
    let a = run(11, &d.join("a.json"));
    let b = run(11, &d.join("b.json"));
    let c = run(12, &d.join("c.json"));
    assert_eq!(a, b, "same seed, different bytes");
    assert_ne!(a, c, "different seeds, same scene");
    // The library gives the same bytes as the CLI.
    assert_eq!(
        scene_to_json(&generate(SceneKind::Apartment, 11)).into_bytes(),
        a
    );
}

#[test]
fn generated_scenes_look_like_rooms() {
    for kind in [
        SceneKind::Apartment,
        SceneKind::LivingRoom,
        SceneKind::Studio,
        SceneKind::Office,
        SceneKind::HotelRoom,
    ] {
        for seed in 0..6 {
            check_room_like(&generate(kind, seed), false);
        }
    }
}

#[test]
fn scene_schema_is_current() {
    let schema = schemars::schema_for!(Scene);
    let text = serde_json::to_string_pretty(&schema).unwrap() + "\n";
    let path = repo().join("schemas/scene.schema.json");
    if std::env::var_os("UPDATE_SCHEMAS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == text,
        "schemas/scene.schema.json is stale: run UPDATE_SCHEMAS=1 cargo test --test it scenes::"
    );
}

#[test]
fn the_documented_example_loads() {
    let doc = std::fs::read_to_string(repo().join("docs/scene.md")).unwrap();
    let start = doc
        .find("```json\n")
        .expect("docs/scene.md has a JSON example")
        + 8;
    let end = start + doc[start..].find("```").unwrap();
    let s = embodied_nav_mcp::sim::scene_io::parse_scene_json(&doc[start..end], "docs/scene.md")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.objects.len(), 4);
    assert!(
        !s.object(3).unwrap().is_obstacle(),
        "the wall-mounted switch"
    );
    assert!(s.object(1).unwrap().is_obstacle());
}

// ---- issue #17: the two-level fixture (stairs and levels) ----

fn two_level() -> Scene {
    load_scene(&repo().join("fixtures/scenes/two_level.json")).unwrap()
}

/// The committed two_level.json is what today's importer makes of its source list
/// (fixtures/scenes/two_level/object_list.txt, `sim import ... --name two_level`, spawn at the
/// origin): regenerate it with that command when the importer changes what it makes.
#[test]
fn two_level_json_is_the_import_of_its_object_list() {
    let text =
        std::fs::read_to_string(repo().join("fixtures/scenes/two_level/object_list.txt")).unwrap();
    let mut imported = import_object_list(&text, None, "two_level").unwrap();
    let committed = two_level();
    assert_eq!((committed.spawn.x, committed.spawn.y), (0.0, 0.0));
    // The CLI's description adds the spawn report; compare everything else byte for byte.
    imported.description = committed.description.clone();
    let file = std::fs::read_to_string(repo().join("fixtures/scenes/two_level.json")).unwrap();
    assert!(
        scene_to_json(&imported) == file,
        "fixtures/scenes/two_level.json is stale: run `embodied-nav-mcp sim import \
         fixtures/scenes/two_level/object_list.txt --name two_level --out \
         fixtures/scenes/two_level.json`"
    );
}

/// Cell of the ground-truth grid (m): coarser than the simulator's 0.05 m so the two areas are
/// not the same computation.
const TRUTH_CELL_M: f64 = 0.1;

/// The ground floor's reachable free area, computed from the boxes without the simulator's
/// traversable code or its step geometry: a box blocks when it reaches into the planner's band
/// (top at or above 0.15 m, bottom at or below 1.25 m) and is no floor, ceiling or wall-mounted
/// thing; a staircase blocks as an ideal straight flight would, where the underside of the line
/// from its low end (floor) to its high end (box top) is at or below 1.25 m. Free cells are those
/// whose centre is farther than the 0.34 m clearance from every blocking footprint; the area is the
/// 4-connected component of the spawn. Returns the cell centres.
fn truth_reachable(scene: &Scene) -> Vec<Vec2> {
    use embodied_nav_mcp::geometry::OrientedBox;
    use embodied_nav_mcp::sim::scene::ObjectForm;
    const CLEARANCE_M: f64 = 0.34;
    const BAND: (f64, f64) = (0.15, 1.25);
    let blocks = |b: &OrientedBox| b.z_max() >= BAND.0 && b.z_min() <= BAND.1;
    let mut boxes: Vec<OrientedBox> = Vec::new();
    for o in &scene.objects {
        let b = o.bbox();
        if o.is_wall_mounted() || !blocks(&b) {
            continue;
        }
        match o.form() {
            ObjectForm::Stairs(side) => {
                // The part of the run whose underside is at or under 1.25 m, at the low end.
                let frac = ((BAND.1 - b.z_min()) / b.size.z).clamp(0.0, 1.0);
                let along = side.local_dir();
                let run = if side.along_length() {
                    b.size.x
                } else {
                    b.size.y
                };
                let part = frac * run;
                let offset = (along * (-(run - part) / 2.0)).rotated(b.yaw_rad);
                let size = if side.along_length() {
                    Vec3::new(part, b.size.y, b.size.z)
                } else {
                    Vec3::new(b.size.x, part, b.size.z)
                };
                boxes.push(OrientedBox::new(
                    Vec3::new(b.centre.x + offset.x, b.centre.y + offset.y, b.centre.z),
                    size,
                    b.yaw_rad,
                ));
            }
            _ => boxes.push(b),
        }
    }
    boxes.extend(
        scene
            .structures
            .iter()
            .filter(|s| !matches!(s.kind, StructureKind::Floor | StructureKind::Ceiling))
            .map(|s| s.bbox())
            .filter(|b| blocks(b)),
    );
    // The ground floor: floor slabs whose top is at or under 0.15 m.
    let floors: Vec<OrientedBox> = scene
        .structures_of(StructureKind::Floor)
        .map(|s| s.bbox())
        .filter(|b| b.z_max() <= BAND.0)
        .collect();
    let (mut lo, mut hi) = (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN));
    for c in floors.iter().flat_map(|f| f.corners_xy()) {
        lo = Vec2::new(lo.x.min(c.x), lo.y.min(c.y));
        hi = Vec2::new(hi.x.max(c.x), hi.y.max(c.y));
    }
    let nx = ((hi.x - lo.x) / TRUTH_CELL_M).ceil() as usize;
    let ny = ((hi.y - lo.y) / TRUTH_CELL_M).ceil() as usize;
    let centre = |i: usize, j: usize| {
        Vec2::new(
            lo.x + (i as f64 + 0.5) * TRUTH_CELL_M,
            lo.y + (j as f64 + 0.5) * TRUTH_CELL_M,
        )
    };
    let free: Vec<bool> = (0..nx * ny)
        .map(|k| {
            let p = centre(k % nx, k / nx);
            floors.iter().any(|f| f.contains_xy(p))
                && boxes.iter().all(|b| b.distance_xy(p) > CLEARANCE_M)
        })
        .collect();
    let seed = {
        let s = Vec2::new(scene.spawn.x, scene.spawn.y);
        let i = ((s.x - lo.x) / TRUTH_CELL_M).floor() as usize;
        let j = ((s.y - lo.y) / TRUTH_CELL_M).floor() as usize;
        j * nx + i
    };
    assert!(free[seed], "the spawn is free in the ground truth");
    let mut reached = vec![false; nx * ny];
    reached[seed] = true;
    let mut stack = vec![seed];
    while let Some(k) = stack.pop() {
        let (i, j) = (k % nx, k / nx);
        let mut next = Vec::new();
        if i > 0 {
            next.push(k - 1);
        }
        if i + 1 < nx {
            next.push(k + 1);
        }
        if j > 0 {
            next.push(k - nx);
        }
        if j + 1 < ny {
            next.push(k + nx);
        }
        for n in next {
            if free[n] && !reached[n] {
                reached[n] = true;
                stack.push(n);
            }
        }
    }
    (0..nx * ny)
        .filter(|&k| reached[k])
        .map(|k| centre(k % nx, k / nx))
        .collect()
}

/// The simulator's traversable area of `scene` (the ground floor's, the one its motion uses).
fn sim_area(scene: &Scene) -> Vec<Vec2> {
    use embodied_nav_mcp::sim::traversable::{
        TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M, compute, points_xy,
    };
    points_xy(&compute(
        scene,
        TRAVERSABLE_CLEARANCE_M,
        TRAVERSABLE_RESOLUTION_M,
    ))
}

/// Done-when line 1 (a): on two_level the spawn's traversable area is the whole reachable ground
/// floor: at least 0.9 of a ground truth computed from the boxes (and not more than 1.1 of it),
/// with the east zone beyond the wall line x = 2.45 in it. With the staircase a solid block (the
/// importer before issue #17) the area is the west zone only.
#[test]
fn two_level_spawn_area_is_the_whole_reachable_ground_floor() {
    use embodied_nav_mcp::sim::scene::FORM_KEY;
    let scene = two_level();
    let cell_sim = 0.05 * 0.05;
    let cell_truth = TRUTH_CELL_M * TRUTH_CELL_M;
    let truth = truth_reachable(&scene);
    let area = sim_area(&scene);
    let (truth_m2, area_m2) = (
        truth.len() as f64 * cell_truth,
        area.len() as f64 * cell_sim,
    );
    let east = |pts: &[Vec2], cell: f64| pts.iter().filter(|p| p.x > 3.0).count() as f64 * cell;
    let (truth_east, area_east) = (east(&truth, cell_truth), east(&area, cell_sim));
    let mut solid = scene.clone();
    for o in &mut solid.objects {
        o.attributes.remove(FORM_KEY);
    }
    let before_m2 = sim_area(&solid).len() as f64 * cell_sim;
    eprintln!(
        "two_level: spawn-connected traversable area {area_m2:.1} m^2 (east of x = 3: \
         {area_east:.1}), ground truth {truth_m2:.1} m^2 (east {truth_east:.1}); with the \
         staircase solid: {before_m2:.1} m^2"
    );
    assert!(
        truth_east > 20.0,
        "the truth reaches the east zone: {truth_east}"
    );
    assert!(
        area_m2 >= 0.9 * truth_m2 && area_m2 <= 1.1 * truth_m2,
        "{area_m2} vs {truth_m2}"
    );
    assert!(area_east >= 0.9 * truth_east, "{area_east} vs {truth_east}");
    // Every simulator point is near a truth cell (no area the truth calls blocked or cut off).
    let stray = area
        .iter()
        .filter(|p| truth.iter().all(|t| t.distance(**p) > 0.15))
        .count() as f64
        * cell_sim;
    assert!(stray < 0.05 * truth_m2, "{stray} m^2 outside the truth");
    assert!(
        before_m2 < 0.6 * area_m2 && sim_area(&solid).iter().all(|p| p.x < 2.45),
        "a solid staircase cuts the east zone off: {before_m2}"
    );
}

/// Upper-floor objects and the slab itself are overhead to the planner; the dining table and
/// chairs under the slab block; the published area mixes the floors (the slab's free points over
/// the dining table are in it), while the simulator's own area keeps off the table.
#[test]
fn two_level_upper_floor_is_overhead_and_published_mixed() {
    use embodied_nav_mcp::sim::traversable::{
        TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M, compute_published, points_xy,
    };
    let scene = two_level();
    let slab = scene
        .structures_of(StructureKind::Floor)
        .find(|s| s.is_upper_floor())
        .expect("two_level has its mezzanine slab");
    let top = slab.bbox().z_max();
    assert!((top - 2.9).abs() < 1e-6, "{top}");
    assert!(!slab.is_obstacle());
    let upstairs: Vec<&SceneObject> = scene
        .objects
        .iter()
        .filter(|o| o.bbox().z_min() >= top - 1e-6)
        .collect();
    assert!(upstairs.len() >= 7, "{}", upstairs.len());
    for o in &upstairs {
        assert!(
            !o.is_obstacle(),
            "{} {} upstairs is overhead",
            o.id,
            o.label
        );
    }
    for id in [22u32, 23, 28] {
        assert!(scene.object(id).unwrap().is_obstacle(), "{id} blocks");
    }
    // The near row's middle chair (24) stands under the slab's free strip between the railing
    // and the bed: the published area holds slab points over it, the driven area none near it.
    // (The table itself is under the bed, so no slab point lies over it.)
    let chair = scene.object(24).unwrap().bbox();
    let bed = scene.object(15).unwrap().bbox();
    let ground = sim_area(&scene);
    let published = points_xy(&compute_published(
        &scene,
        TRAVERSABLE_CLEARANCE_M,
        TRAVERSABLE_RESOLUTION_M,
    ));
    assert!(ground.iter().all(|p| chair.distance_xy(*p) > 0.3));
    assert!(published.iter().any(|p| chair.contains_xy(*p)));
    assert!(
        published
            .iter()
            .filter(|p| chair.contains_xy(**p))
            .all(|p| bed.distance_xy(*p) > 0.3),
        "clear of the bed on the slab"
    );
    eprintln!(
        "two_level: driven (ground-floor) area {} points = {:.1} m^2; published (floors mixed) {} \
         points = {:.1} m^2",
        ground.len(),
        ground.len() as f64 * 0.0025,
        published.len(),
        published.len() as f64 * 0.0025
    );
    assert!(published.len() > ground.len());
    let set: BTreeSet<(i64, i64)> = published
        .iter()
        .map(|p| ((p.x / 0.05).round() as i64, (p.y / 0.05).round() as i64))
        .collect();
    assert_eq!(set.len(), published.len(), "each point once");
    assert!(
        ground
            .iter()
            .all(|p| set.contains(&((p.x / 0.05).round() as i64, (p.y / 0.05).round() as i64)))
    );
    // The world publishes the mixed area and drives on the ground's.
    use embodied_nav_mcp::contract::SensorPayload;
    use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};
    let mut world = SimWorld::new(scene, WorldParams::default());
    assert_eq!(points_xy(world.traversable()), ground);
    let sent: Vec<_> = world
        .drain_frames()
        .into_iter()
        .filter_map(|f| match f.payload {
            SensorPayload::Traversable(t) => Some(t),
            _ => None,
        })
        .collect();
    assert!(!sent.is_empty(), "the t = 0 area is published");
    assert!(sent.iter().all(|t| points_xy(t) == published));
}

/// Drive two_level with the simulator's drive loop, asserting the robot never enters an obstacle.
fn drive_two_level(to: &[(f64, f64)]) -> embodied_nav_mcp::sim::drive::DriveReport {
    use embodied_nav_mcp::contract::Pose2D;
    use embodied_nav_mcp::sim::drive::{DriveOptions, drive_waypoints};
    use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};
    let mut world = SimWorld::new(two_level(), WorldParams::default());
    let wps: Vec<Pose2D> = to
        .iter()
        .map(|&(x, y)| Pose2D { x, y, theta: 0.0 })
        .collect();
    let mut hit = None;
    let report = drive_waypoints(&mut world, &wps, &DriveOptions::default(), |w| {
        if hit.is_none() {
            hit = w.robot_inside_obstacle().map(|h| (h.to_string(), w.pose()));
        }
    });
    assert_eq!(hit, None, "the robot's centre entered an obstacle");
    report
}

/// Done-when line 1 (b): `sim drive` to the far east side (8.3 m from the spawn, through the
/// opening under the staircase's high end) arrives.
#[test]
fn two_level_drive_to_the_far_east_side_arrives() {
    use embodied_nav_mcp::sim::drive::Outcome;
    let goal = (8.3, -1.5);
    let r = drive_two_level(&[goal]);
    let w = &r.waypoints[0];
    eprintln!(
        "two_level drive to {goal:?}: {:?}, rest ({:.2}, {:.2}), {:.2} m from the request, \
         {:.1} m driven in {:.1} s",
        w.outcome, w.rest_pose.x, w.rest_pose.y, w.distance_to_request_m, w.driven_m, w.time_s
    );
    assert_eq!(w.outcome, Outcome::Reached, "{w:?}");
    assert!(w.distance_to_request_m < 0.5, "{w:?}");
    // It went through the opening under the high end (the only one), not around.
    assert!(
        r.trajectory
            .iter()
            .any(|t| (t[1] - 2.45).abs() < 0.3 && (-0.6..1.5).contains(&t[2])),
        "crossed the wall line under the stairs"
    );
}

/// Done-when line 1 (c): a waypoint at the centre of the dining table (id 22, under the
/// mezzanine) leaves the robot at rest within 1.0 m of the table's footprint.
#[test]
fn two_level_table_centre_waypoint_rests_within_a_metre_of_the_table() {
    use embodied_nav_mcp::geometry::footprint_distance;
    let table = two_level().object(22).unwrap().bbox();
    let r = drive_two_level(&[(table.centre.x, table.centre.y)]);
    let w = &r.waypoints[0];
    let d = footprint_distance(w.rest_pose.x, w.rest_pose.y, &table);
    eprintln!(
        "two_level table-centre waypoint: {:?}, rest ({:.2}, {:.2}), {d:.2} m from the table's \
         footprint",
        w.outcome, w.rest_pose.x, w.rest_pose.y
    );
    assert!(d <= 1.0, "{d} m from the table: {w:?}");
    assert!(d > 0.0, "outside the table");
}
