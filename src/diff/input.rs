//! One side of a diff: what a store (or a report folder) holds about each run, reduced to
//! what the comparison needs: per-epoch fingerprints of the records, the eval-return curve,
//! the final parameter digests and the code and platform every session ran on.
//!
//! [`Side`] is serialisable on purpose: a report folder can embed it in its `report.json`
//! (under [`REPORT_KEY`]) and be diffed later without the store it came from.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::arch::Arch;
use crate::env::Robot;
use crate::run::EpochRecord;
use crate::run::record::{Since, same_diagnostic};
use crate::spec::{Algorithm, CellHash};
use crate::store::{Manifest, RunState, Session, SpecRuns, Store};

/// Version of the [`Side`] format.
pub const SIDE_FORMAT: u32 = 1;

/// The key of `report.json` under which a report folder embeds its [`Side`].
pub const REPORT_KEY: &str = "diff_input";

/// The file that makes a folder a report folder.
pub const REPORT_FILE: &str = "report.json";

/// Hex characters kept of each epoch's fingerprint (64 bits: enough to find where two curves
/// part; the whole run's identity is the full [`SideRun::records_digest`]).
pub const EPOCH_FINGERPRINT_LEN: usize = 16;

/// Why an input could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// Neither a store nor a report folder.
    #[error("{path}: {problem}")]
    NotAnInput {
        /// The path given.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// The store could not be listed or read.
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    /// `report.json` could not be read or parsed.
    #[error("{path}: {problem}")]
    Report {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
}

/// What kind of folder a side was read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputKind {
    /// A run store (cell directories with `seed-<i>/`).
    Store,
    /// Packed results (`wsrl store pack`: a read-only store without checkpoints or replay).
    Packed,
    /// A report folder (`report.json`).
    Report,
}

/// Everything one side holds, by cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Side {
    /// [`SIDE_FORMAT`].
    pub format: u32,
    /// Store or report.
    pub kind: InputKind,
    /// The folder, as given.
    pub path: String,
    /// Cells by full hash, ascending.
    pub cells: Vec<SideCell>,
    /// Runs that could not be read (skipped), with why.
    pub warnings: Vec<String>,
    /// The reproduction verdict of each cell that has one (against the original runs), so a
    /// diff can say which verdicts a code change moved. Absent in reports written before it.
    #[serde(default)]
    pub reproduction: Vec<SideVerdict>,
}

/// A cell's reproduction verdict, as a side records it ([`crate::analysis::CellVerdict`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideVerdict {
    /// Full hex hash of the cell.
    pub hash: String,
    /// What the verdict says.
    pub agreement: crate::analysis::Agreement,
    /// In words ("inconclusive at n = 10").
    pub label: String,
    /// mean(ours) - mean(original) over the window.
    pub difference: Option<f64>,
    /// Holm-adjusted permutation p (over the cells the side's verdicts were computed on).
    pub p_holm: Option<f64>,
    /// Our complete seeds.
    pub n_ours: usize,
    /// The original's.
    pub n_original: usize,
}

impl SideVerdict {
    /// The side's record of a cell verdict.
    pub fn of(v: &crate::analysis::CellVerdict, hash: &CellHash) -> SideVerdict {
        SideVerdict {
            hash: hash.to_hex(),
            agreement: v.agreement,
            label: v.label.clone(),
            difference: v.difference.point.is_finite().then_some(v.difference.point),
            p_holm: v.p_holm.is_finite().then_some(v.p_holm),
            n_ours: v.n_ours,
            n_original: v.n_original,
        }
    }
}

/// One cell of a side.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideCell {
    /// Full hex hash of the resolved cell.
    pub hash: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// Epochs the cell runs.
    pub epochs: u32,
    /// Env steps per epoch (the curves' x axis).
    pub steps_per_epoch: u64,
    /// Its runs, by seed index.
    pub runs: Vec<SideRun>,
}

impl SideCell {
    /// The 12-character prefix (the store's directory name).
    pub fn short(&self) -> &str {
        &self.hash[..self.hash.len().min(crate::spec::SHORT_HASH_LEN)]
    }

    /// The run of seed index `seed`.
    pub fn run(&self, seed: u32) -> Option<&SideRun> {
        self.runs.iter().find(|r| r.seed_index == seed)
    }
}

