//! Cross-checks of each algorithm against an independent method.

use nalgebra::{Complex, DMatrix, DVector};
use proptest::prelude::*;
use ultrapose_lti::*;

/// nalgebra's `complex_eigenvalues` iterates without limit: it spun for 18 minutes on a draw
/// of `dare_residual_and_stability` in `properties.rs` (seed 11655879375429201948, 4096 cases). The crate's
/// eigenvalues stop in bounded time.
const BOUNDED: &str = "eigenvalues in bounded time";

fn matrix(n: usize, m: usize, lim: f64) -> impl Strategy<Value = DMatrix<f64>> {
    proptest::collection::vec(-lim..lim, n * m).prop_map(move |v| DMatrix::from_vec(n, m, v))
}

/// Root sets: real roots and conjugate pairs on a grid so that roots stay separated by at
/// least 0.05 (well-conditioned; clustered roots are covered by the multiplicity tests).
fn root_set() -> impl Strategy<Value = Vec<Complex<f64>>> {
    proptest::collection::btree_set((-40i32..40, 0i32..30), 1..8).prop_map(|set| {
        let mut v = Vec::new();
        for (re, im) in set {
            let (re, im) = (re as f64 * 0.05, im as f64 * 0.05);
            if im == 0.0 {
                v.push(Complex::new(re, 0.0));
            } else {
                v.push(Complex::new(re, im));
                v.push(Complex::new(re, -im));
            }
        }
        v
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    // Separation >= 0.05 and |root| <= 2.5, degree <= 14. Each root is held to its own
    // conditioning: a backward-stable root finder errs by about eps * kappa(r), with
    // kappa(r) = sum |a_k| |r|^k / |p'(r)| (Wilkinson); clusters of six roots 0.05 apart
    // reach kappa ~ 1e8, isolated roots ~ 1e2.
    #[test]
    fn roots_roundtrip(roots in root_set()) {
        roots_roundtrip_on(&roots)?;
    }

    // exp(A) exp(-A) = I and exp(2A) = exp(A)^2; ||A|| up to ~20 exercises scaling and
    // squaring. Tolerances relative to ||exp(A)|| ||exp(-A)|| (the conditioning of the product).
    #[test]
    fn expm_identities(a in (1usize..6).prop_flat_map(|n| matrix(n, n, 4.0))) {
        let n = a.nrows();
        let e = expm(&a).unwrap();
        let em = expm(&(-&a)).unwrap();
        let scale = e.norm() * em.norm();
        prop_assert!((&e * &em - DMatrix::identity(n, n)).norm() < 1e-12 * scale);
        let e2 = expm(&(&a * 2.0)).unwrap();
        prop_assert!((&e * &e - &e2).norm() < 1e-12 * e2.norm().max(e.norm().powi(2)));
    }

    // Lyapunov against the Kronecker-product linear system (independent, O(n^6)).
    #[test]
    fn lyapunov_matches_kronecker((a, q) in (1usize..5).prop_flat_map(|n| (matrix(n, n, 1.0), matrix(n, n, 1.0)))) {
        let n = a.nrows();
        let shift = ultrapose_lti::eigenvalues(&a).expect(BOUNDED).iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max) + 0.5;
        let a = a - DMatrix::identity(n, n) * shift;
        let q = &q * q.transpose();
        let x = lyap_continuous(&a, &q).unwrap();
        let eye = DMatrix::<f64>::identity(n, n);
        let k = eye.kronecker(&a) + a.kronecker(&eye);
        let vecq = DVector::from_column_slice(q.as_slice());
        let vx = k.lu().solve(&(-vecq)).unwrap();
        let xk = DMatrix::from_column_slice(n, n, vx.as_slice());
        prop_assert!((&x - &xk).norm() < 1e-9 * xk.norm().max(1e-300));
    }

    // ZOH is exact at the samples for a step input: compare the discretized model's step
    // response with the continuous one computed from y(t) = C A^-1 (e^{At} - I) B + D.
    #[test]
    fn zoh_step_invariance(w in 0.5f64..20.0, zeta in 0.05f64..1.5, b1 in -3.0f64..3.0, ts in 0.005f64..0.2) {
        let g = TransferFunction::continuous(&[b1, w * w], &[1.0, 2.0 * zeta * w, w * w]).unwrap();
        let ss = StateSpace::from_tf(&g).unwrap();
        let gd = g.c2d(ts, Method::ZeroOrderHold).unwrap();
        let f = DiscreteFilter::from_tf(&gd).unwrap();
        let mut st = f.new_state();
        let ainv = ss.a.clone().try_inverse().unwrap();
        let n = ss.nstates();
        for k in 0..40 {
            let y = f.step(&mut st, 1.0);
            let t = k as f64 * ts;
            let e = expm(&(&ss.a * t)).unwrap();
            let yc = (&ss.c * &ainv * (e - DMatrix::identity(n, n)) * &ss.b)[(0, 0)] + ss.d[(0, 0)];
            // Filter recursion rounding grows ~linearly; 1e-10 absolute on an O(1) response.
            prop_assert!((y - yc).abs() < 1e-10, "k = {k}: {y} vs {yc}");
        }
    }

    // Tustin keeps stability and the DC gain, and tf- and ss-level Tustin agree.
    #[test]
    fn tustin_properties(w in 0.5f64..20.0, zeta in 0.05f64..1.5, b1 in -3.0f64..3.0, ts in 0.005f64..0.2) {
        let g = TransferFunction::continuous(&[b1, w * w], &[1.0, 2.0 * zeta * w, w * w]).unwrap();
        let gd = g.c2d(ts, Method::Tustin).unwrap();
        prop_assert!(gd.is_stable().unwrap());
        prop_assert!((gd.dc_gain().unwrap() - 1.0).abs() < 1e-10);
        let gs = StateSpace::from_tf(&g).unwrap().c2d(ts, Method::Tustin).unwrap().to_tf().unwrap();
        for om in [0.1, 1.0, 10.0] {
            prop_assert!((gd.freq_response(om) - gs.freq_response(om)).norm() < 1e-9);
        }
    }

    // DARE against the plain Riccati recursion run to convergence (independent, slow).
    #[test]
    fn dare_matches_riccati_recursion(
        (a, b, q) in (1usize..5, 1usize..3).prop_flat_map(|(n, m)| (matrix(n, n, 1.0), matrix(n, m, 1.0), matrix(n, n, 1.0)))
    ) {
        let n = a.nrows();
        let m = b.ncols();
        let rho = ultrapose_lti::eigenvalues(&a).expect(BOUNDED).iter().map(|l| l.norm()).fold(0.0, f64::max);
        let a = &a * (0.9 / rho.max(1e-3));
        let q = &q * q.transpose() + DMatrix::identity(n, n) * 0.1;
        let r = DMatrix::identity(m, m);
        let sol = dare(&a, &b, &q, &r).unwrap();
        let mut x = q.clone();
        for _ in 0..5000 {
            let s = &r + b.transpose() * &x * &b;
            let k = s.lu().solve(&(b.transpose() * &x * &a)).unwrap();
            x = a.transpose() * &x * &a - a.transpose() * &x * &b * k + &q;
        }
        prop_assert!((&sol.x - &x).norm() < 1e-9 * x.norm());
    }

    // The DF2T filter and the controllable-canonical state-space model of the same discrete
    // transfer function produce the same output sequence.
    #[test]
    fn filter_matches_state_space(
        num in proptest::collection::vec(-1.0f64..1.0, 1..4),
        poles in proptest::collection::vec(-0.9f64..0.9, 3),
        u in proptest::collection::vec(-1.0f64..1.0, 30),
    ) {
        filter_matches_state_space_on(&num, &poles, &u)?;
    }
}

/// The DF2T filter and the state-space model of the transfer function `num / prod(z - p)`
/// give the same outputs for the input `u`, to 1e-12 relative to the largest output so far
/// (both recursions round in proportion to their state, which follows the output; clustered
/// poles near 0.9 amplify the input a hundredfold).
fn filter_matches_state_space_on(
    num: &[f64],
    poles: &[f64],
    u: &[f64],
) -> std::result::Result<(), TestCaseError> {
    let den = Poly::from_roots(poles);
    let tf = TransferFunction::new(
        Poly::from_descending(num),
        den,
        TimeBase::discrete(0.1).unwrap(),
    )
    .unwrap();
    let f = DiscreteFilter::from_tf(&tf).unwrap();
    let ss = StateSpace::from_tf(&tf).unwrap();
    let mut fs = f.new_state();
    let mut x = DVector::zeros(ss.nstates());
    let mut scale: f64 = 1.0;
    for &uk in u {
        let y1 = f.step(&mut fs, uk);
        let y2 = ss.step(&mut x, &DVector::from_element(1, uk))[0];
        scale = scale.max(y1.abs());
        prop_assert!(
            (y1 - y2).abs() < 1e-12 * scale,
            "{y1} vs {y2} (scale {scale})"
        );
    }
    Ok(())
}

/// A case exploration found: three poles clustered at 0.79-0.88 (DC gain about 500); the two
/// realizations agree to rounding relative to the output's size, not absolutely.
#[test]
fn filter_matches_state_space_with_clustered_poles() {
    let num = [
        -0.9587482949666819,
        -0.8846113230378618,
        -0.3755750890552272,
    ];
    let poles = [0.8707044786332562, 0.7882627583718749, 0.8757784189537896];
    let u = [
        0.22625129412523923,
        -0.025072717466494362,
        0.0,
        0.2950329805068727,
        0.4539595449809715,
        0.13172307413405338,
        -0.38128976002587983,
        0.007329481486852808,
        -0.7489696824314099,
        -0.7642360660729878,
        -0.661797218408495,
        -0.5318760193606678,
        -0.17003091725782524,
        0.20844097664831981,
        -0.6203671938960086,
        -0.030488169260851974,
        -0.8957549916926678,
        0.23149315032514048,
        0.6870337877450398,
        -0.8092632338806659,
        0.0,
        0.0,
        0.0,
        0.2321540065858565,
        -0.03272520287100932,
        -0.10160096464120134,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    filter_matches_state_space_on(&num, &poles, &u).unwrap();
}

/// Each root of `roots` is found to within its own conditioning (see `roots_roundtrip`).
fn roots_roundtrip_on(roots: &[Complex<f64>]) -> std::result::Result<(), TestCaseError> {
    let p = Poly::from_complex_roots(roots);
    let dp = p.derivative();
    let mut found = p.roots().unwrap();
    prop_assert_eq!(found.len(), roots.len());
    for r in roots {
        let (i, d) = found
            .iter()
            .enumerate()
            .map(|(i, z)| (i, (z - r).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let kappa = p
            .ascending()
            .iter()
            .enumerate()
            .map(|(k, a)| a.abs() * r.norm().powi(k as i32))
            .sum::<f64>()
            / dp.eval_complex(*r).norm();
        let tol = 1e-10 + 1e2 * f64::EPSILON * kappa;
        prop_assert!(
            d < tol,
            "root {r} off by {d} (kappa {kappa:.1e}, tolerance {tol:.1e})"
        );
        found.remove(i);
    }
    Ok(())
}

/// A case proptest once found (kept as a named test: the test command runs property tests with
/// a fixed seed and no failure files): a cluster of complex pairs 0.05 apart beside a root at 0.
#[test]
fn roots_of_a_cluster_of_pairs_beside_zero() {
    let pairs = [
        (-1.6, 0.05),
        (-1.55, 0.05),
        (-1.45, 0.05),
        (-1.1, 0.3),
        (-0.55, 0.2),
    ];
    let mut roots: Vec<Complex<f64>> = pairs
        .iter()
        .flat_map(|&(re, im)| [Complex::new(re, im), Complex::new(re, -im)])
        .collect();
    roots.push(Complex::new(0.0, 0.0));
    roots_roundtrip_on(&roots).unwrap();
}
