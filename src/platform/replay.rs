//! Replay of recorded topics: a rosbag2 folder with MCAP storage, or a bare `.mcap` file (ours or
//! anyone's in the ROS 2 profile), as a read-only [`Platform`].
//!
//! [`Bag`] reads the messages (all files of a folder, each read whole) and sorts them by log time.
//! A file cut short (a crashed recording) is read up to its last complete record; what was lost
//! is reported in [`Bag::warnings`], not as an error.
//!
//! [`ReplayPlatform`] feeds the challenge's topics (names from `[ros]`) through
//! [`FrameAssembler`], exactly as the live backend does, so decoding, pose pairing, drop counting
//! and staleness are the live code paths.
//!
//! ## The replay clock
//! Platform time is the recorded *header-stamp* time. Messages are released in log-time order,
//! each at its log time mapped onto stamp time by one offset: the first sensor message whose header
//! stamp decodes fixes `offset = stamp - log_time` (0 for our simulator's recordings, where log
//! time is the stamp; a live recording logs receipt time). The clock starts where the bag's
//! sensors are all up: the latest of the first camera, scan and odometry messages (those present),
//! so a `ground` right after `open` has an image, a scan and the pose under them.
//! - `Lockstep`: the clock moves only in `advance` (as the simulator's).
//! - `Recorded { rate }`: it follows wall time × `rate` from `open`; `advance` sleeps.
//!
//! Messages are released (decoded and assembled) on `drain_frames`, `capture_image` and
//! `advance`; topic health and staleness are judged at the last release.

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;

use super::cdr;
use super::decode;
use super::frames::{FrameAssembler, Inbound};
use super::params::RosParams;
use crate::contract::ros::{self, RosMessage};
use crate::contract::{
    Marker, Platform, PlatformError, Pose2D, Sensor, SensorFrame, SensorPayload, TopicStatus,
};

/// One recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    pub topic: String,
    /// The schema's name (`sensor_msgs/msg/Image`); empty for a schemaless channel.
    pub schema_name: String,
    /// The channel's message encoding (`cdr` for ROS 2 messages, `json` for our trace).
    pub message_encoding: String,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

/// A recording: every message of its MCAP file(s), in log-time order.
#[derive(Debug, Clone, Default)]
pub struct Bag {
    files: Vec<PathBuf>,
    messages: Vec<BagMessage>,
    warnings: Vec<String>,
}

impl Bag {
    /// Open a rosbag2 folder (MCAP storage: the files its `metadata.yaml` names, else every
    /// `*.mcap` in it) or a bare `.mcap` file.
    pub fn open(path: impl AsRef<Path>) -> anyhow::Result<Bag> {
        let path = path.as_ref();
        let files = if path.is_dir() {
            folder_files(path)?
        } else {
            vec![path.to_path_buf()]
        };
        let mut bag = Bag {
            files: files.clone(),
            ..Bag::default()
        };
        for f in &files {
            let bytes =
                std::fs::read(f).with_context(|| format!("reading the recording {}", f.display()))?;
            bag.read_file(f, &bytes)?;
        }
        // Stable: messages at one log time keep their file order.
        bag.messages.sort_by_key(|m| m.log_time_ns);
        for w in &bag.warnings {
            tracing::warn!(path = %path.display(), "{w}");
        }
        Ok(bag)
    }

    fn read_file(&mut self, path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
        let stream = mcap::MessageStream::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .with_context(|| format!("{} is not an MCAP file", path.display()))?;
        let before = self.messages.len();
        for m in stream {
            match m {
                Ok(m) => self.messages.push(BagMessage {
                    topic: m.channel.topic.clone(),
                    schema_name: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    message_encoding: m.channel.message_encoding.clone(),
                    log_time_ns: m.log_time,
                    data: m.data.into_owned(),
                }),
                Err(e) => {
                    self.warnings.push(format!(
                        "{}: read {} messages, then stopped: {e} (a recording cut short?)",
                        path.display(),
                        self.messages.len() - before
                    ));
                    break;
                }
            }
        }
        Ok(())
    }

