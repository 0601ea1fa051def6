//! The issue #4 flow over MCP stdio with the rmcp client: the real binary on a fixture scene finds
//! "the chair closest to the table", drives there and publishes; the published box is checked
//! against the scene's ground truth.

use crate::common::*;
use embodied_nav_mcp::geometry::iou_3d;
use embodied_nav_mcp::mcp::tools::TOOL_NAMES;
use embodied_nav_mcp::sim::scene_io::load_scene;
use serde_json::json;

#[test]
fn lists_exactly_the_ten_tools() {
    runtime().block_on(async {
        let s = serve_sim("flat.json", &[]).await;
        let tools = s.client.list_all_tools().await.expect("tools/list");
        let mut names: Vec<String> = tools.iter().map(|t| t.name.to_string()).collect();
        names.sort();
        let mut want: Vec<String> = TOOL_NAMES.iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(names, want);
        for t in &tools {
            assert!(t.output_schema.is_some(), "{} has an output schema", t.name);
            assert!(t.annotations.is_some(), "{} has annotations", t.name);
        }
        s.shutdown().await.ok();
    });
}

#[test]
fn find_the_chair_closest_to_the_table_drive_there_and_publish() {
    let scene = load_scene(std::path::Path::new(&fixture("flat.json"))).expect("scene");
    runtime().block_on(async {
        let s = serve_sim("flat.json", &[]).await;
        let chairs = s
            .call("ground", json!({"phrase": "chair"}))
            .await
            .expect("ground chair");
        assert!(!is_error(&chairs), "{chairs:?}");
        let tables = s
            .call("ground", json!({"phrase": "table"}))
            .await
            .expect("ground table");
        assert!(!is_error(&tables), "{tables:?}");
        let chair_handles = candidates(&structured(&chairs), "chair");
        let table = candidates(&structured(&tables), "table")
            .into_iter()
            .next()
            .expect("a table");
        let nearest = s
            .call(
                "nearest",
                json!({"candidates": chair_handles, "anchor": table}),
            )
            .await
            .expect("nearest");
        assert!(!is_error(&nearest), "{nearest:?}");
        let answer = structured(&nearest)["handle"]
            .as_str()
            .expect("handle")
            .to_string();
        let drive = s
            .call("drive_to", json!({"handle": answer}))
            .await
            .expect("drive_to");
        assert_eq!(structured(&drive)["status"], "arrived", "{drive:?}");
        // Motion results carry the view after the move, ground results the face the candidates are in.
        assert_eq!(embodied_nav_mcp::eval::client::image_count(&drive), 1);
        assert_eq!(embodied_nav_mcp::eval::client::image_count(&chairs), 1);
        // From close by, look again: the record's box is refitted over every view so far.
        let again = s
            .call("ground", json!({"phrase": "chair"}))
            .await
            .expect("ground again");
        assert!(!is_error(&again));
        let publish = s
            .call("publish", json!({"handles": [answer]}))
            .await
            .expect("publish");
        assert!(!is_error(&publish), "{publish:?}");
        let published = box_of(&structured(&publish)["box"]).expect("a box");
        let best = scene
            .objects
            .iter()
            .filter(|o| o.label == "chair")
            .map(|o| (iou_3d(&published, &o.bbox()), o))
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .expect("chairs in the scene");
        eprintln!(
            "published {published:?}; best ground truth chair {} IoU {:.3}",
            best.1.id, best.0
        );
        assert!(best.0 > 0.25, "IoU {} with chair {}", best.0, best.1.id);
        let pose = &structured(&drive)["pose"];
        let (x, y) = (
            pose["x"].as_f64().unwrap_or(f64::NAN),
            pose["y"].as_f64().unwrap_or(f64::NAN),
        );
        let d = best
            .1
            .bbox()
            .distance_xy(embodied_nav_mcp::geometry::Vec2::new(x, y));
        assert!(d <= 1.25, "robot ended {d} m from the chair");
        s.shutdown().await.ok();
    });
}

