//! Time model: the turbulence TOF fluctuation of a static ray as a Gauss-Markov process
//! (thesis Sec. 6.1, eq. (6.8), and Sec. 6.2.1, Fig. 6.5).
//!
//! # Units of the thesis fit
//!
//! Sec. 6.2.1 gives the poles and zeros "in Hz". We read them as s = 2π f: a pole "at
//! -0.03 ± j0.031 Hz" is s = 2π (-0.03 ± 0.031 j) rad/s. This is the reading consistent with
//! the same section's bandwidth of "ca 0.03-0.05 Hz" (Fig. 6.4) and with Sec. 8.3.2's noise
//! bandwidth f_n ≈ 0.03 Hz, against which TC1 (0.02 Hz) is "very little" separable while TC4
//! (0.1 Hz) is faster: the tests check that the half-power frequency of the 3rd-order model is
//! 0.0496 Hz under this reading (0.0079 Hz if the numbers were rad/s). The envelope time
//! constant of the dominant pair is then 1/(2π 0.03) = 5.3 s and the integral time scale
//! 4.1 s; the thesis's "time constant of about 30 s" (Sec. 1, 7.2.2, Ch. 9) matches the
//! period scale 1/f_n = 23-33 s rather than an exponential time constant. The 0.73 Hz pole
//! carries 1.2 % of the variance ([`GaussMarkov::modal_variance_shares`]), which bears on
//! the 2 Hz reference-filter rate of Sec. 7.2.2.

use nalgebra::{Complex, DMatrix, DVector, RowDVector};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use ultrapose_lti::{Poly, expm, lyap_continuous, van_loan};

use crate::error::{TurbulenceError, positive};

/// Poles of the thesis's 3rd-order fit, Hz (s = 2π f), Sec. 6.2.1.
pub const THESIS_POLES_HZ: [(f64, f64); 3] = [(-0.03, 0.031), (-0.03, -0.031), (-0.73, 0.0)];
/// Zeros of the thesis's 3rd-order fit, Hz (s = 2π f), Sec. 6.2.1.
pub const THESIS_ZEROS_HZ: [(f64, f64); 2] = [(-0.081, 0.0), (-1.5, 0.0)];

/// Poles of the 2nd-order approximation of the thesis model (Fig. 6.5's second curve, whose
/// numbers the thesis does not print), Hz (s = 2π f): the least-squares fit of the log
/// spectrum of the 3rd-order model ([`THESIS_POLES_HZ`], [`THESIS_ZEROS_HZ`]) on 200
/// frequencies log-spaced from 1 mHz to 2 Hz (f_i = 1e-3 · 2000^(i/199)), two poles and one
/// zero, by `identify::fit_spectrum(&freqs, &psd, 2, 1, None)`; the values are its output
/// printed with `{:?}` (shortest round trip). `tests/time.rs`
/// (`thesis_second_order_constants_are_the_fit`) runs the fit again and compares.
pub const THESIS_SECOND_ORDER_POLES_HZ: [(f64, f64); 2] = [
    (-0.05262273211926726, 0.02752662899397317),
    (-0.05262273211926726, -0.02752662899397317),
];
/// Zero of the 2nd-order approximation of the thesis model, Hz (s = 2π f): the same fit as
/// [`THESIS_SECOND_ORDER_POLES_HZ`].
pub const THESIS_SECOND_ORDER_ZEROS_HZ: [(f64, f64); 1] = [(-0.21994325175831894, 0.0)];

/// A continuous-time Gauss-Markov process y = H(s) w, with w white of unit intensity
/// (two-sided PSD 1 per Hz) and H strictly proper with stable poles, scaled so that the
/// stationary STD of y is a given value.
///
/// State space (controllable canonical form): x' = A x + B w, y = C x; the stationary state
/// covariance P solves A P + P A^T + B B^T = 0 and the autocovariance is
/// R(τ) = C exp(A |τ|) P C^T (the continuous form of thesis eq. (6.8)).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussMarkov {
    poles_hz: Vec<Complex<f64>>,
    zeros_hz: Vec<Complex<f64>>,
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: RowDVector<f64>,
    p: DMatrix<f64>,
    num: Vec<f64>, // ascending, scaled (rad/s domain)
    den: Vec<f64>, // ascending, monic
    std: f64,
}

