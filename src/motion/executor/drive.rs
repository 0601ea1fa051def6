//! `drive_to`'s loop, and the path follower explore and orbit drive with.
//!
//! [`drive_to`] asks the controller model for a plan (legs whose waypoints the platform's controller
//! is predicted to bring the robot to rest near, staying out of the keep-outs), sends the legs one by
//! one, and watches odometry until the robot arrives, stalls or runs out of its step budget;
//! after a stall it replans from where the robot stopped, up to `max_replans` times.
//! [`follow_legs`] drives a path through the traversable area leg by leg (each leg's waypoint chosen
//! by the model), folding the path into the seen area as it goes.

use crate::geometry::{KeepOut, Pose, Vec2};
use crate::motion::model::{DrivePlan, Target};
use crate::motion::seen_area::SeenArea;
use crate::motion::watch::{DriveWatch, Goal, Verdict};
use crate::world::state::WorldState;

use super::{DriveControl, DriveError, Pacing, Vehicle, current_pose, hold_position};

/// An intermediate leg's robot, at rest within this of where it stopped (m) ...
const AT_REST_M: f64 = 0.05;
/// ... for this long (ns), has given up on that leg: the next leg is sent.
const AT_REST_NS: u64 = 1_500_000_000;

/// What a drive aims at, as resolved from a handle.
#[derive(Debug, Clone, Copy)]
pub struct DriveGoal {
    /// What the controller model plans towards.
    pub target: Target,
    /// What arrival is measured against (a distance test on odometry).
    pub goal: Goal,
    pub tolerance_m: f64,
}

/// When `drive_to` goes on to the next leg, and how often it replans (`[motion]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Replanning {
    /// An intermediate leg counts as done within this of its predicted rest (m).
    pub leg_switch_m: f64,
    /// Replans after a stall before the drive is judged stalled.
    pub max_replans: usize,
}

/// How one drive (all its legs) ended.
#[derive(Debug, Clone)]
pub struct DriveRun {
    pub verdict: Verdict,
    pub cancelled: bool,
    /// Where the robot is at the end.
    pub pose: Pose,
    /// Where the last plan predicted the robot would come to rest.
    pub predicted_rest: Vec2,
    pub waypoints_sent: u32,
    /// Whether the last plan's predicted path stayed out of the keep-outs.
    pub keeps_out: bool,
    pub start_ns: u64,
    pub end_ns: u64,
}

/// Drive to `goal` in legs chosen by the controller model, staying out of `keep_outs`; replans
/// after a leg that stalls, checks `ctl` on every poll. Platform time passes inside.
pub fn drive_to(
    v: &mut dyn Vehicle,
    goal: &DriveGoal,
    keep_outs: &[KeepOut],
    pacing: &Pacing,
    replanning: &Replanning,
    ctl: &mut dyn DriveControl,
) -> Result<DriveRun, DriveError> {
    v.sync();
    let (start_ns, _) = current_pose(v)?;
    let params = pacing.watch_for(goal.tolerance_m);
    let poll_ns = pacing.poll_ns;
    let budget_end_ns = start_ns + params.step_budget_ns;
    let mut sent = 0u32;
    let mut replans = 0usize;
    let mut last_plan: DrivePlan;
    let mut cancelled = false;
    let verdict = 'drive: loop {
        let (now_ns, pose) = current_pose(v)?;
        let plan = v
            .model()
            .plan_drive(v.world(), &pose, &goal.target, keep_outs);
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
            crate::motion::watch::WatchParams {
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
            v.send_waypoint(leg.waypoint)
                .map_err(DriveError::Waypoint)?;
            sent += 1;
            let final_leg = i + 1 == total;
            let mut still_since: Option<(u64, Vec2)> = None;
            verdict = loop {
                if ctl.cancelled() {
                    hold_position(v);
                    cancelled = true;
                    break 'drive Verdict::Continue;
                }
                v.pass(poll_ns);
                let Some((stamp, p)) = v.world().pose() else {
                    continue;
                };
                let verdict = watch.observe(stamp, p.xy());
                let done =
                    (i as f64 + 1.0 - p.xy().distance(leg.predicted_rest).min(1.0)).max(i as f64);
                ctl.progress(done, Some(total as f64), "driving");
                if verdict != Verdict::Continue {
                    break verdict;
                }
                if !final_leg {
                    if p.xy().distance(leg.predicted_rest) <= replanning.leg_switch_m {
                        break Verdict::Continue;
                    }
                    // At rest short of an intermediate leg: go on with the next one.
                    match still_since {
                        Some((t, q)) if q.distance(p.xy()) < AT_REST_M => {
                            if stamp.saturating_sub(t) >= AT_REST_NS {
                                break Verdict::Continue;
                            }
                        }
                        _ => still_since = Some((stamp, p.xy())),
                    }
                }
            };
            if let Some((_, p)) = v.world().pose() {
                tracing::debug!(leg = i, ?verdict, at = ?(p.x, p.y), "drive leg ended");
            }
            if verdict != Verdict::Continue {
                break;
            }
        }
        match verdict {
            Verdict::Stalled if replans < replanning.max_replans => {
                replans += 1;
                continue;
            }
            Verdict::Continue => {
                // Every leg sent and not yet judged: watch the last one to its end.
                loop {
                    if ctl.cancelled() {
                        hold_position(v);
                        cancelled = true;
                        break 'drive Verdict::Continue;
                    }
                    v.pass(poll_ns);
                    let Some((stamp, p)) = v.world().pose() else {
                        continue;
                    };
                    if watch.observe(stamp, p.xy()) != Verdict::Continue {
                        break;
                    }
                }
                let (_, p) = current_pose(v)?;
                let verdict = if goal.goal.distance(p.xy()) <= goal.tolerance_m {
                    Verdict::Arrived
                } else {
                    Verdict::Stalled
                };
                if verdict == Verdict::Stalled && replans < replanning.max_replans {
                    replans += 1;
                    continue;
                }
                break verdict;
            }
            verdict => break verdict,
        }
    };
    let (end_ns, end) = current_pose(v)?;
    Ok(DriveRun {
        verdict,
        cancelled,
        pose: end,
        predicted_rest: last_plan.predicted_rest(),
        waypoints_sent: sent,
        keeps_out: last_plan.keeps_out,
        start_ns,
        end_ns,
    })
}

