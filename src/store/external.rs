//! External sources: runs this project did not produce, kept beside ours so reports can show
//! them side by side (the original authors' logs, imported by `wsrl import-baselines`).
//!
//! ```text
//! runs/external/<source>/
//!   records.parquet    one row per (run, epoch), the [`EXTERNAL_COLUMNS`] schema
//!   source.json        where they came from ([`ExternalSource`]); written last, so a source
//!                      without it is an interrupted import and is not read
//! ```
//!
//! Both files are written atomically, like every other file of the store. Importing a source
//! again replaces it as a whole.

use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;
use serde::{Deserialize, Serialize};

use super::atomic;
use super::error::{StoreError, io};
use super::manifest::CodeVersion;
use crate::arch::Arch;
use crate::env::Robot;

/// The folder of external sources under the store root.
pub const EXTERNAL_DIR: &str = "external";
/// A source's per-epoch rows.
pub const EXTERNAL_RECORDS_FILE: &str = "records.parquet";
/// A source's provenance; its presence marks a complete import.
pub const EXTERNAL_SOURCE_FILE: &str = "source.json";
/// Version of the external format.
pub const EXTERNAL_FORMAT: u32 = 1;

/// The columns of `records.parquet`, in file order.
pub const EXTERNAL_COLUMNS: [&str; 13] = [
    "run",
    "env",
    "arch",
    "budget_steps",
    "train_steps",
    "noise",
    "seed_index",
    "epoch",
    "step",
    "eval_return",
    "rollout_return",
    "param_noise_sigma",
    "wall_s",
];

/// One epoch of an external run (the fields the original `progress.csv` has in common with
/// ours; NaN where a log left a value empty).
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalEpoch {
    /// 1-based epoch.
    pub epoch: u32,
    /// Training-env steps so far.
    pub step: u64,
    /// Mean return of the evaluation episodes after this epoch.
    pub eval_return: f64,
    /// Running mean return of all training episodes so far.
    pub rollout_return: f64,
    /// Parameter-noise sigma at the end of the epoch.
    pub param_noise_sigma: f64,
    /// Wall seconds since the run started.
    pub wall_s: f64,
}

impl ExternalEpoch {
    /// The value the external log has of the record's diagnostic column `name`: the
    /// parameter-noise sigma, under its column's name (the original runs are DDPG's); `None`
    /// for any other.
    pub fn diagnostic(&self, name: &str) -> Option<f64> {
        (name == "param_noise_sigma").then_some(self.param_noise_sigma)
    }
}

/// One external run.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalRun {
    /// Its name in the source (for the original logs: the run directory's name).
    pub run: String,
    /// The robot.
    pub env: Robot,
    /// The architecture, as our id.
    pub arch: Arch,
    /// Planned env steps of the run.
    pub budget_steps: u64,
    /// Gradient steps per rollout cycle.
    pub train_steps: u32,
    /// The exploration noise, as the source spells it (`adaptive-param_0.2`).
    pub noise: String,
    /// Seed index.
    pub seed_index: u32,
    /// Its epochs, ascending.
    pub epochs: Vec<ExternalEpoch>,
}

/// `source.json`: what an external source is and where it came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalSource {
    /// [`EXTERNAL_FORMAT`].
    pub format: u32,
    /// The source's name (`original`).
    pub name: String,
    /// What it is, in words.
    pub description: String,
    /// The path it was imported from, as given.
    pub imported_from: String,
    /// BLAKE3 of the input bytes (every file read, in the order read).
    pub input_blake3: String,
    /// When (RFC 3339, UTC).
    pub imported: String,
    /// Runs stored.
    pub runs: usize,
    /// Epoch rows stored.
    pub epochs: usize,
    /// Inputs that were read but held no rows (empty logs), with why.
    pub skipped: Vec<String>,
    /// The code that imported it.
    pub code: CodeVersion,
}

