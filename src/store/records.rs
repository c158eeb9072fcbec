//! `records.parquet`: one row per epoch: the common columns of [`EpochRecord`], named as its
//! fields, then one column per diagnostic any algorithm declares ([`Algorithm::diagnostics`],
//! NaN in a run of another algorithm), then `wall_s`. NaN is stored as NaN (not null); a null
//! read back in a float column becomes NaN, anywhere else it is an error. A diagnostic added
//! after results were published ([`Since::Later`]) may be absent from a file: it reads as
//! NaN, "not kept".

use std::fs::File;
use std::path::Path;

use polars::prelude::*;

use super::atomic;
use super::error::{StoreError, io};
use crate::run::{Diagnostics, EpochRecord, Since};
use crate::spec::Algorithm;

/// The columns every algorithm has, in file order before the diagnostics; `wall_s` is last.
pub const COMMON_COLUMNS: [&str; 10] = [
    "epoch",
    "step",
    "eval_return",
    "eval_returns",
    "eval_lengths",
    "rollout_return",
    "rollout_episodes",
    "actor_loss",
    "critic_loss",
    "q_mean",
];

/// Every column, in file order: [`COMMON_COLUMNS`], each algorithm's diagnostics, `wall_s`.
pub fn columns() -> Vec<&'static str> {
    COMMON_COLUMNS
        .into_iter()
        .chain(Algorithm::diagnostics().map(|d| d.name))
        .chain(["wall_s"])
        .collect()
}

fn f64_col(name: &str, records: &[EpochRecord], f: impl Fn(&EpochRecord) -> f64) -> Column {
    Column::new(name.into(), records.iter().map(f).collect::<Vec<f64>>())
}

/// The records as a DataFrame with the [`columns`] schema.
pub fn records_frame(records: &[EpochRecord]) -> PolarsResult<DataFrame> {
    let n = records.len();
    let mut returns = ListPrimitiveChunkedBuilder::<Float64Type>::new(
        "eval_returns".into(),
        n,
        n * 5,
        DataType::Float64,
    );
    let mut lengths = ListPrimitiveChunkedBuilder::<UInt32Type>::new(
        "eval_lengths".into(),
        n,
        n * 5,
        DataType::UInt32,
    );
    for r in records {
        returns.append_slice(&r.eval_returns);
        lengths.append_slice(&r.eval_lengths);
    }
    let mut columns = vec![
        Column::new(
            "epoch".into(),
            records.iter().map(|r| r.epoch).collect::<Vec<u32>>(),
        ),
        Column::new(
            "step".into(),
            records.iter().map(|r| r.step).collect::<Vec<u64>>(),
        ),
        f64_col("eval_return", records, |r| r.eval_return),
        returns.finish().into_column(),
        lengths.finish().into_column(),
        f64_col("rollout_return", records, |r| r.rollout_return),
        Column::new(
            "rollout_episodes".into(),
            records
                .iter()
                .map(|r| r.rollout_episodes)
                .collect::<Vec<u32>>(),
        ),
        f64_col("actor_loss", records, |r| r.actor_loss),
        f64_col("critic_loss", records, |r| r.critic_loss),
        f64_col("q_mean", records, |r| r.q_mean),
    ];
    for d in Algorithm::diagnostics() {
        columns.push(f64_col(d.name, records, |r| r.diagnostic(d.name)));
    }
    columns.push(f64_col("wall_s", records, |r| r.wall_s));
    DataFrame::new(n, columns)
}

/// Writes `records` to `path` atomically.
pub(crate) fn write_records(path: &Path, records: &[EpochRecord]) -> Result<(), StoreError> {
    let parquet = |source: PolarsError| StoreError::Parquet {
        path: path.to_path_buf(),
        source,
    };
    let mut df = records_frame(records).map_err(parquet)?;
    atomic::write_with(path, |w| {
        ParquetWriter::new(w)
            .finish(&mut df)
            .map(|_| ())
            .map_err(parquet)
    })
}

/// Reads a records file back.
pub(crate) fn read_records(path: &Path) -> Result<Vec<EpochRecord>, StoreError> {
    let file = File::open(path).map_err(io(path, "open"))?;
    decode(ParquetReader::new(file), path)
}

