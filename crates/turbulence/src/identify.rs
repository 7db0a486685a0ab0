//! Identification of the turbulence model from recordings of static rays (thesis Sec. 6.2,
//! the experiments of Figs. 6.6 and 6.11, and the further research of Sec. 9.2): the STD at
//! 1 m, the correlation distance (fitting (6.10) with the quadrature), and a Gauss-Markov
//! time model of chosen order with the uncertainty of each pole and zero. [`identify`] is
//! what `ultrapose noise fit` runs:
//!
//! 1. Screening ([`screen`]): carrier slips (first differences within a quarter period of a
//!    whole number of 25 us periods, Sec. 4.3.3) are undone exactly, spikes (beyond 8 robust
//!    STDs of a running median of 7) interpolated, level jumps and a linear trend reported;
//!    a least-squares line is removed by default ([`IdentifyOptions`]). A channel with more
//!    than 1 % spikes or slip events is refused, a constant or non-finite one is degenerate.
//! 2. Space: the amplitude and the correlation distance of (6.10) fitted to the empirical
//!    covariance (least squares, then generalized least squares on the off-diagonal
//!    covariances once the time fit gives their sampling covariance, with a chi-square test
//!    of the kernel shape: [`identify`], "Uncertainty of the space fit"); with one channel
//!    (or channels that do not constrain it) the distance is reported undetermined and Table
//!    8.3's is assumed.
//! 3. Time: the Whittle likelihood Σ_k ln S(f_k) + I(f_k)/S(f_k) of the periodogram at every
//!    Fourier frequency f_k = k/(nT) strictly between 0 and the Nyquist frequency, with S
//!    the exact spectrum of the sampled continuous model (aliasing included, by the residues
//!    of its autocovariance) plus a white floor. The parametrization stays continuous (ln
//!    ω_n, ln ζ of each pole pair, ln |p| of a real pole, ln |z| of each zero): the
//!    auditor's ARMA(3,3) fits of the same data were ill-posed. Bins above k = 50 are pooled
//!    in blocks 2 % wide (the likelihood of averaged ordinates, K (ln S + Ī/S)), which keeps
//!    a 1 h record at 50 Hz (90 000 frequencies) to about 450 blocks; the periodogram of a
//!    detrended record is divided by the share of each bin the line did not take. The fit is
//!    first to the channel-averaged periodogram (Nelder-Mead on the likelihood with the
//!    variance profiled out, from templates placed where their likelihood is best, then
//!    Fisher scoring), then, with several channels and a determined distance, to the joint
//!    likelihood of all cross-periodograms, S(f) = v s(f) Σ + T diag(q): the turbulence is
//!    common to the channels through the spatial covariance Σ, the white levels q_j are
//!    their own. On the collinear Fig. 6.6 layout three double differences cancel the
//!    turbulence exactly; their white spectra pin the white floor, which identifies the fast
//!    zero at 2 Hz that one channel cannot.
//! 4. Uncertainty: the inverse Fisher information of the likelihood maximized gives each
//!    root's ln-spread ([`RootEstimate`]; "identified" up to 1, a factor e); a
//!    likelihood-ratio test against white noise reports a recording without a correlated
//!    component; poles beyond the Nyquist frequency, nearly cancelling pole-zero pairs, a
//!    record short for its time constant or not reaching the low-frequency plateau are
//!    warned of ([`IdentifyWarning`]).
//!
//! # What a recording determines (synthetic Fig. 6.6 recordings, NC1, 2 Hz)
//!
//! Truth: the thesis's 3rd-order model, poles -0.03 ± j0.031 Hz and -0.73 Hz, zeros
//! -0.081 Hz and -1.5 Hz, principal time constant 5.31 s; white floor 1.4 % of the variance.
//! Measured with the set-up of `tests/identify.rs` (its `run`), seeds 1000..1015:
//!
//! | length | time constant: mean, sd, within 20 % | real pole: mean, sd, within 50 % | slow zero | fast zero identified |
//! | --- | --- | --- | --- | --- |
//! | 1000 s | 5.09 s, 0.93 s, 13/16 | -0.90 Hz, 0.39 Hz, 8/16 | -0.159..-0.045 Hz | 2/16 |
//! | 4000 s | 5.38 s, 0.34 s, 16/16 | -0.78 Hz, 0.23 Hz, 13/16 | -0.097..-0.068 Hz | 11/16 |
//! | 16 000 s | 5.30 s, 0.12 s, 16/16 | -0.80 Hz, 0.18 Hz, 14/16 | -0.085..-0.075 Hz | 13/16 |
//! | 64 000 s | 5.33 s, 0.07 s, 16/16 | -0.76 Hz, 0.06 Hz, 16/16 | -0.084..-0.077 Hz | 16/16 |
//!
//! The band fit this replaces (Welch segments of n/16 samples, 48 log bands, least squares
//! on the log spectrum up to 0.45 fs, no cross-spectra) gave at 4000 s a time constant of
//! 5.34 ± 1.07 s (11/16 within 20 %), a slow zero anywhere in -0.051..-0.156 Hz, and at
//! 64 000 s still sd 0.20 s and 0.19 Hz with the fast zero never identified (-0.4 Hz to
//! beyond -1e4 Hz). On single 1 m channels (`tests/identify_whittle.rs`) the reported
//! ln-spreads equal the Cramér-Rao bounds an independent computation gives at the truth
//! (within 25 % at 10 Hz and 50 Hz, 1 h), the errors over seeds scatter as reported, and the
//! estimates agree with an independent Whittle fit (Python/scipy) to a tenth of the spread.
//! At 10-50 Hz the band fit's segments (set in samples) lost the frequencies below
//! 0.08-0.1 Hz of 10 min records and returned near-undamped spurious pairs with time
//! constants up to 44 000 s; its effective-sample count was quadratic in the lags (537 s
//! for 1 h at 50 Hz of a drifting record, now about 0.14 s in all; `benches/turbulence.rs`).
//!
//! The band fit remains as [`fit_spectrum`] (used for the 2nd-order approximation of the
//! thesis model, [`GaussMarkov::thesis_second_order`]), [`fit_spectrum_with_white_floor`]
//! and [`welch_psd_log_bands`], for spectra to plot.

use nalgebra::{Complex, DMatrix, DVector, Point3};

use crate::error::{TurbulenceError, non_negative, positive};
use crate::space::{KernelShape, Ray, SpaceKernel, p_ii, p_ii_with_tolerance};
use crate::time::GaussMarkov;

/// Result of [`fit_spectrum`].
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumFit {
    /// The fitted model, scaled so its spectrum level matches the data (its `std()` is the
    /// STD implied by the fitted spectrum).
    pub model: GaussMarkov,
    /// Variance of the fitted white component over the variance of `model` (0 unless fitted
    /// by [`fit_spectrum_with_white_floor`]).
    pub white_to_model_variance: f64,
    /// RMS difference between the model and data log spectra (weighted as the fit), dB.
    pub rms_error_db: f64,
    /// Number of frequencies fitted.
    pub n_frequencies: usize,
}

fn roots_from_params(
    theta: &[f64],
    n_poles: usize,
    n_zeros: usize,
) -> (Vec<Complex<f64>>, Vec<Complex<f64>>) {
    let mut poles = Vec::with_capacity(n_poles);
    let mut k = 0;
    for _ in 0..n_poles / 2 {
        let w = theta[k].exp();
        let z = theta[k + 1].exp();
        k += 2;
        if z < 1.0 {
            let im = w * (1.0 - z * z).sqrt();
            poles.push(Complex::new(-z * w, im));
            poles.push(Complex::new(-z * w, -im));
        } else {
            let d = (z * z - 1.0).sqrt();
            poles.push(Complex::new(-w * (z - d), 0.0));
            poles.push(Complex::new(-w * (z + d), 0.0));
        }
    }
    if n_poles % 2 == 1 {
        poles.push(Complex::new(-theta[k].exp(), 0.0));
        k += 1;
    }
    let zeros = (0..n_zeros)
        .map(|i| Complex::new(-theta[k + i].exp(), 0.0))
        .collect();
    (poles, zeros)
}

fn log_shape(poles: &[Complex<f64>], zeros: &[Complex<f64>], f: f64) -> f64 {
    let s = Complex::new(0.0, f);
    let num: f64 = zeros.iter().map(|z| (s - z).norm_sqr().ln()).sum();
    let den: f64 = poles.iter().map(|p| (s - p).norm_sqr().ln()).sum();
    num - den
}

/// Fits a Gauss-Markov model with `n_poles` poles (in complex-or-real pairs, plus one real
/// pole if odd) and `n_zeros` real minimum-phase zeros to a two-sided PSD `psd` given at
/// frequencies `freqs_hz` (> 0), by least squares on the log spectrum (every decade weighs
/// the same, as on the thesis's log-log plots). With `sample_period_s` the model's spectrum
/// is that of the sampled process (aliasing included), as needed for spectra estimated
/// from recordings; without it, the continuous spectrum. Nelder-Mead from several starts.
pub fn fit_spectrum(
    freqs_hz: &[f64],
    psd: &[f64],
    n_poles: usize,
    n_zeros: usize,
    sample_period_s: Option<f64>,
) -> Result<SpectrumFit, TurbulenceError> {
    fit(
        freqs_hz,
        psd,
        n_poles,
        n_zeros,
        sample_period_s,
        false,
        None,
    )
}

/// As [`fit_spectrum`] for a spectrum estimated from samples taken every `sample_period_s`,
/// with a white component added to the model: the fitted spectrum is
/// S(f) = S_model(f) + q T, with S_model the sampled spectrum of the Gauss-Markov model
/// (aliasing included) and q T the flat spectrum of white samples of variance q; q is
/// reported as [`SpectrumFit::white_to_model_variance`] (q over the model's variance). A
/// recording's receiver background and reverberation noise (Sec. 5.2.4) make such a floor;
/// without it in the model, the fast pole and zero bend to imitate it (module docs).
/// `weights` (>= 0, one per frequency; `None`: all 1) weigh the squared log residuals, e.g.
/// the number of bins a band averages ([`BandSpectrum::bins`]).
pub fn fit_spectrum_with_white_floor(
    freqs_hz: &[f64],
    psd: &[f64],
    weights: Option<&[f64]>,
    n_poles: usize,
    n_zeros: usize,
    sample_period_s: f64,
) -> Result<SpectrumFit, TurbulenceError> {
    fit(
        freqs_hz,
        psd,
        n_poles,
        n_zeros,
        Some(sample_period_s),
        true,
        weights,
    )
}

fn fit(
    freqs_hz: &[f64],
    psd: &[f64],
    n_poles: usize,
    n_zeros: usize,
    sample_period_s: Option<f64>,
    white_floor: bool,
    weights: Option<&[f64]>,
) -> Result<SpectrumFit, TurbulenceError> {
    if freqs_hz.len() != psd.len() || weights.is_some_and(|w| w.len() != psd.len()) {
        return Err(TurbulenceError::DimensionMismatch {
            what: "spectrum frequencies vs values",
            expected: freqs_hz.len(),
            got: psd.len(),
        });
    }
    if n_poles == 0 || n_zeros >= n_poles {
        return Err(TurbulenceError::NotStrictlyProper {
            poles: n_poles,
            zeros: n_zeros,
        });
    }
    let n_roots = n_poles + n_zeros;
    let dim = n_roots + usize::from(white_floor);
    if freqs_hz.len() < dim + 2 {
        return Err(TurbulenceError::RecordingTooShort {
            what: "spectrum fit (frequencies)",
            got: freqs_hz.len(),
            needed: dim + 2,
        });
    }
    for (&f, &s) in freqs_hz.iter().zip(psd) {
        if !(f.is_finite() && f > 0.0 && s.is_finite() && s > 0.0) {
            return Err(TurbulenceError::OutOfRange {
                name: "spectrum frequency / value",
                value: if f > 0.0 { s } else { f },
                accepted: "(0, inf)",
            });
        }
    }
    if let Some(t) = sample_period_s {
        positive("sample_period_s", t)?;
    }
    let log_data: Vec<f64> = psd.iter().map(|v| v.ln()).collect();
    let w: Vec<f64> = match weights {
        Some(w) => w.to_vec(),
        None => vec![1.0; psd.len()],
    };
    if w.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(TurbulenceError::OutOfRange {
            name: "spectrum fit weight",
            value: w
                .iter()
                .copied()
                .find(|v| !(v.is_finite() && *v >= 0.0))
                .unwrap_or(f64::NAN),
            accepted: "[0, inf)",
        });
    }
    let w_sum: f64 = w.iter().sum();
    if w_sum <= 0.0 {
        return Err(TurbulenceError::OutOfRange {
            name: "sum of the spectrum fit weights",
            value: w_sum,
            accepted: "(0, inf)",
        });
    }
    let objective = |theta: &[f64]| -> f64 {
        if theta.iter().any(|v| !v.is_finite() || v.abs() > 12.0) {
            return f64::INFINITY;
        }
        let (poles, zeros) = roots_from_params(theta, n_poles, n_zeros);
        // White floor over the unit-variance model's variance (0 without a floor).
        let floor = if white_floor {
            theta[n_roots].exp()
        } else {
            0.0
        };
        let model: Vec<f64> = match sample_period_s {
            None => freqs_hz
                .iter()
                .map(|&f| log_shape(&poles, &zeros, f))
                .collect(),
            Some(t) => {
                let Ok(m) = GaussMarkov::from_poles_zeros_hz(&poles, &zeros, 1.0) else {
                    return f64::INFINITY;
                };
                let Ok(ad) = ultrapose_lti::expm(&(m.a() * t)) else {
                    return f64::INFINITY;
                };
                let mut out = Vec::with_capacity(freqs_hz.len());
                for &f in freqs_hz {
                    let v =
                        crate::time::sampled_psd_with(&ad, m.stationary_covariance(), m.c(), f, t)
                            + floor * t;
                    if v.is_nan() || v <= 0.0 {
                        return f64::INFINITY;
                    }
                    out.push(v.ln());
                }
                out
            }
        };
        let r: Vec<f64> = model.iter().zip(&log_data).map(|(m, d)| m - d).collect();
        let g = r.iter().zip(&w).map(|(v, w)| v * w).sum::<f64>() / w_sum;
        r.iter()
            .zip(&w)
            .map(|(v, w)| w * (v - g) * (v - g))
            .sum::<f64>()
            / w_sum
    };
    // Corner frequency: where the data drop to half their low-frequency level.
    let low = log_data[..(log_data.len() / 10).max(1)].iter().sum::<f64>()
        / (log_data.len() / 10).max(1) as f64;
    let fc = freqs_hz
        .iter()
        .zip(&log_data)
        .find(|(_, l)| **l < low - std::f64::consts::LN_2)
        .map(|(f, _)| *f)
        .unwrap_or(freqs_hz[freqs_hz.len() / 2]);
    let mut best: Option<(Vec<f64>, f64)> = None;
    for &(pole_spread, zero_ratio, zeta) in &[
        (10.0_f64, 2.0_f64, 0.7_f64),
        (20.0, 1.5, 0.5),
        (5.0, 3.0, 1.2),
        (30.0, 2.5, 0.9),
    ] {
        let mut theta = Vec::with_capacity(dim);
        for i in 0..n_poles / 2 {
            theta.push((fc * pole_spread.powi(i as i32)).ln());
            theta.push(f64::ln(zeta));
        }
        if n_poles % 2 == 1 {
            theta.push(
                (fc * pole_spread.powi((n_poles / 2) as i32))
                    .ln()
                    .max((fc * 0.5).ln()),
            );
        }
        for i in 0..n_zeros {
            theta.push((fc * zero_ratio * pole_spread.powi(i as i32)).ln());
        }
        // The white floor starts at 1 % of the model's variance.
        if white_floor {
            theta.push(0.01f64.ln());
        }
        let (t, v) = nelder_mead(
            &objective,
            &theta,
            0.5,
            4000 + 1000 * usize::from(white_floor),
            1e-12,
        );
        if best.as_ref().is_none_or(|b| v < b.1) {
            best = Some((t, v));
        }
    }
    let (theta, value) = best.expect("at least one start");
    if !value.is_finite() {
        return Err(TurbulenceError::FitFailed { what: "spectrum" });
    }
    let (poles, zeros) = roots_from_params(&theta, n_poles, n_zeros);
    let floor = if white_floor {
        theta[n_roots].exp()
    } else {
        0.0
    };
    let unit = GaussMarkov::from_poles_zeros_hz(&poles, &zeros, 1.0)?;
    // Level: mean log ratio between data and unit-variance model gives the variance.
    let mean_log_ratio = freqs_hz
        .iter()
        .zip(&log_data)
        .zip(&w)
        .map(|((&f, d), w)| {
            let m = match sample_period_s {
                None => unit.psd_two_sided(f),
                Some(t) => unit.sampled_psd(f, t) + floor * t,
            };
            w * (d - m.ln())
        })
        .sum::<f64>()
        / w_sum;
    let model = unit.with_std((mean_log_ratio.exp()).sqrt())?;
    let rms_error_db = 10.0 * value.sqrt() / std::f64::consts::LN_10;
    Ok(SpectrumFit {
        model,
        white_to_model_variance: floor,
        rms_error_db,
        n_frequencies: freqs_hz.len(),
    })
}

