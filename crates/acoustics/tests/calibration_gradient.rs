//! Microphone calibration with a vertical sound-speed gradient (Sec. 5.2.2 / (7.6), Sec. 7.3).
//! Run: `cargo test -p ultrapose-acoustics --release --test calibration_gradient`.
//!
//! The data are made with the inverse-speed atmosphere (7.6) of the example installation
//! (docs/examples/user-mics.toml: n_r = 1/345.08 s/m, n_grad = 3e-6 s/m^2), the model the
//! filters and `calibrate-robot` use.

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ultrapose_acoustics::AcousticsError;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::calibration::{CalibrationSetup, MIN_GRADIENT_HEIGHT_SPREAD_M, calibrate};
use ultrapose_acoustics::tof::inverse_velocity_tof;

fn mics() -> Vec<Point3<f64>> {
    vec![
        Point3::new(1.5, 0.2, 0.8),
        Point3::new(0.5, 1.3, 0.9),
        Point3::new(-0.4, 0.1, 1.0),
        Point3::new(0.5, -0.9, 1.6),
    ]
}

/// 3 x 3 x 3 positions, 0.2 m apart, heights -0.2, 0 and 0.2 m (RMS spread 0.163 m).
fn senders(height_step_m: f64) -> Vec<Point3<f64>> {
    let mut v = Vec::new();
    for i in -1..=1 {
        for j in -1..=1 {
            for k in -1..=1 {
                v.push(Point3::new(
                    0.5 + 0.2 * i as f64,
                    0.2 + 0.2 * j as f64,
                    height_step_m * k as f64,
                ));
            }
        }
    }
    v
}

fn atmosphere() -> InverseSpeedModel {
    InverseSpeedModel {
        reference_m: Point3::new(0.5, 0.2, 0.0),
        n_r_s_per_m: 0.0028978971243377215,
        n_grad_s_per_m2: 3e-6,
    }
}

fn simulate(senders: &[Point3<f64>], hd: f64, sigma: f64, seed: u64) -> Vec<Vec<Option<f64>>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = Normal::new(0.0, sigma).unwrap();
    let atm = atmosphere();
    senders
        .iter()
        .map(|s| {
            mics()
                .iter()
                .map(|m| Some(inverse_velocity_tof(&atm, s, m) + hd + n.sample(&mut rng)))
                .collect()
        })
        .collect()
}

fn gradient_setup(sigma: f64) -> CalibrationSetup {
    CalibrationSetup {
        tof_sigma_s: sigma,
        estimate_gradient: true,
        gradient_reference_m: Some(atmosphere().reference_m),
        ..Default::default()
    }
}

#[test]
fn noise_free_gradient_is_recovered_exactly() {
    let s = senders(0.2);
    let data = simulate(&s, 5e-6, 1e-30, 1);
    let r = calibrate(&s, &data, &gradient_setup(2e-8)).unwrap();
    let g = r.gradient.expect("gradient estimated");
    // Exact data, exact model: the refinement converges to the truth (rounding: 1e-9 m,
    // 1e-15 s/m, 1e-12 s/m^2).
    for (a, b) in r.mics_m.iter().zip(mics()) {
        assert!((a - b).norm() < 1e-9, "{}", (a - b).norm());
    }
    assert!((g.model.n_r_s_per_m - atmosphere().n_r_s_per_m).abs() < 1e-15);
    assert!((g.model.n_grad_s_per_m2 - 3e-6).abs() < 1e-12, "{g:?}");
    assert!((r.hardware_delay_s - 5e-6).abs() < 1e-14);
    assert!((r.sound_speed_m_per_s * g.model.n_r_s_per_m - 1.0).abs() < 1e-14);
    assert!(
        (g.height_spread_m - 0.163).abs() < 1e-3,
        "{}",
        g.height_spread_m
    );
}

