//! The simulated world's clock, sensor schedule, camera stamping and determinism
//! (`src/sim/world.rs`; issues #2 and #3, architecture invariant 8).

use embodied_nav_mcp::contract::{Pose2D, SensorFrame, SensorPayload};
use embodied_nav_mcp::sim::controller::Command;
use embodied_nav_mcp::sim::scene::{Rgb, Scene, SceneObject, Spawn, Structure, StructureKind};
use embodied_nav_mcp::sim::world::{
    KeptFrames, ObstacleHit, Pacing, SCAN_PERIOD_NS, SENSOR_HEIGHT_M, SimWorld, VEHICLE_TICK_NS,
    WorldParams,
};

const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;

fn structure(kind: StructureKind, centre: [f64; 3], size: [f64; 3]) -> Structure {
    Structure {
        kind,
        centre,
        size,
        heading_rad: 0.0,
        synthesised: false,
    }
}

fn object(id: u32, label: &str, centre: [f64; 3], size: [f64; 3], yaw: f64) -> SceneObject {
    SceneObject {
        id,
        label: label.into(),
        centre,
        size,
        heading_rad: yaw,
        colour: Rgb(40, 90, 200),
        colour_name: None,
        attributes: Default::default(),
    }
}

/// An 8 m x 6 m walled room with a few pieces of furniture; spawn at the origin.
fn room() -> Scene {
    let h = 2.6;
    Scene {
        name: "world_test_room".into(),
        description: None,
        spawn: Spawn::default(),
        objects: vec![
            object(1, "sofa", [2.5, -1.8, 0.4], [2.0, 0.9, 0.8], 0.2),
            object(2, "table", [-2.0, 1.2, 0.38], [1.2, 0.8, 0.76], 0.0),
            object(3, "plant", [1.5, 1.5, 0.5], [0.4, 0.4, 1.0], 0.0),
        ],
        structures: vec![
            structure(StructureKind::Floor, [0.0, 0.0, -0.05], [8.0, 6.0, 0.1]),
            structure(StructureKind::Wall, [4.0, 0.0, h / 2.0], [0.1, 6.0, h]),
            structure(StructureKind::Wall, [-4.0, 0.0, h / 2.0], [0.1, 6.0, h]),
            structure(StructureKind::Wall, [0.0, 3.0, h / 2.0], [8.0, 0.1, h]),
            structure(StructureKind::Wall, [0.0, -3.0, h / 2.0], [8.0, 0.1, h]),
        ],
        traversable: None,
    }
}

fn all_odometry() -> WorldParams {
    WorldParams {
        odometry_keep_every: 1,
        ..WorldParams::default()
    }
}

fn stamps_of(frames: &[SensorFrame], kind: fn(&SensorPayload) -> bool) -> Vec<u64> {
    frames
        .iter()
        .filter(|f| kind(&f.payload))
        .map(|f| f.stamp_ns)
        .collect()
}

fn is_odometry(p: &SensorPayload) -> bool {
    matches!(p, SensorPayload::Odometry(_))
}
fn is_scan(p: &SensorPayload) -> bool {
    matches!(p, SensorPayload::Scan(_))
}
fn is_terrain(p: &SensorPayload) -> bool {
    matches!(p, SensorPayload::Terrain(_))
}
fn is_traversable(p: &SensorPayload) -> bool {
    matches!(p, SensorPayload::Traversable(_))
}

#[test]
fn the_clock_moves_only_with_step() {
    let mut world = SimWorld::new(room(), WorldParams::default());
    assert_eq!(world.now_ns(), 0);
    let first = world.drain_frames();
    assert!(first.iter().all(|f| f.stamp_ns == 0));
    // Everything but stepping leaves platform time where it is.
    world.send_waypoint(Pose2D {
        x: 2.0,
        y: 0.5,
        theta: 0.0,
    });
    let a = world.render_camera();
    let b = world.render_camera();
    let _ = world.pose();
    let _ = world.odometry();
    assert_eq!(world.now_ns(), 0);
    assert_eq!((a.stamp_ns, b.stamp_ns), (0, 0));
    assert!(world.drain_frames().is_empty());
    world.step(S);
    assert_eq!(world.now_ns(), S);
    world.step_until(S / 2); // the past: nothing happens
    assert_eq!(world.now_ns(), S);
    // Time moves in whole 5 ms ticks: 7 ms becomes 10 ms.
    world.step(7 * MS);
    assert_eq!(world.now_ns(), S + 10 * MS);
    assert_eq!(world.odometry().stamp_ns, world.now_ns());
}

