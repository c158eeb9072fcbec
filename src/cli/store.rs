//! `wsrl store pack|unpack|migrate|prune`: a store's finished results as a read-only folder
//! to commit, and back (the rules are in `store/pack.rs`); an older release's store renamed
//! to today's cell identities (`store/migrate.rs`); the disk of packed runs given back
//! (`store/prune.rs`).

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::CliError;
use crate::store::{self, PackOptions, PackReport, RunFilter, SpecRuns, Store, StoreError};

/// `wsrl store ...`
#[derive(Debug, Subcommand)]
pub enum StoreCmd {
    /// Copy the done runs of STORE (manifests, records, cell files) into DIR, a read-only
    /// results folder without checkpoints or replay, to commit. Packing into an existing
    /// packed DIR adds to it.
    Pack(PackArgs),
    /// Copy the runs of a packed DIR into STORE, where `grid status` counts them done and
    /// `grid run` skips them.
    Unpack(UnpackArgs),
    /// Rename the cells of a store or packed folder written by a release whose cell hashes
    /// included the epochs (before runs could be extended) to today's hashes. Nothing is
    /// recomputed; runs of one cell at two budgets merge when one is the other's prefix.
    Migrate(MigrateArgs),
    /// Give back the disk of done runs that are safely packed: delete the final checkpoint
    /// and replay segments of each done run of STORE that DIR holds with the same records
    /// (and policy). Manifests, records and policies stay; such a run still extends, by
    /// recomputing from its start to the same bits.
    Prune(PruneArgs),
}

