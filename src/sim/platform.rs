//! `SimPlatform`: the simulated world behind the `contract::Platform` trait, so the server runs on
//! the simulator exactly as on the robot. Lockstep (ARCHITECTURE invariant 8): platform time passes
//! only in [`Platform::advance`]; the camera renders on demand at the current pose.

use crate::contract::{Marker, Platform, PlatformError, Pose2D, SensorFrame};

use super::world::SimWorld;

/// The simulator as a platform. Markers and counts sent are kept for scoring and tests.
pub struct SimPlatform {
    world: SimWorld,
    markers: Vec<(u64, Marker)>,
    counts: Vec<(u64, i32)>,
    waypoints: Vec<(u64, Pose2D)>,
}

impl SimPlatform {
    pub fn new(world: SimWorld) -> Self {
        Self {
            world,
            markers: Vec::new(),
            counts: Vec::new(),
            waypoints: Vec::new(),
        }
    }
    pub fn world(&self) -> &SimWorld {
        &self.world
    }
    pub fn world_mut(&mut self) -> &mut SimWorld {
        &mut self.world
    }
    /// Markers sent, with the platform stamp they were sent at.
    pub fn markers(&self) -> &[(u64, Marker)] {
        &self.markers
    }
    pub fn counts(&self) -> &[(u64, i32)] {
        &self.counts
    }
    pub fn waypoints(&self) -> &[(u64, Pose2D)] {
        &self.waypoints
    }
}

impl Platform for SimPlatform {
    fn now_ns(&self) -> u64 {
        self.world.now_ns()
    }
    fn drain_frames(&mut self) -> Vec<SensorFrame> {
        self.world.drain_frames()
    }
    fn capture_image(&mut self) -> Option<SensorFrame> {
        Some(self.world.render_camera())
    }
    fn advance(&mut self, duration_ns: u64) {
        self.world.step(duration_ns);
    }
    fn send_waypoint(&mut self, waypoint: Pose2D) -> Result<(), PlatformError> {
        self.waypoints.push((self.world.now_ns(), waypoint));
        self.world.send_waypoint(waypoint);
        Ok(())
    }
    fn send_marker(&mut self, marker: Marker) -> Result<(), PlatformError> {
        self.markers.push((self.world.now_ns(), marker));
        Ok(())
    }
    fn send_count(&mut self, count: i32) -> Result<(), PlatformError> {
        self.counts.push((self.world.now_ns(), count));
        Ok(())
    }
}
