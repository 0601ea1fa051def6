//! One robot session: the platform, what the server believes (`WorldState`), the passages minted by
//! `between`, and the operations behind the tools. The MCP layer (`server.rs`) parses arguments and
//! shapes results; this file does the work, calling the pure cores (lift, fusion, comparatives,
//! drive watching) and the platform at the edge.
//!
//! The work is split by tool family: `ground.rs` (ground), `drive.rs` (drive_to and the motion
//! helpers), this file (state, sync, comparatives, publish).

mod drive;
mod ground;
mod motion_tools;
mod perceive;

pub use drive::{DriveControl, NoControl};
pub use motion_tools::MotionState;

use std::collections::BTreeMap;

use serde_json::json;

use crate::config::Config;
use crate::contract::{Marker, Platform, Pose2D, SensorFrame, SensorPayload, SharedMatcher};
use crate::geometry::{Bearing, KeepOut, Passage, Pose, Vec2, wrap_angle};
use crate::handle::{Handle, HandleKind};
use crate::motion::model::{ControllerModel, DrivePlan, Target};
use crate::motion::watch::{DriveWatch, Goal, Verdict, WatchParams};
use crate::perception::faces::{Face, FaceParams, faces};
use crate::perception::grounder::Grounder;
use crate::perception::lift::{LiftInput, LiftOutcome, lift};
use crate::perception::size_prior::SizePriors;
use crate::world::comparative::{self, ComparativeError, Extreme};
use crate::world::graph::{ObjectRecord, Observation, Provenance, normalise_label};
use crate::world::state::{StateParams, WorldState};

use super::refusal::Refusal;
use super::results::*;
use super::trace::Trace;

/// A passage minted by `between`.
#[derive(Debug, Clone, PartialEq)]
pub struct PassageRecord {
    pub handle: Handle,
    pub a: Handle,
    pub b: Handle,
    pub passage: Passage,
    pub midpoint: Vec2,
}

/// What one `ground` call learnt about a candidate, beyond its record.
#[derive(Debug, Clone, Copy)]
struct Sighting {
    confidence: f64,
    range_m: Option<f64>,
    bearing: Bearing,
    gate: Option<&'static str>,
    face: u32,
}

/// What `ground` hands back besides its result: the face to show the model.
pub struct GroundOutput {
    pub result: GroundResult,
    pub face: Option<Face>,
}

/// The session.
pub struct Session {
    pub config: Config,
    pub platform: Box<dyn Platform>,
    pub world: WorldState,
    pub passages: BTreeMap<Handle, PassageRecord>,
    pub priors: SizePriors,
    pub model: Box<dyn ControllerModel>,
    pub trace: Option<Trace>,
    /// The 2 Hz perception process, when the platform has a detector.
    pub perception: Option<crate::perception::builder::Perception>,
    /// Phrase-to-class similarity (vocabulary, fusion's label agreement, earlier-seen records).
    pub matcher: SharedMatcher,
    /// The question's clock, the phrases asked about, and the seen area (motion_tools.rs).
    pub motion: MotionState,
}

fn round(v: f64, k: f64) -> f64 {
    (v * k).round() / k
}

fn robot_pose(p: &Pose) -> RobotPose {
    RobotPose {
        x: round(p.x, 1000.0),
        y: round(p.y, 1000.0),
        yaw_deg: round(p.yaw_rad.to_degrees(), 10.0),
    }
}

fn frame_kind(f: &SensorFrame) -> &'static str {
    match f.payload {
        SensorPayload::Image(_) => "image",
        SensorPayload::Scan(_) => "scan",
        SensorPayload::Terrain(_) => "terrain",
        SensorPayload::Traversable(_) => "traversable",
        SensorPayload::Odometry(_) => "odometry",
    }
}

impl Session {
    pub fn new(
        config: Config,
        platform: Box<dyn Platform>,
        model: Box<dyn ControllerModel>,
        trace: Option<Trace>,
    ) -> Self {
        let params = StateParams {
            fusion: config.graph,
            ..StateParams::default()
        };
        let mut s = Session {
            config,
            platform,
            world: WorldState::new(params),
            passages: BTreeMap::new(),
            priors: SizePriors::builtin(),
            model,
            trace,
            perception: None,
            matcher: std::sync::Arc::new(crate::perception::vocab::NormalisedMatcher),
            motion: MotionState::default(),
        };
        s.motion.question_start_ns = s.platform.now_ns();
        s.sync();
        s
    }

