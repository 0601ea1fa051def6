//! Comparatives over the object graph: `nearest` / `farthest` (candidates against an anchor, by
//! ARCHITECTURE's distance between objects: box centres) and `between` (the passage between two
//! objects and its accessible midpoint). Deterministic: ties go to the lower handle.

use crate::geometry::{OrientedBox, Passage, Vec2, object_distance, passage_segment};
use crate::handle::Handle;

use super::graph::ObjectRecord;
use super::traversable::TraversableMap;

/// Why a comparative could not be answered.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ComparativeError {
    #[error("no candidate other than the anchor")]
    OnlyAnchor,
    #[error("{0} has no measured box yet")]
    Unmeasured(Handle),
    #[error("no traversable point lies within {0} m of the passage's middle")]
    NoAccessibleMidpoint(u32),
}

fn measured(r: &ObjectRecord) -> Result<OrientedBox, ComparativeError> {
    r.bbox.ok_or(ComparativeError::Unmeasured(r.handle))
}

/// Which end of the distance order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extreme {
    Nearest,
    Farthest,
}

/// The candidate nearest to (or farthest from) the anchor, never the anchor itself. Unmeasured
/// candidates have no distance and are skipped (the caller reports them); only when no measured
/// candidate remains is there no answer.
pub fn extreme<'a>(
    candidates: &[&'a ObjectRecord],
    anchor: &ObjectRecord,
    which: Extreme,
) -> Result<(&'a ObjectRecord, f64), ComparativeError> {
    let a = measured(anchor)?;
    let others: Vec<&&ObjectRecord> = candidates
        .iter()
        .filter(|c| c.handle != anchor.handle)
        .collect();
    let mut scored: Vec<(&ObjectRecord, f64)> = others
        .iter()
        .filter_map(|c| c.bbox.map(|b| (**c, object_distance(&b, &a))))
        .collect();
    if scored.is_empty() {
        return Err(match others.first() {
            Some(c) => ComparativeError::Unmeasured(c.handle),
            None => ComparativeError::OnlyAnchor,
        });
    }
    scored.sort_by(|x, y| {
        let by_distance = match which {
            Extreme::Nearest => x.1.total_cmp(&y.1),
            Extreme::Farthest => y.1.total_cmp(&x.1),
        };
        by_distance.then(x.0.handle.cmp(&y.0.handle))
    });
    Ok(scored[0])
}

/// The passage between two objects and its accessible midpoint: the traversable point nearest the
/// middle of the segment joining their facing edges.
pub fn between(
    a: &ObjectRecord,
    b: &ObjectRecord,
    traversable: &TraversableMap,
    search_m: f64,
) -> Result<(Passage, Vec2), ComparativeError> {
    let p = passage_segment(&measured(a)?, &measured(b)?);
    let mid = traversable.nearest(p.segment.midpoint(), search_m).ok_or(
        ComparativeError::NoAccessibleMidpoint(search_m.round() as u32),
    )?;
    Ok((p, mid))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use crate::world::graph::{FusionParams, ObjectGraph, Observation, Provenance};

    fn cube_at(g: &mut ObjectGraph, label: &str, x: f64, y: f64) -> Handle {
        let mut pts = Vec::new();
        for i in 0..=4 {
            for j in 0..=4 {
                for k in 0..=4 {
                    pts.push(Vec3::new(
                        x + i as f64 * 0.1,
                        y + j as f64 * 0.1,
                        k as f64 * 0.1,
                    ));
                }
            }
        }
        g.observe(Observation::measured(
            label,
            0.9,
            pts,
            0,
            Provenance::Ground,
        ))
    }

    #[test]
    fn nearest_and_farthest_never_answer_the_anchor() {
        let mut g = ObjectGraph::new(FusionParams::default());
        let table = cube_at(&mut g, "table", 0.0, 0.0);
        let c1 = cube_at(&mut g, "chair", 1.0, 0.0);
        let c2 = cube_at(&mut g, "chair", 4.0, 0.0);
        let recs: Vec<&ObjectRecord> = g.records().collect();
        let anchor = g.get(table).expect("table");
        assert_eq!(
            extreme(&recs, anchor, Extreme::Nearest).map(|r| r.0.handle),
            Ok(c1)
        );
        assert_eq!(
            extreme(&recs, anchor, Extreme::Farthest).map(|r| r.0.handle),
            Ok(c2)
        );
        let only: Vec<&ObjectRecord> = vec![anchor];
        assert_eq!(
            extreme(&only, anchor, Extreme::Nearest).map(|r| r.0.handle),
            Err(ComparativeError::OnlyAnchor)
        );
    }

    #[test]
    fn ties_go_to_the_lower_handle() {
        let mut g = ObjectGraph::new(FusionParams::default());
        let anchor = cube_at(&mut g, "table", 0.0, 0.0);
        let left = cube_at(&mut g, "chair", 0.0, 2.0);
        let _right = cube_at(&mut g, "chair", 0.0, -2.0);
        let recs: Vec<&ObjectRecord> = g.records().collect();
        let a = g.get(anchor).expect("anchor");
        assert_eq!(
            extreme(&recs, a, Extreme::Nearest).map(|r| r.0.handle),
            Ok(left)
        );
    }

    #[test]
    fn between_snaps_the_midpoint_to_the_traversable_area() {
        let mut g = ObjectGraph::new(FusionParams::default());
        let a = cube_at(&mut g, "sofa", 0.0, 0.0);
        let b = cube_at(&mut g, "tv", 3.0, 0.0);
        let trav =
            TraversableMap::new((0..20).map(|i| Vec2::new(1.0 + i as f64 * 0.05, 1.0)), 0.25);
        let (p, mid) =
            between(g.get(a).expect("a"), g.get(b).expect("b"), &trav, 2.0).expect("passage");
        assert!((p.segment.midpoint().x - 1.7).abs() < 1e-6);
        assert!((mid.x - 1.7).abs() < 0.026 && (mid.y - 1.0).abs() < 1e-9);
    }
}
