//! Time of one full DDPG gradient step (§5-§7) at batch 128, its multiply-add count, and the
//! rate of a plain square sgemm of the same total multiply-adds measured in the same run.
//!
//! The update is written here, against the public `nn` API, as the learner will use it: target
//! actor + target critic on s' (the TD target, no gradient), critic forward+backward on (s, a)
//! with the L2 term, actor forward, critic forward + action gradient on (s, μ(s)), actor
//! backward, two Adam steps, two soft target updates. Inputs are random: timing does not
//! depend on values (no data-dependent branches besides ReLU masks).

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::arch::{Arch, ArchError, layout};
use crate::env::Robot;
use crate::nn::gemm::{self, MatMut, MatRef};
use crate::nn::{Actor, ActorWorkspace, Adam, Critic, CriticWorkspace, add_l2_grad};
use crate::spec::Algorithm;

/// A sampled minibatch, row-major.
#[derive(Clone, Debug)]
pub struct Minibatch {
    /// Rows.
    pub n: usize,
    /// Normalised s, n × obs_dim.
    pub obs0: Vec<f32>,
    /// a in [-1, 1], n × act_dim.
    pub actions: Vec<f32>,
    /// r, n.
    pub rewards: Vec<f32>,
    /// Normalised s', n × obs_dim.
    pub obs1: Vec<f32>,
    /// done as 0/1, n.
    pub terminals: Vec<f32>,
}

impl Minibatch {
    /// Random data of the right shapes.
    pub fn random(n: usize, obs_dim: usize, act_dim: usize, rng: &mut impl Rng) -> Minibatch {
        let mut v = |len: usize, lim: f32| {
            (0..len)
                .map(|_| rng.random_range(-lim..lim))
                .collect::<Vec<f32>>()
        };
        let obs0 = v(n * obs_dim, 3.0);
        let actions = v(n * act_dim, 1.0);
        let rewards = v(n, 2.0);
        let obs1 = v(n * obs_dim, 3.0);
        let terminals = (0..n)
            .map(|i| if i % 50 == 0 { 1.0 } else { 0.0 })
            .collect();
        Minibatch {
            n,
            obs0,
            actions,
            rewards,
            obs1,
            terminals,
        }
    }
}

/// Everything a DDPG learner updates: online and target parameters, optimisers, workspaces
/// and gradient buffers.
pub struct UpdateState {
    /// The actor network.
    pub actor: Actor,
    /// The critic network.
    pub critic: Critic,
    /// Online actor parameters.
    pub actor_p: Vec<f32>,
    /// Target actor parameters.
    pub actor_t: Vec<f32>,
    /// Online critic parameters.
    pub critic_p: Vec<f32>,
    /// Target critic parameters.
    pub critic_t: Vec<f32>,
    /// Actor optimiser.
    pub adam_a: Adam,
    /// Critic optimiser.
    pub adam_c: Adam,
    actor_ws: ActorWorkspace,
    critic_ws: CriticWorkspace,
    grads_a: Vec<f32>,
    grads_c: Vec<f32>,
    y: Vec<f32>,
    d_q: Vec<f32>,
    d_act: Vec<f32>,
    batch: usize,
    gamma: f32,
    tau: f32,
    critic_l2: f32,
    critic_l2_output: bool,
}

