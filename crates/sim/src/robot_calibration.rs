//! Robot kinematic calibration with the ultrasound sensor (thesis Ch. 1, Sec. 7.3): plans,
//! their execution with the full sensor model, the parametric fit, plan design, and the
//! nonparametric calibration along a trajectory.
//!
//! # Parametric calibration
//!
//! A [`CalibrationPlan`] is a list of joint poses (spread over the sensor's working volume,
//! away from the shoulder and elbow singularities, elbow up and down) and a stand-still time
//! per pose. [`simulate_plan`] executes it on a "true" robot: at each pose the sender stands
//! still, the three microphones and the reference sender of the thesis's layout
//! (Sec. 8.1.1) receive pulses at `sample_rate_hz` (reference at `reference_rate_hz`) with the
//! Table 8.3 noise (3rd-order time model, spatial correlation (6.10), white background and
//! reverberation), and the measured position is the **static multilateration of the TOFs
//! averaged over the stand-still** (after `settle_s`).
//!
//! Why not the EKF: at stand-still the kinematic error is constant, and the best estimate of
//! a constant from a window of readings is their (generalized-least-squares) average; the EKF
//! would give an exponentially weighted average with a window set by `q_a`, never better.
//! More importantly, the EKF models the measurement noise as white (the thesis's choice of no
//! noise states, Sec. 7.2.1), so its covariance ignores the ~30 s correlation of the
//! turbulence and would be several times too optimistic for a long average. The dwell
//! average has an exact covariance under the noise model: for a window of length `T` the
//! turbulence averages to `v(T) P_space` with `v(T) = (2/T) int_0^T (1 - tau/T) rho(tau) dtau`
//! (`rho` the autocorrelation of the time model, Sec. 6.2.1; `P_space` from (6.10)), the white
//! parts to `sigma^2 / N`. That covariance is what makes the parameter standard deviations
//! honest, and it is what the plan design needs. The thesis itself recommends "the TOF for
//! each microphone is averaged over 2-3 minutes" for the microphone calibration (Sec. 7.3).
//!
//! The reference sender is used in one of three ways ([`AtmosphereHandling`]):
//! * `Known`: the atmosphere is the calibrated prior (no reference); the sim's atmosphere does
//!   not drift (Sec. 8.1), so this is valid in simulation only;
//! * `ReferenceInverseSpeed`: each dwell estimates `n_r` and, when the reference rays separate
//!   them (microphones at different heights), `n_grad` from the reference sender's averaged
//!   TOFs by least squares (as the reference filter (7.7) does), which follows a drifting
//!   speed of sound and, because nearby rays share turbulence, also cancels part of it;
//! * `ReferenceKriging` (default): universal kriging. The offset of the atmosphere from the
//!   prior (`n_r` and, when separated, `n_grad`) is the unknown trend, estimated from the
//!   reference residuals by generalized least squares, and the rest of the residuals predict
//!   the moving sender's turbulence by the best linear predictor `K = C_mr C_rr^-1` (the
//!   dwell-average version of Sec. 7.2.4's compensation): `B = K + (G_m - K G_r) A` with
//!   `A = (G_r^T C_rr^-1 G_r)^-1 G_r^T C_rr^-1`, `G` the derivatives of (7.6) with respect to
//!   `(n_r, n_grad)`. Because `B G_r = G_m`, a prior that is off (a constant speed of sound
//!   that is wrong, a gradient left out) is removed exactly, which is what the reference
//!   sender is for (Sec. 7.2.2); with a plain `K` (simple kriging, the prior trusted) a speed
//!   1 m/s off left a reduced chi-square of 78 in the rows of a 12-pose run.
//!
//! In every case the TOF error after the correction is `e = nu_m + w_m - B (nu_r + w_r)` with a
//! known matrix `B`, so its covariance `C_e = C_mm - B C_rm - C_mr B^T + B C_rr B^T` is exact,
//! and the position covariance is `(H^T C_e^-1 H)^-1` (7.4 with correlated noise).
//!
//! In [`simulate_plan`] the correction gain and the covariance are evaluated at the true
//! sender position; both vary on the scale of the correlation distance (D1 = 0.6 m), so the
//! millimetre-accurate nominal position a real user has gives the same values.
//!
//! Approximation (stated): rows are treated as independent. Consecutive dwells share
//! turbulence through the time model (the dominant poles at -0.03 +- j0.031 Hz decay in about
//! 5 s), so for dwells of 20 s and more the neglected correlation is small; the seed study in
//! the tests checks the coverage of the reported standard deviations.
//!
//! # Results
//!
//! `cargo test -p ultrapose-sim --release --test robot_calibration -- --nocapture`, NC1
//! noise, the thesis layout around the TC1 centre, [`AtmosphereHandling::ReferenceKriging`]:
//!
//! * a 38 s average (40 s stand-still, 2 s settling) locates a pose to 0.019 mm RMS per axis
//!   (0.026 mm with `n_r`, `n_grad` from the reference, 0.047 mm without reference); the
//!   normalized squared errors average 0.95, 0.95, 1.00 per dof (honest covariances; with the
//!   prior trusted by simple kriging it was 0.018 mm, but a wrong prior then biased the rows);
//! * 20 poses x 40 s (900 s in all) recover KP1 and KP2 with errors below 0.015 mm and
//!   0.002 deg (acceptance: 0.2 mm, 0.02 deg), reported sd 0.004-0.010 mm and
//!   0.0005-0.0011 deg, all 36 errors (2 sets x 3 seeds x 6) within 2.1 sd; over 300 seeds the
//!   empirical sd is 1.00-1.07 times the reported one;
//! * after calibration the open-loop TC1 kinematic error falls from 6.8 mm (KP1; 7.0 mm
//!   KP2) maximum norm to 0.010 mm, below the sensor's instantaneous noise (about 0.1 mm per
//!   axis, Table 8.4): the remaining error is the calibration's own;
//! * the trade-off (predicted, 8-40 poses x 5-160 s) is printed by `plan_design_trade_off`:
//!   the sd falls only as `T^-0.19` between 5 and 10 s of stand-still (the turbulence is
//!   correlated over tens of seconds) and as `T^-1/2` beyond about 60 s; already 8 poses x 5 s
//!   (80 s) meet the acceptance at 3 sd (0.036 mm, 0.004 deg). The thesis's noise model has no
//!   bias terms (Sec. 8.1: atmospheric and electronic biases neglected), so these numbers
//!   are the noise-limited accuracy; on a real arm, sound-speed drift
//!   (`ReferenceInverseSpeed`), transducer offsets and non-geometric errors set the floor;
//! * nonparametric: TC1-KP1 recorded at 1/5 speed (250 s) and compensated at full speed:
//!   maximum kinematic error 6.8 mm -> 0.075 mm (91x); TC1-KP2 from a map interpolated
//!   between circles of 180 and 220 mm radius recorded at 1/3 speed: 7.0 mm -> 0.13 mm (52x).
//!
//! # Plan design
//!
//! [`predicted_parameter_std`] gives the parameter standard deviations of a plan without
//! simulating (the covariance above for each pose, stacked into `(sum J^T C^-1 J)^-1`);
//! [`design_study`] tabulates them over pose counts and stand-still times with the total
//! time, and [`cheapest_design`] picks the shortest plan that meets a target.
//!
//! # Nonparametric calibration
//!
//! [`record_error_map`] runs a circle slowly (open loop, joints `T_hat^-1(y_d)`) through the
//! simulated sensor with its reference filter and compensated EKF, and fits the estimated
//! kinematic error `y_hat - T_hat(q)` as a Fourier series in the circle's angle
//! ([`ErrorMap`]). [`compensation_at_speed`] runs the same circle at its regular speed with the
//! commanded positions `y_d - e_hat(phi)` and reports the kinematic error with and without;
//! [`compensation_in_closed_loop`] runs it at speed through the taskspace loop with the
//! plant's dynamics and U1, the map correcting the nominal kinematics fed back (TC1-KP1:
//! 6.8 mm -> 0.077 mm, 88x).
//! [`ErrorMapFamily`] interpolates maps recorded on members of a family of circles (e.g. radii)
//! linearly in the family parameter (Sec. 7.3: "a set of trajectories to choose from").

use nalgebra::{DMatrix, DVector, Matrix3, Point3, Vector3};
use rand_chacha::ChaCha20Rng;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::{inverse_velocity_tof, inverse_velocity_tof_gradient};
use ultrapose_estimation::thesis_microphones;
use ultrapose_kinematics::calibration::{
    CalibrationOptions, CalibrationResult, Observation, PumaCalibrationModel, calibrate,
    predicted_covariance,
};
use ultrapose_kinematics::{Configuration, Puma600};
use ultrapose_turbulence::realize::{NoiseSet, WhiteNoise, realize_static};
use ultrapose_turbulence::rng::{Purpose, stream};
use ultrapose_turbulence::space::Ray;

use crate::engine::{MeasurementInput, PositionMeasurement};
use crate::error::{Result, SimError};
use crate::open_loop::{MAX_RANGE_M, OpenLoopError, SensorConfig, UltrasoundSensor, qa_for_rule};
use crate::trajectory::{Circle, Trajectory};

fn invalid(field: impl Into<String>, message: impl Into<String>) -> SimError {
    SimError::InvalidCalibrationPlan {
        field: field.into(),
        message: message.into(),
    }
}

fn positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("must be finite and > 0, got {v}")))
    }
}

/// A value for a message: plain decimals, scientific notation beyond 1e6 (1e300 is not 300
/// digits).
fn short_number(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e6 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `v` in `(lo, hi]` (`lo` included when `lo_closed`), else an error naming the range.
fn in_range(field: &str, v: f64, lo: f64, lo_closed: bool, hi: f64, unit: &str) -> Result<()> {
    let above = if lo_closed { v >= lo } else { v > lo };
    if v.is_finite() && above && v <= hi {
        Ok(())
    } else {
        let open = if lo_closed { "[" } else { "(" };
        Err(invalid(
            field,
            format!(
                "{} is outside the accepted range {open}{lo}, {hi}] {unit}",
                short_number(v)
            ),
        ))
    }
}

/// Most poses in a plan (the CLI's `--poses` range).
pub const MAX_POSES: usize = 1000;
/// Longest stand-still per pose, s (the CLI's `--dwell` range: an hour).
pub const MAX_DWELL_S: f64 = 3600.0;
/// Longest move between poses, s (the CLI's `--move` range).
pub const MAX_MOVE_S: f64 = 3600.0;
/// Highest pulse rate of the moving or a reference sender, Hz (the time slots of 6 ms,
/// Sec. 4.3.1, allow about 166 Hz; 1 kHz leaves room for other hardware).
pub const MAX_PULSE_RATE_HZ: f64 = 1000.0;
/// Most readings per microphone over a plan (about a few seconds of simulation).
pub const MAX_READINGS: f64 = 1e8;
/// Most values of the joint noise realization of [`simulate_plan`] (coarse steps over the
/// plan's total time x rays; 1e7 values are 80 MB).
pub const MAX_NOISE_VALUES: f64 = 1e7;
/// Largest |coordinate| of a microphone or reference sender, m (the CLI's coordinate range).
pub const MAX_COORDINATE_M: f64 = 1000.0;

/// How the atmosphere is obtained for each dwell (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AtmosphereHandling {
    /// The calibrated prior atmosphere, no reference sender.
    Known,
    /// `n_r` estimated per dwell from the reference sender.
    ReferenceInverseSpeed,
    /// Known atmosphere; the reference's turbulence residuals predict the moving sender's.
    #[default]
    ReferenceKriging,
}

