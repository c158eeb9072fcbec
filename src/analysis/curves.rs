//! Learning curves as the paper drew them (the authors' `results/plotter-report.ipynb`): per
//! source, cell and step, the mean and the 25th and 75th percentiles (linear interpolation)
//! of the eval return across seeds; then each of the three series smoothed by a trailing
//! rolling mean over 50 evaluations with at least one value (`rolling(50, min_periods=1)`).
//! A run that stops early leaves the later steps' statistics to the seeds that go on, as in
//! the notebook; `n` says how many seeds each step rests on.

use polars::prelude::*;
use serde::Serialize;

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

fn smooth(c: &str) -> Expr {
    col(c)
        .rolling_mean(RollingOptionsFixedWindow {
            window_size: SMOOTHING_WINDOW,
            min_periods: 1,
            ..Default::default()
        })
        .alias(format!("{c}_smooth"))
}

fn f64s(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    let c = df.column(name)?.cast(&DataType::Float64)?;
    Ok(c.f64()?.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// The curves of every (source, cell) in `frame` (the [`Dataset`](super::load::Dataset)
/// frame), in (source, cell) order.
pub fn curves(frame: &DataFrame) -> PolarsResult<Vec<Curve>> {
    if frame.height() == 0 {
        return Ok(Vec::new());
    }
    let keys = [col("source"), col("cell"), col("env"), col("arch")];
    let stats = frame
        .clone()
        .lazy()
        // A non-finite eval return (a diverged epoch) is left out, as pandas skips NaN.
        .filter(col("eval_return").is_finite())
        .group_by([
            col("source"),
            col("cell"),
            col("env"),
            col("arch"),
            col("step"),
        ])
        .agg([
            col("eval_return").mean().alias("mean"),
            col("eval_return")
                .quantile(lit(0.25), QuantileMethod::Linear)
                .alias("p25"),
            col("eval_return")
                .quantile(lit(0.75), QuantileMethod::Linear)
                .alias("p75"),
            col("eval_return").len().alias("n"),
        ])
        .sort(
            ["source", "cell", "step"],
            SortMultipleOptions::default().with_maintain_order(true),
        )
        .with_columns([
            smooth("mean").over(keys.clone())?,
            smooth("p25").over(keys.clone())?,
            smooth("p75").over(keys)?,
        ])
        .collect()?;
    let strs = |c: &str| -> PolarsResult<Vec<String>> {
        Ok(stats
            .column(c)?
            .str()?
            .iter()
            .map(|v| v.unwrap_or_default().to_string())
            .collect())
    };
    let (source, cell, env, arch) = (strs("source")?, strs("cell")?, strs("env")?, strs("arch")?);
    let step = f64s(&stats, "step")?;
    let n: Vec<u32> = stats
        .column("n")?
        .cast(&DataType::UInt32)?
        .u32()?
        .iter()
        .map(|v| v.unwrap_or(0))
        .collect();
    let cols: Vec<Vec<f64>> = [
        "mean",
        "p25",
        "p75",
        "mean_smooth",
        "p25_smooth",
        "p75_smooth",
    ]
    .iter()
    .map(|c| f64s(&stats, c))
    .collect::<PolarsResult<_>>()?;
    let mut out: Vec<Curve> = Vec::new();
    let mut start = 0;
    for i in 1..=stats.height() {
        if i < stats.height() && source[i] == source[start] && cell[i] == cell[start] {
            continue;
        }
        let env_id = Robot::from_id(&env[start])
            .ok_or_else(|| polars_err!(ComputeError: "unknown env `{}` in frame", env[start]))?;
        let arch_id = Arch::from_id(&arch[start])
            .ok_or_else(|| polars_err!(ComputeError: "unknown arch `{}` in frame", arch[start]))?;
        let r = start..i;
        out.push(Curve {
            source: if source[start] == "original" {
                Source::Original
            } else {
                Source::Ours
            },
            cell: cell[start].clone(),
            env: env_id,
            arch: arch_id,
            step: step[r.clone()].to_vec(),
            n: n[r.clone()].to_vec(),
            mean: cols[0][r.clone()].to_vec(),
            p25: cols[1][r.clone()].to_vec(),
            p75: cols[2][r.clone()].to_vec(),
            mean_smooth: cols[3][r.clone()].to_vec(),
            p25_smooth: cols[4][r.clone()].to_vec(),
            p75_smooth: cols[5][r].to_vec(),
        });
        start = i;
    }
    Ok(out)
}