fn check_name(root: &Path, name: &str) -> Result<(), StoreError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_');
    if ok {
        Ok(())
    } else {
        Err(StoreError::Invalid {
            path: root.join(EXTERNAL_DIR),
            problem: format!(
                "external source name `{name}`: use lower-case letters, digits, - and _"
            ),
        })
    }
}

/// The directory of source `name`.
pub fn source_dir(root: &Path, name: &str) -> PathBuf {
    root.join(EXTERNAL_DIR).join(name)
}

fn runs_frame(runs: &[ExternalRun]) -> PolarsResult<DataFrame> {
    let n: usize = runs.iter().map(|r| r.epochs.len()).sum();
    let per_run = |f: &dyn Fn(&ExternalRun) -> String| -> Vec<String> {
        runs.iter()
            .flat_map(|r| std::iter::repeat_n(f(r), r.epochs.len()))
            .collect()
    };
    let epochs = || runs.iter().flat_map(|r| r.epochs.iter());
    let columns = vec![
        Column::new("run".into(), per_run(&|r| r.run.clone())),
        Column::new("env".into(), per_run(&|r| r.env.id().to_string())),
        Column::new("arch".into(), per_run(&|r| r.arch.id().to_string())),
        Column::new(
            "budget_steps".into(),
            runs.iter()
                .flat_map(|r| std::iter::repeat_n(r.budget_steps, r.epochs.len()))
                .collect::<Vec<u64>>(),
        ),
        Column::new(
            "train_steps".into(),
            runs.iter()
                .flat_map(|r| std::iter::repeat_n(r.train_steps, r.epochs.len()))
                .collect::<Vec<u32>>(),
        ),
        Column::new("noise".into(), per_run(&|r| r.noise.clone())),
        Column::new(
            "seed_index".into(),
            runs.iter()
                .flat_map(|r| std::iter::repeat_n(r.seed_index, r.epochs.len()))
                .collect::<Vec<u32>>(),
        ),
        Column::new(
            "epoch".into(),
            epochs().map(|e| e.epoch).collect::<Vec<u32>>(),
        ),
        Column::new(
            "step".into(),
            epochs().map(|e| e.step).collect::<Vec<u64>>(),
        ),
        Column::new(
            "eval_return".into(),
            epochs().map(|e| e.eval_return).collect::<Vec<f64>>(),
        ),
        Column::new(
            "rollout_return".into(),
            epochs().map(|e| e.rollout_return).collect::<Vec<f64>>(),
        ),
        Column::new(
            "param_noise_sigma".into(),
            epochs().map(|e| e.param_noise_sigma).collect::<Vec<f64>>(),
        ),
        Column::new(
            "wall_s".into(),
            epochs().map(|e| e.wall_s).collect::<Vec<f64>>(),
        ),
    ];
    DataFrame::new(n, columns)
}

/// The values of a column without nulls; a null is an error naming the column and row.
fn non_null<T>(name: &str, values: impl Iterator<Item = Option<T>>) -> Result<Vec<T>, String> {
    values
        .enumerate()
        .map(|(i, v)| v.ok_or_else(|| format!("null in column `{name}` at row {i}")))
        .collect()
}

fn strs(df: &DataFrame, name: &str) -> Result<Vec<String>, String> {
    let s = super::records::series(df, name, &DataType::String)?;
    let ca = s.str().map_err(|e| e.to_string())?;
    non_null(name, ca.iter().map(|v| v.map(str::to_string)))
}

fn u32s(df: &DataFrame, name: &str) -> Result<Vec<u32>, String> {
    let s = super::records::series(df, name, &DataType::UInt32)?;
    non_null(name, s.u32().map_err(|e| e.to_string())?.iter())
}

fn u64s(df: &DataFrame, name: &str) -> Result<Vec<u64>, String> {
    let s = super::records::series(df, name, &DataType::UInt64)?;
    non_null(name, s.u64().map_err(|e| e.to_string())?.iter())
}

