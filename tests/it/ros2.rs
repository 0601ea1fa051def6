//! ROS 2 over DDS, for real: `sim ros` (the simulator as a ROS 2 node) and the server's
//! `RosPlatform` as separate participants in one private network namespace (`netns`: only `lo`;
//! invariant 7). Each test uses its own ROS domain.
//!
//! - `ground_nearest_drive_publish_over_dds`: `sim vlm` + `sim ros` + `serve --ros`, driven
//!   through MCP: ground -> nearest -> drive_to -> publish ends with the expected Marker received
//!   by `sim ros` on `/selected_object_marker`, and the robot moved.
//! - `platform_over_dds_questions_and_staleness`: the platform in-process (this test binary
//!   re-run inside the namespace) against `sim ros --question Q --camera-until-s T`: every topic
//!   arrives and decodes, the 1 Hz question repeats start one question, and the camera turns
//!   `Stale` once it stops (and before its first image, on a node that never publishes it).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::common::*;
use crate::netns;
use embodied_nav_mcp::contract::SensorPayload;
use embodied_nav_mcp::contract::platform::{Platform, PlatformError, Sensor};
use embodied_nav_mcp::eval::client::SpawnedServer;
use embodied_nav_mcp::platform::params::RosParams;
use embodied_nav_mcp::platform::ros2::RosPlatform;

