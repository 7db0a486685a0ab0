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

/// Where a panel's legend goes. A corner is a preference: the legend goes to the first
/// corner, starting with the preferred one, where its box covers no plotted point or line
/// segment, and below the chart (outside the plot area) when every corner would cover data.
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
    /// Below the chart, outside the plot area, always.
    Below,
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
    /// Same scale on both axes (a path in a plane): the shorter range is widened.
    pub equal_aspect: bool,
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
            equal_aspect: false,
        }
    }

    /// Moves the legend.
    pub fn legend(mut self, legend: Legend) -> Self {
        self.legend = legend;
        self
    }

    /// Draws both axes at the same scale (mm per pixel), widening the shorter range.
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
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

/// A tick-label formatter for an axis spanning `span`: one precision for every label of the
/// axis (enough decimals to tell about 8 ticks apart, so "0.00" beside "0.10", never "0"),
/// scientific notation for spans below 1e-3.
fn tick_format(span: f64) -> impl Fn(f64) -> String {
    let step = (span / 8.0).abs().max(1e-300);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    move |v: f64| {
        // A tick at zero computed as -1e-17 would print as "-0.00".
        let v = if v.abs() < 1e-9 * step { 0.0 } else { v };
        if span < 1e-3 {
            format!("{v:.1e}")
        } else {
            format!("{v:.decimals$}")
        }
    }
}

/// Font size of the legend labels (plotters' size; the SVG text is `1 / 1.24` of it).
const LEGEND_FONT: f64 = 13.0;
/// Height of one legend row, pixels.
const LEGEND_ROW: i32 = 18;
/// Length of a legend's line sample, pixels.
const LEGEND_SAMPLE: i32 = 22;
/// The legend box's border colour; the SVG marks that rectangle `class="legend"` so a
/// browser check can find it.
const LEGEND_BORDER: RGBColor = RGBColor(160, 160, 160);

/// A generous estimate of the width of `text` in the legend font, pixels (an SVG viewer
/// picks the font; 0.62 em per character covers the common sans-serif faces).
fn legend_text_width(text: &str) -> i32 {
    (text.chars().count() as f64 * 0.62 * LEGEND_FONT / 1.24).ceil() as i32
}

/// Size of the legend box for `labels` stacked in rows, pixels.
fn legend_box_size(labels: &[&str]) -> (i32, i32) {
    let text = labels
        .iter()
        .map(|l| legend_text_width(l))
        .max()
        .unwrap_or(0);
    (
        8 + LEGEND_SAMPLE + 6 + text + 8,
        6 + LEGEND_ROW * labels.len() as i32 + 2,
    )
}

