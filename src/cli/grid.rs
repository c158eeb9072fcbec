//! `wsrl grid run|status`: plan a grid against the store, show its cost, run what is left.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::grid::{self, GridProgress, Interrupt, Only, Plan, RunOptions, format_hours};
use crate::spec::{self, Experiment};
use crate::store::Store;

/// `wsrl grid ...`
#[derive(Debug, Subcommand)]
pub enum GridCmd {
    /// Run every missing or partial seed of the grid (cache hits are skipped).
    Run(RunArgs),
    /// A table of cells x seeds with their state.
    Status(StatusArgs),
}

/// Which grid: files, profile, filters, store.
#[derive(Debug, Args)]
pub struct Target {
    /// Experiment files (TOML).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Profile (paper, quick, smoke, or one the file defines); default: the file's.
    #[arg(long)]
    pub profile: Option<String>,
    /// Keep only runs matching KEY=VALUE (env, arch, seed, cell); repeatable.
    #[arg(long = "only", value_name = "KEY=VALUE")]
    pub only: Vec<Only>,
    /// Store root (default: $WSRL_STORE or runs/).
    #[arg(long, env = "WSRL_STORE")]
    pub store: Option<PathBuf>,
}

/// Arguments of `wsrl grid run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The grid.
    #[command(flatten)]
    pub target: Target,
    /// Workers (runs in parallel); default: all cores.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Show the plan and its cost, run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Checkpoint every N epochs (and always on Ctrl-C / SIGTERM).
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u32,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `wsrl grid status`.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The grid.
    #[command(flatten)]
    pub target: Target,
    /// One JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn load(target: &Target) -> Result<(Vec<Experiment>, Store, Plan), super::CliError> {
    let mut exps = Vec::new();
    for f in &target.files {
        exps.push(
            spec::resolve_file(f, target.profile.as_deref()).map_err(super::CliError::bad_input)?,
        );
    }
    let store = Store::open_default(target.store.as_deref()).map_err(super::CliError::bad_input)?;
    let plan = grid::plan(&exps, &target.only, &store);
    Ok((exps, store, plan))
}

fn print_plan(plan: &Plan, store: &Store, jobs: usize) {
    let (done, partial, failed, missing) = plan.counts();
    eprintln!(
        "plan: {} cells, {} runs: {done} done, {partial} partial, {failed} failed, {missing} missing  (store {})",
        plan.cells.len(),
        plan.runs.len(),
        store.root().display()
    );
    for c in &plan.cells {
        let runs: Vec<_> = plan
            .runs
            .iter()
            .filter(|r| std::ptr::eq(&plan.cells[r.cell], c))
            .collect();
        let left = runs.iter().filter(|r| !r.is_done()).count();
        eprintln!(
            "  {} {:<15} {:<36} {:>5} epochs  seeds {:?}  {} to run",
            c.hash.short(),
            c.spec.env.id(),
            c.spec.arch.id(),
            c.spec.epochs,
            runs.iter().map(|r| r.seed_index).collect::<Vec<_>>(),
            left
        );
    }
    let e = plan.estimate(store, jobs);
    eprintln!(
        "estimate: {:.2} M env steps left, {} CPU time, {} wall time with {jobs} workers{}",
        e.steps as f64 / 1e6,
        format_hours(e.cpu_hours),
        format_hours(e.wall_hours),
        if e.uses_reference {
            " (rates partly from the reference machine table: no runs of these cells in this store yet)"
        } else {
            ""
        }
    );
}

/// Runs `wsrl grid ...`; returns the exit code.
pub fn run(cmd: GridCmd) -> Result<i32, super::CliError> {
    match cmd {
        GridCmd::Run(args) => {
            let (_, store, plan) = load(&args.target)?;
            let jobs = args
                .jobs
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
                .max(1);
            print_plan(&plan, &store, jobs);
            if args.dry_run {
                return Ok(0);
            }
            let interrupt = Interrupt::install().map_err(|e| {
                super::CliError::other(format!("cannot install signal handlers: {e}"))
            })?;
            let total: u64 = plan
                .runs
                .iter()
                .map(|r| plan.cells[r.cell].spec.total_steps())
                .sum();
            let done: u64 = plan
                .runs
                .iter()
                .map(|r| {
                    u64::from(r.epochs_done())
                        * plan.cells[r.cell].spec.ddpg.steps_per_epoch() as u64
                })
                .sum();
            let visible = !args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr());
            let progress = GridProgress::new(total, done, visible);
            let opts = RunOptions {
                checkpoint_every: args.checkpoint_every,
            };
            let summary = grid::run_plan(&plan, &store, jobs, &opts, &interrupt, &progress)
                .map_err(|e| super::CliError::other(format!("cannot start {jobs} workers: {e}")))?;
            progress.finish();
            eprintln!(
                "grid: {} completed, {} already complete, {} interrupted (checkpointed), {} failed, {} errors",
                summary.completed,
                summary.cached,
                summary.interrupted,
                summary.failed.len(),
                summary.errors.len()
            );
            for f in summary.failed.iter().chain(&summary.errors) {
                eprintln!("  {f}");
            }
            if interrupt.is_set() {
                eprintln!("interrupted: run the same command again to resume from the checkpoints");
                return Ok(130);
            }
            Ok(if summary.errors.is_empty() && summary.failed.is_empty() {
                0
            } else {
                1
            })
        }
        GridCmd::Status(args) => {
            let (_, _store, plan) = load(&args.target)?;
            if args.json {
                let rows: Vec<_> = plan
                    .runs
                    .iter()
                    .map(|r| {
                        let c = &plan.cells[r.cell];
                        serde_json::json!({
                            "cell": c.hash.to_hex(), "env": c.spec.env.id(), "arch": c.spec.arch.id(),
                            "seed": r.seed_index, "epochs": c.spec.epochs, "state": r.state.to_string(),
                            "epochs_done": r.epochs_done(),
                        })
                    })
                    .collect();
                println!(
                    "{}",
                    serde_json::to_string_pretty(&rows).unwrap_or_default()
                );
                return Ok(0);
            }
            for c in &plan.cells {
                println!(
                    "{} {} {} ({} epochs)",
                    c.hash.short(),
                    c.spec.env.id(),
                    c.spec.arch.id(),
                    c.spec.epochs
                );
                for r in plan
                    .runs
                    .iter()
                    .filter(|r| plan.cells[r.cell].hash == c.hash)
                {
                    println!("    seed {:>2}: {}", r.seed_index, r.state);
                }
            }
            let (done, partial, failed, missing) = plan.counts();
            println!(
                "total: {} runs: {done} done, {partial} partial, {failed} failed, {missing} missing",
                plan.runs.len()
            );
            Ok(0)
        }
    }
}
