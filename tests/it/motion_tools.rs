//! Issue #6 motion tools on the simulator, in process: `explore` covers the apartment from a spawn
//! that sees little within the navigation cutoff (judged against the scene's ground truth: a scene
//! ray cast at sensor height) and finds an object of a named class that the spawn cannot see; the
//! question's clock refuses motion after the cutoff.

use std::sync::{Arc, Mutex};

use embodied_nav_mcp::config::{Config, SIM_THINK_TIME_S};
use embodied_nav_mcp::contract::{Marker, Platform, PlatformError, Pose2D, SensorFrame};
use embodied_nav_mcp::geometry::{Vec2, Vec3};
use embodied_nav_mcp::mcp::results::{ExploreResult, ExploreStop};
use embodied_nav_mcp::motion::model::NullModel;
use embodied_nav_mcp::nav::{Navigator, NoControl};
use embodied_nav_mcp::sim::platform::SimPlatform;
use embodied_nav_mcp::sim::raycast::{AngularRaster, RayOrigin, cast};
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::traversable::points_xy;
use embodied_nav_mcp::sim::world::{SimWorld, TrajectorySample, WorldParams};

use crate::support::tour::sight_line;

/// The simulator behind a shared handle, so the test can read the ground truth after the session
/// has driven it.
struct Shared(Arc<Mutex<SimPlatform>>);

impl Platform for Shared {
    fn now_ns(&self) -> u64 {
        self.0.lock().map(|p| p.now_ns()).unwrap_or(0)
    }
    fn drain_frames(&mut self) -> Vec<SensorFrame> {
        self.0
            .lock()
            .map(|mut p| p.drain_frames())
            .unwrap_or_default()
    }
    fn capture_image(&mut self) -> Option<SensorFrame> {
        self.0.lock().ok()?.capture_image()
    }
    fn advance(&mut self, duration_ns: u64) {
        if let Ok(mut p) = self.0.lock() {
            p.advance(duration_ns);
        }
    }
    fn send_waypoint(&mut self, w: Pose2D) -> Result<(), PlatformError> {
        self.0.lock().expect("sim").send_waypoint(w)
    }
    fn send_marker(&mut self, m: Marker) -> Result<(), PlatformError> {
        self.0.lock().expect("sim").send_marker(m)
    }
    fn send_count(&mut self, c: i32) -> Result<(), PlatformError> {
        self.0.lock().expect("sim").send_count(c)
    }
}

fn scene(name: &str) -> Scene {
    if name == "two_level.json"
        && let Ok(p) = std::env::var("TMP_TWO_LEVEL")
    {
        return load_scene(std::path::Path::new(&p)).expect("tmp scene");
    }
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/scenes")
        .join(name);
    load_scene(&p).expect("fixture scene")
}

fn session(scene: Scene, config: Config) -> (Navigator, Arc<Mutex<SimPlatform>>) {
    let world = SimWorld::new(scene, WorldParams::default());
    let sim = Arc::new(Mutex::new(SimPlatform::new(world)));
    let s = Navigator::new(
        config,
        Box::new(Shared(sim.clone())),
        Box::new(NullModel),
        None,
    );
    (s, sim)
}

/// Ground-truth coverage: the fraction of `area` within `range_m` of, and in unoccluded line of
/// sight at sensor height from, some pose of `path` (a horizontal ring of scene rays per pose).
fn true_coverage(scene: &Scene, area: &[Vec2], path: &[Vec2], range_m: f64) -> f64 {
    let columns = 1440;
    let raster = AngularRaster::new(
        0.0,
        std::f64::consts::TAU / columns as f64,
        columns,
        vec![0.0],
    )
    .expect("ring raster");
    let mut seen = vec![false; area.len()];
    for p in path {
        let hits = cast(
            scene,
            &raster,
            &RayOrigin {
                position: Vec3::new(p.x, p.y, 0.75),
                yaw_rad: 0.0,
            },
        );
        for (i, q) in area.iter().enumerate() {
            if seen[i] {
                continue;
            }
            let d = q.distance(*p);
            if d > range_m {
                continue;
            }
            let az = (*q - *p).angle().rem_euclid(std::f64::consts::TAU);
            let col = ((az / std::f64::consts::TAU * columns as f64).round() as usize) % columns;
            if d <= hits[col].range_m + 0.05 {
                seen[i] = true;
            }
        }
    }
    seen.iter().filter(|s| **s).count() as f64 / area.len().max(1) as f64
}

