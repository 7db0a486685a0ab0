//! Covariance analysis of the linearized estimator, thesis Sec. 8.3.2, and the sensor-fusion
//! margin times of Sec. 8.3.3 (Fig. 8.12), as docs/reproduction.md reads them.
//!
//! Setting: a static sender at the circle centre, microphones along the axes, so the three
//! axes decouple and each axis sees one channel: `z = e + n + w` (position units), with
//!
//! - `n`: the 3rd-order turbulence noise of Sec. 6.2.1 with STD `noise_std_m` (0.1 mm),
//! - `w`: white noise (the NC1 background and reverberation at 1 m: 9.7 um),
//! - `e`: the kinematic error, whose acceleration is a white-noise-driven 2nd-order system
//!   `G(s) = w_s^2 / (s^2 + 2 zeta w_s s + w_s^2)` with a 30 dB resonance peak at the
//!   trajectory frequency `f_s` (`zeta` from `1/(2 zeta sqrt(1 - zeta^2)) = 10^(30/20)`), its
//!   output STD equal to the RMS acceleration `A w_s^2 / sqrt(2)` of a sinusoid of amplitude
//!   `A = 2 mm`.
//!
//! The *suboptimal* filter is the thesis's double integrator with `q_a` from the RMS rule
//! (`q_a = qa_scale * (A w_s^2)^2 / 2 * 1 s`, [`crate::model`]) and `R = noise_std^2 +
//! white_std^2`, run with its steady-state gain (DARE). Its true error covariance is the
//! stationary solution of the discrete Lyapunov equation of the filter-error dynamics
//! augmented with the noise and acceleration models (Sec. 8.3.2 steps 1-3), all discretized
//! exactly (Van Loan) at `Ts`. The *optimal* filter is the steady-state Kalman filter of the
//! full model (7 states). Both report the STD of the a-posteriori position error.
//!
//! Fusion margins (Sec. 8.3.3): from the steady state, the position (B curve) or position and
//! velocity (A curve) rows and columns of both the filter covariance and the true error
//! covariance are zeroed (an exact fix), then both are propagated with the time-varying gain;
//! the margin is the time until the error STD first exceeds 0.033 mm.
//!
//! Internal units: millimetres and seconds (well-conditioned Lyapunov/Riccati equations).
//!
//! # Results against the thesis
//!
//! `cargo test -p ultrapose-estimation --release --test covariance -- --nocapture` prints
//! them; `ultrapose covariance-analysis --trajectory tc1 --optimal --fusion` shows one case.
//!
//! | case (STD of one axis, mm)          | ours   | thesis |
//! |-------------------------------------|--------|--------|
//! | TC1                                 | 0.105  | 0.11   |
//! | TC2                                 | 0.107  | 0.095  |
//! | TC4                                 | 0.101  | 0.11   |
//! | TC1, `q_a` x 10                     | 0.102  | 0.10   |
//! | TC1, noise 0.2 mm                   | 0.214  | 0.23   |
//! | TC1, "a tenth of the acceleration": `q_a` x 0.1 / x 0.01 | 0.116 / 0.178 | 0.29 |
//! | TC1 optimal filter                  | 0.099  | 0.067  |
//! | TC2 optimal filter                  | 0.076  | 0.022  |
//! | fusion margin TC1, position / position+velocity (s) | 0.54 / 1.08 | 0.5 / 2 |
//! | fusion margin TC2, position / position+velocity (s) | 2.04 / 5.42 | 2.5 / 10 |
//!
//! The five cases the thesis presents as robust agree within 13 %. The Lyapunov result is
//! cross-checked by a Monte Carlo simulation of the same linear model (tests: 0.104 vs
//! 0.105 mm). Differences:
//!
//! - *Too narrow a filter* (0.29 mm in the thesis): the phrase can mean `q_a / 10` or, with
//!   `q_a` an acceleration variance, `q_a / 100`; we print both. Our filter degrades more
//!   gently; the result depends on the shape of the error spectrum around `f_s` and on how
//!   the filter's `R` is set, neither of which the thesis states. The thesis itself calls the
//!   narrow-filter case sensitive (it recommends overestimating `f_f`).
//! - *Optimal filter*: the thesis warns that it "is highly sensitive to the error model"; with
//!   the 3rd-order noise (bandwidth about 0.03 Hz) overlapping the 30 dB resonance at 0.02 Hz
//!   we find only 6 % gain on TC1 and 29 % on TC2 (thesis 40 % and 77 %). A narrower noise
//!   spectrum or a different reading of the noise model's poles (Hz vs rad/s, see
//!   `ultrapose_turbulence::time`) would separate noise and error better; with the
//!   turbulence crate's reading, which reproduces the thesis's 0.03-0.05 Hz noise bandwidth,
//!   this is what the model gives.
//! - *Fusion margins*: the position-only margins agree (0.54 vs 0.5 s, 2.0 vs 2.5 s); the
//!   position-and-velocity margins are about half the thesis's (read from Fig. 8.12). The
//!   ratio TC2/TC1 is 3.8 and 5.0 (thesis: about 5).

