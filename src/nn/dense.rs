//! Dense layers on row-major batches: hidden (Dense → LN → ReLU) and linear (final) layers,
//! forward and backward, on top of [`gemm`].
//!
//! A batch is `rows × fan_in`, the kernel is TF's `[fan_in, fan_out]` row-major, so the
//! forward product is `X·W`, the kernel gradient `Xᵀ·dZ` and the input gradient `dZ·Wᵀ`
//! (transposes are stride swaps, not copies). A layer applied to a stack of several groups'
//! rows (a shared controller) therefore sums its kernel gradient over the groups inside the
//! one product.

use super::gemm::{MatMut, MatRef, gemm};
use super::layer_norm;
use super::params::Layer;
use super::real::Real;

/// The per-layer buffers of a hidden layer over `rows` rows (see [`hidden_forward`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct HiddenBufs<T> {
    /// `x·W` → x̂ (LN) or z (no LN); rows × out.
    pub pre: Vec<T>,
    /// 1/sqrt(var + ε) per row.
    pub rstd: Vec<T>,
    /// ReLU output; rows × out.
    pub h: Vec<T>,
    /// Gradient scratch: dL/dh → dL/dz; rows × out.
    pub d: Vec<T>,
}

impl<T: Real> HiddenBufs<T> {
    pub fn new(rows: usize, width: usize) -> Self {
        HiddenBufs {
            pre: vec![T::ZERO; rows * width],
            rstd: vec![T::ZERO; rows],
            h: vec![T::ZERO; rows * width],
            d: vec![T::ZERO; rows * width],
        }
    }
}

/// Forward of a hidden layer: `h = relu(LN(x·W + b))` (LN skipped if the layer has none).
/// `pre`, `rstd` are saved for the backward pass; `h` may be strided (a concat buffer).
pub(crate) fn hidden_forward<T: Real>(
    l: &Layer,
    p: &[T],
    x: MatRef<'_, T>,
    eps: T,
    pre: &mut [T],
    rstd: &mut [T],
    h: MatMut<'_, T>,
) {
    let rows = x.rows();
    let v = l.view(p);
    gemm(
        T::ZERO,
        x,
        MatRef::new(v.w, l.fan_in, l.fan_out),
        MatMut::new(&mut pre[..rows * l.fan_out], rows, l.fan_out),
    );
    layer_norm::forward(pre, l.fan_out, v.b, v.ln, eps, rstd, h);
}

/// Backward of [`hidden_forward`]. `d` holds dL/dh (rows × out) and is consumed (left as
/// dL/dz). Overwrites the layer's gradients in `g`. If `dx = Some((view, β))`, writes
/// `dL/dx` as `view ← dZ·Wᵀ + β·view` (β = 1 accumulates several consumers of one input).
#[allow(clippy::too_many_arguments)]
pub(crate) fn hidden_backward<T: Real>(
    l: &Layer,
    p: &[T],
    g: &mut [T],
    x: MatRef<'_, T>,
    pre: &[T],
    rstd: &[T],
    h: MatRef<'_, T>,
    d: &mut [T],
    dx: Option<(MatMut<'_, T>, T)>,
) {
    let rows = x.rows();
    let v = l.view(p);
    let gv = l.view_mut(g);
    let gamma = v.ln.map(|(gamma, _)| gamma);
    layer_norm::backward(d, l.fan_out, pre, rstd, h, gamma, gv.b, gv.ln);
    let dz = MatRef::new(&d[..rows * l.fan_out], rows, l.fan_out);
    gemm(T::ZERO, x.t(), dz, MatMut::new(gv.w, l.fan_in, l.fan_out));
    if let Some((dx, beta)) = dx {
        gemm(beta, dz, MatRef::new(v.w, l.fan_in, l.fan_out).t(), dx);
    }
}

/// Forward of a linear (final) layer: `out = x·W + b`.
pub(crate) fn linear_forward<T: Real>(
    l: &Layer,
    p: &[T],
    x: MatRef<'_, T>,
    mut out: MatMut<'_, T>,
) {
    debug_assert!(!l.ln);
    let v = l.view(p);
    gemm(
        T::ZERO,
        x,
        MatRef::new(v.w, l.fan_in, l.fan_out),
        out.reborrow(),
    );
    for r in 0..x.rows() {
        for (o, &b) in out.row_mut(r).iter_mut().zip(v.b) {
            *o += b;
        }
    }
}

/// Backward of [`linear_forward`] given `dout = dL/dout` (rows × out). Overwrites the
/// layer's gradients in `g`; `dx` as in [`hidden_backward`].
pub(crate) fn linear_backward<T: Real>(
    l: &Layer,
    p: &[T],
    g: &mut [T],
    x: MatRef<'_, T>,
    dout: MatRef<'_, T>,
    dx: Option<(MatMut<'_, T>, T)>,
) {
    let v = l.view(p);
    let gv = l.view_mut(g);
    gv.b.fill(T::ZERO);
    for r in 0..dout.rows() {
        for (db, &d) in gv.b.iter_mut().zip(dout.row(r)) {
            *db += d;
        }
    }
    gemm(T::ZERO, x.t(), dout, MatMut::new(gv.w, l.fan_in, l.fan_out));
    if let Some((dx, beta)) = dx {
        gemm(beta, dout, MatRef::new(v.w, l.fan_in, l.fan_out).t(), dx);
    }
}
