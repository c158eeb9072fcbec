//! `wsrl env`: list the robots, describe one, or roll one out as JSON lines.
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::EXIT_BAD_INPUT;
use crate::env::{
    Env, EnvRng, RewardTerms, Robot, RobotEnv, TIME_LIMIT, assets_dir, make_env, mujoco_version,
};

/// ChaCha stream of the reset noise in `env rollout` (the training env's stream id).
const RESET_STREAM: u64 = 4;
/// ChaCha stream of the random actions in `env rollout`.
const ACTION_STREAM: u64 = 101;

/// `wsrl env ...`
#[derive(Debug, Args)]
pub struct EnvCmd {
    /// What to do.
    #[command(subcommand)]
    pub action: EnvAction,
}

/// The `env` subcommands.
#[derive(Debug, Subcommand)]
pub enum EnvAction {
    /// List the robots with their dimensions.
    List {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Describe one robot: dimensions, actuators, body-part groups, timing, model file.
    Info {
        /// The env, e.g. `Ant-v2` or `Ant`.
        env: Robot,
        /// Model file to describe instead of the default one.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run one episode and print JSON lines: the reset state, then one line per step.
    Rollout(RolloutArgs),
}

/// Arguments of `wsrl env rollout`.
#[derive(Debug, Args)]
pub struct RolloutArgs {
    /// The env, e.g. `Walker2d-v2`.
    #[arg(long)]
    pub env: Robot,
    /// Seed of the reset noise and of the random actions.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Steps to run at most (default: every row of `--actions`, else the time limit).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Headerless CSV of actions: one row per step, one column per actuator.
    #[arg(long)]
    pub actions: Option<PathBuf>,
    /// Model file instead of the default one.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// JSON `{"qpos": [...], "qvel": [...]}` to start from instead of the reset noise.
    #[arg(long = "qpos-qvel")]
    pub qpos_qvel: Option<PathBuf>,
    /// Write the lines here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A failure with its exit code.
#[derive(Debug)]
struct Failure {
    code: i32,
    msg: String,
}

fn bad(msg: impl Into<String>) -> Failure {
    Failure {
        code: EXIT_BAD_INPUT,
        msg: msg.into(),
    }
}

fn io_failure(path: &str, e: std::io::Error) -> Failure {
    Failure {
        code: 1,
        msg: format!("writing {path}: {e}"),
    }
}

/// Runs an `env` subcommand and returns the exit code (2 for bad input).
pub fn run(cmd: EnvCmd) -> i32 {
    let result = match cmd.action {
        EnvAction::List { json } => list(json),
        EnvAction::Info { env, model, json } => info(env, model.as_deref(), json),
        EnvAction::Rollout(args) => rollout(&args),
    };
    match result {
        Ok(()) => 0,
        Err(f) => {
            eprintln!("error: {}", f.msg);
            f.code
        }
    }
}

fn list(as_json: bool) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    let rows: Vec<Value> = Robot::ALL
        .iter()
        .map(|r| {
            json!({"id": r.id(), "obs_dim": r.obs_dim(), "act_dim": r.act_dim(),
                   "frame_skip": r.frame_skip(), "model_file": r.model_file()})
        })
        .collect();
    let text = if as_json {
        format!("{}\n", Value::Array(rows))
    } else {
        let mut s = format!(
            "{:<16} {:>4} {:>4} {:>5}  model\n",
            "env", "obs", "act", "skip"
        );
        for r in Robot::ALL {
            s += &format!(
                "{:<16} {:>4} {:>4} {:>5}  {}\n",
                r.id(),
                r.obs_dim(),
                r.act_dim(),
                r.frame_skip(),
                r.model_file()
            );
        }
        s
    };
    out.write_all(text.as_bytes())
        .map_err(|e| io_failure("stdout", e))
}

/// The provenance entry of `model` in `assets_dir()/../SOURCES.json`, if any.
fn model_source(model: &Path) -> Value {
    let assets = assets_dir();
    let Ok(rel) = model.strip_prefix(&assets) else {
        return Value::Null;
    };
    let Some(parent) = assets.parent() else {
        return Value::Null;
    };
    let Ok(text) = std::fs::read_to_string(parent.join("SOURCES.json")) else {
        return Value::Null;
    };
    let Ok(sources) = serde_json::from_str::<Value>(&text) else {
        return Value::Null;
    };
    sources
        .get(rel.to_string_lossy().as_ref())
        .cloned()
        .unwrap_or(Value::Null)
}

fn info(robot: Robot, model: Option<&Path>, as_json: bool) -> Result<(), Failure> {
    let env = make_env(robot, model).map_err(|e| bad(e.to_string()))?;
    let sim = env.sim();
    let parts = |ps: &[crate::env::BodyPart]| -> Value {
        ps.iter()
            .map(|p| json!({"name": p.name, "groups": p.groups, "width": p.width}))
            .collect()
    };
    let ctrlrange: Vec<[f64; 2]> = sim.model().actuator_ctrlrange().to_vec();
    let v = json!({
        "id": robot.id(),
        "obs_dim": robot.obs_dim(),
        "act_dim": robot.act_dim(),
        "actuators": robot.actuator_names(),
        "parts": parts(robot.parts()),
        "mirrored_parts": robot.mirrored_parts().map(parts),
        "timestep": sim.timestep(),
        "frame_skip": robot.frame_skip(),
        "dt": sim.dt(),
        "time_limit": TIME_LIMIT,
        "action_range": [-robot.action_high(), robot.action_high()],
        "ctrlrange": ctrlrange,
        "model": sim.path().display().to_string(),
        "source": model_source(sim.path()),
        "mujoco": mujoco_version(),
    });
    let text = if as_json {
        format!("{v:#}\n")
    } else {
        let mut s = String::new();
        for (k, val) in v.as_object().expect("built as an object") {
            s += &format!("{k:<15} {val}\n");
        }
        s
    };
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .map_err(|e| io_failure("stdout", e))
}

/// Reads a headerless CSV of `width` columns of finite numbers, row-major.
fn read_actions(path: &Path, width: usize) -> Result<Vec<f64>, Failure> {
    let name = path.display();
    let file =
        File::open(path).map_err(|e| bad(format!("cannot open actions file {name}: {e}")))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(file);
    let mut out = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| bad(format!("actions file {name}: {e}")))?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != width {
            return Err(bad(format!(
                "actions file {name} line {line}: {} columns, expected {width} (one per actuator)",
                record.len()
            )));
        }
        for (col, field) in record.iter().enumerate() {
            let x: f64 = field.trim().parse().map_err(|_| {
                bad(format!(
                    "actions file {name} line {line} column {}: '{field}' is not a number",
                    col + 1
                ))
            })?;
            if !x.is_finite() {
                return Err(bad(format!(
                    "actions file {name} line {line} column {}: '{field}' is not finite",
                    col + 1
                )));
            }
            out.push(x);
        }
    }
    if out.is_empty() {
        return Err(bad(format!("actions file {name} has no rows")));
    }
    Ok(out)
}