    pub fn now_ns(&self) -> u64 {
        self.platform.now_ns()
    }

    pub fn trace(&mut self, kind: &str, body: serde_json::Value) {
        let now = self.platform.now_ns();
        if let Some(t) = self.trace.as_mut() {
            t.event(kind, now, body);
        }
    }

    /// Fold every frame the platform has produced into the world state.
    pub fn sync(&mut self) {
        let frames = self.platform.drain_frames();
        if let Some(t) = self.trace.as_mut() {
            // Odometry is many frames a second: trace the other kinds one by one, odometry as a count.
            let mut odometry = 0u64;
            for f in &frames {
                if matches!(f.payload, SensorPayload::Odometry(_)) {
                    odometry += 1;
                } else {
                    t.event("frame", f.stamp_ns, json!({ "type": frame_kind(f) }));
                }
            }
            if odometry > 0 {
                let last = frames
                    .iter()
                    .rev()
                    .find(|f| matches!(f.payload, SensorPayload::Odometry(_)));
                if let Some(f) = last {
                    let p = f.pose;
                    let pose = [
                        round(p.x, 1000.0),
                        round(p.y, 1000.0),
                        round(p.yaw_rad, 1000.0),
                    ];
                    t.event(
                        "frame",
                        f.stamp_ns,
                        json!({ "type": "odometry", "count": odometry, "pose": pose }),
                    );
                }
            }
        }
        for f in frames {
            self.world.ingest(f);
        }
        self.perceive_if_due();
    }

    pub(crate) fn require_pose(&self) -> Result<(u64, Pose), Refusal> {
        self.world.pose().ok_or_else(|| {
            Refusal::new(
                "no_odometry",
                "no odometry has arrived from the robot yet",
                "Wait a moment and call again; the platform may still be starting.",
            )
        })
    }

    // ---- comparatives ------------------------------------------------------------------------

    pub(crate) fn object(&self, text: &str) -> Result<&ObjectRecord, Refusal> {
        self.world.graph.resolve(text).map_err(Refusal::from)
    }

    fn comparative_refusal(e: ComparativeError) -> Refusal {
        match e {
            ComparativeError::OnlyAnchor => Refusal::new(
                "no_candidates",
                e.to_string(),
                "Pass the candidates' handles from ground; the anchor is never its own answer.",
            ),
            ComparativeError::Unmeasured(h) => Refusal::new(
                "unmeasured",
                format!("{h} has no measured box, so distances to it are unknown"),
                format!("Call drive_to {h} to get closer, then ground it again."),
            ),
            ComparativeError::NoAccessibleMidpoint(m) => Refusal::new(
                "no_accessible_midpoint",
                format!("no traversable point lies within {m} m of the gap between them"),
                "The two objects leave no drivable gap; choose another pair or drive to one of them.",
            ),
        }
    }

    /// `nearest` / `farthest`.
    pub fn comparative(
        &mut self,
        candidates: &[String],
        anchor: &str,
        which: Extreme,
    ) -> Result<ComparativeResult, Refusal> {
        self.sync();
        let a = self.object(anchor)?.clone();
        let mut recs: Vec<&ObjectRecord> = Vec::new();
        for c in candidates {
            let r = self.object(c)?;
            if !recs.iter().any(|x| x.handle == r.handle) {
                recs.push(r);
            }
        }
        let (best, d) =
            comparative::extreme(&recs, &a, which).map_err(Self::comparative_refusal)?;
        let mut ranking: Vec<Ranked> = recs
            .iter()
            .filter(|r| r.handle != a.handle)
            .filter_map(|r| {
                Some(Ranked {
                    handle: r.handle.to_string(),
                    distance_m: round(crate::geometry::object_distance(&r.bbox?, &a.bbox?), 1000.0),
                })
            })
            .collect();
        ranking.sort_by(|x, y| {
            x.distance_m
                .total_cmp(&y.distance_m)
                .then(x.handle.cmp(&y.handle))
        });
        let skipped_unmeasured = recs
            .iter()
            .filter(|r| r.handle != a.handle && !r.measured())
            .map(|r| r.handle.to_string())
            .collect();
        Ok(ComparativeResult {
            handle: best.handle.to_string(),
            label: best.label.clone(),
            anchor: a.handle.to_string(),
            distance_m: round(d, 1000.0),
            ranking,
            skipped_unmeasured,
        })
    }

