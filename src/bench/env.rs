//! Env steps per second next to a bare `mj_step` loop on the same model and trajectory.
//!
//! Each repetition runs `steps` env steps under uniform random actions (resetting with the
//! reset noise at termination or the time limit), and a bare loop that replays the same
//! actions and reset states on a plain `MjData` with only `ctrl` writes and `frame_skip`
//! `mj_step`s per step (and `mj_resetData` + `mj_forward` at the env's resets). Both simulate
//! bit-identical physics, so the difference is the env layer alone (`mj_rnePostConstraint`,
//! observation, reward, reset noise). The two passes alternate order between repetitions;
//! the medians are reported.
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
    /// Median over repetitions of `env time / bare time - 1` (0.05 = 5% slower than bare).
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

/// A reset the env made, replayed by the bare loop.
struct Reset {
    at: usize,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

/// One env pass over `actions` from a fresh reset-noise stream; records the resets if asked.
fn env_pass(
    env: &mut RobotEnv,
    actions: &[f64],
    seed: u64,
    mut record: Option<&mut Vec<Reset>>,
) -> f64 {
    let nu = env.act_dim();
    let mut obs = vec![0.0; env.obs_dim()];
    let mut rng = EnvRng::seed_from_u64(seed);
    let t = Instant::now();
    env.reset(&mut rng, &mut obs);
    let mut note = |at: usize, env: &RobotEnv| {
        if let Some(r) = record.as_deref_mut() {
            r.push(Reset {
                at,
                qpos: env.qpos().to_vec(),
                qvel: env.qvel().to_vec(),
            });
        }
    };
    note(0, env);
    for (k, a) in actions.chunks_exact(nu).enumerate() {
        let s = env.step(a, &mut obs);
        if s.terminated || s.truncated {
            env.reset(&mut rng, &mut obs);
            note(k + 1, env);
        }
    }
    t.elapsed().as_secs_f64()
}

/// The bare loop: `ctrl` and `frame_skip` `mj_step`s per step, resets replayed from the env's.
fn bare_pass(
    data: &mut MjData<&MjModel>,
    actions: &[f64],
    nu: usize,
    fs: usize,
    resets: &[Reset],
) -> f64 {
    let t = Instant::now();
    let mut next = resets.iter().peekable();
    for (k, a) in actions.chunks_exact(nu).enumerate() {
        if let Some(r) = next.next_if(|r| r.at == k) {
            data.reset();
            data.qpos_mut().copy_from_slice(&r.qpos);
            data.qvel_mut().copy_from_slice(&r.qvel);
            data.forward();
        }
        data.ctrl_mut().copy_from_slice(a);
        for _ in 0..fs {
            data.step();
        }
    }
    t.elapsed().as_secs_f64()
}

/// Measures `robot` on its default model: `reps` interleaved repetitions of `steps` steps.
pub fn bench_env(robot: Robot, steps: usize, reps: usize, seed: u64) -> Result<EnvBench, EnvError> {
    let mut env = make_env(robot, None)?;
    let path = env.sim().path().to_path_buf();
    let model = MjModel::from_xml(&path).map_err(|e| EnvError::Model {
        path,
        reason: e.to_string(),
    })?;
    let mut bare = MjData::new(&model);
    let (nu, fs) = (robot.act_dim(), robot.frame_skip());
    let mut rng = EnvRng::seed_from_u64(seed);
    rng.set_stream(1);
    let mut actions = vec![0.0; steps * nu];
    for a in actions.chunks_exact_mut(nu) {
        env.random_action(&mut rng, a);
    }
    // An untimed pass records the resets; every timed env pass repeats it exactly.
    let mut resets = Vec::new();
    env_pass(&mut env, &actions, seed, Some(&mut resets));
    let (mut env_rates, mut bare_rates, mut ratios) = (vec![], vec![], vec![]);
    for rep in 0..reps.max(1) {
        let (te, tb) = if rep % 2 == 0 {
            let te = env_pass(&mut env, &actions, seed, None);
            (te, bare_pass(&mut bare, &actions, nu, fs, &resets))
        } else {
            let tb = bare_pass(&mut bare, &actions, nu, fs, &resets);
            (env_pass(&mut env, &actions, seed, None), tb)
        };
        env_rates.push(steps as f64 / te);
        bare_rates.push(steps as f64 / tb);
        ratios.push(te / tb - 1.0);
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
    use super::median;

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
