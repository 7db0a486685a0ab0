//! The open-loop EKF experiment of thesis Sec. 8.3.1 (Table 8.4) and the simulated ultrasound
//! sensor that runs the estimators of `ultrapose-estimation` behind the engine's
//! [`PositionMeasurement`] trait.
//!
//! The EKF runs outside the control loop (Fig. 7.2): the joints follow the desired trajectory,
//! `q_c = T_hat^-1(y_d(t))`, so the true sender is at `y_c = T(q_c)` and the nominal position
//! is `y_n = T_hat(q_c) = y_d`. Three microphones are 1 m from the circle centre along +x, +y,
//! +z, one reference sender sits at the centre (Sec. 8.1.1). The TOF noise is the NC1/NC2 set
//! of Table 8.3 realized as in Sec. 8.1.3 (12 virtual senders on the circle, 5 Hz coarse
//! grid, 3rd-order time model) with the `ultrapose-turbulence` crate, plus the white
//! background and reverberation parts. The true atmosphere is the one of Sec. 8.1
//! (n_r = 1/342 s/m, n_grad = 4.4e-6 s/m^2, reference point at the reference sender); the
//! reference filter starts from it (a calibrated system). We take the printed sign: a
//! positive n_grad makes the sound slower higher up (c_grad = -n_grad / n_r^2 = -0.51 1/s,
//! air about 0.86 K/m colder upward), the opposite of the warmer ceilings of Sec. 5.1.2; the
//! filters estimate n_grad either way.
//!
//! Each sample, the sensor forms the TOF of the pulse emitted `T_D` (5.8 ms) before the
//! sample (sender position interpolated linearly between samples), adds the noise and runs
//! the reference filter (2 Hz), the compensation (optional) and the EKF. The senders share
//! the air by time multiplexing (Sec. 4.3.1, `ultrapose_acoustics::hardware::TimeMultiplex`):
//! slots of 6.03 ms (2 m of range plus 0.2 ms of reverberation decay), the moving sender in
//! slot 0 of every sample, reference sender `j` in slot `j + 1` of the reference samples, its
//! turbulence taken at its own emission time. The reference filter uses a frame's reference
//! readings at that frame's sample, although they arrive a few milliseconds after it (slot 1
//! starts 0.2 ms after the sample, plus the TOF): a simplification against turbulence
//! correlated over seconds; `ultrapose track` on real (or recorded, [`crate::recording`])
//! readings uses them at the next sample. At 20 ms two reference senders fit beside the
//! moving one; when they do not (three at 20 ms, one at 100 Hz) the moving sender yields its
//! slot on the reference samples (no reading: the EKF predicts through); more references
//! than slots in a sample period are refused.
//!
//! The estimation error `y_hat - y_c` is reported from `warmup_s` (2 s: the EKF starts with
//! zero kinematic error and a 10 mm / 1 mm/s prior) to the end. `q_a` follows the RMS rule of
//! Sec. 8.3.1 by default: the mean over axes of the mean-square kinematic error acceleration
//! (second differences of `T(q_c) - T_hat(q_c)` at the controller rate over the run), times
//! 1 s (see `ultrapose_estimation::model`).
//!
//! # Results against Table 8.4
//!
//! `cargo test -p ultrapose-sim --release --test open_loop -- --nocapture` prints the
//! distributions over 100 seeds. Means of the per-seed STD (mm, x y z):
//!
//! | preset            | regular (ours)      | thesis NC1       | compensated (ours)   | thesis NC1          |
//! |-------------------|---------------------|------------------|----------------------|---------------------|
//! | TC1-KP1           | 0.094 0.093 0.096   | 0.10 0.12 0.13   | 0.030 0.029 0.034    | 0.034 0.038 0.052   |
//! | TC2-KP1 (260 s)   | 0.104 0.103 0.104   | 0.11 0.11 0.10   | 0.030 0.030 0.036    | 0.047 0.033 0.044   |
//! | TC3-KP2           | 0.094 0.092 0.093   | 0.10 0.13 0.13   | 0.032 0.030 0.035    | 0.036 0.040 0.046   |
//! | TC4-KP2 (62 s)    | 0.092 0.091 0.092   | 0.10 0.12 0.12   | 0.033 0.032 0.038    | 0.04 0.031 0.048    |
//!
//! The regular error is the size of the measurement noise, as in the thesis; every regular
//! thesis value (NC1 and NC2) lies within 2.1 sd of our seed mean (the largest, 0.13 mm, at
//! our 97th percentile; 35 of 36 inside our [min, max] over 100 seeds). The compensated error
//! is 2.5-3.5x smaller than the regular one (thesis: 2-3x); the thesis's compensated values
//! sit at the top of our seed spread (4 of 21 above our maximum over 300 seeds, at most 1.6x
//! our mean).
//! We re-derived the compensation (optimal gain of Sec. 7.2.4 from (6.10), a reference
//! filter with the channels' spatial correlation) and checked that holding the 2 Hz
//! reference estimate instead of predicting it between updates changes our compensated STD
//! by only 2-3 %. The residual ratio `sqrt(1 - C_r^2)` of this geometry (sender 0.2 m from
//! the reference, D1 = 0.6 m) is about 0.3, which our result attains; the thesis's results
//! stay above it. The filter does not explain it: the reference filter rate and App. A gains
//! are measured below; other variants tried while investigating (not kept as options: R not
//! reduced when compensating, reference channels taken as uncorrelated, pseudo noise 1e-16 to
//! 1e-12) changed the compensated STD by under 3 %.
//!
//! Independent check (2026-12-14): a Python implementation written from the thesis text, not
//! from this code (own (6.10) quadrature, realization on the 5 Hz grid with MATLAB-`interp`
//! resampling, 9-state reference filter, 6-state EKF), gives over 200 seeds compensated
//! 0.0295 0.0296 0.0341 mm (ours 0.030 0.029 0.034; the difference within the standard
//! errors of about 0.0005), and the exact ensemble value of the same model by time-varying
//! covariance propagation (135 states) is 0.0303 0.0301 0.0350 mm; for a static sender
//! 0.2 m from the reference, steady-state Lyapunov analysis and simulation agree to 1 %. In
//! that implementation the thesis's compensated x y z sit at the 83.5th, 94th and 99.5th
//! percentile of the seeds. Of the literal readings of Sec. 8.1.3 it tried (ZOH,
//! covariance-equivalent or Tustin discretization of the time model, linear or low-pass
//! interpolation in time, holding the 2 Hz reference estimate, App. A in the gains only, R not
//! reduced, the other arm configuration, q_a x3, RMS instead of STD) none moves the
//! compensated STD by more than 6 %; only App. A in the realization does (+18-21 %, and +29-34
//! % with the full mixed matrix, its negative eigenvalues clipped). So the model as written is
//! implemented right, and the thesis's compensated values are best explained by App. A's
//! covariance in its noise realization. One sensitivity it found: the reference filter's
//! `n_r` pseudo noise barely moves the compensated STD (under 3 %, as above) but lowers the
//! regular one sharply (0.062 0.064 0.054 mm at 1e-14, 0.053 0.053 0.037 at 1e-12 (s/m)^2/s,
//! against 0.091-0.094 at our 1e-16): an `n_r` that follows the reference's turbulence acts as
//! a common-mode compensation of the regular filter. The thesis's regular values (0.10-0.13
//! mm) fit 1e-16.
//!
//! Two readings of the noise model put every thesis value inside our spread; the thesis does
//! not say which (if either) it used, so the default stays the model as written.
//!
//! 1. App. A's covariance in the realization. Sec. 8.1.3 says P_νν solves (6.10) per element,
//!    not how; App. A is the thesis's closed form for rays sharing an endpoint (2-norm
//!    replaced by the mean of the 1- and ∞-norms). It underestimates the covariance of rays
//!    sharing a microphone at small angles, so the ideal residual rises 1.28x (0.32 -> 0.41
//!    for a sender displaced across the microphone's line of sight). Mixed with the exact
//!    integral for the pairs sharing no endpoint the 39-channel matrix is indefinite
//!    (smallest eigenvalue -6 % of the largest variance, `crates/turbulence/tests/space.rs`);
//!    per microphone (channels of different microphones uncorrelated: our arrangement, not the
//!    thesis's) it is positive definite, and neither the regular error nor the per-microphone
//!    compensation depends on the cross-microphone correlation here (realized block-diagonally
//!    with exact blocks, the spread does not move). This is
//!    [`RealizationCovariance::AppendixAPerMicrophone`] (`realization_covariance`,
//!    `--realization=appendix-a` in the example, `--realization-covariance appendix-a` on the
//!    command line).
//! 2. A shorter correlation distance with the exact integral: D1 = 0.38-0.45 m instead of
//!    n5 = 0.6 m (`--correlation-distance=M` in the example; the regular error does not depend
//!    on it): 17, 19, 21, 21 of 21 inside at 0.6, 0.5, 0.45, 0.38 m.
//!
//! 300 seeds, compensated mean STD (mm, x y z):
//!
//! | realization            | TC1-KP1            | TC2-KP1            | TC3-KP2            | TC4-KP2            | thesis inside [min, max] |
//! |------------------------|--------------------|--------------------|--------------------|--------------------|--------------------------|
//! | exact (6.10), default  | 0.029 0.030 0.034  | 0.030 0.030 0.036  | 0.031 0.031 0.035  | 0.033 0.033 0.038  | 17 of 21 (mean ratio 1.28) |
//! | App. A per microphone  | 0.036 0.036 0.042  | 0.037 0.037 0.045  | 0.037 0.037 0.042  | 0.039 0.039 0.045  | 21 of 21 (mean ratio 1.06) |
//! | exact, D1 = 0.45 m     | 0.033 0.033 0.039  | 0.034 0.034 0.042  | 0.035 0.035 0.040  | 0.036 0.037 0.042  | 21 of 21 (mean ratio 1.14) |
//!
//! ("mean ratio": the thesis's compensated values over our means, averaged over the 21 NC1 and
//! NC2 values.) The thesis's regular values are themselves 1.12-1.14x our regular means, so
//! the excess specific to the compensation is about 1.16x; as regular / compensated factors,
//! the thesis's 2.65 lies between App. A's 2.49 and the exact model's 2.96, and D1 = 0.45 m
//! gives 2.63. The test `table_8_4_with_appendix_a_realization` and the report's
//! `-appendix-a` checks hold the thesis's values against the App. A spread. Using App. A only
//! for the estimators' gains (`estimator_covariance_evaluation`, `--covariance=appendix-a`)
//! changes the compensated STD by under 1 %.
//!
//! Reference filter rate (docs/reproduction.md: "a faster reference filter may compensate
//! better"): `cargo run --release -p ultrapose-sim --example table_8_4_spread -- 100
//! ekf-tc1-kp1-nc1 ekf-tc2-kp1-nc1 --reference-period-ticks=N`, compensated mean STD (mm, x y z,
//! 100 seeds; the regular error does not change):
//!
//! | reference filter   | TC1-KP1-NC1        | TC2-KP1-NC1        |
//! |--------------------|--------------------|--------------------|
//! | 50 Hz (N = 1)      | 0.025 0.026 0.031  | 0.029 0.028 0.035  |
//! | 10 Hz (N = 5)      | 0.025 0.026 0.031  | 0.029 0.028 0.035  |
//! | 2 Hz (N = 25)      | 0.029 0.030 0.034  | 0.030 0.030 0.036  |
//! | 1 Hz (N = 50)      | 0.035 0.036 0.040  | 0.033 0.033 0.038  |
//! | 0.5 Hz (N = 100)   | 0.048 0.049 0.053  | 0.042 0.042 0.046  |
//!
//! The thesis's 2 Hz gives away 15 % on TC1 against 10 Hz (the 0.73 Hz pole of the time
//! model is not followed between updates); on the slow TC2 the EKF averages that out. Faster
//! than 10 Hz gains nothing.
//!
//! Randomness: every stream is derived from (seed, purpose, index) (ChaCha20, see
//! `ultrapose_turbulence::rng`): the turbulence realization uses the turbulence crate's
//! purposes, the white noise of moving-sender channel `i` uses (seed, WhiteNoise, i), that of
//! reference `j`, microphone `i` uses (seed, WhiteNoise, 1000 + j * n_mics + i). The regular
//! and the compensated runs of one seed see the same noise.

