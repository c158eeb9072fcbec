//! The run store: every byte on disk under its root (see [`layout`]). Nothing else opens
//! files under `runs/`.
//!
//! A run's life: [`Store::begin_run`] takes its lock and writes its manifest;
//! [`RunHandle::load_latest_checkpoint`] resumes it (or says to start fresh);
//! [`RunHandle::save_checkpoint`] persists state, new replay transitions and the records so
//! far; [`RunHandle::finish`], [`RunHandle::fail`] or [`RunHandle::suspend`] end the session.
//! Every file is written atomically (`atomic.rs`): a crash at any point leaves the previous
//! complete state, which the next session detects and resumes from.
//!
//! A store's finished results can be packed ([`pack()`]) into a read-only folder without
//! checkpoints or replay, to commit to git; the same reader serves both.

mod atomic;
pub mod checkpoint;
pub mod error;
pub mod external;
mod filter;
pub mod layout;
pub mod lock;
pub mod manifest;
pub mod migrate;
pub mod pack;
mod pack_source;
mod packed;
pub mod policy;
pub mod prune;
pub mod records;
mod run;
mod state;
mod submission;
mod unpack;

use std::fs;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

pub use atomic::FAULT_NO_SPACE_VAR;
pub use checkpoint::{ReplayChunk, ReplayColumns};
pub use error::{StoreError, StoreWarning};
pub use external::{EXTERNAL_DIR, ExternalEpoch, ExternalRun, ExternalSource};
pub use filter::{RunFilter, RunKey, SpecRuns, runs_of as filter_runs_of};
pub use layout::{CELL_FILE, DEFAULT_ROOT, MANIFEST_FILE, RECORDS_FILE, STORE_ENV};
pub use lock::{LockInfo, RunLock};
pub use manifest::{CodeVersion, HostInfo, MANIFEST_FORMAT, Manifest, RunStatus, Session};
pub use migrate::{MigrateReport, migrate};
pub use pack::{PackOptions, PackReport, pack};
pub use packed::{PACKED_FILE, PackedMarker};
pub use policy::{POLICY_FILE, PolicyOrigin};
pub use prune::{PruneReport, prune_packed};
pub use run::RunHandle;
pub use state::{RunState, RunSummary, read_run};
pub use submission::SUBMISSIONS_DIR;
pub use unpack::unpack;

use crate::run::EpochRecord;
use crate::spec::{Cell, CellHash, CellSpec};
use error::io;

/// `cell.json`: the resolved cell, for humans and `grid status`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFile {
    /// The full hash (the directory name is its 12-character prefix).
    pub hash: CellHash,
    /// The resolved cell.
    pub cell: CellSpec,
}

/// A store rooted at a directory (created when first written to).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Store {
    root: PathBuf,
}

/// A checkpoint loaded back.
#[derive(Debug)]
pub struct Loaded<S> {
    /// Its epoch: training continues with epoch `epoch + 1`.
    pub epoch: u32,
    /// The file it came from.
    pub path: PathBuf,
    /// The trainer's state as it was saved.
    pub state: S,
    /// Records of epochs `1..=epoch`.
    pub records: Vec<EpochRecord>,
    /// The replay memory (the last `memory_limit` transitions, oldest first).
    pub replay: ReplayColumns,
}

/// What [`RunHandle::load_latest_checkpoint`] found.
#[derive(Debug)]
pub struct Resume<S> {
    /// The newest valid checkpoint, or `None`: start fresh.
    pub checkpoint: Option<Loaded<S>>,
    /// Bad checkpoints or segments that were skipped, with their paths: report them.
    pub warnings: Vec<StoreWarning>,
}

impl Store {
    /// A store rooted at `root`. A store written by a release whose cell hashes included the
    /// epochs is refused with [`StoreError::OldFormat`], which names `wsrl store migrate`:
    /// read with today's hashes, its runs would look missing and be run again.
    pub fn open(root: impl Into<PathBuf>) -> Result<Store, StoreError> {
        let root = root.into();
        if root.exists() && !root.is_dir() {
            return Err(StoreError::Invalid {
                path: root,
                problem: "store root exists and is not a directory".into(),
            });
        }
        let store = Store { root };
        store.check_current()?;
        Ok(store)
    }

