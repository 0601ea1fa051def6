//! The path follower: turns the latest `/path` into `/cmd_vel` at 100 Hz, as the challenge's
//! `pathFollower` does with its launch parameters (cmu-platform.md 2.3).
//!
//! The path is tracked relative to the pose at which it arrived. The heading error `dirDiff` to
//! the look-ahead point (0.5 m) sets the yaw rate `-3.0 dirDiff`, clamped to 60 deg/s; the speed
//! moves by `maxAccel / 100` = 0.015 m/s a cycle towards `maxSpeed * joySpeed` only while
//! |dirDiff| < 0.1 rad and the look-ahead point is more than 0.1 m away, else it decays: the robot
//! rotates in place until aligned, then drives. Two-way drive switches to reverse when
//! |dirDiff| > 90 degrees (and back), no sooner than 1 s after the last switch. Within 0.75 m of the
//! path's end the speed is scaled by `endDis / 0.75`. A path of one point stops the robot.
//! `/cmd_vel` is published every second cycle (`pubSkipNum 1`); the command is held in between.

use std::f64::consts::PI;

use crate::geometry::{Pose, Vec2, wrap_angle};

use super::Command;

/// Path follower parameters; defaults are `local_planner.launch` (pathFollower node) of the challenge.
#[derive(Debug, Clone, PartialEq)]
pub struct FollowerParams {
    /// Control rate, Hz (the node's 100 Hz loop); one [`PathFollower::cycle`] is one period.
    pub rate_hz: f64,
    /// Publish `/cmd_vel` every (n + 1)-th cycle (`pubSkipNum 1`).
    pub pub_skip_num: u32,
    /// Drive backwards when the path lies behind (`twoWayDrive true`).
    pub two_way_drive: bool,
    /// Look-ahead distance, metres (`lookAheadDis 0.5`).
    pub look_ahead_m: f64,
    /// Yaw-rate gain while moving, 1/s (`yawRateGain 3.0`).
    pub yaw_rate_gain: f64,
    /// Yaw-rate gain when (almost) stopped, 1/s (`stopYawRateGain 3.0`).
    pub stop_yaw_rate_gain: f64,
    /// Yaw-rate limit, degrees/s (`maxYawRate 60.0`).
    pub max_yaw_rate_deg_s: f64,
    /// Top speed, m/s (`maxSpeed 1.0`).
    pub max_speed_mps: f64,
    /// Acceleration, m/s^2 (`maxAccel 1.5`): the speed moves by `max_accel / rate` a cycle.
    pub max_accel_mps2: f64,
    /// Least time between forward/reverse switches, seconds (`switchTimeThre 1.0`).
    pub switch_time_thre_s: f64,
    /// Speed builds up only while |dirDiff| is below this, radians (`dirDiffThre 0.1`).
    pub dir_diff_thre_rad: f64,
    /// Speed builds up only while the look-ahead point is farther than this, metres (`stopDisThre 0.1`).
    pub stop_dis_thre_m: f64,
    /// Slow down within this distance of the path's end, metres (`slowDwnDisThre 0.75`).
    pub slow_dwn_dis_thre_m: f64,
    /// Do not turn when at the goal (`noRotAtGoal false`).
    pub no_rot_at_goal: bool,
}

impl Default for FollowerParams {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            pub_skip_num: 1,
            two_way_drive: true,
            look_ahead_m: 0.5,
            yaw_rate_gain: 3.0,
            stop_yaw_rate_gain: 3.0,
            max_yaw_rate_deg_s: 60.0,
            max_speed_mps: 1.0,
            max_accel_mps2: 1.5,
            switch_time_thre_s: 1.0,
            dir_diff_thre_rad: 0.1,
            stop_dis_thre_m: 0.1,
            slow_dwn_dis_thre_m: 0.75,
            no_rot_at_goal: false,
        }
    }
}

/// Forward or reverse driving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DriveDirection {
    #[default]
    Forward,
    Reverse,
}

/// The follower's state.
#[derive(Debug, Clone)]
pub struct PathFollower {
    pub params: FollowerParams,
    /// Latest path in the vehicle frame of `path_pose`; `None` until the first path arrives.
    path: Option<Vec<Vec2>>,
    path_pose: Pose,
    path_point_id: usize,
    nav_fwd: bool,
    /// Platform time of the last direction switch; `None` = never (a switch is allowed at once).
    switch_ns: Option<u64>,
    /// `joySpeed`: `/speed / maxSpeed` in [0, 1]; 1 (autonomySpeed) until the first `/speed`.
    joy_speed: f64,
    /// The follower's own speed state, m/s (signed: negative in reverse).
    speed_mps: f64,
    yaw_rate_rps: f64,
    pub_skip_count: i64,
    published: Command,
    /// Heading error of the last cycle (after the reverse flip), radians.
    dir_diff_rad: f64,
}

impl PathFollower {
    pub fn new(params: FollowerParams) -> Self {
        Self {
            params,
            path: None,
            path_pose: Pose::default(),
            path_point_id: 0,
            nav_fwd: true,
            switch_ns: None,
            joy_speed: 1.0,
            speed_mps: 0.0,
            yaw_rate_rps: 0.0,
            pub_skip_count: 0,
            published: Command::default(),
            dir_diff_rad: 0.0,
        }
    }

