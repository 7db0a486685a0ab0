//! Main EKF (thesis (7.8)-(7.10)): consistency (NEES/NIS), gating, missing channels, fusion.

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::{
    ChannelNoise, Ekf, EkfConfig, EkfInput, EstimationError, PositionFix, ProcessModel,
    VelocityFix, thesis_microphones,
};
use ultrapose_turbulence::space::SpaceKernel;

const CENTRE: Point3<f64> = Point3::new(0.5, 0.149, 0.0);

fn atmosphere() -> InverseSpeedModel {
    // thesis Sec. 8.1
    InverseSpeedModel {
        reference_m: CENTRE,
        n_r_s_per_m: 1.0 / 342.0,
        n_grad_s_per_m2: 4.4e-6,
    }
}

fn noise() -> ChannelNoise {
    ChannelNoise::new(
        SpaceKernel::exponential(0.6).unwrap(),
        0.29e-6,
        0.02e-6,
        0.02e-6,
    )
    .unwrap()
}

fn n01(rng: &mut ChaCha20Rng) -> f64 {
    <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)
}

/// Nominal path: a 0.2 m circle at 0.1 Hz (TC4-like), m.
fn nominal(k: usize) -> Point3<f64> {
    let phi = std::f64::consts::TAU * 0.1 * k as f64 * 0.02;
    CENTRE + Vector3::new(0.2 * phi.cos(), 0.2 * phi.sin(), 0.0)
}

fn filter(qa: f64, mics: usize) -> Ekf {
    let mut m = thesis_microphones(CENTRE);
    if mics == 6 {
        for i in 0..3 {
            m.push(CENTRE - (m[i] - CENTRE));
        }
    }
    let mut c = EkfConfig::new(m, noise(), qa);
    c.acoustic_delay_s = 0.0;
    c.gate_sigma = 1e6;
    c.initial_position_std_m = 2e-3;
    c.initial_velocity_std_m_per_s = 2e-4;
    Ekf::new(c).unwrap()
}

/// Wilson-Hilferty quantile of chi-square with `k` degrees of freedom.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// Filter consistency on a white-noise case: the truth follows the filter's own model (a
/// double integrator driven by white acceleration of density q_a, white TOF noise of the
/// variance the filter assumes). Over M = 100 runs the run-averaged NEES (6 dof) and NIS
/// (3 dof per sample) lie inside their 99 % chi-square bounds (chi2(dof M)/M) at >= 95 % of
/// the 200 checked samples (expected 99 %; the margin covers the linearization of (7.8)).
#[test]
fn nees_and_nis_within_chi_square_bounds() {
    let qa = 1e-8;
    let ekf = filter(qa, 3);
    let f = ekf.process().f();
    let q = ekf.process().q();
    let lq = q.cholesky().unwrap().l();
    let p0 = *ekf.initial_state().covariance();
    let lp0 = p0.cholesky().unwrap().l();
    let mics = ekf.config().microphones.clone();
    let atm = atmosphere();
    let (m_runs, steps) = (100usize, 300usize);
    let mut nees = vec![0.0; steps];
    let mut nis = vec![0.0; steps];
    let mut rng = ChaCha20Rng::seed_from_u64(7);
    for _ in 0..m_runs {
        let mut state = ekf.initial_state();
        let mut x = lp0 * Vector6::from_fn(|_, _| n01(&mut rng));
        let mut tof = vec![None; 3];
        for k in 0..steps {
            if k > 0 {
                x = f * x + lq * Vector6::from_fn(|_, _| n01(&mut rng));
            }
            let yn = nominal(k);
            let y = yn + x.fixed_rows::<3>(0);
            for (i, mic) in mics.iter().enumerate() {
                let d = (mic - y).norm();
                let sd = noise().variance_s2(d, 1.0, 0.0).sqrt();
                tof[i] = Some(inverse_velocity_tof(&atm, &y, mic) + sd * n01(&mut rng));
            }
            let out = ekf
                .step(
                    &mut state,
                    &EkfInput {
                        nominal_position: yn,
                        tof_s: &tof,
                        atmosphere: atm,
                        compensation: None,
                        qa_m2_per_s3: None,
                    },
                )
                .unwrap();
            let err = state.x() - x;
            let pinv = state.covariance().try_inverse().unwrap();
            nees[k] += (err.transpose() * pinv * err)[(0, 0)] / m_runs as f64;
            nis[k] += out.nis / m_runs as f64;
        }
    }
    let m = m_runs as f64;
    for (name, v, dof) in [("NEES", &nees, 6.0), ("NIS", &nis, 3.0)] {
        let lo = chi2_quantile(dof * m, -2.576) / m;
        let hi = chi2_quantile(dof * m, 2.576) / m;
        let checked = &v[100..];
        let inside = checked.iter().filter(|x| **x >= lo && **x <= hi).count();
        let mean = checked.iter().sum::<f64>() / checked.len() as f64;
        println!(
            "{name}: mean {mean:.3} (dof {dof}), 99 % bounds [{lo:.3}, {hi:.3}], {inside}/{} inside",
            checked.len()
        );
        assert!(inside as f64 >= 0.95 * checked.len() as f64, "{name}");
        // The time average is much tighter: within 5 % of the dof.
        assert!((mean / dof - 1.0).abs() < 0.05, "{name} mean {mean}");
    }
}

