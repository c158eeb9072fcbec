//! The report's tables as HTML: final performance per cell (with the original's numbers and
//! a two-sample test beside ours), each architecture against the baseline, the per-seed audit
//! with sparklines, and the cells of the provenance block.

use std::fmt::Write;

use super::figures::EvalSeries;
use super::style::{arch_color, hex};
use crate::analysis::audit::Verdict;
use crate::analysis::final_perf::Comparison;
use crate::analysis::stats::Interval;
use crate::analysis::{Analysis, CellSummary, Source};
use crate::arch::Arch;
use crate::env::Robot;

/// Escapes text for HTML.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A number with `dp` decimals; a dash when not finite.
pub fn num(v: f64, dp: usize) -> String {
    if v.is_finite() {
        let s = format!("{v:.dp$}");
        // "-0" reads as a sign error.
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            s.trim_start_matches('-').to_string()
        } else {
            s.replace('-', "\u{2212}")
        }
    } else {
        "\u{2013}".into()
    }
}

/// A signed difference: "+72", "−346".
pub fn signed(v: f64) -> String {
    if v.is_finite() && v > 0.0 {
        format!("+{}", num(v, 0))
    } else {
        num(v, 0)
    }
}

/// A p-value: three decimals, "<0.001", a dash when undefined.
pub fn pval(p: f64) -> String {
    if !p.is_finite() {
        "\u{2013}".into()
    } else if p < 0.001 {
        "&lt;0.001".into()
    } else {
        format!("{p:.3}")
    }
}

/// An estimate with its interval: "72 [-10, 150]".
pub fn interval(iv: &Interval, dp: usize) -> String {
    if !iv.point.is_finite() {
        return "\u{2013}".into();
    }
    format!(
        "{} <span class=\"muted\">[{}, {}]</span>",
        num(iv.point, dp),
        num(iv.lo, dp),
        num(iv.hi, dp)
    )
}

/// The colour swatch and paper name of an architecture.
pub fn arch_cell(a: Arch) -> String {
    format!(
        "<span class=\"sw\" style=\"background:{}\"></span>{}",
        hex(arch_color(a)),
        esc(a.paper_name())
    )
}

/// A cell's swatch and name, with its variant under it when the report has several cells of
/// its robot and architecture (`SAC`, `physics mujoco150`).
pub fn cell_name(a: &Analysis, cell: &str, arch: Arch) -> String {
    match a.data.cell(cell) {
        Some(c) if !c.variant.is_empty() => format!(
            "{}<br><span class=\"muted\">{}</span>",
            arch_cell(arch),
            esc(&c.variant)
        ),
        _ => arch_cell(arch),
    }
}

fn envs_of(a: &Analysis) -> Vec<Robot> {
    let mut v: Vec<Robot> = a.data.cells.iter().map(|c| c.env).collect();
    v.dedup();
    v
}

fn summary_cells(s: Option<&CellSummary>, cols: usize) -> String {
    let Some(s) = s else {
        return "<td>0</td>".to_string() + &"<td>\u{2013}</td>".repeat(cols - 1);
    };
    format!(
        "<td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
        if s.n_left_out > 0 {
            format!(
                "{} <span class=\"muted\" title=\"complete seeds of all seeds; the others are left out as incomplete\">of {}</span>",
                s.n,
                s.n + s.n_left_out
            )
        } else {
            s.n.to_string()
        },
        if s.n == 0 {
            "\u{2013}".into()
        } else {
            s.final_window.to_string()
        },
        num(s.mean, 0),
        num(s.median, 0),
        num(s.p25, 0),
        num(s.p75, 0),
        num(s.iqr, 0),
        interval(&s.iqm, 0),
        num(s.best_roll_mean, 0),
        num(s.best_roll_median, 0),
        num(s.best_roll_max, 0),
    )
}

const SUMMARY_COLS: usize = 11;

fn comparison_cells(c: Option<&Comparison>) -> String {
    match c {
        None => "<td>\u{2013}</td>".repeat(4),
        Some(c) => format!(
            "<td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
            signed(c.welch.diff),
            pval(c.welch.p),
            pval(c.permutation.p),
            interval(&c.probability_of_improvement, 2)
        ),
    }
}

