//! Frames and numbers -> figures and one self-contained HTML page, plus `report.json` with
//! every number of the page.
//!
//! [`figures`] builds Figures 3-5 from an [`Analysis`] (drawn by [`figure`]), [`tables`] the
//! HTML tables, [`verdict`] the reproduction verdict and claims at the top, [`page`] the page, [`json`] the document, [`style`] the colours and CSS.
pub mod figure;
pub mod figures;
pub mod gaits;
pub mod json;
pub mod page;
pub mod style;
pub mod tables;
pub mod trace;
pub mod verdict;

use std::path::{Path, PathBuf};

use crate::analysis::final_perf::FINAL_WINDOW;
use crate::analysis::{Analysis, Source};
pub use json::{ExperimentInfo, ReportJson};

/// A rendered report.
#[derive(Debug)]
pub struct Rendered {
    /// `index.html`.
    pub html: String,
    /// `report.json`.
    pub json: String,
}

/// Remarks for the top of the page: absent data, short runs, warnings.
pub fn notes(a: &Analysis) -> Vec<String> {
    let mut n = a.data.warnings.clone();
    let ours: Vec<_> = a
        .data
        .runs
        .iter()
        .filter(|r| r.key.source == Source::Ours)
        .collect();
    let with_data = ours.iter().filter(|r| r.epochs_done > 0).count();
    let originals = a
        .data
        .runs
        .iter()
        .filter(|r| r.key.source == Source::Original)
        .count();
    if with_data == 0 {
        n.push(if originals > 0 {
            format!(
                "None of our {} runs of these cells are in the store yet: the figures and tables \
                 show the original authors' runs only ({originals} runs). Run them with `wsrl grid run`.",
                ours.len()
            )
        } else {
            format!(
                "None of the {} runs of these cells are in the store yet: there is nothing to \
                 draw. Run them with `wsrl grid run`.",
                ours.len()
            )
        });
    } else if with_data < ours.len() {
        n.push(format!(
            "{} of our {} runs have no records yet (see the audit).",
            ours.len() - with_data,
            ours.len()
        ));
    }
    let short = a
        .finals
        .iter()
        .filter(|f| f.key.source == Source::Ours && (f.epochs as usize) < FINAL_WINDOW)
        .map(|f| f.epochs)
        .max();
    if let Some(e) = short {
        n.push(format!(
            "Our runs are shorter than {FINAL_WINDOW} epochs (at most {e}): their final \
             performance is the mean over all their epochs, and the 50-epoch figures are means \
             over all epochs too. Numbers at this scale test the pipeline, not the paper."
        ));
    }
    n
}

/// Renders the page and report.json.
pub fn render(
    a: &Analysis,
    experiments: &[ExperimentInfo],
    store: &Path,
    generated: &str,
) -> Result<Rendered, String> {
    render_with(a, experiments, store, generated, None)
}

/// [`render`] with the Gaits section of `gallery` (its clips already written beside the page).
pub fn render_with(
    a: &Analysis,
    experiments: &[ExperimentInfo],
    store: &Path,
    generated: &str,
    gallery: Option<&crate::render::gallery::Gallery>,
) -> Result<Rendered, String> {
    let evals = a.data.eval_series().map_err(|e| e.to_string())?;
    let figs = vec![
        figures::figure3(a),
        figures::figure4(a),
        figures::figure5(a, &evals),
    ];
    let notes = notes(a);
    let algorithms: Vec<&str> = a.data.algorithms().into_iter().collect();
    let protocol = json::protocol(&algorithms);
    let provenance = json::provenance(a);
    let title = format!(
        "wsrl report: {}",
        experiments
            .iter()
            .map(|e| e.name.as_str())
            .collect::<Vec<_>>()
            .join(" + ")
    );
    let store_s = store.display().to_string();
    let html = page::render(
        a,
        &page::PageInput {
            title: &title,
            experiments,
            store: &store_s,
            generated,
            notes: &notes,
            figures: &figs,
            protocol: &protocol,
            provenance: &provenance,
            evals: &evals,
            gallery,
        },
    );
    let doc = ReportJson {
        format: json::REPORT_FORMAT,
        title,
        generated: generated.to_string(),
        store: store_s,
        compare: a.data.compare_original.then_some("original"),
        experiments,
        protocol,
        notes: &notes,
        cells: &a.data.cells,
        runs: &a.data.runs,
        figures: &figs,
        curves: &a.curves,
        seeds: &a.finals,
        summaries: &a.summaries,
        vs_baseline: &a.vs_baseline,
        vs_original: &a.vs_original,
        audit: &a.audit,
        verdicts: &a.verdicts,
        claims: &a.claims,
        questions: &a.questions,
        traces: &a.traces,
        provenance,
    };
    // Compact: the paper's 1000- and 3000-epoch curves make an indented file 1.6x as large;
    // `jq .` indents it for reading.
    let mut json = serde_json::to_string(&doc).map_err(|e| e.to_string())?;
    json.push('\n');
    Ok(Rendered { html, json })
}

/// Writes `index.html` and `report.json` into `dir` (created), each through a temporary file
/// renamed into place; returns the page's path.
pub fn write(dir: &Path, r: &Rendered) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    for (name, body) in [("report.json", &r.json), ("index.html", &r.html)] {
        let tmp = dir.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, body)?;
        std::fs::rename(&tmp, dir.join(name))?;
    }
    Ok(dir.join("index.html"))
}
