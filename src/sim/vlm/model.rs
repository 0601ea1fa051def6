//! The simulated VLM's judgement: from the objects visible in a face ([`super::look`]) and the
//! phrase ([`super::phrase`]) to the JSON box answer of `contract::vlm`, with seeded imperfections.
//!
//! Each answer is a pure function of (scene, [`VlmParams`], image pixels, phrase): the request's
//! random stream is seeded from `params.seed` and an FNV-1a hash of the pixels and the phrase, and
//! each object draws from its own stream (seeded from the request's and its id), so the same request
//! gets the same answer byte for byte, and one object's luck does not depend on which others are in
//! view.
//!
//! Imperfections (all off with `imperfections: false`): box jitter, misses that grow as the pixel
//! area shrinks, confusions between similar classes (in both directions: an armchair boxed as "the
//! chair", a chair labelled "armchair"), an occasional false positive (some other visible object
//! labelled as the phrase), and a model-style `distance_m`: the apparent-size estimate pushed long by
//! [`VlmParams::distance_bias_m`] and spread by [`VlmParams::distance_log_sigma`], calibrated so the
//! median absolute error over the fixture scenes is 2.8 m (the paper measured 2.80 m for the model's
//! own distances; `tests/it/sim_vlm.rs` asserts it).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::contract::vlm::{VlmAnswer, VlmBox};
use crate::sim::colours::{canonical_colour_word, nearest_colour_word};
use crate::sim::scene::Scene;

use super::look::{MIN_COMPONENT_PX, ObjectColours, RgbImage, Sighting, sightings};
use super::phrase::{LabelName, Query, SizeWord, parse_phrase};

/// Classes a model mixes up (canonical heads, either direction).
pub const CONFUSABLE: &[(&str, &str)] = &[
    ("chair", "armchair"),
    ("chair", "stool"),
    ("table", "desk"),
    ("table", "counter"),
    ("sofa", "armchair"),
    ("cabinet", "dresser"),
    ("cabinet", "nightstand"),
    ("shelf", "bookshelf"),
    ("pillow", "cushion"),
    ("cup", "mug"),
    ("bin", "basket"),
    ("tv", "monitor"),
    ("lamp", "light"),
    ("picture", "mirror"),
    ("rug", "mat"),
];

/// The simulated VLM's parameters. Defaults are the values the simulator runs with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VlmParams {
    /// Seed of every random choice (with the request's pixels and phrase).
    pub seed: u64,
    /// Master switch: false turns every imperfection off (exact boxes, no misses, no confusions, no
    /// false positives, `distance_m` = the plain apparent-size estimate).
    pub imperfections: bool,
    /// Field of view of the faces it is sent (horizontal, rad): the focal length for the
    /// apparent-size distance is `width / 2 / tan(fov / 2)`. Default 90 degrees.
    pub face_fov_rad: f64,
    /// Components of one palette colour smaller than this are not seen (px). Default 20.
    pub min_component_px: usize,
    /// Standard deviation of each box edge's jitter (px). Default 2.0.
    pub jitter_sigma_px: f64,
    /// Miss probability of a large object. Default 0.02.
    pub miss_rate_floor: f64,
    /// Miss probability of an object at the component floor. Default 0.5.
    pub miss_rate_small: f64,
    /// Pixel area over which the miss probability decays from `miss_rate_small` towards
    /// `miss_rate_floor` (e-folding, px). Default 400.
    pub miss_area_scale_px: f64,
    /// Probability that a visible object of a confusable class is boxed as the phrase, and that a
    /// true match is labelled with a confusable class. Default 0.05.
    pub confusion_rate: f64,
    /// Probability per request of one false positive (another visible object labelled as the
    /// phrase). Default 0.05.
    pub false_positive_rate: f64,
    /// Additive long bias of `distance_m` (m), calibrated on the fixture scenes. Default 3.2.
    pub distance_bias_m: f64,
    /// Log-normal spread of the apparent-size estimate (sigma of ln). Default 0.35.
    pub distance_log_sigma: f64,
    /// `distance_m` never goes below this (m). Default 0.3.
    pub distance_min_m: f64,
    /// Request bodies larger than this are refused (bytes). Default 64 MiB.
    pub max_body_bytes: usize,
}

