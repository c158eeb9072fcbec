//! Pins the original's noise-adaptation schedule. With 25 train steps per cycle sigma adapts
//! once per cycle, but not in the first two cycles (memory holds 50 and 100 < 128
//! transitions): 18 adaptations in epoch 1, 20 in epoch 2. So after epoch 1 sigma is
//! 0.2 * 1.01^k with k even and |k| <= 18, after epoch 2 k changes by an even amount of at
//! most 20; when every early distance is above delta = 0.2, sigma is exactly 0.2 / 1.01^18 =
//! 0.16720346 and 0.2 / 1.01^38 = 0.13703067.
//!
//! What the original runs show (`reference/original-runs.parquet`, 25 train steps): Humanoid is at exactly
//! those two values in all 73 runs; the other robots are there in most runs but not all (Ant
//! epoch 2: 35 of 69 at 0.137, the rest a few increases above it), because once the actor's
//! tanh saturates, some distances fall below delta. So the exact values are pinned for
//! Humanoid, and for every robot our sigma must be one the original runs reached.

use std::collections::BTreeSet;
use std::sync::OnceLock;

use wsrl::analysis::import;
use wsrl::arch::Arch;
use wsrl::ddpg::{DdpgConfig, Trainer};
use wsrl::env::Robot;
use wsrl::run::{MemorySink, RunSetup, rng::original_seed};
use wsrl::store::ExternalRun;

/// sigma = 0.2 * 1.01^k: returns k, asserting it is an integer.
fn exponent(sigma: f64) -> i32 {
    let k = (sigma / 0.2).ln() / 1.01f64.ln();
    assert!(
        (k - k.round()).abs() < 1e-6,
        "sigma {sigma} is not 0.2 * 1.01^k"
    );
    k.round() as i32
}

/// The sigma values (4 significant digits, as the extraction rounds them) the original
/// 25-train-step runs of `robot` had after `epoch`, from the shipped
/// `reference/original-runs.parquet`.
fn original_sigmas(robot: Robot, epoch: u32) -> Option<BTreeSet<String>> {
    static RUNS: OnceLock<Option<Vec<ExternalRun>>> = OnceLock::new();
    let runs = RUNS
        .get_or_init(|| {
            let path = import::reference_path();
            match import::import_path(&path) {
                Ok(imported) => Some(imported.runs),
                Err(e) => {
                    eprintln!("the original runs: {e}");
                    None
                }
            }
        })
        .as_ref()?;
    Some(
        runs.iter()
            .filter(|r| r.env == robot && r.train_steps == 25)
            .filter_map(|r| r.epochs.iter().find(|e| e.epoch == epoch))
            .map(|e| four_digits(e.param_noise_sigma))
            .collect(),
    )
}

/// 4 significant digits in plain notation, as the reference CSV writes floats.
fn four_digits(x: f64) -> String {
    let digits = 3 - x.abs().log10().floor() as i32;
    let s = format!("{:.*}", digits.max(0) as usize, x);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[test]
fn sigma_follows_the_original_adaptation_schedule_on_every_robot() {
    for robot in Robot::ALL {
        let setup = RunSetup {
            robot,
            arch: Arch::BASELINE,
            cfg: DdpgConfig::default(),
            seed: original_seed(0),
            physics: Default::default(),
        };
        let mut trainer = Trainer::new(setup).expect("trainer builds");
        let mut sink = MemorySink::default();
        trainer.train(2, &mut sink).expect("two epochs train");
        let (s1, s2) = (
            sink.records[0].diagnostic("param_noise_sigma"),
            sink.records[1].diagnostic("param_noise_sigma"),
        );
        let (k1, k2) = (exponent(s1), exponent(s2));
        eprintln!("{robot}: sigma after epochs 1, 2 = {s1:.8}, {s2:.8} (0.2 * 1.01^{k1}, ^{k2})");
        assert!(
            k1 % 2 == 0 && k1.abs() <= 18,
            "{robot}: 18 adaptations in epoch 1, got k = {k1}"
        );
        assert!(
            (k2 - k1) % 2 == 0 && (k2 - k1).abs() <= 20,
            "{robot}: 20 adaptations in epoch 2"
        );
        assert_eq!(sink.records[1].step, 2000);
        assert_eq!(sink.records[1].eval_returns.len(), 5);
        if robot == Robot::HUMANOID {
            assert!((s1 - 0.16720346).abs() < 1e-8, "Humanoid epoch 1: {s1}");
            assert!((s2 - 0.13703067).abs() < 1e-8, "Humanoid epoch 2: {s2}");
        }
        match (original_sigmas(robot, 1), original_sigmas(robot, 2)) {
            (Some(o1), Some(o2)) => {
                assert!(
                    o1.contains(&four_digits(s1)),
                    "{robot} epoch 1: {} not among the original's {o1:?}",
                    four_digits(s1)
                );
                assert!(
                    o2.contains(&four_digits(s2)),
                    "{robot} epoch 2: {} not among the original's {o2:?}",
                    four_digits(s2)
                );
            }
            _ => eprintln!(
                "skipped the comparison with the original runs: reference/original-runs.parquet cannot be read"
            ),
        }
    }
}

#[test]
fn four_digit_rounding_matches_the_csv() {
    assert_eq!(four_digits(0.16720346), "0.1672");
    assert_eq!(four_digits(0.13703067), "0.137");
    assert_eq!(four_digits(0.09389), "0.09389");
}
