//! The packed results folder itself: its marker (`PACKED.json`, which makes it read-only),
//! the census of what it holds, and the history of the packs that wrote it. What goes into
//! the folder, and how, is [`super::pack`]'s.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::atomic;
use super::error::{StoreError, io};
use super::external::EXTERNAL_SOURCE_FILE;
use super::manifest::{CodeVersion, now_rfc3339};
use super::{EXTERNAL_DIR, RunState, Store, checkpoint};

/// The marker file at the root of a packed folder.
pub const PACKED_FILE: &str = "PACKED.json";
/// Version of the [`PackedMarker`] format.
pub const PACKED_FORMAT: u32 = 1;

const ABOUT: &str = "Results packed by `wsrl store pack`: the manifests and per-epoch records of \
finished runs, without checkpoints or replay. Read-only: `wsrl report`, `audit`, `diff` and \
`grid status` read it as a store (--store THIS_FOLDER); to add runs, run them into a store and \
`wsrl store pack` that store into this folder again.";

/// `PACKED.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackedMarker {
    /// [`PACKED_FORMAT`].
    pub format: u32,
    /// What the folder is, in words.
    pub about: String,
    /// When it was last packed into (RFC 3339, UTC).
    pub packed: String,
    /// The code of that pack.
    pub code: CodeVersion,
    /// Cells in the folder.
    pub cells: usize,
    /// Runs in the folder.
    pub runs: usize,
    /// External sources in the folder, by name.
    pub external: Vec<String>,
    /// Bytes of every file in the folder but this one.
    pub bytes: u64,
    /// Every pack that changed the folder, the first first.
    pub history: Vec<PackEntry>,
}

/// One pack into a folder.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackEntry {
    /// When (RFC 3339, UTC).
    pub packed: String,
    /// The store packed, as given.
    pub from: String,
    /// The code that packed it.
    pub code: CodeVersion,
    /// The `--spec` (as `spec=<file>@<profile>`) and `--only` filters, as given.
    pub only: Vec<String>,
    /// Runs added.
    pub added: usize,
    /// Runs replaced (`--replace`).
    pub replaced: usize,
    /// Runs extended (the store's run longer, the folder's a prefix of it).
    #[serde(default)]
    pub extended: usize,
    /// Runs already there, byte-identical.
    pub unchanged: usize,
    /// Runs of the store left out because they are not done (or cannot be read).
    pub left_out: usize,
    /// External sources added or replaced.
    pub external: Vec<String>,
}

impl Store {
    /// Whether the root holds a `PACKED.json` (a packed results folder).
    pub fn is_packed(&self) -> bool {
        self.root.join(PACKED_FILE).exists()
    }

    /// `Err(StoreError::ReadOnly)` for a packed results folder; every write of the store
    /// calls this first.
    pub fn check_writable(&self) -> Result<(), StoreError> {
        if self.is_packed() {
            Err(StoreError::ReadOnly {
                path: self.root.clone(),
            })
        } else {
            Ok(())
        }
    }

    /// The marker of a packed folder; `None` if this is not one.
    pub fn packed_marker(&self) -> Result<Option<PackedMarker>, StoreError> {
        let path = self.root.join(PACKED_FILE);
        let Some(m) = super::read_json::<PackedMarker>(&path).map_err(|e| match e {
            StoreError::Json { path, source } => StoreError::Corrupt {
                path,
                problem: format!(
                    "not a PACKED.json this wsrl reads (format {PACKED_FORMAT}): {source}"
                ),
            },
            e => e,
        })?
        else {
            return Ok(None);
        };
        if m.format != PACKED_FORMAT {
            return Err(StoreError::Corrupt {
                path,
                problem: format!("format {}, this wsrl reads {PACKED_FORMAT}", m.format),
            });
        }
        Ok(Some(m))
    }
}

