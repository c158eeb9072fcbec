//! The original runs that ship with the project, `reference/original-runs.parquet`: that they
//! are the flat CSV's very rows and runs (when `../shared/reference/original-runs.csv` sits
//! beside the checkout), that `wsrl import-baselines --write-reference` remakes the file byte
//! for byte, and that `--compare original` finds them with nothing imported, as on a fresh
//! clone.

use std::path::{Path, PathBuf};
use std::process::Command;

use wsrl::analysis::import::{self, FlatTable};
use wsrl::analysis::load::{self, RunStatusKind, Source};
use wsrl::arch::Arch;
use wsrl::env::Robot;
use wsrl::spec::resolve_str;
use wsrl::store::{ExternalEpoch, ExternalRun, Store};

const BIN: &str = env!("CARGO_BIN_EXE_wsrl");

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped file in this checkout.
fn shipped() -> PathBuf {
    manifest_dir().join(import::REFERENCE_FILE)
}

/// `../shared/reference/original-runs.csv`, if this checkout sits beside `shared/`.
fn original_csv() -> Option<PathBuf> {
    let p = manifest_dir().join("../shared/reference/original-runs.csv");
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("skipped: {} is absent", p.display());
        None
    }
}

/// Every field of every run and epoch, floats by their bits.
fn assert_same_runs(a: &[ExternalRun], b: &[ExternalRun]) {
    assert_eq!(a.len(), b.len(), "run count");
    let bits = |e: &ExternalEpoch| {
        (
            e.epoch,
            e.step,
            e.eval_return.to_bits(),
            e.rollout_return.to_bits(),
            e.param_noise_sigma.to_bits(),
            e.wall_s.to_bits(),
        )
    };
    for (x, y) in a.iter().zip(b) {
        assert_eq!(
            (&x.run, x.env, x.arch, x.budget_steps, x.train_steps),
            (&y.run, y.env, y.arch, y.budget_steps, y.train_steps)
        );
        assert_eq!(
            (&x.noise, x.seed_index),
            (&y.noise, y.seed_index),
            "{}",
            x.run
        );
        assert_eq!(x.epochs.len(), y.epochs.len(), "{}", x.run);
        for (e, f) in x.epochs.iter().zip(&y.epochs) {
            assert_eq!(bits(e), bits(f), "{} epoch {}", x.run, e.epoch);
        }
    }
}

#[test]
fn the_shipped_parquet_file_holds_the_csvs_exact_rows_and_runs() {
    let Some(csv) = original_csv() else { return };
    let (from_csv, _) = FlatTable::read_csv(&csv).unwrap();
    let (from_parquet, _) = FlatTable::read_parquet(&shipped()).unwrap();
    assert_eq!(from_csv.len(), 433_816);
    assert_eq!(from_csv.first_difference(&from_parquet), None);
    let a = import::import_path(&csv).unwrap();
    let b = import::import_path(&shipped()).unwrap();
    assert_eq!(a.runs.len(), 272);
    assert_eq!(
        b.runs.iter().map(|r| r.epochs.len()).sum::<usize>(),
        433_816
    );
    assert_same_runs(&a.runs, &b.runs);
    assert!(a.skipped.is_empty() && b.skipped.is_empty());
}

#[test]
fn write_reference_remakes_the_shipped_file_byte_for_byte() {
    let Some(csv) = original_csv() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("original-runs.parquet");
    let o = Command::new(BIN)
        .args(["import-baselines", "--json", "--write-reference"])
        .arg(&out)
        .arg(&csv)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rows"], 433_816);
    assert_eq!(v["runs"], 272);
    assert_eq!(v["identical"], true);
    let (made, shipped) = (
        std::fs::read(&out).unwrap(),
        std::fs::read(shipped()).unwrap(),
    );
    assert_eq!(made.len(), shipped.len(), "size of the remade file");
    assert!(
        made == shipped,
        "the remade file differs from the shipped one"
    );
}

#[test]
fn compare_original_on_an_empty_store_reads_the_shipped_file() {
    // The path the loader uses, unless $WSRL_REFERENCE names another copy.
    if std::env::var_os(import::REFERENCE_ENV).is_none() {
        assert_eq!(import::reference_path(), shipped());
    }
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path().join("runs")).unwrap();
    let exp = resolve_str(
        "envs = [\"Ant-v2\"]\narchs = [\"baseline\"]\nepochs = 100\nseeds = [0]\n",
        Path::new("t.toml"),
        None,
    )
    .unwrap();
    let data = load::load(&[exp], &store, true).unwrap();
    assert!(
        data.warnings.iter().all(|w| !w.contains("original")),
        "{:?}",
        data.warnings
    );
    let meta = data
        .original
        .as_ref()
        .expect("the original runs' provenance");
    assert_eq!((meta.runs, meta.epochs), (272, 433_816));
    assert!(meta.imported_from.ends_with("original-runs.parquet"));
    let orig: Vec<_> = data
        .runs
        .iter()
        .filter(|r| r.key.source == Source::Original)
        .collect();
    // The 1M, 25-train-step Ant baseline runs: seeds 0-9, each cut at epoch 100.
    assert_eq!(
        orig.iter().map(|r| r.key.seed).collect::<Vec<_>>(),
        (0..10).collect::<Vec<_>>()
    );
    assert!(orig.iter().all(|r| r.epochs_done == 100
        && r.status == RunStatusKind::Done
        && (r.key.env, r.key.arch) == (Robot::ANT, Arch::BASELINE)));
    let rows = data
        .frame
        .column("source")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .filter(|s| *s == Some("original"))
        .count();
    assert_eq!(rows, 1000);
}

#[test]
fn an_import_into_the_store_takes_the_place_of_the_shipped_file() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path().join("runs")).unwrap();
    let csv = dir.path().join("runs.csv");
    std::fs::write(
        &csv,
        "env,arch,timesteps_budget,train_steps,seed,epoch,step,eval_return,rollout_return,param_noise_stddev,wall_s,steps_per_s\n\
         Ant,baseline,1000000,25,4,1,1000,-991.3,-79.74,0.1672,16.77,59.64\n\
         Ant,baseline,1000000,25,4,2,2000,-850.7,-105.7,0.137,33.07,60.47\n",
    )
    .unwrap();
    let o = Command::new(BIN)
        .arg("import-baselines")
        .arg(&csv)
        .arg("--store")
        .arg(store.root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let exp = resolve_str(
        "envs = [\"Ant-v2\"]\narchs = [\"baseline\"]\nepochs = 2\nseeds = [0]\n",
        Path::new("t.toml"),
        None,
    )
    .unwrap();
    let data = load::load(&[exp], &store, true).unwrap();
    let orig: Vec<_> = data
        .runs
        .iter()
        .filter(|r| r.key.source == Source::Original)
        .map(|r| (r.key.seed, r.epochs_done))
        .collect();
    assert_eq!(orig, [(4, 2)]);
    assert_eq!(data.original.unwrap().runs, 1);
}

#[test]
fn import_baselines_without_a_path_imports_the_shipped_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .args(["import-baselines", "--json", "--store"])
        .arg(dir.path().join("runs"))
        .env_remove(import::REFERENCE_ENV)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["source"]["runs"], 272);
    assert_eq!(v["source"]["epochs"], 433_816);
    assert!(
        v["source"]["imported_from"]
            .as_str()
            .unwrap()
            .ends_with("reference/original-runs.parquet")
    );
}
