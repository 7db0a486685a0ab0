//! The combined estimator (Fig. 7.2): several reference senders, compensation, driving rules.

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::estimator::{EstimatorInput, UltrasoundEstimator};
use ultrapose_estimation::{EstimationError, ReferenceFilterConfig, thesis_estimator_config};
use ultrapose_turbulence::realize::NoiseSet;

const CENTRE: Point3<f64> = Point3::new(0.5, 0.149, 0.0);

#[test]
fn two_reference_senders_with_compensation() {
    let mut cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, true).unwrap();
    let second = CENTRE + Vector3::new(0.2, 0.0, 0.0);
    let mut r2 =
        ReferenceFilterConfig::thesis(second, cfg.ekf.microphones.clone(), cfg.ekf.noise).unwrap();
    r2.prior.reference_m = second;
    cfg.references.push(r2);
    let atm = cfg.references[0].prior;
    let mics = cfg.ekf.microphones.clone();
    let mut est = UltrasoundEstimator::new(cfg).unwrap();
    assert_eq!(est.n_references(), 2);
    // The sender sits next to the second reference: its channels are compensated strongly.
    let yn = second + Vector3::new(0.0, 0.02, 0.0);
    let y = yn + Vector3::new(1e-3, 0.0, 0.0);
    let tof: Vec<Option<f64>> = mics
        .iter()
        .map(|m| Some(inverse_velocity_tof(&atm, &y, m)))
        .collect();
    let mut reference = Vec::new();
    for r in [CENTRE, second] {
        for m in &mics {
            reference.push(Some(inverse_velocity_tof(&atm, &r, m)));
        }
    }
    let mut out = None;
    for tick in 0..300 {
        out = Some(
            est.step(&EstimatorInput {
                tick,
                nominal_position: yn,
                tof_s: &tof,
                reference_tof_s: Some(&reference),
                qa_m2_per_s3: None,
            })
            .unwrap(),
        );
    }
    let out = out.unwrap();
    assert!((out.position - y).norm() < 1e-6);
    for c in est.compensation() {
        // 2 cm from a reference: residual variance ratio 1 - C_r^2 well below 0.1.
        assert!(c.turbulence_ratio < 0.1, "{c:?}");
        assert!(c.correction_s.abs() < 1e-15); // noise-free references: nothing to correct
    }
    // Wrong reading counts and non-consecutive ticks are errors.
    assert!(matches!(
        est.step(&EstimatorInput {
            tick: 300,
            nominal_position: yn,
            tof_s: &tof,
            reference_tof_s: Some(&reference[..3]),
            qa_m2_per_s3: None,
        }),
        Err(EstimationError::DimensionMismatch {
            expected: 6,
            got: 3,
            ..
        })
    ));
    let mut fresh = UltrasoundEstimator::new(
        thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, false).unwrap(),
    )
    .unwrap();
    assert!(
        fresh
            .step(&EstimatorInput {
                tick: 5,
                nominal_position: yn,
                tof_s: &tof,
                reference_tof_s: None,
                qa_m2_per_s3: None,
            })
            .is_err()
    );
}

#[test]
fn inconsistent_configurations_are_errors() {
    let mut cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, false).unwrap();
    cfg.references.clear();
    assert!(UltrasoundEstimator::new(cfg).is_err());
    let mut cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, false).unwrap();
    cfg.references[0].microphones.pop();
    assert!(UltrasoundEstimator::new(cfg).is_err());
    let mut cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, false).unwrap();
    cfg.references[0].tick_period_s = 0.01;
    assert!(UltrasoundEstimator::new(cfg).is_err());
    let mut cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, false).unwrap();
    cfg.compensation_period_ticks = 0;
    assert!(UltrasoundEstimator::new(cfg).is_err());
}
