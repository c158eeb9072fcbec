//! `wsrl grid submit --slurm` (the grid's missing runs as one array job) and `wsrl grid
//! run-one` (what each array task runs: one seed of one cell, resumable).

use std::path::PathBuf;

use clap::Args;

use crate::cli::CliError;
use crate::grid::slurm::{self, TaskRecord, TimeLimit};
use crate::grid::{self, Interrupt, RunOptions, RunOutcome};
use crate::store::Store;

use super::plan::{Target, load, print_plan};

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

pub(super) fn submit(args: &SubmitArgs) -> Result<i32, CliError> {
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
    print_plan(&plan, &store, todo.max(1), false, true);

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

pub(super) fn run_one(args: &RunOneArgs) -> Result<i32, CliError> {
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
    let on_epoch = |rec: &crate::run::EpochRecord| {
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
