//! The reproduction verdict: per cell, do our seeds agree with the original's?
//!
//! The rule is `docs/reproduction.md` §1-2, written before the verdict runs. In short: each
//! seed's statistic is its mean eval return over the cell's [`Window`] (the last half of the
//! run, at most its last 100 epochs); a cell is **consistent** when the 90% bootstrap interval
//! of the difference of means lies within one original between-seed SD (two one-sided tests
//! at 0.05), **differs** when a permutation test rejects at 0.05 after Holm over the report's
//! cells, and otherwise **inconclusive at n = k**, with the seeds that would settle it.

use std::collections::BTreeMap;

use serde::Serialize;

use super::load::{Dataset, EvalSeries, RunInfo, RunStatusKind, Source};
use super::stats::{self, Interval};
use crate::arch::Arch;
use crate::env::Robot;

/// The equivalence margin, in between-seed SDs of the original.
pub const MARGIN_SDS: f64 = 1.0;
/// Confidence of the equivalence interval (TOST at 0.05 on each side).
pub const EQUIVALENCE_CONFIDENCE: f64 = 0.90;
/// Level of the difference test, after Holm.
pub const ALPHA: f64 = 0.05;
/// Fewest seeds per side for "consistent": below this a percentile bootstrap under-covers
/// badly (with 2 seeds a resample has only 3 distinct means).
pub const MIN_SEEDS_FOR_EQUIVALENCE: usize = 5;
/// Largest seed count [`CellVerdict::seeds_to_settle`] reports; beyond it, "more than".
pub const MAX_SEEDS_TO_SETTLE: usize = 1000;
/// Longest verdict window, in epochs (the report's final-performance window).
pub const MAX_WINDOW: u32 = 100;

/// The rule in words, for the page and report.json.
pub const VERDICT_RULE: &str = "per seed, the mean eval return over the window (the last half \
of the run, at most its last 100 epochs); consistent: the 90% percentile-bootstrap interval of \
the difference of means (ours - original) lies within +/- 1 between-seed SD of the original, \
with at least 5 seeds on each side (two one-sided tests at 0.05); differs: otherwise, a \
two-sided permutation test of the difference rejects at 0.05 after Holm over the report's \
cells; inconclusive at n = k: neither (with the seeds per side that would settle it if the \
observed means and SDs held); not testable: fewer than 2 complete seeds on a side. \
docs/reproduction.md gives the reasons.";

/// The epochs a cell's verdict is computed over: `first..=last`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Window {
    /// First epoch of the window (1-based).
    pub first: u32,
    /// Last epoch (the cell's last).
    pub last: u32,
}

impl Window {
    /// The window of a cell of `epochs` epochs: the last `min(100, epochs / 2)` (at least 1).
    pub fn of_cell(epochs: u32) -> Window {
        let w = (epochs / 2).clamp(1, MAX_WINDOW);
        Window {
            first: epochs.saturating_sub(w) + 1,
            last: epochs,
        }
    }

    /// Epochs in the window.
    pub fn len(&self) -> u32 {
        self.last + 1 - self.first
    }

    /// Whether the window is empty (never, for a cell with epochs).
    pub fn is_empty(&self) -> bool {
        self.last < self.first
    }

    /// "epochs 51-100".
    pub fn label(&self) -> String {
        format!("epochs {}-{}", self.first, self.last)
    }
}

/// One seed's statistic: its mean eval return over the window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedStatistic {
    /// Seed index.
    pub seed: u32,
    /// The run's name.
    pub run: String,
    /// Mean eval return over the window.
    pub value: f64,
}

/// Every complete seed's window statistic, keyed by (source, cell), seeds in order.
pub type WindowStatistics = BTreeMap<(Source, String), Vec<SeedStatistic>>;

fn counts(r: &RunInfo) -> bool {
    r.complete()
        && match r.key.source {
            Source::Ours => r.status == RunStatusKind::Done,
            Source::Original => true,
        }
}

