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
}
