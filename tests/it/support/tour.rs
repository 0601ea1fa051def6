//! Touring a fixture scene in the simulator, shared by the end-to-end perception and question
//! tests: load a fixture, choose stops in the spawn's room, drive through them with raw waypoints
//! while platform time passes in 0.1 s steps (each step syncs, so the perception process ticks).

use embodied_nav_mcp::contract::Pose2D;
use embodied_nav_mcp::geometry::{Vec2, Vec3};
use embodied_nav_mcp::nav::Navigator;
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::traversable::points_xy;
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};

/// A fixture scene by name (`fixtures/scenes/NAME.json`).
pub fn fixture(name: &str) -> Scene {
    let path = format!("{}/fixtures/scenes/{name}.json", env!("CARGO_MANIFEST_DIR"));
    load_scene(std::path::Path::new(&path)).expect("fixture loads")
}

/// Whether the segment from `a` to `b` at sensor height passes no wall or obstacle structure.
pub fn line_of_sight(scene: &Scene, a: Vec2, b: Vec2) -> bool {
    sight_line(scene, a, Vec3::new(b.x, b.y, SENSOR_Z_M))
}

/// The sensor's height above the floor (m).
const SENSOR_Z_M: f64 = 0.75;

/// Whether the segment from `a` (at sensor height) to the point `b` passes no wall or other
/// obstacle structure: the test's own scene ray cast, which the server never sees.
pub fn sight_line(scene: &Scene, a: Vec2, b: Vec3) -> bool {
    let o = Vec3::new(a.x, a.y, SENSOR_Z_M);
    let d = b - o;
    let len = d.norm();
    if len < 1e-6 {
        return true;
    }
    let dir = d * (1.0 / len);
    scene
        .structures
        .iter()
        .filter(|s| s.is_obstacle())
        .all(|s| s.bbox().ray_hit(o, dir).is_none_or(|t| t > len))
}

/// Tour stops: traversable points in line of sight of the spawn within `radius_m`, by farthest-point
/// sampling, visited nearest-next.
pub fn tour(scene: &Scene, radius_m: f64, stops: usize) -> Vec<Vec2> {
    let world = SimWorld::new(scene.clone(), WorldParams::default());
    let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
    let pool: Vec<Vec2> = points_xy(world.traversable())
        .into_iter()
        .filter(|p| p.distance(spawn) <= radius_m && line_of_sight(scene, spawn, *p))
        .collect();
    let mut chosen = vec![spawn];
    while chosen.len() <= stops && !pool.is_empty() {
        let d = |p: &Vec2, c: &[Vec2]| {
            c.iter()
                .map(|q| q.distance(*p))
                .fold(f64::INFINITY, f64::min)
        };
        let next = *pool
            .iter()
            .max_by(|a, b| d(a, &chosen).total_cmp(&d(b, &chosen)))
            .expect("non-empty");
        chosen.push(next);
    }
    let mut order = vec![chosen.remove(0)];
    while !chosen.is_empty() {
        let last = *order.last().expect("non-empty");
        let i = (0..chosen.len())
            .min_by(|&a, &b| {
                chosen[a]
                    .distance(last)
                    .total_cmp(&chosen[b].distance(last))
            })
            .expect("non-empty");
        order.push(chosen.remove(i));
    }
    order.remove(0);
    order
}

/// Drive through `stops`: each until within 0.3 m, still for 2 s, or 25 s have passed.
pub fn drive(s: &mut Navigator, stops: &[Vec2]) {
    for p in stops {
        let from = s.world().pose().map(|(_, q)| q.xy()).unwrap_or(*p);
        let theta = (*p - from).angle();
        s.platform_mut()
            .send_waypoint(Pose2D {
                x: p.x,
                y: p.y,
                theta,
            })
            .expect("waypoint");
        let start = s.now_ns();
        let (mut still_since, mut last) = (start, from);
        while s.now_ns() - start < 25_000_000_000 {
            s.platform_mut().advance(100_000_000);
            s.sync();
            let Some((_, q)) = s.world().pose() else {
                continue;
            };
            if q.xy().distance(last) > 0.02 {
                still_since = s.now_ns();
                last = q.xy();
            }
            if q.xy().distance(*p) < 0.3 || s.now_ns() - still_since > 2_000_000_000 {
                break;
            }
        }
    }
}
