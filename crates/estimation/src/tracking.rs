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
//! gate), which were missing, whether fewer than three channels were used (degraded
//! observability: the position is then partly a prediction), re-acquisitions, and how old
//! the last reference-sender reading is. [`Tracker::predicted_tof_s`] gives the predicted
//! TOF per channel, the prior for carrier-slip recovery of counter readings (Sec. 4.3.3).

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, sound_speed_from_temperature};
use ultrapose_acoustics::consistency::ChiSquareTest;
use ultrapose_acoustics::multilateration::{NlsOptions, TofModel, locate};
use ultrapose_acoustics::tof::inverse_velocity_tof;

use ultrapose_turbulence::space::SpaceKernel;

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
/// - On a re-acquisition (a channel accepted after `max_consecutive_rejections` gate
///   rejections) the EKF adds `EkfConfig.initial_position_std_m`^2 to each position
///   variance: that setting is the re-acquisition inflation (10 mm by default, also with
///   [`Self::for_installation`]). `EkfConfig.initial_velocity_std_m_per_s` is not used by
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
    /// larger); wins over `EkfConfig.initial_position_std_m`, which is the re-acquisition
    /// inflation (see [`TrackerConfig`]).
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
}

impl TrackerConfig {
    /// Defaults around `estimator`: 0.1 us fix noise, no guess, 1 mm and 0.1 m/s initial
    /// STDs, gaps of up to 2 s bridged.
    pub fn new(estimator: EstimatorConfig) -> Self {
        Self {
            estimator,
            fix_tof_std_s: 1e-7,
            initial_guess_m: None,
            min_initial_position_std_m: 1e-3,
            initial_velocity_std_m_per_s: 0.1,
            max_gap_s: 2.0,
            virtual_reference: false,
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
    ///   1 m (exponential spatial kernel, 0.6 m, for the reference filters' turbulence); no
    ///   acoustic delay (`T_D` = 0: without a robot the nominal is constant, and the CLI's
    ///   joints are sampled with the pulses); a gated channel accepted again after
    ///   `max(3, round(0.5 s / Ts))` consecutive rejections; 2 samples of history;
    ///   `EkfConfig`'s initial STDs (10 mm, 1 mm/s; see [`TrackerConfig`] for which win);
    /// - one reference filter per reference sender ([`ReferenceFilterConfig::thesis`] with
    ///   the tick period `Ts`, the period `max(1, round(reference_period_s / Ts))` ticks, the
    ///   prior `atmosphere` and `n_r_pseudo_noise`). Without reference senders: one virtual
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
        // filter's turbulence model gets the same strength at 1 m.
        let kernel = SpaceKernel::exponential(0.6).map_err(turb("TOF noise kernel"))?;
        let noise = ChannelNoise::new(kernel, setup.tof_std_s, 0.0, 0.0)?;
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
            let mut rc = ReferenceFilterConfig::thesis(p, mics.clone(), noise)?;
            rc.tick_period_s = ts;
            rc.period_ticks = period_ticks;
            rc.prior = setup.atmosphere;
            rc.n_r_pseudo_noise = setup.n_r_pseudo_noise;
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
        tc.fix_tof_std_s = setup.tof_std_s;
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
    /// Covariance of the position, m^2.
    pub position_covariance_m2: Matrix3<f64>,
    /// Channels whose reading updated the filter.
    pub accepted: u32,
    /// Normalized innovation squared of this sample: the sum of `nu_i^2 / S_i` over the
    /// readings that updated the filter ([`crate::EkfOutput::nis`]; each innovation taken
    /// against the state updated by the channels before it, so the terms are independent).
    /// For a consistent filter it is chi-square distributed with [`Self::nis_dof`] degrees
    /// of freedom (mean `nis_dof`; e.g. above 13.3 for 4 degrees of freedom in 1 % of the
    /// samples): a running mean well above `nis_dof` means the TOF STD or `q_a` is too small
    /// (or the noise is correlated, which the white model ignores), well below that they are
    /// generous.
    /// Gated readings are not in it; after a re-acquisition its term uses the re-opened
    /// covariance. 0 while [`TrackStatus::Initializing`] and at [`TrackStatus::Initialized`]:
    /// there the EKF updates with the readings the fix came from, so the innovations are not
    /// independent of the state and their NIS would be biased low (not chi-square).
    pub nis: f64,
    /// Degrees of freedom of [`Self::nis`]: the readings that updated the filter (equal to
    /// [`Self::accepted`] while [`TrackStatus::Tracking`]); 0 while
    /// [`TrackStatus::Initializing`] and at [`TrackStatus::Initialized`] (no NIS there).
    pub nis_dof: u32,
    /// Bit `i` set: channel `i` had a reading that the gate rejected.
    pub gated_mask: u64,
    /// Bit `i` set: channel `i` had no reading, or a non-finite one (NaN, infinite), which
    /// the EKF drops.
    pub missing_mask: u64,
    /// Fewer than three channels updated the filter at this sample.
    pub degraded_observability: bool,
    /// A channel was re-acquired (accepted after a run of rejections, covariance re-opened).
    pub reacquired: bool,
    /// The tracker re-initialized at this sample after a gap longer than `max_gap_s`.
    pub reinitialized: bool,
    /// Ticks predicted without a sample before this one.
    pub bridged_ticks: u64,
    /// Ticks since a reference reading was last used (`None`: never).
    pub reference_age_ticks: Option<u64>,
}

/// First fixes whose chi-square is implausible (p < 1e-6,
/// [`ultrapose_acoustics::consistency::P_VALUE_THRESHOLD`]) that the tracker passes over
/// before it starts from one anyway (0.5 s at 50 Hz).
pub const INCONSISTENT_FIXES_SKIPPED: u32 = 25;

/// The tracker: estimators, timing and initialization.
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
    /// The latest unused reading of each reference sender (reference-major, preallocated).
    reference_tof: Vec<Option<f64>>,
    /// `reference_tof` holds a reading not yet consumed.
    reference_fresh: bool,
}

impl Tracker {
    /// Builds the estimators.
    ///
    /// # Errors
    /// As [`UltrasoundEstimator::new`]; out-of-range tracker parameters.
    pub fn new(config: TrackerConfig) -> Result<Self> {
        for (name, v) in [
            ("fix_tof_std_s", config.fix_tof_std_s),
            ("max_gap_s", config.max_gap_s),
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
        let est = UltrasoundEstimator::new(config.estimator.clone())?;
        let m = est.n_channels();
        let nr = est.n_references();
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
        self.nominal.is_some()
            && k.saturating_sub(self.next_tick) as f64 * self.sample_period_s()
                > self.config.max_gap_s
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
        let (Some(held), Some(last)) = (self.nominal, self.last_tick) else {
            return;
        };
        let nominal = nominal_m.unwrap_or(held);
        let Some(k) = self.tick_of(time_s) else {
            return;
        };
        let dt = (k.saturating_sub(last)) as f64 * self.sample_period_s();
        let x = self.est.ekf_state().x();
        let p = nominal + x.fixed_rows::<3>(0) + x.fixed_rows::<3>(3) * dt;
        let atm = self.atmosphere();
        for (o, mic) in out.iter_mut().zip(&self.est.ekf().config().microphones) {
            *o = Some(inverse_velocity_tof(&atm, &p, mic));
        }
    }

    fn try_initialize(
        &mut self,
        tof_s: &[Option<f64>],
        nominal_m: Option<Point3<f64>>,
    ) -> Result<bool> {
        let mics = &self.est.ekf().config().microphones;
        let model = TofModel::InverseSpeed {
            model: self.atmosphere(),
            hardware_delay_s: 0.0,
        };
        let fix = match locate(
            mics,
            tof_s,
            &[self.config.fix_tof_std_s],
            &model,
            // The robot's nominal position is within millimetres of the sender: the best
            // prior to choose between mirror fixes (three microphones).
            nominal_m.or(self.config.initial_guess_m),
            &NlsOptions::default(),
        ) {
            Ok(f) => f,
            Err(_) => return Ok(false),
        };
        // A fix whose readings disagree (a gross outlier among four or more) would start the
        // filter centimetres off and make it gate the good readings that follow: pass over a
        // few such fixes. A disagreement that persists is the model's (the air differs from
        // the prior, which the reference filter learns only once it runs): then start anyway.
        // (Three readings have no redundancy to test.)
        if let Some(test) = ChiSquareTest::new(fix.chi_square, fix.channels.saturating_sub(3))
            && !test.is_consistent()
            && self.inconsistent_fixes < INCONSISTENT_FIXES_SKIPPED
        {
            self.inconsistent_fixes += 1;
            return Ok(false);
        }
        let min_var = self.config.min_initial_position_std_m.powi(2);
        let mut p = Matrix6::zeros();
        let c = fix.covariance_m2;
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&c);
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
        // With robot nominals the state is the kinematic error: start it at fix - nominal.
        let e = nominal_m.map_or(Vector3::zeros(), |n| fix.position_m - n);
        let x = Vector6::new(e.x, e.y, e.z, 0.0, 0.0, 0.0);
        self.est.ekf_state_mut().set(x, p)?;
        self.nominal = Some(fix.position_m);
        Ok(true)
    }

