//! Line-and-band charts as inline SVG (plotters' SVG backend): the building block of every
//! figure in the report.

use plotters::prelude::*;

/// Removes what a standalone SVG document needs and an inline one does not (the namespace
/// URL, which is not a request but would still be an external URL in the page).
pub fn inline_svg(svg: &str) -> String {
    svg.replace(" xmlns=\"http://www.w3.org/2000/svg\"", "")
        .replace("xmlns=\"http://www.w3.org/2000/svg\"", "")
}

/// One line on a chart, optionally with a shaded band (25th-75th percentile).
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// RGB colour.
    pub color: (u8, u8, u8),
    /// x values (simulation steps).
    pub x: Vec<f64>,
    /// The line.
    pub y: Vec<f64>,
    /// Optional band: (lower, upper), same length as `x`.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    /// The line's pattern (dashed: the original runs alongside ours).
    pub dash: Dash,
    /// Line width in pixels.
    pub width: u32,
    /// A label drawn with a cross at the line's last point (Figure 5 marks failing seeds).
    pub end_label: Option<String>,
}

/// A line's pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    /// Our runs.
    Solid,
    /// The original runs.
    Dashed,
    /// Our second cell of one robot and architecture (another algorithm, physics, budget).
    Dotted,
    /// Our third and later.
    Long,
}

impl Dash {
    /// Dash and gap in pixels, or None for a solid line.
    pub fn pattern(self) -> Option<(u32, u32)> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some((6, 4)),
            Dash::Dotted => Some((2, 3)),
            Dash::Long => Some((14, 4)),
        }
    }

    /// The SVG `stroke-dasharray` of the legend's sample ("" for solid).
    pub fn svg_dasharray(self) -> String {
        self.pattern()
            .map_or(String::new(), |(d, g)| format!("{d} {g}"))
    }
}

/// A chart's frame.
#[derive(Clone, Debug)]
pub struct ChartSpec {
    /// Title above the plot.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Pixel size.
    pub size: (u32, u32),
    /// Draw the legend.
    pub legend: bool,
    /// Fixed x range (else the data's).
    pub x_range: Option<(f64, f64)>,
}

/// Draws `series` into an SVG document string. Non-finite values are skipped.
pub fn line_chart(spec: &ChartSpec, series: &[Series]) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, spec.size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for s in series {
            let bands = s.band.iter().flat_map(|(lo, hi)| lo.iter().chain(hi));
            for &v in s.y.iter().chain(bands).filter(|v| v.is_finite()) {
                y0 = y0.min(v);
                y1 = y1.max(v);
            }
            for &v in s.x.iter().filter(|v| v.is_finite()) {
                x0 = x0.min(v);
                x1 = x1.max(v);
            }
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if let Some((a, b)) = spec.x_range {
            (x0, x1) = (a, b);
        }
        if x0 == x1 {
            x1 = x0 + 1.0;
        }
        let pad = ((y1 - y0) * 0.05).max(1e-9);
        let (y0, y1) = (y0 - pad, y1 + pad);
        let mut chart = ChartBuilder::on(&root)
            .caption(&spec.title, ("sans-serif", 20))
            .margin(8)
            // room for the last x tick label ("100k", "3M"), which is centred on the edge
            .margin_right(24)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(spec.x_label.as_str())
            .y_desc(spec.y_label.as_str())
            .x_label_formatter(&|v| format_steps(*v))
            .y_label_formatter(&|v| format_value(*v))
            .light_line_style(RGBColor(246, 246, 246))
            .bold_line_style(RGBColor(220, 220, 220))
            .axis_desc_style(("sans-serif", 15))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        for s in series {
            let c = RGBColor(s.color.0, s.color.1, s.color.2);
            if let Some((lo, hi)) = &s.band {
                let mut poly: Vec<(f64, f64)> =
                    s.x.iter()
                        .zip(hi)
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(&x, &y)| (x, y))
                        .collect();
                poly.extend(
                    s.x.iter()
                        .zip(lo)
                        .rev()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(&x, &y)| (x, y)),
                );
                let alpha = if s.dash == Dash::Dashed { 0.10 } else { 0.18 };
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(alpha).filled())))
                    .map_err(|e| e.to_string())?;
            }
            let pts: Vec<(f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .map(|(&x, &y)| (x, y))
                    .collect();
            let style = c.stroke_width(s.width);
            let drawn = if let Some((dash, gap)) = s.dash.pattern() {
                chart.draw_series(DashedLineSeries::new(pts.clone(), dash, gap, style))
            } else {
                chart.draw_series(LineSeries::new(pts.clone(), style))
            }
            .map_err(|e| e.to_string())?;
            if spec.legend && !s.label.is_empty() {
                drawn.label(s.label.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2))
                });
            }
            if let (Some(text), Some(&last)) = (&s.end_label, pts.last()) {
                chart
                    .draw_series(std::iter::once(Cross::new(last, 4, c.stroke_width(2))))
                    .map_err(|e| e.to_string())?;
                if !text.is_empty() {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            text.clone(),
                            last,
                            ("sans-serif", 13).into_font().color(&c),
                        )))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        if spec.legend {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(200, 200, 200))
                .label_font(("sans-serif", 11))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Axis values: whole numbers when they are large, one decimal when small.
pub fn format_value(v: f64) -> String {
    if v.abs() >= 10.0 || v == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

/// 250000 -> "250k", 1000000 -> "1M".
pub fn format_steps(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        let m = v / 1e6;
        if (m - m.round()).abs() < 1e-9 {
            format!("{}M", m.round())
        } else {
            format!("{m:.1}M")
        }
    } else if a >= 1e3 {
        let k = v / 1e3;
        if (k - k.round()).abs() < 1e-9 {
            format!("{}k", k.round())
        } else {
            format!("{k:.1}k")
        }
    } else {
        format!("{}", v.round())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_an_svg_with_band_and_legend() {
        let s = Series {
            label: "Baseline".into(),
            color: (31, 119, 180),
            x: vec![1000.0, 2000.0, 3000.0],
            y: vec![1.0, 2.0, f64::NAN],
            band: Some((vec![0.5, 1.5, 2.0], vec![1.5, 2.5, 3.0])),
            dash: Dash::Solid,
            width: 2,
            end_label: Some("seed 1".into()),
        };
        let spec = ChartSpec {
            title: "Ant-v2".into(),
            x_label: "steps".into(),
            y_label: "return".into(),
            size: (400, 300),
            legend: true,
            x_range: None,
        };
        let svg = line_chart(&spec, &[s]).expect("chart draws");
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("Baseline") && svg.contains("Ant-v2") && svg.contains("polygon"));
    }

    #[test]
    fn steps_are_formatted_like_the_paper() {
        assert_eq!(format_steps(250000.0), "250k");
        assert_eq!(format_steps(1e6), "1M");
        assert_eq!(format_steps(2.5e6), "2.5M");
        assert_eq!(format_steps(1500.0), "1.5k");
    }
}
