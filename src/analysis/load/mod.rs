//! Store contents -> one frame: every run of the experiments' cells (ours), and, on request,
//! the original runs each cell is compared with, one row per (run, epoch).

use polars::prelude::*;

mod dataset;
mod frame;

pub(crate) use self::dataset::is_ddpg;
pub use self::dataset::{Dataset, EvalSeries, ReportCell, RunInfo, RunStatusKind, SeedKey, Source};
use self::frame::{FrameBuilder, original_run, our_run};
use super::{import, original};
use crate::spec::Experiment;
use crate::store::{ExternalRun, ExternalSource, Store, StoreError};

/// Why the data could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The shipped original runs cannot be read.
    #[error("the original runs: {0}")]
    Reference(#[from] import::ImportError),
    /// Polars failed building the frame.
    #[error("building the runs frame: {0}")]
    Frame(#[from] PolarsError),
}

fn cells_of(experiments: &[Experiment], compare: bool) -> Vec<ReportCell> {
    let mut cells: Vec<ReportCell> = Vec::new();
    for e in experiments {
        for c in &e.cells {
            let short = c.hash.short();
            // One report cell per cell and budget: a cell asked for at two budgets (two files
            // at different epochs) is shown twice, the second labelled with its epochs.
            let short = match cells
                .iter()
                .find(|rc| rc.cell == short && rc.epochs != c.epochs)
            {
                Some(_) => format!("{short}@{}", c.epochs),
                None => short,
            };
            if let Some(rc) = cells.iter_mut().find(|rc| rc.cell == short) {
                for s in &c.seeds {
                    if !rc.seeds.contains(s) {
                        rc.seeds.push(*s);
                    }
                }
                rc.seeds.sort_unstable();
                if !rc.experiments.contains(&e.name) {
                    rc.experiments.push(e.name.clone());
                }
                continue;
            }
            cells.push(ReportCell {
                cell: short,
                hash: c.hash,
                env: c.spec.env,
                arch: c.spec.arch,
                physics: c.spec.physics.tag(),
                epochs: c.epochs,
                total_steps: c.total_steps(),
                train_steps: c.spec.algorithm.updates_per_kilostep() / 20,
                algorithm: c.spec.algorithm.name(),
                seeds: c.seeds.clone(),
                experiments: vec![e.name.clone()],
                original_pool: if compare {
                    original::pool_rule(&c.spec, c.epochs)
                } else {
                    String::new()
                },
                variant: String::new(),
                variant_rank: 0,
                spec: c.spec.clone(),
            });
        }
    }
    // The paper's order: robots as Robot::ALL, architectures as Arch::ALL.
    cells.sort_by_key(|c| (c.env, c.arch, c.epochs, c.cell.clone()));
    let keys: Vec<super::variant::VariantKey> = cells
        .iter()
        .map(|c| super::variant::VariantKey {
            env: c.env,
            arch: c.arch,
            algorithm: c.algorithm,
            physics: c.physics.clone(),
            epochs: c.epochs,
            cell: c.cell.clone(),
        })
        .collect();
    for (c, (variant, rank)) in cells.iter_mut().zip(super::variant::label_variants(&keys)) {
        c.variant = variant;
        c.variant_rank = rank;
    }
    cells
}

/// The original runs: the store's imported external source `original` when there is one (an
/// import replaces the shipped copy), else the shipped [`import::REFERENCE_FILE`] found by
/// [`import::reference_path`]. The inner `Err` says, for the page, that neither is there.
fn original_runs(
    store: &Store,
) -> Result<Result<(ExternalSource, Vec<ExternalRun>), String>, LoadError> {
    if let Some(found) = store.read_external(import::ORIGINAL_SOURCE)? {
        return Ok(Ok(found));
    }
    let path = import::reference_path();
    match import::import_reference_parquet(&path) {
        Ok(imported) => Ok(Ok((imported.source(&path), imported.runs))),
        Err(import::ImportError::Io { source, .. })
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            Ok(Err(format!(
                "--compare original: no original runs: none imported into the store {}, and no \
                 shipped copy at {} (set ${} to reference/original-runs.parquet of the \
                 repository, or import with `wsrl import-baselines PATH`)",
                store.root().display(),
                path.display(),
                import::REFERENCE_ENV
            )))
        }
        Err(e) => Err(LoadError::Reference(e)),
    }
}

/// Loads every run of the experiments' cells from `store`, and with `compare_original` the
/// original runs each cell is compared with ([`original::pool`]).
pub fn load(
    experiments: &[Experiment],
    store: &Store,
    compare_original: bool,
) -> Result<Dataset, LoadError> {
    let cells = cells_of(experiments, compare_original);
    let mut fb = FrameBuilder::new();
    let mut runs = Vec::new();
    let mut warnings = Vec::new();
    for c in &cells {
        for &seed in &c.seeds {
            let info = our_run(store, c, seed, &mut fb);
            if info.status == RunStatusKind::Unreadable {
                warnings.push(format!("{}: {}", info.key.run, info.detail));
            }
            runs.push(info);
        }
    }
    let mut original_meta = None;
    if compare_original {
        match original_runs(store)? {
            Ok((meta, ext)) => {
                for c in &cells {
                    let mut pool = original::pool(&ext, &c.spec, c.epochs);
                    pool.sort_by_key(|r| (r.seed_index, r.budget_steps));
                    for r in pool {
                        runs.push(original_run(c, r, &mut fb));
                    }
                }
                original_meta = Some(meta);
            }
            Err(missing) => warnings.push(missing),
        }
    }
    Ok(Dataset {
        cells,
        runs,
        frame: fb.finish()?,
        original: original_meta,
        compare_original,
        warnings,
    })
}
