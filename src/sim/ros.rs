//! `embodied-nav-mcp sim ros --scene S`: the simulator as a ROS 2 node, a stand-in for the
//! challenge's Unity simulator and autonomy stack on a DDS graph (cmu-platform.md section 1).
//!
//! It publishes, stamped in sim time (ns since the world started; `/clock` carries it):
//! - `/clock` (`rosgraph_msgs/Clock`) every [`CLOCK_PERIOD_NS`] of sim time;
//! - `/state_estimation` (`nav_msgs/Odometry`, frame `map`, child `sensor`) at `--odometry-hz`
//!   (default 50; the world integrates at 200 Hz and keeps one odometry in 200/hz);
//! - `/registered_scan` and `/terrain_map` (`sensor_msgs/PointCloud2`, PCL XYZI padded layout,
//!   frame `map`) at the world's 5 Hz;
//! - `/traversable_area` (PointCloud2, z = 0) at 1 Hz, latched (transient local);
//! - `/camera/image` (`sensor_msgs/Image`, bgr8 1920x640, frame `camera`) at `--camera-hz`
//!   (default 2 Hz: rendering is the expensive part), stamped with the odometry stamp of the pose
//!   it was rendered from, as the challenge's images are;
//! - `/challenge_question` (`std_msgs/String`) at 1 Hz when `--question` is given, as the
//!   challenge repeats it.
//!
//! It consumes `/way_point_with_heading` (`geometry_msgs/Pose2D`: drives the sim robot through
//! the same waypoint converter `serve --sim` uses), `/selected_object_marker`
//! (`visualization_msgs/Marker`) and `/numerical_response` (`std_msgs/Int32`). Every received
//! output is logged and, with `--answers FILE`, written as one JSON line (flushed at once) so a
//! test can read what the node received; the file also gets the robot's pose at each waypoint and
//! at exit (`"kind": "pose"`).
//!
//! Time runs at `--rate` times wall time (1: real time). The world steps in lockstep (invariant
//! 8) in slices of [`SLICE_NS`]; the node sleeps so that sim time never runs ahead of wall time x
//! rate, and when the machine is too slow it falls behind rather than skipping work (the
//! published stamps are the same at any speed; only their wall-clock spacing changes).
//!
//! The node stops on SIGINT/SIGTERM, or after `--duration S` of sim time.
//!
//! Topic names and frames are `[ros]`'s defaults (`platform::params::RosParams`); the DDS
//! participant is loopback-only like the server's (`platform::ros2::node`).

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;

use crate::contract::platform::Sensor;
use crate::contract::ros::{self, Time};
use crate::contract::{SensorFrame, SensorPayload};
use crate::platform::decode;
use crate::platform::params::{RecordParams, RosParams};
use crate::platform::record::Recorder;
use crate::platform::ros2::node::{self, RosNode};

use super::scene_io::load_scene;
use super::world::{KeptFrames, Pacing, SimWorld, VEHICLE_TICK_NS, WorldParams};

/// Sim time stepped between two looks at the subscriptions and the clock (ns): the path
/// follower's 10 ms period, so a waypoint reaches the controller within one of its ticks.
pub const SLICE_NS: u64 = 10_000_000;
/// `/clock` period in sim time (ns): every slice, 100 Hz.
pub const CLOCK_PERIOD_NS: u64 = SLICE_NS;
/// The world's odometry rate (Hz): one odometry per vehicle tick.
const WORLD_ODOMETRY_HZ: f64 = 1e9 / VEHICLE_TICK_NS as f64;
/// `/challenge_question` period (ns): the challenge repeats the question at 1 Hz.
pub const QUESTION_PERIOD_NS: u64 = 1_000_000_000;

