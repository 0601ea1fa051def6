//! Image -> input tensor for the ONNX detector: resampling, NanoDet's normalisation, and the
//! letterbox of the ultralytics (YOLO-World) exports. Pure.
//!
//! Resampling is PIL's bilinear filter (a triangle kernel widened by the scale factor when
//! shrinking, so a 640 px face shrunk to 416 px is antialiased; plain bilinear when enlarging). It
//! is the preprocessing that reproduces `../shared/models/README.md`'s NanoDet scores, and the one
//! `scripts/onnx/detect_ref.py` uses for the reference fixtures. Computed in `f32` with PIL's
//! rounding to whole grey levels after each pass (PIL's fixed-point coefficients aside, the same
//! numbers).

use crate::contract::detect::DetectorError;
use crate::contract::sensors::Image;

/// NanoDet's per-channel mean, B, G, R order (README).
pub const NANODET_MEAN_BGR: [f32; 3] = [103.53, 116.28, 123.675];
/// NanoDet's per-channel standard deviation, B, G, R order (README).
pub const NANODET_STD_BGR: [f32; 3] = [57.375, 57.12, 58.395];
/// The grey the ultralytics letterbox pads with (of 255).
pub const LETTERBOX_PAD: f32 = 114.0;

/// Where an image went inside a letterboxed input: input pixel = `scale * image pixel + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    pub scale: f64,
    pub left_px: u32,
    pub top_px: u32,
    pub width_px: u32,
    pub height_px: u32,
}

impl Letterbox {
    /// The ultralytics geometry: aspect kept, centred, the odd pixel of padding below/right.
    pub fn fit(image_w: u32, image_h: u32, input_w: u32, input_h: u32) -> Letterbox {
        let scale = (input_w as f64 / image_w as f64).min(input_h as f64 / image_h as f64);
        let width_px = ((image_w as f64 * scale + 0.5).floor() as u32).clamp(1, input_w);
        let height_px = ((image_h as f64 * scale + 0.5).floor() as u32).clamp(1, input_h);
        // ultralytics: round(dw - 0.1), so an odd remainder puts the extra pixel right/below.
        let left_px = ((input_w - width_px) as f64 / 2.0 - 0.1 + 0.5).floor() as u32;
        let top_px = ((input_h - height_px) as f64 / 2.0 - 0.1 + 0.5).floor() as u32;
        Letterbox {
            scale,
            left_px,
            top_px,
            width_px,
            height_px,
        }
    }

    /// An input-pixel point back in image pixels.
    pub fn to_image(&self, x_px: f64, y_px: f64) -> (f64, f64) {
        (
            (x_px - self.left_px as f64) / self.scale,
            (y_px - self.top_px as f64) / self.scale,
        )
    }
}

/// One output sample's source pixels and weights along an axis.
struct Taps {
    start: usize,
    weights: Vec<f32>,
}

/// PIL's `precompute_coeffs` for the bilinear (triangle, support 1) filter.
fn taps(in_size: usize, out_size: usize) -> Vec<Taps> {
    let scale = in_size as f64 / out_size as f64;
    let filter_scale = scale.max(1.0);
    let support = filter_scale;
    (0..out_size)
        .map(|o| {
            let centre = (o as f64 + 0.5) * scale;
            let lo = ((centre - support + 0.5) as i64).max(0) as usize;
            let hi = ((centre + support + 0.5) as i64).clamp(0, in_size as i64) as usize;
            let mut weights: Vec<f32> = (lo..hi)
                .map(|i| {
                    let d = ((i as f64 - centre + 0.5) / filter_scale).abs();
                    (1.0 - d).max(0.0) as f32
                })
                .collect();
            let total: f32 = weights.iter().sum();
            if total > 0.0 {
                weights.iter_mut().for_each(|w| *w /= total);
            }
            Taps { start: lo, weights }
        })
        .collect()
}

