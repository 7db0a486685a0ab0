//! Acceptance of the open-loop EKF experiment, thesis Sec. 8.3.1, Table 8.4, over many seeds.
//!
//! Run: `cargo test -p ultrapose-sim --release --test open_loop -- --nocapture` (prints the
//! distributions; about 15 s in release for 100 seeds of all four presets, both modes).

use ultrapose_sim::open_loop::{
    ChannelFault, OpenLoopSummary, open_loop_preset, run_open_loop_seeds, run_open_loop_with,
};

const SEEDS: u64 = 100;

/// Table 8.4 STD values (mm, x y z): (preset, NC1 regular, NC1 compensated, NC2 regular,
/// NC2 compensated); TC4 has no NC2 column.
/// (preset, NC1 regular, NC1 compensated, (NC2 regular, NC2 compensated)).
type Row = (
    &'static str,
    [f64; 3],
    [f64; 3],
    Option<([f64; 3], [f64; 3])>,
);

const TABLE_8_4_STD: [Row; 4] = [
    (
        "ekf-tc1-kp1-nc1",
        [0.10, 0.12, 0.13],
        [0.034, 0.038, 0.052],
        Some(([0.11, 0.091, 0.13], [0.038, 0.043, 0.052])),
    ),
    (
        "ekf-tc2-kp1-nc1",
        [0.11, 0.11, 0.10],
        [0.047, 0.033, 0.044],
        Some(([0.090, 0.078, 0.092], [0.045, 0.039, 0.050])),
    ),
    (
        "ekf-tc3-kp2-nc1",
        [0.10, 0.13, 0.13],
        [0.036, 0.040, 0.046],
        Some(([0.089, 0.094, 0.12], [0.032, 0.040, 0.042])),
    ),
    (
        "ekf-tc4-kp2-nc1",
        [0.10, 0.12, 0.12],
        [0.04, 0.031, 0.048],
        None,
    ),
];

struct Dist {
    v: Vec<f64>,
}

impl Dist {
    fn new(mut v: Vec<f64>) -> Self {
        v.sort_by(|a, b| a.total_cmp(b));
        Self { v }
    }
    fn mean(&self) -> f64 {
        self.v.iter().sum::<f64>() / self.v.len() as f64
    }
    fn sd(&self) -> f64 {
        let m = self.mean();
        (self.v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (self.v.len() - 1) as f64).sqrt()
    }
    fn q(&self, p: f64) -> f64 {
        self.v[((self.v.len() - 1) as f64 * p).round() as usize]
    }
    fn min(&self) -> f64 {
        self.v[0]
    }
    fn max(&self) -> f64 {
        *self.v.last().unwrap()
    }
    fn line(&self) -> String {
        format!(
            "mean {:.4} sd {:.4} | min {:.4} p10 {:.4} p50 {:.4} p90 {:.4} max {:.4}",
            self.mean(),
            self.sd(),
            self.min(),
            self.q(0.1),
            self.q(0.5),
            self.q(0.9),
            self.max()
        )
    }
}

fn axis(runs: &[OpenLoopSummary], ax: usize, std: bool) -> Dist {
    Dist::new(
        runs.iter()
            .map(|r| {
                if std {
                    r.estimation_error_mm.std[ax]
                } else {
                    r.estimation_error_mm.max[ax]
                }
            })
            .collect(),
    )
}

