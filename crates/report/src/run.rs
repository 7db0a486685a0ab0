//! The report of one simulation run (`ultrapose simulate --out DIR`): the summary as a table
//! and the time series as SVG plots, in a self-contained `index.html` (figures beside it).
//! Returned as data: the caller writes the files.

use std::fmt::Write as _;

use ultrapose_sim::{AxisSummary, Scenario, Summary, TimeSeries};

use crate::Figure;
use crate::error::Result;
use crate::html::esc;
use crate::plot::{Panel, Series, decimate, render_svg};

/// One run's report: the page and its figures.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// `index.html`.
    pub html: String,
    /// SVG figures referenced by the page.
    pub figures: Vec<Figure>,
}

const AXES: [&str; 3] = ["x", "y", "z"];

fn figure(file_name: &str, title: &str, caption: &str, panels: &[Panel]) -> Result<Figure> {
    Ok(Figure {
        number: String::new(),
        file_name: file_name.into(),
        title: title.into(),
        caption: caption.into(),
        svg: render_svg(file_name, panels, 900, 260)?,
    })
}

/// Builds the report of one run.
///
/// # Errors
/// When a plot cannot be drawn (e.g. an empty series).
pub fn run_report(
    scenario: &Scenario,
    summary: &Summary,
    series: &TimeSeries,
) -> Result<RunReport> {
    let column = |data: &[[f64; 3]], axis: usize, scale: f64| -> Vec<(f64, f64)> {
        decimate(
            &series
                .time_s
                .iter()
                .zip(data)
                .map(|(t, v)| (*t, v[axis] * scale))
                .collect::<Vec<_>>(),
        )
    };
    let mut figures = Vec::new();
    let position_panels: Vec<Panel> = (0..3)
        .map(|a| {
            Panel::new(
                &format!("{}-component of the sender position", AXES[a]),
                "time (s)",
                &format!("{} (mm)", AXES[a]),
                vec![
                    Series::new("desired y_d", column(&series.desired_m, a, 1e3)),
                    Series::new("true y_c", column(&series.actual_m, a, 1e3)),
                ],
            )
        })
        .collect();
    figures.push(figure(
        "position.svg",
        "Desired and true position",
        "y_d and y_c = T(q_c) at every plant sub-step.",
        &position_panels,
    )?);
    let error: Vec<[f64; 3]> = series
        .desired_m
        .iter()
        .zip(&series.actual_m)
        .map(|(d, a)| [d[0] - a[0], d[1] - a[1], d[2] - a[2]])
        .collect();
    // The fed-back estimate is held over a controller sample while the sender moves on, so
    // the estimation error is taken at the controller instants only (rows whose sub-step
    // index is a multiple of the sub-steps per sample).
    let every = scenario.record_every_substeps;
    let substeps = scenario.controller.substeps;
    let instants: Vec<usize> = (0..series.time_s.len())
        .filter(|i| (i * every).is_multiple_of(substeps))
        .collect();
    let with_sensor = scenario.sensor.is_some();
    let error_panels: Vec<Panel> = (0..3)
        .map(|a| {
            let mut curves = vec![Series::new(
                "tracking error y_d - y_c",
                column(&error, a, 1e3),
            )];
            if with_sensor {
                let points: Vec<(f64, f64)> = instants
                    .iter()
                    .map(|&i| {
                        (
                            series.time_s[i],
                            (series.measured_m[i][a] - series.actual_m[i][a]) * 1e3,
                        )
                    })
                    .collect();
                curves.push(Series::new(
                    "estimation error y_hat - y_c (at the samples)",
                    decimate(&points),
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
    figures.push(figure(
        "error.svg",
        "Tracking and estimation error",
        "Control error e = y_d - y_c (thesis Figs. 8.3-8.5, 8.13, 8.14); with a sensor, the error of the fed-back estimate.",
        &error_panels,
    )?);
    let joint_panels: Vec<Panel> = (0..3)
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
                vec![Series::new("q_c", q)],
            )
        })
        .collect();
    figures.push(figure(
        "joints.svg",
        "Joint angles",
        "Measured joints q_c.",
        &joint_panels,
    )?);

    let mut html = String::new();
    let _ = write!(
        html,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>ultrapose run: {name}</title>\
         <style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}}\
         th:first-child,td:first-child{{text-align:left}}img{{max-width:100%}}</style></head><body>\
         <h1>ultrapose run: {name}</h1><p>{desc}</p><p>{dur:.1} s simulated, {samples} controller samples.</p>",
        name = esc(&summary.scenario),
        desc = esc(&scenario.description),
        dur = summary.duration_s,
        samples = summary.controller_samples,
    );
    html.push_str("<table><tr><th>(mm)</th><th>x</th><th>y</th><th>z</th></tr>");
    let mut row = |label: &str, v: [f64; 3]| {
        let _ = write!(
            html,
            "<tr><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td></tr>",
            esc(label),
            v[0],
            v[1],
            v[2]
        );
    };
    let rows: [(&str, &AxisSummary); 3] = [
        ("tracking error", &summary.tracking_error_mm),
        (
            "tracking error after settle",
            &summary.tracking_error_after_settle_mm,
        ),
        ("kinematic error T - T_hat", &summary.kinematic_error_mm),
    ];
    for (label, s) in rows {
        row(&format!("{label}: max"), s.max);
        row(&format!("{label}: std"), s.std);
    }
    if with_sensor {
        row(
            "estimation error after settle: max",
            summary.estimation_error_after_settle_mm.max,
        );
        row(
            "estimation error after settle: std",
            summary.estimation_error_after_settle_mm.std,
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
    for f in &figures {
        let _ = write!(
            html,
            "<h2>{}</h2><p>{}</p><img src=\"{}\" alt=\"{}\">",
            esc(&f.title),
            esc(&f.caption),
            f.file_name,
            esc(&f.title)
        );
    }
    html.push_str("<p>Data: <a href=\"timeseries.csv\">timeseries.csv</a>, <a href=\"summary.json\">summary.json</a>.</p></body></html>\n");
    Ok(RunReport { html, figures })
}
