//! The TD3 learner: the actor (any architecture, tanh outputs) and its target, the twin
//! critics and their targets, their optimisers, and one gradient step in the order
//! Stable-Baselines3 2.9 runs it (`td3/td3.py`, `TD3.train`):
//!
//! 1. count the update (`_n_updates += 1`);
//! 2. the targets from the target actor's smoothed actions at s' and the minimum of the
//!    target critics ([`super::grads`]);
//! 3. one Adam step of every critic on `sum_i mean((Q_i(s, a) - y)^2)`;
//! 4. every `policy_delay`-th update (`_n_updates % policy_delay == 0`): one Adam step of the
//!    actor on `-mean(Q_1(s, actor(s)))` through the first critic as step 3 left it, then
//!    soft updates of the critics' targets and of the actor's.
//!
//! The optimisers are PyTorch's Adam with its defaults (SB3's `TD3Policy` passes no
//! `optimizer_kwargs`: ε 1e-8, added to the bias-corrected sqrt(v̂): [`Adam::step_torch`]);
//! one Adam per critic is SB3's one over both, Adam being element-wise.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::Td3Config;
use super::grads::{self, ActorGradBufs};
use crate::nn::{Actor, ActorWorkspace, Adam, ValueNet, ValueWorkspace, soft_update};
use crate::run::memory::Batch;

/// Parameters, optimiser state and the update count: everything of the learner a checkpoint
/// must hold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Td3State {
    /// The actor's parameters.
    pub actor: Vec<f32>,
    /// The target actor's.
    pub actor_target: Vec<f32>,
    /// Each critic's parameters.
    pub critics: Vec<Vec<f32>>,
    /// Each critic's target.
    pub critic_targets: Vec<Vec<f32>>,
    /// Actor optimiser.
    pub actor_adam: Adam,
    /// One optimiser per critic.
    pub critic_adams: Vec<Adam>,
    /// Gradient steps taken (SB3's `_n_updates`): which of them update the actor.
    pub updates: u64,
}

/// What one gradient step measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Td3Stats {
    /// `-mean Q_1(s, actor(s))`, if this step updated the actor.
    pub actor_loss: Option<f64>,
    /// `sum_i mean((Q_i(s, a) - y)^2)`.
    pub critic_loss: f64,
    /// mean Q_1(s, a) on the batch.
    pub q_mean: f64,
}

/// Networks, state and the preallocated buffers of the update.
pub struct Td3Learner {
    /// The actor (tanh outputs in [-1, 1]).
    pub actor: Actor,
    /// The critic structure (all critics share it).
    pub critic: ValueNet,
    /// Parameters, optimisers, update count.
    pub state: Td3State,
    obs_dim: usize,
    gamma: f32,
    tau: f32,
    policy_delay: u64,
    noise_std: f64,
    noise_clip: f32,
    target_ws: ActorWorkspace,
    critic_ws: Vec<ValueWorkspace>,
    actor_bufs: ActorGradBufs<f32>,
    input: Vec<f32>,
    next_actions: Vec<f32>,
    noise: Vec<f32>,
    min_q: Vec<f32>,
    target_y: Vec<f32>,
    d_q: Vec<f32>,
    critic_grads: Vec<f32>,
    actor_grads: Vec<f32>,
}

impl Td3Learner {
    /// Builds the learner around initial parameters (every target starts equal to its
    /// network, as SB3's `load_state_dict`).
    pub fn new(
        actor: Actor,
        critic: ValueNet,
        actor_params: Vec<f32>,
        critic_params: Vec<Vec<f32>>,
        cfg: &Td3Config,
    ) -> Self {
        let lr = cfg.learning_rate;
        let state = Td3State {
            actor_adam: Adam::new(actor_params.len(), lr),
            critic_adams: critic_params
                .iter()
                .map(|p| Adam::new(p.len(), lr))
                .collect(),
            critic_targets: critic_params.clone(),
            critics: critic_params,
            actor_target: actor_params.clone(),
            actor: actor_params,
            updates: 0,
        };
        Self::from_state(actor, critic, state, cfg)
    }

