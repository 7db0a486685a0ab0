//! The turbulence model of Ch. 6: the curves of Figs. 6.7-6.13, the closed forms (6.13),
//! (6.14) against the quadrature of (6.10), and the time model of Sec. 6.2.1.

use nalgebra::Vector3;
use nalgebra::{Complex, Point3};
use ultrapose_turbulence::TurbulenceError;
use ultrapose_turbulence::compensation::compensation;
use ultrapose_turbulence::curves::thesis_figures;
use ultrapose_turbulence::space::{
    DEFAULT_REL_TOL, Ray, SpaceKernel, correlation, correlation_collinear_closed,
    covariance_collinear_closed, p_ii, variance_exponential_closed, variance_gaussian_closed,
};
use ultrapose_turbulence::time::{GaussMarkov, THESIS_POLES_HZ};

use crate::check::{Check, Tolerance};
use crate::error::{ReportError, Result};
use crate::plot::{Legend, Panel, Series, render_svg};
use crate::{Figure, Section};

fn tu(experiment: &'static str) -> impl Fn(TurbulenceError) -> ReportError {
    move |source| ReportError::Turbulence {
        experiment,
        source: Box::new(source),
    }
}

fn ray(d: f64) -> Ray {
    Ray::new(Point3::origin(), Point3::new(d, 0.0, 0.0))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn closed_form_checks(checks: &mut Vec<Check>) -> Result<()> {
    let e = "closed forms vs quadrature";
    let distances: Vec<f64> = (0..19).map(|i| 0.2 + 0.1 * i as f64).collect();
    let mut var_exp: f64 = 0.0;
    let mut var_gauss: f64 = 0.0;
    let mut cov: f64 = 0.0;
    let mut corr: f64 = 0.0;
    for d1 in [0.24, 0.38, 0.6, 0.9] {
        let ke = SpaceKernel::exponential(d1).map_err(tu(e))?;
        let kg = SpaceKernel::gaussian(d1).map_err(tu(e))?;
        for &d in &distances {
            let r = ray(d);
            var_exp = var_exp.max(rel(p_ii(&ke, &r, &r), variance_exponential_closed(d, d1)));
            var_gauss = var_gauss.max(rel(p_ii(&kg, &r, &r), variance_gaussian_closed(d, d1)));
        }
        for di in [0.3, 0.65, 1.0] {
            for gamma in [1.0, 1.5, 2.0, 3.0, 4.5, 6.0] {
                let (a, b) = (ray(di), ray(gamma * di));
                cov = cov.max(rel(
                    p_ii(&ke, &a, &b),
                    covariance_collinear_closed(di, gamma, d1),
                ));
                corr = corr.max(
                    (correlation(&ke, &a, &b) - correlation_collinear_closed(di, gamma, d1)).abs(),
                );
            }
        }
    }
    let reason = "the quadrature's requested relative accuracy (1e-10) on each of the two \
                  estimates compared: 2e-10";
    let limit = 2.0 * DEFAULT_REL_TOL;
    let grid = "D = 0.24-0.9 m, d = 0.2-2 m";
    checks.push(Check::new(
        "eq-6-13-exponential",
        "Sec. 6.2.2, eq. (6.13)",
        &format!("max relative difference, closed-form variance (exponential kernel) vs quadrature of (6.10), {grid}"),
        "exact (closed form)",
        Some(0.0),
        var_exp,
        "",
        Tolerance::AtMost { limit },
        reason,
    ));
    checks.push(Check::new(
        "eq-6-13-gaussian",
        "Sec. 6.2.2, App. A",
        &format!(
            "max relative difference, closed-form variance (gaussian kernel) vs quadrature, {grid}"
        ),
        "exact (closed form)",
        Some(0.0),
        var_gauss,
        "",
        Tolerance::AtMost { limit },
        reason,
    ));
    checks.push(
        Check::new(
            "eq-6-14-covariance",
            "Sec. 6.2.2, eq. (6.14), App. A",
            "max relative difference, collinear-ray covariance closed form vs quadrature (d_i = 0.3-1 m, gamma = 1-6)",
            "exact (closed form)",
            Some(0.0),
            cov,
            "",
            Tolerance::AtMost { limit },
            reason,
        )
        .with_note(
            "The printed (6.14) and App. A's F0 carry a sign slip: exp(-(gamma - 1) d_i / D1) \
             is subtracted, not added; the quadrature confirms the corrected form \
             (docs/reproduction.md).",
        ),
    );
    checks.push(Check::new(
        "eq-6-14-correlation",
        "Sec. 6.2.2, eq. (6.14)",
        "max absolute difference, collinear-ray correlation closed form vs quadrature",
        "exact (closed form)",
        Some(0.0),
        corr,
        "",
        Tolerance::AtMost { limit },
        "a ratio of two estimates each within 1e-10 relative: 2e-10",
    ));
    Ok(())
}

fn time_model_checks(checks: &mut Vec<Check>) -> Result<()> {
    let m = GaussMarkov::thesis_third_order(1.0).map_err(tu("time model"))?;
    // The poles of the realized state-space model, from its A matrix, in Hz.
    let poles: Vec<Complex<f64>> = ultrapose_lti::eigenvalues(m.a())
        .map_err(|e| ReportError::Computation {
            experiment: "time model",
            message: format!("eigenvalues of the realized A: {e}"),
        })?
        .iter()
        .map(|p| p / std::f64::consts::TAU)
        .collect();
    for (i, &(re, im)) in THESIS_POLES_HZ.iter().enumerate() {
        if im < 0.0 {
            continue; // the conjugate is the same statement
        }
        let want = Complex::new(re, im);
        let dist = poles
            .iter()
            .map(|p| (p - want).norm())
            .fold(f64::INFINITY, f64::min);
        let printed = if im > 0.0 {
            format!("{re} +- j{im} Hz")
        } else {
            format!("{re} Hz")
        };
        let half_ulp = if re.abs() < 0.1 { 0.0005 } else { 0.005 };
        checks.push(Check::new(
            &format!("time-model-pole-{i}"),
            "Sec. 6.2.1, Sec. 8.1.3",
            "3rd-order noise model: distance of the nearest eigenvalue of A / 2 pi to the printed pole",
            &printed,
            Some(0.0),
            dist,
            "Hz",
            Tolerance::AtMost { limit: half_ulp },
            "to the printed digits: half a unit in the last digit",
        ));
    }
    let f3 = m.half_power_frequency_hz();
    checks.push(
        Check::new(
            "time-model-bandwidth",
            "Sec. 6.2.1",
            "half-power frequency of the 3rd-order noise model",
            "ca 0.03-0.05 Hz",
            None,
            f3,
            "Hz",
            Tolerance::Within {
                low: 0.03,
                high: 0.05,
            },
            "the thesis's interval",
        )
        .with_note("The poles and zeros are read in Hz; read as rad/s the bandwidth misses the stated band."),
    );
    Ok(())
}

/// Sec. 7.2.4: the reference-sender compensation numbers.
fn compensation_checks(checks: &mut Vec<Check>) -> Result<()> {
    let e = "compensation (Sec. 7.2.4)";
    // Both senders 1 m from the microphone, separated transversally; the large-room kernel
    // the thesis plots (gaussian D2 = 0.38 m, Figs. 6.7, 6.9).
    let mic = Point3::new(1.0, 0.0, 0.0);
    let k = SpaceKernel::gaussian(0.38).map_err(tu(e))?;
    let pair = |sep: f64| {
        let dir = Vector3::y() * (sep / 2.0);
        compensation(
            &k,
            &(Point3::origin() + dir),
            &[Point3::origin() - dir],
            &mic,
        )
        .map_err(tu(e))
    };
    let c24 = pair(0.24)?;
    let c20 = pair(0.20)?;
    checks.push(Check::new(
        "compensation-56-percent",
        "Sec. 7.2.4",
        "reduction of the maximum error by compensation with C_r = 0.9: 1 - sqrt(1 - C_r^2)",
        "56 %",
        Some(56.0),
        100.0 * (1.0 - (1.0 - 0.9f64.powi(2)).sqrt()),
        "%",
        Tolerance::printed_digits("56"),
        "to the printed digits",
    ));
    checks.push(Check::new(
        "compensation-correlation-at-b",
        "Sec. 7.2.4",
        "correlation C_r of two rays 24 cm apart (the correlation distance b), 1 m to the microphone, gaussian D2 = 0.38 m",
        "about 0.9",
        Some(0.9),
        c24.correlation,
        "",
        Tolerance::about(),
        "\"about\": +-20 %",
    ));
    checks.push(Check::new(
        "compensation-20cm",
        "Sec. 7.2.4",
        "+-0.5 mm noise after compensation by a reference 20 cm away (gaussian D2 = 0.38 m)",
        "ca. +-0.2 mm",
        Some(0.2),
        0.5 * c20.residual_std_ratio,
        "mm",
        Tolerance::about(),
        "\"ca.\": +-20 %",
    ));
    Ok(())
}

fn figure_meta(
    fig: &str,
) -> (
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    Legend,
) {
    match fig {
        "6.7" => (
            "STD vs distance, large room",
            "distance (m)",
            "STD / STD at 0.3 m",
            "fig6_7.svg",
            Legend::UpperLeft,
        ),
        "6.8" => (
            "STD vs distance, small room",
            "distance (m)",
            "STD / STD at 0.3 m",
            "fig6_8.svg",
            Legend::UpperLeft,
        ),
        "6.9" => (
            "Correlation vs distance ratio, large room",
            "distance ratio gamma",
            "correlation",
            "fig6_9.svg",
            Legend::LowerLeft,
        ),
        "6.10" => (
            "Correlation vs distance ratio, small room",
            "distance ratio gamma",
            "correlation",
            "fig6_10.svg",
            Legend::LowerLeft,
        ),
        "6.12" => (
            "Correlation vs angle, large room",
            "angle between the rays (deg)",
            "correlation",
            "fig6_12.svg",
            Legend::LowerLeft,
        ),
        _ => (
            "Correlation vs angle, small room",
            "angle between the rays (deg)",
            "correlation",
            "fig6_13.svg",
            Legend::LowerLeft,
        ),
    }
}

pub(crate) fn section() -> Result<Section> {
    let mut checks = Vec::new();
    closed_form_checks(&mut checks)?;
    time_model_checks(&mut checks)?;
    compensation_checks(&mut checks)?;
    let all = thesis_figures().map_err(tu("Ch. 6 curves"))?;
    let mut figures = Vec::new();
    for fig in ["6.7", "6.8", "6.9", "6.10", "6.12", "6.13"] {
        let (title, x, y, file, legend) = figure_meta(fig);
        let series: Vec<Series> = all
            .iter()
            .filter(|s| s.figure == fig)
            .map(|s| Series::new(s.label.clone(), s.points.clone()))
            .collect();
        let panel = Panel::new(&format!("Fig. {fig}: {title}"), x, y, series).legend(legend);
        figures.push(Figure {
            number: fig.into(),
            file_name: file.into(),
            title: title.into(),
            caption: "Model curves from the quadrature of (6.10) with the thesis's fitted \
                      correlation distances (large room: gaussian D2 = 0.38 m, exponential \
                      D1 = 0.24 m; small room: D1 = D2 = 0.9 m). The thesis's measured points \
                      are not reproduced (no data)."
                .into(),
            // 640 px: the large- and small-room figures go side by side on the page.
            svg: render_svg(file, &[panel], 640, 420)?,
        });
    }
    Ok(Section {
        title: "Turbulence model (Ch. 6)".into(),
        checks,
        figures,
        tables: Vec::new(),
        missing: vec![crate::Missing::new(
            "Fig. 6.11: the transversal experiment's setup (microphones on a circle around the sender)",
            "Sec. 6.2.2",
            "a drawing, no data: its geometry (1 m and 1.40 m to the sender, neighbours 30 cm \
             apart) is what Figs. 6.12 and 6.13 are computed for",
        )],
    })
}