/// One run (seed) of a cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideRun {
    /// Seed index.
    pub seed_index: u32,
    /// The derived run seed.
    pub seed: u64,
    /// Where it stands (`done`, `partial at epoch 3 of 10`, ...).
    pub status: String,
    /// All epochs done.
    pub done: bool,
    /// Eval return of epochs 1..=n (NaN is written as `null`).
    #[serde(with = "nan_as_null")]
    pub eval_return: Vec<f64>,
    /// Per epoch, the first [`EPOCH_FINGERPRINT_LEN`] hex characters of
    /// [`epoch_fingerprint`]: every value of the record but the wall-clock time.
    pub epoch_fingerprints: Vec<String>,
    /// BLAKE3 over the full fingerprints of every epoch, in order ([`records_digest`]).
    pub records_digest: String,
    /// Digests of the final parameters (`actor`, `actor_target`, `critic`, `critic_target`),
    /// once done; empty otherwise.
    pub final_params: BTreeMap<String, String>,
    /// Code and platform of every session that ran it, first first.
    pub sessions: Vec<Provenance>,
    /// The full records, when read from a store (not serialised: a report embeds only the
    /// fingerprints). Lets the diff name the fields that differ.
    #[serde(skip)]
    pub records: Option<Vec<EpochRecord>>,
}

/// The code and machine of one session.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Provenance {
    /// `CARGO_PKG_VERSION`.
    pub crate_version: String,
    /// The commit the binary was built from.
    pub build_commit: String,
    /// Uncommitted changes in the checkout at run time (`None` = unknown).
    pub dirty: Option<bool>,
    /// `rustc --version` of the build.
    pub rustc: String,
    /// MuJoCo version.
    pub mujoco_version: String,
    /// `std::env::consts::ARCH`/`OS`, e.g. `x86_64-linux`.
    pub target: String,
    /// CPU model name.
    pub cpu_model: Option<String>,
    /// SIMD features detected at run time (and the SIMD flags `/proc/cpuinfo` lists).
    pub cpu_features: Vec<String>,
    /// Host name (informational: never part of an attribution).
    pub hostname: String,
}

impl Provenance {
    /// From a manifest's session.
    pub fn of_session(s: &Session) -> Provenance {
        // /proc/cpuinfo spells `sse4_1` what the standard library calls `sse4.1`.
        let features: std::collections::BTreeSet<String> = s
            .host
            .detected_features
            .iter()
            .chain(&s.host.cpu_flags)
            .map(|f| f.replace('.', "_"))
            .collect();
        let features: Vec<String> = features.into_iter().collect();
        Provenance {
            crate_version: s.code.crate_version.clone(),
            build_commit: s.code.build_commit.clone(),
            dirty: s.code.dirty,
            rustc: s.code.rustc.clone(),
            mujoco_version: s.mujoco_version.clone(),
            target: format!("{}-{}", s.host.arch, s.host.os),
            cpu_model: s.host.cpu_model.clone(),
            cpu_features: features,
            hostname: s.host.hostname.clone(),
        }
    }

    /// The code part: version, commit and dirty flag.
    pub fn code_label(&self) -> String {
        let commit: String = self.build_commit.chars().take(10).collect();
        let dirty = match self.dirty {
            Some(true) => "dirty",
            Some(false) => "clean",
            None => "dirty?",
        };
        format!("{} @ {commit} ({dirty})", self.crate_version)
    }

    /// The platform part that can change float results: target, CPU model and features.
    pub fn platform_label(&self) -> String {
        format!(
            "{} {} [{}]",
            self.target,
            self.cpu_model.as_deref().unwrap_or("unknown CPU"),
            self.cpu_features.join(" ")
        )
    }
}

/// Something a diff can read one side from.
pub trait DiffInput {
    /// The path, for messages.
    fn path(&self) -> &Path;
    /// Reads everything the diff needs.
    fn load(&self) -> Result<Side, InputError>;
}

/// A run store.
#[derive(Clone, Debug)]
pub struct StoreInput {
    /// The store root.
    pub root: PathBuf,
}

/// A report folder whose `report.json` embeds a [`Side`] under [`REPORT_KEY`].
#[derive(Clone, Debug)]
pub struct ReportInput {
    /// The folder.
    pub dir: PathBuf,
}

