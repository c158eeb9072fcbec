//! Env parity against gymnasium's v4 MuJoCo envs (same MuJoCo 3.17.0, same model files).
//!
//! `scripts/parity.py` (run with `.deps/venv/bin/python`) records reference rollouts; this test
//! replays each through `wsrl env rollout --actions --qpos-qvel --model` and compares every
//! observation entry, the reward, every reward term and the termination flags.
//!
//! How v4 relates to our v2 rules, robot by robot:
//! - HalfCheetah-v4: same observation (`qpos[1:]`, `qvel`), same reward and terms (info
//!   `reward_run`, `reward_ctrl`), no termination.
//! - Walker2d-v4: same observation (qvel clipped to +-10), reward and termination; its info has
//!   no reward terms, so the terms are checked against the v2 formulas only.
//! - Ant-v4 with `use_contact_forces=True`: same 111-entry observation (`qpos[2:]`, `qvel`,
//!   clipped `cfrc_ext`; without the flag v4 would drop the 84 contact entries) and the same
//!   reward (contact weight 5e-4 = v2's 0.5e-3, healthy reward always 1 since it terminates when
//!   unhealthy, same z range). Its info `reward_ctrl` is overwritten with the contact cost, so
//!   `ctrl` and `contact` are checked against the v2 formulas; `forward`/`survive` against
//!   `reward_forward`/`reward_survive` too.
//! - Humanoid-v4: same 376-entry observation (the world body is still included in `cinert`,
//!   `cvel`, `cfrc_ext`), forward `1.25 * dx / dt` = v2's `0.25 * dx / timestep`, same control
//!   cost on `data.ctrl` and alive bonus 5, same termination (`1 < z < 2`), but no impact cost.
//!   So our reward is compared with v4's reward plus the v2 impact term computed from v4's raw
//!   `cfrc_ext`, and with the v2 reward recomputed in Python. Humanoid runs on gymnasium's
//!   humanoid.xml (the 2018 file's left hip differs), passed to our side with `--model`.
//!
//! In every case the v2 terms, reward and termination are also recomputed in Python from the
//! raw MuJoCo data (qpos, xpos, xipos, cfrc_ext, ctrl) after each v4 step and compared.
//! Tolerance: `|ours - theirs| <= 1e-9 * max(1, |theirs|)`; the largest absolute differences
//! per robot are printed.
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

const TOL: f64 = 1e-9;

