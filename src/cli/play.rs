//! `wsrl play RUN`: a stored or published run's policy file, loaded and run noise-free. Its
//! first evaluation replays the run's last recorded one (same env state, same policy), so
//! on the machine that trained it the returns are the recorded ones bit for bit: the file is
//! provably the policy behind the numbers.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use super::CliError;
use crate::env::Physics;
use crate::run::explain::EpisodeStory;
use crate::run::{EpochRecord, TrainedPolicy};
use crate::store::{self, Manifest, POLICY_FILE, policy};

/// Arguments of `wsrl play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// The run's folder: `<store or packed folder>/<cell>/seed-<i>`.
    pub run: PathBuf,
    /// Evaluations to run: the first replays the last recorded one, each next one continues
    /// the evaluation env's random stream as a further epoch's would.
    #[arg(long, default_value_t = 1)]
    pub evaluations: u32,
    /// Exit 1 unless the first evaluation's returns equal the recorded ones bit for bit.
    #[arg(long)]
    pub check: bool,
    /// One JSON document instead of the text.
    #[arg(long)]
    pub json: bool,
    /// Tell each episode: its length, why it ended (the time limit or the task's health
    /// check, with the value that failed it), each reward term per step, the share of
    /// actions at their bounds. What turns a seed's return into behaviour.
    #[arg(long)]
    pub explain: bool,
    /// Replay under other model physics than the run's cell: `mujoco150` (both MuJoCo 1.50
    /// options), `default` (MuJoCo 3.17 as it is), or the spec's `[physics]` fields, e.g.
    /// `contact_margins=max,capsule_inertia=cylinder`. Does the policy's behaviour follow
    /// the engine version? The returns are then not the recorded ones (no `--check`).
    #[arg(long, value_parser = parse_physics)]
    pub physics: Option<Physics>,
}

/// `--physics`: a preset or the spec's `[physics]` fields as `key=value` pairs, read by the
/// spec's own deserialiser (so an unknown key or value is named as the spec would name it).
fn parse_physics(s: &str) -> Result<Physics, String> {
    match s {
        "mujoco150" => return Ok(Physics::MUJOCO_150),
        "default" => return Ok(Physics::default()),
        _ => {}
    }
    let mut table = String::new();
    for pair in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((k, v)) = pair.split_once('=') else {
            return Err(format!(
                "{pair:?} is not key=value (keys: contact_margins, capsule_inertia; or a \
                 preset: mujoco150, default)"
            ));
        };
        table.push_str(&format!("{} = {:?}\n", k.trim(), v.trim()));
    }
    toml::from_str(&table).map_err(|e| e.message().to_string())
}

/// One evaluation's outcome.
#[derive(Debug, Serialize)]
struct Evaluation {
    /// The training epoch whose evaluation env state it started from.
    epoch: u32,
    returns: Vec<f64>,
    lengths: Vec<u32>,
    mean: f64,
    /// With `--explain`: each episode told.
    #[serde(skip_serializing_if = "Option::is_none")]
    episodes: Option<Vec<EpisodeStory>>,
}

/// A run's folder opened for replay: what `wsrl play` and `wsrl render` both start from.
pub(super) struct OpenedRun {
    /// The run's manifest (its cell fixes the physics the policy is replayed in).
    pub manifest: Manifest,
    /// Its epoch records, to compare a replay with.
    pub records: Vec<EpochRecord>,
    /// The policy file's path.
    pub path: PathBuf,
    /// The policy the file holds.
    pub policy: TrainedPolicy,
    /// The file's header: cell, seed index and the recorded mean eval return.
    pub origin: policy::PolicyOrigin,
}

/// Opens the run at `dir` and its policy file; `purpose` ("to play", "to render") says in
/// the error what a run without one cannot be used for.
pub(super) fn open_run(dir: &Path, purpose: &str) -> Result<OpenedRun, CliError> {
    let (run, records) = store::read_run(dir).map_err(CliError::bad_input)?;
    let manifest = run.manifest.expect("read_run gives a manifest");
    let path = dir.join(POLICY_FILE);
    if !path.exists() {
        return Err(CliError::bad_input(format!(
            "{}: this run has no policy file {purpose}: it was packed before runs kept their \
             policy (from a store without its final checkpoint), or trained by an algorithm that \
             exports none; `wsrl store pack` takes one \
             from a run's final checkpoint where the store still keeps it",
            path.display()
        )));
    }
    let (policy, origin) = policy::read(&path).map_err(CliError::bad_input)?;
    Ok(OpenedRun {
        manifest,
        records,
        path,
        policy,
        origin,
    })
}

