//! The complete ultrasound position estimator of Fig. 7.2: reference Kalman filter(s), noise
//! compensation (Sec. 7.2.4) and the main EKF, driven one controller sample at a time.
//!
//! Per controller tick `k` (period `Ts`):
//!
//! 1. if `k` is a multiple of the reference period (2 Hz by default), each reference filter
//!    updates with its reference sender's TOFs; otherwise its turbulence estimate is
//!    predicted one tick ahead;
//! 2. if compensation is on, the optimal gains `K_i = E{eta_i v_i^T} E{v_i v_i^T}^-1` of
//!    Sec. 7.2.4 and the residual ratios `1 - C_r^2` are recomputed every
//!    `compensation_period_ticks` at the current position estimate (from (6.10), without
//!    allocating), and the corrections `K_i v_i` are formed from the
//!    reference filters' current `eta_r` estimates (every tick, no allocation);
//! 3. the main EKF steps with the nominal position, the TOFs, the first reference filter's
//!    `n_r`, `n_grad` and the compensation, and returns `y_hat = y_n + e_hat`.
//!
//! With several reference senders, the atmosphere (`n_r`, `n_grad`, `y_r`) comes from the
//! first; all contribute to the compensation.
//!
//! # Changes of the air
//!
//! The reference filters detect changes of the air on their readings and re-estimate the
//! atmosphere ([`ReferenceFilter`], "Changes of the air"). What the estimator distrusts at
//! each sample is in [`UltrasoundEstimator::atmosphere_status`]: a change detected at this
//! sample, an atmosphere still uncertain after one, or every reading rejected by the EKF's
//! gate (as between a change of the air and the next reference update, which sees it).
//! The EKF takes the atmosphere as known and the turbulence as white;
//! [`UltrasoundEstimator::error_covariance_m2`] adds the position error that the
//! atmosphere's uncertainty and the slow turbulence cause to the EKF's covariance.
//!
//! # Driving it from a closed loop
//!
//! In a `PositionMeasurement` implementation (crate `ultrapose-sim`), call
//! [`UltrasoundEstimator::step`] once per controller sample with `tick`, the nominal
//! position `T_hat(q_c)` (not delayed: the EKF delays it by `T_D`), the TOFs of the moving
//! sender and, on reference ticks ([`UltrasoundEstimator::reference_due`]), the reference
//! TOFs; return the position of the [`EkfOutput`].

use nalgebra::{Matrix2, Matrix3, Matrix3x2, Point3, Vector2, Vector3};
use ultrapose_acoustics::tof::inverse_velocity_tof_gradient;
use ultrapose_turbulence::compensation::CompensationWorkspace;
use ultrapose_turbulence::space::{Ray, p_ii};

use crate::ekf::{ChannelCompensation, Ekf, EkfConfig, EkfInput, EkfOutput, EkfState, PositionFix};
use crate::error::{EstimationError, Result, turb};
use crate::reference::{AtmosphereChange, ReferenceFilter, ReferenceFilterConfig, ReferenceState};

/// What the estimator distrusts about the air at one sample
/// ([`UltrasoundEstimator::atmosphere_status`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AtmosphereStatus {
    /// A change of the air detected by the first reference filter at this sample's
    /// reference update (the atmosphere was re-estimated from the reference readings).
    pub change: Option<AtmosphereChange>,
    /// The first reference filter's atmosphere is still uncertain after a change
    /// ([`ReferenceState::atmosphere_uncertain`]); in the output of the tracking module's
    /// `Tracker` with the robot's nominal positions also while the moving sender's innovations
    /// show a change of the air (see `Tracker`, "Changes of the air seen by the moving sender's
    /// readings"; without nominal positions that is `TrackOutput::model_mismatch`).
    pub uncertain: bool,
    /// Three or more readings were present and the EKF's gate rejected all of them: the
    /// readings as a whole disagree with the model, as between a change of the air and
    /// the reference update that sees it (the estimate is a prediction).
    pub all_rejected: bool,
}

