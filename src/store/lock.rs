//! One lock per run: `seed-<n>/lock`, holding pid, host, start time and a random token.
//!
//! No `flock` (unreliable on network file systems). The lock's content is written to a
//! temporary file created with `O_EXCL`, fsynced, then hard-linked to `lock`: `link(2)` fails
//! atomically if `lock` exists (also over NFS), and the lock appears with its full content,
//! so a reader never sees a half-written one. Where hard links are not supported, the lock
//! is created directly with `O_EXCL`.
//!
//! A lock is stale when it was taken on this host by a pid that no longer exists
//! (`kill(pid, 0)` fails with `ESRCH`) or that now belongs to another process (its start time
//! in `/proc/<pid>/stat` differs). A stale lock is taken over by renaming it to a unique name
//! (only one contender's rename succeeds), checking that the renamed file is the stale lock
//! that was judged, and creating a fresh one as above. A lock of another host is never taken
//! over here: its pid cannot be checked from this host. A lock taken inside a Slurm job
//! records the job's id (`SLURM_JOB_ID`); a caller that can ask the scheduler whether that job
//! still runs may break such a lock with [`break_lock`] (`wsrl grid run-one` does, so a run
//! whose task was killed on one node can be resumed on another).
//!
//! The holder touches its lock (sets its modification time) after every epoch: its
//! heartbeat. A lock of another host that has not been touched for [`SILENT_AFTER_S`] is
//! reported as silent, and only then does the error advise deleting it by hand.

use std::fs::{self, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::atomic::{remove, sync_dir, temp_path};
use super::error::{LockHolder, StoreError, io};
use super::manifest::{hostname, now_rfc3339};

/// File name of a run's lock.
pub const LOCK_FILE: &str = "lock";

/// Seconds without a heartbeat after which another host's lock is reported as silent
/// (probably gone): 30 minutes, far longer than any epoch of the paper's robots takes (a few
/// seconds; Humanoid at paper scale under 30 s even on a loaded core).
pub const SILENT_AFTER_S: u64 = 30 * 60;

/// Seconds since the lock at `path` was last touched (taken, or its holder's heartbeat).
pub fn heard_s(path: &Path) -> Option<u64> {
    let modified = fs::metadata(path).ok()?.modified().ok()?;
    Some(
        std::time::SystemTime::now()
            .duration_since(modified)
            .unwrap_or_default()
            .as_secs(),
    )
}

/// What this host can tell about the holder of the lock at `path`, read as `info`; `None` if
/// the holder is gone (the lock is stale and may be taken over).
pub fn holder(path: &Path, info: &LockInfo) -> Option<LockHolder> {
    match liveness(info) {
        Liveness::Dead => None,
        Liveness::Alive => Some(LockHolder::Here),
        Liveness::Unknown => {
            let heard_s = heard_s(path).unwrap_or(0);
            Some(if heard_s > SILENT_AFTER_S {
                LockHolder::Silent { heard_s }
            } else {
                LockHolder::Heard { heard_s }
            })
        }
    }
}

/// What a lock file says.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LockInfo {
    /// The holder's pid.
    pub pid: u32,
    /// The holder's host name.
    pub host: String,
    /// When it was taken (RFC 3339, UTC).
    pub since: String,
    /// The holder's process start time (`/proc/<pid>/stat` field 22), to detect pid reuse.
    pub proc_start: Option<u64>,
    /// Random token identifying this acquisition.
    pub token: String,
    /// The Slurm job holding it (`SLURM_JOB_ID` of the holder), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_job: Option<String>,
}

/// Whether a lock's holder still runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Liveness {
    /// The holder runs on this host.
    Alive,
    /// The holder is gone: the lock is stale.
    Dead,
    /// Held from another host: cannot be checked.
    Unknown,
}

/// The holder's liveness, as far as this host can tell.
pub fn liveness(info: &LockInfo) -> Liveness {
    if info.host != hostname() {
        return Liveness::Unknown;
    }
    // pid 0 and negative pids address process groups in kill(2): never probe those.
    let Ok(pid) = i32::try_from(info.pid) else {
        return Liveness::Unknown;
    };
    if pid <= 0 {
        return Liveness::Unknown;
    }
    // SAFETY: signal 0 only checks for existence and permission; nothing is delivered.
    let r = unsafe { libc::kill(pid, 0) };
    if r != 0 {
        let errno = std::io::Error::last_os_error().raw_os_error();
        return if errno == Some(libc::ESRCH) {
            Liveness::Dead
        } else {
            Liveness::Alive
        };
    }
    match (info.proc_start, proc_start(info.pid)) {
        (Some(recorded), Some(now)) if recorded != now => Liveness::Dead,
        _ => Liveness::Alive,
    }
}