use nalgebra::{Point3, Vector3};
use rand_chacha::ChaCha20Rng;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::hardware::TimeMultiplex;
use ultrapose_acoustics::tof::{inverse_velocity_tof, inverse_velocity_tof_gradient};
use ultrapose_estimation::EstimationError;
use ultrapose_estimation::estimator::{EstimatorConfig, EstimatorInput, UltrasoundEstimator};
use ultrapose_estimation::model::{QaRule, qa_from_bound, qa_from_rms};
use ultrapose_estimation::tracking::{
    TrackOutput, TrackStatus, Tracker, TrackerConfig, TrackerInput,
};
use ultrapose_kinematics::{Configuration, KinematicErrorParams, KinematicsError, Puma600};
use ultrapose_turbulence::TurbulenceError;
use ultrapose_turbulence::realize::{
    NoiseSet, PathNoise, RealizationCovariance, VirtualPath, WhiteNoise,
};
use ultrapose_turbulence::rng::{Purpose, stream};
use ultrapose_turbulence::space::PiiEvaluation;

use crate::engine::{MeasurementInput, PositionMeasurement};
use crate::metrics::{AxisStats, AxisSummary};
use crate::recording::{RecordedReferencePulse, RecordedSample, RecordingSetup, SensorRecording};
use crate::trajectory::{Circle, Trajectory};

/// Errors of the open-loop experiment and the simulated sensor.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum OpenLoopError {
    /// No preset of that name.
    #[error("unknown open-loop preset {name:?} (known: {known})")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known names, comma separated.
        known: String,
    },
    /// A parameter is outside its accepted range.
    #[error("{name} = {value} is outside the accepted range {accepted}")]
    OutOfRange {
        /// Parameter name with unit.
        name: &'static str,
        /// Value received.
        value: f64,
        /// Accepted range.
        accepted: &'static str,
    },
    /// The estimators failed.
    #[error("estimation: {0}")]
    Estimation(#[from] EstimationError),
    /// The noise realization failed.
    #[error("noise realization: {0}")]
    Turbulence(#[from] TurbulenceError),
    /// The desired trajectory has no nominal inverse.
    #[error("kinematics at t = {time_s:.3} s: {source}")]
    Kinematics {
        /// Time, s.
        time_s: f64,
        /// The kinematics error.
        #[source]
        source: KinematicsError,
    },
}

/// Result alias of this module.
pub type OpenLoopResult<T> = std::result::Result<T, OpenLoopError>;

/// A channel fault injected by the simulated sensor (robustness tests).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ChannelFault {
    /// Microphone `mic` of the moving sender delivers nothing during `[from_s, to_s)`.
    Missing {
        /// Microphone index.
        mic: usize,
        /// Start, s.
        from_s: f64,
        /// End, s.
        to_s: f64,
    },
    /// Microphone `mic` reads `offset_s` too late at the sample nearest `time_s`.
    Outlier {
        /// Microphone index.
        mic: usize,
        /// Time, s.
        time_s: f64,
        /// Offset added to the TOF, s.
        offset_s: f64,
    },
}

/// Configuration of the simulated ultrasound sensor.
#[derive(Debug, Clone)]
pub struct SensorConfig {
    /// The estimators (microphones, reference senders, noise strengths, `q_a`, compensation).
    pub estimator: EstimatorConfig,
    /// Noise set realized (its seed is *not* used; see `seed`).
    pub noise_set: NoiseSet,
    /// Seed of all random streams.
    pub seed: u64,
    /// The true atmosphere (`n_r`, `n_grad` at the reference point).
    pub atmosphere: InverseSpeedModel,
    /// The desired sender path along which the noise is realized (Sec. 8.1.3 item 1).
    pub trajectory: Trajectory,
    /// Virtual static senders along the path.
    pub virtual_path: VirtualPath,
    /// Duration of the realization, s.
    pub duration_s: f64,
    /// Injected faults.
    pub faults: Vec<ChannelFault>,
    /// How the realization evaluates the channel covariance P_νν (exact (6.10) by default).
    pub realization_covariance: RealizationCovariance,
}

impl SensorConfig {
    /// The reference senders' positions, m.
    fn reference_positions(&self) -> Vec<Point3<f64>> {
        self.estimator
            .references
            .iter()
            .map(|r| r.reference_m)
            .collect()
    }

