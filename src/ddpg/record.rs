//! The per-epoch record of a run: what the store writes as one Parquet row per epoch.

use serde::{Deserialize, Serialize};

/// One epoch (1000 env steps) of one run, as logged after its evaluation. The record is
/// DDPG's; SAC and PPO runs fill the same columns with their own losses (each field says
/// which), so one reader, report and diff serve all three.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// 1-based epoch number.
    pub epoch: u32,
    /// Training-env steps so far (1000 x epoch).
    pub step: u64,
    /// Mean undiscounted return of the evaluation episodes run after this epoch.
    pub eval_return: f64,
    /// Each evaluation episode's return.
    pub eval_returns: Vec<f64>,
    /// Each evaluation episode's length.
    pub eval_lengths: Vec<u32>,
    /// Running mean return of all training episodes finished so far (as the original logs it;
    /// NaN before the first episode ends).
    pub rollout_return: f64,
    /// Training episodes finished so far.
    pub rollout_episodes: u32,
    /// Mean actor loss over this epoch's gradient steps: DDPG -Q(s, pi(s)); SAC
    /// alpha log pi - min Q; PPO the clipped surrogate.
    pub actor_loss: f64,
    /// Mean critic loss over this epoch's gradient steps: DDPG the TD error squared plus L2;
    /// SAC 0.5 sum over the twin critics of their mean squared TD error; PPO the value loss.
    pub critic_loss: f64,
    /// Mean Q(s, a) of the (SAC: first) critic over this epoch's training batches; PPO the
    /// mean value V(s).
    pub q_mean: f64,
    /// Parameter-noise sigma at the end of the epoch (DDPG; NaN under SAC and PPO, which
    /// explore by their Gaussian).
    pub param_noise_sigma: f64,
    /// Mean action-space distance of this epoch's last cycle's adaptations (NaN if none, and
    /// under SAC and PPO).
    pub param_noise_distance: f64,
    /// Wall-clock seconds since the run started, evaluation included (volatile).
    pub wall_s: f64,
}

impl EpochRecord {
    /// Whether `other` holds the same results bit for bit: every field but the volatile wall
    /// time, floats compared by their bits (so NaN equals NaN). A resumed run that recomputes
    /// epochs it had kept checks its new records with this.
    pub fn same_result(&self, other: &EpochRecord) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        self.epoch == other.epoch
            && self.step == other.step
            && self.eval_return.to_bits() == other.eval_return.to_bits()
            && bits(&self.eval_returns) == bits(&other.eval_returns)
            && self.eval_lengths == other.eval_lengths
            && self.rollout_return.to_bits() == other.rollout_return.to_bits()
            && self.rollout_episodes == other.rollout_episodes
            && self.actor_loss.to_bits() == other.actor_loss.to_bits()
            && self.critic_loss.to_bits() == other.critic_loss.to_bits()
            && self.q_mean.to_bits() == other.q_mean.to_bits()
            && self.param_noise_sigma.to_bits() == other.param_noise_sigma.to_bits()
            && self.param_noise_distance.to_bits() == other.param_noise_distance.to_bits()
    }
}