    /// `between`.
    pub fn between(&mut self, a: &str, b: &str) -> Result<BetweenResult, Refusal> {
        self.sync();
        let (ra, rb) = (self.object(a)?.clone(), self.object(b)?.clone());
        if ra.handle == rb.handle {
            return Err(Refusal::new(
                "same_object",
                format!("{a} and {b} are the same object"),
                "Pass two different objects.",
            ));
        }
        if self.world.traversable.is_empty() {
            return Err(Refusal::new(
                "no_traversable_area",
                "the traversable area has not arrived yet",
                "Wait a moment and call again.",
            ));
        }
        let (passage, midpoint) = comparative::between(
            &ra,
            &rb,
            &self.world.traversable,
            self.config.geometry.midpoint_search_m,
        )
        .map_err(Self::comparative_refusal)?;
        // The same pair asked twice gets the same passage handle.
        let existing = self
            .passages
            .values()
            .find(|p| (p.a, p.b) == (ra.handle, rb.handle) || (p.a, p.b) == (rb.handle, ra.handle))
            .map(|p| p.handle);
        let handle = match existing {
            Some(h) => h,
            None => {
                let h = self.world.graph.mint_passage();
                self.passages.insert(
                    h,
                    PassageRecord {
                        handle: h,
                        a: ra.handle,
                        b: rb.handle,
                        passage,
                        midpoint,
                    },
                );
                h
            }
        };
        Ok(BetweenResult {
            passage: handle.to_string(),
            a: ra.handle.to_string(),
            b: rb.handle.to_string(),
            gap_m: round(passage.segment.length(), 1000.0),
            midpoint: [round(midpoint.x, 1000.0), round(midpoint.y, 1000.0)],
        })
    }

    // ---- drive_to ----------------------------------------------------------------------------

    pub(crate) fn passage(&self, text: &str) -> Result<&PassageRecord, Refusal> {
        let h = self
            .world
            .graph
            .registry()
            .resolve_kind(text, HandleKind::Passage)?;
        self.passages
            .get(&h)
            .ok_or_else(|| Refusal::from(crate::handle::HandleError::Stale(text.to_string())))
    }

    pub(crate) fn face_params(&self) -> FaceParams {
        FaceParams {
            count: self.config.faces.count,
            fov_rad: self.config.faces.fov_rad,
            size_px: self.config.faces.size_px,
        }
    }

    // ---- publish -----------------------------------------------------------------------------

    /// `publish`: one object as the Marker answer, or the count of distinct records.
    pub fn publish_object(&mut self, handle: &str) -> Result<PublishResult, Refusal> {
        self.sync();
        let r = self.object(handle)?.clone();
        let Some(b) = r.bbox else {
            return Err(Refusal::new(
                "unmeasured",
                format!("{} has no measured box to publish", r.handle),
                format!(
                    "Call drive_to {} and ground it again, so the lidar measures it.",
                    r.handle
                ),
            ));
        };
        let marker = Marker {
            ns: r.label.clone(),
            id: i32::try_from(r.handle.number).unwrap_or(i32::MAX),
            bbox: b,
        };
        self.trace(
            "marker",
            json!({ "ns": marker.ns, "id": marker.id, "centre": [b.centre.x, b.centre.y, b.centre.z], "size": [b.size.x, b.size.y, b.size.z], "yaw": b.yaw_rad }),
        );
        self.platform
            .send_marker(marker)
            .map_err(|e| Refusal::new("platform_error", e.to_string(), "Call publish again."))?;
        Ok(PublishResult {
            sent: "marker".into(),
            handle: Some(r.handle.to_string()),
            label: Some(r.label),
            bbox: Some(BoxOut::from(&b)),
            count: None,
            counted: Vec::new(),
        })
    }