/// Final performance per cell: one row per source and cell, grouped by robot.
pub fn final_table(a: &Analysis) -> String {
    let compare = a.data.compare_original;
    let mut h = String::from("<table class=\"final\"><thead><tr>");
    h.push_str("<th class=\"l\" rowspan=\"2\">architecture</th>");
    if compare {
        h.push_str("<th class=\"l\" rowspan=\"2\">runs</th>");
    }
    h.push_str(
        "<th rowspan=\"2\">n</th><th rowspan=\"2\" title=\"epochs averaged per seed\">last</th>\
         <th colspan=\"6\">final return (mean of the last 100 epochs), across seeds</th>\
         <th colspan=\"3\">max 50-epoch rolling mean</th>",
    );
    if compare {
        h.push_str("<th colspan=\"4\">ours vs original</th>");
    }
    h.push_str(
        "</tr><tr><th>mean</th><th>median</th><th>p25</th><th>p75</th><th>IQR</th>\
         <th>IQM [95% CI]</th><th>mean</th><th>median</th><th>best</th>",
    );
    if compare {
        h.push_str("<th>diff</th><th>Welch p</th><th>perm. p</th><th>P(ours&gt;orig) [CI]</th>");
    }
    h.push_str("</tr></thead><tbody>");
    let width = if compare { 17 } else { 12 };
    for env in envs_of(a) {
        let _ = write!(
            h,
            "<tr class=\"env\"><td colspan=\"{width}\">{}</td></tr>",
            env.id()
        );
        for c in a.data.cells.iter().filter(|c| c.env == env) {
            let srcs: &[Source] = if compare {
                &[Source::Ours, Source::Original]
            } else {
                &[Source::Ours]
            };
            for &s in srcs {
                let sum = a.summary(s, &c.cell);
                let cls = if s == Source::Original {
                    " class=\"original\""
                } else {
                    ""
                };
                let _ = write!(
                    h,
                    "<tr{cls}><td class=\"l\">{}</td>",
                    cell_name(a, &c.cell, c.arch)
                );
                if compare {
                    let _ = write!(h, "<td class=\"l\">{}</td>", s.label());
                }
                h.push_str(&summary_cells(sum, SUMMARY_COLS));
                if compare {
                    if s == Source::Ours {
                        let cmp = a.vs_original.iter().find(|x| x.x_cell == c.cell);
                        h.push_str(&comparison_cells(cmp));
                    } else {
                        h.push_str(&"<td></td>".repeat(4));
                    }
                }
                h.push_str("</tr>");
            }
        }
    }
    h.push_str("</tbody></table>");
    h
}

/// Each architecture against the baseline of the same robot and source.
pub fn baseline_table(a: &Analysis) -> String {
    if a.vs_baseline.is_empty() {
        return "<p class=\"absent\">No architecture has complete seeds beside a complete baseline \
                of the same robot and settings, so there is nothing to compare yet.</p>"
            .into();
    }
    let compare = a.data.compare_original;
    let mut h =
        String::from("<table class=\"vs-baseline\"><thead><tr><th class=\"l\">architecture</th>");
    if compare {
        h.push_str("<th class=\"l\">runs</th>");
    }
    h.push_str(
        "<th>n vs n<sub>baseline</sub></th><th>mean</th><th>baseline mean</th>\
         <th>difference</th><th>Welch t</th><th>Welch p</th><th>permutation p</th>\
         <th>P(arch &gt; baseline) [95% CI]</th></tr></thead><tbody>",
    );
    let width = if compare { 10 } else { 9 };
    for env in envs_of(a) {
        let rows: Vec<&Comparison> = a.vs_baseline.iter().filter(|c| c.env == env).collect();
        if rows.is_empty() {
            continue;
        }
        let _ = write!(
            h,
            "<tr class=\"env\"><td colspan=\"{width}\">{}</td></tr>",
            env.id()
        );
        for c in rows {
            let mx = a
                .summary(c.x_source, &c.x_cell)
                .map_or(f64::NAN, |s| s.mean);
            let my = a
                .summary(c.y_source, &c.y_cell)
                .map_or(f64::NAN, |s| s.mean);
            let cls = if c.x_source == Source::Original {
                " class=\"original\""
            } else {
                ""
            };
            let _ = write!(
                h,
                "<tr{cls}><td class=\"l\">{}</td>",
                cell_name(a, &c.x_cell, c.x_arch)
            );
            if compare {
                let _ = write!(h, "<td class=\"l\">{}</td>", c.x_source.label());
            }
            let _ = write!(
                h,
                "<td>{} vs {}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                c.n_x,
                c.n_y,
                num(mx, 0),
                num(my, 0),
                signed(c.welch.diff),
                num(c.welch.statistic, 2),
                pval(c.welch.p),
                pval(c.permutation.p),
                interval(&c.probability_of_improvement, 2)
            );
        }
    }
    h.push_str("</tbody></table>");
    h
}

