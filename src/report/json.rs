//! `report.json`: every number of the page, machine-readable (for diffs and scripts).

use std::collections::BTreeMap;

use serde::Serialize;

use super::figures::Figure;
use crate::analysis::stats::{BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, EXACT_PERMUTATION_LIMIT};

const _: () = assert!(BOOTSTRAP_RESAMPLES == 10_000 && EXACT_PERMUTATION_LIMIT == 1e6);
use crate::analysis::{
    Analysis, CellSummary, CellTrace, CellVerdict, ClaimResult, Comparison, Curve, ReportCell,
    RunInfo, SeedAudit, SeedFinal,
};
use crate::store::{CodeVersion, ExternalSource};

/// Version of the report.json layout.
pub const REPORT_FORMAT: u32 = 1;

/// An experiment file the report covers.
#[derive(Clone, Debug, Serialize)]
pub struct ExperimentInfo {
    /// Its name.
    pub name: String,
    /// The file, as given.
    pub file: String,
    /// The profile it was resolved at.
    pub profile: String,
    /// Its description.
    pub description: String,
}

/// How every number is defined.
#[derive(Clone, Debug, Serialize)]
pub struct Protocol {
    /// The evaluation, in words.
    pub evaluation: String,
    /// Final performance, in words.
    pub final_performance: String,
    /// The curves, in words.
    pub curves: String,
    /// The statistics, in words.
    pub statistics: String,
    /// The collapse rule of the audit.
    pub collapse_rule: String,
    /// The reproduction verdict's rule.
    pub verdict_rule: String,
    /// Bootstrap resamples.
    pub bootstrap_resamples: usize,
    /// Bootstrap seed.
    pub bootstrap_seed: u64,
}

/// A value and how many runs' sessions have it.
#[derive(Clone, Debug, Serialize)]
pub struct Counted<T> {
    /// The value.
    pub value: T,
    /// Sessions (a resumed run has several).
    pub sessions: usize,
}

/// A machine, as the manifests describe it.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct Machine {
    /// Host name.
    pub hostname: String,
    /// CPU model.
    pub cpu_model: Option<String>,
    /// Logical CPUs.
    pub logical_cpus: usize,
    /// SIMD features detected at run time.
    pub detected_features: Vec<String>,
    /// OS and architecture.
    pub os: String,
}

/// What produced the numbers.
#[derive(Clone, Debug, Serialize)]
pub struct Provenance {
    /// Code versions of our runs' sessions.
    pub code: Vec<Counted<CodeVersion>>,
    /// MuJoCo versions.
    pub mujoco: Vec<Counted<String>>,
    /// Machines.
    pub machines: Vec<Counted<Machine>>,
    /// The code that wrote this report.
    pub report_code: CodeVersion,
    /// The original runs' source, when compared with.
    pub original: Option<ExternalSource>,
}

/// The whole document.
#[derive(Debug, Serialize)]
pub struct ReportJson<'a> {
    /// [`REPORT_FORMAT`].
    pub format: u32,
    /// The page's title.
    pub title: String,
    /// When it was written (RFC 3339, UTC).
    pub generated: String,
    /// The store it read.
    pub store: String,
    /// `original` with `--compare original`.
    pub compare: Option<&'static str>,
    /// The experiments.
    pub experiments: &'a [ExperimentInfo],
    /// Definitions.
    pub protocol: Protocol,
    /// Remarks the page shows at the top (absent data, warnings).
    pub notes: &'a [String],
    /// The cells.
    pub cells: &'a [ReportCell],
    /// Every run.
    pub runs: &'a [RunInfo],
    /// The figures' panels and lines (their numbers are in `curves` and `seeds`).
    pub figures: &'a [Figure],
    /// The curves drawn.
    pub curves: &'a [Curve],
    /// Per-seed final performance.
    pub seeds: &'a [SeedFinal],
    /// Per-cell summaries.
    pub summaries: &'a [CellSummary],
    /// Each architecture against the baseline.
    pub vs_baseline: &'a [Comparison],
    /// Ours against the original.
    pub vs_original: &'a [Comparison],
    /// The audit.
    pub audit: &'a [SeedAudit],
    /// Per cell: do ours reproduce the original runs? (`docs/reproduction.md`.)
    pub verdicts: &'a [CellVerdict],
    /// The paper's claims on the original runs and on ours.
    pub claims: &'a [ClaimResult],
    /// Under another algorithm than DDPG: does weight sharing help on each robot?
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pub questions: &'a [ClaimResult],
    /// Per cell and phase of the run: ours against the original on eval return, rollout
    /// return and parameter-noise sigma (absent without the original runs).
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pub traces: &'a [CellTrace],
    /// Provenance.
    pub provenance: Provenance,
}

/// DDPG's evaluation protocol, the paper's (DDPG reports' text, unchanged since they began).
const DDPG_EVALUATION: &str = "After every epoch (20 cycles of 50 training steps = 1000 \
     environment steps, each cycle followed by its gradient steps) training pauses and the \
     current actor, without exploration noise, runs 5 complete episodes in a separate \
     evaluation environment (seeded once with the run's seed, then only reset). An episode ends \
     at the task's termination or after 1000 steps. The eval return is the total reward of the \
     5 episodes divided by 5. Evaluation steps are not counted as simulation steps and never \
     enter the replay memory.";
/// How a DDPG epoch trains, in a report that has other algorithms too.
const DDPG_EPOCH: &str = "DDPG: 20 cycles of 50 steps, each followed by its gradient steps; \
     noise-free = without parameter noise";
