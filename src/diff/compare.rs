//! Two sides -> a [`Diff`]: per seed identical / changed / only on one side; per cell the
//! change in final performance with two tests and a verdict; a headline naming the code
//! versions and platforms compared and what can explain a bit change.

use std::collections::{BTreeMap, BTreeSet};

use serde::Serialize;

use super::attribution::{Attribution, attribute};
use super::input::{InputKind, Provenance, Side, SideCell, SideRun, SideVerdict, differing_fields};
use crate::analysis::stats::{self, TwoSample};
use crate::arch::Arch;
use crate::env::Robot;

/// Epochs averaged for a seed's final performance (the last 100, or all when fewer), as the
/// report's final performance.
pub const FINAL_WINDOW: usize = 100;

/// Significance level of the verdicts.
pub const ALPHA: f64 = 0.05;

/// The verdict rule, for every output.
pub const VERDICT_RULE: &str = "same bits: every seed of the cell has identical records (wall times aside) \
and final parameters on both sides; significantly better/worse: Welch's t-test and the \
permutation test of the per-seed final returns (mean eval return of the last 100 epochs, B \
against A) both give p < 0.05, the sign of mean(B) - mean(A) says which (an undefined p, e.g. \
with one seed a side, is never significant); within noise: otherwise";

/// How one seed compares.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum SeedStatus {
    /// Every value of every epoch equal (wall times aside), final parameters equal when both
    /// sides have them.
    Identical,
    /// Something differs.
    Changed {
        /// First epoch whose records differ (`None`: the records agree, only the final
        /// parameters differ).
        first_epoch: Option<u32>,
        /// Fields of the record that differ at `first_epoch` (when both sides hold full
        /// records).
        fields: Vec<String>,
        /// Largest |B - A| of eval return over the epochs both have (NaN when none).
        max_abs_diff: f64,
        /// The epoch of that largest difference.
        max_diff_epoch: Option<u32>,
        /// Anything else worth saying (different lengths, different final parameters).
        notes: Vec<String>,
    },
    /// Only A has this seed.
    OnlyInA,
    /// Only B has this seed.
    OnlyInB,
}

impl SeedStatus {
    /// True unless identical.
    pub fn differs(&self) -> bool {
        !matches!(self, SeedStatus::Identical)
    }
}

/// One seed of a cell.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedDiff {
    /// Seed index.
    pub seed_index: u32,
    /// How it compares.
    pub status: SeedStatus,
    /// Epochs on A (0 when absent).
    pub epochs_a: usize,
    /// Epochs on B.
    pub epochs_b: usize,
}

/// A cell's per-seed final returns on one side.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FinalStats {
    /// Seeds with at least one finite eval return.
    pub n: usize,
    /// Their indices.
    pub seeds: Vec<u32>,
    /// Per-seed mean eval return over the last [`FINAL_WINDOW`] epochs (or all when fewer).
    pub values: Vec<f64>,
    /// Mean of `values`.
    pub mean: f64,
    /// Interquartile mean of `values`.
    pub iqm: f64,
    /// Smallest per-seed window used.
    pub window: usize,
}

/// The verdict on a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every seed identical, none on one side only.
    SameBits,
    /// Bits differ, final performance does not differ significantly.
    WithinNoise,
    /// B ends significantly higher.
    SignificantlyBetter,
    /// B ends significantly lower.
    SignificantlyWorse,
    /// Only A has the cell.
    OnlyInA,
    /// Only B has the cell.
    OnlyInB,
}

impl Verdict {
    /// In words.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::SameBits => "same bits",
            Verdict::WithinNoise => "within noise",
            Verdict::SignificantlyBetter => "significantly better",
            Verdict::SignificantlyWorse => "significantly worse",
            Verdict::OnlyInA => "only in A",
            Verdict::OnlyInB => "only in B",
        }
    }

    /// A significant change either way.
    pub fn significant(self) -> bool {
        matches!(
            self,
            Verdict::SignificantlyBetter | Verdict::SignificantlyWorse
        )
    }
}

