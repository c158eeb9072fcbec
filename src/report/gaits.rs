//! The Gaits section: per robot, the median seed of each architecture side by side (clip,
//! filmstrip, return), the limb coordination plot under each (the first joint of every limb
//! over the same seconds of the same episode: in phase, alternating, or one limb idle), and
//! the audit's failing seeds with their clips.

use std::fmt::Write;

use plotters::prelude::*;

use super::tables::esc;
use crate::render::gallery::{COORDINATION_SECONDS, Gait, GaitRole, Gallery};

/// A colour per limb (up to eight; Ant has four, Humanoid's parts two each).
const LIMB_COLORS: [(u8, u8, u8); 8] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
];

/// The joint angles of `g`'s limbs as an SVG line chart.
pub fn coordination_svg(g: &Gait) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (360, 200)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for v in g
            .limbs
            .iter()
            .flat_map(|l| &l.angle)
            .filter(|v| v.is_finite())
        {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        if lo > hi {
            (lo, hi) = (-1.0, 1.0);
        }
        let pad = ((hi - lo) * 0.08).max(0.05);
        let mut chart = ChartBuilder::on(&root)
            .margin(6)
            .x_label_area_size(30)
            .y_label_area_size(44)
            .build_cartesian_2d(0.0..COORDINATION_SECONDS, (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("seconds")
            .y_desc("angle (rad)")
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(225, 225, 225))
            .label_style(("sans-serif", 11))
            .axis_desc_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, l) in g.limbs.iter().enumerate() {
            let (r, gr, b) = LIMB_COLORS[i % LIMB_COLORS.len()];
            let c = RGBColor(r, gr, b);
            chart
                .draw_series(LineSeries::new(
                    l.angle
                        .iter()
                        .enumerate()
                        .map(|(k, &v)| (k as f64 * g.dt, v)),
                    c.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label(l.joint.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font(("sans-serif", 11))
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(super::figure::inline_svg(&svg))
}

fn card(h: &mut String, g: &Gait) {
    let _ = write!(
        h,
        "<figure class=\"gait{}\" id=\"gait-{}\"><figcaption><b>{}</b> seed {}{} &middot; final \
         return {:.0}</figcaption>",
        if g.role == GaitRole::Failing {
            " failing"
        } else {
            ""
        },
        esc(&g.run.replace('/', "-")),
        esc(g.arch.paper_name()),
        g.seed,
        if g.role == GaitRole::Median {
            " (median)"
        } else {
            " (failing)"
        },
        g.final_return
    );
    match &g.clip {
        Some(c) => {
            let _ = write!(
                h,
                "<img class=\"clip\" src=\"{}\" loading=\"lazy\" width=\"240\" alt=\"{} seed {} \
                 walking\"><img class=\"strip\" src=\"{}\" loading=\"lazy\" alt=\"filmstrip, \
                 steps {:?}\">",
                esc(&c.clip.display().to_string()),
                esc(g.arch.paper_name()),
                g.seed,
                esc(&c.strip.display().to_string()),
                c.strip_steps
            );
        }
        None => h.push_str("<p class=\"muted\">no clip</p>"),
    }
    let _ = write!(
        h,
        "<p class=\"muted small\">epoch {} policy, first episode of its last evaluation: {} \
         steps, return {:.0}{}</p>",
        g.epoch,
        g.episode_steps,
        g.episode_return,
        if g.terminated {
            ", ended by the task's termination rule"
        } else {
            ""
        }
    );
    match coordination_svg(g) {
        Ok(svg) => h.push_str(&svg),
        Err(e) => {
            let _ = write!(
                h,
                "<p class=\"muted\">no coordination plot: {}</p>",
                esc(&e)
            );
        }
    }
    h.push_str("</figure>");
}

/// The section (empty when the gallery holds nothing and wanted nothing).
pub fn section(g: &Gallery) -> String {
    if g.gaits.is_empty() && g.without_policy.is_empty() {
        return String::new();
    }
    let mut h = String::new();
    let _ = write!(
        h,
        "<section id=\"gaits\"><h2>Gaits</h2><p>For each cell, the final policy of its median \
         seed by final return, filmed on the first episode of its last evaluation (so its \
         return is a recorded one), with MuJoCo's own renderer and a camera tracking the \
         torso; under each, the first joint of every limb over the first {COORDINATION_SECONDS} \
         s of the same episode: limbs that share a controller's weights can still move out of \
         phase, and this is where it shows. Seeds the audit calls collapsed or diverged follow \
         their cell's median.</p>"
    );
    if let Some(e) = &g.render_error {
        let _ = write!(
            h,
            "<div class=\"note\">No clips in this report: {}. The coordination plots need no \
             renderer and are drawn.</div>",
            esc(e)
        );
    }
    if !g.without_policy.is_empty() {
        let _ = write!(
            h,
            "<div class=\"note\">{} runs the section would show have no policy file (packed \
             before runs kept one and without a final checkpoint to take it from, or of an \
             algorithm that exports none): \
             {}.</div>",
            g.without_policy.len(),
            esc(&g.without_policy.join(", "))
        );
    }
    let mut robots: Vec<_> = g.gaits.iter().map(|x| x.env).collect();
    robots.dedup();
    for r in robots {
        let _ = write!(h, "<h3>{}</h3><div class=\"gaits\">", esc(r.id()));
        for x in g.gaits.iter().filter(|x| x.env == r) {
            card(&mut h, x);
        }
        h.push_str("</div>");
    }
    let clips = g.gaits.iter().filter(|x| x.clip.is_some()).count();
    let _ = write!(
        h,
        "<p class=\"muted small\">{} gaits, {clips} filmed ({:.1} MB of clips and filmstrips \
         beside this page), in {:.0} s.</p></section>",
        g.gaits.len(),
        g.bytes as f64 / 1e6,
        g.seconds
    );
    h
}
