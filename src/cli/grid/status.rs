//! `wsrl grid status`: a table (or JSON) of the grid's cells x seeds with their state, their
//! Slurm tasks' states and, on request, digests that show two stores hold the same bits.

use std::collections::BTreeMap;

use clap::Args;

use crate::cli::CliError;
use crate::diff::input as diff_input;
use crate::grid;
use crate::grid::slurm;
use crate::spec;
use crate::store::{RunState, Store};

use super::plan::{Target, load};

/// Arguments of `wsrl grid status`.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The grid.
    #[command(flatten)]
    pub target: Target,
    /// One JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also a digest of each done run's records (wall times left out) and final parameters:
    /// two stores with equal digests hold bit-identical results.
    #[arg(long)]
    pub digests: bool,
    /// Do not ask Slurm (`squeue`, `sacct`) about submitted tasks.
    #[arg(long)]
    pub no_slurm: bool,
}

/// A digest of a run's records, wall times left out: the one `wsrl diff` compares (every
/// epoch's fingerprint, in order).
fn records_digest(store: &Store, hash: &spec::CellHash, seed: u32) -> Option<String> {
    let recs = store.read_records(hash, seed).ok()?;
    let fingerprints: Vec<[u8; 32]> = recs.iter().map(diff_input::epoch_fingerprint).collect();
    Some(diff_input::records_digest(&fingerprints))
}

/// A digest of a run's final parameter digests (actor, critic and their targets).
fn params_digest(store: &Store, hash: &spec::CellHash, seed: u32) -> Option<String> {
    let m = store.read_manifest(hash, seed).ok()??;
    if m.final_params.is_empty() {
        return None;
    }
    let text: String = m
        .final_params
        .iter()
        .map(|(k, v)| format!("{k}={v}\n"))
        .collect();
    Some(blake3::hash(text.as_bytes()).to_hex().to_string())
}

pub(super) fn status(args: &StatusArgs) -> Result<i32, CliError> {
    let (_, store, plan) = load(&args.target)?;
    let slurm::SlurmView {
        submissions: subs,
        tasks: states,
        by_run,
        notes,
    } = if args.no_slurm {
        Default::default()
    } else {
        slurm::view(&store)
    };
    // A started run's latest evaluation and recent pace (a done one's report says the rest).
    let pace = |r: &grid::PlannedRun| {
        let started = matches!(r.state, RunState::Running { .. } | RunState::Partial { .. });
        started
            .then(|| grid::run_pace(&store, &plan.cells[r.cell], r.seed_index))
            .flatten()
    };
    let digests = |r: &grid::PlannedRun| {
        let c = &plan.cells[r.cell];
        if args.digests && r.is_done() {
            (
                records_digest(&store, &c.hash, r.seed_index),
                params_digest(&store, &c.hash, r.seed_index),
            )
        } else {
            (None, None)
        }
    };
    if args.json {
        let rows: Vec<_> = plan
            .runs
            .iter()
            .map(|r| {
                let c = &plan.cells[r.cell];
                let mut row = serde_json::json!({
                    "cell": c.hash.to_hex(), "env": c.spec.env.id(), "arch": c.spec.arch.id(),
                    "seed": r.seed_index, "epochs": c.epochs, "state": r.state.to_string(),
                    "epochs_done": r.epochs_done(),
                });
                if let Some(t) = by_run.get(&(c.hash.to_hex(), r.seed_index)) {
                    row["slurm"] = serde_json::to_value(t).unwrap_or_default();
                }
                if let Some(p) = pace(r) {
                    row["last_epoch"] = p.epoch.into();
                    row["eval_return"] = p.eval_return.into();
                    row["eval_length"] = p.eval_length.into();
                    row["secs_per_epoch"] = p.secs_per_epoch.into();
                    row["secs_left"] = p.secs_left.into();
                }
                if args.digests {
                    let (rd, pd) = digests(r);
                    row["records_digest"] = rd.into();
                    row["params_digest"] = pd.into();
                }
                row
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).unwrap_or_default()
        );
        return Ok(0);
    }
    for c in &plan.cells {
        println!(
            "{} {} {} ({} epochs)",
            c.hash.short(),
            c.spec.env.id(),
            c.spec.arch.id(),
            c.epochs
        );
        for r in plan
            .runs
            .iter()
            .filter(|r| plan.cells[r.cell].hash == c.hash)
        {
            let mut line = format!("    seed {:>2}: {}", r.seed_index, r.state);
            if let Some(t) = by_run.get(&(c.hash.to_hex(), r.seed_index)) {
                line.push_str(&format!("  [slurm {} {}", t.job, t.state));
                if let Some(x) = &t.exit_code {
                    line.push_str(&format!(" exit {x}"));
                }
                line.push(']');
            }
            if let Some(p) = pace(r) {
                line.push_str(&format!("\n              {p}"));
            }
            if let (Some(rd), Some(pd)) = digests(r) {
                line.push_str(&format!("  records {} params {}", &rd[..16], &pd[..16]));
            }
            println!("{line}");
        }
    }
    let (done, partial, failed, missing) = plan.counts();
    println!(
        "total: {} runs: {done} done, {partial} partial, {failed} failed, {missing} missing",
        plan.runs.len()
    );
    for (sub, _) in &subs {
        let Some(job) = &sub.job_id else { continue };
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        for t in &sub.tasks {
            let st = states.get(&(job.clone(), t.task)).map_or("unknown", |s| {
                s.state.split_whitespace().next().unwrap_or("")
            });
            *counts.entry(st.to_string()).or_default() += 1;
        }
        let counts: Vec<String> = counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
        println!(
            "slurm job {job} ({}, {}): {} tasks: {}",
            sub.name,
            sub.submitted,
            sub.tasks.len(),
            counts.join(", ")
        );
    }
    for n in notes {
        println!("note: {n}");
    }
    Ok(0)
}
