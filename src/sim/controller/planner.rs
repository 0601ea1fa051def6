//! The local planner: picks a collision-free 1 m start segment from the [`PathLibrary`] on every
//! terrain map, as the challenge's `localPlanner` does with its launch parameters
//! (cmu-platform.md 2.2).
//!
//! Obstacles are terrain points higher than 0.15 m above the ground within 3.0 m, down-sampled on a
//! 0.2 m voxel grid and counted only when nearer than the goal. The library is evaluated in 36
//! rotations (those within +-90 degrees of the goal bearing); a path hit by 2 or more obstacle
//! points is blocked; free paths score `(1 - (dirWeight * dDeg)^(1/4)) * w^4` summed per
//! (rotation, group), and the best group's start segment, rotated, scaled by `pathScale` and cut at
//! min(pathRange, goal distance), is the plan. With no free path the planner shrinks the scale to
//! 0.5 and then the range down to 1.0 m; failing that it outputs a single point: the follower stops.

use std::sync::Arc;

use crate::contract::TerrainMap;
use crate::geometry::voxel::{floor_i64, pack_voxel_key};
use crate::geometry::{Pose, Vec2, Vec3, wrap_angle};

use super::paths::PathLibrary;

/// Local planner parameters; defaults are `local_planner.launch` of the challenge.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerParams {
    /// Obstacle points are taken within this horizontal range of the robot (`adjacentRange 3.0`).
    pub adjacent_range_m: f64,
    /// A terrain point is an obstacle above this height over the ground (`obstacleHeightThre 0.15`).
    pub obstacle_height_thre_m: f64,
    /// Voxel edge of the obstacle down-sampling (`terrainVoxelSize 0.2`).
    pub terrain_voxel_m: f64,
    /// A path is blocked by this many obstacle points (`pointPerPathThre 2`).
    pub point_per_path_thre: u32,
    /// Weight of the direction error in the score (`dirWeight 0.02`).
    pub dir_weight: f64,
    /// Only rotations within this angle of the goal bearing are evaluated (`dirThre 90.0`).
    pub dir_thre_deg: f64,
    /// Path scale at full speed (`pathScale 0.75`).
    pub path_scale: f64,
    /// Smallest path scale (`minPathScale 0.5`).
    pub min_path_scale: f64,
    /// Scale decrement when nothing is free (`pathScaleStep 0.25`).
    pub path_scale_step: f64,
    /// Smallest path range (`minPathRange 1.0`).
    pub min_path_range_m: f64,
    /// Range decrement when nothing is free at the smallest scale (`pathRangeStep 0.5`).
    pub path_range_step_m: f64,
    /// Scale follows the speed factor (`pathScaleBySpeed true`).
    pub path_scale_by_speed: bool,
    /// Range follows the speed factor (`pathRangeBySpeed true`).
    pub path_range_by_speed: bool,
    /// Obstacles beyond the goal are ignored and the path is cut at the goal (`pathCropByGoal true`).
    pub path_crop_by_goal: bool,
    /// Extra range beyond the goal in which obstacles still count (`goalClearRange 0`).
    pub goal_clear_range_m: f64,
    /// Speed that `/speed` is divided by to get the speed factor (`maxSpeed 1.0`).
    pub max_speed_mps: f64,
    /// Number of library rotations, evenly spaced from -180 degrees (the platform's 36 in 10 degree steps).
    pub rotation_count: usize,
}

impl Default for PlannerParams {
    fn default() -> Self {
        Self {
            adjacent_range_m: 3.0,
            obstacle_height_thre_m: 0.15,
            terrain_voxel_m: 0.2,
            point_per_path_thre: 2,
            dir_weight: 0.02,
            dir_thre_deg: 90.0,
            path_scale: 0.75,
            min_path_scale: 0.5,
            path_scale_step: 0.25,
            min_path_range_m: 1.0,
            path_range_step_m: 0.5,
            path_scale_by_speed: true,
            path_range_by_speed: true,
            path_crop_by_goal: true,
            goal_clear_range_m: 0.0,
            max_speed_mps: 1.0,
            rotation_count: 36,
        }
    }
}