/// Set by the outer test for the inner one, which must only ever run inside the namespace.
const INNER: &str = "EMBODIED_NAV_TEST_INSIDE_NETNS";

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ros2_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn answers(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn tail(path: &Path) -> String {
    let b = std::fs::read(path).unwrap_or_default();
    let n = b.len().saturating_sub(4000);
    String::from_utf8_lossy(&b[n..]).into_owned()
}

/// The namespace script: the sim VLM and `sim ros` in the background, then `serve --ros` in the
/// foreground on the script's stdio (the MCP channel); when serve exits the others are stopped.
const E2E_SCRIPT: &str = r#"
BIN=$1; SCENE=$2; DIR=$3; CONF=$4
"$BIN" sim vlm --scene "$SCENE" --exact >/dev/null 2>"$DIR/vlm.err" &
VLM=$!
i=0
until grep -q 'http://' "$DIR/vlm.err" 2>/dev/null; do
  i=$((i+1)); [ $i -gt 300 ] && { echo "no sim vlm" >&2; kill $VLM; exit 98; }
  sleep 0.1
done
URL=$(grep -o 'http://[^ ]*' "$DIR/vlm.err" | head -n 1)
"$BIN" sim ros --scene "$SCENE" --domain-id 37 --answers "$DIR/answers.jsonl" \
  --record "$DIR/sim.mcap" --record-camera-every 4 >/dev/null 2>"$DIR/sim.err" &
SIM=$!
"$BIN" serve --ros --config "$CONF" --vlm-base-url "$URL" --record "$DIR/serve.mcap" 2>"$DIR/serve.err"
RC=$?
kill $SIM; wait $SIM
kill $VLM; wait $VLM
exit $RC
"#;

#[test]
fn ground_nearest_drive_publish_over_dds() {
    let dir = scratch("e2e");
    let conf = dir.join("ros.toml");
    std::fs::write(&conf, "[ros]\ndomain_id = 37\n").expect("config");
    let cmd = netns::script(
        E2E_SCRIPT,
        &[
            binary().to_str().expect("utf-8 path"),
            &fixture("flat.json"),
            dir.to_str().expect("utf-8 path"),
            conf.to_str().expect("utf-8 path"),
        ],
    );
    let program = PathBuf::from(cmd.get_program());
    let args: Vec<String> = cmd
        .get_args()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let logs = || {
        format!(
            "--- serve\n{}\n--- sim ros\n{}",
            tail(&dir.join("serve.err")),
            tail(&dir.join("sim.err"))
        )
    };
    let (published, drive) = runtime().block_on(async {
        let s = tokio::time::timeout(
            Duration::from_secs(120),
            SpawnedServer::launch(&program, &args),
        )
        .await
        .expect("hang guard: server start")
        .expect("server launches");
        let call = |tool: &'static str, args: Value| {
            let s = &s;
            async move {
                tokio::time::timeout(Duration::from_secs(240), s.call(tool, args))
                    .await
                    .unwrap_or_else(|_| panic!("hang guard: {tool}"))
                    .unwrap_or_else(|e| panic!("{tool}: {e}"))
            }
        };
        // The first image or scan may still be on its way (sim ros renders at 2 Hz): the server
        // says `no_camera_frame` / `no_scan`, and a client waits and asks again, as the hint says.
        let mut chairs = call("ground", json!({"phrase": "chair"})).await;
        for _ in 0..60 {
            if !["no_camera_frame", "no_scan"].contains(&code(&chairs).as_str()) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(500)).await;
            chairs = call("ground", json!({"phrase": "chair"})).await;
        }
        assert!(!is_error(&chairs), "{chairs:?}\n{}", logs());
        let tables = call("ground", json!({"phrase": "table"})).await;
        assert!(!is_error(&tables), "{tables:?}\n{}", logs());
        let chair_handles = candidates(&structured(&chairs), "chair");
        assert!(!chair_handles.is_empty(), "{chairs:?}");
        let table = candidates(&structured(&tables), "table")
            .into_iter()
            .next()
            .expect("a table");
        let nearest = call(
            "nearest",
            json!({"candidates": chair_handles, "anchor": table}),
        )
        .await;
        assert!(!is_error(&nearest), "{nearest:?}");
        let answer = structured(&nearest)["handle"]
            .as_str()
            .expect("handle")
            .to_string();
        let drive = call("drive_to", json!({"handle": answer})).await;
        assert!(!is_error(&drive), "{drive:?}\n{}", logs());
        let publish = call("publish", json!({"handles": [answer]})).await;
        assert!(!is_error(&publish), "{publish:?}\n{}", logs());
        let published = structured(&publish);
        // Give the reliable marker a moment on the wire before serve (and then sim ros) stop:
        // wait until sim ros has written it (hang guard 20 s).
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline
            && !answers(&dir.join("answers.jsonl"))
                .iter()
                .any(|a| a["kind"] == "marker")
        {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        s.shutdown().await.ok();
        (published, structured(&drive))
    });

    let got = answers(&dir.join("answers.jsonl"));
    let markers: Vec<&Value> = got.iter().filter(|a| a["kind"] == "marker").collect();
    assert_eq!(markers.len(), 1, "{got:?}\n{}", logs());
    let m = markers[0];
    let handle = published["handle"].as_str().expect("published handle");
    let number: i64 = handle.trim_start_matches("obj_").parse().expect("obj_N");
    assert_eq!(m["id"].as_i64(), Some(number), "{m} vs {published}");
    assert_eq!(m["ns"], published["label"], "{m} vs {published}");
    assert!(
        m["ns"].as_str().is_some_and(|l| l.ends_with("chair")),
        "{m}"
    );
    assert_eq!(m["frame_id"], "map");
    let b = box_of(&published["box"]).expect("published box");
    let c = &m["centre"];
    for (i, want) in [b.centre.x, b.centre.y, b.centre.z].iter().enumerate() {
        let v = c[i].as_f64().expect("centre");
        // The result shows millimetres; the marker carries the full value.
        assert!((v - want).abs() <= 1e-3, "centre {c} vs {b:?}");
    }
    // The robot moved: sim ros received at least one waypoint, and its pose at exit is away from
    // the pose it had when the first one came.
    let waypoints = got.iter().filter(|a| a["kind"] == "waypoint").count();
    assert!(waypoints >= 1, "{got:?}");
    let poses: Vec<&Value> = got.iter().filter(|a| a["kind"] == "pose").collect();
    let first = poses.first().expect("a pose line");
    let last = poses.last().expect("the exit pose");
    assert_eq!(last["why"], "exit", "{got:?}");
    let moved = ((last["x"].as_f64().unwrap_or(0.0) - first["x"].as_f64().unwrap_or(0.0)).powi(2)
        + (last["y"].as_f64().unwrap_or(0.0) - first["y"].as_f64().unwrap_or(0.0)).powi(2))
    .sqrt();
    assert!(moved > 0.5, "moved {moved} m; {got:?}; drive {drive}");
    assert!(
        ["arrived", "moved"].contains(&drive["status"].as_str().unwrap_or("")),
        "{drive}"
    );
    recordings_of_both_sides(&dir, waypoints);
    std::fs::remove_dir_all(&dir).ok();
}

