//! Normalised dynamic time warping (Ilharco et al. 2019, "General Evaluation for Instruction
//! Conditioned Navigation using Dynamic Time Warping"): how closely a driven path follows a
//! reference path, 0 to 1, in both shape and order.
//!
//! Both paths are first resampled to a fixed spacing along their arc length (endpoints kept), so
//! the score does not depend on how often odometry was logged or how the reference was drawn.
//! Then `DTW(R, Q)` is the least total Euclidean point-to-point cost over monotone alignments of
//! the two point sequences, and
//!
//! `nDTW(R, Q) = exp(-DTW(R, Q) / (|R| * d_th))`
//!
//! with `|R|` the number of points of the resampled reference and `d_th` the distance threshold
//! (`[score] ndtw_threshold_m`, 3.0 m). An empty path on either side scores 0.

/// Length of a polyline (m).
pub fn path_length(path: &[[f64; 2]]) -> f64 {
    path.windows(2).map(|w| dist(w[0], w[1])).sum()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Points every `spacing_m` along the polyline's arc length, from its first point, plus its last
/// point (kept even when the length is not a multiple of the spacing). A path of one point, or of
/// no length, is its first point. A spacing that is not positive (or not finite) leaves the path
/// as given.
pub fn resample(path: &[[f64; 2]], spacing_m: f64) -> Vec<[f64; 2]> {
    if path.is_empty() {
        return Vec::new();
    }
    if !(spacing_m > 0.0 && spacing_m.is_finite()) {
        return path.to_vec();
    }
    let total = path_length(path);
    let first = path[0];
    let last = path[path.len() - 1];
    if total <= 0.0 {
        return vec![first];
    }
    // Slack so that a length which is a multiple of the spacing does not get its end twice.
    let eps = 1e-9 * spacing_m.max(total);
    let mut out = vec![first];
    let mut k = 1usize;
    // Walk the segments once; `start` is the arc length where segment `i` begins.
    let mut start = 0.0;
    for w in path.windows(2) {
        let len = dist(w[0], w[1]);
        let end = start + len;
        if len > 0.0 {
            loop {
                let s = k as f64 * spacing_m;
                if s > end || s >= total - eps {
                    break;
                }
                let f = (s - start) / len;
                out.push([
                    w[0][0] + (w[1][0] - w[0][0]) * f,
                    w[0][1] + (w[1][1] - w[0][1]) * f,
                ]);
                k += 1;
            }
        }
        start = end;
    }
    out.push(last);
    out
}

/// Dynamic time warping between two point sequences with Euclidean point cost: the least sum of
/// point distances over alignments that start at both first points, end at both last points and
/// never step back. Infinite when either is empty.
pub fn dtw(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::INFINITY;
    }
    // Two rows of the (|a| + 1) x (|b| + 1) table, row 0 / column 0 infinite but the corner.
    let m = b.len();
    let mut prev = vec![f64::INFINITY; m + 1];
    let mut cur = vec![f64::INFINITY; m + 1];
    prev[0] = 0.0;
    for p in a {
        cur[0] = f64::INFINITY;
        for j in 1..=m {
            let best = prev[j - 1].min(prev[j]).min(cur[j - 1]);
            cur[j] = dist(*p, b[j - 1]) + best;
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[m]
}

/// nDTW of `driven` against `reference` after resampling both to `spacing_m`, with distance
/// threshold `threshold_m`. 0 when either path is empty or the threshold is not positive.
pub fn ndtw(driven: &[[f64; 2]], reference: &[[f64; 2]], spacing_m: f64, threshold_m: f64) -> f64 {
    if driven.is_empty() || reference.is_empty() || threshold_m.is_nan() || threshold_m <= 0.0 {
        return 0.0;
    }
    let q = resample(driven, spacing_m);
    let r = resample(reference, spacing_m);
    let d = dtw(&r, &q);
    if !d.is_finite() {
        return 0.0;
    }
    (-d / (r.len() as f64 * threshold_m)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    #[test]
    fn resampling_walks_the_arc_length_and_keeps_both_ends() {
        // (0,0) -> (1,0) -> (1,1): length 2, every 0.4 m: s = 0, 0.4, 0.8 on the first leg,
        // 1.2, 1.6 on the second (y = s - 1), then the end at s = 2 (a multiple: not doubled).
        let r = resample(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 0.4);
        let want = [
            [0.0, 0.0],
            [0.4, 0.0],
            [0.8, 0.0],
            [1.0, 0.2],
            [1.0, 0.6],
            [1.0, 1.0],
        ];
        assert_eq!(r.len(), want.len(), "{r:?}");
        for (p, w) in r.iter().zip(want) {
            close(p[0], w[0]);
            close(p[1], w[1]);
        }
        // Length 1 at spacing 0.3: 0, 0.3, 0.6, 0.9, then the end at 1.0.
        let r = resample(&[[0.0, 0.0], [1.0, 0.0]], 0.3);
        assert_eq!(r.len(), 5, "{r:?}");
        close(r[3][0], 0.9);
        close(r[4][0], 1.0);
        // A robot that never moved: one point.
        assert_eq!(resample(&[[2.0, 3.0], [2.0, 3.0]], 0.25), vec![[2.0, 3.0]]);
        assert!(resample(&[], 0.25).is_empty());
    }

    #[test]
    fn identical_paths_score_one() {
        let p = [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]];
        close(ndtw(&p, &p, 0.25, 3.0), 1.0);
        // Logged at different rates along the same line: resampling makes them identical.
        let dense: Vec<[f64; 2]> = (0..=30).map(|i| [f64::from(i) * 0.1, 0.0]).collect();
        close(ndtw(&dense, &[[0.0, 0.0], [3.0, 0.0]], 0.25, 3.0), 1.0);
    }

    #[test]
    fn a_parallel_offset_costs_its_distance_per_reference_point() {
        // R = (0,0) -> (1,0) at 0.5 m: 3 points; Q the same 0.3 m to the side. The diagonal
        // alignment is the cheapest (each of the >= 3 matched pairs costs at least 0.3):
        // DTW = 3 * 0.3 = 0.9; nDTW = exp(-0.9 / (3 * 3.0)) = exp(-0.1) = 0.904837418.
        let r = [[0.0, 0.0], [1.0, 0.0]];
        let q = [[0.0, 0.3], [1.0, 0.3]];
        close(dtw(&resample(&r, 0.5), &resample(&q, 0.5)), 0.9);
        close(ndtw(&q, &r, 0.5, 3.0), (-0.1f64).exp());
        close(ndtw(&q, &r, 0.5, 3.0), 0.904_837_418_035_959_6);
    }

    #[test]
    fn overshooting_warps_onto_the_reference_end() {
        // R = (0,0) -> (1,0) at 1 m: 2 points; Q = (0,0) -> (2,0): (0,0), (1,0), (2,0).
        // Alignment (0,0)-(0,0) 0, (1,0)-(1,0) 0, (1,0)-(2,0) 1: DTW = 1;
        // nDTW = exp(-1 / (2 * 3.0)) = exp(-1/6) = 0.846481725.
        let r = [[0.0, 0.0], [1.0, 0.0]];
        let q = [[0.0, 0.0], [2.0, 0.0]];
        close(ndtw(&q, &r, 1.0, 3.0), 0.846_481_724_890_614);
        close(path_length(&q), 2.0);
    }

    #[test]
    fn nothing_to_compare_scores_zero() {
        assert_eq!(ndtw(&[], &[[0.0, 0.0]], 0.25, 3.0), 0.0);
        assert_eq!(ndtw(&[[0.0, 0.0]], &[], 0.25, 3.0), 0.0);
        assert_eq!(dtw(&[], &[[0.0, 0.0]]), f64::INFINITY);
    }
}
