//! `explore`'s loop: visit frontiers of the seen area (chosen by [`SeenArea::choose`], most
//! expected new coverage per metre of travel) until the caller's `found` holds, coverage
//! plateaus, or the call's step budget (frontier visits or platform time) is spent.

use crate::geometry::KeepOut;
use crate::motion::seen_area::SeenArea;
use crate::world::state::WorldState;

use super::drive::{LegsLimits, LegsOutcome, follow_legs};
use super::{DriveControl, DriveError, Pacing, Vehicle, current_pose};

/// Why `explore` stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExploreStop {
    /// A new record's class matches a phrase of the question.
    Found,
    /// No frontier is expected to add enough seen area, or the last visit added almost nothing.
    CoveragePlateau,
    /// The call's frontier visits or platform time ran out.
    StepBudget,
    /// The question's navigation cutoff passed.
    NavigationCutoff,
    /// The caller cancelled.
    Cancelled,
}

/// One explore call: when it began, and its limits (`[explore]`, `[drive]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExploreCall {
    /// The pose stamp the call began at (ns): its platform-time budget counts from there.
    pub start_ns: u64,
    /// Frontier visits per call.
    pub max_steps: u32,
    /// Platform time one call may use (s).
    pub call_budget_s: f64,
    /// A visit that added less seen area than this to a goal now seen marks the goal failed (m^2).
    pub plateau_gain_m2: f64,
    /// Arrival at a frontier goal (m).
    pub goal_tolerance_m: f64,
    /// Arrival at an intermediate leg (m).
    pub leg_tolerance_m: f64,
    /// The question's navigation cutoff (ns of platform time).
    pub cutoff_ns: u64,
}

/// How an explore call ended.
#[derive(Debug, Clone, PartialEq)]
pub struct ExploreRun {
    pub stopped: ExploreStop,
    /// Frontiers visited (or tried).
    pub steps: u32,
    /// Frontier goals of this call the robot could not reach (or that showed almost nothing).
    pub failed_goals: u32,
}

/// Visit frontiers from the robot's pose until `found` holds, coverage plateaus or the call's
/// budget is spent.
pub fn explore(
    v: &mut dyn Vehicle,
    seen: &mut SeenArea,
    keep_outs: &[KeepOut],
    limits: &ExploreCall,
    pacing: &Pacing,
    ctl: &mut dyn DriveControl,
    found: &mut dyn FnMut(&WorldState) -> bool,
) -> Result<ExploreRun, DriveError> {
    let start_ns = limits.start_ns;
    let budget_end_ns = start_ns + (limits.call_budget_s * 1e9) as u64;
    let mut failed = 0u32;
    let mut steps = 0u32;
    let stopped = loop {
        if found(v.world()) {
            break ExploreStop::Found;
        }
        if steps >= limits.max_steps || v.now_ns() >= budget_end_ns {
            break ExploreStop::StepBudget;
        }
        let (_, pose) = current_pose(v)?;
        let Some(choice) = seen.choose(pose.xy(), keep_outs) else {
            break ExploreStop::CoveragePlateau;
        };
        steps += 1;
        let seen_before = seen.seen_m2();
        let elapsed = v.now_ns().saturating_sub(start_ns) as f64;
        ctl.progress(
            elapsed / 1e9,
            Some(limits.call_budget_s),
            &format!(
                "frontier {steps}: {:.0} m away, about {:.0} m2 unseen",
                choice.cost_m, choice.gain_m2
            ),
        );
        v.trace(
            "explore_frontier",
            serde_json::json!({ "goal": [round(choice.goal.x, 1000.0), round(choice.goal.y, 1000.0)], "legs": choice.legs.len(), "gain_m2": round(choice.gain_m2, 100.0), "cost_m": round(choice.cost_m, 100.0) }),
        );
        let legs_limits = LegsLimits {
            final_tolerance_m: limits.goal_tolerance_m,
            leg_tolerance_m: limits.leg_tolerance_m,
            budget_end_ns,
            cutoff_ns: limits.cutoff_ns,
        };
        let outcome = follow_legs(v, seen, &choice.legs, &legs_limits, pacing, ctl, found)?;
        let at = current_pose(v)?.1.xy();
        v.trace(
            "explore_visit",
            serde_json::json!({ "outcome": format!("{outcome:?}"), "added_m2": round(seen.seen_m2() - seen_before, 100.0), "at": [round(at.x, 1000.0), round(at.y, 1000.0)] }),
        );
        match outcome {
            LegsOutcome::Arrived => {
                if seen.seen_m2() - seen_before < limits.plateau_gain_m2
                    && seen.is_seen(choice.goal)
                {
                    // Arrived and saw nearly nothing new: the estimate was wrong here; do not
                    // come back.
                    seen.mark_failed(choice.goal);
                    failed += 1;
                }
            }
            LegsOutcome::Stalled => {
                seen.mark_failed(choice.goal);
                failed += 1;
            }
            LegsOutcome::Budget => break ExploreStop::StepBudget,
            LegsOutcome::Cutoff => break ExploreStop::NavigationCutoff,
            LegsOutcome::Cancelled => break ExploreStop::Cancelled,
            LegsOutcome::Found => break ExploreStop::Found,
        }
    };
    Ok(ExploreRun {
        stopped,
        steps,
        failed_goals: failed,
    })
}

/// The trace's rounding (mm, cm): the trace is compared byte for byte between runs.
fn round(v: f64, k: f64) -> f64 {
    (v * k).round() / k
}
