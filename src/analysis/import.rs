//! Reading the original authors' run logs (github.com/jejay/baselines, `results/`) into
//! [`ExternalRun`]s for the store.
//!
//! Three input formats:
//! - a folder tree of OpenAI-baselines run directories,
//!   `<signature>__seed_<i>/progress.csv`, the signature being
//!   `Ant-v2__timesteps_1000000__simsteps_50__trainsteps_25__noise_adaptive-param_0.2__sharing_balanced`;
//!   `progress.csv` has one row per epoch with columns `total/epochs`, `total/steps`,
//!   `eval/return`, `rollout/return`, `param_noise_stddev`, `total/duration` (and more);
//! - the flat extraction `original-runs.csv` (`reference/README.md`): one row per
//!   (run, epoch) with the [`FLAT_COLUMNS`] `env, arch, timesteps_budget, train_steps, seed,
//!   epoch, step, eval_return, rollout_return, param_noise_stddev, wall_s, steps_per_s`;
//! - the same rows as one Parquet file, [`REFERENCE_FILE`], which ships with the project
//!   ([`FlatTable`] converts; [`reference_path`] finds it), so that `--compare original` needs
//!   nothing beside the repository.
//!
//! Fork architecture names (`none`, `balanced`, ...) map to ours through [`Arch::from_id`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::arch::Arch;
use crate::env::Robot;
use crate::store::manifest::{CodeVersion, now_rfc3339};
use crate::store::{ExternalEpoch, ExternalRun, ExternalSource, external::EXTERNAL_FORMAT};

/// The name of the original runs' external source in the store.
pub const ORIGINAL_SOURCE: &str = "original";
/// The noise of every run in the flat extraction (it holds only those).
pub const ADAPTIVE_PARAM_NOISE: &str = "adaptive-param_0.2";

/// Why an import failed: always with the file (and line) concerned.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A file or folder cannot be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file's content is not in the expected format.
    #[error("{}: {problem}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong (with the line when known).
        problem: String,
    },
    /// A Parquet file cannot be read or written.
    #[error("{}: parquet: {source}", path.display())]
    Parquet {
        /// The file.
        path: PathBuf,
        /// Polars' error.
        source: polars::error::PolarsError,
    },
    /// Writing a file failed (the store's atomic write names it).
    #[error(transparent)]
    Write(#[from] crate::store::StoreError),
}

/// What an import read: the runs, and the inputs that held nothing.
#[derive(Debug)]
pub struct Imported {
    /// Runs, sorted by env, budget, train steps, arch, seed.
    pub runs: Vec<ExternalRun>,
    /// Empty inputs, with why (the original has 12 empty run directories).
    pub skipped: Vec<String>,
    /// BLAKE3 of every byte read, in order.
    pub input_blake3: String,
}

impl Imported {
    /// The `source.json` for these runs, read from `from`.
    pub fn source(&self, from: &Path) -> ExternalSource {
        ExternalSource {
            format: EXTERNAL_FORMAT,
            name: ORIGINAL_SOURCE.into(),
            description: "runs of the original authors (github.com/jejay/baselines, results/), \
                          OpenAI Baselines DDPG fork, MIT licence"
                .into(),
            imported_from: from.display().to_string(),
            input_blake3: self.input_blake3.clone(),
            imported: now_rfc3339(),
            runs: self.runs.len(),
            epochs: self.runs.iter().map(|r| r.epochs.len()).sum(),
            skipped: self.skipped.clone(),
            code: CodeVersion::current(),
        }
    }
}

/// A run directory's signature, parsed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Signature {
    /// The robot.
    pub env: Robot,
    /// `timesteps_`.
    pub budget_steps: u64,
    /// `trainsteps_`.
    pub train_steps: u32,
    /// `noise_` (e.g. `adaptive-param_0.2`).
    pub noise: String,
    /// `sharing_`, mapped to ours.
    pub arch: Arch,
    /// `seed_`, if the name has it.
    pub seed_index: Option<u32>,
}

