//! The main extended Kalman filter, thesis eqs. (7.8)-(7.10), Sec. 7.2.3, with noise
//! compensation inputs (Sec. 7.2.4) and sensor fusion (Sec. 8.3.3).
//!
//! State `x = [e_c; e_c_dot]` (m, m/s): the kinematic error `e_c = y_c - y_n` and its rate,
//! three decoupled double integrators ([`crate::model::DoubleIntegrator`], (7.9), (7.10)).
//!
//! Measurement of channel `i` (7.8), with `y = y_n(t - T_D) + e_c` the sender position at the
//! emission time (the nominal position is delayed by the acoustic delay `T_D`, interpolated
//! linearly between controller samples):
//!
//! `tof_i - K_i v_i = |M_i - y| [n_r + (1/2)(M_i + y - 2 y_r)_z n_grad] + zeta_i + w_i`
//!
//! `n_r`, `n_grad`, `y_r` come from the reference filter; `K_i v_i` is the compensation
//! (0 without); `zeta_i + w_i` is modelled as white with the variance of the current
//! sender-microphone distance ([`crate::noise::ChannelNoise`]), the turbulence part scaled
//! by `1 - C_r^2` when compensated.
//!
//! Update: sequential scalar updates (one per available channel, `R` diagonal), Joseph form
//! `P+ = (I - K H) P (I - K H)^T + K R K^T`, with innovation gating: a reading whose
//! normalized innovation exceeds `gate_sigma` is rejected and counted, unless the channel has
//! been rejected `max_consecutive_rejections` times in a row: then, if the reading lies within
//! the gate of the position variance re-opened by the initial variance
//! (`initial_position_std_m`, 10 mm by default), it is accepted with that variance and the
//! channel's gate stays open for as many samples, so a filter that drifted while a channel
//! was blocked (or a channel with a persistent step of a few centimetres) is re-acquired
//! instead of being rejected forever; a reading farther off (an echo) stays rejected. Missing
//! channels are explicit (`None`).
//!
//! Ports (per controller sample `Ts`): inputs the nominal position `y_n = T_hat(q_c)` at the
//! sample (m, base frame), the TOFs (s, `Option` per microphone), the atmosphere (reference
//! filter) and the compensation per channel; output the position estimate
//! `y_hat = y_n + e_hat` (m) at the sample. The per-sample step uses fixed-size `nalgebra`
//! types and preallocated buffers only: it does not allocate.

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::{inverse_velocity_tof, inverse_velocity_tof_gradient};

use crate::error::{EstimationError, Result, finite_points, non_negative};
use crate::model::{DoubleIntegrator, ProcessModel, ScalarMeasurementModel};
use crate::noise::ChannelNoise;

/// Parameters of the main filter.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfConfig {
    /// Controller sample period `Ts`, s.
    pub sample_period_s: f64,
    /// Microphones `M_i`, m.
    pub microphones: Vec<Point3<f64>>,
    /// Measurement-noise strengths (variance versus distance).
    pub noise: ChannelNoise,
    /// Acceleration spectral density `q_a` of (7.10), m^2/s^3 (see [`crate::model`]).
    pub qa_m2_per_s3: f64,
    /// Acoustic delay `T_D` by which the nominal position is delayed, s (5.8 ms for 2 m,
    /// Sec. 7.2.3).
    pub acoustic_delay_s: f64,
    /// Gate on the normalized innovation `|nu| / sqrt(S)`, in standard deviations; any value
    /// in `(0, inf]`, `f64::INFINITY` for no gating (every reading accepted).
    pub gate_sigma: f64,
    /// Consecutive rejections of one channel after which its reading is accepted again.
    pub max_consecutive_rejections: u32,
    /// Initial STD of the kinematic error, m (per axis).
    pub initial_position_std_m: f64,
    /// Initial STD of its rate, m/s (per axis).
    pub initial_velocity_std_m_per_s: f64,
    /// Samples of history kept for late position fixes (Sec. 8.3.3).
    pub history_samples: usize,
}

