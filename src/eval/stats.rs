//! The statistics the report needs, pure and dependency-free: mean, sample standard deviation, the
//! paired t test between two arms over the same questions (with its two-sided p from Student's t
//! distribution), the critical t, the smallest mean difference a corpus of `n` questions resolves,
//! and sign counts.
//!
//! Student's t distribution is computed here, through the regularised incomplete beta function
//! (continued fraction, modified Lentz) and a Stirling series for ln Gamma: for `df` degrees of
//! freedom, `P(|T| >= t) = I_x(df / 2, 1 / 2)` with `x = df / (df + t^2)`.
//!
//! Degenerate cases are explicit:
//! - [`mean`] of nothing and [`sample_sd`] of fewer than two values are `None`;
//! - [`paired_t`] is `None` when the two sides differ in length or pair fewer than two questions
//!   (no spread can be estimated);
//! - when every paired difference is the same (`sd_diff` = 0), t is undefined; [`paired_t`] then
//!   reports the limits: a common difference of 0 gives t = 0 and p = 1 (the arms agree on every
//!   question), any other gives t = +-infinity and p = 0 (every question moved by exactly the same
//!   amount). `PairedT::degenerate` says so, so a report can print it as such.

/// Two values closer than this count as equal in [`sign_counts`] (scores are sums of fractions of
/// 6 points; 1e-9 is far below any difference a score can make).
pub const EQUAL_EPS: f64 = 1e-9;

/// Arithmetic mean; `None` for no values.
pub fn mean(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() {
        None
    } else {
        Some(xs.iter().sum::<f64>() / xs.len() as f64)
    }
}

/// Sample standard deviation (divisor n - 1); `None` for fewer than two values.
pub fn sample_sd(xs: &[f64]) -> Option<f64> {
    if xs.len() < 2 {
        return None;
    }
    let m = mean(xs)?;
    let ss: f64 = xs.iter().map(|x| (x - m) * (x - m)).sum();
    Some((ss / (xs.len() - 1) as f64).sqrt())
}

/// A paired t test of `a` against `b`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PairedT {
    /// Pairs compared.
    pub n: usize,
    /// Mean of `a - b`.
    pub mean_diff: f64,
    /// Sample standard deviation of `a - b`.
    pub sd_diff: f64,
    /// `mean_diff / (sd_diff / sqrt(n))`; see the module doc when `sd_diff` is 0.
    pub t: f64,
    /// Degrees of freedom, n - 1.
    pub df: usize,
    /// Two-sided p.
    pub p: f64,
    /// `sd_diff` was 0: t and p are the limits the module doc gives, not a test.
    pub degenerate: bool,
}

/// Paired t test over the pairs `(a[i], b[i])`; `None` when the lengths differ or n < 2.
pub fn paired_t(a: &[f64], b: &[f64]) -> Option<PairedT> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len();
    let mean_diff = mean(&d)?;
    let sd_diff = sample_sd(&d)?;
    let df = n - 1;
    if sd_diff <= 0.0 {
        let (t, p) = if mean_diff == 0.0 {
            (0.0, 1.0)
        } else {
            (f64::INFINITY.copysign(mean_diff), 0.0)
        };
        return Some(PairedT {
            n,
            mean_diff,
            sd_diff,
            t,
            df,
            p,
            degenerate: true,
        });
    }
    let t = mean_diff / (sd_diff / (n as f64).sqrt());
    Some(PairedT {
        n,
        mean_diff,
        sd_diff,
        t,
        df,
        p: t_two_sided_p(t, df as f64),
        degenerate: false,
    })
}

/// Two-sided tail probability `P(|T| >= |t|)` of Student's t with `df` degrees of freedom
/// (df > 0; NaN otherwise).
pub fn t_two_sided_p(t: f64, df: f64) -> f64 {
    if df.is_nan() || df <= 0.0 || t.is_nan() {
        return f64::NAN;
    }
    if t.is_infinite() {
        return 0.0;
    }
    let x = df / (df + t * t);
    regularised_incomplete_beta(x, df / 2.0, 0.5).clamp(0.0, 1.0)
}