    /// The MCAP files read.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
    /// Every message, in log-time order.
    pub fn messages(&self) -> &[BagMessage] {
        &self.messages
    }
    /// What could not be read (a file cut short), one line each.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }
    /// Messages per topic, with the topic's schema name.
    pub fn topics(&self) -> BTreeMap<String, (String, u64)> {
        let mut out: BTreeMap<String, (String, u64)> = BTreeMap::new();
        for m in &self.messages {
            out.entry(m.topic.clone())
                .or_insert_with(|| (m.schema_name.clone(), 0))
                .1 += 1;
        }
        out
    }
}

/// The MCAP files of a rosbag2 folder.
fn folder_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let meta = dir.join("metadata.yaml");
    if meta.is_file() {
        let text = std::fs::read_to_string(&meta)
            .with_context(|| format!("reading {}", meta.display()))?;
        let m = RosbagMetadata::parse(&text);
        if let Some(s) = &m.storage_identifier {
            anyhow::ensure!(
                s == "mcap",
                "{}: storage {s:?} is not supported (MCAP only; convert with `ros2 bag convert`)",
                dir.display()
            );
        }
        if let Some(c) = &m.compression_mode {
            anyhow::ensure!(
                !c.eq_ignore_ascii_case("file"),
                "{}: file-compressed bags are not supported (decompress the .mcap.zstd files first)",
                dir.display()
            );
        }
        if !m.relative_file_paths.is_empty() {
            let files: Vec<PathBuf> = m
                .relative_file_paths
                .iter()
                // As rosbags does: only the name, inside the folder.
                .filter_map(|p| Path::new(p).file_name().map(|n| dir.join(n)))
                .collect();
            if let Some(missing) = files.iter().find(|f| !f.is_file()) {
                anyhow::bail!(
                    "{}: metadata.yaml names {}, which is missing",
                    dir.display(),
                    missing.display()
                );
            }
            return Ok(files);
        }
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap") && p.is_file())
        .collect();
    files.sort();
    anyhow::ensure!(
        !files.is_empty(),
        "{}: no .mcap files (a rosbag2 folder with MCAP storage, or a .mcap file)",
        dir.display()
    );
    Ok(files)
}

/// The few `metadata.yaml` keys replay needs, read line by line (rosbag2 writes them at two
/// spaces under `rosbag2_bagfile_information:`; a value may be quoted).
#[derive(Debug, Default, PartialEq)]
struct RosbagMetadata {
    storage_identifier: Option<String>,
    compression_mode: Option<String>,
    relative_file_paths: Vec<String>,
}

impl RosbagMetadata {
    fn parse(text: &str) -> Self {
        fn value(s: &str) -> String {
            s.trim().trim_matches(|c| c == '"' || c == '\'').to_string()
        }
        let mut m = RosbagMetadata::default();
        let mut in_paths = false;
        for line in text.lines() {
            let t = line.trim();
            if in_paths {
                if let Some(rest) = t.strip_prefix("- ") {
                    m.relative_file_paths.push(value(rest));
                    continue;
                }
                in_paths = false;
            }
            if let Some(rest) = t.strip_prefix("storage_identifier:") {
                m.storage_identifier = Some(value(rest));
            } else if let Some(rest) = t.strip_prefix("compression_mode:") {
                let v = value(rest);
                if !v.is_empty() {
                    m.compression_mode = Some(v);
                }
            } else if let Some(rest) = t.strip_prefix("relative_file_paths:") {
                let rest = rest.trim();
                if let Some(inline) = rest.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
                    m.relative_file_paths.extend(
                        inline
                            .split(',')
                            .map(value)
                            .filter(|s| !s.is_empty()),
                    );
                } else {
                    in_paths = true;
                }
            }
        }
        m
    }
}

/// How the replay clock moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplayPacing {
    /// Only in `advance` (lockstep, as the simulator).
    Lockstep,
    /// With wall time × `rate` from `open` (1: as recorded).
    Recorded { rate: f64 },
}

/// What a recorded topic is to the replay.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Sensor(Sensor),
    Question,
}

