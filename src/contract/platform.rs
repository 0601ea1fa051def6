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
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlatformError {
    #[error("the platform is not connected: {0}")]
    Disconnected(String),
    #[error("the platform cannot do that: {0}")]
    Unsupported(String),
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
}
