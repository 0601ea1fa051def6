//! Hand-written geometry against the design card's crates (nalgebra, parry2d-f64, parry3d-f64) on
//! the same inputs, to decide which the crate uses (issue #14: keep a hand-written routine only where
//! the library is more than 20% slower). Each comparison holds the loser's code here, so the choice
//! stays reproducible after the crate dropped it.
//!
//! `cargo bench --bench geometry` (release), or, sharing the debug dependency build,
//! `CARGO_PROFILE_DEV_OPT_LEVEL=2 cargo test --bench geometry` (the crate at the dependencies'
//! opt-level 2). Set `RAYON_NUM_THREADS=1` on a shared machine: the cast splits rows over threads.
//! Runs of the two sides are interleaved; figures are medians; compare the ratios, not the
//! absolute times. Each comparison also prints how far the two answers differ.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use embodied_nav_mcp::geometry::{OrientedBox, Pose, Vec3, iou_3d};
use embodied_nav_mcp::sim::lidar::LidarParams;
use embodied_nav_mcp::sim::raycast::{AngularRaster, RayHit, RayOrigin, Surface, cast};
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::scene_io::load_scene;
use nalgebra::Point3;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::query::{Ray, RayCast};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const REPS: usize = 15;

/// Median milliseconds of `a` and `b`, run alternately `REPS` times after one warm-up each.
fn interleaved(mut a: impl FnMut(), mut b: impl FnMut()) -> (f64, f64) {
    a();
    b();
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for _ in 0..REPS {
        let t = Instant::now();
        a();
        ta.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        b();
        tb.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (median(&mut ta), median(&mut tb))
}

fn report(name: &str, hand_ms: f64, lib_ms: f64, lib: &str, agreement: &str) {
    println!(
        "{name:<34} hand {hand_ms:>9.3} ms   {lib:<12} {lib_ms:>9.3} ms   library/hand {:>5.2}   {agreement}",
        lib_ms / hand_ms
    );
}

// ---- ray cast: the lidar sweep -------------------------------------------------------------------

/// Every box of the scene (objects, then structures: the order of `Surface` indices) as a parry
/// cuboid at its pose, in one BVH.
struct ParryScene {
    shapes: Vec<(parry3d_f64::math::Pose, parry3d_f64::shape::Cuboid, Surface)>,
    bvh: Bvh,
}

fn parry_scene(scene: &Scene) -> ParryScene {
    let boxes = scene
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| (o.bbox(), Surface::Object(i as u32)))
        .chain(
            scene
                .structures
                .iter()
                .enumerate()
                .map(|(i, s)| (s.bbox(), Surface::Structure(i as u32))),
        )
        .filter(|(b, _)| b.size.x > 0.0 && b.size.y > 0.0 && b.size.z > 0.0);
    let shapes: Vec<_> = boxes
        .map(|(b, s)| {
            let (pose, cuboid) = b.cuboid();
            (pose, cuboid, s)
        })
        .collect();
    let aabbs: Vec<Aabb> = shapes.iter().map(|(p, c, _)| c.aabb(p)).collect();
    ParryScene {
        bvh: Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs),
        shapes,
    }
}

/// The lidar sweep by parry: one BVH ray cast per ray, the floor plane as in `raycast::cast`.
fn parry_cast(scene: &Scene, raster: &AngularRaster, origin: &RayOrigin) -> Vec<RayHit> {
    let ps = parry_scene(scene);
    let o = parry3d_f64::math::Vector::new(origin.position.x, origin.position.y, origin.position.z);
    let mut out = Vec::with_capacity(raster.rows() * raster.columns());
    for row in 0..raster.rows() {
        for col in 0..raster.columns() {
            let d = raster.direction(col, row).rotated_z(origin.yaw_rad);
            let mut best = if d.z < 0.0 && origin.position.z > 0.0 {
                RayHit {
                    range_m: origin.position.z / -d.z,
                    surface: Surface::Floor,
                }
            } else {
                RayHit {
                    range_m: f64::INFINITY,
                    surface: Surface::Nothing,
                }
            };
            let ray = Ray::new(o, parry3d_f64::math::Vector::new(d.x, d.y, d.z));
            let max = best.range_m.min(f64::MAX);
            if let Some((leaf, t)) = ps.bvh.cast_ray(&ray, max, |leaf, best_t| {
                let (pose, cuboid, _) = &ps.shapes[leaf as usize];
                cuboid.cast_ray(pose, &ray, best_t, false)
            }) && t < best.range_m
            {
                best = RayHit {
                    range_m: t,
                    surface: ps.shapes[leaf as usize].2,
                };
            }
            out.push(best);
        }
    }
    out
}

