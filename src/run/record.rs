//! The per-epoch record of a run: what the store writes as one Parquet row per epoch.

use serde::{Deserialize, Serialize};

/// One epoch (1000 env steps) of one run, as logged after its evaluation. The record is
/// DDPG's; SAC and PPO runs fill the same columns with their own losses (each field says
/// which), so one reader, report and diff serve all three.
#[derive(Clone, Debug, Serialize, Deserialize)]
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
    /// SAC's entropy coefficient alpha at the end of the epoch, as SB3 logs `train/ent_coef`
    /// (NaN under DDPG and PPO, and in records written before it was kept): how much of the
    /// actor's objective is entropy, the first thing to read when a SAC seed stalls.
    pub ent_coef: f64,
    /// PPO's Gaussian standard deviation at the end of the epoch, the mean over the action
    /// dimensions of exp(log-std), as SB3 logs `train/std` (NaN under DDPG and SAC, and in
    /// records written before it was kept): how widely the training policy still explores.
    pub action_std: f64,
    /// Wall-clock seconds since the run started, evaluation included (volatile).
    pub wall_s: f64,
}

/// Equal bits, field by field, wall time and the exploration diagnostics included (NaN equals
/// NaN: most records carry some, where an algorithm has no such value): what a test means by
/// two identical records. [`EpochRecord::same_result`] is the comparison across releases.
impl PartialEq for EpochRecord {
    fn eq(&self, other: &Self) -> bool {
        self.same_result(other)
            && self.ent_coef.to_bits() == other.ent_coef.to_bits()
            && self.action_std.to_bits() == other.action_std.to_bits()
            && self.wall_s.to_bits() == other.wall_s.to_bits()
    }
}

impl EpochRecord {
    /// Whether `other` holds the same results bit for bit: every field but the volatile wall
    /// time, floats compared by their bits (so NaN equals NaN); the two exploration
    /// diagnostics only where both records kept them (see [`Self::same_diagnostic`]). A
    /// resumed run that recomputes epochs it had kept checks its new records with this.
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
            && Self::same_diagnostic(self.ent_coef, other.ent_coef)
            && Self::same_diagnostic(self.action_std, other.action_std)
    }

    /// Whether two values of `ent_coef` or `action_std` agree: by their bits where both
    /// records kept the value, and always where one did not (NaN: another algorithm, or a
    /// record written before the field existed). Neither can be NaN in a kept run (a
    /// non-finite alpha or log-std ends it as diverged), so NaN only ever means "not kept",
    /// and a record of an older release still matches its recomputation.
    pub fn same_diagnostic(a: f64, b: f64) -> bool {
        a.is_nan() || b.is_nan() || a.to_bits() == b.to_bits()
    }
}
