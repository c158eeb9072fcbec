//! The `f32` matrix product on AVX-512 machines, computing exactly the bits
//! `matrixmultiply` would, without its packing.
//!
//! # Why hand-written
//!
//! `matrixmultiply` packs both operands into 16×16 tiles and allocates its packing buffers on
//! every call. The products of a DDPG update are small (batch 128, layers of at most a few
//! hundred units), so the packing, the allocation and its 16-row micro-kernel (one load of B
//! and 16 broadcasts of A per 16 multiply-adds: bound by loads) cost a large share of the
//! time; on the thin products (the batch-1 actor forward of every rollout step, the 1-column
//! critic output, the 2- to 16-wide action outputs) they are most of it: `1×111×128` took
//! 5.6 µs and `128×64×1` 3.9 µs, about 2 GMAC/s. The kernel here reads A and B where they
//! lie (only a B with strided columns, the transposed weights of a backward pass, is copied
//! once per call) and keeps up to 24 accumulators (6 rows × 64 columns: 10 loads per 24
//! multiply-adds). The `gemm` crate (0.19) was 1.6-8× faster than `matrixmultiply` on the
//! thin shapes but 18-34 % slower on the square ones, and nothing ties its rounding to
//! `matrixmultiply`'s (figures in `docs/performance.md`).
//!
//! # Same bits as `matrixmultiply`
//!
//! Its AVX-512 micro-kernel computes every element of C as one fused multiply-add chain
//! over k, starting from +0, in blocks of `KC` = 256 along k; the first block is stored as
//! `C·β + acc` (`acc` when β = 0), later blocks as `C + acc`, and α = 1 leaves `acc` as is.
//! The kernel here does the same operations in the same order for every element, only
//! tiled differently, so a product gives identical results whichever library ran it (a test
//! compares them bit for bit on many shapes and strides, and fails if a new
//! `matrixmultiply` changes its kernel's arithmetic). That also keeps the property that a
//! row's result does not depend on the batch it is in. This path runs only where
//! `matrixmultiply` would pick that kernel (AVX-512F); elsewhere `matrixmultiply` runs.

use std::arch::x86_64::*;
use std::cell::RefCell;

use super::simd::first_lanes;

/// `matrixmultiply`'s k-block length for `f32` (`archparam::S_KC`).
const KC: usize = 256;

/// C at most this many columns wide (and at least 16 rows) is computed sixteen rows per
/// vector instead of sixteen columns where A is already stored by columns (the kernel
/// gradients of the action outputs) or C is 1-2 wide (the critic's output): otherwise they
/// would use 1-8 of a vector's 16 lanes.
const NARROW: usize = 8;

