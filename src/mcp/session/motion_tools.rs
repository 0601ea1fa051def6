//! `explore`, `orbit`, and the question's clock: the navigation cutoff and question budget (platform
//! time since the question began), and the think time charged before every tool call in simulation.
//!
//! Both tools drive along paths through the traversable area in legs the waypoint converter accepts
//! (each leg's waypoint chosen by the controller model), advancing platform time in poll-sized steps
//! with `sync()` so that perception runs through every move, and watching a [`DriveControl`] for
//! cancellation (the robot then holds position) and to report progress.

use std::collections::BTreeSet;

use super::*;
use crate::geometry::KeepOut;
use crate::motion::explore::{CoverageMap, FrontierChoice};
use crate::motion::orbit::viewpoints;

/// What the motion tools keep between calls: the question's start, the phrases asked about, and
/// the seen area.
#[derive(Debug, Default)]
pub struct MotionState {
    /// Platform time the question began (the session's start).
    pub question_start_ns: u64,
    /// Normalised phrases passed to ground, expand_vocab and verify_present since then.
    pub phrases: Vec<String>,
    coverage: Option<CoverageMap>,
    /// The newest pose folded into the coverage, and where the last observation was made.
    observed_until_ns: Option<u64>,
    last_observed_at: Option<Vec2>,
    terrain_stamp_ns: Option<u64>,
    scan_points_folded: usize,
}

/// How a sequence of legs ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LegsOutcome {
    Arrived,
    Stalled,
    /// The call's platform-time budget ran out.
    Budget,
    Cutoff,
    Cancelled,
    /// Something the caller watches for happened (explore: a matching record).
    Found,
}

impl Session {
    fn elapsed_question_ns(&self) -> u64 {
        self.now_ns().saturating_sub(self.motion.question_start_ns)
    }

    fn navigation_cutoff_ns(&self) -> u64 {
        self.motion.question_start_ns + (self.config.budget.navigation_cutoff_s * 1e9) as u64
    }

    fn navigation_left_s(&self) -> f64 {
        round(
            self.navigation_cutoff_ns().saturating_sub(self.now_ns()) as f64 / 1e9,
            10.0,
        )
    }

    /// Motion tools refuse after the navigation cutoff (540 s of platform time by default).
    pub fn check_navigation_cutoff(&self) -> Result<(), Refusal> {
        if self.now_ns() >= self.navigation_cutoff_ns() {
            return Err(Refusal::new(
                "navigation_cutoff",
                format!(
                    "the navigation cutoff ({} s of platform time since the question began) has passed",
                    self.config.budget.navigation_cutoff_s
                ),
                "Do not move any more: publish your answer now with the handles you have.",
            ));
        }
        Ok(())
    }

    /// Every tool but `publish` refuses once the question's budget (10 minutes) is spent.
    pub fn check_question_budget(&self) -> Result<(), Refusal> {
        if self.elapsed_question_ns() as f64 >= self.config.budget.question_s * 1e9 {
            return Err(Refusal::new(
                "question_budget_spent",
                format!(
                    "the question's budget ({} s of platform time) is spent",
                    self.config.budget.question_s
                ),
                "Publish your answer now; no other tool is served any more.",
            ));
        }
        Ok(())
    }

    /// Remember a phrase the model asked about (ground, expand_vocab, verify_present): explore stops
    /// when a new record matches one.
    pub fn note_phrase(&mut self, phrase: &str) {
        for part in crate::perception::vocab::class_phrases(phrase) {
            let p = normalise_label(&part);
            if !p.is_empty() && !self.motion.phrases.contains(&p) {
                self.motion.phrases.push(p);
            }
        }
    }

    /// A new question on the same robot: the question's clock (navigation cutoff, budget) restarts,
    /// the phrases asked about are forgotten and the detector's vocabulary returns to its prior.
    /// The object graph stays: it is what the robot has seen, as on a real robot between questions.
    pub fn begin_question(&mut self) -> Result<(), Refusal> {
        self.sync();
        self.motion.question_start_ns = self.now_ns();
        self.motion.phrases.clear();
        if let Some(p) = self.perception.as_mut() {
            p.reset_question().map_err(|e| {
                Refusal::new(
                    "detector_error",
                    e.to_string(),
                    "The detector's vocabulary could not be reset; call expand_vocab again.",
                )
            })?;
        }
        Ok(())
    }