impl Signature {
    /// Parses `Ant-v2__timesteps_1000000__simsteps_50__trainsteps_25__noise_adaptive-param_0.2__sharing_balanced[__seed_3]`.
    pub fn parse(name: &str) -> Result<Signature, String> {
        let mut parts = name.split("__");
        let env_s = parts.next().unwrap_or_default();
        let env = Robot::from_id(env_s).ok_or_else(|| format!("unknown env `{env_s}`"))?;
        let mut kv = BTreeMap::new();
        for p in parts {
            let (k, v) = p
                .split_once('_')
                .ok_or_else(|| format!("part `{p}` is not key_value"))?;
            kv.insert(k, v);
        }
        let get = |k: &str| kv.get(k).copied().ok_or_else(|| format!("no `{k}_` part"));
        let num = |k: &str| -> Result<u64, String> {
            let v = get(k)?;
            v.parse().map_err(|_| format!("`{k}_{v}`: not a number"))
        };
        let sharing = get("sharing")?;
        Ok(Signature {
            env,
            budget_steps: num("timesteps")?,
            train_steps: num("trainsteps")? as u32,
            noise: get("noise")?.to_string(),
            arch: Arch::from_id(sharing)
                .ok_or_else(|| format!("unknown sharing name `{sharing}`"))?,
            seed_index: kv
                .get("seed")
                .map(|s| s.parse())
                .transpose()
                .map_err(|_| format!("`seed_{}`: not a number", kv.get("seed").unwrap_or(&"")))?,
        })
    }

    /// The directory name of seed `i` of this signature.
    pub fn run_name(&self, seed_index: u32) -> String {
        format!(
            "{}__timesteps_{}__simsteps_50__trainsteps_{}__noise_{}__sharing_{}__seed_{seed_index}",
            self.env.id(),
            self.budget_steps,
            self.train_steps,
            self.noise,
            self.arch.fork_name()
        )
    }
}

/// Reads `path`: a folder tree of run directories, the flat CSV, or its Parquet form (a
/// `.parquet` file).
pub fn import_path(path: &Path) -> Result<Imported, ImportError> {
    let meta = std::fs::metadata(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut imported = if meta.is_dir() {
        import_tree(path)?
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"))
    {
        import_reference_parquet(path)?
    } else {
        import_flat_csv(path)?
    };
    imported.runs.sort_by(|a, b| {
        (
            a.env,
            a.budget_steps,
            a.train_steps,
            a.arch,
            a.seed_index,
            &a.noise,
        )
            .cmp(&(
                b.env,
                b.budget_steps,
                b.train_steps,
                b.arch,
                b.seed_index,
                &b.noise,
            ))
    });
    Ok(imported)
}

fn parse_f64(s: &str) -> Result<f64, String> {
    let t = s.trim();
    if t.is_empty() || t.eq_ignore_ascii_case("nan") {
        return Ok(f64::NAN);
    }
    t.parse().map_err(|_| format!("`{t}` is not a number"))
}

fn parse_u64(s: &str) -> Result<u64, String> {
    let t = s.trim();
    // Loggers sometimes write whole numbers as floats ("1000.0").
    t.parse::<u64>().or_else(|_| match t.parse::<f64>() {
        Ok(v) if v >= 0.0 && v.fract() == 0.0 && v < 2f64.powi(53) => Ok(v as u64),
        _ => Err(format!("`{t}` is not a whole number")),
    })
}

struct Columns<'a> {
    path: &'a Path,
    header: Vec<String>,
}

impl Columns<'_> {
    fn index(&self, name: &str) -> Result<usize, ImportError> {
        self.header
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| ImportError::Format {
                path: self.path.to_path_buf(),
                problem: format!("no column `{name}` (header: {})", self.header.join(",")),
            })
    }
}