/// ARCHITECTURE invariant 8: a scripted session on the simulator, run twice, traces byte for byte
/// the same (frames, calls, results, the Pose2D and Marker sent).
#[test]
fn a_scripted_session_traces_identically_twice() {
    let dir = std::env::temp_dir().join(format!("enm-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let run = |path: &std::path::Path| {
        let p = path.display().to_string();
        runtime().block_on(async {
            let s = serve_sim("flat.json", &["--trace", &p, "--seed", "3"]).await;
            let chairs = s
                .call("ground", json!({"phrase": "chair"}))
                .await
                .expect("ground");
            let first = candidates(&structured(&chairs), "chair")
                .into_iter()
                .next()
                .expect("a chair");
            s.call("drive_to", json!({"handle": first}))
                .await
                .expect("drive");
            s.call("publish", json!({"handles": [first]}))
                .await
                .expect("publish");
            s.shutdown().await.ok();
        });
        std::fs::read(path).expect("trace written")
    };
    let a = run(&dir.join("a.jsonl"));
    let b = run(&dir.join("b.jsonl"));
    assert!(a.len() > 1000, "a real trace ({} bytes)", a.len());
    let text = String::from_utf8_lossy(&a);
    for kind in [
        "\"call\"",
        "\"result\"",
        "\"pose2d\"",
        "\"marker\"",
        "\"frame\"",
    ] {
        assert!(text.contains(kind), "the trace records {kind}");
    }
    assert!(a == b, "the two traces differ");
}

/// The README's main command works: `demo` answers its question, scores it and draws the run.
#[test]
fn the_demo_runs_and_draws_the_run() {
    let dir = std::env::temp_dir().join(format!("enm-demo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (png, trace) = (dir.join("demo.png"), dir.join("trace.jsonl"));
    let out = std::process::Command::new(binary())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "demo",
            "--out",
            &png.display().to_string(),
            "--trace",
            &trace.display().to_string(),
        ])
        .output()
        .expect("demo runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "demo failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The scripted agent on the smoke corpus's object-reference question: ground both phrases,
    // look from close by, publish; then the score as `eval` gives it.
    for step in [">>> ground", ">>> drive_to", ">>> publish"] {
        assert!(stdout.contains(step), "{step} missing:\n{stdout}");
    }
    assert!(stdout.contains("\"sent\":\"marker\""), "{stdout}");
    assert!(stdout.contains("ended: Agent"), "{stdout}");
    assert!(stdout.contains("score: 3D IoU"), "{stdout}");
    let img = image::open(&png).expect("a PNG");
    assert!(img.width() > 100 && img.height() > 100);
}

#[test]
fn nav_status_shows_the_platform_and_what_it_delivered() {
    runtime().block_on(async {
        let s = serve_sim("flat.json", &[]).await;
        let resources = s.client.list_all_resources().await.expect("resources/list");
        let uris: Vec<String> = resources.iter().map(|r| r.uri.to_string()).collect();
        assert!(uris.contains(&"nav://status".to_string()), "{uris:?}");
        let r = s
            .call("ground", json!({ "phrase": "chair" }))
            .await
            .expect("ground");
        assert!(!is_error(&r), "{r:?}");
        let status = s.read_json("nav://status").await.expect("nav://status");
        assert_eq!(status["read_only"], json!(false), "{status}");
        assert!(
            status["received"]["scans"].as_u64().unwrap_or(0) > 0,
            "{status}"
        );
        assert!(
            status["received"]["images"].as_u64().unwrap_or(0) > 0,
            "{status}"
        );
        assert!(status["pose"].is_object(), "{status}");
        // The simulator renders on demand: it has no topics to be stale.
        assert_eq!(status["topics"], json!([]), "{status}");
        s.shutdown().await.ok();
    });
}
