//! What the golden tests share: the platform the golden values were recorded on, and the
//! decision whether they apply on this machine (they need not on another CPU, libm or MuJoCo).
#![allow(dead_code)] // each test crate uses a part

pub mod grid_cli;

use std::path::PathBuf;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use wsrl::store::HostInfo;

/// `golden/` at the top of the repository.
pub fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden")
}

// The platform the golden values hold on

/// What can make the same code produce other bits, and the CPU it was recorded on.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Platform {
    /// `std::env::consts::ARCH`-`OS`.
    target: String,
    /// SIMD features the binary was compiled to assume.
    compile_features: Vec<String>,
    /// CPU model name: where the values were recorded, not compared (see
    /// [`Platform::NOT_COMPARED`]).
    cpu_model: Option<String>,
    /// SIMD flags of /proc/cpuinfo.
    cpu_flags: Vec<String>,
    /// SIMD features detected at run time (the dispatching kernels follow these).
    detected_features: Vec<String>,
    /// MuJoCo, as the linked library reports it.
    mujoco_version: String,
    /// The C library (its libm computes exp, tanh, ... for MuJoCo and the networks).
    libc: String,
}

impl Platform {
    /// Fields that do not decide the bits. The model name: the same golden values held on an
    /// Intel Xeon and on an AMD EPYC with the same SIMD flags and detected features
    /// (2026-12-24), so a new model with the same features is checked, not skipped.
    const NOT_COMPARED: &[&str] = &["cpu_model"];

    pub fn current() -> Platform {
        let h = HostInfo::current();
        let mut compile_features = Vec::new();
        macro_rules! feat {
            ($($f:tt),*) => {$(
                if cfg!(target_feature = $f) {
                    compile_features.push($f.to_string());
                }
            )*};
        }
        feat!(
            "sse2", "sse4.1", "sse4.2", "avx", "avx2", "fma", "avx512f", "neon"
        );
        Platform {
            target: format!("{}-{}", std::env::consts::ARCH, std::env::consts::OS),
            compile_features,
            cpu_model: h.cpu_model,
            cpu_flags: h.cpu_flags,
            detected_features: h.detected_features,
            mujoco_version: wsrl::env::mujoco_version(),
            libc: libc_version(),
        }
    }

    /// Whether the golden values recorded on `self` must hold on `other`.
    pub fn same_bits(&self, other: &Platform) -> bool {
        self.differences(other).is_empty()
    }

    /// The fields that decide the bits in which `self` (recorded) and `other` (this machine)
    /// differ, in words.
    pub fn differences(&self, other: &Platform) -> Vec<String> {
        let a = serde_json::to_value(self).expect("platform serialises");
        let b = serde_json::to_value(other).expect("platform serialises");
        let (a, b) = (
            a.as_object().expect("object"),
            b.as_object().expect("object"),
        );
        a.iter()
            .filter(|(k, v)| !Self::NOT_COMPARED.contains(&k.as_str()) && b.get(*k) != Some(v))
            .map(|(k, v)| format!("{k}: recorded {v}, here {}", b[k]))
            .collect()
    }
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn libc_version() -> String {
    // SAFETY: gnu_get_libc_version returns a pointer to a static NUL-terminated string.
    let v = unsafe { std::ffi::CStr::from_ptr(libc::gnu_get_libc_version()) };
    format!("glibc {}", v.to_string_lossy())
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn libc_version() -> String {
    "unknown".into()
}

/// Writes to the real stderr, past the test harness's capture: a skip must be seen.
pub fn say(msg: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr(), "{msg}");
}

/// True when the golden values apply here: `golden/platform.json` matches this machine (it
/// is written on the first recording, with no snapshot yet, or when `WSRL_GOLDEN_RECORD=1`).
/// Otherwise says why, plainly.
pub fn golden_applies() -> bool {
    static DECISION: OnceLock<bool> = OnceLock::new();
    *DECISION.get_or_init(|| {
        let path = golden_dir().join("platform.json");
        let here = Platform::current();
        let record = std::env::var("WSRL_GOLDEN_RECORD").is_ok_and(|v| v == "1");
        let recorded: Option<Platform> = std::fs::read_to_string(&path)
            .ok()
            .map(|t| serde_json::from_str(&t).expect("golden/platform.json parses"));
        match recorded {
            Some(p) if p.same_bits(&here) => {
                if p.cpu_model != here.cpu_model {
                    say(&format!(
                        "golden values checked on {:?}, recorded on {:?} (same SIMD features, \
                         MuJoCo and C library)",
                        here.cpu_model.as_deref().unwrap_or("an unknown CPU"),
                        p.cpu_model.as_deref().unwrap_or("an unknown CPU")
                    ));
                }
                true
            }
            Some(p) if !record => {
                say(&format!(
                    "\nGOLDEN VALUES SKIPPED: golden/platform.json was recorded on another platform, \
                     so the golden bits need not hold here:\n  {}\nThe grid runs are still compared \
                     with each other. To make this machine the reference: \
                     WSRL_GOLDEN_RECORD=1 INSTA_UPDATE=always cargo test --test golden_runs\n",
                    p.differences(&here).join("\n  ")
                ));
                false
            }
            None if !record && golden_dir().join("runs.snap").exists() => {
                say(
                    "\nGOLDEN VALUES SKIPPED: golden/runs.snap exists but golden/platform.json does \
                     not, so the platform the values hold on is unknown. To make this machine the \
                     reference: WSRL_GOLDEN_RECORD=1 INSTA_UPDATE=always cargo test --test golden_runs\n",
                );
                false
            }
            _ => {
                let text = serde_json::to_string_pretty(&here).expect("serialises") + "\n";
                std::fs::create_dir_all(golden_dir()).expect("golden/ exists");
                std::fs::write(&path, text).expect("write golden/platform.json");
                say(&format!("recorded the platform in {}", path.display()));
                true
            }
        }
    })
}
