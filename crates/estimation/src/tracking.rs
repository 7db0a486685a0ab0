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

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, sound_speed_from_temperature};
use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD, chi_square_p_value};
use ultrapose_acoustics::multilateration::{Fix, NlsOptions, TofModel, locate};
use ultrapose_acoustics::tof::{inverse_velocity_tof, inverse_velocity_tof_gradient};

use ultrapose_turbulence::space::{Ray, SpaceKernel, p_ii};
use ultrapose_turbulence::time::GaussMarkov;

use crate::ekf::EkfConfig;
use crate::error::{EstimationError, Result, finite_points, non_negative, positive, turb};
use crate::estimator::{EstimatorConfig, EstimatorInput, UltrasoundEstimator};
use crate::noise::ChannelNoise;
use crate::reference::ReferenceFilterConfig;

/// Parameters of a [`Tracker`].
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
/// - On a re-fix ([`TrackOutput::reacquired`]) the covariance is set as at a first fix.
///   The EKF's own re-acquisition (accept a channel after `max_consecutive_rejections` gate
///   rejections, inflating the covariance by `EkfConfig.initial_position_std_m`) is switched
///   off: `max_consecutive_rejections` is the number of rejections after which the tracker
///   decides (see [`Tracker`]). `EkfConfig.initial_velocity_std_m_per_s` is not used by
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
    /// [`Tracker::push_reference`] is refused.
    pub virtual_reference: bool,
    /// Readings are known only modulo this period, s (a counter's range: 2^16 ticks of
    /// 10 MHz = 6.5536 ms, 2.25 m, for the prototype); `None`: TOFs are exact. Once the
    /// tracker has a position the caller unwraps readings against its prediction
    /// ([`Tracker::predicted_tof_with_std_s`]); before, a first fix whose readings disagree is
    /// retried with one channel one or two periods later (a microphone beyond the range).
    pub tof_wrap_s: Option<f64>,
    /// STD per axis of a sample's nominal position ([`TrackerInput::nominal_m`]) about the
    /// sender (the robot's kinematic error), m: the prior that tells which reading lies when
    /// the first fix's four or more readings disagree (see [`Tracker`], "Faulty channels").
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

/// What a user knows about an installation, for [`TrackerConfig::for_installation`]: the
/// microphones, the TOF noise, the atmosphere, the reference senders (if any) and the filter
/// settings of `ultrapose track`. [`InstallationSetup::new`] gives the CLI's defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct InstallationSetup {
    /// Microphone positions `M_i`, m (at least three).
    pub microphones_m: Vec<Point3<f64>>,
    /// Standard deviation of one TOF reading, s: the EKF's white measurement noise (at 1 m;
    /// Sec. 7.2.3 models all TOF noise as white with one strength), the reference filter's
    /// turbulence strength at 1 m, and the noise of the initial multilateration fix.
    pub tof_std_s: f64,
    /// The prior atmosphere (7.6): `n_r` at `reference_m` and `n_grad`; every reference
    /// filter starts from it (referred to its sender). A constant sound speed `c` is
    /// `InverseSpeedModel::uniform(c)`.
    pub atmosphere: InverseSpeedModel,
    /// Fixed reference-sender positions `y_r`, m (empty: none; the atmosphere then stays at
    /// [`Self::atmosphere`] unless [`Tracker::set_air_temperature`] changes it). Their
    /// readings go to [`Tracker::push_reference`] with their index here.
    pub references: Vec<Point3<f64>>,
    /// Period of the reference readings, s (rounded to whole sample periods, at least one).
    pub reference_period_s: f64,
    /// Random-walk spectral density of `n_r` in the reference filters, (s/m)^2/s.
    pub n_r_pseudo_noise: f64,
    /// Filter sample period `Ts`, s.
    pub sample_period_s: f64,
    /// Acceleration spectral density `q_a` of the double integrator (7.10), m^2/s^3.
    pub qa_m2_per_s3: f64,
    /// Innovation gate, standard deviations.
    pub gate_sigma: f64,
    /// Compensate the moving sender's turbulence with the reference filters' estimates
    /// (Sec. 7.2.4; needs reference senders).
    pub compensate: bool,
    /// Prior position for the first fix, m (it chooses between the mirror fixes of coplanar
    /// microphones). `None`: the first reference sender, else the microphones' centroid
    /// (microphones that are not coplanar, or [`Self::robot_nominals`]). A sample's nominal
    /// position ([`TrackerInput::nominal_m`]) takes precedence over all of these.
    pub initial_guess_m: Option<Point3<f64>>,
    /// Every sample will carry the robot's nominal position ([`TrackerInput::nominal_m`]),
    /// which is then the prior of the first fix: coplanar microphones need no other prior.
    pub robot_nominals: bool,
    /// A room's turbulence model (e.g. fitted by `ultrapose noise fit --out`): when given it
    /// wins over [`Self::tof_std_s`] and the thesis's defaults everywhere: the EKF's
    /// per-channel noise, the reference filters' turbulence strength, kernel, correlation
    /// distance, white parts and time model, and the initial fix's TOF STD (the model's
    /// total STD of a 1 m ray). `None` (the default of [`Self::new`]): `tof_std_s` with the
    /// 0.6 m exponential kernel and the thesis's time model.
    pub noise_model: Option<InstallationNoise>,
}

/// A room's turbulence model for [`InstallationSetup::noise_model`].
#[derive(Debug, Clone, PartialEq)]
pub struct InstallationNoise {
    /// Per-channel strengths: the turbulence STD of a 1 m ray with its kernel and
    /// correlation distance (the STD of a ray of length `d` follows (6.13)), the white
    /// background and reverberation.
    pub channel: ChannelNoise,
    /// Time model of the turbulence (any order; the reference filters rescale it to unit
    /// STD).
    pub time_model: GaussMarkov,
}

impl InstallationNoise {
    /// Total TOF STD of a 1 m ray under the model (turbulence and white parts), s.
    pub fn std_at_1m_s(&self) -> f64 {
        self.channel.variance_s2(1.0, 1.0, 0.0).sqrt()
    }
}

impl InstallationSetup {
    /// The defaults of `ultrapose track`: no reference sender, a 0.5 s reference period,
    /// `n_r` pseudo noise 1e-16 (s/m)^2/s, `Ts` = 20 ms, `q_a` = 1e-2 m^2/s^3, a 5-sigma
    /// gate, no compensation, no initial guess, no robot nominals.
    pub fn new(
        microphones_m: Vec<Point3<f64>>,
        tof_std_s: f64,
        atmosphere: InverseSpeedModel,
    ) -> Self {
        Self {
            microphones_m,
            tof_std_s,
            atmosphere,
            references: Vec::new(),
            reference_period_s: 0.5,
            n_r_pseudo_noise: 1e-16,
            sample_period_s: 0.02,
            qa_m2_per_s3: 1e-2,
            gate_sigma: 5.0,
            compensate: false,
            initial_guess_m: None,
            robot_nominals: false,
            noise_model: None,
        }
    }
}

/// Why [`TrackerConfig::for_installation`] refused an installation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InstallationError {
    /// Fewer than three microphones: a fix needs at least three readings (three
    /// spheres), whatever the prior.
    #[error("at least 3 microphones are needed for a fix, got {microphones}")]
    TooFewMicrophones {
        /// Number of microphones.
        microphones: usize,
    },
    /// The microphones lie on one plane (three always do) and no prior says on which side
    /// of it the sender is: every fix has a mirror image across the plane.
    #[error(
        "the {microphones} microphones lie on one plane, so every fix has a mirror image on \
         the other side of it; give initial_guess_m (a point on the sender's side), a \
         reference sender, or robot nominal positions (robot_nominals)"
    )]
    CoplanarMicrophones {
        /// Number of microphones.
        microphones: usize,
    },
    /// A parameter out of range, or the estimators refused the configuration.
    #[error(transparent)]
    Estimation(#[from] EstimationError),
}

/// Model error allowed for by the reference filters' gate of an installation, s
/// ([`ReferenceFilterConfig::gate_model_error_s`]): 2 us, a gradient 4.4e-6 s/m^2 off over a
/// 1.5 m ray rising 0.6 m.
pub const REFERENCE_GATE_MODEL_ERROR_S: f64 = 2e-6;

/// Whether points lie on one plane (three always do): fixes from such microphones come in
/// mirror pairs across it (`ultrapose_acoustics::multilateration::planar_fix`). The smallest
/// eigenvalue of their scatter matrix is at most 1e-12 of the largest.
pub fn coplanar(points_m: &[Point3<f64>]) -> bool {
    if points_m.is_empty() {
        return true;
    }
    let n = points_m.len() as f64;
    let c = points_m.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let scatter = points_m
        .iter()
        .map(|p| (p.coords - c) * (p.coords - c).transpose())
        .sum::<Matrix3<f64>>();
    let ev = scatter.symmetric_eigenvalues();
    let (lo, hi) = (ev.min(), ev.max());
    lo <= 1e-12 * hi.max(f64::MIN_POSITIVE)
}

