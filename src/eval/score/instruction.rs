//! Instruction following: the challenge score over the question's constraints, nDTW against the
//! reference path, and the trajectory-length ratio.
//!
//! # The challenge score
//!
//! `[score] instruction_points` (6) is shared evenly by the *positive* constraints (`go_to`,
//! `go_near`, `stop_at`, `pass_between`, `pass_near`): each is worth `points / n_positive`. A
//! *keep-out* (`avoid_between`, `avoid_near`) the trajectory enters subtracts one such worth. When
//! a question has no positive constraint, each keep-out is worth `points / n_keep_outs` and the
//! question starts at full points (staying out of everything is the whole task). A question with
//! no constraints at all scores 0 (a corpus error; it must not inflate a result). The total is
//! floored at 0.
//!
//! The trajectory is densified first: linear interpolation between consecutive samples in steps
//! of at most [`DENSIFY_STEP_M`], times interpolated alike, so a robot logged sparsely (or moving
//! fast) cannot jump over a tolerance zone or a keep-out between two samples. Every judgement
//! below is on the densified points, in their order ("time index").
//!
//! When a constraint is met, by the metric definitions of `geometry::metric` (one implementation
//! of ARCHITECTURE.md's):
//! - `go_to`, `go_near`, `pass_near`: at a point whose footprint distance to the object is at most
//!   `tolerance_m` (1.25 m). `closest_m` is the least footprint distance over the trajectory.
//! - `pass_between`: with [`BetweenRule::Crossing`] (the default), at a step (two consecutive
//!   points) that crosses the passage segment between the two footprints ([`Passage::crossed_by`]);
//!   `closest_m` is the least distance to that segment (0 once crossed). With [`BetweenRule::Tolerance`], at a point
//!   within `tolerance_m` of the passage's midpoint; `closest_m` is the least distance to the
//!   midpoint. (Two overlapping footprints have a passage of zero length, which a step crosses only
//!   by passing exactly through it: use the tolerance rule for such scenes.)
//! - `stop_at`: only at the last sample, where the robot came to rest, when its footprint distance
//!   is at most `tolerance_m`; `closest_m` is that resting distance. Passing through on the way does
//!   not count.
//!
//! # Order
//!
//! The positive constraints are walked in the instruction's order with a cursor (a time index,
//! starting at the trajectory's start):
//! - a constraint met at or after the cursor is [`Met::InOrder`]: full worth, and the cursor moves
//!   to the first such time (`at_s` is that time);
//! - one met only before the cursor is [`Met::OutOfOrder`]: `out_of_order_share` (0.5) of its
//!   worth, cursor unchanged (`at_s` is when it was first met);
//! - one never met is [`Met::Missed`]: 0.
//!
//! The walk is greedy: each constraint takes the earliest time that keeps it in order.
//!
//! # Keep-outs
//!
//! `avoid_between` is the passage's corridor ([`KeepOut::corridor`], `[geometry]
//! corridor_half_width_m` each side); `avoid_near` the object's footprint grown by `[geometry]
//! near_margin_m` ([`KeepOut::near`]). A keep-out is [`Met::Entered`] when the trajectory goes from
//! a point outside it to a point inside (`at_s`: the first such entry), else [`Met::Avoided`]: a
//! robot that starts inside and leaves is not penalised, one that leaves and comes back is.
//! `closest_m` is the least footprint distance to the object (`avoid_near`) or to the passage
//! segment (`avoid_between`). Keep-outs are judged independently of the order.
//!
//! A constraint naming an object the scene lacks (the corpus loader refuses such files) is missed
//! (positive) or avoided (keep-out), with no `closest_m`.

use super::ndtw;
use super::types::{BetweenRule, ConstraintOutcome, InstructionScore, Met, Sample, ScoreParams};
use crate::config::GeometrySection;
use crate::eval::corpus::Constraint;
use crate::geometry::{KeepOut, OrientedBox, Passage, Vec2, footprint_distance, passage_segment};
use crate::sim::scene::Scene;

