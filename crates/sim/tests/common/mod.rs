//! Helpers shared by the simulator's fault tests: the shipped user installation with the
//! faults a test gives, the closed loop with each sample's error, stated error covariance and
//! flags logged, and the offline tracker (`ultrapose track`'s) on a recording.
//!
//! The standard: an estimator may lose accuracy under a fault, but it never reports a small
//! covariance for a wrong answer. A sample is confidently wrong when its NEES `e^T P^-1 e`
//! with the reported error covariance `P` is 25 or more (5 sigma; a chi-square of 3 degrees
//! of freedom exceeds it with probability 1.5e-5) and it is not flagged.
// Each test file uses a subset of these.
#![allow(dead_code)]

use nalgebra::{Matrix3, Point3, Vector3};
use ultrapose_estimation::tracking::{
    InstallationSetup, TrackOutput, TrackStatus, Tracker, TrackerConfig, TrackerInput,
};
use ultrapose_kinematics::Puma600;
use ultrapose_sim::engine::{
    FAULT_AFTER_WINDOW_S, MeasurementInput, PositionMeasurement, RunOutput,
};
use ultrapose_sim::faults::{FaultSchedule, NEES_BOUND, fault_reports};
use ultrapose_sim::open_loop::UltrasoundSensor;
use ultrapose_sim::recording::SensorRecording;
use ultrapose_sim::{Scenario, Simulation};

