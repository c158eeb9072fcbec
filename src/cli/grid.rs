//! `wsrl grid run|status|submit|run-one`: plan a grid against the store, show its cost, run
//! what is left here or hand it to Slurm (see `docs/slurm.md`).

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::grid::slurm::{self, TaskRecord, TimeLimit};
use crate::grid::{
    self, GridProgress, Interrupt, Only, Plan, RunOptions, RunOutcome, format_hours,
};
use crate::spec::{self, Experiment};
use crate::store::Store;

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
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Wait for runs other processes hold (another grid on this store, a Slurm task) until
    /// they are done, and run any whose holder stops before the end.
    #[arg(long)]
    pub wait: bool,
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
    /// Also a digest of each done run's records (wall times left out) and final parameters:
    /// two stores with equal digests hold bit-identical results.
    #[arg(long)]
    pub digests: bool,
    /// Do not ask Slurm (`squeue`, `sacct`) about submitted tasks.
    #[arg(long)]
    pub no_slurm: bool,
}

/// Arguments of `wsrl grid submit`.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The grid.
    #[command(flatten)]
    pub target: Target,
    /// Submit to Slurm with `sbatch` (the one scheduler supported).
    #[arg(long)]
    pub slurm: bool,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit per task (HH:MM:SS, D-HH:MM:SS, MM); default: twice the estimate of the
    /// longest run plus 15 minutes.
    #[arg(long)]
    pub time: Option<TimeLimit>,
    /// CPUs per task (a run is single-threaded: 1).
    #[arg(long, default_value_t = 1)]
    pub cpus: u32,
    /// Memory per task (4096M, 8G); default: twice the largest replay memory plus 1 GiB.
    #[arg(long)]
    pub mem: Option<String>,
    /// Run at most N tasks at once (`--array=...%N`).
    #[arg(long)]
    pub array_max: Option<u32>,
    /// Print the job script, submit nothing, write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// The wsrl binary the tasks run, on a file system every node sees; default: this one.
    #[arg(long)]
    pub bin: Option<PathBuf>,
    /// Tasks checkpoint every N epochs (and always on SIGTERM).
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u32,
    /// Also submit runs that a task of an earlier submission is pending or running for.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `wsrl grid run-one`.
#[derive(Debug, Args)]
pub struct RunOneArgs {
    /// The cell's hash: all 64 hex digits or a prefix of at least 12 (as `grid status` shows).
    pub cell: String,
    /// Seed index.
    #[arg(long)]
    pub seed: u32,
    /// Epochs to take the run to: a shorter run is extended, a longer one left as it is.
    #[arg(long)]
    pub epochs: u32,
    /// Store root (default: $WSRL_STORE or runs/).
    #[arg(long, env = "WSRL_STORE")]
    pub store: Option<PathBuf>,
    /// Checkpoint every N epochs (and always on SIGTERM / SIGINT).
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u32,
    /// The submission this runs for (its name under <store>/slurm/): the task writes its own
    /// account there (`task-<i>.json`).
    #[arg(long, requires = "task")]
    pub submission: Option<String>,
    /// The array task id within that submission.
    #[arg(long, requires = "submission")]
    pub task: Option<u32>,
}

/// `run-one`'s exit code for a run stopped by a signal after checkpointing: resubmit.
pub const EXIT_INTERRUPTED: i32 = 75;

fn load(target: &Target) -> Result<(Vec<Experiment>, Store, Plan), super::CliError> {
    let exps = super::resolve_files(&target.files, target.profile.as_deref())?;
    let store = Store::open_default(target.store.as_deref()).map_err(super::CliError::bad_input)?;
    let plan = grid::plan(&exps, &target.only, &store);
    Ok((exps, store, plan))
}

