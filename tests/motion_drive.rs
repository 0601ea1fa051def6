//! Issue #6, "Done when" 2 and 3: `drive_to` through the `Session` (in process, on a
//! `SimPlatform`, no MCP) with `controller_model = cmu` against `= null` (the paper's "w/o platform
//! model" arm), a keep-out corridor on the direct route, and the bounded step toward an
//! unmeasured handle.
//!
//! Handles are measured by the server, never copied from the scene: each target is seeded into the
//! graph as an observation whose support is the server's own accumulated lidar points inside the
//! object's box (what `ground` would lift), after a second of sensing at the spawn. A target the
//! lidar has not seen from a spawn gets another spawn; the scene's boxes only choose the points.
//!
//! The ablation's draw is seeded and committed (`SEED`): every object of 0.3 m or more in the
//! apartment and hotel_room fixtures (107), up to 16 spawns an object drawn from the traversable
//! area 3-8 m from it, the first whose second of sensing measures the target driven from (70
//! drives; the rest are unseen by the lidar from every spawn). CI runs every `ABLATION_STRIDE`-th
//! object (default 12: the file stays under 60 s in debug) and requires cmu never worse than null;
//! the full draw also requires 40 drives and +20 points on the drives crossing an obstacle, and
//! prints both paired sign tests:
//! `cargo test --release --test motion_drive -- --ignored --nocapture ablation_full_draw`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use embodied_nav_mcp::config::{Config, ControllerArm};
use embodied_nav_mcp::geometry::{Bearing, KeepOut, OrientedBox, Segment2, Vec2, Vec3};
use embodied_nav_mcp::mcp::session::{NoControl, Session};
use embodied_nav_mcp::motion::controller_model;
use embodied_nav_mcp::sim::platform::SimPlatform;
use embodied_nav_mcp::sim::scene::{Rgb, Scene, SceneObject, Spawn, Structure, StructureKind};
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};
use embodied_nav_mcp::world::graph::{Observation, Provenance};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SEED: u64 = 0x6472_6976;

fn session(scene: Scene, arm: ControllerArm) -> Session {
    let mut config = Config::default();
    config.motion.controller_model = arm;
    let model = controller_model(&config.motion);
    let world = SimWorld::new(scene, WorldParams::default());
    let mut s = Session::new(config, Box::new(SimPlatform::new(world)), model, None);
    s.platform.advance(1_000_000_000);
    s.sync();
    s
}

