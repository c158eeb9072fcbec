//! Env steps per second next to a bare `mj_step` loop on the same model and trajectory.
//!
//! Each repetition runs `steps` env steps under uniform random actions (resetting with the
//! reset noise at termination or the time limit), and a bare loop that replays the same
//! actions and reset states on a plain `MjData` with only `ctrl` writes and `frame_skip`
//! `mj_step`s per step (and `mj_resetData` + `mj_forward` at the env's resets). Both simulate
//! bit-identical physics, so the difference is the env layer alone (`mj_rnePostConstraint`,
//! observation, reward, reset noise). The two sides run alternately in blocks of 250 steps
//! (which goes first alternates too); the overhead is the median of the paired block ratios,
//! the rates are medians over repetitions.
use std::time::Instant;

use mujoco_rs::prelude::{MjData, MjModel};
use rand::SeedableRng;
use serde::Serialize;

use crate::env::{Env, EnvError, EnvRng, Robot, RobotEnv, make_env};

/// The result for one robot.
#[derive(Clone, Debug, Serialize)]
pub struct EnvBench {
    /// The robot.
    pub robot: Robot,
    /// Env steps per repetition.
    pub steps: usize,
    /// Median env steps per second.
    pub env_steps_per_s: f64,
    /// Median rate of the bare loop, in env steps (`frame_skip` `mj_step`s each) per second.
    pub bare_steps_per_s: f64,
    /// Median over all timed blocks of `env time / bare time - 1` (0.05 = 5% slower).
    pub overhead: f64,
    /// Episodes started per repetition.
    pub episodes: usize,
    /// Per-repetition env rates.
    pub env_rates: Vec<f64>,
    /// Per-repetition bare rates.
    pub bare_rates: Vec<f64>,
}

fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Env steps per timed block: the two sides alternate block by block, so a change of machine
/// load hits both alike.
const BLOCK: usize = 250;

/// A reset the env made, replayed by the bare loop.
struct Reset {
    at: usize,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

/// The env side: steps through the actions, resetting at termination or the time limit.
struct EnvSide<'a> {
    env: &'a mut RobotEnv,
    rng: EnvRng,
    obs: Vec<f64>,
    k: usize,
}

impl<'a> EnvSide<'a> {
    fn new(env: &'a mut RobotEnv, seed: u64) -> Self {
        let mut rng = EnvRng::seed_from_u64(seed);
        let mut obs = vec![0.0; env.obs_dim()];
        env.reset(&mut rng, &mut obs);
        EnvSide {
            env,
            rng,
            obs,
            k: 0,
        }
    }

    /// Runs `actions` (whole steps); records the resets if asked. Returns the seconds taken.
    fn run(&mut self, actions: &[f64], mut record: Option<&mut Vec<Reset>>) -> f64 {
        let t = Instant::now();
        for a in actions.chunks_exact(self.env.act_dim()) {
            let s = self.env.step(a, &mut self.obs);
            self.k += 1;
            if s.terminated || s.truncated {
                self.env.reset(&mut self.rng, &mut self.obs);
                if let Some(r) = record.as_deref_mut() {
                    let (qpos, qvel) = (self.env.qpos().to_vec(), self.env.qvel().to_vec());
                    r.push(Reset {
                        at: self.k,
                        qpos,
                        qvel,
                    });
                }
            }
        }
        t.elapsed().as_secs_f64()
    }
}

/// The bare side: `ctrl` and `frame_skip` `mj_step`s per step, the env's resets replayed.
struct BareSide<'a> {
    data: MjData<&'a MjModel>,
    fs: usize,
    k: usize,
    next: usize,
}

impl<'a> BareSide<'a> {
    fn new(model: &'a MjModel, fs: usize, first: &Reset) -> Self {
        let mut side = BareSide {
            data: MjData::new(model),
            fs,
            k: 0,
            next: 0,
        };
        side.reset_to(first);
        side
    }

    fn reset_to(&mut self, r: &Reset) {
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(&r.qpos);
        self.data.qvel_mut().copy_from_slice(&r.qvel);
        self.data.forward();
    }