    /// A sensor with the microphones, reference senders and atmosphere of `layout`, the
    /// noise strengths of `noise_set`, the noise realized along `virtual_path` for the desired
    /// `trajectory` over `duration_s`, and the estimators of Sec. 7.2 (2 Hz reference filters,
    /// `q_a` in m^2/s^3, compensation on or off) at 20 ms (callers change the rates).
    ///
    /// # Errors
    /// Fewer than 3 microphones or no reference sender; non-finite positions; a reference
    /// sender at a microphone; invalid estimator parameters.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        layout: &SensorLayout,
        trajectory: Trajectory,
        virtual_path: VirtualPath,
        noise_set: NoiseSet,
        seed: u64,
        qa_m2_per_s3: f64,
        compensated: bool,
        duration_s: f64,
    ) -> OpenLoopResult<Self> {
        let mics = &layout.microphones_m;
        if mics.len() < 3 {
            return Err(OpenLoopError::OutOfRange {
                name: "number of microphones",
                value: mics.len() as f64,
                accepted: "[3, inf)",
            });
        }
        if layout.references_m.is_empty() {
            return Err(OpenLoopError::OutOfRange {
                name: "number of reference senders",
                value: 0.0,
                accepted: "[1, inf)",
            });
        }
        for r in &layout.references_m {
            if let Some(d) = mics.iter().map(|m| (m - r).norm()).reduce(f64::min)
                && (d.is_nan() || d < 1e-3)
            {
                return Err(OpenLoopError::OutOfRange {
                    name: "distance of a reference sender to the nearest microphone, m",
                    value: d,
                    accepted: "[0.001, inf)",
                });
            }
        }
        for (j, r) in layout.references_m.iter().enumerate() {
            if let Some(d) = layout.references_m[..j]
                .iter()
                .map(|q| (q - r).norm())
                .reduce(f64::min)
                && (d.is_nan() || d < 1e-3)
            {
                return Err(OpenLoopError::OutOfRange {
                    name: "distance between two reference senders, m",
                    value: d,
                    accepted: "[0.001, inf) (coincident references add nothing)",
                });
            }
            // A pulse must arrive within its time slot.
            if let Some(d) = mics.iter().map(|m| (m - r).norm()).reduce(f64::max)
                && (d.is_nan() || d > MAX_RANGE_M)
            {
                return Err(OpenLoopError::OutOfRange {
                    name: "range from a reference sender to a microphone, m (the time slots fit 2 m)",
                    value: d,
                    accepted: "(0, 2]",
                });
            }
        }
        let y_r = layout.references_m[0];
        let atmosphere = InverseSpeedModel {
            reference_m: y_r,
            ..layout.atmosphere
        };
        let noise = ultrapose_estimation::noise::ChannelNoise::from_noise_set(&noise_set)?;
        let mut references = Vec::with_capacity(layout.references_m.len());
        for r in &layout.references_m {
            let mut rc = ultrapose_estimation::reference::ReferenceFilterConfig::thesis(
                *r,
                mics.clone(),
                noise,
            )?;
            // Every filter's n_r refers to its own sender; the first one's is the truth's.
            rc.prior = InverseSpeedModel {
                reference_m: *r,
                n_r_s_per_m: atmosphere.n_r_s_per_m + atmosphere.n_grad_s_per_m2 * (r.z - y_r.z),
                n_grad_s_per_m2: atmosphere.n_grad_s_per_m2,
            };
            references.push(rc);
        }
        let estimator = EstimatorConfig {
            ekf: ultrapose_estimation::ekf::EkfConfig::new(mics.clone(), noise, qa_m2_per_s3),
            references,
            compensate: compensated,
            compensation_period_ticks: 10,
        };
        Ok(Self {
            estimator,
            noise_set,
            seed,
            atmosphere,
            trajectory,
            virtual_path,
            duration_s,
            faults: Vec::new(),
            realization_covariance: RealizationCovariance::Exact,
        })
    }

    /// Runs the estimators at the controller period `sample_period_s` (s): the EKF every
    /// sample, the compensation gains at 5 Hz, the reference filters every
    /// `reference_period_ticks` samples (`None`: 2 Hz, Sec. 7.2.2).
    pub fn set_sample_period(&mut self, sample_period_s: f64, reference_period_ticks: Option<u32>) {
        let every = |period_s: f64| ((period_s / sample_period_s).round() as u32).max(1);
        self.estimator.ekf.sample_period_s = sample_period_s;
        self.estimator.compensation_period_ticks = every(0.2);
        let period_ticks = reference_period_ticks.unwrap_or_else(|| every(0.5));
        for r in &mut self.estimator.references {
            r.tick_period_s = sample_period_s;
            r.period_ticks = period_ticks;
        }
    }

    /// The thesis's sensor for a circle (Sec. 8.1.1, 8.1.3, 8.3.1): microphones 1 m from the
    /// centre along the axes, a reference sender at the centre, 12 virtual senders, the
    /// Sec. 8.1 atmosphere.
    ///
    /// # Errors
    /// Invalid parameters of the estimators or of the virtual path.
    pub fn thesis_circle(
        circle: &Circle,
        noise_set: NoiseSet,
        seed: u64,
        qa_m2_per_s3: f64,
        compensated: bool,
        duration_s: f64,
    ) -> OpenLoopResult<Self> {
        let virtual_path =
            VirtualPath::circle(circle.centre, circle.radius_m, 12, circle.initial_angle_rad)?;
        Self::new(
            &SensorLayout::thesis(circle.centre),
            Trajectory::Circle(*circle),
            virtual_path,
            noise_set,
            seed,
            qa_m2_per_s3,
            compensated,
            duration_s,
        )
    }
}

/// Longest range a time slot allows, m (the thesis's T_D of 5.8 ms, Sec. 7.2.3).
pub const MAX_RANGE_M: f64 = 2.0;

/// Length of a sender's time slot (Sec. 4.3.1): the longest range [`MAX_RANGE_M`] at 343 m/s
/// plus 0.2 ms for the reverberation to decay, 6.03 ms. The senders of one sample period share
/// it by slots, so at most `floor(Ts / SLOT_S)` of them fit.
pub const SLOT_S: f64 = MAX_RANGE_M / 343.0 + 0.2e-3;

/// Where a sensor's microphones and reference senders are and what the air is like: the
/// thesis's layout ([`SensorLayout::thesis`]) or a user's installation.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorLayout {
    /// Microphones `M_i` (at least 3), m.
    pub microphones_m: Vec<Point3<f64>>,
    /// Fixed reference senders (at least 1; the first one's filter gives the atmosphere), m.
    pub references_m: Vec<Point3<f64>>,
    /// The true atmosphere: `n_r` (s/m) at the first reference sender and `n_grad` (s/m^2)
    /// (its `reference_m` is replaced by the first reference sender). The reference filters
    /// start from it (a calibrated system).
    pub atmosphere: InverseSpeedModel,
}

impl SensorLayout {
    /// The thesis's layout for a circle about `centre` (Sec. 8.1.1, 8.3.1): microphones 1 m
    /// from the centre along +x, +y, +z, one reference sender at the centre, the Sec. 8.1
    /// atmosphere (n_r = 1/342 s/m, n_grad = 4.4e-6 s/m^2).
    pub fn thesis(centre: Point3<f64>) -> Self {
        Self {
            microphones_m: ultrapose_estimation::thesis_microphones(centre),
            references_m: vec![centre],
            atmosphere: InverseSpeedModel {
                reference_m: centre,
                n_r_s_per_m: 1.0 / 342.0,
                n_grad_s_per_m2: 4.4e-6,
            },
        }
    }
}

/// The simulated ultrasound sensor: TOF generation (true geometry, atmosphere, realized
/// noise) and the estimators, as a [`PositionMeasurement`] for the engine.
///
/// Inputs per controller sample ([`MeasurementInput`]): the true position `y_c` (m), the
/// nominal position `T_hat(q_c)` (m), the tick. Output: the EKF's `y_hat` (m), `None` if the
/// estimator reported an error (counted in [`UltrasoundSensor::errors`]). Does not allocate
/// per sample (except the low-rate compensation gain update, see
/// `ultrapose_estimation::estimator`).
#[derive(Debug)]
pub struct UltrasoundSensor {
    estimator: UltrasoundEstimator,
    /// The estimators' parameters (for [`UltrasoundSensor::use_tracker`]).
    estimator_config: EstimatorConfig,
    /// With [`UltrasoundSensor::use_tracker`]: the tracker of `ultrapose track` in the loop
    /// instead of `estimator`, its last output and scratch for its predicted TOFs.
    tracker: Option<Box<Tracker>>,
    last_track: Option<TrackOutput>,
    tracker_prediction: Vec<Option<(f64, f64)>>,
    noise: PathNoise,
    white: WhiteNoise,
    white_rngs: Vec<ChaCha20Rng>,
    atmosphere: InverseSpeedModel,
    mics: Vec<Point3<f64>>,
    references: Vec<Point3<f64>>,
    faults: Vec<ChannelFault>,
    sample_period_s: f64,
    acoustic_delay_s: f64,
    prev_true: Option<Point3<f64>>,
    prev_joints: Option<Vector3<f64>>,
    /// STD of one reading at 1 m, all noise parts, s (for recordings).
    tof_std_at_1m_s: f64,
    /// The noise of one reading by ray length (for recordings).
    reading_noise: ultrapose_estimation::noise::ChannelNoise,
    /// The readings, when recording ([`UltrasoundSensor::record`]).
    recording: Option<SensorRecording>,
    moving_noise: Vec<f64>,
    reference_noise: Vec<f64>,
    /// The senders' time slots (Sec. 4.3.1): the moving sender in slot 0 of every sample,
    /// reference sender `j` in slot `j + 1` of the reference samples.
    multiplex: TimeMultiplex,
    /// Whether the moving sender is silent on reference samples (the references' slots do
    /// not fit beside it in one sample period, e.g. at 100 Hz).
    moving_yields: bool,
    /// Samples on which the moving sender yielded its slot.
    yielded_samples: u64,
    /// Scratch for sampling the noise at a reference slot.
    slot_moving_noise: Vec<f64>,
    slot_reference_noise: Vec<f64>,
    tof: Vec<Option<f64>>,
    reference_tof: Vec<Option<f64>>,
    last_turbulence_s: Vec<f64>,
    errors: u64,
    last_error: Option<EstimationError>,
    /// Faults of [`crate::faults`] (none by default).
    schedule: crate::faults::FaultSchedule,
    fault_counts: crate::faults::FaultCounts,
    /// Channels excluded after persistent gating (active with a fault schedule).
    exclusion: crate::faults::ChannelExclusion,
    /// What the estimator flagged about the air ([`UltrasoundSensor::atmosphere_warnings`]).
    atmosphere_log: AtmosphereLog,
}

