//! A run's life through the store: checkpoints, resume, corruption, pruning, listing.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::checkpoint::tests::transitions;
use super::records::sample_records;
use super::*;
use crate::spec::{CellSpec, resolve_str};

#[derive(Clone, Debug, Serialize, Deserialize)]
struct State {
    weights: Vec<f32>,
    adam_t: u64,
    rng_words: [u64; 4],
    sigma: f64,
}

#[derive(Debug, Serialize, Deserialize)]
struct OtherState {
    text: String,
}

fn state(epoch: u32) -> State {
    State {
        weights: (0..1000).map(|i| i as f32 * 1e-3 + epoch as f32).collect(),
        adam_t: u64::from(epoch) * 500,
        rng_words: [1, 2, 3, u64::from(epoch)],
        sigma: f64::NAN,
    }
}

/// Walker2d (obs 17, act 6), 6 epochs, a 25-transition memory.
fn cell() -> CellSpec {
    let text = r#"
envs = ["Walker2d-v2"]
archs = ["baseline"]
epochs = 6
[hyperparameters]
memory_limit = 25
batch_size = 8
"#;
    resolve_str(text, Path::new("t.toml"), None)
        .unwrap()
        .cells
        .remove(0)
        .spec
}

const OBS: usize = 17;
const ACT: usize = 6;

