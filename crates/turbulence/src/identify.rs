//! Identification of the turbulence model from recordings of static rays (thesis Sec. 6.2,
//! the experiments of Figs. 6.6 and 6.11, and the further research of Sec. 9.2): the STD at
//! 1 m, the correlation distance (fitting (6.10) with the quadrature), and a Gauss-Markov
//! time model of chosen order (fitting the empirical spectrum, as Fig. 6.5 does).
//!
//! The time model is fitted to the Welch spectrum of the channels (each normalized to unit
//! variance, then averaged), taken at every frequency bin and averaged in 48 log-spaced
//! bands ([`welch_psd_log_bands`]); each band weighs as many bins as it holds, and the model
//! has a white floor for the receiver background and reverberation noise
//! ([`fit_spectrum_with_white_floor`]; its level is [`Identification::white_variance_fraction`]).
//! This is what `ultrapose noise fit` runs.
//!
//! # What a recording determines (synthetic Fig. 6.6 recordings, NC1, 2 Hz)
//!
//! Truth: the thesis's 3rd-order model, poles -0.03 +- j0.031 Hz and -0.73 Hz, zeros
//! -0.081 Hz and -1.5 Hz, principal time constant 5.31 s; white floor 1.4 % of the variance.
//! Measured with the set-up of `tests/identify.rs` (its `run`), seeds 1000..1015; the tests
//! assert the parts that hold for every seed they run:
//!
//! | length | time constant: mean, sd, within 20 % | real pole: mean, sd, within 50 % | slow zero |
//! | --- | --- | --- | --- |
//! | 4000 s | 5.34 s, 1.07 s, 11/16 | -0.65 Hz, 0.25 Hz, 13/16 | -0.051..-0.156 Hz |
//! | 16 000 s | 5.08 s, 0.63 s, 15/16 | -0.56 Hz, 0.39 Hz, 9/16 | -0.004..-0.099 Hz |
//! | 64 000 s | 5.32 s, 0.20 s, 16/16 | -0.72 Hz, 0.19 Hz, 16/16 | -0.075..-0.090 Hz |
//!
//! The time constant is within 20 % for 39 of 40 seeds at 16 000 s (the previous
//! estimator, below: 38 of 40); the real pole and the slow zero need recordings of many
//! hours (64 000 s is 17.8 h). The fast zero (-1.5 Hz) lies above the 1 Hz Nyquist
//! frequency of 2 Hz sampling and is not identified at any length tried: fits put it
//! anywhere from -0.4 Hz to beyond -1e4 Hz (a zero at infinity: the model has effectively
//! one zero). At 16 000 s a few seeds trade the real pole for a slow pole-zero pair (e.g.
//! pole -0.046 Hz, zero -0.023 Hz) that fits the low-frequency scatter better than the
//! truth does; it then becomes the principal pole (seed 1004: time constant -35 %).
//!
//! The previous estimator sampled the spectrum at 48 frequencies, gave each one weight and
//! had no white floor. Its fast real pole and zero were not estimates of the turbulence's:
//! even on the expected spectrum (infinitely long data) they went to -9.6 Hz and -5.4 Hz to
//! imitate the white floor (test `white_floor_makes_the_spectrum_fit_exact_on_the_expected_spectrum`),
//! and since its segments grow with the recording (n/16 samples) its per-frequency scatter
//! did not fall with length: real pole median -6.3 Hz at 4000 s, -0.48 Hz at 16 000 s,
//! -6.3 Hz at 64 000 s. On the bundled 4000 s recording (the `synthetic_recording` example,
//! seed 0) it gave poles -0.0325 +- j0.0318 Hz and -10.5 Hz, zeros -0.100 Hz and -5.31 Hz,
//! time constant 4.90 s; this estimator gives -0.0301 +- j0.0315 Hz and -0.32 Hz, zeros
//! -0.084 Hz and -0.40 Hz, 5.29 s. STD and correlation distance come from the spatial fit
//! and did not change.

use nalgebra::{Complex, DMatrix, Point3};

use crate::error::{TurbulenceError, positive};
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

/// In-place discrete Fourier transform X_k = sum_i x_i e^{-j 2 pi k i / L}: radix-2 for a
/// power-of-two length, direct sums otherwise.
fn dft(x: &mut [Complex<f64>]) {
    let n = x.len();
    if n < 2 {
        return;
    }
    if !n.is_power_of_two() {
        let out: Vec<Complex<f64>> = (0..n)
            .map(|k| {
                let step =
                    Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * k as f64 / n as f64);
                let mut ph = Complex::new(1.0, 0.0);
                let mut acc = Complex::new(0.0, 0.0);
                for v in x.iter() {
                    acc += ph * v;
                    ph *= step;
                }
                acc
            })
            .collect();
        x.copy_from_slice(&out);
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
    let mut len = 2;
    while len <= n {
        let half = len / 2;
        for k in 0..half {
            // Twiddles computed directly (no recurrence): accurate to rounding for any length.
            let w = Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * k as f64 / len as f64);
            for start in (0..n).step_by(len) {
                let u = x[start + k];
                let v = x[start + k + half] * w;
                x[start + k] = u + v;
                x[start + k + half] = u - v;
            }
        }
        len <<= 1;
    }
}

