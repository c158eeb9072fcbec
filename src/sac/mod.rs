//! Soft Actor-Critic, the first of the paper's open question's algorithms (section 7: "test our
//! policy architectures with other state-of-the-art deep RL algorithms"): every actor
//! architecture as a squashed Gaussian policy, trained as Stable-Baselines3 2.9 trains SAC.
//!
//! The policy ([`squashed`]) over a Gaussian head ([`crate::nn::ActorLayout::gaussian`]), the
//! learner (twin critics, learned entropy coefficient: [`learner`]), how it acts and evaluates
//! on SB3's off-policy loop ([`trainer`]); the defaults are rl-zoo's ([`SacConfig`]). The loop
//! itself ([`crate::run::offpolicy`]), replay memory, random streams, records and the runner's
//! interface ([`crate::run::Agent`]) are the shared [`crate::run`] layer's.

mod config;
pub mod learner;
pub mod squashed;
pub mod trainer;

pub use config::SacConfig;
pub use learner::{SacLearner, SacState, SacStats};
pub use trainer::{SacSnapshot, SacTrainer};

use crate::run::{Diagnostic, Since};

/// SAC's entropy coefficient alpha at the end of the epoch, as SB3 logs `train/ent_coef`: how
/// much of the actor's objective is entropy, the first thing to read when a SAC seed stalls.
pub const ENT_COEF: Diagnostic = Diagnostic {
    name: "ent_coef",
    doc: "SAC's entropy coefficient alpha at the end of the epoch (SB3's train/ent_coef): how \
          much of the actor's objective is entropy",
    since: Since::Later,
};

/// SAC's diagnostics, in records-file order.
pub const DIAGNOSTICS: &[Diagnostic] = &[ENT_COEF];