/// Saves checkpoints after epochs 1..=n, 10 new transitions each.
fn run_epochs(h: &mut RunHandle, from: u32, to: u32) {
    let all = sample_records(to.max(6));
    for e in from..=to {
        let chunk = transitions(u64::from(e - 1) * 10, 10, OBS, ACT);
        h.save_checkpoint(e, &state(e), chunk.as_chunk(), &all[..e as usize])
            .unwrap();
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn bits_equal(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn checkpoint_round_trip_with_ring_window_and_pruning() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path().join("runs")).unwrap();
    let c = cell();
    let mut h = store.begin_run(&c, 3, 6, "3.17.0").unwrap();
    let dir = h.dir().to_path_buf();
    assert_eq!(dir, store.run_dir(&c.hash(), 3));
    assert_eq!(h.seed(), 72314 + 347 * 3);
    run_epochs(&mut h, 1, 4);
    // The newest two checkpoints, and the segments overlapping the last 25 transitions of
    // either (checkpoint 3 still needs transitions 5..10 of the first segment).
    assert_eq!(
        names(&dir),
        [
            "checkpoint-3.bin",
            "checkpoint-4.bin",
            "lock",
            "manifest.json",
            "records.parquet",
            "replay-0-10.seg",
            "replay-10-20.seg",
            "replay-20-30.seg",
            "replay-30-40.seg",
        ]
    );
    assert_eq!(h.manifest().epochs_done, 4);
    drop(h);

    let mut h = store.begin_run(&c, 3, 6, "3.17.0").unwrap();
    assert_eq!(h.manifest().sessions.len(), 2);
    let r = h.load_latest_checkpoint::<State>().unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let l = r.checkpoint.unwrap();
    assert_eq!(l.epoch, 4);
    assert_eq!(l.path, dir.join("checkpoint-4.bin"));
    let s = state(4);
    assert!(bits_equal(&l.state.weights, &s.weights));
    assert_eq!((l.state.adam_t, l.state.rng_words), (s.adam_t, s.rng_words));
    assert!(l.state.sigma.is_nan());
    let want = sample_records(4);
    assert!(l.records.iter().zip(&want).all(|(a, b)| a == b));
    // 40 transitions added, a memory of 25: transitions 15..40.
    let expect = transitions(15, 25, OBS, ACT);
    assert_eq!(
        (l.replay.first, l.replay.total, l.replay.len()),
        (15, 40, 25)
    );
    assert!(bits_equal(&l.replay.obs0, &expect.obs0));
    assert!(bits_equal(&l.replay.actions, &expect.actions));
    assert!(bits_equal(&l.replay.rewards, &expect.rewards));
    assert!(bits_equal(&l.replay.obs1, &expect.obs1));
    assert_eq!(l.replay.terminals, expect.terminals);

    // Continue where it stopped, finish: checkpoints and segments go but the last one and
    // what it needs (what an extension resumes from), records stay.
    run_epochs(&mut h, 5, 5);
    assert!(!names(&dir).contains(&"replay-0-10.seg".to_string()));
    assert!(!names(&dir).contains(&"checkpoint-3.bin".to_string()));
    run_epochs(&mut h, 6, 6);
    h.finish(&sample_records(6)).unwrap();
    assert_eq!(
        names(&dir),
        [
            "checkpoint-6.bin",
            "manifest.json",
            "records.parquet",
            "replay-30-40.seg",
            "replay-40-50.seg",
            "replay-50-60.seg",
        ]
    );
    assert_eq!(
        store
            .read_manifest(&c.hash(), 3)
            .unwrap()
            .unwrap()
            .checkpoint_epoch,
        Some(6)
    );
    let back = store.read_records(&c.hash(), 3).unwrap();
    assert_eq!(back.len(), 6);
    assert!(back.iter().zip(&sample_records(6)).all(|(a, b)| a == b));
    assert_eq!(
        store.run_state(&c.hash(), 3, 6),
        RunState::Done { epochs: 6 }
    );
    match store.begin_run(&c, 3, 6, "3.17.0") {
        Err(StoreError::AlreadyDone { epochs: 6, .. }) => {}
        other => panic!("{other:?}"),
    }
    // Fewer epochs: the prefix, done.
    assert_eq!(
        store.run_state(&c.hash(), 3, 4),
        RunState::Done { epochs: 4 }
    );
    assert_eq!(store.read_records_upto(&c.hash(), 3, 4).unwrap().len(), 4);
    assert!(matches!(
        store.begin_run(&c, 3, 4, "x"),
        Err(StoreError::AlreadyDone { .. })
    ));
}

#[test]
fn a_done_run_extends_from_its_final_checkpoint() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path().join("runs")).unwrap();
    let c = cell();
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    run_epochs(&mut h, 1, 6);
    h.finish(&sample_records(6)).unwrap();
    assert_eq!(
        store.run_state(&c.hash(), 0, 8),
        RunState::Partial {
            epoch: 6,
            resumes_from: 6,
            of: 8,
            interrupted: false,
            extends: true
        }
    );

    assert_eq!(
        store.run_state(&c.hash(), 0, 8).to_string(),
        "done to epoch 6; extends to 8 from its checkpoint at epoch 6"
    );
    // Without the checkpoint's file (a published run unpacked), it is recomputed instead.
    let blob = store.run_dir(&c.hash(), 0).join("checkpoint-6.bin");
    let bytes = fs::read(&blob).unwrap();
    fs::remove_file(&blob).unwrap();
    assert_eq!(
        store.run_state(&c.hash(), 0, 8).to_string(),
        "done to epoch 6; extends to 8 by recomputing it from its start (no checkpoint kept)"
    );
    fs::write(&blob, bytes).unwrap();
    let mut h = store.begin_run(&c, 0, 8, "x").unwrap();
    assert_eq!(h.manifest().epochs_goal, 8);
    let l = h
        .load_latest_checkpoint::<State>()
        .unwrap()
        .checkpoint
        .unwrap();
    assert_eq!(l.epoch, 6);
    assert_eq!((l.replay.first, l.replay.total), (35, 60));
    run_epochs(&mut h, 7, 8);
    h.finish(&sample_records(8)).unwrap();
    assert_eq!(
        store.run_state(&c.hash(), 0, 8),
        RunState::Done { epochs: 8 }
    );
    assert_eq!(
        store.run_state(&c.hash(), 0, 6),
        RunState::Done { epochs: 6 }
    );
    let m = store.read_manifest(&c.hash(), 0).unwrap().unwrap();
    assert_eq!(
        (m.epochs_done, m.checkpoint_epoch, m.sessions.len()),
        (8, Some(8), 2)
    );
}

