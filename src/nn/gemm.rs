//! Strided matrix views and the one matrix product everything else is written on, with each
//! scalar type's kernel behind [`Gemm`].
//!
//! # Why `matrixmultiply` and not nalgebra
//!
//! nalgebra's `gemm` for `f32`/`f64` forwards to `matrixmultiply::sgemm`/`dgemm` itself, but
//! only when every dimension exceeds its `SMALL_DIM` (5); otherwise (the critic's 1-column
//! output, the 2- to 4-wide controller outputs) it falls back to a column-by-column `gemv` loop. It also wants column-major
//! storage, so our row-major TF-layout kernels (`[fan_in, fan_out]`) would need views built
//! per call. Calling `matrixmultiply` directly gives the same micro-kernels (AVX-512/AVX2+FMA,
//! detected at run time) for every shape, arbitrary row/column strides (so transposes and
//! concatenation columns cost nothing), and no view set-up. `wsrl bench update
//! --compare-backends` measures both on the layer shapes of a DDPG update. On the development
//! machine (2-core Xeon with AVX-512, shared) they were within run-to-run noise wherever every
//! dimension is at least 8 (same kernels underneath, 50-77 GMAC/s), and `matrixmultiply` was
//! 3-5x faster on the 1- and 2-column products of the critic and controller outputs
//! (`128x64x1`: 2.3 vs 0.6 GMAC/s; `512x32x2`: 4.4-5.1 vs 0.7-1.2 GMAC/s).
//!
//! `matrixmultiply` packs both operands and allocates its packing buffers inside each call,
//! which costs much of the time on products this small; on AVX-512 machines every `f32`
//! product goes to the hand-written kernel of [`super::sgemm`], which computes the same bits
//! without packing.
//!
//! # Counting multiply-adds
//!
//! Every product adds `m·k·n` to a thread-local counter ([`macs_performed`]); the update
//! benchmark reads it to know exactly how much matrix work one DDPG update does.

use std::cell::Cell;

use super::float::Float;

/// The matrix product of one scalar type: `matrixmultiply`'s (and, for `f32` on AVX-512,
/// [`super::sgemm`]'s, which computes the same bits without packing).
pub trait Gemm: Float {
    /// `C ← α·A·B + β·C` on raw strided storage (`matrixmultiply::{s,d}gemm`).
    ///
    /// # Safety
    /// As `matrixmultiply::sgemm`: every addressed element of A, B, C must be in bounds and C
    /// must not alias A or B or itself.
    #[allow(clippy::too_many_arguments)]
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    );
}

impl Gemm for f32 {
    #[inline(always)]
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: f32,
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
    ) {
        // SAFETY: forwarded contract (both paths compute the same bits; see `sgemm`).
        unsafe {
            #[cfg(target_arch = "x86_64")]
            if alpha == 1.0
                && super::sgemm::sgemm(m, k, n, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
            {
                return;
            }
            matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
        }
    }
}

impl Gemm for f64 {
    #[inline(always)]
    unsafe fn gemm_raw(
        m: usize,
        k: usize,
        n: usize,
        alpha: f64,
        a: *const f64,
        rsa: isize,
        csa: isize,
        b: *const f64,
        rsb: isize,
        csb: isize,
        beta: f64,
        c: *mut f64,
        rsc: isize,
        csc: isize,
    ) {
        // SAFETY: forwarded contract.
        unsafe {
            matrixmultiply::dgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
        }
    }
}

/// A read-only strided matrix view: element (i, j) is `data[i*rs + j*cs]`.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a, T> {
    data: &'a [T],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

/// A mutable strided matrix view: element (i, j) is `data[i*rs + j*cs]`.
#[derive(Debug)]
pub struct MatMut<'a, T> {
    data: &'a mut [T],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

fn extent(rows: usize, cols: usize, rs: usize, cs: usize) -> usize {
    if rows == 0 || cols == 0 {
        0
    } else {
        (rows - 1) * rs + (cols - 1) * cs + 1
    }
}

impl<'a, T> MatRef<'a, T> {
    /// Row-major `rows x cols` at the start of `data`.
    pub fn new(data: &'a [T], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols)
    }
    /// Row-major with row stride `rs >= cols` (e.g. the left columns of a wider matrix).
    pub fn strided(data: &'a [T], rows: usize, cols: usize, rs: usize) -> Self {
        assert!(rs >= cols, "row stride {rs} < cols {cols}");
        let e = extent(rows, cols, rs, 1);
        assert!(
            e <= data.len(),
            "matrix {rows}x{cols} (rs {rs}) needs {e} > {} elements",
            data.len()
        );
        MatRef {
            data,
            rows,
            cols,
            rs,
            cs: 1,
        }
    }
    /// The transpose (a view, no copy).
    pub fn t(self) -> Self {
        MatRef {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
        }
    }
    /// Rows.
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Columns.
    pub fn cols(&self) -> usize {
        self.cols
    }
}

impl<T: Copy> MatRef<'_, T> {
    /// Element (i, j).
    #[inline(always)]
    pub fn at(&self, i: usize, j: usize) -> T {
        self.data[i * self.rs + j * self.cs]
    }
    /// Row `i` (only for views with unit column stride).
    #[inline(always)]
    pub fn row(&self, i: usize) -> &[T] {
        debug_assert_eq!(self.cs, 1);
        &self.data[i * self.rs..i * self.rs + self.cols]
    }
}

