//! The critic (§4.2, the same for every architecture): obs → Dense(w)+LN+ReLU → concat the
//! action → Dense(w)+LN+ReLU → Dense(1) (final-layer init), linear output Q.
//!
//! The first layer writes its output straight into the left columns of the concatenation
//! buffer (a strided product), so the concat costs only the copy of the actions.

use rand::Rng;

use super::dense::{HiddenBufs, hidden_backward, hidden_forward, linear_backward, linear_forward};
use super::gemm::{MatMut, MatRef, gemm};
use super::init;
use super::layer_norm;
use super::params::{Layer, ParamInfo, ParamTableBuilder};
use super::real::Real;

/// A critic network in precision `T` (use the [`Critic`] alias, `f32`, for training).
#[derive(Clone, Debug)]
pub struct CriticOf<T: Real> {
    obs_dim: usize,
    act_dim: usize,
    width: usize,
    layer_norm: bool,
    eps: T,
    infos: Vec<ParamInfo>,
    n_params: usize,
    l1: Layer,
    l2: Layer,
    out: Layer,
}

/// The training critic, in f32.
pub type Critic = CriticOf<f32>;
/// Buffers of a [`Critic`].
pub type CriticWorkspace = CriticWorkspaceOf<f32>;

/// What a critic forward pass saves for its backward pass (grown for larger batches).
#[derive(Clone, Debug)]
pub struct CriticWorkspaceOf<T> {
    cap: usize,
    n: usize,
    n_params: usize,
    /// Address and length of the last forward pass's observations (see
    /// [`CriticOf::backward`]).
    obs_at: (usize, usize),
    pre1: Vec<T>,
    rstd1: Vec<T>,
    d1: Vec<T>,
    /// `[h1 | action]`, batch × (width + act_dim).
    cat: Vec<T>,
    b2: HiddenBufs<T>,
    q: Vec<T>,
    /// dbias, dγ, dβ of layer 2 when only the action gradient is wanted.
    scratch: Vec<T>,
}

impl<T> CriticWorkspaceOf<T> {
    /// The batch size the buffers currently hold.
    pub fn capacity(&self) -> usize {
        self.cap
    }
    /// The batch size of the last forward pass.
    pub fn batch(&self) -> usize {
        self.n
    }
}