    fn run(&mut self, actions: &[f64], nu: usize, resets: &[Reset]) -> f64 {
        let t = Instant::now();
        for a in actions.chunks_exact(nu) {
            self.data.ctrl_mut().copy_from_slice(a);
            for _ in 0..self.fs {
                self.data.step();
            }
            self.k += 1;
            if let Some(r) = resets.get(self.next).filter(|r| r.at == self.k) {
                self.reset_to(r);
                self.next += 1;
            }
        }
        t.elapsed().as_secs_f64()
    }
}

/// Measures `robot` on its default model: `reps` repetitions of `steps` steps, each side
/// timed over alternating blocks of 250 steps.
pub fn bench_env(robot: Robot, steps: usize, reps: usize, seed: u64) -> Result<EnvBench, EnvError> {
    let mut env = make_env(robot, None)?;
    let path = env.sim().path().to_path_buf();
    let model = MjModel::from_xml(&path).map_err(|e| EnvError::Model {
        path,
        reason: e.to_string(),
    })?;
    let (nu, fs) = (robot.act_dim(), robot.frame_skip());
    let mut rng = EnvRng::seed_from_u64(seed);
    rng.set_stream(1);
    let mut actions = vec![0.0; steps * nu];
    for a in actions.chunks_exact_mut(nu) {
        env.random_action(&mut rng, a);
    }
    // An untimed pass records the resets; every timed env pass repeats it exactly.
    let mut side = EnvSide::new(&mut env, seed);
    let mut resets = vec![Reset {
        at: 0,
        qpos: side.env.qpos().to_vec(),
        qvel: side.env.qvel().to_vec(),
    }];
    side.run(&actions, Some(&mut resets));
    let (mut env_rates, mut bare_rates, mut ratios) = (vec![], vec![], vec![]);
    for _ in 0..reps.max(1) {
        let mut e = EnvSide::new(&mut env, seed);
        let mut b = BareSide::new(&model, fs, &resets[0]);
        b.next = 1;
        let (mut te, mut tb) = (0.0, 0.0);
        for (i, block) in actions.chunks(BLOCK * nu).enumerate() {
            let (de, db) = if i % 2 == 0 {
                let de = e.run(block, None);
                (de, b.run(block, nu, &resets))
            } else {
                let db = b.run(block, nu, &resets);
                (e.run(block, None), db)
            };
            (te, tb) = (te + de, tb + db);
            ratios.push(de / db - 1.0);
        }
        env_rates.push(steps as f64 / te);
        bare_rates.push(steps as f64 / tb);
    }
    Ok(EnvBench {
        robot,
        steps,
        env_steps_per_s: median(&env_rates),
        bare_steps_per_s: median(&bare_rates),
        overhead: median(&ratios),
        episodes: resets.len(),
        env_rates,
        bare_rates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bare_side_replays_the_env_trajectory() {
        // Ant: RK4, contacts and (with random actions) falls, so resets get replayed too.
        let mut env = make_env(Robot::ANT, None).unwrap();
        let model = MjModel::from_xml(env.sim().path()).unwrap();
        let nu = env.act_dim();
        let mut rng = EnvRng::seed_from_u64(1);
        let mut actions = vec![0.0; 600 * nu];
        for a in actions.chunks_exact_mut(nu) {
            env.random_action(&mut rng, a);
        }
        let mut e = EnvSide::new(&mut env, 2);
        let mut resets = vec![Reset {
            at: 0,
            qpos: e.env.qpos().to_vec(),
            qvel: e.env.qvel().to_vec(),
        }];
        let mut b = BareSide::new(&model, 5, &resets[0]);
        b.next = 1;
        for block in actions.chunks(100 * nu) {
            e.run(block, Some(&mut resets));
            b.run(block, nu, &resets);
            assert_eq!(e.env.qpos(), b.data.qpos());
            assert_eq!(e.env.qvel(), b.data.qvel());
        }
    }

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
