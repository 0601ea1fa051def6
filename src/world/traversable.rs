//! The traversable area as the server receives it (`/traversable_area`: points, z = 0), indexed on a
//! grid so that "the traversable point nearest p" is a handful of cell visits.

use std::collections::HashMap;

use crate::geometry::Vec2;

/// Indexed traversable points.
#[derive(Debug, Clone, Default)]
pub struct TraversableMap {
    cell_m: f64,
    cells: HashMap<(i32, i32), Vec<Vec2>>,
    len: usize,
}

impl TraversableMap {
    /// Index `points` on cells of `cell_m` (0.25 m suits a 0.05 m grid of points).
    pub fn new(points: impl IntoIterator<Item = Vec2>, cell_m: f64) -> Self {
        let mut m = TraversableMap {
            cell_m,
            cells: HashMap::new(),
            len: 0,
        };
        for p in points {
            if p.x.is_finite() && p.y.is_finite() {
                m.cells.entry(m.cell_of(p)).or_default().push(p);
                m.len += 1;
            }
        }
        m
    }

    fn cell_of(&self, p: Vec2) -> (i32, i32) {
        (
            (p.x / self.cell_m).floor() as i32,
            (p.y / self.cell_m).floor() as i32,
        )
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest traversable point to `p` within `max_m`, searching rings of cells outwards.
    pub fn nearest(&self, p: Vec2, max_m: f64) -> Option<Vec2> {
        if self.len == 0 {
            return None;
        }
        let c = self.cell_of(p);
        let max_ring = (max_m / self.cell_m).ceil() as i32 + 1;
        let mut best: Option<(f64, Vec2)> = None;
        for ring in 0..=max_ring {
            // Once a candidate is closer than anything a further ring could hold, stop.
            if let Some((d, _)) = best
                && d <= (ring as f64 - 1.0) * self.cell_m
            {
                break;
            }
            for i in -ring..=ring {
                for j in -ring..=ring {
                    if i.abs() != ring && j.abs() != ring {
                        continue;
                    }
                    let Some(points) = self.cells.get(&(c.0 + i, c.1 + j)) else {
                        continue;
                    };
                    for q in points {
                        let d = q.distance(p);
                        if d <= max_m
                            && best.is_none_or(|(bd, bq)| {
                                d < bd || (d == bd && (q.x, q.y) < (bq.x, bq.y))
                            })
                        {
                            best = Some((d, *q));
                        }
                    }
                }
            }
        }
        best.map(|(_, q)| q)
    }

    /// Every indexed point (in no particular order).
    pub fn points(&self) -> impl Iterator<Item = &Vec2> {
        self.cells.values().flatten()
    }

    /// Every point within `radius_m` of `p`.
    pub fn within(&self, p: Vec2, radius_m: f64) -> Vec<Vec2> {
        let (lo, hi) = (
            self.cell_of(p - Vec2::new(radius_m, radius_m)),
            self.cell_of(p + Vec2::new(radius_m, radius_m)),
        );
        let mut out = Vec::new();
        for i in lo.0..=hi.0 {
            for j in lo.1..=hi.1 {
                if let Some(points) = self.cells.get(&(i, j)) {
                    out.extend(points.iter().filter(|q| q.distance(p) <= radius_m));
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_matches_a_linear_scan() {
        let pts: Vec<Vec2> = (0..40)
            .flat_map(|i| {
                (0..10).map(move |j| Vec2::new(i as f64 * 0.05 + 1.0, j as f64 * 0.05 - 3.0))
            })
            .collect();
        let m = TraversableMap::new(pts.clone(), 0.25);
        for q in [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.5, -2.8),
            Vec2::new(10.0, 4.0),
        ] {
            let brute = pts
                .iter()
                .copied()
                .min_by(|a, b| a.distance(q).total_cmp(&b.distance(q)));
            let got = m.nearest(q, 100.0);
            assert_eq!(
                got.map(|g| g.distance(q)),
                brute.map(|b| b.distance(q)),
                "{q:?}"
            );
        }
        assert_eq!(m.nearest(Vec2::new(10.0, 4.0), 1.0), None);
        assert_eq!(m.within(Vec2::new(1.0, -3.0), 0.051).len(), 3);
    }
}
