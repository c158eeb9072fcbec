//! What a report reads from the store: the cells, each run's state and the runs frame (one
//! row per run and epoch), with the frame's accessors the claims and figures use.

use std::collections::BTreeMap;

use polars::prelude::*;
use serde::Serialize;

use crate::arch::Arch;
use crate::env::Robot;
use crate::spec::{CellHash, CellSpec};
use crate::store::{ExternalSource, Manifest};

/// Each run's `(epoch, step, eval return)` by epoch, keyed by (source, run name).
pub type EvalSeries = BTreeMap<(Source, String), Vec<(u32, f64, f64)>>;

/// Where a run comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Trained by this project (the store's runs).
    Ours,
    /// The original authors' runs (the store's external source `original`, or the shipped
    /// `reference/original-runs.parquet`).
    Original,
}

impl Source {
    /// `ours` / `original`, as in the frame's `source` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Source::Ours => "ours",
            Source::Original => "original",
        }
    }

    /// For legends: "ours" / "original".
    pub fn label(self) -> &'static str {
        self.as_str()
    }
}

/// A cell of the report: one resolved cell of the experiment files (deduplicated by hash).
#[derive(Clone, Debug, Serialize)]
pub struct ReportCell {
    /// The 12-character hash prefix (the store's directory name).
    pub cell: String,
    /// The full hash.
    pub hash: CellHash,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// The robot's non-default physics options ([`crate::env::Physics::tag`]); empty for
    /// MuJoCo 3.17 as it is.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub physics: String,
    /// Epochs of the cell.
    pub epochs: u32,
    /// Env steps of its budget.
    pub total_steps: u64,
    /// Gradient steps per 50 env steps (DDPG's cycle; SAC's one per step makes 50).
    pub train_steps: usize,
    /// The algorithm (`ddpg`, `sac`); left out of report.json for DDPG, whose reports
    /// predate the choice.
    #[serde(skip_serializing_if = "is_ddpg")]
    pub algorithm: &'static str,
    /// Seed indices the experiments ask for.
    pub seeds: Vec<u32>,
    /// The experiments it belongs to (names).
    pub experiments: Vec<String>,
    /// How its original pool is chosen (empty without `--compare original`).
    pub original_pool: String,
    /// What tells it apart from the report's other cells of its robot and architecture
    /// (`SAC`, `physics mujoco150`); empty when there is none.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub variant: String,
    /// Its place among those cells (0 for the first, or the only one): its line style.
    #[serde(skip)]
    pub variant_rank: usize,
    /// The resolved cell.
    #[serde(skip)]
    pub spec: CellSpec,
}

impl ReportCell {
    /// The architecture's paper name, with the variant when there is one
    /// (`Baseline (SAC)`).
    pub fn display_name(&self) -> String {
        if self.variant.is_empty() {
            self.arch.paper_name().to_string()
        } else {
            format!("{} ({})", self.arch.paper_name(), self.variant)
        }
    }
}

/// Where a run stands, for the audit.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatusKind {
    /// All epochs there.
    Done,
    /// Fewer epochs than planned (stopped, interrupted, or still running).
    Partial,
    /// A live process is training it.
    Running,
    /// The trainer stopped it: a loss, parameter or observation became non-finite.
    Diverged,
    /// Another error stopped it.
    Failed,
    /// Not in the store.
    Missing,
    /// Its manifest or records cannot be read.
    Unreadable,
}

/// Which seed a row is about: the leading fields of every per-seed table (runs, audit, final
/// performance), flattened into each table's rows in report.json.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct SeedKey {
    /// Ours or original.
    pub source: Source,
    /// The cell (our 12-character hash prefix; the original runs are grouped under the cell
    /// they are compared with).
    pub cell: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// Seed index.
    pub seed: u32,
    /// Its name: `<cell>/seed-<i>` for ours, the run directory for the original.
    pub run: String,
}

/// One run (seed) of a cell, ours or original.
#[derive(Clone, Debug, Serialize)]
pub struct RunInfo {
    /// Which run.
    #[serde(flatten)]
    pub key: SeedKey,
    /// Epochs it should have (the cell's; for the original: the cut).
    pub epochs_planned: u32,
    /// Epochs it has (within the cut).
    pub epochs_done: u32,
    /// Where it stands.
    pub status: RunStatusKind,
    /// Why, in words (a failure reason, a missing directory, an early stop).
    pub detail: String,
    /// Its manifest (ours), for provenance.
    #[serde(skip)]
    pub manifest: Option<Manifest>,
}

