//! Per-row reductions of layer norm (Σx, Σ(x − m)², Σa·b) in one fixed eight-lane order.
//!
//! Every reduction keeps eight partial sums, lane `i` taking elements `i, i+8, i+16, …` in
//! order, combines them as `((a0+a4)+(a1+a5))+((a2+a6)+(a3+a7))` and then adds the remainder
//! left to right. The generic versions are plain Rust; the `f32` versions compute exactly the
//! same operations with explicit AVX intrinsics, eight rows at a time (four for the sweep
//! that keeps two sums per row). The first forward sweep also adds the bias (written back;
//! on AVX-512 machines with 16-lane loads and stores, the sums still eight-lane), and the
//! backward pass's Σx and Σx·y share one sweep.
//!
//! # Why hand-written AVX
//!
//! Eight lanes are one AVX register, so a single row is one dependent chain of adds (one
//! per four cycles); and LLVM's SLP vectoriser turns the eight-lane loop into 4-wide
//! shuffles besides (measured: ~1 cycle per element). Interleaving eight independent chains in
//! explicit 8-wide registers keeps both adders busy without changing any row's order of
//! operations, so results stay bit-identical to the generic code (a test pins this) and
//! do not depend on how many rows a batch has.

use super::float::Float;

/// Combines eight lanes in the fixed order.
#[inline(always)]
fn combine<T: Float>(a: &[T; 8]) -> T {
    ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7]))
}