impl Default for VlmParams {
    fn default() -> Self {
        Self {
            seed: 0,
            imperfections: true,
            face_fov_rad: 90f64.to_radians(),
            min_component_px: MIN_COMPONENT_PX,
            jitter_sigma_px: 2.0,
            miss_rate_floor: 0.02,
            miss_rate_small: 0.5,
            miss_area_scale_px: 400.0,
            confusion_rate: 0.05,
            false_positive_rate: 0.05,
            distance_bias_m: 3.2,
            distance_log_sigma: 0.35,
            distance_min_m: 0.3,
            max_body_bytes: 64 << 20,
        }
    }
}

impl VlmParams {
    /// The defaults with every imperfection off: exact boxes for exact tests.
    pub fn exact() -> Self {
        Self {
            imperfections: false,
            ..Self::default()
        }
    }
}

/// What the model knows about a scene object: its class, colour word and real size.
#[derive(Debug, Clone)]
struct Known {
    label: String,
    name: Option<LabelName>,
    colour_word: String,
    volume_m3: f64,
    height_m: f64,
    /// Mean of length and width: the horizontal size a model assumes without knowing the view.
    mean_width_m: f64,
}

/// Why a box is in the answer.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Match,
    /// A confusable class taken for the phrase's.
    Confused,
    FalsePositive,
}

/// One object's private random draws, in a fixed order.
struct Draws {
    miss: f64,
    confuse_in: f64,
    confuse_label: f64,
    jitter: [f64; 4],
    distance_z: f64,
    confidence_z: f64,
}

impl Draws {
    fn new(request_seed: u64, object_id: u32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(splitmix64(
            request_seed ^ splitmix64(u64::from(object_id) + 1),
        ));
        Self {
            miss: rng.random(),
            confuse_in: rng.random(),
            confuse_label: rng.random(),
            jitter: std::array::from_fn(|_| rng.sample(StandardNormal)),
            distance_z: rng.sample(StandardNormal),
            confidence_z: rng.sample(StandardNormal),
        }
    }
}

/// The simulated VLM for one scene: answers (phrase, image) with boxes.
pub struct VlmModel {
    params: VlmParams,
    known: std::collections::BTreeMap<u32, Known>,
    label_modifiers: Vec<String>,
    colours: Box<dyn ObjectColours>,
}

impl VlmModel {
    pub fn new(scene: &Scene, params: VlmParams, colours: Box<dyn ObjectColours>) -> Self {
        let known: std::collections::BTreeMap<u32, Known> = scene
            .objects
            .iter()
            .map(|o| {
                let colour_word = o
                    .colour_name
                    .as_deref()
                    .map(|n| canonical_colour_word(n).map_or(n.to_lowercase(), str::to_owned))
                    .unwrap_or_else(|| nearest_colour_word(o.colour).to_owned());
                let [l, w, h] = o.size;
                (
                    o.id,
                    Known {
                        label: o.label.clone(),
                        name: LabelName::of_label(&o.label),
                        colour_word,
                        volume_m3: l * w * h,
                        height_m: h,
                        mean_width_m: (l + w) / 2.0,
                    },
                )
            })
            .collect();
        let mut label_modifiers: Vec<String> = known
            .values()
            .filter_map(|k| k.name.as_ref())
            .flat_map(|n| n.modifiers.iter().cloned())
            .collect();
        label_modifiers.sort();
        label_modifiers.dedup();
        Self {
            params,
            known,
            label_modifiers,
            colours,
        }
    }

    pub fn params(&self) -> &VlmParams {
        &self.params
    }

    /// The objects visible in `image`, before any judgement (ground truth for tests).
    pub fn sightings(&self, image: &RgbImage) -> Vec<Sighting> {
        sightings(image, self.colours.as_ref(), self.params.min_component_px)
    }

