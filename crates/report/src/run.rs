//! The reports of simulation runs (`ultrapose simulate --out DIR`): the page of one run
//! ([`run_report`]: its errors as a table with labelled axes, the error per axis, the path in
//! its plane with the error magnified, the joints) and the landing page of the main command
//! ([`headline_report`]: the headline numbers beside the thesis's Table 8.4, the error plots of
//! every run, links to the per-run pages). Returned as data: the caller writes the files.

use std::fmt::Write as _;

use ultrapose_sim::open_loop::ThesisTable84;
use ultrapose_sim::{AxisSummary, Scenario, Summary, TimeSeries};

use crate::Figure;
use crate::error::Result;
use crate::escape::esc;
use crate::plot::{Panel, Series, decimate, render_svg};

/// A report: the page and its figures (SVG files beside it).
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// `index.html`.
    pub html: String,
    /// SVG figures referenced by the page.
    pub figures: Vec<Figure>,
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Width of the time plots, pixels (shown at most at this size: readable tick labels).
const PLOT_WIDTH: u32 = 960;

const CSS: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;\
    max-width:1000px;margin:1.5em auto;padding:0 1em;color:#222;line-height:1.4}\
    table{border-collapse:collapse;margin:1em 0}caption{text-align:left;font-weight:600;padding:.3em 0}\
    td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f2f2f2}\
    tr:first-child th:first-child,td:first-child{text-align:left}th[colspan]{text-align:center}\
    figure{margin:1.5em 0}figure img{width:100%;height:auto;display:block}\
    figure.square img{max-width:720px}figcaption{color:#444;font-size:.92em}\
    .note{color:#555}dl{display:grid;grid-template-columns:max-content auto;gap:.2em 1em}dt{font-weight:600}";

fn figure(file_name: &str, title: &str, caption: &str, svg: String) -> Figure {
    Figure {
        number: String::new(),
        file_name: file_name.into(),
        title: title.into(),
        caption: caption.into(),
        svg,
    }
}

/// `(t, scale * v[axis])` of a series, decimated for plotting.
fn column(time_s: &[f64], data: &[[f64; 3]], axis: usize, scale: f64) -> Vec<(f64, f64)> {
    decimate(
        &time_s
            .iter()
            .zip(data)
            .map(|(t, v)| (*t, v[axis] * scale))
            .collect::<Vec<_>>(),
    )
}

/// The control error `y_d - y_c` of every row, m.
fn tracking_error(series: &TimeSeries) -> Vec<[f64; 3]> {
    series
        .desired_m
        .iter()
        .zip(&series.actual_m)
        .map(|(d, a)| [d[0] - a[0], d[1] - a[1], d[2] - a[2]])
        .collect()
}

/// Rows at the controller instants (sub-step index a multiple of the sub-steps per sample):
/// the fed-back estimate is held over a sample while the sender moves on, so its error is
/// taken there only.
pub fn controller_rows(scenario: &Scenario, rows: usize) -> Vec<usize> {
    let every = scenario.record_every_substeps.max(1);
    let substeps = scenario.controller.substeps.max(1);
    (0..rows)
        .filter(|i| (i * every).is_multiple_of(substeps))
        .collect()
}

/// The estimation error `y_hat - y_c` per axis at the controller instants, mm.
fn estimation_error(scenario: &Scenario, series: &TimeSeries, axis: usize) -> Vec<(f64, f64)> {
    decimate(
        &controller_rows(scenario, series.time_s.len())
            .into_iter()
            .map(|i| {
                (
                    series.time_s[i],
                    (series.measured_m[i][axis] - series.actual_m[i][axis]) * 1e3,
                )
            })
            .collect::<Vec<_>>(),
    )
}

/// The largest magnification from 1, 2, 5, 10, 20, ... that draws `error` (m) at most at
/// `fraction` of `extent` (m).
fn magnification(extent: f64, error: f64, fraction: f64) -> f64 {
    if !(error > 0.0 && extent > 0.0) {
        return 1.0;
    }
    let target = fraction * extent / error;
    let mut best = 1.0;
    let mut decade = 1.0;
    while decade <= target {
        for m in [1.0, 2.0, 5.0] {
            if m * decade <= target {
                best = m * decade;
            }
        }
        decade *= 10.0;
    }
    best
}

/// The two axes along which the desired path extends most, in axis order.
fn path_plane(series: &TimeSeries) -> [usize; 2] {
    let extent = |a: usize| {
        let (lo, hi) = series
            .desired_m
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[a]), hi.max(p[a]))
            });
        (hi - lo).max(0.0)
    };
    let mut axes = [0, 1, 2];
    axes.sort_by(|a, b| extent(*b).total_cmp(&extent(*a)));
    let mut plane = [axes[0], axes[1]];
    plane.sort_unstable();
    plane
}

