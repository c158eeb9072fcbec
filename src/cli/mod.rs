//! The command line: parses arguments into a [`Cli`] and dispatches to the stages.
//! Each subcommand family lives in its own file; errors become exit codes here.
use clap::{Parser, Subcommand};

pub mod bench;
pub mod env;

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
    /// The robots: list, describe, roll out.
    Env(env::EnvCmd),
    /// Throughput measurements.
    Bench(bench::BenchCmd),
}

/// Exit code for bad input (a file, a field, an argument).
pub const EXIT_BAD_INPUT: i32 = 2;

/// Runs the parsed command line and returns the process exit code.
pub fn run(cli: Cli) -> i32 {
    match cli.command {
        Command::Env(cmd) => env::run(cmd),
        Command::Bench(cmd) => bench::run(cmd),
    }
}
