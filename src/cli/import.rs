//! `wsrl import-baselines [PATH]`: the original authors' runs into the store, as the external
//! source `original` (by default from the shipped `reference/original-runs.parquet`), and
//! `wsrl import-baselines --write-reference OUT CSV`: that shipped file made from the flat CSV.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;

use super::CliError;
use crate::analysis::import::{FlatTable, ORIGINAL_SOURCE, import_path, reference_path};
use crate::store::Store;

/// Arguments of `wsrl import-baselines`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// A folder tree of `<signature>__seed_<i>/progress.csv` run directories (OpenAI-baselines
    /// logs, as in the original repository's `results/`), the flat `original-runs.csv`, or its
    /// Parquet form (default: the shipped reference/original-runs.parquet, or $WSRL_REFERENCE).
    pub path: Option<PathBuf>,
    /// Instead of importing: convert the flat CSV at PATH into the Parquet file OUT (the
    /// shipped reference/original-runs.parquet is made so), then read OUT back and check it
    /// holds the CSV's rows exactly.
    #[arg(long, value_name = "OUT")]
    pub write_reference: Option<PathBuf>,
    /// Store root (default: $WSRL_STORE or runs/).
    #[arg(long, env = "WSRL_STORE")]
    pub store: Option<PathBuf>,
    /// One JSON document (the stored source.json and the runs per group) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `wsrl import-baselines`.
pub fn run(args: ImportArgs) -> Result<i32, CliError> {
    if let Some(out) = &args.write_reference {
        let Some(csv) = &args.path else {
            return Err(CliError::bad_input(
                "--write-reference OUT needs the flat CSV to convert (PATH)",
            ));
        };
        return write_reference(csv, out, args.json);
    }
    let path = args.path.clone().unwrap_or_else(reference_path);
    // A packed results folder is read-only: say so before reading anything (exit 2).
    let store = Store::open_default(args.store.as_deref()).map_err(CliError::bad_input)?;
    store.check_writable().map_err(CliError::bad_input)?;
    let imported = import_path(&path).map_err(CliError::bad_input)?;
    if imported.runs.is_empty() {
        return Err(CliError::bad_input(format!(
            "{}: no runs with any epoch in it",
            path.display()
        )));
    }
    let source = imported.source(&path);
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
        path.display(),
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

/// `--write-reference OUT CSV`: the CSV's rows into OUT, checked by reading OUT back.
fn write_reference(csv: &Path, out: &Path, json: bool) -> Result<i32, CliError> {
    let (table, csv_blake3) = FlatTable::read_csv(csv).map_err(CliError::bad_input)?;
    if table.is_empty() {
        return Err(CliError::bad_input(format!("{}: no rows", csv.display())));
    }
    let runs = table
        .runs(csv, |i| format!("line {}", i + 2))
        .map_err(CliError::bad_input)?;
    table.write_parquet(out).map_err(CliError::other)?;
    let (back, out_blake3) = FlatTable::read_parquet(out).map_err(CliError::other)?;
    if let Some(d) = table.first_difference(&back) {
        return Err(CliError::other(format!(
            "{}: does not read back as {}: {d}",
            out.display(),
            csv.display()
        )));
    }
    let bytes = std::fs::metadata(out).map_err(CliError::other)?.len();
    if json {
        let doc = serde_json::json!({
            "csv": csv.display().to_string(), "csv_blake3": csv_blake3,
            "out": out.display().to_string(), "out_blake3": out_blake3, "out_bytes": bytes,
            "rows": table.len(), "runs": runs.len(), "identical": true,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(CliError::other)?
        );
        return Ok(0);
    }
    println!(
        "wrote {} ({bytes} bytes, BLAKE3 {out_blake3}): {} rows, {} runs from {} (BLAKE3 {csv_blake3}); read back, every value identical",
        out.display(),
        table.len(),
        runs.len(),
        csv.display()
    );
    Ok(0)
}
