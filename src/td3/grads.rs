//! TD3's losses and their gradients, the only arithmetic of the update not in the networks:
//! the smoothed target actions, the clipped double-Q targets, each critic's squared TD error
//! and the actor's `-Q_1(s, mu(s))` through the first critic. As Stable-Baselines3 2.9 writes
//! them (`td3/td3.py`, `TD3.train`):
//!
//! ```text
//! noise = clamp(N(0, target_policy_noise), -target_noise_clip, target_noise_clip)
//! a'    = clamp(actor_target(s') + noise, -1, 1)
//! y     = r + (1 - done) * gamma * min_i Q'_i(s', a')
//! critic_loss = sum_i mean((Q_i(s, a) - y)^2)          # F.mse_loss, no 1/2
//! actor_loss  = -mean(Q_1(s, actor(s)))                # critic.q1_forward
//! ```
//!
//! The two gradients are generic over the scalar so that the finite-difference checks below
//! run them in f64, the learner in f32.

use crate::nn::{ActorOf, ActorWorkspaceOf, Real, ValueNetOf, ValueWorkspaceOf};

/// Target policy smoothing, in place on the target actor's actions `mu` (`batch x act_dim`):
/// `clamp(mu + clamp(noise, -clip, clip), -1, 1)`.
pub fn smooth_target_actions(mu: &mut [f32], noise: &[f32], clip: f32) {
    assert_eq!(mu.len(), noise.len(), "one noise value per action");
    for (m, &e) in mu.iter_mut().zip(noise) {
        *m = (*m + e.clamp(-clip, clip)).clamp(-1.0, 1.0);
    }
}

/// The clipped double-Q targets `y = r + (1 - done) gamma min_q`, in f32 as torch computes
/// them (`(1 - done) * gamma` first).
pub fn targets(rewards: &[f32], terminals: &[f32], gamma: f32, min_q: &[f32], y: &mut [f32]) {
    for (((y, &r), &d), &q) in y.iter_mut().zip(rewards).zip(terminals).zip(min_q) {
        *y = r + (1.0 - d) * gamma * q;
    }
}

/// `[obs | actions]` rows (`batch x (obs_dim + act_dim)`) into `input`: a critic's input.
pub fn critic_input<T: Real>(obs: &[T], actions: &[T], obs_dim: usize, input: &mut Vec<T>) {
    let n = obs.len() / obs_dim;
    let a = actions.len() / n.max(1);
    input.clear();
    for (o, act) in obs.chunks_exact(obs_dim).zip(actions.chunks_exact(a)) {
        input.extend_from_slice(o);
        input.extend_from_slice(act);
    }
}

/// One critic's loss `mean((Q(x) - y)^2)` at the input rows `x` (`batch x in_dim`), with its
/// gradient **written** into `grads` (`d_q`: scratch of `batch`). Afterwards `ws` holds this
/// forward pass; returns the loss and the critic's values.
pub fn critic_loss_and_grad<T: Real>(
    critic: &ValueNetOf<T>,
    params: &[T],
    x: &[T],
    y: &[T],
    ws: &mut ValueWorkspaceOf<T>,
    d_q: &mut Vec<T>,
    grads: &mut [T],
) -> (f64, Vec<T>) {
    let n = y.len();
    let q = critic.forward(params, x, n, ws).to_vec();
    let scale = T::from_f64(2.0 / n as f64);
    d_q.clear();
    let mut loss = 0.0f64;
    for (&q, &y) in q.iter().zip(y) {
        let e = q - y;
        loss += (e * e).to_f64();
        d_q.push(scale * e);
    }
    critic.backward(params, ws, d_q, Some(grads), None);
    (loss / n as f64, q)
}

/// The buffers of [`actor_loss_and_grad`], for batches of up to `batch` rows.
pub struct ActorGradBufs<T: Real> {
    actor_ws: ActorWorkspaceOf<T>,
    critic_ws: ValueWorkspaceOf<T>,
    input: Vec<T>,
    d_q: Vec<T>,
    d_actions: Vec<T>,
}

impl<T: Real> ActorGradBufs<T> {
    /// For `actor` and `critic` at batches of up to `batch`.
    pub fn new(actor: &ActorOf<T>, critic: &ValueNetOf<T>, batch: usize) -> Self {
        ActorGradBufs {
            actor_ws: actor.workspace(batch),
            critic_ws: critic.workspace(batch),
            input: Vec::with_capacity(batch * critic.in_dim()),
            d_q: Vec::with_capacity(batch),
            d_actions: Vec::with_capacity(batch * actor.act_dim()),
        }
    }
}