/// Start time of `pid` in clock ticks since boot (Linux), if readable.
fn proc_start(pid: u32) -> Option<u64> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) may contain spaces and parentheses: split after the last ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    // `rest` starts at field 3 (state); starttime is field 22.
    rest.split_whitespace().nth(19)?.parse().ok()
}

fn token() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default()
        .as_nanos();
    let salt = temp_path(Path::new("x"));
    let h = blake3::hash(format!("{t}-{}-{}", std::process::id(), salt.display()).as_bytes());
    h.to_hex()[..16].to_string()
}

/// Reads a lock file; `Ok(None)` if there is none.
pub fn read_lock(path: &Path) -> Result<Option<LockInfo>, StoreError> {
    super::read_json(path)
}

/// A held run lock; released (the file removed) on drop.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
    info: LockInfo,
}

impl RunLock {
    /// Takes the lock of the run directory `dir` (which must exist), taking over a stale one.
    pub fn acquire(dir: &Path) -> Result<RunLock, StoreError> {
        let path = dir.join(LOCK_FILE);
        let info = LockInfo {
            pid: std::process::id(),
            host: hostname(),
            since: now_rfc3339(),
            proc_start: proc_start(std::process::id()),
            token: token(),
            slurm_job: std::env::var("SLURM_JOB_ID")
                .ok()
                .filter(|j| !j.trim().is_empty()),
        };
        // A few rounds: each lost takeover race sends us back to reading the new lock.
        for _ in 0..4 {
            if create(&path, &info)? {
                return Ok(RunLock { path, info });
            }
            let held = match read_lock(&path) {
                Ok(Some(h)) => h,
                Ok(None) => continue, // released meanwhile
                Err(StoreError::Json { source, .. }) => {
                    return Err(StoreError::Corrupt {
                        path,
                        problem: format!(
                            "unreadable lock ({source}); delete it if no process runs this run"
                        ),
                    });
                }
                Err(e) => return Err(e),
            };
            match holder(&path, &held) {
                None => {
                    take_over(&path, &held)?;
                }
                Some(holder) => {
                    return Err(StoreError::Locked {
                        path,
                        pid: held.pid,
                        host: held.host,
                        since: held.since,
                        holder,
                    });
                }
            }
        }
        let held = read_lock(&path)?;
        Err(match held {
            Some(h) => StoreError::Locked {
                holder: holder(&path, &h).unwrap_or(LockHolder::Here),
                path,
                pid: h.pid,
                host: h.host,
                since: h.since,
            },
            None => StoreError::Corrupt {
                path,
                problem: "lock keeps changing hands".into(),
            },
        })
    }