fn bench_lidar(name: &str, scene: &Scene) {
    let params = LidarParams::default();
    let n = params.azimuth_count();
    let Ok(raster) = AngularRaster::new(
        0.0,
        std::f64::consts::TAU / n as f64,
        n,
        params.ring_elevations_rad(),
    ) else {
        println!("{name}: the default lidar makes no raster");
        return;
    };
    let origin = RayOrigin {
        position: Vec3::new(scene.spawn.x, scene.spawn.y, 0.75),
        yaw_rad: scene.spawn.yaw_rad,
    };
    let (hand, lib) = (
        cast(scene, &raster, &origin),
        parry_cast(scene, &raster, &origin),
    );
    let mismatched = hand
        .iter()
        .zip(&lib)
        .filter(|(a, b)| a.surface != b.surface)
        .count();
    let max_diff = hand
        .iter()
        .zip(&lib)
        .filter(|(a, b)| a.surface == b.surface && a.range_m.is_finite())
        .map(|(a, b)| (a.range_m - b.range_m).abs())
        .fold(0.0, f64::max);
    let (th, tl) = interleaved(
        || {
            black_box(cast(scene, &raster, &origin));
        },
        || {
            black_box(parry_cast(scene, &raster, &origin));
        },
    );
    report(
        &format!("lidar sweep {name} ({} rays)", hand.len()),
        th,
        tl,
        "parry3d BVH",
        &format!("surfaces differ on {mismatched} rays, max range diff {max_diff:.1e} m"),
    );
}

// ---- single-box ray hit (the renderer's label rays) ------------------------------------------------

fn bench_ray_hit(boxes: &[OrientedBox], rng: &mut ChaCha8Rng) {
    let rays: Vec<(Vec3, Vec3)> = (0..20_000)
        .map(|_| {
            let o = Vec3::new(
                rng.random_range(-5.0..5.0),
                rng.random_range(-5.0..5.0),
                rng.random_range(0.5..1.5),
            );
            let az: f64 = rng.random_range(-3.2..3.2);
            let el: f64 = rng.random_range(-0.6..0.6);
            (
                o,
                Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()),
            )
        })
        .collect();
    let cuboids: Vec<_> = boxes.iter().map(|b| b.cuboid()).collect();
    let hand = || {
        let mut hits = 0usize;
        for (o, d) in &rays {
            for b in boxes {
                hits += b.ray_hit(*o, *d).is_some() as usize;
            }
        }
        hits
    };
    let lib = || {
        let mut hits = 0usize;
        for (o, d) in &rays {
            let ray = Ray::new(
                parry3d_f64::math::Vector::new(o.x, o.y, o.z),
                parry3d_f64::math::Vector::new(d.x, d.y, d.z),
            );
            for (pose, c) in &cuboids {
                hits += c.cast_ray(pose, &ray, f64::MAX, false).is_some() as usize;
            }
        }
        hits
    };
    let mut max_diff: f64 = 0.0;
    let mut mismatched = 0usize;
    for (o, d) in rays.iter().take(2000) {
        let ray = Ray::new(
            parry3d_f64::math::Vector::new(o.x, o.y, o.z),
            parry3d_f64::math::Vector::new(d.x, d.y, d.z),
        );
        for (b, (pose, c)) in boxes.iter().zip(&cuboids) {
            match (b.ray_hit(*o, *d), c.cast_ray(pose, &ray, f64::MAX, false)) {
                (Some(a), Some(p)) => max_diff = max_diff.max((a - p).abs()),
                (None, None) => {}
                _ => mismatched += 1,
            }
        }
    }
    let (th, tl) = interleaved(
        || {
            black_box(hand());
        },
        || {
            black_box(lib());
        },
    );
    report(
        &format!("ray-box hit ({}x{})", rays.len(), boxes.len()),
        th,
        tl,
        "parry3d",
        &format!("hit/miss differ {mismatched}, max t diff {max_diff:.1e}"),
    );
}

// ---- footprint IoU ----------------------------------------------------------------------------------

