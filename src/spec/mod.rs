//! Experiment specs: TOML files that name a grid of robots x architectures x seeds, resolved
//! into validated, hashed cells. Pure data: no I/O beyond reading the file.
//!
//! ```toml
//! name = "figure3"
//! envs = ["Walker2d-v2", "Ant-v2", "Humanoid-v2"]
//! archs = ["baseline", "commander2-controller2"]
//! seeds = "0..10"            # or [0, 1, 2], or "5..=10"
//! epochs = 1000              # full (paper) scale; 1 epoch = 1000 env steps
//! default_profile = "paper"  # the CLI's --profile overrides
//!
//! [hyperparameters]          # any DdpgConfig field
//! train_steps = 25
//! param_noise.initial_sigma = 0.2
//!
//! [env."Humanoid-v2"]        # per robot: epochs, seeds, archs, hyperparameters
//! epochs = 3000
//!
//! [profile.quick]            # built-ins: paper, quick, smoke; a file may add or override
//! epochs = 100
//! max_seeds = 3
//! ```
//!
//! Raw structs close to the TOML live in `raw`, validation and layering in [`resolve`] (its
//! errors located by `keypath`), the resolved cells in [`cell`], the identity (canonical
//! JSON + BLAKE3) in [`hash`], the one error type in [`error`].

pub mod algorithm;
pub mod cell;
pub mod error;
pub mod hash;
mod keypath;
mod raw;
pub(crate) use raw::parse_range;
pub mod resolve;

pub use algorithm::{ALGORITHMS, Algorithm};
pub use cell::{CELL_SCHEMA_VERSION, Cell, CellSpec, Experiment, SeedRule};
pub use error::{Location, SpecError};
pub use hash::{CellHash, SHORT_HASH_LEN, canonical_json};
pub use resolve::{
    BUILTIN_PROFILES, DEFAULT_EPOCHS, DEFAULT_PROFILE, DEFAULT_SEEDS, resolve_file, resolve_str,
};

#[cfg(test)]
mod tests;
