//! Statistics of per-seed final performance: percentiles, interquartile mean with a
//! percentile-bootstrap interval, Welch's t-test, a permutation test and the probability of
//! improvement. Distributions come from `statrs`; the resampling is written here because it is
//! a few lines over a seeded ChaCha stream, which keeps every number reproducible.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Seed of every bootstrap and permutation stream (fixed, so reports are reproducible).
pub const BOOTSTRAP_SEED: u64 = 20180322;
/// Bootstrap resamples.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;
/// The permutation test enumerates every split up to this many (10 vs 10 seeds: 184,756;
/// 11 vs 11: 705,432), else it draws [`BOOTSTRAP_RESAMPLES`] seeded shuffles.
pub const EXACT_PERMUTATION_LIMIT: f64 = 1_000_000.0;

/// Mean of a slice (NaN when empty).
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Sample variance with n - 1 in the denominator.
pub fn variance(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() as f64 - 1.0)
}

/// The q-th percentile (0..=100) with linear interpolation between order statistics
/// (NumPy's and pandas' default).
pub fn percentile(x: &[f64], q: f64) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    percentile_sorted(&s, q)
}

fn percentile_sorted(s: &[f64], q: f64) -> f64 {
    let pos = q / 100.0 * (s.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    s[lo] + (s[hi] - s[lo]) * (pos - lo as f64)
}

/// Interquartile mean as rliable defines it: `scipy.stats.trim_mean(x, 0.25)`, the mean of
/// the values left after cutting floor(0.25 n) from each end of the sorted sample.
pub fn iqm(x: &[f64]) -> f64 {
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let cut = (0.25 * s.len() as f64).floor() as usize;
    mean(&s[cut..s.len() - cut])
}

/// A point estimate with a 95% interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// The estimate on the full sample.
    pub point: f64,
    /// 2.5th percentile of the bootstrap distribution.
    pub lo: f64,
    /// 97.5th percentile of the bootstrap distribution.
    pub hi: f64,
}

/// IQM with a 95% percentile-bootstrap interval, resampling seeds with replacement.
pub fn iqm_ci(x: &[f64]) -> Interval {
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut buf = vec![0.0; x.len()];
    let mut stats: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            for b in buf.iter_mut() {
                *b = x[rng.random_range(0..x.len())];
            }
            iqm(&buf)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    Interval {
        point: iqm(x),
        lo: percentile_sorted(&stats, 2.5),
        hi: percentile_sorted(&stats, 97.5),
    }
}

