//! The paper's figures from an [`Analysis`]: Figure 3 (the four robots, smoothed mean and
//! 25-75 band per architecture), Figure 4 (Walker2d, unsmoothed means) and Figure 5 (Ant:
//! every seed of the 2-unit bottleneck and of Commander-2-Controller-2, failing seeds marked;
//! the best run of each). A panel without data says why instead of drawing empty axes.

use serde::Serialize;

use super::figure::{ChartSpec, Dash, Series, line_chart};
use super::style::{arch_color, dash};
use crate::analysis::band::rolling_mean;
use crate::analysis::{Analysis, ReportCell, Source, Verdict};
use crate::arch::Arch;
use crate::env::Robot;

pub use crate::analysis::load::EvalSeries;

/// One line of a panel, as report.json lists it (the numbers are in `curves`/`seeds`).
#[derive(Clone, Debug, Serialize)]
pub struct PanelSeries {
    /// Legend label.
    pub label: String,
    /// Ours or original.
    pub source: Source,
    /// The cell.
    pub cell: String,
    /// The architecture.
    pub arch: Arch,
    /// The run, for per-seed lines.
    pub run: Option<String>,
    /// Most seeds any point rests on.
    pub seeds: u32,
    /// Points drawn.
    pub points: usize,
    /// Marked as a failing seed.
    pub marked: bool,
}

/// One chart of a figure, or the reason it is not drawn.
#[derive(Clone, Debug, Serialize)]
pub struct Panel {
    /// Its title.
    pub title: String,
    /// The lines.
    pub series: Vec<PanelSeries>,
    /// Why it is not drawn (no data).
    pub absent: Option<String>,
    /// Remarks under it (e.g. which architectures have no runs of ours).
    pub notes: Vec<String>,
    /// The inline SVG.
    #[serde(skip)]
    pub svg: Option<String>,
}

impl Panel {
    /// An empty panel titled `title`.
    fn new(title: String) -> Panel {
        Panel {
            title,
            series: Vec::new(),
            absent: None,
            notes: Vec::new(),
            svg: None,
        }
    }
}

/// A legend entry.
#[derive(Clone, Debug, Serialize)]
pub struct LegendEntry {
    /// The architecture.
    pub arch: Arch,
    /// Its paper name (with the cell's variant when the report has several of it).
    pub label: String,
    /// `#rrggbb`.
    pub color: String,
    /// The line's SVG `stroke-dasharray`; empty (and left out of report.json) for solid.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub dash: String,
}

/// What a legend entry draws: the architecture, its label, and the line's pattern.
type Drawn = (Arch, usize, String, Dash);

/// A figure.
#[derive(Clone, Debug, Serialize)]
pub struct Figure {
    /// `figure-3`, ...
    pub id: String,
    /// Its title.
    pub title: String,
    /// The caption: what is drawn, how it is computed.
    pub caption: String,
    /// Architectures in it.
    pub legend: Vec<LegendEntry>,
    /// Its panels, in reading order.
    pub panels: Vec<Panel>,
    /// Two panels per row (else one).
    pub two_columns: bool,
}

fn sources(a: &Analysis) -> Vec<Source> {
    if a.data.compare_original {
        vec![Source::Ours, Source::Original]
    } else {
        vec![Source::Ours]
    }
}

fn label(c: &ReportCell, source: Source, compare: bool) -> String {
    if compare {
        format!("{} ({})", c.display_name(), source.label())
    } else {
        c.display_name()
    }
}

/// One entry per architecture, or per cell where the report has several of one architecture
/// (their lines dotted or long-dashed, as drawn).
fn legend(drawn: impl IntoIterator<Item = Drawn>) -> Vec<LegendEntry> {
    let mut v: Vec<Drawn> = drawn.into_iter().collect();
    v.sort_by(|a, b| (a.0, a.1, &a.2).cmp(&(b.0, b.1, &b.2)));
    v.dedup_by(|a, b| (a.0, &a.2) == (b.0, &b.2));
    v.into_iter()
        .map(|(a, _, label, d)| LegendEntry {
            arch: a,
            label,
            color: super::style::hex(arch_color(a)),
            dash: d.svg_dasharray(),
        })
        .collect()
}

/// The legend entry of our line of cell `c`.
fn drawn(c: &ReportCell) -> Drawn {
    (
        c.arch,
        c.variant_rank,
        c.display_name(),
        dash(Source::Ours, c.variant_rank),
    )
}

