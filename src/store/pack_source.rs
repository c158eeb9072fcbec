//! What a pack (or unpack) copies, read and checked before anything is written: the done,
//! whole runs of the source store that pass the filters, and its complete external sources.
//! What is copied is what was checked: every file is read once, parsed from those bytes, and
//! those bytes are written.

use std::fs;
use std::path::Path;

use serde::Serialize;

use super::error::{StoreError, io};
use super::external::{EXTERNAL_RECORDS_FILE, EXTERNAL_SOURCE_FILE};
use super::filter::{RunFilter, SpecRuns};
use super::layout::{self, CELL_FILE, MANIFEST_FILE, RECORDS_FILE};
use super::manifest::{Manifest, RunStatus};
use super::policy::POLICY_FILE;
use super::{CellFile, EXTERNAL_DIR, RunState, Store, checkpoint, records};
use crate::run::EpochRecord;

/// A run of the store that was not packed, and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct LeftOut {
    /// `<cell>/seed-<i>`.
    pub run: String,
    /// Where it stands (`partial at epoch 3 of 10`, `failed at ...`, `unreadable: ...`).
    pub state: String,
}

/// A done run read from the source: the bytes that will be copied, checked.
pub(super) struct SourceRun {
    pub(super) name: String,
    pub(super) hash_short: String,
    pub(super) seed_index: u32,
    pub(super) cell_bytes: Vec<u8>,
    pub(super) manifest_bytes: Vec<u8>,
    pub(super) records_bytes: Vec<u8>,
    pub(super) records: Vec<EpochRecord>,
    /// `policy.safetensors`, if the run has one (checked to decode).
    pub(super) policy_bytes: Option<Vec<u8>>,
}

/// An external source read from the source store.
pub(super) struct SourceExternal {
    pub(super) name: String,
    pub(super) records_bytes: Vec<u8>,
    pub(super) source_bytes: Vec<u8>,
}

/// What a pack or unpack does with one run or external source.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Action {
    Add,
    Replace,
    /// The folder's run is a prefix of the store's, which extended it: replaced, no conflict.
    Extend,
    /// The same records there, without the policy file the store's run now has: it is added.
    AddPolicy,
    Unchanged,
}

/// What copying external source `e` into `dir` would do: add it (none there), nothing (the
/// same records there), or replace other records (a conflict unless asked for).
pub(super) fn external_action(dir: &Path, e: &SourceExternal) -> Result<Action, StoreError> {
    Ok(if !dir.join(EXTERNAL_SOURCE_FILE).exists() {
        Action::Add
    } else if read_bytes(&dir.join(EXTERNAL_RECORDS_FILE))?.as_deref() == Some(&e.records_bytes[..])
    {
        Action::Unchanged
    } else {
        Action::Replace
    })
}

/// The bytes of `path`, `None` if there is no such file.
pub(super) fn read_bytes(path: &Path) -> Result<Option<Vec<u8>>, StoreError> {
    match fs::read(path) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(io(path, "read")(e)),
    }
}

/// `<cell>/seed-<i>`: how a pack names a run.
pub(super) fn run_name(hash_short: &str, seed_index: u32) -> String {
    format!("{hash_short}/{}", layout::seed_dir_name(seed_index))
}

