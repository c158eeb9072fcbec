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

use crate::run::{Diagnostic, Since};

/// Parameter-noise sigma at the end of the epoch: how far the behaviour policy's weights are
/// perturbed, adapted so that its actions stay `desired_distance` from the online actor's.
pub const PARAM_NOISE_SIGMA: Diagnostic = Diagnostic {
    name: "param_noise_sigma",
    doc: "parameter-noise sigma at the end of the epoch (the perturbation's scale, adapted to \
          keep the perturbed actor's actions at the desired distance)",
    since: Since::First,
};

/// Mean action-space distance between the perturbed and the online actor over this epoch's
/// last cycle's adaptations (NaN if there were none): what sigma is adapted against.
pub const PARAM_NOISE_DISTANCE: Diagnostic = Diagnostic {
    name: "param_noise_distance",
    doc: "mean action-space distance of the perturbed from the online actor over the epoch's \
          last cycle's adaptations (NaN if none): what sigma is adapted against",
    since: Since::First,
};

/// DDPG's diagnostics, in records-file order.
pub const DIAGNOSTICS: &[Diagnostic] = &[PARAM_NOISE_SIGMA, PARAM_NOISE_DISTANCE];