    /// Answer "find `phrase`" for one image.
    pub fn answer(&self, phrase: &str, image: &RgbImage) -> VlmAnswer {
        let Some(query) = parse_phrase(phrase) else {
            return VlmAnswer::default();
        };
        let p = &self.params;
        let imperfect = p.imperfections;
        let request_seed = request_seed(p.seed, image, phrase);
        let mut request_rng = ChaCha8Rng::seed_from_u64(request_seed);

        let seen: Vec<(Sighting, &Known, Draws)> = self
            .sightings(image)
            .into_iter()
            .filter_map(|s| {
                let k = self.known.get(&s.object_id)?;
                let d = Draws::new(request_seed, s.object_id);
                Some((s, k, d))
            })
            .filter(|(s, _, d)| !imperfect || d.miss >= self.miss_probability(s.area_px))
            .collect();

        let mut picked: Vec<(usize, Kind)> = seen
            .iter()
            .enumerate()
            .filter_map(|(i, (_, k, d))| {
                let name = k.name.as_ref()?;
                if name.matches(&query.name, &self.label_modifiers) {
                    Some((i, Kind::Match))
                } else if imperfect
                    && confusable(&name.head, &query.name.head)
                    && d.confuse_in < p.confusion_rate
                {
                    Some((i, Kind::Confused))
                } else {
                    None
                }
            })
            .filter(|(i, _)| {
                query.colours.is_empty() || query.colours.contains(&seen[*i].1.colour_word.as_str())
            })
            .collect();
        if let Some(size) = query.size {
            picked = select_by_size(picked, size, |i| seen[i].1);
        }
        if imperfect && request_rng.random::<f64>() < p.false_positive_rate {
            let others: Vec<usize> = (0..seen.len())
                .filter(|i| !picked.iter().any(|(j, _)| j == i))
                .collect();
            if !others.is_empty() {
                let i = others[request_rng.random_range(0..others.len())];
                picked.push((i, Kind::FalsePositive));
            }
        }

        let mut boxes: Vec<VlmBox> = picked
            .into_iter()
            .map(|(i, kind)| {
                let (s, k, d) = &seen[i];
                self.make_box(&query, s, k, d, kind, image)
            })
            .collect();
        boxes.sort_by(|a, b| a.bbox_2d[0].total_cmp(&b.bbox_2d[0]));
        VlmAnswer { boxes }
    }

    fn miss_probability(&self, area_px: usize) -> f64 {
        let p = &self.params;
        let excess = area_px.saturating_sub(p.min_component_px) as f64;
        p.miss_rate_floor
            + (p.miss_rate_small - p.miss_rate_floor)
                * (-excess / p.miss_area_scale_px.max(1e-9)).exp()
    }

    fn make_box(
        &self,
        query: &Query,
        s: &Sighting,
        k: &Known,
        d: &Draws,
        kind: Kind,
        image: &RgbImage,
    ) -> VlmBox {
        let p = &self.params;
        let imperfect = p.imperfections;
        let exact = s.bbox_px.map(f64::from);
        let (w, h) = (f64::from(image.width), f64::from(image.height));
        let bbox_2d = if imperfect {
            let j = d.jitter.map(|z| (z * p.jitter_sigma_px).round());
            let b = [
                (exact[0] + j[0]).clamp(0.0, w),
                (exact[1] + j[1]).clamp(0.0, h),
                (exact[2] + j[2]).clamp(0.0, w),
                (exact[3] + j[3]).clamp(0.0, h),
            ];
            if b[2] >= b[0] + 1.0 && b[3] >= b[1] + 1.0 {
                b
            } else {
                exact
            }
        } else {
            exact
        };
        let label = match kind {
            Kind::Match => {
                let swapped = k
                    .name
                    .as_ref()
                    .and_then(|n| confusable_with(&n.head))
                    .filter(|_| imperfect && d.confuse_label < p.confusion_rate);
                swapped.map_or_else(|| k.label.clone(), str::to_owned)
            }
            Kind::Confused | Kind::FalsePositive => query.display.clone(),
        };
        let sure = 0.5 + 0.45 * (1.0 - (-(s.area_px as f64) / 1500.0).exp());
        let base = if kind == Kind::Match {
            sure
        } else {
            0.7 * sure
        };
        let noise = if imperfect {
            0.05 * d.confidence_z
        } else {
            0.0
        };
        let confidence = round_to((base + noise).clamp(0.05, 0.99), 1e-3);
        let apparent = apparent_distance_m(s, k, image, p.face_fov_rad);
        let distance_m = apparent.map(|a| {
            let m = if imperfect {
                a * (p.distance_log_sigma * d.distance_z).exp() + p.distance_bias_m
            } else {
                a
            };
            round_to(m.max(p.distance_min_m), 1e-2)
        });
        VlmBox {
            label,
            bbox_2d,
            confidence,
            distance_m,
        }
    }
}

/// Objects lower than this fraction of their mean horizontal size are flat: their height says
/// nothing about their distance.
const FLAT_HEIGHT_RATIO: f64 = 0.3;