impl AtmosphereStatus {
    /// Whether the sample is flagged (any of the above).
    pub fn flagged(&self) -> bool {
        self.change.is_some() || self.uncertain || self.all_rejected
    }
}

/// Parameters of an [`UltrasoundEstimator`].
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// The main filter.
    pub ekf: EkfConfig,
    /// One reference filter per reference sender (at least one; all with the EKF's
    /// microphones and controller period).
    pub references: Vec<ReferenceFilterConfig>,
    /// Compensate the moving sender's turbulence with the reference estimates (Sec. 7.2.4).
    pub compensate: bool,
    /// Period of the recomputation of the compensation gains, controller ticks.
    pub compensation_period_ticks: u32,
}

/// Inputs of one controller sample.
#[derive(Debug, Clone, Copy)]
pub struct EstimatorInput<'a> {
    /// Controller tick `k` (consecutive from 0).
    pub tick: u64,
    /// Nominal position `y_n = T_hat(q_c)` at this sample, m.
    pub nominal_position: Point3<f64>,
    /// TOFs of the moving sender, one per microphone, s.
    pub tof_s: &'a [Option<f64>],
    /// TOFs of the reference senders, reference-major (`[ref][mic]`), s; read only on
    /// reference ticks (`None` there: all missing).
    pub reference_tof_s: Option<&'a [Option<f64>]>,
    /// Optional `q_a` override for this sample, m^2/s^3.
    pub qa_m2_per_s3: Option<f64>,
}

/// Reference filter(s), compensation and main EKF with their states.
#[derive(Debug, Clone)]
pub struct UltrasoundEstimator {
    ekf: Ekf,
    ekf_state: EkfState,
    refs: Vec<ReferenceFilter>,
    ref_states: Vec<ReferenceState>,
    ref_positions: Vec<Point3<f64>>,
    compensate: bool,
    compensation_period_ticks: u32,
    period_ticks: u32,
    /// Reference ticks are those with `tick % period_ticks == reference_phase`.
    reference_phase: u32,
    /// Gains `[mic][ref]`.
    gains: Vec<f64>,
    /// `1 - C_r^2` per mic.
    ratios: Vec<f64>,
    /// Storage of the gain recomputation (keeps it allocation-free).
    workspace: CompensationWorkspace,
    comp: Vec<ChannelCompensation>,
    last_position: Option<Point3<f64>>,
    next_tick: u64,
    status: AtmosphereStatus,
    /// Bit `i`: channel `i` had a finite reading at the last sample.
    present_mask: u64,
    /// The last [`Self::present_mask`] with three or more channels (0: none yet): the slow
    /// errors of [`Self::error_covariance_m2`] are those of its fix while fewer are present.
    last_fix_mask: u64,
}

