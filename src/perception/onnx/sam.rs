//! [`SamSegmenter`]: the optional segmentation stage ([`Segmenter`]) over a SAM-style pair of ONNX
//! models, an image encoder and a promptable mask decoder, as segment-anything's exporter and the
//! SAM 2 exporters users run produce them.
//!
//! Per image: one encoder run (the image resized to the encoder's square input, SAM-normalised),
//! then one decoder run per box, prompted with the box's corners (point labels 2 and 3, in the
//! encoder's input frame). The decoder's inputs are recognised by name: every encoder output feeds
//! the decoder input of the same name (`image_embeddings`, SAM 2's `image_embed` and
//! `high_res_feats_*`); `point_coords`, `point_labels`, `mask_input` (zeros), `has_mask_input` (0) and
//! `orig_im_size` are filled in; any other input is a layout error. Of its outputs, `masks` (else the
//! first rank-4 output) holds the logits, and `iou_predictions` / `iou_scores` picks the best of
//! several masks.
//!
//! Geometry: SAM 1 resizes the longest side to the input side and pads the rest with zeros (its
//! decoder takes `orig_im_size`); SAM 2 stretches the image to the square. `auto` picks by that
//! input. A mask the size of the image is read directly; a low-resolution one (`[.., L, L]` over the
//! model frame) is sampled bilinearly at each pixel's centre ([`mask_from_logits`]), which is the
//! documented postprocessing `scripts/onnx/make_tiny_sam.py` mirrors for the reference fixture.
//! Only the box's pixels are kept: a mask is an object inside a detection, never beyond it.

use std::path::PathBuf;

use ort::session::Session;

use super::layout::TensorInfo;
use super::preprocess::{check_rgb8, resize_rgb};
use super::runtime::{self, OutputTensor, tensor_infos};
use crate::contract::detect::{DetectorError, Mask, Segmenter};
use crate::contract::sensors::Image;

/// SAM's pixel mean, RGB, of 255 (segment-anything `Sam.pixel_mean`).
const SAM_MEAN: [f32; 3] = [123.675, 116.28, 103.53];
/// SAM's pixel standard deviation, RGB, of 255.
const SAM_STD: [f32; 3] = [58.395, 57.12, 57.375];
/// SAM's box prompt labels: top-left corner, bottom-right corner.
const BOX_LABELS: [f32; 2] = [2.0, 3.0];

/// How the image goes into the encoder's square input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SamResize {
    /// SAM 1 when the decoder takes `orig_im_size`, else SAM 2.
    Auto,
    /// SAM 1: the longest side to the input side, zero padding at the bottom and right.
    LongestSide,
    /// SAM 2: both sides to the input side.
    Stretch,
}

/// What the segmenter needs from the configuration (`[segmenter]`, `config::SegmenterSection`).
#[derive(Debug, Clone, PartialEq)]
pub struct SamParams {
    pub encoder_path: PathBuf,
    pub decoder_path: PathBuf,
    pub resize: SamResize,
    /// Encoder input side for a model whose input size is dynamic (SAM: 1024).
    pub input_size_px: u32,
    /// A pixel is the object where the decoder's logit exceeds this (SAM's `mask_threshold`: 0).
    pub mask_threshold: f64,
    /// A mask covering less than this fraction of its box is no object found: the loop falls back
    /// to the eroded box.
    pub min_box_fraction: f64,
    /// `libonnxruntime.so`; `None`: the one this process already loaded (else an error).
    pub ort_library: Option<PathBuf>,
    pub intra_op_threads: usize,
}

impl SamParams {
    /// SAM's defaults for a pair of model files.
    pub fn new(encoder: impl Into<PathBuf>, decoder: impl Into<PathBuf>) -> SamParams {
        SamParams {
            encoder_path: encoder.into(),
            decoder_path: decoder.into(),
            resize: SamResize::Auto,
            input_size_px: 1024,
            mask_threshold: 0.0,
            min_box_fraction: 0.05,
            ort_library: None,
            intra_op_threads: 2,
        }
    }
}