fn f64s(df: &DataFrame, name: &str) -> Result<Vec<f64>, String> {
    let ca = super::records::series(df, name, &DataType::Float64)?
        .f64()
        .map_err(|e| e.to_string())?
        .clone();
    Ok(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

fn frame_runs(df: &DataFrame) -> Result<Vec<ExternalRun>, String> {
    let run = strs(df, "run")?;
    let env = strs(df, "env")?;
    let arch = strs(df, "arch")?;
    let budget = u64s(df, "budget_steps")?;
    let train = u32s(df, "train_steps")?;
    let noise = strs(df, "noise")?;
    let seed = u32s(df, "seed_index")?;
    let epoch = u32s(df, "epoch")?;
    let step = u64s(df, "step")?;
    let eval = f64s(df, "eval_return")?;
    let rollout = f64s(df, "rollout_return")?;
    let sigma = f64s(df, "param_noise_sigma")?;
    let wall = f64s(df, "wall_s")?;
    let mut out: Vec<ExternalRun> = Vec::new();
    for i in 0..df.height() {
        let new_run = out.last().is_none_or(|r| r.run != run[i]);
        if new_run {
            let env_id = Robot::from_id(&env[i])
                .ok_or_else(|| format!("row {i}: unknown env `{}`", env[i]))?;
            let arch_id = Arch::from_id(&arch[i])
                .ok_or_else(|| format!("row {i}: unknown arch `{}`", arch[i]))?;
            out.push(ExternalRun {
                run: run[i].clone(),
                env: env_id,
                arch: arch_id,
                budget_steps: budget[i],
                train_steps: train[i],
                noise: noise[i].clone(),
                seed_index: seed[i],
                epochs: Vec::new(),
            });
        }
        let r = out
            .last_mut()
            .unwrap_or_else(|| unreachable!("pushed above"));
        if r.epochs.last().is_some_and(|e| e.epoch >= epoch[i]) {
            return Err(format!(
                "row {i}: run `{}` epochs are not ascending at epoch {}",
                run[i], epoch[i]
            ));
        }
        r.epochs.push(ExternalEpoch {
            epoch: epoch[i],
            step: step[i],
            eval_return: eval[i],
            rollout_return: rollout[i],
            param_noise_sigma: sigma[i],
            wall_s: wall[i],
        });
    }
    Ok(out)
}

/// zstd level of [`write_compact_parquet`] (the highest: the file is written once, read often).
pub const COMPACT_ZSTD_LEVEL: i32 = 22;

/// Writes `df` to `path` atomically as one compact Parquet file, for data that ships with the
/// project rather than lives in a store (`reference/original-runs.parquet`): a single row group
/// (so each column has one dictionary), zstd at [`COMPACT_ZSTD_LEVEL`], serialised column by
/// column in order, so the same frame always gives the same bytes.
pub fn write_compact_parquet(path: &Path, df: &mut DataFrame) -> Result<(), StoreError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        atomic::ensure_dir(dir)?;
    }
    let parquet = |source: PolarsError| StoreError::Parquet {
        path: path.to_path_buf(),
        source,
    };
    let level = polars::polars_utils::compression::ZstdLevel::try_new(COMPACT_ZSTD_LEVEL)
        .map_err(parquet)?;
    let rows = df.height().max(1);
    atomic::write_with(path, |w| {
        ParquetWriter::new(w)
            .with_compression(ParquetCompression::Zstd(Some(level)))
            .with_row_group_size(Some(rows))
            .set_parallel(false)
            .finish(df)
            .map(|_| ())
            .map_err(parquet)
    })
}