    /// Whether a record's class matches the phrase `p` (normalised): equality, the phrase as the
    /// label's head noun ("chair" names a "dining chair"), or the matcher's judgement.
    fn label_matches(&self, label: &str, p: &str) -> bool {
        let l = normalise_label(label);
        *p == l || l.ends_with(&format!(" {p}")) || self.matcher.same(label, p)
    }

    /// Whether a record's class matches a phrase asked about.
    fn matches_question(&self, label: &str) -> bool {
        self.motion
            .phrases
            .iter()
            .any(|p| self.label_matches(label, p))
    }

    /// Whether every phrase asked about has a record of its class in the graph.
    fn every_phrase_seen(&self) -> bool {
        self.motion.phrases.iter().all(|p| {
            self.world
                .graph
                .records()
                .any(|r| self.label_matches(&r.label, p))
        })
    }

    fn poll_ns(&self) -> u64 {
        ((self.config.drive.poll_s * 1e9) as u64).max(1_000_000)
    }

    /// Let platform time pass in poll-sized steps, syncing (so perception runs) and folding the
    /// path into the seen area.
    fn pass_time(&mut self, duration_ns: u64) {
        let end = self.now_ns().saturating_add(duration_ns);
        while self.now_ns() < end {
            let step = self.poll_ns().min(end - self.now_ns());
            self.platform.advance(step);
            self.sync();
            self.update_coverage();
        }
    }

    /// Charge the think time before a tool call (simulation: imitates the model's latency).
    pub fn charge_think_time(&mut self) {
        let s = self.config.budget.think_time_s.unwrap_or(0.0);
        if s > 0.0 && s.is_finite() {
            self.pass_time((s * 1e9) as u64);
        }
    }

    // ---- coverage ------------------------------------------------------------------------------

    fn sensor_ground_z(&self, pose: &Pose) -> f64 {
        pose.z - self.config.lift.sensor_height_m
    }

    /// Fold new poses, terrain maps and (when `catch_up_scan`) the accumulated scan into the seen
    /// area. Cheap when nothing changed.
    fn fold_coverage(&mut self, catch_up_scan: bool) {
        if self.motion.coverage.is_none() {
            if self.world.traversable.is_empty() {
                return;
            }
            let params = self.config.explore;
            self.motion.coverage = Some(CoverageMap::new(
                self.world.traversable.points().copied(),
                params,
            ));
        }
        let Some((now_stamp, now_pose)) = self.world.pose() else {
            return;
        };
        let ground = self.sensor_ground_z(&now_pose);
        let Some(map) = self.motion.coverage.as_mut() else {
            return;
        };
        if catch_up_scan && self.world.scan_map.len() != self.motion.scan_points_folded {
            self.motion.scan_points_folded = self.world.scan_map.len();
            map.mark_occluders(
                self.world
                    .scan_map
                    .points()
                    .map(|p| (Vec2::new(p[0] as f64, p[1] as f64), p[2] as f64 - ground)),
            );
        }
        if let Some((stamp, t)) = &self.world.terrain
            && self.motion.terrain_stamp_ns != Some(*stamp)
        {
            self.motion.terrain_stamp_ns = Some(*stamp);
            // Terrain intensity is the height above the locally estimated ground.
            map.mark_occluders(
                t.points
                    .iter()
                    .map(|p| (Vec2::new(p.x as f64, p.y as f64), p.intensity as f64)),
            );
        }
        let from = self.motion.observed_until_ns.map_or(0, |s| s + 1);
        let step = self.config.explore.observe_step_m;
        let mut last = self.motion.last_observed_at;
        for (_, p) in self.world.poses_between(from, now_stamp) {
            let xy = p.xy();
            if last.is_none_or(|l| l.distance(xy) >= step) {
                map.observe(xy);
                last = Some(xy);
            }
        }
        self.motion.last_observed_at = last;
        self.motion.observed_until_ns = Some(now_stamp);
    }

    fn update_coverage(&mut self) {
        self.fold_coverage(false);
    }