/// A report folder if `path/report.json` exists, else a store (a directory with cell
/// directories). Anything else is refused.
pub fn open(path: &Path) -> Result<Box<dyn DiffInput>, InputError> {
    let not = |problem: &str| InputError::NotAnInput {
        path: path.to_path_buf(),
        problem: problem.to_string(),
    };
    if !path.exists() {
        return Err(not("no such file or directory"));
    }
    if !path.is_dir() {
        return Err(not(
            "not a directory (expected a store or a report folder with report.json)",
        ));
    }
    if path.join(REPORT_FILE).is_file() {
        return Ok(Box::new(ReportInput {
            dir: path.to_path_buf(),
        }));
    }
    Ok(Box::new(StoreInput {
        root: path.to_path_buf(),
    }))
}

impl DiffInput for StoreInput {
    fn path(&self) -> &Path {
        &self.root
    }

    fn load(&self) -> Result<Side, InputError> {
        let store = Store::open(&self.root)?;
        let mut side = Side::from_store(&store, None)?;
        match crate::analysis::verdict::of_store(&store) {
            Ok(v) => {
                side.reproduction = v.iter().map(|(h, v)| SideVerdict::of(v, h)).collect();
            }
            Err(e) => side
                .warnings
                .push(format!("reproduction verdicts not computed: {e}")),
        }
        Ok(side)
    }
}

impl DiffInput for ReportInput {
    fn path(&self) -> &Path {
        &self.dir
    }

    fn load(&self) -> Result<Side, InputError> {
        let file = self.dir.join(REPORT_FILE);
        let bad = |problem: String| InputError::Report {
            path: file.clone(),
            problem,
        };
        let text = std::fs::read_to_string(&file).map_err(|e| bad(e.to_string()))?;
        let mut doc: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
        let Some(section) = doc.get_mut(REPORT_KEY).map(serde_json::Value::take) else {
            return Err(bad(format!(
                "has no `{REPORT_KEY}` section (the per-run fingerprints a diff needs); \
                 diff the stores the reports were made from instead"
            )));
        };
        let mut side: Side = serde_json::from_value(section)
            .map_err(|e| bad(format!("`{REPORT_KEY}` does not parse: {e}")))?;
        if side.format != SIDE_FORMAT {
            return Err(bad(format!(
                "`{REPORT_KEY}` is format {}, this wsrl reads {SIDE_FORMAT}",
                side.format
            )));
        }
        side.kind = InputKind::Report;
        side.path = self.dir.display().to_string();
        Ok(side)
    }
}

impl Side {
    /// Every run of `store`, or only the runs `only` plans: what a report embeds is the runs
    /// it reports (a 3-seed profile's report of a cell the store holds 10 seeds of embeds 3).
    pub fn from_store(store: &Store, only: Option<&SpecRuns>) -> Result<Side, InputError> {
        let mut warnings = Vec::new();
        let mut by_cell: BTreeMap<String, SideCell> = BTreeMap::new();
        for s in store.list()? {
            let Some(m) = s.manifest else {
                warnings.push(format!(
                    "{}/seed-{}: {} (skipped)",
                    s.cell_dir, s.seed_index, s.state
                ));
                continue;
            };
            if only.is_some_and(|o| !o.contains(&m)) {
                continue;
            }
            let records = match store.read_records(&m.cell_hash, m.seed_index) {
                Ok(r) => r,
                Err(e) => {
                    warnings.push(format!("{}: {e} (skipped)", s.dir.display()));
                    continue;
                }
            };
            let run = side_run(&m, &s.state, records);
            let hash = m.cell_hash.to_hex();
            let cell = by_cell.entry(hash.clone()).or_insert_with(|| SideCell {
                hash,
                env: m.cell.env,
                arch: m.cell.arch,
                epochs: m.epochs_goal,
                steps_per_epoch: m.cell.algorithm.steps_per_epoch() as u64,
                runs: Vec::new(),
            });
            // Runs of one cell may have been asked for different budgets: the longest.
            cell.epochs = cell.epochs.max(m.epochs_goal);
            cell.runs.push(run);
        }
        let mut cells: Vec<SideCell> = by_cell.into_values().collect();
        for c in &mut cells {
            c.runs.sort_by_key(|r| r.seed_index);
        }
        Ok(Side {
            format: SIDE_FORMAT,
            kind: if store.is_packed() {
                InputKind::Packed
            } else {
                InputKind::Store
            },
            path: store.root().display().to_string(),
            cells,
            warnings,
            reproduction: Vec::new(),
        })
    }

