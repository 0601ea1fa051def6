//! Scoring the object graph against a scene's ground truth after a tour, shared by the suites that
//! report the exactly-one rate (tests/it/perception.rs, tests/it/real_layouts.rs): a palette
//! detector that records what it saw, a perception session around it, and the counts.
//!
//! An object is **eligible** when the default vocabulary admits it and it covers >= 200 px in >= 3
//! processed frames; it has **exactly one** record when one record of its class is assigned to it
//! (each record goes to the ground-truth object its box overlaps most, or whose footprint holds its
//! centre) and that record's box holds no second object's centre of the class (else it is **merged**:
//! a row of chairs fused into one, issue #17); records of one object beyond the first of each label
//! are **duplicates**. Diagnosis switches: `PERCEPTION_MISSES=1` prints what happened to each
//! object without exactly one record, `PERCEPTION_DEBUG=1` every eligible object's records.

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
    pub frames: BTreeMap<u64, BTreeMap<u32, (usize, Option<String>)>>,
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

/// The label matcher a session uses (MiniLM when its files are found, else lexical).
pub fn matcher(config: &Config) -> SharedMatcher {
    let mut config = config.clone();
    config.fill_from_env();
    choose_matcher(&config.matcher_settings())
}

/// A session on `scene` with a recording palette detector.
pub fn perception_session(
    scene: &Scene,
    config: Config,
    params: PaletteDetectorParams,
    seed: u64,
) -> (Navigator, Arc<Mutex<Seen>>) {
    let m = matcher(&config);
    let seen = Arc::new(Mutex::new(Seen::default()));
    let det = Recording {
        inner: PaletteDetector::new(scene, m.clone(), params, seed),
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
#[derive(Debug, Default, Clone)]
pub struct Score {
    pub eligible: usize,
    pub exactly_one: usize,
    pub records: usize,
    pub duplicates: usize,
    /// 3D IoU of each eligible object larger than 0.3 m with its record (0 without one).
    pub ious: Vec<f64>,
    pub outside_vocab: usize,
    pub unassigned_records: usize,
    /// Records whose footprint holds the centre of a second object of their object's class: a row
    /// of chairs fused into one (issue #17). The object such a record is assigned to does not
    /// count as having exactly one record, though it has one.
    pub merged: usize,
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

/// Assign each measured record to the ground-truth object its box overlaps most (or whose
/// footprint holds its centre), then count.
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
    let boxes: BTreeMap<u32, (OrientedBox, String)> = scene
        .objects
        .iter()
        .map(|o| (o.id, (o.bbox(), o.label.clone())))
        .collect();
    let mut by_object: BTreeMap<u32, Vec<(String, OrientedBox)>> = BTreeMap::new();
    let mut sc = Score::default();
    for r in s.world().graph.records() {
        let Some(b) = r.bbox else { continue };
        sc.records += 1;
        let best = boxes
            .iter()
            .map(|(id, (gt, _))| {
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
            Some((id, _, _)) => by_object.entry(id).or_default().push((r.label.clone(), b)),
            None => sc.unassigned_records += 1,
        }
    }
    for (id, recs) in &by_object {
        // Records of one object beyond the first of each label are duplicates.
        let mut labels = BTreeSet::new();
        for (l, _) in recs {
            if !labels.insert(l.clone()) {
                sc.duplicates += 1;
            }
        }
        let _ = id;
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
        let recs: Vec<&(String, OrientedBox)> = by_object
            .get(id)
            .map(|v| v.iter().filter(|(l, _)| l == class).collect())
            .unwrap_or_default();
        let (gt, gt_label) = &boxes[id];
        let merged = recs.len() == 1
            && boxes.iter().any(|(other, (o, label))| {
                other != id
                    && label == gt_label
                    // The centre itself, not its plan position: boxes stacked on boxes are
                    // two records over one footprint.
                    && recs[0].1.contains(o.centre)
            });
        if merged {
            sc.merged += 1;
        } else if recs.len() == 1 {
            sc.exactly_one += 1;
        }
        if (recs.len() != 1 || merged) && std::env::var("PERCEPTION_MISSES").is_ok() {
            // What happened to the miss: two records, or none assigned to it (and then whether a
            // record of its class lies on it but scored against a neighbour).
            let near: Vec<String> = s
                .world()
                .graph
                .records()
                .filter(|r| r.label == *class)
                .filter_map(|r| r.bbox)
                .filter(|b| {
                    iou_3d(b, gt) > 0.0
                        || gt
                            .grown_xy(0.3)
                            .contains(Vec3::new(b.centre.x, b.centre.y, gt.centre.z))
                })
                .map(|b| {
                    format!(
                        "c=({:.2},{:.2},{:.2}) iou {:.2}",
                        b.centre.x,
                        b.centre.y,
                        b.centre.z,
                        iou_3d(&b, gt)
                    )
                })
                .collect();
            eprintln!(
                "  MISS {id} {class} (frames {frames}): {} records{}; gt c=({:.2},{:.2},{:.2}) s=({:.2},{:.2},{:.2}); own-class records on it (maybe matched to a neighbour): {near:?}",
                recs.len(),
                if merged {
                    ", merged with a neighbour"
                } else {
                    ""
                },
                gt.centre.x,
                gt.centre.y,
                gt.centre.z,
                gt.size.x,
                gt.size.y,
                gt.size.z,
            );
        }
        if std::env::var("PERCEPTION_DEBUG").is_ok() {
            eprintln!(
                "  {id} {class}: gt c=({:.2},{:.2},{:.2}) s=({:.2},{:.2},{:.2}) yaw {:.0}",
                gt.centre.x,
                gt.centre.y,
                gt.centre.z,
                gt.size.x,
                gt.size.y,
                gt.size.z,
                gt.yaw_rad.to_degrees()
            );
            for (l, b) in by_object.get(id).map(|v| v.as_slice()).unwrap_or_default() {
                eprintln!(
                    "      rec {l}: c=({:.2},{:.2},{:.2}) s=({:.2},{:.2},{:.2}) yaw {:.0} iou {:.2}",
                    b.centre.x,
                    b.centre.y,
                    b.centre.z,
                    b.size.x,
                    b.size.y,
                    b.size.z,
                    b.yaw_rad.to_degrees(),
                    iou_3d(b, gt)
                );
            }
        }
        if gt.size.x.max(gt.size.y).max(gt.size.z) > 0.3 {
            if let Some((_, b)) = recs.first() {
                sc.ious.push(iou_3d(b, gt));
            } else {
                sc.ious.push(0.0);
            }
        }
    }
    sc
}