/// Prints the plan and its cost estimate (timing an epoch of each cell this machine has no rate
/// for when `calibrate`), and returns the estimate.
fn print_plan(plan: &Plan, store: &Store, jobs: usize, calibrate: bool) -> grid::Estimate {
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
    eprintln!(
        "estimate: {:.2} M env steps left, {} CPU time, {} wall time with {jobs} workers{}",
        e.steps as f64 / 1e6,
        format_hours(e.cpu_hours),
        format_hours(e.wall_hours),
        if e.uses_guess {
            " (SAC and PPO rates are guesses from DDPG's reference table, often off by 10x or \
             more, until this store has runs of those cells; `--dry-run` times them on this \
             machine)"
        } else if e.uses_reference {
            " (rates partly from the reference machine table: no runs of these cells in this \
             store and none timed on this machine yet; `--dry-run` times them)"
        } else if e.uses_calibrated {
            " (rates partly from one epoch timed on this machine: later epochs, with longer \
             evaluation episodes, can cost more)"
        } else if e.uses_borrowed {
            " (rates partly from this store's runs of the same algorithm with other actors or \
             on other robots; `--dry-run` times these cells themselves)"
        } else {
            ""
        }
    );
    e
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
            let estimate = print_plan(&plan, &store, jobs, args.dry_run);
            if args.dry_run {
                return Ok(0);
            }
            let started = std::time::Instant::now();
            // A packed results folder is read-only: refuse before any worker starts.
            store.check_writable().map_err(super::CliError::bad_input)?;
            let interrupt = Interrupt::install().map_err(|e| {
                super::CliError::other(format!("cannot install signal handlers: {e}"))
            })?;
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
            let opts = RunOptions {
                checkpoint_every: args.checkpoint_every,
                final_checkpoint: !args.no_final_checkpoint,
            };
            let summary =
                grid::run_plan(&plan, &store, jobs, &opts, args.wait, &interrupt, &progress)
                    .map_err(|e| {
                        super::CliError::other(format!("cannot start {jobs} workers: {e}"))
                    })?;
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
        GridCmd::Status(args) => status(&args),
        GridCmd::Submit(args) => submit(&args),
        GridCmd::RunOne(args) => run_one(&args),
    }
}

/// A digest of a run's records with the wall times zeroed: bincode keeps every float's bits.
fn records_digest(store: &Store, hash: &spec::CellHash, seed: u32) -> Option<String> {
    let mut recs = store.read_records(hash, seed).ok()?;
    for r in &mut recs {
        r.wall_s = 0.0;
    }
    let bytes = bincode::serde::encode_to_vec(&recs, bincode::config::standard()).ok()?;
    Some(blake3::hash(&bytes).to_hex().to_string())
}

/// A digest of a run's final parameter digests (actor, critic and their targets).
fn params_digest(store: &Store, hash: &spec::CellHash, seed: u32) -> Option<String> {
    let m = store.read_manifest(hash, seed).ok()??;
    if m.final_params.is_empty() {
        return None;
    }
    let text: String = m
        .final_params
        .iter()
        .map(|(k, v)| format!("{k}={v}\n"))
        .collect();
    Some(blake3::hash(text.as_bytes()).to_hex().to_string())
}