impl EkfConfig {
    /// Defaults: 20 ms, 5.8 ms acoustic delay, 5-sigma gate re-opened after 25 rejections
    /// (0.5 s), 10 mm / 1 mm/s initial STDs (the kinematic error is a few mm), 100 samples
    /// (2 s) of history.
    pub fn new(microphones: Vec<Point3<f64>>, noise: ChannelNoise, qa_m2_per_s3: f64) -> Self {
        Self {
            sample_period_s: 0.02,
            microphones,
            noise,
            qa_m2_per_s3,
            acoustic_delay_s: 0.0058,
            gate_sigma: 5.0,
            max_consecutive_rejections: 25,
            initial_position_std_m: 0.01,
            initial_velocity_std_m_per_s: 0.001,
            history_samples: 100,
        }
    }
}

/// Compensation of one channel (Sec. 7.2.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelCompensation {
    /// `K_i v_i`, subtracted from the TOF, s.
    pub correction_s: f64,
    /// Factor on the turbulence variance, `1 - C_r^2` (1: none).
    pub turbulence_ratio: f64,
    /// Extra variance (reference-filter estimation error through `K_i`), s^2.
    pub extra_variance_s2: f64,
}

impl ChannelCompensation {
    /// No compensation.
    pub const NONE: Self = Self {
        correction_s: 0.0,
        turbulence_ratio: 1.0,
        extra_variance_s2: 0.0,
    };
}

impl Default for ChannelCompensation {
    fn default() -> Self {
        Self::NONE
    }
}

/// Inputs of one controller sample.
#[derive(Debug, Clone, Copy)]
pub struct EkfInput<'a> {
    /// Nominal position `y_n = T_hat(q_c)` at this sample (not delayed), m.
    pub nominal_position: Point3<f64>,
    /// TOF per microphone, s (`None`: missing).
    pub tof_s: &'a [Option<f64>],
    /// Atmosphere from the reference filter (`n_r`, `n_grad`, `y_r`).
    pub atmosphere: InverseSpeedModel,
    /// Compensation per channel (`None`: regular filter).
    pub compensation: Option<&'a [ChannelCompensation]>,
    /// A `q_a` for this sample (m^2/s^3), overriding the configured one (time-varying rules).
    pub qa_m2_per_s3: Option<f64>,
}

/// What one sample did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfOutput {
    /// Position estimate `y_n + e_hat` at this sample, m.
    pub position: Point3<f64>,
    /// Kinematic error estimate `e_hat`, m.
    pub kinematic_error: Vector3<f64>,
    /// Readings used.
    pub accepted: u32,
    /// Readings rejected by the gate.
    pub rejected: u32,
    /// Readings missing (or non-finite, or degenerate geometry).
    pub missing: u32,
    /// Sum of the normalized squared innovations `nu^2 / S` of the used readings (NIS).
    pub nis: f64,
    /// Sum of the squared innovations over the measurement variance alone, `nu^2 / R`, of
    /// the used readings: its mean per reading bounds from above the share of `R` that
    /// changes from sample to sample (the innovations do not show noise slower than the
    /// filter), whatever the state's covariance.
    pub nis_r: f64,
}

/// One reading's innovation at a sample, from the sequential update (7.8): taken against the
/// state updated by the channels before it, so the NIS of a sample
/// ([`EkfOutput::nis`]) is the sum of `nu^2 / S` of its accepted readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// Measured (less the compensation's correction) minus predicted TOF, `nu = z - h(x)`, s.
    pub nu_s: f64,
    /// Its predicted variance `S = g^T P g + R`, s^2 (for a reading accepted by
    /// re-acquisition: with the re-opened position variance, as the update used it).
    pub variance_s2: f64,
    /// Whether the reading updated the filter (else the innovation gate rejected it).
    pub accepted: bool,
}

impl Innovation {
    /// The innovation's predicted standard deviation `sqrt(S)`, s.
    pub fn std_s(&self) -> f64 {
        self.variance_s2.max(0.0).sqrt()
    }
}

