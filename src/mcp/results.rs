//! Tool results: what the model reads. Structured (each has an output schema) with a text copy.
//! Results may carry measurements the server made (ranges, bearings, boxes): the model can read a
//! number, never author one.
//!
//! Each result is shaped from the navigation core's outcome (`crate::nav::outcome`) by a `From`
//! impl at the end of this file: handles as text, metres rounded to the millimetre or centimetre,
//! angles to a tenth of a degree, platform time in seconds. The rounding is part of the tool
//! contract (`tests/it/mcp_flow.rs`, `tests/it/mcp_python.rs` read these fields).

use schemars::JsonSchema;
use serde::Serialize;
use serde_json::json;

use crate::geometry::{OrientedBox, Pose};
use crate::handle::Handle;
use crate::nav::Navigator;
use crate::nav::outcome::{
    Comparison, Drive, Exploration, Grounding, Orbit, PassageMinted, Published, Verification,
    VocabularyExpanded,
};
use crate::nav::{ExploreStop as CoreExploreStop, outcome};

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
    /// How many views the object graph has fused into this record (detector frames, `ground`
    /// looks, `orbit` views), this one included. One view, from `ground` alone, rests on one VLM
    /// box: look again from closer before relying on it.
    pub views: u32,
    /// What saw it: "detector" (the perception loop), "ground", "orbit".
    pub seen_by: Vec<String>,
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
    /// How many views the object graph has fused into this record.
    pub views: u32,
    /// What saw it: "detector" (the perception loop), "ground", "orbit".
    pub seen_by: Vec<String>,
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

/// How much of the traversable area the robot has seen (within the view range, in line of sight).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct CoverageOut {
    /// Seen traversable area, square metres.
    pub seen_m2: f64,
    /// The whole traversable area, square metres.
    pub traversable_m2: f64,
    /// seen / traversable.
    pub fraction: f64,
    /// Seen area this call added, square metres.
    pub gained_m2: f64,
}

/// A record that appeared during a call.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct SeenOut {
    pub handle: String,
    pub label: String,
    pub measured: bool,
    /// Whether its class matches a phrase asked about in this question.
    pub matches_question: bool,
}

/// Why `explore` stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ExploreStop {
    /// A new record's class matches a phrase passed to ground, expand_vocab or verify_present.
    Found,
    /// No frontier is expected to add enough seen area, or the last visit added almost nothing.
    CoveragePlateau,
    /// The call's frontier visits or platform time ran out: call explore again to go on.
    StepBudget,
    /// The navigation cutoff passed: publish the answer now.
    NavigationCutoff,
    /// The client cancelled the call.
    Cancelled,
}

/// `explore`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct ExploreResult {
    pub stopped: ExploreStop,
    /// Records minted during the call (handles newly seen).
    pub new: Vec<SeenOut>,
    pub coverage: CoverageOut,
    /// Frontiers visited (or tried) this call.
    pub steps: u32,
    /// Frontier goals the robot could not reach this call.
    pub failed_goals: u32,
    pub pose: RobotPose,
    /// Platform time the call took, seconds.
    pub elapsed_s: f64,
    /// Platform time left before the navigation cutoff, seconds.
    pub navigation_left_s: f64,
    pub note: String,
}

/// One viewpoint of `orbit`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct ViewpointOut {
    /// x, y of the viewpoint.
    pub at: [f64; 2],
    /// `viewed`, `skipped_unreachable`, `skipped_prediction`, `stalled`.
    pub outcome: String,
}

/// `orbit`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct OrbitResult {
    pub handle: String,
    pub label: String,
    #[serde(rename = "box_before")]
    pub before: BoxOut,
    #[serde(rename = "box_after")]
    pub after: BoxOut,
    pub viewpoints: Vec<ViewpointOut>,
    /// Views folded into the record during the orbit.
    pub views_added: u32,
    pub pose: RobotPose,
    pub elapsed_s: f64,
    pub note: String,
}

// ---- shaping the core's outcomes ----------------------------------------------------------------

fn round(v: f64, k: f64) -> f64 {
    (v * k).round() / k
}

/// Platform time in seconds, rounded by `k` (10: tenths, 100: hundredths).
fn seconds(ns: u64, k: f64) -> f64 {
    round(ns as f64 / 1e9, k)
}

impl From<&Pose> for RobotPose {
    fn from(p: &Pose) -> Self {
        RobotPose {
            x: round(p.x, 1000.0),
            y: round(p.y, 1000.0),
            yaw_deg: round(p.yaw_rad.to_degrees(), 10.0),
        }
    }
}

