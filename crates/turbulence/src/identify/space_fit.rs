//! The space fit of (6.10): the sampling covariance of the empirical covariances (from the
//! time model) and the generalized least-squares fit of the amplitude and the correlation
//! distance, with its chi-square kernel test.

use super::outcome::KernelFitTest;
use super::spectra::{fft_radix2, twiddles};
use nalgebra::{Complex, DMatrix, DVector};

/// The minimum of `f` near the smallest value of `grid` (points `(x, f(x))` in increasing
/// `x`): golden-section search (40 steps) between the grid point's neighbours. `None` for
/// an empty grid.
pub(crate) fn refine_grid_minimum(
    grid: &[(f64, f64)],
    mut f: impl FnMut(f64) -> f64,
) -> Option<f64> {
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
pub(crate) const SPACE_FIT_LN_STEP: f64 = 0.01;

/// Sampling covariance of the empirical covariance `C` of `n` samples of Gaussian channels
/// whose turbulence shares one time correlation ρ (`S2 = Σ_τ ρ(τ)²` over all lags) and whose
/// white parts `q_i` (variances) are independent in time and between channels:
/// with `γ_ab(τ) = T_ab ρ(τ) + q_a δ_ab δ_τ0` (`T = C - diag(q)`),
/// `n Cov(C_ij, C_kl) = Σ_τ γ_ik γ_jl + γ_il γ_jk`
/// `= S2 (T_ik T_jl + T_il T_jk) + T_ik Q_jl + Q_ik T_jl + T_il Q_jk + Q_il T_jk + Q_ik Q_jl + Q_il Q_jk`.
/// The white parts matter where the turbulence cancels (double differences of collinear
/// rays): there the sampling noise is the white noise's, with n, not n / S2, samples.
pub(crate) struct SamplingCovariance {
    t: DMatrix<f64>,
    q: Vec<f64>,
    s2: f64,
    n: f64,
}

impl SamplingCovariance {
    pub(crate) fn new(cov: &DMatrix<f64>, white_std: &[f64], s2: f64, n: usize) -> Self {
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
pub(crate) fn space_fit_covariance(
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
pub(crate) fn gls_space_fit(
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
pub(crate) struct GlsSpaceFit {
    pub(crate) test: KernelFitTest,
    pub(crate) amplitude: f64,
    pub(crate) covariance: nalgebra::Matrix2<f64>,
}

/// n / (1 + 2 Σ ρ_k²) with the empirical autocorrelation up to lag n/20 (by FFT).
pub(crate) fn empirical_effective_samples(x: &[f64]) -> f64 {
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