/// Poses of the path at least `step_m` apart, up to `until_ns`.
fn path_of(traj: &[TrajectorySample], until_ns: u64, step_m: f64) -> Vec<Vec2> {
    let mut out: Vec<Vec2> = Vec::new();
    for s in traj.iter().filter(|s| s.stamp_ns <= until_ns) {
        let p = s.pose.xy();
        if out.last().is_none_or(|l| l.distance(p) >= step_m) {
            out.push(p);
        }
    }
    out
}

#[test]
fn explore_covers_the_apartment_within_the_navigation_cutoff() {
    let scene = scene("apartment.json");
    let mut config = Config::default();
    config.budget.think_time_s = Some(SIM_THINK_TIME_S);
    let cutoff_ns = (config.budget.navigation_cutoff_s * 1e9) as u64;
    let (mut s, sim) = session(scene.clone(), config);
    let area: Vec<Vec2> = {
        let p = sim.lock().expect("sim");
        points_xy(p.world().traversable())
            .into_iter()
            .step_by(4)
            .collect()
    };
    let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
    let at_spawn = true_coverage(&scene, &area, &[spawn], 5.0);
    let mut calls = 0;
    let mut stops = Vec::new();
    loop {
        s.charge_think_time();
        if s.check_navigation_cutoff().is_err() {
            break;
        }
        // Read as the explore result reports it (rounded), as a client would.
        let r = ExploreResult::from(&s.explore(&[], &mut NoControl).expect("explore"));
        calls += 1;
        stops.push(r.stopped);
        let truth = {
            let p = sim.lock().expect("sim");
            true_coverage(
                &scene,
                &area,
                &path_of(p.world().trajectory(), u64::MAX, 0.25),
                5.0,
            )
        };
        eprintln!(
            "explore {calls}: {:?}, {} steps, seen {:.1} of {:.1} m2 ({:.3}), ground truth {truth:.3}, at ({:.1}, {:.1}), {:.0} s left",
            r.stopped,
            r.steps,
            r.coverage.seen_m2,
            r.coverage.traversable_m2,
            r.coverage.fraction,
            r.pose.x,
            r.pose.y,
            r.navigation_left_s
        );
        // A plateau is where a client stops exploring and answers.
        if matches!(
            r.stopped,
            ExploreStop::NavigationCutoff | ExploreStop::CoveragePlateau
        ) || calls > 30
        {
            break;
        }
    }
    let p = sim.lock().expect("sim");
    let path = path_of(p.world().trajectory(), cutoff_ns, 0.25);
    let covered = true_coverage(&scene, &area, &path, 5.0);
    eprintln!(
        "apartment: ground-truth coverage {at_spawn:.3} from the spawn, {covered:.3} over the path \
         ({} poses, {calls} explore calls, server's own estimate {:.3})",
        path.len(),
        s.coverage_fraction()
    );
    assert!(at_spawn < 0.5, "the spawn already sees {at_spawn}");
    assert!(covered >= 0.8, "covered {covered}: stops {stops:?}");
}