/// `sim ros --record` and `serve --ros --record` of the session above: the simulator's file has
/// its clock, every sensor topic and the three outputs it received; the server's has what it
/// received, the waypoints and the marker it sent, and the trace of the four tool calls.
fn recordings_of_both_sides(dir: &Path, waypoints_received: usize) {
    use embodied_nav_mcp::platform::record::TRACE_TOPIC;
    use embodied_nav_mcp::platform::replay::Bag;
    let count = |bag: &Bag, topic: &str| bag.topics().get(topic).map(|(_, n)| *n).unwrap_or(0);
    let sim = Bag::open(dir.join("sim.mcap")).expect("sim ros --record wrote an MCAP file");
    assert!(sim.warnings().is_empty(), "{:?}", sim.warnings());
    for topic in [
        "/clock",
        "/camera/image",
        "/registered_scan",
        "/terrain_map",
        "/traversable_area",
        "/state_estimation",
    ] {
        assert!(
            count(&sim, topic) > 0,
            "sim.mcap has no {topic}: {:?}",
            sim.topics()
        );
    }
    assert!(
        count(&sim, "/state_estimation") > 10 * count(&sim, "/camera/image"),
        "odometry at 50 Hz, the camera at 2 Hz kept one in 4: {:?}",
        sim.topics()
    );
    assert_eq!(
        count(&sim, "/selected_object_marker"),
        1,
        "{:?}",
        sim.topics()
    );
    assert_eq!(
        count(&sim, "/way_point_with_heading") as usize,
        waypoints_received,
        "{:?}",
        sim.topics()
    );
    let serve = Bag::open(dir.join("serve.mcap")).expect("serve --ros --record wrote an MCAP file");
    assert!(serve.warnings().is_empty(), "{:?}", serve.warnings());
    for topic in ["/camera/image", "/registered_scan", "/state_estimation"] {
        assert!(
            count(&serve, topic) > 0,
            "serve.mcap has no {topic}: {:?}",
            serve.topics()
        );
    }
    assert_eq!(
        count(&serve, "/selected_object_marker"),
        1,
        "{:?}",
        serve.topics()
    );
    assert!(
        count(&serve, "/way_point_with_heading") >= 1,
        "{:?}",
        serve.topics()
    );
    let calls: Vec<String> = serve
        .messages()
        .iter()
        .filter(|m| m.topic == TRACE_TOPIC)
        .filter_map(|m| serde_json::from_slice::<Value>(&m.data).ok())
        .filter(|v| v["kind"] == "call")
        .filter_map(|v| v["body"]["tool"].as_str().map(String::from))
        .collect();
    for tool in ["ground", "nearest", "drive_to", "publish"] {
        assert!(
            calls.iter().any(|c| c == tool),
            "{tool} in the trace: {calls:?}"
        );
    }
}

const INNER_SCRIPT: &str = r#"
BIN=$1; SCENE=$2; DIR=$3; TEST=$4
"$BIN" sim ros --scene "$SCENE" --domain-id 38 --question "Find the chair closest to the table." \
  --camera-until-s 3 >/dev/null 2>"$DIR/sim.err" &
SIM=$!
"$BIN" sim ros --scene "$SCENE" --domain-id 39 --camera-until-s 0 >/dev/null 2>"$DIR/sim2.err" &
SIM2=$!
EMBODIED_NAV_TEST_INSIDE_NETNS=1 "$TEST" --exact ros2::inner_platform_over_dds --ignored --nocapture
RC=$?
kill $SIM $SIM2; wait $SIM $SIM2
exit $RC
"#;

