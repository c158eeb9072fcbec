//! DDPG with adaptive parameter-space noise, as the original authors' code ran it.
//!
//! Roles as in Acme: the behaviour policy (perturbed actor, [`noise`]), the [`learner`]
//! (updates), and the loop ([`trainer`]: rollouts, training, evaluation). What is not DDPG's
//! (run setup, the runner's interface, record, replay memory, evaluation, random streams) is
//! the shared [`crate::run`] layer it stands on beside SAC and PPO.
mod config;
pub mod describe;
pub mod learner;
pub mod noise;
pub mod trainer;

pub use config::{DdpgConfig, NoiseRefresh, ParamNoiseConfig};
pub use trainer::{Trainer, TrainerSnapshot};
