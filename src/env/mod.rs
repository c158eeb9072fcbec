//! The MuJoCo robots with gym v2 semantics, behind a small [`Env`] interface.
//!
//! `env` knows nothing of agents or experiments: it loads a model, resets from a seeded RNG
//! and steps with an action in the actuators' control range.
pub mod ant;
pub mod half_cheetah;
pub mod humanoid;
mod mujoco;
mod physics;
mod robot;
mod robot_env;
mod task;
pub mod walker2d;

#[cfg(test)]
mod tests;

pub use mujoco::{MUJOCO_VERSION, Sim, TIME_LIMIT, assets_dir, mujoco_version};
pub use physics::{CapsuleInertia, ContactMargins, Physics};
pub use robot::{BodyPart, ROBOTS, Robot, RobotDef};
pub use robot_env::{RobotEnv, make_env, make_env_with};

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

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

/// What one env step reports besides the observation (written into the caller's buffer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// The reward, the sum of `terms`.
    pub reward: f64,
    /// The reward split into its named terms.
    pub terms: RewardTerms,
    /// The task's own termination (a fall); never set by the time limit.
    pub terminated: bool,
    /// The 1000-step time limit was reached (and `terminated` is false).
    pub truncated: bool,
}

/// Everything needed to continue an env bit-identically after a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvState {
    /// MuJoCo's full physics state (`mj_getState` with `mjSTATE_INTEGRATION`, warm-start
    /// included), followed by one value the task carries between steps (the x position its
    /// forward reward differentiates: for Ant and Humanoid read from `xpos`/`xipos`, which the
    /// state does not determine).
    pub physics: Vec<f64>,
    /// Steps since the last reset (for the time limit).
    pub elapsed_steps: usize,
}

/// A reinforcement-learning environment over one robot.
pub trait Env: Send {
    /// Which robot this is.
    fn robot(&self) -> Robot;
    /// Observation dimension.
    fn obs_dim(&self) -> usize;
    /// Action dimension.
    fn act_dim(&self) -> usize;
    /// Resets to the initial state plus the robot's reset noise drawn from `rng`, and writes
    /// the first observation into `obs` (length `obs_dim`).
    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f64]);
    /// Applies `action` (in the control range, length `act_dim`) for `frame_skip` MuJoCo steps
    /// and writes the next observation into `obs`.
    fn step(&mut self, action: &[f64], obs: &mut [f64]) -> StepOutcome;
    /// Snapshot for checkpoints.
    fn save_state(&self) -> EnvState;
    /// Restores a snapshot taken by [`Env::save_state`] on the same model.
    fn restore_state(&mut self, state: &EnvState) -> Result<(), EnvError>;
}

/// Errors loading or driving an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The MJCF file is missing or MuJoCo rejected it.
    #[error("cannot load model {path}: {reason}")]
    Model {
        /// The model file.
        path: std::path::PathBuf,
        /// MuJoCo's message.
        reason: String,
    },
    /// The model's actuators do not match the robot's grouping table.
    #[error("model {path} does not fit {robot}: {reason}")]
    Mismatch {
        /// The model file.
        path: std::path::PathBuf,
        /// The robot it was loaded for.
        robot: Robot,
        /// What differs.
        reason: String,
    },
    /// A checkpointed state of the wrong size.
    #[error("env state does not fit {robot}: {reason}")]
    State {
        /// The robot.
        robot: Robot,
        /// What differs.
        reason: String,
    },
}
