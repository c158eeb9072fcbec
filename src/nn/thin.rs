//! Fast paths for the thin `f32` products of a DDPG step, computing exactly the bits
//! `matrixmultiply` would.
//!
//! # Why hand-written
//!
//! `matrixmultiply` packs both operands into 16×16 tiles (AVX-512) and allocates its packing
//! buffers on every call. For the products of a DDPG update that are thin in one dimension
//! (the batch-1 actor forward of every rollout step, the 1-column critic output, the 2- to
//! 16-wide action outputs and their gradients) that overhead is most of the time: `1×111×128`
//! took 5.6 µs and `128×64×1` 3.9 µs, about 2 GMAC/s (the one-off comparison is in
//! `docs/performance.md`). The `gemm` crate (0.19) was 1.6-8× faster on these shapes but
//! 18-34 % slower on the square ones, and nothing ties its rounding to `matrixmultiply`'s,
//! so a mix of the two could make a row's result depend on which library its product went to.
//!
//! # Same bits as `matrixmultiply`
//!
//! Its AVX-512 micro-kernel computes every element of C as one fused multiply-add chain
//! over k, starting from +0, in blocks of `KC` = 256 along k; the first block is stored as
//! `C·β + acc` (`acc` when β = 0), later blocks as `C + acc`, and α = 1 leaves `acc` as is.
//! The kernel here does the same operations in the same order, vectorised over C's columns
//! instead of over a packed tile, so a product gives identical results whichever path ran
//! (a test compares them bit for bit on many shapes and strides, and fails if a new
//! `matrixmultiply` changes its kernel's arithmetic). That also keeps the
//! property that a row's result does not depend on the batch it is in. The fast path runs
//! only where `matrixmultiply` would pick that kernel (AVX-512F).

use std::arch::x86_64::*;
use std::cell::RefCell;

/// `matrixmultiply`'s k-block length for `f32` (`archparam::S_KC`).
const KC: usize = 256;
/// Widest C handled (columns), in 16-lane vectors.
const MAX_NV: usize = 8;