use nalgebra::{DMatrix, DVector};
use ultrapose_lti::{kalman_discrete, lyap_discrete, van_loan};
use ultrapose_turbulence::time::GaussMarkov;

use crate::error::{EstimationError, Result, lti, non_negative, positive, turb};
use crate::model::QA_CORRELATION_TIME_S;

/// The margin of Sec. 8.3.3: 0.1 mm with 99.7 % probability, i.e. an STD of 0.033 mm.
pub const FUSION_MARGIN_STD_M: f64 = 0.033e-3;

/// Parameters of the covariance analysis of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct CovarianceAnalysisConfig {
    /// Trajectory (and kinematic error) frequency `f_s`, Hz.
    pub trajectory_frequency_hz: f64,
    /// Filter sample period `Ts`, s.
    pub sample_period_s: f64,
    /// STD of the time-correlated measurement noise, m (0.1 mm, Sec. 8.3.1).
    pub noise_std_m: f64,
    /// STD of the white measurement noise, m.
    pub white_std_m: f64,
    /// Time model of the correlated noise (thesis 3rd-order fit).
    pub time_model: GaussMarkov,
    /// Amplitude of the sinusoid whose RMS acceleration sets the kinematic error model, m.
    pub error_amplitude_m: f64,
    /// Resonance peak of the acceleration model, dB (30).
    pub resonance_peak_db: f64,
    /// Factor on the filter's `q_a` relative to the RMS rule (1: the thesis's choice).
    pub qa_scale: f64,
}

