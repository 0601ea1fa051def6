//! MCAP recording and replay (issue #15): a simulated session recorded through
//! `RecordingPlatform` reads back with the ROS 2 ecosystem's readers (PyPI `mcap` +
//! `mcap-ros2-support`, and `rosbags`) with the topics, types, counts and message contents the
//! session produced; it replays through `ReplayPlatform` so that `ground` returns what the live
//! session returned; and a rosbag2 folder written by rosbags' own writer and serializer
//! (`fixtures/bags/flat_rosbags`, made by `fixtures/bags/make_rosbags_bag.py`) replays and grounds
//! the expected handles.
//!
//! The recordings are made in process (`serve --sim --record` is the lead's wiring; the
//! platform underneath is the same `RecordingPlatform`). The Python readers need
//! `EMBODIED_NAV_ROS_PYTHON` (scripts/test.sh sets it); unset, that test says so and skips.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use embodied_nav_mcp::config::Config;
use embodied_nav_mcp::contract::{Platform, PlatformError, Pose2D};
use embodied_nav_mcp::geometry::OrientedBox;
use embodied_nav_mcp::geometry::iou_3d;
use embodied_nav_mcp::motion::model::NullModel;
use embodied_nav_mcp::nav::Navigator;
use embodied_nav_mcp::nav::outcome::Published;
use embodied_nav_mcp::perception::vlm_client::VlmClient;
use embodied_nav_mcp::platform::record::{Recorder, RecordingPlatform, TRACE_TOPIC};
use embodied_nav_mcp::platform::replay::{Bag, ReplayPacing, ReplayPlatform};
use embodied_nav_mcp::platform::{RecordParams, RosParams};
use embodied_nav_mcp::sim::platform::SimPlatform;
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::vlm::{SimVlm, VlmParams};
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};
use embodied_nav_mcp::world::comparative::Extreme;
use serde_json::{Value, json};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn flat() -> Scene {
    load_scene(&root().join("fixtures/scenes/flat.json")).expect("the flat fixture")
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("enm-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// The sim VLM and a client of it, as `serve --sim` wires them.
struct Vlm {
    _vlm: SimVlm,
    client: Arc<VlmClient>,
    runtime: tokio::runtime::Runtime,
}

fn vlm(scene: &Scene, config: &Config) -> Vlm {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let v = SimVlm::start(
        scene.clone(),
        VlmParams {
            seed: 3,
            face_fov_rad: config.faces.fov_rad,
            ..VlmParams::default()
        },
    )
    .expect("sim VLM");
    let client = Arc::new(VlmClient::new(config.vlm.client_config(&v.base_url())).expect("client"));
    Vlm {
        _vlm: v,
        client,
        runtime,
    }
}

/// What a session grounded and answered: the handles by name, the boxes, the answers.
#[derive(Debug, Clone, PartialEq)]
struct Outcome {
    chairs: Vec<(String, String, Option<OrientedBox>)>,
    tables: Vec<(String, String, Option<OrientedBox>)>,
    nearest: Option<String>,
    published: Option<(String, OrientedBox)>,
    count: Option<i32>,
}

impl Outcome {
    fn to_json(&self) -> Value {
        let names = |v: &[(String, String, Option<OrientedBox>)]| {
            v.iter().map(|(h, l, _)| json!([h, l])).collect::<Vec<_>>()
        };
        json!({
            "chairs": names(&self.chairs),
            "tables": names(&self.tables),
            "nearest": self.nearest,
            "published": self.published.as_ref().map(|(h, _)| h),
            "count": self.count,
        })
    }
}

/// The flow of `mcp_flow` without the drive: ground chairs and tables, the chair nearest the
/// first measured table, publish it, count the chairs.
fn session(nav: &mut Navigator, vlm: &Vlm) -> Outcome {
    let ground = |nav: &mut Navigator, phrase: &str| match vlm
        .runtime
        .block_on(nav.ground(phrase, vlm.client.as_ref()))
    {
        Ok(g) => g
            .candidates
            .iter()
            .map(|c| (c.handle.to_string(), c.label.clone(), c.bbox))
            .collect(),
        Err(e) => panic!("ground {phrase}: {e:?}"),
    };
    let chairs: Vec<(String, String, Option<OrientedBox>)> = ground(nav, "chair");
    let tables: Vec<(String, String, Option<OrientedBox>)> = ground(nav, "table");
    let chair_handles: Vec<String> = chairs
        .iter()
        .filter(|c| c.1.contains("chair"))
        .map(|c| c.0.clone())
        .collect();
    let table = tables
        .iter()
        .find(|t| t.1.contains("table") && t.2.is_some())
        .map(|t| t.0.clone());
    let nearest =
        table.as_ref().and_then(
            |t| match nav.comparative(&chair_handles, t, Extreme::Nearest) {
                Ok(c) => Some(c.handle.to_string()),
                Err(e) => {
                    eprintln!("nearest: {e:?}");
                    None
                }
            },
        );
    let published = nearest.as_ref().and_then(|h| match nav.publish_object(h) {
        Ok(Published::Marker { handle, bbox, .. }) => Some((handle.to_string(), bbox)),
        other => {
            eprintln!("publish: {other:?}");
            None
        }
    });
    let count = match nav.publish_count(&chair_handles) {
        Ok(Published::Count { count, .. }) => Some(count),
        other => {
            eprintln!("count: {other:?}");
            None
        }
    };
    Outcome {
        chairs,
        tables,
        nearest,
        published,
        count,
    }
}

/// Record the session on the flat into `path`: one second of sensors, a waypoint and a
/// second more, the session, a trace line.
fn record(path: &Path, params: &RecordParams) -> (Outcome, Recorder) {
    let scene = flat();
    let config = Config::default();
    let v = vlm(&scene, &config);
    let (sx, sy) = (scene.spawn.x, scene.spawn.y);
    let recorder = Recorder::create(path, params).expect("recorder");
    let ros = RosParams::default();
    let platform = RecordingPlatform::new(
        SimPlatform::new(SimWorld::new(scene, WorldParams::default())),
        recorder.clone(),
        &ros,
    );
    let mut nav = Navigator::new(config, Box::new(platform), Box::new(NullModel), None);
    nav.platform_mut().advance(1_000_000_000);
    nav.sync();
    nav.platform_mut()
        .send_waypoint(Pose2D {
            x: sx + 0.3,
            y: sy,
            theta: 0.0,
        })
        .expect("the simulator takes a waypoint");
    nav.platform_mut().advance(1_000_000_000);
    nav.sync();
    let out = session(&mut nav, &v);
    eprintln!("live session: {}", out.to_json());
    recorder.json(
        TRACE_TOPIC,
        nav.now_ns(),
        &json!({"tool": "ground", "phrase": "chair", "outcome": out.to_json()}),
    );
    drop(nav);
    recorder.finish().expect("finish");
    (out, recorder)
}

/// Replay `path` through a navigator and run the same session (without the waypoint).
fn replay(path: &Path) -> (Outcome, Vec<embodied_nav_mcp::contract::TopicStatus>) {
    let scene = flat();
    let config = Config::default();
    let v = vlm(&scene, &config);
    let mut platform =
        ReplayPlatform::open(path, &RosParams::default(), ReplayPacing::Lockstep).expect("open");
    assert!(platform.read_only());
    assert_eq!(
        platform.send_waypoint(Pose2D {
            x: 0.0,
            y: 0.0,
            theta: 0.0
        }),
        Err(PlatformError::ReadOnly)
    );
    let topics = platform.topics();
    let mut nav = Navigator::new(config, Box::new(platform), Box::new(NullModel), None);
    let out = session(&mut nav, &v);
    (out, topics)
}

fn close(a: &Option<OrientedBox>, b: &Option<OrientedBox>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => {
            (a.centre - b.centre).norm() < 0.01 && (a.size - b.size).norm() < 0.01
        }
        (None, None) => true,
        _ => false,
    }
}

fn assert_same(live: &Outcome, replayed: &Outcome, what: &str) {
    let names = |v: &[(String, String, Option<OrientedBox>)]| {
        v.iter()
            .map(|c| (c.0.clone(), c.1.clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        names(&live.chairs),
        names(&replayed.chairs),
        "{what}: chairs"
    );
    assert_eq!(
        names(&live.tables),
        names(&replayed.tables),
        "{what}: tables"
    );
    for (a, b) in live.chairs.iter().zip(&replayed.chairs) {
        assert!(
            close(&a.2, &b.2),
            "{what}: {} box {:?} vs {:?}",
            a.0,
            a.2,
            b.2
        );
    }
    assert_eq!(live.nearest, replayed.nearest, "{what}: nearest");
    assert_eq!(
        live.published.as_ref().map(|p| &p.0),
        replayed.published.as_ref().map(|p| &p.0),
        "{what}: published"
    );
    assert_eq!(live.count, replayed.count, "{what}: count");
}

/// The published box overlaps a ground-truth chair (as `mcp_flow` checks).
fn assert_published_a_real_chair(out: &Outcome) {
    let (_, b) = out.published.as_ref().expect("a published chair");
    let best = flat()
        .objects
        .iter()
        .filter(|o| o.label == "chair")
        .map(|o| iou_3d(b, &o.bbox()))
        .fold(0.0, f64::max);
    assert!(best > 0.25, "published box IoU {best} with the best chair");
}

#[test]
fn a_recording_reads_with_mcap_ros2_support_and_rosbags() {
    let Some(python) = std::env::var_os("EMBODIED_NAV_ROS_PYTHON") else {
        eprintln!(
            "skipping recording::a_recording_reads_...: EMBODIED_NAV_ROS_PYTHON is unset (scripts/test.sh sets it)"
        );
        return;
    };
    let path = temp("read.mcap");
    let (live, recorder) = record(&path, &RecordParams::default());
    let stats = recorder.stats();
    assert_eq!(stats.failed, 0);
    let script = root().join("tests/python/read_recording.py");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&path)
        .output()
        .expect("run read_recording.py");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "read_recording.py failed: {stderr}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    let m = &v["mcap"];
    let r = &v["rosbags"];
    assert_eq!(m["profile"], "ros2");
    assert!(
        m["library"]
            .as_str()
            .unwrap_or("")
            .starts_with("embodied-nav-mcp/"),
        "{}",
        m["library"]
    );
    // Our own reader's counts, topic by topic, against both readers'.
    let bag = Bag::open(&path).expect("our reader");
    let ours = bag.topics();
    let ros = RosParams::default();
    let expect_types = [
        (&ros.camera_topic, "sensor_msgs/msg/Image"),
        (&ros.scan_topic, "sensor_msgs/msg/PointCloud2"),
        (&ros.terrain_topic, "sensor_msgs/msg/PointCloud2"),
        (&ros.traversable_topic, "sensor_msgs/msg/PointCloud2"),
        (&ros.odometry_topic, "nav_msgs/msg/Odometry"),
        (&ros.waypoint_topic, "geometry_msgs/msg/Pose2D"),
        (&ros.marker_topic, "visualization_msgs/msg/Marker"),
        (&ros.count_topic, "std_msgs/msg/Int32"),
    ];
    for (topic, ty) in expect_types {
        let t = &m["topics"][topic.as_str()];
        assert_eq!(t["schema"], ty, "{topic}: {t}");
        assert_eq!(t["schema_encoding"], "ros2msg", "{topic}");
        assert_eq!(t["encoding"], "cdr", "{topic}");
        let n = t["count"].as_u64().unwrap_or(0);
        assert!(n > 0, "{topic}: no messages");
        assert_eq!(
            r["topics"][topic.as_str()]["count"].as_u64(),
            Some(n),
            "{topic}: rosbags"
        );
        assert_eq!(
            r["topics"][topic.as_str()]["schema"],
            ty,
            "{topic}: rosbags"
        );
        assert_eq!(
            ours.get(topic.as_str()).map(|x| x.1),
            Some(n),
            "{topic}: ours"
        );
    }
    // Two grounds: two images, each with the odometry at its stamp.
    assert_eq!(m["topics"][ros.camera_topic.as_str()]["count"], 2);
    assert_eq!(m["topics"][ros.marker_topic.as_str()]["count"], 1);
    assert_eq!(m["topics"][ros.count_topic.as_str()]["count"], 1);
    for reader in [m, r] {
        let img = &reader["first"][ros.camera_topic.as_str()];
        assert_eq!(img["width"], 1920, "{img}");
        assert_eq!(img["height"], 640);
        assert_eq!(img["encoding"], "bgr8");
        assert_eq!(img["step"], 1920 * 3);
        assert_eq!(img["data_len"], 1920 * 640 * 3);
        assert_eq!(img["frame_id"], ros.camera_frame.as_str());
        let scan = &reader["first"][ros.scan_topic.as_str()];
        assert_eq!(
            scan["fields"],
            json!([
                ["x", 0, 7, 1],
                ["y", 4, 7, 1],
                ["z", 8, 7, 1],
                ["intensity", 16, 7, 1]
            ]),
            "{scan}"
        );
        assert_eq!(scan["point_step"], 32);
        assert_eq!(scan["height"], 1);
        assert_eq!(scan["is_dense"], true);
        let width = scan["width"].as_u64().unwrap_or(0);
        assert!(width > 100, "a scan of {width} points");
        assert_eq!(scan["data_len"].as_u64(), Some(width * 32));
        assert_eq!(scan["frame_id"], ros.map_frame.as_str());
        let odo = &reader["first"][ros.odometry_topic.as_str()];
        assert_eq!(odo["frame_id"], ros.map_frame.as_str());
        assert_eq!(odo["child_frame_id"], ros.sensor_frame.as_str());
        let marker = &reader["markers"][0];
        let (handle, b) = live.published.as_ref().expect("published");
        assert_eq!(marker["type"], 1);
        assert_eq!(marker["action"], 0);
        assert_eq!(marker["frame_id"], ros.map_frame.as_str());
        assert_eq!(
            marker["id"].as_u64().map(|n| format!("obj_{n}")),
            Some(handle.clone())
        );
        let mx = marker["x"].as_f64().unwrap_or(f64::NAN);
        assert!(
            (mx - b.centre.x).abs() < 1e-6,
            "marker x {mx} vs {}",
            b.centre.x
        );
        assert_eq!(reader["counts"], json!([live.count.expect("a count")]));
        assert_eq!(reader["waypoints"].as_array().map(Vec::len), Some(1));
    }
    // The trace channel: schemaless JSON, read back as written (rosbags leaves it out: CDR only).
    let trace = &m["topics"][TRACE_TOPIC];
    assert_eq!(trace["encoding"], "json", "{trace}");
    assert_eq!(trace["schema"], "");
    assert_eq!(m["json"][TRACE_TOPIC]["outcome"], live.to_json());
}

#[test]
fn a_replay_of_the_recording_grounds_what_the_live_session_grounded() {
    let path = temp("replay.mcap");
    let (live, _) = record(&path, &RecordParams::default());
    assert!(!live.chairs.is_empty(), "the live session saw chairs");
    assert_published_a_real_chair(&live);
    let (replayed, topics) = replay(&path);
    assert_same(&live, &replayed, "our recording");
    let status = |t: &str| {
        topics
            .iter()
            .find(|s| s.topic == t)
            .unwrap_or_else(|| panic!("no status for {t}: {topics:?}"))
            .clone()
    };
    let ros = RosParams::default();
    for t in [&ros.camera_topic, &ros.scan_topic, &ros.odometry_topic] {
        let s = status(t);
        assert!(s.messages > 0, "{t}: {s:?}");
        // Nothing failed to decode or pair; odometry released at open beyond `queue_depth` is
        // dropped before the first drain (overflow), as live.
        assert!(s.drops.keys().all(|k| k == "overflow"), "{t}: {s:?}");
    }
    let s = status(&ros.camera_topic);
    // Both grounds captured at one platform time: both images are due at the replay's start.
    assert_eq!(s.messages, 2, "the images at the replay's start: {s:?}");
    assert!(s.drops.is_empty(), "{s:?}");
}

#[test]
fn the_rosbags_written_fixture_replays_and_grounds_the_expected_handles() {
    let bag = root().join("fixtures/bags/flat_rosbags");
    let expected: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("fixtures/bags/flat_expected.json"))
            .expect("fixtures/bags/flat_expected.json"),
    )
    .expect("JSON");
    // The folder's bytes are rosbags': its MCAP header names its writer.
    let files = Bag::open(&bag).expect("open the folder");
    assert_eq!(files.files().len(), 1);
    let head = std::fs::read(&files.files()[0]).expect("read");
    assert!(
        head.windows(8).take(64).any(|w| w == b"rosbags-"),
        "the fixture was not written by rosbags"
    );
    let (replayed, _) = replay(&bag);
    assert_eq!(replayed.to_json(), expected, "against the recorded session");
    assert_published_a_real_chair(&replayed);
}