/// The path figure: the desired path and the true one with its error magnified, in the plane
/// the path spans (same scale on both axes).
fn path_figure(series: &TimeSeries) -> Result<Figure> {
    let [a, b] = path_plane(series);
    let extent = [a, b]
        .iter()
        .map(|&k| {
            let (lo, hi) = series
                .desired_m
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p[k]), hi.max(p[k]))
                });
            hi - lo
        })
        .fold(0.0, f64::max);
    let error = tracking_error(series)
        .iter()
        .map(|e| e[a].hypot(e[b]))
        .fold(0.0, f64::max);
    let k = magnification(extent, error, 0.05);
    let desired: Vec<(f64, f64)> = series
        .desired_m
        .iter()
        .map(|p| (p[a] * 1e3, p[b] * 1e3))
        .collect();
    let magnified: Vec<(f64, f64)> = series
        .desired_m
        .iter()
        .zip(&series.actual_m)
        .map(|(d, c)| {
            (
                (d[a] + k * (c[a] - d[a])) * 1e3,
                (d[b] + k * (c[b] - d[b])) * 1e3,
            )
        })
        .collect();
    let panel = Panel::new(
        &format!("Path in the {}-{} plane", AXES[a], AXES[b]),
        &format!("{} (mm)", AXES[a]),
        &format!("{} (mm)", AXES[b]),
        vec![
            Series::new("desired y_d", desired),
            Series::new(
                format!("true y_c, its error y_c - y_d magnified {k:.0}x"),
                magnified,
            ),
        ],
    )
    .equal_aspect();
    Ok(figure(
        "path.svg",
        &format!("The path, error magnified {k:.0} times"),
        &format!(
            "The desired path y_d and the true sender position y_c = T(q_c) drawn as \
             y_d + {k:.0} (y_c - y_d): at true scale the two curves are indistinguishable \
             (largest error {:.3} mm on a path {:.0} mm across).",
            error * 1e3,
            extent * 1e3
        ),
        render_svg("path.svg", &[panel], 720, 620)?,
    ))
}

/// The error figure of one run: per axis the control error and, with a sensor, the error of
/// the fed-back estimate.
fn error_figure(scenario: &Scenario, series: &TimeSeries) -> Result<Figure> {
    let error = tracking_error(series);
    let with_sensor = scenario.sensor.is_some();
    let panels: Vec<Panel> = (0..3)
        .map(|a| {
            let mut curves = vec![Series::new(
                "tracking error y_d - y_c",
                column(&series.time_s, &error, a, 1e3),
            )];
            if with_sensor {
                curves.push(Series::new(
                    "estimation error y_hat - y_c (at the controller samples)",
                    estimation_error(scenario, series, a),
                ));
            }
            Panel::new(
                &format!("{}-component of the error", AXES[a]),
                "time (s)",
                &format!("e_{} (mm)", AXES[a]),
                curves,
            )
        })
        .collect();
    Ok(figure(
        "error.svg",
        "Tracking and estimation error",
        "Control error e = y_d - y_c (thesis Figs. 8.3-8.5, 8.13, 8.14) per axis; with a \
         sensor, the error of the fed-back estimate y_hat.",
        render_svg("error.svg", &panels, PLOT_WIDTH, 280)?,
    ))
}

fn joints_figure(series: &TimeSeries) -> Result<Figure> {
    let panels: Vec<Panel> = (0..3)
        .map(|j| {
            let q: Vec<(f64, f64)> = decimate(
                &series
                    .time_s
                    .iter()
                    .zip(&series.joints_rad)
                    .map(|(t, q)| (*t, q[j].to_degrees()))
                    .collect::<Vec<_>>(),
            );
            Panel::new(
                &format!("joint {}", j + 1),
                "time (s)",
                &format!("q{} (deg)", j + 1),
                vec![Series::new("measured joint q_c", q)],
            )
        })
        .collect();
    Ok(figure(
        "joints.svg",
        "Joint angles",
        "Measured joints q_c.",
        render_svg("joints.svg", &panels, PLOT_WIDTH, 220)?,
    ))
}

fn head(out: &mut String, title: &str) {
    let _ = write!(
        out,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{t}</title><style>{CSS}</style></head><body><h1>{t}</h1>",
        t = esc(title)
    );
}

fn figures_html(out: &mut String, figures: &[Figure]) {
    for f in figures {
        let _ = write!(
            out,
            "<figure{class}><img src=\"{file}\" alt=\"{title}\"><figcaption><b>{title}.</b> \
             {caption}</figcaption></figure>",
            class = if f.file_name == "path.svg" {
                " class=\"square\""
            } else {
                ""
            },
            file = esc(&f.file_name),
            title = esc(&f.title),
            caption = esc(&f.caption),
        );
    }
}

