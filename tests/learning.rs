//! Learning checks: real training, 3 seeds x 100 epochs (100k steps), compared with the
//! original runs in `../shared/reference/original-runs.csv`. Long: `just learn-check` runs them
//! (`--ignored`, release build). Each must reach 40% of the original's across-seed mean of eval
//! return over epochs 51-100.

use std::collections::BTreeMap;
use std::path::PathBuf;

use wsrl::arch::Arch;
use wsrl::ddpg::{DdpgConfig, MemorySink, RunSetup, Trainer, rng::original_seed};
use wsrl::env::Robot;

const SEEDS: [u32; 3] = [0, 1, 2];
const EPOCHS: u32 = 100;

fn reference_csv() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/original-runs.csv");
    p.exists().then_some(p)
}

/// Per-seed mean eval return over epochs 51..=100 of the original 1M, 25-train-step runs.
fn original_window_means(csv: &PathBuf, robot: Robot, arch: Arch) -> BTreeMap<u32, f64> {
    let mut rdr = csv::Reader::from_path(csv).expect("reference csv opens");
    let headers = rdr.headers().expect("header").clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .expect("column present")
    };
    let (env, a, budget, ts, seed, epoch, ret) = (
        col("env"),
        col("arch"),
        col("timesteps_budget"),
        col("train_steps"),
        col("seed"),
        col("epoch"),
        col("eval_return"),
    );
    let mut sums: BTreeMap<u32, (f64, u32)> = BTreeMap::new();
    for row in rdr.records() {
        let row = row.expect("row parses");
        if &row[env] != robot.short_name()
            || &row[a] != arch.id()
            || &row[budget] != "1000000"
            || &row[ts] != "25"
        {
            continue;
        }
        let e: u32 = row[epoch].parse().expect("epoch");
        if (51..=100).contains(&e) {
            let s = sums.entry(row[seed].parse().expect("seed")).or_default();
            s.0 += row[ret].parse::<f64>().expect("eval_return");
            s.1 += 1;
        }
    }
    sums.into_iter()
        .map(|(k, (s, n))| (k, s / f64::from(n)))
        .collect()
}

fn ours(robot: Robot, arch: Arch) -> Vec<f64> {
    SEEDS
        .iter()
        .map(|&i| {
            let setup = RunSetup { robot, arch, cfg: DdpgConfig::default(), seed: original_seed(i) };
            let mut t = Trainer::new(setup).expect("trainer");
            let mut sink = MemorySink::default();
            t.train(EPOCHS, &mut sink).expect("training runs");
            let last = &sink.records[50..];
            let r = last.iter().map(|r| r.eval_return).sum::<f64>() / last.len() as f64;
            let rec = sink.records.last().expect("records");
            eprintln!(
                "  {robot} {arch} seed {i}: epochs 51-100 mean {r:.1}; final sigma {:.4}, q_mean {:.1}, critic loss {:.2}, {:.0} steps/s",
                rec.param_noise_sigma,
                rec.q_mean,
                rec.critic_loss,
                rec.step as f64 / rec.wall_s
            );
            r
        })
        .collect()
}

fn check(robot: Robot, arch: Arch) {
    let Some(csv) = reference_csv() else {
        eprintln!(
            "skipped: ../shared/reference/original-runs.csv is absent, nothing to compare with"
        );
        return;
    };
    let orig = original_window_means(&csv, robot, arch);
    let orig_mean = orig.values().sum::<f64>() / orig.len() as f64;
    let (lo, hi) = orig
        .values()
        .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    let ours = ours(robot, arch);
    let mean = ours.iter().sum::<f64>() / ours.len() as f64;
    eprintln!(
        "{robot} {arch}: ours {mean:.0} (seeds {:?}) vs original {orig_mean:.0} ({lo:.0}..{hi:.0}, {} seeds); threshold 40% = {:.0}",
        ours.iter().map(|x| x.round()).collect::<Vec<_>>(),
        orig.len(),
        0.4 * orig_mean
    );
    assert!(
        mean >= 0.4 * orig_mean,
        "{robot} {arch}: {mean:.1} < 40% of the original's {orig_mean:.1}"
    );
}

#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn halfcheetah_baseline_learns() {
    check(Robot::HalfCheetah, Arch::Baseline);
}

#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn walker2d_baseline_learns() {
    check(Robot::Walker2d, Arch::Baseline);
}

#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn humanoid_baseline_learns() {
    check(Robot::Humanoid, Arch::Baseline);
}

/// Not a pass/fail threshold: the original's claim is that sharing helps on Ant at 100k
/// (commander2-controller2 mean 150 vs baseline -270). Prints both per seed next to the
/// original's, and checks only that every run produced finite returns.
#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn ant_baseline_and_commander2_controller2_side_by_side() {
    let csv = reference_csv();
    for arch in [Arch::Baseline, Arch::Commander2Controller2] {
        let ours = ours(Robot::Ant, arch);
        assert!(ours.iter().all(|x| x.is_finite()));
        if let Some(csv) = &csv {
            let orig = original_window_means(csv, Robot::Ant, arch);
            let m = orig.values().sum::<f64>() / orig.len() as f64;
            eprintln!(
                "Ant {arch}: ours {ours:.0?} vs original mean {m:.0}, per seed {:.0?}",
                orig.values().collect::<Vec<_>>()
            );
        }
    }
}