/// Range to an object's middle judged from its apparent size: depth = focal x real size / pixel
/// size, from the height and from the mean horizontal size, the nearer of the two (a box cut by the
/// image edge or an occluder looks smaller, hence farther, in that direction only), along the box
/// centre's ray, plus half the mean width.
fn apparent_distance_m(s: &Sighting, k: &Known, image: &RgbImage, fov_rad: f64) -> Option<f64> {
    let w = f64::from(image.width);
    let h = f64::from(image.height);
    let focal_px = w / 2.0 / (fov_rad / 2.0).tan();
    if !focal_px.is_finite() || focal_px <= 0.0 {
        return None;
    }
    let by_width = focal_px * k.mean_width_m / f64::from(s.width_px().max(1));
    // A flat thing (a rug, a book) seen from above shows its depth, not its height, vertically.
    let depth_m = if k.height_m >= FLAT_HEIGHT_RATIO * k.mean_width_m {
        let by_height = focal_px * k.height_m / f64::from(s.height_px().max(1));
        by_height.min(by_width)
    } else {
        by_width
    };
    let b = s.bbox_px.map(f64::from);
    let xr = ((b[0] + b[2]) / 2.0 - w / 2.0) / focal_px;
    let yr = ((b[1] + b[3]) / 2.0 - h / 2.0) / focal_px;
    // The size gives the range to the visible face; the middle lies about half a width beyond.
    let range_m = depth_m * (1.0 + xr * xr + yr * yr).sqrt() + k.mean_width_m / 2.0;
    range_m.is_finite().then_some(range_m)
}

/// Keep the extreme one(s) by the size word's measure: the largest (or smallest) by volume, the
/// tallest (or shortest) by height; ties within 10 % of the extreme stay (two identical big chairs).
fn select_by_size<'a>(
    picked: Vec<(usize, Kind)>,
    size: SizeWord,
    known: impl Fn(usize) -> &'a Known,
) -> Vec<(usize, Kind)> {
    const TIE_RATIO: f64 = 0.1;
    let measure = |i: usize| {
        let k = known(i);
        match size {
            SizeWord::Big | SizeWord::Small => k.volume_m3,
            SizeWord::Tall | SizeWord::Short => k.height_m,
        }
    };
    let want_max = matches!(size, SizeWord::Big | SizeWord::Tall);
    let values: Vec<f64> = picked.iter().map(|(i, _)| measure(*i)).collect();
    let extreme = if want_max {
        values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    } else {
        values.iter().copied().fold(f64::INFINITY, f64::min)
    };
    picked
        .into_iter()
        .zip(values)
        .filter(|(_, v)| {
            if want_max {
                *v >= extreme * (1.0 - TIE_RATIO)
            } else {
                *v <= extreme * (1.0 + TIE_RATIO)
            }
        })
        .map(|(p, _)| p)
        .collect()
}

fn confusable(a: &str, b: &str) -> bool {
    CONFUSABLE
        .iter()
        .any(|(x, y)| (*x == a && *y == b) || (*x == b && *y == a))
}

/// The first class `head` is confused with.
fn confusable_with(head: &str) -> Option<&'static str> {
    CONFUSABLE.iter().find_map(|(x, y)| {
        if *x == head {
            Some(*y)
        } else if *y == head {
            Some(*x)
        } else {
            None
        }
    })
}

