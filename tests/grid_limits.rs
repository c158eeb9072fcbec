//! What a paper-scale grid asks of `wsrl grid run` before it starts, through the real binary:
//! a filter that names nothing is refused (a typo must not make a 10-hour grid silently do
//! nothing), a comma list keeps any of its values, a plan that does not fit the disk is
//! refused with its numbers unless told to go ahead, and `--finish-within` starts only the
//! runs that can end in time.

use std::process::Output;

mod common;
use common::grid_cli::{grid, grid_command, spec, walk};

const GRID: &str = r#"
envs = ["HalfCheetah-v2", "Walker2d-v2"]
archs = ["baseline", "commander1-controller2", "commander2-controller2"]
epochs = 1
seeds = [0, 1]
"#;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_filter_value_that_names_nothing_exits_2_naming_it_and_what_the_plan_has() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "g", GRID);
    let store = tmp.path().join("s");
    for (only, names) in [
        ("arch=basline", "'basline' names no arch"),
        ("env=Ant-v2", "'Ant-v2' names no env"),
        ("seed=2..4", "'2..4' names no seed"),
        (
            "arch=baseline,commander2-controller1",
            "'commander2-controller1' names no arch",
        ),
    ] {
        let out = grid(&s, &store, &["--only", only, "--dry-run"]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "--only {only}: {err}");
        assert!(err.contains(names), "--only {only}: {err}");
        assert!(err.contains("which has"), "--only {only}: {err}");
    }
    // Each names something, but together nothing: also refused.
    let exp = wsrl::spec::resolve_file(&s, None).expect("resolves");
    let walker = exp
        .cells
        .iter()
        .find(|c| c.spec.env.id() == "Walker2d-v2")
        .expect("a Walker2d cell");
    let cell = format!("cell={}", walker.hash.short());
    let out = grid(
        &s,
        &store,
        &["--only", "env=HalfCheetah-v2", "--only", &cell, "--dry-run"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("no run matches them all"),
        "{}",
        stderr(&out)
    );
    assert!(!store.exists(), "nothing was written for a refused plan");
}

#[test]
fn a_comma_list_plans_any_of_its_values_in_one_command() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "g", GRID);
    let store = tmp.path().join("s");
    let out = grid(
        &s,
        &store,
        &[
            "--only",
            "env=Walker2d-v2",
            "--only",
            "arch=baseline,commander1-controller2",
            "--only",
            "seed=0",
            "--dry-run",
        ],
    );
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("plan: 2 cells, 2 runs"), "{err}");
}

#[test]
fn a_plan_bigger_than_the_disk_is_refused_with_its_numbers_unless_told_to_go_ahead() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "g", GRID);
    let store = tmp.path().join("s");
    let only = [
        "--only",
        "env=Walker2d-v2",
        "--only",
        "arch=baseline",
        "--only",
        "seed=0",
    ];
    // One Walker2d run of one epoch keeps 1000 transitions of (2 x 17 + 6 + 1) x 4 + 1 bytes.
    let needs = 1000 * ((2 * 17 + 6 + 1) * 4 + 1);
    let small = (needs - 1).to_string();
    let refused = grid_command(&s, &store, &only)
        .env(wsrl::grid::FAULT_FREE_DISK_VAR, &small)
        .output()
        .expect("runs");
    let err = stderr(&refused);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert!(err.contains("this plan does not fit"), "{err}");
    assert!(err.contains("--no-final-checkpoint"), "{err}");
    assert!(err.contains("--ignore-limits"), "{err}");
    assert!(
        !walk(&store).iter().any(|p| p.ends_with("manifest.json")),
        "no run started"
    );
    // Without the final checkpoint the same plan still needs its running run's segments.
    let still = grid_command(&s, &store, &only)
        .arg("--no-final-checkpoint")
        .env(wsrl::grid::FAULT_FREE_DISK_VAR, &small)
        .output()
        .expect("runs");
    assert_eq!(still.status.code(), Some(2), "{}", stderr(&still));
    let forced = grid_command(&s, &store, &only)
        .arg("--ignore-limits")
        .env(wsrl::grid::FAULT_FREE_DISK_VAR, &small)
        .output()
        .expect("runs");
    assert!(forced.status.success(), "{}", stderr(&forced));
    assert!(
        stderr(&forced).contains("1 completed"),
        "{}",
        stderr(&forced)
    );
}

#[test]
fn finish_within_starts_only_the_runs_that_can_end_in_time() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "g", GRID);
    let store = tmp.path().join("s");
    let only = ["--only", "env=HalfCheetah-v2", "--only", "arch=baseline"];
    // The first run measures this store's rate. A run of 1000 steps plus its evaluation takes
    // well over a millisecond on any machine (a fast one did the whole epoch in about 1 s, so
    // a 1 s budget is not a safe "too short").
    let out = grid(&s, &store, &[&only[..], &["--only", "seed=0"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let out = grid(
        &s,
        &store,
        &[&only[..], &["--only", "seed=1", "--finish-within", "1ms"]].concat(),
    );
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("1 not started"), "{err}");
    assert!(
        err.contains("HalfCheetah-v2 baseline seed 1: expected to take"),
        "{err}"
    );
    let out = grid(
        &s,
        &store,
        &[&only[..], &["--only", "seed=1", "--finish-within", "1h"]].concat(),
    );
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("1 completed"), "{err}");
}
