//! The original authors' run directories as OpenAI Baselines wrote them:
//! `<signature>__seed_<i>/progress.csv`, the signature naming robot, budget, train steps,
//! noise and sharing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{ImportError, Imported, csv_records, parse_f64, parse_u64, push_epoch, read_bytes};
use crate::arch::Arch;
use crate::env::Robot;
use crate::store::{ExternalEpoch, ExternalRun};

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