/// Running counts of a filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EkfStats {
    /// Samples processed.
    pub steps: u64,
    /// Readings used.
    pub accepted: u64,
    /// Readings rejected by the gate.
    pub rejected: u64,
    /// Readings missing.
    pub missing: u64,
    /// Readings accepted after `max_consecutive_rejections` rejections.
    pub reacquired: u64,
    /// Position fixes applied.
    pub fixes: u64,
}

/// A position fix from another sensor (vision; Sec. 8.3.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFix {
    /// Sender position, m.
    pub position_m: Point3<f64>,
    /// Its covariance, m^2 (zero: exact; the thesis's case).
    pub position_covariance_m2: Matrix3<f64>,
    /// Optionally the sender velocity.
    pub velocity: Option<VelocityFix>,
    /// Age in controller samples: 0 = taken at the last processed sample, n = n samples
    /// before it (late fixes are applied there and the stored samples are replayed).
    pub age_samples: usize,
}

/// A velocity fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityFix {
    /// Sender velocity, m/s.
    pub velocity_m_per_s: Vector3<f64>,
    /// Its covariance, m^2/s^2 (zero: exact).
    pub covariance_m2_per_s2: Matrix3<f64>,
}

impl PositionFix {
    /// An exact position fix of the current sample.
    pub fn exact(position_m: Point3<f64>) -> Self {
        Self {
            position_m,
            position_covariance_m2: Matrix3::zeros(),
            velocity: None,
            age_samples: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Core {
    x: Vector6<f64>,
    p: Matrix6<f64>,
    /// Nominal position of the previous sample (for the delay interpolation and velocity).
    prev_nominal: Option<Point3<f64>>,
    initialized: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Record {
    /// Core after the step.
    core: Core,
    nominal: Point3<f64>,
    atmosphere: InverseSpeedModel,
    qa: f64,
}

#[derive(Debug, Clone, PartialEq)]
struct History {
    cap: usize,
    len: usize,
    head: usize, // index of the next slot
    records: Vec<Record>,
    /// Per record and channel: the reading used (None if missing or rejected) and its
    /// compensation.
    channels: Vec<(Option<f64>, ChannelCompensation)>,
}

/// The state of the main filter (preallocated: stepping does not allocate).
#[derive(Debug, Clone, PartialEq)]
pub struct EkfState {
    core: Core,
    consecutive_rejections: Vec<u32>,
    gate_open: Vec<u32>,
    stats: EkfStats,
    last_nis: f64,
    /// Per channel: the innovation of the last [`Ekf::step`] (`None`: no usable reading).
    innovations: Vec<Option<Innovation>>,
    history: History,
}

impl EkfState {
    /// State vector `[e_hat (m); e_hat_dot (m/s)]`.
    pub fn x(&self) -> &Vector6<f64> {
        &self.core.x
    }
    /// Error covariance `P` (m^2, m^2/s, m^2/s^2 blocks).
    pub fn covariance(&self) -> &Matrix6<f64> {
        &self.core.p
    }
    /// Running counts.
    pub fn stats(&self) -> &EkfStats {
        &self.stats
    }
    /// NIS of the last sample.
    pub fn last_nis(&self) -> f64 {
        self.last_nis
    }
    /// Per channel, the innovation of the last [`Ekf::step`]: accepted or gated readings
    /// (`None`: missing, non-finite or at a degenerate geometry). A position fix's replay
    /// ([`Ekf::apply_fix`]) leaves it unchanged.
    pub fn innovations(&self) -> &[Option<Innovation>] {
        &self.innovations
    }
    /// Consecutive gate rejections per channel (0 after an accepted reading; unchanged by a
    /// missing one): a channel whose reading was present at the last sample and whose count
    /// is non-zero was gated at that sample.
    pub fn consecutive_rejections(&self) -> &[u32] {
        &self.consecutive_rejections
    }
    /// Overwrites the state estimate and covariance (e.g. from an initial fix).
    ///
    /// # Errors
    /// Non-finite values or a covariance that is not symmetric positive semi-definite.
    pub fn set(&mut self, x: Vector6<f64>, p: Matrix6<f64>) -> Result<()> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(EstimationError::OutOfRange {
                name: "state estimate",
                value: x
                    .iter()
                    .copied()
                    .find(|v| !v.is_finite())
                    .unwrap_or(f64::NAN),
                accepted: "finite",
            });
        }
        check_psd("state covariance", &p)?;
        self.core.x = x;
        self.core.p = p;
        Ok(())
    }
}

fn check_psd<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::storage::Storage<f64, R, C>>(
    what: &'static str,
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> Result<()> {
    let m = nalgebra::DMatrix::from_iterator(m.nrows(), m.ncols(), m.iter().copied());
    if !m.iter().all(|v| v.is_finite()) {
        return Err(EstimationError::NotPositiveSemiDefinite {
            what,
            min_eigenvalue: f64::NAN,
        });
    }
    let scale = m.amax().max(f64::MIN_POSITIVE);
    if (&m - m.transpose()).amax() > 1e-9 * scale {
        return Err(EstimationError::NotPositiveSemiDefinite {
            what,
            min_eigenvalue: f64::NAN,
        });
    }
    let min = m.symmetric_eigen().eigenvalues.min();
    if min < -1e-9 * scale {
        return Err(EstimationError::NotPositiveSemiDefinite {
            what,
            min_eigenvalue: min,
        });
    }
    Ok(())
}

/// The main EKF: parameters (immutable); state in [`EkfState`].
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf {
    config: EkfConfig,
    process: DoubleIntegrator,
    f: Matrix6<f64>,
}

impl Ekf {
    /// Builds the filter.
    ///
    /// # Errors
    /// Out-of-range parameters or non-finite microphones; no microphones.
    pub fn new(config: EkfConfig) -> Result<Self> {
        let process = DoubleIntegrator::new(config.sample_period_s, config.qa_m2_per_s3)?;
        non_negative("acoustic_delay_s", config.acoustic_delay_s)?;
        // Infinity is a valid gate: no gating (as documented on the field).
        if config.gate_sigma.is_nan() || config.gate_sigma <= 0.0 {
            return Err(EstimationError::OutOfRange {
                name: "gate_sigma",
                value: config.gate_sigma,
                accepted: "(0, inf] (inf: no gating)",
            });
        }
        non_negative("initial_position_std_m", config.initial_position_std_m)?;
        non_negative(
            "initial_velocity_std_m_per_s",
            config.initial_velocity_std_m_per_s,
        )?;
        finite_points("microphone", &config.microphones)?;
        if config.microphones.is_empty() {
            return Err(EstimationError::DimensionMismatch {
                what: "microphones (at least)",
                expected: 1,
                got: 0,
            });
        }
        let f = process.f();
        Ok(Self { config, process, f })
    }

    /// The configuration.
    pub fn config(&self) -> &EkfConfig {
        &self.config
    }
    /// The process model (F, Q).
    pub fn process(&self) -> &DoubleIntegrator {
        &self.process
    }
    /// Number of channels (microphones).
    pub fn n_channels(&self) -> usize {
        self.config.microphones.len()
    }

    /// The initial state: zero kinematic error with the configured initial STDs.
    pub fn initial_state(&self) -> EkfState {
        let m = self.n_channels();
        let cap = self.config.history_samples.max(1);
        let mut p = Matrix6::zeros();
        for i in 0..3 {
            p[(i, i)] = self.config.initial_position_std_m.powi(2);
            p[(i + 3, i + 3)] = self.config.initial_velocity_std_m_per_s.powi(2);
        }
        let core = Core {
            x: Vector6::zeros(),
            p,
            prev_nominal: None,
            initialized: false,
        };
        let rec = Record {
            core,
            nominal: Point3::origin(),
            atmosphere: InverseSpeedModel::uniform(343.0),
            qa: 0.0,
        };
        EkfState {
            core,
            consecutive_rejections: vec![0; m],
            gate_open: vec![0; m],
            stats: EkfStats::default(),
            last_nis: 0.0,
            innovations: vec![None; m],
            history: History {
                cap,
                len: 0,
                head: 0,
                records: vec![rec; cap],
                channels: vec![(None, ChannelCompensation::NONE); cap * m],
            },
        }
    }

    /// The nominal position delayed by `T_D`, interpolated between samples.
    fn delayed_nominal(&self, nominal: &Point3<f64>, prev: Option<Point3<f64>>) -> Point3<f64> {
        match prev {
            Some(pn) => {
                let a = self.config.acoustic_delay_s / self.config.sample_period_s;
                nominal - (nominal - pn) * a
            }
            None => *nominal,
        }
    }

    /// One controller sample: prediction (7.9), (7.10) and the sequential Joseph-form
    /// updates (7.8) with gating. Does not allocate.
    ///
    /// # Errors
    /// [`EstimationError::DimensionMismatch`] if `tof_s` or `compensation` have the wrong
    /// length; [`EstimationError::OutOfRange`] for a non-finite nominal position or `q_a`.
    pub fn step(&self, state: &mut EkfState, input: &EkfInput<'_>) -> Result<EkfOutput> {
        let m = self.n_channels();
        if input.tof_s.len() != m {
            return Err(EstimationError::DimensionMismatch {
                what: "TOF readings per microphone",
                expected: m,
                got: input.tof_s.len(),
            });
        }
        if let Some(c) = input.compensation
            && c.len() != m
        {
            return Err(EstimationError::DimensionMismatch {
                what: "compensation entries per microphone",
                expected: m,
                got: c.len(),
            });
        }
        let yn = input.nominal_position;
        if !yn.coords.iter().all(|v| v.is_finite()) {
            return Err(EstimationError::NonFinitePoint {
                what: "nominal position",
                index: 0,
                value: [yn.x, yn.y, yn.z],
            });
        }
        let qa = input.qa_m2_per_s3.unwrap_or(self.config.qa_m2_per_s3);
        non_negative("qa_m2_per_s3", qa)?;
        let atm = input.atmosphere;
        if !(atm.n_r_s_per_m.is_finite() && atm.n_grad_s_per_m2.is_finite()) {
            return Err(EstimationError::OutOfRange {
                name: "atmosphere.n_r_s_per_m",
                value: atm.n_r_s_per_m,
                accepted: "finite",
            });
        }

        let slot = state.history.head;
        let mut out = EkfOutput {
            position: yn,
            kinematic_error: Vector3::zeros(),
            accepted: 0,
            rejected: 0,
            missing: 0,
            nis: 0.0,
            nis_r: 0.0,
        };
        let core = &mut state.core;
        self.predict(core, qa);
        let y_del = self.delayed_nominal(&yn, core.prev_nominal);
        for i in 0..m {
            let comp = input
                .compensation
                .map(|c| c[i])
                .unwrap_or(ChannelCompensation::NONE);
            let reading = input.tof_s[i].filter(|v| v.is_finite());
            let mut used = None;
            state.innovations[i] = None;
            match reading {
                None => out.missing += 1,
                Some(tof) => {
                    let z = tof - comp.correction_s;
                    match self.channel_innovation(core, &y_del, &atm, i, z, &comp) {
                        None => out.missing += 1,
                        Some((nu, s, g, r)) => {
                            let gate = self.config.gate_sigma;
                            let outlier = nu * nu > gate * gate * s;
                            let rej = &mut state.consecutive_rejections[i];
                            let open = &mut state.gate_open[i];
                            // Re-acquisition (below) only of a reading the re-opened
                            // position uncertainty can explain: an echo of a metre is no
                            // drift of the filter (with three microphones nothing else
                            // could tell it from one; accepted, it moved the estimate by
                            // 333 mm for a 1 ms echo of 1 s).
                            let reopened =
                                s + self.config.initial_position_std_m.powi(2) * g.norm_squared();
                            let implausible = nu * nu > gate * gate * reopened;
                            if outlier
                                && *open == 0
                                && (*rej < self.config.max_consecutive_rejections || implausible)
                            {
                                *rej = rej.saturating_add(1);
                                out.rejected += 1;
                                state.innovations[i] = Some(Innovation {
                                    nu_s: nu,
                                    variance_s2: s,
                                    accepted: false,
                                });
                            } else {
                                let mut s = s;
                                if outlier && *open == 0 {
                                    // Re-acquisition: the filter's belief was wrong. Re-open
                                    // its position uncertainty (initial variance added) and
                                    // keep the gate of this channel open for as many samples
                                    // so it settles on the new consistent solution.
                                    state.stats.reacquired += 1;
                                    *open = self.config.max_consecutive_rejections;
                                    let v = self.config.initial_position_std_m.powi(2);
                                    for a in 0..3 {
                                        core.p[(a, a)] += v;
                                    }
                                    s += v * g.norm_squared();
                                }
                                *open = open.saturating_sub(1);
                                *rej = 0;
                                scalar_update(core, nu, s, &g, r);
                                out.accepted += 1;
                                out.nis += nu * nu / s;
                                out.nis_r += nu * nu / r;
                                state.innovations[i] = Some(Innovation {
                                    nu_s: nu,
                                    variance_s2: s,
                                    accepted: true,
                                });
                                used = Some(tof);
                            }
                        }
                    }
                }
            }
            state.history.channels[slot * m + i] = (used, comp);
        }
        core.prev_nominal = Some(yn);
        let e = core.x.fixed_rows::<3>(0).into_owned();
        out.kinematic_error = e;
        out.position = yn + e;
        state.last_nis = out.nis;
        state.stats.steps += 1;
        state.stats.accepted += out.accepted as u64;
        state.stats.rejected += out.rejected as u64;
        state.stats.missing += out.missing as u64;
        let h = &mut state.history;
        h.records[slot] = Record {
            core: *core,
            nominal: yn,
            atmosphere: atm,
            qa,
        };
        h.head = (h.head + 1) % h.cap;
        h.len = (h.len + 1).min(h.cap);
        Ok(out)
    }

    fn predict(&self, core: &mut Core, qa: f64) {
        if core.initialized {
            core.x = self.f * core.x;
            core.p = self.f * core.p * self.f.transpose() + self.process.q_for(qa);
        } else {
            core.initialized = true;
        }
    }

    /// Innovation, its variance, the Jacobian and R of channel `i` at the current state.
    fn channel_innovation(
        &self,
        core: &Core,
        y_del: &Point3<f64>,
        atm: &InverseSpeedModel,
        i: usize,
        z: f64,
        comp: &ChannelCompensation,
    ) -> Option<(f64, f64, Vector3<f64>, f64)> {
        let channel = TofChannel {
            microphone: self.config.microphones[i],
            atmosphere: *atm,
            delayed_nominal: *y_del,
            noise: &self.config.noise,
            compensation: *comp,
        };
        if channel.distance_m(&core.x) < 1e-6 {
            return None;
        }
        let h = channel.h(&core.x);
        let g = channel.h_jacobian(&core.x).fixed_rows::<3>(0).into_owned();
        let r = channel.r(&core.x);
        let pg = core.p.fixed_view::<3, 3>(0, 0) * g;
        let s = g.dot(&pg) + r;
        if !(s.is_finite() && s > 0.0) {
            return None;
        }
        Some((z - h, s, g, r))
    }

    /// Applies a position (and optionally velocity) fix, Sec. 8.3.3: a linear update of the
    /// kinematic error with `H = [I 0]` (or `I`) in Joseph form; an exact fix (zero
    /// covariance) sets the fixed states and zeroes their rows and columns of `P` (the
    /// thesis's reset), correcting the other states through their correlation. A late fix
    /// (`age_samples > 0`) is applied at its sample and the stored samples since are
    /// replayed with the readings and gating decisions they had.
    ///
    /// # Errors
    /// [`EstimationError::FixTooOld`] beyond the history; non-finite values or a covariance
    /// that is not symmetric positive semi-definite.
    pub fn apply_fix(&self, state: &mut EkfState, fix: &PositionFix) -> Result<()> {
        finite_points("position fix", &[fix.position_m])?;
        check_psd("position fix covariance", &fix.position_covariance_m2)?;
        if let Some(v) = &fix.velocity {
            if !v.velocity_m_per_s.iter().all(|c| c.is_finite()) {
                return Err(EstimationError::OutOfRange {
                    name: "velocity fix",
                    value: f64::NAN,
                    accepted: "finite",
                });
            }
            check_psd("velocity fix covariance", &v.covariance_m2_per_s2)?;
        }
        let h = &state.history;
        if fix.age_samples >= h.len {
            return Err(EstimationError::FixTooOld {
                age_samples: fix.age_samples,
                history_samples: h.len,
            });
        }
        let cap = h.cap;
        let newest = (h.head + cap - 1) % cap;
        let j = (newest + cap - fix.age_samples) % cap;
        let rec = h.records[j];
        let mut core = rec.core;
        let e_fix = fix.position_m - rec.nominal;
        let ts = self.config.sample_period_s;
        match &fix.velocity {
            None => {
                let exact = fix.position_covariance_m2.amax() == 0.0;
                let z = Vector6::new(e_fix.x, e_fix.y, e_fix.z, 0.0, 0.0, 0.0);
                let mut r = Matrix6::zeros();
                r.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&fix.position_covariance_m2);
                linear_update(&mut core, 3, &z, &r, exact);
            }
            Some(v) => {
                // Nominal velocity by the backward difference of the stored nominal positions.
                let prev_nominal = if fix.age_samples + 1 < h.len {
                    h.records[(j + cap - 1) % cap].nominal
                } else {
                    rec.nominal
                };
                let vn = (rec.nominal - prev_nominal) / ts;
                let edot = v.velocity_m_per_s - vn;
                let z = Vector6::new(e_fix.x, e_fix.y, e_fix.z, edot.x, edot.y, edot.z);
                let mut r = Matrix6::zeros();
                r.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&fix.position_covariance_m2);
                r.fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&v.covariance_m2_per_s2);
                let exact = r.amax() == 0.0;
                linear_update(&mut core, 6, &z, &r, exact);
            }
        }
        state.history.records[j].core = core;
        // Replay the samples after j.
        let m = self.n_channels();
        for a in (0..fix.age_samples).rev() {
            let k = (newest + cap - a) % cap;
            let rec = state.history.records[k];
            self.predict(&mut core, rec.qa);
            let y_del = self.delayed_nominal(&rec.nominal, core.prev_nominal);
            for i in 0..m {
                let (used, comp) = state.history.channels[k * m + i];
                if let Some(tof) = used {
                    let z = tof - comp.correction_s;
                    if let Some((nu, s, g, r)) =
                        self.channel_innovation(&core, &y_del, &rec.atmosphere, i, z, &comp)
                    {
                        scalar_update(&mut core, nu, s, &g, r);
                    }
                }
            }
            core.prev_nominal = Some(rec.nominal);
            state.history.records[k].core = core;
        }
        state.core = core;
        state.stats.fixes += 1;
        Ok(())
    }