fn check_roots(
    what: &'static str,
    roots: &[Complex<f64>],
    strict: bool,
) -> Result<(), TurbulenceError> {
    for (i, r) in roots.iter().enumerate() {
        let bad = |reason| TurbulenceError::InvalidRoot {
            what,
            index: i,
            re: r.re,
            im: r.im,
            reason,
        };
        if !r.re.is_finite() || !r.im.is_finite() {
            return Err(bad("not finite"));
        }
        if strict && r.re >= 0.0 {
            return Err(bad("must have a negative real part (stable)"));
        }
        if r.im != 0.0 {
            let n_self = roots.iter().filter(|q| **q == *r).count();
            let n_conj = roots.iter().filter(|q| **q == r.conj()).count();
            if n_self != n_conj {
                return Err(bad("complex roots must come in conjugate pairs"));
            }
        }
    }
    Ok(())
}

impl GaussMarkov {
    /// A process with the given continuous poles and zeros in Hz (s = 2π f; complex ones in
    /// conjugate pairs; poles with negative real part; fewer zeros than poles), scaled to the
    /// stationary standard deviation `std` (any unit, e.g. s of TOF; > 0).
    pub fn from_poles_zeros_hz(
        poles_hz: &[Complex<f64>],
        zeros_hz: &[Complex<f64>],
        std: f64,
    ) -> Result<Self, TurbulenceError> {
        positive("std", std)?;
        if poles_hz.is_empty() || zeros_hz.len() >= poles_hz.len() {
            return Err(TurbulenceError::NotStrictlyProper {
                poles: poles_hz.len(),
                zeros: zeros_hz.len(),
            });
        }
        check_roots("pole", poles_hz, true)?;
        check_roots("zero", zeros_hz, false)?;
        let w = 2.0 * std::f64::consts::PI;
        let to_rad = |r: &Complex<f64>| r * w;
        let den = Poly::from_complex_roots(&poles_hz.iter().map(to_rad).collect::<Vec<_>>());
        let num = Poly::from_complex_roots(&zeros_hz.iter().map(to_rad).collect::<Vec<_>>());
        let den: Vec<f64> = den.ascending().to_vec();
        let lead = *den.last().expect("nonempty");
        let den: Vec<f64> = den.iter().map(|v| v / lead).collect();
        let mut num: Vec<f64> = num.ascending().to_vec();
        let n = poles_hz.len();
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n - 1 {
            a[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            a[(n - 1, j)] = -den[j];
        }
        let mut b = DVector::zeros(n);
        b[n - 1] = 1.0;
        let mut c = RowDVector::zeros(n);
        for (j, v) in num.iter().enumerate() {
            c[j] = *v;
        }
        let p =
            lyap_continuous(&a, &(&b * b.transpose())).map_err(|_| TurbulenceError::FitFailed {
                what: "stationary covariance (continuous Lyapunov equation)",
            })?;
        let var = (&c * &p * c.transpose())[(0, 0)];
        if !(var.is_finite() && var > 0.0) {
            return Err(TurbulenceError::FitFailed {
                what: "stationary variance of the Gauss-Markov model",
            });
        }
        let k = std / var.sqrt();
        c *= k;
        for v in &mut num {
            *v *= k;
        }
        Ok(Self {
            poles_hz: poles_hz.to_vec(),
            zeros_hz: zeros_hz.to_vec(),
            a,
            b,
            c,
            p,
            num,
            den,
            std,
        })
    }

    /// The thesis's 3rd-order fit to the large-room spectrum (Sec. 6.2.1, Fig. 6.5): poles
    /// -0.03 ± j0.031 Hz and -0.73 Hz, zeros -0.081 Hz and -1.5 Hz, scaled to `std`.
    pub fn thesis_third_order(std: f64) -> Result<Self, TurbulenceError> {
        let c = |(re, im): (f64, f64)| Complex::new(re, im);
        Self::from_poles_zeros_hz(&THESIS_POLES_HZ.map(c), &THESIS_ZEROS_HZ.map(c), std)
    }

    /// The best 2nd-order approximation (two poles, one zero) of the 3rd-order fit, scaled to
    /// `std`: poles [`THESIS_SECOND_ORDER_POLES_HZ`], zero [`THESIS_SECOND_ORDER_ZEROS_HZ`].
    /// The thesis shows this curve in Fig. 6.5 without its numbers; see the constants for how
    /// they were computed.
    pub fn thesis_second_order(std: f64) -> Result<Self, TurbulenceError> {
        let c = |(re, im): (f64, f64)| Complex::new(re, im);
        Self::from_poles_zeros_hz(
            &THESIS_SECOND_ORDER_POLES_HZ.map(c),
            &THESIS_SECOND_ORDER_ZEROS_HZ.map(c),
            std,
        )
    }

    /// The same process with another standard deviation.
    pub fn with_std(&self, std: f64) -> Result<Self, TurbulenceError> {
        Self::from_poles_zeros_hz(&self.poles_hz, &self.zeros_hz, std)
    }

    /// Model order (number of poles = states).
    pub fn order(&self) -> usize {
        self.poles_hz.len()
    }
    /// Poles, Hz (s = 2π f).
    pub fn poles_hz(&self) -> &[Complex<f64>] {
        &self.poles_hz
    }
    /// Zeros, Hz (s = 2π f).
    pub fn zeros_hz(&self) -> &[Complex<f64>] {
        &self.zeros_hz
    }
    /// State matrix A, 1/s.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }
    /// Input matrix B (unit-intensity white noise input).
    pub fn b(&self) -> &DVector<f64> {
        &self.b
    }
    /// Output matrix C (scaled so that C P C^T = std^2).
    pub fn c(&self) -> &RowDVector<f64> {
        &self.c
    }
    /// Stationary state covariance P (A P + P A^T + B B^T = 0).
    pub fn stationary_covariance(&self) -> &DMatrix<f64> {
        &self.p
    }
    /// Stationary standard deviation of the output.
    pub fn std(&self) -> f64 {
        self.std
    }

    /// Autocovariance R(τ) = C exp(A|τ|) P C^T, thesis eq. (6.8) (continuous lag `tau_s`);
    /// 0 for an infinite lag (the poles are stable), NaN for a NaN lag.
    pub fn autocovariance(&self, tau_s: f64) -> f64 {
        if tau_s.is_infinite() {
            return 0.0;
        }
        let Ok(e) = expm(&(&self.a * tau_s.abs())) else {
            return f64::NAN;
        };
        (&self.c * e * &self.p * self.c.transpose())[(0, 0)]
    }
    /// Autocorrelation R(τ)/R(0).
    pub fn autocorrelation(&self, tau_s: f64) -> f64 {
        self.autocovariance(tau_s) / (self.std * self.std)
    }

    /// H(j 2π f).
    pub fn frequency_response(&self, f_hz: f64) -> Complex<f64> {
        let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f_hz);
        let eval = |c: &[f64]| {
            c.iter()
                .rev()
                .fold(Complex::new(0.0, 0.0), |acc, &v| acc * s + v)
        };
        eval(&self.num) / eval(&self.den)
    }
    /// Two-sided power spectral density |H(j 2π f)|^2, (output unit)^2 per Hz; integrates over
    /// all f to std^2.
    pub fn psd_two_sided(&self, f_hz: f64) -> f64 {
        self.frequency_response(f_hz).norm_sqr()
    }
    /// Two-sided PSD of the process sampled with period `sample_period_s` (aliasing
    /// included), (output unit)^2 per Hz, for |f| <= 1/(2 T):
    /// S(f) = T [R_0 + 2 Re(C (e^{j2πfT} I - Ad)^{-1} Ad P C^T)].
    /// NaN for a non-finite period.
    pub fn sampled_psd(&self, f_hz: f64, sample_period_s: f64) -> f64 {
        let Ok(ad) = expm(&(&self.a * sample_period_s)) else {
            return f64::NAN;
        };
        sampled_psd_with(&ad, &self.p, &self.c, f_hz, sample_period_s)
    }