fn read_bytes(path: &Path, hasher: &mut blake3::Hasher) -> Result<Vec<u8>, ImportError> {
    let bytes = std::fs::read(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    hasher.update(&bytes);
    Ok(bytes)
}

fn csv_records<'p>(
    path: &'p Path,
    bytes: &[u8],
) -> Result<(Columns<'p>, Vec<csv::StringRecord>), ImportError> {
    let fmt = |problem: String| ImportError::Format {
        path: path.to_path_buf(),
        problem,
    };
    let mut rdr = csv::ReaderBuilder::new().flexible(false).from_reader(bytes);
    let header = rdr
        .headers()
        .map_err(|e| fmt(e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    let rows = rdr
        .records()
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| fmt(e.to_string()))?;
    Ok((Columns { path, header }, rows))
}

/// The flat extraction's columns, in order, as `original-runs.csv` names them. The shipped
/// [`REFERENCE_FILE`] has the same columns in the same order.
pub const FLAT_COLUMNS: [&str; 12] = [
    "env",
    "arch",
    "timesteps_budget",
    "train_steps",
    "seed",
    "epoch",
    "step",
    "eval_return",
    "rollout_return",
    "param_noise_stddev",
    "wall_s",
    "steps_per_s",
];

/// The shipped copy of the flat extraction, relative to the repository root.
pub const REFERENCE_FILE: &str = "reference/original-runs.parquet";
/// Names another copy of [`REFERENCE_FILE`] (for a binary run away from its repository).
pub const REFERENCE_ENV: &str = "WSRL_REFERENCE";

/// Where the shipped original runs are read from: `$WSRL_REFERENCE` when set; else the
/// [`REFERENCE_FILE`] of the repository this binary was built in, when it is there; else
/// [`REFERENCE_FILE`] below the current directory.
pub fn reference_path() -> PathBuf {
    if let Some(p) = std::env::var_os(REFERENCE_ENV).filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join(REFERENCE_FILE);
    if built.is_file() {
        built
    } else {
        PathBuf::from(REFERENCE_FILE)
    }
}

/// The flat extraction column by column, exactly as `original-runs.csv` holds it (every row,
/// in its order): strings as strings, whole numbers as integers, and each float the `f64` that
/// Rust's correctly rounded parser makes of its 4-significant-digit decimal.
#[derive(Clone, Debug, Default)]
pub struct FlatTable {
    /// `env` (`Ant`, ...).
    pub env: Vec<String>,
    /// `arch`, as the CSV names it.
    pub arch: Vec<String>,
    /// `timesteps_budget`.
    pub timesteps_budget: Vec<u64>,
    /// `train_steps`.
    pub train_steps: Vec<u32>,
    /// `seed` (the seed index).
    pub seed: Vec<u32>,
    /// `epoch`, 1-based.
    pub epoch: Vec<u32>,
    /// `step`.
    pub step: Vec<u64>,
    /// `eval_return`.
    pub eval_return: Vec<f64>,
    /// `rollout_return`.
    pub rollout_return: Vec<f64>,
    /// `param_noise_stddev`.
    pub param_noise_stddev: Vec<f64>,
    /// `wall_s`.
    pub wall_s: Vec<f64>,
    /// `steps_per_s`.
    pub steps_per_s: Vec<f64>,
}

fn parquet_err(path: &Path) -> impl Fn(polars::error::PolarsError) -> ImportError + '_ {
    move |source| ImportError::Parquet {
        path: path.to_path_buf(),
        source,
    }
}

impl FlatTable {
    /// Rows.
    pub fn len(&self) -> usize {
        self.env.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.env.is_empty()
    }

