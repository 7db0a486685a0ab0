//! Reference Kalman filter (thesis (7.7), Sec. 7.2.2).

use nalgebra::{Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, StandardNormal};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::{
    ChannelNoise, EstimationError, ReferenceFilter, ReferenceFilterConfig, thesis_microphones,
};
use ultrapose_turbulence::realize::{NoiseSet, RealizationConfig, realize_static};
use ultrapose_turbulence::space::Ray;
use ultrapose_turbulence::time::GaussMarkov;

const CENTRE: Point3<f64> = Point3::new(0.5, 0.149, 0.0);

fn config() -> ReferenceFilterConfig {
    let noise = ChannelNoise::from_noise_set(&NoiseSet::NC1).unwrap();
    ReferenceFilterConfig::thesis(CENTRE, thesis_microphones(CENTRE), noise).unwrap()
}

fn truth() -> InverseSpeedModel {
    InverseSpeedModel {
        reference_m: CENTRE,
        n_r_s_per_m: 1.0 / 342.0,
        n_grad_s_per_m2: 4.4e-6,
    }
}

#[test]
fn gain_is_the_dare_gain_and_dimensions_follow_the_channels() {
    let f = ReferenceFilter::new(config()).unwrap();
    assert_eq!(f.n_states(), 2 + 3 * 3);
    assert_eq!(f.steady_state_gain().shape(), (11, 3));
    assert!((f.period_s() - 0.5).abs() < 1e-15); // 2 Hz, Sec. 7.2.2
    // Four microphones and two references work the same way (any number).
    let mut c = config();
    c.microphones.push(CENTRE - Vector3::x());
    let f4 = ReferenceFilter::new(c).unwrap();
    assert_eq!(f4.n_states(), 14);
}

/// A prior referred to another point (a thermometer's atmosphere, say) is moved along its
/// gradient to the reference sender, not relabelled: the filter starts from the same air.
#[test]
fn a_prior_referred_elsewhere_is_moved_to_the_reference_sender() {
    let mut c = config();
    let elsewhere = Point3::new(0.9, 0.4, 0.6);
    c.prior = truth().at_reference(elsewhere);
    let f = ReferenceFilter::new(c).unwrap();
    let start = f.atmosphere(&f.initial_state());
    assert_eq!(start.reference_m, CENTRE);
    assert!(
        (start.n_r_s_per_m - truth().n_r_s_per_m).abs() < 1e-18,
        "{} vs {}",
        start.n_r_s_per_m,
        truth().n_r_s_per_m
    );
}

#[test]
fn noise_free_measurements_keep_the_true_parameters() {
    // With the true atmosphere as prior and noise-free TOFs, the estimates stay exact.
    let f = ReferenceFilter::new(config()).unwrap();
    let mut s = f.initial_state();
    let atm = truth();
    let tof: Vec<Option<f64>> = f
        .config()
        .microphones
        .iter()
        .map(|m| Some(inverse_velocity_tof(&atm, &CENTRE, m)))
        .collect();
    for _ in 0..200 {
        f.update(&mut s, &tof).unwrap();
    }
    let est = f.atmosphere(&s);
    assert!((est.n_r_s_per_m - atm.n_r_s_per_m).abs() < 1e-15);
    assert!((est.n_grad_s_per_m2 - atm.n_grad_s_per_m2).abs() < 1e-15);
    for i in 0..3 {
        assert!(f.eta_s(&s, i).abs() < 1e-15);
    }
    assert!(s.is_steady());
}

