//! Our ROS 2 backend against a real rclpy node (issue #15): both directions, values asserted.
//!
//! In one private namespace ([`super::netns`]): `tests/python/ros2_peer.py` (rclpy from the jazzy
//! wheels, Fast DDS) publishes odometry, a PCL-padded XYZI scan and a bgr8 image at the
//! challenge's topic names, and the library's `RosPlatform` (the test binary re-runs itself
//! inside the namespace as the ignored test [`platform_child`], configured through `RosParams`
//! exactly as `serve --ros` is) receives them, then publishes a Pose2D waypoint, a Marker and an
//! Int32 that the peer prints as it receives them.
//!
//! Asserted: the platform's `topics()` counts messages on all three topics; the decoded image has
//! the size sent and its pixels in RGB order (the peer's bgr8 pattern is known); every scan frame
//! has exactly the points sent; frames carry the pose the peer's odometry gave; the peer receives
//! the waypoint, marker and count with the values sent.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use super::netns;
use super::ros2_isolation::{Scratch, output_within, python_script, ros_python, tail};

use embodied_nav_mcp::contract::{Marker, Platform, Pose2D, SensorPayload};
use embodied_nav_mcp::geometry::{OrientedBox, Vec3};
use embodied_nav_mcp::platform::params::RosParams;
use embodied_nav_mcp::platform::ros2::RosPlatform;

/// The peer's settings, shared by the parent (to assert) and the script (to run it).
const WIDTH: u32 = 480;
const HEIGHT: u32 = 160;
const SCAN_POINTS: usize = 1000;
/// Where the peer's odometry puts the sensor (x, y, z, yaw): frames must carry this pose.
const POSE: [f64; 4] = [2.0, 1.0, 0.75, 0.5];
/// What the platform sends back.
const WAYPOINT: Pose2D = Pose2D {
    x: 1.25,
    y: -0.5,
    theta: 0.3,
};
const COUNT: i32 = 3;

/// Hang guards (never timed assertions): the child gives up after this, the parent kills after
/// a little more.
const CHILD_LIMIT: Duration = Duration::from_secs(60);
const RUN_LIMIT: Duration = Duration::from_secs(120);

fn marker() -> Marker {
    Marker {
        ns: "chair".into(),
        id: 7,
        bbox: OrientedBox::new(Vec3::new(3.0, -1.0, 0.45), Vec3::new(0.6, 0.5, 0.9), 0.25),
    }
}

const SCRIPT: &str = r#"
py="$1"; peer="$2"; dir="$3"; shift 3
"$py" "$peer" --duration-s 90 --report-every-s 0 --odom-hz 100 --scan-hz 5 --camera-hz 5 \
  --width 480 --height 160 --scan-points 1000 --x0 2.0 --y0 1.0 --yaw 0.5 \
  > "$dir/peer.jsonl" 2> "$dir/peer.err" &
p=$!
"$@"
rc=$?
kill -TERM $p 2>/dev/null
wait $p
exit $rc
"#;

/// What a namespace run left: the child's JSON report, the peer's JSON lines, and a context
/// string (every log's tail) for failure messages.
struct Run {
    child: Value,
    peer_out: String,
    context: String,
}

/// Run `script` (the peer in the background, then the child: this test binary re-run with the
/// ignored test `child` inside the namespace) on DDS domain `domain`; the child writes `report`.
/// `None` when the ROS 2 venv is unset (the caller says so and skips).
fn run_with_peer(script: &str, child: &str, domain: &str, tag: &str, report: &str) -> Option<Run> {
    let py = ros_python()?;
    let scratch = Scratch::new(tag);
    let dir = scratch.0.to_string_lossy().to_string();
    let peer = python_script("ros2_peer.py");
    let me = std::env::current_exe().expect("test binary path");
    let me = me.to_string_lossy().to_string();
    let mut cmd = netns::script(
        script,
        &[
            &py,
            &peer,
            &dir,
            &me,
            child,
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ],
    );
    cmd.env("ROS_DOMAIN_ID", domain)
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env("EMBODIED_NAV_CHILD_DIR", &dir)
        .env(
            "RUST_LOG",
            std::env::var("RUST_LOG").unwrap_or_else(|_| "warn,rustdds=off".into()),
        );
    let (out, killed) = output_within(cmd, RUN_LIMIT);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let peer_out = scratch.read("peer.jsonl");
    let child = scratch.read(report);
    let context = format!(
        "status {} (killed by the hang guard: {killed})\n--- child ---\n{child}\n--- peer ---\n{}\n--- peer stderr ---\n{}\n--- stderr ---\n{}",
        out.status,
        tail(&peer_out, 3000),
        tail(&scratch.read("peer.err"), 2000),
        tail(&stderr, 4000)
    );
    assert!(!killed && out.status.success(), "{context}");
    let child: Value = serde_json::from_str(&child).unwrap_or_else(|e| panic!("{e}\n{context}"));
    Some(Run {
        child,
        peer_out,
        context,
    })
}

