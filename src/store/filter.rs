//! Which runs a command keeps: `--only KEY=VALUE` ([`RunFilter`], of `wsrl grid run` and
//! `wsrl store pack`) and `--spec FILE` ([`SpecRuns`], the runs an experiment plans, of
//! `wsrl store pack`), so a pack of one experiment's part takes no other experiment's runs.

use std::collections::BTreeMap;
use std::str::FromStr;

use super::manifest::Manifest;
use crate::spec::{CellHash, Experiment};

/// `--only KEY=VALUE` of `wsrl grid run` and `wsrl store pack`: keep runs whose `env`, `arch`,
/// `seed` (an index, or a range as in a spec: `3..10`, `3..=9`) or `cell` (hash prefix) is
/// VALUE, or any of a comma list of values (`arch=baseline,commander1-controller2`,
/// `seed=0..3,7`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunFilter {
    key: FilterKey,
    /// The values as given, any of which a run may match.
    values: Vec<String>,
    /// The seed indices a `seed=` filter keeps, one list per value.
    seeds: Vec<Vec<u32>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FilterKey {
    Env,
    Arch,
    Seed,
    Cell,
}

impl FilterKey {
    fn name(self) -> &'static str {
        match self {
            FilterKey::Env => "env",
            FilterKey::Arch => "arch",
            FilterKey::Seed => "seed",
            FilterKey::Cell => "cell",
        }
    }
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
        let values: Vec<String> = v.split(',').map(|p| p.trim().to_string()).collect();
        let mut seeds = Vec::new();
        for value in &values {
            let kept = match key {
                FilterKey::Seed if value.contains("..") => {
                    crate::spec::parse_range(value).map_err(|e| format!("--only {s}: {e}"))?
                }
                FilterKey::Seed => value.parse::<u32>().into_iter().collect(),
                _ => Vec::new(),
            };
            let known = match key {
                FilterKey::Env => crate::env::Robot::from_id(value).is_some(),
                // A layout a spec declares is known only once that spec is read (after the
                // command line): any name here, checked against the plan by `unmatched`.
                FilterKey::Arch => !value.is_empty(),
                FilterKey::Seed => !kept.is_empty() || value.contains(".."),
                FilterKey::Cell => {
                    !value.is_empty() && value.bytes().all(|b| b.is_ascii_hexdigit())
                }
            };
            if !known {
                return Err(format!("--only {s}: '{value}' is not a valid {k}"));
            }
            seeds.push(kept);
        }
        Ok(RunFilter { key, values, seeds })
    }
}

impl std::fmt::Display for RunFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.key.name(), self.values.join(","))
    }
}

/// One run as a filter sees it: robot, actor, cell hash, seed index.
pub type RunKey<'a> = (
    crate::env::Robot,
    crate::arch::Arch,
    &'a crate::spec::CellHash,
    u32,
);

impl RunFilter {
    /// Whether the run of `m` passes.
    pub fn matches(&self, m: &Manifest) -> bool {
        self.matches_run(m.cell.env, m.cell.arch, &m.cell_hash, m.seed_index)
    }

    /// Whether seed `seed_index` of the cell `hash` (robot `env`, actor `arch`) passes: it
    /// matches one of the values.
    pub fn matches_run(
        &self,
        env: crate::env::Robot,
        arch: crate::arch::Arch,
        hash: &crate::spec::CellHash,
        seed_index: u32,
    ) -> bool {
        (0..self.values.len()).any(|i| self.value_matches(i, (env, arch, hash, seed_index)))
    }

    fn value_matches(&self, i: usize, (env, arch, hash, seed_index): RunKey<'_>) -> bool {
        let value = &self.values[i];
        match self.key {
            FilterKey::Env => crate::env::Robot::from_id(value) == Some(env),
            FilterKey::Arch => crate::arch::Arch::from_id(value) == Some(arch),
            FilterKey::Seed => self.seeds[i].contains(&seed_index),
            FilterKey::Cell => hash.to_hex().starts_with(&value.to_ascii_lowercase()),
        }
    }

