//! The simulator's palette detector: a [`Detector`] that reads objects off the rendered palette.
//!
//! Every object is drawn in its own exact colour ([`super::palette`]), so the pixels of a camera
//! face decode to object ids exactly, except at edges, where the bilinear resampling of a face
//! blends colours that then decode to nothing. The detector groups the decoded pixels into
//! 8-connected components, drops components under [`PaletteDetectorParams::min_component_px`],
//! and reports each object once (its components joined: an object split by an occluder is one
//! detection), with its exact pixel mask and the mask's bounds as its box.
//!
//! It honours the vocabulary as an open-vocabulary detector would: an object is reported only
//! when its true label matches a class of the current vocabulary through the
//! [`LabelMatcher`] the wiring hands it (`best_match`), and it is reported as that class. The
//! match is cached per object for the current vocabulary.
//!
//! Imperfections, seeded and on by default ([`PaletteDetectorParams`]; deterministic in
//! (seed, `stamp_ns`, object id), so runs replay byte for byte, invariant 8):
//! - the score falls with pixel area, `score_max * a / (a + half_score_area_px)`, plus a small
//!   uniform jitter: objects of 200 px clear the paper's admission floor 0.4, objects of about
//!   50 px sit under it and need `verify_present`'s lowered floor;
//! - a detection is missed with `miss_probability`;
//! - with `confusion_probability` it is reported as another vocabulary class whose similarity to
//!   the true label is high but below certain (`confusion_min_similarity` and up, under 1):
//!   chair <-> armchair; with no such class, no confusion;
//! - box edges move by up to `box_jitter_px`; the mask stays exact.
//!
//! [`PaletteDetectorParams::exact`] turns all of them off. [`PaletteDetector::last_truth`] is a
//! ground-truth side channel for evaluation (the server never reads it): the object id behind
//! each detection of the last call and the pixel area of every object visible in that image.
//!
//! Invariant 6: it knows the scene, the palette and `contract`; nothing of the server's
//! perception (the matcher arrives as a `contract::SharedMatcher`).

use std::collections::{BTreeMap, HashMap};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::contract::detect::{Detection, Detector, DetectorError, Mask, SharedMatcher};
use crate::contract::sensors::Image;

use super::palette::Palette;
use super::scene::{Rgb, Scene};

/// The detector's behaviour; every imperfection is a named field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaletteDetectorParams {
    /// Components (8-connected, exact colour) smaller than this are ignored (px): a few
    /// stray pixels where a blend happens to decode are not an object.
    pub min_component_px: usize,
    /// Score of an object that fills the image: the curve's asymptote.
    pub score_max: f64,
    /// Area (px) at which the score is half of `score_max`. 150 with `score_max` 0.95: 200 px
    /// score 0.54 and 50 px score 0.24 (the admission floor 0.4 falls at about 110 px; a
    /// `verify_present` floor of 0.15 admits objects from about 30 px). 0: every object scores
    /// `score_max`.
    pub half_score_area_px: f64,
    /// Scores move by a uniform draw in +-this.
    pub score_jitter: f64,
    /// Probability that a visible, matching object is not reported in a frame.
    pub miss_probability: f64,
    /// Probability that a reported object carries a kin class's label instead of its own.
    pub confusion_probability: f64,
    /// A kin class: matcher similarity to the true label at least this (and under 1). 0.6: where
    /// MiniLM puts related classes (unrelated pairs below about 0.6, `../shared/models/README.md`)
    /// and the lexical matcher's `related` level.
    pub confusion_min_similarity: f64,
    /// Each box edge moves by a uniform integer in +-this (px), staying inside the image.
    pub box_jitter_px: u32,
}

impl Default for PaletteDetectorParams {
    fn default() -> Self {
        Self {
            min_component_px: 5,
            score_max: 0.95,
            half_score_area_px: 150.0,
            score_jitter: 0.03,
            miss_probability: 0.05,
            confusion_probability: 0.03,
            confusion_min_similarity: 0.6,
            box_jitter_px: 2,
        }
    }
}

