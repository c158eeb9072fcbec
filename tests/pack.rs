//! `wsrl store pack`: a store's finished results as a read-only folder to commit. A store is
//! written through the store API (done, partial with checkpoints and replay, failed runs, an
//! external source), packed, and the packed folder is checked: no checkpoint or replay in it,
//! the analysis and the diff read it as they read the store, packing again adds and leaves
//! what is there, conflicting records are refused without a change, nothing writes into it,
//! and an interrupted pack is harmless. The CLI end to end on a real two-epoch grid.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use wsrl::analysis::{self, Analysis};
use wsrl::arch::Arch;
use wsrl::ddpg::{PARAM_NOISE_DISTANCE, PARAM_NOISE_SIGMA};
use wsrl::env::Robot;
use wsrl::run::{Diagnostics, EpochRecord};
use wsrl::spec::{Experiment, resolve_str};
use wsrl::store::{
    CodeVersion, ExternalEpoch, ExternalRun, ExternalSource, PACKED_FILE, PackOptions, RunState,
    SpecRuns, Store, StoreError, pack, unpack,
};

const BIN: &str = env!("CARGO_BIN_EXE_wsrl");

const SPEC: &str = r#"
name = "packfake"
envs = ["Walker2d-v2", "HalfCheetah-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 100
seeds = "0..3"
"#;

fn experiment() -> Experiment {
    resolve_str(SPEC, Path::new("packfake.toml"), None).expect("spec resolves")
}

/// A noisy learning curve: the floats have the entropy of real ones, so the Parquet sizes
/// measured here are those of real runs.
fn curve(epochs: u32, seed: u32, salt: u64) -> Vec<EpochRecord> {
    let mut x = 0x9E37_79B9_7F4A_7C15u64 ^ (u64::from(seed) << 32) ^ salt;
    let mut noise = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (1..=epochs)
        .map(|e| {
            let t = f64::from(e);
            let r = 2000.0 * (1.0 - (-t / 40.0).exp()) + 300.0 * noise();
            let returns: Vec<f64> = (0..5).map(|_| r + 100.0 * noise()).collect();
            EpochRecord {
                epoch: e,
                step: 1000 * u64::from(e),
                eval_return: returns.iter().sum::<f64>() / 5.0,
                eval_returns: returns,
                eval_lengths: vec![1000; 5],
                rollout_return: r / 2.0 + noise(),
                rollout_episodes: e,
                actor_loss: -t * (1.0 + 0.1 * noise()),
                critic_loss: 0.5 + 0.1 * noise(),
                q_mean: t + noise(),
                diagnostics: Diagnostics::new([
                    (&PARAM_NOISE_SIGMA, 0.2 * (1.0 + 0.5 * noise())),
                    (&PARAM_NOISE_DISTANCE, 0.19 * (1.0 + 0.5 * noise())),
                ]),
                wall_s: 3.7 * t + noise(),
            }
        })
        .collect()
}

/// Walker2d baseline seed 2 is partial at epoch 50 (a checkpoint and a replay segment on
/// disk); HalfCheetah C2-C2 seed 2 failed at epoch 31; the ten other runs are done.
fn write_store(store: &Store, exp: &Experiment, salt: u64) {
    for cell in &exp.cells {
        for &seed in &cell.seeds {
            write_run(store, exp, cell.spec.env, cell.spec.arch, seed, salt);
        }
    }
    write_external(store);
}

fn write_run(store: &Store, exp: &Experiment, env: Robot, arch: Arch, seed: u32, salt: u64) {
    let cell = exp
        .cells
        .iter()
        .find(|c| c.spec.env == env && c.spec.arch == arch)
        .expect("cell in the spec");
    let records = curve(cell.epochs, seed, salt);
    let mut h = store
        .begin_run(&cell.spec, seed, cell.epochs, "3.17.0")
        .expect("begin");
    match (env, arch, seed) {
        (Robot::WALKER2D, Arch::BASELINE, 2) => {
            let (o, a) = (env.obs_dim(), env.act_dim());
            let n = 7;
            let obs: Vec<f32> = (0..n * o).map(|i| i as f32).collect();
            let act: Vec<f32> = vec![0.5; n * a];
            let rew: Vec<f32> = vec![1.0; n];
            let term = vec![false; n];
            let chunk = wsrl::store::ReplayChunk {
                obs0: &obs,
                actions: &act,
                rewards: &rew,
                obs1: &obs,
                terminals: &term,
            };
            h.save_checkpoint(50, &0u32, chunk, &records[..50])
                .expect("checkpoint");
            h.suspend().expect("suspend");
        }
        (Robot::HALF_CHEETAH, Arch::COMMANDER2_CONTROLLER2, 2) => {
            h.save_checkpoint(30, &0u32, wsrl::store::ReplayChunk::EMPTY, &records[..30])
                .expect("checkpoint");
            h.fail("actor or critic loss not finite", 31).expect("fail");
        }
        _ => h.finish(&records).expect("finish"),
    }
}

fn write_external(store: &Store) {
    let runs: Vec<ExternalRun> = (0..2)
        .map(|seed| ExternalRun {
            run: format!("walker-baseline__seed_{seed}"),
            env: Robot::WALKER2D,
            arch: Arch::BASELINE,
            budget_steps: 100_000,
            train_steps: 50,
            noise: "adaptive-param_0.2".into(),
            seed_index: seed,
            epochs: (1..=100)
                .map(|e| ExternalEpoch {
                    epoch: e,
                    step: 1000 * u64::from(e),
                    eval_return: f64::from(e * 10 + seed),
                    rollout_return: f64::from(e),
                    param_noise_sigma: 0.2,
                    wall_s: f64::from(e),
                })
                .collect(),
        })
        .collect();
    let source = ExternalSource {
        format: 1,
        name: "original".into(),
        description: "fake original runs".into(),
        imported_from: "nowhere".into(),
        input_blake3: "0".repeat(64),
        imported: "2026-01-01T00:00:00.000Z".into(),
        runs: runs.len(),
        epochs: 200,
        skipped: Vec::new(),
        code: CodeVersion::current(),
    };
    store.write_external(&source, &runs).expect("external");
}

/// Every file under `dir`, by relative path, with its bytes.
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).expect("list") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                let rel = p.strip_prefix(base).expect("under base");
                out.insert(
                    rel.to_string_lossy().into_owned(),
                    std::fs::read(&p).expect("read"),
                );
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn analyse(exp: &Experiment, store: &Store) -> Analysis {
    let data = analysis::load::load(std::slice::from_ref(exp), store, false).expect("load");
    analysis::analyse(data).expect("analyse")
}

