//! Properties of spec resolution and cell identity.

use std::path::Path;

use super::*;
use crate::arch::Arch;
use crate::ddpg::DdpgConfig;
use crate::env::Robot;

fn resolve(text: &str) -> Experiment {
    resolve_str(text, Path::new("t.toml"), None).unwrap_or_else(|e| panic!("{e}"))
}

fn resolve_at(text: &str, profile: &str) -> Experiment {
    resolve_str(text, Path::new("t.toml"), Some(profile)).unwrap_or_else(|e| panic!("{e}"))
}

fn err(text: &str) -> SpecError {
    match resolve_str(text, Path::new("t.toml"), None) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

fn hashes(e: &Experiment) -> Vec<String> {
    e.cells.iter().map(|c| c.hash.to_hex()).collect()
}

const BASE: &str = r#"
envs = ["Ant-v2"]
archs = ["baseline"]
"#;

fn one_hash(text: &str) -> CellHash {
    let e = resolve(text);
    assert_eq!(e.cells.len(), 1);
    e.cells[0].hash
}

#[test]
fn builtin_profiles_parse_and_defaults_are_valid() {
    let e = resolve(BASE);
    assert_eq!(e.profiles, ["paper", "quick", "smoke", "verdict"]);
    assert_eq!(e.profile, "paper");
    algorithm::check_ddpg(&DdpgConfig::default()).unwrap();
    let c = &e.cells[0];
    assert_eq!(c.epochs, DEFAULT_EPOCHS);
    assert_eq!(c.seeds, (0..10).collect::<Vec<_>>());
    assert_eq!(c.spec.ddpg(), Some(&DdpgConfig::default()));
    assert_eq!(c.total_steps(), 1_000_000);
}

#[test]
fn seeds_derive_as_the_original_main_py() {
    let e = resolve(BASE);
    let runs: Vec<(u32, u64)> = e.cells[0].runs().collect();
    assert_eq!(runs[0], (0, 72314));
    assert_eq!(runs[3], (3, 73355));
    assert_eq!(runs[7], (7, 74743));
}

/// Pins the canonical form of the default cell. If this fails, every existing run's hash
/// changed: that is right when a resolved field was added or its meaning changed (then bump
/// CELL_SCHEMA_VERSION if the values alone do not show it), wrong otherwise.
#[test]
fn canonical_form_of_the_default_cell_is_pinned() {
    let e = resolve(BASE);
    let c = &e.cells[0];
    assert_eq!(
        c.spec.canonical_json(),
        concat!(
            r#"{"arch":"baseline","ddpg":{"actor_lr":0.0001,"actor_width":128,"batch_size":128,"#,
            r#""critic_l2":0.01,"critic_l2_output":true,"critic_lr":0.001,"critic_width":64,"#,
            r#""cycles_per_epoch":20,"eval_episodes":5,"gamma":0.995,"layer_norm":true,"#,
            r#""layer_norm_eps":1e-12,"memory_limit":1000000,"normalize_observations":true,"#,
            r#""normalize_returns":false,"obs_clip":5.0,"param_noise":{"adaptation_interval":50,"#,
            r#""adoption_coefficient":1.01,"desired_distance":0.2,"initial_sigma":0.2,"#,
            r#""refresh":"episode-end"},"reward_scale":1.0,"rollout_steps":50,"tau":0.01,"#,
            r#""timeout_terminal":true,"train_steps":25},"env":"Ant-v2","#,
            r#""schema":2,"seed_rule":{"base":72314,"stride":347}}"#
        )
    );
    assert_eq!(c.hash, CellHash::of_canonical(&c.spec.canonical_json()));
    assert_eq!(c.hash.short().len(), 12);
}

#[test]
fn reordering_and_reformatting_do_not_change_hashes() {
    let a = r#"
name = "a"
envs = ["Ant-v2", "Walker2d-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 500
[hyperparameters]
gamma = 0.99
param_noise.initial_sigma = 0.1
[env."Walker2d-v2"]
epochs = 700
"#;
    let b = r#"
# comments, other order, inline tables, aliases, integer for a float
archs = [ "balanced",   "none" ]  # fork names
envs = [
  "Walker2d",
  "Ant",
]
env = { Walker2d = { epochs = 700 } }
hyperparameters = { param_noise = { initial_sigma = 1e-1 }, gamma = 9.9e-1 }
epochs = 500
name = "b"
description = "names and descriptions are not part of a cell"
"#;
    let mut ha = hashes(&resolve(a));
    let mut hb = hashes(&resolve(b));
    assert_eq!(ha.len(), 4);
    ha.sort();
    hb.sort();
    assert_eq!(ha, hb);
}

#[test]
fn spelling_defaults_explicitly_does_not_change_the_hash() {
    let explicit = r#"
envs = ["Ant-v2"]
archs = ["baseline"]
epochs = 1000
seeds = "0..10"
[hyperparameters]
gamma = 0.995
tau = 0.01
obs_clip = 5          # an integer where the default is 5.0
memory_limit = 1_000_000
[hyperparameters.param_noise]
refresh = "episode-end"
initial_sigma = 0.2
[profile.paper]
"#;
    assert_eq!(one_hash(BASE), one_hash(explicit));
}

#[test]
fn seeds_and_profile_names_are_not_part_of_the_identity() {
    let other = format!("{BASE}seeds = [3, 1]\n[profile.mine]\n");
    let e = resolve_at(&other, "mine");
    assert_eq!(e.cells[0].seeds, [1, 3]);
    assert_eq!(e.cells[0].hash, one_hash(BASE));
}

/// Every leaf of `DdpgConfig` is part of the identity: changing any one of them, through the
/// spec file, changes the hash. A new field is covered without editing this test.
#[test]
fn changing_any_hyperparameter_changes_the_hash() {
    let base = one_hash(BASE);
    let defaults = toml::Table::try_from(DdpgConfig::default()).unwrap();
    let mut leaves = Vec::new();
    fn walk(t: &toml::Table, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
        for (k, v) in t {
            let p = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(t, &p, out),
                _ => out.push((p, v.clone())),
            }
        }
    }
    walk(&defaults, "", &mut leaves);
    assert!(leaves.len() >= 25, "{leaves:?}");
    for (key, value) in leaves {
        let candidates: Vec<String> = match &value {
            toml::Value::Boolean(b) => vec![(!b).to_string()],
            toml::Value::Integer(i) => vec![(i + 1).to_string(), (i - 1).to_string()],
            toml::Value::Float(x) => vec![format!("{:?}", x * 1.5), format!("{:?}", x * 0.5)],
            toml::Value::String(s) if s == "episode-end" => vec!["\"cycle\"".into()],
            toml::Value::String(_) => vec!["\"episode-end\"".into()],
            other => panic!("unexpected leaf {key} = {other}"),
        };
        let mut changed = false;
        for c in candidates {
            let text = format!("{BASE}[hyperparameters]\n{key} = {c}\n");
            if let Ok(e) = resolve_str(&text, Path::new("t.toml"), None) {
                assert_ne!(e.cells[0].hash, base, "{key} = {c} did not change the hash");
                changed = true;
                break;
            }
        }
        assert!(changed, "no valid change found for {key}");
    }
}

#[test]
fn env_and_arch_are_part_of_the_identity_and_epochs_are_not() {
    let base = one_hash(BASE);
    assert_ne!(
        one_hash("envs = [\"Walker2d-v2\"]\narchs = [\"baseline\"]"),
        base
    );
    assert_ne!(
        one_hash("envs = [\"Ant-v2\"]\narchs = [\"commander2-controller1\"]"),
        base
    );
    // The budget is how far a run goes, not what it is (issue 17): a 999-epoch run is a
    // prefix of the 1000-epoch one.
    assert_eq!(one_hash(&format!("{BASE}epochs = 999")), base);
    assert_eq!(resolve(&format!("{BASE}epochs = 999")).cells[0].epochs, 999);
}

#[test]
fn per_env_overrides_and_profiles_layer_in_order() {
    let text = r#"
envs = ["Ant-v2", "Humanoid-v2"]
archs = ["baseline"]
seeds = "0..10"
[hyperparameters]
train_steps = 50
[env."Humanoid-v2"]
epochs = 3000
seeds = "5..=10"
hyperparameters.gamma = 0.99
[profile.quick]
max_seeds = 2
[profile.quick.env.Humanoid]
epochs = 300
[profile.fast]
epochs = 10
hyperparameters.train_steps = 5
"#;
    let paper = resolve(text);
    let (ant, hum) = (&paper.cells[0], &paper.cells[1]);
    assert_eq!(
        (ant.spec.env, ant.epochs, ant.seeds.len()),
        (Robot::ANT, 1000, 10)
    );
    assert_eq!((hum.spec.env, hum.epochs), (Robot::HUMANOID, 3000));
    assert_eq!(hum.seeds, [5, 6, 7, 8, 9, 10]);
    assert_eq!(
        (
            ant.spec.ddpg().unwrap().gamma,
            hum.spec.ddpg().unwrap().gamma
        ),
        (0.995, 0.99)
    );
    assert_eq!(hum.spec.ddpg().unwrap().train_steps, 50);

    // The file's quick keeps the built-in's epochs = 100 and overrides max_seeds.
    let quick = resolve_at(text, "quick");
    assert_eq!(quick.cells[0].epochs, 100);
    assert_eq!(quick.cells[0].seeds, [0, 1]);
    assert_eq!(quick.cells[1].epochs, 300);
    assert_eq!(quick.cells[1].seeds, [5, 6]);
    assert!(quick.profile_description.contains("100 epochs"));

    let smoke = resolve_at(text, "smoke");
    assert!(
        smoke
            .cells
            .iter()
            .all(|c| c.epochs == 2 && c.seeds.len() == 2)
    );

    let fast = resolve_at(text, "fast");
    assert!(
        fast.cells
            .iter()
            .all(|c| c.epochs == 10 && c.spec.ddpg().unwrap().train_steps == 5)
    );
    assert_eq!(fast.cells[1].spec.ddpg().unwrap().gamma, 0.99);
}

#[test]
fn per_env_archs_replace_the_top_level_list() {
    let text = r#"
envs = ["Ant-v2", "Humanoid-v2"]
archs = ["baseline"]
[env."Humanoid-v2"]
archs = ["baseline", "mirrored-deep"]
"#;
    let e = resolve(text);
    let cells: Vec<(Robot, Arch)> = e.cells.iter().map(|c| (c.spec.env, c.spec.arch)).collect();
    assert_eq!(
        cells,
        [
            (Robot::ANT, Arch::BASELINE),
            (Robot::HUMANOID, Arch::BASELINE),
            (Robot::HUMANOID, Arch::MIRRORED_DEEP)
        ]
    );
}

#[test]
fn default_profile_from_the_file_and_the_cli_overrides_it() {
    let text = format!("{BASE}default_profile = \"smoke\"\n");
    assert_eq!(resolve(&text).cells[0].epochs, 2);
    assert_eq!(resolve_at(&text, "paper").cells[0].epochs, 1000);
}

#[test]
fn every_float_field_rejects_nan_and_infinity() {
    let defaults = toml::Table::try_from(DdpgConfig::default()).unwrap();
    let mut floats = Vec::new();
    for (k, v) in &defaults {
        match v {
            toml::Value::Float(_) => floats.push(k.clone()),
            toml::Value::Table(t) => floats.extend(
                t.iter()
                    .filter(|(_, v)| v.is_float())
                    .map(|(k2, _)| format!("{k}.{k2}")),
            ),
            _ => {}
        }
    }
    assert!(floats.len() >= 10, "{floats:?}");
    for key in floats {
        for bad in ["nan", "inf", "-inf"] {
            let e = err(&format!("{BASE}[hyperparameters]\n{key} = {bad}\n"));
            assert_eq!(e.key_path(), format!("hyperparameters.{key}"), "{e}");
        }
    }
}

#[test]
fn errors_carry_key_paths_and_locations() {
    let e = err(&format!("{BASE}[hyperparameters]\ngamm = 0.9\n"));
    assert_eq!(e.key_path(), "hyperparameters.gamm");
    assert!(
        matches!(
            e,
            SpecError::Syntax {
                location: Some(_),
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.problem().contains("unknown field `gamm`"), "{e}");

    let e = err(&format!(
        "{BASE}[hyperparameters.param_noise]\ninitial_sigma = \"big\"\n"
    ));
    assert_eq!(e.key_path(), "hyperparameters.param_noise.initial_sigma");

    let e = err(&format!("{BASE}[hyperparameters]\ngamma = 1.5\n"));
    assert_eq!(e.key_path(), "hyperparameters.gamma");
    assert_eq!(e.problem(), "must be in (0, 1], got 1.5");
    let s = e.to_string();
    assert!(
        s.starts_with("t.toml:5:9: hyperparameters.gamma: must be in (0, 1], got 1.5"),
        "{s}"
    );

    let e = err("envs = [\"Ant-v2\", \"Hopper-v2\"]\narchs = [\"baseline\"]\n");
    assert_eq!(e.key_path(), "envs[1]");
    assert!(
        e.problem()
            .contains("Walker2d-v2, HalfCheetah-v2, Ant-v2, Humanoid-v2"),
        "{e}"
    );
    assert!(e.to_string().starts_with("t.toml:1:19: "), "{e}");

    let e = err(&format!("{BASE}[env.Ant]\nepochs = 0\n"));
    assert_eq!(e.key_path(), "env.Ant.epochs");

    let e = err("archs = [\"baseline\"]\n");
    assert!(e.problem().contains("missing field `envs`"), "{e}");
    assert!(
        matches!(e, SpecError::Syntax { location: None, .. }),
        "{e:?}"
    );

    let e = err(&format!(
        "{BASE}[profile.mine.hyperparameters]\nbatch_size = 0\n"
    ));
    assert_eq!(e.key_path(), "profile.mine.hyperparameters.batch_size");
}

#[test]
fn cross_field_errors_blame_the_layer_that_set_them() {
    let e = err(&format!(
        "{BASE}[profile.paper.hyperparameters]\nmemory_limit = 64\n"
    ));
    assert_eq!(e.key_path(), "profile.paper.hyperparameters.memory_limit");
    assert!(e.problem().contains("exceeds memory_limit 64"), "{e}");
}

#[test]
fn mirrored_architectures_fit_only_humanoid() {
    let e =
        err("envs = [\"Humanoid-v2\", \"Ant-v2\"]\narchs = [\"baseline\", \"mirrored-shallow\"]\n");
    assert_eq!(e.key_path(), "archs[1]");
    assert!(e.problem().contains("does not fit `Ant-v2`"), "{e}");
    assert!(e.problem().contains("Humanoid-v2"), "{e}");
    let ok = resolve("envs = [\"Humanoid-v2\"]\narchs = [\"mirrored-shallow\", \"mirrored-deep\"]");
    assert_eq!(ok.cells.len(), 2);
}

fn shipped(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments")
        .join(name)
}

#[test]
fn shipped_figure_files_resolve_to_the_paper_grids() {
    let f3 = resolve_file(&shipped("paper/figure3.toml"), None).unwrap();
    assert_eq!(f3.cells.len(), 16);
    for c in &f3.cells {
        let epochs = if c.spec.env == Robot::HUMANOID {
            3000
        } else {
            1000
        };
        assert_eq!(c.epochs, epochs, "{:?}", c.spec.env);
        assert_eq!(c.seeds, (0..10).collect::<Vec<_>>());
        assert_eq!(c.spec.ddpg(), Some(&DdpgConfig::default()));
    }
    let f5 = resolve_file(&shipped("paper/figure5.toml"), None).unwrap();
    assert_eq!(f5.cells.len(), 4);
    // The same cell in two files is the same cell: its runs are shared.
    let c2c2 = |e: &Experiment| {
        e.cells
            .iter()
            .find(|c| c.spec.env == Robot::ANT && c.spec.arch == Arch::COMMANDER2_CONTROLLER2)
            .map(|c| c.hash)
    };
    assert_eq!(c2c2(&f3), c2c2(&f5));
    let m = resolve_file(&shipped("paper/humanoid-mirrored.toml"), None).unwrap();
    assert_eq!(m.cells.len(), 3);
    assert!(m.cells.iter().all(|c| c.epochs == 3000));

    let smoke = resolve_file(&shipped("smoke.toml"), None).unwrap();
    assert_eq!(smoke.profile, "smoke");
    assert_eq!(smoke.cells.len(), 16);
    assert!(
        smoke
            .cells
            .iter()
            .all(|c| c.epochs <= 3 && c.seeds.len() == 2)
    );
    // smoke.toml is figure 3 at another default scale: at paper scale, the same cells.
    let smoke_at_paper = resolve_file(&shipped("smoke.toml"), Some("paper")).unwrap();
    assert_eq!(hashes(&smoke_at_paper), hashes(&f3));
    for p in ["paper", "quick", "smoke", "verdict"] {
        resolve_file(&shipped("paper/figure3.toml"), Some(p)).unwrap();
    }
    // The verdict profile is the quick cells with every seed: the same hashes, 10 seeds.
    let quick = resolve_file(&shipped("paper/figure3.toml"), Some("quick")).unwrap();
    let verdict = resolve_file(&shipped("paper/figure3.toml"), Some("verdict")).unwrap();
    assert_eq!(hashes(&verdict), hashes(&quick));
    assert!(
        verdict
            .cells
            .iter()
            .all(|c| c.seeds.len() == 10 && c.epochs == 100)
    );
}

#[test]
fn physics_options_name_their_own_cells_and_default_ones_keep_the_hash() {
    let plain = one_hash(BASE);
    let explicit_default = one_hash(&format!(
        "{BASE}[physics]\ncontact_margins = \"summed\"\ncapsule_inertia = \"exact\"\n"
    ));
    assert_eq!(plain, explicit_default);
    let e = resolve(&format!(
        "{BASE}[physics]\ncapsule_inertia = \"cylinder\"\n\
         [env.\"Ant-v2\".physics]\ncontact_margins = \"max\"\n"
    ));
    let p = e.cells[0].spec.physics;
    assert_eq!(p, crate::env::Physics::MUJOCO_150);
    assert_ne!(e.cells[0].hash, plain);
    let json = e.cells[0].spec.canonical_json();
    assert!(
        json.contains("\"physics\":{\"capsule_inertia\":\"cylinder\",\"contact_margins\":\"max\"}"),
        "{json}"
    );
    assert!(
        !resolve(BASE).cells[0]
            .spec
            .canonical_json()
            .contains("physics")
    );
    let bad = err(&format!("{BASE}[physics]\ncontact_margins = \"min\"\n"));
    assert!(bad.to_string().contains("contact_margins"), "{bad}");
    assert!(bad.to_string().contains("summed"), "{bad}");
}

#[test]
fn a_stored_cell_of_a_declared_architecture_brings_its_layers() {
    // As a manifest holds it, read by a process that never resolved the declaring spec.
    let e = resolve(
        "envs = [\"Ant-v2\"]\narchs = [\"cell-roundtrip\"]\n\
         [architecture.cell-roundtrip]\ncommander = [32]\ncontrollers = \"parts\"\n",
    );
    let json = e.cells[0].spec.canonical_json();
    assert!(
        json.contains(r#""arch":"cell-roundtrip","arch_form":{"commander":[32],"controller_hidden":0,"controllers":"parts"}"#),
        "{json}"
    );
    let unseen = json.replace("cell-roundtrip", "cell-roundtrip-unseen");
    let back: CellSpec = serde_json::from_str(&unseen).unwrap();
    assert_eq!(back.arch.id(), "cell-roundtrip-unseen");
    let layout = back.arch.layout(crate::env::Robot::ANT, 128).unwrap();
    assert_eq!(layout.trunk, vec![32]);
    assert_eq!(back.canonical_json(), unseen);
    // A catalogue id with layers is not a stored cell of this release.
    let forged = resolve(BASE).cells[0].spec.canonical_json().replace(
        r#""arch":"baseline""#,
        r#""arch":"baseline","arch_form":{"commander":2,"controllers":"none"}"#,
    );
    let e = serde_json::from_str::<CellSpec>(&forged).unwrap_err();
    assert!(e.to_string().contains("paper's architectures"), "{e}");
}

#[test]
fn algorithm_sac_reads_its_own_hyperparameters_and_names_its_cells_apart() {
    let sac = r#"
algorithm = "sac"
envs = ["HalfCheetah-v2"]
archs = ["baseline"]
[hyperparameters]
batch_size = 64
"#;
    let e = resolve_str(sac, Path::new("s.toml"), None).expect("resolves");
    let c = &e.cells[0];
    let Algorithm::Sac(cfg) = &c.spec.algorithm else {
        panic!("a SAC cell: {:?}", c.spec.algorithm)
    };
    assert_eq!((cfg.batch_size, cfg.learning_starts), (64, 10_000));
    assert!(c.spec.canonical_json().contains("\"sac\":{"));
    // The same robot and architecture under DDPG: its form names `ddpg`, as before there
    // was a choice, and a different hash.
    let ddpg = resolve_str(
        "envs = [\"HalfCheetah-v2\"]\narchs = [\"baseline\"]\n",
        Path::new("d.toml"),
        None,
    )
    .expect("resolves");
    let d = &ddpg.cells[0];
    assert!(d.spec.canonical_json().contains("\"ddpg\":{"));
    assert!(!d.spec.canonical_json().contains("algorithm"));
    assert_ne!(d.hash, c.hash);
    let explicit = resolve_str(
        "algorithm = \"ddpg\"\nenvs = [\"HalfCheetah-v2\"]\narchs = [\"baseline\"]\n",
        Path::new("d.toml"),
        None,
    )
    .expect("resolves");
    assert_eq!(explicit.cells[0].hash, d.hash);
    // A stored SAC cell reads back as itself.
    let back: CellSpec = serde_json::from_str(&c.spec.canonical_json()).expect("reads back");
    assert_eq!(&back, &c.spec);
}

#[test]
fn algorithm_errors_name_the_field() {
    let err = |text: &str| {
        resolve_str(text, Path::new("bad.toml"), None)
            .expect_err("refused")
            .to_string()
    };
    let e = err("algorithm = \"ppo2\"\nenvs = [\"Ant-v2\"]\narchs = [\"baseline\"]\n");
    assert!(e.contains("bad.toml") && e.contains("algorithm"), "{e}");
    assert!(
        e.contains("unknown algorithm `ppo2`") && e.contains("ddpg, sac, ppo"),
        "{e}"
    );
    // A DDPG field under SAC is an unknown key of SAC's config, named with its table.
    let e = err(
        "algorithm = \"sac\"\nenvs = [\"Ant-v2\"]\narchs = [\"baseline\"]\n[hyperparameters]\nactor_lr = 1e-3\n",
    );
    assert!(
        e.contains("hyperparameters") && e.contains("actor_lr"),
        "{e}"
    );
    let e = err(
        "algorithm = \"sac\"\nenvs = [\"Ant-v2\"]\narchs = [\"baseline\"]\n[hyperparameters]\ntau = 2.0\n",
    );
    assert!(e.contains("hyperparameters.tau"), "{e}");
    let e = err(
        "algorithm = \"ppo\"\nenvs = [\"Ant-v2\"]\narchs = [\"baseline\"]\n[env.\"Ant-v2\".hyperparameters]\nn_steps = 0\n",
    );
    assert!(e.contains("env.Ant-v2.hyperparameters.n_steps"), "{e}");
}

#[test]
fn algorithm_td3_reads_its_own_hyperparameters_and_its_cells_read_back_with_their_hash() {
    let text = |extra: &str| {
        format!(
            "algorithm = \"td3\"\nenvs = [\"HalfCheetah-v2\"]\narchs = [\"baseline\"]\n\
             [hyperparameters]\nactor_widths = [64, 32]\n{extra}"
        )
    };
    let e = resolve_str(&text(""), Path::new("t.toml"), None).expect("resolves");
    let c = &e.cells[0];
    let Algorithm::Td3(cfg) = &c.spec.algorithm else {
        panic!("a TD3 cell: {:?}", c.spec.algorithm)
    };
    assert_eq!(cfg.actor_widths, [64, 32]);
    assert_eq!((cfg.learning_starts, cfg.policy_delay), (10_000, 2));
    assert!(c.spec.canonical_json().contains("\"td3\":{"));
    let back: CellSpec = serde_json::from_str(&c.spec.canonical_json()).expect("reads back");
    assert_eq!((&back, back.hash()), (&c.spec, c.hash));
    // A default spelled out is the same cell; another value another.
    assert_eq!(one_hash(&text("policy_delay = 2\n")), c.hash);
    assert_ne!(one_hash(&text("target_noise_clip = 0.4\n")), c.hash);
    let e = resolve_str(&text("policy_delay = 0\n"), Path::new("t.toml"), None).unwrap_err();
    assert!(
        e.to_string().contains("hyperparameters.policy_delay"),
        "{e}"
    );
}