/// Names of the complete external sources of `root`, sorted.
pub(super) fn external_names(root: &Path) -> Result<Vec<String>, StoreError> {
    let mut names: Vec<String> = checkpoint::list_dir(&root.join(EXTERNAL_DIR))?
        .into_iter()
        .filter(|(n, p)| !n.starts_with('.') && p.join(EXTERNAL_SOURCE_FILE).is_file())
        .map(|(n, _)| n)
        .collect();
    names.sort();
    Ok(names)
}

/// Bytes of every file under `dir` (symlinks not followed).
fn tree_bytes(dir: &Path) -> Result<u64, StoreError> {
    let mut total = 0;
    for (_, path) in checkpoint::list_dir(dir)? {
        let meta = fs::symlink_metadata(&path).map_err(io(&path, "stat"))?;
        if meta.is_dir() {
            total += tree_bytes(&path)?;
        } else {
            total += meta.len();
        }
    }
    Ok(total)
}

/// What a folder holds.
pub(super) struct Census {
    pub(super) cells: usize,
    pub(super) runs: usize,
    pub(super) external: Vec<String>,
    pub(super) run_bytes: u64,
    pub(super) external_bytes: u64,
    pub(super) total_bytes: u64,
}

/// What `store` holds on disk, for its marker and a pack's report.
pub(super) fn census(store: &Store) -> Result<Census, StoreError> {
    let list = store.list()?;
    let mut cells: Vec<&str> = list
        .iter()
        .filter(|s| matches!(s.state, RunState::Done { .. }))
        .map(|s| s.cell_dir.as_str())
        .collect();
    let runs = cells.len();
    cells.dedup();
    let (mut run_bytes, mut external_bytes, mut total_bytes) = (0, 0, 0);
    for (name, path) in checkpoint::list_dir(store.root())? {
        // A pack's own lock is not part of the results.
        if name == super::lock::LOCK_FILE {
            continue;
        }
        let meta = fs::symlink_metadata(&path).map_err(io(&path, "stat"))?;
        let bytes = if meta.is_dir() {
            tree_bytes(&path)?
        } else {
            meta.len()
        };
        total_bytes += bytes;
        if name == EXTERNAL_DIR {
            external_bytes += bytes;
        } else if meta.is_dir() && !name.starts_with('.') && name != super::SUBMISSIONS_DIR {
            run_bytes += bytes;
        }
    }
    let external = external_names(store.root())?;
    Ok(Census {
        cells: cells.len(),
        runs,
        external,
        run_bytes,
        external_bytes,
        total_bytes,
    })
}

/// A marker for a folder holding `census`, after the packs of `history`.
pub(super) fn new_marker(census: &Census, history: Vec<PackEntry>) -> PackedMarker {
    PackedMarker {
        format: PACKED_FORMAT,
        about: ABOUT.to_string(),
        packed: now_rfc3339(),
        code: CodeVersion::current(),
        cells: census.cells,
        runs: census.runs,
        external: census.external.clone(),
        bytes: census.total_bytes,
        history,
    }
}

/// Rewrites the marker of the packed folder `root` after `wsrl store migrate` renamed its
/// cells: the counts of what is now on disk, and an entry in its history saying so.
pub(crate) fn remark_after_migration(root: &Path, moved: usize) -> Result<(), StoreError> {
    let path = root.join(PACKED_FILE);
    let Some(marker) = super::read_json::<PackedMarker>(&path)? else {
        return Ok(());
    };
    let store = Store::open(root)?;
    let mut c = census(&store)?;
    c.total_bytes = c
        .total_bytes
        .saturating_sub(fs::metadata(&path).map_or(0, |m| m.len()));
    let mut history = marker.history;
    history.push(PackEntry {
        packed: now_rfc3339(),
        from: "wsrl store migrate: cells renamed to identities without their epochs".into(),
        code: CodeVersion::current(),
        only: Vec::new(),
        added: 0,
        replaced: 0,
        extended: 0,
        unchanged: moved,
        left_out: 0,
        external: Vec::new(),
    });
    atomic::write_json(&path, &new_marker(&c, history))
}
