//! Runs one seed of one cell against the store, to the epochs asked for: lock, resume from the
//! newest valid checkpoint (a shorter done run's final one, when extending it), train with a
//! sink that checkpoints every N epochs, on interruption and at the last epoch, then mark the
//! run done or failed. The only place where the trainer meets the store.

use crate::run::memory::Batch;
use crate::run::{Agent, EpochRecord, Flow, RunSetup, RunSink, TrainError, WithAgent};
use crate::spec::CellSpec;
use crate::store::{ReplayChunk, ReplayColumns, RunHandle, Store, StoreError};

use super::Interrupt;

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum RunOutcome {
    /// All epochs done (`resumed_from` is the checkpoint epoch it started at, 0 if fresh).
    Done {
        /// Epoch the session started from.
        resumed_from: u32,
    },
    /// Already complete in the store: a cache hit, nothing ran.
    Cached,
    /// Stopped by an interrupt after checkpointing at `epoch`.
    Interrupted {
        /// The checkpointed epoch.
        epoch: u32,
    },
    /// Diverged or otherwise failed; marked `failed` in its manifest.
    Failed {
        /// Why.
        reason: String,
        /// Where.
        epoch: u32,
    },
}

/// Errors that stop a run without being a property of the run (I/O, a held lock).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The store refused or failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The trainer could not be built (model missing, bad checkpoint).
    #[error("{0}")]
    Setup(String),
    /// A checkpoint could not be written (a full disk, say); the run stopped there, its
    /// records kept where they still fit.
    #[error("{source}; {kept}")]
    Checkpoint {
        /// The failed write.
        source: StoreError,
        /// What was kept, and where the run resumes.
        kept: String,
    },
}

/// Options of a run that do not change its results.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Checkpoint every this many epochs (and on interruption).
    pub checkpoint_every: u32,
    /// Keep a checkpoint of the last epoch, so that asking for more epochs later extends the
    /// run from there (without it, an extension recomputes the run from its start). It holds
    /// the replay memory, the bulk of a run's disk (`docs/performance.md`, "Disk").
    pub final_checkpoint: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            checkpoint_every: 10,
            final_checkpoint: true,
        }
    }
}

/// Converts the store's restored replay columns into the memory's log form.
fn replay_log(cols: &ReplayColumns) -> Batch {
    Batch {
        obs0: cols.obs0.clone(),
        actions: cols.actions.clone(),
        rewards: cols.rewards.clone(),
        obs1: cols.obs1.clone(),
        terminals: cols
            .terminals
            .iter()
            .map(|&t| if t { 1.0 } else { 0.0 })
            .collect(),
    }
}

struct StoreSink<'a> {
    handle: &'a mut RunHandle,
    records: Vec<EpochRecord>,
    every: u32,
    epochs: u32,
    final_checkpoint: bool,
    saved_total: u64,
    interrupt: &'a Interrupt,
    on_epoch: &'a (dyn Fn(&EpochRecord) + Sync),
    error: Option<StoreError>,
    interrupted_at: Option<u32>,
}

impl StoreSink<'_> {
    fn checkpoint<A: Agent>(&mut self, trainer: &A) -> Result<(), StoreError> {
        let snap = trainer.take_snapshot();
        let new = trainer.replay_after(self.saved_total);
        let terminals: Vec<bool> = new.terminals.iter().map(|&t| t != 0.0).collect();
        let chunk = ReplayChunk {
            obs0: &new.obs0,
            actions: &new.actions,
            rewards: &new.rewards,
            obs1: &new.obs1,
            terminals: &terminals,
        };
        self.handle
            .save_checkpoint(trainer.epochs_done(), &snap, chunk, &self.records)?;
        self.saved_total = A::snapshot_replay_total(&snap);
        Ok(())
    }
}

impl<A: Agent> RunSink<A> for StoreSink<'_> {
    fn on_epoch(&mut self, trainer: &A, record: &EpochRecord) -> Flow {
        self.records.push(record.clone());
        self.handle.heartbeat();
        (self.on_epoch)(record);
        let epoch = trainer.epochs_done();
        let stop = self.interrupt.is_set() && epoch < self.epochs;
        let last = epoch == self.epochs;
        let periodic = epoch.is_multiple_of(self.every) && !last;
        if (stop || periodic || (last && self.final_checkpoint))
            && let Err(e) = self.checkpoint(trainer)
        {
            self.error = Some(e);
            return Flow::Stop;
        }
        if stop {
            self.interrupted_at = Some(epoch);
            return Flow::Stop;
        }
        Flow::Continue
    }
}

/// Runs (or resumes, or extends) seed `seed_index` of `cell` to `epochs`, an interruption or
/// a failure. `on_epoch` sees every new record (progress display).
#[allow(clippy::too_many_arguments)]
pub fn run_one(
    store: &Store,
    cell: &CellSpec,
    epochs: u32,
    seed_index: u32,
    opts: &RunOptions,
    interrupt: &Interrupt,
    on_epoch: &(dyn Fn(&EpochRecord) + Sync),
    warn: &(dyn Fn(String) + Sync),
) -> Result<RunOutcome, RunError> {
    let handle = match store.begin_run(cell, seed_index, epochs, &crate::env::mujoco_version()) {
        Ok(h) => h,
        Err(StoreError::AlreadyDone { .. }) => return Ok(RunOutcome::Cached),
        Err(e) => return Err(e.into()),
    };
    let ctx = RunCtx {
        cell,
        epochs,
        seed_index,
        opts,
        interrupt,
        on_epoch,
        warn,
    };
    cell.algorithm.with_agent(RunWith { handle, ctx: &ctx })
}