    /// Envelope time constant of the slowest pole, 1/min|Re s_i|, s.
    pub fn dominant_time_constant_s(&self) -> f64 {
        let m = self
            .poles_hz
            .iter()
            .map(|p| p.re.abs())
            .fold(f64::INFINITY, f64::min);
        1.0 / (2.0 * std::f64::consts::PI * m)
    }
    /// Modal decomposition of the autocovariance, R(τ) = Σ_i r_i exp(s_i |τ|): for each pole
    /// (Hz) its share |r_i| / Σ|r_j| of the variance. A pole nearly cancelled by a zero has a
    /// small share.
    pub fn modal_variance_shares(&self) -> Vec<(Complex<f64>, f64)> {
        let ac = self.a.map(|v| Complex::new(v, 0.0));
        // The eigenvalues of the companion matrix A are the model's poles (rad/s).
        let eig: Vec<Complex<f64>> = self
            .poles_hz
            .iter()
            .map(|p| p * (2.0 * std::f64::consts::PI))
            .collect();
        let n = self.order();
        // Right eigenvectors by inverse iteration on (A - λ I) (distinct poles assumed).
        let mut v = DMatrix::<Complex<f64>>::zeros(n, n);
        for (i, &l) in eig.iter().enumerate() {
            let shift = l + Complex::new(1e-9 * (1.0 + l.norm()), 1e-9 * (1.0 + l.norm()));
            let m = &ac - DMatrix::<Complex<f64>>::identity(n, n) * shift;
            let lu = m.lu();
            let mut x = DVector::<Complex<f64>>::from_element(n, Complex::new(1.0, 0.0));
            for _ in 0..3 {
                if let Some(y) = lu.solve(&x) {
                    let nrm = y.norm();
                    x = y / Complex::new(nrm, 0.0);
                }
            }
            v.set_column(i, &x);
        }
        let Some(vinv) = v.clone().try_inverse() else {
            return eig
                .iter()
                .map(|l| (l / (2.0 * std::f64::consts::PI), 1.0 / n as f64))
                .collect();
        };
        let cc = self.c.map(|x| Complex::new(x, 0.0));
        let pc = (&self.p * self.c.transpose()).map(|x| Complex::new(x, 0.0));
        let left = &cc * &v;
        let right = &vinv * &pc;
        let r: Vec<f64> = (0..n).map(|i| (left[i] * right[i]).norm()).collect();
        let total: f64 = r.iter().sum();
        eig.iter()
            .zip(&r)
            .map(|(l, ri)| (l / (2.0 * std::f64::consts::PI), ri / total))
            .collect()
    }