/// The window statistic of every complete run of `data`: a run enters when it has every
/// epoch of its cell and a finite eval return at each epoch of the window.
pub fn window_statistics(data: &Dataset, evals: &EvalSeries) -> WindowStatistics {
    let mut out: WindowStatistics = BTreeMap::new();
    for c in &data.cells {
        let w = Window::of_cell(c.epochs);
        for r in data
            .runs
            .iter()
            .filter(|r| r.key.cell == c.cell && counts(r))
        {
            let Some(series) = evals.get(&(r.key.source, r.key.run.clone())) else {
                continue;
            };
            let vals: Vec<f64> = series
                .iter()
                .filter(|(e, _, _)| (w.first..=w.last).contains(e))
                .map(|(_, _, v)| *v)
                .collect();
            if vals.len() as u32 != w.len() || vals.iter().any(|v| !v.is_finite()) {
                continue;
            }
            out.entry((r.key.source, c.cell.clone()))
                .or_default()
                .push(SeedStatistic {
                    seed: r.key.seed,
                    run: r.key.run.clone(),
                    value: stats::mean(&vals),
                });
        }
    }
    for v in out.values_mut() {
        v.sort_by(|a, b| (a.seed, &a.run).cmp(&(b.seed, &b.run)));
    }
    out
}

/// What the verdict says of a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Agreement {
    /// Ours are within the margin of the original (shown, not just not rejected).
    Consistent,
    /// Ours differ from the original (permutation test, Holm-adjusted p < 0.05).
    Differs,
    /// Neither can be said at this many seeds.
    Inconclusive,
    /// Too few seeds on a side, or no original runs of the cell.
    NotTestable,
}

impl Agreement {
    /// `consistent`, `differs`, `inconclusive`, `not testable`.
    pub fn label(self) -> &'static str {
        match self {
            Agreement::Consistent => "consistent",
            Agreement::Differs => "differs",
            Agreement::Inconclusive => "inconclusive",
            Agreement::NotTestable => "not testable",
        }
    }
}

/// The verdict on one cell.
#[derive(Clone, Debug, Serialize)]
pub struct CellVerdict {
    /// The cell (12-character hash prefix).
    pub cell: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// The robot's non-default physics options ([`crate::env::Physics::tag`]); empty for
    /// MuJoCo 3.17 as it is.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub physics: String,
    /// Epochs of the cell.
    pub epochs: u32,
    /// The epochs the statistic averages.
    pub window: Window,
    /// What the verdict says.
    pub agreement: Agreement,
    /// The verdict in words: "consistent", "differs", "inconclusive at n = 10", ...
    pub label: String,
    /// Why, in numbers.
    pub reason: String,
    /// Our complete seeds.
    pub n_ours: usize,
    /// The original's complete seeds.
    pub n_original: usize,
    /// Mean of our per-seed statistics.
    pub mean_ours: f64,
    /// Mean of the original's.
    pub mean_original: f64,
    /// Our between-seed SD.
    pub sd_ours: f64,
    /// The original's between-seed SD.
    pub sd_original: f64,
    /// The equivalence margin: [`MARGIN_SDS`] x `sd_original`.
    pub margin: f64,
    /// mean(ours) - mean(original) with its 90% bootstrap interval.
    pub difference: Interval,
    /// Two-sided permutation p of the difference, unadjusted.
    pub p: f64,
    /// The same after Holm over the report's testable cells.
    pub p_holm: f64,
    /// For an inconclusive cell: seeds per side that would settle it if the observed means
    /// and SDs held (None: more than [`MAX_SEEDS_TO_SETTLE`], or not inconclusive).
    pub seeds_to_settle: Option<usize>,
    /// Which way those seeds would settle it: "consistent" or "differs".
    pub settles_toward: Option<Agreement>,
    /// Our per-seed statistics.
    pub ours: Vec<SeedStatistic>,
    /// The original's per-seed statistics.
    pub original: Vec<SeedStatistic>,
}

/// The numbers of one comparison before Holm: what [`decide`] reads.
#[derive(Clone, Debug)]
struct Tested {
    difference: Interval,
    p: f64,
    margin: f64,
}

fn test(x: &[f64], y: &[f64]) -> Option<Tested> {
    if x.len() < 2 || y.len() < 2 {
        return None;
    }
    Some(Tested {
        difference: stats::difference_of_means_ci(x, y, EQUIVALENCE_CONFIDENCE),
        p: stats::permutation_test(x, y).p,
        margin: MARGIN_SDS * stats::sd(y),
    })
}

