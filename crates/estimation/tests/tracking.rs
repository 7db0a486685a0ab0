//! The tracker built for an installation ([`TrackerConfig::for_installation`]), its
//! reference-reading bookkeeping ([`Tracker::push_reference`]) and its per-sample flags.

use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::tracking::coplanar;
use ultrapose_estimation::{
    EstimationError, InstallationError, InstallationSetup, TrackOutput, TrackStatus, Tracker,
    TrackerConfig, TrackerInput,
};

fn four_mics() -> Vec<Point3<f64>> {
    vec![
        Point3::new(1.5, 0.15, 0.0),
        Point3::new(0.5, 1.15, 0.0),
        Point3::new(0.5, 0.15, 1.0),
        Point3::new(-0.3, -0.4, 0.8),
    ]
}

fn air() -> InverseSpeedModel {
    InverseSpeedModel::uniform(343.0)
}

fn tofs(mics: &[Point3<f64>], y: &Point3<f64>) -> Vec<Option<f64>> {
    mics.iter()
        .map(|m| Some(inverse_velocity_tof(&air(), y, m)))
        .collect()
}

fn input<'a>(time_s: f64, tof_s: &'a [Option<f64>]) -> TrackerInput<'a> {
    TrackerInput {
        time_s,
        tof_s,
        reference_tof_s: None,
        nominal_m: None,
    }
}

#[test]
fn an_installation_of_four_microphones_tracks_without_a_reference() {
    let mics = four_mics();
    let tc =
        TrackerConfig::for_installation(InstallationSetup::new(mics.clone(), 1e-7, air())).unwrap();
    // The defaults of `ultrapose track`.
    let ekf = &tc.estimator.ekf;
    assert_eq!(ekf.sample_period_s, 0.02);
    assert_eq!(ekf.acoustic_delay_s, 0.0);
    assert_eq!(ekf.max_consecutive_rejections, 25);
    assert_eq!(ekf.history_samples, 2);
    assert_eq!(tc.estimator.references.len(), 1);
    assert_eq!(tc.estimator.references[0].period_ticks, 25);
    assert_eq!(tc.estimator.references[0].tick_period_s, 0.02);
    assert_eq!(tc.estimator.compensation_period_ticks, 10);
    assert!(tc.virtual_reference);
    assert_eq!(tc.fix_tof_std_s, 1e-7);
    let centroid = tc.estimator.references[0].reference_m;
    assert_eq!(tc.initial_guess_m, Some(centroid));
    let mut tr = Tracker::new(tc).unwrap();
    // No reference sender: readings for one are refused.
    assert!(tr.push_reference(0, 0.0, &[None; 4]).is_err());
    for k in 0..100 {
        let t = 0.02 * k as f64;
        let y = Point3::new(0.45 + 0.05 * t, 0.16, 0.02);
        let out = tr.step(&input(t, &tofs(&mics, &y))).unwrap();
        if k > 50 {
            assert!((out.position_m - y).norm() < 1e-5, "{k}");
        }
    }
}

#[test]
fn coplanar_microphones_need_a_prior() {
    let three: Vec<_> = four_mics().into_iter().take(3).collect();
    assert!(coplanar(&three) && !coplanar(&four_mics()));
    let setup = InstallationSetup::new(three.clone(), 1e-7, air());
    let e = TrackerConfig::for_installation(setup.clone()).unwrap_err();
    assert_eq!(e, InstallationError::CoplanarMicrophones { microphones: 3 });
    assert!(e.to_string().contains("mirror image"), "{e}");
    // Any prior resolves the ambiguity: a guess, a reference sender, robot nominals.
    let mut s = setup.clone();
    s.initial_guess_m = Some(Point3::new(0.5, 0.15, 0.0));
    assert_eq!(
        TrackerConfig::for_installation(s).unwrap().initial_guess_m,
        Some(Point3::new(0.5, 0.15, 0.0))
    );
    let mut s = setup.clone();
    s.references = vec![Point3::new(0.4, 0.1, 0.05)];
    let tc = TrackerConfig::for_installation(s).unwrap();
    assert_eq!(tc.initial_guess_m, Some(Point3::new(0.4, 0.1, 0.05)));
    assert!(!tc.virtual_reference);
    let mut s = setup;
    s.robot_nominals = true;
    assert!(TrackerConfig::for_installation(s).is_ok());
}