/// One cell.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CellDiff {
    /// Full hash.
    pub hash: String,
    /// 12-character prefix.
    pub short: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// Epochs of the cell.
    pub epochs: u32,
    /// Env steps per epoch.
    pub steps_per_epoch: u64,
    /// Every seed on either side.
    pub seeds: Vec<SeedDiff>,
    /// Seeds identical.
    pub identical: usize,
    /// Seeds changed.
    pub changed: usize,
    /// Seeds only in A.
    pub only_in_a: usize,
    /// Seeds only in B.
    pub only_in_b: usize,
    /// Final performance on A.
    pub final_a: Option<FinalStats>,
    /// Final performance on B.
    pub final_b: Option<FinalStats>,
    /// mean(B) - mean(A) of the per-seed final returns.
    pub delta_mean: f64,
    /// IQM(B) - IQM(A).
    pub delta_iqm: f64,
    /// Welch's t-test, B against A.
    pub welch: Option<TwoSample>,
    /// Permutation test, B against A.
    pub permutation: Option<TwoSample>,
    /// The verdict ([`VERDICT_RULE`]).
    pub verdict: Verdict,
    /// The reproduction verdict (ours against the original runs) on each side, when the side
    /// has one, and whether it moved.
    pub reproduction: ReproductionChange,
}

/// A cell's reproduction verdict on the two sides.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ReproductionChange {
    /// On A.
    pub a: Option<SideVerdict>,
    /// On B.
    pub b: Option<SideVerdict>,
    /// Both sides have one and its label differs ("inconclusive at n = 10" -> "differs").
    pub changed: bool,
}

impl ReproductionChange {
    fn of(a: Option<&SideVerdict>, b: Option<&SideVerdict>) -> ReproductionChange {
        ReproductionChange {
            changed: matches!((a, b), (Some(x), Some(y)) if x.label != y.label),
            a: a.cloned(),
            b: b.cloned(),
        }
    }

    /// "consistent -> differs", "consistent", or "-".
    pub fn label(&self) -> String {
        match (&self.a, &self.b) {
            (Some(x), Some(y)) if x.label != y.label => format!("{} -> {}", x.label, y.label),
            (Some(x), _) | (None, Some(x)) => x.label.clone(),
            (None, None) => "-".into(),
        }
    }
}

/// One side in the headline.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SideSummary {
    /// The folder.
    pub path: String,
    /// Store or report.
    pub kind: InputKind,
    /// Cells.
    pub cells: usize,
    /// Runs.
    pub runs: usize,
    /// Distinct code versions (`0.1.0 @ <commit> (clean)`).
    pub code: Vec<String>,
    /// Distinct build commits.
    pub commits: Vec<String>,
    /// Distinct MuJoCo versions.
    pub mujoco: Vec<String>,
    /// Distinct compilers.
    pub rustc: Vec<String>,
    /// Distinct platforms (target, CPU model and features).
    pub platforms: Vec<String>,
    /// Distinct host names (informational).
    pub hosts: Vec<String>,
    /// Runs that could not be read.
    pub warnings: Vec<String>,
}

/// The headline.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Headline {
    /// Side A.
    pub a: SideSummary,
    /// Side B.
    pub b: SideSummary,
    /// Some seed present on both sides has different bits.
    pub bits_changed: bool,
    /// What can explain it, from the sessions of the changed runs.
    pub attribution: Attribution,
    /// The same in a sentence.
    pub message: String,
}

/// Counts over every cell.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Totals {
    /// Cells on either side.
    pub cells: usize,
    /// Cells per verdict.
    pub verdicts: BTreeMap<String, usize>,
    /// Seeds identical.
    pub identical: usize,
    /// Seeds changed.
    pub changed: usize,
    /// Seeds only in A.
    pub only_in_a: usize,
    /// Seeds only in B.
    pub only_in_b: usize,
    /// Cells whose reproduction verdict differs between the sides.
    pub reproduction_changed: usize,
}

