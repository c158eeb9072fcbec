//! `Ant-v2` (gym 0.10.5 `ant.py`): four-legged walker.
//!
//! - obs (111): `qpos[2:]`, `qvel`, `clip(cfrc_ext, -1, 1)` (14 bodies x 6).
//! - reward: `forward = (x_after - x_before) / dt` on the torso's `xpos` (gym's
//!   `get_body_com`), `ctrl = -0.5 * sum(a^2)`, `contact = -0.5e-3 * sum(clip(cfrc_ext)^2)`,
//!   `survive = 1`.
//! - terminated unless qpos/qvel are finite and `0.2 <= qpos[2] <= 1`.
//! - reset: `qpos0 + U(-0.1, 0.1)`, `0.1 * N(0, 1)` velocities; frame skip 5 (dt 0.05).
//!
//! `xpos` is not recomputed after integration: after `mj_step` it holds the kinematics MuJoCo
//! last evaluated inside the step (this model integrates with RK4, so its last Runge-Kutta
//! stage), not those of the new `qpos`. The forward term uses it as gym did; the value is
//! carried across checkpoints. The contact forces need `mj_rnePostConstraint` (see
//! [`Sim::do_simulation`]); MuJoCo 3's contact model (soft, convex, different solver defaults)
//! is not MuJoCo 1.5's, so trajectories and contact costs cannot match 2018 numbers exactly.
use super::mujoco::Sim;
use super::robot::{BodyPart, RobotDef};
use super::task::{EnvRng, RewardTerms, RobotEntry, Unhealthy};
use super::task::{
    Task, forward_velocity, make_terms, normal_velocities, qpos0_plus_uniform, sum_sq,
};

/// Reward term names, in gym's order.
pub const TERMS: &[&str] = &["forward", "ctrl", "contact", "survive"];

/// The Ant rules, with the torso's body id.
#[derive(Debug)]
pub(crate) struct Ant {
    torso: usize,
}

impl Ant {
    /// Finds the torso body.
    pub(crate) fn new(sim: &Sim) -> Result<Ant, String> {
        let torso = sim.body_id("torso").ok_or("no body named 'torso'")?;
        Ok(Ant { torso })
    }
}

impl Task for Ant {
    fn reset_noise(&self, sim: &Sim, rng: &mut EnvRng, qpos: &mut [f64], qvel: &mut [f64]) {
        qpos0_plus_uniform(sim, rng, 0.1, qpos);
        normal_velocities(rng, 0.1, qvel);
    }

    fn x_position(&self, sim: &Sim) -> f64 {
        sim.data().xpos()[self.torso][0]
    }

    fn reward(&self, sim: &Sim, action: &[f64], x_before: f64, x_after: f64) -> RewardTerms {
        let forward = forward_velocity(sim, x_before, x_after);
        let ctrl = -(0.5 * sum_sq(action.iter().copied()));
        let clipped = sim
            .data()
            .cfrc_ext()
            .iter()
            .flatten()
            .map(|f| f.clamp(-1.0, 1.0));
        let contact = -(0.5 * 1e-3 * sum_sq(clipped));
        make_terms(TERMS, &[forward, ctrl, contact, 1.0])
    }

    fn unhealthy(&self, sim: &Sim) -> Option<Unhealthy> {
        let d = sim.data();
        let z = d.qpos()[2];
        if !d.qpos().iter().chain(d.qvel()).all(|v| v.is_finite()) {
            Some(Unhealthy::NotFinite)
        } else if !(0.2..=1.0).contains(&z) {
            Some(Unhealthy::Outside {
                quantity: "torso height qpos[2]",
                value: z,
                range: "[0.2, 1.0]",
            })
        } else {
            None
        }
    }

    fn observe(&self, sim: &Sim, obs: &mut [f64]) {
        let d = sim.data();
        let (pos, rest) = obs.split_at_mut(d.qpos().len() - 2);
        let (vel, frc) = rest.split_at_mut(d.qvel().len());
        pos.copy_from_slice(&d.qpos()[2..]);
        vel.copy_from_slice(d.qvel());
        for (o, f) in frc.iter_mut().zip(d.cfrc_ext().iter().flatten()) {
            *o = f.clamp(-1.0, 1.0);
        }
    }
}

/// Ant's facts and rules: its line of the robot catalogue (`env/catalogue.rs`).
pub(super) const ROBOT: RobotEntry = RobotEntry {
    def: RobotDef {
        id: "Ant-v2",
        model_file: "ant.xml",
        obs_dim: 111,
        act_dim: 8,
        action_high: 1.0,
        frame_skip: 5,
        reads_contact_forces: true,
        actuator_names: &[
            "hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3",
        ],
        parts: &[BodyPart {
            name: "leg",
            groups: &[&[0, 1], &[2, 3], &[4, 5], &[6, 7]],
            width: 32,
        }],
        mirrored_parts: None,
        obs_dim_of,
        reference_rate: 900.0,
    },
    task: |sim| Ok(Box::new(Ant::new(sim)?)),
};

/// The observation's length: `qpos[2:]`, `qvel`, and 6 clipped contact forces per body.
fn obs_dim_of(nq: usize, nv: usize, nbody: usize) -> usize {
    nq - 2 + nv + 6 * nbody
}
