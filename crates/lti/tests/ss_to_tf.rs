//! `StateSpace::to_tf` stays accurate when the poles span decades: the numerator is built
//! from the invariant zeros (eigenvalues), not from evaluations at one radius.

use proptest::prelude::*;
use ultrapose_lti::*;

/// Largest coefficient-wise relative error of `got` against `want` (same degree required).
fn coeff_rel(got: &Poly, want: &Poly) -> f64 {
    assert_eq!(got.degree(), want.degree(), "{got} vs {want}");
    (0..=want.degree())
        .map(|i| (got.coeff(i) - want.coeff(i)).abs() / want.coeff(i).abs())
        .fold(0.0, f64::max)
}

/// The case of the peer cross-check: poles from -5.1e3 to -0.013. The interpolation on a
/// circle of radius ~5e3 gave the constant numerator coefficient as -0.0484 (DC gain of the
/// wrong sign) and kept spurious x^5, x^4 terms. Now every coefficient is within 1e-9
/// relative (the zeros' conditioning against the 5e3 spread; measured 1.0e-10) and the DC
/// gain 3.08219e-6 / 4.03139e5 to the same.
#[test]
fn poles_spanning_decades() {
    let num = [1.0, 37.1275, 0.0216832, 3.08219e-6];
    let den = [1.0, 5140.50, 4.34209e6, 2.32788e7, 3.11055e7, 4.03139e5];
    let g = TransferFunction::continuous(&num, &den).unwrap();
    let back = StateSpace::from_tf(&g).unwrap().to_tf().unwrap();
    let e = coeff_rel(back.num(), g.num());
    assert!(e < 1e-9, "{e:e}: {back}");
    assert!(coeff_rel(back.den(), g.den()) < 1e-9);
    let dc = back.dc_gain().unwrap();
    let want = 3.08219e-6 / 4.03139e5;
    assert!(((dc - want) / want).abs() < 1e-9, "{dc:e}");
}

/// A feedthrough and a relative degree of 3 (zero Markov parameters C B = C A B = 0).
#[test]
fn feedthrough_and_higher_relative_degree() {
    let g = TransferFunction::continuous(&[2.0, 3.0, 1.0], &[1.0, 6.0, 11.0, 6.0]).unwrap();
    let back = StateSpace::from_tf(&g).unwrap().to_tf().unwrap();
    assert!(coeff_rel(back.num(), g.num()) < 1e-13);
    let g = TransferFunction::continuous(&[4.0], &[1.0, 6.0, 11.0, 6.0]).unwrap();
    let back = StateSpace::from_tf(&g).unwrap().to_tf().unwrap();
    assert_eq!(back.num().degree(), 0);
    assert!((back.num().coeff(0) - 4.0).abs() < 1e-14);
    // A proper one with D = 0.5: numerator 0.5 den + (x + 1).
    let g = TransferFunction::continuous(&[0.5, 1.5, 1.5], &[1.0, 1.0, 1.0]).unwrap();
    let back = StateSpace::from_tf(&g).unwrap().to_tf().unwrap();
    assert!(coeff_rel(back.num(), g.num()) < 1e-13, "{back}");
    // The zero system.
    let z = StateSpace::from_tf(&TransferFunction::continuous(&[0.0], &[1.0, 2.0]).unwrap())
        .unwrap()
        .to_tf()
        .unwrap();
    assert!(z.num().is_zero());
}

