//! `wsrl import-baselines PATH`: the original authors' runs into the store, as the external
//! source `original`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Args;

use super::CliError;
use crate::analysis::import::{ORIGINAL_SOURCE, import_path};
use crate::store::Store;

/// Arguments of `wsrl import-baselines`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// A folder tree of `<signature>__seed_<i>/progress.csv` run directories (OpenAI-baselines
    /// logs, as in the original repository's `results/`), or the flat `original-runs.csv`.
    pub path: PathBuf,
    /// Store root (default: $WSRL_STORE or runs/).
    #[arg(long, env = "WSRL_STORE")]
    pub store: Option<PathBuf>,
    /// One JSON document (the stored source.json and the runs per group) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `wsrl import-baselines`.
pub fn run(args: ImportArgs) -> Result<i32, CliError> {
    let imported = import_path(&args.path).map_err(CliError::bad_input)?;
    if imported.runs.is_empty() {
        return Err(CliError::bad_input(format!(
            "{}: no runs with any epoch in it",
            args.path.display()
        )));
    }
    let store = Store::open_default(args.store.as_deref()).map_err(CliError::bad_input)?;
    let source = imported.source(&args.path);
    store
        .write_external(&source, &imported.runs)
        .map_err(CliError::other)?;
    // (env, budget, train steps, arch) -> seeds
    let mut groups: BTreeMap<(String, u64, u32, String), Vec<u32>> = BTreeMap::new();
    for r in &imported.runs {
        groups
            .entry((
                r.env.id().to_string(),
                r.budget_steps,
                r.train_steps,
                r.arch.id().to_string(),
            ))
            .or_default()
            .push(r.seed_index);
    }
    if args.json {
        let groups: Vec<_> = groups
            .iter()
            .map(|((env, budget, train, arch), seeds)| {
                serde_json::json!({"env": env, "budget_steps": budget, "train_steps": train, "arch": arch, "seeds": seeds})
            })
            .collect();
        let doc = serde_json::json!({"source": source, "groups": groups});
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(CliError::other)?
        );
        return Ok(0);
    }
    println!(
        "imported {} runs ({} epochs) from {} as external source `{ORIGINAL_SOURCE}` in {}",
        source.runs,
        source.epochs,
        args.path.display(),
        store.root().display()
    );
    for ((env, budget, train, arch), seeds) in &groups {
        println!(
            "  {env:<15} {:>3}M steps  {train:>3} train steps  {arch:<36} seeds {seeds:?}",
            budget / 1_000_000
        );
    }
    for s in &source.skipped {
        println!("  skipped: {s}");
    }
    Ok(0)
}
