//! The DARE and Kalman existence tests are about the problem, not its units: they hold for
//! any scale of `B`, `Q`, `R`; `Q = 0` with an unstable `A` has a stabilizing solution (as
//! scipy's `solve_discrete_are` finds); only a problem without a stabilizing solution is
//! refused, in the caller's terms.

use nalgebra::{Complex, DMatrix};
use proptest::prelude::*;
use ultrapose_lti::*;

fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, v)
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

/// The thesis's double integrator at Ts = 0.02 s with the Van Loan process noise of
/// `q_a = 3e-10 m^2/s^3` (the crate's doc-example values) and a position measurement of
/// variance 1e-12 .. 1e-6 m^2: `||Q|| ~ 6e-12`, which an absolute PBH margin took for "no
/// process noise" ("(A, B) is not stabilizable: mode 1 is uncontrollable"). The gain must
/// equal the one of the same problem with Q and R divided by ||Q|| (gain invariant,
/// covariances scale): 1e-12 relative, rounding of a well-conditioned 2-state problem.
#[test]
fn kalman_on_a_tiny_process_noise() {
    let ts = 0.02;
    let qa = 3e-10;
    let noise = van_loan(
        &m(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        &m(2, 2, &[0.0, 0.0, 0.0, qa]),
        ts,
    )
    .unwrap();
    let c = m(1, 2, &[1.0, 0.0]);
    for r in [1e-12, 1e-10, 1e-8, 1e-6] {
        let rr = DMatrix::from_element(1, 1, r);
        let kf = kalman_discrete(&noise.ad, &c, &noise.qd, &rr)
            .unwrap_or_else(|e| panic!("R = {r:e}: {e}"));
        let s = noise.qd.norm();
        let unit = kalman_discrete(&noise.ad, &c, &(&noise.qd / s), &(&rr / s)).unwrap();
        assert!(rel(&kf.gain, &unit.gain) < 1e-12, "R = {r:e}");
        assert!(rel(&kf.p_prior, &(&unit.p_prior * s)) < 1e-12, "R = {r:e}");
        assert!(kf.relative_residual < 1e-12);
    }
}

/// `dare([[1.2, 0.3], [0, 0.9]], [0; 1], s I, s R)`: the solution is `s X(1)`, the gain the
/// same, for every `s` (it used to be refused for s <= 1e-10). Tolerance 1e-12 relative:
/// the problem is well conditioned, and scaling Q and R together changes only rounding.
#[test]
fn dare_scaled_q_and_r() {
    let a = m(2, 2, &[1.2, 0.3, 0.0, 0.9]);
    let b = m(2, 1, &[0.0, 1.0]);
    let r = DMatrix::from_element(1, 1, 1.0);
    let one = dare(&a, &b, &DMatrix::identity(2, 2), &r).unwrap();
    for k in -14..=14 {
        let s = 10f64.powi(k);
        let sol = dare(&a, &b, &(DMatrix::identity(2, 2) * s), &(&r * s))
            .unwrap_or_else(|e| panic!("s = {s:e}: {e}"));
        assert!(rel(&sol.x, &(&one.x * s)) < 1e-12, "s = {s:e}");
        assert!(rel(&sol.k, &one.k) < 1e-12, "s = {s:e}");
    }
}

/// Scalar `a = 2, q = r = 1` with an input as weak as `b = 1e-11` (refused before): the
/// positive root of `b^2 x^2 - (r (a^2 - 1) + q b^2) x - q r = 0`, closed loop `a - b k`.
#[test]
fn scalar_dare_with_a_weak_input() {
    let (a, q, r) = (2.0f64, 1.0f64, 1.0f64);
    for b in [1.0f64, 1e-3, 1e-7, 1e-11] {
        let p = r * (a * a - 1.0) + q * b * b;
        // Positive root, written without cancellation.
        let x = (p + (p * p + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let sol = dare(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, r),
        )
        .unwrap_or_else(|e| panic!("b = {b:e}: {e}"));
        assert!((sol.x[(0, 0)] - x).abs() < 1e-12 * x, "b = {b:e}");
        let pole = a - b * sol.k[(0, 0)];
        assert!((sol.closed_loop_poles[0].re - pole).abs() < 1e-9);
        assert!(pole.abs() < 1.0);
    }
}

/// `Q = 0` with an unstable `A`: the stabilizing solution exists and keeps every stable pole
/// of `A` while moving each unstable one to its mirror `1 / conj(l)` (the minimum-energy
/// controller); `a = 2, b = r = 1` gives `x = 3` (from `x^2 - 3x = 0`), closed loop 0.5.
#[test]
fn dare_with_zero_q_and_an_unstable_a() {
    let one = DMatrix::from_element(1, 1, 1.0);
    let sol = dare(
        &DMatrix::from_element(1, 1, 2.0),
        &one,
        &DMatrix::zeros(1, 1),
        &one,
    )
    .unwrap();
    assert!((sol.x[(0, 0)] - 3.0).abs() < 1e-13);
    assert!((sol.closed_loop_poles[0].re - 0.5).abs() < 1e-13);

    // 30 random cases (fixed seed), 2..=4 states, spectral radius 1.1 .. 3, eigenvalues
    // at least 0.05 away from the unit circle; generic B (stabilizable).
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut solved = 0;
    while solved < 30 {
        let n = 2 + solved % 3;
        let nb = 1 + solved % 2;
        let a0 = DMatrix::from_fn(n, n, |_, _| uniform());
        let rho0 = eigenvalues(&a0)
            .unwrap()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        let a = &a0 * ((2.0 + 0.9 * uniform()) / rho0);
        let eig = eigenvalues(&a).unwrap();
        if eig.iter().any(|l| (l.norm() - 1.0).abs() < 0.05) {
            continue;
        }
        let b = DMatrix::from_fn(n, nb, |_, _| uniform());
        let r = DMatrix::identity(nb, nb);
        let sol = dare(&a, &b, &DMatrix::zeros(n, n), &r)
            .unwrap_or_else(|e| panic!("case {solved}: {e}\nA = {a}"));
        assert!(sol.relative_residual < 1e-12, "{:e}", sol.relative_residual);
        assert!(dare_residual(&a, &b, &DMatrix::zeros(n, n), &r, &sol.x) < 1e-12);
        // Expected closed-loop spectrum: stable poles kept, unstable ones mirrored. Matched
        // greedily; 1e-7 absolute allows for eigenvalue conditioning of random matrices.
        let mut want: Vec<Complex<f64>> = eig
            .iter()
            .map(|&l| {
                if l.norm() < 1.0 {
                    l
                } else {
                    Complex::new(1.0, 0.0) / l.conj()
                }
            })
            .collect();
        for p in &sol.closed_loop_poles {
            let (i, d) = want
                .iter()
                .enumerate()
                .map(|(i, w)| (i, (w - p).norm()))
                .min_by(|x, y| x.1.total_cmp(&y.1))
                .unwrap();
            assert!(d < 1e-7, "case {solved}: pole {p} vs {want:?}");
            want.remove(i);
        }
        // X is symmetric positive semi-definite.
        let ev = sol.x.clone().symmetric_eigenvalues();
        assert!(ev.iter().all(|&l| l > -1e-10 * sol.x.norm()));
        solved += 1;
    }
}

/// Refused only where no stabilizing solution exists, with the reason in the caller's
/// terms: a mode on the unit circle that Q does not weight (DARE), that the process noise
/// does not excite (Kalman filter).
#[test]
fn unit_circle_modes_without_weight_are_refused_in_the_callers_terms() {
    let a = m(2, 2, &[1.0, 0.0, 0.0, 0.5]);
    let b = m(2, 1, &[1.0, 1.0]);
    let q = m(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    let r = DMatrix::from_element(1, 1, 1.0);
    let e = dare(&a, &b, &q, &r).unwrap_err();
    assert!(
        matches!(e, LtiError::UnweightedUnitCircleMode { .. }),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "the Riccati equation has no stabilizing solution: mode 1+0i of A is on the unit \
         circle and not weighted by Q"
    );
    let e = kalman_discrete(&a, &b.transpose(), &q, &r).unwrap_err();
    assert!(matches!(e, LtiError::UnexcitedUnitCircleMode { .. }), "{e}");
    assert!(
        e.to_string().contains("not excited by the process noise Q"),
        "{e}"
    );
    // A rotation on the unit circle, Q = 0: the same refusal (complex pair).
    let (c, s) = (0.6, 0.8);
    let rot = m(2, 2, &[c, -s, s, c]);
    let e = dare(&rot, &m(2, 1, &[1.0, 0.0]), &DMatrix::zeros(2, 2), &r).unwrap_err();
    assert!(
        matches!(e, LtiError::UnweightedUnitCircleMode { .. }),
        "{e}"
    );
    // Uncontrollable unstable mode: still "not stabilizable", whatever the scale of B.
    let a = m(2, 2, &[1.2, 0.0, 0.0, 0.5]);
    for sb in [1.0, 1e-12] {
        let e = dare(&a, &m(2, 1, &[0.0, sb]), &DMatrix::identity(2, 2), &r).unwrap_err();
        assert!(matches!(e, LtiError::NotStabilizable { .. }), "{e}");
    }
}

/// The property's case under seed 10276218299885400031: `A` (spectral radius 1.21, the
/// unstable mode nearly uncontrollable through `B = [0.638; 0.913]`) takes a large gain,
/// and the closed loop `A - B K` (poles -0.823 and 0.007) has `||A - B K||_F = 5.3e3`
/// against `||A||_F = 1.24`. Rounding `X` alone then leaves a relative residual of order
/// `u ||A - B K||^2 ~ 3e-9`, above `RESIDUAL_TOL`: the old test refused the problem or
/// not depending on the scale of `Q` and `R` (9.6e-11 against 1e-10 at `Q = 10^-2.09 Q0`,
/// 2.7e-10 at `10^-1 Q0`, solved at `10^-3 Q0`; the property compares with `Q0` itself,
/// refused at 1.36e-10). Where the residual cannot reach the
/// tolerance, `dare` now confirms `X` by one more Newton-Kleinman step (changes 4e-10 to
/// 9e-9 here, tolerance 1e-6); every scale is solved, with `X` within 2e-8 of the 60-digit
/// solution (mpmath, 30 Newton-Kleinman steps from ours; measured 8.1e-9 at `Q0`, which is
/// `u ||A - B K||_F^2 = 3e-9` times 2.7), and the reported residual stays at its rounding
/// level (below 1e-9; seen up to 4.8e-10).
#[test]
fn dare_with_a_strongly_non_normal_closed_loop_is_solved_at_every_scale() {
    let a0 = DMatrix::from_vec(
        2,
        2,
        vec![
            -0.8774727621772478,
            0.9129766742079929,
            0.802227207321647,
            -0.36781629876355026,
        ],
    );
    let b = DMatrix::from_vec(2, 1, vec![0.6377047943253534, 0.9125094757239437]);
    let q = DMatrix::from_vec(
        2,
        2,
        vec![
            0.039145040688100256,
            -0.14301603252687953,
            -0.14301603252687953,
            0.7117861384589022,
        ],
    );
    let r = DMatrix::from_element(1, 1, 0.014936969738596217);
    let rad = eigenvalues(&a0)
        .unwrap()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    let a = &a0 * (1.2147798223952864 / rad);
    let x_ref = m(
        2,
        2,
        &[
            21340463.7863144,
            -14916087.6926081,
            -14916087.6926081,
            10425719.2172704,
        ],
    );
    for lq in [-6.0, -3.0, -2.0896855601253255, -1.0, 0.0, 1.0, 5.0] {
        let sq = 10f64.powf(lq);
        let sol = dare(&a, &b, &(&q * sq), &(&r * sq))
            .unwrap_or_else(|e| panic!("Q scaled by 10^{lq}: {e}"));
        assert!(
            rel(&sol.x, &(&x_ref * sq)) < 2e-8,
            "10^{lq}: {:e}",
            rel(&sol.x, &(&x_ref * sq))
        );
        assert!(sol.relative_residual < 1e-9, "{:e}", sol.relative_residual);
        let mut poles: Vec<f64> = sol.closed_loop_poles.iter().map(|p| p.re).collect();
        poles.sort_by(f64::total_cmp);
        assert!(
            (poles[0] + 0.823258).abs() < 1e-6 && poles[1].abs() < 0.01,
            "{poles:?}"
        );
    }
}

/// How closely two solutions of the same (rescaled) problem agree: 1e-8 relative when both
/// met the residual tolerance (rounding amplified by the conditioning of random problems);
/// `2 NEWTON_CHANGE_TOL` when either was accepted on its Newton correction instead (a
/// strongly non-normal closed loop), since each is then within `NEWTON_CHANGE_TOL` of the
/// solution: the correction of the quadratically convergent Newton iteration is its error,
/// checked against 50-digit solutions in
/// `dare_with_an_ill_conditioned_3_state_problem_agrees_to_its_newton_correction`.
fn agreement(x0: &DareSolution, x1: &DareSolution) -> f64 {
    if x0.relative_residual > RESIDUAL_TOL || x1.relative_residual > RESIDUAL_TOL {
        2.0 * NEWTON_CHANGE_TOL
    } else {
        1e-8
    }
}

/// The scale-invariance property's case under seed 4199315937483852673 (4096 cases): `A`
/// with spectral radius 1.106, `Q = R = 0.01`, `||X||_F = 6.6e7`, `||A - B K||_F = 2.2e4`.
/// The residual cannot get below 1.4e-9 to 3.4e-9 (rounding of `X`, see `dare`), so all
/// scales are accepted on the Newton correction; the solutions differ from the 50-digit
/// ones (mpmath, 12 Newton steps from ours) by 2.1e-7, 1.4e-7, 5.1e-7 and 2.0e-7 at
/// `Q, R` scaled by 1, 10^-5.95, 10^-3 and 10^3, exactly their exact-arithmetic Newton
/// corrections, so the scaled solutions agree to `2 NEWTON_CHANGE_TOL` (measured 7.2e-7),
/// not to the 1e-8 of well-conditioned problems.
#[test]
fn dare_with_an_ill_conditioned_3_state_problem_agrees_to_its_newton_correction() {
    let a0 = DMatrix::from_vec(
        3,
        3,
        vec![
            0.8048735597191651,
            0.76860619827052,
            -0.20470505920627238,
            0.8209083217988711,
            0.02697750845738552,
            0.8205859759676719,
            -0.47816783757026227,
            0.787966468878746,
            0.2072341278403627,
        ],
    );
    let b = DMatrix::from_vec(
        3,
        1,
        vec![0.42154913333133, -0.5859686010346494, -0.6857420867086033],
    );
    let q = DMatrix::<f64>::identity(3, 3) * 0.01;
    let r = DMatrix::from_element(1, 1, 0.01);
    let rad = eigenvalues(&a0)
        .unwrap()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    let a = &a0 * (1.10619160702556 / rad);
    let base = dare(&a, &b, &q, &r).unwrap();
    for lq in [-5.946521056134578, -3.0, 3.0] {
        let sq = 10f64.powf(lq);
        let s = dare(&a, &b, &(&q * sq), &(&r * sq)).unwrap();
        let e = rel(&s.x, &(&base.x * sq));
        assert!(e < agreement(&base, &s), "10^{lq}: {e:e}");
        assert!(s.relative_residual < 1e-8, "{:e}", s.relative_residual);
    }
}

fn matrix(n: usize, m: usize) -> impl Strategy<Value = DMatrix<f64>> {
    proptest::collection::vec(-1.0f64..1.0, n * m).prop_map(move |v| DMatrix::from_vec(n, m, v))
}

fn spd(n: usize) -> impl Strategy<Value = DMatrix<f64>> {
    matrix(n, n).prop_map(move |l| &l * l.transpose() + DMatrix::identity(n, n) * 1e-2)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Invariance to the scale of B, Q and R: `dare(A, sb B, sq Q, sq sb^2 R)` is
    /// `X = sq X0`, `K = K0 / sb` for scale factors over 24 decades, and so is the outcome
    /// (solved or refused) of the existence tests. A has spectral radius 0.1 .. 1.6 with
    /// eigenvalues kept 0.02 away from the unit circle; tolerance 1e-8 relative, for the
    /// rounding of the solve amplified by the conditioning of random problems.
    #[test]
    fn dare_is_invariant_to_the_scale_of_b_q_r(
        (a, b, q, r, rho, lb, lq) in (1usize..=4, 1usize..=2).prop_flat_map(|(n, nb)| {
            (matrix(n, n), matrix(n, nb), spd(n), spd(nb), 0.1f64..1.6, -12.0f64..12.0,
             -12.0f64..12.0)
        })
    ) {
        let rad = eigenvalues(&a).unwrap().iter().map(|l| l.norm()).fold(0.0, f64::max);
        let a = &a * (rho / rad.max(1e-3));
        prop_assume!(eigenvalues(&a).unwrap().iter().all(|l| (l.norm() - 1.0).abs() > 0.02));
        let (sb, sq) = (10f64.powf(lb), 10f64.powf(lq));
        let base = dare(&a, &b, &q, &r);
        let scaled = dare(&a, &(&b * sb), &(&q * sq), &(&r * (sq * sb * sb)));
        match (base, scaled) {
            (Ok(x0), Ok(x1)) => {
                let tol = agreement(&x0, &x1);
                prop_assert!(rel(&x1.x, &(&x0.x * sq)) < tol, "{:e}", rel(&x1.x, &(&x0.x * sq)));
                prop_assert!(rel(&x1.k, &(&x0.k / sb)) < tol);
            }
            (Err(e0), Err(e1)) => prop_assert_eq!(
                std::mem::discriminant(&e0), std::mem::discriminant(&e1)),
            (x0, x1) => prop_assert!(false, "{x0:?} vs {x1:?}"),
        }
    }
}