/// Seeds per side at which, with the observed means and SDs, a normal-approximation 90%
/// interval would fit in the margin (|d| < margin) or a two-sided 0.05 test would reject.
fn seeds_to_settle(d: f64, sd_x: f64, sd_y: f64, margin: f64) -> (Option<usize>, Agreement) {
    const Z90: f64 = 1.644_853_626_951_472_2;
    const Z975: f64 = 1.959_963_984_540_054;
    let var = sd_x.powi(2) + sd_y.powi(2);
    let (n, toward) = if d.abs() < margin {
        (
            Z90.powi(2) * var / (margin - d.abs()).powi(2),
            Agreement::Consistent,
        )
    } else {
        (Z975.powi(2) * var / d.powi(2), Agreement::Differs)
    };
    let n = n.ceil().max(MIN_SEEDS_FOR_EQUIVALENCE as f64);
    if n.is_finite() && n <= MAX_SEEDS_TO_SETTLE as f64 {
        (Some(n as usize), toward)
    } else {
        (None, toward)
    }
}

/// The verdicts of a family of comparisons `(ours, original)`, Holm over those testable.
/// Pure: the rule of `docs/reproduction.md` on per-seed statistics.
pub fn decide(samples: &[(Vec<f64>, Vec<f64>)]) -> Vec<Decision> {
    let tested: Vec<Option<Tested>> = samples.iter().map(|(x, y)| test(x, y)).collect();
    let p: Vec<f64> = tested
        .iter()
        .map(|t| t.as_ref().map_or(f64::NAN, |t| t.p))
        .collect();
    let adjusted = stats::holm(&p);
    samples
        .iter()
        .zip(tested)
        .zip(adjusted)
        .map(|(((x, y), t), p_holm)| {
            let n = x.len().min(y.len());
            let Some(t) = t else {
                return Decision {
                    agreement: Agreement::NotTestable,
                    label: Agreement::NotTestable.label().into(),
                    reason: format!(
                        "{} of our seeds and {} of the original's are complete; the rule needs 2 on each side",
                        x.len(),
                        y.len()
                    ),
                    difference: Interval {
                        point: stats::mean(x) - stats::mean(y),
                        lo: f64::NAN,
                        hi: f64::NAN,
                    },
                    p: f64::NAN,
                    p_holm: f64::NAN,
                    margin: MARGIN_SDS * stats::sd(y),
                    seeds_to_settle: None,
                    settles_toward: None,
                };
            };
            let d = t.difference;
            let inside = d.lo > -t.margin && d.hi < t.margin;
            let (agreement, label, reason, settle, toward) = if inside
                && n >= MIN_SEEDS_FOR_EQUIVALENCE
            {
                (
                    Agreement::Consistent,
                    "consistent".to_string(),
                    format!(
                        "90% interval of the difference [{:.0}, {:.0}] lies within +/- {:.0} (1 SD of the original)",
                        d.lo, d.hi, t.margin
                    ),
                    None,
                    None,
                )
            } else if p_holm < ALPHA {
                (
                    Agreement::Differs,
                    "differs".to_string(),
                    format!(
                        "difference {:+.0}, permutation p = {:.2e} ({:.2e} after Holm) < 0.05",
                        d.point, t.p, p_holm
                    ),
                    None,
                    None,
                )
            } else {
                let (settle, toward) =
                    seeds_to_settle(d.point, stats::sd(x), stats::sd(y), t.margin);
                let why = if inside {
                    format!(
                        "the interval lies within the margin, but {n} seeds are fewer than the {MIN_SEEDS_FOR_EQUIVALENCE} equivalence needs"
                    )
                } else {
                    format!(
                        "90% interval [{:.0}, {:.0}] is not within +/- {:.0}, and p = {:.3} after Holm",
                        d.lo, d.hi, t.margin, p_holm
                    )
                };
                let settle_text = match settle {
                    Some(k) => format!("; about {k} seeds per side would settle it ({})", toward.label()),
                    None => format!("; more than {MAX_SEEDS_TO_SETTLE} seeds per side would be needed"),
                };
                (
                    Agreement::Inconclusive,
                    format!("inconclusive at n = {}", x.len()),
                    why + &settle_text,
                    settle,
                    Some(toward),
                )
            };
            Decision {
                agreement,
                label,
                reason,
                difference: d,
                p: t.p,
                p_holm,
                margin: t.margin,
                seeds_to_settle: settle,
                settles_toward: toward,
            }
        })
        .collect()
}

