//! The diff of two sides, pinned on hand-made sides: seeds and cells matched, bit changes
//! found and attributed, final-performance shifts tested.

use super::attribution::Attribution;
use super::compare::*;
use super::input::{InputKind, Provenance, Side, SideCell, SideRun, SideVerdict};
use crate::arch::Arch;
use crate::diff::input::{SIDE_FORMAT, records_digest};
use crate::env::Robot;

fn prov(commit: &str, dirty: bool, cpu: &str) -> Provenance {
    Provenance {
        crate_version: "0.1.0".into(),
        build_commit: commit.into(),
        dirty: Some(dirty),
        rustc: "rustc 1.95.0".into(),
        mujoco_version: "3.17.0".into(),
        target: "x86_64-linux".into(),
        cpu_model: Some(cpu.into()),
        cpu_features: vec!["avx2".into(), "sse2".into()],
        hostname: "h".into(),
    }
}

fn run(seed: u32, curve: &[f64], p: Provenance) -> SideRun {
    let fps: Vec<[u8; 32]> = curve
        .iter()
        .map(|x| *blake3::hash(&x.to_bits().to_le_bytes()).as_bytes())
        .collect();
    SideRun {
        seed_index: seed,
        seed: 72314 + 347 * u64::from(seed),
        status: "done".into(),
        done: true,
        eval_return: curve.to_vec(),
        epoch_fingerprints: fps
            .iter()
            .map(|f| blake3::Hash::from_bytes(*f).to_hex()[..16].to_string())
            .collect(),
        records_digest: records_digest(&fps),
        final_params: [("actor".to_string(), format!("{:?}", curve.last()))].into(),
        sessions: vec![p],
        records: None,
    }
}

fn side(runs: Vec<SideRun>) -> Side {
    Side {
        format: SIDE_FORMAT,
        kind: InputKind::Store,
        path: "x".into(),
        cells: vec![SideCell {
            hash: "ab".repeat(32),
            env: Robot::ANT,
            arch: Arch::BASELINE,
            epochs: 3,
            steps_per_epoch: 1000,
            runs,
        }],
        warnings: Vec::new(),
        reproduction: Vec::new(),
    }
}

#[test]
fn a_moved_reproduction_verdict_is_carried_and_counted() {
    let p = prov("c1", false, "cpu");
    let a = side(vec![run(0, &[1.0, 2.0, 3.0], p.clone())]);
    let verdict = |label: &str, agreement| SideVerdict {
        hash: "ab".repeat(32),
        agreement,
        label: label.into(),
        difference: Some(10.0),
        p_holm: Some(0.5),
        n_ours: 10,
        n_original: 10,
    };
    let (mut a1, mut b1) = (a.clone(), a.clone());
    a1.reproduction = vec![verdict(
        "consistent",
        crate::analysis::Agreement::Consistent,
    )];
    b1.reproduction = vec![verdict("differs", crate::analysis::Agreement::Differs)];
    let d = diff(&a1, &b1);
    assert!(d.cells[0].reproduction.changed);
    assert_eq!(d.cells[0].reproduction.label(), "consistent -> differs");
    assert_eq!(d.totals.reproduction_changed, 1);
    // The same verdict on both sides is no change; a side without one is no change either.
    let d = diff(&a1, &a1.clone());
    assert!(!d.cells[0].reproduction.changed && d.totals.reproduction_changed == 0);
    let d = diff(&a, &b1);
    assert!(!d.cells[0].reproduction.changed);
    assert_eq!(d.cells[0].reproduction.label(), "differs");
}

#[test]
fn identical_sides_are_same_bits() {
    let p = prov("c1", false, "cpu");
    let a = side(vec![run(0, &[1.0, 2.0, 3.0], p.clone())]);
    let d = diff(&a, &a.clone());
    assert_eq!(d.cells[0].verdict, Verdict::SameBits);
    assert_eq!(d.headline.attribution, Attribution::NoChange);
    assert!(!d.any_change());
}

