//! Packed results: a store's finished runs without their checkpoints and replay, in a folder
//! small enough to commit to git, which every reader opens as it opens a store
//! ([`Store::open`]; `wsrl report`, `audit`, `diff`, `grid status`).
//!
//! ```text
//! results/<name>/                      a packed folder (`wsrl store pack runs results/<name>`)
//!   PACKED.json                        the marker: format, when and by what code, counts
//!   <12-hex cell hash>/
//!     cell.json                        copied byte for byte
//!     seed-<i>/
//!       manifest.json                  copied byte for byte (fingerprints, sessions, code)
//!       records.parquet                copied byte for byte
//!   external/<source>/                 only with `--external`: copied byte for byte
//!     records.parquet, source.json
//! ```
//!
//! What is packed: every run whose manifest says done and whose records hold all its epochs.
//! Partial, running, failed and unreadable runs are left out and counted in the
//! [`PackReport`], so packing a store whose grid is still running packs what is finished;
//! pack again later to add the rest. Locks, checkpoints, replay segments, temporary files and
//! Slurm submissions are never copied.
//!
//! `PACKED.json` makes the folder read-only: [`Store::check_writable`] refuses every write
//! (`begin_run`, `write_cell`, `write_external`, submissions, lock breaking) with
//! [`StoreError::ReadOnly`]. Only [`pack`] writes into it, and only adds:
//!
//! - a run not yet there is added;
//! - a run there whose `records.parquet` is byte-identical is left as it is;
//! - a run there whose records are a prefix of the store's (the store's run was extended
//!   since) is replaced by it and counted as extended;
//! - a run there whose records differ otherwise is a [`StoreError::Conflict`] naming it, and
//!   nothing is changed, unless [`PackOptions::replace`] is set;
//! - runs in the folder that the store no longer has are kept.
//!
//! External sources (the imported original runs, 3.2 MB) are copied only when asked
//! ([`PackOptions::external`]): the original runs ship with the repository in `reference/`,
//! and `--compare original` reads that copy when a store has none. When copied, they follow
//! the same rule, compared by their `records.parquet`.
//!
//! Crash safety: everything is planned (and conflicts refused) before the first write. Each
//! run is written into a temporary directory beside its final place (`.seed-<i>.<host>.<pid>.
//! <n>.tmp`), every file atomically, and the directory is then renamed into place, so a run
//! appears whole or not at all; a replaced run is moved aside first. A new folder gets its
//! marker before anything else (so it is read-only, and recognised as packed, from the start)
//! and every pack rewrites the marker last, with the counts of what is on disk. A killed pack
//! leaves at most temporary files and directories, which readers never look at and the next
//! pack removes. A pack that changes nothing leaves the marker as it was, so re-packing a
//! store whose runs are all there already changes no byte of the folder. One pack at a time:
//! a pack holds a `lock` at the folder's root while it writes (a run's lock, [`RunLock`],
//! taken over when its process is gone), removed when it ends.
//!
//! [`unpack`] goes the other way: it copies a packed folder's runs into a store, where
//! `grid status` counts them done for as many epochs as they hold. Asking for more extends
//! them, from scratch (a packed run has no checkpoint; the recomputed epochs are checked
//! against the unpacked records bit for bit). Packing that store again finds the same bytes
//! or an extension, so published results, new seeds run beside them, and a fresh pack compose.
//!
//! Here: the plan and the writes of a pack. The folder's marker and census are in
//! [`super::packed`], the reading and checking of what is copied in `pack_source`, the
//! atomic install of a run's directory in `atomic`.

use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::atomic::{self, TMP_SUFFIX};
use super::error::{StoreError, io};
use super::external::{EXTERNAL_RECORDS_FILE, EXTERNAL_SOURCE_FILE, source_dir};
use super::filter::{RunFilter, SpecRuns};
use super::layout::{self, CELL_FILE, MANIFEST_FILE, RECORDS_FILE};
use super::lock::RunLock;
use super::manifest::{CodeVersion, now_rfc3339};
pub use super::pack_source::LeftOut;
use super::pack_source::{Action, collect_externals, collect_runs, external_action, read_bytes};
use super::packed::{Census, PACKED_FILE, PackEntry, census, external_names, new_marker};
use super::policy::POLICY_FILE;
use super::{CellFile, Store, checkpoint, records};
use crate::run::EpochRecord;