#[test]
fn table_8_4_over_seeds() {
    let mut failures = Vec::new();
    for (name, reg1, cmp1, nc2) in TABLE_8_4_STD {
        let cfg = open_loop_preset(name).unwrap();
        let runs = run_open_loop_seeds(&cfg, 0..SEEDS).unwrap();
        let (reg, cmp): (Vec<_>, Vec<_>) = runs.into_iter().unzip();
        println!(
            "{name}: {SEEDS} seeds, {} s, q_a {:.3e} m^2/s^3",
            cfg.duration_s, reg[0].qa_m2_per_s3
        );
        for ax in 0..3 {
            let (r, c) = (axis(&reg, ax, true), axis(&cmp, ax, true));
            let (rm, cm) = (axis(&reg, ax, false), axis(&cmp, ax, false));
            let xyz = ["x", "y", "z"][ax];
            println!("  {xyz} STD reg  {}", r.line());
            println!("  {xyz} STD cmp  {}", c.line());
            println!("  {xyz} max reg  {}", rm.line());
            println!("  {xyz} max cmp  {}", cm.line());
            // Issue 7 acceptance: mean regular STD per axis within 0.07-0.15 mm.
            if !(0.07..=0.15).contains(&r.mean()) {
                failures.push(format!("{name} {xyz}: mean regular STD {:.4}", r.mean()));
            }
            // Compensation at least 2x smaller (thesis Sec. 8.3.1: 2-3x).
            if c.mean() > 0.5 * r.mean() {
                failures.push(format!(
                    "{name} {xyz}: compensated {:.4} vs regular {:.4}",
                    c.mean(),
                    r.mean()
                ));
            }
            // The thesis's single realizations (NC1 and NC2 columns of Table 8.4) are one
            // draw each: we ask that each lies in our seed distribution.
            // - Regular: within mean +- 3 sd of our seeds (99.7 % for a normal spread).
            // - Compensated: with the exact realization our compensation is more effective
            //   than the thesis's (3.3x vs 2.5-3x), so the thesis's values sit at the top of
            //   our spread or above it. We assert the documented claim: not below our
            //   smallest seed, and at most 1.7x our mean. With App. A's realization they lie
            //   inside (`table_8_4_with_appendix_a_realization`; module docs of
            //   `ultrapose_sim::open_loop`).
            let mut singles = vec![
                ("NC1 reg", reg1[ax], &r, false),
                ("NC1 cmp", cmp1[ax], &c, true),
            ];
            if let Some((r2, c2)) = nc2 {
                singles.push(("NC2 reg", r2[ax], &r, false));
                singles.push(("NC2 cmp", c2[ax], &c, true));
            }
            for (what, v, d, compensated) in singles {
                let in_range = v >= d.min() && v <= d.max();
                let ok = if compensated {
                    v >= d.min() && v <= 1.7 * d.mean()
                } else {
                    (v - d.mean()).abs() <= 3.0 * d.sd()
                };
                println!(
                    "    thesis {what} {v:.3} mm: {} our [min, max], percentile {:.0}, {:+.1} sd",
                    if in_range { "inside" } else { "OUTSIDE" },
                    100.0 * d.v.iter().filter(|x| **x < v).count() as f64 / d.v.len() as f64,
                    (v - d.mean()) / d.sd()
                );
                if !ok {
                    failures.push(format!(
                        "{name} {xyz}: thesis {what} {v} vs ours mean {:.4} sd {:.4} [{:.4}, {:.4}]",
                        d.mean(),
                        d.sd(),
                        d.min(),
                        d.max()
                    ));
                }
            }
        }
        for r in reg.iter().chain(&cmp) {
            assert_eq!(r.estimator_errors, 0, "{name} seed {}", r.seed);
            assert!(r.estimation_error_mm.std.iter().all(|v| v.is_finite()));
        }
    }
    assert!(
        failures.is_empty(),
        "Table 8.4 acceptance failures:\n{}",
        failures.join("\n")
    );
}

