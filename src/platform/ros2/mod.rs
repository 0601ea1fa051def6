//! The ROS 2 backend: [`RosPlatform`] implements `contract::Platform` over DDS with ros2-client
//! (`serve --ros`). [`node`] builds the loopback-bound participant and holds the QoS profiles.
//!
//! ## Threads
//! - RustDDS's own event-loop thread (RTPS, discovery) and ros2-client's spinner
//!   ([`node::RosNode`]);
//! - one receive thread (`ros2-recv`) that waits on all six subscriptions with a mio `Poll`,
//!   takes every message, records it (with a `Recorder`), and pushes it into the
//!   `frames::FrameAssembler` under a mutex. It never blocks on the server: frames wait in
//!   per-sensor queues of [`RosParams::queue_depth`]; when one is full its oldest frame is dropped
//!   and counted (`overflow`, visible in `nav://status`).
//!
//! The server's thread only locks the shared state to drain frames, read health and publish.
//!
//! ## Clocks
//! - **Receipt clock** (health, staleness): monotonic ns since `connect`.
//! - **Platform time** [`RosPlatform::now_ns`]: ROS time, from the newest odometry header stamp
//!   advanced by the wall time since that message arrived, never going backwards. Odometry comes
//!   at 50-200 Hz, so between messages the extrapolation is at most a few ms off at any real-time
//!   factor; when odometry stops, time keeps running at wall speed (so a tool that waits for a
//!   duration still ends). `/clock` is not used: the challenge's ROS 1 stack and a real robot run
//!   on wall time, and the odometry stamps are the time every frame is stamped in.
//!   Before the first odometry, time is 0; `connect` waits up to [`RosParams::connect_wait_s`]
//!   for it, so the server's budget clock starts in ROS time.
//! - **Record time** (MCAP log time): the wall clock (ns since the UNIX epoch) at receipt, as
//!   rosbag2 records.
//!
//! [`Platform::advance`] waits in real time until platform time has moved by the duration, while
//! the receive thread keeps taking messages.

pub mod node;

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::{Publisher, Subscription};

use crate::contract::platform::{Marker, Platform, PlatformError, Sensor, TopicStatus};
use crate::contract::ros::{self, RosMessage};
use crate::contract::{Pose2D, SensorFrame, SensorPayload};
use crate::platform::decode;
use crate::platform::frames::{FrameAssembler, Inbound};
use crate::platform::params::RosParams;
use crate::platform::record::Recorder;

use node::RosNode;

/// How long the receive thread waits for a readiness event before it checks whether it should
/// stop, and sweeps the subscriptions anyway (ms).
const RECEIVE_POLL_MS: u64 = 50;
/// The longest single sleep of [`RosPlatform::advance`] (ms): it re-reads platform time this often.
const ADVANCE_SLICE_MS: u64 = 5;

/// What the receive thread and the platform share.
struct Shared {
    assembler: FrameAssembler,
    queues: BTreeMap<Sensor, VecDeque<SensorFrame>>,
    latest_image: Option<SensorFrame>,
    /// The newest odometry header stamp and when it arrived.
    odometry_clock: Option<(u64, Instant)>,
    /// The newest question text received.
    question: Option<String>,
    queue_depth: usize,
}

impl Shared {
    fn accept(&mut self, frames: Vec<SensorFrame>) {
        for f in frames {
            let sensor = sensor_of(&f.payload);
            if sensor == Sensor::Camera {
                self.latest_image = Some(f.clone());
            }
            let q = self.queues.entry(sensor).or_default();
            q.push_back(f);
            while q.len() > self.queue_depth.max(1) {
                q.pop_front();
                self.assembler.count_drop(sensor, "overflow");
            }
        }
    }
}

fn sensor_of(p: &SensorPayload) -> Sensor {
    match p {
        SensorPayload::Image(_) => Sensor::Camera,
        SensorPayload::Scan(_) => Sensor::Scan,
        SensorPayload::Terrain(_) => Sensor::Terrain,
        SensorPayload::Traversable(_) => Sensor::Traversable,
        SensorPayload::Odometry(_) => Sensor::Odometry,
    }
}

/// The order frames of one stamp are drained in: odometry first, so the pose is known.
fn drain_rank(s: Sensor) -> u8 {
    match s {
        Sensor::Odometry => 0,
        Sensor::Scan => 1,
        Sensor::Terrain => 2,
        Sensor::Traversable => 3,
        Sensor::Camera => 4,
    }
}

fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn lock(shared: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A panic while holding the lock cannot leave the queues inconsistent in a way that matters
    // more than losing the robot: keep going with what is there.
    shared.lock().unwrap_or_else(|p| p.into_inner())
}

