//! The actor: the baseline MLP and the commander-controller weight-sharing networks
//! (`ddpg-spec.md` §4.3-4.7), built from a declarative [`ActorLayout`].
//!
//! Weight sharing. For each controller the per-group branch layers write their outputs into
//! consecutive row blocks of one `(groups·batch) × width` matrix; the shared hidden and output
//! layers then run as **one** product over that stack, and their kernel gradients `Xᵀ·dZ` sum
//! over the groups inside that product. Group outputs are scattered into the action
//! pre-activation with factor 1/(number of groups writing that index), summed, then tanh.

use rand::Rng;

use super::dense::{HiddenBufs, hidden_backward, hidden_forward, linear_backward, linear_forward};
use super::gemm::{MatMut, MatRef};
use super::init;
use super::params::{Layer, ParamInfo, ParamTableBuilder};
use super::real::Real;

pub use super::actor_layout::{
    ActorHead, ActorLayout, ActorOutput, ControllerLayout, gaussian_means,
};

#[derive(Clone, Debug)]
struct Ctrl<T> {
    branches: Vec<Layer>,
    hidden: Vec<Layer>,
    output: Layer,
    /// Per group: (action index, scatter factor) per output column.
    scatter: Vec<Vec<(usize, T)>>,
}

#[derive(Clone, Debug)]
enum Head<T> {
    Dense(Layer),
    Controllers(Vec<Ctrl<T>>),
}

/// An actor network in precision `T` (use the [`Actor`] alias, `f32`, for training).
#[derive(Clone, Debug)]
pub struct ActorOf<T: Real> {
    layout: ActorLayout,
    layer_norm: bool,
    eps: T,
    infos: Vec<ParamInfo>,
    n_params: usize,
    trunk: Vec<Layer>,
    head: Head<T>,
}

/// The training actor, in f32.
pub type Actor = ActorOf<f32>;
/// Buffers of an [`Actor`].
pub type ActorWorkspace = ActorWorkspaceOf<f32>;

#[derive(Clone, Debug)]
struct CtrlBufs<T> {
    /// `[branch stack, hidden layers...]`, each `groups·cap` rows.
    chain: Vec<HiddenBufs<T>>,
    out: Vec<T>,
    dout: Vec<T>,
}

/// Everything a forward pass saves for its backward pass, preallocated for a batch size and
/// grown (reallocated) only when a larger batch arrives.
#[derive(Clone, Debug)]
pub struct ActorWorkspaceOf<T> {
    cap: usize,
    n: usize,
    n_params: usize,
    /// Address and length of the last forward pass's observations, which the backward pass
    /// reads again (they are not copied: see [`ActorOf::backward`]).
    obs_at: (usize, usize),
    trunk: Vec<HiddenBufs<T>>,
    ctrls: Vec<CtrlBufs<T>>,
    pre: Vec<T>,
    act: Vec<T>,
    dpre: Vec<T>,
}

impl<T> ActorWorkspaceOf<T> {
    /// The batch size the buffers currently hold.
    pub fn capacity(&self) -> usize {
        self.cap
    }
    /// The batch size of the last forward pass.
    pub fn batch(&self) -> usize {
        self.n
    }
    /// The outputs of the last forward pass (actions after tanh, or a Gaussian head's linear
    /// parameters), `batch × act_dim`.
    pub fn actions(&self, act_dim: usize) -> &[T] {
        &self.act[..self.n * act_dim]
    }
}

