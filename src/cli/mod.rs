//! The command line: parses arguments into a [`Cli`] and dispatches to the stages.
//! Each subcommand family lives in its own file; errors become exit codes here.
use clap::{Parser, Subcommand};

pub mod arch;
pub mod audit;
pub mod bench;
pub mod bench_update;
pub mod diff;
pub mod env;
pub mod grid;
pub mod import;
pub mod play;
pub mod render;
pub mod report;
pub mod spec;
pub mod store;
pub mod train;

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
    /// Architectures: layers, variables and parameter counts.
    Arch(arch::ArchCmd),
    /// Experiment specs: resolve, validate, hash.
    Spec(spec::SpecCmd),
    /// Train one run outside any grid and write its per-epoch record.
    Train(train::TrainArgs),
    /// Plan, run and inspect grids of cells x seeds against the store.
    #[command(subcommand)]
    Grid(grid::GridCmd),
    /// Throughput measurements.
    Bench(bench::BenchCmd),
    /// Write the HTML report (figures, tables, audit, provenance) and its report.json.
    Report(report::ReportArgs),
    /// Classify every seed of the experiments: ok, diverged, incomplete, collapsed.
    Audit(audit::AuditArgs),
    /// Import the original authors' runs (OpenAI-baselines logs or the flat CSV) into the store.
    ImportBaselines(import::ImportArgs),
    /// Compare two stores or report folders: which seeds changed bits, which cells changed.
    Diff(diff::DiffArgs),
    /// Load a run's policy file and run noise-free episodes (its first evaluation replays the
    /// run's last recorded one).
    Play(play::PlayArgs),
    /// Film one episode of a run's policy (MuJoCo's renderer, offscreen): a clip, a
    /// filmstrip and their caption.
    Render(self::render::RenderArgs),
    /// Pack a store's finished results into a read-only folder to commit (and unpack it).
    #[command(subcommand)]
    Store(store::StoreCmd),
}

/// Exit code for bad input (a file, a field, an argument).
pub const EXIT_BAD_INPUT: i32 = 2;

/// An error at the CLI edge, with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    /// Process exit code.
    pub code: i32,
    /// The message for stderr.
    pub message: String,
}

impl CliError {
    /// Bad input: a file, field or argument (exit 2).
    pub fn bad_input(e: impl std::fmt::Display) -> Self {
        CliError {
            code: EXIT_BAD_INPUT,
            message: e.to_string(),
        }
    }

    /// Anything else (exit 1).
    pub fn other(e: impl std::fmt::Display) -> Self {
        CliError {
            code: 1,
            message: e.to_string(),
        }
    }
}

/// The experiment files resolved at `profile` (each file's default when None); the first that
/// does not resolve is bad input, named with its file and field.
pub(crate) fn resolve_files(
    files: &[std::path::PathBuf],
    profile: Option<&str>,
) -> Result<Vec<crate::spec::Experiment>, CliError> {
    files
        .iter()
        .map(|f| crate::spec::resolve_file(f, profile).map_err(CliError::bad_input))
        .collect()
}

fn report(result: Result<i32, CliError>) -> i32 {
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", e.message);
            e.code
        }
    }
}

/// Runs the parsed command line and returns the process exit code.
pub fn run(cli: Cli) -> i32 {
    let linked = crate::env::mujoco_version();
    if linked != crate::env::MUJOCO_VERSION {
        eprintln!(
            "error: linked MuJoCo is {linked}, but mujoco-rs binds {}: run `just setup` and rebuild (MUJOCO_DYNAMIC_LINK_DIR must point at the 3.17.0 wheel's library)",
            crate::env::MUJOCO_VERSION
        );
        return 1;
    }
    match cli.command {
        Command::Env(cmd) => env::run(cmd),
        Command::Arch(cmd) => arch::run(cmd),
        Command::Spec(cmd) => spec::run(cmd),
        Command::Train(args) => report(train::run(args).map(|()| 0).map_err(CliError::other)),
        Command::Grid(cmd) => report(grid::run(cmd)),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Report(args) => report(self::report::run(args)),
        Command::Audit(args) => report(audit::run(args)),
        Command::ImportBaselines(args) => report(import::run(args)),
        Command::Diff(args) => report(diff::run(args)),
        Command::Play(args) => report(play::run(args)),
        Command::Render(args) => report(self::render::run(args)),
        Command::Store(cmd) => report(store::run(cmd)),
    }
}
