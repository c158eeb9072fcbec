//! `wsrl diff` end to end: two runs of the same code are "same bits" everywhere; code that
//! differs in one deliberate change is told apart (changed, from the right epoch); the exit
//! codes of `--fail-on`; a report folder that embeds its side diffs like the store.
//!
//! How "code that differs" is made without a second build: store B is written by this test
//! through the store API, under the original cell's hash, from runs of the library `Trainer`
//! in which one thing is changed from epoch 2 on: the critic's output kernel is no longer
//! L2-regularised (the quirk option `critic_l2_output` toggled, as a fix to that quirk would
//! do). The cell's spec, and so its hash, stays the original one: exactly what two builds of
//! the project running the same experiment file would produce. Epoch 1 is bit-identical to
//! store A's, so the diff must find the curves parting at epoch 2.

use std::path::Path;
use std::process::Command;

use wsrl::ddpg::Trainer;
use wsrl::diff::{SeedStatus, Side, Verdict};
use wsrl::run::{MemorySink, RunSetup};
use wsrl::spec::{Cell, resolve_file};
use wsrl::store::Store;
use wsrl::store::manifest::param_digest;

const BIN: &str = env!("CARGO_BIN_EXE_wsrl");

const SPEC: &str = r#"
envs = ["HalfCheetah-v2"]
archs = ["baseline"]
epochs = 2
seeds = [0, 1]
"#;

fn write_spec(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("one.toml");
    std::fs::write(&p, SPEC).expect("write spec");
    p
}