impl PaletteDetectorParams {
    /// No imperfections: every object scores 1, nothing is missed or confused, boxes are the
    /// masks' bounds.
    pub fn exact() -> Self {
        Self {
            score_max: 1.0,
            half_score_area_px: 0.0,
            score_jitter: 0.0,
            miss_probability: 0.0,
            confusion_probability: 0.0,
            box_jitter_px: 0,
            ..Self::default()
        }
    }

    /// The score of an object of `area_px` pixels before jitter.
    pub fn area_score(&self, area_px: usize) -> f64 {
        let a = area_px as f64;
        if self.half_score_area_px <= 0.0 {
            return self.score_max;
        }
        self.score_max * a / (a + self.half_score_area_px)
    }
}

/// One object visible in the last image, whether reported or not.
#[derive(Debug, Clone, PartialEq)]
pub struct VisibleObject {
    pub object_id: u32,
    /// The scene's label.
    pub label: String,
    /// Pixels in its kept components.
    pub area_px: usize,
    /// Its mask's bounds, pixel edges `[x_min, y_min, x_max, y_max]`.
    pub bbox_px: [u32; 4],
    /// The vocabulary class its label matches, if any (what an exact detector reports it as).
    pub class: Option<String>,
}

/// Ground truth of the last `detect` call, for evaluation only.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameTruth {
    pub stamp_ns: u64,
    /// The object id behind each returned detection, in the same order.
    pub detection_ids: Vec<u32>,
    /// Every object with kept pixels in the image, by id.
    pub visible: Vec<VisibleObject>,
}

/// How an object's label meets the current vocabulary.
#[derive(Debug, Clone)]
struct ObjectMatch {
    /// The class it is reported as.
    class: usize,
    /// Kin classes a confusion may report instead.
    kin: Vec<usize>,
}

/// The palette detector (see the module doc).
pub struct PaletteDetector {
    palette: Palette,
    labels: HashMap<u32, String>,
    matcher: SharedMatcher,
    params: PaletteDetectorParams,
    seed: u64,
    vocabulary: Vec<String>,
    /// Per object id, for the current vocabulary.
    matches: HashMap<u32, Option<ObjectMatch>>,
    truth: FrameTruth,
}

impl std::fmt::Debug for PaletteDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PaletteDetector")
            .field("objects", &self.labels.len())
            .field("matcher", &self.matcher.name())
            .field("params", &self.params)
            .field("seed", &self.seed)
            .field("vocabulary", &self.vocabulary.len())
            .finish()
    }
}

impl PaletteDetector {
    /// A detector for images rendered from `scene` (its palette is rebuilt from the scene, so it
    /// is the renderer's), with an empty vocabulary.
    pub fn new(
        scene: &Scene,
        matcher: SharedMatcher,
        params: PaletteDetectorParams,
        seed: u64,
    ) -> Self {
        Self {
            palette: Palette::new(scene),
            labels: scene
                .objects
                .iter()
                .map(|o| (o.id, o.label.clone()))
                .collect(),
            matcher,
            params,
            seed,
            vocabulary: Vec::new(),
            matches: HashMap::new(),
            truth: FrameTruth::default(),
        }
    }

    pub fn params(&self) -> &PaletteDetectorParams {
        &self.params
    }

    /// Ground truth of the last [`Detector::detect`] call.
    pub fn last_truth(&self) -> &FrameTruth {
        &self.truth
    }

    fn object_match(&mut self, id: u32) -> Option<ObjectMatch> {
        if let Some(m) = self.matches.get(&id) {
            return m.clone();
        }
        let m = self.labels.get(&id).and_then(|label| {
            let (class, _) = self.matcher.best_match(label, &self.vocabulary)?;
            let kin = (0..self.vocabulary.len())
                .filter(|&k| k != class)
                .filter(|&k| {
                    let s = self.matcher.similarity(label, &self.vocabulary[k]);
                    s >= self.params.confusion_min_similarity && s < 1.0
                })
                .collect();
            Some(ObjectMatch { class, kin })
        });
        self.matches.insert(id, m.clone());
        m
    }
}