/// Nelder-Mead simplex minimization. Returns (argmin, min).
pub(crate) fn nelder_mead<F: Fn(&[f64]) -> f64>(
    f: &F,
    x0: &[f64],
    step: f64,
    max_evals: usize,
    ftol: f64,
) -> (Vec<f64>, f64) {
    let n = x0.len();
    let mut pts: Vec<Vec<f64>> = vec![x0.to_vec()];
    for i in 0..n {
        let mut p = x0.to_vec();
        p[i] += step;
        pts.push(p);
    }
    let mut vals: Vec<f64> = pts.iter().map(|p| f(p)).collect();
    let mut evals = n + 1;
    while evals < max_evals {
        let mut idx: Vec<usize> = (0..=n).collect();
        idx.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
        pts = idx.iter().map(|&i| pts[i].clone()).collect();
        vals = idx.iter().map(|&i| vals[i]).collect();
        if (vals[n] - vals[0]).abs() <= ftol * (vals[0].abs() + 1e-30) && evals > 10 * n {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| pts[..n].iter().map(|p| p[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + t * (pts[n][j] - centroid[j]))
                .collect()
        };
        let xr = along(-1.0);
        let fr = f(&xr);
        evals += 1;
        if fr < vals[0] {
            let xe = along(-2.0);
            let fe = f(&xe);
            evals += 1;
            if fe < fr {
                pts[n] = xe;
                vals[n] = fe
            } else {
                pts[n] = xr;
                vals[n] = fr
            }
        } else if fr < vals[n - 1] {
            pts[n] = xr;
            vals[n] = fr;
        } else {
            let (xc, fc) = if fr < vals[n] {
                let x = along(-0.5);
                let v = f(&x);
                (x, v)
            } else {
                let x = along(0.5);
                let v = f(&x);
                (x, v)
            };
            evals += 1;
            if fc < vals[n].min(fr) {
                pts[n] = xc;
                vals[n] = fc;
            } else {
                let best = pts[0].clone();
                for i in 1..=n {
                    for (pj, bj) in pts[i].iter_mut().zip(&best) {
                        *pj = bj + 0.5 * (*pj - bj);
                    }
                    vals[i] = f(&pts[i]);
                }
                evals += n;
            }
        }
    }
    let mut bi = 0;
    for i in 1..=n {
        if vals[i] < vals[bi] {
            bi = i;
        }
    }
    (pts[bi].clone(), vals[bi])
}

/// Welch estimate of the two-sided PSD (per Hz) of the columns of `samples` (rows = time),
/// each normalized to unit variance and then averaged, at `freqs_hz`. Hann window, 50 %
/// overlap, segment mean removed.
pub fn welch_psd_normalized(
    samples: &DMatrix<f64>,
    sample_period_s: f64,
    segment_len: usize,
    freqs_hz: &[f64],
) -> Vec<f64> {
    let n = samples.nrows();
    let l = segment_len.min(n).max(2);
    let hop = (l / 2).max(1);
    let win: Vec<f64> = (0..l)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / l as f64).cos())
        .collect();
    let wsum: f64 = win.iter().map(|w| w * w).sum();
    let mut out = vec![0.0; freqs_hz.len()];
    let mut count = 0usize;
    // Twiddles per frequency: e^{-j 2π f T i}, generated by recurrence per segment.
    for col in 0..samples.ncols() {
        let x = samples.column(col);
        let mean = x.mean();
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
        let sd = var.sqrt();
        let mut start = 0;
        while start + l <= n {
            let seg = x.rows(start, l);
            let sm = seg.mean();
            for (k, &f) in freqs_hz.iter().enumerate() {
                let step =
                    Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * f * sample_period_s);
                let mut ph = Complex::new(1.0, 0.0);
                let mut acc = Complex::new(0.0, 0.0);
                for i in 0..l {
                    acc += ph * ((seg[i] - sm) / sd * win[i]);
                    ph *= step;
                }
                out[k] += sample_period_s / wsum * acc.norm_sqr();
            }
            count += 1;
            start += hop;
        }
    }
    for v in &mut out {
        *v /= count.max(1) as f64;
    }
    out
}

/// In-place discrete Fourier transform X_k = sum_i x_i e^{-j 2 pi k i / L} of any length:
/// radix-2 for a power of two, Bluestein's chirp-z convolution (power-of-two transforms)
/// otherwise, so every length costs O(L log L).
fn dft(x: &mut [Complex<f64>]) {
    DftPlan::new(x.len()).run(x);
}

/// Twiddle factors e^{-j 2π k / n}, k < n / 2, of a power-of-two length n.
fn twiddles(n: usize) -> Vec<Complex<f64>> {
    (0..n / 2)
        .map(|k| Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * k as f64 / n as f64))
        .collect()
}

/// A DFT of one length, its tables computed once (for several columns).
struct DftPlan {
    n: usize,
    /// Twiddles of the power-of-two length used (n, or Bluestein's m).
    table: Vec<Complex<f64>>,
    /// Bluestein: the chirp w_k = e^{j π k² / n} and the transform of its convolution
    /// kernel (length m).
    chirp: Vec<Complex<f64>>,
    kernel: Vec<Complex<f64>>,
}

impl DftPlan {
    fn new(n: usize) -> Self {
        if n < 2 || n.is_power_of_two() {
            return Self {
                n,
                table: twiddles(n.max(1)),
                chirp: Vec::new(),
                kernel: Vec::new(),
            };
        }
        // Bluestein: 2 j k = j^2 + k^2 - (k - j)^2, so with w_m = e^{j pi m^2 / n},
        // X_k = conj(w_k) sum_j (x_j conj(w_j)) w_{k-j}: a convolution, done by FFTs.
        let m = (2 * n - 1).next_power_of_two();
        let table = twiddles(m);
        let chirp: Vec<Complex<f64>> = (0..n)
            .map(|k| {
                // k^2 mod 2n keeps the angle exact for long transforms.
                let e = ((k as u128 * k as u128) % (2 * n as u128)) as f64;
                Complex::from_polar(1.0, std::f64::consts::PI * e / n as f64)
            })
            .collect();
        let mut kernel = vec![Complex::new(0.0, 0.0); m];
        kernel[0] = chirp[0];
        for k in 1..n {
            kernel[k] = chirp[k];
            kernel[m - k] = chirp[k];
        }
        fft_radix2(&mut kernel, &table, false);
        Self {
            n,
            table,
            chirp,
            kernel,
        }
    }

    fn run(&self, x: &mut [Complex<f64>]) {
        assert_eq!(x.len(), self.n, "DFT plan length");
        if self.n < 2 {
            return;
        }
        if self.chirp.is_empty() {
            fft_radix2(x, &self.table, false);
            return;
        }
        let m = self.kernel.len();
        let mut a = vec![Complex::new(0.0, 0.0); m];
        for ((a, v), w) in a.iter_mut().zip(x.iter()).zip(&self.chirp) {
            *a = v * w.conj();
        }
        fft_radix2(&mut a, &self.table, false);
        for (a, b) in a.iter_mut().zip(&self.kernel) {
            *a *= b;
        }
        fft_radix2(&mut a, &self.table, true);
        let scale = 1.0 / m as f64;
        for ((x, a), w) in x.iter_mut().zip(&a).zip(&self.chirp) {
            *x = a * w.conj() * scale;
        }
    }
}

/// Radix-2 FFT of a power-of-two length in place with the twiddles `table` of that length
/// ([`twiddles`], computed directly, not by recurrence: accurate to rounding for any
/// length); `inverse`: e^{+j...}, unscaled.
fn fft_radix2(x: &mut [Complex<f64>], table: &[Complex<f64>], inverse: bool) {
    let n = x.len();
    debug_assert!(n.is_power_of_two() && table.len() == n / 2);
    if n < 2 {
        return;
    }
    let mut j = 0usize;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            x.swap(i, j);
        }
    }
    let mut stage = Vec::with_capacity(n / 2);
    let mut len = 2;
    while len <= n {
        let half = len / 2;
        let stride = n / len;
        // This stage's twiddles, contiguous.
        stage.clear();
        stage.extend((0..half).map(|k| {
            let w = table[k * stride];
            if inverse { w.conj() } else { w }
        }));
        for chunk in x.chunks_exact_mut(len) {
            let (lo, hi) = chunk.split_at_mut(half);
            for ((u, v), w) in lo.iter_mut().zip(hi.iter_mut()).zip(&stage) {
                let t = *v * w;
                *v = *u - t;
                *u += t;
            }
        }
        len <<= 1;
    }
}

/// DFTs of the columns of `x` (rows = time) at bins 1..=⌊(n-1)/2⌋ (the Fourier
/// frequencies strictly between 0 and the Nyquist frequency), two real columns per complex
/// transform. Returns one vector per column.
fn column_dfts(x: &DMatrix<f64>) -> Vec<Vec<Complex<f64>>> {
    let n = x.nrows();
    let m = x.ncols();
    let top = (n.saturating_sub(1)) / 2;
    let mut out = Vec::with_capacity(m);
    let mut buf = vec![Complex::new(0.0, 0.0); n];
    let plan = DftPlan::new(n);
    let mut col = 0;
    while col < m {
        let pair = col + 1 < m;
        for (i, b) in buf.iter_mut().enumerate() {
            *b = Complex::new(x[(i, col)], if pair { x[(i, col + 1)] } else { 0.0 });
        }
        plan.run(&mut buf);
        // Z = X_a + j X_b with X_a, X_b Hermitian: X_a,k = (Z_k + conj Z_{n-k}) / 2,
        // X_b,k = (Z_k - conj Z_{n-k}) / (2 j).
        let a: Vec<Complex<f64>> = (1..=top)
            .map(|k| (buf[k] + buf[n - k].conj()) * 0.5)
            .collect();
        out.push(a);
        if pair {
            let b: Vec<Complex<f64>> = (1..=top)
                .map(|k| (buf[k] - buf[n - k].conj()) * Complex::new(0.0, -0.5))
                .collect();
            out.push(b);
        }
        col += 2;
    }
    out
}

/// Welch estimate of the two-sided PSD (per Hz) of the columns of `samples`, normalized and
/// averaged as in [`welch_psd_normalized`], at every frequency bin k / (L T) of the segment
/// length L = `segment_len` (clamped to [2, rows]), and then averaged over `n_bands`
/// log-spaced bands centred from `fmin_hz` to `fmax_hz`: a band's value is the mean of the
/// bins inside it, its frequency their arithmetic mean (where a spectrum varying linearly
/// across the band equals the band mean; the geometric mean is biased by about 0.1 dB on
/// f^-4 slopes); bands without a bin are left out.
/// Returns (frequencies, PSD). Unlike sampling the spectrum at a few frequencies, every bin
/// is used, so the scatter of a wide (high-frequency) band falls as the recording grows.
pub fn welch_psd_log_bands(
    samples: &DMatrix<f64>,
    sample_period_s: f64,
    segment_len: usize,
    fmin_hz: f64,
    fmax_hz: f64,
    n_bands: usize,
) -> BandSpectrum {
    let n = samples.nrows();
    let l = segment_len.min(n).max(2);
    let hop = (l / 2).max(1);
    let win: Vec<f64> = (0..l)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / l as f64).cos())
        .collect();
    let wsum: f64 = win.iter().map(|w| w * w).sum();
    let nbins = l / 2 + 1;
    let mut bins = vec![0.0; nbins];
    let mut count = 0usize;
    let mut buf = vec![Complex::new(0.0, 0.0); l];
    for col in 0..samples.ncols() {
        let x = samples.column(col);
        let mean = x.mean();
        let sd = (x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64).sqrt();
        let mut start = 0;
        while start + l <= n {
            let seg = x.rows(start, l);
            let sm = seg.mean();
            for (b, (v, w)) in buf.iter_mut().zip(seg.iter().zip(&win)) {
                *b = Complex::new((v - sm) / sd * w, 0.0);
            }
            dft(&mut buf);
            for (acc, v) in bins.iter_mut().zip(&buf) {
                *acc += sample_period_s / wsum * v.norm_sqr();
            }
            count += 1;
            start += hop;
        }
    }
    let df = 1.0 / (l as f64 * sample_period_s);
    let mut out = BandSpectrum {
        freqs_hz: Vec::new(),
        psd: Vec::new(),
        bins: Vec::new(),
    };
    if n_bands == 0 || !(fmin_hz > 0.0 && fmax_hz >= fmin_hz) {
        return out;
    }
    let ratio = if n_bands > 1 {
        (fmax_hz / fmin_hz).powf(1.0 / (n_bands - 1) as f64)
    } else {
        1.0
    };
    let (lo_edge, hi_edge) = if n_bands > 1 {
        (ratio.sqrt().recip(), ratio.sqrt())
    } else {
        (1.0, 1.0 + f64::EPSILON)
    };
    let mut k = 1usize;
    for i in 0..n_bands {
        let centre = fmin_hz * ratio.powi(i as i32);
        let (a, b) = (centre * lo_edge, centre * hi_edge);
        while k < nbins && (k as f64) * df < a {
            k += 1;
        }
        let (mut sum, mut sum_f, mut m) = (0.0, 0.0, 0usize);
        while k < nbins && (k as f64) * df < b {
            sum += bins[k];
            sum_f += (k as f64) * df;
            m += 1;
            k += 1;
        }
        if m > 0 {
            out.freqs_hz.push(sum_f / m as f64);
            out.psd.push(sum / (m as f64 * count.max(1) as f64));
            out.bins.push(m);
        }
    }
    out
}

/// A spectrum averaged in frequency bands, from [`welch_psd_log_bands`].
#[derive(Debug, Clone, PartialEq)]
pub struct BandSpectrum {
    /// Band frequencies (arithmetic mean of the bins in the band), Hz.
    pub freqs_hz: Vec<f64>,
    /// Two-sided PSD averaged over the band's bins, per Hz.
    pub psd: Vec<f64>,
    /// Number of frequency bins averaged in each band.
    pub bins: Vec<usize>,
}

// ----------------------------------------------------------------------------------------
// Whittle likelihood on the exact spectrum of the sampled continuous model.

/// Relative width of a block of pooled Fourier frequencies: a block starting at bin k holds
/// max(1, ⌊0.02 k⌋) bins, so bins below k = 50 stand alone and the spectrum varies by at
/// most a few percent across a block (its likelihood is then that of averaged ordinates).
const POOL_RELATIVE_WIDTH: f64 = 0.02;

/// Relative separation below which two poles are pulled apart (to exactly this) before
/// their residues are taken: the partial fractions of a double pole cancel to rounding
/// over the separation (error ~ 1e-16 / 1e-5), the model moves by ~1e-5.
const POLE_SEPARATION: f64 = 1e-5;

/// Largest ln-spread (standard deviation of ln |root|) of a root reported as identified: a
/// factor e either way.
pub const IDENTIFIED_LN_SD: f64 = 1.0;

/// e^z - 1 for complex z, accurate near 0.
fn cexpm1(z: Complex<f64>) -> Complex<f64> {
    let (x, y) = (z.re, z.im);
    let s = (0.5 * y).sin();
    Complex::new(libm::expm1(x) * y.cos() - 2.0 * s * s, x.exp() * y.sin())
}

/// The unit-variance spectrum of the sampled process of a continuous Gauss-Markov model,
/// from the residues of its autocovariance: R(τ) = Σ_i r_i e^{s_i |τ|} (poles s_i in rad/s,
/// conjugates included), so the samples have R_k = Σ_i r_i a_i^{|k|}, a_i = e^{s_i T}, and
/// S(f) = T Σ_i r_i (1 - a_i²) / ((1 - a_i)² + 2 a_i (1 - cos 2πfT)), the two-sided PSD per
/// Hz of [`GaussMarkov::sampled_psd`] (aliasing included) in a form that costs a few
/// operations per frequency and stays accurate for poles far apart (no companion matrix)
/// and near 0 (expm1).
#[derive(Debug, Clone)]
struct ModalSpectrum {
    t: f64,
    /// All poles' a_i and residues r_i (conjugates included, normalized to Σ r_i = 1).
    a: Vec<Complex<f64>>,
    r: Vec<Complex<f64>>,
    /// All poles, rad/s.
    s: Vec<Complex<f64>>,
    /// One per real pole or conjugate pair: (a, 1 - a, weight · r (1 - a²)).
    modes: Vec<(Complex<f64>, Complex<f64>, Complex<f64>)>,
}

impl ModalSpectrum {
    /// `pole_modes` (Hz): real poles, and complex ones with im > 0 standing for a conjugate
    /// pair; `zeros_hz` real or in conjugate pairs. None if the model has no positive
    /// variance (e.g. a pole not in the left half plane).
    fn new(pole_modes: &[Complex<f64>], zeros_hz: &[Complex<f64>], t: f64) -> Option<Self> {
        let two_pi = 2.0 * std::f64::consts::PI;
        let mut modes: Vec<Complex<f64>> = pole_modes.iter().map(|p| p * two_pi).collect();
        for p in &mut modes {
            if !(p.re < 0.0 && p.re.is_finite() && p.im.is_finite()) {
                return None;
            }
            if p.im > 0.0 && p.im < POLE_SEPARATION * p.norm() {
                p.im = POLE_SEPARATION * p.norm();
            }
        }
        for _ in 0..3 {
            let mut moved = false;
            for i in 1..modes.len() {
                for j in 0..i {
                    let scale = modes[i].norm().max(modes[j].norm());
                    if (modes[i] - modes[j]).norm() < POLE_SEPARATION * scale {
                        modes[i] *= 1.0 + 2.0 * POLE_SEPARATION;
                        moved = true;
                    }
                }
            }
            if !moved {
                break;
            }
        }
        let mut all = Vec::with_capacity(2 * modes.len());
        for p in &modes {
            all.push(*p);
            if p.im > 0.0 {
                all.push(p.conj());
            }
        }
        let zeros: Vec<Complex<f64>> = zeros_hz.iter().map(|z| z * two_pi).collect();
        let num = |s: Complex<f64>| {
            zeros
                .iter()
                .fold(Complex::new(1.0, 0.0), |acc, z| acc * (s - z))
        };
        let mut r = Vec::with_capacity(all.len());
        for (i, &p) in all.iter().enumerate() {
            let mut den = Complex::new(1.0, 0.0);
            for (j, &q) in all.iter().enumerate() {
                if j != i {
                    den *= p - q;
                }
                den *= -p - q;
            }
            r.push(num(p) * num(-p) / den);
        }
        let total: f64 = r.iter().map(|v| v.re).sum();
        if !(total.is_finite() && total > 0.0) {
            return None;
        }
        for v in &mut r {
            *v /= total;
        }
        let a: Vec<Complex<f64>> = all.iter().map(|p| (p * t).exp()).collect();
        let mut out_modes = Vec::with_capacity(modes.len());
        let mut k = 0;
        for p in &modes {
            let weight = if p.im > 0.0 { 2.0 } else { 1.0 };
            let one_minus_a = -cexpm1(p * t);
            let one_minus_a2 = -cexpm1(p * (2.0 * t));
            out_modes.push((a[k], one_minus_a, r[k] * one_minus_a2 * weight));
            k += if p.im > 0.0 { 2 } else { 1 };
        }
        Some(Self {
            t,
            a,
            r,
            s: all,
            modes: out_modes,
        })
    }

    /// S at a frequency given by hc = 1 - cos(2π f T) (two-sided, per Hz, unit variance).
    #[inline]
    fn eval_hc(&self, hc: f64) -> f64 {
        let mut acc = 0.0;
        for (a, oma, c) in &self.modes {
            let d = oma * oma + a * (2.0 * hc);
            acc += (c / d).re;
        }
        self.t * acc
    }

    /// Envelope time constant 1/|Re s| (s) of the mode carrying the largest share of the
    /// variance, |Σ r_i| over a group of poles within 1 % of each other (so a near-double
    /// pole, whose residues are large and cancel, counts for what it carries; the
    /// ungrouped shares of [`GaussMarkov::modal_variance_shares`] pick such a pair).
    #[allow(clippy::needless_range_loop)]
    fn principal_time_constant_s(&self) -> f64 {
        let n = self.s.len();
        let mut used = vec![false; n];
        let (mut best, mut tau) = (-1.0, f64::NAN);
        for i in 0..n {
            if used[i] {
                continue;
            }
            let mut sum = Complex::new(0.0, 0.0);
            for j in i..n {
                if !used[j]
                    && (self.s[j] - self.s[i]).norm() <= 1e-2 * self.s[i].norm()
                    && self.s[j].im * self.s[i].im >= 0.0
                {
                    used[j] = true;
                    sum += self.r[j];
                }
            }
            if sum.norm() > best {
                best = sum.norm();
                tau = 1.0 / self.s[i].re.abs();
            }
        }
        tau
    }

