//! Which algorithm a cell trains with, and its hyperparameters: `algorithm = "ddpg" | "sac" |
//! "ppo" | "td3"` at a spec's top level (default `ddpg`), the `[hyperparameters]` tables then being that
//! algorithm's config. In a cell's canonical form the config sits under the algorithm's name
//! (`"ddpg": {...}`, `"sac": {...}`), so a DDPG cell's form, and hash, is what it was before
//! there was a choice.
//!
//! This is the one place that lists the algorithms: each variant's config, and the trainer
//! that runs it ([`Algorithm::with_agent`]). The grid, store, analysis and benchmarks go
//! through it and name no algorithm's module; adding one is a folder and a variant here.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::ddpg::{DdpgConfig, Trainer};
use crate::ppo::{PpoConfig, PpoTrainer};
use crate::run::{Agent, Diagnostic, WithAgent};
use crate::sac::{SacConfig, SacTrainer};
use crate::td3::{Td3Config, Td3Trainer};

/// The algorithm of a cell, with every hyperparameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// DDPG with adaptive parameter noise, as the original authors ran it.
    Ddpg(DdpgConfig),
    /// Soft Actor-Critic, as Stable-Baselines3 runs it (rl-zoo defaults).
    Sac(SacConfig),
    /// Proximal Policy Optimisation, as Stable-Baselines3 runs it (rl-zoo defaults).
    Ppo(PpoConfig),
    /// TD3, as Stable-Baselines3 runs it (rl-zoo defaults).
    Td3(Td3Config),
}

/// A spec that names no `algorithm` trains DDPG, the paper's.
impl Default for Algorithm {
    fn default() -> Self {
        Algorithm::Ddpg(DdpgConfig::default())
    }
}

/// The names `algorithm` accepts.
pub const ALGORITHMS: [&str; 4] = ["ddpg", "sac", "ppo", "td3"];

impl Algorithm {
    /// Its name, as a spec writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Algorithm::Ddpg(_) => "ddpg",
            Algorithm::Sac(_) => "sac",
            Algorithm::Ppo(_) => "ppo",
            Algorithm::Td3(_) => "td3",
        }
    }
    /// Does `work` with this algorithm's trainer and config: the map from an algorithm to
    /// the trainer that runs it.
    pub fn with_agent<W: WithAgent>(&self, work: W) -> W::Output {
        match self {
            Algorithm::Ddpg(c) => work.with::<Trainer>(c),
            Algorithm::Sac(c) => work.with::<SacTrainer>(c),
            Algorithm::Ppo(c) => work.with::<PpoTrainer>(c),
            Algorithm::Td3(c) => work.with::<Td3Trainer>(c),
        }
    }
    /// Every algorithm's own diagnostic columns of the record, in records-file order (DDPG's,
    /// SAC's, PPO's, TD3's): the columns a records file and the report's frame have between the
    /// common ones and `wall_s`.
    pub fn diagnostics() -> impl Iterator<Item = &'static Diagnostic> {
        [
            <Trainer as Agent>::DIAGNOSTICS,
            <SacTrainer as Agent>::DIAGNOSTICS,
            <PpoTrainer as Agent>::DIAGNOSTICS,
            <Td3Trainer as Agent>::DIAGNOSTICS,
        ]
        .into_iter()
        .flatten()
    }
    /// The diagnostic column `name`, whichever algorithm declares it.
    pub fn diagnostic(name: &str) -> Option<&'static Diagnostic> {
        Self::diagnostics().find(|d| d.name == name)
    }
    /// The DDPG config, for what only DDPG has (parameter noise, the original runs).
    pub fn ddpg(&self) -> Option<&DdpgConfig> {
        match self {
            Algorithm::Ddpg(c) => Some(c),
            Algorithm::Sac(_) | Algorithm::Ppo(_) | Algorithm::Td3(_) => None,
        }
    }
    /// Env steps between evaluations (one epoch).
    pub fn steps_per_epoch(&self) -> usize {
        match self {
            Algorithm::Ddpg(c) => c.steps_per_epoch(),
            Algorithm::Sac(c) => c.steps_per_epoch,
            Algorithm::Ppo(c) => c.steps_per_epoch,
            Algorithm::Td3(c) => c.steps_per_epoch,
        }
    }
    /// Replay capacity in transitions: how much of a run's log a checkpoint must keep.
    pub fn replay_capacity(&self) -> usize {
        match self {
            Algorithm::Ddpg(c) => c.memory_limit,
            Algorithm::Sac(c) => c.buffer_size,
            Algorithm::Ppo(_) => 0,
            Algorithm::Td3(c) => c.buffer_size,
        }
    }
    /// Gradient steps per 1000 env steps: the cost figure estimates and labels use.
    pub fn updates_per_kilostep(&self) -> usize {
        match self {
            Algorithm::Ddpg(c) => c.train_steps * c.cycles_per_epoch * 1000 / c.steps_per_epoch(),
            Algorithm::Sac(c) => c.gradient_steps * 1000,
            Algorithm::Ppo(c) => c.n_epochs * c.n_steps.div_ceil(c.batch_size) * 1000 / c.n_steps,
            Algorithm::Td3(c) => c.gradient_steps * 1000,
        }
    }
    /// Evaluation episodes per epoch.
    pub fn eval_episodes(&self) -> usize {
        match self {
            Algorithm::Ddpg(c) => c.eval_episodes,
            Algorithm::Sac(c) => c.eval_episodes,
            Algorithm::Ppo(c) => c.eval_episodes,
            Algorithm::Td3(c) => c.eval_episodes,
        }
    }
    /// The same with `n` evaluation episodes per epoch (0: none, as the training benchmark
    /// times it).
    pub fn with_eval_episodes(mut self, n: usize) -> Self {
        match &mut self {
            Algorithm::Ddpg(c) => c.eval_episodes = n,
            Algorithm::Sac(c) => c.eval_episodes = n,
            Algorithm::Ppo(c) => c.eval_episodes = n,
            Algorithm::Td3(c) => c.eval_episodes = n,
        }
        self
    }
}

