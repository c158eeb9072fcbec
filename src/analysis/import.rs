//! Reading the original authors' run logs (github.com/jejay/baselines, `results/`) into
//! [`ExternalRun`]s for the store.
//!
//! Two input formats:
//! - a folder tree of OpenAI-baselines run directories,
//!   `<signature>__seed_<i>/progress.csv`, the signature being
//!   `Ant-v2__timesteps_1000000__simsteps_50__trainsteps_25__noise_adaptive-param_0.2__sharing_balanced`;
//!   `progress.csv` has one row per epoch with columns `total/epochs`, `total/steps`,
//!   `eval/return`, `rollout/return`, `param_noise_stddev`, `total/duration` (and more);
//! - the flat extraction `original-runs.csv` (`../shared/reference/README.md`): one row per
//!   (run, epoch) with columns `env, arch, timesteps_budget, train_steps, seed, epoch, step,
//!   eval_return, rollout_return, param_noise_stddev, wall_s, steps_per_s`.
//!
//! Fork architecture names (`none`, `balanced`, ...) map to ours through [`Arch::from_id`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

/// Reads `path`: a folder tree of run directories, or the flat CSV.
pub fn import_path(path: &Path) -> Result<Imported, ImportError> {
    let meta = std::fs::metadata(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut imported = if meta.is_dir() {
        import_tree(path)?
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

/// Reads the flat `original-runs.csv`.
pub fn import_flat_csv(path: &Path) -> Result<Imported, ImportError> {
    let mut hasher = blake3::Hasher::new();
    let bytes = read_bytes(path, &mut hasher)?;
    let (cols, rows) = csv_records(path, &bytes)?;
    let idx: Vec<usize> = [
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
    ]
    .iter()
    .map(|c| cols.index(c))
    .collect::<Result<_, _>>()?;
    let mut runs: Vec<ExternalRun> = Vec::new();
    let mut by_name: BTreeMap<String, usize> = BTreeMap::new();
    for (i, row) in rows.iter().enumerate() {
        let line = i + 2;
        let bad = |problem: String| ImportError::Format {
            path: path.to_path_buf(),
            problem: format!("line {line}: {problem}"),
        };
        let f = |k: usize| row.get(idx[k]).unwrap_or_default();
        let env = Robot::from_id(f(0)).ok_or_else(|| bad(format!("unknown env `{}`", f(0))))?;
        let arch = Arch::from_id(f(1)).ok_or_else(|| bad(format!("unknown arch `{}`", f(1))))?;
        let budget_steps = parse_u64(f(2)).map_err(bad)?;
        let train_steps = parse_u64(f(3)).map_err(bad)? as u32;
        let seed_index = parse_u64(f(4)).map_err(bad)? as u32;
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
            epoch: parse_u64(f(5)).map_err(bad)? as u32,
            step: parse_u64(f(6)).map_err(bad)?,
            eval_return: parse_f64(f(7)).map_err(bad)?,
            rollout_return: parse_f64(f(8)).map_err(bad)?,
            param_noise_sigma: parse_f64(f(9)).map_err(bad)?,
            wall_s: parse_f64(f(10)).map_err(bad)?,
        };
        push_epoch(&mut runs[k], epoch).map_err(bad)?;
    }
    Ok(Imported {
        runs,
        skipped: Vec::new(),
        input_blake3: hasher.finalize().to_hex().to_string(),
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
        assert_eq!(s.env, Robot::Ant);
        assert_eq!(s.arch, Arch::Commander2Controller2);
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

    #[test]
    fn numbers_accept_plain_and_float_spellings() {
        assert_eq!(parse_u64("1000").unwrap(), 1000);
        assert_eq!(parse_u64("1000.0").unwrap(), 1000);
        assert!(parse_u64("1.5").is_err());
        assert!(parse_f64("").unwrap().is_nan());
        assert_eq!(parse_f64("-1.063e3").unwrap(), -1063.0);
    }
}
