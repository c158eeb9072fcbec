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
//! Fork architecture names (`none`, `balanced`, ...) map to ours through
//! [`crate::arch::Arch::from_id`].
//!
//! Here: what every format shares (errors, parsing, the import's digest); the run directory
//! tree in `tree`, the flat table (CSV and Parquet) in `flat`.

use std::path::{Path, PathBuf};

use crate::store::manifest::{CodeVersion, now_rfc3339};
use crate::store::{ExternalEpoch, ExternalRun, ExternalSource, external::EXTERNAL_FORMAT};

mod flat;
mod tree;

pub use flat::{
    FLAT_COLUMNS, FlatTable, REFERENCE_ENV, REFERENCE_FILE, import_flat_csv,
    import_reference_parquet, reference_path,
};
pub use tree::{Signature, import_tree};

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

/// A float as the loggers write it (`nan` or an empty field: NaN).
pub(super) fn parse_f64(s: &str) -> Result<f64, String> {
    let t = s.trim();
    if t.is_empty() || t.eq_ignore_ascii_case("nan") {
        return Ok(f64::NAN);
    }
    t.parse().map_err(|_| format!("`{t}` is not a number"))
}

pub(super) fn parse_u64(s: &str) -> Result<u64, String> {
    let t = s.trim();
    // Loggers sometimes write whole numbers as floats ("1000.0").
    t.parse::<u64>().or_else(|_| match t.parse::<f64>() {
        Ok(v) if v >= 0.0 && v.fract() == 0.0 && v < 2f64.powi(53) => Ok(v as u64),
        _ => Err(format!("`{t}` is not a whole number")),
    })
}

/// A CSV file's header, to find columns by name with an error naming the file.
pub(super) struct Columns<'a> {
    path: &'a Path,
    header: Vec<String>,
}

impl Columns<'_> {
    pub(super) fn index(&self, name: &str) -> Result<usize, ImportError> {
        self.header
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| ImportError::Format {
                path: self.path.to_path_buf(),
                problem: format!("no column `{name}` (header: {})", self.header.join(",")),
            })
    }
}

/// The bytes of `path`, added to the import's digest.
pub(super) fn read_bytes(path: &Path, hasher: &mut blake3::Hasher) -> Result<Vec<u8>, ImportError> {
    let bytes = std::fs::read(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    hasher.update(&bytes);
    Ok(bytes)
}

/// The header and rows of the CSV `bytes` read from `path`.
pub(super) fn csv_records<'p>(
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

/// Appends `e` to `run`, refusing an epoch that does not come after the last.
pub(super) fn push_epoch(run: &mut ExternalRun, e: ExternalEpoch) -> Result<(), String> {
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

#[cfg(test)]
mod tests {
    use polars::prelude::*;

    use super::*;
    use crate::arch::Arch;
    use crate::env::Robot;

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
