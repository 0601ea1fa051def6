//! Which detector layout a model has, read from its inputs and outputs (never its file name). Pure.
//!
//! - [`Layout::NanoDet`]: one image input `[1, 3, H, W]`; pairs of outputs per level, a class tensor
//!   `[1, N, C]` (already sigmoid) and a box tensor `[1, N, 4 * bins]` (GFL), with N the anchors
//!   of a stride-s grid over the input (NanoDet-m: strides 8/16/32, C = 80, 11 bins).
//! - [`Layout::YoloBaked`]: the ultralytics YOLO-World export with its vocabulary baked in: one
//!   image input, one output `[1, 4 + K, N]`.
//! - [`Layout::YoloText`]: the open-vocabulary export: an image input and a text-embedding input
//!   `[1, K, D]` (K may be dynamic), one output `[1, 4 + K, N]`.
//!
//! Anything else is refused with a description of what was found.

use std::fmt;

/// A model input or output as the runtime reports it: dimensions `-1` where dynamic.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorInfo {
    pub name: String,
    pub shape: Vec<i64>,
    /// Whether the element type is `f32` (every layout here takes and gives `f32`).
    pub is_f32: bool,
}

impl fmt::Display for TensorInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let dims: Vec<String> = self
            .shape
            .iter()
            .map(|d| {
                if *d < 0 {
                    "?".to_string()
                } else {
                    d.to_string()
                }
            })
            .collect();
        write!(
            f,
            "{} [{}]{}",
            self.name,
            dims.join(", "),
            if self.is_f32 { "" } else { " (not f32)" }
        )
    }
}

/// The layout names a config can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayoutKind {
    NanoDet,
    YoloBaked,
    YoloText,
}

impl LayoutKind {
    pub fn as_str(self) -> &'static str {
        match self {
            LayoutKind::NanoDet => "nanodet",
            LayoutKind::YoloBaked => "yolo_baked",
            LayoutKind::YoloText => "yolo_text",
        }
    }
}

/// One NanoDet level: which outputs hold its class and box tensors.
#[derive(Debug, Clone, PartialEq)]
pub struct NanoLevelSpec {
    pub stride_px: u32,
    pub grid_w: u32,
    pub anchors: usize,
    pub class_output: usize,
    pub box_output: usize,
}

/// A recognised layout, with the tensor indices the detector reads.
#[derive(Debug, Clone, PartialEq)]
pub enum Layout {
    NanoDet {
        image_input: usize,
        input_w: u32,
        input_h: u32,
        num_classes: usize,
        bins: usize,
        /// Stride ascending (finest first).
        levels: Vec<NanoLevelSpec>,
    },
    YoloBaked {
        image_input: usize,
        input_w: u32,
        input_h: u32,
        /// K, when the output's class dimension is static.
        num_classes: Option<usize>,
    },
    YoloText {
        image_input: usize,
        text_input: usize,
        input_w: u32,
        input_h: u32,
        /// K per run, when the text input's class dimension is static (then a longer vocabulary
        /// runs in chunks of K, the last padded).
        classes_per_run: Option<usize>,
        /// D, when static.
        embed_dim: Option<usize>,
    },
}

impl Layout {
    pub fn kind(&self) -> LayoutKind {
        match self {
            Layout::NanoDet { .. } => LayoutKind::NanoDet,
            Layout::YoloBaked { .. } => LayoutKind::YoloBaked,
            Layout::YoloText { .. } => LayoutKind::YoloText,
        }
    }
}

/// The strides a NanoDet level may have.
const CANDIDATE_STRIDES_PX: [u32; 5] = [8, 16, 32, 64, 128];

fn describe(inputs: &[TensorInfo], outputs: &[TensorInfo]) -> String {
    let list = |ts: &[TensorInfo]| {
        ts.iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("; ")
    };
    format!(
        "inputs: {}; outputs: {}. Known layouts: NanoDet (one [1,3,H,W] input; pairs of [1,N,C] class \
         and [1,N,4*bins] box outputs per stride), YOLO-World with baked classes (one [1,3,H,W] input, \
         one [1,4+K,N] output), YOLO-World with text embeddings (inputs [1,3,H,W] and [1,K,D], one \
         [1,4+K,N] output)",
        list(inputs),
        list(outputs)
    )
}

