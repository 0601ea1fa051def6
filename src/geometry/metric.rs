//! The metric definitions of ARCHITECTURE.md, implemented once: tools, scoring and the question
//! generator all call these.
//!
//! - distance robot -> object: horizontal distance from the sensor's (x, y) to the footprint, 0 inside;
//! - distance object <-> object: between box centres; footprint clearance between two boxes;
//! - passage between A and B: the segment joining the facing edges of their footprints;
//! - keep-outs: a passage widened on each side, or a footprint grown.

use parry2d_f64::query::details::distance_cuboid_cuboid;

use super::obb::OrientedBox;
use super::vec::Vec2;

/// Distance from the robot's sensor position to an object: horizontal, to the oriented footprint,
/// 0 inside it. Used for arrival, "near" and constraint checks.
pub fn footprint_distance(x: f64, y: f64, object: &OrientedBox) -> f64 {
    object.distance_xy(Vec2::new(x, y))
}

/// Whether two footprints overlap (separating-axis test on their edge normals; touching counts).
pub fn footprints_overlap(a: &OrientedBox, b: &OrientedBox) -> bool {
    let (ca, cb) = (a.corners_xy(), b.corners_xy());
    let axes = [a.axis_x(), a.axis_x().perp(), b.axis_x(), b.axis_x().perp()];
    axes.iter().all(|axis| {
        let span = |c: &[Vec2; 4]| {
            c.iter()
                .map(|p| p.dot(*axis))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                })
        };
        let ((a0, a1), (b0, b1)) = (span(&ca), span(&cb));
        a0 <= b1 && b0 <= a1
    })
}

/// Horizontal clearance between two footprints, metres: 0 when they overlap (the separating-axis
/// test above), else parry2d's cuboid-cuboid distance between them.
pub fn footprint_gap_m(a: &OrientedBox, b: &OrientedBox) -> f64 {
    if footprints_overlap(a, b) {
        return 0.0;
    }
    let ((pose_a, cuboid_a), (pose_b, cuboid_b)) = (a.footprint_cuboid(), b.footprint_cuboid());
    distance_cuboid_cuboid(&pose_a.inv_mul(&pose_b), &cuboid_a, &cuboid_b)
}

/// Distance between two objects: between their box centres (3D). Used by `nearest`, `farthest` and
/// the question generator's "closest".
pub fn object_distance(a: &OrientedBox, b: &OrientedBox) -> f64 {
    (a.centre - b.centre).norm()
}

/// A 2D segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment2 {
    pub a: Vec2,
    pub b: Vec2,
}

impl Segment2 {
    pub const fn new(a: Vec2, b: Vec2) -> Self {
        Self { a, b }
    }
    pub fn midpoint(&self) -> Vec2 {
        (self.a + self.b) * 0.5
    }
    pub fn length(&self) -> f64 {
        self.a.distance(self.b)
    }
    pub fn closest_point(&self, p: Vec2) -> Vec2 {
        let d = self.b - self.a;
        let len2 = d.dot(d);
        if len2 <= 0.0 {
            return self.a;
        }
        let t = ((p - self.a).dot(d) / len2).clamp(0.0, 1.0);
        self.a + d * t
    }
    pub fn distance_to(&self, p: Vec2) -> f64 {
        self.closest_point(p).distance(p)
    }
    /// Whether this segment and `other` properly cross or touch.
    pub fn intersects(&self, other: &Segment2) -> bool {
        let orient = |p: Vec2, q: Vec2, r: Vec2| (q - p).cross(r - p);
        let (d1, d2) = (
            orient(other.a, other.b, self.a),
            orient(other.a, other.b, self.b),
        );
        let (d3, d4) = (
            orient(self.a, self.b, other.a),
            orient(self.a, self.b, other.b),
        );
        if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
            && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
        {
            return true;
        }
        let on = |p: Vec2, q: Vec2, r: Vec2| Segment2::new(p, q).distance_to(r) < 1e-12;
        on(other.a, other.b, self.a)
            || on(other.a, other.b, self.b)
            || on(self.a, self.b, other.a)
            || on(self.a, self.b, other.b)
    }
}

/// The passage between two objects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Passage {
    /// Joins the facing edges of the two footprints (the closest pair of footprint points).
    pub segment: Segment2,
}