    /// A new `/path` arrives while the robot is at `pose`.
    pub fn set_path(&mut self, path: Vec<Vec2>, pose: &Pose) {
        self.path = Some(path);
        self.path_pose = *pose;
        self.path_point_id = 0;
    }

    /// A `/speed` message.
    pub fn set_speed(&mut self, speed: f64) {
        if self.params.max_speed_mps > 0.0 {
            self.joy_speed = (speed / self.params.max_speed_mps).clamp(0.0, 1.0);
        }
    }

    pub fn direction(&self) -> DriveDirection {
        if self.nav_fwd {
            DriveDirection::Forward
        } else {
            DriveDirection::Reverse
        }
    }

    /// The follower's speed state, m/s (before the |v| <= 0.015 dead band of the output).
    pub fn speed_state_mps(&self) -> f64 {
        self.speed_mps
    }

    pub fn dir_diff_rad(&self) -> f64 {
        self.dir_diff_rad
    }

    /// The last published command (held between publications).
    pub fn command(&self) -> Command {
        self.published
    }

    /// One 100 Hz cycle at pose `pose` and platform time `now_ns`.
    pub fn cycle(&mut self, pose: &Pose, now_ns: u64) -> Command {
        let Some(path) = self.path.as_ref() else {
            return self.published;
        };
        let p = &self.params;
        let accel_step = p.max_accel_mps2 / p.rate_hz;
        let rec = self.path_pose;
        let rel = (pose.xy() - rec.xy()).rotated(-rec.yaw_rad);
        let n = path.len();
        let end = path.last().copied().unwrap_or_default();
        let end_dis = (end - rel).norm();
        while self.path_point_id + 1 < n && (path[self.path_point_id] - rel).norm() < p.look_ahead_m
        {
            self.path_point_id += 1;
        }
        let look = path.get(self.path_point_id).copied().unwrap_or_default() - rel;
        let dis = look.norm();
        let path_dir = look.y.atan2(look.x);
        let mut dir_diff = wrap_angle(pose.yaw_rad - rec.yaw_rad - path_dir);

        if p.two_way_drive {
            let may_switch = self
                .switch_ns
                .is_none_or(|t| now_ns.saturating_sub(t) as f64 * 1e-9 > p.switch_time_thre_s);
            if dir_diff.abs() > PI / 2.0 && self.nav_fwd && may_switch {
                self.nav_fwd = false;
                self.switch_ns = Some(now_ns);
            } else if dir_diff.abs() < PI / 2.0 && !self.nav_fwd && may_switch {
                self.nav_fwd = true;
                self.switch_ns = Some(now_ns);
            }
        }
        let mut joy_speed2 = p.max_speed_mps * self.joy_speed;
        if !self.nav_fwd {
            dir_diff = wrap_angle(dir_diff + PI);
            joy_speed2 = -joy_speed2;
        }
        self.dir_diff_rad = dir_diff;

        let gain = if self.speed_mps.abs() < 2.0 * accel_step {
            p.stop_yaw_rate_gain
        } else {
            p.yaw_rate_gain
        };
        let max_yaw = p.max_yaw_rate_deg_s.to_radians();
        let mut yaw_rate = (-gain * dir_diff).clamp(-max_yaw, max_yaw);
        if n <= 1 || (dis < p.stop_dis_thre_m && p.no_rot_at_goal) {
            yaw_rate = 0.0;
        }
        if n <= 1 {
            joy_speed2 = 0.0;
        } else if end_dis / p.slow_dwn_dis_thre_m < self.joy_speed {
            joy_speed2 *= end_dis / p.slow_dwn_dis_thre_m;
        }
        if dir_diff.abs() < p.dir_diff_thre_rad && dis > p.stop_dis_thre_m {
            if self.speed_mps < joy_speed2 {
                self.speed_mps += accel_step;
            } else if self.speed_mps > joy_speed2 {
                self.speed_mps -= accel_step;
            }
        } else if self.speed_mps > 0.0 {
            self.speed_mps -= accel_step;
        } else if self.speed_mps < 0.0 {
            self.speed_mps += accel_step;
        }
        self.yaw_rate_rps = yaw_rate;

        self.pub_skip_count -= 1;
        if self.pub_skip_count < 0 {
            let speed = if self.speed_mps.abs() <= accel_step {
                0.0
            } else {
                self.speed_mps
            };
            self.published = Command {
                speed_mps: speed,
                yaw_rate_rps: self.yaw_rate_rps,
            };
            self.pub_skip_count = i64::from(p.pub_skip_num);
        }
        self.published
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CYCLE_NS: u64 = 10_000_000;

    /// Integrate a unicycle at the follower's rate (enough for unit tests of the follower alone).
    fn run(f: &mut PathFollower, pose: &mut Pose, from_ns: u64, cycles: u64) -> Vec<Command> {
        let mut out = Vec::new();
        for k in 0..cycles {
            let c = f.cycle(pose, from_ns + k * CYCLE_NS);
            pose.yaw_rad = wrap_angle(pose.yaw_rad + c.yaw_rate_rps * 0.01);
            pose.x += c.speed_mps * pose.yaw_rad.cos() * 0.01;
            pose.y += c.speed_mps * pose.yaw_rad.sin() * 0.01;
            out.push(c);
        }
        out
    }

    fn straight(len_m: f64) -> Vec<Vec2> {
        (0..=100)
            .map(|i| Vec2::new(len_m * i as f64 / 100.0, 0.0))
            .collect()
    }

    #[test]
    fn no_path_no_motion_and_single_point_stops() {
        let mut f = PathFollower::new(FollowerParams::default());
        let mut pose = Pose::default();
        assert!(
            run(&mut f, &mut pose, 0, 10)
                .iter()
                .all(|c| *c == Command::default())
        );
        f.set_path(vec![Vec2::new(0.0, 0.0)], &pose);
        assert!(
            run(&mut f, &mut pose, 0, 10)
                .iter()
                .all(|c| *c == Command::default())
        );
    }

    #[test]
    fn accelerates_at_0015_per_cycle_and_publishes_every_second_cycle() {
        let mut f = PathFollower::new(FollowerParams::default());
        let mut pose = Pose::default();
        f.set_path(straight(10.0), &pose);
        let cmds = run(&mut f, &mut pose, 0, 40);
        // The dead band hides the first step; cycle 0 publishes, cycle 1 holds, cycle 2 publishes.
        assert_eq!(cmds[0].speed_mps, 0.0);
        assert_eq!(cmds[2].speed_mps, cmds[3].speed_mps);
        assert!(
            (cmds[2].speed_mps - 0.045).abs() < 1e-9,
            "{}",
            cmds[2].speed_mps
        );
        assert!(
            (cmds[38].speed_mps - 0.585).abs() < 1e-9,
            "{}",
            cmds[38].speed_mps
        );
    }

    #[test]
    fn path_to_the_side_is_turned_to_in_place_first() {
        let mut f = PathFollower::new(FollowerParams::default());
        let mut pose = Pose::default();
        let side: Vec<Vec2> = (0..=100)
            .map(|i| Vec2::new(0.0, 0.0) + Vec2::new(1.0, 0.0).rotated(1.0) * (i as f64 / 50.0))
            .collect();
        f.set_path(side, &pose);
        let cmds = run(&mut f, &mut pose, 0, 60);
        // 57 degrees to the left: full yaw rate (60 deg/s, positive = left), no speed yet.
        assert!((cmds[0].yaw_rate_rps - 60f64.to_radians()).abs() < 1e-9);
        assert!(cmds.iter().all(|c| c.speed_mps == 0.0));
        assert!(pose.yaw_rad > 0.5);
    }

    #[test]
    fn path_behind_is_driven_in_reverse() {
        let mut f = PathFollower::new(FollowerParams::default());
        let mut pose = Pose::default();
        let back: Vec<Vec2> = (0..=100)
            .map(|i| Vec2::new(-2.0 * i as f64 / 100.0, 0.0))
            .collect();
        f.set_path(back, &pose);
        let cmds = run(&mut f, &mut pose, 0, 100);
        assert_eq!(f.direction(), DriveDirection::Reverse);
        assert!(cmds[99].speed_mps < -0.5, "{}", cmds[99].speed_mps);
        assert!(pose.x < -0.2);
        assert!(
            pose.yaw_rad.abs() < 1e-9,
            "no turn needed: the path is straight behind"
        );
    }

    #[test]
    fn direction_switch_waits_one_second() {
        let mut f = PathFollower::new(FollowerParams::default());
        let mut pose = Pose::default();
        let back: Vec<Vec2> = (0..=100)
            .map(|i| Vec2::new(-2.0 * i as f64 / 100.0, 0.0))
            .collect();
        f.set_path(back, &pose);
        run(&mut f, &mut pose, 0, 1);
        assert_eq!(f.direction(), DriveDirection::Reverse);
        // A path ahead 0.5 s later: still reverse (hysteresis), so it is treated as behind.
        f.set_path(straight(2.0), &pose);
        run(&mut f, &mut pose, 50 * CYCLE_NS, 1);
        assert_eq!(f.direction(), DriveDirection::Reverse);
        run(&mut f, &mut pose, 102 * CYCLE_NS, 1);
        assert_eq!(f.direction(), DriveDirection::Forward);
    }

    #[test]
    fn slows_down_near_the_end_of_the_path() {
        let mut f = PathFollower::new(FollowerParams::default());
        let mut pose = Pose::default();
        f.set_path(straight(0.3), &pose);
        let cmds = run(&mut f, &mut pose, 0, 200);
        let top = cmds.iter().map(|c| c.speed_mps).fold(0.0, f64::max);
        // The end 0.3 m away caps the target speed at 0.4 m/s, falling as the end nears.
        assert!(top < 0.4, "{top}");
        assert!(pose.x > 0.15 && pose.x < 0.3 + 0.02, "{}", pose.x);
    }
}
