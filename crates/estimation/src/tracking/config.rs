//! The tracker's parameters.

use nalgebra::Point3;

use crate::estimator::EstimatorConfig;

/// Parameters of a [`Tracker`](super::Tracker).
///
/// # Initial uncertainty: which setting wins when
///
/// - At the first fix (and after a re-initialization) the tracker *sets* the EKF's
///   covariance: the position block is the fix's covariance (from [`Self::fix_tof_std_s`]
///   and the geometry) with each diagonal raised to at least
///   [`Self::min_initial_position_std_m`]^2; the velocity block is diagonal with
///   [`Self::initial_velocity_std_m_per_s`]^2. `EkfConfig.initial_position_std_m` and
///   `EkfConfig.initial_velocity_std_m_per_s` (of `estimator.ekf`) only shape the EKF's
///   state before that fix, which the tracker never uses: they do not set the tracker's
///   initial covariance.
/// - On a re-fix ([`TrackOutput::reacquired`](super::TrackOutput::reacquired)) the covariance is set as at a first fix.
///   The EKF's own re-acquisition (accept a channel after `max_consecutive_rejections` gate
///   rejections, inflating the covariance by `EkfConfig.initial_position_std_m`) is switched
///   off: `max_consecutive_rejections` is the number of rejections after which the tracker
///   decides (see [`Tracker`](super::Tracker)). `EkfConfig.initial_velocity_std_m_per_s` is not used by
///   the tracker at all.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// The estimators (microphones, sample period `Ts`, `q_a`, reference filters).
    pub estimator: EstimatorConfig,
    /// TOF standard deviation used for the initial multilateration fix, s.
    pub fix_tof_std_s: f64,
    /// Prior position to choose between the mirror solutions of a fix from coplanar
    /// microphones (e.g. three), m.
    pub initial_guess_m: Option<Point3<f64>>,
    /// Smallest initial position STD per axis at a fix, m (the fix's covariance is used if
    /// larger); wins over `EkfConfig.initial_position_std_m` (see [`TrackerConfig`]).
    pub min_initial_position_std_m: f64,
    /// Initial velocity STD per axis at a fix, m/s; wins over
    /// `EkfConfig.initial_velocity_std_m_per_s`, which the tracker does not use.
    pub initial_velocity_std_m_per_s: f64,
    /// Longest gap between samples bridged by prediction, s; longer gaps re-initialize.
    pub max_gap_s: f64,
    /// The estimator's reference filter is a placeholder without a reference sender (the
    /// estimator needs one: it holds the atmosphere), as [`TrackerConfig::for_installation`]
    /// builds it without reference senders: it never receives readings, and
    /// [`Tracker::push_reference`](super::Tracker::push_reference) is refused.
    pub virtual_reference: bool,
    /// Readings are known only modulo this period, s (a counter's range: 2^16 ticks of
    /// 10 MHz = 6.5536 ms, 2.25 m, for the prototype); `None`: TOFs are exact. Once the
    /// tracker has a position the caller unwraps readings against its prediction
    /// ([`Tracker::predicted_tof_with_std_s`](super::Tracker::predicted_tof_with_std_s)); before, a first fix whose readings disagree is
    /// retried with one channel one or two periods later (a microphone beyond the range).
    pub tof_wrap_s: Option<f64>,
    /// STD per axis of a sample's nominal position ([`TrackerInput::nominal_m`](super::TrackerInput::nominal_m)) about the
    /// sender (the robot's kinematic error), m: the prior that tells which reading lies when
    /// the first fix's four or more readings disagree (see [`Tracker`](super::Tracker), "Faulty channels").
    pub nominal_prior_std_m: f64,
}

impl TrackerConfig {
    /// Defaults around `estimator`: 0.1 us fix noise, no guess, 1 mm and 0.1 m/s initial
    /// STDs, gaps of up to 2 s bridged, a nominal position 10 mm per axis from the sender
    /// (a kinematic error of millimetres, as the thesis's KP1, with a margin).
    pub fn new(estimator: EstimatorConfig) -> Self {
        Self {
            estimator,
            fix_tof_std_s: 1e-7,
            initial_guess_m: None,
            min_initial_position_std_m: 1e-3,
            initial_velocity_std_m_per_s: 0.1,
            max_gap_s: 2.0,
            virtual_reference: false,
            tof_wrap_s: None,
            nominal_prior_std_m: 0.005,
        }
    }
}
