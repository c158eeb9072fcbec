//! `wsrl store prune STORE --packed-in DIR`, through the real binary on a real grid: only
//! runs the packed folder holds with identical records lose their checkpoints and replay
//! segments; their records, manifests and policies stay; a dry run deletes nothing; a pruned
//! run still extends, recomputed from its start to the same bits; a folder that is not a
//! packed one is refused.

use std::path::Path;
use std::process::Command;

mod common;
use common::grid_cli::{BIN, grid, spec, walk};

const GRID: &str = r#"
envs = ["HalfCheetah-v2"]
archs = ["baseline"]
epochs = 2
seeds = [0, 1]
"#;

fn wsrl(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(BIN).args(args).output().expect("wsrl runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The checkpoint blobs and replay segments under `dir`.
fn heavy(dir: &Path) -> Vec<String> {
    walk(dir)
        .iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            (name.starts_with("checkpoint-") || name.ends_with(".seg"))
                .then(|| p.strip_prefix(dir).unwrap().display().to_string())
        })
        .collect()
}

#[test]
fn only_packed_runs_lose_their_checkpoints_and_they_still_extend_to_the_same_bits() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "g", GRID);
    let store = tmp.path().join("s");
    let packed = tmp.path().join("packed");
    let out = grid(&s, &store, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (st, pk) = (store.to_str().unwrap(), packed.to_str().unwrap());
    // Only seed 0 is packed.
    let (code, _, err) = wsrl(&["store", "pack", st, pk, "--only", "seed=0"]);
    assert_eq!(code, Some(0), "{err}");
    let before = heavy(&store);
    assert!(before.iter().any(|f| f.contains("seed-0")), "{before:?}");
    assert!(before.iter().any(|f| f.contains("seed-1")), "{before:?}");
    let run0 = std::fs::read_dir(&store)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path().join("seed-0"))
        .find(|p| p.is_dir())
        .expect("the run's folder");
    let records0 = std::fs::read(run0.join("records.parquet")).unwrap();

    // The dry run says what it would free and deletes nothing.
    let (code, outp, err) = wsrl(&["store", "prune", st, "--packed-in", pk, "--dry-run"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        outp.contains("1 runs' checkpoints and replay segments to delete"),
        "{outp}"
    );
    assert!(outp.contains("seed-1: not in the packed folder"), "{outp}");
    assert_eq!(heavy(&store), before);

    let (code, outp, err) = wsrl(&["store", "prune", st, "--packed-in", pk]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        outp.contains("1 runs' checkpoints and replay segments deleted"),
        "{outp}"
    );
    let after = heavy(&store);
    assert!(!after.iter().any(|f| f.contains("seed-0")), "{after:?}");
    assert_eq!(
        after,
        before
            .iter()
            .filter(|f| f.contains("seed-1"))
            .cloned()
            .collect::<Vec<_>>()
    );
    for kept in ["manifest.json", "records.parquet", "policy.safetensors"] {
        assert!(run0.join(kept).is_file(), "{kept} kept");
    }
    assert_eq!(
        std::fs::read(run0.join("records.parquet")).unwrap(),
        records0
    );
    // Still done: the grid has nothing to run.
    let out = grid(&s, &store, &["--dry-run"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("2 done"), "{err}");

    // Extended to 3 epochs, the pruned run is recomputed from its start: its first two
    // epochs are the packed ones, bit for bit.
    let longer = spec(tmp.path(), "g3", &GRID.replace("epochs = 2", "epochs = 3"));
    let out = grid(&longer, &store, &["--only", "seed=0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, ext) = wsrl::store::read_run(&run0).expect("extended run");
    let (_, old) = wsrl::store::read_run(&packed.join(run0.strip_prefix(&store).unwrap()))
        .expect("packed run");
    assert_eq!((ext.len(), old.len()), (3, 2));
    for (a, b) in ext.iter().zip(&old) {
        assert!(a.same_result(b), "epoch {} differs", a.epoch);
    }

    // A folder that is not packed is refused, naming it.
    let (code, _, err) = wsrl(&["store", "prune", st, "--packed-in", st]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("not a packed results folder"), "{err}");
}