#[derive(clap::Args, Debug, Clone)]
pub struct RosArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: PathBuf,
    /// Real-time factor: sim time runs this many times faster than wall time (1: real time).
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Camera rate in sim time (Hz); each image is a full 1920x640 render.
    #[arg(long, default_value_t = 2.0)]
    pub camera_hz: f64,
    /// Odometry rate in sim time (Hz), a divisor of the world's 200 Hz (50, 100, 200...).
    #[arg(long, default_value_t = 50.0)]
    pub odometry_hz: f64,
    /// DDS domain (ROS_DOMAIN_ID); default 0.
    #[arg(long)]
    pub domain_id: Option<u16>,
    /// Seed of the world's noise (the lidar's).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Publish this question on /challenge_question at 1 Hz.
    #[arg(long)]
    pub question: Option<String>,
    /// Stop publishing the camera after this much sim time (s): for staleness tests.
    #[arg(long, value_name = "SECONDS")]
    pub camera_until_s: Option<f64>,
    /// Stop after this much sim time (s); default: run until SIGINT/SIGTERM.
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Write every received waypoint, marker and count (and the robot's pose) as JSON lines.
    #[arg(long, value_name = "FILE")]
    pub answers: Option<PathBuf>,
    /// Record everything published and received to this MCAP file (ROS 2 profile), log time =
    /// sim time, so the same run records the same file.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// With --record: keep one camera image in this many (images dominate the file's size).
    #[arg(long, default_value_t = 1)]
    pub record_camera_every: u32,
}

/// What the node has received, and writes to `--answers`.
struct Answers {
    out: Option<std::io::BufWriter<std::fs::File>>,
}

impl Answers {
    fn line(&mut self, v: serde_json::Value) {
        tracing::info!(received = %v, "sim ros");
        if let Some(out) = &mut self.out {
            let ok = serde_json::to_writer(&mut *out, &v).is_ok()
                && out.write_all(b"\n").is_ok()
                && out.flush().is_ok();
            if !ok {
                tracing::warn!("sim ros: cannot write the answers file");
            }
        }
    }
}

fn pose_line(world: &SimWorld, why: &str) -> serde_json::Value {
    let p = world.pose();
    serde_json::json!({
        "kind": "pose", "why": why, "sim_ns": world.now_ns(),
        "x": p.x, "y": p.y, "yaw": p.yaw_rad,
    })
}

/// The publishers of the node.
struct Outputs {
    clock: ros2_client::Publisher<ros::Clock>,
    odometry: ros2_client::Publisher<ros::Odometry>,
    scan: ros2_client::Publisher<ros::PointCloud2>,
    terrain: ros2_client::Publisher<ros::PointCloud2>,
    traversable: ros2_client::Publisher<ros::PointCloud2>,
    camera: ros2_client::Publisher<ros::Image>,
    question: ros2_client::Publisher<ros::StringMsg>,
    recorder: Option<Recorder>,
}

/// The node's subscriptions to the server's outputs.
struct Inputs {
    waypoint: ros2_client::Subscription<ros::Pose2D>,
    marker: ros2_client::Subscription<ros::Marker>,
    count: ros2_client::Subscription<ros::Int32>,
}

fn check_args(args: &RosArgs) -> anyhow::Result<u32> {
    anyhow::ensure!(
        args.rate.is_finite() && args.rate > 0.0,
        "--rate must be a positive number"
    );
    anyhow::ensure!(
        args.camera_hz.is_finite() && args.camera_hz > 0.0,
        "--camera-hz must be a positive number"
    );
    anyhow::ensure!(
        args.odometry_hz.is_finite() && args.odometry_hz > 0.0 && args.odometry_hz <= 200.0,
        "--odometry-hz must be in (0, 200]"
    );
    for (name, v) in [
        ("--duration", args.duration),
        ("--camera-until-s", args.camera_until_s),
    ] {
        if let Some(v) = v {
            anyhow::ensure!(v.is_finite() && v >= 0.0, "{name} must be >= 0");
        }
    }
    let keep = (WORLD_ODOMETRY_HZ / args.odometry_hz).round().max(1.0) as u32;
    Ok(keep)
}

fn secs_to_ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

