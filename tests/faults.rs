//! Faults at scale through the real binary: two and three grid processes on one store share
//! the work and all exit 0 (no run done twice, the store equals one process's); 20 `kill -9`
//! at random moments each leave records that are a prefix of the uninterrupted run's, and the
//! grid resumes to the same bits, also after a kill between the last checkpoint and the
//! finish; a full disk keeps the records computed before the checkpoint that failed.

use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use wsrl::spec::resolve_file;
use wsrl::store::Store;

mod common;
use common::grid_cli::{
    grid, grid_command, grid_status, random_delay, results, spawn_grid, spec, wait_for_checkpoint,
    walk,
};

/// 8 short runs: two robots, two architectures, two seeds.
const EIGHT: &str = r#"
envs = ["HalfCheetah-v2", "Walker2d-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 2
seeds = [0, 1]
"#;

/// The counts of a grid's summary lines: (completed, already complete, finished elsewhere,
/// running elsewhere).
fn summary_counts(stderr: &str) -> (usize, usize, usize, usize) {
    let mut c = (0, 0, 0, 0);
    for line in stderr.lines() {
        let Some(rest) = line.strip_prefix("grid: ") else {
            continue;
        };
        let n = |s: &str| s.split_whitespace().next().and_then(|w| w.parse().ok());
        if rest.contains(" completed, ") {
            c.0 = n(rest).expect("completed count");
            c.1 = rest
                .split(", ")
                .nth(1)
                .and_then(n)
                .expect("already complete count");
        } else if rest.contains("finished by other processes") {
            c.2 = n(rest).expect("finished elsewhere count");
        } else if rest.contains("running elsewhere") {
            c.3 = n(rest).expect("running elsewhere count");
        }
    }
    c
}

/// Every done run of `spec` in `store` ran in exactly one session: nobody did it twice.
fn assert_each_run_ran_once(spec: &std::path::Path, store: &std::path::Path) {
    let exp = resolve_file(spec, None).expect("spec resolves");
    let st = Store::open(store).expect("store");
    for cell in &exp.cells {
        for &seed in &cell.seeds {
            let m = st
                .read_manifest(&cell.hash, seed)
                .expect("manifest")
                .expect("present");
            assert_eq!(
                m.sessions.len(),
                1,
                "{} seed {seed}: sessions {:?}",
                cell.spec.arch,
                m.sessions
            );
        }
    }
}

fn finish(children: Vec<Child>) -> Vec<Output> {
    children
        .into_iter()
        .map(|c| c.wait_with_output().expect("grid ends"))
        .collect()
}

/// `n` grids of `EIGHT` started together on one store, one worker each; their outputs, the
/// spec and the store's path, and the results of a single process on a clean store.
fn concurrent(n: usize, extra: &[&str]) -> (Vec<Output>, tempfile::TempDir) {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "eight", EIGHT);
    let store = tmp.path().join("shared");
    let mut args = vec!["--jobs", "1"];
    args.extend_from_slice(extra);
    let children = (0..n)
        .map(|_| spawn_grid(&s, &store, &args, Stdio::piped()))
        .collect();
    let outs = finish(children);
    let single = tmp.path().join("single");
    let one = grid(&s, &single, &["--jobs", "2"]);
    assert!(one.status.success());
    assert_eq!(results(&s, &single), results(&s, &store));
    assert_each_run_ran_once(&s, &store);
    (outs, tmp)
}

#[test]
fn two_grids_on_one_store_share_the_work_and_both_exit_0() {
    let (outs, _tmp) = concurrent(2, &[]);
    let mut completed = 0;
    for (i, o) in outs.iter().enumerate() {
        let err = String::from_utf8_lossy(&o.stderr);
        eprintln!("grid {i}:\n{err}");
        assert!(o.status.success(), "grid {i} exits 0:\n{err}");
        assert!(!err.contains("error:"), "grid {i}:\n{err}");
        assert!(!err.contains("delete this file"), "grid {i}:\n{err}");
        let (done, cached, _, elsewhere) = summary_counts(&err);
        assert_eq!(
            done + cached + elsewhere,
            8,
            "grid {i} accounts for every run:\n{err}"
        );
        completed += done;
    }
    assert_eq!(completed, 8, "each run completed by exactly one of the two");
}