fn chart(title: &str, size: (u32, u32), series: &[Series]) -> Result<String, String> {
    line_chart(
        &ChartSpec {
            title: title.to_string(),
            x_label: "simulation steps".into(),
            y_label: "average return".into(),
            size,
            legend: false,
            x_range: None,
        },
        series,
    )
}

fn finish(mut p: Panel, series: Vec<Series>, size: (u32, u32), absent: String) -> Panel {
    if series.iter().all(|s| s.y.iter().all(|v| !v.is_finite())) {
        p.absent = Some(absent);
        return p;
    }
    match chart(&p.title, size, &series) {
        Ok(svg) => p.svg = Some(svg),
        Err(e) => p.absent = Some(format!("the chart could not be drawn: {e}")),
    }
    p
}

fn no_runs_note(a: &Analysis, cells: &[&ReportCell], source: Source) -> Option<String> {
    let missing: Vec<String> = cells
        .iter()
        .filter(|c| a.curve(source, &c.cell).is_none())
        .map(|c| c.display_name())
        .collect();
    if missing.is_empty() {
        return None;
    }
    Some(match source {
        Source::Ours => format!("no runs of ours yet: {}", missing.join(", ")),
        Source::Original => format!("no original runs of {}", missing.join(", ")),
    })
}

fn seeds_note(a: &Analysis, cells: &[&ReportCell], source: Source) -> Option<String> {
    let parts: Vec<String> = cells
        .iter()
        .filter_map(|c| {
            let cv = a.curve(source, &c.cell)?;
            let n = cv.n.iter().max().copied().unwrap_or(0);
            let last = cv.step.last().copied().unwrap_or(0.0);
            let variant = if c.variant.is_empty() {
                String::new()
            } else {
                format!(" ({})", c.variant)
            };
            Some(format!(
                "{}{variant} {n} seeds to {}",
                Arch::short_name(c.arch),
                super::figure::format_steps(last)
            ))
        })
        .collect();
    (!parts.is_empty()).then(|| format!("{}: {}", source.label(), parts.join("; ")))
}

/// The cells whose across-seed curves figures 3 and 4 draw on `env`: every architecture but
/// the bottlenecks (Figure 5's).
fn curve_cells(a: &Analysis, env: Robot) -> Vec<&ReportCell> {
    a.data
        .cells
        .iter()
        .filter(|c| c.env == env && !Arch::has_bottleneck(c.arch))
        .collect()
}

/// Which across-seed curve a panel draws.
#[derive(Clone, Copy)]
enum Smoothing {
    /// Figure 3: the smoothed mean and its smoothed 25-75 band, thick lines.
    Smoothed,
    /// Figure 4: the raw mean, thin lines.
    Raw,
}

/// Each source's across-seed curve of every cell into `p` (and the lines to draw), with the
/// panel's notes on seeds and on cells without runs; what is drawn goes to `archs`.
fn cell_curves(
    a: &Analysis,
    cells: &[&ReportCell],
    smoothing: Smoothing,
    p: &mut Panel,
    archs: &mut Vec<Drawn>,
) -> Vec<Series> {
    let compare = a.data.compare_original;
    let mut series = Vec::new();
    for &source in &sources(a) {
        for c in cells {
            let Some(cv) = a.curve(source, &c.cell) else {
                continue;
            };
            archs.push(drawn(c));
            let (y, band, width) = match smoothing {
                Smoothing::Smoothed => (
                    cv.mean_smooth.clone(),
                    Some((cv.p25_smooth.clone(), cv.p75_smooth.clone())),
                    2,
                ),
                Smoothing::Raw => (cv.mean.clone(), None, 1),
            };
            series.push(Series {
                label: label(c, source, compare),
                color: arch_color(c.arch),
                x: cv.step.clone(),
                y,
                band,
                dash: dash(source, c.variant_rank),
                width,
                end_label: None,
            });
            p.series.push(PanelSeries {
                label: label(c, source, compare),
                source,
                cell: c.cell.clone(),
                arch: c.arch,
                run: None,
                seeds: cv.n.iter().max().copied().unwrap_or(0),
                points: cv.step.len(),
                marked: false,
            });
        }
        p.notes.extend(seeds_note(a, cells, source));
        p.notes.extend(no_runs_note(a, cells, source));
    }
    series
}

