//! Identification recovers the parameters of synthetic recordings made with known ones.

use nalgebra::Point3;
use ultrapose_turbulence::identify::*;
use ultrapose_turbulence::realize::NoiseSet;
use ultrapose_turbulence::space::Ray;

/// The longitudinal experiment of Fig. 6.6 (Sec. 6.2.2): four microphones in a row 40 cm
/// apart, S1 30 cm and S2 65 cm from M1, all on one line: 8 channels, sampled at 2 Hz.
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

struct Errors {
    std: f64,
    d: f64,
    tau: f64,
    /// The fitted real pole, Hz (truth -0.73 Hz).
    real_pole_hz: f64,
    /// The fitted zeros, Hz, slowest first (truth -0.081 and -1.5 Hz).
    zeros_hz: Vec<f64>,
}

fn run(n: usize, seed: u64) -> Errors {
    // Truth: Table 8.3 NC1 (0.29 us at 1 m, D1 = 600 mm, white 0.02 us + 0.02 us/m) with the
    // thesis's 3rd-order time model (Sec. 6.2.1).
    let set = NoiseSet::NC1;
    let cfg = set.realization_config().unwrap();
    let white = set.white_noise().unwrap();
    let rec = synthetic_recording(&cfg, &white, &fig_6_6_rays(), n, 0.5, 1000 + seed).unwrap();
    let id = identify(&rec, &IdentifyOptions::default()).unwrap();
    let true_tau = cfg.time().principal_time_constant_s();
    let mut zeros_hz: Vec<f64> = id.time_model.zeros_hz().iter().map(|z| z.re).collect();
    zeros_hz.sort_by(|a, b| b.total_cmp(a));
    let e = Errors {
        std: id.std_at_1m_s / set.turbulence_std_at_1m_s - 1.0,
        d: id.correlation_distance_m / set.correlation_distance_m - 1.0,
        tau: id.dominant_time_constant_s / true_tau - 1.0,
        real_pole_hz: id
            .time_model
            .poles_hz()
            .iter()
            .find(|p| p.im == 0.0)
            .expect("3 poles: one is real")
            .re,
        zeros_hz,
    };
    eprintln!(
        "{} s, seed {seed}: STD {:+.3} (se {:.3}), D {:+.3} ({:.2}..{:.2} m), tau {:+.3} ({:.2} s), real pole {:.3} Hz, zeros {:.3?} Hz, white fraction {:.4}, spectrum fit {:.2} dB, space rms {:.3}",
        n / 2,
        e.std,
        id.std_relative_standard_error,
        e.d,
        id.correlation_distance_range_m.0,
        id.correlation_distance_range_m.1,
        e.tau,
        id.dominant_time_constant_s,
        e.real_pole_hz,
        e.zeros_hz,
        id.white_variance_fraction,
        id.spectrum_fit_rms_db,
        id.space_fit_rms
    );
    e
}

#[test]
fn long_recording_recovers_all_three_parameters() {
    // Acceptance: STD within 10 %, correlation distance within 20 %, dominant time constant
    // within 20 %. At 16 000 s (4.4 h at 2 Hz), seeds 1000..1039 measured: STD and D for
    // every seed (at most 5.6 % and 13 %), the time constant 4.66..5.56 s (mean 5.24 s, sd
    // 0.19 s; truth 5.31 s) for all 40 (the band fit before the Whittle likelihood: 39 of
    // 40, sd 0.63 s, seed 1004 at -35 %). So: all six here, the time constant within 15 %.
    for seed in 0..6 {
        let e = run(32_000, seed);
        assert!(e.std.abs() < 0.10 && e.d.abs() < 0.20, "seed {seed}");
        assert!(e.tau.abs() < 0.15, "seed {seed}: tau {:+.3}", e.tau);
    }
}

