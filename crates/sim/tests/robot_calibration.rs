//! Robot kinematic calibration with the simulated ultrasound sensor (thesis Ch. 1, Sec. 7.3;
//! issue 10). `cargo test -p ultrapose-sim --release --test robot_calibration -- --nocapture`
//! prints the measured numbers quoted in the module docs of `robot_calibration`.

#![allow(clippy::needless_range_loop)] // index-parallel loops over p1..p6 read best

use nalgebra::{Matrix3, Vector3};
use ultrapose_kinematics::calibration::CalibrationOptions;
use ultrapose_kinematics::{Configuration, KinematicErrorParams, KinematicsError, Puma600};
use ultrapose_sim::SimError;
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, ErrorMap, ErrorMapFamily, RecordingOptions, SensorLayout,
    SpreadOptions, calibrate_puma, cheapest_design, circle_kinematic_error, compensation_at_speed,
    compensation_in_closed_loop, design_study, pose_measurement_covariance,
    predicted_parameter_std, record_error_map, simulate_plan,
};
use ultrapose_sim::trajectory::Circle;
use ultrapose_turbulence::realize::NoiseSet;

/// Acceptance of issue 10: lengths within 0.2 mm, angle offsets within 0.02 deg.
const LENGTH_TOL_M: f64 = 0.2e-3;
const ANGLE_TOL_RAD: f64 = 0.02 * std::f64::consts::PI / 180.0;

fn default_plan(nominal: &Puma600, layout: &SensorLayout) -> CalibrationPlan {
    CalibrationPlan::spread(nominal, layout, 20, 40.0, &SpreadOptions::default()).unwrap()
}

/// The spread plan stays in the box, away from the singularities and the microphones, and
/// uses both elbow configurations.
#[test]
fn spread_plan_respects_its_constraints() {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let opts = SpreadOptions::default();
    let plan = default_plan(&nominal, &layout);
    assert_eq!(plan.poses.len(), 20);
    let mut elbows = std::collections::HashSet::new();
    for q in &plan.poses {
        let q = Vector3::from(*q);
        let y = nominal.forward(&q);
        let d = y - layout.references[0];
        assert!((0..3).all(|j| d[j].abs() <= opts.half_extent_m[j]));
        let s = nominal.singularity_distances(&y);
        assert!(
            s.shoulder_m >= opts.singularity_margin_m && s.elbow_m >= opts.singularity_margin_m
        );
        assert!(
            layout
                .microphones
                .iter()
                .all(|m| (m - y).norm() >= opts.min_mic_distance_m)
        );
        elbows.insert(nominal.configuration(&q).unwrap().elbow);
    }
    assert_eq!(elbows.len(), 2, "elbow up and down both used");
    // 20 x (40 s + 5 s move).
    assert!((plan.total_time_s() - 900.0).abs() < 1e-9);
}

/// The dwell-average covariance is honest: the normalized squared position errors of all
/// simulated poses average to 3 (chi-square, 3 dof). 4 seeds x 20 poses = 80 poses per
/// mode; the sd of the mean of chi2/3 for independent poses is sqrt(2/3/80) = 0.09; we
/// allow 0.3 because consecutive dwells are weakly correlated (module docs).
#[test]
fn pose_covariances_are_honest() {
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let layout = SensorLayout::thesis_tc1();
    let plan = default_plan(&nominal, &layout);
    for handling in [
        AtmosphereHandling::ReferenceKriging,
        AtmosphereHandling::ReferenceInverseSpeed,
        AtmosphereHandling::Known,
    ] {
        let mut nees = 0.0;
        let mut n = 0;
        let mut err_sq = 0.0;
        for seed in 0..4 {
            for p in simulate_plan(&truth, &layout, &plan, handling, seed).unwrap() {
                let e = p.position_m - p.true_position_m;
                nees += (e.transpose() * p.covariance_m2.try_inverse().unwrap() * e)[(0, 0)] / 3.0;
                err_sq += e.norm_squared() / 3.0;
                n += 1;
            }
        }
        let nees = nees / n as f64;
        println!(
            "{handling:?}: per-axis RMS position error of a 38 s average {:.4} mm, mean NEES/3 = {nees:.3}",
            (err_sq / n as f64).sqrt() * 1e3
        );
        assert!(
            (nees - 1.0).abs() < 0.3,
            "{handling:?}: mean NEES/3 = {nees}"
        );
    }
}

