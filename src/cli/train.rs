//! `wsrl train`: one run, outside any grid: a thin layer over the trainer the grid calls.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use crate::arch::Arch;
use crate::ddpg::{DdpgConfig, PARAM_NOISE_SIGMA, Trainer};
use crate::env::Robot;
use crate::run::{EpochRecord, Flow, RunSetup, RunSink, rng::original_seed};

/// Arguments of `wsrl train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Robot, e.g. `HalfCheetah-v2`.
    #[arg(long)]
    pub env: Robot,
    /// Architecture id, e.g. `commander2-controller2`.
    #[arg(long)]
    pub arch: Arch,
    /// Seed index i (the run seed is 72314 + 347 i, as in the original).
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// Epochs of 1000 env steps.
    #[arg(long, default_value_t = 10)]
    pub epochs: u32,
    /// Folder for `records.parquet` (written after every epoch).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the records as one JSON document at the end.
    #[arg(long)]
    pub json: bool,
}

struct CliSink {
    bar: ProgressBar,
    records: Vec<EpochRecord>,
    out: Option<PathBuf>,
    error: Option<String>,
}

impl RunSink<Trainer> for CliSink {
    fn on_epoch(&mut self, _: &Trainer, r: &EpochRecord) -> Flow {
        self.records.push(r.clone());
        self.bar.set_position(u64::from(r.epoch));
        self.bar.set_message(format!(
            "eval {:.1}  sigma {:.4}  q {:.1}",
            r.eval_return,
            r.diagnostic(PARAM_NOISE_SIGMA.name),
            r.q_mean
        ));
        if let Some(dir) = &self.out
            && let Err(e) =
                crate::store::records::write_records(&dir.join("records.parquet"), &self.records)
        {
            self.error = Some(e.to_string());
            return Flow::Stop;
        }
        Flow::Continue
    }
}

/// Runs `wsrl train`.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let setup = RunSetup {
        robot: args.env,
        arch: args.arch,
        cfg: DdpgConfig::default(),
        seed: original_seed(args.seed),
        physics: Default::default(),
    };
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    }
    let mut trainer = Trainer::new(setup)?;
    let bar = ProgressBar::new(u64::from(args.epochs));
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {bar:30} {pos}/{len} ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("{} {} seed {}", args.env, args.arch, args.seed));
    let mut sink = CliSink {
        bar,
        records: Vec::new(),
        out: args.out.clone(),
        error: None,
    };
    trainer.train(args.epochs, &mut sink)?;
    sink.bar.finish_and_clear();
    if let Some(e) = sink.error {
        anyhow::bail!(e);
    }
    if args.json {
        println!("{}", serde_json::to_string(&sink.records)?);
    } else {
        for r in &sink.records {
            println!(
                "epoch {:>4} step {:>8} eval_return {:>9.2} rollout_return {:>9.2} sigma {:.5} q_mean {:>8.2} critic_loss {:.4}",
                r.epoch,
                r.step,
                r.eval_return,
                r.rollout_return,
                r.diagnostic(PARAM_NOISE_SIGMA.name),
                r.q_mean,
                r.critic_loss
            );
        }
    }
    Ok(())
}
