//! The one self-contained HTML page: inline SVG and CSS, no script, no external request.

use std::fmt::Write;

pub use super::figure::inline_svg;
use super::figures::Figure;
use super::json::{ExperimentInfo, Protocol, Provenance};
use super::tables::{self, esc};
use crate::analysis::Analysis;
use crate::analysis::final_perf::FINAL_WINDOW;

fn figure_html(f: &Figure, compare: bool) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<section id=\"{}\"><h2>{}</h2><figure>",
        f.id,
        esc(&f.title)
    );
    if !f.legend.is_empty() {
        h.push_str("<div class=\"legend\">");
        for l in &f.legend {
            let _ = write!(
                h,
                "<span><svg width=\"26\" height=\"10\"><line x1=\"1\" y1=\"5\" x2=\"25\" y2=\"5\" stroke=\"{}\" stroke-width=\"3\"{}/></svg>{}</span>",
                l.color,
                if l.dash.is_empty() {
                    String::new()
                } else {
                    format!(" stroke-dasharray=\"{}\"", l.dash)
                },
                esc(&l.label)
            );
        }
        if compare {
            h.push_str(
                "<span><svg width=\"26\" height=\"10\"><line x1=\"1\" y1=\"5\" x2=\"25\" y2=\"5\" stroke=\"#444\" stroke-width=\"2\"/></svg>ours</span>\
                 <span><svg width=\"26\" height=\"10\"><line x1=\"1\" y1=\"5\" x2=\"25\" y2=\"5\" stroke=\"#444\" stroke-width=\"2\" stroke-dasharray=\"6 4\"/></svg>original</span>",
            );
        }
        h.push_str("</div>");
    }
    let _ = write!(
        h,
        "<div class=\"grid{}\">",
        if f.two_columns { "" } else { " one" }
    );
    for p in &f.panels {
        h.push_str("<div class=\"panel\">");
        match (&p.svg, &p.absent) {
            (Some(svg), _) => h.push_str(&inline_svg(svg)),
            (None, Some(why)) => {
                let _ = write!(
                    h,
                    "<div class=\"absent\"><div><b>{}</b><br>{}</div></div>",
                    esc(&p.title),
                    esc(why)
                );
            }
            (None, None) => {}
        }
        for n in &p.notes {
            let _ = write!(
                h,
                "<div class=\"muted\" style=\"font-size:.85em\">{}</div>",
                esc(n)
            );
        }
        h.push_str("</div>");
    }
    h.push_str("</div>");
    let _ = write!(
        h,
        "<figcaption>{}</figcaption></figure></section>",
        esc(&f.caption)
    );
    h
}

/// Everything the page needs besides the analysis.
pub struct PageInput<'a> {
    /// Title.
    pub title: &'a str,
    /// The experiments.
    pub experiments: &'a [ExperimentInfo],
    /// The store's path.
    pub store: &'a str,
    /// When.
    pub generated: &'a str,
    /// Top-of-page remarks.
    pub notes: &'a [String],
    /// The figures.
    pub figures: &'a [Figure],
    /// Definitions.
    pub protocol: &'a Protocol,
    /// Provenance.
    pub provenance: &'a Provenance,
    /// Each run's eval returns (sparklines).
    pub evals: &'a super::figures::EvalSeries,
    /// The gaits (clips, filmstrips, limb coordination), when the report has them.
    pub gallery: Option<&'a crate::render::gallery::Gallery>,
}

