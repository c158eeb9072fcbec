//! The paper's claims, each tested on the original runs and on ours at the same window
//! (`docs/reproduction.md` §3): effect, interval, p, and whether it holds.
//!
//! A claim is data ([`CLAIMS`]): which cells it compares and which [`Test`] decides it. A claim
//! about the paper's budget evaluated on a shorter window is "not testable at this budget" when
//! the original runs themselves do not show it at that window: the effect had not developed
//! by then in the study either, so no run of that length can confirm or refute it. One whose
//! seeds are too few for any difference to reach p < 0.05 is "not testable with these seeds".
//!
//! The paper's claims are about DDPG. Under another algorithm the report asks the paper's
//! open question instead ([`QUESTIONS`], [`questions`]): on each robot, does weight sharing
//! help?

use serde::Serialize;

use super::load::{Dataset, EvalSeries, ReportCell, Source, is_ddpg};
use super::stats::{self, Interval};
use super::verdict::{ALPHA, WindowStatistics};
use crate::arch::Arch;
use crate::env::Robot;

mod catalogue;

pub use catalogue::{
    CLAIM_CONFIDENCE, CLAIMS, CURVE_SMOOTHING, ClaimDef, FAILING_BELOW, FAILING_PER_STEP_BELOW,
    QUESTIONS, Test,
};

/// Where a claim stands on one data set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClaimStatus {
    /// The data supports it.
    Holds,
    /// The data does not.
    DoesNotHold,
    /// It cannot be decided at this budget: the paper states it at a longer one, and the
    /// original runs do not show it at this one either.
    NotTestable,
    /// It cannot be decided with these seeds: too few (or a cell missing) for any difference
    /// to reach p < 0.05 (see the detail).
    TooFewSeeds,
}

impl ClaimStatus {
    /// `holds`, `does not hold`, `not testable at this budget`, `not testable with these seeds`.
    pub fn label(self) -> &'static str {
        match self {
            ClaimStatus::Holds => "holds",
            ClaimStatus::DoesNotHold => "does not hold",
            ClaimStatus::NotTestable => "not testable at this budget",
            ClaimStatus::TooFewSeeds => "not testable with these seeds",
        }
    }

    /// Whether the data decided it (holds or does not).
    pub fn is_decided(self) -> bool {
        matches!(self, ClaimStatus::Holds | ClaimStatus::DoesNotHold)
    }
}

/// One comparison inside a claim (`commander2-controller1 - baseline`).
#[derive(Clone, Debug, Serialize)]
pub struct ClaimPart {
    /// What is compared, in words.
    pub label: String,
    /// Seeds of the first sample.
    pub n_x: usize,
    /// Seeds of the second.
    pub n_y: usize,
    /// The effect with its 95% interval.
    pub effect: Interval,
    /// Two-sided permutation p (NaN for a descriptive part).
    pub p: f64,
    /// After Holm over the claim's parts.
    pub p_holm: f64,
}

/// A claim on one data set.
#[derive(Clone, Debug, Serialize)]
pub struct ClaimSide {
    /// Ours or original.
    pub source: Source,
    /// Where it stands.
    pub status: ClaimStatus,
    /// Why, in words.
    pub detail: String,
    /// The comparisons (the weakest first is the headline).
    pub parts: Vec<ClaimPart>,
    /// For a claim that no difference exists ("none beat", "none differ"), and for a claim
    /// that one does which these seeds find does not hold: the smallest difference of means
    /// its least sensitive comparison finds with [`stats::DETECTION_POWER`] at the claim's
    /// Holm level, so that a "holds" from a few seeds says how little it rules out, and a
    /// "does not hold" whether the claimed effect was within reach.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detectable: Option<f64>,
    /// For the split claim when no seed failed: the smallest share of failing seeds at which
    /// these seeds include a failing one with [`stats::DETECTION_POWER`], so that "no split"
    /// from a few seeds says how common a failure it rules out.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detectable_failing_share: Option<f64>,
}

impl ClaimSide {
    /// The part the status turns on (the weakest comparison), if any.
    pub fn headline(&self) -> Option<&ClaimPart> {
        self.parts.first()
    }
}