/// Where a decoder input's values come from.
#[derive(Debug, Clone, PartialEq, Eq)]
enum DecoderFeed {
    /// The encoder output of this index.
    Encoder(usize),
    PointCoords,
    PointLabels,
    /// Zeros of this shape.
    MaskInput(Vec<usize>),
    HasMaskInput,
    OrigImSize,
}

/// The recognised pair.
#[derive(Debug, Clone, PartialEq)]
pub struct SamLayout {
    pub input_side_px: u32,
    pub resize: SamResize,
    encoder_input: String,
    encoder_outputs: Vec<String>,
    feeds: Vec<(String, DecoderFeed)>,
    mask_output: usize,
    iou_output: Option<usize>,
}

fn static_dims(t: &TensorInfo, fallback: usize) -> Vec<usize> {
    t.shape
        .iter()
        .map(|&d| if d > 0 { d as usize } else { fallback })
        .collect()
}

/// Recognise an encoder/decoder pair from their inputs and outputs. Pure.
pub fn classify_sam(
    enc_in: &[TensorInfo],
    enc_out: &[TensorInfo],
    dec_in: &[TensorInfo],
    dec_out: &[TensorInfo],
    params: &SamParams,
) -> Result<SamLayout, String> {
    let describe = |ts: &[TensorInfo]| {
        ts.iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("; ")
    };
    let [image] = enc_in else {
        return Err(format!(
            "an encoder takes one image, this one takes {}",
            describe(enc_in)
        ));
    };
    let square = image.shape.len() == 4
        && image.is_f32
        && matches!(image.shape[1], 3 | -1)
        && (image.shape[2] == image.shape[3] || image.shape[2] <= 0 || image.shape[3] <= 0);
    if !square {
        return Err(format!(
            "the encoder's input is not a square [1,3,S,S] float image: {image}"
        ));
    }
    let input_side_px = [image.shape[2], image.shape[3]]
        .into_iter()
        .find(|&d| d > 0)
        .map_or(params.input_size_px, |d| d as u32);
    if enc_out.is_empty() || enc_out.iter().any(|t| !t.is_f32) {
        return Err(format!(
            "the encoder's outputs are not float embeddings: {}",
            describe(enc_out)
        ));
    }
    let mut feeds = Vec::with_capacity(dec_in.len());
    for t in dec_in {
        let feed = match t.name.as_str() {
            "point_coords" => DecoderFeed::PointCoords,
            "point_labels" => DecoderFeed::PointLabels,
            "mask_input" => DecoderFeed::MaskInput(static_dims(t, 1)),
            "has_mask_input" => DecoderFeed::HasMaskInput,
            "orig_im_size" => DecoderFeed::OrigImSize,
            name => match enc_out.iter().position(|o| o.name == name) {
                Some(i) => DecoderFeed::Encoder(i),
                None => {
                    return Err(format!(
                        "the decoder's input {t} is neither an encoder output ({}) nor a SAM prompt input",
                        describe(enc_out)
                    ));
                }
            },
        };
        feeds.push((t.name.clone(), feed));
    }
    for needed in ["point_coords", "point_labels"] {
        if !feeds.iter().any(|(n, _)| n == needed) {
            return Err(format!(
                "the decoder has no {needed} input: {}",
                describe(dec_in)
            ));
        }
    }
    if !feeds
        .iter()
        .any(|(_, f)| matches!(f, DecoderFeed::Encoder(_)))
    {
        return Err("the decoder takes none of the encoder's outputs".into());
    }
    let mask_output = dec_out
        .iter()
        .position(|t| t.name == "masks")
        .or_else(|| dec_out.iter().position(|t| t.shape.len() == 4))
        .ok_or_else(|| format!("the decoder gives no masks: {}", describe(dec_out)))?;
    let iou_output = dec_out
        .iter()
        .position(|t| matches!(t.name.as_str(), "iou_predictions" | "iou_scores"));
    let resize = match params.resize {
        SamResize::Auto if feeds.iter().any(|(_, f)| *f == DecoderFeed::OrigImSize) => {
            SamResize::LongestSide
        }
        SamResize::Auto => SamResize::Stretch,
        r => r,
    };
    Ok(SamLayout {
        input_side_px,
        resize,
        encoder_input: image.name.clone(),
        encoder_outputs: enc_out.iter().map(|t| t.name.clone()).collect(),
        feeds,
        mask_output,
        iou_output,
    })
}

