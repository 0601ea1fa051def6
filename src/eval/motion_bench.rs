//! The motion figures for `embodied-nav-mcp bench` (issue #6): one prediction screen of
//! `CmuWaypointModel` (target under 0.2 ms) and a whole `drive_to` waypoint search (obstacle grid,
//! route field, candidate screen and rollouts; target under 20 ms), on the server's view of a scene
//! after 2 s of sensing at the spawn. Wall-clock medians: compare on the same machine only.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::geometry::Vec2;
use crate::motion::cmu::CmuWaypointModel;
use crate::motion::model::Target;
use crate::motion::params::MotionParams;
use crate::motion::pathset::{PathSet, PathSetParams};
use crate::sim::scene::Scene;
use crate::sim::world::{SimWorld, WorldParams};
use crate::world::state::{StateParams, WorldState};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Screen and search timings (milliseconds) over `reps` repetitions.
pub fn bench_motion(scene: &Scene, reps: usize) -> serde_json::Value {
    let mut sim = SimWorld::new(scene.clone(), WorldParams::default());
    sim.step(2_000_000_000);
    let mut world = WorldState::new(StateParams::default());
    for f in sim.drain_frames() {
        world.ingest(f);
    }
    let Some((_, pose)) = world.pose() else {
        return json!({ "error": "no odometry" });
    };
    let model = CmuWaypointModel::new(MotionParams::default());
    let t0 = Instant::now();
    let grid = model.grid(&world, &pose);
    let grid_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let reps = reps.max(1);
    let waypoints: Vec<Vec2> = (0..reps * 50)
        .map(|_| pose.xy() + Vec2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)))
        .collect();
    let mut screen = Vec::new();
    for chunk in waypoints.chunks(50) {
        let t = Instant::now();
        for w in chunk {
            std::hint::black_box(model.screen(&world, &grid, pose.xy(), *w));
        }
        screen.push(t.elapsed().as_secs_f64() * 1e3 / chunk.len() as f64);
    }
    // The planner's path set and correspondence grid: built once per process, on first use.
    let t = Instant::now();
    std::hint::black_box(PathSet::new(&PathSetParams::default()));
    let path_set_ms = t.elapsed().as_secs_f64() * 1e3;
    // The finer rollout (what `predict` answers), on the first 20 of the same waypoints.
    let mut rollout = Vec::new();
    for w in waypoints.iter().take(20) {
        let t = Instant::now();
        std::hint::black_box(model.rollout(&world, &grid, pose.xy(), pose.yaw_rad, *w));
        rollout.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let target = scene
        .objects
        .iter()
        .filter(|o| o.is_obstacle())
        .map(|o| o.bbox())
        .min_by(|a, b| {
            a.distance_xy(pose.xy())
                .total_cmp(&b.distance_xy(pose.xy()))
        });
    let mut search = Vec::new();
    if let Some(b) = target {
        let t = Target::Footprint {
            bbox: b,
            tolerance_m: 1.25,
        };
        for _ in 0..reps {
            let t0 = Instant::now();
            let g = model.grid(&world, &pose);
            std::hint::black_box(model.plan_on(&world, &g, &pose, &t, &[]));
            search.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    json!({
        "grid_build_ms": grid_ms,
        "path_set_build_ms": path_set_ms,
        "prediction_screen_ms": median(screen),
        "prediction_rollout_ms": median(rollout),
        "drive_to_search_ms": median(search),
    })
}
