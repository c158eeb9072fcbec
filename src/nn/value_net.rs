//! A value network: an MLP from one input row to one number, hidden layers Dense (+LN) + ReLU
//! and a linear output. SAC's critics are `Q(s, a)` over `[obs | action]` (as
//! Stable-Baselines3's `ContinuousCritic` concatenates them at the input); PPO's is `V(s)` over
//! the observation. Unlike DDPG's [`super::Critic`] (the action joins at layer 2), the action
//! is just the input's last columns here, so the gradient to it is a slice of the input's.
//!
//! Hand-written for the reason the actor and critic are: a few small products whose forward
//! and backward must run in preallocated buffers and be checked by finite differences.

use rand::Rng;

use super::dense::{HiddenBufs, hidden_backward, hidden_forward, linear_backward, linear_forward};
use super::gemm::{MatMut, MatRef, gemm};
use super::init;
use super::layer_norm;
use super::params::{Layer, ParamInfo, ParamTableBuilder};
use super::real::Real;

/// A value network in precision `T` (use the [`ValueNet`] alias, `f32`, for training).
#[derive(Clone, Debug)]
pub struct ValueNetOf<T: Real> {
    in_dim: usize,
    widths: Vec<usize>,
    eps: T,
    infos: Vec<ParamInfo>,
    n_params: usize,
    hidden: Vec<Layer>,
    out: Layer,
}

/// The training value network, in f32.
pub type ValueNet = ValueNetOf<f32>;
/// Buffers of a [`ValueNet`].
pub type ValueWorkspace = ValueWorkspaceOf<f32>;

/// What a forward pass saves for its backward pass (grown for larger batches).
#[derive(Clone, Debug)]
pub struct ValueWorkspaceOf<T> {
    cap: usize,
    n: usize,
    n_params: usize,
    /// The last forward pass's input, `batch x in_dim` (copied: the caller may assemble it in
    /// a scratch buffer it reuses).
    x: Vec<T>,
    layers: Vec<HiddenBufs<T>>,
    v: Vec<T>,
    /// dL/d(input), `batch x in_dim`.
    dx: Vec<T>,
    /// Where the bias and LN gradients go when only the input's is wanted.
    scratch: Vec<T>,
}

impl<T: Real> ValueNetOf<T> {
    /// An MLP `in_dim -> widths... -> 1` named under `scope` (`qf0`, `vf`), with layer norm in
    /// the hidden layers if asked.
    pub fn new(scope: &str, in_dim: usize, widths: &[usize], layer_norm: bool, ln_eps: T) -> Self {
        assert!(
            in_dim > 0 && !widths.is_empty() && !widths.contains(&0),
            "value network dimensions must be positive"
        );
        let mut b = ParamTableBuilder::default();
        let mut fan_in = in_dim;
        let hidden = widths
            .iter()
            .enumerate()
            .map(|(i, &w)| {
                let l = b.layer(&format!("{scope}/dense_{i}"), fan_in, w, layer_norm, false);
                fan_in = w;
                l
            })
            .collect();
        let out = b.layer(&format!("{scope}/output"), fan_in, 1, false, true);
        ValueNetOf {
            in_dim,
            widths: widths.to_vec(),
            eps: ln_eps,
            n_params: b.len,
            infos: b.infos,
            hidden,
            out,
        }
    }