impl<T: Real> CriticOf<T> {
    /// Builds the critic: `width` units in both hidden layers (64 in the original).
    pub fn new(obs_dim: usize, act_dim: usize, width: usize, layer_norm: bool, ln_eps: T) -> Self {
        assert!(
            obs_dim > 0 && act_dim > 0 && width > 0,
            "critic dimensions must be positive"
        );
        let mut b = ParamTableBuilder::default();
        let l1 = b.layer("critic/dense_0", obs_dim, width, layer_norm, false);
        let l2 = b.layer("critic/dense_1", width + act_dim, width, layer_norm, false);
        let out = b.layer("critic/output", width, 1, false, true);
        CriticOf {
            obs_dim,
            act_dim,
            width,
            layer_norm,
            eps: ln_eps,
            n_params: b.len,
            infos: b.infos,
            l1,
            l2,
            out,
        }
    }

    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Action dimension.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// Hidden width.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Whether hidden layers have layer norm.
    pub fn layer_norm(&self) -> bool {
        self.layer_norm
    }
    /// Length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.n_params
    }
    /// The variables, in the original's creation order.
    pub fn params_info(&self) -> &[ParamInfo] {
        &self.infos
    }
    /// Fresh parameters (§4.1), drawn in table order.
    pub fn init_params(&self, rng: &mut impl Rng) -> Vec<T> {
        init::init_params(&self.infos, rng)
    }

    /// Buffers for batches of up to `batch` rows (larger batches grow them).
    pub fn workspace(&self, batch: usize) -> CriticWorkspaceOf<T> {
        let cap = batch.max(1);
        let (w, a) = (self.width, self.act_dim);
        CriticWorkspaceOf {
            cap,
            n: 0,
            n_params: self.n_params,
            obs_at: (0, 0),
            pre1: vec![T::ZERO; cap * w],
            rstd1: vec![T::ZERO; cap],
            d1: vec![T::ZERO; cap * w],
            cat: vec![T::ZERO; cap * (w + a)],
            b2: HiddenBufs::new(cap, w),
            q: vec![T::ZERO; cap],
            scratch: vec![T::ZERO; 3 * w],
        }
    }

    /// Panics unless `params` and `ws` belong to this network.
    fn check(&self, params: &[T], ws: &CriticWorkspaceOf<T>) {
        assert_eq!(params.len(), self.n_params, "critic params length");
        assert_eq!(
            ws.n_params, self.n_params,
            "workspace belongs to another network"
        );
    }

    /// Forward pass on `obs` (`batch × obs_dim`) and `actions` (`batch × act_dim`); returns the
    /// `batch` Q values, borrowed from `ws`.
    pub fn forward<'w>(
        &self,
        params: &[T],
        obs: &[T],
        actions: &[T],
        batch: usize,
        ws: &'w mut CriticWorkspaceOf<T>,
    ) -> &'w [T] {
        self.check(params, ws);
        let (n, d, a, w) = (batch, self.obs_dim, self.act_dim, self.width);
        assert_eq!(obs.len(), n * d, "obs must be batch x obs_dim");
        assert_eq!(actions.len(), n * a, "actions must be batch x act_dim");
        if ws.cap < n {
            *ws = self.workspace(n);
        }
        ws.n = n;
        let p = params;
        ws.obs_at = (obs.as_ptr() as usize, obs.len());
        let cw = w + a;
        hidden_forward(
            &self.l1,
            p,
            MatRef::new(obs, n, d),
            self.eps,
            &mut ws.pre1,
            &mut ws.rstd1,
            MatMut::strided(&mut ws.cat[..n * cw], n, w, cw),
        );
        self.forward_top(p, actions, ws)
    }

    /// Q for the observations of the last [`forward`](Self::forward) in `ws` (same
    /// parameters) with new `actions`: layer 1 depends only on the observations, so it is
    /// reused (the actor loss evaluates Q(s, μ(s)) on the batch whose Q(s, a) it just had).
    pub fn forward_new_actions<'w>(
        &self,
        params: &[T],
        actions: &[T],
        ws: &'w mut CriticWorkspaceOf<T>,
    ) -> &'w [T] {
        self.check(params, ws);
        assert_eq!(
            actions.len(),
            ws.n * self.act_dim,
            "actions must be batch x act_dim"
        );
        self.forward_top(params, actions, ws)
    }

    /// Layers 2 and 3 on `[h1 | actions]`, `h1` already in the concatenation buffer.
    fn forward_top<'w>(&self, p: &[T], actions: &[T], ws: &'w mut CriticWorkspaceOf<T>) -> &'w [T] {
        let (n, a, w) = (ws.n, self.act_dim, self.width);
        let cw = w + a;
        for (row, act) in ws.cat[..n * cw]
            .chunks_exact_mut(cw)
            .zip(actions.chunks_exact(a))
        {
            row[w..].copy_from_slice(act);
        }
        let b2 = &mut ws.b2;
        hidden_forward(
            &self.l2,
            p,
            MatRef::new(&ws.cat[..n * cw], n, cw),
            self.eps,
            &mut b2.pre,
            &mut b2.rstd,
            MatMut::new(&mut b2.h[..n * w], n, w),
        );
        linear_forward(
            &self.out,
            p,
            MatRef::new(&b2.h[..n * w], n, w),
            MatMut::new(&mut ws.q[..n], n, 1),
        );
        &ws.q[..n]
    }

    /// dL/dh2 from dL/dq through the output layer, then LN/ReLU backward of layer 2, leaving
    /// dL/dz2 in `ws.b2.d`. Writes the output layer's and layer 2's bias/LN gradients into
    /// `grads` if given (kernel gradients are the caller's business).
    fn backward_top(
        &self,
        p: &[T],
        ws: &mut CriticWorkspaceOf<T>,
        d_q: &[T],
        grads: Option<&mut [T]>,
    ) {
        let (n, w) = (ws.n, self.width);
        let b2 = &mut ws.b2;
        let h2 = MatRef::new(&b2.h[..n * w], n, w);
        let l2v = self.l2.view(p);
        let gamma = l2v.ln.map(|(g, _)| g);
        match grads {
            Some(g) => {
                linear_backward(
                    &self.out,
                    p,
                    g,
                    h2,
                    MatRef::new(d_q, n, 1),
                    Some((MatMut::new(&mut b2.d[..n * w], n, w), T::ZERO)),
                );
                let gv = self.l2.view_mut(g);
                layer_norm::backward(&mut b2.d, w, &b2.pre, &b2.rstd, h2, gamma, gv.b, gv.ln);
            }
            None => {
                // dh2 = dq ⊗ w3 (an outer product; the output kernel is w × 1).
                let w3 = self.out.view(p).w;
                for (row, &dq) in b2.d[..n * w].chunks_exact_mut(w).zip(d_q) {
                    for (x, &k) in row.iter_mut().zip(w3) {
                        *x = dq * k;
                    }
                }
                let (db, rest) = ws.scratch.split_at_mut(w);
                let (dg, dbeta) = rest.split_at_mut(w);
                let dln = if self.layer_norm {
                    Some((dg, dbeta))
                } else {
                    None
                };
                layer_norm::backward(&mut b2.d, w, &b2.pre, &b2.rstd, h2, gamma, db, dln);
            }
        }
    }

    /// dL/da = dZ2 · W2[w.., :]ᵀ (the action rows of layer 2's kernel).
    fn action_grad(&self, p: &[T], ws: &CriticWorkspaceOf<T>, d_actions: &mut [T]) {
        let (n, w, a) = (ws.n, self.width, self.act_dim);
        assert_eq!(d_actions.len(), n * a, "d_actions must be batch x act_dim");
        let w2 = self.l2.view(p).w;
        let dz2 = MatRef::new(&ws.b2.d[..n * w], n, w);
        gemm(
            T::ZERO,
            dz2,
            MatRef::new(&w2[w * w..], a, w).t(),
            MatMut::new(d_actions, n, a),
        );
    }

    /// Backward pass after [`Self::forward`] with the same `obs` (the same slice: it is read
    /// again instead of copied by the forward pass; a different one panics): given `d_q =
    /// dL/dq` (`batch`), **overwrites** `grads` (length [`Self::num_params`]) with dL/dθ and,
    /// if `d_actions` is given, writes dL/d(actions) (`batch × act_dim`) into it. No L2 term:
    /// see [`super::add_l2_grad`].
    pub fn backward(
        &self,
        params: &[T],
        obs: &[T],
        ws: &mut CriticWorkspaceOf<T>,
        d_q: &[T],
        grads: &mut [T],
        d_actions: Option<&mut [T]>,
    ) {
        assert_eq!(params.len(), self.n_params, "critic params length");
        assert_eq!(grads.len(), self.n_params, "critic grads length");
        assert_eq!(
            ws.n_params, self.n_params,
            "workspace belongs to another network"
        );
        let (n, d, a, w) = (ws.n, self.obs_dim, self.act_dim, self.width);
        assert_eq!(d_q.len(), n, "d_q must have batch entries");
        assert_eq!(
            (obs.as_ptr() as usize, obs.len()),
            ws.obs_at,
            "backward needs the observations of the forward pass"
        );
        let p = params;
        let cw = w + a;
        self.backward_top(p, ws, d_q, Some(grads));
        // layer 2 kernel: catᵀ · dZ2 ; dH1 = dZ2 · W2[..w, :]ᵀ
        let dz2 = MatRef::new(&ws.b2.d[..n * w], n, w);
        let cat = MatRef::new(&ws.cat[..n * cw], n, cw);
        gemm(
            T::ZERO,
            cat.t(),
            dz2,
            MatMut::new(self.l2.view_mut(grads).w, cw, w),
        );
        let w2 = self.l2.view(p).w;
        gemm(
            T::ZERO,
            dz2,
            MatRef::new(&w2[..w * w], w, w).t(),
            MatMut::new(&mut ws.d1[..n * w], n, w),
        );
        if let Some(da) = d_actions {
            self.action_grad(p, ws, da);
        }
        hidden_backward(
            &self.l1,
            p,
            grads,
            MatRef::new(obs, n, d),
            &ws.pre1,
            &ws.rstd1,
            MatRef::strided(&ws.cat[..n * cw], n, w, cw),
            &mut ws.d1,
            None,
        );
    }

    /// Only dL/d(actions) after [`Self::forward`] (the actor's loss path, §5.2): skips every
    /// parameter gradient and the first layer, as TF's graph does for the actor gradient.
    pub fn backward_actions(
        &self,
        params: &[T],
        ws: &mut CriticWorkspaceOf<T>,
        d_q: &[T],
        d_actions: &mut [T],
    ) {
        self.check(params, ws);
        assert_eq!(d_q.len(), ws.n, "d_q must have batch entries");
        self.backward_top(params, ws, d_q, None);
        self.action_grad(params, ws, d_actions);
    }
}