/// Seed the graph with the server's own lidar returns inside `b`; `None` if it saw too few.
fn measure(s: &mut Session, label: &str, b: &OrientedBox) -> Option<String> {
    let g = b.grown_xy(0.05);
    let (c, r) = (b.centre.xy(), b.size.x.hypot(b.size.y));
    let support: Vec<Vec3> = s
        .world
        .scan_map
        .points_in(c.x - r, c.y - r, c.x + r, c.y + r)
        .map(|p| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .filter(|p| g.contains_xy(p.xy()) && p.z >= b.z_min() - 0.05 && p.z <= b.z_max() + 0.05)
        .collect();
    if support.len() < 12 {
        return None;
    }
    let now = s.now_ns();
    let h = s.world.graph.observe(Observation::measured(
        label,
        0.9,
        support,
        now,
        Provenance::Ground,
    ));
    Some(h.to_string())
}

fn fixture(name: &str) -> Scene {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/scenes")
        .join(name);
    load_scene(&p).expect("fixture loads")
}

/// One paired drive of the draw.
struct Drive {
    scene: Scene,
    object: usize,
    /// Spawns in draw order, each with whether its segment to the target crosses an obstacle.
    spawns: Vec<(Vec2, bool)>,
}

/// Spawns drawn per object: the first whose sensing measures the target is driven from. Four left
/// objects behind furniture or walls from every spawn unmeasured (36 drives of 107 objects); a
/// spawn is cheap to try (a second of sensing), so more are drawn.
const SPAWNS_PER_OBJECT: usize = 16;

fn obstacle_boxes_except(scene: &Scene, skip: usize) -> Vec<OrientedBox> {
    scene
        .objects
        .iter()
        .enumerate()
        .filter(|(i, o)| *i != skip && o.is_obstacle())
        .map(|(_, o)| o.bbox())
        .chain(
            scene
                .structures
                .iter()
                .filter(|s| s.is_obstacle())
                .map(|s| s.bbox()),
        )
        .collect()
}

/// The seeded draw, and how many objects of 0.3 m or more had no traversable point 3-8 m away.
fn draw() -> (Vec<Drive>, usize) {
    let mut out = Vec::new();
    let mut no_spawn = 0;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    for name in ["apartment.json", "hotel_room.json"] {
        let scene = fixture(name);
        let world = SimWorld::new(scene.clone(), WorldParams::default());
        let area: Vec<Vec2> = world
            .traversable()
            .points
            .iter()
            .map(|p| Vec2::new(p.x as f64, p.y as f64))
            .collect();
        for (i, o) in scene.objects.iter().enumerate() {
            let b = o.bbox();
            if b.size.x.max(b.size.y) < 0.3 {
                continue;
            }
            let near: Vec<Vec2> = area
                .iter()
                .copied()
                .filter(|p| (3.0..8.0).contains(&b.distance_xy(*p)))
                .collect();
            if near.is_empty() {
                no_spawn += 1;
                continue;
            }
            let spawns = (0..SPAWNS_PER_OBJECT)
                .map(|_| {
                    let spawn = near[rng.random_range(0..near.len())];
                    let seg = Segment2::new(spawn, b.centre.xy());
                    let n = (seg.length() / 0.05).ceil() as usize;
                    let crosses = obstacle_boxes_except(&scene, i).iter().any(|ob| {
                        (0..=n).any(|k| {
                            let q = spawn + (seg.b - spawn) * (k as f64 / n as f64);
                            ob.contains_xy(q) && !b.contains_xy(q)
                        })
                    });
                    (spawn, crosses)
                })
                .collect();
            out.push(Drive {
                scene: scene.clone(),
                object: i,
                spawns,
            });
        }
    }
    (out, no_spawn)
}

/// Why a drawn object was not driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Skip {
    /// No spawn's second of sensing gave the target enough lidar returns.
    Unmeasured,
    /// `drive_to` refused.
    Refused,
}

/// Run one drive with `arm` from the first spawn whose second of sensing measures the target
/// (sensing before the drive does not depend on the arm, so both arms pick the same spawn):
/// (arrived, prediction error, crosses an obstacle), or why it was not driven.
fn run(d: &Drive, arm: ControllerArm) -> Result<(bool, f64, bool), Skip> {
    for &(spawn, crosses) in &d.spawns {
        let mut scene = d.scene.clone();
        let o = &scene.objects[d.object];
        let (b, label) = (o.bbox(), o.label.clone());
        let yaw = (b.centre.xy() - spawn).angle();
        scene.spawn = Spawn {
            x: spawn.x,
            y: spawn.y,
            yaw_rad: yaw,
        };
        let mut s = session(scene, arm);
        let Some(h) = measure(&mut s, &label, &b) else {
            continue;
        };
        let r = s
            .drive_to(&h, &[], &mut NoControl)
            .map_err(|_| Skip::Refused)?;
        let end = s.world.pose().ok_or(Skip::Refused)?.1.xy();
        // Arrival is judged against the scene's box here: the test's own ground truth.
        let dist = b.distance_xy(end);
        return Ok((dist <= 1.25, r.prediction_error_m, crosses));
    }
    Err(Skip::Unmeasured)
}

/// Two-sided sign test p-value for `wins` against `losses` (ties dropped).
fn sign_test_p(wins: usize, losses: usize) -> f64 {
    let n = wins + losses;
    if n == 0 {
        return 1.0;
    }
    let k = wins.min(losses);
    let mut c = 1.0f64;
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            c = c * (n - i + 1) as f64 / i as f64;
        }
        tail += c;
    }
    (2.0 * tail / 2f64.powi(n as i32)).min(1.0)
}

