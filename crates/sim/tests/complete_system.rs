//! The complete system of thesis Sec. 8.4: the loop closed through the ultrasound sensor, the
//! reference filter and the EKF (Figs. 8.13, 8.14).

use ultrapose_sim::{RunOutput, Simulation, preset};

fn run(name: &str, seed: u64) -> RunOutput {
    Simulation::new(preset(name).unwrap())
        .unwrap()
        .run_seeded(seed)
        .unwrap()
}

#[test]
fn tc1_tracking_error_is_the_estimation_error() {
    // Sec. 8.4: "the tracking error displayed in Fig. 8.13 is practically identical to the EKF
    // estimation error": the loop gain is large at 0.02 Hz, the noise-free control error is
    // ~0.02 mm, so the control error is the measurement noise. Per axis the STDs agree to 10 %
    // (the 0.02 mm noise-free error adds in quadrature: < 3 % of 0.1 mm; the rest is the
    // different sampling, 1 kHz for tracking vs 50 Hz for estimation).
    let out = run("tc1-kp1-nc1", 0);
    let track = out.summary.tracking_error_after_settle_mm;
    let est = out.summary.estimation_error_after_settle_mm;
    for axis in 0..3 {
        let ratio = track.std[axis] / est.std[axis];
        assert!(
            (0.9..1.1).contains(&ratio),
            "axis {axis}: tracking {} vs estimation {} mm",
            track.std[axis],
            est.std[axis]
        );
        // Thesis Ch. 9: about 0.4 mm max per axis uncompensated; Table 8.4 STD ~0.1 mm.
        assert!(
            (0.05..0.2).contains(&track.std[axis]),
            "{}",
            track.std[axis]
        );
        assert!(track.max[axis] < 0.6, "{}", track.max[axis]);
    }
    assert!(
        out.summary.warnings.is_empty(),
        "{:?}",
        out.summary.warnings
    );
}

#[test]
fn compensation_shrinks_the_tracking_error_near_the_reference_sender() {
    // Sec. 8.4 / Ch. 9: about 0.15 mm max per axis near a reference sender, a 2-3x smaller STD
    // (Table 8.4). Same seed for both runs: the same turbulence.
    let regular = run("tc1-kp1-nc1", 3).summary.tracking_error_after_settle_mm;
    let compensated = run("tc1-kp1-nc1-compensated", 3)
        .summary
        .tracking_error_after_settle_mm;
    for axis in 0..3 {
        assert!(
            compensated.std[axis] * 2.0 < regular.std[axis],
            "axis {axis}: {} vs {}",
            compensated.std[axis],
            regular.std[axis]
        );
        assert!(
            compensated.max[axis] < 0.2,
            "axis {axis}: max {}",
            compensated.max[axis]
        );
    }
}

#[test]
fn tc4_control_error_adds_to_the_estimation_error() {
    // Sec. 8.4, Fig. 8.14: close to the crossover the noise-free control error (a 0.1 Hz
    // component) adds to the measurement noise: tracking STD above estimation STD.
    let out = run("tc4-kp2-nc1-compensated", 0);
    let (track, est) = (
        out.summary.tracking_error_after_settle_mm,
        out.summary.estimation_error_after_settle_mm,
    );
    let (t, e): (f64, f64) = (track.std.iter().sum(), est.std.iter().sum());
    assert!(
        t > 1.2 * e,
        "tracking {t} vs estimation {e} (sums over axes, mm)"
    );
}

#[test]
fn runs_are_reproducible_and_seeds_differ() {
    let a = run("tc1-kp1-nc2", 11).summary;
    let b = run("tc1-kp1-nc2", 11).summary;
    let c = run("tc1-kp1-nc2", 12).summary;
    assert_eq!(a, b);
    assert_ne!(a.tracking_error_mm.std, c.tracking_error_mm.std);
}