/// Microphones, reference senders, atmosphere and noise of the simulated sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorLayout {
    /// Microphone positions, base frame, m.
    pub microphones: Vec<Point3<f64>>,
    /// Reference sender positions, m (at least one for the reference modes).
    pub references: Vec<Point3<f64>>,
    /// The true (and prior) atmosphere.
    pub atmosphere: InverseSpeedModel,
    /// The noise set (Table 8.3); its seed seeds the realization.
    pub noise_set: NoiseSet,
    /// A room's noise model (e.g. `ultrapose noise fit --out` read back) that replaces the
    /// noise set's strengths, kernel and time model in the realization and the dwell
    /// covariance; `None`: the noise set's.
    pub room_noise: Option<DwellNoiseModel>,
}

impl SensorLayout {
    /// The noise of the layout: [`Self::room_noise`], else the noise set's model.
    ///
    /// # Errors
    /// A noise set the turbulence crate refuses.
    pub fn noise_model(&self) -> Result<DwellNoiseModel> {
        match &self.room_noise {
            Some(m) => Ok(m.clone()),
            None => DwellNoiseModel::of_noise_set(&self.noise_set),
        }
    }

    /// The thesis's layout (Sec. 8.1.1): microphones 1 m from `centre` along +x, +y, +z, one
    /// reference sender at `centre`, the Sec. 8.1 atmosphere (n_r = 1/342 s/m,
    /// n_grad = 4.4e-6 s/m^2) referenced there.
    pub fn thesis(centre: Point3<f64>, noise_set: NoiseSet) -> Self {
        Self {
            microphones: thesis_microphones(centre),
            references: vec![centre],
            atmosphere: InverseSpeedModel {
                reference_m: centre,
                n_r_s_per_m: 1.0 / 342.0,
                n_grad_s_per_m2: 4.4e-6,
            },
            noise_set,
            room_noise: None,
        }
    }

    /// The thesis layout around the TC1 circle centre (500, 149, 0) mm with NC1.
    pub fn thesis_tc1() -> Self {
        Self::thesis(Circle::TC1.centre, NoiseSet::NC1)
    }
}

/// A parametric calibration plan: joint poses and the timing of each stand-still.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationPlan {
    /// Measured joint angles of each pose (q1, q2, q3), rad.
    pub poses: Vec<[f64; 3]>,
    /// Stand-still time per pose, s (includes `settle_s`).
    pub dwell_s: f64,
    /// Time discarded at the start of each stand-still (vibrations decay), s.
    pub settle_s: f64,
    /// Time to move between poses, s (no readings used).
    pub move_s: f64,
    /// Pulse rate of the moving sender, Hz (50 Hz: the thesis's 20 ms sample period).
    pub sample_rate_hz: f64,
    /// Pulse rate of each reference sender, Hz (2 Hz, Sec. 7.2.2).
    pub reference_rate_hz: f64,
}

/// Options of [`CalibrationPlan::spread`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpreadOptions {
    /// Middle of the box in which wrist positions are accepted, m; `None`: the layout's first
    /// reference sender, else its atmosphere's reference point.
    pub centre_m: Option<Point3<f64>>,
    /// Half-widths of that box, m.
    pub half_extent_m: Vector3<f64>,
    /// Minimum distance of the wrist to the shoulder and to the elbow singularity, m.
    pub singularity_margin_m: f64,
    /// Minimum sender-microphone distance, m (the transducers' near field, alignment).
    pub min_mic_distance_m: f64,
    /// Joint ranges sampled, rad.
    pub joint_ranges_rad: [(f64, f64); 3],
    /// Time discarded at the start of each stand-still, s (the plan's `settle_s`; 2 s).
    pub settle_s: f64,
    /// Time to move between poses, s (the plan's `move_s`; 5 s).
    pub move_s: f64,
    /// Pulse rate of the moving sender, Hz (the plan's `sample_rate_hz`; 50 Hz, the
    /// thesis's 20 ms sample period).
    pub sample_rate_hz: f64,
    /// Pulse rate of each reference sender, Hz (the plan's `reference_rate_hz`; 2 Hz,
    /// Sec. 7.2.2).
    pub reference_rate_hz: f64,
}

impl Default for SpreadOptions {
    fn default() -> Self {
        Self {
            centre_m: None,
            half_extent_m: Vector3::new(0.3, 0.3, 0.3),
            singularity_margin_m: 0.05,
            min_mic_distance_m: 0.3,
            joint_ranges_rad: [(-1.2, 1.2), (-2.0, 0.6), (-0.3, 3.3)],
            settle_s: 2.0,
            move_s: 5.0,
            sample_rate_hz: 50.0,
            reference_rate_hz: 2.0,
        }
    }
}

/// The `i`-th element of the van der Corput sequence in base `b`.
fn radical_inverse(mut i: u64, b: u64) -> f64 {
    let mut f = 1.0;
    let mut r = 0.0;
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}

