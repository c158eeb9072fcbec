//! Where ours and the original part: per cell, each phase of the run on the three quantities
//! the original logged (eval return, rollout return, parameter-noise sigma), as an HTML section
//! after the verdict and as plain text for the terminal.

use std::fmt::Write;

use super::tables::{esc, interval, num};
use crate::analysis::trace::{CellTrace, QUANTITIES};
use crate::analysis::{Agreement, Analysis};

/// Decimal places per quantity: returns in whole units, sigma to three.
fn places(quantity: &str) -> usize {
    if quantity == "param_noise_sigma" {
        3
    } else {
        0
    }
}

fn table(t: &CellTrace) -> String {
    let mut h = String::from("<table class=\"trace\"><thead><tr><th class=\"l\">phase</th>");
    for (_, label) in QUANTITIES {
        let _ = write!(
            h,
            "<th>{0} ours</th><th>{0} original</th><th>difference [90%]</th>",
            esc(label)
        );
    }
    h.push_str("<th>seeds ours / original</th></tr></thead><tbody>");
    for p in &t.phases {
        let _ = write!(h, "<tr><td class=\"l\">{}</td>", esc(&p.label()));
        for s in &p.stats {
            let dp = places(s.quantity);
            let _ = write!(
                h,
                "<td>{}</td><td>{}</td><td>{}</td>",
                num(s.mean_ours, dp),
                num(s.mean_original, dp),
                interval(&s.difference, dp)
            );
        }
        let n = p.stats.first().map_or((0, 0), |s| (s.n_ours, s.n_original));
        let _ = write!(h, "<td>{} / {}</td></tr>", n.0, n.1);
    }
    h.push_str("</tbody></table>");
    h
}

/// The section (empty without traces). Cells whose verdict is "differs" are open.
pub fn section(a: &Analysis) -> String {
    if a.traces.is_empty() {
        return String::new();
    }
    let mut h = String::from(
        "<section id=\"trace\"><h2>Where ours and the original part</h2><p class=\"muted\">Per \
         phase of the run, the mean over seeds of each seed's mean over the phase, ours and the \
         original's, with the difference and its 90% bootstrap interval over seeds. A difference \
         in the first phase comes before learning matters (environment, initialisation, noise); \
         the rollout return is the training policy's, with parameter noise, as a running mean \
         over every training episode since the start (as the original logged it, so it lags and \
         damps each phase); sigma is the adaptive parameter noise's scale.</p>",
    );
    for t in &a.traces {
        let differs = a
            .verdicts
            .iter()
            .any(|v| v.cell == t.cell && v.agreement == Agreement::Differs);
        let _ = write!(
            h,
            "<details{}><summary>{} {} <span class=\"muted\">{}</span></summary><div class=\"scroll\">{}</div></details>",
            if differs { " open" } else { "" },
            esc(t.env.id()),
            super::tables::cell_name(a, &t.cell, t.arch),
            esc(&t.cell),
            table(t)
        );
    }
    h.push_str("</section>");
    h
}

/// The traces of the cells whose verdict is "differs", as text (empty if none).
pub fn text(a: &Analysis) -> String {
    let mut out = String::new();
    for t in &a.traces {
        let differs = a
            .verdicts
            .iter()
            .any(|v| v.cell == t.cell && v.agreement == Agreement::Differs);
        if !differs {
            continue;
        }
        let _ = writeln!(
            out,
            "where {} {} ({}) parts from the original (ours / original / difference):",
            t.env.id(),
            t.arch.id(),
            t.cell
        );
        for p in &t.phases {
            let _ = write!(out, "  {:<15}", p.label());
            for (s, (_, label)) in p.stats.iter().zip(QUANTITIES) {
                let dp = places(s.quantity);
                let _ = write!(
                    out,
                    "  {label} {:.dp$} / {:.dp$} / {:+.dp$}",
                    s.mean_ours, s.mean_original, s.difference.point
                );
            }
            out.push('\n');
        }
    }
    out
}
