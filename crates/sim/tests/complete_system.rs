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

/// The TC1-KP1-NC1 preset's text with `edit` applied.
fn tc1_text(edit: impl Fn(String) -> String) -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/tc1-kp1-nc1.toml"
    );
    edit(std::fs::read_to_string(path).unwrap())
}

fn parse(text: &str) -> ultrapose_sim::Result<ultrapose_sim::Scenario> {
    ultrapose_sim::Scenario::from_toml_str(text, "edited.toml", &|_| Err("no files".into()))
}

#[test]
fn estimators_run_at_the_controller_rate() {
    // A 100 Hz controller: the EKF and the reference filter must step with Ts = 10 ms (and the
    // reference filter still at 2 Hz), or the double integrator would predict with the wrong
    // period. The error stays the size of the noise (Table 8.4, ~0.1 mm) and no estimator
    // error is reported.
    let text = tc1_text(|t| {
        t.replace("sample_rate_hz = 50.0", "sample_rate_hz = 100.0")
            .replace("duration_s = 62.0", "duration_s = 30.0")
    });
    let sim = Simulation::new(parse(&text).unwrap()).unwrap();
    let sc = sim.sensor_config(0).unwrap().unwrap();
    assert_eq!(sc.estimator.ekf.sample_period_s, 0.01);
    assert_eq!(sc.estimator.compensation_period_ticks, 20);
    for r in &sc.estimator.references {
        assert_eq!((r.tick_period_s, r.period_ticks), (0.01, 50));
    }
    let out = sim.run_seeded(0).unwrap();
    let est = out.summary.estimation_error_after_settle_mm;
    for axis in 0..3 {
        assert!(
            (0.03..0.2).contains(&est.std[axis]) && est.max[axis] < 0.6,
            "axis {axis}: std {} max {}",
            est.std[axis],
            est.max[axis]
        );
    }
    // At 10 ms the reference's 6.03 ms slot does not fit beside the moving sender's: it
    // yields on the 60 reference samples of 30 s at 2 Hz, the only warning.
    assert_eq!(out.summary.yielded_samples, 60);
    assert_eq!(out.summary.warnings.len(), 1, "{:?}", out.summary.warnings);
    assert!(out.summary.warnings[0].contains("yielded its time slot"));
}

#[test]
fn reference_period_is_a_located_sensor_field() {
    let with = |v: &str| {
        tc1_text(|t| {
            t.replace(
                "kind = \"ultrasound\"",
                &format!("kind = \"ultrasound\"\nreference_period_samples = {v}"),
            )
        })
    };
    let ok = parse(&with("5")).unwrap();
    assert_eq!(ok.sensor.unwrap().reference_period_samples, Some(5));
    let err = parse(&with("0")).unwrap_err().to_string();
    assert!(
        err.contains("sensor.reference_period_samples") && err.contains("3000"),
        "{err}"
    );
}

#[test]
fn tc4_acceleration_phase_adds_an_error_peak_above_the_noise() {
    // Sec. 8.4, Fig. 8.14: "during the initial acceleration phase of TC4, the control error is
    // quite large ... This little peak can also be seen in the right-hand plot" (compensated
    // noise). Compare the largest |e| of the first 1.5 s (acceleration over Ta = 1 s, then
    // the loop settles) with that of same-length windows later in the run: over 12 seeds
    // the first window's is larger on average (measured 0.180 vs 0.141 mm over 30 seeds,
    // 1.28x; the noise-free peak alone is 0.21 mm at 0.13 s).
    let sim = Simulation::new(preset("tc4-kp2-nc1-compensated").unwrap()).unwrap();
    let (mut first, mut later) = (0.0, 0.0);
    for seed in 0..12u64 {
        let s = sim.run_seeded(seed).unwrap().series;
        let window_max = |a: f64, b: f64| {
            s.time_s
                .iter()
                .enumerate()
                .filter(|(_, t)| **t >= a && **t < b)
                .map(|(k, _)| {
                    (0..3)
                        .map(|i| (s.desired_m[k][i] - s.actual_m[k][i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(0.0, f64::max)
        };
        first += window_max(0.0, 1.5);
        later += (0..30)
            .map(|i| window_max(5.0 + 1.5 * i as f64, 6.5 + 1.5 * i as f64))
            .sum::<f64>()
            / 30.0;
    }
    let ratio = first / later;
    println!("TC4 compensated: first-1.5-s max over later windows' = {ratio:.2}");
    assert!(ratio > 1.1, "{ratio}");
}