#[test]
fn decimation_keeps_one_in_n_and_a_cut_short_recording_still_reads() {
    let path = temp("decimated.mcap");
    let params = RecordParams {
        scan_every: 3,
        odometry_every: 2,
        ..RecordParams::default()
    };
    let (_, recorder) = record(&path, &params);
    let full_path = temp("full.mcap");
    record(&full_path, &RecordParams::default());
    let ros = RosParams::default();
    let count = |p: &Path, t: &str| {
        Bag::open(p)
            .expect("open")
            .topics()
            .get(t)
            .map_or(0, |x| x.1)
    };
    let full_scans = count(&full_path, &ros.scan_topic);
    let kept_scans = count(&path, &ros.scan_topic);
    assert!(full_scans >= 6, "{full_scans} scans in two seconds");
    assert_eq!(kept_scans, full_scans.div_ceil(3), "one scan in three");
    assert!(recorder.stats().decimated > 0);
    // Cut the file in the middle (a crash): the complete chunks before the cut still read.
    let bytes = std::fs::read(&full_path).expect("read");
    let cut = temp("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let b = Bag::open(&cut).expect("a cut recording opens");
    let total = Bag::open(&full_path).expect("open").messages().len();
    assert!(!b.warnings().is_empty(), "the cut is reported");
    assert!(
        !b.messages().is_empty() && b.messages().len() < total,
        "{} of {total} messages",
        b.messages().len()
    );
}

#[test]
fn an_unfinished_recording_reaches_the_file_within_the_flush_interval() {
    let path = temp("unfinished.mcap");
    let recorder = Recorder::create(
        &path,
        &RecordParams {
            flush_interval_s: 0.05,
            ..RecordParams::default()
        },
    )
    .expect("recorder");
    for i in 0..3 {
        recorder.message(
            "/challenge_question",
            i,
            &embodied_nav_mcp::contract::ros::StringMsg {
                data: format!("question {i}"),
            },
        );
    }
    // No more writes: the flusher thread must write them out. The loop is a hang guard only.
    let start = std::time::Instant::now();
    let n = loop {
        let n = Bag::open(&path).map(|b| b.messages().len()).unwrap_or(0);
        if n == 3 || start.elapsed().as_secs() > 60 {
            break n;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    assert_eq!(n, 3, "messages on disk before finish");
    assert!(recorder.stats().flushes >= 1);
    recorder.finish().expect("finish");
}

/// Regenerate `fixtures/bags/flat_sim.mcap` (our recorder's) and `flat_expected.json`, then run
/// `fixtures/bags/make_rosbags_bag.py` for the rosbags folder:
/// `cargo test --test it recording::make_fixture_recording -- --ignored`.
#[test]
#[ignore]
fn make_fixture_recording() {
    let dir = root().join("fixtures/bags");
    let path = dir.join("flat_sim.mcap");
    let (live, _) = record(
        &path,
        &RecordParams {
            camera_every: 1,
            scan_every: 1,
            odometry_every: 1,
            flush_interval_s: 1.0,
        },
    );
    let mut text = serde_json::to_string_pretty(&live.to_json()).expect("JSON");
    text.push('\n');
    std::fs::write(dir.join("flat_expected.json"), text).expect("write");
}