/// Line 1 of a rollout (a struct, so the fields keep this order).
#[derive(Serialize)]
struct ResetLine<'a> {
    qpos: &'a [f64],
    qvel: &'a [f64],
    obs: &'a [f64],
}

/// One step's line.
#[derive(Serialize)]
struct StepLine<'a> {
    action: &'a [f64],
    obs: &'a [f64],
    reward: f64,
    reward_terms: Terms,
    terminated: bool,
    truncated: bool,
}

/// Reward terms as a JSON object in the robot's term order.
struct Terms(RewardTerms);

impl Serialize for Terms {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter())
    }
}

fn to_line(v: &impl Serialize) -> String {
    serde_json::to_string(v).expect("numbers, bools and strings always serialise")
}

/// The `--qpos-qvel` file.
#[derive(Deserialize)]
struct InitialState {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

/// Reads the `--qpos-qvel` file. serde_json (built without its `float_roundtrip` feature) may
/// round a decimal to a neighbouring f64, which is enough to make a chaotic rollout diverge, so
/// serde_json only checks the structure and the numbers are re-read from their text with
/// Rust's correctly rounded `str::parse`.
fn read_initial_state(path: &Path) -> Result<InitialState, Failure> {
    let name = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(format!("cannot read initial state {name}: {e}")))?;
    let approx: InitialState =
        serde_json::from_str(&text).map_err(|e| bad(format!("initial state {name}: {e}")))?;
    let mut exact = exact_arrays(&text);
    let mut take = |key: &str, approx: Vec<f64>| -> Result<Vec<f64>, Failure> {
        let values = exact.remove(key).unwrap_or_default();
        let close = |(a, b): (&f64, &f64)| (a - b).abs() <= 1e-12 * a.abs().max(1e-300);
        if values.len() == approx.len() && values.iter().zip(&approx).all(close) {
            Ok(values)
        } else {
            Err(bad(format!(
                "initial state {name}: cannot re-read the numbers of \"{key}\""
            )))
        }
    };
    Ok(InitialState {
        qpos: take("qpos", approx.qpos)?,
        qvel: take("qvel", approx.qvel)?,
    })
}

