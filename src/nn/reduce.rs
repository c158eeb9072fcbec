//! Per-row reductions of layer norm (Σx, Σ(x − m)², Σa·b) in one fixed eight-lane order.
//!
//! Every reduction keeps eight partial sums, lane `i` taking elements `i, i+8, i+16, …` in
//! order, combines them as `((a0+a4)+(a1+a5))+((a2+a6)+(a3+a7))` and then adds the remainder
//! left to right. The generic versions are plain Rust; the `f32` versions compute exactly the
//! same operations with explicit AVX intrinsics, four rows at a time.
//!
//! # Why hand-written AVX
//!
//! Eight lanes are one AVX register, so a single row is one dependent chain of adds (one
//! per four cycles); and LLVM's SLP vectoriser turns the eight-lane loop into 4-wide
//! shuffles besides (measured: ~1 cycle per element). Interleaving four independent rows in
//! explicit 8-wide registers hides the add latency without changing any row's order of
//! operations, so results stay bit-identical to the generic code (a test pins this) and
//! do not depend on how many rows a batch has.

use super::gemm::Real;

/// Combines eight lanes in the fixed order.
#[inline(always)]
fn combine<T: Real>(a: &[T; 8]) -> T {
    ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7]))
}

/// Σ x, eight lanes.
#[inline(always)]
pub(crate) fn sum<T: Real>(x: &[T]) -> T {
    let mut acc = [T::ZERO; 8];
    let chunks = x.chunks_exact(8);
    let rem = chunks.remainder();
    for c in chunks {
        for i in 0..8 {
            acc[i] += c[i];
        }
    }
    let mut s = combine(&acc);
    for &v in rem {
        s += v;
    }
    s
}

/// Σ (x − m)², eight lanes.
#[inline(always)]
pub(crate) fn sum_sq_dev<T: Real>(x: &[T], m: T) -> T {
    let mut acc = [T::ZERO; 8];
    let chunks = x.chunks_exact(8);
    let rem = chunks.remainder();
    for c in chunks {
        for i in 0..8 {
            let d = c[i] - m;
            acc[i] += d * d;
        }
    }
    let mut s = combine(&acc);
    for &v in rem {
        s += (v - m) * (v - m);
    }
    s
}