    /// Σ_{k=1}^{lags} ρ_k² of the unit-variance sampled process (closed form).
    fn sum_squared_autocorrelation(&self, lags: usize) -> f64 {
        let mut acc = Complex::new(0.0, 0.0);
        for i in 0..self.a.len() {
            for j in 0..self.a.len() {
                let b = self.a[i] * self.a[j];
                let one_minus_b = -cexpm1((self.s[i] + self.s[j]) * self.t);
                let g = if one_minus_b.norm() < 1e-300 {
                    Complex::new(lags as f64, 0.0)
                } else {
                    let bk = ((self.s[i] + self.s[j]) * (self.t * lags as f64)).exp();
                    b * (Complex::new(1.0, 0.0) - bk) / one_minus_b
                };
                acc += self.r[i] * self.r[j] * g;
            }
        }
        acc.re.max(0.0)
    }
}

/// (pole modes for [`ModalSpectrum`], all poles, zeros), Hz.
type Roots = (Vec<Complex<f64>>, Vec<Complex<f64>>, Vec<Complex<f64>>);

/// Per pole: gradient of ln |p| (and of ln ζ for a complex one); per zero: of ln |z|.
type RootGradients = (Vec<(Vec<f64>, Option<Vec<f64>>)>, Vec<Vec<f64>>);

/// Layout of the time-model parameter vector θ (all natural logarithms, frequencies in Hz):
/// per pole pair (ln ω_n, ln ζ), then ln |p| of an odd real pole, then ln |z| of each
/// (real, minimum-phase) zero. A pair with ζ < 1 is a complex pair -ζω_n ± jω_n√(1-ζ²),
/// with ζ >= 1 two real poles -ω_n (ζ ∓ √(ζ²-1)).
#[derive(Debug, Clone, Copy)]
struct RootLayout {
    n_poles: usize,
    n_zeros: usize,
}

impl RootLayout {
    fn len(&self) -> usize {
        self.n_poles + self.n_zeros
    }
    fn n_pairs(&self) -> usize {
        self.n_poles / 2
    }
    /// (pole modes for [`ModalSpectrum`], all poles, zeros), Hz.
    fn roots(&self, theta: &[f64]) -> Roots {
        let mut modes = Vec::with_capacity(self.n_poles);
        let mut poles = Vec::with_capacity(self.n_poles);
        let mut k = 0;
        for _ in 0..self.n_pairs() {
            let w = theta[k].exp();
            let mut z = theta[k + 1].exp();
            k += 2;
            // Keep away from the double pole at ζ = 1 (residues; model moves by 1e-8).
            if (z - 1.0).abs() < 1e-8 {
                z = if z < 1.0 { 1.0 - 1e-8 } else { 1.0 + 1e-8 };
            }
            if z < 1.0 {
                let p = Complex::new(-z * w, w * (1.0 - z * z).sqrt());
                modes.push(p);
                poles.push(p);
                poles.push(p.conj());
            } else {
                let d = (z * z - 1.0).sqrt();
                // ζ - √(ζ²-1) = 1 / (ζ + √(ζ²-1)) without cancellation.
                let slow = Complex::new(-w / (z + d), 0.0);
                let fast = Complex::new(-w * (z + d), 0.0);
                modes.push(slow);
                modes.push(fast);
                poles.push(slow);
                poles.push(fast);
            }
        }
        if self.n_poles % 2 == 1 {
            let p = Complex::new(-theta[k].exp(), 0.0);
            modes.push(p);
            poles.push(p);
            k += 1;
        }
        let zeros = (0..self.n_zeros)
            .map(|i| Complex::new(-theta[k + i].exp(), 0.0))
            .collect();
        (modes, poles, zeros)
    }

    fn spectrum(&self, theta: &[f64], t: f64) -> Option<ModalSpectrum> {
        let (modes, _, zeros) = self.roots(theta);
        ModalSpectrum::new(&modes, &zeros, t)
    }

    /// Per root of `roots(theta).1` / `.2` (poles then zeros): gradient of ln |root| and,
    /// for complex poles, of ln ζ, with respect to θ.
    fn root_gradients(&self, theta: &[f64]) -> RootGradients {
        let n = self.len();
        let unit = |i: usize| {
            let mut g = vec![0.0; n];
            g[i] = 1.0;
            g
        };
        let mut poles = Vec::new();
        let mut k = 0;
        for _ in 0..self.n_pairs() {
            let z = theta[k + 1].exp();
            if z < 1.0 {
                for _ in 0..2 {
                    poles.push((unit(k), Some(unit(k + 1))));
                }
            } else {
                // ln|p∓| = ln ω + ln(ζ ∓ √(ζ²-1)); d/d ln ζ = ∓ζ / √(ζ²-1).
                let d = (z * z - 1.0).sqrt().max(1e-12);
                for sign in [-1.0, 1.0] {
                    let mut g = unit(k);
                    g[k + 1] = sign * z / d;
                    poles.push((g, None));
                }
            }
            k += 2;
        }
        if self.n_poles % 2 == 1 {
            poles.push((unit(k), None));
            k += 1;
        }
        let zeros = (0..self.n_zeros).map(|i| unit(k + i)).collect();
        (poles, zeros)
    }
}

/// Fourier frequencies k / (n T), k = 1..⌊(n-1)/2⌋ (0 and the Nyquist frequency left out),
/// pooled into blocks of [`POOL_RELATIVE_WIDTH`].
#[derive(Debug, Clone)]
struct Blocks {
    /// First bin (1-based) and number of bins of each block.
    range: Vec<(usize, usize)>,
    /// Bins per block, as f64.
    k: Vec<f64>,
    /// Mean frequency of each block, Hz.
    freq_hz: Vec<f64>,
    /// 1 - cos(2π f T) at the block frequency.
    hc: Vec<f64>,
    /// Total number of Fourier frequencies.
    total: f64,
}

impl Blocks {
    fn new(n: usize, t: f64) -> Self {
        let top = n.saturating_sub(1) / 2;
        let mut out = Blocks {
            range: Vec::new(),
            k: Vec::new(),
            freq_hz: Vec::new(),
            hc: Vec::new(),
            total: top as f64,
        };
        let mut k = 1;
        while k <= top {
            let len = ((k as f64 * POOL_RELATIVE_WIDTH) as usize).clamp(1, top + 1 - k);
            let f = (k as f64 + 0.5 * (len as f64 - 1.0)) / (n as f64 * t);
            let s = (std::f64::consts::PI * f * t).sin();
            out.range.push((k, len));
            out.k.push(len as f64);
            out.freq_hz.push(f);
            out.hc.push(2.0 * s * s);
            k += len;
        }
        out
    }
    /// Mean of `per_bin` (indexed by bin - 1) over each block.
    fn pool(&self, per_bin: &[f64]) -> Vec<f64> {
        self.range
            .iter()
            .map(|&(k, len)| per_bin[k - 1..k - 1 + len].iter().sum::<f64>() / len as f64)
            .collect()
    }
    fn len(&self) -> usize {
        self.k.len()
    }
}

/// Solves (F + μ diag F) d = -g over the free parameters (those not held at a bound by the
/// gradient), a Levenberg-Marquardt-damped Fisher-scoring step.
fn scoring_step(
    fisher: &DMatrix<f64>,
    grad: &DVector<f64>,
    mu: f64,
    free: &[usize],
) -> Option<DVector<f64>> {
    let nf = free.len();
    let mut a = DMatrix::zeros(nf, nf);
    let mut b = DVector::zeros(nf);
    let scale = free
        .iter()
        .map(|&i| fisher[(i, i)].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    for (ii, &i) in free.iter().enumerate() {
        b[ii] = -grad[i];
        for (jj, &j) in free.iter().enumerate() {
            a[(ii, jj)] = fisher[(i, j)];
        }
        a[(ii, ii)] += mu * fisher[(i, i)].abs().max(1e-12 * scale) + 1e-14 * scale;
    }
    let d = a.cholesky()?.solve(&b);
    let mut out = DVector::zeros(grad.len());
    for (ii, &i) in free.iter().enumerate() {
        out[i] = d[ii];
    }
    Some(out)
}

/// Minimizes a negative log-likelihood by damped Fisher scoring within box bounds.
/// `derivs` returns (value, gradient, expected information); `value` only the value.
/// Returns (argmin, min). Steps are capped at 2 in each (logarithmic) parameter.
fn fisher_scoring<V, D>(
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    value: &V,
    derivs: &D,
    max_iter: usize,
) -> (Vec<f64>, f64)
where
    V: Fn(&[f64]) -> f64,
    D: Fn(&[f64]) -> Option<(f64, DVector<f64>, DMatrix<f64>)>,
{
    let n = x0.len();
    let clamp = |x: &mut [f64]| {
        for i in 0..n {
            x[i] = x[i].clamp(lower[i], upper[i]);
        }
    };
    let mut x = x0.to_vec();
    clamp(&mut x);
    let Some((mut f, mut g, mut fi)) = derivs(&x) else {
        return (x, f64::INFINITY);
    };
    let mut mu = 1e-3;
    for _ in 0..max_iter {
        let free: Vec<usize> = (0..n)
            .filter(|&i| !((x[i] <= lower[i] && g[i] > 0.0) || (x[i] >= upper[i] && g[i] < 0.0)))
            .collect();
        if free.is_empty() {
            break;
        }
        let mut accepted = false;
        while mu < 1e12 {
            let Some(mut d) = scoring_step(&fi, &g, mu, &free) else {
                mu *= 10.0;
                continue;
            };
            let big = d.amax();
            if big > 2.0 {
                d *= 2.0 / big;
            }
            let mut trial: Vec<f64> = x.iter().zip(d.iter()).map(|(a, b)| a + b).collect();
            clamp(&mut trial);
            let ft = value(&trial);
            if ft.is_finite() && ft <= f {
                let decrease = f - ft;
                let step = trial
                    .iter()
                    .zip(&x)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                x = trial;
                let Some((nf, ng, nfi)) = derivs(&x) else {
                    return (x, ft);
                };
                f = nf;
                g = ng;
                fi = nfi;
                mu = (mu * 0.1).max(1e-9);
                accepted = true;
                if decrease < 1e-9 * (1.0 + f.abs()) * 1e-3 && step < 1e-6 {
                    return (x, f);
                }
                break;
            }
            mu *= 10.0;
        }
        if !accepted {
            break;
        }
    }
    (x, f)
}

/// Inverse of a (possibly singular) information matrix: eigenvalues below 1e-14 of the
/// largest count as 1e-14 of it (an unidentified direction gets a huge variance).
fn information_inverse(fisher: &DMatrix<f64>) -> DMatrix<f64> {
    let sym = (fisher + fisher.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let floor = (1e-14 * top).max(1e-300);
    let mut inv = DMatrix::zeros(fisher.nrows(), fisher.ncols());
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        let v = eig.eigenvectors.column(k);
        inv += v * v.transpose() / l.max(floor);
    }
    inv
}

/// Whittle likelihood of one (or a channel-averaged) periodogram: pooled blocks with
/// S = v (s(f; θ) + w T), s the unit-variance sampled spectrum, w the white variance over
/// the model's; parameters φ = (θ, ln w, ln v). The blocks' likelihood is that of averaged
/// ordinates, K (ln S + Ī / S).
struct ScalarWhittle<'a> {
    blocks: &'a Blocks,
    ibar: Vec<f64>,
    layout: RootLayout,
    t: f64,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl ScalarWhittle<'_> {
    fn dim(&self) -> usize {
        self.layout.len() + 2
    }
    fn unit(&self, theta: &[f64]) -> Option<Vec<f64>> {
        let ms = self.layout.spectrum(theta, self.t)?;
        let s: Vec<f64> = self.blocks.hc.iter().map(|&h| ms.eval_hc(h)).collect();
        s.iter().all(|v| v.is_finite() && *v > 0.0).then_some(s)
    }
    /// Whether the leading entries `phi` lie within the bounds.
    fn in_bounds(&self, phi: &[f64]) -> bool {
        phi.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(v, (lo, hi))| v.is_finite() && *v >= *lo && *v <= *hi)
    }
    /// NLL with v profiled out (v̂ = mean of Ī / (s + wT) weighted by K), over (θ, ln w).
    fn profile_nll(&self, x: &[f64]) -> f64 {
        let nr = self.layout.len();
        if !self.in_bounds(x) {
            return f64::INFINITY;
        }
        let Some(s) = self.unit(&x[..nr]) else {
            return f64::INFINITY;
        };
        let wt = x[nr].exp() * self.t;
        let (mut a, mut l) = (0.0, 0.0);
        for ((s, k), i) in s.iter().zip(&self.blocks.k).zip(&self.ibar) {
            a += k * i / (s + wt);
            l += k * (s + wt).ln();
        }
        let nt = self.blocks.total;
        nt * (a / nt).ln() + l + nt
    }
    /// v̂ at (θ, ln w).
    fn profile_variance(&self, x: &[f64]) -> f64 {
        let nr = self.layout.len();
        let Some(s) = self.unit(&x[..nr]) else {
            return f64::NAN;
        };
        let wt = x[nr].exp() * self.t;
        let a: f64 = s
            .iter()
            .zip(&self.blocks.k)
            .zip(&self.ibar)
            .map(|((s, k), i)| k * i / (s + wt))
            .sum();
        a / self.blocks.total
    }
    fn nll(&self, phi: &[f64]) -> f64 {
        let nr = self.layout.len();
        if !self.in_bounds(phi) {
            return f64::INFINITY;
        }
        let Some(s) = self.unit(&phi[..nr]) else {
            return f64::INFINITY;
        };
        let wt = phi[nr].exp() * self.t;
        let v = phi[nr + 1].exp();
        s.iter()
            .zip(&self.blocks.k)
            .zip(&self.ibar)
            .map(|((s, k), i)| {
                let m = v * (s + wt);
                k * (m.ln() + i / m)
            })
            .sum()
    }
    /// Gradients of ln S per block with respect to φ (central differences for θ).
    fn log_spectrum_gradients(&self, phi: &[f64]) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
        let nr = self.layout.len();
        let s = self.unit(&phi[..nr])?;
        let wt = phi[nr].exp() * self.t;
        let v = phi[nr + 1].exp();
        let h = 1e-5;
        let mut grads = vec![vec![0.0; self.dim()]; self.blocks.len()];
        for r in 0..nr {
            let mut p = phi[..nr].to_vec();
            p[r] += h;
            let sp = self.unit(&p)?;
            p[r] -= 2.0 * h;
            let sm = self.unit(&p)?;
            for (b, g) in grads.iter_mut().enumerate() {
                g[r] = (sp[b] - sm[b]) / (2.0 * h) / (s[b] + wt);
            }
        }
        for (b, g) in grads.iter_mut().enumerate() {
            g[nr] = wt / (s[b] + wt);
            g[nr + 1] = 1.0;
        }
        let model: Vec<f64> = s.iter().map(|s| v * (s + wt)).collect();
        Some((model, grads))
    }
    fn derivs(&self, phi: &[f64]) -> Option<(f64, DVector<f64>, DMatrix<f64>)> {
        let (model, grads) = self.log_spectrum_gradients(phi)?;
        let d = self.dim();
        let mut f = 0.0;
        let mut g = DVector::zeros(d);
        let mut fi = DMatrix::zeros(d, d);
        for b in 0..self.blocks.len() {
            let k = self.blocks.k[b];
            let ratio = self.ibar[b] / model[b];
            f += k * (model[b].ln() + ratio);
            let gb = &grads[b];
            for i in 0..d {
                g[i] += k * (1.0 - ratio) * gb[i];
                for j in 0..=i {
                    fi[(i, j)] += k * gb[i] * gb[j];
                }
            }
        }
        for i in 0..d {
            for j in 0..i {
                fi[(j, i)] = fi[(i, j)];
            }
        }
        Some((f, g, fi))
    }
    /// The expected information at φ.
    fn information(&self, phi: &[f64]) -> Option<DMatrix<f64>> {
        self.derivs(phi).map(|(_, _, fi)| fi)
    }
    /// NLL of white noise (S constant, its ML level).
    fn white_nll(&self) -> f64 {
        let nt = self.blocks.total;
        let mean = self
            .ibar
            .iter()
            .zip(&self.blocks.k)
            .map(|(i, k)| i * k)
            .sum::<f64>()
            / nt;
        nt * mean.ln() + nt
    }
}

/// Starting points of the time-model parameters θ for a corner frequency `fc` (Hz): the
/// pairs spread above it, the zeros above the poles (as the band fit's starts).
fn starts(layout: RootLayout, fc: f64) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for &(pole_spread, zero_ratio, zeta) in &[
        (10.0_f64, 2.0_f64, 0.7_f64),
        (20.0, 1.5, 0.5),
        (5.0, 3.0, 1.2),
        (30.0, 2.5, 0.9),
    ] {
        let mut theta = Vec::with_capacity(layout.len());
        for i in 0..layout.n_pairs() {
            theta.push((fc * pole_spread.powi(i as i32)).ln());
            theta.push(zeta.ln());
        }
        if layout.n_poles % 2 == 1 {
            theta.push(
                (fc * pole_spread.powi(layout.n_pairs() as i32))
                    .ln()
                    .max((fc * 0.5).ln()),
            );
        }
        for i in 0..layout.n_zeros {
            theta.push((fc * zero_ratio * pole_spread.powi(i as i32)).ln());
        }
        out.push(theta);
    }
    out
}

/// Corner frequency of a pooled periodogram: where its average over bands of at least 16
/// bins (and 20 % in frequency) first falls below half the lowest band's.
#[allow(clippy::needless_range_loop)]
fn corner_frequency(blocks: &Blocks, ibar: &[f64]) -> f64 {
    let n = blocks.len();
    let mut bands: Vec<(f64, f64)> = Vec::new();
    let (mut s, mut w, mut sf, mut f0) = (0.0, 0.0, 0.0, blocks.freq_hz[0]);
    for b in 0..n {
        s += ibar[b] * blocks.k[b];
        sf += blocks.freq_hz[b] * blocks.k[b];
        w += blocks.k[b];
        if (w >= 16.0 && blocks.freq_hz[b] >= 1.2 * f0) || b + 1 == n {
            bands.push((sf / w, s / w));
            (s, w, sf) = (0.0, 0.0, 0.0);
            f0 = blocks.freq_hz[(b + 1).min(n - 1)];
        }
    }
    let low = bands[0].1;
    bands
        .iter()
        .find(|(_, v)| *v < 0.5 * low)
        .map(|(f, _)| *f)
        .unwrap_or(bands[bands.len() / 2].0)
}