#[test]
fn a_kill_after_the_last_checkpoint_but_before_finishing_leaves_the_run_to_finish() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path().join("runs")).unwrap();
    let c = cell();
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    run_epochs(&mut h, 1, 6);
    std::mem::forget(h); // SIGKILL: no finish, the lock stays behind naming a dead session
    let lock = store.run_dir(&c.hash(), 0).join(lock::LOCK_FILE);
    let mut l = lock::read_lock(&lock).unwrap().unwrap();
    l.pid = i32::MAX as u32; // above any pid_max: no such process
    fs::write(&lock, serde_json::to_vec(&l).unwrap()).unwrap();
    // All six records are on disk, but the final parameters are not: not done at 6 ...
    let m = store.read_manifest(&c.hash(), 0).unwrap().unwrap();
    assert_eq!((m.epochs_done, m.status.clone()), (6, RunStatus::Running));
    assert_eq!(
        store.run_state(&c.hash(), 0, 6),
        RunState::Partial {
            epoch: 6,
            resumes_from: 6,
            of: 6,
            interrupted: true,
            extends: false
        }
    );
    // ... though its first five are final for a reader asking for five.
    assert_eq!(
        store.run_state(&c.hash(), 0, 5),
        RunState::Done { epochs: 5 }
    );
    // A resume loads the last checkpoint, trains nothing more and finishes.
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    let l = h
        .load_latest_checkpoint::<State>()
        .unwrap()
        .checkpoint
        .unwrap();
    assert_eq!(l.epoch, 6);
    let params = [("actor".to_string(), "d".to_string())].into();
    h.finish_with_params(&l.records, params).unwrap();
    assert_eq!(
        store.run_state(&c.hash(), 0, 6),
        RunState::Done { epochs: 6 }
    );
    let m = store.read_manifest(&c.hash(), 0).unwrap().unwrap();
    assert_eq!(m.final_params.len(), 1);
}

#[test]
fn an_extension_without_a_checkpoint_keeps_the_records_and_checks_their_recomputation() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path().join("runs")).unwrap();
    let c = cell();
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    run_epochs(&mut h, 1, 5);
    h.finish(&sample_records(6)).unwrap(); // no checkpoint at 6: none kept
    let dir = store.run_dir(&c.hash(), 0);
    assert_eq!(names(&dir), ["manifest.json", "records.parquet"]);

    // Extending recomputes from the start; the 6 stored records stay while it does.
    let mut h = store.begin_run(&c, 0, 8, "x").unwrap();
    assert!(
        h.load_latest_checkpoint::<State>()
            .unwrap()
            .checkpoint
            .is_none()
    );
    assert_eq!(store.read_records(&c.hash(), 0).unwrap().len(), 6);
    run_epochs(&mut h, 1, 3);
    drop(h); // killed at epoch 3: the 6 records are still there, and done for 6
    assert_eq!(store.read_records(&c.hash(), 0).unwrap().len(), 6);
    assert_eq!(
        store.run_state(&c.hash(), 0, 6),
        RunState::Done { epochs: 6 }
    );
    assert_eq!(
        store.run_state(&c.hash(), 0, 8),
        RunState::Partial {
            epoch: 6,
            resumes_from: 3,
            of: 8,
            interrupted: true,
            extends: false
        }
    );

    // A recomputed record that differs from the stored one is refused.
    let mut h = store.begin_run(&c, 0, 8, "x").unwrap();
    let l = h
        .load_latest_checkpoint::<State>()
        .unwrap()
        .checkpoint
        .unwrap();
    assert_eq!(l.epoch, 3);
    let mut other = sample_records(8);
    other[3].eval_return += 1.0;
    let chunk = transitions(30, 10, OBS, ACT);
    match h.save_checkpoint(4, &state(4), chunk.as_chunk(), &other[..4]) {
        Err(StoreError::Corrupt { problem, .. }) => {
            assert!(problem.contains("epoch 4 differs"), "{problem}")
        }
        r => panic!("{r:?}"),
    }
    drop(h);
    let mut h = store.begin_run(&c, 0, 8, "x").unwrap();
    h.load_latest_checkpoint::<State>().unwrap();
    run_epochs(&mut h, 4, 8);
    h.finish(&sample_records(8)).unwrap();
    assert_eq!(
        store.run_state(&c.hash(), 0, 8),
        RunState::Done { epochs: 8 }
    );
}

/// A run checkpointed at epochs 1-3, `damage`d, then loaded again; the temp dir comes first
/// so that it outlives the rest of the tuple and is removed when the test ends.
fn corrupt_and_load(
    damage: impl Fn(&Path),
) -> (
    tempfile::TempDir,
    Resume<State>,
    std::path::PathBuf,
    Store,
    CellSpec,
) {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path().join("runs")).unwrap();
    let c = cell();
    let mut h = store.begin_run(&c, 0, 6, "3.17.0").unwrap();
    run_epochs(&mut h, 1, 3);
    let dir = h.dir().to_path_buf();
    drop(h);
    damage(&dir);
    let mut h = store.begin_run(&c, 0, 6, "3.17.0").unwrap();
    let r = h.load_latest_checkpoint::<State>().unwrap();
    (d, r, dir, store, c)
}