/// Issue #6, the explore criterion's second half: from the apartment's spawn, a class none of
/// whose objects the spawn can see (the test decides with a scene ray cast to each object's centre
/// and footprint corners) is named with `expand_vocab`; `explore` ends `found` with a record of that
/// class, on one of those objects, among the handles it newly saw.
#[test]
fn explore_finds_an_object_not_visible_from_spawn() {
    use embodied_nav_mcp::eval::wiring::SimSession;
    use embodied_nav_mcp::world::graph::normalise_label;

    let scene = scene("apartment.json");
    let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
    let visible = |o: &embodied_nav_mcp::sim::scene::SceneObject| {
        let b = o.bbox();
        let z = b.centre.z.min(0.75);
        let corners = [
            (-0.4, -0.4),
            (-0.4, 0.4),
            (0.4, -0.4),
            (0.4, 0.4),
            (0.0, 0.0),
        ];
        corners.iter().any(|&(u, v)| {
            let q = b.centre.xy() + Vec2::new(u * b.size.x, v * b.size.y).rotated(b.yaw_rad);
            sight_line(&scene, spawn, Vec3::new(q.x, q.y, z))
        })
    };
    // Classes of furniture large enough for the detector's default floor from a room away.
    let mut classes: std::collections::BTreeMap<
        String,
        Vec<&embodied_nav_mcp::sim::scene::SceneObject>,
    > = std::collections::BTreeMap::new();
    for o in scene
        .objects
        .iter()
        .filter(|o| o.is_obstacle() && o.size[0].max(o.size[1]) >= 0.5 && o.size[2] >= 0.5)
    {
        classes
            .entry(normalise_label(&o.label))
            .or_default()
            .push(o);
    }
    let hidden: Vec<(f64, String)> = classes
        .iter()
        .filter(|(_, objs)| objs.iter().all(|o| !visible(o)))
        .map(|(c, objs)| {
            let d = objs
                .iter()
                .map(|o| o.bbox().centre.xy().distance(spawn))
                .fold(f64::INFINITY, f64::min);
            (d, c.clone())
        })
        .collect();
    let (_, class) = hidden
        .iter()
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .cloned()
        .expect("a class the spawn cannot see");
    let objects = &classes[&class];
    let mut config = Config::from_env();
    config.budget.think_time_s = Some(SIM_THINK_TIME_S);
    let mut s = SimSession::new(5)
        .build(scene.clone(), config, Box::new(NullModel))
        .expect("session");
    let known_at_start: Vec<String> = s
        .world()
        .graph
        .records()
        .filter(|r| normalise_label(&r.label) == class)
        .map(|r| r.handle.to_string())
        .collect();
    assert!(
        known_at_start.is_empty(),
        "{class} seen from the spawn: {known_at_start:?}"
    );
    s.expand_vocab(&class).expect("expand_vocab");
    let mut found = None;
    for call in 0..6 {
        s.charge_think_time();
        // Read as the explore result reports it (rounded), as a client would.
        let r = ExploreResult::from(&s.explore(&[], &mut NoControl).expect("explore"));
        eprintln!(
            "explore {call} for {class}: {:?}, {} new ({:?}), {:.0} s",
            r.stopped,
            r.new.len(),
            r.new
                .iter()
                .filter(|n| n.matches_question)
                .map(|n| &n.label)
                .collect::<Vec<_>>(),
            r.elapsed_s
        );
        if r.stopped != ExploreStop::StepBudget {
            found = Some(r);
            break;
        }
    }
    let r = found.expect("explore ended");
    assert_eq!(r.stopped, ExploreStop::Found, "{class}: {}", r.note);
    let hit = r.new.iter().filter(|n| n.matches_question).find(|n| {
        s.world()
            .graph
            .resolve(&n.handle)
            .ok()
            .and_then(|rec| rec.bbox)
            .is_some_and(|b| {
                objects
                    .iter()
                    .any(|o| o.bbox().centre.xy().distance(b.centre.xy()) < 1.0)
            })
    });
    assert!(
        hit.is_some(),
        "{class}: no new record on a hidden {class}: {:?}",
        r.new
    );
}

#[test]
fn motion_refuses_after_the_navigation_cutoff_and_think_time_is_charged() {
    let mut config = Config::default();
    config.budget.think_time_s = Some(4.0);
    config.budget.navigation_cutoff_s = 6.0;
    config.budget.question_s = 10.0;
    let (mut s, _sim) = session(scene("flat.json"), config);
    let t0 = s.now_ns();
    s.charge_think_time();
    assert!(s.now_ns() - t0 >= 4_000_000_000);
    assert!(s.check_navigation_cutoff().is_ok());
    s.charge_think_time();
    let e = s.explore(&[], &mut NoControl).expect_err("past the cutoff");
    assert_eq!(e.code(), "navigation_cutoff");
    assert!(e.hint().contains("publish"), "{}", e.hint());
    assert!(s.check_question_budget().is_ok());
    s.charge_think_time();
    assert_eq!(
        s.check_question_budget().map_err(|r| r.code()),
        Err("question_budget_spent")
    );
}

