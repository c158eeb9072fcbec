//! Final performance: per seed, the mean eval return over the last 100 epochs (or over all of
//! them when a run has fewer: the window is recorded); per cell, its distribution over seeds;
//! per architecture, the comparison with the baseline on the same robot and, with the original
//! runs loaded, with the original's runs of the same cell.

use polars::prelude::PolarsResult;
use serde::Serialize;

use super::band;
use super::load::{Dataset, SeedKey, Source};
use super::stats::{self, Interval, TwoSample};
use crate::arch::Arch;
use crate::env::Robot;

/// Epochs averaged for the final performance.
pub const FINAL_WINDOW: usize = 100;
/// Window of the per-seed rolling mean whose maximum is reported ("max roll-50").
pub const ROLL_WINDOW: usize = 50;

/// One seed's numbers.
#[derive(Clone, Debug, Serialize)]
pub struct SeedFinal {
    /// Which seed.
    #[serde(flatten)]
    pub key: SeedKey,
    /// Epochs it has.
    pub epochs: u32,
    /// It has every epoch of the cell (only complete runs enter the cell statistics).
    pub complete: bool,
    /// Mean eval return over its last `final_window` epochs.
    pub final_return: f64,
    /// Epochs averaged: 100, or all of them if fewer.
    pub final_window: u32,
    /// Largest 50-epoch trailing rolling mean (full windows; all epochs if fewer than 50).
    pub best_roll: f64,
    /// Mean of its first 50 epochs (or all, if fewer): where it started.
    pub first_roll: f64,
    /// Window of `best_roll` and `first_roll`: 50, or all epochs if fewer.
    pub roll_window: u32,
    /// The same three numbers on windows scaled to the run, for judging collapse in runs
    /// too short for the 100/50-epoch windows (see [`CollapseWindows`]).
    pub collapse: CollapseWindows,
}

/// Final, best rolling and first means on windows of half and a quarter of the run, capped
/// at 100 and 50 epochs: for runs of 200 epochs or more these are the standard numbers; a
/// 100-epoch run (the `quick` profile) is judged on its last 50 epochs against 25-epoch
/// windows instead of on overlapping 100- and 50-epoch ones.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CollapseWindows {
    /// Epochs in the final window (half the run, at most 100).
    pub final_window: u32,
    /// Epochs in the rolling and first windows (a quarter of the run, at most 50).
    pub roll_window: u32,
    /// Mean of the last `final_window` epochs.
    pub final_return: f64,
    /// Largest `roll_window`-epoch trailing mean.
    pub best_roll: f64,
    /// Mean of the first `roll_window` epochs.
    pub first_roll: f64,
}

impl CollapseWindows {
    /// The windows of an eval-return series (epochs in order).
    pub fn of(returns: &[f64]) -> CollapseWindows {
        let n = returns.len();
        if n == 0 {
            return CollapseWindows {
                final_window: 0,
                roll_window: 0,
                final_return: f64::NAN,
                best_roll: f64::NAN,
                first_roll: f64::NAN,
            };
        }
        let fw = (n / 2).clamp(1, FINAL_WINDOW);
        let rw = (n / 4).clamp(1, ROLL_WINDOW);
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        // Windows holding a NaN are skipped; with none left the best is -inf.
        let best = super::band::max_rolling_mean(returns, rw);
        let best = if best.is_nan() {
            f64::NEG_INFINITY
        } else {
            best
        };
        CollapseWindows {
            final_window: fw as u32,
            roll_window: rw as u32,
            final_return: mean(&returns[n - fw..]),
            best_roll: best,
            first_roll: mean(&returns[..rw]),
        }
    }
}

/// A cell's final performance over its complete seeds.
#[derive(Clone, Debug, Serialize)]
pub struct CellSummary {
    /// Ours or original.
    pub source: Source,
    /// The cell.
    pub cell: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// Complete seeds (the sample size of every number here).
    pub n: usize,
    /// Seeds left out for being incomplete (partial, missing, failed, diverged).
    pub n_left_out: usize,
    /// The seed indices used.
    pub seeds: Vec<u32>,
    /// Smallest per-seed final window (100 unless runs are shorter).
    pub final_window: u32,
    /// Mean of the per-seed final returns.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 25th percentile (linear).
    pub p25: f64,
    /// 75th percentile (linear).
    pub p75: f64,
    /// p75 - p25.
    pub iqr: f64,
    /// Interquartile mean with its 95% percentile-bootstrap interval over seeds.
    pub iqm: Interval,
    /// Mean over seeds of the per-seed max 50-epoch rolling mean.
    pub best_roll_mean: f64,
    /// Median of the same.
    pub best_roll_median: f64,
    /// Largest of the same (the best any seed reached).
    pub best_roll_max: f64,
    /// Per-seed final returns, in seed order.
    pub values: Vec<f64>,
}

/// One two-sample comparison of per-seed final returns: `x` against `y`.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    /// What `x` is: source and cell.
    pub x_source: Source,
    /// `x`'s cell.
    pub x_cell: String,
    /// `x`'s architecture.
    pub x_arch: Arch,
    /// What `y` is.
    pub y_source: Source,
    /// `y`'s cell.
    pub y_cell: String,
    /// `y`'s architecture.
    pub y_arch: Arch,
    /// The robot.
    pub env: Robot,
    /// Seeds of `x`.
    pub n_x: usize,
    /// Seeds of `y`.
    pub n_y: usize,
    /// mean(x) - mean(y) with Welch's t-test (two-sided).
    pub welch: TwoSample,
    /// The same difference with a two-sided permutation test (exact when feasible).
    pub permutation: TwoSample,
    /// P(a seed of x ends above a seed of y), with its 95% bootstrap interval.
    pub probability_of_improvement: Interval,
}

