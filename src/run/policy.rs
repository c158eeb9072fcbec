//! The behaviour policy: an observation, normalised in f32, through the actor with either the
//! online or the perturbed parameters, clipped to [-1, 1] and scaled to the robot's action
//! bound. Training's rollouts (perturbed) and evaluation (online) both act through it, so the
//! two paths cannot drift apart.

use super::normalizer::ObsNormalizer;
use crate::nn::{Actor, ActorWorkspace};

/// The buffers of one observation -> action step, preallocated for a robot.
pub struct Policy {
    obs32: Vec<f32>,
    norm: Vec<f32>,
    action: Vec<f32>,
    env_action: Vec<f64>,
    ws: ActorWorkspace,
    action_high: f64,
}

impl Policy {
    /// For `actor`'s dimensions; env actions are the clipped outputs times `action_high`.
    pub fn new(actor: &Actor, action_high: f64) -> Policy {
        let (d, a) = (actor.obs_dim(), actor.act_dim());
        Policy {
            obs32: vec![0.0; d],
            norm: vec![0.0; d],
            action: vec![0.0; a],
            env_action: vec![0.0; a],
            ws: actor.workspace(1),
            action_high,
        }
    }

    /// Acts on `obs` with `params` (online or perturbed) and the current `normalizer` (read,
    /// not updated). Afterwards [`Policy::obs32`] holds the observation in f32,
    /// [`Policy::action`] the clipped action and [`Policy::env_action`] what the env gets.
    pub fn act(&mut self, actor: &Actor, params: &[f32], normalizer: &ObsNormalizer, obs: &[f64]) {
        for (o, &x) in self.obs32.iter_mut().zip(obs) {
            *o = x as f32;
        }
        normalizer.normalize(&self.obs32, &mut self.norm);
        let mu = actor.forward(params, &self.norm, 1, &mut self.ws);
        for ((a, e), &m) in self.action.iter_mut().zip(&mut self.env_action).zip(mu) {
            *a = m.clamp(-1.0, 1.0);
            *e = f64::from(*a) * self.action_high;
        }
    }

    /// The last observation acted on, in f32 (what the replay memory stores).
    pub fn obs32(&self) -> &[f32] {
        &self.obs32
    }

    /// The last action, clipped to [-1, 1] (what the replay memory stores).
    pub fn action(&self) -> &[f32] {
        &self.action
    }

    /// The last action scaled to the robot's bound (what the env steps with).
    pub fn env_action(&self) -> &[f64] {
        &self.env_action
    }
}