impl TrackerConfig {
    /// The tracker of an installation, as `ultrapose track` builds it:
    ///
    /// - EKF: `setup`'s microphones, `Ts`, `q_a` and gate; white TOF noise of `tof_std_s` at
    ///   1 m (exponential spatial kernel, 0.6 m, for the reference filters' turbulence), or,
    ///   with [`InstallationSetup::noise_model`], the model's per-channel noise (turbulence
    ///   following the distance plus the white parts; also the reference filters' noise and
    ///   time model, and the fix's TOF STD: the model's total STD at 1 m); no
    ///   acoustic delay (`T_D` = 0: without a robot the nominal is constant, and the CLI's
    ///   joints are sampled with the pulses); the tracker's decision about a gated channel
    ///   after `max(3, round(0.5 s / Ts))` consecutive rejections; 2 samples of history;
    ///   `EkfConfig`'s initial STDs (10 mm, 1 mm/s; see [`TrackerConfig`] for which win);
    /// - one reference filter per reference sender ([`ReferenceFilterConfig::thesis`] with
    ///   the tick period `Ts`, the period `max(1, round(reference_period_s / Ts))` ticks, the
    ///   prior `atmosphere` and `n_r_pseudo_noise`, the gate `gate_sigma` with
    ///   [`REFERENCE_GATE_MODEL_ERROR_S`] of model error). Without reference senders: one virtual
    ///   reference filter at the microphones' centroid that never receives a reading (the
    ///   estimator needs one: it holds the atmosphere), flagged
    ///   [`TrackerConfig::virtual_reference`];
    /// - compensation gains recomputed every `max(1, round(0.2 s / Ts))` ticks;
    /// - the fix's TOF STD `tof_std_s`; the initial guess `initial_guess_m`, else the first
    ///   reference sender (it sits in the working volume, on the sender's side of the
    ///   microphones), else the microphones' centroid; other settings of
    ///   [`TrackerConfig::new`].
    ///
    /// [`ReferenceFilterConfig::thesis`]: crate::reference::ReferenceFilterConfig::thesis
    ///
    /// # Errors
    /// [`InstallationError::TooFewMicrophones`] for fewer than three microphones (checked
    /// first); [`InstallationError::CoplanarMicrophones`] for coplanar microphones (e.g. three)
    /// without an initial guess, reference sender or robot nominals;
    /// [`InstallationError::Estimation`] with [`EstimationError::OutOfRange`] naming
    /// `tof_std_s`, `sample_period_s`, `reference_period_s`, `qa_m2_per_s3`, `gate_sigma`,
    /// `n_r_pseudo_noise` or `compensate` (without reference senders) and the accepted
    /// range, [`EstimationError::NonFinitePoint`] for a non-finite microphone, reference or
    /// guess, and the errors of the filters' own checks.
    pub fn for_installation(
        setup: InstallationSetup,
    ) -> std::result::Result<Self, InstallationError> {
        // Before the coplanarity check, which is true for 0-2 points too.
        if setup.microphones_m.len() < 3 {
            return Err(InstallationError::TooFewMicrophones {
                microphones: setup.microphones_m.len(),
            });
        }
        let ts = setup.sample_period_s;
        positive("tof_std_s", setup.tof_std_s)?;
        positive("sample_period_s", ts)?;
        positive("reference_period_s", setup.reference_period_s)?;
        non_negative("qa_m2_per_s3", setup.qa_m2_per_s3)?;
        non_negative("n_r_pseudo_noise", setup.n_r_pseudo_noise)?;
        if setup.gate_sigma.is_nan() || setup.gate_sigma <= 0.0 {
            return Err(EstimationError::OutOfRange {
                name: "gate_sigma",
                value: setup.gate_sigma,
                accepted: "(0, inf]",
            }
            .into());
        }
        finite_points("microphone", &setup.microphones_m)?;
        finite_points("reference sender", &setup.references)?;
        if let Some(g) = setup.initial_guess_m {
            finite_points("initial guess", &[g])?;
        }
        if setup.compensate && setup.references.is_empty() {
            return Err(EstimationError::OutOfRange {
                name: "compensate (needs reference senders)",
                value: 1.0,
                accepted: "false without reference senders",
            }
            .into());
        }
        let mics = setup.microphones_m;
        let n = mics.len().max(1) as f64;
        let centroid = Point3::from(mics.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n);
        // The EKF models all TOF noise as white with one strength (Sec. 7.2.3); the reference
        // filter's turbulence model gets the same strength at 1 m. A room's model replaces
        // both, and the thesis's time model of the reference filters.
        //
        // Without a model `tof_std_s` is the STD of one reading whatever the ray's length
        // (as `locate` and `calibrate-mics` use it): the EKF's noise is white of that STD. The
        // reference filters and the compensation need a turbulence model: the thesis's shape
        // (0.6 m exponential kernel, third-order time model) with all of a 1 m ray's reading
        // noise taken as turbulence. How much of the readings' noise is slow (and so is not
        // averaged by the filter) is then learnt from the innovations (TrackOutput::
        // covariance_m2).
        let (noise, reference_noise, time_model, fix_tof_std_s) = match &setup.noise_model {
            None => {
                let kernel = SpaceKernel::exponential(0.6).map_err(turb("TOF noise kernel"))?;
                (
                    ChannelNoise::per_reading(kernel, setup.tof_std_s)?,
                    ChannelNoise::new(kernel, setup.tof_std_s, 0.0, 0.0)?,
                    None,
                    setup.tof_std_s,
                )
            }
            Some(m) => (m.channel, m.channel, Some(&m.time_model), m.std_at_1m_s()),
        };
        let mut ekf = EkfConfig::new(mics.clone(), noise, setup.qa_m2_per_s3);
        ekf.sample_period_s = ts;
        ekf.acoustic_delay_s = 0.0;
        ekf.gate_sigma = setup.gate_sigma;
        ekf.max_consecutive_rejections = ((0.5 / ts).round() as u32).max(3);
        ekf.history_samples = 2;
        let virtual_reference = setup.references.is_empty();
        let positions = if virtual_reference {
            vec![centroid]
        } else {
            setup.references.clone()
        };
        let period_ticks = ((setup.reference_period_s / ts).round() as u32).max(1);
        let mut references = Vec::with_capacity(positions.len());
        for p in positions {
            let mut rc = ReferenceFilterConfig::thesis(p, mics.clone(), reference_noise)?;
            if let Some(t) = time_model {
                rc.time_model = t.clone();
            }
            rc.tick_period_s = ts;
            rc.period_ticks = period_ticks;
            rc.prior = setup.atmosphere;
            rc.n_r_pseudo_noise = setup.n_r_pseudo_noise;
            // The reference sender's position is known: gate its readings like the moving
            // sender's, allowing for an atmosphere model a few us off on long rays.
            rc.gate_sigma = setup.gate_sigma;
            rc.gate_model_error_s = REFERENCE_GATE_MODEL_ERROR_S;
            references.push(rc);
        }
        let initial_guess_m = match (setup.initial_guess_m, setup.references.first()) {
            (Some(g), _) => g,
            (None, Some(r)) => *r,
            (None, None) if coplanar(&mics) && !setup.robot_nominals => {
                return Err(InstallationError::CoplanarMicrophones {
                    microphones: mics.len(),
                });
            }
            (None, None) => centroid,
        };
        let estimator = EstimatorConfig {
            ekf,
            references,
            compensate: setup.compensate,
            compensation_period_ticks: ((0.2 / ts).round() as u32).max(1),
        };
        let mut tc = TrackerConfig::new(estimator);
        tc.fix_tof_std_s = fix_tof_std_s;
        tc.initial_guess_m = Some(initial_guess_m);
        tc.virtual_reference = virtual_reference;
        Ok(tc)
    }
}

/// One sample of the moving sender.
#[derive(Debug, Clone, Copy)]
pub struct TrackerInput<'a> {
    /// Emission time, s (must advance by at least half a sample period per sample).
    pub time_s: f64,
    /// TOFs per microphone without hardware delay, s (`None`: missing).
    pub tof_s: &'a [Option<f64>],
    /// An explicit override of the reference readings: `Some`: these readings of every
    /// reference sender, reference-major, without hardware delay (`None` entries: missing),
    /// are used if this sample falls on a reference tick ([`Tracker::reference_due_at`]) and
    /// ignored otherwise; the readings of [`Tracker::push_reference`] then stay pending.
    /// `None` (the usual way): the readings given to [`Tracker::push_reference`] since the
    /// last reference tick are used.
    pub reference_tof_s: Option<&'a [Option<f64>]>,
    /// Nominal position `y_n` (robot kinematics), m; `None`: held at the first fix.
    pub nominal_m: Option<Point3<f64>>,
}

/// Whether the tracker has a position yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackStatus {
    /// No fix yet (fewer than three readings, or the fix failed): no position.
    Initializing,
    /// Initialized at this sample by a multilateration fix.
    Initialized,
    /// Tracking with the EKF.
    Tracking,
}

/// Why a sample left the tracker [`TrackStatus::Initializing`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum InitFailure {
    /// Fewer than three usable readings (missing, non-finite, not positive, or of an
    /// excluded channel).
    TooFewReadings {
        /// Usable readings of the sample.
        readings: u32,
    },
    /// The multilateration failed (no intersection, no convergence, degenerate geometry).
    FixFailed,
    /// Only three readings, which cannot be tested, while the four or more of the samples
    /// before disagreed: one of the three may be the culprit.
    Untestable,
    /// Four or more readings that disagree (chi-square p < 1e-6) with no single reading to
    /// blame yet; the tracker waits for [`INCONSISTENT_FIXES_SKIPPED`] such samples.
    Inconsistent {
        /// The fix's chi-square.
        chi_square: f64,
        /// Its degrees of freedom (readings - 3).
        dof: u32,
    },
}

