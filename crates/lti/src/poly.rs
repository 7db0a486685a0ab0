//! Real polynomials.
//!
//! [`Poly`] stores its coefficients in **ascending** powers internally (`c[i]` multiplies
//! `x^i`), but its constructors and accessors name the order explicitly
//! ([`Poly::from_descending`], [`Poly::descending`]) because control texts, the thesis and the
//! CLI's JSON write polynomials in descending powers (`z^2 - 0.4077 z + 0.0557`).

use crate::error::{LtiError, Result};
use nalgebra::{Complex, DMatrix};
use std::ops::{Add, Mul, Neg, Sub};

/// A polynomial with real coefficients.
///
/// The representation is kept trimmed: the highest stored coefficient is non-zero, except for
/// the zero polynomial, which is stored as `[0.0]` and has degree 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Poly {
    c: Vec<f64>,
}

impl Poly {
    /// Builds a polynomial from coefficients in ascending powers: `c[0] + c[1] x + ...`.
    pub fn from_ascending(c: &[f64]) -> Self {
        let mut p = Poly { c: c.to_vec() };
        p.trim();
        p
    }

    /// Builds a polynomial from coefficients in descending powers:
    /// `c[0] x^n + c[1] x^(n-1) + ... + c[n]`.
    pub fn from_descending(c: &[f64]) -> Self {
        let mut v = c.to_vec();
        v.reverse();
        Self::from_ascending(&v)
    }

    /// The zero polynomial.
    pub fn zero() -> Self {
        Poly { c: vec![0.0] }
    }

    /// The constant polynomial `k`.
    pub fn constant(k: f64) -> Self {
        Poly { c: vec![k] }
    }

    /// The monomial `x^n`.
    pub fn monomial(n: usize) -> Self {
        let mut c = vec![0.0; n + 1];
        c[n] = 1.0;
        Poly { c }
    }

    /// The monic polynomial with the given real roots: `prod (x - r_i)`.
    pub fn from_roots(roots: &[f64]) -> Self {
        let mut p = Poly::constant(1.0);
        for &r in roots {
            p = &p * &Poly { c: vec![-r, 1.0] };
        }
        p
    }

    /// The monic polynomial with the given (possibly complex) roots.
    ///
    /// Complex roots must come in conjugate pairs for the product to be real; the imaginary
    /// parts of the product's coefficients (rounding residue of the pairs) are discarded.
    pub fn from_complex_roots(roots: &[Complex<f64>]) -> Self {
        let mut c = vec![Complex::new(1.0, 0.0)];
        for &r in roots {
            let mut next = vec![Complex::new(0.0, 0.0); c.len() + 1];
            for (i, &ci) in c.iter().enumerate() {
                next[i + 1] += ci;
                next[i] -= ci * r;
            }
            c = next;
        }
        Poly::from_ascending(&c.iter().map(|z| z.re).collect::<Vec<_>>())
    }

    fn trim(&mut self) {
        while self.c.len() > 1 && *self.c.last().unwrap() == 0.0 {
            self.c.pop();
        }
        if self.c.is_empty() {
            self.c.push(0.0);
        }
    }

    /// Coefficients in ascending powers (`[c0, c1, ...]`).
    pub fn ascending(&self) -> &[f64] {
        &self.c
    }

    /// Coefficients in descending powers (`[c_n, ..., c0]`).
    pub fn descending(&self) -> Vec<f64> {
        self.c.iter().rev().copied().collect()
    }

    /// Coefficient of `x^i` (zero above the degree).
    pub fn coeff(&self, i: usize) -> f64 {
        self.c.get(i).copied().unwrap_or(0.0)
    }

    /// Degree (0 for constants, including the zero polynomial).
    pub fn degree(&self) -> usize {
        self.c.len() - 1
    }