/// The footprint IoU through parry2d's convex polygon intersection (the crate keeps its own clip).
fn iou_parry(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let h = (a.z_max().min(b.z_max()) - a.z_min().max(b.z_min())).max(0.0);
    if h <= 0.0 {
        return 0.0;
    }
    let mut clipped = Vec::with_capacity(8);
    parry2d_f64::transformation::convex_polygons_intersection_points(
        &a.footprint_polygon(),
        &b.footprint_polygon(),
        &mut clipped,
    );
    let n = clipped.len();
    let area = if n < 3 {
        0.0
    } else {
        ((0..n)
            .map(|i| clipped[i].perp_dot(clipped[(i + 1) % n]))
            .sum::<f64>()
            / 2.0)
            .abs()
    };
    let inter = area * h;
    let union = a.volume() + b.volume() - inter;
    if union <= 0.0 {
        0.0
    } else {
        (inter / union).clamp(0.0, 1.0)
    }
}

/// Box pairs as the tracker and the scoring meet them: each scene box against noisy fits of itself
/// (shifted, turned, resized), identical copies, quarter turns, and its neighbours.
fn box_pairs(boxes: &[OrientedBox], rng: &mut ChaCha8Rng) -> Vec<(OrientedBox, OrientedBox)> {
    let mut pairs = Vec::new();
    for (i, b) in boxes.iter().enumerate() {
        pairs.push((*b, *b));
        let mut turned = *b;
        turned.yaw_rad += std::f64::consts::FRAC_PI_2;
        std::mem::swap(&mut turned.size.x, &mut turned.size.y);
        pairs.push((*b, turned));
        for _ in 0..40 {
            let mut f = *b;
            f.centre = f.centre
                + Vec3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.1..0.1),
                );
            f.size = Vec3::new(
                f.size.x * rng.random_range(0.7..1.3),
                f.size.y * rng.random_range(0.7..1.3),
                f.size.z * rng.random_range(0.8..1.2),
            );
            f.yaw_rad += rng.random_range(-0.4..0.4);
            pairs.push((*b, f));
        }
        for other in boxes.iter().skip(i + 1).take(10) {
            pairs.push((*b, *other));
        }
    }
    pairs
}

fn bench_iou(pairs: &[(OrientedBox, OrientedBox)]) {
    let worst = pairs
        .iter()
        .map(|(a, b)| ((iou_3d(a, b) - iou_parry(a, b)).abs(), a, b))
        .max_by(|x, y| x.0.total_cmp(&y.0));
    let max_diff = worst.map_or(0.0, |w| w.0);
    let (th, tl) = interleaved(
        || {
            black_box(pairs.iter().map(|(a, b)| iou_3d(a, b)).sum::<f64>());
        },
        || {
            black_box(pairs.iter().map(|(a, b)| iou_parry(a, b)).sum::<f64>());
        },
    );
    report(
        &format!("footprint IoU ({} pairs)", pairs.len()),
        th,
        tl,
        "parry2d",
        &format!("max IoU diff {max_diff:.1e}"),
    );
    let differing = pairs
        .iter()
        .filter(|(a, b)| (iou_3d(a, b) - iou_parry(a, b)).abs() > 1e-9)
        .count();
    if let Some((d, a, b)) = worst.filter(|w| w.0 > 1e-9) {
        println!(
            "  IoU differs by more than 1e-9 on {differing} pairs; worst ({d:.3}): hand {} parry {} for\n  {a:?}\n  {b:?}",
            iou_3d(a, b),
            iou_parry(a, b)
        );
    }
}

// ---- footprint overlap and gap (metric.rs) ----------------------------------------------------------

/// The crate's former footprint gap: for disjoint convex polygons the nearest pair includes a
/// corner of one of them.
fn gap_hand(a: &OrientedBox, b: &OrientedBox) -> f64 {
    use embodied_nav_mcp::geometry::footprints_overlap;
    if footprints_overlap(a, b) {
        return 0.0;
    }
    let from_a = a
        .corners_xy()
        .iter()
        .map(|p| b.distance_xy(*p))
        .fold(f64::INFINITY, f64::min);
    let from_b = b
        .corners_xy()
        .iter()
        .map(|p| a.distance_xy(*p))
        .fold(f64::INFINITY, f64::min);
    from_a.min(from_b)
}

