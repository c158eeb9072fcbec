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

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::str::FromStr;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::store::{LockInfo, Store, StoreError};

mod submit;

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

/// How long a Slurm client command may take before it is given up on.
const TOOL_TIMEOUT: Duration = Duration::from_secs(20);

/// A Slurm time limit, in whole seconds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct TimeLimit(pub u64);

impl FromStr for TimeLimit {
    type Err = String;
    /// Slurm's forms: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!("time limit '{s}': expected MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS")
        };
        let num = |t: &str| -> Result<u64, String> {
            if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) {
                return Err(bad());
            }
            t.parse().map_err(|_| bad())
        };
        let s = s.trim();
        let secs = match s.split_once('-') {
            Some((d, rest)) => {
                let parts: Vec<&str> = rest.split(':').collect();
                let (h, m, sec) = match parts.as_slice() {
                    [h] => (num(h)?, 0, 0),
                    [h, m] => (num(h)?, num(m)?, 0),
                    [h, m, sec] => (num(h)?, num(m)?, num(sec)?),
                    _ => return Err(bad()),
                };
                num(d)? * 86_400 + h * 3600 + m * 60 + sec
            }
            None => {
                let parts: Vec<&str> = s.split(':').collect();
                match parts.as_slice() {
                    [m] => num(m)? * 60,
                    [m, sec] => num(m)? * 60 + num(sec)?,
                    [h, m, sec] => num(h)? * 3600 + num(m)? * 60 + num(sec)?,
                    _ => return Err(bad()),
                }
            }
        };
        if secs == 0 {
            return Err(format!("time limit '{s}': must be positive"));
        }
        Ok(TimeLimit(secs))
    }
}

impl fmt::Display for TimeLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (d, r) = (self.0 / 86_400, self.0 % 86_400);
        let (h, m, s) = (r / 3600, r % 3600 / 60, r % 60);
        if d > 0 {
            write!(f, "{d}-{h:02}:{m:02}:{s:02}")
        } else {
            write!(f, "{h:02}:{m:02}:{s:02}")
        }
    }
}

/// The default time limit for tasks whose longest estimate is `longest_hours`: twice that
/// plus 15 minutes, rounded up to 5 minutes. Generous on purpose: a task that runs out
/// checkpoints and the next submission resumes it, but that costs a queue wait.
pub fn default_time_limit(longest_hours: f64) -> TimeLimit {
    let secs = (longest_hours.max(0.0) * 3600.0 * 2.0 + 900.0).ceil() as u64;
    TimeLimit(secs.div_ceil(300) * 300)
}

/// Memory per task in MiB for runs whose replay memories hold `transitions` transitions of
/// `obs_dim` + `act_dim` floats (obs, next obs, action, reward, terminal as f32): twice the
/// largest replay (growth and the copy made when resuming from a checkpoint) plus 1 GiB for
/// the rest, rounded up to 512 MiB. At 1M transitions: Humanoid 7 GiB, Ant 3 GiB, Walker2d
/// and HalfCheetah 1.5 GiB.
pub fn default_mem_mib(runs: impl IntoIterator<Item = (usize, usize, u64)>) -> u64 {
    let largest = runs
        .into_iter()
        .map(|(obs, act, n)| n * (2 * obs as u64 + act as u64 + 2) * 4)
        .max()
        .unwrap_or(0);
    let mib = (2 * largest).div_ceil(1 << 20) + 1024;
    mib.div_ceil(512) * 512
}

/// Checks a `--mem` value as Slurm takes it: a number with an optional K, M, G or T suffix.
pub fn check_mem(s: &str) -> Result<String, String> {
    let t = s.trim();
    let digits = t.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    let ok = !digits.is_empty()
        && t.len() - digits.len() <= 1
        && digits.bytes().all(|b| b.is_ascii_digit())
        && digits.parse::<u64>().is_ok_and(|n| n > 0);
    if ok {
        Ok(t.to_ascii_uppercase())
    } else {
        Err(format!(
            "--mem {s}: expected a positive size like 4096M or 8G"
        ))
    }
}

