//! Flat parameter vectors and their table of named variables.
//!
//! Every network keeps all of its trainable variables in one flat vector, in the order the
//! original TF code created them (which is the order of its logged variable list). A
//! [`ParamInfo`] row names each variable, gives its shape and offset, and says what kind of
//! variable it is. Adam, soft target updates, parameter noise, the critic's L2 term and
//! checkpoints all work on the flat vector plus this table; a shared variable appears once.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::simd::simd_dispatch;
#[cfg(target_arch = "x86_64")]
use super::subnormal::exact::F32x16;
use super::subnormal::{LANES, any_below};

/// What a variable is, which decides its initialiser and who may touch it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParamKind {
    /// Dense kernel `[fan_in, fan_out]`, row-major. Perturbed by parameter noise; critic L2.
    Kernel,
    /// Dense bias `[fan_out]`. Perturbed by parameter noise.
    Bias,
    /// Layer-norm gain γ (TF `gamma`), init 1. Never perturbed.
    LnGain,
    /// Layer-norm offset β (TF `beta`), init 0. Never perturbed.
    LnOffset,
}

impl ParamKind {
    /// Whether adaptive parameter noise perturbs this kind (§8: kernels and biases, not LN).
    pub fn perturbable(self) -> bool {
        matches!(self, ParamKind::Kernel | ParamKind::Bias)
    }
}

/// One named variable inside a flat parameter vector.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParamInfo {
    /// Scope-style name, e.g. `commander/dense_0/kernel`, `leg/branch_1/ln/gamma`.
    pub name: String,
    /// TF shape: `[fan_in, fan_out]` for kernels, `[width]` otherwise.
    pub shape: Vec<usize>,
    /// First element in the flat vector.
    pub offset: usize,
    /// Number of elements (product of `shape`).
    pub len: usize,
    /// What the variable is.
    pub kind: ParamKind,
    /// Part of a final layer (actor output, a controller's output, critic output): kernel
    /// initialised U(±3e-3); lets the caller include or exclude the critic's output kernel
    /// from L2.
    pub output_layer: bool,
}

impl ParamInfo {
    /// The element range in the flat vector.
    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.len
    }
}

/// A Dense layer (optionally followed by layer norm) as a contiguous block of the flat
/// vector: kernel `[fan_in, fan_out]`, bias, then (with LN) β and γ, in TF creation order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Layer {
    pub off: usize,
    pub fan_in: usize,
    pub fan_out: usize,
    pub ln: bool,
}

/// Read-only views of one layer's variables.
pub(crate) struct LayerView<'a, T> {
    pub w: &'a [T],
    pub b: &'a [T],
    /// (γ, β) when the layer has layer norm.
    pub ln: Option<(&'a [T], &'a [T])>,
}

/// Mutable views of one layer's variables (or of their gradients).
pub(crate) struct LayerViewMut<'a, T> {
    pub w: &'a mut [T],
    pub b: &'a mut [T],
    /// (γ, β) when the layer has layer norm.
    pub ln: Option<(&'a mut [T], &'a mut [T])>,
}

impl Layer {
    pub fn len(&self) -> usize {
        self.fan_in * self.fan_out + self.fan_out * if self.ln { 3 } else { 1 }
    }

    pub fn view<'a, T>(&self, p: &'a [T]) -> LayerView<'a, T> {
        let p = &p[self.off..self.off + self.len()];
        let (w, rest) = p.split_at(self.fan_in * self.fan_out);
        let (b, rest) = rest.split_at(self.fan_out);
        let ln = self.ln.then(|| {
            let (beta, gamma) = rest.split_at(self.fan_out);
            (gamma, beta)
        });
        LayerView { w, b, ln }
    }

    pub fn view_mut<'a, T>(&self, p: &'a mut [T]) -> LayerViewMut<'a, T> {
        let len = self.len();
        let p = &mut p[self.off..self.off + len];
        let (w, rest) = p.split_at_mut(self.fan_in * self.fan_out);
        let (b, rest) = rest.split_at_mut(self.fan_out);
        let ln = if self.ln {
            let (beta, gamma) = rest.split_at_mut(self.fan_out);
            Some((gamma, beta))
        } else {
            None
        };
        LayerViewMut { w, b, ln }
    }
}

/// Builds a parameter table layer by layer.
#[derive(Debug, Default)]
pub(crate) struct ParamTableBuilder {
    pub infos: Vec<ParamInfo>,
    pub len: usize,
}

