//! A Slurm submission of a grid, planned and made: which runs become array tasks (and why the
//! others do not), each task's time limit and memory, the batch script, and the files the
//! submission leaves in the store before `sbatch` sees it. `wsrl grid submit` parses its
//! options into [`SubmitOptions`] and prints what [`select_runs`] and [`plan_submission`]
//! decided; [`view`] reads what earlier submissions' tasks are doing.

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::{
    LOGS_DIR, SCRIPT_FILE, SUBMISSION_FILE, SUBMISSION_FORMAT, ScriptParams, Submission,
    TASKS_FILE, Task, TaskRecord, TaskState, TimeLimit,
};
use crate::grid::{Plan, PlannedRun, estimate, store_throughput};
use crate::spec::CellSpec;
use crate::store::{RunState, Store};

/// The store's submissions and what Slurm says of their tasks.
#[derive(Debug, Default)]
pub struct SlurmView {
    /// Every submission with its tasks' own records.
    pub submissions: Vec<(Submission, Vec<TaskRecord>)>,
    /// Task states by (job id, array index).
    pub tasks: BTreeMap<(String, u32), TaskState>,
    /// The latest task of each run, by (cell hex, seed).
    pub by_run: BTreeMap<(String, u32), TaskState>,
    /// What could not be read or asked, for the user.
    pub notes: Vec<String>,
}

/// Reads the store's submissions and asks Slurm for their tasks' states (nothing is asked
/// when there are none).
pub fn view(store: &Store) -> SlurmView {
    let mut v = SlurmView::default();
    v.submissions = match super::submissions(store) {
        Ok(s) => s,
        Err(e) => {
            v.notes
                .push(format!("cannot read the Slurm submissions: {e}"));
            Vec::new()
        }
    };
    if !v.submissions.is_empty() {
        v.tasks = super::task_states(&v.submissions, &mut v.notes);
        v.by_run = super::run_tasks(&v.submissions, &v.tasks);
    }
    v
}

/// What a submission is asked for.
#[derive(Clone, Debug)]
pub struct SubmitOptions {
    /// Submit runs that have an active task already.
    pub force: bool,
    /// Each task's time limit; default from the store's measured rates.
    pub time: Option<TimeLimit>,
    /// Each task's memory (`--mem`, checked); default from the replay memory the runs need.
    pub mem: Option<String>,
    /// CPUs per task.
    pub cpus: u32,
    /// At most this many tasks at once (`%N` of the array).
    pub array_max: Option<u32>,
    /// The partition, if not the cluster's default.
    pub partition: Option<String>,
    /// The `wsrl` binary the tasks run (absolute).
    pub bin: PathBuf,
    /// Checkpoint every this many epochs.
    pub checkpoint_every: u32,
    /// The spec files, recorded with the submission.
    pub files: Vec<PathBuf>,
    /// The profile, recorded with the submission.
    pub profile: Option<String>,
    /// The job name's stem (the first experiment's name).
    pub name_stem: String,
}

/// A submission ready to be written and sent.
#[derive(Clone, Debug)]
pub struct SubmitPlan {
    /// The job name, also the submission's folder name.
    pub name: String,
    /// Its folder in the store.
    pub dir: PathBuf,
    /// The array tasks, one per run.
    pub tasks: Vec<Task>,
    /// Each task's time limit.
    pub time: TimeLimit,
    /// Each task's memory.
    pub mem: String,
    /// The batch script.
    pub script: String,
    cells: Vec<CellSpec>,
    submission: Submission,
}

/// The runs of a plan that become tasks, and the ones left out with why.
#[derive(Debug)]
pub struct Selection<'p> {
    /// One task per chosen run, numbered from 0.
    pub tasks: Vec<Task>,
    /// Runs left out, each with why (`HalfCheetah-v2 baseline seed 1: task 5_1 is RUNNING`).
    pub skipped: Vec<String>,
    runs: Vec<&'p PlannedRun>,
}

/// Chooses `plan`'s runs still to do that no live task or process has: `active` holds the
/// tasks of earlier submissions by run (cell hex, seed); `force` submits runs with an active
/// task again.
pub fn select_runs<'p>(
    plan: &'p Plan,
    store: &Store,
    active: &BTreeMap<(String, u32), TaskState>,
    force: bool,
) -> Selection<'p> {
    let mut sel = Selection {
        tasks: Vec::new(),
        skipped: Vec::new(),
        runs: Vec::new(),
    };
    for r in plan.todo() {
        let cell = &plan.cells[r.cell];
        let label = format!("{} {} seed {}", cell.spec.env, cell.spec.arch, r.seed_index);
        if let Some(t) = active.get(&(cell.hash.to_hex(), r.seed_index))
            && t.is_active()
            && !force
        {
            sel.skipped.push(format!(
                "{label}: task {} is {} (--force submits it again)",
                t.job, t.state
            ));
            continue;
        }
        if let RunState::Running { pid, host, .. } = &r.state {
            let lock = store.read_lock(&cell.hash, r.seed_index).ok().flatten();
            if lock.as_ref().and_then(super::lock_holder_ended) != Some(true) {
                sel.skipped
                    .push(format!("{label}: running (pid {pid} on {host})"));
                continue;
            }
        }
        sel.tasks.push(Task {
            task: sel.tasks.len() as u32,
            cell: cell.hash.to_hex(),
            seed: r.seed_index,
            epochs: cell.epochs,
            env: cell.spec.env.id().to_string(),
            arch: cell.spec.arch.id().to_string(),
        });
        sel.runs.push(r);
    }
    sel
}