thread_local! {
    /// B repacked to rows of contiguous columns when its columns are strided.
    static PACK: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Whether the thin path takes a product of this shape (it must also be AVX-512F, α = 1 and
/// C row-major): thin in some dimension, and C at most 128 columns wide.
#[inline]
pub(crate) fn applies(m: usize, k: usize, n: usize) -> bool {
    n <= 16 * MAX_NV && (n <= 16 || m <= 2 || k <= 16)
}

/// `C ← A·B + β·C` on raw strided storage if this path applies; returns false (touching
/// nothing) otherwise.
///
/// # Safety
/// As `matrixmultiply::sgemm` with α = 1.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    csb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    csc: isize,
) -> bool {
    if csc != 1 || k == 0 || !applies(m, k, n) || !std::arch::is_x86_feature_detected!("avx512f") {
        return false;
    }
    let nv = n.div_ceil(16);
    let ops = Operands {
        k,
        n,
        a,
        rsa,
        csa,
        b,
        rsb,
        beta,
        c,
        rsc,
    };
    if csb == 1 {
        // SAFETY: forwarded; B's rows are read with masked loads that stay inside them.
        unsafe { dispatch(nv, m, ops) };
    } else {
        PACK.with(|p| {
            let mut p = p.borrow_mut();
            p.clear();
            p.reserve(k * n);
            for kk in 0..k {
                for j in 0..n {
                    // SAFETY: (kk, j) is an element of B.
                    p.push(unsafe { *b.offset(kk as isize * rsb + j as isize * csb) });
                }
            }
            let packed = Operands {
                b: p.as_ptr(),
                rsb: n as isize,
                ..ops
            };
            // SAFETY: the packed B is k × n, row stride n.
            unsafe { dispatch(nv, m, packed) };
        });
    }
    true
}

/// One product's operands: C (row stride `rsc`, columns contiguous) ← A·B + β·C, with
/// B's rows `rsb` apart and their `n` columns contiguous.
#[derive(Clone, Copy)]
struct Operands {
    k: usize,
    n: usize,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
}

/// Picks the monomorphised kernel: `NV` vectors per row, `RB` rows per block with at most
/// 16 accumulators (the remaining rows one at a time).
unsafe fn dispatch(nv: usize, m: usize, ops: Operands) {
    macro_rules! go {
        ($nv:literal, $rb:literal) => {{
            let full = m / $rb * $rb;
            for r0 in (0..full).step_by($rb) {
                // SAFETY: rows r0..r0+RB of A and C exist.
                unsafe { rows::<$rb, $nv>(r0, ops) };
            }
            for r0 in full..m {
                // SAFETY: row r0 exists.
                unsafe { rows::<1, $nv>(r0, ops) };
            }
        }};
    }
    match nv {
        1 => go!(1, 8),
        2 => go!(2, 6),
        3 => go!(3, 4),
        4 => go!(4, 3),
        5 => go!(5, 2),
        6 => go!(6, 2),
        7 => go!(7, 2),
        _ => go!(8, 1),
    }
}

/// Rows `r0..r0+RB` of C: for each k-block, `RB × NV` accumulators, one FMA chain per
/// element over k, then the store rule of the module doc.
#[target_feature(enable = "avx512f")]
unsafe fn rows<const RB: usize, const NV: usize>(r0: usize, ops: Operands) {
    let Operands {
        k,
        n,
        a,
        rsa,
        csa,
        b,
        rsb,
        beta,
        c,
        rsc,
    } = ops;
    // lanes of the last vector that hold columns < n
    let tail = n - 16 * (NV - 1);
    let last: __mmask16 = if tail >= 16 {
        0xffff
    } else {
        (1u16 << tail) - 1
    };
    let mask = |v: usize| if v + 1 == NV { last } else { 0xffff };
    let betav = _mm512_set1_ps(beta);
    for k0 in (0..k).step_by(KC) {
        let k1 = (k0 + KC).min(k);
        let mut acc = [[_mm512_setzero_ps(); NV]; RB];
        for kk in k0..k1 {
            let mut bv = [_mm512_setzero_ps(); NV];
            for (v, bv) in bv.iter_mut().enumerate() {
                // SAFETY: columns 16v.. of row kk of B, masked to those < n.
                *bv = unsafe {
                    _mm512_maskz_loadu_ps(mask(v), b.offset(kk as isize * rsb + 16 * v as isize))
                };
            }
            for (i, acc) in acc.iter_mut().enumerate() {
                // SAFETY: element (r0 + i, kk) of A.
                let av = _mm512_set1_ps(unsafe {
                    *a.offset((r0 + i) as isize * rsa + kk as isize * csa)
                });
                for v in 0..NV {
                    acc[v] = _mm512_fmadd_ps(av, bv[v], acc[v]);
                }
            }
        }
        for (i, acc) in acc.iter().enumerate() {
            for (v, &acc) in acc.iter().enumerate() {
                // SAFETY: columns 16v.. of row r0 + i of C, masked to those < n.
                let p = unsafe { c.offset((r0 + i) as isize * rsc + 16 * v as isize) };
                let out = if k0 == 0 && beta == 0.0 {
                    acc
                } else {
                    let cv = unsafe { _mm512_maskz_loadu_ps(mask(v), p) };
                    let cv = if k0 == 0 {
                        _mm512_mul_ps(cv, betav)
                    } else {
                        cv
                    };
                    _mm512_add_ps(cv, acc)
                };
                unsafe { _mm512_mask_storeu_ps(p, mask(v), out) };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(len: usize, seed: u64) -> Vec<f32> {
        let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                ((x >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 4.0
            })
            .collect()
    }

    #[test]
    fn thin_products_are_bit_identical_to_matrixmultiply() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            eprintln!("skipped: no AVX-512F here, so the thin path never runs");
            return;
        }
        let mut checked = 0;
        for (m, k, n) in [
            (1, 111, 128),
            (1, 376, 128),
            (2, 17, 64),
            (128, 64, 1),
            (64, 128, 1),
            (128, 1, 64),
            (128, 128, 8),
            (128, 8, 128),
            (128, 64, 6),
            (9, 300, 3),
            (2, 520, 17),
            (17, 520, 16),
            (33, 16, 100),
            (5, 7, 16),
        ] {
            for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
                for beta in [0.0f32, 1.0, 0.5] {
                    assert!(applies(m, k, n), "{m}x{k}x{n}");
                    let a = data(m * k, (m * 31 + k) as u64);
                    let b = data(k * n, (k * 17 + n) as u64);
                    let c0 = data(m * n, 7);
                    let (rsa, csa) = if ta { (1, m as isize) } else { (k as isize, 1) };
                    let (rsb, csb) = if tb { (1, k as isize) } else { (n as isize, 1) };
                    let (mut want, mut got) = (c0.clone(), c0.clone());
                    let (ap, bp) = (a.as_ptr(), b.as_ptr());
                    // SAFETY: all views are in bounds of their vectors.
                    unsafe {
                        matrixmultiply::sgemm(
                            m,
                            k,
                            n,
                            1.0,
                            ap,
                            rsa,
                            csa,
                            bp,
                            rsb,
                            csb,
                            beta,
                            want.as_mut_ptr(),
                            n as isize,
                            1,
                        );
                        let (g, r, cs) = (got.as_mut_ptr(), n as isize, 1);
                        assert!(sgemm(m, k, n, ap, rsa, csa, bp, rsb, csb, beta, g, r, cs));
                    }
                    let same = want
                        .iter()
                        .zip(&got)
                        .all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "{m}x{k}x{n} ta={ta} tb={tb} beta={beta}");
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 14 * 4 * 3);
    }

    #[test]
    fn wide_and_thick_products_are_left_to_matrixmultiply() {
        assert!(!applies(128, 128, 128));
        assert!(!applies(1, 128, 129));
        assert!(applies(128, 128, 16) && applies(1, 500, 128) && applies(128, 8, 64));
    }
}
