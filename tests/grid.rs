//! Grid behaviour end to end through the real binary: results do not depend on `--jobs`,
//! survive `kill -9` and Ctrl-C with bit-identical results after resuming, fall back past a
//! corrupt checkpoint, and a diverging seed is marked failed while the grid goes on.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wsrl::spec::resolve_file;
use wsrl::store::{RunState, Store};

mod common;
use common::grid_cli::{
    BIN, grid, grid_command, random_delay, results, spawn_grid, spec, wait_for_checkpoint, walk,
};

const SMALL: &str = r#"
envs = ["HalfCheetah-v2", "Walker2d-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 2
seeds = [0, 1]
"#;

const ONE: &str = r#"
envs = ["HalfCheetah-v2"]
archs = ["commander2-controller1"]
epochs = 5
seeds = [3]
"#;

#[test]
fn runs_do_not_nest_inside_each_other_on_a_worker() {
    // A run that waits inside polars (every checkpoint writes Parquet) must not start another
    // run on its thread meanwhile: nested runs suspend each other, so their recorded wall
    // times would add up to far more than the workers' time. Each worker runs its runs one
    // after another, so the recorded times sum to at most jobs x elapsed.
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(
        tmp.path(),
        "nest",
        r#"
envs = ["HalfCheetah-v2"]
archs = ["baseline"]
epochs = 3
seeds = [0, 1, 2, 3, 4, 5, 6, 7]
"#,
    );
    let store = tmp.path().join("s");
    let t0 = Instant::now();
    let out = grid(&s, &store, &["--jobs", "2", "--checkpoint-every", "1"]);
    let elapsed = t0.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let exp = resolve_file(&s, None).expect("spec resolves");
    let st = Store::open(&store).expect("store");
    let cell = &exp.cells[0];
    let recorded: f64 = cell
        .seeds
        .iter()
        .map(|&seed| {
            st.read_records(&cell.hash, seed)
                .expect("records")
                .last()
                .expect("epochs")
                .wall_s
        })
        .sum();
    eprintln!("8 runs on 2 workers: {recorded:.1} s recorded, {elapsed:.1} s elapsed");
    assert!(
        recorded <= 2.0 * elapsed,
        "runs recorded {recorded:.1} s in {elapsed:.1} s on 2 workers: runs nested"
    );
}

#[test]
fn results_are_bit_identical_whatever_the_number_of_jobs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "small", SMALL);
    let t0 = Instant::now();
    let a = grid(&s, &tmp.path().join("a"), &["--jobs", "1"]);
    let t1 = t0.elapsed();
    let b = grid(&s, &tmp.path().join("b"), &["--jobs", "2"]);
    let t2 = t0.elapsed() - t1;
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    eprintln!(
        "8 runs: --jobs 1 {:.1} s, --jobs 2 {:.1} s, ratio {:.2}",
        t1.as_secs_f64(),
        t2.as_secs_f64(),
        t1.as_secs_f64() / t2.as_secs_f64()
    );
    let (ra, rb) = (
        results(&s, &tmp.path().join("a")),
        results(&s, &tmp.path().join("b")),
    );
    assert_eq!(ra.len(), 8);
    assert_eq!(ra, rb);
    // A second invocation is a cache hit: nothing runs.
    let again = grid(&s, &tmp.path().join("a"), &["--jobs", "2"]);
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("0 completed, 8 already complete"), "{err}");
}

#[test]
fn kill_9_then_resume_gives_the_same_bits_as_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "one", ONE);
    let clean = tmp.path().join("clean");
    assert!(grid(&s, &clean, &[]).status.success());

    let killed = tmp.path().join("killed");
    let mut child = spawn_grid(&s, &killed, &["--checkpoint-every", "1"], Stdio::null());
    assert!(
        wait_for_checkpoint(&killed, Duration::from_secs(120)),
        "a first checkpoint appears"
    );
    let delay = random_delay(1500);
    std::thread::sleep(delay);
    let _ = child.kill(); // SIGKILL
    let _ = child.wait();
    eprintln!("killed {} ms after the first checkpoint", delay.as_millis());
    let resumed = grid(&s, &killed, &["--checkpoint-every", "1"]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(results(&s, &clean), results(&s, &killed));
}

