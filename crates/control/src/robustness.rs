//! Robustness of the Cartesian loop: the uncertainty model U1 (thesis Sec. 8.1.2) and the
//! frequency-wise conditions (3.13) and (3.14) of Sec. 3.2.2.
//!
//! (3.13) robust stability:   `|h'(jw)| < 1 / (g(N0) (1 + l_m(w)) + l_m(w))`
//!
//! (3.14) robust performance: `|l0(jw)| >= ps(w) / ((1 - g(N0)) (1 - l_m(w)))` where
//! `l_m(w) < 1`.
//!
//! `h'` is the nominal outer complementary sensitivity, `l0` the nominal outer open loop,
//! `g(N0)` the gain of the kinematic uncertainty (the thesis's guess: `< 0.06`), and `l_m`
//! bounds the multiplicative uncertainty of the inner loop as seen by the outer loop,
//! `U_sq = U2 (I + S1 (U1 - I))` (Sec. 3.2.1). We compute `l_m` exactly from U1 for the
//! discrete design: the true inner closed loop, with `U1` inserted before the double
//! integrator, divided by the nominal `Hm`, minus one.

use crate::discrete::DiscreteDesign;
use crate::error::{ControlError, Result, positive};
use ultrapose_lti::{Complex, Method, Poly, TimeBase, TransferFunction};

/// Inner-loop uncertainty U1 (thesis Sec. 8.1.2):
/// `U1(s) = [[f, g, g], [g, f, g], [g, g, f]] a0 / (s^2 + a1 s + a0)`.
///
/// `a0`, `a1` give the second-order factor a resonance peak of `peak_db` at `peak_hz`
/// (thesis: 10 dB at 20 Hz, the first flexible mode). We read "at 20 Hz" as the frequency of
/// the magnitude maximum: with `Mr = 10^(peak_db/20)`, `zeta^2 = (1 - sqrt(1 - 1/Mr^2))/2`,
/// `w_n = 2 pi peak_hz / sqrt(1 - 2 zeta^2)`, `a0 = w_n^2`, `a1 = 2 zeta w_n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct U1Model {
    /// Diagonal inertia factor `f` (thesis: 1.2).
    pub f: f64,
    /// Cross coupling `g` (thesis: 0.1 for circles, 0 for TS1).
    pub g: f64,
    /// Resonance peak height in dB (thesis: 10).
    pub peak_db: f64,
    /// Resonance peak frequency in Hz (thesis: 20).
    pub peak_hz: f64,
}

impl Default for U1Model {
    /// The circle-trajectory model: f = 1.2, g = 0.1, 10 dB at 20 Hz.
    fn default() -> Self {
        U1Model {
            f: 1.2,
            g: 0.1,
            peak_db: 10.0,
            peak_hz: 20.0,
        }
    }
}

/// Smallest accepted resonance peak of [`U1Model`] in dB. Below it the "peak" is flatter
/// than any identification could resolve, and the natural frequency runs away from the peak
/// frequency (`w_n / w_peak = (1 - 1/Mr^2)^(-1/4)`: 4.6 at 0.01 dB, growing like
/// `peak_db^(-1/4)`).
pub const U1_MIN_PEAK_DB: f64 = 0.01;

/// Largest accepted resonance peak of [`U1Model`] in dB (`zeta ~ 1/(2 Mr) = 5e-6`); far
/// beyond it `zeta` rounds to zero and the mode is no longer asymptotically stable.
pub const U1_MAX_PEAK_DB: f64 = 100.0;