    /// Reads `original-runs.csv`; also returns the BLAKE3 of its bytes.
    pub fn read_csv(path: &Path) -> Result<(FlatTable, String), ImportError> {
        let mut hasher = blake3::Hasher::new();
        let bytes = read_bytes(path, &mut hasher)?;
        let (cols, rows) = csv_records(path, &bytes)?;
        let idx: Vec<usize> = FLAT_COLUMNS
            .iter()
            .map(|c| cols.index(c))
            .collect::<Result<_, _>>()?;
        let mut t = FlatTable::default();
        for (i, row) in rows.iter().enumerate() {
            let line = i + 2;
            let bad = |problem: String| ImportError::Format {
                path: path.to_path_buf(),
                problem: format!("line {line}: {problem}"),
            };
            let f = |k: usize| row.get(idx[k]).unwrap_or_default();
            let u32_of = |k: usize| -> Result<u32, ImportError> {
                let v = parse_u64(f(k)).map_err(bad)?;
                u32::try_from(v)
                    .map_err(|_| bad(format!("`{}`: {v} is too large", FLAT_COLUMNS[k])))
            };
            t.env.push(f(0).trim().to_string());
            t.arch.push(f(1).trim().to_string());
            t.timesteps_budget.push(parse_u64(f(2)).map_err(bad)?);
            t.train_steps.push(u32_of(3)?);
            t.seed.push(u32_of(4)?);
            t.epoch.push(u32_of(5)?);
            t.step.push(parse_u64(f(6)).map_err(bad)?);
            t.eval_return.push(parse_f64(f(7)).map_err(bad)?);
            t.rollout_return.push(parse_f64(f(8)).map_err(bad)?);
            t.param_noise_stddev.push(parse_f64(f(9)).map_err(bad)?);
            t.wall_s.push(parse_f64(f(10)).map_err(bad)?);
            t.steps_per_s.push(parse_f64(f(11)).map_err(bad)?);
        }
        Ok((t, hasher.finalize().to_hex().to_string()))
    }

    /// Reads the Parquet form ([`FlatTable::write_parquet`]); also returns the BLAKE3 of its
    /// bytes.
    pub fn read_parquet(path: &Path) -> Result<(FlatTable, String), ImportError> {
        let mut hasher = blake3::Hasher::new();
        let bytes = read_bytes(path, &mut hasher)?;
        let df = ParquetReader::new(std::io::Cursor::new(bytes))
            .finish()
            .map_err(parquet_err(path))?;
        let names: Vec<&str> = df.get_column_names().iter().map(|n| n.as_str()).collect();
        if names != FLAT_COLUMNS {
            return Err(ImportError::Format {
                path: path.to_path_buf(),
                problem: format!(
                    "columns are [{}], not [{}]",
                    names.join(", "),
                    FLAT_COLUMNS.join(", ")
                ),
            });
        }
        let bad = |problem: String| ImportError::Format {
            path: path.to_path_buf(),
            problem,
        };
        let t = FlatTable {
            env: frame_strs(&df, "env").map_err(bad)?,
            arch: frame_strs(&df, "arch").map_err(bad)?,
            timesteps_budget: frame_ints(&df, "timesteps_budget", DataType::UInt64, |c| {
                c.u64().map(|ca| ca.iter().collect())
            })
            .map_err(bad)?,
            train_steps: frame_ints(&df, "train_steps", DataType::UInt32, |c| {
                c.u32().map(|ca| ca.iter().collect())
            })
            .map_err(bad)?,
            seed: frame_ints(&df, "seed", DataType::UInt32, |c| {
                c.u32().map(|ca| ca.iter().collect())
            })
            .map_err(bad)?,
            epoch: frame_ints(&df, "epoch", DataType::UInt32, |c| {
                c.u32().map(|ca| ca.iter().collect())
            })
            .map_err(bad)?,
            step: frame_ints(&df, "step", DataType::UInt64, |c| {
                c.u64().map(|ca| ca.iter().collect())
            })
            .map_err(bad)?,
            eval_return: frame_f64s(&df, "eval_return").map_err(bad)?,
            rollout_return: frame_f64s(&df, "rollout_return").map_err(bad)?,
            param_noise_stddev: frame_f64s(&df, "param_noise_stddev").map_err(bad)?,
            wall_s: frame_f64s(&df, "wall_s").map_err(bad)?,
            steps_per_s: frame_f64s(&df, "steps_per_s").map_err(bad)?,
        };
        Ok((t, hasher.finalize().to_hex().to_string()))
    }