#[test]
fn fewer_than_three_microphones_are_refused_as_too_few() {
    // Two microphones "lie on one plane" too, but the problem is their number: no prior
    // helps, so the error must not ask for one.
    for n in 0..3 {
        let mut setup = InstallationSetup::new(four_mics()[..n].to_vec(), 1e-7, air());
        setup.initial_guess_m = (n == 2).then(|| Point3::new(0.5, 0.15, 0.0));
        let e = TrackerConfig::for_installation(setup.clone()).unwrap_err();
        assert_eq!(e, InstallationError::TooFewMicrophones { microphones: n });
        assert!(e.to_string().contains("at least 3 microphones"), "{e}");
        setup.initial_guess_m = None;
        let e = TrackerConfig::for_installation(setup).unwrap_err();
        assert_eq!(e, InstallationError::TooFewMicrophones { microphones: n });
    }
}

#[test]
fn out_of_range_settings_are_named() {
    let base = InstallationSetup::new(four_mics(), 1e-7, air());
    let name_of = |s: InstallationSetup| match TrackerConfig::for_installation(s) {
        Err(InstallationError::Estimation(EstimationError::OutOfRange { name, .. })) => name,
        other => panic!("{other:?}"),
    };
    let mut s = base.clone();
    s.tof_std_s = 0.0;
    assert_eq!(name_of(s), "tof_std_s");
    let mut s = base.clone();
    s.sample_period_s = f64::NAN;
    assert_eq!(name_of(s), "sample_period_s");
    let mut s = base.clone();
    s.reference_period_s = -1.0;
    assert_eq!(name_of(s), "reference_period_s");
    let mut s = base.clone();
    s.qa_m2_per_s3 = -1.0;
    assert_eq!(name_of(s), "qa_m2_per_s3");
    let mut s = base.clone();
    s.gate_sigma = 0.0;
    assert_eq!(name_of(s), "gate_sigma");
    let mut s = base.clone();
    s.compensate = true;
    assert!(name_of(s).starts_with("compensate"));
    let mut s = base;
    s.microphones_m[1].x = f64::INFINITY;
    assert!(matches!(
        TrackerConfig::for_installation(s),
        Err(InstallationError::Estimation(
            EstimationError::NonFinitePoint { index: 1, .. }
        ))
    ));
}

#[test]
fn a_reference_sender_sets_the_atmosphere() {
    // The air is 2 % slower than the prior: the reference filter learns it from the pushed
    // readings of the reference sender, and the moving sender is tracked in the true air.
    let mics = four_mics();
    let truth_air = InverseSpeedModel::uniform(336.0);
    let reference = Point3::new(0.4, 0.2, 0.3);
    let mut setup = InstallationSetup::new(mics.clone(), 1e-7, air());
    setup.references = vec![reference];
    // A fast random walk of n_r, so the filter follows the 2 % step within the run.
    setup.n_r_pseudo_noise = 1e-14;
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let tof = |y: &Point3<f64>| -> Vec<Option<f64>> {
        mics.iter()
            .map(|m| Some(inverse_velocity_tof(&truth_air, y, m)))
            .collect()
    };
    let r = tof(&reference);
    let mut last = None;
    for k in 0..1500 {
        let t = 0.02 * k as f64;
        if k % 25 == 0 {
            tr.push_reference(0, t, &r).unwrap();
        }
        let y = Point3::new(0.45 + 0.01 * t, 0.16, 0.02);
        last = Some((tr.step(&input(t, &tof(&y))).unwrap(), y));
    }
    let (out, y) = last.unwrap();
    assert_eq!(out.status, TrackStatus::Tracking);
    assert!(out.reference_age_ticks.is_some_and(|a| a < 25));
    assert!((tr.atmosphere().n_r_s_per_m * 336.0 - 1.0).abs() < 1e-3);
    assert!(
        (out.position_m - y).norm() < 2e-4,
        "{:?}",
        out.position_m - y
    );
    // Wrong index, count or time.
    assert!(tr.push_reference(1, 30.0, &r).is_err());
    assert!(tr.push_reference(0, 30.0, &r[..3]).is_err());
    assert!(tr.push_reference(0, f64::NAN, &r).is_err());
}

