//! Issue #3: the simulated robot's controller (waypoint converter, local planner, path follower)
//! driving the simulated world: lidar, terrain analysis and the 200 Hz unicycle of `SimWorld`.
//! Each test is named for the behaviour it checks (cmu-platform.md section 2); every drive also
//! asserts that the robot's centre never enters an obstacle box (`SimWorld::robot_inside_obstacle`).
//!
//! Scenes: the fixture flat (`fixtures/scenes/flat.json`) and rooms built here in code (walls,
//! gaps). Where a test needs traversable points on both sides of a barrier, as the challenge's
//! `traversable_area.ply` can have (issue #15 of the challenge), the scene carries its own area,
//! the floor minus 0.34 m around every obstacle without the connectivity filter.

use std::path::PathBuf;

use embodied_nav_mcp::contract::Pose2D;
use embodied_nav_mcp::geometry::Vec2;
use embodied_nav_mcp::sim::controller::DriveDirection;
use embodied_nav_mcp::sim::drive::{
    DriveOptions, DriveReport, DriveWorld, Outcome, drive_waypoints,
};
use embodied_nav_mcp::sim::lidar::LidarParams;
use embodied_nav_mcp::sim::scene::{Scene, Spawn, Structure, StructureKind};
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/scenes")
        .join(name)
}

fn flat() -> Scene {
    load_scene(&fixture("flat.json")).expect("fixture flat.json loads")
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

/// A walled room over [x0, x1] x [y0, y1] with a floor, plus `inner` walls.
fn room(name: &str, (x0, x1, y0, y1): (f64, f64, f64, f64), inner: Vec<Structure>) -> Scene {
    let (cx, cy, lx, ly) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0, x1 - x0, y1 - y0);
    let mut floor = structure(StructureKind::Floor, cx, cy, lx, ly, 0.1);
    floor.centre[2] = -0.05;
    let mut structures = vec![
        floor,
        structure(StructureKind::Wall, cx, y0 - 0.075, lx + 0.3, 0.15, 2.7),
        structure(StructureKind::Wall, cx, y1 + 0.075, lx + 0.3, 0.15, 2.7),
        structure(StructureKind::Wall, x0 - 0.075, cy, 0.15, ly, 2.7),
        structure(StructureKind::Wall, x1 + 0.075, cy, 0.15, ly, 2.7),
    ];
    structures.extend(inner);
    Scene {
        name: name.into(),
        description: None,
        spawn: Spawn::default(),
        objects: vec![],
        structures,
        traversable: None,
    }
}

/// Give `scene` its own traversable area: floor lattice points 0.34 m clear of every obstacle,
/// on both sides of any barrier (no connectivity filter).
fn with_unfiltered_area(mut scene: Scene, (x0, x1, y0, y1): (f64, f64, f64, f64)) -> Scene {
    let boxes = scene.obstacle_boxes();
    let mut pts = Vec::new();
    let (nx, ny) = (
        ((x1 - x0) / 0.05).round() as i64,
        ((y1 - y0) / 0.05).round() as i64,
    );
    for i in 0..=nx {
        for j in 0..=ny {
            let p = Vec2::new(x0 + i as f64 * 0.05, y0 + j as f64 * 0.05);
            if boxes.iter().all(|b| b.distance_xy(p) >= 0.34) {
                pts.push([p.x, p.y]);
            }
        }
    }
    scene.traversable = Some(pts);
    scene
}

fn pose2d(x: f64, y: f64) -> Pose2D {
    Pose2D { x, y, theta: 0.0 }
}

/// Drive `scene` through `wps`, asserting after every 10 ms that the robot's centre is outside
/// every obstacle; `observe` sees the world after each step.
fn drive(
    world: &mut SimWorld,
    wps: &[(f64, f64)],
    mut observe: impl FnMut(&SimWorld),
) -> DriveReport {
    let wps: Vec<Pose2D> = wps.iter().map(|&(x, y)| pose2d(x, y)).collect();
    let mut hit = None;
    let report = drive_waypoints(world, &wps, &DriveOptions::default(), |w| {
        if hit.is_none() {
            hit = w.robot_inside_obstacle().map(|h| (h.to_string(), w.pose()));
        }
        observe(w);
    });
    assert_eq!(hit, None, "the robot's centre entered an obstacle");
    report
}

