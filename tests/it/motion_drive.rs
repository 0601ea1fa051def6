//! Issue #6, "Done when" 2 and 3: `drive_to` through the `Navigator` (in process, on a
//! `SimPlatform`, no MCP) with `controller_model = cmu` against `= null` (the paper's "w/o platform
//! model" arm), a keep-out corridor on the direct route, and the bounded step toward an
//! unmeasured handle.
//!
//! Handles are measured by the server, never copied from the scene: each target is seeded into the
//! graph as an observation whose support is the server's own accumulated lidar points inside the
//! object's box (what `ground` would lift); the scene's boxes only choose the points.
//!
//! The ablation's draw is seeded and committed (`SEED`): every object of 0.3 m or more in the
//! apartment and hotel_room fixtures, and for each one spawn drawn from the traversable area 3-8 m
//! from its footprint, **whether or not the spawn sees it**, and up to `SIGHTINGS_PER_OBJECT`
//! sighting poses drawn from the traversable area 1-4 m from it. A drive is a question's last
//! step: the robot saw the object earlier in the run, from wherever it was then, and now drives
//! to it from where it is. So the session starts at the first sighting pose whose second of
//! sensing measures the target (the lidar decides, as `ground` would; the choice does not depend
//! on the arm), the handle is measured there, and the robot is then placed at the spawn (a fresh
//! world whose clock runs past the session's, so odometry stays monotone) with the server's world
//! state carried over: graph, accumulated scan, traversable area - less than a real run would
//! hold, which also scanned the way between. One more second of sensing at the spawn, then
//! `drive_to` with each arm.
//!
//! An earlier draw drove each object only from a spawn whose own sensing measured it, i.e. with a
//! lidar line of sight: easy drives (no wall between robot and object), and objects seen from no
//! spawn were never driven. The issue asks for every object, from spawns drawn from the area.
//!
//! CI runs every `ABLATION_STRIDE`-th object (default below: the file stays under 60 s in debug)
//! and requires cmu never worse than null; the full draw also requires 40 drives and +20 points
//! on the drives whose spawn-to-target segment crosses an obstacle, and prints both paired sign
//! tests and every drive the cmu arm fails:
//! `cargo test --release --test it motion_drive::ablation_full_draw -- --ignored --nocapture`.
//! Diagnosis: `ABLATION_ONLY=apartment#32,hotel_room#5` runs just those drives,
//! `ABLATION_DUMP=<dir>` draws each failing drive (both arms) top-down with the server's scan,
//! `ABLATION_VERBOSE=1` prints (and draws) every drive, and
//! `RUST_LOG=embodied_nav_mcp::motion::executor=debug` prints each drive's plans and legs.
//!
//! Figures (seed above, 2026-12-15, default model): 97 drives of 107 objects; cmu 95.9%, null
//! 61.9% (+34.0 points, sign test 33-0, p < 0.0001); on the 89 crossing drives cmu 95.5%, null
//! 59.6% (+36.0 points, 32-0). Without the turn from rest and the direct fallback
//! (`rollout_turn_from_rest = false`, `direct_rollout_count = 0`): cmu 94.8%, 33-1, crossing +34.8
//! points, the one null-only drive the kitchen counter below. The earlier line-of-sight draw gave
//! 70 drives, cmu 97.1% / null 88.6%, crossing +7.5 points. Not driven: 10 objects that no
//! sighting 1-4 m away measures - four in the laundry room, which holds no traversable point (so
//! every sighting is in another room), a 1 cm bath mat, a ceiling light at 2.6 m, and (not
//! checked one by one) a 2 cm laptop, a book on a shelf, a pillow on the sofa and the chair on the
//! counter side of the dining table. The default cmu arm fails 4 drives, all to objects outside
//! the traversable area, and the null arm fails them too: the microwave and coffee machine on the
//! kitchen counter from the next room, the laundry room's washing machine, and a rug under the
//! bedroom's far wall. Without the direct fallback it also fails the kitchen counter (the route
//! field closes the 0.45 m gap between a chair and the wall, which the null arm drives through).

use std::collections::BTreeMap;
use std::path::PathBuf;