/// How a SAC epoch trains.
const SAC_EPOCH: &str = "SAC: one gradient step after every environment step once \
     learning_starts steps of uniform actions are in the replay memory; noise-free = the tanh \
     of the Gaussian's mean";
/// How a PPO epoch trains.
const PPO_EPOCH: &str = "PPO: an update after every n_steps steps, so an epoch's end can fall \
     inside a rollout; noise-free = the Gaussian's mean, clipped to the action bound, on \
     observations normalised with the training statistics (not updated)";
/// How a TD3 epoch trains.
const TD3_EPOCH: &str = "TD3: one critic update after every environment step once \
     learning_starts steps of uniform actions are in the replay memory, the actor's and the \
     targets' after every policy_delay-th; noise-free = the actor's tanh actions without the \
     Gaussian action noise";

/// The protocol text (shared with the page), for the algorithms of the report's cells.
pub fn protocol(algorithms: &[&str]) -> Protocol {
    let ddpg_only = algorithms.iter().all(|a| *a == "ddpg");
    let evaluation = if ddpg_only {
        DDPG_EVALUATION.to_string()
    } else {
        // Reports of SAC, PPO or TD3 runs say how each algorithm trains between evaluations.
        let how: Vec<&str> = algorithms
            .iter()
            .map(|a| match *a {
                "sac" => SAC_EPOCH,
                "ppo" => PPO_EPOCH,
                "td3" => TD3_EPOCH,
                _ => DDPG_EPOCH,
            })
            .collect();
        format!(
            "After every epoch of 1000 environment steps ({}) training pauses and the current \
             actor, without exploration noise, runs 5 complete episodes in a separate evaluation \
             environment (seeded once with the run's seed, then only reset). An episode ends at \
             the task's termination or after 1000 steps. The eval return is the total reward of \
             the 5 episodes divided by 5. Evaluation steps are not counted as simulation steps \
             and are never trained on.",
            how.join("; ")
        )
    };
    Protocol {
        evaluation,
        final_performance: "Per seed: the mean eval return over its last 100 epochs (over all \
                            of them when a run has fewer; the table's \"last\" column says how \
                            many). Only complete seeds (every epoch of the cell; not diverged) \
                            enter a cell's statistics; \"n of m\" says how many of the cell's seeds that is."
            .into(),
        curves: "Per step: the mean and the 25th and 75th percentiles (linear interpolation) of \
                 the eval return across the seeds that reached that step; each of the three \
                 series then smoothed by a trailing rolling mean over 50 evaluations with at \
                 least one value (pandas rolling(50, min_periods=1)), as the original notebook \
                 did."
            .into(),
        statistics: format!(
            "Across seeds: mean, median, 25th/75th percentile (linear), IQR = p75 - p25, \
             interquartile mean (IQM: scipy.stats.trim_mean(x, 0.25), as rliable) with a 95% \
             percentile-bootstrap interval (10,000 resamples of the seeds with \
             replacement, fixed seed {BOOTSTRAP_SEED}). Two samples: difference of means with \
             Welch's unequal-variance t-test (two-sided) and a two-sided permutation test of \
             the difference of means (exact over all splits when there are at most \
             1,000,000, else 10,000 seeded shuffles); probability of \
             improvement P(X > Y) + P(X = Y)/2 over all pairs of seeds, with a 95% \
             percentile-bootstrap interval resampling each sample independently. Max roll-50: \
             the largest 50-epoch trailing rolling mean of a seed (full windows; all epochs \
             when a run has fewer than 50)."
        ),
        collapse_rule: crate::analysis::audit::COLLAPSE_RULE.into(),
        verdict_rule: crate::analysis::verdict::VERDICT_RULE.into(),
        bootstrap_resamples: BOOTSTRAP_RESAMPLES,
        bootstrap_seed: BOOTSTRAP_SEED,
    }
}

fn counted<T: Ord + Clone>(items: impl IntoIterator<Item = T>) -> Vec<Counted<T>> {
    let mut m: BTreeMap<T, usize> = BTreeMap::new();
    for i in items {
        *m.entry(i).or_default() += 1;
    }
    m.into_iter()
        .map(|(value, sessions)| Counted { value, sessions })
        .collect()
}

/// Code versions, MuJoCo versions and machines of our runs' sessions.
pub fn provenance(a: &Analysis) -> Provenance {
    let sessions: Vec<&crate::store::Session> = a
        .data
        .runs
        .iter()
        .filter_map(|r| r.manifest.as_ref())
        .flat_map(|m| m.sessions.iter())
        .collect();
    let code_key = |c: &CodeVersion| {
        (
            c.crate_version.clone(),
            c.build_commit.clone(),
            c.checkout_commit.clone(),
            c.dirty,
            c.rustc.clone(),
        )
    };
    let codes = counted(sessions.iter().map(|s| code_key(&s.code)));
    Provenance {
        code: codes
            .into_iter()
            .map(|c| Counted {
                value: CodeVersion {
                    crate_version: c.value.0,
                    build_commit: c.value.1,
                    checkout_commit: c.value.2,
                    dirty: c.value.3,
                    rustc: c.value.4,
                },
                sessions: c.sessions,
            })
            .collect(),
        mujoco: counted(sessions.iter().map(|s| s.mujoco_version.clone())),
        machines: counted(sessions.iter().map(|s| Machine {
            hostname: s.host.hostname.clone(),
            cpu_model: s.host.cpu_model.clone(),
            logical_cpus: s.host.logical_cpus,
            detected_features: s.host.detected_features.clone(),
            os: format!("{} {}", s.host.os, s.host.arch),
        })),
        report_code: CodeVersion::current(),
        original: a.data.original.clone(),
    }
}
