//! MCAP recording in the ROS 2 profile: what a session saw and did, readable by the ROS 2 tools
//! (rosbag2's MCAP storage, `rosbags`, Foxglove, PyPI `mcap` + `mcap-ros2-support`) and replayable
//! by [`super::replay`].
//!
//! The file follows the MCAP ROS 2 profile (<https://mcap.dev/spec/registry>): header profile
//! `ros2`; one schema per message type, named `pkg/msg/Type`, encoding `ros2msg`, data the
//! `.msg` text with its dependencies appended as rosbag2 writes them ([`cdr::ros2msg_schema`]);
//! channels with message encoding `cdr`, each message CDR with its 4-byte encapsulation header
//! ([`cdr::encode`]). Chunks are zstd-compressed; the summary (statistics, chunk and message
//! indexes) is written by [`Recorder::finish`] or, best effort, when the last clone is dropped.
//!
//! The server's own trace (tool calls and results) goes on [`TRACE_TOPIC`] as JSON. The brief asked
//! for schema encoding `jsonschema`; the channel is written *schemaless* instead (schema id 0,
//! message encoding `json`, which the MCAP registry allows for self-describing encodings), because
//! `rosbags` 0.11 refuses a whole file with any schema encoding outside `ros2msg`/`ros2idl`/
//! `omgidl`/empty, and the recording must stay readable by it.
//!
//! Crash safety: a message waits in memory at most `[record] flush_interval_s` before the open
//! chunk is ended and the file flushed, both on the next write and from a background flusher
//! thread when no write comes. A file cut short by a crash has no summary; MCAP readers that
//! scan linearly (and [`super::replay::Bag`]) read its complete chunks.
//!
//! A recording that fails to write (disk full) does not stop the session: the first error is
//! logged, later writes are skipped and counted, and [`Recorder::finish`] returns the error.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, Weak};
use std::time::{Duration, Instant};

use anyhow::Context;
use mcap::records::MessageHeader;

use super::cdr;
use super::decode;
use super::params::{RecordParams, RosParams};
use crate::contract::ros::{self, RosMessage};
use crate::contract::{Marker, Platform, PlatformError, Pose2D, Sensor, SensorFrame, TopicStatus};
use crate::contract::{SensorPayload, sensors};

/// The JSON channel of the server's trace (tool calls and their results).
pub const TRACE_TOPIC: &str = "/embodied_nav/trace";

/// The MCAP header's library string.
pub const LIBRARY: &str = concat!(
    "embodied-nav-mcp/",
    env!("CARGO_PKG_VERSION"),
    " (",
    "mcap-rust",
    ")"
);

/// What a recorder wrote and skipped so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecordStats {
    /// Messages written.
    pub written: u64,
    /// Sensor messages left out by the `[record] *_every` decimation.
    pub decimated: u64,
    /// Messages lost to a write error (after the first, nothing more is written).
    pub failed: u64,
    /// Times the file was flushed (chunk ended, buffers written out).
    pub flushes: u64,
}

/// An MCAP recording, shared by every thread that records (clones share one file).
#[derive(Clone)]
pub struct Recorder {
    inner: Arc<Mutex<Inner>>,
}