    /// Checks that each value names at least one of `runs` (every run a command could act on,
    /// before any filter): a typo (`arch=basline`) or a value of another plan would otherwise
    /// keep nothing, and a long grid would silently do nothing. The error names the filter,
    /// the value and what the runs have.
    pub fn check_names_some<'a>(
        &self,
        runs: impl Iterator<Item = RunKey<'a>> + Clone,
    ) -> Result<(), String> {
        let missing: Vec<&str> = (0..self.values.len())
            .filter(|&i| !runs.clone().any(|r| self.value_matches(i, r)))
            .map(|i| self.values[i].as_str())
            .collect();
        if missing.is_empty() {
            return Ok(());
        }
        let mut have: Vec<String> = Vec::new();
        for (env, arch, hash, seed) in runs {
            let v = match self.key {
                FilterKey::Env => env.id().to_string(),
                FilterKey::Arch => arch.id().to_string(),
                FilterKey::Seed => seed.to_string(),
                FilterKey::Cell => hash.short(),
            };
            if !have.contains(&v) {
                have.push(v);
            }
        }
        let have = if self.key == FilterKey::Seed {
            let mut s: Vec<u32> = have.iter().filter_map(|v| v.parse().ok()).collect();
            s.sort_unstable();
            seed_list(&s)
        } else if have.is_empty() {
            "none".to_string()
        } else {
            have.join(", ")
        };
        let k = self.key.name();
        let named = missing
            .iter()
            .map(|m| format!("'{m}'"))
            .collect::<Vec<_>>()
            .join(", ");
        Err(format!(
            "--only {self}: {named} names no {k} of this plan, which has {k} {have}"
        ))
    }
}

/// Every run `experiments` plan, as filters see them (for [`RunFilter::check_names_some`]).
pub fn runs_of(experiments: &[Experiment]) -> impl Iterator<Item = RunKey<'_>> + Clone {
    experiments.iter().flat_map(|e| {
        e.cells.iter().flat_map(|c| {
            c.seeds
                .iter()
                .map(move |&s| (c.spec.env, c.spec.arch, &c.hash, s))
        })
    })
}

/// `0..10`, or `0..3, 5, 7..9` (half-open ranges, as specs write them).
fn seed_list(sorted: &[u32]) -> String {
    if sorted.is_empty() {
        return "none".to_string();
    }
    let mut parts = Vec::new();
    let mut start = sorted[0];
    let mut prev = start;
    for &s in &sorted[1..] {
        if s == prev + 1 {
            prev = s;
            continue;
        }
        parts.push(range_text(start, prev));
        start = s;
        prev = s;
    }
    parts.push(range_text(start, prev));
    parts.join(", ")
}

fn range_text(a: u32, b: u32) -> String {
    if a == b {
        a.to_string()
    } else {
        format!("{a}..{}", b + 1)
    }
}

/// The runs (cell and seed index) of one or more experiments at their profiles: what
/// `wsrl store pack --spec FILE [--profile P]` keeps.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SpecRuns {
    /// `spec=<file>@<profile>` of each experiment, for the pack's history.
    labels: Vec<String>,
    /// Each run and the epochs its experiment asks of it.
    runs: BTreeMap<(CellHash, u32), u32>,
}

impl SpecRuns {
    /// Every run the experiments plan: each cell's seeds.
    pub fn of(experiments: &[Experiment]) -> Self {
        let mut out = SpecRuns::default();
        for e in experiments {
            out.labels
                .push(format!("spec={}@{}", e.file.display(), e.profile));
            for c in &e.cells {
                for &s in &c.seeds {
                    let epochs = out.runs.entry((c.hash, s)).or_insert(0);
                    *epochs = (*epochs).max(c.epochs);
                }
            }
        }
        out
    }

    /// Whether the run of `m` is one of them.
    pub fn contains(&self, m: &Manifest) -> bool {
        self.runs.contains_key(&(m.cell_hash, m.seed_index))
    }

