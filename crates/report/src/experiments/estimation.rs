//! The covariance analysis of Sec. 8.3.2 and the sensor-fusion margins of Sec. 8.3.3
//! (Fig. 8.12), from `ultrapose-estimation`.

use rayon::prelude::*;
use ultrapose_estimation::EstimationError;
use ultrapose_estimation::covariance::{
    CovarianceAnalysisConfig, FUSION_MARGIN_STD_M, FixKind, FusionCurve, fusion_curve, optimal,
    suboptimal,
};

use crate::check::{Check, Tolerance};
use crate::error::{ReportError, Result};
use crate::plot::{Panel, Series, render_svg};
use crate::{Figure, Section};

fn es(experiment: &'static str) -> impl Fn(EstimationError) -> ReportError {
    move |source| ReportError::Estimation {
        experiment,
        source: Box::new(source),
    }
}

/// Horizon of the Fig. 8.12 curves, s.
const FUSION_HORIZON_S: f64 = 15.0;

enum Case {
    Suboptimal {
        trajectory: &'static str,
        qa_scale: f64,
        noise_std_m: f64,
    },
    Optimal(&'static str),
}

pub(crate) fn section() -> Result<Section> {
    let e = "covariance analysis";
    // (id, case, what, printed thesis value in mm, asserted within 20 %?)
    let cases: Vec<(&str, Case, &str, f64, bool)> = vec![
        (
            "tc1",
            Case::Suboptimal {
                trajectory: "tc1",
                qa_scale: 1.0,
                noise_std_m: 0.1e-3,
            },
            "TC1 (0.02 Hz)",
            0.11,
            true,
        ),
        (
            "tc2",
            Case::Suboptimal {
                trajectory: "tc2",
                qa_scale: 1.0,
                noise_std_m: 0.1e-3,
            },
            "TC2 (0.004 Hz)",
            0.095,
            true,
        ),
        (
            "tc4",
            Case::Suboptimal {
                trajectory: "tc4",
                qa_scale: 1.0,
                noise_std_m: 0.1e-3,
            },
            "TC4 (0.1 Hz)",
            0.11,
            true,
        ),
        (
            "tc1-qa-10x-larger",
            Case::Suboptimal {
                trajectory: "tc1",
                qa_scale: 10.0,
                noise_std_m: 0.1e-3,
            },
            "TC1, q_a told 10x larger acceleration",
            0.10,
            true,
        ),
        (
            "tc1-noise-0.2mm",
            Case::Suboptimal {
                trajectory: "tc1",
                qa_scale: 1.0,
                noise_std_m: 0.2e-3,
            },
            "TC1, noise STD 0.2 mm",
            0.23,
            true,
        ),
        (
            "tc1-qa-10x-smaller",
            Case::Suboptimal {
                trajectory: "tc1",
                qa_scale: 0.1,
                noise_std_m: 0.1e-3,
            },
            "TC1, q_a told 10x smaller acceleration",
            0.29,
            false,
        ),
        (
            "tc1-optimal",
            Case::Optimal("tc1"),
            "TC1, full-state optimal filter",
            0.067,
            false,
        ),
        (
            "tc2-optimal",
            Case::Optimal("tc2"),
            "TC2, full-state optimal filter",
            0.022,
            false,
        ),
    ];
    let stds: Vec<f64> = cases
        .par_iter()
        .map(|(_, case, _, _, _)| -> Result<f64> {
            Ok(match *case {
                Case::Suboptimal {
                    trajectory,
                    qa_scale,
                    noise_std_m,
                } => {
                    let mut c =
                        CovarianceAnalysisConfig::for_trajectory(trajectory).map_err(es(e))?;
                    c.qa_scale = qa_scale;
                    c.noise_std_m = noise_std_m;
                    suboptimal(&c).map_err(es(e))?.std_m
                }
                Case::Optimal(trajectory) => {
                    let c = CovarianceAnalysisConfig::for_trajectory(trajectory).map_err(es(e))?;
                    optimal(&c).map_err(es(e))?.std_m
                }
            })
        })
        .collect::<Result<_>>()?;
    let mut checks = Vec::new();
    for ((id, _, what, thesis, asserted), std_m) in cases.iter().zip(&stds) {
        let c = Check::new(
            &format!("covariance-{id}"),
            "Sec. 8.3.2",
            &format!("estimation error STD (static sender at the centre, one axis): {what}"),
            &format!("{thesis} mm"),
            Some(*thesis),
            std_m * 1e3,
            "mm",
            if *asserted {
                Tolerance::Relative { fraction: 0.2 }
            } else {
                Tolerance::None
            },
            if *asserted {
                "issue 7: covariance analysis within 20 % of the thesis"
            } else {
                "issue 7: model-sensitive case, reported side by side"
            },
        );
        checks.push(if *asserted {
            c.with_note("q_a treated as a spectral density (m^2/s^3), RMS rule of Sec. 8.3.1.")
        } else {
            c.with_note(
                "The thesis warns these depend strongly on the model (REPRODUCTION.md); our \
                 noise and kinematic-error models follow Sec. 8.3.2's description, whose \
                 details (the white part, q_a's units) it leaves open.",
            )
        });
    }

    // Fig. 8.12: fusion margins.
    let fusion_cases = [
        ("tc1", FixKind::Position, 0.5),
        ("tc1", FixKind::PositionAndVelocity, 2.0),
        ("tc2", FixKind::Position, 2.5),
        ("tc2", FixKind::PositionAndVelocity, 10.0),
    ];
    let curves: Vec<FusionCurve> = fusion_cases
        .par_iter()
        .map(|&(tr, kind, _)| {
            let c = CovarianceAnalysisConfig::for_trajectory(tr).map_err(es("fusion margins"))?;
            fusion_curve(&c, kind, FUSION_MARGIN_STD_M, FUSION_HORIZON_S)
                .map_err(es("fusion margins"))
        })
        .collect::<Result<_>>()?;
    let kind_name = |k: FixKind| match k {
        FixKind::Position => "position fixed (B)",
        FixKind::PositionAndVelocity => "position and velocity fixed (A)",
    };
    let margin = |c: &FusionCurve| c.margin_s.unwrap_or(f64::INFINITY);
    for ((tr, kind, thesis), curve) in fusion_cases.iter().zip(&curves) {
        checks.push(Check::new(
            &format!(
                "fusion-margin-{tr}-{}",
                if *kind == FixKind::Position {
                    "p"
                } else {
                    "pv"
                }
            ),
            "Sec. 8.3.3, Fig. 8.12",
            &format!(
                "time after an exact fix until the error STD exceeds 0.033 mm: {}, {}",
                tr.to_uppercase(),
                kind_name(*kind)
            ),
            &format!("about {thesis} s"),
            Some(*thesis),
            margin(curve),
            "s",
            Tolerance::order_of_magnitude(),
            "issue 7: \"the order of magnitude of Fig. 8.12\" (within a factor sqrt(10))",
        ));
    }
    checks.push(Check::new(
        "fusion-margin-tc2-over-tc1",
        "Sec. 8.3.3, Fig. 8.12",
        "margin TC2 / TC1, position and velocity fixed",
        "about 5x (10 s vs 2 s)",
        Some(5.0),
        margin(&curves[3]) / margin(&curves[1]),
        "x",
        Tolerance::order_of_magnitude(),
        "issue 7: \"the order of magnitude ... TC2 about 5x TC1\" (within a factor sqrt(10))",
    ));

    let mut series: Vec<Series> = fusion_cases
        .iter()
        .zip(&curves)
        .map(|((tr, kind, _), c)| {
            Series::new(
                format!("{}, {}", tr.to_uppercase(), kind_name(*kind)),
                c.time_s
                    .iter()
                    .zip(&c.std_m)
                    .map(|(&t, &s)| (t, s * 1e3))
                    .collect(),
            )
        })
        .collect();
    series.push(Series::new(
        "0.033 mm (0.1 mm at 3 sigma)",
        vec![
            (0.0, FUSION_MARGIN_STD_M * 1e3),
            (FUSION_HORIZON_S, FUSION_MARGIN_STD_M * 1e3),
        ],
    ));
    let file = "fig8_12.svg";
    let panel = Panel::new(
        "Estimation error STD after an exact fix at t = 0",
        "time after the fix (s)",
        "error STD (mm)",
        series,
    )
    .legend(crate::plot::Legend::LowerRight);
    let figure = Figure {
        number: "8.12".into(),
        file_name: file.into(),
        title: "Covariance analysis after an exact fix (TC1, TC2)".into(),
        caption: "One axis, static sender at the circle centre; the filter's gain follows its \
                  own Riccati recursion from the fix on (Sec. 8.3.3)."
            .into(),
        svg: render_svg(file, &[panel], 900, 420)?,
    };
    Ok(Section {
        title: "Estimation: covariance analysis and fusion (Sec. 8.3.2, 8.3.3)".into(),
        checks,
        figures: vec![figure],
        tables: Vec::new(),
        missing: Vec::new(),
    })
}