fn grid(spec: &Path, store: &Path) {
    let out = Command::new(BIN)
        .args(["grid", "run"])
        .arg(spec)
        .arg("--store")
        .arg(store)
        .args(["--quiet", "--jobs", "2"])
        .output()
        .expect("wsrl runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn diff(a: &Path, b: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(BIN)
        .arg("diff")
        .arg(a)
        .arg(b)
        .args(extra)
        .output()
        .expect("wsrl runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `cell` seed by seed with the changed code and writes the runs into `store`.
fn run_changed_code(cell: &Cell, store: &Path) {
    let store = Store::open(store).expect("store");
    for &seed_index in &cell.seeds {
        let setup = RunSetup {
            robot: cell.spec.env,
            arch: cell.spec.arch,
            cfg: cell.spec.ddpg().expect("a DDPG cell").clone(),
            seed: cell.spec.seed_rule.derive(seed_index),
            physics: cell.spec.physics,
        };
        let mut sink = MemorySink::default();
        let mut first = Trainer::new(setup).expect("trainer");
        first.train(1, &mut sink).expect("epoch 1");
        // The deliberate change, from epoch 2 on.
        let mut snap = first.snapshot();
        snap.setup.cfg.critic_l2_output = false;
        let replay = first.replay_since(0);
        let mut trainer = Trainer::from_snapshot(snap, &replay).expect("continues");
        trainer.train(cell.epochs, &mut sink).expect("epoch 2");
        let st = trainer.learner_state();
        let params = [
            ("actor", &st.actor),
            ("actor_target", &st.actor_target),
            ("critic", &st.critic),
            ("critic_target", &st.critic_target),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), param_digest(v)))
        .collect();
        // Under the original cell: same experiment, other code.
        let handle = store
            .begin_run(
                &cell.spec,
                seed_index,
                cell.epochs,
                &wsrl::env::mujoco_version(),
            )
            .expect("begin run");
        handle
            .finish_with_params(&sink.records, params)
            .expect("finish");
    }
}

#[test]
fn two_runs_of_the_same_code_are_same_bits_everywhere() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = write_spec(tmp.path());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    grid(&spec, &a);
    grid(&spec, &b);

    let (code, out, err) = diff(&a, &b, &["--fail-on", "changed"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("no bit changed"), "{out}");
    assert!(
        out.contains("1 cells: 1 same bits. Seeds: 2 identical, 0 changed"),
        "{out}"
    );

    let (code, json, err) = diff(&a, &b, &["--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).expect("--json is JSON");
    let cells = v["cells"].as_array().expect("cells");
    assert_eq!(cells.len(), 1);
    assert_eq!(cells[0]["verdict"], "same_bits");
    assert_eq!(cells[0]["identical"], 2);
    assert_eq!(v["headline"]["attribution"], "no_change");
    assert_eq!(v["headline"]["bits_changed"], false);

    // A report folder embedding store A's side diffs against store B like A itself.
    let report = tmp.path().join("report");
    std::fs::create_dir_all(&report).expect("mkdir");
    let side = Side::from_store(&Store::open(&a).expect("store"), None).expect("side");
    let mut doc = serde_json::json!({ "title": "a report" });
    doc[wsrl::diff::REPORT_KEY] = serde_json::to_value(&side).expect("side serialises");
    std::fs::write(report.join("report.json"), doc.to_string()).expect("write report.json");
    let (code, out, err) = diff(&report, &b, &["--fail-on", "changed"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("(report: 1 cells, 2 runs)"), "{out}");
    assert!(out.contains("no bit changed"), "{out}");

    // A report of fewer seeds of the same cell (its hash leaves the seeds out) embeds the runs
    // it reports, not every run the store holds of the cell.
    let one_seed = tmp.path().join("one-seed.toml");
    std::fs::write(&one_seed, SPEC.replace("seeds = [0, 1]", "seeds = [1]")).expect("write");
    let out_dir = tmp.path().join("report-one-seed");
    let out = Command::new(BIN)
        .arg("report")
        .arg(&one_seed)
        .arg("--store")
        .arg(&a)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .expect("wsrl runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("report.json")).expect("report.json"))
            .expect("JSON");
    let cells = doc[wsrl::diff::REPORT_KEY]["cells"]
        .as_array()
        .expect("cells");
    assert_eq!(cells.len(), 1);
    let seeds: Vec<_> = cells[0]["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .map(|r| r["seed_index"].as_u64())
        .collect();
    assert_eq!(seeds, [Some(1)]);
}

#[test]
fn one_deliberate_change_of_code_is_told_apart() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = write_spec(tmp.path());
    let cell = resolve_file(&spec, None).expect("spec").cells.remove(0);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    grid(&spec, &a);
    run_changed_code(&cell, &b);

    // The library view.
    let load = |p: &Path| Side::from_store(&Store::open(p).expect("store"), None).expect("side");
    let d = wsrl::diff::diff(&load(&a), &load(&b));
    assert_eq!(d.cells.len(), 1);
    let c = &d.cells[0];
    assert_eq!(c.hash, cell.hash.to_hex(), "matched by spec hash");
    assert_eq!((c.identical, c.changed), (0, 2));
    for s in &c.seeds {
        match &s.status {
            SeedStatus::Changed {
                first_epoch,
                fields,
                max_abs_diff,
                max_diff_epoch,
                notes,
            } => {
                assert_eq!(
                    *first_epoch,
                    Some(2),
                    "seed {}: epoch 1 is the same code",
                    s.seed_index
                );
                assert!(fields.iter().any(|f| f == "critic_loss"), "{fields:?}");
                assert!(
                    !fields.iter().any(|f| f == "epoch" || f == "step"),
                    "{fields:?}"
                );
                assert_eq!(*max_diff_epoch, Some(2));
                assert!(*max_abs_diff > 0.0);
                assert!(
                    notes
                        .iter()
                        .any(|n| n.starts_with("final parameters differ")),
                    "{notes:?}"
                );
            }
            other => panic!("seed {}: {other:?}", s.seed_index),
        }
    }
    // Two seeds a side: the exact permutation test cannot go below 1/3, so never significant.
    assert_eq!(c.verdict, Verdict::WithinNoise);
    assert!(d.headline.bits_changed);

    // The command line: table, exit codes, JSON, HTML.
    let (code, out, err) = diff(&a, &b, &[]);
    assert_eq!(code, Some(0), "no --fail-on: exit 0\n{err}");
    assert!(out.contains("bits changed"), "{out}");
    assert!(out.contains("seed 0: changed from epoch 2"), "{out}");
    assert!(out.contains("seed 1: changed from epoch 2"), "{out}");
    assert!(out.contains("within noise"), "{out}");

    let (code, _, err) = diff(&a, &b, &["--fail-on", "changed"]);
    assert_eq!(code, Some(1), "--fail-on changed is met\n{err}");
    assert!(err.contains("--fail-on changed is met"), "{err}");
    let (code, _, err) = diff(&a, &b, &["--fail-on", "significant"]);
    assert_eq!(code, Some(0), "--fail-on significant is not met\n{err}");

    let html = tmp.path().join("html");
    let (code, json, err) = diff(&a, &b, &["--json", "--out", html.to_str().expect("utf-8")]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).expect("--json is JSON");
    assert_eq!(v["cells"][0]["verdict"], "within_noise");
    assert_eq!(v["cells"][0]["seeds"][0]["status"]["kind"], "changed");
    assert_eq!(v["cells"][0]["seeds"][0]["status"]["first_epoch"], 2);
    let page = std::fs::read_to_string(html.join("index.html")).expect("index.html");
    assert!(
        page.contains("<svg") && page.contains("Changed cells"),
        "an overlaid chart"
    );
    assert!(page.contains("seed 0: changed from epoch 2"));
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(html.join("diff.json")).expect("diff.json"))
            .expect("JSON");
    assert_eq!(written, v);

    // Swapped sides tell the same story.
    let (code, out, _) = diff(&b, &a, &["--fail-on", "changed"]);
    assert_eq!(code, Some(1));
    assert!(out.contains("changed from epoch 2"), "{out}");
}

#[test]
fn what_is_neither_a_store_nor_a_report_is_bad_input() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (code, _, err) = diff(&tmp.path().join("nope"), tmp.path(), &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no such file or directory"), "{err}");
    let report = tmp.path().join("r");
    std::fs::create_dir_all(&report).expect("mkdir");
    std::fs::write(report.join("report.json"), "{}").expect("write");
    let (code, _, err) = diff(&report, tmp.path(), &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("diff_input"), "{err}");
    let (code, _, err) = diff(tmp.path(), tmp.path(), &[]);
    assert_eq!(code, Some(2), "two empty stores: {err}");
}
