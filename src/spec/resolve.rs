//! Raw spec -> validated, fully resolved cells.
//!
//! Layers, lowest to highest precedence, for one cell (robot R, profile P):
//!
//! 1. built-in defaults ([`DdpgConfig::default`], [`DEFAULT_EPOCHS`], [`DEFAULT_SEEDS`]);
//! 2. the file's top level (`epochs`, `seeds`, `[hyperparameters]`);
//! 3. the file's `[env."R"]`;
//! 4. the profile P (built-in, then the file's `[profile.P]` on top of it, field by field);
//! 5. the profile's `[profile.P.env."R"]`;
//!
//! then `max_seeds` of P keeps the first N seeds. Every value is validated where it is
//! written, so an error names the key path the user typed.

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::path::Path;

use serde::Deserialize;

use super::algorithm::{ALGORITHMS, Hyper};
use super::cell::{CELL_SCHEMA_VERSION, Cell, CellSpec, Experiment, SeedRule};
use super::error::SpecError;
use super::keypath::{Ctx, KeyPath, parse_as};
use super::raw::{RawEnvOverride, RawProfile, RawProfileEnv, RawSeeds, RawSpec};
use crate::arch::Arch;
use crate::ddpg::DdpgConfig;
use crate::env::{Physics, Robot};
use crate::ppo::PpoConfig;
use crate::sac::SacConfig;
use crate::td3::Td3Config;

/// Epochs of a cell when neither the file nor the profile says (1000 = 1M env steps).
pub const DEFAULT_EPOCHS: u32 = 1000;

/// Seed indices when neither the file nor the profile says (the paper's 10 seeds).
pub const DEFAULT_SEEDS: Range<u32> = 0..10;

/// The profile used when neither the command line nor the file names one.
pub const DEFAULT_PROFILE: &str = "paper";

/// The built-in profiles, in the spec format itself; a file's `[profile.<name>]` with the same
/// name overrides them field by field.
pub const BUILTIN_PROFILES: &str = r#"
[profile.paper]
description = "the paper's scale: the epochs and seeds the file declares (default 1000 epochs, seeds 0..10)"

[profile.quick]
description = "100 epochs (100k env steps) and the first 3 seeds: a trend in hours, not days"
epochs = 100
max_seeds = 3

[profile.verdict]
description = "100 epochs (100k env steps) and all the file's seeds (10 in the paper files): the reproduction verdict's scale"
epochs = 100

[profile.smoke]
description = "2 epochs and the first 2 seeds: does every cell run end to end (about 1-3 s per epoch)"
epochs = 2
max_seeds = 2
"#;

// ---------------------------------------------------------------------------------------------
// Field checks

// ---------------------------------------------------------------------------------------------
// Layers

/// One layer of overrides, with where it was written.
#[derive(Clone, Debug)]
struct Layer {
    /// The table path of this layer (`env.Ant-v2`, `profile.quick`); root for the top level.
    path: KeyPath,
    epochs: Option<u32>,
    seeds: Option<Vec<u32>>,
    hyper: Option<toml::Table>,
}

#[derive(Clone, Debug)]
struct Profile {
    description: String,
    layers: Vec<Layer>,
    env: BTreeMap<Robot, Vec<Layer>>,
    max_seeds: Option<u32>,
}

fn deep_merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => deep_merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

fn check_epochs(ctx: &Ctx<'_>, at: &KeyPath, epochs: Option<u32>) -> Result<(), SpecError> {
    match epochs {
        Some(0) => Err(ctx.invalid(&at.key("epochs"), "must be at least 1, got 0")),
        _ => Ok(()),
    }
}

fn check_seeds(
    ctx: &Ctx<'_>,
    at: &KeyPath,
    seeds: &Option<RawSeeds>,
) -> Result<Option<Vec<u32>>, SpecError> {
    let Some(RawSeeds(list)) = seeds else {
        return Ok(None);
    };
    let path = at.key("seeds");
    if list.is_empty() {
        return Err(ctx.invalid(&path, "must not be empty"));
    }
    let mut seen = BTreeSet::new();
    for &i in list {
        if !seen.insert(i) {
            return Err(ctx.invalid(&path, format!("duplicate seed index {i}")));
        }
    }
    Ok(Some(seen.into_iter().collect()))
}

