//! The checkpoint codec's tests: round trips, damage detection, and (ignored) its cost.

use super::*;

/// `n` distinct transitions starting at global index `start`.
pub(crate) fn transitions(start: u64, n: usize, obs_dim: usize, act_dim: usize) -> ReplayColumns {
    let v = |g: u64, k: usize, salt: f32| (g as f32) * 0.5 + k as f32 * 0.001 + salt;
    let mut c = ReplayColumns {
        obs_dim,
        act_dim,
        first: start,
        total: start + n as u64,
        ..Default::default()
    };
    for g in start..start + n as u64 {
        c.obs0.extend((0..obs_dim).map(|k| v(g, k, 0.25)));
        c.actions.extend((0..act_dim).map(|k| -v(g, k, 0.0)));
        c.rewards
            .push(if g % 7 == 0 { f32::NAN } else { v(g, 0, -3.0) });
        c.obs1.extend((0..obs_dim).map(|k| v(g, k, 0.75)));
        c.terminals.push(g % 5 == 4);
    }
    c
}

fn same(a: &ReplayColumns, b: &ReplayColumns) -> bool {
    let bits = |x: &[f32], y: &[f32]| {
        x.len() == y.len() && x.iter().zip(y).all(|(a, b)| a.to_bits() == b.to_bits())
    };
    a.first == b.first
        && a.total == b.total
        && bits(&a.obs0, &b.obs0)
        && bits(&a.actions, &b.actions)
        && bits(&a.rewards, &b.rewards)
        && bits(&a.obs1, &b.obs1)
        && a.terminals == b.terminals
}

#[test]
fn segments_round_trip_bit_for_bit() {
    let d = tempfile::tempdir().unwrap();
    let a = transitions(0, 30, 3, 2);
    let b = transitions(30, 20, 3, 2);
    let ra = write_segment(d.path(), 0, 3, 2, &a.as_chunk()).unwrap();
    let rb = write_segment(d.path(), 30, 3, 2, &b.as_chunk()).unwrap();
    assert_eq!(ra.file, "replay-0-30.seg");
    let all = load_replay(d.path(), 3, 2, 50, 1000, &[ra.clone(), rb.clone()]).unwrap();
    assert!(same(&all, &transitions(0, 50, 3, 2)));
    // A window smaller than what the segments hold keeps the newest transitions.
    let last = load_replay(d.path(), 3, 2, 50, 35, &[ra, rb]).unwrap();
    assert!(same(&last, &transitions(15, 35, 3, 2)));
}

#[test]
fn segment_corruption_is_detected() {
    let d = tempfile::tempdir().unwrap();
    let a = transitions(0, 10, 4, 2);
    let r = write_segment(d.path(), 0, 4, 2, &a.as_chunk()).unwrap();
    let path = d.path().join(&r.file);
    let good = fs::read(&path).unwrap();

    let mut flipped = good.clone();
    flipped[SEGMENT_HEADER + 17] ^= 0x10;
    fs::write(&path, &flipped).unwrap();
    let (p, problem) = load_replay(d.path(), 4, 2, 10, 100, std::slice::from_ref(&r)).unwrap_err();
    assert_eq!(p, path);
    assert!(problem.contains("checksum mismatch"), "{problem}");

    fs::write(&path, &good[..good.len() - 9]).unwrap();
    let (_, problem) = load_replay(d.path(), 4, 2, 10, 100, std::slice::from_ref(&r)).unwrap_err();
    assert!(problem.contains("truncated"), "{problem}");

    let mut header = good.clone();
    header[33] ^= 0x01; // count
    fs::write(&path, &header).unwrap();
    let (_, problem) = load_replay(d.path(), 4, 2, 10, 100, std::slice::from_ref(&r)).unwrap_err();
    assert!(
        problem.contains("header says transitions 0..266"),
        "{problem}"
    );

    fs::write(&path, &good[..20]).unwrap();
    let (_, problem) = load_replay(d.path(), 4, 2, 10, 100, std::slice::from_ref(&r)).unwrap_err();
    assert!(problem.contains("truncated"), "{problem}");

    fs::remove_file(&path).unwrap();
    let (_, problem) = load_replay(d.path(), 4, 2, 10, 100, std::slice::from_ref(&r)).unwrap_err();
    assert!(problem.contains("cannot read"), "{problem}");

    // A valid segment with other content (rewritten by another session) is not taken.
    let other = transitions(1, 10, 4, 2);
    write_segment(d.path(), 0, 4, 2, &other.as_chunk()).unwrap();
    let (_, problem) = load_replay(d.path(), 4, 2, 10, 100, std::slice::from_ref(&r)).unwrap_err();
    assert!(
        problem.contains("not the one the checkpoint wrote"),
        "{problem}"
    );
}

#[test]
fn live_segments_follow_the_ring_window() {
    let seg = |start, count| SegmentRef {
        file: String::new(),
        start,
        count,
        checksum: String::new(),
    };
    let prev = vec![seg(0, 10), seg(10, 10)];
    let live = live_segments(&prev, Some(seg(20, 10)), 30, 15);
    assert_eq!(live.iter().map(|s| s.start).collect::<Vec<_>>(), [10, 20]);
    let live = live_segments(&prev, None, 20, 100);
    assert_eq!(live.len(), 2);
}