/// Changes of the air kept for the warnings, at most.
pub const ATMOSPHERE_CHANGES_REPORTED: usize = 3;

/// The estimator's flags about the air over a run (preallocated: noting a sample does not
/// allocate).
#[derive(Debug, Clone, PartialEq)]
struct AtmosphereLog {
    /// The first [`ATMOSPHERE_CHANGES_REPORTED`] changes, with their times, s.
    changes: Vec<(f64, ultrapose_estimation::AtmosphereChange)>,
    change_count: u64,
    flagged: u64,
    flagged_span_s: Option<(f64, f64)>,
}

impl AtmosphereLog {
    fn new() -> Self {
        Self {
            changes: Vec::with_capacity(ATMOSPHERE_CHANGES_REPORTED),
            change_count: 0,
            flagged: 0,
            flagged_span_s: None,
        }
    }

    fn note(&mut self, time_s: f64, status: &ultrapose_estimation::AtmosphereStatus) {
        if let Some(c) = status.change {
            self.change_count += 1;
            if self.changes.len() < ATMOSPHERE_CHANGES_REPORTED {
                self.changes.push((time_s, c));
            }
        }
        if status.flagged() {
            self.flagged += 1;
            let from = self.flagged_span_s.map_or(time_s, |s| s.0);
            self.flagged_span_s = Some((from, time_s));
        }
    }
}

impl UltrasoundSensor {
    /// Realizes the noise and builds the estimators.
    ///
    /// # Errors
    /// Invalid parameters; a failing realization.
    pub fn new(config: SensorConfig) -> OpenLoopResult<Self> {
        let noise = Self::realize_noise(&config)?;
        Self::with_noise(config, noise)
    }

    /// The turbulence realization [`UltrasoundSensor::new`] makes for `config` (it depends on
    /// the noise set, realization covariance, trajectory, virtual senders, layout, duration
    /// and seed, not on the estimators), to share between sensors that differ only in their
    /// estimators ([`UltrasoundSensor::with_noise`]).
    ///
    /// # Errors
    /// A failing realization.
    pub fn realize_noise(config: &SensorConfig) -> OpenLoopResult<PathNoise> {
        let references = config.reference_positions();
        let traj = &config.trajectory;
        Ok(PathNoise::realize(
            &config
                .noise_set
                .realization_config()?
                .with_covariance(config.realization_covariance)?,
            &config.virtual_path,
            &references,
            &config.estimator.ekf.microphones,
            |t| traj.sample(t).position,
            config.duration_s,
            config.seed,
        )?)
    }

