//! `embodied-nav-mcp bench`: the simulator's speed figures, printed as a table on stderr and as one
//! JSON object on stdout. Timings are wall-clock medians over repetitions on this machine; compare
//! ratios between runs on the same machine, never absolute figures across machines. The default
//! scene is compiled in ([`super::builtin`]), so an installed binary runs it from any directory.

use std::time::Instant;

use clap::Args;

use crate::geometry::Pose;

use super::builtin::BUILTIN_SCENES;
use super::drive::{EpisodeFigures, bench_episode};
use super::lidar::{Lidar, LidarParams};
use super::palette::Palette;
use super::render::render_panorama;
use super::scene::Scene;
use super::scene_io::load_scene;
use super::terrain::{TerrainAnalysis, TerrainParams};
use super::traversable;

/// Arguments of `bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Scene to measure on (defaults to the built-in fixture scene with the most objects); the
    /// server's figures always use the built-in `flat` and `apartment`.
    #[arg(long)]
    pub scene: Option<std::path::PathBuf>,
    /// Repetitions per figure.
    #[arg(long, default_value_t = 20)]
    pub reps: usize,
    /// Skip the 10-minute episode (the slowest figure).
    #[arg(long)]
    pub skip_episode: bool,
    /// Only the server's figures (ground, cone query, MCP round trip).
    #[arg(long)]
    pub server_only: bool,
}

/// One measured figure.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Figure {
    pub name: String,
    pub median_ms: f64,
    pub min_ms: f64,
    pub target_ms: Option<f64>,
    pub reps: usize,
}

fn time_it<F: FnMut()>(name: &str, reps: usize, target_ms: Option<f64>, mut f: F) -> Figure {
    f(); // warm-up: caches, lazily built tables
    let mut ms: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    Figure {
        name: name.to_string(),
        median_ms: ms[ms.len() / 2],
        min_ms: ms[0],
        target_ms,
        reps: ms.len(),
    }
}

/// The built-in fixture scene with the most objects, and how to name it.
fn largest_builtin() -> anyhow::Result<(String, Scene)> {
    let mut best: Option<(String, Scene)> = None;
    for b in BUILTIN_SCENES {
        let s = b.scene()?;
        if best
            .as_ref()
            .is_none_or(|(_, kept)| s.objects.len() > kept.objects.len())
        {
            best = Some((b.origin(), s));
        }
    }
    best.ok_or_else(|| anyhow::anyhow!("no built-in scene"))
}

/// Figures for one scene.
pub fn figures(scene: &Scene, reps: usize) -> Vec<Figure> {
    let pose = Pose::new(scene.spawn.x, scene.spawn.y, 0.75, scene.spawn.yaw_rad);
    let palette = Palette::new(scene);
    let lidar = Lidar::new(LidarParams::default(), 1);
    let mut out = vec![time_it(
        "render 1920x640 panorama",
        reps,
        Some(80.0),
        || {
            std::hint::black_box(render_panorama(scene, &palette, &pose));
        },
    )];
    out.push(time_it("lidar sweep", reps, Some(10.0), || {
        std::hint::black_box(lidar.sweep(scene, &pose, 0));
    }));
    let scan = lidar.sweep(scene, &pose, 0);
    let mut terrain = TerrainAnalysis::new(TerrainParams::default());
    let mut stamp_ns = 0u64;
    out.push(time_it("terrain map update", reps, Some(10.0), || {
        stamp_ns += 200_000_000;
        std::hint::black_box(terrain.update(&scan, &pose, stamp_ns));
    }));
    // At rest, as through an agent's think time: one cast, a fresh noise draw per sweep at 5 Hz,
    // so the accumulated cloud and its lookups are the platform's, not one scan folded again.
    // The sweeps are drawn first: the figure times the update alone.
    let hits = lidar.cast(scene, &pose);
    let sweeps = reps.max(10) * 5;
    let scans: Vec<_> = (0..=sweeps as u64)
        .map(|k| lidar.returns(&hits, &pose, k))
        .collect();
    let mut parked = TerrainAnalysis::new(TerrainParams::default());
    let mut k = 0usize;
    out.push(time_it("terrain update, parked", sweeps, None, || {
        k += 1;
        let scan = &scans[k % scans.len()];
        std::hint::black_box(parked.update(scan, &pose, k as u64 * 200_000_000));
    }));
    out.push(time_it("traversable area", reps.min(5), None, || {
        std::hint::black_box(traversable::compute(
            scene,
            traversable::TRAVERSABLE_CLEARANCE_M,
            0.05,
        ));
    }));
    out
}

/// The 10-minute episode benchmark (issue #3): 20 waypoints, a render at every 2 Hz tick while the
/// robot moves.
pub fn episode(scene: &Scene, seed: u64) -> EpisodeFigures {
    bench_episode(scene, seed)
}

pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let (shown, scene) = match &args.scene {
        Some(p) => (p.display().to_string(), load_scene(p)?),
        None => largest_builtin()?,
    };
    if cfg!(debug_assertions) {
        tracing::warn!("benchmarks of a debug build; use `cargo run --release -- bench`");
    }
    let figs = figures(&scene, args.reps);
    eprintln!(
        "scene {shown} ({} objects, {} structures)",
        scene.objects.len(),
        scene.structures.len()
    );
    for f in &figs {
        let target = f
            .target_ms
            .map(|t| format!("target < {t} ms"))
            .unwrap_or_default();
        eprintln!(
            "{:<28} median {:>8.2} ms   min {:>8.2} ms   {target}",
            f.name, f.median_ms, f.min_ms
        );
    }
    let ep = if args.skip_episode {
        None
    } else {
        Some(episode(&scene, 1))
    };
    if let Some(e) = &ep {
        eprintln!(
            "{:<28} wall {:>8.2} s for {:.0} s of platform time ({} renders, {:.2} s of them); {} of {} waypoints reached; target < 90 s",
            "10-minute episode",
            e.wall_s,
            e.platform_s,
            e.renders,
            e.render_wall_s,
            e.reached,
            e.waypoints
        );
    }
    let json = serde_json::json!({
        "scene": shown,
        "objects": scene.objects.len(),
        "figures": figs,
        "episode": ep.map(|e| serde_json::json!({
            "wall_s": e.wall_s, "render_wall_s": e.render_wall_s, "platform_s": e.platform_s,
            "renders": e.renders, "waypoints": e.waypoints, "reached": e.reached,
            "stopped_short": e.stopped_short, "timed_out": e.timed_out, "collisions": e.collisions,
        })),
    });
    println!("{json}");
    Ok(())
}