impl ParamTableBuilder {
    fn push(&mut self, name: String, shape: Vec<usize>, kind: ParamKind, output_layer: bool) {
        let len = shape.iter().product();
        self.infos.push(ParamInfo {
            name,
            shape,
            offset: self.len,
            len,
            kind,
            output_layer,
        });
        self.len += len;
    }

    /// Appends `scope/kernel`, `scope/bias` and (with LN) `scope/ln/beta`, `scope/ln/gamma`.
    pub fn layer(
        &mut self,
        scope: &str,
        fan_in: usize,
        fan_out: usize,
        ln: bool,
        output: bool,
    ) -> Layer {
        let off = self.len;
        self.push(
            format!("{scope}/kernel"),
            vec![fan_in, fan_out],
            ParamKind::Kernel,
            output,
        );
        self.push(
            format!("{scope}/bias"),
            vec![fan_out],
            ParamKind::Bias,
            output,
        );
        if ln {
            self.push(
                format!("{scope}/ln/beta"),
                vec![fan_out],
                ParamKind::LnOffset,
                output,
            );
            self.push(
                format!("{scope}/ln/gamma"),
                vec![fan_out],
                ParamKind::LnGain,
                output,
            );
        }
        let layer = Layer {
            off,
            fan_in,
            fan_out,
            ln,
        };
        debug_assert_eq!(off + layer.len(), self.len);
        layer
    }
}

/// `target ← (1 − τ)·target + τ·online`, element-wise in f32 (TF's soft update, §7), over the
/// whole vector (LN γ/β included).
pub fn soft_update(target: &mut [f32], online: &[f32], tau: f32) {
    assert_eq!(target.len(), online.len(), "soft_update: length mismatch");
    soft_update_simd(target, online, tau);
}

/// The soft update of one chunk of at most [`LANES`] targets; a full chunk with a value near
/// the subnormal range (the critic's L2-decayed weights and their targets) takes the exact
/// path of [`super::subnormal`], same bits.
#[inline(always)]
fn soft_update_chunk(t: &mut [f32], p: &[f32], tau: f32) {
    #[cfg(target_arch = "x86_64")]
    if t.len() == LANES && (any_below::<100>(t) | any_below::<100>(p)) && super::simd::has_avx512()
    {
        #[target_feature(enable = "avx512f")]
        fn exact(t: &mut [f32], p: &[f32], tau: f32) {
            let c = F32x16::splat;
            let t1 = c(1.0 - tau)
                .mul(F32x16::load(t))
                .add(c(tau).mul(F32x16::load(p)));
            t1.store(t);
        }
        // SAFETY: the CPU has AVX-512 (checked just above).
        unsafe { exact(t, p, tau) };
        return;
    }
    let keep = 1.0 - tau;
    for (t, &p) in t.iter_mut().zip(p) {
        *t = keep * *t + tau * p;
    }
}

#[inline(always)]
fn soft_update_impl(target: &mut [f32], online: &[f32], tau: f32) {
    let n = target.len() / LANES * LANES;
    let ((t, tt), (p, pt)) = (target.split_at_mut(n), online.split_at(n));
    for (t, p) in t.chunks_exact_mut(LANES).zip(p.chunks_exact(LANES)) {
        soft_update_chunk(t, p, tau);
    }
    soft_update_chunk(tt, pt, tau);
}

simd_dispatch!(
    /// [`soft_update_impl`] in the widest vectors the CPU has.
    fn soft_update_simd(target: &mut [f32], online: &[f32], tau: f32) => soft_update_impl
);

/// Parameter noise (§8): `dst ← src + N(0, σ²)` for every Kernel and Bias element, `dst ←
/// src` for LN γ/β. Each variable appears once in the table, so a shared controller is
/// perturbed once and every limb sees the same perturbed weights. Noise is drawn in table
/// order.
pub fn perturb(infos: &[ParamInfo], src: &[f32], dst: &mut [f32], sigma: f64, rng: &mut impl Rng) {
    assert_eq!(src.len(), dst.len(), "perturb: length mismatch");
    let normal = Normal::new(0.0f64, sigma.max(0.0)).expect("finite sigma");
    for info in infos {
        let r = info.range();
        if info.kind.perturbable() {
            for (d, &s) in dst[r.clone()].iter_mut().zip(&src[r]) {
                *d = s + normal.sample(rng) as f32;
            }
        } else {
            dst[r.clone()].copy_from_slice(&src[r]);
        }
    }
}

