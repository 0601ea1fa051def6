//! `sim drive`: send waypoints to the simulated robot one after another and report where it came
//! to rest, with the whole trajectory.
//!
//! The loop ([`drive_waypoints`]) works on any [`DriveWorld`]: something that holds the robot and
//! its controller and advances platform time in 10 ms steps (the path follower's period). A
//! waypoint is sent as a Pose2D request; the next one follows when the robot has come to rest
//! (commanded speed and yaw rate ~0 for [`DriveOptions::rest_s`], after having moved or been
//! reached) or when [`DriveOptions::timeout_s`] has passed. Each request ends as *reached*
//! (the converter's reached flag), *stopped short* (at rest, not reached), *timed out*, or
//! *dropped* (the converter refused it: more than 5 m from the traversable area; the previous goal
//! stays, and the robot is watched until it rests under it).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::contract::Pose2D;
use crate::geometry::{Pose, Vec2};

use super::controller::{Command, ControllerStatus};
use super::scene::Scene;
use super::topdown::TopdownOverlay;
use super::world::{CONTROLLER_PERIOD_NS, KeptFrames, SimWorld, WorldParams};

/// A world the drive loop can run: the robot, its controller and the platform clock.
pub trait DriveWorld {
    /// Platform time, nanoseconds since start.
    fn now_ns(&self) -> u64;
    /// The sensor pose now.
    fn pose(&self) -> Pose;
    /// Publish a Pose2D request; returns false when the converter dropped it.
    fn send_waypoint(&mut self, waypoint: Pose2D) -> bool;
    /// Advance platform time by one controller period (10 ms).
    fn step(&mut self);
    /// The controller's status.
    fn controller_status(&self) -> ControllerStatus;
    /// The velocity command being executed.
    fn command(&self) -> Command;
}

/// How the drive loop decides that a request is done.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveOptions {
    /// Give up on a request after this much platform time, seconds.
    pub timeout_s: f64,
    /// At rest = commanded speed and yaw rate below the thresholds for this long, seconds.
    pub rest_s: f64,
    /// Commanded speed under which the robot counts as still, m/s (the follower outputs 0 below
    /// 0.015 m/s, so anything smaller means stopped).
    pub rest_speed_mps: f64,
    /// Commanded yaw rate under which the robot counts as still, rad/s.
    pub rest_yaw_rate_rps: f64,
    /// Trajectory sampling rate, Hz.
    pub trajectory_hz: f64,
}

impl Default for DriveOptions {
    fn default() -> Self {
        Self {
            timeout_s: 60.0,
            rest_s: 1.0,
            rest_speed_mps: 1e-3,
            rest_yaw_rate_rps: 1e-2,
            trajectory_hz: 10.0,
        }
    }
}

/// How a request ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Reached,
    StoppedShort,
    TimedOut,
    Dropped,
}

/// A pose in the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RestPose {
    pub x: f64,
    pub y: f64,
    pub yaw_rad: f64,
}

/// What happened to one request.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WaypointReport {
    /// The request (x, y), map frame.
    pub request: [f64; 2],
    pub outcome: Outcome,
    /// Where the robot was when the request ended.
    pub rest_pose: RestPose,
    /// Platform time at which it was sent, seconds.
    pub sent_s: f64,
    /// Platform time from sending to rest (or timeout), seconds; the rest period itself is not
    /// counted (the robot stopped `rest_s` before the request was declared done).
    pub time_s: f64,
    /// Horizontal distance from the resting pose to the request, metres.
    pub distance_to_request_m: f64,
    /// Distance driven while the request was active, metres.
    pub driven_m: f64,
    /// Distance driven in reverse, metres.
    pub reversed_m: f64,
    /// Time from sending until the first non-zero speed command, seconds (the in-place turn).
    pub time_to_first_motion_s: Option<f64>,
    /// Smallest path scale among the free paths planned while the request was active.
    pub min_path_scale: Option<f64>,
    /// The converter's target when the request ended.
    pub final_target: Option<[f64; 2]>,
}

/// The whole drive: one report per request and the trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriveReport {
    pub waypoints: Vec<WaypointReport>,
    /// `[t_s, x, y, yaw_rad]` rows at `trajectory_hz`.
    pub trajectory: Vec<[f64; 4]>,
}

