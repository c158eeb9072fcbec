//! Every hyperparameter of a SAC run, with the defaults of the reference it is checked against.
//!
//! Defaults: rl-baselines3-zoo's `hyperparams/sac.yml`, "Mujoco Envs" block (HalfCheetah-v4,
//! Ant-v4, Walker2d-v4; rl-zoo 2.9.0a2, commit 22e3ff2): Stable-Baselines3's SAC defaults
//! (SB3 2.9, `sac/sac.py`) with `learning_starts: 10000`. The parts SB3 fixes in code (log-std
//! clamp, tanh correction) are constants of [`super::squashed`]. Pure data: every field is part
//! of a SAC cell's identity.

use serde::{Deserialize, Serialize};

/// The SAC hyperparameters and schedule of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// Adam learning rate of actor, critics and entropy coefficient (3e-4).
    pub learning_rate: f64,
    /// Replay capacity in transitions (1e6).
    pub buffer_size: usize,
    /// Env steps of uniformly random actions before training starts (rl-zoo: 10000).
    pub learning_starts: usize,
    /// Minibatch size (256).
    pub batch_size: usize,
    /// Soft target update rate of the critics (0.005).
    pub tau: f64,
    /// Discount factor (0.99).
    pub gamma: f64,
    /// Gradient steps after each env step, once training has started (1).
    pub gradient_steps: usize,
    /// Initial entropy coefficient; learned towards `target_entropy` (SB3 `ent_coef="auto"`
    /// starts at 1.0).
    pub initial_ent_coef: f64,
    /// Target entropy per action dimension, times act_dim (SB3 "auto": -1, so -|A|).
    pub target_entropy_per_dim: f64,
    /// Commander (and baseline) hidden width (SB3 `net_arch=[256, 256]`).
    pub actor_width: usize,
    /// Both critics' hidden widths (256, 256).
    pub critic_width: usize,
    /// Number of critics, the minimum of whose targets is used (2).
    pub n_critics: usize,
    /// Layer norm in the hidden layers (SB3: none).
    pub layer_norm: bool,
    /// Epsilon of that layer norm, if on.
    pub layer_norm_eps: f64,
    /// Store time-limit ends as terminal (SB3 does not: `handle_timeout_termination`).
    pub timeout_terminal: bool,
    /// Environment steps per epoch: one evaluation each (1000, as the study's).
    pub steps_per_epoch: usize,
    /// Deterministic evaluation episodes after each epoch (5).
    pub eval_episodes: usize,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            learning_rate: 3e-4,
            buffer_size: 1_000_000,
            learning_starts: 10_000,
            batch_size: 256,
            tau: 0.005,
            gamma: 0.99,
            gradient_steps: 1,
            initial_ent_coef: 1.0,
            target_entropy_per_dim: -1.0,
            actor_width: 256,
            critic_width: 256,
            n_critics: 2,
            layer_norm: false,
            layer_norm_eps: 1e-5,
            timeout_terminal: false,
            steps_per_epoch: 1000,
            eval_episodes: 5,
        }
    }
}

impl SacConfig {
    /// The problem with these values, if any (named by field), for the spec layer to report.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let positive = [
            ("buffer_size", self.buffer_size),
            ("batch_size", self.batch_size),
            ("actor_width", self.actor_width),
            ("critic_width", self.critic_width),
            ("n_critics", self.n_critics),
            ("steps_per_epoch", self.steps_per_epoch),
            ("eval_episodes", self.eval_episodes),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err((name, "must be at least 1".into()));
            }
        }
        for (name, v, lo, hi) in [("tau", self.tau, 0.0, 1.0), ("gamma", self.gamma, 0.0, 1.0)] {
            if !(lo..=hi).contains(&v) {
                return Err((name, format!("must lie in [{lo}, {hi}], got {v}")));
            }
        }
        if !(self.learning_rate > 0.0 && self.initial_ent_coef > 0.0) {
            return Err((
                "learning_rate",
                "learning_rate and initial_ent_coef must be positive".into(),
            ));
        }
        Ok(())
    }
}