/// The numbers of every complete seed, and every cell summary, as JSON.
fn numbers(a: &Analysis) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    let finals: Vec<_> = a.finals.iter().filter(|f| f.complete).collect();
    let done: Vec<_> = a
        .audit
        .iter()
        .filter(|s| s.epochs == s.epochs_planned)
        .collect();
    (
        serde_json::to_value(finals).expect("json"),
        serde_json::to_value(&a.summaries).expect("json"),
        serde_json::to_value(done).expect("json"),
    )
}

fn side(root: &Path) -> wsrl::diff::Side {
    wsrl::diff::open(root)
        .expect("opens")
        .load()
        .expect("loads")
}

fn fixture() -> (tempfile::TempDir, Experiment, Store) {
    let tmp = tempfile::tempdir().expect("tmp");
    let exp = experiment();
    let store = Store::open(tmp.path().join("runs")).expect("store");
    write_store(&store, &exp, 0);
    (tmp, exp, store)
}

#[test]
fn a_packed_folder_holds_results_only_and_reads_as_the_store() {
    let (tmp, exp, store) = fixture();
    let out = tmp.path().join("results/fake");
    let r = pack(&store, &out, &with_external()).expect("pack");

    assert_eq!(r.added.len(), 10, "{r:?}");
    assert!(r.unchanged.is_empty() && r.replaced.is_empty());
    let mut left: Vec<&str> = r.left_out.iter().map(|l| l.state.as_str()).collect();
    left.sort();
    assert_eq!(left.len(), 2, "{left:?}");
    assert!(left[0].starts_with("failed at epoch 31"), "{left:?}");
    assert!(
        left[1].starts_with("partial at epoch 50 of 100"),
        "{left:?}"
    );
    assert_eq!(r.external_written, ["original"]);
    assert!(r.external_left_out.is_empty());
    assert_eq!((r.runs, r.cells), (10, 4));
    assert!(r.marker_written);

    // The source had checkpoints and replay; the packed folder has none of them.
    let source_files = tree(store.root());
    assert!(source_files.keys().any(|k| k.contains("checkpoint-")));
    assert!(source_files.keys().any(|k| k.contains("replay-")));
    let files = tree(&out);
    for name in files.keys() {
        let file = Path::new(name).file_name().unwrap().to_string_lossy();
        assert!(
            [
                PACKED_FILE,
                "cell.json",
                "manifest.json",
                "records.parquet",
                "source.json"
            ]
            .contains(&file.as_ref()),
            "unexpected file {name} in the packed folder"
        );
    }
    // Byte for byte what the store holds.
    for (name, bytes) in &files {
        if name != PACKED_FILE {
            assert_eq!(Some(bytes), source_files.get(name), "{name}");
        }
    }
    assert_eq!(
        r.total_bytes,
        files.values().map(|b| b.len() as u64).sum::<u64>()
    );
    let marker: serde_json::Value =
        serde_json::from_slice(&files[PACKED_FILE]).expect("marker parses");
    assert_eq!(marker["format"], 1);
    assert_eq!(marker["runs"], 10);
    assert_eq!(marker["cells"], 4);
    assert_eq!(marker["history"][0]["added"], 10);
    assert_eq!(marker["history"][0]["left_out"], 2);
    assert!(marker["code"]["crate_version"].is_string());

    // Size: a 100-epoch run is a few KB (records compressed by the store's Parquet writer).
    let per_run = r.bytes_per_run();
    eprintln!(
        "packed: {} runs, {} bytes of runs, {} per run (records {} bytes, manifest {} bytes), \
         {} bytes of external, {} in all",
        r.runs,
        r.run_bytes,
        per_run,
        files
            .iter()
            .find(|(k, _)| k.ends_with("seed-0/records.parquet"))
            .map_or(0, |(_, v)| v.len()),
        files
            .iter()
            .find(|(k, _)| k.ends_with("seed-0/manifest.json"))
            .map_or(0, |(_, v)| v.len()),
        r.external_bytes,
        r.total_bytes
    );
    assert!(per_run < 64_000, "{per_run} bytes per run");

    // The analysis reads the same numbers from both.
    let packed = Store::open(&out).expect("opens");
    assert!(packed.is_packed());
    assert_eq!(
        numbers(&analyse(&exp, &store)),
        numbers(&analyse(&exp, &packed))
    );
    assert_eq!(
        store.read_external("original").unwrap(),
        packed.read_external("original").unwrap()
    );
    for s in packed.list().unwrap() {
        assert!(matches!(s.state, RunState::Done { epochs: 100 }), "{s:?}");
    }

    // The diff: every packed seed identical, the two left out only in the store.
    let d = wsrl::diff::diff(&side(store.root()), &side(&out));
    assert_eq!(d.totals.identical, 10, "{:?}", d.totals);
    assert_eq!(d.totals.changed, 0);
    assert_eq!(d.totals.only_in_a, 2);
    assert_eq!(d.totals.only_in_b, 0);
    assert_eq!(side(&out).kind, wsrl::diff::InputKind::Packed);
    assert_eq!(side(store.root()).kind, wsrl::diff::InputKind::Store);

    // By default the external sources stay out (the original runs ship in reference/).
    let lean = tmp.path().join("results/lean");
    let r = pack(&store, &lean, &PackOptions::default()).expect("pack");
    assert_eq!(r.external_left_out, ["original"]);
    assert!(r.external_written.is_empty() && r.external_bytes == 0);
    assert!(!lean.join("external").exists());
    assert_eq!(r.runs, 10);
}

