//! The reference Kalman filter, thesis eq. (7.7), Sec. 7.2.2.
//!
//! A reference sender at a known fixed position `y_r` is received by the microphones `M_i`.
//! Its TOFs are linear in the states:
//!
//! `tof_ri = |M_i - y_r| [n_r + (1/2)(M_i - y_r)_z n_grad] + eta_ri + w_ri`   (7.7)
//!
//! - `n_r` (s/m) and `n_grad` (s/m^2): random walks with very small pseudo noise;
//! - `eta_ri = sigma_ri C xi_i`: the time-correlated turbulence of channel `i`, with `xi_i`
//!   the state of the unit-STD Gauss-Markov time model (A, B, C) of Sec. 6.2.1 and `sigma_ri`
//!   the turbulence STD of the ray `y_r -> M_i` ((6.13)). The state noise of the channels is
//!   spatially correlated as the rays are ((6.10)): `Q_xi = rho (x) Qd`, `rho` the correlation
//!   matrix of the reference rays, `Qd` from Van Loan;
//! - `w_ri`: white background plus reverberation noise.
//!
//! The model is linear and time invariant, so the filter runs with the fixed steady-state
//! gain of the DARE (computed with `ultrapose-lti`). When a channel is missing, the filter
//! switches to the time-varying (Joseph-form, sequential) update and returns to the fixed
//! gain once its covariance has converged back to the steady state.
//!
//! Readings can be gated ([`ReferenceFilterConfig::gate_sigma`], off in the thesis's
//! filter): the sender's position is known, so a reading is predicted to the turbulence level,
//! and one whose innovation, less the common change of `n_r` of all readings, is beyond the
//! gate is treated as missing and counted.
//!
//! Internally, times are scaled to microseconds (states `n_r`, `n_grad` in us/m, us/m^2) so
//! that the Riccati equation is well conditioned; the public API is in SI.
//!
//! Ports: input TOFs `tof_ri` (s, one `Option` per microphone) at the filter's own rate
//! (default 2 Hz); outputs `n_r` (s/m), `n_grad` (s/m^2), `eta_ri` (s) and its error variance
//! (s^2). Between updates [`ReferenceFilter::advance_tick`] predicts `eta_r` at the
//! controller rate.

use nalgebra::{DMatrix, DVector, Point3};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_lti::{expm, kalman_discrete, van_loan};
use ultrapose_turbulence::space::{Ray, covariance_matrix};
use ultrapose_turbulence::time::GaussMarkov;

use crate::error::{EstimationError, Result, finite_points, lti, non_negative, positive, turb};
use crate::noise::ChannelNoise;

/// Internal time unit of the reference filter, s (microseconds).
const TIME_UNIT_S: f64 = 1e-6;

/// Default single-update threshold of the change detection
/// ([`ReferenceFilterConfig::change_sigma`]), standard deviations: a Gaussian statistic
/// exceeds 5 sigma once in 1.7e6 updates (10 days at 2 Hz); on the thesis's TC1 layout
/// with NC1 turbulence a step of the air of 0.085 K makes z = 5.
pub const DEFAULT_CHANGE_SIGMA: f64 = 5.0;
/// Updates of the running mean of `z^2` that scales the change statistic (a cumulative mean
/// up to this many, then an exponential one of this time constant; 50 s at 2 Hz).
const Z2_MEAN_UPDATES: u64 = 100;

/// Default CUSUM allowance ([`ReferenceFilterConfig::change_cusum_allowance_sigma`]),
/// standard deviations (tuned to a persistent shift of one standard deviation).
pub const DEFAULT_CHANGE_CUSUM_ALLOWANCE_SIGMA: f64 = 0.5;
/// Default CUSUM threshold ([`ReferenceFilterConfig::change_cusum_threshold_sigma`]),
/// standard deviations.
pub const DEFAULT_CHANGE_CUSUM_THRESHOLD_SIGMA: f64 = 15.0;
/// Default warm-up of the change detection ([`ReferenceFilterConfig::change_warmup_updates`]),
/// updates: 5 s at 2 Hz.
pub const DEFAULT_CHANGE_WARMUP_UPDATES: u64 = 10;
/// Default settling criterion ([`ReferenceFilterConfig::change_settled_s`]), s: 0.1 us on
/// the longest reference ray, a third of the thesis's 0.29 us turbulence STD at 1 m.
pub const DEFAULT_CHANGE_SETTLED_S: f64 = 0.1e-6;
/// Default hold of the uncertain flag after a change
/// ([`ReferenceFilterConfig::change_hold_updates`]), updates: 2 s at 2 Hz.
pub const DEFAULT_CHANGE_HOLD_UPDATES: u64 = 4;

/// A change of the air detected at one update of a [`ReferenceFilter`] (see
/// [`ReferenceFilter`], "Changes of the air").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtmosphereChange {
    /// Index of the update (0 = the first) at which it was detected.
    pub update: u64,
    /// The common-mode shift of `n_r` the update's innovations show, s/m.
    pub shift_s_per_m: f64,
    /// Its air-temperature equivalent, K (by (1.4) at the filter's `n_r`).
    pub temperature_change_k: f64,
    /// The statistic `z` of the update, standard deviations.
    pub statistic_sigma: f64,
    /// Detected by the CUSUM (a small persistent change) rather than by one update.
    pub by_cusum: bool,
}

/// A warning about the air for a front end to show (Display: one sentence).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum AtmosphereWarning {
    /// The reference readings showed a change of the air at `time_s` (s): the atmosphere
    /// was re-estimated from them.
    Changed {
        /// Time of the reference update that detected it, s.
        time_s: f64,
        /// The change.
        change: AtmosphereChange,
    },
    /// `samples` position samples from `from_s` to `to_s` (s) were flagged: every reading
    /// disagreed with the atmosphere, or it was uncertain after one of the `changes`
    /// changes of the air detected.
    Flagged {
        /// Flagged samples.
        samples: u64,
        /// First flagged sample, s.
        from_s: f64,
        /// Last flagged sample, s.
        to_s: f64,
        /// Changes of the air detected in the run.
        changes: u64,
    },
}