impl CalibrationPlan {
    /// Checks the poses against a robot and a sensor: each pose within the robot's joint
    /// limits, and its wrist `robot.forward(q)` within [`MAX_RANGE_M`] (the time slot of
    /// Sec. 7.2.3) of every microphone. [`simulate_plan`] and [`predicted_parameter_std`]
    /// call it.
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`] naming `poses[k]` (0-based), the joint and its
    /// limits, or the microphone and the distance.
    pub fn check_poses(&self, robot: &Puma600, layout: &SensorLayout) -> Result<()> {
        for (k, q) in self.poses.iter().enumerate() {
            let field = || format!("poses[{k}]");
            if let Err(e) = robot.limits().check(q) {
                return Err(invalid(
                    field(),
                    format!("{e}; the poses must lie within the robot's joint limits"),
                ));
            }
            let y = robot.forward(&Vector3::from(*q));
            for (i, mic) in layout.microphones.iter().enumerate() {
                let d = (mic - y).norm();
                if d.is_nan() || d > MAX_RANGE_M {
                    return Err(invalid(
                        field(),
                        format!(
                            "the wrist at ({:.4}, {:.4}, {:.4}) m is {d:.4} m from microphone {} \
                             at ({}, {}, {}) m, beyond the sensor's range {MAX_RANGE_M} m (the \
                             time slot, Sec. 7.2.3); accepted: distance <= {MAX_RANGE_M} m",
                            y.x,
                            y.y,
                            y.z,
                            i + 1,
                            mic.x,
                            mic.y,
                            mic.z
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `n_poses` poses spread over the joint ranges by a Halton sequence (bases 2, 3, 5),
    /// keeping those whose nominal wrist lies in the box of `options` (by default around the
    /// reference sender), at least `singularity_margin_m` from both singularities, at least
    /// `min_mic_distance_m` from every microphone and within the sensor's range
    /// ([`MAX_RANGE_M`]) of each. The timing (`settle_s`, `move_s` and the pulse rates) is that of
    /// `options` (by default 2 s, 5 s, 50 Hz, 2 Hz reference).
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`] for bad values (the plan is validated with the
    /// timing of `options`, see [`CalibrationPlan::validate`]), or when the box holds fewer
    /// than `n_poses` acceptable poses in 100 000 candidates.
    pub fn spread(
        nominal: &Puma600,
        layout: &SensorLayout,
        n_poses: usize,
        dwell_s: f64,
        options: &SpreadOptions,
    ) -> Result<Self> {
        if !(1..=MAX_POSES).contains(&n_poses) {
            return Err(invalid(
                "n_poses",
                format!("must be in [1, {MAX_POSES}], got {n_poses}"),
            ));
        }
        // The timing first: a bad dwell or rate fails before the pose search.
        Self {
            poses: vec![[0.0; 3]],
            dwell_s,
            settle_s: options.settle_s,
            move_s: options.move_s,
            sample_rate_hz: options.sample_rate_hz,
            reference_rate_hz: options.reference_rate_hz,
        }
        .validate()?;
        let centre = options.centre_m.unwrap_or_else(|| {
            layout
                .references
                .first()
                .copied()
                .unwrap_or(layout.atmosphere.reference_m)
        });
        let mut poses = Vec::with_capacity(n_poses);
        for i in 1..100_000u64 {
            let u = [
                radical_inverse(i, 2),
                radical_inverse(i, 3),
                radical_inverse(i, 5),
            ];
            let q: [f64; 3] = std::array::from_fn(|j| {
                let (lo, hi) = options.joint_ranges_rad[j];
                lo + (hi - lo) * u[j]
            });
            let y = nominal.forward(&Vector3::from(q));
            let d = y - centre;
            if (0..3).any(|j| d[j].abs() > options.half_extent_m[j]) {
                continue;
            }
            let s = nominal.singularity_distances(&y);
            if s.shoulder_m < options.singularity_margin_m
                || s.elbow_m < options.singularity_margin_m
            {
                continue;
            }
            if layout.microphones.iter().any(|m| {
                let d = (m - y).norm();
                d < options.min_mic_distance_m || d > MAX_RANGE_M
            }) {
                continue;
            }
            poses.push(q);
            if poses.len() == n_poses {
                break;
            }
        }
        if poses.len() < n_poses {
            return Err(invalid(
                "n_poses",
                format!(
                    "only {} acceptable poses found in the box (asked {n_poses}); widen \
                     half_extent_m or the joint ranges",
                    poses.len()
                ),
            ));
        }
        let plan = Self {
            poses,
            dwell_s,
            settle_s: options.settle_s,
            move_s: options.move_s,
            sample_rate_hz: options.sample_rate_hz,
            reference_rate_hz: options.reference_rate_hz,
        };
        plan.validate()?;
        Ok(plan)
    }

    /// Checks the timing and the poses: 1 to [`MAX_POSES`] poses of finite joints (the robot's
    /// joint limits are checked where the robot is known, [`simulate_plan`] and
    /// [`predicted_parameter_std`]), `dwell_s` in (0, [`MAX_DWELL_S`]] s, `settle_s` in
    /// [0, `dwell_s`) s, `move_s` in [0, [`MAX_MOVE_S`]] s, the pulse rates in
    /// (0, [`MAX_PULSE_RATE_HZ`]] Hz, and at most [`MAX_READINGS`] readings per microphone over
    /// the plan (`poses x (dwell_s - settle_s) x (sample_rate_hz + reference_rate_hz)`).
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`] naming the field and the accepted range.
    pub fn validate(&self) -> Result<()> {
        if self.poses.is_empty() || self.poses.len() > MAX_POSES {
            return Err(invalid(
                "poses",
                format!(
                    "{} poses is outside the accepted range [1, {MAX_POSES}]",
                    self.poses.len()
                ),
            ));
        }
        for (k, q) in self.poses.iter().enumerate() {
            if !q.iter().all(|v| v.is_finite()) {
                return Err(invalid(
                    format!("poses[{k}]"),
                    "joint angles must be finite",
                ));
            }
        }
        in_range("dwell_s", self.dwell_s, 0.0, false, MAX_DWELL_S, "s")?;
        in_range(
            "sample_rate_hz",
            self.sample_rate_hz,
            0.0,
            false,
            MAX_PULSE_RATE_HZ,
            "Hz",
        )?;
        in_range(
            "reference_rate_hz",
            self.reference_rate_hz,
            0.0,
            false,
            MAX_PULSE_RATE_HZ,
            "Hz",
        )?;
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0 && self.settle_s < self.dwell_s) {
            return Err(invalid(
                "settle_s",
                format!(
                    "{} is outside the accepted range [0, dwell_s = {}) s",
                    short_number(self.settle_s),
                    self.dwell_s
                ),
            ));
        }
        in_range("move_s", self.move_s, 0.0, true, MAX_MOVE_S, "s")?;
        let readings = self.poses.len() as f64
            * self.window_s()
            * (self.sample_rate_hz + self.reference_rate_hz);
        if readings > MAX_READINGS {
            return Err(invalid(
                "sample_rate_hz",
                format!(
                    "poses x (dwell_s - settle_s) x (sample_rate_hz + reference_rate_hz) = {} x {} s \
                     x {} Hz = {readings:.3e} readings per microphone, above the accepted \
                     {MAX_READINGS:e}; use fewer poses, shorter stand-stills or lower pulse rates",
                    self.poses.len(),
                    self.window_s(),
                    self.sample_rate_hz + self.reference_rate_hz
                ),
            ));
        }
        if self.readings_per_pose() < 1 || self.reference_readings_per_pose() < 1 {
            return Err(invalid(
                "dwell_s",
                "the averaging window dwell_s - settle_s holds no reading at the pulse rates",
            ));
        }
        Ok(())
    }

    /// Averaging window per pose, `dwell_s - settle_s`, s.
    pub fn window_s(&self) -> f64 {
        self.dwell_s - self.settle_s
    }

    /// Moving-sender readings averaged per pose.
    pub fn readings_per_pose(&self) -> usize {
        (self.window_s() * self.sample_rate_hz).floor() as usize
    }

    /// Reference readings averaged per pose (per reference and microphone).
    pub fn reference_readings_per_pose(&self) -> usize {
        (self.window_s() * self.reference_rate_hz).floor() as usize
    }

    /// Start of the averaging window of pose `k`, s.
    pub fn window_start_s(&self, k: usize) -> f64 {
        k as f64 * (self.dwell_s + self.move_s) + self.settle_s
    }

    /// Total time of the plan (all stand-stills and moves), s: the cost (Sec. 7.2.1: the
    /// ~30 s turbulence makes stand-still time what matters).
    pub fn total_time_s(&self) -> f64 {
        self.poses.len() as f64 * (self.dwell_s + self.move_s)
    }
}

/// Variance factor of the average of a unit-variance process with autocorrelation `rho`
/// over a window of `window_s`: `(2/T) int_0^T (1 - tau/T) rho(tau) dtau` (Simpson, 2000
/// intervals).
fn averaging_factor(rho: impl Fn(f64) -> f64, window_s: f64) -> f64 {
    let n = 2000;
    let h = window_s / n as f64;
    let f = |tau: f64| (1.0 - tau / window_s) * rho(tau);
    let mut s = f(0.0) + f(window_s);
    for i in 1..n {
        let w = if i % 2 == 1 { 4.0 } else { 2.0 };
        s += w * f(i as f64 * h);
    }
    (2.0 / window_s) * s * h / 3.0
}

/// Covariance pieces of one dwell: moving (m x m), reference (r x r), cross (m x r), s^2.
struct DwellCovariance {
    c_mm: DMatrix<f64>,
    c_rr: DMatrix<f64>,
    c_mr: DMatrix<f64>,
}

/// The channels averaged over one stand-still: the microphones that heard the moving sender
/// and the (reference sender, microphone) pairs, with the readings behind each average.
#[derive(Debug, Clone, PartialEq)]
struct DwellChannels {
    /// Microphone indices of the moving sender's averages.
    moving: Vec<usize>,
    /// Readings behind each (at least 1).
    moving_readings: Vec<usize>,
    /// (reference, microphone) of the reference averages.
    reference: Vec<(usize, usize)>,
    /// Readings behind each.
    reference_readings: Vec<usize>,
}

impl DwellChannels {
    /// Every channel of the layout with the plan's reading counts.
    fn all(layout: &SensorLayout, plan: &CalibrationPlan) -> Self {
        let m = layout.microphones.len();
        let reference: Vec<(usize, usize)> = (0..layout.references.len())
            .flat_map(|j| (0..m).map(move |i| (j, i)))
            .collect();
        Self {
            moving: (0..m).collect(),
            moving_readings: vec![plan.readings_per_pose(); m],
            reference_readings: vec![plan.reference_readings_per_pose(); reference.len()],
            reference,
        }
    }

    /// Positions of the moving sender's microphones.
    fn microphones(&self, layout: &SensorLayout) -> Vec<Point3<f64>> {
        self.moving.iter().map(|&i| layout.microphones[i]).collect()
    }
}

fn dwell_covariance(
    layout: &SensorLayout,
    channels: &DwellChannels,
    sender: &Point3<f64>,
    space: &ultrapose_turbulence::space::SpaceModel,
    v: f64,
    white: &WhiteNoise,
) -> DwellCovariance {
    let m = channels.moving.len();
    let mut rays: Vec<Ray> = channels
        .moving
        .iter()
        .map(|&i| Ray::new(*sender, layout.microphones[i]))
        .collect();
    rays.extend(
        channels
            .reference
            .iter()
            .map(|&(j, i)| Ray::new(layout.references[j], layout.microphones[i])),
    );
    let p = space.covariance_matrix_s2(&rays) * v;
    let nr = rays.len() - m;
    let mut c_mm = p.view((0, 0), (m, m)).into_owned();
    let mut c_rr = p.view((m, m), (nr, nr)).into_owned();
    let c_mr = p.view((0, m), (m, nr)).into_owned();
    for (i, n) in channels.moving_readings.iter().enumerate() {
        c_mm[(i, i)] += white.std_s(rays[i].length_m()).powi(2) / *n as f64;
    }
    for (i, n) in channels.reference_readings.iter().enumerate() {
        c_rr[(i, i)] += white.std_s(rays[m + i].length_m()).powi(2) / *n as f64;
    }
    DwellCovariance { c_mm, c_rr, c_mr }
}

/// Below this smallest singular value of the reference rays' trend matrix (columns scaled to
/// unit length) the reference rays do not separate `n_grad` from `n_r` (e.g. every microphone
/// at one height relative to the reference) and only `n_r` is estimated: 0.05 is an angle of
/// 2.9 deg between the two columns, where the variance of `n_grad` is 400 times its
/// orthogonal value.
const TREND_SEPARATION: f64 = 0.05;

/// The partial derivatives of the TOF (7.6) along the ray `s -> mic` with respect to
/// `(n_r, n_grad)` of `atmosphere`: `(d, (1/2) d (M + S - 2 S_r)_z)`, s per (s/m, s/m^2).
fn trend_row(atmosphere: &InverseSpeedModel, s: &Point3<f64>, mic: &Point3<f64>) -> [f64; 2] {
    let d = (mic - s).norm();
    [d, 0.5 * d * (mic.z + s.z - 2.0 * atmosphere.reference_m.z)]
}

/// The trend matrices of the atmosphere parameters the reference rays identify: `G_m`
/// (moving rays from `sender`, m x p) and `G_r` (reference rays, r x p), `p = 2`
/// (`n_r`, `n_grad`) when the reference rays separate them ([`TREND_SEPARATION`]), else 1.
fn trend_matrices(
    layout: &SensorLayout,
    channels: &DwellChannels,
    sender: &Point3<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let atm = &layout.atmosphere;
    let g_r = DMatrix::from_fn(channels.reference.len(), 2, |k, c| {
        let (j, i) = channels.reference[k];
        trend_row(atm, &layout.references[j], &layout.microphones[i])[c]
    });
    let g_m = DMatrix::from_fn(channels.moving.len(), 2, |k, c| {
        trend_row(atm, sender, &layout.microphones[channels.moving[k]])[c]
    });
    let separated = g_r.nrows() >= 2 && {
        let mut scaled = g_r.clone();
        let mut ok = true;
        for mut col in scaled.column_iter_mut() {
            let n = col.norm();
            if n > 0.0 {
                col /= n;
            } else {
                ok = false;
            }
        }
        ok && scaled.singular_values().min() > TREND_SEPARATION
    };
    if separated {
        (g_m, g_r)
    } else {
        (
            g_m.columns(0, 1).into_owned(),
            g_r.columns(0, 1).into_owned(),
        )
    }
}

/// How the reference rays correct one dwell (module docs): the TOF error after the correction
/// is `nu_m + w_m - B (nu_r + w_r)`; the atmosphere's `(n_r[, n_grad])` moves by `A res_r`
/// (`res_r` the reference residuals against the prior), and with kriging the moving TOFs are
/// corrected by `K (res_r - G_r A res_r)`.
struct Correction {
    /// `B` (m x r).
    b: DMatrix<f64>,
    /// `A` (p x r): the estimate of the atmosphere's offset from its prior; p = 0 for `Known`.
    a: DMatrix<f64>,
    /// `G_r` (r x p).
    g_r: DMatrix<f64>,
    /// The kriging predictor `K = C_mr C_rr^-1` (m x r), kriging only.
    k: Option<DMatrix<f64>>,
}

/// The correction of the module docs for a sender at `sender`.
///
/// * `ReferenceInverseSpeed`: `n_r` and, when the reference rays separate it, `n_grad` by
///   least squares from the reference residuals, `A = (G_r^T G_r)^-1 G_r^T`, `B = G_m A`;
/// * `ReferenceKriging`: universal kriging with the atmosphere's offset from the prior as the
///   unknown trend, `A = (G_r^T C_rr^-1 G_r)^-1 G_r^T C_rr^-1`, `B = K + (G_m - K G_r) A`,
///   so that `B G_r = G_m`: a wrong prior speed of sound or gradient (e.g. a MICS.toml with a
///   constant speed in a room with a gradient) is removed exactly, as the reference sender is
///   meant to (Sec. 7.2.2), and the rest of the reference residuals predicts the turbulence.
fn correction(
    layout: &SensorLayout,
    channels: &DwellChannels,
    handling: AtmosphereHandling,
    sender: &Point3<f64>,
    cov: &DwellCovariance,
) -> Correction {
    let m = channels.moving.len();
    let nr = cov.c_rr.nrows();
    let (g_m, g_r) = trend_matrices(layout, channels, sender);
    let ls = |w: &DMatrix<f64>| {
        let info = g_r.transpose() * w * &g_r;
        info.try_inverse()
            .map(|inv| inv * g_r.transpose() * w)
            .unwrap_or_else(|| DMatrix::zeros(g_r.ncols(), nr))
    };
    match handling {
        AtmosphereHandling::Known => Correction {
            b: DMatrix::zeros(m, nr),
            a: DMatrix::zeros(0, nr),
            g_r: DMatrix::zeros(nr, 0),
            k: None,
        },
        AtmosphereHandling::ReferenceInverseSpeed => {
            let a = ls(&DMatrix::identity(nr, nr));
            Correction {
                b: &g_m * &a,
                a,
                g_r,
                k: None,
            }
        }
        AtmosphereHandling::ReferenceKriging => {
            let inv = cov
                .c_rr
                .clone()
                .cholesky()
                .map(|c| c.inverse())
                .unwrap_or_else(|| DMatrix::zeros(nr, nr));
            let k = &cov.c_mr * &inv;
            let a = ls(&inv);
            let b = &k + (&g_m - &k * &g_r) * &a;
            Correction {
                b,
                a,
                g_r,
                k: Some(k),
            }
        }
    }
}

/// Covariance of the corrected TOF error, s^2.
fn corrected_covariance(cov: &DwellCovariance, b: &DMatrix<f64>) -> DMatrix<f64> {
    let c = &cov.c_mm - b * cov.c_mr.transpose() - &cov.c_mr * b.transpose()
        + b * &cov.c_rr * b.transpose();
    (&c + c.transpose()) * 0.5
}

/// Position covariance `(H^T C^-1 H)^-1` (m^2) and the weight `C^-1`.
fn position_covariance(
    microphones: &[Point3<f64>],
    atmosphere: &InverseSpeedModel,
    sender: &Point3<f64>,
    c: &DMatrix<f64>,
) -> Result<(Matrix3<f64>, DMatrix<f64>)> {
    let m = microphones.len();
    let h = DMatrix::from_fn(m, 3, |i, j| {
        inverse_velocity_tof_gradient(atmosphere, sender, &microphones[i])[j]
    });
    let w = c
        .clone()
        .cholesky()
        .ok_or_else(|| invalid("noise_set", "TOF error covariance is not positive definite"))?
        .inverse();
    let info = h.transpose() * &w * &h;
    let info3 = Matrix3::from_fn(|i, j| info[(i, j)]);
    let cov = info3.try_inverse().ok_or_else(|| {
        invalid(
            "microphones",
            "the microphones do not determine the position (coplanar with the sender?)",
        )
    })?;
    Ok(((cov + cov.transpose()) * 0.5, w))
}

/// Model covariance of the dwell-averaged position fix of a sender at `sender` (m^2).
///
/// # Errors
/// Invalid plan or noise set; a degenerate geometry.
pub fn pose_measurement_covariance(
    layout: &SensorLayout,
    plan: &CalibrationPlan,
    handling: AtmosphereHandling,
    sender: &Point3<f64>,
) -> Result<Matrix3<f64>> {
    plan.validate()?;
    let noise = DwellNoise::of(layout, plan.window_s())?;
    let channels = DwellChannels::all(layout, plan);
    let cov = dwell_covariance(
        layout,
        &channels,
        sender,
        &noise.space,
        noise.v,
        &noise.white,
    );
    let b = correction(layout, &channels, handling, sender, &cov).b;
    let c = corrected_covariance(&cov, &b);
    Ok(position_covariance(&layout.microphones, &layout.atmosphere, sender, &c)?.0)
}

/// One executed pose.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PoseMeasurement {
    /// Measured joints, rad.
    pub joints: [f64; 3],
    /// Measured (dwell-averaged, multilaterated) position, m.
    pub position_m: Point3<f64>,
    /// Its covariance under the noise model, m^2.
    pub covariance_m2: Matrix3<f64>,
    /// The true sender position (simulation only), m.
    pub true_position_m: Point3<f64>,
}

impl PoseMeasurement {
    /// The calibration row.
    pub fn observation(&self) -> Observation {
        Observation::new(self.joints.to_vec(), self.position_m, self.covariance_m2)
    }
}

/// Every microphone, reference sender and the atmosphere's reference point finite and within
/// [`MAX_COORDINATE_M`] of the base; at least 3 microphones; a reference sender for the
/// reference modes.
fn check_layout(layout: &SensorLayout, handling: AtmosphereHandling) -> Result<()> {
    let points = layout
        .microphones
        .iter()
        .enumerate()
        .map(|(i, p)| (format!("microphones[{i}]"), p))
        .chain(
            layout
                .references
                .iter()
                .enumerate()
                .map(|(j, p)| (format!("references[{j}]"), p)),
        )
        .chain(std::iter::once((
            "atmosphere.reference_m".to_string(),
            &layout.atmosphere.reference_m,
        )));
    for (field, p) in points {
        if !p
            .coords
            .iter()
            .all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE_M)
        {
            return Err(invalid(
                field,
                format!(
                    "({}, {}, {}) m: each coordinate must be finite and within \
                     [-{MAX_COORDINATE_M}, {MAX_COORDINATE_M}] m",
                    p.x, p.y, p.z
                ),
            ));
        }
    }
    if layout.microphones.len() < 3 {
        return Err(invalid(
            "microphones",
            format!("need at least 3, got {}", layout.microphones.len()),
        ));
    }
    if handling != AtmosphereHandling::Known && layout.references.is_empty() {
        return Err(invalid(
            "references",
            "the reference modes need at least one reference sender",
        ));
    }
    Ok(())
}

/// Executes `plan` on the robot `truth` with the full sensor model (module docs) from
/// `seed`. The noise of all poses and references is realized jointly over the whole plan
/// (Sec. 8.1.3 items 3-4: 5 Hz coarse grid, stationary start) and resampled linearly at the
/// pulse times; white noise streams are (seed, WhiteNoise, 2000 + k m + i) for pose `k`,
/// microphone `i`, and (seed, WhiteNoise, 1 000 000 + k m r + j m + i) for reference `j`.
///
/// # Errors
/// Invalid plan or layout; a failing realization; a position fix that does not converge.
pub fn simulate_plan(
    truth: &Puma600,
    layout: &SensorLayout,
    plan: &CalibrationPlan,
    handling: AtmosphereHandling,
    seed: u64,
) -> Result<Vec<PoseMeasurement>> {
    simulate_plan_recorded(truth, layout, plan, handling, seed, None)
}

/// The readings of a simulated plan execution, as a real run would record them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlanRecording {
    /// The moving sender's pulses: emission time, s, and the TOF per microphone, s.
    pub moving: Vec<(f64, Vec<f64>)>,
    /// The reference senders' pulses: emission time, s, reference index, TOF per microphone.
    pub references: Vec<(f64, usize, Vec<f64>)>,
}

impl PlanRecording {
    /// The joint log of the execution at `rate_hz`: each pose held for `dwell_s`, then a
    /// linear move in joint space to the next over `move_s` (time, q), ending at the last
    /// stand-still's end.
    pub fn joint_log(plan: &CalibrationPlan, rate_hz: f64) -> Vec<(f64, [f64; 3])> {
        let period = plan.dwell_s + plan.move_s;
        let end = plan.total_time_s() - plan.move_s;
        let n = (end * rate_hz).round() as usize;
        (0..=n)
            .map(|k| {
                let t = (k as f64 / rate_hz).min(end);
                let pose = ((t / period) as usize).min(plan.poses.len() - 1);
                let tin = t - pose as f64 * period;
                let q = if tin <= plan.dwell_s || pose + 1 == plan.poses.len() {
                    plan.poses[pose]
                } else {
                    let f = (tin - plan.dwell_s) / plan.move_s;
                    std::array::from_fn(|j| {
                        plan.poses[pose][j] + f * (plan.poses[pose + 1][j] - plan.poses[pose][j])
                    })
                };
                (t, q)
            })
            .collect()
    }
}

/// [`simulate_plan`], also recording every reading into `record` (readings are made in the
/// averaging windows only, as [`simulate_plan`] uses them).
///
/// # Errors
/// As [`simulate_plan`].
pub fn simulate_plan_recorded(
    truth: &Puma600,
    layout: &SensorLayout,
    plan: &CalibrationPlan,
    handling: AtmosphereHandling,
    seed: u64,
    mut record: Option<&mut PlanRecording>,
) -> Result<Vec<PoseMeasurement>> {
    plan.validate()?;
    check_layout(layout, handling)?;
    plan.check_poses(truth, layout)?;
    let model = layout.noise_model()?;
    let (cfg, white) = (model.config().clone(), *model.white());
    let m = layout.microphones.len();
    let nref = layout.references.len();
    let senders: Vec<Point3<f64>> = plan
        .poses
        .iter()
        .map(|q| truth.forward(&Vector3::from(*q)))
        .collect();
    // Channels: pose k mic i at k m + i; then reference j mic i.
    let mut rays = Vec::with_capacity(m * (senders.len() + nref));
    for s in &senders {
        rays.extend(layout.microphones.iter().map(|mic| Ray::new(*s, *mic)));
    }
    for r in &layout.references {
        rays.extend(layout.microphones.iter().map(|mic| Ray::new(*r, *mic)));
    }
    let coarse = cfg.coarse_period_s();
    let steps = (plan.total_time_s() / coarse).ceil() + 2.0;
    if steps * rays.len() as f64 > MAX_NOISE_VALUES {
        return Err(invalid(
            "poses x (dwell_s + move_s)",
            format!(
                "the noise realization over the plan's {} s at {} s steps for {} rays needs \
                 {:.3e} values, above the accepted {MAX_NOISE_VALUES:e}; use fewer poses or \
                 shorter dwell_s or move_s",
                plan.total_time_s(),
                coarse,
                rays.len(),
                steps * rays.len() as f64
            ),
        ));
    }
    let n_steps = steps as usize;
    let nu = realize_static(&cfg, &rays, n_steps, seed).map_err(OpenLoopError::from)?;
    let at = |t: f64, ch: usize| -> f64 {
        let x = t / coarse;
        let k = (x.floor() as usize).min(n_steps - 2);
        let f = x - k as f64;
        nu[(k, ch)] * (1.0 - f) + nu[(k + 1, ch)] * f
    };
    let noise = DwellNoise::new(&cfg, white, plan.window_s());
    let channels = DwellChannels::all(layout, plan);
    let n = plan.readings_per_pose();
    let nr_read = plan.reference_readings_per_pose();
    let mut out = Vec::with_capacity(senders.len());
    for (k, s) in senders.iter().enumerate() {
        let t0 = plan.window_start_s(k);
        let first_moving = record.as_ref().map_or(0, |r| r.moving.len());
        let first_reference = record.as_ref().map_or(0, |r| r.references.len());
        if let Some(r) = record.as_deref_mut() {
            r.moving.extend((0..n).map(|p| {
                let t = t0 + (p as f64 + 0.5) / plan.sample_rate_hz;
                (t, vec![0.0; m])
            }));
            for j in 0..nref {
                r.references.extend((0..nr_read).map(|p| {
                    let t = t0 + (p as f64 + 0.5) / plan.reference_rate_hz;
                    (t, j, vec![0.0; m])
                }));
            }
        }
        // Moving sender: averaged TOF per microphone.
        let mut tof_m = DVector::zeros(m);
        for (i, mic) in layout.microphones.iter().enumerate() {
            let mut rng: ChaCha20Rng = stream(seed, Purpose::WhiteNoise, 2000 + (k * m + i) as u64);
            let d = (mic - s).norm();
            let ideal = inverse_velocity_tof(&layout.atmosphere, s, mic);
            let mut sum = 0.0;
            for r in 0..n {
                let t = t0 + (r as f64 + 0.5) / plan.sample_rate_hz;
                let tof = ideal + at(t, k * m + i) + white.sample(&mut rng, d);
                if let Some(rec) = record.as_deref_mut() {
                    rec.moving[first_moving + r].1[i] = tof;
                }
                sum += tof;
            }
            tof_m[i] = sum / n as f64;
        }
        // Reference senders: averaged TOF residuals against the prior atmosphere.
        let mut res_r = DVector::zeros(m * nref);
        for (j, rp) in layout.references.iter().enumerate() {
            for (i, mic) in layout.microphones.iter().enumerate() {
                let idx = 1_000_000 + (k * m * nref + j * m + i) as u64;
                let mut rng: ChaCha20Rng = stream(seed, Purpose::WhiteNoise, idx);
                let d = (mic - rp).norm();
                let ch = senders.len() * m + j * m + i;
                let mut sum = 0.0;
                for r in 0..nr_read {
                    let t = t0 + (r as f64 + 0.5) / plan.reference_rate_hz;
                    let noise = at(t, ch) + white.sample(&mut rng, d);
                    if let Some(rec) = record.as_deref_mut() {
                        rec.references[first_reference + j * nr_read + r].2[i] =
                            inverse_velocity_tof(&layout.atmosphere, rp, mic) + noise;
                    }
                    sum += noise;
                }
                // The measured TOF minus the model: the sim's atmosphere is the prior.
                res_r[j * m + i] = sum / nr_read as f64;
            }
        }
        // Correct the moving TOFs, fix the position; the covariance at the true sender, the
        // fix from the reference sender.
        let start = layout
            .references
            .first()
            .copied()
            .unwrap_or(layout.atmosphere.reference_m);
        let AveragesFix {
            position_m: position,
            covariance_m2,
            ..
        } = fix_averages(
            layout,
            handling,
            &channels,
            Averages {
                moving_tof_s: tof_m,
                reference_residual_s: res_r,
            },
            &start,
            &senders[k],
            &noise,
        )?;
        out.push(PoseMeasurement {
            joints: plan.poses[k],
            position_m: position,
            covariance_m2,
            true_position_m: *s,
        });
    }
    Ok(out)
}

/// One channel averaged over a recorded stand-still: the mean TOF (hardware delay removed),
/// s, and the readings behind it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ChannelAverage {
    /// Mean TOF, s.
    pub tof_s: f64,
    /// Readings averaged (at least 1).
    pub readings: usize,
}

/// The averaged readings of one recorded stand-still, for [`fix_stand_still`].
#[derive(Debug, Clone, PartialEq)]
pub struct StandStillAverages {
    /// Length of the averaging window, s.
    pub window_s: f64,
    /// The moving sender, per microphone of the layout (`None`: not heard in the window).
    pub moving: Vec<Option<ChannelAverage>>,
    /// The reference senders, reference `j` and microphone `i` at `j * m + i`.
    pub reference: Vec<Option<ChannelAverage>>,
}

/// A position fixed from recorded stand-still averages.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StandStillFix {
    /// The sender's position, m.
    pub position_m: Point3<f64>,
    /// Its covariance under the layout's noise model, m^2.
    pub covariance_m2: Matrix3<f64>,
    /// The microphones used (layout indices).
    pub microphones: Vec<usize>,
    /// The reference channels used.
    pub reference_channels: usize,
    /// Chi-square of the corrected TOF residuals under their covariance.
    pub chi_square: f64,
    /// Its degrees of freedom (microphones used - 3).
    pub degrees_of_freedom: usize,
    /// The inverse sound speed `n_r` of the fix's atmosphere at the layout atmosphere's
    /// reference point, s/m: the prior's, moved by what the reference rays show in the
    /// reference modes (module docs).
    pub n_r_s_per_m: f64,
    /// Its vertical gradient `n_grad`, s/m^2 (the prior's unless the reference rays
    /// separate it from `n_r`).
    pub n_grad_s_per_m2: f64,
}

/// Largest accepted averaging window of a recorded stand-still, s.
pub const MAX_STAND_STILL_WINDOW_S: f64 = 3600.0;

/// Fixes the position of a recorded stand-still from its averaged readings, as
/// [`simulate_plan`] does for a simulated one: the reference channels correct the moving
/// sender's TOFs (`handling`), the covariance is that of the dwell average under the layout's
/// noise model (module docs), evaluated at a first fix (the linear multilateration of the
/// averages, or `prior_m` when it fails; `prior_m` also chooses between the mirror solutions of
/// coplanar microphones). The layout's atmosphere is the prior of the TOF model; microphones
/// without an average are left out.
///
/// # Errors
/// [`SimError::InvalidStandStill`] for averages of the wrong length, a non-finite or
/// non-positive TOF, no readings, a window outside (0, [`MAX_STAND_STILL_WINDOW_S`]] s, fewer
/// than 3 microphones heard, or no reference reading in a reference mode; an invalid layout;
/// a fix that does not converge.
pub fn fix_stand_still(
    layout: &SensorLayout,
    handling: AtmosphereHandling,
    averages: &StandStillAverages,
    prior_m: &Point3<f64>,
) -> Result<StandStillFix> {
    fix_stand_still_with(layout, handling, averages, prior_m, None)
}

/// A noise model for the dwell averages of recorded stand-stills other than a Table 8.3
/// set: e.g. a room's fitted model (`ultrapose noise fit --out`). The covariance of a dwell
/// average of `T` seconds is `v(T) P_space` for the turbulence, `v(T)` the averaging factor
/// of the time model over the window and `P_space` the space model's (6.10), plus the white
/// parts over the readings averaged (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct DwellNoiseModel {
    config: ultrapose_turbulence::realize::RealizationConfig,
    white: WhiteNoise,
}

impl DwellNoiseModel {
    /// The space model and time model of `config` (its coarse period is not used) and the
    /// white parts `white`.
    pub fn new(
        config: ultrapose_turbulence::realize::RealizationConfig,
        white: WhiteNoise,
    ) -> Self {
        Self { config, white }
    }

    /// The model [`fix_stand_still`] uses for a layout with the noise set `set`.
    ///
    /// # Errors
    /// A noise set the turbulence crate refuses.
    pub fn of_noise_set(set: &NoiseSet) -> Result<Self> {
        Ok(Self {
            config: set.realization_config().map_err(OpenLoopError::from)?,
            white: set.white_noise().map_err(OpenLoopError::from)?,
        })
    }

    /// The space and (unit-STD) time model.
    pub fn config(&self) -> &ultrapose_turbulence::realize::RealizationConfig {
        &self.config
    }

    /// The white parts.
    pub fn white(&self) -> &WhiteNoise {
        &self.white
    }

    /// The averaging factor `v(T) = (2/T) int_0^T (1 - tau/T) rho(tau) dtau` of the time
    /// model over a window of `window_s` (> 0): the variance of the window's average of the
    /// unit-variance turbulence.
    pub fn averaging_factor(&self, window_s: f64) -> f64 {
        let time = self.config.time();
        averaging_factor(|tau| time.autocorrelation(tau), window_s)
    }
}

/// [`fix_stand_still`] with the dwell covariance of `noise` instead of the layout's noise
/// set (`None`: the layout's, bit for bit [`fix_stand_still`]).
///
/// # Errors
/// As [`fix_stand_still`].
pub fn fix_stand_still_with(
    layout: &SensorLayout,
    handling: AtmosphereHandling,
    averages: &StandStillAverages,
    prior_m: &Point3<f64>,
    noise: Option<&DwellNoiseModel>,
) -> Result<StandStillFix> {
    let bad = |field: String, message: String| SimError::InvalidStandStill { field, message };
    check_layout(layout, handling)?;
    let m = layout.microphones.len();
    let nref = layout.references.len();
    let w = averages.window_s;
    if !(w.is_finite() && w > 0.0 && w <= MAX_STAND_STILL_WINDOW_S) {
        return Err(bad(
            "window_s".into(),
            format!("{w} is outside the accepted range (0, {MAX_STAND_STILL_WINDOW_S}] s"),
        ));
    }
    for (name, list, len) in [
        ("moving", &averages.moving, m),
        ("reference", &averages.reference, m * nref),
    ] {
        if list.len() != len {
            return Err(bad(
                name.into(),
                format!(
                    "{} averages; accepted: {len} (the layout's channels)",
                    list.len()
                ),
            ));
        }
        for (k, a) in list.iter().enumerate() {
            if let Some(a) = a
                && !(a.tof_s.is_finite() && a.tof_s > 0.0 && a.tof_s < 1.0 && a.readings > 0)
            {
                return Err(bad(
                    format!("{name}[{k}]"),
                    format!(
                        "TOF {} s from {} readings; accepted: a TOF in (0, 1) s from at least 1 \
                         reading",
                        a.tof_s, a.readings
                    ),
                ));
            }
        }
    }
    let heard: Vec<(usize, ChannelAverage)> = averages
        .moving
        .iter()
        .enumerate()
        .filter_map(|(i, a)| a.map(|a| (i, a)))
        .collect();
    if heard.len() < 3 {
        return Err(bad(
            "moving".into(),
            format!(
                "{} microphones heard the sender in this stand-still; a fix needs at least 3",
                heard.len()
            ),
        ));
    }
    let refs: Vec<((usize, usize), ChannelAverage)> = averages
        .reference
        .iter()
        .enumerate()
        .filter_map(|(k, a)| a.map(|a| ((k / m, k % m), a)))
        .collect();
    if handling != AtmosphereHandling::Known && refs.is_empty() {
        return Err(bad(
            "reference".into(),
            "no reference reading in this stand-still; the reference modes need one".into(),
        ));
    }
    let channels = DwellChannels {
        moving: heard.iter().map(|(i, _)| *i).collect(),
        moving_readings: heard.iter().map(|(_, a)| a.readings).collect(),
        reference: refs.iter().map(|(c, _)| *c).collect(),
        reference_readings: refs.iter().map(|(_, a)| a.readings).collect(),
    };
    let averages_of = || Averages {
        moving_tof_s: DVector::from_iterator(heard.len(), heard.iter().map(|(_, a)| a.tof_s)),
        reference_residual_s: DVector::from_iterator(
            refs.len(),
            refs.iter().map(|&((j, i), a)| {
                a.tof_s
                    - inverse_velocity_tof(
                        &layout.atmosphere,
                        &layout.references[j],
                        &layout.microphones[i],
                    )
            }),
        ),
    };
    let noise = match noise {
        None => DwellNoise::of(layout, w)?,
        Some(model) => DwellNoise::new(&model.config, model.white, w),
    };
    // A first fix: the linear start and NLS of the acoustics crate (uncorrected averages).
    let microphones = channels.microphones(layout);
    let tofs: Vec<Option<f64>> = heard.iter().map(|(_, a)| Some(a.tof_s)).collect();
    let model = ultrapose_acoustics::multilateration::TofModel::InverseSpeed {
        model: layout.atmosphere,
        hardware_delay_s: 0.0,
    };
    let start = ultrapose_acoustics::multilateration::locate(
        &microphones,
        &tofs,
        &[1e-7],
        &model,
        Some(*prior_m),
        &Default::default(),
    )
    .map(|f| f.position_m)
    .unwrap_or(*prior_m);
    let mut fix = fix_averages(
        layout,
        handling,
        &channels,
        averages_of(),
        &start,
        &start,
        &noise,
    )?;
    // The covariance varies on the correlation distance's scale: once more at the fix when
    // the start was far from it.
    if (fix.position_m - start).norm() > 1e-3 {
        let at = fix.position_m;
        fix = fix_averages(layout, handling, &channels, averages_of(), &at, &at, &noise)?;
    }
    Ok(StandStillFix {
        position_m: fix.position_m,
        covariance_m2: fix.covariance_m2,
        degrees_of_freedom: channels.moving.len() - 3,
        microphones: channels.moving,
        reference_channels: channels.reference.len(),
        chi_square: fix.chi_square,
        n_r_s_per_m: fix.atmosphere.n_r_s_per_m,
        n_grad_s_per_m2: fix.atmosphere.n_grad_s_per_m2,
    })
}

/// The noise model of a dwell average: the space model, the white parts, and the averaging
/// factor `v(T)` of the time model over the window.
struct DwellNoise {
    space: ultrapose_turbulence::space::SpaceModel,
    white: WhiteNoise,
    v: f64,
}

impl DwellNoise {
    /// The layout's noise ([`SensorLayout::noise_model`]) over a window of `window_s`.
    fn of(layout: &SensorLayout, window_s: f64) -> Result<Self> {
        let model = layout.noise_model()?;
        Ok(Self::new(model.config(), *model.white(), window_s))
    }

    fn new(
        cfg: &ultrapose_turbulence::realize::RealizationConfig,
        white: WhiteNoise,
        window_s: f64,
    ) -> Self {
        let time = cfg.time().clone();
        Self {
            space: *cfg.space(),
            white,
            v: averaging_factor(|tau| time.autocorrelation(tau), window_s),
        }
    }
}

/// The averages of one dwell: the moving sender's TOF per channel, s (hardware delay
/// removed), and the reference channels' TOF minus the prior atmosphere's model, s.
struct Averages {
    moving_tof_s: DVector<f64>,
    reference_residual_s: DVector<f64>,
}

/// A position fixed from dwell averages: position, m; covariance, m^2; chi-square of the
/// corrected TOF residuals under their covariance.
struct AveragesFix {
    position_m: Point3<f64>,
    covariance_m2: Matrix3<f64>,
    chi_square: f64,
    /// The atmosphere of the fix (the prior corrected by the reference rays).
    atmosphere: InverseSpeedModel,
}

/// Corrects the moving sender's averaged TOFs by the atmosphere handling and fixes the
/// position (Gauss-Newton from `start`), with the covariance of the module docs evaluated at
/// `covariance_at`.
fn fix_averages(
    layout: &SensorLayout,
    handling: AtmosphereHandling,
    channels: &DwellChannels,
    averages: Averages,
    start: &Point3<f64>,
    covariance_at: &Point3<f64>,
    noise: &DwellNoise,
) -> Result<AveragesFix> {
    let Averages {
        moving_tof_s: mut tof_m,
        reference_residual_s: res_r,
    } = averages;
    let cov = dwell_covariance(
        layout,
        channels,
        covariance_at,
        &noise.space,
        noise.v,
        &noise.white,
    );
    let corr = correction(layout, channels, handling, covariance_at, &cov);
    let b = corr.b;
    // The atmosphere's offset from the prior that the reference rays show: (n_r[, n_grad]).
    let offset = &corr.a * &res_r;
    let mut atmosphere = layout.atmosphere;
    if let Some(d) = offset.get(0) {
        atmosphere.n_r_s_per_m += d;
    }
    if let Some(d) = offset.get(1) {
        atmosphere.n_grad_s_per_m2 += d;
    }
    if let Some(k) = &corr.k {
        // Kriging: the residuals the offset leaves predict the moving rays' turbulence.
        tof_m -= k * (&res_r - &corr.g_r * &offset);
    }
    let c = corrected_covariance(&cov, &b);
    let microphones = channels.microphones(layout);
    let position = fix_position(&microphones, &atmosphere, &tof_m, &c, start)?;
    let (covariance_m2, w) = position_covariance(&microphones, &atmosphere, &position, &c)?;
    let r = DVector::from_fn(microphones.len(), |i, _| {
        tof_m[i] - inverse_velocity_tof(&atmosphere, &position, &microphones[i])
    });
    Ok(AveragesFix {
        position_m: position,
        covariance_m2,
        chi_square: r.dot(&(&w * &r)),
        atmosphere,
    })
}

/// Weighted Gauss-Newton multilateration of averaged TOFs with error covariance `c`.
fn fix_position(
    microphones: &[Point3<f64>],
    atmosphere: &InverseSpeedModel,
    tof: &DVector<f64>,
    c: &DMatrix<f64>,
    start: &Point3<f64>,
) -> Result<Point3<f64>> {
    let m = microphones.len();
    let w = c
        .clone()
        .cholesky()
        .ok_or_else(|| invalid("noise_set", "TOF error covariance is not positive definite"))?
        .inverse();
    let mut s = *start;
    for _ in 0..50 {
        let r = DVector::from_fn(m, |i, _| {
            tof[i] - inverse_velocity_tof(atmosphere, &s, &microphones[i])
        });
        let h = DMatrix::from_fn(m, 3, |i, j| {
            inverse_velocity_tof_gradient(atmosphere, &s, &microphones[i])[j]
        });
        let a = h.transpose() * &w * &h;
        let g = h.transpose() * &w * r;
        let step = a
            .lu()
            .solve(&g)
            .ok_or_else(|| invalid("microphones", "singular multilateration geometry"))?;
        s += Vector3::new(step[0], step[1], step[2]);
        if step.norm() < 1e-12 {
            return Ok(s);
        }
    }
    Err(invalid(
        "poses",
        "the position fix of a pose did not converge in 50 Gauss-Newton steps",
    ))
}

/// Calibrates `p1..p6` from executed poses (a thin layer over
/// [`ultrapose_kinematics::calibration::calibrate`] with the PUMA model).
///
/// # Errors
/// [`SimError::Calibration`] (e.g. unidentifiable parameters, named).
pub fn calibrate_puma(
    nominal: &Puma600,
    measurements: &[PoseMeasurement],
    options: &CalibrationOptions,
) -> Result<CalibrationResult> {
    let model = PumaCalibrationModel::new(nominal.clone());
    let rows: Vec<Observation> = measurements.iter().map(|m| m.observation()).collect();
    Ok(calibrate(&model, &[0.0; 6], &rows, options)?)
}

/// Parameter standard deviations `p1..p6` (m, m, m, rad, rad, rad) that `plan` would give
/// under the noise model, without simulating.
///
/// # Errors
/// Invalid plan; [`SimError::Calibration`] naming unidentifiable parameters.
pub fn predicted_parameter_std(
    nominal: &Puma600,
    layout: &SensorLayout,
    plan: &CalibrationPlan,
    handling: AtmosphereHandling,
) -> Result<[f64; 6]> {
    plan.validate()?;
    check_layout(layout, handling)?;
    plan.check_poses(nominal, layout)?;
    let rows = plan
        .poses
        .iter()
        .map(|q| {
            let y = nominal.forward(&Vector3::from(*q));
            Ok(Observation::new(
                q.to_vec(),
                y,
                pose_measurement_covariance(layout, plan, handling, &y)?,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    let model = PumaCalibrationModel::new(nominal.clone());
    let cov = predicted_covariance(&model, &[0.0; 6], &rows, &CalibrationOptions::default())?;
    Ok(std::array::from_fn(|i| cov[(i, i)].sqrt()))
}

/// One row of the plan-design trade-off.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DesignPoint {
    /// Number of poses.
    pub n_poses: usize,
    /// Stand-still per pose, s.
    pub dwell_s: f64,
    /// Total plan time, s.
    pub total_time_s: f64,
    /// Predicted standard deviations of p1..p6 (m, m, m, rad, rad, rad).
    pub std: [f64; 6],
    /// Largest length standard deviation (p1..p3), m.
    pub max_length_std_m: f64,
    /// Largest angle standard deviation (p4..p6), rad.
    pub max_angle_std_rad: f64,
}

/// The trade-off table: predicted parameter accuracy of spread plans for each pose count
/// and stand-still time (module docs).
///
/// # Errors
/// As [`CalibrationPlan::spread`] and [`predicted_parameter_std`].
pub fn design_study(
    nominal: &Puma600,
    layout: &SensorLayout,
    handling: AtmosphereHandling,
    pose_counts: &[usize],
    dwells_s: &[f64],
    spread: &SpreadOptions,
) -> Result<Vec<DesignPoint>> {
    let mut out = Vec::new();
    for &n in pose_counts {
        for &dwell in dwells_s {
            let plan = CalibrationPlan::spread(nominal, layout, n, dwell, spread)?;
            let std = predicted_parameter_std(nominal, layout, &plan, handling)?;
            out.push(DesignPoint {
                n_poses: n,
                dwell_s: dwell,
                total_time_s: plan.total_time_s(),
                std,
                max_length_std_m: std[..3].iter().copied().fold(0.0, f64::max),
                max_angle_std_rad: std[3..].iter().copied().fold(0.0, f64::max),
            });
        }
    }
    Ok(out)
}

/// The design point of shortest total time whose largest length and angle standard
/// deviations are at most `length_std_m` and `angle_std_rad`, or `None`.
pub fn cheapest_design(
    points: &[DesignPoint],
    length_std_m: f64,
    angle_std_rad: f64,
) -> Option<&DesignPoint> {
    points
        .iter()
        .filter(|p| p.max_length_std_m <= length_std_m && p.max_angle_std_rad <= angle_std_rad)
        .min_by(|a, b| a.total_time_s.total_cmp(&b.total_time_s))
}

/// Kinematic error statistics along a trajectory, mm.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ErrorStats {
    /// RMS per axis, mm.
    pub rms_mm: [f64; 3],
    /// Maximum absolute value per axis, mm.
    pub max_abs_mm: [f64; 3],
    /// Maximum of the norm, mm.
    pub max_norm_mm: f64,
    /// RMS of the norm, mm.
    pub rms_norm_mm: f64,
}

impl ErrorStats {
    fn from_errors(e: &[Vector3<f64>]) -> Self {
        let n = e.len().max(1) as f64;
        let mut rms = [0.0; 3];
        let mut mx = [0.0f64; 3];
        let mut max_norm = 0.0f64;
        let mut sq_norm = 0.0;
        for v in e {
            for j in 0..3 {
                rms[j] += v[j] * v[j];
                mx[j] = mx[j].max(v[j].abs());
            }
            max_norm = max_norm.max(v.norm());
            sq_norm += v.norm_squared();
        }
        Self {
            rms_mm: rms.map(|s| (s / n).sqrt() * 1e3),
            max_abs_mm: mx.map(|x| x * 1e3),
            max_norm_mm: max_norm * 1e3,
            rms_norm_mm: (sq_norm / n).sqrt() * 1e3,
        }
    }
}

/// Open-loop kinematic error `T(q) - y_d` along one revolution of `circle` (sampled at
/// 50 Hz after the acceleration phase) when the joints are computed with `model`'s inverse,
/// `q = model^-1(y_d)`, in `configuration`.
///
/// # Errors
/// [`SimError::Kinematics`] where the circle is unreachable for `model`.
pub fn circle_kinematic_error(
    truth: &Puma600,
    model: &Puma600,
    circle: &Circle,
    configuration: Configuration,
) -> Result<ErrorStats> {
    let traj = Trajectory::Circle(*circle);
    let t0 = circle.acceleration_time_s;
    let period = 1.0 / circle.frequency_hz;
    let n = (period * 50.0).round() as usize;
    let mut e = Vec::with_capacity(n);
    for k in 0..n {
        let t = t0 + k as f64 / 50.0;
        let yd = traj.sample(t).position;
        let q = model
            .inverse_ignoring_limits(&yd, configuration)
            .map_err(|source| SimError::Kinematics { time_s: t, source })?;
        e.push(truth.forward(&q) - yd);
    }
    Ok(ErrorStats::from_errors(&e))
}

/// A kinematic error along a circle as a Fourier series in the circle angle
/// `phi = atan2(y - c_y, x - c_x)`: per axis `a0 + sum_h (a_h cos h phi + b_h sin h phi)`, m.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrorMap {
    /// Number of harmonics.
    pub harmonics: usize,
    /// Per axis, `[a0, a1, b1, a2, b2, ...]`, m.
    pub coefficients: [Vec<f64>; 3],
}

impl ErrorMap {
    fn basis(harmonics: usize, phi: f64) -> Vec<f64> {
        let mut b = Vec::with_capacity(2 * harmonics + 1);
        b.push(1.0);
        for h in 1..=harmonics {
            let (s, c) = (h as f64 * phi).sin_cos();
            b.push(c);
            b.push(s);
        }
        b
    }

    /// Least-squares fit of samples `(phi, error)` (rad, m).
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`] with fewer samples than coefficients.
    pub fn fit(samples: &[(f64, Vector3<f64>)], harmonics: usize) -> Result<Self> {
        let nc = 2 * harmonics + 1;
        if samples.len() < 2 * nc {
            return Err(invalid(
                "samples",
                format!("need at least {} samples for {harmonics} harmonics", 2 * nc),
            ));
        }
        let a = DMatrix::from_fn(samples.len(), nc, |i, j| {
            Self::basis(harmonics, samples[i].0)[j]
        });
        let svd = a.svd(true, true);
        let coefficients = std::array::from_fn(|axis| {
            let b = DVector::from_iterator(samples.len(), samples.iter().map(|s| s.1[axis]));
            svd.solve(&b, 1e-12)
                .map(|x| x.iter().copied().collect())
                .unwrap_or_else(|_| vec![0.0; nc])
        });
        Ok(Self {
            harmonics,
            coefficients,
        })
    }

    /// The error at angle `phi` (rad), m.
    pub fn at(&self, phi: f64) -> Vector3<f64> {
        let b = Self::basis(self.harmonics, phi);
        Vector3::from_fn(|axis, _| {
            self.coefficients[axis]
                .iter()
                .zip(&b)
                .map(|(c, x)| c * x)
                .sum()
        })
    }
}