const SKIP: &str = "skipping ros2_rclpy: EMBODIED_NAV_ROS_PYTHON is unset (scripts/test.sh sets it to a venv with the ROS 2 wheels)";

#[test]
fn rclpy_and_ros_platform_exchange_sensors_and_outputs_both_ways() {
    let Some(Run {
        child,
        peer_out,
        context,
    }) = run_with_peer(
        SCRIPT,
        "ros2_rclpy::platform_child",
        "71",
        "rclpy",
        "child.json",
    )
    else {
        eprintln!("{SKIP}");
        return;
    };
    eprintln!("platform side: {child}");

    // Server side: all three topics counted, the image and the clouds as sent.
    for topic in ["/camera/image", "/registered_scan", "/state_estimation"] {
        let n = child["topics"][topic]["messages"].as_u64().unwrap_or(0);
        assert!(n > 0, "no messages counted on {topic}\n{context}");
        let drops = &child["topics"][topic]["drops"];
        assert!(
            drops.as_object().is_none_or(|d| d.is_empty()),
            "{topic} dropped {drops}\n{context}"
        );
    }
    assert!(
        child["frames"]["image"].as_u64().unwrap_or(0) > 0,
        "{context}"
    );
    assert!(
        child["frames"]["scan"].as_u64().unwrap_or(0) > 0,
        "{context}"
    );
    assert!(
        child["frames"]["odometry"].as_u64().unwrap_or(0) > 0,
        "{context}"
    );
    assert_eq!(child["image"]["size"], json!([WIDTH, HEIGHT]), "{context}");
    // The peer's bgr8 pattern: blue ramps 0..255 along u, green 200 on odd rows, red 40.
    assert_eq!(
        child["image"]["rgb_last_column_row_1"],
        json!([40, 200, 255]),
        "{context}"
    );
    assert_eq!(
        child["image"]["rgb_first_column_row_0"],
        json!([40, 0, 0]),
        "{context}"
    );
    let sizes: Vec<u64> = child["scan_sizes"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_u64).collect())
        .unwrap_or_default();
    assert!(!sizes.is_empty(), "{context}");
    assert!(
        sizes.iter().all(|&n| n == SCAN_POINTS as u64),
        "every scan has the {SCAN_POINTS} points sent: {sizes:?}"
    );
    let pose = child["image"]["pose"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(pose.len(), 4, "{context}");
    for (got, want) in pose.iter().zip(POSE) {
        let got = got.as_f64().unwrap_or(f64::NAN);
        assert!((got - want).abs() < 1e-6, "image pose {pose:?} != {POSE:?}");
    }

    // Robot side: the peer received what the platform published, values as sent.
    let received: Vec<Value> = peer_out
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|v| v["event"] == "received")
        .collect();
    let first = |topic: &str| {
        received
            .iter()
            .find(|v| v["topic"] == topic)
            .cloned()
            .unwrap_or_else(|| panic!("the peer never received {topic}\n{context}"))
    };
    let w = first("/way_point_with_heading");
    assert_eq!(
        (w["x"].as_f64(), w["y"].as_f64(), w["theta"].as_f64()),
        (Some(WAYPOINT.x), Some(WAYPOINT.y), Some(WAYPOINT.theta)),
        "{w}"
    );
    let m = first("/selected_object_marker");
    let b = marker().bbox;
    assert_eq!(m["ns"], "chair", "{m}");
    assert_eq!(m["id"], 7, "{m}");
    assert_eq!(m["frame_id"], "map", "{m}");
    assert_eq!(m["type"], 1, "CUBE: {m}");
    assert_eq!(m["action"], 0, "ADD: {m}");
    let close = |v: &Value, want: [f64; 3]| {
        v.as_array().is_some_and(|a| {
            a.len() == 3
                && a.iter()
                    .zip(want)
                    .all(|(g, w)| (g.as_f64().unwrap_or(f64::NAN) - w).abs() < 1e-9)
        })
    };
    assert!(
        close(&m["position"], [b.centre.x, b.centre.y, b.centre.z]),
        "{m}"
    );
    assert!(close(&m["scale"], [b.size.x, b.size.y, b.size.z]), "{m}");
    assert!(
        (m["yaw"].as_f64().unwrap_or(f64::NAN) - b.yaw_rad).abs() < 1e-9,
        "{m}"
    );
    let c = first("/numerical_response");
    assert_eq!(c["data"], COUNT, "{c}");
}

