//! wsrl: reproducibility harness for "Weight Sharing in Deep Reinforcement Learning for
//! Continuous Control".
//!
//! Data flows one way: [`spec`] -> [`grid`] (plan, run) -> [`store`] -> [`analysis`] ->
//! [`report`]. [`env`] and [`nn`] know nothing of experiments; [`ddpg`] knows nothing of files.
pub mod arch;
pub mod bench;
pub mod cli;
pub mod ddpg;
pub mod env;