    /// The verdict of `hash`, if the side has one.
    pub fn verdict(&self, hash: &str) -> Option<&SideVerdict> {
        self.reproduction.iter().find(|v| v.hash == hash)
    }

    /// The cell with full hash `hash`.
    pub fn cell(&self, hash: &str) -> Option<&SideCell> {
        self.cells.iter().find(|c| c.hash == hash)
    }

    /// Runs on this side.
    pub fn run_count(&self) -> usize {
        self.cells.iter().map(|c| c.runs.len()).sum()
    }
}

fn side_run(m: &Manifest, state: &RunState, records: Vec<EpochRecord>) -> SideRun {
    let full: Vec<[u8; 32]> = records.iter().map(epoch_fingerprint).collect();
    SideRun {
        seed_index: m.seed_index,
        seed: m.seed,
        status: state.to_string(),
        done: matches!(state, RunState::Done { .. }),
        eval_return: records.iter().map(|r| r.eval_return).collect(),
        epoch_fingerprints: full.iter().map(short_hex).collect(),
        records_digest: records_digest(&full),
        final_params: m.final_params.clone(),
        sessions: m.sessions.iter().map(Provenance::of_session).collect(),
        records: Some(records),
    }
}

fn short_hex(f: &[u8; 32]) -> String {
    let mut s = blake3::Hash::from_bytes(*f).to_hex().to_string();
    s.truncate(EPOCH_FINGERPRINT_LEN);
    s
}

/// BLAKE3 of every value of an epoch's record except `wall_s` (the one volatile field) and
/// the diagnostics added later (`Since::Later`: SAC's `ent_coef`, PPO's `action_std`, TD3's
/// `actor_updates`;
/// records of older releases lack them, and a change to one moves the losses and the
/// returns, which are in): integers little-endian, floats by their bits (every NaN as one
/// canonical NaN), lists prefixed by their length; the first-format diagnostics (DDPG's
/// parameter noise) in column order, NaN where the run's algorithm has none. Fingerprints of
/// older records and reports stay comparable.
pub fn epoch_fingerprint(r: &EpochRecord) -> [u8; 32] {
    // Destructured in full so that a new field of EpochRecord cannot be left out silently.
    let EpochRecord {
        epoch,
        step,
        eval_return,
        eval_returns,
        eval_lengths,
        rollout_return,
        rollout_episodes,
        actor_loss,
        critic_loss,
        q_mean,
        diagnostics: _,
        wall_s: _,
    } = r;
    let mut h = blake3::Hasher::new();
    let f = |h: &mut blake3::Hasher, x: f64| {
        let bits = if x.is_nan() {
            f64::NAN.to_bits()
        } else {
            x.to_bits()
        };
        h.update(&bits.to_le_bytes());
    };
    h.update(&epoch.to_le_bytes());
    h.update(&step.to_le_bytes());
    f(&mut h, *eval_return);
    h.update(&(eval_returns.len() as u64).to_le_bytes());
    for &x in eval_returns {
        f(&mut h, x);
    }
    h.update(&(eval_lengths.len() as u64).to_le_bytes());
    for l in eval_lengths {
        h.update(&l.to_le_bytes());
    }
    f(&mut h, *rollout_return);
    h.update(&rollout_episodes.to_le_bytes());
    let first = Algorithm::diagnostics()
        .filter(|d| d.since == Since::First)
        .map(|d| r.diagnostic(d.name));
    for x in [*actor_loss, *critic_loss, *q_mean]
        .into_iter()
        .chain(first)
    {
        f(&mut h, x);
    }
    *h.finalize().as_bytes()
}

/// BLAKE3 over the full per-epoch fingerprints, in epoch order (hex).
pub fn records_digest(fingerprints: &[[u8; 32]]) -> String {
    let mut h = blake3::Hasher::new();
    h.update(&(fingerprints.len() as u64).to_le_bytes());
    for f in fingerprints {
        h.update(f);
    }
    h.finalize().to_hex().to_string()
}

