//! The navigation core: a [`Navigator`] owns one robot session (the platform, what the server
//! believes, the perception process, the controller model, the question's clock, the passages
//! minted by `between`, the label matcher and the trace) and does the work behind every tool. Its
//! operations take domain values (phrases, handles as text) and return domain outcomes
//! ([`outcome`]) or one [`NavError`] with a stable `code()` and a `hint()`.
//!
//! The core knows nothing of MCP: the MCP layer (`crate::mcp`) parses arguments, calls a
//! navigator and shapes its outcomes and errors into tool results; the challenge runner and the
//! agents can hold one without MCP. The work itself lives below: the ground pipeline in
//! [`crate::perception::ground`], the drive, explore and orbit loops in
//! [`crate::motion::executor`], the pure cores (lift, fusion, comparatives, the controller model,
//! the drive watch) where they were.
//!
//! ```no_run
//! # use embodied_nav_mcp::{config::Config, motion::model::NullModel, nav::{Navigator, NoControl}};
//! # fn f(platform: Box<dyn embodied_nav_mcp::contract::Platform>) -> Result<(), embodied_nav_mcp::nav::NavError> {
//! let mut nav = Navigator::new(Config::default(), platform, Box::new(NullModel), None);
//! let drive = nav.drive_to("obj_1", &[], &mut NoControl)?;
//! println!("{:?} at ({:.2}, {:.2})", drive.status, drive.pose.x, drive.pose.y);
//! # Ok(()) }
//! ```

pub mod budget;
pub mod error;
pub mod outcome;
mod robot;
pub mod trace;

pub use crate::motion::executor::explore::ExploreStop;
pub use crate::motion::executor::orbit::ViewpointOutcome;
pub use crate::motion::executor::{DriveControl, NoControl};
pub use error::{NavError, UnmeasuredUse};

use std::collections::{BTreeMap, BTreeSet};

use serde_json::json;

use crate::config::Config;
use crate::contract::{Marker, Platform, PlatformError, Sensor, SharedMatcher, TopicStatus};
use crate::geometry::{KeepOut, Passage, Pose, Vec2, object_distance, wrap_angle};
use crate::handle::{Handle, HandleError, HandleKind};
use crate::motion::executor::drive::{DriveGoal, LegsLimits, LegsOutcome, Replanning, follow_legs};
use crate::motion::executor::explore::ExploreCall;
use crate::motion::executor::orbit::{ViewpointLimits, viewpoint_route};
use crate::motion::executor::{self, DriveError, Pacing, Vehicle};
use crate::motion::model::{ControllerModel, Target};
use crate::motion::orbit::viewpoints;
use crate::motion::seen_area::SeenArea;
use crate::motion::watch::{Goal, Verdict, WatchParams};
use crate::perception::builder::Perception;
use crate::perception::faces::{Face, FaceParams};
use crate::perception::ground::{self, LiftContext};
use crate::perception::grounder::Grounder;
use crate::perception::size_prior::SizePriors;
use crate::perception::vocab::{NormalisedMatcher, Placement};
use crate::world::comparative::{self, Extreme};
use crate::world::graph::{ObjectRecord, Observation, normalise_label};
use crate::world::state::{StateParams, WorldState};

use budget::{Question, think_time_ns};
use error::ComparativeMessage;
use outcome::{
    Comparison, Corroboration, Drive, DriveStatus, Exploration, Found, Grounding, NewRecord, Orbit,
    PassageMinted, Published, SeenBefore, Sighted, Verification, ViewpointVisit,
    VocabularyExpanded,
};
use robot::Robot;
use trace::Trace;

/// A passage minted by `between`.
#[derive(Debug, Clone, PartialEq)]
pub struct PassageRecord {
    pub handle: Handle,
    pub a: Handle,
    pub b: Handle,
    pub passage: Passage,
    pub midpoint: Vec2,
}

impl From<DriveError> for NavError {
    fn from(e: DriveError) -> Self {
        match e {
            DriveError::NoOdometry => NavError::NoOdometry,
            DriveError::Waypoint(e) => NavError::WaypointRefused(e),
        }
    }
}

/// One robot session: see the module doc.
pub struct Navigator {
    config: Config,
    robot: Robot,
    passages: BTreeMap<Handle, PassageRecord>,
    /// Phrase-to-class similarity (vocabulary, fusion's label agreement, earlier-seen records).
    matcher: SharedMatcher,
    question: Question,
    seen: SeenArea,
}