/// Send `waypoints` one after another; `observe` sees the world after every step (tests use it
/// to check that the robot never enters an obstacle).
pub fn drive_waypoints<W: DriveWorld>(
    world: &mut W,
    waypoints: &[Pose2D],
    options: &DriveOptions,
    mut observe: impl FnMut(&W),
) -> DriveReport {
    let traj_period_ns = (1e9 / options.trajectory_hz.max(1e-3)).round() as u64;
    let mut next_traj_ns = world.now_ns();
    let mut trajectory = Vec::new();
    let mut reports = Vec::with_capacity(waypoints.len());
    let sample = |world: &W, next: &mut u64, traj: &mut Vec<[f64; 4]>| {
        while world.now_ns() >= *next {
            let p = world.pose();
            traj.push([world.now_ns() as f64 * 1e-9, p.x, p.y, p.yaw_rad]);
            *next += traj_period_ns;
        }
    };
    sample(world, &mut next_traj_ns, &mut trajectory);
    for wp in waypoints {
        let sent_ns = world.now_ns();
        let accepted = world.send_waypoint(*wp);
        let plans_at_send = world.controller_status().plans;
        let timeout_ns = (options.timeout_s * 1e9) as u64;
        let rest_ns = (options.rest_s * 1e9) as u64;
        let mut still_since: Option<u64> = None;
        let mut moved = false;
        let mut driven_m = 0.0;
        let mut reversed_m = 0.0;
        let mut first_motion_ns: Option<u64> = None;
        let mut min_scale: Option<f64> = None;
        let mut last_plans = plans_at_send;
        let mut prev = world.pose();
        let end = loop {
            world.step();
            observe(world);
            sample(world, &mut next_traj_ns, &mut trajectory);
            let now = world.now_ns();
            let pose = world.pose();
            let step_m = pose.xy().distance(prev.xy());
            driven_m += step_m;
            let cmd = world.command();
            if cmd.speed_mps < 0.0 {
                reversed_m += step_m;
            }
            prev = pose;
            let status = world.controller_status();
            if status.plans != last_plans {
                last_plans = status.plans;
                if status.path_found && status.speed_setpoint > 0.0 {
                    min_scale = Some(
                        min_scale.map_or(status.path_scale, |s: f64| s.min(status.path_scale)),
                    );
                }
            }
            if cmd.speed_mps != 0.0 && first_motion_ns.is_none() {
                first_motion_ns = Some(now);
            }
            let still = cmd.speed_mps.abs() < options.rest_speed_mps
                && cmd.yaw_rate_rps.abs() < options.rest_yaw_rate_rps;
            if !still {
                moved = true;
            }
            if still && (moved || status.reached) {
                let since = *still_since.get_or_insert(now);
                if now - since >= rest_ns {
                    break (
                        if !accepted {
                            Outcome::Dropped
                        } else if status.reached {
                            Outcome::Reached
                        } else {
                            Outcome::StoppedShort
                        },
                        since,
                    );
                }
            } else {
                still_since = None;
            }
            if now - sent_ns >= timeout_ns {
                break (
                    if accepted {
                        Outcome::TimedOut
                    } else {
                        Outcome::Dropped
                    },
                    now,
                );
            }
        };
        let pose = world.pose();
        let status = world.controller_status();
        reports.push(WaypointReport {
            request: [wp.x, wp.y],
            outcome: end.0,
            rest_pose: RestPose {
                x: pose.x,
                y: pose.y,
                yaw_rad: pose.yaw_rad,
            },
            sent_s: sent_ns as f64 * 1e-9,
            time_s: (end.1 - sent_ns) as f64 * 1e-9,
            distance_to_request_m: pose.xy().distance(Vec2::new(wp.x, wp.y)),
            driven_m,
            reversed_m,
            time_to_first_motion_s: first_motion_ns.map(|t| (t - sent_ns) as f64 * 1e-9),
            min_path_scale: min_scale,
            final_target: status.target.map(|t| [t.x, t.y]),
        });
    }
    DriveReport {
        waypoints: reports,
        trajectory,
    }
}

/// Parse `"x,y;x,y"` into Pose2D requests (theta 0: the converter ignores it).
pub fn parse_waypoints(text: &str) -> Result<Vec<Pose2D>, String> {
    text.split(';')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|pair| {
            let mut it = pair.split(',').map(str::trim);
            let (Some(x), Some(y), None) = (it.next(), it.next(), it.next()) else {
                return Err(format!("waypoint {pair:?}: expected \"x,y\""));
            };
            let x: f64 = x
                .parse()
                .map_err(|e| format!("waypoint {pair:?}: x: {e}"))?;
            let y: f64 = y
                .parse()
                .map_err(|e| format!("waypoint {pair:?}: y: {e}"))?;
            if !x.is_finite() || !y.is_finite() {
                return Err(format!("waypoint {pair:?}: not finite"));
            }
            Ok(Pose2D { x, y, theta: 0.0 })
        })
        .collect()
}

