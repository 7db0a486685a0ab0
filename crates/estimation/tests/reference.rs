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

/// The steady-state gain of the Kalman covariance recursion
/// `P+ = (I - K H) P (I - K H)^T + K R K^T`, `P- = F P+ F^T + Q`, `K = P- H^T (H P- H^T + R)^-1`,
/// iterated from `P- = Q` (independent of the DARE solver): 30000 steps, enough for the
/// slowest closed-loop mode (|l| ~ 0.9966) to fall below rounding. Returns the gain and its
/// relative change in the last step.
fn recursion_gain(f: &ReferenceFilter) -> (nalgebra::DMatrix<f64>, f64) {
    let (ff, q, h, r) = f.scaled_model();
    let r = nalgebra::DMatrix::from_diagonal(r);
    let n = ff.nrows();
    let eye = nalgebra::DMatrix::<f64>::identity(n, n);
    let mut p = q.clone();
    let mut k_old = nalgebra::DMatrix::<f64>::zeros(n, h.nrows());
    let mut change = f64::INFINITY;
    for _ in 0..30_000 {
        let s = h * &p * h.transpose() + &r;
        let k = s.cholesky().unwrap().solve(&(h * &p)).transpose();
        let ikh = &eye - &k * h;
        let post = &ikh * &p * ikh.transpose() + &k * &r * k.transpose();
        p = ff * post * ff.transpose() + q;
        p = (&p + p.transpose()) * 0.5;
        change = (&k - &k_old).norm() / k.norm();
        k_old = k;
    }
    (k_old, change)
}

/// Larger `n_r` pseudo noise makes the innovation covariance `R + H P H^T` ill-conditioned
/// (the common `n_r` variance dwarfs the differences between the channels; condition ~6e6
/// at 1e-8 with the tracker's noise, which has no white part), which once made the DARE's
/// residual check fail (relative residual 9.4e-10 at 1e-10) although the solution was
/// accurate. Now the filter builds over the whole range, with the gain of the covariance
/// recursion and a stable loop, for the thesis's NC1 noise and for the tracker's noise.
#[test]
fn steady_state_gain_matches_the_riccati_recursion_for_large_pseudo_noise() {
    let tracker_noise = ChannelNoise::new(
        ultrapose_turbulence::space::SpaceKernel::exponential(0.6).unwrap(),
        2.9e-7,
        0.0,
        0.0,
    )
    .unwrap();
    for (name, noise) in [
        ("NC1", ChannelNoise::from_noise_set(&NoiseSet::NC1).unwrap()),
        ("tracker", tracker_noise),
    ] {
        for e in -16..=-8 {
            let mut c =
                ReferenceFilterConfig::thesis(CENTRE, thesis_microphones(CENTRE), noise).unwrap();
            c.n_r_pseudo_noise = 10f64.powi(e);
            let f = ReferenceFilter::new(c).unwrap_or_else(|err| panic!("{name} 1e{e}: {err}"));
            let (k_rec, last_change) = recursion_gain(&f);
            assert!(
                last_change < 1e-12,
                "{name} 1e{e}: recursion still moving {last_change:e}"
            );
            let k = f.steady_state_gain();
            let rel = (k - &k_rec).norm() / k_rec.norm();
            // Row by row too: the small n_grad row must not hide behind the n_r row.
            let row_rel = (0..k.nrows())
                .map(|i| (k.row(i) - k_rec.row(i)).norm() / k_rec.row(i).norm())
                .fold(0.0, f64::max);
            println!("  worst row {row_rel:.1e}");
            assert!(row_rel < 1e-7, "{name} 1e{e}: row {row_rel:e}");
            let (ff, _, h, _) = f.scaled_model();
            let closed = ff - ff * k * h;
            let rho = closed
                .complex_eigenvalues()
                .iter()
                .map(|l| l.norm())
                .fold(0.0, f64::max);
            println!(
                "{name} 1e{e}: gain vs recursion {rel:.1e} (last step {last_change:.0e}), rho {rho}"
            );
            assert!(rel < 1e-8, "{name} 1e{e}: {rel:e}");
            assert!(rho < 1.0, "{name} 1e{e}: {rho}");
        }
    }
}

/// Installations as users build them (3-6 microphones anywhere in a room, a reference sender
/// anywhere near the workspace, any TOF noise and pseudo noise that REF.toml accepts, periods
/// up to 5 s) with the tracker's noise model, which has no white part: the filter builds
/// every time, with a stable steady-state loop. Before the white floor was made relative to
/// each channel's turbulence (1e-3 of its STD), an absolute floor of 1e-6 us left R six
/// orders of magnitude below the turbulence and the DARE failed or did not return for about
/// one installation in three with five microphones (`ultrapose track` refused to start).
/// 300 cases here; 3000 passed once (42 s) after the eigenvalue solver got its fallbacks
/// (nalgebra's QR stalled on the closed loop of case 90's clustered eigenvalues).
#[test]
fn filter_builds_for_random_installations() {
    use rand::RngExt;
    let mut rng = ChaCha20Rng::seed_from_u64(20261213);
    let mut checked_against_recursion = 0;
    for case in 0..300 {
        let n_mics = rng.random_range(3..=6);
        let reference = Point3::new(
            rng.random_range(0.0..1.0),
            rng.random_range(-0.3..0.5),
            rng.random_range(-0.3..0.3),
        );
        let mut mics = Vec::new();
        while mics.len() < n_mics {
            let m = Point3::new(
                rng.random_range(-1.5..1.5),
                rng.random_range(-1.5..1.5),
                rng.random_range(0.5..2.5),
            );
            if (m - reference).norm() > 0.3 {
                mics.push(m);
            }
        }
        let tof_std_s = 10f64.powf(rng.random_range(-8.0..-6.0));
        let noise = ChannelNoise::new(
            ultrapose_turbulence::space::SpaceKernel::exponential(0.6).unwrap(),
            tof_std_s,
            0.0,
            0.0,
        )
        .unwrap();
        let mut c = ReferenceFilterConfig::thesis(reference, mics, noise).unwrap();
        c.n_r_pseudo_noise = 10f64.powf(rng.random_range(-16.0..-7.0));
        c.period_ticks = [1, 5, 25, 50, 100, 250][rng.random_range(0..6)];
        let what = format!(
            "case {case}: {n_mics} microphones, tof_std {tof_std_s:.2e} s, pseudo noise {:.1e}, \
             period {} ticks",
            c.n_r_pseudo_noise, c.period_ticks
        );
        let f = ReferenceFilter::new(c).unwrap_or_else(|e| panic!("{what}: {e}"));
        let (ff, _, h, _) = f.scaled_model();
        let closed = ff - ff * f.steady_state_gain() * h;
        let rho = ultrapose_lti::eigenvalues(&closed)
            .unwrap_or_else(|e| panic!("{what}: {e}"))
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        assert!(rho < 1.0, "{what}: spectral radius {rho}");
        if case % 20 == 0 {
            let (k_rec, last_change) = recursion_gain(&f);
            if last_change < 1e-12 {
                let rel = (f.steady_state_gain() - &k_rec).norm() / k_rec.norm();
                // 1e-5: with pseudo noise near the top of its range the innovation
                // covariance spans ~1e12 and the two computations differ by up to 7e-7.
                assert!(rel < 1e-5, "{what}: gain vs recursion {rel:e}");
                checked_against_recursion += 1;
            }
        }
    }
    assert!(
        checked_against_recursion >= 3,
        "{checked_against_recursion}"
    );
}
