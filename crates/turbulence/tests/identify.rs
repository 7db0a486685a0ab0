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
    let e = Errors {
        std: id.std_at_1m_s / set.turbulence_std_at_1m_s - 1.0,
        d: id.correlation_distance_m / set.correlation_distance_m - 1.0,
        tau: id.dominant_time_constant_s / true_tau - 1.0,
    };
    eprintln!(
        "{} s, seed {seed}: STD {:+.3} (se {:.3}), D {:+.3} ({:.2}..{:.2} m), tau {:+.3} ({:.2} s), spectrum fit {:.2} dB, space rms {:.3}",
        n / 2,
        e.std,
        id.std_relative_standard_error,
        e.d,
        id.correlation_distance_range_m.0,
        id.correlation_distance_range_m.1,
        e.tau,
        id.dominant_time_constant_s,
        id.spectrum_fit_rms_db,
        id.space_fit_rms
    );
    e
}

#[test]
fn long_recording_recovers_all_three_parameters() {
    // Acceptance: STD within 10 %, correlation distance within 20 %, dominant time constant
    // within 20 %. 16 000 s (4.4 h at 2 Hz) meets all three for every seed tried; the time
    // constant of the lightly damped 0.043 Hz pair is what needs the length (see the next test).
    for seed in 0..6 {
        let e = run(32_000, seed);
        assert!(
            e.std.abs() < 0.10 && e.d.abs() < 0.20 && e.tau.abs() < 0.20,
            "seed {seed}"
        );
    }
}

#[test]
fn thesis_length_recordings_recover_strength_and_distance() {
    // 4000 s (8000 samples): STD within 10 % and D within 20 % for every seed tried; the
    // time constant is reported: it scatters by about +-30 % at this length (seeds 0..4).
    for seed in 0..4 {
        let e = run(8_000, seed);
        assert!(e.std.abs() < 0.10 && e.d.abs() < 0.20, "seed {seed}");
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
