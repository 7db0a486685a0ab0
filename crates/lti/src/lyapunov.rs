//! Continuous and discrete Lyapunov equations by the complex Bartels-Stewart method.
//!
//! `A` is reduced to complex Schur form `A = U T U^H` (T upper triangular); the transformed
//! equation is solved by back substitution in O(n^3) and the solution is improved by one or
//! two steps of iterative refinement (residual re-solved with the same factorization).
//! Every solution is checked: the relative residual (defined in
//! [`lyap_continuous_residual`] / [`lyap_discrete_residual`]) must be below
//! [`RESIDUAL_TOL`] or [`LtiError::ResidualTooLarge`] is returned.

use crate::error::{LtiError, Result, check_dims};
use crate::timebase::TimeBase;
use nalgebra::{Complex, DMatrix};

/// Relative residual every Lyapunov and Riccati solution must meet.
pub const RESIDUAL_TOL: f64 = 1e-10;

type C64 = Complex<f64>;

/// Complex Schur factorization `A = U T U^H` of a real matrix.
pub(crate) struct ComplexSchur {
    pub(crate) u: DMatrix<C64>,
    pub(crate) t: DMatrix<C64>,
}

impl ComplexSchur {
    pub(crate) fn new(a: &DMatrix<f64>) -> Result<Self> {
        let n = a.nrows();
        let ac: DMatrix<C64> = a.map(|v| Complex::new(v, 0.0));
        let schur = nalgebra::linalg::Schur::try_new(ac, f64::EPSILON, 100 * n.max(10)).ok_or(
            LtiError::NoConvergence {
                algorithm: "complex Schur decomposition",
                iterations: 100 * n.max(10),
            },
        )?;
        let (u, mut t) = schur.unpack();
        // nalgebra leaves negligible subdiagonal entries; zero them, and triangularize any
        // remaining 2x2 block with a unitary rotation.
        let scale = t.norm().max(f64::MIN_POSITIVE);
        let mut u = u;
        for k in 0..n.saturating_sub(1) {
            if t[(k + 1, k)].norm() <= 1e-15 * scale {
                t[(k + 1, k)] = Complex::new(0.0, 0.0);
            } else {
                triangularize_2x2(&mut t, &mut u, k);
            }
        }
        for j in 0..n {
            for i in (j + 1)..n {
                t[(i, j)] = Complex::new(0.0, 0.0);
            }
        }
        Ok(ComplexSchur { u, t })
    }
}

/// Applies a unitary similarity on rows/cols k, k+1 making `t[(k+1,k)] = 0`.
fn triangularize_2x2(t: &mut DMatrix<C64>, u: &mut DMatrix<C64>, k: usize) {
    let n = t.nrows();
    let (a, b, c, d) = (t[(k, k)], t[(k, k + 1)], t[(k + 1, k)], t[(k + 1, k + 1)]);
    let tr = a + d;
    let det = a * d - b * c;
    let disc = (tr * tr * 0.25 - det).sqrt();
    let l1 = tr * 0.5 + disc;
    let l2 = tr * 0.5 - disc;
    let lam = if (l1 - d).norm() > (l2 - d).norm() {
        l1
    } else {
        l2
    };
    // Eigenvector (lam - d, c).
    let v0 = lam - d;
    let v1 = c;
    let nv = (v0.norm_sqr() + v1.norm_sqr()).sqrt();
    if nv == 0.0 {
        return;
    }
    let (g0, g1) = (v0 / nv, v1 / nv);
    // G = [[g0, -conj(g1)], [g1, conj(g0)]], unitary, first column the eigenvector.
    for j in 0..n {
        let (x, y) = (t[(k, j)], t[(k + 1, j)]);
        t[(k, j)] = g0.conj() * x + g1.conj() * y;
        t[(k + 1, j)] = -g1 * x + g0 * y;
    }
    for i in 0..n {
        let (x, y) = (t[(i, k)], t[(i, k + 1)]);
        t[(i, k)] = x * g0 + y * g1;
        t[(i, k + 1)] = -x * g1.conj() + y * g0.conj();
    }
    for i in 0..n {
        let (x, y) = (u[(i, k)], u[(i, k + 1)]);
        u[(i, k)] = x * g0 + y * g1;
        u[(i, k + 1)] = -x * g1.conj() + y * g0.conj();
    }
    t[(k + 1, k)] = Complex::new(0.0, 0.0);
}

fn singular_pair(li: C64, lj: C64) -> LtiError {
    LtiError::SingularLyapunov {
        lambda_i_re: li.re,
        lambda_i_im: li.im,
        lambda_j_re: lj.re,
        lambda_j_im: lj.im,
    }
}

