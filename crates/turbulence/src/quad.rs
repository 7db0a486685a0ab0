//! Adaptive Gauss-Kronrod (7, 15) quadrature on a fixed-size stack (no allocation).

const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// Result of one adaptive integration.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Quad {
    /// Integral estimate.
    pub value: f64,
    /// Estimated absolute error (QUADPACK heuristic, conservative for smooth integrands).
    pub error: f64,
    /// Integrand evaluations used.
    pub evaluations: usize,
}

impl std::ops::AddAssign for Quad {
    fn add_assign(&mut self, o: Quad) {
        self.value += o.value;
        self.error += o.error;
        self.evaluations += o.evaluations;
    }
}

/// One GK15 panel on `[a, b]`: (Kronrod value, error estimate).
#[inline]
fn gk15<F: FnMut(f64) -> f64>(f: &mut F, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut rk = WGK[7] * fc;
    let mut rg = WG[3] * fc;
    let mut resabs = rk.abs();
    for j in 0..7 {
        let x = h * XGK[j];
        let f1 = f(c - x);
        let f2 = f(c + x);
        rk += WGK[j] * (f1 + f2);
        resabs += WGK[j] * (f1.abs() + f2.abs());
        if j % 2 == 1 {
            rg += WG[j / 2] * (f1 + f2);
        }
    }
    let value = rk * h;
    let raw = ((rk - rg) * h).abs();
    let scale = resabs * h.abs();
    let err = if scale > 0.0 && raw > 0.0 {
        let r = (200.0 * raw / scale).powf(1.5);
        (scale * r.min(1.0)).max(raw * 1e-3)
    } else {
        raw
    };
    (value, err.max(50.0 * f64::EPSILON * value.abs()))
}

const STACK: usize = 64;

/// Integrates `f` over `[a, b]` until the estimated absolute error is below
/// `max(abs_tol, rel_tol * |value|)`, bisecting the worst panel (global adaptivity).
/// `initial` equal panels are used to start with. Stops at `max_panels` panels.
pub(crate) fn integrate<F: FnMut(f64) -> f64>(
    mut f: F,
    a: f64,
    b: f64,
    initial: usize,
    abs_tol: f64,
    rel_tol: f64,
) -> Quad {
    let mut out = Quad::default();
    if a == b {
        return out;
    }
    let initial = initial.clamp(1, STACK / 2);
    let mut lo = [0.0_f64; STACK];
    let mut hi = [0.0_f64; STACK];
    let mut val = [0.0_f64; STACK];
    let mut err = [0.0_f64; STACK];
    let mut n = 0;
    let step = (b - a) / initial as f64;
    for i in 0..initial {
        let x0 = a + step * i as f64;
        let x1 = if i + 1 == initial { b } else { x0 + step };
        let (v, e) = gk15(&mut f, x0, x1);
        lo[n] = x0;
        hi[n] = x1;
        val[n] = v;
        err[n] = e;
        n += 1;
    }
    out.evaluations = 15 * initial;
    loop {
        let total: f64 = val[..n].iter().sum();
        let total_err: f64 = err[..n].iter().sum();
        if total_err <= abs_tol.max(rel_tol * total.abs()) || n + 1 >= STACK {
            out.value = total;
            out.error = total_err;
            return out;
        }
        // Bisect the panel with the largest error.
        let mut worst = 0;
        for i in 1..n {
            if err[i] > err[worst] {
                worst = i;
            }
        }
        let (x0, x1) = (lo[worst], hi[worst]);
        let xm = 0.5 * (x0 + x1);
        if xm <= x0 || xm >= x1 {
            // Cannot split further in floating point.
            out.value = total;
            out.error = total_err;
            return out;
        }
        let (v0, e0) = gk15(&mut f, x0, xm);
        let (v1, e1) = gk15(&mut f, xm, x1);
        out.evaluations += 30;
        hi[worst] = xm;
        val[worst] = v0;
        err[worst] = e0;
        lo[n] = xm;
        hi[n] = x1;
        val[n] = v1;
        err[n] = e1;
        n += 1;
    }
}

/// Integrates over consecutive pieces `[breaks[i], breaks[i+1]]` (sorted, duplicates skipped),
/// each to its share of the tolerance.
pub(crate) fn integrate_pieces<F: FnMut(f64) -> f64>(
    mut f: F,
    breaks: &[f64],
    abs_tol: f64,
    rel_tol: f64,
) -> Quad {
    let mut out = Quad::default();
    let pieces = breaks.len().saturating_sub(1).max(1) as f64;
    for w in breaks.windows(2) {
        if w[1] > w[0] {
            out += integrate(&mut f, w[0], w[1], 1, abs_tol / pieces, rel_tol);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_exact_and_smooth_accurate() {
        // GK15 integrates polynomials up to degree 22 exactly.
        let q = integrate(|x| x.powi(10), 0.0, 1.0, 1, 0.0, 1e-14);
        assert!((q.value - 1.0 / 11.0).abs() < 1e-15);
        let q = integrate(f64::exp, -3.0, 2.0, 1, 0.0, 1e-13);
        let exact = 2f64.exp() - (-3f64).exp();
        assert!((q.value - exact).abs() < 1e-13 * exact);
        // Endpoint singularity x^2 ln x: adaptivity converges.
        let q = integrate(
            |x: f64| if x > 0.0 { x * x * x.ln() } else { 0.0 },
            0.0,
            1.0,
            1,
            0.0,
            1e-12,
        );
        assert!((q.value + 1.0 / 9.0).abs() < 1e-11);
    }
}
