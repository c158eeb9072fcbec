//! wsrl: reproducibility harness for "Weight Sharing in Deep Reinforcement Learning for
//! Continuous Control".
//!
//! Data flows one way: [`spec`] -> [`grid`] (plan, run) -> [`store`] -> [`analysis`] ->
//! [`report`]. [`env`] and [`nn`] know nothing of experiments; the algorithms ([`ddpg`],
//! [`sac`], [`ppo`], [`td3`]) are siblings on the shared [`run`] layer and know nothing of files.
pub mod analysis;
pub mod arch;
pub mod bench;
pub mod cli;
pub mod ddpg;
pub mod diff;
pub mod env;
pub mod grid;
pub mod nn;
pub mod ppo;
pub mod render;
pub mod report;
pub mod run;
pub mod sac;
pub mod spec;
pub mod store;
pub mod td3;

/// Cache-line-aligned buffers for the whole process, so the kernels' vector accesses never
/// straddle two lines (see [`nn::alloc`]).
#[global_allocator]
static ALLOCATOR: nn::alloc::CacheLineAligned = nn::alloc::CacheLineAligned;
