//! The thesis's numbers for the sensor physics (Ch. 4, 5), each with its source and a
//! tolerance whose reason is stated. Run: `cargo test -p ultrapose-acoustics --release`.

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, LinearAtmosphere};
use ultrapose_acoustics::hardware::{
    self, CARRIER_FREQUENCY_HZ, Counter, RangingChannel, WAVELENGTH_M, doppler_tof_error_s,
    max_pulse_rate_with_prior_hz, max_unambiguous_pulse_rate_hz, reverberation_error_m,
    reverberation_tof_error_s, snr_amplitude_from_db,
};
use ultrapose_acoustics::tof::{
    curved_ray_length, curved_ray_tof, curved_ray_tof_horizontal, inverse_velocity_tof,
    straight_ray_tof,
};
use ultrapose_acoustics::transducer::DiskTransducer;

#[test]
fn refraction_worst_case() {
    // thesis Sec. 5.2.2: c_grad = 1/s, c_s = 331.6 m/s, d = 2 m, ray leaving horizontally:
    // d' - d = 0.003 mm and tof' - tof = 9.1e-9 s (magnitude; the curved ray is the faster one).
    // Tolerance: 1 in the last printed digit (0.05e-9 s; 0.0005 mm).
    let ray = curved_ray_tof_horizontal(331.6, 1.0, 2.0);
    let atm = LinearAtmosphere {
        reference_m: Point3::origin(),
        reference_speed_m_per_s: 331.6,
        speed_gradient_per_s: 1.0,
    };
    let mic = Point3::new(ray.horizontal_m, 0.0, ray.vertical_m);
    let straight = straight_ray_tof(&atm, &Point3::origin(), &mic);
    let diff = ray.tof_s - straight;
    assert!(
        (diff.abs() - 9.1e-9).abs() < 0.05e-9,
        "tof' - tof = {diff:e}"
    );
    assert!(
        diff < 0.0,
        "Fermat: the refracted ray is the least-time path"
    );
    assert!(
        (ray.arc_length_m - 2.0 - 0.003e-3).abs() < 0.0005e-3,
        "d' - d = {:e}",
        ray.arc_length_m - 2.0
    );
    // Independent cross-check: the general hyperbolic closed form, any geometry.
    assert!((curved_ray_tof(&atm, &Point3::origin(), &mic) - ray.tof_s).abs() < 1e-15);
    assert!((curved_ray_length(&atm, &Point3::origin(), &mic) - ray.arc_length_m).abs() < 1e-12);
}