fn with_external() -> PackOptions {
    PackOptions {
        external: true,
        ..Default::default()
    }
}

#[test]
fn packing_again_adds_new_runs_and_leaves_the_others_byte_for_byte() {
    let (tmp, exp, store) = fixture();
    let out = tmp.path().join("packed");
    pack(&store, &out, &with_external()).expect("first pack");
    let before = tree(&out);

    // Nothing new: not one byte changes, the marker included.
    let again = pack(&store, &out, &with_external()).expect("same pack");
    assert!(again.added.is_empty() && again.replaced.is_empty());
    assert_eq!(again.unchanged.len(), 10);
    assert_eq!(again.external_unchanged, ["original"]);
    assert!(!again.marker_written);
    assert_eq!(tree(&out), before);

    // The partial run finishes; the next pack adds it and only it.
    let cell = exp
        .cells
        .iter()
        .find(|c| c.spec.env == Robot::WALKER2D && c.spec.arch == Arch::BASELINE)
        .unwrap();
    let h = store
        .begin_run(&cell.spec, 2, cell.epochs, "3.17.0")
        .expect("resume");
    h.finish(&curve(100, 2, 0)).expect("finish");
    let r = pack(&store, &out, &PackOptions::default()).expect("second pack");
    assert_eq!(r.added, [format!("{}/seed-2", cell.hash.short())]);
    assert_eq!(r.unchanged.len(), 10);
    assert_eq!(r.left_out.len(), 1);
    assert_eq!(r.runs, 11);
    let after = tree(&out);
    for (name, bytes) in &before {
        if name != PACKED_FILE {
            assert_eq!(after.get(name), Some(bytes), "{name} changed");
        }
    }
    let marker: serde_json::Value = serde_json::from_slice(&after[PACKED_FILE]).unwrap();
    assert_eq!(marker["runs"], 11);
    assert_eq!(marker["history"].as_array().unwrap().len(), 2);
    assert_eq!(marker["history"][1]["added"], 1);

    // A run the store no longer has stays in the folder; --only packs a subset.
    let other = Store::open(tmp.path().join("other")).unwrap();
    let cheetah = exp
        .cells
        .iter()
        .find(|c| c.spec.env == Robot::HALF_CHEETAH && c.spec.arch == Arch::BASELINE)
        .unwrap();
    let h = other
        .begin_run(&cheetah.spec, 7, cheetah.epochs, "3.17.0")
        .unwrap();
    h.finish(&curve(100, 7, 0)).unwrap();
    let h = other
        .begin_run(&cheetah.spec, 8, cheetah.epochs, "3.17.0")
        .unwrap();
    h.finish(&curve(100, 8, 0)).unwrap();
    let opts = PackOptions {
        only: vec!["seed=8".parse().unwrap()],
        ..Default::default()
    };
    let r = pack(&other, &out, &opts).expect("third pack");
    assert_eq!(r.added, [format!("{}/seed-8", cheetah.hash.short())]);
    assert_eq!(r.filtered, 1);
    assert_eq!(r.runs, 12);
}