/// `orbit` over objects first seen from one side only: the median box IoU against the ground truth
/// rises to at least 0.5 (issue #6). On the perception process: a session `with_perception` (the
/// palette detector with its seeded imperfections, the 2 Hz loop in `sync()`), so every view the
/// orbit passes through folds into the record. The draw: free-standing obstacles of the default
/// vocabulary (no other object within 0.5 m of the footprint), at least 0.3 m across, in
/// living_room and office; the robot spawns 1.8 m off one side facing the object and stands for
/// 1.5 s, so the record starts from one view.
/// Run: `cargo test --test it motion_tools::orbit -- --nocapture`.
#[test]
fn orbit_refines_boxes_seen_from_one_side() {
    use embodied_nav_mcp::geometry::iou_3d;
    use embodied_nav_mcp::perception::builder::Perception;
    use embodied_nav_mcp::perception::matcher::choose_matcher;
    use embodied_nav_mcp::perception::vocab::prior_classes;
    use embodied_nav_mcp::sim::detector::{PaletteDetector, PaletteDetectorParams};
    use embodied_nav_mcp::sim::scene::footprints_overlap;

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let mut config = Config::default();
    config.output.attach_images = false;
    let matcher = choose_matcher(&Config::from_env().matcher_settings());
    let prior = prior_classes();
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    for name in ["living_room.json", "office.json"] {
        let scene = scene(name);
        let area = {
            let w = SimWorld::new(scene.clone(), WorldParams::default());
            points_xy(w.traversable())
        };
        let near_traversable = |p: Vec2| area.iter().any(|q| q.distance(p) < 0.1);
        let mut objects: Vec<_> = scene
            .objects
            .iter()
            .filter(|o| o.is_obstacle() && o.size[0].min(o.size[1]) >= 0.3)
            .filter(|o| matcher.best_match(&o.label, &prior).is_some())
            .filter(|o| {
                let grown = o.bbox().grown_xy(0.5);
                scene
                    .objects
                    .iter()
                    .filter(|q| q.id != o.id && q.is_obstacle())
                    .all(|q| !footprints_overlap(&grown, &q.bbox()))
            })
            .collect();
        objects.sort_by_key(|o| o.id);
        for o in objects {
            if pairs.len() >= 6 {
                break;
            }
            let b = o.bbox();
            let c = b.centre.xy();
            let half = b.size.x.max(b.size.y) / 2.0;
            let Some(spawn) = (0..8)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::FRAC_PI_4;
                    c + Vec2::new(a.cos(), a.sin()) * (half + 1.8)
                })
                .find(|p| near_traversable(*p))
            else {
                continue;
            };
            let mut sc = scene.clone();
            sc.spawn.x = spawn.x;
            sc.spawn.y = spawn.y;
            sc.spawn.yaw_rad = (c - spawn).angle();
            let detector = PaletteDetector::new(
                &sc,
                matcher.clone(),
                PaletteDetectorParams::default(),
                o.id as u64,
            );
            let perception = Perception::new(Box::new(detector), config.perception_params())
                .expect("perception starts");
            let (s, _sim) = session(sc, config.clone());
            let mut s = s.with_perception(Some(perception), matcher.clone());
            for _ in 0..15 {
                s.platform_mut().advance(100_000_000);
                s.sync();
            }
            let Some((handle, before)) = s
                .world()
                .graph
                .records()
                .filter(|r| s.world().graph.labels_agree(&r.label, &o.label))
                .filter_map(|r| {
                    let bb = r.bbox?;
                    let d = bb.centre.xy().distance(c);
                    (d < half.max(0.5)).then_some((d, r.handle, bb))
                })
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|t| (t.1, t.2))
            else {
                eprintln!("{} {}: no record from the spawn", o.id, o.label);
                continue;
            };
            let r = runtime
                .block_on(s.orbit(&handle.to_string(), None, &mut NoControl))
                .expect("orbit");
            let after = s
                .world()
                .graph
                .get(handle)
                .and_then(|r| r.bbox)
                .expect("measured");
            let (i0, i1) = (iou_3d(&before, &b), iou_3d(&after, &b));
            eprintln!(
                "{name} {} {}: IoU {i0:.3} -> {i1:.3}, {} views added; {}",
                o.id,
                o.label,
                r.views_added,
                r.viewpoints
                    .iter()
                    .map(|v| v.outcome.as_str())
                    .collect::<Vec<_>>()
                    .join(",")
            );
            pairs.push((i0, i1));
        }
    }
    assert!(pairs.len() >= 5, "only {} objects measured", pairs.len());
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let m0 = median(pairs.iter().map(|p| p.0).collect());
    let m1 = median(pairs.iter().map(|p| p.1).collect());
    eprintln!(
        "orbit over {} objects: median IoU {m0:.3} before, {m1:.3} after",
        pairs.len()
    );
    assert!(m1 >= 0.5 && m1 > m0, "median IoU {m0} -> {m1}");
}