    /// True for the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.c.len() == 1 && self.c[0] == 0.0
    }

    /// The highest-power coefficient.
    pub fn leading(&self) -> f64 {
        *self.c.last().unwrap()
    }

    /// True when every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|v| v.is_finite())
    }

    /// The polynomial divided by its leading coefficient. The zero polynomial is returned as is.
    pub fn monic(&self) -> Self {
        if self.is_zero() {
            return self.clone();
        }
        self.scale(1.0 / self.leading())
    }

    /// Multiplies every coefficient by `k`.
    pub fn scale(&self, k: f64) -> Self {
        Poly::from_ascending(&self.c.iter().map(|v| v * k).collect::<Vec<_>>())
    }

    /// Evaluates at a real point (Horner).
    pub fn eval(&self, x: f64) -> f64 {
        self.c.iter().rev().fold(0.0, |acc, &v| acc * x + v)
    }

    /// True when `x` is a root to working precision: the Horner value `|p(x)|` ([`Poly::eval`])
    /// is within the a-priori rounding-error bound of Horner's rule,
    /// `gamma_2n sum_i |a_i| |x|^i`, `gamma_k = k u / (1 - k u)`, `u = 2^-53`, `n = deg p`
    /// (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., eq. (5.3)).
    ///
    /// Below that bound the computed value cannot be told from zero, so a polynomial with
    /// a root at `x` whose coefficients were rounded when it was formed (e.g. `(z - 1) R'`)
    /// still counts as vanishing there (at `x = 1` Horner's products are exact and the bound
    /// is twice the summation bound, which leaves room for that coefficient rounding). A
    /// value that is merely small against the coefficients, like `Am(1) = (1 - zc)^2 ~ 1.6e-14`
    /// of a 1e-6 Hz design sampled at 50 Hz, is not treated as zero. At `x = 0` the bound is
    /// zero: only an exactly zero constant coefficient vanishes. The zero polynomial vanishes
    /// everywhere.
    pub fn vanishes_at(&self, x: f64) -> bool {
        let value = self.eval(x);
        let abs_sum = self
            .c
            .iter()
            .rev()
            .fold(0.0, |acc, &v| acc * x.abs() + v.abs());
        value.abs() <= gamma(2 * self.degree()) * abs_sum
    }

    /// Evaluates at a complex point (Horner).
    pub fn eval_complex(&self, x: Complex<f64>) -> Complex<f64> {
        self.c
            .iter()
            .rev()
            .fold(Complex::new(0.0, 0.0), |acc, &v| acc * x + v)
    }

    /// The derivative.
    pub fn derivative(&self) -> Self {
        if self.c.len() == 1 {
            return Poly::zero();
        }
        Poly::from_ascending(
            &self.c[1..]
                .iter()
                .enumerate()
                .map(|(i, v)| v * (i + 1) as f64)
                .collect::<Vec<_>>(),
        )
    }

    /// `self^n`.
    pub fn pow(&self, n: u32) -> Self {
        let mut p = Poly::constant(1.0);
        for _ in 0..n {
            p = &p * self;
        }
        p
    }

    /// Polynomial long division: returns `(q, r)` with `self = q * d + r`, `deg r < deg d`.
    ///
    /// # Panics
    /// If `d` is the zero polynomial (a programmer error).
    pub fn div_rem(&self, d: &Poly) -> (Poly, Poly) {
        assert!(
            !d.is_zero(),
            "Poly::div_rem: division by the zero polynomial"
        );
        let n = self.degree();
        let m = d.degree();
        if n < m || self.is_zero() {
            return (Poly::zero(), self.clone());
        }
        let mut r = self.c.clone();
        let mut q = vec![0.0; n - m + 1];
        let lead = d.leading();
        for k in (0..=n - m).rev() {
            let coef = r[k + m] / lead;
            q[k] = coef;
            for j in 0..=m {
                r[k + j] -= coef * d.c[j];
            }
            r[k + m] = 0.0;
        }
        r.truncate(m.max(1));
        (Poly::from_ascending(&q), Poly::from_ascending(&r))
    }

    /// Divides out the factor `(x - x0)` by synthetic division, returning the quotient and
    /// the remainder `self(x0)`.
    pub fn deflate(&self, x0: f64) -> (Poly, f64) {
        let n = self.degree();
        if n == 0 {
            return (Poly::zero(), self.c[0]);
        }
        let mut q = vec![0.0; n];
        let mut acc = self.c[n];
        for k in (0..n).rev() {
            q[k] = acc;
            acc = acc * x0 + self.c[k];
        }
        (Poly::from_ascending(&q), acc)
    }

    /// Substitutes `x -> num(y)/den(y)` and multiplies by `den(y)^n` (`n = deg self`), giving
    /// the polynomial `sum c_i num^i den^(n-i)`. Used for bilinear (Tustin) maps.
    pub fn compose_rational(&self, num: &Poly, den: &Poly, n: usize) -> Poly {
        let mut acc = Poly::zero();
        for (i, &ci) in self.c.iter().enumerate() {
            if ci == 0.0 {
                continue;
            }
            let term = &num.pow(i as u32) * &den.pow((n - i) as u32);
            acc = &acc + &term.scale(ci);
        }
        acc
    }

    /// All roots, with multiplicity, as complex numbers (`deg p` of them, sorted by real
    /// then imaginary part).
    ///
    /// Exact zero roots (vanishing low-order coefficients) are split off exactly. The variable
    /// is then scaled by a power of two, `x = 2^e y` with `2^e` near the geometric mean of the
    /// root magnitudes `|c0/cn|^(1/n)`, and the coefficients by a power of two so that the
    /// largest is about 1; both are exact, and they keep the companion matrix from
    /// overflowing when the coefficients span many decades (`1e-300 x^2 + x + 1` has the
    /// roots `-1` and `-1e300`, which are returned). The roots of the scaled polynomial are
    /// the eigenvalues of its balanced companion matrix, from the Francis double-shift QR
    /// iteration on that Hessenberg matrix (complex roots come out in exact conjugate pairs;
    /// nalgebra's real Schur form, which is not backward stable on close eigenvalues, is
    /// only the fallback if that iteration fails), each polished by Newton steps that
    /// are kept only while they reduce `|p(y)|`, and only for a root whose correction is
    /// small against its distance to the nearest other root (not for the members of a
    /// cluster, which Newton would move independently). Simple roots are then accurate to a
    /// few ulps relative to their condition number; a root of multiplicity `m` is, as for any
    /// floating-point method, only accurate to about `eps^(1/m)`. The result is backward
    /// stable: the polynomial rebuilt from the roots matches `p` to `O(n eps)` relative to
    /// its largest coefficient, as the eigenvalues of the companion matrix do (measured up
    /// to 9 `n eps` on products of up to five 1- to 4-fold clusters; numpy's `roots` up to
    /// 6 `n eps` on the same). Polishing is kept only while the rebuilt polynomial stays
    /// within `2 n eps` of `p` or no worse than the eigenvalues' (measured on `p`, not on
    /// the scaled polynomial); otherwise the eigenvalues are returned. Either way the
    /// result has exactly `deg p` roots, counted with multiplicity.
    ///
    /// The degree is reduced only by exactly zero leading coefficients (the stored
    /// polynomial is trimmed): a leading coefficient that is tiny against the others is
    /// taken at face value and gives correspondingly huge roots, since nothing here can tell
    /// rounding noise from an intended tiny coefficient.
    ///
    /// The zero polynomial and constants have no roots (an empty vector).
    ///
    /// # Errors
    /// [`LtiError::NonFinite`] for a NaN or infinite coefficient;
    /// [`LtiError::RootsOutOfRange`] when a root is not representable (beyond `f64::MAX`), the
    /// scaled coefficients still span more than the `f64` exponent range, or the roots'
    /// magnitudes differ by so much (a ratio beyond about `1e300`) that the eigenvalue
    /// iteration overflows.
    pub fn roots(&self) -> Result<Vec<Complex<f64>>> {
        if !self.is_finite() {
            return Err(LtiError::NonFinite {
                what: "polynomial coefficients",
            });
        }
        let mut roots = Vec::new();
        let mut start = 0;
        while start < self.c.len() - 1 && self.c[start] == 0.0 {
            roots.push(Complex::new(0.0, 0.0));
            start += 1;
        }
        let c = &self.c[start..];
        let n = c.len() - 1;
        if n == 0 {
            return Ok(roots);
        }
        // x = 2^e y; q_k = c_k 2^(k e - shift) with the largest |q_k| in [1, 2).
        let log2 = |v: f64| v.abs().log2();
        let e = ((log2(c[0]) - log2(c[n])) / n as f64).round() as i64;
        let shift = c
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(k, v)| log2(*v).floor() as i64 + k as i64 * e)
            .max()
            .unwrap_or(0);
        let q: Vec<f64> = c
            .iter()
            .enumerate()
            .map(|(k, &v)| ldexp(v, k as i64 * e - shift))
            .collect();
        if q[0] == 0.0 || q[n] == 0.0 {
            return Err(LtiError::RootsOutOfRange);
        }
        let scaled = Poly::from_ascending(&q);
        let unscale = |y: Complex<f64>| Complex::new(ldexp(y.re, e), ldexp(y.im, e));
        let mut found = Vec::with_capacity(n);
        if n == 1 {
            found.push(Complex::new(-q[0] / q[1], 0.0));
        } else {
            let lead = q[n];
            let mut m = DMatrix::<f64>::zeros(n, n);
            for j in 0..n {
                m[(0, j)] = -q[n - 1 - j] / lead;
            }
            for i in 1..n {
                m[(i, i - 1)] = 1.0;
            }
            crate::balance::balance(&mut m);
            let eig = match crate::hessenberg::hessenberg_eigenvalues(&mut m.clone()) {
                Some(eig) => eig,
                None => crate::eigen::eigenvalues(&m)?,
            };
            let d = scaled.derivative();
            let polished = polish_all(&scaled, &d, &eig, e);
            let raw = assemble_closed(&eig, &eig);
            match (polished, raw) {
                (Some(polished), Some(raw)) => {
                    // Backward stability guard: when the polished roots rebuild the
                    // polynomial worse than 2 n eps and worse than the eigenvalues do
                    // (simple roots polished one by one next to clusters that stay as the
                    // eigenvalues give them: seen at 16 n eps where the eigenvalues had
                    // 1 n eps), the eigenvalues are returned.
                    let e_pol = rebuild_error(&q, &polished, e);
                    let e_raw = rebuild_error(&q, &raw, e);
                    if e_pol > (BACKWARD_ERROR_PER_DEGREE * n as f64 * f64::EPSILON).max(e_raw) {
                        found.extend(raw);
                    } else {
                        found.extend(polished);
                    }
                }
                // Not expected from a real Schur form; fall back to independent polishing.
                _ => found.extend(eig.iter().map(|&z| polish(&scaled, &d, z))),
            }
        }
        for y in found {
            let x = unscale(y);
            if !(x.re.is_finite() && x.im.is_finite()) {
                return Err(LtiError::RootsOutOfRange);
            }
            roots.push(x);
        }
        roots.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        Ok(roots)
    }

    /// Real roots among [`Poly::roots`] whose imaginary part is below `tol * max(1, |root|)`.
    /// Errors as [`Poly::roots`].
    pub fn real_roots(&self, tol: f64) -> Result<Vec<f64>> {
        Ok(self
            .roots()?
            .into_iter()
            .filter(|z| z.im.abs() <= tol * z.norm().max(1.0))
            .map(|z| z.re)
            .collect())
    }

    /// Largest absolute coefficient (infinity norm of the coefficient vector).
    pub fn norm_inf(&self) -> f64 {
        self.c.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// Coefficient-wise comparison within `tol * max(1, |a|_inf, |b|_inf)`.
    pub fn approx_eq(&self, other: &Poly, tol: f64) -> bool {
        let scale = 1.0f64.max(self.norm_inf()).max(other.norm_inf());
        let n = self.c.len().max(other.c.len());
        (0..n).all(|i| (self.coeff(i) - other.coeff(i)).abs() <= tol * scale)
    }
}