#[test]
fn very_long_recordings_pin_down_the_time_constant_the_real_pole_and_the_zeros() {
    // 64 000 s (128 000 samples at 2 Hz), seeds 1000..1015 measured: time constant
    // 5.18..5.44 s (sd 0.07 s of 5.31 s), real pole -0.66..-0.88 Hz (sd 0.06 Hz; truth
    // -0.73 Hz), slow zero -0.077..-0.084 Hz (truth -0.081 Hz), fast zero -1.28..-2.17 Hz
    // (truth -1.5 Hz, above the 1 Hz Nyquist frequency: the joint likelihood of the eight
    // channels identifies it through the white-only double differences of this collinear
    // layout). The band fit before the Whittle likelihood had a time-constant sd of 0.20 s,
    // the real pole sd 0.19 Hz and could not place the fast zero at all (-0.5 Hz to beyond
    // -1e4 Hz). Tolerances: 5 %, 30 %, 10 % and a factor 2 (about 3 measured sd each).
    for seed in 0..4 {
        let e = run(128_000, seed);
        assert!(e.tau.abs() < 0.05, "seed {seed}: tau {:+.3}", e.tau);
        assert!(
            (e.real_pole_hz / -0.73 - 1.0).abs() < 0.30,
            "seed {seed}: real pole {} Hz",
            e.real_pole_hz
        );
        assert!(
            (e.zeros_hz[0] / -0.081 - 1.0).abs() < 0.10,
            "seed {seed}: zeros {:?} Hz",
            e.zeros_hz
        );
        assert!(
            (e.zeros_hz[1] / -1.5).ln().abs() < 2f64.ln(),
            "seed {seed}: zeros {:?} Hz",
            e.zeros_hz
        );
    }
}

/// The expected Welch-free spectrum of the normalized, channel-averaged Fig. 6.6 recording
/// under NC1 at 2 Hz: mean over channels of (v_t S(f) + v_w T) / (v_t + v_w), with v_t the
/// turbulence variance of the ray (6.10), v_w its white variance and S the unit sampled
/// spectrum of the thesis time model. Also returns the mean white fraction of the variance.
fn expected_normalized_spectrum(freqs: &[f64]) -> (Vec<f64>, f64) {
    let set = NoiseSet::NC1;
    let cfg = set.realization_config().unwrap();
    let white = set.white_noise().unwrap();
    let space = set.space_model().unwrap();
    let t = 0.5;
    let rays = fig_6_6_rays();
    let fractions: Vec<(f64, f64)> = rays
        .iter()
        .map(|r| {
            let vt = space.covariance_s2(r, r);
            let vw = white.std_s(r.length_m()).powi(2);
            (vt / (vt + vw), vw / (vt + vw))
        })
        .collect();
    let psd = freqs
        .iter()
        .map(|&f| {
            fractions
                .iter()
                .map(|(a, b)| a * cfg.time().sampled_psd(f, t) + b * t)
                .sum::<f64>()
                / rays.len() as f64
        })
        .collect();
    let white_fraction = fractions.iter().map(|(_, b)| b).sum::<f64>() / rays.len() as f64;
    (psd, white_fraction)
}

