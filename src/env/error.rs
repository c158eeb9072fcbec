//! What can go wrong loading or driving an environment.

/// Errors loading or driving an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The MJCF file is missing or MuJoCo rejected it.
    #[error("cannot load model {path}: {reason}")]
    Model {
        /// The model file.
        path: std::path::PathBuf,
        /// MuJoCo's message.
        reason: String,
    },
    /// The model's actuators do not match the robot's grouping table.
    #[error("model {path} does not fit {robot}: {reason}")]
    Mismatch {
        /// The model file.
        path: std::path::PathBuf,
        /// The gym id of the robot it was loaded for.
        robot: &'static str,
        /// What differs.
        reason: String,
    },
    /// A checkpointed state of the wrong size.
    #[error("env state does not fit {robot}: {reason}")]
    State {
        /// The robot's gym id.
        robot: &'static str,
        /// What differs.
        reason: String,
    },
}
