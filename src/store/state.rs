//! Where a run stands ([`RunState`]), read from its manifest, its checkpoint and its lock:
//! what `grid status`, the planner and packing report and decide on.

use std::fmt;
use std::path::{Path, PathBuf};

use super::error::StoreError;
use super::layout::MANIFEST_FILE;
use super::manifest::{Manifest, RunStatus};
use super::{checkpoint, error, lock, read_json};
use crate::run::EpochRecord;

/// Where a run stands, as listings report it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunState {
    /// No directory for it.
    Missing,
    /// A live process holds its lock (or a process on another host, which cannot be checked).
    Running {
        /// Epochs persisted so far.
        epoch: u32,
        /// Epochs it will run.
        of: u32,
        /// The lock holder's pid.
        pid: u32,
        /// The lock holder's host.
        host: String,
        /// When the holder took the lock (RFC 3339, UTC).
        since: String,
        /// Seconds since the holder's last heartbeat (it touches the lock every epoch).
        heard_s: Option<u64>,
    },
    /// Stopped before the end; resumable from `resumes_from`.
    Partial {
        /// Epochs whose records are persisted.
        epoch: u32,
        /// The latest checkpoint's epoch, where a new session starts: below `epoch` when a
        /// checkpoint failed (a full disk) after its epochs' records were kept.
        resumes_from: u32,
        /// Epochs it will run.
        of: u32,
        /// The manifest says running but no live process holds the lock (it died).
        interrupted: bool,
        /// Its last session finished what it was asked for, fewer epochs than asked now: a
        /// run to extend.
        extends: bool,
    },
    /// All epochs done.
    Done {
        /// Epochs run.
        epochs: u32,
    },
    /// Stopped by an error.
    Failed {
        /// The error.
        reason: String,
        /// The epoch it happened in.
        epoch: u32,
    },
    /// Its manifest cannot be read.
    Unreadable {
        /// Why (with the path).
        problem: String,
    },
}

impl fmt::Display for RunState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunState::Missing => f.write_str("missing"),
            RunState::Running {
                epoch,
                of,
                pid,
                host,
                since,
                heard_s,
            } => {
                write!(
                    f,
                    "running at epoch {epoch} of {of} (pid {pid} on {host} since {since}"
                )?;
                if let Some(s) = heard_s {
                    write!(f, ", last heard from {} ago", error::human_age(*s))?;
                }
                f.write_str(")")
            }
            RunState::Partial {
                epoch,
                resumes_from,
                of,
                extends: true,
                ..
            } => {
                write!(f, "done to epoch {epoch}; extends to {of} ")?;
                if *resumes_from > 0 {
                    write!(f, "from its checkpoint at epoch {resumes_from}")
                } else {
                    f.write_str("by recomputing it from its start (no checkpoint kept)")
                }
            }
            RunState::Partial {
                epoch,
                resumes_from,
                of,
                interrupted,
                ..
            } => {
                write!(f, "partial at epoch {epoch} of {of}")?;
                if resumes_from < epoch {
                    write!(
                        f,
                        " (records kept; resumes from its checkpoint at epoch {resumes_from})"
                    )?;
                }
                if *interrupted {
                    f.write_str(" (interrupted)")?;
                }
                if epoch >= of {
                    // Killed between its last checkpoint and recording its final parameters.
                    f.write_str(", not finished: the next grid run finishes it")?;
                }
                Ok(())
            }
            RunState::Done { epochs } => write!(f, "done ({epochs} epochs)"),
            RunState::Failed { reason, epoch } => write!(f, "failed at epoch {epoch}: {reason}"),
            RunState::Unreadable { problem } => write!(f, "unreadable: {problem}"),
        }
    }
}

/// One run in a listing.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// The cell directory's name (the 12-character hash prefix).
    pub cell_dir: String,
    /// The seed index.
    pub seed_index: u32,
    /// The run directory.
    pub dir: PathBuf,
    /// Where it stands.
    pub state: RunState,
    /// Its manifest, when readable.
    pub manifest: Option<Manifest>,
}

