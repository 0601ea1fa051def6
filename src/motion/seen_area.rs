//! The seen area of one robot session: the [`CoverageMap`] of the traversable area, kept current
//! from the world state (the poses driven, the terrain maps and the accumulated scan as occluders).
//! Explore chooses its frontiers on it; orbit routes round the object through it. Folding is cheap
//! when nothing changed, so the executors fold on every poll.

use crate::geometry::{KeepOut, Vec2};
use crate::world::state::WorldState;

use super::explore::{Coverage, CoverageMap, ExploreParams, FrontierChoice};

/// The coverage map, made when the traversable area first arrives, and how far it has folded.
#[derive(Debug)]
pub struct SeenArea {
    params: ExploreParams,
    /// Refresh the coverage after moving this far (m).
    observe_step_m: f64,
    /// The sensor's height above the ground under the robot (m): scan heights are taken from there.
    sensor_height_m: f64,
    map: Option<CoverageMap>,
    /// The newest pose folded in, and where the last observation was made.
    observed_until_ns: Option<u64>,
    last_observed_at: Option<Vec2>,
    terrain_stamp_ns: Option<u64>,
    scan_points_folded: usize,
    /// Frontier goals a visit failed at (stalled, or arrived and saw almost nothing), kept for
    /// the session: a later explore call that tried them again spent its steps on the same
    /// stall (the apartment, issue #17).
    failed_goals: Vec<Vec2>,
}

impl SeenArea {
    pub fn new(params: ExploreParams, observe_step_m: f64, sensor_height_m: f64) -> Self {
        Self {
            params,
            observe_step_m,
            sensor_height_m,
            map: None,
            observed_until_ns: None,
            last_observed_at: None,
            terrain_stamp_ns: None,
            scan_points_folded: 0,
            failed_goals: Vec::new(),
        }
    }

    /// Fold new poses, terrain maps and (when `catch_up_scan`) the accumulated scan into the seen
    /// area. Cheap when nothing changed.
    pub fn fold(&mut self, world: &WorldState, catch_up_scan: bool) {
        if self.map.is_none() {
            if world.traversable.is_empty() {
                return;
            }
            self.map = Some(CoverageMap::new(
                world.traversable.points().copied(),
                self.params,
            ));
        }
        let Some((now_stamp, now_pose)) = world.pose() else {
            return;
        };
        let ground = now_pose.z - self.sensor_height_m;
        let Some(map) = self.map.as_mut() else {
            return;
        };
        if catch_up_scan && world.scan_map.len() != self.scan_points_folded {
            self.scan_points_folded = world.scan_map.len();
            map.mark_occluders(
                world
                    .scan_map
                    .points()
                    .map(|p| (Vec2::new(p[0] as f64, p[1] as f64), p[2] as f64 - ground)),
            );
        }
        if let Some((stamp, t)) = &world.terrain
            && self.terrain_stamp_ns != Some(*stamp)
        {
            self.terrain_stamp_ns = Some(*stamp);
            // Terrain intensity is the height above the locally estimated ground.
            map.mark_occluders(
                t.points
                    .iter()
                    .map(|p| (Vec2::new(p.x as f64, p.y as f64), p.intensity as f64)),
            );
        }
        let from = self.observed_until_ns.map_or(0, |s| s + 1);
        let mut last = self.last_observed_at;
        for (_, p) in world.poses_between(from, now_stamp) {
            let xy = p.xy();
            if last.is_none_or(|l| l.distance(xy) >= self.observe_step_m) {
                map.observe(xy);
                last = Some(xy);
            }
        }
        self.last_observed_at = last;
        self.observed_until_ns = Some(now_stamp);
    }

    /// The coverage grid, once the traversable area has arrived (diagnostics).
    pub fn map(&self) -> Option<&CoverageMap> {
        self.map.as_ref()
    }

    /// Seen and traversable area so far (zero before the traversable area arrived).
    pub fn coverage(&self) -> Coverage {
        self.map.as_ref().map(|m| m.coverage()).unwrap_or(Coverage {
            seen_m2: 0.0,
            traversable_m2: 0.0,
        })
    }

    pub fn seen_m2(&self) -> f64 {
        self.map.as_ref().map_or(0.0, |m| m.coverage().seen_m2)
    }

    /// Whether the cell under `p` is seen (false before the map exists).
    pub fn is_seen(&self, p: Vec2) -> bool {
        self.map.as_ref().is_some_and(|m| m.is_seen(p))
    }

    /// The best frontier from `from` ([`CoverageMap::choose`]), away from every goal that failed
    /// in this session; `None` before the map exists.
    pub fn choose(&self, from: Vec2, keep_outs: &[KeepOut]) -> Option<FrontierChoice> {
        self.map
            .as_ref()
            .and_then(|m| m.choose(from, keep_outs, &self.failed_goals))
    }

    /// Remember a frontier goal whose visit failed: no later call chooses near it.
    pub fn mark_failed(&mut self, goal: Vec2) {
        self.failed_goals.push(goal);
    }

    /// The frontier goals that failed so far.
    pub fn failed_goals(&self) -> &[Vec2] {
        &self.failed_goals
    }

    /// The legs of a path from `from` to `to` outside `keep_outs` ([`CoverageMap::path`]).
    pub fn path(&self, from: Vec2, to: Vec2, keep_outs: &[KeepOut]) -> Option<Vec<Vec2>> {
        self.map
            .as_ref()
            .and_then(|m| m.path(from, to, keep_outs).map(|(legs, _)| legs))
    }
}
