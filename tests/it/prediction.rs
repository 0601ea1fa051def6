//! Issue #6, "Done when" 1: the controller model's predicted resting place against where the
//! simulator's controller stops, on every fixture scene. Waypoints are drawn from a seed in three
//! kinds (a third each): inside an object's box, in free traversable space, and behind an obstacle
//! from the robot's pose. The prediction is made from the server's own `WorldState`, built only
//! from the frames the platform produced (as `Navigator` builds it), never from the scene; the
//! scene is used only to draw the waypoints. The robot drives on from where it rested.
//!
//! CI size: 3 waypoints a scene (`PREDICTION_PER_SCENE` overrides), held to a regression floor.
//! The full draw (100 a scene, held to the 90% target):
//! `cargo test --release --test it prediction:: -- --ignored --nocapture`.
//! `PREDICTION_DYNAMICS=1` (or `0`) sets `rollout_follower_dynamics`, `PREDICTION_TURN=1` (or `0`)
//! `rollout_turn_from_rest`; `PREDICTION_TRACE=scene#k,..`
//! prints, for those waypoints, the model's rollout, the sim's controller state every 0.1 s, the
//! terrain map's planner obstacles against the model's (at the start and at rest), and the sim's
//! planner choice against the model's on its grid and on the terrain map.
//! `PREDICTION_DUMP=1` prints each failure's start clearance, nearby obstacle cells and rollout;
//! `PREDICTION_CLASSIFY=1` one line per waypoint (kind, predicted and actual rest and ending, how
//! far each path strays from a straight line, map size at send); `PREDICTION_SCENES=a,b` keeps
//! only those fixtures (file stems).

use std::path::PathBuf;

use embodied_nav_mcp::contract::Pose2D;
use embodied_nav_mcp::geometry::{Segment2, Vec2};
use embodied_nav_mcp::motion::cmu::CmuWaypointModel;
use embodied_nav_mcp::motion::model::ControllerModel;
use embodied_nav_mcp::motion::params::MotionParams;
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};
use embodied_nav_mcp::world::state::{StateParams, WorldState};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const KINDS: [&str; 3] = ["inside_box", "free", "behind_obstacle"];

fn scenes() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("fixtures/scenes")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    v.sort();
    v
}

fn sync(sim: &mut SimWorld, server: &mut WorldState) {
    for f in sim.drain_frames() {
        server.ingest(f);
    }
}

/// Run the sim until the robot rests (commanded speed and yaw rate ~0 for 1 s after it moved or
/// was reached) or 60 s pass, draining frames into the server's view every 0.1 s.
fn run_to_rest(sim: &mut SimWorld, server: &mut WorldState, trace: bool) -> (Vec2, Vec<Vec2>) {
    let start = sim.now_ns();
    let mut track = vec![sim.pose().xy()];
    let mut still_since: Option<u64> = None;
    let mut moved = false;
    while sim.now_ns() - start < 60_000_000_000 {
        for _ in 0..10 {
            sim.step(10_000_000);
        }
        sync(sim, server);
        track.push(sim.pose().xy());
        let c = sim.command();
        if trace {
            let st = sim.controller().status();
            let p = sim.pose();
            eprintln!(
                "  t {:5.1} pose ({:.2},{:.2}) yaw {:5.0} v {:5.2} w {:5.2} | target {:?} found {} scale {:.2} range {:.1} rot {:?} {:?}",
                (sim.now_ns() - start) as f64 * 1e-9,
                p.x,
                p.y,
                p.yaw_rad.to_degrees(),
                c.speed_mps,
                c.yaw_rate_rps,
                st.target
                    .map(|t| ((t.x * 100.0).round() / 100.0, (t.y * 100.0).round() / 100.0)),
                st.path_found,
                st.path_scale,
                st.path_range_m,
                st.path_rotation_deg,
                st.direction
            );
        }
        let still = c.speed_mps.abs() < 1e-3 && c.yaw_rate_rps.abs() < 1e-2;
        moved |= !still;
        let reached = sim.controller().status().reached;
        if still && (moved || reached || sim.now_ns() - start > 3_000_000_000) {
            let t = *still_since.get_or_insert(sim.now_ns());
            if sim.now_ns() - t >= 1_000_000_000 {
                break;
            }
        } else {
            still_since = None;
        }
    }
    (sim.pose().xy(), track)
}