#[test]
fn a_spec_filter_packs_that_experiments_runs_and_no_other_experiments() {
    let (tmp, _, store) = fixture();
    // A run of another experiment in the same store, on the same robot.
    let other = resolve_str(
        &SPEC.replace("packfake", "other").replace(
            r#"archs = ["baseline", "commander2-controller2"]"#,
            r#"archs = ["commander2-controller1"]"#,
        ),
        Path::new("other.toml"),
        None,
    )
    .unwrap();
    let c = &other.cells[0];
    let h = store.begin_run(&c.spec, 0, c.epochs, "3.17.0").unwrap();
    h.finish(&curve(100, 0, 0)).unwrap();

    // The Walker2d part of packfake, seeds 0 and 1: the env filter alone would take the
    // other experiment's Walker2d run too.
    let part = resolve_str(
        &SPEC
            .replace(
                r#"envs = ["Walker2d-v2", "HalfCheetah-v2"]"#,
                r#"envs = ["Walker2d-v2"]"#,
            )
            .replace(r#"seeds = "0..3""#, r#"seeds = "0..2""#),
        Path::new("packfake-walker.toml"),
        None,
    )
    .unwrap();
    let out = tmp.path().join("packed");
    let opts = PackOptions {
        spec_runs: Some(SpecRuns::of(std::slice::from_ref(&part))),
        only: vec!["env=Walker2d-v2".parse().unwrap()],
        ..Default::default()
    };
    let r = pack(&store, &out, &opts).expect("pack");
    let mut want: Vec<String> = part
        .cells
        .iter()
        .flat_map(|c| [0, 1].map(|s| format!("{}/seed-{s}", c.hash.short())))
        .collect();
    want.sort();
    let mut added = r.added.clone();
    added.sort();
    assert_eq!(added, want);
    // 10 done runs of packfake and 1 of the other experiment; 4 packed.
    assert_eq!(r.filtered, 7);
    assert!(r.left_out.is_empty(), "{:?}", r.left_out);
    let marker: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join(PACKED_FILE)).unwrap()).unwrap();
    assert_eq!(
        marker["history"][0]["only"],
        serde_json::json!([
            format!("spec=packfake-walker.toml@{}", part.profile),
            "env=Walker2d-v2"
        ])
    );
}