    /// The epochs the experiments ask of the run of `m` (the largest, if several do): a run
    /// done to fewer (a 100-epoch run of a 1000-epoch profile) is not yet theirs.
    pub fn epochs(&self, m: &Manifest) -> Option<u32> {
        self.runs.get(&(m.cell_hash, m.seed_index)).copied()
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
    fn a_comma_list_keeps_any_of_its_values() {
        let spec = "envs = [\"Walker2d-v2\", \"Ant-v2\"]\narchs = [\"baseline\", \"commander1-controller2\", \"commander2-controller2\"]\nepochs = 3\nseeds = \"0..10\"\n";
        let e = crate::spec::resolve_str(spec, Path::new("t.toml"), None).expect("resolves");
        let kept = |filter: &str| -> usize {
            let f: RunFilter = filter.parse().unwrap_or_else(|e| panic!("{filter}: {e}"));
            runs_of(std::slice::from_ref(&e))
                .filter(|&(env, arch, hash, seed)| f.matches_run(env, arch, hash, seed))
                .count()
        };
        assert_eq!(kept("arch=baseline"), 20);
        assert_eq!(kept("arch=baseline,commander1-controller2"), 40);
        assert_eq!(kept("arch = baseline , commander2-controller2"), 40);
        assert_eq!(kept("seed=0..3,7"), 6 * 4);
        assert_eq!(kept("env=Ant-v2,Walker2d-v2"), 60);
        let shown: RunFilter = "arch=baseline, commander1-controller2".parse().unwrap();
        assert_eq!(shown.to_string(), "arch=baseline,commander1-controller2");
        assert!("env=Ant-v2,Octopus-v2".parse::<RunFilter>().is_err());
        assert!("seed=1,x".parse::<RunFilter>().is_err());
    }

    #[test]
    fn a_value_that_names_nothing_in_the_plan_is_refused_with_what_it_has() {
        let spec = "envs = [\"Ant-v2\"]\narchs = [\"baseline\", \"commander1-controller2\"]\nepochs = 3\nseeds = \"0..5\"\n";
        let e = crate::spec::resolve_str(spec, Path::new("t.toml"), None).expect("resolves");
        let check = |filter: &str| {
            let f: RunFilter = filter.parse().unwrap();
            f.check_names_some(runs_of(std::slice::from_ref(&e)))
        };
        assert!(check("arch=baseline,commander1-controller2").is_ok());
        assert!(check("seed=0..5").is_ok());
        let typo = check("arch=basline").unwrap_err();
        assert_eq!(
            typo,
            "--only arch=basline: 'basline' names no arch of this plan, which has arch \
             baseline, commander1-controller2"
        );
        // One good value does not excuse a bad one.
        let one_bad = check("arch=baseline,commander2-controller2").unwrap_err();
        assert!(
            one_bad.contains("'commander2-controller2' names no arch"),
            "{one_bad}"
        );
        let env = check("env=Walker2d-v2").unwrap_err();
        assert!(env.ends_with("which has env Ant-v2"), "{env}");
        let seeds = check("seed=5..10,2").unwrap_err();
        assert!(seeds.contains("'5..10' names no seed"), "{seeds}");
        assert!(seeds.ends_with("which has seed 0..5"), "{seeds}");
        assert!(check(&format!("cell={}", e.cells[1].hash.short())).is_ok());
    }

    #[test]
    fn seed_lists_read_as_ranges() {
        assert_eq!(seed_list(&[0, 1, 2, 3]), "0..4");
        assert_eq!(seed_list(&[0, 1, 2, 5, 7, 8]), "0..3, 5, 7..9");
        assert_eq!(seed_list(&[]), "none");
    }

    #[test]
    fn spec_runs_are_the_cells_seeds_at_the_profile() {
        let spec = "name = \"two\"\nenvs = [\"Walker2d-v2\", \"Ant-v2\"]\narchs = [\"baseline\"]\nepochs = 3\nseeds = \"0..2\"\n";
        let e = crate::spec::resolve_str(spec, Path::new("two.toml"), None).expect("resolves");
        let r = SpecRuns::of(std::slice::from_ref(&e));
        assert_eq!(r.runs.len(), 4);
        assert_eq!(r.runs.get(&(e.cells[1].hash, 1)), Some(&3));
        assert!(!r.runs.contains_key(&(e.cells[1].hash, 2)));
        assert_eq!(r.labels(), [format!("spec=two.toml@{}", e.profile)]);
    }
}
