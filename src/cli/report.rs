//! `wsrl report FILE...`: the HTML report and its report.json.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::CliError;
use crate::analysis::{self, Analysis};
use crate::report::{self, ExperimentInfo};
use crate::spec;
use crate::store::Store;
use crate::store::manifest::now_rfc3339;

/// What to compare with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CompareWith {
    /// The original authors' runs: imported into the store with `wsrl import-baselines`, else
    /// the shipped `reference/original-runs.parquet`.
    Original,
}

/// The experiments a report or audit is about.
#[derive(Debug, Args)]
pub struct Inputs {
    /// Experiment files (TOML).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Profile (paper, quick, smoke, or one the file defines); default: the file's.
    #[arg(long)]
    pub profile: Option<String>,
    /// Store root (default: $WSRL_STORE or runs/).
    #[arg(long, env = "WSRL_STORE")]
    pub store: Option<PathBuf>,
    /// Show another source's runs beside ours.
    #[arg(long, value_enum)]
    pub compare: Option<CompareWith>,
}

/// Arguments of `wsrl report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The experiments, their profile, the store, the comparison.
    #[command(flatten)]
    pub inputs: Inputs,
    /// Output folder (default: reports/<experiment names joined by +>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON document (the page's path, the verdict per cell, the claims) instead of
    /// the text summary.
    #[arg(long)]
    pub json: bool,
    /// Leave out the Gaits section (no policy replayed, nothing filmed).
    #[arg(long)]
    pub no_gaits: bool,
    /// The Gaits section without clips: the coordination plots only (no renderer opened).
    #[arg(long)]
    pub no_clips: bool,
}

/// Resolves the experiment files, loads their runs and computes every number.
pub fn analyse_inputs(inputs: &Inputs) -> Result<Analysis, CliError> {
    analyse_with(inputs).map(|(a, _, _)| a)
}

fn analyse_with(inputs: &Inputs) -> Result<(Analysis, Vec<spec::Experiment>, Store), CliError> {
    let exps = super::resolve_files(&inputs.files, inputs.profile.as_deref())?;
    let store = Store::open_default(inputs.store.as_deref()).map_err(CliError::bad_input)?;
    let data = analysis::load::load(&exps, &store, inputs.compare == Some(CompareWith::Original))
        .map_err(CliError::other)?;
    let a = analysis::analyse(data).map_err(CliError::other)?;
    Ok((a, exps, store))
}

/// Runs `wsrl report`.
pub fn run(args: ReportArgs) -> Result<i32, CliError> {
    let (a, exps, store) = analyse_with(&args.inputs)?;
    for w in &a.data.warnings {
        eprintln!("warning: {w}");
    }
    let infos: Vec<ExperimentInfo> = exps
        .iter()
        .map(|e| ExperimentInfo {
            name: e.name.clone(),
            file: e.file.display().to_string(),
            profile: e.profile.clone(),
            description: e.description.clone(),
        })
        .collect();
    let out = args.out.unwrap_or_else(|| {
        PathBuf::from("reports").join(
            exps.iter()
                .map(|e| e.name.as_str())
                .collect::<Vec<_>>()
                .join("+"),
        )
    });
    // The gaits first: their clips go beside the page, which links them.
    let gallery = (!args.no_gaits).then(|| {
        crate::render::gallery::gallery(
            &a,
            &store,
            &out,
            &crate::render::ClipOptions::default(),
            !args.no_clips,
        )
    });
    if let Some(g) = &gallery {
        if let Some(e) = g.render_error.as_ref().filter(|_| !args.no_clips) {
            eprintln!("warning: no clips in the report: {e}");
        }
        if !g.without_policy.is_empty() {
            eprintln!(
                "note: {} runs the Gaits section would show have no policy file (packed before \
                 runs kept one and without a final checkpoint to take it from, or of an algorithm \
                 that exports none)",
                g.without_policy.len()
            );
        }
    }
    let mut rendered =
        report::render_with(&a, &infos, store.root(), &now_rfc3339(), gallery.as_ref())
            .map_err(CliError::other)?;
    // Embed the per-run fingerprints `wsrl diff` needs, so two report folders can be diffed
    // after their stores are gone.
    // Only the runs reported: the experiments' seeds of each cell, not every seed the store
    // holds of it (a cell's hash leaves its seeds out).
    let runs = crate::store::SpecRuns::of(&exps);
    let mut side = crate::diff::Side::from_store(&store, Some(&runs)).map_err(CliError::other)?;
    side.reproduction = a
        .verdicts
        .iter()
        .filter_map(|v| {
            let c = a.data.cell(&v.cell)?;
            Some(crate::diff::SideVerdict::of(v, &c.hash))
        })
        .collect();
    let mut doc: serde_json::Value =
        serde_json::from_str(&rendered.json).map_err(CliError::other)?;
    if let Some(obj) = doc.as_object_mut() {
        obj.insert(
            crate::diff::REPORT_KEY.to_string(),
            serde_json::to_value(&side).map_err(CliError::other)?,
        );
        if let Some(g) = &gallery {
            obj.insert(
                "gaits".to_string(),
                serde_json::to_value(g).map_err(CliError::other)?,
            );
        }
    }
    // Compact, as `report::render` writes it.
    rendered.json = serde_json::to_string(&doc).map_err(CliError::other)? + "\n";
    let page = report::write(&out, &rendered)
        .map_err(|e| CliError::other(format!("{}: {e}", out.display())))?;
    if args.json {
        let doc = serde_json::json!({
            "report": page.display().to_string(),
            "report_json": out.join("report.json").display().to_string(),
            "verdict_rule": crate::analysis::verdict::VERDICT_RULE,
            "verdicts": a.verdicts,
            "claims": a.claims,
            "traces": a.traces,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(CliError::other)?
        );
    } else {
        print!("{}", report::verdict::text(&a));
        print!("{}", report::trace::text(&a));
        println!("report: {}", page.display());
    }
    Ok(0)
}