/// One object's pixels in an image (indices `y * width + x`), its kept components joined.
#[derive(Debug, Default)]
struct ObjectPixels {
    pixels: Vec<usize>,
    bounds: [u32; 4],
}

/// Decode `image` into objects: exact palette colours, 8-connected components of at least
/// `min_component_px` pixels, joined per object id.
fn decode(
    image: &Image,
    palette: &Palette,
    min_component_px: usize,
) -> BTreeMap<u32, ObjectPixels> {
    const NONE: u32 = u32::MAX;
    let (w, h) = (image.width as usize, image.height as usize);
    let mut ids = Vec::with_capacity(w * h);
    let mut last: Option<(Rgb, u32)> = None;
    for px in image.rgb.chunks_exact(3).take(w * h) {
        let c = Rgb(px[0], px[1], px[2]);
        // Faces are mostly runs of one colour: remember the last lookup.
        let id = match last {
            Some((lc, lid)) if lc == c => lid,
            _ => {
                let id = palette.object_at(c).unwrap_or(NONE);
                last = Some((c, id));
                id
            }
        };
        ids.push(id);
    }
    let mut seen = vec![false; w * h];
    let mut found: BTreeMap<u32, ObjectPixels> = BTreeMap::new();
    let mut stack = Vec::new();
    let mut component = Vec::new();
    for start in 0..w * h {
        let id = ids[start];
        if id == NONE || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        component.clear();
        while let Some(p) = stack.pop() {
            component.push(p);
            let (x, y) = (p % w, p / w);
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let q = ny * w + nx;
                    if !seen[q] && ids[q] == id {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
        if component.len() < min_component_px {
            continue;
        }
        let o = found.entry(id).or_insert_with(|| ObjectPixels {
            pixels: Vec::new(),
            bounds: [u32::MAX, u32::MAX, 0, 0],
        });
        for &p in &component {
            let (x, y) = ((p % w) as u32, (p / w) as u32);
            o.bounds = [
                o.bounds[0].min(x),
                o.bounds[1].min(y),
                o.bounds[2].max(x + 1),
                o.bounds[3].max(y + 1),
            ];
        }
        o.pixels.extend_from_slice(&component);
    }
    found
}

/// The object's exact mask over its bounds.
fn mask_of(o: &ObjectPixels, width: usize) -> Mask {
    let [x0, y0, x1, y1] = o.bounds;
    let (mw, mh) = ((x1 - x0) as usize, (y1 - y0) as usize);
    let mut bits = vec![false; mw * mh];
    for &p in &o.pixels {
        let (x, y) = (p % width, p / width);
        bits[(y - y0 as usize) * mw + (x - x0 as usize)] = true;
    }
    Mask {
        x0,
        y0,
        width: mw as u32,
        height: mh as u32,
        bits,
    }
}

/// A well-mixed 64-bit hash step (SplitMix64's finaliser).
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The generator of one object's imperfections in one frame.
fn object_rng(seed: u64, stamp_ns: u64, object_id: u32) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(seed ^ mix(stamp_ns ^ mix(object_id as u64))))
}

impl Detector for PaletteDetector {
    fn name(&self) -> &str {
        "palette"
    }

    fn vocabulary(&self) -> Vec<String> {
        self.vocabulary.clone()
    }

    fn vocabulary_fixed(&self) -> bool {
        false
    }

    fn set_vocabulary(&mut self, classes: &[String]) -> Result<(), DetectorError> {
        let mut v: Vec<String> = Vec::with_capacity(classes.len());
        for c in classes {
            let c = c.trim();
            if !c.is_empty() && !v.iter().any(|x| x == c) {
                v.push(c.to_string());
            }
        }
        if v != self.vocabulary {
            self.vocabulary = v;
            self.matches.clear();
        }
        Ok(())
    }

