//! A [`Diff`] as a terminal table and as one self-contained HTML page (inline SVG curves of
//! A and B overlaid for every changed cell).

use std::fmt::Write as _;

use super::compare::{CellDiff, Diff, SeedDiff, SeedStatus, SideSummary, Verdict};
use super::input::Side;
use crate::report::figure::{ChartSpec, Dash, Series, line_chart};

fn num(x: f64, prec: usize) -> String {
    if x.is_finite() {
        format!("{x:.prec$}")
    } else {
        "-".into()
    }
}

fn signed(x: f64, prec: usize) -> String {
    if x.is_finite() {
        format!("{x:+.prec$}")
    } else {
        "-".into()
    }
}

fn side_lines(name: &str, s: &SideSummary, out: &mut String) {
    let kind = match s.kind {
        super::input::InputKind::Store => "store",
        super::input::InputKind::Packed => "packed results",
        super::input::InputKind::Report => "report",
    };
    let _ = writeln!(
        out,
        "{name}  {}  ({kind}: {} cells, {} runs)",
        s.path, s.cells, s.runs
    );
    let list = |v: &[String]| {
        if v.is_empty() {
            "-".to_string()
        } else {
            v.join("; ")
        }
    };
    let _ = writeln!(out, "   code      {}", list(&s.code));
    let _ = writeln!(out, "   MuJoCo    {}   {}", list(&s.mujoco), list(&s.rustc));
    for p in &s.platforms {
        let _ = writeln!(out, "   platform  {p}");
    }
    for w in &s.warnings {
        let _ = writeln!(out, "   warning   {w}");
    }
}

/// What one seed did, in a line.
pub fn seed_line(s: &SeedDiff) -> String {
    match &s.status {
        SeedStatus::Identical => format!("seed {}: identical", s.seed_index),
        SeedStatus::OnlyInA => format!("seed {}: only in A ({} epochs)", s.seed_index, s.epochs_a),
        SeedStatus::OnlyInB => format!("seed {}: only in B ({} epochs)", s.seed_index, s.epochs_b),
        SeedStatus::Changed {
            first_epoch,
            fields,
            max_abs_diff,
            max_diff_epoch,
            notes,
        } => {
            let mut l = format!("seed {}: changed", s.seed_index);
            match first_epoch {
                Some(e) => {
                    let _ = write!(l, " from epoch {e}");
                }
                None => l.push_str(" (records agree)"),
            }
            if !fields.is_empty() {
                let _ = write!(l, " ({})", fields.join(", "));
            }
            if let Some(e) = max_diff_epoch {
                let _ = write!(
                    l,
                    "; largest |eval return B - A| {} at epoch {e}",
                    num(*max_abs_diff, 4)
                );
            }
            for n in notes {
                let _ = write!(l, "; {n}");
            }
            l
        }
    }
}