/// Decodes the bytes of a records file read from `path` (so that what is checked is what is
/// then copied, byte for byte).
pub(crate) fn decode_records(bytes: &[u8], path: &Path) -> Result<Vec<EpochRecord>, StoreError> {
    decode(ParquetReader::new(std::io::Cursor::new(bytes)), path)
}

fn decode<R: polars::io::mmap::MmapBytesReader>(
    reader: ParquetReader<R>,
    path: &Path,
) -> Result<Vec<EpochRecord>, StoreError> {
    let df = reader.finish().map_err(|source| StoreError::Parquet {
        path: path.to_path_buf(),
        source,
    })?;
    frame_records(&df).map_err(|problem| StoreError::Corrupt {
        path: path.to_path_buf(),
        problem,
    })
}

/// The column `name` of `df`, checked to be of `dtype` (shared with the external-runs reader).
pub(super) fn series<'a>(
    df: &'a DataFrame,
    name: &str,
    dtype: &DataType,
) -> Result<&'a Series, String> {
    let c = df.column(name).map_err(|_| format!("no column `{name}`"))?;
    if c.dtype() != dtype {
        return Err(format!(
            "column `{name}` is {}, expected {dtype}",
            c.dtype()
        ));
    }
    Ok(c.as_materialized_series())
}