    fn detect(
        &mut self,
        image: &Image,
        stamp_ns: u64,
        min_score: f64,
    ) -> Result<Vec<Detection>, DetectorError> {
        let (w, h) = (image.width as usize, image.height as usize);
        if w == 0 || h == 0 || image.rgb.len() != w * h * 3 {
            return Err(DetectorError::Image(format!(
                "{}x{} RGB8 needs {} bytes, got {}",
                image.width,
                image.height,
                w * h * 3,
                image.rgb.len()
            )));
        }
        let objects = decode(image, &self.palette, self.params.min_component_px);
        let p = self.params;
        let mut truth = FrameTruth {
            stamp_ns,
            ..FrameTruth::default()
        };
        let mut detections = Vec::new();
        for (&id, o) in &objects {
            let matched = self.object_match(id);
            truth.visible.push(VisibleObject {
                object_id: id,
                label: self.labels.get(&id).cloned().unwrap_or_default(),
                area_px: o.pixels.len(),
                bbox_px: o.bounds,
                class: matched
                    .as_ref()
                    .and_then(|m| self.vocabulary.get(m.class).cloned()),
            });
            let Some(m) = matched else { continue };
            // Every draw is made whatever the parameters, so changing one imperfection's rate
            // leaves the others' outcomes as they were.
            let mut rng = object_rng(self.seed, stamp_ns, id);
            let missed = rng.random::<f64>() < p.miss_probability;
            let jitter = (rng.random::<f64>() * 2.0 - 1.0) * p.score_jitter;
            let confused = rng.random::<f64>() < p.confusion_probability;
            let kin_pick = rng.random_range(0..m.kin.len().max(1));
            let j = p.box_jitter_px as i64;
            let edge: [i64; 4] = std::array::from_fn(|_| rng.random_range(-j..=j));
            if missed {
                continue;
            }
            let score = (p.area_score(o.pixels.len()) + jitter).clamp(0.0, 1.0);
            if score < min_score {
                continue;
            }
            let class = if confused && !m.kin.is_empty() {
                m.kin[kin_pick]
            } else {
                m.class
            };
            let [x0, y0, x1, y1] = o.bounds.map(|v| v as i64);
            let (x0, y0) = (
                (x0 + edge[0]).clamp(0, x1 - 1),
                (y0 + edge[1]).clamp(0, y1 - 1),
            );
            let (x1, y1) = (
                (x1 + edge[2]).clamp(x0 + 1, w as i64),
                (y1 + edge[3]).clamp(y0 + 1, h as i64),
            );
            detections.push(Detection {
                label: self.vocabulary[class].clone(),
                score,
                bbox_px: [x0 as f64, y0 as f64, x1 as f64, y1 as f64],
                mask: Some(mask_of(o, w)),
            });
            truth.detection_ids.push(id);
        }
        // Each detection is a distinct object, so there are no duplicates for non-maximum
        // suppression to remove; overlapping objects of one class (pillows on a sofa) stay.
        self.truth = truth;
        Ok(detections)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;
    use std::sync::{Arc, OnceLock};

    use super::*;
    use crate::contract::LabelMatcher;
    use crate::geometry::Pose;
    use crate::geometry::camera::{Equirect, Gnomonic, resample_face};
    use crate::sim::render::render_panorama;
    use crate::sim::scene_io::load_scene;

    /// A matcher for tests, standing in for the server's: labels equal after lower-casing and
    /// a trailing plural 's' dropped, "same head word" at 0.9, and an explicit kin table.
    struct TestMatcher;

    impl LabelMatcher for TestMatcher {
        fn name(&self) -> &str {
            "test"
        }
        fn similarity(&self, a: &str, b: &str) -> f64 {
            let norm = |s: &str| s.trim().to_lowercase().trim_end_matches('s').to_string();
            let (a, b) = (norm(a), norm(b));
            if a == b {
                return 1.0;
            }
            let head = |s: &str| s.rsplit(' ').next().unwrap_or("").to_string();
            if head(&a) == head(&b) && (head(&a) == a || head(&b) == b) {
                return 0.9;
            }
            let kin = [
                ("chair", "armchair"),
                ("table", "desk"),
                ("sofa", "armchair"),
            ];
            if kin
                .iter()
                .any(|&(x, y)| (head(&a) == x && head(&b) == y) || (head(&a) == y && head(&b) == x))
            {
                return 0.7;
            }
            0.0
        }
        fn threshold(&self) -> f64 {
            0.85
        }
    }

    struct Fixture {
        scene: Scene,
        faces: Vec<Image>,
    }

    /// The living room from its spawn, cut into the server's four 110-degree 640 px faces.
    fn fixture() -> &'static Fixture {
        static F: OnceLock<Fixture> = OnceLock::new();
        F.get_or_init(|| {
            let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
            let scene = load_scene(&dir.join("fixtures/scenes/living_room.json")).expect("scene");
            let palette = Palette::new(&scene);
            let s = &scene.spawn;
            let pano = render_panorama(&scene, &palette, &Pose::new(s.x, s.y, 0.0, s.yaw_rad));
            let faces = Gnomonic::ring(4, 110f64.to_radians(), 640)
                .iter()
                .map(|g| Image {
                    width: 640,
                    height: 640,
                    rgb: resample_face(&Equirect::CHALLENGE, &pano.rgb, g),
                })
                .collect();
            Fixture { scene, faces }
        })
    }