/// Arguments of `sim drive`.
#[derive(clap::Args, Debug)]
pub struct DriveArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
    /// Waypoints "x,y;x,y" in the map frame, sent one after another.
    #[arg(long)]
    pub waypoints: String,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Draw the trajectory top-down into this PNG.
    #[arg(long)]
    pub png: Option<std::path::PathBuf>,
    /// Give up on a waypoint after this many seconds of platform time.
    #[arg(long, default_value_t = 60.0)]
    pub timeout_s: f64,
    /// Seed of the simulated sensors.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl DriveWorld for SimWorld {
    fn now_ns(&self) -> u64 {
        SimWorld::now_ns(self)
    }
    fn pose(&self) -> Pose {
        SimWorld::pose(self)
    }
    fn send_waypoint(&mut self, waypoint: Pose2D) -> bool {
        // The world drops non-finite requests before the controller sees them.
        if !(waypoint.x.is_finite() && waypoint.y.is_finite() && waypoint.theta.is_finite()) {
            SimWorld::send_waypoint(self, waypoint);
            return false;
        }
        let before = self.controller().status().dropped_waypoints;
        SimWorld::send_waypoint(self, waypoint);
        self.controller().status().dropped_waypoints == before
    }
    fn step(&mut self) {
        SimWorld::step(self, CONTROLLER_PERIOD_NS);
    }
    fn controller_status(&self) -> ControllerStatus {
        self.controller().status()
    }
    fn command(&self) -> Command {
        SimWorld::command(self)
    }
}

/// A world that keeps no frames for a drain: the drive loop reads the world directly.
fn quiet_world(scene: Scene, seed: u64) -> SimWorld {
    SimWorld::new(
        scene,
        WorldParams {
            seed,
            keep: KeptFrames {
                odometry: false,
                scans: false,
                terrain: false,
                traversable: false,
            },
            ..WorldParams::default()
        },
    )
}

/// What `sim drive --json` prints: the drive report plus the scene, seed and collision count.
#[derive(Debug, Serialize)]
struct DriveOutput<'a> {
    scene: &'a str,
    seed: u64,
    /// 10 ms steps at which the robot's centre was inside an obstacle box (0 on a sound run).
    collisions: u64,
    #[serde(flatten)]
    report: &'a DriveReport,
}

pub fn run(args: &DriveArgs) -> anyhow::Result<()> {
    let waypoints = parse_waypoints(&args.waypoints).map_err(anyhow::Error::msg)?;
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        anyhow::bail!("--timeout-s must be a positive number of seconds");
    }
    let scene = super::scene_io::load_scene(&args.scene)?;
    let mut world = quiet_world(scene.clone(), args.seed);
    let options = DriveOptions {
        timeout_s: args.timeout_s,
        ..DriveOptions::default()
    };
    let mut collisions = 0u64;
    let report = drive_waypoints(&mut world, &waypoints, &options, |w| {
        if let Some(hit) = w.robot_inside_obstacle() {
            if collisions == 0 {
                tracing::warn!(%hit, "robot centre inside an obstacle");
            }
            collisions += 1;
        }
    });
    for (i, w) in report.waypoints.iter().enumerate() {
        tracing::info!(
            waypoint = i,
            x = w.request[0],
            y = w.request[1],
            outcome = ?w.outcome,
            rest_x = w.rest_pose.x,
            rest_y = w.rest_pose.y,
            time_s = w.time_s,
            "waypoint done"
        );
    }
    if let Some(png) = &args.png {
        let overlay = TopdownOverlay {
            traversable: Some(super::traversable::points_xy(world.traversable())),
            trajectory: report
                .trajectory
                .iter()
                .map(|r| Vec2::new(r[1], r[2]))
                .collect(),
            waypoints: waypoints.iter().map(|w| Vec2::new(w.x, w.y)).collect(),
            rest_poses: report
                .waypoints
                .iter()
                .map(|w| Vec2::new(w.rest_pose.x, w.rest_pose.y))
                .collect(),
            ..TopdownOverlay::default()
        };
        super::topdown::draw(&scene, &overlay)
            .save(png)
            .map_err(|e| anyhow::anyhow!("{}: {e}", png.display()))?;
    }
    let output = DriveOutput {
        scene: &scene.name,
        seed: args.seed,
        collisions,
        report: &report,
    };
    if args.json {
        println!("{}", serde_json::to_string(&output)?);
    } else {
        for w in &report.waypoints {
            println!(
                "({:.2}, {:.2}) -> {:?} at ({:.2}, {:.2}) yaw {:.0} deg after {:.1} s, {:.2} m from the request",
                w.request[0],
                w.request[1],
                w.outcome,
                w.rest_pose.x,
                w.rest_pose.y,
                w.rest_pose.yaw_rad.to_degrees(),
                w.time_s,
                w.distance_to_request_m
            );
        }
    }
    Ok(())
}