/// The platform side, run by the test above inside its namespace (ignored on its own: without
/// `EMBODIED_NAV_CHILD_DIR` it says so and returns).
#[test]
#[ignore = "the child half of ros2_rclpy::rclpy_and_ros_platform_exchange_sensors_and_outputs_both_ways, run inside its namespace"]
fn platform_child() {
    let Some(dir) = std::env::var_os("EMBODIED_NAV_CHILD_DIR") else {
        eprintln!("platform_child runs inside the namespace of its parent test only");
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .try_init();
    let domain: u16 = std::env::var("ROS_DOMAIN_ID")
        .ok()
        .and_then(|s| s.parse().ok())
        .expect("the parent sets ROS_DOMAIN_ID");
    let params = RosParams {
        domain_id: Some(domain),
        ..RosParams::default()
    };
    let mut platform = RosPlatform::connect(&params, None).expect("RosPlatform::connect");
    let start = Instant::now();
    let mut frames: BTreeMap<&str, u64> = BTreeMap::new();
    let mut scan_sizes: Vec<usize> = Vec::new();
    let mut image = Value::Null;
    let mut sent_at: Option<Instant> = None;
    let mut sends = 0u32;
    let peer_got = |topic: &str| {
        std::fs::read_to_string(dir.join("peer.jsonl")).is_ok_and(|t| {
            t.lines()
                .filter_map(|l| serde_json::from_str::<Value>(l).ok())
                .any(|v| v["event"] == "received" && v["topic"] == topic)
        })
    };
    let outputs = [
        "/way_point_with_heading",
        "/selected_object_marker",
        "/numerical_response",
    ];
    while start.elapsed() < CHILD_LIMIT {
        platform.advance(50_000_000);
        for f in platform.drain_frames() {
            let kind = match &f.payload {
                SensorPayload::Image(img) => {
                    if image.is_null() && img.width > 0 && img.height > 1 {
                        let px = |u: u32, v: u32| {
                            let i = 3 * (v * img.width + u) as usize;
                            img.rgb.get(i..i + 3).map(<[u8]>::to_vec)
                        };
                        image = json!({
                            "size": [img.width, img.height],
                            "rgb_last_column_row_1": px(img.width - 1, 1),
                            "rgb_first_column_row_0": px(0, 0),
                            "pose": [f.pose.x, f.pose.y, f.pose.z, f.pose.yaw_rad],
                            "stamp_ns": f.stamp_ns,
                        });
                    }
                    "image"
                }
                SensorPayload::Scan(s) => {
                    scan_sizes.push(s.points.len());
                    "scan"
                }
                SensorPayload::Terrain(_) => "terrain",
                SensorPayload::Traversable(_) => "traversable",
                SensorPayload::Odometry(_) => "odometry",
            };
            *frames.entry(kind).or_default() += 1;
        }
        let have_all = ["image", "scan", "odometry"]
            .iter()
            .all(|k| frames.get(k).is_some_and(|&n| n > 0));
        if !have_all {
            continue;
        }
        if outputs.iter().all(|t| peer_got(t)) {
            break;
        }
        // Reliable writers, but the peer's readers may match a moment after ours: repeat every
        // half second until the peer has printed all three.
        if sent_at.is_none_or(|t| t.elapsed() > Duration::from_millis(500)) {
            platform.send_waypoint(WAYPOINT).expect("send_waypoint");
            platform.send_marker(marker()).expect("send_marker");
            platform.send_count(COUNT).expect("send_count");
            sent_at = Some(Instant::now());
            sends += 1;
        }
    }
    let topics: serde_json::Map<String, Value> = platform
        .topics()
        .into_iter()
        .map(|t| {
            (
                t.topic.clone(),
                json!({ "messages": t.messages, "rate_hz": t.rate_hz, "drops": t.drops }),
            )
        })
        .collect();
    let report = json!({
        "frames": frames,
        "scan_sizes": scan_sizes,
        "image": image,
        "topics": topics,
        "sends": sends,
        "elapsed_s": start.elapsed().as_secs_f64(),
    });
    std::fs::write(dir.join("child.json"), report.to_string()).expect("write child.json");
}

/// Figures for `scripts/ros_figures.sh` (docs/ros2-figures.md), run by that script inside its
/// namespace beside `ros2_peer.py --stamp-clock realtime` at the challenge's rates. Not a test:
/// it asserts nothing but that frames came; it writes `figures.json` to `EMBODIED_NAV_CHILD_DIR`:
/// - discovery: first message per topic, s after `EMBODIED_NAV_FIG_T0_NS` (CLOCK_REALTIME ns when
///   the script started the processes) and after `RosPlatform::connect` returned;
/// - latency: per frame kind, publish stamp (the peer stamps with CLOCK_REALTIME at publish) to
///   the frame folded into a `WorldState` (drained every `EMBODIED_NAV_FIG_POLL_MS`, default 5);
///   percentiles in ms;
/// - cpu: this process's threads (`/proc/self/task/*/stat` utime+stime) over the measuring
///   window, by thread name, in % of one core (`EMBODIED_NAV_FIG_CLK_TCK`, default 100).
#[test]
#[ignore = "figures for scripts/ros_figures.sh, run inside its namespace"]
fn figures_child() {
    use embodied_nav_mcp::world::state::{StateParams, WorldState};

    let Some(dir) = std::env::var_os("EMBODIED_NAV_CHILD_DIR") else {
        eprintln!("figures_child is run by scripts/ros_figures.sh");
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    let env_u64 = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let t0_ns = env_u64("EMBODIED_NAV_FIG_T0_NS", 0);
    let warmup_s = env_u64("EMBODIED_NAV_FIG_WARMUP_S", 5);
    let window_s = env_u64("EMBODIED_NAV_FIG_WINDOW_S", 20);
    let poll_ms = env_u64("EMBODIED_NAV_FIG_POLL_MS", 5);
    let clk_tck = env_u64("EMBODIED_NAV_FIG_CLK_TCK", 100) as f64;
    let domain: u16 = std::env::var("ROS_DOMAIN_ID")
        .ok()
        .and_then(|s| s.parse().ok())
        .expect("the script sets ROS_DOMAIN_ID");
    let real_ns = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0)
    };
    let params = RosParams {
        domain_id: Some(domain),
        ..RosParams::default()
    };
    let before_connect = real_ns();
    let mut platform = RosPlatform::connect(&params, None).expect("RosPlatform::connect");
    let connected = real_ns();
    let mut world = WorldState::new(StateParams::default());
    let mut first: BTreeMap<&str, u64> = BTreeMap::new();
    let mut lat: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut ingest_us: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
    let start = Instant::now();
    let mut cpu0: Option<(Instant, BTreeMap<String, u64>)> = None;
    let mut cpu = Value::Null;
    let total = Duration::from_secs(warmup_s + window_s);
    while start.elapsed() < total + Duration::from_secs(30) {
        platform.advance(poll_ms * 1_000_000);
        for f in platform.drain_frames() {
            let kind = match &f.payload {
                SensorPayload::Image(_) => "image",
                SensorPayload::Scan(_) => "scan",
                SensorPayload::Terrain(_) => "terrain",
                SensorPayload::Traversable(_) => "traversable",
                SensorPayload::Odometry(_) => "odometry",
            };
            let stamp = f.stamp_ns;
            let t_in = Instant::now();
            world.ingest(f);
            let done = real_ns();
            first.entry(kind).or_insert(done);
            *counts.entry(kind).or_default() += 1;
            if cpu0.is_some() {
                lat.entry(kind)
                    .or_default()
                    .push(done.saturating_sub(stamp) as f64 / 1e6);
                ingest_us
                    .entry(kind)
                    .or_default()
                    .push(t_in.elapsed().as_secs_f64() * 1e6);
            }
        }
        let have_all = ["image", "scan", "terrain", "odometry"]
            .iter()
            .all(|k| first.contains_key(k));
        if cpu0.is_none() && have_all && start.elapsed() >= Duration::from_secs(warmup_s) {
            cpu0 = Some((Instant::now(), thread_ticks()));
        }
        if let Some((t, ticks0)) = &cpu0
            && t.elapsed() >= Duration::from_secs(window_s)
        {
            let secs = t.elapsed().as_secs_f64();
            let ticks1 = thread_ticks();
            let mut groups: BTreeMap<String, f64> = BTreeMap::new();
            for (name, n1) in &ticks1 {
                let n0 = ticks0.get(name).copied().unwrap_or(0);
                *groups.entry(name.clone()).or_default() +=
                    100.0 * n1.saturating_sub(n0) as f64 / clk_tck / secs;
            }
            cpu = json!({ "window_s": secs, "percent_of_one_core": groups });
            break;
        }
    }
    let pct = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            v.get(((v.len() as f64 - 1.0) * p).round() as usize)
                .copied()
                .unwrap_or(f64::NAN)
        };
        json!({ "n": v.len(), "p50": q(0.5), "p95": q(0.95), "max": q(1.0) })
    };
    let report = json!({
        "discovery_s_from_start": first.iter().map(|(k, t)| (k.to_string(), t.saturating_sub(t0_ns) as f64 / 1e9)).collect::<BTreeMap<_, _>>(),
        "discovery_s_from_connected": first.iter().map(|(k, t)| (k.to_string(), t.saturating_sub(connected) as f64 / 1e9)).collect::<BTreeMap<_, _>>(),
        "connect_s": (connected - before_connect) as f64 / 1e9,
        "latency_ms_publish_to_world": lat.iter_mut().map(|(k, v)| (k.to_string(), pct(v))).collect::<BTreeMap<_, _>>(),
        "ingest_us": ingest_us.iter_mut().map(|(k, v)| (k.to_string(), pct(v))).collect::<BTreeMap<_, _>>(),
        "frames": counts,
        "cpu": cpu,
        "topics": platform.topics().into_iter().map(|t| (t.topic.clone(), json!({"messages": t.messages, "rate_hz": t.rate_hz, "drops": t.drops}))).collect::<BTreeMap<_, _>>(),
        "poll_ms": poll_ms,
    });
    std::fs::write(dir.join("figures.json"), report.to_string()).expect("write figures.json");
    assert!(!cpu.is_null(), "the window never completed: {report}");
}