/// The densified trajectory's largest step (m): 0.1, well under the 1.25 m tolerance and the
/// 1.0 m keep-out margin, so the closest approach is measured to within 0.05 m.
pub const DENSIFY_STEP_M: f64 = 0.1;

/// The constraint's `type` as the corpus spells it.
pub fn constraint_name(c: &Constraint) -> &'static str {
    match c {
        Constraint::GoTo { .. } => "go_to",
        Constraint::GoNear { .. } => "go_near",
        Constraint::StopAt { .. } => "stop_at",
        Constraint::PassBetween { .. } => "pass_between",
        Constraint::PassNear { .. } => "pass_near",
        Constraint::AvoidBetween { .. } => "avoid_between",
        Constraint::AvoidNear { .. } => "avoid_near",
    }
}

/// A densified trajectory point.
#[derive(Debug, Clone, Copy)]
struct Point {
    p: Vec2,
    t_s: f64,
}

/// The trajectory with every step cut to at most `step_m` by linear interpolation (positions and
/// times). Each sample is kept; a sample that did not move is kept as a repeated point.
fn densify(trajectory: &[Sample], step_m: f64) -> Vec<Point> {
    let mut out = Vec::with_capacity(trajectory.len());
    let Some(first) = trajectory.first() else {
        return out;
    };
    out.push(Point {
        p: Vec2::new(first.x, first.y),
        t_s: first.t_s,
    });
    for w in trajectory.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b.x - a.x).hypot(b.y - a.y);
        let steps = if step_m > 0.0 && len.is_finite() {
            ((len / step_m).ceil() as usize).max(1)
        } else {
            1
        };
        for j in 1..=steps {
            let f = j as f64 / steps as f64;
            out.push(Point {
                p: Vec2::new(a.x + (b.x - a.x) * f, a.y + (b.y - a.y) * f),
                t_s: a.t_s + (b.t_s - a.t_s) * f,
            });
        }
    }
    out
}

fn object_box(scene: &Scene, id: u32) -> Option<OrientedBox> {
    scene.object(id).map(|o| o.bbox())
}

/// Where a positive constraint is met (ascending indices into the densified trajectory) and its
/// closest approach.
struct Judged {
    met: Vec<usize>,
    closest_m: Option<f64>,
}

fn min_over(points: &[Point], f: impl Fn(Vec2) -> f64) -> Option<f64> {
    points.iter().map(|q| f(q.p)).reduce(f64::min)
}

/// Met where the footprint distance to `b` is within the tolerance.
fn judge_near(points: &[Point], b: &OrientedBox, tolerance_m: f64) -> Judged {
    let d = |p: Vec2| footprint_distance(p.x, p.y, b);
    Judged {
        met: (0..points.len())
            .filter(|&i| d(points[i].p) <= tolerance_m)
            .collect(),
        closest_m: min_over(points, d),
    }
}

fn judge_between(points: &[Point], passage: &Passage, params: &ScoreParams) -> Judged {
    match params.between_rule {
        BetweenRule::Crossing => {
            let met: Vec<usize> = (1..points.len())
                .filter(|&i| passage.crossed_by(points[i - 1].p, points[i].p))
                .collect();
            // A crossed segment was touched: 0, not the nearest densified point's distance.
            let closest_m = if met.is_empty() {
                min_over(points, |p| passage.segment.distance_to(p))
            } else {
                Some(0.0)
            };
            Judged { met, closest_m }
        }
        BetweenRule::Tolerance => {
            let mid = passage.segment.midpoint();
            Judged {
                met: (0..points.len())
                    .filter(|&i| points[i].p.distance(mid) <= params.tolerance_m)
                    .collect(),
                closest_m: min_over(points, |p| p.distance(mid)),
            }
        }
    }
}