/// `full`: the whole "Done when", including +20 points on the crossing drives.
fn ablation(stride: usize, full: bool) {
    let (drives, no_spawn) = draw();
    assert!(drives.len() >= 40, "the draw has {} drives", drives.len());
    let (mut n, mut cmu, mut null, mut wins, mut losses) = (0, 0, 0, 0, 0);
    let (mut nx, mut cmux, mut nullx, mut winsx, mut lossesx) = (0, 0, 0, 0, 0);
    let (mut unmeasured, mut refused) = (0, 0);
    let mut pred_err = Vec::new();
    for d in drives.iter().step_by(stride.max(1)) {
        // The null arm runs only where the cmu arm measured the target (both sense the same).
        let outcome =
            run(d, ControllerArm::Cmu).and_then(|c| run(d, ControllerArm::Null).map(|z| (c, z)));
        let ((c, e, crosses), (z, _, _)) = match outcome {
            Ok(pair) => pair,
            Err(Skip::Unmeasured) => {
                unmeasured += 1;
                continue;
            }
            Err(Skip::Refused) => {
                refused += 1;
                continue;
            }
        };
        pred_err.push(e);
        n += 1;
        cmu += c as usize;
        null += z as usize;
        wins += (c && !z) as usize;
        losses += (z && !c) as usize;
        if crosses {
            nx += 1;
            cmux += c as usize;
            nullx += z as usize;
            winsx += (c && !z) as usize;
            lossesx += (z && !c) as usize;
        }
    }
    eprintln!(
        "ablation draw: {} objects drawn ({no_spawn} of 0.3 m or more had no traversable point 3-8 m away), {} run at stride {stride}: {unmeasured} unmeasured from all {SPAWNS_PER_OBJECT} spawns, {refused} refused",
        drives.len(),
        drives.len().div_ceil(stride.max(1)),
    );
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    pred_err.sort_by(f64::total_cmp);
    eprintln!(
        "ablation: {n} drives; arrival within 1.25 m: cmu {:.1}%, null {:.1}%; cmu-only {wins}, null-only {losses}, sign test p = {:.4}",
        pct(cmu, n),
        pct(null, n),
        sign_test_p(wins, losses)
    );
    eprintln!(
        "  crossing an obstacle: {nx} drives; cmu {:.1}%, null {:.1}%; cmu-only {winsx}, null-only {lossesx}, sign test p = {:.4}; median prediction error (cmu) {:.2} m",
        pct(cmux, nx),
        pct(nullx, nx),
        sign_test_p(winsx, lossesx),
        pred_err
            .get(pred_err.len() / 2)
            .copied()
            .unwrap_or(f64::NAN)
    );
    assert!(n >= 5, "too few measured drives: {n}");
    assert!(cmu >= null, "cmu {cmu} < null {null} of {n}");
    if full {
        assert!(
            n >= 40,
            "the issue asks for at least 40 drives: {n} measured"
        );
    }
    if full && nx >= 5 {
        assert!(
            pct(cmux, nx) >= pct(nullx, nx) + 20.0,
            "crossing drives: cmu {cmux}, null {nullx} of {nx}"
        );
    }
}

#[test]
fn ablation_cmu_arrives_at_least_as_often_as_null() {
    let stride = std::env::var("ABLATION_STRIDE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    ablation(stride, false);
}

#[test]
#[ignore = "full draw: minutes; run with --release"]
fn ablation_full_draw() {
    ablation(1, true);
}

fn structure(kind: StructureKind, x: f64, y: f64, l: f64, w: f64, h: f64) -> Structure {
    Structure {
        kind,
        centre: [x, y, h / 2.0],
        size: [l, w, h],
        heading_rad: 0.0,
        synthesised: false,
    }
}

fn object(id: u32, label: &str, x: f64, y: f64, l: f64, w: f64, h: f64) -> SceneObject {
    SceneObject {
        id,
        label: label.into(),
        centre: [x, y, h / 2.0],
        size: [l, w, h],
        heading_rad: 0.0,
        colour: Rgb(120, 60, 30),
        colour_name: None,
        attributes: BTreeMap::new(),
    }
}

/// A walled 10.5 m x 8 m room: two cabinets with a 1.4 m gap on the direct route from the spawn
/// to a table.
fn gap_room() -> Scene {
    let (x0, x1, y0, y1) = (-1.5, 9.0, -4.0, 4.0);
    let (cx, cy, lx, ly) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0, x1 - x0, y1 - y0);
    let mut floor = structure(StructureKind::Floor, cx, cy, lx, ly, 0.1);
    floor.centre[2] = -0.05;
    Scene {
        name: "gap_room".into(),
        description: None,
        spawn: Spawn::default(),
        objects: vec![
            object(1, "cabinet", 3.5, 1.1, 0.8, 0.8, 1.0),
            object(2, "cabinet", 3.5, -1.1, 0.8, 0.8, 1.0),
            object(3, "table", 7.0, 0.0, 0.8, 0.8, 0.75),
        ],
        structures: vec![
            floor,
            structure(StructureKind::Wall, cx, y0 - 0.075, lx + 0.3, 0.15, 2.7),
            structure(StructureKind::Wall, cx, y1 + 0.075, lx + 0.3, 0.15, 2.7),
            structure(StructureKind::Wall, x0 - 0.075, cy, 0.15, ly, 2.7),
            structure(StructureKind::Wall, x1 + 0.075, cy, 0.15, ly, 2.7),
        ],
        traversable: None,
    }
}

