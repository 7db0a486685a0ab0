//! The band fit of a Gauss-Markov spectrum: least squares on the log spectrum
//! ([`fit_spectrum`], [`fit_spectrum_with_white_floor`]), kept for spectra to plot and for the
//! 2nd-order approximation of the thesis model (thesis Sec. 6.2.2), and the Nelder-Mead
//! simplex the fits start from.

use crate::error::{TurbulenceError, positive};
use crate::time::GaussMarkov;
use nalgebra::Complex;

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
/// the number of bins a band averages ([`BandSpectrum::bins`](super::BandSpectrum::bins)).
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

pub(crate) fn fit(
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