/// Seconds before the time limit at which the script asks Slurm for SIGTERM: a tenth of the
/// limit, between 1 and 5 minutes (half the limit for limits under 2 minutes).
pub fn signal_lead(limit: TimeLimit) -> u64 {
    if limit.0 < 120 {
        (limit.0 / 2).max(1)
    } else {
        (limit.0 / 10).clamp(60, 300)
    }
}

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

/// What the script needs.
#[derive(Clone, Debug)]
pub struct ScriptParams<'a> {
    /// Job name (and submission directory name).
    pub name: &'a str,
    /// Number of tasks (array 0..tasks-1).
    pub tasks: usize,
    /// At most this many tasks at once (`%N`).
    pub array_max: Option<u32>,
    /// Time limit per task.
    pub time: TimeLimit,
    /// CPUs per task.
    pub cpus: u32,
    /// Memory per task (`--mem`), as Slurm takes it.
    pub mem: &'a str,
    /// Partition.
    pub partition: Option<&'a str>,
    /// The binary, absolute.
    pub bin: &'a Path,
    /// The store root, absolute.
    pub store: &'a Path,
    /// The submission directory, absolute.
    pub dir: &'a Path,
    /// `--checkpoint-every` of the tasks.
    pub checkpoint_every: u32,
    /// Variables to export in the script (the robot models' folder).
    pub env: Vec<(String, String)>,
}

/// `'...'` for the shell.
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The sbatch array script.
pub fn render_script(p: &ScriptParams<'_>) -> String {
    let q = |path: &Path| shell_quote(&path.to_string_lossy());
    let mut s = String::new();
    s.push_str("#!/bin/bash\n");
    s.push_str(&format!(
        "# Written by `wsrl grid submit --slurm`: one array task per run of the grid that was not\n\
         # done. {TASKS_FILE} beside this file maps each task to a cell hash, a seed index\n\
         # and the epochs to take the run to.\n\
         # A task stopped by SIGTERM (time limit, scancel, preemption) checkpoints and exits;\n\
         # `wsrl grid submit` again resumes what is left.\n"
    ));
    s.push_str(&format!("#SBATCH --job-name={}\n", p.name));
    let mut array = format!("0-{}", p.tasks.saturating_sub(1));
    if let Some(m) = p.array_max {
        array.push_str(&format!("%{m}"));
    }
    s.push_str(&format!("#SBATCH --array={array}\n"));
    s.push_str("#SBATCH --ntasks=1\n");
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", p.cpus));
    s.push_str(&format!("#SBATCH --mem={}\n", p.mem));
    s.push_str(&format!("#SBATCH --time={}\n", p.time));
    s.push_str(&format!(
        "#SBATCH --signal=B:TERM@{}\n",
        signal_lead(p.time)
    ));
    if let Some(part) = p.partition {
        s.push_str(&format!("#SBATCH --partition={part}\n"));
    }
    let logs = p.dir.join(LOGS_DIR);
    s.push_str(&format!(
        "#SBATCH --output={}/%A_%a.out\n",
        logs.to_string_lossy()
    ));
    s.push_str("#SBATCH --open-mode=append\n");
    s.push_str("set -euo pipefail\n");
    s.push_str("# One run is one thread: keep every library to the CPUs Slurm gave.\n");
    s.push_str(
        "export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 RAYON_NUM_THREADS=1\n",
    );
    for (k, v) in &p.env {
        s.push_str(&format!("export {k}={}\n", shell_quote(v)));
    }
    s.push_str(&format!("tasks={}\n", q(&p.dir.join(TASKS_FILE))));
    s.push_str("task=${SLURM_ARRAY_TASK_ID:?not run as an array task}\n");
    s.push_str(
        "line=$(awk -F'\\t' -v t=\"$task\" '$1 == t { print $2 \" \" $3 \" \" $4 }' \"$tasks\")\n",
    );
    s.push_str("if [ -z \"$line\" ]; then echo \"task $task is not in $tasks\" >&2; exit 2; fi\n");
    s.push_str("read -r cell seed epochs <<<\"$line\"\n");
    s.push_str(
        "echo \"wsrl: task $task (job ${SLURM_JOB_ID:-?}): cell $cell seed $seed on $(hostname) at $(date -u +%FT%TZ)\" >&2\n",
    );
    s.push_str(&format!(
        "exec {} grid run-one \"$cell\" --seed \"$seed\" --epochs \"$epochs\" --store {} \\\n    --submission {} --task \"$task\" --checkpoint-every {}\n",
        q(p.bin),
        q(p.store),
        p.name,
        p.checkpoint_every
    ));
    s
}