#[test]
fn odometry_runs_at_200_hz_and_is_subsampled_for_the_drain() {
    let mut world = SimWorld::new(room(), all_odometry());
    world.step(S);
    let frames = world.drain_frames();
    let odom = stamps_of(&frames, is_odometry);
    // t = 0 plus 200 ticks.
    assert_eq!(odom.len(), 201);
    assert!(odom.windows(2).all(|w| w[1] - w[0] == VEHICLE_TICK_NS));
    assert_eq!(odom.last(), Some(&S));

    let mut world = SimWorld::new(room(), WorldParams::default());
    world.step(S);
    let odom = stamps_of(&world.drain_frames(), is_odometry);
    // Default keeps 1 in 10: 20 Hz.
    assert_eq!(odom.len(), 21);
    assert!(odom.windows(2).all(|w| w[1] - w[0] == 50 * MS));
}

#[test]
fn lidar_and_terrain_at_5_hz_traversable_at_1_hz() {
    let mut world = SimWorld::new(room(), WorldParams::default());
    world.step(2 * S + 100 * MS);
    let frames = world.drain_frames();
    let expected: Vec<u64> = (0..=10).map(|k| k * SCAN_PERIOD_NS).collect();
    assert_eq!(stamps_of(&frames, is_scan), expected);
    assert_eq!(stamps_of(&frames, is_terrain), expected);
    assert_eq!(stamps_of(&frames, is_traversable), vec![0, S, 2 * S]);
    // The same points every time, and the world's own copy.
    let areas: Vec<_> = frames
        .iter()
        .filter_map(|f| match &f.payload {
            SensorPayload::Traversable(t) => Some(t),
            _ => None,
        })
        .collect();
    assert!(!areas[0].points.is_empty());
    assert!(areas.iter().all(|a| *a == world.traversable()));
    assert_eq!(world.latest_scan().stamp_ns, 2 * S);
    assert_eq!(world.latest_terrain().stamp_ns, 2 * S);
    // Frames come in stamp order.
    assert!(frames.windows(2).all(|w| w[0].stamp_ns <= w[1].stamp_ns));
}

#[test]
fn the_robot_integrates_its_command_as_a_unicycle() {
    let mut world = SimWorld::new(room(), all_odometry());
    world.set_manual_command(Some(Command {
        speed_mps: 0.0,
        yaw_rate_rps: 0.5,
    }));
    world.step(2 * S);
    let p = world.pose();
    assert!((p.yaw_rad - 1.0).abs() < 1e-9, "yaw {}", p.yaw_rad);
    assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12);
    world.set_manual_command(Some(Command {
        speed_mps: 1.0,
        yaw_rate_rps: 0.0,
    }));
    world.step(S);
    let q = world.pose();
    assert!((q.x - 1.0f64.cos()).abs() < 1e-9 && (q.y - 1.0f64.sin()).abs() < 1e-9);
    assert_eq!(q.z, SENSOR_HEIGHT_M);
    assert_eq!(world.odometry().data.speed_mps, 1.0);
    // Trajectory samples at 10 Hz from t = 0.
    let traj = world.trajectory();
    assert_eq!(traj.len(), 31);
    assert!(
        traj.windows(2)
            .all(|w| w[1].stamp_ns - w[0].stamp_ns == 100 * MS)
    );
    assert_eq!(traj.last().map(|s| s.pose), Some(q));
}

