//! `wsrl diff A B`: compare two stores or report folders, cell by cell and seed by seed.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::CliError;
use crate::diff::{self, render};

/// When `wsrl diff` exits with status 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FailOn {
    /// Any seed or cell is not identical: changed bits, or present on one side only.
    Changed,
    /// Any cell's final performance is significantly better or worse (see the verdict rule).
    Significant,
}

/// Arguments of `wsrl diff`.
#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The reference: a store or a report folder (with report.json).
    pub a: PathBuf,
    /// The one compared with it.
    pub b: PathBuf,
    /// Also write DIR/index.html (overlaid curves of every changed cell) and DIR/diff.json.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Exit 1 when this happens (for CI).
    #[arg(long, value_enum, value_name = "WHAT")]
    pub fail_on: Option<FailOn>,
    /// Print the diff as one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `wsrl diff`; returns the exit code.
pub fn run(args: DiffArgs) -> Result<i32, CliError> {
    let load = |p: &PathBuf| -> Result<diff::Side, CliError> {
        let input = diff::open(p).map_err(CliError::bad_input)?;
        input.load().map_err(CliError::bad_input)
    };
    let (a, b) = (load(&args.a)?, load(&args.b)?);
    if a.cells.is_empty() && b.cells.is_empty() {
        return Err(CliError::bad_input(format!(
            "neither {} nor {} holds any run",
            args.a.display(),
            args.b.display()
        )));
    }
    let d = diff::diff(&a, &b);
    let json = || serde_json::to_string_pretty(&d).map_err(CliError::other);
    if args.json {
        println!("{}", json()?);
    } else {
        print!("{}", render::table(&d));
    }
    if let Some(dir) = &args.out {
        let write = |name: &str, body: &str| {
            std::fs::write(dir.join(name), body)
                .map_err(|e| CliError::other(format!("{}: {e}", dir.join(name).display())))
        };
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::other(format!("{}: {e}", dir.display())))?;
        write("index.html", &render::html(&d, &a, &b))?;
        write("diff.json", &json()?)?;
        eprintln!("diff: {}", dir.join("index.html").display());
    }
    let failed = match args.fail_on {
        Some(FailOn::Changed) => d.any_change(),
        Some(FailOn::Significant) => d.any_significant(),
        None => false,
    };
    if failed {
        eprintln!(
            "diff: --fail-on {} is met",
            match args.fail_on {
                Some(FailOn::Changed) => "changed",
                _ => "significant",
            }
        );
    }
    Ok(i32::from(failed))
}
