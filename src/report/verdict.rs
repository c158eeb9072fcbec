//! The answer at the top of the page: the reproduction verdict per cell and the paper's
//! claims on both data sets, as HTML tables and as plain text for the terminal.

use std::fmt::Write;

use super::tables::{arch_cell, esc, interval, num, pval, signed};
use crate::analysis::claims::{ClaimResult, ClaimSide, ClaimStatus};
use crate::analysis::verdict::VERDICT_RULE;
use crate::analysis::{Agreement, Analysis, CellVerdict};

fn agreement_class(a: Agreement) -> &'static str {
    match a {
        Agreement::Consistent => "r-consistent",
        Agreement::Differs => "r-differs",
        Agreement::Inconclusive => "r-inconclusive",
        Agreement::NotTestable => "r-untestable",
    }
}

fn status_class(s: ClaimStatus) -> &'static str {
    match s {
        ClaimStatus::Holds => "r-consistent",
        ClaimStatus::DoesNotHold => "r-differs",
        ClaimStatus::NotTestable | ClaimStatus::TooFewSeeds => "r-untestable",
    }
}

/// How many cells have each verdict: "3 consistent, 1 differs, 12 inconclusive".
pub fn headline(verdicts: &[CellVerdict]) -> String {
    let order = [
        Agreement::Consistent,
        Agreement::Differs,
        Agreement::Inconclusive,
        Agreement::NotTestable,
    ];
    order
        .iter()
        .filter_map(|&g| {
            let n = verdicts.iter().filter(|v| v.agreement == g).count();
            (n > 0).then(|| format!("{n} {}", g.label()))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The verdict table: one coloured line per cell.
pub fn verdict_table(a: &Analysis) -> String {
    let mut h = String::from(
        "<table class=\"verdict\"><thead><tr><th class=\"l\">robot</th><th class=\"l\">architecture</th>\
         <th>window</th><th>seeds ours / original</th><th>mean ours</th><th>mean original</th>\
         <th>difference [90% interval]</th><th>margin (1 SD)</th><th>p (Holm)</th>\
         <th class=\"l\">verdict</th><th class=\"l\">why</th></tr></thead><tbody>",
    );
    for v in &a.verdicts {
        let _ = write!(
            h,
            "<tr class=\"{}\"><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{} / {}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>&plusmn;{}</td><td>{} <span class=\"muted\">({})</span></td>\
             <td class=\"l verdict-label\">{}</td><td class=\"reason\">{}</td></tr>",
            agreement_class(v.agreement),
            esc(v.env.id()),
            with_physics(arch_cell(v.arch), &v.physics),
            esc(&v.window.label()),
            v.n_ours,
            v.n_original,
            num(v.mean_ours, 0),
            num(v.mean_original, 0),
            interval(&v.difference, 0),
            num(v.margin, 0),
            pval(v.p),
            pval(v.p_holm),
            esc(&v.label),
            esc(&v.reason),
        );
    }
    h.push_str("</tbody></table>");
    h
}

/// An architecture cell with the robot's non-default physics options under it.
fn with_physics(arch: String, physics: &str) -> String {
    if physics.is_empty() {
        arch
    } else {
        format!(
            "{arch}<br><span class=\"muted\">physics: {}</span>",
            esc(physics)
        )
    }
}

fn side_cells(s: Option<&ClaimSide>) -> String {
    let Some(s) = s else {
        return "<td class=\"l\" colspan=\"3\">not loaded</td>".into();
    };
    // Every comparison of the claim, the one its status turns on first.
    let (effect, p) = if s.parts.is_empty() {
        ("\u{2013}".to_string(), "\u{2013}".to_string())
    } else {
        let effects: Vec<String> = s
            .parts
            .iter()
            .map(|part| {
                format!(
                    "{}<br><span class=\"muted\">{}</span>",
                    interval(&part.effect, 0),
                    esc(&part.label)
                )
            })
            .collect();
        let ps: Vec<String> = s
            .parts
            .iter()
            .map(|part| {
                if part.p.is_finite() {
                    format!(
                        "{} <span class=\"muted\">({})</span><br>&nbsp;",
                        pval(part.p),
                        pval(part.p_holm)
                    )
                } else {
                    "\u{2013}<br>&nbsp;".into()
                }
            })
            .collect();
        (effects.join("<br>"), ps.join("<br>"))
    };
    format!(
        "<td>{effect}</td><td>{p}</td><td class=\"l {}\" title=\"{}\"><b>{}</b><br><span class=\"claim-detail\">{}</span></td>",
        status_class(s.status),
        esc(&s.detail),
        esc(s.status.label()),
        esc(&s.detail)
    )
}

/// The claims table: each claim on the original runs and on ours.
pub fn claims_table(claims: &[ClaimResult]) -> String {
    let mut h = String::from(
        "<table class=\"claims\"><thead><tr><th class=\"l\" rowspan=\"2\">claim</th><th rowspan=\"2\">window</th>\
         <th colspan=\"3\">original runs</th><th colspan=\"3\">ours</th><th rowspan=\"2\">agree</th></tr>\
         <tr><th>effect [95% interval]</th><th>p (Holm)</th><th class=\"l\">status</th>\
         <th>effect [95% interval]</th><th>p (Holm)</th><th class=\"l\">status</th></tr></thead><tbody>",
    );
    for c in claims {
        let _ = write!(
            h,
            "<tr><td class=\"l claim\">{}</td><td>{}</td>{}{}<td>{}</td></tr>",
            esc(c.claim.statement),
            esc(&c.window.label()),
            side_cells(c.original.as_ref()),
            side_cells(Some(&c.ours)),
            match c.agree {
                Some(true) => "yes",
                Some(false) => "<b>no</b>",
                None => "\u{2013}",
            }
        );
    }
    h.push_str("</tbody></table>");
    h
}

/// The algorithms the questions were asked under, upper-case (`PPO`, `PPO and SAC`).
fn question_algorithms(a: &Analysis) -> String {
    let mut names: Vec<String> = a
        .questions
        .iter()
        .map(|q| q.algorithm.to_uppercase())
        .collect();
    names.dedup();
    names.join(" and ")
}

/// The paper's open question at the top of the page of a PPO or SAC report (empty for DDPG):
/// per robot, each shared architecture against the baseline, our runs only (the original
/// runs are DDPG's).
pub fn questions_section(a: &Analysis) -> String {
    if a.questions.is_empty() {
        return String::new();
    }
    let mut h = format!(
        "<section id=\"sharing\"><h2>Does weight sharing help under {}?</h2><p class=\"muted\">\
         The paper's open question (its section 7), per robot: each shared architecture of \
         figure 3 against the baseline over the verdict window, the difference of means with its \
         95% bootstrap interval (the comparison the answer turns on first), the permutation p \
         (Holm-adjusted over the three in brackets). \"Holds\" means some shared architecture \
         beats the baseline at Holm p &lt; 0.05; with too few seeds for any p to get there the \
         question is not testable.</p><div class=\"scroll\">\
         <table class=\"claims\"><thead><tr><th class=\"l\">question</th><th>algorithm</th>\
         <th>window</th><th>effect [95% interval]</th><th>p (Holm)</th><th class=\"l\">answer</th>\
         </tr></thead><tbody>",
        question_algorithms(a)
    );
    for q in &a.questions {
        let _ = write!(
            h,
            "<tr><td class=\"l claim\">{}</td><td>{}</td><td>{}</td>{}</tr>",
            esc(q.claim.statement),
            esc(&q.algorithm.to_uppercase()),
            esc(&q.window.label()),
            side_cells(Some(&q.ours))
        );
    }
    h.push_str("</tbody></table></div></section>");
    h
}

/// The section at the top of the page (empty without the original runs).
pub fn section(a: &Analysis) -> String {
    if !a.data.compare_original {
        return String::new();
    }
    let mut h = String::from("<section id=\"verdict\"><h2>Does the study reproduce?</h2>");
    if a.verdicts.is_empty() {
        h.push_str("<p>No cell of these experiments has original runs to compare with.</p>");
    } else {
        let _ = write!(
            h,
            "<p class=\"headline\"><b>{} cells:</b> {}.</p><p class=\"muted\">{}</p><div class=\"scroll\">{}</div>",
            a.verdicts.len(),
            esc(&headline(&a.verdicts)),
            esc(VERDICT_RULE),
            verdict_table(a)
        );
    }
    if !a.claims.is_empty() {
        let _ = write!(
            h,
            "<h3 id=\"claims\">The paper's claims</h3><p class=\"muted\">Each claim tested the same way \
             on the original authors' runs and on ours, over the same window: the effect with its 95% \
             bootstrap interval (the comparison the status turns on first), the permutation p \
             (Holm-adjusted over the claim's comparisons in brackets). A claim about the paper's \
             budget is not testable at a shorter one when the original runs do not show it there \
             either.</p><div class=\"scroll\">{}</div>",
            claims_table(&a.claims)
        );
    }
    h.push_str("</section>");
    h
}

/// The verdict and claims as plain text, for `wsrl report` on the terminal.
pub fn text(a: &Analysis) -> String {
    let mut t = String::new();
    if a.verdicts.is_empty() && a.claims.is_empty() && a.questions.is_empty() {
        return t;
    }
    if !a.verdicts.is_empty() {
        let _ = writeln!(t, "verdict per cell: {}", headline(&a.verdicts));
        let _ = writeln!(
            t,
            "{:<15} {:<36} {:>14} {:>7} {:>8} {:>8} {:>22} {:>7} {:>9}  verdict",
            "robot",
            "architecture",
            "window",
            "n",
            "ours",
            "original",
            "diff [90%]",
            "margin",
            "p (Holm)"
        );
        let n0 = |v: f64| {
            if v.is_finite() {
                format!("{v:.0}")
            } else {
                "-".into()
            }
        };
        for v in &a.verdicts {
            let _ = writeln!(
                t,
                "{:<15} {:<36} {:>14} {:>7} {:>8} {:>8} {:>22} {:>7} {:>9}  {}",
                v.env.id(),
                if v.physics.is_empty() {
                    v.arch.id().to_string()
                } else {
                    format!("{} [{}]", v.arch.id(), v.physics)
                },
                v.window.label().trim_start_matches("epochs "),
                format!("{}/{}", v.n_ours, v.n_original),
                n0(v.mean_ours),
                n0(v.mean_original),
                if v.difference.lo.is_finite() {
                    format!(
                        "{} [{:.0}, {:.0}]",
                        signed(v.difference.point).replace('\u{2212}', "-"),
                        v.difference.lo,
                        v.difference.hi
                    )
                } else {
                    "-".into()
                },
                n0(v.margin),
                if v.p_holm.is_finite() {
                    format!("{:.3}", v.p_holm)
                } else {
                    "-".into()
                },
                v.label
            );
        }
    }
    if !a.claims.is_empty() {
        let _ = writeln!(t, "\nclaims:");
        for c in &a.claims {
            let side = |s: Option<&ClaimSide>| match s {
                None => "not loaded".to_string(),
                Some(s) => claim_line(s, false),
            };
            let _ = writeln!(
                t,
                "  {} ({})\n    original: {}\n    ours:     {}",
                c.claim.statement,
                c.window.label(),
                side(c.original.as_ref()),
                side(Some(&c.ours))
            );
        }
    }
    if !a.questions.is_empty() {
        let _ = writeln!(
            t,
            "\ndoes weight sharing help under {}?",
            question_algorithms(a)
        );
        for q in &a.questions {
            let _ = writeln!(
                t,
                "  {} [{}] ({}): {}\n    {}",
                q.claim.statement,
                q.algorithm.to_uppercase(),
                q.window.label(),
                claim_line(&q.ours, true),
                q.ours.detail
            );
        }
    }
    t
}

/// A side's status with the comparison it turns on, on one line: its effect, interval and
/// Holm-adjusted p; `named` adds which comparison it is and its raw p (the open question's
/// line, where the headline comparison is one of three).
fn claim_line(s: &ClaimSide, named: bool) -> String {
    let line = claim_effect(s, named);
    let power = 100.0 * crate::analysis::stats::DETECTION_POWER;
    match (s.detectable, s.detectable_failing_share) {
        (Some(d), _) => format!("{line}; finds {d:.0} or more at {power:.0}% power"),
        (None, Some(q)) => format!(
            "{line}; no failing seed: sees a failure at {power:.0}% power only if {:.0}% or \
             more fail",
            100.0 * q
        ),
        (None, None) => line,
    }
}

fn claim_effect(s: &ClaimSide, named: bool) -> String {
    match s.headline() {
        Some(p) if p.p.is_finite() => {
            let effect = format!(
                "{:+.0} [{:.0}, {:.0}]",
                p.effect.point, p.effect.lo, p.effect.hi
            );
            if named {
                format!(
                    "{} ({}: {effect}, p {:.3}, Holm {:.3})",
                    s.status.label(),
                    p.label,
                    p.p,
                    p.p_holm
                )
            } else {
                format!("{} ({effect}, p {:.3})", s.status.label(), p.p_holm)
            }
        }
        Some(p) => format!("{} ({:.0})", s.status.label(), p.effect.point),
        None => s.status.label().to_string(),
    }
}
