//! Unpacking: a packed results folder's runs copied into a store as done runs, so that
//! `grid status` counts them and `grid run` skips them (see [`super::pack`] for the format).

use super::atomic;
use super::error::StoreError;
use super::external::{EXTERNAL_RECORDS_FILE, EXTERNAL_SOURCE_FILE, source_dir};
use super::layout::{self, CELL_FILE, MANIFEST_FILE, RECORDS_FILE};
use super::lock::RunLock;
use super::pack::{PackReport, check_apart, conflict_error, records_difference};
use super::pack_source::{Action, collect_externals, collect_runs, external_action, read_bytes};
use super::packed::{PACKED_FILE, census};
use super::policy::POLICY_FILE;
use super::{CellFile, RunState, Store};

/// Copies the runs (and external sources) of the packed folder `from` into the store `into`,
/// as done runs: `grid status` counts them done, `grid run` skips them. A run the store has
/// already is left as it is when its records are byte-identical; otherwise (other records,
/// or a partial, running or failed run of its own) nothing is copied at all and the
/// conflicts are named: the store's own runs are never overwritten.
pub fn unpack(from: &Store, into: &Store) -> Result<PackReport, StoreError> {
    if !from.is_packed() {
        return Err(StoreError::Invalid {
            path: from.root().to_path_buf(),
            problem: format!(
                "is not a packed results folder (no {PACKED_FILE}); `wsrl store unpack` reads \
                 what `wsrl store pack` wrote"
            ),
        });
    }
    into.check_writable()?;
    check_apart(from.root(), into.root())?;
    let (runs, left_out, filtered) = collect_runs(from, &[], None)?;
    let externals = collect_externals(from.root())?;

    let mut conflicts = Vec::new();
    let mut actions = Vec::with_capacity(runs.len());
    for r in &runs {
        let run_dir = into
            .root()
            .join(&r.hash_short)
            .join(layout::seed_dir_name(r.seed_index));
        let path = run_dir.join(RECORDS_FILE);
        let action = if !run_dir.join(MANIFEST_FILE).exists() {
            Action::Add
        } else {
            let state = super::state::run_state_at(&run_dir, Some(r.records.len() as u32)).0;
            match (&state, read_bytes(&path)?) {
                (RunState::Done { .. }, Some(b)) if b == r.records_bytes => Action::Unchanged,
                (RunState::Done { .. }, Some(b)) => {
                    conflicts.push(format!(
                        "{}: {}",
                        r.name,
                        records_difference(&r.records, &b, &path)
                    ));
                    Action::Replace
                }
                (state, _) => {
                    conflicts.push(format!("{}: the store's run is {state}", r.name));
                    Action::Replace
                }
            }
        };
        actions.push(action);
    }
    let mut ext_actions = Vec::with_capacity(externals.len());
    for e in &externals {
        let action = external_action(&source_dir(into.root(), &e.name), e)?;
        if action == Action::Replace {
            conflicts.push(format!(
                "external source `{}`: the store has another import of it",
                e.name
            ));
        }
        ext_actions.push(action);
    }
    if !conflicts.is_empty() {
        return Err(conflict_error(
            into.root(),
            &conflicts,
            "the store's own runs are never overwritten; remove them first to take the packed ones",
        ));
    }

    let mut report = PackReport::started(from.root(), into.root(), left_out, filtered, Vec::new());
    for (r, action) in runs.iter().zip(&actions) {
        if *action == Action::Unchanged {
            report.unchanged.push(r.name.clone());
            continue;
        }
        let cell: CellFile =
            serde_json::from_slice(&r.cell_bytes).map_err(|source| StoreError::Json {
                path: from.root().join(&r.hash_short).join(CELL_FILE),
                source,
            })?;
        into.write_cell(&cell.cell)?;
        let dir = into.run_dir(&cell.hash, r.seed_index);
        atomic::ensure_dir(&dir)?;
        // The run's own lock, as a session of it would take: no grid run starts it meanwhile.
        let _lock = RunLock::acquire(&dir)?;
        if dir.join(MANIFEST_FILE).exists() {
            return Err(StoreError::Conflict {
                path: dir,
                problem: "the run appeared while unpacking; nothing more was copied".into(),
            });
        }
        atomic::remove_temps(&dir)?;
        // The manifest last: the run counts as done only once its records are there.
        if let Some(p) = &r.policy_bytes {
            atomic::write_bytes(&dir.join(POLICY_FILE), p)?;
        }
        atomic::write_bytes(&dir.join(RECORDS_FILE), &r.records_bytes)?;
        atomic::write_bytes(&dir.join(MANIFEST_FILE), &r.manifest_bytes)?;
        report.added.push(r.name.clone());
    }
    for (e, action) in externals.iter().zip(&ext_actions) {
        if *action == Action::Unchanged {
            report.external_unchanged.push(e.name.clone());
            continue;
        }
        let dir = source_dir(into.root(), &e.name);
        atomic::ensure_dir(&dir)?;
        // source.json last: it marks a complete import.
        atomic::write_bytes(&dir.join(EXTERNAL_RECORDS_FILE), &e.records_bytes)?;
        atomic::write_bytes(&dir.join(EXTERNAL_SOURCE_FILE), &e.source_bytes)?;
        report.external_written.push(e.name.clone());
    }
    let c = census(into)?;
    report.cells = c.cells;
    report.runs = c.runs;
    report.run_bytes = c.run_bytes;
    report.external_bytes = c.external_bytes;
    report.total_bytes = c.total_bytes;
    Ok(report)
}