/// The terminal form.
pub fn table(d: &Diff) -> String {
    let mut out = String::new();
    side_lines("A", &d.headline.a, &mut out);
    side_lines("B", &d.headline.b, &mut out);
    let _ = writeln!(
        out,
        "=> {}: {}\n",
        if d.headline.bits_changed {
            "bits changed"
        } else {
            "no bit changed"
        },
        d.headline.message
    );
    let header = [
        "cell",
        "robot",
        "arch",
        "=",
        "≠",
        "A",
        "B",
        "mean A",
        "mean B",
        "Δmean",
        "ΔIQM",
        "p Welch",
        "p perm",
        "verdict",
        "reproduction",
    ];
    let rows: Vec<Vec<String>> = d
        .cells
        .iter()
        .map(|c| {
            let mean = |f: &Option<super::compare::FinalStats>| {
                f.as_ref().map_or("-".into(), |f| num(f.mean, 2))
            };
            vec![
                c.short.clone(),
                c.env.to_string(),
                c.arch.to_string(),
                c.identical.to_string(),
                c.changed.to_string(),
                c.only_in_a.to_string(),
                c.only_in_b.to_string(),
                mean(&c.final_a),
                mean(&c.final_b),
                signed(c.delta_mean, 2),
                signed(c.delta_iqm, 2),
                c.welch.map_or("-".into(), |t| num(t.p, 3)),
                c.permutation.map_or("-".into(), |t| num(t.p, 3)),
                c.verdict.label().to_string(),
                c.reproduction.label(),
            ]
        })
        .collect();
    let widths: Vec<usize> = (0..header.len())
        .map(|i| {
            rows.iter()
                .map(|r| r[i].chars().count())
                .chain([header[i].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: Vec<&str>| {
        let mut l = String::new();
        for (i, c) in cells.iter().enumerate() {
            let pad = widths[i] - c.chars().count();
            // Text left, numbers right.
            if (3..13).contains(&i) {
                let _ = write!(l, "{}{c}  ", " ".repeat(pad));
            } else {
                let _ = write!(l, "{c}{}  ", " ".repeat(pad));
            }
        }
        l.trim_end().to_string()
    };
    let _ = writeln!(out, "{}", line(header.to_vec()));
    for (c, r) in d.cells.iter().zip(&rows) {
        let _ = writeln!(out, "{}", line(r.iter().map(String::as_str).collect()));
        for s in c.seeds.iter().filter(|s| s.status.differs()) {
            let _ = writeln!(out, "    {}", seed_line(s));
        }
    }
    let t = &d.totals;
    let verdicts: Vec<String> = t.verdicts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    let _ = writeln!(
        out,
        "\n{} cells: {}. Seeds: {} identical, {} changed, {} only in A, {} only in B. Reproduction verdicts changed: {}.",
        t.cells,
        verdicts.join(", "),
        t.identical,
        t.changed,
        t.only_in_a,
        t.only_in_b,
        t.reproduction_changed
    );
    let _ = writeln!(
        out,
        "Columns: = identical seeds, ≠ changed, A/B only on that side; mean/IQM of per-seed final returns; tests of B against A."
    );
    let _ = writeln!(out, "Verdict rule: {}", d.verdict_rule);
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const A_COLOR: (u8, u8, u8) = (31, 119, 180);
const B_COLOR: (u8, u8, u8) = (255, 127, 14);

/// The curves of A (solid) and B (dashed) of every seed of a cell, as an SVG.
pub fn cell_chart(c: &CellDiff, a: &Side, b: &Side) -> Result<String, String> {
    let mut series = Vec::new();
    for (side, name, color, dashed) in [(a, "A", A_COLOR, false), (b, "B", B_COLOR, true)] {
        let Some(cell) = side.cell(&c.hash) else {
            continue;
        };
        for (i, r) in cell.runs.iter().enumerate() {
            let x: Vec<f64> = (1..=r.eval_return.len())
                .map(|e| (e as u64 * c.steps_per_epoch) as f64)
                .collect();
            series.push(Series {
                label: if i == 0 {
                    name.to_string()
                } else {
                    String::new()
                },
                color,
                x,
                y: r.eval_return.clone(),
                band: None,
                dash: if dashed { Dash::Dashed } else { Dash::Solid },
                width: if dashed { 2 } else { 1 },
                end_label: None,
            });
        }
    }
    // A grey mark where the curves first part.
    let first = c
        .seeds
        .iter()
        .filter_map(|s| match &s.status {
            SeedStatus::Changed { first_epoch, .. } => *first_epoch,
            _ => None,
        })
        .min();
    let ys = series.iter().flat_map(|s| &s.y).filter(|y| y.is_finite());
    let (lo, hi) = ys.fold((f64::MAX, f64::MIN), |(l, h), &y| (l.min(y), h.max(y)));
    if let Some(e) = first
        && lo <= hi
    {
        let x = (u64::from(e) * c.steps_per_epoch) as f64;
        series.push(Series {
            label: format!("first change (epoch {e})"),
            color: (150, 150, 150),
            x: vec![x, x],
            y: vec![lo, hi],
            band: None,
            dash: Dash::Dashed,
            width: 1,
            end_label: None,
        });
    }
    line_chart(
        &ChartSpec {
            title: format!("{} {} ({})", c.env, c.arch, c.short),
            x_label: "env steps".into(),
            y_label: "eval return".into(),
            size: (560, 320),
            legend: true,
            x_range: None,
        },
        &series,
    )
}

fn verdict_class(v: Verdict) -> &'static str {
    match v {
        Verdict::SameBits => "same",
        Verdict::WithinNoise => "noise",
        Verdict::SignificantlyBetter => "better",
        Verdict::SignificantlyWorse => "worse",
        Verdict::OnlyInA | Verdict::OnlyInB => "one",
    }
}

fn html_side(name: &str, s: &SideSummary, out: &mut String) {
    let _ = write!(
        out,
        "<tr><th>{name}</th><td><code>{}</code><br>{} cells, {} runs</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        esc(&s.path),
        s.cells,
        s.runs,
        esc(&s.code.join("<br>")).replace("&lt;br&gt;", "<br>"),
        esc(&s.mujoco.join(", ")),
        esc(&s.rustc.join(", ")),
        s.platforms
            .iter()
            .map(|p| esc(p))
            .collect::<Vec<_>>()
            .join("<br>")
    );
}

/// The HTML page.
pub fn html(d: &Diff, a: &Side, b: &Side) -> String {
    let mut o = String::new();
    o.push_str(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>wsrl diff</title><style>\
body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ddd;padding:3px 7px;font-size:13px;vertical-align:top}\
th{background:#f4f4f4;text-align:left}td.n{text-align:right;font-variant-numeric:tabular-nums}\
.same{color:#2a7a2a}.noise{color:#8a6d00}.better{color:#1f5fb4;font-weight:bold}.worse{color:#b42020;font-weight:bold}.one{color:#666}\
.headline{font-size:1.1em;padding:.6em 1em;background:#f7f7f2;border-left:4px solid #888}\
.cell{display:inline-block;margin:0 1em 1em 0;vertical-align:top}ul{margin:.2em 0 .8em 0}small{color:#555}\
</style></head><body><h1>wsrl diff</h1>",
    );
    let _ = write!(
        o,
        "<p class=\"headline\">{}: {}</p><table><tr><th></th><th>folder</th><th>code</th><th>MuJoCo</th><th>compiler</th><th>platform</th></tr>",
        if d.headline.bits_changed {
            "Bits changed"
        } else {
            "No bit changed"
        },
        esc(&d.headline.message)
    );
    html_side("A", &d.headline.a, &mut o);
    html_side("B", &d.headline.b, &mut o);
    o.push_str("</table>");
    for (n, s) in [("A", &d.headline.a), ("B", &d.headline.b)] {
        for w in &s.warnings {
            let _ = write!(o, "<p><small>warning ({n}): {}</small></p>", esc(w));
        }
    }
    o.push_str("<h2>Cells</h2><table><tr><th>cell</th><th>robot</th><th>arch</th><th>identical</th><th>changed</th><th>only A</th><th>only B</th><th>mean A</th><th>mean B</th><th>Δmean</th><th>IQM A</th><th>IQM B</th><th>ΔIQM</th><th>p Welch</th><th>p perm.</th><th>verdict</th><th>reproduction (vs original)</th></tr>");
    for c in &d.cells {
        let f = |s: &Option<super::compare::FinalStats>, iqm: bool| {
            s.as_ref()
                .map_or("-".into(), |s| num(if iqm { s.iqm } else { s.mean }, 2))
        };
        let _ = write!(
            o,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td class=n>{}</td><td class=n>{}</td><td class=n>{}</td><td class=n>{}</td>\
<td class=n>{}</td><td class=n>{}</td><td class=n>{}</td><td class=n>{}</td><td class=n>{}</td><td class=n>{}</td><td class=n>{}</td><td class=n>{}</td><td class=\"{}\">{}</td><td{}>{}</td></tr>",
            c.short,
            c.env,
            c.arch,
            c.identical,
            c.changed,
            c.only_in_a,
            c.only_in_b,
            f(&c.final_a, false),
            f(&c.final_b, false),
            signed(c.delta_mean, 2),
            f(&c.final_a, true),
            f(&c.final_b, true),
            signed(c.delta_iqm, 2),
            c.welch.map_or("-".into(), |t| num(t.p, 3)),
            c.permutation.map_or("-".into(), |t| num(t.p, 3)),
            verdict_class(c.verdict),
            c.verdict.label(),
            if c.reproduction.changed {
                " class=\"worse\""
            } else {
                ""
            },
            esc(&c.reproduction.label())
        );
    }
    o.push_str("</table>");
    let _ = write!(
        o,
        "<p><small>Final return of a seed: mean eval return of its last {} epochs (all, when fewer). Tests: B against A, two-sided. Verdict rule: {}</small></p>",
        super::compare::FINAL_WINDOW,
        esc(&d.verdict_rule)
    );
    let changed: Vec<&CellDiff> = d
        .cells
        .iter()
        .filter(|c| {
            matches!(
                c.verdict,
                Verdict::WithinNoise | Verdict::SignificantlyBetter | Verdict::SignificantlyWorse
            )
        })
        .collect();
    if !changed.is_empty() {
        o.push_str("<h2>Changed cells</h2><p><small>Every seed's eval return: A solid blue, B dashed orange.</small></p>");
        for c in changed {
            o.push_str("<div class=\"cell\">");
            match cell_chart(c, a, b) {
                Ok(svg) => o.push_str(&svg),
                Err(e) => {
                    let _ = write!(o, "<p>chart failed: {}</p>", esc(&e));
                }
            }
            o.push_str("<ul>");
            for s in c.seeds.iter().filter(|s| s.status.differs()) {
                let _ = write!(o, "<li>{}</li>", esc(&seed_line(s)));
            }
            o.push_str("</ul></div>");
        }
    }
    o.push_str("</body></html>\n");
    o
}