/// The result of one planning round (`/path` in the `vehicle` frame, plus what was tried).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Path points in the vehicle frame at planning time (x forward, y left), metres; a single
    /// point when nothing was free.
    pub path: Vec<Vec2>,
    /// The path scale of the last attempt (the one that succeeded, if any).
    pub path_scale: f64,
    /// The path range of the last attempt, metres.
    pub path_range_m: f64,
    /// Whether a free path was found.
    pub found: bool,
    /// Rotation of the chosen group, degrees (0 = ahead, 180 = behind); `None` when nothing was free.
    pub rotation_deg: Option<f64>,
    /// Index of the chosen start group.
    pub group: Option<usize>,
    /// Bearing of the goal in the vehicle frame, degrees.
    pub goal_bearing_deg: f64,
    /// Distance to the goal, metres.
    pub goal_distance_m: f64,
    /// Obstacle points after down-sampling and range cropping.
    pub obstacle_count: usize,
}

/// The planner: parameters and the shared path library.
#[derive(Debug, Clone)]
pub struct LocalPlanner {
    pub params: PlannerParams,
    library: Arc<PathLibrary>,
}

/// Float slack for the scale/range loop (0.75 - 0.25 and 3.0 * 0.5 / 0.75 are inexact).
const LOOP_EPS: f64 = 1e-9;

impl LocalPlanner {
    pub fn new(params: PlannerParams, library: Arc<PathLibrary>) -> Self {
        Self { params, library }
    }

    pub fn library(&self) -> &PathLibrary {
        &self.library
    }

    /// Obstacle points near the robot in the vehicle frame (yaw only): height filter, range crop,
    /// then 0.2 m voxel centroids (sorted, so the result does not depend on input order).
    pub fn obstacles(&self, terrain: &TerrainMap, pose: &Pose) -> Vec<Vec2> {
        let p = &self.params;
        let range2 = p.adjacent_range_m * p.adjacent_range_m;
        let voxel = p.terrain_voxel_m;
        let points: Vec<Vec3> = terrain
            .points
            .iter()
            .filter(|q| {
                f64::from(q.intensity) > p.obstacle_height_thre_m
                    && q.x.is_finite()
                    && q.y.is_finite()
                    && q.z.is_finite()
            })
            .filter_map(|q| {
                let m = Vec3::new(f64::from(q.x), f64::from(q.y), f64::from(q.z));
                let (dx, dy) = (m.x - pose.x, m.y - pose.y);
                (dx * dx + dy * dy < range2).then_some(m)
            })
            .collect();
        // Sorted by voxel and then by input order (the packed key orders as the index triple), so a
        // voxel's points add up in the order they came, as a stable sort by voxel would give.
        let voxel_of = |m: &Vec3| {
            (
                floor_i64(m.x / voxel),
                floor_i64(m.y / voxel),
                floor_i64(m.z / voxel),
            )
        };
        let packed: Option<Vec<u128>> = points
            .iter()
            .enumerate()
            .map(|(k, m)| {
                let (i, j, l) = voxel_of(m);
                pack_voxel_key(i, j, l).map(|key| (u128::from(key) << 64) | k as u128)
            })
            .collect();
        match packed {
            Some(mut keyed) => {
                keyed.sort_unstable();
                let order = keyed
                    .iter()
                    .map(|&e| (e >> 64, (e & u128::from(u64::MAX)) as usize));
                voxel_centroids(order, &points, pose)
            }
            None => {
                // A point beyond the packed key's reach (200 km from the origin): the plain sort.
                let mut keyed: Vec<((i64, i64, i64), usize)> = points
                    .iter()
                    .enumerate()
                    .map(|(k, m)| (voxel_of(m), k))
                    .collect();
                keyed.sort_unstable();
                voxel_centroids(keyed.into_iter(), &points, pose)
            }
        }
    }

    /// Plan towards `goal` (map frame, the converter's current target) with `/speed` `speed`.
    pub fn plan(&self, terrain: &TerrainMap, pose: &Pose, goal: Vec2, speed: f64) -> Plan {
        let obstacles = self.obstacles(terrain, pose);
        self.plan_with_obstacles(&obstacles, pose, goal, speed)
    }

