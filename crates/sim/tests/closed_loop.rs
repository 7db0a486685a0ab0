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
    // Fig. 8.2: with the inner-dynamics compensation and the prefilter, the nominal x
    // deviation shrinks at least 10x (issue 4).
    let mut compensated = preset("ts1-compensated").unwrap();
    compensated.uncertainty = None;
    compensated.truth = compensated.nominal.clone();
    let comp = run(compensated);
    let comp_mm = comp.summary.tracking_error_mm.max[0];
    assert!(
        comp_mm * 10.0 < arc_mm,
        "compensated {comp_mm} mm vs {arc_mm} mm"
    );
    // With U1 and KP1 the compensation still reduces the arc (Fig. 8.2 vs 8.1 curve C).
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

fn with_scheme(name: &str, scheme: Scheme) -> Summary {
    let mut s = preset(name).unwrap();
    s.controller.scheme = scheme;
    run(s).summary
}

#[test]
fn resolved_position_loop_is_stable_and_accurate_on_both_tests() {
    // Sec. 3.1.4 comparison: the resolved position loop handles the 20 cm step and the circle.
    let ts1 = run(preset("ts1-nominal").unwrap());
    let last = ts1.series.actual_m.last().unwrap();
    assert!((Point3::from(*last) - Point3::new(0.4, 0.149, 0.2)).norm() < 1e-9);
    assert!(
        with_scheme("tc1-kp1", Scheme::ResolvedPosition)
            .tracking_error_after_settle_mm
            .max[1]
            < 0.05
    );
}

#[test]
fn rate_linearized_loop_degrades_away_from_its_linearization_point() {
    // Sec. 3.1.3: a local scheme; linearized once at q_d0 = T_hat^-1(y_d(0)) its loop gain
    // J(q) J_hat^-1(q_d0) drifts from identity along the trajectory. Measured: a larger TS1 arc and
    // a TC1 error of millimetres instead of hundredths; it still converges (integrator).
    let resolved_arc = with_scheme("ts1-nominal", Scheme::ResolvedPosition)
        .tracking_error_mm
        .max[0];
    let rate = with_scheme("ts1-nominal", Scheme::RateLinearized);
    assert!(rate.tracking_error_mm.max[0] > resolved_arc);
    let tc1 = with_scheme("tc1-kp1", Scheme::RateLinearized).tracking_error_after_settle_mm;
    assert!(tc1.max[1] > 10.0 * 0.05, "{}", tc1.max[1]);
}

#[test]
fn position_linearized_loop_is_stable_on_both_tests() {
    // Sec. 3.1.4: the Cartesian regulator's output goes through T_hat^-1. On these tests it stays
    // stable and, with exact inverse kinematics, about as accurate as the resolved position loop.
    let ts1 = with_scheme("ts1-nominal", Scheme::PositionLinearized);
    assert!(ts1.tracking_error_after_settle_mm.rms[2] < 50.0);
    let tc1 = with_scheme("tc1-kp1", Scheme::PositionLinearized).tracking_error_after_settle_mm;
    assert!(tc1.max[1] < 0.1, "{}", tc1.max[1]);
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
fn target_beyond_joint_limits_does_not_wind_up() {
    // Issue 4: a target outside the joint limits gives no windup, no NaN and a warning.
    // q1 limited to +-10 deg; the waypoints go out to q1 ~ 20 deg and come back.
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
    let out = run(s);
    assert!(!out.summary.warnings.is_empty());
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
    assert!(e < 1e-5, "error after recovery {e} m");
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