/// How to pack.
#[derive(Clone, Debug, Default)]
pub struct PackOptions {
    /// Keep only runs every filter accepts (none: every done run).
    pub only: Vec<RunFilter>,
    /// Keep only the runs these experiments plan (none: runs of any experiment).
    pub spec_runs: Option<SpecRuns>,
    /// Overwrite runs (and external sources) already in the folder whose records differ,
    /// instead of refusing.
    pub replace: bool,
    /// Also copy the store's external sources (the imported original runs, 3.2 MB). Left
    /// out by default: `--compare original` reads the copy shipped in `reference/` when a
    /// store has none.
    pub external: bool,
}

/// What a pack or unpack did, and what the destination holds afterwards.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct PackReport {
    /// The folder read.
    pub from: PathBuf,
    /// The folder written.
    pub into: PathBuf,
    /// Runs added (`<cell>/seed-<i>`).
    pub added: Vec<String>,
    /// Runs replaced.
    pub replaced: Vec<String>,
    /// Runs there that the store's run extends (their records a prefix of its), replaced by it.
    pub extended: Vec<String>,
    /// Runs already there with byte-identical records, left as they were.
    pub unchanged: Vec<String>,
    /// Runs already there with the same records, given the policy file they lacked.
    pub policies_added: Vec<String>,
    /// Runs written (added, replaced, extended) without a policy file: done before runs kept
    /// one, without a final checkpoint to take it from, or of an algorithm that exports none.
    pub without_policy: Vec<String>,
    /// Runs of the source not packed (not done, or unreadable).
    pub left_out: Vec<LeftOut>,
    /// Done runs the `--spec` and `--only` filters kept out.
    pub filtered: usize,
    /// External sources added or replaced.
    pub external_written: Vec<String>,
    /// External sources already there, byte-identical.
    pub external_unchanged: Vec<String>,
    /// External sources of the source store not copied (pack without `external`).
    pub external_left_out: Vec<String>,
    /// Cells in the destination afterwards.
    pub cells: usize,
    /// Done runs in the destination afterwards.
    pub runs: usize,
    /// Bytes of the destination's run files (cell.json, manifests, records).
    pub run_bytes: u64,
    /// Bytes of the destination's external sources.
    pub external_bytes: u64,
    /// Bytes of every file in the destination.
    pub total_bytes: u64,
    /// Whether `PACKED.json` was (re)written (pack only).
    pub marker_written: bool,
}

impl PackReport {
    /// A report of nothing done yet: what was left out is known before anything is written,
    /// the totals are filled in at the end.
    pub(super) fn started(
        from: &Path,
        into: &Path,
        left_out: Vec<LeftOut>,
        filtered: usize,
        external_left_out: Vec<String>,
    ) -> PackReport {
        PackReport {
            from: from.to_path_buf(),
            into: into.to_path_buf(),
            added: Vec::new(),
            replaced: Vec::new(),
            extended: Vec::new(),
            unchanged: Vec::new(),
            policies_added: Vec::new(),
            without_policy: Vec::new(),
            left_out,
            filtered,
            external_written: Vec::new(),
            external_unchanged: Vec::new(),
            external_left_out,
            cells: 0,
            runs: 0,
            run_bytes: 0,
            external_bytes: 0,
            total_bytes: 0,
            marker_written: false,
        }
    }

    /// Bytes per run (cell.json, manifest and records), 0 without runs.
    pub fn bytes_per_run(&self) -> u64 {
        self.run_bytes.checked_div(self.runs as u64).unwrap_or(0)
    }
}

/// Whether the records in `theirs_bytes` are a strict prefix of `ours`, result for result.
fn is_prefix_of(theirs_bytes: &[u8], path: &Path, ours: &[EpochRecord]) -> bool {
    records::decode_records(theirs_bytes, path)
        .is_ok_and(|theirs| theirs.len() < ours.len() && records::is_prefix(&theirs, ours))
}

