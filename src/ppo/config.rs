//! Every hyperparameter of a PPO run, with the defaults of the reference it is checked against.
//!
//! Defaults: rl-baselines3-zoo's tuned `HalfCheetah-v4` block of `hyperparams/ppo.yml`
//! (rl-zoo 2.9.0a2, commit 22e3ff2) for Stable-Baselines3 2.9's PPO: `normalize: true` (obs and
//! reward, `VecNormalize` with the algorithm's gamma), one env, `n_steps` 512, batch 64,
//! gamma 0.98, lr 2.0633e-5, ent_coef 0.000401762, clip 0.1, 20 epochs, GAE lambda 0.92,
//! max_grad_norm 0.8, vf_coef 0.58096, and its policy: `log_std_init=-2, ortho_init=False,
//! activation_fn=ReLU, net_arch=dict(pi=[256, 256], vf=[256, 256])`. That policy is the one
//! whose layers our actors replace (ReLU, 256-wide commander); the file's other robots change
//! only the scalars (experiments/beyond/ sets them per robot). Pure data: every field is part
//! of a PPO cell's identity.

use serde::{Deserialize, Serialize};

/// The PPO hyperparameters and schedule of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Adam learning rate of policy, log-std and value network (one optimiser, as SB3).
    pub learning_rate: f64,
    /// Adam's epsilon (SB3's `ActorCriticPolicy` sets 1e-5).
    pub adam_eps: f64,
    /// Env steps per rollout, after which the policy is updated.
    pub n_steps: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Passes over each rollout.
    pub n_epochs: usize,
    /// Discount factor (also the reward normaliser's).
    pub gamma: f64,
    /// GAE lambda.
    pub gae_lambda: f64,
    /// Clip range of the probability ratio.
    pub clip_range: f64,
    /// Entropy bonus coefficient.
    pub ent_coef: f64,
    /// Value loss coefficient.
    pub vf_coef: f64,
    /// Gradients are scaled down to this global L2 norm.
    pub max_grad_norm: f64,
    /// Initial log-std of every joint (state-independent, learned).
    pub log_std_init: f64,
    /// Commander (and baseline) hidden width.
    pub actor_width: usize,
    /// Value network hidden widths (two layers).
    pub value_width: usize,
    /// Normalise observations by running mean and variance (VecNormalize's `norm_obs`).
    pub normalize_observations: bool,
    /// Normalise rewards by the running std of the discounted return (`norm_reward`).
    pub normalize_rewards: bool,
    /// Normalised observations and rewards are clipped to +-this (10).
    pub normalize_clip: f64,
    /// Environment steps per epoch: one evaluation each (1000, as the study's).
    pub steps_per_epoch: usize,
    /// Deterministic evaluation episodes after each epoch (5).
    pub eval_episodes: usize,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            learning_rate: 2.0633e-5,
            adam_eps: 1e-5,
            n_steps: 512,
            batch_size: 64,
            n_epochs: 20,
            gamma: 0.98,
            gae_lambda: 0.92,
            clip_range: 0.1,
            ent_coef: 0.000401762,
            vf_coef: 0.58096,
            max_grad_norm: 0.8,
            log_std_init: -2.0,
            actor_width: 256,
            value_width: 256,
            normalize_observations: true,
            normalize_rewards: true,
            normalize_clip: 10.0,
            steps_per_epoch: 1000,
            eval_episodes: 5,
        }
    }
}

impl PpoConfig {
    /// The problem with these values, if any (named by field), for the spec layer to report.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        for (name, v) in [
            ("n_steps", self.n_steps),
            ("batch_size", self.batch_size),
            ("n_epochs", self.n_epochs),
            ("actor_width", self.actor_width),
            ("value_width", self.value_width),
            ("steps_per_epoch", self.steps_per_epoch),
            ("eval_episodes", self.eval_episodes),
        ] {
            if v == 0 {
                return Err((name, "must be at least 1".into()));
            }
        }
        for (name, v) in [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return Err((name, format!("must lie in [0, 1], got {v}")));
            }
        }
        for (name, v) in [
            ("learning_rate", self.learning_rate),
            ("adam_eps", self.adam_eps),
            ("clip_range", self.clip_range),
            ("max_grad_norm", self.max_grad_norm),
            ("normalize_clip", self.normalize_clip),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err((name, format!("must be a finite number > 0, got {v}")));
            }
        }
        for (name, v) in [("ent_coef", self.ent_coef), ("vf_coef", self.vf_coef)] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err((name, format!("must be a finite number >= 0, got {v}")));
            }
        }
        if !self.log_std_init.is_finite() {
            return Err(("log_std_init", "must be finite".into()));
        }
        Ok(())
    }
}
