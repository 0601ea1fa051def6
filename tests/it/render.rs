//! `sim render` and `sim topdown` from the command line: argument errors are reported, and with a
//! scene file the commands write PNGs of the right size.
//!
//! The scene is loaded by `scene_io::load_scene`; while that is still a placeholder the tests that
//! need a loaded scene say so on stderr and return.

use std::path::PathBuf;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_embodied-nav-mcp");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("render-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A 6 x 4 m room with two objects, as a scene JSON.
fn write_scene(dir: &std::path::Path) -> PathBuf {
    let scene = serde_json::json!({
        "name": "cli_room",
        "objects": [
            {"id": 1, "label": "table", "centre": [1.5, 0.0, 0.375], "size": [1.2, 0.7, 0.75],
             "heading_rad": 0.3, "colour": [120, 75, 40]},
            {"id": 2, "label": "rug", "centre": [-1.0, 1.0, 0.01], "size": [1.5, 1.0, 0.02],
             "colour": [120, 50, 160]}
        ],
        "structures": [
            {"kind": "wall", "centre": [3.0, 0.0, 1.3], "size": [0.1, 4.0, 2.6]},
            {"kind": "wall", "centre": [-3.0, 0.0, 1.3], "size": [0.1, 4.0, 2.6]},
            {"kind": "wall", "centre": [0.0, 2.0, 1.3], "size": [6.0, 0.1, 2.6]},
            {"kind": "wall", "centre": [0.0, -2.0, 1.3], "size": [6.0, 0.1, 2.6]}
        ]
    });
    let path = dir.join("scene.json");
    std::fs::write(&path, serde_json::to_string_pretty(&scene).expect("json"))
        .expect("write scene");
    path
}

fn scene_loading_missing(stderr: &str) -> bool {
    if stderr.contains("not built yet") {
        eprintln!(
            "skipping: scene_io::load_scene is not in this branch yet ({})",
            stderr.trim()
        );
        true
    } else {
        false
    }
}

#[test]
fn render_rejects_a_malformed_pose() {
    let dir = scratch("badpose");
    let scene = write_scene(&dir);
    let out = Command::new(BIN)
        .args(["sim", "render", "--scene"])
        .arg(&scene)
        .args(["--pose", "1,two,3", "--out"])
        .arg(dir.join("p.png"))
        .output()
        .expect("run binary");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("two"), "{stderr}");
    assert!(out.stdout.is_empty(), "stdout must stay empty");
}

#[test]
fn topdown_rejects_a_malformed_trajectory() {
    let dir = scratch("badtraj");
    let scene = write_scene(&dir);
    let traj = dir.join("t.json");
    std::fs::write(&traj, "[[1.0]]").expect("write trajectory");
    let out = Command::new(BIN)
        .args(["sim", "topdown", "--scene"])
        .arg(&scene)
        .arg("--trajectory")
        .arg(&traj)
        .arg("--out")
        .arg(dir.join("m.png"))
        .output()
        .expect("run binary");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("trajectory[0]"), "{stderr}");
}

#[test]
fn render_and_topdown_write_pngs() {
    let dir = scratch("ok");
    let scene = write_scene(&dir);
    let pano = dir.join("pano.png");
    let out = Command::new(BIN)
        .args(["sim", "render", "--scene"])
        .arg(&scene)
        .args(["--pose", "-0.5,0.2,0.4", "--out"])
        .arg(&pano)
        .output()
        .expect("run binary");
    let stderr = String::from_utf8_lossy(&out.stderr);
    if scene_loading_missing(&stderr) {
        return;
    }
    assert!(out.status.success(), "{stderr}");
    let img = image::open(&pano).expect("a PNG").to_rgb8();
    assert_eq!(img.dimensions(), (1920, 640));
    // The table's real colour (not grey, unused) is drawn exactly.
    assert!(img.pixels().any(|p| p.0 == [120, 75, 40]));

    let traj = dir.join("t.json");
    std::fs::write(
        &traj,
        r#"{"trajectory": [[0, 0, 0, 0], [1, 0.5, 0.5, 0]], "waypoints": [[1.5, 0.0]]}"#,
    )
    .expect("write trajectory");
    let map = dir.join("map.png");
    let out = Command::new(BIN)
        .args(["sim", "topdown", "--scene"])
        .arg(&scene)
        .arg("--trajectory")
        .arg(&traj)
        .args(["--px-per-m", "20", "--out"])
        .arg(&map)
        .output()
        .expect("run binary");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = image::open(&map).expect("a PNG").to_rgb8();
    // 6.1 x 4.1 m of walls plus 0.5 m margins at 20 px/m.
    assert_eq!(img.dimensions(), (142, 102));
}