/// The model-frame scale of each image axis: model pixel = scale * image pixel.
pub fn frame_scale(resize: SamResize, side_px: u32, width: u32, height: u32) -> (f64, f64) {
    let side = side_px as f64;
    match resize {
        SamResize::Stretch => (side / width.max(1) as f64, side / height.max(1) as f64),
        SamResize::LongestSide | SamResize::Auto => {
            let s = side / width.max(height).max(1) as f64;
            (s, s)
        }
    }
}

/// The encoder's input: resized (PIL bilinear), SAM-normalised, zero-padded, NCHW.
pub fn encoder_tensor(image: &Image, resize: SamResize, side_px: u32) -> Vec<f32> {
    let side = side_px as usize;
    let (sx, sy) = frame_scale(resize, side_px, image.width, image.height);
    // segment-anything's ResizeLongestSide: int(size * scale + 0.5).
    let nw = ((image.width as f64 * sx + 0.5) as usize).clamp(1, side);
    let nh = ((image.height as f64 * sy + 0.5) as usize).clamp(1, side);
    let rgb = resize_rgb(image, nw as u32, nh as u32);
    let mut out = vec![0f32; 3 * side * side];
    for y in 0..nh {
        for x in 0..nw {
            for c in 0..3 {
                out[c * side * side + y * side + x] =
                    (rgb[(y * nw + x) * 3 + c] - SAM_MEAN[c]) / SAM_STD[c];
            }
        }
    }
    out
}

/// Where a mask's logits lie: `Image` (one per image pixel) or `Frame` (a grid over the model's
/// square input frame, of side `side_px`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LogitGrid {
    Image,
    Frame { side_px: u32, scale: (f64, f64) },
}

/// One mask's logits: `rows` x `cols`, row-major, lying on `grid`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogitMap<'a> {
    pub values: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub grid: LogitGrid,
}

/// The mask inside `box_px` from one logit map: each image pixel's centre mapped onto the grid,
/// the logit sampled bilinearly with edges clamped, set above `threshold`. Pure; `None` when the
/// box holds no pixel of the image.
pub fn mask_from_logits(
    map: LogitMap<'_>,
    box_px: [f64; 4],
    image_w: u32,
    image_h: u32,
    threshold: f64,
) -> Option<Mask> {
    let LogitMap {
        values: logits,
        rows,
        cols,
        grid,
    } = map;
    let x0 = box_px[0].floor().max(0.0) as u32;
    let y0 = box_px[1].floor().max(0.0) as u32;
    let x1 = (box_px[2].ceil().max(0.0) as u32).min(image_w);
    let y1 = (box_px[3].ceil().max(0.0) as u32).min(image_h);
    if x1 <= x0 || y1 <= y0 || rows == 0 || cols == 0 || logits.len() < rows * cols {
        return None;
    }
    let at = |r: usize, c: usize| logits[r * cols + c] as f64;
    let sample = |x: u32, y: u32| -> f64 {
        let (a, b) = match grid {
            LogitGrid::Image => return at(y as usize, x as usize),
            LogitGrid::Frame { side_px, scale } => {
                let side = side_px.max(1) as f64;
                (
                    (x as f64 + 0.5) * scale.0 * cols as f64 / side - 0.5,
                    (y as f64 + 0.5) * scale.1 * rows as f64 / side - 0.5,
                )
            }
        };
        let a = a.clamp(0.0, cols as f64 - 1.0);
        let b = b.clamp(0.0, rows as f64 - 1.0);
        let (ia, ib) = (a.floor() as usize, b.floor() as usize);
        let (ja, jb) = ((ia + 1).min(cols - 1), (ib + 1).min(rows - 1));
        let (fa, fb) = (a - ia as f64, b - ib as f64);
        (1.0 - fa) * (1.0 - fb) * at(ib, ia)
            + fa * (1.0 - fb) * at(ib, ja)
            + (1.0 - fa) * fb * at(jb, ia)
            + fa * fb * at(jb, ja)
    };
    if grid == LogitGrid::Image && (rows < y1 as usize || cols < x1 as usize) {
        return None;
    }
    let (w, h) = (x1 - x0, y1 - y0);
    let mut bits = Vec::with_capacity((w * h) as usize);
    for y in y0..y1 {
        for x in x0..x1 {
            bits.push(sample(x, y) > threshold);
        }
    }
    Some(Mask {
        x0,
        y0,
        width: w,
        height: h,
        bits,
    })
}

