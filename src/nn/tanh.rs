//! The actor's output `tanh` in `f32`, computed the same way on every machine.
//!
//! # Why hand-written
//!
//! `f32::tanh` calls the system libm, so its bits depend on the C library: glibc up to 2.40
//! computes `tanhf` with the float fdlibm algorithm (through `expm1f`), glibc 2.41 replaced it
//! with a correctly rounded one. A run's results would change with the distribution it runs
//! on. libm's scalar call was also 5 % of a HalfCheetah training step (about 15 ns per value;
//! `docs/performance.md`). This module computes exactly the fdlibm algorithm of glibc ≤ 2.40
//! (`s_tanhf.c`, `s_expm1f.c`: the results every stored run so far was computed with), once
//! as plain Rust and once sixteen lanes at a time with AVX-512, without fused multiply-adds,
//! so each step rounds as the C code does. A test compares the two bit for bit, and both
//! against the system libm where that is a glibc of the fdlibm kind.

/// ln 2, high part (its low bits are zero, so `k·LN2_HI` is exact).
const LN2_HI: f32 = f32::from_bits(0x3f31_7180);
/// ln 2 − `LN2_HI`.
const LN2_LO: f32 = f32::from_bits(0x3717_f7d1);
/// 1 / ln 2.
const INV_LN2: f32 = f32::from_bits(0x3fb8_aa3b);
/// fdlibm's scaled coefficients of the expm1 rational approximation.
const Q: [f32; 5] = [
    f32::from_bits(0xbd08_8889),
    f32::from_bits(0x3ad0_0d01),
    f32::from_bits(0xb8a6_70cd),
    f32::from_bits(0x3686_7e54),
    f32::from_bits(0xb457_edbb),
];

/// `y · 2^k` by adding `k` to the exponent field (fdlibm's `SET_FLOAT_WORD(y, i + (k<<23))`).
#[inline(always)]
fn scale(y: f32, k: i32) -> f32 {
    f32::from_bits((y.to_bits() as i32).wrapping_add(k.wrapping_shl(23)) as u32)
}

/// fdlibm's `expm1f` on the arguments `tanhf` passes it (`2^-54 ≤ |u| < 44`, and `u > -2`):
/// the overflow, NaN and large-negative filters of the full function cannot trigger there.
#[inline(always)]
fn expm1f(u: f32) -> f32 {
    let hx = u.to_bits() & 0x7fff_ffff;
    let neg = u.to_bits() >> 31 != 0;
    let (x, c, k);
    if hx > 0x3eb1_7218 {
        // |u| > ln2 / 2: u = k·ln2 + x, with c the rounding error of x
        let (hi, lo);
        if hx < 0x3f85_1592 {
            (hi, lo, k) = if neg {
                (u + LN2_HI, -LN2_LO, -1)
            } else {
                (u - LN2_HI, LN2_LO, 1)
            };
        } else {
            k = (INV_LN2 * u + if neg { -0.5 } else { 0.5 }) as i32;
            let t = k as f32;
            hi = u - t * LN2_HI;
            lo = t * LN2_LO;
        }
        x = hi - lo;
        c = (hi - x) - lo;
    } else if hx < 0x3300_0000 {
        return u;
    } else {
        (x, c, k) = (u, 0.0, 0);
    }
    let hfx = 0.5 * x;
    let hxs = x * hfx;
    let r1 = 1.0 + hxs * (Q[0] + hxs * (Q[1] + hxs * (Q[2] + hxs * (Q[3] + hxs * Q[4]))));
    let t = 3.0 - r1 * hfx;
    let mut e = hxs * ((r1 - t) / (6.0 - x * t));
    if k == 0 {
        return x - (x * e - hxs);
    }
    e = x * (e - c) - c;
    e -= hxs;
    match k {
        -1 => 0.5 * (x - e) - 0.5,
        1 if x < -0.25 => -2.0 * (e - (x + 0.5)),
        1 => 1.0 + 2.0 * (x - e),
        k if k <= -2 || k > 56 => scale(1.0 - (e - x), k) - 1.0,
        k if k < 23 => scale(
            f32::from_bits(0x3f80_0000 - (0x0100_0000 >> k)) - (e - x),
            k,
        ),
        k => scale(x - (e + f32::from_bits(((0x7f - k) << 23) as u32)) + 1.0, k),
    }
}