    /// Rebuilds the learner from checkpointed state.
    pub fn from_state(actor: Actor, critic: ValueNet, state: Td3State, cfg: &Td3Config) -> Self {
        let b = cfg.batch_size;
        Td3Learner {
            target_ws: actor.workspace(b),
            critic_ws: (0..state.critics.len())
                .map(|_| critic.workspace(b))
                .collect(),
            actor_bufs: ActorGradBufs::new(&actor, &critic, b),
            input: Vec::with_capacity(b * critic.in_dim()),
            next_actions: Vec::with_capacity(b * actor.act_dim()),
            noise: Vec::with_capacity(b * actor.act_dim()),
            min_q: vec![0.0; b],
            target_y: vec![0.0; b],
            d_q: Vec::with_capacity(b),
            critic_grads: vec![0.0; critic.num_params()],
            actor_grads: vec![0.0; actor.num_params()],
            obs_dim: actor.obs_dim(),
            gamma: cfg.gamma as f32,
            tau: cfg.tau as f32,
            policy_delay: cfg.policy_delay as u64,
            noise_std: cfg.target_policy_noise,
            noise_clip: cfg.target_noise_clip as f32,
            actor,
            critic,
            state,
        }
    }

    /// Actor updates taken so far: one every `policy_delay` gradient steps.
    pub fn actor_updates(&self) -> u64 {
        self.state.updates / self.policy_delay
    }

