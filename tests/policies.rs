//! Policy files (issue 37): a done run keeps its final actor as `policy.safetensors`, `wsrl
//! store pack` ships it, and `wsrl play` on the packed run replays the run's last evaluation
//! to the recorded returns bit for bit, so the published file is provably the policy behind
//! the numbers. A run without one gets it at pack time from its final checkpoint (the same
//! bytes); a packed run from before says plainly it has none; the docs' numpy forward pass
//! gets the same first action.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::grid_cli::{BIN, grid, spec, walk};

/// HalfCheetah and Ant (planar legs and four hips), the baseline and a shared architecture.
const SPEC: &str = "name = \"policies\"\nenvs = [\"HalfCheetah-v2\", \"Ant-v2\"]\n\
                    archs = [\"baseline\", \"commander2-controller2\"]\nepochs = 2\nseeds = [0]\n\
                    [hyperparameters]\ncycles_per_epoch = 4\neval_episodes = 2\n";

fn wsrl(args: &[&str], paths: &[&Path]) -> (i32, String, String) {
    let mut cmd = Command::new(BIN);
    let mut paths = paths.iter();
    for a in args {
        if *a == "{}" {
            cmd.arg(paths.next().expect("a path for {}"));
        } else {
            cmd.arg(a);
        }
    }
    let out = cmd.output().expect("wsrl runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn policy_files(root: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = walk(root)
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n == "policy.safetensors"))
        .collect();
    v.sort();
    v
}

/// A store with the spec's four runs done (each keeps its policy and final checkpoint).
fn trained_store() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = spec(tmp.path(), "policies", SPEC);
    let runs = tmp.path().join("runs");
    let out = grid(&spec, &runs, &["--jobs", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (tmp, runs)
}

#[test]
fn a_packed_runs_policy_replays_its_last_evaluation_bit_for_bit() {
    let (tmp, runs) = trained_store();
    let written = policy_files(&runs);
    assert_eq!(
        written.len(),
        4,
        "every done run keeps its policy: {written:?}"
    );

    let packed = tmp.path().join("results");
    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[&runs, &packed]);
    assert_eq!(code, 0, "{err}");
    assert!(!text.contains("without a policy file"), "{text}");
    let shipped = policy_files(&packed);
    assert_eq!(shipped.len(), 4, "{shipped:?}");
    for p in &shipped {
        let bytes = std::fs::metadata(p).expect("size").len();
        eprintln!("{}: {bytes} bytes", p.display());
        assert!(bytes < 300_000, "a few hundred KB at most: {bytes}");
    }

    // Every packed run's policy replays its last evaluation: the same bits, episode by episode.
    for p in &shipped {
        let run = p.parent().expect("run dir");
        let (code, text, err) = wsrl(&["play", "{}", "--check", "--json"], &[run]);
        assert_eq!(code, 0, "{}: {text}\n{err}", run.display());
        let doc: serde_json::Value = serde_json::from_str(&text).expect("json");
        assert_eq!(doc["same_bits"], true, "{text}");
        let recorded = &doc["recorded"]["returns"];
        assert_eq!(&doc["evaluations"][0]["returns"], recorded, "{text}");
        assert_eq!(doc["epoch"], 2);
    }

    // A run done without a policy file gets it from its final checkpoint at pack time: the
    // same bytes as the runner wrote.
    let first = written[0].clone();
    let original = std::fs::read(&first).expect("policy");
    std::fs::remove_file(&first).expect("remove");
    let again = tmp.path().join("again");
    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[&runs, &again]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("policy files taken from final checkpoints: 1 runs"),
        "{text}"
    );
    assert!(
        std::fs::read(&first).expect("re-made") == original,
        "bytes differ"
    );

    // A packed run from before policy files says so, and packing adds the policy to it.
    let old_run = shipped[0].parent().expect("run").to_path_buf();
    std::fs::remove_file(&shipped[0]).expect("remove");
    let (code, _, err) = wsrl(&["play", "{}"], &[&old_run]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("this run has no policy file"), "{err}");
    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[&runs, &packed]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("policy added to"), "{text}");
    assert_eq!(policy_files(&packed).len(), 4);

    // Bad input: not a run.
    let (code, _, err) = wsrl(&["play", "{}"], &[tmp.path()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no run here"), "{err}");
}

/// The docs' numpy forward pass (`scripts/policy_numpy.py`) on the first observation of the
/// last evaluation gives our action, to float32 rounding (numpy's matrix products sum in
/// another order than ours).
#[test]
fn the_numpy_snippet_gets_the_same_first_action() {
    let deps = std::env::var_os("WSRL_DEPS").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".deps"),
        PathBuf::from,
    );
    let python = deps.join("venv/bin/python");
    assert!(
        python.exists(),
        "needs the Python venv at {}: run `just setup-venv`",
        python.display()
    );
    let (_tmp, runs) = trained_store();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/policy_numpy.py");
    let mut worst = 0.0f64;
    for p in policy_files(&runs) {
        let run = p.parent().expect("run");
        let (code, text, err) = wsrl(&["play", "{}", "--json"], &[run]);
        assert_eq!(code, 0, "{err}");
        let doc: serde_json::Value = serde_json::from_str(&text).expect("json");
        let ours: Vec<f64> = serde_json::from_value(doc["first_action"].clone()).expect("action");
        let obs = doc["first_observation"].to_string();
        let out = Command::new(&python)
            .arg(&script)
            .arg(&p)
            .arg("--obs")
            .arg(&obs)
            .output()
            .expect("python runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let theirs: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let theirs: Vec<f64> = serde_json::from_value(theirs["action"].clone()).expect("action");
        assert_eq!(ours.len(), theirs.len());
        let high = doc["robot"]
            .as_str()
            .map_or(1.0, |r| if r == "Humanoid-v2" { 0.4 } else { 1.0 });
        for (a, b) in ours.iter().zip(&theirs) {
            worst = worst.max((a - b).abs() / high);
        }
        assert!(
            ours.iter().any(|a| a.abs() > 1e-3),
            "a trivial action proves nothing"
        );
    }
    eprintln!("numpy vs wsrl first action: largest difference {worst:.2e}");
    assert!(
        worst < 1e-5,
        "numpy's action differs from ours by {worst:.2e}"
    );
}

