//! Scoring the object graph against a scene's ground truth after a tour, shared by the suites that
//! report the exactly-one rate (tests/it/real_layouts.rs; tests/it/perception.rs holds the same
//! scoring, with its diagnostics, as a private copy that can switch to this one): a palette detector
//! that records what it saw, a perception session around it, and the counts.
//!
//! An object is **eligible** when the default vocabulary admits it and it covers >= 200 px in >= 3
//! processed frames; it has **exactly one** record when one record of its class is assigned to it
//! (each record goes to the ground-truth object its box overlaps most, or whose footprint holds its
//! centre); records of one object beyond the first of each label are **duplicates**.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};

use embodied_nav_mcp::config::Config;
use embodied_nav_mcp::contract::{Detection, Detector, DetectorError, Image, SharedMatcher};
use embodied_nav_mcp::geometry::{OrientedBox, Vec3, iou_3d};
use embodied_nav_mcp::motion::model::NullModel;
use embodied_nav_mcp::nav::Navigator;
use embodied_nav_mcp::perception::builder::Perception;
use embodied_nav_mcp::perception::matcher::choose_matcher;
use embodied_nav_mcp::sim::detector::{PaletteDetector, PaletteDetectorParams};
use embodied_nav_mcp::sim::platform::SimPlatform;
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::world::{SimWorld, WorldParams};

/// An object counts in a frame when it covers at least this many pixels (perception.rs's rule) ...
const ELIGIBLE_MIN_AREA_PX: usize = 200;
/// ... in at least this many processed frames.
const ELIGIBLE_MIN_FRAMES: usize = 3;

/// What the detector saw, per processed frame: every visible object's largest area over the faces.
#[derive(Debug, Default)]
pub struct Seen {
    frames: BTreeMap<u64, BTreeMap<u32, (usize, Option<String>)>>,
}

/// The palette detector, with its ground truth recorded for scoring (the server never sees it).
struct Recording {
    inner: PaletteDetector,
    seen: Arc<Mutex<Seen>>,
}

impl Detector for Recording {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn vocabulary(&self) -> Vec<String> {
        self.inner.vocabulary()
    }
    fn vocabulary_fixed(&self) -> bool {
        self.inner.vocabulary_fixed()
    }
    fn set_vocabulary(&mut self, classes: &[String]) -> Result<(), DetectorError> {
        self.inner.set_vocabulary(classes)
    }
    fn detect(
        &mut self,
        image: &Image,
        stamp_ns: u64,
        min_score: f64,
    ) -> Result<Vec<Detection>, DetectorError> {
        let out = self.inner.detect(image, stamp_ns, min_score)?;
        let truth = self.inner.last_truth();
        let mut seen = self.seen.lock().unwrap_or_else(|p| p.into_inner());
        let frame = seen.frames.entry(stamp_ns).or_default();
        for v in &truth.visible {
            let e = frame.entry(v.object_id).or_insert((0, v.class.clone()));
            e.0 = e.0.max(v.area_px);
        }
        Ok(out)
    }
}

fn matcher(config: &Config) -> SharedMatcher {
    let mut config = config.clone();
    config.fill_from_env();
    choose_matcher(&config.matcher_settings())
}

/// A session on `scene` with a recording palette detector (default parameters).
pub fn perception_session(
    scene: &Scene,
    config: Config,
    seed: u64,
) -> (Navigator, Arc<Mutex<Seen>>) {
    let m = matcher(&config);
    let seen = Arc::new(Mutex::new(Seen::default()));
    let det = Recording {
        inner: PaletteDetector::new(scene, m.clone(), PaletteDetectorParams::default(), seed),
        seen: seen.clone(),
    };
    let perception =
        Perception::new(Box::new(det), config.perception_params()).expect("perception starts");
    let world = SimWorld::new(
        scene.clone(),
        WorldParams {
            seed,
            ..WorldParams::default()
        },
    );
    let s = Navigator::new(
        config,
        Box::new(SimPlatform::new(world)),
        Box::new(NullModel),
        None,
    )
    .with_perception(Some(perception), m);
    (s, seen)
}

/// The graph's counts against ground truth.
#[derive(Debug, Default, Clone, Copy)]
pub struct Score {
    pub eligible: usize,
    pub exactly_one: usize,
    pub records: usize,
    pub duplicates: usize,
    pub outside_vocab: usize,
    pub unassigned_records: usize,
}

impl Score {
    /// Exactly-one records over eligible objects (0 when none is eligible).
    pub fn exactly_one_rate(&self) -> f64 {
        self.exactly_one as f64 / self.eligible.max(1) as f64
    }
    /// Duplicates over records.
    pub fn duplicate_rate(&self) -> f64 {
        self.duplicates as f64 / self.records.max(1) as f64
    }
}

/// Score the session's graph (see the module text).
pub fn score(s: &Navigator, scene: &Scene, seen: &Seen) -> Score {
    let mut frames_big: BTreeMap<u32, (usize, Option<String>)> = BTreeMap::new();
    for frame in seen.frames.values() {
        for (id, (area, class)) in frame {
            if *area >= ELIGIBLE_MIN_AREA_PX {
                let e = frames_big.entry(*id).or_insert((0, class.clone()));
                e.0 += 1;
            }
        }
    }
    let boxes: BTreeMap<u32, OrientedBox> =
        scene.objects.iter().map(|o| (o.id, o.bbox())).collect();
    let mut by_object: BTreeMap<u32, Vec<String>> = BTreeMap::new();
    let mut sc = Score::default();
    for r in s.world().graph.records() {
        let Some(b) = r.bbox else { continue };
        sc.records += 1;
        let best = boxes
            .iter()
            .map(|(id, gt)| {
                let inside =
                    gt.grown_xy(0.1)
                        .contains(Vec3::new(b.centre.x, b.centre.y, gt.centre.z));
                (*id, iou_3d(&b, gt), inside)
            })
            .filter(|(_, iou, inside)| *iou > 0.0 || *inside)
            .max_by(|a, b| {
                (a.2, a.1)
                    .partial_cmp(&(b.2, b.1))
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
        match best {
            Some((id, _, _)) => by_object.entry(id).or_default().push(r.label.clone()),
            None => sc.unassigned_records += 1,
        }
    }
    for labels in by_object.values() {
        let mut distinct = BTreeSet::new();
        for l in labels {
            if !distinct.insert(l) {
                sc.duplicates += 1;
            }
        }
    }
    for (id, (frames, class)) in &frames_big {
        if *frames < ELIGIBLE_MIN_FRAMES {
            continue;
        }
        let Some(class) = class else {
            sc.outside_vocab += 1;
            continue;
        };
        sc.eligible += 1;
        let own = by_object
            .get(id)
            .map_or(0, |v| v.iter().filter(|l| *l == class).count());
        if own == 1 {
            sc.exactly_one += 1;
        }
    }
    sc
}
