//! Learning checks: real training, 3 seeds x 100 epochs (100k steps), compared with the
//! original runs in the shipped `reference/original-runs.parquet`. Long: `just learn-check` runs them
//! (`--ignored`, release build). Each must reach 40% of the original's across-seed mean of eval
//! return over epochs 51-100. TD3's (no original runs to compare with) must beat a random
//! policy after a small budget.

use std::collections::BTreeMap;

use wsrl::analysis::import;
use wsrl::arch::Arch;
use wsrl::ddpg::{DdpgConfig, Trainer};
use wsrl::env::Robot;
use wsrl::run::{MemorySink, RunSetup, rng::original_seed};
use wsrl::store::ExternalRun;

const SEEDS: [u32; 3] = [0, 1, 2];
const EPOCHS: u32 = 100;

/// The original runs, from the shipped `reference/original-runs.parquet`.
fn original_runs() -> Option<Vec<ExternalRun>> {
    let path = import::reference_path();
    match import::import_path(&path) {
        Ok(imported) => Some(imported.runs),
        Err(e) => {
            eprintln!("the original runs: {e}");
            None
        }
    }
}

/// Per-seed mean eval return over epochs 51..=100 of the original 1M, 25-train-step runs.
fn original_window_means(runs: &[ExternalRun], robot: Robot, arch: Arch) -> BTreeMap<u32, f64> {
    runs.iter()
        .filter(|r| {
            r.env == robot && r.arch == arch && r.budget_steps == 1_000_000 && r.train_steps == 25
        })
        .map(|r| {
            let window: Vec<f64> = r
                .epochs
                .iter()
                .filter(|e| (51..=100).contains(&e.epoch))
                .map(|e| e.eval_return)
                .collect();
            (
                r.seed_index,
                window.iter().sum::<f64>() / window.len() as f64,
            )
        })
        .collect()
}

fn ours(robot: Robot, arch: Arch) -> Vec<f64> {
    SEEDS
        .iter()
        .map(|&i| {
            let setup = RunSetup { robot, arch, cfg: DdpgConfig::default(), seed: original_seed(i), physics: Default::default() };
            let mut t = Trainer::new(setup).expect("trainer");
            let mut sink = MemorySink::default();
            t.train(EPOCHS, &mut sink).expect("training runs");
            let last = &sink.records[50..];
            let r = last.iter().map(|r| r.eval_return).sum::<f64>() / last.len() as f64;
            let rec = sink.records.last().expect("records");
            eprintln!(
                "  {robot} {arch} seed {i}: epochs 51-100 mean {r:.1}; final sigma {:.4}, q_mean {:.1}, critic loss {:.2}, {:.0} steps/s",
                rec.diagnostic("param_noise_sigma"),
                rec.q_mean,
                rec.critic_loss,
                rec.step as f64 / rec.wall_s
            );
            r
        })
        .collect()
}

fn check(robot: Robot, arch: Arch) {
    let Some(runs) = original_runs() else {
        eprintln!("skipped: the original runs cannot be read, nothing to compare with");
        return;
    };
    let orig = original_window_means(&runs, robot, arch);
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
    check(Robot::HALF_CHEETAH, Arch::BASELINE);
}

#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn walker2d_baseline_learns() {
    check(Robot::WALKER2D, Arch::BASELINE);
}

#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn humanoid_baseline_learns() {
    check(Robot::HUMANOID, Arch::BASELINE);
}

/// Not a pass/fail threshold: the original's claim is that sharing helps on Ant at 100k
/// (commander2-controller2 mean 150 vs baseline -270). Prints both per seed next to the
/// original's, and checks only that every run produced finite returns.
#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn ant_baseline_and_commander2_controller2_side_by_side() {
    let runs = original_runs();
    for arch in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER2] {
        let ours = ours(Robot::ANT, arch);
        assert!(ours.iter().all(|x| x.is_finite()));
        if let Some(runs) = &runs {
            let orig = original_window_means(runs, Robot::ANT, arch);
            let m = orig.values().sum::<f64>() / orig.len() as f64;
            eprintln!(
                "Ant {arch}: ours {ours:.0?} vs original mean {m:.0}, per seed {:.0?}",
                orig.values().collect::<Vec<_>>()
            );
        }
    }
}

/// TD3 (issue 38) with rl-zoo's MuJoCo settings (`Td3Config::default()`: 10k warm-up steps,
/// then one update per step), the baseline on HalfCheetah, 3 seeds x 30 epochs (30k steps,
/// 20k updates). Every seed's mean eval return over its last 5 epochs must exceed the best of
/// 20 episodes of a uniformly random policy on the same robot: after 20k updates the actor
/// runs, a random one does not.
#[test]
#[ignore = "long: real training; run with `just learn-check`"]
fn td3_halfcheetah_baseline_beats_a_random_policy() {
    use rand::{Rng, SeedableRng};
    use wsrl::env::make_env_with;
    use wsrl::run::Agent;
    use wsrl::td3::{Td3Config, Td3Trainer};

    let robot = Robot::HALF_CHEETAH;
    let mut env = make_env_with(robot, None, &Default::default()).expect("env");
    let mut reset_rng = wsrl::run::rng::stream(0, wsrl::run::rng::Purpose::EvalEnv);
    let mut act_rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let high = robot.action_high();
    let random = wsrl::run::eval::run_episodes(&mut env, &mut reset_rng, 20, |_, a| {
        for x in a.iter_mut() {
            *x = act_rng.random_range(-high..=high);
        }
    });
    let best_random = random.returns.iter().cloned().fold(f64::MIN, f64::max);
    eprintln!(
        "random policy: mean {:.1}, best {best_random:.1}",
        random.mean_return()
    );
    for &i in &SEEDS {
        let setup = RunSetup {
            robot,
            arch: Arch::BASELINE,
            cfg: Td3Config::default(),
            seed: original_seed(i),
            physics: Default::default(),
        };
        let mut t = Td3Trainer::start(setup).expect("trainer");
        let mut sink = MemorySink::default();
        t.train_to(30, &mut sink).expect("training runs");
        let last = &sink.records[25..];
        let r = last.iter().map(|r| r.eval_return).sum::<f64>() / last.len() as f64;
        let rec = sink.records.last().expect("records");
        eprintln!(
            "  TD3 {robot} baseline seed {i}: epochs 26-30 mean {r:.1}; q_mean {:.1}, critic loss {:.3}, {:.0} steps/s",
            rec.q_mean,
            rec.critic_loss,
            rec.step as f64 / rec.wall_s
        );
        assert!(
            r > best_random,
            "seed {i}: {r:.1} does not beat the random policy's best {best_random:.1}"
        );
    }
}