/// The whole diff.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diff {
    /// Which versions are compared and what explains a change.
    pub headline: Headline,
    /// Every cell on either side, by robot, architecture, hash.
    pub cells: Vec<CellDiff>,
    /// Counts.
    pub totals: Totals,
    /// [`VERDICT_RULE`].
    pub verdict_rule: String,
}

impl Diff {
    /// Some seed or cell is not identical (changed, or on one side only).
    pub fn any_change(&self) -> bool {
        self.cells.iter().any(|c| c.verdict != Verdict::SameBits)
    }

    /// Some cell is significantly better or worse.
    pub fn any_significant(&self) -> bool {
        self.cells.iter().any(|c| c.verdict.significant())
    }
}

/// Compares two sides.
pub fn diff(a: &Side, b: &Side) -> Diff {
    let hashes: BTreeSet<&str> = a
        .cells
        .iter()
        .chain(&b.cells)
        .map(|c| c.hash.as_str())
        .collect();
    let mut cells: Vec<CellDiff> = hashes
        .into_iter()
        .map(|h| {
            let mut c = diff_cell(a.cell(h), b.cell(h));
            c.reproduction = ReproductionChange::of(a.verdict(h), b.verdict(h));
            c
        })
        .collect();
    cells.sort_by(|x, y| (x.env, x.arch, &x.hash).cmp(&(y.env, y.arch, &y.hash)));

    let mut totals = Totals {
        cells: cells.len(),
        ..Default::default()
    };
    for c in &cells {
        *totals
            .verdicts
            .entry(c.verdict.label().to_string())
            .or_default() += 1;
        totals.identical += c.identical;
        totals.changed += c.changed;
        totals.only_in_a += c.only_in_a;
        totals.only_in_b += c.only_in_b;
        totals.reproduction_changed += usize::from(c.reproduction.changed);
    }
    let headline = headline(a, b, &cells);
    Diff {
        headline,
        cells,
        totals,
        verdict_rule: VERDICT_RULE.to_string(),
    }
}

fn diff_cell(a: Option<&SideCell>, b: Option<&SideCell>) -> CellDiff {
    let meta = a
        .or(b)
        .unwrap_or_else(|| unreachable!("a cell of one side at least"));
    let seeds: BTreeSet<u32> = a
        .iter()
        .chain(&b)
        .flat_map(|c| c.runs.iter().map(|r| r.seed_index))
        .collect();
    fn run_of(c: Option<&SideCell>, s: u32) -> Option<&SideRun> {
        c.and_then(|c| c.run(s))
    }
    let seeds: Vec<SeedDiff> = seeds
        .into_iter()
        .map(|s| {
            let (ra, rb) = (run_of(a, s), run_of(b, s));
            SeedDiff {
                seed_index: s,
                status: compare_runs(ra, rb),
                epochs_a: ra.map_or(0, |r| r.eval_return.len()),
                epochs_b: rb.map_or(0, |r| r.eval_return.len()),
            }
        })
        .collect();
    let count = |f: fn(&SeedStatus) -> bool| seeds.iter().filter(|s| f(&s.status)).count();
    let identical = count(|s| matches!(s, SeedStatus::Identical));
    let changed = count(|s| matches!(s, SeedStatus::Changed { .. }));
    let only_in_a = count(|s| matches!(s, SeedStatus::OnlyInA));
    let only_in_b = count(|s| matches!(s, SeedStatus::OnlyInB));

    let (final_a, final_b) = (a.and_then(final_stats), b.and_then(final_stats));
    let (mut welch, mut permutation) = (None, None);
    let (mut delta_mean, mut delta_iqm) = (f64::NAN, f64::NAN);
    if let (Some(fa), Some(fb)) = (&final_a, &final_b) {
        delta_mean = fb.mean - fa.mean;
        delta_iqm = fb.iqm - fa.iqm;
        welch = Some(stats::welch(&fb.values, &fa.values));
        permutation = Some(stats::permutation_test(&fb.values, &fa.values));
    }
    let verdict = match (a, b) {
        (Some(_), None) => Verdict::OnlyInA,
        (None, Some(_)) => Verdict::OnlyInB,
        _ if changed + only_in_a + only_in_b == 0 => Verdict::SameBits,
        _ => {
            let below = |t: &Option<TwoSample>| t.is_some_and(|t| t.p < ALPHA);
            if below(&welch) && below(&permutation) {
                if delta_mean > 0.0 {
                    Verdict::SignificantlyBetter
                } else {
                    Verdict::SignificantlyWorse
                }
            } else {
                Verdict::WithinNoise
            }
        }
    };
    CellDiff {
        hash: meta.hash.clone(),
        short: meta.short().to_string(),
        env: meta.env,
        arch: meta.arch,
        epochs: meta.epochs,
        steps_per_epoch: meta.steps_per_epoch,
        seeds,
        identical,
        changed,
        only_in_a,
        only_in_b,
        final_a,
        final_b,
        delta_mean,
        delta_iqm,
        welch,
        permutation,
        verdict,
        reproduction: ReproductionChange::default(),
    }
}

