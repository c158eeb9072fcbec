//! The activation stage of a hidden layer, row by row: bias add, layer norm, ReLU, and its
//! backward pass.
//!
//! Layer norm is `tf.contrib.layers.layer_norm(center=True, scale=True)` (§4.1): per sample,
//! over the feature axis, population variance, ε inside the square root:
//! `x̂ = (z − mean(z)) / sqrt(var(z) + ε)`, `y = γ·x̂ + β`. Then `h = max(y, 0)`.
//!
//! The per-row means are reductions in a fixed eight-lane order ([`super::reduce`]), run
//! over blocks of [`BLOCK`] rows so that the `f32` kernel can interleave rows; the bias add
//! shares the sweep of the first sum, and the backward pass's two sums share one sweep.

use super::gemm::{MatMut, MatRef};
use super::real::Real;
use super::simd::simd_dispatch;

/// Rows reduced together (the per-row statistics of a block live on the stack).
const BLOCK: usize = 32;

simd_dispatch!(
/// Bias add, optional layer norm and ReLU over `h.rows()` rows of width `n`.
///
/// `pre` (rows × n, contiguous) holds `x·W` on entry; on exit it holds x̂ (with LN) or
/// `z = x·W + b` (without), which the backward pass needs. `rstd[r]` receives
/// `1/sqrt(var + ε)` (LN only). `ln` is `(γ, β)`. `h` receives the ReLU output.
pub(crate) fn forward<T: Real>(
    pre: &mut [T],
    n: usize,
    bias: &[T],
    ln: Option<(&[T], &[T])>,
    eps: T,
    rstd: &mut [T],
    h: MatMut<'_, T>,
) => forward_impl);

simd_dispatch!(
/// Backward of [`forward`]. `d` (rows × n, contiguous) holds dL/dh on entry and dL/dz on exit
/// (z = x·W + b, so it is also dL/d(x·W)). `pre`, `rstd`, `h` are what [`forward`] left.
/// Overwrites `dbias` and, with LN, `dln = (dγ, dβ)` with sums over the rows.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward<T: Real>(
        d: &mut [T],
        n: usize,
        pre: &[T],
        rstd: &[T],
        h: MatRef<'_, T>,
        gamma: Option<&[T]>,
        dbias: &mut [T],
        dln: Option<(&mut [T], &mut [T])>,
    ) => backward_impl
);

