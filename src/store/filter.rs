//! Which runs a command keeps: `--only KEY=VALUE` ([`RunFilter`], of `wsrl grid run` and
//! `wsrl store pack`) and `--spec FILE` ([`SpecRuns`], the runs an experiment plans, of
//! `wsrl store pack`), so a pack of one experiment's part takes no other experiment's runs.

use std::collections::BTreeSet;
use std::str::FromStr;

use super::manifest::Manifest;
use crate::spec::{CellHash, Experiment};

/// `--only KEY=VALUE` of `wsrl grid run` and `wsrl store pack`: keep runs whose `env`, `arch`,
/// `seed` (an index, or a range as in a spec: `3..10`, `3..=9`) or `cell` (hash prefix) is
/// VALUE.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunFilter {
    key: FilterKey,
    value: String,
    /// The seed indices a `seed=` filter keeps.
    seeds: Vec<u32>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FilterKey {
    Env,
    Arch,
    Seed,
    Cell,
}

impl FromStr for RunFilter {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| format!("--only {s}: expected KEY=VALUE"))?;
        let key = match k.trim().to_ascii_lowercase().as_str() {
            "env" => FilterKey::Env,
            "arch" => FilterKey::Arch,
            "seed" => FilterKey::Seed,
            "cell" => FilterKey::Cell,
            _ => {
                return Err(format!(
                    "--only {s}: unknown key '{k}' (known: env, arch, seed, cell)"
                ));
            }
        };
        let value = v.trim().to_string();
        let seeds = match key {
            FilterKey::Seed if value.contains("..") => {
                crate::spec::parse_range(&value).map_err(|e| format!("--only {s}: {e}"))?
            }
            FilterKey::Seed => value.parse::<u32>().into_iter().collect(),
            _ => Vec::new(),
        };
        let known = match key {
            FilterKey::Env => crate::env::Robot::from_id(&value).is_some(),
            // A layout a spec declares is known only once that spec is read (after the
            // command line): any name, matched when the runs are.
            FilterKey::Arch => !value.is_empty(),
            FilterKey::Seed => !seeds.is_empty() || value.contains(".."),
            FilterKey::Cell => !value.is_empty() && value.bytes().all(|b| b.is_ascii_hexdigit()),
        };
        if !known {
            return Err(format!("--only {s}: '{value}' is not a valid {k}"));
        }
        Ok(RunFilter { key, value, seeds })
    }
}

impl std::fmt::Display for RunFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let k = match self.key {
            FilterKey::Env => "env",
            FilterKey::Arch => "arch",
            FilterKey::Seed => "seed",
            FilterKey::Cell => "cell",
        };
        write!(f, "{k}={}", self.value)
    }
}

impl RunFilter {
    /// Whether the run of `m` passes.
    pub fn matches(&self, m: &Manifest) -> bool {
        self.matches_run(m.cell.env, m.cell.arch, &m.cell_hash, m.seed_index)
    }

    /// Whether seed `seed_index` of the cell `hash` (robot `env`, actor `arch`) passes.
    pub fn matches_run(
        &self,
        env: crate::env::Robot,
        arch: crate::arch::Arch,
        hash: &crate::spec::CellHash,
        seed_index: u32,
    ) -> bool {
        match self.key {
            FilterKey::Env => crate::env::Robot::from_id(&self.value) == Some(env),
            FilterKey::Arch => crate::arch::Arch::from_id(&self.value) == Some(arch),
            FilterKey::Seed => self.seeds.contains(&seed_index),
            FilterKey::Cell => hash.to_hex().starts_with(&self.value.to_ascii_lowercase()),
        }
    }
}

/// The runs (cell and seed index) of one or more experiments at their profiles: what
/// `wsrl store pack --spec FILE [--profile P]` keeps.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SpecRuns {
    /// `spec=<file>@<profile>` of each experiment, for the pack's history.
    labels: Vec<String>,
    runs: BTreeSet<(CellHash, u32)>,
}

impl SpecRuns {
    /// Every run the experiments plan: each cell's seeds.
    pub fn of(experiments: &[Experiment]) -> Self {
        let mut out = SpecRuns::default();
        for e in experiments {
            out.labels
                .push(format!("spec={}@{}", e.file.display(), e.profile));
            for c in &e.cells {
                out.runs.extend(c.seeds.iter().map(|&s| (c.hash, s)));
            }
        }
        out
    }

    /// Whether the run of `m` is one of them.
    pub fn contains(&self, m: &Manifest) -> bool {
        self.runs.contains(&(m.cell_hash, m.seed_index))
    }

    /// `spec=<file>@<profile>`, one per experiment.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn filters_parse_as_grid_only_does_and_refuse_nonsense() {
        for (given, shown) in [
            ("env=Ant-v2", "env=Ant-v2"),
            ("arch=baseline", "arch=baseline"),
            ("seed=3", "seed=3"),
            ("cell=0241d04fc855", "cell=0241d04fc855"),
            ("ENV = Ant-v2", "env=Ant-v2"),
        ] {
            let f: RunFilter = given.parse().unwrap_or_else(|e| panic!("{given}: {e}"));
            assert_eq!(f.to_string(), shown);
        }
        for bad in [
            "env",
            "robot=Ant-v2",
            "env=Octopus-v2",
            "seed=x",
            "cell=xyz",
            "cell=",
        ] {
            assert!(bad.parse::<RunFilter>().is_err(), "{bad}");
        }
    }

    #[test]
    fn spec_runs_are_the_cells_seeds_at_the_profile() {
        let spec = "name = \"two\"\nenvs = [\"Walker2d-v2\", \"Ant-v2\"]\narchs = [\"baseline\"]\nepochs = 3\nseeds = \"0..2\"\n";
        let e = crate::spec::resolve_str(spec, Path::new("two.toml"), None).expect("resolves");
        let r = SpecRuns::of(std::slice::from_ref(&e));
        assert_eq!(r.runs.len(), 4);
        assert!(r.runs.contains(&(e.cells[1].hash, 1)));
        assert!(!r.runs.contains(&(e.cells[1].hash, 2)));
        assert_eq!(r.labels(), [format!("spec=two.toml@{}", e.profile)]);
    }
}
