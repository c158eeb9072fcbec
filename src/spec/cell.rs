//! The resolved cell: what a spec file becomes once validated and layered, and what a store
//! names its results by. [`CellSpec`] is everything that determines a run's results (its
//! canonical JSON is hashed into the cell's identity); [`Cell`] adds the seeds and budget asked
//! for; [`Experiment`] is one file at one profile.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::algorithm::Algorithm;
use super::hash::{CellHash, canonical_json};
use crate::arch::{Arch, ArchDecl, ArchForm};
use crate::ddpg::DdpgConfig;
use crate::env::{Physics, Robot};
use crate::ppo::PpoConfig;
use crate::sac::SacConfig;
use crate::td3::Td3Config;

/// Version of the resolved cell form; part of every cell's identity. Bump it when the meaning
/// of a resolved field changes without its value changing (so old runs stop matching).
/// Version 2 left the training budget (`epochs`) out of the identity: `wsrl store migrate`
/// renames a version-1 store's cells.
pub const CELL_SCHEMA_VERSION: u32 = 2;

/// How a run's seed is derived from its seed index (the original `main.py`:
/// `seed = 72314 + 347 * i`, MPI rank 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedRule {
    /// Seed of index 0.
    pub base: u64,
    /// Added per index.
    pub stride: u64,
}

impl SeedRule {
    /// The original code's rule.
    pub const ORIGINAL: SeedRule = SeedRule {
        base: 72314,
        stride: 347,
    };

    /// The seed of run `index`.
    pub fn derive(&self, index: u32) -> u64 {
        self.base + self.stride * u64::from(index)
    }
}

/// A cell's fully resolved form: everything that determines its results, and nothing else.
/// Its canonical JSON is the cell's identity ([`CellSpec::hash`]). Seeds are not part of it,
/// and neither is the training budget: nothing in the algorithm reads the total number of
/// epochs (`ddpg-spec.md` §10: `nb_epochs` only bounds the outer loop; no schedule, decay or
/// noise adaptation depends on it), so a 100-epoch run is the first tenth of the 1000-epoch
/// run of the same cell and seed, and extending it gives the same bits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CellSpecFields")]
pub struct CellSpec {
    /// [`CELL_SCHEMA_VERSION`] when resolved.
    pub schema: u32,
    /// The robot.
    pub env: Robot,
    /// The actor architecture.
    pub arch: Arch,
    /// A declared architecture's layers, so that its hash names what it is and a store read
    /// without its spec still knows them; `None` for the catalogue's, whose ids say it (so
    /// their cells keep the hashes they had before architectures could be declared).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arch_form: Option<ArchForm>,
    /// Seed index -> run seed.
    pub seed_rule: SeedRule,
    /// The algorithm and every hyperparameter; in the canonical form under the algorithm's
    /// name (`"ddpg": {...}`), as DDPG's config was before other algorithms.
    #[serde(flatten)]
    pub algorithm: Algorithm,
    /// Model-level physics options of the robot; left out of the canonical form when default,
    /// so cells that name none keep the hashes they had before the option existed.
    #[serde(default, skip_serializing_if = "Physics::is_default")]
    pub physics: Physics,
}

/// [`CellSpec`] as read, before its architecture's layers are joined to its handle.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CellSpecFields {
    schema: u32,
    env: Robot,
    arch: Arch,
    #[serde(default)]
    arch_form: Option<ArchForm>,
    seed_rule: SeedRule,
    #[serde(default)]
    ddpg: Option<DdpgConfig>,
    #[serde(default)]
    sac: Option<SacConfig>,
    #[serde(default)]
    ppo: Option<PpoConfig>,
    #[serde(default)]
    td3: Option<Td3Config>,
    #[serde(default)]
    physics: Physics,
}

impl TryFrom<CellSpecFields> for CellSpec {
    type Error = String;

    /// A stored cell of a declared architecture declares it (its layers were hashed with it).
    fn try_from(f: CellSpecFields) -> Result<Self, Self::Error> {
        let algorithm = match (f.ddpg, f.sac, f.ppo, f.td3) {
            (Some(c), None, None, None) => Algorithm::Ddpg(c),
            (None, Some(c), None, None) => Algorithm::Sac(c),
            (None, None, Some(c), None) => Algorithm::Ppo(c),
            (None, None, None, Some(c)) => Algorithm::Td3(c),
            (None, None, None, None) => {
                return Err("a cell names no algorithm (`ddpg`, `sac`, `ppo` or `td3`)".into());
            }
            _ => return Err("a cell names more than one algorithm".into()),
        };
        if let Some(form) = &f.arch_form {
            Arch::declare(ArchDecl {
                id: f.arch.id().to_string(),
                name: None,
                short_name: None,
                color: None,
                form: form.clone(),
            })
            .map_err(|e| e.to_string())?;
        }
        Ok(CellSpec {
            schema: f.schema,
            env: f.env,
            arch: f.arch,
            arch_form: f.arch_form,
            seed_rule: f.seed_rule,
            algorithm,
            physics: f.physics,
        })
    }
}

impl CellSpec {
    /// The canonical JSON this cell's identity is the hash of.
    pub fn canonical_json(&self) -> String {
        // A CellSpec only holds validated, finite values, and string keys.
        canonical_json(self).unwrap_or_else(|e| unreachable!("a resolved CellSpec: {e}"))
    }

    /// The cell's identity.
    pub fn hash(&self) -> CellHash {
        CellHash::of_canonical(&self.canonical_json())
    }

    /// Env steps of `epochs` epochs.
    pub fn steps_of(&self, epochs: u32) -> u64 {
        u64::from(epochs) * self.algorithm.steps_per_epoch() as u64
    }

    /// The DDPG config, if the cell trains with DDPG.
    pub fn ddpg(&self) -> Option<&DdpgConfig> {
        self.algorithm.ddpg()
    }
}

/// One cell of an experiment: a resolved spec, its hash, the seed indices to run and how far
/// to run them.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// The identity-bearing resolved form.
    pub spec: CellSpec,
    /// `spec.hash()`, computed once.
    pub hash: CellHash,
    /// Seed indices, ascending, unique, non-empty.
    pub seeds: Vec<u32>,
    /// Training epochs asked for (each `ddpg.steps_per_epoch()` env steps): how far each run
    /// goes, not what it is.
    pub epochs: u32,
}

impl Cell {
    /// Env steps of the training budget asked for.
    pub fn total_steps(&self) -> u64 {
        self.spec.steps_of(self.epochs)
    }

    /// `(seed index, derived seed)` of every run of this cell.
    pub fn runs(&self) -> impl Iterator<Item = (u32, u64)> + '_ {
        self.seeds
            .iter()
            .map(|&i| (i, self.spec.seed_rule.derive(i)))
    }
}

/// A resolved experiment file at one profile.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    /// The spec file.
    pub file: PathBuf,
    /// `name`, or the file stem.
    pub name: String,
    /// `description`, or empty.
    pub description: String,
    /// The profile the cells are resolved at.
    pub profile: String,
    /// That profile's description.
    pub profile_description: String,
    /// Every profile the file can be resolved at (built-in and its own), sorted.
    pub profiles: Vec<String>,
    /// The cells, robots in `envs` order, architectures in `archs` order.
    pub cells: Vec<Cell>,
}
