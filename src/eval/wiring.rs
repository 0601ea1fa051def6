//! Building a navigator on the embedded simulator: the platform, the palette detector behind the
//! perception process, and one label matcher shared by the detector and the server (the detector
//! honours the vocabulary through the same definition the server places classes with). Used by
//! `serve --sim`, the demo, benchmarks and the tests that run episodes in process.

use crate::config::Config;
use crate::contract::SharedMatcher;
use crate::motion::model::ControllerModel;
use crate::nav::Navigator;
use crate::nav::trace::Trace;
use crate::perception::builder::Perception;
use crate::perception::matcher::choose_matcher;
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
        let perception = if config.perception.enabled {
            // `[detector] model` names an ONNX model: it looks at the rendered faces instead of the
            // palette detector (a real detector on the simulator's flat colours, for trying a model).
            let detector: Box<dyn crate::contract::Detector> = match config.detector.onnx_params() {
                Some(p) => Box::new(crate::perception::onnx::OnnxDetector::open(&p, None)?),
                None => Box::new(PaletteDetector::new(
                    &scene,
                    matcher.clone(),
                    self.detector,
                    self.seed,
                )),
            };
            // `[segmenter]` names a SAM-style pair: masks for detections that come without one
            // (the palette detector's are exact, so only an ONNX detector's boxes use it).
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
            Some(Perception::new(detector, params)?.with_segmenter(segmenter))
        } else {
            None
        };
        let world = SimWorld::new(scene, self.world);
        let navigator =
            Navigator::new(config, Box::new(SimPlatform::new(world)), model, self.trace)
                .with_perception(perception, matcher);
        Ok(navigator)
    }
}
