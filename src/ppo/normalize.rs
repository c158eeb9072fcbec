//! Observation and reward normalisation as Stable-Baselines3's `VecNormalize` does it (one
//! env): running mean and variance in f64 (`RunningMeanStd`, count starting at 1e-4), obs
//! `clip((obs - mean) / sqrt(var + 1e-8))`, rewards divided by the running std of the
//! discounted return (not centred), both clipped to +-`clip`. Statistics update while
//! training and stay fixed in evaluation.

use serde::{Deserialize, Serialize};

use crate::run::normalizer::normalize_mean_var;

/// Added to the variance under the root (SB3's `VecNormalize` `epsilon`); a PPO policy file
/// carries it.
pub const EPS: f64 = 1e-8;

/// SB3's `RunningMeanStd`: Chan et al.'s parallel update with batches of one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Running mean per dimension.
    pub mean: Vec<f64>,
    /// Running (population) variance per dimension.
    pub var: Vec<f64>,
    /// Observations seen, plus the initial 1e-4.
    pub count: f64,
}

impl RunningMeanStd {
    /// Mean 0, variance 1, count 1e-4 (SB3's `epsilon`).
    pub fn new(dim: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Adds one sample (a batch of one: its variance is 0).
    pub fn update(&mut self, x: &[f64]) {
        let tot = self.count + 1.0;
        for ((m, v), &x) in self.mean.iter_mut().zip(&mut self.var).zip(x) {
            let delta = x - *m;
            let m2 = *v * self.count + delta * delta * self.count * 1.0 / tot;
            *m += delta / tot;
            *v = m2 / tot;
        }
        self.count = tot;
    }
}

/// The normaliser of one run: observation statistics and the discounted return's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VecNormalize {
    /// Observation statistics (`None`: observations pass through).
    pub obs: Option<RunningMeanStd>,
    /// Discounted-return statistics (`None`: rewards pass through).
    pub ret: Option<RunningMeanStd>,
    /// The running discounted return of the current episode.
    pub returns: f64,
    /// Discount of that return.
    pub gamma: f64,
    /// Clip of normalised observations and rewards.
    pub clip: f64,
}

impl VecNormalize {
    /// For `obs_dim` observations; either normalisation may be off.
    pub fn new(obs_dim: usize, norm_obs: bool, norm_reward: bool, gamma: f64, clip: f64) -> Self {
        VecNormalize {
            obs: norm_obs.then(|| RunningMeanStd::new(obs_dim)),
            ret: norm_reward.then(|| RunningMeanStd::new(1)),
            returns: 0.0,
            gamma,
            clip,
        }
    }

    /// Updates the observation statistics with `obs` (training only).
    pub fn observe(&mut self, obs: &[f64]) {
        if let Some(o) = &mut self.obs {
            o.update(obs);
        }
    }

    /// `obs` normalised with the current statistics, in f32 (what the networks read).
    pub fn normalize_obs(&self, obs: &[f64], out: &mut [f32]) {
        match &self.obs {
            Some(o) => normalize_mean_var(obs, &o.mean, &o.var, self.clip, EPS, out),
            None => {
                for (y, &x) in out.iter_mut().zip(obs) {
                    *y = x as f32;
                }
            }
        }
    }

    /// A training step's reward: updates the return statistics, then normalises it;
    /// `done` resets the running return afterwards (as SB3, after normalising).
    pub fn reward(&mut self, r: f64, done: bool) -> f64 {
        let out = match &mut self.ret {
            Some(ret) => {
                self.returns = self.returns * self.gamma + r;
                ret.update(&[self.returns]);
                (r / (ret.var[0] + EPS).sqrt()).clamp(-self.clip, self.clip)
            }
            None => r,
        };
        if done {
            self.returns = 0.0;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_statistics_match_the_batch_formulas() {
        let xs = [[1.0, -2.0], [3.0, 0.5], [-1.5, 4.0], [0.25, 1.0]];
        let mut r = RunningMeanStd::new(2);
        for x in &xs {
            r.update(x);
        }
        // With the 1e-4 prior of mean 0 and variance 1, as SB3: the exact mixture.
        let c0 = 1e-4;
        for j in 0..2 {
            let n = xs.len() as f64;
            let s: f64 = xs.iter().map(|x| x[j]).sum();
            let mean = s / (n + c0);
            let ss: f64 = xs.iter().map(|x| (x[j] - mean).powi(2)).sum();
            let var = (ss + c0 * (1.0 + mean * mean)) / (n + c0);
            assert!((r.mean[j] - mean).abs() < 1e-12, "{} vs {mean}", r.mean[j]);
            assert!((r.var[j] - var).abs() < 1e-12, "{} vs {var}", r.var[j]);
        }
    }

    #[test]
    fn rewards_are_scaled_by_the_return_std_and_reset_at_episode_ends() {
        let mut n = VecNormalize::new(1, false, true, 0.9, 10.0);
        let a = n.reward(1.0, false);
        assert!((n.returns - 1.0).abs() < 1e-15);
        let b = n.reward(2.0, true);
        assert_eq!(n.returns, 0.0);
        let var = n.ret.as_ref().unwrap().var[0];
        assert!((b - 2.0 / (var + EPS).sqrt()).abs() < 1e-12 && a > 0.0);
    }
}
