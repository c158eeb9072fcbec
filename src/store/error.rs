//! The store's error and warning types: every one names the file or directory concerned.

use std::path::{Path, PathBuf};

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
    /// Another process holds the run's lock: alive on this host, or on another host (which
    /// cannot be checked from here). The message advises deleting the lock only when its
    /// holder has been silent longer than [`SILENT_AFTER_S`](super::lock::SILENT_AFTER_S).
    #[error("{}", locked_message(path, *pid, host, since, *holder))]
    Locked {
        /// The lock file.
        path: PathBuf,
        /// The holder's pid.
        pid: u32,
        /// The holder's host name.
        host: String,
        /// When the holder took the lock (RFC 3339, UTC).
        since: String,
        /// What this host can tell about the holder.
        holder: LockHolder,
    },
    /// The run has the epochs asked for already; running it again would overwrite its records.
    #[error("{}: run is already done ({epochs} epochs); remove its directory to run it again", path.display())]
    AlreadyDone {
        /// The run directory.
        path: PathBuf,
        /// Epochs it completed.
        epochs: u32,
    },
    /// A file written by an older release whose cells' identity included their epochs
    /// (manifest format 1, cell schema 1): `wsrl store migrate` renames such a store.
    #[error(
        "{}: written by an older wsrl (format {found}), whose cell hashes included the epochs; \
         run `wsrl store migrate {}` to rename its cells (nothing is recomputed)",
        path.display(), root.display()
    )]
    OldFormat {
        /// The file.
        path: PathBuf,
        /// The store (or packed folder) root to migrate.
        root: PathBuf,
        /// The format or schema version found.
        found: u32,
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
            | StoreError::OldFormat { path, .. }
            | StoreError::ReadOnly { path }
            | StoreError::Conflict { path, .. }
            | StoreError::Encode { path, .. } => path,
        }
    }
}

/// What this host can tell about the holder of a lock it could not take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LockHolder {
    /// A live process of this host: the run is going on here, in another process.
    Here,
    /// A process of another host whose lock was touched `heard_s` seconds ago (a run touches
    /// its lock every epoch): presumably still going on there.
    Heard {
        /// Seconds since the holder last touched the lock.
        heard_s: u64,
    },
    /// A process of another host that has not touched the lock for `heard_s` seconds, longer
    /// than any epoch takes: probably gone, but this host cannot check.
    Silent {
        /// Seconds since the holder last touched the lock.
        heard_s: u64,
    },
}

impl LockHolder {
    /// True if the run is presumably going on in another process (not an error of this one).
    pub fn is_active(self) -> bool {
        !matches!(self, LockHolder::Silent { .. })
    }
}

/// A duration in seconds as a person reads it: 45 s, 12 min, 3.5 h.
pub(crate) fn human_age(s: u64) -> String {
    match s {
        0..120 => format!("{s} s"),
        120..7200 => format!("{} min", s / 60),
        _ => format!("{:.1} h", s as f64 / 3600.0),
    }
}

fn locked_message(path: &Path, pid: u32, host: &str, since: &str, holder: LockHolder) -> String {
    let p = path.display();
    match holder {
        LockHolder::Here => {
            format!("{p}: run is being run by pid {pid} on this host (since {since})")
        }
        LockHolder::Heard { heard_s } => format!(
            "{p}: run is held by pid {pid} on host {host} since {since}, last heard from {} ago \
             (another host cannot be checked from here)",
            human_age(heard_s)
        ),
        LockHolder::Silent { heard_s } => format!(
            "{p}: run is held by pid {pid} on host {host} since {since}, silent for {} (a run \
             touches its lock every epoch); if that process is gone, delete this file",
            human_age(heard_s)
        ),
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
