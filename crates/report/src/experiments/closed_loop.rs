//! The noise-free closed-loop experiments of thesis Sec. 8.2 (Figs. 8.1-8.5) with the ideal
//! measurement, run in parallel.

use rayon::prelude::*;
use ultrapose_sim::{IdealMeasurement, PRESETS, RunOutput, Scenario, Simulation, preset};

use crate::check::{Check, ORDER_OF_MAGNITUDE, Tolerance};
use crate::error::{ReportError, Result};
use crate::experiments::complete_system::noise_free_ekf_run;
use crate::plot::{Legend, Panel, Series, render_svg};
use crate::{Figure, Section};

/// The runs: (key, preset, nominal plant and kinematics instead of the preset's).
const RUNS: [(&str, &str, bool); 11] = [
    ("ts1-nominal", "ts1-nominal", false),
    ("ts1", "ts1", false),
    ("ts1-compensated-nominal", "ts1-compensated", true),
    ("ts1-compensated", "ts1-compensated", false),
    ("tc1-nominal", "tc1-kp1", true),
    ("tc1-kp1", "tc1-kp1", false),
    ("tc3-nominal", "tc3-kp2", true),
    ("tc3-kp2", "tc3-kp2", false),
    ("tc4-nominal", "tc4-kp2", true),
    ("tc4-kp2", "tc4-kp2", false),
    ("tc1-kp1-uncompensated", "tc1-kp1-uncompensated", false),
];

struct Run {
    key: &'static str,
    out: RunOutput,
    sample_period_s: f64,
    step_time_s: f64,
}

/// The preset `name`, or its `-dynamics` successor (the uncompensated presets were renamed
/// `...-uncompensated-dynamics` to tell them from the noise-compensation presets).
fn preset_name(name: &str) -> String {
    let renamed = format!("{name}-dynamics");
    if name.ends_with("-uncompensated") && PRESETS.iter().any(|(n, _)| *n == renamed) {
        renamed
    } else {
        name.to_string()
    }
}

fn scenario(name: &str, nominal: bool) -> Result<Scenario> {
    let name = preset_name(name);
    let name = name.as_str();
    let mut s = preset(name).map_err(|source| ReportError::Simulation {
        experiment: name.into(),
        source: Box::new(source),
    })?;
    if nominal {
        s.uncertainty = None;
        s.truth = s.nominal.clone();
    }
    Ok(s)
}

fn run_all() -> Result<Vec<Run>> {
    RUNS.par_iter()
        .map(|&(key, name, nominal)| {
            let s = scenario(name, nominal)?;
            let step_time_s = s.trajectory.settle_time_s();
            let sim = Simulation::new(s).map_err(|source| ReportError::Simulation {
                experiment: key.into(),
                source: Box::new(source),
            })?;
            let out = sim
                .run(&mut IdealMeasurement)
                .map_err(|source| ReportError::Simulation {
                    experiment: key.into(),
                    source: Box::new(source),
                })?;
            Ok(Run {
                key,
                out,
                sample_period_s: 1.0 / sim.design().params.sample_rate_hz,
                step_time_s,
            })
        })
        .collect()
}

fn get<'a>(runs: &'a [Run], key: &str) -> &'a Run {
    runs.iter()
        .find(|r| r.key == key)
        .expect("every key of RUNS is run")
}

/// Component `axis` of `y_c` (mm) over time.
fn position_mm(run: &Run, axis: usize) -> Vec<(f64, f64)> {
    let s = &run.out.series;
    s.time_s
        .iter()
        .zip(&s.actual_m)
        .map(|(&t, p)| (t, p[axis] * 1e3))
        .collect()
}

fn desired_mm(run: &Run, axis: usize) -> Vec<(f64, f64)> {
    let s = &run.out.series;
    s.time_s
        .iter()
        .zip(&s.desired_m)
        .map(|(&t, p)| (t, p[axis] * 1e3))
        .collect()
}

/// Control error `e = y_d - y_c` component `axis` (mm) over time.
fn error_mm(run: &Run, axis: usize) -> Vec<(f64, f64)> {
    error_series(&run.out, axis)
}