/// What the spec layer needs of an algorithm's config to read, layer and check it.
pub(crate) trait Hyper: Serialize + DeserializeOwned + Default + Clone {
    /// A problem with one layer's values: (field path, problem).
    fn check(&self) -> Result<(), (&'static str, String)>;
    /// A problem between fields of a cell's merged config: (fields involved, problem).
    fn check_cross(&self) -> Result<(), (&'static [&'static str], String)> {
        Ok(())
    }
    /// The commander's (and baseline's) width, which the actor layout is built with.
    fn actor_width(&self) -> usize;
    /// Into the cell's algorithm.
    fn into_algorithm(self) -> Algorithm;
}

impl Hyper for DdpgConfig {
    fn check(&self) -> Result<(), (&'static str, String)> {
        check_ddpg(self)
    }
    fn check_cross(&self) -> Result<(), (&'static [&'static str], String)> {
        check_ddpg_cross(self)
    }
    fn actor_width(&self) -> usize {
        self.actor_width
    }
    fn into_algorithm(self) -> Algorithm {
        Algorithm::Ddpg(self)
    }
}

impl Hyper for PpoConfig {
    fn check(&self) -> Result<(), (&'static str, String)> {
        PpoConfig::check(self)
    }
    fn actor_width(&self) -> usize {
        self.actor_width
    }
    fn into_algorithm(self) -> Algorithm {
        Algorithm::Ppo(self)
    }
}

impl Hyper for SacConfig {
    fn check(&self) -> Result<(), (&'static str, String)> {
        SacConfig::check(self)
    }
    fn check_cross(&self) -> Result<(), (&'static [&'static str], String)> {
        if self.batch_size > self.buffer_size {
            return Err((
                &["batch_size", "buffer_size"],
                format!(
                    "batch_size {} exceeds buffer_size {}",
                    self.batch_size, self.buffer_size
                ),
            ));
        }
        Ok(())
    }
    fn actor_width(&self) -> usize {
        self.actor_width
    }
    fn into_algorithm(self) -> Algorithm {
        Algorithm::Sac(self)
    }
}

