//! The Whittle fit of the time model (`identify::fit_time_model`, the time part of
//! `identify`): recovery at fixed seeds within the spread its Fisher information reports,
//! which is the Cramér-Rao bound of an independent computation; agreement with an
//! independent implementation; what one channel at 2 Hz cannot identify and the Fig. 6.6
//! layout can; white records; outliers, trends, short, drifting and degenerate recordings.
//!
//! Truth everywhere: the thesis's 3rd-order model (Sec. 6.2.1: poles -0.03 ± j0.031 Hz and
//! -0.73 Hz, zeros -0.081 Hz and -1.5 Hz) with the NC1 noise set of Table 8.3 (0.29 us at
//! 1 m, white 0.02 us + 0.02 us/m: 0.95 % of a 1 m ray's variance).

use nalgebra::{DMatrix, Point3};
use ultrapose_turbulence::TurbulenceError;
use ultrapose_turbulence::identify::*;
use ultrapose_turbulence::realize::NoiseSet;
use ultrapose_turbulence::space::Ray;

fn one_ray() -> Vec<Ray> {
    vec![Ray::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0))]
}

/// The longitudinal experiment of Fig. 6.6 (Sec. 6.2.2): four microphones in a row 40 cm
/// apart, S1 30 cm and S2 65 cm from M1, all on one line: 8 channels.
fn fig_6_6_rays() -> Vec<Ray> {
    let mics: Vec<Point3<f64>> = (0..4)
        .map(|i| Point3::new(0.4 * i as f64, 0.0, 0.0))
        .collect();
    let senders = [Point3::new(-0.3, 0.0, 0.0), Point3::new(-0.65, 0.0, 0.0)];
    senders
        .iter()
        .flat_map(|s| mics.iter().map(move |m| Ray::new(*s, *m)))
        .collect()
}

fn record(rays: &[Ray], n: usize, t: f64, seed: u64) -> Recording {
    let set = NoiseSet::NC1;
    synthetic_recording(
        &set.realization_config().unwrap(),
        &set.white_noise().unwrap(),
        rays,
        n,
        t,
        seed,
    )
    .unwrap()
}

/// ln of the true (ω_n, ζ) of the pair, |real pole|, |slow zero|, |fast zero|, Hz.
fn truth() -> [f64; 5] {
    let wn = (0.03f64.powi(2) + 0.031f64.powi(2)).sqrt();
    [
        wn.ln(),
        (0.03 / wn).ln(),
        0.73f64.ln(),
        0.081f64.ln(),
        1.5f64.ln(),
    ]
}

/// (estimate - truth, reported standard deviation) of the five ln-parameters of an
/// order-3 fit, zeros sorted slow first.
fn ln_errors(fit: &TimeFit) -> [(f64, f64); 5] {
    let th = &fit.parameters;
    let cov = &fit.parameter_covariance;
    let (z1, z2) = if th[3] <= th[4] { (3, 4) } else { (4, 3) };
    let idx = [0, 1, 2, z1, z2];
    let t = truth();
    std::array::from_fn(|i| (th[idx[i]] - t[i], cov[(idx[i], idx[i])].sqrt()))
}

