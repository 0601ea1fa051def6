//! The importer on what real object lists contain (issue #17, point 5): each quirk imported with a
//! warning naming its line, or refused with an error naming it, never a panic; doorways labelled
//! `door` and frames in pieces open the wall; a VLA-3D object CSV imported directly; `--spawn`.

use std::path::PathBuf;
use std::process::Command;

use embodied_nav_mcp::geometry::Vec2;
use embodied_nav_mcp::sim::import::{
    Imported, InputFormat, SpawnChoice, apply_spawn, import_as, import_text,
};
use embodied_nav_mcp::sim::scene::{Scene, StructureKind};
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::traversable::{
    TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M, compute, points_xy,
};

const BIN: &str = env!("CARGO_BIN_EXE_embodied-nav-mcp");

/// `sim import INPUT --out OUT EXTRA...` through the binary.
fn sim_import(
    input: impl AsRef<std::ffi::OsStr>,
    out: impl AsRef<std::ffi::OsStr>,
    extra: &[&str],
) -> std::process::Output {
    Command::new(BIN)
        .args(["sim", "import"])
        .arg(input)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("import-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The warning on `line`, which must exist and contain `needle`.
fn warned(i: &Imported, line: usize, needle: &str) {
    assert!(
        i.warnings
            .iter()
            .any(|w| w.line == line && w.message.contains(needle)),
        "no warning on line {line} containing `{needle}`: {:#?}",
        i.warnings
    );
}

/// Whether the traversable area from the scene's spawn holds a point within 0.1 m of `p`.
fn reaches(scene: &Scene, p: Vec2) -> bool {
    let area = compute(scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
    points_xy(&area).iter().any(|q| q.distance(p) < 0.1)
}

/// Two rooms 4 m deep either side of a 0.2 m wall at x = 2 (y -2..2), with `door` lines added.
fn two_rooms(extra: &str) -> String {
    format!(
        "0 2 0 -0.05 8 4 0.1 0 \"floor\"\n\
         1 2 2 1.35 8 0.2 2.7 0 \"wall\"\n\
         2 2 -2 1.35 8 0.2 2.7 0 \"wall\"\n\
         3 -2 0 1.35 4 0.2 2.7 1.5707963 \"wall\"\n\
         4 6 0 1.35 4 0.2 2.7 1.5707963 \"wall\"\n\
         5 2 0 1.35 4 0.2 2.7 1.5707963 \"wall\"\n\
         {extra}"
    )
}

const EAST: Vec2 = Vec2::new(4.0, 0.0);

#[test]
fn a_door_box_spanning_the_wall_is_a_doorway_a_thin_one_a_closed_leaf() {
    // No door at all: the rooms are apart.
    let walled = import_text(&two_rooms(""), None, "t").unwrap();
    assert!(!reaches(&walled.scene, EAST));
    // A `door` as deep as the wall, standing in it, no frame: the opening.
    let doorway = import_text(
        &two_rooms("6 2 0 1.05 0.9 0.2 2.1 1.5707963 \"Door\"\n"),
        None,
        "t",
    )
    .unwrap();
    warned(&doorway, 7, "spans its wall's thickness");
    assert!(
        reaches(&doorway.scene, EAST),
        "{:?}",
        doorway.scene.description
    );
    assert_eq!(doorway.scene.structures_of(StructureKind::Door).count(), 0);
    // A 4 cm leaf in the wall line: a closed door, the rooms stay apart.
    let leaf = import_text(
        &two_rooms("6 2 0 1.05 0.9 0.04 2.1 1.5707963 \"door\"\n"),
        None,
        "t",
    )
    .unwrap();
    warned(&leaf, 7, "a closed door");
    assert!(!reaches(&leaf.scene, EAST));
    assert_eq!(leaf.scene.structures_of(StructureKind::Door).count(), 1);
    // A box labelled doorway opens the wall without a warning.
    let named = import_text(
        &two_rooms("6 2 0 1.05 0.9 0.05 2.1 1.5707963 \"doorway\"\n"),
        None,
        "t",
    )
    .unwrap();
    assert!(reaches(&named.scene, EAST));
    assert!(named.warnings.is_empty(), "{:?}", named.warnings);
}

#[test]
fn a_frame_in_three_pieces_is_one_frame_and_its_open_leaf_opens_it() {
    // Two jambs and a header (HM3D's shape), the leaf swung open into the east room.
    let frame = "10 2 -0.47 1.02 0.2 0.05 2.04 0.0 \"door frame\"\n\
                 11 2 0 2.06 0.9 0.2 0.04 1.5707963 \"door frame\"\n\
                 12 2 0.47 1.02 0.2 0.05 2.04 3.1 \"door frame\"\n";
    let open = import_text(
        &two_rooms(&format!(
            "{frame}13 2.48 -0.45 1.05 0.9 0.05 2.08 0.0 \"door\"\n"
        )),
        None,
        "t",
    )
    .unwrap();
    warned(&open, 7, "3 pieces (lines 7, 8, 9)");
    assert!(reaches(&open.scene, EAST), "{:?}", open.scene.description);
    assert!(
        open.scene
            .description
            .as_deref()
            .unwrap()
            .contains("1 door openings (1 open, 0 closed"),
        "{:?}",
        open.scene.description
    );
    // The same frame with its leaf closed in it (a heading 90 degrees off, length and width swapped).
    let closed = import_text(
        &two_rooms(&format!("{frame}13 2 0 1.05 0.04 0.9 2.08 0.0 \"door\"\n")),
        None,
        "t",
    )
    .unwrap();
    assert!(!reaches(&closed.scene, EAST));
    assert!(
        closed
            .scene
            .description
            .as_deref()
            .unwrap()
            .contains("(0 open, 1 closed"),
        "{:?}",
        closed.scene.description
    );
}

#[test]
fn each_quirk_of_a_real_list_is_a_warning_naming_its_line() {
    let text = "\
0 0 0 -0.05 10 10 0.1 0 \"floor\"
1 1 1 0.45 0.5 0.5 0.9 0 \"Office_Chair\"
2 2 1 0.45 0.0 0.5 0.9 0 \"poster\"
3 3 1 0.4 0.5 0.5 0.8 0 \"remove\"
4 -1 -1 0.3 0.5 0.5 0.6 0 \"object\"
5 -2 -1 0.3 0.5 0.5 0.6 0 \"Unknown\"
1 -3 -3 0.4 0.6 0.6 0.8 0 \"dining   chair\"
6 2 -3 3.3 1.0 0.5 0.6 0 \"bed\"
7 2 -3 2.85 0.3 0.3 0.3 0 \"ceiling lamp\"
8 4 4 1.05 12 0.2 2.1 0 \"door\"
";
    let i = import_text(text, None, "quirks").unwrap();
    let s = &i.scene;
    // Labels with capitals, spaces and underscores: kept as written.
    assert!(s.objects.iter().any(|o| o.label == "Office_Chair"));
    // Zero width: a warning, the smallest size.
    warned(&i, 3, "zero length");
    assert!(s.object(2).unwrap().size[0] > 0.0);
    // `remove` is dropped; `object` and `Unknown` stay as anonymous obstacles.
    warned(&i, 4, "annotation artefact: dropped");
    assert!(s.object(3).is_none());
    warned(&i, 5, "anonymous obstacle");
    warned(&i, 6, "anonymous obstacle");
    assert!(s.object(4).unwrap().is_obstacle() && s.object(5).is_some());
    // The duplicated id 1 is renumbered past the largest id (8), naming both lines.
    warned(
        &i,
        7,
        "duplicate object id 1 (first on line 2): renumbered 9",
    );
    assert_eq!(s.object(9).unwrap().label, "dining   chair");
    assert_eq!(s.object(1).unwrap().label, "Office_Chair");
    // A bed 3 m up with no floor beneath it: kept, overhead; the lamp under the ... no ceiling
    // here, so it is upper-level too (its bottom is 2.7 m up).
    warned(&i, 8, "no floor beneath it");
    assert!(!s.object(6).unwrap().is_obstacle());
    // A 12 m "door" is no door.
    warned(&i, 10, "longer than any door");
    assert_eq!(i.dropped, 2);
    let d = s.description.as_deref().unwrap();
    assert!(
        d.contains(&format!(
            "{} import warnings, 2 boxes dropped",
            i.warnings.len()
        )),
        "{d}"
    );
    // Through the binary: each warning on stderr names its line and what was done; the import
    // succeeds.
    let d = scratch("quirks");
    let list = d.join("object_list.txt");
    std::fs::write(&list, text).unwrap();
    let run = sim_import(&list, d.join("quirks.json"), &[]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    for needle in [
        "line 3: `poster` has zero length",
        "line 4: `remove` marks an annotation artefact: dropped",
        "line 7: duplicate object id 1 (first on line 2): renumbered 9",
        "line 8: `bed` stands",
    ] {
        assert!(stderr.contains(needle), "no `{needle}` in {stderr}");
    }
    // With the upper floor in the list, the bed and the lamp on it stand on it: no warning.
    let with_slab = format!("{text}9 2 -3 2.75 4 4 0.1 0 \"floor\"\n");
    let i = import_text(&with_slab, None, "quirks").unwrap();
    assert!(!i.warnings.iter().any(|w| w.line == 8), "{:?}", i.warnings);
    // A lamp hanging from a ground-floor ceiling is not an upper-level object.
    let hanging = "0 0 0 -0.05 10 10 0.1 0 \"floor\"\n1 0 0 2.8 10 10 0.1 0 \"ceiling\"\n2 1 1 2.5 0.4 0.4 0.5 0 \"ceiling lamp\"\n";
    let i = import_text(hanging, None, "t").unwrap();
    assert!(i.warnings.is_empty(), "{:?}", i.warnings);
}

#[test]
fn malformed_lines_are_errors_naming_the_line_never_panics() {
    let cases: &[(&str, &str)] = &[
        ("1 0 0 0 1 1 1 0 \"open quote\n", "line 1: label"),
        ("1 0 0 0 1 -1 1 0 \"a\"\n", "line 1: width -1 is negative"),
        ("-1 0 0 0 1 1 1 0 \"a\"\n", "line 1: id `-1`"),
        (
            "1 0 0 0 1 1 1 inf \"a\"\n",
            "line 1: heading `inf` is not finite",
        ),
        ("1 0 0 0 1 1 1 0 \"\"\n", "line 1: empty label"),
        ("# ok\n1 0 0 0 1 1\n", "line 2: expected 9 fields"),
        ("1 0 0 0 1 1 1 0 \"a\" b\n", "line 1: unexpected text"),
    ];
    for (text, want) in cases {
        let e = import_text(text, None, "t").unwrap_err().to_string();
        assert!(e.starts_with(want), "{text:?}: {e}");
    }
    // Absurd but finite numbers: beyond any building is an error, vanishingly small imports (and
    // the spawn search does not blow up on it).
    let e = import_text("1 1e300 0 0 1 1 1 0 \"far\"\n", None, "t")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("line 1: x 1e300 is beyond"), "{e}");
    let mut i = import_text(
        "1 0 0 0 1e-300 1e-300 1e-300 0 \"dust\"\n2 1 1 0.45 0.5 0.5 0.9 0 \"chair\"\n",
        None,
        "t",
    )
    .unwrap();
    let _ = apply_spawn(&mut i.scene, SpawnChoice::Auto);
}

/// A small VLA-3D object CSV: a room with walls, a table, a chair without raw label.
const CSV: &str = "object_id,region_id,raw_label,nyu40_label,object_bbox_cx,object_bbox_cy,object_bbox_cz,object_bbox_xlength,object_bbox_ylength,object_bbox_zlength,object_bbox_heading,object_color_r1,object_color_g1,object_color_b1,object_color_scheme1
0,0,floor,floor,5,5,-0.05,6,4,0.1,0,200,200,200,white
1,0,wall,wall,5,7,1.35,6,0.2,2.7,0,_,_,_,_
2,0,wall,wall,5,3,1.35,6,0.2,2.7,0,_,_,_,_
3,0,wall,wall,2,5,1.35,4,0.2,2.7,1.5707963,_,_,_,_
4,0,wall,wall,8,5,1.35,4,0.2,2.7,1.5707963,_,_,_,_
5,0,Dining Table,table,4,5,0.38,1.6,0.9,0.76,0.2,150,90,40,brown
6,0,_,chair,4,4.3,0.45,0.5,0.5,0.9,0,20,40,200,blue
";

#[test]
fn a_vla3d_csv_imports_directly_with_an_automatic_spawn() {
    let i = import_as(InputFormat::Vla3dCsv, CSV, None, "room").unwrap();
    assert_eq!(i.format, InputFormat::Vla3dCsv);
    assert_eq!(
        import_text(CSV, None, "room").unwrap().format,
        InputFormat::Vla3dCsv
    );
    let s = &i.scene;
    assert_eq!(s.objects.len(), 2);
    assert_eq!(s.object(5).unwrap().label, "Dining Table");
    assert_eq!(
        s.object(6).unwrap().label,
        "chair",
        "raw `_`: the nyu40 label"
    );
    assert_eq!(s.object(6).unwrap().colour_name.as_deref(), Some("blue"));
    assert_eq!(s.structures_of(StructureKind::Wall).count(), 4);

    // Through the CLI: the origin lies outside the room, so ask for auto.
    let d = scratch("csv");
    let csv = d.join("room_object_result.csv");
    std::fs::write(&csv, CSV).unwrap();
    // `load_scene` (what `serve --sim` reads) imports a `.csv` path the same way.
    let loaded = load_scene(&csv).unwrap();
    assert_eq!(loaded.objects.len(), 2);
    assert_eq!(loaded.name, "room_object_result");
    let out = d.join("room.json");
    let run = sim_import(&csv, &out, &["--spawn", "auto"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("spawn chosen automatically at ("),
        "{stderr}"
    );
    let scene = load_scene(&out).unwrap();
    let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
    assert!(
        spawn.x > 2.0 && spawn.x < 8.0 && spawn.y > 3.0 && spawn.y < 7.0,
        "{spawn:?}"
    );
    assert!(scene.obstacle_clearance_m(spawn) > TRAVERSABLE_CLEARANCE_M);
    assert!(
        scene
            .description
            .as_deref()
            .unwrap()
            .contains("spawn chosen automatically"),
        "{:?}",
        scene.description
    );
    // The default keeps the challenge's origin, and says it is not on free floor.
    let run = sim_import(&csv, &out, &[]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains(
            "spawn at the challenge's default, the map origin (0.00, 0.00, yaw 0.00) (not on free floor)"
        ),
        "{stderr}"
    );
    assert_eq!(load_scene(&out).unwrap().spawn.x, 0.0);
    // A given pose, and a bad one.
    let run = sim_import(&csv, &out, &["--spawn", "6.5,5.5,1.57"]);
    assert!(run.status.success());
    let s = load_scene(&out).unwrap().spawn;
    assert_eq!((s.x, s.y, s.yaw_rad), (6.5, 5.5, 1.57));
    let run = sim_import(&csv, &out, &["--spawn", "6.5"]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("X,Y[,YAW]"));
    // A pose on the table is refused, and says why.
    let run = sim_import(&csv, &out, &["--spawn", "4,5"]);
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("not a free point"), "{stderr}");
    // A bad number in the CSV names the file and the line.
    std::fs::write(&csv, CSV.replace("4,4.3,0.45", "4,four,0.45")).unwrap();
    let run = sim_import(&csv, &out, &[]);
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains(&format!(
            "{}: line 8: object_bbox_cy `four` is not a number",
            csv.display()
        )),
        "{stderr}"
    );
}

/// Never a panic: every prefix of a valid list and of a valid CSV (cut anywhere, mid-number,
/// mid-quote, mid-header), and each line with one field blanked, imports or is refused with an
/// error naming a line.
#[test]
fn cut_and_blanked_inputs_never_panic() {
    let list = two_rooms(
        "6 2 0 1.05 0.9 0.2 2.1 1.5707963 \"Door\"\n7 1 1 0.45 0.5 0.5 0.9 0 \"office chair\"\n",
    );
    for text in [list.as_str(), CSV] {
        let cuts = text.char_indices().map(|(k, _)| k).chain([text.len()]);
        for k in cuts {
            if let Err(e) = import_text(&text[..k], None, "cut") {
                assert!(e.to_string().contains("line "), "{k}: {e}");
            }
        }
        let lines: Vec<&str> = text.lines().collect();
        for (n, l) in lines.iter().enumerate() {
            let sep = if l.contains(',') { ',' } else { ' ' };
            for f in 0..l.split(sep).count() {
                let blanked: Vec<String> = l
                    .split(sep)
                    .enumerate()
                    .map(|(k, v)| if k == f { String::new() } else { v.to_string() })
                    .collect();
                let mut all: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                all[n] = blanked.join(&sep.to_string());
                if let Err(e) = import_text(&all.join("\n"), None, "blank") {
                    assert!(e.to_string().contains("line "), "{n}/{f}: {e}");
                }
            }
        }
    }
}

/// An upper level's door (and frame) over a ground-floor wall's line opens the upper storey only:
/// a wall two storeys high keeps its ground-floor part beneath the opening, and a ground-floor
/// wall under an upper door stands in no door at all (issue #17: HM3D's upper-floor doors opened
/// holes in the ground floor's walls under them).
#[test]
fn an_upper_floor_door_leaves_the_ground_floor_wall_beneath_it_whole() {
    // The dividing wall two storeys high (0..5.5 m), an upper slab, a doorway box up on it; one
    // floor box a room, as scanned layouts have them, so the wall lies on their shared edge.
    let tall = "0 0 0 -0.05 4 4 0.1 0 \"floor\"\n\
                9 4 0 -0.05 4 4 0.1 0 \"floor\"\n\
                1 2 2 2.75 8 0.2 5.5 0 \"wall\"\n\
                2 2 -2 2.75 8 0.2 5.5 0 \"wall\"\n\
                3 -2 0 2.75 4 0.2 5.5 1.5707963 \"wall\"\n\
                4 6 0 2.75 4 0.2 5.5 1.5707963 \"wall\"\n\
                5 2 0 2.75 4 0.2 5.5 1.5707963 \"wall\"\n\
                6 2 0 2.85 8 4 0.1 0 \"floor\"\n\
                7 2 0 3.95 0.9 0.2 2.1 1.5707963 \"door\"\n";
    let i = import_text(tall, None, "t").unwrap();
    warned(&i, 9, "spans its wall's thickness");
    assert!(!reaches(&i.scene, EAST), "{:?}", i.scene.description);
    // The wall's piece under the opening reaches from the floor to the opening's bottom.
    assert!(
        i.scene.structures_of(StructureKind::Wall).any(|w| {
            let b = w.bbox();
            b.z_min().abs() < 1e-9
                && (b.z_max() - 2.9).abs() < 1e-6
                && b.contains_xy(Vec2::new(2.0, 0.0))
        }),
        "a sill piece under the upper doorway"
    );
    // A ground-floor wall (2.7 m) under an upper door: the door stands in no wall.
    let i = import_text(
        &two_rooms("6 2 0 2.85 8 4 0.1 0 \"floor\"\n7 2 0 3.95 0.9 0.04 2.1 1.5707963 \"door\"\n"),
        None,
        "t",
    )
    .unwrap();
    warned(&i, 8, "stands in no wall");
    assert!(!reaches(&i.scene, EAST));
    // The same door on the ground floor opens the wall as before.
    let i = import_text(
        &two_rooms("6 2 0 1.05 0.9 0.2 2.1 1.5707963 \"door\"\n"),
        None,
        "t",
    )
    .unwrap();
    assert!(reaches(&i.scene, EAST));
}

/// A floor covering is driven over whatever its box: a scanned carpet whose box reaches the
/// ceiling, or one 0.26 m deep, is flattened with a warning naming its line, and the room is free.
#[test]
fn a_carpet_box_reaching_up_is_flattened_and_driven_over() {
    let text = two_rooms(
        "6 0 0 1.36 3.5 3.5 2.7 0 \"Carpet\"\n\
         7 4 0 0.12 3.5 3.5 0.26 0 \"rug\"\n\
         8 4 1 0.4 0.5 0.5 0.8 0 \"chair\"\n",
    );
    let i = import_text(&text, None, "t").unwrap();
    warned(&i, 7, "floor covering 2.70 m high: flattened");
    warned(&i, 8, "floor covering 0.26 m high: flattened");
    for id in [6, 7] {
        let o = i.scene.object(id).unwrap();
        assert!(!o.is_obstacle(), "{id}");
        assert!(o.bbox().z_min().abs() < 0.02, "its bottom kept");
    }
    assert!(i.scene.object(8).unwrap().is_obstacle());
    assert!(reaches(&i.scene, Vec2::new(0.5, 0.5)));
}

/// A door with no frame standing in no wall is kept where it stands, with a warning naming it.
#[test]
fn a_door_in_no_wall_and_without_frame_is_kept_where_it_stands() {
    let i = import_text(
        &two_rooms("6 0 1 1.05 0.9 0.04 2.1 0 \"door\"\n"),
        None,
        "t",
    )
    .unwrap();
    warned(&i, 7, "stands in no wall: kept where it stands");
    assert_eq!(i.scene.structures_of(StructureKind::Door).count(), 1);
}

/// An open door whose box is deeper than a leaf is the box around a leaf ajar at an angle: the
/// leaf runs along its diagonal from the hinge (the corner nearest a jamb), so the doorway's other
/// side stays passable; the solid box would fill it.
#[test]
fn an_ajar_door_box_is_a_diagonal_leaf_not_a_block_in_the_doorway() {
    // A 1.0 m frame in the dividing wall; the leaf swung about 70 degrees into the east room, its
    // box 0.9 m deep and 0.3 m along the wall, hinged at the north jamb.
    let text = two_rooms(
        "6 2 0 1.05 1.0 0.2 2.1 1.5707963 \"door frame\"\n\
         7 2.48 0.3 1.05 0.9 0.3 2.1 0 \"door\"\n",
    );
    let i = import_text(&text, None, "t").unwrap();
    assert!(
        i.scene
            .description
            .as_deref()
            .unwrap()
            .contains("(1 open, 0 closed"),
        "{:?}",
        i.scene.description
    );
    let leaf = i.scene.structures_of(StructureKind::Door).next().unwrap();
    assert!((leaf.size[1] - 0.04).abs() < 1e-9, "{leaf:?}");
    assert!(
        (leaf.size[0] - (0.9f64.hypot(0.3))).abs() < 1e-9,
        "{leaf:?}"
    );
    // It starts at the hinge, next to the north jamb.
    let b = leaf.bbox();
    let hinge_end = b.centre.xy() - Vec2::new(b.size.x / 2.0, 0.0).rotated(b.yaw_rad);
    let far_end = b.centre.xy() + Vec2::new(b.size.x / 2.0, 0.0).rotated(b.yaw_rad);
    let near_jamb = |p: Vec2| {
        p.distance(Vec2::new(2.0, 0.5))
            .min(p.distance(Vec2::new(2.0, -0.5)))
    };
    assert!(
        near_jamb(hinge_end).min(near_jamb(far_end)) < 0.1,
        "{leaf:?}"
    );
    assert!(reaches(&i.scene, EAST), "{:?}", i.scene.description);
    // A thin open leaf is kept as its box.
    let thin = import_text(
        &two_rooms(
            "6 2 0 1.05 1.0 0.2 2.1 1.5707963 \"door frame\"\n\
             7 2.48 0.45 1.05 0.9 0.04 2.1 0 \"door\"\n",
        ),
        None,
        "t",
    )
    .unwrap();
    let leaf = thin
        .scene
        .structures_of(StructureKind::Door)
        .next()
        .unwrap();
    assert!((leaf.size[0] - 0.9).abs() < 1e-9 && (leaf.size[1] - 0.04).abs() < 1e-9);
}

/// A wall box rising past the ground storey through the interior of a ground-floor room's floor
/// box is the upper storey's wall (HM3D boxes a two-storey wall mesh from the ground floor up):
/// its ground part is left out, with a warning naming its line. A tall wall along the rooms'
/// floor edges stays whole, and so does a storey-high wall through a room.
#[test]
fn a_two_storey_wall_box_through_a_room_is_the_upper_storeys_wall() {
    // One floor box under both halves; the wall at x = 2 rises to 5.5 m.
    let text = "0 2 0 -0.05 8 4 0.1 0 \"floor\"\n\
                1 2 2 1.35 8 0.2 2.7 0 \"wall\"\n\
                2 2 -2 1.35 8 0.2 2.7 0 \"wall\"\n\
                3 -2 0 1.35 4 0.2 2.7 1.5707963 \"wall\"\n\
                4 6 0 1.35 4 0.2 2.7 1.5707963 \"wall\"\n\
                5 2 0 2.75 4 0.2 5.5 1.5707963 \"wall\"\n";
    let i = import_text(text, None, "t").unwrap();
    warned(&i, 6, "the upper storey's wall");
    assert!(reaches(&i.scene, EAST), "{:?}", i.scene.description);
    let lifted = i
        .scene
        .structures_of(StructureKind::Wall)
        .find(|w| w.bbox().contains_xy(Vec2::new(2.0, 0.0)))
        .unwrap();
    assert!(lifted.bbox().z_min() > 1.25 && (lifted.bbox().z_max() - 5.5).abs() < 1e-9);
    // An upper storey's wall boxed from its own floor up (2.9 to 5.5 m) is left as it is.
    let upper = format!("{text}6 2 1 4.2 2 0.2 2.6 0 \"wall\"\n");
    let i = import_text(&upper, None, "t").unwrap();
    assert!(!i.warnings.iter().any(|w| w.line == 7), "{:?}", i.warnings);
    assert!(i.scene.structures_of(StructureKind::Wall).any(|w| {
        let b = w.bbox();
        (b.z_min() - 2.9).abs() < 1e-9 && (b.z_max() - 5.5).abs() < 1e-9
    }));
    // A storey-high wall through the room stays (two_rooms), and so does a tall wall on the edge
    // between two rooms' floor boxes (the upper-door test above).
    assert!(!reaches(
        &import_text(&two_rooms(""), None, "t").unwrap().scene,
        EAST
    ));
}
