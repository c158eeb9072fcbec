//! TD3 (Fujimoto, van Hoof and Meger 2018, "Addressing Function Approximation Error in
//! Actor-Critic Methods"), DDPG's successor: every actor architecture as a deterministic tanh
//! policy, trained as Stable-Baselines3 2.9 trains TD3 (`td3/td3.py`, `td3/policies.py`, the
//! off-policy loop of `common/off_policy_algorithm.py`, `NormalActionNoise` of
//! `common/noise.py`), with rl-baselines3-zoo's tuned MuJoCo settings (`hyperparams/td3.yml`).
//!
//! What makes it TD3 rather than DDPG: twin critics whose smaller target is used (clipped
//! double-Q), target policy smoothing (clipped Gaussian noise on the target actor's actions)
//! and delayed actor and target updates ([`grads`], [`learner`]); exploration is Gaussian
//! noise on the action ([`trainer`]). The defaults are rl-zoo's ([`Td3Config`]). SB3's
//! off-policy loop ([`crate::run::offpolicy`]), replay memory, random streams, evaluation,
//! records, the exported policy and the runner's interface ([`crate::run::Agent`]) are the
//! shared [`crate::run`] layer's; nothing here is DDPG's.

mod config;
pub mod grads;
pub mod learner;
pub mod trainer;

pub use config::Td3Config;
pub use learner::{Td3Learner, Td3State, Td3Stats};
pub use trainer::{Td3Snapshot, Td3Trainer};

use crate::run::{Diagnostic, Since};

/// TD3's actor updates so far at the end of the epoch (SB3 updates the actor and the targets
/// once every `policy_delay` critic updates): how many policy steps the run has taken, which
/// the epoch's `actor_loss` averages a share of.
pub const ACTOR_UPDATES: Diagnostic = Diagnostic {
    name: "actor_updates",
    doc: "TD3's delayed actor updates so far (one per policy_delay critic updates): how many \
          policy steps the run has taken",
    since: Since::Later,
};

/// TD3's diagnostics, in records-file order.
pub const DIAGNOSTICS: &[Diagnostic] = &[ACTOR_UPDATES];
