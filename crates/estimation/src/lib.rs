//! `ultrapose-estimation`: the position estimators of thesis Sec. 7.2 and their analysis of
//! Sec. 8.3.
//!
//! - [`reference`](mod@reference): the reference Kalman filter (7.7): `n_r`, `n_grad` as random walks and
//!   the time-correlated noise `eta_ri` of each channel as Gauss-Markov states; linear, time
//!   invariant, fixed steady-state gain (DARE), its own rate (2 Hz by default), any number of
//!   reference senders;
//! - [`ekf`]: the main EKF (7.8)-(7.10) on the kinematic error and its rate, with per-channel
//!   variance following the sender-microphone distance, Joseph-form sequential updates,
//!   innovation gating, explicit missing channels, exposed covariance, and sensor fusion with
//!   exact or accurate, possibly late, position (and velocity) fixes (Sec. 8.3.3);
//! - [`estimator`]: both wired as in Fig. 7.2 with the noise compensation of Sec. 7.2.4,
//!   driven one controller sample at a time;
//! - [`covariance`]: the covariance analysis of Sec. 8.3.2 (suboptimal double-integrator and
//!   full-state optimal filters) and the fusion margin times of Fig. 8.12;
//! - [`model`]: filter-model traits with textbook names (`F`, `Q`, `H`, `R`), the double
//!   integrator and the `q_a` rules (we treat `q_a` as a spectral density, m^2/s^3);
//! - [`noise`]: the measurement variance versus distance ((6.13) plus the white parts);
//! - [`tracking`]: the estimators on real, timestamped measurements (what `ultrapose track`
//!   runs): initialization by a multilateration fix, gaps, re-initialization, reference
//!   readings aligned with the samples, flags per sample; with or without a robot's nominal
//!   kinematics.
//!
//! Units are SI (m, s; TOF in s). Filters are immutable parameter structs; their states are
//! separate values (`fn step(&self, state: &mut S, input)`), preallocated so the per-sample
//! paths do not allocate.
//!
//! # Example
//!
//! The TC1 geometry of Sec. 8.1.1 (microphones 1 m from the circle centre along +x, +y, +z,
//! a reference sender at the centre) with noise-free TOFs: the estimator finds a 3 mm
//! kinematic error of a static sender to well below a micrometre.
//!
//! ```
//! use nalgebra::{Point3, Vector3};
//! use ultrapose_acoustics::tof::inverse_velocity_tof;
//! use ultrapose_estimation::estimator::{EstimatorInput, UltrasoundEstimator};
//! use ultrapose_estimation::thesis_estimator_config;
//! use ultrapose_turbulence::realize::NoiseSet;
//!
//! let centre = Point3::new(0.5, 0.149, 0.0);
//! let cfg = thesis_estimator_config(centre, &NoiseSet::NC1, 3e-10, false)?;
//! let atmosphere = cfg.references[0].prior; // the true atmosphere of Sec. 8.1
//! let mics = cfg.ekf.microphones.clone();
//! let mut est = UltrasoundEstimator::new(cfg)?;
//!
//! let nominal = centre + Vector3::new(0.2, 0.0, 0.0);
//! let truth = nominal + Vector3::new(3e-3, -2e-3, 1e-3); // kinematic error of a few mm
//! let tof = |s: &Point3<f64>| -> Vec<Option<f64>> {
//!     mics.iter().map(|m| Some(inverse_velocity_tof(&atmosphere, s, m))).collect()
//! };
//! let (moving, reference) = (tof(&truth), tof(&centre));
//! let mut y = nominal;
//! for tick in 0..500 {
//!     let out = est.step(&EstimatorInput {
//!         tick,
//!         nominal_position: nominal,
//!         tof_s: &moving,
//!         reference_tof_s: Some(&reference),
//!         qa_m2_per_s3: None,
//!     })?;
//!     y = out.position;
//! }
//! assert!((y - truth).norm() < 1e-6);
//! # Ok::<(), ultrapose_estimation::EstimationError>(())
//! ```
#![warn(missing_docs)]

pub mod covariance;
pub mod ekf;
mod error;
pub mod estimator;
pub mod model;
pub mod noise;
pub mod reference;
pub mod tracking;

pub use ekf::{
    ChannelCompensation, Ekf, EkfConfig, EkfInput, EkfOutput, EkfState, EkfStats, Innovation,
    PositionFix, TofChannel, VelocityFix,
};
pub use error::{EstimationError, Result};
pub use estimator::{AtmosphereStatus, EstimatorConfig, EstimatorInput, UltrasoundEstimator};
pub use model::{DoubleIntegrator, ProcessModel, QaRule, ScalarMeasurementModel};
pub use noise::ChannelNoise;
pub use reference::{
    AtmosphereChange, AtmosphereWarning, ReferenceFilter, ReferenceFilterConfig, ReferenceState,
};
pub use tracking::{
    InstallationError, InstallationSetup, TrackOutput, TrackStatus, Tracker, TrackerConfig,
    TrackerInput,
};

use nalgebra::{Point3, Vector3};
use ultrapose_turbulence::realize::NoiseSet;

/// The microphones of the thesis's simulations: 1 m from the circle centre along +x, +y, +z
/// (Sec. 8.1.1).
pub fn thesis_microphones(centre: Point3<f64>) -> Vec<Point3<f64>> {
    vec![
        centre + Vector3::x(),
        centre + Vector3::y(),
        centre + Vector3::z(),
    ]
}

/// The estimator of the thesis's EKF experiments (Sec. 8.3.1): microphones of
/// [`thesis_microphones`], one reference sender at the circle centre `centre` with a 2 Hz
/// filter, the noise strengths of `noise_set`, `q_a` (m^2/s^3), 20 ms, compensation on or
/// off, gains recomputed at 5 Hz.
///
/// # Errors
/// As [`ReferenceFilter::new`] and [`Ekf::new`].
pub fn thesis_estimator_config(
    centre: Point3<f64>,
    noise_set: &NoiseSet,
    qa_m2_per_s3: f64,
    compensate: bool,
) -> Result<EstimatorConfig> {
    let mics = thesis_microphones(centre);
    let noise = ChannelNoise::from_noise_set(noise_set)?;
    let reference = ReferenceFilterConfig::thesis(centre, mics.clone(), noise)?;
    Ok(EstimatorConfig {
        ekf: EkfConfig::new(mics, noise, qa_m2_per_s3),
        references: vec![reference],
        compensate,
        compensation_period_ticks: 10,
    })
}