struct Inner {
    path: PathBuf,
    /// `None` once finished (the mcap writer panics on a write after `finish`).
    writer: Option<mcap::Writer<BufWriter<File>>>,
    every: Every,
    /// Channel ids by (topic, message type), so a schema text is built once per type.
    channels: HashMap<(String, &'static str), u16>,
    /// The JSON channels by topic.
    json_channels: HashMap<String, u16>,
    /// Sequence numbers per channel.
    sequences: HashMap<u16, u32>,
    /// Sensor messages offered so far, per (sensor, topic), for the decimation.
    offered: HashMap<(Sensor, String), u64>,
    stats: RecordStats,
    flush_interval: Duration,
    last_flush: Instant,
    /// Something was written since the last flush.
    dirty: bool,
    error: Option<String>,
}

#[derive(Debug, Clone, Copy)]
struct Every {
    camera: u64,
    scan: u64,
    odometry: u64,
}

impl Every {
    fn of(&self, sensor: Sensor) -> u64 {
        match sensor {
            Sensor::Camera => self.camera,
            Sensor::Scan | Sensor::Terrain => self.scan,
            Sensor::Odometry => self.odometry,
            // 1 Hz on the challenge and it changes rarely: never decimated.
            Sensor::Traversable => 1,
        }
    }
}

impl Recorder {
    /// Create (truncate) `path` and write the MCAP header (profile `ros2`).
    pub fn create(path: impl AsRef<Path>, params: &RecordParams) -> anyhow::Result<Recorder> {
        let path = path.as_ref().to_path_buf();
        for (name, v) in [
            ("camera_every", params.camera_every),
            ("scan_every", params.scan_every),
            ("odometry_every", params.odometry_every),
        ] {
            anyhow::ensure!(v >= 1, "[record] {name} must be at least 1 (got {v})");
        }
        anyhow::ensure!(
            params.flush_interval_s.is_finite() && params.flush_interval_s > 0.0,
            "[record] flush_interval_s must be a positive number of seconds (got {})",
            params.flush_interval_s
        );
        let file = File::create(&path)
            .with_context(|| format!("creating the recording {}", path.display()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(LIBRARY)
            .compression(Some(mcap::Compression::Zstd))
            // Compress in the recording thread: no zstd worker pool next to the server's.
            .compression_threads(0)
            .create(BufWriter::new(file))
            .with_context(|| format!("writing the MCAP header of {}", path.display()))?;
        let flush_interval = Duration::from_secs_f64(params.flush_interval_s);
        let inner = Arc::new(Mutex::new(Inner {
            path,
            writer: Some(writer),
            every: Every {
                camera: params.camera_every as u64,
                scan: params.scan_every as u64,
                odometry: params.odometry_every as u64,
            },
            channels: HashMap::new(),
            json_channels: HashMap::new(),
            sequences: HashMap::new(),
            offered: HashMap::new(),
            stats: RecordStats::default(),
            flush_interval,
            last_flush: Instant::now(),
            dirty: false,
            error: None,
        }));
        spawn_flusher(Arc::downgrade(&inner), flush_interval)?;
        Ok(Recorder { inner })
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic elsewhere while holding the lock leaves the writer usable: keep recording.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A sensor message, kept or left out by the `[record]` decimation of its sensor (one in
    /// `camera_every` images, `scan_every` scans and terrain maps, `odometry_every` odometry
    /// messages; the traversable area always), counted per topic. The first is always kept.
    pub fn sensor<M: RosMessage>(&self, sensor: Sensor, topic: &str, log_time_ns: u64, msg: &M) {
        let mut inner = self.lock();
        let every = inner.every.of(sensor);
        let n = inner.offered.entry((sensor, topic.to_string())).or_insert(0);
        let keep = (*n).is_multiple_of(every);
        *n += 1;
        if !keep {
            inner.stats.decimated += 1;
            return;
        }
        inner.write_ros(topic, log_time_ns, msg);
    }

    /// A message always recorded (outputs, questions, the clock).
    pub fn message<M: RosMessage>(&self, topic: &str, log_time_ns: u64, msg: &M) {
        self.lock().write_ros(topic, log_time_ns, msg);
    }

    /// A JSON message (the server's trace goes on [`TRACE_TOPIC`]): a schemaless channel with
    /// message encoding `json` (see the module doc for why not `jsonschema`).
    pub fn json(&self, topic: &str, log_time_ns: u64, value: &serde_json::Value) {
        let data = match serde_json::to_vec(value) {
            Ok(d) => d,
            Err(e) => {
                tracing::warn!(topic, error = %e, "a JSON trace value did not serialise; not recorded");
                return;
            }
        };
        let mut inner = self.lock();
        let channel = match inner.json_channels.get(topic) {
            Some(&c) => Some(c),
            None => {
                let r = inner
                    .writer_mut()
                    .map(|w| w.add_channel(0, topic, "json", &BTreeMap::new()));
                match r {
                    Some(Ok(c)) => {
                        inner.json_channels.insert(topic.to_string(), c);
                        Some(c)
                    }
                    Some(Err(e)) => {
                        inner.fail(format!("adding channel {topic}: {e}"));
                        None
                    }
                    None => None,
                }
            }
        };
        match channel {
            Some(c) => inner.write_raw(c, log_time_ns, &data),
            None => inner.stats.failed += 1,
        }
    }

    /// What was written and skipped so far.
    pub fn stats(&self) -> RecordStats {
        self.lock().stats
    }

    /// The file being written.
    pub fn path(&self) -> PathBuf {
        self.lock().path.clone()
    }

    /// End the open chunk and write the file out now.
    pub fn flush(&self) -> anyhow::Result<()> {
        let mut inner = self.lock();
        inner.flush_now();
        match &inner.error {
            Some(e) => anyhow::bail!("recording {}: {e}", inner.path.display()),
            None => Ok(()),
        }
    }

    /// Write the summary and footer and close the file. Later writes are ignored (and counted as
    /// failed). An earlier write error is returned here.
    pub fn finish(&self) -> anyhow::Result<()> {
        let mut inner = self.lock();
        inner.finish_writer();
        match &inner.error {
            Some(e) => anyhow::bail!("recording {}: {e}", inner.path.display()),
            None => Ok(()),
        }
    }
}

impl Inner {
    fn writer_mut(&mut self) -> Option<&mut mcap::Writer<BufWriter<File>>> {
        if self.error.is_some() {
            return None;
        }
        self.writer.as_mut()
    }

    fn fail(&mut self, error: String) {
        if self.error.is_none() {
            tracing::warn!(path = %self.path.display(), %error, "recording failed; later messages are not written");
            self.error = Some(error);
        }
    }

    fn write_ros<M: RosMessage>(&mut self, topic: &str, log_time_ns: u64, msg: &M) {
        let Some(channel) = self.ros_channel::<M>(topic) else {
            self.stats.failed += 1;
            return;
        };
        let data = cdr::encode(msg);
        self.write_raw(channel, log_time_ns, &data);
    }

    fn ros_channel<M: RosMessage>(&mut self, topic: &str) -> Option<u16> {
        let key = (topic.to_string(), M::TYPE_NAME);
        if let Some(&c) = self.channels.get(&key) {
            return Some(c);
        }
        let schema = cdr::ros2msg_schema::<M>();
        let writer = self.writer_mut()?;
        let r = writer
            .add_schema(M::TYPE_NAME, "ros2msg", schema.as_bytes())
            .and_then(|s| writer.add_channel(s, topic, "cdr", &BTreeMap::new()));
        match r {
            Ok(c) => {
                self.channels.insert(key, c);
                Some(c)
            }
            Err(e) => {
                self.fail(format!("adding channel {topic} ({}): {e}", M::TYPE_NAME));
                None
            }
        }
    }

    fn write_raw(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) {
        let seq = self.sequences.entry(channel).or_insert(0);
        let sequence = *seq;
        *seq = seq.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel,
            sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let Some(writer) = self.writer_mut() else {
            self.stats.failed += 1;
            return;
        };
        match writer.write_to_known_channel(&header, data) {
            Ok(()) => {
                self.stats.written += 1;
                self.dirty = true;
                if self.last_flush.elapsed() >= self.flush_interval {
                    self.flush_now();
                }
            }
            Err(e) => {
                self.stats.failed += 1;
                self.fail(format!("writing a message: {e}"));
            }
        }
    }

    fn flush_now(&mut self) {
        self.last_flush = Instant::now();
        if !self.dirty {
            return;
        }
        let Some(writer) = self.writer_mut() else {
            return;
        };
        match writer.flush() {
            Ok(()) => {
                self.dirty = false;
                self.stats.flushes += 1;
            }
            Err(e) => self.fail(format!("flushing: {e}")),
        }
    }

    fn finish_writer(&mut self) {
        let Some(mut writer) = self.writer.take() else {
            return;
        };
        if self.error.is_some() {
            // Leave the file as the last successful flush left it: no summary over a gap.
            std::mem::forget(writer);
            return;
        }
        if let Err(e) = writer.finish() {
            self.fail(format!("writing the summary: {e}"));
        }
        let mut out = writer.into_inner();
        if let Err(e) = std::io::Write::flush(&mut out) {
            self.fail(format!("closing: {e}"));
        }
        self.dirty = false;
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        self.finish_writer();
    }
}

/// The background half of the flush guarantee: when nothing is written for a while, the last
/// messages still reach the file within `interval`. Ends when the recorder is gone or finished.
fn spawn_flusher(inner: Weak<Mutex<Inner>>, interval: Duration) -> anyhow::Result<()> {
    // Wake a few times an interval so a message waits at most about one interval.
    let tick = (interval / 4).max(Duration::from_millis(5));
    std::thread::Builder::new()
        .name("mcap-flush".into())
        .spawn(move || {
            loop {
                std::thread::sleep(tick);
                let Some(inner) = inner.upgrade() else {
                    return;
                };
                let mut g = inner.lock().unwrap_or_else(|e| e.into_inner());
                if g.writer.is_none() || g.error.is_some() {
                    return;
                }
                if g.dirty && g.last_flush.elapsed() >= g.flush_interval {
                    g.flush_now();
                }
            }
        })
        .context("starting the recording's flusher thread")?;
    Ok(())
}

/// Any platform, recorded: the frames it drains (decimated per `[record]`), the images it
/// captures and the odometry pose each was taken at (always: they are what the server looked
/// at), and every waypoint, marker, count and question (always), as the ROS 2 messages the
/// challenge's topics carry (`[ros]` topic names and frames). Everything else is delegated.
///
/// Log time is the platform's time: a frame's stamp, an output's `now_ns()` when sent.
pub struct RecordingPlatform<P: Platform> {
    inner: P,
    recorder: Recorder,
    params: RosParams,
    /// The newest odometry drained (speed and yaw rate for the odometry recorded with a
    /// captured image).
    last_odometry: Option<sensors::Odometry>,
}

impl<P: Platform> RecordingPlatform<P> {
    pub fn new(inner: P, recorder: Recorder, params: &RosParams) -> Self {
        RecordingPlatform {
            inner,
            recorder,
            params: params.clone(),
            last_odometry: None,
        }
    }
    pub fn inner(&self) -> &P {
        &self.inner
    }
    pub fn inner_mut(&mut self) -> &mut P {
        &mut self.inner
    }
    pub fn into_inner(self) -> P {
        self.inner
    }
    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }

    /// One frame as its topic's message: decimated (`sensor`) or always (`message`).
    fn record_frame(&mut self, frame: &SensorFrame, decimate: bool) {
        let p = &self.params;
        let r = &self.recorder;
        let t = frame.stamp_ns;
        macro_rules! put {
            ($sensor:expr, $topic:expr, $msg:expr) => {
                if decimate {
                    r.sensor($sensor, $topic, t, $msg)
                } else {
                    r.message($topic, t, $msg)
                }
            };
        }
        match &frame.payload {
            SensorPayload::Image(img) => {
                let m = decode::encode_image(img, &p.camera_frame, t);
                put!(Sensor::Camera, &p.camera_topic, &m);
            }
            SensorPayload::Scan(s) => {
                let m = decode::encode_points(&s.points, &p.map_frame, t);
                put!(Sensor::Scan, &p.scan_topic, &m);
            }
            SensorPayload::Terrain(s) => {
                let m = decode::encode_points(&s.points, &p.map_frame, t);
                put!(Sensor::Terrain, &p.terrain_topic, &m);
            }
            SensorPayload::Traversable(s) => {
                let m = decode::encode_points(&s.points, &p.map_frame, t);
                put!(Sensor::Traversable, &p.traversable_topic, &m);
            }
            SensorPayload::Odometry(o) => {
                self.last_odometry = Some(*o);
                let m = decode::encode_odometry(o, &p.map_frame, &p.sensor_frame, t);
                put!(Sensor::Odometry, &p.odometry_topic, &m);
            }
        }
    }
}

impl<P: Platform> Platform for RecordingPlatform<P> {
    fn now_ns(&self) -> u64 {
        self.inner.now_ns()
    }

    fn drain_frames(&mut self) -> Vec<SensorFrame> {
        let frames = self.inner.drain_frames();
        for f in &frames {
            self.record_frame(f, true);
        }
        frames
    }

    fn capture_image(&mut self) -> Option<SensorFrame> {
        let frame = self.inner.capture_image()?;
        if matches!(frame.payload, SensorPayload::Image(_)) {
            // The pose the image was taken at, as odometry at the image's stamp (the challenge
            // stamps an image with an odometry stamp): a replay pairs the two exactly, however
            // the drained odometry was decimated.
            let odo = sensors::Odometry {
                pose: frame.pose,
                ..self.last_odometry.unwrap_or_default()
            };
            let m = decode::encode_odometry(
                &odo,
                &self.params.map_frame,
                &self.params.sensor_frame,
                frame.stamp_ns,
            );
            self.recorder
                .message(&self.params.odometry_topic, frame.stamp_ns, &m);
        }
        self.record_frame(&frame, false);
        Some(frame)
    }

    fn advance(&mut self, duration_ns: u64) {
        self.inner.advance(duration_ns)
    }

    fn send_waypoint(&mut self, waypoint: Pose2D) -> Result<(), PlatformError> {
        self.inner.send_waypoint(waypoint)?;
        let m = decode::encode_pose2d(&waypoint);
        self.recorder
            .message(&self.params.waypoint_topic, self.inner.now_ns(), &m);
        Ok(())
    }

    fn send_marker(&mut self, marker: Marker) -> Result<(), PlatformError> {
        let now = self.inner.now_ns();
        let m = decode::encode_marker(&marker, &self.params.map_frame, now);
        self.inner.send_marker(marker)?;
        self.recorder.message(&self.params.marker_topic, now, &m);
        Ok(())
    }

    fn send_count(&mut self, count: i32) -> Result<(), PlatformError> {
        self.inner.send_count(count)?;
        self.recorder.message(
            &self.params.count_topic,
            self.inner.now_ns(),
            &ros::Int32 { data: count },
        );
        Ok(())
    }

    fn topics(&self) -> Vec<TopicStatus> {
        self.inner.topics()
    }

    fn check_fresh(&self, sensor: Sensor) -> Result<(), PlatformError> {
        self.inner.check_fresh(sensor)
    }

    fn poll_question(&mut self) -> Option<String> {
        let q = self.inner.poll_question()?;
        self.recorder.message(
            &self.params.question_topic,
            self.inner.now_ns(),
            &ros::StringMsg { data: q.clone() },
        );
        Some(q)
    }

    fn read_only(&self) -> bool {
        self.inner.read_only()
    }
}