/// Solves `T Y + Y T^H = -Qt` (T upper triangular).
fn solve_tri_continuous(t: &DMatrix<C64>, qt: &DMatrix<C64>) -> Result<DMatrix<C64>> {
    let n = t.nrows();
    let tol = 1e-14 * t.norm().max(f64::MIN_POSITIVE);
    let mut y = DMatrix::<C64>::zeros(n, n);
    for i in (0..n).rev() {
        for j in (0..n).rev() {
            let mut s = -qt[(i, j)];
            for k in (i + 1)..n {
                s -= t[(i, k)] * y[(k, j)];
            }
            for k in (j + 1)..n {
                s -= y[(i, k)] * t[(j, k)].conj();
            }
            let piv = t[(i, i)] + t[(j, j)].conj();
            if piv.norm() <= tol {
                return Err(singular_pair(t[(i, i)], t[(j, j)]));
            }
            y[(i, j)] = s / piv;
        }
    }
    Ok(y)
}

/// Solves `T Y T^H - Y = -Qt` (T upper triangular) in O(n^3).
fn solve_tri_discrete(t: &DMatrix<C64>, qt: &DMatrix<C64>) -> Result<DMatrix<C64>> {
    let n = t.nrows();
    let tol = 1e-14 * (1.0 + t.norm() * t.norm());
    let mut y = DMatrix::<C64>::zeros(n, n);
    // z = Y T^H, filled row by row from the bottom.
    let mut z = DMatrix::<C64>::zeros(n, n);
    for i in (0..n).rev() {
        // rhs_j = -Qt_ij - sum_{k>i} T_ik Z_kj
        let mut rhs = vec![Complex::new(0.0, 0.0); n];
        for (j, r) in rhs.iter_mut().enumerate() {
            let mut s = -qt[(i, j)];
            for k in (i + 1)..n {
                s -= t[(i, k)] * z[(k, j)];
            }
            *r = s;
        }
        let tii = t[(i, i)];
        for j in (0..n).rev() {
            // T_ii sum_{l>=j} Y_il conj(T_jl) - Y_ij = rhs_j
            let mut acc = Complex::new(0.0, 0.0);
            for l in (j + 1)..n {
                acc += y[(i, l)] * t[(j, l)].conj();
            }
            let piv = tii * t[(j, j)].conj() - Complex::new(1.0, 0.0);
            if piv.norm() <= tol {
                return Err(singular_pair(tii, t[(j, j)]));
            }
            y[(i, j)] = (rhs[j] - tii * acc) / piv;
        }
        for j in 0..n {
            let mut s = Complex::new(0.0, 0.0);
            for l in j..n {
                s += y[(i, l)] * t[(j, l)].conj();
            }
            z[(i, j)] = s;
        }
    }
    Ok(y)
}

#[derive(Clone, Copy)]
enum Kind {
    Continuous,
    Discrete,
}

fn solve_with(schur: &ComplexSchur, q: &DMatrix<f64>, kind: Kind) -> Result<DMatrix<f64>> {
    let u = &schur.u;
    let qc: DMatrix<C64> = q.map(|v| Complex::new(v, 0.0));
    let qt = u.adjoint() * qc * u;
    let y = match kind {
        Kind::Continuous => solve_tri_continuous(&schur.t, &qt)?,
        Kind::Discrete => solve_tri_discrete(&schur.t, &qt)?,
    };
    let x = u * y * u.adjoint();
    Ok(x.map(|v| v.re))
}

fn residual(a: &DMatrix<f64>, q: &DMatrix<f64>, x: &DMatrix<f64>, kind: Kind) -> DMatrix<f64> {
    match kind {
        Kind::Continuous => a * x + x * a.transpose() + q,
        Kind::Discrete => a * x * a.transpose() - x + q,
    }
}

fn solve(a: &DMatrix<f64>, q: &DMatrix<f64>, kind: Kind) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    check_dims("A", a, n, n)?;
    check_dims("Q", q, n, n)?;
    let schur = ComplexSchur::new(a)?;
    let mut x = solve_with(&schur, q, kind)?;
    let symmetric = (q - q.transpose()).norm() <= 1e-14 * q.norm();
    if symmetric {
        x = (&x + x.transpose()) * 0.5;
    }
    let rel = |x: &DMatrix<f64>| match kind {
        Kind::Continuous => lyap_continuous_residual(a, q, x),
        Kind::Discrete => lyap_discrete_residual(a, q, x),
    };
    for _ in 0..2 {
        if rel(&x) <= 1e-15 {
            break;
        }
        let r = residual(a, q, &x, kind);
        let dx = solve_with(&schur, &r, kind)?;
        let mut cand = &x + dx;
        if symmetric {
            cand = (&cand + cand.transpose()) * 0.5;
        }
        if rel(&cand) < rel(&x) {
            x = cand;
        } else {
            break;
        }
    }
    let res = rel(&x);
    if res.is_nan() || res > RESIDUAL_TOL {
        return Err(LtiError::ResidualTooLarge {
            algorithm: "Lyapunov (Bartels-Stewart)",
            relative_residual: res,
            tolerance: RESIDUAL_TOL,
        });
    }
    Ok(x)
}