/// `gamma_k = k u / (1 - k u)` with the unit roundoff `u = 2^-53` (Higham 2002, Sec. 3.1): the
/// relative error bound of `k` rounded operations.
pub(crate) fn gamma(k: usize) -> f64 {
    let ku = k as f64 * (f64::EPSILON / 2.0);
    ku / (1.0 - ku)
}

/// `x 2^k`, exact unless the result is subnormal or out of range (done in steps of at most
/// `2^1000` in one direction, so no intermediate overflows when the result does not).
fn ldexp(mut x: f64, mut k: i64) -> f64 {
    const STEP: i64 = 1000;
    while k > STEP && x != 0.0 && x.is_finite() {
        x *= 2f64.powi(STEP as i32);
        k -= STEP;
    }
    while k < -STEP && x != 0.0 && x.is_finite() {
        x *= 2f64.powi(-STEP as i32);
        k += STEP;
    }
    x * 2f64.powi(k as i32)
}

/// The backward error (in units of `n eps`, `n` the degree) that polished roots may have
/// before [`Poly::roots`] prefers the eigenvalues when those rebuild the polynomial better.
/// Two units: the rebuild's own rounding is `gamma_n` relative to the rebuilt coefficients'
/// magnitudes, so differences below that are not told apart; 16 let polishing raise the
/// eigenvalues' 1 `n eps` to 16 `n eps` (and 32 on the unscaled polynomial).
const BACKWARD_ERROR_PER_DEGREE: f64 = 2.0;

