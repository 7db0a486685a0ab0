//! Parametric calibration (thesis Sec. 7.3): parameter Jacobians against central differences,
//! recovery of Table 8.2's KP1/KP2 from exact and from noisy rows, honest covariances,
//! identifiability messages.

use nalgebra::{Matrix3, Matrix3xX, Point3, Vector3};
use proptest::prelude::*;
use ultrapose_kinematics::calibration::{
    CalibrationModel, CalibrationOptions, DhCalibrationModel, Observation, PumaCalibrationModel,
    SensorFrameModel, calibrate, identifiability, predicted_covariance,
};
use ultrapose_kinematics::{KinematicErrorParams, KinematicsError, Puma600};

/// Standard normal samples (splitmix64 + Box-Muller; the kinematics crate has no RNG
/// dependency and needs none for this).
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn sample(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Central-difference Jacobian of `model` at `(params, q)`, step `h`.
fn numeric_jacobian<M: CalibrationModel>(
    model: &M,
    params: &[f64],
    q: &[f64],
    h: f64,
) -> Matrix3xX<f64> {
    let n = params.len();
    let mut j = Matrix3xX::zeros(n);
    for i in 0..n {
        let mut a = params.to_vec();
        let mut b = params.to_vec();
        a[i] += h;
        b[i] -= h;
        let d = (model.evaluate(&a, q, None).unwrap() - model.evaluate(&b, q, None).unwrap())
            / (2.0 * h);
        j.set_column(i, &d);
    }
    j
}

fn analytic<M: CalibrationModel>(model: &M, params: &[f64], q: &[f64]) -> Matrix3xX<f64> {
    let mut j = Matrix3xX::zeros(params.len());
    model.evaluate(params, q, Some(&mut j)).unwrap();
    j
}

/// A spread of PUMA poses (left arm, elbow up and down), rad.
fn puma_poses(n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|i| {
            let s = i as f64;
            Vector3::new(
                0.5 * (s * 0.71).sin(),
                -0.5 + 0.45 * (s * 1.37).cos(),
                1.2 + 0.6 * (s * 0.93).sin(),
            )
        })
        .collect()
}

fn rows_from(truth: &Puma600, poses: &[Vector3<f64>], sigma_m: f64, seed: u64) -> Vec<Observation> {
    let mut rng = Normal(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x1234_5678);
    poses
        .iter()
        .map(|q| {
            let noise = Vector3::from_fn(|_, _| rng.sample() * sigma_m);
            Observation::new(
                q.as_slice().to_vec(),
                truth.forward(q) + noise,
                Matrix3::identity() * (sigma_m * sigma_m).max(1e-24),
            )
        })
        .collect()
}

proptest! {
    // Parameter Jacobian of the PUMA model against central differences (h = 1e-6; the
    // truncation error ~h^2 * 0.5 m is ~1e-13, rounding ~1e-16 / 1e-6 = 1e-10: tolerance 1e-8).
    #[test]
    fn puma_parameter_jacobian_matches_differences(
        q1 in -2.5f64..2.5, q2 in -3.0f64..0.5, q3 in -0.5f64..3.5,
        p in proptest::array::uniform6(-0.01f64..0.01),
    ) {
        let model = PumaCalibrationModel::new(Puma600::nominal());
        let q = [q1, q2, q3];
        let d = analytic(&model, &p, &q) - numeric_jacobian(&model, &p, &q, 1e-6);
        prop_assert!(d.amax() < 1e-8, "max difference {}", d.amax());
    }

    // The same for all 16 DH parameters of the PUMA as a chain, and for the sensor frame
    // wrapper (tolerance as above).
    #[test]
    fn dh_and_sensor_frame_jacobians_match_differences(
        q1 in -2.5f64..2.5, q2 in -3.0f64..0.5, q3 in -0.5f64..3.5,
        scale in -0.01f64..0.01,
    ) {
        let dh = DhCalibrationModel::all(Puma600::nominal().to_dh_chain());
        let n = dh.parameters().len();
        prop_assert_eq!(n, 16);
        let p: Vec<f64> = (0..n).map(|i| scale * ((i as f64) * 1.3).sin()).collect();
        let q = [q1, q2, q3];
        let d = analytic(&dh, &p, &q) - numeric_jacobian(&dh, &p, &q, 1e-6);
        prop_assert!(d.amax() < 1e-8, "DH max difference {}", d.amax());

        let framed = SensorFrameModel::new(PumaCalibrationModel::new(Puma600::nominal()));
        let p: Vec<f64> = (0..12).map(|i| scale * ((i as f64) * 0.7).cos()).collect();
        let d = analytic(&framed, &p, &q) - numeric_jacobian(&framed, &p, &q, 1e-6);
        prop_assert!(d.amax() < 1e-8, "sensor frame max difference {}", d.amax());
    }
}