/// A recording as a read-only platform (see the module doc for its clock).
pub struct ReplayPlatform {
    bag: Bag,
    /// Message index -> replay time; `None`: a topic replay does not use.
    schedule: Vec<Option<(u64, Role)>>,
    /// The next message to release.
    cursor: usize,
    assembler: FrameAssembler,
    params: RosParams,
    pacing: ReplayPacing,
    /// Lockstep clock, or the replay time at `wall_start`.
    clock_ns: u64,
    wall_start: Instant,
    /// Replay time up to which messages are released.
    released_ns: u64,
    pending: BTreeMap<Sensor, VecDeque<SensorFrame>>,
    newest_image: Option<SensorFrame>,
    questions: VecDeque<String>,
    last_question: Option<String>,
    markers: Vec<(u64, Marker)>,
    counts: Vec<(u64, i32)>,
}

impl ReplayPlatform {
    /// Open a recording (see [`Bag::open`]) with the topic names and limits of `params`.
    pub fn open(
        path: impl AsRef<Path>,
        params: &RosParams,
        pacing: ReplayPacing,
    ) -> anyhow::Result<Self> {
        if let ReplayPacing::Recorded { rate } = pacing {
            anyhow::ensure!(
                rate.is_finite() && rate > 0.0,
                "the replay rate must be a positive number (got {rate})"
            );
        }
        let bag = Bag::open(path.as_ref())?;
        Self::from_bag(bag, params, pacing)
    }

