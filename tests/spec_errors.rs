//! Malformed experiment specs, each through the real binary: exit code 2 and one message
//! naming the file, the key path and the problem. Plus the shipped experiment files.

use std::path::{Path, PathBuf};
use std::process::Command;

use wsrl::spec::{SpecError, resolve_file};

const GRID: &str = "envs = [\"Ant-v2\"]\narchs = [\"baseline\"]\n";

struct Case {
    /// Names the regression, and the temp file (`<name>.toml`).
    name: &'static str,
    text: String,
    /// Extra arguments after the file.
    args: &'static [&'static str],
    /// The key path the message must name.
    path: &'static str,
    /// Fragments of the problem.
    problem: &'static [&'static str],
}

fn case(
    name: &'static str,
    text: impl Into<String>,
    path: &'static str,
    problem: &'static [&'static str],
) -> Case {
    Case {
        name,
        text: text.into(),
        args: &[],
        path,
        problem,
    }
}

fn cases() -> Vec<Case> {
    vec![
        case(
            "unknown_top_level_key",
            format!("{GRID}nmae = \"x\"\n"),
            "nmae",
            &["unknown field `nmae`"],
        ),
        case(
            "misspelt_hyperparameter",
            format!("{GRID}[hyperparameters]\ngamm = 0.99\n"),
            "hyperparameters.gamm",
            &["unknown field `gamm`", "expected one of", "`gamma`"],
        ),
        case(
            "unknown_nested_param_noise_key",
            format!("{GRID}[hyperparameters.param_noise]\nsigma = 0.1\n"),
            "hyperparameters.param_noise.sigma",
            &["unknown field `sigma`"],
        ),
        case(
            "string_where_a_float_goes",
            format!("{GRID}[hyperparameters]\ngamma = \"high\"\n"),
            "hyperparameters.gamma",
            &["invalid type: string \"high\", expected f64"],
        ),
        case(
            "float_epochs",
            format!("{GRID}epochs = 1.5\n"),
            "epochs",
            &["invalid type: floating point `1.5`"],
        ),
        case(
            "negative_epochs",
            format!("{GRID}epochs = -3\n"),
            "epochs",
            &["invalid value: integer `-3`"],
        ),
        case(
            "zero_epochs",
            format!("{GRID}epochs = 0\n"),
            "epochs",
            &["must be at least 1, got 0"],
        ),
        case(
            "unknown_env_lists_the_known_ones",
            "envs = [\"Ant-v2\", \"Hopper-v2\"]\narchs = [\"baseline\"]\n",
            "envs[1]",
            &[
                "unknown env `Hopper-v2`",
                "known: Walker2d-v2, HalfCheetah-v2, Ant-v2, Humanoid-v2",
            ],
        ),
        case(
            "unknown_arch_lists_the_known_ones",
            "envs = [\"Ant-v2\"]\narchs = [\"commander3-controller3\"]\n",
            "archs[0]",
            &[
                "unknown arch `commander3-controller3`",
                "known: baseline, commander2-controller1",
            ],
        ),
        case(
            "mirrored_arch_on_ant",
            "envs = [\"Ant-v2\"]\narchs = [\"baseline\", \"mirrored-deep\"]\n",
            "archs[1]",
            &[
                "`mirrored-deep` does not fit `Ant-v2`",
                "only Humanoid-v2 has",
            ],
        ),
        case(
            "mirrored_arch_in_a_per_env_list",
            "envs = [\"Walker2d-v2\"]\narchs = [\"baseline\"]\n[env.Walker2d]\narchs = [\"mirrored-shallow\"]\n",
            "env.Walker2d.archs[0]",
            &["does not fit `Walker2d-v2`"],
        ),
        case(
            "empty_seed_list",
            format!("{GRID}seeds = []\n"),
            "seeds",
            &["must not be empty"],
        ),
        case(
            "empty_seed_range",
            format!("{GRID}seeds = \"3..3\"\n"),
            "seeds",
            &["must not be empty"],
        ),
        case(
            "duplicate_seeds",
            format!("{GRID}seeds = [1, 2, 1]\n"),
            "seeds",
            &["duplicate seed index 1"],
        ),
        case(
            "negative_seed",
            format!("{GRID}seeds = [0, -1]\n"),
            "seeds",
            &["seed index -1"],
        ),
        case(
            "malformed_seed_range",
            format!("{GRID}seeds = \"0-9\"\n"),
            "seeds",
            &["invalid seed range \"0-9\""],
        ),
        case(
            "gamma_above_one",
            format!("{GRID}[hyperparameters]\ngamma = 1.5\n"),
            "hyperparameters.gamma",
            &["must be in (0, 1], got 1.5"],
        ),
        case(
            "zero_batch_size",
            format!("{GRID}[hyperparameters]\nbatch_size = 0\n"),
            "hyperparameters.batch_size",
            &["must be at least 1, got 0"],
        ),
        case(
            "negative_learning_rate",
            format!("{GRID}[hyperparameters]\nactor_lr = -1e-4\n"),
            "hyperparameters.actor_lr",
            &["must be a finite number > 0, got -0.0001"],
        ),
        case(
            "nan_sigma",
            format!("{GRID}hyperparameters.param_noise.initial_sigma = nan\n"),
            "hyperparameters.param_noise.initial_sigma",
            &["got NaN"],
        ),
        case(
            "adoption_coefficient_not_above_one",
            format!("{GRID}[hyperparameters.param_noise]\nadoption_coefficient = 0.99\n"),
            "hyperparameters.param_noise.adoption_coefficient",
            &["must be a finite number > 1"],
        ),
        case(
            "unknown_noise_refresh",
            format!("{GRID}[hyperparameters.param_noise]\nrefresh = \"sometimes\"\n"),
            "hyperparameters.param_noise.refresh",
            &[
                "unknown variant `sometimes`",
                "expected `episode-end` or `cycle`",
            ],
        ),
        case(
            "batch_larger_than_memory",
            format!("{GRID}[hyperparameters]\nmemory_limit = 100\nbatch_size = 128\n"),
            "hyperparameters.batch_size",
            &["batch_size 128 exceeds memory_limit 100"],
        ),
        case(
            "env_section_for_an_env_not_in_envs",
            format!("{GRID}[env.\"Humanoid-v2\"]\nepochs = 3000\n"),
            "env.Humanoid-v2",
            &["`Humanoid-v2` is not in `envs`"],
        ),
        case(
            "unknown_env_in_a_profile",
            format!("{GRID}[profile.quick.env.Hopper]\nepochs = 5\n"),
            "profile.quick.env.Hopper",
            &["unknown env `Hopper`"],
        ),
        case(
            "wrong_key_in_an_env_section",
            format!("{GRID}[env.Ant]\nepoch = 5\n"),
            "env.Ant.epoch",
            &["unknown field `epoch`", "`epochs`"],
        ),
        case(
            "zero_max_seeds",
            format!("{GRID}[profile.tiny]\nmax_seeds = 0\n"),
            "profile.tiny.max_seeds",
            &["must be at least 1, got 0"],
        ),
        case(
            "unknown_default_profile",
            format!("{GRID}default_profile = \"huge\"\n"),
            "default_profile",
            &["unknown profile `huge`", "known: paper, quick, smoke"],
        ),
        Case {
            name: "unknown_profile_on_the_command_line",
            text: format!("{GRID}[profile.mine]\nepochs = 5\n"),
            args: &["--profile", "huge"],
            path: "--profile",
            problem: &["unknown profile `huge`", "known: mine, paper, quick, smoke"],
        },
        case(
            "duplicate_env_by_alias",
            "envs = [\"Ant\", \"Ant-v2\"]\narchs = [\"baseline\"]\n",
            "envs[1]",
            &["duplicate env `Ant-v2`"],
        ),
        case(
            "empty_archs",
            "envs = [\"Ant-v2\"]\narchs = []\n",
            "archs",
            &["must not be empty"],
        ),
    ]
}