/// Error norm of (5.9) against the straight-ray truth (5.7) for the Fig. 5.8 bad case, with
/// (n_r, n_grad) fitted so that (5.9) is exact for both microphones seen from S_r.
fn fig_5_8_error(m1: Point3<f64>, m2: Point3<f64>) -> f64 {
    let s = Point3::origin();
    let sr = Point3::new(0.0, 0.0, 2.0);
    let atm = LinearAtmosphere {
        reference_m: sr,
        reference_speed_m_per_s: 343.0,
        speed_gradient_per_s: 1.0,
    };
    let mics = [m1, m2];
    let tr: Vec<f64> = mics
        .iter()
        .map(|m| straight_ray_tof(&atm, &sr, m))
        .collect();
    let model = InverseSpeedModel::fit(sr, &mics, &tr).unwrap();
    // exact at S_r by construction
    for (m, t) in mics.iter().zip(&tr) {
        assert!((inverse_velocity_tof(&model, &sr, m) - t).abs() < 1e-15);
    }
    mics.iter()
        .map(|m| (straight_ray_tof(&atm, &s, m) - inverse_velocity_tof(&model, &s, m)).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn fig_5_8_bad_case() {
    // thesis Sec. 5.2.2, Fig. 5.8: M1 at 3.5 m, M2 at 3.2 m, S_r 2 m above S, 343 m/s at S_r,
    // gradient 1/s; printed ||e|| = 4.1e-8 s (0.014 mm). The horizontal layout is not given.
    //
    // Layout A (ours, the plain reading): S at the origin, S_r = (0, 0, 2), microphones at
    // heights 3.5 m and 3.2 m above S, 1 m to either side: M1 = (1, 0, 3.5), M2 = (-1, 0, 3.2).
    // We get 2.73e-7 s (0.094 mm), 6.7x the thesis. Directly above S (vertical rays, where (5.7)
    // is exact) it is 2.61e-7 s; no layout with those heights gives less than ~2.6e-7 s,
    // because the error is the curvature of 1/c, n'' = 2 c_grad^2 / c^3, over the 2 m the
    // fit extrapolates. The thesis's figure is reproduced only if "3.5 m / 3.2 m" are ranges
    // from S with the rays about 9 deg above horizontal (layout B below).
    // Tolerances: 1 % (layout A: our own closed forms, cross-checked by Simpson quadrature
    // in the tof unit tests); 5 % for layout B (the thesis prints two digits).
    let a = fig_5_8_error(Point3::new(1.0, 0.0, 3.5), Point3::new(-1.0, 0.0, 3.2));
    assert!((a - 2.727e-7).abs() < 0.01 * 2.727e-7, "layout A: {a:e}");
    let vertical = fig_5_8_error(Point3::new(0.0, 0.0, 3.5), Point3::new(0.0, 0.0, 3.2));
    assert!(
        (vertical - 2.613e-7).abs() < 0.01 * 2.613e-7,
        "vertical: {vertical:e}"
    );
    // Independent check of the vertical case: there (5.7) is ln(c_M/c_S)/c_grad exactly and
    // (5.9) with the fitted n's is a closed form too; recompute the error norm by hand.
    {
        let (cr, zr) = (343.0, 2.0);
        let c = |z: f64| cr + (z - zr);
        let truth = |z0: f64, z1: f64| (c(z1) / c(z0)).ln();
        // fit: tof_i = d_i n_r + d_i (z_i - zr)/2 n_grad for the rays from S_r
        let (d1, d2) = (1.5, 1.2);
        let (t1, t2) = (truth(2.0, 3.5), truth(2.0, 3.2));
        let (a, b, cc, dd) = (d1, d1 * 1.5 / 2.0, d2, d2 * 1.2 / 2.0);
        let det = a * dd - b * cc;
        let (nr, ng) = ((dd * t1 - b * t2) / det, (a * t2 - cc * t1) / det);
        let model = |z: f64| z * (nr + 0.5 * (z + 0.0 - 2.0 * zr) * ng);
        let e1 = truth(0.0, 3.5) - model(3.5);
        let e2 = truth(0.0, 3.2) - model(3.2);
        let by_hand = (e1 * e1 + e2 * e2).sqrt();
        assert!(
            (by_hand - vertical).abs() < 1e-3 * vertical,
            "{by_hand:e} vs {vertical:e}"
        );
    }
    let el = 81.0f64.to_radians();
    let b = fig_5_8_error(
        Point3::new(3.5 * el.sin(), 0.0, 3.5 * el.cos()),
        Point3::new(-3.2 * el.sin(), 0.0, 3.2 * el.cos()),
    );
    assert!((b - 4.1e-8).abs() < 0.05 * 4.1e-8, "layout B: {b:e}");
    // Either way the conclusion of Sec. 5.2.2 holds: below the 0.1 mm accuracy of interest.
    assert!(a * 343.0 < 0.1e-3);
}

#[test]
fn quantization() {
    // thesis Sec. 4.3.2: 10 MHz 16-bit counters: 0.1 us resolution, +-0.05 us after the
    // half-period correction (the thesis subtracts half a clock period for its convention;
    // our truncating counter adds it: `Counter::time_of_reading_s`), ca. +-0.018 mm. The mm figure needs c ~ 360 m/s; at 20 C
    // (341 m/s) it is 0.0171 mm: tolerance 0.0015 mm covers the thesis's rounding.
    let counter = Counter::default();
    assert!((counter.tick_s() - 0.1e-6).abs() < 1e-18);
    assert!((counter.max_quantization_error_s() - 0.05e-6).abs() < 1e-18);
    assert!((counter.max_quantization_error_s() * 341.0 - 0.018e-3).abs() < 0.0015e-3);
    // The half-period correction makes the error symmetric: sweep true times over many ticks.
    let ch = RangingChannel::default();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..10_000 {
        let t = 3e-3 + k as f64 * 0.0123e-7;
        let e = ch.tof_without_prior(ch.simulate_reading(t, 0)) - t;
        lo = lo.min(e);
        hi = hi.max(e);
    }
    // within +-0.05 us (plus 1e-15 s of float rounding), and using nearly all of it
    assert!(
        lo >= -0.05e-6 - 1e-15 && hi <= 0.05e-6 + 1e-15,
        "{lo:e} {hi:e}"
    );
    assert!(lo < -0.049e-6 && hi > 0.049e-6);
    // "A 25 um resolution at a 2 m range ... ca. 13.5 MHz clock speed and a 17 bit counter":
    // c / 25 um = 13.6 MHz at 340 m/s; tolerance 0.3 MHz for the speed the thesis assumed.
    let need = Counter::required(25e-6, 2.0, 340.0).unwrap();
    assert!((need.clock_hz - 13.5e6).abs() < 0.3e6, "{}", need.clock_hz);
    assert_eq!(need.bits, 17);
    // The prototype's counter wraps after 6.55 ms, longer than the 5.8 ms flight over 2 m.
    assert!(counter.wrap_period_s() > 2.0 / 343.0);
}

#[test]
fn pulse_rate_limits() {
    // thesis Sec. 4.3.1: "ca. 170 Hz ... imposed by the 5.8 msec flight time ... (2 m)";
    // tolerance 2 Hz (the thesis rounds; 343/2 = 171.5 Hz).
    let f = max_unambiguous_pulse_rate_hz(2.0, 343.0).unwrap();
    assert!((f - 170.0).abs() < 2.0, "{f}");
    // With the range known within +-10 cm the thesis says 3.4 kHz = c / e; the ambiguity
    // argument (the 20 cm wide uncertainty interval must fit in one pulse period) gives
    // c / (2 e) = 1.7 kHz. We implement the latter; see `max_pulse_rate_with_prior_hz`.
    let g = max_pulse_rate_with_prior_hz(0.1, 343.0).unwrap();
    assert!((2.0 * g - 3430.0).abs() < 1.0, "{g}");
    // and the resolution works right up to that rate: prior off by 9.9 cm either way.
    let period = 1.0 / g;
    let truth = 4.1e-3;
    for prior_err_m in [-0.099, 0.099] {
        let arrival = truth - 2.0 * period; // an arrival attributed two pulses late
        let got = hardware::resolve_pulse_ambiguity(arrival, period, truth + prior_err_m / 343.0);
        assert!((got - truth).abs() < 1e-15);
    }
}

#[test]
fn carrier_slip_recovery_sec_4_3_3() {
    // thesis Sec. 4.3.3: slips of whole carrier periods are recovered exactly when the prior is
    // within +-T_c/2. Slips +-1..3, priors off by up to 0.49 T_c, HD = 0.1 us (Sec. 4.3.3's
    // estimate), counter wraparound included (TOFs near 6.5 ms). Exact: the recovered TOF
    // equals the quantized truth, |error| <= 0.05 us (Sec. 4.3.2) + rounding.
    let ch = RangingChannel {
        hardware_delay_s: 0.1e-6,
        ..RangingChannel::default()
    };
    let tc = ch.carrier_period_s;
    for &tof in &[1.234e-3, 5.8e-3, 6.53e-3] {
        for slip in [-3i64, -2, -1, 1, 2, 3] {
            for frac in [-0.49, -0.25, 0.0, 0.3, 0.49] {
                let reading = ch.simulate_reading(tof, slip);
                let r = ch.tof_with_prior(reading, tof + frac * tc).unwrap();
                assert_eq!(r.carrier_slips, slip, "tof {tof} slip {slip} prior {frac}");
                assert!(
                    (r.tof_s - tof).abs() <= 0.05e-6 + 1e-12,
                    "{} vs {tof}",
                    r.tof_s
                );
            }
        }
    }
    // A prior off by more than half a period picks the wrong period (the stated limit is sharp).
    let reading = ch.simulate_reading(2e-3, 1);
    let r = ch.tof_with_prior(reading, 2e-3 + 0.6 * tc).unwrap();
    assert_ne!(r.carrier_slips, 1);
}

#[test]
fn clean_routine_app_e() {
    // thesis App. E `clean()`: a stream of readings of a moving sender (up to 15 ticks per
    // sample) with random slips of +-1..3 periods is restored exactly.
    let mut f = hardware::CleanFilter::default();
    let mut truth = 30_000i64;
    let slips = [0, 0, 0, 1, 0, -2, 3, 0, -1, -3, 2, 0, 0, 1, -1];
    let motion = [0, 5, -7, 15, 3, -15, 8, 2, -4, 12, -9, 0, 15, -15, 6];
    for (s, dv) in slips.iter().zip(motion) {
        truth += dv;
        assert_eq!(f.clean(truth + s * 250), truth);
    }
}

#[test]
fn reverberation_bound_5_10() {
    // thesis Sec. 5.2.4, (5.10) read as in REPRODUCTION.md (lambda/2pi) atan(1/SNR),
    // lambda = 8.5 mm: 26 dB -> "about 67 um", 6 dB -> "0.62 mm", SNR = 1 -> "ca. 1 mm".
    // Tolerances: 1 um, 0.01 mm, 0.1 mm (the printed digits).
    let e26 = reverberation_error_m(snr_amplitude_from_db(26.0), WAVELENGTH_M).unwrap();
    assert!((e26 - 67e-6).abs() < 1e-6, "{e26:e}");
    let e6 = reverberation_error_m(snr_amplitude_from_db(6.0), WAVELENGTH_M).unwrap();
    // 0.629 mm: the thesis's 0.62 truncates; tolerance 0.01 mm.
    assert!((e6 - 0.62e-3).abs() < 0.01e-3, "{e6:e}");
    let e0 = reverberation_error_m(1.0, WAVELENGTH_M).unwrap();
    assert!((e0 - 1e-3).abs() < 0.1e-3, "{e0:e}");
    // As a time: the same bound over c = lambda f0.
    let t = reverberation_tof_error_s(1.0, CARRIER_FREQUENCY_HZ).unwrap();
    assert!((t * WAVELENGTH_M * CARRIER_FREQUENCY_HZ - e0).abs() < 1e-12);
    // Where 26 dB and 6 dB come from: Table 5.1 (30 cm, 90 deg) extrapolated to 2 m with the
    // signal falling as exp(-gamma d)/d. The 5th-crest column (42 dB at 20 Hz, 22 dB at 40 Hz)
    // gives 25.2 dB and 5.2 dB, the thesis's 26 and 6 dB; the 8th-crest column it names ("TOA
    // at the 8th period") would give 30.2 and 10.2 dB. So the printed numbers follow the
    // 5th-crest column. Tolerance 1 dB (the table is read from an oscilloscope in whole dB).
    let g = ultrapose_acoustics::transducer::DAMPING_NP_PER_M;
    let s20 = hardware::extrapolate_snr_db(42.0, 0.3, 2.0, g).unwrap();
    let s40 = hardware::extrapolate_snr_db(22.0, 0.3, 2.0, g).unwrap();
    assert!(
        (s20 - 26.0).abs() < 1.0 && (s40 - 6.0).abs() < 1.0,
        "{s20} {s40}"
    );
    assert!((hardware::extrapolate_snr_db(47.0, 0.3, 2.0, g).unwrap() - 26.0).abs() > 3.0);
}

#[test]
fn doppler_sec_5_2_5() {
    // thesis Sec. 5.2.5: TOA at the 5th period (k = 5; the printed "k=8" is a slip), 0.34 m/s
    // toward the microphone, no wind, c = 340 m/s: "5/1000-th of a period, ... 0.043 mm".
    // Tolerance 0.001 mm: (5 / 40 kHz) (0.34/340) 340 m/s = 0.0425 mm, printed rounded.
    let e = Vector3::x();
    let dt = doppler_tof_error_s(
        5.0,
        CARRIER_FREQUENCY_HZ,
        &(e * 0.34),
        &Vector3::zeros(),
        &e,
        340.0,
    )
    .unwrap();
    assert!(
        (dt.abs() * 340.0 - 0.043e-3).abs() < 0.001e-3,
        "{:e} m",
        dt * 340.0
    );
    assert!(
        (dt.abs() * CARRIER_FREQUENCY_HZ - 5e-3).abs() < 1e-12,
        "5/1000 of a period"
    );
    assert!(dt < 0.0, "approaching: the TOF reads short");
    // moving across the ray: no first-order Doppler
    let dt0 = doppler_tof_error_s(
        5.0,
        CARRIER_FREQUENCY_HZ,
        &(Vector3::y() * 0.34),
        &Vector3::zeros(),
        &e,
        340.0,
    )
    .unwrap();
    assert_eq!(dt0, 0.0);
}

#[test]
fn misalignment_shift_sec_4_4_2() {
    // thesis Sec. 4.4.2, Fig. 4.4: G at d = 20 cm varies by 0.037 mm over 0..90 deg for the
    // 7 mm disk, by 0.2 mm for a 10 mm disk; negative (a delay) on the axis, rising with the
    // angle and becoming positive; much smaller at 2 m.
    //
    // Our uniform-piston Rayleigh integral with damping gives 0.0268 mm (7 mm) and 0.163 mm
    // (10 mm): 28 % and 19 % below the printed values, with the same shape. The thesis does not
    // give its integral ("[34, page 549]"), its wavelength to more than two digits or its
    // disk model beyond "uniform"; G is very sensitive to the diameter (a 8 mm disk would
    // give 0.039 mm). We report our numbers and assert them, with the thesis's as a
    // factor-1.5 band. Quadrature: checked against the on-axis closed form in the unit tests,
    // and here by refinement (48 vs 96 radial nodes agree to 1e-9 m).
    let seven = DiskTransducer::with_diameter(7e-3);
    let v7 = seven
        .misalignment_variation_m(0.2, 90f64.to_radians(), 18)
        .unwrap();
    assert!((v7 - 0.0268e-3).abs() < 0.0005e-3, "7 mm: {v7:e}");
    assert!(v7 > 0.037e-3 / 1.5 && v7 < 0.037e-3 * 1.5);
    let fine = DiskTransducer {
        radial_nodes: 96,
        ..seven
    };
    assert!(
        (fine
            .misalignment_variation_m(0.2, 90f64.to_radians(), 18)
            .unwrap()
            - v7)
            .abs()
            < 1e-9
    );
    let g0 = seven.misalignment_shift_m(0.2, 0.0).unwrap();
    let g90 = seven.misalignment_shift_m(0.2, 90f64.to_radians()).unwrap();
    assert!(g0 < 0.0 && g90 > 0.0, "{g0:e} {g90:e}");
    let v7_far = seven
        .misalignment_variation_m(2.0, 90f64.to_radians(), 18)
        .unwrap();
    assert!(v7_far < v7 / 5.0, "smaller at 2 m: {v7_far:e}");
    // The same model's radiation pattern: at 90 deg the uniform piston is only 8.7 dB down (0.3 m)
    // (far field 2 J1(ka)/ka, ka = 2.59), while Sec. 5.2.4 / Table 5.1 measured about 14 dB
    // for the real transducer: it is more directive than a uniform piston of 7 mm, one
    // plausible reason why the thesis's numerical G (whose model it does not spell out)
    // differs from ours. Tolerance 0.3 dB on our 8.7 dB.
    let level = seven.relative_level_db(0.3, 90f64.to_radians()).unwrap();
    assert!((level + 8.7).abs() < 0.3, "{level}");
    eprintln!(
        "7 mm piston at 0.3 m, 90 deg: {level:.2} dB; G variation (7 mm, 20 cm) {:.4} mm",
        v7 * 1e3
    );
    let ten = DiskTransducer::with_diameter(10e-3);
    let v10 = ten
        .misalignment_variation_m(0.2, 90f64.to_radians(), 18)
        .unwrap();
    assert!((v10 - 0.163e-3).abs() < 0.003e-3, "10 mm: {v10:e}");
    eprintln!("G variation (10 mm, 20 cm) {:.4} mm", v10 * 1e3);
    assert!(v10 > 0.2e-3 / 1.5 && v10 < 0.2e-3 * 1.5);
}
