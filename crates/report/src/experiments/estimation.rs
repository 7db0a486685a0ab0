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
                "\"about\": within 20 % of the thesis (docs/reproduction.md, intervals)"
            } else {
                "model-sensitive (the thesis says so): reported side by side"
            },
        );
        checks.push(if *asserted {
            c.with_note("q_a treated as a spectral density (m^2/s^3), RMS rule of Sec. 8.3.1.")
        } else {
            c.with_note(
                "The thesis warns these depend strongly on the model (docs/reproduction.md); our \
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
            "the order of magnitude of Fig. 8.12: within a factor sqrt(10) (docs/reproduction.md, intervals)",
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
        "TC2 about 5x TC1, to the order of magnitude: within a factor sqrt(10) (docs/reproduction.md, intervals)",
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
        // 640 px: Figs. 8.11 and 8.12 go side by side on the page.
        svg: render_svg(file, &[panel], 640, 420)?,
    };
    let (bode, bode_checks) = fig_8_11()?;
    checks.extend(bode_checks);
    Ok(Section {
        title: "Estimation: covariance analysis and fusion (Sec. 8.3.2, 8.3.3)".into(),
        checks,
        figures: vec![bode, figure],
        tables: Vec::new(),
        missing: Vec::new(),
    })
}

/// Fig. 8.11, "a Bode sketch of the noise, the kinematic error and the Kalman filter":
/// computed rather than sketched, each curve normalized (the thesis: "not to scale"). The
/// noise is the 3rd-order time model's amplitude response; the kinematic error the covariance
/// analysis's model (a 30 dB resonance of the acceleration at f_s, integrated twice); the
/// filter the steady-state double-integrator EKF's response from measurement to estimate,
/// `H (zI - (I - K H) F)^-1 K z` at `z = exp(j 2 pi f Ts)`, with the RMS-rule `q_a`.
fn fig_8_11() -> Result<(Figure, Vec<Check>)> {
    use nalgebra::{Complex, Matrix2, Vector2};
    let e = "Fig. 8.11";
    // 1e-4 Hz to the 25 Hz Nyquist frequency of the 50 Hz filter.
    let freqs: Vec<f64> = (0..=216)
        .map(|i| 10f64.powf(-4.0 + i as f64 / 40.0))
        .collect();
    let db = |v: f64| 20.0 * v.log10();
    let tc1 = CovarianceAnalysisConfig::for_trajectory("tc1").map_err(es(e))?;
    let noise = &tc1.time_model;
    let h0 = noise.frequency_response(0.0).norm();
    let noise_db: Vec<f64> = freqs
        .iter()
        .map(|&f| db(noise.frequency_response(f).norm() / h0))
        .collect();
    // -3 dB bandwidth of the noise amplitude.
    let f_n = freqs
        .iter()
        .zip(&noise_db)
        .find(|(_, d)| **d < -3.0103)
        .map_or(f64::NAN, |(f, _)| *f);
    let filter_db = |c: &CovarianceAnalysisConfig| -> Result<(Vec<f64>, f64)> {
        let sub = suboptimal(c).map_err(es(e))?;
        let ts = c.sample_period_s;
        let k = Vector2::new(sub.gain[0], sub.gain[1]);
        let f = Matrix2::new(1.0, ts, 0.0, 1.0);
        let a = (Matrix2::identity() - k * nalgebra::RowVector2::new(1.0, 0.0)) * f;
        let resp: Vec<f64> = freqs
            .iter()
            .map(|&fr| {
                let z = Complex::from_polar(1.0, std::f64::consts::TAU * fr * ts);
                let m = nalgebra::Matrix2::<Complex<f64>>::new(
                    z - a[(0, 0)],
                    -Complex::from(a[(0, 1)]),
                    -Complex::from(a[(1, 0)]),
                    z - a[(1, 1)],
                );
                let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
                // First row of the inverse times K z.
                let row = [m[(1, 1)] / det, -m[(0, 1)] / det];
                let t = (row[0] * k[0] + row[1] * k[1]) * z;
                db(t.norm())
            })
            .collect();
        let bw = freqs
            .iter()
            .zip(&resp)
            .find(|(_, d)| **d < -3.0103)
            .map_or(f64::NAN, |(f, _)| *f);
        Ok((resp, bw))
    };
    let (kf1, f_f1) = filter_db(&tc1)?;
    let tc2 = CovarianceAnalysisConfig::for_trajectory("tc2").map_err(es(e))?;
    let (kf2, f_f2) = filter_db(&tc2)?;
    // Kinematic error: |A(j w)| / w^2 with A = w_s^2 / (s^2 + 2 zeta w_s s + w_s^2).
    let kin_db = |c: &CovarianceAnalysisConfig| -> Vec<f64> {
        let ws = std::f64::consts::TAU * c.trajectory_frequency_hz;
        let zeta = c.damping_ratio();
        let mag = |f: f64| {
            let w = std::f64::consts::TAU * f;
            let den = Complex::new(ws * ws - w * w, 2.0 * zeta * ws * w).norm();
            ws * ws / den / (w * w)
        };
        let peak = mag(c.trajectory_frequency_hz);
        freqs.iter().map(|&f| db(mag(f) / peak)).collect()
    };
    let pts = |v: &[f64]| -> Vec<(f64, f64)> {
        freqs
            .iter()
            .zip(v)
            .filter(|(_, d)| d.is_finite() && **d > -80.0)
            .map(|(f, d)| (f.log10(), *d))
            .collect()
    };
    let panel = Panel::new(
        "Noise, kinematic error and Kalman filter (each normalized)",
        "log10 of frequency (Hz)",
        "magnitude (dB)",
        vec![
            Series::new("measurement noise (3rd-order model)", pts(&noise_db)),
            Series::new("kinematic error, TC1 (f_s = 0.02 Hz)", pts(&kin_db(&tc1))),
            Series::new("Kalman filter, TC1", pts(&kf1)),
            Series::new("kinematic error, TC2 (f_s = 0.004 Hz)", pts(&kin_db(&tc2))),
            Series::new("Kalman filter, TC2", pts(&kf2)),
        ],
    )
    .legend(crate::plot::Legend::LowerLeft);
    let file = "fig8_11.svg";
    let figure = Figure {
        number: "8.11".into(),
        file_name: file.into(),
        title: "Bode plot of the noise, the kinematic error and the Kalman filter".into(),
        caption: "Computed version of the thesis's sketch (Sec. 8.3.2): each curve normalized \
                  to 0 dB (the noise and the filter at zero frequency, the kinematic error at \
                  its resonance f_s). The filter of the RMS rule opens beyond f_s, so it passes \
                  the noise below about 0.03 Hz."
            .into(),
        // 640 px: Figs. 8.11 and 8.12 go side by side on the page.
        svg: render_svg(file, &[panel], 640, 420)?,
    };
    let checks = vec![
        Check::new(
            "fig-8-11-noise-bandwidth",
            "Sec. 8.3.2, Fig. 8.11",
            "-3 dB bandwidth f_n of the measurement noise (3rd-order model)",
            "f_n ~ 0.03 Hz",
            Some(0.03),
            f_n,
            "Hz",
            Tolerance::about(),
            "\"~\": +-20 %",
        )
        .deviation(
            "The thesis's 0.03 Hz is the real part of the model's dominant pole pair \
             (-0.03 +- j0.031 Hz, Fig. 6.5); the -3 dB bandwidth of the amplitude response, \
             widened by the zero at -0.081 Hz, is 0.053 Hz. Either way the noise bandwidth \
             lies only 1.5-2.7x above TC1's 0.02 Hz, the point of Sec. 8.3.2.",
        ),
        Check::new(
            "fig-8-11-filter-opens-beyond-fs-tc1",
            "Sec. 8.3.2, Fig. 8.11",
            "TC1: -3 dB bandwidth f_f of the EKF over the trajectory frequency f_s = 0.02 Hz",
            "f_f > f_s (telling the filter a tenth of the acceleration forces f_f below f_s)",
            None,
            f_f1 / 0.02,
            "x",
            Tolerance::AtLeast { limit: 1.0 },
            "the thesis's reading of the RMS rule: the filter is opened beyond f_s",
        ),
        Check::new(
            "fig-8-11-filter-opens-beyond-fs-tc2",
            "Sec. 8.3.2, Fig. 8.11",
            "TC2: f_f over f_s = 0.004 Hz",
            "f_f > f_s",
            None,
            f_f2 / 0.004,
            "x",
            Tolerance::AtLeast { limit: 1.0 },
            "as for TC1",
        ),
    ];
    Ok((figure, checks))
}