fn temp_dir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).expect("write spec");
    p
}

fn wsrl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_wsrl"))
        .args(args)
        .output()
        .expect("run wsrl")
}

#[test]
fn every_malformed_spec_exits_2_naming_file_key_and_problem() {
    let dir = temp_dir();
    let all = cases();
    assert!(all.len() >= 15);
    let mut names: Vec<&str> = all.iter().map(|c| c.name).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), all.len(), "case names must be distinct");
    for c in &all {
        let file = write(dir.path(), c.name, &c.text);
        let file_s = file.display().to_string();
        for sub in ["hash", "show"] {
            let mut args = vec!["spec", sub, file_s.as_str()];
            args.extend(c.args);
            let out = wsrl(&args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.code(),
                Some(2),
                "{}: {sub}: exit code; stderr:\n{stderr}",
                c.name
            );
            assert!(out.stdout.is_empty(), "{}: printed to stdout", c.name);
            let first = stderr.lines().next().unwrap_or_default();
            assert!(
                first.contains(&file_s),
                "{}: file name missing in: {first}",
                c.name
            );
            assert!(
                first.contains(&format!(": {}: ", c.path)),
                "{}: key path `{}` missing in: {first}",
                c.name,
                c.path
            );
            for p in c.problem {
                assert!(
                    stderr.contains(p),
                    "{}: `{p}` missing in:\n{stderr}",
                    c.name
                );
            }
        }
    }
}