    /// Refuses a store with a cell file in the old format (see [`Store::open`]).
    fn check_current(&self) -> Result<(), StoreError> {
        if !self.root.is_dir() {
            return Ok(());
        }
        for (_, path) in cell_dirs(&self.root)? {
            // Other problems are the runs' own, reported where they are read.
            if let Err(e @ StoreError::OldFormat { .. }) =
                read_json::<CellFile>(&path.join(CELL_FILE))
            {
                return Err(e);
            }
        }
        Ok(())
    }

    /// The store named by the command line's `--store`, else `$WSRL_STORE`, else `./runs`.
    pub fn open_default(cli_arg: Option<&Path>) -> Result<Store, StoreError> {
        Store::open(layout::default_root(cli_arg))
    }

    /// The root directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The directory of a cell.
    pub fn cell_dir(&self, hash: &CellHash) -> PathBuf {
        layout::cell_dir(&self.root, hash)
    }

    /// The directory of a run.
    pub fn run_dir(&self, hash: &CellHash, seed_index: u32) -> PathBuf {
        layout::run_dir(&self.root, hash, seed_index)
    }

    /// Starts a session on run `seed_index` of `cell` that takes it to `epochs`: creates its
    /// directories, writes `cell.json` if new, takes the run's lock and records the session in
    /// the manifest. `mujoco_version` is what the caller's MuJoCo reports. A run that has
    /// `epochs` already is refused ([`StoreError::AlreadyDone`]); a shorter one is extended.
    /// Every run of a packed results folder is refused ([`Store::check_writable`]).
    pub fn begin_run(
        &self,
        cell: &CellSpec,
        seed_index: u32,
        epochs: u32,
        mujoco_version: &str,
    ) -> Result<RunHandle, StoreError> {
        if epochs == 0 {
            return Err(StoreError::Invalid {
                path: self.run_dir(&cell.hash(), seed_index),
                problem: "a session must ask for at least 1 epoch".into(),
            });
        }
        self.check_writable()?;
        let hash = self.write_cell(cell)?;
        let cdir = self.cell_dir(&hash);
        let dir = cdir.join(layout::seed_dir_name(seed_index));
        atomic::ensure_dir(&dir)?;
        let lock = RunLock::acquire(&dir)?;
        atomic::remove_temps(&dir)?;

        let manifest_path = dir.join(MANIFEST_FILE);
        let now = manifest::now_rfc3339();
        let session = Session {
            started: now.clone(),
            pid: std::process::id(),
            code: CodeVersion::current(),
            host: HostInfo::current(),
            mujoco_version: mujoco_version.to_string(),
        };
        let manifest = match read_json::<Manifest>(&manifest_path)? {
            Some(mut m) => {
                if m.cell_hash != hash || m.seed_index != seed_index {
                    return Err(StoreError::Corrupt {
                        path: manifest_path,
                        problem: format!(
                            "is for cell {} seed {}, not {} seed {seed_index}",
                            m.cell_hash.short(),
                            m.seed_index,
                            hash.short()
                        ),
                    });
                }
                if m.is_done_at(epochs) {
                    return Err(StoreError::AlreadyDone {
                        path: dir,
                        epochs: m.epochs_done,
                    });
                }
                m.epochs_goal = epochs;
                m.status = RunStatus::Running;
                m.updated = now;
                m.sessions.push(session);
                m
            }
            None => Manifest {
                format: MANIFEST_FORMAT,
                cell_hash: hash,
                cell: cell.clone(),
                seed_index,
                seed: cell.seed_rule.derive(seed_index),
                status: RunStatus::Running,
                epochs_goal: epochs,
                epochs_done: 0,
                checkpoint_epoch: None,
                created: now.clone(),
                updated: now,
                sessions: vec![session],
                former_cell_hashes: Vec::new(),
                final_params: Default::default(),
            },
        };
        atomic::write_json(&manifest_path, &manifest)?;
        Ok(RunHandle::new(dir, manifest, lock))
    }