#[test]
fn a_spec_at_more_epochs_leaves_out_the_runs_done_to_fewer() {
    // The paper-scale workflow: 100-epoch runs unpacked into a store where some are being
    // extended to 1000. Packing that store at the 1000-epoch profile must take only the
    // extended runs, not the 100-epoch ones it also holds (they are not results of it).
    let (tmp, exp, store) = fixture();
    let longer = resolve_str(
        &SPEC.replace("epochs = 100", "epochs = 150"),
        Path::new("packfake.toml"),
        None,
    )
    .unwrap();
    assert_eq!(
        longer.cells[0].hash, exp.cells[0].hash,
        "epochs are not in the hash"
    );
    let c = &longer.cells[0];
    let h = store.begin_run(&c.spec, 0, 150, "3.17.0").unwrap();
    h.finish(&curve(150, 0, 0)).unwrap();
    let out = tmp.path().join("packed");
    let opts = PackOptions {
        spec_runs: Some(SpecRuns::of(std::slice::from_ref(&longer))),
        ..Default::default()
    };
    let r = pack(&store, &out, &opts).expect("pack");
    assert_eq!(r.added, [format!("{}/seed-0", c.hash.short())]);
    let short: Vec<_> = r
        .left_out
        .iter()
        .filter(|l| l.state == "done to 100 of the spec's 150 epochs")
        .collect();
    // The fixture's ten done runs, less the one extended.
    assert_eq!(short.len(), 9, "{:?}", r.left_out);
}

#[test]
fn conflicting_records_are_refused_and_change_nothing() {
    let (tmp, exp, store) = fixture();
    let out = tmp.path().join("packed");
    pack(&store, &out, &PackOptions::default()).expect("pack");
    let before = tree(&out);

    // Another store, the same cells and seeds, other numbers.
    let other = Store::open(tmp.path().join("other")).unwrap();
    write_store(&other, &exp, 42);
    let e = pack(&other, &out, &PackOptions::default()).expect_err("refused");
    let msg = e.to_string();
    assert!(matches!(e, StoreError::Conflict { .. }), "{msg}");
    assert!(msg.contains("10 entries are already there"), "{msg}");
    assert!(msg.contains("records differ from epoch 1 on"), "{msg}");
    let cell = exp.cells[0].hash.short();
    assert!(msg.contains(&format!("{cell}/seed-0")), "{msg}");
    assert!(msg.contains("--replace"), "{msg}");
    assert_eq!(tree(&out), before, "nothing changed");

    // The same numbers, other wall-clock times: still refused, and said so.
    let rerun = Store::open(tmp.path().join("rerun")).unwrap();
    let c0 = &exp.cells[0];
    let mut recs = curve(100, 0, 0);
    for r in &mut recs {
        r.wall_s += 1.0;
    }
    rerun
        .begin_run(&c0.spec, 0, c0.epochs, "3.17.0")
        .unwrap()
        .finish(&recs)
        .unwrap();
    let msg = pack(&rerun, &out, &PackOptions::default())
        .expect_err("refused")
        .to_string();
    assert!(msg.contains("wall-clock times only"), "{msg}");
    assert_eq!(tree(&out), before);

    // --replace takes the store's.
    let opts = PackOptions {
        replace: true,
        ..Default::default()
    };
    let r = pack(&other, &out, &opts).expect("replace");
    assert_eq!(r.replaced.len(), 10);
    let after = tree(&out);
    for (name, bytes) in tree(other.root()) {
        if name.ends_with("records.parquet") && after.contains_key(&name) {
            assert_eq!(after[&name], bytes, "{name}");
        }
    }
    assert!(
        tree(&out).keys().all(|k| !k.contains(".tmp")),
        "no temporary left"
    );
}