/// The gradient's reported sd is honest over seeds, and without the gradient the same data
/// give biased microphones (what `calibrate-mics` wrote before `--estimate-gradient`).
#[test]
fn gradient_sd_is_honest_and_a_constant_speed_is_biased() {
    let s = senders(0.2);
    let sigma = 2e-8;
    let mut z = Vec::new();
    let mut sd = 0.0;
    let mut worst_constant_bias_m: f64 = 0.0;
    let mut constant_reduced_chi2 = 0.0;
    let seeds = 100u64;
    for seed in 0..seeds {
        let data = simulate(&s, 5e-6, sigma, 100 + seed);
        let r = calibrate(&s, &data, &gradient_setup(sigma)).unwrap();
        let g = r.gradient.unwrap();
        z.push((g.model.n_grad_s_per_m2 - 3e-6) / g.n_grad_std_s_per_m2);
        sd = g.n_grad_std_s_per_m2;
        let flat = calibrate(
            &s,
            &data,
            &CalibrationSetup {
                tof_sigma_s: sigma,
                ..Default::default()
            },
        )
        .unwrap();
        for (a, b) in flat.mics_m.iter().zip(mics()) {
            worst_constant_bias_m = worst_constant_bias_m.max((a - b).norm());
        }
        constant_reduced_chi2 += flat.chi_square / flat.degrees_of_freedom as f64 / seeds as f64;
    }
    let var = z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64;
    println!(
        "n_grad sd {sd:.3e} s/m^2, z variance {var:.3}; constant speed: worst microphone error \
         {:.3} mm, mean reduced chi-square {constant_reduced_chi2:.1}",
        worst_constant_bias_m * 1e3
    );
    // 100 samples: the variance of unit z-scores has a standard error of 0.14.
    assert!((var - 1.0).abs() < 0.45, "{var}");
    // Measured: sd 1.34e-7 s/m^2 (4.5 % of the gradient) for 2e-8 s TOFs on this grid.
    assert!(sd < 2e-7, "{sd}");
    // Measured (seeds 100..199): with a constant speed the microphones are off by up to
    // 1.77 mm and the mean reduced chi-square is 6.4; assert the bias is far above the
    // ~0.02 mm noise and the misfit is visible.
    assert!(worst_constant_bias_m > 0.3e-3, "{worst_constant_bias_m}");
    assert!(constant_reduced_chi2 > 3.0, "{constant_reduced_chi2}");
}

#[test]
fn gradient_needs_height_spread() {
    // Heights +-0.04 m: RMS spread 0.033 m < 0.05 m.
    let s = senders(0.04);
    let data = simulate(&s, 0.0, 1e-30, 3);
    let e = calibrate(&s, &data, &gradient_setup(2e-8)).unwrap_err();
    assert!(
        matches!(e, AcousticsError::OutOfRange { value, .. } if value < MIN_GRADIENT_HEIGHT_SPREAD_M),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("spread the calibration positions in height"),
        "{e}"
    );
    // The same positions without the gradient are fine.
    calibrate(
        &s,
        &data,
        &CalibrationSetup {
            tof_sigma_s: 2e-8,
            ..Default::default()
        },
    )
    .unwrap();
}

#[test]
fn gradient_with_a_known_speed_of_sound() {
    // n_r known (the speed at the reference height, e.g. from a thermometer there).
    let s = senders(0.2);
    let data = simulate(&s, 0.0, 1e-30, 4);
    let r = calibrate(
        &s,
        &data,
        &CalibrationSetup {
            sound_speed_m_per_s: Some(1.0 / atmosphere().n_r_s_per_m),
            hardware_delay_s: Some(0.0),
            ..gradient_setup(2e-8)
        },
    )
    .unwrap();
    let g = r.gradient.unwrap();
    assert_eq!(g.n_r_std_s_per_m, 0.0);
    assert!((g.model.n_grad_s_per_m2 - 3e-6).abs() < 1e-12, "{g:?}");
}