/// The fields (other than `wall_s`) in which two records differ.
pub fn differing_fields(a: &EpochRecord, b: &EpochRecord) -> Vec<&'static str> {
    let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
    let same_v =
        |x: &[f64], y: &[f64]| x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(*p, *q));
    let mut out = Vec::new();
    let mut check = |name: &'static str, eq: bool| {
        if !eq {
            out.push(name);
        }
    };
    check("epoch", a.epoch == b.epoch);
    check("step", a.step == b.step);
    check("eval_return", same(a.eval_return, b.eval_return));
    check("eval_returns", same_v(&a.eval_returns, &b.eval_returns));
    check("eval_lengths", a.eval_lengths == b.eval_lengths);
    check("rollout_return", same(a.rollout_return, b.rollout_return));
    check("rollout_episodes", a.rollout_episodes == b.rollout_episodes);
    check("actor_loss", same(a.actor_loss, b.actor_loss));
    check("critic_loss", same(a.critic_loss, b.critic_loss));
    check("q_mean", same(a.q_mean, b.q_mean));
    for d in Algorithm::diagnostics() {
        let (x, y) = (a.diagnostic(d.name), b.diagnostic(d.name));
        let eq = match d.since {
            Since::First => same(x, y),
            Since::Later => same_diagnostic(x, y),
        };
        check(d.name, eq);
    }
    out
}

/// `Vec<f64>` with NaN as JSON `null` both ways (serde_json writes NaN as `null` but will not
/// read it back into an `f64`).
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let o: Vec<Option<f64>> = v.iter().map(|x| x.is_finite().then_some(*x)).collect();
        o.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let o: Vec<Option<f64>> = Vec::deserialize(d)?;
        Ok(o.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::records::diagnostics;

    fn set(r: &mut EpochRecord, name: &str, v: f64) {
        let d = Algorithm::diagnostic(name).expect("a declared diagnostic");
        r.diagnostics.set(d, v);
    }

    fn record() -> EpochRecord {
        EpochRecord {
            epoch: 1,
            step: 1000,
            eval_return: 1.5,
            eval_returns: vec![1.0, 2.0],
            eval_lengths: vec![1000, 1000],
            rollout_return: f64::NAN,
            rollout_episodes: 0,
            actor_loss: -0.1,
            critic_loss: 0.2,
            q_mean: 0.3,
            diagnostics: diagnostics(&[
                ("param_noise_sigma", 0.2),
                ("param_noise_distance", f64::NAN),
                ("ent_coef", 0.5),
            ]),
            wall_s: 1.0,
        }
    }

    #[test]
    fn the_fingerprint_ignores_wall_time_and_the_exploration_diagnostics_and_nothing_else() {
        let r = record();
        let mut w = r.clone();
        w.wall_s = 99.0;
        assert_eq!(epoch_fingerprint(&r), epoch_fingerprint(&w));
        assert!(differing_fields(&r, &w).is_empty());
        type Edit = fn(&mut EpochRecord);
        let edits: [(&str, Edit); 5] = [
            ("eval_return", |r| r.eval_return = 1.5000000000000002),
            ("eval_returns", |r| r.eval_returns.push(0.0)),
            ("critic_loss", |r| r.critic_loss = -0.2),
            ("rollout_return", |r| r.rollout_return = 0.0),
            ("param_noise_sigma", |r| set(r, "param_noise_sigma", 0.21)),
        ];
        for (field, edit) in edits {
            let mut x = r.clone();
            edit(&mut x);
            assert_ne!(epoch_fingerprint(&r), epoch_fingerprint(&x), "{field}");
            assert_eq!(differing_fields(&r, &x), vec![field]);
        }
        // The diagnostics: outside the fingerprint (older records lack them), named as a
        // difference where both sides kept them, and none where one side did not.
        let mut x = r.clone();
        set(&mut x, "ent_coef", 0.25);
        assert_eq!(epoch_fingerprint(&r), epoch_fingerprint(&x));
        assert_eq!(differing_fields(&r, &x), vec!["ent_coef"]);
        set(&mut x, "ent_coef", f64::NAN);
        set(&mut x, "action_std", 0.1);
        assert!(differing_fields(&r, &x).is_empty());
        assert_eq!(epoch_fingerprint(&r), epoch_fingerprint(&x));
    }

    #[test]
    fn the_records_digest_depends_on_order_and_length() {
        let (a, b) = ([1u8; 32], [2u8; 32]);
        assert_ne!(records_digest(&[a, b]), records_digest(&[b, a]));
        assert_ne!(records_digest(&[a]), records_digest(&[a, a]));
    }
}
