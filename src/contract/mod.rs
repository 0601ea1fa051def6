//! What crosses between the platform and the server and must have one definition: sensor frames
//! in the challenge's conventions, the Pose2D waypoint, and the VLM box wire format that the sim VLM
//! answers in and the server's VLM client requests.
//!
//! Platform time is `stamp_ns`, nanoseconds since the platform started; in simulation it advances
//! only when the platform is stepped (ARCHITECTURE invariant 8).

pub mod detect;
pub mod platform;
pub mod ros;
pub mod sensors;
pub mod vlm;

pub use detect::{
    Detection, Detector, DetectorError, LabelMatcher, Mask, ModelFile, Segmenter, SharedMatcher,
};
pub use platform::{Marker, Platform, PlatformError, Sensor, TopicStatus};
pub use sensors::{
    Image, Odometry, PointXyzi, Pose2D, RegisteredScan, SensorFrame, SensorPayload, TerrainMap,
    TraversableArea,
};