/// Result of [`fit_scalar`]: φ = (θ, ln w, ln v) and the NLL.
struct ScalarFit {
    phi: Vec<f64>,
    nll: f64,
}

/// Maximizes a [`ScalarWhittle`] likelihood: Nelder-Mead on the profile likelihood from
/// each of the [`starts`], then Fisher scoring on the full one. Returns the local maxima
/// found, best first (the joint fit starts from several: the channel-averaged likelihood
/// sometimes prefers a slow pole-zero pair that the cross-spectra reject).
fn fit_scalar(w: &ScalarWhittle<'_>, fc: f64) -> Vec<ScalarFit> {
    let nr = w.layout.len();
    let prepare = |mut theta: Vec<f64>| {
        for (i, v) in theta.iter_mut().enumerate() {
            *v = v.clamp(w.lower[i] + 0.1, w.upper[i] - 0.1);
        }
        theta.push(0.01f64.ln().clamp(w.lower[nr], w.upper[nr]));
        theta
    };
    // Starts: the templates at the data's corner frequency, and each template at the
    // corner (on a grid of factors 1.5 over the fitted band) where its likelihood is best,
    // so a corner estimate thrown by the scatter of the lowest bins costs nothing.
    let mut initial: Vec<Vec<f64>> = starts(w.layout, fc).into_iter().map(prepare).collect();
    let (f_lo, f_hi) = (w.blocks.freq_hz[0], w.blocks.freq_hz[w.blocks.len() - 1]);
    let grid: Vec<f64> = (0..)
        .map(|i| 2.0 * f_lo * 1.5f64.powi(i))
        .take_while(|f| *f < 0.5 * f_hi)
        .collect();
    for k in 0..initial.len() {
        let best = grid
            .iter()
            .map(|&f| prepare(starts(w.layout, f).swap_remove(k)))
            .map(|th| (w.profile_nll(&th), th))
            .filter(|(v, _)| v.is_finite())
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, th)) = best
            && !initial.contains(&th)
        {
            initial.push(th);
        }
    }
    let mut found: Vec<ScalarFit> = Vec::new();
    for theta in initial {
        let (x, v) = nelder_mead(
            &|x: &[f64]| w.profile_nll(x),
            &theta,
            0.5,
            300 * (nr + 1),
            1e-10,
        );
        if !v.is_finite() {
            continue;
        }
        let mut phi = x.clone();
        phi.push(w.profile_variance(&x).ln());
        let (phi, f) = fisher_scoring(
            &phi,
            &w.lower,
            &w.upper,
            &|p: &[f64]| w.nll(p),
            &|p: &[f64]| w.derivs(p),
            200,
        );
        if f.is_finite() {
            found.push(ScalarFit { phi, nll: f });
        }
    }
    found.sort_by(|a, b| a.nll.total_cmp(&b.nll));
    // Distinct maxima only (θ within 1e-3).
    let mut out: Vec<ScalarFit> = Vec::new();
    for f in found {
        if !out.iter().any(|o| {
            o.phi[..nr]
                .iter()
                .zip(&f.phi[..nr])
                .all(|(a, b)| (a - b).abs() < 1e-3)
        }) {
            out.push(f);
        }
    }
    out
}

/// Joint Whittle likelihood of m channels with the separable model of (6.5), (6.9): the
/// cross-spectral matrix S(f) = v s(f; θ) Σ + T diag(q), Σ the spatial covariance of the
/// rays (c P_II of the fitted kernel), s the unit sampled time spectrum, q_j the white
/// variance of channel j. Parameters φ = (θ, ln v, ln q_1..ln q_m). With W = Q^{-1/2} Σ
/// Q^{-1/2} = U Λ U^T, S = Q^{1/2} U D U^T Q^{1/2} with D = diag(v s λ_i + T): the channel
/// combinations U^T Q^{-1/2} x are independent, and those with λ_i ≈ 0 (on the collinear
/// Fig. 6.6 layout three double differences cancel the turbulence exactly) are white and
/// pin the white levels.
struct JointWhittle<'a> {
    blocks: &'a Blocks,
    /// Real part of the pooled cross-periodogram per block.
    cross: Vec<DMatrix<f64>>,
    sigma: DMatrix<f64>,
    layout: RootLayout,
    t: f64,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

/// Per-evaluation quantities of a [`JointWhittle`] at φ.
struct JointState {
    s: Vec<f64>,
    v: f64,
    lambda: Vec<f64>,
    u: DMatrix<f64>,
    /// V = Q^{-1/2} U.
    vq: DMatrix<f64>,
    ln_det_q: f64,
}

impl JointWhittle<'_> {
    fn m(&self) -> usize {
        self.sigma.nrows()
    }
    fn dim(&self) -> usize {
        self.layout.len() + 1 + self.m()
    }
    fn unit(&self, theta: &[f64]) -> Option<Vec<f64>> {
        let ms = self.layout.spectrum(theta, self.t)?;
        let s: Vec<f64> = self.blocks.hc.iter().map(|&h| ms.eval_hc(h)).collect();
        s.iter().all(|v| v.is_finite() && *v > 0.0).then_some(s)
    }
    fn state(&self, phi: &[f64]) -> Option<JointState> {
        if !phi
            .iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(v, (lo, hi))| v.is_finite() && *v >= *lo && *v <= *hi)
        {
            return None;
        }
        let nr = self.layout.len();
        let m = self.m();
        let s = self.unit(&phi[..nr])?;
        let v = phi[nr].exp();
        let q: Vec<f64> = phi[nr + 1..].iter().map(|l| l.exp()).collect();
        let w = DMatrix::from_fn(m, m, |i, j| self.sigma[(i, j)] / (q[i] * q[j]).sqrt());
        let eig = w.symmetric_eigen();
        let lambda: Vec<f64> = eig.eigenvalues.iter().map(|l| l.max(0.0)).collect();
        let u = eig.eigenvectors;
        let vq = DMatrix::from_fn(m, m, |i, k| u[(i, k)] / q[i].sqrt());
        Some(JointState {
            s,
            v,
            lambda,
            u,
            vq,
            ln_det_q: phi[nr + 1..].iter().sum(),
        })
    }
    fn nll(&self, phi: &[f64]) -> f64 {
        let Some(st) = self.state(phi) else {
            return f64::INFINITY;
        };
        let m = self.m();
        let mut f = 0.0;
        for b in 0..self.blocks.len() {
            let mv = &self.cross[b] * &st.vq;
            let mut acc = st.ln_det_q;
            for i in 0..m {
                let d = st.v * st.s[b] * st.lambda[i] + self.t;
                let jii = st.vq.column(i).dot(&mv.column(i));
                acc += d.ln() + jii / d;
            }
            f += self.blocks.k[b] * acc;
        }
        f
    }
    #[allow(clippy::needless_range_loop)]
    fn derivs(&self, phi: &[f64]) -> Option<(f64, DVector<f64>, DMatrix<f64>)> {
        let st = self.state(phi)?;
        let nr = self.layout.len();
        let m = self.m();
        let dim = self.dim();
        // ∂s/∂θ_r per block, central differences.
        let h = 1e-5;
        let mut ds = vec![vec![0.0; self.blocks.len()]; nr];
        for (r, dsr) in ds.iter_mut().enumerate() {
            let mut p = phi[..nr].to_vec();
            p[r] += h;
            let sp = self.unit(&p)?;
            p[r] -= 2.0 * h;
            let sm = self.unit(&p)?;
            for b in 0..self.blocks.len() {
                dsr[b] = (sp[b] - sm[b]) / (2.0 * h);
            }
        }
        let mut f = 0.0;
        let mut g = DVector::zeros(dim);
        let mut fi = DMatrix::zeros(dim, dim);
        let t = self.t;
        let mut ga = vec![0.0; nr + 1];
        for b in 0..self.blocks.len() {
            let k = self.blocks.k[b];
            let jt = st.vq.transpose() * &self.cross[b] * &st.vq;
            let d: Vec<f64> = (0..m).map(|i| st.v * st.s[b] * st.lambda[i] + t).collect();
            let mut acc = st.ln_det_q;
            for i in 0..m {
                acc += d[i].ln() + jt[(i, i)] / d[i];
            }
            f += k * acc;
            // Turbulence parameters: G_a = g_a Λ.
            for (r, gr) in ga.iter_mut().enumerate().take(nr) {
                *gr = st.v * ds[r][b];
            }
            ga[nr] = st.v * st.s[b];
            let mut c1 = 0.0; // Σ λ/d - λ J/d²
            let mut c2 = 0.0; // Σ λ²/d²
            for i in 0..m {
                let l = st.lambda[i];
                c1 += l / d[i] - l * jt[(i, i)] / (d[i] * d[i]);
                c2 += l * l / (d[i] * d[i]);
            }
            for a in 0..=nr {
                g[a] += k * ga[a] * c1;
                for bb in 0..=a {
                    fi[(a, bb)] += k * ga[a] * ga[bb] * c2;
                }
            }
            // White levels: G_j = T u_j u_j^T, u_j = row j of U.
            for j in 0..m {
                let y: Vec<f64> = (0..m).map(|i| st.u[(j, i)] / d[i]).collect();
                let tr: f64 = (0..m).map(|i| st.u[(j, i)] * st.u[(j, i)] / d[i]).sum();
                let mut quad = 0.0;
                for i in 0..m {
                    for l in 0..m {
                        quad += y[i] * jt[(i, l)] * y[l];
                    }
                }
                g[nr + 1 + j] += k * t * (tr - quad);
                let cross_turb: f64 = (0..m)
                    .map(|i| st.lambda[i] * st.u[(j, i)] * st.u[(j, i)] / (d[i] * d[i]))
                    .sum();
                for a in 0..=nr {
                    fi[(nr + 1 + j, a)] += k * ga[a] * t * cross_turb;
                }
                for l in 0..=j {
                    let e: f64 = (0..m).map(|i| st.u[(j, i)] * st.u[(l, i)] / d[i]).sum();
                    fi[(nr + 1 + j, nr + 1 + l)] += k * t * t * e * e;
                }
            }
        }
        for i in 0..dim {
            for j in 0..i {
                fi[(j, i)] = fi[(i, j)];
            }
        }
        Some((f, g, fi))
    }
}
/// A recording of static channels: TOF fluctuation samples (s) of known rays.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Sample period, s.
    pub sample_period_s: f64,
    /// The ray of each channel (column).
    pub rays: Vec<Ray>,
    /// Samples, rows = time, columns = channels, s (any constant offset is removed).
    pub samples: DMatrix<f64>,
}

/// What [`identify`] does with outlying samples found by [`screen`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutlierPolicy {
    /// Undo carrier slips (subtract the whole periods) and replace spikes by interpolation
    /// between their neighbours; refuse a channel with more spikes and slip events than
    /// [`MAX_REPAIRED_FRACTION`] of its samples ([`Screening::outlier_fractions`]).
    #[default]
    Repair,
    /// Refuse a recording with any outlying sample.
    Refuse,
    /// Fit the samples as they are (the outliers are still counted and reported).
    Keep,
}

/// Largest fraction of a channel's samples that may be spikes or start a carrier slip for
/// [`OutlierPolicy::Repair`] to repair them.
pub const MAX_REPAIRED_FRACTION: f64 = 0.01;

/// Carrier period of the thesis's range finder, s (40 kHz, Sec. 4.3): a lost or extra
/// period shifts a TOF by a multiple of it (the carrier slips of Sec. 4.3.3).
pub const CARRIER_PERIOD_S: f64 = 25e-6;

/// Options of [`identify`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyOptions {
    /// Kernel shape to fit.
    pub kernel: KernelShape,
    /// Number of poles of the time model.
    pub n_poles: usize,
    /// Number of zeros of the time model (< n_poles).
    pub n_zeros: usize,
    /// Remove a least-squares line from each channel (slow drifts of temperature, Sec. 1.2)
    /// instead of only the mean. On by default: a drift of 1 us per hour on a 0.29 us
    /// channel carries half its variance; the line removes a negligible part of the
    /// turbulence of a recording many time constants long.
    pub detrend: bool,
    /// What to do with outlying samples (spikes and carrier slips, [`screen`]).
    pub outliers: OutlierPolicy,
    /// Carrier period for the slip detection, s (0 disables it).
    pub carrier_period_s: f64,
    /// Fit the time model to the joint likelihood of all channels (cross-spectra included)
    /// when the spatial fit determines the correlation distance; otherwise (or when false)
    /// to the channel-averaged spectrum.
    pub joint: bool,
}

impl Default for IdentifyOptions {
    /// Exponential kernel, 3rd-order time model with two zeros (as the thesis's fit),
    /// detrending, repair of outliers at the 25 us carrier, joint multichannel fit.
    fn default() -> Self {
        Self {
            kernel: KernelShape::Exponential,
            n_poles: 3,
            n_zeros: 2,
            detrend: true,
            outliers: OutlierPolicy::Repair,
            carrier_period_s: CARRIER_PERIOD_S,
            joint: true,
        }
    }
}

/// What [`screen`] found in one channel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChannelScreening {
    /// Samples off a whole number of carrier periods (carrier slips, Sec. 4.3.3), relative
    /// to the channel's most common state.
    pub slip_samples: usize,
    /// Runs of consecutive slipped samples.
    pub slip_events: usize,
    /// Isolated outliers (not slips): farther than 8 robust STDs from the running median of
    /// 7 samples.
    pub spikes: usize,
    /// Level jumps left after the repair (a step of the TOF, e.g. a moved microphone): first
    /// differences beyond 10 robust STDs. Reported, not repaired.
    pub jumps: usize,
    /// Slope of the least-squares line, s per s.
    pub trend_s_per_s: f64,
    /// Fraction of the channel's variance the line explains.
    pub trend_variance_fraction: f64,
}

/// Result of [`screen`], one entry per channel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Screening {
    /// Per channel.
    pub channels: Vec<ChannelScreening>,
}

impl Screening {
    /// Outliers of each channel over its samples: spikes plus slip events (a slip, however
    /// long, is undone exactly by whole periods; a spike is interpolated over).
    pub fn outlier_fractions(&self, n_samples: usize) -> Vec<f64> {
        self.channels
            .iter()
            .map(|c| (c.slip_events + c.spikes) as f64 / n_samples.max(1) as f64)
            .collect()
    }
}

/// Fraction of the variance of a channel above which an unremoved line is reported
/// ([`IdentifyWarning::Trend`]).
pub const TREND_WARNING_FRACTION: f64 = 0.05;

/// Something the caller should know about an identification.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum IdentifyWarning {
    /// The fitted principal time constant exceeds a tenth of the recording: the STD and the
    /// slow poles are uncertain (the sample variance of a recording a few time constants
    /// long falls short of the process variance).
    ShortRecord {
        /// Recording length, s.
        duration_s: f64,
        /// Principal time constant of the fit, s.
        time_constant_s: f64,
    },
    /// A line explains more than [`TREND_WARNING_FRACTION`] of a channel's variance and was
    /// not removed (`detrend` off).
    Trend {
        /// Channel index.
        channel: usize,
        /// Fraction of the variance.
        variance_fraction: f64,
    },
    /// Outlying samples were repaired (or kept, [`OutlierPolicy::Keep`]).
    Outliers {
        /// Channel index.
        channel: usize,
        /// Samples in carrier slips.
        slip_samples: usize,
        /// Spikes.
        spikes: usize,
        /// Whether they were repaired.
        repaired: bool,
    },
    /// The periodogram still rises toward the lowest frequencies (its mean over the Fourier
    /// frequencies 1..4 / L exceeds [`LOW_FREQUENCY_RISE_LIMIT`] times that over 5..20 / L):
    /// the recording does not reach the low-frequency plateau of the spectrum, so the STD
    /// and the slow poles are underestimated (a recording far too short, or a drift).
    LowFrequenciesUnresolved {
        /// The ratio of the two means.
        ratio: f64,
    },
    /// Level jumps that are not carrier slips.
    Jumps {
        /// Channel index.
        channel: usize,
        /// Number of jumps.
        count: usize,
    },
    /// The recording is indistinguishable from white noise (likelihood ratio below
    /// [`WHITENESS_THRESHOLD`]): no correlated component at this sampling; the time model is
    /// not meaningful.
    NoCorrelatedComponent {
        /// Likelihood-ratio statistic against white noise.
        likelihood_ratio: f64,
    },
    /// A fitted pole lies beyond the Nyquist frequency: it is not resolved at this rate (it
    /// acts as part of the white floor).
    PoleBeyondNyquist {
        /// Index in the model's poles.
        index: usize,
        /// |pole|, Hz.
        modulus_hz: f64,
    },
    /// A real pole and a real zero nearly cancel (within 20 %, or closer than their
    /// combined ln-spread, up to 0.5): the pair is not separately identified.
    NearlyCancelling {
        /// Index in the model's poles.
        pole: usize,
        /// Index in the model's zeros.
        zero: usize,
    },
    /// The spatial kernel does not fit the channels' covariances: the generalized
    /// least-squares test of the off-diagonal covariances ([`KernelFitTest`]) rejects it at
    /// p below [`KERNEL_TEST_P_VALUE`] (the other kernel shape may fit; or the geometry is
    /// wrong, or the channels do not share one time correlation).
    KernelMisfit {
        /// The kernel that was fitted.
        kernel: KernelShape,
        /// Chi-square of the test.
        chi_square: f64,
        /// Its degrees of freedom.
        degrees_of_freedom: usize,
        /// Its p-value.
        p_value: f64,
    },
    /// The spatial fit cannot determine the correlation distance (one channel, or channels
    /// that do not constrain it); the STD at 1 m assumes this distance.
    CorrelationDistanceUndetermined {
        /// The distance assumed, m (Table 8.3 for the exponential kernel, Sec. 6.2.2 for
        /// the gaussian one).
        assumed_m: f64,
    },
}

