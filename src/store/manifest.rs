//! `manifest.json` of a run: what ran (the resolved cell, the seed), how far it got, and on
//! what code and machine each session of it ran.

use std::path::Path;
use std::sync::OnceLock;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use crate::spec::{CellHash, CellSpec};

/// Version of the manifest format. Format 2 (cells identified without their epochs) added
/// `epochs_goal` and `former_cell_hashes`; `wsrl store migrate` rewrites format 1.
pub const MANIFEST_FORMAT: u32 = 2;

/// Where a run stands.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// A session is training it (or died without saying so: see the lock).
    Running,
    /// Stopped cleanly before the end; resumable from its latest checkpoint.
    Partial,
    /// `epochs_goal` epochs done; `records.parquet` holds them all, and the final checkpoint
    /// is kept (unless the grid was told not to) so that the run can be extended.
    Done,
    /// Stopped by an error.
    Failed {
        /// The error.
        reason: String,
        /// The epoch it happened in (the last completed epoch + 1, as the caller says).
        epoch: u32,
    },
}

/// The code that ran a session.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CodeVersion {
    /// `CARGO_PKG_VERSION`.
    pub crate_version: String,
    /// The commit the binary was built from (`WSRL_BUILD_COMMIT`, set by build.rs).
    pub build_commit: String,
    /// `git rev-parse HEAD` of the source checkout at run time, if it is a git checkout.
    pub checkout_commit: Option<String>,
    /// Uncommitted changes in that checkout (`git status --porcelain`), the published outputs
    /// under `results/` and `reports/` left out (packing and reports write them, so a report
    /// made beside another's fresh files was "dirty" with committed code); `None` = unknown.
    pub dirty: Option<bool>,
    /// `rustc --version` of the build (`WSRL_RUSTC_VERSION`).
    pub rustc: String,
}

impl CodeVersion {
    /// This binary's version; the git checks run once per process.
    pub fn current() -> CodeVersion {
        static CACHE: OnceLock<CodeVersion> = OnceLock::new();
        CACHE
            .get_or_init(|| {
                let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
                let git = |args: &[&str]| -> Option<String> {
                    if !dir.join(".git").exists() {
                        return None;
                    }
                    let out = std::process::Command::new("git")
                        .args(args)
                        .current_dir(dir)
                        .stderr(std::process::Stdio::null())
                        .output()
                        .ok()?;
                    out.status
                        .success()
                        .then(|| String::from_utf8_lossy(&out.stdout).into_owned())
                };
                CodeVersion {
                    crate_version: env!("CARGO_PKG_VERSION").to_string(),
                    build_commit: env!("WSRL_BUILD_COMMIT").to_string(),
                    checkout_commit: git(&["rev-parse", "HEAD"]).map(|s| s.trim().to_string()),
                    dirty: git(&[
                        "status",
                        "--porcelain",
                        "--",
                        ".",
                        ":(exclude)results",
                        ":(exclude)reports",
                    ])
                    .map(|s| !s.trim().is_empty()),
                    rustc: env!("WSRL_RUSTC_VERSION").to_string(),
                }
            })
            .clone()
    }
}

/// The machine that ran a session.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HostInfo {
    /// Host name.
    pub hostname: String,
    /// `std::env::consts::OS`.
    pub os: String,
    /// `std::env::consts::ARCH`.
    pub arch: String,
    /// `model name` of `/proc/cpuinfo`, if readable.
    pub cpu_model: Option<String>,
    /// The SIMD-relevant flags `/proc/cpuinfo` lists (sse4_2, avx, avx2, fma, avx512f, ...).
    pub cpu_flags: Vec<String>,
    /// The SIMD features the Rust standard library detects at run time.
    pub detected_features: Vec<String>,
    /// Logical CPUs available to this process.
    pub logical_cpus: usize,
}

/// The flags worth recording: the ones that change which float kernels run.
const SIMD_FLAGS: [&str; 16] = [
    "sse2",
    "sse3",
    "ssse3",
    "sse4_1",
    "sse4_2",
    "avx",
    "avx2",
    "fma",
    "f16c",
    "bmi2",
    "avx512f",
    "avx512dq",
    "avx512bw",
    "avx512vl",
    "avx512_vnni",
    "avx512_bf16",
];

impl HostInfo {
    /// This machine.
    pub fn current() -> HostInfo {
        static CACHE: OnceLock<HostInfo> = OnceLock::new();
        CACHE
            .get_or_init(|| {
                let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
                let field = |name: &str| {
                    cpuinfo.lines().find_map(|l| {
                        let (k, v) = l.split_once(':')?;
                        (k.trim() == name).then(|| v.trim().to_string())
                    })
                };
                let flags = field("flags").unwrap_or_default();
                let flags: Vec<&str> = flags.split_whitespace().collect();
                HostInfo {
                    hostname: hostname(),
                    os: std::env::consts::OS.to_string(),
                    arch: std::env::consts::ARCH.to_string(),
                    cpu_model: field("model name"),
                    cpu_flags: SIMD_FLAGS
                        .iter()
                        .filter(|f| flags.contains(f))
                        .map(|f| f.to_string())
                        .collect(),
                    detected_features: detected_features(),
                    logical_cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
                }
            })
            .clone()
    }
}