/// Largest Newton correction, relative to the distance to the nearest other root estimate,
/// that [`Poly::roots`] keeps (below the cluster ratio `1 / (2 pi)` by a factor 16).
const CLUSTER_STEP_RATIO: f64 = 0.01;

/// Normwise backward error of `roots` (of the scaled variable `y`) as roots of the
/// polynomial `q` (ascending, in `y`), measured on the caller's polynomial `p(x)`,
/// `x = 2^e y`, whose coefficients are `c_k = q_k 2^(s - k e)` for a common power of two
/// `2^s`: `max_k |lead(q) [prod (y - z_i)]_k - q_k| 2^(-k e) / max_k |q_k| 2^(-k e)`, which is
/// `||lead(p) prod (x - 2^e z_i) - p||_inf / ||p||_inf` without forming `p` (whose
/// coefficients may span beyond the `f64` range). The weights are taken relative to the
/// largest weighted coefficient, so they stay finite for any `e` that scaling produced.
fn rebuild_error(q: &[f64], roots: &[Complex<f64>], e: i64) -> f64 {
    let lead = q[q.len() - 1];
    let back = Poly::from_complex_roots(roots);
    // log2 of |q_k| 2^(-k e): the reference power k0 is the largest.
    let (k0, _) = q
        .iter()
        .enumerate()
        .filter(|(_, v)| **v != 0.0)
        .map(|(k, v)| (k, v.abs().log2() - (k as i64 * e) as f64))
        .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
    let weight = |k: usize, v: f64| ldexp(v, (k0 as i64 - k as i64) * e);
    let qmax = q[k0].abs();
    let err = q
        .iter()
        .enumerate()
        .map(|(k, v)| weight(k, (lead * back.coeff(k) - v).abs()))
        .fold(0.0, f64::max);
    err / qmax
}