/// How far a track strays from the straight segment between its ends (m): a curved drive round
/// an obstacle strays, a straight one does not.
fn stray_m(track: &[Vec2]) -> f64 {
    let (Some(&a), Some(&b)) = (track.first(), track.last()) else {
        return 0.0;
    };
    let seg = Segment2::new(a, b);
    track
        .iter()
        .map(|q| seg.distance_to(*q))
        .fold(0.0, f64::max)
}

/// Draw one waypoint of `kind` from the robot at `p`, or `None` when the scene offers none.
fn draw(
    kind: usize,
    scene: &Scene,
    server: &WorldState,
    p: Vec2,
    rng: &mut ChaCha8Rng,
) -> Option<Vec2> {
    let obstacles: Vec<_> = scene
        .objects
        .iter()
        .filter(|o| o.is_obstacle())
        .map(|o| o.bbox())
        .chain(
            scene
                .structures
                .iter()
                .filter(|s| s.is_obstacle())
                .map(|s| s.bbox()),
        )
        .collect();
    for _ in 0..400 {
        match kind {
            0 => {
                let near: Vec<_> = scene
                    .objects
                    .iter()
                    .filter(|o| o.is_obstacle() && o.bbox().distance_xy(p) < 5.0)
                    .collect();
                if near.is_empty() {
                    return None;
                }
                let b = near[rng.random_range(0..near.len())].bbox();
                let local = Vec2::new(
                    rng.random_range(-0.5..0.5) * b.size.x,
                    rng.random_range(-0.5..0.5) * b.size.y,
                );
                return Some(b.centre.xy() + local.rotated(b.yaw_rad));
            }
            _ => {
                let r = rng.random_range(1.0..5.0);
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                let w = p + Vec2::new(a.cos(), a.sin()) * r;
                if server.traversable.nearest(w, 0.05).is_none() {
                    continue;
                }
                let seg = Segment2::new(p, w);
                let crosses = obstacles.iter().any(|b| {
                    let n = (seg.length() / 0.05).ceil() as usize;
                    (0..=n).any(|k| b.contains_xy(p + (w - p) * (k as f64 / n as f64)))
                });
                if crosses == (kind == 2) {
                    return Some(w);
                }
            }
        }
    }
    None
}

/// Print, around `pose`, the planner's obstacles in the latest terrain map (intensity over 0.15 m,
/// 0.2 m voxels: `T`) against the model's obstacle points (`M`), both `#`, the robot `R`.
fn obstacle_diff(
    model: &CmuWaypointModel,
    server: &WorldState,
    pose: &embodied_nav_mcp::geometry::Pose,
) {
    let grid = model.grid(server, pose);
    let p = pose.xy();
    let key = |q: Vec2| ((q.x / 0.2).floor() as i64, (q.y / 0.2).floor() as i64);
    let mut terrain = std::collections::HashSet::new();
    if let Some((_, t)) = &server.terrain {
        for q in &t.points {
            let v = Vec2::new(q.x as f64, q.y as f64);
            if q.intensity > 0.15 && v.distance(p) < 3.0 {
                terrain.insert(key(v));
            }
        }
    }
    let model_pts: std::collections::HashSet<_> = grid
        .obstacle_points(p, 3.0)
        .into_iter()
        .map(|(q, _)| key(q))
        .collect();
    let (cx, cy) = key(p);
    for j in (-15..=15).rev() {
        let row: String = (-15..=15)
            .map(|i| {
                let k = (cx + i, cy + j);
                match (terrain.contains(&k), model_pts.contains(&k)) {
                    _ if i == 0 && j == 0 => 'R',
                    (true, true) => '#',
                    (true, false) => 'T',
                    (false, true) => 'M',
                    _ => '.',
                }
            })
            .collect();
        eprintln!("    {row}");
    }
}

