//! The PPO learner: the actor (any architecture, its outputs the means of a Gaussian), one
//! state-independent log-std per joint, the value network, and the update of a rollout in
//! the order Stable-Baselines3 2.9 runs it (`ppo/ppo.py`, `PPO.train`): `n_epochs` passes, each
//! over a fresh permutation in minibatches; per minibatch the advantages normalised, the
//! loss `clipped surrogate + ent_coef * (-entropy) + vf_coef * (returns - V)^2`, gradients
//! scaled to `max_grad_norm` jointly, one Adam step (torch's, ε 1e-5) of everything.
//!
//! The value network is the baseline MLP (two ReLU layers of `value_width`) over the
//! normalised observation, whatever the actor: the paper's question is about the policy's
//! architecture, so, as DDPG's critic is one network for every actor, PPO's value function is
//! one network for every actor too, and SB3's own separate `vf=[256, 256]` is that network.

use rand::Rng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use super::PpoConfig;
use crate::nn::{Actor, ActorWorkspace, Adam, ValueNet, ValueWorkspace};

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// Parameters and optimiser state: everything of the learner a checkpoint must hold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PpoState {
    /// The actor's parameters (its outputs: the Gaussian's means).
    pub actor: Vec<f32>,
    /// One log-std per joint, independent of the state.
    pub log_std: Vec<f32>,
    /// The value network's parameters.
    pub value: Vec<f32>,
    /// Optimisers (Adam is element-wise: three are SB3's one over all parameters).
    pub actor_adam: Adam,
    /// Of the log-stds.
    pub log_std_adam: Adam,
    /// Of the value network.
    pub value_adam: Adam,
}

/// One rollout, ready for the update: observations as the networks saw them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// Normalised observations, `n x obs_dim`.
    pub obs: Vec<f32>,
    /// Actions drawn (before clipping to the robot's bound), `n x act_dim`.
    pub actions: Vec<f32>,
    /// Their log-probabilities under the policy that drew them.
    pub log_probs: Vec<f64>,
    /// (Normalised) rewards, the time-limit bootstrap included.
    pub rewards: Vec<f64>,
    /// Whether each observation began an episode.
    pub episode_starts: Vec<bool>,
    /// V of each observation when it was drawn.
    pub values: Vec<f64>,
}