/// Polishes the eigenvalues `eig` of the companion matrix of `p` (`d = p'`):
///
/// - a root whose first Newton correction is small against its distance to the nearest
///   other eigenvalue ([`CLUSTER_STEP_RATIO`]) is polished alone: a simple root gains forward
///   accuracy;
/// - the others form clusters (linked when closer than [`CLUSTER_LINK`] times their nearest
///   distances). Newton would move a cluster's members independently, each towards the
///   multiple root, and spoil the cluster's mean (the polynomial's backward error). So a
///   cluster of `m` is polished as a group: its centre is polished as the simple root of
///   `p^(m-1)` that an `m`-fold root is, and the members are shifted with it, keeping the
///   spread the eigenvalues give (which the rounded coefficients determine).
///
/// For an `m`-fold root perturbed to `r + delta w^k` the Newton step is `delta / m` against
/// a neighbour distance of `2 delta sin(pi / m)`, a ratio of at least `1 / (2 pi)`; a simple
/// root's step is rounding. Returns the roots closed under conjugation (see
/// [`assemble_closed`]), `None` if the eigenvalues are not.
fn polish_all(p: &Poly, d: &Poly, eig: &[Complex<f64>], e: i64) -> Option<Vec<Complex<f64>>> {
    let n = eig.len();
    let nearest: Vec<f64> = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| j != i)
                .map(|j| (eig[i] - eig[j]).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mut out = eig.to_vec();
    let mut in_cluster = vec![false; n];
    for i in 0..n {
        if eig[i].im < 0.0 {
            continue;
        }
        // The first Newton step (taken or not: at a cluster |p| is rounding noise already,
        // yet the step is the size of the cluster).
        let dz = d.eval_complex(eig[i]);
        let step = if dz.norm() == 0.0 {
            0.0
        } else {
            (p.eval_complex(eig[i]) / dz).norm()
        };
        if step <= CLUSTER_STEP_RATIO * nearest[i] {
            out[i] = polish(p, d, eig[i]);
        } else {
            in_cluster[i] = true;
        }
    }
    // Conjugates of clustered upper roots are clustered too.
    for i in 0..n {
        if eig[i].im < 0.0 {
            in_cluster[i] = (0..n).any(|j| in_cluster[j] && eig[j] == eig[i].conj());
        }
    }
    // Single-linkage clusters among the clustered eigenvalues.
    let mut label: Vec<usize> = (0..n).collect();
    let find = |label: &Vec<usize>, mut i: usize| {
        while label[i] != i {
            i = label[i];
        }
        i
    };
    for i in 0..n {
        for j in (i + 1)..n {
            if in_cluster[i]
                && in_cluster[j]
                && (eig[i] - eig[j]).norm() <= CLUSTER_LINK * nearest[i].max(nearest[j])
            {
                let (a, b) = (find(&label, i), find(&label, j));
                label[a.max(b)] = a.min(b);
            }
        }
    }
    // Each cluster's group step is kept only if it lowers the backward error: the mean of
    // a perturbed cluster is close to, but not exactly, the root of p^(m-1).
    let mut best = assemble_closed(eig, &out)?;
    let mut best_err = rebuild_error(p.ascending(), &best, e);
    for root in 0..n {
        let members: Vec<usize> = (0..n)
            .filter(|&i| in_cluster[i] && find(&label, i) == root)
            .collect();
        let m = members.len();
        if m == 0 {
            continue;
        }
        let mut centre = members.iter().map(|&i| eig[i]).sum::<Complex<f64>>() / m as f64;
        // A cluster closed under conjugation has a real centre.
        let closed = members
            .iter()
            .all(|&i| members.iter().any(|&j| eig[j] == eig[i].conj()));
        if closed {
            centre.im = 0.0;
        }
        let mut dm1 = p.clone();
        for _ in 0..m.saturating_sub(1) {
            dm1 = dm1.derivative();
        }
        let dm = dm1.derivative();
        let mut shift = polish(&dm1, &dm, centre) - centre;
        if closed {
            shift.im = 0.0;
        }
        // Only a shift within the cluster's own size is a correction of its centre.
        let radius = members
            .iter()
            .map(|&i| (eig[i] - centre).norm())
            .fold(0.0, f64::max);
        if shift.norm() > radius || shift.norm() == 0.0 {
            continue;
        }
        let mut trial = out.clone();
        for &i in &members {
            trial[i] = eig[i] + shift;
        }
        let cand = assemble_closed(eig, &trial)?;
        let err = rebuild_error(p.ascending(), &cand, e);
        if err < best_err {
            out = trial;
            best = cand;
            best_err = err;
        }
    }
    Some(best)
}

