//! The simulated world: the robot, the lockstep platform clock and the sensor schedule, as the
//! challenge's Unity simulator and autonomy stack run them (cmu-platform.md sections 1 and 2.4).
//!
//! [`SimWorld`] owns the [`Scene`], the robot's state and the platform clock. Platform time starts at
//! 0 and advances only in [`SimWorld::step`] / [`SimWorld::step_until`], in ticks of
//! [`VEHICLE_TICK_NS`] (architecture invariant 8: nothing depends on the machine's speed). On that
//! clock:
//! - the robot is a kinematic unicycle integrated at 200 Hz (`vehicleSimulator`: yaw first, then
//!   position along the new yaw; no collision physics), its pose the **sensor** pose, z = 0.75 m;
//! - odometry (`/state_estimation`) is produced every tick, 200 Hz, carrying the command in force;
//! - the lidar sweeps and terrain analysis runs at 5 Hz; each terrain map goes to the controller's
//!   local planner ([`Controller::on_terrain`]);
//! - the traversable area is re-published at 1 Hz, the same points each time (`waypointConverter`);
//! - the controller ticks every 10 ms (the path follower's 100 Hz loop) and its command is held
//!   until the next tick;
//! - the camera renders **on demand only** ([`SimWorld::render_camera`]), stamped with the odometry
//!   stamp of the pose it was rendered from, as the platform's image stamps are.
//!
//! Frames produced since the last [`SimWorld::drain_frames`] are kept in stamp order (odometry
//! subsampled, the buffer bounded). At t = 0, [`SimWorld::new`] publishes the first odometry, scan,
//! terrain map and traversable area, so every sensor has a value before the first step.
//!
//! [`Pacing::RealTime`] sleeps between ticks for a live view; it is the only place wall time appears
//! and it changes no output.
//!
//! ```
//! use embodied_nav_mcp::contract::Pose2D;
//! use embodied_nav_mcp::sim::scene::{Scene, Spawn, Structure, StructureKind};
//! use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};
//! let floor = Structure {
//!     kind: StructureKind::Floor, centre: [0.0, 0.0, -0.05], size: [6.0, 6.0, 0.1],
//!     heading_rad: 0.0, synthesised: false,
//! };
//! let scene = Scene {
//!     name: "empty".into(), description: None, spawn: Spawn::default(),
//!     objects: vec![], structures: vec![floor], traversable: None,
//! };
//! let mut world = SimWorld::new(scene, WorldParams::default());
//! world.send_waypoint(Pose2D { x: 1.0, y: 0.0, theta: 0.0 });
//! world.step(1_000_000_000);
//! assert_eq!(world.now_ns(), 1_000_000_000);
//! let image = world.render_camera();
//! assert_eq!(image.stamp_ns, world.odometry().stamp_ns);
//! ```

use std::collections::VecDeque;
use std::fmt;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::contract::{
    Image, Odometry, Pose2D, RegisteredScan, SensorFrame, SensorPayload, TerrainMap,
    TraversableArea,
};
use crate::geometry::{Pose, Vec2, wrap_angle};

use super::controller::{Command, Controller};
use super::lidar::{Lidar, LidarParams};
use super::palette::Palette;
use super::raycast::RayHit;
use super::render::render_panorama;
use super::scene::{Scene, StructureKind};
use super::terrain::{TerrainAnalysis, TerrainParams};
use super::traversable::{self, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M};

/// Height of the sensor (lidar) above the floor (m): `vehicleHeight` 0.75 of
/// `vehicle_simulator.launch` with `terrainZ` 0; the robot's pose has this z.
pub use super::lidar::SENSOR_HEIGHT_M;
/// Integration step and odometry period (ns): `vehicleSimulator` runs at 200 Hz.
pub const VEHICLE_TICK_NS: u64 = 5_000_000;
/// Controller period (ns): the path follower's 100 Hz loop.
pub const CONTROLLER_PERIOD_NS: u64 = 10_000_000;
/// Lidar sweep and terrain map period (ns) with the default lidar: `/registered_scan` and
/// `/terrain_map` at 5 Hz. The world uses `LidarParams::period_ns`, rounded up to whole ticks.
pub const SCAN_PERIOD_NS: u64 = 200_000_000;
/// Traversable area period (ns): `waypointConverter` re-publishes it every 1.0 s.
pub const TRAVERSABLE_PERIOD_NS: u64 = 1_000_000_000;

