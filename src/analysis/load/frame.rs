//! The runs frame's rows: one per (run, epoch), with its columns' builder and the two readers
//! that fill it, from a run in the store (ours) and from an original run, each also saying
//! what state the run is in.

use polars::prelude::*;

use super::dataset::{ReportCell, RunInfo, RunStatusKind, SeedKey, Source};
use crate::run::{Diagnostic, Since};
use crate::spec::Algorithm;
use crate::store::{ExternalRun, RunState, Store};

/// The frame's columns as they fill, a row per (run, epoch).
#[derive(Default)]
pub(super) struct FrameBuilder {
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
    /// Empty, with a column for every algorithm's diagnostics.
    pub(super) fn new() -> Self {
        FrameBuilder {
            diagnostics: Algorithm::diagnostics().map(|d| (d, Vec::new())).collect(),
            ..FrameBuilder::default()
        }
    }

    /// Pushes the key columns of one row of `info`'s run.
    fn key(&mut self, info: &RunInfo) {
        self.source.push(info.key.source.as_str());
        self.cell.push(info.key.cell.clone());
        self.env.push(info.key.env.id());
        self.arch.push(info.key.arch.id());
        self.seed.push(info.key.seed);
        self.run.push(info.key.run.clone());
        self.partial.push(!info.complete());
    }

    /// The frame, its columns in the order the report reads them.
    pub(super) fn finish(self) -> PolarsResult<DataFrame> {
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

/// Our run `seed` of `cell` from the store: its state, and its epochs as rows.
pub(super) fn our_run(
    store: &Store,
    cell: &ReportCell,
    seed: u32,
    fb: &mut FrameBuilder,
) -> RunInfo {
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

/// An original run compared with `cell`: its epochs up to the cell's budget as rows (no
/// losses or evaluation lengths: the original did not log them).
pub(super) fn original_run(cell: &ReportCell, r: &ExternalRun, fb: &mut FrameBuilder) -> RunInfo {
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