    /// The current position estimate for the nominal position `nominal` (m).
    pub fn position(&self, state: &EkfState, nominal: &Point3<f64>) -> Point3<f64> {
        nominal + state.core.x.fixed_rows::<3>(0)
    }
}

/// The measurement model (7.8) of one channel as a [`ScalarMeasurementModel`] of the state
/// `x = [e; e_dot]`: `h(x) = tof(y_n(t - T_D) + e)` of (7.6) with the reference filter's
/// atmosphere, `H = [dtof/dy, 0]`, `R` the distance-dependent variance (reduced when
/// compensated). Built on the stack per channel and sample.
#[derive(Debug, Clone, Copy)]
pub struct TofChannel<'a> {
    /// Microphone `M_i`, m.
    pub microphone: Point3<f64>,
    /// `n_r`, `n_grad`, `y_r`.
    pub atmosphere: InverseSpeedModel,
    /// Nominal position delayed by the acoustic delay, m.
    pub delayed_nominal: Point3<f64>,
    /// Noise strengths.
    pub noise: &'a ChannelNoise,
    /// Compensation of this channel.
    pub compensation: ChannelCompensation,
}

impl TofChannel<'_> {
    /// Sender position `y_n(t - T_D) + e` for the state `x`, m.
    #[inline]
    pub fn sender(&self, x: &Vector6<f64>) -> Point3<f64> {
        self.delayed_nominal + x.fixed_rows::<3>(0)
    }
    /// Sender-microphone distance, m.
    #[inline]
    pub fn distance_m(&self, x: &Vector6<f64>) -> f64 {
        (self.microphone - self.sender(x)).norm()
    }
}