    pub fn publish_count(&mut self, handles: &[String]) -> Result<PublishResult, Refusal> {
        self.sync();
        let mut distinct: Vec<Handle> = Vec::new();
        for h in handles {
            let r = self.object(h)?;
            if !distinct.contains(&r.handle) {
                distinct.push(r.handle);
            }
        }
        let count = i32::try_from(distinct.len()).unwrap_or(i32::MAX);
        self.trace("count", json!({ "count": count }));
        self.platform
            .send_count(count)
            .map_err(|e| Refusal::new("platform_error", e.to_string(), "Call publish again."))?;
        Ok(PublishResult {
            sent: "count".into(),
            handle: None,
            label: None,
            bbox: None,
            count: Some(count),
            counted: distinct.iter().map(Handle::to_string).collect(),
        })
    }

    /// The graph as JSON, for the `nav://graph` resource.
    pub fn graph_json(&self) -> serde_json::Value {
        let records: Vec<_> = self
            .world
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
        let passages: Vec<_> = self
            .passages
            .values()
            .map(|p| json!({ "handle": p.handle.to_string(), "a": p.a.to_string(), "b": p.b.to_string(), "midpoint": [p.midpoint.x, p.midpoint.y], "gap_m": p.passage.segment.length() }))
            .collect();
        json!({ "objects": records, "passages": passages })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::PlatformError;
    use crate::motion::model::NullModel;
    use crate::perception::faces::EncodedFace;
    use crate::perception::grounder::GroundFuture;

    /// A platform that has produced nothing yet (a robot still starting), or only odometry.
    struct Silent {
        odometry: bool,
        image: bool,
    }

    impl Platform for Silent {
        fn now_ns(&self) -> u64 {
            0
        }
        fn drain_frames(&mut self) -> Vec<SensorFrame> {
            if !self.odometry {
                return Vec::new();
            }
            let pose = Pose::new(0.0, 0.0, 0.75, 0.0);
            let odo = crate::contract::Odometry {
                pose,
                speed_mps: 0.0,
                yaw_rate_rps: 0.0,
            };
            vec![SensorFrame {
                stamp_ns: 0,
                pose,
                payload: SensorPayload::Odometry(odo),
            }]
        }
        fn capture_image(&mut self) -> Option<SensorFrame> {
            let image = crate::contract::Image {
                width: 1920,
                height: 640,
                rgb: vec![0; 1920 * 640 * 3],
            };
            let pose = Pose::new(0.0, 0.0, 0.75, 0.0);
            self.image.then_some(SensorFrame {
                stamp_ns: 0,
                pose,
                payload: SensorPayload::Image(image),
            })
        }
        fn advance(&mut self, _duration_ns: u64) {}
        fn send_waypoint(&mut self, _w: Pose2D) -> Result<(), PlatformError> {
            Ok(())
        }
        fn send_marker(&mut self, _m: Marker) -> Result<(), PlatformError> {
            Ok(())
        }
        fn send_count(&mut self, _c: i32) -> Result<(), PlatformError> {
            Ok(())
        }
    }

    struct NeverAsked;
    impl Grounder for NeverAsked {
        fn ground<'a>(&'a self, _phrase: &'a str, _face: &'a EncodedFace) -> GroundFuture<'a> {
            Box::pin(async { panic!("the grounder must not be asked without a camera frame") })
        }
    }

    #[test]
    fn no_camera_frame_no_scan_and_no_odometry_are_refusals() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .expect("runtime");
        let mut s = Session::new(
            Config::default(),
            Box::new(Silent {
                odometry: false,
                image: false,
            }),
            Box::new(NullModel),
            None,
        );
        let r = rt.block_on(s.ground("chair", &NeverAsked));
        assert_eq!(r.err().map(|e| e.code), Some("no_camera_frame"));
        assert_eq!(
            s.drive_to("obj_1", &[], &mut NoControl)
                .err()
                .map(|e| e.code),
            Some("no_odometry")
        );
        // A camera image but no lidar scan yet: nothing can be measured.
        let mut s = Session::new(
            Config::default(),
            Box::new(Silent {
                odometry: true,
                image: true,
            }),
            Box::new(NullModel),
            None,
        );
        let r = rt.block_on(s.ground("chair", &NeverAsked));
        assert_eq!(r.err().map(|e| e.code), Some("no_scan"));
        assert_eq!(
            s.between("obj_1", "obj_2").err().map(|e| e.code),
            Some("unknown_handle")
        );
    }
}
