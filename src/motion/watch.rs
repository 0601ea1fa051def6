//! Judging a drive from odometry: arrived (within the tolerance of the target), stalled (no
//! progress over a window), or moved (the step budget ran out while moving). Pure: poses and
//! stamps in, a verdict out.

use std::collections::VecDeque;

use crate::geometry::{OrientedBox, Vec2};

/// How drives are judged and paced; the configuration's `[drive]` section. A drive's
/// [`WatchParams`] are these, in nanoseconds, with the goal's tolerance.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DriveParams {
    /// Arrival: footprint distance from the sensor to the object (m). 1.25: the paper's tolerance.
    pub arrival_tolerance_m: f64,
    /// `stalled` when the robot made less than `stall_progress_m` in this much platform time (s).
    /// 8: ours.
    pub stall_window_s: f64,
    /// See `stall_window_s` (m). 0.1: ours.
    pub stall_progress_m: f64,
    /// `moved` when a drive has used this much platform time without arriving (s). 90: ours.
    pub step_budget_s: f64,
    /// How often a drive checks odometry (s of platform time). 0.1: ours.
    pub poll_s: f64,
    /// An unmeasured handle: step this far along its bearing (m). 1.5: ours.
    pub unmeasured_step_m: f64,
    /// Arrival at a point (a passage's midpoint), metres. 0.5: ours.
    pub point_tolerance_m: f64,
    /// Inside the tolerance, let the robot settle this long at most (or to half the tolerance, or
    /// until it rests), so it ends where its controller parks it rather than at the boundary (s).
    /// 3: ours.
    pub settle_s: f64,
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            arrival_tolerance_m: 1.25,
            stall_window_s: 8.0,
            stall_progress_m: 0.1,
            step_budget_s: 90.0,
            poll_s: 0.1,
            unmeasured_step_m: 1.5,
            point_tolerance_m: 0.5,
            settle_s: 3.0,
        }
    }
}

/// Thresholds of one drive, in platform nanoseconds (from [`DriveParams`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WatchParams {
    pub arrival_tolerance_m: f64,
    pub stall_window_ns: u64,
    pub stall_progress_m: f64,
    pub step_budget_ns: u64,
    /// Once inside the tolerance the robot is let settle (its controller parks it nearer) for at most
    /// this long, or until it is at half the tolerance.
    pub settle_ns: u64,
}

/// What a drive is measured against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// Footprint distance (0 inside) to a box.
    Footprint(OrientedBox),
    /// Distance to a point.
    Point(Vec2),
}

impl Goal {
    pub fn distance(&self, p: Vec2) -> f64 {
        match self {
            Goal::Footprint(b) => b.distance_xy(p),
            Goal::Point(q) => q.distance(p),
        }
    }
}

/// A verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Continue,
    Arrived,
    Stalled,
    Moved,
}

/// Watches one drive.
#[derive(Debug, Clone)]
pub struct DriveWatch {
    params: WatchParams,
    goal: Goal,
    start_ns: u64,
    recent: VecDeque<(u64, Vec2)>,
    inside_since_ns: Option<u64>,
}

impl DriveWatch {
    pub fn new(params: WatchParams, goal: Goal, start_ns: u64) -> Self {
        Self {
            params,
            goal,
            start_ns,
            recent: VecDeque::new(),
            inside_since_ns: None,
        }
    }

    pub fn goal(&self) -> &Goal {
        &self.goal
    }

    /// Fold in a pose sample and judge.
    pub fn observe(&mut self, stamp_ns: u64, p: Vec2) -> Verdict {
        let d = self.goal.distance(p);
        self.recent.push_back((stamp_ns, p));
        while self
            .recent
            .front()
            .is_some_and(|(s, _)| stamp_ns - s > self.params.stall_window_ns)
        {
            self.recent.pop_front();
        }
        if d <= self.params.arrival_tolerance_m {
            let since = *self.inside_since_ns.get_or_insert(stamp_ns);
            let settled = stamp_ns - since >= self.params.settle_ns;
            let at_rest = stamp_ns - since >= 1_000_000_000
                && self
                    .recent
                    .iter()
                    .rev()
                    .take_while(|(s, _)| stamp_ns - s <= 1_000_000_000)
                    .all(|(_, q)| q.distance(p) < 0.02);
            if d <= self.params.arrival_tolerance_m / 2.0 || settled || at_rest {
                return Verdict::Arrived;
            }
            return Verdict::Continue;
        }
        self.inside_since_ns = None;
        let elapsed = stamp_ns.saturating_sub(self.start_ns);
        if elapsed >= self.params.stall_window_ns {
            // Progress over the window: the farthest any sample got from the oldest one in it.
            if let Some((_, oldest)) = self.recent.front() {
                let moved = self
                    .recent
                    .iter()
                    .map(|(_, q)| q.distance(*oldest))
                    .fold(0.0, f64::max);
                if moved < self.params.stall_progress_m {
                    return Verdict::Stalled;
                }
            }
        }
        if elapsed >= self.params.step_budget_ns {
            return Verdict::Moved;
        }
        Verdict::Continue
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    const S: u64 = 1_000_000_000;

    fn params() -> WatchParams {
        WatchParams {
            arrival_tolerance_m: 1.25,
            stall_window_ns: 5 * S,
            stall_progress_m: 0.1,
            step_budget_ns: 60 * S,
            settle_ns: 3 * S,
        }
    }

    #[test]
    fn arrival_is_footprint_distance() {
        let table = OrientedBox::new(Vec3::new(5.0, 0.0, 0.4), Vec3::new(2.0, 1.0, 0.8), 0.0);
        let mut w = DriveWatch::new(params(), Goal::Footprint(table), 0);
        assert_eq!(w.observe(S, Vec2::new(1.0, 0.0)), Verdict::Continue);
        // Inside the tolerance, still moving: let it settle ...
        assert_eq!(w.observe(2 * S, Vec2::new(2.8, 0.0)), Verdict::Continue);
        // ... until half the tolerance, or at rest for a second.
        assert_eq!(w.observe(3 * S, Vec2::new(3.5, 0.0)), Verdict::Arrived);
        let mut w = DriveWatch::new(params(), Goal::Footprint(table), 0);
        assert_eq!(w.observe(S, Vec2::new(3.0, 0.0)), Verdict::Continue);
        assert_eq!(w.observe(S + S / 2, Vec2::new(3.0, 0.0)), Verdict::Continue);
        assert_eq!(
            w.observe(2 * S + S / 10, Vec2::new(3.0, 0.0)),
            Verdict::Arrived
        );
    }

    #[test]
    fn standing_still_is_a_stall_and_slow_progress_runs_out_the_budget() {
        let goal = Goal::Point(Vec2::new(100.0, 0.0));
        let mut w = DriveWatch::new(params(), goal, 0);
        let mut v = Verdict::Continue;
        for k in 0..=60 {
            v = w.observe(k * S / 10, Vec2::new(0.0, 0.0));
            if v != Verdict::Continue {
                break;
            }
        }
        assert_eq!(v, Verdict::Stalled);
        let mut w = DriveWatch::new(params(), goal, 0);
        let mut v = Verdict::Continue;
        for k in 0..=700 {
            v = w.observe(k * S / 10, Vec2::new(k as f64 * 0.05, 0.0));
            if v != Verdict::Continue {
                break;
            }
        }
        assert_eq!(v, Verdict::Moved);
    }
}