impl CovarianceAnalysisConfig {
    /// The thesis's setting for a trajectory frequency `f_s` (Hz): 20 ms, 0.1 mm 3rd-order
    /// noise, NC1 white parts at 1 m (sqrt(0.02^2 + 0.02^2) us at 342 m/s = 9.7 um), 2 mm,
    /// 30 dB, `qa_scale` 1.
    pub fn thesis(trajectory_frequency_hz: f64) -> Result<Self> {
        Ok(Self {
            trajectory_frequency_hz,
            sample_period_s: 0.02,
            noise_std_m: 0.1e-3,
            white_std_m: (2.0f64).sqrt() * 0.02e-6 * 342.0,
            time_model: GaussMarkov::thesis_third_order(1.0).map_err(turb("time model"))?,
            error_amplitude_m: 2e-3,
            resonance_peak_db: 30.0,
            qa_scale: 1.0,
        })
    }
    /// The thesis's trajectories by name: `tc1`/`tc3` 0.02 Hz, `tc2` 0.004 Hz, `tc4` 0.1 Hz.
    pub fn for_trajectory(name: &str) -> Result<Self> {
        let f = match name.to_ascii_lowercase().as_str() {
            "tc1" | "tc3" => 0.02,
            "tc2" => 0.004,
            "tc4" => 0.1,
            _ => {
                return Err(EstimationError::OutOfRange {
                    name: "trajectory (tc1, tc2, tc3, tc4)",
                    value: f64::NAN,
                    accepted: "tc1 | tc2 | tc3 | tc4",
                });
            }
        };
        Self::thesis(f)
    }
    fn check(&self) -> Result<()> {
        positive("trajectory_frequency_hz", self.trajectory_frequency_hz)?;
        positive("sample_period_s", self.sample_period_s)?;
        positive("noise_std_m", self.noise_std_m)?;
        non_negative("white_std_m", self.white_std_m)?;
        positive("error_amplitude_m", self.error_amplitude_m)?;
        positive("resonance_peak_db", self.resonance_peak_db)?;
        positive("qa_scale", self.qa_scale)?;
        if self.white_std_m == 0.0 {
            // The optimal filter's DARE needs a white part; tiny is fine.
            return Err(EstimationError::OutOfRange {
                name: "white_std_m",
                value: 0.0,
                accepted: "(0, inf)",
            });
        }
        Ok(())
    }
    /// RMS acceleration of the kinematic error model, m/s^2: `A w_s^2 / sqrt(2)`.
    pub fn rms_acceleration_m_per_s2(&self) -> f64 {
        let w = std::f64::consts::TAU * self.trajectory_frequency_hz;
        self.error_amplitude_m * w * w / std::f64::consts::SQRT_2
    }
    /// The filter's `q_a`, m^2/s^3: `qa_scale * a_rms^2 * 1 s`.
    pub fn qa_m2_per_s3(&self) -> f64 {
        self.qa_scale * self.rms_acceleration_m_per_s2().powi(2) * QA_CORRELATION_TIME_S
    }
    /// Damping ratio of the acceleration model for the resonance peak.
    pub fn damping_ratio(&self) -> f64 {
        // 1/(2 z sqrt(1-z^2)) = g  <=>  z^2 = (1 - sqrt(1 - 1/g^2)) / 2
        let g = 10f64.powf(self.resonance_peak_db / 20.0);
        if g <= 1.0 {
            return std::f64::consts::FRAC_1_SQRT_2;
        }
        ((1.0 - (1.0 - 1.0 / (g * g)).sqrt()) / 2.0).sqrt()
    }
}

/// The discretized augmented model of one axis (mm, s).
#[derive(Debug, Clone)]
struct Augmented {
    /// Transition of [e, e_dot, s (2), xi (p)].
    ad: DMatrix<f64>,
    /// Its process noise.
    qd: DMatrix<f64>,
    /// Noise output row (mm) over the xi states.
    c_n: DVector<f64>,
    /// White measurement variance, mm^2.
    r_white: f64,
    /// Filter's measurement variance, mm^2.
    r_filter: f64,
    /// Filter's F and Q (2x2).
    f: DMatrix<f64>,
    q_f: DMatrix<f64>,
    p: usize,
}

fn augmented(c: &CovarianceAnalysisConfig) -> Result<Augmented> {
    c.check()?;
    let ts = c.sample_period_s;
    let w = std::f64::consts::TAU * c.trajectory_frequency_hz;
    let zeta = c.damping_ratio();
    // Acceleration generator in mm/s^2: s' = [[0, 1], [-w^2, -2 z w]] s + [0; 1] u,
    // a = w^2 s_1; unit-intensity u gives var(a) = w^4 / (4 z w^3) = w / (4 z).
    let a_rms_mm = c.rms_acceleration_m_per_s2() * 1e3;
    let var_unit = w / (4.0 * zeta);
    let q_u = a_rms_mm * a_rms_mm / var_unit;
    let tm = c.time_model.with_std(1.0).map_err(turb("time model"))?;
    let p = tm.order();
    let n = 4 + p;
    let mut a = DMatrix::zeros(n, n);
    let mut qc = DMatrix::zeros(n, n);
    a[(0, 1)] = 1.0;
    a[(1, 2)] = w * w;
    a[(2, 3)] = 1.0;
    a[(3, 2)] = -w * w;
    a[(3, 3)] = -2.0 * zeta * w;
    qc[(3, 3)] = q_u;
    a.view_mut((4, 4), (p, p)).copy_from(tm.a());
    let bbt = tm.b() * tm.b().transpose();
    qc.view_mut((4, 4), (p, p)).copy_from(&bbt);
    let dn = van_loan(&a, &qc, ts).map_err(lti("augmented model (Van Loan)"))?;
    let c_n = DVector::from_iterator(p, tm.c().iter().map(|v| v * c.noise_std_m * 1e3));
    let r_white = (c.white_std_m * 1e3).powi(2);
    let r_filter = (c.noise_std_m * 1e3).powi(2) + r_white;
    let qa = c.qa_m2_per_s3() * 1e6; // mm^2/s^3
    let f = DMatrix::from_row_slice(2, 2, &[1.0, ts, 0.0, 1.0]);
    let q_f = DMatrix::from_row_slice(
        2,
        2,
        &[
            ts.powi(3) / 3.0 * qa,
            ts * ts / 2.0 * qa,
            ts * ts / 2.0 * qa,
            ts * qa,
        ],
    );
    Ok(Augmented {
        ad: dn.ad,
        qd: dn.qd,
        c_n,
        r_white,
        r_filter,
        f,
        q_f,
        p,
    })
}

