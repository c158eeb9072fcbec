//! Where a cell's difference from the original runs appears: for each phase of the run (the
//! first tenth, up to a quarter, a half, three quarters, the end), our seeds against the
//! original's on the three quantities the original logged every epoch: the eval return, the
//! rollout (training, with parameter noise) return and the adaptive parameter-noise sigma.
//! The rollout return is, as the original logged it (`ddpg-spec.md` §11), the running mean of
//! every training episode since the start, so it lags and damps what happens in a phase; the
//! original logged no episode counts, so it cannot be turned back into per-phase returns.
//!
//! A difference already there in the first phase comes before learning matters (the env, the
//! initialisation, the noise); one that opens later comes with learning. A sigma trajectory that
//! parts means the perturbed policy moves differently in action space (`ddpg-spec.md`'s
//! adaptation rule reads it every 50 steps).

use polars::prelude::*;
use serde::Serialize;

use super::load::{Dataset, Source};
use super::stats::{Interval, difference_of_means_ci, mean};
use crate::arch::Arch;
use crate::env::Robot;

/// The phases' ends, as fractions of the cell's epochs.
const PHASE_ENDS: [f64; 5] = [0.1, 0.25, 0.5, 0.75, 1.0];

/// Confidence of the differences' bootstrap intervals (the verdict's).
const CONFIDENCE: f64 = 0.90;

/// The quantities traced: frame column and label.
pub const QUANTITIES: [(&str, &str); 3] = [
    ("eval_return", "eval return"),
    ("rollout_return", "rollout return"),
    ("param_noise_sigma", "parameter-noise sigma"),
];

/// One quantity in one phase of one cell: ours against the original.
#[derive(Clone, Debug, Serialize)]
pub struct PhaseStat {
    /// The frame column (`eval_return`, `rollout_return`, `param_noise_sigma`).
    pub quantity: &'static str,
    /// Our seeds with epochs in the phase.
    pub n_ours: usize,
    /// The original's.
    pub n_original: usize,
    /// Mean over our seeds of each seed's mean over the phase.
    pub mean_ours: f64,
    /// The same for the original.
    pub mean_original: f64,
    /// Ours minus original, with a 90% percentile-bootstrap interval over seeds.
    pub difference: Interval,
}

/// One phase of a cell.
#[derive(Clone, Debug, Serialize)]
pub struct Phase {
    /// First epoch of the phase (1-based).
    pub first_epoch: u32,
    /// Last epoch, inclusive.
    pub last_epoch: u32,
    /// One entry per [`QUANTITIES`] item, in that order.
    pub stats: Vec<PhaseStat>,
}

impl Phase {
    /// `epochs 1-10`.
    pub fn label(&self) -> String {
        format!("epochs {}-{}", self.first_epoch, self.last_epoch)
    }
}

/// A cell's trace: its phases, ours against the original.
#[derive(Clone, Debug, Serialize)]
pub struct CellTrace {
    /// The cell (12-character hash prefix).
    pub cell: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// The phases in order.
    pub phases: Vec<Phase>,
}

/// The phases of a run of `epochs` epochs: `(first, last)`, 1-based, non-empty, in order.
pub fn phases_of(epochs: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    let mut first = 1;
    for f in PHASE_ENDS {
        let last = ((f64::from(epochs) * f).round() as u32).min(epochs);
        if last >= first {
            out.push((first, last));
            first = last + 1;
        }
    }
    out
}

/// One complete run of a cell: its epochs and the traced quantities, read from the frame once.
struct RunRows {
    source: Source,
    /// One column per [`QUANTITIES`] item, by epoch.
    values: Vec<Vec<Option<f64>>>,
    epoch: Vec<u32>,
}

/// The complete runs of `cell` in `frame`, by source and then run name.
fn complete_runs(frame: &DataFrame, cell: &str) -> PolarsResult<Vec<RunRows>> {
    let cells = frame.column("cell")?.str()?;
    let partial = frame.column("partial")?.bool()?;
    let mask: BooleanChunked = cells
        .iter()
        .zip(partial.iter())
        .map(|(c, p)| Some(c == Some(cell) && p == Some(false)))
        .collect();
    let rows = frame.filter(&mask)?.sort(
        ["source", "run", "epoch"],
        SortMultipleOptions::default().with_maintain_order(true),
    )?;
    let mut out = Vec::new();
    for part in rows.partition_by_stable(["source", "run"], true)? {
        let source = match part.column("source")?.str()?.get(0) {
            Some("original") => Source::Original,
            _ => Source::Ours,
        };
        let epoch = part.column("epoch")?.u32()?.into_no_null_iter().collect();
        let values = QUANTITIES
            .iter()
            .map(|(q, _)| {
                let c = part.column(q)?.cast(&DataType::Float64)?;
                Ok(c.f64()?.iter().collect())
            })
            .collect::<PolarsResult<_>>()?;
        out.push(RunRows {
            source,
            values,
            epoch,
        });
    }
    Ok(out)
}

/// Each seed's mean of quantity `q` (a [`QUANTITIES`] index) over its finite values in epochs
/// `first..=last`, for one source, in run-name order; a seed with none there is left out.
fn seed_means(runs: &[RunRows], source: Source, q: usize, (first, last): (u32, u32)) -> Vec<f64> {
    runs.iter()
        .filter(|r| r.source == source)
        .filter_map(|r| {
            let x: Vec<f64> = r
                .epoch
                .iter()
                .zip(&r.values[q])
                .filter(|(e, _)| (first..=last).contains(*e))
                .filter_map(|(_, v)| v.filter(|v| v.is_finite()))
                .collect();
            (!x.is_empty()).then(|| mean(&x))
        })
        .collect()
}

/// The trace of every cell that has complete runs on both sides (empty without the original).
pub fn traces(data: &Dataset) -> PolarsResult<Vec<CellTrace>> {
    let mut out = Vec::new();
    if !data.compare_original || data.frame.height() == 0 {
        return Ok(out);
    }
    for c in &data.cells {
        let runs = complete_runs(&data.frame, &c.cell)?;
        let mut phases = Vec::new();
        for (first, last) in phases_of(c.epochs) {
            let mut stats = Vec::new();
            for (i, (q, _)) in QUANTITIES.iter().enumerate() {
                let x = seed_means(&runs, Source::Ours, i, (first, last));
                let y = seed_means(&runs, Source::Original, i, (first, last));
                stats.push(PhaseStat {
                    quantity: q,
                    n_ours: x.len(),
                    n_original: y.len(),
                    mean_ours: mean(&x),
                    mean_original: mean(&y),
                    difference: difference_of_means_ci(&x, &y, CONFIDENCE),
                });
            }
            phases.push(Phase {
                first_epoch: first,
                last_epoch: last,
                stats,
            });
        }
        let both = phases
            .iter()
            .any(|p| p.stats.iter().any(|s| s.n_ours > 0 && s.n_original > 0));
        if both {
            out.push(CellTrace {
                cell: c.cell.clone(),
                env: c.env,
                arch: c.arch,
                phases,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_cover_every_epoch_once() {
        assert_eq!(
            phases_of(100),
            vec![(1, 10), (11, 25), (26, 50), (51, 75), (76, 100)]
        );
        assert_eq!(phases_of(2), vec![(1, 1), (2, 2)]);
        assert_eq!(phases_of(1), vec![(1, 1)]);
        for e in 1..300 {
            let p = phases_of(e);
            assert_eq!(p[0].0, 1);
            assert_eq!(p.last().unwrap().1, e);
            assert!(p.windows(2).all(|w| w[1].0 == w[0].1 + 1), "{e}: {p:?}");
        }
    }
}
