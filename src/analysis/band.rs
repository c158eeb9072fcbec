//! The curve statistics the paper's figures and claims rest on, computed by polars: the
//! across-seed mean and 25th/75th percentiles of a step (linear interpolation, as NumPy and
//! pandas), and the trailing rolling means that smooth them. The rolling means run polars'
//! own fixed-window kernel (`polars_compute::rolling`, what polars' `rolling_mean` expression
//! runs; its eager `Series` wrapper lives in `polars-time`, a crate the tree does not have).
//!
//! [`super::stats`] keeps hand-written twins of these (`mean`, `percentile`,
//! `rolling_mean`, `max_rolling_mean`) as the oracle the tests compare with.

use polars::polars_compute::rolling::no_nulls;
use polars::prelude::*;

/// The across-seed statistics of one step: how many values, their mean, 25th and 75th
/// percentiles. Empty input gives `n = 0` and NaNs.
pub fn step_band(values: &Float64Chunked) -> PolarsResult<(u32, f64, f64, f64)> {
    let nan = f64::NAN;
    let mean = values.mean().unwrap_or(nan);
    let p25 = values
        .quantile(0.25, QuantileMethod::Linear)?
        .unwrap_or(nan);
    let p75 = values
        .quantile(0.75, QuantileMethod::Linear)?
        .unwrap_or(nan);
    Ok((values.len() as u32, mean, p25, p75))
}

/// The q-th quantile (0..=1) of `x` with linear interpolation; NaN when empty.
pub fn quantile(x: &[f64], q: f64) -> f64 {
    Float64Chunked::from_slice(PlSmallStr::EMPTY, x)
        .quantile(q, QuantileMethod::Linear)
        .ok()
        .flatten()
        .unwrap_or(f64::NAN)
}

/// Trailing rolling mean over `window` values with at least `min_periods` of them: `None`
/// where fewer. A NaN spoils exactly the windows that hold it (pandas' behaviour).
fn rolling(x: &[f64], window: usize, min_periods: usize) -> Vec<Option<f64>> {
    if x.is_empty() || window == 0 {
        return vec![None; x.len()];
    }
    let window = window.min(x.len());
    let min_periods = min_periods.clamp(1, window);
    let out = no_nulls::rolling_mean(x, window, min_periods, false, None, None)
        .and_then(|a| Series::from_arrow(PlSmallStr::EMPTY, a))
        .expect("window >= min_periods >= 1, and the f64 kernel gives f64");
    out.f64()
        .expect("the f64 kernel gives f64")
        .iter()
        .collect()
}

/// Trailing rolling mean over `window` values with at least one value (pandas'
/// `rolling(window, min_periods=1).mean()`): the paper's 50-point smoothing.
pub fn rolling_mean(x: &[f64], window: usize) -> Vec<f64> {
    rolling(x, window, 1)
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect()
}

/// The largest mean of `window` consecutive values (pandas' `rolling(window).mean().max()`):
/// NaN when there are fewer values than `window`; windows with a NaN are skipped.
pub fn max_rolling_mean(x: &[f64], window: usize) -> f64 {
    if window == 0 || x.len() < window {
        return f64::NAN;
    }
    rolling(x, window, window)
        .into_iter()
        .flatten()
        .fold(f64::NAN, f64::max)
}

#[cfg(test)]
mod tests {
    use super::super::stats;
    use super::*;

    /// Within 1e-12 of the oracle, relative to the values' scale (returns reach thousands).
    fn close(a: f64, b: f64) -> bool {
        (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    fn series(n: usize, seed: u64) -> Vec<f64> {
        // A learning-curve-like walk in the thousands (a fixed LCG: no test dependency).
        let mut s = seed;
        let mut v = -500.0;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                v += ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.45) * 80.0;
                v
            })
            .collect()
    }

    #[test]
    fn rolling_means_agree_with_the_hand_written_oracle() {
        for (n, window) in [(1, 50), (49, 50), (50, 50), (1000, 50), (3000, 50), (7, 3)] {
            let x = series(n, n as u64);
            let ours = rolling_mean(&x, window);
            let oracle = stats::rolling_mean(&x, window);
            assert_eq!(ours.len(), oracle.len());
            for (i, (a, b)) in ours.iter().zip(&oracle).enumerate() {
                assert!(close(*a, *b), "n {n} window {window} at {i}: {a} vs {b}");
            }
            let (a, b) = (
                max_rolling_mean(&x, window),
                stats::max_rolling_mean(&x, window),
            );
            assert!(close(a, b), "max, n {n} window {window}: {a} vs {b}");
        }
    }

    #[test]
    fn a_nan_spoils_only_the_windows_that_hold_it() {
        let mut x = series(200, 3);
        x[120] = f64::NAN;
        let ours = rolling_mean(&x, 50);
        let oracle = stats::rolling_mean(&x, 50);
        for (i, (a, b)) in ours.iter().zip(&oracle).enumerate() {
            assert_eq!(a.is_nan(), (120..170).contains(&i), "at {i}");
            assert!(close(*a, *b), "at {i}: {a} vs {b}");
        }
        let (a, b) = (max_rolling_mean(&x, 50), stats::max_rolling_mean(&x, 50));
        assert!(a.is_finite() && close(a, b), "{a} vs {b}");
    }

    #[test]
    fn step_bands_and_quantiles_agree_with_the_oracle() {
        for n in [1, 2, 3, 5, 10, 20] {
            let x = series(n, 17 + n as u64);
            let (k, mean, p25, p75) =
                step_band(&Float64Chunked::from_slice(PlSmallStr::EMPTY, &x)).unwrap();
            assert_eq!(k as usize, n);
            assert!(close(mean, stats::mean(&x)), "mean n {n}");
            assert!(close(p25, stats::percentile(&x, 25.0)), "p25 n {n}");
            assert!(close(p75, stats::percentile(&x, 75.0)), "p75 n {n}");
            for q in [0.0, 0.1, 0.5, 0.9, 1.0] {
                assert!(close(quantile(&x, q), stats::percentile(&x, q * 100.0)));
            }
        }
        assert!(quantile(&[], 0.5).is_nan());
        let (k, mean, ..) = step_band(&Float64Chunked::from_slice(PlSmallStr::EMPTY, &[])).unwrap();
        assert_eq!(k, 0);
        assert!(mean.is_nan());
    }
}