#[test]
fn the_camera_frame_carries_the_pose_and_odometry_stamp_it_was_rendered_from() {
    let mut world = SimWorld::new(room(), all_odometry());
    world.set_manual_command(Some(Command {
        speed_mps: 0.4,
        yaw_rate_rps: 0.3,
    }));
    world.step(1234 * MS);
    let image = world.render_camera();
    assert!(matches!(image.payload, SensorPayload::Image(_)));
    assert_eq!(image.stamp_ns, world.odometry().stamp_ns);
    assert_eq!(image.stamp_ns, world.now_ns());
    assert_eq!(image.pose, world.pose());
    assert_ne!(image.pose, world.trajectory()[0].pose, "the robot moved");
    // The odometry frame with the image's stamp holds the same pose.
    let frames = world.drain_frames();
    let odom = frames
        .iter()
        .rev()
        .find(|f| matches!(f.payload, SensorPayload::Odometry(_)));
    assert_eq!(
        odom.map(|f| (f.stamp_ns, f.pose)),
        Some((image.stamp_ns, image.pose))
    );
}

#[test]
fn inside_obstacle_check_names_the_box() {
    let mut scene = room();
    scene.spawn = Spawn {
        x: 2.5,
        y: -1.8,
        yaw_rad: 0.0,
    };
    let world = SimWorld::new(scene, WorldParams::default());
    assert_eq!(
        world.robot_inside_obstacle(),
        Some(ObstacleHit::Object {
            id: 1,
            label: "sofa".into()
        })
    );
    // Driving (teleoperated: the check is no physics) from the origin into the east wall.
    let mut world = SimWorld::new(room(), WorldParams::default());
    assert_eq!(world.robot_inside_obstacle(), None);
    world.set_manual_command(Some(Command {
        speed_mps: 1.0,
        yaw_rate_rps: 0.0,
    }));
    world.step(3 * S + 980 * MS);
    assert_eq!(
        world.robot_inside_obstacle(),
        Some(ObstacleHit::Structure {
            index: 1,
            kind: StructureKind::Wall
        })
    );
}

#[test]
fn undrained_frames_stay_bounded() {
    let params = WorldParams {
        max_pending_frames: 50,
        ..WorldParams::default()
    };
    let mut world = SimWorld::new(room(), params);
    world.step(5 * S);
    assert!(world.dropped_frames() > 0);
    let frames = world.drain_frames();
    assert_eq!(frames.len(), 50);
    // The newest are the ones kept.
    assert_eq!(frames.last().map(|f| f.stamp_ns), Some(5 * S));
    let quiet = WorldParams {
        keep: KeptFrames {
            odometry: false,
            scans: false,
            terrain: true,
            traversable: false,
        },
        ..WorldParams::default()
    };
    let mut world = SimWorld::new(room(), quiet);
    world.step(S);
    let frames = world.drain_frames();
    assert_eq!(frames.len(), 6);
    assert!(frames.iter().all(|f| is_terrain(&f.payload)));
}

#[test]
fn real_time_pacing_sleeps_but_changes_nothing() {
    let paced = WorldParams {
        pacing: Pacing::RealTime { factor: 10.0 },
        ..WorldParams::default()
    };
    let mut a = SimWorld::new(room(), paced);
    let mut b = SimWorld::new(room(), WorldParams::default());
    let start = std::time::Instant::now();
    a.step(500 * MS);
    assert!(start.elapsed() >= std::time::Duration::from_millis(50));
    b.step(500 * MS);
    assert_eq!(digest(&a.drain_frames()), digest(&b.drain_frames()));
}

/// FNV-1a over every byte a frame carries: stamps, poses, points, image pixels.
fn digest(frames: &[SensorFrame]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for f in frames {
        eat(&f.stamp_ns.to_le_bytes());
        for v in [f.pose.x, f.pose.y, f.pose.z, f.pose.yaw_rad] {
            eat(&v.to_le_bytes());
        }
        let points = match &f.payload {
            SensorPayload::Scan(s) => &s.points,
            SensorPayload::Terrain(t) => &t.points,
            SensorPayload::Traversable(t) => &t.points,
            SensorPayload::Odometry(o) => {
                eat(&o.speed_mps.to_le_bytes());
                eat(&o.yaw_rate_rps.to_le_bytes());
                continue;
            }
            SensorPayload::Image(i) => {
                eat(&i.width.to_le_bytes());
                eat(&i.height.to_le_bytes());
                eat(&i.rgb);
                continue;
            }
        };
        eat(&(points.len() as u64).to_le_bytes());
        for p in points {
            for v in [p.x, p.y, p.z, p.intensity] {
                eat(&v.to_le_bytes());
            }
        }
    }
    h
}