/// Result of a covariance analysis of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisCovariance {
    /// STD of the a-posteriori position estimation error, m.
    pub std_m: f64,
    /// The filter's `q_a`, m^2/s^3 (suboptimal filter; `NaN` for the optimal one).
    pub qa_m2_per_s3: f64,
    /// Steady-state gain of the filter (position, velocity rows for the suboptimal filter;
    /// all states for the optimal one), 1/s units on the velocity row.
    pub gain: Vec<f64>,
    /// STD the filter itself believes (its own steady-state posterior), m.
    pub filter_reported_std_m: f64,
}

struct Suboptimal {
    aug: Augmented,
    k: DVector<f64>,
    /// Stationary covariance of z- = [x_tilde-, s, xi].
    pz_prior: DMatrix<f64>,
    p_f_post: DMatrix<f64>,
}

fn suboptimal_model(c: &CovarianceAnalysisConfig) -> Result<Suboptimal> {
    let aug = augmented(c)?;
    let h = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
    let kf = kalman_discrete(
        &aug.f,
        &h,
        &aug.q_f,
        &DMatrix::from_element(1, 1, aug.r_filter),
    )
    .map_err(lti("suboptimal filter gain (DARE)"))?;
    let k = DVector::from_column_slice(kf.gain.as_slice());
    let m = transition_prior(&aug, &k);
    let w = prior_noise(&aug, &k);
    let pz = lyap_discrete(&m, &w).map_err(lti("augmented error covariance (Lyapunov)"))?;
    Ok(Suboptimal {
        aug,
        k,
        pz_prior: pz,
        p_f_post: kf.p_posterior,
    })
}

/// `M` of `z-[k+1] = M z-[k] + noise`, z = [x_tilde (2), s (2), xi (p)].
fn transition_prior(aug: &Augmented, k: &DVector<f64>) -> DMatrix<f64> {
    let n = 4 + aug.p;
    let mut m = aug.ad.clone();
    // x_tilde-[k+1] = F (I - K H) x_tilde- + Ad_xs s - F K C_n xi
    let mut ikh = DMatrix::<f64>::identity(2, 2);
    ikh[(0, 0)] -= k[0];
    ikh[(1, 0)] -= k[1];
    let fikh = &aug.f * ikh;
    m.view_mut((0, 0), (2, 2)).copy_from(&fikh);
    let fk = &aug.f * k;
    for j in 0..aug.p {
        for r in 0..2 {
            m[(r, 4 + j)] = -fk[r] * aug.c_n[j];
        }
    }
    debug_assert_eq!(m.nrows(), n);
    m
}

fn prior_noise(aug: &Augmented, k: &DVector<f64>) -> DMatrix<f64> {
    let mut w = aug.qd.clone();
    let fk = &aug.f * k;
    for r in 0..2 {
        for c in 0..2 {
            w[(r, c)] += fk[r] * fk[c] * aug.r_white;
        }
    }
    w
}