impl From<&Grounding> for GroundResult {
    fn from(g: &Grounding) -> Self {
        GroundResult {
            phrase: g.phrase.clone(),
            candidates: g
                .candidates
                .iter()
                .map(|c| Candidate {
                    handle: c.handle.to_string(),
                    label: c.label.clone(),
                    confidence: round(c.confidence, 1000.0),
                    measured: c.measured,
                    range_m: c.range_m.map(|r| round(r, 100.0)),
                    bearing_deg: round(c.bearing_rad.to_degrees(), 10.0),
                    elevation_deg: round(c.elevation_rad.to_degrees(), 10.0),
                    bbox: c.bbox.as_ref().map(BoxOut::from),
                    gate: c.gate.map(str::to_string),
                    face: c.face,
                    views: c.seen.views,
                    seen_by: c.seen.sources.iter().map(|s| s.to_string()).collect(),
                })
                .collect(),
            earlier_seen: g
                .earlier_seen
                .iter()
                .map(|r| EarlierSeen {
                    handle: r.handle.to_string(),
                    label: r.label.clone(),
                    measured: r.measured,
                    bbox: r.bbox.as_ref().map(BoxOut::from),
                    distance_m: r.distance_m.map(|d| round(d, 100.0)),
                    last_seen_s_ago: seconds(r.last_seen_ago_ns, 10.0),
                    views: r.seen.views,
                    seen_by: r.seen.sources.iter().map(|s| s.to_string()).collect(),
                })
                .collect(),
            robot: RobotPose::from(&g.robot),
        }
    }
}

impl From<&Comparison> for ComparativeResult {
    fn from(c: &Comparison) -> Self {
        let mut ranking: Vec<Ranked> = c
            .ranking
            .iter()
            .map(|(h, d)| Ranked {
                handle: h.to_string(),
                distance_m: round(*d, 1000.0),
            })
            .collect();
        // Ties at the millimetre go by handle text, so the order is what the model reads.
        ranking.sort_by(|x, y| {
            x.distance_m
                .total_cmp(&y.distance_m)
                .then(x.handle.cmp(&y.handle))
        });
        ComparativeResult {
            handle: c.handle.to_string(),
            label: c.label.clone(),
            anchor: c.anchor.to_string(),
            distance_m: round(c.distance_m, 1000.0),
            ranking,
            skipped_unmeasured: c.skipped_unmeasured.iter().map(Handle::to_string).collect(),
        }
    }
}

impl From<&PassageMinted> for BetweenResult {
    fn from(p: &PassageMinted) -> Self {
        BetweenResult {
            passage: p.passage.to_string(),
            a: p.a.to_string(),
            b: p.b.to_string(),
            gap_m: round(p.gap_m, 1000.0),
            midpoint: [round(p.midpoint.x, 1000.0), round(p.midpoint.y, 1000.0)],
        }
    }
}

impl From<outcome::DriveStatus> for DriveStatus {
    fn from(s: outcome::DriveStatus) -> Self {
        match s {
            outcome::DriveStatus::Arrived => DriveStatus::Arrived,
            outcome::DriveStatus::Moved => DriveStatus::Moved,
            outcome::DriveStatus::Stalled => DriveStatus::Stalled,
        }
    }
}

impl From<&Drive> for DriveResult {
    fn from(d: &Drive) -> Self {
        DriveResult {
            status: d.status.into(),
            handle: d.handle.to_string(),
            pose: RobotPose::from(&d.pose),
            distance_m: round(d.distance_m, 100.0),
            predicted_rest: [
                round(d.predicted_rest.x, 1000.0),
                round(d.predicted_rest.y, 1000.0),
            ],
            prediction_error_m: round(d.prediction_error_m(), 100.0),
            waypoints_sent: d.waypoints_sent,
            elapsed_s: seconds(d.elapsed_ns, 100.0),
            note: d.note.clone(),
        }
    }
}

impl From<&Published> for PublishResult {
    fn from(p: &Published) -> Self {
        match p {
            Published::Marker {
                handle,
                label,
                bbox,
            } => PublishResult {
                sent: "marker".into(),
                handle: Some(handle.to_string()),
                label: Some(label.clone()),
                bbox: Some(BoxOut::from(bbox)),
                count: None,
                counted: Vec::new(),
            },
            Published::Count { count, counted } => PublishResult {
                sent: "count".into(),
                handle: None,
                label: None,
                bbox: None,
                count: Some(*count),
                counted: counted.iter().map(Handle::to_string).collect(),
            },
        }
    }
}

impl From<&VocabularyExpanded> for VocabResult {
    fn from(v: &VocabularyExpanded) -> Self {
        VocabResult {
            phrase: v.phrase.clone(),
            added: v.added.clone(),
            already_present: v
                .already_present
                .iter()
                .map(|(class, similarity)| PresentClass {
                    class: class.clone(),
                    similarity: round(*similarity, 1000.0),
                })
                .collect(),
            unavailable: v.unavailable.clone(),
            vocabulary_size: v.vocabulary_size,
            detector: v.detector.clone(),
        }
    }
}