/// A claim evaluated side by side.
#[derive(Clone, Debug, Serialize)]
pub struct ClaimResult {
    /// The claim.
    pub claim: ClaimDef,
    /// The algorithm of the runs it was tested on (left out of report.json for DDPG's, whose
    /// reports predate the choice).
    #[serde(skip_serializing_if = "is_ddpg")]
    pub algorithm: &'static str,
    /// Epochs of the window it was evaluated on (the cells' verdict window).
    pub window: super::verdict::Window,
    /// On the original runs (absent without `--compare original`).
    pub original: Option<ClaimSide>,
    /// On ours.
    pub ours: ClaimSide,
    /// Whether the two sides say the same (None when either is not testable).
    pub agree: Option<bool>,
}

fn cell_of<'a>(
    data: &'a Dataset,
    env: Robot,
    arch: Arch,
    algorithm: &str,
) -> Option<&'a ReportCell> {
    data.cells
        .iter()
        .find(|c| c.env == env && c.arch == arch && c.algorithm == algorithm)
}

/// The cell with `arch` and every other setting of `like` (the same rule as the baseline
/// comparison of the tables).
fn sibling<'a>(data: &'a Dataset, like: &ReportCell, arch: Arch) -> Option<&'a ReportCell> {
    let mut want = like.spec.clone();
    want.arch = arch;
    data.cells.iter().find(|c| c.spec == want)
}

fn values(stats_by_cell: &WindowStatistics, source: Source, cell: &ReportCell) -> Vec<f64> {
    stats_by_cell
        .get(&(source, cell.cell.clone()))
        .map(|v| v.iter().map(|s| s.value).collect())
        .unwrap_or_default()
}

/// The seeds of `cell` that the split claim's rule counts as succeeding (window mean at or
/// above [`FAILING_BELOW`]) but that pay a failing seed's rate per step over episodes that
/// end early, each as "seed S (R over L-step episodes, P a step)". Empty where the runs
/// have no episode lengths (the original's).
fn failing_by_rate(
    data: &Dataset,
    stats_by_cell: &WindowStatistics,
    source: Source,
    cell: &ReportCell,
) -> Vec<String> {
    let window = super::verdict::Window::of_cell(cell.epochs);
    stats_by_cell
        .get(&(source, cell.cell.clone()))
        .into_iter()
        .flatten()
        .filter(|s| s.value >= FAILING_BELOW)
        .filter_map(|s| {
            let length = data.mean_eval_length(source, &s.run, window.first, window.last)?;
            let per_step = s.value / length;
            (per_step < FAILING_PER_STEP_BELOW).then(|| {
                format!(
                    "seed {} ({:.0} over {length:.0}-step episodes, {per_step:.2} a step)",
                    s.seed, s.value
                )
            })
        })
        .collect()
}

fn compare(label: String, x: &[f64], y: &[f64]) -> ClaimPart {
    ClaimPart {
        label,
        n_x: x.len(),
        n_y: y.len(),
        effect: stats::difference_of_means_ci(x, y, CLAIM_CONFIDENCE),
        p: stats::permutation_test(x, y).p,
        p_holm: f64::NAN,
    }
}

fn too_few_seeds(source: Source, detail: String) -> ClaimSide {
    ClaimSide {
        source,
        status: ClaimStatus::TooFewSeeds,
        detail,
        parts: Vec::new(),
        detectable: None,
        detectable_failing_share: None,
    }
}

/// The across-seed mean eval-return curve of a cell's complete seeds, smoothed with a
/// trailing 50-epoch mean (min_periods 1), as the paper's figures draw it.
fn smoothed_mean_curve(series: &[&[(u32, f64, f64)]], epochs: u32) -> Vec<f64> {
    let mean: Vec<f64> = (1..=epochs)
        .map(|e| {
            let at: Vec<f64> = series
                .iter()
                .filter_map(|s| s.iter().find(|(x, _, _)| *x == e).map(|(_, _, v)| *v))
                .collect();
            stats::mean(&at)
        })
        .collect();
    crate::analysis::band::rolling_mean(&mean, CURVE_SMOOTHING)
}