/// The subscriptions, owned by the receive thread.
struct Inputs {
    camera: Subscription<ros::Image>,
    scan: Subscription<ros::PointCloud2>,
    terrain: Subscription<ros::PointCloud2>,
    traversable: Subscription<ros::PointCloud2>,
    odometry: Subscription<ros::Odometry>,
    question: Subscription<ros::StringMsg>,
}

/// The publishers of the outputs.
struct Outputs {
    waypoint: Publisher<ros::Pose2D>,
    marker: Publisher<ros::Marker>,
    count: Publisher<ros::Int32>,
}

/// The challenge platform over ROS 2 (see the module documentation).
pub struct RosPlatform {
    params: RosParams,
    shared: Arc<Mutex<Shared>>,
    epoch: Instant,
    outputs: Outputs,
    recorder: Option<Recorder>,
    stop: Arc<AtomicBool>,
    receiver: Option<JoinHandle<()>>,
    /// The largest platform time returned so far (it never goes backwards).
    last_now: AtomicU64,
    last_question: Option<String>,
    // Last: dropped after the receive thread is joined and the publishers are gone.
    node: Option<RosNode>,
}

impl RosPlatform {
    /// Join the ROS graph on `params.domain_id` (0 when unset) over `params.interfaces` only,
    /// subscribe to the challenge's inputs and advertise its outputs. Waits up to
    /// `params.connect_wait_s` for the first odometry (a warning, not an error, when none comes:
    /// the robot may start later).
    pub fn connect(params: &RosParams, recorder: Option<Recorder>) -> anyhow::Result<RosPlatform> {
        let domain_id = params.domain_id.unwrap_or(0);
        let mut ros_node = RosNode::new("embodied_nav_mcp", params, domain_id)?;
        let sensor = node::sensor_subscription_qos;
        let inputs = Inputs {
            camera: ros_node.subscription(&params.camera_topic, sensor())?,
            scan: ros_node.subscription(&params.scan_topic, sensor())?,
            terrain: ros_node.subscription(&params.terrain_topic, sensor())?,
            traversable: ros_node.subscription(&params.traversable_topic, sensor())?,
            odometry: ros_node.subscription(&params.odometry_topic, sensor())?,
            question: ros_node.subscription(&params.question_topic, sensor())?,
        };
        let outputs = Outputs {
            waypoint: ros_node.publisher(&params.waypoint_topic, node::output_qos())?,
            marker: ros_node.publisher(&params.marker_topic, node::output_qos())?,
            count: ros_node.publisher(&params.count_topic, node::output_qos())?,
        };
        let shared = Arc::new(Mutex::new(Shared {
            assembler: FrameAssembler::new(params),
            queues: BTreeMap::new(),
            latest_image: None,
            odometry_clock: None,
            question: None,
            queue_depth: params.queue_depth,
        }));
        let epoch = Instant::now();
        let stop = Arc::new(AtomicBool::new(false));
        let receiver = {
            let ctx = ReceiveContext {
                shared: shared.clone(),
                stop: stop.clone(),
                epoch,
                recorder: recorder.clone(),
                params: params.clone(),
            };
            std::thread::Builder::new()
                .name("ros2-recv".into())
                .spawn(move || receive_loop(inputs, ctx))?
        };
        let platform = RosPlatform {
            params: params.clone(),
            shared,
            epoch,
            outputs,
            recorder,
            stop,
            receiver: Some(receiver),
            last_now: AtomicU64::new(0),
            last_question: None,
            node: Some(ros_node),
        };
        platform.wait_for_odometry(Duration::from_secs_f64(
            params.connect_wait_s.clamp(0.0, 3600.0),
        ));
        Ok(platform)
    }

    /// Wait (bounded) until an odometry message has arrived; true when one has.
    pub fn wait_for_odometry(&self, limit: Duration) -> bool {
        let deadline = Instant::now() + limit;
        loop {
            if lock(&self.shared).odometry_clock.is_some() {
                return true;
            }
            if Instant::now() >= deadline {
                tracing::warn!(
                    topic = %self.params.odometry_topic,
                    waited_s = limit.as_secs_f64(),
                    "no odometry yet: platform time stays 0 until it comes"
                );
                return false;
            }
            std::thread::sleep(Duration::from_millis(ADVANCE_SLICE_MS));
        }
    }