/// What [`decide`] says of one comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// The verdict.
    pub agreement: Agreement,
    /// In words, with n for an inconclusive one.
    pub label: String,
    /// Why.
    pub reason: String,
    /// mean(x) - mean(y) with its 90% interval.
    pub difference: Interval,
    /// Unadjusted permutation p.
    pub p: f64,
    /// Holm-adjusted p.
    pub p_holm: f64,
    /// The equivalence margin.
    pub margin: f64,
    /// Seeds per side that would settle an inconclusive verdict.
    pub seeds_to_settle: Option<usize>,
    /// Which way.
    pub settles_toward: Option<Agreement>,
}

/// The verdict on every cell of `data` that has original runs to compare with (none unless
/// the original runs were loaded).
pub fn verdicts(data: &Dataset, stats_by_cell: &WindowStatistics) -> Vec<CellVerdict> {
    if !data.compare_original {
        return Vec::new();
    }
    let empty = Vec::new();
    let get = |s: Source, cell: &str| stats_by_cell.get(&(s, cell.to_string())).unwrap_or(&empty);
    let cells: Vec<_> = data
        .cells
        .iter()
        .filter(|c| data.runs_of(Source::Original, &c.cell).next().is_some())
        .collect();
    let samples: Vec<(Vec<f64>, Vec<f64>)> = cells
        .iter()
        .map(|c| {
            let v = |s| get(s, &c.cell).iter().map(|x| x.value).collect::<Vec<_>>();
            (v(Source::Ours), v(Source::Original))
        })
        .collect();
    let decisions = decide(&samples);
    cells
        .iter()
        .zip(samples)
        .zip(decisions)
        .map(|((c, (x, y)), d)| CellVerdict {
            cell: c.cell.clone(),
            env: c.env,
            arch: c.arch,
            physics: c.spec.physics.tag(),
            epochs: c.epochs,
            window: Window::of_cell(c.epochs),
            agreement: d.agreement,
            label: d.label,
            reason: d.reason,
            n_ours: x.len(),
            n_original: y.len(),
            mean_ours: stats::mean(&x),
            mean_original: stats::mean(&y),
            sd_ours: stats::sd(&x),
            sd_original: stats::sd(&y),
            margin: d.margin,
            difference: d.difference,
            p: d.p,
            p_holm: d.p_holm,
            seeds_to_settle: d.seeds_to_settle,
            settles_toward: d.settles_toward,
            ours: get(Source::Ours, &c.cell).clone(),
            original: get(Source::Original, &c.cell).clone(),
        })
        .collect()
}