/// A pixel rectangle `[x0, x1] x [y0, y1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelBox {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl PixelBox {
    /// Whether the segment `a`-`b` passes through the box (Liang-Barsky clipping).
    fn meets_segment(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for (p, q) in [
            (-dx, a.0 - self.x0),
            (dx, self.x1 - a.0),
            (-dy, a.1 - self.y0),
            (dy, self.y1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }

    /// Whether any point or segment of `curves` meets the box.
    fn meets(&self, curves: &[Vec<(f64, f64)>]) -> bool {
        curves.iter().any(|c| match c.as_slice() {
            [] => false,
            [p] => self.meets_segment(*p, *p),
            _ => c.windows(2).any(|w| self.meets_segment(w[0], w[1])),
        })
    }
}

/// The legend box in `corner` of the plot area `plot` (pixels), 6 px inside its edges.
fn corner_box(plot: PixelBox, size: (i32, i32), corner: Legend) -> PixelBox {
    let (w, h) = (f64::from(size.0), f64::from(size.1));
    let (left, top) = match corner {
        Legend::UpperLeft => (true, true),
        Legend::LowerRight => (false, false),
        Legend::LowerLeft => (true, false),
        Legend::UpperRight | Legend::Below => (false, true),
    };
    let x0 = if left {
        plot.x0 + 6.0
    } else {
        plot.x1 - 6.0 - w
    };
    let y0 = if top {
        plot.y0 + 6.0
    } else {
        plot.y1 - 6.0 - h
    };
    PixelBox {
        x0,
        y0,
        x1: x0 + w,
        y1: y0 + h,
    }
}

/// Where the legend of a panel goes, given the plot area and the data in pixels: the first
/// free corner (the preferred one first), else [`Legend::Below`].
fn place_legend(
    preferred: Legend,
    plot: PixelBox,
    size: (i32, i32),
    curves: &[Vec<(f64, f64)>],
) -> (Legend, PixelBox) {
    let order = [
        preferred,
        Legend::UpperRight,
        Legend::UpperLeft,
        Legend::LowerRight,
        Legend::LowerLeft,
    ];
    if preferred != Legend::Below {
        let fits = f64::from(size.0) + 12.0 <= plot.x1 - plot.x0
            && f64::from(size.1) + 12.0 <= plot.y1 - plot.y0;
        for corner in order {
            let b = corner_box(plot, size, corner);
            if fits && corner != Legend::Below && !b.meets(curves) {
                return (corner, b);
            }
        }
    }
    (Legend::Below, plot)
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn build_chart<'a, 'b>(
    area: &DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    panel: &Panel,
    x: (f64, f64),
    y: (f64, f64),
) -> std::result::Result<Chart<'a, 'b>, String>
where
    'b: 'a,
{
    ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(72)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(|e| e.to_string())
}

/// Curves as pixel points.
type Curves = Vec<Vec<(f64, f64)>>;

/// The plot area and the curves in pixels of a chart of `size` drawn with these ranges
/// (a layout pass on a scratch backend; nothing is kept).
fn layout(
    size: (u32, u32),
    panel: &Panel,
    data: &[Vec<(f64, f64)>],
    x: (f64, f64),
    y: (f64, f64),
) -> std::result::Result<(PixelBox, Curves), String> {
    let mut scratch = String::new();
    let root = SVGBackend::with_string(&mut scratch, size).into_drawing_area();
    let chart = build_chart(&root, panel, x, y)?;
    let area = chart.plotting_area();
    let (xr, yr) = area.get_pixel_range();
    let plot = PixelBox {
        x0: f64::from(xr.start),
        y0: f64::from(yr.start),
        x1: f64::from(xr.end),
        y1: f64::from(yr.end),
    };
    let curves = data
        .iter()
        .map(|c| {
            c.iter()
                .map(|p| {
                    let (px, py) = area.map_coordinate(p);
                    (f64::from(px), f64::from(py))
                })
                .collect()
        })
        .collect();
    Ok((plot, curves))
}

/// Widens the shorter of the ranges so that a unit is as many pixels on both axes.
fn equalize(x: (f64, f64), y: (f64, f64), plot: PixelBox) -> ((f64, f64), (f64, f64)) {
    let (w, h) = ((plot.x1 - plot.x0).max(1.0), (plot.y1 - plot.y0).max(1.0));
    let (sx, sy) = ((x.1 - x.0) / w, (y.1 - y.0) / h);
    let widen = |r: (f64, f64), span: f64| {
        let c = 0.5 * (r.0 + r.1);
        (c - 0.5 * span, c + 0.5 * span)
    };
    if sx > sy {
        (x, widen(y, sx * h))
    } else {
        (widen(x, sy * w), y)
    }
}

/// Renders `panels` stacked vertically into one SVG document of `width` x `panel_height`
/// per panel (pixels). `name` names the figure in errors. Each legend goes where it covers
/// no data ([`Legend`]); its box is the `<rect class="legend">` of the document.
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
            let mut x = range(data.iter().flatten().map(|p| p.0), 0.0);
            let mut y = panel
                .y_range
                .unwrap_or_else(|| range(data.iter().flatten().map(|p| p.1), 0.06));
            let fitted = (x, y);
            let size = (width, panel_height);
            let (mut plot, mut curves) = layout(size, panel, &data, x, y).map_err(|e| err(&e))?;
            if panel.equal_aspect {
                (x, y) = equalize(x, y, plot);
                (plot, curves) = layout(size, panel, &data, x, y).map_err(|e| err(&e))?;
            }
            let labels: Vec<&str> = panel.series.iter().map(|s| s.label.as_str()).collect();
            let box_size = legend_box_size(&labels);
            let (placement, legend_box) = place_legend(panel.legend, plot, box_size, &curves);
            // Outside: a strip under the chart with the entries side by side (wrapped).
            let rows_below = if placement == Legend::Below {
                let mut rows = 1;
                let mut used = 0;
                for l in &labels {
                    let w = LEGEND_SAMPLE + 6 + legend_text_width(l) + 18;
                    if used > 0 && used + w > width as i32 - 24 {
                        rows += 1;
                        used = 0;
                    }
                    used += w;
                }
                rows
            } else {
                0
            };
            let strip = (rows_below * LEGEND_ROW + if rows_below > 0 { 10 } else { 0 }) as u32;
            let (chart_area, strip_area) = area.split_vertically(panel_height - strip);
            if panel.equal_aspect && strip > 0 {
                // The chart is shorter by the strip: equalize for its plot area.
                let (p, _) = layout(
                    (width, panel_height - strip),
                    panel,
                    &data,
                    fitted.0,
                    fitted.1,
                )
                .map_err(|e| err(&e))?;
                (x, y) = equalize(fitted.0, fitted.1, p);
            }
            let mut chart = build_chart(&chart_area, panel, x, y).map_err(|e| err(&e))?;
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
            for (i, pts) in data.into_iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(|e| err(&e))?;
            }
            let font = ("sans-serif", LEGEND_FONT).into_font().color(&BLACK);
            let entry = |at: (i32, i32), i: usize, label: &str| {
                let color = COLORS[i % COLORS.len()];
                let y = at.1 + LEGEND_ROW / 2;
                let line = PathElement::new(
                    vec![(at.0, y), (at.0 + LEGEND_SAMPLE, y)],
                    color.stroke_width(3),
                );
                let text = Text::new(
                    label.to_string(),
                    (at.0 + LEGEND_SAMPLE + 6, y),
                    font.clone().pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Left,
                        plotters::style::text_anchor::VPos::Center,
                    )),
                );
                (line, text)
            };
            if placement == Legend::Below {
                // Strip coordinates are relative to the strip.
                let (mut cx, mut cy) = (24, 6);
                for (i, l) in labels.iter().enumerate() {
                    let w = LEGEND_SAMPLE + 6 + legend_text_width(l) + 18;
                    if cx > 24 && cx + w > width as i32 - 24 {
                        cx = 24;
                        cy += LEGEND_ROW;
                    }
                    let (line, text) = entry((cx, cy), i, l);
                    strip_area.draw(&line).map_err(|e| err(&e))?;
                    strip_area.draw(&text).map_err(|e| err(&e))?;
                    cx += w;
                }
            } else {
                // The box in the panel's own pixels (the layout pass drew the panel at the
                // origin, as the chart area's coordinates are).
                let (x0, y0) = (legend_box.x0 as i32, legend_box.y0 as i32);
                let (x1, y1) = (legend_box.x1 as i32, legend_box.y1 as i32);
                chart_area
                    .draw(&Rectangle::new(
                        [(x0, y0), (x1, y1)],
                        WHITE.mix(0.9).filled(),
                    ))
                    .map_err(|e| err(&e))?;
                chart_area
                    .draw(&Rectangle::new([(x0, y0), (x1, y1)], LEGEND_BORDER))
                    .map_err(|e| err(&e))?;
                for (i, l) in labels.iter().enumerate() {
                    let (line, text) = entry((x0 + 8, y0 + 4 + LEGEND_ROW * i as i32), i, l);
                    chart_area.draw(&line).map_err(|e| err(&e))?;
                    chart_area.draw(&text).map_err(|e| err(&e))?;
                }
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    // Mark the legend boxes for readers of the SVG (the browser check).
    Ok(svg.replace(
        "fill=\"none\" stroke=\"#A0A0A0\"/>",
        "fill=\"none\" stroke=\"#A0A0A0\" class=\"legend\"/>",
    ))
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

    /// The legend boxes and the data curves (stroke width 2) of an SVG from [`render_svg`].
    fn legend_boxes_and_curves(svg: &str) -> (Vec<PixelBox>, Vec<Vec<(f64, f64)>>) {
        let attr = |tag: &str, name: &str| -> Option<String> {
            let key = format!(" {name}=\"");
            let start = tag.find(&key)? + key.len();
            Some(tag[start..].split('"').next()?.to_string())
        };
        let num = |tag: &str, name: &str| attr(tag, name).and_then(|v| v.parse::<f64>().ok());
        let mut boxes = Vec::new();
        let mut curves = Vec::new();
        for tag in svg.split('<').skip(1) {
            if tag.starts_with("rect") && tag.contains("class=\"legend\"") {
                let (x, y) = (num(tag, "x").unwrap(), num(tag, "y").unwrap());
                let (w, h) = (num(tag, "width").unwrap(), num(tag, "height").unwrap());
                boxes.push(PixelBox {
                    x0: x,
                    y0: y,
                    x1: x + w,
                    y1: y + h,
                });
            } else if tag.starts_with("polyline")
                && attr(tag, "stroke-width").as_deref() == Some("2")
            {
                let pts = attr(tag, "points").unwrap();
                curves.push(
                    pts.split_whitespace()
                        .map(|p| {
                            let (a, b) = p.split_once(',').unwrap();
                            (a.parse().unwrap(), b.parse().unwrap())
                        })
                        .collect(),
                );
            }
        }
        (boxes, curves)
    }

    #[test]
    fn a_legend_moves_off_a_peak_under_its_preferred_corner() {
        // The per-run error plot's case: the largest error near the right end of the run,
        // where the upper-right legend used to sit.
        let pts: Vec<(f64, f64)> = (0..6000)
            .map(|i| {
                let t = i as f64 * 0.01;
                (
                    t,
                    0.05 * (t * 3.0).sin() + if (56.6..56.8).contains(&t) { 0.2 } else { 0.0 },
                )
            })
            .collect();
        let p = Panel::new(
            "x-component of the error",
            "time (s)",
            "e_x (mm)",
            vec![
                Series::new("tracking error y_d - y_c", pts.clone()),
                Series::new(
                    "estimation error y_hat - y_c (at the samples)",
                    pts.iter().map(|(t, v)| (*t, -v)).collect(),
                ),
            ],
        );
        let svg = render_svg("e.svg", &[p], 900, 300).unwrap();
        let (boxes, curves) = legend_boxes_and_curves(&svg);
        assert_eq!(curves.len(), 2);
        assert!(
            boxes.len() <= 1,
            "one legend box at most (none when below the chart)"
        );
        for b in &boxes {
            let data: Vec<Vec<(f64, f64)>> = curves.clone();
            assert!(!b.meets(&data), "the legend {b:?} covers data");
        }
        assert!(svg.contains("tracking error y_d - y_c"));
    }

    #[test]
    fn a_legend_goes_below_the_chart_when_data_fill_every_corner() {
        // A curve that sweeps the whole plot area up and down.
        let pts: Vec<(f64, f64)> = (0..2000)
            .map(|i| (i as f64, if i % 2 == 0 { 0.0 } else { 1.0 }))
            .collect();
        let p = Panel::new("dense", "t (s)", "v", vec![Series::new("noise", pts)]);
        let svg = render_svg("d.svg", &[p], 600, 300).unwrap();
        let (boxes, _) = legend_boxes_and_curves(&svg);
        assert!(boxes.is_empty(), "no legend box inside the plot: {boxes:?}");
        // The label is there, in the strip under the x-axis label.
        let at = svg.find("noise\n").expect("the legend label");
        let tag = &svg[svg[..at].rfind("<text").unwrap()..at];
        let y: f64 = tag
            .split(" y=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(y > 260.0, "label at y = {y}");
    }

    #[test]
    fn the_segment_test_finds_crossings_and_misses() {
        let b = PixelBox {
            x0: 10.0,
            y0: 10.0,
            x1: 20.0,
            y1: 20.0,
        };
        assert!(
            b.meets_segment((0.0, 15.0), (30.0, 15.0)),
            "crosses through"
        );
        assert!(
            b.meets_segment((15.0, 15.0), (15.0, 15.0)),
            "a point inside"
        );
        assert!(!b.meets_segment((0.0, 0.0), (30.0, 5.0)), "passes above");
        assert!(!b.meets_segment((0.0, 25.0), (25.0, 40.0)), "passes below");
    }

    #[test]
    fn every_tick_label_of_an_axis_has_the_same_precision() {
        for (span, ticks) in [
            (0.8, vec![-0.2, -1e-17, 0.0, 0.1, 0.2, 0.6]),
            (45.0, vec![0.0, 5.0, 10.0, 40.0]),
            (0.08, vec![0.0, 0.01, -0.02]),
        ] {
            let f = tick_format(span);
            let labels: Vec<String> = ticks.iter().map(|v| f(*v)).collect();
            let decimals = |l: &str| l.split('.').nth(1).map_or(0, str::len);
            assert!(
                labels.iter().all(|l| decimals(l) == decimals(&labels[1])),
                "{labels:?}"
            );
            assert!(
                labels
                    .iter()
                    .all(|l| !l.starts_with("-0.0")
                        || l.contains(|c: char| ('1'..='9').contains(&c))),
                "{labels:?}"
            );
        }
        assert_eq!(tick_format(0.8)(0.0), "0.0");
    }

    #[test]
    fn equal_aspect_gives_both_axes_one_scale() {
        let plot = PixelBox {
            x0: 0.0,
            y0: 0.0,
            x1: 400.0,
            y1: 200.0,
        };
        let (x, y) = equalize((0.0, 100.0), (0.0, 100.0), plot);
        assert!(((x.1 - x.0) / 400.0 - (y.1 - y.0) / 200.0).abs() < 1e-12);
        assert!(x.0 <= 0.0 && x.1 >= 100.0 && y.0 <= 0.0 && y.1 >= 100.0);
    }
}
