//! The shared run layer: what every algorithm's trainer stands on and what the stages above
//! (grid, store, analysis) know of a run, whichever algorithm trained it.
//!
//! - the runner's interface ([`agent`]): a run's setup ([`RunSetup`]), the trainer the grid
//!   drives ([`Agent`]), the sink its records go to ([`RunSink`], [`MemorySink`]);
//! - the per-epoch [`record`] the store writes;
//! - the run's training and evaluation envs with the progress every algorithm counts alike
//!   on them ([`envs`]);
//! - the replay [`memory`] and the run's random streams ([`rng`]);
//! - Stable-Baselines3's off-policy loop ([`offpolicy`]), which SAC and TD3 each fill in with
//!   their learner and how they act;
//! - evaluation ([`eval`]) of a deterministic actor ([`policy`], [`normalizer`]), and the
//!   trained policy a finished run publishes and `wsrl play` replays ([`trained`]).
//!
//! The algorithms (`ddpg`, `sac`, `ppo`, `td3`) are siblings above it; none imports another, and
//! nothing here names one.
pub mod agent;
pub mod envs;
pub mod eval;
pub mod explain;
#[cfg(test)]
pub(crate) mod export_check;
pub mod memory;
pub mod normalizer;
pub mod offpolicy;
pub mod policy;
pub mod record;
pub mod rng;
pub mod trained;

pub use agent::{Agent, Flow, MemorySink, RunSetup, RunSink, TrainError, WithAgent};
pub use record::{Diagnostic, Diagnostics, EpochRecord, Since};
pub use trained::{ActionRule, ObsNorm, PlayError, TrainedPolicy};
