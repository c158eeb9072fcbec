//! One episode of a trained policy, state by state: the positions the renderer poses the
//! model in, the return so far, and the joint angles of the robot's equal limbs.

use serde::Serialize;

use crate::env::{Physics, Robot};
use crate::run::{PlayError, TrainedPolicy};

/// An episode's states, one per env step (the reset state first).
#[derive(Clone, Debug)]
pub struct EpisodeTrace {
    /// The robot.
    pub robot: Robot,
    /// Seconds per env step (`timestep * frame_skip`).
    pub dt: f64,
    /// `qpos` after the reset and after each step.
    pub qpos: Vec<Vec<f64>>,
    /// The return so far at each state (0 at the reset).
    pub returns: Vec<f64>,
    /// Where each actuator's joint angle is in `qpos`.
    pub actuated: Vec<usize>,
    /// Whether the episode ended by termination (a fall) before `max_steps` and the limit.
    pub terminated: bool,
}

/// The joint angle of one limb's first joint over time (e.g. each of Ant's four hips).
#[derive(Clone, Debug, Serialize)]
pub struct LimbSeries {
    /// The controller (body part) the limb belongs to.
    pub part: String,
    /// The limb's index within the part.
    pub limb: usize,
    /// The joint's actuator name (`hip_1`, `thigh_joint`).
    pub joint: String,
    /// Its angle in radians at each state.
    pub angle: Vec<f64>,
}

/// Records the first episode of `policy`'s last evaluation for up to `max_steps` steps.
pub fn record(
    policy: &TrainedPolicy,
    physics: &Physics,
    max_steps: usize,
) -> Result<EpisodeTrace, PlayError> {
    let mut trace = EpisodeTrace {
        robot: policy.robot,
        dt: 0.0,
        qpos: Vec::new(),
        returns: Vec::new(),
        actuated: Vec::new(),
        terminated: false,
    };
    let mut total = 0.0;
    policy.episode(0, physics, max_steps, |env, _action, reward| {
        if trace.qpos.is_empty() {
            trace.dt = env.sim().dt();
            trace.actuated = env.sim().actuated_qpos_addr();
        }
        total += reward;
        trace.qpos.push(env.qpos().to_vec());
        trace.returns.push(total);
    })?;
    trace.terminated = trace.steps() < max_steps.min(crate::env::TIME_LIMIT);
    Ok(trace)
}

impl EpisodeTrace {
    /// Env steps recorded (states minus the reset).
    pub fn steps(&self) -> usize {
        self.qpos.len().saturating_sub(1)
    }

    /// The first joint of every limb of every body part, over the first `seconds`.
    pub fn limb_angles(&self, seconds: f64) -> Vec<LimbSeries> {
        let n = ((seconds / self.dt).round() as usize + 1).min(self.qpos.len());
        let names = self.robot.actuator_names();
        let mut out = Vec::new();
        for part in self.robot.def().parts {
            for (limb, group) in part.groups.iter().enumerate() {
                let Some(&a) = group.first() else { continue };
                let addr = self.actuated[a];
                out.push(LimbSeries {
                    part: part.name.to_string(),
                    limb,
                    joint: names[a].to_string(),
                    angle: self.qpos[..n].iter().map(|q| q[addr]).collect(),
                });
            }
        }
        out
    }
}
