//! `wsrl bench`: throughput measurements.
use clap::{Args, Subcommand};

use super::EXIT_BAD_INPUT;
use crate::bench::env::{EnvBench, bench_env};
use crate::env::Robot;

/// `wsrl bench ...`
#[derive(Debug, Args)]
pub struct BenchCmd {
    /// What to measure.
    #[command(subcommand)]
    pub what: BenchWhat,
}

/// The `bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchWhat {
    /// Env steps/s per robot under random actions, next to a bare `mj_step` loop.
    Env(BenchEnvArgs),
    /// One DDPG update at batch 128: time, multiply-adds, efficiency against plain sgemm.
    Update(super::bench_update::BenchUpdateArgs),
    /// Training env steps/s of the full schedule, evaluation left out.
    Train(BenchTrainArgs),
}

/// Arguments of `wsrl bench env`.
#[derive(Debug, Args)]
pub struct BenchEnvArgs {
    /// Only this robot (default: all four).
    #[arg(long)]
    pub robot: Option<Robot>,
    /// Env steps per repetition.
    #[arg(long, default_value_t = 20_000)]
    pub steps: usize,
    /// Interleaved repetitions (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Seed of the actions and reset noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs a `bench` subcommand and returns the exit code.
pub fn run(cmd: BenchCmd) -> i32 {
    let args = match cmd.what {
        BenchWhat::Env(args) => args,
        BenchWhat::Update(args) => return super::bench_update::run(args),
        BenchWhat::Train(args) => return run_train(args),
    };
    let robots: Vec<Robot> = args.robot.map_or(Robot::ALL.to_vec(), |r| vec![r]);
    let mut results: Vec<EnvBench> = Vec::new();
    if !args.json {
        println!(
            "{:<16} {:>12} {:>12} {:>9}",
            "env", "env steps/s", "bare steps/s", "overhead"
        );
    }
    for robot in robots {
        match bench_env(robot, args.steps, args.reps, args.seed) {
            Ok(b) => {
                if !args.json {
                    println!(
                        "{:<16} {:>12.0} {:>12.0} {:>8.1}%",
                        robot.id(),
                        b.env_steps_per_s,
                        b.bare_steps_per_s,
                        100.0 * b.overhead
                    );
                }
                results.push(b);
            }
            Err(e) => {
                eprintln!("error: {e}");
                return EXIT_BAD_INPUT;
            }
        }
    }
    if args.json {
        match serde_json::to_string_pretty(&results) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("error: {e}");
                return 1;
            }
        }
    }
    0
}

/// Arguments of `wsrl bench train`.
#[derive(Debug, Args)]
pub struct BenchTrainArgs {
    /// Robot.
    #[arg(long)]
    pub env: Robot,
    /// Architecture.
    #[arg(long, default_value = "baseline")]
    pub arch: crate::arch::Arch,
    /// Env steps to time (rounded up to whole epochs of 1000).
    #[arg(long, default_value_t = 20_000)]
    pub steps: u64,
    /// Print JSON instead of a line.
    #[arg(long)]
    pub json: bool,
}

/// Runs `wsrl bench train`.
pub fn run_train(args: BenchTrainArgs) -> i32 {
    match crate::bench::train::bench_train(args.env, args.arch, args.steps) {
        Ok(b) if args.json => {
            println!("{}", serde_json::to_string(&b).unwrap_or_default());
            0
        }
        Ok(b) => {
            println!(
                "{} {}: {:.0} env steps/s ({:.0} gradient steps/s), {} steps in {:.1} s, one thread, evaluation off",
                b.env, b.arch, b.steps_per_s, b.updates_per_s, b.steps, b.seconds
            );
            if let (Some(x), Some(y)) = (b.core_peak_gmacs_before, b.core_peak_gmacs_after) {
                println!(
                    "core's f32 multiply-add peak: {x:.1} G/s before, {y:.1} G/s after (a shared core shows as a low or moving peak)"
                );
            }
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