    /// As [`UltrasoundSensor::new`] with the turbulence realization `noise`, which must be
    /// [`UltrasoundSensor::realize_noise`]'s for a configuration with the same noise inputs.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn with_noise(config: SensorConfig, noise: PathNoise) -> OpenLoopResult<Self> {
        let mics = config.estimator.ekf.microphones.clone();
        let references = config.reference_positions();
        let sample_period_s = config.estimator.ekf.sample_period_s;
        let acoustic_delay_s = config.estimator.ekf.acoustic_delay_s;
        let white = config.noise_set.white_noise()?;
        let m = mics.len();
        let nr = references.len();
        let mut white_rngs: Vec<ChaCha20Rng> = (0..m)
            .map(|i| stream(config.seed, Purpose::WhiteNoise, i as u64))
            .collect();
        for j in 0..nr {
            for i in 0..m {
                white_rngs.push(stream(
                    config.seed,
                    Purpose::WhiteNoise,
                    1000 + (j * m + i) as u64,
                ));
            }
        }
        for f in &config.faults {
            let mic = match f {
                ChannelFault::Missing { mic, .. } | ChannelFault::Outlier { mic, .. } => *mic,
            };
            if mic >= m {
                return Err(OpenLoopError::OutOfRange {
                    name: "fault microphone index",
                    value: mic as f64,
                    accepted: "[0, n_mics)",
                });
            }
        }
        let slot_s = SLOT_S;
        let multiplex =
            TimeMultiplex::new(slot_s, 1 + nr).map_err(|_| OpenLoopError::OutOfRange {
                name: "number of senders",
                value: (1 + nr) as f64,
                accepted: "[1, inf)",
            })?;
        let fits = |senders: usize| senders as f64 * slot_s <= sample_period_s * (1.0 + 1e-9);
        if !fits(nr) {
            return Err(OpenLoopError::OutOfRange {
                name: "reference senders per sample period (time-multiplexed slots of 6.03 ms)",
                value: nr as f64,
                accepted: "at most floor(Ts / 6.03 ms) (3 at 20 ms)",
            });
        }
        // When the references do not fit beside the moving sender, it yields its slot.
        let moving_yields = !fits(1 + nr);
        let period_ticks = config
            .estimator
            .references
            .first()
            .map_or(u32::MAX, |r| r.period_ticks);
        if moving_yields && period_ticks <= 1 {
            return Err(OpenLoopError::OutOfRange {
                name: "reference filter period in samples (the moving sender would yield its \
                       time slot to the references on every sample and never be heard)",
                value: f64::from(period_ticks),
                accepted: "[2, inf) when the references do not fit beside the moving sender",
            });
        }
        Ok(Self {
            estimator: UltrasoundEstimator::new(config.estimator.clone())?,
            estimator_config: config.estimator,
            tracker: None,
            last_track: None,
            tracker_prediction: vec![None; m],
            noise,
            white,
            white_rngs,
            atmosphere: config.atmosphere,
            mics,
            references,
            faults: config.faults,
            sample_period_s,
            acoustic_delay_s,
            prev_true: None,
            prev_joints: None,
            tof_std_at_1m_s: (config.noise_set.background_std_s.powi(2)
                + config.noise_set.reverberation_std_at_1m_s.powi(2)
                + config.noise_set.turbulence_std_at_1m_s.powi(2))
            .sqrt(),
            reading_noise: ultrapose_estimation::noise::ChannelNoise::from_noise_set(
                &config.noise_set,
            )?,
            recording: None,
            moving_noise: vec![0.0; m],
            reference_noise: vec![0.0; m * nr],
            multiplex,
            moving_yields,
            yielded_samples: 0,
            slot_moving_noise: vec![0.0; m],
            slot_reference_noise: vec![0.0; m * nr],
            tof: vec![None; m],
            reference_tof: vec![None; m * nr],
            last_turbulence_s: vec![0.0; m],
            errors: 0,
            last_error: None,
            schedule: crate::faults::FaultSchedule::default(),
            fault_counts: crate::faults::FaultCounts::default(),
            exclusion: crate::faults::ChannelExclusion::new(m),
            atmosphere_log: AtmosphereLog::new(),
        })
    }

    /// Samples whose estimate the estimator flagged about the air
    /// ([`ultrapose_estimation::AtmosphereStatus::flagged`]: a change of the air detected, the
    /// atmosphere uncertain after one, or every reading rejected).
    pub fn atmosphere_flagged_samples(&self) -> u64 {
        self.atmosphere_log.flagged
    }
    /// Changes of the air the reference filter detected.
    pub fn atmosphere_changes(&self) -> u64 {
        self.atmosphere_log.change_count
    }
    /// Warnings about the air for the run so far: the first
    /// [`ATMOSPHERE_CHANGES_REPORTED`] changes detected and, if any sample was flagged, how
    /// many and when (empty when nothing was flagged).
    pub fn atmosphere_warnings(&self) -> Vec<ultrapose_estimation::AtmosphereWarning> {
        use ultrapose_estimation::AtmosphereWarning;
        let log = &self.atmosphere_log;
        let mut out: Vec<AtmosphereWarning> = log
            .changes
            .iter()
            .map(|&(time_s, change)| AtmosphereWarning::Changed { time_s, change })
            .collect();
        if let Some((from_s, to_s)) = log.flagged_span_s {
            out.push(AtmosphereWarning::Flagged {
                samples: log.flagged,
                from_s,
                to_s,
                changes: log.change_count,
            });
        }
        out
    }

    /// Attaches the faults of [`crate::faults`] (replacing any attached before).
    ///
    /// # Errors
    /// An invalid schedule (microphone index, times, values).
    pub fn set_fault_schedule(
        &mut self,
        schedule: crate::faults::FaultSchedule,
    ) -> OpenLoopResult<()> {
        schedule.validate(self.mics.len())?;
        self.schedule = schedule;
        self.exclusion = crate::faults::ChannelExclusion::new(self.mics.len());
        Ok(())
    }
    /// Readings affected by the attached faults so far.
    pub fn fault_counts(&self) -> crate::faults::FaultCounts {
        self.fault_counts
    }

    /// The estimators (filter states, covariance, counts): the tracker's with
    /// [`Self::use_tracker`].
    pub fn estimator(&self) -> &UltrasoundEstimator {
        self.tracker
            .as_deref()
            .map_or(&self.estimator, Tracker::estimator)
    }
    /// Mutable access to the estimators (e.g. to apply a position fix). With
    /// [`Self::use_tracker`] these are not the ones in the loop (the tracker's are).
    pub fn estimator_mut(&mut self) -> &mut UltrasoundEstimator {
        &mut self.estimator
    }

    /// Puts the tracker of `ultrapose track` ([`Tracker`], with the robot's nominal
    /// positions) in the loop instead of the bare estimators, from the next sample on (call
    /// it before the first): its first fix, its channels' fault handling (screening,
    /// exclusion and readmission of faulty channels, re-fixes) and its slip recovery prior
    /// ([`Tracker::predicted_tof_with_std_s`]) replace the sensor's channel exclusion and the
    /// bare EKF, and each sample's flags and error covariance are in
    /// [`Self::last_track_output`]. The estimators' parameters are the sensor's; the
    /// tracker's own are [`TrackerConfig::new`]'s, with the EKF's initial velocity STD (the
    /// state is the kinematic error and its rate, as in the bare EKF).
    ///
    /// # Errors
    /// As [`Tracker::new`].
    pub fn use_tracker(&mut self) -> OpenLoopResult<()> {
        let mut config = TrackerConfig::new(self.estimator_config.clone());
        // The state is the kinematic error, whose rate is the EKF's prior (not a free
        // sender's: TrackerConfig's default of 0.1 m/s).
        config.initial_velocity_std_m_per_s =
            self.estimator_config.ekf.initial_velocity_std_m_per_s;
        let tracker = Tracker::new(config)?;
        self.tracker = Some(Box::new(tracker));
        self.last_track = None;
        Ok(())
    }

    /// With [`Self::use_tracker`]: the tracker's output of the last sample (its flags, its
    /// error covariance [`TrackOutput::error_covariance_m2`]); `None` without a tracker,
    /// before the first sample and after an estimator error.
    pub fn last_track_output(&self) -> Option<&TrackOutput> {
        self.last_track.as_ref()
    }
    /// Samples at which the estimator reported an error.
    pub fn errors(&self) -> u64 {
        self.errors
    }
    /// The last estimator error, if any.
    pub fn last_error(&self) -> Option<&EstimationError> {
        self.last_error.as_ref()
    }
    /// Samples on which the moving sender was silent because the reference senders took the
    /// sample period's slots (0 when they fit beside it, as at the thesis's 50 Hz).
    pub fn yielded_samples(&self) -> u64 {
        self.yielded_samples
    }
    /// The turbulence TOF noise of the moving sender at the last sample, per microphone, s.
    pub fn last_turbulence_s(&self) -> &[f64] {
        &self.last_turbulence_s
    }
    /// The turbulence TOF noise of the moving sender at the last sample after the
    /// compensation of Sec. 7.2.4 (`eta_i - K_i v_i`, the thesis's Fig. 8.6 right), for
    /// microphone `mic`, s; the uncompensated noise when the estimator does not compensate;
    /// `None` if `mic` is not a microphone index.
    pub fn last_compensated_turbulence_s(&self, mic: usize) -> Option<f64> {
        let eta = self.last_turbulence_s.get(mic)?;
        Some(eta - self.estimator.compensation().get(mic)?.correction_s)
    }
    /// The TOF readings of the last sample as the estimator used them (after the slip
    /// recovery), per microphone, s.
    pub fn last_tof_s(&self) -> &[Option<f64>] {
        &self.tof
    }

    /// Starts recording every reading (see [`crate::recording`]), with storage reserved for
    /// `samples` controller samples (more are recorded too, reallocating). Replaces a
    /// recording in progress.
    pub fn record(&mut self, samples: usize) {
        let setup = RecordingSetup {
            microphones_m: self.mics.clone(),
            references_m: self.references.clone(),
            atmosphere: self.atmosphere,
            sample_period_s: self.sample_period_s,
            acoustic_delay_s: self.acoustic_delay_s,
            reference_period_samples: self.estimator.reference_period_ticks(),
            n_r_pseudo_noise: self
                .estimator
                .reference_filters()
                .first()
                .map_or(0.0, |f| f.config().n_r_pseudo_noise),
            tof_std_at_1m_s: self.tof_std_at_1m_s,
            reading_noise: self.reading_noise,
        };
        self.recording = Some(SensorRecording::with_capacity(setup, samples));
    }

    /// Ends the recording and returns it (`None` if [`Self::record`] was not called).
    pub fn take_recording(&mut self) -> Option<SensorRecording> {
        self.recording.take()
    }

    fn generate(&mut self, input: &MeasurementInput) {
        let t = input.time_s;
        let y = input.true_position;
        let emitted = match self.prev_true {
            Some(p) => y - (y - p) * (self.acoustic_delay_s / self.sample_period_s),
            None => y,
        };
        self.prev_true = Some(y);
        let q = input.joints;
        let emitted_joints = match self.prev_joints {
            Some(p) => q - (q - p) * (self.acoustic_delay_s / self.sample_period_s),
            None => q,
        };
        self.prev_joints = Some(q);
        if let Some(rec) = &mut self.recording {
            rec.push_sample(RecordedSample {
                tick: input.tick,
                time_s: t,
                emission_time_s: t - self.acoustic_delay_s,
                moving_pulse: true,
                true_position_m: emitted,
                true_position_at_sample_m: y,
                joints_rad: emitted_joints,
                estimate_m: None,
            });
        }
        self.noise
            .sample_into(t, &mut self.moving_noise, &mut self.reference_noise);
        let m = self.mics.len();
        let atmosphere = self.schedule.atmosphere_at(t, &self.atmosphere);
        let reference_sample = self.estimator.reference_due(input.tick);
        // The moving sender is silent when it yields its slot: no pulse, no reading, nothing
        // for the faults to act on.
        let yields = self.moving_yields && reference_sample;
        for i in 0..m {
            if yields {
                self.last_turbulence_s[i] = self.moving_noise[i];
                self.tof[i] = None;
                continue;
            }
            let mic = &self.mics[i];
            let d = (mic - emitted).norm();
            let w = self.white.sample(&mut self.white_rngs[i], d);
            self.last_turbulence_s[i] = self.moving_noise[i];
            let mut tof =
                Some(inverse_velocity_tof(&atmosphere, &emitted, mic) + self.moving_noise[i] + w);
            tof = self
                .schedule
                .apply_moving(t, i, tof, &mut self.fault_counts);
            for f in &self.faults {
                match *f {
                    ChannelFault::Missing { mic, from_s, to_s }
                        if mic == i && t >= from_s && t < to_s =>
                    {
                        tof = None
                    }
                    ChannelFault::Outlier {
                        mic,
                        time_s,
                        offset_s,
                    } if mic == i && (t - time_s).abs() < 0.5 * self.sample_period_s => {
                        tof = tof.map(|v| v + offset_s)
                    }
                    _ => {}
                }
            }
            self.tof[i] = tof;
        }
        if reference_sample {
            // The moving pulse leaves T_D before the sample; reference j in slot j + 1 after
            // it (slot j when the moving sender yields): its turbulence is that of its own
            // emission time (the moving sender's is taken at the sample time: 5.8 ms against
            // a turbulence correlated over seconds).
            let frame_start = t - self.acoustic_delay_s;
            let first_slot = if yields {
                self.yielded_samples += 1;
                0
            } else {
                1
            };
            for (j, r) in self.references.iter().enumerate() {
                let t_j = frame_start + self.multiplex.emission_time_s(0, j + first_slot);
                self.noise.sample_into(
                    t_j,
                    &mut self.slot_moving_noise,
                    &mut self.slot_reference_noise,
                );
                self.reference_noise[j * m..(j + 1) * m]
                    .copy_from_slice(&self.slot_reference_noise[j * m..(j + 1) * m]);
                for i in 0..m {
                    let mic = &self.mics[i];
                    let d = (mic - r).norm();
                    let k = j * m + i;
                    let w = self.white.sample(&mut self.white_rngs[m + k], d);
                    self.reference_tof[k] = self.schedule.apply_reference(
                        t,
                        i,
                        Some(
                            inverse_velocity_tof(&atmosphere, r, mic) + self.reference_noise[k] + w,
                        ),
                        &mut self.fault_counts,
                    );
                }
                if let Some(rec) = &mut self.recording {
                    rec.push_reference(
                        RecordedReferencePulse {
                            reference: j,
                            tick: input.tick,
                            emission_time_s: t_j,
                        },
                        &self.reference_tof[j * m..(j + 1) * m],
                    );
                }
            }
        }
        if yields && let Some(rec) = &mut self.recording {
            rec.mark_no_moving_pulse();
        }
    }
}