/// The verdict on every cell of `store` that has original runs, each seed the store holds
/// counted (for `wsrl diff` of two stores, which has no experiment files). The Holm family is
/// every such cell of the store. Empty when the original runs cannot be found.
pub fn of_store(
    store: &crate::store::Store,
) -> Result<Vec<(crate::spec::CellHash, CellVerdict)>, super::load::LoadError> {
    let mut cells: BTreeMap<crate::spec::CellHash, crate::spec::Cell> = BTreeMap::new();
    for s in store.list()? {
        let Some(m) = s.manifest else { continue };
        let cell = cells
            .entry(m.cell_hash)
            .or_insert_with(|| crate::spec::Cell {
                spec: m.cell.clone(),
                hash: m.cell_hash,
                seeds: Vec::new(),
                epochs: m.epochs_goal,
            });
        // Runs asked for different budgets: judged over the epochs they all have.
        cell.epochs = cell.epochs.min(m.epochs_goal);
        cell.seeds.push(m.seed_index);
    }
    if cells.is_empty() {
        return Ok(Vec::new());
    }
    let exp = crate::spec::Experiment {
        file: store.root().to_path_buf(),
        name: "store".into(),
        description: String::new(),
        profile: "as stored".into(),
        profile_description: String::new(),
        profiles: Vec::new(),
        cells: cells
            .into_values()
            .map(|mut c| {
                c.seeds.sort_unstable();
                c.seeds.dedup();
                c
            })
            .collect(),
    };
    let data = super::load::load(std::slice::from_ref(&exp), store, true)?;
    if data.original.is_none() {
        return Ok(Vec::new());
    }
    let evals = data.eval_series()?;
    let by_cell = window_statistics(&data, &evals);
    Ok(verdicts(&data, &by_cell)
        .into_iter()
        .filter_map(|v| {
            let hash = data.cell(&v.cell)?.hash;
            Some((hash, v))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ten values with mean 0 and a spread like a cell's seeds.
    fn seeds() -> Vec<f64> {
        vec![
            -310.0, 820.0, 150.0, -95.0, 400.0, -640.0, 35.0, 260.0, -480.0, -140.0,
        ]
    }

    #[test]
    fn windows_are_the_last_half_capped_at_100_epochs() {
        assert_eq!(
            Window::of_cell(100),
            Window {
                first: 51,
                last: 100
            }
        );
        assert_eq!(
            Window::of_cell(1000),
            Window {
                first: 901,
                last: 1000
            }
        );
        assert_eq!(Window::of_cell(3000).label(), "epochs 2901-3000");
        assert_eq!(Window::of_cell(2), Window { first: 2, last: 2 });
        assert_eq!(Window::of_cell(1).len(), 1);
    }

    #[test]
    fn identical_samples_are_consistent() {
        let d = &decide(&[(seeds(), seeds())])[0];
        assert_eq!(d.agreement, Agreement::Consistent, "{}", d.reason);
        assert_eq!(d.difference.point, 0.0);
        assert!(d.difference.lo > -d.margin && d.difference.hi < d.margin);
    }

    #[test]
    fn a_shift_of_three_sds_differs() {
        let y = seeds();
        let shift = 3.0 * stats::sd(&y);
        let x: Vec<f64> = y.iter().map(|v| v + shift).collect();
        let d = &decide(&[(x, y)])[0];
        assert_eq!(d.agreement, Agreement::Differs, "{}", d.reason);
        assert!(d.p_holm < 0.001);
    }

    #[test]
    fn two_seeds_are_inconclusive_even_when_identical() {
        let x = vec![100.0, 300.0];
        let d = &decide(&[(x.clone(), x)])[0];
        assert_eq!(d.agreement, Agreement::Inconclusive, "{}", d.reason);
        assert_eq!(d.label, "inconclusive at n = 2");
        assert_eq!(d.settles_toward, Some(Agreement::Consistent));
        // One seed on a side: nothing can be said.
        let d = &decide(&[(vec![1.0], seeds())])[0];
        assert_eq!(d.agreement, Agreement::NotTestable);
    }

    #[test]
    fn a_small_shift_at_ten_seeds_is_inconclusive_and_says_how_many_would_settle_it() {
        let y = seeds();
        let x: Vec<f64> = y.iter().map(|v| v + 0.6 * stats::sd(&y)).collect();
        let d = &decide(&[(x, y)])[0];
        assert_eq!(d.agreement, Agreement::Inconclusive, "{}", d.reason);
        let n = d.seeds_to_settle.unwrap();
        // Toward consistent: 1.645^2 * 2 sd^2 / (0.4 sd)^2 = 33.8 -> 34 seeds per side.
        assert_eq!((n, d.settles_toward), (34, Some(Agreement::Consistent)));
    }

    #[test]
    fn holm_runs_over_the_cells_of_the_family() {
        // A 1.2-SD shift alone differs (exact p = 0.016); among 20 cells, Holm multiplies its
        // p by 20, and it no longer does.
        let y = seeds();
        let x: Vec<f64> = y.iter().map(|v| v + 1.2 * stats::sd(&y)).collect();
        let alone = &decide(&[(x.clone(), y.clone())])[0];
        assert_eq!(alone.agreement, Agreement::Differs, "{}", alone.reason);
        let mut family = vec![(x, y)];
        family.extend((0..19).map(|_| (seeds(), seeds())));
        let among = &decide(&family)[0];
        assert!((among.p_holm - (20.0 * alone.p).min(1.0)).abs() < 1e-12);
        assert_ne!(among.agreement, Agreement::Differs);
    }
}
