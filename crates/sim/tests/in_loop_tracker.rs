//! Every fault kind at once on the shipped user installation (four microphones), the
//! simulator's in-loop estimator with the tracker of `ultrapose track` in the loop
//! (`Simulation::set_tracker_in_loop(true)`, `UltrasoundSensor::use_tracker`: its first fix,
//! its screening, exclusion and readmission of faulty channels, its flags and error
//! covariance) and, for comparison, the bare estimators with the sensor's own channel
//! exclusion (the default). The sensor is built and driven as `Simulation::run_seeded` does it,
//! with each sample's flags and error covariance logged.
//!
//! The standard: an estimator may lose accuracy under a fault, but it never reports a small
//! covariance for a wrong answer. A sample is confidently wrong when its NEES `e^T P^-1 e`
//! with the reported error covariance `P` is 25 or more (5 sigma; a chi-square of 3 degrees
//! of freedom exceeds it with probability 1.6e-5) and it is not flagged.

use nalgebra::{Matrix3, Point3, Vector3};
use ultrapose_sim::engine::{MeasurementInput, PositionMeasurement};
use ultrapose_sim::faults::FaultSchedule;
use ultrapose_sim::open_loop::UltrasoundSensor;
use ultrapose_sim::{Scenario, Simulation};

/// One sample after the warm-up: time s, error m, reported error covariance m^2, flagged.
struct Sample {
    t: f64,
    err: Vector3<f64>,
    cov: Matrix3<f64>,
    flagged: bool,
}

impl Sample {
    fn nees(&self) -> f64 {
        self.cov
            .try_inverse()
            .map(|i| (self.err.transpose() * i * self.err)[(0, 0)])
            .unwrap_or(f64::INFINITY)
    }
}

/// What a run gave over the samples of `[from_s, to_s)`.
#[derive(Debug)]
struct Summary {
    samples: usize,
    rms_mm: f64,
    max_mm: f64,
    /// Samples flagged; unflagged samples with a NEES of 25 or more; the largest NEES of an
    /// unflagged sample; the largest error of an unflagged sample, mm.
    flagged: usize,
    overconfident: usize,
    worst_unflagged_nees: f64,
    max_unflagged_mm: f64,
}

fn summary(r: &[Sample], from_s: f64, to_s: f64) -> Summary {
    let w: Vec<&Sample> = r.iter().filter(|s| (from_s..to_s).contains(&s.t)).collect();
    let e2: f64 = w.iter().map(|s| s.err.norm_squared()).sum();
    let unflagged = || w.iter().filter(|s| !s.flagged);
    Summary {
        samples: w.len(),
        rms_mm: (e2 / w.len().max(1) as f64).sqrt() * 1e3,
        max_mm: w.iter().map(|s| s.err.norm() * 1e3).fold(0.0, f64::max),
        flagged: w.iter().filter(|s| s.flagged).count(),
        overconfident: unflagged().filter(|s| s.nees() >= 25.0).count(),
        worst_unflagged_nees: unflagged().map(|s| s.nees()).fold(0.0, f64::max),
        max_unflagged_mm: unflagged().map(|s| s.err.norm() * 1e3).fold(0.0, f64::max),
    }
}

