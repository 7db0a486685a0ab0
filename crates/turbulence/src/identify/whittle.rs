//! The Whittle likelihood Σ_k ln S(f_k) + I(f_k)/S(f_k) on the exact spectrum of the
//! sampled continuous model (aliasing included, by the residues of its autocovariance):
//! the modal spectrum, the root parametrization, pooled frequency blocks, the scalar and
//! joint likelihoods with their gradients and Fisher information, and Fisher scoring.

use super::band::nelder_mead;
use nalgebra::{Complex, DMatrix, DVector};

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
pub(crate) struct ModalSpectrum {
    pub(crate) t: f64,
    /// All poles' a_i and residues r_i (conjugates included, normalized to Σ r_i = 1).
    pub(crate) a: Vec<Complex<f64>>,
    pub(crate) r: Vec<Complex<f64>>,
    /// All poles, rad/s.
    pub(crate) s: Vec<Complex<f64>>,
    /// One per real pole or conjugate pair: (a, 1 - a, weight · r (1 - a²)).
    pub(crate) modes: Vec<(Complex<f64>, Complex<f64>, Complex<f64>)>,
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
    pub(crate) fn eval_hc(&self, hc: f64) -> f64 {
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
    pub(crate) fn principal_time_constant_s(&self) -> f64 {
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
    pub(crate) fn sum_squared_autocorrelation(&self, lags: usize) -> f64 {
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
pub(crate) struct RootLayout {
    pub(crate) n_poles: usize,
    pub(crate) n_zeros: usize,
}

impl RootLayout {
    pub(crate) fn len(&self) -> usize {
        self.n_poles + self.n_zeros
    }
    pub(crate) fn n_pairs(&self) -> usize {
        self.n_poles / 2
    }
    /// (pole modes for [`ModalSpectrum`], all poles, zeros), Hz.
    pub(crate) fn roots(&self, theta: &[f64]) -> Roots {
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

    pub(crate) fn spectrum(&self, theta: &[f64], t: f64) -> Option<ModalSpectrum> {
        let (modes, _, zeros) = self.roots(theta);
        ModalSpectrum::new(&modes, &zeros, t)
    }

    /// Per root of `roots(theta).1` / `.2` (poles then zeros): gradient of ln |root| and,
    /// for complex poles, of ln ζ, with respect to θ.
    pub(crate) fn root_gradients(&self, theta: &[f64]) -> RootGradients {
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
pub(crate) struct Blocks {
    /// First bin (1-based) and number of bins of each block.
    pub(crate) range: Vec<(usize, usize)>,
    /// Bins per block, as f64.
    pub(crate) k: Vec<f64>,
    /// Mean frequency of each block, Hz.
    pub(crate) freq_hz: Vec<f64>,
    /// 1 - cos(2π f T) at the block frequency.
    pub(crate) hc: Vec<f64>,
    /// Total number of Fourier frequencies.
    pub(crate) total: f64,
}

impl Blocks {
    pub(crate) fn new(n: usize, t: f64) -> Self {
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
    pub(crate) fn pool(&self, per_bin: &[f64]) -> Vec<f64> {
        self.range
            .iter()
            .map(|&(k, len)| per_bin[k - 1..k - 1 + len].iter().sum::<f64>() / len as f64)
            .collect()
    }
    pub(crate) fn len(&self) -> usize {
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
pub(crate) fn fisher_scoring<V, D>(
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
pub(crate) fn information_inverse(fisher: &DMatrix<f64>) -> DMatrix<f64> {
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
pub(crate) struct ScalarWhittle<'a> {
    pub(crate) blocks: &'a Blocks,
    pub(crate) ibar: Vec<f64>,
    pub(crate) layout: RootLayout,
    pub(crate) t: f64,
    pub(crate) lower: Vec<f64>,
    pub(crate) upper: Vec<f64>,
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
    pub(crate) fn information(&self, phi: &[f64]) -> Option<DMatrix<f64>> {
        self.derivs(phi).map(|(_, _, fi)| fi)
    }
    /// NLL of white noise (S constant, its ML level).
    pub(crate) fn white_nll(&self) -> f64 {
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
pub(crate) fn corner_frequency(blocks: &Blocks, ibar: &[f64]) -> f64 {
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
pub(crate) struct ScalarFit {
    pub(crate) phi: Vec<f64>,
    pub(crate) nll: f64,
}

/// Maximizes a [`ScalarWhittle`] likelihood: Nelder-Mead on the profile likelihood from
/// each of the [`starts`], then Fisher scoring on the full one. Returns the local maxima
/// found, best first (the joint fit starts from several: the channel-averaged likelihood
/// sometimes prefers a slow pole-zero pair that the cross-spectra reject).
pub(crate) fn fit_scalar(w: &ScalarWhittle<'_>, fc: f64) -> Vec<ScalarFit> {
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
pub(crate) struct JointWhittle<'a> {
    pub(crate) blocks: &'a Blocks,
    /// Real part of the pooled cross-periodogram per block.
    pub(crate) cross: Vec<DMatrix<f64>>,
    pub(crate) sigma: DMatrix<f64>,
    pub(crate) layout: RootLayout,
    pub(crate) t: f64,
    pub(crate) lower: Vec<f64>,
    pub(crate) upper: Vec<f64>,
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
    pub(crate) fn nll(&self, phi: &[f64]) -> f64 {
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
    pub(crate) fn derivs(&self, phi: &[f64]) -> Option<(f64, DVector<f64>, DMatrix<f64>)> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::GaussMarkov;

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