/// The same experiments with the noise realized by App. A's closed form per microphone
/// (`RealizationCovariance::AppendixAPerMicrophone`): the thesis's single values, regular and
/// compensated, NC1 and NC2, lie within mean +- 3 sd of our seeds, the compensated ones also
/// inside [min, max] (with the exact realization four compensated values lie above our
/// maximum).
#[test]
fn table_8_4_with_appendix_a_realization() {
    use ultrapose_turbulence::realize::RealizationCovariance;
    let mut failures = Vec::new();
    let mut ratios = Vec::new();
    for (name, reg1, cmp1, nc2) in TABLE_8_4_STD {
        let mut cfg = open_loop_preset(name).unwrap();
        cfg.realization_covariance = RealizationCovariance::AppendixAPerMicrophone;
        let runs = run_open_loop_seeds(&cfg, 0..SEEDS).unwrap();
        let (reg, cmp): (Vec<_>, Vec<_>) = runs.into_iter().unzip();
        println!("{name} (App. A realization): {SEEDS} seeds");
        for ax in 0..3 {
            let (r, c) = (axis(&reg, ax, true), axis(&cmp, ax, true));
            let xyz = ["x", "y", "z"][ax];
            println!("  {xyz} STD reg  {}", r.line());
            println!("  {xyz} STD cmp  {}", c.line());
            let mut singles = vec![("NC1 reg", reg1[ax], &r), ("NC1 cmp", cmp1[ax], &c)];
            if let Some((r2, c2)) = nc2 {
                singles.push(("NC2 reg", r2[ax], &r));
                singles.push(("NC2 cmp", c2[ax], &c));
            }
            for (what, v, d) in singles {
                let inside = v >= d.min() && v <= d.max();
                let z = (v - d.mean()) / d.sd();
                println!(
                    "    thesis {what} {v:.3} mm: {} our [min, max], {z:+.1} sd",
                    if inside { "inside" } else { "OUTSIDE" }
                );
                if what.ends_with("cmp") {
                    ratios.push(v / d.mean());
                }
                // Regular as in `table_8_4_over_seeds` (mean +- 3 sd: TC2's NC2 y, 0.078 mm,
                // lies below our smallest of 100 seeds with either realization); compensated
                // also inside [min, max].
                let compensated = what.ends_with("cmp");
                if z.abs() > 3.0 || (compensated && !inside) {
                    failures.push(format!(
                        "{name} {xyz}: thesis {what} {v} vs ours mean {:.4} sd {:.4} [{:.4}, {:.4}]",
                        d.mean(),
                        d.sd(),
                        d.min(),
                        d.max()
                    ));
                }
            }
        }
        for r in reg.iter().chain(&cmp) {
            assert_eq!(r.estimator_errors, 0, "{name} seed {}", r.seed);
        }
    }
    let mean_ratio = ratios.iter().sum::<f64>() / ratios.len() as f64;
    println!("thesis compensated / our mean: {mean_ratio:.2} on average");
    assert!(
        failures.is_empty(),
        "Table 8.4 with App. A realization:\n{}",
        failures.join("\n")
    );
}

#[test]
fn deterministic_per_seed() {
    let cfg = open_loop_preset("ekf-tc4-kp2-nc1").unwrap();
    let a = run_open_loop_seeds(&cfg, [7]).unwrap();
    let b = run_open_loop_seeds(&cfg, [7]).unwrap();
    assert_eq!(a, b);
    let c = run_open_loop_seeds(&cfg, [8]).unwrap();
    assert_ne!(a[0].0.estimation_error_mm, c[0].0.estimation_error_mm);
}

/// Issue 7 robustness: a microphone blocked for 10 s, or a +1 ms outlier (0.34 m of range),
/// does not make the EKF diverge. Bounds: during the blockage the unobserved axis (x for
/// microphone 0 on +x) continues with the estimated rate for 10 s while the true kinematic
/// error curves, by up to 0.5 |e_ddot| T^2 = 0.5 * 2.4e-5 m/s^2 * (10 s)^2 = 1.2 mm (TC1-KP1:
/// 1.5 mm at 0.126 rad/s), plus the noise (0.3 mm max), so we allow 2 mm there; after the channel returns, the error
/// must be back to the regular level (STD within 1.5x of the fault-free run, max < 0.5 mm).
#[test]
fn missing_channel_and_outlier_do_not_diverge() {
    let cfg = open_loop_preset("ekf-tc1-kp1-nc1").unwrap();
    let clean = &run_open_loop_with(&cfg, &[false], &[]).unwrap()[0];
    let outlier = &run_open_loop_with(
        &cfg,
        &[false],
        &[ChannelFault::Outlier {
            mic: 1,
            time_s: 20.0,
            offset_s: 1e-3,
        }],
    )
    .unwrap()[0];
    println!("clean   {:?}", clean.estimation_error_mm);
    println!("outlier {:?}", outlier.estimation_error_mm);
    assert_eq!(outlier.rejected, 1, "the outlier is gated");
    for ax in 0..3 {
        // One reading fewer out of 9000 moves the statistics by micrometres at most.
        assert!(
            (outlier.estimation_error_mm.std[ax] - clean.estimation_error_mm.std[ax]).abs() < 1e-3
        );
    }
    // Blocked 20-30 s; statistics over the whole run and after recovery (from 35 s).
    let fault = [ChannelFault::Missing {
        mic: 0,
        from_s: 20.0,
        to_s: 30.0,
    }];
    let whole = &run_open_loop_with(&cfg, &[false], &fault).unwrap()[0];
    let mut late = cfg.clone();
    late.warmup_s = 35.0;
    let after = &run_open_loop_with(&late, &[false], &fault).unwrap()[0];
    let after_clean = &run_open_loop_with(&late, &[false], &[]).unwrap()[0];
    println!("blocked whole {:?}", whole.estimation_error_mm);
    println!("blocked after {:?}", after.estimation_error_mm);
    assert_eq!(whole.missing, 500);
    assert!(whole.estimation_error_mm.max.iter().all(|v| *v < 2.0));
    for ax in 0..3 {
        assert!(after.estimation_error_mm.max[ax] < 0.5);
        assert!(
            after.estimation_error_mm.std[ax]
                < 1.5 * after_clean.estimation_error_mm.std[ax] + 0.01
        );
    }
}

