//! Adam on a flat parameter vector, exactly as the original's `mpi_adam.py` (§6).
//!
//! `t ← t+1; m ← β1·m + (1−β1)·g; v ← β2·v + (1−β2)·g²;
//! α_t = α·sqrt(1−β2^t)/(1−β1^t); θ ← θ − α_t·m/(sqrt(v) + ε)`, with ε added to the
//! *uncorrected* sqrt(v). The original computes α_t as a Python float and everything else in
//! NumPy float32 (m, v, g, θ are float32 arrays and scalars are cast to float32), so we do the
//! same: α_t in f64, rounded once to f32, the rest in f32.

use serde::{Deserialize, Serialize};

use super::simd::simd_dispatch;
use super::subnormal::{LANES, any_below};

/// Adam state for one network. Serialisable for checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    t: u64,
    m: Vec<f32>,
    v: Vec<f32>,
}

impl Adam {
    /// Zero moments, t = 0, β1 = 0.9, β2 = 0.999, ε = 1e-8, for `n` parameters.
    pub fn new(n: usize, lr: f64) -> Adam {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            t: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// Restores a checkpointed state (as returned by the accessors).
    pub fn from_state(lr: f64, t: u64, m: Vec<f32>, v: Vec<f32>) -> Adam {
        assert_eq!(m.len(), v.len(), "adam moments differ in length");
        Adam {
            t,
            m,
            v,
            ..Adam::new(0, lr)
        }
    }

    /// One step, `params -= α_t · m / (sqrt(v) + ε)`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        let k = self.advance(params.len(), grads.len());
        step_simd(params, grads, &mut self.m, &mut self.v, k);
    }

    /// One step as PyTorch's `torch.optim.Adam` takes it (Stable-Baselines3's optimiser):
    /// ε added to the bias-corrected sqrt(v̂), which is [`Self::step`] with
    /// ε·sqrt(1 − β2^t) in place of ε. The optimiser of a new construction of `Adam::new`
    /// with `eps` (SB3's PPO: 1e-5).
    pub fn step_torch(&mut self, params: &mut [f32], grads: &[f32]) {
        let mut k = self.advance(params.len(), grads.len());
        k.eps = (self.eps * (1.0 - self.beta2.powf(self.t as f64)).sqrt()) as f32;
        step_simd(params, grads, &mut self.m, &mut self.v, k);
    }

    /// Zero moments for `n` parameters with ε = `eps` (torch's default is 1e-8 too).
    pub fn with_eps(n: usize, lr: f64, eps: f64) -> Adam {
        Adam {
            eps,
            ..Adam::new(n, lr)
        }
    }

    /// Checks lengths, counts the step and returns its constants.
    fn advance(&mut self, n_params: usize, n_grads: usize) -> StepConsts {
        assert_eq!(n_params, self.m.len(), "adam: params length");
        assert_eq!(n_grads, self.m.len(), "adam: grads length");
        self.t += 1;
        let t = self.t as f64;
        let a = (self.lr * (1.0 - self.beta2.powf(t)).sqrt() / (1.0 - self.beta1.powf(t))) as f32;
        StepConsts {
            a,
            b1: self.beta1 as f32,
            b2: self.beta2 as f32,
            c1: (1.0 - self.beta1) as f32,
            c2: (1.0 - self.beta2) as f32,
            eps: self.eps as f32,
        }
    }

    /// Steps taken so far.
    pub fn t(&self) -> u64 {
        self.t
    }
    /// First moments.
    pub fn m(&self) -> &[f32] {
        &self.m
    }
    /// Second moments.
    pub fn v(&self) -> &[f32] {
        &self.v
    }
    /// Base learning rate α.
    pub fn lr(&self) -> f64 {
        self.lr
    }
    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.m.len()
    }
    /// Whether it optimises no parameter.
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }
}

#[derive(Clone, Copy)]
struct StepConsts {
    a: f32,
    b1: f32,
    b2: f32,
    c1: f32,
    c2: f32,
    eps: f32,
}