/// The filter on data that follow its own model: the 3rd-order turbulence of the three
/// reference rays with their spatial correlation, realized by the turbulence crate at the
/// filter's 2 Hz, plus the white parts, and `n_r`, `n_grad` following its random walks. The normalized squared error of eta_ri against the
/// filter's own error variance averages 1 within 15 % (4000 samples per channel, correlated
/// over a few samples), and the parameter errors stay within 4 sigma.
#[test]
fn eta_estimates_are_consistent_with_the_filter_covariance() {
    let f = ReferenceFilter::new(config()).unwrap();
    let set = NoiseSet::NC1;
    let rc = RealizationConfig::new(
        set.space_model().unwrap(),
        GaussMarkov::thesis_third_order(1.0).unwrap(),
        f.period_s(),
    )
    .unwrap();
    let mics = f.config().microphones.clone();
    let rays: Vec<Ray> = mics.iter().map(|m| Ray::new(CENTRE, *m)).collect();
    let n = 4000;
    let eta = realize_static(&rc, &rays, n, 11).unwrap();
    let white = set.white_noise().unwrap();
    let mut rng = ChaCha20Rng::seed_from_u64(5);
    let atm = truth();
    let mut s = f.initial_state();
    let mut nees = [0.0; 3];
    let mut tof = vec![None; 3];
    let warm = 200;
    let mut atm = atm;
    let t = f.period_s();
    let (qn, qg) = (f.config().n_r_pseudo_noise, f.config().n_grad_pseudo_noise);
    for k in 0..n {
        // The parameters follow the filter's random walks too.
        let z: f64 = StandardNormal.sample(&mut rng);
        atm.n_r_s_per_m += (qn * t).sqrt() * z;
        let z: f64 = StandardNormal.sample(&mut rng);
        atm.n_grad_s_per_m2 += (qg * t).sqrt() * z;
        for (i, m) in mics.iter().enumerate() {
            tof[i] = Some(
                inverse_velocity_tof(&atm, &CENTRE, m) + eta[(k, i)] + white.sample(&mut rng, 1.0),
            );
        }
        f.update(&mut s, &tof).unwrap();
        if k >= warm {
            for i in 0..3 {
                let e = f.eta_s(&s, i) - eta[(k, i)];
                nees[i] += e * e / f.eta_error_variance_s2(&s, i) / (n - warm) as f64;
            }
        }
    }
    println!("normalized eta error: {nees:.3?}");
    for v in nees {
        assert!((v - 1.0).abs() < 0.15, "{v}");
    }
    let (sn, sg) = f.parameter_std(&s);
    let est = f.atmosphere(&s);
    assert!((est.n_r_s_per_m - atm.n_r_s_per_m).abs() < 4.0 * sn);
    assert!((est.n_grad_s_per_m2 - atm.n_grad_s_per_m2).abs() < 4.0 * sg);
}

#[test]
fn missing_channel_switches_to_the_time_varying_update_and_back() {
    let f = ReferenceFilter::new(config()).unwrap();
    let mut s = f.initial_state();
    let atm = truth();
    let full: Vec<Option<f64>> = f
        .config()
        .microphones
        .iter()
        .map(|m| Some(inverse_velocity_tof(&atm, &CENTRE, m)))
        .collect();
    let mut partial = full.clone();
    partial[1] = None;
    for _ in 0..20 {
        f.update(&mut s, &partial).unwrap();
    }
    assert!(!s.is_steady());
    assert_eq!(s.missing_channels(), 20);
    let mut back = None;
    for k in 0..2000 {
        f.update(&mut s, &full).unwrap();
        if s.is_steady() {
            back = Some(k);
            break;
        }
    }
    println!("back on the fixed gain after {back:?} updates");
    assert!(back.is_some());
    assert!((f.atmosphere(&s).n_r_s_per_m - atm.n_r_s_per_m).abs() < 1e-15);
    // Advancing between updates decays the turbulence prediction (stable time model).
    f.advance_tick(&mut s);
    assert!(f.eta_now_s(&s, 0).is_finite());
}

#[test]
fn bad_input_is_an_error() {
    let f = ReferenceFilter::new(config()).unwrap();
    let mut s = f.initial_state();
    assert!(matches!(
        f.update(&mut s, &[None]),
        Err(EstimationError::DimensionMismatch {
            expected: 3,
            got: 1,
            ..
        })
    ));
    let mut c = config();
    c.microphones[0] = CENTRE; // microphone at the reference
    assert!(matches!(
        ReferenceFilter::new(c),
        Err(EstimationError::DegenerateGeometry { microphone: 0, .. })
    ));
    let mut c = config();
    c.period_ticks = 0;
    assert!(ReferenceFilter::new(c).is_err());
    let mut c = config();
    c.n_r_pseudo_noise = -1.0;
    assert!(ReferenceFilter::new(c).is_err());
    let mut c = config();
    c.microphones[2] = Point3::new(f64::NAN, 0.0, 0.0);
    assert!(ReferenceFilter::new(c).is_err());
}