/// The estimate of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackOutput {
    /// Controller tick of the sample.
    pub tick: u64,
    /// Status.
    pub status: TrackStatus,
    /// Position estimate, m (meaningless while [`TrackStatus::Initializing`]).
    pub position_m: Point3<f64>,
    /// Velocity estimate, m/s (with robot nominals: the kinematic error's rate).
    pub velocity_m_per_s: Vector3<f64>,
    /// The EKF's own covariance of the position, m^2. The EKF models the TOF noise as
    /// white (Sec. 7.2.3); the turbulence is correlated over seconds and across rays, so
    /// averaging over many samples shrinks this covariance more than the errors: use
    /// [`Self::error_covariance_m2`] for the uncertainty of the position.
    pub position_covariance_m2: Matrix3<f64>,
    /// The covariance of the position error, m^2: the filter's covariance plus the part of
    /// the slowly varying (time-correlated) TOF noise that the filter cannot average out, the
    /// static-fix covariance of that noise for the current geometry with the filter's
    /// weights and the rays' spatial correlation (6.10) (the covariance analysis of a
    /// suboptimal filter, Sec. 8.3.2, for noise much slower than the filter):
    ///
    /// `P_err = (1 - f s) P + A C A^T`, `A = (G^T W G)^-1 G^T W`,
    ///
    /// `G` the TOF gradients and `W = R^-1` the EKF's weights of the readings that updated
    /// the filter, `C_ij = c_i c_j rho_ij + delta_ij e_i^2` the slow noise's covariance (`rho` the rays'
    /// correlation under the kernel, recomputed when the sender moved more than
    /// [`SLOW_NOISE_GEOMETRY_STEP_M`]), `f` the mean share of the slow noise in the EKF's
    /// variances ([`Self::slow_noise_fraction`]) and `s <= 1` bounds the filter's covariance
    /// removed by the trace of the static fix's `(G^T W G)^-1` (the filter has counted that
    /// part as white, the slow part replaces it). The slow noise `c_i^2`: with a turbulence
    /// model whose turbulence follows the ray's length (e.g. `--noise-model`) its turbulence
    /// variance at the ray's length (times `1 - C_r^2` when compensated); with one STD per
    /// reading ([`ChannelNoise::per_reading`], MICS.toml's `tof_std_s`) the share of the EKF's
    /// variance that the innovations do not show, `1 - ` the running mean of `nu^2 / R` per
    /// reading ([`crate::EkfOutput::nis_r`], over the last [`SLOW_NOISE_NIS_SAMPLES`]
    /// samples; 1 before [`SLOW_NOISE_MIN_SAMPLES`]), times `1 - C_r^2` when compensated,
    /// and a share [`REFERENCE_ERROR_SLOW_SHARE`] of the reference filters' error (the
    /// compensation's extra variance), independent between channels. With fewer than three
    /// readings the slow part of the
    /// last sample with three is kept. Equal to [`Self::position_covariance_m2`] plus that
    /// part, plus with reference senders, on samples flagged about the air
    /// ([`Self::atmosphere`]), the part of the atmosphere's uncertainty beyond its steady state
    /// ([`crate::UltrasoundEstimator::atmosphere_position_covariance_m2`]), plus after an
    /// inconsistent start ([`Self::inconsistent_start`]) the spread of the candidate static
    /// fixes (all readings, and each left out in turn) about the estimate; zero while
    /// [`TrackStatus::Initializing`].
    pub error_covariance_m2: Matrix3<f64>,
    /// The share of the EKF's measurement variance taken as slow in
    /// [`Self::error_covariance_m2`], 0-1 (mean over the readings used).
    pub slow_noise_fraction: f64,
    /// Channels whose reading updated the filter.
    pub accepted: u32,
    /// Normalized innovation squared of this sample: the sum of `nu_i^2 / S_i` over the
    /// readings that updated the filter ([`crate::EkfOutput::nis`]; each innovation taken
    /// against the state updated by the channels before it, so the terms are independent).
    /// For a consistent filter it is chi-square distributed with [`Self::nis_dof`] degrees
    /// of freedom (mean `nis_dof`; e.g. above 13.3 for 4 degrees of freedom in 1 % of the
    /// samples): a running mean well above `nis_dof` means the TOF STD or `q_a` is too small.
    /// A mean well below does not mean they are generous: the innovations show only the
    /// noise that changes between samples, and turbulence changes over seconds (the slow
    /// part is in [`Self::error_covariance_m2`]).
    /// Gated readings are not in it. 0 while [`TrackStatus::Initializing`], at
    /// [`TrackStatus::Initialized`] and on a re-fix ([`Self::reacquired`]): there the EKF
    /// updates with the readings the fix came from, so the innovations are not independent
    /// of the state and their NIS would be biased low (not chi-square).
    pub nis: f64,
    /// Degrees of freedom of [`Self::nis`]: the readings that updated the filter (equal to
    /// [`Self::accepted`] while [`TrackStatus::Tracking`]); 0 where [`Self::nis`] is 0.
    pub nis_dof: u32,
    /// Bit `i` set: channel `i` had a reading that was rejected: by the EKF's innovation
    /// gate, or (while the filter is too uncertain to gate, five or more readings) as the
    /// one reading without which the others agree.
    pub gated_mask: u64,
    /// Bit `i` set: channel `i` had no reading, or one that is not a time of flight
    /// (non-finite, or not positive: e.g. a zero counter reading less the hardware delay).
    pub missing_mask: u64,
    /// Bit `i` set: channel `i` is excluded: its readings disagreed with the other channels,
    /// which agree with each other (see [`Tracker`]); its readings are not used until
    /// [`READMIT_SAMPLES`] consecutive ones agree with the estimate again.
    pub excluded_mask: u64,
    /// Fewer than three channels updated the filter at this sample.
    pub degraded_observability: bool,
    /// A channel is excluded and three or fewer readings updated the filter: the estimate
    /// has no redundancy, so nothing checks that the excluded channel was the faulty one
    /// (with four microphones the tracker cannot tell which one is faulty: any three agree).
    pub unverified: bool,
    /// The tracker re-fixed its position at this sample from the static fix of the present
    /// readings: they agree with each other but not with the filter (e.g. the filter was on
    /// the mirror side of three microphones, or drifted while channels were blocked), or a
    /// channel was gated so long with fewer than three others to check it that the filter
    /// is no longer trusted. The covariance and velocity are reset as at a first fix;
    /// [`Self::accepted`] is then the number of readings of the fix.
    pub reacquired: bool,
    /// The tracker re-initialized at this sample after a gap longer than `max_gap_s`.
    pub reinitialized: bool,
    /// Ticks predicted without a sample before this one.
    pub bridged_ticks: u64,
    /// Ticks since a reference reading was last used (`None`: never).
    pub reference_age_ticks: Option<u64>,
    /// Reference readings rejected by the reference filters' gate at this sample (a
    /// reference tick), summed over the reference senders.
    pub reference_gated: u32,
    /// While the position rests on a fix from coplanar microphones (e.g. three of four, one
    /// blocked or excluded) of an installation that is not coplanar, and no reading of a
    /// microphone off their plane has confirmed it since: the other (mirror) solution, m.
    /// The prior chose between the two; the filter moves to the right one when a reading of
    /// the fourth microphone agrees with it (a re-fix, [`Self::reacquired`]).
    pub mirror_m: Option<Point3<f64>>,
    /// The tracker started (at this fix or earlier) from fixes whose readings disagreed
    /// ([`INCONSISTENT_FIXES_SKIPPED`] in a row with no single reading to blame): the TOF
    /// model does not fit (air temperature, microphone positions); the measurement noise
    /// is taken [`Tracker::noise_scale`] times larger, and [`Self::error_covariance_m2`]
    /// spans the candidate fixes of the readings (all of them: the model is off; each left
    /// out in turn: that reading is off), as nothing has told which is right.
    pub inconsistent_start: bool,
    /// The readings of this sample disagree with each other (the chi-square test of their
    /// static fix) while the filter is too uncertain to gate them
    /// ([`UNCERTAIN_POSITION_STD_M`], e.g. after a gap), and neither the prediction nor the
    /// readings tell which one is wrong (see [`Tracker`], "Faulty channels"): none updated
    /// the filter (their channels are in [`Self::gated_mask`]); the estimate is the
    /// prediction, with its covariance.
    pub inconsistent_readings: bool,
    /// While [`TrackStatus::Initializing`]: why there is no fix.
    pub init_failure: Option<InitFailure>,
    /// What the estimator distrusted about the air at this sample (a change of the air
    /// detected on the reference readings, the atmosphere uncertain after one, every
    /// reading rejected); [`Self::error_covariance_m2`] includes the atmosphere's
    /// uncertainty when there are reference senders.
    pub atmosphere: crate::estimator::AtmosphereStatus,
}

/// First fixes whose chi-square is implausible (p < 1e-6,
/// [`ultrapose_acoustics::consistency::P_VALUE_THRESHOLD`]) with no single reading to blame
/// that the tracker passes over (0.5 s at 50 Hz) before it looks for a channel to exclude
/// (one stuck at one value, or the one whose removal gives a smooth path) or, without one,
/// starts anyway with the measurement noise scaled to the disagreement
/// ([`Tracker::noise_scale`]: the disagreement is then the model's, e.g. air that differs
/// from the prior).
pub const INCONSISTENT_FIXES_SKIPPED: u32 = 25;

/// Longest gap bridged tick by tick, ticks: a longer one re-initializes like one longer than
/// [`TrackerConfig::max_gap_s`], so that the work of a gap is bounded whatever the sample
/// period (2 s at 0.1 ms would be 20000 predictions).
pub const MAX_BRIDGED_TICKS: u64 = 10_000;