fn assert_fell_back_to_2(
    r: &Resume<State>,
    dir: &Path,
    bad: &str,
    problem: &str,
    store: &Store,
    c: &CellSpec,
) {
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    let w = &r.warnings[0];
    assert_eq!(w.path, dir.join(bad));
    assert!(w.problem.contains(problem), "{w}");
    assert!(
        w.to_string().contains(&dir.join(bad).display().to_string()),
        "{w}"
    );
    assert!(w.action.contains("checkpoint-2.bin"), "{w}");
    let l = r.checkpoint.as_ref().unwrap();
    assert_eq!(l.epoch, 2);
    assert!(bits_equal(&l.state.weights, &state(2).weights));
    assert_eq!(
        (l.state.adam_t, l.state.rng_words),
        (state(2).adam_t, state(2).rng_words)
    );
    assert_eq!((l.replay.first, l.replay.total), (0, 20));
    assert!(bits_equal(
        &l.replay.obs1,
        &transitions(0, 20, OBS, ACT).obs1
    ));
    // Epoch 3's record stays (the session recomputes it, checked against it); the manifest
    // resumes from the checkpoint used.
    assert_eq!(store.read_records(&c.hash(), 0).unwrap().len(), 3);
    let m = store.read_manifest(&c.hash(), 0).unwrap().unwrap();
    assert_eq!((m.epochs_done, m.checkpoint_epoch), (3, Some(2)));
}

#[test]
fn a_truncated_checkpoint_falls_back_to_the_previous_one() {
    let (_tmp, r, dir, store, c) = corrupt_and_load(|dir| {
        let p = dir.join("checkpoint-3.bin");
        let b = fs::read(&p).unwrap();
        fs::write(&p, &b[..b.len() / 2]).unwrap();
    });
    assert_fell_back_to_2(
        &r,
        &dir,
        "checkpoint-3.bin",
        "checksum mismatch",
        &store,
        &c,
    );
}

#[test]
fn a_bit_flip_in_a_checkpoint_falls_back_to_the_previous_one() {
    let (_tmp, r, dir, store, c) = corrupt_and_load(|dir| {
        let p = dir.join("checkpoint-3.bin");
        let mut b = fs::read(&p).unwrap();
        let i = b.len() / 3;
        b[i] ^= 0x01;
        fs::write(&p, &b).unwrap();
    });
    assert_fell_back_to_2(
        &r,
        &dir,
        "checkpoint-3.bin",
        "checksum mismatch",
        &store,
        &c,
    );
}

#[test]
fn a_corrupt_segment_falls_back_to_a_checkpoint_that_does_not_need_it() {
    let (_tmp, r, dir, store, c) = corrupt_and_load(|dir| {
        let p = dir.join("replay-20-30.seg");
        let mut b = fs::read(&p).unwrap();
        b[100] ^= 0x80;
        fs::write(&p, &b).unwrap();
    });
    assert!(
        r.warnings[0].problem.contains("checkpoint-3.bin"),
        "{}",
        r.warnings[0]
    );
    assert_fell_back_to_2(
        &r,
        &dir,
        "replay-20-30.seg",
        "checksum mismatch",
        &store,
        &c,
    );
}

#[test]
fn all_checkpoints_bad_means_a_fresh_start_with_every_path_reported() {
    let (_tmp, r, dir, store, c) = corrupt_and_load(|dir| {
        for e in [2, 3] {
            fs::write(dir.join(format!("checkpoint-{e}.bin")), b"WSRLCKPT garbage").unwrap();
        }
    });
    assert!(r.checkpoint.is_none());
    let paths: Vec<_> = r.warnings.iter().map(|w| w.path.clone()).collect();
    assert_eq!(
        paths,
        [dir.join("checkpoint-3.bin"), dir.join("checkpoint-2.bin")]
    );
    assert!(r.warnings.iter().all(|w| w.action.contains("afresh")));
    // The records stay, to be checked as the fresh session recomputes them.
    assert_eq!(store.read_records(&c.hash(), 0).unwrap().len(), 3);
    let m = store.read_manifest(&c.hash(), 0).unwrap().unwrap();
    assert_eq!((m.epochs_done, m.checkpoint_epoch), (3, None));
}

