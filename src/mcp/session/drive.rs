//! `drive_to` and the motion helpers: choose a waypoint with the controller model, send it, watch
//! odometry for arrival or stall; hold position on cancellation and shutdown.

use super::*;

/// What a long motion call consults while it runs: cancellation, and a sink for progress.
/// The MCP layer implements it over the request's cancellation token and progress token.
pub trait DriveControl {
    /// Whether the client cancelled the call; the drive then stops the robot and returns.
    fn cancelled(&self) -> bool {
        false
    }
    /// Progress so far (`done` of `total`, monotone) with a short message.
    fn progress(&mut self, _done: f64, _total: Option<f64>, _message: &str) {}
}

/// No cancellation and no progress (tests, the CLI).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoControl;
impl DriveControl for NoControl {}

/// What a motion helper aims at, as resolved from a handle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DriveGoal {
    pub target: Target,
    /// What arrival is measured against (a distance test on odometry).
    pub goal: Goal,
    pub tolerance_m: f64,
}

/// How one drive (all its legs) ended.
#[derive(Debug, Clone)]
pub(crate) struct DriveOutcome {
    pub verdict: Verdict,
    pub cancelled: bool,
    pub pose: Pose,
    pub predicted_rest: Vec2,
    pub waypoints_sent: u32,
    /// Whether the last plan's predicted path stayed out of the keep-outs.
    pub keeps_out: bool,
    pub start_ns: u64,
    pub end_ns: u64,
}