/// Per-seed numbers of every run in the dataset that has at least one epoch.
pub fn seed_finals(data: &Dataset) -> PolarsResult<Vec<SeedFinal>> {
    let mut out = Vec::new();
    for ((src, name), series) in data.eval_series()? {
        let Some(info) = data
            .runs
            .iter()
            .find(|r| r.key.source == src && r.key.run == name)
        else {
            continue;
        };
        let returns: Vec<f64> = series.iter().map(|(_, _, v)| *v).collect();
        let n = returns.len();
        let (final_window, roll_window) = (n.min(FINAL_WINDOW), n.min(ROLL_WINDOW));
        out.push(SeedFinal {
            key: info.key.clone(),
            epochs: n as u32,
            complete: info.complete() && info.status == super::load::RunStatusKind::Done,
            final_return: stats::mean(&returns[n - final_window..]),
            final_window: final_window as u32,
            best_roll: if n < ROLL_WINDOW {
                stats::mean(&returns)
            } else {
                band::max_rolling_mean(&returns, ROLL_WINDOW)
            },
            first_roll: stats::mean(&returns[..roll_window]),
            roll_window: roll_window as u32,
            collapse: CollapseWindows::of(&returns),
        });
    }
    // Data order: source, then the dataset's cell order, then seed.
    let cell_pos = |c: &str| data.cells.iter().position(|x| x.cell == c);
    out.sort_by(|a, b| {
        (a.key.source, cell_pos(&a.key.cell), a.key.seed, &a.key.run).cmp(&(
            b.key.source,
            cell_pos(&b.key.cell),
            b.key.seed,
            &b.key.run,
        ))
    });
    Ok(out)
}

/// The summary of one source's cell over its complete seeds.
pub fn summarize(
    data: &Dataset,
    finals: &[SeedFinal],
    source: Source,
    cell: &str,
) -> Option<CellSummary> {
    let c = data.cell(cell)?;
    let runs: Vec<&super::load::RunInfo> = data.runs_of(source, cell).collect();
    if source == Source::Original && runs.is_empty() {
        return None;
    }
    let seeds: Vec<&SeedFinal> = finals
        .iter()
        .filter(|s| {
            s.key.source == source && s.key.cell == cell && s.complete && s.final_return.is_finite()
        })
        .collect();
    let values: Vec<f64> = seeds.iter().map(|s| s.final_return).collect();
    let best: Vec<f64> = seeds.iter().map(|s| s.best_roll).collect();
    let (p25, p75) = (band::quantile(&values, 0.25), band::quantile(&values, 0.75));
    let nan_iv = Interval {
        point: f64::NAN,
        lo: f64::NAN,
        hi: f64::NAN,
    };
    Some(CellSummary {
        source,
        cell: cell.to_string(),
        env: c.env,
        arch: c.arch,
        n: values.len(),
        n_left_out: runs.len().saturating_sub(values.len()),
        seeds: seeds.iter().map(|s| s.key.seed).collect(),
        final_window: seeds.iter().map(|s| s.final_window).min().unwrap_or(0),
        mean: stats::mean(&values),
        median: band::quantile(&values, 0.5),
        p25,
        p75,
        iqr: p75 - p25,
        iqm: if values.is_empty() {
            nan_iv
        } else {
            stats::iqm_ci(&values)
        },
        best_roll_mean: stats::mean(&best),
        best_roll_median: band::quantile(&best, 0.5),
        best_roll_max: best.iter().copied().fold(f64::NAN, f64::max),
        values,
    })
}

/// `x` against `y` (None when either has no seeds).
pub fn compare(x: &CellSummary, y: &CellSummary) -> Option<Comparison> {
    if x.values.is_empty() || y.values.is_empty() {
        return None;
    }
    Some(Comparison {
        x_source: x.source,
        x_cell: x.cell.clone(),
        x_arch: x.arch,
        y_source: y.source,
        y_cell: y.cell.clone(),
        y_arch: y.arch,
        env: x.env,
        n_x: x.n,
        n_y: y.n,
        welch: stats::welch(&x.values, &y.values),
        permutation: stats::permutation_test(&x.values, &y.values),
        probability_of_improvement: stats::probability_of_improvement_ci(&x.values, &y.values),
    })
}

/// The baseline cell an architecture's cell is compared with: same robot and every setting
/// equal but the architecture.
pub fn baseline_of<'a>(data: &'a Dataset, cell: &str) -> Option<&'a super::load::ReportCell> {
    let c = data.cell(cell)?;
    if c.arch == Arch::BASELINE {
        return None;
    }
    let mut want = c.spec.clone();
    want.arch = Arch::BASELINE;
    data.cells.iter().find(|b| b.spec == want)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collapse_windows_scale_with_short_runs_and_match_the_tables_on_long_ones() {
        // 100 epochs: last 50 against 25-epoch windows
        let r: Vec<f64> = (0..100).map(f64::from).collect();
        let c = CollapseWindows::of(&r);
        assert_eq!((c.final_window, c.roll_window), (50, 25));
        assert_eq!(c.final_return, 74.5); // mean of 50..=99
        assert_eq!(c.first_roll, 12.0); // mean of 0..=24
        assert_eq!(c.best_roll, 87.0); // mean of 75..=99
        // 300 epochs: the 100- and 50-epoch windows of the tables
        let r: Vec<f64> = (0..300).map(|e| f64::from(e % 7)).collect();
        let c = CollapseWindows::of(&r);
        assert_eq!((c.final_window, c.roll_window), (100, 50));
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        assert_eq!(c.final_return, mean(&r[200..]));
        assert_eq!(c.first_roll, mean(&r[..50]));
        assert!(CollapseWindows::of(&[]).final_return.is_nan());
    }
}