impl std::fmt::Display for IdentifyWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::ShortRecord {
                duration_s,
                time_constant_s,
            } => write!(
                f,
                "the recording ({duration_s:.0} s) is shorter than 10 fitted time constants ({time_constant_s:.1} s): STD and slow poles are uncertain"
            ),
            Self::Trend {
                channel,
                variance_fraction,
            } => write!(
                f,
                "channel {}: a line explains {:.0} % of the variance and was not removed (detrend)",
                channel + 1,
                100.0 * variance_fraction
            ),
            Self::Outliers {
                channel,
                slip_samples,
                spikes,
                repaired,
            } => write!(
                f,
                "channel {}: {slip_samples} samples in carrier slips and {spikes} spikes {}",
                channel + 1,
                if *repaired { "repaired" } else { "kept" }
            ),
            Self::LowFrequenciesUnresolved { ratio } => write!(
                f,
                "the spectrum still rises toward the lowest frequencies ({ratio:.1}x over the next bins): the recording does not reach the low-frequency plateau, so the STD and the slow poles are underestimated (too short, or drifting)"
            ),
            Self::Jumps { channel, count } => write!(
                f,
                "channel {}: {count} level jumps that are not carrier slips (not repaired)",
                channel + 1
            ),
            Self::NoCorrelatedComponent { likelihood_ratio } => write!(
                f,
                "no correlated component: the recording is indistinguishable from white noise (likelihood ratio {likelihood_ratio:.1} < {WHITENESS_THRESHOLD}); the time model is not meaningful"
            ),
            Self::PoleBeyondNyquist { index, modulus_hz } => write!(
                f,
                "pole {} ({modulus_hz:.3} Hz) lies beyond the Nyquist frequency: not resolved at this sampling rate",
                index + 1
            ),
            Self::NearlyCancelling { pole, zero } => write!(
                f,
                "pole {} and zero {} nearly cancel: the pair is not separately identified",
                pole + 1,
                zero + 1
            ),
            Self::KernelMisfit {
                kernel,
                chi_square,
                degrees_of_freedom,
                p_value,
            } => write!(
                f,
                "the {} kernel does not fit the channels' covariances (chi-square {chi_square:.1} on {degrees_of_freedom} degrees of freedom, p-value {p_value:.1e}): try the other kernel shape, and check the geometry",
                match kernel {
                    KernelShape::Gaussian => "gaussian",
                    _ => "exponential",
                }
            ),
            Self::CorrelationDistanceUndetermined { assumed_m } => write!(
                f,
                "the channels do not determine the correlation distance; the STD at 1 m assumes D = {assumed_m} m"
            ),
        }
    }
}

/// Limit of the rise of the periodogram toward the lowest frequencies
/// ([`IdentifyWarning::LowFrequenciesUnresolved`]). On the plateau the ratio of two means of
/// 4 and 16 exponential ordinates exceeds 4 with probability below 1e-5. Recordings of the
/// thesis model at 10 Hz (seeds 1..6): flagged for 5, 4 and 5 of 6 at 30, 60 and 100 s,
/// for none at 200 and 400 s.
pub const LOW_FREQUENCY_RISE_LIMIT: f64 = 4.0;

/// Likelihood-ratio statistic (twice the log-likelihood gain over white noise) below which
/// a recording counts as white ([`IdentifyWarning::NoCorrelatedComponent`]). Set from 400
/// white recordings of 256 to 30 000 samples at 2 to 50 Hz, where the statistic (an
/// order-3 model has 6 extra parameters, some unidentified under white noise) stayed below
/// 23, while the thesis model's recordings exceed 500 even at 256 samples
/// (`tests/identify_whittle.rs`).
pub const WHITENESS_THRESHOLD: f64 = 30.0;

/// Which likelihood the time model was fitted to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeFitMethod {
    /// The periodogram of one channel, or the mean of the channels' periodograms (each
    /// normalized to unit variance; cross-spectra not used).
    ChannelAverage,
    /// The joint likelihood of all channels' cross-periodograms with the fitted spatial
    /// covariance and a white level per channel ([`IdentifyOptions::joint`]).
    Joint,
}

/// A fitted pole or zero with its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct RootEstimate {
    /// The root, Hz (s = 2π f).
    pub root_hz: Complex<f64>,
    /// Standard deviation of ln |root| from the Whittle Fisher information (the
    /// Cramér-Rao bound at the estimate): the root is known within a factor
    /// exp(ln_modulus_sd) either way (one sigma).
    pub ln_modulus_sd: f64,
    /// For a complex pole, the standard deviation of ln ζ (its damping ratio).
    pub ln_damping_sd: Option<f64>,
    /// ln_modulus_sd <= [`IDENTIFIED_LN_SD`].
    pub identified: bool,
    /// |root| beyond the Nyquist frequency 1/(2T).
    pub beyond_nyquist: bool,
}

/// The time-model fit: the Whittle maximum-likelihood estimate and its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeFit {
    /// The fitted model, unit STD.
    pub model: GaussMarkov,
    /// Which likelihood was maximized.
    pub method: TimeFitMethod,
    /// One per pole of `model` (same order).
    pub poles: Vec<RootEstimate>,
    /// One per zero of `model` (same order).
    pub zeros: Vec<RootEstimate>,
    /// Fraction of the (normalized, channel-averaged) variance that is white.
    pub white_variance_fraction: f64,
    /// Standard deviation of ln `white_variance_fraction` (Fisher information).
    pub white_ln_sd: f64,
    /// White STD of each channel (receiver background and reverberation, Sec. 5.2.4), in
    /// the units of the samples.
    pub channel_white_std: Vec<f64>,
    /// Twice the log-likelihood gain of the fit over white noise (channel-averaged
    /// spectrum).
    pub likelihood_ratio_vs_white: f64,
    /// `likelihood_ratio_vs_white` >= [`WHITENESS_THRESHOLD`].
    pub correlated: bool,
    /// Fourier frequencies used (k / (n T), k = 1..⌊(n-1)/2⌋).
    pub n_fourier_frequencies: usize,
    /// Blocks they were pooled into.
    pub n_blocks: usize,
    /// Lowest and highest fitted frequency, Hz.
    pub frequency_range_hz: (f64, f64),
    /// Covariance of θ (the ln-parameters of [`TimeFit::parameter_names`]) from the
    /// inverse Fisher information.
    pub parameter_covariance: DMatrix<f64>,
    /// The fitted parameters: θ (the ln-roots), then the likelihood's scale parameters
    /// (see `parameter_names`).
    pub parameters: Vec<f64>,
    /// Names of the parameters of `parameters` and `parameter_covariance`.
    pub parameter_names: Vec<String>,
    /// RMS difference of the model and the channel-averaged periodogram in 48 log-spaced
    /// bands (bins weighted), dB.
    pub band_rms_db: f64,
}

/// p-value below which [`IdentifyWarning::KernelMisfit`] is raised.
pub const KERNEL_TEST_P_VALUE: f64 = 1e-3;

/// Goodness-of-fit test of the spatial kernel: the generalized least-squares fit of
/// `c P_ij(D)` to the off-diagonal empirical covariances `C_ij` (`i < j`; the white parts of
/// the channels do not enter them) with their sampling covariance
/// `(C_ik C_jl + C_il C_jk) / N_eff`; its minimum is asymptotically chi-square with
/// `m (m - 1) / 2 - 2` degrees of freedom when the kernel is right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelFitTest {
    /// Minimum of the generalized least-squares objective.
    pub chi_square: f64,
    /// Degrees of freedom: off-diagonal elements minus two (amplitude and D).
    pub degrees_of_freedom: usize,
    /// Probability of a chi-square at least this large under the kernel.
    pub p_value: f64,
    /// The generalized least-squares estimate of the correlation distance, m.
    pub correlation_distance_m: f64,
}

/// Result of [`identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// TOF STD of a 1 m ray due to the turbulence (white components excluded), s.
    pub std_at_1m_s: f64,
    /// Relative standard error of `std_at_1m_s`: with a determined correlation distance the
    /// sd of ln STD from the space fit's covariance of (ln amplitude, ln D) (the 1 m ray's
    /// variance depends on D); otherwise from the sample size alone, 1/sqrt(2 N_eff) with the
    /// effective samples of the fitted time model.
    pub std_relative_standard_error: f64,
    /// Fitted correlation distance (D1 or D2), m (the generalized least-squares estimate when
    /// [`Self::kernel_test`] is present); the assumed one if not determined.
    pub correlation_distance_m: f64,
    /// Whether the channels determine the correlation distance (the misfit rises to twice
    /// its minimum on both sides within 0.01..30 m).
    pub correlation_distance_determined: bool,
    /// RMS misfit of the fitted model covariance to the empirical one, relative to the
    /// channel variances (dimensionless, normalized covariance units).
    pub space_fit_rms: f64,
    /// Approximate 95 % interval of the correlation distance, m: `exp(ln D ± 1.96 sd)` with
    /// the sd of [`Self::correlation_distance_ln_sd`]; `(D, D)` when not determined.
    pub correlation_distance_range_m: (f64, f64),
    /// Standard deviation of ln D (the correlation distance), from the sampling covariance
    /// of the empirical channel covariance (see [`identify`], "Uncertainty of the space fit,
    /// and the kernel test"); 0 when the distance is not determined (assumed, not estimated).
    pub correlation_distance_ln_sd: f64,
    /// Goodness of fit of the spatial kernel (three or more channels, a determined
    /// correlation distance and the joint time fit; `None` otherwise).
    pub kernel_test: Option<KernelFitTest>,
    /// Fitted time model, scaled to unit STD.
    pub time_model: GaussMarkov,
    /// The time fit with its uncertainties.
    pub time_fit: TimeFit,
    /// RMS log-spectrum error of the time fit in log bands, dB ([`TimeFit::band_rms_db`]).
    pub spectrum_fit_rms_db: f64,
    /// Envelope time constant of the fitted model's principal pole (the one carrying most of
    /// the variance, as [`GaussMarkov::principal_time_constant_s`] but with poles within 1 %
    /// of each other taken together, so a near-double pole whose residues cancel does not
    /// count as principal), s.
    pub dominant_time_constant_s: f64,
    /// Fraction of the (normalized, channel-averaged) variance that the fit attributes to a
    /// white component (receiver background and reverberation, Sec. 5.2.4).
    pub white_variance_fraction: f64,
    /// Effective number of independent samples for a variance estimate.
    pub effective_samples: f64,
    /// Sample STD of each channel (after the screening's repairs and detrending), s.
    pub channel_std_s: Vec<f64>,
    /// What the screening found.
    pub screening: Screening,
    /// Things to know about the result.
    pub warnings: Vec<IdentifyWarning>,
}

/// Median of a slice (NaN for an empty one); reorders a copy.
fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut w = v.to_vec();
    let mid = w.len() / 2;
    let (_, m, _) = w.select_nth_unstable_by(mid, f64::total_cmp);
    let m = *m;
    if w.len() % 2 == 1 {
        m
    } else {
        let lo = w[..mid].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lo + m)
    }
}

/// Robust STD of `v`: 1.4826 MAD, but at least the 90 % quantile of |v - median| / 1.645
/// (quantized data have a zero MAD).
fn robust_sd(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let med = median(v);
    let mut dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
    let mad = 1.4826 * median(&dev);
    let i90 = ((dev.len() as f64 * 0.9) as usize).min(dev.len() - 1);
    let (_, q, _) = dev.select_nth_unstable_by(i90, f64::total_cmp);
    mad.max(*q / 1.645)
}

/// Median of at most 7 values (insertion sort on the stack).
fn small_median(v: &[f64]) -> f64 {
    let mut a = [0.0f64; 7];
    let n = v.len().min(7);
    a[..n].copy_from_slice(&v[..n]);
    for i in 1..n {
        let mut j = i;
        while j > 0 && a[j - 1] > a[j] {
            a.swap(j - 1, j);
            j -= 1;
        }
    }
    if n % 2 == 1 {
        a[n / 2]
    } else {
        0.5 * (a[n / 2 - 1] + a[n / 2])
    }
}

