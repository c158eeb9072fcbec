//! `wsrl store prune STORE --packed-in DIR`: the disk a done run holds only to be extended
//! from where it ended (its final checkpoint and replay segments: about 0.9 GB for an Ant run
//! of 1M steps, 3.1 GB for Humanoid), given back once the run is safely packed.
//!
//! A run is pruned only if it is done, not locked by a running process, and DIR holds the
//! same run with byte-identical records (and its policy file, where the store has one), so
//! nothing the results rest on can be lost. Its manifest, records and policy stay: it still
//! counts as done, reports and packs as before, and `grid run` extends it by recomputing
//! from its start (to the same bits) instead of from the checkpoint.

use std::fs;
use std::path::Path;

use serde::Serialize;

use super::checkpoint::{is_segment_name, list_dir, parse_blob_name};
use super::layout::{RECORDS_FILE, seed_dir_name};
use super::pack_source::read_bytes as read;
use super::{POLICY_FILE, RunLock, RunState, Store, StoreError, atomic};

/// What [`prune_packed`] did (or, dry, would do), run by run (`<cell>/seed-<i>`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct PruneReport {
    /// Runs whose checkpoints and segments were (or would be) deleted, with the bytes.
    pub pruned: Vec<(String, u64)>,
    /// Done runs the packed folder does not hold, or holds with other records or without
    /// their policy: left as they are, with the reason.
    pub kept: Vec<(String, String)>,
    /// Bytes freed (or that would be).
    pub freed_bytes: u64,
}

/// Deletes the checkpoint blobs and replay segments of every done run of `store` that the
/// packed folder `packed` holds with identical records (see the module doc). Runs without
/// any are skipped silently; `dry_run` deletes nothing and reports what it would.
pub fn prune_packed(
    store: &Store,
    packed: &Path,
    dry_run: bool,
) -> Result<PruneReport, StoreError> {
    let dst = Store::open(packed)?;
    if !dst.is_packed() {
        return Err(StoreError::Invalid {
            path: packed.to_path_buf(),
            problem: "not a packed results folder (made by `wsrl store pack`): only runs \
                      safely packed are pruned"
                .into(),
        });
    }
    if store.is_packed() {
        return Err(StoreError::Invalid {
            path: store.root().to_path_buf(),
            problem: "is a packed folder: it holds no checkpoints to prune".into(),
        });
    }
    let mut out = PruneReport::default();
    for run in store.list()? {
        if !matches!(run.state, RunState::Done { .. }) {
            continue;
        }
        let files: Vec<_> = list_dir(&run.dir)?
            .into_iter()
            .filter(|(name, _)| parse_blob_name(name).is_some() || is_segment_name(name))
            .collect();
        if files.is_empty() {
            continue;
        }
        let name = format!("{}/{}", run.cell_dir, seed_dir_name(run.seed_index));
        let there = packed
            .join(&run.cell_dir)
            .join(seed_dir_name(run.seed_index));
        if let Some(why) = not_packed(&run.dir, &there)? {
            out.kept.push((name, why));
            continue;
        }
        // A process extending the run holds its lock; leave the run to it.
        let lock = match RunLock::acquire(&run.dir) {
            Ok(lock) => lock,
            Err(StoreError::Locked { pid, host, .. }) => {
                out.kept
                    .push((name, format!("locked by pid {pid} on {host}")));
                continue;
            }
            Err(e) => return Err(e),
        };
        let mut bytes = 0;
        for (_, path) in &files {
            bytes += fs::metadata(path).map(|m| m.len()).unwrap_or(0);
            if !dry_run {
                atomic::remove(path)?;
            }
        }
        drop(lock);
        out.freed_bytes += bytes;
        out.pruned.push((name, bytes));
    }
    Ok(out)
}

/// Why the run at `ours` is not safely packed at `there` (None: it is).
fn not_packed(ours: &Path, there: &Path) -> Result<Option<String>, StoreError> {
    let records = read(&ours.join(RECORDS_FILE))?;
    match read(&there.join(RECORDS_FILE))? {
        None => return Ok(Some("not in the packed folder".into())),
        Some(b) if Some(&b) != records.as_ref() => {
            return Ok(Some(
                "its records there differ (pack it first: `wsrl store pack`)".into(),
            ));
        }
        Some(_) => {}
    }
    let policy = read(&ours.join(POLICY_FILE))?;
    if policy.is_some() && read(&there.join(POLICY_FILE))? != policy {
        return Ok(Some(
            "its policy file is not there (pack it again to add it)".into(),
        ));
    }
    Ok(None)
}
