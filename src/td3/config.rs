//! Every hyperparameter of a TD3 run, with the defaults of the reference it is checked against.
//!
//! Defaults: rl-baselines3-zoo's `hyperparams/td3.yml`, "Mujoco Envs" block (`HalfCheetah-v4:
//! &mujoco-defaults`, shared by Ant-v4, Hopper-v4, Walker2d-v4 and Humanoid-v4; rl-zoo 2.9.0a2,
//! commit 22e3ff2): `n_timesteps 1e6, learning_starts 10000, noise_type normal, noise_std 0.1,
//! train_freq 1, gradient_steps 1, learning_rate 1e-3, batch_size 256, policy_kwargs
//! dict(net_arch=[400, 300])`; the rest are Stable-Baselines3's TD3 defaults (SB3 2.9.0a4,
//! commit e05d2db, `td3/td3.py` `TD3.__init__`: `buffer_size 1_000_000, tau 0.005, gamma
//! 0.99, policy_delay 2, target_policy_noise 0.2, target_noise_clip 0.5`; `td3/policies.py`
//! `TD3Policy`: `n_critics 2`, separate actor and critic networks of `net_arch`). rl-zoo's
//! `n_timesteps` is a budget, which is not part of a cell (a spec's `epochs`). Pure data: every
//! field is part of a TD3 cell's identity.

use serde::{Deserialize, Serialize};

/// The TD3 hyperparameters and schedule of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// Adam learning rate of actor and critics (rl-zoo: 1e-3).
    pub learning_rate: f64,
    /// Replay capacity in transitions (1e6).
    pub buffer_size: usize,
    /// Env steps of uniformly random actions (plus the action noise) before training starts
    /// (rl-zoo: 10000).
    pub learning_starts: usize,
    /// Minibatch size (256).
    pub batch_size: usize,
    /// Soft target update rate of the actor's and critics' targets (0.005).
    pub tau: f64,
    /// Discount factor (0.99).
    pub gamma: f64,
    /// Gradient steps (critic updates) after each env step, once training has started (1).
    pub gradient_steps: usize,
    /// The actor and the targets are updated once every this many critic updates (2).
    pub policy_delay: usize,
    /// Std of the Gaussian noise added to the target actor's actions (target policy
    /// smoothing; 0.2, in the actor's [-1, 1] units).
    pub target_policy_noise: f64,
    /// That noise is clipped to +-this (0.5).
    pub target_noise_clip: f64,
    /// Std of the Gaussian exploration noise added to every training action, in the actor's
    /// [-1, 1] units (rl-zoo `noise_type: normal, noise_std: 0.1`; SB3 adds it to the scaled
    /// action and clips to [-1, 1]).
    pub action_noise_std: f64,
    /// The commander's (and baseline's) hidden widths: its i-th layer is the i-th of these,
    /// the last repeated if it has more (SB3 `net_arch=[400, 300]`; the baseline's two layers
    /// are its whole MLP, a one-layer commander is 400 wide).
    pub actor_widths: Vec<usize>,
    /// Every critic's hidden widths (SB3 `net_arch=[400, 300]`).
    pub critic_widths: Vec<usize>,
    /// Number of critics, the minimum of whose targets is used (2).
    pub n_critics: usize,
    /// Store time-limit ends as terminal (SB3 does not: `handle_timeout_termination`).
    pub timeout_terminal: bool,
    /// Environment steps per epoch: one evaluation each (1000, as the study's).
    pub steps_per_epoch: usize,
    /// Deterministic evaluation episodes after each epoch (5).
    pub eval_episodes: usize,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            learning_rate: 1e-3,
            buffer_size: 1_000_000,
            learning_starts: 10_000,
            batch_size: 256,
            tau: 0.005,
            gamma: 0.99,
            gradient_steps: 1,
            policy_delay: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
            action_noise_std: 0.1,
            actor_widths: vec![400, 300],
            critic_widths: vec![400, 300],
            n_critics: 2,
            timeout_terminal: false,
            steps_per_epoch: 1000,
            eval_episodes: 5,
        }
    }
}

