//! Property tests: P_II symmetry, Cauchy-Schwarz, positivity, positive semi-definite
//! covariance matrices, polar vs nested quadrature; Gauss-Markov normalization and exact
//! discretization for random stable models.

use nalgebra::{Complex, Point3};
use proptest::prelude::*;
use ultrapose_turbulence::space::*;
use ultrapose_turbulence::time::GaussMarkov;

/// Below this P_II (m^2) the quadratures' relative accuracy is not asserted: the kernel values
/// of such far-apart rays are subnormal numbers. Every use treats such a covariance as zero.
const PII_UNDERFLOW_FLOOR_M2: f64 = 1e-250;

fn point() -> impl Strategy<Value = Point3<f64>> {
    (-1.5..1.5f64, -1.5..1.5f64, -1.5..1.5f64).prop_map(|(x, y, z)| Point3::new(x, y, z))
}

fn ray() -> impl Strategy<Value = Ray> {
    (point(), point())
        .prop_filter("ray of at least 5 cm", |(a, b)| (a - b).norm() > 0.05)
        .prop_map(|(a, b)| Ray::new(a, b))
}

fn kernel() -> impl Strategy<Value = SpaceKernel> {
    (0.1..2.0f64, any::<bool>()).prop_map(|(d, g)| {
        if g {
            SpaceKernel::gaussian(d).unwrap()
        } else {
            SpaceKernel::exponential(d).unwrap()
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn p_ii_is_symmetric_positive_and_bounded(k in kernel(), a in ray(), b in ray()) {
        p_ii_is_symmetric_positive_and_bounded_on(&k, &a, &b)?;
    }

    #[test]
    fn polar_agrees_with_nested(k in kernel(), a in ray(), b in ray()) {
        polar_agrees_with_nested_on(&k, &a, &b)?;
    }

    #[test]
    fn covariance_matrices_are_psd(k in kernel(), rays in proptest::collection::vec(ray(), 2..8)) {
        let m = covariance_matrix(&k, &rays);
        let eig = m.symmetric_eigen().eigenvalues;
        prop_assert!(eig.min() >= -1e-9 * eig.max());
    }

    #[test]
    fn gauss_markov_is_normalized_and_exactly_discretized(
        w in 0.005..0.5f64, zeta in 0.2..2.0f64, p3 in 0.01..2.0f64, z1 in 0.01..3.0f64,
        std in 1e-8..1.0f64, t in 0.01..2.0f64,
    ) {
        let (re, im) = if zeta < 1.0 { (-zeta * w, w * (1.0 - zeta * zeta).sqrt()) } else { (-w * zeta, 0.0) };
        let poles = if im == 0.0 {
            vec![Complex::new(re, 0.0), Complex::new(re * 1.7, 0.0), Complex::new(-p3, 0.0)]
        } else {
            vec![Complex::new(re, im), Complex::new(re, -im), Complex::new(-p3, 0.0)]
        };
        let m = GaussMarkov::from_poles_zeros_hz(&poles, &[Complex::new(-z1, 0.0)], std).unwrap();
        prop_assert!((m.autocovariance(0.0) / (std * std) - 1.0).abs() < 1e-9);
        let d = m.discretize(t).unwrap();
        for k in [1i64, 3, 10] {
            let a = d.autocovariance(k);
            let b = m.autocovariance(k as f64 * t);
            prop_assert!((a - b).abs() <= 1e-9 * std * std, "{} vs {}", a, b);
        }
    }
}

/// P_II is symmetric, positive and bounded by Cauchy-Schwarz and the fully correlated limit.
fn p_ii_is_symmetric_positive_and_bounded_on(
    k: &SpaceKernel,
    a: &Ray,
    b: &Ray,
) -> Result<(), TestCaseError> {
    let ab = p_ii(k, a, b);
    let ba = p_ii(k, b, a);
    let aa = p_ii(k, a, a);
    let bb = p_ii(k, b, b);
    // Relative tolerance 1e-9: two independent 1e-10 quadratures.
    prop_assert!((ab - ba).abs() <= 1e-9 * ab.abs());
    // Both kernels are positive; P_II is zero only where the kernel underflows on every pair
    // of points (the sampled closest approach bounds the true one from above).
    prop_assert!(ab > 0.0 || (ab == 0.0 && k.value(sampled_closest_approach_m(a, b)) < 1e-290));
    prop_assert!(ab * ab <= aa * bb * (1.0 + 1e-9));
    // Never more than the fully correlated limit d1 d2 (kernel <= 1).
    prop_assert!(ab <= a.length_m() * b.length_m() * (1.0 + 1e-12));
    Ok(())
}

/// The smallest distance between points of two rays on a 65 x 65 grid, m (at least the true
/// closest approach).
fn sampled_closest_approach_m(a: &Ray, b: &Ray) -> f64 {
    let at = |r: &Ray, t: f64| r.sender + (r.microphone - r.sender) * t;
    (0..=64)
        .flat_map(|i| (0..=64).map(move |j| (i as f64 / 64.0, j as f64 / 64.0)))
        .map(|(s, t)| (at(a, s) - at(b, t)).norm())
        .fold(f64::INFINITY, f64::min)
}

/// The polar quadrature of P_II agrees with the nested one.
fn polar_agrees_with_nested_on(k: &SpaceKernel, a: &Ray, b: &Ray) -> Result<(), TestCaseError> {
    let p = p_ii_with_tolerance(k, a, b, 1e-11).value_m2;
    let n = p_ii_nested(k, a, b, 1e-11).value_m2;
    // Relative 1e-9 (two 1e-11 quadratures), down to the underflow floor of P_II: rays
    // tens of correlation distances apart take kernel values in the subnormal range, whose
    // few significant bits limit the relative accuracy (seen: 7.5e-9 at 1.3e-297 m^2).
    prop_assert!(
        (p - n).abs() <= 1e-9 * n.abs() + PII_UNDERFLOW_FLOOR_M2,
        "{} vs {}",
        p,
        n
    );
    Ok(())
}

/// A case proptest once found (kept as a named test: the test command runs property tests with
/// a fixed seed and no failure files): a short-correlation gaussian kernel with crossed rays.
#[test]
fn p_ii_of_crossed_rays_with_a_short_gaussian_kernel() {
    let k = SpaceKernel::gaussian(0.1).unwrap();
    let a = Ray::new(
        Point3::new(-1.2720795025418496, 0.0, 0.0),
        Point3::new(0.0, 0.0, 0.9884418529674465),
    );
    let b = Ray::new(
        Point3::new(0.0, 1.116773532997228, 0.0),
        Point3::new(0.0, 0.7373408544860648, 0.0),
    );
    p_ii_is_symmetric_positive_and_bounded_on(&k, &a, &b).unwrap();
    polar_agrees_with_nested_on(&k, &a, &b).unwrap();
}

/// A case exploration found: rays 2.8 m apart with a 0.1 m gaussian kernel (P_II about
/// 1.3e-297 m^2); the two quadratures agree to 7.5e-9 relative, the limit of the subnormal
/// kernel values they sum, and well within the underflow floor.
#[test]
fn p_ii_far_below_the_underflow_floor_agrees_absolutely() {
    let k = SpaceKernel::gaussian(0.10454652306712553).unwrap();
    let a = Ray::new(
        Point3::new(-1.3603016063416222, 0.0, 0.0),
        Point3::new(-1.4590115702961335, 1.2975263803751174, 0.0),
    );
    let b = Ray::new(
        Point3::new(1.4443809960084093, 0.0, 0.0),
        Point3::new(1.4129927791737085, 0.0, -1.453824743624978),
    );
    let n = p_ii_nested(&k, &a, &b, 1e-11).value_m2;
    assert!(n > 0.0 && n < PII_UNDERFLOW_FLOOR_M2, "{n}");
    polar_agrees_with_nested_on(&k, &a, &b).unwrap();
}

/// A case exploration found: rays about 2.5 m apart under a 0.1 m gaussian kernel; P_II
/// underflows to zero, as the kernel does at their closest approach.
#[test]
fn p_ii_of_rays_far_apart_underflows_to_zero_only_with_the_kernel() {
    let k = SpaceKernel::gaussian(0.1).unwrap();
    let a = Ray::new(
        Point3::new(0.0, 0.0, 1.118994586008928),
        Point3::new(0.0, 0.7672573863976178, 0.8163772466302),
    );
    let b = Ray::new(
        Point3::new(-1.309867225563319, -0.3451379685056384, -1.3805908189653278),
        Point3::new(-0.6959302508759957, -1.236817143760752, -1.242888784924089),
    );
    p_ii_is_symmetric_positive_and_bounded_on(&k, &a, &b).unwrap();
    polar_agrees_with_nested_on(&k, &a, &b).unwrap();
}