thread_local! {
    /// An operand repacked row-major: B with strided columns, or Aᵀ for [`narrow`] (one
    /// product packs at most one of them).
    static PACK: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` on the `rows × cols` matrix at `src` (strides `rs`, `cs`) copied row-major into
/// this thread's packing buffer.
///
/// # Safety
/// Every element of the matrix must be readable.
unsafe fn with_packed(
    rows: usize,
    cols: usize,
    src: *const f32,
    rs: isize,
    cs: isize,
    f: impl FnOnce(*const f32),
) {
    PACK.with(|p| {
        let mut p = p.borrow_mut();
        if p.len() < rows * cols {
            p.resize(rows * cols, 0.0);
        }
        let p = &mut p[..rows * cols];
        // SAFETY: forwarded; `p` holds rows × cols.
        unsafe { pack(rows, cols, src, rs, cs, p) };
        f(p.as_ptr());
    });
}

/// `C ← A·B + β·C` on raw strided storage if this path applies (AVX-512F, C row-major,
/// k > 0); returns false (touching nothing) otherwise.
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
    if csc != 1 || k == 0 || !std::arch::is_x86_feature_detected!("avx512f") {
        return false;
    }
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
    // Transposing a row-major A costs as much as a 3- to 8-wide product saves.
    let narrow_pays = rsa == 1 || n <= 2;
    if n <= NARROW && m >= 16 && narrow_pays && (m as isize).saturating_mul(rsc) < i32::MAX as isize
    {
        // SAFETY: forwarded.
        unsafe { narrow(m, ops, csb) };
    } else if csb == 1 {
        // SAFETY: forwarded; B's rows are read with masked loads that stay inside them.
        unsafe { strips(m, ops) };
    } else {
        let run = |packed: *const f32| {
            let ops = Operands {
                b: packed,
                rsb: n as isize,
                ..ops
            };
            // SAFETY: the packed B is k × n, row stride n.
            unsafe { strips(m, ops) };
        };
        // SAFETY: every (kk, j) read is an element of B.
        unsafe { with_packed(k, n, b, rsb, csb, run) };
    }
    true
}

/// Whether the store rule reads C after the k-block starting at `k0` (not for the first
/// block when β = 0: C is then only written).
#[inline(always)]
fn reads_c(k0: usize, beta: f32) -> bool {
    !(k0 == 0 && beta == 0.0)
}

/// `matrixmultiply`'s store rule: what C becomes after a k-block, from the block's
/// accumulators and C's current values `now` (read when [`reads_c`]): `acc` when there is
/// nothing to read, `now·β + acc` after the first block, `now + acc` after later ones.
#[target_feature(enable = "avx512f")]
#[inline]
fn stored(acc: __m512, now: Option<__m512>, first_block: bool, betav: __m512) -> __m512 {
    match now {
        None => acc,
        Some(cv) if first_block => _mm512_add_ps(_mm512_mul_ps(cv, betav), acc),
        Some(cv) => _mm512_add_ps(cv, acc),
    }
}

/// The narrow-C path: Aᵀ's columns (A's rows) sixteen to a vector, B's elements broadcast.
/// `ops.b`'s columns are `csb` apart.
///
/// # Safety
/// As [`sgemm`]; `ops.n <= NARROW`.
unsafe fn narrow(m: usize, ops: Operands, csb: isize) {
    if ops.rsa == 1 {
        // Aᵀ is already row-major along A's rows: (p, i) at p·csa + i.
        // SAFETY: forwarded.
        return unsafe { narrow_dispatch(m, ops, ops.a, ops.csa, csb) };
    }
    // SAFETY: the packed Aᵀ is k × m, row stride m.
    let run = |at: *const f32| unsafe { narrow_dispatch(m, ops, at, m as isize, csb) };
    // SAFETY: Aᵀ (k × m, element (p, i) at p·csa + i·rsa) lies inside A.
    unsafe { with_packed(ops.k, m, ops.a, ops.csa, ops.rsa, run) };
}

/// Picks [`narrow_rows`] for C's width: enough row vectors for eight independent chains.
unsafe fn narrow_dispatch(m: usize, ops: Operands, at: *const f32, rsat: isize, csb: isize) {
    macro_rules! go {
        ($n:literal, $rv:literal) => {{
            let mut i0 = 0;
            while i0 < m {
                // SAFETY: rows i0..min(i0 + 16·RV, m) of C (masked beyond m).
                unsafe { narrow_rows::<$n, $rv>(i0, m, ops, at, rsat, csb) };
                i0 += 16 * $rv;
            }
        }};
    }
    match ops.n {
        1 => go!(1, 8),
        2 => go!(2, 4),
        3 => go!(3, 3),
        4 => go!(4, 2),
        5 => go!(5, 2),
        6 => go!(6, 2),
        7 => go!(7, 2),
        _ => go!(8, 2),
    }
}

/// Rows `i0..i0 + 16·RV` (those < m) of an `N`-column C: accumulators hold sixteen rows of one
/// column; per k, RV loads of Aᵀ and N broadcasts of B. C is read and written with
/// gathers and scatters; the store rule is the module doc's.
#[target_feature(enable = "avx512f")]
unsafe fn narrow_rows<const N: usize, const RV: usize>(
    i0: usize,
    m: usize,
    ops: Operands,
    at: *const f32,
    rsat: isize,
    csb: isize,
) {
    let Operands {
        k,
        b,
        rsb,
        beta,
        c,
        rsc,
        ..
    } = ops;
    let mask = |v: usize| -> __mmask16 { first_lanes(m.saturating_sub(i0 + 16 * v)) };
    let lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let betav = _mm512_set1_ps(beta);
    for k0 in (0..k).step_by(KC) {
        let k1 = (k0 + KC).min(k);
        let mut acc = [[_mm512_setzero_ps(); RV]; N];
        for kk in k0..k1 {
            let mut av = [_mm512_setzero_ps(); RV];
            for (v, av) in av.iter_mut().enumerate() {
                // SAFETY: row kk of Aᵀ, columns i0 + 16v.. masked to those < m.
                *av = unsafe {
                    _mm512_maskz_loadu_ps(
                        mask(v),
                        at.offset(kk as isize * rsat + (i0 + 16 * v) as isize),
                    )
                };
            }
            for (j, acc) in acc.iter_mut().enumerate() {
                // SAFETY: element (kk, j) of B.
                let bv = _mm512_set1_ps(unsafe { *b.offset(kk as isize * rsb + j as isize * csb) });
                for v in 0..RV {
                    acc[v] = _mm512_fmadd_ps(av[v], bv, acc[v]);
                }
            }
        }
        for (j, acc) in acc.iter().enumerate() {
            for (v, &acc) in acc.iter().enumerate() {
                let mk = mask(v);
                if mk == 0 {
                    continue;
                }
                // element (i0 + 16v + l, j) of C is at c + j + (i0 + 16v + l)·rsc
                let rows = _mm512_add_epi32(_mm512_set1_epi32((i0 + 16 * v) as i32), lane);
                let idx = _mm512_mullo_epi32(rows, _mm512_set1_epi32(rsc as i32));
                // SAFETY: column j of C.
                let base = unsafe { c.add(j) };
                let now = if reads_c(k0, beta) {
                    // SAFETY: the masked lanes address rows < m of column j.
                    Some(unsafe {
                        _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), mk, idx, base.cast())
                    })
                } else {
                    None
                };
                let out = stored(acc, now, k0 == 0, betav);
                // SAFETY: as for the gather.
                unsafe { _mm512_mask_i32scatter_ps::<4>(base.cast(), mk, idx, out) };
            }
        }
    }
}

/// Copies B (k × n, strides `rsb`, `csb`) to `p` row-major. A B with contiguous columns of
/// k (the transposed weights of a backward pass) goes through 8×8 register transposes;
/// copying it element by element cost as much as the product it feeds.
///
/// # Safety
/// Every element of B must be readable; `p.len() == k * n`.
#[target_feature(enable = "avx2")]
unsafe fn pack(k: usize, n: usize, b: *const f32, rsb: isize, csb: isize, p: &mut [f32]) {
    // SAFETY (all reads below): (kk, j) with kk < k, j < n is an element of B.
    let at = |kk: usize, j: usize| unsafe { *b.offset(kk as isize * rsb + j as isize * csb) };
    let (k8, n8) = if rsb == 1 {
        (k / 8 * 8, n / 8 * 8)
    } else {
        (0, 0)
    };
    // 16 rows of the packed B at a time (8 KB for n = 128, so they stay in L1), each sweep
    // reading whole 64-byte lines of B's columns.
    for kk0 in (0..k8).step_by(16) {
        for j0 in (0..n8).step_by(8) {
            for kk in (kk0..(kk0 + 16).min(k8)).step_by(8) {
                // SAFETY: column j0 + i of B holds kk..kk+8 contiguously (rsb = 1), and
                // rows kk..kk+8, columns j0..j0+8 of `p` exist.
                unsafe {
                    // (no closure here: closures do not inherit the target features)
                    let mut r = [_mm256_setzero_ps(); 8];
                    for (i, r) in r.iter_mut().enumerate() {
                        *r = _mm256_loadu_ps(b.offset(kk as isize + (j0 + i) as isize * csb));
                    }
                    for (row, v) in transpose8(r).into_iter().enumerate() {
                        _mm256_storeu_ps(p.as_mut_ptr().add((kk + row) * n + j0), v);
                    }
                }
            }
        }
    }
    for kk in 0..k {
        let from = if kk < k8 { n8 } else { 0 };
        for j in from..n {
            p[kk * n + j] = at(kk, j);
        }
    }
}

/// The 8×8 transpose of the rows `r` (`r[i]` lane `j` becomes lane `i` of row `j`).
#[inline(always)]
unsafe fn transpose8(r: [__m256; 8]) -> [__m256; 8] {
    // SAFETY: register-only AVX operations; the caller enabled AVX2.
    unsafe {
        let t: [__m256; 8] = [
            _mm256_unpacklo_ps(r[0], r[1]),
            _mm256_unpackhi_ps(r[0], r[1]),
            _mm256_unpacklo_ps(r[2], r[3]),
            _mm256_unpackhi_ps(r[2], r[3]),
            _mm256_unpacklo_ps(r[4], r[5]),
            _mm256_unpackhi_ps(r[4], r[5]),
            _mm256_unpacklo_ps(r[6], r[7]),
            _mm256_unpackhi_ps(r[6], r[7]),
        ];
        let u: [__m256; 8] = [
            _mm256_shuffle_ps::<0x44>(t[0], t[2]),
            _mm256_shuffle_ps::<0xee>(t[0], t[2]),
            _mm256_shuffle_ps::<0x44>(t[1], t[3]),
            _mm256_shuffle_ps::<0xee>(t[1], t[3]),
            _mm256_shuffle_ps::<0x44>(t[4], t[6]),
            _mm256_shuffle_ps::<0xee>(t[4], t[6]),
            _mm256_shuffle_ps::<0x44>(t[5], t[7]),
            _mm256_shuffle_ps::<0xee>(t[5], t[7]),
        ];
        [
            _mm256_permute2f128_ps::<0x20>(u[0], u[4]),
            _mm256_permute2f128_ps::<0x20>(u[1], u[5]),
            _mm256_permute2f128_ps::<0x20>(u[2], u[6]),
            _mm256_permute2f128_ps::<0x20>(u[3], u[7]),
            _mm256_permute2f128_ps::<0x31>(u[0], u[4]),
            _mm256_permute2f128_ps::<0x31>(u[1], u[5]),
            _mm256_permute2f128_ps::<0x31>(u[2], u[6]),
            _mm256_permute2f128_ps::<0x31>(u[3], u[7]),
        ]
    }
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

/// Cuts C into strips of columns (64 wide, or 128 for the one- and two-row products, which
/// read each row of B once anyway) and runs each strip's rows in blocks.
unsafe fn strips(m: usize, ops: Operands) {
    let widest = if m <= 2 { 8 } else { 4 };
    let mut j0 = 0;
    while j0 < ops.n {
        let nv = (ops.n - j0).div_ceil(16).min(widest);
        let cols = (ops.n - j0).min(16 * nv);
        let strip = Operands {
            n: cols,
            // SAFETY: column j0 < n of B and C.
            b: unsafe { ops.b.add(j0) },
            c: unsafe { ops.c.add(j0) },
            ..ops
        };
        // SAFETY: forwarded; the strip lies inside B and C.
        unsafe { blocks(nv, m, strip) };
        j0 += cols;
    }
}

/// Picks the monomorphised kernel for a strip of `nv` vectors: full blocks of at most 24
/// accumulators, then the remaining rows in blocks of 4, 2 and 1.
unsafe fn blocks(nv: usize, m: usize, ops: Operands) {
    macro_rules! go {
        ($nv:literal, $rb:literal) => {{
            let (mut r0, rb): (usize, usize) = (0, $rb);
            while r0 + rb <= m {
                // SAFETY: rows r0..r0+RB of A and C exist.
                unsafe { rows::<$rb, $nv>(r0, ops) };
                r0 += $rb;
            }
            while $rb > 4 && r0 + 4 <= m {
                // SAFETY: as above.
                unsafe { rows::<4, $nv>(r0, ops) };
                r0 += 4;
            }
            while $rb > 2 && r0 + 2 <= m {
                // SAFETY: as above.
                unsafe { rows::<2, $nv>(r0, ops) };
                r0 += 2;
            }
            if r0 < m {
                // SAFETY: as above.
                unsafe { rows::<1, $nv>(r0, ops) };
            }
        }};
    }
    match nv {
        1 => go!(1, 16),
        2 => go!(2, 12),
        3 => go!(3, 8),
        4 => go!(4, 6),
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
    let last: __mmask16 = first_lanes(n - 16 * (NV - 1));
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
                let now = if reads_c(k0, beta) {
                    // SAFETY: as for the store below.
                    Some(unsafe { _mm512_maskz_loadu_ps(mask(v), p) })
                } else {
                    None
                };
                let out = stored(acc, now, k0 == 0, betav);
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
    fn products_are_bit_identical_to_matrixmultiply() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            eprintln!("skipped: no AVX-512F here, so this path never runs");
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
            // the square and near-square products of a batch-128 update
            (128, 128, 128),
            (128, 111, 128),
            (111, 128, 128),
            (128, 70, 64),
            (64, 128, 70),
            (128, 376, 128),
            (376, 128, 128),
            (127, 33, 97),
            (23, 260, 200),
            (3, 128, 300),
            // narrow C (computed by rows): tails of rows, k beyond one block
            (17, 300, 5),
            (100, 9, 2),
            (16, 1, 1),
            (33, 520, 7),
        ] {
            for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
                for beta in [0.0f32, 1.0, 0.5] {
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
        assert_eq!(checked, 28 * 4 * 3);
    }
}
