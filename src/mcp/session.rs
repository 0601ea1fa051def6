//! One robot session: the platform, what the server believes (`WorldState`), the passages minted by
//! `between`, and the operations behind the tools. The MCP layer (`server.rs`) parses arguments and
//! shapes results; this file does the work, calling the pure cores (lift, fusion, comparatives,
//! drive watching) and the platform at the edge.

use std::collections::BTreeMap;

use serde_json::json;

use crate::config::Config;
use crate::contract::{Marker, Platform, Pose2D, SensorFrame, SensorPayload};
use crate::geometry::{Bearing, Passage, Pose, Vec2, wrap_angle};
use crate::handle::{Handle, HandleKind};
use crate::motion::model::{ControllerModel, Target};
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
            fusion: config.graph.params(),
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
        };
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
    }

    fn require_pose(&self) -> Result<(u64, Pose), Refusal> {
        self.world.pose().ok_or_else(|| {
            Refusal::new(
                "no_odometry",
                "no odometry has arrived from the robot yet",
                "Wait a moment and call again; the platform may still be starting.",
            )
        })
    }

    // ---- ground ------------------------------------------------------------------------------

    /// `ground(phrase)`: faces of the current panorama to the VLM, each box lifted with the lidar.
    pub async fn ground(
        &mut self,
        phrase: &str,
        grounder: &dyn Grounder,
    ) -> Result<GroundOutput, Refusal> {
        self.sync();
        let Some(frame) = self.platform.capture_image() else {
            return Err(Refusal::new(
                "no_camera_frame",
                "no camera image has arrived yet",
                "Wait a moment and call ground again.",
            ));
        };
        self.world.ingest(frame);
        self.sync();
        if self.world.received.scans == 0 {
            return Err(Refusal::new(
                "no_scan",
                "no lidar scan has arrived yet, so nothing can be measured",
                "Wait a moment and call ground again.",
            ));
        }
        let Some(img) = self.world.image.clone() else {
            return Err(Refusal::new(
                "no_camera_frame",
                "no camera image is held",
                "Wait a moment and call ground again.",
            ));
        };
        // The frame carries the sensor pose at its stamp (the platform looks it up in odometry).
        let pose = img.pose;
        let fp = self.face_params();
        let faces = faces(&img.image, &fp).map_err(|e| {
            Refusal::new(
                "bad_camera_frame",
                e.to_string(),
                "The camera image could not be used; call ground again.",
            )
        })?;
        let format = grounder.face_format();
        let mut encoded = Vec::with_capacity(faces.len());
        for f in &faces {
            encoded.push(f.encode(format).map_err(|e| {
                Refusal::new("bad_camera_frame", e.to_string(), "Call ground again.")
            })?);
        }
        // Ask about every face at once; answers are used in face order, so the result does not
        // depend on which reply came first.
        let answers =
            futures::future::join_all(encoded.iter().map(|e| grounder.ground(phrase, e))).await;
        let mut per_face = Vec::with_capacity(answers.len());
        for a in answers {
            match a {
                Ok(boxes) => per_face.push(boxes),
                Err(e) => return Err(Refusal::new(e.code(), e.to_string(), e.hint())),
            }
        }
        self.trace("vlm_boxes", json!({ "phrase": phrase, "per_face": per_face.iter().map(Vec::len).collect::<Vec<_>>() }));

        let params = self.config.lift.params();
        let cam_z = self.config.lift.camera_offset_z_m;
        let mut order: Vec<Handle> = Vec::new();
        let mut info: BTreeMap<Handle, Sighting> = BTreeMap::new();
        let mut unmeasured_seen: Vec<(String, Bearing, Handle)> = Vec::new();
        for (face, boxes) in faces.iter().zip(&per_face) {
            for b in boxes {
                let l = lift(
                    &self.world.scan_map,
                    &self.priors,
                    &params,
                    &LiftInput {
                        face: &face.model,
                        bbox_px: b.bbox_2d,
                        sensor_pose: pose,
                        camera_offset_z_m: cam_z,
                        label: &b.label,
                    },
                );
                let (handle, range, gate) = match &l.outcome {
                    LiftOutcome::Measured(m) if m.bbox.is_some() => {
                        let obs = Observation::measured(
                            &b.label,
                            b.confidence,
                            m.support.clone(),
                            img.stamp_ns,
                            Provenance::Ground,
                        );
                        let mut obs = obs;
                        obs.bearing = Some(l.bearing);
                        obs.view = Some(m.view);
                        (self.world.graph.observe(obs), Some(m.range_m), None)
                    }
                    other => {
                        let gate = match other {
                            LiftOutcome::Gated(g) => Some(g.code()),
                            LiftOutcome::Measured(_) => Some("too_few_points"),
                        };
                        // The same unmeasured thing seen in two overlapping faces: one handle.
                        let label = normalise_label(&b.label);
                        let dup = unmeasured_seen.iter().find(|(lab, br, _)| {
                            *lab == label
                                && wrap_angle(br.azimuth_rad - l.bearing.azimuth_rad).abs()
                                    < 3f64.to_radians()
                        });
                        let h = match dup {
                            Some((_, _, h)) => *h,
                            None => {
                                let h = self.world.graph.observe(Observation::unmeasured(
                                    &b.label,
                                    b.confidence,
                                    l.bearing,
                                    img.stamp_ns,
                                    Provenance::Ground,
                                ));
                                unmeasured_seen.push((label, l.bearing, h));
                                h
                            }
                        };
                        (h, None, gate)
                    }
                };
                if let std::collections::btree_map::Entry::Vacant(e) = info.entry(handle) {
                    order.push(handle);
                    e.insert(Sighting {
                        confidence: b.confidence,
                        range_m: range,
                        bearing: l.bearing,
                        gate,
                        face: face.index,
                    });
                }
            }
        }

        let mut candidates = Vec::new();
        let mut labels: Vec<String> = Vec::new();
        for h in &order {
            let Some(rec) = self.world.graph.get(*h) else {
                continue;
            };
            let Some(Sighting {
                confidence: conf,
                range_m: range,
                bearing,
                gate,
                face,
            }) = info.get(h).copied()
            else {
                continue;
            };
            labels.push(normalise_label(&rec.label));
            candidates.push(Candidate {
                handle: rec.handle.to_string(),
                label: rec.label.clone(),
                confidence: round(conf, 1000.0),
                measured: rec.measured(),
                range_m: range.map(|r| round(r, 100.0)),
                bearing_deg: round(
                    wrap_angle(bearing.azimuth_rad - pose.yaw_rad).to_degrees(),
                    10.0,
                ),
                elevation_deg: round(bearing.elevation_rad.to_degrees(), 10.0),
                bbox: rec.bbox.as_ref().map(BoxOut::from),
                gate: gate.map(str::to_string),
                face,
            });
        }
        let head = phrase
            .split_whitespace()
            .last()
            .map(normalise_label)
            .unwrap_or_default();
        let now = self.platform.now_ns();
        let live: Vec<Handle> = candidates
            .iter()
            .filter_map(|c| crate::handle::Handle::parse(&c.handle).ok())
            .collect();
        let earlier_seen: Vec<EarlierSeen> = self
            .world
            .graph
            .records()
            .filter(|r| !live.contains(&r.handle))
            .filter(|r| {
                let l = normalise_label(&r.label);
                labels.contains(&l) || l == head || l.ends_with(&format!(" {head}"))
            })
            .map(|r| EarlierSeen {
                handle: r.handle.to_string(),
                label: r.label.clone(),
                measured: r.measured(),
                bbox: r.bbox.as_ref().map(BoxOut::from),
                distance_m: r.bbox.map(|b| round(b.distance_xy(pose.xy()), 100.0)),
                last_seen_s_ago: round(now.saturating_sub(r.last_seen_ns) as f64 / 1e9, 10.0),
            })
            .collect();
        if candidates.is_empty() && earlier_seen.is_empty() {
            return Err(Refusal::new(
                "nothing_found",
                format!("no \"{phrase}\" is visible from here and none was seen before"),
                "Call explore to look elsewhere, or rephrase with a more common name for the object (\"sofa\" rather than \"settee\").",
            ));
        }
        let best_face = candidates.first().map(|c| c.face);
        let face = best_face.and_then(|i| faces.into_iter().find(|f| f.index == i));
        Ok(GroundOutput {
            result: GroundResult {
                phrase: phrase.to_string(),
                candidates,
                earlier_seen,
                robot: robot_pose(&pose),
            },
            face,
        })
    }

    // ---- comparatives ------------------------------------------------------------------------

    fn object(&self, text: &str) -> Result<&ObjectRecord, Refusal> {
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

    fn passage(&self, text: &str) -> Result<&PassageRecord, Refusal> {
        let h = self
            .world
            .graph
            .registry()
            .resolve_kind(text, HandleKind::Passage)?;
        self.passages
            .get(&h)
            .ok_or_else(|| Refusal::from(crate::handle::HandleError::Stale(text.to_string())))
    }

    /// `drive_to(handle)`: choose the waypoint with the controller model, send it, and watch
    /// odometry until arrived, stalled or out of budget. Platform time passes inside.
    pub fn drive_to(&mut self, handle: &str, avoid: &[String]) -> Result<DriveResult, Refusal> {
        self.sync();
        for a in avoid {
            match crate::handle::Handle::parse(a)?.kind {
                HandleKind::Object => {
                    self.object(a)?;
                }
                HandleKind::Passage => {
                    self.passage(a)?;
                }
            }
        }
        if !avoid.is_empty() {
            return Err(Refusal::new(
                "keep_out_unsupported",
                "this build's controller model cannot plan around keep-outs yet",
                "Call drive_to without avoid, choosing intermediate targets that stay clear of the area.",
            ));
        }
        let (start_ns, pose) = self.require_pose()?;
        let h = crate::handle::Handle::parse(handle)?;
        let d = self.config.drive.clone();
        let (target, goal, tolerance, mut note) = match h.kind {
            HandleKind::Object => {
                let r = self.object(handle)?;
                match (r.bbox, r.bearing) {
                    (Some(b), _) => (
                        Target::Object {
                            centre: b.centre.xy(),
                        },
                        Goal::Footprint(b),
                        d.arrival_tolerance_m,
                        String::new(),
                    ),
                    (None, Some(br)) => {
                        let step = Vec2::new(br.azimuth_rad.cos(), br.azimuth_rad.sin())
                            * d.unmeasured_step_m;
                        let at = pose.xy() + step;
                        (
                            Target::Point { at },
                            Goal::Point(at),
                            0.3,
                            format!(
                                "{} is unmeasured: stepped {:.1} m along its bearing. Call ground again from here to measure it.",
                                r.handle, d.unmeasured_step_m
                            ),
                        )
                    }
                    (None, None) => {
                        return Err(Refusal::new(
                            "unmeasured",
                            format!("{handle} has neither a box nor a bearing"),
                            "Call ground to find it again.",
                        ));
                    }
                }
            }
            HandleKind::Passage => {
                let p = self.passage(handle)?;
                (
                    Target::Point { at: p.midpoint },
                    Goal::Point(p.midpoint),
                    d.point_tolerance_m,
                    String::new(),
                )
            }
        };
        let plan = self.model.plan(&self.world, &pose, &target);
        self.send_waypoint(plan.waypoint)?;
        let params = WatchParams {
            arrival_tolerance_m: tolerance,
            stall_window_ns: (d.stall_window_s * 1e9) as u64,
            stall_progress_m: d.stall_progress_m,
            step_budget_ns: (d.step_budget_s * 1e9) as u64,
            settle_ns: (d.settle_s * 1e9) as u64,
        };
        let poll_ns = ((d.poll_s * 1e9) as u64).max(1_000_000);
        let mut watch = DriveWatch::new(params, goal, start_ns);
        let verdict = loop {
            self.platform.advance(poll_ns);
            self.sync();
            let Some((stamp, p)) = self.world.pose() else {
                continue;
            };
            let v = watch.observe(stamp, p.xy());
            if v != Verdict::Continue {
                break v;
            }
        };
        let (end_ns, end) = self.require_pose()?;
        let status = match verdict {
            Verdict::Arrived => DriveStatus::Arrived,
            Verdict::Stalled => DriveStatus::Stalled,
            _ => DriveStatus::Moved,
        };
        if note.is_empty() {
            note = match status {
                DriveStatus::Arrived => "Arrived. Call ground to look around from here.".into(),
                DriveStatus::Moved => "Still on the way when the step budget ran out: call drive_to again to continue.".into(),
                DriveStatus::Stalled => "The robot stopped short: its planner found no free path. Try another target or approach.".into(),
            };
        }
        let distance = watch.goal().distance(end.xy());
        Ok(DriveResult {
            status,
            handle: h.to_string(),
            pose: robot_pose(&end),
            distance_m: round(distance, 100.0),
            predicted_rest: [
                round(plan.predicted_rest.x, 1000.0),
                round(plan.predicted_rest.y, 1000.0),
            ],
            prediction_error_m: round(plan.predicted_rest.distance(end.xy()), 100.0),
            waypoints_sent: 1,
            elapsed_s: round(end_ns.saturating_sub(start_ns) as f64 / 1e9, 100.0),
            note,
        })
    }

    fn send_waypoint(&mut self, w: Pose2D) -> Result<(), Refusal> {
        self.trace("pose2d", json!({ "x": w.x, "y": w.y, "theta": w.theta }));
        self.platform.send_waypoint(w).map_err(|e| {
            Refusal::new(
                "platform_error",
                e.to_string(),
                "The robot is not reachable; check the platform and call again.",
            )
        })
    }

    fn face_params(&self) -> FaceParams {
        FaceParams {
            count: self.config.faces.count,
            fov_rad: self.config.faces.fov_deg.to_radians(),
            size_px: self.config.faces.size_px,
        }
    }

    /// The forward camera face now (for attaching to motion results): the view after the move.
    pub fn forward_face(&mut self) -> Option<Face> {
        let frame = self.platform.capture_image()?;
        self.world.ingest(frame);
        let img = self.world.image.as_ref()?;
        let fp = self.face_params();
        faces(&img.image, &fp).ok()?.into_iter().next()
    }

    /// Hold position: a waypoint at the robot's current pose (cancellation, shutdown).
    pub fn hold_position(&mut self) {
        self.sync();
        if let Some((_, p)) = self.world.pose() {
            let _ = self.send_waypoint(Pose2D {
                x: p.x,
                y: p.y,
                theta: p.yaw_rad,
            });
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
            s.drive_to("obj_1", &[]).err().map(|e| e.code),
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
