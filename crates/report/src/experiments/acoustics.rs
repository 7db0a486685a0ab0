//! The sensor physics of Ch. 4, 5 and the microphone placement of Table 7.1.

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::AcousticsError;
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, LinearAtmosphere};
use ultrapose_acoustics::hardware::{
    CARRIER_FREQUENCY_HZ, Counter, WAVELENGTH_M, doppler_tof_error_s,
    max_unambiguous_pulse_rate_hz, reverberation_error_m, snr_amplitude_from_db,
};
use ultrapose_acoustics::placement::{PlacementOptions, optimize_directions};
use ultrapose_acoustics::tof::{curved_ray_tof_horizontal, inverse_velocity_tof, straight_ray_tof};
use ultrapose_acoustics::transducer::DiskTransducer;

use crate::check::{Check, Tolerance, fmt_num};
use crate::error::{ReportError, Result};
use crate::{Section, Table};

fn ac(experiment: &'static str) -> impl Fn(AcousticsError) -> ReportError {
    move |source| ReportError::Acoustics {
        experiment,
        source: Box::new(source),
    }
}

/// Speed of sound of the simulation atmosphere (n_r = 1/342 s/m, Sec. 8.1), m/s.
const C_SIM_M_PER_S: f64 = 342.0;

/// Error norm of (5.9) against the straight-ray truth for the Fig. 5.8 bad case, with
/// (n_r, n_grad) fitted at S_r (as crates/acoustics/tests/thesis_numbers.rs).
fn fig_5_8_error(m1: Point3<f64>, m2: Point3<f64>) -> Result<f64> {
    let s = Point3::origin();
    let sr = Point3::new(0.0, 0.0, 2.0);
    let atm = LinearAtmosphere {
        reference_m: sr,
        reference_speed_m_per_s: 343.0,
        speed_gradient_per_s: 1.0,
    };
    let mics = [m1, m2];
    let tr: Vec<f64> = mics
        .iter()
        .map(|m| straight_ray_tof(&atm, &sr, m))
        .collect();
    let model = InverseSpeedModel::fit(sr, &mics, &tr).map_err(ac("Fig. 5.8 bad case"))?;
    Ok(mics
        .iter()
        .map(|m| (straight_ray_tof(&atm, &s, m) - inverse_velocity_tof(&model, &s, m)).powi(2))
        .sum::<f64>()
        .sqrt())
}

fn table_7_1(checks: &mut Vec<Check>) -> Result<Table> {
    let opts = PlacementOptions {
        starts: 30,
        ..Default::default()
    };
    let mut rows = Vec::new();
    for (m, printed) in [(3usize, "3.00"), (4, "2.25"), (5, "1.83"), (6, "1.50")] {
        let common_mode = m > 3;
        let p = optimize_directions(m, common_mode, &opts).map_err(ac("Table 7.1"))?;
        checks.push(Check::new(
            &format!("table-7-1-{m}-mics"),
            "Sec. 7.1, Table 7.1",
            &format!(
                "J = trace(P_ss), unit noise, {m} microphones{}",
                if common_mode {
                    ", common-mode insensitive"
                } else {
                    ""
                }
            ),
            printed,
            printed.parse().ok(),
            p.cost,
            "",
            Tolerance::printed_digits(printed),
            "to the printed digits (two decimals)",
        ));
        let free = if common_mode {
            fmt_num(
                optimize_directions(m, false, &opts)
                    .map_err(ac("Table 7.1"))?
                    .cost,
            )
        } else {
            "-".into()
        };
        rows.push(vec![
            m.to_string(),
            printed.to_string(),
            format!("{:.4}", p.cost),
            format!("{:.1e}", p.common_mode_residual()),
            free,
        ]);
    }
    let free5 = optimize_directions(5, false, &opts)
        .map_err(ac("Table 7.1"))?
        .cost;
    checks.push(
        Check::new(
            "table-7-1-5-mics-unconstrained",
            "Sec. 7.1, Table 7.1",
            "J for 5 microphones without the common-mode constraint",
            "1.83 (constrained)",
            Some(1.83),
            free5,
            "",
            Tolerance::AtMost { limit: 1.83 },
            "reported: the unconstrained optimum is lower than the thesis's 1.83 (docs/reproduction.md, placement)",
        )
        .with_note(
            "The tight-frame bound 9/5 = 1.80; the thesis's 1.83 holds with the constraint.",
        ),
    );
    Ok(Table {
        id: "table-7-1".into(),
        caption: "Table 7.1: optimal microphone directions, J = trace(P_ss) for unit noise".into(),
        header: vec![
            "microphones".into(),
            "thesis J".into(),
            "our J".into(),
            "|sum of directions|".into(),
            "our J without the common-mode constraint".into(),
        ],
        rows,
    })
}