#[cfg(target_arch = "x86_64")]
fn detected_features() -> Vec<String> {
    let mut v = Vec::new();
    macro_rules! probe {
        ($($f:tt),*) => {$(
            if std::arch::is_x86_feature_detected!($f) {
                v.push($f.to_string());
            }
        )*};
    }
    probe!(
        "sse2", "sse4.1", "sse4.2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512dq",
        "avx512bw", "avx512vl"
    );
    v
}

#[cfg(not(target_arch = "x86_64"))]
fn detected_features() -> Vec<String> {
    Vec::new()
}

/// This host's name (lossy UTF-8).
pub fn hostname() -> String {
    gethostname::gethostname().to_string_lossy().into_owned()
}

/// One process's stint on a run: the first creates it, later ones resume it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Session {
    /// When it took the lock (RFC 3339, UTC).
    pub started: String,
    /// Its pid.
    pub pid: u32,
    /// The code.
    pub code: CodeVersion,
    /// The machine.
    pub host: HostInfo,
    /// MuJoCo version, as the caller reports it.
    pub mujoco_version: String,
}

/// `seed-<n>/manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: u32,
    /// The cell's full hash.
    pub cell_hash: CellHash,
    /// The resolved cell.
    pub cell: CellSpec,
    /// Seed index.
    pub seed_index: u32,
    /// The seed derived from it by the cell's seed rule.
    pub seed: u64,
    /// Where the run stands, against `epochs_goal`.
    pub status: RunStatus,
    /// Epochs the latest session was asked to reach; `done` means this many. A later session
    /// may ask for more (it extends the run) or read fewer (a prefix of its records).
    pub epochs_goal: u32,
    /// Epochs in `records.parquet`: the latest checkpoint's epoch, or more when a resume
    /// recomputes epochs whose records were kept (see `RunHandle::load_latest_checkpoint`).
    pub epochs_done: u32,
    /// Epoch of the latest checkpoint, if any is kept.
    pub checkpoint_epoch: Option<u32>,
    /// When the run was created (RFC 3339, UTC).
    pub created: String,
    /// When this manifest was last written.
    pub updated: String,
    /// Every session that ran it, the first one first.
    pub sessions: Vec<Session>,
    /// Hashes this run's cell had under older identity rules (`wsrl store migrate`): its
    /// checkpoints written before the migration name one of them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub former_cell_hashes: Vec<CellHash>,
    /// BLAKE3 digests of the final network parameters (little-endian f32 bytes) by name
    /// (`actor`, `actor_target`, `critic`, `critic_target`), once done: bit-identity checks
    /// compare these.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub final_params: std::collections::BTreeMap<String, String>,
}

impl Manifest {
    /// Whether the run's first `epochs` records are final: it is done with at least that many,
    /// or a session aiming further has passed them (a prefix). A session killed after its
    /// goal's last checkpoint but before it finished (final parameters not yet recorded) is
    /// not done at that goal: resuming it from that checkpoint finishes it.
    pub fn is_done_at(&self, epochs: u32) -> bool {
        epochs > 0
            && self.epochs_done >= epochs
            && (self.status == RunStatus::Done || epochs < self.epochs_goal)
    }
}

/// BLAKE3 hex digest of an f32 vector's little-endian bytes.
pub fn param_digest(params: &[f32]) -> String {
    let mut h = blake3::Hasher::new();
    for p in params {
        h.update(&p.to_le_bytes());
    }
    h.finalize().to_hex().to_string()
}

/// Now as RFC 3339 UTC with milliseconds, e.g. `2026-05-01T12:34:56.789Z`.
pub fn now_rfc3339() -> String {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    format_rfc3339(d.as_secs() as i64, d.subsec_millis())
}

/// Formats Unix seconds (UTC) as RFC 3339 with milliseconds.
pub fn format_rfc3339(secs: i64, millis: u32) -> String {
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    // Civil from days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{millis:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_dates() {
        assert_eq!(format_rfc3339(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(format_rfc3339(951_782_400, 5), "2000-02-29T00:00:00.005Z");
        assert_eq!(
            format_rfc3339(1_700_000_000, 123),
            "2023-11-14T22:13:20.123Z"
        );
    }

    #[test]
    fn host_and_code_are_filled_in() {
        let h = HostInfo::current();
        assert!(!h.hostname.is_empty());
        assert!(h.logical_cpus >= 1);
        #[cfg(target_arch = "x86_64")]
        assert!(h.detected_features.iter().any(|f| f == "sse2"));
        let c = CodeVersion::current();
        assert_eq!(c.crate_version, env!("CARGO_PKG_VERSION"));
        assert!(!c.rustc.is_empty());
    }

    #[test]
    fn status_serialises_readably() {
        assert_eq!(
            serde_json::to_string(&RunStatus::Done).unwrap(),
            r#""done""#
        );
        let f = RunStatus::Failed {
            reason: "NaN in critic".into(),
            epoch: 7,
        };
        assert_eq!(
            serde_json::to_string(&f).unwrap(),
            r#"{"failed":{"reason":"NaN in critic","epoch":7}}"#
        );
    }
}
