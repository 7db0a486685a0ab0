//! Noise-free closed-loop experiments of thesis Sec. 8.2, each test citing its figure.

use nalgebra::Point3;
use ultrapose_kinematics::{JointLimits, Puma600, PumaGeometry};
use ultrapose_sim::*;

fn run(scenario: Scenario) -> RunOutput {
    Simulation::new(scenario)
        .unwrap()
        .run(&mut IdealMeasurement)
        .unwrap()
}

fn at(series: &TimeSeries, t: f64) -> usize {
    series.time_s.iter().position(|&x| x >= t - 1e-12).unwrap()
}

/// Control error `e = y_d - y_c` of row `i`, mm.
fn error_mm(series: &TimeSeries, i: usize) -> [f64; 3] {
    let (d, a) = (series.desired_m[i], series.actual_m[i]);
    std::array::from_fn(|k| (d[k] - a[k]) * 1e3)
}

/// Largest `|e|` (Euclidean norm, mm) over the rows with `t0 <= t < t1`.
fn error_norm_max_mm(series: &TimeSeries, t0: f64, t1: f64) -> f64 {
    (0..series.time_s.len())
        .filter(|&i| (t0..t1).contains(&series.time_s[i]))
        .map(|i| {
            error_mm(series, i)
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// Largest `|e_axis|` (mm) over the rows with `t0 <= t < t1`.
fn error_axis_max_mm(series: &TimeSeries, t0: f64, t1: f64, axis: usize) -> f64 {
    (0..series.time_s.len())
        .filter(|&i| (t0..t1).contains(&series.time_s[i]))
        .map(|i| error_mm(series, i)[axis].abs())
        .fold(0.0, f64::max)
}

/// Stability on a 62 s circle (TC1 period 50 s): the error norm over the last 20 s is no
/// larger than over [11, 31) s, with 10 % slack (the kinematic-error residual varies along the
/// circle), and bounded. Returns `(early, late)` in mm for the message.
fn assert_stable_on_circle(out: &RunOutput, what: &str) -> (f64, f64) {
    let s = &out.series;
    let early = error_norm_max_mm(s, 11.0, 31.0);
    let late = error_norm_max_mm(s, 41.0, 61.0);
    assert!(
        late.is_finite() && late <= 1.1 * early && late < 10.0,
        "{what}: |e| max {early} mm over [11, 31) s, {late} mm over [41, 61) s"
    );
    (early, late)
}

/// The TS1 step figures (Fig. 8.1/8.2): the x arc `max |e_x|`, the z overshoot beyond 200 mm
/// and the z settling time into a 0.1 mm band after the step.
#[derive(Debug, Clone, Copy)]
struct StepFigures {
    x_arc_mm: f64,
    z_overshoot_mm: f64,
    z_settle_s: f64,
}

fn step_figures(out: &RunOutput) -> StepFigures {
    let s = &out.series;
    let step_time_s = out.summary.settle_time_s;
    let mut z_overshoot_mm: f64 = 0.0;
    let mut last_outside = step_time_s;
    for i in 0..s.time_s.len() {
        let e = error_mm(s, i);
        if s.time_s[i] >= step_time_s {
            z_overshoot_mm = z_overshoot_mm.max(-e[2]);
            if e[2].abs() > 0.1 {
                last_outside = s.time_s[i];
            }
        }
    }
    StepFigures {
        x_arc_mm: out.summary.tracking_error_mm.max[0],
        z_overshoot_mm,
        z_settle_s: last_outside - step_time_s,
    }
}

#[test]
fn ts1_nominal_step_is_critically_damped_with_one_sample_delay() {
    // Fig. 8.1 curve B: no overshoot, one sample delay.
    let out = run(preset("ts1-nominal").unwrap());
    let s = &out.series;
    let z: Vec<f64> = s.actual_m.iter().map(|p| p[2]).collect();
    // Still at rest one sample after the step (t = 0.42 s); moving one sample later.
    assert!(z[at(s, 0.42)].abs() < 1e-12, "{}", z[at(s, 0.42)]);
    assert!(z[at(s, 0.44)] > 1e-6);
    // Monotone rise (critically damped) and no overshoot beyond rounding (1e-9 m).
    assert!(z.windows(2).all(|w| w[1] >= w[0] - 1e-9));
    assert!(z.iter().all(|&v| v <= 0.2 + 1e-9));
    // Settled to 0.1 mm within 1.5 s of the step (2 Hz double pole).
    assert!((z[at(s, 1.9)] - 0.2).abs() < 1e-4);
}

#[test]
fn ts1_arc_and_its_compensation() {
    // Sec. 8.2.1 / Fig. 8.1: the uncompensated wrist moves on an arc; REPRODUCTION.md reads the
    // printed "about 12 cm" as about 12 mm. Accept the order of 10 mm: [8, 16] mm.
    let plain = run(preset("ts1-nominal").unwrap());
    let arc_mm = plain.summary.tracking_error_mm.max[0];
    assert!((8.0..=16.0).contains(&arc_mm), "x arc {arc_mm} mm");
    // Fig. 8.2, Sec. 8.2.1: "the x-component shows a large reduction of its nominal error".
    // The preset is the nominal plant (no U1, no kinematic errors) with the inner-dynamics
    // compensation and the prefilter; issue 4 asks for at least 10x. Measured: 0.21 mm, 59x.
    let compensated = preset("ts1-compensated-nominal").unwrap();
    assert!(compensated.uncertainty.is_none());
    assert_eq!(compensated.truth, compensated.nominal);
    assert!(compensated.controller.compensation && compensated.controller.prefilter);
    let comp_mm = run(compensated).summary.tracking_error_mm.max[0];
    assert!(
        comp_mm * 10.0 < arc_mm,
        "compensated {comp_mm} mm vs {arc_mm} mm"
    );
    // With U1 (g = 0) and KP1 the compensation still reduces the arc (Fig. 8.2 vs 8.1 curve C),
    // but less: measured 12.6 mm -> 3.2 mm (4x); require 2x.
    let with_u1 = run(preset("ts1").unwrap()).summary.tracking_error_mm.max[0];
    let with_u1_comp = run(preset("ts1-compensated").unwrap())
        .summary
        .tracking_error_mm
        .max[0];
    assert!(with_u1_comp * 2.0 < with_u1, "{with_u1_comp} vs {with_u1}");
}

#[test]
fn tc1_kp1_control_error_is_hundredths_of_a_millimetre() {
    // Fig. 8.3 curve B: max y control error about 0.02 mm (0.015 mm expected from 40 dB of
    // loop gain at 0.02 Hz); issue 4 accepts [0.005, 0.05] mm. After the 1 s acceleration phase.
    let out = run(preset("tc1-kp1").unwrap());
    let y_max = out.summary.tracking_error_after_settle_mm.max[1];
    assert!((0.005..=0.05).contains(&y_max), "max y error {y_max} mm");
    // Against a kinematic error of about 1.5 mm amplitude (Sec. 8.3.1): the loop removes ~99 %.
    let kin = &out.summary.kinematic_error_mm;
    assert!(
        kin.std[1] > 0.7 && kin.std[1] < 1.4,
        "kinematic y std {} mm",
        kin.std[1]
    );
    assert!(y_max < 0.02 * kin.max[1]);
}

#[test]
fn tc3_kp2_error_peaks_near_the_singularity() {
    // Fig. 8.4: larger than TC1 (about 0.07 mm in y), with peaks near the singularity at ~30 s.
    let tc1 = run(preset("tc1-kp1").unwrap())
        .summary
        .tracking_error_after_settle_mm;
    let tc3 = run(preset("tc3-kp2").unwrap())
        .summary
        .tracking_error_after_settle_mm;
    assert!(tc3.max[1] > tc1.max[1], "{} vs {}", tc3.max[1], tc1.max[1]);
    assert!((0.03..=0.15).contains(&tc3.max[1]), "{}", tc3.max[1]);
    // The nearest approach to the shoulder singularity is at t = 29.0 s; accept 25-35 s.
    let t_peak = tc3.max_time_s[1];
    assert!((25.0..=35.0).contains(&t_peak), "peak at {t_peak} s");
}

#[test]
fn tc4_nominal_error_grows_with_speed() {
    // Fig. 8.5: even the nominal TC4 (0.1 Hz) error shows a small deviation from zero, which
    // the slower TC1 does not: the sensitivity grows toward the 2 Hz crossover.
    let nominal = |name: &str| {
        let mut s = preset(name).unwrap();
        s.truth = s.nominal.clone();
        run(s).summary.tracking_error_after_settle_mm.max[1]
    };
    // Measured: TC1 0.0012 mm, TC4 0.0079 mm. The residual of the compensation factor
    // (z+1)^2/(4z) grows like w^2 (25x for 5x the speed) but TC1's is dominated by the
    // acceleration-phase transient; require a clear growth, 3x.
    let (slow, fast) = (nominal("tc1-kp1"), nominal("tc4-kp2"));
    assert!(fast > 3.0 * slow, "TC4 {fast} mm vs TC1 {slow} mm");
    assert!(fast < 0.5, "TC4 nominal error {fast} mm is not small");
}

#[test]
fn uncompensated_circles_lag_by_millimetres() {
    // Sec. 8.2.2: without the compensation the loop lags and the circle error is millimetres.
    let lag = run(preset("tc1-kp1-uncompensated-dynamics").unwrap())
        .summary
        .tracking_error_after_settle_mm
        .max[1];
    assert!(lag > 1.0, "{lag} mm");
}

fn with_scheme(name: &str, scheme: Scheme) -> RunOutput {
    let mut s = preset(name).unwrap();
    s.controller.scheme = scheme;
    run(s)
}

/// What one outer-loop scheme does on TS1 and TC1 (Sec. 3.1.4's comparison, issue 4); the rows
/// of the table in docs/closed-loop-schemes.md.
#[derive(Debug, Clone, Copy)]
struct SchemeFigures {
    /// TS1 on the nominal plant, uncompensated (`ts1-nominal`).
    ts1: StepFigures,
    /// Distance of the final TS1 position (t = 3 s) from the 20 cm target, m.
    ts1_final_miss_m: f64,
    /// TS1 x arc on the nominal plant with compensation and prefilter
    /// (`ts1-compensated-nominal`), mm.
    ts1_compensated_arc_mm: f64,
    /// TS1 with U1 (g = 0) and KP1, uncompensated (`ts1`).
    ts1_uncertain: StepFigures,
    /// TC1-KP1 (`tc1-kp1`): max |e| per axis after the 1 s acceleration phase, mm.
    tc1_max_mm: [f64; 3],
}

/// Runs the four presets with `scheme`; asserts that TC1-KP1 stays stable.
fn scheme_figures(scheme: Scheme) -> SchemeFigures {
    let ts1 = with_scheme("ts1-nominal", scheme);
    let last = *ts1.series.actual_m.last().unwrap();
    let tc1 = with_scheme("tc1-kp1", scheme);
    assert_stable_on_circle(&tc1, &format!("{scheme:?} on TC1-KP1"));
    SchemeFigures {
        ts1: step_figures(&ts1),
        ts1_final_miss_m: (Point3::from(last) - Point3::new(0.4, 0.149, 0.2)).norm(),
        ts1_compensated_arc_mm: with_scheme("ts1-compensated-nominal", scheme)
            .summary
            .tracking_error_mm
            .max[0],
        ts1_uncertain: step_figures(&with_scheme("ts1", scheme)),
        tc1_max_mm: tc1.summary.tracking_error_after_settle_mm.max,
    }
}

const SCHEMES: [(Scheme, &str); 3] = [
    (Scheme::ResolvedPosition, "resolved position (3.1.2)"),
    (Scheme::RateLinearized, "rate linearized (3.1.3)"),
    (Scheme::PositionLinearized, "position linearized (3.1.4)"),
];

#[test]
fn schemes_compared_on_ts1_and_tc1() {
    // Prints the table of docs/closed-loop-schemes.md:
    //   cargo test -p ultrapose-sim --release --test closed_loop schemes_compared -- --nocapture
    // The per-scheme tests below assert its numbers.
    println!(
        "| scheme | TS1 x arc | TS1 x arc, compensated + prefilter | TS1 z settling (0.1 mm) / overshoot | TS1 with U1 + KP1: z settling / overshoot | TC1-KP1 max error x / y / z after 1 s |"
    );
    println!("| --- | --- | --- | --- | --- | --- |");
    for (scheme, label) in SCHEMES {
        let f = scheme_figures(scheme);
        println!(
            "| {label} | {:.2} mm | {:.2} mm | {:.2} s / {:.3} mm | {:.2} s / {:.2} mm | {:.4} / {:.4} / {:.2e} mm |",
            f.ts1.x_arc_mm,
            f.ts1_compensated_arc_mm,
            f.ts1.z_settle_s,
            f.ts1.z_overshoot_mm,
            f.ts1_uncertain.z_settle_s,
            f.ts1_uncertain.z_overshoot_mm,
            f.tc1_max_mm[0],
            f.tc1_max_mm[1],
            f.tc1_max_mm[2],
        );
        assert!(f.ts1.x_arc_mm.is_finite() && f.tc1_max_mm.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn resolved_position_loop_is_stable_and_accurate_on_both_tests() {
    // Sec. 3.1.4 comparison: the resolved position loop handles the 20 cm step and the circle.
    // Deterministic runs; the bounds leave room for numerical changes, not for noise.
    let f = scheme_figures(Scheme::ResolvedPosition);
    assert!(f.ts1_final_miss_m < 1e-9, "{}", f.ts1_final_miss_m);
    // Fig. 8.1 B: no overshoot (1e-6 mm: rounding); the 2 Hz double pole settles into 0.1 mm
    // in 0.82 s (measured).
    assert!(f.ts1.z_overshoot_mm < 1e-6, "{:?}", f.ts1);
    assert!((0.7..=1.0).contains(&f.ts1.z_settle_s), "{:?}", f.ts1);
    // The compensation removes the arc: 12.5 -> 0.21 mm (measured).
    assert!(f.ts1_compensated_arc_mm * 10.0 < f.ts1.x_arc_mm, "{f:?}");
    // Fig. 8.1 C: "a very small overshoot" with U1 and KP1: measured 1.04 mm of 200 mm (0.5 %).
    assert!(
        (0.2..=4.0).contains(&f.ts1_uncertain.z_overshoot_mm),
        "{:?}",
        f.ts1_uncertain
    );
    // Fig. 8.3 B: hundredths of a millimetre in x and y (measured 0.020, 0.017 mm); z nearly
    // free of error (1.5e-5 mm).
    assert!(f.tc1_max_mm[0] < 0.05 && f.tc1_max_mm[1] < 0.05, "{f:?}");
    assert!(f.tc1_max_mm[2] < 1e-3, "{f:?}");
}

#[test]
fn rate_linearized_loop_degrades_away_from_its_linearization_point() {
    // Sec. 3.1.3: a local scheme; linearized once at q_d0 = T_hat^-1(y_d(0)), its loop gain
    // J(q) J_hat^-1(q_d0) drifts from identity along the trajectory. It stays stable and
    // converges (the integrator), but the error that the linearization makes is not dynamic
    // cross coupling, so the compensation does not remove the TS1 arc, and on TC1 the error is
    // millimetres instead of hundredths.
    let resolved = scheme_figures(Scheme::ResolvedPosition);
    let f = scheme_figures(Scheme::RateLinearized);
    assert!(f.ts1_final_miss_m < 1e-6, "{}", f.ts1_final_miss_m);
    // TS1 arc measured 16.8 mm, 1.34x the resolved loop's 12.5 mm: require [1.2, 1.5]x.
    let ratio = f.ts1.x_arc_mm / resolved.ts1.x_arc_mm;
    assert!((1.2..=1.5).contains(&ratio), "arc ratio {ratio}");
    // z: no visible overshoot (measured 8.6e-7 mm; bound 1e-4 mm) and a settling time within
    // 0.1 s of the resolved loop's (measured 0.78 s vs 0.82 s).
    assert!(f.ts1.z_overshoot_mm < 1e-4, "{:?}", f.ts1);
    assert!(
        (f.ts1.z_settle_s - resolved.ts1.z_settle_s).abs() < 0.1,
        "{:?}",
        f.ts1
    );
    // Compensation and prefilter: measured 16.7 mm, the arc stays (> 0.9x).
    assert!(f.ts1_compensated_arc_mm > 0.9 * f.ts1.x_arc_mm, "{f:?}");
    // With U1 and KP1 the overshoot grows: measured 1.69 mm vs 1.04 mm (1.6x); require 1.3x.
    assert!(
        f.ts1_uncertain.z_overshoot_mm > 1.3 * resolved.ts1_uncertain.z_overshoot_mm,
        "{:?} vs {:?}",
        f.ts1_uncertain,
        resolved.ts1_uncertain
    );
    // TC1-KP1: measured 0.93 / 3.13 mm in x / y (190x the resolved loop's y); require y in
    // [1, 6] mm and 100x.
    assert!((1.0..=6.0).contains(&f.tc1_max_mm[1]), "{f:?}");
    assert!(f.tc1_max_mm[1] > 100.0 * resolved.tc1_max_mm[1], "{f:?}");
}

#[test]
fn position_linearized_loop_is_stable_on_both_tests() {
    // Sec. 3.1.4: the Cartesian regulator's output goes through T_hat^-1 (here the exact inverse
    // every sample, so the scheme is not local in this implementation). On TS1 z it behaves as
    // the resolved loop; its uncompensated x arc is smaller, but the compensation of the inner
    // dynamics, designed for a joint-space outer loop, no longer removes it; on TC1 x and y are
    // as accurate as the resolved loop, z is 700x worse yet still hundredths of a millimetre.
    let resolved = scheme_figures(Scheme::ResolvedPosition);
    let f = scheme_figures(Scheme::PositionLinearized);
    assert!(f.ts1_final_miss_m < 1e-6, "{}", f.ts1_final_miss_m);
    // TS1 z: no overshoot; settling within 0.05 s of the resolved loop (measured 0.81 vs 0.82 s).
    assert!(f.ts1.z_overshoot_mm < 1e-6, "{:?}", f.ts1);
    assert!(
        (f.ts1.z_settle_s - resolved.ts1.z_settle_s).abs() < 0.05,
        "{:?}",
        f.ts1
    );
    // TS1 x arc: measured 9.2 mm, 0.74x the resolved loop's; require [0.6, 0.9]x.
    let ratio = f.ts1.x_arc_mm / resolved.ts1.x_arc_mm;
    assert!((0.6..=0.9).contains(&ratio), "arc ratio {ratio}");
    // Compensation and prefilter: measured 8.0 mm (0.87x its own arc, 38x the resolved loop's
    // 0.21 mm); require > 0.7x and > 20x.
    assert!(f.ts1_compensated_arc_mm > 0.7 * f.ts1.x_arc_mm, "{f:?}");
    assert!(
        f.ts1_compensated_arc_mm > 20.0 * resolved.ts1_compensated_arc_mm,
        "{f:?}"
    );
    // With U1 and KP1: the same small overshoot as the resolved loop (1.05 vs 1.04 mm), 20 %.
    let overshoot = f.ts1_uncertain.z_overshoot_mm / resolved.ts1_uncertain.z_overshoot_mm;
    assert!(
        (0.8..=1.2).contains(&overshoot),
        "overshoot ratio {overshoot}"
    );
    // TC1-KP1: y measured 0.016 mm (0.96x resolved), x 0.025 mm (1.27x); z 0.011 mm against
    // 1.5e-5 mm: the Cartesian loop couples the x-y motion into z.
    let y = f.tc1_max_mm[1] / resolved.tc1_max_mm[1];
    assert!((0.8..=1.2).contains(&y), "y ratio {y}");
    assert!(f.tc1_max_mm[0] < 1.5 * resolved.tc1_max_mm[0], "{f:?}");
    assert!(
        f.tc1_max_mm[2] > 100.0 * resolved.tc1_max_mm[2] && f.tc1_max_mm[2] < 0.05,
        "{f:?}"
    );
}

#[test]
fn single_loop_without_joint_feedback_still_tracks() {
    // Sec. 3.2.1: single loop design (R1 = I) with the same 2 Hz poles: stable, converges on TS1.
    let mut s = preset("ts1-nominal").unwrap();
    s.controller.structure = Structure::SingleLoop;
    let out = run(s);
    let last = out.series.actual_m.last().unwrap();
    assert!((Point3::from(*last) - Point3::new(0.4, 0.149, 0.2)).norm() < 1e-6);
}

#[test]
fn single_loop_on_tc1_lags_like_the_double_loop_and_leaves_more_of_u1() {
    // Sec. 3.2.1: the single loop has to reduce U_sl = U2 o U1 with the outer loop alone; the
    // double loop first reduces U1 by the inner sensitivity. Without an inner loop there is no
    // inner dynamics to compensate (the scenario refuses it), so the comparison is with the
    // uncompensated double loop: same 2 Hz poles, the same lag of millimetres on TC1-KP1.
    let run_with = |structure: Structure, u1: Option<U1Model>| {
        let mut s = preset("tc1-kp1-uncompensated-dynamics").unwrap();
        s.controller.structure = structure;
        s.uncertainty = u1;
        let out = run(s);
        assert_stable_on_circle(&out, &format!("{structure:?}, U1 {}", u1.is_some()));
        out.summary.tracking_error_after_settle_mm.max
    };
    let single = run_with(Structure::SingleLoop, None);
    let double = run_with(Structure::DoubleLoop, None);
    // Nominal plant: measured max |e_y| 4.776 mm (single) vs 4.777 mm (double); within 1 %.
    assert!(
        (single[1] / double[1] - 1.0).abs() < 0.01 && single[1] < 6.0,
        "{single:?} vs {double:?}"
    );
    // With U1 (f = 1.2, g = 0.1, Sec. 8.1.2): z, free of lag (the circle lies in the x-y plane),
    // shows what is left of U1: measured 0.067 mm (single) vs 0.010 mm (double); require 3x.
    let single = run_with(Structure::SingleLoop, Some(U1Model::default()));
    let double = run_with(Structure::DoubleLoop, Some(U1Model::default()));
    assert!(single[2] > 3.0 * double[2], "{single:?} vs {double:?}");
    assert!(single[1] < 6.0, "{single:?}");
}

#[test]
fn acoustic_delay_makes_the_arm_lead_by_gamma_samples_and_stays_stable() {
    // The optional acoustic delay z^-gamma on the fed-back position (issue 4; Sec. 3.2.1 leaves it
    // out of Fig. 3.5, Sec. 8.2.2 did not simulate it). With about 40 dB of loop gain at 0.02 Hz
    // the loop makes the *delayed* position follow y_d, so the arm runs gamma samples ahead of
    // it: |e| ~ gamma Ts v, with v = 2 pi f0 r = 25.1 mm/s on TC1 and Ts = 20 ms, 0.503 mm per
    // sample. Measured max |e_y| after 5 s (past the acceleration transient): 0.017 (gamma = 0),
    // 0.502 (1), 1.508 (3), 2.514 (5) mm. Tolerance 0.02 mm: the kinematic-error residual that
    // gamma = 0 leaves (0.017 mm).
    let v_mm_s = 2.0 * std::f64::consts::PI * 0.02 * 200.0;
    let run_delay = |gamma: usize| {
        let mut s = preset("tc1-kp1").unwrap();
        s.controller.acoustic_delay_samples = gamma;
        Simulation::new(s).unwrap().run(&mut IdealMeasurement)
    };
    let mut previous = 0.0;
    for gamma in [0usize, 1, 3, 5] {
        let out = run_delay(gamma).unwrap();
        assert_stable_on_circle(&out, &format!("gamma = {gamma}"));
        let y = error_axis_max_mm(&out.series, 5.0, 62.0, 1);
        let lead = gamma as f64 * 0.02 * v_mm_s;
        assert!(
            (y - lead).abs() < 0.02,
            "gamma = {gamma}: {y} mm vs {lead} mm"
        );
        assert!(y > previous, "gamma = {gamma}: {y} mm");
        previous = y;
    }
    // The design does not account for the delay: its delay margin lies between 5 samples
    // (100 ms, stable above) and 6 samples (measured: |e| of about a metre, the arm swinging).
    match run_delay(6) {
        Err(SimError::Diverged { .. }) => {}
        Ok(out) => {
            let late = error_norm_max_mm(&out.series, 41.0, 61.0);
            assert!(late > 100.0, "gamma = 6 stays stable: {late} mm");
        }
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn circle_presets_run_without_u1_and_adding_it_changes_little() {
    // Sec. 8.2.2, Fig. 8.3: curve A is the nominal system, curve B the response "when the
    // kinematic uncertainty KP1 is added", and curve C adds "the EKF and the dynamic
    // uncertainties" ("the system with EKF but without added dynamic uncertainties is almost
    // identical to 'C'"). So B (tc1-kp1, and tc3-kp2, tc4-kp2 shown "in the same manner") has no
    // U1; Sec. 8.1.2's g = 0.1 for circles is the U1 of the runs that include it (the complete
    // system, `tc*-nc*`).
    assert_eq!(
        preset("tc1-kp1-nc1").unwrap().uncertainty,
        Some(U1Model::default())
    );
    let max_y = |name: &str, u1: Option<U1Model>, from_s: f64| {
        let mut s = preset(name).unwrap();
        assert!(s.uncertainty.is_none(), "{name} has U1");
        s.uncertainty = u1;
        let out = run(s);
        let max = error_axis_max_mm(&out.series, from_s, f64::INFINITY, 1);
        let at_s = out.summary.tracking_error_after_settle_mm.max_time_s[1];
        (max, at_s)
    };
    let u1 = Some(U1Model::default());
    // TC1: measured 0.017 mm without, 0.029 mm with U1 (a transient at 1.2 s, just after the
    // acceleration phase): still within issue 4's [0.005, 0.05] mm; after 5 s both 0.017 mm
    // (within 5 %).
    let (with, at_s) = max_y("tc1-kp1", u1, 1.0);
    assert!((0.005..=0.05).contains(&with), "{with} mm");
    assert!(at_s < 2.0, "{at_s} s");
    let late = max_y("tc1-kp1", u1, 5.0).0 / max_y("tc1-kp1", None, 5.0).0;
    assert!((0.95..=1.05).contains(&late), "{late}");
    // TC3: 0.076 mm without, 0.072 mm with U1, peak at 27.5 / 27.3 s: within 15 %, same window.
    let (without, _) = max_y("tc3-kp2", None, 1.0);
    let (with, at_s) = max_y("tc3-kp2", u1, 1.0);
    assert!(
        (with / without - 1.0).abs() < 0.15,
        "{with} vs {without} mm"
    );
    assert!((25.0..=35.0).contains(&at_s), "{at_s} s");
    // TC4, the fastest circle, feels U1 most: 0.097 mm without, 0.149 mm with U1 (0.127 after
    // 5 s); require a growth below 2x.
    let (without, _) = max_y("tc4-kp2", None, 1.0);
    let (with, _) = max_y("tc4-kp2", u1, 1.0);
    assert!(
        with > without && with < 2.0 * without,
        "{with} vs {without} mm"
    );
}

#[test]
fn target_beyond_joint_limits_does_not_wind_up() {
    // Issue 4: a target outside the joint limits gives no windup, no NaN and a warning.
    // q1 limited to +-10 deg; the waypoints go out to q1 ~ 20 deg and come back. Each loop
    // scheme: the position-linearized loop regulates a Cartesian set point, whose regulator
    // must remember the position the limited joints command.
    for scheme in [
        Scheme::ResolvedPosition,
        Scheme::RateLinearized,
        Scheme::PositionLinearized,
    ] {
        beyond_joint_limits(scheme);
    }
}

fn beyond_joint_limits(scheme: Scheme) {
    let limits = JointLimits::new(
        vec![
            -10f64.to_radians(),
            -225f64.to_radians(),
            -45f64.to_radians(),
        ],
        vec![10f64.to_radians(), 45f64.to_radians(), 225f64.to_radians()],
    )
    .unwrap();
    let robot = Puma600::new(PumaGeometry::NOMINAL, limits).unwrap();
    let mut s = preset("ts1-nominal").unwrap();
    s.nominal = robot.clone();
    s.truth = robot;
    let a = Point3::new(0.5, 0.149, 0.0);
    let b = Point3::new(0.45, 0.35, 0.0);
    s.trajectory = Trajectory::Waypoints(
        Waypoints::new(vec![0.0, 2.0, 4.0, 6.0, 7.0], vec![a, b, b, a, a]).unwrap(),
    );
    s.duration_s = 10.0;
    s.controller.scheme = scheme;
    let out = run(s);
    assert!(!out.summary.warnings.is_empty(), "{scheme:?}");
    assert!(out.summary.limited_set_point_samples > 0);
    assert!(out.series.actual_m.iter().flatten().all(|v| v.is_finite()));
    assert!(
        out.series
            .joints_rad
            .iter()
            .all(|q| q[0].abs() <= 10f64.to_radians() + 1e-12)
    );
    // Recovery: 3 s after the target is back inside, the error is below 0.01 mm. A wound-up
    // integrator would still be unwinding the seconds of error it accumulated.
    let i = at(&out.series, 9.9);
    let e = (Point3::from(out.series.actual_m[i]) - Point3::from(out.series.desired_m[i])).norm();
    assert!(e < 1e-5, "{scheme:?}: error after recovery {e} m");
}

#[test]
fn every_preset_parses_and_runs_briefly() {
    assert!(preset_list().len() >= 9);
    for (name, description) in preset_list() {
        assert!(
            !description.starts_with("(invalid"),
            "{name}: {description}"
        );
        let mut s = preset(name).unwrap();
        s.duration_s = 1.0;
        let out = run(s);
        assert!(
            out.summary
                .tracking_error_mm
                .max
                .iter()
                .all(|v| v.is_finite())
        );
    }
    assert!(matches!(preset("tc9"), Err(SimError::UnknownPreset { .. })));
}

fn parse(text: &str) -> Result<Scenario> {
    Scenario::from_toml_str(text, "bad.toml", &|f| Err(format!("no file {f}")))
}

const MINIMAL: &str =
    "duration_s = 2.0\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.149, 0.0]\n";

#[test]
fn bad_scenarios_give_one_clear_error_each() {
    assert!(parse(MINIMAL).is_ok());
    // Unknown field: named, with its line.
    let e = parse(&format!("{MINIMAL}[controller]\nsample_rate = 50\n")).unwrap_err();
    let SimError::InvalidFile { line, field, .. } = &e else {
        panic!("{e}")
    };
    assert_eq!((*line, field.as_str()), (6, "sample_rate"), "{e}");
    // Negative sample rate (period): field, line and accepted range.
    let e = parse(&format!("{MINIMAL}[controller]\nsample_rate_hz = -50\n")).unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with("bad.toml:6:18: controller.sample_rate_hz:"),
        "{text}"
    );
    assert!(text.contains("[1, 1000] Hz"), "{text}");
    // Negative duration.
    assert!(
        parse("duration_s = -1\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.149, 0.0]\n")
            .unwrap_err()
            .to_string()
            .contains("duration_s")
    );
    // Field of another trajectory kind.
    let e = parse("duration_s = 2\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.149, 0.0]\nradius_m = 0.2\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("trajectory.radius_m: not used by kind = \"hold\""),
        "{e}"
    );
    // Unreachable trajectory: accepted by the parser, refused by the simulation with its time.
    let far = parse("duration_s = 2\n[trajectory]\nkind = \"line\"\nfrom_m = [0.5, 0.149, 0.0]\nto_m = [1.5, 0.149, 0.0]\nstart_time_s = 0.5\nduration_s = 1.0\n").unwrap();
    let e = Simulation::new(far).unwrap_err();
    let SimError::UnreachableTrajectory { time_s, .. } = e else {
        panic!("{e}")
    };
    assert!(time_s > 0.5 && time_s < 1.5, "{time_s}");
    // A robot file is loaded through the caller's loader; its errors become the true robot.
    let robot = "kind = \"puma600\"\n[geometry]\nd3_m = 0.150\n[errors]\np2_m = 0.001\n";
    let s = Scenario::from_toml_str("duration_s = 1\n[robot]\nfile = \"arm.toml\"\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.15, 0.0]\n", "r.toml", &|f| {
        if f == "arm.toml" { Ok(robot.to_string()) } else { Err("no such file".into()) }
    })
    .unwrap();
    assert_eq!(s.nominal.geometry().d3_m, 0.150);
    assert!((s.truth.geometry().a2_m - 0.433).abs() < 1e-15);
    let e = Scenario::from_toml_str("duration_s = 1\n[robot]\nfile = \"arm.toml\"\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.15, 0.0]\n", "r.toml", &|_| {
        Ok("kind = \"puma600\"\n[geometry]\nd3_m = 99\n".to_string())
    })
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("r.toml:3:8: robot.file: arm.toml:3:8: geometry.d3_m"),
        "{e}"
    );
    // Inline kinematic errors: validated with the robot files' ranges, same result as the preset.
    let kp1 = "duration_s = 1\n[robot]\n[robot.error_params]\np1_m = 0.002\np2_m = 0.002\np3_m = 0.002\np4_deg = 0.3\np5_deg = 0.2\np6_deg = 0.1\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.149, 0.0]\n";
    let s = parse(kp1).unwrap();
    assert_eq!(
        s.truth,
        s.nominal
            .with_errors(&ultrapose_kinematics::KinematicErrorParams::kp1())
    );
    let e = parse(&kp1.replace("p4_deg = 0.3", "p4_deg = 30")).unwrap_err();
    assert!(e.to_string().contains("bad.toml:7:10: robot.error_params.p4_deg: 30 is outside the accepted range [-10, 10] deg"), "{e}");
    // Missing waypoint file: named.
    let e = parse("duration_s = 2\n[trajectory]\nkind = \"waypoints\"\nfile = \"path.csv\"\n")
        .unwrap_err();
    assert!(e.to_string().contains("path.csv"), "{e}");
}

#[test]
fn very_low_bandwidth_designs_are_refused_and_the_lowest_runs() {
    // Review findings: a scenario with bandwidth_hz = 1e-6 panicked at the start of the run
    // ("Hm has unit DC gain"), then ran with a closed-loop DC gain of 0.87 (the design's
    // rounding with poles 1.3e-7 from z = 1). It is refused now; the lowest accepted
    // bandwidth runs, the arm held at rest by a design that barely moves.
    let f_min = ultrapose_control::discrete::min_bandwidth_hz(50.0);
    for name in ["ts1-compensated", "ts1"] {
        let mut s = preset(name).unwrap();
        s.controller.design.bandwidth_hz = 1e-6;
        s.duration_s = 1.0;
        let e = Simulation::new(s.clone()).map(|_| ()).unwrap_err();
        assert!(e.to_string().contains("below the"), "{name}: {e}");
        s.controller.design.bandwidth_hz = f_min;
        let out = Simulation::new(s)
            .and_then(|sim| sim.run(&mut IdealMeasurement))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            out.series.actual_m.iter().flatten().all(|v| v.is_finite()),
            "{name}"
        );
    }
    // In a scenario file the value is located.
    let e = parse(&format!("{MINIMAL}[controller]\nbandwidth_hz = 1e-6\n")).unwrap_err();
    assert!(
        e.to_string().contains(
            "bad.toml:6:16: controller.bandwidth_hz: 0.000001 Hz is below the accepted 7.958e-5 Hz"
        ),
        "{e}"
    );
}