fn check_hyper<H: Hyper>(ctx: &Ctx<'_>, at: &KeyPath, h: &Option<H>) -> Result<(), SpecError> {
    if let Some(c) = h {
        c.check().map_err(|(field, problem)| {
            ctx.invalid(&at.key("hyperparameters").keys(field), problem)
        })?;
    }
    Ok(())
}

fn known_envs() -> String {
    Robot::ALL
        .iter()
        .map(|r| r.id())
        .collect::<Vec<_>>()
        .join(", ")
}

fn known_archs(declared: &BTreeMap<String, Arch>) -> String {
    Arch::ALL
        .iter()
        .map(|a| a.id())
        .chain(declared.keys().map(String::as_str))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Declares the file's `[architecture.<id>]` tables: id -> handle.
fn declare_archs(
    ctx: &Ctx<'_>,
    raw: &BTreeMap<String, super::raw::RawArchDecl>,
) -> Result<BTreeMap<String, Arch>, SpecError> {
    let mut out = BTreeMap::new();
    for (id, d) in raw {
        let p = KeyPath::root().key("architecture").key(id);
        let a = Arch::declare(d.decl(id)).map_err(|e| ctx.invalid(&p, e.to_string()))?;
        out.insert(id.clone(), a);
    }
    Ok(out)
}

fn parse_robot(ctx: &Ctx<'_>, path: &KeyPath, s: &str) -> Result<Robot, SpecError> {
    Robot::from_id(s)
        .ok_or_else(|| ctx.invalid(path, format!("unknown env `{s}` (known: {})", known_envs())))
}

fn parse_archs(
    ctx: &Ctx<'_>,
    path: &KeyPath,
    names: &[String],
    declared: &BTreeMap<String, Arch>,
) -> Result<Vec<(Arch, KeyPath)>, SpecError> {
    if names.is_empty() {
        return Err(ctx.invalid(path, "must not be empty"));
    }
    let mut out: Vec<(Arch, KeyPath)> = Vec::new();
    for (i, s) in names.iter().enumerate() {
        let p = path.index(i);
        // The catalogue's names, or an id this file declares (not one another file did).
        let a = Arch::from_catalogue(s)
            .or_else(|| declared.get(s.trim()).copied())
            .ok_or_else(|| {
                ctx.invalid(
                    &p,
                    format!(
                        "unknown arch `{s}` (known: {}; declare a new one with [architecture.{}])",
                        known_archs(declared),
                        s.trim()
                    ),
                )
            })?;
        if out.iter().any(|(b, _)| *b == a) {
            return Err(ctx.invalid(&p, format!("duplicate arch `{}`", a.id())));
        }
        out.push((a, p));
    }
    Ok(out)
}

/// Maps a `[...env."<robot>"]` table's keys to robots that the experiment has.
fn env_keys<'m, T>(
    ctx: &Ctx<'_>,
    at: &KeyPath,
    map: &'m BTreeMap<String, T>,
    envs: &[Robot],
) -> Result<Vec<(Robot, KeyPath, &'m T)>, SpecError> {
    let mut out: Vec<(Robot, KeyPath, &T)> = Vec::new();
    for (k, v) in map {
        let p = at.key("env").key(k);
        let r = parse_robot(ctx, &p, k)?;
        if !envs.contains(&r) {
            return Err(ctx.invalid(
                &p,
                format!(
                    "`{}` is not in `envs`: add it there or remove this section",
                    r.id()
                ),
            ));
        }
        if out.iter().any(|(o, _, _)| *o == r) {
            return Err(ctx.invalid(&p, format!("a second section for `{}`", r.id())));
        }
        out.push((r, p, v));
    }
    Ok(out)
}

/// Everything the untyped pass needs besides the tables.
struct Checked {
    envs: Vec<Robot>,
    archs: Vec<(Arch, KeyPath)>,
    env_archs: BTreeMap<Robot, Vec<(Arch, KeyPath)>>,
}

