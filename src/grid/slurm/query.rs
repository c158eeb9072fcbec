//! Talking to Slurm's clients: `sbatch` to submit, and `squeue`, `sacct` and `sacct -c` (then
//! the tasks' own records) for what the tasks of the store's submissions are doing, each
//! client call with a deadline.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::{SUBMISSION_FILE, Submission, TaskRecord};
use crate::store::{LockInfo, Store, StoreError};

/// How long a Slurm client command may take before it is given up on.
const TOOL_TIMEOUT: Duration = Duration::from_secs(20);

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
    fn task_ids_and_states() {
        assert_eq!(split_task_id("123_4"), Some(("123".into(), 4)));
        assert_eq!(split_task_id("123_[5-9]"), None);
        assert_eq!(split_task_id("123"), None);
        assert!(is_active_state("RUNNING"));
        assert!(!is_active_state("CANCELLED by 0"));
        assert!(!is_active_state("COMPLETED"));
    }
}
