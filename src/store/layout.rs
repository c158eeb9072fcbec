//! Where things are under the store root:
//!
//! ```text
//! runs/                                 the root (--store DIR, else $WSRL_STORE, else ./runs)
//!   <12-hex cell hash>/
//!     cell.json                         the resolved cell and its full hash
//!     seed-<i>/
//!       manifest.json                   status, seed, code and host of every session
//!       records.parquet                 one row per epoch (matches the latest checkpoint)
//!       lock                            while a process runs it
//!       checkpoint-<epoch>.bin          the newest two state blobs
//!       replay-<start>-<end>.seg        replay segments the kept checkpoints cover
//!   slurm/<job name>/                   one `wsrl grid submit --slurm` (see submission.rs)
//!     job.sbatch                        the array job script
//!     tasks.tsv                         array task -> cell hash, seed index
//!     submission.json                   job id, time limit, tasks
//!     task-<i>.json                     what array task i did (written by the task)
//!     logs/<job>_<task>.out             Slurm's output files of the tasks
//!   external/<source>/                  runs we did not produce (see `external.rs`)
//!     records.parquet, source.json
//!   PACKED.json                         only in a packed results folder (see `pack.rs`),
//!                                       which holds the done runs' cell.json, manifest.json
//!                                       and records.parquet only; read-only
//! ```

use std::path::{Path, PathBuf};

use crate::spec::CellHash;

/// The resolved cell of a cell directory.
pub const CELL_FILE: &str = "cell.json";
/// A run's manifest.
pub const MANIFEST_FILE: &str = "manifest.json";
/// A run's per-epoch records.
pub const RECORDS_FILE: &str = "records.parquet";
/// Default store root, relative to the working directory.
pub const DEFAULT_ROOT: &str = "runs";
/// Environment variable naming the store root.
pub const STORE_ENV: &str = "WSRL_STORE";

/// The directory of a cell.
pub fn cell_dir(root: &Path, hash: &CellHash) -> PathBuf {
    root.join(hash.short())
}

/// The directory of a run.
pub fn run_dir(root: &Path, hash: &CellHash, seed_index: u32) -> PathBuf {
    cell_dir(root, hash).join(seed_dir_name(seed_index))
}

/// `seed-<i>`.
pub fn seed_dir_name(seed_index: u32) -> String {
    format!("seed-{seed_index}")
}

/// The seed index of a `seed-<i>` name.
pub fn parse_seed_dir(name: &str) -> Option<u32> {
    let n = name.strip_prefix("seed-")?;
    // Only the canonical spelling: `seed-01` would alias `seed-1`.
    if n.len() > 1 && n.starts_with('0') {
        return None;
    }
    n.parse().ok()
}

/// The store root: the command line's `--store`, else `$WSRL_STORE`, else `./runs`.
pub fn default_root(cli_arg: Option<&Path>) -> PathBuf {
    if let Some(p) = cli_arg {
        return p.to_path_buf();
    }
    match std::env::var_os(STORE_ENV) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => PathBuf::from(DEFAULT_ROOT),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_dirs_round_trip_and_reject_aliases() {
        assert_eq!(parse_seed_dir(&seed_dir_name(7)), Some(7));
        assert_eq!(parse_seed_dir("seed-0"), Some(0));
        assert_eq!(parse_seed_dir("seed-07"), None);
        assert_eq!(parse_seed_dir("seed-x"), None);
        assert_eq!(parse_seed_dir("cell.json"), None);
    }

    #[test]
    fn the_command_line_wins() {
        assert_eq!(default_root(Some(Path::new("/x"))), PathBuf::from("/x"));
    }
}