/// Samples of the running mean of the static-fix residuals of the drift test (five or more
/// readings, see [`Tracker`], "Faulty channels"; 1 s at 50 Hz: a cumulative mean up to this
/// many samples, then an exponential one of this time constant).
pub const DRIFT_SAMPLES: u32 = 50;

/// Samples of the drift test's mean before it may decide.
pub const DRIFT_MIN_SAMPLES: u32 = 25;

/// The sender's move after which the rays' spatial correlations of
/// [`TrackOutput::error_covariance_m2`] are recomputed, m (a tenth of the thesis's 0.6 m
/// correlation distance).
pub const SLOW_NOISE_GEOMETRY_STEP_M: f64 = 0.05;

/// The share of the compensation's extra variance (the reference filters' error of `eta`
/// through the gains, [`crate::ekf::ChannelCompensation::extra_variance_s2`]) counted as slow
/// noise in [`TrackOutput::error_covariance_m2`]. That variance is the marginal of the
/// reference filter's turbulence states, whose errors are anticorrelated with those of its
/// `n_r` (the reference readings fix their sum, not the split), which the EKF uses too: it
/// overstates the error of the compensated prediction. 0.4 gives a mean NEES of 2-3.6 on
/// compensated simulated recordings (docs/examples/user-installation.toml seeds 11-16; the
/// thesis's TC1 layout moving and holding, seeds 0-3); 1 gives 1.0-1.8, 0 up to 11.
pub const REFERENCE_ERROR_SLOW_SHARE: f64 = 0.4;

/// Samples of the running mean of NIS per degree of freedom that estimates the slow share of
/// white-modelled noise ([`TrackOutput::error_covariance_m2`]; 10 s at 50 Hz).
pub const SLOW_NOISE_NIS_SAMPLES: u32 = 500;

/// Samples with a NIS before the running mean is used; before, all of the noise is taken as
/// slow (the cautious side).
pub const SLOW_NOISE_MIN_SAMPLES: u32 = 25;

/// Consecutive readings of an excluded channel that must agree with the estimate (within
/// the gate) before it is used again.
pub const READMIT_SAMPLES: u32 = 3;

/// A channel whose reading repeats bit for bit this many samples in a row, while the other
/// channels' readings change, is stuck (a dead receiver returns a constant): blamed for
/// inconsistent first fixes of four readings, which cannot tell the outlier otherwise.
pub const STUCK_SAMPLES: u32 = 20;

/// Predicted position STD (m, root of the trace of the position covariance) above which
/// the filter is too uncertain to tell a gross error of 25 us (a carrier slip, 8.6 mm) from
/// its own error: the readings are then screened by a static fix (five or more).
pub const UNCERTAIN_POSITION_STD_M: f64 = 1.5e-3;

/// Before a channel is excluded on the gate's evidence with five or more readings, the
/// drop-one static fix that confirms the culprit must leave every other drop-one
/// hypothesis below this p-value (clearly inconsistent).
const CONFIRM_P_VALUE: f64 = 1e-3;

/// Largest motion between two samples (m) for which a drop-one hypothesis of an
/// inconsistent start counts as smooth (a sender at 1 m/s moves 20 mm in 20 ms).
const SMOOTH_STEP_M: f64 = 0.03;

/// How a static fix of one sample's readings came out.
#[derive(Debug, Clone, Copy)]
enum Robust {
    /// All readings agree (chi-square test passed; `tested` false for exactly three).
    Consistent { fix: Fix, tested: bool },
    /// They agree with `channel` one or two counter periods later (beyond the counter's
    /// range: [`TrackerConfig::tof_wrap_s`]).
    Unwrapped {
        fix: Fix,
        channel: usize,
        tof_s: f64,
    },
    /// They agree without `channel`, the only reading whose removal makes them agree (five
    /// or more readings).
    Outlier { fix: Fix, channel: usize },
    /// They disagree, no single reading to blame (`fix` is the fix of all of them).
    Inconsistent { fix: Fix },
    /// No fix.
    Failed,
}

/// What the screening of an uncertain prediction decided ([`Tracker`], "Faulty channels").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Screen {
    /// Nothing to screen out: the readings agree, or too few to test.
    Clear,
    /// The one reading without which the others agree with each other and with the
    /// prediction.
    Outlier(usize),
    /// They disagree and no single reading is to blame: none is used.
    Ambiguous,
}

/// What the static fixes need.
struct FixContext<'a> {
    mics: &'a [Point3<f64>],
    model: TofModel,
    sigma_s: f64,
    prior: Option<Point3<f64>>,
    wrap_s: Option<f64>,
}

fn usable(t: Option<f64>) -> Option<f64> {
    t.filter(|v| v.is_finite() && *v > 0.0)
}

fn consistent(f: &Fix) -> Option<bool> {
    ChiSquareTest::new(f.chi_square, f.channels.saturating_sub(3)).map(|t| t.is_consistent())
}