#[test]
fn a_checkpoint_of_another_state_type_is_not_used() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path()).unwrap();
    let c = cell();
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    run_epochs(&mut h, 1, 1);
    drop(h);
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    let r = h.load_latest_checkpoint::<OtherState>().unwrap();
    assert!(r.checkpoint.is_none());
    assert!(
        r.warnings[0].problem.contains("does not decode") || r.warnings[0].problem.contains("type"),
        "{}",
        r.warnings[0]
    );
}

#[test]
fn a_resumed_run_after_fallback_overwrites_the_bad_checkpoint() {
    let (_tmp, r, dir, _store, _c) = corrupt_and_load(|dir| {
        fs::write(dir.join("checkpoint-3.bin"), b"junk").unwrap();
    });
    assert_eq!(r.checkpoint.as_ref().unwrap().epoch, 2);
    drop(r);
    // The handle of corrupt_and_load is gone; a new session resumes from 2 and saves 3.
    let store = Store::open(dir.parent().unwrap().parent().unwrap()).unwrap();
    let c = cell();
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    let r = h.load_latest_checkpoint::<State>().unwrap();
    assert_eq!(r.checkpoint.unwrap().epoch, 2);
    run_epochs(&mut h, 3, 3);
    drop(h);
    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    let r = h.load_latest_checkpoint::<State>().unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.checkpoint.unwrap().replay.total, 30);
}

#[test]
fn inconsistent_calls_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path()).unwrap();
    let mut h = store.begin_run(&cell(), 1, 6, "x").unwrap();
    let recs = sample_records(2);
    let e = h
        .save_checkpoint(2, &state(2), ReplayChunk::EMPTY, &recs[..1])
        .unwrap_err();
    assert!(matches!(e, StoreError::Invalid { .. }), "{e}");
    let t = transitions(0, 3, OBS + 1, ACT);
    let e = h
        .save_checkpoint(1, &state(1), t.as_chunk(), &recs[..1])
        .unwrap_err();
    assert!(e.to_string().contains("`obs0`"), "{e}");
    h.save_checkpoint(1, &state(1), ReplayChunk::EMPTY, &recs[..1])
        .unwrap();
    let e = h
        .save_checkpoint(1, &state(1), ReplayChunk::EMPTY, &recs[..1])
        .unwrap_err();
    assert!(e.to_string().contains("not after"), "{e}");
    let e = h.finish(&recs).unwrap_err();
    assert!(
        e.to_string().contains("expected one per epoch 1..=6"),
        "{e}"
    );
}

#[test]
fn a_second_session_on_a_running_run_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path()).unwrap();
    let _h = store.begin_run(&cell(), 0, 6, "x").unwrap();
    match store.begin_run(&cell(), 0, 6, "x") {
        Err(StoreError::Locked { pid, .. }) => assert_eq!(pid, std::process::id()),
        other => panic!("{other:?}"),
    }
}

#[test]
fn cell_file_and_manifest_describe_the_run() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path()).unwrap();
    let c = cell();
    let h = store.begin_run(&c, 2, 6, "3.17.0").unwrap();
    let cf = store.read_cell(&c.hash()).unwrap().unwrap();
    assert_eq!(
        cf,
        CellFile {
            hash: c.hash(),
            cell: c.clone()
        }
    );
    let m = store.read_manifest(&c.hash(), 2).unwrap().unwrap();
    assert_eq!(
        (m.seed_index, m.seed, m.status.clone()),
        (2, 72314 + 694, RunStatus::Running)
    );
    let s = &m.sessions[0];
    assert_eq!(s.mujoco_version, "3.17.0");
    assert_eq!(s.pid, std::process::id());
    assert_eq!(s.code.build_commit, env!("WSRL_BUILD_COMMIT"));
    assert!(!s.host.hostname.is_empty());
    assert_eq!(&m, h.manifest());
    let json = fs::read_to_string(h.dir().join(MANIFEST_FILE)).unwrap();
    assert!(json.contains("\"status\": \"running\""), "{json}");
}

#[test]
fn a_hash_prefix_collision_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path()).unwrap();
    let c = cell();
    let dir = store.cell_dir(&c.hash());
    fs::create_dir_all(&dir).unwrap();
    let other: crate::spec::CellHash = "ab".repeat(32).parse().unwrap();
    let json = serde_json::to_string(&CellFile {
        hash: other,
        cell: c.clone(),
    })
    .unwrap();
    fs::write(dir.join(CELL_FILE), json).unwrap();
    let e = store.begin_run(&c, 0, 6, "x").unwrap_err();
    assert!(matches!(e, StoreError::CellMismatch { .. }), "{e}");
}