impl UltrasoundEstimator {
    /// Builds the filters.
    ///
    /// # Errors
    /// Invalid parameters of any filter; no reference filter; reference filters whose
    /// microphones or controller period differ from the EKF's, or whose periods differ.
    pub fn new(config: EstimatorConfig) -> Result<Self> {
        if config.references.is_empty() {
            return Err(EstimationError::DimensionMismatch {
                what: "reference filters (at least)",
                expected: 1,
                got: 0,
            });
        }
        if config.compensation_period_ticks == 0 {
            return Err(EstimationError::OutOfRange {
                name: "compensation_period_ticks",
                value: 0.0,
                accepted: "[1, inf)",
            });
        }
        let ekf = Ekf::new(config.ekf)?;
        let period_ticks = config.references[0].period_ticks;
        let mut refs = Vec::with_capacity(config.references.len());
        for rc in config.references {
            if rc.microphones != ekf.config().microphones {
                return Err(EstimationError::DimensionMismatch {
                    what: "reference filter microphones equal to the EKF's (count given)",
                    expected: ekf.n_channels(),
                    got: rc.microphones.len(),
                });
            }
            if (rc.tick_period_s - ekf.config().sample_period_s).abs()
                > 1e-12 * ekf.config().sample_period_s
            {
                return Err(EstimationError::OutOfRange {
                    name: "reference tick_period_s (must equal the EKF sample period)",
                    value: rc.tick_period_s,
                    accepted: "the EKF's sample_period_s",
                });
            }
            if rc.period_ticks != period_ticks {
                return Err(EstimationError::OutOfRange {
                    name: "reference period_ticks (must be equal for all references)",
                    value: rc.period_ticks as f64,
                    accepted: "the first reference's period_ticks",
                });
            }
            refs.push(ReferenceFilter::new(rc)?);
        }
        let m = ekf.n_channels();
        let nr = refs.len();
        let ref_states = refs.iter().map(|r| r.initial_state()).collect();
        let ref_positions = refs.iter().map(|r| r.config().reference_m).collect();
        let ekf_state = ekf.initial_state();
        Ok(Self {
            ekf,
            ekf_state,
            refs,
            ref_states,
            ref_positions,
            compensate: config.compensate,
            compensation_period_ticks: config.compensation_period_ticks,
            period_ticks,
            reference_phase: 0,
            gains: vec![0.0; m * nr],
            ratios: vec![1.0; m],
            workspace: CompensationWorkspace::new(nr),
            comp: vec![ChannelCompensation::NONE; m],
            last_position: None,
            next_tick: 0,
            status: AtmosphereStatus::default(),
            present_mask: 0,
            last_fix_mask: 0,
        })
    }

    /// The reference filters' period, controller ticks.
    pub fn reference_period_ticks(&self) -> u32 {
        self.period_ticks
    }
    /// Whether tick `tick` is a reference-filter tick: `tick % period == phase` (phase 0
    /// unless [`Self::set_reference_phase`] moved it).
    pub fn reference_due(&self, tick: u64) -> bool {
        tick % u64::from(self.period_ticks) == u64::from(self.reference_phase)
    }
    /// Moves the reference ticks to `tick % period == phase_ticks % period`: for readings
    /// that arrive in another phase of the sample clock than tick 0 (e.g. a reference pulse
    /// sent just after the moving sender's, consumed with the next moving sample). The
    /// interval between two reference updates stays one period except at the change.
    pub fn set_reference_phase(&mut self, phase_ticks: u64) {
        self.reference_phase = (phase_ticks % u64::from(self.period_ticks)) as u32;
    }
    /// Number of microphones.
    pub fn n_channels(&self) -> usize {
        self.ekf.n_channels()
    }
    /// Number of reference senders.
    pub fn n_references(&self) -> usize {
        self.refs.len()
    }
    /// The main filter.
    pub fn ekf(&self) -> &Ekf {
        &self.ekf
    }
    /// The main filter's state (covariance, counts).
    pub fn ekf_state(&self) -> &EkfState {
        &self.ekf_state
    }
    /// Mutable access to the main filter's state (e.g. to initialize it).
    pub fn ekf_state_mut(&mut self) -> &mut EkfState {
        &mut self.ekf_state
    }
    /// The reference filters.
    pub fn reference_filters(&self) -> &[ReferenceFilter] {
        &self.refs
    }
    /// Their states.
    pub fn reference_states(&self) -> &[ReferenceState] {
        &self.ref_states
    }
    /// Sets `n_r` (s/m) in every reference filter (see
    /// [`ReferenceFilter::set_inverse_speed`]); meant for estimators whose references receive
    /// no readings, where the atmosphere would otherwise stay at its prior.
    ///
    /// # Errors
    /// As [`ReferenceFilter::set_inverse_speed`].
    pub fn set_inverse_speed(&mut self, n_r_s_per_m: f64) -> Result<()> {
        for (f, s) in self.refs.iter().zip(&mut self.ref_states) {
            f.set_inverse_speed(s, n_r_s_per_m)?;
        }
        Ok(())
    }
    /// The compensation applied at the last sample, per microphone.
    pub fn compensation(&self) -> &[ChannelCompensation] {
        &self.comp
    }
    /// Whether compensation is on.
    pub fn is_compensated(&self) -> bool {
        self.compensate
    }