/// A static dimension as `usize`, if it is one.
fn fixed(d: i64) -> Option<usize> {
    (d > 0).then_some(d as usize)
}

/// Whether `t` is an NCHW image input, and its (W, H) when static.
fn image_input(t: &TensorInfo) -> Option<(Option<u32>, Option<u32>)> {
    (t.is_f32 && t.shape.len() == 4 && t.shape[1] == 3 && t.shape[0] <= 1).then(|| {
        (
            fixed(t.shape[3]).map(|v| v as u32),
            fixed(t.shape[2]).map(|v| v as u32),
        )
    })
}

/// Classify a model. `default_input_px` sizes an image input whose H/W are dynamic;
/// `expected_classes` is the class count NanoDet's class tensors must have (the COCO table's 80,
/// or a sidecar's length).
pub fn classify(
    inputs: &[TensorInfo],
    outputs: &[TensorInfo],
    default_input_px: u32,
    expected_classes: usize,
) -> Result<Layout, String> {
    let unknown = || describe(inputs, outputs);
    let images: Vec<usize> = (0..inputs.len())
        .filter(|&i| image_input(&inputs[i]).is_some())
        .collect();
    let [image] = images[..] else {
        return Err(unknown());
    };
    let (w, h) = image_input(&inputs[image]).unwrap_or((None, None));
    let (input_w, input_h) = (w.unwrap_or(default_input_px), h.unwrap_or(default_input_px));
    let rank3 = |t: &TensorInfo| t.is_f32 && t.shape.len() == 3 && t.shape[0] <= 1;

    if inputs.len() == 1 && outputs.len() == 1 && rank3(&outputs[0]) {
        let rows = outputs[0].shape[1];
        if !(0..=4).contains(&rows) {
            return Ok(Layout::YoloBaked {
                image_input: image,
                input_w,
                input_h,
                num_classes: fixed(rows).map(|r| r - 4),
            });
        }
    }
    if inputs.len() == 2 && outputs.len() == 1 && rank3(&outputs[0]) {
        let text = 1 - image;
        if rank3(&inputs[text]) && outputs[0].shape[1] != 0 {
            return Ok(Layout::YoloText {
                image_input: image,
                text_input: text,
                input_w,
                input_h,
                classes_per_run: fixed(inputs[text].shape[1]),
                embed_dim: fixed(inputs[text].shape[2]),
            });
        }
    }
    if inputs.len() == 1
        && outputs.len() >= 2
        && outputs.len().is_multiple_of(2)
        && outputs
            .iter()
            .all(|t| rank3(t) && t.shape[1] > 0 && t.shape[2] > 0)
    {
        return nanodet_levels(outputs, input_w, input_h, expected_classes)
            .map(|(levels, bins)| Layout::NanoDet {
                image_input: image,
                input_w,
                input_h,
                num_classes: expected_classes,
                bins,
                levels,
            })
            .map_err(|why| format!("{why}; {}", unknown()));
    }
    Err(unknown())
}

