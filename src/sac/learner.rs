//! The SAC learner: the actor (a Gaussian head over any architecture), the critics and their
//! targets, the entropy coefficient, their optimisers, and one gradient step in the order
//! Stable-Baselines3 2.9 runs it (`sac/sac.py`, `SAC.train`):
//!
//! 1. draw `a~ ~ pi(.|s)` and its log-probability (kept for step 4);
//! 2. the entropy coefficient's loss `-log(alpha) (log pi(a~|s) + target)`: one Adam step;
//! 3. the critics' targets `r + gamma (1 - d) (min_i Q'_i(s', a') - alpha log pi(a'|s'))`, `a'
//!    ~ pi(.|s')`, with the alpha of before step 2; one Adam step of every critic on
//!    `0.5 sum_i mean (Q_i(s, a) - y)^2`;
//! 4. the actor's loss `mean(alpha log pi(a~|s) - min_i Q_i(s, a~))` through the critics as
//!    step 3 left them; one Adam step;
//! 5. soft updates of the critics' targets (the actor has none).
//!
//! Adam adds its ε (1e-8) to the uncorrected sqrt(v), as the DDPG code's; torch adds it to the
//! bias-corrected one ([`Adam::step_torch`]): at SAC's ε the two differ only where
//! |gradient| ~ 1e-8.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::SacConfig;
use super::squashed::{self, SquashedDraw};
use crate::nn::{Actor, ActorWorkspace, Adam, ValueNet, ValueWorkspace, soft_update};
use crate::run::memory::Batch;

/// Parameters and optimiser state: everything of the learner a checkpoint must hold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SacState {
    /// The actor's parameters (a Gaussian head: means, then log-stds).
    pub actor: Vec<f32>,
    /// Each critic's parameters.
    pub critics: Vec<Vec<f32>>,
    /// Each critic's target.
    pub critic_targets: Vec<Vec<f32>>,
    /// log(alpha), the entropy coefficient's logarithm.
    pub log_ent_coef: f32,
    /// Actor optimiser.
    pub actor_adam: Adam,
    /// One optimiser per critic (Adam is element-wise: the same as SB3's one over both).
    pub critic_adams: Vec<Adam>,
    /// The entropy coefficient's optimiser.
    pub ent_coef_adam: Adam,
}

/// What one gradient step measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SacStats {
    /// mean(alpha log pi - min Q).
    pub actor_loss: f64,
    /// 0.5 sum_i mean (Q_i - y)^2.
    pub critic_loss: f64,
    /// mean Q_1(s, a) on the batch.
    pub q_mean: f64,
    /// alpha used in this step.
    pub ent_coef: f64,
}

/// Networks, state and the preallocated buffers of the update.
pub struct SacLearner {
    /// The actor (Gaussian head).
    pub actor: Actor,
    /// The critic structure (all critics share it).
    pub critic: ValueNet,
    /// Parameters and optimisers.
    pub state: SacState,
    act_dim: usize,
    obs_dim: usize,
    gamma: f32,
    tau: f32,
    target_entropy: f64,
    actor_ws: ActorWorkspace,
    next_actor_ws: ActorWorkspace,
    critic_ws: Vec<ValueWorkspace>,
    input: Vec<f32>,
    target_y: Vec<f32>,
    d_q: Vec<f32>,
    critic_grads: Vec<f32>,
    actor_grads: Vec<f32>,
    d_head: Vec<f32>,
    head64: Vec<f64>,
    noise: Vec<f64>,
}

impl SacLearner {
    /// Builds the learner around initial parameters (critic targets start equal to the
    /// critics, log(alpha) at log of the configured initial coefficient).
    pub fn new(
        actor: Actor,
        critic: ValueNet,
        actor_params: Vec<f32>,
        critic_params: Vec<Vec<f32>>,
        cfg: &SacConfig,
    ) -> Self {
        let lr = cfg.learning_rate;
        let state = SacState {
            actor_adam: Adam::new(actor_params.len(), lr),
            critic_adams: critic_params
                .iter()
                .map(|p| Adam::new(p.len(), lr))
                .collect(),
            ent_coef_adam: Adam::new(1, lr),
            log_ent_coef: cfg.initial_ent_coef.ln() as f32,
            critic_targets: critic_params.clone(),
            critics: critic_params,
            actor: actor_params,
        };
        Self::from_state(actor, critic, state, cfg)
    }