/// Σ x, eight lanes.
#[inline(always)]
pub(crate) fn sum<T: Float>(x: &[T]) -> T {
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
pub(crate) fn sum_sq_dev<T: Float>(x: &[T], m: T) -> T {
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
pub(crate) fn dot<T: Float>(a: &[T], b: &[T]) -> T {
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

/// The per-row reductions of a layer-norm block (`rows` rows of width `n`, stored
/// contiguously), in the fixed eight-lane order of [`sum`] and [`dot`]. `f32` overrides all
/// three with AVX kernels that compute the same bits faster.
pub trait RowReduce: Float {
    /// Layer norm's first sweep over `sums.len()` rows of width `n` stored contiguously in
    /// `x`: adds `bias` to each row in place and writes the row sums.
    #[inline(always)]
    fn bias_sum_rows(x: &mut [Self], n: usize, bias: &[Self], sums: &mut [Self]) {
        bias_sum_rows_generic(x, n, bias, sums)
    }
    /// `out[r] = Σ (x[r] − m[r])²` over the rows.
    #[inline(always)]
    fn sq_dev_rows(x: &[Self], n: usize, m: &[Self], out: &mut [Self]) {
        sq_dev_rows_generic(x, n, m, out)
    }
    /// `sums[r] = Σ x[r]`, `dots[r] = Σ x[r]·y[r]` over the rows in one sweep.
    #[inline(always)]
    fn sum_dot_rows(x: &[Self], y: &[Self], n: usize, sums: &mut [Self], dots: &mut [Self]) {
        sum_dot_rows_generic(x, y, n, sums, dots)
    }
}

impl RowReduce for f64 {}

impl RowReduce for f32 {
    #[inline(always)]
    fn bias_sum_rows(x: &mut [f32], n: usize, bias: &[f32], sums: &mut [f32]) {
        bias_sum_rows_f32(x, n, bias, sums)
    }
    #[inline(always)]
    fn sq_dev_rows(x: &[f32], n: usize, m: &[f32], out: &mut [f32]) {
        sq_dev_rows_f32(x, n, m, out)
    }
    #[inline(always)]
    fn sum_dot_rows(x: &[f32], y: &[f32], n: usize, sums: &mut [f32], dots: &mut [f32]) {
        sum_dot_rows_f32(x, y, n, sums, dots)
    }
}

// The per-row reductions of a layer-norm block: `rows` rows of width `n`, stored
// contiguously ([`RowReduce::bias_sum_rows`] and its siblings dispatch here).

/// Generic [`RowReduce::bias_sum_rows`].
pub(crate) fn bias_sum_rows_generic<T: Float>(x: &mut [T], n: usize, bias: &[T], sums: &mut [T]) {
    for (xr, s) in x.chunks_exact_mut(n).zip(sums.iter_mut()) {
        for (v, &b) in xr.iter_mut().zip(bias) {
            *v += b;
        }
        *s = sum(xr);
    }
}

/// Generic [`RowReduce::sq_dev_rows`].
pub(crate) fn sq_dev_rows_generic<T: Float>(x: &[T], n: usize, m: &[T], out: &mut [T]) {
    for ((xr, &m), o) in x.chunks_exact(n).zip(m).zip(out.iter_mut()) {
        *o = sum_sq_dev(xr, m);
    }
}

/// Generic [`RowReduce::sum_dot_rows`].
pub(crate) fn sum_dot_rows_generic<T: Float>(
    x: &[T],
    y: &[T],
    n: usize,
    sums: &mut [T],
    dots: &mut [T],
) {
    let rows = x.chunks_exact(n).zip(y.chunks_exact(n));
    for ((xr, yr), (s, d)) in rows.zip(sums.iter_mut().zip(dots.iter_mut())) {
        *s = sum(xr);
        *d = dot(xr, yr);
    }
}

/// `f32` [`RowReduce::bias_sum_rows`]: AVX when the CPU has it (eight rows interleaved).
pub(crate) fn bias_sum_rows_f32(x: &mut [f32], n: usize, bias: &[f32], sums: &mut [f32]) {
    assert!(
        x.len() >= sums.len() * n && bias.len() >= n,
        "bias_sum_rows: lengths"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if super::simd::has_avx512() {
            // SAFETY: the CPU has AVX-512F; lengths were checked above.
            return unsafe { avx::bias_sum_rows_512(x.as_mut_ptr(), n, bias, sums) };
        }
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX; lengths were checked above.
            return unsafe { avx::rows(Op::BiasSum(bias), x.as_mut_ptr(), n, sums, &mut []) };
        }
    }
    bias_sum_rows_generic(x, n, bias, sums)
}

/// `f32` [`RowReduce::sq_dev_rows`].
pub(crate) fn sq_dev_rows_f32(x: &[f32], n: usize, m: &[f32], out: &mut [f32]) {
    assert!(
        x.len() >= out.len() * n && m.len() >= out.len(),
        "sq_dev_rows: lengths"
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX; lengths were checked above; x is only read.
        return unsafe { avx::rows(Op::SqDev(m), x.as_ptr().cast_mut(), n, out, &mut []) };
    }
    sq_dev_rows_generic(x, n, m, out)
}

/// `f32` [`RowReduce::sum_dot_rows`].
pub(crate) fn sum_dot_rows_f32(x: &[f32], y: &[f32], n: usize, sums: &mut [f32], dots: &mut [f32]) {
    let rows = sums.len();
    assert!(
        x.len() >= rows * n && y.len() >= rows * n && dots.len() == rows,
        "sum_dot_rows: lengths"
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX; lengths were checked above; x is only read.
        return unsafe { avx::rows(Op::SumDot(y), x.as_ptr().cast_mut(), n, sums, dots) };
    }
    sum_dot_rows_generic(x, y, n, sums, dots)
}

/// What the AVX kernel computes per row.
#[derive(Clone, Copy)]
enum Op<'a> {
    /// x += bias (written back); out = Σ x.
    BiasSum(&'a [f32]),
    /// out = Σ (x − m[r])².
    SqDev(&'a [f32]),
    /// out = Σ x; out2 = Σ x·y.
    SumDot(&'a [f32]),
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::Op;
    use std::arch::x86_64::*;

    /// Eight rows at a time (four for `SumDot`, which keeps two sums per row), then the rest
    /// one by one: eight independent chains of adds keep both adders busy. Same order per
    /// row as the generic code.
    ///
    /// # Safety
    /// AVX; `x` holds `out.len()` rows of `n` (written only by `BiasSum`); the op's slices
    /// are as long as the row count (`SqDev`) or `x` (`SumDot`, whose `out2` has a slot
    /// per row), `bias` has `n` entries.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn rows(
        op: Op<'_>,
        x: *mut f32,
        n: usize,
        out: &mut [f32],
        out2: &mut [f32],
    ) {
        let rows = out.len();
        let mut r = 0;
        // SAFETY (all calls): rows r..r+Q exist; the rest is the caller's contract.
        if let Op::SumDot(_) = op {
            while r + 4 <= rows {
                unsafe { block::<4>(op, x, n, r, out, out2) };
                r += 4;
            }
        } else {
            while r + 8 <= rows {
                unsafe { block::<8>(op, x, n, r, out, out2) };
                r += 8;
            }
        }
        while r < rows {
            unsafe { block::<1>(op, x, n, r, out, out2) };
            r += 1;
        }
    }

    /// [`Op::BiasSum`] with sixteen-lane loads, bias adds and stores: the eight-lane sums take
    /// each vector's low half, then its high half, the same chunks in the same order. Half
    /// the stores of the eight-lane version: a 128 x 128 sweep measured ~2.6k cycles against
    /// ~3.0k.
    ///
    /// # Safety
    /// AVX-512F; `x` holds `sums.len()` rows of `n`, `bias` has `n` entries.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn bias_sum_rows_512(x: *mut f32, n: usize, bias: &[f32], sums: &mut [f32]) {
        let rows = sums.len();
        let mut r = 0;
        while r + 8 <= rows {
            // SAFETY: rows r..r + 8 exist.
            unsafe { bias_sum_block_512::<8>(x, n, bias, r, sums) };
            r += 8;
        }
        while r < rows {
            // SAFETY: row r exists.
            unsafe { bias_sum_block_512::<1>(x, n, bias, r, sums) };
            r += 1;
        }
    }

    /// Rows `r..r + Q` of [`bias_sum_rows_512`].
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn bias_sum_block_512<const Q: usize>(
        x: *mut f32,
        n: usize,
        bias: &[f32],
        r: usize,
        sums: &mut [f32],
    ) {
        let (full16, full8) = (n / 16 * 16, n / 8 * 8);
        let mut acc = [_mm256_setzero_ps(); Q];
        let mut j = 0;
        while j < full16 {
            // SAFETY: columns j..j + 16 <= n of the bias and of rows r..r + Q.
            unsafe {
                let bv = _mm512_loadu_ps(bias.as_ptr().add(j));
                for (i, acc) in acc.iter_mut().enumerate() {
                    let p = x.add((r + i) * n + j);
                    let z = _mm512_add_ps(_mm512_loadu_ps(p), bv);
                    _mm512_storeu_ps(p, z);
                    let high = _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(z)));
                    *acc = _mm256_add_ps(_mm256_add_ps(*acc, _mm512_castps512_ps256(z)), high);
                }
            }
            j += 16;
        }
        if j < full8 {
            // SAFETY: columns j..j + 8 <= n, as above.
            unsafe {
                let bv = _mm256_loadu_ps(bias.as_ptr().add(j));
                for (i, acc) in acc.iter_mut().enumerate() {
                    let p = x.add((r + i) * n + j);
                    let z = _mm256_add_ps(_mm256_loadu_ps(p), bv);
                    _mm256_storeu_ps(p, z);
                    *acc = _mm256_add_ps(*acc, z);
                }
            }
        }
        for (i, &acc) in acc.iter().enumerate() {
            let mut s = combine8(acc);
            for (jj, &b) in bias.iter().enumerate().take(n).skip(full8) {
                // SAFETY: element jj < n of row r + i.
                let v = unsafe { &mut *x.add((r + i) * n + jj) };
                *v += b;
                s += *v;
            }
            sums[r + i] = s;
        }
    }

    /// [`combine`] in registers (going through memory cost a store-forwarding stall per
    /// row): `((a0+a4)+(a1+a5))+((a2+a6)+(a3+a7))`, the same additions.
    #[target_feature(enable = "avx")]
    #[inline]
    fn combine8(a: __m256) -> f32 {
        // [a0+a4, a1+a5, a2+a6, a3+a7]
        let s = _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps::<1>(a));
        // [s0+s1, s1+s0, s2+s3, s3+s2]
        let t = _mm_add_ps(s, _mm_shuffle_ps::<0xb1>(s, s));
        // t0 + t2
        _mm_cvtss_f32(_mm_add_ss(t, _mm_movehl_ps(t, t)))
    }

    /// Rows `r..r + Q`.
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn block<const Q: usize>(
        op: Op<'_>,
        x: *mut f32,
        n: usize,
        r: usize,
        out: &mut [f32],
        out2: &mut [f32],
    ) {
        let q = Q;
        let full = n / 8 * 8;
        let mut acc = [_mm256_setzero_ps(); Q];
        let mut acc2 = [_mm256_setzero_ps(); Q];
        let mut mv = [_mm256_setzero_ps(); Q];
        if let Op::SqDev(m) = op {
            for i in 0..q {
                mv[i] = _mm256_set1_ps(m[r + i]);
            }
        }
        let mut j = 0;
        while j < full {
            for i in 0..q {
                let at = (r + i) * n + j;
                // SAFETY: at + 8 <= (r + i + 1) * n, inside x (and y, laid out alike).
                unsafe {
                    let v = _mm256_loadu_ps(x.add(at));
                    match op {
                        Op::BiasSum(b) => {
                            let z = _mm256_add_ps(v, _mm256_loadu_ps(b.as_ptr().add(j)));
                            _mm256_storeu_ps(x.add(at), z);
                            acc[i] = _mm256_add_ps(acc[i], z);
                        }
                        Op::SqDev(_) => {
                            let d = _mm256_sub_ps(v, mv[i]);
                            acc[i] = _mm256_add_ps(acc[i], _mm256_mul_ps(d, d));
                        }
                        Op::SumDot(y) => {
                            let w = _mm256_loadu_ps(y.as_ptr().add(at));
                            acc[i] = _mm256_add_ps(acc[i], v);
                            acc2[i] = _mm256_add_ps(acc2[i], _mm256_mul_ps(v, w));
                        }
                    }
                }
            }
            j += 8;
        }
        for i in 0..q {
            let base = (r + i) * n;
            let mut s = combine8(acc[i]);
            let mut s2 = 0.0;
            if let Op::SumDot(_) = op {
                s2 = combine8(acc2[i]);
            }
            for jj in full..n {
                // SAFETY: element jj < n of row r + i.
                let v = unsafe { x.add(base + jj) };
                match op {
                    Op::BiasSum(b) => unsafe {
                        *v += b[jj];
                        s += *v;
                    },
                    Op::SqDev(m) => {
                        let d = unsafe { *v } - m[r + i];
                        s += d * d;
                    }
                    Op::SumDot(y) => {
                        let v = unsafe { *v };
                        s += v;
                        s2 += v * y[base + jj];
                    }
                }
            }
            out[r + i] = s;
            if let Op::SumDot(_) = op {
                out2[r + i] = s2;
            }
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

    /// The generic versions' results.
    fn generic_f32(x: &[f32], y: &[f32], m: &[f32], bias: &[f32], n: usize) -> [Vec<f32>; 4] {
        let rows = m.len();
        let mut xb = x.to_vec();
        let mut bs = vec![0.0; rows];
        bias_sum_rows_generic(&mut xb, n, bias, &mut bs);
        let mut sq = vec![0.0; rows];
        sq_dev_rows_generic(x, n, m, &mut sq);
        let (mut s, mut d) = (vec![0.0; rows], vec![0.0; rows]);
        sum_dot_rows_generic(x, y, n, &mut s, &mut d);
        s.extend(d);
        [xb, bs, sq, s]
    }

    #[test]
    fn f32_kernels_match_the_generic_order_bit_for_bit() {
        // widths with and without a remainder, row counts with and without a partial group
        for n in [2, 7, 8, 24, 29, 40, 64, 128] {
            for rows in [1, 3, 4, 5, 9] {
                let x = data(rows * n, n);
                let y = data(rows * n, n + 1);
                let bias = data(n, n + 2);
                let m: Vec<f32> = (0..rows).map(|r| r as f32 * 0.3 - 0.5).collect();
                let want = generic_f32(&x, &y, &m, &bias, n);
                let mut xb = x.clone();
                let mut bs = vec![0.0; rows];
                bias_sum_rows_f32(&mut xb, n, &bias, &mut bs);
                let mut sq = vec![0.0; rows];
                sq_dev_rows_f32(&x, n, &m, &mut sq);
                let (mut s, mut d) = (vec![0.0; rows], vec![0.0; rows]);
                sum_dot_rows_f32(&x, &y, n, &mut s, &mut d);
                s.extend(d);
                assert_eq!([xb, bs, sq, s], want, "n={n} rows={rows}");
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