fn nanodet_levels(
    outputs: &[TensorInfo],
    input_w: u32,
    input_h: u32,
    classes: usize,
) -> Result<(Vec<NanoLevelSpec>, usize), String> {
    let mut levels = Vec::new();
    let mut bins: Option<usize> = None;
    let mut used = vec![false; outputs.len()];
    for (ci, c) in outputs.iter().enumerate() {
        if c.shape[2] as usize != classes || used[ci] {
            continue;
        }
        let anchors = c.shape[1] as usize;
        let partner = (0..outputs.len()).find(|&bi| {
            bi != ci
                && !used[bi]
                && outputs[bi].shape[1] as usize == anchors
                && outputs[bi].shape[2] as usize != classes
        });
        let Some(bi) = partner else {
            return Err(format!(
                "class tensor {c} has no box tensor of {anchors} anchors"
            ));
        };
        let box_dim = outputs[bi].shape[2] as usize;
        if !box_dim.is_multiple_of(4) || box_dim < 8 {
            return Err(format!("box tensor {} is not 4 sides x bins", outputs[bi]));
        }
        if bins.is_some_and(|b| b != box_dim / 4) {
            return Err("levels disagree on the number of GFL bins".to_string());
        }
        bins = Some(box_dim / 4);
        let stride = CANDIDATE_STRIDES_PX
            .iter()
            .copied()
            .find(|s| (input_w.div_ceil(*s) as usize) * (input_h.div_ceil(*s) as usize) == anchors);
        let Some(stride_px) = stride else {
            return Err(format!(
                "{anchors} anchors match no stride of a {input_w}x{input_h} input"
            ));
        };
        used[ci] = true;
        used[bi] = true;
        levels.push(NanoLevelSpec {
            stride_px,
            grid_w: input_w.div_ceil(stride_px),
            anchors,
            class_output: ci,
            box_output: bi,
        });
    }
    if used.iter().any(|u| !u) {
        return Err(format!(
            "outputs unpaired (class tensors must have {classes} classes)"
        ));
    }
    levels.sort_by_key(|l| l.stride_px);
    Ok((levels, bins.unwrap_or(0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(name: &str, shape: &[i64]) -> TensorInfo {
        TensorInfo {
            name: name.to_string(),
            shape: shape.to_vec(),
            is_f32: true,
        }
    }

    #[test]
    fn nanodet_is_recognised_by_shapes_in_any_output_order() {
        let inputs = [t("input_1:0", &[1, 3, 416, 416])];
        let outputs = [
            t("a", &[1, 169, 80]),
            t("b", &[1, 169, 44]),
            t("c", &[1, 676, 80]),
            t("d", &[1, 2704, 80]),
            t("e", &[1, 676, 44]),
            t("f", &[1, 2704, 44]),
        ];
        let Ok(Layout::NanoDet { levels, bins, .. }) = classify(&inputs, &outputs, 640, 80) else {
            panic!("not NanoDet");
        };
        assert_eq!(bins, 11);
        let got: Vec<(u32, usize, usize)> = levels
            .iter()
            .map(|l| (l.stride_px, l.class_output, l.box_output))
            .collect();
        assert_eq!(got, vec![(8, 3, 5), (16, 2, 4), (32, 0, 1)]);
    }

    #[test]
    fn yolo_layouts_are_recognised_with_dynamic_dims() {
        let img = t("images", &[1, 3, -1, -1]);
        let baked = classify(
            std::slice::from_ref(&img),
            &[t("output0", &[1, 84, 8400])],
            640,
            80,
        );
        assert_eq!(
            baked,
            Ok(Layout::YoloBaked {
                image_input: 0,
                input_w: 640,
                input_h: 640,
                num_classes: Some(80)
            })
        );
        let text = classify(
            &[t("txt_feats", &[1, -1, 512]), img],
            &[t("output0", &[1, -1, 8400])],
            640,
            80,
        );
        assert_eq!(
            text,
            Ok(Layout::YoloText {
                image_input: 1,
                text_input: 0,
                input_w: 640,
                input_h: 640,
                classes_per_run: None,
                embed_dim: Some(512)
            })
        );
    }

    #[test]
    fn unknown_layouts_name_what_was_found() {
        let err = classify(
            &[t("images", &[1, 3, 64, 64])],
            &[t("logits", &[1, 10])],
            640,
            80,
        );
        assert!(err.is_err_and(|e| e.contains("logits [1, 10]") && e.contains("Known layouts")));
        // Six outputs whose anchors match no stride.
        let odd = classify(
            &[t("x", &[1, 3, 416, 416])],
            &[t("a", &[1, 100, 80]), t("b", &[1, 100, 44])],
            640,
            80,
        );
        assert!(odd.is_err_and(|e| e.contains("100 anchors")));
        // A grey (one-channel) input is no image input here.
        assert!(classify(&[t("x", &[1, 1, 64, 64])], &[t("o", &[1, 84, 10])], 640, 80).is_err());
    }
}