/// Acceptance: KP1 and KP2 recovered with NC1 to 0.2 mm / 0.02 deg, the true values inside 3
/// reported sd, over 3 seeds each; then the open-loop TC1 error drops from millimetres to the
/// sensor noise level.
#[test]
fn kp1_and_kp2_are_recovered_and_tc1_error_drops() {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let plan = default_plan(&nominal, &layout);
    let mut worst_z: f64 = 0.0;
    for (name, kp) in [
        ("KP1", KinematicErrorParams::kp1()),
        ("KP2", KinematicErrorParams::kp2()),
    ] {
        let truth = nominal.with_errors(&kp);
        let seeds = if name == "KP1" { 0..3 } else { 100..103 };
        for seed in seeds {
            let meas = simulate_plan(
                &truth,
                &layout,
                &plan,
                AtmosphereHandling::ReferenceKriging,
                seed,
            )
            .unwrap();
            let fit = calibrate_puma(&nominal, &meas, &CalibrationOptions::default()).unwrap();
            let want = kp.as_array();
            let mut line = format!(
                "{name} seed {seed}: chi2/dof {:.2};",
                fit.reduced_chi_square().unwrap()
            );
            for i in 0..6 {
                let e = fit.estimate[i] - want[i];
                let z = e / fit.std[i];
                worst_z = worst_z.max(z.abs());
                let (tol, unit, scale) = if i < 3 {
                    (LENGTH_TOL_M, "mm", 1e3)
                } else {
                    (ANGLE_TOL_RAD, "deg", 180.0 / std::f64::consts::PI)
                };
                line += &format!(
                    " p{} err {:+.4} {unit} (sd {:.4}, z {:+.2})",
                    i + 1,
                    e * scale,
                    fit.std[i] * scale,
                    z
                );
                assert!(
                    e.abs() < tol,
                    "{name} seed {seed} p{}: error {e:e} above {tol:e}",
                    i + 1
                );
                assert!(
                    z.abs() < 3.0,
                    "{name} seed {seed} p{}: {z:.2} sd off",
                    i + 1
                );
            }
            println!("{line}");
            // After calibration: the open-loop TC1 error with the calibrated inverse.
            if seed % 100 == 0 {
                let calibrated = nominal.with_errors(&KinematicErrorParams::from_array(
                    fit.estimate[..6].try_into().unwrap(),
                ));
                let before =
                    circle_kinematic_error(&truth, &nominal, &Circle::TC1, Configuration::LEFT_UP)
                        .unwrap();
                let after = circle_kinematic_error(
                    &truth,
                    &calibrated,
                    &Circle::TC1,
                    Configuration::LEFT_UP,
                )
                .unwrap();
                println!(
                    "{name} TC1 kinematic error: before max |e| {:.3} mm (RMS per axis {:.3?}), after max |e| {:.4} mm (RMS per axis {:.4?})",
                    before.max_norm_mm, before.rms_mm, after.max_norm_mm, after.rms_mm
                );
                assert!(before.max_norm_mm > 2.0);
                // Sensor noise level: about 0.1 mm per axis (Table 8.4); calibrated below it.
                assert!(
                    after.max_norm_mm < 0.1,
                    "after calibration {} mm",
                    after.max_norm_mm
                );
            }
        }
    }
    println!("largest |error| / sd over 36 estimates: {worst_z:.2}");
}

/// A plan whose poses share one elbow angle cannot identify p5, p6: the simulated plan
/// gets a message naming them.
#[test]
fn fixed_elbow_plan_is_refused_with_the_parameters_named() {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let mut plan = default_plan(&nominal, &layout);
    plan.poses.truncate(8);
    for q in &mut plan.poses {
        q[2] = 1.2;
    }
    plan.dwell_s = 10.0;
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let meas = simulate_plan(
        &truth,
        &layout,
        &plan,
        AtmosphereHandling::ReferenceKriging,
        1,
    )
    .unwrap();
    let err = calibrate_puma(&nominal, &meas, &CalibrationOptions::default()).unwrap_err();
    let text = err.to_string();
    println!("{text}");
    assert!(matches!(
        err,
        SimError::Calibration(KinematicsError::Unidentifiable { .. })
    ));
    assert!(
        text.contains("p5 (q2 encoder offset)") && text.contains("p6 (q3 encoder offset)"),
        "{text}"
    );
    // The design tool refuses the same plan before anything is run.
    let e =
        predicted_parameter_std(&nominal, &layout, &plan, AtmosphereHandling::Known).unwrap_err();
    assert!(e.to_string().contains("p5"));
}