#[inline(always)]
fn forward_impl<T: Real>(
    pre: &mut [T],
    n: usize,
    bias: &[T],
    ln: Option<(&[T], &[T])>,
    eps: T,
    rstd: &mut [T],
    mut h: MatMut<'_, T>,
) {
    let rows = h.rows();
    assert_eq!(h.cols(), n);
    assert!(pre.len() >= rows * n && bias.len() == n);
    let inv_n = T::ONE / T::from_f64(n as f64);
    let ln = ln.map(|(gamma, beta)| (&gamma[..n], &beta[..n]));
    let (mut mean, mut var) = ([T::ZERO; BLOCK], [T::ZERO; BLOCK]);
    for r0 in (0..rows).step_by(BLOCK) {
        let q = (rows - r0).min(BLOCK);
        let block = &mut pre[r0 * n..(r0 + q) * n];
        let Some((gamma, beta)) = ln else {
            // Iterator zips over slices of length exactly n let the loops vectorise.
            for (i, z) in block.chunks_exact_mut(n).enumerate() {
                for ((o, z), &b) in h.row_mut(r0 + i).iter_mut().zip(z).zip(bias) {
                    *z += b;
                    *o = z.relu();
                }
            }
            continue;
        };
        T::bias_sum_rows(block, n, bias, &mut mean[..q]);
        for m in &mut mean[..q] {
            *m *= inv_n;
        }
        T::sq_dev_rows(block, n, &mean[..q], &mut var[..q]);
        for (i, z) in block.chunks_exact_mut(n).enumerate() {
            let (m, rs) = (mean[i], T::ONE / (var[i] * inv_n + eps).sqrt());
            rstd[r0 + i] = rs;
            let out = h.row_mut(r0 + i);
            for (((z, o), &g), &b) in z.iter_mut().zip(out.iter_mut()).zip(gamma).zip(beta) {
                let xh = (*z - m) * rs;
                *z = xh;
                *o = (g * xh + b).relu();
            }
        }
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn backward_impl<T: Real>(
    d: &mut [T],
    n: usize,
    pre: &[T],
    rstd: &[T],
    h: MatRef<'_, T>,
    gamma: Option<&[T]>,
    dbias: &mut [T],
    dln: Option<(&mut [T], &mut [T])>,
) {
    let rows = h.rows();
    assert_eq!(h.cols(), n);
    assert!(d.len() >= rows * n && pre.len() >= rows * n && dbias.len() == n);
    dbias.fill(T::ZERO);
    let inv_n = T::ONE / T::from_f64(n as f64);
    let dbias = &mut dbias[..n];
    match (gamma, dln) {
        (Some(gamma), Some((dgamma, dbeta))) => {
            let (gamma, dgamma, dbeta) = (&gamma[..n], &mut dgamma[..n], &mut dbeta[..n]);
            dgamma.fill(T::ZERO);
            dbeta.fill(T::ZERO);
            let (mut m1, mut m2) = ([T::ZERO; BLOCK], [T::ZERO; BLOCK]);
            for r0 in (0..rows).step_by(BLOCK) {
                let q = (rows - r0).min(BLOCK);
                let db_block = &mut d[r0 * n..(r0 + q) * n];
                let xh_block = &pre[r0 * n..(r0 + q) * n];
                for (i, (dr, xh)) in db_block
                    .chunks_exact_mut(n)
                    .zip(xh_block.chunks_exact(n))
                    .enumerate()
                {
                    // dy = dh·1[y > 0]; dβ += dy; dγ += dy·x̂; dx̂ = dy·γ (stored in dr)
                    for (((((dr, &hv), &x), &g), dg), db) in dr
                        .iter_mut()
                        .zip(h.row(r0 + i))
                        .zip(xh)
                        .zip(gamma)
                        .zip(dgamma.iter_mut())
                        .zip(dbeta.iter_mut())
                    {
                        let dy = if hv > T::ZERO { *dr } else { T::ZERO };
                        *db += dy;
                        *dg += dy * x;
                        *dr = dy * g;
                    }
                }
                // dz = rstd·(dx̂ − mean(dx̂) − x̂·mean(dx̂·x̂))
                T::sum_dot_rows(db_block, xh_block, n, &mut m1[..q], &mut m2[..q]);
                for (i, (dr, xh)) in db_block
                    .chunks_exact_mut(n)
                    .zip(xh_block.chunks_exact(n))
                    .enumerate()
                {
                    let (a, b, rs) = (m1[i] * inv_n, m2[i] * inv_n, rstd[r0 + i]);
                    for ((dr, &x), db) in dr.iter_mut().zip(xh).zip(dbias.iter_mut()) {
                        let dz = rs * (*dr - a - x * b);
                        *dr = dz;
                        *db += dz;
                    }
                }
            }
        }
        (None, None) => {
            for r in 0..rows {
                let dr = &mut d[r * n..(r + 1) * n];
                let hr = h.row(r);
                for ((dr, &hv), db) in dr.iter_mut().zip(hr).zip(dbias.iter_mut()) {
                    let dz = if hv > T::ZERO { *dr } else { T::ZERO };
                    *dr = dz;
                    *db += dz;
                }
            }
        }
        _ => panic!("layer norm: gamma and its gradient must both be given or both absent"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dispatched_and_baseline_builds_agree_bit_for_bit() {
        let (rows, n) = (5, 37);
        let z: Vec<f32> = (0..rows * n)
            .map(|i| ((i * 7919) % 1013) as f32 / 97.0 - 5.0)
            .collect();
        let bias: Vec<f32> = (0..n).map(|i| i as f32 * 0.01).collect();
        let gamma: Vec<f32> = (0..n).map(|i| 1.0 + (i % 3) as f32 * 0.1).collect();
        let beta: Vec<f32> = (0..n).map(|i| (i % 5) as f32 * 0.05 - 0.1).collect();
        let run = |dispatch: bool| {
            let (mut pre, mut rstd, mut h) = (z.clone(), vec![0.0; rows], vec![0.0; rows * n]);
            let ln = Some((&gamma[..], &beta[..]));
            let hv = MatMut::new(&mut h, rows, n);
            if dispatch {
                forward(&mut pre, n, &bias, ln, 1e-12, &mut rstd, hv);
            } else {
                forward_impl(&mut pre, n, &bias, ln, 1e-12, &mut rstd, hv);
            }
            let mut d: Vec<f32> = z.iter().map(|x| x * 0.3).collect();
            let (mut db, mut dg, mut dbeta) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let hr = MatRef::new(&h, rows, n);
            if dispatch {
                backward(
                    &mut d,
                    n,
                    &pre,
                    &rstd,
                    hr,
                    Some(&gamma),
                    &mut db,
                    Some((&mut dg, &mut dbeta)),
                );
            } else {
                backward_impl(
                    &mut d,
                    n,
                    &pre,
                    &rstd,
                    hr,
                    Some(&gamma),
                    &mut db,
                    Some((&mut dg, &mut dbeta)),
                );
            }
            (pre, h, d, db, dg, dbeta)
        };
        assert_eq!(run(true), run(false));
    }

    #[test]
    fn layer_norm_uses_population_variance_and_eps_inside_sqrt() {
        // one row [1, 2, 3, 6]: mean 3, population var (4+1+0+9)/4 = 3.5
        let mut pre = vec![1.0f64, 2.0, 3.0, 6.0];
        let bias = [0.0; 4];
        let gamma = [1.0, 2.0, 1.0, 1.0];
        let beta = [0.0, 0.0, 0.5, 0.0];
        let mut rstd = [0.0];
        let mut h = vec![0.0; 4];
        let eps = 0.5;
        forward(
            &mut pre,
            4,
            &bias,
            Some((&gamma, &beta)),
            eps,
            &mut rstd,
            MatMut::new(&mut h, 1, 4),
        );
        let rs = 1.0 / (3.5f64 + 0.5).sqrt();
        assert!((rstd[0] - rs).abs() < 1e-15);
        let want = [0.0, 0.0, 0.5, 3.0 * rs]; // relu(-2rs), relu(2·(-rs)), 0·rs+0.5, 3rs
        for (a, b) in h.iter().zip(want) {
            assert!((a - b).abs() < 1e-15, "{h:?}");
        }
    }

    #[test]
    fn two_unit_layer_norm_is_binary_with_tiny_eps() {
        // §4.6: with ε = 1e-12 a 2-unit LN maps any distinct pair to (±1, ∓1), in f32 too.
        for (a, b) in [(0.3f32, -2.0f32), (1e-3, 2e-3), (-5.0, 40.0)] {
            let mut pre = vec![a, b];
            let mut rstd = [0.0];
            let mut h = vec![0.0f32; 2];
            forward(
                &mut pre,
                2,
                &[0.0; 2],
                Some((&[1.0; 2], &[0.0; 2])),
                1e-12,
                &mut rstd,
                MatMut::new(&mut h, 1, 2),
            );
            let s = if a > b { 1.0 } else { -1.0 };
            assert!(
                (pre[0] - s).abs() < 1e-4 && (pre[1] + s).abs() < 1e-4,
                "{pre:?}"
            );
        }
    }
}
