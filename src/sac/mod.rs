//! Soft Actor-Critic (issue 20, in progress): the paper's open question asks how the
//! commander-controller architectures fare under other algorithms. So far, the squashed
//! Gaussian policy over a Gaussian head ([`squashed`]); the learner and trainer follow.

pub mod squashed;
