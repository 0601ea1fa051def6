//! The real layouts of `../shared/reference/real-layouts/` (issue #17, point 6) as test scenes: the
//! two VLA-3D object CSVs (an HM3D house on two levels, a ScanNet office) imported directly with an
//! automatic spawn. Found through `EMBODIED_NAV_SHARED_REFERENCE` (`.ci/run` sets it when
//! `../shared/reference` exists); every test here skips with a message when it is unset. The files
//! are read, never copied into the repository.
//!
//! Per layout the tests print (`--nocapture`) what the import made (objects, dropped boxes,
//! warnings, door decisions), the traversable area reachable from the spawn, the ground-truth
//! coverage after each of three `explore` calls ([`true_coverage`], the measure of
//! tests/it/motion_tools.rs), and the graph's exactly-one rate on a tour ([`score`], the measure of
//! tests/it/perception.rs). They assert the import succeeds, the spawn is on free floor in the
//! ground floor's largest free component, most of the free ground floor is reachable, and (issue
//! #17, Done when, line 5) three `explore` calls on the HM3D house cover at least
//! [`HOUSE_MIN_COVERAGE`] of its reachable ground floor.

use std::path::{Path, PathBuf};

use embodied_nav_mcp::config::{Config, SIM_THINK_TIME_S};
use embodied_nav_mcp::geometry::Vec2;
use embodied_nav_mcp::mcp::results::ExploreResult;
use embodied_nav_mcp::nav::NoControl;
use embodied_nav_mcp::sim::detector::PaletteDetectorParams;
use embodied_nav_mcp::sim::import::{Imported, SpawnChoice, SpawnReport, apply_spawn, import_text};
use embodied_nav_mcp::sim::traversable::points_xy;

use crate::support::coverage::{motion_session, path_of, true_coverage};
use crate::support::graph_score::{perception_session, score};
use crate::support::tour::{drive, tour};

const ENV: &str = "EMBODIED_NAV_SHARED_REFERENCE";
const HOUSE: &str = "hm3d_00238_object_result.csv";
const OFFICE: &str = "scannet_scene0010_01_object_result.csv";
const LAYOUTS: [&str; 2] = [HOUSE, OFFICE];
/// The area reachable from the automatic spawn is at least this fraction of the free ground floor
/// (ours: the rest is rooms behind closed or ajar doors, under the stairs, or behind walls whose
/// scanned box hides the opening; measured 0.60 on the house, 0.71 on the office).
const MIN_REACHABLE_FRACTION: f64 = 0.35;
/// The house's first room: the figure for what three explores saw before (m^2).
const HOUSE_FIRST_ROOM_M2: f64 = 22.5;
/// More than this reachable means the spawn's area reaches well past the first room through the
/// doors the importer opened and under the upper storey's walls (ours: measured 75.2 m^2; 47.6
/// before two-storey wall boxes through a room were read as the upper storey's).
const HOUSE_MIN_REACHABLE_M2: f64 = 60.0;
/// Three `explore` calls from the automatic spawn cover at least this fraction of the house's
/// reachable ground floor (the Done-when line 5).
const HOUSE_MIN_COVERAGE: f64 = 0.6;
/// Range of the coverage measure (m), as in tests/it/motion_tools.rs.
const COVERAGE_RANGE_M: f64 = 5.0;
/// Every this-many traversable points is a coverage sample (as in tests/it/motion_tools.rs).
const COVERAGE_SAMPLE_STEP: usize = 4;
/// Tour: stops within this radius of the spawn in its line of sight, this many (as perception.rs).
const TOUR_RADIUS_M: f64 = 4.0;
const TOUR_STOPS: usize = 6;
/// A tour sees at least this many eligible objects per layout (ours: measured 13 on the house, 32
/// on the office; fewer means the tour or the detector saw almost nothing).
const TOUR_MIN_ELIGIBLE: usize = 10;
/// ... and at least this fraction of them has exactly one record (ours: measured 84.6% on the
/// house and 84.4% on the office before the fusion changes of issue #17; the fixtures' floor is 92%,
/// real layouts are more cluttered).
const TOUR_MIN_EXACTLY_ONE: f64 = 0.75;

fn layouts_dir() -> Option<PathBuf> {
    match std::env::var_os(ENV) {
        Some(d) => Some(PathBuf::from(d).join("real-layouts")),
        None => {
            eprintln!(
                "real_layouts: skipped, {ENV} is not set (.ci/run sets it to ../shared/reference)"
            );
            None
        }
    }
}

fn import_layout(dir: &Path, file: &str) -> (Imported, SpawnReport) {
    let path = dir.join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut imported = import_text(&text, None, file).unwrap_or_else(|e| panic!("{file}: {e}"));
    let report = apply_spawn(&mut imported.scene, SpawnChoice::Auto)
        .unwrap_or_else(|e| panic!("{file}: {e}"));
    (imported, report)
}