impl Navigator {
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
        let face_params = FaceParams {
            count: config.faces.count,
            fov_rad: config.faces.fov_rad,
            size_px: config.faces.size_px,
        };
        let seen = SeenArea::new(
            config.explore,
            config.explore.observe_step_m,
            config.lift.sensor_height_m,
        );
        let question = Question::starting_at(platform.now_ns());
        let robot = Robot {
            platform,
            world: WorldState::new(params),
            model,
            trace,
            perception: None,
            priors: SizePriors::builtin(),
            face_params,
            camera_offset_z_m: config.lift.camera_offset_z_m,
        };
        let mut nav = Navigator {
            config,
            robot,
            passages: BTreeMap::new(),
            matcher: std::sync::Arc::new(NormalisedMatcher),
            question,
            seen,
        };
        nav.sync();
        nav
    }

    /// Install the perception process (the wiring: a detector per platform) and the label matcher.
    pub fn with_perception(
        mut self,
        perception: Option<Perception>,
        matcher: SharedMatcher,
    ) -> Self {
        self.robot.world.graph.set_matcher(matcher.clone());
        // The matcher is part of the instrument: the trace names it (and its model's hash), so
        // an evaluation's report can say which one ran.
        self.trace(
            "matcher",
            json!({ "name": matcher.name(), "model": matcher.model() }),
        );
        self.matcher = matcher;
        self.robot.perception = perception;
        self.sync();
        self
    }

    // ---- the session's parts, read-only ---------------------------------------------------------

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// What the server believes: pose history, scan map, terrain, traversable area, object graph.
    pub fn world(&self) -> &WorldState {
        &self.robot.world
    }

    /// The perception process, when there is one (its statistics, its vocabulary).
    pub fn perception(&self) -> Option<&Perception> {
        self.robot.perception.as_ref()
    }

    /// The passages `between` minted, by handle.
    pub fn passages(&self) -> impl Iterator<Item = &PassageRecord> {
        self.passages.values()
    }

    /// Platform time now (ns).
    pub fn now_ns(&self) -> u64 {
        self.robot.platform.now_ns()
    }

    // ---- the platform and the world, for the wiring and for tests ------------------------------

    /// The platform, to let its time pass or to send it something directly (tests, demos); call
    /// [`Navigator::sync`] after to fold in what it produced.
    pub fn platform_mut(&mut self) -> &mut dyn Platform {
        self.robot.platform.as_mut()
    }

    /// Put another platform behind the session (a relocated robot), keeping what the server
    /// believes; returns the one replaced.
    pub fn replace_platform(&mut self, platform: Box<dyn Platform>) -> Box<dyn Platform> {
        std::mem::replace(&mut self.robot.platform, platform)
    }

    /// Fold an observation made outside the tools into the object graph (a seeded record).
    pub fn observe(&mut self, observation: Observation) -> Handle {
        self.robot.world.graph.observe(observation)
    }

    /// Fold every frame the platform has produced into the world state (perception runs).
    pub fn sync(&mut self) {
        self.robot.sync();
    }

    /// Record an event in the trace, stamped with platform time.
    pub fn trace(&mut self, kind: &str, body: serde_json::Value) {
        self.robot.trace_event(kind, body);
    }

    fn require_pose(&self) -> Result<(u64, Pose), NavError> {
        self.robot.world.pose().ok_or(NavError::NoOdometry)
    }

    fn object(&self, text: &str) -> Result<&ObjectRecord, NavError> {
        Ok(self.robot.world.graph.resolve(text)?)
    }

    fn passage(&self, text: &str) -> Result<&PassageRecord, NavError> {
        let h = self
            .robot
            .world
            .graph
            .registry()
            .resolve_kind(text, HandleKind::Passage)?;
        self.passages
            .get(&h)
            .ok_or_else(|| NavError::from(HandleError::Stale(text.to_string())))
    }

    // ---- the platform's health (live ROS; the simulator is always fresh) -----------------------

    /// `sensor_stale` when the newest message of one of `sensors` is older than the platform's
    /// limit (`[ros] *_stale_s`).
    pub fn check_fresh(&self, sensors: &[Sensor]) -> Result<(), NavError> {
        for s in sensors {
            match self.robot.platform.check_fresh(*s) {
                Ok(()) => {}
                // Never received: the platform is still starting, as before any frame.
                Err(PlatformError::Stale { age_s: None, .. }) => {
                    return Err(match s {
                        Sensor::Camera => NavError::NoCameraFrame,
                        Sensor::Scan | Sensor::Terrain => NavError::NoScan,
                        Sensor::Traversable => NavError::NoTraversableArea,
                        Sensor::Odometry => NavError::NoOdometry,
                    });
                }
                Err(e @ PlatformError::Stale { .. }) => return Err(NavError::SensorStale(e)),
                Err(PlatformError::ReadOnly) => return Err(NavError::ReadOnly),
                Err(e) => return Err(NavError::WaypointRefused(e)),
            }
        }
        Ok(())
    }

    /// Motion tools refuse on a recording (`platform_read_only`) and without fresh odometry.
    fn check_can_move(&self, sensors: &[Sensor]) -> Result<(), NavError> {
        if self.robot.platform.read_only() {
            return Err(NavError::ReadOnly);
        }
        self.check_fresh(sensors)
    }

    /// Each topic's health, for `nav://status` (empty on the simulator).
    pub fn topics(&self) -> Vec<TopicStatus> {
        self.robot.platform.topics()
    }

    /// Whether the platform is a recording.
    pub fn read_only(&self) -> bool {
        self.robot.platform.read_only()
    }

    /// A question that arrived on the platform (`/challenge_question`): when its text is new, a new
    /// question begins ([`Navigator::begin_question`]) and the text is returned.
    pub fn poll_question(&mut self) -> Result<Option<String>, NavError> {
        let Some(text) = self.robot.platform.poll_question() else {
            return Ok(None);
        };
        self.begin_question()?;
        self.trace("question", json!({ "text": text }));
        Ok(Some(text))
    }

    // ---- the question's clock (budget.rs) ------------------------------------------------------

    /// Motion refuses after the navigation cutoff (540 s of platform time by default).
    pub fn check_navigation_cutoff(&self) -> Result<(), NavError> {
        self.question
            .check_navigation_cutoff(self.now_ns(), &self.config.budget)
    }

    /// Every tool but `publish` refuses once the question's budget (10 minutes) is spent.
    pub fn check_question_budget(&self) -> Result<(), NavError> {
        self.question
            .check_question_budget(self.now_ns(), &self.config.budget)
    }

    /// Remember a phrase the caller asked about (ground, expand_vocab, verify_present): explore
    /// stops when a new record matches one.
    pub fn note_phrase(&mut self, phrase: &str) {
        self.question.note_phrase(phrase);
    }

    /// A new question on the same robot: the question's clock (navigation cutoff, budget) restarts,
    /// the phrases asked about are forgotten and the detector's vocabulary returns to its prior.
    /// The object graph stays: it is what the robot has seen, as on a real robot between questions.
    pub fn begin_question(&mut self) -> Result<(), NavError> {
        self.sync();
        self.question = Question::starting_at(self.now_ns());
        if let Some(p) = self.robot.perception.as_mut() {
            p.reset_question().map_err(NavError::VocabularyReset)?;
        }
        Ok(())
    }

    /// Charge the think time before a tool call (simulation: imitates the model's latency).
    pub fn charge_think_time(&mut self) {
        if let Some(ns) = think_time_ns(&self.config.budget) {
            self.pass_time(ns);
        }
    }

    fn navigation_cutoff_ns(&self) -> u64 {
        self.question.navigation_cutoff_ns(&self.config.budget)
    }

    fn pacing(&self) -> Pacing {
        let d = &self.config.drive;
        Pacing {
            poll_ns: ((d.poll_s * 1e9) as u64).max(1_000_000),
            watch: WatchParams {
                arrival_tolerance_m: d.arrival_tolerance_m,
                stall_window_ns: (d.stall_window_s * 1e9) as u64,
                stall_progress_m: d.stall_progress_m,
                step_budget_ns: (d.step_budget_s * 1e9) as u64,
                settle_ns: (d.settle_s * 1e9) as u64,
            },
        }
    }

    /// Let platform time pass in poll-sized steps, syncing (so perception runs) and folding the
    /// path into the seen area.
    fn pass_time(&mut self, duration_ns: u64) {
        let poll_ns = self.pacing().poll_ns;
        let end = self.now_ns().saturating_add(duration_ns);
        while self.now_ns() < end {
            let step = poll_ns.min(end - self.now_ns());
            self.robot.pass(step);
            self.seen.fold(&self.robot.world, false);
        }
    }

    /// Whether a record's class matches the phrase `p` (normalised): equality, the phrase as the
    /// label's head noun ("chair" names a "dining chair"), or the matcher's judgement.
    fn label_matches(matcher: &SharedMatcher, label: &str, p: &str) -> bool {
        let l = normalise_label(label);
        *p == l || l.ends_with(&format!(" {p}")) || matcher.same(label, p)
    }

    fn matches_question(&self, label: &str) -> bool {
        let m = &self.matcher;
        self.question
            .phrases()
            .iter()
            .any(|p| Self::label_matches(m, label, p))
    }

    // ---- ground (the pipeline: perception/ground.rs) -------------------------------------------

    /// `ground(phrase)`: faces of the current panorama to the VLM, each box lifted with the lidar.
    pub async fn ground(
        &mut self,
        phrase: &str,
        grounder: &dyn Grounder,
    ) -> Result<Grounding, NavError> {
        self.check_fresh(&[Sensor::Camera, Sensor::Scan, Sensor::Odometry])?;
        self.sync();
        self.note_phrase(phrase);
        let Some(frame) = self.robot.platform.capture_image() else {
            return Err(NavError::NoCameraFrame);
        };
        self.robot.world.ingest(frame);
        self.sync();
        if self.robot.world.received.scans == 0 {
            return Err(NavError::NoScan);
        }
        let Some(img) = self.robot.world.image.clone() else {
            return Err(NavError::NoCameraImage);
        };
        // The frame carries the sensor pose at its stamp (the platform looks it up in odometry).
        let pose = img.pose;
        let faces = ground::cut_faces(&img.image, &self.robot.face_params)?;
        let per_face = ground::ask_faces(grounder, phrase, &faces).await?;
        self.trace(
            "vlm_boxes",
            json!({ "phrase": phrase, "per_face": per_face.iter().map(Vec::len).collect::<Vec<_>>() }),
        );
        let lift_params = self.config.lift;
        let robot = &mut self.robot;
        let ctx = LiftContext {
            scan_map: &robot.world.scan_map,
            priors: &robot.priors,
            params: &lift_params,
            camera_offset_z_m: robot.camera_offset_z_m,
        };
        let sightings = ground::lift_answers(
            &mut robot.world.graph,
            &ctx,
            &faces,
            &per_face,
            pose,
            img.stamp_ns,
        );
        let graph = &self.robot.world.graph;
        let mut candidates = Vec::new();
        let mut labels: Vec<String> = Vec::new();
        for s in &sightings {
            let Some(rec) = graph.get(s.handle) else {
                continue;
            };
            labels.push(normalise_label(&rec.label));
            candidates.push(Sighted {
                handle: rec.handle,
                label: rec.label.clone(),
                confidence: s.confidence,
                measured: rec.measured(),
                range_m: s.range_m,
                bearing_rad: wrap_angle(s.bearing.azimuth_rad - pose.yaw_rad),
                elevation_rad: s.bearing.elevation_rad,
                bbox: rec.bbox,
                gate: s.gate,
                face: s.face,
                seen: Corroboration::of(rec),
            });
        }
        let now = self.now_ns();
        let live: Vec<Handle> = candidates.iter().map(|c| c.handle).collect();
        let earlier_seen: Vec<SeenBefore> =
            ground::earlier_seen(graph, phrase, &live, &labels, self.matcher.as_ref())
                .into_iter()
                .map(|r| SeenBefore {
                    handle: r.handle,
                    label: r.label.clone(),
                    measured: r.measured(),
                    bbox: r.bbox,
                    distance_m: r.bbox.map(|b| b.distance_xy(pose.xy())),
                    last_seen_ago_ns: now.saturating_sub(r.last_seen_ns),
                    seen: Corroboration::of(r),
                })
                .collect();
        if candidates.is_empty() && earlier_seen.is_empty() {
            return Err(NavError::NothingFound {
                phrase: phrase.to_string(),
            });
        }
        let best_face = candidates.first().map(|c| c.face);
        let face = best_face.and_then(|i| faces.into_iter().find(|f| f.index == i));
        Ok(Grounding {
            phrase: phrase.to_string(),
            candidates,
            earlier_seen,
            robot: pose,
            face,
        })
    }

    /// The forward camera face now (shown after a move).
    pub fn forward_face(&mut self) -> Option<Face> {
        let frame = self.robot.platform.capture_image()?;
        self.robot.world.ingest(frame);
        let img = self.robot.world.image.as_ref()?;
        ground::cut_faces(&img.image, &self.robot.face_params)
            .ok()?
            .into_iter()
            .next()
    }

    // ---- the perception process: expand_vocab, verify_present ----------------------------------

    /// `expand_vocab(phrase)`: place the phrase's classes in the detector's vocabulary.
    pub fn expand_vocab(&mut self, phrase: &str) -> Result<VocabularyExpanded, NavError> {
        self.sync();
        self.note_phrase(phrase);
        let matcher = self.matcher.clone();
        let Some(p) = self.robot.perception.as_mut() else {
            return Err(NavError::PerceptionOff);
        };
        let placed = p
            .expand(phrase, matcher.as_ref())
            .map_err(NavError::VocabularyRejected)?;
        let mut r = VocabularyExpanded {
            phrase: phrase.to_string(),
            added: Vec::new(),
            already_present: Vec::new(),
            unavailable: Vec::new(),
            vocabulary_size: p.vocabulary().classes().len(),
            detector: p.detector_name().to_string(),
        };
        for pl in placed {
            match pl {
                Placement::Added { class } => r.added.push(class),
                Placement::Present { class, similarity } => {
                    r.already_present.push((class, similarity))
                }
                Placement::Refused { phrase } => r.unavailable.push(phrase),
            }
        }
        if r.added.is_empty() && r.already_present.is_empty() {
            return Err(NavError::VocabFixed {
                phrase: phrase.to_string(),
            });
        }
        self.trace(
            "expand_vocab",
            json!({ "phrase": phrase, "added": r.added }),
        );
        Ok(r)
    }

    /// `verify_present(phrase)`: lower the class's admission threshold, re-check recent frames.
    pub fn verify_present(&mut self, phrase: &str) -> Result<Verification, NavError> {
        self.sync();
        self.note_phrase(phrase);
        let matcher = self.matcher.clone();
        if self.robot.perception.is_none() {
            return Err(NavError::PerceptionOff);
        }
        // The class: the vocabulary's match for the phrase, added first when it is new.
        let placed = self.expand_vocab(phrase)?;
        let class = placed
            .added
            .first()
            .cloned()
            .or_else(|| placed.already_present.first().map(|(c, _)| c.clone()))
            .unwrap_or_else(|| phrase.to_string());
        let robot = &mut self.robot;
        let Some(p) = robot.perception.as_mut() else {
            return Err(NavError::PerceptionOff);
        };
        let (report, frames_checked) = p.verify(
            &class,
            &mut robot.world,
            &robot.face_params,
            robot.camera_offset_z_m,
            &robot.priors,
        );
        let threshold = p.vocabulary().admission(&class, p.params.admission_score);
        let world = &self.robot.world;
        let mut observed: Vec<Handle> = Vec::new();
        let mut best: Option<(Handle, f64)> = None;
        for (h, _, score) in &report.observed {
            let h = world.graph.get(*h).map(|r| r.handle).unwrap_or(*h);
            if !observed.contains(&h) {
                observed.push(h);
            }
            if best.is_none_or(|(_, s)| *score > s) {
                best = Some((h, *score));
            }
        }
        let pose = world.pose().map(|(_, p)| p.xy());
        let held = || {
            world
                .graph
                .records()
                .filter(|r| matcher.same(&r.label, &class) || r.label == class)
                .map(|r| {
                    let d = match (r.bbox, pose) {
                        (Some(b), Some(p)) => b.distance_xy(p),
                        _ => f64::INFINITY,
                    };
                    (r.handle, d)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(h, _)| h)
        };
        let chosen = best.map(|(h, _)| h).or_else(held);
        let found = chosen.and_then(|h| world.graph.get(h)).map(|r| Found {
            handle: r.handle,
            label: r.label.clone(),
            confidence: r.confidence,
            measured: r.measured(),
            bbox: r.bbox,
        });
        let note = match (&found, best) {
            (Some(_), Some(_)) => format!(
                "Found in the re-check of {frames_checked} recent frames at the lowered threshold {threshold}."
            ),
            (Some(_), None) => "Not in the recent frames, but a record of this class was seen earlier; drive_to it to look again.".to_string(),
            (None, _) => format!(
                "Not found in {frames_checked} recent frames even at threshold {threshold}; the class stays lowered, so it is recorded if it comes into view. Explore, or answer that it is not present."
            ),
        };
        Ok(Verification {
            phrase: phrase.to_string(),
            class,
            found,
            observed,
            threshold,
            frames_checked,
            note,
        })
    }

    // ---- comparatives ------------------------------------------------------------------------

    /// `nearest` / `farthest`: the candidate whose box centre is nearest to (farthest from) the
    /// anchor's; never the anchor itself.
    pub fn comparative(
        &mut self,
        candidates: &[String],
        anchor: &str,
        which: Extreme,
    ) -> Result<Comparison, NavError> {
        self.sync();
        let a = self.object(anchor)?.clone();
        let mut recs: Vec<&ObjectRecord> = Vec::new();
        for c in candidates {
            let r = self.object(c)?;
            if !recs.iter().any(|x| x.handle == r.handle) {
                recs.push(r);
            }
        }
        let (best, d) = comparative::extreme(&recs, &a, which)
            .map_err(|e| NavError::Comparative(ComparativeMessage(e)))?;
        let mut ranking: Vec<(Handle, f64)> = recs
            .iter()
            .filter(|r| r.handle != a.handle)
            .filter_map(|r| Some((r.handle, object_distance(&r.bbox?, &a.bbox?))))
            .collect();
        ranking.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
        let skipped_unmeasured = recs
            .iter()
            .filter(|r| r.handle != a.handle && !r.measured())
            .map(|r| r.handle)
            .collect();
        Ok(Comparison {
            handle: best.handle,
            label: best.label.clone(),
            anchor: a.handle,
            distance_m: d,
            ranking,
            skipped_unmeasured,
        })
    }

    /// `between`: the passage between two measured objects (the same pair gets the same handle).
    pub fn between(&mut self, a: &str, b: &str) -> Result<PassageMinted, NavError> {
        self.sync();
        let (ra, rb) = (self.object(a)?.clone(), self.object(b)?.clone());
        if ra.handle == rb.handle {
            return Err(NavError::SameObject {
                a: a.to_string(),
                b: b.to_string(),
            });
        }
        if self.robot.world.traversable.is_empty() {
            return Err(NavError::NoTraversableArea);
        }
        let (passage, midpoint) = comparative::between(
            &ra,
            &rb,
            &self.robot.world.traversable,
            self.config.geometry.midpoint_search_m,
        )
        .map_err(|e| NavError::Comparative(ComparativeMessage(e)))?;
        let existing = self
            .passages
            .values()
            .find(|p| (p.a, p.b) == (ra.handle, rb.handle) || (p.a, p.b) == (rb.handle, ra.handle))
            .map(|p| p.handle);
        let handle = match existing {
            Some(h) => h,
            None => {
                let h = self.robot.world.graph.mint_passage();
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
        Ok(PassageMinted {
            passage: handle,
            a: ra.handle,
            b: rb.handle,
            gap_m: passage.segment.length(),
            midpoint,
        })
    }

    // ---- drive_to (the loop: motion/executor/drive.rs) -----------------------------------------

    /// The keep-outs named by `avoid` (ARCHITECTURE's definitions, widths from `[geometry]`).
    fn keep_outs(&self, avoid: &[String]) -> Result<Vec<KeepOut>, NavError> {
        let g = &self.config.geometry;
        let mut out = Vec::with_capacity(avoid.len());
        for a in avoid {
            match Handle::parse(a)?.kind {
                HandleKind::Object => {
                    let r = self.object(a)?;
                    let Some(b) = r.bbox else {
                        return Err(NavError::Unmeasured {
                            handle: r.handle,
                            wanted_for: UnmeasuredUse::Avoid,
                        });
                    };
                    out.push(KeepOut::near(&b, g.near_margin_m));
                }
                HandleKind::Passage => {
                    let p = self.passage(a)?;
                    out.push(KeepOut::corridor(&p.passage, g.corridor_half_width_m));
                }
            }
        }
        Ok(out)
    }

    /// Resolve `handle` into what a drive aims at; an unmeasured object becomes a bounded step along
    /// its bearing (with the note that says so).
    fn drive_goal(&self, handle: &str, pose: &Pose) -> Result<(DriveGoal, String), NavError> {
        let h = Handle::parse(handle)?;
        let d = &self.config.drive;
        Ok(match h.kind {
            HandleKind::Object => {
                let r = self.object(handle)?;
                match (r.bbox, r.bearing) {
                    (Some(b), _) => (
                        DriveGoal {
                            target: Target::Footprint {
                                bbox: b,
                                tolerance_m: d.arrival_tolerance_m,
                            },
                            goal: Goal::Footprint(b),
                            tolerance_m: d.arrival_tolerance_m,
                        },
                        String::new(),
                    ),
                    (None, Some(br)) => {
                        let step = Vec2::new(br.azimuth_rad.cos(), br.azimuth_rad.sin())
                            * d.unmeasured_step_m;
                        let at = pose.xy() + step;
                        (
                            DriveGoal {
                                target: Target::Point { at },
                                goal: Goal::Point(at),
                                tolerance_m: d.point_tolerance_m,
                            },
                            format!(
                                "{} is unmeasured: stepped {:.1} m along its bearing. Call ground again from here to measure it.",
                                r.handle, d.unmeasured_step_m
                            ),
                        )
                    }
                    (None, None) => {
                        return Err(NavError::NoBearing {
                            handle: handle.to_string(),
                        });
                    }
                }
            }
            HandleKind::Passage => {
                let p = self.passage(handle)?;
                (
                    DriveGoal {
                        target: Target::Crossing {
                            at: p.midpoint,
                            segment: p.passage.segment,
                        },
                        goal: Goal::Point(p.midpoint),
                        tolerance_m: d.point_tolerance_m,
                    },
                    String::new(),
                )
            }
        })
    }

    /// `drive_to(handle, avoid)`: plan legs with the controller model (staying out of the
    /// keep-outs), send them, and watch odometry until arrived, stalled or out of budget.
    pub fn drive_to(
        &mut self,
        handle: &str,
        avoid: &[String],
        ctl: &mut dyn DriveControl,
    ) -> Result<Drive, NavError> {
        self.check_can_move(&[Sensor::Odometry])?;
        self.sync();
        let keep_outs = self.keep_outs(avoid)?;
        let (_, pose) = self.require_pose()?;
        let h = Handle::parse(handle)?;
        let (goal, mut note) = self.drive_goal(handle, &pose)?;
        let pacing = self.pacing();
        let replanning = Replanning {
            leg_switch_m: self.config.motion.leg_switch_m,
            max_replans: self.config.motion.max_replans,
        };
        let out = executor::drive::drive_to(
            &mut self.robot,
            &goal,
            &keep_outs,
            &pacing,
            &replanning,
            ctl,
        )?;
        let status = match out.verdict {
            Verdict::Arrived => DriveStatus::Arrived,
            Verdict::Stalled => DriveStatus::Stalled,
            _ => DriveStatus::Moved,
        };
        if out.cancelled {
            note = "Cancelled: the robot holds its position.".into();
        } else if note.is_empty() {
            note = match status {
                DriveStatus::Arrived => "Arrived. Call ground to look around from here.".into(),
                DriveStatus::Moved => "Still on the way when the step budget ran out: call drive_to again to continue.".into(),
                DriveStatus::Stalled => "The robot stopped short: its planner found no free path. Try another target or approach.".into(),
            };
        }
        if !keep_outs.is_empty() && !out.keeps_out {
            note.push_str(
                " No route found that stays out of every avoided area; the closest was taken.",
            );
        }
        Ok(Drive {
            status,
            handle: h,
            pose: out.pose,
            distance_m: goal.goal.distance(out.pose.xy()),
            predicted_rest: out.predicted_rest,
            waypoints_sent: out.waypoints_sent,
            elapsed_ns: out.end_ns.saturating_sub(out.start_ns),
            note,
        })
    }

    /// Hold position: a waypoint at the robot's current pose (cancellation, shutdown).
    pub fn hold_position(&mut self) {
        executor::hold_position(&mut self.robot);
    }

    // ---- explore (the loop: motion/executor/explore.rs) ----------------------------------------

    /// explore's `found`: a record minted during the call matches a phrase of the question, and no
    /// phrase is still missing from the graph. "Find the X closest to the Y" needs the Y: a new X
    /// while no Y has been seen is no reason to stop looking.
    fn new_matching(
        world: &WorldState,
        known: &BTreeSet<Handle>,
        phrases: &[String],
        matcher: &SharedMatcher,
    ) -> bool {
        let matches = |label: &str| {
            phrases
                .iter()
                .any(|p| Self::label_matches(matcher, label, p))
        };
        world
            .graph
            .records()
            .any(|r| !known.contains(&r.handle) && matches(&r.label))
            && phrases.iter().all(|p| {
                world
                    .graph
                    .records()
                    .any(|r| Self::label_matches(matcher, &r.label, p))
            })
    }

    /// `explore {avoid}`: visit frontiers of the seen area until a new record matches a phrase of
    /// the question while every phrase has a record, coverage plateaus, or the step budget is
    /// spent.
    pub fn explore(
        &mut self,
        avoid: &[String],
        ctl: &mut dyn DriveControl,
    ) -> Result<Exploration, NavError> {
        self.check_can_move(&[Sensor::Odometry, Sensor::Traversable])?;
        self.sync();
        self.check_navigation_cutoff()?;
        let keep_outs = self.keep_outs(avoid)?;
        let (start_ns, _) = self.require_pose()?;
        if self.robot.world.traversable.is_empty() {
            return Err(NavError::NoTraversableArea);
        }
        self.seen.fold(&self.robot.world, true);
        let seen_before_m2 = self.seen.seen_m2();
        let known: BTreeSet<Handle> = self.robot.world.graph.records().map(|r| r.handle).collect();
        let e = &self.config.explore;
        let call = ExploreCall {
            start_ns,
            max_steps: e.max_steps,
            call_budget_s: e.call_budget_s,
            plateau_gain_m2: e.plateau_gain_m2,
            goal_tolerance_m: self.config.drive.point_tolerance_m,
            leg_tolerance_m: e.leg_tolerance_m,
            cutoff_ns: self.navigation_cutoff_ns(),
        };
        let pacing = self.pacing();
        let phrases = self.question.phrases().to_vec();
        let matcher = self.matcher.clone();
        let mut found = |w: &WorldState| Self::new_matching(w, &known, &phrases, &matcher);
        let run = executor::explore::explore(
            &mut self.robot,
            &mut self.seen,
            &keep_outs,
            &call,
            &pacing,
            ctl,
            &mut found,
        )?;
        let (end_ns, end) = self.require_pose()?;
        let new: Vec<NewRecord> = self
            .robot
            .world
            .graph
            .records()
            .filter(|r| !known.contains(&r.handle))
            .map(|r| NewRecord {
                handle: r.handle,
                label: r.label.clone(),
                measured: r.measured(),
                matches_question: self.matches_question(&r.label),
            })
            .collect();
        let note = match run.stopped {
            ExploreStop::Found => {
                "A new object matches what you asked about: ground it to measure it, or use its handle."
            }
            ExploreStop::CoveragePlateau => {
                "Little unseen area is left within reach: ground what you need from here, or drive_to a handle."
            }
            ExploreStop::StepBudget => {
                "The step budget ran out: ground from here, or call explore again to go on."
            }
            ExploreStop::NavigationCutoff => {
                "The navigation cutoff passed: publish your answer now."
            }
            ExploreStop::Cancelled => "Cancelled: the robot holds its position.",
        };
        Ok(Exploration {
            stopped: run.stopped,
            new,
            coverage: self.seen.coverage(),
            seen_before_m2,
            steps: run.steps,
            failed_goals: run.failed_goals,
            pose: end,
            elapsed_ns: end_ns.saturating_sub(start_ns),
            navigation_left_ns: self.navigation_cutoff_ns().saturating_sub(self.now_ns()),
            note: note.to_string(),
        })
    }

    /// The seen area as explore chooses frontiers on it (diagnostics).
    pub fn seen_area(&self) -> &SeenArea {
        &self.seen
    }

    /// The seen fraction of the traversable area so far (after folding in the newest poses).
    pub fn coverage_fraction(&mut self) -> f64 {
        self.seen.fold(&self.robot.world, true);
        self.seen.coverage().fraction()
    }

    // ---- orbit (the viewpoints: motion/orbit.rs; the routes: motion/executor/orbit.rs) ---------

    /// `orbit {handle}`: drive an arc of viewpoints round a measured object; at each, perception
    /// folds the view into the same record. `grounder` (when given) grounds the record's label from
    /// each viewpoint too, which fuses into the record the same way.
    pub async fn orbit(
        &mut self,
        handle: &str,
        grounder: Option<&dyn Grounder>,
        ctl: &mut (dyn DriveControl + Send),
    ) -> Result<Orbit, NavError> {
        self.check_can_move(&[Sensor::Odometry])?;
        self.sync();
        self.check_navigation_cutoff()?;
        let r = self.object(handle)?.clone();
        let Some(before) = r.bbox else {
            return Err(NavError::Unmeasured {
                handle: r.handle,
                wanted_for: UnmeasuredUse::Orbit,
            });
        };
        let (start_ns, pose) = self.require_pose()?;
        let obs_before = r.observations;
        let views = viewpoints(&before, pose.xy(), &self.config.orbit);
        let o = &self.config.orbit;
        let limits = ViewpointLimits {
            search_m: o.viewpoint_search_m,
            max_predicted_error_m: o.max_predicted_error_m,
        };
        let viewpoint_tolerance_m = o.viewpoint_tolerance_m;
        let leg_tolerance_m = self.config.explore.leg_tolerance_m;
        let step_budget_ns = (self.config.drive.step_budget_s * 1e9) as u64;
        let pacing = self.pacing();
        let total = views.len() as f64;
        let mut out = Vec::new();
        for (k, v) in views.iter().enumerate() {
            if ctl.cancelled() {
                tokio::task::block_in_place(|| self.hold_position());
                break;
            }
            if self.now_ns() >= self.navigation_cutoff_ns() {
                break;
            }
            ctl.progress(k as f64, Some(total), "orbit viewpoint");
            let route = viewpoint_route(&self.robot, &mut self.seen, &before, v, &limits)?;
            let legs = match route {
                Ok(legs) => legs,
                Err(skipped) => {
                    out.push(ViewpointVisit {
                        at: v.at,
                        outcome: skipped,
                    });
                    continue;
                }
            };
            let legs_limits = LegsLimits {
                final_tolerance_m: viewpoint_tolerance_m,
                leg_tolerance_m,
                budget_end_ns: self.now_ns() + step_budget_ns,
                cutoff_ns: self.navigation_cutoff_ns(),
            };
            let outcome = tokio::task::block_in_place(|| {
                follow_legs(
                    &mut self.robot,
                    &mut self.seen,
                    &legs,
                    &legs_limits,
                    &pacing,
                    &mut *ctl,
                    &mut |_| false,
                )
            })?;
            match outcome {
                LegsOutcome::Arrived | LegsOutcome::Budget | LegsOutcome::Found => {}
                LegsOutcome::Stalled => {
                    out.push(ViewpointVisit {
                        at: v.at,
                        outcome: ViewpointOutcome::Stalled,
                    });
                    continue;
                }
                LegsOutcome::Cutoff | LegsOutcome::Cancelled => break,
            }
            // The view from here: the perception loop folds it in on sync; grounding the label
            // fuses into the record too. A failed look leaves the record as it was.
            if let Some(g) = grounder {
                let label = r.label.clone();
                let _ = self.ground(&label, g).await;
            }
            out.push(ViewpointVisit {
                at: v.at,
                outcome: ViewpointOutcome::Viewed,
            });
        }
        self.sync();
        let (end_ns, end) = self.require_pose()?;
        let now = self.object(handle)?.clone();
        let after = now.bbox.unwrap_or(before);
        let viewed = out
            .iter()
            .filter(|v| v.outcome == ViewpointOutcome::Viewed)
            .count();
        Ok(Orbit {
            handle: r.handle,
            label: now.label.clone(),
            before,
            after,
            viewpoints: out,
            views_added: now.observations.saturating_sub(obs_before),
            pose: end,
            elapsed_ns: end_ns.saturating_sub(start_ns),
            note: format!(
                "Viewed from {viewed} of {} viewpoints; the box is refitted over every view. Publish or compare with it now.",
                views.len()
            ),
        })
    }

    // ---- publish -----------------------------------------------------------------------------

    /// `publish`: one object as the Marker answer.
    pub fn publish_object(&mut self, handle: &str) -> Result<Published, NavError> {
        self.sync();
        let r = self.object(handle)?.clone();
        let Some(b) = r.bbox else {
            return Err(NavError::Unmeasured {
                handle: r.handle,
                wanted_for: UnmeasuredUse::Publish,
            });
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
        self.robot
            .platform
            .send_marker(marker)
            .map_err(NavError::AnswerRefused)?;
        Ok(Published::Marker {
            handle: r.handle,
            label: r.label,
            bbox: b,
        })
    }

    /// `publish` in count mode: the number of distinct records among `handles`.
    pub fn publish_count(&mut self, handles: &[String]) -> Result<Published, NavError> {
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
        self.robot
            .platform
            .send_count(count)
            .map_err(NavError::AnswerRefused)?;
        Ok(Published::Count {
            count,
            counted: distinct,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::{PlatformError, Pose2D, SensorFrame, SensorPayload};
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
        let mut s = Navigator::new(
            Config::default(),
            Box::new(Silent {
                odometry: false,
                image: false,
            }),
            Box::new(NullModel),
            None,
        );
        let r = rt.block_on(s.ground("chair", &NeverAsked));
        assert_eq!(r.err().map(|e| e.code()), Some("no_camera_frame"));
        assert_eq!(
            s.drive_to("obj_1", &[], &mut NoControl)
                .err()
                .map(|e| e.code()),
            Some("no_odometry")
        );
        // A camera image but no lidar scan yet: nothing can be measured.
        let mut s = Navigator::new(
            Config::default(),
            Box::new(Silent {
                odometry: true,
                image: true,
            }),
            Box::new(NullModel),
            None,
        );
        let r = rt.block_on(s.ground("chair", &NeverAsked));
        assert_eq!(r.err().map(|e| e.code()), Some("no_scan"));
        assert_eq!(
            s.between("obj_1", "obj_2").err().map(|e| e.code()),
            Some("unknown_handle")
        );
    }
}
