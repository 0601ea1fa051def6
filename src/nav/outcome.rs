//! What the navigator's operations return: plain values in the domain's units (metres, radians,
//! nanoseconds of platform time), unrounded. A face rounds and names them for its readers (the MCP
//! layer's `results.rs`).

use crate::geometry::{OrientedBox, Pose, Vec2};
use crate::handle::Handle;
use crate::motion::executor::explore::ExploreStop;
use crate::motion::executor::orbit::ViewpointOutcome;
use crate::motion::explore::Coverage;
use crate::perception::faces::Face;

/// One thing `ground` saw in the current panorama.
#[derive(Debug, Clone, PartialEq)]
pub struct Sighted {
    pub handle: Handle,
    pub label: String,
    /// The VLM's confidence in this sighting.
    pub confidence: f64,
    /// Whether the record has a measured box (the lidar measured it, now or before).
    pub measured: bool,
    /// Cone-median range from the camera, when this sighting was measured.
    pub range_m: Option<f64>,
    /// Bearing from the robot's heading (rad, positive to the left, wrapped).
    pub bearing_rad: f64,
    /// Elevation of the bearing (rad).
    pub elevation_rad: f64,
    pub bbox: Option<OrientedBox>,
    /// Why an unmeasured sighting was not measured (a gate's code).
    pub gate: Option<&'static str>,
    /// The camera face it was seen in (0 = forward, counter-clockwise).
    pub face: u32,
    /// How its record was seen (see [`Corroboration`]).
    pub seen: Corroboration,
}

/// How many views the graph fused into a record, and by which sources: a record seen once, by
/// one `ground` look, rests on one VLM box (which may be another object boxed as the phrase).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Corroboration {
    pub views: u32,
    pub sources: Vec<&'static str>,
}

impl Corroboration {
    pub fn of(r: &crate::world::graph::ObjectRecord) -> Self {
        Corroboration {
            views: r.observations,
            sources: r.provenance.iter().map(|p| p.code()).collect(),
        }
    }
}

/// A record of the phrase's class seen earlier and not in the current view.
#[derive(Debug, Clone, PartialEq)]
pub struct SeenBefore {
    pub handle: Handle,
    pub label: String,
    pub measured: bool,
    pub bbox: Option<OrientedBox>,
    /// Horizontal distance from the robot to its footprint (measured records).
    pub distance_m: Option<f64>,
    /// Platform time since it was last seen (ns).
    pub last_seen_ago_ns: u64,
    pub seen: Corroboration,
}

/// `ground`: what the camera sees of a phrase now, and what was seen of it before.
#[derive(Debug, Clone)]
pub struct Grounding {
    pub phrase: String,
    pub candidates: Vec<Sighted>,
    pub earlier_seen: Vec<SeenBefore>,
    /// The sensor pose when the image was taken.
    pub robot: Pose,
    /// The face of the first candidate, to show the caller.
    pub face: Option<Face>,
}

/// `nearest` / `farthest`.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub handle: Handle,
    pub label: String,
    pub anchor: Handle,
    /// Distance between the box centres (m).
    pub distance_m: f64,
    /// Every measured candidate but the anchor, with its distance to the anchor (m), nearest first.
    pub ranking: Vec<(Handle, f64)>,
    /// Candidates left out for having no measured box.
    pub skipped_unmeasured: Vec<Handle>,
}

/// `between`: the passage handle and its geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct PassageMinted {
    pub passage: Handle,
    pub a: Handle,
    pub b: Handle,
    /// Width of the gap between the two footprints (m).
    pub gap_m: f64,
    /// The accessible midpoint.
    pub midpoint: Vec2,
}

/// How a drive ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveStatus {
    /// Within the arrival tolerance of the target.
    Arrived,
    /// Moving when the step budget ran out.
    Moved,
    /// The robot stopped making progress before arriving.
    Stalled,
}

/// `drive_to`.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    pub status: DriveStatus,
    pub handle: Handle,
    /// Where the robot is now.
    pub pose: Pose,
    /// Horizontal distance from the robot to the target (footprint or point, m).
    pub distance_m: f64,
    /// Where the controller model predicted the robot would come to rest.
    pub predicted_rest: Vec2,
    pub waypoints_sent: u32,
    /// Platform time the drive took (ns).
    pub elapsed_ns: u64,
    pub note: String,
}

impl Drive {
    /// Distance between the predicted resting place and where the robot is (m).
    pub fn prediction_error_m(&self) -> f64 {
        self.predicted_rest.distance(self.pose.xy())
    }
}

/// `publish`.
#[derive(Debug, Clone, PartialEq)]
pub enum Published {
    /// One object as the Marker answer.
    Marker {
        handle: Handle,
        label: String,
        bbox: OrientedBox,
    },
    /// The number of distinct records (merged duplicates count once).
    Count { count: i32, counted: Vec<Handle> },
}

/// `expand_vocab`.
#[derive(Debug, Clone, PartialEq)]
pub struct VocabularyExpanded {
    pub phrase: String,
    /// Classes added to the detector's vocabulary.
    pub added: Vec<String>,
    /// Parts of the phrase the vocabulary already held: (class, similarity 0 to 1).
    pub already_present: Vec<(String, f64)>,
    /// Parts a fixed vocabulary has no class for.
    pub unavailable: Vec<String>,
    /// Classes in the vocabulary now.
    pub vocabulary_size: usize,
    pub detector: String,
}

/// The record `verify_present` found.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    pub handle: Handle,
    pub label: String,
    pub confidence: f64,
    pub measured: bool,
    pub bbox: Option<OrientedBox>,
}

/// `verify_present`.
#[derive(Debug, Clone, PartialEq)]
pub struct Verification {
    pub phrase: String,
    /// The detector class checked.
    pub class: String,
    /// The best record of the class (highest score in the re-check, else the nearest held).
    pub found: Option<Found>,
    /// Records of the class the re-check observed.
    pub observed: Vec<Handle>,
    /// The admission threshold now in force for the class.
    pub threshold: f64,
    pub frames_checked: usize,
    pub note: String,
}

/// A record that appeared during a call.
#[derive(Debug, Clone, PartialEq)]
pub struct NewRecord {
    pub handle: Handle,
    pub label: String,
    pub measured: bool,
    /// Whether its class matches a phrase asked about in this question.
    pub matches_question: bool,
}

/// `explore`.
#[derive(Debug, Clone, PartialEq)]
pub struct Exploration {
    pub stopped: ExploreStop,
    /// Records minted during the call.
    pub new: Vec<NewRecord>,
    /// The seen area at the end of the call.
    pub coverage: Coverage,
    /// Seen area at the start of the call (m^2).
    pub seen_before_m2: f64,
    /// Frontiers visited (or tried).
    pub steps: u32,
    /// Frontier goals the robot could not reach.
    pub failed_goals: u32,
    pub pose: Pose,
    /// Platform time the call took (ns).
    pub elapsed_ns: u64,
    /// Platform time left before the navigation cutoff (ns).
    pub navigation_left_ns: u64,
    pub note: String,
}

/// One viewpoint of `orbit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewpointVisit {
    pub at: Vec2,
    pub outcome: ViewpointOutcome,
}

/// `orbit`.
#[derive(Debug, Clone, PartialEq)]
pub struct Orbit {
    pub handle: Handle,
    pub label: String,
    pub before: OrientedBox,
    pub after: OrientedBox,
    pub viewpoints: Vec<ViewpointVisit>,
    /// Views folded into the record during the orbit.
    pub views_added: u32,
    pub pose: Pose,
    /// Platform time the orbit took (ns).
    pub elapsed_ns: u64,
    pub note: String,
}