impl<T: Real> ActorOf<T> {
    /// Builds the actor. Panics if `layout` fails [`ActorLayout::validate`] (layouts from
    /// [`crate::arch::layout`] always pass). Without `layer_norm` the LN variables do not exist.
    pub fn new(layout: ActorLayout, layer_norm: bool, ln_eps: T) -> Self {
        if let Err(e) = layout.validate() {
            panic!("invalid actor layout: {e}");
        }
        let mut b = ParamTableBuilder::default();
        let mut width = layout.obs_dim;
        let mut trunk = Vec::new();
        for (i, &w) in layout.trunk.iter().enumerate() {
            trunk.push(b.layer(
                &format!("{}/dense_{i}", layout.trunk_scope),
                width,
                w,
                layer_norm,
                false,
            ));
            width = w;
        }
        let counts = layout.coverage();
        let head = match &layout.head {
            ActorHead::Dense => Head::Dense(b.layer(
                &format!("{}/output", layout.trunk_scope),
                width,
                layout.act_dim,
                false,
                true,
            )),
            ActorHead::Controllers(cs) => Head::Controllers(
                cs.iter()
                    .map(|c| {
                        // TF creation order: branch 0, the shared layers, then branches 1.. .
                        let branch = |b: &mut ParamTableBuilder, g: usize| {
                            b.layer(
                                &format!("{}/branch_{g}", c.name),
                                width,
                                c.branch_width,
                                layer_norm,
                                false,
                            )
                        };
                        let mut branches = vec![branch(&mut b, 0)];
                        let mut w = c.branch_width;
                        let mut hidden = Vec::new();
                        for (i, &u) in c.hidden.iter().enumerate() {
                            hidden.push(b.layer(
                                &format!("{}/hidden_{i}", c.name),
                                w,
                                u,
                                layer_norm,
                                false,
                            ));
                            w = u;
                        }
                        let output =
                            b.layer(&format!("{}/output", c.name), w, c.out_dim(), false, true);
                        for g in 1..c.groups.len() {
                            branches.push(branch(&mut b, g));
                        }
                        let scatter = c
                            .groups
                            .iter()
                            .map(|g| {
                                g.iter()
                                    .map(|&i| (i, T::ONE / T::from_f64(counts[i] as f64)))
                                    .collect()
                            })
                            .collect();
                        Ctrl {
                            branches,
                            hidden,
                            output,
                            scatter,
                        }
                    })
                    .collect(),
            ),
        };
        ActorOf {
            layout,
            layer_norm,
            eps: ln_eps,
            n_params: b.len,
            infos: b.infos,
            trunk,
            head,
        }
    }

    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.layout.obs_dim
    }
    /// Action dimension.
    pub fn act_dim(&self) -> usize {
        self.layout.act_dim
    }
    /// Length of the flat parameter vector.
    pub fn num_params(&self) -> usize {
        self.n_params
    }
    /// The variables, in the original's creation order.
    pub fn params_info(&self) -> &[ParamInfo] {
        &self.infos
    }
    /// The layout the actor was built from.
    pub fn layout(&self) -> &ActorLayout {
        &self.layout
    }
    /// Whether hidden layers have layer norm.
    pub fn layer_norm(&self) -> bool {
        self.layer_norm
    }
    /// Fresh parameters (§4.1), drawn in table order.
    pub fn init_params(&self, rng: &mut impl Rng) -> Vec<T> {
        init::init_params(&self.infos, rng)
    }

    /// Buffers for batches of up to `batch` rows (larger batches grow them).
    pub fn workspace(&self, batch: usize) -> ActorWorkspaceOf<T> {
        let cap = batch.max(1);
        let ctrls = match &self.head {
            Head::Dense(_) => Vec::new(),
            Head::Controllers(cs) => cs
                .iter()
                .map(|c| {
                    let rows = c.scatter.len() * cap;
                    let mut chain = vec![HiddenBufs::new(rows, c.branches[0].fan_out)];
                    chain.extend(c.hidden.iter().map(|l| HiddenBufs::new(rows, l.fan_out)));
                    let out_len = rows * c.output.fan_out;
                    CtrlBufs {
                        chain,
                        out: vec![T::ZERO; out_len],
                        dout: vec![T::ZERO; out_len],
                    }
                })
                .collect(),
        };
        let a = self.act_dim();
        ActorWorkspaceOf {
            cap,
            n: 0,
            n_params: self.n_params,
            obs_at: (0, 0),
            trunk: self
                .trunk
                .iter()
                .map(|l| HiddenBufs::new(cap, l.fan_out))
                .collect(),
            ctrls,
            pre: vec![T::ZERO; cap * a],
            act: vec![T::ZERO; cap * a],
            dpre: vec![T::ZERO; cap * a],
        }
    }

    /// Forward pass: `obs` is `batch × obs_dim` row-major; returns the actions after tanh,
    /// `batch × act_dim`, borrowed from `ws` (which also keeps what [`Self::backward`] needs).
    pub fn forward<'w>(
        &self,
        params: &[T],
        obs: &[T],
        batch: usize,
        ws: &'w mut ActorWorkspaceOf<T>,
    ) -> &'w [T] {
        assert_eq!(params.len(), self.n_params, "actor params length");
        assert_eq!(
            ws.n_params, self.n_params,
            "workspace belongs to another network"
        );
        let (n, d, a) = (batch, self.obs_dim(), self.act_dim());
        assert_eq!(obs.len(), n * d, "obs must be batch x obs_dim");
        if ws.cap < n {
            *ws = self.workspace(n);
        }
        ws.n = n;
        ws.obs_at = (obs.as_ptr() as usize, obs.len());
        let ActorWorkspaceOf {
            trunk,
            ctrls,
            pre,
            act,
            ..
        } = ws;
        let p = params;
        for (i, l) in self.trunk.iter().enumerate() {
            let (done, rest) = trunk.split_at_mut(i);
            let x = match done.last() {
                None => MatRef::new(obs, n, d),
                Some(prev) => MatRef::new(&prev.h[..n * l.fan_in], n, l.fan_in),
            };
            let cur = &mut rest[0];
            hidden_forward(
                l,
                p,
                x,
                self.eps,
                &mut cur.pre,
                &mut cur.rstd,
                MatMut::new(&mut cur.h[..n * l.fan_out], n, l.fan_out),
            );
        }
        let x_t = match trunk.last() {
            None => MatRef::new(obs, n, d),
            Some(t) => MatRef::new(&t.h[..n * t_width(&self.trunk)], n, t_width(&self.trunk)),
        };
        let pre = &mut pre[..n * a];
        match &self.head {
            Head::Dense(l) => linear_forward(l, p, x_t, MatMut::new(pre, n, a)),
            Head::Controllers(cs) => {
                pre.fill(T::ZERO);
                for (c, cb) in cs.iter().zip(ctrls.iter_mut()) {
                    let rows = c.scatter.len() * n;
                    let bw = c.branches[0].fan_out;
                    let bb = &mut cb.chain[0];
                    for (g, l) in c.branches.iter().enumerate() {
                        let blk = g * n * bw..(g + 1) * n * bw;
                        hidden_forward(
                            l,
                            p,
                            x_t,
                            self.eps,
                            &mut bb.pre[blk.clone()],
                            &mut bb.rstd[g * n..(g + 1) * n],
                            MatMut::new(&mut bb.h[blk], n, bw),
                        );
                    }
                    for (i, l) in c.hidden.iter().enumerate() {
                        let (lo, hi) = cb.chain.split_at_mut(i + 1);
                        let x = MatRef::new(&lo[i].h[..rows * l.fan_in], rows, l.fan_in);
                        let cur = &mut hi[0];
                        hidden_forward(
                            l,
                            p,
                            x,
                            self.eps,
                            &mut cur.pre,
                            &mut cur.rstd,
                            MatMut::new(&mut cur.h[..rows * l.fan_out], rows, l.fan_out),
                        );
                    }
                    let o = &c.output;
                    let last = cb.chain.last().expect("branch buffers");
                    let lw = o.fan_in;
                    let out = &mut cb.out[..rows * o.fan_out];
                    linear_forward(
                        o,
                        p,
                        MatRef::new(&last.h[..rows * lw], rows, lw),
                        MatMut::new(out, rows, o.fan_out),
                    );
                    let od = o.fan_out;
                    for (g, sc) in c.scatter.iter().enumerate() {
                        for r in 0..n {
                            let orow = &out[(g * n + r) * od..(g * n + r + 1) * od];
                            let prow = &mut pre[r * a..(r + 1) * a];
                            for (&(idx, f), &v) in sc.iter().zip(orow) {
                                prow[idx] += f * v;
                            }
                        }
                    }
                }
            }
        }
        let act = &mut act[..n * a];
        match self.layout.output {
            ActorOutput::Tanh => T::tanh_slice(&pre[..n * a], act),
            ActorOutput::Linear => act.copy_from_slice(&pre[..n * a]),
        }
        act
    }

    /// Backward pass after [`Self::forward`] on the same `params`, `obs` (the same slice: it
    /// is read again instead of copied by the forward pass; a different one panics) and `ws`:
    /// given `d_actions = dL/d(actions)` (`batch × act_dim`), **overwrites** `grads` (length
    /// [`Self::num_params`]) with dL/dθ.
    pub fn backward(
        &self,
        params: &[T],
        obs: &[T],
        ws: &mut ActorWorkspaceOf<T>,
        d_actions: &[T],
        grads: &mut [T],
    ) {
        assert_eq!(params.len(), self.n_params, "actor params length");
        assert_eq!(grads.len(), self.n_params, "actor grads length");
        assert_eq!(
            ws.n_params, self.n_params,
            "workspace belongs to another network"
        );
        let (n, d, a) = (ws.n, self.obs_dim(), self.act_dim());
        assert_eq!(d_actions.len(), n * a, "d_actions must be batch x act_dim");
        assert_eq!(
            (obs.as_ptr() as usize, obs.len()),
            ws.obs_at,
            "backward needs the observations of the forward pass"
        );
        let ActorWorkspaceOf {
            trunk,
            ctrls,
            act,
            dpre,
            ..
        } = ws;
        let p = params;
        let dpre = &mut dpre[..n * a];
        match self.layout.output {
            ActorOutput::Tanh => {
                for ((dp, &y), &da) in dpre.iter_mut().zip(&act[..n * a]).zip(d_actions) {
                    *dp = da * (T::ONE - y * y);
                }
            }
            ActorOutput::Linear => dpre.copy_from_slice(d_actions),
        }
        let tw = t_width(&self.trunk);
        {
            // Head backward; writes dL/d(trunk output) into the last trunk layer's `d`.
            let (x_t, mut d_t) = match trunk.last_mut() {
                None => (MatRef::new(&obs[..n * d], n, d), None),
                Some(t) => (MatRef::new(&t.h[..n * tw], n, tw), Some(&mut t.d[..n * tw])),
            };
            match &self.head {
                Head::Dense(l) => {
                    let dx = d_t.map(|dt| (MatMut::new(dt, n, tw), T::ZERO));
                    linear_backward(l, p, grads, x_t, MatRef::new(dpre, n, a), dx);
                }
                Head::Controllers(cs) => {
                    let mut first = true;
                    for (c, cb) in cs.iter().zip(ctrls.iter_mut()) {
                        let rows = c.scatter.len() * n;
                        let o = &c.output;
                        let od = o.fan_out;
                        let dout = &mut cb.dout[..rows * od];
                        for (g, sc) in c.scatter.iter().enumerate() {
                            for r in 0..n {
                                let drow = &mut dout[(g * n + r) * od..(g * n + r + 1) * od];
                                let prow = &dpre[r * a..(r + 1) * a];
                                for (dv, &(idx, f)) in drow.iter_mut().zip(sc) {
                                    *dv = f * prow[idx];
                                }
                            }
                        }
                        let last = cb.chain.last_mut().expect("branch buffers");
                        let lw = o.fan_in;
                        linear_backward(
                            o,
                            p,
                            grads,
                            MatRef::new(&last.h[..rows * lw], rows, lw),
                            MatRef::new(dout, rows, od),
                            Some((MatMut::new(&mut last.d[..rows * lw], rows, lw), T::ZERO)),
                        );
                        for (i, l) in c.hidden.iter().enumerate().rev() {
                            let (lo, hi) = cb.chain.split_at_mut(i + 1);
                            let inp = &mut lo[i];
                            let cur = &mut hi[0];
                            let (wi, wo) = (l.fan_in, l.fan_out);
                            hidden_backward(
                                l,
                                p,
                                grads,
                                MatRef::new(&inp.h[..rows * wi], rows, wi),
                                &cur.pre,
                                &cur.rstd,
                                MatRef::new(&cur.h[..rows * wo], rows, wo),
                                &mut cur.d,
                                Some((MatMut::new(&mut inp.d[..rows * wi], rows, wi), T::ZERO)),
                            );
                        }
                        let bb = &mut cb.chain[0];
                        let bw = c.branches[0].fan_out;
                        for (g, l) in c.branches.iter().enumerate() {
                            let blk = g * n * bw..(g + 1) * n * bw;
                            let beta = if first { T::ZERO } else { T::ONE };
                            first = false;
                            let dx = d_t.as_deref_mut().map(|dt| (MatMut::new(dt, n, tw), beta));
                            hidden_backward(
                                l,
                                p,
                                grads,
                                x_t,
                                &bb.pre[blk.clone()],
                                &bb.rstd[g * n..(g + 1) * n],
                                MatRef::new(&bb.h[blk.clone()], n, bw),
                                &mut bb.d[blk],
                                dx,
                            );
                        }
                    }
                }
            }
        }
        for (i, l) in self.trunk.iter().enumerate().rev() {
            let (done, rest) = trunk.split_at_mut(i);
            let cur = &mut rest[0];
            let wo = l.fan_out;
            let h = MatRef::new(&cur.h[..n * wo], n, wo);
            match done.last_mut() {
                None => hidden_backward(
                    l,
                    p,
                    grads,
                    MatRef::new(&obs[..n * d], n, d),
                    &cur.pre,
                    &cur.rstd,
                    h,
                    &mut cur.d,
                    None,
                ),
                Some(prev) => {
                    let wi = l.fan_in;
                    hidden_backward(
                        l,
                        p,
                        grads,
                        MatRef::new(&prev.h[..n * wi], n, wi),
                        &cur.pre,
                        &cur.rstd,
                        h,
                        &mut cur.d,
                        Some((MatMut::new(&mut prev.d[..n * wi], n, wi), T::ZERO)),
                    )
                }
            }
        }
    }
}