/// The segmentation stage over a SAM-style encoder/decoder pair.
pub struct SamSegmenter {
    encoder: Session,
    decoder: Session,
    layout: SamLayout,
    name: String,
    mask_threshold: f64,
    min_box_fraction: f64,
}

impl std::fmt::Debug for SamSegmenter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SamSegmenter")
            .field("name", &self.name)
            .field("layout", &self.layout)
            .finish()
    }
}

impl SamSegmenter {
    /// Load the runtime (once per process) and both models, and recognise the pair.
    pub fn open(params: &SamParams) -> Result<SamSegmenter, DetectorError> {
        let lib = params.ort_library.as_deref();
        let encoder = runtime::session(lib, &params.encoder_path, params.intra_op_threads)?;
        let decoder = runtime::session(lib, &params.decoder_path, params.intra_op_threads)?;
        let layout = classify_sam(
            &tensor_infos(encoder.inputs()),
            &tensor_infos(encoder.outputs()),
            &tensor_infos(decoder.inputs()),
            &tensor_infos(decoder.outputs()),
            params,
        )
        .map_err(|e| {
            DetectorError::Layout(format!(
                "{} + {}: {e}",
                params.encoder_path.display(),
                params.decoder_path.display()
            ))
        })?;
        let name = format!(
            "onnx:{}",
            params
                .decoder_path
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default()
        );
        tracing::info!(segmenter = %name, side = layout.input_side_px, resize = ?layout.resize,
            "SAM segmenter loaded");
        Ok(SamSegmenter {
            encoder,
            decoder,
            layout,
            name,
            mask_threshold: params.mask_threshold,
            min_box_fraction: params.min_box_fraction,
        })
    }

    pub fn layout(&self) -> &SamLayout {
        &self.layout
    }

    /// The mask of one box from the decoder's outputs: the best-scored mask, sampled over the box.
    fn mask_of(
        &self,
        outputs: &[(String, OutputTensor)],
        box_px: [f64; 4],
        image: &Image,
        scale: (f64, f64),
    ) -> Result<Option<Mask>, DetectorError> {
        let Some((_, (shape, data))) = outputs.get(self.layout.mask_output) else {
            return Err(DetectorError::Inference("the decoder gave no masks".into()));
        };
        let dims: Vec<usize> = shape.iter().map(|&d| d.max(0) as usize).collect();
        let &[_, count, rows, cols] = dims.as_slice() else {
            return Err(DetectorError::Inference(format!(
                "masks of shape {shape:?}"
            )));
        };
        if count == 0 || data.len() < count * rows * cols {
            return Err(DetectorError::Inference(format!(
                "masks of shape {shape:?} with {} values",
                data.len()
            )));
        }
        let scores: Vec<f32> = self
            .layout
            .iou_output
            .and_then(|i| outputs.get(i))
            .map(|(_, (_, s))| s.clone())
            .unwrap_or_default();
        let best = (0..count)
            .max_by(|&a, &b| {
                let (sa, sb) = (
                    scores.get(a).copied().unwrap_or(0.0),
                    scores.get(b).copied().unwrap_or(0.0),
                );
                sa.total_cmp(&sb).then(b.cmp(&a))
            })
            .unwrap_or(0);
        let plane = &data[best * rows * cols..(best + 1) * rows * cols];
        let grid = if (rows, cols) == (image.height as usize, image.width as usize) {
            LogitGrid::Image
        } else {
            LogitGrid::Frame {
                side_px: self.layout.input_side_px,
                scale,
            }
        };
        let map = LogitMap {
            values: plane,
            rows,
            cols,
            grid,
        };
        let mask = mask_from_logits(map, box_px, image.width, image.height, self.mask_threshold);
        Ok(mask.filter(|m| {
            let cells = (m.width as usize * m.height as usize).max(1);
            m.area() as f64 >= self.min_box_fraction * cells as f64
        }))
    }
}