impl std::fmt::Display for AtmosphereWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AtmosphereWarning::Changed { time_s, change } => write!(
                f,
                "the air changed at {time_s:.2} s: the reference readings moved the inverse \
                 sound speed by {:+.2} us/m (about {:+.1} K); the atmosphere was re-estimated \
                 from them{}",
                change.shift_s_per_m * 1e6,
                change.temperature_change_k,
                if change.by_cusum {
                    " (a slow change, found by the cumulative test)"
                } else {
                    ""
                }
            ),
            AtmosphereWarning::Flagged {
                samples,
                from_s,
                to_s,
                changes,
            } => write!(
                f,
                "{samples} position sample(s) between {from_s:.2} s and {to_s:.2} s are \
                 flagged: every reading disagreed with the atmosphere (as before a reference \
                 reading shows a change of the air), or it was uncertain after one of the \
                 {changes} change(s) of the air detected"
            ),
        }
    }
}

/// Air-temperature change (K) equivalent to a change of the inverse sound speed from
/// `n_s_per_m` to `n_s_per_m + dn_s_per_m` (s/m), by (1.4) `c = 331.4 sqrt(1 + theta/273)`:
/// `theta(n) = 273 ((1 / (331.4 n))^2 - 1)`, the difference of the two (about
/// `-2 (273 + theta) dn / n` for small changes: -5.0e-6 s/m per K at 342 m/s).
pub fn temperature_change_k(n_s_per_m: f64, dn_s_per_m: f64) -> f64 {
    let theta = |n: f64| 273.0 * ((1.0 / (331.4 * n)).powi(2) - 1.0);
    theta(n_s_per_m + dn_s_per_m) - theta(n_s_per_m)
}

/// Parameters of a [`ReferenceFilter`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceFilterConfig {
    /// Reference sender position `y_r` (also the reference point `S_r` of `n_r`), m.
    pub reference_m: Point3<f64>,
    /// Microphones `M_i`, m.
    pub microphones: Vec<Point3<f64>>,
    /// Controller period (the rate of [`ReferenceFilter::advance_tick`]), s.
    pub tick_period_s: f64,
    /// Reference filter period in controller ticks (25 at 20 ms: 2 Hz, Sec. 7.2.2).
    pub period_ticks: u32,
    /// Noise strengths of the channels.
    pub noise: ChannelNoise,
    /// Time model of the turbulence (any order; rescaled to unit STD).
    pub time_model: GaussMarkov,
    /// Random-walk spectral density of `n_r`, (s/m)^2/s.
    pub n_r_pseudo_noise: f64,
    /// Random-walk spectral density of `n_grad`, (s/m^2)^2/s.
    pub n_grad_pseudo_noise: f64,
    /// Prior atmosphere (initial `n_r`, `n_grad`), at any reference point: the filter refers
    /// it to `y_r` ([`InverseSpeedModel::at_reference`], `n_r` moved along the gradient).
    pub prior: InverseSpeedModel,
    /// Model the spatial correlation of the channels' turbulence in `Q` ((6.10)); `false`
    /// treats the channels as independent.
    pub spatially_correlated: bool,
    /// Innovation gate on the reference readings, standard deviations (infinite: none, the
    /// thesis's filter). The sender's position is known, so each reading is predicted to
    /// the turbulence level; a reading whose innovation, after removing the part a common
    /// change of `n_r` explains (the median over the channels of `innovation / distance`,
    /// with three or more readings), exceeds `gate_sigma` times its predicted STD is not
    /// used (a missed echo, a carrier slip, a wrong value) and is counted
    /// ([`ReferenceState::gated_channels`]). Removing the common part keeps a prior
    /// atmosphere that is degrees off, or a temperature step, from being gated.
    pub gate_sigma: f64,
    /// Model error allowed for by the gate, s: the gate is `gate_sigma` times
    /// `sqrt(S + gate_model_error_s^2)`, `S` the innovation variance, so that an atmosphere
    /// whose gradient differs from the prior's by the thesis's 4.4e-6 s/m^2 (a few us on
    /// long rays) is learned rather than gated; gross errors (missed echoes, carrier slips of
    /// 25 us, wrong values) are far beyond it.
    pub gate_model_error_s: f64,
    /// Change detection of the air ([`AtmosphereChange`]): a single update whose
    /// common-mode statistic `|z|` exceeds this many standard deviations is a change
    /// (infinite: no single-update test). See [`ReferenceFilter`], "Changes of the air".
    pub change_sigma: f64,
    /// Allowance `k` of the two-sided CUSUM on the common-mode statistic, standard
    /// deviations: `g+ = max(0, g+ + z - k)`, `g- = max(0, g- - z - k)`.
    pub change_cusum_allowance_sigma: f64,
    /// Threshold `h` of the CUSUM, standard deviations (infinite: no CUSUM). With
    /// `k = 0.5`, `h = 15` the mean time between false alarms of white standard normal
    /// statistics is about 1e7 updates (Siegmund's approximation), two months at 2 Hz; a
    /// persistent shift of one standard deviation is found in about 30 updates.
    pub change_cusum_threshold_sigma: f64,
    /// Updates after the start during which nothing is tested: the filter starts with zero
    /// turbulence states and their steady-state covariance, so the first innovations hold
    /// the whole turbulence (z of 5-12 at the first update on the thesis's NC1).
    pub change_warmup_updates: u64,
    /// After a change, the atmosphere is flagged uncertain
    /// ([`ReferenceState::atmosphere_uncertain`]) until the STD of `n_r` in excess of its
    /// steady-state STD, times the longest reference ray, is below this many seconds, and
    /// [`Self::change_hold_updates`] have passed without a change.
    pub change_settled_s: f64,
    /// Updates after the last change during which the atmosphere stays uncertain: a drift
    /// of the air shows as a change at every update, and between two updates the air moves
    /// on, unseen by the filter.
    pub change_hold_updates: u64,
}