/// The shipped user installation (`docs/examples/user-installation.toml`: four
/// microphones, one reference sender, the robot holding for 2 s and then moving its wrist
/// along a line) without its faults, followed by `faults` (TOML tables).
fn installation(faults: &str) -> Scenario {
    let path = format!(
        "{}/../../docs/examples/user-installation.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let base = &text[..text.find("[[sensor.fault]]").unwrap()];
    Scenario::from_toml_str(&format!("{base}\n{faults}"), "test.toml", &|_| {
        Err("no files".into())
    })
    .unwrap()
}

/// Every fault kind at once, overlapping from 14 s to 18 s while the robot holds after its
/// line: M4 silent, M1 blocked, a 370 us echo on M2, a one-period slip on M3, the reference
/// sender lost, a 2 K step and a 0.1 K/s drift of the air (as
/// crates/sim/tests/faults_from_start.rs).
const EVERYTHING: &str = "[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 4\nfrom_s = 14.0\nto_s = 16.5\n\n\
    [[sensor.fault]]\nkind = \"blocked\"\nmicrophones = [1]\nfrom_s = 15.0\nto_s = 16.0\n\n\
    [[sensor.fault]]\nkind = \"multipath\"\nmicrophone = 2\nfrom_s = 14.5\nto_s = 17.5\nextra_tof_s = 370e-6\n\n\
    [[sensor.fault]]\nkind = \"carrier-slip\"\nmicrophone = 3\nfrom_s = 16.0\nto_s = 17.0\nperiods = 1\n\n\
    [[sensor.fault]]\nkind = \"reference-loss\"\nfrom_s = 14.0\nto_s = 18.0\n\n\
    [[sensor.fault]]\nkind = \"temperature-step\"\nat_s = 15.0\ndelta_c = 2.0\n\n\
    [[sensor.fault]]\nkind = \"temperature-drift\"\nfrom_s = 16.0\nto_s = 18.0\nrate_c_per_s = 0.1\n\n";

/// The sensor in the closed loop, logging each sample.
struct Logged {
    sensor: UltrasoundSensor,
    samples: Vec<Sample>,
}

impl PositionMeasurement for Logged {
    fn measure(&mut self, input: &MeasurementInput) -> Option<Point3<f64>> {
        let y = self.sensor.measure(input)?;
        let (cov, flagged) = if let Some(o) = self.sensor.last_track_output() {
            let flagged = o.inconsistent_readings
                || o.unverified
                || o.inconsistent_start
                || o.degraded_observability
                || o.atmosphere.flagged();
            (o.error_covariance_m2, flagged)
        } else {
            let est = self.sensor.estimator();
            (est.error_covariance_m2(), est.atmosphere_status().flagged())
        };
        self.samples.push(Sample {
            t: input.time_s,
            err: y - input.true_position,
            cov,
            flagged,
        });
        Some(y)
    }
}

/// Runs the installation with `faults` (seed 11) as `Simulation::run_seeded` does, with the
/// tracker in the loop when `tracked`.
fn run(faults: &str, tracked: bool) -> Vec<Sample> {
    let sim = Simulation::new(installation(faults)).unwrap();
    let config = sim.sensor_config(11).unwrap().unwrap();
    let setup = sim.scenario().sensor.as_ref().unwrap();
    let mut sensor = UltrasoundSensor::new(config).unwrap();
    if !setup.faults.is_empty() || !setup.slip_recovery {
        sensor
            .set_fault_schedule(FaultSchedule {
                faults: setup.faults.clone(),
                slip_recovery_period_s: setup
                    .slip_recovery
                    .then_some(1.0 / ultrapose_acoustics::hardware::CARRIER_FREQUENCY_HZ),
            })
            .unwrap();
    }
    if tracked {
        sensor.use_tracker().unwrap();
    }
    let mut logged = Logged {
        sensor,
        samples: Vec::new(),
    };
    sim.run(&mut logged).unwrap();
    assert_eq!(
        logged.sensor.errors(),
        0,
        "{:?}",
        logged.sensor.last_error()
    );
    logged.samples
}

/// The bare estimators (the default) under all faults:
/// 5.1 mm RMS and 7.2 mm at most from 14 s to 18 s, 125 of the 200 samples confidently
/// wrong (NEES up to 8e4, nothing flagged). The tracker in the loop: 0.14 mm RMS, 0.24 mm at most (bounds 0.3 and 0.5 mm: five times the fault-free
/// 0.04 mm and its 0.1 mm maximum, for the two microphones that remain for 1 s), 175 samples
/// flagged, no sample confidently wrong; from 18 s on 0.03 mm RMS (the atmosphere stays
/// flagged uncertain after the reference sender's loss and the change of the air: the
/// reference filter's excess variance of `n_r` settles slowly). Without faults the two agree
/// (0.039 mm RMS) and neither flags a sample or is confidently wrong (NEES at most 17).
#[test]
fn overlapping_faults_in_the_loop_are_flagged_and_bounded() {
    for tracked in [false, true] {
        let clean = run("", tracked);
        let what = if tracked { "tracker" } else { "estimator" };
        let c = summary(&clean, 0.0, 1e9);
        println!("{what}, no fault: {c:?}");
        assert_eq!((c.flagged, c.overconfident), (0, 0), "{what}: {c:?}");
        assert!(c.rms_mm < 0.05 && c.max_mm < 0.15, "{what}: {c:?}");
    }
    let r = run(EVERYTHING, true);
    let during = summary(&r, 14.0, 18.0);
    let after = summary(&r, 18.0, 1e9);
    println!("tracker, all faults 14-18 s: {during:?}");
    println!("tracker, all faults, 18 s on: {after:?}");
    assert_eq!(during.samples, 200);
    assert_eq!(during.overconfident, 0, "{during:?}");
    assert!(during.worst_unflagged_nees < 25.0, "{during:?}");
    // The samples not flagged are those with three or more agreeing readings: fault-free
    // accuracy (0.04 mm).
    assert!(during.max_unflagged_mm < 0.1, "{during:?}");
    assert!(during.rms_mm < 0.3 && during.max_mm < 0.5, "{during:?}");
    assert_eq!(after.overconfident, 0, "{after:?}");
    assert!(after.rms_mm < 0.05 && after.max_mm < 0.2, "{after:?}");
    let bare = run(EVERYTHING, false);
    println!(
        "estimator, all faults 14-18 s: {:?}",
        summary(&bare, 14.0, 18.0)
    );
}

/// `Simulation::set_tracker_in_loop(true)` runs the tracker in `run_seeded`'s loop: the
/// fault windows' estimation error under every fault at once is that of the tracker above
/// (below 0.5 mm), where the default bare estimators are millimetres off.
#[test]
fn set_tracker_in_loop_puts_the_tracker_in_run_seeded() {
    let mut sim = Simulation::new(installation(EVERYTHING)).unwrap();
    let worst = |o: &ultrapose_sim::engine::RunOutput| {
        o.summary
            .faults
            .iter()
            .filter_map(|f| f.during.estimation_max_mm)
            .fold(0.0, f64::max)
    };
    let bare = worst(&sim.run_seeded(11).unwrap());
    sim.set_tracker_in_loop(true);
    let tracked = worst(&sim.run_seeded(11).unwrap());
    println!("worst fault-window estimation error: bare {bare:.3} mm, tracker {tracked:.3} mm");
    assert!(tracked < 0.5, "{tracked} mm");
    assert!(bare > 1.0, "{bare} mm");
}