impl From<&Verification> for VerifyResult {
    fn from(v: &Verification) -> Self {
        let f = v.found.as_ref();
        VerifyResult {
            phrase: v.phrase.clone(),
            class: v.class.clone(),
            found: f.is_some(),
            handle: f.map(|r| r.handle.to_string()),
            label: f.map(|r| r.label.clone()),
            confidence: f.map(|r| round(r.confidence, 1000.0)),
            measured: f.is_some_and(|r| r.measured),
            bbox: f.and_then(|r| r.bbox.as_ref().map(BoxOut::from)),
            observed: v.observed.iter().map(Handle::to_string).collect(),
            threshold: v.threshold,
            frames_checked: v.frames_checked,
            note: v.note.clone(),
        }
    }
}

impl From<CoreExploreStop> for ExploreStop {
    fn from(s: CoreExploreStop) -> Self {
        match s {
            CoreExploreStop::Found => ExploreStop::Found,
            CoreExploreStop::CoveragePlateau => ExploreStop::CoveragePlateau,
            CoreExploreStop::StepBudget => ExploreStop::StepBudget,
            CoreExploreStop::NavigationCutoff => ExploreStop::NavigationCutoff,
            CoreExploreStop::Cancelled => ExploreStop::Cancelled,
        }
    }
}

impl From<&Exploration> for ExploreResult {
    fn from(e: &Exploration) -> Self {
        let c = &e.coverage;
        ExploreResult {
            stopped: e.stopped.into(),
            new: e
                .new
                .iter()
                .map(|r| SeenOut {
                    handle: r.handle.to_string(),
                    label: r.label.clone(),
                    measured: r.measured,
                    matches_question: r.matches_question,
                })
                .collect(),
            coverage: CoverageOut {
                seen_m2: round(c.seen_m2, 100.0),
                traversable_m2: round(c.traversable_m2, 100.0),
                fraction: round(c.fraction(), 1000.0),
                gained_m2: round(c.seen_m2 - e.seen_before_m2, 100.0),
            },
            steps: e.steps,
            failed_goals: e.failed_goals,
            pose: RobotPose::from(&e.pose),
            elapsed_s: seconds(e.elapsed_ns, 100.0),
            navigation_left_s: seconds(e.navigation_left_ns, 10.0),
            note: e.note.clone(),
        }
    }
}

impl From<&Orbit> for OrbitResult {
    fn from(o: &Orbit) -> Self {
        OrbitResult {
            handle: o.handle.to_string(),
            label: o.label.clone(),
            before: BoxOut::from(&o.before),
            after: BoxOut::from(&o.after),
            viewpoints: o
                .viewpoints
                .iter()
                .map(|v| ViewpointOut {
                    at: [round(v.at.x, 1000.0), round(v.at.y, 1000.0)],
                    outcome: v.outcome.as_str().to_string(),
                })
                .collect(),
            views_added: o.views_added,
            pose: RobotPose::from(&o.pose),
            elapsed_s: seconds(o.elapsed_ns, 100.0),
            note: o.note.clone(),
        }
    }
}

/// The graph as JSON, for the `nav://graph` resource.
pub fn graph_json(nav: &Navigator) -> serde_json::Value {
    let records: Vec<_> = nav
        .world()
        .graph
        .records()
        .map(|r| {
            json!({
                "handle": r.handle.to_string(),
                "label": r.label,
                "confidence": r.confidence,
                "measured": r.measured(),
                "box": r.bbox.as_ref().map(BoxOut::from),
                "observations": r.observations,
                "support_points": r.support.len(),
                "first_seen_ns": r.first_seen_ns,
                "last_seen_ns": r.last_seen_ns,
                "provenance": r.provenance.iter().map(|p| format!("{p:?}").to_lowercase()).collect::<Vec<_>>(),
            })
        })
        .collect();
    let passages: Vec<_> = nav
        .passages()
        .map(|p| json!({ "handle": p.handle.to_string(), "a": p.a.to_string(), "b": p.b.to_string(), "midpoint": [p.midpoint.x, p.midpoint.y], "gap_m": p.passage.segment.length() }))
        .collect();
    json!({ "objects": records, "passages": passages })
}

/// The platform's health as JSON, for the `nav://status` resource: what a model (or the person
/// watching it) checks when a sensor refusal comes.
pub fn status_json(nav: &Navigator) -> serde_json::Value {
    let w = nav.world();
    let r = &w.received;
    json!({
        "platform_time_s": nav.now_ns() as f64 / 1e9,
        "read_only": nav.read_only(),
        "pose": w.pose().map(|(_, p)| RobotPose::from(&p)),
        "received": {
            "odometry": r.odometry,
            "scans": r.scans,
            "terrain": r.terrain,
            "traversable": r.traversable,
            "images": r.images,
        },
        "topics": nav.topics(),
    })
}