fn world(scene: Scene) -> SimWorld {
    SimWorld::new(scene, WorldParams::default())
}

#[test]
fn waypoint_at_a_table_centre_leaves_the_robot_at_rest_outside_it_035_to_075_m_from_its_edge() {
    let scene = flat();
    for id in [18u32, 29] {
        let table = scene.object(id).expect("flat has its tables").bbox();
        let mut w = world(scene.clone());
        let r = drive(&mut w, &[(table.centre.x, table.centre.y)], |_| {});
        let rep = &r.waypoints[0];
        assert_eq!(rep.outcome, Outcome::Reached, "table {id}: {rep:?}");
        let d = table.distance_xy(Vec2::new(rep.rest_pose.x, rep.rest_pose.y));
        eprintln!(
            "table {id}: rest {:.2} m from its edge after {:.1} s",
            d, rep.time_s
        );
        assert!(d > 0.35 && d < 0.75, "table {id}: {d}");
    }
}

/// A corridor 1.2 m wide closed by a wall at x = 3; the waypoint lies behind the wall.
fn dead_end() -> Scene {
    let bounds = (-2.0, 6.0, -0.6, 0.6);
    let wall = structure(StructureKind::Wall, 3.05, 0.0, 0.1, 1.2, 2.7);
    with_unfiltered_area(room("dead_end", bounds, vec![wall]), bounds)
}

#[test]
fn waypoint_behind_a_wall_with_no_way_round_leaves_the_robot_stopped_short_and_still_for_a_minute()
{
    let mut w = world(dead_end());
    let r = drive(&mut w, &[(4.5, 0.0)], |_| {});
    let rep = &r.waypoints[0];
    assert_eq!(rep.outcome, Outcome::StoppedShort, "{rep:?}");
    assert!(rep.rest_pose.x < 3.0 - 0.3, "{rep:?}");
    let rest = w.pose();
    for _ in 0..6000 {
        DriveWorld::step(&mut w);
        assert!(w.robot_inside_obstacle().is_none());
    }
    let now = w.pose();
    assert!(
        now.xy().distance(rest.xy()) < 1e-3,
        "moved from {rest:?} to {now:?}"
    );
    assert!((now.yaw_rad - rest.yaw_rad).abs() < 1e-3);
    let s = w.controller().status();
    assert!(!s.reached && !s.path_found && s.path_points == 1, "{s:?}");
}

#[test]
fn wall_across_an_open_room_is_never_passed_and_never_entered() {
    // With room to move along the wall, the planner keeps finding sideways paths (the platform's
    // range shrinks to 1 m, so the wall beyond it stops counting): the robot creeps along the
    // wall rather than freezing, but it never crosses it.
    let bounds = (-2.0, 6.0, -3.0, 3.0);
    let wall = structure(StructureKind::Wall, 3.0, 0.0, 0.1, 6.0, 2.7);
    let mut w = world(with_unfiltered_area(
        room("wall", bounds, vec![wall]),
        bounds,
    ));
    let mut max_x = f64::MIN;
    let r = drive(&mut w, &[(4.5, 0.0)], |w| max_x = max_x.max(w.pose().x));
    assert_ne!(
        r.waypoints[0].outcome,
        Outcome::Reached,
        "{:?}",
        r.waypoints[0]
    );
    assert!(max_x < 2.95 - 0.2, "{max_x}");
}

#[test]
fn waypoint_more_than_5_m_from_the_traversable_area_is_ignored_and_the_previous_goal_kept() {
    let mut w = world(room("long", (-2.0, 10.0, -2.0, 2.0), vec![]));
    assert!(DriveWorld::send_waypoint(&mut w, pose2d(5.0, 0.0)));
    w.step(1_000_000_000);
    // The area ends 0.34 m inside the wall at x = 10: 15.5 is 5.8 m away.
    assert!(!DriveWorld::send_waypoint(&mut w, pose2d(15.5, 0.0)));
    let r = drive(&mut w, &[], |_| {});
    assert!(r.waypoints.is_empty());
    w.step(10_000_000_000);
    let s = w.controller().status();
    assert!(s.last_waypoint_dropped && s.reached, "{s:?}");
    assert_eq!(s.waypoint, Some(Vec2::new(5.0, 0.0)));
    assert!(
        w.pose().xy().distance(Vec2::new(5.0, 0.0)) < 0.4,
        "{:?}",
        w.pose()
    );
    assert!(w.robot_inside_obstacle().is_none());
}