    fn coverage_out(&self, before_m2: f64) -> CoverageOut {
        let c = self
            .motion
            .coverage
            .as_ref()
            .map(|m| m.coverage())
            .unwrap_or(crate::motion::explore::Coverage {
                seen_m2: 0.0,
                traversable_m2: 0.0,
            });
        CoverageOut {
            seen_m2: round(c.seen_m2, 100.0),
            traversable_m2: round(c.traversable_m2, 100.0),
            fraction: round(c.fraction(), 1000.0),
            gained_m2: round(c.seen_m2 - before_m2, 100.0),
        }
    }

    fn seen_m2(&self) -> f64 {
        self.motion
            .coverage
            .as_ref()
            .map_or(0.0, |m| m.coverage().seen_m2)
    }

    // ---- keep-outs and legs --------------------------------------------------------------------

    /// Drive through `legs` (the last one with `final_tolerance_m`), each leg's waypoint chosen by
    /// the controller model. `found` is asked after every poll.
    fn drive_legs(
        &mut self,
        legs: &[Vec2],
        final_tolerance_m: f64,
        budget_end_ns: u64,
        ctl: &mut dyn DriveControl,
        found: &mut dyn FnMut(&Session) -> bool,
    ) -> Result<LegsOutcome, Refusal> {
        let d = self.config.drive.clone();
        let poll_ns = self.poll_ns();
        for (i, &leg) in legs.iter().enumerate() {
            let last = i + 1 == legs.len();
            let (start_ns, pose) = self.require_pose()?;
            let plan = self
                .model
                .plan(&self.world, &pose, &Target::Point { at: leg });
            self.send_waypoint(plan.waypoint)?;
            let tolerance = if last {
                final_tolerance_m
            } else {
                self.config.explore.leg_tolerance_m
            };
            let params = WatchParams {
                arrival_tolerance_m: tolerance,
                stall_window_ns: (d.stall_window_s * 1e9) as u64,
                stall_progress_m: d.stall_progress_m,
                step_budget_ns: (d.step_budget_s * 1e9) as u64,
                settle_ns: if last { (d.settle_s * 1e9) as u64 } else { 0 },
            };
            let mut watch = DriveWatch::new(params, Goal::Point(leg), start_ns);
            loop {
                if ctl.cancelled() {
                    self.hold_position();
                    return Ok(LegsOutcome::Cancelled);
                }
                if self.now_ns() >= self.navigation_cutoff_ns() {
                    self.hold_position();
                    return Ok(LegsOutcome::Cutoff);
                }
                if self.now_ns() >= budget_end_ns {
                    return Ok(LegsOutcome::Budget);
                }
                self.platform.advance(poll_ns);
                self.sync();
                self.update_coverage();
                if found(self) {
                    return Ok(LegsOutcome::Found);
                }
                let Some((stamp, p)) = self.world.pose() else {
                    continue;
                };
                match watch.observe(stamp, p.xy()) {
                    Verdict::Continue => {}
                    Verdict::Arrived => break,
                    Verdict::Stalled => return Ok(LegsOutcome::Stalled),
                    // A leg out of its own budget counts as stalled: the frontier is given up.
                    Verdict::Moved => return Ok(LegsOutcome::Stalled),
                }
            }
        }
        Ok(LegsOutcome::Arrived)
    }

    // ---- explore -------------------------------------------------------------------------------

