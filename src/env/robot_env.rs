//! [`RobotEnv`]: one robot's gym v2 task ([`Task`]) over the shared [`Sim`], with the time
//! limit and checkpoints.
use std::path::Path;

use rand::Rng;

use super::mujoco::{Sim, TIME_LIMIT, assets_dir};
use super::physics::Physics;
use super::task::Task;
use super::{Env, EnvError, EnvRng, EnvState, Robot, StepOutcome};

/// A robot's v2 environment on a MuJoCo model.
#[derive(Debug)]
pub struct RobotEnv {
    robot: Robot,
    sim: Sim,
    task: Box<dyn Task>,
    /// [`Task::x_position`] after the last reset or step. For Ant and Humanoid it is read from
    /// `xpos`/`xipos`, which `mj_step` leaves at an intermediate stage of its last step and which
    /// cannot be recomputed from the state, so it is carried and checkpointed.
    x_before: f64,
    elapsed: usize,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

/// Builds `robot`'s env on `model` (default `assets_dir()/robot.model_file()`).
pub fn make_env(robot: Robot, model: Option<&Path>) -> Result<RobotEnv, EnvError> {
    make_env_with(robot, model, &Physics::default())
}

/// [`make_env`] with the model-level `physics` options of a cell.
pub fn make_env_with(
    robot: Robot,
    model: Option<&Path>,
    physics: &Physics,
) -> Result<RobotEnv, EnvError> {
    let path = model.map_or_else(|| assets_dir().join(robot.model_file()), Path::to_path_buf);
    let sim = Sim::load_with(robot.def(), &path, physics)?;
    let task = robot.task(&sim).map_err(|reason| EnvError::Mismatch {
        path: path.clone(),
        robot: robot.id(),
        reason,
    })?;
    let (nq, nv) = (sim.data().qpos().len(), sim.data().qvel().len());
    let x_before = task.x_position(&sim);
    Ok(RobotEnv {
        robot,
        sim,
        task,
        x_before,
        elapsed: 0,
        qpos: vec![0.0; nq],
        qvel: vec![0.0; nv],
    })
}

impl RobotEnv {
    /// The simulation (model and data) underneath.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Current joint positions.
    pub fn qpos(&self) -> &[f64] {
        self.sim.data().qpos()
    }

    /// Current joint velocities.
    pub fn qvel(&self) -> &[f64] {
        self.sim.data().qvel()
    }

    /// Fills `action` with uniform draws from each actuator's control range.
    pub fn random_action(&self, rng: &mut impl Rng, action: &mut [f64]) {
        for (a, [lo, hi]) in action.iter_mut().zip(self.sim.model().actuator_ctrlrange()) {
            *a = lo + (hi - lo) * rng.random::<f64>();
        }
    }

    /// Steps since the last reset.
    pub fn elapsed_steps(&self) -> usize {
        self.elapsed
    }

    /// Why the task terminates in the current state (the quantity, its value and the healthy
    /// range), `None` where it does not: what `wsrl play --explain` says of an episode that
    /// ended before the time limit.
    pub fn end_reason(&self) -> Option<String> {
        self.task.unhealthy(&self.sim).map(|u| u.to_string())
    }

    /// Resets to exactly `qpos`/`qvel` instead of the reset noise (`mj_resetData`, then gym's
    /// `set_state`), and writes the first observation.
    pub fn reset_to(
        &mut self,
        qpos: &[f64],
        qvel: &[f64],
        obs: &mut [f64],
    ) -> Result<(), EnvError> {
        let (nq, nv) = (self.qpos.len(), self.qvel.len());
        if qpos.len() != nq || qvel.len() != nv {
            return Err(EnvError::State {
                robot: self.robot.id(),
                reason: format!(
                    "initial state has {} qpos and {} qvel values, the model needs {nq} and {nv}",
                    qpos.len(),
                    qvel.len()
                ),
            });
        }
        self.sim.reset_data();
        self.sim.set_qpos_qvel(qpos, qvel);
        self.start(obs);
        Ok(())
    }

    fn start(&mut self, obs: &mut [f64]) {
        self.x_before = self.task.x_position(&self.sim);
        self.elapsed = 0;
        self.task.observe(&self.sim, obs);
    }
}

impl Env for RobotEnv {
    fn robot(&self) -> Robot {
        self.robot
    }

    fn obs_dim(&self) -> usize {
        self.robot.obs_dim()
    }

    fn act_dim(&self) -> usize {
        self.robot.act_dim()
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f64]) {
        self.sim.reset_data();
        self.task
            .reset_noise(&self.sim, rng, &mut self.qpos, &mut self.qvel);
        self.sim.set_qpos_qvel(&self.qpos, &self.qvel);
        self.start(obs);
    }

    fn step(&mut self, action: &[f64], obs: &mut [f64]) -> StepOutcome {
        self.sim.do_simulation(action);
        let x_after = self.task.x_position(&self.sim);
        let terms = self.task.reward(&self.sim, action, self.x_before, x_after);
        let terminated = self.task.unhealthy(&self.sim).is_some();
        self.x_before = x_after;
        self.task.observe(&self.sim, obs);
        self.elapsed += 1;
        let n = terms.names.len();
        let reward = terms.values[1..n]
            .iter()
            .fold(terms.values[0], |s, v| s + v);
        StepOutcome {
            reward,
            terms,
            terminated,
            truncated: !terminated && self.elapsed >= TIME_LIMIT,
        }
    }

    fn save_state(&self) -> EnvState {
        let mut physics = Vec::with_capacity(self.sim.physics_len() + 1);
        self.sim.save_physics(&mut physics);
        physics.push(self.x_before);
        EnvState {
            physics,
            elapsed_steps: self.elapsed,
        }
    }

    fn restore_state(&mut self, state: &EnvState) -> Result<(), EnvError> {
        let want = self.sim.physics_len() + 1;
        if state.physics.len() != want {
            return Err(EnvError::State {
                robot: self.robot.id(),
                reason: format!(
                    "physics state has {} values, {want} expected",
                    state.physics.len()
                ),
            });
        }
        let (physics, x_before) = state.physics.split_at(want - 1);
        self.sim.restore_physics(physics)?;
        self.x_before = x_before[0];
        self.elapsed = state.elapsed_steps;
        Ok(())
    }
}
