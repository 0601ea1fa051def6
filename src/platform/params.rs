//! `[ros]` and `[record]`: the live and recorded backends' settings. Topic names, frames and rates
//! default to the CMU VLA challenge's (`../shared/reference/cmu-platform.md` section 1); limits
//! are this project's choices, each documented where it lives.

use serde::{Deserialize, Serialize};

/// `[ros]`: the ROS 2 backend (`serve --ros`) and the simulator's ROS 2 node (`sim ros`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RosParams {
    /// DDS domain id; `None`: `ROS_DOMAIN_ID` from the environment, else 0.
    pub domain_id: Option<u16>,
    /// Addresses the DDS participant may use (invariant 7: loopback only unless a robot's
    /// configuration names its interfaces, e.g. `["127.0.0.1", "192.168.1.20"]`).
    pub interfaces: Vec<String>,
    /// The 360 camera (`sensor_msgs/Image`, bgr8 or rgb8).
    pub camera_topic: String,
    /// The lidar scan registered in the map frame (`sensor_msgs/PointCloud2`).
    pub scan_topic: String,
    /// The local terrain map, intensity = height above ground (`sensor_msgs/PointCloud2`).
    pub terrain_topic: String,
    /// The traversable area, z flattened to 0 (`sensor_msgs/PointCloud2`).
    pub traversable_topic: String,
    /// The sensor's pose in the map frame (`nav_msgs/Odometry`).
    pub odometry_topic: String,
    /// The question (`std_msgs/String`, repeated at 1 Hz by the challenge).
    pub question_topic: String,
    /// The waypoint out (`geometry_msgs/Pose2D`).
    pub waypoint_topic: String,
    /// The object answer out (`visualization_msgs/Marker`).
    pub marker_topic: String,
    /// The numerical answer out (`std_msgs/Int32`).
    pub count_topic: String,
    /// The simulator's clock (`rosgraph_msgs/Clock`), published by `sim ros`.
    pub clock_topic: String,
    /// Frame of map-frame outputs (markers) and of map-frame clouds.
    pub map_frame: String,
    /// Frame id of the camera image.
    pub camera_frame: String,
    /// Child frame of the odometry (the lidar).
    pub sensor_frame: String,
    /// A tool that needs the camera refuses with `sensor_stale` when its newest image is older
    /// than this (s). The challenge publishes at 10 Hz; a few missed frames are tolerated.
    pub camera_stale_s: f64,
    /// The same for the scan and the terrain map (5 Hz on the challenge).
    pub scan_stale_s: f64,
    /// The same for odometry (100-200 Hz on the challenge).
    pub odometry_stale_s: f64,
    /// The same for the traversable area (1 Hz on the challenge; it changes rarely).
    pub traversable_stale_s: f64,
    /// How much odometry the stamp-indexed pose history keeps (s): an image is paired with the
    /// pose at its header stamp, so this bounds how late an image may arrive.
    pub pose_history_s: f64,
    /// An image whose stamp is farther than this from every odometry stamp is paired with no
    /// pose and dropped (`no_pose`); the challenge stamps images with an odometry stamp (0.001 s).
    pub pose_match_tolerance_s: f64,
    /// An image or cloud stamped after the newest odometry waits for odometry to catch up, at
    /// most this long in receipt time (s); then it is paired with the nearest pose within
    /// `pose_match_tolerance_s` or dropped (`no_pose`). Odometry comes at 100-200 Hz, so a
    /// wait longer than a few of its periods means odometry has stopped.
    pub pose_wait_s: f64,
    /// `nav://status` rates are measured over the messages received in this recent window (s);
    /// long enough to hold several messages of the 1 Hz traversable area.
    pub rate_window_s: f64,
    /// Frames kept for the server between tool calls, per topic; older ones are dropped
    /// (`overflow`), so a model thinking for a minute cannot fill memory with images.
    pub queue_depth: usize,
    /// `serve --ros` waits this long (s) at start for the first odometry, so that platform time
    /// (ROS time, from odometry stamps) is known before the first tool call; when none comes it
    /// starts anyway with a warning (platform time 0 until odometry arrives).
    pub connect_wait_s: f64,
}

impl Default for RosParams {
    fn default() -> Self {
        RosParams {
            domain_id: None,
            interfaces: vec!["127.0.0.1".into()],
            camera_topic: "/camera/image".into(),
            scan_topic: "/registered_scan".into(),
            terrain_topic: "/terrain_map".into(),
            traversable_topic: "/traversable_area".into(),
            odometry_topic: "/state_estimation".into(),
            question_topic: "/challenge_question".into(),
            waypoint_topic: "/way_point_with_heading".into(),
            marker_topic: "/selected_object_marker".into(),
            count_topic: "/numerical_response".into(),
            clock_topic: "/clock".into(),
            map_frame: "map".into(),
            camera_frame: "camera".into(),
            sensor_frame: "sensor".into(),
            camera_stale_s: 2.0,
            scan_stale_s: 2.0,
            odometry_stale_s: 0.5,
            traversable_stale_s: 10.0,
            pose_history_s: 10.0,
            pose_match_tolerance_s: 0.05,
            pose_wait_s: 0.5,
            rate_window_s: 5.0,
            queue_depth: 20,
            connect_wait_s: 10.0,
        }
    }
}

/// `[record]`: what `--record FILE` writes (MCAP, ROS 2 profile).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RecordParams {
    /// Keep one camera image in this many (images dominate a recording's size).
    pub camera_every: u32,
    /// Keep one scan and one terrain map in this many.
    pub scan_every: u32,
    /// Keep one odometry message in this many.
    pub odometry_every: u32,
    /// The longest a written message may wait in memory before the file is flushed (s): a crash
    /// loses at most this much.
    pub flush_interval_s: f64,
}

impl Default for RecordParams {
    fn default() -> Self {
        RecordParams {
            camera_every: 1,
            scan_every: 1,
            odometry_every: 1,
            flush_interval_s: 1.0,
        }
    }
}