/// A seed's final return: the mean of its last [`FINAL_WINDOW`] finite eval returns.
fn seed_final(r: &SideRun) -> Option<(f64, usize)> {
    let finite: Vec<f64> = r
        .eval_return
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    if finite.is_empty() {
        return None;
    }
    let tail = &finite[finite.len().saturating_sub(FINAL_WINDOW)..];
    Some((stats::mean(tail), tail.len()))
}

fn final_stats(c: &SideCell) -> Option<FinalStats> {
    let (mut seeds, mut values, mut window) = (Vec::new(), Vec::new(), usize::MAX);
    for r in &c.runs {
        if let Some((v, w)) = seed_final(r) {
            seeds.push(r.seed_index);
            values.push(v);
            window = window.min(w);
        }
    }
    if values.is_empty() {
        return None;
    }
    Some(FinalStats {
        n: values.len(),
        seeds,
        mean: stats::mean(&values),
        iqm: stats::iqm(&values),
        values,
        window,
    })
}

fn same_f64(x: f64, y: f64) -> bool {
    x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan())
}

/// Compares one seed's runs.
pub fn compare_runs(a: Option<&SideRun>, b: Option<&SideRun>) -> SeedStatus {
    let (a, b) = match (a, b) {
        (Some(a), Some(b)) => (a, b),
        (Some(_), None) => return SeedStatus::OnlyInA,
        (None, Some(_)) => return SeedStatus::OnlyInB,
        (None, None) => unreachable!("a seed of one side at least"),
    };
    let params_differ = !a.final_params.is_empty()
        && !b.final_params.is_empty()
        && a.final_params != b.final_params;
    if a.records_digest == b.records_digest && !params_differ {
        return SeedStatus::Identical;
    }
    let mut notes = Vec::new();
    let (na, nb) = (a.epoch_fingerprints.len(), b.epoch_fingerprints.len());
    let first = a
        .epoch_fingerprints
        .iter()
        .zip(&b.epoch_fingerprints)
        .position(|(x, y)| x != y);
    let first_epoch = match first {
        Some(i) => Some(i as u32 + 1),
        None if na != nb => {
            notes.push(format!(
                "A has {na} epochs, B has {nb}; they agree on the first {}",
                na.min(nb)
            ));
            Some(na.min(nb) as u32 + 1)
        }
        // Equal short fingerprints, different digests: a 64-bit collision (or a hand-edited
        // side); say so rather than invent an epoch.
        None if a.records_digest != b.records_digest => {
            notes.push("the records digests differ but no epoch fingerprint does".into());
            None
        }
        None => None,
    };
    if first.is_some() && na != nb {
        notes.push(format!("A has {na} epochs, B has {nb}"));
    }
    if params_differ {
        let names: Vec<&str> = a
            .final_params
            .iter()
            .filter(|(k, v)| b.final_params.get(*k) != Some(*v))
            .map(|(k, _)| k.as_str())
            .collect();
        notes.push(format!("final parameters differ: {}", names.join(", ")));
    }
    let fields = match (first_epoch, &a.records, &b.records) {
        (Some(e), Some(ra), Some(rb)) => match (ra.get(e as usize - 1), rb.get(e as usize - 1)) {
            (Some(x), Some(y)) => differing_fields(x, y)
                .into_iter()
                .map(String::from)
                .collect(),
            _ => Vec::new(),
        },
        _ => Vec::new(),
    };
    let (mut max_abs_diff, mut max_diff_epoch) = (f64::NAN, None);
    for (i, (x, y)) in a.eval_return.iter().zip(&b.eval_return).enumerate() {
        if same_f64(*x, *y) {
            continue;
        }
        let d = (y - x).abs();
        if d.is_finite() && (max_diff_epoch.is_none() || d > max_abs_diff) {
            max_abs_diff = d;
            max_diff_epoch = Some(i as u32 + 1);
        }
    }
    if max_diff_epoch.is_none() && first_epoch.is_some() {
        max_abs_diff = 0.0;
    }
    SeedStatus::Changed {
        first_epoch,
        fields,
        max_abs_diff,
        max_diff_epoch,
        notes,
    }
}

