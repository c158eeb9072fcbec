//! Golden snapshots that pin determinism: two epochs of each robot with
//! `commander2-controller2`, seed index 0, as
//!
//! - the library runs them (`Trainer` + `MemorySink`, in this process), and
//! - the grid runs them (`wsrl grid run` with `--jobs 1` and `--jobs 2`, and once killed with
//!   SIGKILL after a checkpoint and resumed),
//!
//! must all give the values in `golden/runs.snap`: per-epoch eval returns at full precision
//! (shortest round-trip decimal and the f64 bits), a digest of every value of every epoch's
//! record (wall time aside) and BLAKE3 digests of the final parameters.
//!
//! Golden values only hold on the platform they were recorded on: MuJoCo and the matrix
//! kernels may take other paths on another CPU, another libm or another MuJoCo build. The
//! platform is recorded in `golden/platform.json`; when this machine differs, the tests say
//! so and skip the comparison with the golden values (the grid runs are still compared with
//! each other). To re-record on purpose (a deliberate numerical change, or a new reference
//! machine):
//!
//! ```text
//! WSRL_GOLDEN_RECORD=1 INSTA_UPDATE=always cargo test --test golden_runs
//! ```

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wsrl::ddpg::Trainer;
use wsrl::run::{EpochRecord, MemorySink, RunSetup};
use wsrl::spec::{Cell, resolve_str};
use wsrl::store::manifest::param_digest;
use wsrl::store::{RunState, Store};

mod common;
use common::golden_applies;

const BIN: &str = env!("CARGO_BIN_EXE_wsrl");

/// The golden grid: every robot, one architecture, two epochs, seed index 0.
const GOLDEN_SPEC: &str = r#"
name = "golden"
envs = ["Walker2d-v2", "HalfCheetah-v2", "Ant-v2", "Humanoid-v2"]
archs = ["commander2-controller2"]
epochs = 2
seeds = [0]
"#;

/// The robot whose grid run is killed and resumed.
const KILLED: &str = "HalfCheetah-v2";

fn cells() -> Vec<Cell> {
    resolve_str(GOLDEN_SPEC, Path::new("golden.toml"), None)
        .expect("golden spec resolves")
        .cells
}

// ---------------------------------------------------------------------------------------------
// The golden values

/// One run's golden block: eval returns, records digest, final parameter digests.
fn block(cell: &Cell, records: &[EpochRecord], params: &[(&str, String)]) -> String {
    let mut s = format!(
        "{} {} seed index 0 (seed {}), cell {}\n",
        cell.spec.env.id(),
        cell.spec.arch.id(),
        cell.spec.seed_rule.derive(0),
        cell.hash.short()
    );
    for r in records {
        s.push_str(&format!(
            "  epoch {} eval_return {:?} ({:#018x})\n",
            r.epoch,
            r.eval_return,
            r.eval_return.to_bits()
        ));
    }
    let fps: Vec<[u8; 32]> = records.iter().map(wsrl::diff::epoch_fingerprint).collect();
    s.push_str(&format!(
        "  records        {}\n",
        wsrl::diff::records_digest(&fps)
    ));
    for (k, v) in params {
        s.push_str(&format!("  {k:<14} {v}\n"));
    }
    s
}

fn assert_golden(blocks: &[String]) {
    let text = blocks.concat();
    insta::with_settings!({
        snapshot_path => "../golden",
        prepend_module_to_snapshot => false,
        description => "2 epochs of each robot, commander2-controller2, seed index 0: eval returns, records digest (wall time aside), final parameter digests; valid on golden/platform.json",
        omit_expression => true,
    }, {
        insta::assert_snapshot!("runs", text);
    });
}

const PARAMS: [&str; 4] = ["actor", "actor_target", "critic", "critic_target"];

#[test]
fn library_runs_give_the_golden_values() {
    let t = Instant::now();
    let blocks: Vec<String> = cells()
        .iter()
        .map(|cell| {
            let setup = RunSetup {
                robot: cell.spec.env,
                arch: cell.spec.arch,
                cfg: cell.spec.ddpg().expect("a DDPG cell").clone(),
                seed: cell.spec.seed_rule.derive(0),
                physics: cell.spec.physics,
            };
            let mut trainer = Trainer::new(setup).expect("trainer builds");
            let mut sink = MemorySink::default();
            trainer.train(cell.epochs, &mut sink).expect("trains");
            let st = trainer.learner_state();
            let params: Vec<(&str, String)> = PARAMS
                .into_iter()
                .zip([&st.actor, &st.actor_target, &st.critic, &st.critic_target])
                .map(|(k, v)| (k, param_digest(v)))
                .collect();
            block(cell, &sink.records, &params)
        })
        .collect();
    eprintln!("library runs: {:.1} s", t.elapsed().as_secs_f64());
    if golden_applies() {
        assert_golden(&blocks);
    }
}

