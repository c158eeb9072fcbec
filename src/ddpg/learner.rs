//! The learner: actor and critic, their targets and optimisers, and the DDPG update in the
//! order the original code ran it (ddpg-spec §5-§7).

use serde::{Deserialize, Serialize};

use super::DdpgConfig;
use super::memory::Batch;
use crate::nn::{Actor, ActorWorkspace, Adam, Critic, CriticWorkspace};

/// Parameters and optimiser state: everything of the learner a checkpoint must hold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearnerState {
    /// Online actor parameters.
    pub actor: Vec<f32>,
    /// Target actor parameters.
    pub actor_target: Vec<f32>,
    /// Online critic parameters.
    pub critic: Vec<f32>,
    /// Target critic parameters.
    pub critic_target: Vec<f32>,
    /// Actor optimiser.
    pub actor_adam: Adam,
    /// Critic optimiser.
    pub critic_adam: Adam,
}

/// What one gradient step measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// -mean Q(s, mu(s)).
    pub actor_loss: f64,
    /// mean (Q(s,a) - y)^2 + L2 term.
    pub critic_loss: f64,
    /// mean Q(s, a) on the batch.
    pub q_mean: f64,
}

/// Networks, state and the preallocated buffers of the update.
pub struct Learner {
    /// The actor network (structure only; parameters live in `state`).
    pub actor: Actor,
    /// The critic network.
    pub critic: Critic,
    /// Parameters and optimisers.
    pub state: LearnerState,
    gamma: f32,
    tau: f32,
    l2: f64,
    l2_output: bool,
    actor_ws: ActorWorkspace,
    target_actor_ws: ActorWorkspace,
    critic_ws: CriticWorkspace,
    target_critic_ws: CriticWorkspace,
    actor_grads: Vec<f32>,
    critic_grads: Vec<f32>,
    d_q: Vec<f32>,
    d_actions: Vec<f32>,
    target_y: Vec<f32>,
}

impl Learner {
    /// Builds the learner around initial parameters (targets start equal to the online nets).
    pub fn new(
        actor: Actor,
        critic: Critic,
        actor_params: Vec<f32>,
        critic_params: Vec<f32>,
        cfg: &DdpgConfig,
    ) -> Self {
        let state = LearnerState {
            actor_target: actor_params.clone(),
            critic_target: critic_params.clone(),
            actor_adam: Adam::new(actor_params.len(), cfg.actor_lr),
            critic_adam: Adam::new(critic_params.len(), cfg.critic_lr),
            actor: actor_params,
            critic: critic_params,
        };
        Self::from_state(actor, critic, state, cfg)
    }

    /// Rebuilds the learner from checkpointed state.
    pub fn from_state(actor: Actor, critic: Critic, state: LearnerState, cfg: &DdpgConfig) -> Self {
        let b = cfg.batch_size;
        Learner {
            actor_ws: actor.workspace(b),
            target_actor_ws: actor.workspace(b),
            critic_ws: critic.workspace(b),
            target_critic_ws: critic.workspace(b),
            actor_grads: vec![0.0; actor.num_params()],
            critic_grads: vec![0.0; critic.num_params()],
            d_q: vec![0.0; b],
            d_actions: vec![0.0; b * actor.act_dim()],
            target_y: vec![0.0; b],
            gamma: cfg.gamma as f32,
            tau: cfg.tau as f32,
            l2: cfg.critic_l2,
            l2_output: cfg.critic_l2_output,
            actor,
            critic,
            state,
        }
    }

    /// One DDPG gradient step on a batch whose observations are already normalised:
    /// target y from the target nets; actor and critic gradients both from the pre-update
    /// parameters; Adam on the actor, then the critic; soft update of both targets.
    #[allow(clippy::needless_range_loop)] // several arrays indexed alike
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let n = batch.rewards.len();
        let s = &mut self.state;

        // (2) y = r + (1 - d) * gamma * Q'(s', mu'(s')), a constant for the gradients.
        let a1 = self
            .actor
            .forward(&s.actor_target, &batch.obs1, n, &mut self.target_actor_ws);
        let q1 = self.critic.forward(
            &s.critic_target,
            &batch.obs1,
            a1,
            n,
            &mut self.target_critic_ws,
        );
        for i in 0..n {
            self.target_y[i] = batch.rewards[i] + (1.0 - batch.terminals[i]) * self.gamma * q1[i];
        }

        // (3a) Critic gradient at (s, a): d/dQ of mean (Q - y)^2 is 2 (Q - y) / n.
        let q = self.critic.forward(
            &s.critic,
            &batch.obs0,
            &batch.actions,
            n,
            &mut self.critic_ws,
        );
        let mut td = 0.0f64;
        let mut q_sum = 0.0f64;
        for i in 0..n {
            let e = q[i] - self.target_y[i];
            td += f64::from(e * e);
            q_sum += f64::from(q[i]);
            self.d_q[i] = 2.0 * e / n as f32;
        }
        self.critic.backward(
            &s.critic,
            &batch.obs0,
            &mut self.critic_ws,
            &self.d_q[..n],
            &mut self.critic_grads,
            None,
        );
        // L2 = l2 * sum 0.5 ||W||^2 over the regularised kernels (output kernel included in
        // the original, by a name-filter bug: `critic_l2_output`).
        let infos = self.critic.params_info();
        let l2_loss = crate::nn::l2_loss(infos, &s.critic, self.l2, self.l2_output);
        crate::nn::add_l2_grad(
            infos,
            &s.critic,
            &mut self.critic_grads,
            self.l2 as f32,
            self.l2_output,
        );

        // (3b) Actor gradient: loss -mean Q(s, mu(s)) through the pre-update critic.
        let mu = self
            .actor
            .forward(&s.actor, &batch.obs0, n, &mut self.actor_ws);
        let q_mu = self
            .critic
            .forward_new_actions(&s.critic, mu, &mut self.critic_ws);
        let actor_loss = -q_mu.iter().map(|&x| f64::from(x)).sum::<f64>() / n as f64;
        self.d_q[..n].fill(-1.0 / n as f32);
        self.critic.backward_actions(
            &s.critic,
            &mut self.critic_ws,
            &self.d_q[..n],
            &mut self.d_actions[..n * self.actor.act_dim()],
        );
        self.actor.backward(
            &s.actor,
            &batch.obs0,
            &mut self.actor_ws,
            &self.d_actions[..n * self.actor.act_dim()],
            &mut self.actor_grads,
        );

        // (4) Adam steps, (5) soft target updates.
        s.actor_adam.step_and_track(
            &mut s.actor,
            &self.actor_grads,
            &mut s.actor_target,
            self.tau,
        );
        s.critic_adam.step_and_track(
            &mut s.critic,
            &self.critic_grads,
            &mut s.critic_target,
            self.tau,
        );

        UpdateStats {
            actor_loss,
            critic_loss: td / n as f64 + l2_loss,
            q_mean: q_sum / n as f64,
        }
    }

    /// The online actor's tanh outputs for `n` normalised observations.
    pub fn act<'w>(
        &self,
        params: &[f32],
        obs: &[f32],
        n: usize,
        ws: &'w mut ActorWorkspace,
    ) -> &'w [f32] {
        self.actor.forward(params, obs, n, ws)
    }
}
