//! The one way the store writes a file: into a temporary file in the same directory, fsync,
//! rename over the target, fsync the directory. A reader sees the old file or the new one,
//! never a part; a crash leaves at most a `*.tmp` file, which the run's next session removes.
//!
//! On a shared file system (NFS, Lustre, GPFS, BeeGFS) this holds as well: `rename(2)` within
//! one directory is atomic there, and nothing relies on `flock` or `fcntl` locks. Temporary
//! names carry the host name besides the pid, so two nodes whose processes happen to have the
//! same pid (containers, pid namespaces) never pick the same temporary file.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::error::{StoreError, io};

/// Suffix of temporary files; they start with a dot.
pub(crate) const TMP_SUFFIX: &str = ".tmp";

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary name beside `path`, unique to this host, process and call.
pub(crate) fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(
        ".{name}.{}.{}.{n}{TMP_SUFFIX}",
        host_tag(),
        std::process::id()
    ))
}

/// The host name, reduced to characters safe in a file name (cached).
fn host_tag() -> &'static str {
    static TAG: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TAG.get_or_init(|| {
        let h: String = super::manifest::hostname()
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .take(64)
            .collect();
        if h.is_empty() { "host".into() } else { h }
    })
}

/// Environment variable of the test suite's fault injection: a comma-separated list of file
/// name prefixes (`replay-,checkpoint-`) whose atomic writes fail as on a full disk, after
/// their bytes went to the temporary file. Read once per process.
pub const FAULT_NO_SPACE_VAR: &str = "WSRL_FAULT_NO_SPACE";

/// `ENOSPC` if [`FAULT_NO_SPACE_VAR`] names a prefix of `path`'s file name. Reproducing a full
/// disk for real needs a small mounted file system, which a test cannot count on having.
fn injected_no_space(path: &Path) -> std::io::Result<()> {
    static PREFIXES: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    let prefixes = PREFIXES.get_or_init(|| {
        std::env::var(FAULT_NO_SPACE_VAR)
            .map(|v| {
                v.split(',')
                    .map(str::trim)
                    .filter(|p| !p.is_empty())
                    .map(String::from)
                    .collect()
            })
            .unwrap_or_default()
    });
    let name = path.file_name().map(|n| n.to_string_lossy());
    match name {
        Some(n) if prefixes.iter().any(|p| n.starts_with(p.as_str())) => {
            Err(std::io::Error::from_raw_os_error(libc::ENOSPC))
        }
        _ => Ok(()),
    }
}

/// Writes `path` atomically with what `write` puts into the buffered writer.
pub(crate) fn write_with<F>(path: &Path, write: F) -> Result<(), StoreError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), StoreError>,
{
    let dir = parent(path);
    let tmp = temp_path(path);
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(io(&tmp, "create"))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let written = write(&mut w)
        .and_then(|()| w.flush().map_err(io(&tmp, "write")))
        .and_then(|()| injected_no_space(path).map_err(io(&tmp, "write")))
        .and_then(|()| w.get_ref().sync_all().map_err(io(&tmp, "fsync")));
    drop(w);
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    if let Err(e) = fs::rename(&tmp, path) {
        let _ = fs::remove_file(&tmp);
        return Err(io(path, "rename")(e));
    }
    sync_dir(&dir)
}

/// Writes `bytes` to `path` atomically.
pub(crate) fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    write_with(path, |w| w.write_all(bytes).map_err(io(path, "write")))
}

/// Writes `value` as pretty JSON to `path` atomically.
pub(crate) fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), StoreError> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|source| StoreError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    bytes.push(b'\n');
    write_bytes(path, &bytes)
}

/// fsyncs a directory, so a rename or create in it is durable. File systems that cannot
/// fsync a directory (some network ones answer EINVAL) are accepted as they are.
pub(crate) fn sync_dir(dir: &Path) -> Result<(), StoreError> {
    let d = File::open(dir).map_err(io(dir, "open directory"))?;
    match d.sync_all() {
        Ok(()) => Ok(()),
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::InvalidInput | std::io::ErrorKind::Unsupported
            ) =>
        {
            Ok(())
        }
        Err(e) => Err(io(dir, "fsync directory")(e)),
    }
}

/// Creates `dir` (and its parents), fsyncing each parent whose entry was created.
pub(crate) fn ensure_dir(dir: &Path) -> Result<(), StoreError> {
    if dir.is_dir() {
        return Ok(());
    }
    if let Some(p) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        ensure_dir(p)?;
    }
    match fs::create_dir(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && dir.is_dir() => return Ok(()),
        Err(e) => return Err(io(dir, "create directory")(e)),
    }
    sync_dir(&parent(dir))
}

/// Removes a file and fsyncs its directory; a missing file is fine.
pub(crate) fn remove(path: &Path) -> Result<(), StoreError> {
    match fs::remove_file(path) {
        Ok(()) => sync_dir(&parent(path)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io(path, "remove")(e)),
    }
}

/// Removes leftover temporary files of interrupted writes in `dir`.
pub(crate) fn remove_temps(dir: &Path) -> Result<(), StoreError> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io(dir, "list")(e)),
    };
    for entry in entries {
        let entry = entry.map_err(io(dir, "list"))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') && name.ends_with(TMP_SUFFIX) {
            remove(&entry.path())?;
        }
    }
    Ok(())
}

fn parent(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn write_replaces_the_whole_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.json");
        write_bytes(&p, b"first version, long").unwrap();
        write_bytes(&p, b"second").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second");
        assert_eq!(names(d.path()), ["a.json"]);
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_partial_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("records.parquet");
        write_bytes(&p, b"old complete content").unwrap();
        let r = write_with(&p, |w| {
            w.write_all(b"half of the new").map_err(io(&p, "write"))?;
            // Force the partial content to disk, then fail as a full disk would.
            w.flush().map_err(io(&p, "write"))?;
            Err(StoreError::Invalid {
                path: p.clone(),
                problem: "simulated failure".into(),
            })
        });
        assert!(r.is_err());
        assert_eq!(fs::read(&p).unwrap(), b"old complete content");
        assert_eq!(names(d.path()), ["records.parquet"]);
    }

    #[test]
    fn a_failed_first_write_leaves_nothing() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("new.bin");
        let r = write_with(&p, |_| {
            Err(StoreError::Invalid {
                path: p.clone(),
                problem: "x".into(),
            })
        });
        assert!(r.is_err());
        assert!(names(d.path()).is_empty());
    }

    #[test]
    fn leftover_temps_are_removed() {
        let d = tempfile::tempdir().unwrap();
        let t = temp_path(&d.path().join("manifest.json"));
        fs::write(&t, b"crashed mid-write").unwrap();
        fs::write(d.path().join("keep.json"), b"{}").unwrap();
        remove_temps(d.path()).unwrap();
        assert_eq!(names(d.path()), ["keep.json"]);
    }

    #[test]
    fn temporary_names_carry_host_and_pid() {
        let t = temp_path(Path::new("/x/manifest.json"));
        let name = t.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with(".manifest.json."), "{name}");
        assert!(
            name.contains(&format!(".{}.", std::process::id())),
            "{name}"
        );
        assert!(name.contains(host_tag()), "{name}");
        assert_ne!(t, temp_path(Path::new("/x/manifest.json")));
    }

    #[test]
    fn ensure_dir_creates_parents() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a/b/c");
        ensure_dir(&p).unwrap();
        assert!(p.is_dir());
        ensure_dir(&p).unwrap();
    }
}