/// Figure 3: per robot, every non-bottleneck architecture's smoothed across-seed mean with
/// its smoothed 25-75 band; the original dashed beside ours.
pub fn figure3(a: &Analysis) -> Figure {
    let compare = a.data.compare_original;
    let mut archs = Vec::new();
    let mut panels = Vec::new();
    for env in Robot::ALL {
        let cells = curve_cells(a, env);
        let mut p = Panel::new(env.id().to_string());
        if cells.is_empty() {
            p.absent = Some(format!("{} is not in these experiments.", env.id()));
            panels.push(p);
            continue;
        }
        let series = cell_curves(a, &cells, Smoothing::Smoothed, &mut p, &mut archs);
        let names: Vec<String> = cells.iter().map(|c| c.display_name()).collect();
        let absent = format!(
            "No runs in the store for {} ({}).{}",
            env.id(),
            names.join(", "),
            if compare {
                " No original runs match these cells either."
            } else {
                ""
            }
        );
        panels.push(finish(p, series, (640, 420), absent));
    }
    Figure {
        id: "figure-3".into(),
        title: "Figure 3: learning curves on the four robots".into(),
        caption: format!(
            "Average return of the evaluation episodes (5 noise-free episodes after each 1000-step \
             epoch) against simulation steps. Line: mean across seeds at each step; band: 25th to \
             75th percentile across seeds (linear interpolation); all three smoothed by a trailing \
             rolling mean over 50 evaluations (at least 1), as the authors' notebook draws the \
             paper's figure.{}",
            if compare {
                " Solid: our runs; dashed, lighter band: the original authors' runs \
                 (Humanoid: their 3M runs and their 8M runs cut at 3M steps)."
            } else {
                ""
            }
        ),
        legend: legend(archs),
        panels,
        two_columns: true,
    }
}

/// Figure 4: Walker2d, the across-seed mean without smoothing.
pub fn figure4(a: &Analysis) -> Figure {
    let env = Robot::WALKER2D;
    let cells = curve_cells(a, env);
    let mut p = Panel::new(format!("{} (unsmoothed)", env.id()));
    let mut archs = Vec::new();
    let panel = if cells.is_empty() {
        p.absent = Some(format!("{} is not in these experiments.", env.id()));
        p
    } else {
        let series = cell_curves(a, &cells, Smoothing::Raw, &mut p, &mut archs);
        finish(
            p,
            series,
            (1100, 460),
            format!("No runs in the store for {}.", env.id()),
        )
    };
    Figure {
        id: "figure-4".into(),
        title: "Figure 4: Walker2d without smoothing".into(),
        caption: "The across-seed mean of the evaluation return at each epoch, unsmoothed: how \
                  much the curves of Figure 3 move from one evaluation to the next."
            .into(),
        legend: legend(archs),
        panels: vec![panel],
        two_columns: false,
    }
}

const FIG5_ARCHS: [Arch; 2] = [
    Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2,
    Arch::COMMANDER2_CONTROLLER2,
];

fn failing(a: &Analysis, source: Source, run: &str) -> bool {
    a.verdict(source, run)
        .is_some_and(|v| matches!(v.verdict, Verdict::Collapsed | Verdict::Diverged))
}

