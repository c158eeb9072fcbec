//! What the grid's runner needs of an algorithm's trainer, whichever the algorithm: build a
//! run, resume it from a snapshot and its replay log, train it epoch by epoch, snapshot it.
//! DDPG's trainer was the first, SAC's and PPO's came beside it. The runner, the store and the
//! CLI are written against this, so a run's files, resumption and records are the same for
//! every algorithm.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::EpochRecord;
use super::memory::{Batch, LogMismatch};
use super::record::Diagnostic;
use super::trained::TrainedPolicy;
use crate::arch::Arch;
use crate::env::{EnvError, Physics, Robot};

/// What one run is: robot, architecture, the algorithm's hyperparameters `C`, and seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSetup<C> {
    /// The robot.
    pub robot: Robot,
    /// The actor architecture.
    pub arch: Arch,
    /// All hyperparameters.
    pub cfg: C,
    /// The seed every stream derives from (see [`super::rng::original_seed`]).
    pub seed: u64,
    /// Model-level physics options of the robot (default: MuJoCo 3.17 as it is).
    ///
    /// Not serialised: checkpoints are bincode, which has no optional fields, and those written
    /// before the option existed must stay readable. A checkpoint lives in its cell's run
    /// directory, whose hash includes the physics, so the runner sets it from the cell.
    #[serde(skip)]
    pub physics: Physics,
}

/// Why training stopped early.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The environment could not be built or restored.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The architecture does not fit the robot.
    #[error("{0}")]
    Layout(String),
    /// A loss, parameter or observation became NaN or infinite.
    #[error("diverged at epoch {epoch}: {reason}")]
    Diverged {
        /// The epoch in which it was detected.
        epoch: u32,
        /// What was not finite.
        reason: String,
    },
    /// A checkpoint does not fit this run.
    #[error("checkpoint does not fit this run: {0}")]
    Snapshot(String),
}

impl From<LogMismatch> for TrainError {
    fn from(e: LogMismatch) -> Self {
        TrainError::Snapshot(e.to_string())
    }
}

/// What the sink tells the loop after an epoch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// Stop now (interrupted); the sink has already checkpointed if it wanted to.
    Stop,
}

/// Receives each epoch's record; wired to the store by the grid, to memory in tests.
pub trait RunSink<A: ?Sized> {
    /// Called after each epoch's evaluation.
    fn on_epoch(&mut self, trainer: &A, record: &EpochRecord) -> Flow;
}

/// A trainer of one run of some algorithm.
pub trait Agent: Sized {
    /// The algorithm's hyperparameters.
    type Config: Clone + PartialEq + std::fmt::Debug;
    /// Everything but the replay memory needed to continue the run bit-identically.
    type Snapshot: Serialize + DeserializeOwned;

    /// A fresh run.
    fn start(setup: RunSetup<Self::Config>) -> Result<Self, TrainError>;
    /// Continues a run from a snapshot and the replay log it covers.
    fn resume(snap: Self::Snapshot, replay_log: &Batch) -> Result<Self, TrainError>;
    /// The run a snapshot belongs to (mutable: the runner sets what it does not serialise).
    fn snapshot_setup(snap: &mut Self::Snapshot) -> &mut RunSetup<Self::Config>;
    /// Replay transitions a snapshot's log must hold (all ever appended).
    fn snapshot_replay_total(snap: &Self::Snapshot) -> u64;
    /// Epochs completed.
    fn epochs_done(&self) -> u32;
    /// One epoch and its evaluation.
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError>;
    /// A snapshot of everything but the replay memory.
    fn take_snapshot(&self) -> Self::Snapshot;
    /// Replay transitions appended after the first `since` (for incremental checkpoints).
    fn replay_after(&self, since: u64) -> Batch;
    /// The final parameters by name, whose digests a finished run's manifest keeps.
    fn named_params(&self) -> Vec<(String, &[f32])>;
    /// The algorithm's own diagnostic columns of the record, beside the common ones (its
    /// [`EpochRecord::diagnostics`] have values of these and no others).
    const DIAGNOSTICS: &'static [Diagnostic];
    /// Whether [`Agent::trained_policy`] gives the policy (else it is `None` for every
    /// snapshot, and nothing need decode one to find out).
    const EXPORTS_POLICY: bool = false;
    /// The policy a snapshot holds, as evaluation runs it (what a packed run ships); `None`
    /// for an algorithm that does not export one yet.
    fn trained_policy(_snap: &Self::Snapshot) -> Option<TrainedPolicy> {
        None
    }

    /// Trains until `epochs` are complete or the sink says stop; returns the epochs done.
    fn train_to(&mut self, epochs: u32, sink: &mut dyn RunSink<Self>) -> Result<u32, TrainError> {
        while self.epochs_done() < epochs {
            let record = self.next_epoch()?;
            if sink.on_epoch(self, &record) == Flow::Stop {
                break;
            }
        }
        Ok(self.epochs_done())
    }
}

/// Work to do with a run's trainer, written once for every algorithm: the one place that
/// lists the algorithms (`spec::Algorithm::with_agent`) calls [`WithAgent::with`] with the
/// cell's trainer type and hyperparameters, so that the grid and the benchmarks run any cell
/// without naming an algorithm.
pub trait WithAgent {
    /// What the work gives.
    type Output;
    /// Does the work with trainer `A` and the cell's hyperparameters `cfg`.
    fn with<A: Agent>(self, cfg: &A::Config) -> Self::Output;
}

/// A sink that keeps the records in memory (tests, `wsrl train`).
#[derive(Debug, Default)]
pub struct MemorySink {
    /// Every record received, in order.
    pub records: Vec<EpochRecord>,
}

impl<A: ?Sized> RunSink<A> for MemorySink {
    fn on_epoch(&mut self, _: &A, record: &EpochRecord) -> Flow {
        self.records.push(record.clone());
        Flow::Continue
    }
}
