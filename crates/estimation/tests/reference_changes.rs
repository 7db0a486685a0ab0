//! Changes of the air in the reference Kalman filter (thesis (7.7), Sec. 7.2.2; the
//! temperature dependence of the sound speed (1.4)): steps and drifts of the air
//! temperature are detected on the reference readings, the atmosphere follows them, the
//! filter's covariance of `n_r` covers its error, and the thesis's turbulence (NC1, NC2 of
//! Table 8.3) raises no alarm.

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, sound_speed_from_temperature};
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::reference::{DEFAULT_CHANGE_HOLD_UPDATES, DEFAULT_CHANGE_WARMUP_UPDATES};
use ultrapose_estimation::{
    AtmosphereWarning, ChannelNoise, EstimationError, ReferenceFilter, ReferenceFilterConfig,
    ReferenceState, thesis_microphones,
};
use ultrapose_turbulence::realize::{NoiseSet, RealizationConfig, realize_static};
use ultrapose_turbulence::space::Ray;
use ultrapose_turbulence::time::GaussMarkov;

const CENTRE: Point3<f64> = Point3::new(0.5, 0.149, 0.0);

fn filter(set: &NoiseSet) -> ReferenceFilter {
    let noise = ChannelNoise::from_noise_set(set).unwrap();
    ReferenceFilter::new(
        ReferenceFilterConfig::thesis(CENTRE, thesis_microphones(CENTRE), noise).unwrap(),
    )
    .unwrap()
}

/// The Sec. 8.1 air with its temperature raised by `dt_k`, K ((1.4)).
fn air(dt_k: f64) -> InverseSpeedModel {
    let base = 342.0f64;
    let theta = 273.0 * ((base / 331.4).powi(2) - 1.0);
    InverseSpeedModel {
        reference_m: CENTRE,
        n_r_s_per_m: 1.0 / sound_speed_from_temperature(theta + dt_k).unwrap(),
        n_grad_s_per_m2: 4.4e-6,
    }
}

struct Run {
    /// Per update: n_r error (s/m), its STD (s/m), flagged, change detected.
    err: Vec<f64>,
    std: Vec<f64>,
    uncertain: Vec<bool>,
    changed: Vec<bool>,
    z: Vec<f64>,
    state: ReferenceState,
}

/// Runs `n` updates of the filter on the realized turbulence of `seed` with the air
/// temperature offset `temp(k)` (K) at update `k`.
fn run(set: &NoiseSet, seed: u64, n: usize, temp: impl Fn(usize) -> f64) -> Run {
    let f = filter(set);
    let rc = RealizationConfig::new(
        set.space_model().unwrap(),
        GaussMarkov::thesis_third_order(1.0).unwrap(),
        f.period_s(),
    )
    .unwrap();
    let mics = f.config().microphones.clone();
    let rays: Vec<Ray> = mics.iter().map(|m| Ray::new(CENTRE, *m)).collect();
    let eta = realize_static(&rc, &rays, n, seed).unwrap();
    let white = set.white_noise().unwrap();
    let mut rng = ChaCha20Rng::seed_from_u64(seed ^ 0x5eed);
    let mut s = f.initial_state();
    let mut tof = vec![None; mics.len()];
    let mut out = Run {
        err: vec![],
        std: vec![],
        uncertain: vec![],
        changed: vec![],
        z: vec![],
        state: s.clone(),
    };
    for k in 0..n {
        let atm = air(temp(k));
        for (i, m) in mics.iter().enumerate() {
            tof[i] = Some(
                inverse_velocity_tof(&atm, &CENTRE, m) + eta[(k, i)] + white.sample(&mut rng, 1.0),
            );
        }
        f.update(&mut s, &tof).unwrap();
        out.err.push(f.atmosphere(&s).n_r_s_per_m - atm.n_r_s_per_m);
        out.std.push(f.parameter_std(&s).0);
        out.uncertain.push(s.atmosphere_uncertain());
        out.changed.push(s.last_change().is_some());
        out.z.push(s.last_change_statistic());
    }
    out.state = s;
    out
}