/// Plan design: the predicted sd falls with stand-still time (slower than 1/sqrt(T) below
/// the ~30 s turbulence time, as 1/sqrt(T) above it) and with the number of poses; the
/// cheapest plan meeting the target is found; the prediction matches the simulated
/// scatter.
#[test]
fn plan_design_trade_off() {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let dwells = [5.0, 10.0, 20.0, 40.0, 80.0, 160.0];
    let counts = [8, 12, 20, 40];
    let table = design_study(
        &nominal,
        &layout,
        AtmosphereHandling::ReferenceKriging,
        &counts,
        &dwells,
        &SpreadOptions::default(),
    )
    .unwrap();
    println!("poses dwell_s total_s  max_len_sd_mm max_ang_sd_deg");
    for p in &table {
        println!(
            "{:5} {:7.0} {:7.0} {:13.4} {:14.5}",
            p.n_poses,
            p.dwell_s,
            p.total_time_s,
            p.max_length_std_m * 1e3,
            p.max_angle_std_rad.to_degrees()
        );
    }
    for c in counts {
        let row: Vec<_> = table.iter().filter(|p| p.n_poses == c).collect();
        for w in row.windows(2) {
            assert!(w[1].max_length_std_m < w[0].max_length_std_m);
        }
    }
    for d in dwells {
        let col: Vec<_> = table.iter().filter(|p| p.dwell_s == d).collect();
        assert!(col.last().unwrap().max_length_std_m < col[0].max_length_std_m);
    }
    // Target: 3 sd inside the acceptance (0.2 mm, 0.02 deg).
    let best = cheapest_design(&table, LENGTH_TOL_M / 3.0, ANGLE_TOL_RAD / 3.0).unwrap();
    println!(
        "cheapest plan with 3 sd inside 0.2 mm / 0.02 deg: {} poses x {} s = {} s",
        best.n_poses, best.dwell_s, best.total_time_s
    );
    assert!(best.total_time_s < 1800.0);
    // Averaging: from 5 s to 10 s the position sd shrinks by much less than sqrt(2)
    // (correlated turbulence); from 80 s to 160 s by about sqrt(2).
    let plan = |d: f64| {
        CalibrationPlan::spread(&nominal, &layout, 8, d, &SpreadOptions::default()).unwrap()
    };
    let y = layout.references[0] + Vector3::new(0.1, -0.1, 0.1);
    let sd = |d: f64| {
        let c: Matrix3<f64> =
            pose_measurement_covariance(&layout, &plan(d), AtmosphereHandling::Known, &y).unwrap();
        c.trace().sqrt()
    };
    let short = sd(5.0) / sd(10.0);
    let long = sd(80.0) / sd(160.0);
    println!("position sd ratio 5 s/10 s = {short:.3}, 80 s/160 s = {long:.3}");
    assert!(short < 1.3 && long > 1.3 && long < 1.45);
}

/// Nonparametric calibration (Sec. 7.3): TC1 recorded at 1/5 speed through the sensor and
/// EKF, compensated at full speed: the kinematic error falls by at least 10x.
#[test]
fn nonparametric_compensation_at_speed() {
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let map = record_error_map(
        &truth,
        &nominal,
        &Circle::TC1,
        Configuration::LEFT_UP,
        NoiseSet::NC1,
        0,
        &RecordingOptions::default(),
    )
    .unwrap();
    let r = compensation_at_speed(&truth, &nominal, &Circle::TC1, Configuration::LEFT_UP, &map)
        .unwrap();
    println!(
        "TC1-KP1 at speed: max |e| {:.3} mm -> {:.4} mm ({:.1}x), RMS per axis {:.3?} -> {:.4?} mm",
        r.uncompensated.max_norm_mm,
        r.compensated.max_norm_mm,
        r.reduction_max_norm,
        r.uncompensated.rms_mm,
        r.compensated.rms_mm
    );
    assert!(r.reduction_max_norm >= 10.0);
    // The same map in the closed loop at speed: the complete system's circle (TC1-KP1-NC1's
    // controller, plant and U1 with g = 0.1) with the nominal kinematics fed back, corrected
    // by the map. The error left is the map's residual plus the loop's own dynamic error.
    let scenario = ultrapose_sim::preset("tc1-kp1-nc1").unwrap();
    let closed = compensation_in_closed_loop(&scenario, &map).unwrap();
    println!(
        "TC1-KP1 closed loop at speed: max |y_c - y_d| {:.3} mm -> {:.4} mm ({:.1}x)",
        closed.uncompensated.max_norm_mm, closed.compensated.max_norm_mm, closed.reduction_max_norm
    );
    // Uncompensated, the loop reproduces the kinematic error (it closes on T_hat).
    assert!(
        (closed.uncompensated.max_norm_mm - r.uncompensated.max_norm_mm).abs()
            < 0.05 * r.uncompensated.max_norm_mm,
        "{closed:?} vs {r:?}"
    );
    assert!(closed.reduction_max_norm >= 10.0, "{closed:?}");
}