    /// Envelope time constant 1/|Re s| of the pole carrying the largest share of the variance
    /// (see [`Self::modal_variance_shares`]), s. Equals [`Self::dominant_time_constant_s`]
    /// for the thesis model; robust to near pole-zero cancellations in fitted models.
    pub fn principal_time_constant_s(&self) -> f64 {
        let shares = self.modal_variance_shares();
        let best = shares.iter().fold((Complex::new(-1.0, 0.0), -1.0), |a, b| {
            if b.1 > a.1 { *b } else { a }
        });
        1.0 / (2.0 * std::f64::consts::PI * best.0.re.abs())
    }

    /// Integral time scale ∫_0^∞ R(τ)/R(0) dτ = S(0) / (2 std^2), s.
    pub fn integral_time_scale_s(&self) -> f64 {
        self.psd_two_sided(0.0) / (2.0 * self.std * self.std)
    }
    /// Half-power frequency of the PSD relative to its maximum over f >= 0, Hz.
    pub fn half_power_frequency_hz(&self) -> f64 {
        // The maximum lies at f = 0 for the low-pass models of interest; search a grid to be safe.
        let grid: Vec<f64> = (0..400)
            .map(|i| 1e-5 * 1e6f64.powf(i as f64 / 399.0))
            .collect();
        let (fmax, smax) = grid
            .iter()
            .map(|&f| (f, self.psd_two_sided(f)))
            .chain(std::iter::once((0.0, self.psd_two_sided(0.0))))
            .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let half = 0.5 * smax;
        let hi = grid
            .iter()
            .copied()
            .find(|&f| f > fmax && self.psd_two_sided(f) < half)
            .unwrap_or(10.0);
        let (mut lo, mut hi) = (fmax, hi);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if self.psd_two_sided(mid) > half {
                lo = mid
            } else {
                hi = mid
            }
        }
        0.5 * (lo + hi)
    }

    /// Discretizes at period `sample_period_s` (> 0): Ad = exp(A T), Qd by Van Loan's method.
    /// Exact for the sampled process (same stationary covariance P).
    pub fn discretize(&self, sample_period_s: f64) -> Result<DiscreteGaussMarkov, TurbulenceError> {
        positive("sample_period_s", sample_period_s)?;
        let qc = &self.b * self.b.transpose();
        let dn =
            van_loan(&self.a, &qc, sample_period_s).map_err(|_| TurbulenceError::FitFailed {
                what: "Van Loan discretization",
            })?;
        let qd_sqrt = psd_sqrt(&dn.qd);
        let p_sqrt = psd_sqrt(&self.p);
        Ok(DiscreteGaussMarkov {
            ad: dn.ad,
            qd_sqrt,
            p_sqrt,
            c: self.c.clone(),
            p: self.p.clone(),
            sample_period_s,
            std: self.std,
        })
    }
}

pub(crate) fn sampled_psd_with(
    ad: &DMatrix<f64>,
    p: &DMatrix<f64>,
    c: &RowDVector<f64>,
    f_hz: f64,
    t: f64,
) -> f64 {
    let n = ad.nrows();
    let z = Complex::from_polar(1.0, 2.0 * std::f64::consts::PI * f_hz * t);
    let mut m = DMatrix::<Complex<f64>>::identity(n, n) * z;
    m -= ad.map(|v| Complex::new(v, 0.0));
    let rhs = (ad * p * c.transpose()).map(|v| Complex::new(v, 0.0));
    let sol = m.lu().solve(&rhs).unwrap_or_else(|| DVector::zeros(n));
    let cc = c.map(|v| Complex::new(v, 0.0));
    let r0 = (c * p * c.transpose())[(0, 0)];
    t * (r0 + 2.0 * (cc * sol)[(0, 0)].re)
}