    /// The rows as a frame with the [`FLAT_COLUMNS`]: `env`, `arch` strings; `timesteps_budget`,
    /// `step` u64; `train_steps`, `seed`, `epoch` u32; the rest f64.
    pub fn frame(&self) -> PolarsResult<DataFrame> {
        DataFrame::new(
            self.len(),
            vec![
                Column::new("env".into(), &self.env),
                Column::new("arch".into(), &self.arch),
                Column::new("timesteps_budget".into(), &self.timesteps_budget),
                Column::new("train_steps".into(), &self.train_steps),
                Column::new("seed".into(), &self.seed),
                Column::new("epoch".into(), &self.epoch),
                Column::new("step".into(), &self.step),
                Column::new("eval_return".into(), &self.eval_return),
                Column::new("rollout_return".into(), &self.rollout_return),
                Column::new("param_noise_stddev".into(), &self.param_noise_stddev),
                Column::new("wall_s".into(), &self.wall_s),
                Column::new("steps_per_s".into(), &self.steps_per_s),
            ],
        )
    }

    /// Writes the rows to `path` atomically as one compact Parquet file
    /// ([`crate::store::external::write_compact_parquet`]).
    pub fn write_parquet(&self, path: &Path) -> Result<(), ImportError> {
        let mut df = self.frame().map_err(parquet_err(path))?;
        crate::store::external::write_compact_parquet(path, &mut df)?;
        Ok(())
    }

    /// The first place where `other` differs from `self` (row and column), comparing floats
    /// bit for bit; `None` when they are the same table.
    pub fn first_difference(&self, other: &FlatTable) -> Option<String> {
        if self.len() != other.len() {
            return Some(format!("{} rows against {}", self.len(), other.len()));
        }
        fn diff<T: PartialEq + std::fmt::Debug>(name: &str, a: &[T], b: &[T]) -> Option<String> {
            let i = a.iter().zip(b).position(|(x, y)| x != y)?;
            Some(format!(
                "row {}, column `{name}`: {:?} against {:?}",
                i + 1,
                a[i],
                b[i]
            ))
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        diff("env", &self.env, &other.env)
            .or_else(|| diff("arch", &self.arch, &other.arch))
            .or_else(|| {
                diff(
                    "timesteps_budget",
                    &self.timesteps_budget,
                    &other.timesteps_budget,
                )
            })
            .or_else(|| diff("train_steps", &self.train_steps, &other.train_steps))
            .or_else(|| diff("seed", &self.seed, &other.seed))
            .or_else(|| diff("epoch", &self.epoch, &other.epoch))
            .or_else(|| diff("step", &self.step, &other.step))
            .or_else(|| {
                [
                    ("eval_return", &self.eval_return, &other.eval_return),
                    (
                        "rollout_return",
                        &self.rollout_return,
                        &other.rollout_return,
                    ),
                    (
                        "param_noise_stddev",
                        &self.param_noise_stddev,
                        &other.param_noise_stddev,
                    ),
                    ("wall_s", &self.wall_s, &other.wall_s),
                    ("steps_per_s", &self.steps_per_s, &other.steps_per_s),
                ]
                .into_iter()
                .find_map(|(n, a, b)| diff(&format!("{n} (f64 bits)"), &bits(a), &bits(b)))
            })
    }

    /// The rows grouped into runs (in order of first appearance); `row` names row `i` in
    /// errors (a CSV line, a Parquet row).
    pub fn runs(
        &self,
        path: &Path,
        row: impl Fn(usize) -> String,
    ) -> Result<Vec<ExternalRun>, ImportError> {
        let mut runs: Vec<ExternalRun> = Vec::new();
        let mut by_name: BTreeMap<String, usize> = BTreeMap::new();
        for i in 0..self.len() {
            let bad = |problem: String| ImportError::Format {
                path: path.to_path_buf(),
                problem: format!("{}: {problem}", row(i)),
            };
            let env = Robot::from_id(&self.env[i])
                .ok_or_else(|| bad(format!("unknown env `{}`", self.env[i])))?;
            let arch = Arch::from_id(&self.arch[i])
                .ok_or_else(|| bad(format!("unknown arch `{}`", self.arch[i])))?;
            let (budget_steps, train_steps, seed_index) =
                (self.timesteps_budget[i], self.train_steps[i], self.seed[i]);
            let sig = Signature {
                env,
                budget_steps,
                train_steps,
                noise: ADAPTIVE_PARAM_NOISE.into(),
                arch,
                seed_index: Some(seed_index),
            };
            let name = sig.run_name(seed_index);
            let k = *by_name.entry(name.clone()).or_insert_with(|| {
                runs.push(ExternalRun {
                    run: name,
                    env,
                    arch,
                    budget_steps,
                    train_steps,
                    noise: ADAPTIVE_PARAM_NOISE.into(),
                    seed_index,
                    epochs: Vec::new(),
                });
                runs.len() - 1
            });
            let epoch = ExternalEpoch {
                epoch: self.epoch[i],
                step: self.step[i],
                eval_return: self.eval_return[i],
                rollout_return: self.rollout_return[i],
                param_noise_sigma: self.param_noise_stddev[i],
                wall_s: self.wall_s[i],
            };
            push_epoch(&mut runs[k], epoch).map_err(bad)?;
        }
        Ok(runs)
    }
}

fn frame_column<'a>(df: &'a DataFrame, name: &str, dtype: &DataType) -> Result<&'a Column, String> {
    let c = df.column(name).map_err(|_| format!("no column `{name}`"))?;
    if c.dtype() != dtype {
        return Err(format!("column `{name}` is {}, not {dtype}", c.dtype()));
    }
    if c.null_count() > 0 {
        return Err(format!("column `{name}` has {} nulls", c.null_count()));
    }
    Ok(c)
}

