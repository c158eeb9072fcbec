//! The batch script of a submission and what goes into it: time limits in Slurm's forms,
//! each task's default time and memory, the SIGTERM lead before the limit, the job name, and
//! the task file the script maps its array task id through.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use super::{LOGS_DIR, TASKS_FILE, Task};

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

#[cfg(test)]
mod tests {
    use std::process::Command;

    use super::super::{SCRIPT_FILE, SUBMISSION_FILE};
    use super::*;
    use crate::store::Store;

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
}