/// Σ a·b, eight lanes.
#[inline(always)]
pub(crate) fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [T::ZERO; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = combine(&acc);
    for (&x, &y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Which per-row reduction to run over a block of rows.
#[derive(Clone, Copy, Debug)]
pub enum RowOp<'a, T> {
    /// `out[r] = Σ x[r]`.
    Sum,
    /// `out[r] = Σ (x[r] − m[r])²`.
    SqDev(&'a [T]),
    /// `out[r] = Σ x[r]·y[r]` (`y` laid out like `x`).
    Dot(&'a [T]),
}

/// The generic version of [`Real::row_reduce`]: `out[r]` for each of the `out.len()` rows of
/// width `n` stored contiguously in `x`.
pub(crate) fn rows_generic<T: Real>(op: RowOp<'_, T>, x: &[T], n: usize, out: &mut [T]) {
    for (r, o) in out.iter_mut().enumerate() {
        let xr = &x[r * n..(r + 1) * n];
        *o = match op {
            RowOp::Sum => sum(xr),
            RowOp::SqDev(m) => sum_sq_dev(xr, m[r]),
            RowOp::Dot(y) => dot(xr, &y[r * n..(r + 1) * n]),
        };
    }
}

/// The `f32` version of [`Real::row_reduce`]: AVX when the CPU has it, else generic.
pub(crate) fn rows_f32(op: RowOp<'_, f32>, x: &[f32], n: usize, out: &mut [f32]) {
    let rows = out.len();
    assert!(
        x.len() >= rows * n,
        "row_reduce: {rows} rows of {n} need more data"
    );
    match op {
        RowOp::SqDev(m) => assert!(m.len() >= rows),
        RowOp::Dot(y) => assert!(y.len() >= rows * n),
        RowOp::Sum => {}
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX; lengths were checked above.
        return unsafe { avx::rows(op, x, n, out) };
    }
    rows_generic(op, x, n, out)
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{RowOp, combine};
    use std::arch::x86_64::*;

    /// Four rows at a time, then the rest one by one; same order per row as the generic code.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn rows(op: RowOp<'_, f32>, x: &[f32], n: usize, out: &mut [f32]) {
        let rows = out.len();
        let full = n / 8 * 8;
        let mut r = 0;
        while r < rows {
            let q = (rows - r).min(4);
            let mut acc = [_mm256_setzero_ps(); 4];
            let mut mv = [_mm256_setzero_ps(); 4];
            if let RowOp::SqDev(m) = op {
                for i in 0..q {
                    mv[i] = _mm256_set1_ps(m[r + i]);
                }
            }
            let mut j = 0;
            while j < full {
                for i in 0..q {
                    let at = (r + i) * n + j;
                    // SAFETY: at + 8 <= (r + i + 1) * n <= x.len() (checked by the caller).
                    let v = unsafe { _mm256_loadu_ps(x.as_ptr().add(at)) };
                    let t = match op {
                        RowOp::Sum => v,
                        RowOp::SqDev(_) => {
                            let d = _mm256_sub_ps(v, mv[i]);
                            _mm256_mul_ps(d, d)
                        }
                        // SAFETY: y has the layout of x.
                        RowOp::Dot(y) => {
                            _mm256_mul_ps(v, unsafe { _mm256_loadu_ps(y.as_ptr().add(at)) })
                        }
                    };
                    acc[i] = _mm256_add_ps(acc[i], t);
                }
                j += 8;
            }
            for i in 0..q {
                let mut lanes = [0f32; 8];
                // SAFETY: `lanes` holds 8 floats.
                unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), acc[i]) };
                let mut s = combine(&lanes);
                let base = (r + i) * n;
                for jj in full..n {
                    let v = x[base + jj];
                    s += match op {
                        RowOp::Sum => v,
                        RowOp::SqDev(m) => (v - m[r + i]) * (v - m[r + i]),
                        RowOp::Dot(y) => v * y[base + jj],
                    };
                }
                out[r + i] = s;
            }
            r += q;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(len: usize, seed: usize) -> Vec<f32> {
        (0..len)
            .map(|i| (((i + seed) * 7919) % 1013) as f32 / 97.0 - 5.0)
            .collect()
    }

    #[test]
    fn f32_kernels_match_the_generic_order_bit_for_bit() {
        // widths with and without a remainder, row counts with and without a partial group
        for n in [2, 7, 8, 29, 64, 128] {
            for rows in [1, 3, 4, 5, 9] {
                let x = data(rows * n, n);
                let y = data(rows * n, n + 1);
                let m: Vec<f32> = (0..rows).map(|r| r as f32 * 0.3 - 0.5).collect();
                for op in [RowOp::Sum, RowOp::SqDev(&m[..]), RowOp::Dot(&y[..])] {
                    let (mut fast, mut slow) = (vec![0.0; rows], vec![0.0; rows]);
                    rows_f32(op, &x, n, &mut fast);
                    rows_generic(op, &x, n, &mut slow);
                    assert_eq!(fast, slow, "{op:?} n={n} rows={rows}");
                }
            }
        }
    }

    #[test]
    fn reductions_match_plain_sums() {
        let x: Vec<f64> = (0..37).map(|i| (i as f64 * 0.7).sin()).collect();
        let y: Vec<f64> = (0..37).map(|i| (i as f64 * 0.3).cos()).collect();
        let s: f64 = x.iter().sum();
        assert!((sum(&x) - s).abs() < 1e-12);
        let m = s / 37.0;
        let v: f64 = x.iter().map(|a| (a - m) * (a - m)).sum();
        assert!((sum_sq_dev(&x, m) - v).abs() < 1e-12);
        let d: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        assert!((dot(&x, &y) - d).abs() < 1e-12);
    }
}