    /// Rebuilds the learner from checkpointed state.
    pub fn from_state(actor: Actor, critic: ValueNet, state: SacState, cfg: &SacConfig) -> Self {
        let b = cfg.batch_size;
        let a = actor.act_dim() / 2;
        let d = actor.obs_dim();
        SacLearner {
            actor_ws: actor.workspace(b),
            next_actor_ws: actor.workspace(b),
            critic_ws: (0..state.critics.len())
                .map(|_| critic.workspace(b))
                .collect(),
            input: vec![0.0; b * (d + a)],
            target_y: vec![0.0; b],
            d_q: vec![0.0; b],
            critic_grads: vec![0.0; critic.num_params()],
            actor_grads: vec![0.0; actor.num_params()],
            d_head: vec![0.0; b * 2 * a],
            head64: vec![0.0; b * 2 * a],
            noise: vec![0.0; b * a],
            act_dim: a,
            obs_dim: d,
            gamma: cfg.gamma as f32,
            tau: cfg.tau as f32,
            target_entropy: cfg.target_entropy_per_dim * a as f64,
            actor,
            critic,
            state,
        }
    }

    /// The entropy coefficient alpha.
    pub fn ent_coef(&self) -> f64 {
        f64::from(self.state.log_ent_coef).exp()
    }

    /// Draws `n` reparameterised actions of the actor at `obs` with noise from `rng`, using
    /// workspace `which` (0: the batch's s, kept for the actor's backward; 1: s').
    fn sample(
        &mut self,
        obs: &[f32],
        n: usize,
        which: usize,
        rng: &mut ChaCha8Rng,
    ) -> SquashedDraw {
        let a = self.act_dim;
        let ws = if which == 0 {
            &mut self.actor_ws
        } else {
            &mut self.next_actor_ws
        };
        let head = self.actor.forward(&self.state.actor, obs, n, ws);
        self.head64.clear();
        self.head64.extend(head.iter().map(|&x| f64::from(x)));
        self.noise.clear();
        self.noise
            .extend((0..n * a).map(|_| rng.sample::<f64, _>(StandardNormal)));
        squashed::draw(&self.head64, &self.noise, a)
    }

    /// `[obs | actions]` rows into the critics' input buffer.
    fn fill_input(&mut self, obs: &[f32], actions: impl Iterator<Item = f32>, n: usize) {
        let (d, a) = (self.obs_dim, self.act_dim);
        self.input.resize(n * (d + a), 0.0);
        let mut actions = actions;
        for (row, o) in self.input.chunks_exact_mut(d + a).zip(obs.chunks_exact(d)) {
            row[..d].copy_from_slice(o);
            for x in &mut row[d..] {
                *x = actions.next().unwrap_or(0.0);
            }
        }
    }

