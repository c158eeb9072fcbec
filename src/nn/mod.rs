//! The networks, written by hand on one matrix product ([`gemm`]): the actor (baseline and
//! commander-controller weight sharing, built from an [`ActorLayout`]), the critic, Adam, soft
//! target updates, parameter noise and the critic's L2 term (`ddpg-spec.md` §4-§8).
//!
//! Every network keeps its parameters in one flat vector described by a [`ParamInfo`] table.
//! Networks are generic over the scalar ([`Real`]: `f32` for training, `f64` for gradient
//! checks); [`Actor`] and [`Critic`] are the `f32` instances. Forward and backward passes
//! allocate nothing of their own: they run in workspaces preallocated for a batch size.
mod actor;
mod actor_layout;
mod adam;
pub mod alloc;
mod critic;
mod dense;
mod float;
pub mod gemm;
mod init;
mod layer_norm;
mod params;
mod real;
mod reduce;
#[cfg(target_arch = "x86_64")]
mod sgemm;
pub(crate) mod simd;
mod subnormal;
mod tanh;
mod value_net;

#[cfg(test)]
mod tests;

pub use actor::{
    Actor, ActorHead, ActorLayout, ActorOf, ActorOutput, ActorWorkspace, ActorWorkspaceOf,
    ControllerLayout, gaussian_means,
};
pub use adam::Adam;
pub use critic::{Critic, CriticOf, CriticWorkspace, CriticWorkspaceOf};
pub use init::{init_params, torch_init_params};
pub use params::{ParamInfo, ParamKind, add_l2_grad, l2_loss, perturb, soft_update};
pub use real::Real;
pub use value_net::{ValueNet, ValueNetOf, ValueWorkspace, ValueWorkspaceOf};
