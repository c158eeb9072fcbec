//! Policy files (issue 37): a done run keeps its final actor as `policy.safetensors`, `wsrl
//! store pack` ships it, and `wsrl play` on the packed run replays the run's last evaluation
//! to the recorded returns bit for bit, so the published file is provably the policy behind
//! the numbers: DDPG's, SAC's and PPO's. A run without one gets it at pack time from its final
//! checkpoint (the same bytes); a packed run from before says plainly it has none; the DDPG
//! files published with `results/paper-1000` still read and write back byte for byte; the
//! docs' numpy forward pass gets the same first action.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::grid_cli::{BIN, grid, spec, walk};

/// HalfCheetah and Ant (planar legs and four hips), the baseline and a shared architecture.
const SPEC: &str = "name = \"policies\"\nenvs = [\"HalfCheetah-v2\", \"Ant-v2\"]\n\
                    archs = [\"baseline\", \"commander2-controller2\"]\nepochs = 2\nseeds = [0]\n\
                    [hyperparameters]\ncycles_per_epoch = 4\neval_episodes = 2\n";

/// SAC on HalfCheetah, the baseline and a shared architecture: small networks, training
/// from the 151st step of the first epoch, two evaluation episodes an epoch.
const SAC_SPEC: &str = "name = \"policies-sac\"\nalgorithm = \"sac\"\nenvs = [\"HalfCheetah-v2\"]\n\
                        archs = [\"baseline\", \"commander2-controller2\"]\nepochs = 2\nseeds = [0]\n\
                        [hyperparameters]\nlearning_starts = 150\nbatch_size = 32\nactor_width = 32\n\
                        critic_width = 32\nsteps_per_epoch = 200\neval_episodes = 2\n";

/// PPO likewise: rollouts of 150 steps in epochs of 200, so both epochs update.
const PPO_SPEC: &str = "name = \"policies-ppo\"\nalgorithm = \"ppo\"\nenvs = [\"HalfCheetah-v2\"]\n\
                        archs = [\"baseline\", \"commander2-controller2\"]\nepochs = 2\nseeds = [0]\n\
                        [hyperparameters]\nn_steps = 150\nbatch_size = 64\nn_epochs = 3\n\
                        actor_width = 32\nvalue_width = 32\nsteps_per_epoch = 200\neval_episodes = 2\n";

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

/// A store with the DDPG spec's four runs done (each keeps its policy and final checkpoint).
fn trained_store() -> (tempfile::TempDir, PathBuf) {
    trained_store_of(SPEC)
}

/// A store with the runs of spec `body` done.
fn trained_store_of(body: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = spec(tmp.path(), "policies", body);
    let runs = tmp.path().join("runs");
    let out = grid(&spec, &runs, &["--jobs", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (tmp, runs)
}

/// Packs `runs` into `packed` and checks that the packed store ships `n` policy files of
/// `algorithm`, each of which replays its run's last (`epochs`-th) evaluation bit for bit
/// (`wsrl play --check`); returns them.
fn pack_and_replay(runs: &Path, packed: &Path, n: usize, algorithm: &str) -> Vec<PathBuf> {
    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[runs, packed]);
    assert_eq!(code, 0, "{err}");
    assert!(!text.contains("without a policy file"), "{text}");
    let shipped = policy_files(packed);
    assert_eq!(shipped.len(), n, "{shipped:?}");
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
        assert_eq!(doc["algorithm"], algorithm, "{text}");
        assert_eq!(doc["same_bits"], true, "{text}");
        let recorded = &doc["recorded"]["returns"];
        assert_eq!(&doc["evaluations"][0]["returns"], recorded, "{text}");
        assert_eq!(doc["epoch"], 2);
    }
    shipped
}

/// Removes the first of `written` (the store's policy files) and packs `runs` again: the
/// file is re-made from the run's final checkpoint, byte for byte.
fn remade_from_the_final_checkpoint(tmp: &Path, runs: &Path, written: &[PathBuf]) {
    let first = written[0].clone();
    let original = std::fs::read(&first).expect("policy");
    std::fs::remove_file(&first).expect("remove");
    let again = tmp.join("again");
    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[runs, &again]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("policy files taken from final checkpoints: 1 runs"),
        "{text}"
    );
    assert!(
        std::fs::read(&first).expect("re-made") == original,
        "bytes differ"
    );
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
    let shipped = pack_and_replay(&runs, &packed, 4, "ddpg");

    // A run done without a policy file gets it from its final checkpoint at pack time: the
    // same bytes as the runner wrote.
    remade_from_the_final_checkpoint(tmp.path(), &runs, &written);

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

    explained_and_replayed_under_other_physics(&old_run);
}