    fn receipt_now(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    /// How many matched subscribers the waypoint publisher has (for tests and `nav://status`).
    pub fn waypoint_subscribers(&self) -> usize {
        match self.node.as_ref().and_then(|n| n.node()) {
            Some(n) => self.outputs.waypoint.get_subscription_count(n),
            None => 0,
        }
    }

    fn record<M: RosMessage>(&self, topic: &str, m: &M) {
        if let Some(r) = &self.recorder {
            r.message(topic, wall_ns(), m);
        }
    }
}

fn publish_error(topic: &str, e: impl std::fmt::Display) -> PlatformError {
    PlatformError::Disconnected(format!("publishing on {topic} failed: {e}"))
}

impl Platform for RosPlatform {
    fn now_ns(&self) -> u64 {
        let t = match lock(&self.shared).odometry_clock {
            Some((stamp, at)) => stamp.saturating_add(at.elapsed().as_nanos() as u64),
            None => 0,
        };
        self.last_now.fetch_max(t, Ordering::SeqCst).max(t)
    }

    fn drain_frames(&mut self) -> Vec<SensorFrame> {
        let mut out: Vec<SensorFrame> = {
            let mut s = lock(&self.shared);
            s.queues.values_mut().flat_map(|q| q.drain(..)).collect()
        };
        out.sort_by_key(|f| (f.stamp_ns, drain_rank(sensor_of(&f.payload))));
        out
    }

    fn capture_image(&mut self) -> Option<SensorFrame> {
        lock(&self.shared).latest_image.clone()
    }

    fn advance(&mut self, duration_ns: u64) {
        let target = self.now_ns().saturating_add(duration_ns);
        loop {
            let now = self.now_ns();
            if now >= target {
                return;
            }
            let left = Duration::from_nanos(target - now);
            std::thread::sleep(left.min(Duration::from_millis(ADVANCE_SLICE_MS)));
        }
    }

    fn send_waypoint(&mut self, waypoint: Pose2D) -> Result<(), PlatformError> {
        if !(waypoint.x.is_finite() && waypoint.y.is_finite() && waypoint.theta.is_finite()) {
            return Err(PlatformError::Unsupported(format!(
                "non-finite waypoint {waypoint:?}"
            )));
        }
        let m = decode::encode_pose2d(&waypoint);
        self.record(&self.params.waypoint_topic, &m);
        tracing::info!(?waypoint, topic = %self.params.waypoint_topic, "waypoint sent");
        self.outputs
            .waypoint
            .publish(m)
            .map_err(|e| publish_error(&self.params.waypoint_topic, e))
    }

    fn send_marker(&mut self, marker: Marker) -> Result<(), PlatformError> {
        let m = decode::encode_marker(&marker, &self.params.map_frame, self.now_ns());
        self.record(&self.params.marker_topic, &m);
        tracing::info!(ns = %marker.ns, id = marker.id, topic = %self.params.marker_topic, "marker sent");
        self.outputs
            .marker
            .publish(m)
            .map_err(|e| publish_error(&self.params.marker_topic, e))
    }

    fn send_count(&mut self, count: i32) -> Result<(), PlatformError> {
        let m = ros::Int32 { data: count };
        self.record(&self.params.count_topic, &m);
        tracing::info!(count, topic = %self.params.count_topic, "count sent");
        self.outputs
            .count
            .publish(m)
            .map_err(|e| publish_error(&self.params.count_topic, e))
    }

    fn topics(&self) -> Vec<TopicStatus> {
        let now = self.receipt_now();
        lock(&self.shared).assembler.status(now)
    }

    fn check_fresh(&self, sensor: Sensor) -> Result<(), PlatformError> {
        let now = self.receipt_now();
        lock(&self.shared).assembler.check_fresh(sensor, now)
    }

    fn poll_question(&mut self) -> Option<String> {
        let newest = lock(&self.shared).question.clone()?;
        if self.last_question.as_deref() == Some(newest.as_str()) {
            return None;
        }
        self.last_question = Some(newest.clone());
        Some(newest)
    }
}

impl Drop for RosPlatform {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.receiver.take()
            && t.join().is_err()
        {
            tracing::warn!("the ROS 2 receive thread panicked");
        }
        self.node.take();
    }
}

/// What the receive thread needs besides the subscriptions.
struct ReceiveContext {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    epoch: Instant,
    recorder: Option<Recorder>,
    params: RosParams,
}

const CAMERA: Token = Token(0);
const SCAN: Token = Token(1);
const TERRAIN: Token = Token(2);
const TRAVERSABLE: Token = Token(3);
const ODOMETRY: Token = Token(4);
const QUESTION: Token = Token(5);