/// The page.
pub fn render(a: &Analysis, p: &PageInput<'_>) -> String {
    let compare = a.data.compare_original;
    let mut h = String::with_capacity(1 << 20);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{}</title><style>{}</style></head><body>",
        esc(p.title),
        super::style::CSS
    );
    let ours = a
        .data
        .runs
        .iter()
        .filter(|r| r.key.source == crate::analysis::Source::Ours)
        .collect::<Vec<_>>();
    let ours_with_data = ours.iter().filter(|r| r.epochs_done > 0).count();
    let originals = a
        .data
        .runs
        .iter()
        .filter(|r| r.key.source == crate::analysis::Source::Original)
        .count();
    let _ = write!(
        h,
        "<header><h1>{}</h1><p class=\"muted\">{} &middot; profile {} &middot; store <code>{}</code> &middot; written {}<br>\
         {} cells{}; our runs: {} of {} seeds have records{}</p></header>",
        esc(p.title),
        esc(&p
            .experiments
            .iter()
            .map(|e| format!("{} ({})", e.name, e.file))
            .collect::<Vec<_>>()
            .join(", ")),
        esc(&p
            .experiments
            .iter()
            .map(|e| e.profile.clone())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect::<Vec<_>>()
            .join(", ")),
        esc(p.store),
        esc(p.generated),
        a.data.cells.len(),
        {
            // Only reports with other algorithms than the paper's say which (DDPG reports
            // stay as they were).
            let algos = a.data.algorithms();
            if algos.iter().all(|&x| x == "ddpg") {
                String::new()
            } else {
                format!(
                    ", trained with {}",
                    algos
                        .iter()
                        .map(|x| x.to_uppercase())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
        },
        ours_with_data,
        ours.len(),
        if compare {
            format!("; original runs compared with: {originals}")
        } else {
            String::new()
        }
    );
    // What each experiment is for and what it can show, as its spec says (`description`).
    for e in p.experiments.iter().filter(|e| !e.description.is_empty()) {
        let _ = write!(
            h,
            "<p class=\"about\"><b>{}</b>: {}</p>",
            esc(&e.name),
            esc(&e.description)
        );
    }
    h.push_str(if compare {
        "<nav><ul><li><a href=\"#verdict\">Verdict</a></li><li><a href=\"#claims\">Claims</a></li><li><a href=\"#trace\">Where they part</a></li>"
    } else {
        "<nav><ul>"
    });
    if !a.questions.is_empty() {
        h.push_str("<li><a href=\"#sharing\">Does sharing help?</a></li>");
    }
    let gaits_html = p.gallery.map(super::gaits::section).unwrap_or_default();
    let _ = write!(
        h,
        "<li><a href=\"#figure-3\">Figure 3</a></li><li><a href=\"#figure-4\">Figure 4</a></li>\
         <li><a href=\"#figure-5\">Figure 5</a></li>{}<li><a href=\"#final\">Final performance</a></li>\
         <li><a href=\"#vs-baseline\">Versus baseline</a></li><li><a href=\"#audit\">Audit</a></li>\
         <li><a href=\"#provenance\">Provenance</a></li></ul></nav>",
        if gaits_html.is_empty() {
            ""
        } else {
            "<li><a href=\"#gaits\">Gaits</a></li>"
        }
    );
    for n in p.notes {
        let _ = write!(h, "<div class=\"note\">{}</div>", esc(n));
    }
    h.push_str(&super::verdict::section(a));
    h.push_str(&super::verdict::questions_section(a));
    h.push_str(&super::trace::section(a));
    for f in p.figures {
        h.push_str(&figure_html(f, compare));
    }
    h.push_str(&gaits_html);

    let _ = write!(
        h,
        "<section id=\"final\"><h2>Final performance</h2><p>Per seed, the mean evaluation return \
         over its last {FINAL_WINDOW} epochs; across seeds, the columns below. <code>n</code> is \
         the number of seeds every number of its row rests on.{}</p>{}</section>",
        if compare {
            " Original rows are the original authors' runs of the same robot, architecture and \
             settings (see the cells table for the pool); the last four columns test ours \
             against them: difference of means, Welch's t-test, a permutation test and the \
             probability that a seed of ours ends above a seed of theirs."
        } else {
            ""
        },
        format_args!("<div class=\"scroll\">{}</div>", tables::final_table(a))
    );
    let _ = write!(
        h,
        "<section id=\"vs-baseline\"><h2>Versus baseline</h2><p>Each architecture against the \
         Baseline of the same robot and settings, on the final return. A permutation p below \
         0.05 with 10 seeds per side is weak evidence on its own; the probability of \
         improvement says how often a seed of the architecture beats a seed of the \
         baseline.</p>{}</section>",
        format_args!("<div class=\"scroll\">{}</div>", tables::baseline_table(a))
    );
    let _ = write!(
        h,
        "<section id=\"audit\"><h2>Per-seed audit</h2><p>Every seed classified: \
         <span class=\"v-diverged\">diverged</span> (the manifest says the trainer stopped it \
         for non-finite numbers), <span class=\"v-incomplete\">incomplete</span> (not every \
         epoch is there), <span class=\"v-collapsed\">collapsed</span>, or \
         <span class=\"v-ok\">ok</span>. Collapsed: {} The sparkline is the seed's evaluation \
         return over its epochs, scaled to its own range (hover for the values); a red dot \
         marks a failing seed.</p>{}</section>",
        esc(&p.protocol.collapse_rule),
        format_args!(
            "<div class=\"scroll\">{}</div>",
            tables::audit_table(
                a,
                p.evals,
                &p.gallery
                    .map(|g| g.gaits.iter().map(|x| x.run.clone()).collect::<Vec<_>>())
                    .unwrap_or_default()
            )
        )
    );

    h.push_str("<section id=\"provenance\"><h2>Provenance</h2><dl class=\"prov\">");
    let dl = |h: &mut String, k: &str, v: String| {
        let _ = write!(h, "<dt>{}</dt><dd>{}</dd>", esc(k), v);
    };
    dl(&mut h, "evaluation", esc(&p.protocol.evaluation));
    dl(
        &mut h,
        "final performance",
        esc(&p.protocol.final_performance),
    );
    dl(&mut h, "curves", esc(&p.protocol.curves));
    dl(&mut h, "statistics", esc(&p.protocol.statistics));
    let pv = p.provenance;
    dl(
        &mut h,
        "code of our runs",
        if pv.code.is_empty() {
            "no runs of ours".into()
        } else {
            pv.code
                .iter()
                .map(|c| {
                    format!(
                        "wsrl {} built from <code>{}</code>, checkout <code>{}</code>{}, {} ({} sessions)",
                        esc(&c.value.crate_version),
                        esc(&c.value.build_commit),
                        esc(c.value.checkout_commit.as_deref().unwrap_or("unknown")),
                        match c.value.dirty {
                            Some(true) => " with uncommitted changes",
                            Some(false) => "",
                            None => " (dirty state unknown)",
                        },
                        esc(&c.value.rustc),
                        c.sessions
                    )
                })
                .collect::<Vec<_>>()
                .join("<br>")
        },
    );
    dl(
        &mut h,
        "MuJoCo",
        if pv.mujoco.is_empty() {
            "no runs of ours".into()
        } else {
            pv.mujoco
                .iter()
                .map(|m| format!("{} ({} sessions)", esc(&m.value), m.sessions))
                .collect::<Vec<_>>()
                .join(", ")
        },
    );
    dl(
        &mut h,
        "machines",
        if pv.machines.is_empty() {
            "no runs of ours".into()
        } else {
            pv.machines
                .iter()
                .map(|m| {
                    format!(
                        "{}: {}, {} logical CPUs, {}; SIMD {} ({} sessions)",
                        esc(&m.value.hostname),
                        esc(m.value.cpu_model.as_deref().unwrap_or("unknown CPU")),
                        m.value.logical_cpus,
                        esc(&m.value.os),
                        esc(&m.value.detected_features.join(" ")),
                        m.sessions
                    )
                })
                .collect::<Vec<_>>()
                .join("<br>")
        },
    );
    dl(
        &mut h,
        "report written by",
        format!(
            "wsrl {} built from <code>{}</code>",
            esc(&pv.report_code.crate_version),
            esc(&pv.report_code.build_commit)
        ),
    );
    if let Some(o) = &pv.original {
        dl(
            &mut h,
            "original runs",
            format!(
                "{}; {} runs, {} epochs, imported {} from <code>{}</code> (BLAKE3 <code>{}</code>){}",
                esc(&o.description),
                o.runs,
                o.epochs,
                esc(&o.imported),
                esc(&o.imported_from),
                esc(&o.input_blake3[..o.input_blake3.len().min(16)]),
                if o.skipped.is_empty() {
                    String::new()
                } else {
                    format!("; {} empty inputs skipped", o.skipped.len())
                }
            ),
        );
    } else if compare {
        dl(
            &mut h,
            "original runs",
            "not found: neither imported into this store (<code>wsrl import-baselines PATH</code>) nor the shipped <code>reference/original-runs.parquet</code> (or <code>$WSRL_REFERENCE</code>)".into(),
        );
    }
    h.push_str("</dl><h3>Cells</h3>");
    h.push_str(&tables::cells_table(a));
    let _ = write!(
        h,
        "<p class=\"muted\">Short names in notes: {}.</p>",
        crate::arch::Arch::known()
            .iter()
            .map(|&x| format!("{} = {}", x.short_name(), x.paper_name()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    h.push_str("</section></body></html>\n");
    h
}