fn judge_positive(c: &Constraint, scene: &Scene, points: &[Point], params: &ScoreParams) -> Judged {
    let none = || Judged {
        met: Vec::new(),
        closest_m: None,
    };
    match *c {
        Constraint::GoTo { object }
        | Constraint::GoNear { object }
        | Constraint::PassNear { object } => match object_box(scene, object) {
            Some(b) => judge_near(points, &b, params.tolerance_m),
            None => none(),
        },
        Constraint::StopAt { object } => match (object_box(scene, object), points.last()) {
            (Some(b), Some(rest)) => {
                let d = footprint_distance(rest.p.x, rest.p.y, &b);
                Judged {
                    met: if d <= params.tolerance_m {
                        vec![points.len() - 1]
                    } else {
                        Vec::new()
                    },
                    closest_m: Some(d),
                }
            }
            _ => none(),
        },
        Constraint::PassBetween { a, b } => match (object_box(scene, a), object_box(scene, b)) {
            (Some(ba), Some(bb)) => judge_between(points, &passage_segment(&ba, &bb), params),
            _ => none(),
        },
        // Keep-outs are judged by `judge_keep_out`.
        Constraint::AvoidBetween { .. } | Constraint::AvoidNear { .. } => none(),
    }
}

/// A keep-out's object geometry: what `KeepOut` it makes and what `closest_m` measures to.
enum KeepOutShape {
    Near(OrientedBox),
    Between(Passage),
}

impl KeepOutShape {
    fn of(c: &Constraint, scene: &Scene) -> Option<Self> {
        match *c {
            Constraint::AvoidNear { object } => object_box(scene, object).map(Self::Near),
            Constraint::AvoidBetween { a, b } => Some(Self::Between(passage_segment(
                &object_box(scene, a)?,
                &object_box(scene, b)?,
            ))),
            _ => None,
        }
    }

    fn zone(&self, geometry: &GeometrySection) -> KeepOut {
        match self {
            Self::Near(b) => KeepOut::near(b, geometry.near_margin_m),
            Self::Between(p) => KeepOut::corridor(p, geometry.corridor_half_width_m),
        }
    }

    fn distance(&self, p: Vec2) -> f64 {
        match self {
            Self::Near(b) => footprint_distance(p.x, p.y, b),
            Self::Between(passage) => passage.segment.distance_to(p),
        }
    }
}

/// The first index where the trajectory steps from outside the keep-out to inside, and the
/// closest distance.
fn judge_keep_out(
    c: &Constraint,
    scene: &Scene,
    points: &[Point],
    geometry: &GeometrySection,
) -> (Option<usize>, Option<f64>) {
    let Some(shape) = KeepOutShape::of(c, scene) else {
        return (None, None);
    };
    let zone = shape.zone(geometry);
    let entered =
        (1..points.len()).find(|&i| !zone.contains(points[i - 1].p) && zone.contains(points[i].p));
    (entered, min_over(points, |p| shape.distance(p)))
}