/// The DH model of the PUMA chain and the closed-form PUMA model agree where they overlap:
/// links[2].d is p1, links[2].a_prev is p2, links[3].d is p3, theta of links[0..3] are p4..p6
/// (array positions count from 0).
#[test]
fn dh_model_reproduces_the_puma_parameters() {
    let dh = DhCalibrationModel::all(Puma600::nominal().to_dh_chain());
    let puma = PumaCalibrationModel::new(Puma600::nominal());
    let kp = KinematicErrorParams::kp2().as_array();
    let mut p = vec![0.0; 16];
    let names: Vec<&str> = dh.parameters().iter().map(|p| p.name.as_str()).collect();
    for (name, v) in [
        ("links[2].d", kp[0]),
        ("links[2].a_prev", kp[1]),
        ("links[3].d", kp[2]),
        ("links[0].theta", kp[3]),
        ("links[1].theta", kp[4]),
        ("links[2].theta", kp[5]),
    ] {
        p[names.iter().position(|n| *n == name).unwrap()] = v;
    }
    for q in puma_poses(10) {
        let a = dh.evaluate(&p, q.as_slice(), None).unwrap();
        let b = puma.evaluate(&kp, q.as_slice(), None).unwrap();
        assert!((a - b).norm() < 1e-12, "{a} vs {b}");
    }
}

/// Exact rows recover KP1 and KP2 to rounding (1e-10 m / rad: Gauss-Newton on a smooth,
/// nearly linear problem).
#[test]
fn exact_rows_recover_table_8_2() {
    let nominal = Puma600::nominal();
    let model = PumaCalibrationModel::new(nominal.clone());
    for kp in [KinematicErrorParams::kp1(), KinematicErrorParams::kp2()] {
        let rows = rows_from(&nominal.with_errors(&kp), &puma_poses(15), 0.0, 1);
        let fit = calibrate(&model, &[0.0; 6], &rows, &CalibrationOptions::default()).unwrap();
        for (i, (got, want)) in fit.estimate.iter().zip(kp.as_array()).enumerate() {
            assert!((got - want).abs() < 1e-10, "p{}: {got} vs {want}", i + 1);
        }
        assert!(fit.residual_rms_m < 1e-12);
        assert!(fit.identifiability.unidentifiable.is_empty());
    }
}

/// With 0.1 mm white noise per axis the estimate scatters as its covariance says: over 200
/// seeds the mean normalized squared error (chi-square with 6 dof / 6) is 1 within 4 sd of
/// its sampling error (sd of the mean = sqrt(2/6/200) = 0.041), and every parameter's
/// empirical sd matches the reported one within 15 % (sd of a sample sd over 200 draws is
/// 5 %: 3 sd).
#[test]
fn covariance_is_honest_over_seeds() {
    let nominal = Puma600::nominal();
    let model = PumaCalibrationModel::new(nominal.clone());
    let kp = KinematicErrorParams::kp1();
    let truth = nominal.with_errors(&kp);
    let poses = puma_poses(20);
    let sigma = 1e-4;
    let n_seeds = 200;
    let mut nees = 0.0;
    let mut sq = [0.0; 6];
    let mut reported = [0.0; 6];
    for seed in 0..n_seeds {
        let rows = rows_from(&truth, &poses, sigma, seed);
        let fit = calibrate(&model, &[0.0; 6], &rows, &CalibrationOptions::default()).unwrap();
        let e = nalgebra::DVector::from_iterator(
            6,
            fit.estimate.iter().zip(kp.as_array()).map(|(a, b)| a - b),
        );
        let cov = nalgebra::DMatrix::from_fn(6, 6, |i, j| fit.covariance[i][j]);
        nees += (e.transpose() * cov.try_inverse().unwrap() * &e)[(0, 0)] / 6.0;
        for (s, ei) in sq.iter_mut().zip(e.iter()) {
            *s += ei * ei;
        }
        reported.copy_from_slice(&fit.std[..6]);
        let reduced = fit.reduced_chi_square().unwrap();
        assert!(reduced > 0.3 && reduced < 2.5);
    }
    let nees = nees / n_seeds as f64;
    assert!((nees - 1.0).abs() < 4.0 * 0.041, "mean NEES / dof = {nees}");
    for i in 0..6 {
        let emp = (sq[i] / n_seeds as f64).sqrt();
        assert!(
            (emp / reported[i] - 1.0).abs() < 0.15,
            "p{}: empirical {emp}, reported {}",
            i + 1,
            reported[i]
        );
    }
}

