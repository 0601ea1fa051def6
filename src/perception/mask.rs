//! Mask geometry, on a mask alone: a detection's mask (its segmentation, or its box eroded so the
//! corners, which are background, select no points), the IoU of two masks and the dedup of one
//! image's detections by it (paper: mask IoU 0.8), and the border band (chessboard distance to
//! the outside) by which the lift tells a neighbour seen at a depth edge from the object.
//! Pure: masks in, values out.
//!
//! ```
//! use embodied_nav_mcp::perception::mask::{eroded_box, mask_iou};
//! let m = eroded_box([100.0, 100.0, 200.0, 300.0], 0.1);
//! assert_eq!((m.x0, m.y0, m.width, m.height), (110, 120, 80, 160));
//! assert!((mask_iou(&m, &m) - 1.0).abs() < 1e-12);
//! ```

use crate::contract::{Detection, Mask};

/// The box shrunk by `fraction` of its size on each side, as a mask.
pub fn eroded_box(bbox_px: [f64; 4], fraction: f64) -> Mask {
    let [x0, y0, x1, y1] = bbox_px;
    let (w, h) = ((x1 - x0).max(0.0), (y1 - y0).max(0.0));
    let (ex, ey) = (w * fraction, h * fraction);
    let (ax, ay) = ((x0 + ex).floor().max(0.0), (y0 + ey).floor().max(0.0));
    let (bx, by) = (
        (x1 - ex).ceil().max(ax + 1.0),
        (y1 - ey).ceil().max(ay + 1.0),
    );
    Mask::rect(ax as u32, ay as u32, (bx - ax) as u32, (by - ay) as u32)
}

/// The detection's mask: its segmentation, else its box eroded by `fraction` on each side.
pub fn detection_mask(d: &Detection, fraction: f64) -> Mask {
    d.mask
        .clone()
        .unwrap_or_else(|| eroded_box(d.bbox_px, fraction))
}

/// Intersection over union of two masks.
pub fn mask_iou(a: &Mask, b: &Mask) -> f64 {
    let (x0, y0) = (a.x0.max(b.x0), a.y0.max(b.y0));
    let (x1, y1) = (
        (a.x0 + a.width).min(b.x0 + b.width),
        (a.y0 + a.height).min(b.y0 + b.height),
    );
    let mut inter = 0usize;
    for y in y0..y1.max(y0) {
        for x in x0..x1.max(x0) {
            if a.contains(x as i64, y as i64) && b.contains(x as i64, y as i64) {
                inter += 1;
            }
        }
    }
    let union = a.area() + b.area() - inter;
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

/// Detections of one image with duplicates across classes removed: of two whose masks overlap by
/// more than `max_iou`, the higher score stays (ties: the earlier).
pub fn dedup_masks(mut dets: Vec<Detection>, max_iou: f64, erode: f64) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let masks: Vec<Mask> = dets.iter().map(|d| detection_mask(d, erode)).collect();
    let mut keep: Vec<usize> = Vec::new();
    for i in 0..dets.len() {
        if keep
            .iter()
            .all(|&k| mask_iou(&masks[k], &masks[i]) <= max_iou)
        {
            keep.push(i);
        }
    }
    keep.into_iter().map(|i| dets[i].clone()).collect()
}

/// Whether image pixel (`x`, `y`) lies within `band` pixels of the mask's border: some pixel at
/// chessboard distance `band` or less is outside the mask (pixels beyond its rectangle are).
pub fn within_band(mask: &Mask, x: i64, y: i64, band: i64) -> bool {
    (-band..=band).any(|i| (-band..=band).any(|j| !mask.contains(x + i, y + j)))
}

/// Whether some mask pixel lies deeper than `band` pixels inside it.
pub fn reaches_deeper(mask: &Mask, band: i64) -> bool {
    let (x0, y0) = (mask.x0 as i64, mask.y0 as i64);
    (band..mask.height as i64 - band).any(|r| {
        (band..mask.width as i64 - band)
            .any(|c| mask.contains(x0 + c, y0 + r) && !within_band(mask, x0 + c, y0 + r, band))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(label: &str, score: f64, bbox_px: [f64; 4]) -> Detection {
        Detection {
            label: label.into(),
            score,
            bbox_px,
            mask: None,
        }
    }

    #[test]
    fn eroded_box_and_mask_iou() {
        let m = eroded_box([100.0, 100.0, 200.0, 300.0], 0.1);
        assert_eq!((m.x0, m.y0, m.width, m.height), (110, 120, 80, 160));
        assert!(m.contains(110, 120) && !m.contains(109, 120) && !m.contains(190, 200));
        assert!((mask_iou(&m, &m) - 1.0).abs() < 1e-12);
        let other = Mask::rect(150, 120, 80, 160);
        let iou = mask_iou(&m, &other);
        assert!((iou - 40.0 / 120.0).abs() < 1e-9, "{iou}");
    }

    #[test]
    fn duplicates_across_classes_keep_the_higher_score() {
        let a = det("chair", 0.6, [10.0, 10.0, 110.0, 110.0]);
        let b = det("armchair", 0.7, [11.0, 10.0, 111.0, 110.0]);
        let c = det("table", 0.5, [200.0, 10.0, 300.0, 110.0]);
        let kept = dedup_masks(vec![a, b, c], 0.8, 0.15);
        let labels: Vec<&str> = kept.iter().map(|d| d.label.as_str()).collect();
        assert_eq!(labels, vec!["armchair", "table"]);
    }

    #[test]
    fn the_border_band_is_the_chessboard_distance_to_outside() {
        // A 5 x 4 rectangle with its top-left pixel cleared: chessboard distances to outside
        //   0 1 1 1 1
        //   1 1 2 2 1
        //   1 2 2 2 1
        //   1 1 1 1 1
        let mut m = Mask::rect(10, 20, 5, 4);
        m.bits[0] = false;
        let deep = |x: i64, y: i64| !within_band(&m, x, y, 1);
        let row = |y: i64| (10..15).map(|x| deep(x, y)).collect::<Vec<_>>();
        assert_eq!(row(20), vec![false; 5]);
        assert_eq!(row(21), vec![false, false, true, true, false]);
        assert_eq!(row(22), vec![false, true, true, true, false]);
        assert_eq!(row(23), vec![false; 5]);
        assert!(reaches_deeper(&m, 1));
        assert!(!reaches_deeper(&m, 2));
        assert!(reaches_deeper(&Mask::rect(0, 0, 7, 7), 2));
        assert!(!reaches_deeper(&Mask::rect(0, 0, 7, 4), 2), "a thin mask");
    }
}