// ---------------------------------------------------------------------------------------------
// The same through the grid

fn grid_command(spec: &Path, store: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(["grid", "run"])
        .arg(spec)
        .arg("--store")
        .arg(store)
        .arg("--quiet")
        .args(extra);
    c
}

fn check(out: std::process::Output, what: &str) {
    assert!(
        out.status.success(),
        "wsrl grid run {what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The golden block of every cell in `store` (all must be done), in spec order.
fn store_blocks(store: &Path, cells: &[Cell]) -> Vec<String> {
    let store = Store::open(store).expect("store");
    cells
        .iter()
        .map(|cell| {
            let st = store.run_state(&cell.hash, 0, cell.epochs);
            assert!(
                matches!(st, RunState::Done { .. }),
                "{}: {st}",
                cell.spec.env
            );
            let records = store.read_records(&cell.hash, 0).expect("records");
            let m = store
                .read_manifest(&cell.hash, 0)
                .expect("manifest")
                .expect("present");
            let params: Vec<(&str, String)> = PARAMS
                .into_iter()
                .map(|k| (k, m.final_params.get(k).cloned().unwrap_or_default()))
                .collect();
            block(cell, &records, &params)
        })
        .collect()
}

fn has_checkpoint(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|rd| {
        rd.flatten().any(|e| {
            let p = e.path();
            if p.is_dir() {
                has_checkpoint(&p)
            } else {
                e.file_name().to_string_lossy().starts_with("checkpoint-")
            }
        })
    })
}

#[test]
fn grid_runs_with_one_or_two_jobs_and_after_kill_9_give_the_golden_values() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = tmp.path().join("golden.toml");
    std::fs::write(&spec, GOLDEN_SPEC).expect("write spec");
    let cells = cells();

    // --jobs 1 and --jobs 2 side by side (they share nothing but the machine).
    let t = Instant::now();
    let spawn = |store: &str, jobs: &str| {
        grid_command(&spec, &tmp.path().join(store), &["--jobs", jobs])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn")
    };
    let (j1, j2) = (spawn("jobs1", "1"), spawn("jobs2", "2"));
    check(j1.wait_with_output().expect("wait"), "--jobs 1");
    check(j2.wait_with_output().expect("wait"), "--jobs 2");
    let t12 = t.elapsed();

    // One robot, killed with SIGKILL once its first checkpoint exists, then resumed.
    let killed = tmp.path().join("killed");
    let only = format!("env={KILLED}");
    let mut child = grid_command(
        &spec,
        &killed,
        &["--jobs", "1", "--checkpoint-every", "1", "--only", &only],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .spawn()
    .expect("spawn");
    let t3 = Instant::now();
    while !has_checkpoint(&killed) && t3.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let was_killed = !child.wait().expect("wait").success();
    check(
        grid_command(&spec, &killed, &["--jobs", "1", "--only", &only])
            .output()
            .expect("wsrl runs"),
        "(resume)",
    );
    eprintln!(
        "grid: --jobs 1 and --jobs 2 side by side {:.1} s, kill -9 and resume {:.1} s{}",
        t12.as_secs_f64(),
        t3.elapsed().as_secs_f64(),
        if was_killed {
            ""
        } else {
            " (the run ended before the kill landed: the resume check is trivial)"
        }
    );

    let (b1, b2) = (
        store_blocks(&tmp.path().join("jobs1"), &cells),
        store_blocks(&tmp.path().join("jobs2"), &cells),
    );
    assert_eq!(b1, b2, "--jobs 1 and --jobs 2 give the same bits");
    let k = cells
        .iter()
        .position(|c| c.spec.env.id() == KILLED)
        .expect("the killed robot is in the golden grid");
    if was_killed {
        let m = Store::open(&killed)
            .expect("store")
            .read_manifest(&cells[k].hash, 0)
            .expect("manifest")
            .expect("present");
        assert_eq!(
            m.sessions.len(),
            2,
            "the killed run was resumed, not redone"
        );
    }
    let resumed = store_blocks(&killed, &cells[k..=k]);
    assert_eq!(resumed[0], b1[k], "killed and resumed gives the same bits");
    if golden_applies() {
        assert_golden(&b1);
    }
}