/// All poses with the same elbow angle: the upper and lower arm form a rigid triangle, so
/// p2, p3, p5, p6 change only its length and angle (2 dof). The error names the parameters.
#[test]
fn fixed_elbow_plan_names_the_unidentifiable_parameters() {
    let nominal = Puma600::nominal();
    let model = PumaCalibrationModel::new(nominal.clone());
    let poses: Vec<Vector3<f64>> = puma_poses(15)
        .iter()
        .map(|q| Vector3::new(q.x, q.y, 1.3))
        .collect();
    let rows = rows_from(
        &nominal.with_errors(&KinematicErrorParams::kp1()),
        &poses,
        0.0,
        1,
    );
    let err = calibrate(&model, &[0.0; 6], &rows, &CalibrationOptions::default()).unwrap_err();
    match &err {
        KinematicsError::Unidentifiable {
            parameters,
            message,
        } => {
            assert_eq!(parameters, &["p5".to_string(), "p6".to_string()]);
            assert!(message.contains("q2 encoder offset") && message.contains("q3 encoder offset"));
            assert!(
                message.contains("p2") && message.contains("p3"),
                "{message}"
            );
        }
        other => panic!("expected Unidentifiable, got {other:?}"),
    }
    let text = err.to_string();
    assert!(text.contains("cannot identify p5, p6"), "{text}");
    // With the option, the identifiable ones are estimated: p1 and p4 exactly (they do not
    // mix with the triangle), the rest as the best fit on these poses.
    let opts = CalibrationOptions {
        fix_unidentifiable: true,
        ..Default::default()
    };
    let fit = calibrate(&model, &[0.0; 6], &rows, &opts).unwrap();
    assert_eq!(fit.estimated, vec![true, true, true, true, false, false]);
    assert!((fit.estimate[0] - 2e-3).abs() < 1e-10);
    assert!((fit.estimate[3] - 0.3f64.to_radians()).abs() < 1e-10);
    assert!(
        fit.residual_rms_m < 1e-10,
        "the rigid triangle is fitted exactly"
    );
}

/// The full DH set of the PUMA from positions: the check names the parameters positions
/// cannot see (base twist/length of link 1, the wrist's theta, ...) and the rest are
/// recovered when the unidentifiable ones are fixed.
#[test]
fn full_dh_set_reports_unidentifiable_and_fits_the_rest() {
    let nominal = Puma600::nominal();
    let dh = DhCalibrationModel::all(nominal.to_dh_chain());
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let rows = rows_from(&truth, &puma_poses(30), 0.0, 1);
    let report = identifiability(&dh, &[0.0; 16], &rows, &CalibrationOptions::default()).unwrap();
    let bad: Vec<&str> = report
        .unidentifiable
        .iter()
        .map(|u| u.name.as_str())
        .collect();
    // links[0].alpha_prev and a_prev act before joint 1 only through rotations about x and
    // translations along x of the base - identifiable from positions; links[3].theta rotates
    // about the axis through the tool point - no effect.
    assert!(bad.contains(&"links[3].theta"), "{bad:?}");
    assert!(report.rank + bad.len() == 16);
    let err = calibrate(&dh, &[0.0; 16], &rows, &CalibrationOptions::default()).unwrap_err();
    assert!(matches!(err, KinematicsError::Unidentifiable { .. }));
    let opts = CalibrationOptions {
        fix_unidentifiable: true,
        ..Default::default()
    };
    let fit = calibrate(&dh, &[0.0; 16], &rows, &opts).unwrap();
    assert!(
        fit.residual_rms_m < 1e-10,
        "residual {}",
        fit.residual_rms_m
    );
    // The calibrated chain predicts positions at new poses exactly.
    for q in puma_poses(37).iter().skip(30) {
        let y = dh.evaluate(&fit.estimate, q.as_slice(), None).unwrap();
        assert!((y - truth.forward(q)).norm() < 1e-9);
    }
}

