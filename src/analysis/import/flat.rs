//! The flat extraction of the original runs: `original-runs.csv` (one row per run and
//! epoch) and its Parquet form that ships with the project, read column by column into a
//! [`FlatTable`] and from it into runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use super::tree::Signature;
use super::{
    ADAPTIVE_PARAM_NOISE, ImportError, Imported, csv_records, parse_f64, parse_u64, push_epoch,
    read_bytes,
};
use crate::arch::Arch;
use crate::env::Robot;
use crate::store::{ExternalEpoch, ExternalRun};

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
