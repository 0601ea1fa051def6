//! The detector and label-matcher seams of the perception process (ARCHITECTURE "Key types").
//!
//! A [`Detector`] turns one camera image (a gnomonic face of the panorama, RGB8) into labelled boxes
//! in that image's pixels, optionally with masks. Implementations: the ONNX detector
//! (`perception::onnx`) and the simulator's palette detector (`sim::detector`). The perception
//! loop lifts each detection with the lidar and fuses it into the object graph.
//!
//! A [`Segmenter`] is the optional segmentation stage: given a detector's boxes on one image, the
//! object's pixels inside each (a SAM-style promptable model, `perception::onnx::sam`). Without one
//! the perception loop erodes the box and relies on the lift's range split to keep the wall behind
//! out.
//!
//! A [`LabelMatcher`] scores how well a phrase names a class: the detector's vocabulary is a list of
//! class names, the model's phrases are free text ("the plant in a pot"), and the two meet through
//! the matcher (a text encoder, or a lexical fallback). The simulator's palette detector is handed
//! one by the wiring, so it honours the vocabulary through the same definition the server uses.

use std::fmt;
use std::sync::Arc;

use super::sensors::Image;

/// A per-pixel mask over a detection's box: `bits[row * width + col]` for the box-relative pixel
/// (`x0 + col`, `y0 + row`) of the image.
#[derive(Clone, PartialEq, Eq)]
pub struct Mask {
    /// Left column of the mask in image pixels.
    pub x0: u32,
    /// Top row of the mask in image pixels.
    pub y0: u32,
    pub width: u32,
    pub height: u32,
    pub bits: Vec<bool>,
}

impl fmt::Debug for Mask {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Mask")
            .field("x0", &self.x0)
            .field("y0", &self.y0)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("set", &self.area())
            .finish()
    }
}

impl Mask {
    /// A full rectangle: every pixel of `[x0, y0, x0 + width, y0 + height)` set.
    pub fn rect(x0: u32, y0: u32, width: u32, height: u32) -> Self {
        Mask {
            x0,
            y0,
            width,
            height,
            bits: vec![true; (width as usize) * (height as usize)],
        }
    }

    /// Whether image pixel (`x`, `y`) is inside the mask.
    pub fn contains(&self, x: i64, y: i64) -> bool {
        if x < self.x0 as i64 || y < self.y0 as i64 {
            return false;
        }
        let (c, r) = ((x - self.x0 as i64) as u32, (y - self.y0 as i64) as u32);
        if c >= self.width || r >= self.height {
            return false;
        }
        self.bits
            .get(r as usize * self.width as usize + c as usize)
            .copied()
            .unwrap_or(false)
    }

    /// Pixels set.
    pub fn area(&self) -> usize {
        self.bits.iter().filter(|b| **b).count()
    }
}

/// One detection in image pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The vocabulary class it was reported as (exactly one of [`Detector::vocabulary`]).
    pub label: String,
    /// Detector confidence in [0, 1].
    pub score: f64,
    /// `[x_min, y_min, x_max, y_max]` in image pixels.
    pub bbox_px: [f64; 4],
    /// The object's pixels, when the detector (or a segmentation stage) gives them.
    pub mask: Option<Mask>,
}

/// Why a detector failed. Every variant is an error value, never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectorError {
    /// The ONNX Runtime library is missing, fails to load, or is older than this build needs.
    #[error("ONNX Runtime unavailable: {0}")]
    Runtime(String),
    /// The model file is missing or unreadable.
    #[error("model file: {0}")]
    Model(String),
    /// The model's inputs and outputs match no layout this detector knows.
    #[error("unknown model layout: {0}")]
    Layout(String),
    /// Inference failed.
    #[error("inference: {0}")]
    Inference(String),
    /// The image is not what the detector takes (size, channels).
    #[error("image: {0}")]
    Image(String),
    /// The vocabulary was fixed when the model was exported; these classes are not in it.
    #[error("vocabulary fixed at export; not in it: {0:?}")]
    VocabFixed(Vec<String>),
}

