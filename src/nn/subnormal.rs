//! f32 arithmetic near the subnormal range without the CPU's slow path, to the same bits.
//!
//! # Why
//! On this VM's cores (Sapphire Rapids class), an f32 multiply, FMA, division or square root
//! with a subnormal input or result takes a microcode assist: ~100 cycles per vector instead
//! of ~1 (`scripts/subnormal-cost.c`). Additions, subtractions and f32 <-> f64 conversions
//! do not. Weights that only the critic's L2 term moves decay into that range and stay
//! there: the first-layer rows of observation entries that are always 0 (~1,800 of Ant-v2's
//! 12,161 critic parameters). Adam's critic step took 6x as long as with flush-to-zero and
//! denormals-are-zero set (FTZ/DAZ), ~4 % of an Ant-v2 training step; setting them would
//! change the results. The products that read these weights multiply them by observations
//! that are exactly 0, and FTZ/DAZ left their time unchanged.
//!
//! # How
//! The exact path ([`exact::F32x16`]) does every f32 operation in f64 and rounds the result
//! to f32.
//! An f32 product, sum, quotient or square root computed in f64 and then rounded to f32 is
//! the correctly rounded f32 result, subnormal results included: f64's 53 bits are at least
//! 2 x 24 + 2 (Figueroa, "When is double rounding innocuous?", 1995). f32 subnormals are
//! normal f64 numbers, so no assist occurs. The kernels take this path only for 16-lane
//! chunks that hold a value close to the subnormal range ([`any_below`]); elsewhere the
//! plain f32 path is faster. Both give the same bits for every input, so the choice only
//! changes the speed; tests compare the two paths across the whole f32 range.

/// Lanes per chunk: one AVX-512 vector of f32.
pub(crate) const LANES: usize = 16;

/// Whether some `x` in `xs` has `0 < |x| < 2^-E`: one that an f32 operation could take into
/// the subnormal range (NaN and infinity do not count).
#[inline(always)]
pub(crate) fn any_below<const E: u32>(xs: &[f32]) -> bool {
    let bound = (127 - E) << 23;
    xs.iter().fold(false, |any, x| {
        // |x| as bits, minus one: zero wraps to the top, so only 0 < |x| < 2^-E is below.
        any | ((x.to_bits() & 0x7fff_ffff).wrapping_sub(1) < bound - 1)
    })
}

/// The exact path, in AVX-512: sixteen f32 lanes held as two vectors of f64.
#[cfg(target_arch = "x86_64")]
pub(crate) mod exact {
    use std::arch::asm;
    use std::arch::x86_64::*;

    use super::LANES;

    /// Sixteen f32 values widened to f64; every operation rounds its result to f32.
    #[derive(Clone, Copy)]
    pub(crate) struct F32x16([__m512d; 2]);