    fn detector(params: PaletteDetectorParams, seed: u64, vocab: &[&str]) -> PaletteDetector {
        let mut d = PaletteDetector::new(&fixture().scene, Arc::new(TestMatcher), params, seed);
        let v: Vec<String> = vocab.iter().map(|s| s.to_string()).collect();
        d.set_vocabulary(&v).expect("open vocabulary");
        d
    }

    fn all_labels() -> Vec<String> {
        let mut v: Vec<String> = fixture()
            .scene
            .objects
            .iter()
            .map(|o| o.label.clone())
            .collect();
        v.sort();
        v.dedup();
        v
    }

    /// Exact-colour pixel counts per object id, counted independently of the detector.
    fn raw_areas(face: &Image) -> HashMap<u32, usize> {
        let palette = Palette::new(&fixture().scene);
        let mut n = HashMap::new();
        for px in face.rgb.chunks_exact(3) {
            if let Some(id) = palette.object_at(Rgb(px[0], px[1], px[2])) {
                *n.entry(id).or_insert(0) += 1;
            }
        }
        n
    }

    #[test]
    fn exact_reports_every_visible_object_of_twenty_pixels_in_the_vocabulary() {
        let labels = all_labels();
        let refs: Vec<&str> = labels.iter().map(String::as_str).collect();
        let mut d = detector(PaletteDetectorParams::exact(), 1, &refs);
        let mut checked = 0;
        for (k, face) in fixture().faces.iter().enumerate() {
            let dets = d.detect(face, 1_000, 0.4).expect("detect");
            let ids: HashSet<u32> = d.last_truth().detection_ids.iter().copied().collect();
            assert_eq!(ids.len(), dets.len(), "one detection per object");
            for (id, area) in raw_areas(face) {
                if area >= 20 {
                    assert!(
                        ids.contains(&id),
                        "face {k}: object {id} ({area} px) not reported"
                    );
                    checked += 1;
                }
            }
            for (det, id) in dets.iter().zip(&d.last_truth().detection_ids) {
                let label = &fixture().scene.object(*id).expect("scene object").label;
                assert_eq!(&det.label, label, "reported as its own class");
                assert_eq!(det.score, 1.0);
            }
        }
        eprintln!("exact: {checked} objects of 20 px or more, all reported");
        assert!(
            checked >= 10,
            "only {checked} objects of 20 px or more in view"
        );
    }

