//! What can explain a bit change between two sides: the code, the toolchain, uncommitted
//! changes, or (same clean commit, same MuJoCo and compiler, another CPU) only the platform.

use std::collections::BTreeSet;

use serde::Serialize;

use super::input::Provenance;

/// What a bit change can be put down to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Attribution {
    /// No bit changed.
    NoChange,
    /// The commits differ (the platform may differ too).
    Code,
    /// Same clean commit, same MuJoCo and compiler, another CPU: only the platform can
    /// explain it.
    PlatformOnly,
    /// Same clean commit and CPU, another MuJoCo version or compiler.
    Toolchain,
    /// A dirty (or unknown) checkout on either side: uncommitted changes may explain it.
    Uncommitted,
    /// Same clean commit, toolchain and platform: nothing recorded explains it.
    Unexplained,
}

/// What explains a bit change between the sessions `a` and `b` (of the changed runs).
pub fn attribute(a: &[&Provenance], b: &[&Provenance]) -> (Attribution, String) {
    let set = |v: &[&Provenance], f: &dyn Fn(&Provenance) -> String| -> BTreeSet<String> {
        v.iter().map(|p| f(p)).collect()
    };
    let commits = |v: &[&Provenance]| set(v, &|p| p.build_commit.clone());
    let (ca, cb) = (commits(a), commits(b));
    let short = |s: &BTreeSet<String>| {
        s.iter()
            .map(|c| c.chars().take(10).collect::<String>())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let platform = |v: &[&Provenance]| {
        set(v, &|p| {
            format!(
                "{}|{}|{}",
                p.target,
                p.cpu_model.as_deref().unwrap_or(""),
                p.cpu_features.join(" ")
            )
        })
    };
    let toolchain = |v: &[&Provenance]| set(v, &|p| format!("{}|{}", p.mujoco_version, p.rustc));
    let platform_differs = platform(a) != platform(b);
    if ca != cb {
        let also = if platform_differs {
            " (and the platform differs too)"
        } else {
            ""
        };
        return (
            Attribution::Code,
            format!(
                "the code differs: A was built from {}, B from {}{also}",
                short(&ca),
                short(&cb)
            ),
        );
    }
    let unclean: Vec<&str> = [("A", a), ("B", b)]
        .into_iter()
        .filter(|(_, v)| v.iter().any(|p| p.dirty != Some(false)))
        .map(|(n, _)| n)
        .collect();
    if !unclean.is_empty() {
        return (
            Attribution::Uncommitted,
            format!(
                "same commit {}, but {} ran from a checkout with uncommitted (or unknown) changes: \
                 those may explain the change, the platform alone cannot be blamed",
                short(&ca),
                unclean.join(" and ")
            ),
        );
    }
    if toolchain(a) != toolchain(b) {
        return (
            Attribution::Toolchain,
            format!(
                "same clean commit {}, but another MuJoCo version or compiler{}",
                short(&ca),
                if platform_differs {
                    " (and another platform)"
                } else {
                    ""
                }
            ),
        );
    }
    if platform_differs {
        return (
            Attribution::PlatformOnly,
            format!(
                "same clean commit {}, same MuJoCo and compiler, other CPU: the bit change can only be the platform",
                short(&ca)
            ),
        );
    }
    (
        Attribution::Unexplained,
        format!(
            "same clean commit {}, toolchain and platform: nothing recorded explains the change (nondeterminism?)",
            short(&ca)
        ),
    )
}