impl DetectorError {
    /// Stable snake_case code.
    pub fn code(&self) -> &'static str {
        match self {
            DetectorError::Runtime(_) => "detector_runtime",
            DetectorError::Model(_) => "detector_model",
            DetectorError::Layout(_) => "detector_layout",
            DetectorError::Inference(_) => "detector_inference",
            DetectorError::Image(_) => "detector_image",
            DetectorError::VocabFixed(_) => "vocab_fixed",
        }
    }
}

/// An image in, labelled boxes out.
pub trait Detector: Send {
    /// A short name for traces and provenance ("palette", "onnx:nanodet-m").
    fn name(&self) -> &str;

    /// The classes the detector reports now. Every [`Detection::label`] is one of them.
    fn vocabulary(&self) -> Vec<String>;

    /// Whether the vocabulary was fixed when the model was made (a closed-set model, or a
    /// YOLO-World export with its classes baked in): [`Detector::set_vocabulary`] then accepts only
    /// subsets of it.
    fn vocabulary_fixed(&self) -> bool;

    /// Replace the vocabulary. A fixed-vocabulary detector refuses classes it does not have with
    /// [`DetectorError::VocabFixed`] and leaves its vocabulary unchanged.
    fn set_vocabulary(&mut self, classes: &[String]) -> Result<(), DetectorError>;

    /// Detections in `image` scoring at least `min_score`, after per-class non-maximum
    /// suppression. `stamp_ns` is the image's platform time (a simulated detector seeds its
    /// imperfections with it, so runs are reproducible).
    fn detect(
        &mut self,
        image: &Image,
        stamp_ns: u64,
        min_score: f64,
    ) -> Result<Vec<Detection>, DetectorError>;
}

/// The segmentation stage: masks for boxes a detector found on one image.
pub trait Segmenter: Send {
    /// A short name for traces ("onnx:sam_vit_b").
    fn name(&self) -> &str;

    /// One entry per box of `boxes_px` (`[x_min, y_min, x_max, y_max]` in `image`'s pixels): the
    /// object's pixels inside that box, or `None` where the stage finds no object there (the
    /// perception loop then falls back to the eroded box). Errors use the detector's codes.
    fn segment(
        &mut self,
        image: &Image,
        boxes_px: &[[f64; 4]],
    ) -> Result<Vec<Option<Mask>>, DetectorError>;
}

/// How well a phrase names a class.
pub trait LabelMatcher: Send + Sync {
    /// A short name for traces ("minilm", "lexical").
    fn name(&self) -> &str;

    /// The model file a learned matcher runs, for the record (a run's report names it: two
    /// matchers, or two models, are two instruments); `None` for a rule-based one.
    fn model(&self) -> Option<&ModelFile> {
        None
    }

    /// Similarity of two phrases in [0, 1]; symmetric; 1 for phrases that name the same thing.
    fn similarity(&self, a: &str, b: &str) -> f64;

    /// The similarity at and above which two phrases count as the same class.
    fn threshold(&self) -> f64;

    /// The class of `classes` that best matches `phrase`, with its similarity, when it clears the
    /// threshold. Ties go to the earlier class.
    fn best_match(&self, phrase: &str, classes: &[String]) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (i, c) in classes.iter().enumerate() {
            let s = self.similarity(phrase, c);
            if s >= self.threshold() && best.is_none_or(|(_, b)| s > b) {
                best = Some((i, s));
            }
        }
        best
    }

    /// Whether the two phrases name the same class.
    fn same(&self, a: &str, b: &str) -> bool {
        self.similarity(a, b) >= self.threshold()
    }
}

/// A model file as a record names it: its file name and the SHA-256 of its bytes (lowercase hex).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub struct ModelFile {
    pub file: String,
    pub sha256: String,
}

impl ModelFile {
    /// Name and hash the file at `path` (read once, in blocks).
    pub fn read(path: &std::path::Path) -> std::io::Result<Self> {
        use sha2::Digest;
        use std::io::Read;
        let mut f = std::fs::File::open(path)?;
        let mut hasher = sha2::Sha256::new();
        let mut buf = vec![0u8; 1 << 16];
        loop {
            let n = f.read(&mut buf)?;
            if n == 0 {
                break;
            }
            hasher.update(&buf[..n]);
        }
        let sha256 = hasher
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let file = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(ModelFile { file, sha256 })
    }
}

/// A shared matcher, as the wiring hands it around.
pub type SharedMatcher = Arc<dyn LabelMatcher>;