/// SIGINT or SIGTERM sets the flag (a tokio runtime of one thread waits for them).
fn stop_on_signal() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    std::thread::Builder::new()
        .name("sim-ros-signals".into())
        .spawn(move || {
            rt.block_on(async {
                let Ok(mut term) =
                    tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                else {
                    return;
                };
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
                flag.store(true, Ordering::SeqCst);
            })
        })?;
    Ok(stop)
}

/// `sim ros`: run the node until stopped.
pub fn run(args: &RosArgs) -> anyhow::Result<()> {
    let odometry_keep_every = check_args(args)?;
    let scene = load_scene(&args.scene)?;
    let params = RosParams::default();
    let domain_id = args.domain_id.unwrap_or(0);
    let stop = stop_on_signal()?;

    let mut world = SimWorld::new(
        scene,
        WorldParams {
            seed: args.seed,
            keep: KeptFrames::default(),
            odometry_keep_every,
            pacing: Pacing::Lockstep,
            ..WorldParams::default()
        },
    );

    let mut ros_node = RosNode::new("embodied_nav_sim", &params, domain_id)?;
    let sensor = node::sensor_publisher_qos;
    let outputs = Outputs {
        clock: ros_node.publisher(&params.clock_topic, sensor())?,
        odometry: ros_node.publisher(&params.odometry_topic, sensor())?,
        scan: ros_node.publisher(&params.scan_topic, sensor())?,
        terrain: ros_node.publisher(&params.terrain_topic, sensor())?,
        traversable: ros_node
            .publisher(&params.traversable_topic, node::latched_publisher_qos())?,
        camera: ros_node.publisher(&params.camera_topic, sensor())?,
        question: ros_node.publisher(&params.question_topic, node::output_qos())?,
        recorder: match &args.record {
            Some(p) => Some(Recorder::create(
                p,
                &RecordParams {
                    camera_every: args.record_camera_every.max(1),
                    ..RecordParams::default()
                },
            )?),
            None => None,
        },
    };
    let inputs = Inputs {
        waypoint: ros_node.subscription(&params.waypoint_topic, node::output_qos())?,
        marker: ros_node.subscription(&params.marker_topic, node::output_qos())?,
        count: ros_node.subscription(&params.count_topic, node::output_qos())?,
    };
    let mut answers = Answers {
        out: match &args.answers {
            Some(p) => Some(std::io::BufWriter::new(
                std::fs::File::create(p)
                    .with_context(|| format!("{}: cannot create", p.display()))?,
            )),
            None => None,
        },
    };
    tracing::info!(
        domain_id,
        rate = args.rate,
        camera_hz = args.camera_hz,
        "sim ros: publishing"
    );

    let camera_period_ns = secs_to_ns(1.0 / args.camera_hz).max(VEHICLE_TICK_NS);
    let camera_until_ns = args.camera_until_s.map(secs_to_ns);
    let end_ns = args.duration.map(secs_to_ns);
    let mut next_camera_ns = 0u64;
    let mut next_clock_ns = 0u64;
    let mut next_question_ns = 0u64;
    let wall_start = Instant::now();
    let mut published = Published::default();

    // The t = 0 frames first.
    publish_frames(&outputs, &params, world.drain_frames(), &mut published);
    while !stop.load(Ordering::SeqCst) && end_ns.is_none_or(|e| world.now_ns() < e) {
        let now = world.now_ns();
        if now >= next_clock_ns {
            let m = ros::Clock {
                clock: Time::from_ns(now),
            };
            if let Some(r) = &outputs.recorder {
                r.message(&params.clock_topic, now, &m);
            }
            publish(&outputs.clock, m);
            next_clock_ns = now + CLOCK_PERIOD_NS;
        }
        if now >= next_camera_ns && camera_until_ns.is_none_or(|u| now < u) {
            let frame = world.render_camera();
            publish_frames(&outputs, &params, vec![frame], &mut published);
            next_camera_ns = now + camera_period_ns;
        }
        if let Some(q) = &args.question
            && now >= next_question_ns
        {
            let m = ros::StringMsg { data: q.clone() };
            if let Some(r) = &outputs.recorder {
                r.message(&params.question_topic, now, &m);
            }
            publish(&outputs.question, m);
            next_question_ns = now + QUESTION_PERIOD_NS;
        }
        take_inputs(&inputs, &params, &outputs, &mut world, &mut answers);

        world.step(SLICE_NS);
        publish_frames(&outputs, &params, world.drain_frames(), &mut published);

        // Pace: sim time may not run ahead of wall time x rate.
        let due = Duration::from_secs_f64(world.now_ns() as f64 * 1e-9 / args.rate);
        let elapsed = wall_start.elapsed();
        if due > elapsed {
            std::thread::sleep(due - elapsed);
        }
    }
    answers.line(pose_line(&world, "exit"));
    tracing::info!(
        sim_s = world.now_ns() as f64 * 1e-9,
        wall_s = wall_start.elapsed().as_secs_f64(),
        images = published.images,
        odometry = published.odometry,
        scans = published.scans,
        "sim ros: stopped"
    );
    drop(inputs);
    if let Some(r) = &outputs.recorder {
        r.finish()?;
    }
    drop(outputs);
    drop(ros_node);
    Ok(())
}

