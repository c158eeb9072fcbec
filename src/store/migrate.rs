//! `wsrl store migrate`: renames the cells of a store or packed results folder written when a
//! cell's identity included its epochs (cell schema 1, manifest format 1) to today's identity,
//! which leaves them out (see `spec::CellSpec`). Nothing is recomputed: each cell gets its new
//! hash and directory, each manifest its new form (`epochs_goal` = the old cell's epochs, the
//! old hash kept in `former_cell_hashes`, so the run's checkpoints stay valid).
//!
//! Two old cells that differ only in their epochs (a `quick` and a `paper` run of the same
//! cell) become one. Where both hold the same seed, the longer run is kept if the shorter's
//! records are its prefix, result for result (they are, the algorithm never reading its
//! budget), and the shorter is dropped; otherwise that is a conflict.
//!
//! Everything is planned, and conflicts refused, before the first write. Each run is then
//! rewritten in place and renamed into its new cell directory, so a killed migration leaves
//! runs that are each whole, in their old or new place, and running it again finishes the
//! job. A run held by a live process is refused: stop it first. One migration or pack at a
//! time: the root's `lock` is held while it writes.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use super::error::{StoreError, io};
use super::layout::{self, CELL_FILE, MANIFEST_FILE, RECORDS_FILE};
use super::lock::{self, RunLock};
use super::manifest::{MANIFEST_FORMAT, Manifest};
use super::{CellFile, atomic, checkpoint, records};
use crate::spec::{CELL_SCHEMA_VERSION, CellHash, CellSpec, canonical_json};

/// The format of manifests, and schema of cells, that identified cells with their epochs.
const EPOCHS_IN_IDENTITY: u32 = 1;

/// What a migration did (or, dry, would do).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct MigrateReport {
    /// The folder migrated.
    pub root: PathBuf,
    /// Old cell directory -> new one, with the runs it moved.
    pub renamed: Vec<(String, String, usize)>,
    /// Runs dropped because a longer run of the same new cell and seed holds their records
    /// as its prefix (`<old cell>/seed-<i> (N epochs) in <new cell>/seed-<i> (M epochs)`).
    pub merged: Vec<String>,
    /// Cells already in today's form.
    pub current: usize,
    /// Whether anything was written.
    pub written: bool,
}

/// If `v` (the JSON of the file at `path`) is a manifest or cell file of the format that
/// identified cells with their epochs: that version and the root of its store.
pub(crate) fn old_version(v: &Value, path: &Path) -> Option<(u32, PathBuf)> {
    let up = |n: usize| path.ancestors().nth(n).map(Path::to_path_buf);
    if v.get("cell_hash").is_some() && v.get("format")?.as_u64()? == u64::from(EPOCHS_IN_IDENTITY) {
        return Some((EPOCHS_IN_IDENTITY, up(3)?));
    }
    let schema = v.get("cell")?.get("schema")?.as_u64()?;
    (v.get("hash").is_some() && schema == u64::from(EPOCHS_IN_IDENTITY))
        .then(|| Some((EPOCHS_IN_IDENTITY, up(2)?)))
        .flatten()
}

/// A resolved cell's JSON in the old form -> today's cell, its hash, and the old epochs.
/// `None` for epochs when it is in today's form already.
fn convert_cell(cell: &Value, path: &Path) -> Result<(CellSpec, Option<u32>), StoreError> {
    let corrupt = |problem: String| StoreError::Corrupt {
        path: path.to_path_buf(),
        problem,
    };
    let schema = cell.get("schema").and_then(Value::as_u64);
    let mut cell = cell.clone();
    let epochs = match schema {
        Some(s) if s == u64::from(CELL_SCHEMA_VERSION) => None,
        Some(s) if s == u64::from(EPOCHS_IN_IDENTITY) => {
            let obj = cell
                .as_object_mut()
                .ok_or_else(|| corrupt("the cell is not a JSON object".into()))?;
            let e = obj
                .remove("epochs")
                .and_then(|e| e.as_u64())
                .and_then(|e| u32::try_from(e).ok())
                .ok_or_else(|| corrupt("a schema-1 cell without a valid `epochs`".into()))?;
            obj.insert("schema".into(), Value::from(CELL_SCHEMA_VERSION));
            Some(e)
        }
        other => {
            return Err(corrupt(format!(
                "cell schema {other:?}: this wsrl knows {EPOCHS_IN_IDENTITY} and \
                 {CELL_SCHEMA_VERSION}"
            )));
        }
    };
    let spec: CellSpec = serde_json::from_value(cell)
        .map_err(|e| corrupt(format!("the cell does not read as a resolved cell: {e}")))?;
    Ok((spec, epochs))
}

