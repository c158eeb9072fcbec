//! `wsrl spec`: resolve, validate and hash experiment files.

use std::io::Write;
use std::path::PathBuf;

use clap::{Args, Subcommand};
use serde_json::{Value, json};

use super::EXIT_BAD_INPUT;
use crate::spec::{Algorithm, Cell, Experiment, resolve_file};

/// Experiment specs: resolve, validate, hash.
#[derive(Debug, Args)]
pub struct SpecCmd {
    /// What to do with the spec.
    #[command(subcommand)]
    pub action: SpecAction,
}

/// `wsrl spec` subcommands.
#[derive(Debug, Subcommand)]
pub enum SpecAction {
    /// One line per cell: `HASH ENV ARCH` (12-character hash prefix).
    Hash {
        /// The experiment file (TOML).
        file: PathBuf,
        /// Profile to resolve at (default: the file's `default_profile`, else `paper`).
        #[arg(long)]
        profile: Option<String>,
        /// Print one JSON document instead.
        #[arg(long)]
        json: bool,
    },
    /// The resolved cells: full hash, epochs, seeds and every hyperparameter.
    Show {
        /// The experiment file (TOML).
        file: PathBuf,
        /// Profile to resolve at (default: the file's `default_profile`, else `paper`).
        #[arg(long)]
        profile: Option<String>,
        /// Print one JSON document instead.
        #[arg(long)]
        json: bool,
    },
}

/// Runs a `wsrl spec` command; returns the exit code.
pub fn run(cmd: SpecCmd) -> i32 {
    let (file, profile, json, show) = match cmd.action {
        SpecAction::Hash {
            file,
            profile,
            json,
        } => (file, profile, json, false),
        SpecAction::Show {
            file,
            profile,
            json,
        } => (file, profile, json, true),
    };
    let exp = match resolve_file(&file, profile.as_deref()) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    let out = match (show, json) {
        (false, false) => hash_text(&exp),
        (true, false) => show_text(&exp),
        (false, true) => json_doc(&exp, false),
        (true, true) => json_doc(&exp, true),
    };
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(out.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Ok(()) => 0,
        // A closed pipe (`| head`) is not an error of ours.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => 0,
        Err(e) => {
            eprintln!("error: writing output: {e}");
            1
        }
    }
}

fn hash_text(exp: &Experiment) -> String {
    exp.cells
        .iter()
        .map(|c| format!("{} {} {}\n", c.hash.short(), c.spec.env, c.spec.arch))
        .collect()
}

/// `(dotted key, JSON scalar)` for every leaf, sorted by key.
fn leaves(v: &Value, prefix: &str, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(v, &p, out);
            }
        }
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

fn show_text(exp: &Experiment) -> String {
    let mut s = String::new();
    let runs: usize = exp.cells.iter().map(|c| c.seeds.len()).sum();
    s.push_str(&format!("{} ({})\n", exp.name, exp.file.display()));
    if !exp.description.is_empty() {
        s.push_str(&format!("  {}\n", exp.description));
    }
    s.push_str(&format!(
        "profile {}: {}\n",
        exp.profile, exp.profile_description
    ));
    s.push_str(&format!("{} cells, {runs} runs\n", exp.cells.len()));
    for c in &exp.cells {
        s.push_str(&cell_text(c));
    }
    s
}

fn cell_text(c: &Cell) -> String {
    let spec = &c.spec;
    let seeds: Vec<String> = c.seeds.iter().map(|i| i.to_string()).collect();
    let rule = spec.seed_rule;
    let mut s = format!(
        "\ncell {}\n  env      {}\n  arch     {}\n  epochs   {} ({} env steps; not part of the hash)\n  seeds    {} \
         (run seed = {} + {} x index)\n  schema   {}\n  hyperparameters\n",
        c.hash,
        spec.env,
        spec.arch,
        c.epochs,
        c.total_steps(),
        seeds.join(" "),
        rule.base,
        rule.stride,
        spec.schema,
    );
    if !matches!(spec.algorithm, Algorithm::Ddpg(_)) {
        s.push_str(&format!("    algorithm = {}\n", spec.algorithm.name()));
    }
    // The algorithm serialises as `{"<name>": {config}}`, whichever it is.
    let config = serde_json::to_value(&spec.algorithm)
        .ok()
        .and_then(|v| v.get(spec.algorithm.name()).cloned());
    let mut hp = Vec::new();
    leaves(&config.unwrap_or(Value::Null), "", &mut hp);
    hp.sort();
    for (k, v) in hp {
        s.push_str(&format!("    {k} = {v}\n"));
    }
    s
}

fn json_doc(exp: &Experiment, full: bool) -> String {
    let cells: Vec<Value> = exp
        .cells
        .iter()
        .map(|c| {
            let mut v = json!({
                "hash": c.hash.to_hex(),
                "short_hash": c.hash.short(),
                "env": c.spec.env,
                "arch": c.spec.arch,
            });
            if full {
                v["epochs"] = json!(c.epochs);
                v["total_steps"] = json!(c.total_steps());
                v["seeds"] = json!(c.seeds);
                v["run_seeds"] = json!(c.runs().map(|(_, s)| s).collect::<Vec<_>>());
                v["spec"] = serde_json::to_value(&c.spec).unwrap_or(Value::Null);
            }
            v
        })
        .collect();
    let doc = json!({
        "file": exp.file.display().to_string(),
        "name": exp.name,
        "description": exp.description,
        "profile": exp.profile,
        "profile_description": exp.profile_description,
        "profiles": exp.profiles,
        "cells": cells,
    });
    let mut s = serde_json::to_string_pretty(&doc).unwrap_or_default();
    s.push('\n');
    s
}
