//! The learner: actor and critic, their targets and optimisers, and the DDPG update in the
//! order the original code ran it (ddpg-spec §5-§7).

use serde::{Deserialize, Serialize};

use super::DdpgConfig;
use crate::nn::{
    Actor, ActorWorkspace, Adam, Critic, CriticWorkspace, add_l2_grad, l2_loss, soft_update,
};
use crate::run::memory::Batch;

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

    /// One DDPG gradient step on a batch whose observations are already normalised, in the
    /// order of the paper's Algorithm 1 as the original code runs it (`ddpg-spec.md` §5-§7):
    /// both gradients are taken at the pre-update parameters, Adam moves the actor and then
    /// the critic, and both targets then track their networks.
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let n = batch.rewards.len() as f64;
        // (1) y = r + (1 − d)·γ·Q'(s', μ'(s')) from the target networks.
        self.target_values(batch);
        // (2) The critic's gradient of mean (Q(s, a) − y)² + its L2 term.
        let (td_sum, q_sum, l2_loss) = self.critic_gradient(batch);
        // (3) The actor's gradient of −mean Q(s, μ(s)), through the same critic.
        let q_mu_sum = self.actor_gradient(batch);
        // (4) Adam: the actor, then the critic.
        let s = &mut self.state;
        s.actor_adam.step(&mut s.actor, &self.actor_grads);
        s.critic_adam.step(&mut s.critic, &self.critic_grads);
        // (5) Soft target updates: θ' ← (1 − τ)·θ' + τ·θ.
        soft_update(&mut s.actor_target, &s.actor, self.tau);
        soft_update(&mut s.critic_target, &s.critic, self.tau);
        UpdateStats {
            actor_loss: -q_mu_sum / n,
            critic_loss: td_sum / n + l2_loss,
            q_mean: q_sum / n,
        }
    }

    /// Step (1): the critic's regression targets into `target_y`, a constant for the
    /// gradients.
    fn target_values(&mut self, batch: &Batch) {
        let n = batch.rewards.len();
        let s = &self.state;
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
        for (i, y) in self.target_y[..n].iter_mut().enumerate() {
            *y = batch.rewards[i] + (1.0 - batch.terminals[i]) * self.gamma * q1[i];
        }
    }

    /// Step (2): the critic's gradient at (s, a) into `critic_grads` (d/dQ of mean (Q − y)² is
    /// 2 (Q − y) / n), plus the L2 term's. Returns Σ (Q − y)², Σ Q and the L2 loss.
    fn critic_gradient(&mut self, batch: &Batch) -> (f64, f64, f64) {
        let n = batch.rewards.len();
        let s = &self.state;
        let q = self.critic.forward(
            &s.critic,
            &batch.obs0,
            &batch.actions,
            n,
            &mut self.critic_ws,
        );
        let (mut td, mut q_sum) = (0.0f64, 0.0f64);
        for ((&q, &y), d) in q.iter().zip(&self.target_y).zip(&mut self.d_q) {
            let e = q - y;
            td += f64::from(e * e);
            q_sum += f64::from(q);
            *d = 2.0 * e / n as f32;
        }
        self.critic.backward(
            &s.critic,
            &batch.obs0,
            &mut self.critic_ws,
            &self.d_q[..n],
            &mut self.critic_grads,
            None,
        );
        // L2 = l2 · Σ 0.5 ||W||² over the regularised kernels (the output kernel included in
        // the original, by a name-filter bug: `critic_l2_output`).
        let infos = self.critic.params_info();
        let l2_loss = l2_loss(infos, &s.critic, self.l2, self.l2_output);
        add_l2_grad(
            infos,
            &s.critic,
            &mut self.critic_grads,
            self.l2 as f32,
            self.l2_output,
        );
        (td, q_sum, l2_loss)
    }

    /// Step (3): the actor's gradient of −mean Q(s, μ(s)) through the pre-update critic into
    /// `actor_grads`. Returns Σ Q(s, μ(s)).
    fn actor_gradient(&mut self, batch: &Batch) -> f64 {
        let n = batch.rewards.len();
        let s = &self.state;
        let mu = self
            .actor
            .forward(&s.actor, &batch.obs0, n, &mut self.actor_ws);
        let q_mu = self
            .critic
            .forward_new_actions(&s.critic, mu, &mut self.critic_ws);
        let q_mu_sum = q_mu.iter().map(|&x| f64::from(x)).sum::<f64>();
        let act = n * self.actor.act_dim();
        self.d_q[..n].fill(-1.0 / n as f32);
        self.critic.backward_actions(
            &s.critic,
            &mut self.critic_ws,
            &self.d_q[..n],
            &mut self.d_actions[..act],
        );
        self.actor.backward(
            &s.actor,
            &batch.obs0,
            &mut self.actor_ws,
            &self.d_actions[..act],
            &mut self.actor_grads,
        );
        q_mu_sum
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