/// Reads one listed run of `src` if it is done and whole; otherwise why not.
fn read_done_run(src: &Store, dir: &Path, m: &Manifest) -> Result<SourceRun, String> {
    let manifest_path = dir.join(MANIFEST_FILE);
    let manifest_bytes = read_bytes(&manifest_path)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("{}: vanished", manifest_path.display()))?;
    // What is copied is what is checked: parse these very bytes.
    let parsed: Manifest = serde_json::from_slice(&manifest_bytes)
        .map_err(|e| format!("{}: invalid JSON: {e}", manifest_path.display()))?;
    if parsed.status != RunStatus::Done {
        return Err(format!("no longer done ({:?})", parsed.status));
    }
    if parsed.cell_hash != m.cell_hash || parsed.seed_index != m.seed_index {
        return Err(format!("{}: changed while read", manifest_path.display()));
    }
    let records_path = dir.join(RECORDS_FILE);
    let records_bytes = read_bytes(&records_path)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("done, but {} is missing", records_path.display()))?;
    let records =
        records::decode_records(&records_bytes, &records_path).map_err(|e| e.to_string())?;
    if records.len() != parsed.epochs_goal as usize || parsed.epochs_done != parsed.epochs_goal {
        return Err(format!(
            "done, but {} holds {} of {} epochs",
            records_path.display(),
            records.len(),
            parsed.epochs_goal
        ));
    }
    let hash_short = parsed.cell_hash.short();
    let cell_path = src.cell_dir(&parsed.cell_hash).join(CELL_FILE);
    let cell_bytes = match read_bytes(&cell_path).map_err(|e| e.to_string())? {
        Some(b) => {
            let c: CellFile = serde_json::from_slice(&b)
                .map_err(|e| format!("{}: invalid JSON: {e}", cell_path.display()))?;
            if c.hash != parsed.cell_hash {
                return Err(format!(
                    "{} holds cell {}, the run's manifest {}",
                    cell_path.display(),
                    c.hash.to_hex(),
                    parsed.cell_hash.to_hex()
                ));
            }
            b
        }
        // begin_run always writes it; should it be gone, the manifest holds the same cell.
        None => {
            let mut b = serde_json::to_vec_pretty(&CellFile {
                hash: parsed.cell_hash,
                cell: parsed.cell.clone(),
            })
            .map_err(|e| e.to_string())?;
            b.push(b'\n');
            b
        }
    };
    let policy_path = dir.join(POLICY_FILE);
    let policy_bytes = read_bytes(&policy_path).map_err(|e| e.to_string())?;
    if let Some(b) = &policy_bytes {
        super::policy::decode(b).map_err(|e| format!("{}: {e}", policy_path.display()))?;
    }
    Ok(SourceRun {
        name: run_name(&hash_short, parsed.seed_index),
        hash_short,
        seed_index: parsed.seed_index,
        cell_bytes,
        manifest_bytes,
        records_bytes,
        records,
        policy_bytes,
    })
}

/// The done runs of `src` that pass `only` (and are `spec_runs`, if given), the runs left
/// out, and how many were filtered.
pub(super) fn collect_runs(
    src: &Store,
    only: &[RunFilter],
    spec_runs: Option<&SpecRuns>,
) -> Result<(Vec<SourceRun>, Vec<LeftOut>, usize), StoreError> {
    let mut runs = Vec::new();
    let mut left_out = Vec::new();
    let mut filtered = 0;
    for s in src.list()? {
        let name = run_name(&s.cell_dir, s.seed_index);
        let Some(m) = &s.manifest else {
            left_out.push(LeftOut {
                run: name,
                state: s.state.to_string(),
            });
            continue;
        };
        if !only.iter().all(|f| f.matches(m)) || spec_runs.is_some_and(|r| !r.contains(m)) {
            if matches!(s.state, RunState::Done { .. }) {
                filtered += 1;
            }
            continue;
        }
        if !matches!(s.state, RunState::Done { .. }) {
            left_out.push(LeftOut {
                run: name,
                state: s.state.to_string(),
            });
            continue;
        }
        // Done to fewer epochs than the spec's profile asks (say, a 100-epoch run unpacked
        // into the store of its 1000-epoch extension): not a result of that profile yet.
        if let (RunState::Done { epochs }, Some(wanted)) =
            (&s.state, spec_runs.and_then(|r| r.epochs(m)))
            && *epochs < wanted
        {
            left_out.push(LeftOut {
                run: name,
                state: format!("done to {epochs} of the spec's {wanted} epochs"),
            });
            continue;
        }
        match read_done_run(src, &s.dir, m) {
            Ok(r) => runs.push(r),
            Err(problem) => left_out.push(LeftOut {
                run: name,
                state: format!("unreadable: {problem}"),
            }),
        }
    }
    Ok((runs, left_out, filtered))
}

/// Every complete external source of `root` (a `source.json` marks a complete import).
pub(super) fn collect_externals(root: &Path) -> Result<Vec<SourceExternal>, StoreError> {
    let mut out = Vec::new();
    let mut dirs = checkpoint::list_dir(&root.join(EXTERNAL_DIR))?;
    dirs.sort();
    for (name, dir) in dirs {
        if name.starts_with('.') || !dir.is_dir() {
            continue;
        }
        let Some(source_bytes) = read_bytes(&dir.join(EXTERNAL_SOURCE_FILE))? else {
            continue; // an interrupted import: not a source
        };
        let records_path = dir.join(EXTERNAL_RECORDS_FILE);
        let records_bytes = read_bytes(&records_path)?.ok_or_else(|| StoreError::Corrupt {
            path: records_path.clone(),
            problem: "missing, though source.json is there".into(),
        })?;
        // Check that it reads (both files, their schema) before copying it.
        super::external::read_source(root, &name)?;
        out.push(SourceExternal {
            name,
            records_bytes,
            source_bytes,
        });
    }
    Ok(out)
}