/// A TD3 run ships its actor too (issue 38): tanh outputs times the action bound, raw
/// observations; `wsrl play --check` on the packed run re-makes its last evaluation's bits.
/// Small networks and a short warm-up so that the actor has been trained by epoch 2.
#[test]
fn a_packed_td3_runs_policy_replays_its_last_evaluation_bit_for_bit() {
    const TD3: &str = "name = \"td3-policies\"\nalgorithm = \"td3\"\nenvs = [\"HalfCheetah-v2\"]\n\
                       archs = [\"baseline\", \"commander2-controller2\"]\nepochs = 2\n\
                       seeds = [0]\n[hyperparameters]\nlearning_starts = 300\nbatch_size = 32\n\
                       actor_widths = [32, 24]\ncritic_widths = [32, 24]\n\
                       steps_per_epoch = 400\neval_episodes = 2\n";
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = spec(tmp.path(), "td3-policies", TD3);
    let runs = tmp.path().join("runs");
    let out = grid(&spec, &runs, &["--jobs", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let packed = tmp.path().join("results");
    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[&runs, &packed]);
    assert_eq!(code, 0, "{err}");
    assert!(!text.contains("without a policy file"), "{text}");
    let shipped = policy_files(&packed);
    assert_eq!(shipped.len(), 2, "{shipped:?}");
    for p in &shipped {
        let run = p.parent().expect("run dir");
        let (code, text, err) = wsrl(&["play", "{}", "--check", "--json"], &[run]);
        assert_eq!(code, 0, "{}: {text}\n{err}", run.display());
        let doc: serde_json::Value = serde_json::from_str(&text).expect("json");
        assert_eq!(doc["same_bits"], true, "{text}");
        assert_eq!(
            &doc["evaluations"][0]["returns"], &doc["recorded"]["returns"],
            "{text}"
        );
        assert_eq!(doc["epoch"], 2);
    }
}
