//! `Poly::roots` is backward stable on clusters of roots (the polynomial rebuilt from the
//! roots matches the input to O(n eps), as numpy's `roots` does) and keeps the forward
//! accuracy of simple roots.

use nalgebra::Complex;
use proptest::prelude::*;
use ultrapose_lti::Poly;

/// `||lead prod (x - z_i) - p||_inf / ||p||_inf`: the normwise backward error of the roots.
fn rebuild_error(p: &Poly, roots: &[Complex<f64>]) -> f64 {
    let back = Poly::from_complex_roots(roots).scale(p.leading());
    (0..=p.degree())
        .map(|i| (back.coeff(i) - p.coeff(i)).abs())
        .fold(0.0, f64::max)
        / p.norm_inf()
}

/// `(x + 0.37)^3`: Newton polishing of each root alone used to move the cluster's mean by
/// 6e-7 (rebuild error 1.5e-6; numpy 4e-17). Now the rebuild error is rounding (bound
/// `4 eps`, measured 2.0e-16), the mean is -0.37 to rounding, and each root is as accurate
/// as a triple root allows (`eps^(1/3) = 6e-6`, bound 2e-5).
#[test]
fn triple_root_is_backward_stable() {
    let p = Poly::from_roots(&[-0.37, -0.37, -0.37]);
    let r = p.roots().unwrap();
    let e = rebuild_error(&p, &r);
    assert!(e < 4.0 * f64::EPSILON, "{e:e}");
    let mean = r.iter().sum::<Complex<f64>>() / 3.0;
    assert!(
        (mean - Complex::new(-0.37, 0.0)).norm() < 4.0 * f64::EPSILON,
        "{mean}"
    );
    for z in &r {
        assert!((z - Complex::new(-0.37, 0.0)).norm() < 2e-5, "{z}");
    }
}

/// `(x - 0.5)^8 (x + 1.5)^2 (x^2 - 0.4 x + 0.53)`: rebuild error was 8e-3; now 1.0e-15
/// (bound `16 n eps = 4.3e-14`). Forward: the simple complex
/// pair `0.2 +- 0.7i` to 1e-13, the double root to `sqrt(eps)`-level (bound 1e-6), the
/// 8-fold root to `eps^(1/8) = 0.011` (bound 0.03).
#[test]
fn mixed_clusters_are_backward_stable() {
    let p = &Poly::from_roots(&[0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, -1.5, -1.5])
        * &Poly::from_descending(&[1.0, -0.4, 0.53]);
    let r = p.roots().unwrap();
    let e = rebuild_error(&p, &r);
    assert!(e < 16.0 * 12.0 * f64::EPSILON, "{e:e}");
    let near = |c: Complex<f64>, tol: f64| r.iter().filter(|z| (*z - c).norm() < tol).count();
    assert_eq!(near(Complex::new(0.2, 0.7), 1e-13), 1);
    assert_eq!(near(Complex::new(0.2, -0.7), 1e-13), 1);
    assert_eq!(near(Complex::new(-1.5, 0.0), 1e-6), 2);
    assert_eq!(near(Complex::new(0.5, 0.0), 0.03), 8);
}

/// `(x + 0.555)^2 (x - 0.458) (x - 1.327)^2` (the property's case under seed
/// 6462455297861347788): nalgebra's Schur iteration leaves the double root at 1.327 as a
/// 2x2 block with two close real eigenvalues, whose imaginary parts its
/// `complex_eigenvalues` made NaN; the NaN pair was then dropped (neither real nor upper),
/// and 3 roots of 5 came back. Now all 5, finite, with the rebuild error of rounding.
#[test]
fn double_root_left_as_a_real_2x2_block_is_returned_twice() {
    let centres = [
        (-0.5551812615381345, 2),
        (0.45777936819773646, 1),
        (1.3266632927832143, 2),
    ];
    let all: Vec<f64> = centres
        .iter()
        .flat_map(|&(c, m)| std::iter::repeat_n(c, m))
        .collect();
    let p = Poly::from_roots(&all).scale(-0.3);
    let r = p.roots().unwrap();
    assert_eq!(r.len(), 5, "{r:?}");
    assert!(
        r.iter().all(|z| z.re.is_finite() && z.im.is_finite()),
        "{r:?}"
    );
    let e = rebuild_error(&p, &r);
    assert!(e <= 64.0 * 5.0 * f64::EPSILON, "{e:e}");
    // Each double root to sqrt(eps)-level (bound 1e-6), the simple one to 1e-12.
    let near = |c: f64, tol: f64| {
        r.iter()
            .filter(|z| (*z - Complex::new(c, 0.0)).norm() < tol)
            .count()
    };
    assert_eq!(near(centres[0].0, 1e-6), 2);
    assert_eq!(near(centres[1].0, 1e-12), 1);
    assert_eq!(near(centres[2].0, 1e-6), 2);
}

/// `-0.3 (x + 0.409)^2 (x - 1.881)^2` (seed 3891387987189440982): the same defect at the
/// double root 1.881; 2 roots of 4 came back.
#[test]
fn two_double_roots_are_four_roots() {
    let all = [
        -0.408891847515102,
        -0.408891847515102,
        1.8810727859205223,
        1.8810727859205223,
    ];
    let p = Poly::from_roots(&all).scale(-0.3);
    let r = p.roots().unwrap();
    assert_eq!(r.len(), 4, "{r:?}");
    assert!(
        r.iter().all(|z| z.re.is_finite() && z.im.is_finite()),
        "{r:?}"
    );
    let e = rebuild_error(&p, &r);
    assert!(e <= 64.0 * 4.0 * f64::EPSILON, "{e:e}");
}

