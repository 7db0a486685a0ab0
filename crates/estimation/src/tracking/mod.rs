//! Tracking a sender from real measurements, with or without a robot (the `ultrapose track`
//! command): the reference filter (7.7) and the EKF (7.8)-(7.10) of [`UltrasoundEstimator`]
//! driven by timestamped samples, initialized by a multilateration fix.
//!
//! Without a robot there is no nominal kinematics; the nominal position `y_n` is then held
//! constant at the first fix, and the EKF's double-integrator state `[e; e_dot]` (7.9),
//! (7.10) *is* the sender's offset from that fix and its velocity: a constant-velocity model
//! driven by white acceleration of spectral density `q_a` (m^2/s^3). With the nominal
//! positions of a robot (e.g. `T_hat(q)` of joint readings), [`TrackerInput::nominal_m`]
//! passes them and the state is the kinematic error as in the thesis.
//!
//! Time: sample `time_s` maps to the controller tick `round((time_s - t0) / Ts)`, `t0` the
//! first sample's time. Ticks without a sample are predicted (all channels missing). A gap
//! longer than [`TrackerConfig::max_gap_s`] re-initializes the tracker from the next fix
//! (flagged), so a hostile timestamp cannot make it loop for years of ticks; reference
//! readings pushed before it are used at the fresh tick 0, a reference tick. The estimate of
//! a sample refers to its emission time (with a constant nominal, the EKF's delay of the
//! nominal position by `T_D` has no effect).
//!
//! Per sample the tracker reports which channels were gated (innovation beyond the EKF's
//! gate), missing or excluded (a channel whose readings disagree with the others', which
//! agree: see [`Tracker`], "Faulty channels"), whether fewer than three channels were used
//! (degraded observability: the position is then partly a prediction), re-fixes, a mirror
//! ambiguity, and how old the last reference-sender reading is.
//! [`Tracker::predicted_tof_with_std_s`] gives the predicted TOF per channel with its
//! uncertainty, the prior for carrier-slip recovery of counter readings (Sec. 4.3.3), and
//! [`Tracker::predicted_reference_tof_s`] that of a reference sender (its position is known).
//!
//! The code is split by concern: [`Tracker`] and its per-sample step here; the parameters
//! (`config`), the installation setup of `ultrapose track` (`installation`), the per-sample
//! input and output (`output`), the static fixes of one sample's readings (`fixes`), the
//! robust first fix (`first_fix`) and the channels' fault handling: screening, exclusion,
//! readmission, the drift test (`channels`).

mod air;
mod channels;
mod config;
mod first_fix;
mod fixes;
mod installation;
mod output;

pub use config::TrackerConfig;
pub use installation::{
    InstallationError, InstallationNoise, InstallationSetup, REFERENCE_GATE_MODEL_ERROR_S, coplanar,
};
pub use output::*;

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, sound_speed_from_temperature};
use ultrapose_acoustics::multilateration::{Fix, TofModel};
use ultrapose_acoustics::tof::{inverse_velocity_tof, inverse_velocity_tof_gradient};
use ultrapose_turbulence::space::{Ray, p_ii};

use crate::ekf::Innovation;
use crate::error::{EstimationError, Result};
use crate::estimator::{EstimatorInput, UltrasoundEstimator};

use air::AirTest;
use fixes::{FixContext, Screen, usable};