/// Steps of the air of 0.1-20 K, both signs, three seeds: each is detected at the update
/// that first sees it (a single-update test: |z| > 5), and from then on the filter's `n_r`
/// error stays within 3 of its own STDs (0.08-0.1 us/m on this layout; the fault-free error
/// reaches 2.5 STDs on these seeds), as before the step. Without the detection a 2 K step
/// leaves `n_r` 10 us/m off for minutes (the thesis's pseudo noise: 0.12 K per hour).
#[test]
fn steps_of_the_air_are_detected_at_once_and_followed() {
    for seed in [1u64, 2, 3] {
        for dt in [0.1, 0.5, 2.0, 5.0, 20.0, -0.1, -2.0, -20.0] {
            let r = run(
                &NoiseSet::NC1,
                seed,
                400,
                |k| if k >= 200 { dt } else { 0.0 },
            );
            let what = format!("seed {seed}, step {dt} K");
            assert_eq!(r.state.changes(), 1, "{what}");
            assert!(r.changed[200], "{what}");
            let change = r.state.last_change();
            assert!(
                change.is_none(),
                "{what}: reported at the last update: {change:?}"
            );
            for k in 200..400 {
                let ratio = r.err[k].abs() / r.std[k];
                assert!(ratio < 3.0, "{what}: update {k}: error {ratio:.2} STDs");
            }
        }
    }
}

/// The change is reported with its size: a 2 K step moves `n_r` by -9.9 us/m at 342 m/s
/// (1.4), and the report's temperature equivalent is 2 K within the update's turbulence
/// (0.1 us/m, 0.02 K).
#[test]
fn a_change_is_reported_with_its_size() {
    let f = filter(&NoiseSet::NC1);
    let mut s = f.initial_state();
    let tof = |atm: &InverseSpeedModel| -> Vec<Option<f64>> {
        f.config()
            .microphones
            .iter()
            .map(|m| Some(inverse_velocity_tof(atm, &CENTRE, m)))
            .collect()
    };
    for _ in 0..20 {
        f.update(&mut s, &tof(&air(0.0))).unwrap();
    }
    assert_eq!(s.changes(), 0);
    f.update(&mut s, &tof(&air(2.0))).unwrap();
    let c = s.last_change().expect("a 2 K step is a change");
    assert_eq!(c.update, 20);
    assert!(!c.by_cusum);
    let dn = air(2.0).n_r_s_per_m - air(0.0).n_r_s_per_m;
    assert!(
        (c.shift_s_per_m - dn).abs() < 0.1e-6,
        "{} vs {dn}",
        c.shift_s_per_m
    );
    assert!(
        (c.temperature_change_k - 2.0).abs() < 0.02,
        "{}",
        c.temperature_change_k
    );
    assert!(s.atmosphere_uncertain());
    // Noise-free readings: the atmosphere is the new air at once.
    let est = f.atmosphere(&s).n_r_s_per_m;
    assert!((est - air(2.0).n_r_s_per_m).abs() < 1e-9, "{est}");
    let w = AtmosphereWarning::Changed {
        time_s: 10.0,
        change: c,
    };
    assert_eq!(
        w.to_string(),
        format!(
            "the air changed at 10.00 s: the reference readings moved the inverse sound speed \
             by {:+.2} us/m (about +2.0 K); the atmosphere was re-estimated from them",
            c.shift_s_per_m * 1e6
        )
    );
    // The flag holds for DEFAULT_CHANGE_HOLD_UPDATES updates, then the atmosphere settles.
    for _ in 0..DEFAULT_CHANGE_HOLD_UPDATES - 1 {
        f.update(&mut s, &tof(&air(2.0))).unwrap();
        assert!(s.atmosphere_uncertain());
    }
    let mut settled = None;
    for k in 0..200 {
        f.update(&mut s, &tof(&air(2.0))).unwrap();
        if !s.atmosphere_uncertain() {
            settled = Some(k);
            break;
        }
    }
    assert!(settled.is_some());
    assert_eq!(s.changes(), 1);
    let flagged = AtmosphereWarning::Flagged {
        samples: 120,
        from_s: 30.1,
        to_s: 32.5,
        changes: 1,
    };
    assert_eq!(
        flagged.to_string(),
        "120 position sample(s) between 30.10 s and 32.50 s are flagged: every reading \
         disagreed with the atmosphere (as before a reference reading shows a change of the \
         air), or it was uncertain after one of the 1 change(s) of the air detected"
    );
}

