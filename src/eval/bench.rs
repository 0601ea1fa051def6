//! The server's speed figures for `embodied-nav-mcp bench` (issue #4): `ground`'s own cost without
//! the VLM round trip (faces, PNG encoding, lifting), one cone-median query over a 2-million-point
//! map, and the MCP round trip of a read-only tool. Wall-clock medians on this machine: compare
//! ratios between runs on the same machine only.

use std::time::Instant;

use anyhow::Context;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::config::Config;
use crate::geometry::camera::Gnomonic;
use crate::geometry::{Pose, Vec3};
use crate::perception::faces::{FaceFormat, FaceParams, faces};
use crate::perception::lift::{LiftInput, lift};
use crate::perception::size_prior::SizePriors;
use crate::sim::scene::Scene;
use crate::sim::world::{SimWorld, WorldParams};
use crate::world::scan_map::{ConeQuery, ScanMap, ScanMapParams};

use super::client::SpawnedServer;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// `ground` without the VLM: cut 4 faces from a full-resolution panorama, encode them as PNG, and
/// lift two boxes a face against the scan accumulated over 2 s at the spawn. Milliseconds.
pub fn ground_cost_ms(scene: &Scene, reps: usize) -> f64 {
    let mut world = SimWorld::new(scene.clone(), WorldParams::default());
    world.step(2_000_000_000);
    let mut map = ScanMap::new(ScanMapParams::default());
    for f in world.drain_frames() {
        if let crate::contract::SensorPayload::Scan(s) = f.payload {
            map.extend(s.points.iter().map(|p| [p.x, p.y, p.z]));
        }
    }
    let frame = world.render_camera();
    let crate::contract::SensorPayload::Image(image) = &frame.payload else {
        return f64::NAN;
    };
    let config = Config::default();
    let params = config.lift;
    let priors = SizePriors::builtin();
    let fp = FaceParams::default();
    let pose: Pose = frame.pose;
    let (mut t_faces, mut t_png, mut t_lift) = (Vec::new(), Vec::new(), Vec::new());
    let times: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            let Ok(fs) = faces(image, &fp) else {
                return f64::NAN;
            };
            t_faces.push(t.elapsed().as_secs_f64() * 1e3);
            let tp = Instant::now();
            for f in &fs {
                std::hint::black_box(f.encode(FaceFormat::Png).ok());
            }
            t_png.push(tp.elapsed().as_secs_f64() * 1e3);
            let tl = Instant::now();
            for f in &fs {
                let model: &Gnomonic = &f.model;
                for bbox_px in [[280.0, 300.0, 360.0, 420.0], [100.0, 330.0, 180.0, 400.0]] {
                    std::hint::black_box(lift(
                        &map,
                        &priors,
                        &params,
                        &LiftInput {
                            face: model,
                            bbox_px,
                            sensor_pose: pose,
                            camera_offset_z_m: 0.235,
                            label: "chair",
                        },
                    ));
                }
            }
            t_lift.push(tl.elapsed().as_secs_f64() * 1e3);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    eprintln!(
        "  of which: faces {:.2} ms, PNG x4 {:.2} ms, 8 lifts {:.2} ms",
        median(t_faces),
        median(t_png),
        median(t_lift)
    );
    median(times)
}

/// One cone-median query over a map of `n` points (random returns on the surfaces of a 20 x 15 x
/// 2.7 m room full of boxes), milliseconds per query.
pub fn cone_query_ms(n: usize, queries: usize) -> (usize, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut map = ScanMap::new(ScanMapParams::default());
    while map.len() < n {
        let p = [
            rng.random_range(-10.0..10.0f32),
            rng.random_range(-7.5..7.5f32),
            rng.random_range(0.0..2.7f32),
        ];
        map.insert(p);
    }
    let origin = Vec3::new(0.0, 0.0, 0.985);
    let t = Instant::now();
    let mut total = 0usize;
    for k in 0..queries {
        let az = k as f64 * 0.37;
        let q = ConeQuery {
            origin,
            azimuth_rad: az,
            elevation_rad: -0.1,
            half_angle_rad: 1.5f64.to_radians(),
            max_range_m: 30.0,
        };
        total += std::hint::black_box(map.cone_returns(&q)).len();
    }
    std::hint::black_box(total);
    (
        map.len(),
        t.elapsed().as_secs_f64() * 1e3 / queries.max(1) as f64,
    )
}