/// utime+stime ticks of this process's threads, summed by thread name (`comm`, 15 chars).
fn thread_ticks() -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    let Ok(rd) = std::fs::read_dir("/proc/self/task") else {
        return out;
    };
    for e in rd.flatten() {
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ... : comm may hold spaces, so split at the last ')'.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = stat[open + 1..close].to_string();
        let rest: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        // After the comm: state is field 3, utime 14, stime 15 (1-based) -> rest[11], rest[12].
        let ticks = rest
            .get(11)
            .and_then(|s| s.parse::<u64>().ok())
            .unwrap_or(0)
            + rest
                .get(12)
                .and_then(|s| s.parse::<u64>().ok())
                .unwrap_or(0);
        *out.entry(name).or_default() += ticks;
    }
    out
}

/// `drive_to` over DDS to an rclpy node: the navigation core on `RosPlatform` (as `serve --ros`
/// builds it, `eval::wiring::live_navigator`) drives to an object; the peer receives the Pose2D
/// waypoints `drive_to` sends, with the values the core traced as sent. The peer's robot does not
/// move, so the drive ends stalled or out of budget: what is asserted is the waypoint's path.
#[test]
fn rclpy_receives_the_pose2d_that_drive_to_sends() {
    let Some(Run {
        child,
        peer_out,
        context,
    }) = run_with_peer(
        DRIVE_SCRIPT,
        "ros2_rclpy::drive_child",
        "73",
        "rclpy-drive",
        "drive.json",
    )
    else {
        eprintln!("{SKIP}");
        return;
    };
    let sent = child["pose2d_sent"].as_array().cloned().unwrap_or_default();
    assert!(!sent.is_empty(), "drive_to sent no waypoint\n{context}");
    assert!(
        child["waypoints_sent"].as_u64().unwrap_or(0) >= 1,
        "{context}"
    );
    let received: Vec<Value> = peer_out
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|v| v["event"] == "received" && v["topic"] == "/way_point_with_heading")
        .collect();
    assert!(
        !received.is_empty(),
        "the peer received no Pose2D\n{context}"
    );
    // The first waypoint drive_to sent reached the peer with its values.
    let first = &sent[0];
    let got = &received[0];
    for k in ["x", "y", "theta"] {
        let a = first[k].as_f64().unwrap_or(f64::NAN);
        let b = got[k].as_f64().unwrap_or(f64::NAN);
        assert!(
            (a - b).abs() < 1e-9,
            "{k}: sent {a}, received {b}\n{context}"
        );
    }
    // Towards the chair (at x = 4 on the peer's floor, the robot at the origin facing +x).
    assert!(
        first["x"].as_f64().unwrap_or(0.0) > 1.0,
        "a waypoint towards the object: {first}\n{context}"
    );
}