    /// `explore {avoid}`: visit frontiers of the seen area until a new record matches a phrase of
    /// the question while every phrase has a record (see `new_matching`), coverage plateaus, or the
    /// step budget is spent.
    pub fn explore(
        &mut self,
        avoid: &[String],
        ctl: &mut dyn DriveControl,
    ) -> Result<ExploreResult, Refusal> {
        self.sync();
        self.check_navigation_cutoff()?;
        let keep_outs = self.keep_outs(avoid)?;
        let (start_ns, _) = self.require_pose()?;
        if self.world.traversable.is_empty() {
            return Err(Refusal::new(
                "no_traversable_area",
                "the traversable area has not arrived yet",
                "Wait a moment and call again.",
            ));
        }
        self.fold_coverage(true);
        let before_m2 = self.seen_m2();
        let known: BTreeSet<Handle> = self.world.graph.records().map(|r| r.handle).collect();
        let e = self.config.explore;
        let budget_end_ns = start_ns + (e.call_budget_s * 1e9) as u64;
        let mut failed: Vec<Vec2> = Vec::new();
        let mut steps = 0u32;
        let stopped = loop {
            if self.new_matching(&known) {
                break ExploreStop::Found;
            }
            if steps >= e.max_steps || self.now_ns() >= budget_end_ns {
                break ExploreStop::StepBudget;
            }
            let (_, pose) = self.require_pose()?;
            let choice: Option<FrontierChoice> = self
                .motion
                .coverage
                .as_ref()
                .and_then(|m| m.choose(pose.xy(), &keep_outs, &failed));
            let Some(choice) = choice else {
                break ExploreStop::CoveragePlateau;
            };
            steps += 1;
            let seen_before = self.seen_m2();
            let elapsed = self.now_ns().saturating_sub(start_ns) as f64;
            ctl.progress(
                elapsed / 1e9,
                Some(e.call_budget_s),
                &format!(
                    "frontier {steps}: {:.0} m away, about {:.0} m2 unseen",
                    choice.cost_m, choice.gain_m2
                ),
            );
            self.trace(
                "explore_frontier",
                json!({ "goal": [round(choice.goal.x, 1000.0), round(choice.goal.y, 1000.0)], "legs": choice.legs.len(), "gain_m2": round(choice.gain_m2, 100.0), "cost_m": round(choice.cost_m, 100.0) }),
            );
            let mut found = |s: &Session| s.new_matching(&known);
            let outcome = self.drive_legs(
                &choice.legs,
                self.config.drive.point_tolerance_m,
                budget_end_ns,
                ctl,
                &mut found,
            )?;
            match outcome {
                LegsOutcome::Arrived => {
                    if self.seen_m2() - seen_before < e.plateau_gain_m2
                        && self
                            .motion
                            .coverage
                            .as_ref()
                            .is_some_and(|m| m.is_seen(choice.goal))
                    {
                        // Arrived and saw nearly nothing new: the estimate was wrong here; do
                        // not come back.
                        failed.push(choice.goal);
                    }
                }
                LegsOutcome::Stalled => failed.push(choice.goal),
                LegsOutcome::Budget => break ExploreStop::StepBudget,
                LegsOutcome::Cutoff => break ExploreStop::NavigationCutoff,
                LegsOutcome::Cancelled => break ExploreStop::Cancelled,
                LegsOutcome::Found => break ExploreStop::Found,
            }
        };
        let (end_ns, end) = self.require_pose()?;
        let new: Vec<SeenOut> = self
            .world
            .graph
            .records()
            .filter(|r| !known.contains(&r.handle))
            .map(|r| SeenOut {
                handle: r.handle.to_string(),
                label: r.label.clone(),
                measured: r.measured(),
                matches_question: self.matches_question(&r.label),
            })
            .collect();
        let note = match stopped {
            ExploreStop::Found => "A new object matches what you asked about: ground it to measure it, or use its handle.".to_string(),
            ExploreStop::CoveragePlateau => "Little unseen area is left within reach: ground what you need from here, or drive_to a handle.".to_string(),
            ExploreStop::StepBudget => "The step budget ran out: ground from here, or call explore again to go on.".to_string(),
            ExploreStop::NavigationCutoff => "The navigation cutoff passed: publish your answer now.".to_string(),
            ExploreStop::Cancelled => "Cancelled: the robot holds its position.".to_string(),
        };
        Ok(ExploreResult {
            stopped,
            new,
            coverage: self.coverage_out(before_m2),
            steps,
            failed_goals: failed.len() as u32,
            pose: robot_pose(&end),
            elapsed_s: round(end_ns.saturating_sub(start_ns) as f64 / 1e9, 100.0),
            navigation_left_s: self.navigation_left_s(),
            note,
        })
    }

    /// explore's `found`: a record minted during the call matches a phrase of the question, and no
    /// phrase is still missing from the graph. "Find the X closest to the Y" needs the Y: a new X
    /// while no Y has been seen is no reason to stop looking.
    fn new_matching(&self, known: &BTreeSet<Handle>) -> bool {
        self.world
            .graph
            .records()
            .any(|r| !known.contains(&r.handle) && self.matches_question(&r.label))
            && self.every_phrase_seen()
    }