/// Drive to the table, avoiding the passage between the cabinets or not: (arrived, entered).
fn keep_out_drive(avoid: bool) -> (bool, bool) {
    let scene = gap_room();
    let boxes: Vec<OrientedBox> = scene.objects.iter().map(|o| o.bbox()).collect();
    let mut s = session(scene, ControllerArm::Cmu);
    let a = measure(&mut s, "cabinet", &boxes[0]).expect("cabinet a seen");
    let b = measure(&mut s, "cabinet", &boxes[1]).expect("cabinet b seen");
    let t = measure(&mut s, "table", &boxes[2]).expect("table seen through the gap");
    let psg = s.between(&a, &b).expect("a passage").passage;
    let corridor = {
        let p = embodied_nav_mcp::geometry::passage_segment(&boxes[0], &boxes[1]);
        KeepOut::corridor(&p, s.config.geometry.corridor_half_width_m)
    };
    let avoid_list = if avoid { vec![psg] } else { Vec::new() };
    let r = s
        .drive_to(&t, &avoid_list, &mut NoControl)
        .expect("drive_to runs");
    let entered = s.platform_sim().iter().any(|p| corridor.contains(*p));
    let end = s.world.pose().expect("pose").1.xy();
    eprintln!(
        "keep-out (avoid = {avoid}): {:?}, {} waypoints, end ({:.2}, {:.2}), entered corridor: {entered}",
        r.status, r.waypoints_sent, end.x, end.y
    );
    (boxes[2].distance_xy(end) <= 1.25, entered)
}

/// The trajectory of the sim behind a session.
trait SimTrajectory {
    fn platform_sim(&self) -> Vec<Vec2>;
}
impl SimTrajectory for Session {
    fn platform_sim(&self) -> Vec<Vec2> {
        // The server's own odometry history: every pose it received.
        self.world
            .poses_between(0, u64::MAX)
            .map(|(_, p)| p.xy())
            .collect()
    }
}

#[test]
fn with_avoid_the_robot_reaches_the_goal_outside_the_corridor_and_without_it_goes_through() {
    let (arrived, entered) = keep_out_drive(true);
    assert!(arrived, "with avoid the robot reaches the table");
    assert!(
        !entered,
        "with avoid the trajectory stays out of the corridor"
    );
    let (arrived, entered) = keep_out_drive(false);
    assert!(arrived, "without avoid the robot reaches the table");
    assert!(
        entered,
        "without avoid the direct route goes through the corridor"
    );
}

#[test]
fn an_unmeasured_handle_is_a_bounded_step_along_its_bearing_through_the_model() {
    let mut s = session(gap_room(), ControllerArm::Cmu);
    let (_, pose) = s.world.pose().expect("pose");
    let bearing = Bearing {
        origin: Vec3::new(pose.x, pose.y, 0.985),
        azimuth_rad: 0.0,
        elevation_rad: 0.0,
    };
    let now = s.now_ns();
    let h = s
        .world
        .graph
        .observe(Observation::unmeasured(
            "lamp",
            0.8,
            bearing,
            now,
            Provenance::Ground,
        ))
        .to_string();
    let r = s.drive_to(&h, &[], &mut NoControl).expect("drive_to runs");
    assert!(r.note.contains("unmeasured"), "{}", r.note);
    let end = s.world.pose().expect("pose").1.xy();
    let step = end.distance(pose.xy());
    assert!((1.0..=1.8).contains(&step), "stepped {step:.2} m");
    assert!(
        end.x > 1.0 && end.y.abs() < 0.4,
        "along the bearing: {end:?}"
    );
    assert!(r.prediction_error_m < 0.5, "{r:?}");
}