/// One episode: a waypoint, a turn of teleoperation, camera renders along the way.
fn episode(seed: u64) -> (u64, usize) {
    let params = WorldParams {
        seed,
        odometry_keep_every: 1,
        ..WorldParams::default()
    };
    let mut world = SimWorld::new(room(), params);
    let mut frames = world.drain_frames();
    world.send_waypoint(Pose2D {
        x: 2.0,
        y: 1.0,
        theta: 0.0,
    });
    world.step(1500 * MS);
    frames.push(world.render_camera());
    world.set_manual_command(Some(Command {
        speed_mps: 0.3,
        yaw_rate_rps: -0.4,
    }));
    world.step(S);
    world.set_manual_command(None);
    world.step(700 * MS);
    frames.extend(world.drain_frames());
    frames.push(world.render_camera());
    // The episode carries real data: full sweeps, terrain points, a drawn image.
    let sizes = |kind: fn(&SensorPayload) -> usize| frames.iter().map(|f| kind(&f.payload)).max();
    let scan_points = sizes(|p| match p {
        SensorPayload::Scan(s) => s.points.len(),
        _ => 0,
    });
    let terrain_points = sizes(|p| match p {
        SensorPayload::Terrain(t) => t.points.len(),
        _ => 0,
    });
    let coloured_pixels = sizes(|p| match p {
        SensorPayload::Image(i) => i.rgb.iter().filter(|&&c| c != 0).count(),
        _ => 0,
    });
    assert!(scan_points > Some(10_000), "{scan_points:?}");
    assert!(terrain_points > Some(1_000), "{terrain_points:?}");
    assert!(coloured_pixels > Some(100_000), "{coloured_pixels:?}");
    (digest(&frames), frames.len())
}

#[test]
fn same_scene_and_seed_give_byte_identical_frames() {
    let (a, n) = episode(7);
    let (b, m) = episode(7);
    assert_eq!(n, m);
    assert!(n > 600, "{n} frames");
    assert_eq!(a, b);
    // The seed reaches the lidar's noise: another seed gives other bytes.
    let (c, _) = episode(8);
    assert_ne!(a, c);
}

/// A 24 m x 16 m hall with 120 seeded boxes of furniture size (some rotated, some low, some
/// hanging), keeping a 1 m square around the spawn clear.
fn hall_120(seed: u64) -> Scene {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (hx, hy, h) = (12.0, 8.0, 3.0);
    let mut objects = Vec::new();
    while objects.len() < 120 {
        let x: f64 = rng.random_range(-hx + 0.5..hx - 0.5);
        let y: f64 = rng.random_range(-hy + 0.5..hy - 0.5);
        if x.abs() < 1.0 && y.abs() < 1.0 {
            continue;
        }
        let size = [
            rng.random_range(0.2..1.8),
            rng.random_range(0.2..1.0),
            rng.random_range(0.05..1.6),
        ];
        // One in ten hangs from the ceiling (no obstacle).
        let z = if rng.random_range(0..10) == 0 {
            h - size[2] / 2.0
        } else {
            size[2] / 2.0
        };
        let id = objects.len() as u32 + 1;
        let yaw = rng.random_range(-3.1..3.1);
        objects.push(object(id, "thing", [x, y, z], size, yaw));
    }
    Scene {
        name: "hall_120".into(),
        description: None,
        spawn: Spawn::default(),
        objects,
        structures: vec![
            structure(
                StructureKind::Floor,
                [0.0, 0.0, -0.05],
                [2.0 * hx, 2.0 * hy, 0.1],
            ),
            structure(StructureKind::Wall, [hx, 0.0, h / 2.0], [0.1, 2.0 * hy, h]),
            structure(StructureKind::Wall, [-hx, 0.0, h / 2.0], [0.1, 2.0 * hy, h]),
            structure(StructureKind::Wall, [0.0, hy, h / 2.0], [2.0 * hx, 0.1, h]),
            structure(StructureKind::Wall, [0.0, -hy, h / 2.0], [2.0 * hx, 0.1, h]),
        ],
        traversable: None,
    }
}

