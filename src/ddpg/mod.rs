//! DDPG with adaptive parameter-space noise, as the original authors' code ran it.
mod config;
pub use config::{DdpgConfig, NoiseRefresh, ParamNoiseConfig};