    /// Processes one sample of the moving sender (see the module docs). On a reference tick
    /// the readings of [`Tracker::push_reference`] are used and consumed (unless
    /// [`TrackerInput::reference_tof_s`] overrides them); after an error, or on a sample
    /// without a first fix yet, they stay pending (for the next sample).
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] for a non-finite time or one that does not advance by
    /// at least one tick; [`EstimationError::DimensionMismatch`] for wrong reading counts;
    /// errors of the estimators.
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
                name: "time_s (must advance by at least one sample period per sample)",
                value: input.time_s,
                accepted: "later than the previous sample by >= Ts/2",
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
        let mut missing_mask = 0u64;
        for (i, t) in input.tof_s.iter().enumerate() {
            // The EKF drops non-finite readings: they are missing too.
            if !t.is_some_and(f64::is_finite) && i < 64 {
                missing_mask |= 1 << i;
            }
        }
        let mut out = TrackOutput {
            tick: k,
            status: TrackStatus::Initializing,
            position_m: Point3::origin(),
            velocity_m_per_s: Vector3::zeros(),
            position_covariance_m2: Matrix3::zeros(),
            accepted: 0,
            nis: 0.0,
            nis_dof: 0,
            gated_mask: 0,
            missing_mask,
            degraded_observability: true,
            reacquired: false,
            reinitialized,
            bridged_ticks: bridged,
            reference_age_ticks: None,
        };
        let mut just_initialized = false;
        if self.nominal.is_none() {
            if !self.try_initialize(input.tof_s, input.nominal_m)? {
                // Keep the tick clock running so later samples stay consecutive.
                self.next_tick = k + 1;
                self.last_tick = Some(k);
                return Ok(out);
            }
            just_initialized = true;
            // The estimators have not run on the samples before the first fix: their clock
            // starts here (else a first fix after tick 0 would be refused as a skipped tick).
            if self.est.ekf_state().stats().steps == 0 {
                self.est.start_at_tick(k)?;
            }
        }
        let nominal = input.nominal_m.or(self.nominal).expect("initialized");
        let due = self.est.reference_due(k);
        let reference = if due { input.reference_tof_s } else { None };
        let reacquired_before = self.est.ekf_state().stats().reacquired;
        let r = self.est.step(&EstimatorInput {
            tick: k,
            nominal_position: nominal,
            tof_s: input.tof_s,
            reference_tof_s: reference,
            qa_m2_per_s3: None,
        })?;
        if reference.is_some_and(|r| r.iter().any(Option::is_some)) {
            self.last_reference_tick = Some(k);
        }
        self.next_tick = k + 1;
        self.last_tick = Some(k);
        let st = self.est.ekf_state();
        for (i, (&rej, t)) in st
            .consecutive_rejections()
            .iter()
            .zip(input.tof_s)
            .enumerate()
        {
            if rej > 0 && t.is_some_and(f64::is_finite) && i < 64 {
                out.gated_mask |= 1 << i;
            }
        }
        let x = st.x();
        let p = st.covariance();
        out.status = if just_initialized {
            TrackStatus::Initialized
        } else {
            TrackStatus::Tracking
        };
        out.position_m = r.position;
        out.velocity_m_per_s = x.fixed_rows::<3>(3).into_owned();
        out.position_covariance_m2 = p.fixed_view::<3, 3>(0, 0).into_owned();
        out.accepted = r.accepted;
        // The first update uses the readings of the fix itself: no chi-square NIS there.
        if !just_initialized {
            out.nis = r.nis;
            out.nis_dof = r.accepted;
        }
        out.degraded_observability = r.accepted < 3;
        out.reacquired = st.stats().reacquired > reacquired_before;
        out.reference_age_ticks = self.last_reference_tick.map(|l| k - l);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::thesis_estimator_config;
    use ultrapose_turbulence::realize::NoiseSet;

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