#[test]
fn nothing_writes_into_a_packed_folder() {
    let (tmp, exp, store) = fixture();
    let out = tmp.path().join("packed");
    pack(&store, &out, &PackOptions::default()).expect("pack");
    let before = tree(&out);
    let packed = Store::open(&out).unwrap();
    let is_read_only = |e: StoreError| {
        let msg = e.to_string();
        assert!(matches!(e, StoreError::ReadOnly { .. }), "{msg}");
        assert!(msg.contains(&out.display().to_string()), "{msg}");
        assert!(
            msg.contains("is a packed results folder (read-only); run into a store and `wsrl store pack` again"),
            "{msg}"
        );
    };
    let cell = &exp.cells[0];
    is_read_only(
        packed
            .begin_run(&cell.spec, 9, cell.epochs, "3.17.0")
            .unwrap_err(),
    );
    is_read_only(
        packed
            .begin_run(&cell.spec, 0, cell.epochs, "3.17.0")
            .unwrap_err(),
    );
    is_read_only(packed.write_cell(&cell.spec).unwrap_err());
    let (src, runs) = store.read_external("original").unwrap().unwrap();
    is_read_only(packed.write_external(&src, &runs).unwrap_err());
    is_read_only(
        packed
            .write_submission_file("job", "tasks.tsv", b"")
            .unwrap_err(),
    );
    is_read_only(packed.create_submission_subdir("job", "logs").unwrap_err());
    // Unpacking into it, or packing into a store, is refused as well.
    is_read_only(unpack(&packed, &packed).unwrap_err());
    assert_eq!(tree(&out), before);

    // A folder that is neither new, empty nor packed is never packed into (a live store).
    let live = Store::open(tmp.path().join("live")).unwrap();
    live.begin_run(&cell.spec, 0, cell.epochs, "3.17.0")
        .unwrap()
        .finish(&curve(100, 0, 0))
        .unwrap();
    let live_before = tree(live.root());
    let msg = pack(&store, live.root(), &PackOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("is not a packed results folder"), "{msg}");
    assert_eq!(tree(live.root()), live_before);
    // Nor into the store itself or a folder inside it.
    for bad in [store.root().to_path_buf(), store.root().join("published")] {
        let msg = pack(&store, &bad, &PackOptions::default())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("apart from the store"), "{msg}");
    }
    assert!(!store.root().join("published").exists());
    assert!(!store.is_packed());
}

#[test]
fn an_interrupted_pack_is_harmless() {
    let (tmp, exp, store) = fixture();
    let out = tmp.path().join("packed");
    pack(&store, &out, &PackOptions::default()).expect("pack");
    let clean = tree(&out);
    let packed = Store::open(&out).unwrap();
    let numbers_before = numbers(&analyse(&exp, &packed));

    // What a kill mid-pack leaves: a half-written file beside a run's records, and a staged
    // run directory that was never renamed into place (with a complete-looking run in it).
    let cell = exp.cells[0].hash.short();
    let run_dir = out.join(&cell).join("seed-0");
    std::fs::write(
        run_dir.join(".records.parquet.somehost.4242.0.tmp"),
        b"half a parquet",
    )
    .unwrap();
    let staged = out.join(&cell).join(".seed-7.somehost.4242.1.tmp");
    std::fs::create_dir(&staged).unwrap();
    for f in ["manifest.json", "records.parquet"] {
        std::fs::copy(run_dir.join(f), staged.join(f)).unwrap();
    }
    std::fs::write(out.join(".PACKED.json.somehost.4242.2.tmp"), b"{").unwrap();

    // Readers see exactly what they saw.
    assert_eq!(numbers(&analyse(&exp, &packed)), numbers_before);
    assert_eq!(packed.list().unwrap().len(), 10);
    let d = wsrl::diff::diff(&side(store.root()), &side(&out));
    assert_eq!((d.totals.identical, d.totals.changed), (10, 0));

    // The next pack removes the leftovers and changes nothing else.
    let r = pack(&store, &out, &PackOptions::default()).expect("pack again");
    assert!(r.added.is_empty());
    assert_eq!(tree(&out), clean);
}