impl Session {
    /// The keep-outs named by `avoid` (ARCHITECTURE's definitions, widths from `[geometry]`).
    pub(crate) fn keep_outs(&self, avoid: &[String]) -> Result<Vec<KeepOut>, Refusal> {
        let g = &self.config.geometry;
        let mut out = Vec::with_capacity(avoid.len());
        for a in avoid {
            match crate::handle::Handle::parse(a)?.kind {
                HandleKind::Object => {
                    let r = self.object(a)?;
                    let Some(b) = r.bbox else {
                        return Err(Refusal::new(
                            "unmeasured",
                            format!(
                                "{} has no measured box, so the area near it is unknown",
                                r.handle
                            ),
                            format!(
                                "Call ground from where {} is in view so the lidar measures it, then drive_to again.",
                                r.handle
                            ),
                        ));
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

    /// Drive to `goal` in legs chosen by the controller model, staying out of `keep_outs`;
    /// replans after a leg that stalls, checks `ctl` on every poll. Platform time passes inside.
    /// The reusable motion helper (explore and orbit drive through it).
    pub(crate) fn drive_leg(
        &mut self,
        goal: &DriveGoal,
        keep_outs: &[KeepOut],
        ctl: &mut dyn DriveControl,
    ) -> Result<DriveOutcome, Refusal> {
        self.sync();
        let (start_ns, _) = self.require_pose()?;
        let d = self.config.drive.clone();
        let m = self.config.motion.clone();
        let params = WatchParams {
            arrival_tolerance_m: goal.tolerance_m,
            stall_window_ns: (d.stall_window_s * 1e9) as u64,
            stall_progress_m: d.stall_progress_m,
            step_budget_ns: (d.step_budget_s * 1e9) as u64,
            settle_ns: (d.settle_s * 1e9) as u64,
        };
        let poll_ns = ((d.poll_s * 1e9) as u64).max(1_000_000);
        let budget_end_ns = start_ns + params.step_budget_ns;
        let mut sent = 0u32;
        let mut replans = 0usize;
        let mut last_plan: DrivePlan;
        let mut cancelled = false;
        let verdict = 'drive: loop {
            let (now_ns, pose) = self.require_pose()?;
            let plan = self
                .model
                .plan_drive(&self.world, &pose, &goal.target, keep_outs);
            let total = plan.legs.len();
            tracing::debug!(
                replans,
                from = ?(pose.x, pose.y),
                legs = ?plan
                    .legs
                    .iter()
                    .map(|l| ((l.waypoint.x, l.waypoint.y), (l.predicted_rest.x, l.predicted_rest.y)))
                    .collect::<Vec<_>>(),
                "drive plan"
            );
            let mut watch = DriveWatch::new(
                WatchParams {
                    step_budget_ns: budget_end_ns.saturating_sub(now_ns),
                    ..params
                },
                goal.goal,
                now_ns,
            );
            let legs = plan.legs.clone();
            last_plan = plan;
            let mut verdict = Verdict::Continue;
            for (i, leg) in legs.iter().enumerate() {
                self.send_waypoint(leg.waypoint)?;
                sent += 1;
                let final_leg = i + 1 == total;
                let mut still_since: Option<(u64, Vec2)> = None;
                verdict = loop {
                    if ctl.cancelled() {
                        self.hold_position();
                        cancelled = true;
                        break 'drive Verdict::Continue;
                    }
                    self.platform.advance(poll_ns);
                    self.sync();
                    let Some((stamp, p)) = self.world.pose() else {
                        continue;
                    };
                    let v = watch.observe(stamp, p.xy());
                    let done = (i as f64 + 1.0 - p.xy().distance(leg.predicted_rest).min(1.0))
                        .max(i as f64);
                    ctl.progress(done, Some(total as f64), "driving");
                    if v != Verdict::Continue {
                        break v;
                    }
                    if !final_leg {
                        if p.xy().distance(leg.predicted_rest) <= m.leg_switch_m {
                            break Verdict::Continue;
                        }
                        // At rest short of an intermediate leg: go on with the next one.
                        match still_since {
                            Some((t, q)) if q.distance(p.xy()) < 0.05 => {
                                if stamp.saturating_sub(t) >= 1_500_000_000 {
                                    break Verdict::Continue;
                                }
                            }
                            _ => still_since = Some((stamp, p.xy())),
                        }
                    }
                };
                if let Some((_, p)) = self.world.pose() {
                    tracing::debug!(leg = i, ?verdict, at = ?(p.x, p.y), "drive leg ended");
                }
                if verdict != Verdict::Continue {
                    break;
                }
            }
            match verdict {
                Verdict::Stalled if replans < m.max_replans => {
                    replans += 1;
                    continue;
                }
                Verdict::Continue => {
                    // Every leg sent and not yet judged: watch the last one to its end.
                    loop {
                        if ctl.cancelled() {
                            self.hold_position();
                            cancelled = true;
                            break 'drive Verdict::Continue;
                        }
                        self.platform.advance(poll_ns);
                        self.sync();
                        let Some((stamp, p)) = self.world.pose() else {
                            continue;
                        };
                        let v = watch.observe(stamp, p.xy());
                        if v != Verdict::Continue {
                            break;
                        }
                    }
                    let (_, p) = self.require_pose()?;
                    let v = if goal.goal.distance(p.xy()) <= goal.tolerance_m {
                        Verdict::Arrived
                    } else {
                        Verdict::Stalled
                    };
                    if v == Verdict::Stalled && replans < m.max_replans {
                        replans += 1;
                        continue;
                    }
                    break v;
                }
                v => break v,
            }
        };
        let (end_ns, end) = self.require_pose()?;
        let plan = last_plan;
        Ok(DriveOutcome {
            verdict,
            cancelled,
            pose: end,
            predicted_rest: plan.predicted_rest(),
            waypoints_sent: sent,
            keeps_out: plan.keeps_out,
            start_ns,
            end_ns,
        })
    }

    /// Resolve `handle` into what a drive aims at; an unmeasured object becomes a bounded step along
    /// its bearing (with the note that says so).
    pub(crate) fn drive_goal(
        &self,
        handle: &str,
        pose: &Pose,
    ) -> Result<(DriveGoal, String), Refusal> {
        let h = crate::handle::Handle::parse(handle)?;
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
    ) -> Result<DriveResult, Refusal> {
        self.sync();
        let keep_outs = self.keep_outs(avoid)?;
        let (_, pose) = self.require_pose()?;
        let h = crate::handle::Handle::parse(handle)?;
        let (goal, mut note) = self.drive_goal(handle, &pose)?;
        let out = self.drive_leg(&goal, &keep_outs, ctl)?;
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
        let distance = goal.goal.distance(out.pose.xy());
        Ok(DriveResult {
            status,
            handle: h.to_string(),
            pose: robot_pose(&out.pose),
            distance_m: round(distance, 100.0),
            predicted_rest: [
                round(out.predicted_rest.x, 1000.0),
                round(out.predicted_rest.y, 1000.0),
            ],
            prediction_error_m: round(out.predicted_rest.distance(out.pose.xy()), 100.0),
            waypoints_sent: out.waypoints_sent,
            elapsed_s: round(out.end_ns.saturating_sub(out.start_ns) as f64 / 1e9, 100.0),
            note,
        })
    }

    pub(crate) fn send_waypoint(&mut self, w: Pose2D) -> Result<(), Refusal> {
        self.trace("pose2d", json!({ "x": w.x, "y": w.y, "theta": w.theta }));
        self.platform.send_waypoint(w).map_err(|e| {
            Refusal::new(
                "platform_error",
                e.to_string(),
                "The robot is not reachable; check the platform and call again.",
            )
        })
    }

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
}