fn circle_angle(circle: &Circle, y: &Point3<f64>) -> f64 {
    (y.y - circle.centre.y).atan2(y.x - circle.centre.x)
}

/// Options of the slow recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordingOptions {
    /// Slow-down factor of the recording run against the circle's `f0` (>= 1).
    pub slowdown: f64,
    /// Revolutions recorded.
    pub revolutions: f64,
    /// Harmonics of the fitted map.
    pub harmonics: usize,
    /// EKF warm-up discarded, s.
    pub warmup_s: f64,
    /// Use the reference-sender compensation (Sec. 7.2.4).
    pub compensated: bool,
}

impl Default for RecordingOptions {
    fn default() -> Self {
        Self {
            slowdown: 5.0,
            revolutions: 1.0,
            harmonics: 6,
            warmup_s: 10.0,
            compensated: true,
        }
    }
}

/// Nonparametric calibration (Sec. 7.3): runs `circle` slowed down by `options.slowdown`
/// open loop (`q = T_hat^-1(y_d)`) on `truth` through the simulated sensor (NC1/NC2 noise,
/// reference filter, EKF with `q_a` by the RMS rule of Sec. 8.3.1), and fits the EKF's
/// kinematic-error estimate `y_hat - T_hat(q)` against the circle angle.
///
/// # Errors
/// Invalid options; the sensor's errors; an unreachable circle.
pub fn record_error_map(
    truth: &Puma600,
    nominal: &Puma600,
    circle: &Circle,
    configuration: Configuration,
    noise_set: NoiseSet,
    seed: u64,
    options: &RecordingOptions,
) -> Result<ErrorMap> {
    if !(options.slowdown.is_finite() && options.slowdown >= 1.0) {
        return Err(invalid(
            "slowdown",
            format!("must be >= 1, got {}", options.slowdown),
        ));
    }
    positive("revolutions", options.revolutions)?;
    let slow = Circle {
        frequency_hz: circle.frequency_hz / options.slowdown,
        acceleration_time_s: circle.acceleration_time_s * options.slowdown,
        ..*circle
    };
    let ts = 0.02;
    let duration =
        options.warmup_s + slow.acceleration_time_s + options.revolutions / slow.frequency_hz;
    let traj = Trajectory::Circle(slow);
    let n = (duration / ts).round() as usize + 1;
    let mut joints = Vec::with_capacity(n);
    let mut true_m = Vec::with_capacity(n);
    let mut nominal_m = Vec::with_capacity(n);
    let mut desired = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * ts;
        let yd = traj.sample(t).position;
        let q = nominal
            .inverse_ignoring_limits(&yd, configuration)
            .map_err(|source| SimError::Kinematics { time_s: t, source })?;
        joints.push(q);
        true_m.push(truth.forward(&q));
        nominal_m.push(nominal.forward(&q));
        desired.push(yd);
    }
    let qa = qa_for_rule(
        ultrapose_estimation::model::QaRule::KinematicErrorRms,
        &traj,
        &true_m,
        &nominal_m,
        ts,
    )?;
    let sc =
        SensorConfig::thesis_circle(&slow, noise_set, seed, qa, options.compensated, duration)?;
    let mut sensor = UltrasoundSensor::new(sc)?;
    let mut samples = Vec::new();
    for k in 0..n {
        let t = k as f64 * ts;
        let input = MeasurementInput {
            tick: k as u64,
            time_s: t,
            true_position: true_m[k],
            joints: joints[k],
            nominal_position: nominal_m[k],
        };
        let y = sensor.measure(&input);
        if t >= options.warmup_s
            && let Some(y) = y
        {
            samples.push((circle_angle(circle, &desired[k]), y - nominal_m[k]));
        }
    }
    if let Some(e) = sensor.last_error()
        && samples.is_empty()
    {
        return Err(OpenLoopError::Estimation(e.clone()).into());
    }
    ErrorMap::fit(&samples, options.harmonics)
}