/// `T` of `z+ = T z- + [-K v; 0]`.
fn measurement_map(aug: &Augmented, k: &DVector<f64>) -> DMatrix<f64> {
    let n = 4 + aug.p;
    let mut t = DMatrix::identity(n, n);
    t[(0, 0)] -= k[0];
    t[(1, 0)] -= k[1];
    for j in 0..aug.p {
        t[(0, 4 + j)] = -k[0] * aug.c_n[j];
        t[(1, 4 + j)] = -k[1] * aug.c_n[j];
    }
    t
}

fn posterior(aug: &Augmented, k: &DVector<f64>, pz_prior: &DMatrix<f64>) -> DMatrix<f64> {
    let t = measurement_map(aug, k);
    let mut p = &t * pz_prior * t.transpose();
    for r in 0..2 {
        for c in 0..2 {
            p[(r, c)] += k[r] * k[c] * aug.r_white;
        }
    }
    p
}

/// The suboptimal (double-integrator, steady-state gain) filter of Sec. 8.3.2.
///
/// # Errors
/// Invalid parameters; a failing Riccati or Lyapunov equation.
pub fn suboptimal(config: &CovarianceAnalysisConfig) -> Result<AxisCovariance> {
    let s = suboptimal_model(config)?;
    let post = posterior(&s.aug, &s.k, &s.pz_prior);
    Ok(AxisCovariance {
        std_m: post[(0, 0)].max(0.0).sqrt() * 1e-3,
        qa_m2_per_s3: config.qa_m2_per_s3(),
        gain: s.k.iter().copied().collect(),
        filter_reported_std_m: s.p_f_post[(0, 0)].max(0.0).sqrt() * 1e-3,
    })
}

/// The full-state optimal steady-state Kalman filter of the augmented model (Sec. 8.3.2,
/// last paragraphs).
///
/// # Errors
/// Invalid parameters; a failing Riccati equation.
pub fn optimal(config: &CovarianceAnalysisConfig) -> Result<AxisCovariance> {
    let aug = augmented(config)?;
    let n = 4 + aug.p;
    let mut h = DMatrix::zeros(1, n);
    h[(0, 0)] = 1.0;
    for j in 0..aug.p {
        h[(0, 4 + j)] = aug.c_n[j];
    }
    let kf = kalman_discrete(
        &aug.ad,
        &h,
        &aug.qd,
        &DMatrix::from_element(1, 1, aug.r_white),
    )
    .map_err(lti("optimal filter (DARE)"))?;
    let sd = kf.p_posterior[(0, 0)].max(0.0).sqrt() * 1e-3;
    Ok(AxisCovariance {
        std_m: sd,
        qa_m2_per_s3: f64::NAN,
        gain: kf.gain.iter().copied().collect(),
        filter_reported_std_m: sd,
    })
}

/// Which states an exact fix resets (Fig. 8.12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FixKind {
    /// Position only (the 'B' curves).
    Position,
    /// Position and velocity (the 'A' curves).
    PositionAndVelocity,
}

/// The error STD after an exact fix at t = 0 (Fig. 8.12).
#[derive(Debug, Clone, PartialEq)]
pub struct FusionCurve {
    /// What was fixed.
    pub kind: FixKind,
    /// Time after the fix, s (one entry per filter sample, from 0).
    pub time_s: Vec<f64>,
    /// STD of the a-posteriori position error, m.
    pub std_m: Vec<f64>,
    /// First time the STD exceeds the threshold, s (`None`: not within the horizon).
    pub margin_s: Option<f64>,
}

/// The most filter samples a fusion curve holds: 10 000 s at the thesis's 20 ms (two `f64`
/// per sample, 8 MB).
pub const MAX_FUSION_STEPS: usize = 500_000;

