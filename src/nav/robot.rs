//! The robot as the navigator holds it: the platform at the edge, what the server believes of it
//! (`WorldState`), the 2 Hz perception process folded in as platform time passes, the controller
//! model and the trace. It is the [`Vehicle`] the motion executors drive.

use serde_json::json;

use crate::contract::{Platform, PlatformError, Pose2D, SensorFrame, SensorPayload};
use crate::motion::executor::Vehicle;
use crate::motion::model::ControllerModel;
use crate::perception::builder::Perception;
use crate::perception::faces::FaceParams;
use crate::perception::size_prior::SizePriors;
use crate::world::state::WorldState;

use super::trace::Trace;

/// The platform and everything kept current from it.
pub(super) struct Robot {
    pub(super) platform: Box<dyn Platform>,
    pub(super) world: WorldState,
    pub(super) model: Box<dyn ControllerModel>,
    pub(super) trace: Option<Trace>,
    /// The 2 Hz perception process, when the platform has a detector.
    pub(super) perception: Option<Perception>,
    pub(super) priors: SizePriors,
    /// How the panorama is cut into faces (`[faces]`).
    pub(super) face_params: FaceParams,
    /// Camera height above the sensor (m, `[lift]`).
    pub(super) camera_offset_z_m: f64,
}

/// The trace's rounding of poses (mm, mrad): it is compared byte for byte between runs.
fn round(v: f64, k: f64) -> f64 {
    (v * k).round() / k
}

fn frame_kind(f: &SensorFrame) -> &'static str {
    match f.payload {
        SensorPayload::Image(_) => "image",
        SensorPayload::Scan(_) => "scan",
        SensorPayload::Terrain(_) => "terrain",
        SensorPayload::Traversable(_) => "traversable",
        SensorPayload::Odometry(_) => "odometry",
    }
}

impl Robot {
    pub(super) fn trace_event(&mut self, kind: &str, body: serde_json::Value) {
        let now = self.platform.now_ns();
        if let Some(t) = self.trace.as_mut() {
            t.event(kind, now, body);
        }
    }

    /// Fold every frame the platform has produced into the world state, then run the perception
    /// tick if one is due.
    pub(super) fn sync(&mut self) {
        let frames = self.platform.drain_frames();
        if let Some(t) = self.trace.as_mut() {
            // Odometry is many frames a second: trace the other kinds one by one, odometry as a count.
            let mut odometry = 0u64;
            for f in &frames {
                if matches!(f.payload, SensorPayload::Odometry(_)) {
                    odometry += 1;
                } else {
                    t.event("frame", f.stamp_ns, json!({ "type": frame_kind(f) }));
                }
            }
            if odometry > 0 {
                let last = frames
                    .iter()
                    .rev()
                    .find(|f| matches!(f.payload, SensorPayload::Odometry(_)));
                if let Some(f) = last {
                    let p = f.pose;
                    let pose = [
                        round(p.x, 1000.0),
                        round(p.y, 1000.0),
                        round(p.yaw_rad, 1000.0),
                    ];
                    t.event(
                        "frame",
                        f.stamp_ns,
                        json!({ "type": "odometry", "count": odometry, "pose": pose }),
                    );
                }
            }
        }
        for f in frames {
            self.world.ingest(f);
        }
        self.perceive_if_due();
    }

    /// Run the perception process's tick if one is due at the platform's time: capture the newest
    /// image and process it. In simulation the render happens now, so ticks are in lockstep with
    /// platform time; a live platform hands its latest frame (a stale one is skipped and counted).
    fn perceive_if_due(&mut self) {
        let now = self.platform.now_ns();
        let Some(p) = self.perception.as_mut() else {
            return;
        };
        if !p.take_tick(now) {
            return;
        }
        // The novel-viewpoint gate first, on odometry, so a robot standing still costs no render.
        let here = self.world.pose().map(|(_, q)| q.xy());
        if here.is_some_and(|h| p.too_close(h)) {
            p.stats.skipped_viewpoint += 1;
            return;
        }
        if let Some(frame) = self.platform.capture_image() {
            self.world.ingest(frame);
        }
        let Some(p) = self.perception.as_mut() else {
            return;
        };
        let before = p.stats;
        let report = p.tick(
            &mut self.world,
            &self.face_params,
            self.camera_offset_z_m,
            &self.priors,
        );
        let after = p.stats;
        if after.processed > before.processed {
            let observed: Vec<String> = report
                .observed
                .iter()
                .map(|(h, _, _)| h.to_string())
                .collect();
            let records = self.world.graph.len();
            self.trace_event(
                "perception",
                json!({
                    "observed": observed,
                    "minted": after.minted - before.minted,
                    "merged": after.merged - before.merged,
                    "records": records,
                }),
            );
        }
    }
}

impl Vehicle for Robot {
    fn now_ns(&self) -> u64 {
        self.platform.now_ns()
    }

    fn world(&self) -> &WorldState {
        &self.world
    }

    fn model(&self) -> &dyn ControllerModel {
        self.model.as_ref()
    }

    fn send_waypoint(&mut self, w: Pose2D) -> Result<(), PlatformError> {
        self.trace_event("pose2d", json!({ "x": w.x, "y": w.y, "theta": w.theta }));
        self.platform.send_waypoint(w)
    }

    fn pass(&mut self, duration_ns: u64) {
        self.platform.advance(duration_ns);
        self.sync();
    }

    fn sync(&mut self) {
        Robot::sync(self);
    }

    fn trace(&mut self, kind: &str, body: serde_json::Value) {
        self.trace_event(kind, body);
    }
}