/// Ground-truth coverage of the reachable ground floor (the simulator's own traversable area,
/// what its robot drives on) after each of `calls` explore calls from the spawn, with the stop
/// reasons.
fn coverage_per_call(scene: &Scene, calls: usize) -> (Vec<f64>, Vec<ExploreStop>) {
    let mut config = Config::default();
    config.budget.think_time_s = Some(SIM_THINK_TIME_S);
    let (mut s, sim) = session(scene.clone(), config);
    let area: Vec<Vec2> = {
        let p = sim.lock().expect("sim");
        points_xy(p.world().traversable())
            .into_iter()
            .step_by(4)
            .collect()
    };
    let (mut covered, mut stops) = (Vec::new(), Vec::new());
    for _ in 0..calls {
        s.charge_think_time();
        let r = ExploreResult::from(&s.explore(&[], &mut NoControl).expect("explore"));
        stops.push(r.stopped);
        let p = sim.lock().expect("sim");
        let path = path_of(p.world().trajectory(), u64::MAX, 0.25);
        covered.push(true_coverage(scene, &area, &path, 5.0));
    }
    (covered, stops)
}

/// Issue #17's figure on the old fixtures: ground-truth coverage after explore 1, 2 and 3 from
/// the spawn (the apartment's is in the test above). Before the fix the hotel room stopped at
/// 0.65: its bathroom's doorway was a one-cell frontier, dropped as noise.
#[test]
fn explore_coverage_per_call_on_the_room_fixtures() {
    let mut low = Vec::new();
    for name in [
        "flat",
        "hotel_room",
        "living_room",
        "living_room_2",
        "office",
        "studio",
    ] {
        let (covered, stops) = coverage_per_call(&scene(&format!("{name}.json")), 3);
        eprintln!("{name}: ground-truth coverage per explore call {covered:.3?}, stops {stops:?}");
        if covered.last().is_none_or(|c| *c < 0.9) {
            low.push((name, covered));
        }
    }
    assert!(low.is_empty(), "under 0.9 after three explores: {low:?}");
}

/// Issue #17 point 3: on the two-level fixture, from the spawn, three explore calls reach
/// ground-truth coverage of at least 0.85 of the reachable ground floor (the east zone lies
/// beyond the one opening, under the staircase's high end).
#[test]
fn explore_covers_the_two_level_ground_floor() {
    let (covered, stops) = coverage_per_call(&scene("two_level.json"), 3);
    eprintln!("two_level: ground-truth coverage per explore call {covered:.3?}, stops {stops:?}");
    assert!(
        covered.last().is_some_and(|c| *c >= 0.85),
        "covered {covered:?}: stops {stops:?}"
    );
}