/// The traversable property on a 120-object scene: no point inside or within the clearance of any
/// obstacle box, and boxes that are no obstacle (low, hanging) do not remove floor.
#[test]
fn traversable_area_of_a_120_object_hall_keeps_clear_of_every_obstacle() {
    use embodied_nav_mcp::geometry::Vec2;
    use embodied_nav_mcp::sim::traversable::{self, TRAVERSABLE_CLEARANCE_M};
    let scene = hall_120(3);
    let world = SimWorld::new(scene.clone(), WorldParams::default());
    let area = traversable::points_xy(world.traversable());
    assert!(area.len() > 20_000, "{} points", area.len());
    let obstacles = scene.obstacle_boxes();
    assert!(
        obstacles.len() > 90 && obstacles.len() < 124,
        "{}",
        obstacles.len()
    );
    for p in &area {
        for b in &obstacles {
            assert!(
                b.distance_xy(*p) > TRAVERSABLE_CLEARANCE_M - 1e-5,
                "{p:?} near {b:?}"
            );
        }
    }
    // Some traversable point lies over a non-obstacle box (a rug or a hanging lamp).
    let non_obstacles: Vec<_> = scene
        .objects
        .iter()
        .filter(|o| !o.is_obstacle())
        .map(|o| o.bbox())
        .collect();
    assert!(!non_obstacles.is_empty());
    assert!(area.iter().any(|p| {
        non_obstacles
            .iter()
            .any(|b| b.contains_xy(Vec2::new(p.x, p.y)))
    }));
}

/// `SimPlatform` (the `contract::Platform` implementation, which must be `Send`) wraps a world.
#[test]
fn the_world_can_move_between_threads() {
    fn assert_send<T: Send>() {}
    assert_send::<SimWorld>();
}

fn fixture_scenes() -> Vec<Scene> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    paths.retain(|p| p.extension().is_some_and(|e| e == "json"));
    paths.sort();
    paths
        .iter()
        .map(|p| match embodied_nav_mcp::sim::scene_io::load_scene(p) {
            Ok(s) => s,
            Err(e) => panic!("fixture {}: {e}", p.display()),
        })
        .collect()
}

/// On every fixture scene: the traversable area keeps the clearance from every obstacle, is one
/// 4-connected component, and holds the spawn (all fixtures spawn on free floor).
#[test]
fn traversable_area_of_every_fixture_is_clear_and_connected() {
    use embodied_nav_mcp::sim::traversable::{self, TRAVERSABLE_CLEARANCE_M};
    let scenes = fixture_scenes();
    assert!(scenes.len() >= 5, "{} fixture scenes", scenes.len());
    for scene in &scenes {
        let area =
            traversable::points_xy(&traversable::compute(scene, TRAVERSABLE_CLEARANCE_M, 0.05));
        assert!(area.len() > 1000, "{}: {} points", scene.name, area.len());
        let obstacles = scene.obstacle_boxes();
        for p in &area {
            for b in &obstacles {
                assert!(
                    b.distance_xy(*p) > TRAVERSABLE_CLEARANCE_M - 1e-5,
                    "{}: {p:?} near {b:?}",
                    scene.name
                );
            }
        }
        let cell = |x: f64, y: f64| ((x / 0.05).round() as i64, (y / 0.05).round() as i64);
        let cells: std::collections::HashSet<_> = area.iter().map(|p| cell(p.x, p.y)).collect();
        let start = cell(scene.spawn.x, scene.spawn.y);
        assert!(
            cells.contains(&start),
            "{}: spawn not traversable",
            scene.name
        );
        let mut seen = std::collections::HashSet::from([start]);
        let mut stack = vec![start];
        while let Some((i, j)) = stack.pop() {
            for n in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] {
                if cells.contains(&n) && seen.insert(n) {
                    stack.push(n);
                }
            }
        }
        assert_eq!(seen.len(), cells.len(), "{}: not one component", scene.name);
    }
}
