//! What a plan needs besides time: disk for what its runs keep (replay segments and the final
//! checkpoint) and memory per worker (the replay window), against what the store's filesystem
//! and this machine have. At paper scale these, not hours, are what stops a grid: Ant's
//! figure 3 keeps about 37 GB, a Humanoid run holds about 3 GB of replay in memory.

use std::path::Path;

use crate::spec::Cell;

/// Bytes one transition takes in the replay memory and its segments on disk: both
/// observations, the action and the reward as f32, the terminal flag as a byte.
pub fn transition_bytes(cell: &Cell) -> u64 {
    let obs = cell.spec.env.obs_dim() as u64;
    let act = cell.spec.env.act_dim() as u64;
    (2 * obs + act + 1) * 4 + 1
}

/// Transitions a run of `cell` holds at its end: its steps, at most the replay capacity.
pub fn replay_window(cell: &Cell) -> u64 {
    let capacity = cell.spec.algorithm.replay_capacity() as u64;
    cell.total_steps().min(capacity)
}

/// Bytes of replay a run of `cell` holds in memory at its end (and keeps on disk while it
/// runs, and after it with its final checkpoint).
pub fn replay_bytes(cell: &Cell) -> u64 {
    replay_window(cell) * transition_bytes(cell)
}

/// A plan's needs and what there is, in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Resources {
    /// Disk the runs still to do will add to the store (their segments, kept with the final
    /// checkpoint; without it, only the runs running at once hold theirs).
    pub disk_needed: u64,
    /// Free disk where the store is, if it could be read.
    pub disk_free: Option<u64>,
    /// Memory the `jobs` largest runs hold at once (their replay windows).
    pub memory_needed: u64,
    /// The largest single run's replay window.
    pub memory_per_worker: u64,
    /// Memory available on this machine (`MemAvailable`), if it could be read.
    pub memory_available: Option<u64>,
}

impl Resources {
    /// Whether either need exceeds what there is (unknown amounts are not held against it).
    pub fn over(&self) -> bool {
        self.disk_free.is_some_and(|f| self.disk_needed > f)
            || self
                .memory_available
                .is_some_and(|m| self.memory_needed > m)
    }

    /// The lines a dry run and a refusal print.
    pub fn describe(&self, jobs: usize, final_checkpoint: bool) -> Vec<String> {
        let mut out = vec![format!(
            "disk: {} to add ({}), {} free where the store is",
            bytes(self.disk_needed),
            if final_checkpoint {
                "replay segments and final checkpoints the done runs keep"
            } else {
                "the running runs' replay segments; --no-final-checkpoint drops each at its end"
            },
            self.disk_free.map_or("unknown".into(), bytes)
        )];
        out.push(format!(
            "memory: {} per worker (replay window; up to twice that while resuming from a checkpoint), {} for {jobs} at once, {} available",
            bytes(self.memory_per_worker),
            bytes(self.memory_needed),
            self.memory_available.map_or("unknown".into(), bytes)
        ));
        out
    }
}

/// The needs of `todo` (each run's cell, and the epochs its store copy already holds) on
/// `jobs` workers, and what the store's filesystem (at `store_root`) and the machine have.
pub fn resources<'a>(
    todo: impl Iterator<Item = &'a Cell>,
    jobs: usize,
    final_checkpoint: bool,
    store_root: &Path,
) -> Resources {
    let mut windows: Vec<u64> = todo.map(replay_bytes).collect();
    windows.sort_unstable_by(|a, b| b.cmp(a));
    let at_once: u64 = windows.iter().take(jobs.max(1)).sum();
    let disk_needed = if final_checkpoint {
        windows.iter().sum()
    } else {
        at_once
    };
    Resources {
        disk_needed,
        disk_free: free_disk(store_root),
        memory_needed: at_once,
        memory_per_worker: windows.first().copied().unwrap_or(0),
        memory_available: available_memory(),
    }
}

