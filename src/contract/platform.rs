//! The `Platform` trait: what the server needs from a robot, whether it is the ROS 2 stack of the
//! challenge, an MCAP replay, or the in-process simulator (`SimPlatform` in `sim/`).
//!
//! Frames come in as [`SensorFrame`] values stamped in platform time; the server sends back the
//! challenge's three outputs: a Pose2D waypoint (`/way_point_with_heading`), a Marker
//! (`/selected_object_marker`) and an Int32 count (`/numerical_response`).

use super::sensors::{Pose2D, SensorFrame};
use crate::geometry::OrientedBox;

/// `visualization_msgs/Marker` as the challenge reads it: frame `map`, type CUBE, action ADD,
/// `ns` = label, `id` = object id, position = box centre, orientation = yaw quaternion,
/// scale = (length, width, height).
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub ns: String,
    pub id: i32,
    pub bbox: OrientedBox,
}

impl Marker {
    /// The yaw-only orientation as a quaternion (x, y, z, w).
    pub fn quaternion(&self) -> [f64; 4] {
        let h = self.bbox.yaw_rad / 2.0;
        [0.0, 0.0, h.sin(), h.cos()]
    }
}

/// Why a platform could not do what was asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlatformError {
    #[error("the platform is not connected: {0}")]
    Disconnected(String),
    #[error("the platform cannot do that: {0}")]
    Unsupported(String),
    /// The newest message on `topic` is older than the configured limit (or none came yet:
    /// `age_s` is `None`).
    #[error("{topic} is stale: newest message {}, limit {limit_s} s", age_text(*.age_s))]
    Stale {
        topic: String,
        age_s: Option<f64>,
        limit_s: f64,
    },
    /// A recording: it can be looked at, not moved.
    #[error("the platform is a recording and cannot move the robot")]
    ReadOnly,
}

fn age_text(age_s: Option<f64>) -> String {
    match age_s {
        Some(a) => format!("{a:.1} s old"),
        None => "never received".into(),
    }
}

/// The sensors a tool can need fresh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sensor {
    Camera,
    Scan,
    Terrain,
    Traversable,
    Odometry,
}

/// One topic's health as `nav://status` shows it: messages received, the recent rate, the age of
/// the newest message, and how many were dropped, by reason (`truncated`, `unknown_encoding`, ...).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct TopicStatus {
    pub topic: String,
    pub messages: u64,
    pub rate_hz: f64,
    pub newest_age_s: Option<f64>,
    pub drops: std::collections::BTreeMap<String, u64>,
}

/// A robot platform.
///
/// In simulation, time passes only through [`Platform::advance`] (lockstep, ARCHITECTURE invariant
/// 8); a live platform's `advance` waits for real time to pass.
pub trait Platform: Send {
    /// Platform time now (ns since start).
    fn now_ns(&self) -> u64;
    /// Frames received since the last call, in stamp order.
    fn drain_frames(&mut self) -> Vec<SensorFrame>;
    /// The newest camera image. The simulator renders it on demand at the current pose; a live
    /// platform returns the latest received image, if any.
    fn capture_image(&mut self) -> Option<SensorFrame>;
    /// Let `duration_ns` of platform time pass while a tool waits.
    fn advance(&mut self, duration_ns: u64);
    fn send_waypoint(&mut self, waypoint: Pose2D) -> Result<(), PlatformError>;
    fn send_marker(&mut self, marker: Marker) -> Result<(), PlatformError>;
    fn send_count(&mut self, count: i32) -> Result<(), PlatformError>;
    /// Each topic's health (`nav://status`); a platform without topics has none.
    fn topics(&self) -> Vec<TopicStatus> {
        Vec::new()
    }
    /// `Err(PlatformError::Stale)` when the newest message of `sensor` is older than the
    /// platform's limit. The simulator renders on demand: never stale.
    fn check_fresh(&self, _sensor: Sensor) -> Result<(), PlatformError> {
        Ok(())
    }
    /// A question text that arrived on the platform (`/challenge_question`), once per new text.
    fn poll_question(&mut self) -> Option<String> {
        None
    }
    /// True for a recording: motion is refused before it starts (`platform_read_only`).
    fn read_only(&self) -> bool {
        false
    }
}

/// A boxed platform is a platform (wrappers such as the recorder hold any platform boxed).
impl<P: Platform + ?Sized> Platform for Box<P> {
    fn now_ns(&self) -> u64 {
        (**self).now_ns()
    }
    fn drain_frames(&mut self) -> Vec<SensorFrame> {
        (**self).drain_frames()
    }
    fn capture_image(&mut self) -> Option<SensorFrame> {
        (**self).capture_image()
    }
    fn advance(&mut self, duration_ns: u64) {
        (**self).advance(duration_ns)
    }
    fn send_waypoint(&mut self, waypoint: Pose2D) -> Result<(), PlatformError> {
        (**self).send_waypoint(waypoint)
    }
    fn send_marker(&mut self, marker: Marker) -> Result<(), PlatformError> {
        (**self).send_marker(marker)
    }
    fn send_count(&mut self, count: i32) -> Result<(), PlatformError> {
        (**self).send_count(count)
    }
    fn topics(&self) -> Vec<TopicStatus> {
        (**self).topics()
    }
    fn check_fresh(&self, sensor: Sensor) -> Result<(), PlatformError> {
        (**self).check_fresh(sensor)
    }
    fn poll_question(&mut self) -> Option<String> {
        (**self).poll_question()
    }
    fn read_only(&self) -> bool {
        (**self).read_only()
    }
}