/// White noise of STD `sd` s on a TOF offset, `m` channels, from a fixed LCG (Box-Muller).
fn white_samples(n: usize, m: usize, sd: f64, seed: u64) -> DMatrix<f64> {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut u = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    DMatrix::from_fn(n, m, |_, _| {
        let (a, b) = (u(), u());
        2.9e-3 + sd * (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    })
}

#[test]
fn fit_agrees_with_an_independent_whittle_fit() {
    // Reference: the auditor's Whittle fit of the same samples (Python/scipy, Nelder-Mead
    // then BFGS on the unpooled periodogram at every Fourier frequency, the sampled
    // spectrum by its own residue formula: `python3 py/wfit.py rec.bin T` of the audit
    // scratch directory, on the samples below written as little-endian f64). Ours pools the
    // high bins (blocks 2 % wide) and stops at its own tolerance: the ln-roots agree within
    // a tenth of their reported spread (measured: 0.7 % on the fast zero at 10 Hz, below
    // 0.3 % elsewhere).
    let cases: [(f64, usize, [f64; 5]); 2] = [
        (0.1, 6000, [-0.03092, 0.02954, -0.93393, -0.0767, -3.4913]),
        (0.02, 30000, [-0.0193, 0.03445, -0.84831, -0.0585, -1.8099]),
    ];
    for (t, n, py) in cases {
        let rec = record(&one_ray(), n, t, 7);
        let fit = fit_time_model(&rec.samples, t, 3, 2).unwrap();
        let wn = (py[0] * py[0] + py[1] * py[1]).sqrt();
        let want = [
            wn.ln(),
            (-py[0] / wn).ln(),
            (-py[2]).ln(),
            (-py[3]).ln(),
            (-py[4]).ln(),
        ];
        let t0 = truth();
        for (i, (e, sd)) in ln_errors(&fit).iter().enumerate() {
            let got = e + t0[i];
            assert!(
                (got - want[i]).abs() < 0.1 * sd,
                "T {t}: parameter {i}: {got} vs {} (sd {sd})",
                want[i]
            );
        }
    }
}

#[test]
fn ten_hz_hour_recovers_the_roots_within_their_fisher_spread() {
    // 1 h at 10 Hz, one 1 m ray, seeds 200..211. The reported spread (Fisher information
    // at the estimate) is the Cramér-Rao bound: its median is within 25 % of the bound the
    // auditor computed independently at the truth (py/crb.py: ln-sd 0.075, 0.099, 0.171,
    // 0.201, 0.262 for ω_n, ζ, real pole, slow and fast zero), and the RMS error over the
    // seeds is within 0.55..1.6 of it (12 seeds estimate an RMS to about 20 %; measured on
    // 30 seeds 0.75..1.0). No error beyond 3.5 spreads (60 draws).
    let crb = [0.0747, 0.0994, 0.171, 0.201, 0.262];
    let mut errs = vec![Vec::new(); 5];
    let mut sds = vec![Vec::new(); 5];
    for seed in 200..212 {
        let rec = record(&one_ray(), 36_000, 0.1, seed);
        let fit = fit_time_model(&rec.samples, 0.1, 3, 2).unwrap();
        assert!(fit.correlated);
        for (i, (e, sd)) in ln_errors(&fit).iter().enumerate() {
            assert!(
                e.abs() < 3.5 * sd,
                "seed {seed} parameter {i}: {e} vs sd {sd}"
            );
            errs[i].push(*e);
            sds[i].push(*sd);
        }
        assert!(fit.poles.iter().chain(&fit.zeros).all(|r| r.identified));
    }
    for i in 0..5 {
        let rms = (errs[i].iter().map(|e| e * e).sum::<f64>() / 12.0).sqrt();
        let mut s = sds[i].clone();
        s.sort_by(f64::total_cmp);
        let median = s[6];
        eprintln!(
            "parameter {i}: rms error {rms:.3}, median spread {median:.3}, CRB {}",
            crb[i]
        );
        assert!((median / crb[i] - 1.0).abs() < 0.25, "parameter {i}");
        assert!(
            rms > 0.55 * median && rms < 1.6 * median,
            "parameter {i}: rms {rms} vs {median}"
        );
    }
}

#[test]
fn fifty_hz_hour_is_fitted_and_every_root_identified() {
    // 180 000 samples (the record that took the band fit 537 s when it drifted and 10-22 s
    // when not; this fit: about 0.2 s, `benches/turbulence.rs`). CRB at the truth (py/crb.py):
    // 0.070, 0.098, 0.082, 0.183, 0.076; the reported spreads within 30 % of it, the errors
    // within 3.5 spreads.
    let crb = [0.0699, 0.0977, 0.0816, 0.183, 0.0763];
    for seed in [300, 301] {
        let rec = record(&one_ray(), 180_000, 0.02, seed);
        let id = identify(&rec, &IdentifyOptions::default()).unwrap();
        for (i, (e, sd)) in ln_errors(&id.time_fit).iter().enumerate() {
            assert!(e.abs() < 3.5 * sd, "seed {seed} parameter {i}: {e} vs {sd}");
            assert!(
                (sd / crb[i] - 1.0).abs() < 0.3,
                "seed {seed} parameter {i}: sd {sd}"
            );
        }
        assert!((id.std_at_1m_s / 0.29e-6 - 1.0).abs() < 4.0 * id.std_relative_standard_error);
        // White floor: 0.95 % of the variance, known to a few percent at 50 Hz.
        assert!((id.white_variance_fraction / 0.0095 - 1.0).abs() < 0.15);
    }
}

#[test]
fn two_hz_single_channel_does_not_identify_the_fast_zero() {
    // At 2 Hz the fast zero (-1.5 Hz) lies beyond the 1 Hz Nyquist frequency and trades
    // with the real pole and the white floor (CRB of its ln 30 for 1 h, py/crb.py): it is
    // reported not identified for every seed; the pair is (CRB 0.10, 0.11), and the pair,
    // the real pole and the slow zero lie within 3.5 of their reported spreads of the truth
    // (the slow zero's spread is 0.2..0.4 for most seeds, 4.4 for seed 103, whose fit trades
    // it with the real pole).
    for seed in 100..108 {
        let rec = record(&one_ray(), 7200, 0.5, seed);
        let fit = fit_time_model(&rec.samples, 0.5, 3, 2).unwrap();
        let fast = fit
            .zeros
            .iter()
            .max_by(|a, b| a.root_hz.norm().total_cmp(&b.root_hz.norm()))
            .unwrap();
        assert!(
            !fast.identified && fast.ln_modulus_sd > IDENTIFIED_LN_SD,
            "seed {seed}: {fast:?}"
        );
        let e = ln_errors(&fit);
        for (i, (err, sd)) in e.iter().enumerate().take(4) {
            assert!(err.abs() < 3.5 * sd, "seed {seed} {i}: {err} vs {sd}");
        }
        assert!(e[0].1 < 0.3 && e[1].1 < 0.3, "seed {seed}: {e:?}");
        assert!(
            fit.poles
                .iter()
                .filter(|p| p.root_hz.im != 0.0)
                .all(|p| p.identified)
        );
    }
}

#[test]
fn fig_6_6_layout_identifies_the_fast_zero_at_2_hz() {
    // The collinear layout: three double differences of the eight channels cancel the
    // turbulence and are white, which pins the white levels; the joint likelihood of the
    // cross-spectra then identifies the fast zero at 4000 s (CRB of its ln 0.55 with a
    // common white scale, py/crb_multi.py; ours frees each channel's level). Seeds
    // 100..107: identified for all eight (measured spreads 0.20..0.62; at least six
    // asserted), errors within 3.5 spreads; the channel average leaves it unidentified for
    // seven of the eight (measured). White levels: each channel's white STD within 15 %
    // of the truth, 0.02 us + 0.02 us/m added in quadrature.
    let rays = fig_6_6_rays();
    let white = NoiseSet::NC1.white_noise().unwrap();
    let mut identified = 0;
    for seed in 100..108 {
        let rec = record(&rays, 8000, 0.5, seed);
        let id = identify(&rec, &IdentifyOptions::default()).unwrap();
        let fit = &id.time_fit;
        assert_eq!(fit.method, TimeFitMethod::Joint);
        let e = ln_errors(fit);
        if e[4].1 <= IDENTIFIED_LN_SD {
            identified += 1;
        }
        for (i, (err, sd)) in e.iter().enumerate() {
            assert!(
                err.abs() < 3.5 * sd,
                "seed {seed} parameter {i}: {err} vs {sd}"
            );
        }
        for (ray, w) in rays.iter().zip(&fit.channel_white_std) {
            let want = white.std_s(ray.length_m());
            assert!((w / want - 1.0).abs() < 0.15, "seed {seed}: {w} vs {want}");
        }
    }
    assert!(
        identified >= 6,
        "fast zero identified for {identified} of 8"
    );
}

#[test]
fn white_records_have_no_correlated_component() {
    // White noise only (0.3 us) at 2 Hz and 50 Hz, one and eight channels: the likelihood
    // ratio against white noise stays below the threshold (measured on 400 white records of
    // 256..30 000 samples: at most 22.9; WHITENESS_THRESHOLD = 30), the warning says so and
    // no other diagnostic of the (meaningless) roots is raised; the STD is the whole one.
    for (t, n, m, seed) in [
        (0.5, 256, 1, 1),
        (0.5, 7200, 1, 2),
        (0.02, 180_000, 1, 3),
        (0.5, 4000, 8, 4),
    ] {
        let rays = if m == 1 { one_ray() } else { fig_6_6_rays() };
        let rec = Recording {
            sample_period_s: t,
            rays,
            samples: white_samples(n, m, 0.3e-6, seed),
        };
        let id = identify(&rec, &IdentifyOptions::default()).unwrap();
        let lr = id.time_fit.likelihood_ratio_vs_white;
        assert!(
            !id.time_fit.correlated && lr < WHITENESS_THRESHOLD,
            "{t} {n}: {lr}"
        );
        assert!(
            id.warnings
                .iter()
                .any(|w| matches!(w, IdentifyWarning::NoCorrelatedComponent { .. }))
        );
        assert!(!id.warnings.iter().any(|w| matches!(
            w,
            IdentifyWarning::PoleBeyondNyquist { .. } | IdentifyWarning::NearlyCancelling { .. }
        )));
        if m == 1 {
            assert!(
                (id.std_at_1m_s / 0.3e-6 - 1.0).abs() < 0.1,
                "{}",
                id.std_at_1m_s
            );
        }
    }
    // The thesis model at the shortest accepted length is far above the threshold.
    let rec = record(&one_ray(), 256, 0.5, 5);
    let id = identify(&rec, &IdentifyOptions::default()).unwrap();
    assert!(id.time_fit.likelihood_ratio_vs_white > 10.0 * WHITENESS_THRESHOLD);
}

#[test]
fn carrier_slips_and_spikes_are_counted_and_repaired() {
    // The audit's case: five +25 us carrier slips (single samples) in 7200 samples at 2 Hz,
    // plus a lasting slip of -1 period over 300 samples and three 3 us spikes. Repaired, the
    // fit equals the clean one (the slips exactly; the spikes interpolated); kept, the STD
    // is inflated 2.5x (audit: 0.72 vs 0.29 us); refused, an error naming the fraction.
    let clean = record(&one_ray(), 7200, 0.5, 11);
    let mut dirty = clean.clone();
    for k in [500, 1800, 3001, 4444, 6000] {
        dirty.samples[(k, 0)] += 25e-6;
    }
    for k in 5000..5300 {
        dirty.samples[(k, 0)] -= 25e-6;
    }
    for k in [1000, 2500, 7000] {
        dirty.samples[(k, 0)] += 3e-6;
    }
    let opts = IdentifyOptions::default();
    let a = identify(&clean, &opts).unwrap();
    let b = identify(&dirty, &opts).unwrap();
    let c = &b.screening.channels[0];
    assert_eq!((c.slip_samples, c.slip_events, c.spikes), (305, 6, 3));
    assert!(b.warnings.contains(&IdentifyWarning::Outliers {
        channel: 0,
        slip_samples: 305,
        spikes: 3,
        repaired: true,
    }));
    assert_eq!(
        a.screening.channels[0].slip_samples + a.screening.channels[0].spikes,
        0
    );
    assert!((b.std_at_1m_s / a.std_at_1m_s - 1.0).abs() < 0.01);
    for (x, y) in b
        .time_fit
        .parameters
        .iter()
        .zip(&a.time_fit.parameters)
        .take(4)
    {
        assert!((x - y).abs() < 0.05, "{x} vs {y}");
    }
    let kept = identify(
        &dirty,
        &IdentifyOptions {
            outliers: OutlierPolicy::Keep,
            ..opts
        },
    )
    .unwrap();
    assert!(kept.std_at_1m_s > 2.0 * a.std_at_1m_s);
    assert!(matches!(
        identify(
            &dirty,
            &IdentifyOptions {
                outliers: OutlierPolicy::Refuse,
                ..opts
            }
        ),
        Err(TurbulenceError::OutOfRange { .. })
    ));
    // More than 1 % of the samples slipped: refused even by Repair.
    let mut bad = clean.clone();
    for k in (0..7200).step_by(50) {
        bad.samples[(k, 0)] += 25e-6;
    }
    assert!(matches!(
        identify(&bad, &opts),
        Err(TurbulenceError::OutOfRange { value, .. }) if (value - 0.02).abs() < 1e-9
    ));
}

#[test]
fn a_drift_is_removed_by_default_and_reported_otherwise() {
    // 1 us per hour of drift (about 0.2 K on 1 m) carries half of a 0.29 us channel's
    // variance (audit: STD 0.43 vs 0.29 us). Detrended (default), the STD is the clean
    // one within 2 %; without detrending the screening reports the line and warns.
    let clean = record(&one_ray(), 7200, 0.5, 12);
    let mut drift = clean.clone();
    for k in 0..7200 {
        drift.samples[(k, 0)] += 1e-6 * k as f64 / 7200.0;
    }
    let opts = IdentifyOptions::default();
    let a = identify(&clean, &opts).unwrap();
    let b = identify(&drift, &opts).unwrap();
    assert!((b.std_at_1m_s / a.std_at_1m_s - 1.0).abs() < 0.02);
    let c = &b.screening.channels[0];
    assert!(
        (c.trend_s_per_s * 3600.0 / 1e-6 - 1.0).abs() < 0.3,
        "{}",
        c.trend_s_per_s
    );
    assert!(c.trend_variance_fraction > 0.3);
    // Kept, the drift reads as a pole slower than the recording: refused, the error naming
    // the drift (measured for this seed), or fitted with an inflated STD and a warning.
    match identify(
        &drift,
        &IdentifyOptions {
            detrend: false,
            ..opts
        },
    ) {
        Ok(kept) => {
            assert!(kept.std_at_1m_s > 1.3 * a.std_at_1m_s);
            assert!(kept.warnings.iter().any(|w| matches!(
                w,
                IdentifyWarning::Trend { channel: 0, variance_fraction } if *variance_fraction > 0.3
            )));
        }
        Err(e) => assert!(
            matches!(e, TurbulenceError::RecordingTooShort { what, .. } if what.contains("drift")),
            "{e}"
        ),
    }
}

#[test]
fn degenerate_short_and_drifting_recordings() {
    let opts = IdentifyOptions::default();
    // A constant channel (a TOF offset only: its mean removal leaves rounding) and a
    // non-finite one are degenerate, named by index.
    let mut rec = record(&fig_6_6_rays(), 1000, 0.5, 13);
    for k in 0..1000 {
        rec.samples[(k, 2)] = 1.0 / 343.0;
    }
    assert_eq!(
        identify(&rec, &opts).unwrap_err(),
        TurbulenceError::DegenerateChannel { channel: 2 }
    );
    rec.samples[(10, 2)] = f64::NAN;
    assert_eq!(
        identify(&rec, &opts).unwrap_err(),
        TurbulenceError::DegenerateChannel { channel: 2 }
    );
    // 5 s at 50 Hz (256 samples; audit: STD 80 % low): flagged, either as a spectrum still
    // rising at the lowest frequencies or as a time constant too long for the recording.
    for seed in [1, 2, 3] {
        let rec = record(&one_ray(), 256, 0.02, seed);
        match identify(&rec, &opts) {
            Ok(id) => assert!(
                id.warnings.iter().any(|w| matches!(
                    w,
                    IdentifyWarning::LowFrequenciesUnresolved { .. }
                        | IdentifyWarning::ShortRecord { .. }
                )),
                "seed {seed}: {:?}",
                id.warnings
            ),
            Err(e) => assert!(
                matches!(e, TurbulenceError::RecordingTooShort { .. }),
                "{e}"
            ),
        }
    }
    // A random walk (not stationary) at 50 Hz for 10 min: refused (a time constant beyond
    // half the recording) or, detrended, flagged as still rising at the lowest
    // frequencies (measured: ratio 10, slowest pole 56 s).
    let mut walk = white_samples(30_000, 1, 1e-8, 14);
    for k in 1..30_000 {
        let prev = walk[(k - 1, 0)];
        walk[(k, 0)] += prev - 2.9e-3;
    }
    let rec = Recording {
        sample_period_s: 0.02,
        rays: one_ray(),
        samples: walk,
    };
    match identify(&rec, &opts) {
        Ok(id) => assert!(
            id.warnings
                .iter()
                .any(|w| matches!(w, IdentifyWarning::LowFrequenciesUnresolved { .. })),
            "{:?}",
            id.warnings
        ),
        Err(e) => assert!(
            matches!(e, TurbulenceError::RecordingTooShort { .. }),
            "{e}"
        ),
    }
}

#[test]
fn one_channel_leaves_the_correlation_distance_undetermined() {
    // One ray cannot constrain D (the misfit is zero for every D): reported undetermined,
    // the STD at 1 m computed with Table 8.3's D1 = 0.6 m (exact for a 1 m ray).
    let rec = record(&one_ray(), 2000, 0.5, 15);
    let id = identify(&rec, &IdentifyOptions::default()).unwrap();
    assert!(!id.correlation_distance_determined);
    assert_eq!(id.correlation_distance_m, 0.6);
    assert!(
        id.warnings
            .contains(&IdentifyWarning::CorrelationDistanceUndetermined { assumed_m: 0.6 })
    );
    assert_eq!(id.time_fit.method, TimeFitMethod::ChannelAverage);
    let fig = identify(
        &record(&fig_6_6_rays(), 2000, 0.5, 15),
        &IdentifyOptions::default(),
    )
    .unwrap();
    assert!(fig.correlation_distance_determined);
}