fn bench_overlap_and_gap(pairs: &[(OrientedBox, OrientedBox)]) {
    use embodied_nav_mcp::geometry::{footprint_gap_m, footprints_overlap};
    use parry2d_f64::query::details::intersection_test_cuboid_cuboid;
    let shapes: Vec<_> = pairs
        .iter()
        .map(|(a, b)| (a.footprint_cuboid(), b.footprint_cuboid()))
        .collect();
    let overlap_lib = |((pa, ca), (pb, cb)): &(
        (parry2d_f64::math::Pose, parry2d_f64::shape::Cuboid),
        (parry2d_f64::math::Pose, parry2d_f64::shape::Cuboid),
    )| intersection_test_cuboid_cuboid(&pa.inv_mul(pb), ca, cb);
    let overlap_differs = pairs
        .iter()
        .zip(&shapes)
        .filter(|((a, b), s)| footprints_overlap(a, b) != overlap_lib(s))
        .count();
    let gap_diff = pairs
        .iter()
        .map(|(a, b)| (footprint_gap_m(a, b) - gap_hand(a, b)).abs())
        .fold(0.0, f64::max);
    let (th, tl) = interleaved(
        || {
            black_box(
                pairs
                    .iter()
                    .filter(|(a, b)| footprints_overlap(a, b))
                    .count(),
            );
        },
        || {
            black_box(shapes.iter().filter(|s| overlap_lib(s)).count());
        },
    );
    report(
        &format!("footprints overlap ({} pairs)", pairs.len()),
        th,
        tl,
        "parry2d",
        &format!("answers differ on {overlap_differs}"),
    );
    let (th, tl) = interleaved(
        || {
            black_box(pairs.iter().map(|(a, b)| gap_hand(a, b)).sum::<f64>());
        },
        || {
            black_box(
                pairs
                    .iter()
                    .map(|(a, b)| footprint_gap_m(a, b))
                    .sum::<f64>(),
            );
        },
    );
    report(
        &format!("footprint gap ({} pairs)", pairs.len()),
        th,
        tl,
        "parry2d",
        &format!("max gap diff {gap_diff:.1e} m"),
    );
}

// ---- pose transforms ---------------------------------------------------------------------------------

fn bench_pose(rng: &mut ChaCha8Rng) {
    // A sweep's worth of sensor-frame points registered into the map frame, and back.
    let pose = Pose::new(1.3, -0.7, 0.75, 2.1);
    let points: Vec<Vec3> = (0..28_800)
        .map(|_| {
            Vec3::new(
                rng.random_range(-8.0..8.0),
                rng.random_range(-8.0..8.0),
                rng.random_range(-0.7..2.0),
            )
        })
        .collect();
    let max_diff = points
        .iter()
        .map(|p| {
            let q: Vec3 = (pose.isometry() * Point3::from(*p)).into();
            (q - pose.to_map(*p)).norm()
        })
        .fold(0.0, f64::max);
    let (th, tl) = interleaved(
        || {
            let v: Vec<Vec3> = points.iter().map(|p| pose.to_map(*p)).collect();
            black_box(v);
        },
        || {
            let iso = pose.isometry();
            let v: Vec<Vec3> = points
                .iter()
                .map(|p| (iso * Point3::from(*p)).into())
                .collect();
            black_box(v);
        },
    );
    report(
        &format!("pose to_map ({} points)", points.len()),
        th,
        tl,
        "nalgebra",
        &format!("max diff {max_diff:.1e} m"),
    );
    let (th, tl) = interleaved(
        || {
            let v: Vec<Vec3> = points.iter().map(|p| pose.to_local(*p)).collect();
            black_box(v);
        },
        || {
            let iso = pose.isometry();
            let v: Vec<Vec3> = points
                .iter()
                .map(|p| iso.inverse_transform_point(&Point3::from(*p)).into())
                .collect();
            black_box(v);
        },
    );
    report(
        &format!("pose to_local ({} points)", points.len()),
        th,
        tl,
        "nalgebra",
        "",
    );
}

fn main() {
    // `cargo test --bench` passes harness flags; this bench takes none.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let mut scenes: Vec<(String, Scene)> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .filter_map(|p| {
            let name = p.file_stem()?.to_string_lossy().into_owned();
            load_scene(&p).ok().map(|s| (name, s))
        })
        .collect();
    scenes.sort_by(|a, b| a.0.cmp(&b.0));
    if cfg!(debug_assertions) {
        println!("(debug assertions on: timings of a debug build)");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    for (name, scene) in &scenes {
        bench_lidar(name, scene);
    }
    let boxes: Vec<OrientedBox> = scenes
        .iter()
        .flat_map(|(_, s)| s.objects.iter().map(|o| o.bbox()))
        .collect();
    bench_ray_hit(&boxes[..boxes.len().min(40)], &mut rng);
    let pairs = box_pairs(&boxes, &mut rng);
    bench_iou(&pairs);
    bench_overlap_and_gap(&pairs);
    bench_pose(&mut rng);
}
