//! Throughput measurements of the harness's hot paths.
pub mod env;
pub mod peak;
pub mod train;
pub mod update;