/// A drift of 1 K/s for 10 s (5 us/m per second): a change at every update, the atmosphere
/// flagged uncertain throughout, and the `n_r` error after each update within 3 of the
/// filter's STDs (the air moves on between updates, 2.5 us/m in 0.5 s: that is what the flag
/// says); after the drift the flag clears and the error stays within 3 STDs.
#[test]
fn a_drift_of_one_kelvin_per_second_is_followed_and_flagged() {
    for seed in [1u64, 2, 3] {
        let temp = |k: usize| (k.clamp(200, 220) - 200) as f64 * 0.5;
        let r = run(&NoiseSet::NC1, seed, 400, temp);
        for k in 201..=220 {
            assert!(r.changed[k], "seed {seed}: update {k}");
            assert!(r.uncertain[k], "seed {seed}: update {k}");
        }
        assert!(r.state.changes() >= 20 && r.state.changes() <= 21);
        // The hold (2 s), then until the STD of n_r, raised by 20 changes, is back within
        // 0.1 us on the 1 m rays of its steady state: 23 s on seed 1.
        let clear = (221..400).find(|&k| !r.uncertain[k]).expect("flag clears");
        println!(
            "seed {seed}: flag clears {:.1} s after the drift",
            (clear - 220) as f64 * 0.5
        );
        assert!(
            clear >= 220 + DEFAULT_CHANGE_HOLD_UPDATES as usize,
            "{clear}"
        );
        assert!(clear <= 300, "{clear}");
        for k in 200..400 {
            let ratio = r.err[k].abs() / r.std[k];
            assert!(ratio < 3.0, "seed {seed}: update {k}: {ratio:.2} STDs");
        }
    }
}

/// False alarms on the thesis's turbulence: 100 seeds of NC1 and of NC2 (Table 8.3), 1000 s
/// each at 2 Hz (400,000 updates, 55 hours): no change detected. For white standard normal
/// statistics the single test alone would alarm 0.23 times in as many updates; none here
/// bounds the rate below 7.5e-6 per update (3/400,000, 95 %), one in 37 hours at 2 Hz.
/// The statistic is about standard normal: its mean square over the tested updates is
/// 0.95 (the realized turbulence follows the filter's model closely, not exactly; the
/// scaling by the running RMS only ever divides), asserted within [0.9, 1.0].
#[test]
fn the_thesis_turbulence_raises_no_alarm() {
    let mut alarms = 0;
    let (mut z2, mut n) = (0.0, 0usize);
    for seed in 0..100 {
        for set in [NoiseSet::NC1, NoiseSet::NC2] {
            let r = run(&set, set.seed + seed, 2000, |_| 0.0);
            alarms += r.state.changes();
            for z in &r.z[DEFAULT_CHANGE_WARMUP_UPDATES as usize..] {
                z2 += z * z;
                n += 1;
            }
        }
    }
    let ms = z2 / n as f64;
    println!("{alarms} changes in {n} tested updates; mean z^2 {ms:.4}");
    assert_eq!(alarms, 0);
    assert!((0.9..=1.0).contains(&ms), "{ms}");
}

/// Steps too small for the single-update test (0.02-0.04 K, z below 4 on these seeds) are
/// not detected, and the `n_r` error they leave is within 4 of the filter's STDs. Between
/// 0.06 and 0.08 K, where z crosses the threshold of 5 depending on the turbulence at the
/// step, an undetected step leaves up to 5.3 STDs (seed 3, 0.07 K): the limit of a test on
/// one update; the position error stays covered (`ultrapose-sim`'s atmosphere tests).
#[test]
fn steps_below_the_threshold_leave_a_covered_error() {
    for seed in [1u64, 2, 3] {
        for dt in [0.02, 0.04] {
            let r = run(
                &NoiseSet::NC1,
                seed,
                600,
                |k| if k >= 200 { dt } else { 0.0 },
            );
            assert_eq!(r.state.changes(), 0, "seed {seed}, {dt} K");
            let worst = r
                .err
                .iter()
                .zip(&r.std)
                .map(|(e, s)| e.abs() / s)
                .fold(0.0, f64::max);
            assert!(worst < 4.0, "seed {seed}, {dt} K: {worst:.2}");
        }
    }
}