/// A small inline SVG of one run's eval return (binned means, scaled to its own range).
pub fn sparkline(values: &[f64], color: (u8, u8, u8), mark_end: bool) -> String {
    const W: f64 = 120.0;
    const H: f64 = 24.0;
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return String::new();
    }
    let bins = finite.len().min(60);
    let pts: Vec<f64> = (0..bins)
        .map(|b| {
            let (lo, hi) = (
                b * finite.len() / bins,
                ((b + 1) * finite.len() / bins).max(b * finite.len() / bins + 1),
            );
            finite[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
        })
        .collect();
    let (mn, mx) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let span = if mx > mn { mx - mn } else { 1.0 };
    let xy = |i: usize, v: f64| {
        let x = if pts.len() > 1 {
            2.0 + (W - 4.0) * i as f64 / (pts.len() - 1) as f64
        } else {
            W / 2.0
        };
        (x, H - 2.0 - (H - 4.0) * (v - mn) / span)
    };
    let path: Vec<String> = pts
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let (x, y) = xy(i, v);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    let c = hex(color);
    let (ex, ey) = xy(pts.len() - 1, pts[pts.len() - 1]);
    format!(
        "<svg class=\"spark\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" role=\"img\"><title>eval return from {} to {} (min {}, max {})</title>\
         <polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"1.3\" points=\"{}\"/>\
         <circle cx=\"{ex:.1}\" cy=\"{ey:.1}\" r=\"2.2\" fill=\"{}\"/></svg>",
        num(finite[0], 0),
        num(finite[finite.len() - 1], 0),
        num(mn, 0),
        num(mx, 0),
        path.join(" "),
        if mark_end { "#c62828" } else { c.as_str() }
    )
}

/// The per-seed audit: counts, then one row per seed.
/// `filmed`: the runs (`<cell>/seed-<i>`) the Gaits section shows, whose verdict links
/// to their clip.
pub fn audit_table(a: &Analysis, evals: &EvalSeries, filmed: &[String]) -> String {
    let mut h = String::new();
    let srcs: Vec<Source> = {
        let mut v: Vec<Source> = a.audit.iter().map(|s| s.key.source).collect();
        v.dedup();
        v
    };
    h.push_str("<ul class=\"counts\">");
    for s in &srcs {
        let count = |v: Verdict| {
            a.audit
                .iter()
                .filter(|x| x.key.source == *s && x.verdict == v)
                .count()
        };
        let _ = write!(
            h,
            "<li><b>{}</b>: {} seeds: <span class=\"v-ok\">{} ok</span>, \
             <span class=\"v-collapsed\">{} collapsed</span>, <span class=\"v-diverged\">{} diverged</span>, \
             <span class=\"v-incomplete\">{} incomplete</span></li>",
            s.label(),
            a.audit.iter().filter(|x| x.key.source == *s).count(),
            count(Verdict::Ok),
            count(Verdict::Collapsed),
            count(Verdict::Diverged),
            count(Verdict::Incomplete)
        );
    }
    h.push_str("</ul>");
    h.push_str(
        "<table class=\"audit\"><thead><tr><th class=\"l\">runs</th><th class=\"l\">robot</th>\
         <th class=\"l\">architecture</th><th>seed</th><th>epochs</th><th class=\"l\">verdict</th>\
         <th>final</th><th>best 50</th><th>first 50</th><th>eval return</th><th class=\"l\">reason</th></tr></thead><tbody>",
    );
    for s in &a.audit {
        let values: Vec<f64> = evals
            .get(&(s.key.source, s.key.run.clone()))
            .map(|v| v.iter().map(|e| e.2).collect())
            .unwrap_or_default();
        let bad = matches!(s.verdict, Verdict::Collapsed | Verdict::Diverged);
        let cls = if s.key.source == Source::Original {
            " class=\"original\""
        } else {
            ""
        };
        let _ = write!(
            h,
            "<tr{cls}><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}/{}</td>\
             <td class=\"l v-{v}\">{v}{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"reason\" title=\"{}\">{}</td></tr>",
            s.key.source.label(),
            s.key.env.short_name(),
            cell_name(a, &s.key.cell, s.key.arch),
            s.key.seed,
            s.epochs,
            s.epochs_planned,
            if s.key.source == Source::Ours && filmed.contains(&s.key.run) {
                format!(
                    " <a href=\"#gait-{}\" title=\"its gait in the Gaits section\">gait</a>",
                    esc(&s.key.run.replace('/', "-"))
                )
            } else {
                String::new()
            },
            num(s.final_return.unwrap_or(f64::NAN), 0),
            num(s.best_roll.unwrap_or(f64::NAN), 0),
            num(s.first_roll.unwrap_or(f64::NAN), 0),
            sparkline(&values, arch_color(s.key.arch), bad),
            esc(&s.key.run),
            esc(&s.reason),
            v = s.verdict.as_str(),
        );
    }
    h.push_str("</tbody></table>");
    h
}