/// The tracker: estimators, timing, initialization and the channels' fault handling.
///
/// # Faulty channels
///
/// A reading the EKF's innovation gate rejects is *gated*. The EKF's own re-acquisition
/// (accept a channel after `max_consecutive_rejections` rejections) is replaced by a
/// decision of the tracker, made from the readings of the sample:
///
/// - at every sample with a gated reading and four or more readings, the static fix of all
///   of them: if they agree with each other (chi-square test) and the fix is far from the
///   estimate (beyond its covariance), the filter is wrong and is *re-fixed* there
///   ([`TrackOutput::reacquired`]): the mirror side of three microphones, a drift while
///   channels were blocked;
/// - after `max_consecutive_rejections` (of `estimator.ekf`) gated readings in a row of one
///   channel while three or more others updated the filter (they agree with it, and the
///   static fix above did not find all readings agreeing elsewhere): the channel is
///   *excluded* ([`TrackOutput::excluded_mask`]): it stays out until [`READMIT_SAMPLES`]
///   consecutive readings agree with an estimate that can check them (three or more
///   readings updated it, position STD below [`UNCERTAIN_POSITION_STD_M`]), or four or more
///   present readings, its own among them, agree with each other. With fewer than three
///   others the filter cannot check the channel: it is re-fixed from the present readings
///   if four or more agree (a fix they test), else the channel is excluded while three or
///   more channels stay in (else it stays gated, the filter predicting);
///   with five or more readings the gate's evidence is first checked by drop-one static
///   fixes of the sample (the filter may have followed a drifting channel and gate healthy
///   ones): the channel whose removal leaves the others agreeing is excluded instead (and
///   the filter re-fixed on them if far), all readings agreeing re-fix the filter, and a
///   gated channel without which the others still disagree is not excluded yet. With four
///   microphones the three left cannot check each other ([`TrackOutput::unverified`]). A
///   channel still repeating one value bit for bit is not readmitted;
/// - while the filter is too uncertain to gate ([`UNCERTAIN_POSITION_STD_M`], e.g. after a
///   gap) four or more readings are screened by static fixes: five or more by the one
///   reading without which the others agree; readings that disagree with no such reading
///   (always so with four) are left out one at a time and each fix of the others is tested
///   against the prediction too: the one reading whose removal leaves a fix that agrees
///   with the prediction, while every other removal clearly does not, is gated; without
///   one, no reading is used ([`TrackOutput::inconsistent_readings`]) and the estimate is
///   the prediction, whose covariance covers it.
///
/// # Changes of the air seen by the moving sender's readings
///
/// The reference filter sees the air only at its updates (2 Hz in the thesis): a drift
/// of the air between two of them lengthens every TOF of the moving sender by `d_i dn`
/// (7.8), and the filter follows the readings with a bias its covariance does not hold
/// (a 1 K/s drift: 1.8 mm at the next reference update, 40 times the stated STD). The
/// readings show it first in their innovations: the NIS of a sample
/// ([`TrackOutput::nis`]), or the sum over the last [`AIR_NIS_WINDOW`] samples, beyond the
/// chi-square quantile of [`AIR_NIS_SIGMA`] standard deviations (times the running mean of
/// NIS per degree of freedom where the readings are noisier than the model) flags the
/// sample ([`crate::AtmosphereStatus::uncertain`] with the robot's nominal positions, whose
/// motion is known; [`TrackOutput::model_mismatch`] without them); the flag holds for [`AIR_NIS_WINDOW`]
/// samples with a NIS after the last alarm and, with reference senders, until the next reference
/// update, whose own change test then takes over. Without reference senders this is the
/// only test of the air: a step of the temperature biases all ranges by one factor, which a
/// position explains only in part. The test sees any disagreement of the readings with the
/// model: without a robot's nominal positions an acceleration the constant-velocity model
/// does not follow fires it too (the start of the motion of the shipped example's recording,
/// NEES 115 before it): at their onset neither shows a common mode in the readings that
/// would tell them apart (a fit of a common change of `n_r` beside the position gave below
/// 1.1 standard deviations in both), so without nominal positions the flag says only that
/// the readings disagree with the motion model ([`TrackOutput::model_mismatch`]), not that
/// the air changed; with reference senders the next reference update tells (the reference
/// filter's own change test).
///
/// # Changes of the air without reference senders
///
/// Without reference senders (and no thermometer) nothing measures the air. A step of it
/// large enough that the readings disagree with each other under the old air (their static
/// fix's chi-square; 2 K on 1.5 m rays is 14 us, 70 times the noise) makes the filter reject
/// every reading, and it would only predict from then on. After [`AIR_REFIX_SAMPLES`]
/// samples in a row whose four or more readings were all rejected, the tracker fits the
/// position and the air's `n_r` to the readings of each of them (four unknowns: with four
/// readings no test is left, with five or more their chi-square must pass the
/// [`AIR_NIS_SIGMA`] quantile; a sound speed outside 250-450 m/s is refused), sets `n_r` to
/// their weighted mean and re-fixes the position there ([`TrackOutput::reacquired`], with
/// the fix's position covariance, which includes the air's). The variance of `n_r` of one
/// sample (slow noise does not average out over half a second) then stays in
/// [`TrackOutput::error_covariance_m2`] as the position error it causes
/// (`(G^T W G)^-1 G^T W d`, `d` the ranges, times the STD of `n_r`), and the samples are
/// flagged [`crate::AtmosphereStatus::uncertain`] until [`AIR_NIS_WINDOW`] samples with a
/// NIS have passed the innovation test. With the robot's nominal positions the same holds
/// (they are only the prior of the fix).
///
/// The first fix is robust the same way: with five or more readings the one outlier is
/// excluded (drop-one; with six or more, two outliers by drop-two, keeping four or more
/// microphones off one plane); with a nominal position ([`TrackerInput::nominal_m`]) the
/// leave-one-out fixes are tested against it ([`TrackerConfig::nominal_prior_std_m`]) and
/// the one reading they name is excluded; else four readings cannot tell the outlier in one
/// sample, so the tracker
/// passes over up to [`INCONSISTENT_FIXES_SKIPPED`] inconsistent fixes and then excludes a
/// channel stuck at one value ([`STUCK_SAMPLES`]) or the one whose removal gives the only
/// smooth path, or, with neither, starts anyway with the measurement noise scaled to the
/// disagreement ([`Tracker::noise_scale`], [`TrackOutput::inconsistent_start`]). A channel
/// beyond the range of a counter is unwrapped ([`TrackerConfig::tof_wrap_s`]). Readings
/// that are not positive are not TOFs and count as missing.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    est: UltrasoundEstimator,
    none: Vec<Option<f64>>,
    t0_s: Option<f64>,
    next_tick: u64,
    last_tick: Option<u64>,
    nominal: Option<Point3<f64>>,
    last_reference_tick: Option<u64>,
    /// Inconsistent first fixes passed over so far ([`INCONSISTENT_FIXES_SKIPPED`]).
    inconsistent_fixes: u32,
    /// Their chi-square per degree of freedom (for the noise scale of an inconsistent start).
    inconsistent_chi2: [f64; INCONSISTENT_FIXES_SKIPPED as usize],
    /// Entries of `inconsistent_chi2` filled.
    inconsistent_chi2_count: usize,
    /// The latest unused reading of each reference sender (reference-major, preallocated).
    reference_tof: Vec<Option<f64>>,
    /// `reference_tof` holds a reading not yet consumed.
    reference_fresh: bool,
    /// Gated readings in a row before the tracker decides (the EKF's
    /// `max_consecutive_rejections`; the EKF itself never re-acquires).
    decide_after: u32,
    /// Per channel: excluded; consecutive readings agreeing while excluded; consecutive
    /// gated readings; bit-identical repeats of the reading and the previous reading.
    excluded: Vec<bool>,
    agree_run: Vec<u32>,
    gated_run: Vec<u32>,
    same_run: Vec<u32>,
    prev_reading: Vec<Option<f64>>,
    /// Drop-one hypotheses of an inconsistent start: last position, samples, smooth steps.
    hyp_prev: Vec<Option<Point3<f64>>>,
    hyp_samples: Vec<u32>,
    hyp_smooth: Vec<u32>,
    /// The inconsistent first fixes of all readings: last position, steps, smooth steps.
    full_prev: Option<Point3<f64>>,
    full_steps: u32,
    full_smooth: u32,
    /// Readings handed to the EKF (usable, not excluded) and scratch for the fixes; the
    /// readings of the readmission fix (excluded channels too), kept apart from `work`,
    /// which says which readings updated the filter.
    work: Vec<Option<f64>>,
    /// Per channel, the innovations of the EKF's update at the last sample
    /// ([`Tracker::innovations`]).
    innovations: Vec<Option<Innovation>>,
    scratch: Vec<Option<f64>>,
    readmit_work: Vec<Option<f64>>,
    /// Plane (point, unit normal) of the coplanar microphones of the fix the position rests
    /// on, while no reading off it has confirmed the side.
    mirror_plane: Option<(Point3<f64>, Vector3<f64>)>,
    /// Measurement noise scale (1, or more after an inconsistent start).
    noise_scale: f64,
    inconsistent_start: bool,
    /// The ambiguity of an inconsistent start ([`Tracker::start_ambiguity_m2`]): the readings
    /// it is computed from (preallocated) and the last one computed (m^2).
    ambiguity_work: Vec<Option<f64>>,
    ambiguity_last: Matrix3<f64>,
    /// Whether the microphones of the installation all lie on one plane.
    coplanar_installation: bool,
    /// The error covariance's slow noise (TrackOutput::error_covariance_m2): the rays'
    /// correlations (m x m) and where they were computed; the running mean of NIS per
    /// degree of freedom and its samples; the last slow part.
    slow_rho: Vec<f64>,
    slow_at: Option<Point3<f64>>,
    slow_nis_mean: f64,
    slow_nis_count: u32,
    slow_last: Matrix3<f64>,
    /// Per channel scratch: weighted gradients `g_i / R_i`, slow STDs `c_i`, used.
    slow_wg: Vec<Vector3<f64>>,
    slow_c: Vec<f64>,
    slow_e: Vec<f64>,
    /// The drift test ([`DRIFT_SAMPLES`]): running mean of each channel's static-fix
    /// residual, its samples, the channels in it; scratch (innovation, variance).
    drift_mean: Vec<f64>,
    drift_n: u32,
    drift_set: u64,
    drift_nu: Vec<f64>,
    drift_v: Vec<f64>,
    /// Per channel: excluded by the drift test (readmitted only after [`DRIFT_SAMPLES`]
    /// agreeing readings whose mean agrees too), and the sum of their innovations.
    drift_excluded: Vec<bool>,
    readmit_sum: Vec<f64>,
    /// The innovation test for changes of the air ("Changes of the air seen by the moving
    /// sender's readings").
    air: AirTest,
    /// The air's estimate without reference senders ([`AIR_REFIX_SAMPLES`]): rejected
    /// samples in a row, the weighted sum of their changes of `n_r` and its weight, the
    /// largest variance of one; the variance of `n_r` after a re-fix (s^2/m^2, in
    /// [`TrackOutput::error_covariance_m2`]); samples with a NIS the re-fix stays flagged.
    air_blind: u32,
    air_dn_sum: f64,
    air_dn_weight: f64,
    air_dn_var_max: f64,
    air_n_var: f64,
    air_refix_hold: u32,
}