/// Solves the continuous Lyapunov equation `A X + X A^T + Q = 0`.
///
/// A unique solution exists iff no two eigenvalues of `A` satisfy `l_i + conj(l_j) = 0`
/// (else [`LtiError::SingularLyapunov`]). For Hurwitz `A` and `Q = G Qc G^T`, `X` is the
/// stationary covariance of `x' = A x + G w`; use [`steady_state_covariance`] to also
/// require stability. If `Q` is symmetric the returned `X` is exactly symmetric.
pub fn lyap_continuous(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    solve(a, q, Kind::Continuous)
}

/// Solves the discrete Lyapunov (Stein) equation `A X A^T - X + Q = 0`.
///
/// A unique solution exists iff no two eigenvalues satisfy `l_i conj(l_j) = 1`. For Schur
/// stable `A` it is the stationary covariance of `x[k+1] = A x[k] + w[k]`, `cov w = Q`.
pub fn lyap_discrete(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    solve(a, q, Kind::Discrete)
}

/// Relative residual `||A X + X A^T + Q||_F / (2 ||A||_F ||X||_F + ||Q||_F)`.
pub fn lyap_continuous_residual(a: &DMatrix<f64>, q: &DMatrix<f64>, x: &DMatrix<f64>) -> f64 {
    let r = residual(a, q, x, Kind::Continuous).norm();
    let s = 2.0 * a.norm() * x.norm() + q.norm();
    if s == 0.0 { r } else { r / s }
}

/// Relative residual `||A X A^T - X + Q||_F / (||A||_F^2 ||X||_F + ||X||_F + ||Q||_F)`.
pub fn lyap_discrete_residual(a: &DMatrix<f64>, q: &DMatrix<f64>, x: &DMatrix<f64>) -> f64 {
    let r = residual(a, q, x, Kind::Discrete).norm();
    let s = a.norm() * a.norm() * x.norm() + x.norm() + q.norm();
    if s == 0.0 { r } else { r / s }
}

/// Stationary state covariance of a stable system driven by white noise.
///
/// Continuous: `A P + P A^T + Q = 0` with `Q` the noise spectral density (`G Qc G^T`).
/// Discrete: `A P A^T - P + Q = 0` with `Q` the per-step noise covariance. Returns
/// [`LtiError::NotStable`] if `A` has an eigenvalue with `Re >= 0` (continuous) or
/// modulus `>= 1` (discrete): then no stationary covariance exists.
pub fn steady_state_covariance(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    timebase: TimeBase,
) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    check_dims("A", a, n, n)?;
    if n > 0 {
        let eig = crate::eigen::eigenvalues(a)?;
        let margin = match timebase {
            TimeBase::Continuous => eig.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max),
            TimeBase::Discrete { .. } => eig.iter().map(|l| l.norm()).fold(0.0, f64::max),
        };
        let stable = match timebase {
            TimeBase::Continuous => margin < 0.0,
            TimeBase::Discrete { .. } => margin < 1.0,
        };
        if !stable {
            return Err(LtiError::NotStable { timebase, margin });
        }
    }
    match timebase {
        TimeBase::Continuous => lyap_continuous(a, q),
        TimeBase::Discrete { .. } => lyap_discrete(a, q),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_cases() {
        let a = DMatrix::from_element(1, 1, -2.0);
        let q = DMatrix::from_element(1, 1, 3.0);
        assert!((lyap_continuous(&a, &q).unwrap()[(0, 0)] - 0.75).abs() < 1e-15);
        let a = DMatrix::from_element(1, 1, 0.5);
        assert!((lyap_discrete(&a, &q).unwrap()[(0, 0)] - 4.0).abs() < 1e-14);
    }

    #[test]
    fn complex_eigenvalues_continuous() {
        // Lightly damped oscillator with a non-normal coupling.
        let a = DMatrix::from_row_slice(3, 3, &[-0.1, 5.0, 1.0, -5.0, -0.1, 2.0, 0.0, 0.0, -1.0]);
        let q = DMatrix::from_row_slice(3, 3, &[1.0, 0.2, 0.0, 0.2, 2.0, 0.1, 0.0, 0.1, 0.5]);
        let x = lyap_continuous(&a, &q).unwrap();
        assert!(lyap_continuous_residual(&a, &q, &x) < 1e-14);
        assert_eq!(x, x.transpose());
    }

    #[test]
    fn singular_operator_reported() {
        // Eigenvalues +1 and -1: l1 + conj(l2) = 0.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let q = DMatrix::identity(2, 2);
        assert!(matches!(
            lyap_continuous(&a, &q),
            Err(LtiError::SingularLyapunov { .. })
        ));
        // Eigenvalue 1 in discrete time: 1 * 1 = 1.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 0.5]);
        assert!(matches!(
            lyap_discrete(&a, &q),
            Err(LtiError::SingularLyapunov { .. })
        ));
        assert!(matches!(
            steady_state_covariance(&a, &q, TimeBase::discrete(0.1).unwrap()),
            Err(LtiError::NotStable { .. })
        ));
    }
}
