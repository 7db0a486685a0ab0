//! Recordings of the simulator for the library's tests: the user installation of
//! `docs/examples/user-installation.toml` (four microphones, one reference sender, a PUMA 600
//! moving the sender along a line) with the faults a test gives, as an [`Installation`] built
//! from values, the measurements as CSV in memory, the joints file and the truth.

#![allow(dead_code)]

use std::collections::HashMap;

use nalgebra::{Matrix3, Point3, Vector3};
use ultrapose_acoustics::multilateration::TofModel;
use ultrapose_ingest::setup::{Mics, References};
use ultrapose_installation::simulated_recording::{RecordingFileOptions, recording_files};
use ultrapose_installation::{Installation, Joints, Measurements, TrackingOptions};
use ultrapose_sim::{Scenario, SensorRecording, Simulation};

/// A simulated recording.
pub struct Recorded {
    pub recording: SensorRecording,
    /// The microphones, atmosphere and reference sender of the run.
    pub installation: Installation,
    /// `measurements.csv` (moving sender `S`, reference `R1`).
    pub csv: Vec<u8>,
    /// `joints.csv`.
    pub joints: String,
    /// The simulator's `q_a`, m^2/s^3.
    pub qa_m2_per_s3: f64,
    /// The true position of each moving pulse by the bits of its emission time, m.
    pub truth: HashMap<u64, Point3<f64>>,
    /// The simulated estimator's error, RMS over the axes, mm.
    pub sim_rms_mm: f64,
}

/// The user installation's scenario without its faults, with `faults` (TOML) instead.
pub fn scenario_text(faults: &str) -> String {
    let text = std::fs::read_to_string(format!(
        "{}/../../docs/examples/user-installation.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let base = &text[..text.find("[[sensor.fault]]").unwrap()];
    format!("{base}\n{faults}")
}

/// Simulates the user installation with `faults` and records it.
pub fn record(faults: &str) -> Recorded {
    let text = scenario_text(faults);
    let scenario =
        Scenario::from_toml_str(&text, "user-installation.toml", &|_| Err("no files".into()))
            .unwrap();
    let seed = scenario.seed;
    let simulation = Simulation::new(scenario).unwrap();
    let qa_m2_per_s3 = simulation.qa_m2_per_s3().unwrap();
    let (output, recording) = simulation.run_seeded_recorded(seed).unwrap();
    let recording = recording.unwrap();
    let sim_rms_mm = output
        .summary
        .estimation_error_mm
        .rms
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    let names: Vec<String> = (1..=recording.microphones_m().len())
        .map(|i| format!("M{i}"))
        .collect();
    let per_mic = recording.microphone_reading_std_s();
    let rms = (per_mic.iter().map(|v| v * v).sum::<f64>() / per_mic.len() as f64).sqrt();
    let mics = Mics {
        names: names.clone(),
        positions_m: recording.microphones_m().to_vec(),
        sigmas_s: vec![rms; names.len()],
        model: TofModel::InverseSpeed {
            model: *recording.atmosphere(),
            hardware_delay_s: 0.0,
        },
    };
    let references = References {
        names: (1..=recording.references_m().len())
            .map(|j| format!("R{j}"))
            .collect(),
        positions: recording.references_m().to_vec(),
        period_s: recording.sample_period_s() * f64::from(recording.reference_period_samples()),
        n_r_pseudo_noise: recording.n_r_pseudo_noise(),
    };
    let installation = Installation::new(mics).with_references(references);
    // The files `simulate --record` writes, from the library that writes them.
    let options = RecordingFileOptions {
        written_by: "the library's tests",
        joints: true,
    };
    let mut files: HashMap<&str, Vec<u8>> = recording_files(&recording, &options)
        .unwrap()
        .into_iter()
        .collect();
    let csv = files.remove("measurements.csv").unwrap();
    let joints = String::from_utf8(files.remove("joints.csv").unwrap()).unwrap();
    let truth = (recording.samples().iter().filter(|r| r.moving_pulse))
        .map(|r| (r.emission_time_s.to_bits(), r.true_position_m))
        .collect();
    Recorded {
        recording,
        installation,
        csv,
        joints,
        qa_m2_per_s3,
        truth,
        sim_rms_mm,
    }
}

impl Recorded {
    /// The options of the recording's README command (`--sample-period-s`, `--qa-m2-per-s3`,
    /// `--compensate`).
    pub fn options(&self) -> TrackingOptions {
        TrackingOptions {
            sample_period_s: self.recording.sample_period_s(),
            qa_m2_per_s3: self.qa_m2_per_s3,
            compensate: true,
            ..TrackingOptions::default()
        }
    }

    /// The measurements, from memory.
    pub fn measurements(&self, options: &TrackingOptions) -> Measurements<'_> {
        Measurements::from_reader(
            std::io::Cursor::new(&self.csv[..]),
            "measurements.csv",
            ultrapose_ingest::Format::Csv,
            options,
        )
        .unwrap()
    }

    /// The joints file, from memory.
    pub fn joints(&self) -> Joints {
        Joints::from_reader(
            std::io::Cursor::new(self.joints.clone().into_bytes()),
            "joints.csv".into(),
        )
        .unwrap()
    }
}

/// The NEES of the error `e` (m) under the covariance `c` (m^2).
pub fn nees(e: Vector3<f64>, c: &Matrix3<f64>) -> f64 {
    c.try_inverse()
        .map_or(f64::INFINITY, |ci| (e.transpose() * ci * e)[(0, 0)])
}