fn receive_loop(mut inputs: Inputs, ctx: ReceiveContext) {
    let mut poll = match Poll::new() {
        Ok(p) => Some(p),
        Err(e) => {
            tracing::warn!(error = %e, "no mio poll: the receive thread sweeps instead");
            None
        }
    };
    if let Some(p) = &poll {
        let r = p.registry();
        let ok = r
            .register(&mut inputs.camera, CAMERA, Interest::READABLE)
            .is_ok()
            && r.register(&mut inputs.scan, SCAN, Interest::READABLE)
                .is_ok()
            && r.register(&mut inputs.terrain, TERRAIN, Interest::READABLE)
                .is_ok()
            && r.register(&mut inputs.traversable, TRAVERSABLE, Interest::READABLE)
                .is_ok()
            && r.register(&mut inputs.odometry, ODOMETRY, Interest::READABLE)
                .is_ok()
            && r.register(&mut inputs.question, QUESTION, Interest::READABLE)
                .is_ok();
        if !ok {
            tracing::warn!("registering the subscriptions failed: the receive thread sweeps");
            poll = None;
        }
    }
    let mut events = Events::with_capacity(16);
    let timeout = Duration::from_millis(RECEIVE_POLL_MS);
    while !ctx.stop.load(Ordering::SeqCst) {
        match &mut poll {
            Some(p) => {
                if let Err(e) = p.poll(&mut events, Some(timeout))
                    && e.kind() != std::io::ErrorKind::Interrupted
                {
                    tracing::warn!(error = %e, "mio poll failed");
                    std::thread::sleep(timeout);
                }
            }
            None => std::thread::sleep(Duration::from_millis(ADVANCE_SLICE_MS)),
        }
        // Every subscription is swept each round, not only those with an event: cheap (a take
        // on an empty reader is a cache lookup) and immune to a missed edge-triggered wake-up.
        ctx.sweep(&inputs);
    }
}

impl ReceiveContext {
    fn receipt_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    fn sweep(&self, inputs: &Inputs) {
        let p = &self.params;
        self.take_all(&inputs.odometry, Sensor::Odometry, &p.odometry_topic, |m| {
            Inbound::Odometry(m)
        });
        self.take_all(
            &inputs.camera,
            Sensor::Camera,
            &p.camera_topic,
            Inbound::Image,
        );
        self.take_all(&inputs.scan, Sensor::Scan, &p.scan_topic, Inbound::Scan);
        self.take_all(
            &inputs.terrain,
            Sensor::Terrain,
            &p.terrain_topic,
            Inbound::Terrain,
        );
        self.take_all(
            &inputs.traversable,
            Sensor::Traversable,
            &p.traversable_topic,
            Inbound::Traversable,
        );
        loop {
            match inputs.question.take() {
                Ok(Some((m, _))) => {
                    if let Some(r) = &self.recorder {
                        r.message(&p.question_topic, wall_ns(), &m);
                    }
                    let mut s = lock(&self.shared);
                    if s.question.as_deref() != Some(m.data.as_str()) {
                        tracing::info!(question = %m.data, "question received");
                        s.question = Some(m.data);
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    tracing::warn!(error = ?e, topic = %p.question_topic, "undecodable question dropped")
                }
            }
        }
    }

    fn take_all<M: RosMessage + HasStamp>(
        &self,
        sub: &Subscription<M>,
        sensor: Sensor,
        topic: &str,
        wrap: impl Fn(M) -> Inbound,
    ) {
        loop {
            match sub.take() {
                Ok(Some((m, _info))) => {
                    if let Some(r) = &self.recorder {
                        r.sensor(sensor, topic, wall_ns(), &m);
                    }
                    let stamp = m.stamp_ns();
                    let receipt = self.receipt_ns();
                    let mut s = lock(&self.shared);
                    if sensor == Sensor::Odometry
                        && let Some(stamp) = stamp
                    {
                        s.odometry_clock = Some((stamp, Instant::now()));
                    }
                    let frames = s.assembler.push(wrap(m), receipt);
                    s.accept(frames);
                }
                Ok(None) => break,
                Err(e) => {
                    tracing::debug!(error = ?e, topic, "undecodable message dropped");
                    lock(&self.shared).assembler.count_drop(sensor, "cdr");
                }
            }
        }
    }
}

/// The header stamp of a sensor message, when it is a valid time.
trait HasStamp {
    fn stamp_ns(&self) -> Option<u64>;
}

impl HasStamp for ros::Image {
    fn stamp_ns(&self) -> Option<u64> {
        decode::stamp_ns(&self.header).ok()
    }
}
impl HasStamp for ros::PointCloud2 {
    fn stamp_ns(&self) -> Option<u64> {
        decode::stamp_ns(&self.header).ok()
    }
}
impl HasStamp for ros::Odometry {
    fn stamp_ns(&self) -> Option<u64> {
        decode::stamp_ns(&self.header).ok()
    }
}