/// `tanh(x)`, bit for bit as glibc ≤ 2.40's `tanhf`.
pub(crate) fn tanhf(x: f32) -> f32 {
    let jx = x.to_bits() as i32;
    let ix = jx & 0x7fff_ffff;
    if ix >= 0x7f80_0000 {
        // ±inf → ±1, NaN → NaN
        return if jx >= 0 {
            1.0 / x + 1.0
        } else {
            1.0 / x - 1.0
        };
    }
    let z = if ix < 0x41b0_0000 {
        if ix == 0 {
            return x;
        }
        if ix < 0x2400_0000 {
            // |x| < 2^-55
            return x * (1.0 + x);
        }
        if ix >= 0x3f80_0000 {
            let t = expm1f(2.0 * x.abs());
            1.0 - 2.0 / (t + 2.0)
        } else {
            let t = expm1f(-2.0 * x.abs());
            -t / (t + 2.0)
        }
    } else {
        1.0
    };
    if jx >= 0 { z } else { -z }
}

/// `out[i] = tanh(x[i])` ([`tanhf`]'s bits), sixteen at a time where the CPU has AVX-512F.
pub(crate) fn tanh_slice(x: &[f32], out: &mut [f32]) {
    assert_eq!(x.len(), out.len(), "tanh_slice: lengths");
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F; lengths are equal.
        return unsafe { avx512::tanh_slice(x, out) };
    }
    for (o, &v) in out.iter_mut().zip(x) {
        *o = tanhf(v);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::super::simd::first_lanes;
    use super::{INV_LN2, LN2_HI, LN2_LO, Q};
    use std::arch::x86_64::*;

    /// The scalar code's branches as lane masks: every lane computes every case and keeps
    /// its own. Same operations, same order, no fused multiply-adds.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn tanh_slice(x: &[f32], out: &mut [f32]) {
        let n = x.len();
        let mut i = 0;
        while i < n {
            let m: __mmask16 = first_lanes(n - i);
            // SAFETY: the masked lanes are i..min(i + 16, n), inside both slices.
            unsafe {
                let v = _mm512_maskz_loadu_ps(m, x.as_ptr().add(i));
                _mm512_mask_storeu_ps(out.as_mut_ptr().add(i), m, tanh16(v));
            }
            i += 16;
        }
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn f(c: f32) -> __m512 {
        _mm512_set1_ps(c)
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn i(c: i32) -> __m512i {
        _mm512_set1_epi32(c)
    }

    /// `y · 2^k` lane by lane.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn scale(y: __m512, k: __m512i) -> __m512 {
        _mm512_castsi512_ps(_mm512_add_epi32(
            _mm512_castps_si512(y),
            _mm512_slli_epi32::<23>(k),
        ))
    }

    /// Unsigned compare of the lanes' bit patterns against a constant.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn bits_gt(v: __m512i, c: u32) -> __mmask16 {
        _mm512_cmpgt_epu32_mask(v, i(c as i32))
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn bits_lt(v: __m512i, c: u32) -> __mmask16 {
        _mm512_cmplt_epu32_mask(v, i(c as i32))
    }

    #[target_feature(enable = "avx512f")]
    fn expm1(u: __m512) -> __m512 {
        let ub = _mm512_castps_si512(u);
        let hx = _mm512_and_si512(ub, i(0x7fff_ffff));
        let neg = _mm512_test_epi32_mask(ub, i(i32::MIN));
        let red = bits_gt(hx, 0x3eb1_7218);
        let near = bits_lt(hx, 0x3f85_1592);
        let tiny = !red & bits_lt(hx, 0x3300_0000);
        // |u| in (ln2/2, 1.5 ln2): k = ±1
        let hi1 = _mm512_mask_blend_ps(
            neg,
            _mm512_sub_ps(u, f(LN2_HI)),
            _mm512_add_ps(u, f(LN2_HI)),
        );
        let lo1 = _mm512_mask_blend_ps(neg, f(LN2_LO), f(-LN2_LO));
        let k1 = _mm512_mask_blend_epi32(neg, i(1), i(-1));
        // otherwise k = trunc(u / ln2 ± 1/2)
        let half = _mm512_mask_blend_ps(neg, f(0.5), f(-0.5));
        let kg = _mm512_cvttps_epi32(_mm512_add_ps(_mm512_mul_ps(f(INV_LN2), u), half));
        let t = _mm512_cvtepi32_ps(kg);
        let hig = _mm512_sub_ps(u, _mm512_mul_ps(t, f(LN2_HI)));
        let log = _mm512_mul_ps(t, f(LN2_LO));
        let hi = _mm512_mask_blend_ps(near, hig, hi1);
        let lo = _mm512_mask_blend_ps(near, log, lo1);
        let k = _mm512_maskz_mov_epi32(red, _mm512_mask_blend_epi32(near, kg, k1));
        let xr = _mm512_sub_ps(hi, lo);
        let x = _mm512_mask_blend_ps(red, u, xr);
        let c = _mm512_maskz_mov_ps(red, _mm512_sub_ps(_mm512_sub_ps(hi, xr), lo));

        let hfx = _mm512_mul_ps(f(0.5), x);
        let hxs = _mm512_mul_ps(x, hfx);
        let mut p = _mm512_mul_ps(hxs, f(Q[4]));
        for &q in Q[..4].iter().rev() {
            p = _mm512_mul_ps(hxs, _mm512_add_ps(f(q), p));
        }
        let r1 = _mm512_add_ps(f(1.0), p);
        let t = _mm512_sub_ps(f(3.0), _mm512_mul_ps(r1, hfx));
        let e = _mm512_mul_ps(
            hxs,
            _mm512_div_ps(
                _mm512_sub_ps(r1, t),
                _mm512_sub_ps(f(6.0), _mm512_mul_ps(x, t)),
            ),
        );
        let r_k0 = _mm512_sub_ps(x, _mm512_sub_ps(_mm512_mul_ps(x, e), hxs));
        let e = _mm512_sub_ps(_mm512_sub_ps(_mm512_mul_ps(x, _mm512_sub_ps(e, c)), c), hxs);
        let r_km1 = _mm512_sub_ps(_mm512_mul_ps(f(0.5), _mm512_sub_ps(x, e)), f(0.5));
        let r_k1 = _mm512_mask_blend_ps(
            _mm512_cmplt_ps_mask(x, f(-0.25)),
            _mm512_add_ps(f(1.0), _mm512_mul_ps(f(2.0), _mm512_sub_ps(x, e))),
            _mm512_mul_ps(f(-2.0), _mm512_sub_ps(e, _mm512_add_ps(x, f(0.5)))),
        );
        let e_x = _mm512_sub_ps(e, x);
        let r_far = _mm512_sub_ps(scale(_mm512_sub_ps(f(1.0), e_x), k), f(1.0));
        let t_mid = _mm512_castsi512_ps(_mm512_sub_epi32(
            i(0x3f80_0000),
            _mm512_srlv_epi32(i(0x0100_0000), k),
        ));
        let r_mid = scale(_mm512_sub_ps(t_mid, e_x), k);
        let t_hi = _mm512_castsi512_ps(_mm512_slli_epi32::<23>(_mm512_sub_epi32(i(0x7f), k)));
        let r_hi = scale(
            _mm512_add_ps(_mm512_sub_ps(x, _mm512_add_ps(e, t_hi)), f(1.0)),
            k,
        );

        let k_is = |c: i32| _mm512_cmpeq_epi32_mask(k, i(c));
        let far = _mm512_cmple_epi32_mask(k, i(-2)) | _mm512_cmpgt_epi32_mask(k, i(56));
        let mid = _mm512_cmpge_epi32_mask(k, i(2)) & _mm512_cmplt_epi32_mask(k, i(23));
        let mut r = r_hi;
        r = _mm512_mask_blend_ps(mid, r, r_mid);
        r = _mm512_mask_blend_ps(far, r, r_far);
        r = _mm512_mask_blend_ps(k_is(1), r, r_k1);
        r = _mm512_mask_blend_ps(k_is(-1), r, r_km1);
        r = _mm512_mask_blend_ps(k_is(0), r, r_k0);
        _mm512_mask_blend_ps(tiny, r, u)
    }

    #[target_feature(enable = "avx512f")]
    fn tanh16(v: __m512) -> __m512 {
        let vb = _mm512_castps_si512(v);
        let sign = _mm512_and_si512(vb, i(i32::MIN));
        let ix = _mm512_and_si512(vb, i(0x7fff_ffff));
        let ax = _mm512_castsi512_ps(ix);
        let ge1 = !bits_lt(ix, 0x3f80_0000);
        let two_ax = _mm512_mul_ps(f(2.0), ax);
        let u = _mm512_mask_blend_ps(ge1, _mm512_mul_ps(f(-2.0), ax), two_ax);
        let t = expm1(u);
        let t2 = _mm512_add_ps(t, f(2.0));
        let z_ge1 = _mm512_sub_ps(f(1.0), _mm512_div_ps(f(2.0), t2));
        let minus_t = _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(t), i(i32::MIN)));
        let z_lt1 = _mm512_div_ps(minus_t, t2);
        let mut z = _mm512_mask_blend_ps(ge1, z_lt1, z_ge1);
        // |x| >= 22 and ±inf: ±1
        z = _mm512_mask_blend_ps(!bits_lt(ix, 0x41b0_0000), z, f(1.0));
        let z = _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(z), sign));
        // |x| < 2^-55 (and ±0): x·(1 + x) rounds to x
        let z = _mm512_mask_blend_ps(
            bits_lt(ix, 0x2400_0000),
            z,
            _mm512_mul_ps(v, _mm512_add_ps(f(1.0), v)),
        );
        // NaN: quiet NaN with x's payload, as 1/x ± 1 gives
        _mm512_mask_blend_ps(bits_gt(ix, 0x7f80_0000), z, _mm512_add_ps(v, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether `f32::tanh` here is glibc's fdlibm `tanhf` (glibc ≤ 2.40).
    fn libm_is_fdlibm_glibc() -> Option<String> {
        // SAFETY: returns a static NUL-terminated string.
        let v = unsafe { std::ffi::CStr::from_ptr(libc::gnu_get_libc_version()) };
        let v = v.to_str().ok()?.to_string();
        let mut it = v.split('.').map(|p| p.parse::<u32>().unwrap_or(0));
        let (major, minor) = (it.next()?, it.next()?);
        (major == 2 && minor <= 40).then_some(v)
    }

    /// Bit patterns to check: a stride through all 2^32 (both signs), plus dense runs around
    /// every threshold of the algorithm.
    fn patterns(stride: u64) -> Vec<u32> {
        let mut v: Vec<u32> = (0..1u64 << 32)
            .step_by(stride as usize)
            .map(|b| b as u32)
            .collect();
        for c in [
            0x2400_0000u32, // 2^-55
            0x3300_0000,    // expm1f: 2^-25 (|u| = 2|x|)
            0x3eb1_7218,    // ln2 / 2
            0x3f85_1592,    // 1.5 ln2
            0x3f80_0000,    // 1
            0x41b0_0000,    // 22
            0x7f80_0000,    // inf
        ] {
            for d in [c, c - (1 << 23), c.wrapping_add(1 << 23) & 0x7fff_ffff] {
                for b in d.saturating_sub(4096)..d.saturating_add(4096) {
                    v.extend([b, b | 0x8000_0000]);
                }
            }
        }
        // k transitions of the reduction (u = k·ln2 ± 1/2), each side
        for k in 1..64 {
            let x = (k as f32 + 0.5) * std::f32::consts::LN_2 / 2.0;
            let b = x.to_bits();
            v.extend((b - 512..b + 512).flat_map(|b| [b, b | 0x8000_0000]));
        }
        v
    }

    fn same(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn vector_and_scalar_agree_bit_for_bit() {
        let xs: Vec<f32> = patterns(4099).into_iter().map(f32::from_bits).collect();
        let mut got = vec![0.0; xs.len()];
        tanh_slice(&xs, &mut got);
        for (&x, &g) in xs.iter().zip(&got) {
            assert!(same(g, tanhf(x)), "x = {x:e} ({:#x})", x.to_bits());
        }
        // a tail shorter than a vector
        let mut short = [0.0f32; 5];
        tanh_slice(&xs[..5], &mut short);
        assert!(short.iter().zip(&xs).all(|(&g, &x)| same(g, tanhf(x))));
    }

    #[test]
    fn scalar_port_is_the_system_glibc_tanhf() {
        let Some(version) = libm_is_fdlibm_glibc() else {
            eprintln!(
                "skipped: the system libm is not a glibc <= 2.40, whose tanhf this ports \
                 (the port's own behaviour is pinned by the other tests)"
            );
            return;
        };
        let mut checked = 0;
        for b in patterns(4099) {
            let x = f32::from_bits(b);
            assert!(
                same(tanhf(x), x.tanh()),
                "glibc {version}: x = {x:e} ({b:#x})"
            );
            checked += 1;
        }
        assert!(checked > 1_000_000);
    }

    #[test]
    #[ignore = "exhaustive over all 2^32 floats: ~40 s in release; run with --ignored"]
    fn exhaustively_equal_to_the_system_glibc_tanhf_and_to_the_vector_code() {
        let check_libm = libm_is_fdlibm_glibc().is_some();
        let mut xs = vec![0.0f32; 1 << 16];
        let mut got = vec![0.0f32; 1 << 16];
        for hi in 0..1u32 << 16 {
            for (lo, x) in xs.iter_mut().enumerate() {
                *x = f32::from_bits(hi << 16 | lo as u32);
            }
            tanh_slice(&xs, &mut got);
            for (&x, &g) in xs.iter().zip(&got) {
                let s = tanhf(x);
                assert!(same(g, s), "vector: x = {x:e} ({:#x})", x.to_bits());
                assert!(
                    !check_libm || same(s, x.tanh()),
                    "libm: x = {x:e} ({:#x})",
                    x.to_bits()
                );
            }
        }
    }

    #[test]
    fn values_are_tanh() {
        for x in [
            -30.0f32, -3.0, -1.0, -0.3, -1e-30, 0.0, 1e-8, 0.2, 0.9, 1.0, 2.5, 21.9, 22.0, 100.0,
        ] {
            let want = (x as f64).tanh();
            assert!(
                (tanhf(x) as f64 - want).abs() <= 2.0 * f32::EPSILON as f64 * want.abs().max(1e-38),
                "{x}"
            );
        }
        assert_eq!(tanhf(f32::INFINITY), 1.0);
        assert_eq!(tanhf(f32::NEG_INFINITY), -1.0);
        assert!(tanhf(f32::NAN).is_nan());
        assert!(tanhf(-0.0).is_sign_negative());
    }
}