#[test]
fn three_waiting_grids_on_one_store_each_see_every_run_done() {
    let (outs, _tmp) = concurrent(3, &["--wait"]);
    let mut completed = 0;
    for (i, o) in outs.iter().enumerate() {
        let err = String::from_utf8_lossy(&o.stderr);
        eprintln!("grid {i}:\n{err}");
        assert!(o.status.success(), "grid {i} exits 0:\n{err}");
        let (done, cached, finished_elsewhere, elsewhere) = summary_counts(&err);
        assert_eq!(
            elsewhere, 0,
            "a waiting grid leaves nothing running:\n{err}"
        );
        assert_eq!(
            done + cached + finished_elsewhere,
            8,
            "grid {i} saw every run done:\n{err}"
        );
        completed += done;
    }
    assert_eq!(
        completed, 8,
        "each run completed by exactly one of the three"
    );
}

#[test]
fn a_waiting_grid_resumes_a_run_whose_holder_was_killed() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "six", SIX);
    let clean = tmp.path().join("clean");
    assert!(grid(&s, &clean, &[]).status.success());

    let store = tmp.path().join("shared");
    let mut first = spawn_grid(&s, &store, &["--checkpoint-every", "1"], Stdio::null());
    assert!(
        wait_for_checkpoint(&store, Duration::from_secs(120)),
        "the first grid checkpoints"
    );
    // Freeze the holder at once: alive, its lock held, it cannot finish the run while the
    // second grid looks (on a fast machine it did, within the 1.5 s below).
    // SAFETY: kill(2) on the pid of a child this test spawned and has not yet waited for.
    unsafe { libc::kill(first.id() as i32, libc::SIGSTOP) };
    let second = spawn_grid(
        &s,
        &store,
        &["--wait", "--checkpoint-every", "1"],
        Stdio::piped(),
    );
    // Let the second grid find the run held, then take its holder away.
    std::thread::sleep(Duration::from_millis(1500));
    let _ = first.kill(); // SIGKILL (a stopped process too): the lock stays behind, its pid dead
    let _ = first.wait();
    let out = second.wait_with_output().expect("second grid ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("running elsewhere: "),
        "it found the run held:\n{err}"
    );
    assert_eq!(
        summary_counts(&err),
        (1, 0, 0, 0),
        "it completed the run itself:\n{err}"
    );
    assert_eq!(results(&s, &clean), results(&s, &store));
}

/// 4 runs of 8 epochs, checkpointed every epoch: several seconds of work on 2 workers, so
/// that most of 20 kills land in the middle of it.
const SOAK: &str = r#"
envs = ["HalfCheetah-v2"]
archs = ["baseline", "commander2-controller1"]
epochs = 8
seeds = [0, 1]
"#;

/// What `store` holds of each run of `spec` (records without wall times), as a prefix of
/// `clean`'s: panics at the first record that differs.
fn assert_prefix_of_clean(spec: &std::path::Path, store: &std::path::Path, clean: &Store) -> usize {
    let exp = resolve_file(spec, None).expect("spec resolves");
    let Ok(st) = Store::open(store) else { return 0 };
    let mut persisted = 0;
    for cell in &exp.cells {
        for &seed in &cell.seeds {
            let mut got = st.read_records(&cell.hash, seed).expect("records readable");
            let mut want = clean.read_records(&cell.hash, seed).expect("clean records");
            for r in got.iter_mut().chain(want.iter_mut()) {
                r.wall_s = 0.0;
            }
            assert!(got.len() <= want.len());
            assert_eq!(
                got[..],
                want[..got.len()],
                "{} seed {seed}: records after a kill differ from the uninterrupted run's",
                cell.spec.arch
            );
            persisted += got.len();
        }
    }
    persisted
}