const DRIVE_SCRIPT: &str = r#"
py="$1"; peer="$2"; dir="$3"; shift 3
"$py" "$peer" --duration-s 90 --report-every-s 0 --odom-hz 50 --scan-hz 5 --camera-hz 0 \
  --traversable-hz 1 --scan-points 200 --x0 0.0 --y0 0.0 --yaw 0.0 \
  > "$dir/peer.jsonl" 2> "$dir/peer.err" &
p=$!
"$@"
rc=$?
sleep 0.5
kill -TERM $p 2>/dev/null
wait $p
exit $rc
"#;

/// The core's half of [`rclpy_receives_the_pose2d_that_drive_to_sends`], inside its namespace.
#[test]
#[ignore = "the child half of ros2_rclpy::rclpy_receives_the_pose2d_that_drive_to_sends, run inside its namespace"]
fn drive_child() {
    use embodied_nav_mcp::config::Config;
    use embodied_nav_mcp::nav::NoControl;
    use embodied_nav_mcp::nav::trace::Trace;
    use embodied_nav_mcp::world::graph::{Observation, Provenance};
    use std::sync::{Arc, Mutex};

    let Some(dir) = std::env::var_os("EMBODIED_NAV_CHILD_DIR") else {
        eprintln!("drive_child runs inside the namespace of its parent test only");
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    let mut config = Config::default();
    config.fill_from(&|var| {
        (var == "ROS_DOMAIN_ID")
            .then(|| std::env::var_os(var))
            .flatten()
    });
    assert!(
        config.ros.domain_id.is_some(),
        "the parent sets ROS_DOMAIN_ID"
    );
    // A short drive: the peer's robot never moves, so the watch's stall ends it.
    config.drive.step_budget_s = 8.0;
    config.drive.stall_window_s = 3.0;
    let platform = RosPlatform::connect(&config.ros, None).expect("RosPlatform::connect");
    let sent = Arc::new(Mutex::new(Vec::<Value>::new()));
    let s = sent.clone();
    let trace = Trace::tap_only(Box::new(move |kind, _, event| {
        if kind == "pose2d" {
            s.lock().expect("test lock").push(event["body"].clone());
        }
    }));
    let mut nav =
        embodied_nav_mcp::eval::wiring::live_navigator(config, Box::new(platform), Some(trace))
            .expect("navigator");
    // Wait for the traversable area, a scan and odometry.
    let start = Instant::now();
    loop {
        nav.platform_mut().advance(100_000_000);
        nav.sync();
        let r = nav.world().received;
        if r.traversable > 0 && r.scans > 0 && r.odometry > 0 {
            break;
        }
        assert!(start.elapsed() < CHILD_LIMIT, "sensors never came: {r:?}");
    }
    // A chair 4 m ahead, as ground would have minted it (a measured record).
    let support: Vec<Vec3> = (0..40)
        .map(|i| {
            let a = i as f64 * 0.157;
            Vec3::new(4.0 + 0.2 * a.cos(), 0.2 * a.sin(), 0.1 + 0.02 * i as f64)
        })
        .collect();
    let now = nav.now_ns();
    let handle = nav.observe(Observation::measured(
        "chair",
        0.9,
        support,
        now,
        Provenance::Ground,
    ));
    let drive = nav
        .drive_to(&handle.to_string(), &[], &mut NoControl)
        .expect("drive_to");
    let report = json!({
        "status": format!("{:?}", drive.status),
        "waypoints_sent": drive.waypoints_sent,
        "pose2d_sent": *sent.lock().expect("test lock"),
    });
    std::fs::write(dir.join("drive.json"), report.to_string()).expect("write drive.json");
}
