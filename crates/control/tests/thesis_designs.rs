//! The discrete design of thesis Sec. 3.2.3 against the printed digits, and the closed-loop
//! poles of other designs computed from the resulting polynomials.

use ultrapose_control::robustness::{U1Model, analyze, log_grid};
use ultrapose_control::{ControlError, DiscreteDesignParams, design};
use ultrapose_lti::{Complex, DiscreteFilter, LtiError, Poly, TimeBase, TransferFunction};

/// Asserts that `computed` rounds to the printed decimal `printed`: the tolerance is half a
/// unit in the last printed digit (that is what "to the printed digits" means).
fn assert_printed(computed: f64, printed: &str) {
    let value: f64 = printed.parse().unwrap();
    let decimals = printed.split('.').nth(1).map_or(0, str::len);
    let half_ulp = 0.5 * 10f64.powi(-(decimals as i32));
    assert!(
        (computed - value).abs() <= half_ulp * (1.0 + 1e-9),
        "computed {computed} does not round to printed {printed}"
    );
}

/// Descending coefficients of `p`, padded to `n` entries.
fn desc(p: &Poly, n: usize) -> Vec<f64> {
    let mut d = p.descending();
    while d.len() < n {
        d.push(0.0);
    }
    d
}

#[test]
fn inner_design_reproduces_sec_3_2_3() {
    let d = design(&DiscreteDesignParams::default()).unwrap();
    // thesis Sec. 3.2.3: R1b = (296.89 z^2 - 278.63 z) / (z^2 - 0.4077 z + 0.0557)
    //                    R1f = (123.47 z^2 - 105.21 z) / (z^2 - 0.4077 z + 0.0557)
    let r = desc(&d.inner.r, 3);
    assert_eq!(r[0], 1.0);
    assert_printed(r[1], "-0.4077");
    assert_printed(r[2], "0.0557");
    let s = desc(&d.inner.s, 3);
    assert_printed(s[0], "296.89");
    assert_printed(s[1], "-278.63");
    assert_eq!(s[2], 0.0);
    let t = desc(&d.inner.t, 3);
    assert_printed(t[0], "123.47");
    assert_printed(t[1], "-105.21");
    assert_eq!(t[2], 0.0);
}

#[test]
fn outer_design_reproduces_sec_3_2_3_after_thesis_scaling() {
    let d = design(&DiscreteDesignParams::default()).unwrap();
    // The thesis prints R2b and R2f with numerator and denominator multiplied by the inner
    // feed-forward gain t0 = Am(1)/B(1) = 123.47 (the leading coefficient of T1), and R2b's
    // numerator as 1000 (...). We keep R2 monic and apply our own t0 before comparing.
    let k = d.inner_t0();
    assert_printed(k, "123.47");
    // thesis Sec. 3.2.3:
    // R2b = 1000 (0.8242 z^3 - 1.2821 z^2 + 0.4986 z) / (123.47 z^3 - 82.763 z^2 - 20.352 z - 20.352)
    // R2f = (123.47 z^3 - 82.763 z^2) / (123.47 z^3 - 82.763 z^2 - 20.352 z - 20.352)
    let r: Vec<f64> = desc(&d.outer.r, 4).iter().map(|c| c * k).collect();
    assert_printed(r[0], "123.47");
    assert_printed(r[1], "-82.763");
    assert_printed(r[2], "-20.352");
    assert_printed(r[3], "-20.352");
    let s: Vec<f64> = desc(&d.outer.s, 4).iter().map(|c| c * k / 1000.0).collect();
    assert_printed(s[0], "0.8242");
    assert_printed(s[1], "-1.2821");
    assert_printed(s[2], "0.4986");
    assert_eq!(s[3], 0.0);
    let t: Vec<f64> = desc(&d.outer.t, 4).iter().map(|c| c * k).collect();
    assert_printed(t[0], "123.47");
    assert_printed(t[1], "-82.763");
    assert_eq!((t[2], t[3]), (0.0, 0.0));
    // The integrator: R2(1) = 0 (to rounding of the monic R2, 1e-14).
    assert!(d.outer.r.eval(1.0).abs() < 1e-14);
}