/// A family of circles (radii 180 and 220 mm) recorded slowly; the map for the 200 mm TC1 is
/// interpolated and still compensates at speed.
#[test]
fn nonparametric_family_interpolation() {
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&KinematicErrorParams::kp2());
    let member = |r: f64| Circle {
        radius_m: r,
        ..Circle::TC1
    };
    let opts = RecordingOptions {
        slowdown: 3.0,
        ..RecordingOptions::default()
    };
    let members = [0.18, 0.22]
        .iter()
        .map(|&r| {
            let map = record_error_map(
                &truth,
                &nominal,
                &member(r),
                Configuration::LEFT_UP,
                NoiseSet::NC1,
                7,
                &opts,
            )
            .unwrap();
            (r, map)
        })
        .collect();
    let family = ErrorMapFamily::new(members).unwrap();
    let r = compensation_at_speed(
        &truth,
        &nominal,
        &Circle::TC1,
        Configuration::LEFT_UP,
        &family.at(0.20),
    )
    .unwrap();
    println!(
        "TC1-KP2 from the interpolated family map: max |e| {:.3} mm -> {:.4} mm ({:.1}x)",
        r.uncompensated.max_norm_mm, r.compensated.max_norm_mm, r.reduction_max_norm
    );
    assert!(r.reduction_max_norm >= 5.0);
}

/// The predicted parameter sd (plan design) matches the scatter of the simulated estimates
/// over 40 seeds, for a short-dwell plan (consecutive dwells correlated) and a long one.
/// The sd of a sample sd over 40 draws is 11 %: the ratio must lie in [0.67, 1.33] (3 sd).
/// With 300 seeds (edit `seeds`; about 10 s) the ratios are 1.01-1.06 (8 x 5 s) and
/// 0.98-1.07 (20 x 40 s): the neglected correlation between consecutive dwells costs at most
/// a few per cent.
#[test]
fn predicted_std_matches_the_simulated_scatter() {
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let layout = SensorLayout::thesis_tc1();
    let want = KinematicErrorParams::kp1().as_array();
    for (n, dwell) in [(8, 5.0), (20, 40.0)] {
        let plan = CalibrationPlan::spread(&nominal, &layout, n, dwell, &SpreadOptions::default())
            .unwrap();
        let handling = AtmosphereHandling::ReferenceKriging;
        let predicted = predicted_parameter_std(&nominal, &layout, &plan, handling).unwrap();
        let mut sq = [0.0; 6];
        let seeds = 40;
        for seed in 0..seeds {
            let meas = simulate_plan(&truth, &layout, &plan, handling, 1000 + seed).unwrap();
            let fit = calibrate_puma(&nominal, &meas, &CalibrationOptions::default()).unwrap();
            for i in 0..6 {
                sq[i] += (fit.estimate[i] - want[i]).powi(2);
            }
        }
        let ratios: Vec<f64> = (0..6)
            .map(|i| (sq[i] / seeds as f64).sqrt() / predicted[i])
            .collect();
        println!("{n} poses x {dwell} s: empirical / predicted sd of p1..p6 = {ratios:.2?}");
        for (i, r) in ratios.iter().enumerate() {
            assert!(
                (0.67..1.33).contains(r),
                "{n} x {dwell} s p{}: ratio {r:.2}",
                i + 1
            );
        }
    }
}

