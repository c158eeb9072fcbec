//! The command line: parses arguments into a [`Cli`] and dispatches to the stages.
//! Each subcommand family lives in its own file; errors become exit codes here.
use clap::{Args, Parser, Subcommand};

pub mod arch;
pub mod bench_update;

/// wsrl: reproduce "Weight Sharing in Deep RL for Continuous Control".
#[derive(Debug, Parser)]
#[command(name = "wsrl", version, about)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Top-level subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Architectures: layers, variables and parameter counts.
    Arch(arch::ArchCmd),
    /// Throughput measurements.
    Bench(BenchCmd),
}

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
    /// One DDPG update at batch 128: time, multiply-adds, efficiency against plain sgemm.
    Update(bench_update::BenchUpdateArgs),
}

/// Exit code for bad input (a file, a field, an argument).
pub const EXIT_BAD_INPUT: i32 = 2;

/// Runs the parsed command line and returns the process exit code.
pub fn run(cli: Cli) -> i32 {
    match cli.command {
        Command::Arch(cmd) => arch::run(cmd),
        Command::Bench(BenchCmd {
            what: BenchWhat::Update(args),
        }) => bench_update::run(args),
    }
}