    /// What this lock says.
    pub fn info(&self) -> &LockInfo {
        &self.info
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The holder's heartbeat: touches the lock so that other hosts see the run is alive.
    /// Best effort: a failed touch does not stop the run (the lock stays valid here).
    pub fn heartbeat(&self) {
        if let Ok(f) = OpenOptions::new().write(true).open(&self.path) {
            let _ = f.set_modified(std::time::SystemTime::now());
        }
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Remove only our own lock (a takeover by someone else must not be undone).
        if let Ok(Some(h)) = read_lock(&self.path)
            && h.token == self.info.token
        {
            let _ = remove(&self.path);
        }
    }
}

/// Tries to create the lock atomically; `Ok(false)` if one exists.
fn create(path: &Path, info: &LockInfo) -> Result<bool, StoreError> {
    let mut bytes = serde_json::to_vec_pretty(info).map_err(|source| StoreError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    bytes.push(b'\n');
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = temp_path(path);
    {
        let mut f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(io(&tmp, "create"))?;
        let written = f.write_all(&bytes).and_then(|()| f.sync_all());
        if let Err(e) = written {
            let _ = fs::remove_file(&tmp);
            return Err(io(&tmp, "write")(e));
        }
    }
    let linked = fs::hard_link(&tmp, path);
    let _ = fs::remove_file(&tmp);
    match linked {
        Ok(()) => {
            sync_dir(dir)?;
            Ok(true)
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(_) => create_direct(path, &bytes),
    }
}

/// `O_EXCL` creation, for file systems without hard links.
fn create_direct(path: &Path, bytes: &[u8]) -> Result<bool, StoreError> {
    let mut f = match OpenOptions::new().write(true).create_new(true).open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Ok(false),
        Err(e) => return Err(io(path, "create")(e)),
    };
    if let Err(e) = f.write_all(bytes).and_then(|()| f.sync_all()) {
        let _ = fs::remove_file(path);
        return Err(io(path, "write")(e));
    }
    sync_dir(path.parent().unwrap_or(Path::new(".")))?;
    Ok(true)
}

/// Removes the lock at `path` if it is still `held` (same token), for a caller that has
/// established by other means that its holder is gone (a Slurm job that no longer runs).
/// Returns false if the lock was released or replaced meanwhile. Safe against contenders
/// doing the same: only one rename of the lock succeeds.
pub fn break_lock(path: &Path, held: &LockInfo) -> Result<bool, StoreError> {
    match read_lock(path)? {
        Some(now) if now.token == held.token => {}
        _ => return Ok(false),
    }
    take_over(path, held)
}

/// Moves the stale lock `held` out of the way, if it is still the one at `path`; true if it
/// was (and is now gone).
fn take_over(path: &Path, held: &LockInfo) -> Result<bool, StoreError> {
    let aside = path.with_file_name(format!("{LOCK_FILE}.stale-{}", token()));
    match fs::rename(path, &aside) {
        Ok(()) => {}
        // Another contender moved it first; go back to trying to create.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(io(path, "rename stale lock")(e)),
    }
    let moved = read_lock(&aside);
    match moved {
        Ok(Some(m)) if m.token == held.token => remove(&aside).map(|()| true),
        _ => {
            // Between our read and our rename, someone else replaced the stale lock by a
            // live one, and we moved that: put it back (if nobody took the place since).
            let back = fs::hard_link(&aside, path);
            let _ = fs::remove_file(&aside);
            back.map(|()| false).map_err(io(path, "restore lock"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_lock(dir: &Path, info: &LockInfo) {
        fs::write(dir.join(LOCK_FILE), serde_json::to_vec(info).unwrap()).unwrap();
    }

    /// Sets the lock file's modification time `secs` seconds back: a holder silent that long.
    fn age(path: &Path, secs: u64) {
        let then = std::time::SystemTime::now() - std::time::Duration::from_secs(secs);
        let f = fs::File::options().write(true).open(path).unwrap();
        f.set_modified(then).unwrap();
    }

    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    fn info(pid: u32, host: &str) -> LockInfo {
        LockInfo {
            pid,
            host: host.into(),
            since: "2026-01-01T00:00:00.000Z".into(),
            proc_start: None,
            token: "old".into(),
            slurm_job: None,
        }
    }

    #[test]
    fn a_lock_is_exclusive_and_released_on_drop() {
        let d = tempfile::tempdir().unwrap();
        let lock = RunLock::acquire(d.path()).unwrap();
        let on_disk = read_lock(&d.path().join(LOCK_FILE)).unwrap().unwrap();
        assert_eq!(on_disk.pid, std::process::id());
        assert_eq!(&on_disk, lock.info());
        match RunLock::acquire(d.path()) {
            Err(StoreError::Locked { pid, .. }) => assert_eq!(pid, std::process::id()),
            other => panic!("{other:?}"),
        }
        drop(lock);
        assert!(!d.path().join(LOCK_FILE).exists());
        RunLock::acquire(d.path()).unwrap();
    }

    #[test]
    fn a_stale_lock_of_this_host_is_taken_over() {
        let d = tempfile::tempdir().unwrap();
        write_lock(d.path(), &info(dead_pid(), &hostname()));
        let lock = RunLock::acquire(d.path()).unwrap();
        assert_eq!(lock.info().pid, std::process::id());
        let names: Vec<_> = fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, [LOCK_FILE]);
    }

    #[test]
    fn a_reused_pid_is_detected_by_its_start_time() {
        let d = tempfile::tempdir().unwrap();
        let mut i = info(std::process::id(), &hostname());
        i.proc_start = proc_start(std::process::id()).map(|s| s + 1);
        if i.proc_start.is_none() {
            return; // no /proc here
        }
        write_lock(d.path(), &i);
        RunLock::acquire(d.path()).unwrap();
    }

    #[test]
    fn a_live_lock_is_refused_with_its_holder() {
        let d = tempfile::tempdir().unwrap();
        // pid 1 exists on every Linux system (kill answers EPERM or 0).
        write_lock(d.path(), &info(1, &hostname()));
        let e = RunLock::acquire(d.path()).unwrap_err();
        assert!(
            matches!(
                e,
                StoreError::Locked {
                    pid: 1,
                    holder: LockHolder::Here,
                    ..
                }
            ),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(msg.contains("being run by pid 1 on this host"), "{msg}");
        assert!(msg.contains(&d.path().join(LOCK_FILE).display().to_string()));
        assert!(!msg.contains("delete"), "a live holder's lock: {msg}");
    }

    #[test]
    fn a_lock_of_another_host_is_never_taken_over() {
        let d = tempfile::tempdir().unwrap();
        write_lock(d.path(), &info(dead_pid(), "some-other-host"));
        let e = RunLock::acquire(d.path()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("some-other-host"), "{msg}");
        assert!(
            matches!(
                e,
                StoreError::Locked {
                    holder: LockHolder::Heard { .. },
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(msg.contains("last heard from"), "{msg}");
        assert!(!msg.contains("delete"), "a fresh lock: {msg}");
    }

    #[test]
    fn only_a_silent_lock_of_another_host_is_advised_for_deletion() {
        let d = tempfile::tempdir().unwrap();
        write_lock(d.path(), &info(4242, "some-other-host"));
        let path = d.path().join(LOCK_FILE);
        age(&path, SILENT_AFTER_S + 3600);
        let e = RunLock::acquire(d.path()).unwrap_err();
        let StoreError::Locked { holder, .. } = &e else {
            panic!("{e:?}")
        };
        assert!(
            matches!(holder, LockHolder::Silent { heard_s } if *heard_s > SILENT_AFTER_S),
            "{holder:?}"
        );
        assert!(!holder.is_active());
        let msg = e.to_string();
        assert!(msg.contains("silent for 90 min"), "{msg}");
        assert!(msg.contains("delete this file"), "{msg}");
        assert!(path.exists(), "never deleted by the store itself");
    }

    #[test]
    fn the_heartbeat_touches_the_lock() {
        let d = tempfile::tempdir().unwrap();
        let lock = RunLock::acquire(d.path()).unwrap();
        let path = d.path().join(LOCK_FILE);
        age(&path, 600);
        assert!(heard_s(&path).unwrap() >= 599);
        lock.heartbeat();
        assert!(heard_s(&path).unwrap() < 60);
        assert_eq!(read_lock(&path).unwrap().as_ref(), Some(lock.info()));
    }

    #[test]
    fn a_lock_of_another_host_can_be_broken_by_token_only() {
        let d = tempfile::tempdir().unwrap();
        let mut held = info(4242, "node-b");
        held.slurm_job = Some("77".into());
        write_lock(d.path(), &held);
        let path = d.path().join(LOCK_FILE);
        assert_eq!(
            read_lock(&path).unwrap().unwrap().slurm_job.as_deref(),
            Some("77")
        );
        let mut other = held.clone();
        other.token = "someone-else".into();
        assert!(
            !break_lock(&path, &other).unwrap(),
            "another acquisition is left alone"
        );
        assert!(path.exists());
        assert!(break_lock(&path, &held).unwrap());
        assert!(!path.exists());
        assert!(!break_lock(&path, &held).unwrap(), "gone already");
        RunLock::acquire(d.path()).unwrap();
    }

    #[test]
    fn locks_without_a_slurm_job_still_parse() {
        let d = tempfile::tempdir().unwrap();
        let old = r#"{"pid": 1, "host": "h", "since": "x", "proc_start": null, "token": "t"}"#;
        fs::write(d.path().join(LOCK_FILE), old).unwrap();
        let l = read_lock(&d.path().join(LOCK_FILE)).unwrap().unwrap();
        assert_eq!(l.slurm_job, None);
    }

    #[test]
    fn garbage_in_a_lock_is_reported_not_overwritten() {
        let d = tempfile::tempdir().unwrap();
        fs::write(d.path().join(LOCK_FILE), b"\0\0garbage").unwrap();
        let e = RunLock::acquire(d.path()).unwrap_err();
        assert!(matches!(e, StoreError::Corrupt { .. }), "{e:?}");
        assert_eq!(fs::read(d.path().join(LOCK_FILE)).unwrap(), b"\0\0garbage");
    }

    #[test]
    fn proc_start_parses_own_stat() {
        if Path::new("/proc/self/stat").exists() {
            assert!(proc_start(std::process::id()).is_some());
        }
    }
}
