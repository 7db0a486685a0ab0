//! Steps and drifts of the air temperature (faults `TemperatureStep`, `TemperatureDrift` of
//! `ultrapose_sim::faults`; (1.4)) in the open-loop experiments of Sec. 8.3.1: the reference
//! filter detects the change on its readings and re-estimates the atmosphere (Sec. 7.2.2,
//! "Changes of the air" of `ReferenceFilter`), the estimate recovers, the samples it
//! cannot vouch for are flagged, and the estimator's error covariance
//! (`UltrasoundEstimator::error_covariance_m2`) covers the error of every sample that is not
//! flagged.
//!
//! Bounds: "pre-step STD" is the RMS of the error norm from the warm-up to the step (0.15 mm
//! on TC1-KP1-NC1, seed 0). The NEES check: `e^T P^-1 e <= 25` (the error within 5 sigma of
//! the reported covariance) at every sample that is not flagged; a chi-square of 3 degrees
//! of freedom exceeds 25 with probability 1.6e-5 (the largest NEES over the 636,080 samples
//! of the fault-free runs below is 17.5). Before the detection a 2 K step left the error at 0.39 mm
//! 30 s later, 20 K gave 40-76 mm for the rest of the run and a 1 K/s drift 65 mm.

use nalgebra::{Matrix3, Point3, Vector3};
use ultrapose_estimation::AtmosphereStatus;
use ultrapose_sim::engine::{MeasurementInput, PositionMeasurement};
use ultrapose_sim::faults::{Fault, FaultSchedule};
use ultrapose_sim::open_loop::{
    OpenLoopConfig, UltrasoundSensor, open_loop_preset, qa_for_rule, sensor_config,
};
use ultrapose_sim::{Puma600, Trajectory};

struct Sample {
    t: f64,
    err: Vector3<f64>,
    cov: Matrix3<f64>,
    status: AtmosphereStatus,
}

impl Sample {
    fn nees(&self) -> f64 {
        self.cov
            .try_inverse()
            .map(|i| (self.err.transpose() * i * self.err)[(0, 0)])
            .unwrap_or(f64::INFINITY)
    }
    fn err_mm(&self) -> f64 {
        self.err.norm() * 1e3
    }
}

fn scenario(preset: &str, seed: Option<u64>, duration_s: f64) -> OpenLoopConfig {
    let mut c = open_loop_preset(preset).unwrap();
    c.duration_s = duration_s;
    if let Some(s) = seed {
        c.seed = s;
    }
    c
}

/// Runs the open-loop experiment with `faults` and returns every sample after the warm-up
/// with its error, the estimator's error covariance and its flags; and the sensor.
fn run(config: &OpenLoopConfig, faults: Vec<Fault>) -> (Vec<Sample>, UltrasoundSensor) {
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&config.errors);
    let traj = Trajectory::Circle(config.circle);
    let n = (config.duration_s / config.sample_period_s).round() as usize + 1;
    let mut joints = Vec::with_capacity(n);
    let mut true_m: Vec<Point3<f64>> = Vec::with_capacity(n);
    let mut nominal_m: Vec<Point3<f64>> = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * config.sample_period_s;
        let q = nominal
            .inverse_ignoring_limits(&traj.sample(t).position, config.configuration)
            .unwrap();
        joints.push(q);
        true_m.push(truth.forward(&q));
        nominal_m.push(nominal.forward(&q));
    }
    let qa = qa_for_rule(
        config.qa_rule,
        &traj,
        &true_m,
        &nominal_m,
        config.sample_period_s,
    )
    .unwrap();
    let sc = sensor_config(config, qa, config.compensated).unwrap();
    let mut sensor = UltrasoundSensor::new(sc).unwrap();
    sensor
        .set_fault_schedule(FaultSchedule::with_slip_recovery(faults))
        .unwrap();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * config.sample_period_s;
        let y = sensor.measure(&MeasurementInput {
            tick: k as u64,
            time_s: t,
            true_position: true_m[k],
            joints: joints[k],
            nominal_position: nominal_m[k],
        });
        assert_eq!(sensor.errors(), 0, "{:?}", sensor.last_error());
        let Some(y) = y else { continue };
        if t + 1e-9 < config.warmup_s {
            continue;
        }
        let est = sensor.estimator();
        out.push(Sample {
            t,
            err: y - true_m[k],
            cov: est.error_covariance_m2(),
            status: est.atmosphere_status(),
        });
    }
    (out, sensor)
}

/// RMS of the error norm before `t_s`, mm.
fn rms_before(r: &[Sample], t_s: f64) -> f64 {
    let e: Vec<f64> = r.iter().filter(|s| s.t < t_s).map(Sample::err_mm).collect();
    (e.iter().map(|e| e * e).sum::<f64>() / e.len() as f64).sqrt()
}