/// The run in `dir` (a `<cell>/seed-<i>` folder of a store or a packed folder), with its
/// records: what `wsrl play` and `wsrl render` open a run by path with.
pub fn read_run(dir: &Path) -> Result<(RunSummary, Vec<EpochRecord>), StoreError> {
    if !dir.join(MANIFEST_FILE).is_file() {
        return Err(StoreError::Corrupt {
            path: dir.to_path_buf(),
            problem: format!(
                "no run here (no {MANIFEST_FILE}): give a run's folder, <store>/<cell>/seed-<i>"
            ),
        });
    }
    let (state, manifest) = run_state_at(dir, None);
    if let RunState::Unreadable { problem } = &state {
        return Err(StoreError::Corrupt {
            path: dir.to_path_buf(),
            problem: problem.clone(),
        });
    }
    let Some(m) = manifest else {
        return Err(StoreError::Corrupt {
            path: dir.to_path_buf(),
            problem: "its manifest does not read".into(),
        });
    };
    let path = dir.join(super::RECORDS_FILE);
    let records = if path.exists() {
        super::records::read_records(&path)?
    } else {
        Vec::new()
    };
    let cell_dir = dir
        .parent()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let summary = RunSummary {
        cell_dir,
        seed_index: m.seed_index,
        dir: dir.to_path_buf(),
        state,
        manifest: Some(m),
    };
    Ok((summary, records))
}

/// Where the run in `dir` stands against `want` epochs (`None`: its own `epochs_goal`).
pub(super) fn run_state_at(dir: &Path, want: Option<u32>) -> (RunState, Option<Manifest>) {
    let path = dir.join(MANIFEST_FILE);
    let m = match read_json::<Manifest>(&path) {
        Ok(Some(m)) => m,
        Ok(None) if !dir.exists() => return (RunState::Missing, None),
        // A directory without manifest: created, then killed before the first write.
        Ok(None) => {
            return (
                RunState::Unreadable {
                    problem: format!("{}: no manifest", dir.display()),
                },
                None,
            );
        }
        Err(e) => {
            return (
                RunState::Unreadable {
                    problem: e.to_string(),
                },
                None,
            );
        }
    };
    let of = want.unwrap_or(m.epochs_goal);
    // The checkpoint the manifest names, if its file is there: an unpacked (published) run's
    // manifest names its final checkpoint, which packing never copies.
    let resumes_from = match m.checkpoint_epoch {
        Some(e) if dir.join(checkpoint::blob_name(e)).exists() => e.min(m.epochs_done),
        _ => 0,
    };
    // Its records are final whatever it is doing now: a run that has `of` epochs is done for
    // a reader that asks for `of` (a prefix of a longer or still running run), unless `of` is
    // the goal of a session that has not finished.
    if m.is_done_at(of) {
        return (RunState::Done { epochs: of }, Some(m));
    }
    let state = match &m.status {
        // Done with fewer epochs than asked for: extendable from its final checkpoint.
        RunStatus::Done => RunState::Partial {
            epoch: m.epochs_done,
            resumes_from,
            of,
            interrupted: false,
            extends: true,
        },
        RunStatus::Failed { reason, epoch } => RunState::Failed {
            reason: reason.clone(),
            epoch: *epoch,
        },
        RunStatus::Partial => RunState::Partial {
            epoch: m.epochs_done,
            resumes_from,
            of,
            interrupted: false,
            extends: false,
        },
        RunStatus::Running => {
            let path = dir.join(lock::LOCK_FILE);
            match lock::read_lock(&path) {
                Ok(Some(l)) if lock::liveness(&l) != lock::Liveness::Dead => RunState::Running {
                    epoch: m.epochs_done,
                    of: m.epochs_goal,
                    heard_s: lock::heard_s(&path),
                    pid: l.pid,
                    host: l.host,
                    since: l.since,
                },
                _ => RunState::Partial {
                    epoch: m.epochs_done,
                    resumes_from,
                    of,
                    interrupted: true,
                    extends: false,
                },
            }
        }
    };
    (state, Some(m))
}
