//! `wsrl grid run|status|submit|run-one`: plan a grid against the store, show its cost, run
//! what is left here (this file), show where each run stands (`status.rs`) or hand it to
//! Slurm (`slurm_cmd.rs`; see `docs/slurm.md`). `plan.rs` resolves the grid they share.

mod plan;
mod slurm_cmd;
mod status;

pub use plan::Target;
pub use slurm_cmd::{EXIT_INTERRUPTED, RunOneArgs, SubmitArgs};
pub use status::StatusArgs;

use clap::{Args, Subcommand};

use crate::cli::CliError;
use crate::grid::{
    self, GridOptions, GridProgress, Interrupt, RunOptions, StartBudget, format_hours,
};
use plan::{load, print_plan};

/// `wsrl grid ...`
#[derive(Debug, Subcommand)]
pub enum GridCmd {
    /// Run every missing or partial seed of the grid (cache hits are skipped).
    Run(RunArgs),
    /// A table of cells x seeds with their state (and their Slurm tasks' states).
    Status(StatusArgs),
    /// Hand every missing, partial or failed seed to Slurm as one array job (`--slurm`).
    Submit(SubmitArgs),
    /// Run (or resume) one seed of one cell of the store: what each Slurm array task runs.
    RunOne(RunOneArgs),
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
    /// Do not keep each run's last checkpoint (its replay memory: most of a run's disk). A run
    /// is then extended later by recomputing it from its start, to the same bits.
    #[arg(long)]
    pub no_final_checkpoint: bool,
    /// Start a run only if it is expected to end within this time from now (e.g. 2h30m), by
    /// the estimate's rates: a session that may not get its machine back starts only runs it
    /// can finish. Runs already started go on to their end.
    #[arg(long, value_name = "DURATION", value_parser = grid::parse_duration)]
    pub finish_within: Option<std::time::Duration>,
    /// Stop this long from now (e.g. 2h15m) as Ctrl-C would: every running run checkpoints at
    /// its next epoch, none starts after, and the grid exits 0; the same command resumes them.
    /// For a session that gets its machine and store back: the cores stay busy to its end
    /// (`--finish-within` is for one that may not).
    #[arg(long, value_name = "DURATION", value_parser = grid::parse_duration)]
    pub stop_after: Option<std::time::Duration>,
    /// Run even if the plan needs more disk or memory than the dry run finds.
    #[arg(long)]
    pub ignore_limits: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Wait for runs other processes hold (another grid on this store, a Slurm task) until
    /// they are done, and run any whose holder stops before the end.
    #[arg(long)]
    pub wait: bool,
}

/// Runs `wsrl grid ...`; returns the exit code.
pub fn run(cmd: GridCmd) -> Result<i32, CliError> {
    match cmd {
        GridCmd::Run(args) => {
            let (_, store, plan) = load(&args.target)?;
            let jobs = args
                .jobs
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
                .max(1);
            let (estimate, resources) =
                print_plan(&plan, &store, jobs, args.dry_run, !args.no_final_checkpoint);
            if args.dry_run {
                return Ok(0);
            }
            if resources.over() && !args.ignore_limits {
                return Err(CliError::bad_input(format!(
                    "this plan does not fit: {}\nto make it fit: --no-final-checkpoint (a done run \
                     then keeps no replay; extending it later recomputes it from its start), \
                     fewer --jobs (memory), fewer runs (--only), or a store on a larger disk \
                     (--store); --ignore-limits runs it anyway",
                    resources
                        .describe(jobs, !args.no_final_checkpoint)
                        .join("; ")
                )));
            }
            let started = std::time::Instant::now();
            // A packed results folder is read-only: refuse before any worker starts.
            store.check_writable().map_err(CliError::bad_input)?;
            // Missing robot models fail here once, not in every run.
            plan.check_models()
                .map_err(|e| CliError::other(format!("grid: {e}")))?;
            let interrupt = Interrupt::install()
                .map_err(|e| CliError::other(format!("cannot install signal handlers: {e}")))?;
            let deadline = args.stop_after.map(|after| interrupt.trigger_after(after));
            let total: u64 = plan
                .runs
                .iter()
                .map(|r| plan.cells[r.cell].total_steps())
                .sum();
            let done: u64 = plan
                .runs
                .iter()
                .map(|r| {
                    u64::from(r.epochs_done())
                        * plan.cells[r.cell].spec.algorithm.steps_per_epoch() as u64
                })
                .sum();
            let visible = !args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr());
            let todo = plan.todo().count();
            let progress = GridProgress::with_log(total, done, visible, !args.quiet, todo);
            let opts = GridOptions {
                jobs,
                run: RunOptions {
                    checkpoint_every: args.checkpoint_every,
                    final_checkpoint: !args.no_final_checkpoint,
                },
                wait: args.wait,
                // The estimate's rates, each run's upper bound (every evaluation episode at
                // the time limit) with a quarter more: the rates average other runs, and a
                // machine's speed drifts.
                budget: args.finish_within.map(|within| {
                    StartBudget::new(within, plan.throughput(&store, false, &|_| {}), 1.25)
                }),
            };
            let summary = grid::run_plan(&plan, &store, &opts, &interrupt, &progress)
                .map_err(|e| CliError::other(format!("cannot start {jobs} workers: {e}")))?;
            progress.finish();
            if summary.completed > 0 && !interrupt.is_set() {
                let took = started.elapsed().as_secs_f64() / 3600.0;
                eprintln!(
                    "grid: took {} wall; the estimate was {} ({:.2}x it)",
                    format_hours(took),
                    format_hours(estimate.wall_hours),
                    took / estimate.wall_hours.max(1e-9)
                );
            }
            eprintln!(
                "grid: {} completed, {} already complete, {} interrupted (checkpointed), {} failed, {} errors",
                summary.completed,
                summary.cached,
                summary.interrupted,
                summary.failed.len(),
                summary.errors.len()
            );
            if summary.finished_elsewhere > 0 {
                eprintln!(
                    "grid: {} finished by other processes while this one waited",
                    summary.finished_elsewhere
                );
            }
            if !summary.elsewhere.is_empty() {
                eprintln!(
                    "grid: {} running elsewhere, left to the processes that hold them (--wait waits for them):",
                    summary.elsewhere.len()
                );
                for e in &summary.elsewhere {
                    eprintln!("  {e}");
                }
            }
            for f in summary.failed.iter().chain(&summary.errors) {
                eprintln!("  {f}");
            }
            if !summary.not_started.is_empty() {
                eprintln!(
                    "grid: {} not started, as they would not have ended within --finish-within \
                     (run the same command again in a longer session):",
                    summary.not_started.len()
                );
                for n in &summary.not_started {
                    eprintln!("  {n}");
                }
            }
            if deadline.is_some_and(|fired| fired.load(std::sync::atomic::Ordering::SeqCst)) {
                // Asked for: not a failure, so the exit code is the runs' and a script goes on
                // to pack what is done.
                eprintln!(
                    "stopped at --stop-after: run the same command again to resume from the \
                     checkpoints"
                );
            } else if interrupt.is_set() {
                eprintln!("interrupted: run the same command again to resume from the checkpoints");
                return Ok(130);
            }
            Ok(if summary.errors.is_empty() && summary.failed.is_empty() {
                0
            } else {
                1
            })
        }
        GridCmd::Status(args) => status::status(&args),
        GridCmd::Submit(args) => slurm_cmd::submit(&args),
        GridCmd::RunOne(args) => slurm_cmd::run_one(&args),
    }
}
