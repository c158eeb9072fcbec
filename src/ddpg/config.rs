//! Every hyperparameter of a DDPG run, with the defaults the original runs used
//! (`ddpg-spec.md` §1), and the named options that correct the original code's quirks.
//!
//! This struct is pure data: the spec layer fills it from TOML and hashes its canonical form,
//! so every field here is part of a cell's identity.

use serde::{Deserialize, Serialize};

/// When the perturbed (behaviour) actor is re-drawn from the actor plus noise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseRefresh {
    /// Only at the start and at each training-episode end (the original code, quirk §13.7).
    EpisodeEnd,
    /// Also at the start of every rollout cycle (a correction: the behaviour policy follows
    /// the learner within long episodes).
    Cycle,
}

/// Adaptive parameter-space noise (`AdaptiveParamNoiseSpec` in the original).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParamNoiseConfig {
    /// Initial sigma of the weight perturbation (original 0.2; the paper text says 0.1).
    pub initial_sigma: f64,
    /// Target action-space distance delta (original 0.2; paper text 0.1).
    pub desired_distance: f64,
    /// Multiplicative adaptation factor (1.01).
    pub adoption_coefficient: f64,
    /// Adapt sigma before every train step whose index within the cycle is a multiple of this.
    pub adaptation_interval: usize,
    /// When the behaviour actor is re-perturbed.
    pub refresh: NoiseRefresh,
}

impl Default for ParamNoiseConfig {
    fn default() -> Self {
        ParamNoiseConfig {
            initial_sigma: 0.2,
            desired_distance: 0.2,
            adoption_coefficient: 1.01,
            adaptation_interval: 50,
            refresh: NoiseRefresh::EpisodeEnd,
        }
    }
}

/// The DDPG hyperparameters, schedule and quirk switches of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdpgConfig {
    /// Discount factor (original 0.995; `main.py`'s unused default is 0.99).
    pub gamma: f64,
    /// Soft target update rate, applied after every gradient step (0.01).
    pub tau: f64,
    /// Minibatch size (128).
    pub batch_size: usize,
    /// Actor Adam learning rate (1e-4).
    pub actor_lr: f64,
    /// Critic Adam learning rate (1e-3).
    pub critic_lr: f64,
    /// Critic L2 coefficient on Dense kernels, as 0.01 * sum(0.5 * ||W||^2).
    pub critic_l2: f64,
    /// Regularise the critic's output kernel too (the original does, by a name-filter bug).
    pub critic_l2_output: bool,
    /// Reward multiplier before storage (1.0).
    pub reward_scale: f64,
    /// Layer norm in every hidden layer of actor and critic.
    pub layer_norm: bool,
    /// Epsilon inside the layer norm's square root (TF: 1e-12; matters for 2-unit bottlenecks).
    pub layer_norm_eps: f64,
    /// Commander (and baseline) hidden width (128).
    pub actor_width: usize,
    /// Critic hidden width (64, both layers).
    pub critic_width: usize,
    /// Running mean/std normalisation of observations.
    pub normalize_observations: bool,
    /// Normalised observations are clipped to [-obs_clip, obs_clip] (5).
    pub obs_clip: f64,
    /// Return normalisation; a no-op in the original runs (§5.3), so off by default.
    pub normalize_returns: bool,
    /// Replay capacity in transitions (1e6).
    pub memory_limit: usize,
    /// Store time-limit ends as terminal, cutting the bootstrap (the original does, §13.2).
    pub timeout_terminal: bool,
    /// Environment steps per rollout cycle (50).
    pub rollout_steps: usize,
    /// Cycles per epoch (20; one epoch = 1000 env steps).
    pub cycles_per_epoch: usize,
    /// Gradient steps after each cycle (25 main setting; 50 and 100 in the original too).
    pub train_steps: usize,
    /// Noise-free evaluation episodes after each epoch (5).
    pub eval_episodes: usize,
    /// Exploration.
    pub param_noise: ParamNoiseConfig,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        DdpgConfig {
            gamma: 0.995,
            tau: 0.01,
            batch_size: 128,
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            critic_l2: 1e-2,
            critic_l2_output: true,
            reward_scale: 1.0,
            layer_norm: true,
            layer_norm_eps: 1e-12,
            actor_width: 128,
            critic_width: 64,
            normalize_observations: true,
            obs_clip: 5.0,
            normalize_returns: false,
            memory_limit: 1_000_000,
            timeout_terminal: true,
            rollout_steps: 50,
            cycles_per_epoch: 20,
            train_steps: 25,
            eval_episodes: 5,
            param_noise: ParamNoiseConfig::default(),
        }
    }
}

impl DdpgConfig {
    /// Environment steps per epoch (rollout_steps x cycles_per_epoch = 1000 by default).
    pub fn steps_per_epoch(&self) -> usize {
        self.rollout_steps * self.cycles_per_epoch
    }
}
