//! Tool results: what the model reads. Structured (each has an output schema) with a text copy.
//! Results may carry measurements the server made (ranges, bearings, boxes): the model can read a
//! number, never author one.

use schemars::JsonSchema;
use serde::Serialize;

use crate::geometry::OrientedBox;

/// An oriented box in the map frame.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct BoxOut {
    /// Centre (x, y, z), metres.
    pub centre: [f64; 3],
    /// Length (along yaw), width, height, metres.
    pub size: [f64; 3],
    pub yaw_deg: f64,
}

impl From<&OrientedBox> for BoxOut {
    fn from(b: &OrientedBox) -> Self {
        let r = |v: f64| (v * 1000.0).round() / 1000.0;
        BoxOut {
            centre: [r(b.centre.x), r(b.centre.y), r(b.centre.z)],
            size: [r(b.size.x), r(b.size.y), r(b.size.z)],
            yaw_deg: (b.yaw_rad.to_degrees() * 10.0).round() / 10.0,
        }
    }
}

/// One candidate of `ground`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Candidate {
    pub handle: String,
    pub label: String,
    pub confidence: f64,
    /// Whether the lidar measured it (a box and a range); unmeasured candidates have a bearing only.
    pub measured: bool,
    /// Range from the camera, metres (measured candidates).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range_m: Option<f64>,
    /// Bearing from the robot's heading, degrees, positive to the left.
    pub bearing_deg: f64,
    /// Elevation of the bearing, degrees.
    pub elevation_deg: f64,
    #[serde(skip_serializing_if = "Option::is_none", rename = "box")]
    pub bbox: Option<BoxOut>,
    /// Why an unmeasured candidate was not measured (a gate's code).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gate: Option<String>,
    /// Which camera face it was seen in (0 = forward, counter-clockwise).
    pub face: u32,
}

/// An object seen earlier and not in the current view.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct EarlierSeen {
    pub handle: String,
    pub label: String,
    pub measured: bool,
    #[serde(skip_serializing_if = "Option::is_none", rename = "box")]
    pub bbox: Option<BoxOut>,
    /// Horizontal distance from the robot to its footprint, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
    /// Seconds of platform time since it was last seen.
    pub last_seen_s_ago: f64,
}

/// `ground`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct GroundResult {
    pub phrase: String,
    /// What the camera sees now.
    pub candidates: Vec<Candidate>,
    /// Records of the same class seen earlier and no longer in view.
    pub earlier_seen: Vec<EarlierSeen>,
    /// The robot's pose when the image was taken: x, y (m), yaw (deg).
    pub robot: RobotPose,
}

/// A robot pose for results.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct RobotPose {
    pub x: f64,
    pub y: f64,
    pub yaw_deg: f64,
}

/// `nearest` / `farthest`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct ComparativeResult {
    pub handle: String,
    pub label: String,
    pub anchor: String,
    /// Distance between the box centres, metres.
    pub distance_m: f64,
    /// Every measured candidate's distance to the anchor, nearest first.
    pub ranking: Vec<Ranked>,
    /// Candidates left out because they have no measured box yet (drive closer and ground them).
    pub skipped_unmeasured: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Ranked {
    pub handle: String,
    pub distance_m: f64,
}

/// `between`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct BetweenResult {
    /// The passage handle: `drive_to` goes through it, `avoid` keeps out of its corridor.
    pub passage: String,
    pub a: String,
    pub b: String,
    /// Width of the gap between the two footprints, metres.
    pub gap_m: f64,
    /// The accessible midpoint (the traversable point nearest the gap's middle): x, y.
    pub midpoint: [f64; 2],
}

/// How a drive ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DriveStatus {
    /// Within the arrival tolerance of the target.
    Arrived,
    /// Moving when the step budget ran out: call again to continue.
    Moved,
    /// The robot stopped making progress before arriving.
    Stalled,
}

/// `drive_to`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct DriveResult {
    pub status: DriveStatus,
    pub handle: String,
    /// Where the robot is now.
    pub pose: RobotPose,
    /// Horizontal distance from the robot to the target (an object's footprint, or a point), metres.
    pub distance_m: f64,
    /// Where the controller model predicted the robot would come to rest: x, y.
    pub predicted_rest: [f64; 2],
    /// Distance between the predicted resting place and where the robot is, metres.
    pub prediction_error_m: f64,
    pub waypoints_sent: u32,
    /// Platform time the drive took, seconds.
    pub elapsed_s: f64,
    pub note: String,
}

/// `publish`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct PublishResult {
    /// `marker` (object reference) or `count` (numerical answer).
    pub sent: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub handle: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none", rename = "box")]
    pub bbox: Option<BoxOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count: Option<i32>,
    /// The distinct records counted (merged duplicates count once).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub counted: Vec<String>,
}

/// The placeholder result type of tools a later part builds (they always refuse `not_built`).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct HandlesResult {
    pub handles: Vec<String>,
}

/// `expand_vocab`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct VocabResult {
    pub phrase: String,
    /// Classes added to the detector's vocabulary for the rest of the question.
    pub added: Vec<String>,
    /// Parts of the phrase the vocabulary already held, and as which class.
    pub already_present: Vec<PresentClass>,
    /// Parts a fixed vocabulary has no class for (the detector cannot see them; ground still can).
    pub unavailable: Vec<String>,
    /// Classes in the vocabulary now.
    pub vocabulary_size: usize,
    pub detector: String,
}

/// A phrase part matched to a class held.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct PresentClass {
    pub class: String,
    /// Label-matcher similarity of the part to the class, 0 to 1.
    pub similarity: f64,
}

/// `verify_present`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct VerifyResult {
    pub phrase: String,
    /// The detector class checked.
    pub class: String,
    pub found: bool,
    /// The best record of the class (highest score in the re-check, else the nearest record held).
    pub handle: Option<String>,
    pub label: Option<String>,
    pub confidence: Option<f64>,
    pub measured: bool,
    pub bbox: Option<BoxOut>,
    /// Records of the class the re-check observed.
    pub observed: Vec<String>,
    /// The admission threshold now in force for the class.
    pub threshold: f64,
    /// Recent frames re-checked.
    pub frames_checked: usize,
    pub note: String,
}