fn plan_error_field(e: SimError) -> (String, String) {
    match e {
        SimError::InvalidCalibrationPlan { field, message } => (field, message),
        other => panic!("unexpected {other:?}"),
    }
}

/// The spread plan is validated with the timing of its options, not the default 2 s settling:
/// a 0.5 s dwell with no settling is a valid plan.
#[test]
fn spread_uses_the_timing_of_its_options() {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let opts = SpreadOptions {
        settle_s: 0.0,
        move_s: 1.0,
        ..SpreadOptions::default()
    };
    let plan = CalibrationPlan::spread(&nominal, &layout, 4, 0.5, &opts).unwrap();
    assert_eq!((plan.settle_s, plan.move_s, plan.dwell_s), (0.0, 1.0, 0.5));
    // A settling time at or above the dwell is still refused, naming settle_s.
    let bad = SpreadOptions {
        settle_s: 0.5,
        ..SpreadOptions::default()
    };
    let (field, message) =
        plan_error_field(CalibrationPlan::spread(&nominal, &layout, 4, 0.5, &bad).unwrap_err());
    assert_eq!(field, "settle_s", "{message}");
}

/// Plan values beyond their ranges are refused, naming the field and the range, before any
/// allocation or simulation (dwell_s = 1e9 used to abort, sample_rate_hz = 1e9 to hang).
#[test]
fn plan_values_have_upper_bounds() {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let base =
        CalibrationPlan::spread(&nominal, &layout, 3, 10.0, &SpreadOptions::default()).unwrap();
    type Change = fn(&mut CalibrationPlan);
    let cases: [(&str, Change); 5] = [
        ("dwell_s", |p| p.dwell_s = 1e9),
        ("move_s", |p| p.move_s = 1e12),
        ("sample_rate_hz", |p| p.sample_rate_hz = 1e9),
        ("reference_rate_hz", |p| p.reference_rate_hz = 1e9),
        ("poses", |p| p.poses = vec![p.poses[0]; 1001]),
    ];
    for (want, change) in cases {
        let mut plan = base.clone();
        change(&mut plan);
        let (field, message) = plan_error_field(plan.validate().unwrap_err());
        assert_eq!(field, want, "{message}");
        assert!(message.contains("accepted"), "{field}: {message}");
        let (field, _) = plan_error_field(
            simulate_plan(&nominal, &layout, &plan, AtmosphereHandling::Known, 0).unwrap_err(),
        );
        assert_eq!(field, want);
    }
    // Within every range but too many readings in all: the total is capped.
    let mut plan = base.clone();
    plan.poses = vec![plan.poses[0]; 1000];
    plan.dwell_s = 3600.0;
    plan.sample_rate_hz = 1000.0;
    let (field, message) = plan_error_field(plan.validate().unwrap_err());
    assert!(
        field.contains("sample_rate_hz") && message.contains("1e8"),
        "{field}: {message}"
    );
    // Valid readings but a noise realization too large for memory: refused, not aborted.
    let mut plan = base.clone();
    plan.poses = vec![plan.poses[0]; 1000];
    plan.dwell_s = 3600.0;
    plan.move_s = 3600.0;
    plan.sample_rate_hz = 1.0;
    plan.reference_rate_hz = 1.0;
    plan.validate().unwrap();
    let (field, message) = plan_error_field(
        simulate_plan(&nominal, &layout, &plan, AtmosphereHandling::Known, 0).unwrap_err(),
    );
    assert!(
        field.contains("dwell_s") && message.contains("1e7"),
        "{field}: {message}"
    );
}

/// A NaN or far-away sensor centre is refused naming the microphone, not reported as a
/// covariance that is not positive definite.
#[test]
fn sensor_positions_must_be_finite_and_in_range() {
    let nominal = Puma600::nominal();
    let good = SensorLayout::thesis_tc1();
    let plan =
        CalibrationPlan::spread(&nominal, &good, 3, 10.0, &SpreadOptions::default()).unwrap();
    for centre in [
        nalgebra::Point3::new(f64::NAN, 0.0, 0.0),
        nalgebra::Point3::new(1e200, 0.0, 0.0),
    ] {
        let layout = SensorLayout::thesis(centre, NoiseSet::NC1);
        for result in [
            simulate_plan(&nominal, &layout, &plan, AtmosphereHandling::Known, 0).map(|_| ()),
            predicted_parameter_std(&nominal, &layout, &plan, AtmosphereHandling::Known)
                .map(|_| ()),
        ] {
            let (field, message) = plan_error_field(result.unwrap_err());
            assert_eq!(field, "microphones[0]", "{message}");
            assert!(message.contains("[-1000, 1000] m"), "{message}");
        }
    }
}