impl ReferenceFilterConfig {
    /// Defaults of the thesis's simulations: 20 ms controller, 2 Hz reference filter, the
    /// 3rd-order time model, pseudo noise 1e-16 (s/m)^2/s and 1e-16 (s/m^2)^2/s (a one-sigma
    /// random walk of sqrt(1e-16 * 3600 s) = 0.6 us/m per hour, about 0.12 K of air
    /// temperature at dn/dT = -5.1e-6 s/(m K)), the Sec. 8.1 atmosphere (n_r = 1/342 s/m,
    /// n_grad = 4.4e-6 s/m^2) as prior, correlated channels, no gate, and the change
    /// detection of [`ReferenceFilter`] ("Changes of the air") with [`DEFAULT_CHANGE_SIGMA`],
    /// [`DEFAULT_CHANGE_CUSUM_ALLOWANCE_SIGMA`], [`DEFAULT_CHANGE_CUSUM_THRESHOLD_SIGMA`],
    /// [`DEFAULT_CHANGE_WARMUP_UPDATES`], [`DEFAULT_CHANGE_SETTLED_S`] and
    /// [`DEFAULT_CHANGE_HOLD_UPDATES`] (it does not fire on the thesis's turbulence).
    pub fn thesis(
        reference_m: Point3<f64>,
        microphones: Vec<Point3<f64>>,
        noise: ChannelNoise,
    ) -> Result<Self> {
        Ok(Self {
            reference_m,
            microphones,
            tick_period_s: 0.02,
            period_ticks: 25,
            noise,
            time_model: GaussMarkov::thesis_third_order(1.0).map_err(turb("time model"))?,
            n_r_pseudo_noise: 1e-16,
            n_grad_pseudo_noise: 1e-16,
            prior: InverseSpeedModel {
                reference_m,
                n_r_s_per_m: 1.0 / 342.0,
                n_grad_s_per_m2: 4.4e-6,
            },
            spatially_correlated: true,
            gate_sigma: f64::INFINITY,
            gate_model_error_s: 0.0,
            change_sigma: DEFAULT_CHANGE_SIGMA,
            change_cusum_allowance_sigma: DEFAULT_CHANGE_CUSUM_ALLOWANCE_SIGMA,
            change_cusum_threshold_sigma: DEFAULT_CHANGE_CUSUM_THRESHOLD_SIGMA,
            change_warmup_updates: DEFAULT_CHANGE_WARMUP_UPDATES,
            change_settled_s: DEFAULT_CHANGE_SETTLED_S,
            change_hold_updates: DEFAULT_CHANGE_HOLD_UPDATES,
        })
    }
}

/// The reference Kalman filter of (7.7): parameters only (immutable), state in
/// [`ReferenceState`].
///
/// # Changes of the air
///
/// The thesis's random walk of `n_r` (pseudo noise 1e-16 (s/m)^2/s, 0.12 K per hour) cannot
/// follow a room's doors, heating cycles or sunlight: a step of the air temperature goes into
/// the turbulence states, which decay, and `n_r` follows over minutes. Each update therefore
/// tests the common mode of its innovations `nu` (three or more ungated readings): with
/// weights `w_i = d_i / S_ii` (`d_i` the reference ray's length, `S_ii` its innovation
/// variance), `z = w^T nu / sqrt(w^T S w)` (`S = H P- H^T + R`) is standard normal while the
/// model holds, and `w^T nu / w^T d` estimates a change of `n_r` at this update (s/m);
/// where the readings do not follow the model (e.g. white noise taken for turbulence), `z`
/// is divided by its running RMS over the updates without a change when that exceeds 1. A
/// change is declared when `|z| > change_sigma` (a step) or when a two-sided CUSUM of `z`
/// passes `change_cusum_threshold_sigma` (a slow drift); the variance of `n_r` is then raised
/// by the estimated change squared plus four times its variance, and the time-varying update
/// moves `n_r` to the readings (a re-initialization of the atmosphere from the reference
/// readings that keeps the turbulence states). The change is reported
/// ([`ReferenceState::last_change`], [`AtmosphereWarning`]) and the atmosphere is
/// flagged uncertain ([`ReferenceState::atmosphere_uncertain`]) until the excess STD of `n_r`
/// over the longest reference ray is below `change_settled_s` and `change_hold_updates`
/// updates have passed without a change (a drift of the air is a change at every update).
/// Nothing is tested during the first `change_warmup_updates` updates. Without a change, the filter
/// is the thesis's (the statistic is computed, nothing else changes).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceFilter {
    config: ReferenceFilterConfig,
    order: usize,
    n: usize,
    /// Transition over one filter period (scaled units).
    f: DMatrix<f64>,
    /// Its transpose.
    ft: DMatrix<f64>,
    /// Process noise over one filter period (scaled units).
    q: DMatrix<f64>,
    /// Measurement matrix (scaled: us per state unit).
    h: DMatrix<f64>,
    /// White measurement variances, us^2.
    r: DVector<f64>,
    /// Steady-state gain.
    k: DMatrix<f64>,
    p_prior_ss: DMatrix<f64>,
    p_post_ss: DMatrix<f64>,
    /// Innovation variances `H P- H^T + R` (diagonal) in the steady state, us^2.
    s_ss: DVector<f64>,
    /// Time-model transition over one controller tick (order x order).
    f_tick: DMatrix<f64>,
    /// Unit-STD output row C of the time model.
    c: DVector<f64>,
    /// Turbulence STD of each reference ray, us.
    sigma_us: DVector<f64>,
    /// The longest reference ray, m.
    max_distance_m: f64,
}