/// The roots `out[i]` (polished versions of `eig[i]`) closed under conjugation: those of
/// real eigenvalues made real, each one of an eigenvalue with positive imaginary part
/// followed by its conjugate. `None` if `eig` is not closed under conjugation.
fn assemble_closed(eig: &[Complex<f64>], out: &[Complex<f64>]) -> Option<Vec<Complex<f64>>> {
    let n = eig.len();
    let uppers = (0..n).filter(|&i| eig[i].im > 0.0).count();
    if eig.iter().filter(|z| z.im < 0.0).count() != uppers {
        return None;
    }
    let mut v: Vec<Complex<f64>> = (0..n)
        .filter(|&i| eig[i].im == 0.0)
        .map(|i| Complex::new(out[i].re, 0.0))
        .collect();
    for i in (0..n).filter(|&i| eig[i].im > 0.0) {
        v.push(out[i]);
        v.push(out[i].conj());
    }
    Some(v)
}

/// Single-linkage distance of two clustered eigenvalues, in units of the larger of their
/// nearest-neighbour distances.
const CLUSTER_LINK: f64 = 3.0;

/// Newton polishing that keeps a step only while it reduces `|p|`.
fn polish(p: &Poly, d: &Poly, mut z: Complex<f64>) -> Complex<f64> {
    let mut fz = p.eval_complex(z).norm();
    for _ in 0..8 {
        let dz = d.eval_complex(z);
        if dz.norm() == 0.0 || fz == 0.0 {
            break;
        }
        let cand = z - p.eval_complex(z) / dz;
        let fc = p.eval_complex(cand).norm();
        if fc < fz {
            z = cand;
            fz = fc;
        } else {
            break;
        }
    }
    z
}

impl Add for &Poly {
    type Output = Poly;
    fn add(self, o: &Poly) -> Poly {
        let n = self.c.len().max(o.c.len());
        Poly::from_ascending(
            &(0..n)
                .map(|i| self.coeff(i) + o.coeff(i))
                .collect::<Vec<_>>(),
        )
    }
}

impl Sub for &Poly {
    type Output = Poly;
    fn sub(self, o: &Poly) -> Poly {
        let n = self.c.len().max(o.c.len());
        Poly::from_ascending(
            &(0..n)
                .map(|i| self.coeff(i) - o.coeff(i))
                .collect::<Vec<_>>(),
        )
    }
}