#[test]
fn chunk_lengths_are_checked() {
    let a = transitions(0, 3, 4, 2);
    assert!(a.as_chunk().check(4, 2).is_ok());
    let e = a.as_chunk().check(5, 2).unwrap_err();
    assert!(e.contains("`obs0` has 12 values, expected 15"), "{e}");
}

/// `cargo test --release -- --ignored codec_cost --nocapture`: what the state blob codec
/// costs for a Humanoid-sized state (networks, targets, Adam moments: ~1.2M floats).
mod codec_cost {
    #[derive(serde::Serialize, serde::Deserialize)]
    struct State {
        params: Vec<f32>,
        moments: Vec<f64>,
        counters: [u64; 8],
    }

    #[test]
    #[ignore = "a measurement, not a check"]
    fn codec_cost() {
        let s = State {
            params: (0..400_000).map(|i| (i as f32).sin()).collect(),
            moments: (0..800_000).map(|i| (i as f64).cos() * 1e-7).collect(),
            counters: [7; 8],
        };
        let t = std::time::Instant::now();
        let b = bincode::serde::encode_to_vec(&s, bincode::config::standard()).unwrap();
        let enc = t.elapsed();
        let t = std::time::Instant::now();
        let (back, _): (State, usize) =
            bincode::serde::decode_from_slice(&b, bincode::config::standard()).unwrap();
        let dec = t.elapsed();
        assert_eq!(back.params.len(), s.params.len());
        println!("bincode: {} bytes, encode {enc:?}, decode {dec:?}", b.len());
        let t = std::time::Instant::now();
        let j = serde_json::to_vec(&s).unwrap();
        let enc = t.elapsed();
        let t = std::time::Instant::now();
        let back: State = serde_json::from_slice(&j).unwrap();
        let dec = t.elapsed();
        let exact = back
            .moments
            .iter()
            .zip(&s.moments)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        println!(
            "json: {} bytes, encode {enc:?}, decode {dec:?}, f64 exact: {exact}",
            j.len()
        );
    }
}

#[test]
fn a_version_1_checkpoint_still_reads_its_records_without_the_diagnostics() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(blob_name(2));
    let rec = |epoch: u32| v1::RecordV1 {
        epoch,
        step: 1000 * u64::from(epoch),
        eval_return: -3.5,
        eval_returns: vec![-3.0, -4.0],
        eval_lengths: vec![1000, 1000],
        rollout_return: f64::NAN,
        rollout_episodes: 0,
        actor_loss: 0.25,
        critic_loss: 0.5,
        q_mean: 1.5,
        param_noise_sigma: 0.2,
        param_noise_distance: 0.19,
        wall_s: 7.0,
    };
    let body = v1::BodyV1 {
        cell_hash: "0123456789ab".into(),
        seed_index: 3,
        epoch: 2,
        state_type: "u64".into(),
        obs_dim: 17,
        act_dim: 6,
        replay_total: 0,
        segments: Vec::new(),
        records: vec![rec(1), rec(2)],
        state: 42u64,
    };
    // Framed as version 1 wrote it.
    let payload = bincode::serde::encode_to_vec(&body, bincode::config::standard()).unwrap();
    let mut bytes = blob_header(1, payload.len()).to_vec();
    bytes.extend_from_slice(&payload);
    let sum = blake3::hash(&bytes);
    bytes.extend_from_slice(sum.as_bytes());
    std::fs::write(&p, &bytes).unwrap();

    let back: Body<u64> = read_blob(&p).unwrap();
    assert_eq!((back.state, back.epoch, back.seed_index), (42, 2, 3));
    assert_eq!(back.records.len(), 2);
    let r = &back.records[1];
    assert_eq!((r.epoch, r.step, r.q_mean), (2, 2000, 1.5));
    assert!(
        r.diagnostic("ent_coef").is_nan()
            && r.diagnostic("action_std").is_nan()
            && r.rollout_return.is_nan()
    );
    assert_eq!(r.diagnostic("param_noise_sigma"), 0.2);

    // A version this wsrl does not know is refused by name.
    bytes[8..12].copy_from_slice(&7u32.to_le_bytes());
    let body_end = bytes.len() - CHECKSUM;
    let sum = blake3::hash(&bytes[..body_end]);
    bytes[body_end..].copy_from_slice(sum.as_bytes());
    std::fs::write(&p, &bytes).unwrap();
    let e = read_blob::<u64>(&p).err().unwrap();
    assert!(e.contains("format version 7"), "{e}");
}

#[test]
fn a_version_2_checkpoint_still_reads_its_records() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(blob_name(3));
    let records = crate::store::records::sample_records(3);
    let body = v2::BodyV2 {
        cell_hash: "0123456789ab".into(),
        seed_index: 1,
        epoch: 3,
        state_type: "u64".into(),
        obs_dim: 17,
        act_dim: 6,
        replay_total: 0,
        segments: Vec::new(),
        records: records.iter().map(v2::RecordV2::of).collect(),
        state: 7u64,
    };
    // Framed as version 2 wrote it.
    let payload = bincode::serde::encode_to_vec(&body, bincode::config::standard()).unwrap();
    let mut bytes = blob_header(2, payload.len()).to_vec();
    bytes.extend_from_slice(&payload);
    let sum = blake3::hash(&bytes);
    bytes.extend_from_slice(sum.as_bytes());
    std::fs::write(&p, &bytes).unwrap();
    let back: Body<u64> = read_blob(&p).unwrap();
    assert_eq!((back.state, back.epoch, back.seed_index), (7, 3, 1));
    assert_eq!(back.records, records);
}