/// Poses outside the robot's joint limits or beyond the sensor's range are refused by name.
#[test]
fn plan_poses_are_checked_against_the_limits_and_the_sensor() {
    let nominal = Puma600::nominal();
    let layout = SensorLayout::thesis_tc1();
    let mut plan =
        CalibrationPlan::spread(&nominal, &layout, 3, 10.0, &SpreadOptions::default()).unwrap();
    plan.poses[1][0] = 100.0;
    plan.validate().unwrap();
    let (field, message) = plan_error_field(
        simulate_plan(&nominal, &layout, &plan, AtmosphereHandling::Known, 0).unwrap_err(),
    );
    assert_eq!(field, "poses[1]", "{message}");
    assert!(message.contains("joint 1 = 100"), "{message}");
    // q1 = 2.7 rad (inside +-160 deg): the wrist behind the base, 2.1 m from microphone 1
    // at (1.5, 0.149, 0) m.
    plan.poses[1] = [2.7, 0.3, -0.5];
    let (field, message) = plan_error_field(
        predicted_parameter_std(&nominal, &layout, &plan, AtmosphereHandling::Known).unwrap_err(),
    );
    assert_eq!(field, "poses[1]", "{message}");
    assert!(
        message.contains("beyond the sensor's range 2 m"),
        "{message}"
    );
}

/// A family's errors name the member by its 0-based position as given (not in sorted order).
#[test]
fn error_map_family_errors_name_the_member_as_given() {
    let map = |harmonics: usize| ErrorMap {
        harmonics,
        coefficients: std::array::from_fn(|_| vec![0.0; 2 * harmonics + 1]),
    };
    let field = |e: SimError| match e {
        SimError::InvalidCalibrationPlan { field, message } => format!("{field}: {message}"),
        other => panic!("unexpected {other:?}"),
    };
    let e = ErrorMapFamily::new(vec![(0.3, map(2)), (0.1, map(2)), (0.3, map(2))]).unwrap_err();
    let shown = field(e);
    assert!(
        shown.starts_with("members[2]:") && shown.contains("repeats that of members[0]"),
        "{shown}"
    );
    let e = ErrorMapFamily::new(vec![(0.3, map(2)), (f64::NAN, map(2))]).unwrap_err();
    assert!(field(e).starts_with("members[1]:"));
    let e = ErrorMapFamily::new(vec![(0.3, map(2)), (0.1, map(3))]).unwrap_err();
    assert!(field(e).starts_with("members[1]:"));
    // Sorted by parameter.
    let f = ErrorMapFamily::new(vec![(0.3, map(1)), (0.1, map(1))]).unwrap();
    assert_eq!(f.at(0.0), map(1));
}

/// An installation whose far microphone puts part of the default box out of range: the
/// spread keeps only poses within the sensor's range of every microphone (the plan passes
/// `check_poses`), inside the box about `centre_m`.
#[test]
fn spread_keeps_poses_within_range_of_an_installation() {
    let nominal = Puma600::nominal();
    let centre = nalgebra::Point3::new(0.5, 0.2, 0.0);
    let layout = SensorLayout {
        microphones: vec![
            nalgebra::Point3::new(1.5, 0.2, 0.8),
            nalgebra::Point3::new(0.5, 1.3, 0.9),
            nalgebra::Point3::new(-0.4, 0.1, 1.0),
            nalgebra::Point3::new(0.5, -0.9, 1.6),
        ],
        references: vec![],
        atmosphere: ultrapose_acoustics::atmosphere::InverseSpeedModel {
            reference_m: centre,
            n_r_s_per_m: 1.0 / 345.0,
            n_grad_s_per_m2: 0.0,
        },
        noise_set: NoiseSet::NC1,
        room_noise: None,
    };
    let opts = SpreadOptions {
        centre_m: Some(centre),
        ..SpreadOptions::default()
    };
    let plan = CalibrationPlan::spread(&nominal, &layout, 30, 10.0, &opts).unwrap();
    plan.check_poses(&nominal, &layout).unwrap();
    let mut farthest: f64 = 0.0;
    for q in &plan.poses {
        let y = nominal.forward(&Vector3::from(*q));
        assert!((y - centre).amax() <= 0.3 + 1e-12, "{y}");
        farthest = farthest.max((layout.microphones[3] - y).norm());
    }
    // The box reaches 2.2 m from the fourth microphone; the plan stops at its 2 m range.
    assert!(farthest <= 2.0 && farthest > 1.8, "{farthest}");
    simulate_plan(&nominal, &layout, &plan, AtmosphereHandling::Known, 1).unwrap();
}