/// Fig. 8.12: the error STD after an exact fix at t = 0 for `horizon_s` (s) and the time
/// until it first exceeds `threshold_m` (m; the thesis: [`FUSION_MARGIN_STD_M`]).
///
/// # Errors
/// Invalid parameters ([`EstimationError::OutOfRange`] for a `horizon_s` of more than
/// [`MAX_FUSION_STEPS`] sample periods); failing Riccati or Lyapunov equations.
pub fn fusion_curve(
    config: &CovarianceAnalysisConfig,
    kind: FixKind,
    threshold_m: f64,
    horizon_s: f64,
) -> Result<FusionCurve> {
    positive("threshold_m", threshold_m)?;
    positive("horizon_s", horizon_s)?;
    config.check()?;
    let steps = (horizon_s / config.sample_period_s).ceil();
    if steps.is_nan() || steps > MAX_FUSION_STEPS as f64 {
        return Err(EstimationError::OutOfRange {
            name: "horizon_s",
            value: horizon_s,
            accepted: "(0, 500000 sample periods], i.e. (0, 10000] s at sample_period_s = 0.02",
        });
    }
    let s = suboptimal_model(config)?;
    let aug = &s.aug;
    let mut pz = posterior(aug, &s.k, &s.pz_prior);
    let mut pf = s.p_f_post.clone();
    let zeroed = match kind {
        FixKind::Position => 1,
        FixKind::PositionAndVelocity => 2,
    };
    for i in 0..zeroed {
        pz.row_mut(i).fill(0.0);
        pz.column_mut(i).fill(0.0);
        pf.row_mut(i).fill(0.0);
        pf.column_mut(i).fill(0.0);
    }
    let n_steps = steps as usize;
    let mut phi = aug.ad.clone();
    phi.view_mut((0, 0), (2, 2)).copy_from(&aug.f);
    let thr_mm2 = (threshold_m * 1e3).powi(2);
    let mut time_s = Vec::with_capacity(n_steps + 1);
    let mut std_m = Vec::with_capacity(n_steps + 1);
    let mut margin = None;
    time_s.push(0.0);
    std_m.push(pz[(0, 0)].max(0.0).sqrt() * 1e-3);
    for step in 1..=n_steps {
        // Filter's own Riccati recursion for the gain.
        let pf_prior = &aug.f * &pf * aug.f.transpose() + &aug.q_f;
        let sden = pf_prior[(0, 0)] + aug.r_filter;
        let k = DVector::from_column_slice(&[pf_prior[(0, 0)] / sden, pf_prior[(1, 0)] / sden]);
        let mut ikh = DMatrix::<f64>::identity(2, 2);
        ikh[(0, 0)] -= k[0];
        ikh[(1, 0)] -= k[1];
        pf = &ikh * pf_prior * ikh.transpose() + &k * k.transpose() * aug.r_filter;
        // True error covariance.
        let pz_prior = &phi * &pz * phi.transpose() + &aug.qd;
        pz = posterior(aug, &k, &pz_prior);
        let t = step as f64 * config.sample_period_s;
        time_s.push(t);
        std_m.push(pz[(0, 0)].max(0.0).sqrt() * 1e-3);
        if margin.is_none() && pz[(0, 0)] > thr_mm2 {
            margin = Some(t);
        }
    }
    Ok(FusionCurve {
        kind,
        time_s,
        std_m,
        margin_s: margin,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fusion_horizon_is_bounded() {
        let c = CovarianceAnalysisConfig::for_trajectory("tc1").unwrap();
        // 1e9 s would be 5e10 samples: refused before allocating, naming the range.
        let e = fusion_curve(&c, FixKind::Position, FUSION_MARGIN_STD_M, 1e9).unwrap_err();
        assert!(
            matches!(
                e,
                EstimationError::OutOfRange {
                    name: "horizon_s",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("10000"), "{e}");
        // The largest accepted horizon's sample count is the bound itself.
        let max_s = MAX_FUSION_STEPS as f64 * c.sample_period_s;
        assert!(fusion_curve(&c, FixKind::Position, FUSION_MARGIN_STD_M, max_s * 1.001).is_err());
        let ok = fusion_curve(&c, FixKind::Position, FUSION_MARGIN_STD_M, 1.0).unwrap();
        assert_eq!(ok.time_s.len(), 51);
    }
}
