//! A minimal closed loop for the controller's own unit tests: a 200 Hz unicycle, terrain maps made
//! of obstacle faces sampled every 0.05 m (intensity = height above the floor, no occlusion, so the
//! planner sees more than a lidar would), and a traversable lattice kept `clearance_m` from every
//! footprint. The simulated world (`sim::world`) replaces all of this in the integration tests.

use crate::contract::{PointXyzi, Pose2D, TerrainMap};
use crate::geometry::{OrientedBox, Pose, Vec2, Vec3};
use crate::sim::drive::DriveWorld;

use super::{Command, Controller, ControllerStatus};

const STEP_NS: u64 = 10_000_000;
const TERRAIN_PERIOD_NS: u64 = 200_000_000;
/// Terrain maps hold points within +-5.1 m of the robot and below 1.25 m (cmu-platform.md 1.4).
const TERRAIN_HALF_WIDTH_M: f64 = 5.1;
const TERRAIN_TOP_M: f64 = 1.25;
const SPACING_M: f64 = 0.05;

pub struct Testbed {
    pub boxes: Vec<OrientedBox>,
    surface: Vec<PointXyzi>,
    pub pose: Pose,
    pub now_ns: u64,
    pub controller: Controller,
    cmd: Command,
    next_terrain_ns: u64,
}

/// A box standing on the floor: centre (x, y), size (l, w, h), yaw.
pub fn floor_box(x: f64, y: f64, l: f64, w: f64, h: f64, yaw: f64) -> OrientedBox {
    OrientedBox::new(Vec3::new(x, y, h / 2.0), Vec3::new(l, w, h), yaw)
}

/// Four walls 0.1 m thick, 2 m high, enclosing [x0, x1] x [y0, y1].
pub fn room(x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<OrientedBox> {
    let (cx, cy, lx, ly) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0, x1 - x0, y1 - y0);
    vec![
        floor_box(cx, y0 - 0.05, lx + 0.2, 0.1, 2.0, 0.0),
        floor_box(cx, y1 + 0.05, lx + 0.2, 0.1, 2.0, 0.0),
        floor_box(x0 - 0.05, cy, 0.1, ly, 2.0, 0.0),
        floor_box(x1 + 0.05, cy, 0.1, ly, 2.0, 0.0),
    ]
}

fn sample_faces(b: &OrientedBox) -> Vec<PointXyzi> {
    let mut out = Vec::new();
    let z0 = b.z_min().max(0.0);
    let z1 = b.z_max().min(TERRAIN_TOP_M);
    if z1 <= z0 {
        return out;
    }
    let nz = ((z1 - z0) / SPACING_M).ceil() as usize;
    let corners = b.corners_xy();
    for i in 0..4 {
        let (a, c) = (corners[i], corners[(i + 1) % 4]);
        let n = (a.distance(c) / SPACING_M).ceil().max(1.0) as usize;
        for k in 0..n {
            let p = a + (c - a) * (k as f64 / n as f64);
            for j in 0..=nz {
                let z = z0 + (z1 - z0) * j as f64 / nz as f64;
                out.push(PointXyzi {
                    x: p.x as f32,
                    y: p.y as f32,
                    z: z as f32,
                    intensity: z as f32,
                });
            }
        }
    }
    out
}

impl Testbed {
    /// Obstacles `boxes`, floor lattice over `bounds` (x0, x1, y0, y1) kept `clearance_m` from
    /// every footprint, robot at `start`.
    pub fn new(
        boxes: Vec<OrientedBox>,
        bounds: (f64, f64, f64, f64),
        clearance_m: f64,
        start: Pose,
    ) -> Self {
        let mut traversable = Vec::new();
        let nx = ((bounds.1 - bounds.0) / SPACING_M).round() as i64;
        let ny = ((bounds.3 - bounds.2) / SPACING_M).round() as i64;
        for i in 0..=nx {
            for j in 0..=ny {
                let p = Vec2::new(
                    bounds.0 + i as f64 * SPACING_M,
                    bounds.2 + j as f64 * SPACING_M,
                );
                if boxes.iter().all(|b| b.distance_xy(p) >= clearance_m) {
                    traversable.push(p);
                }
            }
        }
        let surface = boxes.iter().flat_map(sample_faces).collect();
        Self {
            boxes,
            surface,
            pose: start,
            now_ns: 0,
            controller: Controller::new(traversable),
            cmd: Command::default(),
            next_terrain_ns: 0,
        }
    }

    fn terrain(&self) -> TerrainMap {
        let (x, y) = (self.pose.x as f32, self.pose.y as f32);
        let h = TERRAIN_HALF_WIDTH_M as f32;
        TerrainMap {
            points: self
                .surface
                .iter()
                .filter(|p| (p.x - x).abs() <= h && (p.y - y).abs() <= h)
                .copied()
                .collect(),
        }
    }

    /// Whether the robot's centre is inside an obstacle footprint.
    pub fn inside_obstacle(&self) -> bool {
        self.boxes.iter().any(|b| b.contains_xy(self.pose.xy()))
    }
}

impl DriveWorld for Testbed {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }
    fn pose(&self) -> Pose {
        self.pose
    }
    fn send_waypoint(&mut self, waypoint: Pose2D) -> bool {
        let pose = self.pose;
        self.controller.send_waypoint(waypoint, &pose, self.now_ns)
    }
    fn step(&mut self) {
        let pose = self.pose;
        if self.now_ns >= self.next_terrain_ns {
            let terrain = self.terrain();
            self.controller.on_terrain(&terrain, &pose, self.now_ns);
            self.next_terrain_ns += TERRAIN_PERIOD_NS;
        }
        self.cmd = self.controller.tick(&pose, self.now_ns);
        // Unicycle at 200 Hz (vehicleSimulator): two 5 ms steps per controller period.
        for _ in 0..2 {
            let dt = 0.005;
            self.pose.yaw_rad =
                crate::geometry::wrap_angle(self.pose.yaw_rad + self.cmd.yaw_rate_rps * dt);
            self.pose.x += self.cmd.speed_mps * self.pose.yaw_rad.cos() * dt;
            self.pose.y += self.cmd.speed_mps * self.pose.yaw_rad.sin() * dt;
        }
        self.now_ns += STEP_NS;
    }
    fn controller_status(&self) -> ControllerStatus {
        self.controller.status()
    }
    fn command(&self) -> Command {
        self.cmd
    }
}
