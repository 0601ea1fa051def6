//! What the simulated VLM can see in the pixels it was sent: the objects whose palette colour appears
//! **exactly**, in connected components of at least [`MIN_COMPONENT_PX`] pixels (8-connected).
//!
//! Faces are resampled bilinearly from the panorama, so an object's edge pixels blend with what lies
//! behind and no longer decode; slivers and far specks fall under the component floor and vanish.
//! Occlusion and distance need no model: a chair behind a wall has no pixels.

use std::collections::BTreeMap;

use crate::sim::scene::Rgb;

/// Connected components smaller than this are dropped (pixels).
pub const MIN_COMPONENT_PX: usize = 20;

/// Turns an exact pixel colour into the object drawn in it ([`crate::sim::palette::Palette`] in the
/// simulator; any colour table in tests).
pub trait ObjectColours: Send + Sync {
    fn object_at(&self, rgb: Rgb) -> Option<u32>;
}

impl ObjectColours for crate::sim::palette::Palette {
    fn object_at(&self, rgb: Rgb) -> Option<u32> {
        crate::sim::palette::Palette::object_at(self, rgb)
    }
}

impl ObjectColours for std::collections::HashMap<Rgb, u32> {
    fn object_at(&self, rgb: Rgb) -> Option<u32> {
        self.get(&rgb).copied()
    }
}

/// An RGB8 image as sent, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// One object seen in an image.
#[derive(Debug, Clone, PartialEq)]
pub struct Sighting {
    pub object_id: u32,
    /// Pixels in the kept components.
    pub area_px: usize,
    /// Tight box of the kept components, pixel edges: [x_min, y_min, x_max, y_max].
    pub bbox_px: [u32; 4],
}

impl Sighting {
    pub fn width_px(&self) -> u32 {
        self.bbox_px[2] - self.bbox_px[0]
    }
    pub fn height_px(&self) -> u32 {
        self.bbox_px[3] - self.bbox_px[1]
    }
}

/// Every object visible in `image`, by id, with components under `min_component_px` dropped.
pub fn sightings(
    image: &RgbImage,
    colours: &dyn ObjectColours,
    min_component_px: usize,
) -> Vec<Sighting> {
    let (w, h) = (image.width as usize, image.height as usize);
    let mut ids: Vec<Option<u32>> = Vec::with_capacity(w * h);
    let mut last: Option<(Rgb, Option<u32>)> = None;
    for px in image.rgb.chunks_exact(3).take(w * h) {
        let c = Rgb(px[0], px[1], px[2]);
        // Faces are mostly runs of one colour: remember the last lookup.
        let id = match last {
            Some((lc, lid)) if lc == c => lid,
            _ => {
                let id = colours.object_at(c);
                last = Some((c, id));
                id
            }
        };
        ids.push(id);
    }
    ids.resize(w * h, None);

    let mut seen = vec![false; w * h];
    let mut found: BTreeMap<u32, Sighting> = BTreeMap::new();
    let mut stack = Vec::new();
    let mut component = Vec::new();
    for start in 0..w * h {
        let Some(id) = ids[start] else { continue };
        if seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        component.clear();
        while let Some(p) = stack.pop() {
            component.push(p);
            let (x, y) = ((p % w) as i64, (p / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let q = ny as usize * w + nx as usize;
                    if !seen[q] && ids[q] == Some(id) {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
        if component.len() < min_component_px {
            continue;
        }
        let mut b = [u32::MAX, u32::MAX, 0, 0];
        for &p in &component {
            let (x, y) = ((p % w) as u32, (p / w) as u32);
            b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
        }
        let s = found.entry(id).or_insert(Sighting {
            object_id: id,
            area_px: 0,
            bbox_px: b,
        });
        s.area_px += component.len();
        s.bbox_px = [
            s.bbox_px[0].min(b[0]),
            s.bbox_px[1].min(b[1]),
            s.bbox_px[2].max(b[2]),
            s.bbox_px[3].max(b[3]),
        ];
    }
    found.into_values().collect()
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    fn paint(w: u32, h: u32, rects: &[(Rgb, [u32; 4])]) -> RgbImage {
        let mut rgb = vec![90u8; (w * h * 3) as usize];
        for (c, [x0, y0, x1, y1]) in rects {
            for y in *y0..*y1 {
                for x in *x0..*x1 {
                    let i = ((y * w + x) * 3) as usize;
                    rgb[i..i + 3].copy_from_slice(&[c.0, c.1, c.2]);
                }
            }
        }
        RgbImage {
            width: w,
            height: h,
            rgb,
        }
    }

    #[test]
    fn exact_colours_in_components_of_twenty_pixels_or_more() {
        let red = Rgb(200, 10, 10);
        let blue = Rgb(10, 10, 200);
        let colours: HashMap<Rgb, u32> = [(red, 1), (blue, 2)].into_iter().collect();
        let img = paint(
            64,
            64,
            &[
                (red, [2, 3, 12, 9]),                // 60 px: kept
                (red, [40, 40, 44, 44]),             // 16 px: a speck, dropped
                (blue, [20, 20, 24, 25]),            // 20 px: kept, just
                (Rgb(11, 10, 200), [50, 2, 60, 20]), // near blue, not exact: nothing
            ],
        );
        let s = sightings(&img, &colours, MIN_COMPONENT_PX);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].object_id, 1);
        assert_eq!(s[0].bbox_px, [2, 3, 12, 9]);
        assert_eq!(s[0].area_px, 60);
        assert_eq!(s[1].bbox_px, [20, 20, 24, 25]);
    }

    #[test]
    fn split_components_join_in_one_box() {
        let c = Rgb(1, 2, 3);
        let colours: HashMap<Rgb, u32> = [(c, 7)].into_iter().collect();
        // A chair split by a table leg in front of it.
        let img = paint(32, 32, &[(c, [0, 0, 5, 10]), (c, [8, 0, 13, 10])]);
        let s = sightings(&img, &colours, MIN_COMPONENT_PX);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].bbox_px, [0, 0, 13, 10]);
        assert_eq!(s[0].area_px, 100);
    }
}
