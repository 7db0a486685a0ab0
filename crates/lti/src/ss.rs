//! State-space models `x' = A x + B u, y = C x + D u` (or `x[k+1] = ...` in discrete time).

pub use crate::eigen::{EIGENVALUE_ITERATIONS_PER_ROW, eigenvalues};
use crate::error::{LtiError, Result, check_dims};
use crate::poly::Poly;
use crate::tf::TransferFunction;
use crate::timebase::TimeBase;
use nalgebra::{Complex, DMatrix, DVector};

/// A linear time-invariant state-space model with its time base.
///
/// Dimensions: `A` n x n, `B` n x m, `C` p x n, `D` p x m (n = 0 is allowed: a static gain).
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// State matrix `A`.
    pub a: DMatrix<f64>,
    /// Input matrix `B`.
    pub b: DMatrix<f64>,
    /// Output matrix `C`.
    pub c: DMatrix<f64>,
    /// Feedthrough matrix `D`.
    pub d: DMatrix<f64>,
    /// Continuous or discrete (with sample period).
    pub timebase: TimeBase,
}

impl StateSpace {
    /// Builds a model, checking that the dimensions fit and all entries are finite.
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
        timebase: TimeBase,
    ) -> Result<Self> {
        let n = a.nrows();
        check_dims("A", &a, n, n)?;
        check_dims("B", &b, n, b.ncols())?;
        check_dims("C", &c, c.nrows(), n)?;
        check_dims("D", &d, c.nrows(), b.ncols())?;
        if let TimeBase::Discrete { sample_period_s } = timebase {
            TimeBase::discrete(sample_period_s)?;
        }
        Ok(StateSpace {
            a,
            b,
            c,
            d,
            timebase,
        })
    }

    /// Number of states.
    pub fn nstates(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs.
    pub fn ninputs(&self) -> usize {
        self.b.ncols()
    }

    /// Number of outputs.
    pub fn noutputs(&self) -> usize {
        self.c.nrows()
    }

    /// Controllable canonical realization of a proper SISO transfer function.
    ///
    /// With the denominator made monic, `den = s^n + a1 s^(n-1) + ... + an` and
    /// `num = D den + b1 s^(n-1) + ... + bn`:
    /// `A = [[-a1 .. -an]; [I 0]]`, `B = e1`, `C = [b1 .. bn]`, `D = D` (the same form as
    /// scipy's `tf2ss`). Strictly proper inputs give `D = 0`.
    pub fn from_tf(tf: &TransferFunction) -> Result<Self> {
        if !tf.is_proper() {
            return Err(LtiError::Improper {
                num_degree: tf.num().degree(),
                den_degree: tf.den().degree(),
            });
        }
        let tf = tf.normalized();
        let n = tf.den().degree();
        let dcoef = tf.num().coeff(n);
        let rest = tf.num() - &tf.den().scale(dcoef);
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, 1);
        let mut c = DMatrix::zeros(1, n);
        for j in 0..n {
            a[(0, j)] = -tf.den().coeff(n - 1 - j);
            c[(0, j)] = rest.coeff(n - 1 - j);
        }
        for i in 1..n {
            a[(i, i - 1)] = 1.0;
        }
        if n > 0 {
            b[(0, 0)] = 1.0;
        }
        Self::new(a, b, c, DMatrix::from_element(1, 1, dcoef), tf.timebase())
    }

    /// Transfer function of a SISO model.
    ///
    /// The denominator is `det(xI - A)` from the eigenvalues of `A`. The numerator
    /// `N(x) = C adj(xI - A) B + D det(xI - A)` is the determinant of the system matrix
    /// `[[xI - A, -B], [C, D]]`, so it is `g prod (x - z_i)` over the invariant zeros `z_i`,
    /// which are computed as eigenvalues (accurate relative to their own size when the
    /// poles span decades, where any evaluation of `N` at points of one size loses the
    /// small coefficients):
    ///
    /// - `D != 0`: `z_i = eig(A - B C / D)`, `g = D`;
    /// - `D = 0`: the relative degree `r` is the first `k` with a Markov parameter
    ///   `C A^(k-1) B` above its rounding bound `gamma_(n+k) |C| |A|^(k-1) |B|` (smaller
    ///   ones are indistinguishable from zero); `g = C A^(r-1) B` and the `n - r` zeros are
    ///   the eigenvalues of the zero dynamics `(I - B g^-1 C A^(r-1)) A` restricted to
    ///   `ker [C; C A; ..; C A^(r-1)]` (orthonormal basis from a Householder QR). No such
    ///   `r <= n` means `G = 0`.
    ///
    /// So `N` has exactly the degree `n - r` (no rounding-noise coefficients above it).
    /// The numerator is also interpolated: `N(x_k) = G(x_k) den(x_k)` at `n + 1` points on
    /// a circle of radius `1 + max |l_i|` and an inverse DFT, with coefficients below
    /// `1e-13 max_k |N(x_k)| / rho^j` set to zero; this is accurate to rounding for poles
    /// of one size (`Ts^2/2 (z + 1)` exactly), but not when they span decades. The one
    /// returned is the interpolated one unless the one from the zeros matches
    /// `C (xI - A)^-1 B + D` better by a factor 2 at test points on circles through every
    /// pole magnitude and the unit circle (and the interpolated one if the eigenvalue route
    /// fails, e.g. overflows for a `D` tiny against `C B`).
    pub fn to_tf(&self) -> Result<TransferFunction> {
        if self.ninputs() != 1 || self.noutputs() != 1 {
            return Err(LtiError::NotSiso {
                inputs: self.ninputs(),
                outputs: self.noutputs(),
            });
        }
        let n = self.nstates();
        let den = charpoly(&self.a)?;
        let d = self.d[(0, 0)];
        if n == 0 {
            return TransferFunction::new(Poly::constant(d), den, self.timebase);
        }
        let interpolated = self.numerator_by_interpolation(&den)?;
        let num = match self.numerator_from_zeros() {
            Some(from_zeros) => {
                let e_zeros = self.response_error(&from_zeros, &den)?;
                let e_interp = self.response_error(&interpolated, &den)?;
                if e_zeros < 0.5 * e_interp {
                    from_zeros
                } else {
                    interpolated
                }
            }
            None => interpolated,
        };
        let num = self.without_terms_above_the_relative_degree(num);
        TransferFunction::new(num, den, self.timebase)
    }

    /// `num` without its coefficients above degree `n - r`, `r` the relative degree: the
    /// first Markov parameter `C A^(r-1) B` beyond its rounding bound
    /// `64 n eps |C| |A|^(r-1) |B|` (absolute values elementwise: the bound of the computed
    /// product's error). For a monic denominator that parameter is the numerator's leading
    /// coefficient and the ones before it are zero; both numerator methods leave rounding
    /// noise in those places (about 1e-13 relative at the largest pole magnitude when the
    /// poles span decades), which would raise the numerator's degree. With a feedthrough `D`
    /// the numerator has full degree and is returned as it is, and so is one without any
    /// Markov parameter beyond rounding.
    fn without_terms_above_the_relative_degree(&self, num: Poly) -> Poly {
        let n = self.nstates();
        if self.d[(0, 0)] != 0.0 || n == 0 {
            return num;
        }
        let abs_a = self.a.abs();
        let abs_c = self.c.abs();
        let mut v = self.b.clone();
        let mut w = self.b.abs();
        for r in 1..=n {
            let markov = (&self.c * &v)[(0, 0)];
            let bound = 64.0 * n as f64 * f64::EPSILON * (&abs_c * &w)[(0, 0)];
            if markov.abs() > bound {
                let degree = n - r;
                if num.degree() <= degree {
                    return num;
                }
                return Poly::from_ascending(&num.ascending()[..=degree]);
            }
            v = &self.a * &v;
            w = &abs_a * &w;
        }
        num
    }

    /// Largest relative error of `num / den` against `G(x) = C (xI - A)^-1 B + D` (complex
    /// LU solve) at test points on circles through every pole magnitude and the unit
    /// circle, at angles 1.1 and 2.3 rad (off the real axis); points where `xI - A` is
    /// singular are skipped.
    fn response_error(&self, num: &Poly, den: &Poly) -> Result<f64> {
        let n = self.nstates();
        let ac: DMatrix<Complex<f64>> = self.a.map(|v| Complex::new(v, 0.0));
        let bc: DMatrix<Complex<f64>> = self.b.map(|v| Complex::new(v, 0.0));
        let mut radii: Vec<f64> = self
            .poles()?
            .iter()
            .map(|p| p.norm())
            .filter(|r| *r > 0.0)
            .collect();
        radii.push(1.0);
        let mut worst = 0.0f64;
        for r in radii {
            for angle in [1.1f64, 2.3] {
                let x = Complex::from_polar(r, angle);
                let mut m = -ac.clone();
                for i in 0..n {
                    m[(i, i)] += x;
                }
                let Some(sol) = m.lu().solve(&bc) else {
                    continue;
                };
                let mut g = Complex::new(self.d[(0, 0)], 0.0);
                for i in 0..n {
                    g += sol[(i, 0)] * self.c[(0, i)];
                }
                let dx = den.eval_complex(x);
                if dx.norm() == 0.0 || !g.norm().is_finite() {
                    continue;
                }
                let e = (num.eval_complex(x) / dx - g).norm() / g.norm().max(f64::MIN_POSITIVE);
                worst = worst.max(e);
            }
        }
        Ok(worst)
    }

    /// `g prod (x - z_i)` over the invariant zeros (see [`StateSpace::to_tf`]); `None` if
    /// an eigenvalue problem fails or gives non-finite values.
    fn numerator_from_zeros(&self) -> Option<Poly> {
        let n = self.nstates();
        let d = self.d[(0, 0)];
        // Balanced coordinates (an exact power-of-2 diagonal similarity: the same zeros and
        // Markov parameters, but eigenvalues of the zero dynamics accurate relative to the
        // balanced norm, which matters for companion forms with coefficients over decades).
        let mut a = self.a.clone();
        let scaling = crate::balance::balance_scaling(&mut a);
        let b = DMatrix::from_fn(n, 1, |i, _| self.b[(i, 0)] / scaling[i]);
        let c = DMatrix::from_fn(1, n, |_, j| self.c[(0, j)] * scaling[j]);
        let (a, b, c) = (&a, &b, &c);
        let finite = |p: &Poly| p.is_finite().then_some(p.clone());
        if d != 0.0 {
            let az = a - b * c / d;
            if az.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let zeros = crate::eigen::eigenvalues_backward_stable(&az).ok()?;
            return finite(&Poly::from_complex_roots(&zeros).scale(d));
        }
        // Relative degree: first Markov parameter above its rounding bound.
        let abs_a = a.abs();
        let mut v = b.clone();
        let mut w = b.abs();
        let mut rows: Vec<DMatrix<f64>> = Vec::new();
        let mut ca = c.clone();
        let mut found = None;
        for k in 1..=n {
            let markov = (c * &v)[(0, 0)];
            let bound = crate::poly::gamma(n + k) * (c.abs() * &w)[(0, 0)];
            rows.push(ca.clone());
            if markov.abs() > bound {
                found = Some((k, markov));
                break;
            }
            v = a * v;
            w = &abs_a * w;
            ca = &ca * a;
        }
        let Some((r, g)) = found else {
            return Some(Poly::zero());
        };
        if r == n {
            return finite(&Poly::constant(g));
        }
        // ker [C; C A; ..; C A^(r-1)]: the last n - r columns of the full Q of
        // [O^T, I] (the first r span the row space of O, which has rank r). Rows are
        // normalized first (C A^k grows like ||A||^k).
        let mut ot = DMatrix::<f64>::zeros(n, r + n);
        for (j, row) in rows.iter().enumerate() {
            let s = row.norm();
            if s == 0.0 || !s.is_finite() {
                return None;
            }
            for i in 0..n {
                ot[(i, j)] = row[(0, i)] / s;
            }
        }
        for i in 0..n {
            ot[(i, r + i)] = 1.0;
        }
        let q = ot.qr().q();
        let basis = q.columns(r, n - r).into_owned();
        // Zero dynamics: u = -g^-1 C A^(r-1) A x keeps y and its first r - 1 derivatives
        // (differences) at zero.
        let last = &rows[r - 1];
        let pa = a - b * (last * a) / g;
        let az = basis.transpose() * pa * &basis;
        if az.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let zeros = crate::eigen::eigenvalues_backward_stable(&az).ok()?;
        finite(&Poly::from_complex_roots(&zeros).scale(g))
    }

    /// The numerator by interpolation on a circle (the fallback of [`StateSpace::to_tf`]).
    fn numerator_by_interpolation(&self, den: &Poly) -> Result<Poly> {
        let n = self.nstates();
        let d = self.d[(0, 0)];
        let rho = 1.0 + self.poles()?.iter().map(|p| p.norm()).fold(0.0, f64::max);
        let npts = n + 1;
        let ac: DMatrix<Complex<f64>> = self.a.map(|v| Complex::new(v, 0.0));
        let bc: DMatrix<Complex<f64>> = self.b.map(|v| Complex::new(v, 0.0));
        let mut vals = Vec::with_capacity(npts);
        for k in 0..npts {
            let x = Complex::from_polar(rho, 2.0 * std::f64::consts::PI * k as f64 / npts as f64);
            let mut m = -ac.clone();
            for i in 0..n {
                m[(i, i)] += x;
            }
            let sol = m.lu().solve(&bc).ok_or(LtiError::Singular {
                what: "xI - A at an interpolation point",
            })?;
            let mut g = Complex::new(d, 0.0);
            for i in 0..n {
                g += sol[(i, 0)] * self.c[(0, i)];
            }
            vals.push(g * den.eval_complex(x));
        }
        let vmax = vals.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let coeffs: Vec<f64> = (0..npts)
            .map(|j| {
                let mut s = Complex::new(0.0, 0.0);
                for (k, v) in vals.iter().enumerate() {
                    let ang = -2.0 * std::f64::consts::PI * (j * k) as f64 / npts as f64;
                    s += v * Complex::from_polar(1.0, ang);
                }
                let c = s.re / npts as f64 / rho.powi(j as i32);
                if c.abs() * rho.powi(j as i32) < 1e-13 * vmax {
                    0.0
                } else {
                    c
                }
            })
            .collect();
        Ok(Poly::from_ascending(&coeffs))
    }

    /// Eigenvalues of `A` ([`eigenvalues`]).
    ///
    /// # Errors
    /// As [`eigenvalues`].
    pub fn poles(&self) -> Result<Vec<Complex<f64>>> {
        eigenvalues(&self.a)
    }

    /// All poles strictly inside the stability region.
    ///
    /// # Errors
    /// As [`eigenvalues`].
    pub fn is_stable(&self) -> Result<bool> {
        Ok(self
            .poles()?
            .iter()
            .all(|p| self.timebase.is_stable_pole(*p)))
    }

    /// One step of a discrete model: returns `y[k] = C x + D u` and updates
    /// `x <- A x + B u`. Panics on dimension mismatch (programmer error).
    pub fn step(&self, x: &mut DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let y = &self.c * &*x + &self.d * u;
        let next = &self.a * &*x + &self.b * u;
        x.copy_from(&next);
        y
    }
}