    /// One TD3 gradient step on `batch`, its target-smoothing noise from `rng`.
    pub fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> Td3Stats {
        let n = batch.rewards.len();
        let d = self.obs_dim;
        // (1) SB3 counts the update before deciding whether the actor's turn has come.
        self.state.updates += 1;
        // (2) Targets: a' = clamp(actor'(s') + clamp(noise), -1, 1), min over the targets.
        let mu = self.actor.forward(
            &self.state.actor_target,
            &batch.obs1,
            n,
            &mut self.target_ws,
        );
        self.next_actions.clear();
        self.next_actions.extend_from_slice(mu);
        self.noise.clear();
        let std = self.noise_std;
        self.noise.extend(
            (0..self.next_actions.len())
                .map(|_| (rng.sample::<f64, _>(StandardNormal) * std) as f32),
        );
        grads::smooth_target_actions(&mut self.next_actions, &self.noise, self.noise_clip);
        grads::critic_input(&batch.obs1, &self.next_actions, d, &mut self.input);
        self.min_q[..n].fill(f32::INFINITY);
        for (i, target) in self.state.critic_targets.iter().enumerate() {
            let q = self
                .critic
                .forward(target, &self.input, n, &mut self.critic_ws[i]);
            for (m, &q) in self.min_q.iter_mut().zip(q) {
                *m = m.min(q);
            }
        }
        grads::targets(
            &batch.rewards,
            &batch.terminals,
            self.gamma,
            &self.min_q[..n],
            &mut self.target_y[..n],
        );
        // (3) Every critic on (s, a), one Adam step each.
        grads::critic_input(&batch.obs0, &batch.actions, d, &mut self.input);
        let (mut critic_loss, mut q_mean) = (0.0f64, 0.0f64);
        for i in 0..self.state.critics.len() {
            let (loss, q) = grads::critic_loss_and_grad(
                &self.critic,
                &self.state.critics[i],
                &self.input,
                &self.target_y[..n],
                &mut self.critic_ws[i],
                &mut self.d_q,
                &mut self.critic_grads,
            );
            critic_loss += loss;
            if i == 0 {
                q_mean = q.iter().map(|&q| f64::from(q)).sum::<f64>() / n as f64;
            }
            let s = &mut self.state;
            s.critic_adams[i].step_torch(&mut s.critics[i], &self.critic_grads);
        }
        // (4) The delayed actor step and the soft updates of every target.
        let mut actor_loss = None;
        if self.state.updates.is_multiple_of(self.policy_delay) {
            let s = &mut self.state;
            actor_loss = Some(grads::actor_loss_and_grad(
                &self.actor,
                &self.critic,
                &s.actor,
                &s.critics[0],
                &batch.obs0,
                &mut self.actor_bufs,
                &mut self.actor_grads,
            ));
            s.actor_adam.step_torch(&mut s.actor, &self.actor_grads);
            for (t, c) in s.critic_targets.iter_mut().zip(&s.critics) {
                soft_update(t, c, self.tau);
            }
            soft_update(&mut s.actor_target, &s.actor, self.tau);
        }
        Td3Stats {
            actor_loss,
            critic_loss,
            q_mean,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::Robot;
    use crate::nn::torch_init_params;
    use rand::SeedableRng;

    fn learner(cfg: &Td3Config) -> Td3Learner {
        let robot = Robot::HALF_CHEETAH;
        let layout = crate::arch::layout(Arch::BASELINE, robot, 16).unwrap();
        let actor = Actor::new(layout, false, 0.0);
        let critic = ValueNet::new(
            "qf",
            robot.obs_dim() + robot.act_dim(),
            &[16, 16],
            false,
            0.0,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let a = torch_init_params(actor.params_info(), &mut rng);
        let cs = (0..cfg.n_critics)
            .map(|_| torch_init_params(critic.params_info(), &mut rng))
            .collect();
        Td3Learner::new(actor, critic, a, cs, cfg)
    }

    fn batch(n: usize, rng: &mut ChaCha8Rng) -> Batch {
        let robot = Robot::HALF_CHEETAH;
        let (d, a) = (robot.obs_dim(), robot.act_dim());
        let mut u =
            |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
        Batch {
            obs0: u(n * d),
            actions: u(n * a),
            rewards: u(n),
            obs1: u(n * d),
            terminals: (0..n).map(|i| if i % 3 == 0 { 1.0 } else { 0.0 }).collect(),
        }
    }

    #[test]
    fn the_actor_and_every_target_move_only_on_every_policy_delayth_update() {
        let cfg = Td3Config {
            batch_size: 8,
            policy_delay: 3,
            ..Default::default()
        };
        let mut l = learner(&cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let b = batch(8, &mut rng);
        for k in 1..=6u64 {
            let before = l.state.clone();
            let s = l.update(&b, &mut rng);
            assert_eq!(l.state.updates, k);
            assert_ne!(
                l.state.critics, before.critics,
                "the critics move every update"
            );
            let delayed = k % 3 == 0;
            assert_eq!(s.actor_loss.is_some(), delayed, "update {k}");
            assert_eq!(l.state.actor != before.actor, delayed, "update {k}");
            assert_eq!(l.state.actor_target != before.actor_target, delayed);
            assert_eq!(l.state.critic_targets != before.critic_targets, delayed);
            assert!(s.critic_loss.is_finite() && s.q_mean.is_finite());
        }
    }

    #[test]
    fn the_critics_are_fitted_to_r_plus_the_discounted_min_of_the_smoothed_targets() {
        // Zero smoothing noise: the targets are the target networks' own, computed here
        // from the networks directly, and the first critic's loss is the mean squared error
        // to them (the step's loss sums the critics').
        let cfg = Td3Config {
            batch_size: 8,
            target_policy_noise: 0.0,
            ..Default::default()
        };
        let mut l = learner(&cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let b = batch(8, &mut rng);
        let (d, a) = (l.actor.obs_dim(), l.actor.act_dim());
        let mut ws = l.actor.workspace(8);
        let mu = l
            .actor
            .forward(&l.state.actor_target, &b.obs1, 8, &mut ws)
            .to_vec();
        let q_of = |params: &[f32], obs: &[f32], act: &[f32]| -> Vec<f32> {
            let mut x = Vec::new();
            for (o, u) in obs.chunks_exact(d).zip(act.chunks_exact(a)) {
                x.extend_from_slice(o);
                x.extend_from_slice(u);
            }
            let mut ws = l.critic.workspace(8);
            l.critic.forward(params, &x, 8, &mut ws).to_vec()
        };
        let (t1, t2) = (
            q_of(&l.state.critic_targets[0], &b.obs1, &mu),
            q_of(&l.state.critic_targets[1], &b.obs1, &mu),
        );
        let y: Vec<f32> = (0..8)
            .map(|k| b.rewards[k] + (1.0 - b.terminals[k]) * 0.99 * t1[k].min(t2[k]))
            .collect();
        let mse = |q: &[f32]| {
            q.iter()
                .zip(&y)
                .map(|(q, y)| f64::from((q - y) * (q - y)))
                .sum::<f64>()
                / 8.0
        };
        let expected = mse(&q_of(&l.state.critics[0], &b.obs0, &b.actions))
            + mse(&q_of(&l.state.critics[1], &b.obs0, &b.actions));
        let s = l.update(&b, &mut rng);
        assert!(
            (s.critic_loss - expected).abs() <= 1e-6 * expected,
            "{} vs {expected}",
            s.critic_loss
        );
    }
}