/// Validates the typed pass: every layer's values where they are written.
fn check_typed<H: Hyper>(
    ctx: &Ctx<'_>,
    raw: &RawSpec<H>,
    builtin_names: &[String],
) -> Result<Checked, SpecError> {
    let root = KeyPath::root();
    if raw.envs.is_empty() {
        return Err(ctx.invalid(&root.key("envs"), "must not be empty"));
    }
    let mut envs = Vec::new();
    for (i, s) in raw.envs.iter().enumerate() {
        let p = root.key("envs").index(i);
        let r = parse_robot(ctx, &p, s)?;
        if envs.contains(&r) {
            return Err(ctx.invalid(&p, format!("duplicate env `{}`", r.id())));
        }
        envs.push(r);
    }
    let declared = declare_archs(ctx, &raw.architecture)?;
    let archs = parse_archs(ctx, &root.key("archs"), &raw.archs, &declared)?;
    check_epochs(ctx, &root, raw.epochs)?;
    check_seeds(ctx, &root, &raw.seeds)?;
    check_hyper(ctx, &root, &raw.hyperparameters)?;

    let mut env_archs = BTreeMap::new();
    for (r, p, o) in env_keys(ctx, &root, &raw.env, &envs)? {
        let RawEnvOverride {
            archs,
            epochs,
            seeds,
            hyperparameters,
            physics: _,
        } = o;
        if let Some(a) = archs {
            env_archs.insert(r, parse_archs(ctx, &p.key("archs"), a, &declared)?);
        }
        check_epochs(ctx, &p, *epochs)?;
        check_seeds(ctx, &p, seeds)?;
        check_hyper(ctx, &p, hyperparameters)?;
    }

    for (name, prof) in &raw.profile {
        let p = root.key("profile").key(name);
        let RawProfile {
            description: _,
            epochs,
            seeds,
            max_seeds,
            hyperparameters,
            env,
        } = prof;
        check_epochs(ctx, &p, *epochs)?;
        check_seeds(ctx, &p, seeds)?;
        if *max_seeds == Some(0) {
            return Err(ctx.invalid(&p.key("max_seeds"), "must be at least 1, got 0"));
        }
        check_hyper(ctx, &p, hyperparameters)?;
        for (_, pe, o) in env_keys(ctx, &p, env, &envs)? {
            let RawProfileEnv {
                epochs,
                seeds,
                hyperparameters,
            } = o;
            check_epochs(ctx, &pe, *epochs)?;
            check_seeds(ctx, &pe, seeds)?;
            check_hyper(ctx, &pe, hyperparameters)?;
        }
    }

    let mut profiles: Vec<String> = builtin_names.to_vec();
    profiles.extend(raw.profile.keys().cloned());
    if let Some(d) = &raw.default_profile
        && !profiles.contains(d)
    {
        profiles.sort();
        profiles.dedup();
        return Err(ctx.invalid(
            &root.key("default_profile"),
            format!("unknown profile `{d}` (known: {})", profiles.join(", ")),
        ));
    }
    Ok(Checked {
        envs,
        archs,
        env_archs,
    })
}

/// The built-in profiles, parsed.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Builtins<H> {
    profile: BTreeMap<String, RawProfile<H>>,
}

fn builtins() -> Builtins<toml::Table> {
    toml::from_str(BUILTIN_PROFILES)
        .unwrap_or_else(|e| unreachable!("the built-in profiles parse (pinned by a test): {e}"))
}

fn seeds_of(s: &Option<RawSeeds>) -> Option<Vec<u32>> {
    s.as_ref().map(|RawSeeds(v)| {
        let set: BTreeSet<u32> = v.iter().copied().collect();
        set.into_iter().collect()
    })
}

fn add_profile(into: &mut Profile, at: &KeyPath, p: &RawProfile<toml::Table>, envs: &[Robot]) {
    if let Some(d) = &p.description {
        into.description = d.clone();
    }
    if p.max_seeds.is_some() {
        into.max_seeds = p.max_seeds;
    }
    into.layers.push(Layer {
        path: at.clone(),
        epochs: p.epochs,
        seeds: seeds_of(&p.seeds),
        hyper: p.hyperparameters.clone(),
    });
    for (k, e) in &p.env {
        // Keys were validated by the typed pass.
        if let Some(r) = Robot::from_id(k).filter(|r| envs.contains(r)) {
            into.env.entry(r).or_default().push(Layer {
                path: at.key("env").key(k),
                epochs: e.epochs,
                seeds: seeds_of(&e.seeds),
                hyper: e.hyperparameters.clone(),
            });
        }
    }
}