fn xyz(v: [f64; 3]) -> String {
    format!(
        "<td>{:.4}</td><td>{:.4}</td><td>{:.4}</td>",
        v[0], v[1], v[2]
    )
}

/// Builds the page of one run. `timeseries_note` says what `timeseries.csv` holds (its rate).
///
/// # Errors
/// When a plot cannot be drawn (e.g. an empty series).
pub fn run_report(
    scenario: &Scenario,
    summary: &Summary,
    series: &TimeSeries,
    timeseries_note: &str,
) -> Result<RunReport> {
    let with_sensor = scenario.sensor.is_some();
    let figures = vec![
        error_figure(scenario, series)?,
        path_figure(series)?,
        joints_figure(series)?,
    ];
    let mut html = String::new();
    head(&mut html, &format!("ultrapose run: {}", summary.scenario));
    let _ = write!(
        html,
        "<p>{desc}</p><p>{dur:.1} s simulated, {samples} controller samples; the figures \
         \"after settling\" start at t = {settle:.2} s (the acceleration phase excluded).</p>",
        desc = esc(&scenario.description),
        dur = summary.duration_s,
        samples = summary.controller_samples,
        settle = summary.settle_time_s,
    );
    html.push_str(
        "<table><caption>Errors per axis (mm)</caption><tr><th>quantity</th><th>x (mm)</th>\
         <th>y (mm)</th><th>z (mm)</th></tr>",
    );
    let mut rows: Vec<(String, &AxisSummary)> = vec![
        (
            "tracking error y_d - y_c".into(),
            &summary.tracking_error_mm,
        ),
        (
            "tracking error after settling".into(),
            &summary.tracking_error_after_settle_mm,
        ),
        (
            "kinematic error T - T_hat".into(),
            &summary.kinematic_error_mm,
        ),
    ];
    if with_sensor {
        rows.push((
            "estimation error y_hat - y_c after settling".into(),
            &summary.estimation_error_after_settle_mm,
        ));
    }
    for (label, s) in rows {
        let _ = write!(
            html,
            "<tr><td>{l}: max |e|</td>{}</tr><tr><td>{l}: STD</td>{}</tr>",
            xyz(s.max),
            xyz(s.std),
            l = esc(&label)
        );
    }
    html.push_str("</table>");
    if !summary.warnings.is_empty() {
        html.push_str("<h2>Warnings</h2><ul>");
        for w in &summary.warnings {
            let _ = write!(html, "<li>{}</li>", esc(w));
        }
        html.push_str("</ul>");
    }
    figures_html(&mut html, &figures);
    let _ = writeln!(
        html,
        "<p>Data: <a href=\"timeseries.csv\">timeseries.csv</a> ({}), \
         <a href=\"summary.json\">summary.json</a>.</p></body></html>",
        esc(timeseries_note)
    );
    Ok(RunReport { html, figures })
}

/// One run of the landing page.
#[derive(Debug, Clone, Copy)]
pub struct HeadlineRun<'a> {
    /// Its directory beside the landing page (the link to its page is `DIR/index.html`).
    pub dir: &'a str,
    /// Short label, e.g. `"regular"`.
    pub label: &'a str,
    /// The scenario that ran.
    pub scenario: &'a Scenario,
    /// Its summary.
    pub summary: &'a Summary,
    /// Its time series.
    pub series: &'a TimeSeries,
}

/// What the landing page says about the runs: title, what ran, and a glossary of the names
/// the tables use (term, meaning).
#[derive(Debug, Clone, Copy)]
pub struct HeadlineText<'a> {
    /// Page title.
    pub title: &'a str,
    /// What ran, in a sentence or two.
    pub what_ran: &'a str,
    /// Names used in the page and their meaning.
    pub glossary: &'a [(&'a str, &'a str)],
}