/// Screens one channel and returns its findings and the repaired samples (slips undone,
/// spikes interpolated).
fn screen_channel(x: &[f64], carrier_period_s: f64) -> (ChannelScreening, Vec<f64>) {
    let n = x.len();
    let mut out = ChannelScreening::default();
    let mut y = x.to_vec();
    if n < 8 {
        return (out, y);
    }
    let d: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    let sd_d = robust_sd(&d);
    // Carrier slips: first differences within a quarter period of a non-zero multiple.
    let p = carrier_period_s;
    if p > 0.0 && sd_d.is_finite() && 8.0 * sd_d < 0.25 * p {
        let mut offset = vec![0i64; n];
        let mut cum = 0i64;
        let mut any = false;
        for k in 0..n - 1 {
            let m = (d[k] / p).round();
            if m != 0.0 && (d[k] - m * p).abs() < 0.25 * p {
                cum += m as i64;
                any = true;
            }
            offset[k + 1] = cum;
        }
        // Reference: the most common state.
        let reference = if any {
            let mut sorted = offset.clone();
            sorted.sort_unstable();
            let (mut best, mut best_len, mut i) = (0i64, 0usize, 0usize);
            while i < n {
                let mut j = i;
                while j < n && sorted[j] == sorted[i] {
                    j += 1;
                }
                if j - i > best_len || (j - i == best_len && sorted[i].abs() < best.abs()) {
                    (best, best_len) = (sorted[i], j - i);
                }
                i = j;
            }
            best
        } else {
            0
        };
        let mut in_run = false;
        for (k, o) in offset.iter().enumerate() {
            let slipped = *o != reference;
            if slipped {
                out.slip_samples += 1;
                y[k] -= (o - reference) as f64 * p;
                if !in_run {
                    out.slip_events += 1;
                }
            }
            in_run = slipped;
        }
    }
    // Spikes: residuals from a running median of 7.
    let h = 3usize;
    let r: Vec<f64> = (0..n)
        .map(|k| y[k] - small_median(&y[k.saturating_sub(h)..(k + h + 1).min(n)]))
        .collect();
    let sd_r = robust_sd(&r);
    let spike: Vec<bool> = r
        .iter()
        .map(|v| sd_r > 0.0 && v.abs() > 8.0 * sd_r)
        .collect();
    out.spikes = spike.iter().filter(|s| **s).count();
    if out.spikes > 0 && out.spikes < n {
        let good: Vec<usize> = (0..n).filter(|&k| !spike[k]).collect();
        let mut gi = 0;
        for k in 0..n {
            if !spike[k] {
                continue;
            }
            while gi + 1 < good.len() && good[gi + 1] < k {
                gi += 1;
            }
            let before = good.get(gi).copied().filter(|&g| g < k);
            let after = good.iter().copied().find(|&g| g > k);
            y[k] = match (before, after) {
                (Some(a), Some(b)) => {
                    let w = (k - a) as f64 / (b - a) as f64;
                    y[a] * (1.0 - w) + y[b] * w
                }
                (Some(a), None) => y[a],
                (None, Some(b)) => y[b],
                (None, None) => y[k],
            };
        }
    }
    // Jumps left: first differences beyond 10 robust STDs.
    let d2: Vec<f64> = y.windows(2).map(|w| w[1] - w[0]).collect();
    let sd2 = robust_sd(&d2);
    let med2 = median(&d2);
    out.jumps = d2
        .iter()
        .filter(|v| sd2 > 0.0 && (*v - med2).abs() > 10.0 * sd2)
        .count();
    // Trend.
    let tm = 0.5 * (n as f64 - 1.0);
    let ym = y.iter().sum::<f64>() / n as f64;
    let stt: f64 = (0..n).map(|k| (k as f64 - tm).powi(2)).sum();
    let sty: f64 = y
        .iter()
        .enumerate()
        .map(|(k, v)| (k as f64 - tm) * (v - ym))
        .sum();
    let syy: f64 = y.iter().map(|v| (v - ym).powi(2)).sum();
    let slope = sty / stt;
    out.trend_s_per_s = slope;
    out.trend_variance_fraction = if syy > 0.0 {
        (slope * sty / syy).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (out, y)
}

/// Screens a recording channel by channel for carrier slips (jumps by whole carrier
/// periods, `carrier_period_s`, Sec. 4.3.3), spikes (outliers from a running median), level
/// jumps and a linear trend. Returns the findings and the repaired samples (slips undone,
/// spikes interpolated; the trend is not removed). Needs finite samples.
pub fn screen(
    samples: &DMatrix<f64>,
    sample_period_s: f64,
    carrier_period_s: f64,
) -> (Screening, DMatrix<f64>) {
    let mut repaired = samples.clone();
    let mut sc = Screening::default();
    for j in 0..samples.ncols() {
        let col: Vec<f64> = samples.column(j).iter().copied().collect();
        let (mut c, y) = screen_channel(&col, carrier_period_s);
        c.trend_s_per_s /= sample_period_s;
        repaired.set_column(j, &DVector::from_vec(y));
        sc.channels.push(c);
    }
    (sc, repaired)
}

/// The Whittle fit of the time model to the channel-averaged periodogram of `samples`
/// (rows = time, columns = channels, each normalized to unit variance): the likelihood of
/// the periodogram at every Fourier frequency k/(nT) between 0 and the Nyquist frequency,
/// with the exact spectrum of the sampled continuous model (aliasing included) plus a white
/// floor, maximized over the log-roots; the Fisher information gives the uncertainties.
/// This is [`identify`]'s time fit without the spatial part (and without the joint
/// multichannel likelihood).
pub fn fit_time_model(
    samples: &DMatrix<f64>,
    sample_period_s: f64,
    n_poles: usize,
    n_zeros: usize,
) -> Result<TimeFit, TurbulenceError> {
    positive("sample_period_s", sample_period_s)?;
    if n_poles == 0 || n_zeros >= n_poles {
        return Err(TurbulenceError::NotStrictlyProper {
            poles: n_poles,
            zeros: n_zeros,
        });
    }
    let n = samples.nrows();
    let need = 2 * (n_poles + n_zeros + 2) + 3;
    if samples.ncols() == 0 || n < need {
        return Err(TurbulenceError::RecordingTooShort {
            what: "time-model fit",
            got: n,
            needed: need,
        });
    }
    let mut x = samples.clone();
    let mut var = Vec::with_capacity(x.ncols());
    for (j, mut col) in x.column_iter_mut().enumerate() {
        let mean = col.mean();
        col.add_scalar_mut(-mean);
        let v = col.norm_squared() / n as f64;
        if !(v.is_finite() && v > 0.0) {
            return Err(TurbulenceError::DegenerateChannel { channel: j });
        }
        var.push(v);
    }
    let prep = TimePrep::new(&x, sample_period_s, false);
    let layout = RootLayout { n_poles, n_zeros };
    let a = prep.fit_average(layout)?;
    prep.finish_average(layout, &a[0], &var)
}

/// Periodograms of a recording, pooled.
struct TimePrep {
    n: usize,
    t: f64,
    blocks: Blocks,
    /// Channel DFTs at bins 1..=⌊(n-1)/2⌋.
    dfts: Vec<Vec<Complex<f64>>>,
    /// Channel-averaged periodogram of the unit-variance channels, pooled (corrected for
    /// a removed line).
    ibar: Vec<f64>,
    /// Mean share of a bin's power a removed line takes, per block (0 if none removed).
    line_share: Vec<f64>,
}

impl TimePrep {
    /// `x`: centred samples (rows = time), any scale; `detrended`: a least-squares line was
    /// removed from each column. The line takes a share g_k of the power at the lowest bins
    /// (61 % at k = 1, 15 % at k = 2, falling as 1/k²): the expected periodogram of the
    /// residual is S(f_k) (1 - g_k) where the spectrum is flat across those bins (a recording
    /// many time constants long), g_k = |e_k^H u|² with u the unit centred ramp. The pooled
    /// periodograms are divided by (1 - ḡ), so the fit sees no dip at the lowest bins.
    fn new(x: &DMatrix<f64>, t: f64, detrended: bool) -> Self {
        let n = x.nrows();
        let dfts = column_dfts(x);
        let top = dfts[0].len();
        let mut per_bin = vec![0.0; top];
        for (j, d) in dfts.iter().enumerate() {
            let var = x.column(j).norm_squared() / n as f64;
            for (acc, v) in per_bin.iter_mut().zip(d) {
                *acc += t / n as f64 * v.norm_sqr() / var;
            }
        }
        let m = dfts.len() as f64;
        for v in &mut per_bin {
            *v /= m;
        }
        let blocks = Blocks::new(n, t);
        let mut ibar = blocks.pool(&per_bin);
        let line_share = if detrended {
            // Σ_t t z^t = -n / (1 - z) at z = e^{-j 2π k / n}, so with Σ (t - t̄)² =
            // n (n² - 1) / 12: g_k = 3 / ((n² - 1) sin²(π k / n)).
            let nf = n as f64;
            let g: Vec<f64> = (1..=top)
                .map(|k| {
                    3.0 / ((nf * nf - 1.0) * (std::f64::consts::PI * k as f64 / nf).sin().powi(2))
                })
                .collect();
            blocks.pool(&g)
        } else {
            vec![0.0; blocks.len()]
        };
        for (i, g) in ibar.iter_mut().zip(&line_share) {
            *i /= (1.0 - g).max(0.05);
        }
        Self {
            n,
            t,
            blocks,
            dfts,
            ibar,
            line_share,
        }
    }

    /// Bounds of θ: frequencies from 0.1 / (record length) to 100 / T, damping ratios
    /// 1e-3..1e3; then ln w (white over model variance) and ln v.
    fn bounds(&self, layout: RootLayout) -> (Vec<f64>, Vec<f64>) {
        let f_lo = (0.1 / (self.n as f64 * self.t)).ln();
        let f_hi = (100.0 / self.t).ln();
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for _ in 0..layout.n_pairs() {
            lo.extend([f_lo, 1e-3f64.ln()]);
            hi.extend([f_hi, 1e3f64.ln()]);
        }
        for _ in 0..(layout.n_poles % 2 + layout.n_zeros) {
            lo.push(f_lo);
            hi.push(f_hi);
        }
        lo.extend([1e-9f64.ln(), -50.0]);
        hi.extend([1e6f64.ln(), 50.0]);
        (lo, hi)
    }

    fn scalar(&self, layout: RootLayout) -> ScalarWhittle<'_> {
        let (lower, upper) = self.bounds(layout);
        ScalarWhittle {
            blocks: &self.blocks,
            ibar: self.ibar.clone(),
            layout,
            t: self.t,
            lower,
            upper,
        }
    }

    fn fit_average(&self, layout: RootLayout) -> Result<Vec<ScalarFit>, TurbulenceError> {
        if self.blocks.len() < layout.len() + 3 {
            return Err(TurbulenceError::RecordingTooShort {
                what: "time-model fit (Fourier frequencies)",
                got: self.n,
                needed: 2 * (layout.len() + 3) + 3,
            });
        }
        let w = self.scalar(layout);
        let fc = corner_frequency(&self.blocks, &self.ibar);
        let fits = fit_scalar(&w, fc);
        if fits.is_empty() {
            return Err(TurbulenceError::FitFailed {
                what: "time model (Whittle likelihood)",
            });
        }
        Ok(fits)
    }

    /// The time fit from the channel-averaged likelihood; `var`: channel variances (units of
    /// the samples) for the white STDs.
    fn finish_average(
        &self,
        layout: RootLayout,
        a: &ScalarFit,
        var: &[f64],
    ) -> Result<TimeFit, TurbulenceError> {
        let w = self.scalar(layout);
        let nr = layout.len();
        let cov =
            information_inverse(&w.information(&a.phi).ok_or(TurbulenceError::FitFailed {
                what: "Fisher information of the time model",
            })?);
        let wr = a.phi[nr].exp();
        let white_fraction = wr / (1.0 + wr);
        let lr = 2.0 * (w.white_nll() - a.nll);
        let ms = layout
            .spectrum(&a.phi[..nr], self.t)
            .ok_or(TurbulenceError::FitFailed {
                what: "time model (Whittle likelihood)",
            })?;
        let v = a.phi[nr + 1].exp();
        let rms = self.band_rms_db(|hc| v * (ms.eval_hc(hc) + wr * self.t));
        self.time_fit(TimeFitArgs {
            layout,
            phi: &a.phi,
            cov: &cov,
            white_fraction,
            white_ln_sd: cov[(nr, nr)].max(0.0).sqrt() / (1.0 + wr),
            channel_white_std: var.iter().map(|v| (v * white_fraction).sqrt()).collect(),
            lr,
            method: TimeFitMethod::ChannelAverage,
            band_rms_db: rms,
            extra_names: vec!["ln white/turbulence variance".into(), "ln variance".into()],
        })
    }

    /// Mean of the channel-averaged periodogram over bins 1..=4 over its mean over bins
    /// 5..=20 (None with fewer than 20 bins).
    fn low_frequency_rise(&self) -> Option<f64> {
        let b = &self.blocks;
        if b.total < 20.0 || b.range.get(19).is_none_or(|r| r.0 != 20 || r.1 != 1) {
            return None;
        }
        let low = self.ibar[..4].iter().sum::<f64>() / 4.0;
        let next = self.ibar[4..20].iter().sum::<f64>() / 16.0;
        Some(low / next)
    }

    /// RMS in dB of the channel-averaged periodogram over `model` in 48 log bands.
    fn band_rms_db<F: Fn(f64) -> f64>(&self, model: F) -> f64 {
        let b = &self.blocks;
        let (fmin, fmax) = (b.freq_hz[0], b.freq_hz[b.len() - 1] * 1.000001);
        let ratio = (fmax / fmin).powf(1.0 / 48.0);
        let (mut acc, mut wsum) = (0.0, 0.0);
        let mut i = 0;
        for band in 0..48 {
            let hi = fmin * ratio.powi(band + 1);
            let (mut d, mut m, mut k) = (0.0, 0.0, 0.0);
            while i < b.len() && b.freq_hz[i] < hi {
                d += b.k[i] * self.ibar[i];
                m += b.k[i] * model(b.hc[i]);
                k += b.k[i];
                i += 1;
            }
            if k > 0.0 && m > 0.0 && d > 0.0 {
                let e = 10.0 * (d / m).log10();
                acc += k * e * e;
                wsum += k;
            }
        }
        (acc / wsum.max(1.0)).sqrt()
    }

    fn time_fit(&self, a: TimeFitArgs<'_>) -> Result<TimeFit, TurbulenceError> {
        let layout = a.layout;
        let nr = layout.len();
        let theta = &a.phi[..nr];
        let (_, poles, zeros) = layout.roots(theta);
        let model = GaussMarkov::from_poles_zeros_hz(&poles, &zeros, 1.0)?;
        let (pg, zg) = layout.root_gradients(theta);
        let var_of = |g: &[f64]| -> f64 {
            let mut s = 0.0;
            for i in 0..nr {
                for j in 0..nr {
                    s += g[i] * a.cov[(i, j)] * g[j];
                }
            }
            s.max(0.0).sqrt()
        };
        let nyquist = 0.5 / self.t;
        let est = |root: Complex<f64>, g: &[f64], gz: Option<&Vec<f64>>| {
            let sd = var_of(g);
            RootEstimate {
                root_hz: root,
                ln_modulus_sd: sd,
                ln_damping_sd: if root.im != 0.0 {
                    gz.map(|g| var_of(g))
                } else {
                    None
                },
                identified: sd <= IDENTIFIED_LN_SD,
                beyond_nyquist: root.norm() > nyquist,
            }
        };
        let pole_est: Vec<RootEstimate> = poles
            .iter()
            .zip(&pg)
            .map(|(p, (g, gz))| est(*p, g, gz.as_ref()))
            .collect();
        let zero_est: Vec<RootEstimate> = zeros
            .iter()
            .zip(&zg)
            .map(|(z, g)| est(*z, g, None))
            .collect();
        let mut names = Vec::with_capacity(a.cov.nrows());
        for i in 0..layout.n_pairs() {
            names.push(format!("ln omega_n pair {} (Hz)", i + 1));
            names.push(format!("ln zeta pair {}", i + 1));
        }
        if layout.n_poles % 2 == 1 {
            names.push("ln |real pole| (Hz)".into());
        }
        for i in 0..layout.n_zeros {
            names.push(format!("ln |zero {}| (Hz)", i + 1));
        }
        names.extend(a.extra_names);
        let b = &self.blocks;
        Ok(TimeFit {
            model,
            method: a.method,
            poles: pole_est,
            zeros: zero_est,
            white_variance_fraction: a.white_fraction,
            white_ln_sd: a.white_ln_sd,
            channel_white_std: a.channel_white_std,
            likelihood_ratio_vs_white: a.lr,
            correlated: a.lr >= WHITENESS_THRESHOLD,
            n_fourier_frequencies: b.total as usize,
            n_blocks: b.len(),
            frequency_range_hz: (
                b.range[0].0 as f64 / (self.n as f64 * self.t),
                (b.range[b.len() - 1].0 + b.range[b.len() - 1].1 - 1) as f64
                    / (self.n as f64 * self.t),
            ),
            parameter_covariance: a.cov.clone(),
            parameters: a.phi.to_vec(),
            parameter_names: names,
            band_rms_db: a.band_rms_db,
        })
    }

    /// The joint fit from `start` (a channel-averaged fit); `sigma`: the spatial covariance
    /// in the units of `x`, `x` the centred samples. None if it does not improve on the
    /// start or fails.
    fn fit_joint(
        &self,
        layout: RootLayout,
        start: &ScalarFit,
        x: &DMatrix<f64>,
        sigma: &DMatrix<f64>,
    ) -> Option<(Vec<f64>, DMatrix<f64>, f64)> {
        let m = x.ncols();
        let n = self.n;
        let nr = layout.len();
        let var: Vec<f64> = (0..m)
            .map(|j| x.column(j).norm_squared() / n as f64)
            .collect();
        // Scale to unit mean variance.
        let s0 = (var.iter().sum::<f64>() / m as f64).sqrt();
        let sig = sigma / (s0 * s0);
        let scale = self.t / n as f64 / (s0 * s0);
        let mut cross = Vec::with_capacity(self.blocks.len());
        for &(k, len) in &self.blocks.range {
            let mut c = DMatrix::zeros(m, m);
            for bin in k - 1..k - 1 + len {
                for i in 0..m {
                    let xi = self.dfts[i][bin];
                    for j in 0..=i {
                        let v = (xi * self.dfts[j][bin].conj()).re;
                        c[(i, j)] += v;
                    }
                }
            }
            for i in 0..m {
                for j in 0..i {
                    c[(j, i)] = c[(i, j)];
                }
            }
            let g = self.line_share[cross.len()];
            cross.push(c * (scale / len as f64 / (1.0 - g).max(0.05)));
        }
        let (mut lower, mut upper) = self.bounds(layout);
        lower.truncate(nr);
        upper.truncate(nr);
        lower.push(-20.0);
        upper.push(20.0);
        let wr = start.phi[nr].exp();
        let mut phi = start.phi[..nr].to_vec();
        let mut v0 = 0.0;
        let mut q0 = Vec::with_capacity(m);
        for j in 0..m {
            let vj = var[j] / (s0 * s0);
            q0.push((vj * wr / (1.0 + wr)).max(1e-9 * vj));
            v0 += (vj / (1.0 + wr)) / sig[(j, j)].max(1e-300);
        }
        phi.push((v0 / m as f64).ln().clamp(-19.0, 19.0));
        for (j, q) in q0.iter().enumerate() {
            let vj = var[j] / (s0 * s0);
            lower.push((1e-10 * vj).ln());
            upper.push((10.0 * vj).ln());
            phi.push(q.ln().clamp((1e-10 * vj).ln(), (10.0 * vj).ln()));
        }
        let jw = JointWhittle {
            blocks: &self.blocks,
            cross,
            sigma: sig,
            layout,
            t: self.t,
            lower,
            upper,
        };
        let (phi, f) = fisher_scoring(
            &phi,
            &jw.lower.clone(),
            &jw.upper.clone(),
            &|p: &[f64]| jw.nll(p),
            &|p: &[f64]| jw.derivs(p),
            300,
        );
        if !f.is_finite() {
            return None;
        }
        let (_, _, fi) = jw.derivs(&phi)?;
        let cov = information_inverse(&fi);
        // Back to the units of x: q_j s0².
        let mut out = phi.clone();
        for v in out[nr + 1..].iter_mut() {
            *v += 2.0 * s0.ln();
        }
        Some((out, cov, f))
    }
}

struct TimeFitArgs<'a> {
    layout: RootLayout,
    /// All parameters (θ first).
    phi: &'a [f64],
    cov: &'a DMatrix<f64>,
    white_fraction: f64,
    white_ln_sd: f64,
    channel_white_std: Vec<f64>,
    lr: f64,
    method: TimeFitMethod,
    band_rms_db: f64,
    extra_names: Vec<String>,
}

/// Re-centred variance of a column (mean removed twice, so a constant channel gives the
/// rounding of its values, not of their offset).
fn recentred_variance(col: &[f64]) -> f64 {
    let n = col.len() as f64;
    let m1 = col.iter().sum::<f64>() / n;
    let m2 = col.iter().map(|v| v - m1).sum::<f64>() / n;
    col.iter().map(|v| (v - m1 - m2).powi(2)).sum::<f64>() / n
}

