//! Output tensors -> boxes in image pixels: NanoDet's Generalized Focal Loss heads, the ultralytics
//! `[1, 4 + K, N]` head, then the class choice, score floor, clamping and per-class NMS. Pure.
//!
//! Both decoders turn every anchor into one box (image pixels) and a row of class scores; then
//! [`select`] keeps, per anchor, the best class the caller admits, drops anchors under the floor,
//! clamps boxes to the image and runs greedy per-class NMS (the paper's IoU 0.5). The same
//! definitions are in `scripts/onnx/detect_ref.py`, which wrote the reference fixtures.

use super::preprocess::Letterbox;

/// Anchors decoded: `boxes[n]` is `[x0, y0, x1, y1]` in image pixels; `scores[c * anchors + n]`
/// the score of class `c` at anchor `n`.
#[derive(Debug, Clone, PartialEq)]
pub struct Anchors {
    pub boxes: Vec<[f64; 4]>,
    pub scores: Vec<f32>,
    pub classes: usize,
}

impl Anchors {
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }
}

/// One kept box: a class index into the decoder's class list.
#[derive(Debug, Clone, PartialEq)]
pub struct Kept {
    pub class: usize,
    pub score: f64,
    pub bbox_px: [f64; 4],
}

/// IoU of two `[x0, y0, x1, y1]` boxes (continuous pixel coordinates).
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Per anchor the best admitted class (`admit[c]`), at least `min_score`; boxes clamped to
/// `image_w` x `image_h`; greedy per-class NMS suppressing IoU above `nms_iou`. Best first; ties keep
/// anchor order.
pub fn select(
    anchors: &Anchors,
    admit: &[bool],
    min_score: f64,
    nms_iou: f64,
    image_w: f64,
    image_h: f64,
) -> Vec<Kept> {
    let n = anchors.len();
    let mut candidates: Vec<Kept> = Vec::new();
    for (a, bbox) in anchors.boxes.iter().enumerate() {
        let mut best: Option<(usize, f32)> = None;
        for c in 0..anchors.classes {
            if !admit.get(c).copied().unwrap_or(false) {
                continue;
            }
            let s = anchors.scores[c * n + a];
            if best.is_none_or(|(_, b)| s > b) {
                best = Some((c, s));
            }
        }
        let Some((class, score)) = best else { continue };
        // NaN scores fail this comparison and are dropped.
        if (score as f64) >= min_score {
            candidates.push(Kept {
                class,
                score: score as f64,
                bbox_px: [
                    bbox[0].clamp(0.0, image_w),
                    bbox[1].clamp(0.0, image_h),
                    bbox[2].clamp(0.0, image_w),
                    bbox[3].clamp(0.0, image_h),
                ],
            });
        }
    }
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Kept> = Vec::new();
    for c in candidates {
        let suppressed = kept
            .iter()
            .any(|k| k.class == c.class && iou(&k.bbox_px, &c.bbox_px) > nms_iou);
        if !suppressed {
            kept.push(c);
        }
    }
    kept
}

/// One NanoDet level: the flat `[1, N, C]` class tensor and `[1, N, 4 * bins]` box tensor.
pub struct NanoLevel<'a> {
    pub stride_px: u32,
    pub grid_w: u32,
    pub classes: &'a [f32],
    pub boxes: &'a [f32],
}