#[test]
fn the_first_differing_epoch_and_largest_difference_are_found() {
    let p = prov("c1", false, "cpu");
    let a = side(vec![run(0, &[1.0, 2.0, 3.0], p.clone())]);
    let b = side(vec![run(0, &[1.0, 2.5, 1.0], p)]);
    let d = diff(&a, &b);
    match &d.cells[0].seeds[0].status {
        SeedStatus::Changed {
            first_epoch,
            max_abs_diff,
            max_diff_epoch,
            ..
        } => {
            assert_eq!(*first_epoch, Some(2));
            assert_eq!(*max_abs_diff, 2.0);
            assert_eq!(*max_diff_epoch, Some(3));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(d.cells[0].verdict, Verdict::WithinNoise);
    assert_eq!(d.headline.attribution, Attribution::Unexplained);
}

#[test]
fn a_shorter_run_parts_where_it_ends() {
    let p = prov("c1", false, "cpu");
    let a = side(vec![run(0, &[1.0, 2.0, 3.0], p.clone())]);
    let b = side(vec![run(0, &[1.0, 2.0], p)]);
    match &diff(&a, &b).cells[0].seeds[0].status {
        SeedStatus::Changed {
            first_epoch, notes, ..
        } => {
            assert_eq!(*first_epoch, Some(3));
            assert!(notes[0].contains("A has 3 epochs, B has 2"), "{notes:?}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn same_commit_other_cpu_is_the_platform_only() {
    let a = side(vec![run(0, &[1.0, 2.0], prov("c1", false, "Intel"))]);
    let b = side(vec![run(0, &[1.0, 2.1], prov("c1", false, "AMD"))]);
    let d = diff(&a, &b);
    assert_eq!(d.headline.attribution, Attribution::PlatformOnly);
    assert!(d.headline.message.contains("can only be the platform"));
}

#[test]
fn a_dirty_checkout_or_another_commit_is_not_blamed_on_the_platform() {
    let a = side(vec![run(0, &[1.0, 2.0], prov("c1", true, "Intel"))]);
    let b = side(vec![run(0, &[1.0, 2.1], prov("c1", false, "AMD"))]);
    assert_eq!(diff(&a, &b).headline.attribution, Attribution::Uncommitted);
    let b = side(vec![run(0, &[1.0, 2.1], prov("c2", false, "AMD"))]);
    let d = diff(&a, &b);
    assert_eq!(d.headline.attribution, Attribution::Code);
    assert!(d.headline.message.contains("platform differs too"));
}

#[test]
fn seeds_and_cells_on_one_side_only() {
    let p = prov("c1", false, "cpu");
    let a = side(vec![run(0, &[1.0], p.clone()), run(1, &[1.0], p.clone())]);
    let b = side(vec![run(0, &[1.0], p.clone()), run(2, &[1.0], p)]);
    let d = diff(&a, &b);
    let c = &d.cells[0];
    assert_eq!((c.identical, c.only_in_a, c.only_in_b), (1, 1, 1));
    assert_eq!(c.verdict, Verdict::WithinNoise);
    let mut other = b.clone();
    other.cells[0].hash = "cd".repeat(32);
    let d = diff(&a, &other);
    let v: Vec<Verdict> = d.cells.iter().map(|c| c.verdict).collect();
    assert!(v.contains(&Verdict::OnlyInA) && v.contains(&Verdict::OnlyInB));
}

#[test]
fn a_clear_shift_over_ten_seeds_is_significant_with_its_sign() {
    let p = prov("c1", false, "cpu");
    let mk = |off: f64| {
        side(
            (0..10)
                .map(|s| run(s, &[off + f64::from(s) * 0.1], p.clone()))
                .collect(),
        )
    };
    let d = diff(&mk(0.0), &mk(100.0));
    assert_eq!(d.cells[0].verdict, Verdict::SignificantlyBetter);
    assert!(d.any_significant());
    let d = diff(&mk(100.0), &mk(0.0));
    assert_eq!(d.cells[0].verdict, Verdict::SignificantlyWorse);
    assert!((d.cells[0].delta_mean + 100.0).abs() < 1e-9);
}

#[test]
fn sides_round_trip_through_json_with_nan() {
    let p = prov("c1", false, "cpu");
    let s = side(vec![run(0, &[1.0, f64::NAN], p)]);
    let back: Side = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
    assert!(back.cells[0].runs[0].eval_return[1].is_nan());
    assert_eq!(
        back.cells[0].runs[0].records_digest,
        s.cells[0].runs[0].records_digest
    );
}
