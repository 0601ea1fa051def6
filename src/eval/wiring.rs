//! Building a navigator on the embedded simulator: the platform, the palette detector behind the
//! perception process, and one label matcher shared by the detector and the server (the detector
//! honours the vocabulary through the same definition the server places classes with). Used by
//! `serve --sim`, the demo, benchmarks and the tests that run episodes in process.

use crate::config::Config;
use crate::contract::{Platform, SharedMatcher};
use crate::motion::model::ControllerModel;
use crate::nav::Navigator;
use crate::nav::trace::Trace;
use crate::perception::builder::Perception;
use crate::perception::matcher::choose_matcher;
use crate::platform::RosParams;
use crate::platform::record::{Recorder, RecordingPlatform};
use crate::sim::detector::{PaletteDetector, PaletteDetectorParams};
use crate::sim::platform::SimPlatform;
use crate::sim::scene::Scene;
use crate::sim::world::{SimWorld, WorldParams};

/// How to build a simulated session.
pub struct SimSession {
    pub seed: u64,
    /// The palette detector's imperfections (`PaletteDetectorParams::exact()` turns them off).
    pub detector: PaletteDetectorParams,
    pub world: WorldParams,
    pub trace: Option<Trace>,
    /// The matcher; `None`: [`choose_matcher`] on the config's matcher settings (its model files
    /// as the config names them: `serve` fills them from the environment first).
    pub matcher: Option<SharedMatcher>,
    /// Record what crosses the platform boundary (`serve --sim --record`), with the topic names
    /// and frames of `[ros]`.
    pub recorder: Option<(Recorder, RosParams)>,
}

impl SimSession {
    pub fn new(seed: u64) -> Self {
        SimSession {
            seed,
            detector: PaletteDetectorParams::default(),
            world: WorldParams {
                seed,
                ..WorldParams::default()
            },
            trace: None,
            matcher: None,
            recorder: None,
        }
    }

    /// The navigator, with the perception process when `[perception] enabled`.
    pub fn build(
        self,
        scene: Scene,
        config: Config,
        model: Box<dyn ControllerModel>,
    ) -> anyhow::Result<Navigator> {
        let matcher = self
            .matcher
            .unwrap_or_else(|| choose_matcher(&config.matcher_settings()));
        let palette = || -> Box<dyn crate::contract::Detector> {
            Box::new(PaletteDetector::new(
                &scene,
                matcher.clone(),
                self.detector,
                self.seed,
            ))
        };
        let perception = perception(&config, Some(&palette))?;
        let world = SimWorld::new(scene, self.world);
        let mut platform: Box<dyn Platform> = Box::new(SimPlatform::new(world));
        if let Some((recorder, ros)) = self.recorder {
            platform = Box::new(RecordingPlatform::new(platform, recorder, &ros));
        }
        let navigator = Navigator::new(config, platform, model, self.trace)
            .with_perception(perception, matcher);
        Ok(navigator)
    }
}

/// The perception process a configuration asks for: `[detector] model` names an ONNX model (it
/// looks at the camera's faces), else `fallback` (the simulator's palette detector); `None` when
/// `[perception] enabled` is off or there is neither. `[segmenter]` adds masks for detections that
/// come without one (the palette detector's are exact, so only an ONNX detector's boxes use it).
pub fn perception(
    config: &Config,
    fallback: Option<&dyn Fn() -> Box<dyn crate::contract::Detector>>,
) -> anyhow::Result<Option<Perception>> {
    if !config.perception.enabled {
        return Ok(None);
    }
    let detector: Box<dyn crate::contract::Detector> = match config.detector.onnx_params() {
        Some(p) => Box::new(crate::perception::onnx::OnnxDetector::open(&p, None)?),
        None => match fallback {
            Some(f) => f(),
            None => return Ok(None),
        },
    };
    let segmenter = match config
        .segmenter
        .sam_params(config.detector.ort_library.as_deref())
        .map_err(anyhow::Error::msg)?
    {
        Some(p) => Some(Box::new(crate::perception::onnx::SamSegmenter::open(&p)?)
            as Box<dyn crate::contract::Segmenter>),
        None => None,
    };
    let params = config.perception_params();
    Ok(Some(
        Perception::new(detector, params)?.with_segmenter(segmenter),
    ))
}

/// A navigator on a live or recorded platform (`serve --ros`, `serve --replay`): perception only
/// with an ONNX detector (`[detector] model`); without one, `ground` still finds objects through
/// the VLM and the lidar.
pub fn live_navigator(
    config: Config,
    platform: Box<dyn crate::contract::Platform>,
    trace: Option<Trace>,
) -> anyhow::Result<Navigator> {
    let matcher = choose_matcher(&config.matcher_settings());
    let perception = perception(&config, None)?;
    if perception.is_none() {
        tracing::info!(
            "no background detector ([detector] model unset): ground works through the VLM alone"
        );
    }
    let model = crate::motion::controller_model(&config.motion);
    Ok(Navigator::new(config, platform, model, trace).with_perception(perception, matcher))
}
