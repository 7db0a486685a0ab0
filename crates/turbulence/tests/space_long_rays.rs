//! P_II (6.10) for rays much longer (or shorter) than the correlation distance: closed forms
//! for L/D from 1e-3 to 1e8, Cauchy-Schwarz for random long rays, and honest error estimates
//! (the reported error bounds the distance to a tight nested reference).

use nalgebra::{Point3, Vector3};
use proptest::prelude::*;
use std::f64::consts::PI;
use ultrapose_turbulence::space::*;

fn ray(s: [f64; 3], m: [f64; 3]) -> Ray {
    Ray::new(Point3::from(s), Point3::from(m))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// L/D from 1e-3 to 1e8, a few per decade.
fn ratios() -> Vec<f64> {
    let mut r = Vec::new();
    for e in -3..=8 {
        for m in [1.0, 2.2, 4.7] {
            let x = m * 10f64.powi(e);
            if x <= 1e8 {
                r.push(x);
            }
        }
    }
    r
}

/// Checks a quadrature estimate against an exact value: within 2e-10 relative and the
/// reported error at least the actual one (up to rounding of the exact value).
fn check(what: &str, est: PiiEstimate, exact: f64) {
    let err = (est.value_m2 - exact).abs();
    assert!(
        rel(est.value_m2, exact) < 2e-10,
        "{what}: {} vs exact {exact} ({:?})",
        est.value_m2,
        est.method
    );
    assert!(
        err <= est.error_m2 + 1e-13 * exact.abs(),
        "{what}: error {err:e} above the estimate {:e} ({:?})",
        est.error_m2,
        est.method
    );
}

#[test]
fn same_ray_matches_closed_forms_for_l_over_d_1e_minus3_to_1e8() {
    for &d in &[1e-6, 5e-6, 0.24, 0.6, 30.0] {
        for x in ratios() {
            let len = x * d;
            let s = [0.3, -0.2, 0.1];
            let r = ray(s, [s[0] + 0.6 * len, s[1], s[2] + 0.8 * len]);
            let k = SpaceKernel::exponential(d).unwrap();
            let est = p_ii_with_tolerance(&k, &r, &r, 1e-10);
            check(
                &format!("exp D={d} L/D={x}"),
                est,
                variance_exponential_closed(r.length_m(), d),
            );
            let k = SpaceKernel::gaussian(d).unwrap();
            let est = p_ii_with_tolerance(&k, &r, &r, 1e-10);
            check(
                &format!("gauss D={d} L/D={x}"),
                est,
                variance_gaussian_closed(r.length_m(), d),
            );
        }
    }
}

#[test]
fn collinear_rays_match_closed_forms_for_l_over_d_1e_minus3_to_1e8() {
    let d = 0.6;
    let k = SpaceKernel::exponential(d).unwrap();
    // Along an axis the end points are exact; see the oblique test below for the rounding.
    let e = Vector3::x();
    let at = |s: f64| Point3::origin() + e * s;
    let one_minus = |l: f64| -(-l / d).exp_m1();
    for x in ratios() {
        let len = x * d;
        for gamma in [1.0, 1.5, 7.0] {
            // Shared sender, same direction: corrected (6.14).
            let a = Ray::new(at(0.0), at(len));
            let b = Ray::new(at(0.0), at(gamma * len));
            let exact = covariance_collinear_closed(len, gamma, d);
            check(
                &format!("shared sender x={x} g={gamma}"),
                p_ii_with_tolerance(&k, &a, &b, 1e-10),
                exact,
            );
            // Shared microphone (b reversed and shifted): the same value.
            let b = Ray::new(at(len - gamma * len), at(len));
            check(
                &format!("shared mic x={x} g={gamma}"),
                p_ii_with_tolerance(&k, &a, &b, 1e-10),
                exact,
            );
            // Opposite directions from a shared sender, and disjoint with a gap of D.
            let b = Ray::new(at(0.0), at(-gamma * len));
            // (exact values from the rays' floating-point lengths and gap: for L/D = 1e-3 the
            // rounding of the end points is 1e-13 of the lengths)
            let exact = d * d * one_minus(a.length_m()) * one_minus(b.length_m());
            check(
                &format!("opposite x={x} g={gamma}"),
                p_ii_with_tolerance(&k, &a, &b, 1e-10),
                exact,
            );
            let b = Ray::new(at(len + d), at(len + d + gamma * len));
            let gap = (b.sender - a.microphone).norm();
            let exact =
                d * d * one_minus(a.length_m()) * one_minus(b.length_m()) * (-gap / d).exp();
            check(
                &format!("gap x={x} g={gamma}"),
                p_ii_with_tolerance(&k, &a, &b, 1e-10),
                exact,
            );
        }
    }
}

#[test]
fn oblique_collinear_rays_report_the_rounding_of_their_end_points() {
    // Off the axes the end points are rounded (1e-16 of their distance to the origin, 1e-10
    // of D for a gap of D at 3e6 m): the error estimate includes that, so it stays honest.
    let d = 0.6;
    let k = SpaceKernel::exponential(d).unwrap();
    let e = Vector3::new(2.0, -1.0, 2.0) / 3.0;
    let at = |s: f64| Point3::new(0.1, 0.2, 0.3) + e * s;
    let one_minus = |l: f64| -(-l / d).exp_m1();
    for x in ratios() {
        let len = x * d;
        let a = Ray::new(at(0.0), at(len));
        let b = Ray::new(at(len + d), at(2.0 * len + d));
        let est = p_ii_with_tolerance(&k, &a, &b, 1e-10);
        let exact = d * d * one_minus(len) * one_minus(len) * (-1f64).exp();
        let err = (est.value_m2 - exact).abs();
        assert!(
            err <= est.error_m2 + 1e-13 * exact,
            "x={x}: {est:?} vs {exact}"
        );
        let b = Ray::new(at(0.0), at(-len));
        let est = p_ii_with_tolerance(&k, &a, &b, 1e-10);
        let exact = d * d * one_minus(len) * one_minus(len);
        let err = (est.value_m2 - exact).abs();
        assert!(
            err <= est.error_m2 + 1e-13 * exact,
            "x={x}: {est:?} vs {exact}"
        );
    }
}

#[test]
fn perpendicular_rays_sharing_an_endpoint_reach_the_quarter_plane_limit() {
    // For L >> D the region beyond the rays' ends is negligible (e^{-L/D}): P_II is the
    // integral of the kernel over the quarter plane, pi D^2 / 2 (6.6) or pi D^2 / 4 (6.7).
    for &d in &[5e-6, 0.6] {
        for x in [1e3, 1e5, 5e5, 1e8] {
            let len = x * d;
            let a = ray([0.0, 0.0, 0.0], [len, 0.0, 0.0]);
            let b = ray([0.0, 0.0, 0.0], [0.0, len, 0.0]);
            let k = SpaceKernel::exponential(d).unwrap();
            check(
                &format!("exp D={d} x={x}"),
                p_ii_with_tolerance(&k, &a, &b, 1e-10),
                PI * d * d / 2.0,
            );
            let k = SpaceKernel::gaussian(d).unwrap();
            check(
                &format!("gauss D={d} x={x}"),
                p_ii_with_tolerance(&k, &a, &b, 1e-10),
                PI * d * d / 4.0,
            );
        }
    }
}

#[test]
fn reviewer_cases() {
    // 300 km perpendicular rays, D = 0.6 m: variances 2 D (L - D), covariance pi D^2 / 2.
    let a = ray([0.0; 3], [3e5, 0.0, 0.0]);
    let b = ray([0.0; 3], [0.0, 3e5, 0.0]);
    let k = SpaceKernel::exponential(0.6).unwrap();
    let va = p_ii(&k, &a, &a);
    let cov = p_ii(&k, &a, &b);
    assert!(rel(va, 2.0 * 0.6 * (3e5 - 0.6)) < 1e-12, "{va}");
    assert!(rel(cov, PI * 0.36 / 2.0) < 1e-10, "{cov}");
    assert!(va * p_ii(&k, &b, &b) >= cov * cov);
    // 1 m ray, D = 5 um.
    let r = ray([0.0; 3], [1.0, 0.0, 0.0]);
    let k = SpaceKernel::exponential(5e-6).unwrap();
    let est = p_ii_with_tolerance(&k, &r, &r, 1e-10);
    assert!(
        rel(est.value_m2, 2.0 * 5e-6 * (1.0 - 5e-6)) < 1e-12,
        "{est:?}"
    );
    assert!(est.error_m2 > 0.0);
}

/// Pairs with long rays (L/D up to 1e6) that no closed form covers: parallel offset,
/// skew, nearly parallel, crossing.
fn long_pairs() -> Vec<(&'static str, Ray, Ray)> {
    let l = 1e5; // D = 0.6 below: L/D ~ 1.7e5
    vec![
        (
            "parallel offset",
            ray([0.0; 3], [l, 0.0, 0.0]),
            ray([3.0, 0.2, 0.0], [l + 3.0, 0.2, 0.0]),
        ),
        (
            "parallel far",
            ray([0.0; 3], [l, 0.0, 0.0]),
            ray([-5.0, 3.0, 1.0], [l * 0.5, 3.0, 1.0]),
        ),
        (
            "skew",
            ray([0.0; 3], [l, 0.0, 0.0]),
            ray([l * 0.3, -l * 0.2, 0.4], [l * 0.3, l * 0.7, 0.4]),
        ),
        (
            "crossing 1 deg",
            ray([0.0; 3], [l, 0.0, 0.0]),
            ray(
                [0.0, 0.0, 0.0],
                [
                    l * 1f64.to_radians().cos(),
                    l * 1f64.to_radians().sin(),
                    0.0,
                ],
            ),
        ),
        (
            "nearly parallel 1e-7",
            ray([0.0; 3], [l, 0.0, 0.0]),
            ray([1.0, 0.1, 0.0], [l, 0.1 + 1e-7 * l, 0.0]),
        ),
        (
            "nearly parallel 1e-9",
            ray([0.0; 3], [l, 0.0, 0.0]),
            ray([1.0, 0.3, 0.0], [l, 0.3 + 1e-9 * l, 0.0]),
        ),
        (
            "short and long",
            ray([0.0; 3], [l, 0.0, 0.0]),
            ray([l * 0.5, 0.1, 0.0], [l * 0.5 + 0.3, 0.4, 0.2]),
        ),
    ]
}

#[test]
fn long_rays_agree_with_nested_reference_and_errors_are_honest() {
    for shape in [KernelShape::Exponential, KernelShape::Gaussian] {
        let k = SpaceKernel::new(shape, 0.6).unwrap();
        for (name, a, b) in long_pairs() {
            let reference = p_ii_nested(&k, &a, &b, 1e-12);
            for tol in [1e-6, 1e-10] {
                let est = p_ii_with_tolerance(&k, &a, &b, tol);
                let err = (est.value_m2 - reference.value_m2).abs();
                let slack = reference.error_m2 + 1e-14 * reference.value_m2.abs();
                assert!(
                    err <= est.error_m2 + slack,
                    "{shape:?} {name} tol {tol}: {est:?} vs reference {reference:?}"
                );
                assert!(
                    est.error_m2 <= 2.0 * tol * est.value_m2.abs() + slack,
                    "{shape:?} {name} tol {tol}: error estimate above the tolerance {est:?}"
                );
            }
        }
    }
}

fn long_ray() -> impl Strategy<Value = Ray> {
    let p = || (-1e4..1e4f64, -1e4..1e4f64, -1e4..1e4f64);
    (p(), p(), 0.0..1.0f64, 0u8..4)
        .prop_map(|((ax, ay, az), (bx, by, bz), f, kind)| {
            let a = Point3::new(ax, ay, az);
            let mut b = Point3::new(bx, by, bz);
            if kind == 0 {
                // along an axis (parallel and collinear pairs are likely)
                b = a + Vector3::new(bx.abs() * f + 1.0, 0.0, 0.0);
            }
            Ray::new(a, b)
        })
        .prop_filter("ray of at least 1 m", |r| r.length_m() > 1.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// Cauchy-Schwarz: P_II(a,a) P_II(b,b) >= P_II(a,b)^2 for long rays (L/D up to 1e5),
    /// including collinear rays and rays sharing endpoints.
    #[test]
    fn cauchy_schwarz_for_long_rays(a in long_ray(), b in long_ray(), d in 0.1..2.0f64,
                                    g in any::<bool>(), share in 0u8..3) {
        let k = if g { SpaceKernel::gaussian(d).unwrap() } else { SpaceKernel::exponential(d).unwrap() };
        let b = match share {
            0 => Ray::new(a.sender, b.microphone),
            1 => Ray::new(a.sender, a.sender + (a.microphone - a.sender) * 0.37),
            _ => b,
        };
        let va = p_ii(&k, &a, &a);
        let vb = p_ii(&k, &b, &b);
        let c = p_ii(&k, &a, &b);
        prop_assert!(va > 0.0 && vb > 0.0);
        prop_assert!(c * c <= va * vb * (1.0 + 1e-9), "va {} vb {} c {}", va, vb, c);
        prop_assert!(rel(va, variance_exponential_closed(a.length_m(), d)) < 2e-10 || g);
    }
}

/// A ray with a non-finite end point gives NaN, not a covariance of 0.
#[test]
fn a_non_finite_ray_gives_nan() {
    let k = SpaceKernel::exponential(0.6).unwrap();
    let good = ray([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let bad = ray([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0]);
    assert!(p_ii(&k, &good, &bad).is_nan());
    assert!(p_ii(&k, &bad, &good).is_nan());
    let inf = ray([0.0, 0.0, 0.0], [f64::INFINITY, 0.0, 0.0]);
    assert!(p_ii(&k, &inf, &good).is_nan());
}