#[test]
fn goal_behind_the_robot_is_approached_in_reverse() {
    let mut w = world(room("open", (-5.0, 5.0, -3.0, 3.0), vec![]));
    let mut reverse = false;
    let r = drive(&mut w, &[(-3.5, 0.0)], |w| {
        reverse |= w.controller().status().direction == DriveDirection::Reverse;
    });
    let rep = &r.waypoints[0];
    assert_eq!(rep.outcome, Outcome::Reached, "{rep:?}");
    assert!(reverse);
    assert!(
        rep.reversed_m > 0.9 * rep.driven_m && rep.driven_m > 3.0,
        "{rep:?}"
    );
    assert!(
        rep.rest_pose.yaw_rad.abs() < 0.2,
        "it never turned round: {rep:?}"
    );
}

#[test]
fn obstacle_beyond_the_sub_goal_does_not_stop_the_robot() {
    // A wall across the room 0.6 m beyond the waypoint: counted, it would block every 3 m path
    // long before the robot got there.
    let wall = structure(StructureKind::Wall, 3.15, 0.0, 0.1, 6.0, 2.7);
    let mut w = world(room("wall_beyond", (-2.0, 6.0, -3.0, 3.0), vec![wall]));
    let r = drive(&mut w, &[(2.5, 0.0)], |_| {});
    let rep = &r.waypoints[0];
    assert_eq!(rep.outcome, Outcome::Reached, "{rep:?}");
    assert!(
        rep.distance_to_request_m < 0.4 && rep.time_s < 6.0,
        "{rep:?}"
    );
}

/// A room split at x = 3 by a wall with a centred gap of `gap_m`; traversable points on both sides.
fn gap_room(gap_m: f64) -> Scene {
    let bounds = (-2.0, 6.0, -3.0, 3.0);
    let h = gap_m / 2.0;
    let l = 3.0 - h;
    let walls = vec![
        structure(StructureKind::Wall, 3.0, h + l / 2.0, 0.1, l, 2.7),
        structure(StructureKind::Wall, 3.0, -(h + l / 2.0), 0.1, l, 2.7),
    ];
    with_unfiltered_area(room("gap", bounds, walls), bounds)
}

/// The gap scenes run on exact lidar ranges, because a faithful platform with a noisy lidar does
/// not reliably pass a 0.5 m gap. At path scale 0.5 the corridor radius is 0.225 m, 0.025 m less
/// than the half-gap. Terrain analysis keeps every 0.05 m voxel within `noDecayDis` 4 m for good,
/// so the noise tail (returns 0.05 to 0.07 m in front of the wall ends, 2.5 to 3.5 sigma at 0.02 m)
/// adds voxels beyond the 0.2 m boundary of the planner's voxel grid (|y| = 0.2). Those voxels
/// hold only outliers, so their centroids sit at |y| of 0.18 to 0.20 m, inside the corridor. Two of
/// them block every path, and the robot stops in the gap. Measured on the default lidar (seed 0,
/// before the path library fix): stopped at x 2.98, with eight such centroids of 3 to 5 returns
/// each within 0.21 m. With the current library, sigma 0.02 m stops at the gap mouth (x 2.95 with
/// seed 0, x 2.91 with seed 1). Sigma 0.008 m (the `velodyne_simulator` VLP-16 default) crosses
/// with seeds 0, 1 and 2.
fn gap_world(gap_m: f64) -> SimWorld {
    let params = WorldParams {
        lidar: LidarParams::default().noiseless(),
        ..WorldParams::default()
    };
    SimWorld::new(gap_room(gap_m), params)
}

#[test]
fn half_metre_gap_is_crossed_only_by_squeezing_to_path_scale_05() {
    let mut w = gap_world(0.5);
    // The plans in force while the centre is between the wall's faces (x = 2.95..3.05).
    let mut scales = Vec::new();
    let r = drive(&mut w, &[(5.0, 0.0)], |w| {
        if (w.pose().x - 3.0).abs() <= 0.05 {
            scales.push(w.controller().status().path_scale);
        }
    });
    let rep = &r.waypoints[0];
    assert_eq!(rep.outcome, Outcome::Reached, "{rep:?}");
    assert!(!scales.is_empty(), "never in the gap: {rep:?}");
    assert!(scales.iter().all(|s| *s == 0.5), "{scales:?}");
    eprintln!("0.5 m gap crossed at path scale 0.5 in {:.1} s", rep.time_s);
}

