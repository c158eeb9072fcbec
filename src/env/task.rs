//! What every robot's task shares: the [`Task`] trait a robot file implements and the numpy
//! draws and sums gym's v2 code is written in. Robot files use this; [`super::RobotEnv`] runs
//! a task, so neither needs the other.

use rand::Rng;
use rand_distr::StandardNormal;

use rand_chacha::ChaCha8Rng;

use super::mujoco::Sim;
use super::robot::RobotDef;

/// The random stream an env draws its reset noise from.
pub type EnvRng = ChaCha8Rng;

/// Named reward terms of one step (e.g. `forward`, `ctrl`, `contact`, `survive`), in the
/// robot's fixed order; their sum is the reward.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// Term names, fixed per robot.
    pub names: &'static [&'static str],
    /// Term values, `names.len()` of them used.
    pub values: [f64; 4],
}

impl RewardTerms {
    /// `(name, value)` pairs in order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        self.names.iter().copied().zip(self.values.iter().copied())
    }
}

/// A robot's line of the catalogue: its facts and how to set up its task on a loaded model
/// (`Err`: the model does not fit the task's rules). Each robot file defines its own.
pub(crate) struct RobotEntry {
    /// The facts.
    pub def: RobotDef,
    /// The task's rules on a model of this robot.
    pub task: fn(&Sim) -> Result<Box<dyn Task>, String>,
}

/// The rules of one v2 task (gym 0.10.5's `step`, `_get_obs`, `reset_model`), given the
/// shared simulation. Implemented once per robot file.
pub(crate) trait Task: Send + std::fmt::Debug {
    /// Draws the reset state: `qpos0` / zero velocity plus the task's noise, into the buffers.
    fn reset_noise(&self, sim: &Sim, rng: &mut EnvRng, qpos: &mut [f64], qvel: &mut [f64]);
    /// The x coordinate the forward reward differentiates, read from the current data.
    fn x_position(&self, sim: &Sim) -> f64;
    /// Reward terms after `do_simulation(action)`; `x_before` is [`Task::x_position`] before
    /// the step, `x_after` after it.
    fn reward(&self, sim: &Sim, action: &[f64], x_before: f64, x_after: f64) -> RewardTerms;
    /// Writes the observation (length `robot.obs_dim()`).
    fn observe(&self, sim: &Sim, obs: &mut [f64]);
    /// The health check gym's v2 `step` ends an episode by: `Some` (which quantity failed, its
    /// value and the healthy range) where the current state terminates it. One predicate for
    /// both the training path's `done` and what a replay says of an episode that ended early,
    /// so the two cannot drift apart. A task that never terminates (HalfCheetah) keeps the
    /// default.
    fn unhealthy(&self, _sim: &Sim) -> Option<Unhealthy> {
        None
    }
}

/// A failed health check, unformatted (the training path asks for one every step; only a
/// replay's explanation formats it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Unhealthy {
    /// A position or velocity is NaN or infinite.
    NotFinite,
    /// `quantity` has `value`, outside the healthy `range` (written as gym's check reads).
    Outside {
        /// The state coordinate, e.g. `torso height qpos[2]`.
        quantity: &'static str,
        /// Its value in the current state.
        value: f64,
        /// The healthy interval, e.g. `[0.2, 1.0]`.
        range: &'static str,
    },
}

impl std::fmt::Display for Unhealthy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Unhealthy::NotFinite => f.write_str("a position or velocity is not finite"),
            Unhealthy::Outside {
                quantity,
                value,
                range,
            } => write!(f, "{quantity} = {value:.3}, outside {range}"),
        }
    }
}

/// numpy's `uniform(low, high)`: `low + (high - low) * U[0, 1)`.
pub(crate) fn uniform(rng: &mut EnvRng, low: f64, high: f64) -> f64 {
    low + (high - low) * rng.random::<f64>()
}

/// A standard normal draw (numpy's `randn`).
pub(crate) fn normal(rng: &mut EnvRng) -> f64 {
    rng.sample(StandardNormal)
}

/// `sum(x^2)`, summed in index order.
pub(crate) fn sum_sq(x: impl IntoIterator<Item = f64>) -> f64 {
    x.into_iter().fold(0.0, |s, v| s + v * v)
}

/// Terms with their sum folded left to right, the order gym's reward expression adds them.
pub(crate) fn make_terms(names: &'static [&'static str], values: &[f64]) -> RewardTerms {
    let mut t = RewardTerms {
        names,
        values: [0.0; 4],
    };
    t.values[..values.len()].copy_from_slice(values);
    t
}

/// gym's reset noise on the positions: `qpos0 + U(-scale, scale)`, drawn in index order.
pub(crate) fn qpos0_plus_uniform(sim: &Sim, rng: &mut EnvRng, scale: f64, qpos: &mut [f64]) {
    for (q, q0) in qpos.iter_mut().zip(sim.model().qpos0()) {
        *q = q0 + uniform(rng, -scale, scale);
    }
}

/// Velocities `U(-scale, scale)`, drawn in index order (Walker2d, Humanoid).
pub(crate) fn uniform_velocities(rng: &mut EnvRng, scale: f64, qvel: &mut [f64]) {
    for v in qvel.iter_mut() {
        *v = uniform(rng, -scale, scale);
    }
}

/// Velocities `N(0, 1) * scale`, drawn in index order (HalfCheetah, Ant).
pub(crate) fn normal_velocities(rng: &mut EnvRng, scale: f64, qvel: &mut [f64]) {
    for v in qvel.iter_mut() {
        *v = normal(rng) * scale;
    }
}

/// The forward reward: the x coordinate's change over one env step, `(after - before) / dt`.
pub(crate) fn forward_velocity(sim: &Sim, x_before: f64, x_after: f64) -> f64 {
    (x_after - x_before) / sim.dt()
}