/// Result of [`compensation_at_speed`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CompensationResult {
    /// Kinematic error without compensation, `T(T_hat^-1(y_d)) - y_d`.
    pub uncompensated: ErrorStats,
    /// With the map: `T(T_hat^-1(y_d - e_hat(phi))) - y_d`.
    pub compensated: ErrorStats,
    /// `uncompensated.max_norm_mm / compensated.max_norm_mm`.
    pub reduction_max_norm: f64,
}

/// Runs `circle` at its own speed (one revolution after the acceleration phase, 50 Hz) with
/// and without the map's compensation. Open loop there are no dynamics, so the error at
/// speed is the error the map has to remove; the point of the slow recording is that at
/// speed the EKF could not have averaged the noise (Sec. 7.2.1, 7.3).
///
/// # Errors
/// An unreachable circle.
pub fn compensation_at_speed(
    truth: &Puma600,
    nominal: &Puma600,
    circle: &Circle,
    configuration: Configuration,
    map: &ErrorMap,
) -> Result<CompensationResult> {
    let traj = Trajectory::Circle(*circle);
    let t0 = circle.acceleration_time_s;
    let n = (50.0 / circle.frequency_hz).round() as usize;
    let mut before = Vec::with_capacity(n);
    let mut after = Vec::with_capacity(n);
    for k in 0..n {
        let t = t0 + k as f64 / 50.0;
        let yd = traj.sample(t).position;
        let inv = |y: &Point3<f64>| {
            nominal
                .inverse_ignoring_limits(y, configuration)
                .map_err(|source| SimError::Kinematics { time_s: t, source })
        };
        before.push(truth.forward(&inv(&yd)?) - yd);
        let cmd = yd - map.at(circle_angle(circle, &yd));
        after.push(truth.forward(&inv(&cmd)?) - yd);
    }
    let uncompensated = ErrorStats::from_errors(&before);
    let compensated = ErrorStats::from_errors(&after);
    Ok(CompensationResult {
        uncompensated,
        compensated,
        reduction_max_norm: uncompensated.max_norm_mm / compensated.max_norm_mm,
    })
}