#[test]
fn hm_has_the_printed_form() {
    // thesis Sec. 3.2.3: Hm(z) = (1/2)(1 + p1 + p0)(z + 1) / (z (z^2 + p1 z + p0)).
    let d = design(&DiscreteDesignParams::default()).unwrap();
    let (p1, p0) = (-2.0 * d.zc, d.zc * d.zc);
    let hm = d.hm.normalized();
    let expect_num = Poly::from_descending(&[0.5 * (1.0 + p1 + p0), 0.5 * (1.0 + p1 + p0)]);
    assert!(hm.num().approx_eq(&expect_num, 1e-13));
    assert!(
        hm.den()
            .approx_eq(&Poly::from_descending(&[1.0, p1, p0, 0.0]), 1e-14)
    );
    assert!((hm.dc_gain().unwrap() - 1.0).abs() < 1e-13);
}

/// Closed-loop characteristic polynomials from the designed R, S and a plant written out
/// independently from the thesis formula, compared with the requested poles.
fn check_poles(params: DiscreteDesignParams) {
    let d = design(&params).unwrap();
    let ts = 1.0 / params.sample_rate_hz;
    let tb = TimeBase::discrete(ts).unwrap();
    // H(z) = (Ts^2/2)(z + 1) / (z (z - 1)^2), typed in here, not taken from the design.
    let h = TransferFunction::new(
        Poly::from_descending(&[ts * ts / 2.0, ts * ts / 2.0]),
        Poly::from_descending(&[1.0, -2.0, 1.0, 0.0]),
        tb,
    )
    .unwrap();
    let zc = (-2.0 * std::f64::consts::PI * params.bandwidth_hz * ts).exp();
    let zo1 = (-params.inner_observer_rad_s * ts).exp();
    let zo2 = (-params.outer_observer_rad_s * ts).exp();
    let char1 = &(h.den() * &d.inner.r) + &(h.num() * &d.inner.s);
    let want1 = Poly::from_roots(&[0.0, zc, zc, 0.0, zo1]);
    // Coefficients to 1e-12 relative: one well-conditioned linear solve.
    assert!(char1.approx_eq(&want1, 1e-12), "{char1} vs {want1}");
    // Roots: the double pole zc can only be resolved to ~sqrt(eps) ~ 1e-8, hence 1e-6.
    let mut roots = char1.roots().unwrap();
    for want in [0.0, 0.0, zo1, zc, zc] {
        let (i, dist) = roots
            .iter()
            .enumerate()
            .map(|(i, r)| (i, (r - Complex::new(want, 0.0)).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(dist < 1e-6, "pole {want} missing: {roots:?}");
        roots.remove(i);
    }
    // The inner closed loop from the reference is the model (unit DC gain, poles of Am).
    let cl = d.inner.closed_loop(&h).unwrap();
    // DC gain is a ratio of values at z = 1 where Am Ao(1) = (1 - zc)^2 (1 - zo1) is as small
    // as ~1e-4 of the O(1) coefficients for fast sampling, so coefficient rounding (~1e-14)
    // becomes ~1e-10 there: 1e-8 leaves margin.
    let dc = cl.dc_gain().unwrap();
    assert!((dc - 1.0).abs() < 1e-8, "{dc}");
    // Outer loop around the nominal inner loop built from the inner result.
    let hm = cl.minreal(1e-6).unwrap();
    let char2 = &(hm.den() * &d.outer.r) + &(hm.num() * &d.outer.s);
    let want2 = Poly::from_roots(&[0.0, zc, zc, 0.0, 0.0, zo2]);
    // minreal of the double pole costs ~1e-8 in Hm's coefficients, hence 1e-7.
    assert!(char2.monic().approx_eq(&want2, 1e-7), "{char2} vs {want2}");
    assert!(d.outer.r.eval(1.0).abs() < 1e-12);
    let cl2 = d.outer.closed_loop(&d.hm).unwrap();
    let dc2 = cl2.dc_gain().unwrap();
    assert!((dc2 - 1.0).abs() < 1e-8, "{dc2}"); // same reason as above
    // Causality: deg S <= deg R, deg T <= deg R.
    assert!(d.inner.s.degree() <= d.inner.r.degree() && d.outer.s.degree() <= d.outer.r.degree());
}

#[test]
fn other_parameters_place_the_requested_poles() {
    check_poles(DiscreteDesignParams::default());
    for (fs, bw, o1, o2) in [
        (100.0, 3.0, 15.0, 30.0),
        (20.0, 1.0, 5.0, 10.0),
        (200.0, 5.0, 50.0, 80.0),
        (50.0, 0.5, 8.0, 20.0),
        (1000.0, 10.0, 100.0, 200.0),
    ] {
        check_poles(DiscreteDesignParams {
            sample_rate_hz: fs,
            bandwidth_hz: bw,
            inner_observer_rad_s: o1,
            outer_observer_rad_s: o2,
        });
    }
}

#[test]
fn compensation_gives_the_stated_dynamics() {
    // thesis Sec. 3.2.3: with R2f' the nominal response from y_d is (z + 1)^2 / z, normalised
    // here to unit DC gain (z + 1)^2 / (4 z). Checked on the frequency response of the outer
    // loop built from R2f', S2, R2 and Hm; 1e-9 absolute covers the cancellation of Hm's
    // dynamics by R2f' (double pole at zc).
    let d = design(&DiscreteDesignParams::default()).unwrap();
    let fwd = d.compensated_forward();
    assert_eq!(d.compensated_forward_preview(), 3);
    let fb = d.r2b();
    for w in [0.1, 1.0, 5.0, 20.0, 60.0, 150.0] {
        let hm = d.hm.freq_response(w);
        let y = hm * fwd.freq_response(w) / (1.0 + hm * fb.freq_response(w));
        let z = d.hm.timebase().frequency_point(w);
        let want = (z + 1.0) * (z + 1.0) / (z * 4.0);
        assert!((y - want).norm() < 1e-9, "w = {w}: {y} vs {want}");
    }
    // R2f' = T'/R2 equals the product R2f Hm^-1 (z+1)^2/(4z) formed directly.
    let direct = d
        .r2f()
        .series(&d.hm.inv().unwrap())
        .unwrap()
        .series(&d.compensation_factor())
        .unwrap();
    for w in [0.3, 3.0, 30.0, 150.0] {
        let (a, b) = (fwd.freq_response(w), direct.freq_response(w));
        assert!((a - b).norm() < 1e-10 * b.norm(), "w = {w}");
    }
    // The causal version is the same filter delayed by the preview.
    let c = d.compensated_forward_causal();
    assert!(c.is_proper());
    let z = d.hm.timebase().frequency_point(2.0);
    let lhs = c.freq_response(2.0) * z.powi(3);
    assert!((lhs - fwd.freq_response(2.0)).norm() < 1e-9 * fwd.magnitude(2.0));
}

#[test]
fn invalid_parameters_are_refused() {
    let bad = |f: fn(&mut DiscreteDesignParams)| {
        let mut p = DiscreteDesignParams::default();
        f(&mut p);
        design(&p).unwrap_err()
    };
    assert!(matches!(
        bad(|p| p.sample_rate_hz = 0.0),
        ControlError::InvalidParameter {
            name: "sample_rate_hz",
            ..
        }
    ));
    assert!(matches!(
        bad(|p| p.bandwidth_hz = -1.0),
        ControlError::InvalidParameter {
            name: "bandwidth_hz",
            ..
        }
    ));
    assert!(matches!(
        bad(|p| p.inner_observer_rad_s = f64::NAN),
        ControlError::InvalidParameter { .. }
    ));
    assert!(matches!(
        bad(|p| p.bandwidth_hz = 25.0),
        ControlError::BandwidthAboveNyquist { .. }
    ));
}

#[test]
fn u1_model_has_a_10_db_peak_at_20_hz() {
    // thesis Sec. 8.1.2: resonance peak of 10 dB at 20 Hz. Dense sweep around 20 Hz; the
    // 1e-3 Hz step bounds the location error, the magnitude is flat to 1e-6 dB there.
    let u = U1Model::default();
    let m = u.mode().unwrap();
    let (f_peak, mag) = (19000..21000)
        .map(|k| {
            let f = k as f64 * 1e-3;
            (f, m.magnitude(2.0 * std::f64::consts::PI * f))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    assert!((f_peak - 20.0).abs() <= 1e-3);
    assert!((20.0 * mag.log10() - 10.0).abs() < 1e-6);
    assert!((m.dc_gain().unwrap() - 1.0).abs() < 1e-15);
}

#[test]
fn u1_model_outside_its_range_is_refused_not_panicked_on() {
    // peak_db = 1e-17 used to pass validate(), give w_n = inf and make mode() panic.
    for peak_db in [1e-17, 0.0, -3.0, 1e-3, 150.0, f64::NAN, f64::INFINITY] {
        let u = U1Model {
            peak_db,
            ..U1Model::default()
        };
        assert!(
            matches!(
                u.validate(),
                Err(ControlError::InvalidParameter {
                    name: "peak_db",
                    ..
                })
            ),
            "{peak_db}"
        );
        assert!(u.mode().is_err());
        assert!(u.inner_plant(1.0, 0.02).is_err());
    }
    // Even unvalidated, the coefficients of a tiny positive peak are finite now (no
    // cancellation in 1 - 2 zeta^2).
    let (a0, a1) = U1Model {
        peak_db: 1e-17,
        ..U1Model::default()
    }
    .coefficients();
    assert!(a0.is_finite() && a1.is_finite() && a0 > 0.0);
    // The ends of the range are accepted and keep the peak at peak_hz.
    for peak_db in [0.01, 100.0] {
        let u = U1Model {
            peak_db,
            ..U1Model::default()
        };
        let m = u.mode().unwrap();
        let w = 2.0 * std::f64::consts::PI * 20.0;
        let at = |f: f64| m.magnitude(f);
        assert!(
            at(w) >= at(w * 0.999) && at(w) >= at(w * 1.001),
            "{peak_db}"
        );
        assert!((20.0 * at(w).log10() - peak_db).abs() < 1e-6 * peak_db.max(1.0));
    }
    assert!(
        U1Model {
            peak_hz: 1e300,
            ..U1Model::default()
        }
        .validate()
        .is_err()
    );
}

#[test]
fn default_design_is_robust_as_the_thesis_argues() {
    // thesis Sec. 3.2.2: g(N0) < 0.06 is a reasonable guess; the design must satisfy (3.13).
    let d = design(&DiscreteDesignParams::default()).unwrap();
    let rep = analyze(&d, &U1Model::default(), 0.06, &log_grid(0.01, 50.0, 400)).unwrap();
    assert!(rep.inner_channels_stable);
    assert!(rep.robustly_stable());
    // At low frequency U1 is ~ its DC value and the inner loop rejects it: l_m -> 0.
    let low = rep.at(0.01).unwrap();
    assert!(low.lm < 1e-3);
    // Loop gain near 0.02 Hz: 30-40 dB were asked for (Sec. 3.2.2); the integrator gives
    // |l0| ~ 1/(omega) so this is a direct property of R2, checked against 30 dB.
    let p = rep.at(0.02).unwrap();
    assert!(20.0 * p.l0.log10() > 30.0, "{p:?}");
    // A much larger kinematic uncertainty must break (3.13) somewhere.
    let bad = analyze(&d, &U1Model::default(), 0.9, &log_grid(0.01, 50.0, 400)).unwrap();
    assert!(!bad.robustly_stable());
}

#[test]
fn the_lowest_accepted_bandwidth_keeps_unit_dc_gain() {
    // 1e-6 Hz at 50 Hz puts the closed-loop poles within 1.3e-7 of z = 1: Am(1) = 1.6e-14,
    // and the outer loop's S(1) (a sum of O(1) coefficients) came out 13 % off, so the closed
    // loop's DC gain T(1)/S(1) was 0.87. Such bandwidths are refused now, naming the limit.
    let e = design(&DiscreteDesignParams {
        bandwidth_hz: 1e-6,
        ..DiscreteDesignParams::default()
    })
    .unwrap_err();
    assert!(
        matches!(e, ControlError::BandwidthTooLow { min_hz, .. } if (min_hz - 7.958e-5).abs() < 1e-7),
        "{e}"
    );
    assert!(e.to_string().contains("below the 0.0000795"), "{e}");
    // At the limit: the outer closed loop's DC gain to 3e-5, Hm's to a few ulps.
    let f_min = ultrapose_control::discrete::min_bandwidth_hz(50.0);
    let d = design(&DiscreteDesignParams {
        bandwidth_hz: f_min,
        ..DiscreteDesignParams::default()
    })
    .unwrap();
    assert!((1.0 - d.zc - 1e-5).abs() < 1e-12, "{}", d.zc);
    let outer_dc = d.outer.t.eval(1.0) / d.outer.s.eval(1.0);
    assert!((outer_dc - 1.0).abs() < 3e-5, "{outer_dc}");
    let dc = d.hm.dc_gain().unwrap();
    assert!((dc - 1.0).abs() < 1e-12, "{dc}");
    // The engine starts its prefilter Hm in equilibrium.
    let f = DiscreteFilter::from_tf(&d.hm).unwrap();
    let mut s = f.steady_state(0.3).unwrap();
    for _ in 0..20 {
        assert!((f.step(&mut s, 0.3) - 0.3).abs() < 1e-10);
    }
    // The outer loop's integrator (R2 = (z - 1) R2') is still a pole at 1.
    assert!(matches!(
        d.outer_loop_gain().dc_gain(),
        Err(LtiError::InfiniteDcGain)
    ));
    // The limit scales with the sample rate.
    let at_1k = ultrapose_control::discrete::min_bandwidth_hz(1000.0);
    assert!((at_1k / f_min - 20.0).abs() < 1e-12);
}

#[test]
fn compensated_forward_numerator_is_checked() {
    // A Bm without the factor (z + 1) leaves a real remainder: an error now (it was a
    // debug_assert only, so release builds returned the truncated quotient).
    let mut d = design(&DiscreteDesignParams::default()).unwrap();
    let ok = d.compensated_forward_t().unwrap();
    assert_eq!(ok.degree(), 6);
    let tb = d.hm.timebase();
    d.hm = TransferFunction::new(Poly::from_descending(&[0.05, 0.025]), d.am.clone(), tb).unwrap();
    assert!(matches!(
        d.compensated_forward_t(),
        Err(ControlError::CompensationNotPolynomial { relative_remainder }) if relative_remainder > 1e-3
    ));
    assert!(d.try_compensated_forward().is_err());
    d.hm = TransferFunction::new(Poly::zero(), d.am.clone(), tb).unwrap();
    assert!(matches!(
        d.compensated_forward_t(),
        Err(ControlError::CompensationNotPolynomial { .. })
    ));
    // Designs across the parameter range pass the check (design() makes it).
    for (fs, bw) in [
        (50.0, 8e-5),
        (1000.0, 0.0016),
        (1e5, 2.0),
        (1e6, 2.0),
        (20.0, 9.0),
    ] {
        let d = design(&DiscreteDesignParams {
            sample_rate_hz: fs,
            bandwidth_hz: bw,
            ..DiscreteDesignParams::default()
        })
        .unwrap();
        assert_eq!(d.compensated_forward_preview(), 3, "{fs} Hz, {bw} Hz");
    }
}