/// How a path of legs ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegsOutcome {
    Arrived,
    Stalled,
    /// The call's platform-time budget ran out.
    Budget,
    /// The question's navigation cutoff passed.
    Cutoff,
    Cancelled,
    /// Something the caller watches for happened (explore: a matching record).
    Found,
}

/// Where a path of legs may stop early: the call's budget, the question's navigation cutoff.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegsLimits {
    /// Arrival at the last leg (m).
    pub final_tolerance_m: f64,
    /// Arrival at an intermediate leg (m): the next one is sent from this close.
    pub leg_tolerance_m: f64,
    /// The call's budget ends at this platform time (ns).
    pub budget_end_ns: u64,
    /// The question's navigation cutoff (ns of platform time).
    pub cutoff_ns: u64,
}

/// Drive through `legs` (the last one with `limits.final_tolerance_m`), each leg's waypoint chosen
/// by the controller model, folding the path into `seen` on every poll. `found` is asked after
/// every poll.
pub fn follow_legs(
    v: &mut dyn Vehicle,
    seen: &mut SeenArea,
    legs: &[Vec2],
    limits: &LegsLimits,
    pacing: &Pacing,
    ctl: &mut dyn DriveControl,
    found: &mut dyn FnMut(&WorldState) -> bool,
) -> Result<LegsOutcome, DriveError> {
    for (i, &leg) in legs.iter().enumerate() {
        let last = i + 1 == legs.len();
        let (start_ns, pose) = current_pose(v)?;
        let plan = v.model().plan(v.world(), &pose, &Target::Point { at: leg });
        v.send_waypoint(plan.waypoint)
            .map_err(DriveError::Waypoint)?;
        let tolerance = if last {
            limits.final_tolerance_m
        } else {
            limits.leg_tolerance_m
        };
        let mut params = pacing.watch_for(tolerance);
        if !last {
            // Only the last leg is let settle: an intermediate one hands over to the next.
            params.settle_ns = 0;
        }
        let mut watch = DriveWatch::new(params, Goal::Point(leg), start_ns);
        loop {
            if ctl.cancelled() {
                hold_position(v);
                return Ok(LegsOutcome::Cancelled);
            }
            if v.now_ns() >= limits.cutoff_ns {
                hold_position(v);
                return Ok(LegsOutcome::Cutoff);
            }
            if v.now_ns() >= limits.budget_end_ns {
                return Ok(LegsOutcome::Budget);
            }
            v.pass(pacing.poll_ns);
            seen.fold(v.world(), false);
            if found(v.world()) {
                return Ok(LegsOutcome::Found);
            }
            let Some((stamp, p)) = v.world().pose() else {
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