fn deps_dir() -> PathBuf {
    std::env::var_os("WSRL_DEPS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".deps"))
}

fn read_jsonl(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// Largest absolute differences of one robot, and the number of failed comparisons.
#[derive(Default)]
struct Diffs {
    obs: f64,
    reward: f64,
    terms: f64,
    steps: usize,
    failures: Vec<String>,
}

impl Diffs {
    fn check(&mut self, what: &str, ours: f64, theirs: f64) -> f64 {
        let d = (ours - theirs).abs();
        let within = d <= TOL * theirs.abs().max(1.0); // false for NaN
        if !within && self.failures.len() < 20 {
            self.failures.push(format!(
                "{what}: ours {ours:e}, theirs {theirs:e} (diff {d:e})"
            ));
        }
        d
    }

    fn flag(&mut self, what: &str, ours: bool, theirs: bool) {
        if ours != theirs {
            self.failures
                .push(format!("{what}: ours {ours}, theirs {theirs}"));
        }
    }
}

/// v4 info keys defined the same as one of our terms, per robot (see the module doc).
fn v4_same_terms(robot: &str) -> &'static [(&'static str, &'static str)] {
    match robot {
        "HalfCheetah-v2" => &[("forward", "reward_run"), ("ctrl", "reward_ctrl")],
        "Ant-v2" => &[("forward", "reward_forward"), ("survive", "reward_survive")],
        "Humanoid-v2" => &[
            ("forward", "reward_linvel"),
            ("ctrl", "reward_quadctrl"),
            ("survive", "reward_alive"),
        ],
        _ => &[],
    }
}

fn compare_case(case: &Value, bin: &Path, diffs: &mut Diffs) {
    let dir = PathBuf::from(case["dir"].as_str().expect("dir"));
    let robot = case["robot"].as_str().expect("robot");
    let name = case["case"].as_str().expect("case");
    let out = dir.join("ours.jsonl");
    let status = Command::new(bin)
        .args(["env", "rollout", "--env", robot, "--model"])
        .arg(case["model"].as_str().expect("model"))
        .arg("--actions")
        .arg(dir.join("actions.csv"))
        .arg("--qpos-qvel")
        .arg(dir.join("init.json"))
        .arg("--out")
        .arg(&out)
        .status()
        .expect("run wsrl");
    assert!(
        status.success(),
        "{name}: wsrl env rollout failed ({status})"
    );
    let ours = read_jsonl(&out);
    let theirs = read_jsonl(&dir.join("expected.jsonl"));
    assert_eq!(
        ours.len(),
        theirs.len(),
        "{name}: {} lines vs {} expected",
        ours.len(),
        theirs.len()
    );
    for (k, (o, t)) in ours.iter().zip(&theirs).enumerate() {
        let (oo, to) = (floats(&o["obs"]), floats(&t["obs"]));
        assert_eq!(oo.len(), to.len(), "{name} step {k}: obs length");
        for (i, (a, b)) in oo.iter().zip(&to).enumerate() {
            let d = diffs.check(&format!("{name} step {k} obs[{i}]"), *a, *b);
            diffs.obs = diffs.obs.max(d);
        }
        if k == 0 {
            continue;
        }
        diffs.steps += 1;
        let reward = o["reward"].as_f64().expect("reward");
        let v2_reward = t["v2_reward"].as_f64().expect("v2_reward");
        let mut r = diffs.check(
            &format!("{name} step {k} reward vs v2 recomputed"),
            reward,
            v2_reward,
        );
        let terms = &o["reward_terms"];
        // Humanoid-v4 has no impact cost: add the v2 one computed from its raw data.
        let v4_reward = t["reward_v4"].as_f64().expect("reward_v4")
            + if robot == "Humanoid-v2" {
                t["v2_terms"]["impact"].as_f64().expect("impact")
            } else {
                0.0
            };
        r = r.max(diffs.check(&format!("{name} step {k} reward vs v4"), reward, v4_reward));
        diffs.reward = diffs.reward.max(r);
        let v2_terms = t["v2_terms"].as_object().expect("v2_terms");
        let ours_terms = terms.as_object().expect("reward_terms");
        let names = |m: &serde_json::Map<String, Value>| m.keys().cloned().collect::<BTreeSet<_>>();
        assert_eq!(names(ours_terms), names(v2_terms), "{name}: term names");
        for (term, value) in v2_terms {
            let ours_v = ours_terms[term].as_f64().expect("term");
            let d = diffs.check(
                &format!("{name} step {k} {term} vs v2"),
                ours_v,
                value.as_f64().expect("term"),
            );
            diffs.terms = diffs.terms.max(d);
        }
        for (term, key) in v4_same_terms(robot) {
            let theirs_v = t["v4_terms"][key]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}: v4 info {key}"));
            let d = diffs.check(
                &format!("{name} step {k} {term} vs v4 {key}"),
                ours_terms[*term].as_f64().expect("term"),
                theirs_v,
            );
            diffs.terms = diffs.terms.max(d);
        }
        let terminated = o["terminated"].as_bool().expect("terminated");
        diffs.flag(
            &format!("{name} step {k} terminated vs v4"),
            terminated,
            t["terminated_v4"].as_bool().expect("bool"),
        );
        diffs.flag(
            &format!("{name} step {k} terminated vs v2"),
            terminated,
            t["v2_terminated"].as_bool().expect("bool"),
        );
        diffs.flag(
            &format!("{name} step {k} truncated vs v4"),
            o["truncated"].as_bool().expect("truncated"),
            t["truncated_v4"].as_bool().expect("bool"),
        );
    }
}

#[test]
fn env_parity_with_gymnasium_v4() {
    if std::env::var("WSRL_SKIP_PARITY").as_deref() == Ok("1") {
        let _ = std::io::stderr().write_all(b"env parity: skipped (WSRL_SKIP_PARITY=1)\n");
        return;
    }
    let deps = deps_dir();
    let python = deps.join("venv/bin/python");
    assert!(
        python.exists(),
        "env parity needs the Python venv at {}: run `just setup-venv` (or set WSRL_SKIP_PARITY=1)",
        python.display()
    );
    let work = tempfile::tempdir().expect("temp dir");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/parity.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg("--out")
        .arg(work.path())
        .env("WSRL_DEPS", &deps)
        .current_dir(work.path()) // MuJoCo's Python side may leave a MUJOCO_LOG.TXT in its cwd
        .output()
        .expect("run parity.py");
    assert!(
        output.status.success(),
        "parity.py failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let manifest: Vec<Value> = serde_json::from_slice(&output.stdout).expect("parity.py manifest");
    // `WSRL_BIN` overrides the binary under test (worktrees sharing one CARGO_TARGET_DIR
    // overwrite each other's `debug/wsrl`).
    let bin = std::env::var_os("WSRL_BIN")
        .map_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_wsrl")), PathBuf::from);
    let mut per_robot: BTreeMap<String, Diffs> = BTreeMap::new();
    for case in &manifest {
        let robot = case["robot"].as_str().expect("robot").to_string();
        compare_case(case, &bin, per_robot.entry(robot).or_default());
    }
    assert_eq!(
        per_robot.len(),
        4,
        "parity.py covered {:?}",
        per_robot.keys()
    );
    let mut failed = Vec::new();
    for (robot, d) in &per_robot {
        // Written to the stderr handle itself, which the test harness does not capture.
        let line = format!(
            "env parity {robot:<15} steps {:>5}  max |d obs| {:.3e}  max |d reward| {:.3e}  max |d term| {:.3e}\n",
            d.steps, d.obs, d.reward, d.terms
        );
        let _ = std::io::stderr().write_all(line.as_bytes());
        failed.extend(d.failures.iter().cloned());
    }
    assert!(failed.is_empty(), "parity failures:\n{}", failed.join("\n"));
}