/// Student's t cumulative distribution function.
pub fn t_cdf(t: f64, df: f64) -> f64 {
    let tail = t_two_sided_p(t, df) / 2.0;
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The critical value t* > 0 with `P(|T| >= t*) = two_sided_alpha` for `df` degrees of freedom,
/// by bisection; `None` unless df > 0 and 0 < alpha < 1.
pub fn t_critical(df: usize, two_sided_alpha: f64) -> Option<f64> {
    if df == 0 || !(two_sided_alpha > 0.0 && two_sided_alpha < 1.0) {
        return None;
    }
    let df = df as f64;
    // The tail probability falls from 1 at t = 0: widen until it is under alpha.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while t_two_sided_p(hi, df) > two_sided_alpha {
        lo = hi;
        hi *= 2.0;
        if hi > 1e12 {
            return None;
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if t_two_sided_p(mid, df) > two_sided_alpha {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi.max(1.0) {
            break;
        }
    }
    Some(0.5 * (lo + hi))
}

/// The smallest mean paired difference a two-sided test at `alpha` resolves on `n` questions
/// whose differences spread `sd_diff`: `t_critical(n - 1, alpha) * sd_diff / sqrt(n)`. `None`
/// for n < 2.
pub fn resolvable_difference(sd_diff: f64, n: usize, alpha: f64) -> Option<f64> {
    if n < 2 {
        return None;
    }
    Some(t_critical(n - 1, alpha)? * sd_diff / (n as f64).sqrt())
}

/// Over the pairs `(a[i], b[i])` (up to the shorter side): how many `a` scored higher, how many
/// `b` did, how many tied (within [`EQUAL_EPS`]).
pub fn sign_counts(a: &[f64], b: &[f64]) -> (usize, usize, usize) {
    a.iter().zip(b).fold((0, 0, 0), |(aw, bw, eq), (x, y)| {
        if (x - y).abs() <= EQUAL_EPS {
            (aw, bw, eq + 1)
        } else if x > y {
            (aw + 1, bw, eq)
        } else {
            (aw, bw + 1, eq)
        }
    })
}

/// ln Gamma(x) for x > 0: shifted up to x >= 10 by Gamma(x) = Gamma(x + 1) / x, then the
/// Stirling series to the x^-7 term (error under 1e-12 there).
fn ln_gamma(x: f64) -> f64 {
    let mut x = x;
    let mut shift = 0.0;
    while x < 10.0 {
        shift -= x.ln();
        x += 1.0;
    }
    let inv = 1.0 / x;
    let inv2 = inv * inv;
    let series =
        inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0 - inv2 * (1.0 / 1680.0))));
    shift + (x - 0.5) * x.ln() - x + 0.5 * (2.0 * std::f64::consts::PI).ln() + series
}

/// The regularised incomplete beta function I_x(a, b), for a, b > 0 and 0 <= x <= 1.
fn regularised_incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    // The continued fraction converges fast for x < (a + 1) / (a + b + 2); beyond, use
    // I_x(a, b) = 1 - I_{1-x}(b, a).
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - regularised_incomplete_beta(1.0 - x, b, a);
    }
    let ln_front = a * x.ln() + b * (1.0 - x).ln() - (ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b));
    ln_front.exp() * beta_continued_fraction(x, a, b) / a
}