/// Estimates the turbulence model from a recording of static senders and microphones with
/// known geometry. Needs at least 256 samples and one channel; the correlation distance
/// needs channels of different lengths or directions (the Fig. 6.6 / 6.11 layouts).
///
/// Steps: screening ([`screen`]: carrier slips and spikes repaired per
/// [`IdentifyOptions::outliers`]; a line removed if [`IdentifyOptions::detrend`]); the
/// spatial fit of (6.10) to the empirical covariance (STD at 1 m, correlation distance);
/// the Whittle fit of the time model ([`fit_time_model`]) to the channel-averaged
/// periodogram, then, with several channels and a determined correlation distance, to the
/// joint likelihood of all cross-periodograms ([`TimeFitMethod::Joint`]); uncertainties from
/// the Fisher information; a likelihood-ratio test against white noise.
///
/// # Uncertainty of the space fit, and the kernel test
///
/// First the amplitude and D minimize the weighted squared misfit of `c P(D)` to the
/// empirical covariance `C` (elements `i <= j`, weights `1 / (C_ii C_jj)`); this D sets the
/// spatial covariance of the joint time fit. The sampling covariance of `C` for Gaussian
/// channels whose turbulence shares one time correlation, with white parts of their own, is
/// known in closed form (`SamplingCovariance`: the turbulence products count `Σ_τ ρ(τ)²`
/// lags, the white ones a single lag). With the joint fit's white level per channel, the
/// generalized least-squares fit of `c P(D)` to the off-diagonal covariances (`i < j`,
/// weighted by the inverse of their sampling covariance; the white parts do not enter them)
/// gives the reported D and STD at 1 m, their Fisher covariance, and its minimum is a
/// chi-square test of the kernel shape ([`KernelFitTest`], [`IdentifyWarning::KernelMisfit`]).
/// Without the joint fit (one or two channels, `joint` off) the least-squares estimates stay,
/// with their sandwich covariance. The STD's standard error follows by the delta method over
/// `ln c + ln P_1m(D)`.
///
/// On 24 synthetic Fig. 6.6 recordings (NC1, 4000 s at 2 Hz, `tests/identify.rs`): the
/// generalized fit's ln D errors scatter with rms 0.045 against a reported sd of 0.045 (23 of
/// 24 intervals hold the truth), the STD's with rms 0.022 against 0.021; the least-squares
/// fit's ln D with rms 0.102 (reported 0.100), the STD's 0.026 (0.026). The kernel test's
/// chi-square averages 24 on 26 degrees of freedom (p < 0.05 for 1 of 24); on 16 000 s made
/// with the gaussian kernel (D2 = 0.38 m) it rejects the exponential one at p below 1e-35
/// and accepts the gaussian (p 0.57, 0.72). The interval this replaced (the distances where
/// the misfit stayed within twice its minimum) had no stated coverage, and the joint fit's
/// rescaled amplitude carried D's error into the STD (rms 0.035).
///
/// Errors: a non-finite or constant channel (constant to the rounding of its values:
/// [`TurbulenceError::DegenerateChannel`]); more outliers than the policy accepts
/// ([`TurbulenceError::OutOfRange`] naming the fraction); a fitted time constant longer
/// than half the recording (not stationary over it, or far too short:
/// [`TurbulenceError::RecordingTooShort`] with the samples 10 time constants need).
pub fn identify(
    rec: &Recording,
    opts: &IdentifyOptions,
) -> Result<Identification, TurbulenceError> {
    positive("sample_period_s", rec.sample_period_s)?;
    let t = rec.sample_period_s;
    let n = rec.samples.nrows();
    let m = rec.samples.ncols();
    if m != rec.rays.len() {
        return Err(TurbulenceError::DimensionMismatch {
            what: "recording columns vs rays",
            expected: rec.rays.len(),
            got: m,
        });
    }
    if m == 0 || n < 256 {
        return Err(TurbulenceError::RecordingTooShort {
            what: "identification",
            got: n,
            needed: 256,
        });
    }
    if opts.n_poles == 0 || opts.n_zeros >= opts.n_poles {
        return Err(TurbulenceError::NotStrictlyProper {
            poles: opts.n_poles,
            zeros: opts.n_zeros,
        });
    }
    non_negative("carrier_period_s", opts.carrier_period_s)?;
    for j in 0..m {
        let col: Vec<f64> = rec.samples.column(j).iter().copied().collect();
        if col.iter().any(|v| !v.is_finite()) || rec.rays[j].length_m() == 0.0 {
            return Err(TurbulenceError::DegenerateChannel { channel: j });
        }
        let scale = col.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let var = recentred_variance(&col);
        // Constant to within 1e-12 of the values' magnitude (about 1e4 rounding units).
        if !(var.is_finite() && var.sqrt() > 1e-12 * scale && var > 0.0) {
            return Err(TurbulenceError::DegenerateChannel { channel: j });
        }
    }
    // Screening.
    let (screening, repaired) = screen(&rec.samples, t, opts.carrier_period_s);
    let mut warnings = Vec::new();
    let fractions = screening.outlier_fractions(n);
    for (j, (c, f)) in screening.channels.iter().zip(&fractions).enumerate() {
        let limit = match opts.outliers {
            OutlierPolicy::Repair => MAX_REPAIRED_FRACTION,
            OutlierPolicy::Refuse => 0.0,
            OutlierPolicy::Keep => f64::INFINITY,
        };
        if *f > limit {
            return Err(TurbulenceError::OutOfRange {
                name: "fraction of outliers (spikes and carrier-slip events) in a channel",
                value: *f,
                accepted: match opts.outliers {
                    OutlierPolicy::Refuse => "0 (OutlierPolicy::Refuse)",
                    _ => "[0, 0.01] (OutlierPolicy::Repair)",
                },
            });
        }
        if c.slip_samples + c.spikes > 0 {
            warnings.push(IdentifyWarning::Outliers {
                channel: j,
                slip_samples: c.slip_samples,
                spikes: c.spikes,
                repaired: opts.outliers == OutlierPolicy::Repair,
            });
        }
        if c.jumps > 0 {
            warnings.push(IdentifyWarning::Jumps {
                channel: j,
                count: c.jumps,
            });
        }
        if !opts.detrend && c.trend_variance_fraction > TREND_WARNING_FRACTION {
            warnings.push(IdentifyWarning::Trend {
                channel: j,
                variance_fraction: c.trend_variance_fraction,
            });
        }
    }
    let mut x = if opts.outliers == OutlierPolicy::Repair {
        repaired
    } else {
        rec.samples.clone()
    };
    let tm = 0.5 * (n as f64 - 1.0);
    let stt: f64 = (0..n).map(|k| (k as f64 - tm).powi(2)).sum();
    for mut col in x.column_iter_mut() {
        let mean = col.mean();
        col.add_scalar_mut(-mean);
        let mean = col.mean();
        col.add_scalar_mut(-mean);
        if opts.detrend {
            let slope = col
                .iter()
                .enumerate()
                .map(|(k, v)| (k as f64 - tm) * v)
                .sum::<f64>()
                / stt;
            for (k, v) in col.iter_mut().enumerate() {
                *v -= slope * (k as f64 - tm);
            }
        }
    }
    let cov = x.transpose() * &x / n as f64;
    for j in 0..m {
        if !(cov[(j, j)].is_finite() && cov[(j, j)] > 0.0) {
            return Err(TurbulenceError::DegenerateChannel { channel: j });
        }
    }
    let channel_std_s: Vec<f64> = (0..m).map(|j| cov[(j, j)].sqrt()).collect();
    // Space fit: for each D the amplitude is linear; minimize the normalized misfit over ln D.
    let weight = |i: usize, j: usize| 1.0 / (cov[(i, i)] * cov[(j, j)]).sqrt();
    let p_matrix = |d: f64| -> Option<DMatrix<f64>> {
        let k = SpaceKernel::new(opts.kernel, d).ok()?;
        let mut p = DMatrix::zeros(m, m);
        for i in 0..m {
            for j in i..m {
                let v = p_ii_with_tolerance(&k, &rec.rays[i], &rec.rays[j], 1e-8).value_m2;
                p[(i, j)] = v;
                p[(j, i)] = v;
            }
        }
        Some(p)
    };
    let misfit = |d: f64| -> (f64, f64) {
        let Some(p) = p_matrix(d) else {
            return (f64::INFINITY, 0.0);
        };
        let (mut sp, mut pp) = (0.0, 0.0);
        for i in 0..m {
            for j in i..m {
                let w = weight(i, j);
                sp += w * w * cov[(i, j)] * p[(i, j)];
                pp += w * w * p[(i, j)] * p[(i, j)];
            }
        }
        let c = sp / pp;
        let mut ss = 0.0;
        let mut cnt = 0.0;
        for i in 0..m {
            for j in i..m {
                let w = weight(i, j);
                let r = w * (cov[(i, j)] - c * p[(i, j)]);
                ss += r * r;
                cnt += 1.0;
            }
        }
        ((ss / cnt).sqrt(), c)
    };
    let (lo, hi) = (0.01f64.ln(), 30f64.ln());
    let grid: Vec<(f64, f64)> = (0..=48)
        .map(|i| {
            let t = lo + (hi - lo) * i as f64 / 48.0;
            (t, misfit(t.exp()).0)
        })
        .collect();
    let mut d_fit = refine_grid_minimum(&grid, |x| misfit(x.exp()).0)
        .expect("nonempty")
        .exp();
    let (mut rms, mut amp) = misfit(d_fit);
    // Determined: the misfit rises to twice its minimum on both sides of the grid.
    let determined =
        m >= 2 && rms.is_finite() && grid[0].1 > 2.0 * rms && grid[grid.len() - 1].1 > 2.0 * rms;
    if !determined {
        // Table 8.3 (exponential, D1 = 600 mm) or the large room of Sec. 6.2.2 (gaussian,
        // D2 = 38 cm).
        d_fit = match opts.kernel {
            KernelShape::Gaussian => 0.38,
            _ => 0.6,
        };
        (rms, amp) = misfit(d_fit);
        warnings.push(IdentifyWarning::CorrelationDistanceUndetermined { assumed_m: d_fit });
    }
    if !(rms.is_finite() && amp > 0.0) {
        return Err(TurbulenceError::FitFailed {
            what: "correlation distance",
        });
    }
    let kernel = SpaceKernel::new(opts.kernel, d_fit)?;
    let one = Ray::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0));
    let p_one = p_ii(&kernel, &one, &one);
    // Time model: Whittle fit of the channel-averaged periodogram, then the joint one.
    let layout = RootLayout {
        n_poles: opts.n_poles,
        n_zeros: opts.n_zeros,
    };
    let prep = TimePrep::new(&x, t, opts.detrend);
    let candidates = prep.fit_average(layout)?;
    let var: Vec<f64> = (0..m).map(|j| cov[(j, j)]).collect();
    // The best maximum whose roots make a state-space model (all but pathological ones).
    let mut chosen = None;
    let mut last_error = None;
    for c in &candidates {
        match prep.finish_average(layout, c, &var) {
            Ok(fit) => {
                chosen = Some((c, fit));
                break;
            }
            Err(e) => last_error = Some(e),
        }
    }
    let Some((avg, mut time_fit)) = chosen else {
        return Err(last_error.unwrap_or(TurbulenceError::FitFailed {
            what: "time model (Whittle likelihood)",
        }));
    };
    let nr = layout.len();
    let mut turbulence_amplitude = amp / (1.0 + avg.phi[nr].exp());
    if opts.joint && m >= 2 && determined {
        let p = p_matrix(d_fit).ok_or(TurbulenceError::FitFailed {
            what: "correlation distance",
        })?;
        let sigma = &p * amp;
        // From the best three channel-averaged maxima; the best joint one.
        let best = candidates
            .iter()
            .take(3)
            .filter_map(|c| prep.fit_joint(layout, c, &x, &sigma))
            .min_by(|a, b| a.2.total_cmp(&b.2));
        if let Some((phi, jcov, _)) = best {
            let v = phi[nr].exp();
            let q: Vec<f64> = phi[nr + 1..].iter().map(|l| l.exp()).collect();
            let fractions: Vec<f64> = (0..m).map(|j| q[j] / (v * sigma[(j, j)] + q[j])).collect();
            let white_fraction = fractions.iter().sum::<f64>() / m as f64;
            // sd of ln(mean white fraction) by the delta method over (ln v, ln q).
            let mut grad = DVector::zeros(jcov.nrows());
            for j in 0..m {
                let f = fractions[j];
                grad[nr] -= f * (1.0 - f) / m as f64;
                grad[nr + 1 + j] += f * (1.0 - f) / m as f64;
            }
            let white_ln_sd =
                (grad.dot(&(&jcov * &grad))).max(0.0).sqrt() / white_fraction.max(1e-300);
            let ms = layout.spectrum(&phi[..nr], t);
            if let Some(ms) = ms {
                let rms_db = prep.band_rms_db(|hc| {
                    let s = ms.eval_hc(hc);
                    (0..m)
                        .map(|j| (v * sigma[(j, j)] * s + q[j] * t) / var[j])
                        .sum::<f64>()
                        / m as f64
                });
                let mut names = vec!["ln turbulence variance scale".to_string()];
                names.extend((0..m).map(|j| format!("ln white variance channel {}", j + 1)));
                if let Ok(mut fit) = prep.time_fit(TimeFitArgs {
                    layout,
                    phi: &phi,
                    cov: &jcov,
                    white_fraction,
                    white_ln_sd,
                    channel_white_std: q.iter().map(|q| q.sqrt()).collect(),
                    lr: time_fit.likelihood_ratio_vs_white,
                    method: TimeFitMethod::Joint,
                    band_rms_db: rms_db,
                    extra_names: names,
                }) {
                    fit.correlated = time_fit.correlated;
                    time_fit = fit;
                    // The space fit's amplitude, not the joint likelihood's rescaled one
                    // (`amp * v`): with D fixed at its estimate, v absorbs D's error into the
                    // STD at 1 m (relative rms error 0.035 against 0.026 over 24 seeds of
                    // Fig. 6.6 at 4000 s, tests/identify.rs), while the space fit's amplitude
                    // and D err together along the data. The white share of the diagonal
                    // comes out as in the channel-average fit. (The generalized fit below
                    // replaces both when it applies.)
                    turbulence_amplitude = amp * (1.0 - white_fraction);
                }
            }
        }
    }
    if !time_fit.correlated {
        // White at this rate: the white floor is not separable from the turbulence (which
        // may be sampled slower than its correlation time); report the whole STD.
        turbulence_amplitude = amp;
    }
    let mut std_at_1m_s = (turbulence_amplitude * p_one).sqrt();
    let time_model = time_fit.model.clone();
    // Effective samples for a variance: n / (1 + 2 Σ ρ_k²) of the fitted model (white
    // included), in closed form.
    let wf = time_fit.white_variance_fraction;
    let sum_rho2 = layout
        .spectrum(&time_fit.parameters[..nr], t)
        .map(|ms| ms.sum_squared_autocorrelation(n - 1) * (1.0 - wf).powi(2))
        .unwrap_or(f64::NAN);
    let mut effective_samples = n as f64 / (1.0 + 2.0 * sum_rho2);
    if !(effective_samples.is_finite() && effective_samples > 0.0) {
        effective_samples =
            empirical_effective_samples(&x.column(0).iter().copied().collect::<Vec<_>>());
    }
    // Uncertainty of the space fit (see the docs of `identify`).
    let turbulence_s2 = if time_fit.correlated {
        layout
            .spectrum(&time_fit.parameters[..nr], t)
            .map(|ms| 1.0 + 2.0 * ms.sum_squared_autocorrelation(n - 1))
            .filter(|v| v.is_finite() && *v >= 1.0)
            .unwrap_or(n as f64 / effective_samples)
    } else {
        1.0
    };
    let sampling = SamplingCovariance::new(&cov, &time_fit.channel_white_std, turbulence_s2, n);
    let mut correlation_distance_range_m = (d_fit, d_fit);
    let mut correlation_distance_ln_sd = 0.0;
    let mut std_relative_standard_error = 1.0 / (2.0 * effective_samples).sqrt();
    let h = SPACE_FIT_LN_STEP;
    let ln_p_one = |d: f64| -> Option<f64> {
        SpaceKernel::new(opts.kernel, d)
            .ok()
            .map(|k| p_ii(&k, &one, &one).ln())
    };
    // ln-spread of the STD at 1 m and of D from a covariance of (ln amplitude, ln D) at D.
    let spreads = |c: &nalgebra::Matrix2<f64>, d: f64| -> Option<(f64, f64)> {
        let g = (ln_p_one(d * h.exp())? - ln_p_one(d * (-h).exp())?) / (2.0 * h);
        let var_ln_variance = c[(0, 0)] + 2.0 * g * c[(0, 1)] + g * g * c[(1, 1)];
        let sd = c[(1, 1)].sqrt();
        (sd.is_finite() && var_ln_variance.is_finite() && var_ln_variance >= 0.0)
            .then(|| (0.5 * var_ln_variance.sqrt(), sd))
    };
    // The generalized least-squares fit needs the joint fit's white level per channel (the
    // weights of the double differences of collinear rays rest on it).
    let gls =
        (determined && m >= 3 && time_fit.correlated && time_fit.method == TimeFitMethod::Joint)
            .then(|| gls_space_fit(&cov, &sampling, &p_matrix, d_fit))
            .flatten()
            .and_then(|g| {
                let d = g.test.correlation_distance_m;
                let s = spreads(&g.covariance, d)?;
                let std = (g.amplitude * ln_p_one(d)?.exp()).sqrt();
                Some((g, s, std))
            });
    let kernel_test = gls.as_ref().map(|(g, _, _)| g.test);
    if let Some((g, (std_se, d_sd), std)) = gls {
        // The generalized least-squares estimates replace the least-squares ones: the
        // off-diagonal covariances weighted by their sampling covariance (ln D twice as
        // precise on the Fig. 6.6 layout, tests/identify.rs); no white part enters them.
        d_fit = g.test.correlation_distance_m;
        std_at_1m_s = std;
        std_relative_standard_error = std_se;
        correlation_distance_ln_sd = d_sd;
        correlation_distance_range_m = (d_fit * (-1.96 * d_sd).exp(), d_fit * (1.96 * d_sd).exp());
    } else if determined {
        let matrices = (
            p_matrix(d_fit),
            p_matrix(d_fit * h.exp()),
            p_matrix(d_fit * (-h).exp()),
        );
        if let (Some(p0), Some(pp), Some(pm)) = matrices {
            let dp = (pp - pm) / (2.0 * h);
            if let Some((std_se, d_sd)) = space_fit_covariance(&cov, &sampling, &p0, &dp, amp)
                .and_then(|c| spreads(&c, d_fit))
            {
                correlation_distance_ln_sd = d_sd;
                correlation_distance_range_m =
                    (d_fit * (-1.96 * d_sd).exp(), d_fit * (1.96 * d_sd).exp());
                std_relative_standard_error = std_se;
            }
        }
    }
    if let Some(k) = kernel_test
        && k.p_value < KERNEL_TEST_P_VALUE
    {
        warnings.push(IdentifyWarning::KernelMisfit {
            kernel: opts.kernel,
            chi_square: k.chi_square,
            degrees_of_freedom: k.degrees_of_freedom,
            p_value: k.p_value,
        });
    }
    let duration_s = n as f64 * t;
    let tau = layout
        .spectrum(&time_fit.parameters[..nr], t)
        .map(|ms| ms.principal_time_constant_s())
        .unwrap_or_else(|| time_model.principal_time_constant_s());
    if time_fit.correlated {
        if let Some(ratio) = prep.low_frequency_rise()
            && ratio > LOW_FREQUENCY_RISE_LIMIT
        {
            warnings.push(IdentifyWarning::LowFrequenciesUnresolved { ratio });
        }
        if tau > 0.5 * duration_s {
            let drift = warnings
                .iter()
                .any(|w| matches!(w, IdentifyWarning::Trend { .. }));
            return Err(TurbulenceError::RecordingTooShort {
                what: if drift {
                    "the fitted time constant: a drift (a line carries over 5 % of a channel's variance; detrend)"
                } else {
                    "the fitted time constant (a recording of 10 time constants; or it drifts)"
                },
                got: n,
                needed: (10.0 * tau / t).ceil().min(usize::MAX as f64) as usize,
            });
        }
        if tau > 0.1 * duration_s {
            warnings.push(IdentifyWarning::ShortRecord {
                duration_s,
                time_constant_s: tau,
            });
        }
        for (i, p) in time_fit.poles.iter().enumerate() {
            if p.beyond_nyquist && (i == 0 || time_fit.poles[i - 1].root_hz != p.root_hz.conj()) {
                warnings.push(IdentifyWarning::PoleBeyondNyquist {
                    index: i,
                    modulus_hz: p.root_hz.norm(),
                });
            }
        }
        for (i, p) in time_fit.poles.iter().enumerate() {
            if p.root_hz.im != 0.0 {
                continue;
            }
            for (k, z) in time_fit.zeros.iter().enumerate() {
                let d = (p.root_hz.norm() / z.root_hz.norm()).ln().abs();
                let spread = (p.ln_modulus_sd.powi(2) + z.ln_modulus_sd.powi(2)).sqrt();
                if d < 0.2f64.ln_1p() || d < spread.min(0.5) {
                    warnings.push(IdentifyWarning::NearlyCancelling { pole: i, zero: k });
                }
            }
        }
    } else {
        warnings.push(IdentifyWarning::NoCorrelatedComponent {
            likelihood_ratio: time_fit.likelihood_ratio_vs_white,
        });
    }
    Ok(Identification {
        std_at_1m_s,
        std_relative_standard_error,
        correlation_distance_m: d_fit,
        correlation_distance_determined: determined,
        space_fit_rms: rms,
        correlation_distance_range_m,
        correlation_distance_ln_sd,
        kernel_test,
        dominant_time_constant_s: tau,
        time_model,
        spectrum_fit_rms_db: time_fit.band_rms_db,
        white_variance_fraction: time_fit.white_variance_fraction,
        time_fit,
        effective_samples,
        channel_std_s,
        screening,
        warnings,
    })
}

/// The minimum of `f` near the smallest value of `grid` (points `(x, f(x))` in increasing
/// `x`): golden-section search (40 steps) between the grid point's neighbours. `None` for
/// an empty grid.
fn refine_grid_minimum(grid: &[(f64, f64)], mut f: impl FnMut(f64) -> f64) -> Option<f64> {
    let ib = (0..grid.len()).min_by(|&a, &b| grid[a].1.total_cmp(&grid[b].1))?;
    let (mut a, mut b) = (
        grid[ib.saturating_sub(1)].0,
        grid[(ib + 1).min(grid.len() - 1)].0,
    );
    let g = 0.618_033_988_749_895;
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..40 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(x2);
        }
    }
    Some(0.5 * (a + b))
}

/// Step in ln D of the central differences of the space fit's uncertainty.
const SPACE_FIT_LN_STEP: f64 = 0.01;

/// Sampling covariance of the empirical covariance `C` of `n` samples of Gaussian channels
/// whose turbulence shares one time correlation ρ (`S2 = Σ_τ ρ(τ)²` over all lags) and whose
/// white parts `q_i` (variances) are independent in time and between channels:
/// with `γ_ab(τ) = T_ab ρ(τ) + q_a δ_ab δ_τ0` (`T = C - diag(q)`),
/// `n Cov(C_ij, C_kl) = Σ_τ γ_ik γ_jl + γ_il γ_jk`
/// `= S2 (T_ik T_jl + T_il T_jk) + T_ik Q_jl + Q_ik T_jl + T_il Q_jk + Q_il T_jk + Q_ik Q_jl + Q_il Q_jk`.
/// The white parts matter where the turbulence cancels (double differences of collinear
/// rays): there the sampling noise is the white noise's, with n, not n / S2, samples.
struct SamplingCovariance {
    t: DMatrix<f64>,
    q: Vec<f64>,
    s2: f64,
    n: f64,
}