    /// One SAC gradient step on `batch` (observations as the policy sees them), its draws
    /// from `rng`.
    pub fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> SacStats {
        let n = batch.rewards.len();
        let nf = n as f64;
        let (d, a) = (self.obs_dim, self.act_dim);
        // (1) a~ ~ pi(.|s), kept with its workspace for step 4.
        let pi = self.sample(&batch.obs0, n, 0, rng);
        // (2) The entropy coefficient: alpha for this step, then its Adam step.
        let alpha = self.ent_coef();
        let mean_lp_target = pi
            .log_prob
            .iter()
            .map(|lp| lp + self.target_entropy)
            .sum::<f64>()
            / nf;
        let s = &mut self.state;
        let mut log_alpha = [s.log_ent_coef];
        s.ent_coef_adam
            .step(&mut log_alpha, &[-(mean_lp_target as f32)]);
        s.log_ent_coef = log_alpha[0];
        // (3) Targets from the target critics at (s', a'), a' ~ pi(.|s').
        let next = self.sample(&batch.obs1, n, 1, rng);
        self.fill_input(&batch.obs1, next.actions.iter().map(|&x| x as f32), n);
        let mut min_q = vec![f32::INFINITY; n];
        for (i, target) in self.state.critic_targets.iter().enumerate() {
            let q = self
                .critic
                .forward(target, &self.input, n, &mut self.critic_ws[i]);
            for (m, &q) in min_q.iter_mut().zip(q) {
                *m = m.min(q);
            }
        }
        for (k, y) in self.target_y[..n].iter_mut().enumerate() {
            let soft = min_q[k] - (alpha * next.log_prob[k]) as f32;
            *y = batch.rewards[k] + (1.0 - batch.terminals[k]) * self.gamma * soft;
        }
        // The critics on (s, a): gradient of 0.5 mean (Q_i - y)^2 each, one Adam step each.
        self.fill_input(&batch.obs0, batch.actions.iter().copied(), n);
        let (mut critic_loss, mut q_mean) = (0.0f64, 0.0f64);
        for i in 0..self.state.critics.len() {
            let q = self.critic.forward(
                &self.state.critics[i],
                &self.input,
                n,
                &mut self.critic_ws[i],
            );
            for (k, (&q, &y)) in q.iter().zip(&self.target_y).enumerate() {
                let e = q - y;
                critic_loss += 0.5 * f64::from(e * e) / nf;
                if i == 0 {
                    q_mean += f64::from(q) / nf;
                }
                self.d_q[k] = e / n as f32;
            }
            self.critic.backward(
                &self.state.critics[i],
                &mut self.critic_ws[i],
                &self.d_q[..n],
                Some(&mut self.critic_grads),
                None,
            );
            let s = &mut self.state;
            s.critic_adams[i].step(&mut s.critics[i], &self.critic_grads);
        }
        // (4) The actor: mean(alpha log pi(a~|s) - min_i Q_i(s, a~)), the critics updated.
        self.fill_input(&batch.obs0, pi.actions.iter().map(|&x| x as f32), n);
        let mut q_pi = vec![f32::INFINITY; n];
        let mut argmin = vec![0usize; n];
        for i in 0..self.state.critics.len() {
            let q = self.critic.forward(
                &self.state.critics[i],
                &self.input,
                n,
                &mut self.critic_ws[i],
            );
            for (k, &q) in q.iter().enumerate() {
                if q < q_pi[k] {
                    q_pi[k] = q;
                    argmin[k] = i;
                }
            }
        }
        let actor_loss = pi
            .log_prob
            .iter()
            .zip(&q_pi)
            .map(|(lp, &q)| alpha * lp - f64::from(q))
            .sum::<f64>()
            / nf;
        // dL/da~ through the critic that gave each row's minimum.
        let mut d_actions = vec![0.0f64; n * a];
        for i in 0..self.state.critics.len() {
            if !argmin.contains(&i) {
                continue;
            }
            for (k, dq) in self.d_q[..n].iter_mut().enumerate() {
                *dq = if argmin[k] == i { -1.0 / n as f32 } else { 0.0 };
            }
            let dx = self
                .critic
                .backward(
                    &self.state.critics[i],
                    &mut self.critic_ws[i],
                    &self.d_q[..n],
                    None,
                    Some(d),
                )
                .expect("input gradient asked for");
            for (row, dxr) in d_actions.chunks_exact_mut(a).zip(dx.chunks_exact(a)) {
                for (o, &g) in row.iter_mut().zip(dxr) {
                    *o += f64::from(g);
                }
            }
        }
        let d_log_prob = vec![alpha / nf; n];
        let d_head = pi.backward(&d_actions, &d_log_prob);
        self.d_head.clear();
        self.d_head.extend(d_head.iter().map(|&x| x as f32));
        self.actor.backward(
            &self.state.actor,
            &batch.obs0,
            &mut self.actor_ws,
            &self.d_head,
            &mut self.actor_grads,
        );
        let s = &mut self.state;
        s.actor_adam.step(&mut s.actor, &self.actor_grads);
        // (5) Critic targets track the critics.
        for (t, c) in s.critic_targets.iter_mut().zip(&s.critics) {
            soft_update(t, c, self.tau);
        }
        SacStats {
            actor_loss,
            critic_loss,
            q_mean,
            ent_coef: alpha,
        }
    }
}