#[test]
fn unpacked_runs_are_done_in_the_store_and_pack_to_the_same_bytes() {
    let (tmp, exp, store) = fixture();
    let out = tmp.path().join("packed");
    pack(&store, &out, &with_external()).expect("pack");
    let packed = Store::open(&out).unwrap();

    let fresh = Store::open(tmp.path().join("fresh")).unwrap();
    let r = unpack(&packed, &fresh).expect("unpack");
    assert_eq!((r.added.len(), r.runs), (10, 10));
    assert_eq!(r.external_written, ["original"]);
    assert!(!fresh.is_packed());
    for s in fresh.list().unwrap() {
        assert!(matches!(s.state, RunState::Done { epochs: 100 }), "{s:?}");
    }
    // A grid run finds them done; the store stays writable for the rest.
    let cell = &exp.cells[0];
    assert!(matches!(
        fresh
            .begin_run(&cell.spec, 0, cell.epochs, "3.17.0")
            .unwrap_err(),
        StoreError::AlreadyDone { .. }
    ));
    fresh
        .begin_run(&cell.spec, 5, cell.epochs, "3.17.0")
        .unwrap()
        .finish(&curve(100, 5, 0))
        .unwrap();
    // Unpacking again: all there already.
    let r = unpack(&packed, &fresh).expect("unpack again");
    assert_eq!((r.added.len(), r.unchanged.len()), (0, 10));

    // Packing that store into the same folder adds the new seed, leaves the others.
    let r = pack(&fresh, &out, &PackOptions::default()).expect("pack the fresh store");
    assert_eq!(r.added, [format!("{}/seed-5", cell.hash.short())]);
    assert_eq!(r.unchanged.len(), 10);

    // The store's own runs are never overwritten by an unpack.
    let theirs = Store::open(tmp.path().join("theirs")).unwrap();
    write_store(&theirs, &exp, 7);
    let before = tree(theirs.root());
    let msg = unpack(&packed, &theirs).unwrap_err().to_string();
    assert!(msg.contains("records differ from epoch 1 on"), "{msg}");
    assert_eq!(tree(theirs.root()), before);
    // Nor does a packed run replace one in progress.
    let busy = Store::open(tmp.path().join("busy")).unwrap();
    let mut h = busy
        .begin_run(&cell.spec, 1, cell.epochs, "3.17.0")
        .unwrap();
    h.save_checkpoint(
        10,
        &0u32,
        wsrl::store::ReplayChunk::EMPTY,
        &curve(100, 1, 0)[..10],
    )
    .unwrap();
    h.suspend().unwrap();
    let before = tree(busy.root());
    let msg = unpack(&packed, &busy).unwrap_err().to_string();
    assert!(
        msg.contains(&format!(
            "{}/seed-1: the store's run is partial at epoch 10 of 100",
            cell.hash.short()
        )),
        "{msg}"
    );
    assert_eq!(tree(busy.root()), before);
}

// ---------------------------------------------------------------------------------------------
// The CLI on a real grid: pack, then `grid status`, `audit`, `report` and `diff` read the
// packed folder, and nothing runs into it.

const REAL_SPEC: &str = r#"
envs = ["HalfCheetah-v2"]
archs = ["baseline"]
epochs = 2
seeds = [0, 1]
"#;