/// Parses and resolves a spec `text` read from `file` at `profile` (the file's
/// `default_profile`, else [`DEFAULT_PROFILE`], when `None`).
pub fn resolve_str(
    text: &str,
    file: &Path,
    profile: Option<&str>,
) -> Result<Experiment, SpecError> {
    let ctx = Ctx::new(file, text);
    // Which algorithm's config the hyperparameter tables are; a file that does not parse says
    // so in the typed pass, with its line.
    #[derive(Deserialize)]
    struct Which {
        algorithm: Option<toml::Value>,
    }
    let which = toml::from_str::<Which>(text).ok().and_then(|w| w.algorithm);
    match which.as_ref().map(|v| v.as_str()) {
        None | Some(Some("ddpg")) => resolve_as::<DdpgConfig>(&ctx, text, file, profile),
        Some(Some("sac")) => resolve_as::<SacConfig>(&ctx, text, file, profile),
        Some(Some("ppo")) => resolve_as::<PpoConfig>(&ctx, text, file, profile),
        Some(Some("td3")) => resolve_as::<Td3Config>(&ctx, text, file, profile),
        Some(other) => {
            let got = match other {
                Some(name) => format!("`{name}`"),
                None => format!("a {}", which.as_ref().map_or("value", |v| v.type_str())),
            };
            Err(ctx.invalid(
                &KeyPath::root().key("algorithm"),
                format!("unknown algorithm {got} (known: {})", ALGORITHMS.join(", ")),
            ))
        }
    }
}