fn run_static(
    ekf: &Ekf,
    steps: usize,
    truth_error: Vector3<f64>,
    mut reading: impl FnMut(usize, usize, f64) -> Option<f64>,
) -> ultrapose_estimation::EkfState {
    let mut state = ekf.initial_state();
    let atm = atmosphere();
    let yn = CENTRE + Vector3::new(0.2, 0.0, 0.0);
    let y = yn + truth_error;
    let mics = ekf.config().microphones.clone();
    let mut tof = vec![None; mics.len()];
    for k in 0..steps {
        for (i, mic) in mics.iter().enumerate() {
            tof[i] = reading(k, i, inverse_velocity_tof(&atm, &y, mic));
        }
        ekf.step(
            &mut state,
            &EkfInput {
                nominal_position: yn,
                tof_s: &tof,
                atmosphere: atm,
                compensation: None,
                qa_m2_per_s3: None,
            },
        )
        .unwrap();
    }
    state
}

#[test]
fn outlier_is_gated_and_a_persistent_offset_is_reacquired() {
    let mut c = filter(1e-9, 3).config().clone();
    c.gate_sigma = 5.0;
    let ekf = Ekf::new(c).unwrap();
    let e = Vector3::new(1e-3, -2e-3, 0.5e-3);
    // +1 ms in channel 1 at sample 300 (0.34 m of range): rejected, estimate unaffected.
    let s = run_static(&ekf, 600, e, |k, i, t| {
        Some(if k == 300 && i == 1 { t + 1e-3 } else { t })
    });
    assert_eq!(s.stats().rejected, 1);
    assert!((s.x().fixed_rows::<3>(0) - e).norm() < 1e-6);
    // A persistent +10 us step in channel 0 from sample 300 (3.4 mm): rejected 25 times, then
    // accepted again; the filter follows it (the new consistent solution) without diverging.
    let s = run_static(&ekf, 900, e, |k, i, t| {
        Some(if k >= 300 && i == 0 { t + 10e-6 } else { t })
    });
    assert_eq!(s.stats().rejected, 25);
    assert!(s.stats().reacquired >= 1);
    assert!(s.x().iter().all(|v| v.is_finite()));
    assert!(s.x().fixed_rows::<3>(0).norm() < 0.01);
}

#[test]
fn missing_channel_for_ten_seconds() {
    let ekf = filter(1e-9, 3);
    let e = Vector3::new(1e-3, -2e-3, 0.5e-3);
    // Channel 2 absent for 10 s (500 samples), noise-free otherwise; back for 5 s.
    let s = run_static(&ekf, 1250, e, |k, i, t| {
        if i == 2 && (250..750).contains(&k) {
            None
        } else if k % 100 == 0 && i == 0 {
            Some(f64::NAN) // non-finite readings count as missing
        } else {
            Some(t)
        }
    });
    assert_eq!(s.stats().missing, 500 + 13);
    assert!((s.x().fixed_rows::<3>(0) - e).norm() < 1e-6);
    let p = s.covariance();
    assert!(p.iter().all(|v| v.is_finite()));
    assert!(p.symmetric_eigen().eigenvalues.min() >= -1e-18);
}