/// The shipped user installation (`docs/examples/user-installation.toml`: four
/// microphones, one reference sender, the robot holding for 2 s and then moving its wrist
/// along a line) without its faults, followed by `faults` (TOML tables).
pub fn installation(faults: &str) -> Scenario {
    let path = format!(
        "{}/../../docs/examples/user-installation.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let base = &text[..text.find("[[sensor.fault]]").unwrap()];
    parse(&format!("{base}\n{faults}"))
}

/// The microphones of the shipped user installation, and a fifth one above the far corner
/// of the work area (m).
pub const FIVE_MICROPHONES: &str =
    "[[1.5, 0.2, 0.8], [0.5, 1.3, 0.9], [-0.4, 0.1, 1.0], [0.5, -0.9, 1.6], [1.3, 1.1, 1.5]]";

/// [`installation`] with the microphones `microphones_m` (a TOML array of points, m).
pub fn installation_with_microphones(microphones_m: &str, faults: &str) -> Scenario {
    let path = format!(
        "{}/../../docs/examples/user-installation.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let base = &text[..text.find("[[sensor.fault]]").unwrap()];
    let start = base.find("microphones_m = ").unwrap();
    let end = start + base[start..].find('\n').unwrap();
    parse(&format!(
        "{}microphones_m = {microphones_m}{}\n{faults}",
        &base[..start],
        &base[end..]
    ))
}

/// A scenario from its TOML text.
pub fn parse(text: &str) -> Scenario {
    Scenario::from_toml_str(text, "test.toml", &|_| Err("no files".into())).unwrap()
}

/// The tracker's flags: readings that disagree, an unverified estimate, an inconsistent
/// start, fewer than three readings.
pub fn flagged(o: &TrackOutput) -> bool {
    o.inconsistent_readings || o.unverified || o.inconsistent_start || o.degraded_observability
}

/// NEES of `o`'s position against `truth` with its stated error covariance.
pub fn nees(o: &TrackOutput, truth: &Point3<f64>) -> f64 {
    nees_of(&(o.position_m - truth), &o.error_covariance_m2)
}

/// `e^T P^-1 e` (infinite for a singular `P`).
pub fn nees_of(e: &Vector3<f64>, p: &Matrix3<f64>) -> f64 {
    p.try_inverse()
        .map_or(f64::INFINITY, |i| (e.transpose() * i * e)[(0, 0)])
}

/// One sample of the closed loop after its first estimate: time s, error m, reported error
/// covariance m^2, flagged.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub t: f64,
    pub err: Vector3<f64>,
    pub cov: Matrix3<f64>,
    pub flagged: bool,
}

impl Sample {
    pub fn nees(&self) -> f64 {
        nees_of(&self.err, &self.cov)
    }
}

/// What a run gave over the samples of a window.
#[derive(Debug)]
pub struct Summary {
    pub samples: usize,
    pub rms_mm: f64,
    pub max_mm: f64,
    /// Samples flagged; unflagged samples with a NEES of 25 or more; the largest NEES of an
    /// unflagged sample; the largest error of an unflagged sample, mm.
    pub flagged: usize,
    pub overconfident: usize,
    pub worst_unflagged_nees: f64,
    pub max_unflagged_mm: f64,
}

/// The [`Summary`] of the samples of `r` in `[from_s, to_s)`.
pub fn summary(r: &[Sample], from_s: f64, to_s: f64) -> Summary {
    let w: Vec<&Sample> = r.iter().filter(|s| (from_s..to_s).contains(&s.t)).collect();
    let e2: f64 = w.iter().map(|s| s.err.norm_squared()).sum();
    let unflagged = || w.iter().filter(|s| !s.flagged);
    Summary {
        samples: w.len(),
        rms_mm: (e2 / w.len().max(1) as f64).sqrt() * 1e3,
        max_mm: w.iter().map(|s| s.err.norm() * 1e3).fold(0.0, f64::max),
        flagged: w.iter().filter(|s| s.flagged).count(),
        overconfident: unflagged().filter(|s| s.nees() >= NEES_BOUND).count(),
        worst_unflagged_nees: unflagged().map(|s| s.nees()).fold(0.0, f64::max),
        max_unflagged_mm: unflagged().map(|s| s.err.norm() * 1e3).fold(0.0, f64::max),
    }
}

/// The unflagged samples of `r` whose NEES is 25 or more: (time s, error mm, NEES), the
/// first five.
pub fn overconfident(r: &[Sample]) -> Vec<(f64, f64, f64)> {
    r.iter()
        .filter(|s| !s.flagged && s.nees() >= NEES_BOUND)
        .map(|s| (s.t, s.err.norm() * 1e3, s.nees()))
        .take(5)
        .collect()
}

/// The sensor in the closed loop, logging each sample.
struct Logged {
    sensor: UltrasoundSensor,
    samples: Vec<Sample>,
}

impl PositionMeasurement for Logged {
    fn measure(&mut self, input: &MeasurementInput) -> Option<Point3<f64>> {
        let y = self.sensor.measure(input)?;
        let (cov, flagged) = if let Some(o) = self.sensor.last_track_output() {
            let flagged = flagged(o) || o.atmosphere.flagged();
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

/// A closed-loop run with each sample logged.
pub struct LoggedRun {
    /// The run, with the fault reports and counts of `Simulation::run_seeded`.
    pub out: RunOutput,
    /// Every sample with an estimate.
    pub samples: Vec<Sample>,
}

/// Runs `scenario` with `seed` as `Simulation::run_seeded` does (the same run: sensor,
/// faults, the fault windows' reports and counts), with the tracker in the loop when
/// `tracked`; each sample logged.
pub fn run_logged(scenario: Scenario, seed: u64, tracked: bool) -> LoggedRun {
    let sim = Simulation::new(scenario).unwrap();
    let config = sim.sensor_config(seed).unwrap().unwrap();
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
    let mut out = sim.run(&mut logged).unwrap();
    assert_eq!(
        logged.sensor.errors(),
        0,
        "{:?}",
        logged.sensor.last_error()
    );
    out.summary.fault_counts = Some(logged.sensor.fault_counts());
    out.summary.faults = fault_reports(
        &setup.faults,
        &out.series,
        FAULT_AFTER_WINDOW_S,
        sim.scenario().controller.design.sample_period_s(),
    );
    LoggedRun {
        out,
        samples: logged.samples,
    }
}

/// One tracked sample of a recording: its time s, the tracker's output, the truth m.
pub struct TrackedSample {
    pub t: f64,
    pub out: TrackOutput,
    pub truth: Point3<f64>,
}

impl TrackedSample {
    /// The sample as the closed loop's [`Sample`] (flagged: the tracker's flags, or the
    /// air distrusted when `air_flags`).
    pub fn sample(&self, air_flags: bool) -> Sample {
        Sample {
            t: self.t,
            err: self.out.position_m - self.truth,
            cov: self.out.error_covariance_m2,
            flagged: flagged(&self.out) || (air_flags && self.out.atmosphere.flagged()),
        }
    }
}

/// Tracks `rec` as `ultrapose track` does (with `--joints` when `joints`): the samples
/// after the first fix, and the tracker's per-channel innovations of each (see
/// [`Tracker::innovations`]).
pub fn track_recording(
    sim: &Simulation,
    rec: &SensorRecording,
    joints: bool,
) -> Vec<TrackedSample> {
    track_recording_with(sim, rec, joints, |_, _| {})
}

/// As [`track_recording`], calling `each(tracker, output)` after every sample.
pub fn track_recording_with(
    sim: &Simulation,
    rec: &SensorRecording,
    joints: bool,
    mut each: impl FnMut(&Tracker, &TrackOutput),
) -> Vec<TrackedSample> {
    let ts = rec.sample_period_s();
    let mut setup = InstallationSetup::new(
        rec.microphones_m().to_vec(),
        rec.tof_std_at_1m_s(),
        *rec.atmosphere(),
    );
    setup.references = rec.references_m().to_vec();
    setup.reference_period_s = f64::from(rec.reference_period_samples()) * ts;
    setup.n_r_pseudo_noise = rec.n_r_pseudo_noise();
    setup.sample_period_s = ts;
    // With the joints the state is the kinematic error (the simulation's q_a); without, the
    // sender's own motion (the tracker's default q_a, as `track` without --joints).
    if joints {
        setup.qa_m2_per_s3 = sim.qa_m2_per_s3().unwrap();
    }
    setup.compensate = true;
    setup.robot_nominals = joints;
    let mut tracker = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let robot = Puma600::nominal();
    let mut refs = rec.reference_pulses().iter().enumerate().peekable();
    let mut out = Vec::with_capacity(rec.samples().len());
    for (k, s) in rec.samples().iter().enumerate() {
        let nominal: Point3<f64> = robot.forward(&s.joints_rad);
        let o = tracker
            .step(&TrackerInput {
                time_s: s.emission_time_s,
                tof_s: rec.moving_tof_s(k),
                reference_tof_s: None,
                nominal_m: joints.then_some(nominal),
            })
            .unwrap();
        each(&tracker, &o);
        // The reference pulses of this frame follow the moving one.
        while let Some((j, p)) = refs.next_if(|(_, p)| p.tick == s.tick) {
            tracker
                .push_reference(p.reference, p.emission_time_s, rec.reference_tof_s(j))
                .unwrap();
        }
        if o.status == TrackStatus::Initializing {
            continue;
        }
        out.push(TrackedSample {
            t: s.time_s,
            out: o,
            truth: s.true_position_m,
        });
    }
    out
}
