//! The CMU path follower's dynamics, for the model's rollout (cmu-platform.md 2.3): it steers for
//! a look-ahead point on the chosen path at `yawRateGain` x the heading error up to `maxYawRate`,
//! builds speed only when aligned within `dirDiffThre`, accelerates at `maxAccel` to `maxSpeed`,
//! slows near the path's end and drives backwards for a path behind (`twoWayDrive`). Written from
//! the platform facts; it shares no code with `sim::controller` (invariant 6).

use crate::geometry::{Vec2, wrap_angle};
use crate::motion::params::MotionParams;

/// The path follower's state in the rollout (cmu-platform.md 2.3): pose, signed speed, drive
/// direction, the time since its last forward/reverse switch.
#[derive(Debug, Clone, Copy)]
pub(super) struct Follower {
    pub(super) p: Vec2,
    pub(super) yaw_rad: f64,
    speed_mps: f64,
    forward: bool,
    since_switch_s: f64,
}

impl Follower {
    pub(super) fn new(p: Vec2, yaw_rad: f64) -> Self {
        // At rest for longer than the switch time (the drive before ended still).
        Self {
            p,
            yaw_rad,
            speed_mps: 0.0,
            forward: true,
            since_switch_s: f64::INFINITY,
        }
    }

    fn accel_step(m: &MotionParams) -> f64 {
        m.max_accel_mps2 * m.follower_period_s
    }

    /// Integrate one control period with speed state and yaw rate.
    fn integrate(&mut self, yaw_rate_rps: f64, m: &MotionParams) {
        let dt = m.follower_period_s;
        // Speeds within one acceleration step are output as 0.
        let v = if self.speed_mps.abs() <= Self::accel_step(m) {
            0.0
        } else {
            self.speed_mps
        };
        self.p = self.p + Vec2::new(self.yaw_rad.cos(), self.yaw_rad.sin()) * (v * dt);
        self.yaw_rad = wrap_angle(self.yaw_rad + yaw_rate_rps * dt);
        self.since_switch_s += dt;
    }

    /// Decelerate to a stop without turning (a one-point path, or `/speed` 0 after arrival).
    pub(super) fn coast(&mut self, m: &MotionParams) {
        let step = Self::accel_step(m);
        for _ in 0..1000 {
            if self.speed_mps.abs() <= step {
                self.speed_mps = 0.0;
                return;
            }
            self.speed_mps -= step * self.speed_mps.signum();
            self.integrate(0.0, m);
        }
    }

    /// Track `pts` (map frame, from the robot's position when planned) for `substeps` periods.
    pub(super) fn follow(&mut self, pts: &[Vec2], substeps: usize, m: &MotionParams) {
        use std::f64::consts::{FRAC_PI_2, PI};
        let step = Self::accel_step(m);
        let max_yaw = m.max_yaw_rate_deg_s.to_radians();
        let end = pts.last().copied().unwrap_or(self.p);
        let mut id = 0usize;
        for _ in 0..substeps {
            if pts.len() <= 1 {
                self.coast(m);
                return;
            }
            while id + 1 < pts.len() && pts[id].distance(self.p) < m.look_ahead_m {
                id += 1;
            }
            let look = pts[id] - self.p;
            let dis = look.norm();
            let mut dir_diff = wrap_angle(self.yaw_rad - look.angle());
            let may_switch = self.since_switch_s > m.switch_time_thre_s;
            if may_switch && self.forward == (dir_diff.abs() > FRAC_PI_2) {
                self.forward = !self.forward;
                self.since_switch_s = 0.0;
            }
            let mut top = m.max_speed_mps;
            if !self.forward {
                dir_diff = wrap_angle(dir_diff + PI);
                top = -top;
            }
            let end_ratio = end.distance(self.p) / m.slow_dwn_dis_thre_m.max(1e-6);
            if end_ratio < 1.0 {
                top *= end_ratio;
            }
            if dir_diff.abs() < m.dir_diff_thre_rad && dis > m.stop_dis_thre_m {
                if self.speed_mps < top {
                    self.speed_mps += step;
                } else if self.speed_mps > top {
                    self.speed_mps -= step;
                }
            } else if self.speed_mps.abs() > 0.0 {
                self.speed_mps -= step.min(self.speed_mps.abs()) * self.speed_mps.signum();
            }
            let yaw_rate = (-m.yaw_rate_gain * dir_diff).clamp(-max_yaw, max_yaw);
            self.integrate(yaw_rate, m);
        }
    }
}

/// One cycle of turning in place towards a heading `diff_rad` off `yaw_rad` (held fixed in the map
/// over the cycle): the follower's yaw rate, `yawRateGain` x the error up to `maxYawRate`,
/// integrated over its control periods.
pub(super) fn turn_in_place(yaw_rad: f64, diff_rad: f64, m: &MotionParams) -> f64 {
    let max_yaw = m.max_yaw_rate_deg_s.to_radians();
    let dt = m.follower_period_s.max(1e-4);
    let periods = (m.rollout_cycle_s / dt).round().max(1.0) as usize;
    let mut left = diff_rad;
    for _ in 0..periods {
        left -= (m.yaw_rate_gain * left).clamp(-max_yaw, max_yaw) * dt;
    }
    wrap_angle(yaw_rad + diff_rad - left)
}