/// The critic's L2 term (§5.1): `coeff · Σ ½‖W‖²` over Kernel variables, the output-layer
/// kernel only if `include_output` (the original includes it). Accumulated in f64: each
/// variable's sum in element order, then the sums in table order.
pub fn l2_loss(infos: &[ParamInfo], params: &[f32], coeff: f64, include_output: bool) -> f64 {
    let mut vars = l2_vars(infos, include_output).map(|info| &params[info.range()]);
    let mut s = 0.0f64;
    while let Some(first) = vars.next() {
        let (a, b) = sums_of_squares(first, vars.next().unwrap_or(&[]));
        s += a;
        s += b;
    }
    coeff * 0.5 * s
}

/// `(Σ a², Σ b²)` in f64, each strictly in element order.
///
/// A sum in order is one chain of dependent adds, four cycles each: the critic's first
/// kernel alone (7,104 weights for Ant-v2) is ~28k cycles of waiting. Summing two slices side
/// by side overlaps their chains without changing either, so the bits stay those of one
/// slice after the other.
fn sums_of_squares(a: &[f32], b: &[f32]) -> (f64, f64) {
    let sq = |w: f32| f64::from(w) * f64::from(w);
    let n = a.len().min(b.len());
    let (mut sa, mut sb) = (0.0f64, 0.0f64);
    for (&x, &y) in a[..n].iter().zip(&b[..n]) {
        sa += sq(x);
        sb += sq(y);
    }
    for &x in &a[n..] {
        sa += sq(x);
    }
    for &y in &b[n..] {
        sb += sq(y);
    }
    (sa, sb)
}

/// Adds the gradient of [`l2_loss`], `coeff · W`, to `grads`.
pub fn add_l2_grad(
    infos: &[ParamInfo],
    params: &[f32],
    grads: &mut [f32],
    coeff: f32,
    include_output: bool,
) {
    for info in l2_vars(infos, include_output) {
        let r = info.range();
        add_scaled(&mut grads[r.clone()], &params[r], coeff);
    }
}

/// `y += c·x` on one chunk of at most [`LANES`] values; a full chunk with an `x` near the
/// subnormal range (weights that only the L2 term moves decay there) takes the exact path
/// of [`super::subnormal`], same bits.
#[inline(always)]
fn add_scaled_chunk(y: &mut [f32], x: &[f32], c: f32) {
    #[cfg(target_arch = "x86_64")]
    if y.len() == LANES && any_below::<100>(x) && super::simd::has_avx512() {
        #[target_feature(enable = "avx512f")]
        fn exact(y: &mut [f32], x: &[f32], c: f32) {
            let y1 = F32x16::load(y).add(F32x16::splat(c).mul(F32x16::load(x)));
            y1.store(y);
        }
        // SAFETY: the CPU has AVX-512 (checked just above).
        unsafe { exact(y, x, c) };
        return;
    }
    for (y, &x) in y.iter_mut().zip(x) {
        *y += c * x;
    }
}

#[inline(always)]
fn add_scaled_impl(y: &mut [f32], x: &[f32], c: f32) {
    let n = y.len() / LANES * LANES;
    let ((y, yt), (x, xt)) = (y.split_at_mut(n), x.split_at(n));
    for (y, x) in y.chunks_exact_mut(LANES).zip(x.chunks_exact(LANES)) {
        add_scaled_chunk(y, x, c);
    }
    add_scaled_chunk(yt, xt, c);
}

simd_dispatch!(
    /// `y += c·x`, in the widest vectors the CPU has.
    fn add_scaled(y: &mut [f32], x: &[f32], c: f32) => add_scaled_impl
);