#[test]
fn exact_fix_resets_position_states_and_covariance() {
    let ekf = filter(1e-9, 3);
    let mut s = run_static(&ekf, 100, Vector3::new(1e-3, 0.0, 0.0), |_, _, t| {
        Some(t + 1e-7)
    });
    let yn = CENTRE + Vector3::new(0.2, 0.0, 0.0);
    let target = yn + Vector3::new(1e-3, 2e-4, -3e-4);
    ekf.apply_fix(&mut s, &PositionFix::exact(target)).unwrap();
    assert!((ekf.position(&s, &yn) - target).norm() < 1e-15);
    let p = s.covariance();
    for i in 0..3 {
        for j in 0..6 {
            assert_eq!(p[(i, j)], 0.0);
            assert_eq!(p[(j, i)], 0.0);
        }
    }
    assert!(p[(3, 3)] > 0.0);
    // With velocity: the whole covariance is zero.
    ekf.apply_fix(
        &mut s,
        &PositionFix {
            velocity: Some(VelocityFix {
                velocity_m_per_s: Vector3::new(1e-4, 0.0, 0.0),
                covariance_m2_per_s2: Matrix3::zeros(),
            }),
            ..PositionFix::exact(target)
        },
    )
    .unwrap();
    assert_eq!(*s.covariance(), Matrix6::zeros());
    assert!((s.x()[3] - 1e-4).abs() < 1e-15); // static nominal: e_dot = v
    // An accurate (not exact) fix lowers the position variance below the fix variance.
    let mut s = run_static(&ekf, 100, Vector3::zeros(), |_, _, t| Some(t));
    let before = s.covariance()[(0, 0)];
    let s_before = *s.covariance();
    let r = Matrix3::identity() * 1e-10;
    ekf.apply_fix(
        &mut s,
        &PositionFix {
            position_covariance_m2: r,
            ..PositionFix::exact(yn)
        },
    )
    .unwrap();
    let after = s.covariance()[(0, 0)];
    assert!(after < before && after < 1e-10);
    // Information adds in a linear update: P+^-1 = P-^-1 + R^-1 (position block), 1e-6 rel.
    let pb = s_before
        .fixed_view::<3, 3>(0, 0)
        .into_owned()
        .try_inverse()
        .unwrap();
    let pa = s
        .covariance()
        .fixed_view::<3, 3>(0, 0)
        .into_owned()
        .try_inverse()
        .unwrap();
    let want = pb + r.try_inverse().unwrap();
    assert!((pa - want).norm() <= 1e-6 * want.norm());
}

#[test]
fn late_fix_equals_the_fix_applied_in_time() {
    let ekf = filter(1e-9, 3);
    let atm = atmosphere();
    let mics = ekf.config().microphones.clone();
    let mut rng = ChaCha20Rng::seed_from_u64(3);
    let readings: Vec<Vec<Option<f64>>> = (0..100)
        .map(|k| {
            let y = nominal(k) + Vector3::new(1e-3, 0.0, 0.0);
            mics.iter()
                .map(|m| Some(inverse_velocity_tof(&atm, &y, m) + 3e-7 * n01(&mut rng)))
                .collect()
        })
        .collect();
    let fix = nominal(79) + Vector3::new(1e-3, 1e-5, 0.0);
    let step = |s: &mut ultrapose_estimation::EkfState, k: usize| {
        ekf.step(
            s,
            &EkfInput {
                nominal_position: nominal(k),
                tof_s: &readings[k],
                atmosphere: atm,
                compensation: None,
                qa_m2_per_s3: None,
            },
        )
        .unwrap();
    };
    let mut a = ekf.initial_state();
    for k in 0..80 {
        step(&mut a, k);
    }
    ekf.apply_fix(&mut a, &PositionFix::exact(fix)).unwrap();
    for k in 80..100 {
        step(&mut a, k);
    }
    let mut b = ekf.initial_state();
    for k in 0..100 {
        step(&mut b, k);
    }
    let late = PositionFix {
        age_samples: 20,
        ..PositionFix::exact(fix)
    };
    ekf.apply_fix(&mut b, &late).unwrap();
    assert!((a.x() - b.x()).norm() <= 1e-12 * a.x().norm().max(1e-9));
    assert!((a.covariance() - b.covariance()).norm() <= 1e-9 * a.covariance().norm());
    // Older than the history: an error naming both.
    let too_old = PositionFix {
        age_samples: 100,
        ..PositionFix::exact(fix)
    };
    assert!(matches!(
        ekf.apply_fix(&mut b, &too_old),
        Err(EstimationError::FixTooOld {
            age_samples: 100,
            ..
        })
    ));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let ekf = filter(1e-9, 3);
    let mut s = ekf.initial_state();
    let atm = atmosphere();
    let ok = [Some(3e-3), Some(3e-3), Some(3e-3)];
    let input = |tof: &'static [Option<f64>]| EkfInput {
        nominal_position: CENTRE,
        tof_s: tof,
        atmosphere: atm,
        compensation: None,
        qa_m2_per_s3: None,
    };
    assert!(matches!(
        ekf.step(&mut s, &input(&[Some(1.0)])),
        Err(EstimationError::DimensionMismatch {
            expected: 3,
            got: 1,
            ..
        })
    ));
    let mut bad = input(&[None, None, None]);
    bad.nominal_position = Point3::new(f64::NAN, 0.0, 0.0);
    assert!(ekf.step(&mut s, &bad).is_err());
    let mut bad = input(&[None, None, None]);
    bad.qa_m2_per_s3 = Some(-1.0);
    assert!(ekf.step(&mut s, &bad).is_err());
    let _ = ok;
    let fix = PositionFix {
        position_covariance_m2: Matrix3::new(1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        ..PositionFix::exact(CENTRE)
    };
    ekf.step(&mut s, &input(&[None, None, None])).unwrap();
    assert!(matches!(
        ekf.apply_fix(&mut s, &fix),
        Err(EstimationError::NotPositiveSemiDefinite { .. })
    ));
    let mut c = ekf.config().clone();
    c.microphones.clear();
    assert!(Ekf::new(c).is_err());
    let mut c = ekf.config().clone();
    c.sample_period_s = 0.0;
    assert!(Ekf::new(c).is_err());
}