#[test]
fn sigint_checkpoints_exits_nonzero_and_resumes_identically() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "one", ONE);
    let clean = tmp.path().join("clean");
    assert!(grid(&s, &clean, &[]).status.success());

    let store = tmp.path().join("int");
    let child = spawn_grid(&s, &store, &["--checkpoint-every", "100"], Stdio::piped());
    // Let it get into training, then Ctrl-C.
    let t = Instant::now();
    while !walk(&store).iter().any(|p| p.ends_with("manifest.json"))
        && t.elapsed() < Duration::from_secs(60)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(0) {
        eprintln!("the run finished before the interrupt landed; resume check is trivial");
    } else {
        assert_eq!(out.status.code(), Some(130), "{err}");
        assert!(err.contains("interrupted"), "{err}");
        assert!(
            walk(&store)
                .iter()
                .any(|p| p.to_string_lossy().contains("checkpoint-")),
            "checkpointed on interrupt"
        );
    }
    assert!(grid(&s, &store, &[]).status.success());
    assert_eq!(results(&s, &clean), results(&s, &store));
}

#[test]
fn stop_after_checkpoints_at_the_deadline_exits_zero_and_resumes_identically() {
    // Twenty HalfCheetah epochs take well over the 3-second deadline on any machine here.
    let long = ONE.replace("epochs = 5", "epochs = 20");
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "long", &long);
    let clean = tmp.path().join("clean");
    assert!(grid(&s, &clean, &[]).status.success());

    let store = tmp.path().join("stopped");
    let started = Instant::now();
    let out = grid(
        &s,
        &store,
        &["--stop-after", "3s", "--checkpoint-every", "100"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("stopped at --stop-after"), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "stopped at an epoch boundary soon after the deadline, not at the run's end"
    );
    let exp = resolve_file(&s, None).expect("spec");
    let st = Store::open(&store).expect("store");
    let cell = &exp.cells[0];
    match st.run_state(&cell.hash, cell.seeds[0], cell.epochs) {
        RunState::Partial {
            epoch,
            resumes_from,
            ..
        } => assert!(
            epoch < 20 && resumes_from == epoch,
            "stopped at epoch {epoch}, resumes from {resumes_from}: checkpointed where it stopped"
        ),
        other => panic!("expected a checkpointed partial run, found {other:?}"),
    }
    assert!(grid(&s, &store, &[]).status.success());
    assert_eq!(results(&s, &clean), results(&s, &store));
}

#[test]
fn a_corrupt_checkpoint_is_reported_and_skipped_and_results_stay_identical() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "one", ONE);
    let clean = tmp.path().join("clean");
    assert!(grid(&s, &clean, &[]).status.success());

    let store = tmp.path().join("corrupt");
    let mut child = spawn_grid(&s, &store, &["--checkpoint-every", "1"], Stdio::null());
    // Wait for two checkpoints, then kill and flip a byte in the newest.
    let t = Instant::now();
    let checkpoints = |store: &Path| {
        let mut v: Vec<PathBuf> = walk(store)
            .into_iter()
            .filter(|p| {
                let n = p
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                n.starts_with("checkpoint-") && n.ends_with(".bin")
            })
            .collect();
        v.sort();
        v
    };
    while checkpoints(&store).len() < 2 && t.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
    let cps = checkpoints(&store);
    assert!(cps.len() >= 2, "two checkpoints before the kill: {cps:?}");
    let newest = cps.iter().max_by_key(|p| {
        p.file_name().and_then(|n| {
            n.to_string_lossy()
                .trim_start_matches("checkpoint-")
                .trim_end_matches(".bin")
                .parse::<u32>()
                .ok()
        })
    });
    let newest = newest.expect("newest").clone();
    let mut bytes = std::fs::read(&newest).expect("read");
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&newest, &bytes).expect("write");

    let resumed = grid(&s, &store, &[]);
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{err}");
    assert!(
        err.contains("warning")
            && err.contains(&*newest.file_name().expect("name").to_string_lossy()),
        "{err}"
    );
    assert_eq!(results(&s, &clean), results(&s, &store));
}