/// Score an instruction-following episode (the rules are the module doc's).
pub fn score(
    constraints: &[Constraint],
    reference_path: &[[f64; 2]],
    scene: &Scene,
    trajectory: &[Sample],
    params: &ScoreParams,
    geometry: &GeometrySection,
) -> InstructionScore {
    let points = densify(trajectory, DENSIFY_STEP_M);
    let n_keep = constraints.iter().filter(|c| c.is_keep_out()).count();
    let n_positive = constraints.len() - n_keep;
    let full = params.instruction_points;
    let (worth, start) = if n_positive > 0 {
        (full / n_positive as f64, 0.0)
    } else if n_keep > 0 {
        (full / n_keep as f64, full)
    } else {
        (0.0, 0.0)
    };

    let mut cursor = 0usize;
    let mut total = start;
    let mut outcomes = Vec::with_capacity(constraints.len());
    for c in constraints {
        let name = constraint_name(c).to_string();
        let outcome = if c.is_keep_out() {
            let (entered, closest_m) = judge_keep_out(c, scene, &points, geometry);
            match entered {
                Some(i) => ConstraintOutcome {
                    constraint: name,
                    met: Met::Entered,
                    points: -worth,
                    at_s: Some(points[i].t_s),
                    closest_m,
                },
                None => ConstraintOutcome {
                    constraint: name,
                    met: Met::Avoided,
                    points: 0.0,
                    at_s: None,
                    closest_m,
                },
            }
        } else {
            let judged = judge_positive(c, scene, &points, params);
            let in_order = judged.met.iter().copied().find(|&i| i >= cursor);
            let (met, pts, at) = match (in_order, judged.met.first()) {
                (Some(i), _) => {
                    cursor = i;
                    (Met::InOrder, worth, Some(i))
                }
                (None, Some(&i)) => (Met::OutOfOrder, worth * params.out_of_order_share, Some(i)),
                (None, None) => (Met::Missed, 0.0, None),
            };
            ConstraintOutcome {
                constraint: name,
                met,
                points: pts,
                at_s: at.map(|i| points[i].t_s),
                closest_m: judged.closest_m,
            }
        };
        total += outcome.points;
        outcomes.push(outcome);
    }

    let driven: Vec<[f64; 2]> = trajectory.iter().map(|s| [s.x, s.y]).collect();
    let driven_m = ndtw::path_length(&driven);
    let reference_m = ndtw::path_length(reference_path);
    InstructionScore {
        points: total.max(0.0),
        max_points: full,
        constraints: outcomes,
        ndtw: ndtw::ndtw(
            &driven,
            reference_path,
            params.ndtw_spacing_m,
            params.ndtw_threshold_m,
        ),
        length_ratio: if reference_m > 0.0 {
            driven_m / reference_m
        } else {
            0.0
        },
        driven_m,
        reference_m,
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{path, scene, unit_object};
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    fn run(constraints: &[Constraint], traj: &[Sample]) -> InstructionScore {
        run_with(constraints, traj, &ScoreParams::default())
    }

    fn run_with(
        constraints: &[Constraint],
        traj: &[Sample],
        params: &ScoreParams,
    ) -> InstructionScore {
        // The scene every test shares (1 x 1 m footprints):
        //   A (1) at (4, 0): x 3.5..4.5, y -0.5..0.5
        //   B (2) at (4, 4): x 3.5..4.5, y 3.5..4.5
        //   C (3) at (2.05, -1.15): x 1.55..2.55, y -1.65..-0.65; grown by 1.0 (the default
        //     near margin): x 0.55..3.55, y -2.65..0.35
        //   D (4) at (2, 21.5) and E (5) at (2, 18.5): their facing edges y = 21 and y = 19, so
        //     the passage is (2, 21) - (2, 19), midpoint (2, 20)
        //   X (6) at (1.5, 10): x 1..2, y 9.5..10.5
        // Paths start off the 0.1 m grid of a zone's edge so no densified point sits on one.
        let s = scene(vec![
            unit_object(1, 4.0, 0.0),
            unit_object(2, 4.0, 4.0),
            unit_object(3, 2.05, -1.15),
            unit_object(4, 2.0, 21.5),
            unit_object(5, 2.0, 18.5),
            unit_object(6, 1.5, 10.0),
        ]);
        let reference = [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]];
        score(
            constraints,
            &reference,
            &s,
            traj,
            params,
            &GeometrySection::default(),
        )
    }

    const A: u32 = 1;
    const B: u32 = 2;
    const C: u32 = 3;

    /// (0,0) at 0 s -> (3,0) at 3 s -> (3,4) at 7 s: 1 m/s, past A, then up to B.
    fn a_then_b() -> Vec<Sample> {
        path(&[(0.0, 0.0, 0.0), (3.0, 0.0, 3.0), (3.0, 4.0, 7.0)])
    }

    #[test]
    fn two_destinations_in_order_score_full_points() {
        let s = run(
            &[
                Constraint::GoTo { object: A },
                Constraint::GoTo { object: B },
            ],
            &a_then_b(),
        );
        // Worth 6 / 2 = 3 each; both in order: 3 + 3 = 6.
        close(s.points, 6.0);
        close(s.max_points, 6.0);
        let (a, b) = (&s.constraints[0], &s.constraints[1]);
        assert_eq!((a.met, b.met), (Met::InOrder, Met::InOrder));
        close(a.points, 3.0);
        close(b.points, 3.0);
        assert_eq!(a.constraint, "go_to");
        // A is within 1.25 m once x >= 3.5 - 1.25 = 2.25: first densified point x = 2.3 (0.1 m
        // steps), at 2.3 s. Closest: (3, 0), 0.5 m from A's face x = 3.5.
        close(a.at_s.unwrap(), 2.3);
        close(a.closest_m.unwrap(), 0.5);
        // B from (3, y): sqrt(0.5^2 + (3.5 - y)^2) <= 1.25 <=> y >= 3.5 - 1.1456 = 2.354: first
        // point y = 2.4 (sqrt(0.25 + 1.21) = 1.208), at 3 + 2.4 = 5.4 s; closest (3, 4): 0.5 m.
        close(b.at_s.unwrap(), 5.4);
        close(b.closest_m.unwrap(), 0.5);
        // The driven path is the reference: nDTW 1, 3 + 4 = 7 m, ratio 1.
        close(s.ndtw, 1.0);
        close(s.driven_m, 7.0);
        close(s.reference_m, 7.0);
        close(s.length_ratio, 1.0);
    }

    #[test]
    fn the_same_destinations_reached_in_reverse_keep_half_for_the_second() {
        // (0,0) 0 s -> (0,4) 4 s -> (3,4) 7 s -> (3,0) 11 s: B first (x >= 2.25 on y = 4:
        // x = 2.3 at 6.3 s), then A (on x = 3 going down, y <= 0.5 + 1.1456 = 1.6456: y = 1.6 at
        // 7 + 2.4 = 9.4 s). B stays met down to y = 2.4 (8.6 s), before A's 9.4 s.
        let traj = path(&[
            (0.0, 0.0, 0.0),
            (0.0, 4.0, 4.0),
            (3.0, 4.0, 7.0),
            (3.0, 0.0, 11.0),
        ]);
        let s = run(
            &[
                Constraint::GoTo { object: A },
                Constraint::GoNear { object: B },
            ],
            &traj,
        );
        // A: first met at 9.4 s, at/after the cursor (0): in order, 3 points, cursor -> 9.4 s.
        // B: met only before 9.4 s: out of order, 0.5 * 3 = 1.5. Total 3 + 1.5 = 4.5.
        let (a, b) = (&s.constraints[0], &s.constraints[1]);
        assert_eq!((a.met, b.met), (Met::InOrder, Met::OutOfOrder));
        close(a.at_s.unwrap(), 9.4);
        close(b.at_s.unwrap(), 6.3);
        close(a.points, 3.0);
        close(b.points, 1.5);
        close(s.points, 4.5);
        // 4 + 3 + 4 = 11 m against the reference's 7: ratio 11 / 7.
        close(s.driven_m, 11.0);
        close(s.length_ratio, 11.0 / 7.0);
        assert!(s.ndtw < 1.0 && s.ndtw > 0.0);
    }

    #[test]
    fn out_of_order_share_is_config() {
        let traj = path(&[
            (0.0, 0.0, 0.0),
            (0.0, 4.0, 4.0),
            (3.0, 4.0, 7.0),
            (3.0, 0.0, 11.0),
        ]);
        let params = ScoreParams {
            out_of_order_share: 0.0,
            ..ScoreParams::default()
        };
        let s = run_with(
            &[
                Constraint::GoTo { object: A },
                Constraint::GoTo { object: B },
            ],
            &traj,
            &params,
        );
        // 3 + 0 * 3.
        close(s.points, 3.0);
    }

    #[test]
    fn entering_a_keep_out_subtracts_one_worth() {
        // C's grown footprint spans x 0.55..3.55, y -2.65..0.35: the leg along y = 0 enters it
        // from outside at the first densified point x >= 0.55, x = 0.6 (0.6 s). Worth 6 / 2 = 3
        // (two positive constraints): 3 + 3 - 3 = 3.
        let s = run(
            &[
                Constraint::GoTo { object: A },
                Constraint::AvoidNear { object: C },
                Constraint::GoTo { object: B },
            ],
            &a_then_b(),
        );
        let c = &s.constraints[1];
        assert_eq!(c.met, Met::Entered);
        assert_eq!(c.constraint, "avoid_near");
        close(c.points, -3.0);
        close(c.at_s.unwrap(), 0.6);
        // Closest to C's footprint (its top face y = -0.65): the y = 0 leg, 0.65 m.
        close(c.closest_m.unwrap(), 0.65);
        close(s.points, 3.0);
        // The keep-out does not break the order of the others.
        assert_eq!(s.constraints[2].met, Met::InOrder);
    }

    #[test]
    fn a_keep_out_left_from_inside_is_not_entered_but_a_return_is() {
        // Starting at (2, 0), inside C's zone, and driving up out of it: avoided.
        let s = run(
            &[Constraint::AvoidNear { object: C }],
            &path(&[(2.0, 0.0, 0.0), (2.0, 2.0, 2.0)]),
        );
        assert_eq!(s.constraints[0].met, Met::Avoided);
        // Only keep-outs: worth 6 / 1, starting at full points: 6.
        close(s.points, 6.0);
        // Out and back in (the zone's top is y = 0.35): entered on the return.
        let s = run(
            &[Constraint::AvoidNear { object: C }],
            &path(&[(2.0, 0.0, 0.0), (2.0, 2.0, 2.0), (2.0, 0.0, 4.0)]),
        );
        assert_eq!(s.constraints[0].met, Met::Entered);
        // Densified y = 2 - 0.1 k on the way back: first inside at y = 0.3 (k = 17), 2 + 1.7 s.
        close(s.constraints[0].at_s.unwrap(), 3.7);
        // 6 - 6 = 0.
        close(s.points, 0.0);
    }

    #[test]
    fn the_total_is_floored_at_zero() {
        // Along y = 0 to (3, 0): B never within 1.25 m (closest from (3, 0) to B's corner
        // (3.5, 3.5): sqrt(0.25 + 12.25) = 3.5355), C entered. Worth 6 / 1 = 6: 0 - 6 -> 0.
        let s = run(
            &[
                Constraint::GoTo { object: B },
                Constraint::AvoidNear { object: C },
            ],
            &path(&[(0.0, 0.0, 0.0), (3.0, 0.0, 3.0)]),
        );
        assert_eq!(s.constraints[0].met, Met::Missed);
        assert!(s.constraints[0].at_s.is_none());
        close(s.constraints[0].points, 0.0);
        close(s.constraints[0].closest_m.unwrap(), 12.5f64.sqrt());
        assert_eq!(s.constraints[1].met, Met::Entered);
        close(s.constraints[1].points, -6.0);
        close(s.points, 0.0);
    }

    const BETWEEN: Constraint = Constraint::PassBetween { a: 4, b: 5 };

    #[test]
    fn between_is_met_by_crossing_the_passage_not_by_going_round() {
        // Straight along y = 20 from x = 0.05: the step x 1.95 -> 2.05 (index 20, 2.0 s) crosses
        // the passage (2, 19)-(2, 21): 6 points, closest 0 (crossed).
        let through = path(&[(0.05, 20.0, 0.0), (4.05, 20.0, 4.0)]);
        let s = run(&[BETWEEN], &through);
        assert_eq!(s.constraints[0].met, Met::InOrder);
        assert_eq!(s.constraints[0].constraint, "pass_between");
        close(s.points, 6.0);
        close(s.constraints[0].at_s.unwrap(), 2.0);
        close(s.constraints[0].closest_m.unwrap(), 0.0);
        // Over the top of D (its footprint ends at y = 22; this runs at y = 23): never crosses.
        // Closest to the passage segment: 2 m ((0, 20), (2, 23) and (4, 19..21) all 2 m off).
        let round = path(&[
            (0.0, 20.0, 0.0),
            (0.0, 23.0, 3.0),
            (4.0, 23.0, 7.0),
            (4.0, 20.0, 10.0),
        ]);
        let s = run(&[BETWEEN], &round);
        assert_eq!(s.constraints[0].met, Met::Missed);
        close(s.constraints[0].closest_m.unwrap(), 2.0);
        close(s.points, 0.0);
    }

    #[test]
    fn between_by_tolerance_counts_coming_near_the_middle() {
        // Up to (1, 20) and back: 1 m from the passage's midpoint (2, 20), never across it.
        let near = path(&[(0.0, 20.0, 0.0), (1.0, 20.0, 1.0), (0.0, 20.0, 2.0)]);
        let crossing = run(&[BETWEEN], &near);
        assert_eq!(crossing.constraints[0].met, Met::Missed);
        close(crossing.points, 0.0);
        let params = ScoreParams {
            between_rule: BetweenRule::Tolerance,
            ..ScoreParams::default()
        };
        let s = run_with(&[BETWEEN], &near, &params);
        assert_eq!(s.constraints[0].met, Met::InOrder);
        // Within 1.25 m of (2, 20) from x = 0.75: first densified point x = 0.8, at 0.8 s.
        close(s.constraints[0].at_s.unwrap(), 0.8);
        close(s.constraints[0].closest_m.unwrap(), 1.0);
        close(s.points, 6.0);
        // Going round (3 m from the midpoint at best, at (2, 23)) misses under either rule.
        let round = path(&[(0.0, 23.0, 0.0), (4.0, 23.0, 4.0)]);
        let s = run_with(&[BETWEEN], &round, &params);
        assert_eq!(s.constraints[0].met, Met::Missed);
        close(s.constraints[0].closest_m.unwrap(), 3.0);
    }

    #[test]
    fn stop_at_is_judged_where_the_robot_rests() {
        // Through A's zone to (3, 0) and back to the start: passing does not count.
        let passing = path(&[(0.0, 0.0, 0.0), (3.0, 0.0, 3.0), (0.0, 0.0, 6.0)]);
        let s = run(&[Constraint::StopAt { object: A }], &passing);
        assert_eq!(s.constraints[0].met, Met::Missed);
        assert_eq!(s.constraints[0].constraint, "stop_at");
        // Resting distance from (0, 0) to A's face x = 3.5: 3.5 m (not the 0.5 m passed at).
        close(s.constraints[0].closest_m.unwrap(), 3.5);
        close(s.points, 0.0);
        // Resting at (3, 0), 0.5 m off: met at the last sample, 3 s.
        let resting = path(&[(0.0, 0.0, 0.0), (3.0, 0.0, 3.0)]);
        let s = run(&[Constraint::StopAt { object: A }], &resting);
        assert_eq!(s.constraints[0].met, Met::InOrder);
        close(s.constraints[0].at_s.unwrap(), 3.0);
        close(s.constraints[0].closest_m.unwrap(), 0.5);
        close(s.points, 6.0);
    }

    #[test]
    fn a_stop_listed_first_puts_what_came_before_the_rest_out_of_order() {
        // "Stop at B" listed before "go to A": the stop's only time is the rest (the end, 7 s),
        // which moves the cursor there; A was met only before (2.3 s to 4.6 s).
        // B in order (3), A out of order (0.5 * 3 = 1.5): 4.5.
        let s = run(
            &[
                Constraint::StopAt { object: B },
                Constraint::GoTo { object: A },
            ],
            &a_then_b(),
        );
        assert_eq!(s.constraints[0].met, Met::InOrder);
        assert_eq!(s.constraints[1].met, Met::OutOfOrder);
        close(s.points, 4.5);
    }

    #[test]
    fn densification_catches_a_zone_between_sparse_samples() {
        // X at (1.5, 10): footprint x 1..2. Two samples 6 m apart, (0, 7) and (0, 13), are each
        // sqrt(1 + 2.5^2) = 2.69 m from X, but the line between passes 1.0 m from it.
        // Within 1.25 m from (0, y) when |y - 9.5| <= 0.75 (sqrt(1 + 0.75^2) = 1.25): first
        // densified point y = 8.8 (sqrt(1 + 0.49) = 1.22; y = 8.7 gives 1.28), at 1.8 s.
        let sparse = path(&[(0.0, 7.0, 0.0), (0.0, 13.0, 6.0)]);
        let s = run(&[Constraint::PassNear { object: 6 }], &sparse);
        assert_eq!(s.constraints[0].met, Met::InOrder);
        assert_eq!(s.constraints[0].constraint, "pass_near");
        close(s.constraints[0].at_s.unwrap(), 1.8);
        close(s.constraints[0].closest_m.unwrap(), 1.0);
        close(s.points, 6.0);
    }

    #[test]
    fn no_trajectory_meets_nothing_and_enters_nothing() {
        let s = run(
            &[
                Constraint::GoTo { object: A },
                Constraint::StopAt { object: B },
                BETWEEN,
                Constraint::AvoidBetween { a: 4, b: 5 },
            ],
            &[],
        );
        assert!(s.constraints[..3].iter().all(|c| c.met == Met::Missed));
        assert_eq!(s.constraints[3].met, Met::Avoided);
        close(s.points, 0.0);
        close(s.ndtw, 0.0);
        close(s.driven_m, 0.0);
        close(s.length_ratio, 0.0);
    }

    #[test]
    fn the_corridor_between_is_a_keep_out() {
        // The corridor: within 0.5 m of (2, 19)-(2, 21). Along y = 20 from x = 0.05: first inside
        // at x = 1.55 (k = 15, 1.5 s). D is reached (1.0 m from (2, 20) to its edge y = 21). One
        // positive constraint, worth 6: 6 - 6 = 0. Closest to the segment: x = 1.95 or 2.05,
        // 0.05 m.
        let constraints = [
            Constraint::AvoidBetween { a: 4, b: 5 },
            Constraint::GoTo { object: 4 },
        ];
        let s = run(&constraints, &path(&[(0.05, 20.0, 0.0), (4.05, 20.0, 4.0)]));
        assert_eq!(s.constraints[0].met, Met::Entered);
        assert_eq!(s.constraints[0].constraint, "avoid_between");
        close(s.constraints[0].at_s.unwrap(), 1.5);
        close(s.constraints[0].closest_m.unwrap(), 0.05);
        assert_eq!(s.constraints[1].met, Met::InOrder);
        close(s.points, 0.0);
        // Round the top: avoided (closest: the leg down x = 3, 1.0 m from the segment); D is
        // reached from (2, 23), 1.0 m from its edge y = 22: 6.
        let s = run(
            &constraints,
            &path(&[
                (0.0, 20.0, 0.0),
                (0.0, 23.0, 3.0),
                (3.0, 23.0, 6.0),
                (3.0, 20.0, 9.0),
            ]),
        );
        assert_eq!(s.constraints[0].met, Met::Avoided);
        close(s.constraints[0].closest_m.unwrap(), 1.0);
        close(s.points, 6.0);
    }

    #[test]
    fn a_missing_object_is_missed_not_a_panic() {
        let s = run(
            &[
                Constraint::GoTo { object: 99 },
                Constraint::AvoidNear { object: 98 },
            ],
            &a_then_b(),
        );
        assert_eq!(s.constraints[0].met, Met::Missed);
        assert!(s.constraints[0].closest_m.is_none());
        assert_eq!(s.constraints[1].met, Met::Avoided);
        close(s.points, 0.0);
    }
}