#[test]
fn listing_reports_every_state() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path().join("runs")).unwrap();
    assert!(store.list().unwrap().is_empty());
    let c = cell();
    let all = sample_records(6);

    let mut h = store.begin_run(&c, 0, 6, "x").unwrap();
    run_epochs(&mut h, 1, 6);
    h.finish(&all).unwrap();

    let mut h = store.begin_run(&c, 1, 6, "x").unwrap();
    run_epochs(&mut h, 1, 2);
    h.suspend().unwrap();

    let mut h = store.begin_run(&c, 2, 6, "x").unwrap();
    run_epochs(&mut h, 1, 1);
    h.fail("critic loss is NaN", 2).unwrap();

    let mut h = store.begin_run(&c, 3, 6, "x").unwrap();
    run_epochs(&mut h, 1, 3);
    drop(h); // killed: manifest still says running, the lock is gone

    let live = store.begin_run(&c, 4, 6, "x").unwrap();

    fs::create_dir_all(store.run_dir(&c.hash(), 5)).unwrap();
    fs::write(
        store.run_dir(&c.hash(), 5).join(MANIFEST_FILE),
        b"{ not json",
    )
    .unwrap();

    let states: Vec<String> = store
        .list()
        .unwrap()
        .iter()
        .map(|r| format!("{} {}", r.seed_index, r.state))
        .collect();
    let pid = std::process::id();
    let host = manifest::hostname();
    assert_eq!(
        states[..5],
        [
            "0 done (6 epochs)".to_string(),
            "1 partial at epoch 2 of 6".into(),
            "2 failed at epoch 2: critic loss is NaN".into(),
            "3 partial at epoch 3 of 6 (interrupted)".into(),
            format!(
                "4 running at epoch 0 of 6 (pid {pid} on {host} since {}, last heard from 0 s ago)",
                live.lock().since
            ),
        ]
    );
    assert!(states[5].starts_with("5 unreadable: "), "{}", states[5]);
    assert!(states[5].contains("manifest.json"), "{}", states[5]);
    drop(live);

    let cell = crate::spec::Cell {
        hash: c.hash(),
        spec: c.clone(),
        seeds: vec![0, 7],
        epochs: 6,
    };
    let runs = store.cell_runs(&cell);
    assert_eq!(runs[0].state, RunState::Done { epochs: 6 });
    assert_eq!(runs[1].state, RunState::Missing);
}

#[test]
fn open_default_prefers_the_command_line() {
    let d = tempfile::tempdir().unwrap();
    let s = Store::open_default(Some(d.path())).unwrap();
    assert_eq!(s.root(), d.path());
    let f = d.path().join("file");
    fs::write(&f, b"").unwrap();
    assert!(Store::open(&f).is_err());
}

#[test]
fn a_cell_written_before_any_run_is_found_by_its_hash_prefix() {
    let d = tempfile::tempdir().unwrap();
    let store = Store::open(d.path()).unwrap();
    let c = cell();
    let hash = store.write_cell(&c).unwrap();
    assert_eq!(hash, c.hash());
    assert_eq!(store.write_cell(&c).unwrap(), hash, "idempotent");
    for prefix in [
        hash.to_hex(),
        hash.short(),
        hash.to_hex()[..20].to_uppercase(),
    ] {
        let found = store.find_cell(&prefix).unwrap();
        assert_eq!((found.hash, &found.cell), (hash, &c));
    }
    assert!(store.find_cell(&hash.to_hex()[..8]).is_err(), "too short");
    let mut wrong = hash.to_hex();
    wrong.replace_range(20..21, if &wrong[20..21] == "0" { "1" } else { "0" });
    assert!(matches!(
        store.find_cell(&wrong),
        Err(StoreError::CellMismatch { .. })
    ));
    assert!(store.find_cell("0123456789ab").is_err(), "absent");
    // Nothing ran: the run is still missing, and the listing holds no run.
    assert_eq!(store.run_state(&hash, 0, 6), RunState::Missing);
    assert!(store.list().unwrap().is_empty());
    assert_eq!(store.read_lock(&hash, 0).unwrap(), None);
}