#[test]
fn white_floor_makes_the_spectrum_fit_exact_on_the_expected_spectrum() {
    // With infinitely long data (the expected spectrum on the 48 frequencies of a 4000 s
    // recording), the fit without a white term is biased by the NC1 white floor (receiver
    // background + reverberation, 1.4 % of the variance): its real pole and fast zero go to
    // -9.6 Hz and -5.4 Hz to lift the high-frequency end (measured), and the time constant
    // comes out 2 % short. With the floor the thesis model comes back, and the white level.
    let fmin = 2.0 / 256.0;
    let freqs: Vec<f64> = (0..48)
        .map(|i| fmin * (0.9f64 / fmin).powf(i as f64 / 47.0))
        .collect();
    let (psd, white_fraction) = expected_normalized_spectrum(&freqs);
    let truth = NoiseSet::NC1.realization_config().unwrap().time().clone();
    let real = |m: &ultrapose_turbulence::time::GaussMarkov| {
        m.poles_hz().iter().find(|p| p.im == 0.0).unwrap().re
    };
    let plain = fit_spectrum(&freqs, &psd, 3, 2, Some(0.5)).unwrap();
    eprintln!(
        "no floor: poles {:?}, zeros {:?}",
        plain.model.poles_hz(),
        plain.model.zeros_hz()
    );
    assert!(real(&plain.model) < -3.0, "{}", real(&plain.model));
    let floor = fit_spectrum_with_white_floor(&freqs, &psd, None, 3, 2, 0.5).unwrap();
    eprintln!(
        "floor: poles {:?}, zeros {:?}, white/model variance {:.5} (truth {:.5}), rms {:.1e} dB",
        floor.model.poles_hz(),
        floor.model.zeros_hz(),
        floor.white_to_model_variance,
        white_fraction / (1.0 - white_fraction),
        floor.rms_error_db
    );
    let mut got: Vec<_> = floor.model.poles_hz().to_vec();
    got.extend_from_slice(floor.model.zeros_hz());
    let mut want: Vec<_> = truth.poles_hz().to_vec();
    want.extend_from_slice(truth.zeros_hz());
    let key = |c: &nalgebra::Complex<f64>| (c.re, c.im);
    got.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
    want.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
    for (g, w) in got.iter().zip(&want) {
        // Measured: equal to 1e-12 relative (the misfit reaches rounding); 1e-4 leaves room
        // for a different optimizer path on another platform.
        assert!((g - w).norm() < 1e-4 * w.norm(), "{g} vs {w}");
    }
    let q = white_fraction / (1.0 - white_fraction);
    assert!((floor.white_to_model_variance / q - 1.0).abs() < 1e-3);
    assert!(
        (floor.model.principal_time_constant_s() / truth.principal_time_constant_s() - 1.0).abs()
            < 1e-3
    );
}

#[test]
fn log_band_spectrum_averages_the_direct_welch_estimate_over_its_bins() {
    // Independent check of the FFT path against the direct sums of welch_psd_normalized:
    // 1-bin bands equal it at the bin frequency, wide bands equal the mean over their bins,
    // at the bins' arithmetic mean frequency.
    let set = NoiseSet::NC1;
    let rec = synthetic_recording(
        &set.realization_config().unwrap(),
        &set.white_noise().unwrap(),
        &fig_6_6_rays(),
        2048,
        0.5,
        99,
    )
    .unwrap();
    let (l, t) = (256usize, 0.5);
    let df = 1.0 / (l as f64 * t);
    let bands = welch_psd_log_bands(&rec.samples, t, l, 2.0 * df, 0.9, 20);
    // The bands tile [2 df / sqrt(r), 0.9 sqrt(r)): bins 2.. up to 0.9 Hz (+ half a band),
    // each in exactly one band, in order; some low bands are empty and left out.
    assert!(bands.bins.contains(&1) && bands.bins.iter().any(|&m| m > 5));
    assert!(bands.freqs_hz.len() < 20);
    let mut k = 2usize;
    for ((f, p), m) in bands.freqs_hz.iter().zip(&bands.psd).zip(&bands.bins) {
        let fs: Vec<f64> = (k..k + m).map(|i| i as f64 * df).collect();
        let direct = welch_psd_normalized(&rec.samples, t, l, &fs);
        let mean = direct.iter().sum::<f64>() / *m as f64;
        let mean_f = fs.iter().sum::<f64>() / *m as f64;
        assert!(
            (f / mean_f - 1.0).abs() < 1e-12,
            "band frequency {f} vs {mean_f}"
        );
        assert!(
            (p / mean - 1.0).abs() < 1e-9,
            "band at {f} Hz: {p} vs {mean}"
        );
        k += m;
    }
    // The last bin used is the last one below the top band's upper edge, 0.9 Hz sqrt(r).
    let r = (0.9f64 / (2.0 * df)).powf(1.0 / 19.0);
    assert_eq!(k - 1, ((0.9 * r.sqrt() / df).ceil() as usize) - 1);
}