#[test]
fn six_channels_converge_faster_than_three() {
    // More microphones, smaller steady-state covariance (Table 7.1: trace 3.00 -> 1.50 for
    // unit noise with 3 and 6 microphones). At the centre-like geometry with equal distances
    // the position variance halves within 15 % (distances differ slightly here).
    let e = Vector3::zeros();
    let s3 = run_static(&filter(1e-9, 3), 500, e, |_, _, t| Some(t));
    let s6 = run_static(&filter(1e-9, 6), 500, e, |_, _, t| Some(t));
    let tr =
        |s: &ultrapose_estimation::EkfState| (0..3).map(|i| s.covariance()[(i, i)]).sum::<f64>();
    let r = tr(&s6) / tr(&s3);
    println!("trace ratio 6/3 mics: {r:.3}");
    assert!(r < 0.75 && r > 0.3);
}

mod invariants {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        /// Whatever the pattern of missing readings, outliers and (exact, accurate, late)
        /// fixes, the covariance stays symmetric positive semi-definite and finite.
        #[test]
        fn covariance_stays_symmetric_psd(
            ops in proptest::collection::vec((0u8..8, 0u8..8, 0usize..5, -1e-3f64..1e-3), 20..120)
        ) {
            covariance_stays_symmetric_psd_on(ops)?;
        }
    }

    /// One operation of [`covariance_stays_symmetric_psd_on`]: (missing-channel bits, kind
    /// of step: 0 exact late fix, 1 accurate late fix, 2 velocity fix, 7 an outlier of the
    /// offset on every channel, else a plain step; fix age in samples; offset, s).
    type Op = (u8, u8, usize, f64);

    fn covariance_stays_symmetric_psd_on(ops: Vec<Op>) -> Result<(), TestCaseError> {
        let mut c = filter(1e-8, 3).config().clone();
        c.gate_sigma = 5.0;
        c.max_consecutive_rejections = 3;
        let ekf = Ekf::new(c).unwrap();
        let mut s = ekf.initial_state();
        let atm = atmosphere();
        let mics = ekf.config().microphones.clone();
        for (k, (miss, kind, age, off)) in ops.into_iter().enumerate() {
            let yn = nominal(k);
            let y = yn + Vector3::new(1e-3, -1e-3, 0.0);
            let tof: Vec<Option<f64>> = mics
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    if miss & (1 << i) != 0 {
                        None
                    } else {
                        Some(inverse_velocity_tof(&atm, &y, m) + if kind == 7 { off } else { 0.0 })
                    }
                })
                .collect();
            ekf.step(
                &mut s,
                &EkfInput {
                    nominal_position: yn,
                    tof_s: &tof,
                    atmosphere: atm,
                    compensation: None,
                    qa_m2_per_s3: None,
                },
            )
            .unwrap();
            let fix = match kind {
                0 => Some(PositionFix {
                    age_samples: age.min(k),
                    ..PositionFix::exact(y)
                }),
                1 => Some(PositionFix {
                    position_covariance_m2: Matrix3::identity() * off.abs() * 1e-3,
                    age_samples: age.min(k),
                    ..PositionFix::exact(y)
                }),
                2 => Some(PositionFix {
                    velocity: Some(VelocityFix {
                        velocity_m_per_s: Vector3::zeros(),
                        covariance_m2_per_s2: Matrix3::identity() * 1e-12,
                    }),
                    ..PositionFix::exact(y)
                }),
                _ => None,
            };
            if let Some(f) = fix {
                ekf.apply_fix(&mut s, &f).unwrap();
            }
            let p = s.covariance();
            prop_assert!(p.iter().all(|v| v.is_finite()));
            prop_assert!((p - p.transpose()).amax() <= 1e-12 * p.amax().max(1e-30));
            let min = p.symmetric_eigen().eigenvalues.min();
            prop_assert!(min >= -1e-9 * p.amax().max(1e-30), "min eigenvalue {min}");
        }
        Ok(())
    }

    /// A case proptest once found (kept as a named test: the test command runs property tests
    /// with a fixed seed and no failure files): outliers on a channel that later goes missing,
    /// between late exact and accurate fixes.
    #[test]
    fn covariance_stays_symmetric_psd_after_outliers_and_late_fixes() {
        let ops: Vec<Op> = vec![
            (2, 2, 0, 0.0),
            (0, 1, 0, 0.0),
            (7, 1, 0, 0.0),
            (4, 1, 3, -0.00024114445893843946),
            (3, 3, 0, 0.0),
            (5, 2, 0, 0.0),
            (0, 0, 0, 0.0),
            (2, 1, 3, -0.0004676369449063891),
            (6, 3, 0, 0.0),
            (3, 2, 0, 0.0),
            (3, 7, 0, -0.00048003554347555316),
            (5, 3, 0, 0.0),
            (1, 2, 0, 0.0),
            (4, 7, 0, -0.000651580426844087),
            (1, 0, 2, 0.0),
            (1, 1, 3, 0.0009683196878302045),
            (5, 3, 0, 0.0),
            (7, 2, 0, 0.0),
            (3, 2, 0, 0.0),
            (5, 0, 3, 0.0),
            (6, 1, 4, -0.0009953258664069048),
            (7, 2, 0, 0.0),
            (7, 1, 4, -0.00013740292253693404),
            (4, 3, 0, 0.0),
            (7, 2, 0, 0.0),
            (5, 3, 0, 0.0),
            (0, 2, 0, 0.0),
        ];
        covariance_stays_symmetric_psd_on(ops).unwrap();
    }
}

