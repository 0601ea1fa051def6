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

/// Fewest detections and sweep points the timed frame should carry (issue #5: "30 detections on a
/// full panorama and a 30k-point scan").
pub const TARGET_DETECTIONS: usize = 30;
pub const TARGET_SWEEP_POINTS: usize = 30_000;
/// Viewpoints tried for the busiest panorama (evenly strided over the traversable area).
const VIEWPOINTS: usize = 24;

/// Median milliseconds of one perception frame on `scene`, at the viewpoint (of [`VIEWPOINTS`]
/// tried) whose panorama holds the most detections with every scene class in the vocabulary, after
/// 2 s of platform time standing there. Reports the detections, the points of the newest sweep
/// (against [`TARGET_SWEEP_POINTS`]) and of the voxel map the lift uses (the sweep window's).
pub fn perception_tick(scene: &Scene, reps: usize) -> anyhow::Result<serde_json::Value> {
    let config = Config::default();
    let fp = FaceParams {
        count: config.faces.count,
        fov_rad: config.faces.fov_rad,
        size_px: config.faces.size_px,
    };
    // The traversable area once, so each viewpoint's world starts at once.
    let mut scene = scene.clone();
    let base = SimWorld::new(scene.clone(), WorldParams::default());
    let area = crate::sim::traversable::points_xy(base.traversable());
    scene.traversable = Some(area.iter().map(|p| [p.x, p.y]).collect());
    // Every class of the scene, as if expand_vocab had named them: the busiest panorama.
    let mut vocabulary = crate::perception::vocab::prior_classes();
    for o in &scene.objects {
        if !vocabulary.contains(&o.label) {
            vocabulary.push(o.label.clone());
        }
    }
    let mut palette = PaletteDetector::new(
        &scene,
        std::sync::Arc::new(NormalisedMatcher),
        PaletteDetectorParams::exact(),
        0,
    );
    palette.set_vocabulary(&vocabulary)?;
    let stride = (area.len() / VIEWPOINTS).max(1);
    let mut best: Option<(usize, crate::geometry::Vec2)> = None;
    for p in area.iter().step_by(stride) {
        let mut sc = scene.clone();
        sc.spawn.x = p.x;
        sc.spawn.y = p.y;
        let world = SimWorld::new(sc, WorldParams::default());
        let crate::contract::SensorPayload::Image(pano) = world.render_camera().payload else {
            continue;
        };
        let mut n = 0;
        for face in crate::perception::faces::faces(&pano, &fp)? {
            let image = Image {
                width: face.width(),
                height: face.height(),
                rgb: face.rgb.clone(),
            };
            n += palette.detect(&image, 0, 0.0)?.len();
        }
        if best.is_none_or(|(m, _)| n > m) {
            best = Some((n, *p));
        }
    }
    let Some((_, at)) = best else {
        anyhow::bail!("no viewpoint rendered");
    };
    scene.spawn.x = at.x;
    scene.spawn.y = at.y;
    let mut world = SimWorld::new(scene.clone(), WorldParams::default());
    let mut state = WorldState::new(StateParams::default());
    let window_ns = (config.perception.sweep_window_s * 1e9) as u64;
    // Two seconds of platform time: the window's sweeps are all in (the robot stands still).
    world.step(2_000_000_000);
    let mut sweep_points = 0usize;
    for f in world.drain_frames() {
        if let SensorPayload::Scan(s) = &f.payload {
            sweep_points = s.points.len();
        }
        state.ingest(f);
    }
    let now = world.now_ns();
    let window_points = state.sweeps_map(now.saturating_sub(window_ns), now).len();
    state.ingest(world.render_camera());
    let Some(img): Option<StampedImage> = state.image.clone() else {
        anyhow::bail!("no camera frame");
    };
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
        config.perception_params(),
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
        "target_detections": TARGET_DETECTIONS,
        "sweep_points": sweep_points,
        "target_sweep_points": TARGET_SWEEP_POINTS,
        "window_points": window_points,
        "viewpoint": [at.x, at.y],
        "records": state.graph.len(),
    }))
}