/// Arguments of `wsrl store prune`.
#[derive(Debug, Args)]
pub struct PruneArgs {
    /// The store whose done runs' checkpoints are deleted.
    pub store: PathBuf,
    /// The packed folder that must hold each pruned run with identical records.
    #[arg(long, value_name = "DIR")]
    pub packed_in: PathBuf,
    /// Show what would be deleted, delete nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// One JSON document instead of the text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `wsrl store migrate`.
#[derive(Debug, Args)]
pub struct MigrateArgs {
    /// The store or packed results folder, migrated in place.
    pub dir: PathBuf,
    /// Show what would be renamed and merged, write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// One JSON document instead of the text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `wsrl store pack`.
#[derive(Debug, Args)]
pub struct PackArgs {
    /// The store to read (left as it is).
    pub store: PathBuf,
    /// The packed folder: new, empty, or made by an earlier `wsrl store pack`.
    pub dir: PathBuf,
    /// Keep only runs matching KEY=VALUE (env, arch, seed, cell; a seed may be a range: seed=3..10); repeatable, all must match.
    #[arg(long = "only", value_name = "KEY=VALUE")]
    pub only: Vec<RunFilter>,
    /// Keep only the runs this experiment plans (its cells and seeds at `--profile`), so a
    /// store shared by several experiments packs one of them; repeatable (any may plan it).
    #[arg(long = "spec", value_name = "FILE")]
    pub specs: Vec<PathBuf>,
    /// The profile of the `--spec` files (default: each file's).
    #[arg(long, requires = "specs")]
    pub profile: Option<String>,
    /// Overwrite runs already in DIR whose records differ from the store's (default: refuse,
    /// and change nothing).
    #[arg(long)]
    pub replace: bool,
    /// Also pack the store's external sources (the imported original runs, 3.2 MB; without
    /// them `--compare original` reads the shipped reference/original-runs.parquet).
    #[arg(long)]
    pub external: bool,
    /// One JSON document instead of the text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `wsrl store unpack`.
#[derive(Debug, Args)]
pub struct UnpackArgs {
    /// The packed folder to read.
    pub dir: PathBuf,
    /// The store to copy its runs into (created if missing).
    pub store: PathBuf,
    /// One JSON document instead of the text.
    #[arg(long)]
    pub json: bool,
}

/// Exit 2 for what the user can fix by other arguments (a read-only or conflicting
/// destination, a path that is not a store), 1 for failures of the machine (I/O).
fn store_error(e: StoreError) -> CliError {
    match e {
        StoreError::ReadOnly { .. }
        | StoreError::Conflict { .. }
        | StoreError::Invalid { .. }
        | StoreError::CellMismatch { .. }
        | StoreError::Corrupt { .. }
        | StoreError::OldFormat { .. }
        | StoreError::Locked { .. } => CliError::bad_input(e),
        e => CliError::other(e),
    }
}

/// `1.2 KB`, `3.4 MB`.
pub fn human_bytes(n: u64) -> String {
    let n = n as f64;
    if n < 1e3 {
        format!("{n} B")
    } else if n < 1e6 {
        format!("{:.1} KB", n / 1e3)
    } else if n < 1e9 {
        format!("{:.1} MB", n / 1e6)
    } else {
        format!("{:.2} GB", n / 1e9)
    }
}

fn print_report(verb: &str, r: &PackReport) {
    println!(
        "{verb} {} into {}: {} runs added, {} unchanged, {} extended, {} replaced",
        r.from.display(),
        r.into.display(),
        r.added.len(),
        r.unchanged.len(),
        r.extended.len(),
        r.replaced.len()
    );
    for name in &r.extended {
        println!("  extended {name}");
    }
    for name in &r.replaced {
        println!("  replaced {name}");
    }
    for name in &r.policies_added {
        println!("  policy added to {name}");
    }
    if !r.without_policy.is_empty() {
        println!(
            "written without a policy file: {} runs (done before runs kept one and without a \
             final checkpoint to take it from, or of an algorithm that exports none)",
            r.without_policy.len()
        );
    }
    if !r.left_out.is_empty() {
        println!(
            "left out: {} runs not done (pack again once they are):",
            r.left_out.len()
        );
        for l in &r.left_out {
            println!("  {}  {}", l.run, l.state);
        }
    }
    if r.filtered > 0 {
        println!("filtered out by --spec or --only: {} done runs", r.filtered);
    }
    if !r.external_written.is_empty() || !r.external_unchanged.is_empty() {
        println!(
            "external sources: {} written, {} unchanged",
            if r.external_written.is_empty() {
                "none".to_string()
            } else {
                r.external_written.join(", ")
            },
            if r.external_unchanged.is_empty() {
                "none".to_string()
            } else {
                r.external_unchanged.join(", ")
            }
        );
    }
    if !r.external_left_out.is_empty() {
        println!(
            "external sources not packed: {} (--external packs them; without them \
             `--compare original` reads the shipped reference/original-runs.parquet)",
            r.external_left_out.join(", ")
        );
    }
}

/// Runs `wsrl store ...`; returns the exit code.
pub fn run(cmd: StoreCmd) -> Result<i32, CliError> {
    match cmd {
        StoreCmd::Pack(args) => {
            let src = Store::open(&args.store).map_err(store_error)?;
            // Done runs that predate policy files (or ran on an older binary) get theirs
            // from the checkpoint they keep at their last epoch, so that the pack ships it.
            let exported = crate::grid::export_policies(&src).map_err(store_error)?;
            if !exported.written.is_empty() && !args.json {
                println!(
                    "policy files taken from final checkpoints: {} runs",
                    exported.written.len()
                );
            }
            let spec_runs = if args.specs.is_empty() {
                None
            } else {
                let exps = super::resolve_files(&args.specs, args.profile.as_deref())?;
                // As `grid run` does: a filter value that names nothing the experiments plan
                // (a typo) is bad input, not an empty pack.
                for o in &args.only {
                    o.check_names_some(store::filter_runs_of(&exps))
                        .map_err(CliError::bad_input)?;
                }
                Some(SpecRuns::of(&exps))
            };
            let opts = PackOptions {
                only: args.only.clone(),
                spec_runs,
                replace: args.replace,
                external: args.external,
            };
            let r = store::pack(&src, &args.dir, &opts).map_err(store_error)?;
            if args.json {
                let doc = serde_json::json!({
                    "report": r,
                    "bytes_per_run": r.bytes_per_run(),
                });
                println!(
                    "{}",
                    serde_json::to_string_pretty(&doc).map_err(CliError::other)?
                );
                return Ok(0);
            }
            print_report("packed", &r);
            println!(
                "{}: {} runs in {} cells, {} ({} of runs, {} per run; {} of external sources){}",
                r.into.display(),
                r.runs,
                r.cells,
                human_bytes(r.total_bytes),
                human_bytes(r.run_bytes),
                human_bytes(r.bytes_per_run()),
                human_bytes(r.external_bytes),
                if r.marker_written {
                    ""
                } else {
                    "; nothing changed"
                }
            );
            Ok(0)
        }
        StoreCmd::Unpack(args) => {
            let from = Store::open(&args.dir).map_err(store_error)?;
            let into = Store::open(&args.store).map_err(store_error)?;
            let r = store::unpack(&from, &into).map_err(store_error)?;
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).map_err(CliError::other)?
                );
                return Ok(0);
            }
            print_report("unpacked", &r);
            println!(
                "{}: {} done runs in {} cells",
                r.into.display(),
                r.runs,
                r.cells
            );
            Ok(0)
        }
        StoreCmd::Prune(args) => {
            let store = Store::open(&args.store).map_err(store_error)?;
            let r =
                store::prune_packed(&store, &args.packed_in, args.dry_run).map_err(store_error)?;
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).map_err(CliError::other)?
                );
                return Ok(0);
            }
            let verb = if args.dry_run { "would free" } else { "freed" };
            for (name, bytes) in &r.pruned {
                println!("  {verb} {} of {name}", human_bytes(*bytes));
            }
            for (name, why) in &r.kept {
                println!("  kept {name}: {why}");
            }
            println!(
                "{}: {} runs' checkpoints and replay segments {}, {} {verb}; {} kept",
                store.root().display(),
                r.pruned.len(),
                if args.dry_run { "to delete" } else { "deleted" },
                human_bytes(r.freed_bytes),
                r.kept.len()
            );
            Ok(0)
        }
        StoreCmd::Migrate(args) => {
            let r = store::migrate(&args.dir, args.dry_run).map_err(store_error)?;
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).map_err(CliError::other)?
                );
                return Ok(0);
            }
            let verb = if args.dry_run {
                "would rename"
            } else {
                "renamed"
            };
            for (from, to, runs) in &r.renamed {
                println!("  {verb} {from} -> {to} ({runs} runs)");
            }
            for m in &r.merged {
                println!("  merged {m} (its prefix)");
            }
            let moved: usize = r.renamed.iter().map(|(_, _, n)| n).sum();
            println!(
                "{}: {} cells {verb} ({moved} runs), {} merged, {} already current{}",
                r.root.display(),
                r.renamed.len(),
                r.merged.len(),
                r.current,
                if args.dry_run {
                    "; nothing written"
                } else {
                    ""
                }
            );
            Ok(0)
        }
    }
}