#[test]
fn thesis_length_recordings_recover_strength_and_distance() {
    // 4000 s (8000 samples): STD within 10 % and D within 20 % for every seed tried (seeds
    // 1000..1015: at most 6.1 % and 16 %); the time constant, now within 20 % for all 16
    // (sd 0.34 s; the band fit: 11 of 16, sd 1.07 s), within 20 % here too.
    for seed in 0..4 {
        let e = run(8_000, seed);
        assert!(e.std.abs() < 0.10 && e.d.abs() < 0.20, "seed {seed}");
        assert!(e.tau.abs() < 0.20, "seed {seed}: tau {:+.3}", e.tau);
    }
    // The thesis's own 1000 s (2000 samples at 2 Hz, Sec. 6.2.2): reported only.
    for seed in 0..4 {
        run(2_000, seed);
    }
}

#[test]
fn bad_recordings_are_rejected() {
    let rays = fig_6_6_rays();
    let short = Recording {
        sample_period_s: 0.5,
        rays: rays.clone(),
        samples: nalgebra::DMatrix::zeros(100, 8),
    };
    assert!(identify(&short, &IdentifyOptions::default()).is_err());
    let flat = Recording {
        sample_period_s: 0.5,
        rays: rays.clone(),
        samples: nalgebra::DMatrix::zeros(1000, 8),
    };
    assert!(matches!(
        identify(&flat, &IdentifyOptions::default()),
        Err(ultrapose_turbulence::TurbulenceError::DegenerateChannel { channel: 0 })
    ));
    let wrong = Recording {
        sample_period_s: 0.5,
        rays: rays[..3].to_vec(),
        samples: nalgebra::DMatrix::zeros(1000, 8),
    };
    assert!(identify(&wrong, &IdentifyOptions::default()).is_err());
}

/// Coverage of the reported uncertainty of the correlation distance and of the STD at 1 m.
#[test]
fn space_fit_uncertainty_matches_the_scatter_over_seeds() {
    for joint in [true, false] {
        space_fit_uncertainty(joint);
    }
}