/// Plans the submission of the selected runs: each task's time limit (from the store's
/// measured rates unless given) and memory (from the replay memory the runs need), the job
/// name and the batch script. No file is written.
pub fn plan_submission(
    plan: &Plan,
    store: &Store,
    sel: Selection<'_>,
    opts: &SubmitOptions,
) -> Result<SubmitPlan, SubmitError> {
    let time = match opts.time {
        Some(t) => t,
        None => {
            let tp = store_throughput(store);
            let longest = sel
                .runs
                .iter()
                .map(|r| estimate(&tp, &[plan.remaining(r)], 1).wall_hours_max)
                .fold(0.0, f64::max);
            super::default_time_limit(longest)
        }
    };
    let mem = match &opts.mem {
        Some(m) => super::check_mem(m).map_err(SubmitError::BadInput)?,
        None => {
            let runs = sel.runs.iter().map(|r| {
                let cell = &plan.cells[r.cell];
                let c = &cell.spec;
                let steps = cell.total_steps().min(c.algorithm.replay_capacity() as u64);
                (c.env.obs_dim(), c.env.act_dim(), steps)
            });
            format!("{}M", super::default_mem_mib(runs))
        }
    };
    let name = super::job_name(&opts.name_stem);
    let dir = store.submission_dir(&name)?;
    // Tasks run elsewhere, in another directory: every path they see is absolute.
    let env: Vec<(String, String)> = std::env::var_os("WSRL_ASSETS")
        .filter(|v| !v.is_empty())
        .and_then(|v| std::path::absolute(PathBuf::from(v)).ok())
        .map(|v| ("WSRL_ASSETS".to_string(), v.to_string_lossy().into_owned()))
        .into_iter()
        .collect();
    let script = super::render_script(&ScriptParams {
        name: &name,
        tasks: sel.tasks.len(),
        array_max: opts.array_max,
        time,
        cpus: opts.cpus,
        mem: &mem,
        partition: opts.partition.as_deref(),
        bin: &opts.bin,
        store: store.root(),
        dir: &dir,
        checkpoint_every: opts.checkpoint_every,
        env,
    });
    let submission = Submission {
        format: SUBMISSION_FORMAT,
        name: name.clone(),
        job_id: None,
        error: None,
        submitted: crate::store::manifest::now_rfc3339(),
        files: opts.files.clone(),
        profile: opts.profile.clone(),
        time_limit: time.to_string(),
        cpus: opts.cpus,
        mem: mem.clone(),
        partition: opts.partition.clone(),
        bin: opts.bin.clone(),
        tasks: sel.tasks.clone(),
    };
    Ok(SubmitPlan {
        cells: sel
            .runs
            .iter()
            .map(|r| plan.cells[r.cell].spec.clone())
            .collect(),
        name,
        dir,
        tasks: sel.tasks,
        time,
        mem,
        script,
        submission,
    })
}

/// Why a submission was not made.
#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    /// An option is malformed (`--mem`).
    #[error("{0}")]
    BadInput(String),
    /// Writing the submission's files failed; nothing was sent.
    #[error("{0}")]
    Store(#[from] crate::store::StoreError),
    /// `sbatch` refused or could not run; the files (and the error) stay in the store.
    #[error("{error} (script kept: {script})")]
    Sbatch {
        /// What sbatch said.
        error: String,
        /// The batch script, for a look or a manual `sbatch`.
        script: String,
    },
}

/// Writes the submission into the store (its cells, tasks, script and record) and sends it
/// with `sbatch`; returns the job id, which the record then holds too.
pub fn submit(store: &Store, sp: SubmitPlan) -> Result<String, SubmitError> {
    store.check_writable()?;
    // Each task finds its cell by hash in the store: write the cells the store lacks.
    for c in &sp.cells {
        store.write_cell(c)?;
    }
    store.write_submission_file(
        &sp.name,
        TASKS_FILE,
        super::render_tasks(&sp.tasks).as_bytes(),
    )?;
    store.create_submission_subdir(&sp.name, LOGS_DIR)?;
    let script_path = store.write_submission_file(&sp.name, SCRIPT_FILE, sp.script.as_bytes())?;
    let mut sub = sp.submission;
    let record = |sub: &Submission| -> Result<(), SubmitError> {
        let mut bytes = serde_json::to_vec_pretty(sub).expect("a submission serialises");
        bytes.push(b'\n');
        store.write_submission_file(&sp.name, SUBMISSION_FILE, &bytes)?;
        Ok(())
    };
    record(&sub)?;
    match super::sbatch(&script_path) {
        Ok(id) => {
            sub.job_id = Some(id.clone());
            record(&sub)?;
            Ok(id)
        }
        Err(e) => {
            sub.error = Some(e.clone());
            record(&sub)?;
            Err(SubmitError::Sbatch {
                error: e,
                script: script_path.display().to_string(),
            })
        }
    }
}
