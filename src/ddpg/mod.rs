//! DDPG with adaptive parameter-space noise, as the original authors' code ran it.
//!
//! Roles as in Acme: the behaviour policy (perturbed actor, [`noise`]), the [`learner`]
//! (updates), and the loop ([`trainer`]: rollouts, training, evaluation).
pub mod agent;
mod config;
pub mod describe;
pub mod eval;
pub mod learner;
pub mod memory;
pub mod noise;
pub mod normalizer;
pub mod policy;
mod record;
pub mod rng;
pub mod trained;
pub mod trainer;

pub use agent::{Agent, Flow, RunSetup, RunSink, TrainError};
pub use config::{DdpgConfig, NoiseRefresh, ParamNoiseConfig};
pub use record::EpochRecord;
pub use trained::{ActionRule, PlayError, TrainedPolicy};
pub use trainer::{MemorySink, Trainer, TrainerSnapshot};