/// [`resolve_str`] once the hyperparameter tables are known to be `H`'s.
fn resolve_as<H: Hyper>(
    ctx: &Ctx<'_>,
    text: &str,
    file: &Path,
    profile: Option<&str>,
) -> Result<Experiment, SpecError> {
    let builtin = builtins();
    let builtin_names: Vec<String> = builtin.profile.keys().cloned().collect();

    // Pass 1: every key and type against the real config, with toml's line/column.
    let typed: RawSpec<H> = parse_as(ctx, text)?;
    let checked = check_typed(ctx, &typed, &builtin_names)?;
    // Pass 2: which keys each layer sets.
    let raw: RawSpec<toml::Table> = parse_as(ctx, text)?;

    // Profiles: built-in, then the file's on top, field by field.
    let mut profiles: BTreeMap<String, Profile> = BTreeMap::new();
    for (name, p) in &builtin.profile {
        let entry = profiles.entry(name.clone()).or_insert_with(|| Profile {
            description: String::new(),
            layers: Vec::new(),
            env: BTreeMap::new(),
            max_seeds: None,
        });
        // Built-in layers are never reported (they are valid); give them their own path.
        add_profile(
            entry,
            &KeyPath::root().key("builtin-profile").key(name),
            p,
            &checked.envs,
        );
    }
    for (name, p) in &raw.profile {
        let entry = profiles.entry(name.clone()).or_insert_with(|| Profile {
            description: String::new(),
            layers: Vec::new(),
            env: BTreeMap::new(),
            max_seeds: None,
        });
        add_profile(
            entry,
            &KeyPath::root().key("profile").key(name),
            p,
            &checked.envs,
        );
    }
    let names: Vec<String> = profiles.keys().cloned().collect();
    let chosen = match profile {
        Some(p) => p.to_string(),
        None => raw
            .default_profile
            .clone()
            .unwrap_or_else(|| DEFAULT_PROFILE.to_string()),
    };
    let Some(prof) = profiles.get(&chosen) else {
        let path = if profile.is_some() {
            "--profile"
        } else {
            "default_profile"
        };
        return Err(ctx.invalid(
            &KeyPath::root().key(path),
            format!("unknown profile `{chosen}` (known: {})", names.join(", ")),
        ));
    };

    let top = Layer {
        path: KeyPath::root(),
        epochs: raw.epochs,
        seeds: seeds_of(&raw.seeds),
        hyper: raw.hyperparameters.clone(),
    };
    let mut file_env: BTreeMap<Robot, Layer> = BTreeMap::new();
    let mut raw_env_physics = BTreeMap::new();
    for (k, e) in &raw.env {
        if let Some(r) = Robot::from_id(k) {
            if let Some(p) = e.physics {
                raw_env_physics.insert(r, p);
            }
            file_env.insert(
                r,
                Layer {
                    path: KeyPath::root().key("env").key(k),
                    epochs: e.epochs,
                    seeds: seeds_of(&e.seeds),
                    hyper: e.hyperparameters.clone(),
                },
            );
        }
    }

    let defaults = toml::Table::try_from(H::default())
        .unwrap_or_else(|e| unreachable!("a default config serialises to TOML: {e}"));

    let mut cells = Vec::new();
    for &robot in &checked.envs {
        let mut chain: Vec<&Layer> = vec![&top];
        chain.extend(file_env.get(&robot));
        chain.extend(prof.layers.iter());
        chain.extend(prof.env.get(&robot).into_iter().flatten());

        let epochs = chain
            .iter()
            .rev()
            .find_map(|l| l.epochs)
            .unwrap_or(DEFAULT_EPOCHS);
        let mut seeds = chain
            .iter()
            .rev()
            .find_map(|l| l.seeds.clone())
            .unwrap_or_else(|| DEFAULT_SEEDS.collect());
        if let Some(n) = prof.max_seeds {
            seeds.truncate(n as usize);
        }
        let mut merged = defaults.clone();
        for l in &chain {
            if let Some(h) = &l.hyper {
                deep_merge(&mut merged, h);
            }
        }
        let hyper: H = toml::Value::Table(merged).try_into().map_err(|e| {
            // Each layer deserialised on its own in pass 1, so merging cannot break it.
            ctx.invalid(
                &KeyPath::root().key("hyperparameters"),
                format!("internal: {e}"),
            )
        })?;
        if let Err((fields, problem)) = hyper.check_cross() {
            // Blame the highest layer that sets one of the fields.
            let at = chain
                .iter()
                .rev()
                .find_map(|l| {
                    let h = l.hyper.as_ref()?;
                    fields
                        .iter()
                        .find(|f| h.contains_key(**f))
                        .map(|f| l.path.key("hyperparameters").key(f))
                })
                .unwrap_or_else(|| KeyPath::root().key("hyperparameters"));
            return Err(ctx.invalid(&at, format!("{problem} (for {})", robot.id())));
        }

        let mut physics = raw.physics.unwrap_or_default().over(Physics::default());
        if let Some(p) = raw_env_physics.get(&robot) {
            physics = p.over(physics);
        }

        let archs = checked.env_archs.get(&robot).unwrap_or(&checked.archs);
        for (arch, arch_path) in archs {
            if arch.is_mirrored() && robot.mirrored_parts().is_none() {
                let fit: Vec<&str> = Robot::ALL
                    .iter()
                    .filter(|r| r.mirrored_parts().is_some())
                    .map(|r| r.id())
                    .collect();
                return Err(ctx.invalid(
                    arch_path,
                    format!(
                        "`{}` does not fit `{}`: it needs mirrored body halves, which only {} has",
                        arch.id(),
                        robot.id(),
                        fit.join(", ")
                    ),
                ));
            }
            if let Err(e) = arch.layout(robot, hyper.actor_width()) {
                // A declared architecture's error is in its declaration.
                let at = if arch.is_catalogued() {
                    arch_path.clone()
                } else {
                    KeyPath::root().key("architecture").key(arch.id())
                };
                return Err(ctx.invalid(&at, format!("{e} (listed at `{}`)", arch_path.render())));
            }
            let spec = CellSpec {
                schema: CELL_SCHEMA_VERSION,
                env: robot,
                arch: *arch,
                arch_form: arch.declared_form(),
                seed_rule: SeedRule::ORIGINAL,
                algorithm: hyper.clone().into_algorithm(),
                physics,
            };
            let hash = spec.hash();
            cells.push(Cell {
                spec,
                hash,
                seeds: seeds.clone(),
                epochs,
            });
        }
    }

    let name = raw.name.clone().unwrap_or_else(|| {
        file.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    Ok(Experiment {
        file: file.to_path_buf(),
        name,
        description: raw.description.clone().unwrap_or_default(),
        profile: chosen,
        profile_description: prof.description.clone(),
        profiles: names,
        cells,
    })
}

/// Reads and resolves the spec file at `path`.
pub fn resolve_file(path: &Path, profile: Option<&str>) -> Result<Experiment, SpecError> {
    let text = std::fs::read_to_string(path).map_err(|source| SpecError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    resolve_str(&text, path, profile)
}