/// `tasks.tsv`: a header, then `task<TAB>cell<TAB>seed<TAB>epochs<TAB>env<TAB>arch` per task.
pub fn render_tasks(tasks: &[Task]) -> String {
    let mut s = String::from("task\tcell\tseed\tepochs\tenv\tarch\n");
    for t in tasks {
        s.push_str(&format!(
            "{}\t{}\t{}\t{}\t{}\t{}\n",
            t.task, t.cell, t.seed, t.epochs, t.env, t.arch
        ));
    }
    s
}

/// A job name for a submission of `stem` now: `wsrl-<stem>-<UTC time>-<4 hex>`.
pub fn job_name(stem: &str) -> String {
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '-'
            }
        })
        .take(40)
        .collect();
    let now = crate::store::manifest::now_rfc3339();
    // 2026-05-01T12:34:56.789Z -> 20260501-123456
    let digits: String = now.chars().filter(char::is_ascii_digit).collect();
    let stamp = format!("{}-{}", &digits[..8], &digits[8..14]);
    let salt = blake3::hash(format!("{now}-{}", std::process::id()).as_bytes()).to_hex();
    format!("wsrl-{clean}-{stamp}-{}", &salt[..4])
}

/// Runs a Slurm client command with a deadline. `None` if it is not on PATH.
fn tool(program: &str, args: &[String]) -> Option<Result<std::process::Output, String>> {
    let mut child = match Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return None,
        Err(e) => return Some(Err(format!("{program}: {e}"))),
    };
    let t0 = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => {
                return Some(
                    child
                        .wait_with_output()
                        .map_err(|e| format!("{program}: {e}")),
                );
            }
            Ok(None) if t0.elapsed() < TOOL_TIMEOUT => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Some(Err(format!(
                    "{program} did not answer within {} s",
                    TOOL_TIMEOUT.as_secs()
                )));
            }
            Err(e) => return Some(Err(format!("{program}: {e}"))),
        }
    }
}

/// Submits `script` with `sbatch --parsable`; returns the job id.
pub fn sbatch(script: &Path) -> Result<String, String> {
    let out = tool(
        "sbatch",
        &[
            "--parsable".to_string(),
            script.to_string_lossy().into_owned(),
        ],
    )
    .ok_or_else(|| "sbatch is not on PATH".to_string())??;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        return Err(format!("sbatch failed ({}): {}", out.status, stderr.trim()));
    }
    // "<id>" or "<id>;<cluster>".
    let id = stdout
        .lines()
        .map(str::trim)
        .rfind(|l| !l.is_empty())
        .and_then(|l| l.split(';').next())
        .unwrap_or("")
        .to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!(
            "sbatch answered no job id: {:?} {:?}",
            stdout.trim(),
            stderr.trim()
        ));
    }
    Ok(id)
}

