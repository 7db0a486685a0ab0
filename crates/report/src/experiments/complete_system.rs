//! The complete system of Sec. 8.4: the loop closed through the ultrasound sensor, the
//! reference filter and the EKF (Figs. 8.13, 8.14, Ch. 9) over many seeds; and the
//! noise-free EKF in the loop that Sec. 8.2.2 uses (Figs. 8.3-8.5 curve C).

use rayon::prelude::*;
use ultrapose_sim::open_loop::{SensorConfig, UltrasoundSensor};
use ultrapose_sim::{RunOutput, Scenario, Simulation, Summary, Trajectory, preset};
use ultrapose_turbulence::realize::NoiseSet;

use crate::check::{Check, Tolerance};
use crate::error::{ReportError, Result};
use crate::plot::{Panel, Series, render_svg};
use crate::{Figure, Section, Table};

/// Seeds per preset (at least 50: the spread the single thesis values are compared with).
pub const SEEDS: u64 = 50;

fn sim_err(experiment: &str) -> impl Fn(ultrapose_sim::SimError) -> ReportError + '_ {
    move |source| ReportError::Simulation {
        experiment: experiment.into(),
        source: Box::new(source),
    }
}

fn simulation(name: &str, record_every_substeps: Option<usize>) -> Result<Simulation> {
    let mut s: Scenario = preset(name).map_err(sim_err(name))?;
    if let Some(n) = record_every_substeps {
        s.record_every_substeps = n;
    }
    Simulation::new(s).map_err(sim_err(name))
}

/// Turbulence STD standing for "no noise", s.
const NEGLIGIBLE_STD_S: f64 = 1e-15;

/// The loop closed through the EKF with the noise set's EKF parameters but no realized
/// noise (Sec. 8.2: "the measurement noise was neglected"; "the EKF parameters were chosen
/// in the same manner as if there was NC1 measurement noise"), and without the acoustic
/// delay: Sec. 8.2.2, on these circle responses, "(The acoustic delay was not simulated.)",
/// so `T_D = 0` both in the simulated readings and in the EKF's delay compensation.
pub(crate) fn noise_free_ekf_run(name: &str) -> Result<RunOutput> {
    let sim = simulation(name, None)?;
    let sc = sim.scenario();
    let (Some(setup), Some(qa), Trajectory::Circle(circle)) =
        (&sc.sensor, sim.qa_m2_per_s3(), &sc.trajectory)
    else {
        return Err(ReportError::Computation {
            experiment: "noise-free EKF in the loop",
            message: format!("preset {name} has no ultrasound sensor on a circle"),
        });
    };
    let ol = |source| ReportError::OpenLoop {
        experiment: name.into(),
        source: Box::new(source),
    };
    let mut config = SensorConfig::thesis_circle(
        circle,
        setup.noise_set,
        setup.noise_set.seed,
        qa,
        setup.compensated,
        sc.duration_s + 1.0,
    )
    .map_err(ol)?;
    config.noise_set = NoiseSet {
        background_std_s: 0.0,
        reverberation_std_at_1m_s: 0.0,
        // The realization needs a positive strength: 1e-15 s is 3e-10 mm, nothing.
        turbulence_std_at_1m_s: NEGLIGIBLE_STD_S,
        ..setup.noise_set
    };
    config.estimator.ekf.acoustic_delay_s = 0.0;
    let mut sensor = UltrasoundSensor::new(config).map_err(ol)?;
    sim.run(&mut sensor).map_err(sim_err(name))
}

fn stats(v: &[f64]) -> (f64, f64, f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (mean, sd, min, max)
}

fn per_axis(runs: &[Summary], f: impl Fn(&Summary, usize) -> f64) -> [(f64, f64, f64, f64); 3] {
    std::array::from_fn(|ax| stats(&runs.iter().map(|s| f(s, ax)).collect::<Vec<_>>()))
}

fn error_y(run: &RunOutput) -> Vec<(f64, f64)> {
    let s = &run.series;
    s.time_s
        .iter()
        .zip(s.desired_m.iter().zip(&s.actual_m))
        .map(|(&t, (d, a))| (t, (d[1] - a[1]) * 1e3))
        .collect()
}

fn tracking_figure(
    number: &str,
    label: &str,
    regular: &RunOutput,
    compensated: &RunOutput,
) -> Result<Figure> {
    let file = format!("fig{}.svg", number.replace('.', "_"));
    let panels = vec![
        Panel::new(
            "uncompensated measurement noise",
            "time (s)",
            "e_y (mm)",
            vec![Series::new("y tracking error y_d - y_c", error_y(regular))],
        ),
        Panel::new(
            "compensated by the reference sender",
            "time (s)",
            "e_y (mm)",
            vec![Series::new(
                "y tracking error y_d - y_c",
                error_y(compensated),
            )],
        ),
    ];
    Ok(Figure {
        number: number.into(),
        file_name: file.clone(),
        title: format!("Tracking error for the complete system ({label}-NC1)"),
        caption: "Loop closed through the ultrasound sensor, the reference filter (2 Hz) and \
                  the EKF, with U1 and the kinematic errors; NC1 noise (seed 0), the same \
                  realization for both runs."
            .into(),
        svg: render_svg(&file, &panels, 900, 320)?,
    })
}