/// The NEES check over a run: no sample that is not flagged has its error beyond 5 sigma of
/// the reported covariance. Returns the largest NEES of those samples.
fn assert_covered(r: &[Sample], what: &str) -> f64 {
    let mut worst: f64 = 0.0;
    for s in r.iter().filter(|s| !s.status.flagged()) {
        let nees = s.nees();
        assert!(
            nees <= 25.0,
            "{what}: t {:.2} s: error {:.3} mm, NEES {nees:.1} without a flag",
            s.t,
            s.err_mm()
        );
        worst = worst.max(nees);
    }
    worst
}

/// Steps of 2 K and 5 K (both signs; at a reference update and between two), three seeds:
/// 5 s after the step the error stays within 3x its pre-step STD for the rest of the run
/// (30 s), and the NEES check holds over the whole run. The change is detected at the first
/// reference update that sees it, and the samples between the step and that update (the EKF
/// gates every reading: they disagree with the atmosphere) are flagged. (A 5 K step, 25
/// us/m, is close to one carrier period on the 1 m rays, so the sensor's slip recovery takes
/// most of it before the EKF sees it.)
#[test]
fn steps_up_to_5_k_recover_within_5_s() {
    for seed in [0u64, 1, 2] {
        let c = scenario("ekf-tc1-kp1-nc1", Some(seed), 60.0);
        for at_s in [30.0, 30.1] {
            for delta_c in [2.0, -2.0, 5.0, -5.0] {
                let what = format!("seed {seed}, {delta_c} K at {at_s} s");
                let (r, sensor) = run(&c, vec![Fault::TemperatureStep { at_s, delta_c }]);
                let pre = rms_before(&r, at_s);
                let after = r
                    .iter()
                    .filter(|s| s.t >= at_s + 5.0)
                    .map(Sample::err_mm)
                    .fold(0.0, f64::max);
                let nees = assert_covered(&r, &what);
                println!(
                    "{what}: pre-step RMS {pre:.3} mm, max after 5 s {after:.3} mm, changes {}, \
                     flagged {}, max NEES unflagged {nees:.1}",
                    sensor.atmosphere_changes(),
                    sensor.atmosphere_flagged_samples()
                );
                assert!(
                    after <= 3.0 * pre,
                    "{what}: {after:.3} mm vs pre-step {pre:.3} mm"
                );
                assert_eq!(sensor.atmosphere_changes(), 1, "{what}");
                // Detected at the first reference update at or after the step (2 Hz).
                let detected = r.iter().find(|s| s.status.change.is_some()).unwrap().t;
                let due = (at_s * 2.0).ceil() / 2.0;
                assert!(
                    (detected - due).abs() < 1e-9,
                    "{what}: detected at {detected}"
                );
            }
        }
    }
}

/// A 20 K step (100 us/m, 34 mm on a 1 m ray): every sample between the step and the
/// reference update that sees it is flagged (all readings rejected, the estimate a
/// prediction) or covered (see below), the change is reported with its size, and 5 s later
/// the error is within 3x its pre-step STD; the NEES check holds. Three seeds, both signs.
#[test]
fn a_20_k_step_is_flagged_until_the_atmosphere_follows() {
    for seed in [0u64, 1, 2] {
        let c = scenario("ekf-tc1-kp1-nc1", Some(seed), 60.0);
        for delta_c in [20.0, -20.0] {
            let what = format!("seed {seed}, {delta_c} K");
            let (r, sensor) = run(
                &c,
                vec![Fault::TemperatureStep {
                    at_s: 30.1,
                    delta_c,
                }],
            );
            let pre = rms_before(&r, 30.1);
            // +20 K: the readings are 100 us/m short, all rejected until the reference
            // update. -20 K (106 us/m long, 4.2 carrier periods on the 1 m rays): the slip
            // recovery takes the step for slips of 4 periods and the EKF accepts the rest
            // (0.27 mm at most, within the NEES check below), so those are not all flagged.
            if delta_c > 0.0 {
                for s in r.iter().filter(|s| s.t >= 30.1 - 1e-9 && s.t < 30.5 - 1e-9) {
                    assert!(s.status.all_rejected, "{what}: t {:.2} not flagged", s.t);
                }
            }
            let change = r
                .iter()
                .find_map(|s| s.status.change.map(|c| (s.t, c)))
                .unwrap();
            assert!((change.0 - 30.5).abs() < 1e-9, "{what}: {}", change.0);
            assert!(
                (change.1.temperature_change_k - delta_c).abs() < 0.05 * delta_c.abs(),
                "{what}: {:?}",
                change.1
            );
            let after = r
                .iter()
                .filter(|s| s.t >= 35.1)
                .map(Sample::err_mm)
                .fold(0.0, f64::max);
            let during = r
                .iter()
                .filter(|s| s.t >= 30.1 && s.t < 35.1)
                .map(Sample::err_mm)
                .fold(0.0, f64::max);
            let nees = assert_covered(&r, &what);
            println!(
                "{what}: pre-step RMS {pre:.3} mm, max in the 5 s after {during:.3} mm, max \
                 after {after:.3} mm, flagged {}, max NEES unflagged {nees:.1}",
                sensor.atmosphere_flagged_samples()
            );
            assert!(after <= 3.0 * pre, "{what}: {after:.3} mm vs {pre:.3} mm");
            assert_eq!(sensor.atmosphere_changes(), 1, "{what}");
            let w: Vec<String> = sensor
                .atmosphere_warnings()
                .iter()
                .map(|w| w.to_string())
                .collect();
            assert_eq!(w.len(), 2, "{w:?}");
            assert!(w[0].starts_with("the air changed at 30.50 s"), "{w:?}");
            assert!(w[1].contains("are flagged"), "{w:?}");
        }
    }
}