/// A `cell.json` in either form -> today's.
fn read_cell_file(path: &Path) -> Result<CellFile, StoreError> {
    let v = read_value(path)?;
    let corrupt = |problem: String| StoreError::Corrupt {
        path: path.to_path_buf(),
        problem,
    };
    let cell = v.get("cell").ok_or_else(|| corrupt("no `cell`".into()))?;
    let (spec, old_epochs) = convert_cell(cell, path)?;
    if old_epochs.is_some() {
        // The old hash was of the old form: check it, so that nothing else is renamed.
        let named: CellHash = serde_json::from_value(v["hash"].clone())
            .map_err(|e| corrupt(format!("`hash`: {e}")))?;
        let canonical = canonical_json(cell).map_err(|e| corrupt(e.to_string()))?;
        if CellHash::of_canonical(&canonical) != named {
            return Err(corrupt(format!(
                "its cell does not hash to {} as the old rule hashes it",
                named.short()
            )));
        }
    }
    Ok(CellFile {
        hash: spec.hash(),
        cell: spec,
    })
}

/// A manifest in either form -> today's, and whether it changed.
fn read_manifest(path: &Path) -> Result<(Manifest, bool), StoreError> {
    let mut v = read_value(path)?;
    let corrupt = |problem: String| StoreError::Corrupt {
        path: path.to_path_buf(),
        problem,
    };
    let format = v.get("format").and_then(Value::as_u64);
    if format == Some(u64::from(MANIFEST_FORMAT)) {
        let m = serde_json::from_value(v).map_err(|e| corrupt(e.to_string()))?;
        return Ok((m, false));
    }
    if format != Some(u64::from(EPOCHS_IN_IDENTITY)) {
        return Err(corrupt(format!(
            "manifest format {format:?}: this wsrl knows {EPOCHS_IN_IDENTITY} and \
             {MANIFEST_FORMAT}"
        )));
    }
    let (spec, epochs) = convert_cell(&v["cell"], path)?;
    let epochs = epochs.ok_or_else(|| corrupt("a format-1 manifest of a schema-2 cell".into()))?;
    let old = v["cell_hash"].clone();
    let obj = v
        .as_object_mut()
        .ok_or_else(|| corrupt("not a JSON object".into()))?;
    obj.insert("format".into(), Value::from(MANIFEST_FORMAT));
    obj.insert("cell_hash".into(), Value::from(spec.hash().to_hex()));
    obj.insert(
        "cell".into(),
        serde_json::to_value(&spec).map_err(|e| corrupt(e.to_string()))?,
    );
    obj.insert("epochs_goal".into(), Value::from(epochs));
    obj.insert("former_cell_hashes".into(), Value::Array(vec![old]));
    let m = serde_json::from_value(v).map_err(|e| corrupt(e.to_string()))?;
    Ok((m, true))
}