proptest! {
    // Two thirds of the drawn cases are rejected (too many zeros, poles too close): room
    // for that at any case count (.ci/explore runs 1024).
    #![proptest_config(ProptestConfig {
        max_global_rejects: 100_000,
        ..ProptestConfig::with_cases(256)
    })]

    /// Stable real poles spanning decades (magnitudes 10^-2 .. 10^3.5, neighbours at least
    /// a factor 2 apart) and zeros of magnitudes 10^-2 .. 10^3.5, all coefficients positive
    /// (so each is well conditioned by its roots): from_tf then to_tf returns the
    /// numerator's coefficients to 1e-6 relative (eigenvalue accuracy across 5.5 decades of
    /// a balanced companion realization: eps times the spread 3e5, times the zeros'
    /// sensitivity; measured up to 1.8e-7 over seeds 1-15 and the workspace seed; the bound
    /// is measured, not derived). Near-repeated large poles (four within 1 % of
    /// -2.7e3, a denominator coefficient of 2e10) are excluded: that realization limits the
    /// zeros to ~1e-5 relative (measured), still far from the interpolation it replaces,
    /// which lost the small coefficients entirely.
    #[test]
    fn roundtrip_with_roots_spanning_decades(
        poles in proptest::collection::vec(-2.0f64..3.5, 1..=5),
        zeros in proptest::collection::vec(-2.0f64..3.5, 0..=4),
        k in 0.1f64..10.0,
    ) {
        prop_assume!(zeros.len() < poles.len());
        let mut sorted = poles.clone();
        sorted.sort_by(f64::total_cmp);
        prop_assume!(sorted.windows(2).all(|w| w[1] - w[0] >= 0.3));
        let den = Poly::from_roots(&poles.iter().map(|e| -(10f64.powf(*e))).collect::<Vec<_>>());
        let num = Poly::from_roots(&zeros.iter().map(|e| -(10f64.powf(*e))).collect::<Vec<_>>())
            .scale(k);
        let g = TransferFunction::new(num.clone(), den, TimeBase::Continuous).unwrap();
        let back = StateSpace::from_tf(&g).unwrap().to_tf().unwrap();
        let e = coeff_rel(back.num(), &num);
        prop_assert!(e < 1e-6, "{e:e}: {back} vs {g}");
    }
}

/// A case exploration found: a constant numerator over five poles from 0.011 to 1.1e3. The
/// interpolated numerator carried rounding noise of about 1e-13 relative at the largest pole
/// magnitude in every higher power (degree 5 instead of 0); the Markov parameters show the
/// relative degree 5, and the terms above it are dropped.
#[test]
fn a_constant_numerator_keeps_degree_zero_over_poles_spanning_decades() {
    let exponents = [
        -0.3525540594491276f64,
        -1.6208610247153472,
        3.040553896008389,
        0.0890200058036945,
        -1.9568845649790216,
    ];
    let den = Poly::from_roots(
        &exponents
            .iter()
            .map(|e| -(10f64.powf(*e)))
            .collect::<Vec<_>>(),
    );
    let g = TransferFunction::new(Poly::constant(0.1), den, TimeBase::Continuous).unwrap();
    let back = StateSpace::from_tf(&g).unwrap().to_tf().unwrap();
    assert_eq!(back.num().degree(), 0, "{back}");
    assert!((back.num().coeff(0) - 0.1).abs() < 1e-12, "{back}");
}

/// Cases exploration found (seeds 14700595039387122688 and 2405998239395137012 at 4096
/// cases): the zeros were the eigenvalues of a deflated matrix from nalgebra's Schur form,
/// which is not backward stable on close eigenvalues (here the zeros 0.019 and 0.028 beside
/// 0.11 and 33, under poles up to 2.8e3); the numerator came back 2.9e-6 off relative in its
/// worst coefficient, above the property's 1e-6. With Householder Hessenberg reduction and
/// Francis QR for the zeros it is within the property's bound.
#[test]
fn close_small_zeros_under_poles_spanning_decades() {
    let poles = [
        1.7599439075612593f64,
        2.0924739651273585,
        0.5072364832274455,
        2.5600411590460044,
        3.4438891993836824,
    ];
    let zeros = [
        -1.5580127516374391f64,
        -1.7130367299989657,
        -0.9728397769318115,
        1.5188183286561117,
    ];
    let den = Poly::from_roots(&poles.iter().map(|e| -(10f64.powf(*e))).collect::<Vec<_>>());
    let num =
        Poly::from_roots(&zeros.iter().map(|e| -(10f64.powf(*e))).collect::<Vec<_>>()).scale(0.1);
    let g = TransferFunction::new(num.clone(), den, TimeBase::Continuous).unwrap();
    let back = StateSpace::from_tf(&g).unwrap().to_tf().unwrap();
    let e = coeff_rel(back.num(), &num);
    assert!(e < 1e-6, "{e:e}: {back} vs {g}");
}