/// The state of a [`ReferenceFilter`] (with preallocated scratch space: updates do not
/// allocate).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceState {
    x: DVector<f64>,
    p: DMatrix<f64>,
    /// Posterior time-model states propagated to the current controller tick.
    xi_now: DVector<f64>,
    steady: bool,
    updates: u64,
    missing_channels: u64,
    gated_channels: u64,
    last_gated_mask: u64,
    /// Per channel: gated at the last update.
    gated: Vec<bool>,
    /// Scratch for the median of the common-mode shifts.
    shifts: Vec<f64>,
    /// CUSUM sums of the change detection, standard deviations.
    cusum_pos: f64,
    cusum_neg: f64,
    /// The common-mode statistic of the last update (0 when not computed).
    last_statistic: f64,
    /// Running mean of `z^2` of the updates without a change (the statistic's scale when
    /// the data do not follow the model), and how many it holds.
    z2_mean: f64,
    z2_count: u64,
    /// The change detected at the last update.
    last_change: Option<AtmosphereChange>,
    /// Changes detected since the start.
    changes: u64,
    /// A change was detected and the atmosphere has not settled yet.
    uncertain: bool,
    /// Update index of the last change.
    last_change_update: u64,
    /// Scratch of the detection: weights per channel, `H^T w`.
    det_w: DVector<f64>,
    det_u: DVector<f64>,
    xp: DVector<f64>,
    innov: DVector<f64>,
    u: DVector<f64>,
    kv: DVector<f64>,
    tmp: DMatrix<f64>,
    tmp_xi: DVector<f64>,
}

impl ReferenceState {
    /// Number of measurement updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// Number of missing channel readings seen.
    pub fn missing_channels(&self) -> u64 {
        self.missing_channels
    }
    /// Number of channel readings rejected by the gate
    /// ([`ReferenceFilterConfig::gate_sigma`]) since the start.
    pub fn gated_channels(&self) -> u64 {
        self.gated_channels
    }
    /// Bit `i` set: channel `i`'s reading was rejected by the gate at the last update
    /// (channels 64 and above are counted in [`Self::gated_channels`] only).
    pub fn last_gated_mask(&self) -> u64 {
        self.last_gated_mask
    }
    /// Whether the filter is running on its fixed steady-state gain.
    pub fn is_steady(&self) -> bool {
        self.steady
    }
    /// The change of the air detected at the last update, if any.
    pub fn last_change(&self) -> Option<AtmosphereChange> {
        self.last_change
    }
    /// Changes of the air detected since the start.
    pub fn changes(&self) -> u64 {
        self.changes
    }
    /// The common-mode statistic `z` of the last update, standard deviations (0 when it
    /// was not computed: fewer than three readings, or detection off).
    pub fn last_change_statistic(&self) -> f64 {
        self.last_statistic
    }
    /// A change of the air was detected and the atmosphere has not settled since
    /// ([`ReferenceFilterConfig::change_settled_s`]).
    pub fn atmosphere_uncertain(&self) -> bool {
        self.uncertain
    }
}

impl ReferenceFilter {
    /// Builds the filter: discretization (Van Loan), spatial correlation ((6.10)) and the
    /// steady-state gain (DARE).
    ///
    /// # Errors
    /// Invalid parameters ([`EstimationError::OutOfRange`], [`EstimationError::NonFinitePoint`],
    /// no microphones, a microphone at the reference), or a failing DARE.
    pub fn new(mut config: ReferenceFilterConfig) -> Result<Self> {
        positive("tick_period_s", config.tick_period_s)?;
        if config.period_ticks == 0 {
            return Err(EstimationError::OutOfRange {
                name: "period_ticks",
                value: 0.0,
                accepted: "[1, inf)",
            });
        }
        non_negative("n_r_pseudo_noise", config.n_r_pseudo_noise)?;
        non_negative("n_grad_pseudo_noise", config.n_grad_pseudo_noise)?;
        if config.gate_sigma.is_nan() || config.gate_sigma <= 0.0 {
            return Err(EstimationError::OutOfRange {
                name: "gate_sigma",
                value: config.gate_sigma,
                accepted: "(0, inf]",
            });
        }
        non_negative("gate_model_error_s", config.gate_model_error_s)?;
        for (name, v) in [
            ("change_sigma", config.change_sigma),
            (
                "change_cusum_threshold_sigma",
                config.change_cusum_threshold_sigma,
            ),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(EstimationError::OutOfRange {
                    name,
                    value: v,
                    accepted: "(0, inf]",
                });
            }
        }
        non_negative(
            "change_cusum_allowance_sigma",
            config.change_cusum_allowance_sigma,
        )?;
        positive("change_settled_s", config.change_settled_s)?;
        positive("prior.n_r_s_per_m", config.prior.n_r_s_per_m)?;
        if !config.prior.n_grad_s_per_m2.is_finite() {
            return Err(EstimationError::OutOfRange {
                name: "prior.n_grad_s_per_m2",
                value: config.prior.n_grad_s_per_m2,
                accepted: "finite",
            });
        }
        finite_points("reference sender", &[config.reference_m])?;
        finite_points("microphone", &config.microphones)?;
        finite_points("prior.reference_m", &[config.prior.reference_m])?;
        // The filter's n_r is the inverse speed at y_r: a prior referred elsewhere (e.g. a
        // thermometer's atmosphere) is moved along its gradient, not relabelled.
        config.prior = config.prior.at_reference(config.reference_m);
        let m = config.microphones.len();
        if m == 0 {
            return Err(EstimationError::DimensionMismatch {
                what: "microphones of the reference filter (at least)",
                expected: 1,
                got: 0,
            });
        }
        let yr = config.reference_m;
        for (i, mic) in config.microphones.iter().enumerate() {
            let d = (mic - yr).norm();
            if d < 1e-6 {
                return Err(EstimationError::DegenerateGeometry {
                    sender: [yr.x, yr.y, yr.z],
                    microphone: i,
                    distance_m: d,
                });
            }
        }
        let tm = config
            .time_model
            .with_std(1.0)
            .map_err(turb("time model"))?;
        let p_ord = tm.order();
        let n = 2 + p_ord * m;
        let t_ref = config.tick_period_s * config.period_ticks as f64;