/// `gate_sigma = inf` is documented as "no gating": the filter accepts it and then takes
/// every reading, a 1 ms echo included (which a 5-sigma gate rejects); zero, negative and
/// NaN gates are refused with the accepted range.
#[test]
fn infinite_gate_means_no_gating() {
    let mut c = filter(1e-9, 3).config().clone();
    c.gate_sigma = f64::INFINITY;
    let ekf = Ekf::new(c.clone()).expect("an infinite gate is no gating");
    let e = Vector3::new(1e-3, -2e-3, 0.5e-3);
    let echo = |k: usize, i: usize, t: f64| Some(if k == 300 && i == 1 { t + 1e-3 } else { t });
    let s = run_static(&ekf, 400, e, echo);
    assert_eq!(s.stats().rejected, 0);
    // The echo was used: the estimate moved by far more than with the gate.
    c.gate_sigma = 5.0;
    let gated = run_static(&Ekf::new(c.clone()).unwrap(), 400, e, echo);
    assert_eq!(gated.stats().rejected, 1);
    let moved = (s.x().fixed_rows::<3>(0) - e).norm();
    let kept = (gated.x().fixed_rows::<3>(0) - e).norm();
    assert!(moved > 100.0 * kept, "{moved:e} vs {kept:e}");
    for bad in [0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
        c.gate_sigma = bad;
        let err = Ekf::new(c.clone()).unwrap_err();
        assert!(
            matches!(
                err,
                EstimationError::OutOfRange {
                    name: "gate_sigma",
                    ..
                }
            ),
            "{err}"
        );
    }
}