/// Backward error of `lead prod (x - c_k)^(m_k)` in units of `n eps`.
fn cluster_product_backward_error(centres: &[(f64, usize)], lead: f64) -> (usize, f64) {
    let all: Vec<f64> = centres
        .iter()
        .flat_map(|&(c, m)| std::iter::repeat_n(c, m))
        .collect();
    let p = Poly::from_roots(&all).scale(lead);
    let r = p.roots().unwrap();
    (
        r.len(),
        rebuild_error(&p, &r) / (all.len() as f64 * f64::EPSILON),
    )
}

/// Products of 2- to 4-fold clusters (the property's cases under seeds
/// 11410038204135887582, 7412134261182809455 and 5670461133924109580): nalgebra's Schur
/// form gave eigenvalues with backward errors of 145, 120 and 26 `n eps` (it zeroes the
/// subdiagonal of a 2x2 block it splits, small or not), and polishing simple roots next to
/// clusters added up to 16x more; the rebuilt polynomials were 150, 120 and 68 `n eps` off.
/// numpy (LAPACK on the same companion matrix) has 1.5, 0.9 and 3.3. Now 9.0, 1.2 and
/// 1.5 (Francis QR on the Hessenberg companion; polishing kept only where it does not
/// worsen the backward error), against the property's bound of 32.
#[test]
fn products_of_multiple_roots_are_backward_stable() {
    let cases: [(&[(f64, usize)], f64); 3] = [
        (&[(1.8798546639757918, 2), (-1.665137360578968, 2)], -0.3),
        (
            &[(-0.9822660943757271, 4), (1.284180018684235, 4)],
            -1.9606805855642446,
        ),
        (
            &[
                (-1.2575427146036593, 3),
                (1.914252809057428, 4),
                (-0.6025675549312198, 2),
                (1.2077573495147589, 4),
                (-1.9227568147841978, 4),
            ],
            1.8066159448602452,
        ),
    ];
    for (centres, lead) in cases {
        let (count, e) = cluster_product_backward_error(centres, lead);
        let n: usize = centres.iter().map(|c| c.1).sum();
        assert_eq!(count, n);
        assert!(
            e <= BACKWARD_BOUND_PER_DEGREE,
            "{e:.1} n eps for {centres:?}"
        );
    }
}

/// The backward error bound of the property, in units of `n eps`: the eigenvalues of the
/// balanced companion matrix (the backward-stable answer `Poly::roots` falls back to) were
/// measured at up to 9.0 `n eps` (8.2 over 120,000 draws of the property's distribution;
/// numpy's `roots` up to 6 on the worst of them), a normwise bound of Edelman and Murakami
/// (1995) grows with the coefficients' size; 32 leaves a factor 3.5 over the largest seen.
const BACKWARD_BOUND_PER_DEGREE: f64 = 32.0;

proptest! {
    // About 40 % of the draws are rejected (centres closer than 0.3): room for that at any
    // case count (at 4096 cases the default of 1024 rejects aborted every run).
    #![proptest_config(ProptestConfig {
        max_global_rejects: 100_000,
        ..ProptestConfig::with_cases(256)
    })]

    /// Any product of clusters `(x - c_k)^(m_k)` (m_k up to 4, centres in [-2, 2] at least
    /// 0.3 apart) and simple roots: exactly `n` finite roots, backward error within
    /// [`BACKWARD_BOUND_PER_DEGREE`] `n eps`, and every simple root as accurate as its
    /// conditioning allows (below).
    #[test]
    fn roots_are_backward_stable_and_simple_ones_accurate(
        centres in proptest::collection::vec((-2.0f64..2.0, 1usize..=4), 1..=5),
        lead in prop_oneof![-3.0f64..-0.3, 0.3f64..3.0],
    ) {
        let sep_ok = centres.iter().enumerate().all(|(i, a)| {
            centres.iter().skip(i + 1).all(|b| (a.0 - b.0).abs() >= 0.3)
        });
        prop_assume!(sep_ok);
        let all: Vec<f64> = centres.iter().flat_map(|&(c, m)| std::iter::repeat_n(c, m)).collect();
        let p = Poly::from_roots(&all).scale(lead);
        let r = p.roots().unwrap();
        // A degree-n polynomial has n roots, counted with multiplicity, all finite.
        prop_assert_eq!(r.len(), all.len(), "{:?} for {:?}", r, centres);
        prop_assert!(r.iter().all(|z| z.re.is_finite() && z.im.is_finite()), "{:?}", r);
        let e = rebuild_error(&p, &r);
        prop_assert!(
            e <= BACKWARD_BOUND_PER_DEGREE * all.len() as f64 * f64::EPSILON,
            "{:.1} n eps for {:?}", e / (all.len() as f64 * f64::EPSILON), centres
        );
        // A simple root errs by its conditioning (Wilkinson): a backward error of 64 n eps
        // moves it by kappa(r) = sum |a_k| |r|^k / |p'(r)| times that; clusters of high
        // multiplicity nearby make |p'(r)| small (seen: 2.8e-10 beside a 4-fold and a 3-fold
        // cluster 0.3 away).
        let dp = p.derivative();
        for &(c, m) in &centres {
            if m == 1 {
                let best = r.iter().map(|z| (z - Complex::new(c, 0.0)).norm()).fold(f64::INFINITY, f64::min);
                let kappa = p.ascending().iter().enumerate()
                    .map(|(k, a)| a.abs() * c.abs().powi(k as i32)).sum::<f64>()
                    / dp.eval(c).abs();
                let tol = 1e-12 + 64.0 * all.len() as f64 * f64::EPSILON * kappa;
                prop_assert!(best < tol, "{best:e} at {c} (tolerance {tol:e}) in {centres:?}");
            }
        }
    }
}