/// An unknown sensor frame: the yaw is confounded with p4 (both rotate about the base z).
#[test]
fn sensor_frame_yaw_is_confounded_with_q1_offset() {
    let model = SensorFrameModel::new(PumaCalibrationModel::new(Puma600::nominal()));
    let truth = Puma600::nominal().with_errors(&KinematicErrorParams::kp2());
    let rows = rows_from(&truth, &puma_poses(25), 0.0, 1);
    let err = calibrate(&model, &[0.0; 12], &rows, &CalibrationOptions::default()).unwrap_err();
    match err {
        KinematicsError::Unidentifiable {
            parameters,
            message,
        } => {
            assert_eq!(parameters, vec!["sensor.yaw".to_string()]);
            assert!(message.contains("p4"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

/// The predicted covariance for a plan equals the one a fit reports (same rows, same point).
#[test]
fn predicted_covariance_matches_the_fit() {
    let nominal = Puma600::nominal();
    let model = PumaCalibrationModel::new(nominal.clone());
    let truth = nominal.with_errors(&KinematicErrorParams::kp1());
    let rows = rows_from(&truth, &puma_poses(12), 1e-4, 3);
    let fit = calibrate(&model, &[0.0; 6], &rows, &CalibrationOptions::default()).unwrap();
    let pred =
        predicted_covariance(&model, &fit.estimate, &rows, &CalibrationOptions::default()).unwrap();
    for i in 0..6 {
        assert!((pred[(i, i)].sqrt() / fit.std[i] - 1.0).abs() < 1e-9);
    }
}

/// Bad rows get errors that name the row and field.
#[test]
fn invalid_rows_are_reported_by_field() {
    let model = PumaCalibrationModel::new(Puma600::nominal());
    let good = Observation::new(
        vec![0.1, -0.5, 1.3],
        Point3::new(0.5, 0.1, 0.0),
        Matrix3::identity() * 1e-8,
    );
    let mut bad_cov = good.clone();
    bad_cov.covariance_m2 = Matrix3::from_diagonal(&Vector3::new(1e-8, -1e-8, 1e-8));
    let mut bad_len = good.clone();
    bad_len.joints.pop();
    // A covariance of (1e-160 m)^2 passes Cholesky but is numerically singular: refused up
    // front, not as "its Cholesky factor is singular" of an invalid robot description.
    let mut tiny = good.clone();
    tiny.covariance_m2 = Matrix3::identity() * 1e-320;
    let mut flat = good.clone();
    flat.covariance_m2 = Matrix3::from_diagonal(&Vector3::new(1e-8, 1e-8, 1e-26));
    for (rows, index, field) in [
        (vec![good.clone(), bad_cov], 1, "covariance_m2"),
        (vec![bad_len, good.clone()], 0, "joints"),
        (vec![good.clone(), good.clone(), tiny], 2, "covariance_m2"),
        (vec![flat, good.clone()], 0, "covariance_m2"),
    ] {
        match calibrate(&model, &[0.0; 6], &rows, &CalibrationOptions::default()) {
            Err(e @ KinematicsError::InvalidObservation { .. }) => {
                let shown = e.to_string();
                let KinematicsError::InvalidObservation {
                    index: i, field: f, ..
                } = e
                else {
                    unreachable!()
                };
                assert_eq!((i, f.as_str()), (index, field), "{shown}");
                assert!(
                    shown.contains(&format!("observation {}", index + 1))
                        && !shown.contains("robot description"),
                    "{shown}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
}
