//! The tracker's parameters from an installation's description (`ultrapose track`'s
//! MICS.toml and options).

use nalgebra::{Matrix3, Point3, Vector3};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_turbulence::space::SpaceKernel;
use ultrapose_turbulence::time::GaussMarkov;

use crate::ekf::EkfConfig;
use crate::error::{EstimationError, finite_points, non_negative, positive, turb};
use crate::estimator::EstimatorConfig;
use crate::noise::ChannelNoise;
use crate::reference::ReferenceFilterConfig;

use super::config::TrackerConfig;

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
    /// [`Self::atmosphere`] unless [`Tracker::set_air_temperature`](super::Tracker::set_air_temperature) changes it). Their
    /// readings go to [`Tracker::push_reference`](super::Tracker::push_reference) with their index here.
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
    /// position ([`TrackerInput::nominal_m`](super::TrackerInput::nominal_m)) takes precedence over all of these.
    pub initial_guess_m: Option<Point3<f64>>,
    /// Every sample will carry the robot's nominal position ([`TrackerInput::nominal_m`](super::TrackerInput::nominal_m)),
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