    /// The seen fraction of the traversable area so far (after folding in the newest poses).
    pub fn coverage_fraction(&mut self) -> f64 {
        self.fold_coverage(true);
        self.motion
            .coverage
            .as_ref()
            .map_or(0.0, |m| m.coverage().fraction())
    }

    // ---- orbit ---------------------------------------------------------------------------------

    /// `orbit {handle}`: drive an arc of viewpoints round a measured object; at each, perception
    /// folds the view into the same record. Until the 2 Hz perception loop runs inside `sync()`,
    /// `grounder` (when given) grounds the record's label from each viewpoint, which fuses into the
    /// record the same way.
    pub async fn orbit(
        &mut self,
        handle: &str,
        grounder: Option<&dyn Grounder>,
        ctl: &mut (dyn DriveControl + Send),
    ) -> Result<OrbitResult, Refusal> {
        self.sync();
        self.check_navigation_cutoff()?;
        let r = self.object(handle)?.clone();
        let Some(before) = r.bbox else {
            return Err(Refusal::new(
                "unmeasured",
                format!("{} has no measured box to orbit", r.handle),
                format!(
                    "Call drive_to {} and ground it again, so the lidar measures it.",
                    r.handle
                ),
            ));
        };
        let (start_ns, pose) = self.require_pose()?;
        let obs_before = r.observations;
        let views = viewpoints(&before, pose.xy(), &self.config.orbit);
        let o = self.config.orbit;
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
            let at = [round(v.at.x, 1000.0), round(v.at.y, 1000.0)];
            let Some(target) = self
                .world
                .traversable
                .nearest(v.at, self.config.orbit.viewpoint_search_m)
            else {
                out.push(ViewpointOut {
                    at,
                    outcome: "skipped_unreachable".into(),
                });
                continue;
            };
            let (_, pose) = self.require_pose()?;
            let plan = self
                .model
                .plan(&self.world, &pose, &Target::Point { at: target });
            if plan.predicted_rest.distance(target) > o.max_predicted_error_m {
                out.push(ViewpointOut {
                    at,
                    outcome: "skipped_prediction".into(),
                });
                continue;
            }
            self.fold_coverage(false);
            let path = self.motion.coverage.as_ref().and_then(|m| {
                m.path(pose.xy(), target, &[KeepOut::near(&before, 0.0)])
                    .map(|(legs, _)| legs)
            });
            let Some(legs) = path else {
                out.push(ViewpointOut {
                    at,
                    outcome: "skipped_unreachable".into(),
                });
                continue;
            };
            let budget_end = self.now_ns() + (self.config.drive.step_budget_s * 1e9) as u64;
            let outcome = tokio::task::block_in_place(|| {
                self.drive_legs(
                    &legs,
                    o.viewpoint_tolerance_m,
                    budget_end,
                    &mut *ctl,
                    &mut |_| false,
                )
            })?;
            match outcome {
                LegsOutcome::Arrived | LegsOutcome::Budget | LegsOutcome::Found => {}
                LegsOutcome::Stalled => {
                    out.push(ViewpointOut {
                        at,
                        outcome: "stalled".into(),
                    });
                    continue;
                }
                LegsOutcome::Cutoff | LegsOutcome::Cancelled => break,
            }
            // The view from here: the perception loop folds it in on sync; the interim path grounds
            // the label, which fuses into the record.
            if let Some(g) = grounder {
                let label = r.label.clone();
                let _ = self.ground(&label, g).await;
            }
            out.push(ViewpointOut {
                at,
                outcome: "viewed".into(),
            });
        }
        self.sync();
        let (end_ns, end) = self.require_pose()?;
        let now = self.object(handle)?.clone();
        let after = now.bbox.unwrap_or(before);
        let viewed = out.iter().filter(|v| v.outcome == "viewed").count();
        Ok(OrbitResult {
            handle: r.handle.to_string(),
            label: now.label.clone(),
            before: BoxOut::from(&before),
            after: BoxOut::from(&after),
            viewpoints: out,
            views_added: now.observations.saturating_sub(obs_before),
            pose: robot_pose(&end),
            elapsed_s: round(end_ns.saturating_sub(start_ns) as f64 / 1e9, 100.0),
            note: format!(
                "Viewed from {viewed} of {} viewpoints; the box is refitted over every view. Publish or compare with it now.",
                views.len()
            ),
        })
    }
}
