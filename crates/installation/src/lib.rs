//! # ultrapose-installation
//!
//! The workflows on a real installation of the 3-D ultrasound position sensor of
//! *Taskspace control with a 3D ultrasound position sensor* ("the thesis"): what a person
//! with microphones on a wall, a sender on a robot and a recording runs. The `ultrapose`
//! command line is one front end of this crate; a program is another.
//!
//! | module | answers | thesis |
//! | --- | --- | --- |
//! | [`compare`] | tracked positions against a known truth: error per axis, NEES, flagged and unflagged samples | |
//! | [`description`] | the installation: microphones (`MICS.toml`), reference senders (`REF.toml`), room noise model; the tracker configuration they give | Sec. 7.2, (7.6) |
//! | [`fixes`] | static position fixes with covariance, their diagnosis (inconsistent, likely outlier) and the check of the stated TOF noise against the fixes | (1.2), (7.4), Sec. 7.1 |
//! | [`mic_calibration`] | microphone positions, hardware delay and atmosphere from TOFs at known sender positions, and the report: gradient test, reading noise, worst row, stated noise against the residuals | Sec. 7.3, (7.6) |
//! | [`noise_fit`] | the room's noise model identified from a recording of static rays: checks, report, warnings, the `NOISE.toml` it writes | Ch. 6, (6.6), (6.7), (6.13), Sec. 6.4, 8.1.3 |
//! | [`noise_model`] | the room's noise model (`NOISE.toml`) as the library crates' models | Sec. 6.3, 6.4, (6.13) |
//! | [`options`] | the settings of a tracking run and their accepted ranges | (7.10) |
//! | [`ray_noise`] | the turbulence model on a user's geometry: covariance and correlation of two rays, compensation by reference senders per microphone | (6.10), Sec. 7.2.4 |
//! | [`tracking`] | tracking a sender through a recording: counts to TOF, reference readings, joints, channel faults, flags, summary | (7.7)-(7.10), Sec. 7.2.3, 7.2.4 |
//! | [`robot_calibration`] | robot calibration from a recorded run: the plan file, rows from stand-stills with their diagnosis, the fit's assessment | Ch. 1, Sec. 7.3 |
//! | [`simulated_recording`] | a simulated run's readings as an installation's files (`MICS.toml`, `REF.toml`, measurements, joints, truth), written atomically | |
//! | [`robot_kinematics`] | a robot's kinematics as a user asks for it: inverse kinematics beyond the joint limits, the Jacobian and its singular values, the PUMA pose's configuration, joints in their units | Ch. 2 |
//! | [`warnings`] | what a run tells its user, as values | |
//! | [`error`] | the one error type, [`InstallationError`] | |
//! | `calibration_error` | its robot calibration part ([`robot_calibration::CalibrationError`]) | |
//! | `files` | reading the setup files with their size limit ([`description::read_setup_file`]) | |
//!
//! Units are SI (m, s, rad). The crate writes nothing to a terminal and keeps no global
//! state: samples, warnings and summaries are values for the caller to show. File formats:
//! `docs/formats-acoustics.md` and `docs/formats-measurements.md` of the repository.
//!
//! ## Example: track my recording
//!
//! ```no_run
//! use std::path::Path;
//! use ultrapose_installation::{Installation, Measurements, TrackingOptions, TrackingRun};
//!
//! # fn main() -> Result<(), ultrapose_installation::InstallationError> {
//! let installation = Installation::from_files(
//!     Path::new("MICS.toml"),
//!     Some(Path::new("REF.toml")),
//!     None,
//! )?;
//! let options = TrackingOptions::default();
//! let recording = Measurements::open(Path::new("run.csv"), None, &options)?;
//! for sample in TrackingRun::new(&installation, options, recording)? {
//!     let sample = sample?;
//!     if sample.has_position() {
//!         let p = sample.output.position_m;
//!         println!("{:.3} s: ({:.4}, {:.4}, {:.4}) m", sample.time_s, p.x, p.y, p.z);
//!     }
//! }
//! # Ok(())
//! # }
//! ```
//!
//! `examples/track_recording.rs` is the same as a program (run by this crate's tests).

#![warn(missing_docs)]

mod calibration_error;
pub mod compare;
pub mod description;
pub mod error;
mod files;
pub mod fixes;
pub mod mic_calibration;
pub mod noise_fit;
pub mod noise_model;
pub mod options;
pub mod ray_noise;
pub mod robot_calibration;
pub mod robot_kinematics;
pub mod simulated_recording;
mod text;
pub mod tracking;
pub mod warnings;

pub use description::Installation;
pub use error::{InstallationError, Result};
pub use fixes::{Fix, FixDiagnosis, FixOptions, FixSummary, FixWarning, StaticFixes, TofRows};
pub use mic_calibration::{MicCalibrationOptions, MicCalibrationReport, MicCalibrationWarning};
pub use noise_fit::{
    NoiseFitOptions, NoiseFitReport, NoiseFitWarning, NoiseGeometry, NoiseSamples, fit_noise,
};
pub use noise_model::RoomNoise;
pub use tracking::{
    Joints, Measurements, TrackFlag, TrackFlags, TrackSummary, TrackedSample, TrackingOptions,
    TrackingRun,
};
pub use warnings::TrackWarning;
