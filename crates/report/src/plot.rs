//! Line plots as SVG strings (plotters' SVG backend, no file I/O): one or more stacked panels,
//! labelled axes with units, a legend per panel.

use plotters::prelude::*;

use crate::error::{ReportError, Result};

/// Most points drawn per series: longer series are decimated to the min and max of each
/// bucket, so peaks survive.
pub const MAX_POINTS_PER_SERIES: usize = 2000;

/// One curve of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points in the panel's units.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a label and its points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
        }
    }
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Upper right corner (default).
    #[default]
    UpperRight,
    /// Upper left corner.
    UpperLeft,
    /// Lower right corner.
    LowerRight,
    /// Lower left corner.
    LowerLeft,
}

/// One chart: title, axis labels with units, curves.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// x-axis label with unit, e.g. `"time (s)"`.
    pub x_label: String,
    /// y-axis label with unit, e.g. `"z (mm)"`.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Legend position.
    pub legend: Legend,
    /// Fixed y range, or `None` to fit the data.
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    /// A panel with the legend at the upper right and a fitted y range.
    pub fn new(title: &str, x_label: &str, y_label: &str, series: Vec<Series>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
            legend: Legend::UpperRight,
            y_range: None,
        }
    }

    /// Moves the legend.
    pub fn legend(mut self, legend: Legend) -> Self {
        self.legend = legend;
        self
    }
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
    RGBColor(0, 0, 0),
];

/// Min/max decimation to at most about [`MAX_POINTS_PER_SERIES`] points.
pub fn decimate(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS_PER_SERIES {
        return points.to_vec();
    }
    let buckets = MAX_POINTS_PER_SERIES / 2;
    let size = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for chunk in points.chunks(size) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    if out.last() != points.last() {
        out.push(*points.last().expect("non-empty"));
    }
    out
}

fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    (lo - pad * span, hi + pad * span)
}

/// A tick-label formatter for an axis spanning `span`: enough decimals to tell about 8 ticks
/// apart, scientific notation for spans below 1e-3.
fn tick_format(span: f64) -> impl Fn(f64) -> String {
    let step = (span / 8.0).abs().max(1e-300);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    move |v: f64| {
        if v.abs() < 1e-9 * step {
            "0".to_string()
        } else if span < 1e-3 {
            format!("{v:.1e}")
        } else {
            format!("{v:.decimals$}")
        }
    }
}

/// Renders `panels` stacked vertically into one SVG document of `width` x `panel_height`
/// per panel (pixels). `name` names the figure in errors.
///
/// # Errors
/// [`ReportError::Plot`] when the backend fails (it does not for finite data).
pub fn render_svg(name: &str, panels: &[Panel], width: u32, panel_height: u32) -> Result<String> {
    let err = |e: &dyn std::fmt::Display| ReportError::Plot {
        figure: name.into(),
        message: e.to_string(),
    };
    let mut svg = String::new();
    {
        let height = panel_height * panels.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(areas) {
            let data: Vec<Vec<(f64, f64)>> =
                panel.series.iter().map(|s| decimate(&s.points)).collect();
            let x = range(data.iter().flatten().map(|p| p.0), 0.0);
            let y = panel
                .y_range
                .unwrap_or_else(|| range(data.iter().flatten().map(|p| p.1), 0.06));
            let mut chart = ChartBuilder::on(&area)
                .caption(&panel.title, ("sans-serif", 17))
                .margin(12)
                .x_label_area_size(42)
                .y_label_area_size(72)
                .build_cartesian_2d(x.0..x.1, y.0..y.1)
                .map_err(|e| err(&e))?;
            let (fx, fy) = (tick_format(x.1 - x.0), tick_format(y.1 - y.0));
            chart
                .configure_mesh()
                .x_label_formatter(&|v| fx(*v))
                .y_label_formatter(&|v| fy(*v))
                .x_desc(&panel.x_label)
                .y_desc(&panel.y_label)
                .axis_desc_style(("sans-serif", 15))
                .label_style(("sans-serif", 13))
                .light_line_style(RGBColor(235, 235, 235))
                .x_labels(8)
                .y_labels(7)
                .draw()
                .map_err(|e| err(&e))?;
            for (i, (s, pts)) in panel.series.iter().zip(data).enumerate() {
                let color = COLORS[i % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(|e| err(&e))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(3))
                    });
            }
            let position = match panel.legend {
                Legend::UpperRight => SeriesLabelPosition::UpperRight,
                Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                Legend::LowerRight => SeriesLabelPosition::LowerRight,
                Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
            };
            chart
                .configure_series_labels()
                .position(position)
                .label_font(("sans-serif", 13))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .draw()
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_the_peak_and_the_ends() {
        let pts: Vec<(f64, f64)> = (0..100_000)
            .map(|i| (i as f64, if i == 54_321 { 10.0 } else { 0.0 }))
            .collect();
        let d = decimate(&pts);
        assert!(d.len() <= MAX_POINTS_PER_SERIES + 2);
        assert!(d.contains(&(54_321.0, 10.0)));
        assert_eq!(d.first(), pts.first());
        assert_eq!(d.last(), pts.last());
        assert!(d.windows(2).all(|w| w[1].0 > w[0].0));
    }

    #[test]
    fn renders_a_labelled_svg() {
        let p = Panel::new(
            "test",
            "time (s)",
            "z (mm)",
            vec![Series::new("a", vec![(0.0, 0.0), (1.0, 2.0)])],
        );
        let svg = render_svg("t.svg", &[p.clone(), p], 600, 300).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("time (s)") && svg.contains("z (mm)"));
    }
}