/// p50 and p90 of a read-only tool's MCP round trip (`nearest` over two grounded records) against
/// `serve --sim`, milliseconds.
pub fn round_trip_ms(
    binary: &std::path::Path,
    scene_path: &std::path::Path,
    calls: usize,
) -> anyhow::Result<(f64, f64)> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async {
        // No think time: the figure is the protocol's and the server's overhead, not the 30 s of
        // platform time the simulator charges a call by default to imitate the model's latency.
        let args = vec![
            "serve".to_string(),
            "--sim".to_string(),
            scene_path.display().to_string(),
            "--think-time".to_string(),
            "0".to_string(),
        ];
        let s = SpawnedServer::launch(binary, &args).await?;
        let g = s.call("ground", json!({"phrase": "chair"})).await?;
        let handles: Vec<String> = g
            .structured_content
            .as_ref()
            .and_then(|v| v["candidates"].as_array().cloned())
            .unwrap_or_default()
            .iter()
            .filter_map(|c| c["handle"].as_str().map(str::to_string))
            .collect();
        let (anchor, cands) = match handles.split_first() {
            Some((a, rest)) if !rest.is_empty() => (a.clone(), rest.to_vec()),
            _ => anyhow::bail!("need two chairs in view for the round-trip figure"),
        };
        let mut ms = Vec::with_capacity(calls);
        for _ in 0..calls {
            let t = Instant::now();
            s.call("nearest", json!({"candidates": cands, "anchor": anchor}))
                .await?;
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        s.shutdown().await.ok();
        ms.sort_by(f64::total_cmp);
        Ok((ms[ms.len() / 2], ms[ms.len() * 9 / 10]))
    })
}

/// Print the server's figures (stderr table) and return them as JSON.
/// `scene_json` is the scene's file text: the round trip hands it to `serve --sim` through a
/// temporary file, so the figures need no source tree.
pub fn run(scene: &Scene, scene_json: &str, reps: usize) -> anyhow::Result<serde_json::Value> {
    if cfg!(debug_assertions) {
        tracing::warn!("benchmarks of a debug build; use `cargo run --release -- bench`");
    }
    let ground = ground_cost_ms(scene, reps);
    eprintln!(
        "{:<28} median {ground:>8.2} ms   target < 25 ms (4 faces + PNG + 8 lifts, no VLM)",
        "ground without the VLM"
    );
    let (n, cone) = cone_query_ms(2_000_000, 1000);
    eprintln!(
        "{:<28} mean   {cone:>8.4} ms   target < 0.5 ms ({n} points)",
        "cone-median query"
    );
    let binary = std::env::current_exe()?;
    let scene_path = std::env::temp_dir().join(format!(
        "embodied-nav-bench-{}-{}.json",
        std::process::id(),
        scene.name
    ));
    std::fs::write(&scene_path, scene_json)
        .with_context(|| format!("{}: cannot write", scene_path.display()))?;
    let round_trip = round_trip_ms(&binary, &scene_path, 200);
    // Best effort: a leftover file in the temporary folder is harmless.
    let _ = std::fs::remove_file(&scene_path);
    let (p50, p90) = round_trip?;
    eprintln!(
        "{:<28} p50    {p50:>8.3} ms   p90 {p90:.3} ms   target p50 < 1 ms",
        "MCP round trip (nearest)"
    );
    Ok(
        json!({ "ground_ms": ground, "cone_query_ms": cone, "cone_map_points": n, "round_trip_p50_ms": p50, "round_trip_p90_ms": p90 }),
    )
}