#[derive(Default)]
struct Published {
    images: u64,
    odometry: u64,
    scans: u64,
}

fn publish<M: serde::Serialize>(p: &ros2_client::Publisher<M>, m: M) {
    if let Err(e) = p.publish(m) {
        tracing::debug!(error = %e, "sim ros: publish failed");
    }
}

fn publish_frames(
    out: &Outputs,
    params: &RosParams,
    frames: Vec<SensorFrame>,
    published: &mut Published,
) {
    // Each message is recorded as published: log time = its header stamp (sim time).
    for f in frames {
        let stamp = f.stamp_ns;
        match &f.payload {
            SensorPayload::Odometry(o) => {
                published.odometry += 1;
                let m = decode::encode_odometry(o, &params.map_frame, &params.sensor_frame, stamp);
                let t = &params.odometry_topic;
                if let Some(r) = &out.recorder {
                    r.sensor(Sensor::Odometry, t, stamp, &m);
                }
                publish(&out.odometry, m);
            }
            SensorPayload::Scan(s) => {
                published.scans += 1;
                let m = decode::encode_points(&s.points, &params.map_frame, stamp);
                let t = &params.scan_topic;
                if let Some(r) = &out.recorder {
                    r.sensor(Sensor::Scan, t, stamp, &m);
                }
                publish(&out.scan, m);
            }
            SensorPayload::Terrain(p) => {
                let m = decode::encode_points(&p.points, &params.map_frame, stamp);
                let t = &params.terrain_topic;
                if let Some(r) = &out.recorder {
                    r.sensor(Sensor::Terrain, t, stamp, &m);
                }
                publish(&out.terrain, m);
            }
            SensorPayload::Traversable(p) => {
                let m = decode::encode_points(&p.points, &params.map_frame, stamp);
                let t = &params.traversable_topic;
                if let Some(r) = &out.recorder {
                    r.sensor(Sensor::Traversable, t, stamp, &m);
                }
                publish(&out.traversable, m);
            }
            SensorPayload::Image(i) => {
                published.images += 1;
                let m = decode::encode_image(i, &params.camera_frame, stamp);
                let t = &params.camera_topic;
                if let Some(r) = &out.recorder {
                    r.sensor(Sensor::Camera, t, stamp, &m);
                }
                publish(&out.camera, m);
            }
        }
    }
}

