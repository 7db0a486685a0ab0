//! Space model: quadrature of (6.10) against the closed forms of Ch. 6 and App. A, and
//! against an independent nested quadrature.

use nalgebra::{Point3, Vector3};
use std::f64::consts::PI;
use ultrapose_turbulence::space::*;

fn ray(s: [f64; 3], m: [f64; 3]) -> Ray {
    Ray::new(Point3::from(s), Point3::from(m))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Correlation distances of the thesis: D1 = 24 cm, D2 = 38 cm (large room), 90 cm (small
/// room, Sec. 6.2.2) and 600 mm (Table 8.3).
const DS: [f64; 4] = [0.24, 0.38, 0.6, 0.9];

#[test]
fn single_ray_matches_eq_6_13_and_gaussian_erf_form() {
    for &d in &DS {
        for &len in &[1e-4, 0.05, 0.3, 1.0, 2.0, 5.0] {
            let r = ray([0.1, -0.2, 0.3], [0.1 + len * 0.6, -0.2, 0.3 + len * 0.8]);
            let k = SpaceKernel::exponential(d).unwrap();
            let q = p_ii(&k, &r, &r);
            // thesis eq. (6.13); tolerance: 1e-10 is the quadrature's target, plus rounding.
            let c = variance_exponential_closed(len, d);
            assert!(rel(q, c) < 2e-10, "exp d={d} len={len}: {q} vs {c}");
            let k = SpaceKernel::gaussian(d).unwrap();
            let q = p_ii(&k, &r, &r);
            let c = variance_gaussian_closed(len, d);
            assert!(rel(q, c) < 2e-10, "gauss d={d} len={len}: {q} vs {c}");
        }
    }
}

#[test]
fn collinear_rays_match_corrected_eq_6_14() {
    // thesis eq. (6.14) with the sign correction of REPRODUCTION.md ("Turbulence").
    for &d in &DS {
        let k = SpaceKernel::exponential(d).unwrap();
        for &di in &[0.3, 0.65, 1.0] {
            for &gamma in &[1.0, 1.2, 2.0, 3.3, 7.0] {
                let dir = Vector3::new(1.0, 2.0, -0.5).normalize();
                let s = Point3::new(0.2, 0.1, 0.0);
                let a = Ray::new(s, s + dir * di);
                let b = Ray::new(s, s + dir * (gamma * di));
                let closed = covariance_collinear_closed(di, gamma, d);
                assert!(rel(p_ii(&k, &a, &b), closed) < 2e-10);
                // Reversing a ray changes nothing; sharing the microphone instead is the same.
                let b_rev = Ray::new(b.microphone, b.sender);
                assert!(rel(p_ii(&k, &a, &b_rev), closed) < 2e-10);
                let cc = correlation_collinear_closed(di, gamma, d);
                assert!((correlation(&k, &a, &b) - cc).abs() < 1e-9);
                // Between the limits C = 1 (correlated) and sqrt(1/gamma) (uncorrelated).
                assert!(cc <= 1.0 + 1e-12 && cc >= (1.0 / gamma).sqrt() - 1e-12);
            }
        }
    }
}

#[test]
fn opposite_rays_from_a_shared_endpoint_factorize() {
    // Rays leaving one point in opposite directions: exp(-(s+t)/D) separates, so
    // P_II = D^2 (1 - e^{-d1/D})(1 - e^{-d2/D}) exactly (App. A, 135-180 deg branch).
    let k = SpaceKernel::exponential(0.6).unwrap();
    let a = ray([0.0, 0.0, 0.0], [0.7, 0.0, 0.0]);
    let b = ray([0.0, 0.0, 0.0], [-1.3, 0.0, 0.0]);
    let exact = 0.36 * (1.0 - (-0.7f64 / 0.6).exp()) * (1.0 - (-1.3f64 / 0.6).exp());
    assert!(rel(p_ii(&k, &a, &b), exact) < 2e-10);
}

fn shared_endpoint_pair(phi: f64, d1: f64, d2: f64) -> (Ray, Ray) {
    let s = Point3::new(0.3, -0.1, 0.2);
    let a = Ray::new(s, s + Vector3::new(d1, 0.0, 0.0));
    let b = Ray::new(s, s + Vector3::new(phi.cos(), phi.sin(), 0.0) * d2);
    (a, b)
}

#[test]
fn shared_endpoint_polar_agrees_with_nested_quadrature() {
    for kernel in [
        SpaceKernel::exponential(0.24).unwrap(),
        SpaceKernel::gaussian(0.38).unwrap(),
    ] {
        for &phi in &[
            1e-7,
            1e-4,
            0.01,
            0.1,
            0.5,
            1.0,
            1.5,
            PI / 2.0,
            2.0,
            2.5,
            3.0,
            PI - 1e-5,
        ] {
            for &(d1, d2) in &[(1.0, 1.0), (0.3, 1.4), (2.0, 0.5)] {
                let (a, b) = shared_endpoint_pair(phi, d1, d2);
                let p = p_ii_with_tolerance(&kernel, &a, &b, 1e-12);
                let n = p_ii_nested(&kernel, &a, &b, 1e-12);
                // Both target 1e-12; agreement to 1e-10 leaves room for the nested method's
                // error estimate near the corner singularity.
                assert!(
                    rel(p.value_m2, n.value_m2) < 1e-10,
                    "{kernel:?} phi={phi} d=({d1},{d2}): {p:?} vs {n:?}"
                );
            }
        }
    }
}

#[test]
fn general_pairs_agree_with_nested_and_are_symmetric() {
    // A deterministic spread of pairs: skew, intersecting, nearly parallel, far apart.
    let mut state = 0x1234_5678_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let kernel = SpaceKernel::exponential(0.6).unwrap();
    for i in 0..200 {
        let a = ray([next(), next(), next()], [next() + 1.0, next(), next()]);
        let b = if i % 4 == 0 {
            // Nearly parallel to a, offset by a few centimetres.
            let off = Vector3::new(next(), next(), next()) * 0.05;
            let tilt = Vector3::new(next(), next(), next()) * 1e-3;
            Ray::new(a.sender + off, a.microphone + off + tilt)
        } else if i % 4 == 1 {
            // Intersecting a in its interior.
            let mid = a.sender + (a.microphone - a.sender) * 0.4;
            let dir = Vector3::new(next(), next(), next());
            Ray::new(mid - dir * 0.5, mid + dir * 0.7)
        } else {
            ray([next(), next(), next()], [next(), next() + 1.0, next()])
        };
        let p = p_ii_with_tolerance(&kernel, &a, &b, 1e-12).value_m2;
        let n = p_ii_nested(&kernel, &a, &b, 1e-12).value_m2;
        assert!(rel(p, n) < 1e-9, "pair {i}: {p} vs {n}");
        let sym = p_ii_with_tolerance(&kernel, &b, &a, 1e-12).value_m2;
        assert!(rel(sym, p) < 1e-10);
        let rev =
            p_ii_with_tolerance(&kernel, &Ray::new(a.microphone, a.sender), &b, 1e-12).value_m2;
        assert!(
            rel(rev, p) < 1e-10,
            "pair {i} rev: {rev} vs {p}, {a:?} {b:?}"
        );
    }
}

#[test]
fn default_tolerance_reaches_1e_8_relative() {
    // The default (1e-10 requested) is checked against the nested quadrature at 1e-13 over
    // shared-endpoint pairs, the hardest common case in the realization.
    let kernel = SpaceKernel::exponential(0.6).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..=90 {
        let phi = PI * i as f64 / 90.0 + 1e-9;
        let (a, b) = shared_endpoint_pair(phi, 1.0, 0.8);
        let p = p_ii(&kernel, &a, &b);
        let n = p_ii_nested(&kernel, &a, &b, 1e-13).value_m2;
        worst = worst.max(rel(p, n));
    }
    eprintln!("default tolerance: worst relative error {worst:.2e} over 0..180 deg");
    assert!(worst < 1e-8);
}

#[test]
fn app_a_approximation_exact_limits_and_error_over_angle() {
    for &d in &[0.24, 0.6, 0.9] {
        for &di in &[0.3, 1.0] {
            for &gamma in &[1.0, 1.5, 3.0] {
                // φ = 0: the approximate norm is exact on collinear vectors -> corrected F0.
                let f0 = covariance_collinear_closed(di, gamma, d);
                assert!(rel(app_a_approximation(di, gamma, 0.0, d), f0) < 1e-12);
                // φ = 180°: printed last branch F(b_p1)(exp(-α γ d_i) - 1) = product form.
                let prod = d * d * (1.0 - (-di / d).exp()) * (1.0 - (-gamma * di / d).exp());
                assert!(rel(app_a_approximation(di, gamma, PI, d), prod) < 1e-12);
            }
        }
    }
    // Error of the approximation against the quadrature over 0..180 deg (App. A's range),
    // for a 1 m ray and gamma in {1, 1.5, 3}. The approximate norm max + min/2 is never
    // smaller than the 2-norm, so the approximation never exceeds the quadrature.
    let mut overall: f64 = 0.0;
    for &d in &[0.24, 0.6, 0.9] {
        let k = SpaceKernel::exponential(d).unwrap();
        for &gamma in &[1.0, 1.5, 3.0] {
            let (mut worst, mut worst_at) = (0.0_f64, 0.0);
            for i in 0..=36 {
                let phi = PI * i as f64 / 36.0;
                let (a, b) = shared_endpoint_pair(phi, 1.0, gamma);
                let q = p_ii(&k, &a, &b);
                let approx = app_a_approximation(1.0, gamma, phi, d);
                assert!(approx <= q * (1.0 + 1e-12), "D={d} gamma={gamma} phi={phi}");
                let e = rel(approx, q);
                if e > worst {
                    worst = e;
                    worst_at = phi.to_degrees();
                }
            }
            eprintln!(
                "App. A, D1 = {d} m, d_i = 1 m, gamma = {gamma}: worst relative error {worst:.3} at {worst_at:.0} deg"
            );
            overall = overall.max(worst);
        }
    }
    // Bound: the measured worst case (0.155, D1 = 0.24 m, gamma = 3, 105 deg) rounded up.
    assert!(overall < 0.17, "{overall}");
    assert!(
        overall > 1e-3,
        "the approximation cannot be exact away from 0 and 180 deg"
    );
}

#[test]
fn app_a_printed_closed_form_matches_its_exact_evaluation() {
    // thesis App. A closed form (F0 sign-corrected, REPRODUCTION.md) against our exact
    // evaluation of the same approximate integral: rounding-level agreement for γ >= 1.5 at
    // every angle (tolerance 1e-12), including |φ| = arctan 2 and the branch boundaries.
    for &d in &[0.24, 0.6, 0.9] {
        for &gamma in &[1.5, 2.0, 3.0, 5.0] {
            let mut angles: Vec<f64> = (0..=180).map(|i| (i as f64).to_radians()).collect();
            angles.extend([2f64.atan(), PI - 2f64.atan(), PI / 4.0, 3.0 * PI / 4.0]);
            for &phi in &angles {
                for di in [0.3, 1.0] {
                    let a = app_a_approximation(di, gamma, phi, d);
                    let p = app_a_printed(di, gamma, phi, d);
                    assert!(
                        rel(p, a) < 1e-12,
                        "D={d} gamma={gamma} phi={} d_i={di}: {p} vs {a}",
                        phi.to_degrees()
                    );
                }
            }
        }
    }
    // Near γ = 1 the printed branches do not hold around 40 deg (measured 4.6e-3 at γ = 1).
    let mut worst: f64 = 0.0;
    for i in 1..180 {
        let phi = (i as f64).to_radians();
        worst = worst.max(rel(
            app_a_printed(1.0, 1.0, phi, 0.6),
            app_a_approximation(1.0, 1.0, phi, 0.6),
        ));
    }
    eprintln!("App. A printed vs exact evaluation at gamma = 1: worst {worst:.2e}");
    assert!(worst > 1e-3 && worst < 1e-2);
}

#[test]
fn covariance_matrix_is_symmetric_psd() {
    let kernel = SpaceKernel::exponential(0.6).unwrap();
    let mics = [[1.5, 0.149, 0.0], [0.5, 1.149, 0.0], [0.5, 0.149, 1.0]];
    let mut rays = Vec::new();
    for k in 0..12 {
        let a = 2.0 * PI * k as f64 / 12.0;
        let s = [0.5 + 0.2 * a.cos(), 0.149 + 0.2 * a.sin(), 0.0];
        for m in &mics {
            rays.push(ray(s, *m));
        }
    }
    let m = covariance_matrix(&kernel, &rays);
    assert!((&m - m.transpose()).amax() == 0.0);
    let eig = m.clone().symmetric_eigen().eigenvalues;
    assert!(eig.min() > -1e-12 * eig.max(), "{}", eig.min());
}

#[test]
fn appendix_a_evaluation_applies_to_rays_sharing_an_endpoint_only() {
    use ultrapose_turbulence::space::{PiiEvaluation, covariance_matrix};
    let exact = SpaceKernel::exponential(0.6).unwrap();
    let app = exact.with_evaluation(PiiEvaluation::AppendixA).unwrap();
    assert_eq!(app.evaluation(), PiiEvaluation::AppendixA);
    let mic = Point3::new(1.5, 0.149, 0.0);
    let centre = Point3::new(0.5, 0.149, 0.0);
    let side = Point3::new(0.5, 0.349, 0.0);
    let (r_centre, r_side) = (Ray::new(centre, mic), Ray::new(side, mic));
    // A ray's variance (phi = 0, gamma = 1) is App. A's F0, equal to the exact one.
    assert!(rel(p_ii(&app, &r_side, &r_side), p_ii(&exact, &r_side, &r_side)) < 1e-10);
    // Sharing the microphone at 11 degrees: App. A's closed form, below the exact value.
    let d_side = (mic - side).norm();
    let phi = (centre - mic).angle(&(side - mic));
    let expected = app_a_approximation(1.0, d_side, phi, 0.6);
    let got = p_ii(&app, &r_centre, &r_side);
    assert!(rel(got, expected) < 1e-12, "{got} vs {expected}");
    let ratio = got / p_ii(&exact, &r_centre, &r_side);
    assert!(ratio > 0.95 && ratio < 0.975, "App. A / exact = {ratio}");
    // The same value whichever way the rays run and whichever is first.
    let flipped = Ray::new(mic, side);
    assert!(rel(p_ii(&app, &flipped, &r_centre), got) < 1e-12);
    // Sharing the sender works as sharing the microphone.
    let other_mic = Point3::new(0.5, 1.149, 0.0);
    let shared_sender = p_ii(&app, &r_centre, &Ray::new(centre, other_mic));
    let printed = app_a_printed(1.0, 1.0, std::f64::consts::FRAC_PI_2, 0.6);
    assert!(
        rel(shared_sender, printed) < 1e-9,
        "{shared_sender} vs {printed}"
    );
    // Rays without a common endpoint are evaluated exactly.
    let r_other = Ray::new(side, other_mic);
    assert_eq!(
        p_ii(&app, &r_centre, &r_other),
        p_ii(&exact, &r_centre, &r_other)
    );
    // A matrix of such entries stays symmetric.
    let m = covariance_matrix(&app, &[r_centre, r_side, r_other]);
    assert!((m.clone() - m.transpose()).amax() < 1e-15);
    // App. A is derived for the exponential kernel only.
    assert!(
        SpaceKernel::gaussian(0.38)
            .unwrap()
            .with_evaluation(PiiEvaluation::AppendixA)
            .is_err()
    );
}

#[test]
fn appendix_a_cannot_be_the_realization_covariance() {
    // The 39 channels of the thesis's circle simulations (12 virtual senders on the 0.2 m
    // circle and the reference at its centre, three microphones 1 m away along the axes,
    // Sec. 8.1.3): with exact (6.10) the matrix is positive semi-definite; with App. A for the
    // pairs sharing an endpoint (exact for the others) it is clearly indefinite, so App. A can
    // serve the compensation gains but not the Cholesky factor of the realization.
    use ultrapose_turbulence::space::{PiiEvaluation, covariance_matrix};
    let centre = Point3::new(0.5, 0.149, 0.0);
    let mut senders: Vec<Point3<f64>> = (0..12)
        .map(|k| {
            let a = k as f64 * PI / 6.0;
            centre + Vector3::new(0.2 * a.cos(), 0.2 * a.sin(), 0.0)
        })
        .collect();
    senders.push(centre);
    let mics = [Vector3::x(), Vector3::y(), Vector3::z()].map(|d| centre + d);
    let rays: Vec<Ray> = senders
        .iter()
        .flat_map(|s| mics.iter().map(move |m| Ray::new(*s, *m)))
        .collect();
    let exact = SpaceKernel::exponential(0.6).unwrap();
    let app = exact.with_evaluation(PiiEvaluation::AppendixA).unwrap();
    let min_rel = |k: &SpaceKernel| {
        let m = covariance_matrix(k, &rays);
        let max = m.diagonal().max();
        m.symmetric_eigen().eigenvalues.min() / max
    };
    let (e, a) = (min_rel(&exact), min_rel(&app));
    println!("smallest eigenvalue / largest variance: exact {e:.2e}, App. A {a:.3}");
    assert!(e > -1e-10, "exact: {e}");
    assert!(a < -0.02, "App. A: {a}");
}