#[test]
fn a_diverging_seed_is_marked_failed_and_the_grid_goes_on() {
    let tmp = tempfile::tempdir().expect("tmp");
    // An absurd critic learning rate makes the critic's loss overflow within the first epoch.
    let s = spec(
        tmp.path(),
        "diverge",
        r#"
envs = ["HalfCheetah-v2"]
archs = ["baseline"]
epochs = 2
seeds = [0]
[hyperparameters]
critic_lr = 1e30
"#,
    );
    let ok = spec(
        tmp.path(),
        "ok",
        "envs = [\"HalfCheetah-v2\"]\narchs = [\"baseline\"]\nepochs = 1\nseeds = [0]\n",
    );
    let store = tmp.path().join("store");
    let out = Command::new(BIN)
        .args(["grid", "run"])
        .arg(&s)
        .arg(&ok)
        .arg("--store")
        .arg(&store)
        .arg("--quiet")
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("1 completed") && err.contains("1 failed"),
        "{err}"
    );
    let exp = resolve_file(&s, None).expect("spec");
    let st =
        Store::open(&store)
            .expect("store")
            .run_state(&exp.cells[0].hash, 0, exp.cells[0].epochs);
    match st {
        RunState::Failed { reason, epoch } => {
            assert_eq!(epoch, 1);
            assert!(reason.contains("not finite"), "{reason}");
        }
        other => panic!("expected failed, got {other}"),
    }
}

/// `ONE` with both MuJoCo 1.50 model options: a cell whose env is not the default one.
const ONE_MUJOCO_150: &str = r#"
envs = ["HalfCheetah-v2"]
archs = ["commander2-controller1"]
epochs = 5
seeds = [3]
[physics]
contact_margins = "max"
capsule_inertia = "cylinder"
"#;

#[test]
fn a_cell_with_physics_options_resumes_from_its_checkpoint_with_the_same_bits() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "one150", ONE_MUJOCO_150);
    let plain = spec(tmp.path(), "one", ONE);
    let clean = tmp.path().join("clean");
    assert!(grid(&s, &clean, &[]).status.success());
    assert!(grid(&plain, &clean, &[]).status.success());
    // The options reach the env: the same seed learns differently.
    let (with, without) = (results(&s, &clean), results(&plain, &clean));
    assert_ne!(
        with[0].3, without[0].3,
        "physics options change the records"
    );

    let store = tmp.path().join("int");
    let child = spawn_grid(&s, &store, &["--checkpoint-every", "1"], Stdio::null());
    assert!(
        wait_for_checkpoint(&store, Duration::from_secs(120)),
        "a first checkpoint appears"
    );
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().expect("wait");
    let cell = resolve_file(&s, None).unwrap().cells.remove(0);
    if out.status.code() == Some(0) {
        eprintln!("the run finished before the interrupt landed; resume check is trivial");
    } else {
        let state = Store::open(&store)
            .unwrap()
            .run_state(&cell.hash, 3, cell.epochs);
        assert!(matches!(state, RunState::Partial { .. }), "{state}");
        let again = Command::new(BIN)
            .args([
                "grid",
                "run-one",
                &cell.hash.to_hex(),
                "--seed",
                "3",
                "--epochs",
                &cell.epochs.to_string(),
                "--store",
            ])
            .arg(&store)
            .output()
            .expect("wsrl runs");
        let err = String::from_utf8_lossy(&again.stderr);
        assert!(again.status.success(), "{err}");
        assert!(err.contains("done (resumed from epoch"), "{err}");
    }
    assert_eq!(results(&s, &clean), results(&s, &store));
}

#[test]
fn a_grid_without_the_robot_models_says_so_once_and_starts_nothing() {
    // Four runs of two robots: one error before any worker starts, naming the missing file and
    // how to get it, not one per run; the store gets no run.
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "small", SMALL);
    let store = tmp.path().join("s");
    let out = grid_command(&s, &store, &["--jobs", "2"])
        .env("WSRL_ASSETS", tmp.path().join("no-models"))
        .output()
        .expect("wsrl runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.matches("no such file").count(), 1, "{stderr}");
    assert!(
        stderr.contains("no-models/half_cheetah.xml")
            && stderr.contains("just setup")
            && stderr.contains("no run was started"),
        "{stderr}"
    );
    let st = Store::open(&store).expect("store");
    let exp = resolve_file(&s, None).expect("spec resolves");
    for cell in &exp.cells {
        for (seed, _) in cell.runs() {
            assert!(
                matches!(
                    st.run_state(&cell.hash, seed, cell.epochs),
                    RunState::Missing
                ),
                "{} seed {seed} was started",
                cell.hash
            );
        }
    }
}