/// How the records of a run differ, for a conflict message.
pub(super) fn records_difference(ours: &[EpochRecord], theirs_bytes: &[u8], path: &Path) -> String {
    let Ok(theirs) = records::decode_records(theirs_bytes, path) else {
        return "the records there cannot be read".into();
    };
    if ours.len() != theirs.len() {
        return format!("{} epochs there, {} in the store", theirs.len(), ours.len());
    }
    match ours.iter().zip(&theirs).find(|(a, b)| !a.same_result(b)) {
        Some((a, _)) => format!("records differ from epoch {} on", a.epoch),
        None => "records differ in wall-clock times only (another run of the same code)".into(),
    }
}

/// Absolute form of `p` with symlinks resolved as far as it exists.
fn resolved(p: &Path) -> PathBuf {
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    };
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = existing.canonicalize() {
            let mut out = c;
            for part in rest.iter().rev() {
                out.push(part);
            }
            return out;
        }
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                existing = parent;
            }
            _ => return abs,
        }
    }
}

pub(super) fn check_apart(from: &Path, into: &Path) -> Result<(), StoreError> {
    let (a, b) = (resolved(from), resolved(into));
    if a.starts_with(&b) || b.starts_with(&a) {
        return Err(StoreError::Invalid {
            path: into.to_path_buf(),
            problem: format!(
                "is {} {}: pack into a folder apart from the store",
                if a == b {
                    "the same folder as"
                } else {
                    "nested with"
                },
                from.display()
            ),
        });
    }
    Ok(())
}

pub(super) fn conflict_error(into: &Path, conflicts: &[String], what: &str) -> StoreError {
    let shown: Vec<&str> = conflicts.iter().take(20).map(String::as_str).collect();
    let more = conflicts.len().saturating_sub(shown.len());
    StoreError::Conflict {
        path: into.to_path_buf(),
        problem: format!(
            "{} {} already there with other results; nothing was changed ({what}):\n  {}{}",
            conflicts.len(),
            if conflicts.len() == 1 {
                "entry is"
            } else {
                "entries are"
            },
            shown.join("\n  "),
            if more > 0 {
                format!("\n  ... and {more} more")
            } else {
                String::new()
            }
        ),
    }
}

/// Removes the temporary files and directories interrupted packs left in `dir`'s tree.
fn remove_temp_entries(dir: &Path) -> Result<(), StoreError> {
    for (name, path) in checkpoint::list_dir(dir)? {
        let meta = fs::symlink_metadata(&path).map_err(io(&path, "stat"))?;
        if name.starts_with('.') && name.ends_with(TMP_SUFFIX) {
            if meta.is_dir() {
                fs::remove_dir_all(&path).map_err(io(&path, "remove directory"))?;
                atomic::sync_dir(dir)?;
            } else {
                atomic::remove(&path)?;
            }
        } else if meta.is_dir() {
            remove_temp_entries(&path)?;
        }
    }
    Ok(())
}

/// Writes `files` into a fresh temporary directory beside `target`, then puts it in
/// `target`'s place (moving an existing `target` aside first and deleting it after).
fn install_dir(target: &Path, files: &[(&str, &[u8])]) -> Result<(), StoreError> {
    let parent = target
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    atomic::ensure_dir(&parent)?;
    let staged = atomic::temp_path(target);
    fs::create_dir(&staged).map_err(io(&staged, "create directory"))?;
    let result = (|| {
        for (name, bytes) in files {
            atomic::write_bytes(&staged.join(name), bytes)?;
        }
        let aside = if target.exists() {
            let aside = atomic::temp_path(target);
            fs::rename(target, &aside).map_err(io(target, "rename"))?;
            Some(aside)
        } else {
            None
        };
        fs::rename(&staged, target).map_err(io(target, "rename"))?;
        atomic::sync_dir(&parent)?;
        if let Some(aside) = aside {
            fs::remove_dir_all(&aside).map_err(io(&aside, "remove directory"))?;
            atomic::sync_dir(&parent)?;
        }
        Ok(())
    })();
    if result.is_err() && staged.exists() {
        let _ = fs::remove_dir_all(&staged);
    }
    result
}

