//! Learning curves as the paper drew them (the authors' `results/plotter-report.ipynb`): per
//! source, cell and step, the mean and the 25th and 75th percentiles (linear interpolation)
//! of the eval return across seeds; then each of the three series smoothed by a trailing
//! rolling mean over 50 evaluations with at least one value (`rolling(50, min_periods=1)`).
//! The statistics are polars' ([`band`]). A run that stops early leaves the later steps'
//! statistics to the seeds that go on, as in the notebook; `n` says how many seeds each step
//! rests on.

use polars::prelude::*;
use serde::Serialize;

use super::band;
use super::load::Source;
use crate::arch::Arch;
use crate::env::Robot;

/// The smoothing window (evaluations = epochs).
pub const SMOOTHING_WINDOW: usize = 50;

/// One curve: a cell's across-seed statistics by step.
#[derive(Clone, Debug, Serialize)]
pub struct Curve {
    /// Ours or original.
    pub source: Source,
    /// The cell.
    pub cell: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// Env steps.
    pub step: Vec<f64>,
    /// Seeds at each step.
    pub n: Vec<u32>,
    /// Across-seed mean (unsmoothed: Figure 4).
    pub mean: Vec<f64>,
    /// Across-seed 25th percentile (unsmoothed).
    pub p25: Vec<f64>,
    /// Across-seed 75th percentile (unsmoothed).
    pub p75: Vec<f64>,
    /// `mean`, smoothed.
    pub mean_smooth: Vec<f64>,
    /// `p25`, smoothed.
    pub p25_smooth: Vec<f64>,
    /// `p75`, smoothed.
    pub p75_smooth: Vec<f64>,
}

/// The curves of every (source, cell) in `frame` (the [`Dataset`](super::load::Dataset)
/// frame), in (source, cell) order.
pub fn curves(frame: &DataFrame) -> PolarsResult<Vec<Curve>> {
    if frame.height() == 0 {
        return Ok(Vec::new());
    }
    // A non-finite eval return (a diverged epoch) is left out, as pandas skips NaN.
    let finite: BooleanChunked = frame
        .column("eval_return")?
        .f64()?
        .iter()
        .map(|v| Some(v.is_some_and(f64::is_finite)))
        .collect();
    let rows = frame.filter(&finite)?.sort(
        ["source", "cell", "step"],
        SortMultipleOptions::default().with_maintain_order(true),
    )?;
    rows.partition_by_stable(["source", "cell"], true)?
        .iter()
        .map(curve)
        .collect()
}

/// One (source, cell) part of the frame, sorted by step, as its curve.
fn curve(part: &DataFrame) -> PolarsResult<Curve> {
    let key = |c: &str| -> PolarsResult<String> {
        Ok(part
            .column(c)?
            .str()?
            .get(0)
            .unwrap_or_default()
            .to_string())
    };
    let (source, cell, env, arch) = (key("source")?, key("cell")?, key("env")?, key("arch")?);
    let env = Robot::from_id(&env)
        .ok_or_else(|| polars_err!(ComputeError: "unknown env `{}` in frame", env))?;
    let arch = Arch::from_id(&arch)
        .ok_or_else(|| polars_err!(ComputeError: "unknown arch `{}` in frame", arch))?;
    let steps: Vec<u64> = part.column("step")?.u64()?.into_no_null_iter().collect();
    let returns = part.column("eval_return")?.f64()?;
    let mut c = Curve {
        source: if source == "original" {
            Source::Original
        } else {
            Source::Ours
        },
        cell,
        env,
        arch,
        step: Vec::new(),
        n: Vec::new(),
        mean: Vec::new(),
        p25: Vec::new(),
        p75: Vec::new(),
        mean_smooth: Vec::new(),
        p25_smooth: Vec::new(),
        p75_smooth: Vec::new(),
    };
    // Rows are sorted by step: each step's seeds are one consecutive slice.
    let mut start = 0;
    for same in steps.chunk_by(|a, b| a == b) {
        let (n, mean, p25, p75) = band::step_band(&returns.slice(start as i64, same.len()))?;
        start += same.len();
        c.step.push(same[0] as f64);
        c.n.push(n);
        c.mean.push(mean);
        c.p25.push(p25);
        c.p75.push(p75);
    }
    c.mean_smooth = band::rolling_mean(&c.mean, SMOOTHING_WINDOW);
    c.p25_smooth = band::rolling_mean(&c.p25, SMOOTHING_WINDOW);
    c.p75_smooth = band::rolling_mean(&c.p75, SMOOTHING_WINDOW);
    Ok(c)
}
