//! Hands a grid to Slurm: one array task per unfinished run, each `wsrl grid run-one` against
//! the shared store. Nothing here schedules; Slurm does.
//!
//! A submission lives in the store under `slurm/<job name>/` (see `store/submission.rs`):
//! `job.sbatch` (the array script), `tasks.tsv` (array task -> cell hash, seed index),
//! `submission.json` (the job id and the tasks, for `grid status`), and one `task-<i>.json`
//! per task that started (written by the task: its Slurm job id, host, outcome).
//!
//! Stopping: Slurm sends SIGTERM at the time limit, on `scancel` and on preemption, and
//! SIGKILL `KillWait` seconds later (30 s by default). A run checks the flag at every epoch
//! boundary (an epoch is 1000 env steps, 500 gradient steps and the evaluation: 1-3 s on the
//! reference machine, a few seconds for Humanoid), checkpoints and exits, well within that.
//! The script also asks for SIGTERM [`signal_lead`] seconds before the time limit
//! (`--signal=B:TERM@...`), so a run that reaches its limit always has that margin.
//!
//! Task states come from `squeue` (pending, running, and for `MinJobAge` after the end), then
//! `sacct` (accounting storage), then `sacct -c` (the job completion file of clusters without
//! accounting storage, which names array tasks by their own job ids: the task records map
//! them back), then the task records alone.
//!
//! Here: the files of a submission (`Task`, `Submission`, `TaskRecord`). The batch script and
//! its limits are in `script`, the Slurm clients in `query`, the planning of a submission in
//! `submit`.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

mod query;
mod script;
mod submit;

pub use query::{TaskState, lock_holder_ended, run_tasks, sbatch, submissions, task_states};
pub use script::{
    ScriptParams, TimeLimit, check_mem, default_mem_mib, default_time_limit, job_name,
    render_script, render_tasks, shell_quote, signal_lead,
};
pub use submit::{
    Selection, SlurmView, SubmitError, SubmitOptions, SubmitPlan, plan_submission, select_runs,
    submit, view,
};

/// Format of `submission.json`.
pub const SUBMISSION_FORMAT: u32 = 2;
/// The script's file name in the submission directory.
pub const SCRIPT_FILE: &str = "job.sbatch";
/// The task map's file name.
pub const TASKS_FILE: &str = "tasks.tsv";
/// The submission record's file name.
pub const SUBMISSION_FILE: &str = "submission.json";
/// The task logs' directory in the submission directory.
pub const LOGS_DIR: &str = "logs";

/// One array task: one run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Task {
    /// Array task id (0-based, in plan order).
    pub task: u32,
    /// Full cell hash (hex).
    pub cell: String,
    /// Seed index.
    pub seed: u32,
    /// Epochs to take the run to (cell identities leave them out; 0 in a submission written
    /// before they did, whose cells named their epochs).
    #[serde(default)]
    pub epochs: u32,
    /// Robot id, for humans.
    pub env: String,
    /// Architecture id, for humans.
    pub arch: String,
}

/// `submission.json`: what was submitted, and as which job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// [`SUBMISSION_FORMAT`].
    pub format: u32,
    /// The job name, also the directory name.
    pub name: String,
    /// The array job id `sbatch` answered; `None` if submission failed or was not attempted.
    pub job_id: Option<String>,
    /// Why `sbatch` failed, if it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// When (RFC 3339, UTC).
    pub submitted: String,
    /// Experiment files, as given.
    pub files: Vec<PathBuf>,
    /// `--profile`, if given.
    pub profile: Option<String>,
    /// Time limit per task.
    pub time_limit: String,
    /// CPUs per task.
    pub cpus: u32,
    /// Memory per task.
    #[serde(default)]
    pub mem: String,
    /// Partition, if given.
    pub partition: Option<String>,
    /// The binary the tasks run.
    pub bin: PathBuf,
    /// The tasks.
    pub tasks: Vec<Task>,
}

/// `task-<i>.json`: one array task's own account (the newest attempt).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    /// Array task id.
    pub task: u32,
    /// Cell hash (hex).
    pub cell: String,
    /// Seed index.
    pub seed: u32,
    /// The task's own job id (`SLURM_JOB_ID`: what `sacct -c` shows).
    pub slurm_job_id: Option<String>,
    /// `SLURM_ARRAY_JOB_ID`.
    pub array_job_id: Option<String>,
    /// Host it ran on.
    pub host: String,
    /// Its pid.
    pub pid: u32,
    /// When it started.
    pub started: String,
    /// When it ended, if it did so on its own.
    pub ended: Option<String>,
    /// How it ended ("done", "interrupted at epoch 2", "failed: ...").
    pub outcome: Option<String>,
    /// Its exit code.
    pub exit_code: Option<i32>,
}

impl TaskRecord {
    /// File name of task `task`'s record.
    pub fn file_name(task: u32) -> String {
        format!("task-{task}.json")
    }
}