/// Packs the done runs of `src` (and, with [`PackOptions::external`], its external sources)
/// into the packed folder `into`, creating it if needed (see the module documentation).
pub fn pack(src: &Store, into: &Path, opts: &PackOptions) -> Result<PackReport, StoreError> {
    if !src.root().is_dir() {
        return Err(StoreError::Invalid {
            path: src.root().to_path_buf(),
            problem: "no such store".into(),
        });
    }
    check_apart(src.root(), into)?;
    let dst = Store::open(into)?;
    let fresh = if !into.exists() {
        true
    } else if dst.is_packed() {
        false
    } else if checkpoint::list_dir(into)?.is_empty() {
        true
    } else {
        return Err(StoreError::Invalid {
            path: into.to_path_buf(),
            problem: format!(
                "exists and is not a packed results folder (no {PACKED_FILE}); pack into a new \
                 or empty folder, or into one made by `wsrl store pack`"
            ),
        });
    };

    // Read everything first: nothing is written before every run is checked.
    let (runs, left_out, filtered) = collect_runs(src, &opts.only, opts.spec_runs.as_ref())?;
    let (externals, external_left_out) = if opts.external {
        (collect_externals(src.root())?, Vec::new())
    } else {
        (Vec::new(), external_names(src.root())?)
    };

    // One pack at a time into a folder (the lock is not part of the results: removed on drop).
    let mut lock = None;
    let mut marker = None;
    if !fresh {
        lock = Some(RunLock::acquire(into)?);
        marker = dst.packed_marker()?;
    }

    // Plan against what the folder holds.
    let mut conflicts = Vec::new();
    let mut actions = Vec::with_capacity(runs.len());
    for r in &runs {
        let dir = into.join(&r.hash_short);
        let cell_path = dir.join(CELL_FILE);
        if let Some(b) = read_bytes(&cell_path)? {
            let there: CellFile =
                serde_json::from_slice(&b).map_err(|source| StoreError::Json {
                    path: cell_path.clone(),
                    source,
                })?;
            let ours: CellFile =
                serde_json::from_slice(&r.cell_bytes).map_err(|source| StoreError::Json {
                    path: src.root().join(&r.hash_short).join(CELL_FILE),
                    source,
                })?;
            if there.hash != ours.hash {
                return Err(StoreError::CellMismatch {
                    path: cell_path,
                    expected: ours.hash.to_hex(),
                    found: there.hash.to_hex(),
                });
            }
        }
        let run_dir = dir.join(layout::seed_dir_name(r.seed_index));
        let action = if !run_dir.join(MANIFEST_FILE).exists() {
            Action::Add
        } else {
            let path = run_dir.join(RECORDS_FILE);
            let policy_there = run_dir.join(POLICY_FILE).exists();
            match read_bytes(&path)? {
                Some(b) if b == r.records_bytes && (policy_there || r.policy_bytes.is_none()) => {
                    Action::Unchanged
                }
                Some(b) if b == r.records_bytes => Action::AddPolicy,
                Some(b) if is_prefix_of(&b, &path, &r.records) => Action::Extend,
                Some(b) => {
                    conflicts.push(format!(
                        "{}: {}",
                        r.name,
                        records_difference(&r.records, &b, &path)
                    ));
                    Action::Replace
                }
                None => {
                    conflicts.push(format!("{}: no records there", r.name));
                    Action::Replace
                }
            }
        };
        actions.push(action);
    }
    let mut ext_actions = Vec::with_capacity(externals.len());
    for e in &externals {
        let action = external_action(&source_dir(into, &e.name), e)?;
        if action == Action::Replace {
            conflicts.push(format!("external source `{}`: its records differ", e.name));
        }
        ext_actions.push(action);
    }
    if !conflicts.is_empty() && !opts.replace {
        return Err(conflict_error(
            into,
            &conflicts,
            "pack with --replace to overwrite them with the store's",
        ));
    }

    // Write: the marker first if the folder is new, then each run whole, the marker last.
    if lock.is_none() {
        atomic::ensure_dir(into)?;
        lock = Some(RunLock::acquire(into)?);
        if dst.is_packed() {
            return Err(StoreError::Conflict {
                path: into.to_path_buf(),
                problem: "another pack wrote into this folder meanwhile; nothing was changed, \
                          pack again"
                    .into(),
            });
        }
        let empty = Census {
            cells: 0,
            runs: 0,
            external: Vec::new(),
            run_bytes: 0,
            external_bytes: 0,
            total_bytes: 0,
        };
        atomic::write_json(&into.join(PACKED_FILE), &new_marker(&empty, Vec::new()))?;
    }
    remove_temp_entries(into)?;

    let mut report = PackReport::started(src.root(), into, left_out, filtered, external_left_out);
    for (r, action) in runs.iter().zip(&actions) {
        if *action == Action::Unchanged {
            report.unchanged.push(r.name.clone());
            continue;
        }
        let cdir = into.join(&r.hash_short);
        atomic::ensure_dir(&cdir)?;
        let cell_path = cdir.join(CELL_FILE);
        if !cell_path.exists() {
            atomic::write_bytes(&cell_path, &r.cell_bytes)?;
        }
        // Records first, manifest second: even inside the staged directory, a manifest
        // never exists without its records.
        let mut files: Vec<(&str, &[u8])> = Vec::with_capacity(3);
        if let Some(p) = &r.policy_bytes {
            files.push((POLICY_FILE, p));
        }
        files.push((RECORDS_FILE, &r.records_bytes));
        files.push((MANIFEST_FILE, &r.manifest_bytes));
        install_dir(&cdir.join(layout::seed_dir_name(r.seed_index)), &files)?;
        if r.policy_bytes.is_none() {
            report.without_policy.push(r.name.clone());
        }
        match action {
            Action::Add => report.added.push(r.name.clone()),
            Action::Extend => report.extended.push(r.name.clone()),
            Action::AddPolicy => report.policies_added.push(r.name.clone()),
            _ => report.replaced.push(r.name.clone()),
        }
    }
    for (e, action) in externals.iter().zip(&ext_actions) {
        if *action == Action::Unchanged {
            report.external_unchanged.push(e.name.clone());
            continue;
        }
        install_dir(
            &source_dir(into, &e.name),
            &[
                (EXTERNAL_RECORDS_FILE, &e.records_bytes),
                (EXTERNAL_SOURCE_FILE, &e.source_bytes),
            ],
        )?;
        report.external_written.push(e.name.clone());
    }

    let mut c = census(&dst)?;
    let marker_bytes = |root: &Path| fs::metadata(root.join(PACKED_FILE)).map_or(0, |m| m.len());
    c.total_bytes = c.total_bytes.saturating_sub(marker_bytes(into));
    let changed = !report.added.is_empty()
        || !report.replaced.is_empty()
        || !report.extended.is_empty()
        || !report.external_written.is_empty();
    let stale = marker.as_ref().is_none_or(|m| {
        (m.cells, m.runs, &m.external, m.bytes) != (c.cells, c.runs, &c.external, c.total_bytes)
    });
    if changed || stale {
        let mut history = marker.map(|m| m.history).unwrap_or_default();
        if changed {
            history.push(PackEntry {
                packed: now_rfc3339(),
                from: src.root().display().to_string(),
                code: CodeVersion::current(),
                only: opts
                    .spec_runs
                    .iter()
                    .flat_map(|r| r.labels().iter().cloned())
                    .chain(opts.only.iter().map(ToString::to_string))
                    .collect(),
                added: report.added.len(),
                replaced: report.replaced.len(),
                extended: report.extended.len(),
                unchanged: report.unchanged.len(),
                left_out: report.left_out.len(),
                external: report.external_written.clone(),
            });
        }
        atomic::write_json(&into.join(PACKED_FILE), &new_marker(&c, history))?;
        report.marker_written = true;
    }
    drop(lock);
    report.cells = c.cells;
    report.runs = c.runs;
    report.run_bytes = c.run_bytes;
    report.external_bytes = c.external_bytes;
    report.total_bytes = c.total_bytes + marker_bytes(into);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_or_equal_folders_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("runs");
        fs::create_dir(&a).unwrap();
        assert!(check_apart(&a, &a).is_err());
        assert!(check_apart(&a, &a.join("x/y")).is_err());
        assert!(check_apart(&a.join("x"), &a).is_err());
        assert!(check_apart(&a, &d.path().join("results/x")).is_ok());
        assert!(check_apart(&a, &d.path().join("runs2")).is_ok());
    }
}
