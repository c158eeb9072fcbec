//! Throughput measurements of the harness's hot paths.
pub mod env;