/// Welch estimate of the two-sided PSD (per Hz) of the columns of `samples`, normalized and
/// averaged as in [`welch_psd_normalized`], at every frequency bin k / (L T) of the segment
/// length L = `segment_len` (clamped to [2, rows]), and then averaged over `n_bands`
/// log-spaced bands centred from `fmin_hz` to `fmax_hz`: a band's value is the mean of the
/// bins inside it, its frequency their geometric mean; bands without a bin are left out.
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
        let (mut sum, mut log_f, mut m) = (0.0, 0.0, 0usize);
        while k < nbins && (k as f64) * df < b {
            sum += bins[k];
            log_f += ((k as f64) * df).ln();
            m += 1;
            k += 1;
        }
        if m > 0 {
            out.freqs_hz.push((log_f / m as f64).exp());
            out.psd.push(sum / (m as f64 * count.max(1) as f64));
            out.bins.push(m);
        }
    }
    out
}

/// A spectrum averaged in frequency bands, from [`welch_psd_log_bands`].
#[derive(Debug, Clone, PartialEq)]
pub struct BandSpectrum {
    /// Band frequencies (geometric mean of the bins in the band), Hz.
    pub freqs_hz: Vec<f64>,
    /// Two-sided PSD averaged over the band's bins, per Hz.
    pub psd: Vec<f64>,
    /// Number of frequency bins averaged in each band.
    pub bins: Vec<usize>,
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

/// Options of [`identify`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyOptions {
    /// Kernel shape to fit.
    pub kernel: KernelShape,
    /// Number of poles of the time model.
    pub n_poles: usize,
    /// Number of zeros of the time model (< n_poles).
    pub n_zeros: usize,
}

impl Default for IdentifyOptions {
    /// Exponential kernel, 3rd-order time model with two zeros (as the thesis's fit).
    fn default() -> Self {
        Self {
            kernel: KernelShape::Exponential,
            n_poles: 3,
            n_zeros: 2,
        }
    }
}

/// Result of [`identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// TOF STD of a 1 m ray, s.
    pub std_at_1m_s: f64,
    /// Relative standard error of `std_at_1m_s` from the sample size (effective samples of
    /// the fitted time model: 1/sqrt(2 N_eff)).
    pub std_relative_standard_error: f64,
    /// Fitted correlation distance (D1 or D2), m.
    pub correlation_distance_m: f64,
    /// RMS misfit of the fitted model covariance to the empirical one, relative to the
    /// channel variances (dimensionless, normalized covariance units).
    pub space_fit_rms: f64,
    /// Correlation distances within which the normalized misfit is at most twice its minimum
    /// (a crude confidence interval), m.
    pub correlation_distance_range_m: (f64, f64),
    /// Fitted time model, scaled to unit STD.
    pub time_model: GaussMarkov,
    /// RMS log-spectrum error of the time fit (bands weighted by their bins), dB.
    pub spectrum_fit_rms_db: f64,
    /// Envelope time constant of the fitted model's principal pole (the one carrying most of
    /// the variance, [`GaussMarkov::principal_time_constant_s`]), s.
    pub dominant_time_constant_s: f64,
    /// Fraction of the (normalized, channel-averaged) variance that the spectrum fit
    /// attributes to a white component (receiver background and reverberation, Sec. 5.2.4),
    /// from [`fit_spectrum_with_white_floor`].
    pub white_variance_fraction: f64,
    /// Effective number of independent samples for a variance estimate.
    pub effective_samples: f64,
    /// Sample STD of each channel, s.
    pub channel_std_s: Vec<f64>,
}