impl Passage {
    /// "Passed between" = a trajectory step crosses the passage segment.
    pub fn crossed_by(&self, from: Vec2, to: Vec2) -> bool {
        self.segment.intersects(&Segment2::new(from, to))
    }
}

/// The passage between A and B: the shortest segment joining their footprints. Overlapping
/// footprints have no gap; the passage then degenerates to the point midway between the centres.
pub fn passage_segment(a: &OrientedBox, b: &OrientedBox) -> Passage {
    // Candidate closest pairs: every corner against the other footprint. For parallel facing edges
    // several pairs tie; their mean is the middle of the overlap, which is where a robot passes.
    let mut pairs: Vec<(f64, Vec2, Vec2)> = Vec::with_capacity(8);
    for p in a.corners_xy() {
        let q = b.closest_point_xy(p);
        pairs.push((p.distance(q), p, q));
    }
    for q in b.corners_xy() {
        let p = a.closest_point_xy(q);
        pairs.push((p.distance(q), p, q));
    }
    let d_min = pairs.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
    if d_min <= 1e-9 {
        let m = (a.centre.xy() + b.centre.xy()) * 0.5;
        return Passage {
            segment: Segment2::new(m, m),
        };
    }
    let ties: Vec<_> = pairs.iter().filter(|t| t.0 <= d_min + 1e-6).collect();
    let k = 1.0 / ties.len() as f64;
    let pa = ties.iter().fold(Vec2::default(), |s, t| s + t.1 * k);
    let pb = ties.iter().fold(Vec2::default(), |s, t| s + t.2 * k);
    Passage {
        segment: Segment2::new(pa, pb),
    }
}

/// A region the robot must stay out of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KeepOut {
    /// "Avoid the path between A and B": the passage segment widened by `half_width_m` each side.
    Corridor {
        segment: Segment2,
        half_width_m: f64,
    },
    /// "Avoid the path near X": X's footprint grown by a margin.
    Zone { footprint: OrientedBox },
}

impl KeepOut {
    pub fn corridor(passage: &Passage, half_width_m: f64) -> Self {
        KeepOut::Corridor {
            segment: passage.segment,
            half_width_m,
        }
    }
    pub fn near(object: &OrientedBox, margin_m: f64) -> Self {
        KeepOut::Zone {
            footprint: object.grown_xy(margin_m),
        }
    }
    pub fn contains(&self, p: Vec2) -> bool {
        match self {
            KeepOut::Corridor {
                segment,
                half_width_m,
            } => segment.distance_to(p) <= *half_width_m,
            KeepOut::Zone { footprint } => footprint.contains_xy(p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;

    #[test]
    fn passage_joins_facing_edges() {
        let a = OrientedBox::new(Vec3::new(0.0, 0.0, 0.4), Vec3::new(1.0, 1.0, 0.8), 0.0);
        let b = OrientedBox::new(Vec3::new(3.0, 0.0, 0.4), Vec3::new(1.0, 1.0, 0.8), 0.0);
        let p = passage_segment(&a, &b);
        assert!((p.segment.length() - 2.0).abs() < 1e-9);
        assert!((p.segment.midpoint().x - 1.5).abs() < 1e-9);
        assert!(
            p.segment.midpoint().y.abs() < 1e-9,
            "parallel edges: middle of the overlap"
        );
        assert!(p.crossed_by(Vec2::new(1.5, -2.0), Vec2::new(1.5, 2.0)));
        assert!(!p.crossed_by(Vec2::new(1.5, 1.0), Vec2::new(1.5, 2.0)));
    }

    #[test]
    fn keep_outs_contain_what_their_definition_says() {
        let x = OrientedBox::new(Vec3::new(0.0, 0.0, 0.4), Vec3::new(1.0, 1.0, 0.8), 0.0);
        let near = KeepOut::near(&x, 1.0);
        assert!(near.contains(Vec2::new(1.4, 0.0)));
        assert!(!near.contains(Vec2::new(1.6, 0.0)));
        let c = KeepOut::Corridor {
            segment: Segment2::new(Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0)),
            half_width_m: 0.5,
        };
        assert!(c.contains(Vec2::new(1.0, 0.49)));
        assert!(!c.contains(Vec2::new(1.0, 0.51)));
    }
}