/// How stepping relates to wall time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Pacing {
    /// As fast as the machine allows (the default; what tests and evaluation use).
    #[default]
    Lockstep,
    /// Platform time runs `factor` times faster than wall time (1.0: real time), for a live view.
    /// Sleeps only; the frames produced are the same as in lockstep.
    RealTime { factor: f64 },
}

/// Which frames [`SimWorld::drain_frames`] returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeptFrames {
    pub odometry: bool,
    pub scans: bool,
    pub terrain: bool,
    pub traversable: bool,
}

impl Default for KeptFrames {
    fn default() -> Self {
        KeptFrames {
            odometry: true,
            scans: true,
            terrain: true,
            traversable: true,
        }
    }
}

/// Parameters of the simulated world.
#[derive(Debug, Clone)]
pub struct WorldParams {
    /// Seed of every random draw in the world (the lidar's noise).
    pub seed: u64,
    pub lidar: LidarParams,
    pub terrain: TerrainParams,
    /// Clearance of the computed traversable area (m), [`TRAVERSABLE_CLEARANCE_M`].
    pub traversable_clearance_m: f64,
    /// Grid spacing of the computed traversable area (m), [`TRAVERSABLE_RESOLUTION_M`].
    pub traversable_resolution_m: f64,
    pub keep: KeptFrames,
    /// Keep one odometry frame in this many for the drain (10: 20 Hz of the 200 Hz); 1 keeps all.
    /// [`SimWorld::odometry`] always has the newest.
    pub odometry_keep_every: u32,
    /// At most this many frames wait for a drain; beyond it the oldest are dropped (with a warning),
    /// so a world nobody drains stays bounded in memory.
    pub max_pending_frames: usize,
    /// Period of the [`SimWorld::trajectory`] samples (ns); a multiple of [`VEHICLE_TICK_NS`].
    pub trajectory_period_ns: u64,
    pub pacing: Pacing,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            seed: 0,
            lidar: LidarParams::default(),
            terrain: TerrainParams::default(),
            traversable_clearance_m: TRAVERSABLE_CLEARANCE_M,
            traversable_resolution_m: TRAVERSABLE_RESOLUTION_M,
            keep: KeptFrames::default(),
            odometry_keep_every: 10,
            max_pending_frames: 1000,
            trajectory_period_ns: 100_000_000,
            pacing: Pacing::Lockstep,
        }
    }
}

/// A value with the platform stamp and sensor pose it was produced at.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    pub stamp_ns: u64,
    pub pose: Pose,
    pub data: T,
}

/// One sample of the robot's path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySample {
    pub stamp_ns: u64,
    pub pose: Pose,
}

/// What the robot's centre is inside of (see [`SimWorld::robot_inside_obstacle`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ObstacleHit {
    Object {
        id: u32,
        label: String,
    },
    /// `index` into `Scene::structures`.
    Structure {
        index: usize,
        kind: StructureKind,
    },
}

impl fmt::Display for ObstacleHit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ObstacleHit::Object { id, label } => write!(f, "object {id} ({label})"),
            ObstacleHit::Structure { index, kind } => write!(f, "structure {index} ({kind:?})"),
        }
    }
}

/// The simulated platform's world: scene, robot, clock, sensors and controller.
pub struct SimWorld {
    params: WorldParams,
    scene: Scene,
    palette: Palette,
    lidar: Lidar,
    terrain: TerrainAnalysis,
    controller: Controller,
    /// The ground floor's area: what the simulator's own motion uses.
    traversable: TraversableArea,
    /// What `/traversable_area` carries: the challenge's convention, floors mixed
    /// ([`traversable::compute_published`]); the same as `traversable` on one level.
    published_traversable: TraversableArea,
    now_ns: u64,
    /// Sensor pose (map <- sensor).
    pose: Pose,
    /// The command in force (held between controller ticks).
    command: Command,
    /// A teleoperation command that replaces the controller's, like the platform's joystick.
    manual_command: Option<Command>,
    /// The lidar's period in whole ticks (ns).
    scan_period_ns: u64,
    sweep_index: u64,
    odometry_index: u64,
    odometry: Stamped<Odometry>,
    scan: Stamped<RegisteredScan>,
    terrain_map: Stamped<TerrainMap>,
    pending: VecDeque<SensorFrame>,
    dropped_frames: u64,
    trajectory: Vec<TrajectorySample>,
    /// The lidar's ray hits and the pose they were cast from. The scene never changes, so a sweep
    /// from the same pose (a robot at rest: think time, settling) reuses them and draws only its
    /// own noise; the sweep is the same as a fresh cast's.
    last_cast: Option<(Pose, Vec<RayHit>)>,
    /// The last panorama and the pose it was rendered from, for the same reason: rendering is a
    /// pure function of the scene and the pose.
    last_render: Mutex<Option<(Pose, Image)>>,
}