    /// Starts the tick count at `tick` instead of 0, before the first [`Self::step`]: for a
    /// caller whose first samples could not be used (e.g. a tracker without a first fix
    /// yet), so that its tick numbers stay those of its clock.
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] after the first step.
    pub fn start_at_tick(&mut self, tick: u64) -> Result<()> {
        if self.last_position.is_some() {
            return Err(EstimationError::OutOfRange {
                name: "start tick (the estimator has already stepped)",
                value: tick as f64,
                accepted: "only before the first step",
            });
        }
        self.next_tick = tick;
        Ok(())
    }

    /// One controller sample (see the module docs).
    ///
    /// # Errors
    /// Ticks not consecutive; wrong reading counts; the compensation gains failing.
    pub fn step(&mut self, input: &EstimatorInput<'_>) -> Result<EkfOutput> {
        if input.tick != self.next_tick {
            return Err(EstimationError::OutOfRange {
                name: "tick (must be consecutive from 0)",
                value: input.tick as f64,
                accepted: "the next tick",
            });
        }
        let m = self.n_channels();
        let nr = self.refs.len();
        if self.reference_due(input.tick) {
            for (j, (f, s)) in self.refs.iter().zip(&mut self.ref_states).enumerate() {
                match input.reference_tof_s {
                    Some(all) => {
                        if all.len() != nr * m {
                            return Err(EstimationError::DimensionMismatch {
                                what: "reference TOF readings (references x microphones)",
                                expected: nr * m,
                                got: all.len(),
                            });
                        }
                        f.update(s, &all[j * m..(j + 1) * m])?;
                    }
                    None => {
                        const NONE: [Option<f64>; 16] = [None; 16];
                        if m <= 16 {
                            f.update(s, &NONE[..m])?;
                        } else {
                            f.update(s, &vec![None; m])?;
                        }
                    }
                }
            }
        } else {
            for (f, s) in self.refs.iter().zip(&mut self.ref_states) {
                f.advance_tick(s);
            }
        }
        if self.compensate {
            if input
                .tick
                .is_multiple_of(self.compensation_period_ticks as u64)
            {
                self.update_gains(&input.nominal_position)?;
            }
            for i in 0..m {
                let mut corr = 0.0;
                let mut extra = 0.0;
                for j in 0..nr {
                    let k = self.gains[i * nr + j];
                    corr += k * self.refs[j].eta_now_s(&self.ref_states[j], i);
                    extra += k * k * self.refs[j].eta_error_variance_s2(&self.ref_states[j], i);
                }
                self.comp[i] = ChannelCompensation {
                    correction_s: corr,
                    turbulence_ratio: self.ratios[i],
                    extra_variance_s2: extra,
                };
            }
        }
        let out = self.ekf.step(
            &mut self.ekf_state,
            &EkfInput {
                nominal_position: input.nominal_position,
                tof_s: input.tof_s,
                atmosphere: self.refs[0].atmosphere(&self.ref_states[0]),
                compensation: self.compensate.then_some(&self.comp[..]),
                qa_m2_per_s3: input.qa_m2_per_s3,
            },
        )?;
        self.last_position = Some(out.position);
        self.next_tick += 1;
        let s0 = &self.ref_states[0];
        let present = input
            .tof_s
            .iter()
            .filter(|v| v.is_some_and(f64::is_finite))
            .count();
        self.present_mask = input
            .tof_s
            .iter()
            .enumerate()
            .take(64)
            .filter(|(_, v)| v.is_some_and(f64::is_finite))
            .fold(0, |m, (i, _)| m | (1 << i));
        if self.present_mask.count_ones() >= 3 {
            self.last_fix_mask = self.present_mask;
        }
        self.status = AtmosphereStatus {
            change: if self.reference_due(input.tick) {
                s0.last_change()
            } else {
                None
            },
            uncertain: s0.atmosphere_uncertain(),
            all_rejected: present >= 3 && out.accepted == 0 && out.rejected as usize == present,
        };
        Ok(out)
    }

    /// What the estimator distrusted about the air at the last sample (see the module docs,
    /// "Changes of the air").
    pub fn atmosphere_status(&self) -> AtmosphereStatus {
        self.status
    }

    /// The covariance of the position error of the last sample, m^2:
    ///
    /// `P_err = P_ekf + A C A^T + A H P_atm H^T A^T`.
    ///
    /// The EKF models the TOF noise as white (Sec. 7.2.3) and takes the atmosphere as known,
    /// so its covariance `P_ekf` (the position block) misses two slow errors, both passed
    /// to the position as by the weighted static fix `A = (G^T W G)^-1 G^T W` of the
    /// channels that had a reading (`G` the TOF gradients, `W` the inverse variances of the
    /// EKF), the covariance analysis of a suboptimal filter for noise much slower than the
    /// filter (Sec. 8.3.2):
    ///
    /// - the turbulence, correlated over seconds: `C_ij = sigma_i sigma_j rho_ij`, with
    ///   `sigma_i^2` the turbulence variance of ray `i` (6.13) (times `1 - C_r^2` when
    ///   compensated, plus the compensation's extra variance on the diagonal) and `rho` the
    ///   rays' correlation under the kernel (6.10);
    /// - the atmosphere: an error `da` of (`n_r`, `n_grad`) moves TOF `i` of (7.8) by
    ///   `h_i^T da`, `h_i = d_i [1, (M_i + y - 2 y_r)_z / 2]` (`d_i = |M_i - y|`), with
    ///   `P_atm` the first reference filter's covariance of them (large after a change of the
    ///   air, [`Self::atmosphere_status`]).
    ///
    /// With fewer than three readings (no static fix) the slow errors are those of the
    /// channels of the last sample with three or more, at the present position (they are
    /// correlated over seconds and the filter's prediction carries them; before, `P_ekf`
    /// alone: with two microphones of three the NEES reached 53 on the thesis's layout,
    /// crates/sim/tests/scenario_sensor.rs). Allocates nothing;
    /// evaluates (6.10) for each pair of rays (meant for analysis, not every sample of a
    /// hard real-time loop).
    pub fn error_covariance_m2(&self) -> Matrix3<f64> {
        let p_ekf = self
            .ekf_state
            .covariance()
            .fixed_view::<3, 3>(0, 0)
            .into_owned();
        let Some(y) = self.last_position else {
            return p_ekf;
        };
        let p_atm = self.refs[0].atmosphere_covariance(&self.ref_states[0]);
        let channels = if self.present_mask.count_ones() >= 3 {
            self.present_mask
        } else {
            self.last_fix_mask
        };
        p_ekf + self.slow_position_covariance_m2(&y, channels, &p_atm, true)
    }

    /// The position error covariance (m^2) that the atmosphere's uncertainty in excess of
    /// its steady state ([`ReferenceFilter::atmosphere_excess_covariance`]: what changes of
    /// the air, or missing reference readings, added) causes at the sender position `y` (m)
    /// for the channels of `channels` (bit `i`: channel `i`): `A H P H^T A^T` as in
    /// [`Self::error_covariance_m2`]. Zero on the steady state and with fewer than three
    /// channels. Allocates nothing.
    pub fn atmosphere_position_covariance_m2(
        &self,
        y: &Point3<f64>,
        channels: u64,
    ) -> Matrix3<f64> {
        let (f0, s0) = (&self.refs[0], &self.ref_states[0]);
        let excess = f0.atmosphere_excess_covariance(s0);
        self.slow_position_covariance_m2(y, channels, &excess, false)
    }

    /// `A H p_atm H^T A^T`, plus `A C A^T` when `turbulence`.
    fn slow_position_covariance_m2(
        &self,
        y: &Point3<f64>,
        channels: u64,
        p_atm: &Matrix2<f64>,
        turbulence: bool,
    ) -> Matrix3<f64> {
        let (f0, s0) = (&self.refs[0], &self.ref_states[0]);
        let atm = f0.atmosphere(s0);
        let cfg = self.ekf.config();
        let kernel = cfg.noise.kernel();
        let m = cfg.microphones.len().min(64);
        let mut info = Matrix3::zeros();
        let mut gwh = Matrix3x2::zeros();
        let used = |i: usize| channels & (1 << i) != 0;
        // W g_i, and the turbulence STD of each used ray.
        let mut wg = [Vector3::zeros(); 64];
        let mut sd = [0.0; 64];
        let mut extra = [0.0; 64];
        let mut n = 0;
        for (i, mic) in cfg.microphones.iter().enumerate().take(m) {
            if !used(i) {
                continue;
            }
            let d = (mic - y).norm();
            let c = if self.compensate {
                self.comp[i]
            } else {
                ChannelCompensation::NONE
            };
            let r = cfg
                .noise
                .variance_s2(d, c.turbulence_ratio, c.extra_variance_s2);
            if !(r.is_finite() && r > 0.0 && d > 1e-6) {
                continue;
            }
            let g = inverse_velocity_tof_gradient(&atm, y, mic);
            let h = Vector2::new(d, 0.5 * d * (mic.z + y.z - 2.0 * atm.reference_m.z));
            info += g * g.transpose() / r;
            gwh += g * h.transpose() / r;
            wg[i] = g / r;
            sd[i] = (cfg.noise.turbulence_variance_s2(d) * c.turbulence_ratio)
                .max(0.0)
                .sqrt();
            extra[i] = c.extra_variance_s2.max(0.0);
            n += 1;
        }
        let Some(inv) = (n >= 3).then(|| info.try_inverse()).flatten() else {
            return Matrix3::zeros();
        };
        let j = inv * gwh;
        let mut out = j * p_atm * j.transpose();
        if turbulence {
            let mut nm = Matrix3::zeros();
            for i in 0..m {
                if wg[i] == Vector3::zeros() {
                    continue;
                }
                let ri = Ray::new(*y, cfg.microphones[i]);
                nm += wg[i] * wg[i].transpose() * (sd[i] * sd[i] + extra[i]);
                let pii = p_ii(kernel, &ri, &ri);
                for jx in 0..i {
                    if wg[jx] == Vector3::zeros() {
                        continue;
                    }
                    let rj = Ray::new(*y, cfg.microphones[jx]);
                    let den = (pii * p_ii(kernel, &rj, &rj)).sqrt();
                    let rho = if den > 0.0 {
                        (p_ii(kernel, &ri, &rj) / den).clamp(-1.0, 1.0)
                    } else {
                        0.0
                    };
                    let c = sd[i] * sd[jx] * rho;
                    nm += (wg[i] * wg[jx].transpose() + wg[jx] * wg[i].transpose()) * c;
                }
            }
            out += inv * nm * inv;
        }
        (out + out.transpose()) * 0.5
    }

    fn update_gains(&mut self, nominal: &Point3<f64>) -> Result<()> {
        let sender = self.last_position.unwrap_or(*nominal);
        let nr = self.refs.len();
        let kernel = *self.ekf.config().noise.kernel();
        for (i, mic) in self.ekf.config().microphones.iter().enumerate() {
            let explained = self
                .workspace
                .compute(&kernel, &sender, &self.ref_positions, mic)
                .map_err(turb("compensation gains (Sec. 7.2.4)"))?;
            for j in 0..nr {
                self.gains[i * nr + j] = self.workspace.gain()[j];
            }
            self.ratios[i] = 1.0 - explained;
        }
        Ok(())
    }

    /// Applies a position fix (Sec. 8.3.3) to the main filter.
    ///
    /// # Errors
    /// As [`Ekf::apply_fix`].
    pub fn apply_fix(&mut self, fix: &PositionFix) -> Result<()> {
        self.ekf.apply_fix(&mut self.ekf_state, fix)?;
        if fix.age_samples == 0 {
            self.last_position = Some(fix.position_m);
        }
        Ok(())
    }
}