fn error_series(out: &RunOutput, axis: usize) -> Vec<(f64, f64)> {
    let s = &out.series;
    s.time_s
        .iter()
        .zip(s.desired_m.iter().zip(&s.actual_m))
        .map(|(&t, (d, a))| (t, (d[axis] - a[axis]) * 1e3))
        .collect()
}

fn step_figure(
    number: &str,
    file: &str,
    title: &str,
    nominal: &Run,
    uncertain: &Run,
) -> Result<Figure> {
    let axes = [("z", 2), ("x", 0), ("y", 1)];
    let panels: Vec<Panel> = axes
        .iter()
        .map(|&(name, i)| {
            // The same colours in every panel: desired, nominal, with uncertainties.
            let series = vec![
                Series::new("desired y_d", desired_mm(nominal, i)),
                Series::new("nominal plant and kinematics", position_mm(nominal, i)),
                Series::new("with U1 (g = 0) and KP1", position_mm(uncertain, i)),
            ];
            Panel::new(
                &format!("{name}-component of y_c"),
                "time (s)",
                &format!("{name} (mm)"),
                series,
            )
            .legend(if i == 2 {
                Legend::LowerRight
            } else {
                Legend::UpperRight
            })
        })
        .collect();
    Ok(Figure {
        number: number.into(),
        file_name: file.into(),
        title: title.into(),
        caption: "TS1: 20 cm step in z at t = 0.4 s from (400, 149, 0) mm; ideal measurement. \
                  Upper: z (the thesis's curves B and C), middle: x (its arc), lower: y."
            .into(),
        svg: render_svg(file, &panels, 900, 300)?,
    })
}

fn circle_figure(
    number: &str,
    name: &str,
    kp: &str,
    nominal: &Run,
    with_kp: &Run,
    with_ekf: &RunOutput,
) -> Result<Figure> {
    let file = format!("fig{}.svg", number.replace('.', "_"));
    // The EKF presets may run longer than the ideal-measurement ones: same time axis.
    let t_end = with_kp.out.series.time_s.last().copied().unwrap_or(0.0);
    let panels: Vec<Panel> = [("y", 1), ("z", 2)]
        .iter()
        .map(|&(axis, i)| {
            Panel::new(
                &format!("{axis}-component of the control error e = y_d - y_c"),
                "time (s)",
                &format!("e_{axis} (mm)"),
                vec![
                    Series::new("A: nominal kinematics", error_mm(nominal, i)),
                    Series::new(format!("B: with {kp}"), error_mm(with_kp, i)),
                    Series::new(
                        format!("C: with {kp}, U1 and the EKF in the loop (noise-free)"),
                        error_series(with_ekf, i)
                            .into_iter()
                            .filter(|p| p.0 <= t_end + 1e-9)
                            .collect(),
                    ),
                ],
            )
        })
        .collect();
    Ok(Figure {
        number: number.into(),
        file_name: file.clone(),
        title: format!("Control performance for {name}-{kp}"),
        caption: format!(
            "{name} with compensated inner dynamics, no prefilter. A, B: ideal measurement; \
             C: the loop closed through the ultrasound sensor and the EKF with the NC1 EKF \
             parameters but the measurement noise neglected, as in Sec. 8.2."
        ),
        svg: render_svg(&file, &panels, 900, 320)?,
    })
}

