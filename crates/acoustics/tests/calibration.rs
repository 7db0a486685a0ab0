//! Microphone calibration, Sec. 7.3. Run: `cargo test -p ultrapose-acoustics --release --test calibration`.

use nalgebra::{Matrix3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ultrapose_acoustics::AcousticsError;
use ultrapose_acoustics::calibration::{CalibrationSetup, calibrate};

fn mics() -> Vec<Point3<f64>> {
    vec![
        Point3::new(1.5, 0.149, 0.0),
        Point3::new(0.5, 1.149, 0.0),
        Point3::new(0.5, 0.149, 1.0),
        Point3::new(-0.3, -0.5, 0.8),
    ]
}

/// A 3x3x3 grid of sender positions (a positioning table), 0.4 m spacing, around (0.5, 0.15, 0.1).
fn senders() -> Vec<Point3<f64>> {
    let mut v = Vec::new();
    for i in -1..=1 {
        for j in -1..=1 {
            for k in -1..=1 {
                v.push(Point3::new(
                    0.5 + 0.2 * i as f64,
                    0.15 + 0.2 * j as f64,
                    0.1 + 0.2 * k as f64,
                ));
            }
        }
    }
    v
}

fn simulate(c: f64, hd: f64, sigma: f64, seed: u64) -> Vec<Vec<Option<f64>>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = Normal::new(0.0, sigma).unwrap();
    senders()
        .iter()
        .map(|s| {
            mics()
                .iter()
                .map(|m| Some((m - s).norm() / c + hd + n.sample(&mut rng)))
                .collect()
        })
        .collect()
}

#[test]
fn noise_free_recovers_everything() {
    // With exact data the linear stage alone is exact (it is an exact rewriting of the model),
    // so positions to 1e-9 m, c to 1e-6 m/s, HD to 1e-12 s.
    let (c, hd) = (343.2, 0.37e-6);
    let data = simulate(c, hd, 1e-30, 1);
    for (cs, hs) in [
        (None, None),
        (Some(c), None),
        (None, Some(hd)),
        (Some(c), Some(hd)),
    ] {
        let r = calibrate(
            &senders(),
            &data,
            &CalibrationSetup {
                sound_speed_m_per_s: cs,
                hardware_delay_s: hs,
                tof_sigma_s: 1e-7,
                max_iterations: 200,
                ..Default::default()
            },
        )
        .unwrap();
        for (a, b) in r.mics_m.iter().zip(mics()) {
            assert!((a - b).norm() < 1e-9, "{cs:?} {hs:?}: {}", (a - b).norm());
        }
        for (a, b) in r.linear_mics_m.iter().zip(mics()) {
            assert!(
                (a - b).norm() < 1e-6,
                "linear {cs:?} {hs:?}: {}",
                (a - b).norm()
            );
        }
        assert!((r.sound_speed_m_per_s - c).abs() < 1e-6);
        assert!((r.hardware_delay_s - hd).abs() < 1e-12);
    }
}

#[test]
fn noisy_calibration_within_its_covariance() {
    // thesis Sec. 7.3: averaged TOFs (sigma = 0.1 us after averaging) at 27 known positions.
    // Over 200 independent calibrations (fixed seeds), the normalized error of each microphone,
    // e^T P^-1 e, must average 3 (chi-square, 3 dof) within sampling error: the standard
    // error of the mean of 800 chi2(3) values is sqrt(6/800) = 0.087; we allow 4 of them.
    // And every microphone error must be below 1 mm (the covariance says ~0.1 mm).
    let (c, hd) = (343.2, 0.37e-6);
    let mut sum = 0.0;
    let mut count = 0;
    let mut c_err = Vec::new();
    for seed in 0..200u64 {
        let data = simulate(c, hd, 1e-7, 1000 + seed);
        let r = calibrate(
            &senders(),
            &data,
            &CalibrationSetup {
                tof_sigma_s: 1e-7,
                ..Default::default()
            },
        )
        .unwrap();
        for ((a, b), p) in r.mics_m.iter().zip(mics()).zip(&r.mic_covariances_m2) {
            let e: Vector3<f64> = a - b;
            assert!(e.norm() < 1e-3, "{}", e.norm());
            let pinv: Matrix3<f64> = p.try_inverse().unwrap();
            sum += (e.transpose() * pinv * e)[0];
            count += 1;
        }
        c_err.push((r.sound_speed_m_per_s - c) / r.sound_speed_std_m_per_s);
        assert!(r.degrees_of_freedom == 27 * 4 - 14);
    }
    let mean = sum / count as f64;
    assert!(
        (mean - 3.0).abs() < 4.0 * (6.0 / count as f64).sqrt(),
        "mean normalized error {mean}"
    );
    // the sound-speed z-scores have unit variance (200 samples: s.e. of the variance ~0.1)
    let var = c_err.iter().map(|z| z * z).sum::<f64>() / c_err.len() as f64;
    assert!((var - 1.0).abs() < 0.4, "{var}");
}

#[test]
fn too_few_or_coplanar_positions_are_errors() {
    let data = simulate(343.0, 0.0, 1e-30, 2);
    let s = senders();
    // With c and HD unknown: 4 microphones x 4 own unknowns + 2 shared. Five non-coplanar
    // positions seen by all four give 20 readings for 18 unknowns: solvable, exactly.
    let five = [0, 5, 7, 19, 26];
    let s5: Vec<Point3<f64>> = five.iter().map(|&i| s[i]).collect();
    let d5: Vec<Vec<Option<f64>>> = five.iter().map(|&i| data[i].clone()).collect();
    let r = calibrate(&s5, &d5, &CalibrationSetup::default()).unwrap();
    for (est, truth) in r.mics_m.iter().zip(mics()) {
        assert!((est - truth).norm() < 1e-6, "{est} vs {truth}");
    }
    // Four positions: 16 readings for 18 unknowns.
    let e = calibrate(&s5[..4], &d5[..4], &CalibrationSetup::default()).unwrap_err();
    assert!(
        matches!(
            e,
            AcousticsError::TooFewChannels {
                available: 16,
                required: 18,
                ..
            }
        ),
        "{e}"
    );
    // A single microphone needs 6: 5 readings for 4 + 2 unknowns are too few.
    let one: Vec<Vec<Option<f64>>> = d5.iter().map(|r| vec![r[0]]).collect();
    let e = calibrate(&s5, &one, &CalibrationSetup::default()).unwrap_err();
    assert!(
        matches!(e, AcousticsError::TooFewChannels { required: 6, .. }),
        "{e}"
    );
    // coplanar positions (one layer of the grid, z = 0.1 for k = 0: indices with k == 0)
    let idx: Vec<usize> = (0..27).filter(|i| i % 3 == 1).collect();
    let sp: Vec<Point3<f64>> = idx.iter().map(|&i| s[i]).collect();
    let dp: Vec<Vec<Option<f64>>> = idx.iter().map(|&i| data[i].clone()).collect();
    let e = calibrate(&sp, &dp, &CalibrationSetup::default()).unwrap_err();
    assert!(matches!(e, AcousticsError::CoplanarPoints { .. }), "{e}");
    // missing readings are allowed as long as each microphone keeps enough positions
    let mut holes = data.clone();
    holes[0][0] = None;
    holes[5][2] = None;
    let r = calibrate(&s, &holes, &CalibrationSetup::default()).unwrap();
    assert!((r.mics_m[0] - mics()[0]).norm() < 1e-9);
}