/// Characteristic polynomial `det(xI - M)` from the eigenvalues of `M`.
///
/// # Errors
/// As [`eigenvalues`].
pub fn charpoly(m: &DMatrix<f64>) -> Result<Poly> {
    if m.nrows() == 0 {
        return Ok(Poly::constant(1.0));
    }
    Ok(Poly::from_complex_roots(&eigenvalues(m)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tf_ss_roundtrip_proper_and_strictly_proper() {
        for (num, den) in [
            (vec![2.0, 3.0], vec![1.0, 4.0, 5.0]),
            (vec![1.0, 0.5, 3.0], vec![2.0, 4.0, 5.0]),
            (vec![7.0], vec![1.0]),
            (vec![1.0, -1.0, 0.25, 0.0], vec![1.0, 0.6, 0.1, 0.02]),
        ] {
            let g = TransferFunction::continuous(&num, &den).unwrap();
            let ss = StateSpace::from_tf(&g).unwrap();
            let back = ss.to_tf().unwrap();
            let gn = g.normalized();
            assert!(back.den().approx_eq(gn.den(), 1e-13), "{back} vs {gn}");
            assert!(back.num().approx_eq(gn.num(), 1e-13), "{back} vs {gn}");
            // Frequency responses agree.
            for w in [0.1, 1.0, 10.0] {
                assert!((back.freq_response(w) - g.freq_response(w)).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn improper_rejected() {
        let g = TransferFunction::continuous(&[1.0, 0.0, 0.0], &[1.0, 1.0]).unwrap();
        assert!(matches!(
            StateSpace::from_tf(&g),
            Err(LtiError::Improper { .. })
        ));
    }
}