    /// Replay an opened bag.
    pub fn from_bag(bag: Bag, params: &RosParams, pacing: ReplayPacing) -> anyhow::Result<Self> {
        anyhow::ensure!(
            !bag.messages().is_empty(),
            "the recording {} has no messages",
            bag.files()
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        let roles = roles(params);
        let role_of = |topic: &str| roles.iter().find(|(t, _)| t == topic).map(|(_, r)| *r);
        // Log time -> stamp time: the first sensor message whose header stamp decodes.
        let offset: i128 = bag
            .messages()
            .iter()
            .find_map(|m| match role_of(&m.topic) {
                Some(Role::Sensor(s)) => header_stamp(s, m)
                    .map(|stamp| stamp as i128 - m.log_time_ns as i128),
                _ => None,
            })
            .unwrap_or(0);
        let map = |log: u64| (log as i128 + offset).clamp(0, u64::MAX as i128) as u64;
        let schedule: Vec<Option<(u64, Role)>> = bag
            .messages()
            .iter()
            .map(|m| role_of(&m.topic).map(|r| (map(m.log_time_ns), r)))
            .collect();
        let first_of = |sensor: Sensor| {
            schedule
                .iter()
                .flatten()
                .find(|(_, r)| *r == Role::Sensor(sensor))
                .map(|(t, _)| *t)
        };
        let start = [Sensor::Camera, Sensor::Scan, Sensor::Odometry]
            .into_iter()
            .filter_map(first_of)
            .max()
            .or_else(|| schedule.iter().flatten().map(|(t, _)| *t).next())
            .unwrap_or_else(|| map(bag.messages()[0].log_time_ns));
        tracing::info!(
            messages = bag.messages().len(),
            offset_ns = offset as i64,
            start_ns = start,
            "replay opened"
        );
        let mut p = ReplayPlatform {
            bag,
            schedule,
            cursor: 0,
            assembler: FrameAssembler::new(params),
            params: params.clone(),
            pacing,
            clock_ns: start,
            wall_start: Instant::now(),
            released_ns: start,
            pending: BTreeMap::new(),
            newest_image: None,
            questions: VecDeque::new(),
            last_question: None,
            markers: Vec::new(),
            counts: Vec::new(),
        };
        p.release(start);
        Ok(p)
    }

    /// The bag being replayed.
    pub fn bag(&self) -> &Bag {
        &self.bag
    }
    /// Markers the server sent (kept: a recording cannot publish), with the replay time.
    pub fn markers(&self) -> &[(u64, Marker)] {
        &self.markers
    }
    /// Counts the server sent, with the replay time.
    pub fn counts(&self) -> &[(u64, i32)] {
        &self.counts
    }
    /// Whether every recorded message has been released.
    pub fn finished(&self) -> bool {
        self.cursor >= self.bag.messages().len()
    }
    /// The replay time of the last recorded message.
    pub fn end_ns(&self) -> u64 {
        self.schedule
            .iter()
            .rev()
            .flatten()
            .map(|(t, _)| *t)
            .next()
            .unwrap_or(self.released_ns)
    }

    fn clock(&self) -> u64 {
        match self.pacing {
            ReplayPacing::Lockstep => self.clock_ns,
            ReplayPacing::Recorded { rate } => {
                let wall = self.wall_start.elapsed().as_secs_f64() * rate * 1e9;
                self.clock_ns.saturating_add(wall.min(u64::MAX as f64) as u64)
            }
        }
    }

    /// Decode and assemble every message due by `now`.
    fn release(&mut self, now: u64) {
        while self.cursor < self.bag.messages.len() {
            let i = self.cursor;
            let Some((at, role)) = self.schedule[i] else {
                self.cursor += 1;
                continue;
            };
            if at > now {
                break;
            }
            self.cursor += 1;
            match role {
                Role::Question => self.take_question(i),
                Role::Sensor(sensor) => {
                    let frames = match inbound(sensor, &self.bag.messages[i]) {
                        Ok(inb) => self.assembler.push(inb, at),
                        Err(reason) => {
                            self.assembler.count_drop(sensor, reason);
                            Vec::new()
                        }
                    };
                    for f in frames {
                        self.queue(f);
                    }
                }
            }
        }
        self.released_ns = self.released_ns.max(now);
    }

    fn take_question(&mut self, i: usize) {
        let m = &self.bag.messages[i];
        if m.schema_name != ros::StringMsg::TYPE_NAME || m.message_encoding != "cdr" {
            tracing::debug!(topic = %m.topic, schema = %m.schema_name, "question of another type; ignored");
            return;
        }
        match cdr::decode::<ros::StringMsg>(&m.data) {
            Ok(q) => self.questions.push_back(q.data),
            Err(e) => tracing::debug!(error = %e, "an undecodable question; ignored"),
        }
    }

    fn queue(&mut self, frame: SensorFrame) {
        let sensor = match &frame.payload {
            SensorPayload::Image(_) => Sensor::Camera,
            SensorPayload::Scan(_) => Sensor::Scan,
            SensorPayload::Terrain(_) => Sensor::Terrain,
            SensorPayload::Traversable(_) => Sensor::Traversable,
            SensorPayload::Odometry(_) => Sensor::Odometry,
        };
        if sensor == Sensor::Camera {
            self.newest_image = Some(frame.clone());
        }
        let depth = self.params.queue_depth.max(1);
        let q = self.pending.entry(sensor).or_default();
        q.push_back(frame);
        while q.len() > depth {
            q.pop_front();
            self.assembler.count_drop(sensor, "overflow");
        }
    }
}

/// The `[ros]` topics replay feeds, with their roles.
fn roles(p: &RosParams) -> Vec<(String, Role)> {
    vec![
        (p.camera_topic.clone(), Role::Sensor(Sensor::Camera)),
        (p.scan_topic.clone(), Role::Sensor(Sensor::Scan)),
        (p.terrain_topic.clone(), Role::Sensor(Sensor::Terrain)),
        (p.traversable_topic.clone(), Role::Sensor(Sensor::Traversable)),
        (p.odometry_topic.clone(), Role::Sensor(Sensor::Odometry)),
        (p.question_topic.clone(), Role::Question),
    ]
}

/// The type a sensor's topic carries.
fn expected_type(sensor: Sensor) -> &'static str {
    match sensor {
        Sensor::Camera => ros::Image::TYPE_NAME,
        Sensor::Scan | Sensor::Terrain | Sensor::Traversable => ros::PointCloud2::TYPE_NAME,
        Sensor::Odometry => ros::Odometry::TYPE_NAME,
    }
}