use embodied_nav_mcp::config::{Config, ControllerArm};
use embodied_nav_mcp::contract::{Marker, Platform, PlatformError, Pose2D, SensorFrame};
use embodied_nav_mcp::geometry::{Bearing, KeepOut, OrientedBox, Segment2, Vec2, Vec3};
use embodied_nav_mcp::mcp::results::DriveResult;
use embodied_nav_mcp::motion::controller_model;
use embodied_nav_mcp::nav::{Navigator, NoControl};
use embodied_nav_mcp::sim::platform::SimPlatform;
use embodied_nav_mcp::sim::scene::{Rgb, Scene, SceneObject, Spawn, Structure, StructureKind};
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::topdown::TopdownOverlay;
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};
use embodied_nav_mcp::world::graph::{Observation, Provenance};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SEED: u64 = 0x6472_6976;

fn session(scene: Scene, arm: ControllerArm) -> Navigator {
    let mut config = Config::default();
    config.motion.controller_model = arm;
    let model = controller_model(&config.motion);
    let world = SimWorld::new(scene, WorldParams::default());
    let mut s = Navigator::new(config, Box::new(SimPlatform::new(world)), model, None);
    s.platform_mut().advance(1_000_000_000);
    s.sync();
    s
}

/// Seed the graph with the server's own lidar returns inside `b`; `None` if it saw too few.
fn measure(s: &mut Navigator, label: &str, b: &OrientedBox) -> Option<String> {
    let g = b.grown_xy(0.05);
    let (c, r) = (b.centre.xy(), b.size.x.hypot(b.size.y));
    let support: Vec<Vec3> = s
        .world()
        .scan_map
        .points_in(c.x - r, c.y - r, c.x + r, c.y + r)
        .map(|p| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .filter(|p| g.contains_xy(p.xy()) && p.z >= b.z_min() - 0.05 && p.z <= b.z_max() + 0.05)
        .collect();
    if support.len() < 12 {
        return None;
    }
    let now = s.now_ns();
    let h = s.observe(Observation::measured(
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
    /// The fixture, its traversable area fixed (so every world of the drive shares it).
    scene: Scene,
    object: usize,
    /// Sighting candidates in draw order: the first whose sensing measures the target is used.
    sightings: Vec<Vec2>,
    spawn: Vec2,
    /// Whether the spawn-to-target segment crosses an obstacle other than the target.
    crosses: bool,
}

/// Sighting candidates drawn per object: a second of sensing each, until one measures it.
const SIGHTINGS_PER_OBJECT: usize = 16;
/// Footprint distances of the sighting candidates (m): a grounding view, near enough for the
/// lidar to put a dozen returns on small objects.
const SIGHTING_RANGE_M: std::ops::Range<f64> = 1.0..4.0;
/// Footprint distances of the spawn (m): the drives.
const SPAWN_RANGE_M: std::ops::Range<f64> = 3.0..8.0;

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

/// The seeded draw, and how many objects of 0.3 m or more had no traversable point in range.
fn draw() -> (Vec<Drive>, usize) {
    let mut out = Vec::new();
    let mut no_spawn = 0;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    for name in ["apartment.json", "hotel_room.json"] {
        let mut scene = fixture(name);
        let world = SimWorld::new(scene.clone(), WorldParams::default());
        let area: Vec<Vec2> = world
            .traversable()
            .points
            .iter()
            .map(|p| Vec2::new(p.x as f64, p.y as f64))
            .collect();
        scene.traversable = Some(area.iter().map(|p| [p.x, p.y]).collect());
        for (i, o) in scene.objects.iter().enumerate() {
            let b = o.bbox();
            if b.size.x.max(b.size.y) < 0.3 {
                continue;
            }
            let within = |r: &std::ops::Range<f64>| -> Vec<Vec2> {
                area.iter()
                    .copied()
                    .filter(|p| r.contains(&b.distance_xy(*p)))
                    .collect()
            };
            let (near, far) = (within(&SIGHTING_RANGE_M), within(&SPAWN_RANGE_M));
            if near.is_empty() || far.is_empty() {
                no_spawn += 1;
                continue;
            }
            let sightings = (0..SIGHTINGS_PER_OBJECT)
                .map(|_| near[rng.random_range(0..near.len())])
                .collect();
            let spawn = far[rng.random_range(0..far.len())];
            let seg = Segment2::new(spawn, b.centre.xy());
            let n = (seg.length() / 0.05).ceil() as usize;
            let crosses = obstacle_boxes_except(&scene, i).iter().any(|ob| {
                (0..=n).any(|k| {
                    let q = spawn + (seg.b - spawn) * (k as f64 / n as f64);
                    ob.contains_xy(q) && !b.contains_xy(q)
                })
            });
            out.push(Drive {
                scene: scene.clone(),
                object: i,
                sightings,
                spawn,
                crosses,
            });
        }
    }
    (out, no_spawn)
}

/// A session on `scene` with the robot at `at`, facing `toward`, after a second of sensing.
fn session_at(scene: &Scene, at: Vec2, toward: Vec2, arm: ControllerArm) -> Navigator {
    let mut scene = scene.clone();
    scene.spawn = Spawn {
        x: at.x,
        y: at.y,
        yaw_rad: (toward - at).angle(),
    };
    session(scene, arm)
}

/// Place the robot behind `s` at `at` (facing `toward`): a fresh world on the same scene whose
/// clock is first run, unseen, past the session's (the server's odometry is monotone), then a
/// second of sensing. The server's world state (graph, accumulated scan) is kept, as after an
/// earlier view in the same run.
fn relocate(s: &mut Navigator, scene: &Scene, at: Vec2, toward: Vec2) {
    let mut scene = scene.clone();
    scene.spawn = Spawn {
        x: at.x,
        y: at.y,
        yaw_rad: (toward - at).angle(),
    };
    let mut world = SimWorld::new(scene, WorldParams::default());
    world.step_until(s.now_ns() + 100_000_000);
    drop(world.drain_frames());
    s.replace_platform(Box::new(Recording {
        inner: SimPlatform::new(world),
    }));
    s.platform_mut().advance(1_000_000_000);
    s.sync();
}

/// The simulator, keeping the waypoints sent (for the drawings of `ABLATION_DUMP`).
struct Recording {
    inner: SimPlatform,
}

impl Platform for Recording {
    fn now_ns(&self) -> u64 {
        self.inner.now_ns()
    }
    fn drain_frames(&mut self) -> Vec<SensorFrame> {
        self.inner.drain_frames()
    }
    fn capture_image(&mut self) -> Option<SensorFrame> {
        self.inner.capture_image()
    }
    fn advance(&mut self, duration_ns: u64) {
        self.inner.advance(duration_ns);
    }
    fn send_waypoint(&mut self, waypoint: Pose2D) -> Result<(), PlatformError> {
        DUMP_WAYPOINTS.with(|w| w.borrow_mut().push(Vec2::new(waypoint.x, waypoint.y)));
        self.inner.send_waypoint(waypoint)
    }
    fn send_marker(&mut self, marker: Marker) -> Result<(), PlatformError> {
        self.inner.send_marker(marker)
    }
    fn send_count(&mut self, count: i32) -> Result<(), PlatformError> {
        self.inner.send_count(count)
    }
}

thread_local! {
    /// The waypoints the current drive sent (the session owns its platform as a trait object).
    static DUMP_WAYPOINTS: std::cell::RefCell<Vec<Vec2>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// With `ABLATION_DUMP=<dir>`: a top-down PNG of one arm's drive (the server's accumulated scan
/// as dots, the trajectory since the spawn, the waypoints sent, the end, the target outlined).
fn dump(d: &Drive, s: &Navigator, arm: ControllerArm, since_ns: u64) {
    let Some(dir) = std::env::var_os("ABLATION_DUMP") else {
        return;
    };
    let o = &d.scene.objects[d.object];
    let (lo, hi) = (-50.0, 50.0);
    let points: Vec<Vec2> = s
        .world()
        .scan_map
        .points_in(lo, lo, hi, hi)
        .filter(|p| p[2] > 0.15 && p[2] < 1.25)
        .map(|p| Vec2::new(p[0] as f64, p[1] as f64))
        .collect();
    let trajectory: Vec<Vec2> = s
        .world()
        .poses_between(since_ns, u64::MAX)
        .map(|(_, p)| p.xy())
        .collect();
    let overlay = TopdownOverlay {
        px_per_m: 90.0,
        trajectory: trajectory.clone(),
        waypoints: DUMP_WAYPOINTS.with(|w| w.borrow().clone()),
        rest_poses: trajectory.last().copied().into_iter().collect(),
        points,
        highlights: vec![(o.bbox(), [255, 0, 255])],
        ..TopdownOverlay::default()
    };
    let img = embodied_nav_mcp::sim::topdown::draw(&d.scene, &overlay);
    let path = PathBuf::from(dir).join(format!("{}_{}_{arm:?}.png", d.scene.name, o.id));
    if let Err(e) = img.save(&path) {
        eprintln!("ABLATION_DUMP: {}: {e}", path.display());
    }
}

/// The first sighting candidate whose second of sensing measures the target (arm-independent).
fn sighting(d: &Drive) -> Option<Vec2> {
    let o = &d.scene.objects[d.object];
    let b = o.bbox();
    d.sightings.iter().copied().find(|&at| {
        let mut s = session_at(&d.scene, at, b.centre.xy(), ControllerArm::Null);
        measure(&mut s, &o.label, &b).is_some()
    })
}

/// How one arm's drive ended.
#[derive(Debug, Clone)]
struct Outcome {
    arrived: bool,
    /// Footprint distance at the end (m, the scene's box: the test's own ground truth).
    distance_m: f64,
    prediction_error_m: f64,
    status: String,
    waypoints: u32,
    end: Vec2,
}

/// Measure the target from `seen_from`, move to the spawn, and drive there with `arm`; `None`
/// when `drive_to` refused.
fn run(d: &Drive, seen_from: Vec2, arm: ControllerArm) -> Option<Outcome> {
    let o = &d.scene.objects[d.object];
    let (b, label) = (o.bbox(), o.label.clone());
    let mut s = session_at(&d.scene, seen_from, b.centre.xy(), arm);
    let h = measure(&mut s, &label, &b)?;
    relocate(&mut s, &d.scene, d.spawn, b.centre.xy());
    let since_ns = s.now_ns();
    DUMP_WAYPOINTS.with(|w| w.borrow_mut().clear());
    // The figures as the drive_to result reports them (rounded), so the ablation's draw is the
    // model's reading.
    let r = DriveResult::from(&s.drive_to(&h, &[], &mut NoControl).ok()?);
    let end = s.world().pose()?.1.xy();
    let distance_m = b.distance_xy(end);
    if distance_m > 1.25 || std::env::var_os("ABLATION_VERBOSE").is_some() {
        dump(d, &s, arm, since_ns);
    }
    Some(Outcome {
        arrived: distance_m <= 1.25,
        distance_m,
        prediction_error_m: r.prediction_error_m,
        status: format!("{:?}", r.status),
        waypoints: r.waypoints_sent,
        end,
    })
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

/// Paired tallies over a set of drives.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    n: usize,
    cmu: usize,
    null: usize,
    wins: usize,
    losses: usize,
}

impl Tally {
    fn add(&mut self, c: bool, z: bool) {
        self.n += 1;
        self.cmu += c as usize;
        self.null += z as usize;
        self.wins += (c && !z) as usize;
        self.losses += (z && !c) as usize;
    }
    fn pct(a: usize, n: usize) -> f64 {
        100.0 * a as f64 / n.max(1) as f64
    }
    fn line(&self, what: &str) -> String {
        format!(
            "{what}: {} drives; arrival within 1.25 m: cmu {:.1}%, null {:.1}% ({:+.1} points); cmu-only {}, null-only {}, sign test p = {:.4}",
            self.n,
            Self::pct(self.cmu, self.n),
            Self::pct(self.null, self.n),
            Self::pct(self.cmu, self.n) - Self::pct(self.null, self.n),
            self.wins,
            self.losses,
            sign_test_p(self.wins, self.losses)
        )
    }
}

/// `full`: the whole "Done when", including +20 points on the crossing drives.
fn ablation(stride: usize, full: bool) {
    // `RUST_LOG=embodied_nav_mcp::motion::executor=debug` prints each drive's plans and legs.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .try_init();
    let (drives, no_spawn) = draw();
    assert!(drives.len() >= 40, "the draw has {} drives", drives.len());
    let (mut all, mut crossing) = (Tally::default(), Tally::default());
    let (mut unmeasured, mut refused) = (Vec::new(), 0);
    let mut pred_err = Vec::new();
    // `ABLATION_ONLY=apartment#32,hotel_room#5`: just those drives (diagnosis; no assertions).
    let only: Option<Vec<String>> = std::env::var("ABLATION_ONLY")
        .ok()
        .map(|v| v.split(',').map(|s| s.trim().to_string()).collect());
    for d in drives.iter().step_by(stride.max(1)) {
        let o = &d.scene.objects[d.object];
        let what = format!("{} #{} {}", d.scene.name, o.id, o.label);
        if only
            .as_ref()
            .is_some_and(|l| !l.contains(&format!("{}#{}", d.scene.name, o.id)))
        {
            continue;
        }
        let Some(seen_from) = sighting(d) else {
            unmeasured.push(what);
            continue;
        };
        let (Some(c), Some(z)) = (
            run(d, seen_from, ControllerArm::Cmu),
            run(d, seen_from, ControllerArm::Null),
        ) else {
            refused += 1;
            continue;
        };
        if !c.arrived || std::env::var_os("ABLATION_VERBOSE").is_some() {
            eprintln!(
                "  {}: {what} (footprint {:.1} x {:.1} m) from ({:.2}, {:.2}), seen from ({:.2}, {:.2}), crosses {}: cmu {} {:.2} m at ({:.2}, {:.2}) after {} waypoints, prediction error {:.2} m; null {} {:.2} m",
                if c.arrived { "drive" } else { "cmu fails" },
                o.bbox().size.x,
                o.bbox().size.y,
                d.spawn.x,
                d.spawn.y,
                seen_from.x,
                seen_from.y,
                d.crosses,
                c.status,
                c.distance_m,
                c.end.x,
                c.end.y,
                c.waypoints,
                c.prediction_error_m,
                z.status,
                z.distance_m,
            );
        }
        pred_err.push(c.prediction_error_m);
        all.add(c.arrived, z.arrived);
        if d.crosses {
            crossing.add(c.arrived, z.arrived);
        }
    }
    eprintln!(
        "ablation draw: {} objects drawn ({no_spawn} of 0.3 m or more had no traversable point in range), {} run at stride {stride}: {} measured from none of their {SIGHTINGS_PER_OBJECT} sightings {unmeasured:?}, {refused} refused",
        drives.len(),
        drives.len().div_ceil(stride.max(1)),
        unmeasured.len(),
    );
    pred_err.sort_by(f64::total_cmp);
    eprintln!("ablation: {}", all.line("all"));
    eprintln!(
        "  {}; median prediction error (cmu) {:.2} m",
        crossing.line("crossing an obstacle"),
        pred_err
            .get(pred_err.len() / 2)
            .copied()
            .unwrap_or(f64::NAN)
    );
    if only.is_some() {
        return;
    }
    let n = all.n;
    assert!(n >= 5, "too few measured drives: {n}");
    assert!(all.cmu >= all.null, "{}", all.line("all"));
    if full {
        assert!(
            n >= 40,
            "the issue asks for at least 40 drives: {n} measured"
        );
    }
    if full && crossing.n >= 5 {
        assert!(
            Tally::pct(crossing.cmu, crossing.n) >= Tally::pct(crossing.null, crossing.n) + 20.0,
            "{}",
            crossing.line("crossing")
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
    let psg = s.between(&a, &b).expect("a passage").passage.to_string();
    let corridor = {
        let p = embodied_nav_mcp::geometry::passage_segment(&boxes[0], &boxes[1]);
        KeepOut::corridor(&p, s.config().geometry.corridor_half_width_m)
    };
    let avoid_list = if avoid { vec![psg] } else { Vec::new() };
    let r = s
        .drive_to(&t, &avoid_list, &mut NoControl)
        .expect("drive_to runs");
    let entered = s.platform_sim().iter().any(|p| corridor.contains(*p));
    let end = s.world().pose().expect("pose").1.xy();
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
impl SimTrajectory for Navigator {
    fn platform_sim(&self) -> Vec<Vec2> {
        // The server's own odometry history: every pose it received.
        self.world()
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
    let (_, pose) = s.world().pose().expect("pose");
    let bearing = Bearing {
        origin: Vec3::new(pose.x, pose.y, 0.985),
        azimuth_rad: 0.0,
        elevation_rad: 0.0,
    };
    let now = s.now_ns();
    let h = s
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
    let end = s.world().pose().expect("pose").1.xy();
    let step = end.distance(pose.xy());
    assert!((1.0..=1.8).contains(&step), "stepped {step:.2} m");
    assert!(
        end.x > 1.0 && end.y.abs() < 0.4,
        "along the bearing: {end:?}"
    );
    assert!(r.prediction_error_m() < 0.5, "{r:?}");
}