pub(crate) fn section() -> Result<Section> {
    // Monte Carlo of TC1-KP1-NC1, regular and compensated, statistics only.
    let jobs: Vec<(&str, u64)> = ["tc1-kp1-nc1", "tc1-kp1-nc1-compensated"]
        .iter()
        .flat_map(|&p| (0..SEEDS).map(move |s| (p, s)))
        .collect();
    let sims = [
        simulation("tc1-kp1-nc1", Some(1000))?,
        simulation("tc1-kp1-nc1-compensated", Some(1000))?,
    ];
    let summaries: Vec<(&str, Summary)> = jobs
        .par_iter()
        .map(|&(p, seed)| {
            let sim = if p.ends_with("compensated") {
                &sims[1]
            } else {
                &sims[0]
            };
            Ok((p, sim.run_seeded(seed).map_err(sim_err(p))?.summary))
        })
        .collect::<Result<_>>()?;
    // Figures: seed 0 (NC1) with the full series; TC4 for Fig. 8.14.
    let named = [
        "tc1-kp1-nc1",
        "tc1-kp1-nc1-compensated",
        "tc4-kp2-nc1",
        "tc4-kp2-nc1-compensated",
    ];
    let shown: Vec<RunOutput> = named
        .par_iter()
        .map(|&p| simulation(p, None)?.run_seeded(0).map_err(sim_err(p)))
        .collect::<Result<_>>()?;

    let (reg, cmp): (Vec<Summary>, Vec<Summary>) = {
        let mut r = Vec::new();
        let mut c = Vec::new();
        for (p, s) in summaries {
            if p.ends_with("compensated") {
                c.push(s)
            } else {
                r.push(s)
            }
        }
        (r, c)
    };
    for s in reg.iter().chain(&cmp) {
        if !s.warnings.is_empty() {
            return Err(ReportError::Computation {
                experiment: "complete system",
                message: format!("{}: {}", s.scenario, s.warnings.join("; ")),
            });
        }
    }
    let max_of = |s: &Summary, ax: usize| s.tracking_error_after_settle_mm.max[ax];
    let (rmax, cmax) = (per_axis(&reg, max_of), per_axis(&cmp, max_of));
    let mut checks = Vec::new();
    let spread = "one realization, rounded: inside the spread of our seeds, mean ± 3 sd (as for Table 8.4; docs/reproduction.md)";
    let reasons = [
        "Ch. 9 states an expectation for \"atmospherically calm, small to medium sized \
         rooms\", rounded up: the thesis's own simulation of this case gives max 0.31 0.30 \
         0.38 mm (Table 8.4, TC1-KP1-NC1, EKF outside the loop), which our seeds reproduce \
         (check table-8-4-tc1-kp1-nc1-max-regular-in-spread); closing the loop adds almost \
         nothing (check complete-tc1-tracking-is-estimation-error).",
        "Ch. 9's value is a rounded-up expectation: the thesis's own Table 8.4 compensated max \
         for this case is 0.10 0.11 0.13 mm, inside our spread (checks \
         table-8-4-tc1-kp1-nc1-max-compensated-in-spread and its -appendix-a twin). With the \
         exact realization our compensation is also more effective than the thesis's (Table \
         8.4's compensated rows, ultrapose_sim::open_loop docs); realized with App. A's closed \
         form per microphone (`--realization-covariance appendix-a`) the closed-loop maxima \
         rise about 1.2x (means over 8 seeds 0.094 0.093 0.110 mm vs 0.079 0.078 0.090), \
         still below 0.15 mm.",
    ];
    let cases = [
        (
            "complete-tc1-max-regular",
            "uncompensated",
            0.4,
            &rmax,
            &reg,
        ),
        (
            "complete-tc1-max-compensated",
            "compensated, near the reference sender",
            0.15,
            &cmax,
            &cmp,
        ),
    ];
    for ((id, what, thesis, d, runs), reason) in cases.into_iter().zip(reasons) {
        let z = (0..3)
            .map(|ax| (thesis - d[ax].0).abs() / d[ax].1)
            .fold(0.0, f64::max);
        let ours: Vec<String> = d
            .iter()
            .map(|(m, s, lo, hi)| format!("{m:.3} ± {s:.3} [{lo:.3}, {hi:.3}] mm"))
            .collect();
        checks.push(
            Check::new(
                id,
                "Sec. 8.4, Ch. 9, Fig. 8.13",
                &format!(
                    "TC1-KP1-NC1 closed through the EKF, {what}: max tracking error per axis \
                     against our {SEEDS} seeds, largest |thesis - mean| / sd over the axes"
                ),
                &format!("about {thesis} mm in each direction of space"),
                None,
                z,
                "sd",
                Tolerance::AtMost { limit: 3.0 },
                spread,
            )
            .deviation(&format!(
                "Ours (mean ± sd [min, max] over seeds, x; y; z): {}. {reason}",
                ours.join("; ")
            )),
        );
        // The acceptance's own wording: the thesis's value against the spread of our per-seed
        // maxima (all axes pooled), as the share of them below it.
        let pooled: Vec<f64> = runs
            .iter()
            .flat_map(|s| s.tracking_error_after_settle_mm.max)
            .collect();
        let below = pooled.iter().filter(|&&m| m < thesis).count() as f64;
        checks.push(Check::new(
            &format!("{id}-in-range"),
            "Sec. 8.4, Ch. 9, Fig. 8.13",
            &format!(
                "TC1-KP1-NC1 closed through the EKF, {what}: share of our per-axis maxima \
                 ({SEEDS} seeds x 3 axes) below the thesis's value"
            ),
            &format!("about {thesis} mm in each direction of space"),
            None,
            100.0 * below / pooled.len().max(1) as f64,
            "%",
            // Strictly between the smallest and the largest of our maxima.
            Tolerance::Within {
                low: 50.0 / pooled.len().max(1) as f64,
                high: 100.0 - 50.0 / pooled.len().max(1) as f64,
            },
            "inside the spread of our seeds, read as between our smallest and \
             largest maximum (the thesis's value is an expectation of the maximum, Ch. 9)",
        ));
    }
    // "the tracking error ... is practically identical to the EKF estimation error".
    let std_t = per_axis(&reg, |s, ax| s.tracking_error_after_settle_mm.std[ax]);
    let std_e = per_axis(&reg, |s, ax| s.estimation_error_after_settle_mm.std[ax]);
    let worst = (0..3)
        .map(|ax| std_t[ax].0 / std_e[ax].0)
        .max_by(|a, b| (a - 1.0).abs().total_cmp(&(b - 1.0).abs()))
        .unwrap_or(f64::NAN);
    checks.push(Check::new(
        "complete-tc1-tracking-is-estimation-error",
        "Sec. 8.4, Fig. 8.13 vs 8.7",
        &format!("TC1-KP1-NC1: tracking / estimation error STD (means over {SEEDS} seeds), the axis furthest from 1"),
        "practically identical",
        Some(1.0),
        worst,
        "",
        Tolerance::about(),
        "\"practically identical\" read as \"about\": +-20 %",
    ));
    let tc4c = &shown[3].summary;
    let (t, e): (f64, f64) = (
        tc4c.tracking_error_after_settle_mm.std.iter().sum(),
        tc4c.estimation_error_after_settle_mm.std.iter().sum(),
    );
    checks.push(Check::new(
        "complete-tc4-control-error-adds",
        "Sec. 8.4, Fig. 8.14",
        "TC4-KP2-NC1 compensated (seed 0): tracking / estimation error STD, summed over the axes",
        "the tracking error exhibits the 0.1 Hz control error on top of the noise",
        None,
        t / e,
        "x",
        Tolerance::AtLeast { limit: 1.0 },
        "Sec. 8.4: TC4 shows the extra control error of the acceleration phase; the ratio above 1",
    ));
    let dist = |d: &[(f64, f64, f64, f64); 3]| {
        d.iter()
            .map(|(m, s, lo, hi)| format!("{m:.3} ± {s:.3} [{lo:.3}, {hi:.3}]"))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let table = Table {
        id: "complete-system".into(),
        caption: format!(
            "Complete system, TC1-KP1-NC1 after the acceleration phase (mm, x; y; z): mean ± sd [min, max] over {SEEDS} seeds"
        ),
        header: vec![
            "quantity".into(),
            "thesis".into(),
            "ours regular".into(),
            "ours compensated".into(),
        ],
        rows: vec![
            vec![
                "max tracking error".into(),
                "about 0.4 / 0.15 (Ch. 9)".into(),
                dist(&rmax),
                dist(&cmax),
            ],
            vec![
                "tracking error STD".into(),
                "as the estimation error".into(),
                dist(&std_t),
                dist(&per_axis(&cmp, |s, ax| {
                    s.tracking_error_after_settle_mm.std[ax]
                })),
            ],
            vec![
                "estimation error STD".into(),
                "Table 8.4".into(),
                dist(&std_e),
                dist(&per_axis(&cmp, |s, ax| {
                    s.estimation_error_after_settle_mm.std[ax]
                })),
            ],
        ],
    };
    let figures = vec![
        tracking_figure("8.13", "TC1-KP1", &shown[0], &shown[1])?,
        tracking_figure("8.14", "TC4-KP2", &shown[2], &shown[3])?,
    ];
    Ok(Section {
        title: "The complete system (Sec. 8.4, Ch. 9)".into(),
        checks,
        figures,
        tables: vec![table],
        missing: Vec::new(),
    })
}