/// Builds the landing page of several runs of one experiment: the headline numbers (max and
/// STD of the tracking and the estimation error per axis, after settling) beside the
/// thesis's Table 8.4 values (`thesis`, the EKF outside the loop: `runs[0]` is read as the
/// regular, `runs[1]` as the compensated case), the error of every run per axis in one
/// figure (`error.svg`), and links to the per-run pages.
///
/// # Errors
/// When a plot cannot be drawn.
pub fn headline_report(
    text: &HeadlineText<'_>,
    runs: &[HeadlineRun<'_>],
    thesis: Option<&ThesisTable84>,
) -> Result<RunReport> {
    let panels: Vec<Panel> = (0..3)
        .map(|a| {
            let curves = runs
                .iter()
                .map(|r| {
                    Series::new(
                        format!("{}: tracking error y_d - y_c", r.label),
                        column(&r.series.time_s, &tracking_error(r.series), a, 1e3),
                    )
                })
                .collect();
            Panel::new(
                &format!("{}-component of the tracking error", AXES[a]),
                "time (s)",
                &format!("e_{} (mm)", AXES[a]),
                curves,
            )
        })
        .collect();
    let figures = vec![figure(
        "error.svg",
        "Tracking error of every run",
        "The control error e = y_d - y_c per axis (thesis Fig. 8.13); the first second is \
         the acceleration phase.",
        render_svg("error.svg", &panels, PLOT_WIDTH, 280)?,
    )];
    let mut html = String::new();
    head(&mut html, text.title);
    let _ = write!(html, "<p>{}</p><dl>", esc(text.what_ran));
    for (term, meaning) in text.glossary {
        let _ = write!(html, "<dt>{}</dt><dd>{}</dd>", esc(term), esc(meaning));
    }
    html.push_str("</dl>");
    let settle = runs.first().map_or(0.0, |r| r.summary.settle_time_s);
    let _ = write!(
        html,
        "<table id=\"headline\"><caption>Errors after settling (from t = {settle:.1} s on, the \
         acceleration phase excluded), mm</caption><tr><th rowspan=\"2\">run</th>\
         <th colspan=\"3\">tracking error max |e|</th><th colspan=\"3\">tracking error STD</th>\
         <th colspan=\"3\">estimation error max</th><th colspan=\"3\">estimation error STD</th></tr><tr>"
    );
    for _ in 0..4 {
        html.push_str("<th>x</th><th>y</th><th>z</th>");
    }
    html.push_str("</tr>");
    let cells = |v: [f64; 3], digits: usize| -> String {
        v.iter().fold(String::new(), |mut s, x| {
            let _ = write!(s, "<td>{x:.digits$}</td>");
            s
        })
    };
    for r in runs {
        let (t, e) = (
            &r.summary.tracking_error_after_settle_mm,
            &r.summary.estimation_error_after_settle_mm,
        );
        let _ = write!(
            html,
            "<tr><td><a href=\"{dir}/index.html\">{label}</a></td>{}{}{}{}</tr>",
            cells(t.max, 3),
            cells(t.std, 3),
            cells(e.max, 3),
            cells(e.std, 3),
            dir = esc(r.dir),
            label = esc(r.label),
        );
    }
    if let Some(th) = thesis {
        let blank = "<td></td><td></td><td></td>";
        let max = |m: Option<[f64; 3]>| m.map_or(blank.to_string(), |v| cells(v, 2));
        let _ = write!(
            html,
            "<tr><td>thesis Table 8.4, regular</td>{blank}{blank}{}{}</tr>\
             <tr><td>thesis Table 8.4, compensated</td>{blank}{blank}{}{}</tr>",
            max(th.regular_max_mm),
            cells(th.regular_std_mm, 2),
            max(th.compensated_max_mm),
            cells(th.compensated_std_mm, 3),
        );
    }
    html.push_str("</table>");
    if thesis.is_some() {
        html.push_str(
            "<p class=\"note\">The thesis's Table 8.4 is the EKF outside the loop, one noise \
             realization each; the complete system's errors should be of the same size (Sec. \
             8.4: the tracking error equals the estimation error except for fast \
             trajectories). <code>ultrapose montecarlo --preset ekf-tc1-kp1-nc1</code> shows \
             the spread over seeds.</p>",
        );
    }
    html.push_str("<p>Per-run pages (errors, the path, the joints, the data):</p><ul>");
    for r in runs {
        let _ = write!(
            html,
            "<li><a href=\"{dir}/index.html\">{label}: {name}</a>: {desc}</li>",
            dir = esc(r.dir),
            label = esc(r.label),
            name = esc(&r.summary.scenario),
            desc = esc(&r.scenario.description),
        );
    }
    html.push_str("</ul>");
    figures_html(&mut html, &figures);
    html.push_str("</body></html>\n");
    Ok(RunReport { html, figures })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magnification_is_a_round_number_that_fits() {
        // 0.25 mm of error on a 400 mm circle, drawn at most 5 % of it (20 mm): 50x (80x
        // would be the exact fit; 50 is the largest of 1, 2, 5, 10, 20, 50 below it).
        assert_eq!(magnification(0.4, 0.25e-3, 0.05), 50.0);
        assert_eq!(magnification(0.4, 1.0, 0.05), 1.0);
        assert_eq!(magnification(0.4, 0.0, 0.05), 1.0);
        assert_eq!(magnification(1.0, 1e-3, 0.05), 50.0);
        assert_eq!(magnification(1.0, 0.5e-3, 0.05), 100.0);
    }
}