impl UltrasoundSensor {
    /// Carrier-slip recovery of the moving sender's readings with the EKF's predicted TOF
    /// (Sec. 4.3.3) and its STD, by [`crate::faults::guarded_slip_correction`] (the rule of
    /// `ultrapose track`). The prior is the state propagated one sample with its rate, at the
    /// nominal position (not delayed by T_D: the 5.8 ms delay moves the prior by less than
    /// 0.2 mm at the thesis's speeds, far inside the 4.3 mm of half a carrier period); its
    /// STD is `sqrt(g^T P g + R)` with the position covariance `P` propagated one sample
    /// (double integrator with the EKF's `q_a`), the TOF gradient `g` and the EKF's reading
    /// variance `R` (uncompensated), as `Tracker::predicted_tof_with_std_s` computes it.
    fn recover_slips(&mut self, input: &MeasurementInput) {
        let st = self.estimator.ekf_state();
        if st.stats().steps == 0 {
            return;
        }
        let x = st.x();
        let ts = self.sample_period_s;
        let y = input.nominal_position + x.fixed_rows::<3>(0) + x.fixed_rows::<3>(3) * ts;
        let p = st.covariance();
        let ekf = self.estimator.ekf().config();
        let (pp, pv, vv) = (
            p.fixed_view::<3, 3>(0, 0).into_owned(),
            p.fixed_view::<3, 3>(0, 3).into_owned(),
            p.fixed_view::<3, 3>(3, 3).into_owned(),
        );
        let cov = pp
            + (pv + pv.transpose()) * ts
            + vv * (ts * ts)
            + nalgebra::Matrix3::identity() * (ekf.qa_m2_per_s3 * ts * ts * ts / 3.0);
        let f = &self.estimator.reference_filters()[0];
        let atm = f.atmosphere(&self.estimator.reference_states()[0]);
        for i in 0..self.mics.len() {
            if let Some(t) = self.tof[i] {
                let mic = &self.mics[i];
                let prior = inverse_velocity_tof(&atm, &y, mic);
                let g = inverse_velocity_tof_gradient(&atm, &y, mic);
                let var = (g.transpose() * cov * g)[(0, 0)]
                    + ekf.noise.variance_s2((mic - y).norm(), 1.0, 0.0);
                self.tof[i] = Some(self.schedule.recover_slip(
                    t,
                    prior,
                    var.max(0.0).sqrt(),
                    &mut self.fault_counts,
                ));
            }
        }
    }
}

impl UltrasoundSensor {
    /// After the EKF's step: the exclusion's readmission test (a withheld reading within the
    /// EKF's gate of the updated estimate, `nu^2 <= gate^2 (g^T P g + R)`, as the tracker's
    /// `check_excluded`) and new exclusions.
    fn update_exclusion(&mut self, input: &MeasurementInput) {
        let st = self.estimator.ekf_state();
        let ekf = self.estimator.ekf().config();
        let y = input.nominal_position + st.x().fixed_rows::<3>(0);
        let pp = st.covariance().fixed_view::<3, 3>(0, 0).into_owned();
        let f = &self.estimator.reference_filters()[0];
        let atm = f.atmosphere(&self.estimator.reference_states()[0]);
        let gate = ekf.gate_sigma;
        let mics = &self.mics;
        self.exclusion.update(
            &self.tof,
            st.consecutive_rejections(),
            ekf.max_consecutive_rejections,
            |i, z| {
                let mic = &mics[i];
                let nu = z - inverse_velocity_tof(&atm, &y, mic);
                let g = inverse_velocity_tof_gradient(&atm, &y, mic);
                let s = (g.transpose() * pp * g)[(0, 0)]
                    + ekf.noise.variance_s2((mic - y).norm(), 1.0, 0.0);
                nu * nu <= gate * gate * s
            },
        );
    }
}

impl UltrasoundSensor {
    /// [`PositionMeasurement::measure`] with the tracker in the loop
    /// ([`Self::use_tracker`]), after the readings of this sample were generated: slip
    /// recovery with the tracker's prediction, then the tracker's step; `None` while it has
    /// no first fix (no estimate yet) and on an error (counted).
    fn measure_tracked(&mut self, input: &MeasurementInput) -> Option<Point3<f64>> {
        let tracker = self.tracker.as_deref_mut()?;
        if self.schedule.slip_recovery_period_s.is_some() && tracker.is_initialized() {
            tracker.predicted_tof_with_std_s(
                input.time_s,
                Some(input.nominal_position),
                &mut self.tracker_prediction,
            );
            for (t, p) in self.tof.iter_mut().zip(&self.tracker_prediction) {
                if let (Some(z), Some((prior, std))) = (*t, *p) {
                    *t = Some(
                        self.schedule
                            .recover_slip(z, prior, std, &mut self.fault_counts),
                    );
                }
            }
        }
        // Readings of channels the tracker has excluded are withheld from its EKF (counted
        // as the sensor's own exclusion counts them: excluded before this sample).
        let excluded = self.last_track.map_or(0, |o| o.excluded_mask);
        for (i, t) in self.tof.iter().enumerate().take(64) {
            if excluded & (1 << i) != 0 && t.is_some_and(|v| v.is_finite() && v > 0.0) {
                self.fault_counts.withheld += 1;
            }
        }
        // The reference readings are generated on the estimators' reference ticks, which are
        // the tracker's (tick 0 at time 0, the same period and phase).
        let due = self.estimator.reference_due(input.tick);
        let r = tracker.step(&TrackerInput {
            time_s: input.time_s,
            tof_s: &self.tof,
            reference_tof_s: due.then_some(&self.reference_tof[..]),
            nominal_m: Some(input.nominal_position),
        });
        let y = match r {
            Ok(out) => {
                self.atmosphere_log.note(input.time_s, &out.atmosphere);
                self.last_track = Some(out);
                (out.status != TrackStatus::Initializing).then_some(out.position_m)
            }
            Err(e) => {
                self.errors += 1;
                self.last_error = Some(e);
                self.last_track = None;
                None
            }
        };
        if let Some(rec) = &mut self.recording {
            rec.set_last_estimate(y);
        }
        y
    }
}

impl PositionMeasurement for UltrasoundSensor {
    fn measure(&mut self, input: &MeasurementInput) -> Option<Point3<f64>> {
        self.generate(input);
        // The recording holds the readings as the sensor delivers them (faults as injected),
        // not what the slip recovery of the simulated estimator made of them.
        if let Some(rec) = &mut self.recording {
            rec.set_last_tof(&self.tof);
        }
        if self.tracker.is_some() {
            return self.measure_tracked(input);
        }
        if self.schedule.slip_recovery_period_s.is_some() {
            self.recover_slips(input);
        }
        // With faults injected, a channel the gate keeps rejecting while three or more others
        // update the filter is excluded instead of re-acquired (crate::faults::ChannelExclusion);
        // fault-free runs (the thesis's experiments) are the EKF's alone.
        let screen = !self.schedule.faults.is_empty();
        if screen {
            self.exclusion
                .withhold(&mut self.tof, &mut self.fault_counts);
        }
        let due = self.estimator.reference_due(input.tick);
        let r = self.estimator.step(&EstimatorInput {
            tick: input.tick,
            nominal_position: input.nominal_position,
            tof_s: &self.tof,
            reference_tof_s: due.then_some(&self.reference_tof[..]),
            qa_m2_per_s3: None,
        });
        if screen && r.is_ok() {
            self.update_exclusion(input);
        }
        if r.is_ok() {
            let status = self.estimator.atmosphere_status();
            self.atmosphere_log.note(input.time_s, &status);
        }
        let y = match r {
            Ok(out) => Some(out.position),
            Err(e) => {
                self.errors += 1;
                self.last_error = Some(e);
                None
            }
        };
        if let Some(rec) = &mut self.recording {
            rec.set_last_estimate(y);
        }
        y
    }
}