impl U1Model {
    /// Checks the parameters: `peak_db` in [[`U1_MIN_PEAK_DB`], [`U1_MAX_PEAK_DB`]] (a
    /// resonance exists and is numerically meaningful), `peak_hz` finite and > 0, `f`, `g`
    /// finite, and the resulting `a0`, `a1` finite and > 0.
    pub fn validate(&self) -> Result<()> {
        if !(U1_MIN_PEAK_DB..=U1_MAX_PEAK_DB).contains(&self.peak_db) {
            return Err(ControlError::InvalidParameter {
                name: "peak_db",
                value: self.peak_db,
                requirement: "in [0.01, 100] dB",
            });
        }
        positive("peak_hz", self.peak_hz)?;
        if !(self.f.is_finite() && self.g.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "f/g",
                value: if self.f.is_finite() { self.g } else { self.f },
                requirement: "finite",
            });
        }
        let (a0, a1) = self.coefficients();
        if !(a0.is_finite() && a1.is_finite() && a0 > 0.0 && a1 > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "peak_hz",
                value: self.peak_hz,
                requirement: "small enough that a0 = w_n^2 is finite",
            });
        }
        Ok(())
    }

    /// `1 - 2 zeta^2 = sqrt(1 - 1/Mr^2)`, computed without cancellation
    /// (`1 - 1/Mr^2 = -expm1(-peak_db ln(10) / 10)`).
    fn one_minus_two_zeta_sq(&self) -> f64 {
        (-(-self.peak_db * std::f64::consts::LN_10 / 10.0).exp_m1()).sqrt()
    }

    /// Damping ratio `zeta` of the second-order factor: `zeta^2 = (1 - sqrt(1 - 1/Mr^2))/2`.
    pub fn damping(&self) -> f64 {
        ((1.0 - self.one_minus_two_zeta_sq()) / 2.0).sqrt()
    }

    /// `(a0, a1)` in 1/s^2 and 1/s. Finite and positive for parameters that pass
    /// [`U1Model::validate`]; for others they may be zero, infinite or NaN.
    pub fn coefficients(&self) -> (f64, f64) {
        let z = self.damping();
        let wn = 2.0 * std::f64::consts::PI * self.peak_hz / self.one_minus_two_zeta_sq().sqrt();
        (wn * wn, 2.0 * z * wn)
    }

    /// The scalar factor `a0 / (s^2 + a1 s + a0)`. Errors from [`U1Model::validate`].
    pub fn mode(&self) -> Result<TransferFunction> {
        self.validate()?;
        let (a0, a1) = self.coefficients();
        Ok(TransferFunction::continuous(&[a0], &[1.0, a1, a0])?)
    }

    /// Eigenvalues of the symmetric matrix `[[f,g,g],[g,f,g],[g,g,f]]`: `f + 2g` (direction
    /// (1,1,1)) and `f - g` (twice). Because the matrix is symmetric and the controller is the
    /// same scalar filter on every channel, the loop decouples in this eigenbasis and every
    /// singular value of a matrix function of U1 is the magnitude of the same function of
    /// one of these scalars.
    pub fn channel_gains(&self) -> Vec<f64> {
        let mut v = vec![self.f + 2.0 * self.g];
        if self.g != 0.0 {
            v.push(self.f - self.g);
        }
        v
    }

    /// The true inner plant of one eigen-channel with gain `lambda`: ZOH of
    /// `lambda a0/(s^2 + a1 s + a0) / s^2` and one sample of delay.
    pub fn inner_plant(&self, lambda: f64, sample_period_s: f64) -> Result<TransferFunction> {
        self.validate()?;
        let (a0, a1) = self.coefficients();
        let g = TransferFunction::new(
            Poly::constant(lambda * a0),
            &Poly::from_descending(&[1.0, a1, a0]) * &Poly::monomial(2),
            TimeBase::Continuous,
        )?;
        Ok(g.c2d(sample_period_s, Method::ZeroOrderHold)?
            .series(&TransferFunction::delay(1, sample_period_s)?)?)
    }
}

/// One frequency of a robustness analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginPoint {
    /// Frequency in Hz.
    pub freq_hz: f64,
    /// `l_m(w)`: largest multiplicative error of the inner closed loop.
    pub lm: f64,
    /// `|h'(e^{jwTs})|`, nominal outer complementary sensitivity.
    pub h_prime: f64,
    /// Right-hand side of (3.13): `1 / (g(N0)(1 + l_m) + l_m)`.
    pub stability_bound: f64,
    /// `20 log10(bound / |h'|)`; positive where (3.13) holds.
    pub stability_margin_db: f64,
    /// `|l0(e^{jwTs})|`, nominal outer open-loop gain.
    pub l0: f64,
    /// Largest `ps(w)` that (3.14) guarantees, in dB: `20 log10(|l0| (1 - g)(1 - l_m))`;
    /// `None` where `l_m >= 1` or `g(N0) >= 1` (the condition does not apply).
    pub guaranteed_reduction_db: Option<f64>,
}