#[test]
fn non_finite_readings_are_missing() {
    let mics = four_mics();
    let tc =
        TrackerConfig::for_installation(InstallationSetup::new(mics.clone(), 1e-7, air())).unwrap();
    let mut tr = Tracker::new(tc).unwrap();
    let y = Point3::new(0.45, 0.16, 0.02);
    for k in 0..20 {
        let mut tof = tofs(&mics, &y);
        if k == 10 {
            tof[1] = Some(f64::NAN);
            tof[3] = Some(f64::INFINITY);
            tof[2] = None;
        }
        let out = tr.step(&input(0.02 * k as f64, &tof)).unwrap();
        if k == 10 {
            assert_eq!(out.missing_mask, 0b1110);
            assert_eq!(out.gated_mask, 0);
            assert_eq!(out.accepted, 1);
            assert!(out.degraded_observability);
        } else {
            assert_eq!(out.missing_mask, 0);
        }
    }
}

#[test]
fn the_nis_of_white_noise_matches_its_degrees_of_freedom() {
    // A static sender, white TOF noise of exactly the configured STD, a small q_a: the mean
    // normalized innovation squared is close to its degrees of freedom (4 microphones).
    let mics = four_mics();
    let std = 1e-7;
    let mut setup = InstallationSetup::new(mics.clone(), std, air());
    setup.qa_m2_per_s3 = 1e-10;
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let y = Point3::new(0.45, 0.16, 0.02);
    let mut state = 7u64;
    let mut normal = move || {
        let mut u = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let (mut nis, mut dof) = (0.0, 0u64);
    for k in 0..3000 {
        let mut tof = tofs(&mics, &y);
        for t in tof.iter_mut() {
            *t = t.map(|v| v + std * normal());
        }
        let out = tr.step(&input(0.02 * k as f64, &tof)).unwrap();
        if k == 0 {
            // The first update uses the fix's own readings: no chi-square NIS there.
            assert_eq!(out.status, TrackStatus::Initialized);
            assert_eq!((out.accepted, out.nis_dof, out.nis), (4, 0, 0.0));
            continue;
        }
        assert_eq!(out.status, TrackStatus::Tracking);
        assert_eq!(out.nis_dof, out.accepted);
        assert!(out.nis >= 0.0);
        if k >= 100 {
            nis += out.nis;
            dof += u64::from(out.nis_dof);
        }
    }
    let ratio = nis / dof as f64;
    assert!((0.9..1.1).contains(&ratio), "mean NIS / dof = {ratio}");
}

#[test]
fn a_reference_reading_before_a_reinitialization_is_used_at_the_fresh_tick_0() {
    // Reference readings every 0.5 s (25 ticks) with the samples until t = 1.02 s (tick 51),
    // then a gap of 2.5 s (> max_gap_s): a reading pushed just before the sample at 3.52 s,
    // which re-initializes the tracker at a tick (176) that is no reference tick of the old
    // clock, is used at the fresh tick 0, and the reference ticks follow from there.
    let mics = four_mics();
    let reference = Point3::new(0.4, 0.2, 0.3);
    let mut setup = InstallationSetup::new(mics.clone(), 1e-7, air());
    setup.references = vec![reference];
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let r = tofs(&mics, &reference);
    let y = Point3::new(0.45, 0.16, 0.02);
    let m = tofs(&mics, &y);
    for k in 0..=51 {
        let t = 0.02 * k as f64;
        if k % 25 == 0 {
            tr.push_reference(0, t, &r).unwrap();
        }
        let out = tr.step(&input(t, &m)).unwrap();
        assert_eq!(out.reference_age_ticks, Some(k % 25), "{k}");
    }
    let t = 1.02 + 2.5;
    tr.push_reference(0, t, &r).unwrap();
    assert!(tr.reference_due_at(t));
    let out = tr.step(&input(t, &m)).unwrap();
    assert!(out.reinitialized);
    assert_eq!((out.tick, out.status), (0, TrackStatus::Initialized));
    assert_eq!(out.reference_age_ticks, Some(0));
    for k in 1..=30u64 {
        let tk = t + 0.02 * k as f64;
        if k == 25 {
            tr.push_reference(0, tk, &r).unwrap();
        }
        let out = tr.step(&input(tk, &m)).unwrap();
        assert_eq!(out.tick, k);
        assert_eq!(out.reference_age_ticks, Some(k % 25), "{k}");
    }
}

/// A reference reading that arrives while the tracker has no first fix yet (too few
/// readings) is kept for the first sample that has one, not dropped.
#[test]
fn a_reference_reading_waits_for_the_first_fix() {
    let mics = four_mics();
    let reference = Point3::new(0.4, 0.2, 0.3);
    let mut setup = InstallationSetup::new(mics.clone(), 1e-7, air());
    setup.references = vec![reference];
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let r = tofs(&mics, &reference);
    let y = Point3::new(0.45, 0.16, 0.02);
    let full = tofs(&mics, &y);
    let mut two = full.clone();
    two[2] = None;
    two[3] = None;
    tr.push_reference(0, 0.0, &r).unwrap();
    let out = tr.step(&input(0.0, &two)).unwrap();
    assert_eq!(out.status, TrackStatus::Initializing);
    let out = tr.step(&input(0.02, &full)).unwrap();
    assert_eq!((out.tick, out.status), (1, TrackStatus::Initialized));
    assert_eq!(
        out.reference_age_ticks,
        Some(0),
        "the waiting reading was used"
    );
}

/// The squared Mahalanobis distance of the estimate's error under its stated error
/// covariance (NEES; chi-square with 3 degrees of freedom for a consistent estimate, 25 at
/// five standard deviations).
fn nees(out: &TrackOutput, truth: &Point3<f64>) -> f64 {
    let e = out.position_m - truth;
    out.error_covariance_m2
        .try_inverse()
        .map_or(f64::INFINITY, |pi| (e.transpose() * pi * e)[(0, 0)])
}

/// After a 2 s gap the prediction is some 0.26 m wide per axis (0.1 m/s of initial velocity
/// STD): a 1 ms outlier (0.34 m) on one of four readings fits that prediction as well as
/// the truth does. It was accepted and a good channel gated instead, the estimate 0.34 m
/// off with a stated STD of 0.03 mm. Now the four readings are seen to disagree, none is
/// used, and the estimate (the prediction) states the prediction's covariance.
#[test]
fn an_outlier_after_a_long_gap_is_not_accepted_with_a_small_covariance() {
    let mics = four_mics();
    let mut setup = InstallationSetup::new(mics.clone(), 1e-7, air());
    setup.references = vec![Point3::new(0.4, 0.2, 0.3)];
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let y = Point3::new(0.45, 0.16, 0.02);
    let clean = tofs(&mics, &y);
    let out = tr.step(&input(0.02, &clean)).unwrap();
    assert_eq!(out.status, TrackStatus::Initialized);
    for gap_ticks in [100u64, 30] {
        let mut tr = tr.clone();
        let mut m = clean.clone();
        m[1] = m[1].map(|v| v + 1e-3);
        let t = 0.02 * (1 + gap_ticks) as f64;
        let out = tr.step(&input(t, &m)).unwrap();
        assert_eq!(out.bridged_ticks, gap_ticks - 1);
        let err = (out.position_m - y).norm();
        assert!(nees(&out, &y) < 25.0, "gap {gap_ticks}: {err} m, {out:?}");
        if out.inconsistent_readings {
            assert_eq!((out.accepted, out.gated_mask), (0, 0b1111), "{out:?}");
        } else {
            // Told apart by the prediction: the outlier is gated, the others used.
            assert_eq!((out.accepted, out.gated_mask), (3, 0b0010), "{out:?}");
            assert!(err < 1e-4, "gap {gap_ticks}: {err} m");
        }
        // A 2 s gap cannot tell; 0.6 s can (the prediction 0.07 m wide).
        assert_eq!(out.inconsistent_readings, gap_ticks == 100, "{out:?}");
        // The next clean sample is used.
        let out = tr.step(&input(t + 0.02, &clean)).unwrap();
        assert!(!out.inconsistent_readings && out.accepted == 4, "{out:?}");
        assert!((out.position_m - y).norm() < 1e-4 && nees(&out, &y) < 25.0);
    }
}

mod any_sequence {
    use super::*;
    use proptest::prelude::*;

    /// One event of a measurement stream: advance by `ticks` samples, then a sample whose
    /// channel `i` is missing where bit `i` of `missing` is set (bit 4: a NaN in channel 0,
    /// bit 5: an outlier of 1 ms in channel 1 when all four read), optionally after a
    /// reference reading.
    #[derive(Debug, Clone)]
    struct Event {
        ticks: u32,
        missing: u8,
        reference: bool,
    }

    fn event() -> impl Strategy<Value = Event> {
        (
            prop_oneof![8 => Just(1u32), 1 => 2u32..20, 1 => 100u32..300],
            any::<u8>(),
            prop::bool::weighted(0.1),
        )
            .prop_map(|(ticks, missing, reference)| Event {
                ticks,
                missing,
                reference,
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Whatever the dropouts, gaps (bridged or re-initializing), NaNs, outliers and
        /// reference readings, a stream with advancing times never makes the tracker fail,
        /// and every estimate it gives is finite, near the sender and within five standard
        /// deviations of it by its stated error covariance (or flagged).
        #[test]
        fn any_stream_with_advancing_times_is_tracked(
            events in prop::collection::vec(event(), 1..120)
        ) {
            let mics = four_mics();
            let reference = Point3::new(0.4, 0.2, 0.3);
            let mut setup = InstallationSetup::new(mics.clone(), 1e-7, air());
            setup.references = vec![reference];
            let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
            let r = tofs(&mics, &reference);
            let y = Point3::new(0.45, 0.16, 0.02);
            let clean = tofs(&mics, &y);
            let mut tick = 0u64;
            for e in &events {
                tick += u64::from(e.ticks);
                let t = 0.02 * tick as f64;
                if e.reference {
                    tr.push_reference(0, t - 0.001, &r).unwrap();
                }
                let mut m = clean.clone();
                for (i, v) in m.iter_mut().enumerate() {
                    if e.missing & (1 << i) != 0 {
                        *v = None;
                    }
                }
                if e.missing & 0x10 != 0 {
                    m[0] = Some(f64::NAN);
                }
                // An outlier where the other readings can expose it (three readings of four
                // have no redundancy to test a first fix by).
                if e.missing & 0x20 != 0 && e.missing & 0x1f == 0 {
                    m[1] = m[1].map(|v| v + 1e-3);
                }
                let out = tr.step(&input(t, &m));
                prop_assert!(out.is_ok(), "t = {t}: {:?}", out.err());
                let out = out.unwrap();
                if out.status != TrackStatus::Initializing {
                    prop_assert!(out.position_m.coords.iter().all(|v| v.is_finite()));
                    // An outlier can pull a first fix from three readings; tracking stays
                    // within centimetres of the sender.
                    prop_assert!((out.position_m - y).norm() < 0.2, "t = {t}: {out:?}");
                    // Never confidently wrong: the error is within five standard deviations
                    // of the stated error covariance, or the sample says its readings
                    // disagree.
                    prop_assert!(
                        out.inconsistent_readings || nees(&out, &y) < 25.0,
                        "t = {t}: NEES {}: {out:?}",
                        nees(&out, &y)
                    );
                }
            }
        }
    }
}

/// A case proptest once found (kept as a named test: the test command runs property tests with
/// a fixed seed and no failure files): the very first sample carries a 1 ms outlier on one of
/// four microphones; the tracker gives no estimate far from the sender.
#[test]
fn a_first_sample_with_one_outlier_is_not_trusted() {
    let mics = four_mics();
    let reference = Point3::new(0.4, 0.2, 0.3);
    let mut setup = InstallationSetup::new(mics.clone(), 1e-7, air());
    setup.references = vec![reference];
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let y = Point3::new(0.45, 0.16, 0.02);
    let mut m = tofs(&mics, &y);
    m[1] = m[1].map(|v| v + 1e-3);
    let out = tr.step(&input(0.02, &m)).unwrap();
    if out.status != TrackStatus::Initializing {
        assert!((out.position_m - y).norm() < 0.2, "{out:?}");
    }
}

#[test]
fn the_innovations_per_channel_sum_to_the_nis_and_show_the_gated_reading() {
    // A static sender with exact readings, microphone 2 missing from k = 40 and microphone 1
    // off by 20 us (gated: the STD is 0.1 us) at k = 60.
    let mics = four_mics();
    let mut setup = InstallationSetup::new(mics.clone(), 1e-7, air());
    setup.qa_m2_per_s3 = 1e-10;
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    assert!(tr.innovations().iter().all(Option::is_none));
    let y = Point3::new(0.45, 0.16, 0.02);
    let bias = 20e-6;
    let mut checked = 0;
    for k in 0..80 {
        let mut tof = tofs(&mics, &y);
        if k >= 40 {
            tof[2] = None;
        }
        if k == 60 {
            tof[1] = tof[1].map(|t| t + bias);
        }
        let out = tr.step(&input(0.02 * k as f64, &tof)).unwrap();
        let inn = tr.innovations();
        assert_eq!(inn.len(), 4);
        let accepted = inn.iter().flatten().filter(|v| v.accepted).count();
        assert_eq!(accepted as u32, out.accepted, "{k}");
        for (i, v) in inn.iter().enumerate() {
            let gated = out.gated_mask & (1 << i) != 0;
            let missing = out.missing_mask & (1 << i) != 0;
            assert_eq!(v.is_none(), missing, "{k} {i}");
            if let Some(v) = v {
                assert!(v.nu_s.is_finite() && v.variance_s2 > 0.0, "{k} {i}: {v:?}");
                assert_eq!(v.accepted, !gated, "{k} {i}");
                assert_eq!(v.std_s(), v.variance_s2.sqrt());
            }
        }
        if out.nis_dof > 0 {
            let sum: f64 = inn
                .iter()
                .flatten()
                .filter(|v| v.accepted)
                .map(|v| v.nu_s * v.nu_s / v.variance_s2)
                .sum();
            assert!(
                (sum - out.nis).abs() <= 1e-12 * out.nis.max(1e-300),
                "{k}: {sum} {}",
                out.nis
            );
            checked += 1;
        }
        if k == 60 {
            assert_eq!(out.gated_mask, 1 << 1);
            let v = inn[1].unwrap();
            assert!(!v.accepted);
            // The gated reading's innovation is the bias, far outside its predicted STD.
            assert!((v.nu_s - bias).abs() < 1e-7, "{v:?}");
            assert!(v.nu_s.abs() > 5.0 * v.std_s());
        }
    }
    assert!(checked > 70);
}
