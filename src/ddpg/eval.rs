//! Evaluation: full noise-free episodes of the online actor on a separate env (ddpg-spec §11).

use crate::env::{Env, EnvRng};
use crate::nn::{Actor, ActorWorkspace};

use super::normalizer::ObsNormalizer;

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
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    env: &mut dyn Env,
    rng: &mut EnvRng,
    actor: &Actor,
    params: &[f32],
    normalizer: &ObsNormalizer,
    action_high: f64,
    episodes: usize,
    ws: &mut ActorWorkspace,
) -> EvalResult {
    let (d, a) = (env.obs_dim(), env.act_dim());
    let mut obs = vec![0.0f64; d];
    let mut obs32 = vec![0.0f32; d];
    let mut norm = vec![0.0f32; d];
    let mut action = vec![0.0f64; a];
    let mut out = EvalResult::default();
    for _ in 0..episodes {
        env.reset(rng, &mut obs);
        let (mut ret, mut len) = (0.0, 0u32);
        loop {
            for (o, &x) in obs32.iter_mut().zip(&obs) {
                *o = x as f32;
            }
            normalizer.normalize(&obs32, &mut norm);
            let mu = actor.forward(params, &norm, 1, ws);
            for (u, &m) in action.iter_mut().zip(mu) {
                *u = f64::from(m.clamp(-1.0, 1.0)) * action_high;
            }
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