/// Recorded stand-still averages without noise: the fix is the sender, its covariance the
/// plan's model covariance (same window and reading counts) for every atmosphere handling;
/// a microphone left out gives the 3-microphone fix, and bad averages are refused by name.
#[test]
fn fix_stand_still_agrees_with_the_plan_model() {
    use ultrapose_acoustics::tof::inverse_velocity_tof;
    use ultrapose_sim::robot_calibration::{ChannelAverage, StandStillAverages, fix_stand_still};
    let layout = SensorLayout::thesis_tc1();
    let plan = CalibrationPlan {
        poses: vec![[0.1, -0.5, 1.0]],
        dwell_s: 40.0,
        settle_s: 2.0,
        move_s: 5.0,
        sample_rate_hz: 50.0,
        reference_rate_hz: 2.0,
    };
    let sender = nalgebra::Point3::new(0.62, 0.21, 0.05);
    let avg = |s: &nalgebra::Point3<f64>, m: &nalgebra::Point3<f64>, n: usize| {
        Some(ChannelAverage {
            tof_s: inverse_velocity_tof(&layout.atmosphere, s, m),
            readings: n,
        })
    };
    let averages = StandStillAverages {
        window_s: plan.window_s(),
        moving: layout
            .microphones
            .iter()
            .map(|m| avg(&sender, m, plan.readings_per_pose()))
            .collect(),
        reference: layout
            .microphones
            .iter()
            .map(|m| avg(&layout.references[0], m, plan.reference_readings_per_pose()))
            .collect(),
    };
    let prior = nalgebra::Point3::new(0.5, 0.15, 0.0);
    for handling in [
        AtmosphereHandling::Known,
        AtmosphereHandling::ReferenceInverseSpeed,
        AtmosphereHandling::ReferenceKriging,
    ] {
        let fix = fix_stand_still(&layout, handling, &averages, &prior).unwrap();
        assert!(
            (fix.position_m - sender).norm() < 1e-9,
            "{handling:?}: {fix:?}"
        );
        let model = pose_measurement_covariance(&layout, &plan, handling, &sender).unwrap();
        assert!(
            (fix.covariance_m2 - model).norm() < 1e-9 * model.norm(),
            "{handling:?}: {} vs {model}",
            fix.covariance_m2
        );
        assert_eq!((fix.microphones.len(), fix.degrees_of_freedom), (3, 0));
        assert!(fix.chi_square < 1e-12);
    }
    // Two microphones are not enough; NaN and a wrong length are refused by name.
    let mut two = averages.clone();
    two.moving[1] = None;
    let e = fix_stand_still(&layout, AtmosphereHandling::Known, &two, &prior).unwrap_err();
    assert!(e.to_string().contains("2 microphones heard"), "{e}");
    let mut nan = averages.clone();
    nan.moving[2] = Some(ChannelAverage {
        tof_s: f64::NAN,
        readings: 3,
    });
    let e = fix_stand_still(&layout, AtmosphereHandling::Known, &nan, &prior).unwrap_err();
    assert!(e.to_string().contains("moving[2]"), "{e}");
    let mut short = averages.clone();
    short.reference.pop();
    let e = fix_stand_still(
        &layout,
        AtmosphereHandling::ReferenceKriging,
        &short,
        &prior,
    )
    .unwrap_err();
    assert!(e.to_string().contains("reference: 2 averages"), "{e}");
    let none = StandStillAverages {
        reference: vec![None; 3],
        ..averages
    };
    let e =
        fix_stand_still(&layout, AtmosphereHandling::ReferenceKriging, &none, &prior).unwrap_err();
    assert!(e.to_string().contains("no reference reading"), "{e}");
}