/// A drift of 1 K/s for 10 s (5 us/m per second; the air 10 K warmer at its end): followed,
/// with the error bounded by 1.5 mm throughout (the reference filter re-estimates `n_r` at
/// every 2 Hz update; between two the air moves 2.5 us/m, 0.9 mm of range on a 1 m ray),
/// the samples from the first detection to the end of the drift flagged, the NEES check
/// holding, and 5 s after the drift the error within 3x its pre-drift STD.
#[test]
fn a_drift_of_1_k_per_s_is_followed_and_flagged() {
    for seed in [0u64, 1, 2] {
        let c = scenario("ekf-tc1-kp1-nc1", Some(seed), 60.0);
        let what = format!("seed {seed}");
        let (r, sensor) = run(
            &c,
            vec![Fault::TemperatureDrift {
                from_s: 30.0,
                to_s: 40.0,
                rate_c_per_s: 1.0,
            }],
        );
        let pre = rms_before(&r, 30.0);
        let during = r
            .iter()
            .filter(|s| s.t >= 30.0 && s.t < 40.0)
            .map(Sample::err_mm)
            .fold(0.0, f64::max);
        let after = r
            .iter()
            .filter(|s| s.t >= 45.0)
            .map(Sample::err_mm)
            .fold(0.0, f64::max);
        let first = r.iter().find(|s| s.status.change.is_some()).unwrap().t;
        for s in r.iter().filter(|s| s.t >= first && s.t < 40.0) {
            assert!(s.status.flagged(), "{what}: t {:.2} not flagged", s.t);
        }
        let nees = assert_covered(&r, &what);
        println!(
            "{what}: pre RMS {pre:.3} mm, max during {during:.3} mm, max after 5 s {after:.3} \
             mm, first change {first:.2} s, changes {}, flagged {}, max NEES unflagged {nees:.1}",
            sensor.atmosphere_changes(),
            sensor.atmosphere_flagged_samples()
        );
        assert!(first <= 30.5 + 1e-9, "{what}: {first}");
        assert!(during < 1.5, "{what}: {during:.3} mm");
        assert!(after <= 3.0 * pre, "{what}: {after:.3} mm vs {pre:.3} mm");
        assert!(sensor.atmosphere_changes() >= 15, "{what}");
    }
}

/// The thesis's experiments without faults: no change detected, no sample flagged, and the
/// NEES check holds: the four TC1/TC2 presets (NC1, NC2 of Table 8.3), regular and
/// compensated, 10 seeds each (the full preset durations, 62 s and 260 s: 80 runs, 3.6 hours
/// of simulated time, 25,760 reference updates). The numbers of `ultrapose reproduce
/// --check` (Table 8.4, the complete system) are unchanged by the detection.
#[test]
fn thesis_experiments_raise_no_flag_and_are_covered() {
    let mut worst: f64 = 0.0;
    let mut samples = 0;
    for preset in [
        "ekf-tc1-kp1-nc1",
        "ekf-tc1-kp1-nc2",
        "ekf-tc2-kp1-nc1",
        "ekf-tc2-kp1-nc2",
    ] {
        for compensated in [false, true] {
            for seed in 0..10u64 {
                let mut c = open_loop_preset(preset).unwrap();
                c.seed += seed;
                c.compensated = compensated;
                let what = format!("{preset} compensated {compensated} seed {}", c.seed);
                let (r, sensor) = run(&c, vec![]);
                assert_eq!(sensor.atmosphere_changes(), 0, "{what}");
                assert_eq!(sensor.atmosphere_flagged_samples(), 0, "{what}");
                worst = worst.max(assert_covered(&r, &what));
                samples += r.len();
            }
        }
    }
    println!("{samples} samples, largest NEES {worst:.1}");
}