/// A task's state as Slurm (or the task itself) tells it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TaskState {
    /// `<array job>_<task>`.
    pub job: String,
    /// Slurm's state (PENDING, RUNNING, COMPLETED, CANCELLED, TIMEOUT, ...), or the task's
    /// own outcome when Slurm no longer knows the job.
    pub state: String,
    /// Exit code as Slurm shows it (`0:0`), if known.
    pub exit_code: Option<String>,
    /// Where it came from: `squeue`, `sacct`, `sacct -c`, `task record`.
    pub source: &'static str,
}

impl TaskState {
    /// True while Slurm may still start or is running the task.
    pub fn is_active(&self) -> bool {
        self.source != "task record" && is_active_state(&self.state)
    }
}

fn is_active_state(state: &str) -> bool {
    let s = state.split_whitespace().next().unwrap_or("");
    matches!(
        s,
        "PENDING"
            | "RUNNING"
            | "CONFIGURING"
            | "COMPLETING"
            | "SUSPENDED"
            | "REQUEUED"
            | "REQUEUE_FED"
            | "REQUEUE_HOLD"
            | "RESIZING"
            | "SIGNALING"
            | "STAGE_OUT"
            | "STOPPED"
            | "RESV_DEL_HOLD"
    )
}

/// Every recorded submission of the store that has a job id, oldest first, with the task
/// records present.
pub fn submissions(store: &Store) -> Result<Vec<(Submission, Vec<TaskRecord>)>, StoreError> {
    let mut out = Vec::new();
    for name in store.submission_names()? {
        let Some(bytes) = store.read_submission_file(&name, SUBMISSION_FILE)? else {
            continue;
        };
        let Ok(sub) = serde_json::from_slice::<Submission>(&bytes) else {
            continue;
        };
        if sub.job_id.is_none() {
            continue;
        }
        let mut records = Vec::new();
        for t in &sub.tasks {
            if let Some(b) = store.read_submission_file(&name, &TaskRecord::file_name(t.task))?
                && let Ok(r) = serde_json::from_slice::<TaskRecord>(&b)
            {
                records.push(r);
            }
        }
        out.push((sub, records));
    }
    out.sort_by(|a, b| a.0.submitted.cmp(&b.0.submitted));
    Ok(out)
}

/// Parses `<job>_<task>` (a single task, not a range).
fn split_task_id(id: &str) -> Option<(String, u32)> {
    let (j, t) = id.trim().split_once('_')?;
    if j.is_empty() || !j.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((j.to_string(), t.parse().ok()?))
}

