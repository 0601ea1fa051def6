//! Lift accuracy (issue #4): over the fixture scenes, with the simulated VLM's imperfections on,
//! the median distance from a measured candidate's lifted point (camera + bearing x cone-median
//! range) to the ground-truth box of its class is under 0.25 m (the paper: 0.16 m median range error
//! for the lidar lift, against 2.80 m for the model's own distances).

use std::sync::Arc;

use embodied_nav_mcp::config::Config;
use embodied_nav_mcp::geometry::camera::direction;
use embodied_nav_mcp::geometry::{OrientedBox, Vec3};
use embodied_nav_mcp::mcp::results::GroundResult;
use embodied_nav_mcp::motion::model::NullModel;
use embodied_nav_mcp::nav::Navigator;
use embodied_nav_mcp::perception::vlm_client::VlmClient;
use embodied_nav_mcp::sim::platform::SimPlatform;
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::traversable;
use embodied_nav_mcp::sim::vlm::{SimVlm, VlmParams};
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};

/// Distance from a point to a box (0 inside).
fn point_box_distance(p: Vec3, b: &OrientedBox) -> f64 {
    let h = b.distance_xy(p.xy());
    let v = (b.z_min() - p.z).max(p.z - b.z_max()).max(0.0);
    h.hypot(v)
}

#[test]
fn median_lift_error_is_under_a_quarter_metre() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let mut errors: Vec<f64> = Vec::new();
    let mut scenes = 0;
    for name in ["flat", "living_room", "office", "studio", "hotel_room"] {
        let scene = load_scene(&dir.join(format!("{name}.json"))).expect("fixture");
        scenes += 1;
        let config = Config::default();
        let vlm = SimVlm::start(
            scene.clone(),
            VlmParams {
                face_fov_rad: config.faces.fov_rad,
                ..VlmParams::default()
            },
        )
        .expect("sim VLM");
        let client =
            Arc::new(VlmClient::new(config.vlm.client_config(&vlm.base_url())).expect("client"));
        // Poses: the spawn, and a few traversable points spread over the scene.
        let area = traversable::points_xy(&traversable::compute(&scene, 0.34, 0.05));
        let mut poses = vec![(scene.spawn.x, scene.spawn.y)];
        for k in 1..2 {
            if let Some(p) = area.get(area.len() * k / 2) {
                poses.push((p.x, p.y));
            }
        }
        let mut labels: Vec<String> = scene
            .objects
            .iter()
            .filter(|o| o.is_obstacle())
            .map(|o| o.label.clone())
            .collect();
        labels.sort();
        labels.dedup();
        // The classes with the most instances first: they are what questions name, and ten a scene
        // keep the test's cost bounded.
        labels.sort_by_key(|l| {
            std::cmp::Reverse(scene.objects.iter().filter(|o| &o.label == l).count())
        });
        labels.truncate(10);
        for (x, y) in poses {
            let mut s = scene.clone();
            s.spawn.x = x;
            s.spawn.y = y;
            let world = SimWorld::new(s, WorldParams::default());
            let mut session = Navigator::new(
                config.clone(),
                Box::new(SimPlatform::new(world)),
                Box::new(NullModel),
                None,
            );
            for label in &labels {
                let Ok(out) = runtime.block_on(session.ground(label, client.as_ref())) else {
                    continue;
                };
                // The ranges and bearings as a model reads them (rounded in the result).
                let r = GroundResult::from(&out);
                for c in r.candidates.iter().filter(|c| c.measured) {
                    let Some(range) = c.range_m else { continue };
                    let az = r.robot.yaw_deg.to_radians() + c.bearing_deg.to_radians();
                    let origin = Vec3::new(r.robot.x, r.robot.y, 0.75 + 0.235);
                    let p = origin + direction(az, c.elevation_deg.to_radians()) * range;
                    let e = scene
                        .objects
                        .iter()
                        .filter(|o| o.label == c.label)
                        .map(|o| point_box_distance(p, &o.bbox()))
                        .fold(f64::INFINITY, f64::min);
                    if e.is_finite() {
                        errors.push(e);
                    }
                }
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let p90 = errors[errors.len() * 9 / 10];
    eprintln!(
        "lift error over {} measured candidates in {scenes} scenes: median {median:.3} m, p90 {p90:.3} m",
        errors.len()
    );
    assert!(
        errors.len() >= 50,
        "only {} measured candidates",
        errors.len()
    );
    assert!(median < 0.25, "median lift error {median} m");
}
