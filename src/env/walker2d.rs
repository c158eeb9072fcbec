//! `Walker2d-v2` (gym 0.10.5 `walker2d.py`): planar biped.
//!
//! - obs (17): `qpos[1:]`, `clip(qvel, -10, 10)`.
//! - reward: `forward = (x_after - x_before) / dt` on `qpos[0]`, `survive = 1`,
//!   `ctrl = -1e-3 * sum(a^2)`, summed in that order as gym does.
//! - terminated unless `0.8 < qpos[1] < 2` and `-1 < qpos[2] < 1`.
//! - reset: `qpos0 + U(-0.005, 0.005)`, velocities `U(-0.005, 0.005)`; frame skip 4 (dt 0.008).
//!
//! The model is gymnasium's local-coordinate conversion of the 2018 file (MuJoCo 3 dropped
//! global coordinates); gymnasium's `Walker2d-v4` defines the same observation and reward.
use super::mujoco::Sim;
use super::robot::{PLANAR_LEGS, RobotDef, planar_obs};
use super::task::{EnvRng, RewardTerms, RobotEntry, Unhealthy};
use super::task::{
    Task, forward_velocity, make_terms, qpos0_plus_uniform, sum_sq, uniform_velocities,
};

/// Reward term names, in gym's order.
pub const TERMS: &[&str] = &["forward", "survive", "ctrl"];

/// The Walker2d rules.
#[derive(Debug)]
pub(crate) struct Walker2d;

impl Task for Walker2d {
    fn reset_noise(&self, sim: &Sim, rng: &mut EnvRng, qpos: &mut [f64], qvel: &mut [f64]) {
        qpos0_plus_uniform(sim, rng, 0.005, qpos);
        uniform_velocities(rng, 0.005, qvel);
    }

    fn x_position(&self, sim: &Sim) -> f64 {
        sim.data().qpos()[0]
    }

    fn reward(&self, sim: &Sim, action: &[f64], x_before: f64, x_after: f64) -> RewardTerms {
        let forward = forward_velocity(sim, x_before, x_after);
        let ctrl = -(1e-3 * sum_sq(action.iter().copied()));
        make_terms(TERMS, &[forward, 1.0, ctrl])
    }

    fn unhealthy(&self, sim: &Sim) -> Option<Unhealthy> {
        let q = sim.data().qpos();
        let (height, ang) = (q[1], q[2]);
        // gym's `height > 0.8 and height < 2.0 and ang > -1.0 and ang < 1.0`: NaN fails it.
        if !(height > 0.8 && height < 2.0) {
            Some(Unhealthy::Outside {
                quantity: "torso height qpos[1]",
                value: height,
                range: "(0.8, 2.0)",
            })
        } else if !(ang > -1.0 && ang < 1.0) {
            Some(Unhealthy::Outside {
                quantity: "torso angle qpos[2]",
                value: ang,
                range: "(-1.0, 1.0)",
            })
        } else {
            None
        }
    }

    fn observe(&self, sim: &Sim, obs: &mut [f64]) {
        let d = sim.data();
        let (pos, vel) = obs.split_at_mut(d.qpos().len() - 1);
        pos.copy_from_slice(&d.qpos()[1..]);
        for (o, v) in vel.iter_mut().zip(d.qvel()) {
            *o = v.clamp(-10.0, 10.0);
        }
    }
}

/// Walker2d's facts and rules: its line of the robot catalogue (`env/catalogue.rs`).
pub(super) const ROBOT: RobotEntry = RobotEntry {
    def: RobotDef {
        id: "Walker2d-v2",
        model_file: "walker2d.xml",
        obs_dim: 17,
        act_dim: 6,
        action_high: 1.0,
        frame_skip: 4,
        reads_contact_forces: false,
        actuator_names: &[
            "thigh_joint",
            "leg_joint",
            "foot_joint",
            "thigh_left_joint",
            "leg_left_joint",
            "foot_left_joint",
        ],
        parts: PLANAR_LEGS,
        mirrored_parts: None,
        obs_dim_of: planar_obs,
        reference_rate: 1500.0,
    },
    task: |_| Ok(Box::new(Walker2d)),
};