/// An image every model here can take: non-empty, with `width x height x 3` bytes of RGB8.
pub fn check_rgb8(image: &Image) -> Result<(), DetectorError> {
    if image.width == 0
        || image.height == 0
        || image.rgb.len() != image.width as usize * image.height as usize * 3
    {
        return Err(DetectorError::Image(format!(
            "{}x{} image with {} bytes; RGB8 needs width x height x 3",
            image.width,
            image.height,
            image.rgb.len()
        )));
    }
    Ok(())
}

/// Resample an RGB8 image to `out_w` x `out_h`, interleaved RGB `f32` holding whole grey levels in
/// [0, 255] (rounded after each pass, as PIL does for 8-bit images).
pub fn resize_rgb(image: &Image, out_w: u32, out_h: u32) -> Vec<f32> {
    let (w, h) = (image.width as usize, image.height as usize);
    let (ow, oh) = (out_w as usize, out_h as usize);
    if (w, h) == (ow, oh) {
        return image.rgb.iter().map(|&v| v as f32).collect();
    }
    let tx = taps(w, ow);
    let ty = taps(h, oh);
    // Horizontal pass first, as PIL does.
    let mut rows = vec![0f32; h * ow * 3];
    for y in 0..h {
        let src = &image.rgb[y * w * 3..(y + 1) * w * 3];
        let dst = &mut rows[y * ow * 3..(y + 1) * ow * 3];
        for (x, t) in tx.iter().enumerate() {
            let mut acc = [0f32; 3];
            for (k, wt) in t.weights.iter().enumerate() {
                let p = (t.start + k) * 3;
                acc[0] += wt * src[p] as f32;
                acc[1] += wt * src[p + 1] as f32;
                acc[2] += wt * src[p + 2] as f32;
            }
            // PIL keeps 8-bit images 8-bit between passes: round and clip as it does.
            for (d, a) in dst[x * 3..x * 3 + 3].iter_mut().zip(acc) {
                *d = a.round().clamp(0.0, 255.0);
            }
        }
    }
    let mut out = vec![0f32; oh * ow * 3];
    for (y, t) in ty.iter().enumerate() {
        let dst = &mut out[y * ow * 3..(y + 1) * ow * 3];
        for (k, wt) in t.weights.iter().enumerate() {
            let src = &rows[(t.start + k) * ow * 3..(t.start + k + 1) * ow * 3];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += wt * s;
            }
        }
    }
    out.iter_mut()
        .for_each(|v| *v = v.round().clamp(0.0, 255.0));
    out
}

/// NanoDet's input: plain resize to the model's size, BGR, `(x - mean) / std`, NCHW.
pub fn nanodet_tensor(image: &Image, input_w: u32, input_h: u32) -> Vec<f32> {
    let rgb = resize_rgb(image, input_w, input_h);
    let plane = (input_w * input_h) as usize;
    let mut out = vec![0f32; 3 * plane];
    for (i, px) in rgb.chunks_exact(3).enumerate() {
        // Channel c of the tensor is B, G, R for c = 0, 1, 2.
        for c in 0..3 {
            out[c * plane + i] = (px[2 - c] - NANODET_MEAN_BGR[c]) / NANODET_STD_BGR[c];
        }
    }
    out
}