/// [`run_with`] as work for whichever trainer the cell's algorithm has.
struct RunWith<'a> {
    handle: RunHandle,
    ctx: &'a RunCtx<'a>,
}

impl WithAgent for RunWith<'_> {
    type Output = Result<RunOutcome, RunError>;
    fn with<A: Agent>(self, cfg: &A::Config) -> Self::Output {
        run_with::<A>(self.handle, cfg.clone(), self.ctx)
    }
}

/// What [`run_one`] was asked, for the algorithm's own run.
struct RunCtx<'a> {
    cell: &'a CellSpec,
    epochs: u32,
    seed_index: u32,
    opts: &'a RunOptions,
    interrupt: &'a Interrupt,
    on_epoch: &'a (dyn Fn(&EpochRecord) + Sync),
    warn: &'a (dyn Fn(String) + Sync),
}

/// [`run_one`] with the cell's algorithm `A`, its config `cfg`, the run's lock held.
fn run_with<A: Agent>(
    mut handle: RunHandle,
    cfg: A::Config,
    ctx: &RunCtx<'_>,
) -> Result<RunOutcome, RunError> {
    let (cell, epochs, opts, interrupt) = (ctx.cell, ctx.epochs, ctx.opts, ctx.interrupt);
    let resume = handle.load_latest_checkpoint::<A::Snapshot>()?;
    for w in &resume.warnings {
        (ctx.warn)(w.to_string());
    }
    let setup = RunSetup {
        robot: cell.env,
        arch: cell.arch,
        cfg,
        seed: cell.seed_rule.derive(ctx.seed_index),
        physics: cell.physics,
    };
    let (mut trainer, records, saved_total, resumed_from) = match resume.checkpoint {
        Some(mut loaded) => {
            let in_snapshot = A::snapshot_setup(&mut loaded.state);
            // Not in the checkpoint (see `RunSetup::physics`): the cell's own.
            in_snapshot.physics = setup.physics;
            if *in_snapshot != setup {
                return Err(RunError::Setup(format!(
                    "{}: checkpoint is of another run",
                    loaded.path.display()
                )));
            }
            let total = A::snapshot_replay_total(&loaded.state);
            let t = A::resume(loaded.state, &replay_log(&loaded.replay))
                .map_err(|e| RunError::Setup(format!("{}: {e}", loaded.path.display())))?;
            (t, loaded.records, total, loaded.epoch)
        }
        None => (
            A::start(setup).map_err(|e| RunError::Setup(e.to_string()))?,
            Vec::new(),
            0,
            0,
        ),
    };
    let every = opts.checkpoint_every.max(1);
    let mut sink = StoreSink {
        handle: &mut handle,
        records,
        every,
        epochs,
        final_checkpoint: opts.final_checkpoint,
        saved_total,
        interrupt,
        on_epoch: ctx.on_epoch,
        error: None,
        interrupted_at: None,
    };
    // The budget only bounds the loop: nothing in training reads it (see `CellSpec`).
    let result = trainer.train_to(epochs, &mut sink);
    let (records, error, interrupted_at) = (
        std::mem::take(&mut sink.records),
        sink.error.take(),
        sink.interrupted_at,
    );
    if let Some(source) = error {
        if let StoreError::Corrupt { .. } = source {
            // Recomputed records that differ from the stored ones: not a full disk.
            handle.fail(&source.to_string(), trainer.epochs_done())?;
            return Err(source.into());
        }
        let resumes_from = handle.manifest().checkpoint_epoch.unwrap_or(0);
        let n = records.len();
        let kept = match handle.keep_records(&records) {
            Ok(()) => format!(
                "the records of epochs 1-{n} are kept; the run resumes from its checkpoint at \
                 epoch {resumes_from} once there is space"
            ),
            Err(e) => format!("its records past epoch {resumes_from} could not be kept: {e}"),
        };
        return Err(RunError::Checkpoint { source, kept });
    }
    match result {
        Err(TrainError::Diverged { epoch, reason }) => {
            handle.fail(&reason, epoch)?;
            Ok(RunOutcome::Failed { reason, epoch })
        }
        Err(e) => {
            let epoch = trainer.epochs_done() + 1;
            handle.fail(&e.to_string(), epoch)?;
            Ok(RunOutcome::Failed {
                reason: e.to_string(),
                epoch,
            })
        }
        Ok(_) if interrupted_at.is_some() => {
            handle.suspend()?;
            Ok(RunOutcome::Interrupted {
                epoch: trainer.epochs_done(),
            })
        }
        Ok(_) => {
            let digest = trainer
                .named_params()
                .into_iter()
                .map(|(k, v)| (k, crate::store::manifest::param_digest(v)))
                .collect();
            if let (Some(policy), Some(last)) =
                (A::trained_policy(&trainer.take_snapshot()), records.last())
            {
                handle.write_policy(&policy, last.eval_return)?;
            }
            handle.finish_with_params(&records, digest)?;
            Ok(RunOutcome::Done { resumed_from })
        }
    }
}