fn distinct<T: Ord + Clone>(items: impl Iterator<Item = T>) -> Vec<T> {
    items.collect::<BTreeSet<T>>().into_iter().collect()
}

fn summary(side: &Side) -> SideSummary {
    let sessions: Vec<&Provenance> = side
        .cells
        .iter()
        .flat_map(|c| &c.runs)
        .flat_map(|r| &r.sessions)
        .collect();
    SideSummary {
        path: side.path.clone(),
        kind: side.kind,
        cells: side.cells.len(),
        runs: side.run_count(),
        code: distinct(sessions.iter().map(|s| s.code_label())),
        commits: distinct(sessions.iter().map(|s| s.build_commit.clone())),
        mujoco: distinct(sessions.iter().map(|s| s.mujoco_version.clone())),
        rustc: distinct(sessions.iter().map(|s| s.rustc.clone())),
        platforms: distinct(sessions.iter().map(|s| s.platform_label())),
        hosts: distinct(sessions.iter().map(|s| s.hostname.clone())),
        warnings: side.warnings.clone(),
    }
}

fn headline(a: &Side, b: &Side, cells: &[CellDiff]) -> Headline {
    let (sa, sb) = (summary(a), summary(b));
    let mut pa: Vec<&Provenance> = Vec::new();
    let mut pb: Vec<&Provenance> = Vec::new();
    for c in cells {
        for s in &c.seeds {
            if !matches!(s.status, SeedStatus::Changed { .. }) {
                continue;
            }
            let ra = a.cell(&c.hash).and_then(|x| x.run(s.seed_index));
            let rb = b.cell(&c.hash).and_then(|x| x.run(s.seed_index));
            if let (Some(ra), Some(rb)) = (ra, rb) {
                pa.extend(&ra.sessions);
                pb.extend(&rb.sessions);
            }
        }
    }
    let bits_changed = !pa.is_empty() || !pb.is_empty();
    let (attribution, message) = if bits_changed {
        attribute(&pa, &pb)
    } else {
        let common = cells.iter().map(|c| c.identical).sum::<usize>();
        let present = cells.iter().any(|c| c.only_in_a + c.only_in_b > 0);
        let message = if common == 0 {
            "no seed is on both sides: nothing to compare bit for bit".to_string()
        } else {
            format!(
                "same bits on all {common} seeds both sides have{}",
                if present {
                    "; some seeds or cells are on one side only"
                } else {
                    ""
                }
            )
        };
        (Attribution::NoChange, message)
    };
    Headline {
        a: sa,
        b: sb,
        bits_changed,
        attribution,
        message,
    }
}
