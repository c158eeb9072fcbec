//! `HalfCheetah-v2` (gym 0.10.5 `half_cheetah.py`): run forward, no termination.
//!
//! - obs (17): `qpos[1:]`, `qvel`.
//! - reward: `forward = (x_after - x_before) / dt` on `qpos[0]`, `ctrl = -0.1 * sum(a^2)`.
//! - reset: `qpos0 + U(-0.1, 0.1)`, `0.1 * N(0, 1)` velocities; frame skip 5 (dt 0.05).
//!
//! gymnasium's `HalfCheetah-v4` defines the same observation and reward.
use super::mujoco::Sim;
use super::robot::{PLANAR_LEGS, RobotDef, planar_obs};
use super::task::{EnvRng, RewardTerms, RobotEntry};
use super::task::{
    Task, forward_velocity, make_terms, normal_velocities, qpos0_plus_uniform, sum_sq,
};

/// Reward term names, in gym's order.
pub const TERMS: &[&str] = &["forward", "ctrl"];

/// The HalfCheetah rules.
#[derive(Debug)]
pub(crate) struct HalfCheetah;

impl Task for HalfCheetah {
    fn reset_noise(&self, sim: &Sim, rng: &mut EnvRng, qpos: &mut [f64], qvel: &mut [f64]) {
        qpos0_plus_uniform(sim, rng, 0.1, qpos);
        normal_velocities(rng, 0.1, qvel);
    }

    fn x_position(&self, sim: &Sim) -> f64 {
        sim.data().qpos()[0]
    }

    fn reward(&self, sim: &Sim, action: &[f64], x_before: f64, x_after: f64) -> RewardTerms {
        let forward = forward_velocity(sim, x_before, x_after);
        let ctrl = -0.1 * sum_sq(action.iter().copied());
        make_terms(TERMS, &[forward, ctrl])
    }

    fn observe(&self, sim: &Sim, obs: &mut [f64]) {
        let d = sim.data();
        let (pos, vel) = obs.split_at_mut(d.qpos().len() - 1);
        pos.copy_from_slice(&d.qpos()[1..]);
        vel.copy_from_slice(d.qvel());
    }
}

/// HalfCheetah's facts and rules: its line of the robot catalogue (`env/catalogue.rs`).
pub(super) const ROBOT: RobotEntry = RobotEntry {
    def: RobotDef {
        id: "HalfCheetah-v2",
        model_file: "half_cheetah.xml",
        obs_dim: 17,
        act_dim: 6,
        action_high: 1.0,
        frame_skip: 5,
        reads_contact_forces: false,
        actuator_names: &["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"],
        parts: PLANAR_LEGS,
        mirrored_parts: None,
        obs_dim_of: planar_obs,
        reference_rate: 1500.0,
    },
    task: |_| Ok(Box::new(HalfCheetah)),
};