/// Estimates the turbulence model from a recording of static senders and microphones with
/// known geometry. Needs at least 256 samples and one channel; the correlation distance
/// needs channels of different lengths or directions (the Fig. 6.6 / 6.11 layouts).
pub fn identify(
    rec: &Recording,
    opts: &IdentifyOptions,
) -> Result<Identification, TurbulenceError> {
    positive("sample_period_s", rec.sample_period_s)?;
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
    // Empirical covariance.
    let mut x = rec.samples.clone();
    for (j, mut col) in x.column_iter_mut().enumerate() {
        if col.iter().any(|v| !v.is_finite()) {
            return Err(TurbulenceError::DegenerateChannel { channel: j });
        }
        let mean = col.mean();
        col.add_scalar_mut(-mean);
    }
    let cov = x.transpose() * &x / n as f64;
    for j in 0..m {
        if cov[(j, j)].is_nan() || cov[(j, j)] <= 0.0 || rec.rays[j].length_m() == 0.0 {
            return Err(TurbulenceError::DegenerateChannel { channel: j });
        }
    }
    let channel_std_s: Vec<f64> = (0..m).map(|j| cov[(j, j)].sqrt()).collect();
    // Space fit: for each D the amplitude is linear; minimize the normalized misfit over ln D.
    let weight = |i: usize, j: usize| 1.0 / (cov[(i, i)] * cov[(j, j)]).sqrt();
    let misfit = |d: f64| -> (f64, f64) {
        let Ok(k) = SpaceKernel::new(opts.kernel, d) else {
            return (f64::INFINITY, 0.0);
        };
        let mut p = DMatrix::zeros(m, m);
        for i in 0..m {
            for j in i..m {
                p[(i, j)] = p_ii_with_tolerance(&k, &rec.rays[i], &rec.rays[j], 1e-8).value_m2;
            }
        }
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
    let ib = (0..grid.len())
        .min_by(|&a, &b| grid[a].1.total_cmp(&grid[b].1))
        .expect("nonempty");
    let (mut a, mut b) = (
        grid[ib.saturating_sub(1)].0,
        grid[(ib + 1).min(grid.len() - 1)].0,
    );
    // Golden-section refinement.
    let g = 0.618_033_988_749_895;
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (misfit(x1.exp()).0, misfit(x2.exp()).0);
    for _ in 0..40 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = misfit(x1.exp()).0;
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = misfit(x2.exp()).0;
        }
    }
    let d_fit = (0.5 * (a + b)).exp();
    let (rms, amp) = misfit(d_fit);
    if !(rms.is_finite() && amp > 0.0) {
        return Err(TurbulenceError::FitFailed {
            what: "correlation distance",
        });
    }
    let in_range: Vec<f64> = grid
        .iter()
        .filter(|(_, v)| *v <= 2.0 * rms)
        .map(|(t, _)| t.exp())
        .collect();
    let range = (
        in_range.first().copied().unwrap_or(d_fit).min(d_fit),
        in_range.last().copied().unwrap_or(d_fit).max(d_fit),
    );
    let kernel = SpaceKernel::new(opts.kernel, d_fit)?;
    let one = Ray::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0));
    let std_at_1m_s = (amp * p_ii(&kernel, &one, &one)).sqrt();
    // Time model: Welch spectrum of the normalized channels.
    // Segments of about n/16 samples (at least 128): ~30 averaged segments keep the log
    // periodogram's scatter near 1 dB while resolving frequencies down to 32/(n T).
    let seg = {
        let mut l = 128usize;
        while l * 2 <= (n / 16).max(128) {
            l *= 2;
        }
        l.min(n)
    };
    let fmin = 2.0 / (seg as f64 * rec.sample_period_s);
    let fmax = 0.45 / rec.sample_period_s;
    let bands = welch_psd_log_bands(&x, rec.sample_period_s, seg, fmin, fmax, 48);
    // Each band weighs as many bins as it averages (a Whittle-like weighting: every bin
    // counts once), so a long recording's many high-frequency bins constrain the fast
    // pole and zeros; with one weight per band the low-frequency scatter dominates.
    let weights: Vec<f64> = bands.bins.iter().map(|&b| b as f64).collect();
    let fit = fit_spectrum_with_white_floor(
        &bands.freqs_hz,
        &bands.psd,
        Some(&weights),
        opts.n_poles,
        opts.n_zeros,
        rec.sample_period_s,
    )?;
    let time_model = fit.model.with_std(1.0)?;
    let disc = time_model.discretize(rec.sample_period_s)?;
    let mut sum_rho2 = 0.0;
    let max_lag = ((20.0
        * time_model
            .dominant_time_constant_s()
            .max(time_model.integral_time_scale_s().abs()))
        / rec.sample_period_s)
        .ceil() as i64;
    for k in 1..=max_lag.min(n as i64) {
        let r = disc.autocovariance(k);
        sum_rho2 += r * r;
    }
    let mut effective_samples = n as f64 / (1.0 + 2.0 * sum_rho2);
    if !(effective_samples.is_finite() && effective_samples > 0.0) {
        // Ill-conditioned fitted model: fall back to the empirical autocorrelation of the
        // first channel, summed to lag n/20.
        let col = x.column(0);
        let v0 = cov[(0, 0)];
        let s: f64 = (1..(n / 20).max(2))
            .map(|k| ((0..n - k).map(|i| col[i] * col[i + k]).sum::<f64>() / n as f64 / v0).powi(2))
            .sum();
        effective_samples = n as f64 / (1.0 + 2.0 * s);
    }
    Ok(Identification {
        std_at_1m_s,
        // Channels are correlated, so they are not counted as independent (conservative).
        std_relative_standard_error: 1.0 / (2.0 * effective_samples).sqrt(),
        correlation_distance_m: d_fit,
        space_fit_rms: rms,
        correlation_distance_range_m: range,
        dominant_time_constant_s: time_model.principal_time_constant_s(),
        time_model,
        spectrum_fit_rms_db: fit.rms_error_db,
        white_variance_fraction: fit.white_to_model_variance / (1.0 + fit.white_to_model_variance),
        effective_samples,
        channel_std_s,
    })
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
