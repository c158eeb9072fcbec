//! `grid submit --slurm` and `grid run-one` without a cluster: stand-in `sbatch`, `squeue` and
//! `sacct` on PATH, and the job script run by hand as Slurm would run each array task. The
//! real thing (a one-node Slurm, scancel, resubmission) is `just test-slurm`.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use wsrl::spec::resolve_file;
use wsrl::store::{RunState, Store};

const BIN: &str = env!("CARGO_BIN_EXE_wsrl");

const TINY: &str = r#"
name = "tiny"
envs = ["HalfCheetah-v2"]
archs = ["commander2-controller1"]
epochs = 3
seeds = [0, 1]
"#;

/// A folder of stand-in Slurm commands: `sbatch` answers job 4242 and logs its arguments,
/// `squeue` lists job 77 as RUNNING and nothing else, `sacct` has no accounting storage.
fn fake_slurm(dir: &Path) -> PathBuf {
    let bin = dir.join("fake-slurm");
    std::fs::create_dir_all(&bin).unwrap();
    let tools = [
        (
            "sbatch",
            format!(
                "#!/bin/sh\necho \"$@\" >> {}\necho 4242\n",
                dir.join("sbatch.log").display()
            ),
        ),
        (
            "squeue",
            "#!/bin/sh\ncase \" $* \" in *' -j 77 '*) echo RUNNING ;; esac\nexit 0\n".to_string(),
        ),
        (
            "sacct",
            "#!/bin/sh\necho 'Slurm accounting storage is disabled' >&2\nexit 1\n".to_string(),
        ),
    ];
    for (name, body) in tools {
        let p = bin.join(name);
        std::fs::write(&p, body).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    bin
}

fn path_with(fake: &Path) -> String {
    format!(
        "{}:{}",
        fake.display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

fn wsrl(fake: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env("PATH", path_with(fake))
        .env_remove("SLURM_JOB_ID")
        .output()
        .expect("wsrl runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Every run of `spec` in `store`: (arch, seed, records without wall time, digests).
fn results(spec: &Path, store: &Path) -> Vec<(String, u32, String, String)> {
    let exp = resolve_file(spec, None).expect("spec resolves");
    let store = Store::open(store).expect("store");
    let mut out = Vec::new();
    for cell in &exp.cells {
        for &seed in &cell.seeds {
            let state = store.run_state(&cell.hash, seed, cell.epochs);
            assert!(
                matches!(state, RunState::Done { .. }),
                "seed {seed}: {state}"
            );
            let mut recs = store.read_records(&cell.hash, seed).expect("records");
            for r in &mut recs {
                r.wall_s = 0.0;
            }
            let m = store.read_manifest(&cell.hash, seed).unwrap().unwrap();
            assert_eq!(m.final_params.len(), 4);
            out.push((
                cell.spec.arch.to_string(),
                seed,
                format!("{recs:?}"),
                format!("{:?}", m.final_params),
            ));
        }
    }
    out
}

fn the_submission(store: &Path) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(store.join("slurm"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs[0].clone()
}

/// Runs the job script as Slurm runs array task `task` (own job id `job`).
fn task(script: &Path, fake: &Path, task: u32, job: u32) -> std::process::Child {
    Command::new("bash")
        .arg(script)
        .env("PATH", path_with(fake))
        .env("SLURM_ARRAY_TASK_ID", task.to_string())
        .env("SLURM_ARRAY_JOB_ID", "4242")
        .env("SLURM_JOB_ID", job.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("bash runs")
}

#[test]
fn submitted_tasks_reproduce_a_local_run_through_a_sigterm_and_a_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = fake_slurm(tmp.path());
    let spec = tmp.path().join("tiny.toml");
    std::fs::write(&spec, TINY).unwrap();
    let (s, store) = (
        spec.to_str().unwrap(),
        tmp.path().join("store").to_string_lossy().into_owned(),
    );

    // --dry-run: the script on stdout, nothing written, nothing submitted.
    let dry = wsrl(
        &fake,
        &[
            "grid",
            "submit",
            s,
            "--slurm",
            "--store",
            &store,
            "--dry-run",
        ],
    );
    assert!(dry.status.success(), "{}", text(&dry));
    let script = String::from_utf8_lossy(&dry.stdout);
    assert!(script.contains("#SBATCH --array=0-1\n"), "{script}");
    assert!(script.contains("#SBATCH --cpus-per-task=1\n"), "{script}");
    assert!(
        script.contains("grid run-one \"$cell\" --seed \"$seed\" --epochs \"$epochs\""),
        "{script}"
    );
    assert!(!Path::new(&store).exists());
    assert!(!tmp.path().join("sbatch.log").exists());

    let sub = wsrl(
        &fake,
        &[
            "grid",
            "submit",
            s,
            "--slurm",
            "--store",
            &store,
            "--time",
            "5",
            "--partition",
            "short",
        ],
    );
    assert!(sub.status.success(), "{}", text(&sub));
    assert_eq!(String::from_utf8_lossy(&sub.stdout).trim(), "4242");
    let dir = the_submission(Path::new(&store));
    let logged = std::fs::read_to_string(tmp.path().join("sbatch.log")).unwrap();
    assert_eq!(
        logged.trim(),
        format!("--parsable {}", dir.join("job.sbatch").display())
    );
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("submission.json")).unwrap()).unwrap();
    assert_eq!(record["job_id"], "4242");
    assert_eq!(record["time_limit"], "00:05:00");
    assert_eq!(record["tasks"].as_array().unwrap().len(), 2);
    let job = std::fs::read_to_string(dir.join("job.sbatch")).unwrap();
    assert!(job.contains("#SBATCH --partition=short\n"), "{job}");
    assert!(job.contains("#SBATCH --time=00:05:00\n"), "{job}");

    // Task 0 runs through; task 1 gets SIGTERM while it trains, then runs again.
    let script = dir.join("job.sbatch");
    let t0 = task(&script, &fake, 0, 101).wait_with_output().unwrap();
    assert!(t0.status.success(), "task 0: {:?}", t0.status);
    let exp = resolve_file(&spec, None).unwrap();
    let cell = &exp.cells[0];
    let run_dir = Store::open(&store).unwrap().run_dir(&cell.hash, 1);
    let mut child = task(&script, &fake, 1, 102);
    let t = Instant::now();
    while !run_dir.join("lock").exists() {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "task 1 never took its lock"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill(2) on our own child; bash exec'd into wsrl, so this is the run itself.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(75), "interrupted and checkpointed");
    let state = Store::open(&store)
        .unwrap()
        .run_state(&cell.hash, 1, cell.epochs);
    assert!(
        matches!(state, RunState::Partial { epoch: 1 | 2, .. }),
        "{state}"
    );
    let rec: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("task-1.json")).unwrap()).unwrap();
    assert_eq!(rec["slurm_job_id"], "102");
    assert_eq!(rec["exit_code"], 75);
    assert!(
        rec["outcome"].as_str().unwrap().starts_with("interrupted"),
        "{rec}"
    );

    let again = task(&script, &fake, 1, 103).wait_with_output().unwrap();
    assert!(again.status.success(), "task 1 again: {:?}", again.status);

    // Without squeue's or sacct's knowledge, status shows what the tasks recorded.
    let st = wsrl(&fake, &["grid", "status", s, "--store", &store]);
    let out = text(&st);
    assert!(out.contains("[slurm 4242_0 done exit 0]"), "{out}");
    assert!(
        out.contains("[slurm 4242_1 done (resumed from epoch"),
        "{out}"
    );
    assert!(out.contains("sacct and sacct -c both failed"), "{out}");

    // The same bits as a plain local grid run.
    let local = tmp.path().join("local");
    let run = wsrl(
        &fake,
        &[
            "grid",
            "run",
            s,
            "--store",
            local.to_str().unwrap(),
            "--quiet",
        ],
    );
    assert!(run.status.success(), "{}", text(&run));
    assert_eq!(results(&spec, &local), results(&spec, Path::new(&store)));

    // Everything is done: nothing to submit.
    let none = wsrl(&fake, &["grid", "submit", s, "--slurm", "--store", &store]);
    assert!(none.status.success());
    assert!(none.stdout.is_empty());
    assert!(text(&none).contains("nothing to submit"), "{}", text(&none));
}

#[test]
fn run_one_breaks_a_lock_of_another_node_only_once_slurm_says_its_job_ended() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = fake_slurm(tmp.path());
    let spec = tmp.path().join("one.toml");
    std::fs::write(
        &spec,
        TINY.replace("epochs = 3", "epochs = 1")
            .replace("[0, 1]", "[0]"),
    )
    .unwrap();
    let (s, store) = (
        spec.to_str().unwrap(),
        tmp.path().join("store").to_string_lossy().into_owned(),
    );
    let sub = wsrl(&fake, &["grid", "submit", s, "--slurm", "--store", &store]);
    assert!(sub.status.success(), "{}", text(&sub));
    let exp = resolve_file(&spec, None).unwrap();
    let hash = exp.cells[0].hash;
    let run_dir = Store::open(&store).unwrap().run_dir(&hash, 0);
    std::fs::create_dir_all(&run_dir).unwrap();
    let lock = |job: &str| {
        format!(
            r#"{{"pid": 4242, "host": "node-b", "since": "2026-01-01T00:00:00.000Z",
                "proc_start": null, "token": "t-{job}", "slurm_job": "{job}"}}"#
        )
    };
    let short = hash.short();
    let run_one = || {
        wsrl(
            &fake,
            &[
                "grid", "run-one", &short, "--seed", "0", "--epochs", "1", "--store", &store,
            ],
        )
    };

    // Job 77 still runs (says squeue): its lock stands.
    std::fs::write(run_dir.join("lock"), lock("77")).unwrap();
    let held = run_one();
    assert_eq!(held.status.code(), Some(1), "{}", text(&held));
    assert!(text(&held).contains("node-b"), "{}", text(&held));
    assert!(run_dir.join("lock").exists());

    // Job 78 is gone: its lock is broken and the run goes ahead.
    std::fs::write(run_dir.join("lock"), lock("78")).unwrap();
    let ran = run_one();
    assert!(ran.status.success(), "{}", text(&ran));
    assert!(
        text(&ran).contains("removed the lock of Slurm job 78 (pid 4242 on node-b)"),
        "{}",
        text(&ran)
    );
    assert!(matches!(
        Store::open(&store).unwrap().run_state(&hash, 0, 1),
        RunState::Done { epochs: 1 }
    ));
    // A cell the store does not have is bad input.
    let missing = wsrl(
        &fake,
        &[
            "grid",
            "run-one",
            "0123456789ab",
            "--seed",
            "0",
            "--epochs",
            "1",
            "--store",
            &store,
        ],
    );
    assert_eq!(missing.status.code(), Some(2), "{}", text(&missing));
}
