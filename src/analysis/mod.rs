//! Store contents -> frames and numbers: learning curves as the paper drew them, per-seed
//! final performance, statistics and the per-seed audit. Nothing here re-runs anything.
//!
//! [`load`] builds one polars frame of every run (ours and, on request, the original runs each
//! cell is compared with: [`original`]); [`curves`], [`final_perf`] and [`audit`] compute
//! from it, with the curve statistics (across-seed bands, rolling means) from polars
//! ([`band`]) and the tests' statistics from [`stats`]; [`verdict`] says per cell whether ours reproduce the original and [`claims`]
//! tests the paper's claims on both; [`analyse`] does all of it; [`import`] reads the
//! original logs for the store.
pub mod audit;
pub mod band;
pub mod claims;
pub mod curves;
pub mod final_perf;
pub mod import;
pub mod load;
pub mod original;
pub mod stats;
pub mod trace;
mod variant;
pub mod verdict;

pub use audit::{SeedAudit, Verdict};
pub use claims::{ClaimResult, ClaimSide, ClaimStatus};
pub use curves::Curve;
pub use final_perf::{CellSummary, Comparison, SeedFinal};
pub use load::{Dataset, ReportCell, RunInfo, RunStatusKind, SeedKey, Source};
pub use trace::CellTrace;
pub use verdict::{Agreement, CellVerdict};

use polars::error::PolarsError;

/// Every number of a report.
#[derive(Debug)]
pub struct Analysis {
    /// What it is computed from.
    pub data: Dataset,
    /// Curves per (source, cell).
    pub curves: Vec<Curve>,
    /// Per-seed final performance.
    pub finals: Vec<SeedFinal>,
    /// Per (source, cell) summaries; the original's only for cells it has runs for.
    pub summaries: Vec<CellSummary>,
    /// Each architecture against the baseline of the same robot, per source.
    pub vs_baseline: Vec<Comparison>,
    /// Ours against the original, per cell.
    pub vs_original: Vec<Comparison>,
    /// Every seed classified.
    pub audit: Vec<SeedAudit>,
    /// Per cell: do ours reproduce the original? (Empty without the original runs.)
    pub verdicts: Vec<CellVerdict>,
    /// The paper's claims on the original runs and on ours.
    pub claims: Vec<ClaimResult>,
    /// Under PPO and SAC: does weight sharing help on each robot? (The paper's open question.)
    pub questions: Vec<ClaimResult>,
    /// Per cell: where, in the run, ours and the original part (empty without the original).
    pub traces: Vec<CellTrace>,
}

impl Analysis {
    /// The summary of `source`'s `cell`.
    pub fn summary(&self, source: Source, cell: &str) -> Option<&CellSummary> {
        self.summaries
            .iter()
            .find(|s| s.source == source && s.cell == cell)
    }

    /// The curve of `source`'s `cell`.
    pub fn curve(&self, source: Source, cell: &str) -> Option<&Curve> {
        self.curves
            .iter()
            .find(|c| c.source == source && c.cell == cell)
    }

    /// The audit verdict of a run.
    pub fn verdict(&self, source: Source, run: &str) -> Option<&SeedAudit> {
        self.audit
            .iter()
            .find(|a| a.key.source == source && a.key.run == run)
    }
}

/// Computes every number of a report from `data`.
pub fn analyse(data: Dataset) -> Result<Analysis, PolarsError> {
    let curves = curves::curves(&data.frame)?;
    let finals = final_perf::seed_finals(&data)?;
    let mut sources = vec![Source::Ours];
    if data.compare_original {
        sources.push(Source::Original);
    }
    let mut summaries = Vec::new();
    for &s in &sources {
        for c in &data.cells {
            if let Some(sum) = final_perf::summarize(&data, &finals, s, &c.cell) {
                summaries.push(sum);
            }
        }
    }
    let find = |s: Source, cell: &str| summaries.iter().find(|x| x.source == s && x.cell == cell);
    let mut vs_baseline = Vec::new();
    for &s in &sources {
        for c in &data.cells {
            let Some(b) = final_perf::baseline_of(&data, &c.cell) else {
                continue;
            };
            if let (Some(x), Some(y)) = (find(s, &c.cell), find(s, &b.cell))
                && let Some(cmp) = final_perf::compare(x, y)
            {
                vs_baseline.push(cmp);
            }
        }
    }
    let mut vs_original = Vec::new();
    for c in &data.cells {
        if let (Some(x), Some(y)) = (find(Source::Ours, &c.cell), find(Source::Original, &c.cell))
            && let Some(cmp) = final_perf::compare(x, y)
        {
            vs_original.push(cmp);
        }
    }
    let audit = audit::audit(&data, &finals);
    let evals = data.eval_series()?;
    let window_stats = verdict::window_statistics(&data, &evals);
    let verdicts = verdict::verdicts(&data, &window_stats);
    let claims = claims::claims(&data, &window_stats, &evals);
    let questions = claims::questions(&data, &window_stats, &evals);
    let traces = trace::traces(&data)?;
    Ok(Analysis {
        data,
        curves,
        finals,
        summaries,
        vs_baseline,
        vs_original,
        audit,
        verdicts,
        claims,
        questions,
        traces,
    })
}