fn read_value(path: &Path) -> Result<Value, StoreError> {
    let bytes = fs::read(path).map_err(io(path, "read"))?;
    serde_json::from_slice(&bytes).map_err(|source| StoreError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// One run found, in its old (or already new) place.
struct Found {
    cell_dir: String,
    dir: PathBuf,
    manifest: Manifest,
    rewrite: bool,
}

/// Every run of one new cell, by seed index, and where its cell file comes from.
#[derive(Default)]
struct NewCell {
    file: Option<CellFile>,
    sources: Vec<String>,
    runs: BTreeMap<u32, Vec<Found>>,
}

/// Refuses a run whose lock a live process holds.
fn check_not_running(dir: &Path) -> Result<(), StoreError> {
    let path = dir.join(lock::LOCK_FILE);
    if let Some(l) = lock::read_lock(&path)?
        && lock::liveness(&l) != lock::Liveness::Dead
    {
        return Err(StoreError::Invalid {
            path,
            problem: format!(
                "held by pid {} on {} since {}: stop it before migrating the store",
                l.pid, l.host, l.since
            ),
        });
    }
    Ok(())
}

/// Migrates the store or packed folder at `root` (see the module doc); with `dry`, only
/// plans. Refuses, writing nothing, when a run is held or two runs of one new cell and seed
/// are not prefixes of each other.
pub fn migrate(root: &Path, dry: bool) -> Result<MigrateReport, StoreError> {
    if !root.is_dir() {
        return Err(StoreError::Invalid {
            path: root.to_path_buf(),
            problem: "not a directory".into(),
        });
    }
    let _lock = if dry {
        None
    } else {
        Some(RunLock::acquire(root)?)
    };
    let mut report = MigrateReport {
        root: root.to_path_buf(),
        ..Default::default()
    };
    let mut cells: BTreeMap<CellHash, NewCell> = BTreeMap::new();
    for (name, path) in super::cell_dirs(root)? {
        if !path.join(CELL_FILE).exists() {
            continue;
        }
        let file = read_cell_file(&path.join(CELL_FILE))?;
        let new = cells.entry(file.hash).or_default();
        new.sources.push(name.clone());
        let mut seeds = checkpoint::list_dir(&path)?;
        seeds.sort();
        for (seed_name, dir) in seeds {
            let Some(seed) = layout::parse_seed_dir(&seed_name) else {
                continue;
            };
            if !dir.join(MANIFEST_FILE).exists() {
                continue;
            }
            let (manifest, rewrite) = read_manifest(&dir.join(MANIFEST_FILE))?;
            if manifest.cell_hash != file.hash {
                return Err(StoreError::Corrupt {
                    path: dir.join(MANIFEST_FILE),
                    problem: format!(
                        "is of cell {}, its cell directory of {}",
                        manifest.cell_hash.short(),
                        file.hash.short()
                    ),
                });
            }
            if rewrite || name != file.hash.short() {
                check_not_running(&dir)?;
            }
            new.runs.entry(seed).or_default().push(Found {
                cell_dir: name.clone(),
                dir,
                manifest,
                rewrite,
            });
        }
        if new.file.is_none() {
            new.file = Some(file);
        }
    }

    // Plan: per new cell and seed, the run kept; the others must be its prefix.
    let mut conflicts = Vec::new();
    // (new cell, seed) -> the run kept and the runs dropped, as indices into its `Found`s.
    let mut plan: BTreeMap<(CellHash, u32), (usize, Vec<usize>)> = BTreeMap::new();
    for (hash, new) in &cells {
        for (seed, found) in &new.runs {
            let keep = (0..found.len())
                .max_by_key(|&i| {
                    (
                        found[i].manifest.epochs_done,
                        found[i].cell_dir == hash.short(),
                    )
                })
                .unwrap_or(0);
            let mut drop = Vec::new();
            if found.len() > 1 {
                let longest = records::read_records(&found[keep].dir.join(RECORDS_FILE))?;
                for (i, f) in found.iter().enumerate().filter(|(i, _)| *i != keep) {
                    let shorter = match f.dir.join(RECORDS_FILE).exists() {
                        true => records::read_records(&f.dir.join(RECORDS_FILE))?,
                        false => Vec::new(),
                    };
                    let prefix = records::is_prefix(&shorter, &longest);
                    let (a, b) = (&f.cell_dir, &found[keep].cell_dir);
                    let what = format!(
                        "{a}/seed-{seed} ({} epochs) in {b}/seed-{seed} ({} epochs)",
                        shorter.len(),
                        longest.len()
                    );
                    if prefix {
                        report.merged.push(what);
                        drop.push(i);
                    } else {
                        conflicts.push(format!("{what}: not its prefix"));
                    }
                }
            }
            plan.insert((*hash, *seed), (keep, drop));
        }
    }
    if !conflicts.is_empty() {
        return Err(StoreError::Conflict {
            path: root.to_path_buf(),
            problem: format!(
                "nothing migrated: {}; these runs of one cell and seed hold different results \
                 (move one of each pair out of the store, then migrate again)",
                conflicts.join("; ")
            ),
        });
    }
    for (hash, new) in &cells {
        let short = hash.short();
        for src in new.sources.iter().filter(|s| **s != short) {
            let moved = new
                .runs
                .values()
                .flatten()
                .filter(|f| &f.cell_dir == src)
                .count();
            report.renamed.push((src.clone(), short.clone(), moved));
        }
        let untouched = new.sources.iter().all(|s| *s == short)
            && new.runs.values().flatten().all(|f| !f.rewrite);
        if untouched {
            report.current += 1;
        }
    }
    let rewrites = cells
        .values()
        .flat_map(|c| c.runs.values().flatten())
        .any(|f| f.rewrite);
    if dry || report.renamed.is_empty() && !rewrites {
        return Ok(report);
    }

    // Write: per new cell its cell file, then each run rewritten in place and renamed into
    // the new cell directory.
    for (hash, new) in cells.iter().filter(|(_, c)| !c.runs.is_empty()) {
        let target = layout::cell_dir(root, hash);
        atomic::ensure_dir(&target)?;
        let cell_path = target.join(CELL_FILE);
        let current = super::read_json::<CellFile>(&cell_path).ok().flatten();
        if current.is_none_or(|c| c.hash != *hash)
            && let Some(file) = &new.file
        {
            atomic::write_json(&cell_path, file)?;
        }
        for (seed, found) in &new.runs {
            let (keep, drop) = &plan[&(*hash, *seed)];
            for &i in drop {
                remove_tree(&found[i].dir)?;
            }
            let k = &found[*keep];
            if k.rewrite {
                atomic::write_json(&k.dir.join(MANIFEST_FILE), &k.manifest)?;
            }
            let dest = target.join(layout::seed_dir_name(*seed));
            if k.dir != dest {
                fs::rename(&k.dir, &dest).map_err(io(&dest, "rename"))?;
                atomic::sync_dir(&target)?;
            }
        }
    }
    // Old cell directories left with no runs go.
    for (hash, new) in &cells {
        for src in new.sources.iter().filter(|s| **s != hash.short()) {
            let dir = root.join(src);
            let runs_left = checkpoint::list_dir(&dir)?
                .iter()
                .any(|(n, _)| layout::parse_seed_dir(n).is_some());
            if !runs_left {
                remove_tree(&dir)?;
            }
        }
    }
    atomic::sync_dir(root)?;
    if root.join(super::PACKED_FILE).exists() {
        let moved = report.renamed.iter().map(|(_, _, n)| n).sum();
        super::packed::remark_after_migration(root, moved)?;
    }
    report.written = true;
    Ok(report)
}

fn remove_tree(dir: &Path) -> Result<(), StoreError> {
    match fs::remove_dir_all(dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io(dir, "remove")(e)),
    }
}
