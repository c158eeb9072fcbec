//! `wsrl store migrate` on a store and a packed folder written by the release before cells
//! left their epochs out (`tests/fixtures/README.md`): a clear error before, the same
//! records after, the two budgets of one cell merged, and an interrupted run resumed from
//! the checkpoint the old release wrote.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::grid_cli::{BIN, grid, results, walk};

use wsrl::spec::resolve_file;
use wsrl::store::{HostInfo, RunState, Store};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// A copy of fixture `name` in `dir`.
fn copy(name: &str, dir: &Path) -> PathBuf {
    let from = fixtures().join(name);
    let to = dir.join(name);
    for f in walk(&from) {
        let dest = to.join(f.strip_prefix(&from).expect("under the fixture"));
        std::fs::create_dir_all(dest.parent().expect("parent")).expect("mkdir");
        std::fs::copy(&f, &dest).expect("copy");
    }
    to
}

fn wsrl(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("wsrl runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Every file's bytes under `dir`, by relative path.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = walk(dir)
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).expect("read");
            (p.strip_prefix(dir).expect("under").to_path_buf(), bytes)
        })
        .collect();
    v.sort();
    v
}

/// The records files' bytes, by seed and file name (the directories change, these do not).
fn records(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = tree(dir)
        .into_iter()
        .filter(|(p, _)| {
            p.ends_with("records.parquet") || p.extension().is_some_and(|e| e == "seg")
        })
        .map(|(p, b)| {
            let seed = p.parent().and_then(|s| s.file_name()).expect("seed dir");
            (
                format!(
                    "{}/{}",
                    seed.to_string_lossy(),
                    p.file_name().unwrap().to_string_lossy()
                ),
                b,
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn an_old_store_is_refused_with_the_command_that_migrates_it() {
    let tmp = tempfile::tempdir().expect("tmp");
    let store = copy("store-v1", tmp.path());
    let a = fixtures().join("a.toml");
    let before = tree(&store);
    for args in [
        vec!["grid", "status"],
        vec!["grid", "run"],
        vec!["report", "--out", "/nonexistent/never-written"],
    ] {
        let mut full = args.clone();
        full.extend([a.to_str().unwrap(), "--store", store.to_str().unwrap()]);
        let o = wsrl(&full);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        let t = text(&o);
        assert!(
            t.contains("cell.json: written by an older wsrl (format 1)"),
            "{t}"
        );
        assert!(
            t.contains(&format!("run `wsrl store migrate {}`", store.display())),
            "{t}"
        );
    }
    let dry = wsrl(&["store", "migrate", store.to_str().unwrap(), "--dry-run"]);
    assert!(dry.status.success(), "{}", text(&dry));
    assert!(
        text(&dry).contains("2 cells would rename (4 runs), 1 merged"),
        "{}",
        text(&dry)
    );
    assert_eq!(
        tree(&store),
        before,
        "nothing refused or dry changes a byte"
    );
}

#[test]
fn a_migrated_store_holds_the_same_records_merges_budgets_and_resumes_old_checkpoints() {
    let tmp = tempfile::tempdir().expect("tmp");
    let store = copy("store-v1", tmp.path());
    let before = records(&store);
    let o = wsrl(&["store", "migrate", store.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("2 cells renamed (4 runs), 1 merged, 0 already current"),
        "{t}"
    );
    assert!(
        t.contains("merged efd414657035/seed-0 (2 epochs) in c605009d1673/seed-0 (3 epochs)"),
        "{t}"
    );
    // One cell now; every record and replay file is the one the old release wrote.
    let mut after = records(&store);
    let dropped = "seed-0/records.parquet";
    let mut expect = before.clone();
    // The two seed-0 runs: the 3-epoch one stays (the 2-epoch one is its prefix).
    let two = expect
        .iter()
        .position(|(n, b)| n == dropped && b.len() < 5000)
        .expect("2-epoch seed 0");
    expect.remove(two);
    after.sort();
    assert_eq!(after, expect);
    let again = wsrl(&["store", "migrate", store.to_str().unwrap()]);
    assert!(
        text(&again).contains("0 cells renamed (0 runs), 0 merged, 1 already current"),
        "{}",
        text(&again)
    );

    // The specs of both budgets find their runs: done, or resumable from the old checkpoint.
    let (a, c) = (fixtures().join("a.toml"), fixtures().join("c.toml"));
    let s = Store::open(&store).expect("store opens now");
    let (ea, ec) = (
        resolve_file(&a, None).unwrap(),
        resolve_file(&c, None).unwrap(),
    );
    assert_eq!(ea.cells[0].hash, ec.cells[0].hash);
    let hash = ea.cells[0].hash;
    assert_eq!(s.run_state(&hash, 0, 2), RunState::Done { epochs: 2 });
    assert_eq!(s.run_state(&hash, 0, 3), RunState::Done { epochs: 3 });
    assert_eq!(s.run_state(&hash, 1, 2), RunState::Done { epochs: 2 });
    assert_eq!(
        s.run_state(&hash, 2, 3),
        RunState::Partial {
            epoch: 1,
            resumes_from: 1,
            of: 3,
            interrupted: true,
            extends: false
        }
    );
    let m = s.read_manifest(&hash, 2).unwrap().unwrap();
    assert_eq!(m.former_cell_hashes.len(), 1);
    assert!(m.former_cell_hashes[0].to_hex().starts_with("c605009d1673"));

    let resumed = grid(&c, &store, &["--jobs", "1"]);
    assert!(resumed.status.success(), "{}", text(&resumed));
    let m = s.read_manifest(&hash, 2).unwrap().unwrap();
    assert_eq!((m.epochs_done, m.sessions.len()), (3, 2));
    assert!(
        !String::from_utf8_lossy(&resumed.stderr).contains("warning: HalfCheetah"),
        "the old checkpoint is used, not skipped: {}",
        text(&resumed)
    );

    // Bits: a fresh 3-epoch run of seed 2 with this code equals the resumed one, where this
    // machine computes as the fixture's did.
    let here = HostInfo::current();
    let there = &m.sessions[0];
    let alike = there.host.cpu_flags == here.cpu_flags
        && there.host.detected_features == here.detected_features
        && there.mujoco_version == wsrl::env::mujoco_version();
    if alike {
        let fresh = tmp.path().join("fresh");
        let o = grid(&c, &fresh, &["--jobs", "1"]);
        assert!(o.status.success(), "{}", text(&o));
        assert_eq!(results(&c, &store), results(&c, &fresh));
    } else {
        common::say("migrate: the fixture was written on another platform; bits not compared");
    }
}

#[test]
fn a_migrated_packed_folder_reads_as_before_and_says_so_in_its_marker() {
    let tmp = tempfile::tempdir().expect("tmp");
    let packed = copy("packed-v1", tmp.path());
    let before = records(&packed);
    let o = wsrl(&["store", "migrate", packed.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("1 merged"), "{}", text(&o));
    assert_eq!(records(&packed).len(), before.len() - 1);
    let marker: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(packed.join("PACKED.json")).unwrap())
            .unwrap();
    assert_eq!(
        (marker["cells"].as_u64(), marker["runs"].as_u64()),
        (Some(1), Some(2))
    );
    let last = &marker["history"].as_array().unwrap().last().unwrap()["from"];
    assert!(
        last.as_str().unwrap().contains("wsrl store migrate"),
        "{last}"
    );
    let b = fixtures().join("b.toml");
    let st = wsrl(&[
        "grid",
        "status",
        b.to_str().unwrap(),
        "--store",
        packed.to_str().unwrap(),
    ]);
    assert!(st.status.success(), "{}", text(&st));
    assert!(text(&st).contains("1 done"), "{}", text(&st));
}
