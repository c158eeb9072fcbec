//! The spec file as written: serde structs close to the TOML, nothing resolved yet.
//!
//! The hyperparameter tables are generic: the file is read twice, once with `H =`
//! [`DdpgConfig`](crate::ddpg::DdpgConfig) so serde checks every key and type against the real
//! config (with toml's line/column and the key path), and once with `H = toml::Table` to know
//! which keys each layer sets, for layering. A new `DdpgConfig` field is thus usable in specs
//! without touching this file.

use std::collections::BTreeMap;
use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

/// A whole experiment file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSpec<H> {
    /// Experiment name (default: the file stem).
    pub name: Option<String>,
    /// Free text for humans.
    pub description: Option<String>,
    /// `ddpg` (default), `sac`, `ppo` or `td3`: which config the `hyperparameters` tables are
    /// (read first, on its own: [`crate::spec::algorithm`]).
    #[allow(dead_code)]
    pub algorithm: Option<String>,
    /// Robots, by gym id (`Ant-v2`) or short name (`Ant`).
    pub envs: Vec<String>,
    /// Architectures, by id (`commander2-controller2`), fork name or paper name, or the id of
    /// one this file declares.
    pub archs: Vec<String>,
    /// Architectures this file declares, by id (`[architecture.<id>]`).
    #[serde(default = "BTreeMap::new")]
    pub architecture: BTreeMap<String, RawArchDecl>,
    /// The profile used when the command line names none (default `paper`).
    pub default_profile: Option<String>,
    /// Epochs of every cell at full (paper) scale; default 1000 (1M env steps).
    pub epochs: Option<u32>,
    /// Seed indices; default `"0..10"`.
    pub seeds: Option<RawSeeds>,
    /// `DdpgConfig` overrides for every cell.
    pub hyperparameters: Option<H>,
    /// Model-level physics options for every robot (`[physics]`).
    pub physics: Option<RawPhysics>,
    /// Per-robot overrides, keyed by robot.
    #[serde(default = "BTreeMap::new")]
    pub env: BTreeMap<String, RawEnvOverride<H>>,
    /// Profiles defined or overridden by this file.
    #[serde(default = "BTreeMap::new")]
    pub profile: BTreeMap<String, RawProfile<H>>,
}

/// `[architecture.<id>]`: an architecture the paper never had, in the catalogue's own form
/// ([`crate::arch::form`]), with how reports show it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawArchDecl {
    /// Legend name (default: the id).
    pub name: Option<String>,
    /// Label of dense notes and tables (default: the id).
    pub short_name: Option<String>,
    /// Colour in figures, `[r, g, b]` (default: picked by id).
    pub color: Option<[u8; 3]>,
    /// The commander's hidden layers: a count of `actor_width` layers, or their widths.
    pub commander: crate::arch::Commander,
    /// `"none"`, `"parts"`, `"mirrored"`, or a list of controllers by actuator name.
    pub controllers: crate::arch::Controllers,
    /// Hidden layers inside each controller.
    #[serde(default)]
    pub controller_hidden: usize,
    /// Width of every branch (the command bottleneck).
    pub bottleneck: Option<usize>,
}

impl RawArchDecl {
    /// The declaration of architecture `id`.
    pub fn decl(&self, id: &str) -> crate::arch::ArchDecl {
        crate::arch::ArchDecl {
            id: id.to_string(),
            name: self.name.clone(),
            short_name: self.short_name.clone(),
            color: self.color.map(|[r, g, b]| (r, g, b)),
            form: crate::arch::ArchForm {
                commander: self.commander.clone(),
                controllers: self.controllers.clone(),
                controller_hidden: self.controller_hidden,
                bottleneck: self.bottleneck,
            },
        }
    }
}

/// `[env."<robot>"]`: what differs for one robot.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEnvOverride<H> {
    /// Architectures for this robot (replaces the top-level list).
    pub archs: Option<Vec<String>>,
    /// Epochs for this robot at full scale (Humanoid: 3000 in the paper).
    pub epochs: Option<u32>,
    /// Seed indices for this robot.
    pub seeds: Option<RawSeeds>,
    /// `DdpgConfig` overrides for this robot.
    pub hyperparameters: Option<H>,
    /// Physics options for this robot (field by field over the top-level `[physics]`).
    pub physics: Option<RawPhysics>,
}