fn f64s(df: &DataFrame, name: &str) -> Result<Vec<f64>, String> {
    let s = series(df, name, &DataType::Float64)?;
    let ca = s.f64().map_err(|e| e.to_string())?;
    Ok(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// A [`Since::Later`] diagnostic's column: NaN throughout when the file predates it.
fn optional_f64s(df: &DataFrame, name: &str) -> Result<Vec<f64>, String> {
    if df.column(name).is_err() {
        return Ok(vec![f64::NAN; df.height()]);
    }
    f64s(df, name)
}

fn u32s(df: &DataFrame, name: &str) -> Result<Vec<u32>, String> {
    let s = series(df, name, &DataType::UInt32)?;
    let ca = s.u32().map_err(|e| e.to_string())?;
    ca.iter()
        .enumerate()
        .map(|(i, v)| v.ok_or_else(|| format!("null in column `{name}` at row {i}")))
        .collect()
}

fn lists<T>(
    df: &DataFrame,
    name: &str,
    inner: DataType,
    values: impl Fn(&Series) -> Result<Vec<T>, String>,
) -> Result<Vec<Vec<T>>, String> {
    let s = series(df, name, &DataType::List(Box::new(inner)))?;
    let ca = s.list().map_err(|e| e.to_string())?;
    ca.series_iter()
        .enumerate()
        .map(|(i, v)| match v {
            Some(s) => values(&s),
            None => Err(format!("null list in column `{name}` at row {i}")),
        })
        .collect()
}

/// The records of a DataFrame with the [`columns`] schema. A diagnostic's value is kept where
/// it is not NaN (a record's missing value reads as NaN: the same record).
pub fn frame_records(df: &DataFrame) -> Result<Vec<EpochRecord>, String> {
    let epoch = u32s(df, "epoch")?;
    let step = {
        let s = series(df, "step", &DataType::UInt64)?;
        let ca = s.u64().map_err(|e| e.to_string())?;
        ca.iter()
            .enumerate()
            .map(|(i, v)| v.ok_or_else(|| format!("null in column `step` at row {i}")))
            .collect::<Result<Vec<u64>, String>>()?
    };
    let eval_returns = lists(df, "eval_returns", DataType::Float64, |s| {
        Ok(s.f64()
            .map_err(|e| e.to_string())?
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect())
    })?;
    let eval_lengths = lists(df, "eval_lengths", DataType::UInt32, |s| {
        s.u32()
            .map_err(|e| e.to_string())?
            .iter()
            .map(|v| v.ok_or_else(|| "null in column `eval_lengths`".to_string()))
            .collect()
    })?;
    let eval_return = f64s(df, "eval_return")?;
    let rollout_return = f64s(df, "rollout_return")?;
    let rollout_episodes = u32s(df, "rollout_episodes")?;
    let actor_loss = f64s(df, "actor_loss")?;
    let critic_loss = f64s(df, "critic_loss")?;
    let q_mean = f64s(df, "q_mean")?;
    let diagnostics = Algorithm::diagnostics()
        .map(|d| {
            let values = match d.since {
                Since::First => f64s(df, d.name)?,
                Since::Later => optional_f64s(df, d.name)?,
            };
            Ok((d, values))
        })
        .collect::<Result<Vec<_>, String>>()?;
    let wall_s = f64s(df, "wall_s")?;
    let mut out = Vec::with_capacity(df.height());
    let mut returns = eval_returns.into_iter();
    let mut lengths = eval_lengths.into_iter();
    for i in 0..df.height() {
        out.push(EpochRecord {
            epoch: epoch[i],
            step: step[i],
            eval_return: eval_return[i],
            eval_returns: returns.next().unwrap_or_default(),
            eval_lengths: lengths.next().unwrap_or_default(),
            rollout_return: rollout_return[i],
            rollout_episodes: rollout_episodes[i],
            actor_loss: actor_loss[i],
            critic_loss: critic_loss[i],
            q_mean: q_mean[i],
            diagnostics: Diagnostics::new(
                diagnostics
                    .iter()
                    .map(|(d, v)| (*d, v[i]))
                    .filter(|(_, v)| v.to_bits() != f64::NAN.to_bits()),
            ),
            wall_s: wall_s[i],
        });
    }
    Ok(out)
}

/// Whether `prefix` is the first `prefix.len()` records of `of`, result for result (wall time
/// aside): a shorter run of the same cell and seed, or a checkpoint's records under the file's.
pub(crate) fn is_prefix(prefix: &[EpochRecord], of: &[EpochRecord]) -> bool {
    prefix.len() <= of.len() && prefix.iter().zip(of).all(|(a, b)| a.same_result(b))
}

/// Sample records for tests: NaN where the trainer writes it, odd values elsewhere.
#[cfg(test)]
pub(crate) fn sample_records(n: u32) -> Vec<EpochRecord> {
    (1..=n)
        .map(|e| EpochRecord {
            epoch: e,
            step: 1000 * u64::from(e),
            eval_return: -991.25 + f64::from(e),
            eval_returns: (0..5)
                .map(|i| f64::from(e) * 1.5 + f64::from(i) / 3.0)
                .collect(),
            eval_lengths: (0..5).map(|i| 1000 - i * e).collect(),
            rollout_return: if e == 1 {
                f64::NAN
            } else {
                -79.74 * f64::from(e)
            },
            rollout_episodes: e - 1,
            actor_loss: -0.1 * f64::from(e),
            critic_loss: 1e-300,
            q_mean: f64::INFINITY,
            diagnostics: diagnostics(&[
                ("param_noise_sigma", 0.2 / f64::from(e)),
                (
                    "param_noise_distance",
                    if e % 2 == 0 { f64::NAN } else { 0.19 },
                ),
                ("ent_coef", 0.9_f64.powi(e as i32)),
            ]),
            wall_s: 16.77 * f64::from(e),
        })
        .collect()
}

/// Diagnostics by column name, for tests.
#[cfg(test)]
pub(crate) fn diagnostics(values: &[(&str, f64)]) -> Diagnostics {
    Diagnostics::new(values.iter().map(|&(name, v)| {
        let d = Algorithm::diagnostic(name).unwrap_or_else(|| panic!("no diagnostic `{name}`"));
        (d, v)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_the_published_ones_and_the_record_fields() {
        // The columns of every published records file, in order: a change here is a change
        // of the on-disk format.
        assert_eq!(
            columns(),
            [
                "epoch",
                "step",
                "eval_return",
                "eval_returns",
                "eval_lengths",
                "rollout_return",
                "rollout_episodes",
                "actor_loss",
                "critic_loss",
                "q_mean",
                "param_noise_sigma",
                "param_noise_distance",
                "ent_coef",
                "action_std",
                "actor_updates",
                "wall_s",
            ]
        );
        let mut unique = columns();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), columns().len(), "a column named twice");
        // Every record field is a column (the diagnostics: those the record has a value of).
        let r = &sample_records(1)[0];
        let v = serde_json::to_value(r).unwrap();
        assert!(
            v.as_object()
                .unwrap()
                .keys()
                .all(|k| columns().contains(&k.as_str()))
        );
        let df = records_frame(&sample_records(2)).unwrap();
        let names: Vec<&str> = df.get_column_names().iter().map(|s| s.as_str()).collect();
        assert_eq!(names, columns());
    }

    #[test]
    fn parquet_round_trip_is_exact_including_nan() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("records.parquet");
        let records = sample_records(7);
        write_records(&p, &records).unwrap();
        let back = read_records(&p).unwrap();
        assert_eq!(back.len(), records.len());
        for (a, b) in records.iter().zip(&back) {
            assert_eq!(a, b);
        }
        assert!(back[0].rollout_return.is_nan());
        assert!(back[1].diagnostic("param_noise_distance").is_nan());
        assert!(back[0].diagnostic("action_std").is_nan());
    }

    /// Writes any frame as a records file (to make files this release would not write).
    fn write_frame(p: &Path, df: &mut DataFrame) {
        atomic::write_with(p, |w| {
            ParquetWriter::new(w)
                .finish(df)
                .map(|_| ())
                .map_err(|source| StoreError::Parquet {
                    path: p.to_path_buf(),
                    source,
                })
        })
        .unwrap();
    }

    #[test]
    fn a_file_without_the_exploration_columns_reads_them_as_not_kept() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("records.parquet");
        let records = sample_records(3);
        let mut df = records_frame(&records).unwrap();
        let later: Vec<&str> = Algorithm::diagnostics()
            .filter(|d| d.since == Since::Later)
            .map(|d| d.name)
            .collect();
        assert_eq!(later, ["ent_coef", "action_std", "actor_updates"]);
        for c in &later {
            df = df.drop(c).unwrap();
        }
        write_frame(&p, &mut df);
        let back = read_records(&p).unwrap();
        assert!(
            back.iter()
                .all(|r| later.iter().all(|c| r.diagnostic(c).is_nan()))
        );
        // An older file's record still matches the same epoch recomputed by this release.
        assert!(back.iter().zip(&records).all(|(a, b)| a.same_result(b)));
        let alpha = records[0].diagnostic("ent_coef");
        assert!(alpha.is_finite());
        let mut other = records[0].clone();
        other.diagnostics = diagnostics(&[
            (
                "param_noise_sigma",
                records[0].diagnostic("param_noise_sigma"),
            ),
            (
                "param_noise_distance",
                records[0].diagnostic("param_noise_distance"),
            ),
            ("ent_coef", alpha * (1.0 + f64::EPSILON)),
        ]);
        assert!(!records[0].same_result(&other), "a kept alpha is compared");
        // A first-format column cannot be missing.
        let mut df = records_frame(&records).unwrap();
        df = df.drop("param_noise_sigma").unwrap();
        write_frame(&p, &mut df);
        let e = read_records(&p).unwrap_err();
        assert!(
            e.to_string().contains("no column `param_noise_sigma`"),
            "{e}"
        );
    }

    #[test]
    fn empty_records_round_trip() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("records.parquet");
        write_records(&p, &[]).unwrap();
        assert!(read_records(&p).unwrap().is_empty());
    }

    #[test]
    fn empty_eval_lists_round_trip() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("records.parquet");
        let mut r = sample_records(2);
        r[0].eval_returns.clear();
        r[0].eval_lengths.clear();
        write_records(&p, &r).unwrap();
        let back = read_records(&p).unwrap();
        assert!(back[0].eval_returns.is_empty() && back[0].eval_lengths.is_empty());
        assert_eq!(r[1], back[1]);
    }

    #[test]
    fn a_file_that_is_not_parquet_is_an_error_with_its_path() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("records.parquet");
        std::fs::write(&p, b"PAR1 but not really").unwrap();
        let e = read_records(&p).unwrap_err();
        assert!(e.to_string().contains("records.parquet"), "{e}");
    }

    #[test]
    fn a_wrong_column_type_is_reported() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("records.parquet");
        let mut df = polars::df!("epoch" => [1i64, 2]).unwrap();
        write_frame(&p, &mut df);
        let e = read_records(&p).unwrap_err();
        assert!(
            e.to_string()
                .contains("column `epoch` is i64, expected u32"),
            "{e}"
        );
    }
}
