//! Batch submissions (`wsrl grid submit --slurm`) under `<root>/slurm/<name>/`: the job script,
//! its task map and the submission record, written through the same atomic writes as
//! everything else in the store. Task logs go to `<name>/logs/`, which Slurm writes (the one
//! place under the root whose files the store does not write; it never reads them either).
//!
//! The `slurm` directory cannot be mistaken for a cell: cell directories are 12 hex digits.

use std::path::PathBuf;

use super::error::StoreError;
use super::{Store, atomic, checkpoint};

/// The directory of submissions under the root.
pub const SUBMISSIONS_DIR: &str = "slurm";

/// A submission or file name: non-empty, no path separators, no leading dot, printable ASCII.
fn check_name(what: &str, name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.len() <= 200
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{what} '{name}': use letters, digits, '-', '_' and '.' (not first)"
        ))
    }
}

impl Store {
    fn submission_path(&self, name: &str, file: Option<&str>) -> Result<PathBuf, StoreError> {
        let base = self.root.join(SUBMISSIONS_DIR);
        let invalid = |problem| StoreError::Invalid {
            path: base.clone(),
            problem,
        };
        check_name("submission name", name).map_err(invalid)?;
        let dir = base.join(name);
        match file {
            None => Ok(dir),
            Some(f) => {
                check_name("file name", f).map_err(invalid)?;
                Ok(dir.join(f))
            }
        }
    }

    /// The directory of submission `name` (not created).
    pub fn submission_dir(&self, name: &str) -> Result<PathBuf, StoreError> {
        self.submission_path(name, None)
    }

    /// Creates the directory `sub` inside submission `name` (for the scheduler's logs) and
    /// returns it.
    pub fn create_submission_subdir(&self, name: &str, sub: &str) -> Result<PathBuf, StoreError> {
        self.check_writable()?;
        let dir = self.submission_path(name, Some(sub))?;
        atomic::ensure_dir(&dir)?;
        Ok(dir)
    }

    /// Writes `file` of submission `name` atomically (creating the directory) and returns its
    /// path.
    pub fn write_submission_file(
        &self,
        name: &str,
        file: &str,
        bytes: &[u8],
    ) -> Result<PathBuf, StoreError> {
        self.check_writable()?;
        let path = self.submission_path(name, Some(file))?;
        atomic::ensure_dir(&self.submission_path(name, None)?)?;
        atomic::write_bytes(&path, bytes)?;
        Ok(path)
    }

    /// Reads `file` of submission `name`; `Ok(None)` if there is none.
    pub fn read_submission_file(
        &self,
        name: &str,
        file: &str,
    ) -> Result<Option<Vec<u8>>, StoreError> {
        let path = self.submission_path(name, Some(file))?;
        match std::fs::read(&path) {
            Ok(b) => Ok(Some(b)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(super::error::io(&path, "read")(e)),
        }
    }

    /// Names of the submissions in the store, sorted.
    pub fn submission_names(&self) -> Result<Vec<String>, StoreError> {
        let base = self.root.join(SUBMISSIONS_DIR);
        let mut names: Vec<String> = checkpoint::list_dir(&base)?
            .into_iter()
            .filter(|(n, p)| p.is_dir() && check_name("", n).is_ok())
            .map(|(n, _)| n)
            .collect();
        names.sort();
        Ok(names)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn submission_files_round_trip_and_names_are_checked() {
        let d = tempfile::tempdir().unwrap();
        let store = Store::open(d.path()).unwrap();
        assert!(store.submission_names().unwrap().is_empty());
        let p = store
            .write_submission_file("wsrl-tiny-1", "tasks.tsv", b"0\tabc\t1\n")
            .unwrap();
        assert_eq!(p, d.path().join("slurm/wsrl-tiny-1/tasks.tsv"));
        assert_eq!(
            store
                .read_submission_file("wsrl-tiny-1", "tasks.tsv")
                .unwrap()
                .unwrap(),
            b"0\tabc\t1\n"
        );
        assert_eq!(
            store.read_submission_file("wsrl-tiny-1", "nope").unwrap(),
            None
        );
        let logs = store
            .create_submission_subdir("wsrl-tiny-1", "logs")
            .unwrap();
        assert!(logs.is_dir());
        assert_eq!(store.submission_names().unwrap(), ["wsrl-tiny-1"]);
        for bad in ["", "../x", "a/b", ".hidden", "sp ace"] {
            assert!(store.write_submission_file(bad, "f", b"").is_err(), "{bad}");
            assert!(
                store.write_submission_file("ok", bad, b"").is_err(),
                "{bad}"
            );
        }
        // The store's listing of runs ignores the submissions.
        assert!(store.list().unwrap().is_empty());
    }
}