/// Figures of one benchmark episode ([`bench_episode`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeFigures {
    /// Wall time of the whole episode, seconds (the only wall-clock figure; it changes no output).
    pub wall_s: f64,
    /// Wall time spent rendering, seconds.
    pub render_wall_s: f64,
    /// Platform time simulated, seconds (600).
    pub platform_s: f64,
    /// Waypoints sent.
    pub waypoints: usize,
    pub reached: usize,
    pub stopped_short: usize,
    pub timed_out: usize,
    pub dropped: usize,
    /// Camera renders (one per 2 Hz tick while the robot moved).
    pub renders: usize,
    /// Distance driven, metres.
    pub driven_m: f64,
    /// Local-planner runs (one per terrain map after the first waypoint).
    pub plans: u64,
    /// 10 ms steps with the robot's centre inside an obstacle box.
    pub collisions: u64,
}

/// Platform length of the benchmark episode: the challenge's 10-minute limit per question.
pub const EPISODE_NS: u64 = 600_000_000_000;
/// Waypoints per benchmark episode.
pub const EPISODE_WAYPOINTS: usize = 20;
/// The benchmark's perception tick: one camera render per 0.5 s while the robot moves.
pub const RENDER_PERIOD_NS: u64 = 500_000_000;

/// One simulated 10-minute episode on `scene`: 20 waypoints drawn from the traversable area with
/// `seed` (each 1.5 to 6 m from the previous one when such a point exists), each given an equal
/// share of the episode; a camera render at every 2 Hz tick while the robot moves; then idle
/// stepping to the full 600 s. Returns the figures, wall time included.
pub fn bench_episode(scene: &Scene, seed: u64) -> EpisodeFigures {
    let started = std::time::Instant::now();
    let mut world = quiet_world(scene.clone(), seed);
    let area = super::traversable::points_xy(world.traversable());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut waypoints = Vec::with_capacity(EPISODE_WAYPOINTS);
    let mut from = world.pose().xy();
    for _ in 0..EPISODE_WAYPOINTS {
        let near: Vec<Vec2> = area
            .iter()
            .copied()
            .filter(|p| (1.5..=6.0).contains(&p.distance(from)))
            .collect();
        let pool = if near.is_empty() { &area } else { &near };
        let Some(&p) = pool.get(rng.random_range(0..pool.len().max(1))) else {
            break;
        };
        waypoints.push(Pose2D {
            x: p.x,
            y: p.y,
            theta: 0.0,
        });
        from = p;
    }
    let options = DriveOptions {
        timeout_s: EPISODE_NS as f64 * 1e-9 / EPISODE_WAYPOINTS as f64,
        ..DriveOptions::default()
    };
    let mut renders = 0usize;
    let mut render_wall_s = 0.0;
    let mut collisions = 0u64;
    let mut next_render_ns = 0u64;
    let report = drive_waypoints(&mut world, &waypoints, &options, |w| {
        if w.robot_inside_obstacle().is_some() {
            collisions += 1;
        }
        let now = DriveWorld::now_ns(w);
        if now >= next_render_ns {
            next_render_ns = now + RENDER_PERIOD_NS;
            let c = DriveWorld::command(w);
            if c.speed_mps != 0.0 || c.yaw_rate_rps != 0.0 {
                let t = std::time::Instant::now();
                std::hint::black_box(w.render_camera());
                render_wall_s += t.elapsed().as_secs_f64();
                renders += 1;
            }
        }
    });
    if world.now_ns() < EPISODE_NS {
        world.step_until(EPISODE_NS);
    }
    let count = |o: Outcome| report.waypoints.iter().filter(|w| w.outcome == o).count();
    EpisodeFigures {
        wall_s: started.elapsed().as_secs_f64(),
        render_wall_s,
        platform_s: world.now_ns() as f64 * 1e-9,
        waypoints: report.waypoints.len(),
        reached: count(Outcome::Reached),
        stopped_short: count(Outcome::StoppedShort),
        timed_out: count(Outcome::TimedOut),
        dropped: count(Outcome::Dropped),
        renders,
        driven_m: report.waypoints.iter().map(|w| w.driven_m).sum(),
        plans: world.controller().status().plans,
        collisions,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waypoints_parse_and_reject_garbage() {
        let w = parse_waypoints("1,2; -3.5 , 4;").unwrap();
        assert_eq!(w.len(), 2);
        assert_eq!((w[1].x, w[1].y), (-3.5, 4.0));
        assert!(parse_waypoints("1,2,3").is_err());
        assert!(parse_waypoints("1;2").is_err());
        assert!(parse_waypoints("a,2").is_err());
        assert!(parse_waypoints("nan,2").is_err());
    }
}