/// The measurement of a robot without the sensor, corrected by a nonparametric map: the
/// nominal forward kinematics `T_hat(q_c)` plus the recorded kinematic error at the circle
/// angle, `T_hat(q_c) + e_hat(phi)` (or without the map, `T_hat(q_c)` alone). Fed back in the
/// taskspace loop it plays the part of a calibrated forward kinematics.
#[derive(Debug, Clone)]
pub struct MappedKinematicsMeasurement {
    map: Option<ErrorMap>,
    circle: Circle,
}

impl MappedKinematicsMeasurement {
    /// With the map `map` (`None`: the nominal kinematics alone) along `circle`.
    pub fn new(map: Option<ErrorMap>, circle: Circle) -> Self {
        Self { map, circle }
    }
}

impl crate::engine::PositionMeasurement for MappedKinematicsMeasurement {
    fn measure(&mut self, input: &MeasurementInput) -> Option<Point3<f64>> {
        let y = input.nominal_position;
        Some(match &self.map {
            Some(m) => y + m.at(circle_angle(&self.circle, &y)),
            None => y,
        })
    }
}

/// Nonparametric compensation in the closed loop at speed: the scenario `scenario` (a
/// circle, its controller, plant and dynamic uncertainty; its own measurement is replaced)
/// runs with the nominal kinematics fed back, once without and once with the map's
/// correction ([`MappedKinematicsMeasurement`]). Reports the true error `y_c - y_d` after
/// the acceleration phase: kinematic plus dynamic (lag, U1) error, which is what a user of
/// the map sees when the trajectory runs at its regular speed.
///
/// # Errors
/// A scenario that is not a circle; the errors of [`crate::Simulation::run`].
pub fn compensation_in_closed_loop(
    scenario: &crate::Scenario,
    map: &ErrorMap,
) -> Result<CompensationResult> {
    let Trajectory::Circle(circle) = scenario.trajectory else {
        return Err(invalid(
            "scenario trajectory",
            "nonparametric compensation needs the circle the map was recorded on",
        ));
    };
    let mut sc = scenario.clone();
    sc.sensor = None;
    let sim = crate::Simulation::new(sc)?;
    let errors = |map: Option<ErrorMap>| -> Result<Vec<Vector3<f64>>> {
        let out = sim.run(&mut MappedKinematicsMeasurement::new(map, circle))?;
        let t0 = out.summary.settle_time_s;
        let s = &out.series;
        Ok(s.time_s
            .iter()
            .enumerate()
            .filter(|(_, t)| **t >= t0)
            .map(|(k, _)| Vector3::from(s.actual_m[k]) - Vector3::from(s.desired_m[k]))
            .collect())
    };
    let uncompensated = ErrorStats::from_errors(&errors(None)?);
    let compensated = ErrorStats::from_errors(&errors(Some(map.clone()))?);
    Ok(CompensationResult {
        uncompensated,
        compensated,
        reduction_max_norm: uncompensated.max_norm_mm / compensated.max_norm_mm,
    })
}