fn t_width(trunk: &[Layer]) -> usize {
    trunk.last().map_or(0, |l| l.fan_out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::{Arch, layout};
    use crate::ddpg::DdpgConfig;
    use crate::env::Robot;
    use rand::SeedableRng;

    #[test]
    fn mirrored_scatter_averages_the_abdomen() {
        let l = layout(
            Arch::MIRRORED_SHALLOW,
            Robot::HUMANOID,
            DdpgConfig::default().actor_width,
        )
        .unwrap();
        let actor = ActorOf::<f64>::new(l, true, 1e-12);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut p = actor.init_params(&mut rng);
        // larger output kernels so the halves differ visibly
        for info in actor.params_info().iter().filter(|i| i.output_layer) {
            for x in &mut p[info.range()] {
                *x *= 100.0;
            }
        }
        let n = 3;
        let obs: Vec<f64> = (0..n * 376)
            .map(|i| ((i * 7919) % 1000) as f64 / 250.0 - 2.0)
            .collect();
        let mut ws = actor.workspace(n);
        let act = actor.forward(&p, &obs, n, &mut ws).to_vec();
        let out = &ws.ctrls[0].out; // (2n) x 10: half 0 rows, then half 1 rows
        let o = |g: usize, r: usize, j: usize| out[(g * n + r) * 10 + j];
        let groups = [
            [0, 1, 2, 3, 4, 5, 6, 11, 12, 13],
            [0, 1, 2, 7, 8, 9, 10, 14, 15, 16],
        ];
        for r in 0..n {
            let pre = |i: usize| act[r * 17 + i].atanh();
            for j in 0..3 {
                assert!(
                    (o(0, r, j) - o(1, r, j)).abs() > 1e-4,
                    "halves should differ"
                );
                let avg = 0.5 * (o(0, r, j) + o(1, r, j));
                assert!(
                    (pre(j) - avg).abs() < 1e-9,
                    "abdomen {j}: {} vs {avg}",
                    pre(j)
                );
            }
            for (g, grp) in groups.iter().enumerate() {
                for (j, &i) in grp.iter().enumerate().skip(3) {
                    assert!((pre(i) - o(g, r, j)).abs() < 1e-9, "index {i}");
                }
            }
        }
    }
}