/// An open-loop experiment of Sec. 8.3.1.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenLoopConfig {
    /// Preset name (`ekf-tc1-kp1-nc1`, ...).
    pub name: String,
    /// The circle.
    pub circle: Circle,
    /// Kinematic error parameters of the true robot (Table 8.2).
    pub errors: KinematicErrorParams,
    /// Arm configuration.
    pub configuration: Configuration,
    /// Noise set (Table 8.3).
    pub noise_set: NoiseSet,
    /// Seed of all random streams (the preset's default: the noise set's n1).
    pub seed: u64,
    /// Compensate with the reference sender (Sec. 7.2.4).
    pub compensated: bool,
    /// How `q_a` is chosen.
    pub qa_rule: QaRule,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Controller period, s.
    pub sample_period_s: f64,
    /// Statistics start, s.
    pub warmup_s: f64,
    /// Reference filter period in controller samples (25: 2 Hz at 20 ms, Sec. 7.2.2).
    pub reference_period_ticks: u32,
    /// How the estimators evaluate (6.10) for the compensation gains and the reference
    /// filter's channel correlation (exact; or App. A, as the thesis proposes for real time).
    pub estimator_covariance_evaluation: PiiEvaluation,
    /// How the realization of the noise evaluates the channel covariance (exact (6.10) by
    /// default; with App. A per microphone Table 8.4's compensated values lie inside our seed
    /// spread, see [`RealizationCovariance::AppendixAPerMicrophone`]).
    pub realization_covariance: RealizationCovariance,
}

/// The open-loop presets: (name, circle, kinematic errors, noise set, duration).
const PRESETS: [(&str, Circle, u8, u8, f64); 7] = [
    ("ekf-tc1-kp1-nc1", Circle::TC1, 1, 1, 62.0),
    ("ekf-tc1-kp1-nc2", Circle::TC1, 1, 2, 62.0),
    ("ekf-tc2-kp1-nc1", Circle::TC2, 1, 1, 260.0),
    ("ekf-tc2-kp1-nc2", Circle::TC2, 1, 2, 260.0),
    ("ekf-tc3-kp2-nc1", Circle::TC3, 2, 1, 62.0),
    ("ekf-tc3-kp2-nc2", Circle::TC3, 2, 2, 62.0),
    ("ekf-tc4-kp2-nc1", Circle::TC4, 2, 1, 62.0),
];

/// The thesis's Table 8.4 for one open-loop preset: the estimation error of one noise
/// realization (NC1's or NC2's seed in MATLAB), mm, x y z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisTable84 {
    /// STD of the regular (uncompensated) estimation error.
    pub regular_std_mm: [f64; 3],
    /// STD of the compensated estimation error.
    pub compensated_std_mm: [f64; 3],
    /// Maximum absolute regular error, where this code reads it from the table (TC1-NC1).
    pub regular_max_mm: Option<[f64; 3]>,
    /// Maximum absolute compensated error (TC1-NC1).
    pub compensated_max_mm: Option<[f64; 3]>,
}

/// Table 8.4 of the thesis (Sec. 8.3.1) for the open-loop preset `preset`; `None` for a
/// name without a column (TC4 has no NC2 column).
pub fn thesis_table_8_4(preset: &str) -> Option<ThesisTable84> {
    let std = |regular_std_mm, compensated_std_mm| ThesisTable84 {
        regular_std_mm,
        compensated_std_mm,
        regular_max_mm: None,
        compensated_max_mm: None,
    };
    Some(match preset.to_ascii_lowercase().as_str() {
        "ekf-tc1-kp1-nc1" => ThesisTable84 {
            regular_max_mm: Some([0.31, 0.30, 0.38]),
            compensated_max_mm: Some([0.10, 0.11, 0.13]),
            ..std([0.10, 0.12, 0.13], [0.034, 0.038, 0.052])
        },
        "ekf-tc1-kp1-nc2" => std([0.11, 0.091, 0.13], [0.038, 0.043, 0.052]),
        "ekf-tc2-kp1-nc1" => std([0.11, 0.11, 0.10], [0.047, 0.033, 0.044]),
        "ekf-tc2-kp1-nc2" => std([0.090, 0.078, 0.092], [0.045, 0.039, 0.050]),
        "ekf-tc3-kp2-nc1" => std([0.10, 0.13, 0.13], [0.036, 0.040, 0.046]),
        "ekf-tc3-kp2-nc2" => std([0.089, 0.094, 0.12], [0.032, 0.040, 0.042]),
        "ekf-tc4-kp2-nc1" => std([0.10, 0.12, 0.12], [0.04, 0.031, 0.048]),
        _ => return None,
    })
}

/// Names of the open-loop presets.
pub fn open_loop_preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|p| p.0).collect()
}

/// The open-loop preset `name` (regular, the noise set's seed, RMS rule for `q_a`). Durations:
/// TC1, TC3, TC4 62 s, TC2 260 s (one revolution). The thesis does not state them; the
/// window matters because the STD is taken about the window mean and the noise is
/// correlated over 20-30 s: on TC4 a 20 s window gives a regular STD of 0.073 mm (mean of 100
/// seeds), 62 s gives 0.092 mm, closer to the thesis's 0.10-0.12 mm.
///
/// # Errors
/// [`OpenLoopError::UnknownPreset`].
pub fn open_loop_preset(name: &str) -> OpenLoopResult<OpenLoopConfig> {
    let lname = name.to_ascii_lowercase();
    let p = PRESETS
        .iter()
        .find(|p| p.0 == lname)
        .ok_or_else(|| OpenLoopError::UnknownPreset {
            name: name.to_string(),
            known: open_loop_preset_names().join(", "),
        })?;
    let noise_set = if p.3 == 1 {
        NoiseSet::NC1
    } else {
        NoiseSet::NC2
    };
    Ok(OpenLoopConfig {
        name: p.0.to_string(),
        circle: p.1,
        errors: if p.2 == 1 {
            KinematicErrorParams::kp1()
        } else {
            KinematicErrorParams::kp2()
        },
        configuration: Configuration::LEFT_UP,
        noise_set,
        seed: noise_set.seed,
        compensated: false,
        qa_rule: QaRule::KinematicErrorRms,
        duration_s: p.4,
        sample_period_s: 0.02,
        warmup_s: 2.0,
        reference_period_ticks: 25,
        estimator_covariance_evaluation: PiiEvaluation::Exact,
        realization_covariance: RealizationCovariance::Exact,
    })
}

/// Summary of one open-loop run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OpenLoopSummary {
    /// Preset name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Whether compensated.
    pub compensated: bool,
    /// Simulated time, s.
    pub duration_s: f64,
    /// `q_a` used, m^2/s^3.
    pub qa_m2_per_s3: f64,
    /// Estimation error `y_hat - y_c` from `warmup_s` on, mm (max, std, rms per axis).
    pub estimation_error_mm: AxisSummary,
    /// Kinematic error `T(q_c) - T_hat(q_c)`, mm.
    pub kinematic_error_mm: AxisSummary,
    /// Turbulence TOF noise of the moving sender per microphone converted to mm (times
    /// 342 m/s), over the same window (the thesis's Fig. 8.6 "about 0.1 mm").
    pub measurement_noise_mm: AxisSummary,
    /// The same after the compensation of Sec. 7.2.4 (`eta_i - K_i v_i`; equal to
    /// `measurement_noise_mm` when not compensated), mm: Fig. 8.6 right, "smaller by a factor
    /// 2-3".
    pub compensated_noise_mm: AxisSummary,
    /// Readings rejected by the EKF's gate.
    pub rejected: u64,
    /// Readings missing.
    pub missing: u64,
    /// Samples at which the estimator failed.
    pub estimator_errors: u64,
    /// How the noise was realized (`exact`, `appendix-a`,
    /// [`RealizationCovariance::name`]).
    pub noise_realization: &'static str,
}

/// The joints, true and nominal positions along the desired circle at the controller rate.
pub(crate) struct Path {
    pub(crate) time_s: Vec<f64>,
    pub(crate) joints: Vec<Vector3<f64>>,
    pub(crate) true_m: Vec<Point3<f64>>,
    pub(crate) nominal_m: Vec<Point3<f64>>,
}

pub(crate) fn path(config: &OpenLoopConfig) -> OpenLoopResult<Path> {
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&config.errors);
    let traj = Trajectory::Circle(config.circle);
    let n = (config.duration_s / config.sample_period_s).round() as usize + 1;
    let mut p = Path {
        time_s: Vec::with_capacity(n),
        joints: Vec::with_capacity(n),
        true_m: Vec::with_capacity(n),
        nominal_m: Vec::with_capacity(n),
    };
    for k in 0..n {
        let t = k as f64 * config.sample_period_s;
        let yd = traj.sample(t).position;
        let q = nominal
            .inverse_ignoring_limits(&yd, config.configuration)
            .map_err(|source| OpenLoopError::Kinematics { time_s: t, source })?;
        p.time_s.push(t);
        p.joints.push(q);
        p.true_m.push(truth.forward(&q));
        p.nominal_m.push(nominal.forward(&q));
    }
    Ok(p)
}