impl fmt::Debug for SimWorld {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SimWorld")
            .field("scene", &self.scene.name)
            .field("now_ns", &self.now_ns)
            .field("pose", &self.pose)
            .field("command", &self.command)
            .field("pending_frames", &self.pending.len())
            .finish_non_exhaustive()
    }
}

impl SimWorld {
    /// A world at platform time 0 with the robot at the scene's spawn. Computes the traversable area
    /// (or takes the scene's), builds the controller on it, and publishes the t = 0 frames.
    pub fn new(scene: Scene, params: WorldParams) -> SimWorld {
        let traversable = traversable::compute(
            &scene,
            params.traversable_clearance_m,
            params.traversable_resolution_m,
        );
        let published_traversable = traversable::compute_published(
            &scene,
            params.traversable_clearance_m,
            params.traversable_resolution_m,
        );
        tracing::info!(
            scene = %scene.name,
            traversable_points = traversable.points.len(),
            published_traversable_points = published_traversable.points.len(),
            "sim world created"
        );
        let controller = Controller::new(traversable::points_xy(&traversable));
        let pose = Pose::new(
            scene.spawn.x,
            scene.spawn.y,
            SENSOR_HEIGHT_M,
            wrap_angle(scene.spawn.yaw_rad),
        );
        let mut world = SimWorld {
            palette: Palette::new(&scene),
            lidar: Lidar::new(params.lidar.clone(), params.seed),
            terrain: TerrainAnalysis::new(params.terrain.clone()),
            controller,
            traversable,
            published_traversable,
            now_ns: 0,
            pose,
            command: Command::default(),
            manual_command: None,
            scan_period_ns: params
                .lidar
                .period_ns()
                .div_ceil(VEHICLE_TICK_NS)
                .max(1)
                .saturating_mul(VEHICLE_TICK_NS),
            sweep_index: 0,
            odometry_index: 0,
            odometry: Stamped {
                stamp_ns: 0,
                pose,
                data: Odometry {
                    pose,
                    ..Default::default()
                },
            },
            scan: Stamped {
                stamp_ns: 0,
                pose,
                data: RegisteredScan::default(),
            },
            terrain_map: Stamped {
                stamp_ns: 0,
                pose,
                data: TerrainMap::default(),
            },
            pending: VecDeque::new(),
            dropped_frames: 0,
            trajectory: Vec::new(),
            last_cast: None,
            last_render: Mutex::new(None),
            scene,
            params,
        };
        world.publish_tick_outputs();
        world
    }

    pub fn params(&self) -> &WorldParams {
        &self.params
    }
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// Platform time (ns since the world started).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }
    /// The sensor pose now.
    pub fn pose(&self) -> Pose {
        self.pose
    }
    /// The newest odometry (stamped now).
    pub fn odometry(&self) -> &Stamped<Odometry> {
        &self.odometry
    }
    /// The newest registered scan.
    pub fn latest_scan(&self) -> &Stamped<RegisteredScan> {
        &self.scan
    }
    /// The newest terrain map.
    pub fn latest_terrain(&self) -> &Stamped<TerrainMap> {
        &self.terrain_map
    }
    /// The ground floor's traversable area, which the simulator's motion uses (fixed for the
    /// world's life).
    pub fn traversable(&self) -> &TraversableArea {
        &self.traversable
    }

