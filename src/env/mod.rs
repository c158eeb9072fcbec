//! The MuJoCo robots with gym v2 semantics, behind a small [`Env`] interface.
//!
//! `env` knows nothing of agents or experiments: it loads a model, resets from a seeded RNG
//! and steps with an action in the actuators' control range.
pub mod ant;
mod catalogue;
mod error;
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

pub use catalogue::Robot;
pub use error::EnvError;
pub use mujoco::{MUJOCO_VERSION, Sim, TIME_LIMIT, assets_dir, mujoco_version};
pub use physics::{CapsuleInertia, ContactMargins, Physics};
pub use robot::{BodyPart, RobotDef};
pub use robot_env::{RobotEnv, make_env, make_env_with};
pub use task::{EnvRng, RewardTerms};

use serde::{Deserialize, Serialize};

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