/// The cells: hashes, settings, seeds asked for and found.
pub fn cells_table(a: &Analysis) -> String {
    let compare = a.data.compare_original;
    let mut h = String::from(
        "<table class=\"cells\"><thead><tr><th class=\"l\">cell</th><th class=\"l\">robot</th>\
         <th class=\"l\">architecture</th><th>epochs</th><th>train steps</th>\
         <th class=\"l\">seeds asked</th><th>ours complete</th>",
    );
    if compare {
        h.push_str("<th>original complete</th><th class=\"l\">original pool</th>");
    }
    h.push_str("<th class=\"l\">experiments</th></tr></thead><tbody>");
    for c in &a.data.cells {
        let complete = |s: Source| {
            a.data
                .runs_of(s, &c.cell)
                .filter(|r| {
                    a.verdict(s, &r.key.run)
                        .is_some_and(|v| matches!(v.verdict, Verdict::Ok | Verdict::Collapsed))
                })
                .count()
        };
        let total = |s: Source| a.data.runs_of(s, &c.cell).count();
        let _ = write!(
            h,
            "<tr><td class=\"l\"><code title=\"{}\">{}</code></td><td class=\"l\">{}</td><td class=\"l\">{}</td>\
             <td>{}</td><td>{}</td><td class=\"l\">{}</td><td>{} of {}</td>",
            c.hash.to_hex(),
            c.cell,
            c.env.id(),
            cell_name(a, &c.cell, c.arch),
            c.epochs,
            c.train_steps,
            seed_list(&c.seeds),
            complete(Source::Ours),
            total(Source::Ours)
        );
        if compare {
            let _ = write!(
                h,
                "<td>{} of {}</td><td class=\"reason\">{}</td>",
                complete(Source::Original),
                total(Source::Original),
                esc(&c.original_pool)
            );
        }
        let _ = write!(
            h,
            "<td class=\"l\">{}</td></tr>",
            esc(&c.experiments.join(", "))
        );
    }
    h.push_str("</tbody></table>");
    h
}

/// `0-9`, `0-4, 6`.
pub fn seed_list(seeds: &[u32]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < seeds.len() {
        let mut j = i;
        while j + 1 < seeds.len() && seeds[j + 1] == seeds[j] + 1 {
            j += 1;
        }
        parts.push(if j > i {
            format!("{}\u{2013}{}", seeds[i], seeds[j])
        } else {
            seeds[i].to_string()
        });
        i = j + 1;
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_well() {
        assert_eq!(num(-495.18, 0), "\u{2212}495");
        assert_eq!(num(-0.2, 0), "0");
        assert_eq!(num(f64::NAN, 0), "\u{2013}");
        assert_eq!(signed(72.4), "+72");
        assert_eq!(pval(0.0004), "&lt;0.001");
        assert_eq!(
            seed_list(&[0, 1, 2, 3, 5, 7, 8]),
            "0\u{2013}3, 5, 7\u{2013}8"
        );
        assert_eq!(esc("<a&\">"), "&lt;a&amp;&quot;&gt;");
    }

    #[test]
    fn sparkline_is_inline_svg() {
        let s = sparkline(&[1.0, 2.0, f64::NAN, 3.0], (1, 2, 3), true);
        assert!(s.starts_with("<svg") && s.contains("polyline") && s.contains("#c62828"));
        assert!(sparkline(&[], (1, 2, 3), false).is_empty());
    }
}
