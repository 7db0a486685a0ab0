//! Multilateration: (1.2), the three-microphone case, NLS with the covariance (7.3)/(7.4),
//! degenerate geometry. Run: `cargo test -p ultrapose-acoustics --release --test multilateration`.

use nalgebra::{Matrix3, Point3, Vector3};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ultrapose_acoustics::AcousticsError;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::multilateration::{
    NlsOptions, TofModel, choose_by_prior, linear_fix, locate, nls_fix, planar_fix,
    position_covariance,
};

const C: f64 = 343.0;

fn point() -> impl Strategy<Value = Point3<f64>> {
    (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64).prop_map(|(x, y, z)| Point3::new(x, y, z))
}

/// Smallest RMS thickness over RMS spread of a point set (0: coplanar).
fn flatness(points: &[Point3<f64>]) -> f64 {
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f64;
    let mut s = Matrix3::zeros();
    for p in points {
        let q = p.coords - c;
        s += q * q.transpose();
    }
    let e = s.symmetric_eigenvalues();
    (e.min() / e.max()).sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Noise-free round trip to 1e-9 m for random geometries (4..8 microphones in a 4 m cube,
    /// not too flat, sender at least 0.2 m from every microphone), linear (1.2) and NLS.
    #[test]
    fn noise_free_round_trip(mics in prop::collection::vec(point(), 4..9), sender in point()) {
        prop_assume!(flatness(&mics) > 0.05);
        prop_assume!(mics.iter().all(|m| (m - sender).norm() > 0.2));
        let model = TofModel::constant(C);
        let ranges: Vec<Option<f64>> = mics.iter().map(|m| Some((m - sender).norm())).collect();
        let lin = linear_fix(&mics, &ranges).unwrap();
        prop_assert!((lin - sender).norm() < 1e-9, "linear {}", (lin - sender).norm());
        let tofs: Vec<Option<f64>> = mics.iter().map(|m| Some(model.tof(&sender, m))).collect();
        let fix = locate(&mics, &tofs, &[1e-7], &model, None, &NlsOptions::default()).unwrap();
        prop_assert!((fix.position_m - sender).norm() < 1e-9, "nls {}", (fix.position_m - sender).norm());
        // covariance symmetric positive definite
        let cov = fix.covariance_m2;
        prop_assert!((cov - cov.transpose()).abs().max() < 1e-20);
        prop_assert!(cov.symmetric_eigenvalues().min() > 0.0);
    }

    /// Three microphones: the two mirror solutions contain the truth, the prior picks it, and
    /// the NLS keeps it (sender at least 0.3 m off the microphone plane).
    #[test]
    fn three_microphones(
        a in point(), b in point(), c in point(), foot in point(),
        height in 0.3..2.0f64, above in any::<bool>()
    ) {
        let mics = [a, b, c];
        let n = (b - a).cross(&(c - a));
        prop_assume!(n.norm() > 0.5);
        // The sender `height` off the microphone plane (constructed rather than filtered, so
        // that proptest does not run out of accepted cases).
        let nh = n.normalize();
        let h = if above { height } else { -height };
        let sender = foot - nh * (foot - a).dot(&nh) + nh * h;
        let ranges: Vec<Option<f64>> = mics.iter().map(|m| Some((m - sender).norm())).collect();
        let sols = planar_fix(&mics, &ranges).unwrap();
        let best = choose_by_prior(&sols, &(sender + Vector3::new(0.05, -0.03, 0.02)));
        prop_assert!((best - sender).norm() < 1e-8, "{}", (best - sender).norm());
        let mirror = if (sols[0] - sender).norm() < 1e-8 { sols[1] } else { sols[0] };
        prop_assert!((mirror - sender).norm() > 0.5);
        let model = TofModel::constant(C);
        let tofs: Vec<Option<f64>> = mics.iter().map(|m| Some(model.tof(&sender, m))).collect();
        let fix = locate(&mics, &tofs, &[1e-7], &model, Some(sender + Vector3::new(0.1, 0.0, 0.0)), &NlsOptions::default()).unwrap();
        prop_assert!((fix.position_m - sender).norm() < 1e-9);
        // without a prior it is an error that names both solutions
        let err = locate(&mics, &tofs, &[1e-7], &model, None, &NlsOptions::default()).unwrap_err();
        let is_ambiguous = matches!(err, AcousticsError::AmbiguousSolution { .. });
        prop_assert!(is_ambiguous);
    }
}

#[test]
fn inverse_speed_model_round_trip() {
    // (7.6) with the simulation atmosphere of Sec. 8.1 (n_r = 1/342, n_grad = 4.4e-6) and the
    // three microphones of Sec. 8.1.1 plus one more: NLS recovers the sender to 1e-9 m.
    let model = TofModel::InverseSpeed {
        model: InverseSpeedModel {
            reference_m: Point3::new(0.5, 0.149, 0.0),
            n_r_s_per_m: 1.0 / 342.0,
            n_grad_s_per_m2: 4.4e-6,
        },
        hardware_delay_s: 0.1e-6,
    };
    let mics = [
        Point3::new(1.5, 0.149, 0.0),
        Point3::new(0.5, 1.149, 0.0),
        Point3::new(0.5, 0.149, 1.0),
        Point3::new(1.2, 1.0, 1.1),
    ];
    let sender = Point3::new(0.62, 0.21, -0.13);
    let tofs: Vec<Option<f64>> = mics.iter().map(|m| Some(model.tof(&sender, m))).collect();
    let fix = locate(&mics, &tofs, &[1e-7], &model, None, &NlsOptions::default()).unwrap();
    assert!((fix.position_m - sender).norm() < 1e-9);
    // With the fourth reading missing, the three of Sec. 8.1.1 and a prior suffice.
    let mut three = tofs.clone();
    three[3] = None;
    let fix3 = locate(
        &mics,
        &three,
        &[1e-7],
        &model,
        Some(Point3::new(0.5, 0.149, 0.0)),
        &NlsOptions::default(),
    )
    .unwrap();
    assert!((fix3.position_m - sender).norm() < 1e-9);
    assert_eq!(fix3.channels, 3);
}

#[test]
fn covariance_matches_eq_7_4_empirically() {
    // thesis (7.3)/(7.4): the empirical covariance of NLS fixes over N = 4000 noisy trials
    // (fixed seed) matches P_ss = (H^T Q^-1 H)^-1. Each entry's sampling standard error is
    // sqrt((P_jj P_kk + P_jk^2) / (N - 1)); we allow 4 of them (a 4-sigma bound per entry;
    // the fix is nonlinear but at sigma = 1 us, 0.34 mm, the bias is ~1e-7 of the range).
    let mics = [
        Point3::new(1.5, 0.149, 0.0),
        Point3::new(0.5, 1.149, 0.0),
        Point3::new(0.5, 0.149, 1.0),
        Point3::new(-0.2, -0.5, 0.7),
        Point3::new(1.1, -0.6, -0.4),
    ];
    let sigmas = [1e-6, 1e-6, 2e-6, 1e-6, 1.5e-6];
    let sender = Point3::new(0.5, 0.149, 0.0);
    let model = TofModel::constant(C);
    let p = position_covariance(&mics, &sender, &sigmas, C).unwrap();
    let n = 4000;
    let mut rng = ChaCha8Rng::seed_from_u64(7_4);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let mut errs = Vec::with_capacity(n);
    let mut tofs = vec![None; mics.len()];
    for _ in 0..n {
        for (i, m) in mics.iter().enumerate() {
            tofs[i] = Some(model.tof(&sender, m) + sigmas[i] * unit.sample(&mut rng));
        }
        let fix = locate(&mics, &tofs, &sigmas, &model, None, &NlsOptions::default()).unwrap();
        // the reported covariance is (7.4) evaluated at the fix instead of the truth: the
        // directions differ by ~ sigma c / d ~ 1e-3 rad, so 1e-2 relative is ample
        assert!((fix.covariance_m2 - p).abs().max() < 1e-2 * p.abs().max());
        errs.push(fix.position_m - sender);
    }
    let mean = errs.iter().fold(Vector3::zeros(), |a, e| a + e) / n as f64;
    let mut emp = Matrix3::zeros();
    for e in &errs {
        let d = e - mean;
        emp += d * d.transpose();
    }
    emp /= (n - 1) as f64;
    for j in 0..3 {
        for k in 0..3 {
            let se = ((p[(j, j)] * p[(k, k)] + p[(j, k)].powi(2)) / (n - 1) as f64).sqrt();
            assert!(
                (emp[(j, k)] - p[(j, k)]).abs() < 4.0 * se,
                "({j},{k}): emp {:e} vs (7.4) {:e}, se {se:e}",
                emp[(j, k)],
                p[(j, k)]
            );
        }
        // the mean error is within 4 standard errors of zero (unbiased to this precision)
        assert!(mean[j].abs() < 4.0 * (p[(j, j)] / n as f64).sqrt());
    }
}

#[test]
fn degenerate_geometry_is_an_error_not_nan() {
    let model = TofModel::constant(C);
    let s = Point3::new(0.3, 0.2, 0.8);
    let opts = NlsOptions::default();
    let tofs_for = |mics: &[Point3<f64>]| {
        mics.iter()
            .map(|m| Some(model.tof(&s, m)))
            .collect::<Vec<_>>()
    };
    // coplanar (z = 0) microphones: (1.2) refuses ...
    let flat = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
        Point3::new(1.0, 1.0, 0.0),
    ];
    let ranges: Vec<Option<f64>> = flat.iter().map(|m| Some((m - s).norm())).collect();
    assert!(matches!(
        linear_fix(&flat, &ranges),
        Err(AcousticsError::CoplanarPoints { count: 4, .. })
    ));
    // ... but with a prior the planar case still locates the sender
    let fix = locate(
        &flat,
        &tofs_for(&flat),
        &[1e-7],
        &model,
        Some(Point3::new(0.0, 0.0, 1.0)),
        &opts,
    )
    .unwrap();
    assert!((fix.position_m - s).norm() < 1e-9);
    // collinear microphones: error
    let line = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(2.0, 0.0, 0.0),
        Point3::new(3.0, 0.0, 0.0),
    ];
    let e = locate(&line, &tofs_for(&line), &[1e-7], &model, Some(s), &opts).unwrap_err();
    assert!(matches!(e, AcousticsError::CollinearPoints { .. }), "{e}");
    // too few channels
    let mics = [
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
        Point3::new(0.0, 0.0, 1.0),
        Point3::new(-1.0, -1.0, -1.0),
    ];
    let mut t = tofs_for(&mics);
    t[0] = None;
    t[1] = None;
    let e = locate(&mics, &t, &[1e-7], &model, Some(s), &opts).unwrap_err();
    assert!(
        matches!(
            e,
            AcousticsError::TooFewChannels {
                available: 2,
                required: 3,
                ..
            }
        ),
        "{e}"
    );
    // a sender in the plane of three microphones: the covariance is singular -> error
    let three = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];
    let inplane = Point3::new(0.3, 0.3, 0.0);
    let tt: Vec<Option<f64>> = three.iter().map(|m| Some(model.tof(&inplane, m))).collect();
    let e = nls_fix(&three, &tt, &[1e-7], &model, inplane, &opts).unwrap_err();
    assert!(matches!(e, AcousticsError::Singular { .. }), "{e}");
    // NaN readings count as missing; bad sigma and lengths are errors
    let mut tn = tofs_for(&mics);
    tn[2] = Some(f64::NAN);
    assert_eq!(
        locate(&mics, &tn, &[1e-7], &model, Some(s), &opts)
            .unwrap()
            .channels,
        3
    );
    assert!(matches!(
        locate(&mics, &tofs_for(&mics), &[0.0], &model, None, &opts),
        Err(AcousticsError::OutOfRange { .. })
    ));
    assert!(matches!(
        locate(&mics, &tofs_for(&mics)[..3], &[1e-7], &model, None, &opts),
        Err(AcousticsError::LengthMismatch { .. })
    ));
    // inconsistent ranges for three microphones: NoIntersection, not NaN
    let bad = [Some(0.1), Some(0.1), Some(0.1)];
    assert!(matches!(
        planar_fix(&three, &bad),
        Err(AcousticsError::NoIntersection { .. })
    ));
}
