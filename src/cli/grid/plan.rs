//! Which grid a `wsrl grid` command is about ([`Target`]), resolved against the store into
//! its plan, and the plan with its cost estimate as every command prints it.

use std::path::PathBuf;

use clap::Args;

use crate::cli::CliError;
use crate::grid::{self, Only, Plan, format_hours};
use crate::spec::Experiment;
use crate::store::Store;

/// Which grid: files, profile, filters, store.
#[derive(Debug, Args)]
pub struct Target {
    /// Experiment files (TOML).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Profile (paper, quick, smoke, or one the file defines); default: the file's.
    #[arg(long)]
    pub profile: Option<String>,
    /// Keep only runs matching KEY=VALUE (env, arch, seed, cell; a seed may be a range: seed=3..10); repeatable, all must match.
    #[arg(long = "only", value_name = "KEY=VALUE")]
    pub only: Vec<Only>,
    /// Store root (default: $WSRL_STORE or runs/).
    #[arg(long, env = "WSRL_STORE")]
    pub store: Option<PathBuf>,
}

pub(super) fn load(target: &Target) -> Result<(Vec<Experiment>, Store, Plan), CliError> {
    let exps = crate::cli::resolve_files(&target.files, target.profile.as_deref())?;
    let store = Store::open_default(target.store.as_deref()).map_err(CliError::bad_input)?;
    let plan = grid::plan(&exps, &target.only, &store).map_err(CliError::bad_input)?;
    Ok((exps, store, plan))
}

/// Prints the plan, its cost estimate (timing an epoch of each cell this machine has no rate
/// for when `calibrate`) and what it needs of disk and memory, and returns both.
pub(super) fn print_plan(
    plan: &Plan,
    store: &Store,
    jobs: usize,
    calibrate: bool,
    final_checkpoint: bool,
) -> (grid::Estimate, grid::Resources) {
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
        // A run extended or resumed runs only the epochs past its checkpoint.
        let epochs_left: u32 = runs
            .iter()
            .filter(|r| !r.is_done())
            .map(|r| c.epochs.saturating_sub(r.epochs_done()))
            .sum();
        let physics = c.spec.physics.tag();
        eprintln!(
            "  {} {:<15} {:<36} {:>5} epochs  seeds {:?}  {} to run ({epochs_left} epochs){}",
            c.hash.short(),
            c.spec.env.id(),
            c.spec.arch.id(),
            c.epochs,
            runs.iter().map(|r| r.seed_index).collect::<Vec<_>>(),
            left,
            if physics.is_empty() {
                String::new()
            } else {
                format!("  (physics: {physics})")
            }
        );
    }
    let e = plan.estimate(store, jobs, calibrate, &|cell| {
        eprintln!("calibrating: one epoch of {cell} on this machine (cached for later estimates)")
    });
    // The upper bound, where it says something: evaluation episodes not yet at the limit.
    let up_to = |low: f64, high: f64| {
        if high > low * 1.05 {
            format!("{} (up to {})", format_hours(low), format_hours(high))
        } else {
            format_hours(low)
        }
    };
    eprintln!(
        "estimate: {:.2} M env steps left, {} CPU time, {} wall time with {jobs} workers{}",
        e.steps as f64 / 1e6,
        up_to(e.cpu_hours, e.cpu_hours_max),
        up_to(e.wall_hours, e.wall_hours_max),
        if e.uses_guess {
            " (rates of algorithms other than DDPG are guesses from DDPG's reference table, \
             often off by 10x or more, until this store has runs of those cells; `--dry-run` \
             times them on this machine)"
        } else if e.uses_reference {
            " (rates partly from the reference machine table: no runs of these cells in this \
             store and none timed on this machine yet; `--dry-run` times them)"
        } else if e.uses_calibrated {
            " (rates partly from one epoch timed on this machine, whose evaluation episodes are \
             short where the robot falls early)"
        } else if e.uses_borrowed {
            " (rates partly from this store's runs of the same algorithm with other actors or \
             on other robots; `--dry-run` times these cells themselves)"
        } else {
            ""
        }
    );
    if e.cpu_hours_max > e.cpu_hours * 1.05 {
        let limit = format!(
            "every evaluation episode left at the {}-step limit, as the robot learns to stay up",
            crate::env::TIME_LIMIT
        );
        let done = "as long as the slowest done run of the same robot, actor and algorithm in \
                    this store took over the same epochs";
        let why = match e.bounded_by_done {
            0 => limit,
            n if n == e.runs => done.to_string(),
            n => format!(
                "for {n} of the {} runs, {done}; for the rest, {limit}",
                e.runs
            ),
        };
        eprintln!(
            "  (\"up to\": {why}; `--finish-within` and Slurm's default time limit go by it)"
        );
    }
    let todo = plan.todo().map(|r| &plan.cells[r.cell]);
    let res = grid::resources(todo, jobs, final_checkpoint, store.root());
    for line in res.describe(jobs, final_checkpoint) {
        eprintln!("{line}");
    }
    (e, res)
}