fn space_fit_uncertainty(joint: bool) {
    let set = NoiseSet::NC1;
    let cfg = set.realization_config().unwrap();
    let white = set.white_noise().unwrap();
    let seeds = 24u64;
    let (mut ln_d, mut ln_sd, mut ln_std, mut std_se) = (vec![], vec![], vec![], vec![]);
    let (mut d_in, mut std_in) = (0, 0);
    let mut p_values = vec![];
    for seed in 0..seeds {
        let rec =
            synthetic_recording(&cfg, &white, &fig_6_6_rays(), 8000, 0.5, 5000 + seed).unwrap();
        let opts = IdentifyOptions {
            joint,
            ..IdentifyOptions::default()
        };
        let id = identify(&rec, &opts).unwrap();
        assert!(id.correlation_distance_determined);
        let e_d = (id.correlation_distance_m / set.correlation_distance_m).ln();
        let e_s = (id.std_at_1m_s / set.turbulence_std_at_1m_s).ln();
        let (lo, hi) = id.correlation_distance_range_m;
        d_in += usize::from(lo <= 0.6 && 0.6 <= hi);
        std_in += usize::from(e_s.abs() <= 1.96 * id.std_relative_standard_error);
        eprintln!(
            "seed {seed}: ln D err {e_d:+.3} (sd {:.3}, {lo:.3}..{hi:.3} m), ln STD err {e_s:+.3} (se {:.3})",
            id.correlation_distance_ln_sd, id.std_relative_standard_error,
        );
        match (joint, id.kernel_test) {
            (true, Some(test)) => {
                eprintln!(
                    "  kernel test: chi-square {:.1} on {} (p {:.3})",
                    test.chi_square, test.degrees_of_freedom, test.p_value
                );
                p_values.push(test.p_value);
            }
            // Without the joint fit's white levels there is no generalized least squares.
            (false, None) => {}
            (_, t) => panic!("joint {joint}: kernel test {t:?}"),
        }
        ln_d.push(e_d);
        ln_sd.push(id.correlation_distance_ln_sd);
        ln_std.push(e_s);
        std_se.push(id.std_relative_standard_error);
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (d_rms, d_sd, s_rms, s_se) = (rms(&ln_d), mean(&ln_sd), rms(&ln_std), mean(&std_se));
    eprintln!(
        "ln D: rms error {:.3}, mean reported sd {:.3}, inside 95 %: {d_in}/{seeds}; ln STD: rms error {:.3}, mean reported se {:.3}, inside: {std_in}/{seeds}",
        rms(&ln_d),
        mean(&ln_sd),
        rms(&ln_std),
        mean(&std_se)
    );
    // Seeds 5000..5023 measured (joint fit and channel average alike): ln D rms error 0.102
    // against a reported sd of 0.099-0.100, 22-23 of 24 intervals hold the truth; ln STD rms
    // error 0.026 against a reported se of 0.025, 22-23 of 24 within 1.96 se. Asserted: the
    // reported sd within a factor 1.4 of the scatter (24 seeds estimate an rms to about 15 %),
    // at least 19 of 24 covered (binomial at 95 %: 18 or fewer has probability 0.001).
    let label = if joint { "joint" } else { "channel average" };
    let low = p_values.iter().filter(|&&p| p < 0.05).count();
    eprintln!(
        "{label}: kernel test p < 0.05 for {low} of {}",
        p_values.len()
    );
    assert!(
        low <= 4 && p_values.iter().all(|&p| p > 1e-3),
        "{label}: {p_values:?}"
    );
    for (what, reported, scatter, inside) in
        [("ln D", d_sd, d_rms, d_in), ("ln STD", s_se, s_rms, std_in)]
    {
        assert!(
            (reported / scatter).ln().abs() < 1.4f64.ln(),
            "{label}: {what}: reported {reported:.3} vs rms error {scatter:.3}"
        );
        assert!(inside >= 19, "{label}: {what}: {inside} of {seeds} covered");
    }
}

/// The kernel test rejects the exponential kernel on recordings made with the gaussian one
/// (and accepts the gaussian kernel on them).
#[test]
fn kernel_test_tells_the_kernel_shapes_apart() {
    use ultrapose_turbulence::realize::RealizationConfig;
    use ultrapose_turbulence::space::{KernelShape, SpaceKernel, SpaceModel};
    let set = NoiseSet::NC1;
    let nc1 = set.realization_config().unwrap();
    // The large room of Sec. 6.2.2: gaussian kernel, D2 = 38 cm.
    let space = SpaceModel::new(
        SpaceKernel::new(KernelShape::Gaussian, 0.38).unwrap(),
        set.turbulence_std_at_1m_s,
    )
    .unwrap();
    let cfg = RealizationConfig::new(space, nc1.time().clone(), 0.5).unwrap();
    let white = set.white_noise().unwrap();
    for seed in 0..2 {
        let rec =
            synthetic_recording(&cfg, &white, &fig_6_6_rays(), 32_000, 0.5, 7000 + seed).unwrap();
        let fit = |kernel| {
            let opts = IdentifyOptions {
                kernel,
                ..IdentifyOptions::default()
            };
            identify(&rec, &opts).unwrap()
        };
        let (exp, gauss) = (fit(KernelShape::Exponential), fit(KernelShape::Gaussian));
        let (te, tg) = (exp.kernel_test.unwrap(), gauss.kernel_test.unwrap());
        eprintln!(
            "seed {seed}: exponential chi-square {:.1} (p {:.1e}), gaussian {:.1} (p {:.3}), D2 {:.3} m",
            te.chi_square, te.p_value, tg.chi_square, tg.p_value, gauss.correlation_distance_m
        );
        assert!(te.p_value < KERNEL_TEST_P_VALUE, "seed {seed}");
        assert!(
            exp.warnings
                .iter()
                .any(|w| matches!(w, IdentifyWarning::KernelMisfit { .. })),
            "seed {seed}"
        );
        assert!(tg.p_value > 1e-3, "seed {seed}");
        assert!(
            !gauss
                .warnings
                .iter()
                .any(|w| matches!(w, IdentifyWarning::KernelMisfit { .. })),
            "seed {seed}"
        );
    }
}