#[test]
fn errors_written_in_the_file_point_at_line_and_column() {
    let dir = temp_dir();
    let file = write(
        dir.path(),
        "located",
        &format!("{GRID}[hyperparameters]\ngamma = 1.5\n"),
    );
    let out = wsrl(&["spec", "hash", &file.display().to_string()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("{}:4:9: hyperparameters.gamma:", file.display())),
        "{stderr}"
    );
    assert!(stderr.contains("4 | gamma = 1.5"), "{stderr}");
    assert!(stderr.contains("  |         ^^^"), "{stderr}");
}

#[test]
fn toml_syntax_errors_keep_tomls_line_and_column() {
    let dir = temp_dir();
    let file = write(
        dir.path(),
        "syntax",
        "envs = [\"Ant-v2\"\narchs = [\"baseline\"]\n",
    );
    let out = wsrl(&["spec", "hash", &file.display().to_string()]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&format!("{}:", file.display())), "{stderr}");
    assert!(
        stderr.lines().next().unwrap_or_default().contains(".toml:"),
        "{stderr}"
    );
    assert!(stderr.contains(" | "), "no source excerpt: {stderr}");
}

#[test]
fn a_missing_file_exits_2() {
    let out = wsrl(&["spec", "hash", "/nonexistent/spec.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/nonexistent/spec.toml: cannot read"),
        "{stderr}"
    );
}

#[test]
fn library_errors_expose_file_key_path_and_problem() {
    let dir = temp_dir();
    for c in cases().iter().filter(|c| c.args.is_empty()) {
        let file = write(dir.path(), c.name, &c.text);
        let e = resolve_file(&file, None).expect_err(c.name);
        assert_eq!(e.file(), file, "{}", c.name);
        assert_eq!(e.key_path(), c.path, "{}: {e}", c.name);
        assert!(
            c.problem
                .iter()
                .any(|p| e.problem().contains(p) || e.to_string().contains(p)),
            "{}: {e}",
            c.name
        );
    }
    let file = write(dir.path(), "typed", &format!("{GRID}epochs = \"many\"\n"));
    assert!(matches!(
        resolve_file(&file, None),
        Err(SpecError::Syntax {
            location: Some(_),
            ..
        })
    ));
    let file = write(
        dir.path(),
        "semantic",
        &format!("{GRID}[hyperparameters]\ntau = 0\n"),
    );
    match resolve_file(&file, None) {
        Err(SpecError::Invalid {
            path,
            problem,
            location: Some(l),
            ..
        }) => {
            assert_eq!(path, "hyperparameters.tau");
            assert_eq!(problem, "must be in (0, 1], got 0");
            assert_eq!((l.line, l.column), (4, 7));
        }
        other => panic!("{other:?}"),
    }
}

fn shipped() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
    let mut out = Vec::new();
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("experiments/") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_shipped_experiment_parses_at_every_builtin_profile() {
    let files = shipped();
    assert!(files.len() >= 4, "{files:?}");
    for f in &files {
        for profile in [None, Some("paper"), Some("quick"), Some("smoke")] {
            let e = resolve_file(f, profile).unwrap_or_else(|e| panic!("{e}"));
            assert!(!e.cells.is_empty());
        }
        let out = wsrl(&["spec", "hash", &f.display().to_string()]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn hash_prints_one_line_per_cell_and_show_json_agrees() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/paper/figure3.toml");
    let f = f.display().to_string();
    let out = wsrl(&["spec", "hash", &f]);
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 16);
    let first: Vec<&str> = lines[0].split(' ').collect();
    assert_eq!(first.len(), 3);
    assert_eq!(first[0].len(), 12);
    assert!(first[0].chars().all(|c| c.is_ascii_hexdigit()));
    assert_eq!(&first[1..], ["Walker2d-v2", "baseline"]);

    let out = wsrl(&["spec", "show", &f, "--json", "--profile", "quick"]);
    assert_eq!(out.status.code(), Some(0));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON document");
    assert_eq!(doc["profile"], "quick");
    let cells = doc["cells"].as_array().expect("cells");
    assert_eq!(cells.len(), 16);
    assert_eq!(cells[0]["epochs"], 100);
    assert_eq!(cells[0]["seeds"], serde_json::json!([0, 1, 2]));
    assert_eq!(
        cells[0]["run_seeds"],
        serde_json::json!([72314, 72661, 73008])
    );
    assert_eq!(cells[0]["spec"]["ddpg"]["gamma"], 0.995);
    let full = cells[0]["hash"].as_str().expect("hash");
    assert_eq!(full.len(), 64);
    // Profiles change epochs, which are not part of a cell's identity: the quick cell is the
    // paper one, run less far.
    assert_eq!(&full[..12], first[0]);

    let out = wsrl(&["spec", "show", &f]);
    let text = String::from_utf8(out.stdout).expect("utf-8");
    assert!(text.contains("16 cells, 160 runs"), "{text}");
    assert!(text.contains("param_noise.initial_sigma = 0.2"), "{text}");
    assert!(
        text.contains("epochs   3000 (3000000 env steps; not part of the hash)"),
        "{text}"
    );
}