fn frame_strs(df: &DataFrame, name: &str) -> Result<Vec<String>, String> {
    let c = frame_column(df, name, &DataType::String)?;
    let ca = c.str().map_err(|e| e.to_string())?;
    Ok(ca
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

fn frame_ints<T: Default>(
    df: &DataFrame,
    name: &str,
    dtype: DataType,
    get: impl Fn(&Column) -> PolarsResult<Vec<Option<T>>>,
) -> Result<Vec<T>, String> {
    let c = frame_column(df, name, &dtype)?;
    let v = get(c).map_err(|e| e.to_string())?;
    Ok(v.into_iter().map(Option::unwrap_or_default).collect())
}

fn frame_f64s(df: &DataFrame, name: &str) -> Result<Vec<f64>, String> {
    let c = frame_column(df, name, &DataType::Float64)?;
    let ca = c.f64().map_err(|e| e.to_string())?;
    Ok(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// Reads the flat `original-runs.csv`.
pub fn import_flat_csv(path: &Path) -> Result<Imported, ImportError> {
    let (table, input_blake3) = FlatTable::read_csv(path)?;
    Ok(Imported {
        runs: table.runs(path, |i| format!("line {}", i + 2))?,
        skipped: Vec::new(),
        input_blake3,
    })
}

/// Reads the shipped Parquet form of the flat extraction ([`REFERENCE_FILE`]); the runs are
/// the very ones [`import_flat_csv`] reads from the CSV it was made from.
pub fn import_reference_parquet(path: &Path) -> Result<Imported, ImportError> {
    let (table, input_blake3) = FlatTable::read_parquet(path)?;
    Ok(Imported {
        runs: table.runs(path, |i| format!("row {}", i + 1))?,
        skipped: Vec::new(),
        input_blake3,
    })
}

fn push_epoch(run: &mut ExternalRun, e: ExternalEpoch) -> Result<(), String> {
    if let Some(last) = run.epochs.last()
        && e.epoch <= last.epoch
    {
        return Err(format!(
            "run {}: epoch {} after epoch {}",
            run.run, e.epoch, last.epoch
        ));
    }
    run.epochs.push(e);
    Ok(())
}

fn find_progress_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), ImportError> {
    let io = |source| ImportError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()
        .map_err(io)?;
    entries.sort();
    for p in entries {
        if p.is_dir() {
            find_progress_files(&p, out)?;
        } else if p.file_name().is_some_and(|n| n == "progress.csv") {
            out.push(p);
        }
    }
    Ok(())
}

/// Reads a folder tree of `<signature>__seed_<i>/progress.csv` run directories.
pub fn import_tree(root: &Path) -> Result<Imported, ImportError> {
    let mut files = Vec::new();
    find_progress_files(root, &mut files)?;
    if files.is_empty() {
        return Err(ImportError::Format {
            path: root.to_path_buf(),
            problem: "no `<signature>__seed_<i>/progress.csv` below this folder".into(),
        });
    }
    let mut hasher = blake3::Hasher::new();
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    for file in files {
        let dir_name = file
            .parent()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let sig = Signature::parse(&dir_name).map_err(|p| ImportError::Format {
            path: file.clone(),
            problem: format!("run directory `{dir_name}`: {p}"),
        })?;
        let seed_index = sig.seed_index.ok_or_else(|| ImportError::Format {
            path: file.clone(),
            problem: format!("run directory `{dir_name}` has no `__seed_<i>` part"),
        })?;
        let bytes = read_bytes(&file, &mut hasher)?;
        if bytes.iter().all(u8::is_ascii_whitespace) {
            skipped.push(format!("{dir_name}: empty progress.csv"));
            continue;
        }
        let (cols, rows) = csv_records(&file, &bytes)?;
        let idx: Vec<usize> = [
            "total/epochs",
            "total/steps",
            "eval/return",
            "rollout/return",
            "param_noise_stddev",
            "total/duration",
        ]
        .iter()
        .map(|c| cols.index(c))
        .collect::<Result<_, _>>()?;
        let mut run = ExternalRun {
            run: dir_name.clone(),
            env: sig.env,
            arch: sig.arch,
            budget_steps: sig.budget_steps,
            train_steps: sig.train_steps,
            noise: sig.noise.clone(),
            seed_index,
            epochs: Vec::with_capacity(rows.len()),
        };
        for (i, row) in rows.iter().enumerate() {
            let line = i + 2;
            let bad = |problem: String| ImportError::Format {
                path: file.clone(),
                problem: format!("line {line}: {problem}"),
            };
            let f = |k: usize| row.get(idx[k]).unwrap_or_default();
            let e = ExternalEpoch {
                epoch: parse_u64(f(0)).map_err(bad)? as u32,
                step: parse_u64(f(1)).map_err(bad)?,
                eval_return: parse_f64(f(2)).map_err(bad)?,
                rollout_return: parse_f64(f(3)).map_err(bad)?,
                param_noise_sigma: parse_f64(f(4)).map_err(bad)?,
                wall_s: parse_f64(f(5)).map_err(bad)?,
            };
            push_epoch(&mut run, e).map_err(bad)?;
        }
        if run.epochs.is_empty() {
            skipped.push(format!("{dir_name}: progress.csv has a header but no rows"));
            continue;
        }
        runs.push(run);
    }
    Ok(Imported {
        runs,
        skipped,
        input_blake3: hasher.finalize().to_hex().to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signatures_parse_and_round_trip() {
        let s = Signature::parse(
            "Ant-v2__timesteps_1000000__simsteps_50__trainsteps_25__noise_adaptive-param_0.2__sharing_balanced__seed_3",
        )
        .unwrap();
        assert_eq!(s.env, Robot::ANT);
        assert_eq!(s.arch, Arch::COMMANDER2_CONTROLLER2);
        assert_eq!((s.budget_steps, s.train_steps), (1_000_000, 25));
        assert_eq!(s.noise, "adaptive-param_0.2");
        assert_eq!(s.seed_index, Some(3));
        assert_eq!(
            s.run_name(3),
            "Ant-v2__timesteps_1000000__simsteps_50__trainsteps_25__noise_adaptive-param_0.2__sharing_balanced__seed_3"
        );
        assert!(Signature::parse("Ant-v2__timesteps_x__sharing_none").is_err());
        assert!(Signature::parse("Pong-v2__sharing_none").is_err());
    }

    const FLAT: &str = "env,arch,timesteps_budget,train_steps,seed,epoch,step,eval_return,rollout_return,param_noise_stddev,wall_s,steps_per_s\n\
        Ant,commander2-controller2,1000000,25,0,1,1000,-991.3,-79.74,0.1672,16.77,59.64\n\
        Ant,commander2-controller2,1000000,25,0,2,2000,-850.7,-105.7,0.137,33.07,60.47\n\
        Humanoid,mirrored-deep,3000000,25,9,1,1000,0.0001234,-0,0.2,123400,8.104\n";

    #[test]
    fn the_flat_csv_and_its_parquet_form_give_the_same_rows_and_runs() {
        let d = tempfile::tempdir().unwrap();
        let csv = d.path().join("runs.csv");
        std::fs::write(&csv, FLAT).unwrap();
        let out = d.path().join("sub/runs.parquet");
        let (t, _) = FlatTable::read_csv(&csv).unwrap();
        t.write_parquet(&out).unwrap();
        let (back, _) = FlatTable::read_parquet(&out).unwrap();
        assert_eq!(t.first_difference(&back), None);
        assert_eq!(back.eval_return[2].to_bits(), 0.0001234f64.to_bits());
        assert_eq!(back.rollout_return[2].to_bits(), (-0.0f64).to_bits());
        assert_eq!(back.steps_per_s[1], 60.47);
        let (a, b) = (import_path(&csv).unwrap(), import_path(&out).unwrap());
        assert_eq!(a.runs, b.runs);
        assert_eq!(a.runs.len(), 2);
        assert_eq!(a.runs[0].arch, Arch::COMMANDER2_CONTROLLER2);
        assert_eq!(
            a.runs[1].run,
            "Humanoid-v2__timesteps_3000000__simsteps_50__trainsteps_25__noise_adaptive-param_0.2__sharing_fullmirrored__seed_9"
        );
        // The same rows always make the same bytes.
        let again = d.path().join("again.parquet");
        back.write_parquet(&again).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
        // One differing bit is found.
        let mut c = back.clone();
        c.wall_s[1] = f64::from_bits(c.wall_s[1].to_bits() + 1);
        let diff = t.first_difference(&c).unwrap();
        assert!(
            diff.starts_with("row 2, column `wall_s (f64 bits)`"),
            "{diff}"
        );
    }

    #[test]
    fn flat_errors_name_the_file_and_line_or_row() {
        let d = tempfile::tempdir().unwrap();
        let csv = d.path().join("bad.csv");
        std::fs::write(&csv, FLAT.replace("-850.7", "x")).unwrap();
        let e = import_flat_csv(&csv).unwrap_err().to_string();
        assert!(e.contains("bad.csv: line 3: `x` is not a number"), "{e}");
        std::fs::write(
            &csv,
            FLAT.replace("Humanoid,mirrored-deep", "Humanoid,wide"),
        )
        .unwrap();
        let e = import_flat_csv(&csv).unwrap_err().to_string();
        assert!(e.contains("bad.csv: line 4: unknown arch `wide`"), "{e}");
        let e = FlatTable::read_csv(&d.path().join("none.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.csv"), "{e}");
        // A Parquet file with other columns (a store's external records, say) is refused.
        let pq = d.path().join("other.parquet");
        let mut df = DataFrame::new(1, vec![Column::new("env".into(), ["Ant"])]).unwrap();
        crate::store::external::write_compact_parquet(&pq, &mut df).unwrap();
        let e = import_reference_parquet(&pq).unwrap_err().to_string();
        assert!(
            e.contains("other.parquet: columns are [env], not [env, arch,"),
            "{e}"
        );
    }

    #[test]
    fn numbers_accept_plain_and_float_spellings() {
        assert_eq!(parse_u64("1000").unwrap(), 1000);
        assert_eq!(parse_u64("1000.0").unwrap(), 1000);
        assert!(parse_u64("1.5").is_err());
        assert!(parse_f64("").unwrap().is_nan());
        assert_eq!(parse_f64("-1.063e3").unwrap(), -1063.0);
    }
}