/// States of the tasks of `subs`, keyed by (array job id, task id). Asks `squeue`, `sacct`
/// and `sacct -c` where they are on PATH; `notes` gets what could not be asked.
pub fn task_states(
    subs: &[(Submission, Vec<TaskRecord>)],
    notes: &mut Vec<String>,
) -> BTreeMap<(String, u32), TaskState> {
    let mut states: BTreeMap<(String, u32), TaskState> = BTreeMap::new();
    let ids: Vec<String> = subs.iter().filter_map(|(s, _)| s.job_id.clone()).collect();
    if ids.is_empty() {
        return states;
    }
    let wanted = |j: &str| ids.iter().any(|i| i == j);
    // 1. squeue: live jobs, and finished ones for MinJobAge.
    let args = [
        "-h",
        "-r",
        "-t",
        "all",
        "-o",
        "%F|%K|%T|%r",
        "-j",
        &ids.join(","),
    ]
    .map(String::from);
    match tool("squeue", &args) {
        None => notes.push("squeue is not on PATH: no live Slurm states".into()),
        Some(Err(e)) => notes.push(e),
        Some(Ok(out)) => {
            // Exit 1 with "Invalid job id" when none of the jobs is known any more.
            for line in String::from_utf8_lossy(&out.stdout).lines() {
                let f: Vec<&str> = line.split('|').collect();
                if let [job, task, state, ..] = f.as_slice()
                    && wanted(job)
                    && let Ok(t) = task.parse::<u32>()
                {
                    states.insert(
                        (job.to_string(), t),
                        TaskState {
                            job: format!("{job}_{t}"),
                            state: state.to_string(),
                            exit_code: None,
                            source: "squeue",
                        },
                    );
                }
            }
        }
    }
    // 2. sacct (accounting storage); without it, 3. sacct -c (the job completion file).
    let args = [
        "-n",
        "-P",
        "-X",
        "-o",
        "JobID,State,ExitCode",
        "-j",
        &ids.join(","),
    ]
    .map(String::from);
    let sacct_ok = match tool("sacct", &args) {
        None => {
            notes.push("sacct is not on PATH: no states of finished tasks".into());
            return with_records(states, subs);
        }
        Some(Ok(out)) if out.status.success() => {
            for line in String::from_utf8_lossy(&out.stdout).lines() {
                let f: Vec<&str> = line.split('|').collect();
                if let [id, state, exit, ..] = f.as_slice()
                    && let Some((job, t)) = split_task_id(id)
                    && wanted(&job)
                {
                    states.entry((job.clone(), t)).or_insert(TaskState {
                        job: format!("{job}_{t}"),
                        state: state.to_string(),
                        exit_code: Some(exit.to_string()),
                        source: "sacct",
                    });
                }
            }
            true
        }
        _ => false,
    };
    if !sacct_ok {
        // Array tasks appear there under their own job ids, which the tasks recorded.
        let mut raw: BTreeMap<String, (String, u32)> = BTreeMap::new();
        for (sub, recs) in subs {
            let Some(job) = &sub.job_id else { continue };
            for r in recs {
                if let Some(own) = &r.slurm_job_id {
                    raw.insert(own.clone(), (job.clone(), r.task));
                }
            }
        }
        if !raw.is_empty() {
            let list: Vec<String> = raw.keys().cloned().collect();
            let args = [
                "-c",
                "-n",
                "-P",
                "-o",
                "JobID,State,ExitCode",
                "-j",
                &list.join(","),
            ]
            .map(String::from);
            match tool("sacct", &args) {
                Some(Ok(out)) if out.status.success() => {
                    // The file may hold several attempts of a job id (requeues): the last wins.
                    for line in String::from_utf8_lossy(&out.stdout).lines() {
                        let f: Vec<&str> = line.split('|').collect();
                        if let [id, state, exit, ..] = f.as_slice()
                            && let Some((job, t)) = raw.get(id.trim())
                        {
                            let key = (job.clone(), *t);
                            if states.get(&key).is_some_and(|s| s.source == "squeue") {
                                continue;
                            }
                            states.insert(
                                key,
                                TaskState {
                                    job: format!("{job}_{t}"),
                                    state: state.to_string(),
                                    exit_code: Some(exit.to_string()),
                                    source: "sacct -c",
                                },
                            );
                        }
                    }
                }
                Some(Ok(out)) => notes.push(format!(
                    "sacct and sacct -c both failed: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                )),
                Some(Err(e)) => notes.push(e),
                None => {}
            }
        }
    }
    with_records(states, subs)
}

/// Fills in tasks Slurm no longer knows from their own records.
fn with_records(
    mut states: BTreeMap<(String, u32), TaskState>,
    subs: &[(Submission, Vec<TaskRecord>)],
) -> BTreeMap<(String, u32), TaskState> {
    for (sub, recs) in subs {
        let Some(job) = &sub.job_id else { continue };
        for r in recs {
            states
                .entry((job.clone(), r.task))
                .or_insert_with(|| TaskState {
                    job: format!("{job}_{}", r.task),
                    state: match &r.outcome {
                        Some(o) => o.clone(),
                        None => format!("started on {} at {}, no end recorded", r.host, r.started),
                    },
                    exit_code: r.exit_code.map(|c| format!("{c}")),
                    source: "task record",
                });
        }
    }
    states
}

/// For each run (cell hex, seed): the newest submission's task for it and its state.
pub fn run_tasks(
    subs: &[(Submission, Vec<TaskRecord>)],
    states: &BTreeMap<(String, u32), TaskState>,
) -> BTreeMap<(String, u32), TaskState> {
    let mut out = BTreeMap::new();
    for (sub, _) in subs {
        let Some(job) = &sub.job_id else { continue };
        for t in &sub.tasks {
            let st = states
                .get(&(job.clone(), t.task))
                .cloned()
                .unwrap_or_else(|| TaskState {
                    job: format!("{job}_{}", t.task),
                    state: "unknown (Slurm no longer lists it; never started?)".into(),
                    exit_code: None,
                    source: "none",
                });
            // Later submissions (sorted oldest first) override earlier ones.
            out.insert((t.cell.clone(), t.seed), st);
        }
    }
    out
}

/// Whether the Slurm job holding `lock` has ended, so that its lock can be broken: a lock
/// taken inside job J on another node, J no longer active. `None` if that cannot be told
/// (no job id in the lock, no `squeue`, or it failed).
pub fn lock_holder_ended(lock: &LockInfo) -> Option<bool> {
    let job = lock.slurm_job.as_deref()?;
    // A lock of this very job: an earlier attempt of a requeued job, or another step of a
    // job that spans nodes. squeue cannot tell them apart, so leave it (a later submission,
    // with another job id, can).
    if std::env::var("SLURM_JOB_ID").ok().as_deref() == Some(job) {
        return None;
    }
    let args = ["-h", "-j", job, "-o", "%T"].map(String::from);
    let out = match tool("squeue", &args)? {
        Ok(o) => o,
        Err(_) => return None,
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        // Purged from slurmctld's memory: long over.
        return stderr.contains("Invalid job id").then_some(true);
    }
    let states: Vec<&str> = stdout.split_whitespace().collect();
    Some(!states.iter().any(|s| is_active_state(s)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_parse_every_slurm_form_and_print_back() {
        let cases = [
            ("30", 1800, "00:30:00"),
            ("5:30", 330, "00:05:30"),
            ("01:00:00", 3600, "01:00:00"),
            ("2-0", 172_800, "2-00:00:00"),
            ("1-12:30", 131_400, "1-12:30:00"),
            ("1-00:00:05", 86_405, "1-00:00:05"),
            ("48:00:00", 172_800, "2-00:00:00"),
        ];
        for (s, secs, shown) in cases {
            let t: TimeLimit = s.parse().unwrap();
            assert_eq!(t, TimeLimit(secs), "{s}");
            assert_eq!(t.to_string(), shown, "{s}");
            assert_eq!(shown.parse::<TimeLimit>().unwrap(), t);
        }
        for bad in [
            "",
            "0",
            "1:2:3:4",
            "a:00",
            "-1",
            "1-",
            "1-2:3:4:5",
            "00:00:00",
        ] {
            assert!(bad.parse::<TimeLimit>().is_err(), "{bad}");
        }
    }

    #[test]
    fn default_limits_are_generous_and_round() {
        assert_eq!(default_time_limit(0.0), TimeLimit(900));
        assert_eq!(default_time_limit(0.001), TimeLimit(1200));
        // Humanoid 3M at the reference rate (450 steps/s): 1.85 h -> 2 x 1.85 h + 15 min.
        let t = default_time_limit(3e6 / 450.0 / 3600.0);
        assert_eq!(t.to_string(), "04:00:00");
        assert_eq!(signal_lead(TimeLimit(900)), 90);
        assert_eq!(signal_lead(TimeLimit(60)), 30);
        assert_eq!(signal_lead(TimeLimit(86_400)), 300);
    }

    fn tasks() -> Vec<Task> {
        (0..3)
            .map(|i| Task {
                task: i,
                cell: format!("{:064x}", i + 10),
                seed: i * 2,
                epochs: 100,
                env: "HalfCheetah-v2".into(),
                arch: "baseline".into(),
            })
            .collect()
    }

    #[test]
    fn the_script_maps_its_task_id_to_the_run_through_the_task_file() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("slurm/wsrl-x");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(TASKS_FILE), render_tasks(&tasks())).unwrap();
        let bin = d.path().join("fake wsrl");
        std::fs::write(&bin, "#!/bin/sh\necho \"$@\"\n").unwrap();
        let exec = <std::fs::Permissions as std::os::unix::fs::PermissionsExt>::from_mode(0o755);
        std::fs::set_permissions(&bin, exec).unwrap();
        let store = d.path().join("it's the store");
        let script = render_script(&ScriptParams {
            name: "wsrl-x",
            tasks: 3,
            array_max: Some(2),
            time: TimeLimit(900),
            cpus: 1,
            mem: "2G",
            partition: Some("short"),
            bin: &bin,
            store: &store,
            dir: &dir,
            checkpoint_every: 10,
            env: vec![("WSRL_ASSETS".into(), "/a b/assets".into())],
        });
        for line in [
            "#SBATCH --job-name=wsrl-x",
            "#SBATCH --array=0-2%2",
            "#SBATCH --cpus-per-task=1",
            "#SBATCH --mem=2G",
            "#SBATCH --time=00:15:00",
            "#SBATCH --signal=B:TERM@90",
            "#SBATCH --partition=short",
            "export WSRL_ASSETS='/a b/assets'",
        ] {
            assert!(script.lines().any(|l| l == line), "{line} in\n{script}");
        }
        std::fs::write(dir.join(SCRIPT_FILE), &script).unwrap();
        let out = Command::new("bash")
            .arg(dir.join(SCRIPT_FILE))
            .env("SLURM_ARRAY_TASK_ID", "2")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            format!(
                "grid run-one {:064x} --seed 4 --epochs 100 --store {} --submission wsrl-x --task 2 --checkpoint-every 10",
                12,
                store.display()
            )
        );
        let out = Command::new("bash")
            .arg(dir.join(SCRIPT_FILE))
            .env("SLURM_ARRAY_TASK_ID", "7")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
    }

    #[test]
    fn memory_follows_the_largest_replay() {
        assert_eq!(
            default_mem_mib([(376, 17, 1_000_000)]),
            7 * 1024,
            "Humanoid"
        );
        assert_eq!(default_mem_mib([(111, 8, 1_000_000)]), 3 * 1024, "Ant");
        assert_eq!(
            default_mem_mib([(17, 6, 1_000_000), (17, 6, 2000)]),
            1536,
            "Walker2d"
        );
        assert_eq!(default_mem_mib([(376, 17, 2000)]), 1536, "smoke");
        assert_eq!(default_mem_mib([]), 1024);
        assert_eq!(check_mem("8g").unwrap(), "8G");
        assert_eq!(check_mem("4096").unwrap(), "4096");
        for bad in ["", "G", "0", "8GB", "-1G", "1.5G"] {
            assert!(check_mem(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn job_names_are_valid_submission_names() {
        let n = job_name("figure 3/x");
        assert!(n.starts_with("wsrl-figure-3-x-"), "{n}");
        let d = tempfile::tempdir().unwrap();
        let store = Store::open(d.path()).unwrap();
        store
            .write_submission_file(&n, SUBMISSION_FILE, b"{}")
            .unwrap();
    }

    #[test]
    fn task_ids_and_states() {
        assert_eq!(split_task_id("123_4"), Some(("123".into(), 4)));
        assert_eq!(split_task_id("123_[5-9]"), None);
        assert_eq!(split_task_id("123"), None);
        assert!(is_active_state("RUNNING"));
        assert!(!is_active_state("CANCELLED by 0"));
        assert!(!is_active_state("COMPLETED"));
    }
}