impl Mul for &Poly {
    type Output = Poly;
    fn mul(self, o: &Poly) -> Poly {
        let mut c = vec![0.0; self.c.len() + o.c.len() - 1];
        for (i, a) in self.c.iter().enumerate() {
            for (j, b) in o.c.iter().enumerate() {
                c[i + j] += a * b;
            }
        }
        Poly::from_ascending(&c)
    }
}

impl Neg for &Poly {
    type Output = Poly;
    fn neg(self) -> Poly {
        self.scale(-1.0)
    }
}

macro_rules! forward_owned {
    ($tr:ident, $m:ident) => {
        impl $tr for Poly {
            type Output = Poly;
            fn $m(self, o: Poly) -> Poly {
                (&self).$m(&o)
            }
        }
    };
}
forward_owned!(Add, add);
forward_owned!(Sub, sub);
forward_owned!(Mul, mul);

impl std::fmt::Display for Poly {
    /// Formats in descending powers of `x`, e.g. `1 x^2 - 0.4077 x + 0.0557`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        fmt_poly(self, "x", f)
    }
}

/// Writes `p` in descending powers of the variable `var` (helper for `Display` impls).
pub(crate) fn fmt_poly(p: &Poly, var: &str, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
    let prec = f.precision().unwrap_or(5);
    let n = p.degree();
    let mut first = true;
    for i in (0..=n).rev() {
        let c = p.coeff(i);
        if c == 0.0 && !(first && i == 0) {
            continue;
        }
        let mag = if first { c } else { c.abs() };
        if !first {
            write!(f, " {} ", if c < 0.0 { '-' } else { '+' })?;
        }
        let num = format!("{mag:.prec$}");
        match i {
            0 => write!(f, "{num}")?,
            1 => write!(f, "{num} {var}")?,
            _ => write!(f, "{num} {var}^{i}")?,
        }
        first = false;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_and_division() {
        let a = Poly::from_descending(&[1.0, -3.0, 2.0]); // (x-1)(x-2)
        let b = Poly::from_descending(&[1.0, -1.0]);
        let (q, r) = a.div_rem(&b);
        assert_eq!(q.descending(), vec![1.0, -2.0]);
        assert!(r.is_zero());
        assert_eq!((&q * &b), a);
        assert_eq!((&a - &a), Poly::zero());
        assert_eq!(a.eval(3.0), 2.0);
        assert_eq!(a.derivative().descending(), vec![2.0, -3.0]);
        let (q2, rem) = a.deflate(2.0);
        assert_eq!(q2.descending(), vec![1.0, -1.0]);
        assert_eq!(rem, 0.0);
    }

    #[test]
    fn roots_of_known_polynomials() {
        // Simple roots: polished to ~1e-14 relative (condition number O(1) here).
        let p = Poly::from_roots(&[-3.0, 0.5, 2.0, 7.0]);
        let r = p.roots().unwrap();
        let expect = [-3.0, 0.5, 2.0, 7.0];
        for (z, e) in r.iter().zip(expect) {
            assert!((z.re - e).abs() < 1e-12 && z.im == 0.0, "{z} vs {e}");
        }
        // Complex pair and exact zero roots.
        let p = &Poly::from_descending(&[1.0, 2.0, 5.0]) * &Poly::monomial(2);
        let r = p.roots().unwrap();
        assert_eq!(r.len(), 4);
        assert!(r.iter().filter(|z| z.norm() == 0.0).count() == 2);
        assert!(
            r.iter()
                .any(|z| (z - Complex::new(-1.0, 2.0)).norm() < 1e-13)
        );
        assert!(
            r.iter()
                .any(|z| (z - Complex::new(-1.0, -2.0)).norm() < 1e-13)
        );
        // Wilkinson-like spread: 1..10, relative accuracy ~1e-9 is what the conditioning allows.
        let p = Poly::from_roots(&(1..=10).map(f64::from).collect::<Vec<_>>());
        for (k, z) in p.roots().unwrap().iter().enumerate() {
            assert!((z.re - (k + 1) as f64).abs() < 1e-8, "{z}");
        }
    }

    #[test]
    fn double_root_is_accurate_to_sqrt_eps() {
        // (x - 1)^2: multiplicity 2 limits accuracy to ~sqrt(eps) = 1.5e-8.
        let p = Poly::from_descending(&[1.0, -2.0, 1.0]);
        for z in p.roots().unwrap() {
            assert!((z - Complex::new(1.0, 0.0)).norm() < 1e-7);
        }
    }

    #[test]
    fn complex_roots_roundtrip() {
        let roots = [
            Complex::new(0.3, 0.4),
            Complex::new(0.3, -0.4),
            Complex::new(-0.9, 0.0),
        ];
        let p = Poly::from_complex_roots(&roots);
        let back = Poly::from_complex_roots(&p.roots().unwrap());
        assert!(p.approx_eq(&back, 1e-14));
    }

    #[test]
    fn roots_of_badly_scaled_and_non_finite_polynomials() {
        // 1e-300 x^2 + x + 1: roots -1 - 1e-300 and about -1e300 (the companion matrix of
        // the unscaled polynomial overflowed to NaN).
        let r = Poly::from_descending(&[1e-300, 1.0, 1.0]).roots().unwrap();
        assert_eq!(r.len(), 2);
        assert!(
            ((r[0].re + 1e300) / 1e300).abs() < 1e-14 && r[0].im == 0.0,
            "{r:?}"
        );
        assert!((r[1].re + 1.0).abs() < 1e-15 && r[1].im == 0.0, "{r:?}");
        // Tiny and huge, but consistently scaled, coefficients: roots unchanged.
        for k in [1e-300, 1e300] {
            let p = Poly::from_roots(&[0.5, -2.0, 3.0]).scale(k);
            let r = p.roots().unwrap();
            for (z, e) in r.iter().zip([-2.0, 0.5, 3.0]) {
                assert!((z.re - e).abs() < 1e-14 && z.im == 0.0, "{z} vs {e}");
            }
        }
        // Roots of very different magnitudes: (x - 1e-140)(x + 1e140), a ratio of 1e280.
        let p = Poly::from_descending(&[1.0, 1e140 - 1e-140, -1.0]);
        let r = p.roots().unwrap();
        assert!(((r[0].re + 1e140) / 1e140).abs() < 1e-14, "{r:?}");
        assert!(((r[1].re - 1e-140) / 1e-140).abs() < 1e-14, "{r:?}");
        // A ratio of 1e400 overflowed nalgebra's Schur iteration (an error); the Hessenberg
        // QR iteration returns (x + 1e200)(x - 1e-200) to rounding.
        let r = Poly::from_descending(&[1.0, 1e200, -1.0]).roots().unwrap();
        assert!(((r[0].re + 1e200) / 1e200).abs() < 1e-14, "{r:?}");
        assert!(((r[1].re - 1e-200) / 1e-200).abs() < 1e-14, "{r:?}");
        // Non-finite coefficients are an error, not NaN roots.
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                Poly::from_descending(&[1.0, bad, 1.0]).roots(),
                Err(LtiError::NonFinite {
                    what: "polynomial coefficients"
                })
            );
        }
        // A root beyond f64::MAX.
        assert_eq!(
            Poly::from_descending(&[1e-300, 1e10]).roots(),
            Err(LtiError::RootsOutOfRange)
        );
    }

    #[test]
    fn vanishes_at_tells_rounded_roots_from_small_values() {
        // Integrators formed with rounding still vanish at 1 to working precision.
        assert!(Poly::from_roots(&[1.0]).vanishes_at(1.0));
        assert!(Poly::from_roots(&[0.3, 1.0, 0.7, -0.45]).vanishes_at(1.0));
        assert!(!Poly::from_roots(&[0.1, 0.2]).scale(1e-200).vanishes_at(1.0));
        // (z - zc)^2 z for a 1e-6 Hz bandwidth at 50 Hz: value 1.6e-14 at 1, not a root.
        let zc = (-2.0 * std::f64::consts::PI * 1e-6 * 0.02).exp();
        let am = &Poly::monomial(1) * &Poly::from_roots(&[zc, zc]);
        assert!(am.eval(1.0) > 1e-14 && !am.vanishes_at(1.0));
        // At 0 only an exactly zero constant term vanishes.
        assert!(Poly::from_descending(&[1.0, 1.0, 0.0]).vanishes_at(0.0));
        assert!(!Poly::from_descending(&[1.0, 1.0, 1e-300]).vanishes_at(0.0));
        assert!(Poly::zero().vanishes_at(3.0));
    }

    #[test]
    fn display_descending() {
        let p = Poly::from_descending(&[1.0, -0.4077, 0.0557]);
        assert_eq!(format!("{p:.4}"), "1.0000 x^2 - 0.4077 x + 0.0557");
    }
}