/// The ultralytics input: letterbox into `input_w` x `input_h` padded with 114, RGB / 255, NCHW.
pub fn letterbox_tensor(image: &Image, input_w: u32, input_h: u32) -> (Vec<f32>, Letterbox) {
    let lb = Letterbox::fit(image.width, image.height, input_w, input_h);
    let rgb = resize_rgb(image, lb.width_px, lb.height_px);
    let plane = (input_w * input_h) as usize;
    let mut out = vec![LETTERBOX_PAD / 255.0; 3 * plane];
    let (lw, left, top) = (
        lb.width_px as usize,
        lb.left_px as usize,
        lb.top_px as usize,
    );
    for (i, px) in rgb.chunks_exact(3).enumerate() {
        let (x, y) = (left + i % lw, top + i / lw);
        let at = y * input_w as usize + x;
        for c in 0..3 {
            out[c * plane + at] = px[c] / 255.0;
        }
    }
    (out, lb)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> Image {
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h {
            for x in 0..w {
                rgb.extend_from_slice(&f(x, y));
            }
        }
        Image {
            width: w,
            height: h,
            rgb,
        }
    }

    #[test]
    fn halving_averages_pixel_pairs_with_a_one_pixel_antialias_skirt() {
        // A column edge at x = 4 in an 8 px row: PIL's halving weights pixels 2o-1..2o+2 as
        // 1/8, 3/8, 3/8, 1/8, so output 1 (pixels 1..4) sees one bright pixel of four at 1/8.
        let img = image(8, 2, |x, _| if x >= 4 { [255, 0, 0] } else { [0, 0, 0] });
        let out = resize_rgb(&img, 4, 1);
        let red: Vec<f32> = out.chunks(3).map(|p| p[0]).collect();
        assert!((red[0] - 0.0).abs() < 1e-3, "{red:?}");
        assert_eq!(red[1], (255.0f32 / 8.0).round(), "{red:?}");
        assert_eq!(red[2], (255.0f32 * 7.0 / 8.0).round(), "{red:?}");
        assert!((red[3] - 255.0).abs() < 1e-3, "{red:?}");
    }

    #[test]
    fn enlarging_is_plain_bilinear_with_clamped_edges() {
        let img = image(2, 1, |x, _| [if x == 1 { 200 } else { 0 }, 0, 0]);
        let red: Vec<f32> = resize_rgb(&img, 4, 1).chunks(3).map(|p| p[0]).collect();
        // Output centres at input 0.25, 0.75, 1.25, 1.75 (pixel centres at 0.5, 1.5).
        assert_eq!(red, vec![0.0, 50.0, 150.0, 200.0]);
    }

    #[test]
    fn letterbox_geometry_follows_ultralytics() {
        let lb = Letterbox::fit(128, 112, 64, 64);
        assert_eq!(
            (lb.width_px, lb.height_px, lb.left_px, lb.top_px),
            (64, 56, 0, 4)
        );
        assert_eq!(lb.to_image(16.0, 4.0), (32.0, 0.0));
        // 640 x 480 into 640: 80 px bands.
        let lb = Letterbox::fit(640, 480, 640, 640);
        assert_eq!((lb.left_px, lb.top_px, lb.height_px), (0, 80, 480));
        // An odd remainder (3 px): 1 above, 2 below, as round(1.5 - 0.1) = 1.
        let lb = Letterbox::fit(10, 7, 10, 10);
        assert_eq!(lb.top_px, 1);
    }

    #[test]
    fn letterbox_pads_with_114_and_scales_to_unit() {
        let img = image(4, 2, |_, _| [255, 0, 51]);
        let (t, lb) = letterbox_tensor(&img, 4, 4);
        assert_eq!((lb.top_px, lb.height_px), (1, 2));
        let plane = 16;
        assert!((t[0] - 114.0 / 255.0).abs() < 1e-6, "top band is pad");
        assert!((t[4] - 1.0).abs() < 1e-6, "row 1 red");
        assert!((t[2 * plane + 4] - 0.2).abs() < 1e-6, "row 1 blue");
    }

    #[test]
    fn nanodet_tensor_is_bgr_normalised() {
        let img = image(2, 2, |_, _| [10, 20, 30]);
        let t = nanodet_tensor(&img, 2, 2);
        assert!(
            (t[0] - (30.0 - 103.53) / 57.375).abs() < 1e-5,
            "B plane first"
        );
        assert!(
            (t[8] - (10.0 - 123.675) / 58.395).abs() < 1e-5,
            "R plane last"
        );
    }
}