/// A frequency-wise robustness report for a discrete design.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustnessReport {
    /// Gain bound of the kinematic uncertainty `g(N0)` used.
    pub g_n0: f64,
    /// Are the true inner closed loops (every U1 channel) stable?
    pub inner_channels_stable: bool,
    /// The analysis points, ascending in frequency.
    pub points: Vec<MarginPoint>,
}

impl RobustnessReport {
    /// The point with the smallest stability margin.
    pub fn worst_stability(&self) -> Option<&MarginPoint> {
        self.points
            .iter()
            .min_by(|a, b| a.stability_margin_db.total_cmp(&b.stability_margin_db))
    }

    /// (3.13) holds at every analysed frequency and the true inner loops are stable.
    pub fn robustly_stable(&self) -> bool {
        self.inner_channels_stable && self.points.iter().all(|p| p.stability_margin_db > 0.0)
    }

    /// Point nearest to `freq_hz` (log distance).
    pub fn at(&self, freq_hz: f64) -> Option<&MarginPoint> {
        self.points.iter().min_by(|a, b| {
            (a.freq_hz / freq_hz)
                .ln()
                .abs()
                .total_cmp(&(b.freq_hz / freq_hz).ln().abs())
        })
    }
}

/// `n` log-spaced frequencies from `f_min_hz` to 0.999 of the Nyquist frequency.
pub fn log_grid(f_min_hz: f64, sample_rate_hz: f64, n: usize) -> Vec<f64> {
    let f_max = 0.999 * sample_rate_hz / 2.0;
    let n = n.max(2);
    (0..n)
        .map(|k| f_min_hz * (f_max / f_min_hz).powf(k as f64 / (n - 1) as f64))
        .collect()
}

/// Evaluates (3.13) and (3.14) for `design` under `u1` and `g_n0` at `freqs_hz`.
///
/// `l_m(w) = max over U1 channels |H_lambda(z) / Hm(z) - 1|`, `z = exp(j w Ts)`, with
/// `H_lambda = B_l T1 / (A_l R1 + B_l S1)` the inner closed loop on the true plant
/// ([`U1Model::inner_plant`]). This is exact at the sampling instants (the ZOH
/// discretization of the true plant), which is what the outer loop sees.
pub fn analyze(
    design: &DiscreteDesign,
    u1: &U1Model,
    g_n0: f64,
    freqs_hz: &[f64],
) -> Result<RobustnessReport> {
    u1.validate()?;
    if !(g_n0.is_finite() && g_n0 >= 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "g_n0",
            value: g_n0,
            requirement: "finite and >= 0",
        });
    }
    let ts = design.params.sample_period_s();
    let mut channels = Vec::new();
    let mut stable = true;
    for lambda in u1.channel_gains() {
        let p = u1.inner_plant(lambda, ts)?;
        let cl = design.inner.closed_loop(&p)?;
        stable &= cl.is_stable()?;
        channels.push(cl);
    }
    let hp = design.outer_complementary();
    let l0 = design.outer_loop_gain();
    let mut points = Vec::with_capacity(freqs_hz.len());
    for &f in freqs_hz {
        let w = 2.0 * std::f64::consts::PI * f;
        let hm = design.hm.freq_response(w);
        let lm = channels
            .iter()
            .map(|cl| (cl.freq_response(w) / hm - Complex::new(1.0, 0.0)).norm())
            .fold(0.0, f64::max);
        let h_prime = hp.magnitude(w);
        let bound = 1.0 / (g_n0 * (1.0 + lm) + lm);
        let l0m = l0.magnitude(w);
        let guaranteed = if lm < 1.0 && g_n0 < 1.0 {
            Some(20.0 * (l0m * (1.0 - g_n0) * (1.0 - lm)).log10())
        } else {
            None
        };
        points.push(MarginPoint {
            freq_hz: f,
            lm,
            h_prime,
            stability_bound: bound,
            stability_margin_db: 20.0 * (bound / h_prime).log10(),
            l0: l0m,
            guaranteed_reduction_db: guaranteed,
        });
    }
    Ok(RobustnessReport {
        g_n0,
        inner_channels_stable: stable,
        points,
    })
}