/// Symmetric PSD square root L with L L^T = M (eigen-decomposition; negative rounding
/// eigenvalues clipped to zero).
pub(crate) fn psd_sqrt(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    let mut l = eig.eigenvectors.clone();
    for (j, &lam) in eig.eigenvalues.iter().enumerate() {
        let s = lam.max(0.0).sqrt();
        l.column_mut(j).scale_mut(s);
    }
    l
}

/// A Gauss-Markov process discretized at a fixed period: `x(k+1) = Ad x(k) + w(k)`,
/// `cov w = Qd`, `y(k) = C x(k)`. Parameters only; the state is a [`GaussMarkovState`].
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteGaussMarkov {
    ad: DMatrix<f64>,
    qd_sqrt: DMatrix<f64>,
    p_sqrt: DMatrix<f64>,
    c: RowDVector<f64>,
    p: DMatrix<f64>,
    sample_period_s: f64,
    std: f64,
}

/// State of a [`DiscreteGaussMarkov`] (plus scratch space, so stepping does not allocate).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussMarkovState {
    x: Vec<f64>,
    scratch: Vec<f64>,
}

impl GaussMarkovState {
    /// The state vector.
    pub fn x(&self) -> &[f64] {
        &self.x
    }
}

impl DiscreteGaussMarkov {
    /// Sample period, s.
    pub fn sample_period_s(&self) -> f64 {
        self.sample_period_s
    }
    /// Ad = exp(A T).
    pub fn ad(&self) -> &DMatrix<f64> {
        &self.ad
    }
    /// Qd = ∫_0^T exp(A t) B B^T exp(A^T t) dt.
    pub fn qd(&self) -> DMatrix<f64> {
        &self.qd_sqrt * self.qd_sqrt.transpose()
    }
    /// Output matrix C.
    pub fn c(&self) -> &RowDVector<f64> {
        &self.c
    }
    /// Stationary state covariance P.
    pub fn stationary_covariance(&self) -> &DMatrix<f64> {
        &self.p
    }
    /// Stationary output standard deviation.
    pub fn std(&self) -> f64 {
        self.std
    }
    /// Autocovariance at lag k samples, C Ad^|k| P C^T: thesis eq. (6.8).
    pub fn autocovariance(&self, lag: i64) -> f64 {
        let mut v = &self.p * self.c.transpose();
        for _ in 0..lag.unsigned_abs() {
            v = &self.ad * v;
        }
        (&self.c * v)[(0, 0)]
    }
    /// Two-sided PSD of the sampled process, per Hz, |f| <= 1/(2T).
    pub fn psd_two_sided(&self, f_hz: f64) -> f64 {
        sampled_psd_with(&self.ad, &self.p, &self.c, f_hz, self.sample_period_s)
    }
    /// A state drawn from the stationary distribution N(0, P).
    #[allow(clippy::needless_range_loop)]
    pub fn stationary_state<R: Rng + ?Sized>(&self, rng: &mut R) -> GaussMarkovState {
        let n = self.ad.nrows();
        let z: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
        let mut x = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                x[i] += self.p_sqrt[(i, j)] * z[j];
            }
        }
        GaussMarkovState {
            x,
            scratch: vec![0.0; 2 * n],
        }
    }
    /// The output y = C x of a state.
    pub fn output(&self, state: &GaussMarkovState) -> f64 {
        state.x.iter().zip(self.c.iter()).map(|(x, c)| x * c).sum()
    }
    /// Advances one period with fresh white noise from `rng` and returns the new output.
    /// Does not allocate.
    #[allow(clippy::needless_range_loop)]
    pub fn step<R: Rng + ?Sized>(&self, state: &mut GaussMarkovState, rng: &mut R) -> f64 {
        let n = state.x.len();
        let (z, nx) = state.scratch.split_at_mut(n);
        for zi in z.iter_mut() {
            *zi = StandardNormal.sample(rng);
        }
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..n {
                acc += self.ad[(i, j)] * state.x[j] + self.qd_sqrt[(i, j)] * z[j];
            }
            nx[i] = acc;
        }
        state.x.copy_from_slice(nx);
        self.output(state)
    }
}