/// Error maps recorded on members of a family of trajectories, indexed by a scalar family
/// parameter (e.g. the circle radius, m), interpolated linearly between neighbours
/// (clamped outside).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrorMapFamily {
    members: Vec<(f64, ErrorMap)>,
}

impl ErrorMapFamily {
    /// From `(parameter, map)` pairs with the same number of harmonics.
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`] for no member, mixed harmonics or repeated or
    /// non-finite parameters, naming `members[i]` by its 0-based position in `members` as
    /// given.
    pub fn new(members: Vec<(f64, ErrorMap)>) -> Result<Self> {
        if members.is_empty() {
            return Err(invalid("members", "need at least one recorded map"));
        }
        if let Some(i) = members.iter().position(|m| !m.0.is_finite()) {
            return Err(invalid(
                format!("members[{i}]"),
                format!(
                    "family parameter {}: accepted: a finite number",
                    members[i].0
                ),
            ));
        }
        let h = members[0].1.harmonics;
        if let Some(i) = members.iter().position(|m| m.1.harmonics != h) {
            return Err(invalid(
                format!("members[{i}]"),
                format!(
                    "{} harmonics, members[0] has {h}: all maps must have the same harmonics",
                    members[i].1.harmonics
                ),
            ));
        }
        // Sorted by parameter; equal parameters are neighbours (positions as given).
        let mut order: Vec<usize> = (0..members.len()).collect();
        order.sort_by(|&a, &b| members[a].0.total_cmp(&members[b].0).then(a.cmp(&b)));
        for w in order.windows(2) {
            if members[w[0]].0 == members[w[1]].0 {
                return Err(invalid(
                    format!("members[{}]", w[1]),
                    format!(
                        "family parameter {} repeats that of members[{}]: accepted: distinct \
                         parameters",
                        members[w[1]].0, w[0]
                    ),
                ));
            }
        }
        let mut members: Vec<Option<(f64, ErrorMap)>> = members.into_iter().map(Some).collect();
        let members = order
            .into_iter()
            .map(|i| members[i].take().expect("each position once"))
            .collect();
        Ok(Self { members })
    }

    /// The interpolated map at family parameter `value`.
    pub fn at(&self, value: f64) -> ErrorMap {
        let m = &self.members;
        if value <= m[0].0 || m.len() == 1 {
            return m[0].1.clone();
        }
        if value >= m[m.len() - 1].0 {
            return m[m.len() - 1].1.clone();
        }
        let i = m.iter().rposition(|x| x.0 <= value).expect("inside");
        let (a, b) = (&m[i], &m[i + 1]);
        let f = (value - a.0) / (b.0 - a.0);
        ErrorMap {
            harmonics: a.1.harmonics,
            coefficients: std::array::from_fn(|axis| {
                a.1.coefficients[axis]
                    .iter()
                    .zip(&b.1.coefficients[axis])
                    .map(|(x, y)| x * (1.0 - f) + y * f)
                    .collect()
            }),
        }
    }
}

#[cfg(test)]
mod dwell_noise_model_tests {
    use super::*;
    use nalgebra::Complex;
    use ultrapose_turbulence::realize::RealizationConfig;
    use ultrapose_turbulence::space::{SpaceKernel, SpaceModel};
    use ultrapose_turbulence::time::GaussMarkov;

    fn averages(layout: &SensorLayout, sender: &Point3<f64>, bias_s: f64) -> StandStillAverages {
        let avg = |s: &Point3<f64>, m: &Point3<f64>, n: usize, b: f64| {
            Some(ChannelAverage {
                tof_s: inverse_velocity_tof(&layout.atmosphere, s, m) + b,
                readings: n,
            })
        };
        StandStillAverages {
            window_s: 38.0,
            moving: layout
                .microphones
                .iter()
                .enumerate()
                .map(|(i, m)| avg(sender, m, 1900, if i == 0 { bias_s } else { 0.0 }))
                .collect(),
            reference: layout
                .microphones
                .iter()
                .map(|m| avg(&layout.references[0], m, 76, 0.0))
                .collect(),
        }
    }

    #[test]
    fn the_noise_sets_model_is_bit_for_bit_fix_stand_still_and_another_changes_it() {
        let mut layout = SensorLayout::thesis_tc1();
        layout.microphones.push(Point3::new(0.9, 0.6, 0.7));
        let sender = Point3::new(0.62, 0.21, 0.05);
        let a = averages(&layout, &sender, 0.3e-6);
        let prior = Point3::new(0.5, 0.15, 0.0);
        let nc1 = DwellNoiseModel::of_noise_set(&layout.noise_set).unwrap();
        for handling in [
            AtmosphereHandling::Known,
            AtmosphereHandling::ReferenceInverseSpeed,
            AtmosphereHandling::ReferenceKriging,
        ] {
            let base = fix_stand_still(&layout, handling, &a, &prior).unwrap();
            let none = fix_stand_still_with(&layout, handling, &a, &prior, None).unwrap();
            let same = fix_stand_still_with(&layout, handling, &a, &prior, Some(&nc1)).unwrap();
            assert_eq!(base, none);
            assert_eq!(base, same);
        }
        // Twice the STD, D = 0.3 m, a slower 2nd-order time model, no white parts: a
        // different covariance and chi-square.
        let c = |re: f64| Complex::new(re, 0.0);
        let time = GaussMarkov::from_poles_zeros_hz(&[c(-0.02), c(-0.3)], &[c(-0.1)], 1.0).unwrap();
        let space = SpaceModel::new(SpaceKernel::exponential(0.3).unwrap(), 0.58e-6).unwrap();
        let room = DwellNoiseModel::new(
            RealizationConfig::new(space, time, 0.2).unwrap(),
            WhiteNoise::new(0.0, 0.0).unwrap(),
        );
        assert!(room.averaging_factor(38.0) > nc1.averaging_factor(38.0));
        let base =
            fix_stand_still(&layout, AtmosphereHandling::ReferenceKriging, &a, &prior).unwrap();
        let other = fix_stand_still_with(
            &layout,
            AtmosphereHandling::ReferenceKriging,
            &a,
            &prior,
            Some(&room),
        )
        .unwrap();
        assert!(other.covariance_m2.trace() > 2.0 * base.covariance_m2.trace());
        assert!(other.chi_square < base.chi_square);
    }
}
