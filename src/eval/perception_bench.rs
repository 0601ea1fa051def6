//! The perception tick's own cost for `bench` (issue #5): one frame through faces, mask lifts on
//! the recent sweeps and fusion into the graph, with the detector's answers replayed so that no
//! model inference is timed. Wall-clock medians on this machine: compare ratios only.

use std::time::Instant;

use serde_json::json;

use crate::config::Config;
use crate::contract::{Detection, Detector, DetectorError, Image, SensorPayload};
use crate::perception::builder::Perception;
use crate::perception::faces::FaceParams;
use crate::perception::size_prior::SizePriors;
use crate::perception::vocab::NormalisedMatcher;
use crate::sim::detector::{PaletteDetector, PaletteDetectorParams};
use crate::sim::scene::Scene;
use crate::sim::world::{SimWorld, WorldParams};
use crate::world::state::{StampedImage, StateParams, WorldState};

/// Answers recorded from another detector, replayed face by face.
struct Replay {
    faces: Vec<Vec<Detection>>,
    next: usize,
}

impl Detector for Replay {
    fn name(&self) -> &str {
        "replay"
    }
    fn vocabulary(&self) -> Vec<String> {
        Vec::new()
    }
    fn vocabulary_fixed(&self) -> bool {
        false
    }
    fn set_vocabulary(&mut self, _classes: &[String]) -> Result<(), DetectorError> {
        Ok(())
    }
    fn detect(
        &mut self,
        _image: &Image,
        _stamp_ns: u64,
        _min: f64,
    ) -> Result<Vec<Detection>, DetectorError> {
        let out = self
            .faces
            .get(self.next % self.faces.len().max(1))
            .cloned()
            .unwrap_or_default();
        self.next += 1;
        Ok(out)
    }
}

/// Median milliseconds of one perception frame on `scene` from its spawn, with the number of
/// detections per frame and of sweep points it lifted against.
pub fn perception_tick(scene: &Scene, reps: usize) -> anyhow::Result<serde_json::Value> {
    let config = Config::default();
    let mut world = SimWorld::new(scene.clone(), WorldParams::default());
    world.step(1_000_000_000);
    let mut state = WorldState::new(StateParams::default());
    let mut scan_points = 0usize;
    for f in world.drain_frames() {
        if let SensorPayload::Scan(s) = &f.payload {
            scan_points = s.points.len();
        }
        state.ingest(f);
    }
    state.ingest(world.render_camera());
    let Some(img): Option<StampedImage> = state.image.clone() else {
        anyhow::bail!("no camera frame");
    };
    let fp = FaceParams {
        count: config.faces.count,
        fov_rad: config.faces.fov_deg.to_radians(),
        size_px: config.faces.size_px,
    };
    // Record the palette detector's answers (exact: every visible object in the vocabulary).
    let mut palette = PaletteDetector::new(
        scene,
        std::sync::Arc::new(NormalisedMatcher),
        PaletteDetectorParams::exact(),
        0,
    );
    palette.set_vocabulary(&crate::perception::vocab::prior_classes())?;
    let mut recorded = Vec::new();
    for face in crate::perception::faces::faces(&img.image, &fp)? {
        let image = Image {
            width: face.width(),
            height: face.height(),
            rgb: face.rgb.clone(),
        };
        recorded.push(palette.detect(&image, img.stamp_ns, 0.0)?);
    }
    let detections: usize = recorded.iter().map(Vec::len).sum();
    let mut p = Perception::new(
        Box::new(Replay {
            faces: recorded,
            next: 0,
        }),
        config.perception.params(&config.lift),
    )?;
    let priors = SizePriors::builtin();
    let cam_z = config.lift.camera_offset_z_m;
    let mut times = Vec::with_capacity(reps);
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        p.process(&mut state, &img, &fp, cam_z, &priors, None);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    Ok(json!({
        "perception_tick_ms": times[times.len() / 2],
        "detections": detections,
        "sweep_points": scan_points,
        "records": state.graph.len(),
    }))
}