    #[test]
    fn masks_are_exact_and_boxes_are_their_bounds() {
        let labels = all_labels();
        let refs: Vec<&str> = labels.iter().map(String::as_str).collect();
        let mut d = detector(PaletteDetectorParams::exact(), 1, &refs);
        let palette = Palette::new(&fixture().scene);
        let face = &fixture().faces[0];
        let dets = d.detect(face, 1_000, 0.0).expect("detect");
        assert!(!dets.is_empty());
        for (det, &id) in dets.iter().zip(&d.last_truth().detection_ids) {
            let mask = det.mask.as_ref().expect("a mask");
            let colour = palette.colour_of(id).expect("a colour");
            let mut set = 0;
            for y in 0..face.height as i64 {
                for x in 0..face.width as i64 {
                    let i = (y as usize * 640 + x as usize) * 3;
                    let is_obj = Rgb(face.rgb[i], face.rgb[i + 1], face.rgb[i + 2]) == colour;
                    if mask.contains(x, y) {
                        assert!(is_obj, "object {id}: mask pixel ({x},{y}) not its colour");
                        set += 1;
                    }
                }
            }
            assert_eq!(set, mask.area());
            // Only specks under the component floor are left out.
            let raw = raw_areas(face)[&id];
            assert!(raw - set < 5 * 8, "object {id}: {raw} px, mask {set}");
            let b = [
                mask.x0 as f64,
                mask.y0 as f64,
                (mask.x0 + mask.width) as f64,
                (mask.y0 + mask.height) as f64,
            ];
            assert_eq!(det.bbox_px, b, "object {id}: box is the mask's bounds");
            // Tight: the mask touches every edge of its box.
            let (w, h) = (mask.width as usize, mask.height as usize);
            assert!((0..h).any(|r| mask.bits[r * w]) && (0..h).any(|r| mask.bits[r * w + w - 1]));
            assert!((0..w).any(|c| mask.bits[c]) && (0..w).any(|c| mask.bits[(h - 1) * w + c]));
        }
    }

    #[test]
    fn vocabulary_is_honoured_and_objects_are_reported_as_the_matching_class() {
        let mut d = detector(PaletteDetectorParams::exact(), 1, &[]);
        assert!(!d.vocabulary_fixed());
        for face in &fixture().faces {
            assert!(d.detect(face, 0, 0.0).expect("detect").is_empty());
        }
        // "lamp" admits "table lamp" and "floor lamp" (head 0.9) and reports them as "lamp".
        let mut d = detector(PaletteDetectorParams::exact(), 1, &["lamp", "sofa"]);
        let mut seen = 0;
        for face in &fixture().faces {
            let dets = d.detect(face, 0, 0.0).expect("detect");
            for (det, &id) in dets.iter().zip(&d.last_truth().detection_ids) {
                let label = &fixture().scene.object(id).expect("object").label;
                assert!(det.label == "lamp" || det.label == "sofa");
                assert!(
                    TestMatcher.same(label, &det.label),
                    "{label} as {}",
                    det.label
                );
                seen += 1;
            }
            for v in &d.last_truth().visible {
                let expected = ["lamp", "sofa"]
                    .iter()
                    .find(|c| TestMatcher.same(&v.label, c))
                    .map(|c| c.to_string());
                assert_eq!(v.class, expected, "{}", v.label);
            }
        }
        eprintln!("{seen} lamps and sofas reported");
        assert!(seen > 0, "no lamp or sofa in view");
        assert_eq!(d.vocabulary(), vec!["lamp".to_string(), "sofa".to_string()]);
    }