/// Environment variable of the test suite's fault injection: the free disk, in bytes, that
/// the plan is measured against instead of the store's filesystem's (a full disk cannot be
/// made for real without mounting a small filesystem, which a test cannot count on).
pub const FAULT_FREE_DISK_VAR: &str = "WSRL_FAULT_FREE_DISK";

/// Free bytes for an unprivileged writer on the filesystem of `path` (or of its nearest
/// existing ancestor: a store not made yet). `statvfs` through libc, which the crate already
/// links for signals; no portable std API exists.
fn free_disk(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    if let Some(b) = std::env::var(FAULT_FREE_DISK_VAR)
        .ok()
        .and_then(|v| v.parse().ok())
    {
        return Some(b);
    }
    let mut p = path;
    let existing = loop {
        if p.exists() {
            break p;
        }
        p = p.parent().filter(|q| !q.as_os_str().is_empty())?;
    };
    let c = std::ffi::CString::new(existing.as_os_str().as_bytes()).ok()?;
    let mut st = std::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: `c` is a valid NUL-terminated path and `st` a place statvfs fills on success.
    let rc = unsafe { libc::statvfs(c.as_ptr(), st.as_mut_ptr()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so it wrote `st`.
    let st = unsafe { st.assume_init() };
    // The fields' widths differ between platforms (u64 here, c_ulong or u32 elsewhere).
    #[allow(clippy::unnecessary_cast)]
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

/// `MemAvailable` of `/proc/meminfo` (Linux), in bytes.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// "37.1 GB", "930 MB".
pub fn bytes(b: u64) -> String {
    let b = b as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else {
        format!("{:.0} kB", b / 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(spec: &str) -> Vec<Cell> {
        crate::spec::resolve_str(spec, Path::new("t.toml"), None)
            .expect("resolves")
            .cells
    }

    #[test]
    fn a_run_holds_its_steps_up_to_the_replay_capacity() {
        let c = cells(
            "envs = [\"Ant-v2\", \"Humanoid-v2\"]\narchs = [\"baseline\"]\nepochs = 1000\n\
             [env.\"Humanoid-v2\"]\nepochs = 3000\n",
        );
        // Ant: 111 observations, 8 actions; Humanoid: 376 and 17 (gym v2).
        assert_eq!(transition_bytes(&c[0]), (2 * 111 + 8 + 1) * 4 + 1);
        assert_eq!(replay_window(&c[0]), 1_000_000);
        assert_eq!(replay_window(&c[1]), 1_000_000, "3M steps, a 1M window");
        let humanoid = replay_bytes(&c[1]) as f64 / 1e9;
        assert!((3.0..3.2).contains(&humanoid), "{humanoid} GB");
        let short = cells("envs = [\"Ant-v2\"]\narchs = [\"baseline\"]\nepochs = 100\n");
        assert_eq!(replay_window(&short[0]), 100_000);
    }

    #[test]
    fn without_final_checkpoints_only_the_running_runs_hold_disk() {
        let c = cells(
            "envs = [\"Ant-v2\"]\narchs = [\"baseline\"]\nepochs = 1000\nseeds = \"0..10\"\n",
        );
        let ten = std::iter::repeat_n(&c[0], 10);
        let kept = resources(ten.clone(), 2, true, Path::new("/"));
        let dropped = resources(ten, 2, false, Path::new("/"));
        assert_eq!(kept.disk_needed, 10 * replay_bytes(&c[0]));
        assert_eq!(dropped.disk_needed, 2 * replay_bytes(&c[0]));
        assert_eq!(kept.memory_needed, 2 * replay_bytes(&c[0]));
        assert_eq!(kept.memory_per_worker, replay_bytes(&c[0]));
        assert!(kept.disk_free.is_some(), "statvfs of / answers");
        let huge = Resources {
            disk_free: Some(1),
            ..kept
        };
        assert!(huge.over());
        let unknown = Resources {
            disk_free: None,
            memory_available: None,
            ..kept
        };
        assert!(!unknown.over());
    }
}
