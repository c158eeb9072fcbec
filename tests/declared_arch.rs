//! A new architecture from a spec alone: declared in `[architecture.<id>]`, it builds the actor
//! its layers say, its cells' hashes name those layers (not its legend name), and it trains,
//! is stored and is reported through the real binary like the paper's nine, without a line of
//! Rust.

use std::process::Command;

use wsrl::arch::Arch;
use wsrl::ddpg::DdpgConfig;
use wsrl::ddpg::describe::describe;
use wsrl::env::Robot;
use wsrl::spec::{Experiment, resolve_str};

mod common;
use common::grid_cli::{BIN, grid, spec};

fn resolve(text: &str) -> Experiment {
    resolve_str(text, std::path::Path::new("declared.toml"), None).unwrap_or_else(|e| panic!("{e}"))
}

/// Walker2d's legs as the paper shares them (one controller, both legs), but declared by
/// actuator name; and the same legs with nothing shared (a controller per leg).
const LEGS: &str = r#"
envs = ["Walker2d-v2"]
archs = ["commander2-controller2", "legs-by-name", "legs-unshared"]
epochs = 2
seeds = [0]

[architecture.legs-by-name]
commander = 1
controller_hidden = 1
controllers = [
  { name = "leg", width = 64, limbs = [["thigh_joint", "leg_joint", "foot_joint"], ["thigh_left_joint", "leg_left_joint", "foot_left_joint"]] },
]

[architecture.legs-unshared]
name = "Legs-Unshared"
short_name = "LU"
commander = 1
controller_hidden = 1
controllers = [
  { name = "right", width = 64, limbs = [["thigh_joint", "leg_joint", "foot_joint"]] },
  { name = "left", width = 64, limbs = [["thigh_left_joint", "leg_left_joint", "foot_left_joint"]] },
]
"#;

#[test]
fn declared_controllers_build_the_actor_their_layers_say() {
    let exp = resolve(LEGS);
    let [c2c2, by_name, unshared] = [0, 1, 2].map(|i| exp.cells[i].spec.arch);
    assert_eq!(c2c2, Arch::COMMANDER2_CONTROLLER2);
    assert_eq!(
        (by_name.id(), unshared.paper_name()),
        ("legs-by-name", "Legs-Unshared")
    );
    let cfg = DdpgConfig::default();
    let [paper, named, apart] =
        [c2c2, by_name, unshared].map(|a| describe(a, Robot::WALKER2D, &cfg).unwrap());
    // The paper's legs, written out by actuator name, are the paper's actor, variable for
    // variable.
    assert_eq!(named.actor.params, paper.actor.params);
    assert_eq!(named.actor.vars, paper.actor.vars);
    // Unshared, each leg has its own copy of what the paper's legs share (the hidden and
    // output layers), and nothing else changes.
    let shared: usize = paper
        .actor
        .vars
        .iter()
        .filter(|v| v.name.starts_with("leg/hidden") || v.name.starts_with("leg/output"))
        .map(|v| v.len)
        .sum();
    assert!(shared > 0);
    assert_eq!(apart.actor.params, paper.actor.params + shared);
    assert_eq!(apart.critic.params, paper.critic.params);
    for v in &apart.actor.vars {
        let as_paper = v
            .name
            .replace("right/", "leg/")
            .replace("left/branch_0", "leg/branch_1");
        let as_paper = as_paper
            .replace("left/", "leg/")
            .replace("right/branch_0", "leg/branch_0");
        let p = paper.actor.vars.iter().find(|p| p.name == as_paper);
        assert_eq!(p.map(|p| &p.shape), Some(&v.shape), "{}", v.name);
    }
}

