//! Adaptive parameter-space noise (`noise.py`, ddpg-spec §8): a perturbed copy of the actor
//! drives exploration, and sigma adapts so the perturbation moves actions by about delta.

use crate::nn::ParamInfo;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::ParamNoiseConfig;

/// The adaptive sigma and its rule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveParamNoise {
    /// Current standard deviation of the weight perturbation.
    pub sigma: f64,
    desired_distance: f64,
    coefficient: f64,
}

impl AdaptiveParamNoise {
    /// Starts at the configured initial sigma.
    pub fn new(cfg: &ParamNoiseConfig) -> Self {
        AdaptiveParamNoise {
            sigma: cfg.initial_sigma,
            desired_distance: cfg.desired_distance,
            coefficient: cfg.adoption_coefficient,
        }
    }

    /// One adaptation step: shrink sigma if the measured action distance exceeds delta,
    /// grow it otherwise.
    pub fn adapt(&mut self, distance: f64) {
        if distance > self.desired_distance {
            self.sigma /= self.coefficient;
        } else {
            self.sigma *= self.coefficient;
        }
    }

    /// Writes `actor + N(0, sigma^2)` into `out` for every Dense kernel and bias; layer-norm
    /// gain and offset are copied unperturbed. A shared variable appears once in the table, so
    /// every limb sees the same perturbed shared weights.
    pub fn perturb(&self, actor: &[f32], infos: &[ParamInfo], out: &mut [f32], rng: &mut impl Rng) {
        crate::nn::perturb(infos, actor, out, self.sigma, rng);
    }
}

/// sqrt(mean((a - b)^2)) over all entries: the action-space distance of two policies.
pub fn action_distance(a: &[f32], b: &[f32]) -> f64 {
    let sum: f64 = a.iter().zip(b).map(|(x, y)| f64::from(x - y).powi(2)).sum();
    (sum / a.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eighteen_decreases_give_the_logged_first_epoch_sigma() {
        let mut n = AdaptiveParamNoise::new(&ParamNoiseConfig::default());
        for _ in 0..18 {
            n.adapt(1.0);
        }
        assert!((n.sigma - 0.16720346).abs() < 1e-8, "{}", n.sigma);
    }

    #[test]
    fn small_distance_grows_sigma() {
        let mut n = AdaptiveParamNoise::new(&ParamNoiseConfig::default());
        n.adapt(0.1);
        assert!((n.sigma - 0.202).abs() < 1e-12);
    }
}