#[test]
fn fifth_of_a_metre_gap_is_never_crossed() {
    let mut w = gap_world(0.2);
    let mut max_x = f64::MIN;
    let r = drive(&mut w, &[(5.0, 0.0)], |w| max_x = max_x.max(w.pose().x));
    assert_ne!(r.waypoints[0].outcome, Outcome::Reached);
    assert!(max_x < 2.95 - 0.1, "{max_x}");
}

#[test]
fn five_metres_of_straight_driving_take_55_to_75_s() {
    let mut w = world(room("open", (-2.0, 8.0, -3.0, 3.0), vec![]));
    let r = drive(&mut w, &[(5.0, 0.0)], |_| {});
    let rep = &r.waypoints[0];
    assert_eq!(rep.outcome, Outcome::Reached, "{rep:?}");
    eprintln!("5 m straight: {:.2} s of platform time", rep.time_s);
    assert!(rep.time_s > 5.5 && rep.time_s < 7.5, "{}", rep.time_s);
}

#[test]
fn goal_60_degrees_to_the_side_starts_with_an_in_place_turn_of_at_least_1_s() {
    let mut w = world(room("open", (-5.0, 5.0, -5.0, 5.0), vec![]));
    let a = 60f64.to_radians();
    let r = drive(&mut w, &[(3.0 * a.cos(), 3.0 * a.sin())], |_| {});
    let rep = &r.waypoints[0];
    assert_eq!(rep.outcome, Outcome::Reached, "{rep:?}");
    let turn_s = rep.time_to_first_motion_s.expect("it moved");
    eprintln!("60 degree goal: in-place turn {turn_s:.2} s");
    assert!(turn_s >= 1.0, "{turn_s}");
    // Turning in place: the first motion starts at the spawn, most of the way round.
    let row = r
        .trajectory
        .iter()
        .find(|t| t[0] >= turn_s)
        .expect("trajectory");
    assert!(
        row[1].hypot(row[2]) < 0.02 && row[3].to_degrees() > 30.0,
        "{row:?}"
    );
}

#[test]
fn same_scene_seed_and_waypoints_give_the_same_trajectory() {
    let run = || {
        let mut w = world(flat());
        drive(&mut w, &[(2.5, 1.0), (4.6, -0.5)], |_| {})
    };
    assert_eq!(run(), run());
}

#[test]
fn sim_drive_prints_one_json_object_with_rest_poses_and_trajectory() {
    let png = std::env::temp_dir().join(format!("controller_drive_{}.png", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_embodied-nav-mcp"))
        .args(["sim", "drive", "--scene"])
        .arg(fixture("flat.json"))
        .args([
            "--waypoints",
            "2.5,1.0;0.5,-1.0",
            "--json",
            "--timeout-s",
            "40",
        ])
        .arg("--png")
        .arg(&png)
        .output()
        .expect("binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).expect("the PNG was written");
    let _ = std::fs::remove_file(&png);
    assert_eq!(&bytes[..4], b"\x89PNG");
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let wps = v["waypoints"].as_array().expect("waypoints");
    assert_eq!(wps.len(), 2);
    assert_eq!(wps[0]["request"], serde_json::json!([2.5, 1.0]));
    assert_eq!(wps[0]["outcome"], "reached");
    assert!(wps[1]["rest_pose"]["x"].is_number());
    let traj = v["trajectory"].as_array().expect("trajectory");
    assert!(traj.len() > 20 && traj[1][0].as_f64().unwrap() > 0.0);
    assert_eq!(v["collisions"], 0);
}

#[test]
fn sim_drive_rejects_malformed_waypoints() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_embodied-nav-mcp"))
        .args(["sim", "drive", "--scene"])
        .arg(fixture("flat.json"))
        .args(["--waypoints", "2.5;x,1"])
        .output()
        .expect("binary runs");
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("waypoint"));
}