/// The simulator's planner on the latest terrain map against the model's path-set choice on its
/// grid and on the same terrain map, from `pose` towards `goal` (diagnostics only).
fn compare_choice(
    model: &CmuWaypointModel,
    server: &WorldState,
    pose: &embodied_nav_mcp::geometry::Pose,
    goal: Vec2,
) {
    use embodied_nav_mcp::motion::pathset::{PathSet, PathSetParams};
    use embodied_nav_mcp::sim::controller::{LocalPlanner, PathLibrary, PlannerParams};
    let Some((_, terrain)) = &server.terrain else {
        return;
    };
    let planner = LocalPlanner::new(PlannerParams::default(), PathLibrary::shared_default());
    for speed in [0.0, 1.0] {
        let plan = planner.plan(terrain, pose, goal, speed);
        let end = plan.path.last().copied().unwrap_or_default();
        eprintln!(
            "  sim planner speed {speed}: found {} scale {:.2} range {:.1} rot {:?} group {:?} end heading {:.0} deg (vehicle) obstacles {}",
            plan.found,
            plan.path_scale,
            plan.path_range_m,
            plan.rotation_deg,
            plan.group,
            end.y.atan2(end.x).to_degrees(),
            plan.obstacle_count
        );
    }
    let set = PathSet::new(&PathSetParams::default());
    let grid = model.grid(server, pose);
    let obs = grid.obstacle_points(pose.xy(), 3.0);
    let c = set.choose(&obs, pose.xy(), pose.yaw_rad, goal);
    eprintln!(
        "  model on grid ({} pts): {:?}",
        obs.len(),
        c.map(|c| (
            c.scale,
            (c.rotation_rad - pose.yaw_rad).to_degrees().round(),
            c.bend_rad.to_degrees().round()
        ))
    );
    // The same terrain points as the planner, voxelised in 3-D (one point per 0.2 m voxel).
    let mut vox = std::collections::BTreeMap::new();
    for q in &terrain.points {
        let v = Vec2::new(q.x as f64, q.y as f64);
        if q.intensity > 0.15 && v.distance(pose.xy()) < 3.0 {
            let k = (
                (q.x / 0.2).floor() as i64,
                (q.y / 0.2).floor() as i64,
                (q.z / 0.2).floor() as i64,
            );
            let e = vox.entry(k).or_insert((Vec2::default(), 0u32));
            e.0 = e.0 + v;
            e.1 += 1;
        }
    }
    let tobs: Vec<(Vec2, u32)> = vox
        .values()
        .map(|(s, n)| (*s * (1.0 / *n as f64), 1))
        .collect();
    let c = set.choose(&tobs, pose.xy(), pose.yaw_rad, goal);
    eprintln!(
        "  model on terrain ({} pts): {:?}",
        tobs.len(),
        c.map(|c| (
            c.scale,
            (c.rotation_rad - pose.yaw_rad).to_degrees().round(),
            c.bend_rad.to_degrees().round()
        ))
    );
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The target: within 0.3 m in 90% of waypoints (asserted on the full draw).
const TARGET: f64 = 0.9;
/// The CI-sized draw's regression floor. With the eight fixtures (issue #17 added two_level, whose
/// third waypoint, inside the dining table, rests 0.70 m from the prediction) the default model
/// reaches 21 of 24 (87.5%), and without `rollout_turn_from_rest` (`PREDICTION_TURN=0`) 20 of 24
/// (83.3%), so a model that loses the turn from rest fails here. (The seven before it: 19 of 21
/// and 18 of 21; the full draw 91.42% and 89.99% of 699.)
const CI_FLOOR: f64 = 0.85;

fn per_scene(default: usize) -> usize {
    std::env::var("PREDICTION_PER_SCENE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[test]
fn predicted_resting_place_ci_draw_holds_the_regression_floor() {
    prediction_draw(per_scene(3), CI_FLOOR);
}

#[test]
#[ignore = "full draw (100 a scene, 7-10 min release); 91.42% by default, 89.99% with PREDICTION_TURN=0"]
fn predicted_resting_place_is_within_03_m_of_the_simulators_in_90_percent() {
    prediction_draw(per_scene(100), TARGET);
}

/// Draw `per_scene` waypoints a scene, drive each, and require `required` within 0.3 m.
fn prediction_draw(per_scene: usize, required: f64) {
    let mut params = MotionParams::default();
    if let Ok(v) = std::env::var("PREDICTION_DYNAMICS") {
        params.rollout_follower_dynamics = v == "1";
    }
    if let Ok(v) = std::env::var("PREDICTION_TURN") {
        params.rollout_turn_from_rest = v == "1";
    }
    let model = CmuWaypointModel::new(params);
    let mut errors: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    let mut worst: Vec<(f64, String)> = Vec::new();
    let (mut predict_s, mut sim_s, mut setup_s) = (0.0, 0.0, 0.0);
    let only = std::env::var("PREDICTION_SCENES").ok();
    let classify = std::env::var("PREDICTION_CLASSIFY").is_ok();
    for (si, path) in scenes().iter().enumerate() {
        if let Some(only) = &only {
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            if !only.split(',').any(|o| o == stem) {
                continue;
            }
        }
        let t_setup = std::time::Instant::now();
        let scene = load_scene(path).expect("fixture loads");
        let mut sim = SimWorld::new(
            scene.clone(),
            WorldParams {
                seed: si as u64,
                ..WorldParams::default()
            },
        );
        let mut server = WorldState::new(StateParams::default());
        sim.step(1_000_000_000);
        sync(&mut sim, &mut server);
        setup_s += t_setup.elapsed().as_secs_f64();
        let mut rng = ChaCha8Rng::seed_from_u64(0x6e61_7600 + si as u64);
        for k in 0..per_scene {
            // The kinds rotate with the scene so every kind is a third of any draw size.
            let kind = (k + si) % 3;
            let Some((_, pose)) = server.pose() else {
                panic!("no odometry")
            };
            let Some(w) = draw(kind, &scene, &server, pose.xy(), &mut rng) else {
                continue;
            };
            let t0 = std::time::Instant::now();
            let pred = model.predict(&server, &pose, w);
            predict_s += t0.elapsed().as_secs_f64();
            let t1 = std::time::Instant::now();
            sim.send_waypoint(Pose2D {
                x: w.x,
                y: w.y,
                theta: 0.0,
            });
            let scan_points_at_send = server.scan_map.len();
            let tag = format!("{}#{k}", scene.name);
            let trace =
                std::env::var("PREDICTION_TRACE").is_ok_and(|t| t.split(',').any(|x| x == tag));
            if trace {
                let pts: Vec<String> = pred
                    .path
                    .iter()
                    .map(|q| format!("({:.2},{:.2})", q.x, q.y))
                    .collect();
                eprintln!(
                    "TRACE {tag}: from ({:.2},{:.2}) yaw {:.0} to ({:.2},{:.2}); model {:?} target {:?}: {}",
                    pose.x,
                    pose.y,
                    pose.yaw_rad.to_degrees(),
                    w.x,
                    w.y,
                    pred.kind,
                    pred.converter_target,
                    pts.join(" ")
                );
                obstacle_diff(&model, &server, &pose);
                compare_choice(&model, &server, &pose, pred.converter_target.unwrap_or(w));
            }
            let (rest, track) = run_to_rest(&mut sim, &mut server, trace);
            if trace {
                let Some((_, at)) = server.pose() else {
                    panic!("no odometry")
                };
                eprintln!("TRACE {tag}: at rest");
                obstacle_diff(&model, &server, &at);
            }
            sim_s += t1.elapsed().as_secs_f64();
            let e = pred.rest.distance(rest);
            if classify {
                // One line per waypoint: kind, predicted vs actual rest and ending, how far each path
                // strays from a straight line, and how much map the server had when it was sent.
                let st = sim.controller().status();
                eprintln!(
                    "WP {} #{k} {} err {:.2} pred {:?} ({:.2},{:.2}) stray {:.2} | sim reached {} ({:.2},{:.2}) stray {:.2} | start->w {:.2} start->sim {:.2} | map {} pts",
                    scene.name,
                    KINDS[kind],
                    e,
                    pred.kind,
                    pred.rest.x,
                    pred.rest.y,
                    stray_m(&pred.path),
                    st.reached,
                    rest.x,
                    rest.y,
                    stray_m(&track),
                    pose.xy().distance(w),
                    pose.xy().distance(rest),
                    scan_points_at_send
                );
            }
            if e > 0.3 && std::env::var("PREDICTION_DUMP").is_ok() {
                let grid = model.grid(&server, &pose);
                let near: Vec<String> = (0..grid.side() * grid.side())
                    .filter(|&i| {
                        grid.clearance_at(i) < 1e-6 && grid.centre(i).distance(pose.xy()) < 1.0
                    })
                    .map(|i| {
                        let c = grid.centre(i);
                        format!("({:.2},{:.2})", c.x, c.y)
                    })
                    .collect();
                let tail: Vec<String> = pred
                    .path
                    .iter()
                    .rev()
                    .take(6)
                    .map(|q| format!("({:.2},{:.2})", q.x, q.y))
                    .collect();
                eprintln!(
                    "  rollout: {} steps, last {}",
                    pred.path.len(),
                    tail.join(" ")
                );
                eprintln!(
                    "FAIL {} {}: start ({:.2},{:.2}) clearance {:.2}, {} occupied cells within 1 m: {}",
                    scene.name,
                    KINDS[kind],
                    pose.x,
                    pose.y,
                    grid.clearance(pose.xy()),
                    near.len(),
                    near.iter().take(12).cloned().collect::<Vec<_>>().join(" ")
                );
            }
            errors[kind].push(e);
            worst.push((
                e,
                format!(
                    "{} #{k} {}: from ({:.2},{:.2}) to ({:.2},{:.2}): predicted ({:.2},{:.2}) {:?}, sim ({:.2},{:.2})",
                    scene.name, KINDS[kind], pose.x, pose.y, w.x, w.y, pred.rest.x, pred.rest.y, pred.kind, rest.x, rest.y
                ),
            ));
        }
    }
    let mut all: Vec<f64> = errors.iter().flatten().copied().collect();
    let within = |v: &[f64]| v.iter().filter(|e| **e <= 0.3).count() as f64 / v.len().max(1) as f64;
    for (k, name) in KINDS.iter().enumerate() {
        let v = &mut errors[k].clone();
        eprintln!(
            "{name:16} n={:3} within 0.3 m: {:5.1}%  median {:.3} m  p90 {:.3} m  max {:.3} m",
            v.len(),
            100.0 * within(v),
            percentile(v, 0.5),
            percentile(v, 0.9),
            percentile(v, 1.0)
        );
    }
    let overall = within(&all);
    eprintln!(
        "overall          n={:3} within 0.3 m: {} ({:.2}%)  median {:.3} m  p90 {:.3} m",
        all.len(),
        all.iter().filter(|e| **e <= 0.3).count(),
        100.0 * overall,
        percentile(&mut all, 0.5),
        percentile(&mut all, 0.9)
    );
    eprintln!("wall: setup {setup_s:.1} s, predictions {predict_s:.1} s, sim drives {sim_s:.1} s");
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (e, s) in worst.iter().take(8) {
        eprintln!("  error {e:.2} m: {s}");
    }
    for v in &errors {
        assert!(
            v.len() * 4 >= all.len(),
            "each kind is at least a quarter of the draw"
        );
    }
    assert!(
        overall >= required,
        "within 0.3 m in {:.2}% of {} waypoints (required {:.0}%)",
        100.0 * overall,
        all.len(),
        100.0 * required
    );
}