        // Continuous model of one unit-STD channel, discretized.
        let a = tm.a().clone();
        let bbt = tm.b() * tm.b().transpose();
        let dn = van_loan(&a, &bbt, t_ref).map_err(lti("reference time model (Van Loan)"))?;
        let f_tick =
            expm(&(&a * config.tick_period_s)).map_err(lti("reference tick transition"))?;

        // Spatial correlation of the reference rays.
        let rays: Vec<Ray> = config
            .microphones
            .iter()
            .map(|mic| Ray::new(yr, *mic))
            .collect();
        let mut rho = DMatrix::identity(m, m);
        if config.spatially_correlated {
            let cov = covariance_matrix(config.noise.kernel(), &rays);
            for i in 0..m {
                for j in 0..m {
                    rho[(i, j)] = cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt();
                }
            }
        }

        let mut f = DMatrix::identity(n, n);
        let mut q = DMatrix::zeros(n, n);
        let unit2 = TIME_UNIT_S * TIME_UNIT_S;
        q[(0, 0)] = config.n_r_pseudo_noise * t_ref / unit2;
        q[(1, 1)] = config.n_grad_pseudo_noise * t_ref / unit2;
        for i in 0..m {
            let oi = 2 + p_ord * i;
            f.view_mut((oi, oi), (p_ord, p_ord)).copy_from(&dn.ad);
            for j in 0..m {
                let oj = 2 + p_ord * j;
                q.view_mut((oi, oj), (p_ord, p_ord))
                    .copy_from(&(&dn.qd * rho[(i, j)]));
            }
        }
        let c = DVector::from_iterator(p_ord, tm.c().iter().copied());
        let mut h = DMatrix::zeros(m, n);
        let mut r = DVector::zeros(m);
        let mut sigma_us = DVector::zeros(m);
        for (i, mic) in config.microphones.iter().enumerate() {
            let d = (mic - yr).norm();
            h[(i, 0)] = d;
            h[(i, 1)] = 0.5 * d * (mic.z - yr.z);
            let s = config.noise.turbulence_variance_s2(d).sqrt() / TIME_UNIT_S;
            sigma_us[i] = s;
            for k in 0..p_ord {
                h[(i, 2 + p_ord * i + k)] = s * c[k];
            }
            // A white floor of 1e-3 of the channel's turbulence STD keeps the DARE regular for
            // noise models without white parts (the tracker's): with R six orders below the
            // turbulence the doubling failed or stalled for one installation in three.
            r[i] = (config.noise.white_variance_s2(d) / unit2)
                .max(1e-6 * s * s)
                .max(1e-12);
        }
        let kf = kalman_discrete(&f, &h, &q, &DMatrix::from_diagonal(&r))
            .map_err(lti("reference filter steady-state gain (DARE)"))?;
        let s_ss = DVector::from_iterator(
            m,
            (0..m).map(|i| (h.row(i) * &kf.p_prior * h.row(i).transpose())[(0, 0)] + r[i]),
        );
        let max_distance_m = (0..m).map(|i| h[(i, 0)]).fold(0.0, f64::max);
        Ok(Self {
            s_ss,
            max_distance_m,
            order: p_ord,
            n,
            ft: f.transpose(),
            f,
            q,
            h,
            r,
            k: kf.gain,
            p_prior_ss: kf.p_prior,
            p_post_ss: kf.p_posterior,
            f_tick,
            c,
            sigma_us,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ReferenceFilterConfig {
        &self.config
    }
    /// Number of states `2 + order * microphones`.
    pub fn n_states(&self) -> usize {
        self.n
    }
    /// Number of microphones (channels).
    pub fn n_channels(&self) -> usize {
        self.config.microphones.len()
    }
    /// Filter period, s.
    pub fn period_s(&self) -> f64 {
        self.config.tick_period_s * self.config.period_ticks as f64
    }
    /// Steady-state gain (scaled units: states per us), rows = states.
    pub fn steady_state_gain(&self) -> &DMatrix<f64> {
        &self.k
    }
    /// Steady-state a-priori covariance (scaled units).
    pub fn steady_state_prior_covariance(&self) -> &DMatrix<f64> {
        &self.p_prior_ss
    }
    /// The discrete model the gain is designed for, in the same scaled units: transition `F`
    /// and process noise `Q` over one filter period, measurement matrix `H` (us per state
    /// unit) and the white measurement variances `R` (us^2, diagonal), so that a caller can
    /// check [`Self::steady_state_gain`] against its own Riccati recursion.
    pub fn scaled_model(&self) -> (&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>, &DVector<f64>) {
        (&self.f, &self.q, &self.h, &self.r)
    }

    /// The initial state: the prior atmosphere, zero turbulence, steady-state covariance.
    pub fn initial_state(&self) -> ReferenceState {
        let n = self.n;
        let m = self.n_channels();
        let mut x = DVector::zeros(n);
        x[0] = self.config.prior.n_r_s_per_m / TIME_UNIT_S;
        x[1] = self.config.prior.n_grad_s_per_m2 / TIME_UNIT_S;
        ReferenceState {
            x,
            p: self.p_post_ss.clone(),
            xi_now: DVector::zeros(self.order * m),
            steady: true,
            updates: 0,
            missing_channels: 0,
            gated_channels: 0,
            last_gated_mask: 0,
            gated: vec![false; m],
            shifts: Vec::with_capacity(m),
            cusum_pos: 0.0,
            cusum_neg: 0.0,
            last_statistic: 0.0,
            z2_mean: 1.0,
            z2_count: 0,
            last_change: None,
            changes: 0,
            uncertain: false,
            last_change_update: 0,
            det_w: DVector::zeros(m),
            det_u: DVector::zeros(n),
            xp: DVector::zeros(n),
            innov: DVector::zeros(m),
            u: DVector::zeros(n),
            kv: DVector::zeros(n),
            tmp: DMatrix::zeros(n, n),
            tmp_xi: DVector::zeros(self.order),
        }
    }

    /// One filter period: prediction by `F` and the measurement update with the TOFs
    /// `tof_s` (s, one per microphone; `None` = missing). Non-finite readings count as
    /// missing. Does not allocate.
    ///
    /// # Errors
    /// [`EstimationError::DimensionMismatch`] if `tof_s` has the wrong length.
    pub fn update(&self, state: &mut ReferenceState, tof_s: &[Option<f64>]) -> Result<()> {
        let m = self.n_channels();
        if tof_s.len() != m {
            return Err(EstimationError::DimensionMismatch {
                what: "reference TOF readings per microphone",
                expected: m,
                got: tof_s.len(),
            });
        }
        let present = |v: &Option<f64>| v.is_some_and(f64::is_finite);
        state.missing_channels += tof_s.iter().filter(|v| !present(v)).count() as u64;
        state.xp.gemv(1.0, &self.f, &state.x, 0.0);
        state.gated.iter_mut().for_each(|g| *g = false);
        state.last_gated_mask = 0;
        state.last_change = None;
        state.last_statistic = 0.0;
        // The a-priori covariance is needed off the steady state, and for the gate and the
        // change detection.
        let mut prior_computed = false;
        let detect = self.config.change_sigma.is_finite()
            || self.config.change_cusum_threshold_sigma.is_finite();
        if (self.config.gate_sigma.is_finite() || detect) && !state.steady {
            self.predict_covariance(state);
            prior_computed = true;
        }
        if self.config.gate_sigma.is_finite() {
            self.gate(state, tof_s, prior_computed);
        }
        if detect && let Some(inflation) = self.detect_change(state, tof_s, prior_computed) {
            // A change of the air: its size is unknown beyond this update's evidence, so
            // the variance of n_r is raised by it (a jump of the random walk) and the
            // time-varying update lets n_r take the common part of the innovations.
            if !prior_computed {
                self.predict_covariance(state);
                prior_computed = true;
            }
            state.p[(0, 0)] += inflation;
            state.steady = false;
        }
        let all = tof_s
            .iter()
            .zip(&state.gated)
            .all(|(v, g)| present(v) && !g);
        if all && state.steady {
            for (i, v) in tof_s.iter().enumerate() {
                let z = v.unwrap_or(0.0) / TIME_UNIT_S;
                state.innov[i] = z - row_dot(&self.h, i, &state.xp);
            }
            state.x.copy_from(&state.xp);
            state.x.gemv(1.0, &self.k, &state.innov, 1.0);
        } else {
            // Time-varying update: P- = F P F^T + Q, then sequential Joseph-form updates.
            if !prior_computed {
                self.predict_covariance(state);
            }
            state.x.copy_from(&state.xp);
            for (i, v) in tof_s.iter().enumerate() {
                let Some(z) = v.filter(|z| z.is_finite() && !state.gated[i]) else {
                    continue;
                };
                let z = z / TIME_UNIT_S;
                // u = P h^T, s = h P h^T + r
                for a in 0..self.n {
                    state.u[a] = (0..self.n).map(|b| state.p[(a, b)] * self.h[(i, b)]).sum();
                }
                let s = row_dot(&self.h, i, &state.u) + self.r[i];
                let nu = z - row_dot(&self.h, i, &state.x);
                state.kv.copy_from(&state.u);
                state.kv /= s;
                state.x.axpy(nu, &state.kv, 1.0);
                // Joseph form for a scalar update: P - K u^T - u K^T + s K K^T.
                state.p.ger(-1.0, &state.kv, &state.u, 1.0);
                state.p.ger(-1.0, &state.u, &state.kv, 1.0);
                state.p.ger(s, &state.kv, &state.kv, 1.0);
            }
            if all {
                let diff = state
                    .p
                    .iter()
                    .zip(self.p_post_ss.iter())
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                if diff <= 1e-6 * self.p_post_ss.norm() {
                    state.p.copy_from(&self.p_post_ss);
                    state.steady = true;
                }
            } else {
                state.steady = false;
            }
        }
        if state.uncertain {
            let excess = (state.p[(0, 0)] - self.p_post_ss[(0, 0)]).max(0.0).sqrt();
            let held = state.updates - state.last_change_update < self.config.change_hold_updates;
            if !held && excess * self.max_distance_m * TIME_UNIT_S <= self.config.change_settled_s {
                state.uncertain = false;
            }
        }
        let nxi = self.order * m;
        state.xi_now.copy_from(&state.x.rows(2, nxi));
        state.updates += 1;
        Ok(())
    }

    /// The change detection (see the type's docs, "Changes of the air"): the common-mode
    /// statistic `z` of the present, ungated readings (three or more), the single-update
    /// test and the CUSUM. Returns the variance (scaled units) to add to `n_r`'s on a change.
    /// `state.p` holds `P-` when `prior_computed`, else the steady-state `P-` is used.
    fn detect_change(
        &self,
        state: &mut ReferenceState,
        tof_s: &[Option<f64>],
        prior_computed: bool,
    ) -> Option<f64> {
        let n = self.n;
        let mut count = 0;
        let (mut num, mut den_h) = (0.0, 0.0);
        let mut white = 0.0;
        for (i, v) in tof_s.iter().enumerate() {
            state.det_w[i] = 0.0;
            let Some(z) = v.filter(|z| z.is_finite() && !state.gated[i]) else {
                continue;
            };
            let s_ii = if prior_computed {
                let mut s = self.r[i];
                for a in 0..n {
                    let pa: f64 = (0..n).map(|b| state.p[(a, b)] * self.h[(i, b)]).sum();
                    s += self.h[(i, a)] * pa;
                }
                s
            } else {
                self.s_ss[i]
            };
            let nu = z / TIME_UNIT_S - row_dot(&self.h, i, &state.xp);
            let w = self.h[(i, 0)] / s_ii;
            state.det_w[i] = w;
            num += w * nu;
            den_h += w * self.h[(i, 0)];
            white += w * w * self.r[i];
            count += 1;
        }
        if count < 3 || !den_h.is_finite() || den_h <= 0.0 {
            return None;
        }
        // var(w^T nu) = u^T P- u + sum w_i^2 r_i with u = H^T w.
        for a in 0..n {
            state.det_u[a] = (0..self.n_channels())
                .map(|i| self.h[(i, a)] * state.det_w[i])
                .sum();
        }
        let p = if prior_computed {
            &state.p
        } else {
            &self.p_prior_ss
        };
        let mut var = white;
        for a in 0..n {
            let pa: f64 = (0..n).map(|b| p[(a, b)] * state.det_u[b]).sum();
            var += state.det_u[a] * pa;
        }
        if !(var.is_finite() && var > 0.0 && num.is_finite()) {
            return None;
        }
        // The statistic in units of its own running RMS when that exceeds 1: where the
        // readings do not follow the model (white noise taken for turbulence, say), `z` is
        // not standard normal, and one scale keeps the tests' false-alarm rates.
        let z_model = num / var.sqrt();
        let z = z_model / state.z2_mean.max(1.0).sqrt();
        state.last_statistic = z;
        let warm = state.updates >= self.config.change_warmup_updates;
        let learn = |state: &mut ReferenceState| {
            state.z2_count += 1;
            let nn = state.z2_count.min(Z2_MEAN_UPDATES) as f64;
            state.z2_mean += (z_model * z_model - state.z2_mean) / nn;
        };
        if !warm {
            // The first two updates hold the start's turbulence (zero states).
            if state.updates >= 2 {
                learn(state);
            }
            return None;
        }
        let k = self.config.change_cusum_allowance_sigma;
        state.cusum_pos = (state.cusum_pos + z - k).max(0.0);
        state.cusum_neg = (state.cusum_neg - z - k).max(0.0);
        let single = z.abs() > self.config.change_sigma;
        let cusum = state.cusum_pos.max(state.cusum_neg) > self.config.change_cusum_threshold_sigma;
        if !(single || cusum) {
            learn(state);
            return None;
        }
        state.cusum_pos = 0.0;
        state.cusum_neg = 0.0;
        let shift = num / den_h;
        let sigma = var.sqrt() / den_h;
        let n_r = state.xp[0] * TIME_UNIT_S;
        state.last_change = Some(AtmosphereChange {
            update: state.updates,
            shift_s_per_m: shift * TIME_UNIT_S,
            temperature_change_k: temperature_change_k(n_r, shift * TIME_UNIT_S),
            statistic_sigma: z,
            by_cusum: !single,
        });
        state.changes += 1;
        state.uncertain = true;
        state.last_change_update = state.updates;
        // The jump's variance: its estimate squared plus a margin of two standard
        // deviations (a CUSUM alarm comes after part of the change went into the
        // turbulence states, so this update shows less than all of it).
        Some(shift * shift + 4.0 * sigma * sigma)
    }

    /// `P- = F P F^T + Q` into `state.p` (explicit loops: `gemm` packs through a heap
    /// buffer).
    fn predict_covariance(&self, state: &mut ReferenceState) {
        let n = self.n;
        for a in 0..n {
            for b in 0..n {
                state.tmp[(a, b)] = (0..n).map(|c| self.f[(a, c)] * state.p[(c, b)]).sum();
            }
        }
        for a in 0..n {
            for b in 0..n {
                state.p[(a, b)] = (0..n)
                    .map(|c| state.tmp[(a, c)] * self.ft[(c, b)])
                    .sum::<f64>()
                    + self.q[(a, b)];
            }
        }
    }

    /// The gate of [`ReferenceFilterConfig::gate_sigma`]: marks the readings whose innovation
    /// (against the prediction `state.xp`), less the common change of `n_r` (the median of
    /// `innovation / distance` over three or more readings), is beyond the gate. `state.p`
    /// holds `P-` when `prior_computed`, else the steady-state innovation variances are used.
    fn gate(&self, state: &mut ReferenceState, tof_s: &[Option<f64>], prior_computed: bool) {
        let m = self.n_channels();
        state.shifts.clear();
        for (i, v) in tof_s.iter().enumerate() {
            if let Some(z) = v.filter(|z| z.is_finite()) {
                let nu = z / TIME_UNIT_S - row_dot(&self.h, i, &state.xp);
                state.innov[i] = nu;
                // h[(i, 0)] is the distance to the microphone (> 1e-6 m, checked in new).
                state.shifts.push(nu / self.h[(i, 0)]);
            }
        }
        let common = if state.shifts.len() >= 3 {
            state.shifts.sort_unstable_by(f64::total_cmp);
            let n = state.shifts.len();
            if n % 2 == 1 {
                state.shifts[n / 2]
            } else {
                0.5 * (state.shifts[n / 2 - 1] + state.shifts[n / 2])
            }
        } else {
            0.0
        };
        let g2 = self.config.gate_sigma * self.config.gate_sigma;
        let allowance = (self.config.gate_model_error_s / TIME_UNIT_S).powi(2);
        for (i, v) in tof_s.iter().enumerate().take(m) {
            if !v.is_some_and(f64::is_finite) {
                continue;
            }
            let s = if prior_computed {
                for a in 0..self.n {
                    state.u[a] = (0..self.n).map(|b| state.p[(a, b)] * self.h[(i, b)]).sum();
                }
                row_dot(&self.h, i, &state.u) + self.r[i]
            } else {
                self.s_ss[i]
            };
            let rho = state.innov[i] - self.h[(i, 0)] * common;
            // A NaN residual (overflowing reading) is gated too.
            let inside = (rho * rho).partial_cmp(&(g2 * (s + allowance)));
            if !matches!(
                inside,
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            ) {
                state.gated[i] = true;
                state.gated_channels += 1;
                if i < 64 {
                    state.last_gated_mask |= 1 << i;
                }
            }
        }
    }

    /// Advances the prediction of the turbulence states by one controller tick (between
    /// filter updates). Does not allocate.
    pub fn advance_tick(&self, state: &mut ReferenceState) {
        let p = self.order;
        for i in 0..self.n_channels() {
            let mut blk = state.xi_now.rows_mut(p * i, p);
            state.tmp_xi.gemv(1.0, &self.f_tick, &blk, 0.0);
            blk.copy_from(&state.tmp_xi);
        }
    }

    /// Sets the inverse sound speed `n_r` (s/m) at the reference point, keeping `n_grad`,
    /// the turbulence states and the covariance: for installations whose atmosphere comes
    /// from a thermometer instead of a reference sender (`n_r = 1/c(T)`, (1.4)).
    ///
    /// # Errors
    /// [`EstimationError::OutOfRange`] unless `n_r_s_per_m` is finite and in (1/1000, 1/100)
    /// s/m (sound speeds 100-1000 m/s).
    pub fn set_inverse_speed(&self, state: &mut ReferenceState, n_r_s_per_m: f64) -> Result<()> {
        if !(n_r_s_per_m.is_finite() && n_r_s_per_m > 1e-3 && n_r_s_per_m < 1e-2) {
            return Err(EstimationError::OutOfRange {
                name: "n_r_s_per_m",
                value: n_r_s_per_m,
                accepted: "(0.001, 0.01) s/m (sound speeds 100-1000 m/s)",
            });
        }
        state.x[0] = n_r_s_per_m / TIME_UNIT_S;
        Ok(())
    }

    /// The current atmosphere estimate (`n_r`, `n_grad` at the reference point `y_r`).
    pub fn atmosphere(&self, state: &ReferenceState) -> InverseSpeedModel {
        InverseSpeedModel {
            reference_m: self.config.reference_m,
            n_r_s_per_m: state.x[0] * TIME_UNIT_S,
            n_grad_s_per_m2: state.x[1] * TIME_UNIT_S,
        }
    }

    /// The turbulence estimate `eta_ri` (s) of microphone `mic` at the last update.
    pub fn eta_s(&self, state: &ReferenceState, mic: usize) -> f64 {
        let p = self.order;
        let xi = state.x.rows(2 + p * mic, p);
        self.sigma_us[mic] * xi.dot(&self.c) * TIME_UNIT_S
    }

    /// The turbulence prediction `eta_ri` (s) of microphone `mic` at the current controller
    /// tick (the last update propagated by [`Self::advance_tick`]).
    pub fn eta_now_s(&self, state: &ReferenceState, mic: usize) -> f64 {
        let p = self.order;
        let xi = state.xi_now.rows(p * mic, p);
        self.sigma_us[mic] * xi.dot(&self.c) * TIME_UNIT_S
    }

    /// Error variance of `eta_ri` (s^2) of microphone `mic` under the current covariance.
    pub fn eta_error_variance_s2(&self, state: &ReferenceState, mic: usize) -> f64 {
        let p = self.order;
        let o = 2 + p * mic;
        let mut v = 0.0;
        for a in 0..p {
            for b in 0..p {
                v += self.c[a] * state.p[(o + a, o + b)] * self.c[b];
            }
        }
        v * self.sigma_us[mic] * self.sigma_us[mic] * TIME_UNIT_S * TIME_UNIT_S
    }

    /// Posterior covariance of (`n_r` (s/m), `n_grad` (s/m^2)) under the current
    /// covariance: `[[var n_r, cov], [cov, var n_grad]]`, (s/m)^2, s^2/m^3, (s/m^2)^2.
    pub fn atmosphere_covariance(&self, state: &ReferenceState) -> nalgebra::Matrix2<f64> {
        let u2 = TIME_UNIT_S * TIME_UNIT_S;
        nalgebra::Matrix2::new(
            state.p[(0, 0)].max(0.0),
            state.p[(0, 1)],
            state.p[(1, 0)],
            state.p[(1, 1)].max(0.0),
        ) * u2
    }

    /// The part of [`Self::atmosphere_covariance`] above its steady state (the positive
    /// part of the difference): what changes of the air, or missing readings, have added.
    /// Zero on the steady state.
    pub fn atmosphere_excess_covariance(&self, state: &ReferenceState) -> nalgebra::Matrix2<f64> {
        let u2 = TIME_UNIT_S * TIME_UNIT_S;
        let ss = &self.p_post_ss;
        let d = nalgebra::Matrix2::new(
            state.p[(0, 0)] - ss[(0, 0)],
            0.5 * (state.p[(0, 1)] + state.p[(1, 0)] - ss[(0, 1)] - ss[(1, 0)]),
            0.5 * (state.p[(0, 1)] + state.p[(1, 0)] - ss[(0, 1)] - ss[(1, 0)]),
            state.p[(1, 1)] - ss[(1, 1)],
        );
        let e = d.symmetric_eigen();
        let mut out = nalgebra::Matrix2::zeros();
        for k in 0..2 {
            let l = e.eigenvalues[k];
            if l > 0.0 {
                let v = e.eigenvectors.column(k);
                out += v * v.transpose() * l;
            }
        }
        out * u2
    }

    /// Posterior STD of `n_r` (s/m) and `n_grad` (s/m^2) under the current covariance.
    pub fn parameter_std(&self, state: &ReferenceState) -> (f64, f64) {
        (
            state.p[(0, 0)].max(0.0).sqrt() * TIME_UNIT_S,
            state.p[(1, 1)].max(0.0).sqrt() * TIME_UNIT_S,
        )
    }
}

/// `H[i, :] . v` without temporaries.
#[inline]
fn row_dot(h: &DMatrix<f64>, i: usize, v: &DVector<f64>) -> f64 {
    (0..h.ncols()).map(|j| h[(i, j)] * v[j]).sum()
}
