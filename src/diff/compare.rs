//! Two sides -> a [`Diff`]: per seed identical / changed / only on one side; per cell the
//! change in final performance with two tests and a verdict; a headline naming the code
//! versions and platforms compared and what can explain a bit change.

use std::collections::{BTreeMap, BTreeSet};

use serde::Serialize;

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

/// What a bit change can be put down to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Attribution {
    /// No bit changed.
    NoChange,
    /// The commits differ (the platform may differ too).
    Code,
    /// Same clean commit, same MuJoCo and compiler, another CPU: only the platform can
    /// explain it.
    PlatformOnly,
    /// Same clean commit and CPU, another MuJoCo version or compiler.
    Toolchain,
    /// A dirty (or unknown) checkout on either side: uncommitted changes may explain it.
    Uncommitted,
    /// Same clean commit, toolchain and platform: nothing recorded explains it.
    Unexplained,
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

/// What explains a bit change between the sessions `a` and `b` (of the changed runs).
pub fn attribute(a: &[&Provenance], b: &[&Provenance]) -> (Attribution, String) {
    let set = |v: &[&Provenance], f: &dyn Fn(&Provenance) -> String| -> BTreeSet<String> {
        v.iter().map(|p| f(p)).collect()
    };
    let commits = |v: &[&Provenance]| set(v, &|p| p.build_commit.clone());
    let (ca, cb) = (commits(a), commits(b));
    let short = |s: &BTreeSet<String>| {
        s.iter()
            .map(|c| c.chars().take(10).collect::<String>())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let platform = |v: &[&Provenance]| {
        set(v, &|p| {
            format!(
                "{}|{}|{}",
                p.target,
                p.cpu_model.as_deref().unwrap_or(""),
                p.cpu_features.join(" ")
            )
        })
    };
    let toolchain = |v: &[&Provenance]| set(v, &|p| format!("{}|{}", p.mujoco_version, p.rustc));
    let platform_differs = platform(a) != platform(b);
    if ca != cb {
        let also = if platform_differs {
            " (and the platform differs too)"
        } else {
            ""
        };
        return (
            Attribution::Code,
            format!(
                "the code differs: A was built from {}, B from {}{also}",
                short(&ca),
                short(&cb)
            ),
        );
    }
    let unclean: Vec<&str> = [("A", a), ("B", b)]
        .into_iter()
        .filter(|(_, v)| v.iter().any(|p| p.dirty != Some(false)))
        .map(|(n, _)| n)
        .collect();
    if !unclean.is_empty() {
        return (
            Attribution::Uncommitted,
            format!(
                "same commit {}, but {} ran from a checkout with uncommitted (or unknown) changes: \
                 those may explain the change, the platform alone cannot be blamed",
                short(&ca),
                unclean.join(" and ")
            ),
        );
    }
    if toolchain(a) != toolchain(b) {
        return (
            Attribution::Toolchain,
            format!(
                "same clean commit {}, but another MuJoCo version or compiler{}",
                short(&ca),
                if platform_differs {
                    " (and another platform)"
                } else {
                    ""
                }
            ),
        );
    }
    if platform_differs {
        return (
            Attribution::PlatformOnly,
            format!(
                "same clean commit {}, same MuJoCo and compiler, other CPU: the bit change can only be the platform",
                short(&ca)
            ),
        );
    }
    (
        Attribution::Unexplained,
        format!(
            "same clean commit {}, toolchain and platform: nothing recorded explains the change (nondeterminism?)",
            short(&ca)
        ),
    )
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diff::input::{SIDE_FORMAT, records_digest};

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
}