/// `--explain` tells the recorded episodes one by one; `--physics` replays them under MuJoCo
/// 1.50's model options, which is no longer the recorded evaluation (so `--check` is refused),
/// and an unknown option is named.
fn explained_and_replayed_under_other_physics(run: &Path) {
    let (code, text, err) = wsrl(&["play", "{}", "--explain", "--check", "--json"], &[run]);
    assert_eq!(code, 0, "{err}");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("json");
    let eval = &doc["evaluations"][0];
    let episodes = eval["episodes"].as_array().expect("episodes told");
    assert_eq!(episodes.len(), eval["returns"].as_array().unwrap().len());
    for (e, (r, l)) in episodes.iter().zip(
        eval["returns"]
            .as_array()
            .unwrap()
            .iter()
            .zip(eval["lengths"].as_array().unwrap()),
    ) {
        assert_eq!((&e["ret"], &e["length"]), (r, l), "{e}");
        assert!(e["ended"].is_string() && e["at_bound"].is_number(), "{e}");
    }
    assert_eq!(doc["physics"], "MuJoCo 3.17 as it is");

    let (code, text, err) = wsrl(&["play", "{}", "--physics", "mujoco150"], &[run]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("replayed under physics margins=max, capsules=cylinder, not the cell's"),
        "{text}"
    );
    let (code, _, err) = wsrl(&["play", "{}", "--physics", "mujoco150", "--check"], &[run]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("differ by design"), "{err}");
    let (code, _, err) = wsrl(&["play", "{}", "--physics", "contact_margin=max"], &[run]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("unknown field `contact_margin`"), "{err}");
}

/// SAC and PPO runs ship their policy as DDPG's do: the Gaussian's mean through SAC's tanh
/// or PPO's clip, PPO's with its `VecNormalize` statistics in f64; the packed runs replay
/// their last evaluations bit for bit, and a run without its file gets the same bytes from
/// its final checkpoint.
#[test]
fn sac_and_ppo_packed_runs_replay_their_last_evaluation_bit_for_bit() {
    for (body, algorithm, rule) in [
        (SAC_SPEC, "sac", "tanh-mean"),
        (PPO_SPEC, "ppo", "clip-mean"),
    ] {
        let (tmp, runs) = trained_store_of(body);
        let written = policy_files(&runs);
        assert_eq!(written.len(), 2, "{algorithm}: {written:?}");
        let shipped = pack_and_replay(&runs, &tmp.path().join("results"), 2, algorithm);
        for p in &shipped {
            let (policy, _) = wsrl::store::policy::read(p).expect("reads");
            assert_eq!(policy.action_rule.name(), rule);
        }
        remade_from_the_final_checkpoint(tmp.path(), &runs, &written);
    }
}

/// The DDPG policy files published with `results/paper-1000` still read, and write back to
/// the same bytes: adding SAC's and PPO's rules changed nothing of what DDPG's files are.
#[test]
fn the_published_ddpg_policy_files_read_and_write_back_byte_for_byte() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/paper-1000");
    let files = policy_files(&root);
    assert!(
        !files.is_empty(),
        "no policy files under {}",
        root.display()
    );
    for p in &files {
        let bytes = std::fs::read(p).expect("read");
        let (policy, origin) =
            wsrl::store::policy::decode(&bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!(policy.algorithm, "ddpg");
        let again = wsrl::store::policy::encode(&policy, &origin).expect("encode");
        assert!(again == bytes, "{}: the bytes differ", p.display());
    }
}

/// The docs' numpy forward pass (`scripts/policy_numpy.py`) on the first observation of each
/// run's last evaluation in `runs` gives our action, to float32 rounding (numpy's matrix
/// products sum in another order than ours): the largest difference, in action bounds.
fn numpy_difference(runs: &Path) -> f64 {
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
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/policy_numpy.py");
    let mut worst = 0.0f64;
    let files = policy_files(runs);
    assert!(!files.is_empty(), "no policy files");
    for p in files {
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
    worst
}

#[test]
fn the_numpy_snippet_gets_the_same_first_action() {
    let (_tmp, runs) = trained_store();
    let worst = numpy_difference(&runs);
    eprintln!("numpy vs wsrl first action (DDPG): largest difference {worst:.2e}");
    assert!(
        worst < 1e-5,
        "numpy's action differs from ours by {worst:.2e}"
    );
}

/// As for DDPG, for SAC's rule (raw observations, the mean's tanh) and PPO's (f64
/// statistics, the clipped mean).
#[test]
fn the_numpy_snippet_gets_the_same_first_action_for_sac_and_ppo() {
    for (body, algorithm) in [(SAC_SPEC, "sac"), (PPO_SPEC, "ppo")] {
        let (_tmp, runs) = trained_store_of(body);
        let worst = numpy_difference(&runs);
        eprintln!("numpy vs wsrl first action ({algorithm}): largest difference {worst:.2e}");
        assert!(
            worst < 1e-5,
            "{algorithm}: numpy's action differs from ours by {worst:.2e}"
        );
    }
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