impl Hyper for Td3Config {
    fn check(&self) -> Result<(), (&'static str, String)> {
        Td3Config::check(self)
    }
    fn check_cross(&self) -> Result<(), (&'static [&'static str], String)> {
        if self.batch_size > self.buffer_size {
            return Err((
                &["batch_size", "buffer_size"],
                format!(
                    "batch_size {} exceeds buffer_size {}",
                    self.batch_size, self.buffer_size
                ),
            ));
        }
        Ok(())
    }
    /// The first commander width: the layout's fit depends on the form alone, and the
    /// trainer gives a commander's further layers the further widths.
    fn actor_width(&self) -> usize {
        self.actor_widths[0]
    }
    fn into_algorithm(self) -> Algorithm {
        Algorithm::Td3(self)
    }
}

/// Checks every field of one layer's config; defaults are valid, so a failure is always a
/// value the user wrote in that layer. Returns (field path, problem).
pub(crate) fn check_ddpg(c: &DdpgConfig) -> Result<(), (&'static str, String)> {
    fn unit(name: &'static str, x: f64) -> Result<(), (&'static str, String)> {
        if x > 0.0 && x <= 1.0 {
            Ok(())
        } else {
            Err((name, format!("must be in (0, 1], got {x}")))
        }
    }
    fn positive(name: &'static str, x: f64) -> Result<(), (&'static str, String)> {
        if x > 0.0 && x.is_finite() {
            Ok(())
        } else {
            Err((name, format!("must be a finite number > 0, got {x}")))
        }
    }
    fn non_negative(name: &'static str, x: f64) -> Result<(), (&'static str, String)> {
        if x >= 0.0 && x.is_finite() {
            Ok(())
        } else {
            Err((name, format!("must be a finite number >= 0, got {x}")))
        }
    }
    fn at_least_one(name: &'static str, n: usize) -> Result<(), (&'static str, String)> {
        if n >= 1 {
            Ok(())
        } else {
            Err((name, "must be at least 1, got 0".to_string()))
        }
    }
    unit("gamma", c.gamma)?;
    unit("tau", c.tau)?;
    at_least_one("batch_size", c.batch_size)?;
    positive("actor_lr", c.actor_lr)?;
    positive("critic_lr", c.critic_lr)?;
    non_negative("critic_l2", c.critic_l2)?;
    positive("reward_scale", c.reward_scale)?;
    positive("layer_norm_eps", c.layer_norm_eps)?;
    at_least_one("actor_width", c.actor_width)?;
    at_least_one("critic_width", c.critic_width)?;
    positive("obs_clip", c.obs_clip)?;
    at_least_one("memory_limit", c.memory_limit)?;
    at_least_one("rollout_steps", c.rollout_steps)?;
    at_least_one("cycles_per_epoch", c.cycles_per_epoch)?;
    at_least_one("train_steps", c.train_steps)?;
    at_least_one("eval_episodes", c.eval_episodes)?;
    let p = &c.param_noise;
    positive("param_noise.initial_sigma", p.initial_sigma)?;
    positive("param_noise.desired_distance", p.desired_distance)?;
    if !(p.adoption_coefficient > 1.0 && p.adoption_coefficient.is_finite()) {
        return Err((
            "param_noise.adoption_coefficient",
            format!(
                "must be a finite number > 1 (sigma is multiplied or divided by it), got {}",
                p.adoption_coefficient
            ),
        ));
    }
    at_least_one("param_noise.adaptation_interval", p.adaptation_interval)?;
    Ok(())
}

/// Checks between fields, on a cell's merged config. Returns (fields involved, problem).
pub(crate) fn check_ddpg_cross(c: &DdpgConfig) -> Result<(), (&'static [&'static str], String)> {
    if c.batch_size > c.memory_limit {
        return Err((
            &["batch_size", "memory_limit"],
            format!(
                "batch_size {} exceeds memory_limit {}: a batch could never be drawn",
                c.batch_size, c.memory_limit
            ),
        ));
    }
    Ok(())
}