#[test]
fn real_layouts_import_with_an_automatic_spawn() {
    let Some(dir) = layouts_dir() else { return };
    for file in LAYOUTS {
        let (i, r) = import_layout(&dir, file);
        let warned_lines: std::collections::BTreeSet<usize> =
            i.warnings.iter().map(|w| w.line).collect();
        eprintln!(
            "{file}: {} objects, {} structures, {} dropped, {} warnings on {} lines",
            i.scene.objects.len(),
            i.scene.structures.len(),
            i.dropped,
            i.warnings.len(),
            warned_lines.len()
        );
        eprintln!("  {}", i.scene.description.as_deref().unwrap_or(""));
        eprintln!("  {}", r.sentence());
        assert!(r.chosen_automatically);
        assert!(
            r.spawn_on_free_floor && r.in_largest_component,
            "{file}: {r:?}"
        );
        assert!(
            r.reachable_area_m2 >= MIN_REACHABLE_FRACTION * r.ground_free_area_m2,
            "{file}: {:.1} of {:.1} m^2 reachable",
            r.reachable_area_m2,
            r.ground_free_area_m2
        );
        if file == HOUSE {
            assert!(
                r.reachable_area_m2 > HOUSE_MIN_REACHABLE_M2,
                "{file}: {:.1} m^2 reachable, one room: {}",
                r.reachable_area_m2,
                i.scene.description.as_deref().unwrap_or("")
            );
        }
    }
}

#[test]
fn three_explores_from_the_automatic_spawn_cover_the_house() {
    let Some(dir) = layouts_dir() else { return };
    let mut house = None;
    for file in LAYOUTS {
        let (i, r) = import_layout(&dir, file);
        let scene = i.scene;
        let mut config = Config::default();
        config.budget.think_time_s = Some(SIM_THINK_TIME_S);
        let (mut nav, sim) = motion_session(scene.clone(), config);
        let area: Vec<Vec2> = points_xy(sim.lock().expect("sim").world().traversable())
            .into_iter()
            .step_by(COVERAGE_SAMPLE_STEP)
            .collect();
        let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
        let mut covered = true_coverage(&scene, &area, &[spawn], COVERAGE_RANGE_M);
        eprintln!(
            "{file}: {:.1} m^2 reachable from the spawn; ground-truth coverage at the spawn {covered:.3}",
            r.reachable_area_m2
        );
        for call in 1..=3 {
            nav.charge_think_time();
            let res = match nav.explore(&[], &mut NoControl) {
                Ok(res) => ExploreResult::from(&res),
                Err(e) => {
                    eprintln!("  explore {call}: refused: {e}");
                    break;
                }
            };
            let path = path_of(
                sim.lock().expect("sim").world().trajectory(),
                u64::MAX,
                0.25,
            );
            covered = true_coverage(&scene, &area, &path, COVERAGE_RANGE_M);
            eprintln!(
                "  explore {call}: {:?}, {} steps, ground-truth coverage {covered:.3} ({} poses), server's estimate {:.3} of {:.1} m^2",
                res.stopped,
                res.steps,
                path.len(),
                res.coverage.fraction,
                res.coverage.traversable_m2
            );
        }
        if file == HOUSE {
            house = Some((covered, r.reachable_area_m2));
        }
    }
    let (covered, reachable) = house.unwrap_or((0.0, 0.0));
    assert!(
        covered >= HOUSE_MIN_COVERAGE,
        "{HOUSE}: three explores cover {covered:.3} of the reachable ground floor (at least {HOUSE_MIN_COVERAGE})"
    );
    // Leaving the first room: more seen than the first room holds.
    assert!(
        covered * reachable > HOUSE_FIRST_ROOM_M2,
        "{HOUSE}: {:.1} m^2 seen, no more than the first room ({HOUSE_FIRST_ROOM_M2} m^2)",
        covered * reachable
    );
}

#[test]
fn the_graph_on_a_tour_of_each_layout() {
    let Some(dir) = layouts_dir() else { return };
    for file in LAYOUTS {
        let (i, _) = import_layout(&dir, file);
        let scene = i.scene;
        let (mut s, seen) = perception_session(
            &scene,
            Config::default(),
            PaletteDetectorParams::default(),
            7,
        );
        let stops = tour(&scene, TOUR_RADIUS_M, TOUR_STOPS);
        drive(&mut s, &stops);
        let seen = seen.lock().unwrap_or_else(|p| p.into_inner());
        let sc = score(&s, &scene, &seen);
        eprintln!(
            "{file}: tour of {} stops: eligible {}, exactly one {} ({:.1}%), merged {}, records {}, duplicates {} ({:.1}%), outside vocabulary {}, unassigned records {}",
            stops.len(),
            sc.eligible,
            sc.exactly_one,
            100.0 * sc.exactly_one_rate(),
            sc.merged,
            sc.records,
            sc.duplicates,
            100.0 * sc.duplicate_rate(),
            sc.outside_vocab,
            sc.unassigned_records
        );
        assert!(
            sc.eligible >= TOUR_MIN_ELIGIBLE,
            "{file}: the tour saw {} eligible objects",
            sc.eligible
        );
        assert!(
            sc.exactly_one_rate() >= TOUR_MIN_EXACTLY_ONE,
            "{file}: exactly one record for {:.1}% (at least {:.0}%)",
            100.0 * sc.exactly_one_rate(),
            100.0 * TOUR_MIN_EXACTLY_ONE
        );
    }
}