fn round_to(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

/// FNV-1a over the seed, the image's size and pixels, and the phrase.
pub fn request_seed(seed: u64, image: &RgbImage, phrase: &str) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h = OFFSET;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(PRIME);
        }
    };
    eat(&seed.to_le_bytes());
    eat(&image.width.to_le_bytes());
    eat(&image.height.to_le_bytes());
    eat(&image.rgb);
    eat(phrase.as_bytes());
    splitmix64(h)
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;
    use crate::sim::scene::{Rgb, SceneObject};

    fn object(id: u32, label: &str, colour: Rgb, size: [f64; 3]) -> SceneObject {
        SceneObject {
            id,
            label: label.into(),
            centre: [0.0, 0.0, size[2] / 2.0],
            size,
            heading_rad: 0.0,
            colour,
            colour_name: None,
            attributes: Default::default(),
        }
    }

    /// A scene and a face painted by hand: rectangles in each object's colour.
    fn painted(objects: &[(SceneObject, [u32; 4])]) -> (VlmModel, RgbImage) {
        let scene = Scene {
            name: "painted".into(),
            description: None,
            spawn: Default::default(),
            objects: objects.iter().map(|(o, _)| o.clone()).collect(),
            structures: vec![],
            traversable: None,
        };
        let colours: HashMap<Rgb, u32> = objects.iter().map(|(o, _)| (o.colour, o.id)).collect();
        let (w, h) = (320u32, 320u32);
        let mut rgb = vec![128u8; (w * h * 3) as usize];
        for (o, [x0, y0, x1, y1]) in objects {
            for y in *y0..*y1 {
                for x in *x0..*x1 {
                    let i = ((y * w + x) * 3) as usize;
                    rgb[i..i + 3].copy_from_slice(&[o.colour.0, o.colour.1, o.colour.2]);
                }
            }
        }
        let model = VlmModel::new(&scene, VlmParams::exact(), Box::new(colours));
        let img = RgbImage {
            width: w,
            height: h,
            rgb,
        };
        (model, img)
    }

    fn ids_of(model: &VlmModel, img: &RgbImage, phrase: &str) -> Vec<[f64; 4]> {
        model
            .answer(phrase, img)
            .boxes
            .into_iter()
            .map(|b| b.bbox_2d)
            .collect()
    }

    #[test]
    fn one_box_per_matching_object_with_colour_and_size() {
        let blue = object(1, "chair", Rgb(40, 80, 200), [0.5, 0.5, 0.9]);
        let red = object(2, "chair", Rgb(200, 30, 30), [0.8, 0.8, 1.0]);
        let table = object(3, "coffee table", Rgb(120, 75, 40), [1.2, 0.6, 0.45]);
        let (model, img) = painted(&[
            (blue, [10, 100, 40, 160]),
            (red, [100, 90, 150, 170]),
            (table, [200, 150, 300, 190]),
        ]);
        assert_eq!(
            ids_of(&model, &img, "the chairs"),
            vec![[10.0, 100.0, 40.0, 160.0], [100.0, 90.0, 150.0, 170.0]]
        );
        assert_eq!(
            ids_of(&model, &img, "the blue chair"),
            vec![[10.0, 100.0, 40.0, 160.0]]
        );
        assert_eq!(
            ids_of(&model, &img, "the big chair"),
            vec![[100.0, 90.0, 150.0, 170.0]]
        );
        assert_eq!(
            ids_of(&model, &img, "the small chair"),
            vec![[10.0, 100.0, 40.0, 160.0]]
        );
        assert!(ids_of(&model, &img, "the green chair").is_empty());
        assert_eq!(ids_of(&model, &img, "a table near the sofa").len(), 1);
        assert!(ids_of(&model, &img, "the lamp").is_empty());
        let a = model.answer("the coffee table", &img);
        assert_eq!(a.boxes[0].label, "coffee table");
    }

    #[test]
    fn apparent_size_gives_the_distance_without_imperfections() {
        // 90 degree face, 320 px: focal 160 px. A 1.0 m tall object 80 px tall at the centre is at
        // depth 2 m; its middle 1 m (half its 2 m width) beyond.
        let o = object(1, "cabinet", Rgb(10, 200, 10), [2.0, 2.0, 1.0]);
        let (model, img) = painted(&[(o, [120, 120, 200, 200])]);
        let a = model.answer("cabinet", &img);
        assert_eq!(a.boxes.len(), 1);
        assert_eq!(a.boxes[0].distance_m, Some(3.0));
    }

    #[test]
    fn same_request_same_answer_and_imperfections_are_seeded() {
        let objs: Vec<(SceneObject, [u32; 4])> = (0..8)
            .map(|i| {
                let x = 10 + i * 38;
                (
                    object(
                        i + 1,
                        "chair",
                        Rgb(10 + i as u8 * 20, 90, 90),
                        [0.5, 0.5, 0.9],
                    ),
                    [x, 100, x + 30, 160],
                )
            })
            .collect();
        let (mut model, img) = painted(&objs);
        model.params = VlmParams::default();
        let a = model.answer("the chair", &img);
        assert_eq!(a, model.answer("the chair", &img));
        assert!(a.boxes.len() >= 6, "most are found: {}", a.boxes.len());
        let exact: Vec<_> = objs.iter().map(|(_, b)| b.map(f64::from)).collect();
        let moved = a
            .boxes
            .iter()
            .filter(|b| !exact.contains(&b.bbox_2d))
            .count();
        assert!(moved > 0, "jitter moves some boxes");
        for b in &a.boxes {
            let d = b.distance_m.unwrap_or(0.0);
            assert!(d > 0.3, "model distance {d}");
        }
        // Another seed gives another answer somewhere.
        model.params.seed = 1;
        assert_ne!(a, model.answer("the chair", &img));
    }
}