impl<'a, T> MatMut<'a, T> {
    /// Row-major `rows x cols` at the start of `data`.
    pub fn new(data: &'a mut [T], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols)
    }
    /// Row-major with row stride `rs >= cols`.
    pub fn strided(data: &'a mut [T], rows: usize, cols: usize, rs: usize) -> Self {
        assert!(rs >= cols, "row stride {rs} < cols {cols}");
        let e = extent(rows, cols, rs, 1);
        assert!(
            e <= data.len(),
            "matrix {rows}x{cols} (rs {rs}) needs {e} > {} elements",
            data.len()
        );
        MatMut {
            data,
            rows,
            cols,
            rs,
            cs: 1,
        }
    }
    /// Row `i`.
    #[inline(always)]
    pub fn row_mut(&mut self, i: usize) -> &mut [T] {
        debug_assert_eq!(self.cs, 1);
        &mut self.data[i * self.rs..i * self.rs + self.cols]
    }
    /// Rows.
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Columns.
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// Reborrows mutably (for passing the view on without giving it up).
    pub fn reborrow(&mut self) -> MatMut<'_, T> {
        MatMut {
            data: self.data,
            rows: self.rows,
            cols: self.cols,
            rs: self.rs,
            cs: self.cs,
        }
    }
    /// Reborrows as read-only.
    pub fn as_ref(&self) -> MatRef<'_, T> {
        MatRef {
            data: self.data,
            rows: self.rows,
            cols: self.cols,
            rs: self.rs,
            cs: self.cs,
        }
    }
}

thread_local! {
    static MACS: Cell<u64> = const { Cell::new(0) };
}

/// Multiply-adds done by [`gemm`] on this thread since it started (or since the last
/// [`reset_macs`]).
pub fn macs_performed() -> u64 {
    MACS.with(|c| c.get())
}

/// Resets this thread's multiply-add counter to 0.
pub fn reset_macs() {
    MACS.with(|c| c.set(0));
}

/// `C ← A·B + β·C` (β = 0: C is only written, never read).
///
/// Panics if the shapes do not match. Views are bounds-checked when built, so this is safe.
pub fn gemm<T: Gemm>(beta: T, a: MatRef<'_, T>, b: MatRef<'_, T>, c: MatMut<'_, T>) {
    assert_eq!(
        a.cols, b.rows,
        "gemm: inner dimensions {}x{} * {}x{}",
        a.rows, a.cols, b.rows, b.cols
    );
    assert_eq!((c.rows, c.cols), (a.rows, b.cols), "gemm: output shape");
    let (m, k, n) = (a.rows, a.cols, b.cols);
    if m == 0 || n == 0 {
        return;
    }
    MACS.with(|x| x.set(x.get() + (m * k * n) as u64));
    // SAFETY: the views were bounds-checked against their slices at construction, `c` is a
    // unique borrow (so it aliases neither `a` nor `b`), and a row-major `MatMut` (rs >= cols,
    // cs = 1) addresses every element at most once.
    unsafe {
        T::gemm_raw(
            m,
            k,
            n,
            T::ONE,
            a.data.as_ptr(),
            a.rs as isize,
            a.cs as isize,
            b.data.as_ptr(),
            b.rs as isize,
            b.cs as isize,
            beta,
            c.data.as_mut_ptr(),
            c.rs as isize,
            c.cs as isize,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Vec<f64> {
        let mut out = vec![0.0; a.rows() * b.cols()];
        for i in 0..a.rows() {
            for j in 0..b.cols() {
                out[i * b.cols() + j] = (0..a.cols()).map(|p| a.at(i, p) * b.at(p, j)).sum();
            }
        }
        out
    }

    #[test]
    fn gemm_matches_naive_with_transposes_strides_and_beta() {
        let a: Vec<f64> = (0..5 * 7).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..7 * 3).map(|i| (i as f64 * 0.11).cos()).collect();
        // plain
        let mut c = vec![0.0; 5 * 3];
        reset_macs();
        gemm(
            0.0,
            MatRef::new(&a, 5, 7),
            MatRef::new(&b, 7, 3),
            MatMut::new(&mut c, 5, 3),
        );
        assert_eq!(macs_performed(), 5 * 7 * 3);
        let want = naive(MatRef::new(&a, 5, 7), MatRef::new(&b, 7, 3));
        for (x, y) in c.iter().zip(&want) {
            assert!((x - y).abs() < 1e-12);
        }
        // transposed A (7x5 stored) and accumulate with beta = 1
        let at: Vec<f64> = (0..7 * 5).map(|i| a[(i % 5) * 7 + i / 5]).collect();
        gemm(
            1.0,
            MatRef::new(&at, 7, 5).t(),
            MatRef::new(&b, 7, 3),
            MatMut::new(&mut c, 5, 3),
        );
        for (x, y) in c.iter().zip(&want) {
            assert!((x - 2.0 * y).abs() < 1e-12);
        }
        // strided output: write into the left 3 columns of a 5x4 matrix, column 3 untouched
        let mut wide = vec![9.0; 5 * 4];
        gemm(
            0.0,
            MatRef::new(&a, 5, 7),
            MatRef::new(&b, 7, 3),
            MatMut::strided(&mut wide, 5, 3, 4),
        );
        for i in 0..5 {
            for j in 0..3 {
                assert!((wide[i * 4 + j] - want[i * 3 + j]).abs() < 1e-12);
            }
            assert_eq!(wide[i * 4 + 3], 9.0);
        }
    }

    #[test]
    #[should_panic(expected = "needs")]
    fn views_are_bounds_checked() {
        let v = vec![0.0f32; 10];
        let _ = MatRef::new(&v, 3, 4);
    }
}
