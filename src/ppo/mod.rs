//! Proximal Policy Optimisation, the paper's own suggestion for future work (section 7: "test
//! our policy architectures with other state-of-the-art deep RL algorithms, such as PPO"):
//! every actor architecture as the mean of a Gaussian policy with a state-independent
//! log-std, trained as Stable-Baselines3 2.9 trains PPO under `VecNormalize`.
//!
//! The normaliser ([`normalize`]), the learner (clipped surrogate, value network, GAE:
//! [`learner`]), the loop ([`trainer`]); the defaults are rl-zoo's ([`PpoConfig`]). Random
//! streams, records and the runner's interface ([`crate::run::Agent`]) are the shared
//! [`crate::run`] layer's.

mod config;
pub mod learner;
pub mod normalize;
pub mod trainer;

pub use config::PpoConfig;
pub use learner::{PpoLearner, PpoState, PpoStats, Rollout};
pub use trainer::{PpoSnapshot, PpoTrainer};

use crate::run::{Diagnostic, Since};

/// PPO's Gaussian standard deviation at the end of the epoch, the mean over the action
/// dimensions of exp(log-std), as SB3 logs `train/std`: how widely the training policy still
/// explores.
pub const ACTION_STD: Diagnostic = Diagnostic {
    name: "action_std",
    doc: "PPO's Gaussian standard deviation at the end of the epoch, the mean over the action \
          dimensions of exp(log-std) (SB3's train/std): how widely the policy still explores",
    since: Since::Later,
};

/// PPO's diagnostics, in records-file order.
pub const DIAGNOSTICS: &[Diagnostic] = &[ACTION_STD];