impl SamplingCovariance {
    fn new(cov: &DMatrix<f64>, white_std: &[f64], s2: f64, n: usize) -> Self {
        let m = cov.nrows();
        let q: Vec<f64> = (0..m)
            .map(|i| {
                let w = white_std.get(i).copied().unwrap_or(0.0);
                // At most the channel's variance (the turbulence part stays >= 0).
                (w * w).min(cov[(i, i)]).max(0.0)
            })
            .collect();
        let mut t = cov.clone();
        for (i, qi) in q.iter().enumerate() {
            t[(i, i)] -= qi;
        }
        Self {
            t,
            q,
            s2,
            n: n as f64,
        }
    }

    fn white(&self, a: usize, b: usize) -> f64 {
        if a == b { self.q[a] } else { 0.0 }
    }

    /// `Cov(C_ij, C_kl)`.
    fn get(&self, (i, j): (usize, usize), (k, l): (usize, usize)) -> f64 {
        let t = &self.t;
        let w = |a, b| self.white(a, b);
        (self.s2 * (t[(i, k)] * t[(j, l)] + t[(i, l)] * t[(j, k)])
            + t[(i, k)] * w(j, l)
            + w(i, k) * t[(j, l)]
            + t[(i, l)] * w(j, k)
            + w(i, l) * t[(j, k)]
            + w(i, k) * w(j, l)
            + w(i, l) * w(j, k))
            / self.n
    }
}

/// Covariance of the least-squares space fit's parameters (ln amplitude, ln D): the sandwich
/// `A^-1 J^T W Σ_s W J A^-1`, `A = J^T W J`, over the elements `i <= j` of the empirical
/// covariance `cov` (weights `W` = 1 / (C_ii C_jj) as in the fit), with `J` the model's
/// derivatives (`amp p0`, `amp dp`; `dp` = dP/d ln D) and `Σ_s` the sampling covariance of
/// the empirical covariance ([`SamplingCovariance`]). `None` if `A` is singular.
fn space_fit_covariance(
    cov: &DMatrix<f64>,
    sampling: &SamplingCovariance,
    p0: &DMatrix<f64>,
    dp: &DMatrix<f64>,
    amp: f64,
) -> Option<nalgebra::Matrix2<f64>> {
    let m = cov.nrows();
    let pairs: Vec<(usize, usize)> = (0..m).flat_map(|i| (i..m).map(move |j| (i, j))).collect();
    let w2: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| 1.0 / (cov[(i, i)] * cov[(j, j)]))
        .collect();
    let jac: Vec<nalgebra::Vector2<f64>> = pairs
        .iter()
        .map(|&(i, j)| nalgebra::Vector2::new(amp * p0[(i, j)], amp * dp[(i, j)]))
        .collect();
    let mut a = nalgebra::Matrix2::zeros();
    for (g, w) in jac.iter().zip(&w2) {
        a += g * g.transpose() * *w;
    }
    let a_inv = a.try_inverse()?;
    let mut b = nalgebra::Matrix2::zeros();
    for (x, &(i, j)) in pairs.iter().enumerate() {
        let gx = jac[x] * w2[x];
        for (y, &(k, l)) in pairs.iter().enumerate() {
            let s = sampling.get((i, j), (k, l));
            b += gx * (jac[y] * w2[y]).transpose() * s;
        }
    }
    let c = a_inv * b * a_inv;
    c.iter().all(|v| v.is_finite()).then_some(c)
}

/// The generalized least-squares fit of `c P(D)` (`p_matrix`) to the off-diagonal elements of
/// `cov`, searched in ln D within a factor e^3 of `d_start`, with its [`KernelFitTest`].
/// `None` when the sampling covariance is singular or the search fails.
fn gls_space_fit(
    cov: &DMatrix<f64>,
    sampling: &SamplingCovariance,
    p_matrix: &dyn Fn(f64) -> Option<DMatrix<f64>>,
    d_start: f64,
) -> Option<GlsSpaceFit> {
    let m = cov.nrows();
    let pairs: Vec<(usize, usize)> = (0..m)
        .flat_map(|i| (i + 1..m).map(move |j| (i, j)))
        .collect();
    let k = pairs.len();
    if k < 3 {
        return None;
    }
    let sigma = DMatrix::from_fn(k, k, |x, y| sampling.get(pairs[x], pairs[y]));
    let chol = sigma.cholesky()?;
    let s = DVector::from_iterator(k, pairs.iter().map(|&(i, j)| cov[(i, j)]));
    let w_s = chol.solve(&s);
    let s_w_s = s.dot(&w_s);
    // min over c of (s - c p)' W (s - c p) = s'Ws - (p'Ws)^2 / p'Wp.
    let objective = |ln_d: f64| -> f64 {
        let Some(p) = p_matrix(ln_d.exp()) else {
            return f64::INFINITY;
        };
        let pv = DVector::from_iterator(k, pairs.iter().map(|&(i, j)| p[(i, j)]));
        let w_p = chol.solve(&pv);
        let (pws, pwp) = (pv.dot(&w_s), pv.dot(&w_p));
        if pwp > 0.0 {
            (s_w_s - pws * pws / pwp).max(0.0)
        } else {
            f64::INFINITY
        }
    };
    let centre = d_start.ln();
    let grid: Vec<(f64, f64)> = (0..=24)
        .map(|i| {
            let x = centre - 3.0 + 6.0 * i as f64 / 24.0;
            (x, objective(x))
        })
        .collect();
    let ln_d = refine_grid_minimum(&grid, objective)?;
    let chi_square = objective(ln_d);
    // A minimum at the edge of the search is no estimate.
    if !chi_square.is_finite() || (ln_d - centre).abs() > 2.9 {
        return None;
    }
    let degrees_of_freedom = k - 2;
    // Amplitude at the minimum and the Fisher covariance (J' W J)^-1 of (ln c, ln D).
    let h = SPACE_FIT_LN_STEP;
    let vec_of = |p: DMatrix<f64>| DVector::from_iterator(k, pairs.iter().map(|&(i, j)| p[(i, j)]));
    let p0 = vec_of(p_matrix(ln_d.exp())?);
    let dp =
        (vec_of(p_matrix((ln_d + h).exp())?) - vec_of(p_matrix((ln_d - h).exp())?)) / (2.0 * h);
    let w_p0 = chol.solve(&p0);
    let amplitude = p0.dot(&w_s) / p0.dot(&w_p0);
    let (j0, j1) = (&p0 * amplitude, &dp * amplitude);
    let (w_j0, w_j1) = (chol.solve(&j0), chol.solve(&j1));
    let fisher = nalgebra::Matrix2::new(j0.dot(&w_j0), j0.dot(&w_j1), j1.dot(&w_j0), j1.dot(&w_j1));
    let covariance = fisher.try_inverse()?;
    if !(amplitude > 0.0 && covariance.iter().all(|v| v.is_finite()) && covariance[(1, 1)] >= 0.0) {
        return None;
    }
    Some(GlsSpaceFit {
        test: KernelFitTest {
            chi_square,
            degrees_of_freedom,
            p_value: ultrapose_acoustics::consistency::chi_square_p_value(
                chi_square,
                degrees_of_freedom,
            ),
            correlation_distance_m: ln_d.exp(),
        },
        amplitude,
        covariance,
    })
}

/// The result of [`gls_space_fit`]: the kernel test, the amplitude
/// (s^2 per m^2 of the kernel's P_II) and the covariance of (ln amplitude, ln D).
struct GlsSpaceFit {
    test: KernelFitTest,
    amplitude: f64,
    covariance: nalgebra::Matrix2<f64>,
}

/// n / (1 + 2 Σ ρ_k²) with the empirical autocorrelation up to lag n/20 (by FFT).
fn empirical_effective_samples(x: &[f64]) -> f64 {
    let n = x.len();
    let len = (2 * n).next_power_of_two();
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = (0..len)
        .map(|i| Complex::new(if i < n { x[i] - mean } else { 0.0 }, 0.0))
        .collect();
    let table = twiddles(len);
    fft_radix2(&mut buf, &table, false);
    for v in &mut buf {
        *v = Complex::new(v.norm_sqr(), 0.0);
    }
    fft_radix2(&mut buf, &table, true);
    let r0 = buf[0].re;
    let s: f64 = (1..(n / 20).max(2)).map(|k| (buf[k].re / r0).powi(2)).sum();
    n as f64 / (1.0 + 2.0 * s)
}
/// A synthetic recording of static `rays` (for validating an identification pipeline):
/// `n_samples` samples at `sample_period_s` of the turbulence model of `config` (its coarse
/// period is replaced by the sample period) plus the white components `white`, from `seed`
/// (streams (seed, Turbulence*, j) and (seed, SyntheticRecording, j)).
pub fn synthetic_recording(
    config: &crate::realize::RealizationConfig,
    white: &crate::realize::WhiteNoise,
    rays: &[Ray],
    n_samples: usize,
    sample_period_s: f64,
    seed: u64,
) -> Result<Recording, TurbulenceError> {
    let cfg = crate::realize::RealizationConfig::new(
        *config.space(),
        config.time().clone(),
        sample_period_s,
    )?;
    let mut samples = crate::realize::realize_static(&cfg, rays, n_samples, seed)?;
    for (j, ray) in rays.iter().enumerate() {
        let mut rng = crate::rng::stream(seed, crate::rng::Purpose::SyntheticRecording, j as u64);
        let d = ray.length_m();
        for k in 0..n_samples {
            samples[(k, j)] += white.sample(&mut rng, d);
        }
    }
    Ok(Recording {
        sample_period_s,
        rays: rays.to_vec(),
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_theta() -> Vec<f64> {
        let wn = (0.03f64.powi(2) + 0.031f64.powi(2)).sqrt();
        vec![
            wn.ln(),
            (0.03 / wn).ln(),
            0.73f64.ln(),
            0.081f64.ln(),
            1.5f64.ln(),
        ]
    }

    #[test]
    fn modal_spectrum_equals_the_state_space_sampled_spectrum() {
        // The residue form against GaussMarkov::sampled_psd (companion form, LU per
        // frequency) for the thesis model, a near-double pole (ζ = 1 + 1e-9, guarded),
        // poles five decades apart and a 4th-order model; both are exact, so they agree to
        // the rounding of the state-space path (its companion matrix loses digits for
        // poles decades apart: 2e-8 measured for that case; 1e-7 relative).
        let cases: Vec<(RootLayout, Vec<f64>)> = vec![
            (
                RootLayout {
                    n_poles: 3,
                    n_zeros: 2,
                },
                thesis_theta(),
            ),
            (
                RootLayout {
                    n_poles: 2,
                    n_zeros: 1,
                },
                vec![0.05f64.ln(), (1.0 + 1e-9f64).ln(), 0.3f64.ln()],
            ),
            (
                RootLayout {
                    n_poles: 3,
                    n_zeros: 1,
                },
                vec![0.01f64.ln(), 0.2f64.ln(), 2000f64.ln(), 0.5f64.ln()],
            ),
            (
                RootLayout {
                    n_poles: 4,
                    n_zeros: 3,
                },
                vec![
                    0.04f64.ln(),
                    0.3f64.ln(),
                    0.9f64.ln(),
                    2.0f64.ln(),
                    0.1f64.ln(),
                    0.7f64.ln(),
                    3.0f64.ln(),
                ],
            ),
        ];
        for (layout, theta) in cases {
            let (_, poles, zeros) = layout.roots(&theta);
            let gm = GaussMarkov::from_poles_zeros_hz(&poles, &zeros, 1.0).unwrap();
            for t in [0.5, 0.1, 0.02] {
                let ms = layout.spectrum(&theta, t).unwrap();
                for f in [1e-4, 0.01, 0.043, 0.2, 0.49 / t] {
                    let s = (std::f64::consts::PI * f * t).sin();
                    let a = ms.eval_hc(2.0 * s * s);
                    let b = gm.sampled_psd(f, t);
                    assert!(
                        (a / b - 1.0).abs() < 1e-7,
                        "{theta:?} T {t} f {f}: {a} vs {b}"
                    );
                }
                // Σ_k ρ_k² in closed form against the sampled autocorrelation C Ad^k P C^T
                // summed (Ad = exp(A T); Van Loan fails on the widely spread poles).
                let ad = ultrapose_lti::expm(&(gm.a() * t)).unwrap();
                let lags = (400.0 / t) as usize;
                let mut v = gm.stationary_covariance() * gm.c().transpose();
                let mut direct = 0.0;
                for _ in 0..lags {
                    v = &ad * v;
                    direct += (gm.c() * &v)[(0, 0)].powi(2);
                }
                let closed = ms.sum_squared_autocorrelation(lags);
                assert!(
                    (closed / direct - 1.0).abs() < 1e-7,
                    "T {t}: {closed} vs {direct}"
                );
            }
        }
    }

    #[test]
    fn dft_of_any_length_equals_the_direct_sum() {
        // Bluestein (n not a power of two) and radix-2 against the O(n²) definition:
        // rounding of a few ulps times log n, so 1e-10 of the norm.
        for n in [1usize, 2, 3, 7, 64, 100, 1000, 1024, 4097] {
            let x: Vec<Complex<f64>> = (0..n)
                .map(|i| Complex::new((0.37 * i as f64).sin() + 0.1, (1.3 * i as f64).cos()))
                .collect();
            let mut y = x.clone();
            dft(&mut y);
            let norm = x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt() * (n as f64).sqrt();
            for (k, yk) in y.iter().enumerate().step_by((n / 17).max(1)) {
                let direct: Complex<f64> = x
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        let e = ((i * k) % n) as f64;
                        v * Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * e / n as f64)
                    })
                    .sum();
                assert!((yk - direct).norm() < 1e-10 * norm, "n {n} k {k}");
            }
        }
        // Two real columns per complex transform give each column's DFT.
        let m = DMatrix::from_fn(1001, 3, |i, j| {
            ((i * (j + 2)) as f64 * 0.01).sin() + j as f64
        });
        let d = column_dfts(&m);
        for (j, dj) in d.iter().enumerate() {
            let mut one: Vec<Complex<f64>> =
                m.column(j).iter().map(|v| Complex::new(*v, 0.0)).collect();
            dft(&mut one);
            for k in [1usize, 17, 500] {
                assert!((dj[k - 1] - one[k]).norm() < 1e-9, "column {j} bin {k}");
            }
        }
    }

    #[test]
    fn line_share_is_the_ramp_power_in_each_bin() {
        // g_k = 3 / ((n² - 1) sin²(π k / n)) against the DFT of the unit centred ramp.
        let n = 999;
        let tm = 0.5 * (n as f64 - 1.0);
        let norm = ((0..n).map(|k| (k as f64 - tm).powi(2)).sum::<f64>()).sqrt();
        let ramp = DMatrix::from_fn(n, 1, |k, _| (k as f64 - tm) / norm);
        let d = column_dfts(&ramp);
        let prep = TimePrep::new(&ramp, 1.0, true);
        let top = d[0].len();
        let mut g = vec![0.0; top];
        for (k, v) in d[0].iter().enumerate() {
            g[k] = v.norm_sqr() / n as f64;
        }
        let pooled = prep.blocks.pool(&g);
        for (a, b) in pooled.iter().zip(&prep.line_share) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert!((prep.line_share[0] - 3.0 / std::f64::consts::PI.powi(2)).abs() < 1e-5);
    }

    /// Central-difference Hessian of `f` at `x`.
    fn hessian<F: Fn(&[f64]) -> f64>(f: &F, x: &[f64], h: f64) -> DMatrix<f64> {
        let n = x.len();
        DMatrix::from_fn(n, n, |i, j| {
            let e = |di: f64, dj: f64| {
                let mut y = x.to_vec();
                y[i] += di;
                y[j] += dj;
                f(&y)
            };
            (e(h, h) - e(h, -h) - e(-h, h) + e(-h, -h)) / (4.0 * h * h)
        })
    }

    #[test]
    fn scalar_and_joint_information_equal_the_hessian_on_expected_data() {
        // With the pooled periodogram equal to the model's expectation at φ0, the gradient
        // vanishes there and the Hessian of the NLL equals the expected (Fisher)
        // information: checks the analytic gradients and information of both likelihoods.
        let t = 0.5;
        let blocks = Blocks::new(2000, t);
        let layout = RootLayout {
            n_poles: 3,
            n_zeros: 2,
        };
        let mut phi = thesis_theta();
        phi.extend([0.012f64.ln(), 0.3f64.ln()]);
        let ms = layout.spectrum(&phi[..5], t).unwrap();
        let ibar: Vec<f64> = blocks
            .hc
            .iter()
            .map(|&h| 0.3 * (ms.eval_hc(h) + 0.012 * t))
            .collect();
        let (lower, upper) = (vec![-40.0; 7], vec![40.0; 7]);
        let w = ScalarWhittle {
            blocks: &blocks,
            ibar,
            layout,
            t,
            lower,
            upper,
        };
        let (_, g, fi) = w.derivs(&phi).unwrap();
        assert!(g.amax() < 1e-6 * fi.amax(), "gradient {g}");
        let h = hessian(&|p: &[f64]| w.nll(p), &phi, 1e-4);
        assert!((&h - &fi).amax() < 1e-4 * fi.amax(), "{h} vs {fi}");
        // Joint: three channels, a rank-2 spatial covariance (one white-only combination).
        let sigma = DMatrix::from_row_slice(3, 3, &[1.0, 0.8, 1.8, 0.8, 1.2, 2.0, 1.8, 2.0, 3.8]);
        let q = [0.01, 0.02, 0.015];
        let v = 0.9;
        let cross: Vec<DMatrix<f64>> = blocks
            .hc
            .iter()
            .map(|&hc| {
                let mut c = &sigma * (v * ms.eval_hc(hc));
                for j in 0..3 {
                    c[(j, j)] += q[j] * t;
                }
                c
            })
            .collect();
        let jw = JointWhittle {
            blocks: &blocks,
            cross,
            sigma,
            layout,
            t,
            lower: vec![-40.0; 9],
            upper: vec![40.0; 9],
        };
        let mut pj = thesis_theta();
        pj.push(v.ln());
        pj.extend(q.iter().map(|q| q.ln()));
        let (f0, g, fi) = jw.derivs(&pj).unwrap();
        assert!((f0 / jw.nll(&pj) - 1.0).abs() < 1e-12);
        assert!(g.amax() < 1e-6 * fi.amax(), "gradient {g}");
        let h = hessian(&|p: &[f64]| jw.nll(p), &pj, 1e-4);
        assert!((&h - &fi).amax() < 1e-4 * fi.amax(), "{h} vs {fi}");
    }
}
