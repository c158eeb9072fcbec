//! The store's error and warning types: every one names the file or directory concerned.

use std::path::PathBuf;

/// Why a store operation failed. Every variant carries the path it is about.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// An I/O operation failed.
    #[error("{}: {op}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done (`create`, `rename`, `fsync`, ...).
        op: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// A JSON file (manifest, cell, lock) does not parse.
    #[error("{}: invalid JSON: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// serde_json's error, with line and column.
        source: serde_json::Error,
    },
    /// Polars could not write or read a Parquet file.
    #[error("{}: parquet: {source}", path.display())]
    Parquet {
        /// The file.
        path: PathBuf,
        /// Polars' error.
        source: polars::error::PolarsError,
    },
    /// A file's content is not what the store wrote (wrong schema, wrong cell, bad checksum).
    #[error("{}: {problem}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The caller handed the store inconsistent data (records that do not end at the
    /// checkpoint's epoch, replay columns of different lengths, ...).
    #[error("{}: {problem}", path.display())]
    Invalid {
        /// The run directory the call was for.
        path: PathBuf,
        /// What is inconsistent.
        problem: String,
    },
    /// Another live process holds the run's lock.
    #[error(
        "{}: run is locked by pid {pid} on host {host} since {since}; if that process is gone \
         (another host cannot be checked from here), delete this file",
        path.display()
    )]
    Locked {
        /// The lock file.
        path: PathBuf,
        /// The holder's pid.
        pid: u32,
        /// The holder's host name.
        host: String,
        /// When the holder took the lock (RFC 3339, UTC).
        since: String,
    },
    /// The run finished already; running it again would overwrite its records.
    #[error("{}: run is already done ({epochs} epochs); remove its directory to run it again", path.display())]
    AlreadyDone {
        /// The run directory.
        path: PathBuf,
        /// Epochs it completed.
        epochs: u32,
    },
    /// The directory of a 12-character hash prefix holds a different cell.
    #[error("{}: holds cell {found}, not {expected} (a 12-character hash prefix collision)", path.display())]
    CellMismatch {
        /// The cell.json file.
        path: PathBuf,
        /// The full hash asked for.
        expected: String,
        /// The full hash found.
        found: String,
    },
    /// The store is a packed results folder (`PACKED.json` at its root, see `pack.rs`):
    /// nothing is ever written into it but by `wsrl store pack`.
    #[error(
        "{}: is a packed results folder (read-only); run into a store and `wsrl store pack` again",
        path.display()
    )]
    ReadOnly {
        /// The packed folder.
        path: PathBuf,
    },
    /// Packing or unpacking would overwrite results that differ; nothing was changed.
    #[error("{}: {problem}", path.display())]
    Conflict {
        /// The folder written into.
        path: PathBuf,
        /// Which runs conflict, and how.
        problem: String,
    },
    /// The checkpoint state could not be encoded.
    #[error("{}: cannot encode checkpoint state: {problem}", path.display())]
    Encode {
        /// The checkpoint file that was to be written.
        path: PathBuf,
        /// bincode's message.
        problem: String,
    },
}

impl StoreError {
    /// The file or directory the error is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            StoreError::Io { path, .. }
            | StoreError::Json { path, .. }
            | StoreError::Parquet { path, .. }
            | StoreError::Corrupt { path, .. }
            | StoreError::Invalid { path, .. }
            | StoreError::Locked { path, .. }
            | StoreError::AlreadyDone { path, .. }
            | StoreError::CellMismatch { path, .. }
            | StoreError::ReadOnly { path }
            | StoreError::Conflict { path, .. }
            | StoreError::Encode { path, .. } => path,
        }
    }
}

/// A problem the store worked around, for the caller to report: a corrupt or unreadable
/// checkpoint that was skipped in favour of an older one (or a fresh start).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StoreWarning {
    /// The bad file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub problem: String,
    /// What the store did instead.
    pub action: String,
}

impl std::fmt::Display for StoreWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {}; {}",
            self.path.display(),
            self.problem,
            self.action
        )
    }
}

/// `map_err` helper for I/O errors.
pub(crate) fn io(
    path: impl Into<PathBuf>,
    op: &'static str,
) -> impl FnOnce(std::io::Error) -> StoreError {
    let path = path.into();
    move |source| StoreError::Io { path, op, source }
}