#[test]
fn platform_over_dds_questions_and_staleness() {
    let dir = scratch("inner");
    let me = std::env::current_exe().expect("test binary");
    let out = netns::script(
        INNER_SCRIPT,
        &[
            binary().to_str().expect("utf-8 path"),
            &fixture("flat.json"),
            dir.to_str().expect("utf-8 path"),
            me.to_str().expect("utf-8 path"),
        ],
    )
    .output()
    .expect("run the inner test in a namespace");
    let text = format!(
        "{}\n{}\n--- sim ros\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
        tail(&dir.join("sim.err"))
    );
    assert!(out.status.success(), "{text}");
    // The inner test really ran (and was not filtered out).
    assert!(text.contains("1 passed"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Poll `f` every 50 ms until it returns Some, at most `limit` (a hang guard, not a timing claim).
fn wait_for<T>(limit: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if Instant::now() > deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
#[ignore = "run by platform_over_dds_questions_and_staleness inside a network namespace"]
fn inner_platform_over_dds() {
    if std::env::var_os(INNER).is_none() {
        eprintln!("skipped: runs only inside the namespace its outer test makes");
        return;
    }
    let params = RosParams {
        domain_id: Some(38),
        ..RosParams::default()
    };
    let mut p = RosPlatform::connect(&params, None).expect("connect");
    assert!(p.now_ns() > 0, "odometry came: ROS time runs");

    // Every topic arrives and decodes.
    let topics = wait_for(Duration::from_secs(60), || {
        let t = p.topics();
        let names = [
            &params.camera_topic,
            &params.scan_topic,
            &params.terrain_topic,
            &params.traversable_topic,
            &params.odometry_topic,
        ];
        names
            .iter()
            .all(|n| t.iter().any(|s| &&s.topic == n && s.messages > 0))
            .then_some(t)
    })
    .unwrap_or_else(|| panic!("every topic: {:?}", p.topics()));
    // Nothing failed to decode. Allowed: `overflow` (nobody drained yet) and `no_pose` (a frame
    // stamped before the first odometry this participant received: discovery takes a moment).
    for t in &topics {
        for (reason, n) in &t.drops {
            assert!(
                *n == 0 || ["overflow", "no_pose"].contains(&reason.as_str()),
                "{t:?}"
            );
        }
    }
    let image = p.capture_image().expect("an image");
    match &image.payload {
        SensorPayload::Image(i) => {
            assert_eq!((i.width, i.height), (1920, 640));
            assert_eq!(i.rgb.len(), 1920 * 640 * 3);
        }
        other => panic!("not an image: {other:?}"),
    }
    let frames = p.drain_frames();
    assert!(
        frames
            .iter()
            .any(|f| matches!(f.payload, SensorPayload::Scan(ref s) if !s.points.is_empty())),
        "a scan with points"
    );
    assert!(frames.windows(2).all(|w| w[0].stamp_ns <= w[1].stamp_ns));

    // The question repeats at 1 Hz: one question, once.
    let q = wait_for(Duration::from_secs(30), || p.poll_question()).expect("a question");
    assert_eq!(q, "Find the chair closest to the table.");
    let t0 = p.now_ns();
    p.advance(2_500_000_000);
    assert!(p.now_ns() >= t0 + 2_500_000_000);
    assert_eq!(p.poll_question(), None, "a repeat is not a new question");
    let question_topic = p
        .topics()
        .into_iter()
        .find(|t| t.topic == params.question_topic);
    if let Some(t) = question_topic {
        assert!(t.messages >= 2, "{t:?}");
    }

    // The camera stops at 3 s of sim time: the platform says so, naming the topic.
    let stale = wait_for(Duration::from_secs(60), || {
        p.check_fresh(Sensor::Camera).err()
    })
    .expect("the camera goes stale");
    match stale {
        PlatformError::Stale {
            topic,
            age_s,
            limit_s,
        } => {
            assert_eq!(topic, params.camera_topic);
            assert_eq!(limit_s, params.camera_stale_s);
            assert!(age_s.is_some_and(|a| a > limit_s), "{age_s:?}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        p.check_fresh(Sensor::Odometry),
        Ok(()),
        "odometry still flows"
    );
    drop(p);

    // A node that never publishes the camera: stale from the start, "never received".
    let params = RosParams {
        domain_id: Some(39),
        ..RosParams::default()
    };
    let p = RosPlatform::connect(&params, None).expect("connect");
    wait_for(Duration::from_secs(30), || {
        p.check_fresh(Sensor::Odometry).ok()
    })
    .expect("odometry on the second node");
    match p.check_fresh(Sensor::Camera) {
        Err(PlatformError::Stale { topic, age_s, .. }) => {
            assert_eq!(topic, params.camera_topic);
            assert_eq!(age_s, None);
        }
        other => panic!("{other:?}"),
    }
}