impl RunInfo {
    /// Has every planned epoch.
    pub fn complete(&self) -> bool {
        self.epochs_done >= self.epochs_planned && self.epochs_planned > 0
    }
}

/// Everything the report is computed from.
#[derive(Debug)]
pub struct Dataset {
    /// The cells, in experiment order (robots, then architectures).
    pub cells: Vec<ReportCell>,
    /// Every run, ours first, by cell and seed.
    pub runs: Vec<RunInfo>,
    /// One row per (run, epoch): `source, cell, env, arch, seed, run, epoch, step,
    /// eval_return, eval_length, rollout_return, actor_loss, critic_loss, q_mean`, each algorithm's
    /// diagnostics (`param_noise_sigma, param_noise_distance, ent_coef, action_std,
    /// actor_updates`), `wall_s,
    /// partial`. Diagnostics the original did not log, or (added later) another algorithm has
    /// not or an older record did not keep, are null.
    pub frame: DataFrame,
    /// The original runs' provenance, when compared with and found (imported or shipped).
    pub original: Option<ExternalSource>,
    /// Whether the original runs were asked for.
    pub compare_original: bool,
    /// Problems worked around (unreadable runs), for the page.
    pub warnings: Vec<String>,
}

impl Dataset {
    /// The algorithms the cells were trained with (`ddpg`, `ppo`, `sac`), each once, sorted:
    /// what the page's header, the protocol and the open question depend on.
    pub fn algorithms(&self) -> std::collections::BTreeSet<&'static str> {
        self.cells.iter().map(|c| c.algorithm).collect()
    }

    /// The cell named `cell`.
    pub fn cell(&self, cell: &str) -> Option<&ReportCell> {
        self.cells.iter().find(|c| c.cell == cell)
    }

    /// The runs of one source and cell.
    pub fn runs_of<'a>(
        &'a self,
        source: Source,
        cell: &'a str,
    ) -> impl Iterator<Item = &'a RunInfo> + 'a {
        self.runs
            .iter()
            .filter(move |r| r.key.source == source && r.key.cell == cell)
    }

    /// Mean evaluation episode length of run `run` of `source` over epochs `first..=last`, if
    /// every epoch there has one (the original runs have none): with the window's mean
    /// return, what a return made of short episodes is per step.
    pub fn mean_eval_length(
        &self,
        source: Source,
        run: &str,
        first: u32,
        last: u32,
    ) -> Option<f64> {
        let src = self.frame.column("source").ok()?.str().ok()?.clone();
        let runs = self.frame.column("run").ok()?.str().ok()?.clone();
        let epoch = self.frame.column("epoch").ok()?.u32().ok()?.clone();
        let length = self.frame.column("eval_length").ok()?.f64().ok()?.clone();
        let (mut sum, mut n) = (0.0, 0u32);
        for i in 0..self.frame.height() {
            let e = epoch.get(i).unwrap_or(0);
            if src.get(i) != Some(source.as_str())
                || runs.get(i) != Some(run)
                || e < first
                || e > last
            {
                continue;
            }
            sum += length.get(i)?;
            n += 1;
        }
        (n > 0).then(|| sum / f64::from(n))
    }

    /// Each run's `(epoch, step, eval return)` by epoch (ascending), keyed by (source, run).
    pub fn eval_series(&self) -> PolarsResult<EvalSeries> {
        let src = self.frame.column("source")?.str()?.clone();
        let run = self.frame.column("run")?.str()?.clone();
        let epoch = self.frame.column("epoch")?.u32()?.clone();
        let step = self.frame.column("step")?.u64()?.clone();
        let ret = self.frame.column("eval_return")?.f64()?.clone();
        let mut out: EvalSeries = BTreeMap::new();
        for i in 0..self.frame.height() {
            let s = match src.get(i) {
                Some("original") => Source::Original,
                _ => Source::Ours,
            };
            out.entry((s, run.get(i).unwrap_or_default().to_string()))
                .or_default()
                .push((
                    epoch.get(i).unwrap_or(0),
                    step.get(i).unwrap_or(0) as f64,
                    ret.get(i).unwrap_or(f64::NAN),
                ));
        }
        for v in out.values_mut() {
            v.sort_by_key(|(e, _, _)| *e);
        }
        Ok(out)
    }
}

/// Whether a serialised algorithm name is DDPG's (left out of JSON: DDPG documents predate the
/// choice).
pub(crate) fn is_ddpg(name: &&str) -> bool {
    *name == "ddpg"
}
