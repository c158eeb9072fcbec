//! Store contents -> one frame: every run of the experiments' cells (ours), and, on request,
//! the original runs each cell is compared with, one row per (run, epoch).

use std::collections::BTreeMap;

use polars::prelude::*;
use serde::Serialize;

use super::{import, original};
use crate::arch::Arch;
use crate::env::Robot;
use crate::run::{Diagnostic, Since};
use crate::spec::{Algorithm, CellHash, CellSpec, Experiment};
use crate::store::{ExternalRun, ExternalSource, Manifest, RunState, Store, StoreError};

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

/// Why the data could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The shipped original runs cannot be read.
    #[error("the original runs: {0}")]
    Reference(#[from] import::ImportError),
    /// Polars failed building the frame.
    #[error("building the runs frame: {0}")]
    Frame(#[from] PolarsError),
}

#[derive(Default)]
struct FrameBuilder {
    source: Vec<&'static str>,
    cell: Vec<String>,
    env: Vec<&'static str>,
    arch: Vec<&'static str>,
    seed: Vec<u32>,
    run: Vec<String>,
    epoch: Vec<u32>,
    step: Vec<u64>,
    eval_return: Vec<f64>,
    /// Mean evaluation episode length; null for the original runs, which did not log it.
    eval_length: Vec<Option<f64>>,
    rollout_return: Vec<f64>,
    actor_loss: Vec<Option<f64>>,
    critic_loss: Vec<Option<f64>>,
    q_mean: Vec<Option<f64>>,
    /// Each algorithm's diagnostic columns ([`Algorithm::diagnostics`]), in order.
    diagnostics: Vec<(&'static Diagnostic, Vec<Option<f64>>)>,
    wall_s: Vec<f64>,
    partial: Vec<bool>,
}

impl FrameBuilder {
    fn new() -> Self {
        FrameBuilder {
            diagnostics: Algorithm::diagnostics().map(|d| (d, Vec::new())).collect(),
            ..FrameBuilder::default()
        }
    }

    fn key(&mut self, info: &RunInfo) {
        self.source.push(info.key.source.as_str());
        self.cell.push(info.key.cell.clone());
        self.env.push(info.key.env.id());
        self.arch.push(info.key.arch.id());
        self.seed.push(info.key.seed);
        self.run.push(info.key.run.clone());
        self.partial.push(!info.complete());
    }

    fn finish(self) -> PolarsResult<DataFrame> {
        let n = self.epoch.len();
        let diagnostics = self
            .diagnostics
            .into_iter()
            .map(|(d, values)| Column::new(d.name.into(), values));
        DataFrame::new(
            n,
            [
                Column::new("source".into(), self.source),
                Column::new("cell".into(), self.cell),
                Column::new("env".into(), self.env),
                Column::new("arch".into(), self.arch),
                Column::new("seed".into(), self.seed),
                Column::new("run".into(), self.run),
                Column::new("epoch".into(), self.epoch),
                Column::new("step".into(), self.step),
                Column::new("eval_return".into(), self.eval_return),
                Column::new("eval_length".into(), self.eval_length),
                Column::new("rollout_return".into(), self.rollout_return),
                Column::new("actor_loss".into(), self.actor_loss),
                Column::new("critic_loss".into(), self.critic_loss),
                Column::new("q_mean".into(), self.q_mean),
            ]
            .into_iter()
            .chain(diagnostics)
            .chain([
                Column::new("wall_s".into(), self.wall_s),
                Column::new("partial".into(), self.partial),
            ])
            .collect(),
        )
    }
}

/// Whether a failure reason is the trainer's divergence stop (`run::TrainError::Diverged`
/// stores its reason: "... not finite").
fn is_divergence(reason: &str) -> bool {
    let r = reason.to_ascii_lowercase();
    r.contains("not finite") || r.contains("diverged") || r.contains("nan")
}

fn cells_of(experiments: &[Experiment], compare: bool) -> Vec<ReportCell> {
    let mut cells: Vec<ReportCell> = Vec::new();
    for e in experiments {
        for c in &e.cells {
            let short = c.hash.short();
            // One report cell per cell and budget: a cell asked for at two budgets (two files
            // at different epochs) is shown twice, the second labelled with its epochs.
            let short = match cells
                .iter()
                .find(|rc| rc.cell == short && rc.epochs != c.epochs)
            {
                Some(_) => format!("{short}@{}", c.epochs),
                None => short,
            };
            if let Some(rc) = cells.iter_mut().find(|rc| rc.cell == short) {
                for s in &c.seeds {
                    if !rc.seeds.contains(s) {
                        rc.seeds.push(*s);
                    }
                }
                rc.seeds.sort_unstable();
                if !rc.experiments.contains(&e.name) {
                    rc.experiments.push(e.name.clone());
                }
                continue;
            }
            cells.push(ReportCell {
                cell: short,
                hash: c.hash,
                env: c.spec.env,
                arch: c.spec.arch,
                physics: c.spec.physics.tag(),
                epochs: c.epochs,
                total_steps: c.total_steps(),
                train_steps: c.spec.algorithm.updates_per_kilostep() / 20,
                algorithm: c.spec.algorithm.name(),
                seeds: c.seeds.clone(),
                experiments: vec![e.name.clone()],
                original_pool: if compare {
                    original::pool_rule(&c.spec, c.epochs)
                } else {
                    String::new()
                },
                variant: String::new(),
                variant_rank: 0,
                spec: c.spec.clone(),
            });
        }
    }
    // The paper's order: robots as Robot::ALL, architectures as Arch::ALL.
    cells.sort_by_key(|c| (c.env, c.arch, c.epochs, c.cell.clone()));
    let keys: Vec<super::variant::VariantKey> = cells
        .iter()
        .map(|c| super::variant::VariantKey {
            env: c.env,
            arch: c.arch,
            algorithm: c.algorithm,
            physics: c.physics.clone(),
            epochs: c.epochs,
            cell: c.cell.clone(),
        })
        .collect();
    for (c, (variant, rank)) in cells.iter_mut().zip(super::variant::label_variants(&keys)) {
        c.variant = variant;
        c.variant_rank = rank;
    }
    cells
}

fn our_run(store: &Store, cell: &ReportCell, seed: u32, fb: &mut FrameBuilder) -> RunInfo {
    let hash = &cell.hash;
    let mut info = RunInfo {
        key: SeedKey {
            source: Source::Ours,
            cell: cell.cell.clone(),
            env: cell.env,
            arch: cell.arch,
            seed,
            run: format!("{}/seed-{seed}", cell.cell),
        },
        epochs_planned: cell.epochs,
        epochs_done: 0,
        status: RunStatusKind::Missing,
        detail: String::new(),
        manifest: None,
    };
    let state = store.run_state(hash, seed, cell.epochs);
    info.manifest = store.read_manifest(hash, seed).ok().flatten();
    (info.status, info.detail) = match &state {
        RunState::Missing => (RunStatusKind::Missing, "not in the store".into()),
        RunState::Running { epoch, of, .. } => (
            RunStatusKind::Running,
            format!("running: epoch {epoch} of {of}"),
        ),
        RunState::Partial {
            epoch,
            of,
            interrupted,
            extends,
            ..
        } => (
            RunStatusKind::Partial,
            if *extends {
                format!("run to epoch {epoch} of the {of} asked for (`wsrl grid run` extends it)")
            } else {
                format!(
                    "stopped at epoch {epoch} of {of}{}",
                    if *interrupted { " (interrupted)" } else { "" }
                )
            },
        ),
        RunState::Done { .. } => (RunStatusKind::Done, String::new()),
        RunState::Failed { reason, epoch } => (
            if is_divergence(reason) {
                RunStatusKind::Diverged
            } else {
                RunStatusKind::Failed
            },
            format!("stopped at epoch {epoch}: {reason}"),
        ),
        RunState::Unreadable { problem } => (RunStatusKind::Unreadable, problem.clone()),
    };
    if matches!(state, RunState::Missing | RunState::Unreadable { .. }) {
        return info;
    }
    match store.read_records_upto(hash, seed, cell.epochs) {
        Ok(records) => {
            info.epochs_done = records.len() as u32;
            if info.status == RunStatusKind::Done && !info.complete() {
                info.status = RunStatusKind::Partial;
                info.detail = format!(
                    "marked done with {} of {} epochs",
                    info.epochs_done, info.epochs_planned
                );
            }
            for r in &records {
                fb.key(&info);
                fb.epoch.push(r.epoch);
                fb.step.push(r.step);
                fb.eval_return.push(r.eval_return);
                let n = r.eval_lengths.len();
                fb.eval_length.push(
                    (n > 0).then(|| {
                        r.eval_lengths.iter().map(|&l| f64::from(l)).sum::<f64>() / n as f64
                    }),
                );
                fb.rollout_return.push(r.rollout_return);
                fb.actor_loss.push(Some(r.actor_loss));
                fb.critic_loss.push(Some(r.critic_loss));
                fb.q_mean.push(Some(r.q_mean));
                for (d, column) in &mut fb.diagnostics {
                    let v = r.diagnostic(d.name);
                    // A later column's NaN means not kept (see `Since::Later`): null here.
                    column.push(match d.since {
                        Since::First => Some(v),
                        Since::Later => (!v.is_nan()).then_some(v),
                    });
                }
                fb.wall_s.push(r.wall_s);
            }
        }
        Err(e) => {
            info.status = RunStatusKind::Unreadable;
            info.detail = e.to_string();
        }
    }
    info
}

fn original_run(cell: &ReportCell, r: &ExternalRun, fb: &mut FrameBuilder) -> RunInfo {
    let kept: Vec<_> = r.epochs.iter().filter(|e| e.epoch <= cell.epochs).collect();
    let mut info = RunInfo {
        key: SeedKey {
            source: Source::Original,
            cell: cell.cell.clone(),
            env: cell.env,
            arch: cell.arch,
            seed: r.seed_index,
            run: r.run.clone(),
        },
        epochs_planned: cell.epochs,
        epochs_done: kept.len() as u32,
        status: RunStatusKind::Done,
        detail: String::new(),
        manifest: None,
    };
    if !info.complete() {
        info.status = RunStatusKind::Partial;
        info.detail = format!(
            "the log stops at epoch {} (budget {} steps); the cut is epoch {}",
            r.epochs.last().map_or(0, |e| e.epoch),
            r.budget_steps,
            cell.epochs
        );
    } else if r.budget_steps > cell.total_steps {
        info.detail = format!(
            "{}-step run cut at {} steps",
            r.budget_steps, cell.total_steps
        );
    }
    for e in kept {
        fb.key(&info);
        fb.epoch.push(e.epoch);
        fb.step.push(e.step);
        fb.eval_return.push(e.eval_return);
        fb.eval_length.push(None);
        fb.rollout_return.push(e.rollout_return);
        fb.actor_loss.push(None);
        fb.critic_loss.push(None);
        fb.q_mean.push(None);
        for (d, column) in &mut fb.diagnostics {
            column.push(e.diagnostic(d.name));
        }
        fb.wall_s.push(e.wall_s);
    }
    info
}

/// The original runs: the store's imported external source `original` when there is one (an
/// import replaces the shipped copy), else the shipped [`import::REFERENCE_FILE`] found by
/// [`import::reference_path`]. The inner `Err` says, for the page, that neither is there.
fn original_runs(
    store: &Store,
) -> Result<Result<(ExternalSource, Vec<ExternalRun>), String>, LoadError> {
    if let Some(found) = store.read_external(import::ORIGINAL_SOURCE)? {
        return Ok(Ok(found));
    }
    let path = import::reference_path();
    match import::import_reference_parquet(&path) {
        Ok(imported) => Ok(Ok((imported.source(&path), imported.runs))),
        Err(import::ImportError::Io { source, .. })
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            Ok(Err(format!(
                "--compare original: no original runs: none imported into the store {}, and no \
                 shipped copy at {} (set ${} to reference/original-runs.parquet of the \
                 repository, or import with `wsrl import-baselines PATH`)",
                store.root().display(),
                path.display(),
                import::REFERENCE_ENV
            )))
        }
        Err(e) => Err(LoadError::Reference(e)),
    }
}

/// Loads every run of the experiments' cells from `store`, and with `compare_original` the
/// original runs each cell is compared with ([`original::pool`]).
pub fn load(
    experiments: &[Experiment],
    store: &Store,
    compare_original: bool,
) -> Result<Dataset, LoadError> {
    let cells = cells_of(experiments, compare_original);
    let mut fb = FrameBuilder::new();
    let mut runs = Vec::new();
    let mut warnings = Vec::new();
    for c in &cells {
        for &seed in &c.seeds {
            let info = our_run(store, c, seed, &mut fb);
            if info.status == RunStatusKind::Unreadable {
                warnings.push(format!("{}: {}", info.key.run, info.detail));
            }
            runs.push(info);
        }
    }
    let mut original_meta = None;
    if compare_original {
        match original_runs(store)? {
            Ok((meta, ext)) => {
                for c in &cells {
                    let mut pool = original::pool(&ext, &c.spec, c.epochs);
                    pool.sort_by_key(|r| (r.seed_index, r.budget_steps));
                    for r in pool {
                        runs.push(original_run(c, r, &mut fb));
                    }
                }
                original_meta = Some(meta);
            }
            Err(missing) => warnings.push(missing),
        }
    }
    Ok(Dataset {
        cells,
        runs,
        frame: fb.finish()?,
        original: original_meta,
        compare_original,
        warnings,
    })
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