/// A recorded message as the assembler's input, or the drop reason.
fn inbound(sensor: Sensor, m: &BagMessage) -> Result<Inbound, &'static str> {
    if m.message_encoding != "cdr" {
        return Err("wrong_encoding");
    }
    if m.schema_name != expected_type(sensor) {
        return Err("wrong_type");
    }
    let cdr_err = |_| "cdr";
    Ok(match sensor {
        Sensor::Camera => Inbound::Image(cdr::decode(&m.data).map_err(cdr_err)?),
        Sensor::Scan => Inbound::Scan(cdr::decode(&m.data).map_err(cdr_err)?),
        Sensor::Terrain => Inbound::Terrain(cdr::decode(&m.data).map_err(cdr_err)?),
        Sensor::Traversable => Inbound::Traversable(cdr::decode(&m.data).map_err(cdr_err)?),
        Sensor::Odometry => Inbound::Odometry(cdr::decode(&m.data).map_err(cdr_err)?),
    })
}

/// The header stamp of a recorded sensor message, if it decodes.
fn header_stamp(sensor: Sensor, m: &BagMessage) -> Option<u64> {
    let header = match inbound(sensor, m).ok()? {
        Inbound::Image(i) => i.header,
        Inbound::Scan(c) | Inbound::Terrain(c) | Inbound::Traversable(c) => c.header,
        Inbound::Odometry(o) => o.header,
    };
    decode::stamp_ns(&header).ok()
}

impl Platform for ReplayPlatform {
    fn now_ns(&self) -> u64 {
        self.clock()
    }

    fn drain_frames(&mut self) -> Vec<SensorFrame> {
        self.release(self.clock());
        let mut out: Vec<SensorFrame> = self
            .pending
            .values_mut()
            .flat_map(|q| q.drain(..))
            .collect();
        out.sort_by_key(|f| f.stamp_ns);
        out
    }

    fn capture_image(&mut self) -> Option<SensorFrame> {
        self.release(self.clock());
        self.newest_image.clone()
    }

    fn advance(&mut self, duration_ns: u64) {
        match self.pacing {
            ReplayPacing::Lockstep => {
                self.clock_ns = self.clock_ns.saturating_add(duration_ns);
            }
            ReplayPacing::Recorded { rate } => {
                std::thread::sleep(Duration::from_secs_f64(duration_ns as f64 * 1e-9 / rate));
            }
        }
        self.release(self.clock());
    }

    fn send_waypoint(&mut self, _waypoint: Pose2D) -> Result<(), PlatformError> {
        Err(PlatformError::ReadOnly)
    }

    fn send_marker(&mut self, marker: Marker) -> Result<(), PlatformError> {
        tracing::info!(ns = %marker.ns, id = marker.id, "replay: marker kept (a recording publishes nothing)");
        self.markers.push((self.clock(), marker));
        Ok(())
    }

    fn send_count(&mut self, count: i32) -> Result<(), PlatformError> {
        tracing::info!(count, "replay: count kept (a recording publishes nothing)");
        self.counts.push((self.clock(), count));
        Ok(())
    }

    fn topics(&self) -> Vec<TopicStatus> {
        self.assembler.status(self.released_ns)
    }

    fn check_fresh(&self, sensor: Sensor) -> Result<(), PlatformError> {
        self.assembler.check_fresh(sensor, self.released_ns)
    }

    fn poll_question(&mut self) -> Option<String> {
        self.release(self.clock());
        while let Some(q) = self.questions.pop_front() {
            if self.last_question.as_deref() != Some(q.as_str()) {
                self.last_question = Some(q.clone());
                return Some(q);
            }
        }
        None
    }

    fn read_only(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_yaml_keys() {
        let text = "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  duration:\n    nanoseconds: 5\n  relative_file_paths:\n    - run_0.mcap\n    - \"run_1.mcap\"\n  starting_time:\n    nanoseconds_since_epoch: 0\n  compression_format: \"\"\n  compression_mode: \"\"\n";
        let m = RosbagMetadata::parse(text);
        assert_eq!(m.storage_identifier.as_deref(), Some("mcap"));
        assert_eq!(m.relative_file_paths, vec!["run_0.mcap", "run_1.mcap"]);
        assert_eq!(m.compression_mode, None);
        let inline = RosbagMetadata::parse("  relative_file_paths: [a.mcap, 'b.mcap']\n");
        assert_eq!(inline.relative_file_paths, vec!["a.mcap", "b.mcap"]);
    }
}