    /// Plan from obstacle points already in the vehicle frame.
    pub fn plan_with_obstacles(
        &self,
        obstacles: &[Vec2],
        pose: &Pose,
        goal: Vec2,
        speed: f64,
    ) -> Plan {
        let p = &self.params;
        let lib = &*self.library;
        let joy_speed = if p.max_speed_mps > 0.0 {
            (speed / p.max_speed_mps).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let rel_goal = pose.to_local(Vec3::new(goal.x, goal.y, pose.z)).xy();
        let goal_dis = rel_goal.norm();
        let joy_dir_deg = rel_goal.y.atan2(rel_goal.x).to_degrees();

        let mut scale = if p.path_scale_by_speed {
            (p.path_scale * joy_speed).max(p.min_path_scale)
        } else {
            p.path_scale
        };
        let mut range = if p.path_range_by_speed {
            (p.adjacent_range_m * joy_speed).max(p.min_path_range_m)
        } else {
            p.adjacent_range_m
        };

        let rotations = p.rotation_count.max(1);
        let rot_step_deg = 360.0 / rotations as f64;
        let rot_deg = |r: usize| rot_step_deg * r as f64 - 180.0;
        let considered: Vec<bool> = (0..rotations)
            .map(|r| {
                wrap_angle((joy_dir_deg - rot_deg(r)).to_radians())
                    .abs()
                    .to_degrees()
                    <= p.dir_thre_deg + LOOP_EPS
            })
            .collect();
        let words = lib.grid.words();
        let groups = lib.group_count();
        let mut obstacle_count = 0;
        let mut attempt = (scale, range);

        while scale >= p.min_path_scale - LOOP_EPS && range >= p.min_path_range_m - LOOP_EPS {
            attempt = (scale, range);
            // Per rotation, paths hit at least once and at least twice: the threshold is 2, so
            // two bitsets count exactly (higher thresholds fall back to per-path counters).
            let mut once = vec![0u64; rotations * words];
            let mut twice = vec![0u64; rotations * words];
            let mut counts: Vec<u32> = if p.point_per_path_thre > 2 {
                vec![0; rotations * lib.paths.len()]
            } else {
                Vec::new()
            };
            obstacle_count = 0;
            for &o in obstacles {
                let dis = o.norm();
                if dis >= range {
                    continue;
                }
                if p.path_crop_by_goal && dis > goal_dis + p.goal_clear_range_m {
                    continue;
                }
                obstacle_count += 1;
                let scaled = o * (1.0 / scale);
                for r in (0..rotations).filter(|&r| considered[r]) {
                    let local = scaled.rotated(-rot_deg(r).to_radians());
                    let Some(bits) = lib.grid.paths_near(local) else {
                        continue;
                    };
                    let (o1, t2) = (
                        &mut once[r * words..(r + 1) * words],
                        &mut twice[r * words..(r + 1) * words],
                    );
                    for w in 0..words {
                        t2[w] |= o1[w] & bits[w];
                        o1[w] |= bits[w];
                    }
                    if !counts.is_empty() {
                        for (id, c) in counts[r * lib.paths.len()..(r + 1) * lib.paths.len()]
                            .iter_mut()
                            .enumerate()
                        {
                            if bits[id / 64] & (1u64 << (id % 64)) != 0 {
                                *c += 1;
                            }
                        }
                    }
                }
            }
            let blocked = |r: usize, id: usize| -> bool {
                match p.point_per_path_thre {
                    0 => true,
                    1 => once[r * words + id / 64] & (1u64 << (id % 64)) != 0,
                    2 => twice[r * words + id / 64] & (1u64 << (id % 64)) != 0,
                    t => counts[r * lib.paths.len() + id] >= t,
                }
            };

            let mut group_scores = vec![0.0f64; rotations * groups];
            for r in (0..rotations).filter(|&r| considered[r]) {
                let rot = rot_deg(r);
                // w: 10 along the fore-aft axis (0 or 180 degrees) down to 1 sideways.
                let w = 1.0 + (rot.abs() - 90.0).abs() / rot_step_deg;
                let w4 = w * w * w * w;
                for (id, path) in lib.paths.iter().enumerate() {
                    if blocked(r, id) {
                        continue;
                    }
                    let d_deg = wrap_angle((joy_dir_deg - path.end_dir_deg - rot).to_radians())
                        .abs()
                        .to_degrees();
                    let score = (1.0 - (p.dir_weight * d_deg).sqrt().sqrt()) * w4;
                    if score > 0.0 {
                        group_scores[r * groups + path.group] += score;
                    }
                }
            }
            // First maximum wins, in (rotation, group) order as on the platform.
            let mut best: Option<(usize, f64)> = None;
            for (i, &s) in group_scores.iter().enumerate() {
                if s > best.map_or(0.0, |b| b.1) {
                    best = Some((i, s));
                }
            }
            if let Some((i, _)) = best {
                let (r, g) = (i / groups, i % groups);
                let rot = rot_deg(r).to_radians();
                let mut path = Vec::new();
                for q in &lib.start_paths[g] {
                    let dis = q.norm();
                    if dis <= range / scale + LOOP_EPS && dis <= goal_dis / scale {
                        path.push(q.rotated(rot) * scale);
                    } else {
                        break;
                    }
                }
                return Plan {
                    path,
                    path_scale: scale,
                    path_range_m: range,
                    found: true,
                    rotation_deg: Some(rot_deg(r)),
                    group: Some(g),
                    goal_bearing_deg: joy_dir_deg,
                    goal_distance_m: goal_dis,
                    obstacle_count,
                };
            }
            if scale >= p.min_path_scale + p.path_scale_step - LOOP_EPS {
                scale -= p.path_scale_step;
                range = p.adjacent_range_m * scale / p.path_scale;
            } else {
                range -= p.path_range_step_m;
            }
        }
        Plan {
            path: vec![Vec2::new(0.0, 0.0)],
            path_scale: attempt.0,
            path_range_m: attempt.1,
            found: false,
            rotation_deg: None,
            group: None,
            goal_bearing_deg: joy_dir_deg,
            goal_distance_m: goal_dis,
            obstacle_count,
        }
    }
}

/// The centroid of each run of equal keys in `order` (key, index into `points`), in the vehicle
/// frame of `pose`.
fn voxel_centroids<K: PartialEq>(
    order: impl Iterator<Item = (K, usize)>,
    points: &[Vec3],
    pose: &Pose,
) -> Vec<Vec2> {
    let mut out = Vec::new();
    let mut run: Option<(K, Vec3, usize)> = None;
    for (key, k) in order {
        match run.as_mut() {
            Some((current, sum, n)) if *current == key => {
                *sum = *sum + points[k];
                *n += 1;
            }
            _ => {
                if let Some((_, sum, n)) = run.take() {
                    out.push(pose.to_local(sum * (1.0 / n as f64)).xy());
                }
                run = Some((key, Vec3::default() + points[k], 1));
            }
        }
    }
    if let Some((_, sum, n)) = run {
        out.push(pose.to_local(sum * (1.0 / n as f64)).xy());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::PointXyzi;

    fn planner() -> LocalPlanner {
        LocalPlanner::new(PlannerParams::default(), PathLibrary::shared_default())
    }

    /// A vertical wall face as terrain points every 0.05 m, intensity = height, up to 1 m.
    fn wall(from: Vec2, to: Vec2) -> Vec<PointXyzi> {
        let n = (from.distance(to) / 0.05).ceil() as usize;
        let mut pts = Vec::new();
        for i in 0..=n {
            let p = from + (to - from) * (i as f64 / n.max(1) as f64);
            for k in 0..=20 {
                let z = k as f32 * 0.05;
                pts.push(PointXyzi {
                    x: p.x as f32,
                    y: p.y as f32,
                    z,
                    intensity: z,
                });
            }
        }
        pts
    }

    fn origin() -> Pose {
        Pose::new(0.0, 0.0, 0.75, 0.0)
    }

    #[test]
    fn open_floor_gives_straight_start_segment_at_scale_075() {
        let plan = planner().plan(&TerrainMap::default(), &origin(), Vec2::new(5.0, 0.0), 1.0);
        assert!(plan.found);
        assert_eq!(plan.path_scale, 0.75);
        assert_eq!(plan.path_range_m, 3.0);
        assert_eq!(plan.rotation_deg, Some(0.0));
        assert_eq!(plan.group, Some(3));
        let end = *plan.path.last().unwrap();
        assert!((end.x - 0.75).abs() < 1e-6 && end.y.abs() < 1e-6, "{end:?}");
    }

    #[test]
    fn goal_behind_is_planned_with_the_library_turned_round() {
        let plan = planner().plan(&TerrainMap::default(), &origin(), Vec2::new(-4.0, 0.0), 1.0);
        assert!(plan.found);
        assert_eq!(plan.rotation_deg, Some(-180.0));
        let end = *plan.path.last().unwrap();
        assert!(end.x < -0.7, "{end:?}");
    }

    #[test]
    fn path_is_cut_at_the_goal_distance() {
        let plan = planner().plan(&TerrainMap::default(), &origin(), Vec2::new(0.3, 0.0), 1.0);
        let end = *plan.path.last().unwrap();
        assert!(end.norm() <= 0.3 + 1e-9 && end.norm() > 0.28, "{end:?}");
    }

    #[test]
    fn enclosure_blocks_everything_and_leaves_a_single_point() {
        let c = [(-0.5, -0.5), (0.6, -0.5), (0.6, 0.5), (-0.5, 0.5)];
        let mut pts = Vec::new();
        for i in 0..4 {
            let (a, b) = (c[i], c[(i + 1) % 4]);
            pts.extend(wall(Vec2::new(a.0, a.1), Vec2::new(b.0, b.1)));
        }
        let plan = planner().plan(
            &TerrainMap { points: pts },
            &origin(),
            Vec2::new(3.0, 0.0),
            1.0,
        );
        assert!(!plan.found);
        assert_eq!(plan.path.len(), 1);
        assert_eq!(plan.path_scale, 0.5);
        assert!(
            (plan.path_range_m - 1.0).abs() < 1e-9,
            "{}",
            plan.path_range_m
        );
    }

    #[test]
    fn wall_across_the_way_turns_the_plan_sideways_clear_of_the_wall() {
        // As on the platform: with the way ahead blocked, a sideways group that bends back towards
        // the goal can be free; its start segment keeps the clearance radius from the wall.
        let terrain = TerrainMap {
            points: wall(Vec2::new(0.6, -4.0), Vec2::new(0.6, 4.0)),
        };
        let plan = planner().plan(&terrain, &origin(), Vec2::new(3.0, 0.0), 1.0);
        if plan.found {
            let rot = plan.rotation_deg.unwrap();
            assert!(rot.abs() >= 50.0, "rotation {rot}");
            let clearance = 0.45 * plan.path_scale - 0.04;
            assert!(plan.path.iter().all(|q| q.x < 0.6 - clearance), "{plan:?}");
        } else {
            assert_eq!(plan.path.len(), 1);
        }
    }

    #[test]
    fn obstacle_beyond_the_goal_is_ignored() {
        let terrain = TerrainMap {
            points: wall(Vec2::new(1.5, -4.0), Vec2::new(1.5, 4.0)),
        };
        let short = planner().plan(&terrain, &origin(), Vec2::new(1.2, 0.0), 1.0);
        assert!(
            short.found,
            "wall at 1.5 m, goal at 1.2 m: the wall does not count"
        );
        assert_eq!(short.obstacle_count, 0);
        let long = planner().plan(&terrain, &origin(), Vec2::new(2.5, 0.0), 1.0);
        assert!(long.obstacle_count > 0);
    }

    #[test]
    fn gap_of_half_a_metre_needs_scale_05_and_a_fifth_of_a_metre_is_never_planned_through() {
        for gap in [0.5, 0.2] {
            let h = gap / 2.0;
            let mut pts = wall(Vec2::new(1.0, h), Vec2::new(1.0, 4.0));
            pts.extend(wall(Vec2::new(1.0, -4.0), Vec2::new(1.0, -h)));
            let terrain = TerrainMap { points: pts };
            let plan = planner().plan(&terrain, &origin(), Vec2::new(2.5, 0.0), 1.0);
            let through = plan.found && plan.rotation_deg.is_some_and(|r| r.abs() < 30.0);
            if gap == 0.5 {
                assert!(through, "gap 0.5: {plan:?}");
                assert_eq!(plan.path_scale, 0.5);
            } else {
                assert!(!through, "gap 0.2 must never be planned through: {plan:?}");
            }
        }
    }

    #[test]
    fn parked_robot_plans_at_scale_05_range_1() {
        let plan = planner().plan(&TerrainMap::default(), &origin(), Vec2::new(0.5, 0.0), 0.0);
        assert_eq!(plan.path_scale, 0.5);
        assert_eq!(plan.path_range_m, 1.0);
    }

    #[test]
    fn low_points_are_not_obstacles_and_voxels_merge_points() {
        let terrain = TerrainMap {
            points: vec![
                PointXyzi {
                    x: 1.0,
                    y: 0.0,
                    z: 0.1,
                    intensity: 0.1,
                },
                PointXyzi {
                    x: 1.01,
                    y: 0.01,
                    z: 0.5,
                    intensity: 0.5,
                },
                PointXyzi {
                    x: 1.05,
                    y: 0.05,
                    z: 0.55,
                    intensity: 0.55,
                },
                PointXyzi {
                    x: 4.0,
                    y: 0.0,
                    z: 0.5,
                    intensity: 0.5,
                },
            ],
        };
        let obs = planner().obstacles(&terrain, &origin());
        assert_eq!(obs.len(), 1, "{obs:?}");
        assert!((obs[0].x - 1.03).abs() < 1e-6);
    }
}