impl ScalarMeasurementModel<6> for TofChannel<'_> {
    /// (7.8) without the noise terms, s.
    #[inline]
    fn h(&self, x: &Vector6<f64>) -> f64 {
        inverse_velocity_tof(&self.atmosphere, &self.sender(x), &self.microphone)
    }
    /// `[dtof/dy (s/m); 0]`.
    #[inline]
    fn h_jacobian(&self, x: &Vector6<f64>) -> Vector6<f64> {
        let g = inverse_velocity_tof_gradient(&self.atmosphere, &self.sender(x), &self.microphone);
        Vector6::new(g.x, g.y, g.z, 0.0, 0.0, 0.0)
    }
    /// Variance at the current distance, s^2.
    #[inline]
    fn r(&self, x: &Vector6<f64>) -> f64 {
        self.noise.variance_s2(
            self.distance_m(x),
            self.compensation.turbulence_ratio,
            self.compensation.extra_variance_s2,
        )
    }
}

/// Scalar Joseph-form update with `H = [g^T 0]`: `P - K u^T - u K^T + s K K^T`, `u = P H^T`.
#[inline]
fn scalar_update(core: &mut Core, nu: f64, s: f64, g: &Vector3<f64>, _r: f64) {
    let u: Vector6<f64> = core.p.fixed_view::<6, 3>(0, 0) * g;
    let k = u / s;
    core.x += k * nu;
    core.p -= k * u.transpose() + u * k.transpose();
    core.p += (k * k.transpose()) * s;
    core.p = (core.p + core.p.transpose()) * 0.5;
}

