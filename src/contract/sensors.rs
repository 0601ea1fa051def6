//! Sensor frames as the challenge stack publishes them (cmu-platform.md section 1).

use serde::{Deserialize, Serialize};

use crate::geometry::Pose;

/// `geometry_msgs/Pose2D` on `/way_point_with_heading`: a map-frame request. The challenge's
/// converter ignores `theta` (`yawConfig -1`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose2D {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

/// One lidar return or terrain point (`pcl::PointXYZI`), map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PointXyzi {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub intensity: f32,
}

/// `/camera/image`: 360 RGB image, row-major RGB8 (converted from bgr8 at the edge), stamped with the
/// odometry stamp of the pose it was rendered from.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// `/registered_scan`: one sweep registered into the map frame; intensity is the return's
/// reflectivity proxy (the simulator writes the ring index).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RegisteredScan {
    pub points: Vec<PointXyzi>,
}

/// `/terrain_map`: points within about +-5.1 m, intensity = height above the local ground (m).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TerrainMap {
    pub points: Vec<PointXyzi>,
}

/// `/traversable_area`: traversable floor points, z flattened to 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TraversableArea {
    pub points: Vec<PointXyzi>,
}

/// `/state_estimation`: the pose of the sensor (lidar) in the map frame, with the commanded speed
/// and yaw rate as the Unity simulator reports them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    pub pose: Pose,
    pub speed_mps: f64,
    pub yaw_rate_rps: f64,
}

/// What a frame carries.
#[derive(Debug, Clone, PartialEq)]
pub enum SensorPayload {
    Image(Image),
    Scan(RegisteredScan),
    Terrain(TerrainMap),
    Traversable(TraversableArea),
    Odometry(Odometry),
}

/// One stamped sensor message: `pose` is the sensor pose (map <- sensor) at `stamp_ns`.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    pub stamp_ns: u64,
    pub pose: Pose,
    pub payload: SensorPayload,
}