impl FixContext<'_> {
    fn locate(&self, tof: &[Option<f64>], prior: Option<Point3<f64>>) -> Option<Fix> {
        locate(
            self.mics,
            tof,
            &[self.sigma_s],
            &self.model,
            prior.or(self.prior),
            &NlsOptions::default(),
        )
        .ok()
        .filter(|f| {
            f.position_m.coords.iter().all(|v| v.is_finite())
                && f.covariance_m2.iter().all(|v| v.is_finite())
        })
    }

    /// The static fix of `tof` (usable readings only), with the wrap and drop-one
    /// hypotheses when it is inconsistent. `scratch` has the length of `tof`. Does not
    /// allocate.
    fn robust(&self, tof: &[Option<f64>], scratch: &mut [Option<f64>]) -> Robust {
        let n = tof.iter().filter(|t| t.is_some()).count();
        if n < 3 {
            return Robust::Failed;
        }
        let full = self.locate(tof, None);
        if let Some(f) = full {
            match consistent(&f) {
                None => {
                    return Robust::Consistent {
                        fix: f,
                        tested: false,
                    };
                }
                Some(true) => {
                    return Robust::Consistent {
                        fix: f,
                        tested: true,
                    };
                }
                Some(false) => {}
            }
        }
        if n < 4 {
            return full.map_or(Robust::Failed, |fix| Robust::Inconsistent { fix });
        }
        // A microphone beyond the counter's range: its reading one or two periods later.
        if let Some(w) = self.wrap_s.filter(|w| *w > 0.0) {
            let mut found = None;
            let mut count = 0;
            for i in 0..tof.len() {
                let Some(t) = tof[i] else { continue };
                scratch.copy_from_slice(tof);
                for wraps in 1..=2 {
                    scratch[i] = Some(t + wraps as f64 * w);
                    if let Some(f) = self.locate(scratch, None)
                        && consistent(&f) == Some(true)
                    {
                        found = Some((f, i, t + wraps as f64 * w));
                        count += 1;
                        break;
                    }
                }
            }
            if let (1, Some((fix, channel, tof_s))) = (count, found) {
                return Robust::Unwrapped {
                    fix,
                    channel,
                    tof_s,
                };
            }
        }
        // Drop one: five or more readings tell the outlier (four: any three agree).
        if n >= 5 {
            let mut found = None;
            let mut count = 0;
            for i in 0..tof.len() {
                if tof[i].is_none() {
                    continue;
                }
                scratch.copy_from_slice(tof);
                scratch[i] = None;
                if let Some(f) = self.locate(scratch, full.map(|f| f.position_m))
                    && consistent(&f) == Some(true)
                {
                    found = Some((f, i));
                    count += 1;
                }
            }
            if let (1, Some((fix, channel))) = (count, found) {
                return Robust::Outlier { fix, channel };
            }
        }
        full.map_or(Robust::Failed, |fix| Robust::Inconsistent { fix })
    }

    /// Leave-one-out against a prior (readings that disagree with no single outlier by
    /// themselves, e.g. any four): each reading is left out in turn and the fix of the
    /// others is tested against the prior position `prior` of covariance `prior_cov` (m,
    /// m^2) as well: `T_i = chi2_i + d_i^T (P + P_i)^-1 d_i`, `chi2_i` the fix's own
    /// chi-square (`n - 4` degrees of freedom), `d_i` its distance from `prior`, `P_i` its
    /// covariance; chi-square with `n - 1` degrees of freedom. The one hypothesis that is
    /// plausible (p at least 1e-2) while every other is clearly not (below
    /// [`CONFIRM_P_VALUE`]) names the outlier: `Some((fix, channel))`; else `None`.
    /// `scratch` has the length of `tof`. Does not allocate.
    fn leave_one_out(
        &self,
        tof: &[Option<f64>],
        scratch: &mut [Option<f64>],
        prior: Point3<f64>,
        prior_cov: &Matrix3<f64>,
    ) -> Option<(Fix, usize)> {
        let n = tof.iter().filter(|t| t.is_some()).count();
        if n < 4 {
            return None;
        }
        let mut culprit = None;
        let mut plausible = 0;
        let mut clear = true;
        for i in 0..tof.len() {
            if tof[i].is_none() {
                continue;
            }
            scratch.copy_from_slice(tof);
            scratch[i] = None;
            let fix = self.locate(scratch, Some(prior));
            let p = fix.map_or(0.0, |f| {
                let d = f.position_m - prior;
                let d2 = (prior_cov + f.covariance_m2)
                    .try_inverse()
                    .map_or(f64::INFINITY, |ci| (d.transpose() * ci * d)[(0, 0)]);
                chi_square_p_value(f.chi_square + d2, n - 1)
            });
            if p >= 1e-2 {
                plausible += 1;
                culprit = fix.map(|f| (f, i));
            } else if p >= CONFIRM_P_VALUE || p.is_nan() {
                clear = false;
            }
        }
        if plausible == 1 && clear {
            culprit
        } else {
            None
        }
    }

    /// Drop two (six or more readings, after drop-one failed): the only pair of readings
    /// without which the others (four or more microphones, not coplanar) agree. `scratch`
    /// has the length of `tof`. Does not allocate.
    fn drop_two(
        &self,
        tof: &[Option<f64>],
        scratch: &mut [Option<f64>],
        prior: Option<Point3<f64>>,
    ) -> Option<(Fix, usize, usize)> {
        let n = tof.iter().filter(|t| t.is_some()).count();
        if n < 6 {
            return None;
        }
        let mut found = None;
        let mut count = 0;
        for a in 0..tof.len() {
            if tof[a].is_none() {
                continue;
            }
            for b in a + 1..tof.len() {
                if tof[b].is_none() {
                    continue;
                }
                scratch.copy_from_slice(tof);
                scratch[a] = None;
                scratch[b] = None;
                let mut pts = [Point3::origin(); 64];
                let mut k = 0;
                for (t, m) in scratch.iter().zip(self.mics) {
                    if t.is_some() && k < pts.len() {
                        pts[k] = *m;
                        k += 1;
                    }
                }
                if k < 4 || coplanar(&pts[..k]) {
                    continue;
                }
                if let Some(f) = self.locate(scratch, prior)
                    && consistent(&f) == Some(true)
                {
                    found = Some((f, a, b));
                    count += 1;
                }
            }
        }
        if count == 1 { found } else { None }
    }
}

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

    /// Before the first fix, with a pending reading of the first reference sender: its
    /// inverse sound speed, the median over three or more channels of
    /// `tof / distance - (1/2) dz n_grad` (robust to one bad reading), replaces the prior's,
    /// so that a prior atmosphere degrees off does not make the first fixes inconsistent.
    fn atmosphere_from_pending_reference(&mut self, reference_tof_s: Option<&[Option<f64>]>) {
        let m = self.n_channels();
        let Some(readings) = reference_tof_s.filter(|r| r.len() >= m) else {
            return;
        };
        if self.n_references() == 0 {
            return;
        }
        let f = &self.est.reference_filters()[0];
        let atm = f.atmosphere(&self.est.reference_states()[0]);
        let yr = f.config().reference_m;
        let mut ratios = [0.0f64; 64];
        let mut n = 0;
        for (t, mic) in readings[..m].iter().zip(&f.config().microphones) {
            let (Some(t), true) = (usable(*t), n < ratios.len()) else {
                continue;
            };
            let d = (mic - yr).norm();
            if d > 1e-6 {
                ratios[n] = t / d - 0.5 * (mic.z - yr.z) * atm.n_grad_s_per_m2;
                n += 1;
            }
        }
        if n < 3 {
            return;
        }
        let r = &mut ratios[..n];
        r.sort_unstable_by(f64::total_cmp);
        let med = if n % 2 == 1 {
            r[n / 2]
        } else {
            0.5 * (r[n / 2 - 1] + r[n / 2])
        };
        // Out of range (100-1000 m/s): not a sound speed; keep the prior.
        let _ = self.est.set_inverse_speed(med);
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

    /// Blames one channel for inconsistent first fixes of four readings: the only one stuck
    /// at one value ([`STUCK_SAMPLES`]) while the others change, else the only one whose
    /// removal gives a smooth path (the other hypotheses jumping). Updates the drop-one
    /// hypotheses with this sample's readings (`self.work`).
    fn blame(&mut self) -> Option<usize> {
        let m = self.n_channels();
        let mut stuck = None;
        let mut stuck_count = 0;
        for i in 0..m {
            if self.work[i].is_some() && self.same_run[i] >= STUCK_SAMPLES {
                stuck = Some(i);
                stuck_count += 1;
            }
        }
        let changing = (0..m)
            .filter(|&i| self.work[i].is_some() && self.same_run[i] < STUCK_SAMPLES)
            .count();
        if stuck_count == 1 && changing >= 3 {
            return stuck;
        }
        // Smoothness of the drop-one hypotheses (four readings).
        if self.work.iter().filter(|t| t.is_some()).count() != 4 {
            return None;
        }
        for i in 0..m {
            if self.work[i].is_none() {
                continue;
            }
            self.scratch.copy_from_slice(&self.work);
            self.scratch[i] = None;
            let prev = self.hyp_prev[i];
            let fix = self.fix_context(prev).locate(&self.scratch, prev);
            if let Some(pp) = prev {
                self.hyp_samples[i] += 1;
                if fix.is_some_and(|f| (f.position_m - pp).norm() < SMOOTH_STEP_M) {
                    self.hyp_smooth[i] += 1;
                }
            }
            self.hyp_prev[i] = fix.map(|f| f.position_m).or(prev);
        }
        let mut smooth = None;
        let mut n_smooth = 0;
        let mut n_rough = 0;
        let mut n_hyp = 0;
        for i in 0..m {
            let n = self.hyp_samples[i];
            if self.work[i].is_none() || n < STUCK_SAMPLES / 2 {
                continue;
            }
            n_hyp += 1;
            let s = self.hyp_smooth[i];
            if 5 * s >= 4 * n {
                smooth = Some(i);
                n_smooth += 1;
            } else if 2 * s < n {
                n_rough += 1;
            }
        }
        (n_smooth == 1 && n_rough + 1 == n_hyp)
            .then_some(smooth)
            .flatten()
    }

    fn reset_blame(&mut self) {
        self.full_prev = None;
        self.full_steps = 0;
        self.full_smooth = 0;
        self.hyp_prev.iter_mut().for_each(|h| *h = None);
        self.hyp_samples.iter_mut().for_each(|h| *h = 0);
        self.hyp_smooth.iter_mut().for_each(|h| *h = 0);
    }

    /// Rebuilds the estimator with the EKF's measurement noise scaled by `scale` (only
    /// before its first step; keeps the reference phase and the inverse sound speed).
    fn scale_noise(&mut self, scale: f64) -> Result<()> {
        if self.est.ekf_state().stats().steps != 0 || !(scale.is_finite() && scale > 1.0) {
            return Ok(());
        }
        let period = u64::from(self.est.reference_period_ticks());
        let phase = (0..period)
            .find(|&p| self.est.reference_due(p))
            .unwrap_or(0);
        let n_r = self.atmosphere().n_r_s_per_m;
        let mut ec = self.config.estimator.clone();
        ec.ekf.max_consecutive_rejections = u32::MAX;
        ec.ekf.noise = ec.ekf.noise.scaled(scale)?;
        let mut est = UltrasoundEstimator::new(ec)?;
        est.set_reference_phase(phase);
        let fresh = est.reference_filters()[0].atmosphere(&est.reference_states()[0]);
        if fresh.n_r_s_per_m != n_r {
            let _ = est.set_inverse_speed(n_r);
        }
        self.est = est;
        self.noise_scale = scale;
        Ok(())
    }

    /// The first fix (see [`Tracker`]): `Ok(Ok(()))` when the EKF's state is set (and
    /// `self.work` holds the readings to update with), else the reason.
    fn try_initialize(
        &mut self,
        nominal_m: Option<Point3<f64>>,
        reference_tof_s: Option<&[Option<f64>]>,
    ) -> Result<std::result::Result<(), InitFailure>> {
        if self.est.ekf_state().stats().steps == 0 {
            self.atmosphere_from_pending_reference(reference_tof_s);
        }
        let n = self.work.iter().filter(|t| t.is_some()).count();
        if n < 3 {
            return Ok(Err(InitFailure::TooFewReadings { readings: n as u32 }));
        }
        // Three readings cannot be tested: no start from them while four or more have just
        // disagreed (one of the three may be the culprit).
        if n == 3 && self.inconsistent_fixes > 0 && self.n_channels() > 3 {
            return Ok(Err(InitFailure::Untestable));
        }
        // The robot's nominal position is within millimetres of the sender: the best prior
        // to choose between mirror fixes (three microphones).
        let mut scratch = std::mem::take(&mut self.scratch);
        let robust = self.fix_context(nominal_m).robust(&self.work, &mut scratch);
        self.scratch = scratch;
        let fix = match robust {
            Robust::Consistent { fix, .. } => fix,
            Robust::Unwrapped {
                fix,
                channel,
                tof_s,
            } => {
                self.work[channel] = Some(tof_s);
                fix
            }
            Robust::Outlier { fix, channel } => {
                self.exclude(channel);
                fix
            }
            Robust::Inconsistent { .. } | Robust::Failed => {
                // A fix whose readings disagree (a gross outlier among four) would start the
                // filter centimetres off and make it gate the good readings that follow.
                let failure = match robust {
                    Robust::Inconsistent { fix } => {
                        let dof = fix.channels.saturating_sub(3).max(1);
                        // The latest ones (a ring).
                        let i = self.inconsistent_chi2_count % self.inconsistent_chi2.len();
                        self.inconsistent_chi2[i] = fix.chi_square / dof as f64;
                        self.inconsistent_chi2_count += 1;
                        InitFailure::Inconsistent {
                            chi_square: fix.chi_square,
                            dof: dof as u32,
                        }
                    }
                    _ => InitFailure::FixFailed,
                };
                if let Robust::Inconsistent { fix } = robust {
                    if let Some(prev) = self.full_prev {
                        self.full_steps += 1;
                        if (fix.position_m - prev).norm() < SMOOTH_STEP_M {
                            self.full_smooth += 1;
                        }
                    }
                    self.full_prev = Some(fix.position_m);
                }
                // The robot's nominal position (within its kinematic error of the sender)
                // tells which reading lies: the one leave-one-out fix near it.
                if let (Robust::Inconsistent { .. }, Some(y_n)) = (robust, nominal_m) {
                    let cov = Matrix3::identity() * self.config.nominal_prior_std_m.powi(2);
                    let mut scratch = std::mem::take(&mut self.scratch);
                    let one = self.fix_context(nominal_m).leave_one_out(
                        &self.work,
                        &mut scratch,
                        y_n,
                        &cov,
                    );
                    self.scratch = scratch;
                    if let Some((f, c)) = one {
                        self.exclude(c);
                        self.work[c] = None;
                        return self.finish_initialize(&f, nominal_m);
                    }
                }
                // Six or more readings: two outliers (e.g. two dead receivers) are told apart
                // by dropping pairs.
                if let Robust::Inconsistent { fix } = robust
                    && n >= 6
                {
                    let mut scratch = std::mem::take(&mut self.scratch);
                    let two = self.fix_context(nominal_m).drop_two(
                        &self.work,
                        &mut scratch,
                        Some(fix.position_m),
                    );
                    self.scratch = scratch;
                    if let Some((f, a, b)) = two {
                        self.exclude(a);
                        self.exclude(b);
                        self.work[a] = None;
                        self.work[b] = None;
                        return self.finish_initialize(&f, nominal_m);
                    }
                }
                let blamed = if n >= 4 { self.blame() } else { None };
                self.inconsistent_fixes += u32::from(n >= 4);
                if self.inconsistent_fixes < INCONSISTENT_FIXES_SKIPPED {
                    return Ok(Err(failure));
                }
                if let Some(b) = blamed {
                    self.exclude(b);
                    self.work[b] = None;
                    let ctx = self.fix_context(nominal_m);
                    let Some(f) = ctx.locate(&self.work, None) else {
                        return Ok(Err(InitFailure::FixFailed));
                    };
                    f
                } else if let Robust::Inconsistent { fix } = robust
                    && 5 * self.full_smooth >= 4 * self.full_steps
                {
                    // The disagreement persists, no channel is to blame, and the fixes make
                    // a smooth path (faults make them jump): the model's (the air differs
                    // from the prior, which a reference filter learns only once it runs).
                    // Start with the noise scaled to it.
                    let k = self
                        .inconsistent_chi2_count
                        .clamp(1, self.inconsistent_chi2.len());
                    let r = &mut self.inconsistent_chi2[..k];
                    r.sort_unstable_by(f64::total_cmp);
                    let med = r[k / 2];
                    self.scale_noise(med.max(1.0).sqrt())?;
                    self.inconsistent_start = true;
                    fix
                } else {
                    return Ok(Err(failure));
                }
            }
        };
        self.finish_initialize(&fix, nominal_m)
    }

    /// Sets the state from the first fix (`self.work`: its readings).
    fn finish_initialize(
        &mut self,
        fix: &Fix,
        nominal_m: Option<Point3<f64>>,
    ) -> Result<std::result::Result<(), InitFailure>> {
        if !self.set_from_fix(fix, nominal_m)? {
            return Ok(Err(InitFailure::FixFailed));
        }
        self.nominal = Some(fix.position_m);
        self.mirror_plane = self.mirror_plane_of(&self.work, nominal_m);
        self.reset_blame();
        Ok(Ok(()))
    }

    fn exclude(&mut self, channel: usize) {
        self.excluded[channel] = true;
        self.drift_excluded[channel] = false;
        self.readmit_sum[channel] = 0.0;
        self.agree_run[channel] = 0;
        self.gated_run[channel] = 0;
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
        if !self.config.virtual_reference && out.atmosphere.flagged() {
            out.error_covariance_m2 += self
                .est
                .atmosphere_position_covariance_m2(&out.position_m, used);
        }
        if self.inconsistent_start {
            out.error_covariance_m2 += self.start_ambiguity_m2(input.tof_s, out.position_m);
        }
        out.slow_noise_fraction = f;
        out.degraded_observability = accepted < 3;
        out.unverified = accepted <= 3 && self.excluded.iter().any(|e| *e);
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
            let slow = mi * nm * mi;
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

    /// The ambiguity of an inconsistent start ([`TrackOutput::inconsistent_start`]), m^2,
    /// added to [`TrackOutput::error_covariance_m2`]: the readings disagree and nothing told
    /// which one lies, so the truth is near one of the candidate static fixes of the present
    /// readings (`tof_s`, usable and not excluded, four or more): the fix of all of them (the
    /// model is off, e.g. the air) or one of the leave-one-out fixes (one reading is off by
    /// an echo or a carrier slip). With `d_c` each candidate's distance from the estimate `y`
    /// (m) and `P_c` the largest of their covariances (at the unscaled fix noise
    /// [`TrackerConfig::fix_tof_std_s`]):
    ///
    /// `A = sum_c d_c d_c^T + P_c`,
    ///
    /// so that each candidate is within one standard deviation of `A` (`d_c^T A^-1 d_c < 1`).
    /// The EKF's covariance, with the noise scaled to the disagreement, averages the bias of
    /// a wrong reading as if it were white noise and covers a candidate only while the
    /// candidates agree. With fewer than four readings the last `A` is kept; once the
    /// readings agree the candidates meet at the estimate and `A` shrinks to the fix's
    /// covariance. Does not allocate.
    fn start_ambiguity_m2(&mut self, tof_s: &[Option<f64>], y: Point3<f64>) -> Matrix3<f64> {
        let m = self.n_channels();
        let mut work = std::mem::take(&mut self.ambiguity_work);
        let mut scratch = std::mem::take(&mut self.scratch);
        for i in 0..m {
            work[i] = usable(tof_s[i]).filter(|_| !self.excluded[i]);
        }
        if work.iter().filter(|t| t.is_some()).count() >= 4 {
            let mut ctx = self.fix_context(Some(y));
            ctx.sigma_s = self.config.fix_tof_std_s;
            let mut spread = Matrix3::zeros();
            let mut widest = Matrix3::zeros();
            let mut candidates = 0;
            let mut add = |f: Fix| {
                let d = f.position_m - y;
                spread += d * d.transpose();
                if f.covariance_m2.trace() > widest.trace() {
                    widest = f.covariance_m2;
                }
                candidates += 1;
            };
            if let Some(f) = ctx.locate(&work, Some(y)) {
                add(f);
            }
            for i in 0..m {
                if work[i].is_none() {
                    continue;
                }
                scratch.copy_from_slice(&work);
                scratch[i] = None;
                if let Some(f) = ctx.locate(&scratch, Some(y)) {
                    add(f);
                }
            }
            let a = spread + widest;
            if candidates > 0 && a.iter().all(|v| v.is_finite()) {
                self.ambiguity_last = (a + a.transpose()) * 0.5;
            }
        }
        self.ambiguity_work = work;
        self.scratch = scratch;
        self.ambiguity_last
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

    /// The drift test (five or more readings): a receiver whose readings drift slowly (a
    /// few us/s) is followed by the filter, which then gates the healthy channels, before
    /// its own innovations leave the gate. While no reading is gated, each sample's readings
    /// (not excluded) are fitted by one Gauss-Newton step from the estimate, weighted by the
    /// variance `v_i = R_i / n + c_i^2` of a mean over `n` samples (`c_i^2` the slow noise of
    /// [`TrackOutput::error_covariance_m2`], which does not average out); the residuals are
    /// averaged over [`DRIFT_SAMPLES`] (reset when the set of channels changes). With the
    /// mean residual `r`, `T = sum r_i^2 / v_i` is chi-square with `k - 3` degrees of
    /// freedom, and `T_i = T - r_i^2 / (v_i (1 - h_ii))` (`h_ii` the leverage) is what is
    /// left without a bias on channel `i` (`k - 4`). When `T` is implausible (p below
    /// [`P_VALUE_THRESHOLD`]), exactly one `T_i` is plausible (p at least 1e-2) and every
    /// other below [`CONFIRM_P_VALUE`], channel `i` is excluded and the filter re-fixed
    /// without it if far. Returns the readings of the re-fix, if any. Does not allocate.
    fn drift_test(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
        gated: u64,
    ) -> Result<Option<u32>> {
        let m = self.n_channels();
        // A gated reading is far off: the gate's decision (decide_persistent) handles it, and
        // the linear fit below would not (its error is not linear in so large a bias).
        if gated != 0 {
            self.drift_n = 0;
            return Ok(None);
        }
        let mut set = 0u64;
        if m <= 64 {
            for i in 0..m {
                if usable(input.tof_s[i]).is_some() && !self.excluded[i] {
                    set |= 1 << i;
                }
            }
        }
        let k = set.count_ones();
        if k < 5 {
            self.drift_n = 0;
            return Ok(None);
        }
        if set != self.drift_set {
            self.drift_set = set;
            self.drift_n = 0;
        }
        let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        let atm = self.atmosphere();
        let comp = self.est.is_compensated().then(|| self.est.compensation());
        let n_next = self.drift_n.saturating_add(1);
        let n_eff = if n_next <= DRIFT_SAMPLES {
            f64::from(n_next)
        } else {
            let a = 1.0 / f64::from(DRIFT_SAMPLES);
            (2.0 - a) / a
        };
        let mut info = Matrix3::zeros();
        let mut rhs = Vector3::zeros();
        for i in 0..m {
            if set & (1 << i) == 0 {
                continue;
            }
            let mic = self.est.ekf().config().microphones[i];
            let (corr, ratio, extra) = comp.map_or((0.0, 1.0, 0.0), |c| {
                (
                    c[i].correction_s,
                    c[i].turbulence_ratio,
                    c[i].extra_variance_s2.max(0.0),
                )
            });
            let d = (mic - y).norm();
            let r = self.est.ekf().config().noise.variance_s2(d, ratio, extra);
            let v = r / n_eff + self.slow_variance_s2(d, ratio, extra);
            let z = usable(input.tof_s[i]).unwrap_or(0.0) - corr;
            let nu = z - inverse_velocity_tof(&atm, &y, &mic);
            if !(v.is_finite() && v > 0.0 && nu.is_finite()) {
                self.drift_n = 0;
                return Ok(None);
            }
            let g = inverse_velocity_tof_gradient(&atm, &y, &mic);
            info += g * g.transpose() / v;
            rhs += g * (nu / v);
            self.drift_nu[i] = nu;
            self.drift_v[i] = v;
        }
        let Some(cov) = info.try_inverse() else {
            self.drift_n = 0;
            return Ok(None);
        };
        let delta = cov * rhs;
        let a = 1.0 / f64::from(n_next.min(DRIFT_SAMPLES));
        for i in 0..m {
            if set & (1 << i) == 0 {
                continue;
            }
            let mic = self.est.ekf().config().microphones[i];
            let g = inverse_velocity_tof_gradient(&atm, &y, &mic);
            let res = self.drift_nu[i] - g.dot(&delta);
            self.drift_mean[i] = if self.drift_n == 0 {
                res
            } else {
                self.drift_mean[i] + a * (res - self.drift_mean[i])
            };
        }
        self.drift_n = n_next;
        if self.drift_n < DRIFT_MIN_SAMPLES {
            return Ok(None);
        }
        let mut t = 0.0;
        for i in 0..m {
            if set & (1 << i) != 0 {
                t += self.drift_mean[i] * self.drift_mean[i] / self.drift_v[i];
            }
        }
        let dof = k as usize - 3;
        let p_all = chi_square_p_value(t, dof);
        if p_all.is_nan() || p_all >= P_VALUE_THRESHOLD {
            return Ok(None);
        }
        let mut culprit = None;
        let mut plausible = 0;
        let mut clear = true;
        for i in 0..m {
            if set & (1 << i) == 0 {
                continue;
            }
            let mic = self.est.ekf().config().microphones[i];
            let g = inverse_velocity_tof_gradient(&atm, &y, &mic);
            let h = (g.transpose() * cov * g)[(0, 0)] / self.drift_v[i];
            if h >= 1.0 - 1e-9 {
                continue;
            }
            let ti = t - self.drift_mean[i] * self.drift_mean[i] / (self.drift_v[i] * (1.0 - h));
            let p = chi_square_p_value(ti.max(0.0), dof - 1);
            if p >= 1e-2 {
                plausible += 1;
                culprit = Some(i);
            } else if p >= CONFIRM_P_VALUE {
                clear = false;
            }
        }
        let (Some(c), 1, true) = (culprit, plausible, clear) else {
            return Ok(None);
        };
        self.exclude(c);
        self.drift_excluded[c] = true;
        self.drift_n = 0;
        // Re-fix without it if the filter, which followed it, is far from the others' fix.
        for j in 0..m {
            self.work[j] = usable(input.tof_s[j]).filter(|_| !self.excluded[j]);
        }
        let fix = self.fix_context(Some(y)).locate(&self.work, Some(y));
        if let Some(f) = fix
            && consistent(&f) != Some(false)
            && self.far_from_estimate(&f, y)
            && self.set_from_fix(&f, input.nominal_m)?
        {
            self.mirror_plane = None;
            self.gated_run.iter_mut().for_each(|g| *g = 0);
            return Ok(Some(f.channels as u32));
        }
        Ok(None)
    }

    fn excluded_mask(&self) -> u64 {
        self.excluded
            .iter()
            .enumerate()
            .filter(|(i, e)| **e && *i < 64)
            .fold(0, |m, (i, _)| m | 1 << i)
    }

    /// A sample with a gated reading: if all present readings (not excluded) agree with each
    /// other and their fix is far from the estimate, re-fixes there. Returns the readings of the fix if it did.
    fn refix_if_disagreeing(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
    ) -> Result<Option<u32>> {
        let m = self.n_channels();
        for i in 0..m {
            self.work[i] = usable(input.tof_s[i]).filter(|_| !self.excluded[i]);
        }
        if self.work.iter().filter(|t| t.is_some()).count() < 4 {
            return Ok(None);
        }
        let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        let mut scratch = std::mem::take(&mut self.scratch);
        let r = self.fix_context(Some(y)).robust(&self.work, &mut scratch);
        self.scratch = scratch;
        let fix = match r {
            Robust::Consistent { fix, tested: true } => fix,
            Robust::Outlier { fix, .. } => fix,
            _ => return Ok(None),
        };
        if !self.far_from_estimate(&fix, y) || !self.set_from_fix(&fix, input.nominal_m)? {
            return Ok(None);
        }
        self.mirror_plane = None;
        Ok(Some(fix.channels as u32))
    }

    /// Screens the readings (`self.work`, four or more) of a sample while the prediction is
    /// too uncertain to gate them ([`UNCERTAIN_POSITION_STD_M`]): `pred` the predicted
    /// position, `pred_cov` its covariance (m, m^2).
    ///
    /// The static fix of all of them agreeing (chi-square test): nothing to screen. Five or
    /// more with one outlier (drop-one, [`FixContext::robust`]): that reading. Otherwise the
    /// leave-one-out fixes tested against the prediction ([`FixContext::leave_one_out`])
    /// name it, or the sample is ambiguous (a prediction decimetres wide cannot tell which
    /// of four readings lies). Does not allocate.
    fn screen_uncertain(&mut self, pred: Point3<f64>, pred_cov: &Matrix3<f64>) -> Screen {
        let m = self.n_channels();
        let n = self.work.iter().filter(|t| t.is_some()).count();
        if n < 4 || m > 64 {
            return Screen::Clear;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        let ctx = self.fix_context(Some(pred));
        let decision = match ctx.robust(&self.work, &mut scratch) {
            Robust::Consistent { .. } | Robust::Unwrapped { .. } | Robust::Failed => Screen::Clear,
            Robust::Outlier { channel, .. } => Screen::Outlier(channel),
            Robust::Inconsistent { .. } => ctx
                .leave_one_out(&self.work, &mut scratch, pred, pred_cov)
                .map_or(Screen::Ambiguous, |(_, c)| Screen::Outlier(c)),
        };
        self.scratch = scratch;
        decision
    }

    /// Whether a static fix is far from the estimate `y` (beyond their covariances).
    fn far_from_estimate(&self, fix: &Fix, y: Point3<f64>) -> bool {
        let p = self.est.ekf_state().covariance().fixed_view::<3, 3>(0, 0) + fix.covariance_m2;
        let e = fix.position_m - y;
        let d2 = p
            .try_inverse()
            .map_or(f64::INFINITY, |pi| (e.transpose() * pi * e)[(0, 0)]);
        ChiSquareTest::new(d2, 3).is_none_or(|t| !t.is_consistent())
    }

    /// Before channels gated `decide_after` times in a row are excluded on the gate's
    /// evidence (the filter may have followed a slowly drifting channel and gate the healthy
    /// ones), five or more present readings are checked by drop-one static fixes:
    ///
    /// - one reading is the outlier (the others agree without it, chi-square test, and
    ///   clearly disagree without any other, [`CONFIRM_P_VALUE`]): that channel is excluded
    ///   instead, the gated channels stay in, and the filter is re-fixed on the consistent
    ///   readings if it is far from them;
    /// - all readings agree with each other: the filter is off, not the gated channels: it
    ///   is re-fixed from them;
    /// - the others disagree without each gated channel while they agree without another
    ///   (still ambiguous, e.g. a drift too small yet): no gated channel is excluded; the
    ///   decision waits for more evidence.
    ///
    /// `None`: the gate decides; `Some(refixed)`: decided here (`refixed`: the readings of
    /// the re-fix, if any).
    fn confirm_culprit(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
    ) -> Result<Option<Option<u32>>> {
        let m = self.n_channels();
        for j in 0..m {
            self.work[j] = usable(input.tof_s[j]).filter(|_| !self.excluded[j]);
        }
        if m > 64 || self.work.iter().filter(|t| t.is_some()).count() < 5 {
            return Ok(None);
        }
        let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        let mut scratch = std::mem::take(&mut self.scratch);
        let ctx = self.fix_context(Some(y));
        let full = ctx
            .locate(&self.work, Some(y))
            .filter(|f| consistent(f) == Some(true));
        // p-value of the others' fix without each reading (0: no reading, no fix).
        let mut p_without = [0.0f64; 64];
        let mut best: Option<(Fix, usize)> = None;
        if full.is_none() {
            for i in 0..m {
                if self.work[i].is_none() {
                    continue;
                }
                scratch.copy_from_slice(&self.work);
                scratch[i] = None;
                let Some(f) = ctx.locate(&scratch, Some(y)) else {
                    continue;
                };
                let p = chi_square_p_value(f.chi_square, f.channels.saturating_sub(3));
                if !p.is_finite() {
                    continue;
                }
                p_without[i] = p;
                if best.is_none_or(|(_, b)| p > p_without[b]) {
                    best = Some((f, i));
                }
            }
        }
        self.scratch = scratch;
        if let Some(f) = full {
            if !self.set_from_fix(&f, input.nominal_m)? {
                return Ok(None);
            }
            self.mirror_plane = None;
            self.gated_run.iter_mut().for_each(|g| *g = 0);
            return Ok(Some(Some(f.channels as u32)));
        }
        let Some((fix, channel)) = best.filter(|(_, b)| p_without[*b] >= P_VALUE_THRESHOLD) else {
            return Ok(None);
        };
        let conclusive = (0..m).all(|j| j == channel || p_without[j] < CONFIRM_P_VALUE);
        let due_mask = (0..m)
            .filter(|&j| self.gated_run[j] >= self.decide_after && !self.excluded[j])
            .fold(0u64, |mk, j| mk | 1 << j);
        let due = |j: usize| due_mask & (1 << j) != 0;
        if !conclusive {
            // Refuted: the others disagree without every gated channel.
            let refuted = (0..m).all(|j| !due(j) || p_without[j] < P_VALUE_THRESHOLD);
            if !refuted {
                return Ok(None);
            }
            for j in 0..m {
                if due(j) {
                    self.gated_run[j] = 0;
                }
            }
            return Ok(Some(None));
        }
        self.exclude(channel);
        for j in 0..m {
            if due(j) {
                self.gated_run[j] = 0;
            }
        }
        if self.far_from_estimate(&fix, y) && self.set_from_fix(&fix, input.nominal_m)? {
            self.mirror_plane = None;
            self.gated_run.iter_mut().for_each(|g| *g = 0);
            return Ok(Some(Some(fix.channels as u32)));
        }
        Ok(Some(None))
    }

    /// Channels gated `decide_after` times in a row: excluded when three or more others
    /// updated the filter, else the filter is re-fixed from the present readings if four or
    /// more of them agree (a fix they test), and the channel excluded if not. Returns the
    /// readings of the fix if it re-fixed.
    fn decide_persistent(
        &mut self,
        input: &TrackerInput<'_>,
        nominal: Point3<f64>,
        accepted: u32,
    ) -> Result<Option<u32>> {
        let m = self.n_channels();
        let due = (0..m).any(|i| self.gated_run[i] >= self.decide_after && !self.excluded[i]);
        if due
            && accepted >= 3
            && let Some(refixed) = self.confirm_culprit(input, nominal)?
        {
            return Ok(refixed);
        }
        let mut refixed = None;
        for i in 0..m {
            if self.gated_run[i] < self.decide_after || self.excluded[i] {
                continue;
            }
            if accepted >= 3 {
                self.exclude(i);
                continue;
            }
            // The others cannot check it: trust the readings, not the filter.
            for j in 0..m {
                self.work[j] = usable(input.tof_s[j]).filter(|_| !self.excluded[j]);
            }
            let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
            let mut scratch = std::mem::take(&mut self.scratch);
            let r = self.fix_context(Some(y)).robust(&self.work, &mut scratch);
            self.scratch = scratch;
            // Only a fix its readings test (four or more that agree): three readings always
            // agree, and the three present include the channel the gate has been rejecting,
            // which may be the faulty one (an echo while others are blocked): a re-fix from
            // them would state a fix's small covariance for a position decimetres off.
            let fix = match r {
                Robust::Consistent { fix, tested: true } | Robust::Unwrapped { fix, .. } => {
                    Some(fix)
                }
                Robust::Consistent { tested: false, .. } => None,
                Robust::Outlier { fix, channel } => {
                    self.exclude(channel);
                    Some(fix)
                }
                Robust::Inconsistent { .. } | Robust::Failed => None,
            };
            match fix {
                Some(f) if self.set_from_fix(&f, input.nominal_m)? => {
                    refixed = Some(f.channels as u32);
                    self.gated_run.iter_mut().for_each(|g| *g = 0);
                    break;
                }
                // Excluded only while three or more channels stay in: when the others cannot
                // check it either, every channel gated in turn (e.g. the air changed while
                // the reference sender was lost) would end with none left, and nothing to
                // readmit them by. Still gated, the filter predicts, its covariance grows
                // and the gate widens with it.
                _ if (0..m).filter(|&j| j != i && !self.excluded[j]).count() >= 3 => {
                    self.exclude(i)
                }
                _ => {}
            }
        }
        Ok(refixed)
    }

    /// Excluded channels with a reading: counts the consecutive readings that agree with
    /// the estimate (within the gate); [`READMIT_SAMPLES`] of them end the exclusion. Only an
    /// estimate that can check them counts: three or more readings (`accepted`) updated it
    /// and its position STD is below [`UNCERTAIN_POSITION_STD_M`] (a gate decimetres wide,
    /// while other channels are blocked, would readmit an echo that is still there); else
    /// the static fix of four or more present readings that agree readmits their channels.
    fn check_excluded(&mut self, input: &TrackerInput<'_>, nominal: Point3<f64>, accepted: u32) {
        if !self.excluded.iter().any(|e| *e) {
            return;
        }
        let pp = self
            .est
            .ekf_state()
            .covariance()
            .fixed_view::<3, 3>(0, 0)
            .trace();
        if accepted < 3 || pp > UNCERTAIN_POSITION_STD_M * UNCERTAIN_POSITION_STD_M {
            // The estimate cannot check them, the readings can: four or more present
            // readings (excluded ones too) that agree with each other readmit their
            // channels (not one the drift test excluded, whose drift may still be small).
            let m = self.n_channels();
            let mut readings = std::mem::take(&mut self.readmit_work);
            for (i, r) in readings.iter_mut().enumerate().take(m) {
                *r = usable(input.tof_s[i])
                    .filter(|_| !self.drift_excluded[i] && self.same_run[i] < STUCK_SAMPLES);
            }
            if (0..m).any(|i| self.excluded[i] && readings[i].is_some())
                && readings.iter().filter(|t| t.is_some()).count() >= 4
            {
                let y = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
                let mut scratch = std::mem::take(&mut self.scratch);
                let r = self.fix_context(Some(y)).robust(&readings, &mut scratch);
                self.scratch = scratch;
                if let Robust::Consistent { tested: true, .. } = r {
                    for (i, r) in readings.iter().enumerate().take(m) {
                        if self.excluded[i] && r.is_some() {
                            self.excluded[i] = false;
                            self.agree_run[i] = 0;
                            self.readmit_sum[i] = 0.0;
                            self.gated_run[i] = 0;
                        }
                    }
                }
            }
            self.readmit_work = readings;
            return;
        }
        let atm = self.atmosphere();
        let y0 = nominal + self.est.ekf_state().x().fixed_rows::<3>(0);
        // The slow variance of each excluded channel (for the drift test's readmission).
        let mut slow = [0.0f64; 64];
        for (i, sv) in slow.iter_mut().enumerate().take(self.n_channels().min(64)) {
            if self.excluded[i] && self.drift_excluded[i] {
                let d = (self.est.ekf().config().microphones[i] - y0).norm();
                *sv = self.slow_variance_s2(d, 1.0, 0.0);
            }
        }
        let st = self.est.ekf_state();
        let y = nominal + st.x().fixed_rows::<3>(0);
        let pp = st.covariance().fixed_view::<3, 3>(0, 0).into_owned();
        let ekf = self.est.ekf().config();
        let gate = ekf.gate_sigma;
        for (i, mic) in ekf.microphones.iter().enumerate() {
            if !self.excluded[i] {
                continue;
            }
            let Some(z) = usable(input.tof_s[i]) else {
                continue;
            };
            let nu = z - inverse_velocity_tof(&atm, &y, mic);
            let g = inverse_velocity_tof_gradient(&atm, &y, mic);
            let s = (g.transpose() * pp * g)[(0, 0)]
                + ekf.noise.variance_s2((mic - y).norm(), 1.0, 0.0);
            // A reading still repeating bit for bit (a stuck receiver) agrees only by chance,
            // when the sender passes its value: not a sign of recovery.
            if nu * nu <= gate * gate * s && self.same_run[i] < STUCK_SAMPLES {
                self.agree_run[i] += 1;
                self.readmit_sum[i] += nu;
                // A channel the drift test excluded agrees within the gate while its drift
                // is small: it must agree over DRIFT_SAMPLES readings, and on average.
                let n = f64::from(self.agree_run[i]);
                let readmit = if self.drift_excluded[i] {
                    let mean = self.readmit_sum[i] / n;
                    let d = (mic - y).norm();
                    let var = s / n + slow[i];
                    self.agree_run[i] >= DRIFT_SAMPLES && mean * mean <= 9.0 * var && d > 0.0
                } else {
                    self.agree_run[i] >= READMIT_SAMPLES
                };
                if readmit {
                    self.excluded[i] = false;
                    self.drift_excluded[i] = false;
                    self.agree_run[i] = 0;
                    self.readmit_sum[i] = 0.0;
                    self.gated_run[i] = 0;
                }
            } else {
                self.agree_run[i] = 0;
                self.readmit_sum[i] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::thesis_estimator_config;
    use ultrapose_turbulence::realize::NoiseSet;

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
