//! The segmentation stage inside the perception loop: masks for the detections a detector gave
//! without one, from the optional [`Segmenter`] (a SAM-style model, `onnx::sam`). A detection the
//! stage finds no object in keeps no mask, and the loop erodes its box (`builder::eroded_box`); a
//! stage that fails leaves the face's detections as they were, so segmentation can only refine.

use crate::contract::detect::{Detection, DetectorError, Segmenter};
use crate::contract::sensors::Image;

/// Fill in the masks of `dets` that have none, one segmenter call for the face. Returns how many
/// masks were filled.
pub fn segment_detections(
    segmenter: &mut dyn Segmenter,
    image: &Image,
    dets: &mut [Detection],
) -> Result<usize, DetectorError> {
    let want: Vec<usize> = (0..dets.len())
        .filter(|&i| dets[i].mask.is_none())
        .collect();
    if want.is_empty() {
        return Ok(0);
    }
    let boxes: Vec<[f64; 4]> = want.iter().map(|&i| dets[i].bbox_px).collect();
    let masks = segmenter.segment(image, &boxes)?;
    if masks.len() != boxes.len() {
        return Err(DetectorError::Inference(format!(
            "{} gave {} masks for {} boxes",
            segmenter.name(),
            masks.len(),
            boxes.len()
        )));
    }
    let mut filled = 0;
    for (i, m) in want.into_iter().zip(masks) {
        if m.is_some() {
            filled += 1;
        }
        dets[i].mask = m;
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::detect::Mask;

    /// A segmenter over a known object: the pixels of `object` inside each box.
    struct Known {
        object: [u32; 4],
        calls: usize,
    }

    impl Segmenter for Known {
        fn name(&self) -> &str {
            "known"
        }
        fn segment(
            &mut self,
            _image: &Image,
            boxes_px: &[[f64; 4]],
        ) -> Result<Vec<Option<Mask>>, DetectorError> {
            self.calls += 1;
            Ok(boxes_px
                .iter()
                .map(|b| {
                    let x0 = (b[0] as u32).max(self.object[0]);
                    let y0 = (b[1] as u32).max(self.object[1]);
                    let x1 = (b[2] as u32).min(self.object[2]);
                    let y1 = (b[3] as u32).min(self.object[3]);
                    (x1 > x0 && y1 > y0).then(|| Mask::rect(x0, y0, x1 - x0, y1 - y0))
                })
                .collect())
        }
    }

    fn det(bbox_px: [f64; 4], mask: Option<Mask>) -> Detection {
        Detection {
            label: "chair".into(),
            score: 0.9,
            bbox_px,
            mask,
        }
    }

    #[test]
    fn only_maskless_detections_are_segmented_in_one_call() {
        let image = Image {
            width: 40,
            height: 40,
            rgb: vec![0; 40 * 40 * 3],
        };
        let given = Mask::rect(0, 0, 2, 2);
        let mut dets = vec![
            det([5.0, 5.0, 25.0, 25.0], None),
            det([0.0, 0.0, 4.0, 4.0], Some(given.clone())),
            det([30.0, 30.0, 39.0, 39.0], None),
        ];
        let mut seg = Known {
            object: [10, 10, 20, 20],
            calls: 0,
        };
        let filled = segment_detections(&mut seg, &image, &mut dets).expect("segments");
        assert_eq!((filled, seg.calls), (1, 1));
        assert_eq!(dets[0].mask, Some(Mask::rect(10, 10, 10, 10)));
        assert_eq!(dets[1].mask, Some(given), "a detector's own mask is kept");
        assert_eq!(
            dets[2].mask, None,
            "no object in the box: the loop erodes it"
        );
    }
}