#[test]
fn twenty_kill_9_at_random_moments_resume_to_the_same_bits() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "soak", SOAK);
    let clean_dir = tmp.path().join("clean");
    let t0 = Instant::now();
    assert!(grid(&s, &clean_dir, &["--jobs", "2"]).status.success());
    let clean_ms = t0.elapsed().as_millis() as u64;
    let clean = Store::open(&clean_dir).expect("clean store");

    // Kill after a random 0-17% of a clean grid's time, over and over: every kill lands at
    // a new moment (loading, training, evaluating, checkpointing), and the restarts' own
    // start-up time keeps the grid from finishing within 20 kills. Should it finish anyway
    // (a machine suddenly faster), its results are checked and a fresh store takes the
    // remaining kills.
    let max_ms = (clean_ms / 6).max(100);
    let (mut kills, mut round) = (0, 0);
    let mut store = tmp.path().join("killed-0");
    while kills < 20 {
        let mut child = spawn_grid(
            &s,
            &store,
            &["--jobs", "2", "--checkpoint-every", "1"],
            Stdio::null(),
        );
        let delay = random_delay(max_ms);
        let end = Instant::now() + delay;
        let mut finished = None;
        while Instant::now() < end && finished.is_none() {
            finished = child.try_wait().expect("try_wait");
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Some(status) = finished {
            assert!(status.success(), "round {round}: the grid fails");
            assert_eq!(results(&s, &clean_dir), results(&s, &store));
            eprintln!("round {round}: finished after {kills} kills");
            round += 1;
            store = tmp.path().join(format!("killed-{round}"));
            continue;
        }
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        kills += 1;
        let persisted = assert_prefix_of_clean(&s, &store, &clean);
        eprintln!(
            "kill {kills} after {} ms: {persisted} epochs persisted",
            delay.as_millis()
        );
    }
    let resumed = grid(&s, &store, &["--jobs", "2"]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(results(&s, &clean_dir), results(&s, &store));
}

const SIX: &str = r#"
envs = ["HalfCheetah-v2"]
archs = ["baseline"]
epochs = 6
seeds = [0]
"#;

#[test]
fn a_kill_between_the_last_checkpoint_and_the_finish_is_resumed_to_the_same_bits() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "six", SIX);
    let clean_dir = tmp.path().join("clean");
    assert!(grid(&s, &clean_dir, &[]).status.success());

    // What a SIGKILL leaves in that window (one of the random kills above once hit it): all
    // records and the last epoch's checkpoint on disk, the manifest still "running" without
    // final parameters, the holder dead. Made here from a finished run, deterministically.
    let store = tmp.path().join("killed");
    assert!(grid(&s, &store, &[]).status.success());
    let exp = resolve_file(&s, None).expect("spec resolves");
    let cell = &exp.cells[0];
    let st = Store::open(&store).expect("store");
    let mut m = st
        .read_manifest(&cell.hash, 0)
        .expect("manifest")
        .expect("present");
    assert_eq!(m.checkpoint_epoch, Some(6), "the final checkpoint is kept");
    m.status = wsrl::store::RunStatus::Running;
    m.final_params.clear();
    let path = st.run_dir(&cell.hash, 0).join(wsrl::store::MANIFEST_FILE);
    std::fs::write(&path, serde_json::to_vec_pretty(&m).expect("json")).expect("write");

    let out = grid_status(&s, &store);
    assert!(
        out.contains("seed  0: partial at epoch 6 of 6 (interrupted), not finished: the next grid run finishes it"),
        "not done before it finishes:\n{out}"
    );
    let resumed = grid(&s, &store, &[]);
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{err}");
    assert_eq!(summary_counts(&err).0, 1, "the run is finished:\n{err}");
    assert_eq!(results(&s, &clean_dir), results(&s, &store));
}

#[test]
fn a_full_disk_keeps_the_records_computed_before_the_failed_checkpoint() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "six", SIX);
    let clean_dir = tmp.path().join("clean");
    assert!(grid(&s, &clean_dir, &[]).status.success());
    let clean = Store::open(&clean_dir).expect("clean store");

    // Every replay segment and checkpoint blob fails as on a full disk; records and the
    // manifest (small) still fit, as they often do on a disk that just filled up.
    let store = tmp.path().join("full");
    let full = grid_command(&s, &store, &["--checkpoint-every", "4"])
        .env(wsrl::store::FAULT_NO_SPACE_VAR, "replay-,checkpoint-")
        .output()
        .expect("wsrl runs");
    let err = String::from_utf8_lossy(&full.stderr);
    assert_eq!(full.status.code(), Some(1), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(
        err.contains("the records of epochs 1-4 are kept"),
        "says what it kept:\n{err}"
    );
    assert_eq!(
        assert_prefix_of_clean(&s, &store, &clean),
        4,
        "the 4 epochs computed before the failed checkpoint are on disk"
    );
    let out = grid_status(&s, &store);
    assert!(
        out.contains(
            "partial at epoch 4 of 6 (records kept; resumes from its checkpoint at epoch 0)"
        ),
        "{out}"
    );
    // ... with its last kept evaluation, as the uninterrupted run had it at epoch 4.
    let cell = &resolve_file(&s, None).expect("spec resolves").cells[0];
    let fourth = &clean.read_records(&cell.hash, 0).expect("clean records")[3];
    assert!(
        out.contains(&format!(
            "epoch 4: eval return {:.1} (episodes",
            fourth.eval_return
        )),
        "{out}"
    );
    assert!(
        !walk(&store)
            .iter()
            .any(|p| p.to_string_lossy().ends_with(".tmp")),
        "no temporary file left behind"
    );

    // Space again: the run resumes from its start and ends with the same bits.
    let resumed = grid(&s, &store, &[]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(results(&s, &clean_dir), results(&s, &store));
}