/// One parameter's update (no contraction: every build rounds alike).
#[inline(always)]
fn update(p: &mut f32, g: f32, m: &mut f32, v: &mut f32, k: StepConsts) {
    *m = k.b1 * *m + k.c1 * g;
    *v = k.b2 * *v + k.c2 * (g * g);
    *p += (-k.a) * *m / (v.sqrt() + k.eps);
}

/// Adam on one chunk of at most [`LANES`] parameters. A full chunk with a parameter or
/// gradient near the subnormal range takes the exact path ([`super::subnormal`]); the bits
/// are the same either way.
#[inline(always)]
fn step_chunk(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], k: StepConsts) {
    // g² lands in the subnormals for |g| < 2^-63; the other products need |x| < ~2^-113.
    #[cfg(target_arch = "x86_64")]
    if p.len() == LANES && (any_below::<100>(p) | any_below::<56>(g)) && super::simd::has_avx512() {
        // SAFETY: the CPU has AVX-512 (checked just above).
        unsafe { exact::step(p, g, m, v, k) };
        return;
    }
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        update(p, g, m, v, k);
    }
}

/// [`update`] on sixteen lanes, every operation in f64 rounded to f32.
#[cfg(target_arch = "x86_64")]
mod exact {
    use super::StepConsts;
    use crate::nn::subnormal::exact::F32x16;

    #[target_feature(enable = "avx512f")]
    pub(super) fn step(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], k: StepConsts) {
        let c = F32x16::splat;
        let g = F32x16::load(g);
        let m1 = c(k.b1).mul(F32x16::load(m)).add(c(k.c1).mul(g));
        let v1 = c(k.b2).mul(F32x16::load(v)).add(c(k.c2).mul(g.mul(g)));
        let step = c(-k.a).mul(m1).div(v1.sqrt().add(c(k.eps)));
        let p1 = F32x16::load(p).add(step);
        m1.store(m);
        v1.store(v);
        p1.store(p);
    }
}

#[inline(always)]
fn step_impl(params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32], k: StepConsts) {
    let n = params.len() / LANES * LANES;
    let (p, pt) = params.split_at_mut(n);
    let (g, gt) = grads.split_at(n);
    let (m, mt) = m.split_at_mut(n);
    let (v, vt) = v.split_at_mut(n);
    for (((p, g), m), v) in p
        .chunks_exact_mut(LANES)
        .zip(g.chunks_exact(LANES))
        .zip(m.chunks_exact_mut(LANES))
        .zip(v.chunks_exact_mut(LANES))
    {
        step_chunk(p, g, m, v, k);
    }
    step_chunk(pt, gt, mt, vt, k);
}

simd_dispatch!(
    /// [`step_impl`] in the widest vectors the CPU has.
    fn step_simd(params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32], k: StepConsts)
        => step_impl
);

#[cfg(test)]
mod tests {
    use super::*;

    fn step(adam: &mut Adam, p: &mut [f32], g: &[f32]) {
        adam.step(p, g);
    }

    #[test]
    fn torch_steps_match_torchs_formula() {
        // torch.optim.Adam: m̂ = m/(1-β1^t), v̂ = v/(1-β2^t), θ -= lr·m̂/(sqrt(v̂) + ε), in f64
        // here against our f32 (agreement to f32 rounding).
        let (lr, eps) = (1e-3, 1e-5);
        let mut adam = Adam::with_eps(2, lr, eps);
        let mut p = vec![1.0f32, -2.0];
        let (mut m, mut v, mut q) = ([0.0f64; 2], [0.0f64; 2], [1.0f64, -2.0]);
        for t in 1..=5 {
            let g = [0.5 / t as f64, -4e-4 * t as f64];
            adam.step_torch(&mut p, &[g[0] as f32, g[1] as f32]);
            for j in 0..2 {
                m[j] = 0.9 * m[j] + 0.1 * g[j];
                v[j] = 0.999 * v[j] + 0.001 * g[j] * g[j];
                let (mh, vh) = (
                    m[j] / (1.0 - 0.9f64.powi(t)),
                    v[j] / (1.0 - 0.999f64.powi(t)),
                );
                q[j] -= lr * mh / (vh.sqrt() + eps);
                assert!(
                    (f64::from(p[j]) - q[j]).abs() < 1e-6,
                    "t={t} j={j}: {} vs {}",
                    p[j],
                    q[j]
                );
            }
        }
    }