    #[test]
    fn score_falls_with_area_so_small_objects_need_a_lower_floor() {
        let p = PaletteDetectorParams::default();
        let (floor, verify_floor) = (0.4, 0.15);
        assert!(p.area_score(200) - p.score_jitter >= floor);
        assert!(p.area_score(50) + p.score_jitter < floor);
        assert!(p.area_score(50) - p.score_jitter >= verify_floor);
        let mut last = 0.0;
        for a in [1, 10, 50, 100, 200, 1000, 100_000] {
            let s = p.area_score(a);
            assert!(s > last && s < p.score_max);
            last = s;
        }
        // In the image: every reported score follows the curve within the jitter, and the
        // admission floor drops the small ones.
        let labels = all_labels();
        let refs: Vec<&str> = labels.iter().map(String::as_str).collect();
        let p = PaletteDetectorParams {
            miss_probability: 0.0,
            confusion_probability: 0.0,
            ..p
        };
        let mut d = detector(p, 3, &refs);
        let (mut small_dropped, mut large_kept) = (0, 0);
        for face in &fixture().faces {
            let dets = d.detect(face, 5, floor).expect("detect");
            let truth = d.last_truth().clone();
            for (det, id) in dets.iter().zip(&truth.detection_ids) {
                let v = truth
                    .visible
                    .iter()
                    .find(|v| v.object_id == *id)
                    .expect("visible");
                assert!((det.score - p.area_score(v.area_px)).abs() <= p.score_jitter + 1e-12);
                assert!(det.score >= floor);
            }
            for v in &truth.visible {
                let reported = truth.detection_ids.contains(&v.object_id);
                if v.area_px >= 200 {
                    assert!(reported, "{} px dropped", v.area_px);
                    large_kept += 1;
                }
                if v.area_px <= 60 {
                    assert!(!reported, "{} px admitted at the floor", v.area_px);
                    small_dropped += 1;
                }
            }
        }
        eprintln!(
            "score curve: {large_kept} sightings >= 200 px kept, {small_dropped} <= 60 px dropped"
        );
        assert!(
            large_kept > 0 && small_dropped > 0,
            "{large_kept} {small_dropped}"
        );
    }

    #[test]
    fn imperfections_are_seeded_misses_and_confusions_happen() {
        let vocab = [
            "chair", "armchair", "sofa", "table", "desk", "lamp", "pillow", "rug",
        ];
        let p = PaletteDetectorParams {
            confusion_probability: 0.2,
            ..PaletteDetectorParams::default()
        };
        let run = |seed: u64| {
            let mut d = detector(p, seed, &vocab);
            let mut out = Vec::new();
            for stamp in 0..40u64 {
                for face in &fixture().faces {
                    let dets = d.detect(face, stamp * 500_000_000, 0.0).expect("detect");
                    let ids = d.last_truth().detection_ids.clone();
                    let truth = d.last_truth().visible.clone();
                    out.push((dets, ids, truth));
                }
            }
            out
        };
        let a = run(7);
        assert_eq!(a, run(7), "same seed, same detections");
        assert_ne!(a, run(8), "another seed, other imperfections");
        let (mut matching, mut reported, mut confused) = (0usize, 0usize, 0usize);
        for (dets, ids, truth) in &a {
            matching += truth.iter().filter(|v| v.class.is_some()).count();
            reported += dets.len();
            for (det, id) in dets.iter().zip(ids) {
                let own = truth
                    .iter()
                    .find(|v| v.object_id == *id)
                    .and_then(|v| v.class.clone());
                if own.as_deref() != Some(det.label.as_str()) {
                    confused += 1;
                    let label = &fixture().scene.object(*id).expect("object").label;
                    let s = TestMatcher.similarity(label, &det.label);
                    assert!((0.6..1.0).contains(&s), "{label} confused as {}", det.label);
                }
                let mask = det.mask.as_ref().expect("mask");
                let b = [
                    mask.x0,
                    mask.y0,
                    mask.x0 + mask.width,
                    mask.y0 + mask.height,
                ];
                for (got, mask_edge) in det.bbox_px.iter().zip(b) {
                    assert!(
                        (got - mask_edge as f64).abs() <= 2.0,
                        "box jitter over 2 px"
                    );
                }
            }
        }
        let miss_rate = 1.0 - reported as f64 / matching as f64;
        eprintln!(
            "{matching} matching sightings, {reported} reported (miss rate {miss_rate:.3}), {confused} confused"
        );
        assert!(matching > 100, "{matching} matching sightings");
        assert!((0.01..0.12).contains(&miss_rate), "miss rate {miss_rate}");
        assert!(confused > 0, "no confusion in {reported} detections");
    }

    #[test]
    fn a_malformed_image_is_an_error() {
        let mut d = detector(PaletteDetectorParams::default(), 1, &["chair"]);
        let bad = Image {
            width: 4,
            height: 4,
            rgb: vec![0; 10],
        };
        let e = d.detect(&bad, 0, 0.4).expect_err("short buffer");
        assert_eq!(e.code(), "detector_image");
    }
}