    /// The traversable area as published on `/traversable_area` (floors mixed, z flattened; the
    /// same as [`Self::traversable`] in a one-level scene).
    pub fn published_traversable(&self) -> &TraversableArea {
        &self.published_traversable
    }
    /// Pose samples every `trajectory_period_ns`, from t = 0.
    pub fn trajectory(&self) -> &[TrajectorySample] {
        &self.trajectory
    }
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }
    /// The command in force (from the controller, or the manual one).
    pub fn command(&self) -> Command {
        self.command
    }
    /// Frames dropped so far because nobody drained them ([`WorldParams::max_pending_frames`]).
    pub fn dropped_frames(&self) -> u64 {
        self.dropped_frames
    }

    /// A Pose2D arrives on `/way_point_with_heading`; the controller sees it at the current time.
    /// A waypoint with a non-finite coordinate is dropped with a warning (a ROS publisher could
    /// not have sent it meaningfully, and it must not poison the controller's arithmetic).
    pub fn send_waypoint(&mut self, waypoint: Pose2D) {
        if !(waypoint.x.is_finite() && waypoint.y.is_finite() && waypoint.theta.is_finite()) {
            tracing::warn!(?waypoint, "sim world: non-finite waypoint dropped");
            return;
        }
        self.controller
            .send_waypoint(waypoint, &self.pose, self.now_ns);
    }

    /// Replace the controller's command with `command` from the next controller tick on (`None`
    /// hands control back), like teleoperation on the platform. The controller keeps running.
    pub fn set_manual_command(&mut self, command: Option<Command>) {
        self.manual_command = command;
    }

    /// Let `duration_ns` of platform time pass (rounded up to whole ticks).
    pub fn step(&mut self, duration_ns: u64) {
        self.step_until(self.now_ns.saturating_add(duration_ns));
    }

    /// Run ticks until platform time reaches `t_ns`; time moves in whole [`VEHICLE_TICK_NS`] ticks,
    /// so it stops at the first tick at or after `t_ns`. A `t_ns` in the past does nothing.
    pub fn step_until(&mut self, t_ns: u64) {
        let pace = match self.params.pacing {
            Pacing::RealTime { factor } if factor.is_finite() && factor > 0.0 => {
                Some((factor, Instant::now(), self.now_ns))
            }
            Pacing::RealTime { factor } => {
                tracing::warn!(
                    factor,
                    "real-time factor must be positive; stepping in lockstep"
                );
                None
            }
            Pacing::Lockstep => None,
        };
        while self.now_ns < t_ns {
            self.tick();
            if let Some((factor, wall_start, platform_start)) = pace {
                let platform_s = (self.now_ns - platform_start) as f64 * 1e-9;
                let due = Duration::from_secs_f64(platform_s / factor);
                let elapsed = wall_start.elapsed();
                if due > elapsed {
                    std::thread::sleep(due - elapsed);
                }
            }
        }
    }

    /// The frames produced since the last drain, in stamp order (at one stamp: odometry, scan,
    /// terrain, traversable).
    pub fn drain_frames(&mut self) -> Vec<SensorFrame> {
        self.pending.drain(..).collect()
    }

    /// Render the 360 camera now: the image of the current pose, stamped with the odometry stamp of
    /// that pose (the platform's `|odomTime - imageTime| <= 1 ms` pairing holds exactly).
    pub fn render_camera(&self) -> SensorFrame {
        let pose = self.odometry.pose;
        let mut last = self
            .last_render
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let image = match last.as_ref() {
            Some((at, image)) if *at == pose => image.clone(),
            _ => {
                let image = render_panorama(&self.scene, &self.palette, &pose);
                *last = Some((pose, image.clone()));
                image
            }
        };
        drop(last);
        SensorFrame {
            stamp_ns: self.odometry.stamp_ns,
            pose: self.odometry.pose,
            payload: SensorPayload::Image(image),
        }
    }

    /// The obstacle box whose footprint holds the robot's centre, if any: the tests' collision
    /// check. It is no physics: as on the platform, only the controller keeps the robot out.
    pub fn robot_inside_obstacle(&self) -> Option<ObstacleHit> {
        let at = self.pose.xy();
        if let Some(o) = self
            .scene
            .objects
            .iter()
            .find(|o| o.obstacle_parts().iter().any(|b| b.contains_xy(at)))
        {
            return Some(ObstacleHit::Object {
                id: o.id,
                label: o.label.clone(),
            });
        }
        self.scene
            .structures
            .iter()
            .enumerate()
            .find(|(_, s)| s.is_obstacle() && s.bbox().contains_xy(at))
            .map(|(index, s)| ObstacleHit::Structure {
                index,
                kind: s.kind,
            })
    }

    /// One 5 ms tick: controller (every 10 ms) at the current pose, integration, then the sensors
    /// due at the new time.
    fn tick(&mut self) {
        if due(self.now_ns, CONTROLLER_PERIOD_NS) {
            let planned = self.controller.tick(&self.pose, self.now_ns);
            self.command = self.manual_command.unwrap_or(planned);
        }
        let dt_s = VEHICLE_TICK_NS as f64 * 1e-9;
        // vehicleSimulator: yaw first, then position along the new yaw.
        self.pose.yaw_rad = wrap_angle(self.pose.yaw_rad + dt_s * self.command.yaw_rate_rps);
        let heading = Vec2::new(self.pose.yaw_rad.cos(), self.pose.yaw_rad.sin());
        self.pose.x += dt_s * heading.x * self.command.speed_mps;
        self.pose.y += dt_s * heading.y * self.command.speed_mps;
        self.pose.z = SENSOR_HEIGHT_M;
        self.now_ns += VEHICLE_TICK_NS;
        self.publish_tick_outputs();
    }

    /// Everything due at `now_ns`, in the order frames of one stamp are kept.
    fn publish_tick_outputs(&mut self) {
        let now = self.now_ns;
        self.odometry = Stamped {
            stamp_ns: now,
            pose: self.pose,
            data: Odometry {
                pose: self.pose,
                speed_mps: self.command.speed_mps,
                yaw_rate_rps: self.command.yaw_rate_rps,
            },
        };
        if self.params.keep.odometry
            && due(
                self.odometry_index,
                u64::from(self.params.odometry_keep_every),
            )
        {
            self.push(SensorPayload::Odometry(self.odometry.data));
        }
        self.odometry_index += 1;
        if due(now, self.params.trajectory_period_ns) {
            self.trajectory.push(TrajectorySample {
                stamp_ns: now,
                pose: self.pose,
            });
        }
        if due(now, self.scan_period_ns) {
            self.sense();
        }
        if due(now, TRAVERSABLE_PERIOD_NS) && self.params.keep.traversable {
            self.push(SensorPayload::Traversable(
                self.published_traversable.clone(),
            ));
        }
    }

    /// Lidar sweep, terrain update, and the local planner's re-plan on the new terrain map.
    fn sense(&mut self) {
        let pose = self.pose;
        let hits = match self.last_cast.take() {
            Some((at, hits)) if at == pose => hits,
            _ => self.lidar.cast(&self.scene, &pose),
        };
        let scan = self.lidar.returns(&hits, &pose, self.sweep_index);
        self.last_cast = Some((pose, hits));
        self.sweep_index += 1;
        let terrain = self.terrain.update(&scan, &self.pose, self.now_ns);
        self.controller
            .on_terrain(&terrain, &self.pose, self.now_ns);
        if self.params.keep.scans {
            self.push(SensorPayload::Scan(scan.clone()));
        }
        if self.params.keep.terrain {
            self.push(SensorPayload::Terrain(terrain.clone()));
        }
        let (stamp_ns, pose) = (self.now_ns, self.pose);
        self.scan = Stamped {
            stamp_ns,
            pose,
            data: scan,
        };
        self.terrain_map = Stamped {
            stamp_ns,
            pose,
            data: terrain,
        };
    }

    fn push(&mut self, payload: SensorPayload) {
        if self.params.max_pending_frames == 0 {
            self.dropped_frames += 1;
            return;
        }
        if self.pending.len() >= self.params.max_pending_frames {
            if self.dropped_frames == 0 {
                tracing::warn!(
                    max = self.params.max_pending_frames,
                    "sim world: frames are not being drained; dropping the oldest"
                );
            }
            self.pending.pop_front();
            self.dropped_frames += 1;
        }
        self.pending.push_back(SensorFrame {
            stamp_ns: self.now_ns,
            pose: self.pose,
            payload,
        });
    }
}

/// Whether a schedule of period `period` (a zero period counts as every time) fires at `t`.
fn due(t: u64, period: u64) -> bool {
    t.is_multiple_of(period.max(1))
}