#[test]
fn detection_parameters_are_checked() {
    let noise = ChannelNoise::from_noise_set(&NoiseSet::NC1).unwrap();
    let base = ReferenceFilterConfig::thesis(CENTRE, thesis_microphones(CENTRE), noise).unwrap();
    for bad in [
        |c: &mut ReferenceFilterConfig| c.change_sigma = 0.0,
        |c: &mut ReferenceFilterConfig| c.change_sigma = f64::NAN,
        |c: &mut ReferenceFilterConfig| c.change_cusum_threshold_sigma = -1.0,
        |c: &mut ReferenceFilterConfig| c.change_cusum_allowance_sigma = f64::INFINITY,
        |c: &mut ReferenceFilterConfig| c.change_settled_s = 0.0,
    ] {
        let mut c = base.clone();
        bad(&mut c);
        assert!(matches!(
            ReferenceFilter::new(c),
            Err(EstimationError::OutOfRange { .. })
        ));
    }
    // Detection off: a 20 K step is no change, and n_r stays far off (the thesis's filter).
    let mut c = base.clone();
    c.change_sigma = f64::INFINITY;
    c.change_cusum_threshold_sigma = f64::INFINITY;
    let f = ReferenceFilter::new(c).unwrap();
    let mut s = f.initial_state();
    let tof: Vec<Option<f64>> = f
        .config()
        .microphones
        .iter()
        .map(|m| Some(inverse_velocity_tof(&air(20.0), &CENTRE, m)))
        .collect();
    for _ in 0..40 {
        f.update(&mut s, &tof).unwrap();
    }
    assert_eq!(s.changes(), 0);
    let off = (f.atmosphere(&s).n_r_s_per_m - air(20.0).n_r_s_per_m).abs();
    assert!(off > 10e-6, "{off}");
}

/// The estimator of Fig. 7.2 on noise-free readings of a static sender: a 2 K step between
/// two reference updates makes every moving reading disagree (flagged `all_rejected`, the
/// estimate a prediction: it stays within 1 um), the next reference update detects it
/// (`change`, `uncertain`), the EKF accepts the readings again, and while the atmosphere is
/// uncertain its part of the position covariance is non-zero (zero on the steady state).
#[test]
fn the_estimator_flags_a_step_and_reports_its_uncertainty() {
    use nalgebra::Vector3;
    use ultrapose_estimation::estimator::{EstimatorInput, UltrasoundEstimator};
    use ultrapose_estimation::thesis_estimator_config;
    let cfg = thesis_estimator_config(CENTRE, &NoiseSet::NC1, 3e-10, false).unwrap();
    let mics = cfg.ekf.microphones.clone();
    let mut est = UltrasoundEstimator::new(cfg).unwrap();
    let sender = CENTRE + Vector3::new(0.2, 0.1, 0.05);
    let tof = |atm: &InverseSpeedModel, s: &Point3<f64>| -> Vec<Option<f64>> {
        mics.iter()
            .map(|m| Some(inverse_velocity_tof(atm, s, m)))
            .collect()
    };
    let all = 7;
    let step_tick = 1010; // between the reference ticks 1000 and 1025
    for tick in 0..1200u64 {
        let dt = if tick >= step_tick { 2.0 } else { 0.0 };
        let (moving, reference) = (tof(&air(dt), &sender), tof(&air(dt), &CENTRE));
        let out = est
            .step(&EstimatorInput {
                tick,
                nominal_position: sender,
                tof_s: &moving,
                reference_tof_s: Some(&reference),
                qa_m2_per_s3: None,
            })
            .unwrap();
        let st = est.atmosphere_status();
        let atm_cov = est.atmosphere_position_covariance_m2(&out.position, all);
        assert!((out.position - sender).norm() < 1e-6, "tick {tick}");
        match tick {
            t if t < step_tick => {
                assert!(!st.flagged(), "tick {t}: {st:?}");
                assert_eq!(atm_cov, nalgebra::Matrix3::zeros(), "tick {t}");
            }
            t if t < 1025 => assert!(st.all_rejected && st.change.is_none(), "tick {t}"),
            1025 => {
                assert!(st.change.is_some() && st.uncertain && !st.all_rejected);
                assert!(atm_cov.trace() > 0.0);
                assert_eq!(out.accepted, 3);
            }
            _ => {}
        }
    }
    assert!(!est.atmosphere_status().flagged());
    // The error covariance holds the EKF's and more.
    let p = est
        .ekf_state()
        .covariance()
        .fixed_view::<3, 3>(0, 0)
        .into_owned();
    assert!(est.error_covariance_m2().trace() > p.trace());
}
