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

impl Session {
    /// `drive_to(handle)`: choose the waypoint with the controller model, send it, and watch
    /// odometry until arrived, stalled or out of budget. Platform time passes inside.
    pub fn drive_to(
        &mut self,
        handle: &str,
        avoid: &[String],
        ctl: &mut dyn DriveControl,
    ) -> Result<DriveResult, Refusal> {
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
            if ctl.cancelled() {
                self.hold_position();
                break Verdict::Continue;
            }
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