    /// Each lane rounded to f32 and widened back. Done in inline assembly because the
    /// optimiser, knowing that f32 operations give the same bits, would otherwise narrow the
    /// f64 operations around it back into f32 ones: exactly the slow path avoided here.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn round(x: __m512d) -> __m512d {
        let mut x = x;
        // SAFETY: two AVX-512F conversions on registers; no memory, no flags, no stack.
        unsafe {
            asm!(
                "vcvtpd2ps {h}, {x}",
                "vcvtps2pd {x}, {h}",
                x = inout(zmm_reg) x,
                h = out(ymm_reg) _,
                options(pure, nomem, nostack, preserves_flags),
            );
        }
        x
    }

    impl F32x16 {
        /// The first [`LANES`] values of `x` (panics if shorter).
        #[target_feature(enable = "avx512f")]
        #[inline]
        pub(crate) fn load(x: &[f32]) -> Self {
            let x = &x[..LANES];
            // SAFETY: `x` holds 16 f32; unaligned loads.
            let (lo, hi) = unsafe {
                (
                    _mm256_loadu_ps(x.as_ptr()),
                    _mm256_loadu_ps(x.as_ptr().add(8)),
                )
            };
            F32x16([_mm512_cvtps_pd(lo), _mm512_cvtps_pd(hi)])
        }

        /// Every lane `x`.
        #[target_feature(enable = "avx512f")]
        #[inline]
        pub(crate) fn splat(x: f32) -> Self {
            let v = _mm512_set1_pd(f64::from(x));
            F32x16([v, v])
        }

        /// Writes the lanes (all f32 values already) to the first [`LANES`] of `out`.
        #[target_feature(enable = "avx512f")]
        #[inline]
        pub(crate) fn store(self, out: &mut [f32]) {
            let out = &mut out[..LANES];
            let [lo, hi] = self.0;
            // SAFETY: `out` holds 16 f32; unaligned stores.
            unsafe {
                _mm256_storeu_ps(out.as_mut_ptr(), _mm512_cvtpd_ps(lo));
                _mm256_storeu_ps(out.as_mut_ptr().add(8), _mm512_cvtpd_ps(hi));
            }
        }

        #[target_feature(enable = "avx512f")]
        #[inline]
        fn map2(self, o: Self, f: impl Fn(__m512d, __m512d) -> __m512d) -> Self {
            F32x16([round(f(self.0[0], o.0[0])), round(f(self.0[1], o.0[1]))])
        }

        /// `self + o` as f32 would compute it.
        #[target_feature(enable = "avx512f")]
        #[inline]
        pub(crate) fn add(self, o: Self) -> Self {
            self.map2(o, |a, b| _mm512_add_pd(a, b))
        }

        /// `self · o` as f32 would compute it.
        #[target_feature(enable = "avx512f")]
        #[inline]
        pub(crate) fn mul(self, o: Self) -> Self {
            self.map2(o, |a, b| _mm512_mul_pd(a, b))
        }

        /// `self / o` as f32 would compute it.
        #[target_feature(enable = "avx512f")]
        #[inline]
        pub(crate) fn div(self, o: Self) -> Self {
            self.map2(o, |a, b| _mm512_div_pd(a, b))
        }

        /// `sqrt(self)` as f32 would compute it.
        #[target_feature(enable = "avx512f")]
        #[inline]
        pub(crate) fn sqrt(self) -> Self {
            self.map2(self, |a, _| _mm512_sqrt_pd(a))
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// f32 values spread over the whole range: random signs, exponents from the subnormals
    /// to the largest, random mantissas, and a share of exact zeros and tiny subnormals.
    pub(crate) fn any_f32(rng: &mut impl Rng) -> f32 {
        let sign = if rng.random::<bool>() { 1u32 << 31 } else { 0 };
        let bits = match rng.random_range(0..8) {
            0 => 0,
            1 => rng.random_range(1..0x0080_0000), // subnormal
            2 => rng.random_range(1..16),          // a few ulps above zero
            _ => (rng.random_range(1..255u32) << 23) | rng.random_range(0..0x0080_0000),
        };
        f32::from_bits(sign | bits)
    }

    /// `n` values of [`any_f32`], every third 16-value chunk scaled into the tiny range (as
    /// the critic's decayed weights are), so that kernels meet both kinds of chunk.
    pub(crate) fn mixed_f32s(rng: &mut impl Rng, n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| {
                let x = any_f32(rng);
                if (i / 16).is_multiple_of(3) {
                    x * 1e-30
                } else {
                    x
                }
            })
            .collect()
    }

    /// The bits of each value, every NaN as one: what two kernels must agree on.
    pub(crate) fn bits(x: &[f32]) -> Vec<u32> {
        x.iter()
            .map(|v| if v.is_nan() { u32::MAX } else { v.to_bits() })
            .collect()
    }

    /// Lane-wise, `F32x16` operations against the f32 ones (NaNs only as NaNs).
    #[test]
    fn every_exact_operation_gives_the_f32_bits() {
        if !crate::nn::simd::has_avx512() {
            eprintln!("skipped: the exact path needs AVX-512");
            return;
        }
        use exact::F32x16;
        #[target_feature(enable = "avx512f")]
        fn ops(x: &[f32], y: &[f32], out: &mut [[f32; LANES]; 4]) {
            let (a, b) = (F32x16::load(x), F32x16::load(y));
            a.add(b).store(&mut out[0]);
            a.mul(b).store(&mut out[1]);
            a.div(b).store(&mut out[2]);
            F32x16::load(&x.iter().map(|v| v.abs()).collect::<Vec<_>>())
                .sqrt()
                .store(&mut out[3]);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        let mut out = [[0.0; LANES]; 4];
        for _ in 0..20_000 {
            let x: Vec<f32> = (0..LANES).map(|_| any_f32(&mut rng)).collect();
            let y: Vec<f32> = (0..LANES).map(|_| any_f32(&mut rng)).collect();
            // SAFETY: the CPU has AVX-512 (checked above).
            unsafe { ops(&x, &y, &mut out) };
            for l in 0..LANES {
                let (a, b) = (x[l], y[l]);
                assert!(same(out[0][l], a + b), "{a:e} + {b:e}");
                assert!(same(out[1][l], a * b), "{a:e} * {b:e}");
                assert!(same(out[2][l], a / b), "{a:e} / {b:e}");
                assert!(same(out[3][l], a.abs().sqrt()), "sqrt {a:e}");
            }
        }
    }

    #[test]
    fn below_counts_only_tiny_nonzero_values() {
        assert!(!any_below::<100>(&[
            0.0,
            -0.0,
            1.0,
            f32::NAN,
            f32::INFINITY
        ]));
        assert!(!any_below::<100>(&[2f32.powi(-100), -(2f32.powi(-100))]));
        assert!(any_below::<100>(&[1.0, -(2f32.powi(-101))]));
        assert!(any_below::<100>(&[f32::from_bits(1)]));
        assert!(any_below::<56>(&[1e-17]) && !any_below::<56>(&[1e-16]));
    }
}
