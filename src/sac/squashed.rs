//! SAC's squashed Gaussian policy, over the outputs of a Gaussian head
//! ([`crate::nn::ActorLayout::gaussian`]: each joint's mean, then its log-std): the
//! reparameterised draw `tanh(mean + std * noise)`, its log-probability, and the gradient of a
//! loss of both back to the head's outputs.
//!
//! As Stable-Baselines3 2.9 computes it (`sac/policies.py`, `common/distributions.py`,
//! `SquashedDiagGaussianDistribution`): the log-std is clamped to [`LOG_STD_MIN`,
//! `LOG_STD_MAX`] before use, and the tanh correction is `sum(log(1 - a^2 + 1e-6))`.
//! Written by hand, beside the hand-written networks it sits on, because it is a few lines of
//! arithmetic whose gradient the networks' backward pass must be fed exactly.

/// Lowest log-std (SB3's `LOG_STD_MIN`).
pub const LOG_STD_MIN: f64 = -20.0;
/// Highest log-std (SB3's `LOG_STD_MAX`).
pub const LOG_STD_MAX: f64 = 2.0;
/// The tanh correction's guard against `log(0)` (SB3's `epsilon`).
pub const SQUASH_EPS: f64 = 1e-6;

const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// A batch of draws, with what their gradient needs.
#[derive(Clone, Debug)]
pub struct SquashedDraw {
    act_dim: usize,
    /// `batch x act_dim` actions in (-1, 1).
    pub actions: Vec<f64>,
    /// Per row, the log-probability of its action.
    pub log_prob: Vec<f64>,
    noise: Vec<f64>,
    std: Vec<f64>,
    /// Whether each log-std was inside the clamp (else its gradient is zero).
    inside: Vec<bool>,
}

/// Draws `batch` actions from a Gaussian head's outputs `head` (`batch x 2 act_dim`: means,
/// then log-stds) with standard-normal `noise` (`batch x act_dim`).
pub fn draw(head: &[f64], noise: &[f64], act_dim: usize) -> SquashedDraw {
    let batch = noise.len() / act_dim;
    assert_eq!(
        head.len(),
        batch * 2 * act_dim,
        "head must be batch x 2 act_dim"
    );
    let n = batch * act_dim;
    let (mut actions, mut std, mut inside) = (vec![0.0; n], vec![0.0; n], vec![false; n]);
    let mut log_prob = vec![0.0; batch];
    for r in 0..batch {
        let row = &head[r * 2 * act_dim..(r + 1) * 2 * act_dim];
        let (mean, log_std) = row.split_at(act_dim);
        for j in 0..act_dim {
            let k = r * act_dim + j;
            let ls = log_std[j].clamp(LOG_STD_MIN, LOG_STD_MAX);
            inside[k] = (LOG_STD_MIN..=LOG_STD_MAX).contains(&log_std[j]);
            std[k] = ls.exp();
            let eps = noise[k];
            let a = (mean[j] + std[k] * eps).tanh();
            actions[k] = a;
            // log N(u; mean, std) with u - mean = std * eps, then the tanh correction.
            log_prob[r] += -0.5 * eps * eps - ls - HALF_LN_2PI - (1.0 - a * a + SQUASH_EPS).ln();
        }
    }
    SquashedDraw {
        act_dim,
        actions,
        log_prob,
        noise: noise.to_vec(),
        std,
        inside,
    }
}

impl SquashedDraw {
    /// The gradient of a loss with `d_actions = dL/d(actions)` and `d_log_prob =
    /// dL/d(log_prob)` with respect to the head's outputs (`batch x 2 act_dim`), the noise
    /// held fixed (the reparameterisation trick).
    pub fn backward(&self, d_actions: &[f64], d_log_prob: &[f64]) -> Vec<f64> {
        let a_dim = self.act_dim;
        let batch = self.log_prob.len();
        assert_eq!(d_actions.len(), batch * a_dim);
        assert_eq!(d_log_prob.len(), batch);
        let mut d_head = vec![0.0; batch * 2 * a_dim];
        for r in 0..batch {
            for j in 0..a_dim {
                let k = r * a_dim + j;
                let a = self.actions[k];
                let da_du = 1.0 - a * a;
                // d/du of -log(1 - tanh(u)^2 + eps).
                let dcorr_du = 2.0 * a * da_du / (da_du + SQUASH_EPS);
                let d_u = d_actions[k] * da_du + d_log_prob[r] * dcorr_du;
                d_head[r * 2 * a_dim + j] = d_u;
                // u = mean + exp(ls) * eps; the Gaussian term's -eps^2/2 does not move, its
                // -ls does.
                if self.inside[k] {
                    d_head[r * 2 * a_dim + a_dim + j] =
                        d_u * self.std[k] * self.noise[k] - d_log_prob[r];
                }
            }
        }
        d_head
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    #[test]
    fn the_log_probability_is_the_density_of_the_squashed_action() {
        // One joint: p(a) = N(atanh a; m, s) / (1 - a^2), up to SB3's 1e-6 in the correction.
        let (m, ls, eps) = (0.3, -0.7_f64, 0.8);
        let d = draw(&[m, ls], &[eps], 1);
        let s = ls.exp();
        let u = m + s * eps;
        let a = u.tanh();
        let density =
            (-0.5 * ((u - m) / s).powi(2)).exp() / (s * (2.0 * std::f64::consts::PI).sqrt());
        assert!((d.actions[0] - a).abs() < 1e-15);
        let want = (density / (1.0 - a * a + SQUASH_EPS)).ln();
        assert!(
            (d.log_prob[0] - want).abs() < 1e-12,
            "{} vs {want}",
            d.log_prob[0]
        );
    }

    #[test]
    fn gradients_match_finite_differences() {
        let (batch, a_dim) = (4, 3);
        let mut seed = 7;
        let mut head: Vec<f64> = (0..batch * 2 * a_dim).map(|_| lcg(&mut seed)).collect();
        // One log-std past the clamp (below it, so that its joint's u stays where finite
        // differences of tanh's tail are still accurate): its gradient is zero.
        head[2 * a_dim - 1] = -25.0;
        let noise: Vec<f64> = (0..batch * a_dim).map(|_| 1.5 * lcg(&mut seed)).collect();
        let ca: Vec<f64> = (0..batch * a_dim).map(|_| lcg(&mut seed)).collect();
        let cl: Vec<f64> = (0..batch).map(|_| lcg(&mut seed)).collect();
        let loss = |h: &[f64]| {
            let d = draw(h, &noise, a_dim);
            let la: f64 = d.actions.iter().zip(&ca).map(|(a, c)| a * c).sum();
            let ll: f64 = d.log_prob.iter().zip(&cl).map(|(l, c)| l * c).sum();
            la + ll
        };
        let g = draw(&head, &noise, a_dim).backward(&ca, &cl);
        assert_eq!(g[2 * a_dim - 1], 0.0);
        for i in 0..head.len() {
            let h = 1e-6;
            let (mut hp, mut hm) = (head.clone(), head.clone());
            hp[i] += h;
            hm[i] -= h;
            let fd = (loss(&hp) - loss(&hm)) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() < 1e-7 * (1.0 + fd.abs()),
                "{i}: fd {fd} vs {}",
                g[i]
            );
        }
    }
}