#[test]
fn a_declared_cell_hash_names_its_layers_not_its_name() {
    let exp = resolve(LEGS);
    let without = resolve(
        "envs = [\"Walker2d-v2\"]\narchs = [\"commander2-controller2\"]\nepochs = 2\nseeds = [0]\n",
    );
    // The paper's cell beside declared ones keeps its hash.
    assert_eq!(exp.cells[0].hash, without.cells[0].hash);
    // The same layers as the paper's, under another id, are another cell: ids name results.
    assert_ne!(exp.cells[1].hash, exp.cells[0].hash);
    // A new legend name or colour is not a new cell.
    let renamed = LEGS
        .replace("name = \"Legs-Unshared\"", "name = \"Legs, each its own\"")
        .replace(
            "short_name = \"LU\"",
            "short_name = \"L1\"\ncolor = [10, 20, 30]",
        );
    let renamed = resolve(&renamed);
    assert_eq!(renamed.cells[2].hash, exp.cells[2].hash);
    assert_eq!(renamed.cells[2].spec.arch.color(), (10, 20, 30));
    // Other layers under an id already declared in this process are refused, with the place.
    let wider = LEGS.replace(
        "{ name = \"left\", width = 64",
        "{ name = \"left\", width = 32",
    );
    let e = resolve_str(&wider, std::path::Path::new("wider.toml"), None).unwrap_err();
    let e = e.to_string();
    assert!(
        e.contains("wider.toml") && e.contains("architecture.legs-unshared"),
        "{e}"
    );
    assert!(e.contains("already declared with other layers"), "{e}");
    // The same layers under a new id are a new cell.
    let wider = resolve(&wider.replace("legs-unshared", "legs-unshared-narrow-left"));
    assert_ne!(wider.cells[2].hash, exp.cells[2].hash);
}

#[test]
fn a_declaration_that_does_not_fit_names_the_file_the_table_and_the_robot() {
    let text = LEGS
        .replace(
            "\"thigh_left_joint\", \"leg_left_joint\", \"foot_left_joint\"]] }",
            "\"hip_1\", \"leg_left_joint\", \"foot_left_joint\"]] }",
        )
        .replace("legs-by-name", "legs-by-wrong-name")
        .replace("legs-unshared", "legs-unshared-wrong-name");
    let e = resolve_str(&text, std::path::Path::new("bad.toml"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.toml"), "{e}");
    assert!(e.contains("architecture.legs-by-wrong-name"), "{e}");
    assert!(e.contains("Walker2d-v2 has no actuator `hip_1`"), "{e}");
    let e = resolve_str(
        "envs = [\"Ant-v2\"]\narchs = [\"mine\"]\n",
        std::path::Path::new("unknown.toml"),
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("unknown arch `mine`") && e.contains("[architecture.mine]"),
        "{e}"
    );
    let e = resolve_str(
        "envs = [\"Ant-v2\"]\narchs = [\"balanced\"]\n[architecture.balanced]\ncommander = 1\ncontrollers = \"parts\"\n",
        std::path::Path::new("taken.toml"),
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("one of the paper's architectures"), "{e}");
}

#[test]
fn a_declared_architecture_trains_is_stored_and_reported_through_the_binary() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "declared", LEGS);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for (store, jobs) in [(&a, "1"), (&b, "2")] {
        let out = grid(&s, store, &["--jobs", jobs]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // Read back from the stores alone (no spec), the two are the same bits.
    let out = Command::new(BIN)
        .arg("diff")
        .arg(&a)
        .arg(&b)
        .output()
        .expect("diff");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("no bit changed"), "{text}");
    // The report draws it under its own name, beside the paper's.
    let report = tmp.path().join("report");
    let out = Command::new(BIN)
        .args(["report"])
        .arg(&s)
        .arg("--store")
        .arg(&a)
        .arg("--out")
        .arg(&report)
        .output()
        .expect("report");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = std::fs::read_to_string(report.join("report.json")).expect("report.json");
    assert!(json.contains("\"legs-unshared\"") && json.contains("Legs-Unshared"));
    let html = std::fs::read_to_string(report.join("index.html")).expect("index.html");
    assert!(html.contains("Legs-Unshared") && html.contains("legs-by-name"));
    // `wsrl arch show --spec` lists its variables.
    let out = Command::new(BIN)
        .args([
            "arch",
            "show",
            "--env",
            "Walker2d",
            "--arch",
            "legs-unshared",
            "--spec",
        ])
        .arg(&s)
        .output()
        .expect("arch show");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("left/hidden_0/kernel"),
        "{text}"
    );
}