/// The actor's loss `-mean(Q_1(s, actor(s)))` at the observations `obs` (`batch x obs_dim`),
/// with its gradient to the actor's parameters **written** into `grads`: the critic's gradient
/// to its action columns (input only, its own parameters untouched), through the actor's
/// backward pass.
pub fn actor_loss_and_grad<T: Real>(
    actor: &ActorOf<T>,
    critic: &ValueNetOf<T>,
    actor_params: &[T],
    critic_params: &[T],
    obs: &[T],
    bufs: &mut ActorGradBufs<T>,
    grads: &mut [T],
) -> f64 {
    let d = actor.obs_dim();
    let n = obs.len() / d;
    let mu = actor.forward(actor_params, obs, n, &mut bufs.actor_ws);
    critic_input(obs, mu, d, &mut bufs.input);
    let q = critic.forward(critic_params, &bufs.input, n, &mut bufs.critic_ws);
    let loss = -q.iter().map(|q| q.to_f64()).sum::<f64>() / n as f64;
    bufs.d_q.clear();
    bufs.d_q.resize(n, T::from_f64(-1.0 / n as f64));
    let d_a = critic
        .backward(critic_params, &mut bufs.critic_ws, &bufs.d_q, None, Some(d))
        .expect("the action columns' gradient was asked for");
    bufs.d_actions.clear();
    bufs.d_actions.extend_from_slice(d_a);
    actor.backward(
        actor_params,
        obs,
        &mut bufs.actor_ws,
        &bufs.d_actions,
        grads,
    );
    loss
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::Robot;
    use crate::nn::torch_init_params;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_target_is_r_plus_discounted_min_of_the_smoothed_targets() {
        // Two rows, two joints: noise beyond the clip is clipped, then the action is.
        let mut mu = vec![0.75f32, -0.25, 0.125, -0.75];
        smooth_target_actions(&mut mu, &[0.75, 0.125, -0.375, -0.5], 0.5);
        assert_eq!(mu, [1.0, -0.125, -0.25, -1.0]);
        // y = r + (1 - d) gamma min(Q'_1, Q'_2): a terminal row keeps its reward alone.
        let (q1, q2) = ([10.0f32, 4.0], [8.0f32, 6.0]);
        let min_q: Vec<f32> = q1.iter().zip(&q2).map(|(a, b)| a.min(*b)).collect();
        let mut y = [0.0f32; 2];
        targets(&[1.0, -2.0], &[0.0, 1.0], 0.5, &min_q, &mut y);
        assert_eq!(y, [1.0 + 0.5 * 8.0, -2.0]);
    }

    /// A baseline or commander-controller actor and a critic over its actions, in f64, with
    /// PyTorch-initialised parameters.
    fn nets(arch: Arch, seed: u64) -> (ActorOf<f64>, ValueNetOf<f64>, Vec<f64>, Vec<f64>) {
        let robot = Robot::HALF_CHEETAH;
        let layout = crate::arch::layout(arch, robot, 16).unwrap();
        let actor = ActorOf::<f64>::new(layout, false, 0.0);
        let critic = ValueNetOf::<f64>::new(
            "qf",
            robot.obs_dim() + robot.act_dim(),
            &[12, 10],
            false,
            0.0,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let a = torch_init_params(actor.params_info(), &mut rng);
        let c = torch_init_params(critic.params_info(), &mut rng);
        (actor, critic, a, c)
    }

    fn uniform(n: usize, scale: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
        (0..n).map(|_| rng.random_range(-scale..scale)).collect()
    }

    /// Central differences of `loss` at a spread of parameter indices, against `grads`.
    fn check_fd(params: &[f64], grads: &[f64], mut loss: impl FnMut(&[f64]) -> f64, what: &str) {
        const H: f64 = 1e-6;
        let scale = grads.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(scale > 0.0, "{what}: an all-zero gradient checks nothing");
        let mut p = params.to_vec();
        let step = (params.len() / 97).max(1);
        for i in (0..params.len()).step_by(step) {
            p[i] = params[i] + H;
            let up = loss(&p);
            p[i] = params[i] - H;
            let down = loss(&p);
            p[i] = params[i];
            let fd = (up - down) / (2.0 * H);
            assert!(
                (grads[i] - fd).abs() <= 1e-5 * fd.abs() + 1e-7 * scale,
                "{what} parameter {i}: analytic {} vs finite difference {fd}",
                grads[i]
            );
        }
    }

    #[test]
    fn the_critic_gradient_matches_finite_differences() {
        let (_, critic, _, theta) = nets(Arch::BASELINE, 1);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let n = 6;
        let x = uniform(n * critic.in_dim(), 1.5, &mut rng);
        let y = uniform(n, 2.0, &mut rng);
        let mut ws = critic.workspace(n);
        let (mut d_q, mut g) = (Vec::new(), vec![f64::NAN; critic.num_params()]);
        let (loss, q) = critic_loss_and_grad(&critic, &theta, &x, &y, &mut ws, &mut d_q, &mut g);
        let direct = q.iter().zip(&y).map(|(q, y)| (q - y).powi(2)).sum::<f64>() / n as f64;
        assert!((loss - direct).abs() <= 1e-12 * direct.abs());
        let mut ws2 = critic.workspace(n);
        check_fd(
            &theta,
            &g,
            |t| {
                let q = critic.forward(t, &x, n, &mut ws2);
                q.iter().zip(&y).map(|(q, y)| (q - y).powi(2)).sum::<f64>() / n as f64
            },
            "critic",
        );
    }

    #[test]
    fn the_actor_gradient_through_the_first_critic_matches_finite_differences() {
        for (k, arch) in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER2]
            .into_iter()
            .enumerate()
        {
            let (actor, critic, theta, phi) = nets(arch, 10 + k as u64);
            let mut rng = ChaCha8Rng::seed_from_u64(20 + k as u64);
            let n = 5;
            let obs = uniform(n * actor.obs_dim(), 1.0, &mut rng);
            let mut bufs = ActorGradBufs::new(&actor, &critic, n);
            let mut g = vec![f64::NAN; actor.num_params()];
            let loss = actor_loss_and_grad(&actor, &critic, &theta, &phi, &obs, &mut bufs, &mut g);
            assert!(loss.is_finite());
            let mut bufs2 = ActorGradBufs::new(&actor, &critic, n);
            let mut scratch = vec![0.0; actor.num_params()];
            check_fd(
                &theta,
                &g,
                |t| actor_loss_and_grad(&actor, &critic, t, &phi, &obs, &mut bufs2, &mut scratch),
                arch.id(),
            );
        }
    }
}