/// P(X > Y) + 0.5 P(X = Y) over all pairs: the probability that a run of X beats a run of Y.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> f64 {
    let mut s = 0.0;
    for a in x {
        for b in y {
            s += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    s / (x.len() * y.len()) as f64
}

/// Probability of improvement with a 95% interval, resampling each sample independently
/// (a stratified bootstrap, as rliable does for two algorithms on one task).
pub fn probability_of_improvement_ci(x: &[f64], y: &[f64]) -> Interval {
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let (mut bx, mut by) = (vec![0.0; x.len()], vec![0.0; y.len()]);
    let mut stats: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            for b in bx.iter_mut() {
                *b = x[rng.random_range(0..x.len())];
            }
            for b in by.iter_mut() {
                *b = y[rng.random_range(0..y.len())];
            }
            probability_of_improvement(&bx, &by)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    Interval {
        point: probability_of_improvement(x, y),
        lo: percentile_sorted(&stats, 2.5),
        hi: percentile_sorted(&stats, 97.5),
    }
}

/// mean(x) - mean(y) with a percentile-bootstrap interval at `confidence` (0.90 for the
/// verdict's equivalence test, 0.95 for the claims), resampling each sample independently
/// with replacement, as `scipy.stats.bootstrap((x, y), ..., method="percentile")` does.
pub fn difference_of_means_ci(x: &[f64], y: &[f64], confidence: f64) -> Interval {
    let point = mean(x) - mean(y);
    if x.is_empty() || y.is_empty() {
        return Interval {
            point,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let resample_mean = |v: &[f64], rng: &mut ChaCha8Rng| {
        (0..v.len())
            .map(|_| v[rng.random_range(0..v.len())])
            .sum::<f64>()
            / v.len() as f64
    };
    let mut stats: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| resample_mean(x, &mut rng) - resample_mean(y, &mut rng))
        .collect();
    stats.sort_by(f64::total_cmp);
    let tail = 50.0 * (1.0 - confidence);
    Interval {
        point,
        lo: percentile_sorted(&stats, tail),
        hi: percentile_sorted(&stats, 100.0 - tail),
    }
}

/// Holm's step-down adjustment of a family of p-values, in the input's order: the k-th
/// smallest is multiplied by (m - k + 1), made monotone, capped at 1. NaN p-values are left
/// NaN and do not count in m.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..p.len()).filter(|&i| p[i].is_finite()).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let m = order.len();
    let mut out = vec![f64::NAN; p.len()];
    let mut running = 0.0f64;
    for (k, &i) in order.iter().enumerate() {
        running = running.max(((m - k) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

/// Power a claim's negative evidence is read at: an absence claim's seeds detect
/// [`detectable_difference`], and a split claim's seeds include a failing one at
/// [`detectable_share`], with this probability.
pub const DETECTION_POWER: f64 = 0.8;

/// The smallest true difference of means a two-sided test at `alpha` finds with probability
/// `power`, given these samples' sizes and spreads: what "no difference was found" is worth,
/// since a smaller one could be there unseen. Welch's t approximation: (t quantile at
/// 1 - alpha/2 plus t quantile at `power`) times the standard error, Welch-Satterthwaite
/// degrees of freedom. The claims' permutation test is exact and, at a few seeds, coarser, so
/// this is a guide to the size, not its power to the digit. NaN below two values a side.
pub fn detectable_difference(x: &[f64], y: &[f64], alpha: f64, power: f64) -> f64 {
    if x.len() < 2 || y.len() < 2 {
        return f64::NAN;
    }
    let (a, b) = (variance(x) / x.len() as f64, variance(y) / y.len() as f64);
    let se = (a + b).sqrt();
    if se == 0.0 {
        return 0.0;
    }
    let df = (a + b).powi(2) / (a * a / (x.len() - 1) as f64 + b * b / (y.len() - 1) as f64);
    let Ok(t) = StudentsT::new(0.0, 1.0, df) else {
        return f64::NAN;
    };
    (t.inverse_cdf(1.0 - alpha / 2.0) + t.inverse_cdf(power)) * se
}

/// The smallest share of failing seeds at which `n` seeds include at least one failing seed
/// with probability `power`: what "no seed failed" is worth, since a rarer failure could be
/// there unseen. Seeds fail independently, so none of `n` fails with probability
/// `(1 - share)^n`. NaN for no seeds.
pub fn detectable_share(n: usize, power: f64) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    1.0 - (1.0 - power).powf(1.0 / n as f64)
}

/// Sample standard deviation (n - 1), NaN below two values.
pub fn sd(x: &[f64]) -> f64 {
    if x.len() < 2 {
        f64::NAN
    } else {
        variance(x).sqrt()
    }
}

/// Result of a two-sample test of a difference of means.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwoSample {
    /// mean(x) - mean(y).
    pub diff: f64,
    /// Test statistic (t for Welch; the difference for the permutation test).
    pub statistic: f64,
    /// Two-sided p-value.
    pub p: f64,
}

/// Welch's unequal-variance t-test, two-sided (as `scipy.stats.ttest_ind(equal_var=False)`).
/// NaN p-value when either sample has fewer than two values or both variances are zero.
pub fn welch(x: &[f64], y: &[f64]) -> TwoSample {
    let diff = mean(x) - mean(y);
    if x.len() < 2 || y.len() < 2 {
        return TwoSample {
            diff,
            statistic: f64::NAN,
            p: f64::NAN,
        };
    }
    let (vx, vy) = (variance(x) / x.len() as f64, variance(y) / y.len() as f64);
    let se = (vx + vy).sqrt();
    let t = diff / se;
    let df = (vx + vy).powi(2)
        / (vx.powi(2) / (x.len() as f64 - 1.0) + vy.powi(2) / (y.len() as f64 - 1.0));
    let p = match StudentsT::new(0.0, 1.0, df) {
        Ok(dist) if t.is_finite() => 2.0 * dist.cdf(-t.abs()),
        _ => f64::NAN,
    };
    TwoSample {
        diff,
        statistic: t,
        p,
    }
}

/// Two-sided permutation test of the difference of means, p = P(|T| >= |t|) under relabelling:
/// exact over all splits when there are at most [`EXACT_PERMUTATION_LIMIT`] of them, else
/// Monte Carlo with [`BOOTSTRAP_RESAMPLES`] seeded shuffles. (For equal sample sizes this is
/// scipy's `permutation_test(..., alternative='two-sided')`, whose null is then symmetric.)
pub fn permutation_test(x: &[f64], y: &[f64]) -> TwoSample {
    let diff = mean(x) - mean(y);
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let (n, k) = (pooled.len(), x.len());
    let total: f64 = pooled.iter().sum();
    let observed = diff.abs() - 1e-9 * diff.abs().max(1.0);
    let stat = |sum_x: f64| (sum_x / k as f64 - (total - sum_x) / (n - k) as f64).abs();
    let splits = binomial(n, k);
    let (mut hits, mut count) = (0u64, 0u64);
    if splits <= EXACT_PERMUTATION_LIMIT {
        let mut idx: Vec<usize> = (0..k).collect();
        loop {
            let s: f64 = idx.iter().map(|&i| pooled[i]).sum();
            hits += u64::from(stat(s) >= observed);
            count += 1;
            if !next_combination(&mut idx, n) {
                break;
            }
        }
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
        let mut perm = pooled.clone();
        for _ in 0..BOOTSTRAP_RESAMPLES {
            for i in (1..n).rev() {
                perm.swap(i, rng.random_range(0..=i));
            }
            hits += u64::from(stat(perm[..k].iter().sum()) >= observed);
            count += 1;
        }
    }
    TwoSample {
        diff,
        statistic: diff,
        p: hits as f64 / count as f64,
    }
}

/// The smallest p [`permutation_test`] can return for samples of `n_x` and `n_y` values (no
/// ties): with few seeds no difference, however large, reaches a small p, and a test that
/// cannot reject should say so rather than read as "no effect". Exact splits: the observed one
/// (and, for equal sizes, its mirror) out of all; Monte Carlo: one hit in the resamples.
pub fn smallest_permutation_p(n_x: usize, n_y: usize) -> f64 {
    let splits = binomial(n_x + n_y, n_x);
    if splits <= EXACT_PERMUTATION_LIMIT {
        (if n_x == n_y { 2.0 } else { 1.0 }) / splits
    } else {
        1.0 / BOOTSTRAP_RESAMPLES as f64
    }
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

fn next_combination(idx: &mut [usize], n: usize) -> bool {
    let k = idx.len();
    let mut i = k;
    while i > 0 {
        i -= 1;
        if idx[i] < n - k + i {
            idx[i] += 1;
            for j in i + 1..k {
                idx[j] = idx[j - 1] + 1;
            }
            return true;
        }
    }
    false
}

/// Trailing rolling mean over `window` values with at least one value (pandas'
/// `rolling(window, min_periods=1).mean()`). Each window is summed afresh, so a non-finite
/// value spoils only the windows that hold it. The oracle of [`super::band::rolling_mean`],
/// which the analysis uses.
pub fn rolling_mean(x: &[f64], window: usize) -> Vec<f64> {
    (0..x.len())
        .map(|i| mean(&x[(i + 1).saturating_sub(window)..=i]))
        .collect()
}

/// The largest mean of `window` consecutive values (pandas'
/// `rolling(window).mean().max()`): NaN when there are fewer values than `window`, and
/// windows with a NaN are skipped. The oracle of [`super::band::max_rolling_mean`].
pub fn max_rolling_mean(x: &[f64], window: usize) -> f64 {
    if window == 0 || x.len() < window {
        return f64::NAN;
    }
    x.windows(window).map(mean).fold(f64::NAN, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smallest_permutation_p_is_what_separated_samples_get() {
        // Three seeds each, every one of x above every one of y: 2 of the 20 splits are as
        // extreme, so p = 0.1 and no 3-seed comparison can reach 0.05.
        let (x, y) = ([10.0, 11.0, 12.5], [0.0, 1.0, 2.0]);
        assert_eq!(permutation_test(&x, &y).p, smallest_permutation_p(3, 3));
        assert!((smallest_permutation_p(3, 3) - 0.1).abs() < 1e-12);
        // Unequal sizes: no p below the bound, and an extreme x reaches it.
        let (x, y) = ([100.0, 101.0], [0.0, 1.0, 2.0, 3.0]);
        assert_eq!(permutation_test(&x, &y).p, smallest_permutation_p(2, 4));
        // Past the exact limit: one hit in the resamples.
        assert_eq!(
            smallest_permutation_p(12, 12),
            1.0 / BOOTSTRAP_RESAMPLES as f64
        );
    }

    #[test]
    fn detectable_share_is_where_a_failure_is_seen_at_the_asked_power() {
        // 3 seeds: share q with 1 - (1 - q)^3 = 0.8, q = 1 - 0.2^(1/3) = 0.4152.
        let q = detectable_share(3, 0.8);
        assert!((q - 0.415_196).abs() < 1e-6, "{q}");
        assert!((1.0 - (1.0 - q).powi(3) - 0.8).abs() < 1e-12);
        // More seeds see rarer failures; one seed sees a failure at 80% only if 80% fail.
        assert!(detectable_share(10, 0.8) < q);
        assert!((detectable_share(1, 0.8) - 0.8).abs() < 1e-12);
        assert!(detectable_share(0, 0.8).is_nan());
    }

    #[test]
    fn detectable_difference_matches_the_textbook_sample_size() {
        // Two groups of 10 with SD 1, alpha 0.05, power 0.8: Cohen's d = 1.325 (G*Power and
        // statsmodels' TTestIndPower, by the noncentral t; the approximation is within 0.005).
        let unit = |n: usize, shift: f64| -> Vec<f64> {
            // n values with mean `shift` and sample SD exactly 1.
            let base: Vec<f64> = (0..n).map(|i| i as f64 - (n - 1) as f64 / 2.0).collect();
            let s = sd(&base);
            base.iter().map(|v| v / s + shift).collect()
        };
        let d = detectable_difference(&unit(10, 0.0), &unit(10, 3.0), 0.05, 0.8);
        assert!((d - 1.325).abs() < 0.005, "{d}");
        // Fewer seeds or a stricter alpha detect only larger differences.
        let (x, y) = (unit(10, 0.0), unit(10, 0.0));
        assert!(detectable_difference(&unit(3, 0.0), &unit(3, 0.0), 0.05, 0.8) > d);
        assert!(detectable_difference(&x, &y, 0.05 / 3.0, 0.8) > d);
        assert!(detectable_difference(&x[..1], &y, 0.05, 0.8).is_nan());
    }

    #[test]
    fn percentile_interpolates_linearly() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&x, 25.0), 1.75);
        assert_eq!(percentile(&x, 50.0), 2.5);
        assert_eq!(percentile(&x, 100.0), 4.0);
    }

    #[test]
    fn iqm_trims_a_quarter_each_side() {
        // n = 10: cut 2 from each end.
        let x = [10.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, -100.0];
        assert_eq!(iqm(&x), (2.0 + 3.0 + 4.0 + 5.0 + 6.0 + 7.0) / 6.0);
    }

    #[test]
    fn exact_permutation_counts_every_split() {
        // x = {3, 4}, y = {1, 2}: of the 6 splits, 2 are as extreme (the observed and its mirror).
        let t = permutation_test(&[3.0, 4.0], &[1.0, 2.0]);
        assert!((t.p - 2.0 / 6.0).abs() < 1e-12, "{}", t.p);
    }

    #[test]
    fn holm_steps_down_and_stays_monotone() {
        // sorted 0.01, 0.02, 0.04 with m = 3: 0.03, 0.04, 0.04 (monotone), in input order.
        let adj = holm(&[0.04, 0.01, f64::NAN, 0.02]);
        assert!((adj[1] - 0.03).abs() < 1e-15 && (adj[3] - 0.04).abs() < 1e-15);
        assert!((adj[0] - 0.04).abs() < 1e-15 && adj[2].is_nan());
        assert_eq!(holm(&[0.9, 0.8]), vec![1.0, 1.0]);
    }

    #[test]
    fn difference_interval_brackets_the_difference_and_narrows_with_confidence() {
        let x: Vec<f64> = (0..10).map(|i| f64::from(i) * 10.0).collect();
        let y: Vec<f64> = (0..10).map(|i| f64::from(i) * 10.0 + 5.0).collect();
        let w95 = difference_of_means_ci(&x, &y, 0.95);
        let w90 = difference_of_means_ci(&x, &y, 0.90);
        assert_eq!(w95.point, -5.0);
        assert!(w95.lo < w90.lo && w90.lo < -5.0 && -5.0 < w90.hi && w90.hi < w95.hi);
    }

    #[test]
    fn rolling_mean_has_min_periods_one() {
        assert_eq!(
            rolling_mean(&[2.0, 4.0, 6.0, 8.0], 2),
            vec![2.0, 3.0, 5.0, 7.0]
        );
        // A NaN spoils the windows that hold it, not the ones after.
        let r = rolling_mean(&[2.0, f64::NAN, 6.0, 8.0], 2);
        assert!(r[1].is_nan() && r[2].is_nan());
        assert_eq!((r[0], r[3]), (2.0, 7.0));
    }

    #[test]
    fn max_rolling_mean_needs_a_full_window() {
        assert_eq!(max_rolling_mean(&[1.0, 5.0, 3.0, 2.0], 2), 4.0);
        assert!(max_rolling_mean(&[1.0, 5.0], 3).is_nan());
        assert_eq!(max_rolling_mean(&[f64::NAN, 5.0, 3.0], 2), 4.0);
    }

    #[test]
    fn probability_of_improvement_counts_ties_half() {
        assert_eq!(
            probability_of_improvement(&[1.0, 3.0], &[1.0, 2.0]),
            (0.5 + 0.0 + 1.0 + 1.0) / 4.0
        );
    }
}