/// Sensor fusion in the open-loop experiment (Sec. 8.3.3): exact vision fixes of the true
/// position every 0.5 s (TC1-KP1-NC1, regular) keep the estimation error far below its
/// regular size (the covariance analysis gives an STD below 0.033 mm for about 0.5 s after a
/// fix); fixes arriving 10 samples (0.2 s) late and replayed give nearly the same. Tolerances:
/// fixed STD below half the unfixed one; late within 30 % of undelayed.
#[test]
fn exact_fixes_reduce_the_error_also_when_late() {
    use ultrapose_estimation::PositionFix;
    use ultrapose_kinematics::Puma600;
    use ultrapose_sim::open_loop::{SensorConfig, UltrasoundSensor};
    use ultrapose_sim::{MeasurementInput, PositionMeasurement, Trajectory};

    let cfg = open_loop_preset("ekf-tc1-kp1-nc1").unwrap();
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&cfg.errors);
    let traj = Trajectory::Circle(cfg.circle);
    let run = |fix_every: Option<usize>, late: usize| -> f64 {
        let sc = SensorConfig::thesis_circle(&cfg.circle, cfg.noise_set, 3, 4.8e-10, false, 30.0)
            .unwrap();
        let mut sensor = UltrasoundSensor::new(sc).unwrap();
        let mut trues = Vec::new();
        let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0.0);
        for k in 0..1500usize {
            let t = k as f64 * 0.02;
            let q = nominal
                .inverse_ignoring_limits(&traj.sample(t).position, cfg.configuration)
                .unwrap();
            let y = truth.forward(&q);
            trues.push(y);
            let input = MeasurementInput {
                tick: k as u64,
                time_s: t,
                true_position: y,
                joints: q,
                nominal_position: nominal.forward(&q),
            };
            let mut est = sensor.measure(&input).unwrap();
            if let Some(every) = fix_every
                && k >= late
                && (k - late).is_multiple_of(every)
                && k > 100
            {
                let fix = PositionFix {
                    age_samples: late,
                    ..PositionFix::exact(trues[k - late])
                };
                sensor.estimator_mut().apply_fix(&fix).unwrap();
                est = sensor
                    .estimator()
                    .ekf()
                    .position(sensor.estimator().ekf_state(), &input.nominal_position);
            }
            if t >= 5.0 {
                let e = est.y - y.y;
                sum += e;
                sum2 += e * e;
                n += 1.0;
            }
        }
        ((sum2 / n) - (sum / n).powi(2)).sqrt() * 1e3
    };
    let none = run(None, 0);
    let fixed = run(Some(25), 0);
    let late = run(Some(25), 10);
    println!(
        "y STD: no fixes {none:.4} mm, fixes every 0.5 s {fixed:.4} mm, 0.2 s late {late:.4} mm"
    );
    assert!(fixed < 0.5 * none);
    assert!(late < 1.3 * fixed + 0.005 && late < 0.5 * none);
}