/// Linear update of the first `dims` states (3: position, 6: position and velocity) with
/// measurement `z` of covariance `r`, Joseph form `P - K U^T - U K^T + K S K^T`
/// (`U = P H^T`, `S = H P H^T + R`); pseudo-inverse of `S` if singular; `exact` zeroes the
/// measured rows and columns. Unused dimensions are padded with an identity block of `S`.
fn linear_update(core: &mut Core, dims: usize, z: &Vector6<f64>, r: &Matrix6<f64>, exact: bool) {
    let mut u = Matrix6::zeros();
    let mut s = Matrix6::identity();
    let mut dz = Vector6::zeros();
    for a in 0..dims {
        for row in 0..6 {
            u[(row, a)] = core.p[(row, a)];
        }
        for b in 0..dims {
            s[(a, b)] = core.p[(a, b)] + r[(a, b)];
        }
        dz[a] = z[a] - core.x[a];
    }
    let scale = s.view((0, 0), (dims, dims)).amax();
    if scale > 0.0 {
        let s_inv = s.pseudo_inverse(1e-12 * scale).unwrap_or(Matrix6::zeros());
        let k = u * s_inv;
        core.x += k * dz;
        core.p -= k * u.transpose() + u * k.transpose();
        core.p += k * s * k.transpose();
        core.p = (core.p + core.p.transpose()) * 0.5;
    }
    // Components measured without noise are known exactly: pin them so that rounding in
    // the Joseph form cannot leave an indefinite residue (zero diagonal, 1e-22 off-diagonal).
    for a in 0..dims {
        let exact_component = exact || (0..dims).all(|b| r[(a, b)] == 0.0);
        if exact_component {
            core.x[a] = z[a];
            for c in 0..6 {
                core.p[(a, c)] = 0.0;
                core.p[(c, a)] = 0.0;
            }
        }
    }
}
