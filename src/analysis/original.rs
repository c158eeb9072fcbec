//! Which of the original runs a cell of ours is compared with (the "pool").
//!
//! A cell's pool is every original run with the same robot, architecture, train steps per
//! cycle and exploration noise, whose planned budget is at least the cell's, cut at the
//! cell's epochs. So:
//! - Walker2d, HalfCheetah, Ant at 1000 epochs: the 1M-step runs with 25 train steps
//!   (10 seeds each), as in the paper;
//! - Humanoid at 3000 epochs: the 3M runs and the 8M runs cut at 3M, which is the pool the
//!   paper's Humanoid figure draws (`ddpg-spec.md` §11); 8M runs that stopped before 3M
//!   steps stay in the curves (as in the authors' notebook) and count as incomplete in the
//!   tables;
//! - a shorter cell (the `quick` profile's 100 epochs, say) is compared with the same runs
//!   cut at its length, which pools every budget (the algorithm does not depend on it), one
//!   run per seed index (see [`pool`]).

use crate::spec::CellSpec;
use crate::store::ExternalRun;

/// The `noise_` name of the original runs for a cell's parameter-noise settings, if the
/// original ran that noise (only adaptive parameter noise with sigma0 = delta).
pub fn noise_name(cell: &CellSpec) -> Option<String> {
    let p = &cell.ddpg()?.param_noise;
    (p.initial_sigma == p.desired_distance).then(|| format!("adaptive-param_{}", p.initial_sigma))
}

/// The original runs `cell` at `epochs` is compared with, each with the epochs it has within
/// the cut: one run per seed index.
///
/// Runs of the same seed index with different budgets are one run logged twice, not two
/// samples: the original code is deterministic per seed and never reads its budget, so the 8M
/// Humanoid runs repeat the 1M runs of their seed index value for value over all of the first
/// 1000 epochs (all 16 such pairs in the original logs). Counting both would double those
/// seeds in every statistic of a cell shorter than 1M steps; the longest log is kept.
pub fn pool<'a>(runs: &'a [ExternalRun], cell: &CellSpec, epochs: u32) -> Vec<&'a ExternalRun> {
    let (Some(noise), Some(ddpg)) = (noise_name(cell), cell.ddpg()) else {
        return Vec::new();
    };
    // The original epoch is 1000 steps; a cell with other epochs is not comparable by epoch.
    if ddpg.steps_per_epoch() != 1000 {
        return Vec::new();
    }
    let mut by_seed: std::collections::BTreeMap<u32, &ExternalRun> = Default::default();
    for r in runs.iter().filter(|r| {
        r.env == cell.env
            && r.arch == cell.arch
            && r.train_steps as usize == ddpg.train_steps
            && r.noise == noise
            && r.budget_steps >= cell.steps_of(epochs)
    }) {
        let longer = |kept: &&ExternalRun| {
            (r.epochs.len(), r.budget_steps) > (kept.epochs.len(), kept.budget_steps)
        };
        match by_seed.get(&r.seed_index) {
            Some(kept) if !longer(kept) => {}
            _ => {
                by_seed.insert(r.seed_index, r);
            }
        }
    }
    by_seed.into_values().collect()
}

/// How a cell's pool at `epochs` was chosen, in words (for the report's provenance).
pub fn pool_rule(cell: &CellSpec, epochs: u32) -> String {
    match (noise_name(cell), cell.ddpg()) {
        (_, None) => format!(
            "the original runs are DDPG's; this cell trains with {}",
            cell.algorithm.name()
        ),
        (None, _) => "no original runs used this exploration noise".into(),
        (Some(noise), Some(ddpg)) => format!(
            "original runs of {} {} with {} train steps, noise {noise}, budget >= {} steps, cut at epoch {}",
            cell.env.id(),
            cell.arch.id(),
            ddpg.train_steps,
            cell.steps_of(epochs),
            epochs
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::Robot;
    use crate::store::ExternalEpoch;

    fn run(budget: u64, seed: u32, epochs: u32) -> ExternalRun {
        ExternalRun {
            run: format!("Humanoid-v2__timesteps_{budget}__seed_{seed}"),
            env: Robot::HUMANOID,
            arch: Arch::BASELINE,
            budget_steps: budget,
            train_steps: 25,
            noise: "adaptive-param_0.2".into(),
            seed_index: seed,
            epochs: (1..=epochs)
                .map(|e| ExternalEpoch {
                    epoch: e,
                    step: 1000 * u64::from(e),
                    eval_return: f64::from(seed),
                    rollout_return: 0.0,
                    param_noise_sigma: 0.2,
                    wall_s: 1.0,
                })
                .collect(),
        }
    }

    #[test]
    fn a_seed_logged_under_two_budgets_counts_once_with_its_longest_log() {
        let text = "envs = [\"Humanoid-v2\"]\narchs = [\"baseline\"]\nepochs = 100\n";
        let exp = crate::spec::resolve_str(text, std::path::Path::new("t.toml"), None).unwrap();
        let cell = &exp.cells[0].spec;
        // The original's Humanoid: 1M seeds 0-4, 3M seeds 5-10, 8M seeds 0-4 (some stopped early).
        let mut runs: Vec<ExternalRun> = (0..5).map(|s| run(1_000_000, s, 1000)).collect();
        runs.extend((5..=10).map(|s| run(3_000_000, s, 3000)));
        runs.extend((0..5).map(|s| run(8_000_000, s, if s == 2 { 885 } else { 4000 })));
        let pool = pool(&runs, cell, 100);
        let seeds: Vec<u32> = pool.iter().map(|r| r.seed_index).collect();
        assert_eq!(seeds, (0..=10).collect::<Vec<_>>());
        // Seed 2's 8M log stopped at 885 epochs: its 1M log is the longer one.
        let budget = |s: u32| {
            pool.iter()
                .find(|r| r.seed_index == s)
                .unwrap()
                .budget_steps
        };
        assert_eq!(
            (budget(0), budget(2), budget(7)),
            (8_000_000, 1_000_000, 3_000_000)
        );
    }
}