impl Tracker {
    /// Builds the estimators (with the EKF's re-acquisition switched off: the tracker
    /// decides, see [`Tracker`]).
    ///
    /// # Errors
    /// As [`UltrasoundEstimator::new`]; out-of-range tracker parameters.
    pub fn new(config: TrackerConfig) -> Result<Self> {
        for (name, v) in [
            ("fix_tof_std_s", config.fix_tof_std_s),
            ("max_gap_s", config.max_gap_s),
            ("nominal_prior_std_m", config.nominal_prior_std_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimationError::OutOfRange {
                    name,
                    value: v,
                    accepted: "(0, inf)",
                });
            }
        }
        for (name, v) in [
            (
                "min_initial_position_std_m",
                config.min_initial_position_std_m,
            ),
            (
                "initial_velocity_std_m_per_s",
                config.initial_velocity_std_m_per_s,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EstimationError::OutOfRange {
                    name,
                    value: v,
                    accepted: "[0, inf)",
                });
            }
        }
        if let Some(w) = config.tof_wrap_s
            && !(w.is_finite() && w > 0.0)
        {
            return Err(EstimationError::OutOfRange {
                name: "tof_wrap_s",
                value: w,
                accepted: "(0, inf) or none",
            });
        }
        let decide_after = config.estimator.ekf.max_consecutive_rejections.max(1);
        let mut ec = config.estimator.clone();
        ec.ekf.max_consecutive_rejections = u32::MAX;
        let est = UltrasoundEstimator::new(ec)?;
        let m = est.n_channels();
        let nr = est.n_references();
        let coplanar_installation = coplanar(&config.estimator.ekf.microphones);
        Ok(Self {
            config,
            est,
            none: vec![None; m],
            reference_tof: vec![None; m * nr],
            reference_fresh: false,
            t0_s: None,
            next_tick: 0,
            last_tick: None,
            nominal: None,
            last_reference_tick: None,
            inconsistent_fixes: 0,
            inconsistent_chi2: [0.0; INCONSISTENT_FIXES_SKIPPED as usize],
            inconsistent_chi2_count: 0,
            decide_after,
            excluded: vec![false; m],
            agree_run: vec![0; m],
            gated_run: vec![0; m],
            same_run: vec![0; m],
            prev_reading: vec![None; m],
            hyp_prev: vec![None; m],
            hyp_samples: vec![0; m],
            hyp_smooth: vec![0; m],
            full_prev: None,
            full_steps: 0,
            full_smooth: 0,
            work: vec![None; m],
            innovations: vec![None; m],
            scratch: vec![None; m],
            readmit_work: vec![None; m],
            mirror_plane: None,
            noise_scale: 1.0,
            inconsistent_start: false,
            ambiguity_work: vec![None; m],
            ambiguity_last: Matrix3::zeros(),
            coplanar_installation,
            slow_rho: vec![0.0; m * m],
            slow_at: None,
            slow_nis_mean: 0.0,
            slow_nis_count: 0,
            slow_last: Matrix3::zeros(),
            slow_wg: vec![Vector3::zeros(); m],
            slow_c: vec![0.0; m],
            slow_e: vec![0.0; m],
            drift_mean: vec![0.0; m],
            drift_n: 0,
            drift_set: 0,
            drift_nu: vec![0.0; m],
            drift_v: vec![0.0; m],
            drift_excluded: vec![false; m],
            readmit_sum: vec![0.0; m],
            air: AirTest::new(),
            air_blind: 0,
            air_dn_sum: 0.0,
            air_dn_weight: 0.0,
            air_dn_var_max: 0.0,
            air_n_var: 0.0,
            air_refix_hold: 0,
        })
    }

    /// The estimators.
    pub fn estimator(&self) -> &UltrasoundEstimator {
        &self.est
    }
    /// Number of microphones.
    pub fn n_channels(&self) -> usize {
        self.est.n_channels()
    }
    /// Per microphone, the innovation of its reading in the EKF's update (7.8) at the last
    /// sample: `nu` (s) and its predicted variance `S` (s^2), accepted or gated by the
    /// innovation gate; `None` for a channel whose reading was missing, excluded, screened
    /// out or withheld before the EKF, and at a sample without a fix. At a first fix and a
    /// re-fix ([`TrackOutput::reacquired`]) these are the update's against the fix from the
    /// same readings (biased low, as [`TrackOutput::nis`] says); only while
    /// [`TrackOutput::nis_dof`] is positive does the sum of `nu^2 / S` over the accepted
    /// ones equal [`TrackOutput::nis`].
    pub fn innovations(&self) -> &[Option<Innovation>] {
        &self.innovations
    }
    /// Sample period `Ts`, s.
    pub fn sample_period_s(&self) -> f64 {
        self.config.estimator.ekf.sample_period_s
    }
    /// Whether the tracker has a position.
    pub fn is_initialized(&self) -> bool {
        self.nominal.is_some()
    }
    /// The factor on the measurement noise (EKF and fixes): 1, or after an inconsistent
    /// start ([`TrackOutput::inconsistent_start`]) the root of the median chi-square per
    /// degree of freedom of the fixes passed over.
    pub fn noise_scale(&self) -> f64 {
        self.noise_scale
    }
    /// Whether channel `i` is excluded ([`TrackOutput::excluded_mask`]).
    pub fn is_excluded(&self, channel: usize) -> bool {
        self.excluded.get(channel).copied().unwrap_or(false)
    }

    /// The atmosphere of the (first) reference filter: `n_r`, `n_grad`, `y_r`.
    pub fn atmosphere(&self) -> InverseSpeedModel {
        self.est.reference_filters()[0].atmosphere(&self.est.reference_states()[0])
    }

    /// Sets the atmosphere's inverse sound speed from a measured air temperature (degC),
    /// `n_r = 1/c(T)` with the exact (1.4), keeping `n_grad`. For trackers without a
    /// reference sender: with one, the reference filter estimates `n_r` from its readings and
    /// this would overwrite that estimate.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] for a temperature that is not finite or whose sound
    /// speed lies outside 100-1000 m/s (below about -248 degC or above about 2200 degC).
    pub fn set_air_temperature(&mut self, temperature_c: f64) -> Result<()> {
        let c = sound_speed_from_temperature(temperature_c).map_err(|_| {
            EstimationError::OutOfRange {
                name: "temperature_c",
                value: temperature_c,
                accepted: "(-273, inf) degC",
            }
        })?;
        self.est.set_inverse_speed(1.0 / c)
    }

    /// The tick of a sample at `time_s` (the first sample defines tick 0).
    pub fn tick_of(&self, time_s: f64) -> Option<u64> {
        let t0 = self.t0_s?;
        let k = ((time_s - t0) / self.sample_period_s()).round();
        (0.0..9.0e15).contains(&k).then_some(k as u64)
    }

    /// Tells the tracker that a reference-sender reading emitted at `time_s` has arrived
    /// ([`Self::push_reference`] calls it; needed only with the explicit
    /// [`TrackerInput::reference_tof_s`]).
    /// Until a reference reading has been used (after the start or a re-initialization), this
    /// aligns the reference ticks with the readings: the next moving-sender sample not yet
    /// processed becomes a reference tick, so a reference pulse sent in the same frame as a
    /// moving pulse, after it, is used one sample later instead of one reference period later.
    pub fn note_reference_reading(&mut self, time_s: f64) {
        if self.last_reference_tick.is_some() {
            return;
        }
        let next = match (self.last_tick, self.tick_of(time_s)) {
            (Some(last), Some(k)) => k.max(last + 1),
            (Some(last), None) => last + 1,
            (None, _) => 0,
        };
        self.est.set_reference_phase(next);
    }

    /// Number of reference senders (0 with a [`TrackerConfig::virtual_reference`]).
    pub fn n_references(&self) -> usize {
        if self.config.virtual_reference {
            0
        } else {
            self.est.n_references()
        }
    }

    /// Hands the tracker a reading of reference sender `reference` (its index in
    /// `TrackerConfig.estimator.references`) emitted at `time_s` (s, the moving sender's
    /// clock): its TOF per microphone without hardware delay (`None` or non-finite:
    /// missing). The tracker keeps the latest unused reading of each reference sender (a
    /// newer one replaces it whole) and uses them on the next moving-sender sample that falls
    /// on a reference tick ([`Self::reference_due_at`]), after which they are consumed
    /// (consumed also while the tracker is still initializing, as a reading that old is of no
    /// use later). Also aligns the reference ticks with the readings as
    /// [`Self::note_reference_reading`] does. Does not allocate.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] for an index that is not a reference sender (none with
    /// a [`TrackerConfig::virtual_reference`]) or a non-finite `time_s`;
    /// [`EstimationError::DimensionMismatch`] for a reading count other than the number of
    /// microphones.
    pub fn push_reference(
        &mut self,
        reference: usize,
        time_s: f64,
        tof_s: &[Option<f64>],
    ) -> Result<()> {
        if reference >= self.n_references() {
            return Err(EstimationError::OutOfRange {
                name: "reference (index of a reference sender)",
                value: reference as f64,
                accepted: "[0, number of reference senders), none with a virtual reference",
            });
        }
        let m = self.n_channels();
        if tof_s.len() != m {
            return Err(EstimationError::DimensionMismatch {
                what: "reference TOF readings per microphone",
                expected: m,
                got: tof_s.len(),
            });
        }
        if !time_s.is_finite() {
            return Err(EstimationError::OutOfRange {
                name: "reference time_s",
                value: time_s,
                accepted: "finite",
            });
        }
        let slot = &mut self.reference_tof[reference * m..(reference + 1) * m];
        for (o, t) in slot.iter_mut().zip(tof_s) {
            *o = t.filter(|v| v.is_finite());
        }
        self.reference_fresh = true;
        self.note_reference_reading(time_s);
        Ok(())
    }

    /// Whether a sample at `time_s` falls on a reference tick (where reference readings are
    /// consumed). A sample that re-initializes the tracker (after a gap longer than
    /// [`TrackerConfig::max_gap_s`]) falls on the fresh tracker's tick 0, a reference tick.
    pub fn reference_due_at(&self, time_s: f64) -> bool {
        self.tick_of(time_s)
            .is_none_or(|k| self.reinitializes_at(k) || self.est.reference_due(k))
    }

    /// Whether a sample at tick `k` re-initializes the tracker: it has a position and the gap
    /// before `k` is longer than [`TrackerConfig::max_gap_s`].
    fn reinitializes_at(&self, k: u64) -> bool {
        let gap = k.saturating_sub(self.next_tick);
        self.nominal.is_some()
            && (gap as f64 * self.sample_period_s() > self.config.max_gap_s
                || gap > MAX_BRIDGED_TICKS)
    }

    /// Position covariance of the state propagated `dt_s` ahead (double integrator), m^2.
    fn predicted_position_covariance(&self, dt_s: f64) -> Matrix3<f64> {
        let p = self.est.ekf_state().covariance();
        let pp = p.fixed_view::<3, 3>(0, 0).into_owned();
        let pv = p.fixed_view::<3, 3>(0, 3).into_owned();
        let vv = p.fixed_view::<3, 3>(3, 3).into_owned();
        let qa = self.config.estimator.ekf.qa_m2_per_s3;
        pp + (pv + pv.transpose()) * dt_s
            + vv * (dt_s * dt_s)
            + Matrix3::identity() * (qa * dt_s * dt_s * dt_s / 3.0)
    }

    /// The predicted noise-free TOF (s, without hardware delay) of every microphone for a
    /// sample at `time_s` with nominal position `nominal_m` (`None`: the held first fix), from
    /// the current state propagated with its rate: the prior for carrier-slip recovery.
    /// `None` before initialization.
    pub fn predicted_tof_s(
        &self,
        time_s: f64,
        nominal_m: Option<Point3<f64>>,
        out: &mut [Option<f64>],
    ) {
        out.iter_mut().for_each(|o| *o = None);
        let Some((p, _)) = self.predicted_position(time_s, nominal_m) else {
            return;
        };
        let atm = self.atmosphere();
        for (o, mic) in out.iter_mut().zip(&self.est.ekf().config().microphones) {
            *o = Some(inverse_velocity_tof(&atm, &p, mic));
        }
    }

    /// As [`Self::predicted_tof_s`], with the STD of the difference between a reading and
    /// the prediction: `sqrt(g^T P g + R)`, `P` the position covariance propagated to
    /// `time_s` (it grows with the cube of the time without readings), `g` the TOF
    /// gradient, `R` the reading's noise variance. A slip or wrap correction is only as good
    /// as this STD is small against the ambiguity (half a carrier period, 12.5 us, for a
    /// slip). `(tof_s, std_s)` per microphone; `None` before initialization. Does not
    /// allocate.
    pub fn predicted_tof_with_std_s(
        &self,
        time_s: f64,
        nominal_m: Option<Point3<f64>>,
        out: &mut [Option<(f64, f64)>],
    ) {
        out.iter_mut().for_each(|o| *o = None);
        let Some((p, dt)) = self.predicted_position(time_s, nominal_m) else {
            return;
        };
        let cov = self.predicted_position_covariance(dt);
        let atm = self.atmosphere();
        let ekf = self.est.ekf().config();
        for (o, mic) in out.iter_mut().zip(&ekf.microphones) {
            let tof = inverse_velocity_tof(&atm, &p, mic);
            let g = inverse_velocity_tof_gradient(&atm, &p, mic);
            // The EKF's noise, scaled after an inconsistent start.
            let r = ekf.noise.variance_s2((mic - p).norm(), 1.0, 0.0);
            let var = (g.transpose() * cov * g)[(0, 0)] + r;
            *o = Some((tof, var.max(0.0).sqrt()));
        }
    }

    /// The predicted noise-free TOF (s, without hardware delay) from reference sender
    /// `reference` (its index) to every microphone: its known position, the reference
    /// filter's atmosphere and turbulence estimate. The prior for carrier-slip recovery of
    /// its counter readings, which does not depend on its previous readings. All `None`
    /// for an index that is not a reference sender. Does not allocate.
    pub fn predicted_reference_tof_s(&self, reference: usize, out: &mut [Option<f64>]) {
        out.iter_mut().for_each(|o| *o = None);
        if reference >= self.n_references() {
            return;
        }
        let f = &self.est.reference_filters()[reference];
        let s = &self.est.reference_states()[reference];
        let atm = f.atmosphere(s);
        let yr = f.config().reference_m;
        for (i, (o, mic)) in out.iter_mut().zip(&f.config().microphones).enumerate() {
            *o = Some(inverse_velocity_tof(&atm, &yr, mic) + f.eta_now_s(s, i));
        }
    }

    /// The position predicted for `time_s` and the time since the last sample, s.
    fn predicted_position(
        &self,
        time_s: f64,
        nominal_m: Option<Point3<f64>>,
    ) -> Option<(Point3<f64>, f64)> {
        let (Some(held), Some(last)) = (self.nominal, self.last_tick) else {
            return None;
        };
        let nominal = nominal_m.unwrap_or(held);
        let k = self.tick_of(time_s)?;
        let dt = (k.saturating_sub(last)) as f64 * self.sample_period_s();
        let x = self.est.ekf_state().x();
        let p = nominal + x.fixed_rows::<3>(0) + x.fixed_rows::<3>(3) * dt;
        Some((p, dt))
    }

    /// The static-fix context: the current atmosphere, the fix noise (scaled), the prior.
    fn fix_context(&self, prior: Option<Point3<f64>>) -> FixContext<'_> {
        FixContext {
            mics: &self.est.ekf().config().microphones,
            model: TofModel::InverseSpeed {
                model: self.atmosphere(),
                hardware_delay_s: 0.0,
            },
            sigma_s: self.config.fix_tof_std_s * self.noise_scale,
            prior: prior.or(self.config.initial_guess_m),
            wrap_s: self.config.tof_wrap_s,
        }
    }

    /// Counts bit-identical repeats of each channel's reading (a stuck receiver).
    fn note_repeats(&mut self, tof_s: &[Option<f64>]) {
        for ((run, prev), t) in self
            .same_run
            .iter_mut()
            .zip(self.prev_reading.iter_mut())
            .zip(tof_s)
        {
            let t = usable(*t);
            *run = match (t, *prev) {
                (Some(a), Some(b)) if a.to_bits() == b.to_bits() => run.saturating_add(1),
                _ => 0,
            };
            *prev = t;
        }
    }

    /// Sets the EKF's state from a fix (position; velocity zero) as at a first fix.
    fn set_from_fix(&mut self, fix: &Fix, nominal_m: Option<Point3<f64>>) -> Result<bool> {
        let min_var = self.config.min_initial_position_std_m.powi(2);
        let mut p = Matrix6::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&fix.covariance_m2);
        for a in 0..3 {
            p[(a, a)] = p[(a, a)].max(min_var);
            p[(a + 3, a + 3)] = self.config.initial_velocity_std_m_per_s.powi(2);
        }
        // A fix from coplanar microphones can have a huge covariance along the normal;
        // keep it finite and symmetric.
        if !p.iter().all(|v| v.is_finite()) {
            return Ok(false);
        }
        let p = (p + p.transpose()) * 0.5;
        // With robot nominals the state is the kinematic error: start it at fix - nominal;
        // without, the nominal is held at the first fix.
        let reference = nominal_m.or(self.nominal).unwrap_or(fix.position_m);
        let e = fix.position_m - reference;
        let x = Vector6::new(e.x, e.y, e.z, 0.0, 0.0, 0.0);
        self.est.ekf_state_mut().set(x, p)?;
        Ok(true)
    }

    /// The mirror plane of a fix from `tof`'s microphones if they are coplanar in an
    /// installation that is not (and no robot nominal decides the side).
    fn mirror_plane_of(
        &self,
        tof: &[Option<f64>],
        nominal_m: Option<Point3<f64>>,
    ) -> Option<(Point3<f64>, Vector3<f64>)> {
        if self.coplanar_installation || nominal_m.is_some() {
            return None;
        }
        let mics = &self.est.ekf().config().microphones;
        let mut pts = [Point3::origin(); 64];
        let mut n = 0;
        for (t, m) in tof.iter().zip(mics) {
            if t.is_some() && n < pts.len() {
                pts[n] = *m;
                n += 1;
            }
        }
        if n < 3 || !coplanar(&pts[..n]) {
            return None;
        }
        // The plane through the first three (non-collinear, or the fix would have failed).
        let (a, b, c) = (pts[0], pts[1], pts[2]);
        let normal = (b - a).cross(&(c - a));
        let norm = normal.norm();
        (norm > 0.0).then(|| (a, normal / norm))
    }

    /// Processes one sample of the moving sender (see the module docs). On a reference tick
    /// the readings of [`Tracker::push_reference`] are used and consumed (unless
    /// [`TrackerInput::reference_tof_s`] overrides them); after an error, or on a sample
    /// without a first fix yet, they stay pending (for the next sample).
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] for a non-finite time or one that does not map to a
    /// later tick than the previous sample's; [`EstimationError::DimensionMismatch`] for
    /// wrong reading counts; errors of the estimators.
    pub fn step(&mut self, input: &TrackerInput<'_>) -> Result<TrackOutput> {
        let k = self.sample_tick(input)?;
        let reinitialized = self.reinitializes_at(k);
        let k = if reinitialized {
            // Before the pending reference readings are decided: they belong to the fresh
            // tracker's clock, whose tick 0 is a reference tick.
            self.reinitialize(input.time_s)?;
            0
        } else {
            k
        };
        // Until a reference reading has been used, the reference ticks follow the readings
        // (Self::note_reference_reading): a sample that carries pending readings becomes a
        // reference tick even when the tick they were aligned to had no sample (a sample
        // period shorter than the data's step leaves ticks without samples).
        if input.reference_tof_s.is_none()
            && self.reference_fresh
            && self.last_reference_tick.is_none()
            && !self.est.reference_due(k)
        {
            self.est.set_reference_phase(k);
        }
        let pending =
            input.reference_tof_s.is_none() && self.reference_fresh && self.est.reference_due(k);
        if !pending {
            return self.step_sample(k, input, reinitialized);
        }
        // Taken out (no allocation) so the input can borrow it; put back after.
        let mut readings = std::mem::take(&mut self.reference_tof);
        let r = self.step_sample(
            k,
            &TrackerInput {
                reference_tof_s: Some(&readings),
                ..*input
            },
            reinitialized,
        );
        // Consumed only by a sample the estimators ran on: before the first fix (too few
        // readings) nothing was updated, so the readings wait for the next sample, which
        // becomes a reference tick.
        let used = matches!(&r, Ok(o) if o.status != TrackStatus::Initializing);
        if used {
            readings.iter_mut().for_each(|o| *o = None);
        } else if r.is_ok() {
            self.est.set_reference_phase(k + 1);
        }
        self.reference_tof = readings;
        self.reference_fresh = !used;
        r
    }

    /// Checks a sample and gives its tick (of the current clock; the first sample starts it).
    fn sample_tick(&mut self, input: &TrackerInput<'_>) -> Result<u64> {
        let m = self.n_channels();
        if input.tof_s.len() != m {
            return Err(EstimationError::DimensionMismatch {
                what: "TOF readings per microphone",
                expected: m,
                got: input.tof_s.len(),
            });
        }
        if !input.time_s.is_finite() {
            return Err(EstimationError::OutOfRange {
                name: "time_s",
                value: input.time_s,
                accepted: "finite",
            });
        }
        let t0 = *self.t0_s.get_or_insert(input.time_s);
        let k = ((input.time_s - t0) / self.sample_period_s()).round();
        if !(0.0..9.0e15).contains(&k) || self.last_tick.is_some_and(|l| (k as u64) <= l) {
            return Err(EstimationError::OutOfRange {
                name: "time_s (must fall on a later tick than the previous sample, tick = \
                       round((time_s - t0) / Ts))",
                value: input.time_s,
                accepted: "a time on a later tick: one sample period after the previous sample \
                           always is, less than half a period never, exactly half a period \
                           depends on the rounding of the tick",
            });
        }
        Ok(k as u64)
    }

    /// Starts over after a gap too long to bridge: a fresh tracker whose clock starts at
    /// `time_s` (new tick origin, new fix). Pending reference readings survive it and are
    /// used at the fresh tick 0; as they were pushed before the new origin, the reference
    /// ticks are aligned with them as [`Self::note_reference_reading`] aligns them at the
    /// start: tick 0 is a reference tick.
    fn reinitialize(&mut self, time_s: f64) -> Result<()> {
        let mut fresh = Tracker::new(self.config.clone())?;
        fresh.t0_s = Some(time_s);
        fresh.reference_tof = std::mem::take(&mut self.reference_tof);
        fresh.reference_fresh = self.reference_fresh;
        if fresh.reference_fresh {
            fresh.est.set_reference_phase(0);
        }
        *self = fresh;
        Ok(())
    }

    fn step_sample(
        &mut self,
        k: u64,
        input: &TrackerInput<'_>,
        reinitialized: bool,
    ) -> Result<TrackOutput> {
        if reinitialized {
            return self.step_at(0, 0, input, true);
        }
        // Bridge the gap with predictions (all channels missing).
        let mut bridged = 0;
        if self.nominal.is_none() {
            // Nothing to predict yet: jump (no loop over a hostile gap).
            bridged = k - self.next_tick;
            self.next_tick = k;
        }
        while self.next_tick < k {
            if self.nominal.is_some() {
                let nominal = input.nominal_m.or(self.nominal).expect("checked");
                let none = std::mem::take(&mut self.none);
                let r = self.est.step(&EstimatorInput {
                    tick: self.next_tick,
                    nominal_position: nominal,
                    tof_s: &none,
                    reference_tof_s: None,
                    qa_m2_per_s3: None,
                });
                self.none = none;
                r?;
            }
            self.next_tick += 1;
            bridged += 1;
        }
        self.step_at(k, bridged, input, false)
    }

    fn step_at(
        &mut self,
        k: u64,
        bridged: u64,
        input: &TrackerInput<'_>,
        reinitialized: bool,
    ) -> Result<TrackOutput> {
        let m = self.n_channels();
        let mut missing_mask = 0u64;
        for (i, t) in input.tof_s.iter().enumerate() {
            // The EKF drops non-finite readings, the tracker readings that are not
            // positive (not a time of flight): they are missing too.
            if usable(*t).is_none() && i < 64 {
                missing_mask |= 1 << i;
            }
        }
        self.note_repeats(input.tof_s);
        for i in 0..m {
            self.work[i] = usable(input.tof_s[i]).filter(|_| !self.excluded[i]);
            self.innovations[i] = None;
        }
        let mut out = TrackOutput {
            tick: k,
            status: TrackStatus::Initializing,
            position_m: Point3::origin(),
            velocity_m_per_s: Vector3::zeros(),
            position_covariance_m2: Matrix3::zeros(),
            error_covariance_m2: Matrix3::zeros(),
            slow_noise_fraction: 0.0,
            accepted: 0,
            nis: 0.0,
            nis_dof: 0,
            gated_mask: 0,
            missing_mask,
            excluded_mask: 0,
            degraded_observability: true,
            unverified: false,
            reacquired: false,
            reinitialized,
            bridged_ticks: bridged,
            reference_age_ticks: None,
            reference_gated: 0,
            mirror_m: None,
            inconsistent_start: false,
            inconsistent_readings: false,
            init_failure: None,
            atmosphere: crate::estimator::AtmosphereStatus::default(),
            model_mismatch: false,
        };
        let mut just_initialized = false;
        let mut screened = 0u64;
        // Readings withheld because they disagree and nothing tells which one is wrong.
        let mut withheld = 0u64;
        if self.nominal.is_none() {
            if let Err(why) = self.try_initialize(input.nominal_m, input.reference_tof_s)? {
                // Keep the tick clock running so later samples stay consecutive.
                self.next_tick = k + 1;
                self.last_tick = Some(k);
                out.init_failure = Some(why);
                out.excluded_mask = self.excluded_mask();
                return Ok(out);
            }
            just_initialized = true;
            // The estimators have not run on the samples before the first fix: their clock
            // starts here (else a first fix after tick 0 would be refused as a skipped tick).
            if self.est.ekf_state().stats().steps == 0 {
                self.est.start_at_tick(k)?;
            }
        } else {
            // Too uncertain to gate: screen four or more readings with static fixes. (The
            // state is at the previous tick: ticks without a sample were predicted above.)
            let dt = self.sample_period_s();
            let n = self.work.iter().filter(|t| t.is_some()).count();
            let pred_cov = self.predicted_position_covariance(dt);
            if n >= 4 && pred_cov.trace() > UNCERTAIN_POSITION_STD_M * UNCERTAIN_POSITION_STD_M {
                let nominal = input.nominal_m.or(self.nominal).expect("initialized");
                let x = self.est.ekf_state().x();
                let pred = nominal + x.fixed_rows::<3>(0) + x.fixed_rows::<3>(3) * dt;
                match self.screen_uncertain(pred, &pred_cov) {
                    Screen::Clear => {}
                    Screen::Outlier(channel) => {
                        self.work[channel] = None;
                        if channel < 64 {
                            screened |= 1 << channel;
                        }
                    }
                    Screen::Ambiguous => {
                        for i in 0..m.min(64) {
                            if self.work[i].is_some() {
                                withheld |= 1 << i;
                            }
                        }
                        self.work.iter_mut().for_each(|w| *w = None);
                    }
                }
            }
        }
        let nominal = input.nominal_m.or(self.nominal).expect("initialized");
        let due = self.est.reference_due(k);
        let reference = if due { input.reference_tof_s } else { None };
        let r = self.est.step(&EstimatorInput {
            tick: k,
            nominal_position: nominal,
            tof_s: &self.work,
            reference_tof_s: reference,
            qa_m2_per_s3: None,
        })?;
        for (a, b) in self
            .innovations
            .iter_mut()
            .zip(self.est.ekf_state().innovations())
        {
            *a = *b;
        }
        if reference.is_some_and(|r| r.iter().any(Option::is_some)) {
            self.last_reference_tick = Some(k);
        }
        if due {
            for s in self.est.reference_states().iter().take(self.n_references()) {
                out.reference_gated += s.last_gated_mask().count_ones();
            }
        }
        self.next_tick = k + 1;
        self.last_tick = Some(k);
        // Gated: handed to the EKF and rejected (or screened out above).
        let mut gated = screened;
        let mut n_gated = 0;
        for (i, &rej) in self
            .est
            .ekf_state()
            .consecutive_rejections()
            .iter()
            .enumerate()
        {
            let was_gated =
                (self.work[i].is_some() && rej > 0) || (i < 64 && screened & (1 << i) != 0);
            if was_gated {
                if i < 64 {
                    gated |= 1 << i;
                }
                self.gated_run[i] = self.gated_run[i].saturating_add(1);
                n_gated += 1;
            } else if self.work[i].is_some() {
                self.gated_run[i] = 0;
            }
        }
        // Withheld readings are not counted in gated_run: they are no evidence against
        // their channel (one of them is wrong, not which).
        gated |= withheld;
        out.inconsistent_readings = withheld != 0;
        // A reading off the plane of the fix's microphones confirms its side.
        if self.mirror_plane.is_some() && r.accepted >= 4 {
            let mut used = [None; 64];
            for (i, u) in used.iter_mut().enumerate().take(m) {
                *u = self.work[i].filter(|_| gated & (1 << i) == 0);
            }
            if self.mirror_plane_of(&used[..m.min(64)], None).is_none() {
                self.mirror_plane = None;
            }
        }
        let mut accepted = r.accepted;
        let mut nis = r.nis;
        if n_gated > 0 && !just_initialized {
            // A re-fix: the readings of the fix count as accepted (no NIS: see TrackOutput).
            if let Some(n) = self.refix_if_disagreeing(input, nominal)? {
                out.reacquired = true;
                gated = 0;
                accepted = n;
                nis = 0.0;
                self.gated_run.iter_mut().for_each(|g| *g = 0);
            } else if let Some(n) = self.decide_persistent(input, nominal, r.accepted)? {
                out.reacquired = true;
                accepted = n;
                nis = 0.0;
            }
        }
        if !just_initialized && !out.reacquired {
            if let Some(n) = self.drift_test(input, nominal, gated)? {
                out.reacquired = true;
                gated = 0;
                accepted = n;
                nis = 0.0;
            }
        } else {
            self.drift_n = 0;
        }
        let mut air_refixed = false;
        if !just_initialized && !out.reacquired {
            let present = (0..m)
                .filter(|&i| usable(input.tof_s[i]).is_some() && !self.excluded[i])
                .count();
            let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
            if let Some(n) = self.air_refix(input, accepted == 0 && present >= 4, y)? {
                out.reacquired = true;
                out.inconsistent_readings = false;
                gated = 0;
                accepted = n;
                nis = 0.0;
                air_refixed = true;
                self.gated_run.iter_mut().for_each(|g| *g = 0);
            }
        }
        self.check_excluded(input, nominal, accepted);
        let st = self.est.ekf_state();
        let x = st.x();
        let p = st.covariance();
        out.status = if just_initialized {
            TrackStatus::Initialized
        } else {
            TrackStatus::Tracking
        };
        out.gated_mask = gated;
        out.position_m = nominal + x.fixed_rows::<3>(0);
        out.velocity_m_per_s = x.fixed_rows::<3>(3).into_owned();
        out.position_covariance_m2 = p.fixed_view::<3, 3>(0, 0).into_owned();
        out.accepted = accepted;
        // The first update uses the readings of the fix itself: no chi-square NIS there.
        if !just_initialized && !out.reacquired {
            out.nis = nis;
            out.nis_dof = accepted;
        }
        let used = if out.reacquired {
            // The re-fix's readings: all present, not excluded.
            (0..m.min(64))
                .filter(|&i| usable(input.tof_s[i]).is_some() && !self.excluded[i])
                .fold(0u64, |mk, i| mk | 1 << i)
        } else {
            (0..m.min(64))
                .filter(|&i| self.work[i].is_some() && gated & (1 << i) == 0)
                .fold(0u64, |mk, i| mk | 1 << i)
        };
        let fast = (out.nis_dof > 0).then(|| r.nis_r / f64::from(out.nis_dof));
        let (pe, f) = self.error_covariance(&out, used, fast)?;
        out.error_covariance_m2 = pe;
        // The atmosphere's uncertainty beyond its steady state while it is flagged (after a
        // change of the air); not with a virtual reference, whose atmosphere is the prior or
        // a thermometer's.
        out.atmosphere = self.est.atmosphere_status();
        let reference_update = self.last_reference_tick == Some(k);
        if self.air_test(out.nis, out.nis_dof, reference_update) {
            // With the robot's nominal positions the motion is known: the disagreement is
            // the air's. Without them the readings cannot tell (see TrackOutput::model_mismatch).
            if input.nominal_m.is_some() {
                out.atmosphere.uncertain = true;
            } else {
                out.model_mismatch = true;
            }
        }
        if air_refixed {
            out.atmosphere.uncertain = true;
        } else if self.air_refix_hold > 0 {
            // Flagged until the innovations have agreed with the estimated air for the
            // innovation test's hold.
            out.atmosphere.uncertain = true;
            if out.nis_dof > 0 && !out.model_mismatch {
                self.air_refix_hold -= 1;
            }
        }
        if !self.config.virtual_reference && (out.atmosphere.flagged() || out.model_mismatch) {
            out.error_covariance_m2 += self
                .est
                .atmosphere_position_covariance_m2(&out.position_m, used);
        }
        if self.inconsistent_start {
            out.error_covariance_m2 += self.start_ambiguity_m2(input.tof_s, out.position_m);
        }
        out.slow_noise_fraction = f;
        out.degraded_observability = accepted < 3;
        out.unverified =
            accepted <= 3 && (gated & !withheld != 0 || self.excluded.iter().any(|e| *e));
        out.reference_age_ticks = self.last_reference_tick.map(|l| k - l);
        out.excluded_mask = self.excluded_mask();
        out.inconsistent_start = self.inconsistent_start;
        out.mirror_m = self.mirror_plane.and_then(|(c, n)| {
            let y = out.position_m;
            let mirror = y - n * (2.0 * (y - c).dot(&n));
            ((mirror - y).norm() > 1e-3).then_some(mirror)
        });
        Ok(out)
    }

    /// [`TrackOutput::error_covariance_m2`] and the slow share of the noise for the readings
    /// of `used` (bit per channel); `fast`: this sample's mean `nu^2 / R` per reading
    /// ([`crate::EkfOutput::nis_r`]), if it has a chi-square NIS. Allocates only when the
    /// geometry is recomputed.
    fn error_covariance(
        &mut self,
        out: &TrackOutput,
        used: u64,
        fast: Option<f64>,
    ) -> Result<(Matrix3<f64>, f64)> {
        let pf = out.position_covariance_m2;
        if let Some(x) = fast.filter(|x| x.is_finite()) {
            self.slow_nis_count = self.slow_nis_count.saturating_add(1);
            let n = self.slow_nis_count.min(SLOW_NOISE_NIS_SAMPLES);
            self.slow_nis_mean += (x - self.slow_nis_mean) / f64::from(n);
        }
        let y = out.position_m;
        let m = self.n_channels();
        let ekf = self.est.ekf().config();
        let noise = ekf.noise;
        let kernel = *noise.kernel();
        if self
            .slow_at
            .is_none_or(|a| (a - y).norm() > SLOW_NOISE_GEOMETRY_STEP_M)
        {
            let mics = &ekf.microphones;
            for i in 0..m {
                let ri = Ray::new(y, mics[i]);
                let pii = p_ii(&kernel, &ri, &ri);
                self.slow_rho[i * m + i] = 1.0;
                for (j, mj) in mics.iter().enumerate().take(i) {
                    let rj = Ray::new(y, *mj);
                    let pjj = p_ii(&kernel, &rj, &rj);
                    let den = (pii * pjj).sqrt();
                    let r = if den > 0.0 {
                        (p_ii(&kernel, &ri, &rj) / den).clamp(-1.0, 1.0)
                    } else {
                        0.0
                    };
                    self.slow_rho[i * m + j] = r;
                    self.slow_rho[j * m + i] = r;
                }
            }
            self.slow_at = Some(y);
        }
        let slow_share = self.slow_share();
        let atm = self.atmosphere();
        let comp = self.est.is_compensated().then(|| self.est.compensation());
        let mut info = Matrix3::zeros();
        let mut wd = Vector3::zeros();
        let mut share = 0.0;
        let mut n_used = 0;
        for i in 0..m.min(64) {
            self.slow_c[i] = 0.0;
            self.slow_e[i] = 0.0;
            self.slow_wg[i] = Vector3::zeros();
            if used & (1 << i) == 0 {
                continue;
            }
            let mic = &ekf.microphones[i];
            let d = (mic - y).norm();
            let (ratio, extra) = comp.map_or((1.0, 0.0), |c| {
                (c[i].turbulence_ratio, c[i].extra_variance_s2.max(0.0))
            });
            let r = noise.variance_s2(d, ratio, extra);
            if !(r.is_finite() && r > 0.0) {
                continue;
            }
            // The turbulence left after compensation, correlated between rays as (6.10), and
            // a share of the reference filters' error through the gains (independent between
            // channels; REFERENCE_ERROR_SLOW_SHARE).
            let c2 = slow_share * noise.turbulence_variance_s2(d) * ratio;
            let g = inverse_velocity_tof_gradient(&atm, &y, mic);
            self.slow_wg[i] = g / r;
            self.slow_c[i] = c2.max(0.0).sqrt();
            self.slow_e[i] = (extra * REFERENCE_ERROR_SLOW_SHARE).sqrt();
            info += g * g.transpose() / r;
            wd += g * (d / r);
            share += ((c2 + extra * REFERENCE_ERROR_SLOW_SHARE) / r).clamp(0.0, 1.0);
            n_used += 1;
        }
        let f = if n_used > 0 {
            share / f64::from(n_used)
        } else {
            0.0
        };
        let fix_cov = (n_used >= 3).then(|| info.try_inverse()).flatten();
        let removed = if let Some(mi) = fix_cov {
            let mut nm = Matrix3::zeros();
            for i in 0..m {
                nm += self.slow_wg[i] * self.slow_wg[i].transpose() * self.slow_e[i].powi(2);
                if self.slow_c[i] == 0.0 {
                    continue;
                }
                for j in 0..m {
                    if self.slow_c[j] == 0.0 {
                        continue;
                    }
                    let cij = self.slow_c[i] * self.slow_c[j] * self.slow_rho[i * m + j];
                    nm += self.slow_wg[i] * self.slow_wg[j].transpose() * cij;
                }
            }
            // The estimated air's error (without reference senders, after an air re-fix):
            // a change dn of n_r moves the fix by (G^T W G)^-1 G^T W d dn.
            let v = mi * wd;
            let slow = mi * nm * mi + v * v.transpose() * self.air_n_var;
            self.slow_last = (slow + slow.transpose()) * 0.5;
            let tp = pf.trace();
            let scale = if tp > 0.0 {
                (mi.trace() / tp).min(1.0)
            } else {
                0.0
            };
            f * scale
        } else {
            0.0
        };
        let pe = pf * (1.0 - removed) + self.slow_last;
        Ok(((pe + pe.transpose()) * 0.5, f))
    }

    /// The slow share of the turbulence part of the EKF's noise: 1 for a model whose
    /// turbulence follows the ray's length (its white parts are separate); for one STD per
    /// reading learnt from the innovations (1 until [`SLOW_NOISE_MIN_SAMPLES`]).
    fn slow_share(&self) -> f64 {
        let follows = self.est.ekf().config().noise.turbulence_follows_distance();
        if follows || self.slow_nis_count < SLOW_NOISE_MIN_SAMPLES {
            1.0
        } else {
            (1.0 - self.slow_nis_mean).clamp(0.0, 1.0)
        }
    }

    /// The slow variance of a reading (s^2) at distance `d_m` with the compensation's
    /// turbulence ratio and extra variance, as in [`TrackOutput::error_covariance_m2`].
    fn slow_variance_s2(&self, d_m: f64, ratio: f64, extra_s2: f64) -> f64 {
        let noise = &self.est.ekf().config().noise;
        self.slow_share() * noise.turbulence_variance_s2(d_m) * ratio
            + REFERENCE_ERROR_SLOW_SHARE * extra_s2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::ChannelNoise;
    use crate::thesis_estimator_config;
    use ultrapose_turbulence::realize::NoiseSet;
    use ultrapose_turbulence::space::SpaceKernel;
    use ultrapose_turbulence::time::GaussMarkov;

    #[test]
    fn a_noise_model_replaces_the_defaults_and_none_keeps_them() {
        let mics = vec![
            Point3::new(1.5, 0.2, 0.8),
            Point3::new(0.5, 1.3, 0.9),
            Point3::new(-0.4, 0.1, 1.0),
            Point3::new(0.5, -0.9, 1.6),
        ];
        let air = InverseSpeedModel::uniform(343.0);
        let mut setup = InstallationSetup::new(mics, 2e-7, air);
        setup.references = vec![Point3::new(0.5, 0.2, 0.0)];
        let default = TrackerConfig::for_installation(setup.clone()).unwrap();
        // None: the EKF's noise is tof_std_s for every reading (its length does not matter);
        // the reference filters take it as turbulence at 1 m with the 0.6 m exponential
        // kernel and the thesis's time model.
        let n = default.estimator.ekf.noise;
        assert_eq!(n.kernel().correlation_distance_m(), 0.6);
        assert!(!n.turbulence_follows_distance());
        for d in [0.5, 1.0, 2.0] {
            assert_eq!(n.variance_s2(d, 1.0, 0.0), 2e-7 * 2e-7);
        }
        let rn = default.estimator.references[0].noise;
        assert!(rn.turbulence_follows_distance());
        assert_eq!(rn.turbulence_std_at_1m_s(), 2e-7);
        assert_eq!(
            (rn.background_std_s(), rn.reverberation_std_at_1m_s()),
            (0.0, 0.0)
        );
        assert_eq!(
            default.estimator.references[0].time_model,
            GaussMarkov::thesis_third_order(1.0).unwrap()
        );
        assert_eq!(default.fix_tof_std_s, 2e-7);
        // A room's model wins everywhere.
        let c = |re: f64| nalgebra::Complex::new(re, 0.0);
        let time = GaussMarkov::from_poles_zeros_hz(&[c(-0.02), c(-0.3)], &[c(-0.1)], 1.0).unwrap();
        let channel =
            ChannelNoise::new(SpaceKernel::gaussian(0.3).unwrap(), 5.8e-7, 2e-8, 3e-8).unwrap();
        setup.noise_model = Some(InstallationNoise {
            channel,
            time_model: time.clone(),
        });
        let room = TrackerConfig::for_installation(setup).unwrap();
        assert_eq!(room.estimator.ekf.noise, channel);
        assert_eq!(room.estimator.references[0].noise, channel);
        assert_eq!(room.estimator.references[0].time_model, time);
        let total = (5.8e-7f64.powi(2) + 2e-8f64.powi(2) + 3e-8f64.powi(2)).sqrt();
        assert!((room.fix_tof_std_s / total - 1.0).abs() < 1e-12);
        // Everything else as without it.
        assert_eq!(
            room.estimator.ekf.gate_sigma,
            default.estimator.ekf.gate_sigma
        );
        assert_eq!(room.initial_guess_m, default.initial_guess_m);
        assert!(Tracker::new(room).is_ok());
    }

    fn tracker() -> (Tracker, Vec<Point3<f64>>, InverseSpeedModel) {
        let centre = Point3::new(0.5, 0.149, 0.0);
        let cfg = thesis_estimator_config(centre, &NoiseSet::NC1, 1e-2, false).unwrap();
        let atm = cfg.references[0].prior;
        let mics = cfg.ekf.microphones.clone();
        let mut tc = TrackerConfig::new(cfg);
        tc.initial_guess_m = Some(centre);
        (Tracker::new(tc).unwrap(), mics, atm)
    }

    #[test]
    fn tracks_a_moving_sender_without_a_robot() {
        // A sender moving at 5 cm/s along x, noise-free TOFs: after the fix and a second of
        // settling the error is below 10 um (the constant-velocity model is exact here).
        let (mut tr, mics, atm) = tracker();
        let mut tofs = vec![None; 3];
        let mut last = None;
        for k in 0..200 {
            let t = 0.02 * k as f64;
            let y = Point3::new(0.45 + 0.05 * t, 0.16, 0.02);
            for (o, m) in tofs.iter_mut().zip(&mics) {
                *o = Some(inverse_velocity_tof(&atm, &y, m));
            }
            let out = tr
                .step(&TrackerInput {
                    time_s: 10.0 + t,
                    tof_s: &tofs,
                    reference_tof_s: None,
                    nominal_m: None,
                })
                .unwrap();
            assert_eq!(out.tick, k);
            if k == 0 {
                assert_eq!(out.status, TrackStatus::Initialized);
            }
            if k > 50 {
                assert!(
                    (out.position_m - y).norm() < 1e-5,
                    "{k}: {:?}",
                    out.position_m - y
                );
                assert!((out.velocity_m_per_s.x - 0.05).abs() < 1e-3);
            }
            last = Some(out);
        }
        let last = last.unwrap();
        assert!(!last.degraded_observability && last.gated_mask == 0);
        // The prior for slip recovery predicts the next TOFs to far better than T_c / 2.
        let mut pred = vec![None; 3];
        tr.predicted_tof_s(10.0 + 0.02 * 200.0, None, &mut pred);
        let y = Point3::new(0.45 + 0.05 * 4.0, 0.16, 0.02);
        for (p, m) in pred.iter().zip(&mics) {
            assert!((p.unwrap() - inverse_velocity_tof(&atm, &y, m)).abs() < 1e-8);
        }
    }

    #[test]
    fn gaps_are_bridged_and_time_must_advance() {
        let (mut tr, mics, atm) = tracker();
        let y = Point3::new(0.5, 0.16, 0.02);
        let tofs: Vec<_> = mics
            .iter()
            .map(|m| Some(inverse_velocity_tof(&atm, &y, m)))
            .collect();
        let step = |tr: &mut Tracker, t: f64| {
            tr.step(&TrackerInput {
                time_s: t,
                tof_s: &tofs,
                reference_tof_s: None,
                nominal_m: None,
            })
        };
        step(&mut tr, 0.0).unwrap();
        let out = step(&mut tr, 0.1).unwrap();
        assert_eq!((out.tick, out.bridged_ticks), (5, 4));
        assert!(step(&mut tr, 0.1).is_err());
        assert!(step(&mut tr, 0.109).is_err());
        assert!(step(&mut tr, f64::NAN).is_err());
        let out = step(&mut tr, 100.0).unwrap();
        assert!(out.reinitialized && out.tick == 0);
        assert_eq!(out.status, TrackStatus::Initialized);
    }
}
