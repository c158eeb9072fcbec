//! `wsrl audit FILE...`: every seed of the experiments classified, as a table or JSON.

use clap::Args;

use super::CliError;
use super::report::{Inputs, analyse_inputs};
use crate::analysis::Verdict;
use crate::analysis::audit::COLLAPSE_RULE;

/// Arguments of `wsrl audit`.
#[derive(Debug, Args)]
pub struct AuditArgs {
    /// The experiments, their profile, the store, the comparison.
    #[command(flatten)]
    pub inputs: Inputs,
    /// One JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `wsrl audit`.
pub fn run(args: AuditArgs) -> Result<i32, CliError> {
    let a = analyse_inputs(&args.inputs)?;
    for w in &a.data.warnings {
        eprintln!("warning: {w}");
    }
    if args.json {
        let doc = serde_json::json!({"collapse_rule": COLLAPSE_RULE, "seeds": a.audit});
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(CliError::other)?
        );
        return Ok(0);
    }
    let num = |v: Option<f64>| {
        v.filter(|v| v.is_finite())
            .map_or("-".to_string(), |v| format!("{v:.0}"))
    };
    println!(
        "{:<8} {:<14} {:<36} {:>4} {:>11} {:<10} {:>8} {:>8}  reason",
        "source", "env", "arch", "seed", "epochs", "verdict", "final", "best50"
    );
    for s in &a.audit {
        println!(
            "{:<8} {:<14} {:<36} {:>4} {:>11} {:<10} {:>8} {:>8}  {}",
            s.key.source.as_str(),
            s.key.env.id(),
            s.key.arch.id(),
            s.key.seed,
            format!("{}/{}", s.epochs, s.epochs_planned),
            s.verdict.as_str(),
            num(s.final_return),
            num(s.best_roll),
            s.reason
        );
    }
    let count = |v: Verdict| a.audit.iter().filter(|s| s.verdict == v).count();
    println!(
        "{} seeds: {} ok, {} collapsed, {} diverged, {} incomplete",
        a.audit.len(),
        count(Verdict::Ok),
        count(Verdict::Collapsed),
        count(Verdict::Diverged),
        count(Verdict::Incomplete)
    );
    println!("collapsed: {COLLAPSE_RULE}");
    Ok(0)
}
