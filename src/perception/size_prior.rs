//! Size priors: for each class, the plausible range of its largest dimension. One data file,
//! `data/size_priors.json`, compiled in; a deployment can load its own with [`SizePriors::from_json`].

use std::collections::BTreeMap;
use std::ops::RangeInclusive;

use serde::Deserialize;

use crate::geometry::ViewExtent;

/// Plausible largest dimension of one class, metres.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct SizeRange {
    pub min_m: f64,
    pub max_m: f64,
    /// Thin classes (a monitor, a picture) and desks: the most depth (smaller horizontal side)
    /// the object has, metres. A face seen head-on is completed to at most this, not to its width
    /// (`geometry::complete_box`), and fusion pools no supports spanning much more
    /// (`world::graph::FusionParams::depth_tolerance_m`).
    pub depth_max_m: Option<f64>,
    /// Flat classes (a rug, a mat): the most height the object has above the surface it lies on,
    /// metres. Its returns lie at that surface's height, so the lift keeps the floor's returns
    /// inside its mask (and nothing higher than this above the floor) instead of discarding them
    /// as floor.
    #[serde(default)]
    pub height_max_m: Option<f64>,
    /// Classes whose largest dimension is their height (a chair, a stool): the most plan length
    /// (longer horizontal side) one such object has, metres. Fusion pools no supports spanning
    /// much more (`world::graph::FusionParams::size_tolerance_m`), so two of them side by side
    /// (dining chairs 0.77 m apart, issue #17) stay two records.
    #[serde(default)]
    pub footprint_max_m: Option<f64>,
}

impl SizeRange {
    /// The heights (map z) a lidar return of this class may have over a floor at `floor_m`: a
    /// flat class's returns are the floor's, up to its height (within `clearance_m` either way);
    /// every other class's stand more than `clearance_m` above it. Both lifts (`ground`'s and the
    /// detector's mask lift) keep only these.
    pub fn return_heights(&self, floor_m: f64, clearance_m: f64) -> RangeInclusive<f64> {
        match self.height_max_m {
            Some(h) => (floor_m - clearance_m)..=(floor_m + h + clearance_m),
            None => (floor_m + clearance_m)..=f64::INFINITY,
        }
    }

    /// A flat object's image box spans the floor it lies on: its edge rays say nothing of its
    /// height, which the class bounds. Clamps `view` to that; other classes' views are unchanged.
    pub fn bound_flat_view(&self, view: &mut ViewExtent, floor_m: f64) {
        if let Some(h) = self.height_max_m {
            view.z_min = view.z_min.clamp(floor_m, floor_m + h);
            view.z_max = view.z_max.clamp(floor_m, floor_m + h);
        }
    }

    /// What an observation of the class carries into fusion: the most depth and the most plan
    /// size (the footprint for a class whose largest dimension is its height) it may be fused to
    /// (`world::graph::Observation::max_depth_m`, `max_size_m`).
    pub fn fusion_limits(&self) -> (Option<f64>, Option<f64>) {
        (
            self.depth_max_m,
            Some(self.footprint_max_m.unwrap_or(self.max_m)),
        )
    }
}

#[derive(Debug, Deserialize)]
struct File {
    default: SizeRange,
    classes: BTreeMap<String, SizeRange>,
}

/// The class -> size table.
#[derive(Debug, Clone)]
pub struct SizePriors {
    default: SizeRange,
    classes: BTreeMap<String, SizeRange>,
}

/// The priors shipped with the server.
pub const BUILTIN_JSON: &str = include_str!("../../data/size_priors.json");

impl SizePriors {
    pub fn from_json(text: &str) -> Result<SizePriors, serde_json::Error> {
        let f: File = serde_json::from_str(text)?;
        Ok(SizePriors {
            default: f.default,
            classes: f.classes,
        })
    }

    /// The built-in table. It is compiled in and checked by a test, so parsing cannot fail at run
    /// time; a broken file would fall back to the default range alone.
    pub fn builtin() -> SizePriors {
        SizePriors::from_json(BUILTIN_JSON).unwrap_or(SizePriors {
            default: SizeRange {
                min_m: 0.05,
                max_m: 3.0,
                depth_max_m: None,
                height_max_m: None,
                footprint_max_m: None,
            },
            classes: BTreeMap::new(),
        })
    }

    /// The range for a label: exact (case-insensitive), then its last word ("coffee table" ->
    /// "table"), then a trailing plural 's' removed, then the default.
    pub fn range_for(&self, label: &str) -> SizeRange {
        let l = label.trim().to_lowercase();
        let last = l.split_whitespace().last().unwrap_or("").to_string();
        [
            l.clone(),
            last.clone(),
            l.trim_end_matches('s').to_string(),
            last.trim_end_matches('s').to_string(),
        ]
        .iter()
        .find_map(|k| self.classes.get(k).copied())
        .unwrap_or(self.default)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_parses_and_looks_up() {
        assert!(SizePriors::from_json(BUILTIN_JSON).is_ok());
        let p = SizePriors::builtin();
        assert_eq!(p.range_for("Chair").max_m, 1.2);
        assert_eq!(p.range_for("dining table").min_m, 0.5);
        assert_eq!(p.range_for("chairs").min_m, 0.7);
        assert_eq!(p.range_for("spaceship").max_m, 3.0);
        assert_eq!(p.range_for("monitor").depth_max_m, Some(0.25));
        assert_eq!(p.range_for("chair").depth_max_m, None);
        assert_eq!(p.range_for("rug").height_max_m, Some(0.04));
        assert_eq!(p.range_for("table").height_max_m, None);
        assert_eq!(p.range_for("office chair").footprint_max_m, Some(0.7));
        assert_eq!(p.range_for("sofa").footprint_max_m, None);
    }
}
