//! DDPG with adaptive parameter-space noise, as the original authors' code ran it.
mod config;
mod record;
pub use config::{DdpgConfig, NoiseRefresh, ParamNoiseConfig};
pub use record::EpochRecord;