fn l2_vars(infos: &[ParamInfo], include_output: bool) -> impl Iterator<Item = &ParamInfo> {
    infos
        .iter()
        .filter(move |i| i.kind == ParamKind::Kernel && (include_output || !i.output_layer))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sums_of_squares_side_by_side_are_the_sums_one_after_another() {
        let slices: Vec<Vec<f32>> = [7, 1, 0, 12, 5]
            .iter()
            .map(|&n| (0..n).map(|i| 1.0 / (i as f32 + 0.3) - 0.7).collect())
            .collect();
        let views: Vec<&[f32]> = slices.iter().map(Vec::as_slice).collect();
        let one_by_one = |v: &[f32]| {
            let mut s = 0.0f64;
            for &w in v {
                s += f64::from(w) * f64::from(w);
            }
            s.to_bits()
        };
        for a in &views {
            for b in &views {
                let (sa, sb) = sums_of_squares(a, b);
                assert_eq!((sa.to_bits(), sb.to_bits()), (one_by_one(a), one_by_one(b)));
            }
        }
    }

    fn table() -> Vec<ParamInfo> {
        let mut b = ParamTableBuilder::default();
        b.layer("net/dense_0", 5, 4, true, false);
        b.layer("net/output", 4, 2, false, true);
        b.infos
    }

    #[test]
    fn layer_blocks_are_contiguous_in_tf_order() {
        let mut b = ParamTableBuilder::default();
        let l0 = b.layer("net/dense_0", 5, 4, true, false);
        let l1 = b.layer("net/output", 4, 2, false, true);
        let names: Vec<_> = b.infos.iter().map(|i| i.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "net/dense_0/kernel",
                "net/dense_0/bias",
                "net/dense_0/ln/beta",
                "net/dense_0/ln/gamma",
                "net/output/kernel",
                "net/output/bias"
            ]
        );
        assert_eq!((l0.off, l0.len(), l1.off, l1.len()), (0, 32, 32, 10));
        let p: Vec<f32> = (0..42).map(|i| i as f32).collect();
        let v = l0.view(&p);
        let (gamma, beta) = v.ln.unwrap();
        assert_eq!((v.w[0], v.b[0], beta[0], gamma[0]), (0.0, 20.0, 24.0, 28.0));
    }

    #[test]
    fn perturb_touches_kernels_and_biases_only() {
        let infos = table();
        let src: Vec<f32> = (0..42).map(|i| i as f32).collect();
        let mut dst = vec![0.0; 42];
        perturb(
            &infos,
            &src,
            &mut dst,
            0.1,
            &mut ChaCha8Rng::seed_from_u64(2),
        );
        for info in &infos {
            for i in info.range() {
                if info.kind.perturbable() {
                    assert_ne!(dst[i], src[i], "{}", info.name);
                    assert!((dst[i] - src[i]).abs() < 1.0);
                } else {
                    assert_eq!(dst[i], src[i], "{}", info.name);
                }
            }
        }
    }

    #[test]
    fn add_scaled_gives_the_bits_of_the_plain_loop_across_the_f32_range() {
        use crate::nn::subnormal::tests::{any_f32, mixed_f32s};
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 16 * 300 + 5;
        for c in [1e-2f32, 0.37, -3.0] {
            let x = mixed_f32s(&mut rng, n);
            let y0: Vec<f32> = (0..n).map(|_| any_f32(&mut rng)).collect();
            let mut y = y0.clone();
            add_scaled(&mut y, &x, c);
            for i in 0..n {
                let want = y0[i] + c * x[i];
                assert!(
                    want.to_bits() == y[i].to_bits() || (want.is_nan() && y[i].is_nan()),
                    "{} + {c} * {:e}",
                    y0[i],
                    x[i]
                );
            }
        }
    }

    #[test]
    fn l2_and_soft_update() {
        let infos = table();
        let p = vec![2.0f32; 42];
        // kernels: 20 + 8 elements of 2.0 -> sum sq 112 (with output), 80 without
        assert!((l2_loss(&infos, &p, 0.01, true) - 0.01 * 0.5 * 112.0).abs() < 1e-12);
        assert!((l2_loss(&infos, &p, 0.01, false) - 0.01 * 0.5 * 80.0).abs() < 1e-12);
        let mut g = vec![0.0f32; 42];
        add_l2_grad(&infos, &p, &mut g, 0.01, false);
        assert!(g[0..20].iter().all(|&x| (x - 0.02).abs() < 1e-9));
        assert!(g[20..].iter().all(|&x| x == 0.0));
        let mut t = vec![1.0f32; 3];
        soft_update(&mut t, &[2.0, 3.0, 1.0], 0.01);
        assert!((t[0] - 1.01).abs() < 1e-6 && (t[1] - 1.02).abs() < 1e-6 && t[2] == 1.0);
    }

    /// The chunked soft update (either path) against the one-value rule, on values across the
    /// whole f32 range, subnormals included.
    #[test]
    fn soft_update_chunks_give_the_bits_of_the_one_value_rule() {
        use crate::nn::subnormal::tests::{bits, mixed_f32s};
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 16 * 300 + 5;
        for tau in [0.001f32, 0.01, 0.3] {
            let t = mixed_f32s(&mut rng, n);
            let p = mixed_f32s(&mut rng, n);
            let mut fast = t.clone();
            soft_update(&mut fast, &p, tau);
            let keep = 1.0 - tau;
            let slow: Vec<f32> = t
                .iter()
                .zip(&p)
                .map(|(&t, &p)| keep * t + tau * p)
                .collect();
            assert_eq!(bits(&fast), bits(&slow), "tau {tau}");
        }
    }
}
