//! Initialisers (§4.1), driven by the parameter table alone.

use rand::Rng;

use super::params::{ParamInfo, ParamKind};
use super::real::Real;

/// Draws a fresh parameter vector for `infos` (§4.1): hidden kernels Glorot-uniform
/// U(±sqrt(6/(fan_in+fan_out))), final-layer kernels U(±3e-3), biases 0, γ 1, β 0.
/// Draws happen in table order, one per kernel element, row-major.
pub fn init_params<T: Real>(infos: &[ParamInfo], rng: &mut impl Rng) -> Vec<T> {
    let n = infos.last().map_or(0, |i| i.offset + i.len);
    let mut p = vec![T::ZERO; n];
    for info in infos {
        let dst = &mut p[info.range()];
        match info.kind {
            ParamKind::Kernel => {
                let limit = if info.output_layer {
                    3e-3
                } else {
                    (6.0 / (info.shape[0] + info.shape[1]) as f64).sqrt()
                };
                for x in dst {
                    *x = T::from_f64(rng.random_range(-limit..limit));
                }
            }
            ParamKind::Bias | ParamKind::LnOffset => dst.fill(T::ZERO),
            ParamKind::LnGain => dst.fill(T::ONE),
        }
    }
    p
}

/// Draws a fresh parameter vector for `infos` as PyTorch's `nn.Linear.reset_parameters` does
/// (the initialiser of Stable-Baselines3's SAC networks and of PPO's with `ortho_init=False`):
/// kernel and bias U(±1/sqrt(fan_in)) (`kaiming_uniform_(a=sqrt(5))` reduces to that bound), LN
/// γ 1, β 0. Draws in table order, as [`init_params`]; torch's own stream is not reproduced.
pub fn torch_init_params<T: Real>(infos: &[ParamInfo], rng: &mut impl Rng) -> Vec<T> {
    let n = infos.last().map_or(0, |i| i.offset + i.len);
    let mut p = vec![T::ZERO; n];
    let mut fan_in = 1;
    for info in infos {
        let dst = &mut p[info.range()];
        match info.kind {
            ParamKind::Kernel | ParamKind::Bias => {
                // A layer's bias follows its kernel in the table, so it takes the kernel's fan-in.
                if info.kind == ParamKind::Kernel {
                    fan_in = info.shape[0];
                }
                let limit = 1.0 / (fan_in as f64).sqrt();
                for x in dst {
                    *x = T::from_f64(rng.random_range(-limit..limit));
                }
            }
            ParamKind::LnOffset => dst.fill(T::ZERO),
            ParamKind::LnGain => dst.fill(T::ONE),
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::params::ParamTableBuilder;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn table() -> Vec<ParamInfo> {
        let mut b = ParamTableBuilder::default();
        b.layer("net/dense_0", 5, 4, true, false);
        b.layer("net/output", 4, 2, false, true);
        b.infos
    }

    #[test]
    fn init_follows_the_kinds() {
        let infos = table();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let p: Vec<f32> = init_params(&infos, &mut rng);
        let lim = (6.0f32 / 9.0).sqrt();
        assert!(p[0..20].iter().all(|w| w.abs() <= lim) && p[0..20].iter().any(|w| w.abs() > 0.3));
        assert!(p[20..24].iter().all(|&x| x == 0.0));
        assert!(p[24..28].iter().all(|&x| x == 0.0)); // beta
        assert!(p[28..32].iter().all(|&x| x == 1.0)); // gamma
        assert!(p[32..40].iter().all(|w| w.abs() <= 3e-3 && *w != 0.0));
        assert!(p[40..42].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn torch_init_bounds_kernels_and_biases_by_the_fan_in() {
        let infos = table();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let p: Vec<f32> = torch_init_params(&infos, &mut rng);
        let (l1, l2) = (1.0 / 5f32.sqrt(), 0.5f32);
        // dense_0: kernel 5x4 and bias 4 within 1/sqrt(5); then LN beta 0, gamma 1.
        assert!(p[0..24].iter().all(|w| w.abs() <= l1) && p[0..24].iter().any(|w| w.abs() > 0.3));
        assert!(p[20..24].iter().any(|&b| b != 0.0));
        assert!(p[24..28].iter().all(|&x| x == 0.0) && p[28..32].iter().all(|&x| x == 1.0));
        // output: kernel 4x2 and bias 2 within 1/sqrt(4), not the 3e-3 of the original.
        assert!(
            p[32..42].iter().all(|w| w.abs() <= l2) && p[32..42].iter().any(|w| w.abs() > 0.05)
        );
    }
}
