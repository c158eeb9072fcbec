//! Runs that extend (issue 17): a cell's identity leaves its epochs out, so a run asked for
//! more epochs than it has resumes from its final checkpoint, and one asked for fewer is done
//! with the prefix of its records. Bit-identity is the proof: extended runs equal runs of the
//! full length from scratch, records (wall time aside) and final parameters.

use std::path::Path;

mod common;
use common::grid_cli::{grid, results, spec, walk};

use wsrl::spec::resolve_file;
use wsrl::store::{RunState, Store};

/// HalfCheetah (the fastest robot), two architectures, two seeds, at `epochs`.
fn cheetah(epochs: u32) -> String {
    format!(
        "name = \"extend\"\nenvs = [\"HalfCheetah-v2\"]\n\
         archs = [\"baseline\", \"commander2-controller2\"]\nepochs = {epochs}\nseeds = [0, 1]\n"
    )
}

fn ok(out: std::process::Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{what}: {err}");
    err
}

fn checkpoints(store: &Path) -> Vec<String> {
    let mut v: Vec<String> = walk(store)
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .filter(|n| n.starts_with("checkpoint-"))
        .collect();
    v.sort();
    v
}

#[test]
fn a_run_extended_from_2_to_5_epochs_equals_a_5_epoch_run_from_scratch() {
    let tmp = tempfile::tempdir().expect("tmp");
    let short = spec(tmp.path(), "short", &cheetah(2));
    let long = spec(tmp.path(), "long", &cheetah(5));
    let (extended, scratch, recomputed) = (
        tmp.path().join("extended"),
        tmp.path().join("scratch"),
        tmp.path().join("recomputed"),
    );
    // Both cells at 2 and at 5 epochs are the same cells.
    let (a, b) = (
        resolve_file(&short, None).expect("spec"),
        resolve_file(&long, None).expect("spec"),
    );
    assert_eq!(a.cells[0].hash, b.cells[0].hash);

    ok(grid(&short, &extended, &["--jobs", "2"]), "2 epochs");
    // Each done run keeps its final checkpoint, what the extension resumes from.
    assert_eq!(checkpoints(&extended), vec!["checkpoint-2.bin"; 4]);
    let dry = ok(grid(&long, &extended, &["--dry-run"]), "dry run");
    assert!(dry.contains("2 to run (6 epochs)"), "{dry}");
    assert!(dry.contains("0.01 M env steps left"), "{dry}");
    let err = ok(grid(&long, &extended, &["--jobs", "2"]), "extended to 5");
    assert!(err.contains("4 completed"), "{err}");
    // half_cheetah.xml's deprecated `settotalmass` is expected, and not shown (issue 18).
    assert!(!err.contains("MuJoCo warning"), "{err}");
    ok(grid(&long, &scratch, &["--jobs", "2"]), "5 from scratch");
    assert_eq!(
        results(&long, &extended),
        results(&long, &scratch),
        "extended runs are bit-identical to runs of 5 epochs from scratch"
    );
    let store = Store::open(&extended).expect("store");
    let m = store
        .read_manifest(&b.cells[0].hash, 0)
        .expect("manifest")
        .expect("present");
    assert_eq!((m.epochs_goal, m.epochs_done, m.sessions.len()), (5, 5, 2));

    // Without final checkpoints, an extension recomputes from the start, checking the kept
    // records as it goes, to the same bits.
    let no_ckpt = ["--jobs", "2", "--no-final-checkpoint"];
    ok(
        grid(&short, &recomputed, &no_ckpt),
        "2 epochs, no checkpoint",
    );
    assert!(checkpoints(&recomputed).is_empty());
    let dry = ok(grid(&long, &recomputed, &["--dry-run"]), "dry run");
    assert!(dry.contains("2 to run (10 epochs)"), "{dry}");
    ok(grid(&long, &recomputed, &no_ckpt), "recomputed to 5");
    assert_eq!(results(&long, &recomputed), results(&long, &scratch));

    // Asking for fewer reads the prefix: the 5-epoch store is done at 2 epochs, nothing runs.
    let err = ok(grid(&short, &scratch, &[]), "2 of 5");
    assert!(err.contains("0 completed, 4 already complete"), "{err}");
    for c in &a.cells {
        for &seed in &c.seeds {
            assert_eq!(
                store.run_state(&c.hash, seed, 2),
                RunState::Done { epochs: 2 }
            );
            assert_eq!(
                store.read_records_upto(&c.hash, seed, 2).expect("records"),
                store.read_records(&c.hash, seed).expect("records")[..2]
            );
        }
    }
}

#[test]
fn the_report_of_fewer_epochs_than_a_store_holds_reads_their_prefix() {
    let tmp = tempfile::tempdir().expect("tmp");
    let short = spec(tmp.path(), "short", &cheetah(2));
    let long = spec(tmp.path(), "long", &cheetah(3));
    let (two, three) = (tmp.path().join("two"), tmp.path().join("three"));
    ok(grid(&short, &two, &["--jobs", "2"]), "2 epochs");
    ok(grid(&long, &three, &["--jobs", "2"]), "3 epochs");
    let report = |store: &Path, out: &str| {
        let out_dir = tmp.path().join(out);
        let o = std::process::Command::new(common::grid_cli::BIN)
            .args(["report"])
            .arg(&short)
            .arg("--store")
            .arg(store)
            .arg("--out")
            .arg(&out_dir)
            .output()
            .expect("wsrl report");
        ok(o, "report");
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out_dir.join("report.json")).expect("report.json"),
        )
        .expect("json");
        v["curves"].clone()
    };
    let (a, b) = (report(&two, "r2"), report(&three, "r3"));
    assert_eq!(
        a, b,
        "the 2-epoch report of a 3-epoch store is the 2-epoch store's"
    );
    assert_eq!(a[0]["mean"].as_array().map(Vec::len), Some(2));
}