/// The continued fraction 1 / (1 + d1 / (1 + d2 / (1 + ...))) of the incomplete beta function,
/// d_{2m+1} = -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1)),
/// d_{2m} = m (b - m) x / ((a + 2m - 1)(a + 2m)), evaluated by the modified Lentz method.
fn beta_continued_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    const EPS: f64 = 1e-15;
    let guard = |v: f64| if v.abs() < TINY { TINY } else { v };
    // f = 1 / (1 + d1 / ...): start with the first term d1 (m = 0).
    let mut c = 1.0;
    let mut d = 1.0 / guard(1.0 - (a + b) * x / (a + 1.0));
    let mut f = d;
    for m in 1..=500 {
        let m = f64::from(m);
        let even = m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m));
        d = 1.0 / guard(1.0 + even * d);
        c = guard(1.0 + even / c);
        f *= d * c;
        let odd = -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0));
        d = 1.0 / guard(1.0 + odd * d);
        c = guard(1.0 + odd / c);
        let step = d * c;
        f *= step;
        if (step - 1.0).abs() < EPS {
            break;
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} != {b} (tolerance {tol})");
    }

    #[test]
    fn mean_and_sample_sd() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 40 / 8 = 5; squared deviations 9+1+1+1+0+0+4+16 = 32;
        // sample variance 32 / 7; sd sqrt(32 / 7) = 2.13809.
        let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        close(mean(&xs).unwrap(), 5.0, 1e-12);
        close(sample_sd(&xs).unwrap(), (32.0f64 / 7.0).sqrt(), 1e-12);
        assert_eq!(mean(&[]), None);
        assert_eq!(sample_sd(&[1.0]), None);
    }

    #[test]
    fn ln_gamma_matches_factorials_and_root_pi() {
        // Gamma(5) = 24, Gamma(0.5) = sqrt(pi), Gamma(1) = Gamma(2) = 1.
        close(ln_gamma(5.0), 24.0f64.ln(), 1e-12);
        close(ln_gamma(0.5), std::f64::consts::PI.sqrt().ln(), 1e-12);
        close(ln_gamma(1.0), 0.0, 1e-12);
        close(ln_gamma(2.0), 0.0, 1e-12);
        close(
            ln_gamma(30.0),
            (1..30).map(|k| f64::from(k).ln()).sum::<f64>(),
            1e-10,
        );
    }

    #[test]
    fn t_tails_match_the_closed_forms() {
        // df = 1 (Cauchy): P(|T| >= t) = 1 - (2 / pi) atan t; t = 1: 0.5.
        close(t_two_sided_p(1.0, 1.0), 0.5, 1e-12);
        close(
            t_two_sided_p(3.0, 1.0),
            1.0 - 2.0 / std::f64::consts::PI * 3.0f64.atan(),
            1e-12,
        );
        // df = 2: P(|T| >= t) = 1 - t / sqrt(2 + t^2); t = 1: 1 - 1 / sqrt 3 = 0.422650.
        close(t_two_sided_p(1.0, 2.0), 1.0 - 1.0 / 3.0f64.sqrt(), 1e-12);
        close(t_two_sided_p(0.0, 5.0), 1.0, 1e-12);
        close(t_cdf(0.0, 5.0), 0.5, 1e-12);
        close(t_cdf(-1.0, 2.0), (1.0 - 1.0 / 3.0f64.sqrt()) / 2.0, 1e-12);
        // Large df approaches the normal: P(|Z| >= 1.959964) = 0.05.
        close(t_two_sided_p(1.959_964, 1e7), 0.05, 1e-6);
    }

    #[test]
    fn paired_t_on_a_hand_computed_example() {
        // a = 3, 5, 4 against b = 1, 2, 2: differences 2, 3, 2; mean 7/3; deviations -1/3, 2/3,
        // -1/3, squares sum 6/9 = 2/3; variance (2/3) / 2 = 1/3; sd 1/sqrt 3 = 0.57735;
        // standard error sd / sqrt 3 = 1/3; t = (7/3) / (1/3) = 7; df 2.
        // Two-sided p for df = 2: 1 - t / sqrt(2 + t^2) = 1 - 7 / sqrt 51 = 0.019804.
        let r = paired_t(&[3.0, 5.0, 4.0], &[1.0, 2.0, 2.0]).unwrap();
        assert_eq!((r.n, r.df), (3, 2));
        assert!(!r.degenerate);
        close(r.mean_diff, 7.0 / 3.0, 1e-12);
        close(r.sd_diff, 1.0 / 3.0f64.sqrt(), 1e-12);
        close(r.t, 7.0, 1e-12);
        close(r.p, 1.0 - 7.0 / 51.0f64.sqrt(), 1e-12);
        close(r.p, 0.019_804, 1e-6);
        // Swapped: t = -7, same p.
        let s = paired_t(&[1.0, 2.0, 2.0], &[3.0, 5.0, 4.0]).unwrap();
        close(s.t, -7.0, 1e-12);
        close(s.p, r.p, 1e-12);
    }

    #[test]
    fn paired_t_with_four_degrees_of_freedom() {
        // Differences 2, 1, 0, 3, 3: mean 9/5 = 1.8; squared deviations 0.04 + 0.64 + 3.24 +
        // 1.44 + 1.44 = 6.8; variance 6.8 / 4 = 1.7; t = 1.8 / sqrt(1.7 / 5) = 3.086974; df 4.
        // Textbook table, df 4: t(0.025) = 2.776, t(0.01) = 3.747, so 0.02 < p < 0.05; the df = 4
        // closed form F(t) = 1/2 + (3/8) u (1 - t^2 / (12 (1 + t^2/4))), u = t / sqrt(1 + t^2/4),
        // gives u = 1.678509, F = 0.981659, p = 2 (1 - F) = 0.036682.
        let r = paired_t(&[5.0, 7.0, 6.0, 9.0, 8.0], &[3.0, 6.0, 6.0, 6.0, 5.0]).unwrap();
        close(r.mean_diff, 1.8, 1e-12);
        close(r.sd_diff, 1.7f64.sqrt(), 1e-12);
        close(r.t, 1.8 / (1.7f64 / 5.0).sqrt(), 1e-12);
        close(r.t, 3.086_974, 1e-6);
        assert_eq!(r.df, 4);
        close(r.p, 0.036_682, 2e-6);
        assert!(r.p > 0.02 && r.p < 0.05);
    }

    #[test]
    fn paired_t_degenerate_cases_are_explicit() {
        assert!(paired_t(&[1.0], &[0.0]).is_none(), "n < 2");
        assert!(paired_t(&[1.0, 2.0], &[0.0]).is_none(), "lengths differ");
        // Every difference 0: t 0, p 1.
        let same = paired_t(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]).unwrap();
        assert!(same.degenerate);
        assert_eq!((same.t, same.p), (0.0, 1.0));
        // Every difference -1: t -infinity, p 0.
        let shifted = paired_t(&[1.0, 2.0, 3.0], &[2.0, 3.0, 4.0]).unwrap();
        assert!(shifted.degenerate);
        assert_eq!(shifted.t, f64::NEG_INFINITY);
        assert_eq!(shifted.p, 0.0);
        close(shifted.mean_diff, -1.0, 1e-12);
    }

    #[test]
    fn critical_values_match_the_table() {
        // Textbook two-sided 5 % values: df 20 -> 2.086, df 4 -> 2.776, df 1 -> 12.706
        // (exactly tan(0.475 pi) = 12.7062), df 2 -> 4.303 (exactly: 1 - t / sqrt(2 + t^2) = 0.05
        // gives t^2 = 2 * 0.95^2 / (1 - 0.95^2) = 18.5128, t = 4.30265).
        close(t_critical(20, 0.05).unwrap(), 2.086, 5e-4);
        close(t_critical(4, 0.05).unwrap(), 2.776, 5e-4);
        close(
            t_critical(1, 0.05).unwrap(),
            (0.475 * std::f64::consts::PI).tan(),
            1e-8,
        );
        close(
            t_critical(2, 0.05).unwrap(),
            (2.0 * 0.95f64.powi(2) / (1.0 - 0.95f64.powi(2))).sqrt(),
            1e-8,
        );
        // df 20 at 1 %: 2.845.
        close(t_critical(20, 0.01).unwrap(), 2.845, 5e-4);
        assert!(t_critical(0, 0.05).is_none());
        assert!(t_critical(5, 0.0).is_none());
        assert!(t_critical(5, 1.0).is_none());
    }

    #[test]
    fn the_resolvable_difference_shrinks_with_root_n() {
        // sd 1 over 21 questions: 2.086 / sqrt 21 = 0.4552.
        close(
            resolvable_difference(1.0, 21, 0.05).unwrap(),
            2.086 / 21f64.sqrt(),
            2e-4,
        );
        // sd 0.3 over 5: 2.776 * 0.3 / sqrt 5 = 0.3725.
        close(resolvable_difference(0.3, 5, 0.05).unwrap(), 0.3725, 2e-4);
        assert!(resolvable_difference(1.0, 1, 0.05).is_none());
    }

    #[test]
    fn sign_counts_split_wins_losses_and_ties() {
        // 1 > 0, 0.5 = 0.5, 0 < 1, 3 > 2, 1 = 1 + 1e-12 (within EQUAL_EPS).
        let a = [1.0, 0.5, 0.0, 3.0, 1.0];
        let b = [0.0, 0.5, 1.0, 2.0, 1.0 + 1e-12];
        assert_eq!(sign_counts(&a, &b), (2, 1, 2));
        assert_eq!(sign_counts(&[], &[]), (0, 0, 0));
    }
}