fn status(args: &StatusArgs) -> Result<i32, super::CliError> {
    let (_, store, plan) = load(&args.target)?;
    let slurm::SlurmView {
        submissions: subs,
        tasks: states,
        by_run,
        notes,
    } = if args.no_slurm {
        Default::default()
    } else {
        slurm::view(&store)
    };
    let digests = |r: &grid::PlannedRun| {
        let c = &plan.cells[r.cell];
        if args.digests && r.is_done() {
            (
                records_digest(&store, &c.hash, r.seed_index),
                params_digest(&store, &c.hash, r.seed_index),
            )
        } else {
            (None, None)
        }
    };
    if args.json {
        let rows: Vec<_> = plan
            .runs
            .iter()
            .map(|r| {
                let c = &plan.cells[r.cell];
                let mut row = serde_json::json!({
                    "cell": c.hash.to_hex(), "env": c.spec.env.id(), "arch": c.spec.arch.id(),
                    "seed": r.seed_index, "epochs": c.epochs, "state": r.state.to_string(),
                    "epochs_done": r.epochs_done(),
                });
                if let Some(t) = by_run.get(&(c.hash.to_hex(), r.seed_index)) {
                    row["slurm"] = serde_json::to_value(t).unwrap_or_default();
                }
                if args.digests {
                    let (rd, pd) = digests(r);
                    row["records_digest"] = rd.into();
                    row["params_digest"] = pd.into();
                }
                row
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
            c.epochs
        );
        for r in plan
            .runs
            .iter()
            .filter(|r| plan.cells[r.cell].hash == c.hash)
        {
            let mut line = format!("    seed {:>2}: {}", r.seed_index, r.state);
            if let Some(t) = by_run.get(&(c.hash.to_hex(), r.seed_index)) {
                line.push_str(&format!("  [slurm {} {}", t.job, t.state));
                if let Some(x) = &t.exit_code {
                    line.push_str(&format!(" exit {x}"));
                }
                line.push(']');
            }
            if let (Some(rd), Some(pd)) = digests(r) {
                line.push_str(&format!("  records {} params {}", &rd[..16], &pd[..16]));
            }
            println!("{line}");
        }
    }
    let (done, partial, failed, missing) = plan.counts();
    println!(
        "total: {} runs: {done} done, {partial} partial, {failed} failed, {missing} missing",
        plan.runs.len()
    );
    for (sub, _) in &subs {
        let Some(job) = &sub.job_id else { continue };
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        for t in &sub.tasks {
            let st = states.get(&(job.clone(), t.task)).map_or("unknown", |s| {
                s.state.split_whitespace().next().unwrap_or("")
            });
            *counts.entry(st.to_string()).or_default() += 1;
        }
        let counts: Vec<String> = counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
        println!(
            "slurm job {job} ({}, {}): {} tasks: {}",
            sub.name,
            sub.submitted,
            sub.tasks.len(),
            counts.join(", ")
        );
    }
    for n in notes {
        println!("note: {n}");
    }
    Ok(0)
}

fn submit(args: &SubmitArgs) -> Result<i32, super::CliError> {
    use super::CliError;
    if !args.slurm {
        return Err(CliError::bad_input(
            "grid submit: say --slurm (Slurm is the one scheduler it submits to)",
        ));
    }
    if args.cpus == 0 || args.array_max == Some(0) {
        return Err(CliError::bad_input(
            "--cpus and --array-max must be positive",
        ));
    }
    let (exps, store, plan) = load(&args.target)?;
    // Tasks run elsewhere, in another directory: every path they see is absolute.
    let root = std::path::absolute(store.root()).map_err(CliError::other)?;
    let store = Store::open(&root).map_err(CliError::bad_input)?;
    let todo = plan.todo().count();
    print_plan(&plan, &store, todo.max(1), false);

    let view = slurm::view(&store);
    for n in &view.notes {
        eprintln!("note: {n}");
    }
    let sel = slurm::select_runs(&plan, &store, &view.by_run, args.force);
    for s in &sel.skipped {
        eprintln!("skipped: {s}");
    }
    if sel.tasks.is_empty() {
        eprintln!("nothing to submit: every run of the grid is done or on its way");
        return Ok(0);
    }
    let bin = match &args.bin {
        Some(b) => b.clone(),
        None => std::env::current_exe().map_err(CliError::other)?,
    };
    let bin = std::path::absolute(&bin).map_err(CliError::other)?;
    if !bin.is_file() {
        return Err(CliError::bad_input(format!(
            "--bin {}: no such file",
            bin.display()
        )));
    }
    let opts = slurm::SubmitOptions {
        force: args.force,
        time: args.time,
        mem: args.mem.clone(),
        cpus: args.cpus,
        array_max: args.array_max,
        partition: args.partition.clone(),
        bin,
        checkpoint_every: args.checkpoint_every,
        files: args.target.files.clone(),
        profile: args.target.profile.clone(),
        name_stem: exps.first().map_or("grid", |e| e.name.as_str()).to_string(),
    };
    let sp = slurm::plan_submission(&plan, &store, sel, &opts).map_err(|e| match e {
        slurm::SubmitError::BadInput(m) => CliError::bad_input(m),
        e => CliError::other(e),
    })?;
    eprintln!(
        "slurm: {} tasks, time limit {} each, {} CPU(s) and {} per task{}",
        sp.tasks.len(),
        sp.time,
        args.cpus,
        sp.mem,
        args.partition
            .as_deref()
            .map(|p| format!(", partition {p}"))
            .unwrap_or_default()
    );
    if args.dry_run {
        print!("{}", sp.script);
        eprintln!("dry run: nothing written, nothing submitted");
        return Ok(0);
    }
    store.check_writable().map_err(CliError::bad_input)?;
    let (name, logs) = (sp.name.clone(), sp.dir.join(slurm::LOGS_DIR));
    let id = slurm::submit(&store, sp).map_err(CliError::other)?;
    eprintln!(
        "submitted job {id} ({name}): logs in {}; `wsrl grid status` shows the tasks",
        logs.display()
    );
    println!("{id}");
    Ok(0)
}

fn run_one(args: &RunOneArgs) -> Result<i32, super::CliError> {
    use super::CliError;
    let store = Store::open_default(args.store.as_deref()).map_err(CliError::bad_input)?;
    store.check_writable().map_err(CliError::bad_input)?;
    let found = store.find_cell(&args.cell).map_err(CliError::bad_input)?;
    let (hash, cell) = (found.hash, found.cell);
    if cell.hash() != hash {
        return Err(CliError::bad_input(format!(
            "cell {}: its cell.json hashes to {} with this build: the code that wrote it \
             identifies cells differently",
            hash.short(),
            cell.hash().short()
        )));
    }
    // A lock left by a task that was killed on another node (SIGKILL after KillWait, a
    // node failure): the pid cannot be checked from here, but Slurm knows the job ended.
    if let Ok(Some(l)) = store.read_lock(&hash, args.seed)
        && crate::store::lock::liveness(&l) == crate::store::lock::Liveness::Unknown
        && slurm::lock_holder_ended(&l) == Some(true)
    {
        match store.break_lock(&hash, args.seed, &l) {
            Ok(true) => eprintln!(
                "wsrl: removed the lock of Slurm job {} (pid {} on {}), which has ended",
                l.slurm_job.as_deref().unwrap_or("?"),
                l.pid,
                l.host
            ),
            Ok(false) => {}
            Err(e) => eprintln!("warning: cannot remove the stale lock: {e}"),
        }
    }
    let interrupt = Interrupt::install_batch()
        .map_err(|e| CliError::other(format!("cannot install signal handlers: {e}")))?;
    let env_var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    let mut record = args
        .submission
        .as_ref()
        .zip(args.task)
        .map(|(_, task)| TaskRecord {
            task,
            cell: hash.to_hex(),
            seed: args.seed,
            slurm_job_id: env_var("SLURM_JOB_ID"),
            array_job_id: env_var("SLURM_ARRAY_JOB_ID"),
            host: crate::store::manifest::hostname(),
            pid: std::process::id(),
            started: crate::store::manifest::now_rfc3339(),
            ended: None,
            outcome: None,
            exit_code: None,
        });
    let write_record = |r: &TaskRecord| {
        let Some(name) = &args.submission else { return };
        let mut bytes = serde_json::to_vec_pretty(r).unwrap_or_default();
        bytes.push(b'\n');
        if let Err(e) = store.write_submission_file(name, &TaskRecord::file_name(r.task), &bytes) {
            eprintln!("warning: cannot write the task record: {e}");
        }
    };
    if let Some(r) = &record {
        write_record(r);
    }
    let epochs = args.epochs;
    let label = format!("{} {} seed {}", cell.env, cell.arch, args.seed);
    eprintln!("wsrl: {label} (cell {}), {epochs} epochs", hash.short());
    let on_epoch = |rec: &crate::ddpg::EpochRecord| {
        eprintln!(
            "epoch {}/{epochs}: eval return {:.2} ({:.1} s)",
            rec.epoch, rec.eval_return, rec.wall_s
        );
    };
    let warn = |w: String| eprintln!("warning: {label}: {w}");
    let opts = RunOptions {
        checkpoint_every: args.checkpoint_every,
        ..RunOptions::default()
    };
    let outcome = grid::run_one(
        &store, &cell, epochs, args.seed, &opts, &interrupt, &on_epoch, &warn,
    );
    let (code, text) = match outcome {
        Ok(RunOutcome::Done { resumed_from: 0 }) => (0, "done".to_string()),
        Ok(RunOutcome::Done { resumed_from }) => {
            (0, format!("done (resumed from epoch {resumed_from})"))
        }
        Ok(RunOutcome::Cached) => (0, "already done".to_string()),
        Ok(RunOutcome::Interrupted { epoch }) => (
            EXIT_INTERRUPTED,
            format!(
                "interrupted: checkpointed at epoch {epoch} of {epochs}; submit again to resume"
            ),
        ),
        Ok(RunOutcome::Failed { reason, epoch }) => {
            (1, format!("failed at epoch {epoch}: {reason}"))
        }
        Err(e) => (1, format!("error: {e}")),
    };
    eprintln!("wsrl: {label}: {text}");
    if let Some(r) = &mut record {
        r.ended = Some(crate::store::manifest::now_rfc3339());
        r.outcome = Some(text);
        r.exit_code = Some(code);
        write_record(r);
    }
    Ok(code)
}