pub(crate) fn qa_for(config: &OpenLoopConfig, path: &Path) -> OpenLoopResult<f64> {
    qa_for_rule(
        config.qa_rule,
        &Trajectory::Circle(config.circle),
        &path.true_m,
        &path.nominal_m,
        config.sample_period_s,
    )
}

/// `q_a` (m^2/s^3) by `rule` for a run along `trajectory`: the fixed value, the Sec. 7.2.3
/// bound at the trajectory's steady state, or (Sec. 8.3.1) the squared RMS of the kinematic
/// error acceleration, from `true_m[k] - nominal_m[k]` sampled every `sample_period_s` (s)
/// by second differences.
///
/// # Errors
/// A negative or non-finite fixed value, too few samples, or non-finite data.
pub fn qa_for_rule(
    rule: QaRule,
    trajectory: &Trajectory,
    true_m: &[Point3<f64>],
    nominal_m: &[Point3<f64>],
    sample_period_s: f64,
) -> OpenLoopResult<f64> {
    match rule {
        QaRule::Fixed(q) => {
            if q.is_finite() && q >= 0.0 {
                Ok(q)
            } else {
                Err(OpenLoopError::OutOfRange {
                    name: "qa_m2_per_s3",
                    value: q,
                    accepted: "[0, inf)",
                })
            }
        }
        QaRule::AccelerationBound { a2, a0 } => {
            // The bound's steady value (after the start-up phase).
            let s = trajectory.sample(trajectory.settle_time_s() + 1.0);
            Ok(qa_from_bound(&s.acceleration, &s.velocity, a2, a0)?)
        }
        _ => {
            let ts2 = sample_period_s * sample_period_s;
            let e: Vec<Vector3<f64>> = true_m.iter().zip(nominal_m).map(|(a, b)| a - b).collect();
            let acc: Vec<Vector3<f64>> = e
                .windows(3)
                .map(|w| (w[2] - 2.0 * w[1] + w[0]) / ts2)
                .collect();
            Ok(qa_from_rms(&acc)?)
        }
    }
}

pub(crate) fn check(config: &OpenLoopConfig) -> OpenLoopResult<()> {
    for (name, v) in [
        ("duration_s", config.duration_s),
        ("sample_period_s", config.sample_period_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(OpenLoopError::OutOfRange {
                name,
                value: v,
                accepted: "(0, inf)",
            });
        }
    }
    if config.reference_period_ticks == 0 {
        return Err(OpenLoopError::OutOfRange {
            name: "reference_period_ticks",
            value: 0.0,
            accepted: "[1, inf)",
        });
    }
    if !(config.warmup_s.is_finite()
        && config.warmup_s >= 0.0
        && config.warmup_s < config.duration_s)
    {
        return Err(OpenLoopError::OutOfRange {
            name: "warmup_s",
            value: config.warmup_s,
            accepted: "[0, duration_s)",
        });
    }
    Ok(())
}

/// The simulated sensor of the experiment `config` with `q_a` (m^2/s^3) and the
/// compensation flag: [`SensorConfig::thesis_circle`] at the experiment's rates and
/// estimator options.
///
/// # Errors
/// Invalid parameters of the estimators or of the virtual path.
pub fn sensor_config(
    config: &OpenLoopConfig,
    qa_m2_per_s3: f64,
    compensated: bool,
) -> OpenLoopResult<SensorConfig> {
    let mut sc = SensorConfig::thesis_circle(
        &config.circle,
        config.noise_set,
        config.seed,
        qa_m2_per_s3,
        compensated,
        config.duration_s,
    )?;
    sc.set_sample_period(config.sample_period_s, Some(config.reference_period_ticks));
    sc.realization_covariance = config.realization_covariance;
    let evaluation = config.estimator_covariance_evaluation;
    sc.estimator.ekf.noise = sc.estimator.ekf.noise.with_evaluation(evaluation)?;
    for r in &mut sc.estimator.references {
        r.noise = r.noise.with_evaluation(evaluation)?;
    }
    Ok(sc)
}

/// Runs the experiment once with the configured `compensated` flag.
///
/// # Errors
/// Invalid parameters; an unreachable trajectory; failing estimators or realization.
pub fn run_open_loop(config: &OpenLoopConfig) -> OpenLoopResult<OpenLoopSummary> {
    let mut r = run_open_loop_with(config, &[config.compensated], &[])?;
    Ok(r.remove(0))
}

/// Runs the experiment for each `compensated` flag in `modes` on the same noise realization,
/// with the channel `faults` injected.
///
/// # Errors
/// As [`run_open_loop`].
pub fn run_open_loop_with(
    config: &OpenLoopConfig,
    modes: &[bool],
    faults: &[ChannelFault],
) -> OpenLoopResult<Vec<OpenLoopSummary>> {
    Ok(run_open_loop_inner(config, modes, faults, false)?
        .into_iter()
        .map(|(s, _)| s)
        .collect())
}

/// Runs the experiment once (`config.compensated`) and records the sensor's readings
/// ([`crate::recording`]).
///
/// # Errors
/// As [`run_open_loop`].
pub fn run_open_loop_recorded(
    config: &OpenLoopConfig,
) -> OpenLoopResult<(OpenLoopSummary, SensorRecording)> {
    match run_open_loop_inner(config, &[config.compensated], &[], true)?.pop() {
        Some((summary, Some(recording))) => Ok((summary, recording)),
        // Not reached: one mode was run with recording on.
        _ => Err(OpenLoopError::OutOfRange {
            name: "recorded runs",
            value: 0.0,
            accepted: "one",
        }),
    }
}

fn run_open_loop_inner(
    config: &OpenLoopConfig,
    modes: &[bool],
    faults: &[ChannelFault],
    record: bool,
) -> OpenLoopResult<Vec<(OpenLoopSummary, Option<SensorRecording>)>> {
    check(config)?;
    let path = path(config)?;
    let qa = qa_for(config, &path)?;
    let mut out = Vec::with_capacity(modes.len());
    // One realization for all modes: regular and compensated see the same noise.
    let mut noise = None;
    for &compensated in modes {
        let mut sc = sensor_config(config, qa, compensated)?;
        sc.faults = faults.to_vec();
        let realized = match &noise {
            Some(n) => n,
            None => noise.insert(UltrasoundSensor::realize_noise(&sc)?),
        };
        let mut sensor = UltrasoundSensor::with_noise(sc, realized.clone())?;
        if record {
            sensor.record(path.time_s.len());
        }
        let mut est = AxisStats::default();
        let mut kin = AxisStats::default();
        let mut noise = AxisStats::default();
        let mut residual = AxisStats::default();
        for k in 0..path.time_s.len() {
            let t = path.time_s[k];
            let input = MeasurementInput {
                tick: k as u64,
                time_s: t,
                true_position: path.true_m[k],
                joints: path.joints[k],
                nominal_position: path.nominal_m[k],
            };
            let y = sensor.measure(&input);
            if t + 1e-9 >= config.warmup_s {
                if let Some(y) = y {
                    est.push(&(y - path.true_m[k]), t);
                }
                kin.push(&(path.true_m[k] - path.nominal_m[k]), t);
                let tn = sensor.last_turbulence_s();
                noise.push(&(Vector3::new(tn[0], tn[1], tn[2]) * 342.0), t);
                let r = |i: usize| sensor.last_compensated_turbulence_s(i).unwrap_or(tn[i]);
                residual.push(&(Vector3::new(r(0), r(1), r(2)) * 342.0), t);
            }
        }
        let stats = *sensor.estimator().ekf_state().stats();
        let recording = sensor.take_recording();
        let summary = OpenLoopSummary {
            scenario: config.name.clone(),
            seed: config.seed,
            compensated,
            duration_s: config.duration_s,
            qa_m2_per_s3: qa,
            estimation_error_mm: est.summary(1e3),
            kinematic_error_mm: kin.summary(1e3),
            measurement_noise_mm: noise.summary(1e3),
            compensated_noise_mm: residual.summary(1e3),
            rejected: stats.rejected,
            missing: stats.missing,
            estimator_errors: sensor.errors(),
            noise_realization: config.realization_covariance.name(),
        };
        out.push((summary, recording));
    }
    Ok(out)
}

/// Runs the regular and the compensated experiment for each seed in `seeds` (sequentially;
/// the crate has no thread pool dependency). Returns `(regular, compensated)` per seed.
///
/// # Errors
/// As [`run_open_loop`].
pub fn run_open_loop_seeds(
    config: &OpenLoopConfig,
    seeds: impl IntoIterator<Item = u64>,
) -> OpenLoopResult<Vec<(OpenLoopSummary, OpenLoopSummary)>> {
    let mut out = Vec::new();
    for seed in seeds {
        let mut c = config.clone();
        c.seed = seed;
        let mut r = run_open_loop_with(&c, &[false, true], &[])?;
        let cmp = r.pop().expect("two modes");
        let reg = r.pop().expect("two modes");
        out.push((reg, cmp));
    }
    Ok(out)
}