/// TEMP diagnosis: three explores on the scene at $EXPLORE_SCENE, candidates and a PNG per call.
#[test]
fn zz_explore_diagnosis() {
    let Ok(path) = std::env::var("EXPLORE_SCENE") else {
        return;
    };
    let out = std::env::var("EXPLORE_OUT").unwrap_or_else(|_| "/tmp/explore".into());
    let scene = load_scene(std::path::Path::new(&path)).expect("scene");
    let mut config = Config::default();
    config.budget.think_time_s = Some(SIM_THINK_TIME_S);
    let world = SimWorld::new(scene.clone(), WorldParams::default());
    let sim = Arc::new(Mutex::new(SimPlatform::new(world)));
    let _ = std::fs::create_dir_all(&out);
    let trace = embodied_nav_mcp::nav::trace::Trace::create(std::path::Path::new(&format!(
        "{out}/trace.jsonl"
    )))
    .expect("trace");
    let mut s = Navigator::new(
        config,
        Box::new(Shared(sim.clone())),
        Box::new(NullModel),
        Some(trace),
    );
    let area: Vec<Vec2> = {
        let p = sim.lock().expect("sim");
        points_xy(p.world().traversable())
            .into_iter()
            .step_by(4)
            .collect()
    };
    eprintln!("area {:.1} m2 (sim)", area.len() as f64 * 0.05 * 0.05 * 4.0);
    for call in 1..=3 {
        s.charge_think_time();
        let r = ExploreResult::from(&s.explore(&[], &mut NoControl).expect("explore"));
        let p = sim.lock().expect("sim");
        let path = path_of(p.world().trajectory(), u64::MAX, 0.25);
        let covered = true_coverage(&scene, &area, &path, 5.0);
        eprintln!(
            "explore {call}: {:?} {} steps, server {:.1}/{:.1} ({:.3}) truth {covered:.3} at ({:.1},{:.1})",
            r.stopped,
            r.steps,
            r.coverage.seen_m2,
            r.coverage.traversable_m2,
            r.coverage.fraction,
            r.pose.x,
            r.pose.y
        );
        let pose = Vec2::new(r.pose.x, r.pose.y);
        let seen = s.seen_area();
        if let Some(m) = seen.map() {
            eprintln!(
                "  unseen reachable {:.2} m2",
                m.unseen_reachable_m2(pose, &[])
            );
            for c in m.candidates(pose, &[], &[]) {
                eprintln!(
                    "  cand {:?} cells {} centroid ({:.2},{:.2}) goal {:?} cost {:.1} gain {:.2}",
                    c.verdict,
                    c.cells,
                    c.centroid.x,
                    c.centroid.y,
                    c.goal(),
                    c.cost_m,
                    c.gain_m2
                );
            }
            let (mut lo, mut hi) = (Vec2::new(1e9, 1e9), Vec2::new(-1e9, -1e9));
            let cells: Vec<_> = m.cells().collect();
            for (q, ..) in &cells {
                lo = Vec2::new(lo.x.min(q.x), lo.y.min(q.y));
                hi = Vec2::new(hi.x.max(q.x), hi.y.max(q.y));
            }
            let k = 40.0;
            let (w, h) = (
                ((hi.x - lo.x) * k) as u32 + 8,
                ((hi.y - lo.y) * k) as u32 + 8,
            );
            let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
            let mut put = |q: Vec2, c: [u8; 3], r: i32| {
                let (x, y) = (
                    ((q.x - lo.x) * k) as i32 + 4,
                    (h as i32 - 4) - ((q.y - lo.y) * k) as i32,
                );
                for dx in -r..=r {
                    for dy in -r..=r {
                        let (a, b) = (x + dx, y + dy);
                        if a >= 0 && b >= 0 && (a as u32) < w && (b as u32) < h {
                            img.put_pixel(a as u32, b as u32, image::Rgb(c));
                        }
                    }
                }
            };
            for (q, t, sn, o) in &cells {
                let c = if *o {
                    [0, 0, 0]
                } else if *sn {
                    [120, 200, 120]
                } else if *t {
                    [230, 180, 180]
                } else {
                    [255, 255, 255]
                };
                put(*q, c, 4);
            }
            for q in &path {
                put(*q, [0, 0, 255], 0);
            }
            for c in m.candidates(pose, &[], &[]) {
                put(c.centroid, [255, 0, 255], 2);
            }
            put(pose, [255, 140, 0], 3);
            let _ = std::fs::create_dir_all(&out);
            img.save(format!("{out}/grid_{call}.png")).expect("png");
        }
    }
}
