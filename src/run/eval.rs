//! Evaluation: full noise-free episodes of the online actor on a separate env (ddpg-spec §11).

use crate::env::{Env, EnvRng};
use crate::nn::Actor;

use super::normalizer::ObsNormalizer;
use super::policy::Policy;

/// Returns and lengths of the evaluation episodes of one epoch.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalResult {
    /// Undiscounted return of each episode.
    pub returns: Vec<f64>,
    /// Length of each episode (<= the 1000-step limit).
    pub lengths: Vec<u32>,
}

impl EvalResult {
    /// Mean return over the episodes (`eval/return` of the original logs).
    pub fn mean_return(&self) -> f64 {
        self.returns.iter().sum::<f64>() / self.returns.len().max(1) as f64
    }
}

/// Runs `episodes` episodes of `actor` (unperturbed, with the current normaliser, which is not
/// updated) on `env`, each from a fresh reset, until termination or the time limit.
pub fn evaluate(
    env: &mut dyn Env,
    rng: &mut EnvRng,
    actor: &Actor,
    params: &[f32],
    normalizer: &ObsNormalizer,
    episodes: usize,
    policy: &mut Policy,
) -> EvalResult {
    run_episodes(env, rng, episodes, |obs, action| {
        policy.act(actor, params, normalizer, obs);
        action.copy_from_slice(policy.env_action());
    })
}

/// Runs `episodes` episodes on `env`, each from a fresh reset until termination or the time
/// limit, `act` writing the env action for each observation: every algorithm's evaluation
/// (DDPG's actor, SAC's tanh of the mean, PPO's clipped mean).
pub fn run_episodes(
    env: &mut dyn Env,
    rng: &mut EnvRng,
    episodes: usize,
    mut act: impl FnMut(&[f64], &mut [f64]),
) -> EvalResult {
    let mut obs = vec![0.0f64; env.obs_dim()];
    let mut action = vec![0.0f64; env.act_dim()];
    let mut out = EvalResult::default();
    for _ in 0..episodes {
        env.reset(rng, &mut obs);
        let (mut ret, mut len) = (0.0, 0u32);
        loop {
            act(&obs, &mut action);
            let step = env.step(&action, &mut obs);
            ret += step.reward;
            len += 1;
            if step.terminated || step.truncated {
                break;
            }
        }
        out.returns.push(ret);
        out.lengths.push(len);
    }
    out
}