    #[test]
    fn first_steps_match_hand_computation() {
        let mut adam = Adam::new(2, 1e-3);
        let mut p = vec![1.0f32, -2.0];
        step(&mut adam, &mut p, &[0.5, -4.0]);
        // t=1: m = 0.1g, v = 0.001g², α_1 = 1e-3·sqrt(0.001)/0.1; step = α_1·0.1g/(sqrt(0.001)|g| + 1e-8)
        for (i, g) in [0.5f64, -4.0].into_iter().enumerate() {
            let a1 = 1e-3 * 0.001f64.sqrt() / 0.1;
            let step = a1 * 0.1 * g / (0.001f64.sqrt() * g.abs() + 1e-8);
            let start = [1.0, -2.0][i];
            assert!((p[i] as f64 - (start - step)).abs() < 1e-7, "{p:?}");
        }
        // second step with g = 0: m decays, v decays
        let before = p.clone();
        step(&mut adam, &mut p, &[0.0, 0.0]);
        assert_eq!(adam.t(), 2);
        assert!((adam.m()[0] - 0.9 * 0.05).abs() < 1e-8);
        assert!((adam.v()[1] - 0.999 * 0.016).abs() < 1e-8);
        let a2 = 1e-3 * (1.0 - 0.999f64.powi(2)).sqrt() / (1.0 - 0.81);
        let step = a2 * (0.9 * 0.05) / ((0.999f64 * 0.00025).sqrt() + 1e-8);
        assert!((p[0] as f64 - (before[0] as f64 - step)).abs() < 1e-7);
    }

    /// The chunked step (either path) against [`update`] one parameter at a time, on values
    /// across the whole f32 range, subnormals included.
    #[test]
    fn chunks_give_the_bits_of_the_one_parameter_rule() {
        use crate::nn::subnormal::tests::{bits, mixed_f32s};
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 16 * 400 + 7;
        for round in 0..20 {
            let p = mixed_f32s(&mut rng, n);
            let g = mixed_f32s(&mut rng, n);
            let m = mixed_f32s(&mut rng, n);
            let v: Vec<f32> = mixed_f32s(&mut rng, n).iter().map(|x| x.abs()).collect();
            let k = StepConsts {
                a: rng.random_range(1e-5..1e-2),
                b1: 0.9,
                b2: 0.999,
                c1: 0.1,
                c2: 1.0 - 0.999f32,
                eps: 1e-8,
            };
            let (mut p1, mut m1, mut v1) = (p.clone(), m.clone(), v.clone());
            step_simd(&mut p1, &g, &mut m1, &mut v1, k);
            let (mut p2, mut m2, mut v2) = (p, m, v);
            for i in 0..n {
                update(&mut p2[i], g[i], &mut m2[i], &mut v2[i], k);
            }
            assert_eq!(bits(&p1), bits(&p2), "params, round {round}");
            assert_eq!(bits(&m1), bits(&m2), "m, round {round}");
            assert_eq!(bits(&v1), bits(&v2), "v, round {round}");
        }
    }

    #[test]
    fn state_round_trips_through_serde() {
        let mut adam = Adam::new(3, 1e-4);
        let mut p = vec![0.1f32, 0.2, 0.3];
        step(&mut adam, &mut p, &[1.0, -1.0, 0.5]);
        let json = serde_json::to_string(&adam).unwrap();
        let back: Adam = serde_json::from_str(&json).unwrap();
        assert_eq!(back, adam);
        let again = Adam::from_state(adam.lr(), adam.t(), adam.m().to_vec(), adam.v().to_vec());
        assert_eq!(again, adam);
    }
}