    /// Creates the cell's directory and its `cell.json` unless present (as [`Store::begin_run`]
    /// does), so that a later process can find the cell by its hash alone. Returns the hash.
    pub fn write_cell(&self, cell: &CellSpec) -> Result<CellHash, StoreError> {
        self.check_writable()?;
        let hash = cell.hash();
        let cdir = self.cell_dir(&hash);
        atomic::ensure_dir(&cdir)?;
        let cell_path = cdir.join(CELL_FILE);
        match read_json::<CellFile>(&cell_path)? {
            Some(existing) if existing.hash != hash => Err(StoreError::CellMismatch {
                path: cell_path,
                expected: hash.to_hex(),
                found: existing.hash.to_hex(),
            }),
            Some(_) => Ok(hash),
            // Two processes may both write it: same content, and each rename is atomic.
            None => atomic::write_json(
                &cell_path,
                &CellFile {
                    hash,
                    cell: cell.clone(),
                },
            )
            .map(|()| hash),
        }
    }

    /// The cell whose hash starts with `prefix` (at least the 12 hex digits of its directory
    /// name), from its `cell.json`.
    pub fn find_cell(&self, prefix: &str) -> Result<CellFile, StoreError> {
        let prefix = prefix.trim().to_ascii_lowercase();
        let invalid = |problem: String| StoreError::Invalid {
            path: self.root.clone(),
            problem,
        };
        if prefix.len() < 12 || !prefix.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(invalid(format!(
                "cell '{prefix}': expected at least 12 hex digits of a cell hash"
            )));
        }
        let path = self.root.join(&prefix[..12]).join(CELL_FILE);
        match read_json::<CellFile>(&path)? {
            Some(c) if c.hash.to_hex().starts_with(&prefix) => Ok(c),
            Some(c) => Err(StoreError::CellMismatch {
                path,
                expected: prefix,
                found: c.hash.to_hex(),
            }),
            None => Err(invalid(format!(
                "no cell {prefix} in this store ({} is missing)",
                path.display()
            ))),
        }
    }

    /// The lock of a run, if one is held (or left behind).
    pub fn read_lock(
        &self,
        hash: &CellHash,
        seed_index: u32,
    ) -> Result<Option<LockInfo>, StoreError> {
        lock::read_lock(&self.run_dir(hash, seed_index).join(lock::LOCK_FILE))
    }

    /// Removes the lock `held` of a run whose holder the caller knows to be gone (a Slurm job
    /// that no longer runs, see [`lock::break_lock`]); false if the lock changed meanwhile.
    pub fn break_lock(
        &self,
        hash: &CellHash,
        seed_index: u32,
        held: &LockInfo,
    ) -> Result<bool, StoreError> {
        self.check_writable()?;
        lock::break_lock(&self.run_dir(hash, seed_index).join(lock::LOCK_FILE), held)
    }

    /// The resolved cell stored for `hash`, if any.
    pub fn read_cell(&self, hash: &CellHash) -> Result<Option<CellFile>, StoreError> {
        read_json(&self.cell_dir(hash).join(CELL_FILE))
    }

    /// A run's manifest, if the run exists.
    pub fn read_manifest(
        &self,
        hash: &CellHash,
        seed_index: u32,
    ) -> Result<Option<Manifest>, StoreError> {
        read_json(&self.run_dir(hash, seed_index).join(MANIFEST_FILE))
    }

    /// A run's records (empty if it has none yet).
    pub fn read_records(
        &self,
        hash: &CellHash,
        seed_index: u32,
    ) -> Result<Vec<EpochRecord>, StoreError> {
        let path = self.run_dir(hash, seed_index).join(RECORDS_FILE);
        if !path.exists() {
            return Ok(Vec::new());
        }
        records::read_records(&path)
    }

    /// Where one run stands against `epochs` asked for: done when it has them (whatever it
    /// was asked for before), else how far it has got.
    pub fn run_state(&self, hash: &CellHash, seed_index: u32, epochs: u32) -> RunState {
        state::run_state_at(&self.run_dir(hash, seed_index), Some(epochs)).0
    }

    /// A run's first `epochs` records (fewer if it has fewer).
    pub fn read_records_upto(
        &self,
        hash: &CellHash,
        seed_index: u32,
        epochs: u32,
    ) -> Result<Vec<EpochRecord>, StoreError> {
        let mut r = self.read_records(hash, seed_index)?;
        r.truncate(epochs as usize);
        Ok(r)
    }

    /// Every run of `cell`, missing ones included, against the epochs the cell asks for.
    pub fn cell_runs(&self, cell: &Cell) -> Vec<RunSummary> {
        cell.seeds
            .iter()
            .map(|&i| {
                let dir = self.run_dir(&cell.hash, i);
                let (state, manifest) = state::run_state_at(&dir, Some(cell.epochs));
                RunSummary {
                    cell_dir: cell.hash.short(),
                    seed_index: i,
                    dir,
                    state,
                    manifest,
                }
            })
            .collect()
    }

    /// Stores external runs as source `source.name` (see [`external`]), replacing any
    /// earlier import of that source.
    pub fn write_external(
        &self,
        source: &ExternalSource,
        runs: &[ExternalRun],
    ) -> Result<(), StoreError> {
        self.check_writable()?;
        external::write_source(&self.root, source, runs)
    }

    /// External source `name` with its runs; `None` if it was never imported.
    pub fn read_external(
        &self,
        name: &str,
    ) -> Result<Option<(ExternalSource, Vec<ExternalRun>)>, StoreError> {
        external::read_source(&self.root, name)
    }

    /// Every run on disk, by cell directory then seed index, against the epochs each was
    /// last asked for.
    pub fn list(&self) -> Result<Vec<RunSummary>, StoreError> {
        let mut out = Vec::new();
        for (cell_dir, cpath) in cell_dirs(&self.root)? {
            let mut runs: Vec<(u32, PathBuf)> = checkpoint::list_dir(&cpath)?
                .into_iter()
                .filter_map(|(n, p)| layout::parse_seed_dir(&n).map(|i| (i, p)))
                .filter(|(_, p)| p.is_dir())
                .collect();
            runs.sort();
            for (seed_index, dir) in runs {
                let (state, manifest) = state::run_state_at(&dir, None);
                out.push(RunSummary {
                    cell_dir: cell_dir.clone(),
                    seed_index,
                    dir,
                    state,
                    manifest,
                });
            }
        }
        Ok(out)
    }
}

/// The cell directories under a store's `root`, by name: every directory but hidden ones,
/// the external sources and the Slurm submissions.
fn cell_dirs(root: &Path) -> Result<Vec<(String, PathBuf)>, StoreError> {
    let mut dirs: Vec<_> = checkpoint::list_dir(root)?
        .into_iter()
        .filter(|(name, path)| {
            path.is_dir()
                && !name.starts_with('.')
                && name != EXTERNAL_DIR
                && name != SUBMISSIONS_DIR
        })
        .collect();
    dirs.sort();
    Ok(dirs)
}

fn read_json<T: DeserializeOwned>(path: &Path) -> Result<Option<T>, StoreError> {
    let bytes = match fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(path, "read")(e)),
    };
    serde_json::from_slice(&bytes).map(Some).map_err(|source| {
        // A file of an older release says so by its version; name the command that helps.
        match serde_json::from_slice::<serde_json::Value>(&bytes)
            .ok()
            .and_then(|v| migrate::old_version(&v, path))
        {
            Some((found, root)) => StoreError::OldFormat {
                path: path.to_path_buf(),
                root,
                found,
            },
            None => StoreError::Json {
                path: path.to_path_buf(),
                source,
            },
        }
    })
}

#[cfg(test)]
mod tests;
