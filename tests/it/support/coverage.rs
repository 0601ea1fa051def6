//! Ground-truth coverage of an `explore` session in the simulator, shared by the suites that judge
//! explore on a scene (tests/it/real_layouts.rs; tests/it/motion_tools.rs holds the same measure as
//! a private copy that can switch to this one): the simulator behind a shared handle so the test can
//! read its ground truth after the server has driven it, the path it drove, and the fraction of the
//! traversable area seen along it by a scene ray cast the server never sees.

use std::sync::{Arc, Mutex};

use embodied_nav_mcp::config::Config;
use embodied_nav_mcp::contract::{Marker, Platform, PlatformError, Pose2D, SensorFrame};
use embodied_nav_mcp::geometry::{Vec2, Vec3};
use embodied_nav_mcp::motion::model::NullModel;
use embodied_nav_mcp::nav::Navigator;
use embodied_nav_mcp::sim::platform::SimPlatform;
use embodied_nav_mcp::sim::raycast::{AngularRaster, RayOrigin, cast};
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::world::{SimWorld, TrajectorySample, WorldParams};

/// The sensor's height above the floor (m), where the coverage rays are cast.
const SENSOR_Z_M: f64 = 0.75;
/// Rays in the ring cast from each pose (a quarter degree apart).
const RING_COLUMNS: usize = 1440;

/// The simulator behind a shared handle, so the test can read the ground truth after the session
/// has driven it.
pub struct Shared(pub Arc<Mutex<SimPlatform>>);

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

/// A motion session (no perception) on `scene`, and the simulator it drives.
pub fn motion_session(scene: Scene, config: Config) -> (Navigator, Arc<Mutex<SimPlatform>>) {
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
pub fn true_coverage(scene: &Scene, area: &[Vec2], path: &[Vec2], range_m: f64) -> f64 {
    let raster = AngularRaster::new(
        0.0,
        std::f64::consts::TAU / RING_COLUMNS as f64,
        RING_COLUMNS,
        vec![0.0],
    )
    .expect("ring raster");
    let mut seen = vec![false; area.len()];
    for p in path {
        let hits = cast(
            scene,
            &raster,
            &RayOrigin {
                position: Vec3::new(p.x, p.y, SENSOR_Z_M),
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
            let col = ((az / std::f64::consts::TAU * RING_COLUMNS as f64).round() as usize)
                % RING_COLUMNS;
            if d <= hits[col].range_m + 0.05 {
                seen[i] = true;
            }
        }
    }
    seen.iter().filter(|s| **s).count() as f64 / area.len().max(1) as f64
}

/// Poses of the path at least `step_m` apart, up to `until_ns`.
pub fn path_of(traj: &[TrajectorySample], until_ns: u64, step_m: f64) -> Vec<Vec2> {
    let mut out: Vec<Vec2> = Vec::new();
    for s in traj.iter().filter(|s| s.stamp_ns <= until_ns) {
        let p = s.pose.xy();
        if out.last().is_none_or(|l| l.distance(p) >= step_m) {
            out.push(p);
        }
    }
    out
}