impl Segmenter for SamSegmenter {
    fn name(&self) -> &str {
        &self.name
    }

    fn segment(
        &mut self,
        image: &Image,
        boxes_px: &[[f64; 4]],
    ) -> Result<Vec<Option<Mask>>, DetectorError> {
        if boxes_px.is_empty() {
            return Ok(Vec::new());
        }
        check_rgb8(image)?;
        let side = self.layout.input_side_px;
        let input = encoder_tensor(image, self.layout.resize, side);
        let embeddings = runtime::run_f32(
            &mut self.encoder,
            vec![(
                self.layout.encoder_input.clone(),
                vec![1, 3, side as usize, side as usize],
                &input[..],
            )],
        )?;
        if embeddings.len() != self.layout.encoder_outputs.len() {
            return Err(DetectorError::Inference(format!(
                "the encoder gave {} outputs, {} expected",
                embeddings.len(),
                self.layout.encoder_outputs.len()
            )));
        }
        let scale = frame_scale(self.layout.resize, side, image.width, image.height);
        let labels = BOX_LABELS;
        let orig = [image.height as f32, image.width as f32];
        let has_mask = [0f32];
        // No previous mask: `mask_input` is zeros and `has_mask_input` 0.
        let zeros_len = self.layout.feeds.iter().find_map(|(_, f)| match f {
            DecoderFeed::MaskInput(shape) => Some(shape.iter().product::<usize>()),
            _ => None,
        });
        let zeros = vec![0f32; zeros_len.unwrap_or(0)];
        let mut masks = Vec::with_capacity(boxes_px.len());
        for b in boxes_px {
            let coords = [
                (b[0] * scale.0) as f32,
                (b[1] * scale.1) as f32,
                (b[2] * scale.0) as f32,
                (b[3] * scale.1) as f32,
            ];
            let mut feeds: Vec<(String, Vec<usize>, &[f32])> =
                Vec::with_capacity(self.layout.feeds.len());
            for (name, feed) in &self.layout.feeds {
                let (shape, data): (Vec<usize>, &[f32]) = match feed {
                    DecoderFeed::Encoder(i) => {
                        let (shape, data) = &embeddings[*i].1;
                        (shape.iter().map(|&d| d.max(0) as usize).collect(), data)
                    }
                    DecoderFeed::PointCoords => (vec![1, 2, 2], &coords),
                    DecoderFeed::PointLabels => (vec![1, 2], &labels),
                    DecoderFeed::MaskInput(shape) => (shape.clone(), &zeros),
                    DecoderFeed::HasMaskInput => (vec![1], &has_mask),
                    DecoderFeed::OrigImSize => (vec![2], &orig),
                };
                feeds.push((name.clone(), shape, data));
            }
            let outputs = runtime::run_f32(&mut self.decoder, feeds)?;
            masks.push(self.mask_of(&outputs, *b, image, scale)?);
        }
        Ok(masks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(name: &str, shape: &[i64]) -> TensorInfo {
        TensorInfo {
            name: name.into(),
            shape: shape.to_vec(),
            is_f32: true,
        }
    }

    #[test]
    fn a_sam1_pair_is_recognised_by_name_and_a_foreign_input_is_refused() {
        let enc_in = [info("images", &[1, 3, 1024, 1024])];
        let enc_out = [info("image_embeddings", &[1, 256, 64, 64])];
        let mut dec_in = vec![
            info("image_embeddings", &[1, 256, 64, 64]),
            info("point_coords", &[1, -1, 2]),
            info("point_labels", &[1, -1]),
            info("mask_input", &[1, 1, 256, 256]),
            info("has_mask_input", &[1]),
            info("orig_im_size", &[2]),
        ];
        let dec_out = [
            info("masks", &[-1, -1, -1, -1]),
            info("iou_predictions", &[-1, 4]),
        ];
        let p = SamParams::new("e.onnx", "d.onnx");
        let l = classify_sam(&enc_in, &enc_out, &dec_in, &dec_out, &p).expect("a SAM 1 pair");
        assert_eq!((l.input_side_px, l.resize), (1024, SamResize::LongestSide));
        assert_eq!((l.mask_output, l.iou_output), (0, Some(1)));
        dec_in.push(info("text_prompt", &[1, 77]));
        let e = classify_sam(&enc_in, &enc_out, &dec_in, &dec_out, &p).unwrap_err();
        assert!(e.contains("text_prompt"), "{e}");
    }

    #[test]
    fn a_sam2_pair_without_orig_size_stretches() {
        let enc_in = [info("image", &[1, 3, 1024, 1024])];
        let enc_out = [
            info("high_res_feats_0", &[1, 32, 256, 256]),
            info("high_res_feats_1", &[1, 64, 128, 128]),
            info("image_embed", &[1, 256, 64, 64]),
        ];
        let dec_in = [
            info("image_embed", &[1, 256, 64, 64]),
            info("high_res_feats_0", &[1, 32, 256, 256]),
            info("high_res_feats_1", &[1, 64, 128, 128]),
            info("point_coords", &[-1, -1, 2]),
            info("point_labels", &[-1, -1]),
            info("mask_input", &[-1, 1, 256, 256]),
            info("has_mask_input", &[-1]),
        ];
        let dec_out = [
            info("iou_predictions", &[-1, 3]),
            info("low_res_masks", &[-1, 3, 256, 256]),
        ];
        let p = SamParams::new("e.onnx", "d.onnx");
        let l = classify_sam(&enc_in, &enc_out, &dec_in, &dec_out, &p).expect("a SAM 2 pair");
        assert_eq!(l.resize, SamResize::Stretch);
        assert_eq!((l.mask_output, l.iou_output), (1, Some(0)));
        assert!(l.feeds.contains(&(
            "mask_input".into(),
            DecoderFeed::MaskInput(vec![1, 1, 256, 256])
        )));
    }

    #[test]
    fn low_resolution_logits_sample_onto_the_box() {
        // A 4x4 grid over a 16 px frame; an 8x16 image (longest side 16, scale 1) whose left half
        // of the grid is positive: the mask is the box's pixels left of x = 8.
        let mut logits = vec![-1.0f32; 16];
        for r in 0..4 {
            logits[r * 4] = 1.0;
            logits[r * 4 + 1] = 1.0;
        }
        let grid = LogitGrid::Frame {
            side_px: 16,
            scale: (1.0, 1.0),
        };
        let map = LogitMap {
            values: &logits,
            rows: 4,
            cols: 4,
            grid,
        };
        let m = mask_from_logits(map, [2.0, 1.0, 12.0, 7.0], 16, 8, 0.0).expect("a mask");
        assert_eq!((m.x0, m.y0, m.width, m.height), (2, 1, 10, 6));
        assert!(m.contains(2, 1) && m.contains(7, 6));
        assert!(!m.contains(8, 3) && !m.contains(11, 3));
        assert_eq!(m.area(), 6 * 6);
        // A box outside the image has no mask.
        assert!(mask_from_logits(map, [20.0, 1.0, 30.0, 7.0], 16, 8, 0.0).is_none());
    }
}