/// Writes source `name` (replacing a previous import of it): the rows first, then
/// `source.json`, each atomically.
pub(crate) fn write_source(
    root: &Path,
    source: &ExternalSource,
    runs: &[ExternalRun],
) -> Result<(), StoreError> {
    check_name(root, &source.name)?;
    let dir = source_dir(root, &source.name);
    atomic::ensure_dir(&dir)?;
    let mut names: Vec<&str> = runs.iter().map(|r| r.run.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(StoreError::Invalid {
            path: dir,
            problem: format!("run `{}` appears twice", w[0]),
        });
    }
    let path = dir.join(EXTERNAL_RECORDS_FILE);
    let parquet = |source: PolarsError| StoreError::Parquet {
        path: path.clone(),
        source,
    };
    let mut df = runs_frame(runs).map_err(parquet)?;
    atomic::write_with(&path, |w| {
        ParquetWriter::new(w)
            .finish(&mut df)
            .map(|_| ())
            .map_err(parquet)
    })?;
    atomic::write_json(&dir.join(EXTERNAL_SOURCE_FILE), source)
}

/// Reads source `name`; `None` when it was never (completely) imported.
pub(crate) fn read_source(
    root: &Path,
    name: &str,
) -> Result<Option<(ExternalSource, Vec<ExternalRun>)>, StoreError> {
    check_name(root, name)?;
    let dir = source_dir(root, name);
    let meta_path = dir.join(EXTERNAL_SOURCE_FILE);
    let meta: ExternalSource = match std::fs::read(&meta_path) {
        Ok(b) => serde_json::from_slice(&b).map_err(|source| StoreError::Json {
            path: meta_path.clone(),
            source,
        })?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(&meta_path, "read")(e)),
    };
    let path = dir.join(EXTERNAL_RECORDS_FILE);
    let file = File::open(&path).map_err(io(&path, "open"))?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|source| StoreError::Parquet {
            path: path.clone(),
            source,
        })?;
    let runs = frame_runs(&df).map_err(|problem| StoreError::Corrupt {
        path: path.clone(),
        problem,
    })?;
    Ok(Some((meta, runs)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<ExternalRun> {
        (0..2)
            .map(|s| ExternalRun {
                run: format!("Ant-v2__sharing_none__seed_{s}"),
                env: Robot::ANT,
                arch: Arch::BASELINE,
                budget_steps: 1_000_000,
                train_steps: 25,
                noise: "adaptive-param_0.2".into(),
                seed_index: s,
                epochs: (1..=3)
                    .map(|e| ExternalEpoch {
                        epoch: e,
                        step: 1000 * u64::from(e),
                        eval_return: -10.5 * f64::from(e + s),
                        rollout_return: if e == 1 { f64::NAN } else { 1.0 },
                        param_noise_sigma: 0.2,
                        wall_s: 16.0 * f64::from(e),
                    })
                    .collect(),
            })
            .collect()
    }

    fn meta(runs: &[ExternalRun]) -> ExternalSource {
        ExternalSource {
            format: EXTERNAL_FORMAT,
            name: "original".into(),
            description: "test".into(),
            imported_from: "/x".into(),
            input_blake3: "00".into(),
            imported: "2026-01-01T00:00:00.000Z".into(),
            runs: runs.len(),
            epochs: runs.iter().map(|r| r.epochs.len()).sum(),
            skipped: vec![],
            code: CodeVersion::current(),
        }
    }

    #[test]
    fn round_trip_keeps_runs_and_nan() {
        let d = tempfile::tempdir().unwrap();
        let runs = sample();
        write_source(d.path(), &meta(&runs), &runs).unwrap();
        let (m, back) = read_source(d.path(), "original").unwrap().unwrap();
        assert_eq!(m, meta(&runs));
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].epochs[2].eval_return, runs[1].epochs[2].eval_return);
        assert!(back[0].epochs[0].rollout_return.is_nan());
        assert_eq!(back[0].run, runs[0].run);
    }

    #[test]
    fn missing_source_is_none_and_bad_names_are_refused() {
        let d = tempfile::tempdir().unwrap();
        assert!(read_source(d.path(), "original").unwrap().is_none());
        assert!(read_source(d.path(), "../x").is_err());
    }

    #[test]
    fn duplicate_runs_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let mut runs = sample();
        runs[1].run = runs[0].run.clone();
        assert!(write_source(d.path(), &meta(&runs), &runs).is_err());
    }
}