/// Runs `wsrl play`.
pub fn run(args: PlayArgs) -> Result<i32, CliError> {
    let OpenedRun {
        manifest: m,
        records,
        path,
        policy: p,
        origin,
    } = open_run(&args.run, "to play")?;
    let physics = args.physics.unwrap_or(m.cell.physics);
    let other_physics = physics != m.cell.physics;
    if other_physics && args.check {
        return Err(CliError::bad_input(format!(
            "--check compares with the recorded returns, which were made under the cell's \
             physics ({}); under --physics {} they differ by design: drop one of the two",
            physics_label(&m.cell.physics),
            physics_label(&physics)
        )));
    }
    let bytes = std::fs::metadata(&path).map(|md| md.len()).unwrap_or(0);
    let recorded = records.iter().find(|r| r.epoch == p.epoch);
    let mut evals = Vec::new();
    for k in 0..args.evaluations.max(1) {
        let epoch = p.epoch + k;
        // The explained episodes are the evaluation's (the export tests check the bits), so
        // with --explain they give the returns too instead of running every episode twice.
        let (returns, lengths, episodes) = if args.explain {
            let told = p
                .explain(epoch, p.eval_episodes, &physics)
                .map_err(CliError::other)?;
            let returns = told.iter().map(|s| s.ret).collect();
            let lengths = told.iter().map(|s| s.length).collect();
            (returns, lengths, Some(told))
        } else {
            let r = p
                .evaluate(epoch, p.eval_episodes, &physics)
                .map_err(CliError::other)?;
            (r.returns, r.lengths, None)
        };
        let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
        evals.push(Evaluation {
            epoch,
            returns,
            lengths,
            mean,
            episodes,
        });
    }
    let (first_obs, first_action) = p.first_step(p.epoch, &physics).map_err(CliError::other)?;
    let first = &evals[0];
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let same = recorded
        .filter(|_| !other_physics)
        .map(|rec| bits(&rec.eval_returns) == bits(&first.returns));
    if args.json {
        let doc = serde_json::json!({
            "policy": path,
            "bytes": bytes,
            "robot": p.robot.id(),
            "arch": p.arch.id(),
            "algorithm": p.algorithm,
            "cell": origin.cell,
            "seed_index": origin.seed_index,
            "epoch": p.epoch,
            "parameters": p.params.len(),
            "evaluations": evals,
            "recorded": recorded.map(|r| serde_json::json!({
                "epoch": r.epoch, "returns": r.eval_returns, "mean": r.eval_return,
            })),
            "same_bits": same,
            "physics": physics_label(&physics),
            "first_observation": first_obs,
            "first_action": first_action,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(CliError::other)?
        );
    } else {
        println!(
            "policy: {} ({} {}, {}, seed index {}, epoch {}; {} parameters, {})",
            path.display(),
            p.robot.id(),
            p.arch.id(),
            p.algorithm,
            origin.seed_index,
            p.epoch,
            p.params.len(),
            super::store::human_bytes(bytes)
        );
        for e in &evals {
            let rets: Vec<String> = e.returns.iter().map(|x| format!("{x:.3}")).collect();
            println!(
                "evaluation from epoch {}'s env state, {} noise-free episodes: mean {:.6} \
                 (returns {}; lengths {:?})",
                e.epoch,
                e.returns.len(),
                e.mean,
                rets.join(", "),
                e.lengths
            );
            for (i, s) in e.episodes.iter().flatten().enumerate() {
                println!("  {}", episode_line(i + 1, s));
            }
        }
        match (recorded, same) {
            _ if other_physics => println!(
                "replayed under physics {}, not the cell's ({}): the returns are this policy \
                 in that model, not the recorded ones",
                physics_label(&physics),
                physics_label(&m.cell.physics)
            ),
            (Some(rec), Some(true)) => println!(
                "recorded at epoch {}: mean {:.6}: the same bits, episode by episode",
                rec.epoch, rec.eval_return
            ),
            (Some(rec), _) => println!(
                "recorded at epoch {}: mean {:.6}: NOT the same bits (off by {:.3e}); another \
                 machine or MuJoCo build can differ in the last bits, the same one should not",
                rec.epoch,
                rec.eval_return,
                first.mean - rec.eval_return
            ),
            (None, _) => println!(
                "no record of epoch {} beside the policy (the header says its mean was {:.6})",
                p.epoch, origin.eval_return
            ),
        }
    }
    Ok(if args.check && same != Some(true) {
        1
    } else {
        0
    })
}

/// A physics setting as the reader names it: MuJoCo 3.17 as it is, or its 1.50 options.
fn physics_label(p: &Physics) -> String {
    if p.is_default() {
        "MuJoCo 3.17 as it is".into()
    } else {
        p.tag()
    }
}

/// One explained episode on one line.
fn episode_line(i: usize, s: &EpisodeStory) -> String {
    let terms: Vec<String> = s
        .per_step
        .iter()
        .map(|(k, v)| format!("{k} {v:+.3}"))
        .collect();
    format!(
        "episode {i}: return {:.3} over {} steps, ended by {}; per step: {}; actions at a \
         bound {:.0}%",
        s.ret,
        s.length,
        s.ended,
        terms.join(", "),
        100.0 * s.at_bound
    )
}
