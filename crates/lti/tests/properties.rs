//! Property tests: Lyapunov and Riccati residuals on random systems, and the acceptance check
//! of the ZOH discretization used by the thesis (Sec. 3.2.3).

use nalgebra::DMatrix;
use proptest::prelude::*;
use ultrapose_lti::*;

/// nalgebra's `complex_eigenvalues` iterates without limit: it spun for 18 minutes on a draw
/// of `dare_residual_and_stability` (seed 11655879375429201948, 4096 cases). The crate's
/// eigenvalues stop in bounded time.
const BOUNDED: &str = "eigenvalues in bounded time";

/// Random n x m matrix with entries in [-1, 1].
fn matrix(n: usize, m: usize) -> impl Strategy<Value = DMatrix<f64>> {
    proptest::collection::vec(-1.0f64..1.0, n * m).prop_map(move |v| DMatrix::from_vec(n, m, v))
}

/// Symmetric positive definite: L L^T + eps I.
fn spd(n: usize) -> impl Strategy<Value = DMatrix<f64>> {
    matrix(n, n).prop_map(move |l| &l * l.transpose() + DMatrix::identity(n, n) * 1e-3)
}

fn spectral_abscissa(a: &DMatrix<f64>) -> f64 {
    ultrapose_lti::eigenvalues(a)
        .expect(BOUNDED)
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    ultrapose_lti::eigenvalues(a)
        .expect(BOUNDED)
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

/// Hurwitz matrix: random M shifted so that its spectral abscissa is -margin.
fn hurwitz(n: usize) -> impl Strategy<Value = DMatrix<f64>> {
    (matrix(n, n), 0.05f64..2.0).prop_map(move |(m, margin)| {
        let shift = spectral_abscissa(&m) + margin;
        m - DMatrix::identity(n, n) * shift
    })
}

/// Schur-stable matrix: random M scaled to spectral radius rho in [0.05, 0.97].
fn schur_stable(n: usize) -> impl Strategy<Value = DMatrix<f64>> {
    (matrix(n, n), 0.05f64..0.97).prop_map(move |(m, rho)| {
        let r = spectral_radius(&m).max(1e-3);
        m * (rho / r)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    // The acceptance bound is 1e-10 relative; the method achieves ~1e-15, the margin covers
    // ill-conditioned draws (eigenvalues close to the imaginary axis / unit circle).
    #[test]
    fn continuous_lyapunov_residual((a, q) in (1usize..=8).prop_flat_map(|n| (hurwitz(n), spd(n)))) {
        let x = lyap_continuous(&a, &q).unwrap();
        prop_assert!(lyap_continuous_residual(&a, &q, &x) < 1e-10);
        // Stationary covariance of a stable system is symmetric positive semi-definite.
        prop_assert_eq!(&x, &x.transpose());
        let ev = x.clone().symmetric_eigenvalues();
        prop_assert!(ev.iter().all(|&l| l > -1e-10 * x.norm()));
    }

    #[test]
    fn discrete_lyapunov_residual((a, q) in (1usize..=8).prop_flat_map(|n| (schur_stable(n), spd(n)))) {
        let x = lyap_discrete(&a, &q).unwrap();
        prop_assert!(lyap_discrete_residual(&a, &q, &x) < 1e-10);
        let ev = x.clone().symmetric_eigenvalues();
        prop_assert!(ev.iter().all(|&l| l > -1e-10 * x.norm()));
    }

    // Random (possibly unstable, spectral radius up to 1.5) A with generic B: stabilizable
    // with probability one.
    #[test]
    fn dare_residual_and_stability(
        (a, b, q, rr, scale) in (1usize..=6, 1usize..=3).prop_flat_map(|(n, m)| {
            (matrix(n, n), matrix(n, m), spd(n), spd(m), 0.1f64..1.5)
        })
    ) {
        let a = &a * (scale / spectral_radius(&a).max(1e-3));
        let sol = dare(&a, &b, &q, &rr).unwrap();
        // Residual within tolerance, or (a strongly non-normal closed loop, whose residual
        // the rounding of X limits) a Newton-Kleinman step that leaves X in place.
        if sol.relative_residual > 1e-10 || dare_residual(&a, &b, &q, &rr, &sol.x) > 1e-10 {
            let ac = &a - &b * &sol.k;
            let xn = lyap_discrete(&ac.transpose(), &(&q + sol.k.transpose() * &rr * &sol.k)).unwrap();
            let change = (&xn - &sol.x).norm() / sol.x.norm();
            prop_assert!(change <= NEWTON_CHANGE_TOL, "residual {:e}, Newton change {:e}", sol.relative_residual, change);
        }
        prop_assert!(sol.closed_loop_poles.iter().all(|p| p.norm() < 1.0));
    }

    #[test]
    fn kalman_is_dual_dare(
        (a, c, q, rr) in (1usize..=5, 1usize..=2).prop_flat_map(|(n, p)| {
            (schur_stable(n), matrix(p, n), spd(n), spd(p))
        })
    ) {
        let kf = kalman_discrete(&a, &c, &q, &rr).unwrap();
        let p = &kf.p_prior;
        // P = A P A^T - A P C^T (C P C^T + R)^-1 C P A^T + Q
        let s = &c * p * c.transpose() + &rr;
        let res = &a * p * a.transpose()
            - &a * p * c.transpose() * s.try_inverse().unwrap() * &c * p * a.transpose()
            + &q - p;
        let rel = res.norm() / (a.norm().powi(2) * p.norm() + p.norm() + q.norm());
        prop_assert!(rel < 1e-10, "{rel:e}");
        // Filtered covariance never exceeds the prior (in the PSD order): P - P+ >= 0.
        let diff = p - &kf.p_posterior;
        prop_assert!(diff.symmetric_eigenvalues().iter().all(|&l| l > -1e-10 * p.norm()));
    }

    // ZOH via expm agrees with the closed form for a first-order lag for any sample period.
    #[test]
    fn zoh_first_order(a in 0.01f64..50.0, ts in 1e-4f64..2.0) {
        let g = TransferFunction::continuous(&[a], &[1.0, a]).unwrap();
        let d = g.c2d(ts, Method::ZeroOrderHold).unwrap().normalized();
        let p = (-a * ts).exp();
        prop_assert!((d.den().coeff(0) + p).abs() < 1e-13);
        prop_assert!((d.num().coeff(0) - (1.0 - p)).abs() < 1e-13);
    }
}

/// Acceptance: c2d of 1/s^2 with one sample of computational delay is
/// `(Ts^2/2)(z + 1) / (z (z - 1)^2)` (thesis Sec. 3.2.3, H(z)). Tolerance 1e-14 relative to
/// the largest coefficient: the exponential of the nilpotent block matrix is exact up to
/// rounding of `Ts^2/2`.
#[test]
fn double_integrator_with_delay() {
    for ts in [0.02, 0.01, 0.1, 1.0] {
        let h = TransferFunction::continuous(&[1.0], &[1.0, 0.0, 0.0])
            .unwrap()
            .c2d(ts, Method::ZeroOrderHold)
            .unwrap()
            .series(&TransferFunction::delay(1, ts).unwrap())
            .unwrap()
            .normalized();
        let k = ts * ts / 2.0;
        assert_eq!(h.den().degree(), 3);
        assert!(
            h.den()
                .approx_eq(&Poly::from_descending(&[1.0, -2.0, 1.0, 0.0]), 1e-14)
        );
        let num = h.num().descending();
        assert_eq!(num.len(), 2);
        assert!(
            (num[0] - k).abs() < 1e-14 * k && (num[1] - k).abs() < 1e-14 * k,
            "{num:?}"
        );
    }
}

/// Van Loan against a brute-force Riemann sum of `int exp(A t) Qc exp(A^T t) dt` for an
/// oscillator; tolerance 1e-7 relative is the midpoint rule's O(h^2) error with 4000 steps.
#[test]
fn van_loan_matches_quadrature() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]);
    let qc = DMatrix::from_row_slice(2, 2, &[0.1, 0.0, 0.0, 1.0]);
    let ts = 0.5;
    let r = van_loan(&a, &qc, ts).unwrap();
    let steps = 4000;
    let h = ts / steps as f64;
    let mut acc = DMatrix::zeros(2, 2);
    for k in 0..steps {
        let e = expm(&(&a * ((k as f64 + 0.5) * h))).unwrap();
        acc += &e * &qc * e.transpose() * h;
    }
    assert!((&r.qd - &acc).norm() / acc.norm() < 1e-7);
    assert!((&r.ad - expm(&(&a * ts)).unwrap()).norm() < 1e-14);
}

/// The stationary covariance of a sampled process equals the discrete Lyapunov solution with
/// the Van Loan Qd, and the continuous one: P_c = A_d P_c A_d^T + Q_d (exact identity).
#[test]
fn sampled_stationary_covariance_consistent() {
    let a = DMatrix::from_row_slice(3, 3, &[-0.2, 1.0, 0.0, -1.0, -0.2, 0.5, 0.0, 0.0, -4.6]);
    let qc = DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
    let pc = steady_state_covariance(&a, &qc, TimeBase::Continuous).unwrap();
    let ts = 0.2;
    let d = van_loan(&a, &qc, ts).unwrap();
    let pd = steady_state_covariance(&d.ad, &d.qd, TimeBase::discrete(ts).unwrap()).unwrap();
    // Both solves are backward stable with residual ~1e-16; the condition number of the
    // discrete operator (eigenvalues near 0.96) amplifies that to ~1e-13.
    assert!((&pc - &pd).norm() / pc.norm() < 1e-11);
}
