//! `Humanoid-v2` (gym 0.10.5 `humanoid.py`): 3D biped.
//!
//! - obs (376): `qpos[2:]`, `qvel`, `cinert`, `cvel`, `qfrc_actuator`, `cfrc_ext` (world body
//!   included, as in v2 and gymnasium v4).
//! - reward: `forward = 0.25 * (x_after - x_before) / model.opt.timestep` on the mass centre
//!   `sum(body_mass * xipos) / sum(body_mass)` (v2's weight over the MuJoCo timestep, which is
//!   v4's 1.25 over dt), `ctrl = -0.1 * sum(data.ctrl^2)`,
//!   `impact = -min(0.5e-6 * sum(cfrc_ext^2), 10)`, `survive = 5`.
//! - terminated when `qpos[2] < 1` or `qpos[2] > 2`.
//! - reset: `qpos0 + U(-0.01, 0.01)`, velocities `U(-0.01, 0.01)`; frame skip 5 (dt 0.015).
//!
//! `data.ctrl` is the action as written: MuJoCo 3.17 clamps to `ctrlrange` only when it
//! computes the actuator force and leaves `data.ctrl` unchanged (checked with the Python
//! bindings), so an out-of-range action is charged unclamped, as in gym.
//! Like Ant's `xpos`, `xipos` is left by `mj_step` at its last RK4 stage; the mass centre is
//! carried across checkpoints. MuJoCo 3's contact model differs from 1.5's, so the impact
//! cost (and everything downstream of contacts) cannot match 2018 numbers exactly.
use super::mujoco::Sim;
use super::robot::{BodyPart, RobotDef};
use super::task::{EnvRng, RewardTerms, RobotEntry, Unhealthy};
use super::task::{Task, make_terms, qpos0_plus_uniform, sum_sq, uniform_velocities};

/// Reward term names, in gym's order.
pub const TERMS: &[&str] = &["forward", "ctrl", "impact", "survive"];

/// The Humanoid rules, with the total mass.
#[derive(Debug)]
pub(crate) struct Humanoid {
    mass: f64,
}

impl Humanoid {
    /// Sums the body masses once.
    pub(crate) fn new(sim: &Sim) -> Humanoid {
        Humanoid {
            mass: sim.model().body_mass().iter().sum(),
        }
    }
}

impl Task for Humanoid {
    fn reset_noise(&self, sim: &Sim, rng: &mut EnvRng, qpos: &mut [f64], qvel: &mut [f64]) {
        qpos0_plus_uniform(sim, rng, 0.01, qpos);
        uniform_velocities(rng, 0.01, qvel);
    }

    fn x_position(&self, sim: &Sim) -> f64 {
        let xipos = sim.data().xipos();
        let mx = sim
            .model()
            .body_mass()
            .iter()
            .zip(xipos)
            .fold(0.0, |s, (m, x)| s + m * x[0]);
        mx / self.mass
    }

    fn reward(&self, sim: &Sim, _action: &[f64], x_before: f64, x_after: f64) -> RewardTerms {
        let d = sim.data();
        let forward = 0.25 * (x_after - x_before) / sim.timestep();
        let ctrl = -(0.1 * sum_sq(d.ctrl().iter().copied()));
        let impact = -((0.5e-6 * sum_sq(d.cfrc_ext().iter().flatten().copied())).min(10.0));
        make_terms(TERMS, &[forward, ctrl, impact, 5.0])
    }

    fn unhealthy(&self, sim: &Sim) -> Option<Unhealthy> {
        let z = sim.data().qpos()[2];
        // gym's `qpos[2] < 1.0 or qpos[2] > 2.0`, which (unlike a range test) keeps going on NaN.
        #[allow(clippy::manual_range_contains)]
        let done = z < 1.0 || z > 2.0;
        done.then_some(Unhealthy::Outside {
            quantity: "torso height qpos[2]",
            value: z,
            range: "[1.0, 2.0]",
        })
    }

    fn observe(&self, sim: &Sim, obs: &mut [f64]) {
        let d = sim.data();
        let parts: [&[f64]; 6] = [
            &d.qpos()[2..],
            d.qvel(),
            d.cinert().as_flattened(),
            d.cvel().as_flattened(),
            d.qfrc_actuator(),
            d.cfrc_ext().as_flattened(),
        ];
        let mut at = 0;
        for p in parts {
            obs[at..at + p.len()].copy_from_slice(p);
            at += p.len();
        }
    }
}

/// Humanoid's facts and rules: its line of the robot catalogue (`env/catalogue.rs`).
pub(super) const ROBOT: RobotEntry = RobotEntry {
    def: RobotDef {
        id: "Humanoid-v2",
        model_file: "humanoid.xml",
        obs_dim: 376,
        act_dim: 17,
        action_high: 0.4,
        frame_skip: 5,
        reads_contact_forces: true,
        actuator_names: &[
            "abdomen_y",
            "abdomen_z",
            "abdomen_x",
            "right_hip_x",
            "right_hip_z",
            "right_hip_y",
            "right_knee",
            "left_hip_x",
            "left_hip_z",
            "left_hip_y",
            "left_knee",
            "right_shoulder1",
            "right_shoulder2",
            "right_elbow",
            "left_shoulder1",
            "left_shoulder2",
            "left_elbow",
        ],
        parts: &[
            BodyPart {
                name: "abdomen",
                groups: &[&[0, 1, 2]],
                width: 16,
            },
            BodyPart {
                name: "hip-knee",
                groups: &[&[3, 4, 5, 6], &[7, 8, 9, 10]],
                width: 32,
            },
            BodyPart {
                name: "arm",
                groups: &[&[11, 12, 13], &[14, 15, 16]],
                width: 24,
            },
        ],
        // The abdomen drives both halves.
        mirrored_parts: Some(&[BodyPart {
            name: "body-half",
            groups: &[
                &[0, 1, 2, 3, 4, 5, 6, 11, 12, 13],
                &[0, 1, 2, 7, 8, 9, 10, 14, 15, 16],
            ],
            width: 64,
        }]),
        obs_dim_of,
        reference_rate: 450.0,
    },
    task: |sim| Ok(Box::new(Humanoid::new(sim))),
};

/// The observation's length: `qpos[2:]`, `qvel`, `cinert`, `cvel`, `qfrc_actuator`,
/// `cfrc_ext`.
fn obs_dim_of(nq: usize, nv: usize, nbody: usize) -> usize {
    nq - 2 + nv + 10 * nbody + 6 * nbody + nv + 6 * nbody
}