/// Why the update could not be benchmarked.
#[derive(Debug, thiserror::Error)]
pub enum UpdateBenchError {
    /// The architecture does not fit the robot.
    #[error(transparent)]
    Arch(#[from] ArchError),
    /// The update written here is DDPG's.
    #[error("the update benchmark times DDPG's update, not {0}'s")]
    NotDdpg(&'static str),
}

impl UpdateState {
    /// Fresh networks for `arch` on `robot` with the widths and rates of `algorithm`, which
    /// must be DDPG (the update written here is DDPG's).
    pub fn new(
        arch: Arch,
        robot: Robot,
        algorithm: &Algorithm,
        rng: &mut impl Rng,
    ) -> Result<Self, UpdateBenchError> {
        let cfg = algorithm
            .ddpg()
            .ok_or(UpdateBenchError::NotDdpg(algorithm.name()))?;
        let eps = cfg.layer_norm_eps as f32;
        let actor = Actor::new(layout(arch, robot, cfg.actor_width)?, cfg.layer_norm, eps);
        let critic = Critic::new(
            robot.obs_dim(),
            robot.act_dim(),
            cfg.critic_width,
            cfg.layer_norm,
            eps,
        );
        let actor_p = actor.init_params(rng);
        let critic_p = critic.init_params(rng);
        let b = cfg.batch_size;
        Ok(UpdateState {
            actor_ws: actor.workspace(b),
            critic_ws: critic.workspace(b),
            grads_a: vec![0.0; actor.num_params()],
            grads_c: vec![0.0; critic.num_params()],
            adam_a: Adam::new(actor.num_params(), cfg.actor_lr),
            adam_c: Adam::new(critic.num_params(), cfg.critic_lr),
            actor_t: actor_p.clone(),
            critic_t: critic_p.clone(),
            y: vec![0.0; b],
            d_q: vec![0.0; b],
            d_act: vec![0.0; b * robot.act_dim()],
            actor,
            critic,
            actor_p,
            critic_p,
            batch: b,
            gamma: cfg.gamma as f32,
            tau: cfg.tau as f32,
            critic_l2: cfg.critic_l2 as f32,
            critic_l2_output: cfg.critic_l2_output,
        })
    }

    /// One gradient step on `mb` (§7 order: targets, both gradients from the pre-update
    /// parameters, Adam on the actor then the critic, soft updates). Returns (critic loss
    /// without L2, actor loss).
    pub fn update(&mut self, mb: &Minibatch) -> (f32, f32) {
        let n = mb.n;
        let (gamma, tau) = (self.gamma, self.tau);
        self.y.resize(n, 0.0);
        self.d_q.resize(n, 0.0);
        self.d_act.resize(n * self.actor.act_dim(), 0.0);
        // (2) TD target y = r + (1 − d)·γ·Q'(s', μ'(s')), a constant.
        let a1 = self
            .actor
            .forward(&self.actor_t, &mb.obs1, n, &mut self.actor_ws);
        let q1 = self
            .critic
            .forward(&self.critic_t, &mb.obs1, a1, n, &mut self.critic_ws);
        for (((y, &r), &d), &q) in self
            .y
            .iter_mut()
            .zip(&mb.rewards)
            .zip(&mb.terminals)
            .zip(q1)
        {
            *y = r + (1.0 - d) * gamma * q;
        }
        // (3a) critic: L = mean (Q(s,a) − y)² + L2
        let q = self.critic.forward(
            &self.critic_p,
            &mb.obs0,
            &mb.actions,
            n,
            &mut self.critic_ws,
        );
        let mut critic_loss = 0.0f32;
        for ((dq, &q), &y) in self.d_q.iter_mut().zip(q).zip(&self.y) {
            let e = q - y;
            critic_loss += e * e;
            *dq = 2.0 * e / n as f32;
        }
        critic_loss /= n as f32;
        self.critic.backward(
            &self.critic_p,
            &mb.obs0,
            &mut self.critic_ws,
            &self.d_q,
            &mut self.grads_c,
            None,
        );
        add_l2_grad(
            self.critic.params_info(),
            &self.critic_p,
            &mut self.grads_c,
            self.critic_l2,
            self.critic_l2_output,
        );
        // (3b) actor: L = −mean Q(s, μ(s)), through the online (pre-update) critic
        let a = self
            .actor
            .forward(&self.actor_p, &mb.obs0, n, &mut self.actor_ws);
        let q_pi = self
            .critic
            .forward(&self.critic_p, &mb.obs0, a, n, &mut self.critic_ws);
        let actor_loss = -q_pi.iter().sum::<f32>() / n as f32;
        self.d_q.fill(-1.0 / n as f32);
        self.critic.backward_actions(
            &self.critic_p,
            &mut self.critic_ws,
            &self.d_q,
            &mut self.d_act,
        );
        self.actor.backward(
            &self.actor_p,
            &mb.obs0,
            &mut self.actor_ws,
            &self.d_act,
            &mut self.grads_a,
        );
        // (4) Adam, actor then critic; (5) the soft target updates (as the learner).
        self.adam_a.step(&mut self.actor_p, &self.grads_a);
        self.adam_c.step(&mut self.critic_p, &self.grads_c);
        crate::nn::soft_update(&mut self.actor_t, &self.actor_p, tau);
        crate::nn::soft_update(&mut self.critic_t, &self.critic_p, tau);
        (critic_loss, actor_loss)
    }
}

/// Result of `wsrl bench update`.
#[derive(Clone, Debug, Serialize)]
pub struct UpdateBench {
    /// Gym id.
    pub env: String,
    /// Architecture id.
    pub arch: String,
    /// Minibatch size.
    pub batch: usize,
    /// Actor parameters.
    pub actor_params: usize,
    /// Critic parameters.
    pub critic_params: usize,
    /// Timing rounds (each: updates, then the plain sgemm).
    pub rounds: usize,
    /// Median time of one update, microseconds.
    pub update_us: f64,
    /// Fastest round's time of one update, microseconds.
    pub update_us_min: f64,
    /// Updates per second (median).
    pub updates_per_s: f64,
    /// Multiply-adds in the matrix products of one update.
    pub macs_per_update: u64,
    /// Rate of the update's multiply-adds, GMAC/s (median).
    pub update_gmacs: f64,
    /// Side of the square plain sgemm (side³ ≈ macs_per_update).
    pub plain_n: usize,
    /// Rate of the plain sgemm, GMAC/s (median).
    pub plain_gmacs: f64,
    /// Median over rounds of update rate / plain rate.
    pub efficiency: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `f` repeatedly for at least `secs` (and at least 3 times); returns seconds per call.
fn time_per_call(secs: f64, mut f: impl FnMut()) -> f64 {
    let start = Instant::now();
    let mut calls = 0u64;
    loop {
        f();
        calls += 1;
        let el = start.elapsed().as_secs_f64();
        if calls >= 3 && el >= secs {
            return el / calls as f64;
        }
    }
}

/// Benchmarks one DDPG update of `arch` on `robot` with `algorithm`'s hyperparameters (DDPG's;
/// batch `batch_size`):
/// `rounds` rounds of ~`secs_per_round` of updates, each followed by the same time of plain
/// sgemm, so both see the same machine load.
pub fn bench_update(
    arch: Arch,
    robot: Robot,
    algorithm: &Algorithm,
    rounds: usize,
    secs_per_round: f64,
) -> Result<UpdateBench, UpdateBenchError> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    let mut st = UpdateState::new(arch, robot, algorithm, &mut rng)?;
    let batch = st.batch;
    let mb = Minibatch::random(batch, robot.obs_dim(), robot.act_dim(), &mut rng);
    for _ in 0..10 {
        st.update(&mb);
    }
    gemm::reset_macs();
    st.update(&mb);
    let macs = gemm::macs_performed();
    let side = (macs as f64).cbrt().round().max(1.0) as usize;
    let a: Vec<f32> = (0..side * side)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let b: Vec<f32> = (0..side * side)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let mut c = vec![0.0f32; side * side];
    let mut plain = || {
        gemm::gemm(
            0.0,
            MatRef::new(&a, side, side),
            MatRef::new(&b, side, side),
            MatMut::new(&mut c, side, side),
        )
    };
    plain();
    let (mut upd, mut pl, mut eff) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..rounds.max(1) {
        let t_u = time_per_call(secs_per_round, || {
            std::hint::black_box(st.update(&mb));
        });
        let t_p = time_per_call(secs_per_round, &mut plain);
        let (ru, rp) = (macs as f64 / t_u, (side * side * side) as f64 / t_p);
        upd.push(t_u);
        pl.push(rp);
        eff.push(ru / rp);
    }
    let t_min = upd.iter().copied().fold(f64::INFINITY, f64::min);
    let t_med = median(upd);
    Ok(UpdateBench {
        env: robot.id().into(),
        arch: arch.id().into(),
        batch,
        actor_params: st.actor.num_params(),
        critic_params: st.critic.num_params(),
        rounds: rounds.max(1),
        update_us: t_med * 1e6,
        update_us_min: t_min * 1e6,
        updates_per_s: 1.0 / t_med,
        macs_per_update: macs,
        update_gmacs: macs as f64 / t_med / 1e9,
        plain_n: side,
        plain_gmacs: median(pl) / 1e9,
        efficiency: median(eff),
    })
}

/// One row of the backend comparison.
#[derive(Clone, Debug, Serialize)]
pub struct BackendRow {
    /// `m x k x n`.
    pub shape: String,
    /// What the product is in the update.
    pub role: String,
    /// Our [`gemm::gemm`] (the hand-written AVX-512 kernel where the CPU has it), GMAC/s.
    pub gemm_gmacs: f64,
    /// `matrixmultiply::sgemm` called directly on the same buffers, GMAC/s.
    pub matrixmultiply_gmacs: f64,
    /// nalgebra's `gemm` on the same buffers (as the column-major transposed product), GMAC/s.
    pub nalgebra_gmacs: f64,
}

/// Times our [`gemm::gemm`] against `matrixmultiply::sgemm` and nalgebra's `gemm` on the
/// row-major products of an update of a net with `obs_dim`/`act_dim` at `batch` rows.
pub fn compare_backends(
    batch: usize,
    obs_dim: usize,
    act_dim: usize,
    secs: f64,
) -> Vec<BackendRow> {
    use nalgebra::{DMatrixView, DMatrixViewMut};
    let shapes = [
        (batch, obs_dim, 128, "actor layer 1 forward"),
        (batch, 128, 128, "actor layer 2 forward / dX"),
        (batch, 128, act_dim, "actor output forward"),
        (128, batch, 128, "kernel gradient XᵀdZ (as a plain product)"),
        (batch, obs_dim, 64, "critic layer 1 forward"),
        (batch, 64 + act_dim, 64, "critic layer 2 forward"),
        (batch, 64, 1, "critic output forward"),
        (batch, 128, 32, "controller branch forward"),
        (4 * batch, 32, 2, "stacked controller output forward"),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    shapes
        .iter()
        .map(|&(m, k, n, role)| {
            let a: Vec<f32> = (0..m * k).map(|_| rng.random_range(-1.0..1.0)).collect();
            let b: Vec<f32> = (0..k * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut c = vec![0.0f32; m * n];
            let macs = (m * k * n) as f64;
            let t_mm = time_per_call(secs, || {
                gemm::gemm(
                    0.0,
                    MatRef::new(&a, m, k),
                    MatRef::new(&b, k, n),
                    MatMut::new(&mut c, m, n),
                );
            });
            let t_raw = time_per_call(secs, || {
                // SAFETY: row-major m×k, k×n and m×n buffers of exactly those sizes.
                unsafe {
                    matrixmultiply::sgemm(
                        m,
                        k,
                        n,
                        1.0,
                        a.as_ptr(),
                        k as isize,
                        1,
                        b.as_ptr(),
                        n as isize,
                        1,
                        0.0,
                        c.as_mut_ptr(),
                        n as isize,
                        1,
                    )
                }
            });
            // nalgebra is column-major: the row-major C = A·B is the column-major Cᵀ = Bᵀ·Aᵀ on
            // the same buffers.
            let at = DMatrixView::from_slice(&a, k, m);
            let bt = DMatrixView::from_slice(&b, n, k);
            let t_na = time_per_call(secs, || {
                let mut ct = DMatrixViewMut::from_slice(&mut c, n, m);
                ct.gemm(1.0, &bt, &at, 0.0);
            });
            BackendRow {
                shape: format!("{m}x{k}x{n}"),
                role: role.into(),
                gemm_gmacs: macs / t_mm / 1e9,
                matrixmultiply_gmacs: macs / t_raw / 1e9,
                nalgebra_gmacs: macs / t_na / 1e9,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ddpg::DdpgConfig;

    #[test]
    fn update_runs_and_learns_a_fixed_batch() {
        let cfg = Algorithm::Ddpg(DdpgConfig {
            batch_size: 16,
            ..DdpgConfig::default()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut st = UpdateState::new(
            Arch::COMMANDER2_CONTROLLER2,
            Robot::WALKER2D,
            &cfg,
            &mut rng,
        )
        .unwrap();
        let mb = Minibatch::random(16, 17, 6, &mut rng);
        let (first, _) = st.update(&mb);
        let mut last = first;
        for _ in 0..200 {
            last = st.update(&mb).0;
        }
        assert!(
            last.is_finite() && last < 0.5 * first,
            "critic loss {first} -> {last}"
        );
        assert_eq!(st.adam_a.t(), 201);
        // targets moved toward the online nets but are not equal to them
        assert!(st.actor_t != st.actor_p);
    }

    #[test]
    fn nalgebra_views_compute_the_same_product() {
        use nalgebra::{DMatrixView, DMatrixViewMut};
        let (m, k, n) = (5, 4, 3);
        let a: Vec<f32> = (0..m * k).map(|i| i as f32 * 0.5).collect();
        let b: Vec<f32> = (0..k * n).map(|i| 1.0 - i as f32 * 0.25).collect();
        let mut c1 = vec![0.0f32; m * n];
        let mut c2 = vec![0.0f32; m * n];
        gemm::gemm(
            0.0,
            MatRef::new(&a, m, k),
            MatRef::new(&b, k, n),
            MatMut::new(&mut c1, m, n),
        );
        let mut ct = DMatrixViewMut::from_slice(&mut c2, n, m);
        ct.gemm(
            1.0,
            &DMatrixView::from_slice(&b, n, k),
            &DMatrixView::from_slice(&a, k, m),
            0.0,
        );
        assert_eq!(c1, c2);
    }
}