pub(crate) fn section() -> Result<Section> {
    let mut checks = Vec::new();
    let table = table_7_1(&mut checks)?;

    // Refraction, Sec. 5.2.2.
    let ray = curved_ray_tof_horizontal(331.6, 1.0, 2.0);
    let atm = LinearAtmosphere {
        reference_m: Point3::origin(),
        reference_speed_m_per_s: 331.6,
        speed_gradient_per_s: 1.0,
    };
    let mic = Point3::new(ray.horizontal_m, 0.0, ray.vertical_m);
    let dt = (ray.tof_s - straight_ray_tof(&atm, &Point3::origin(), &mic)).abs();
    checks.push(
        Check::new(
            "refraction-tof",
            "Sec. 5.2.2",
            "worst-case refraction: |tof' - tof| (c_grad = 1/s, c_s = 331.6 m/s, d = 2 m)",
            "9.1e-9 s",
            Some(9.1),
            dt * 1e9,
            "ns",
            Tolerance::printed_digits("9.1"),
            "to the printed digits",
        )
        .with_note(
            "(5.7) as printed lacks a factor; the solution of (5.6) is used, microphone at \
             the end of the circular ray (docs/reproduction.md).",
        ),
    );
    checks.push(Check::new(
        "refraction-path",
        "Sec. 5.2.2",
        "worst-case refraction: curved minus straight path length",
        "0.003 mm",
        Some(0.003),
        (ray.arc_length_m - 2.0) * 1e3,
        "mm",
        Tolerance::printed_digits("0.003"),
        "to the printed digits",
    ));
    let el = 81.0f64.to_radians();
    let layout_b = fig_5_8_error(
        Point3::new(3.5 * el.sin(), 0.0, 3.5 * el.cos()),
        Point3::new(-3.2 * el.sin(), 0.0, 3.2 * el.cos()),
    )?;
    checks.push(
        Check::new(
            "fig-5-8-bad-case",
            "Sec. 5.2.2, Fig. 5.8",
            "error of (5.9) for the bad case, layout B (ranges 3.5 / 3.2 m, rays 9 deg above horizontal)",
            "4.1e-8 s (0.014 mm)",
            Some(41.0),
            layout_b * 1e9,
            "ns",
            Tolerance::about(),
            "\"about 4.1e-8 s\"; \"about\": +-20 %",
        )
        .with_note(
            "The horizontal layout is not given; we assume 3.5 m and 3.2 m are ranges from S \
             with the rays 9 deg above horizontal (layout B). The 9 deg were chosen to meet \
             the printed value, so this check shows the model can give it, not that it \
             predicts it: the error rises with the elevation (2.3e-8 s at 5 deg, 6.8e-8 s at \
             15 deg, 1.3e-7 s at 30 deg).",
        ),
    );
    let layout_a = fig_5_8_error(Point3::new(1.0, 0.0, 3.5), Point3::new(-1.0, 0.0, 3.2))?;
    checks.push(
        Check::new(
            "fig-5-8-plain-reading",
            "Sec. 5.2.2, Fig. 5.8",
            "error of (5.9) for the bad case, layout A (microphones 3.5 / 3.2 m above S, 1 m to either side)",
            "4.1e-8 s",
            Some(41.0),
            layout_a * 1e9,
            "ns",
            Tolerance::about(),
            "\"about 4.1e-8 s\"; \"about\": +-20 %",
        )
        .deviation(
            "With the microphones at heights 3.5 / 3.2 m no layout gives less than about \
             2.6e-7 s: the error is the curvature of 1/c, n'' = 2 c_grad^2 / c^3, over the \
             2 m the fit extrapolates. The thesis's number is reproduced by layout B only. \
             Both are below the 0.1 mm accuracy of interest, as the thesis concludes.",
        ),
    );

    // Quantization, Sec. 4.3.2.
    let counter = Counter::default();
    let q_s = counter.max_quantization_error_s();
    checks.push(Check::new(
        "quantization-time",
        "Sec. 4.3.2",
        "10 MHz counter after the half-period correction: max quantization error",
        "+-0.05 us",
        Some(0.05),
        q_s * 1e6,
        "us",
        Tolerance::printed_digits("0.05"),
        "to the printed digits",
    ));
    checks.push(Check::new(
        "quantization-distance",
        "Sec. 4.3.2",
        "the same as a distance at c = 342 m/s (Sec. 8.1)",
        "ca. +-0.018 mm",
        Some(0.018),
        q_s * C_SIM_M_PER_S * 1e3,
        "mm",
        Tolerance::about(),
        "\"ca.\": +-20 %",
    ));
    let rate = max_unambiguous_pulse_rate_hz(2.0, 343.0).map_err(ac("pulse rate"))?;
    checks.push(Check::new(
        "pulse-rate-limit",
        "Sec. 4.3.1",
        "pulse-rate ambiguity limit for a 2 m range (c = 343 m/s)",
        "ca. 170 Hz",
        Some(170.0),
        rate,
        "Hz",
        Tolerance::about(),
        "\"ca.\": +-20 %",
    ));

    // Reverberation, Sec. 5.2.4, (5.10).
    for (id, db, thesis, value, unit_scale, unit) in [
        (
            "reverberation-26db",
            Some(26.0),
            "about 67 um",
            67.0,
            1e6,
            "um",
        ),
        ("reverberation-6db", Some(6.0), "0.62 mm", 0.62, 1e3, "mm"),
        ("reverberation-snr-1", None, "ca. 1 mm", 1.0, 1e3, "mm"),
    ] {
        let snr = db.map_or(1.0, snr_amplitude_from_db);
        let e = reverberation_error_m(snr, WAVELENGTH_M).map_err(ac("reverberation"))?;
        checks.push(
            Check::new(
                id,
                "Sec. 5.2.4, (5.10)",
                &format!(
                    "reverberation bound (lambda / 2 pi) atan(1/SNR) at {}",
                    db.map_or("SNR = 1".to_string(), |d| format!("{d} dB"))
                ),
                thesis,
                Some(value),
                e * unit_scale,
                unit,
                Tolerance::about(),
                "\"about\": +-20 %",
            )
            .with_note("SNR read as an amplitude ratio, lambda = 8.5 mm (docs/reproduction.md)."),
        );
    }
    let seven = DiskTransducer::with_diameter(7e-3);
    let level = seven
        .relative_level_db(0.3, 90f64.to_radians())
        .map_err(ac("radiation pattern"))?;
    checks.push(
        Check::new(
            "misalignment-90deg-level",
            "Sec. 5.2.4, Table 5.1",
            "level drop at 90 deg misalignment (7 mm disk, 0.3 m)",
            "about 14 dB (measured)",
            Some(14.0),
            -level,
            "dB",
            Tolerance::about(),
            "\"about\": +-20 %",
        )
        .deviation(
            "Our model is a uniform piston (far field 2 J1(ka)/ka, ka = 2.59): 8.7 dB down at \
             90 deg; the real transducer of Table 5.1 is more directive than a uniform 7 mm \
             piston.",
        ),
    );

    // Doppler, Sec. 5.2.5.
    let e = Vector3::x();
    let doppler = doppler_tof_error_s(
        5.0,
        CARRIER_FREQUENCY_HZ,
        &(e * 0.34),
        &Vector3::zeros(),
        &e,
        340.0,
    )
    .map_err(ac("Doppler"))?;
    checks.push(
        Check::new(
            "doppler",
            "Sec. 5.2.5",
            "Doppler TOA error, 0.34 m/s toward the microphone, TOA at the 5th period",
            "about 0.043 mm",
            Some(0.043),
            doppler.abs() * 340.0 * 1e3,
            "mm",
            Tolerance::about(),
            "\"about 0.043 mm\"; \"about\": +-20 %",
        )
        .with_note("k = 5: the printed \"k=8\" is a slip (docs/reproduction.md)."),
    );

    // Misalignment shift, Sec. 4.4.2.
    let piston_note = "Uniform-piston Rayleigh integral with damping; the thesis does not give \
                       its integral, its wavelength beyond two digits or its disk model. G is \
                       very sensitive to the diameter (an 8 mm disk gives 0.039 mm).";
    let v7 = seven
        .misalignment_variation_m(0.2, 90f64.to_radians(), 18)
        .map_err(ac("misalignment"))?;
    checks.push(
        Check::new(
            "misalignment-7mm",
            "Sec. 4.4.2, Fig. 4.4",
            "variation of the phase shift G over 0-90 deg, 7 mm disk at 20 cm",
            "0.037 mm",
            Some(0.037),
            v7 * 1e3,
            "mm",
            Tolerance::about(),
            "\"about 0.037 mm\"; \"about\": +-20 %",
        )
        .deviation(piston_note),
    );
    let v10 = DiskTransducer::with_diameter(10e-3)
        .misalignment_variation_m(0.2, 90f64.to_radians(), 18)
        .map_err(ac("misalignment"))?;
    checks.push(
        Check::new(
            "misalignment-10mm",
            "Sec. 4.4.2",
            "variation of G over 0-90 deg, 10 mm disk at 20 cm",
            "0.2 mm",
            Some(0.2),
            v10 * 1e3,
            "mm",
            Tolerance::about(),
            "\"about 0.2 mm\"; \"about\": +-20 %",
        )
        .deviation(piston_note),
    );

    Ok(Section {
        title: "Sensor physics and microphone placement (Ch. 4, 5, Sec. 7.1)".into(),
        checks,
        figures: Vec::new(),
        tables: vec![table],
        missing: Vec::new(),
    })
}