/// Decode NanoDet's GFL heads: for each side a softmax over `bins` distances, whose expectation
/// times the stride is the distance from the cell centre `((col + 0.5) s, (row + 0.5) s)` to that
/// side (left, top, right, bottom). The input was a plain resize, so input pixels scale back by
/// `image / input` per axis. Levels are taken in the order given (the detector passes stride 8
/// first, as the reference does).
pub fn nanodet(
    levels: &[NanoLevel<'_>],
    num_classes: usize,
    bins: usize,
    input_w: u32,
    input_h: u32,
    image_w: u32,
    image_h: u32,
) -> Anchors {
    let (sx, sy) = (
        image_w as f64 / input_w as f64,
        image_h as f64 / input_h as f64,
    );
    let total: usize = levels.iter().map(|l| l.classes.len() / num_classes).sum();
    let mut boxes = Vec::with_capacity(total);
    let mut scores = vec![0f32; total * num_classes];
    let mut base = 0;
    for level in levels {
        let count = level.classes.len() / num_classes;
        let stride = level.stride_px as f64;
        for a in 0..count {
            let (col, row) = (
                (a as u32 % level.grid_w) as f64,
                (a as u32 / level.grid_w) as f64,
            );
            let (cx, cy) = ((col + 0.5) * stride, (row + 0.5) * stride);
            let mut dist = [0f64; 4];
            for (side, d) in dist.iter_mut().enumerate() {
                let logits = &level.boxes[(a * 4 + side) * bins..(a * 4 + side + 1) * bins];
                *d = softmax_expectation(logits) * stride;
            }
            boxes.push([
                (cx - dist[0]) * sx,
                (cy - dist[1]) * sy,
                (cx + dist[2]) * sx,
                (cy + dist[3]) * sy,
            ]);
            for c in 0..num_classes {
                scores[c * total + base + a] = level.classes[a * num_classes + c];
            }
        }
        base += count;
    }
    Anchors {
        boxes,
        scores,
        classes: num_classes,
    }
}

/// `sum_i i * softmax(logits)_i`.
fn softmax_expectation(logits: &[f32]) -> f64 {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for (i, &l) in logits.iter().enumerate() {
        let e = (l as f64 - max).exp();
        num += i as f64 * e;
        den += e;
    }
    if den > 0.0 { num / den } else { 0.0 }
}

/// The ultralytics head `[1, 4 + K, N]`: rows cx, cy, w, h (input pixels), then K class scores
/// (no objectness). Only the first `keep_classes` score rows are read (padding of an
/// open-vocabulary run is skipped); boxes go back through the letterbox.
pub fn yolo_boxes(output: &[f32], anchors: usize, letterbox: &Letterbox) -> Vec<[f64; 4]> {
    (0..anchors)
        .map(|n| {
            let cx = output[n] as f64;
            let cy = output[anchors + n] as f64;
            let w = output[2 * anchors + n] as f64;
            let h = output[3 * anchors + n] as f64;
            let (x0, y0) = letterbox.to_image(cx - w / 2.0, cy - h / 2.0);
            let (x1, y1) = letterbox.to_image(cx + w / 2.0, cy + h / 2.0);
            [x0, y0, x1, y1]
        })
        .collect()
}

/// The class-score rows `[4, 4 + keep_classes)` of an ultralytics head, class-major.
pub fn yolo_scores(output: &[f32], anchors: usize, keep_classes: usize) -> &[f32] {
    &output[4 * anchors..(4 + keep_classes) * anchors]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nms_is_per_class_and_suppresses_above_the_threshold_only() {
        let anchors = Anchors {
            boxes: vec![
                [0.0, 0.0, 10.0, 10.0],
                [0.0, 0.0, 10.0, 9.0],  // IoU 0.9 with the first
                [0.0, 0.0, 10.0, 5.0],  // IoU 0.5 exactly: kept
                [0.0, 0.0, 10.0, 10.0], // same box, other class: kept
                [-5.0, 2.0, 30.0, 8.0], // clamped to the 20 x 20 image
            ],
            // Two classes, class-major.
            scores: vec![0.9, 0.8, 0.7, 0.1, 0.3, 0.0, 0.0, 0.0, 0.6, 0.0],
            classes: 2,
        };
        let kept = select(&anchors, &[true, true], 0.25, 0.5, 20.0, 20.0);
        let got: Vec<(usize, f64)> = kept.iter().map(|k| (k.class, k.score)).collect();
        assert_eq!(got.len(), 4, "{kept:?}");
        assert_eq!(got[0].0, 0);
        assert!((got[1].1 - 0.7).abs() < 1e-6 && (got[2].1 - 0.6).abs() < 1e-6);
        assert_eq!(kept[3].bbox_px, [0.0, 2.0, 20.0, 8.0]);
        // A class not admitted is not reported, and the anchor falls back to its best admitted class
        // only if that one clears the floor.
        let kept = select(&anchors, &[false, true], 0.25, 0.5, 20.0, 20.0);
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0].class, 1);
    }

    #[test]
    fn gfl_decode_takes_the_softmax_expectation_times_stride_from_the_cell_centre() {
        // One 2 x 1 level at stride 8 (a 16 x 8 input), bins 3: a one-hot-ish side at bin 2
        // (distance 2 * 8 = 16) and an even split of bins 0 and 2 (distance 8).
        let big = 50.0f32;
        let one_hot_2 = [0.0, 0.0, big];
        let split = [big, 0.0, big];
        let mut boxes = Vec::new();
        for _anchor in 0..2 {
            boxes.extend_from_slice(&one_hot_2); // left
            boxes.extend_from_slice(&split); // top
            boxes.extend_from_slice(&one_hot_2); // right
            boxes.extend_from_slice(&split); // bottom
        }
        let classes = [0.9f32, 0.2];
        let level = NanoLevel {
            stride_px: 8,
            grid_w: 2,
            classes: &classes,
            boxes: &boxes,
        };
        // The image is twice the input: boxes scale by 2.
        let a = nanodet(&[level], 1, 3, 16, 8, 32, 16);
        let b = a.boxes[1];
        // Anchor 1: centre (12, 4); left/right 16, top/bottom 8 -> [-4, -4, 28, 12] * 2.
        let want = [-8.0, -8.0, 56.0, 24.0];
        for (g, w) in b.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{b:?}");
        }
        assert_eq!(a.scores, vec![0.9, 0.2]);
    }

    #[test]
    fn yolo_rows_are_cx_cy_w_h_through_the_letterbox() {
        let lb = Letterbox::fit(128, 112, 64, 64);
        // Two anchors; row-major [4 + 1, 2].
        let out = [28.0, 0.0, 28.0, 0.0, 24.0, 0.0, 24.0, 0.0, 0.5, 0.1];
        let boxes = yolo_boxes(&out, 2, &lb);
        assert_eq!(boxes[0], [32.0, 24.0, 80.0, 72.0]);
        assert_eq!(yolo_scores(&out, 2, 1), &[0.5, 0.1]);
    }
}