impl Td3Config {
    /// The problem with these values, if any (named by field), for the spec layer to report.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let positive = [
            ("buffer_size", self.buffer_size),
            ("batch_size", self.batch_size),
            ("gradient_steps", self.gradient_steps),
            ("policy_delay", self.policy_delay),
            ("n_critics", self.n_critics),
            ("steps_per_epoch", self.steps_per_epoch),
            ("eval_episodes", self.eval_episodes),
        ];
        for (name, v) in positive {
            if v == 0 {
                return Err((name, "must be at least 1".into()));
            }
        }
        for (name, widths) in [
            ("actor_widths", &self.actor_widths),
            ("critic_widths", &self.critic_widths),
        ] {
            if widths.is_empty() || widths.contains(&0) {
                return Err((
                    name,
                    format!("must be a non-empty list of positive widths, got {widths:?}"),
                ));
            }
        }
        for (name, v) in [("tau", self.tau), ("gamma", self.gamma)] {
            if !(0.0..=1.0).contains(&v) {
                return Err((name, format!("must lie in [0, 1], got {v}")));
            }
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return Err((
                "learning_rate",
                format!("must be a finite number > 0, got {}", self.learning_rate),
            ));
        }
        for (name, v) in [
            ("target_policy_noise", self.target_policy_noise),
            ("target_noise_clip", self.target_noise_clip),
            ("action_noise_std", self.action_noise_std),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err((name, format!("must be a finite number >= 0, got {v}")));
            }
        }
        Ok(())
    }

    /// The commander's layer widths for a commander of `layers` hidden layers: the i-th of
    /// [`Td3Config::actor_widths`], the last repeated.
    pub fn commander_widths(&self, layers: usize) -> Vec<usize> {
        (0..layers)
            .map(|i| self.actor_widths[i.min(self.actor_widths.len() - 1)])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_rl_zoos_mujoco_block_and_sb3s_td3_defaults() {
        let c = Td3Config::default();
        // rl-zoo 2.9.0a2 hyperparams/td3.yml, HalfCheetah-v4 (&mujoco-defaults).
        assert_eq!(c.learning_starts, 10_000);
        assert_eq!(c.action_noise_std, 0.1);
        assert_eq!(c.gradient_steps, 1);
        assert_eq!(c.learning_rate, 1e-3);
        assert_eq!(c.batch_size, 256);
        assert_eq!(c.actor_widths, [400, 300]);
        assert_eq!(c.critic_widths, [400, 300]);
        // SB3 2.9 td3/td3.py TD3.__init__ and td3/policies.py TD3Policy.
        assert_eq!(c.buffer_size, 1_000_000);
        assert_eq!(c.tau, 0.005);
        assert_eq!(c.gamma, 0.99);
        assert_eq!(c.policy_delay, 2);
        assert_eq!(c.target_policy_noise, 0.2);
        assert_eq!(c.target_noise_clip, 0.5);
        assert_eq!(c.n_critics, 2);
        // SB3's ReplayBuffer(handle_timeout_termination=True): time limits are not terminal.
        assert!(!c.timeout_terminal);
        assert_eq!(c.check(), Ok(()));
    }

    #[test]
    fn bad_values_are_named() {
        let bad = |f: fn(&mut Td3Config)| {
            let mut c = Td3Config::default();
            f(&mut c);
            c.check().unwrap_err().0
        };
        assert_eq!(bad(|c| c.policy_delay = 0), "policy_delay");
        assert_eq!(bad(|c| c.actor_widths.clear()), "actor_widths");
        assert_eq!(bad(|c| c.critic_widths = vec![400, 0]), "critic_widths");
        assert_eq!(bad(|c| c.tau = 1.5), "tau");
        assert_eq!(bad(|c| c.learning_rate = 0.0), "learning_rate");
        assert_eq!(bad(|c| c.target_noise_clip = -0.1), "target_noise_clip");
        assert_eq!(bad(|c| c.action_noise_std = f64::NAN), "action_noise_std");
    }

    #[test]
    fn commander_layers_take_the_widths_in_order_the_last_repeated() {
        let c = Td3Config::default();
        assert_eq!(c.commander_widths(2), [400, 300]);
        assert_eq!(c.commander_widths(1), [400]);
        assert_eq!(c.commander_widths(0), Vec::<usize>::new());
        assert_eq!(c.commander_widths(3), [400, 300, 300]);
    }
}