/// `[physics]` / `[env."<robot>".physics]`: the model-level undoings of MuJoCo 1.50 -> 3.x
/// changes ([`Physics`](crate::env::Physics)); an unset field keeps the layer below.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPhysics {
    /// `"summed"` (default) or `"max"`.
    pub contact_margins: Option<crate::env::ContactMargins>,
    /// `"exact"` (default) or `"cylinder"`.
    pub capsule_inertia: Option<crate::env::CapsuleInertia>,
}

impl RawPhysics {
    /// `self` over `below`, field by field.
    pub fn over(self, below: crate::env::Physics) -> crate::env::Physics {
        crate::env::Physics {
            contact_margins: self.contact_margins.unwrap_or(below.contact_margins),
            capsule_inertia: self.capsule_inertia.unwrap_or(below.capsule_inertia),
        }
    }
}

/// `[profile.<name>]`: a scale at which to run the experiment.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawProfile<H> {
    /// Free text for humans.
    pub description: Option<String>,
    /// Epochs of every cell (replaces the file's, per-robot ones included).
    pub epochs: Option<u32>,
    /// Seed indices of every cell (replaces the file's).
    pub seeds: Option<RawSeeds>,
    /// Keep only the first N seeds of each cell.
    pub max_seeds: Option<u32>,
    /// `DdpgConfig` overrides applied last.
    pub hyperparameters: Option<H>,
    /// Per-robot overrides inside this profile.
    #[serde(default = "BTreeMap::new")]
    pub env: BTreeMap<String, RawProfileEnv<H>>,
}

/// `[profile.<name>.env."<robot>"]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawProfileEnv<H> {
    /// Epochs for this robot in this profile.
    pub epochs: Option<u32>,
    /// Seed indices for this robot in this profile.
    pub seeds: Option<RawSeeds>,
    /// `DdpgConfig` overrides for this robot in this profile.
    pub hyperparameters: Option<H>,
}

/// Seed indices as written: a list `[0, 1, 2]`, a half-open range `"0..10"` or an
/// inclusive one `"5..=10"`. Duplicates and emptiness are checked when resolving.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct RawSeeds(pub Vec<u32>);

impl<'de> Deserialize<'de> for RawSeeds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(SeedsVisitor)
    }
}

struct SeedsVisitor;

const SEEDS_EXPECTED: &str =
    "a list of seed indices like [0, 1, 2] or a range like \"0..10\" or \"5..=10\"";

impl<'de> Visitor<'de> for SeedsVisitor {
    type Value = RawSeeds;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(SEEDS_EXPECTED)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawSeeds, A::Error> {
        let mut out = Vec::new();
        while let Some(i) = seq.next_element::<i64>()? {
            out.push(seed_index(i).map_err(de::Error::custom)?);
        }
        Ok(RawSeeds(out))
    }

    fn visit_str<E: de::Error>(self, s: &str) -> Result<RawSeeds, E> {
        parse_range(s).map(RawSeeds).map_err(E::custom)
    }
}

fn seed_index(i: i64) -> Result<u32, String> {
    u32::try_from(i).map_err(|_| format!("seed index {i} is not in 0..={}", u32::MAX))
}

/// Parses `"a..b"` (half-open) or `"a..=b"` (inclusive).
pub(crate) fn parse_range(s: &str) -> Result<Vec<u32>, String> {
    let bad = || format!("invalid seed range \"{s}\": expected {SEEDS_EXPECTED}");
    let (a, b, inclusive) = if let Some((a, b)) = s.split_once("..=") {
        (a, b, true)
    } else if let Some((a, b)) = s.split_once("..") {
        (a, b, false)
    } else {
        return Err(bad());
    };
    let a: i64 = a.trim().parse().map_err(|_| bad())?;
    let b: i64 = b.trim().parse().map_err(|_| bad())?;
    let a = seed_index(a)?;
    let b = seed_index(b)?;
    Ok(if inclusive {
        (a..=b).collect()
    } else {
        (a..b).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_half_open_and_inclusive() {
        assert_eq!(parse_range("0..3").unwrap(), vec![0, 1, 2]);
        assert_eq!(parse_range("5..=7").unwrap(), vec![5, 6, 7]);
        assert_eq!(parse_range(" 2 .. 2").unwrap(), Vec::<u32>::new());
        assert!(parse_range("0-9").is_err());
        assert!(parse_range("-1..3").unwrap_err().contains("-1"));
    }
}