fn wsrl(args: &[&str], paths: &[&Path]) -> (Option<i32>, String, String) {
    let mut cmd = Command::new(BIN);
    let mut paths = paths.iter();
    for a in args {
        if *a == "{}" {
            cmd.arg(paths.next().expect("a path per {}"));
        } else {
            cmd.arg(a);
        }
    }
    let out = cmd.env_remove("WSRL_STORE").output().expect("wsrl runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The one cell directory of a packed folder.
fn spec_cell(dir: &Path) -> String {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .find(|n| n.len() == 12)
        .expect("a cell directory")
}

#[test]
fn the_cli_packs_a_real_grid_that_every_reader_reads() {
    let tmp = tempfile::tempdir().unwrap();
    let spec: PathBuf = tmp.path().join("one.toml");
    std::fs::write(&spec, REAL_SPEC).unwrap();
    let runs = tmp.path().join("runs");
    let out = tmp.path().join("results/one");
    let (code, _, err) = wsrl(
        &[
            "grid", "run", "{}", "--store", "{}", "--quiet", "--jobs", "2",
        ],
        &[&spec, &runs],
    );
    assert_eq!(code, Some(0), "{err}");

    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[&runs, &out]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        text.contains("2 runs added, 0 unchanged, 0 extended, 0 replaced"),
        "{text}"
    );
    assert!(text.contains("2 runs in 1 cells"), "{text}");
    assert!(text.contains(" per run"), "{text}");
    eprintln!("{text}");

    // grid status counts both done, with the digests of the store's runs.
    let status = |store: &Path| {
        wsrl(
            &[
                "grid",
                "status",
                "{}",
                "--store",
                "{}",
                "--json",
                "--no-slurm",
                "--digests",
            ],
            &[&spec, store],
        )
    };
    let (code, text, err) = status(&out);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(
        text.matches("\"state\": \"done (2 epochs)\"").count(),
        2,
        "{text}"
    );
    assert_eq!(text, status(&runs).1);
    // The diff finds the same bits.
    let (code, text, err) = wsrl(
        &["diff", "{}", "{}", "--fail-on", "changed"],
        &[&runs, &out],
    );
    assert_eq!(code, Some(0), "{text}\n{err}");
    assert!(text.contains("no bit changed"), "{text}");
    // The audit and the report read it.
    let (code, text, err) = wsrl(&["audit", "{}", "--store", "{}", "--json"], &[&spec, &out]);
    assert_eq!(code, Some(0), "{err}");
    let (_, from_store, _) = wsrl(&["audit", "{}", "--store", "{}", "--json"], &[&spec, &runs]);
    assert_eq!(
        text,
        from_store.replace(&runs.display().to_string(), &out.display().to_string())
    );
    let report = tmp.path().join("report");
    let (code, _, err) = wsrl(
        &["report", "{}", "--store", "{}", "--out", "{}"],
        &[&spec, &out, &report],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(report.join("index.html").is_file());

    // Nothing runs into it: exit 2 and the message, nothing changed.
    let before = tree(&out);
    let more = tmp.path().join("more.toml");
    std::fs::write(&more, REAL_SPEC.replace("[0, 1]", "[0, 1, 2]")).unwrap();
    let (code, _, err) = wsrl(
        &["grid", "run", "{}", "--store", "{}", "--quiet"],
        &[&more, &out],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("is a packed results folder (read-only)"),
        "{err}"
    );
    assert!(err.contains(&out.display().to_string()), "{err}");
    let (code, _, err) = wsrl(
        &[
            "grid",
            "run-one",
            &spec_cell(&out),
            "--seed",
            "5",
            "--epochs",
            "2",
            "--store",
            "{}",
        ],
        &[&out],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("read-only"), "{err}");
    assert_eq!(tree(&out), before);

    // Packing conflicting results: exit 2, the run named, nothing changed.
    let other = tmp.path().join("other");
    let (code, _, err) = wsrl(
        &[
            "grid", "run", "{}", "--store", "{}", "--quiet", "--jobs", "2",
        ],
        &[&spec, &other],
    );
    assert_eq!(code, Some(0), "{err}");
    let (code, text, err) = wsrl(&["store", "pack", "{}", "{}"], &[&other, &out]);
    assert_eq!(code, Some(2), "{text}\n{err}");
    assert!(
        err.contains("seed-0: records differ in wall-clock times only"),
        "{err}"
    );
    assert_eq!(tree(&out), before);

    // Unpack into a new store: grid status there counts them done.
    let back = tmp.path().join("back");
    let (code, text, err) = wsrl(&["store", "unpack", "{}", "{}"], &[&out, &back]);
    assert_eq!(code, Some(0), "{err}");
    assert!(text.contains("2 runs added"), "{text}");
    let (code, _, err) = wsrl(
        &["grid", "run", "{}", "--store", "{}", "--dry-run"],
        &[&spec, &back],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("2 runs: 2 done, 0 partial"), "{err}");

    // --spec packs the runs that experiment plans: seed 1 of the two.
    let one = tmp.path().join("seed1.toml");
    std::fs::write(&one, REAL_SPEC.replace("[0, 1]", "[1]")).unwrap();
    let part = tmp.path().join("results/seed1");
    let (code, text, err) = wsrl(
        &["store", "pack", "{}", "{}", "--spec", "{}"],
        &[&runs, &part, &one],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(text.contains("1 runs in 1 cells"), "{text}");
    assert!(part.join(spec_cell(&part)).join("seed-1").is_dir());
    // A spec that does not resolve: exit 2, the file named, nothing written.
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, REAL_SPEC.replace("epochs = 2", "epochs = \"two\"")).unwrap();
    let nowhere = tmp.path().join("results/bad");
    let (code, _, err) = wsrl(
        &["store", "pack", "{}", "{}", "--spec", "{}"],
        &[&runs, &nowhere, &bad],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("bad.toml"), "{err}");
    assert!(!nowhere.exists());
}