    /// Input width.
    pub fn in_dim(&self) -> usize {
        self.in_dim
    }
    /// Length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.n_params
    }
    /// The variables, in creation order.
    pub fn params_info(&self) -> &[ParamInfo] {
        &self.infos
    }
    /// Fresh parameters as PyTorch's `nn.Linear` draws them (the reference's initialiser).
    pub fn init_params(&self, rng: &mut impl Rng) -> Vec<T> {
        init::torch_init_params(&self.infos, rng)
    }

    /// Buffers for batches of up to `batch` rows.
    pub fn workspace(&self, batch: usize) -> ValueWorkspaceOf<T> {
        let cap = batch.max(1);
        ValueWorkspaceOf {
            cap,
            n: 0,
            n_params: self.n_params,
            x: vec![T::ZERO; cap * self.in_dim],
            layers: self
                .widths
                .iter()
                .map(|&w| HiddenBufs::new(cap, w))
                .collect(),
            v: vec![T::ZERO; cap],
            dx: vec![T::ZERO; cap * self.in_dim],
            scratch: Vec::new(),
        }
    }

    fn check(&self, params: &[T], ws: &ValueWorkspaceOf<T>) {
        assert_eq!(params.len(), self.n_params, "value net params length");
        assert_eq!(
            ws.n_params, self.n_params,
            "workspace belongs to another network"
        );
    }

    /// The values of `batch` input rows (`x`: `batch x in_dim`), borrowed from `ws`.
    pub fn forward<'w>(
        &self,
        params: &[T],
        x: &[T],
        batch: usize,
        ws: &'w mut ValueWorkspaceOf<T>,
    ) -> &'w [T] {
        self.check(params, ws);
        let (n, d) = (batch, self.in_dim);
        assert_eq!(x.len(), n * d, "input must be batch x in_dim");
        if ws.cap < n {
            *ws = self.workspace(n);
        }
        ws.n = n;
        ws.x[..n * d].copy_from_slice(x);
        let mut fan_in = d;
        for (i, l) in self.hidden.iter().enumerate() {
            let (before, rest) = ws.layers.split_at_mut(i);
            let input = match before.last() {
                Some(prev) => MatRef::new(&prev.h[..n * fan_in], n, fan_in),
                None => MatRef::new(&ws.x[..n * d], n, d),
            };
            let b = &mut rest[0];
            let w = l.fan_out;
            hidden_forward(
                l,
                params,
                input,
                self.eps,
                &mut b.pre,
                &mut b.rstd,
                MatMut::new(&mut b.h[..n * w], n, w),
            );
            fan_in = w;
        }
        let last = ws.layers.last().expect("at least one hidden layer");
        linear_forward(
            &self.out,
            params,
            MatRef::new(&last.h[..n * fan_in], n, fan_in),
            MatMut::new(&mut ws.v[..n], n, 1),
        );
        &ws.v[..n]
    }

    /// After [`Self::forward`], given `d_v = dL/dv` (`batch`): **overwrites** `grads` with
    /// dL/dθ, and with `input_from` `Some(c)` returns dL/d(input) for the input's columns `c..`
    /// (`batch x (in_dim - c)`). With `grads` `None`, only the input's gradient is computed
    /// (SAC's actor loss: the critics' own gradient is not applied there), skipping the
    /// kernels' products, a tenth of a SAC update; SAC asks only for the action columns, as
    /// the observation's are never used (on Humanoid, 17 of 393).
    pub fn backward<'w>(
        &self,
        params: &[T],
        ws: &'w mut ValueWorkspaceOf<T>,
        d_v: &[T],
        grads: Option<&mut [T]>,
        input_from: Option<usize>,
    ) -> Option<&'w [T]> {
        self.check(params, ws);
        let (n, d) = (ws.n, self.in_dim);
        if let Some(c) = input_from {
            assert!(c < d, "input columns from {c} of {d}");
        }
        assert_eq!(d_v.len(), n, "d_v must have batch entries");
        let kernels = grads.is_some();
        let mut scratch = std::mem::take(&mut ws.scratch);
        let g: &mut [T] = match grads {
            Some(g) => {
                assert_eq!(g.len(), self.n_params, "value net grads length");
                g
            }
            None => {
                scratch.resize(self.n_params, T::ZERO);
                &mut scratch
            }
        };
        let k = self.hidden.len();
        {
            let last = &mut ws.layers[k - 1];
            let w = self.out.fan_in;
            let (h, dh) = (&last.h[..n * w], &mut last.d[..n * w]);
            linear_backward(
                &self.out,
                params,
                g,
                MatRef::new(h, n, w),
                MatRef::new(d_v, n, 1),
                Some((MatMut::new(dh, n, w), T::ZERO)),
            );
        }
        for i in (0..k).rev() {
            let l = &self.hidden[i];
            let (before, rest) = ws.layers.split_at_mut(i);
            let b = &mut rest[0];
            let w = l.fan_out;
            // Where dL/d(input) of this layer goes, and from which input column: the layer
            // below's whole gradient, or (first layer) the columns the caller asked for.
            let (input, dx) = match before.last_mut() {
                Some(prev) => (
                    MatRef::new(&prev.h[..n * l.fan_in], n, l.fan_in),
                    Some((MatMut::new(&mut prev.d[..n * l.fan_in], n, l.fan_in), 0)),
                ),
                None => (
                    MatRef::new(&ws.x[..n * d], n, d),
                    input_from.map(|c| (MatMut::new(&mut ws.dx[..n * (d - c)], n, d - c), c)),
                ),
            };
            let h = MatRef::new(&b.h[..n * w], n, w);
            if kernels {
                hidden_backward(l, params, g, input, &b.pre, &b.rstd, h, &mut b.d, None);
            } else {
                // `hidden_backward` without the kernel gradient `Xᵀ·dZ`.
                let (v, gv) = (l.view(params), l.view_mut(g));
                let gamma = v.ln.map(|(gamma, _)| gamma);
                layer_norm::backward(&mut b.d, w, &b.pre, &b.rstd, h, gamma, gv.b, gv.ln);
            }
            if let Some((dx, c)) = dx {
                // dX[:, c..] = dZ · W[c.., :]ᵀ, as `hidden_backward` would take it (c = 0):
                // each entry the same sum in the same order as in the full product, so the
                // same bits, without the columns nobody reads.
                let dz = MatRef::new(&b.d[..n * w], n, w);
                let rows = MatRef::new(&l.view(params).w[c * w..], l.fan_in - c, w);
                gemm(T::ZERO, dz, rows.t(), dx);
            }
        }
        ws.scratch = scratch;
        input_from.map(|c| &ws.dx[..n * (d - c)])
    }
}
