//! Issue #6 motion tools on the simulator, in process: `explore` covers the apartment from a spawn
//! that sees little within the navigation cutoff (judged against the scene's ground truth: a scene
//! ray cast at sensor height) and finds an object of a named class that the spawn cannot see; the
//! question's clock refuses motion after the cutoff. Issue #17: three explores from the spawn of
//! every fixture scene, ground-truth coverage after each call printed as a table
//! (`cargo test --test it motion_tools::explore_coverage_per_call -- --nocapture`), and the
//! two-level fixture's ground floor covered. The measure is tests/it/support/coverage.rs's.

use embodied_nav_mcp::config::{Config, SIM_THINK_TIME_S};
use embodied_nav_mcp::geometry::{Vec2, Vec3};
use embodied_nav_mcp::mcp::results::{ExploreResult, ExploreStop};
use embodied_nav_mcp::motion::model::NullModel;
use embodied_nav_mcp::nav::NoControl;
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::traversable::points_xy;
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};

use crate::support::coverage::{motion_session as session, path_of, true_coverage};
use crate::support::tour::sight_line;

fn fixtures_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes")
}

fn scene(name: &str) -> Scene {
    load_scene(&fixtures_dir().join(name)).expect("fixture scene")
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

/// Ground-truth coverage is sampled on every this-many points of the simulator's area.
const COVERAGE_SAMPLE_STEP: usize = 4;
/// Range of the coverage measure (m): issue #6's criterion.
const COVERAGE_RANGE_M: f64 = 5.0;
/// Poses of the driven path this far apart are coverage viewpoints (m): one coverage cell.
const PATH_STEP_M: f64 = 0.25;

/// One scene's explore calls from the spawn: ground-truth coverage of the simulator's own
/// traversable area (the ground floor its robot drives, 4-connected to the spawn) after each call,
/// each call's stop reason, and the unseen area the server's own map still holds within reach
/// when the last call ends (m^2).
#[derive(Debug)]
struct ExploreRow {
    scene: String,
    covered: Vec<f64>,
    stops: Vec<ExploreStop>,
    unseen_within_reach_m2: f64,
}

impl ExploreRow {
    fn last(&self) -> f64 {
        self.covered.last().copied().unwrap_or(0.0)
    }
}

/// `calls` explore calls from the spawn of `scene`, think time charged before each.
fn explore_row(name: &str, scene: &Scene, calls: usize) -> ExploreRow {
    let mut config = Config::default();
    config.budget.think_time_s = Some(SIM_THINK_TIME_S);
    let (mut s, sim) = session(scene.clone(), config);
    let area: Vec<Vec2> = {
        let p = sim.lock().expect("sim");
        points_xy(p.world().traversable())
            .into_iter()
            .step_by(COVERAGE_SAMPLE_STEP)
            .collect()
    };
    let (mut covered, mut stops) = (Vec::new(), Vec::new());
    let mut pose = Vec2::new(scene.spawn.x, scene.spawn.y);
    for _ in 0..calls {
        s.charge_think_time();
        let r = ExploreResult::from(&s.explore(&[], &mut NoControl).expect("explore"));
        stops.push(r.stopped);
        pose = Vec2::new(r.pose.x, r.pose.y);
        let p = sim.lock().expect("sim");
        let path = path_of(p.world().trajectory(), u64::MAX, PATH_STEP_M);
        covered.push(true_coverage(scene, &area, &path, COVERAGE_RANGE_M));
    }
    let unseen_within_reach_m2 = s
        .seen_area()
        .map()
        .map_or(0.0, |m| m.unseen_reachable_m2(pose, &[]));
    ExploreRow {
        scene: name.to_string(),
        covered,
        stops,
        unseen_within_reach_m2,
    }
}

/// The rows as a table (scene, coverage after each call, stop reasons).
fn table(rows: &[ExploreRow]) -> String {
    let calls = rows.iter().map(|r| r.covered.len()).max().unwrap_or(0);
    let mut out = format!("{:<14}", "scene");
    for c in 1..=calls {
        out.push_str(&format!(" call {c:<2}"));
    }
    out.push_str("  unseen in reach  stops\n");
    for r in rows {
        out.push_str(&format!("{:<14}", r.scene));
        for c in &r.covered {
            out.push_str(&format!(" {c:>7.3}"));
        }
        out.push_str(&format!(
            "  {:>12.1} m2  {:?}\n",
            r.unseen_within_reach_m2, r.stops
        ));
    }
    out
}

/// Every fixture scene (fixtures/scenes/*.json), sorted by name.
fn fixture_scenes() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(fixtures_dir())
        .expect("fixtures/scenes")
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let n = e.file_name().into_string().ok()?;
            n.strip_suffix(".json").map(str::to_string)
        })
        .collect();
    names.sort();
    names
}

/// Three explore calls from the spawn reach at least this ground-truth coverage on every fixture
/// (ours: the room fixtures' floor before issue #17 added the apartment and two_level to the
/// table; measured at least 0.986 on each after call 3, the hotel room 0.648 before).
const EVERY_FIXTURE_MIN_COVERAGE: f64 = 0.9;

/// Issue #17's figure on every fixture scene: ground-truth coverage after explore 1, 2 and 3 from
/// the spawn, printed as a table (`--nocapture`). Before the fix the hotel room stopped at 0.65:
/// its bathroom's doorway was a one-cell frontier, dropped as noise; the apartment stopped at 0.88,
/// three frontiers given up after legs through its bathroom door cut past the jamb.
#[test]
fn explore_coverage_per_call_on_the_room_fixtures() {
    let rows: Vec<ExploreRow> = fixture_scenes()
        .iter()
        .map(|name| explore_row(name, &scene(&format!("{name}.json")), 3))
        .collect();
    eprintln!("ground-truth coverage per explore call\n{}", table(&rows));
    assert!(rows.len() >= 8, "fixtures: {rows:?}");
    let low: Vec<&ExploreRow> = rows
        .iter()
        .filter(|r| r.last() < EVERY_FIXTURE_MIN_COVERAGE)
        .collect();
    assert!(
        low.is_empty(),
        "under {EVERY_FIXTURE_MIN_COVERAGE} after three explores: {low:?}"
    );
}

/// Issue #17 point 3: on the two-level fixture, from the spawn, three explore calls reach
/// ground-truth coverage of at least 0.85 of the reachable ground floor (the east zone lies
/// beyond the openings beside and under the staircase's high end).
#[test]
fn explore_covers_the_two_level_ground_floor() {
    let row = explore_row("two_level", &scene("two_level.json"), 3);
    eprintln!("{}", table(std::slice::from_ref(&row)));
    assert!(row.last() >= 0.85, "{row:?}");
}