/// Figure 5: Ant; every seed of the 2-unit bottleneck and of Commander-2-Controller-2, each
/// smoothed, failing seeds marked; then the raw eval return of each one's best run.
pub fn figure5(a: &Analysis, evals: &EvalSeries) -> Figure {
    let env = Robot::ANT;
    let mut panels = Vec::new();
    let mut best_panels = Vec::new();
    let mut archs = Vec::new();
    for &source in &sources(a) {
        let mut best_series = Vec::new();
        let mut best_p = Panel::new(format!(
            "Ant-v2: best run of each network ({})",
            source.label()
        ));
        for arch in FIG5_ARCHS {
            // With several cells of the architecture on Ant (two algorithms), the first, named.
            let Some(cell) = a.data.cells.iter().find(|c| c.env == env && c.arch == arch) else {
                let mut p = Panel::new(format!(
                    "Ant-v2: {} ({}), every seed",
                    arch.paper_name(),
                    source.label()
                ));
                p.absent = Some(format!(
                    "{} on Ant-v2 is not in these experiments (the paper's, under DDPG: experiments/paper/figure5.toml).",
                    arch.paper_name()
                ));
                best_p
                    .notes
                    .push(format!("{}: not in these experiments", arch.paper_name()));
                panels.push(p);
                continue;
            };
            let mut p = Panel::new(format!(
                "Ant-v2: {} ({}), every seed",
                cell.display_name(),
                source.label()
            ));
            let mut series = Vec::new();
            let mut marked = Vec::new();
            let mut best: Option<(f64, &str, u32)> = None;
            for r in a.data.runs_of(source, &cell.cell) {
                let Some(ev) = evals.get(&(source, r.key.run.clone())) else {
                    continue;
                };
                let x: Vec<f64> = ev.iter().map(|e| e.1).collect();
                let y: Vec<f64> = ev.iter().map(|e| e.2).collect();
                let fail = failing(a, source, &r.key.run);
                if fail {
                    marked.push(format!("seed {}", r.key.seed));
                }
                if let Some(f) = a
                    .finals
                    .iter()
                    .find(|f| f.key.source == source && f.key.run == r.key.run)
                    && f.complete
                    && f.final_return.is_finite()
                    && best.is_none_or(|b| f.final_return > b.0)
                {
                    best = Some((f.final_return, &r.key.run, r.key.seed));
                }
                p.series.push(PanelSeries {
                    label: format!("seed {}", r.key.seed),
                    source,
                    cell: cell.cell.clone(),
                    arch,
                    run: Some(r.key.run.clone()),
                    seeds: 1,
                    points: x.len(),
                    marked: fail,
                });
                series.push(Series {
                    label: format!("seed {}", r.key.seed),
                    color: arch_color(arch),
                    x,
                    y: rolling_mean(&y, crate::analysis::curves::SMOOTHING_WINDOW),
                    band: None,
                    dash: Dash::Solid,
                    width: if fail { 2 } else { 1 },
                    // The cross marks the end; the seeds are named in the panel's note (labels
                    // at the end would pile up where failing seeds meet, at -3000).
                    end_label: fail.then(String::new),
                });
            }
            if !series.is_empty() {
                archs.push(drawn(cell));
            }
            if series.is_empty() {
                // Nothing to count: the panel says why.
            } else if marked.is_empty() {
                p.notes
                    .push(format!("{} seeds; none failing", series.len()));
            } else {
                p.notes.push(format!(
                    "{} seeds; failing (collapsed or diverged; thick, with a cross at the end): {}",
                    series.len(),
                    marked.join(", ")
                ));
            }
            let absent = match source {
                Source::Ours => format!("No runs of {} on Ant-v2 in the store.", arch.paper_name()),
                Source::Original => format!("No original runs of {} on Ant-v2.", arch.paper_name()),
            };
            panels.push(finish(p, series, (640, 400), absent));
            if let Some((fin, run, seed)) = best
                && let Some(ev) = evals.get(&(source, run.to_string()))
            {
                let label = format!("{} seed {seed}", cell.display_name());
                best_p.series.push(PanelSeries {
                    label: label.clone(),
                    source,
                    cell: cell.cell.clone(),
                    arch,
                    run: Some(run.to_string()),
                    seeds: 1,
                    points: ev.len(),
                    marked: false,
                });
                best_p.notes.push(format!(
                    "{}: seed {seed} (final return {fin:.0})",
                    cell.display_name()
                ));
                best_series.push(Series {
                    label,
                    color: arch_color(arch),
                    x: ev.iter().map(|e| e.1).collect(),
                    y: ev.iter().map(|e| e.2).collect(),
                    band: None,
                    dash: Dash::Solid,
                    width: 1,
                    end_label: None,
                });
            }
        }
        best_panels.push(finish(
            best_p,
            best_series,
            (640, 400),
            format!(
                "No complete runs ({}) of these networks on Ant-v2.",
                source.label()
            ),
        ));
    }
    // Reading order: one row per network (ours, then the original beside it), then the best
    // runs (ours, original).
    let n_src = sources(a).len();
    let mut slots: Vec<Option<Panel>> = panels.into_iter().map(Some).collect();
    let mut panels = Vec::new();
    for ai in 0..FIG5_ARCHS.len() {
        for si in 0..n_src {
            if let Some(p) = slots
                .get_mut(si * FIG5_ARCHS.len() + ai)
                .and_then(Option::take)
            {
                panels.push(p);
            }
        }
    }
    panels.extend(best_panels);
    Figure {
        id: "figure-5".into(),
        title: "Figure 5: Ant, the 2-unit command bottleneck seed by seed".into(),
        caption: "Top: every seed of Commander-2-Bottleneck-2-Controller-2 and of \
                  Commander-2-Controller-2 on Ant-v2, each seed's evaluation return smoothed by a \
                  trailing 50-evaluation rolling mean; failing seeds (collapsed or diverged in the \
                  audit below) are drawn thicker with a cross at their end, and named under the panel. \
                  Bottom: the raw (unsmoothed) evaluation return of the single best run of each \
                  network (highest final return)."
            .into(),
        legend: legend(archs),
        panels,
        two_columns: true,
    }
}