/// Runs the experiments and builds the section.
pub(crate) fn section() -> Result<Section> {
    let (runs, ekf) = rayon::join(run_all, || {
        ["tc1-kp1-nc1", "tc3-kp2-nc1", "tc4-kp2-nc1"]
            .par_iter()
            .map(|p| noise_free_ekf_run(p))
            .collect::<Result<Vec<RunOutput>>>()
    });
    let (runs, ekf) = (runs?, ekf?);
    let mut checks = Vec::new();

    // TS1, Fig. 8.1 curve B: no overshoot, one sample delay.
    let nominal = get(&runs, "ts1-nominal");
    let s = &nominal.out.series;
    let target_z = s.desired_m.last().map_or(0.0, |p| p[2]);
    let overshoot_mm = s
        .actual_m
        .iter()
        .map(|p| (p[2] - target_z) * 1e3)
        .fold(f64::NEG_INFINITY, f64::max)
        .max(0.0);
    checks.push(Check::new(
        "ts1-no-overshoot",
        "Sec. 8.2.1, Fig. 8.1 (curve B)",
        "TS1 nominal z step: overshoot above the 200 mm target",
        "no overshoot (critically damped)",
        Some(0.0),
        overshoot_mm,
        "mm",
        Tolerance::AtMost { limit: 1e-6 },
        "\"no-overshoot\": zero up to floating-point rounding of the 0.2 m step (1e-9 m)",
    ));
    let first_move = s
        .time_s
        .iter()
        .zip(&s.actual_m)
        .find(|(t, p)| **t >= nominal.step_time_s && (p[2] - s.actual_m[0][2]).abs() > 1e-9)
        .map_or(f64::NAN, |(t, _)| *t);
    let delay_samples = ((first_move - nominal.step_time_s) / nominal.sample_period_s).floor();
    checks.push(Check::new(
        "ts1-one-sample-delay",
        "Sec. 8.2.1, Fig. 8.1 (curve B)",
        "TS1 nominal: whole controller samples (20 ms) between the step and the first motion",
        "one sample delay",
        Some(1.0),
        delay_samples,
        "samples",
        Tolerance::Absolute { value: 0.0 },
        "an integer count",
    ));
    let arc = nominal.out.summary.tracking_error_mm.max[0];
    checks.push(
        Check::new(
            "ts1-arc",
            "Sec. 8.2.1, Fig. 8.1 (curve A)",
            "TS1 nominal: max x deviation from 400 mm (the arc)",
            "about 12 cm (read: 12 mm)",
            Some(12.0),
            arc,
            "mm",
            Tolerance::Within {
                low: 10.0 / ORDER_OF_MAGNITUDE,
                high: 10.0 * ORDER_OF_MAGNITUDE,
            },
            "12 mm read as \"of the order of 10 mm\": within a factor sqrt(10) of 10 mm (docs/reproduction.md, closed loop)",
        )
        .with_note(
            "The thesis prints \"a maximum of about 12 cm\"; its own design on this geometry \
             gives an arc of about a centimetre, so we read it as 12 mm (docs/reproduction.md).",
        ),
    );
    let comp = get(&runs, "ts1-compensated-nominal")
        .out
        .summary
        .tracking_error_mm
        .max[0];
    checks.push(Check::new(
        "ts1-compensation-reduction",
        "Sec. 8.2.1, Fig. 8.2 vs 8.1",
        "TS1 nominal: x arc without / with inner-dynamics compensation and prefilter",
        "a large reduction of its nominal error",
        None,
        arc / comp,
        "x",
        Tolerance::AtLeast { limit: 10.0 },
        "\"reduced strongly\": with compensation and prefilter the x deviation at least 10x smaller (docs/reproduction.md, intervals)",
    ));
    let with_u1 = get(&runs, "ts1").out.summary.tracking_error_mm.max[0];
    let with_u1_comp = get(&runs, "ts1-compensated")
        .out
        .summary
        .tracking_error_mm
        .max[0];
    checks.push(Check::new(
        "ts1-compensation-reduction-uncertain",
        "Sec. 8.2.1, Fig. 8.2 vs 8.1",
        "TS1 with U1 and KP1: x deviation without / with compensation and prefilter",
        "significantly reduced",
        None,
        with_u1 / with_u1_comp,
        "x",
        Tolerance::AtLeast { limit: 1.0 },
        "\"reduced\": asserted as a reduction (ratio > 1); the factor is reported",
    ));

    // Circles, Figs. 8.3-8.5.
    let tc1 = get(&runs, "tc1-kp1")
        .out
        .summary
        .tracking_error_after_settle_mm;
    checks.push(
        Check::new(
            "tc1-kp1-max-y-error",
            "Sec. 8.2.2, Fig. 8.3 (curve B)",
            "TC1-KP1: max |e_y| after the 1 s acceleration phase",
            "approximately 0.02 mm (0.015 mm expected)",
            Some(0.02),
            tc1.max[1],
            "mm",
            Tolerance::Within {
                low: 0.005,
                high: 0.05,
            },
            "\"about 0.02 mm\", an order-of-magnitude argument: 0.005-0.05 mm (docs/reproduction.md, intervals)",
        )
        .with_note("Ideal measurement, noise-free; the acceleration phase is excluded."),
    );
    let tc3 = get(&runs, "tc3-kp2")
        .out
        .summary
        .tracking_error_after_settle_mm;
    checks.push(Check::new(
        "tc3-kp2-max-y-error",
        "Sec. 8.2.2, Fig. 8.4 (curve B)",
        "TC3-KP2: max |e_y| after the acceleration phase",
        "about 0.07 mm",
        Some(0.07),
        tc3.max[1],
        "mm",
        Tolerance::about(),
        "\"about\": +-20 %",
    ));
    checks.push(Check::new(
        "tc3-larger-than-tc1",
        "Sec. 8.2.2, Fig. 8.4 vs 8.3",
        "max |e_y| of TC3-KP2 / TC1-KP1",
        "the maximum error is also increased",
        None,
        tc3.max[1] / tc1.max[1],
        "x",
        Tolerance::AtLeast { limit: 1.0 },
        "\"larger\": TC3-KP2 larger than TC1-KP1",
    ));
    checks.push(Check::new(
        "tc3-kp2-peak-time",
        "Sec. 8.2.2, Fig. 8.4",
        "TC3-KP2: time of the max |e_y| (the singularity is passed)",
        "after traveling for 30 sec",
        Some(30.0),
        tc3.max_time_s[1],
        "s",
        Tolerance::about(),
        "the peak near the singularity \"at about 30 s\"; \"about\": +-20 %",
    ));
    let tc1n = get(&runs, "tc1-nominal")
        .out
        .summary
        .tracking_error_after_settle_mm
        .max[1];
    let tc4n = get(&runs, "tc4-nominal")
        .out
        .summary
        .tracking_error_after_settle_mm
        .max[1];
    checks.push(Check::new(
        "tc4-nominal-error-grows",
        "Sec. 8.2.2, Fig. 8.5 (curve A)",
        "nominal max |e_y| of TC4 (0.1 Hz) / TC1 (0.02 Hz)",
        "even the nominal error shows a small deviation from zero (grows toward crossover)",
        None,
        tc4n / tc1n,
        "x",
        Tolerance::AtLeast { limit: 1.0 },
        "\"grows\": the nominal error grows with speed",
    ));
    // Curve A of Fig. 8.3 during the acceleration phase: "only a very small tracking error".
    // Without the engine's lead-in the previewing regulator missed the start and curve A
    // peaked at +0.042 mm (0.14 s), 2.5x curve B's maximum; with it the nominal loop is the
    // 3-tap average, -0.25 a Ts^2 = -0.0025 mm on TC1.
    let tc1_a = get(&runs, "tc1-nominal");
    let (t_a, e_a) = error_mm(tc1_a, 1)
        .into_iter()
        .filter(|&(t, _)| t <= tc1_a.step_time_s)
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .unwrap_or((f64::NAN, f64::NAN));
    checks.push(
        Check::new(
            "tc1-nominal-acceleration-phase-error",
            "Sec. 8.2.2, Fig. 8.3 (curve A)",
            "TC1 nominal: largest |e_y| during the 1 s acceleration phase / curve B's max |e_y|",
            "'A' exhibits only a very small tracking error during the angular acceleration phase",
            None,
            e_a.abs() / tc1.max[1],
            "x",
            Tolerance::AtMost { limit: 1.0 },
            "\"very small\": below curve B's error, the ~0.02 mm the thesis calls what one \
             expects",
        )
        .with_note(&format!(
            "Curve A's peak in the acceleration phase: {e_a:+.4} mm at t = {t_a:.2} s."
        )),
    );
    let lag = get(&runs, "tc1-kp1-uncompensated")
        .out
        .summary
        .tracking_error_after_settle_mm
        .max[1];
    checks.push(Check::new(
        "tc1-uncompensated-lag",
        "Sec. 8.2.2 (docs/reproduction.md)",
        "TC1-KP1 without inner-dynamics compensation: max |e_y|",
        "the loop lags and the circle error is millimetres",
        None,
        lag,
        "mm",
        Tolerance::AtLeast { limit: 1.0 },
        "\"millimetres\": at least 1 mm",
    ));

    // Fig. 8.5 curve C: the noise-free EKF in the loop, TC4: "a particularly large error
    // (-0.17 mm) during the initial acceleration phase".
    let s = &ekf[2].series;
    let ta = 1.0;
    let (t_peak, e_peak) = s
        .time_s
        .iter()
        .zip(s.desired_m.iter().zip(&s.actual_m))
        .map(|(&t, (d, a))| (t, (d[1] - a[1]) * 1e3))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .unwrap_or((f64::NAN, f64::NAN));
    checks.push(Check::new(
        "tc4-ekf-acceleration-phase-error",
        "Sec. 8.2.2, Fig. 8.5 (curve C)",
        &format!(
            "TC4-KP2 with the noise-free EKF in the loop: largest |e_y| of the run (at t = \
             {t_peak:.2} s)"
        ),
        "particularly large error (-0.17 mm) during the initial acceleration phase",
        Some(0.17),
        e_peak.abs(),
        "mm",
        Tolerance::about(),
        "read as about, +-20 %, on the magnitude (the sign is the next check)",
    ));
    // Negative: the arm runs ahead of y_d as the circle accelerates, mostly U1's doing (f =
    // 1.2, an arm 20 % too responsive). It needs the engine's lead-in (ultrapose_sim::engine
    // docs): started at t = 0 without it, the previewing regulator misses the start and the
    // peak was a +0.16 mm lag at 0.09 s.
    checks.push(Check::new(
        "tc4-ekf-acceleration-phase-sign",
        "Sec. 8.2.2, Fig. 8.5 (curve C)",
        "sign of e_y = y_d - y_c at that peak",
        "-0.17 mm (negative)",
        Some(-1.0),
        e_peak.signum(),
        "",
        Tolerance::Absolute { value: 0.0 },
        "a sign",
    ));
    checks.push(Check::new(
        "tc4-ekf-peak-in-acceleration-phase",
        "Sec. 8.2.2, Fig. 8.5 (curve C)",
        "time of that largest |e_y|",
        "during the initial acceleration phase (Ta = 1 s)",
        None,
        t_peak,
        "s",
        Tolerance::AtMost { limit: ta },
        "\"during the initial acceleration phase\": t <= Ta",
    ));

    let figures = vec![
        step_figure(
            "8.1",
            "fig8_1.svg",
            "Step responses, uncompensated inner dynamics (TS1)",
            nominal,
            get(&runs, "ts1"),
        )?,
        step_figure(
            "8.2",
            "fig8_2.svg",
            "Step responses, compensated inner dynamics and prefilter (TS1)",
            get(&runs, "ts1-compensated-nominal"),
            get(&runs, "ts1-compensated"),
        )?,
        circle_figure(
            "8.3",
            "TC1",
            "KP1",
            get(&runs, "tc1-nominal"),
            get(&runs, "tc1-kp1"),
            &ekf[0],
        )?,
        circle_figure(
            "8.4",
            "TC3",
            "KP2",
            get(&runs, "tc3-nominal"),
            get(&runs, "tc3-kp2"),
            &ekf[1],
        )?,
        circle_figure(
            "8.5",
            "TC4",
            "KP2",
            get(&runs, "tc4-nominal"),
            get(&runs, "tc4-kp2"),
            &ekf[2],
        )?,
    ];
    Ok(Section {
        title: "Closed loop, noise-free (Sec. 8.2)".into(),
        checks,
        figures,
        tables: Vec::new(),
        missing: Vec::new(),
    })
}