impl Rollout {
    /// Steps held.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }
    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// GAE(lambda) advantages and returns of `r` (SB3's `compute_returns_and_advantage`), given
/// the value of the observation after its last step and whether that one begins an episode.
pub fn gae(
    r: &Rollout,
    last_value: f64,
    last_start: bool,
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = r.len();
    let mut adv = vec![0.0; n];
    let mut last = 0.0;
    for t in (0..n).rev() {
        let (next_value, next_non_terminal) = if t + 1 == n {
            (last_value, if last_start { 0.0 } else { 1.0 })
        } else {
            (
                r.values[t + 1],
                if r.episode_starts[t + 1] { 0.0 } else { 1.0 },
            )
        };
        let delta = r.rewards[t] + gamma * next_value * next_non_terminal - r.values[t];
        last = delta + gamma * lambda * next_non_terminal * last;
        adv[t] = last;
    }
    let ret = adv.iter().zip(&r.values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// What one update (a rollout's epochs) measured, averaged over its minibatches.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PpoStats {
    /// Clipped surrogate loss.
    pub policy_loss: f64,
    /// mean (returns - V)^2.
    pub value_loss: f64,
    /// mean V on the minibatches.
    pub value_mean: f64,
    /// Minibatches.
    pub minibatches: usize,
}

/// Networks, state and buffers of the update.
pub struct PpoLearner {
    /// The actor (means).
    pub actor: Actor,
    /// The value network.
    pub value: ValueNet,
    /// Parameters and optimisers.
    pub state: PpoState,
    cfg: PpoConfig,
    actor_ws: ActorWorkspace,
    value_ws: ValueWorkspace,
    actor_grads: Vec<f32>,
    log_std_grads: Vec<f32>,
    value_grads: Vec<f32>,
}

impl PpoLearner {
    /// Builds the learner around initial parameters (log-stds at `log_std_init`).
    pub fn new(
        actor: Actor,
        value: ValueNet,
        actor_params: Vec<f32>,
        value_params: Vec<f32>,
        cfg: &PpoConfig,
    ) -> Self {
        let a = actor.act_dim();
        let (lr, eps) = (cfg.learning_rate, cfg.adam_eps);
        let state = PpoState {
            actor_adam: Adam::with_eps(actor_params.len(), lr, eps),
            log_std_adam: Adam::with_eps(a, lr, eps),
            value_adam: Adam::with_eps(value_params.len(), lr, eps),
            log_std: vec![cfg.log_std_init as f32; a],
            actor: actor_params,
            value: value_params,
        };
        Self::from_state(actor, value, state, cfg)
    }

    /// Rebuilds the learner from checkpointed state.
    pub fn from_state(actor: Actor, value: ValueNet, state: PpoState, cfg: &PpoConfig) -> Self {
        let b = cfg.batch_size;
        PpoLearner {
            actor_ws: actor.workspace(b),
            value_ws: value.workspace(b),
            actor_grads: vec![0.0; actor.num_params()],
            log_std_grads: vec![0.0; actor.act_dim()],
            value_grads: vec![0.0; value.num_params()],
            cfg: cfg.clone(),
            actor,
            value,
            state,
        }
    }

    /// The Gaussian's standard deviation, averaged over the action dimensions (SB3's
    /// `train/std`): the training policy's exploration, which the records keep per epoch.
    pub fn action_std(&self) -> f64 {
        let s = &self.state.log_std;
        s.iter().map(|&l| f64::from(l).exp()).sum::<f64>() / s.len().max(1) as f64
    }

    /// The Gaussian's log-density of `action` given `mean` (one row) and the log-stds.
    pub fn log_prob(mean: &[f32], log_std: &[f32], action: &[f32]) -> f64 {
        mean.iter()
            .zip(log_std)
            .zip(action)
            .map(|((&m, &ls), &a)| {
                let z = (f64::from(a) - f64::from(m)) / f64::from(ls).exp();
                -0.5 * z * z - f64::from(ls) - HALF_LN_2PI
            })
            .sum()
    }

    /// PPO's update of one rollout with its advantages and returns; minibatch order from `rng`.
    pub fn update(
        &mut self,
        r: &Rollout,
        adv: &[f64],
        ret: &[f64],
        rng: &mut impl Rng,
    ) -> PpoStats {
        let n = r.len();
        let (d, a) = (self.actor.obs_dim(), self.actor.act_dim());
        let m_max = self.cfg.batch_size;
        let mut stats = PpoStats::default();
        let mut idx: Vec<usize> = (0..n).collect();
        let (mut obs, mut act) = (Vec::with_capacity(m_max * d), Vec::with_capacity(m_max * a));
        let mut d_mean = vec![0.0f32; m_max * a];
        let mut d_v = vec![0.0f32; m_max];
        for _ in 0..self.cfg.n_epochs {
            idx.shuffle(rng);
            for chunk in idx.chunks(m_max) {
                let m = chunk.len();
                obs.clear();
                act.clear();
                for &i in chunk {
                    obs.extend_from_slice(&r.obs[i * d..(i + 1) * d]);
                    act.extend_from_slice(&r.actions[i * a..(i + 1) * a]);
                }
                // Advantages normalised within the minibatch (torch's unbiased std).
                let mut mb_adv: Vec<f64> = chunk.iter().map(|&i| adv[i]).collect();
                if m > 1 {
                    let mean = mb_adv.iter().sum::<f64>() / m as f64;
                    let var =
                        mb_adv.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1) as f64;
                    let sd = var.sqrt() + 1e-8;
                    for x in &mut mb_adv {
                        *x = (*x - mean) / sd;
                    }
                }
                let s = self.minibatch(
                    &obs,
                    &act,
                    chunk,
                    r,
                    &mb_adv,
                    ret,
                    &mut d_mean[..m * a],
                    &mut d_v[..m],
                );
                stats.policy_loss += s.0;
                stats.value_loss += s.1;
                stats.value_mean += s.2;
                stats.minibatches += 1;
            }
        }
        let k = stats.minibatches.max(1) as f64;
        stats.policy_loss /= k;
        stats.value_loss /= k;
        stats.value_mean /= k;
        stats
    }

    /// One minibatch: losses, gradients, clipping, Adam. Returns (policy loss, value loss,
    /// mean V).
    #[allow(clippy::too_many_arguments)]
    fn minibatch(
        &mut self,
        obs: &[f32],
        act: &[f32],
        chunk: &[usize],
        r: &Rollout,
        adv: &[f64],
        ret: &[f64],
        d_mean: &mut [f32],
        d_v: &mut [f32],
    ) -> (f64, f64, f64) {
        let m = chunk.len();
        let mf = m as f64;
        let clip = self.cfg.clip_range;
        let st = &self.state;
        let means = self.actor.forward(&st.actor, obs, m, &mut self.actor_ws);
        let means64: Vec<f64> = means.iter().map(|&x| f64::from(x)).collect();
        let act64: Vec<f64> = act.iter().map(|&x| f64::from(x)).collect();
        let log_std64: Vec<f64> = st.log_std.iter().map(|&x| f64::from(x)).collect();
        let old: Vec<f64> = chunk.iter().map(|&i| r.log_probs[i]).collect();
        let sg = surrogate(
            &means64,
            &log_std64,
            &act64,
            &old,
            adv,
            clip,
            self.cfg.ent_coef,
        );
        let policy_loss = sg.loss;
        for (o, g) in d_mean.iter_mut().zip(&sg.d_means) {
            *o = *g as f32;
        }
        for (o, g) in self.log_std_grads.iter_mut().zip(&sg.d_log_std) {
            *o = *g as f32;
        }
        self.actor.backward(
            &st.actor,
            obs,
            &mut self.actor_ws,
            d_mean,
            &mut self.actor_grads,
        );
        // The value loss: vf_coef * mean (R - V)^2.
        let v = self.value.forward(&st.value, obs, m, &mut self.value_ws);
        let (mut value_loss, mut value_mean) = (0.0, 0.0);
        for (k, &i) in chunk.iter().enumerate() {
            let e = f64::from(v[k]) - ret[i];
            value_loss += e * e / mf;
            value_mean += f64::from(v[k]) / mf;
            d_v[k] = (self.cfg.vf_coef * 2.0 * e / mf) as f32;
        }
        self.value.backward(
            &st.value,
            &mut self.value_ws,
            d_v,
            Some(&mut self.value_grads),
            None,
        );
        // torch.nn.utils.clip_grad_norm_ over every parameter at once.
        let norm = self
            .actor_grads
            .iter()
            .chain(&self.log_std_grads)
            .chain(&self.value_grads)
            .map(|&g| f64::from(g) * f64::from(g))
            .sum::<f64>()
            .sqrt();
        let coef = (self.cfg.max_grad_norm / (norm + 1e-6)).min(1.0) as f32;
        // Slice by slice, not through a chained iterator: each loop vectorises (the chain's
        // scalar loop was ~7 % of a PPO run), and an elementwise product has the same bits
        // in any order. A coefficient of 1 changes nothing and is skipped.
        if coef != 1.0 {
            for grads in [
                &mut self.actor_grads[..],
                &mut self.log_std_grads[..],
                &mut self.value_grads[..],
            ] {
                for g in grads {
                    *g *= coef;
                }
            }
        }
        let s = &mut self.state;
        s.actor_adam.step_torch(&mut s.actor, &self.actor_grads);
        s.log_std_adam
            .step_torch(&mut s.log_std, &self.log_std_grads);
        s.value_adam.step_torch(&mut s.value, &self.value_grads);
        (policy_loss, value_loss, value_mean)
    }
}

/// The policy's part of the loss on a minibatch and its gradient to the means and log-stds.
#[derive(Clone, Debug)]
pub struct Surrogate {
    /// `-mean(min(A r, A clip(r))) - ent_coef * mean(entropy)`; the entropy term is reported
    /// in the gradient only (its value does not depend on the data).
    pub loss: f64,
    /// dL/d(means), `m x act_dim`.
    pub d_means: Vec<f64>,
    /// dL/d(log-stds).
    pub d_log_std: Vec<f64>,
}

/// PPO's clipped surrogate with the entropy bonus, for `m` rows of `means`, `actions` and the
/// drawing policy's `old_log_probs`, normalised advantages `adv`: the loss and its gradient.
/// A function of plain numbers, so that its gradient is checked by finite differences apart
/// from the networks (whose own backward passes are).
pub fn surrogate(
    means: &[f64],
    log_std: &[f64],
    actions: &[f64],
    old_log_probs: &[f64],
    adv: &[f64],
    clip: f64,
    ent_coef: f64,
) -> Surrogate {
    let a = log_std.len();
    let m = adv.len();
    let mf = m as f64;
    let std: Vec<f64> = log_std.iter().map(|l| l.exp()).collect();
    let mut out = Surrogate {
        loss: 0.0,
        d_means: vec![0.0; m * a],
        d_log_std: vec![0.0; a],
    };
    for k in 0..m {
        let (mu, x) = (&means[k * a..(k + 1) * a], &actions[k * a..(k + 1) * a]);
        let lp: f64 = (0..a)
            .map(|j| {
                let z = (x[j] - mu[j]) / std[j];
                -0.5 * z * z - log_std[j] - HALF_LN_2PI
            })
            .sum();
        let ratio = (lp - old_log_probs[k]).exp();
        let clipped = ratio.clamp(1.0 - clip, 1.0 + clip);
        out.loss -= (adv[k] * ratio).min(adv[k] * clipped) / mf;
        // torch's min and clamp: the unclipped term's gradient, unless the ratio is past the
        // clip on the side where the clipped term is the smaller (clamp's gradient is 0).
        let outside = (adv[k] > 0.0 && ratio > 1.0 + clip) || (adv[k] < 0.0 && ratio < 1.0 - clip);
        let d_lp = if outside { 0.0 } else { -adv[k] * ratio / mf };
        for j in 0..a {
            let z = (x[j] - mu[j]) / std[j];
            out.d_means[k * a + j] = d_lp * z / std[j];
            out.d_log_std[j] += d_lp * (z * z - 1.0);
        }
    }
    // entropy = sum_j (log_std_j + 0.5 + 0.5 ln 2 pi) per row: -ent_coef * its mean.
    for g in &mut out.d_log_std {
        *g -= ent_coef;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surrogate_gradient_matches_finite_differences() {
        // Rows inside the clip, past it on either side with either sign of advantage.
        let (m, a) = (6, 3);
        let mut seed = 11u64;
        let mut u = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let means: Vec<f64> = (0..m * a).map(|_| 0.5 * u()).collect();
        let log_std: Vec<f64> = (0..a).map(|_| -0.5 + 0.3 * u()).collect();
        let actions: Vec<f64> = (0..m * a).map(|_| u()).collect();
        let adv: Vec<f64> = (0..m)
            .map(|k| {
                if k % 2 == 0 {
                    1.0 + u().abs()
                } else {
                    -1.0 - u().abs()
                }
            })
            .collect();
        let lp0 = |k: usize| -> f64 {
            (0..a)
                .map(|j| {
                    let z = (actions[k * a + j] - means[k * a + j]) / log_std[j].exp();
                    -0.5 * z * z - log_std[j] - HALF_LN_2PI
                })
                .sum()
        };
        // Old log-probs so that ratios are 1 (inside), e^0.5 and e^-0.5 (outside a 0.2 clip).
        let shifts = [0.0, 0.0, 0.5, -0.5, -0.5, 0.5];
        let old: Vec<f64> = (0..m).map(|k| lp0(k) - shifts[k]).collect();
        let (clip, ent) = (0.2, 0.01);
        let g = surrogate(&means, &log_std, &actions, &old, &adv, clip, ent);
        // The full loss, entropy term included, for the differences.
        let loss = |mu: &[f64], ls: &[f64]| {
            surrogate(mu, ls, &actions, &old, &adv, clip, ent).loss
                - ent * ls.iter().map(|l| l + 0.5 + HALF_LN_2PI).sum::<f64>()
        };
        let h = 1e-6;
        for i in 0..means.len() {
            let (mut p, mut q) = (means.clone(), means.clone());
            p[i] += h;
            q[i] -= h;
            let fd = (loss(&p, &log_std) - loss(&q, &log_std)) / (2.0 * h);
            assert!(
                (fd - g.d_means[i]).abs() < 1e-8 * (1.0 + fd.abs()),
                "mean {i}: fd {fd} vs {}",
                g.d_means[i]
            );
        }
        for j in 0..a {
            let (mut p, mut q) = (log_std.clone(), log_std.clone());
            p[j] += h;
            q[j] -= h;
            let fd = (loss(&means, &p) - loss(&means, &q)) / (2.0 * h);
            assert!(
                (fd - g.d_log_std[j]).abs() < 1e-8 * (1.0 + fd.abs()),
                "log_std {j}: fd {fd} vs {}",
                g.d_log_std[j]
            );
        }
        // The rows past the clip on the clipped side have no gradient.
        assert!(g.d_means[2 * a..3 * a].iter().all(|&x| x == 0.0));
        assert!(g.d_means[a..2 * a].iter().any(|&x| x != 0.0));
    }

    #[test]
    fn gae_matches_the_recursion_by_hand() {
        // Three steps, an episode starting at step 2: the bootstrap stops there.
        let r = Rollout {
            rewards: vec![1.0, 2.0, 3.0],
            values: vec![0.5, 0.25, -1.0],
            episode_starts: vec![false, false, true],
            ..Rollout::default()
        };
        let (g, l) = (0.9, 0.8);
        let (adv, ret) = gae(&r, 4.0, false, g, l);
        let d2 = 3.0 + g * 4.0 - -1.0;
        let d1 = 2.0 + 0.0 - 0.25; // step 2 starts an episode: no V(s_2)
        let d0 = 1.0 + g * 0.25 - 0.5;
        let a2 = d2;
        let a1 = d1;
        let a0 = d0 + g * l * a1;
        for (x, y) in adv.iter().zip([a0, a1, a2]) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
        assert!((ret[0] - (a0 + 0.5)).abs() < 1e-12);
        // The observation after the last step begins an episode: no bootstrap.
        let (adv, _) = gae(&r, 4.0, true, g, l);
        assert!((adv[2] - (3.0 + 1.0)).abs() < 1e-12);
    }

    #[test]
    fn log_prob_is_the_diagonal_gaussian_density() {
        let (m, ls, x) = ([0.3f32, -1.0], [-0.5f32, 0.2], [0.1f32, 0.4]);
        let mut want = 0.0;
        for j in 0..2 {
            let s = f64::from(ls[j]).exp();
            let z = (f64::from(x[j]) - f64::from(m[j])) / s;
            want += ((-0.5 * z * z).exp() / (s * (2.0 * std::f64::consts::PI).sqrt())).ln();
        }
        assert!((PpoLearner::log_prob(&m, &ls, &x) - want).abs() < 1e-12);
    }
}
