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
//!   cut at its length, which pools every budget (the algorithm does not depend on it).

use crate::spec::CellSpec;
use crate::store::ExternalRun;

/// The `noise_` name of the original runs for a cell's parameter-noise settings, if the
/// original ran that noise (only adaptive parameter noise with sigma0 = delta).
pub fn noise_name(cell: &CellSpec) -> Option<String> {
    let p = &cell.ddpg.param_noise;
    (p.initial_sigma == p.desired_distance).then(|| format!("adaptive-param_{}", p.initial_sigma))
}

/// The original runs `cell` is compared with, each with the epochs it has within the cut.
pub fn pool<'a>(runs: &'a [ExternalRun], cell: &CellSpec) -> Vec<&'a ExternalRun> {
    let Some(noise) = noise_name(cell) else {
        return Vec::new();
    };
    // The original epoch is 1000 steps; a cell with other epochs is not comparable by epoch.
    if cell.ddpg.steps_per_epoch() != 1000 {
        return Vec::new();
    }
    runs.iter()
        .filter(|r| {
            r.env == cell.env
                && r.arch == cell.arch
                && r.train_steps as usize == cell.ddpg.train_steps
                && r.noise == noise
                && r.budget_steps >= cell.total_steps()
        })
        .collect()
}

/// How a cell's pool was chosen, in words (for the report's provenance).
pub fn pool_rule(cell: &CellSpec) -> String {
    match noise_name(cell) {
        None => "no original runs used this exploration noise".into(),
        Some(noise) => format!(
            "original runs of {} {} with {} train steps, noise {noise}, budget >= {} steps, cut at epoch {}",
            cell.env.id(),
            cell.arch.id(),
            cell.ddpg.train_steps,
            cell.total_steps(),
            cell.epochs
        ),
    }
}