fn evaluate_side(
    def: &ClaimDef,
    data: &Dataset,
    stats_by_cell: &WindowStatistics,
    evals: &EvalSeries,
    source: Source,
    algorithm: &str,
) -> ClaimSide {
    let Some(reference) = cell_of(data, def.env, def.reference, algorithm) else {
        return too_few_seeds(
            source,
            format!(
                "the report has no {} {} cell",
                def.env.id(),
                def.reference.id()
            ),
        );
    };
    let y = values(stats_by_cell, source, reference);
    if def.test == Test::NeverAboveZero {
        let runs: Vec<&[(u32, f64, f64)]> = stats_by_cell
            .get(&(source, reference.cell.clone()))
            .into_iter()
            .flatten()
            .filter_map(|s| evals.get(&(source, s.run.clone())).map(|v| v.as_slice()))
            .collect();
        if runs.len() < 2 {
            return too_few_seeds(source, format!("{} complete seeds; needs 2", runs.len()));
        }
        let max_of = |rs: &[&[(u32, f64, f64)]]| {
            smoothed_mean_curve(rs, reference.epochs)
                .into_iter()
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let curve = smoothed_mean_curve(&runs, reference.epochs);
        let point = curve.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // 95% interval over seeds: resample the runs, recompute the curve's maximum.
        let mut rng =
            <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(stats::BOOTSTRAP_SEED);
        let mut boot: Vec<f64> = (0..1000)
            .map(|_| {
                let pick: Vec<&[(u32, f64, f64)]> = (0..runs.len())
                    .map(|_| runs[rand::Rng::random_range(&mut rng, 0..runs.len())])
                    .collect();
                max_of(&pick)
            })
            .collect();
        boot.sort_by(f64::total_cmp);
        let (lo, hi) = (
            stats::percentile(&boot, 2.5),
            stats::percentile(&boot, 97.5),
        );
        let first_above = curve.iter().position(|v| *v > 0.0);
        let status = if point <= 0.0 {
            ClaimStatus::Holds
        } else {
            ClaimStatus::DoesNotHold
        };
        return ClaimSide {
            source,
            status,
            detail: match first_above {
                Some(i) => format!(
                    "the smoothed mean curve of {} seeds first goes above 0 at epoch {} (max {point:.0})",
                    runs.len(),
                    i + 1
                ),
                None => format!(
                    "the smoothed mean curve of {} seeds stays at or below 0 up to epoch {} (max {point:.0})",
                    runs.len(),
                    reference.epochs
                ),
            },
            parts: vec![ClaimPart {
                label: format!(
                    "max of the smoothed mean curve, epochs 1-{}",
                    reference.epochs
                ),
                n_x: runs.len(),
                n_y: 0,
                effect: Interval { point, lo, hi },
                p: f64::NAN,
                p_holm: f64::NAN,
            }],
            detectable: None,
            detectable_failing_share: None,
        };
    }
    let mut parts = Vec::new();
    let mut samples = Vec::new();
    for &arch in def.archs {
        let Some(c) = sibling(data, reference, arch) else {
            return too_few_seeds(
                source,
                format!("the report has no {} {} cell", def.env.id(), arch.id()),
            );
        };
        let x = values(stats_by_cell, source, c);
        if x.len() < 2 || y.len() < 2 {
            return too_few_seeds(
                source,
                format!(
                    "{} has {} complete seeds and {} has {}; needs 2 each",
                    arch.id(),
                    x.len(),
                    def.reference.id(),
                    y.len()
                ),
            );
        }
        if def.test == Test::SplitThenBeat {
            let failing = x.iter().filter(|v| **v < FAILING_BELOW).count();
            let good: Vec<f64> = x.iter().copied().filter(|v| *v >= FAILING_BELOW).collect();
            let mut part = compare(
                format!("succeeding {} - {}", arch.id(), def.reference.id()),
                &good,
                &y,
            );
            part.p_holm = part.p;
            let mut detail = format!(
                "{failing} failing seeds (below {FAILING_BELOW:.0}) and {} succeeding of {}",
                good.len(),
                x.len()
            );
            // No failing seed is only as strong as the rarest failure these seeds would show.
            let unseen =
                (failing == 0).then(|| stats::detectable_share(x.len(), stats::DETECTION_POWER));
            let short = failing_by_rate(data, stats_by_cell, source, c);
            if !short.is_empty() {
                detail = format!(
                    "{detail}; by return per step (below {FAILING_PER_STEP_BELOW:.1} a step, from \
                     the evaluation lengths; not the rule) also failing: {}",
                    short.join(", ")
                );
            }
            if let Some(q) = unseen {
                detail = format!(
                    "{detail}; {} seeds include a failing one with {:.0}% power only if {:.0}% \
                     or more of seeds fail: a rarer failure could be there unseen",
                    x.len(),
                    100.0 * stats::DETECTION_POWER,
                    100.0 * q
                );
            }
            let status = if failing == 0 || good.len() < 2 {
                ClaimStatus::DoesNotHold
            } else if part.effect.point > 0.0 && part.p < ALPHA {
                ClaimStatus::Holds
            } else {
                ClaimStatus::DoesNotHold
            };
            return ClaimSide {
                source,
                status,
                detail,
                parts: vec![part],
                detectable: None,
                detectable_failing_share: unseen,
            };
        }
        parts.push(compare(
            format!("{} - {}", arch.id(), def.reference.id()),
            &x,
            &y,
        ));
        samples.push(x);
    }
    let adjusted = stats::holm(&parts.iter().map(|p| p.p).collect::<Vec<_>>());
    for (p, a) in parts.iter_mut().zip(adjusted) {
        p.p_holm = a;
    }
    let beats = |p: &ClaimPart| p.effect.point > 0.0 && p.p_holm < ALPHA;
    let behind = |p: &ClaimPart| p.effect.point < 0.0 && p.p_holm < ALPHA;
    // Too few seeds for any comparison to reach p < 0.05: "none beat" would be vacuous and
    // "some beat" impossible, so say that instead.
    let floor = parts
        .iter()
        .map(|p| stats::smallest_permutation_p(p.n_x, p.n_y))
        .fold(f64::INFINITY, f64::min);
    let holm_floor = (floor * parts.len() as f64).min(1.0);
    if holm_floor >= ALPHA {
        parts.sort_by(|a, b| a.p.total_cmp(&b.p));
        let seeds = parts.first().map_or((0, 0), |p| (p.n_x, p.n_y));
        return ClaimSide {
            source,
            status: ClaimStatus::TooFewSeeds,
            detail: format!(
                "with {} and {} seeds the smallest permutation p is {floor:.3} ({holm_floor:.3} \
                 after Holm over {}): no difference can reach p < 0.05, so these seeds cannot \
                 decide it (the effects are shown)",
                seeds.0,
                seeds.1,
                parts.len()
            ),
            parts,
            detectable: None,
            detectable_failing_share: None,
        };
    }
    let (status, detail) = match def.test {
        Test::AllBeat => {
            let n = parts.iter().filter(|p| beats(p)).count();
            (
                if n == parts.len() {
                    ClaimStatus::Holds
                } else {
                    ClaimStatus::DoesNotHold
                },
                format!(
                    "{n} of {} beat {} (Holm p < 0.05)",
                    parts.len(),
                    def.reference.id()
                ),
            )
        }
        Test::NoneBeat => {
            let n = parts.iter().filter(|p| beats(p)).count();
            (
                if n == 0 {
                    ClaimStatus::Holds
                } else {
                    ClaimStatus::DoesNotHold
                },
                format!(
                    "{n} of {} beat {} (Holm p < 0.05); an absence of evidence, not evidence of absence",
                    parts.len(),
                    def.reference.id()
                ),
            )
        }
        Test::AnyBeat => {
            let n = parts.iter().filter(|p| beats(p)).count();
            let worse = parts.iter().filter(|p| behind(p)).count();
            (
                if n > 0 {
                    ClaimStatus::Holds
                } else {
                    ClaimStatus::DoesNotHold
                },
                format!(
                    "{n} of {} beat {} and {worse} fall behind it (Holm p < 0.05)",
                    parts.len(),
                    def.reference.id()
                ),
            )
        }
        Test::NoneDiffer => {
            let n = parts.iter().filter(|p| p.p_holm < ALPHA).count();
            (
                if n == 0 {
                    ClaimStatus::Holds
                } else {
                    ClaimStatus::DoesNotHold
                },
                format!(
                    "{n} of {} differ from {} (Holm p < 0.05); an absence of evidence, not evidence of absence",
                    parts.len(),
                    def.reference.id()
                ),
            )
        }
        Test::SplitThenBeat | Test::NeverAboveZero => unreachable!("decided above"),
    };
    // An absence claim is only as strong as the smallest difference its seeds could have
    // found, and so is a positive claim's "does not hold" (a real effect smaller than that is
    // missed as often as not: a disagreement only if the claimed effect is larger). Holm's
    // first step tests each comparison at ALPHA / k.
    let level = ALPHA / parts.len() as f64;
    let absence = matches!(def.test, Test::NoneBeat | Test::NoneDiffer);
    let detectable = (absence || status == ClaimStatus::DoesNotHold)
        .then(|| {
            samples
                .iter()
                .map(|x| stats::detectable_difference(x, &y, level, stats::DETECTION_POWER))
                .fold(f64::NAN, f64::max)
        })
        .filter(|d| d.is_finite());
    let detail = match detectable {
        Some(d) => format!(
            "{detail}; these seeds find a difference of {d:.0} or more with {:.0}% power \
             (Welch approximation at alpha {ALPHA}/{}): a smaller one could be there unseen",
            100.0 * stats::DETECTION_POWER,
            parts.len()
        ),
        None => detail,
    };
    // The weakest comparison first: the one the status turns on.
    parts.sort_by(|a, b| b.p_holm.total_cmp(&a.p_holm));
    if def.test == Test::AnyBeat {
        // The strongest first: the one a "yes" turns on.
        parts.sort_by(|a, b| beats(b).cmp(&beats(a)).then(a.p_holm.total_cmp(&b.p_holm)));
    }
    if def.test == Test::AllBeat {
        parts.sort_by(|a, b| beats(a).cmp(&beats(b)).then(b.p_holm.total_cmp(&a.p_holm)));
    }
    ClaimSide {
        source,
        status,
        detail,
        parts,
        detectable,
        detectable_failing_share: None,
    }
}

/// The open question on every robot the report has runs of another algorithm than DDPG for,
/// per algorithm, on ours (the original runs are DDPG's: nothing to set beside them).
pub fn questions(
    data: &Dataset,
    stats_by_cell: &WindowStatistics,
    evals: &EvalSeries,
) -> Vec<ClaimResult> {
    let mut out = Vec::new();
    for algorithm in data.algorithms().into_iter().filter(|a| *a != "ddpg") {
        for def in QUESTIONS {
            let Some(reference) = cell_of(data, def.env, def.reference, algorithm) else {
                continue;
            };
            out.push(ClaimResult {
                claim: *def,
                algorithm,
                window: super::verdict::Window::of_cell(reference.epochs),
                original: None,
                ours: evaluate_side(def, data, stats_by_cell, evals, Source::Ours, algorithm),
                agree: None,
            });
        }
    }
    out
}

/// Every claim whose robot the report has DDPG runs of, on ours and (when loaded) on the
/// original runs.
pub fn claims(
    data: &Dataset,
    stats_by_cell: &WindowStatistics,
    evals: &EvalSeries,
) -> Vec<ClaimResult> {
    let mut out = Vec::new();
    for def in CLAIMS {
        let Some(reference) = cell_of(data, def.env, def.reference, "ddpg") else {
            continue;
        };
        let window = super::verdict::Window::of_cell(reference.epochs);
        let mut ours = evaluate_side(def, data, stats_by_cell, evals, Source::Ours, "ddpg");
        let mut original = data
            .compare_original
            .then(|| evaluate_side(def, data, stats_by_cell, evals, Source::Original, "ddpg"));
        // Shorter than the paper's budget, and the original does not show it there either:
        // the effect had not developed by this budget in the study itself.
        if reference.epochs < def.horizon_epochs
            && let Some(o) = &mut original
            && o.status == ClaimStatus::DoesNotHold
        {
            let why = format!(
                "the paper states it at {} epochs; at {} the original runs do not show it either, so this budget cannot test it",
                def.horizon_epochs, reference.epochs
            );
            o.detail = format!("{}; {why}", o.detail);
            o.status = ClaimStatus::NotTestable;
            if ours.status.is_decided() {
                ours.detail = format!(
                    "{} ({}, for what that says before the paper's budget); {why}",
                    ours.detail,
                    ours.status.label()
                );
                ours.status = ClaimStatus::NotTestable;
            }
        }
        let agree = match (&original, &ours) {
            (Some(o), u) if o.status.is_decided() && u.status.is_decided() => {
                Some(o.status == u.status)
            }
            _ => None,
        };
        out.push(ClaimResult {
            claim: *def,
            algorithm: "ddpg",
            window,
            original,
            ours,
            agree,
        });
    }
    out
}