/// Everything the server sent since the last look: waypoints go to the world's converter,
/// markers and counts to the answers. A message that does not decode is dropped with a warning.
fn take_inputs(
    inputs: &Inputs,
    params: &RosParams,
    outputs: &Outputs,
    world: &mut SimWorld,
    answers: &mut Answers,
) {
    let rec = outputs.recorder.as_ref();
    loop {
        match inputs.waypoint.take() {
            Ok(Some((m, _))) => match rec_then(
                rec,
                &params.waypoint_topic,
                world.now_ns(),
                &m,
                decode::pose2d,
            ) {
                Ok(w) => {
                    answers.line(serde_json::json!({
                        "kind": "waypoint", "sim_ns": world.now_ns(),
                        "x": w.x, "y": w.y, "theta": w.theta,
                    }));
                    answers.line(pose_line(world, "waypoint"));
                    world.send_waypoint(w);
                }
                Err(e) => tracing::warn!(error = %e, "sim ros: bad waypoint dropped"),
            },
            Ok(None) => break,
            Err(e) => {
                tracing::warn!(error = ?e, "sim ros: waypoint not decodable, dropped");
            }
        }
    }
    loop {
        match inputs.marker.take() {
            Ok(Some((m, _))) => {
                let frame_id = m.header.frame_id.clone();
                match rec_then(
                    rec,
                    &params.marker_topic,
                    world.now_ns(),
                    &m,
                    decode::marker,
                ) {
                    Ok(k) => answers.line(serde_json::json!({
                        "kind": "marker", "sim_ns": world.now_ns(), "frame_id": frame_id,
                        "ns": k.ns, "id": k.id,
                        "centre": [k.bbox.centre.x, k.bbox.centre.y, k.bbox.centre.z],
                        "size": [k.bbox.size.x, k.bbox.size.y, k.bbox.size.z],
                        "yaw": k.bbox.yaw_rad,
                    })),
                    Err(e) => tracing::warn!(error = %e, "sim ros: bad marker dropped"),
                }
            }
            Ok(None) => break,
            Err(e) => tracing::warn!(error = ?e, "sim ros: marker not decodable, dropped"),
        }
    }
    loop {
        match inputs.count.take() {
            Ok(Some((m, _))) => {
                if let Some(r) = rec {
                    r.message(&params.count_topic, world.now_ns(), &m);
                }
                answers.line(serde_json::json!({
                    "kind": "count", "sim_ns": world.now_ns(), "data": m.data,
                }))
            }
            Ok(None) => break,
            Err(e) => tracing::warn!(error = ?e, "sim ros: count not decodable, dropped"),
        }
    }
}

/// Record a received message (log time = sim time), then decode it.
fn rec_then<M: crate::contract::ros::RosMessage, T, E>(
    rec: Option<&Recorder>,
    topic: &str,
    now_ns: u64,
    m: &M,
    decode: impl Fn(&M) -> Result<T, E>,
) -> Result<T, E> {
    if let Some(r) = rec {
        r.message(topic, now_ns, m);
    }
    decode(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args() -> RosArgs {
        RosArgs {
            scene: PathBuf::from("fixtures/scenes/flat.json"),
            rate: 1.0,
            camera_hz: 2.0,
            odometry_hz: 50.0,
            domain_id: None,
            seed: 0,
            question: None,
            camera_until_s: None,
            duration: None,
            answers: None,
            record: None,
            record_camera_every: 1,
        }
    }

    #[test]
    fn odometry_rate_becomes_a_keep_every_of_the_200_hz_world() {
        assert_eq!(check_args(&args()).unwrap(), 4);
        let a = RosArgs {
            odometry_hz: 200.0,
            ..args()
        };
        assert_eq!(check_args(&a).unwrap(), 1);
    }

    #[test]
    fn bad_rates_are_refused() {
        for a in [
            RosArgs {
                rate: 0.0,
                ..args()
            },
            RosArgs {
                rate: f64::NAN,
                ..args()
            },
            RosArgs {
                camera_hz: -1.0,
                ..args()
            },
            RosArgs {
                odometry_hz: 400.0,
                ..args()
            },
            RosArgs {
                duration: Some(-1.0),
                ..args()
            },
        ] {
            assert!(check_args(&a).is_err(), "{a:?}");
        }
    }
}