/// The numbers directly inside each array member of a top-level JSON object, by key, parsed
/// from their text (the caller has validated the JSON).
fn exact_arrays(text: &str) -> std::collections::HashMap<String, Vec<f64>> {
    let b = text.as_bytes();
    let mut out: std::collections::HashMap<String, Vec<f64>> = Default::default();
    let (mut i, mut depth, mut key, mut last) = (0, 0usize, String::new(), String::new());
    while i < b.len() {
        match b[i] {
            b'"' => {
                let start = i + 1;
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                last = text.get(start..i).unwrap_or_default().to_string();
            }
            b':' if depth == 1 => key = std::mem::take(&mut last),
            b'{' | b'[' => depth += 1,
            b'}' | b']' => depth = depth.saturating_sub(1),
            b'-' | b'0'..=b'9' => {
                let start = i;
                while i + 1 < b.len()
                    && matches!(b[i + 1], b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9')
                {
                    i += 1;
                }
                if let (2, Ok(x)) = (depth, text[start..=i].parse::<f64>()) {
                    out.entry(key.clone()).or_default().push(x);
                }
            }
            _ => {}
        }
        i += 1;
    }
    out
}

fn rollout(args: &RolloutArgs) -> Result<(), Failure> {
    let robot = args.env;
    let mut env: RobotEnv =
        make_env(robot, args.model.as_deref()).map_err(|e| bad(e.to_string()))?;
    let (nu, nobs) = (robot.act_dim(), robot.obs_dim());
    let actions = args
        .actions
        .as_deref()
        .map(|p| read_actions(p, nu))
        .transpose()?;
    let rows = actions.as_ref().map(|a| a.len() / nu);
    let steps = match (args.steps, rows) {
        (Some(k), Some(n)) if k > n => {
            return Err(bad(format!(
                "--steps {k} but actions file {} has only {n} rows",
                args.actions.as_ref().expect("rows come from it").display()
            )));
        }
        (Some(k), _) => k,
        (None, Some(n)) => n,
        (None, None) => TIME_LIMIT,
    };
    let initial = args
        .qpos_qvel
        .as_deref()
        .map(read_initial_state)
        .transpose()?;

    let mut reset_rng = EnvRng::seed_from_u64(args.seed);
    reset_rng.set_stream(RESET_STREAM);
    let mut action_rng = EnvRng::seed_from_u64(args.seed);
    action_rng.set_stream(ACTION_STREAM);
    let mut obs = vec![0.0; nobs];
    match &initial {
        Some(s) => env.reset_to(&s.qpos, &s.qvel, &mut obs).map_err(|e| {
            bad(format!(
                "initial state {}: {e}",
                args.qpos_qvel.as_ref().expect("read from it").display()
            ))
        })?,
        None => env.reset(&mut reset_rng, &mut obs),
    }

    let out_name = args
        .out
        .as_ref()
        .map_or("stdout".to_string(), |p| p.display().to_string());
    let sink: Box<dyn Write> = match &args.out {
        Some(p) => Box::new(
            File::create(p).map_err(|e| bad(format!("cannot create {}: {e}", p.display())))?,
        ),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut out = BufWriter::new(sink);
    // Serialised from structs, not `json!`, so the fields keep their order.
    let mut emit = |line: String| writeln!(out, "{line}").map_err(|e| io_failure(&out_name, e));
    emit(to_line(&ResetLine {
        qpos: env.qpos(),
        qvel: env.qvel(),
        obs: &obs,
    }))?;

    let mut action = vec![0.0; nu];
    for k in 0..steps {
        match &actions {
            Some(a) => action.copy_from_slice(&a[k * nu..(k + 1) * nu]),
            None => env.random_action(&mut action_rng, &mut action),
        }
        let step = env.step(&action, &mut obs);
        emit(to_line(&StepLine {
            action: &action,
            obs: &obs,
            reward: step.reward,
            reward_terms: Terms(step.terms),
            terminated: step.terminated,
            truncated: step.truncated,
        }))?;
        if step.terminated || step.truncated {
            break;
        }
    }
    out.flush().map_err(|e| io_failure(&out_name, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_state_numbers_are_read_exactly() {
        // serde_json's default parser rounds this one to a neighbouring f64.
        let text = "0.020768369401265918";
        let exact: f64 = text.parse().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("init.json");
        let json = format!(
            r#"{{"qpos": [{text}, -1e-3, 2], "note": "a [1]", "qvel": [0.00010246997934189591]}}"#
        );
        std::fs::write(&path, json).unwrap();
        let s = read_initial_state(&path).unwrap_or_else(|f| panic!("{}", f.msg));
        assert_eq!(s.qpos, vec![exact, -1e-3, 2.0]);
        assert_eq!(
            s.qvel,
            vec!["0.00010246997934189591".parse::<f64>().unwrap()]
        );
    }

    #[test]
    fn bad_inputs_name_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("a.csv");
        std::fs::write(&csv, "0,0,0,0,0,0\n0,0,x,0,0,0\n").unwrap();
        let msg = read_actions(&csv, 6).unwrap_err().msg;
        assert!(
            msg.contains("a.csv line 2 column 3") && msg.contains("'x'"),
            "{msg}"
        );
        std::fs::write(&csv, "0,0,0,0,0,0\n0,0,0\n").unwrap();
        let msg = read_actions(&csv, 6).unwrap_err().msg;
        assert!(msg.contains("line 2: 3 columns, expected 6"), "{msg}");
        let init = dir.path().join("i.json");
        std::fs::write(&init, r#"{"qpos": [1, 2]"#).unwrap();
        assert_eq!(
            read_initial_state(&init).map(|_| ()).unwrap_err().code,
            EXIT_BAD_INPUT
        );
    }
}
