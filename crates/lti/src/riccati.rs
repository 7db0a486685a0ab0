//! Discrete algebraic Riccati equation and the steady-state Kalman filter.
//!
//! The DARE (control form)
//!
//! `X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q`
//!
//! is solved by the structured doubling algorithm (SDA; Chu, Fan, Lin 2005), which converges
//! quadratically to the stabilizing solution, then polished by Newton-Kleinman steps (each a
//! discrete Lyapunov solve with the closed-loop matrix). Existence is checked up front with
//! scale-free PBH rank tests and afterwards by the closed-loop spectral radius and the
//! residual. When `Q` leaves a mode outside the unit circle unweighted (doubling cannot
//! find the stabilizing solution then), Newton-Kleinman runs from a stabilizing gain.

use crate::error::{LtiError, Result, check_dims};
use crate::lyapunov::{RESIDUAL_TOL, lyap_discrete};
use nalgebra::{Complex, DMatrix};

/// Stabilizing solution of the DARE with its feedback gain.
#[derive(Debug, Clone, PartialEq)]
pub struct DareSolution {
    /// The stabilizing solution `X` (symmetric positive semi-definite for `Q >= 0`).
    pub x: DMatrix<f64>,
    /// State feedback gain `K = (R + B^T X B)^-1 B^T X A`; `u = -K x` is optimal.
    pub k: DMatrix<f64>,
    /// Eigenvalues of `A - B K`, all strictly inside the unit circle.
    pub closed_loop_poles: Vec<Complex<f64>>,
    /// Achieved relative residual, see [`dare_residual`] (when the solver's first pass
    /// settles the problem, evaluated as that pass does, with an explicit inverse of
    /// `R + B^T X B`; otherwise by [`dare_residual`] itself). At most [`RESIDUAL_TOL`],
    /// except for a solution that [`dare`] accepted on its Newton correction (a strongly
    /// non-normal closed loop, whose residual is limited by the rounding of `X`).
    pub relative_residual: f64,
}

/// Relative DARE residual:
/// `||A^T X A - X - A^T X B (R + B^T X B)^-1 B^T X A + Q||_F / (||A||_F^2 ||X||_F + ||X||_F + ||Q||_F)`,
/// relative to the size of the terms in the coordinates the problem is given in.
///
/// `(R + B^T X B)^-1 B^T X A` is formed by a Cholesky (else LU) solve, not an explicit
/// inverse, so the value stays near rounding for an accurate `X` even when `R + B^T X B` is
/// ill-conditioned (a Kalman filter with a large common-mode state variance and nearly
/// noise-free outputs, say). Infinite if `R + B^T X B` is singular.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let s = r + b.transpose() * x * b;
    let atxb = a.transpose() * x * b;
    let rhs = atxb.transpose();
    let solved = match s.clone().cholesky() {
        Some(ch) => Some(ch.solve(&rhs)),
        None => s.lu().solve(&rhs),
    };
    let Some(sinv_btxa) = solved else {
        return f64::INFINITY;
    };
    let res = a.transpose() * x * a - x - &atxb * sinv_btxa + q;
    relative(res.norm(), a, x, q)
}

/// `abs / (||A||_F^2 ||X||_F + ||X||_F + ||Q||_F)` (or `abs` if that is zero).
fn relative(abs: f64, a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    let den = a.norm() * a.norm() * x.norm() + x.norm() + q.norm();
    if den == 0.0 { abs } else { abs / den }
}

/// The residual of [`dare_residual`] through the explicit inverse of `R + B^T X B`: the
/// solver's first pass, kept so that every problem it settles gives the same bits as before.
/// With an ill-conditioned `R + B^T X B` (nalgebra inverts up to 4 x 4 by cofactors) it
/// overstates the residual of an accurate `X` by up to about `cond(R + B^T X B)` times
/// rounding; then [`dare_impl`] re-polishes and re-checks with [`dare_residual`].
fn dare_residual_explicit_inverse(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let btx = b.transpose() * x;
    let s = r + &btx * b;
    let Some(sinv) = s.clone().try_inverse() else {
        return f64::INFINITY;
    };
    let atxb = a.transpose() * x * b;
    let res = a.transpose() * x * a - x - &atxb * sinv * atxb.transpose() + q;
    relative(res.norm(), a, x, q)
}

fn check_symmetric_psd(m: &DMatrix<f64>, what: &'static str, definite: bool) -> Result<()> {
    let scale = m.norm().max(f64::MIN_POSITIVE);
    if (m - m.transpose()).norm() > 1e-12 * scale {
        return Err(LtiError::NotPositiveDefinite {
            what,
            kind: if definite {
                "definite"
            } else {
                "semi-definite"
            },
        });
    }
    let sym = (m + m.transpose()) * 0.5;
    if definite {
        if sym.cholesky().is_none() {
            return Err(LtiError::NotPositiveDefinite {
                what,
                kind: "definite",
            });
        }
    } else if m.nrows() > 0 {
        let ev = sym.symmetric_eigenvalues();
        if ev.iter().any(|&l| l < -1e-12 * scale) {
            return Err(LtiError::NotPositiveDefinite {
                what,
                kind: "semi-definite",
            });
        }
    }
    Ok(())
}

/// Orthonormal basis of the column space of `m` (an `n x rank` matrix), the rank decided
/// relative to the largest singular value (`max(rows, cols) * eps * sigma_max`, LAPACK's
/// default rank tolerance): the basis is the same for `m` and `s m` with any `s > 0`, so a
/// PBH test on it does not depend on the scale of `B` or `Q`.
fn range_basis(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    if m.ncols() == 0 || m.iter().all(|&v| v == 0.0) {
        return DMatrix::zeros(n, 0);
    }
    let svd = m.clone().svd(true, false);
    let u = svd.u.expect("requested");
    let smax = svd.singular_values.iter().copied().fold(0.0, f64::max);
    let tol = n.max(m.ncols()) as f64 * f64::EPSILON * smax;
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&i| svd.singular_values[i] > tol)
        .collect();
    DMatrix::from_fn(n, keep.len(), |i, j| u[(i, keep[j])])
}

/// Smallest singular value of `[l I - A, U]` relative to `||A|| + ||U|| + |l|`, where `U` is
/// an orthonormal basis of the range of `B` ([`range_basis`]): zero iff the mode `l` is
/// uncontrollable through `B` (PBH test). Invariant to any scaling `B -> s B` and to any
/// invertible change of inputs `B -> B T`, as controllability is.
fn pbh_margin(a: &DMatrix<f64>, u: &DMatrix<f64>, l: Complex<f64>) -> f64 {
    let n = a.nrows();
    let m = u.ncols();
    let mut mat = DMatrix::<Complex<f64>>::zeros(n, n + m);
    for i in 0..n {
        for j in 0..n {
            mat[(i, j)] = Complex::new(-a[(i, j)], 0.0);
        }
        mat[(i, i)] += l;
        for j in 0..m {
            mat[(i, n + j)] = Complex::new(u[(i, j)], 0.0);
        }
    }
    let sv = mat.singular_values();
    let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
    smin / (a.norm() + u.norm() + l.norm()).max(f64::MIN_POSITIVE)
}

const PBH_TOL: f64 = 1e-10;

/// Half-width of the band around the unit circle in which a mode unobservable through `Q`
/// leaves the DARE without a stabilizing solution (`| |l| - 1 | <= UNIT_CIRCLE_BAND`).
const UNIT_CIRCLE_BAND: f64 = 1e-12;

/// Wider band used only to name the cause when the solve itself fails: a defective
/// (Jordan) eigenvalue on the unit circle is computed up to about `sqrt(eps)` off it.
const UNIT_CIRCLE_BAND_DIAGNOSIS: f64 = 1e-6;

/// Which existence condition failed, so the caller can name it in its own terms.
enum Failure {
    /// A mode with `|l| >= 1` is uncontrollable from `B`.
    Stabilizable(Complex<f64>),
    /// A mode on the unit circle is unobservable through `Q` (not weighted by it).
    UnitCircle(Complex<f64>),
}

/// What the existence check learned about the modes that `Q` does not see.
struct Existence {
    /// Modes with `|l| > 1` unobservable through `Q`: the stabilizing solution exists, but
    /// the doubling iteration (which starts from `H = Q`) cannot find it.
    unobservable_unstable: Vec<Complex<f64>>,
    /// Modes unobservable through `Q` within [`UNIT_CIRCLE_BAND_DIAGNOSIS`] of the circle.
    near_circle: Vec<Complex<f64>>,
}

/// The existence conditions of the stabilizing DARE solution (Lancaster and Rodman 1995,
/// Thm. 13.1.3 for `Q >= 0`, `R > 0`): `(A, B)` stabilizable and no mode on the unit
/// circle unobservable through `Q`. Both PBH tests run on orthonormal bases of the ranges
/// of `B` and `Q`, so they are invariant to the scale of `B`, `Q` and `R`.
fn check_existence(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> std::result::Result<Existence, std::result::Result<Failure, LtiError>> {
    let eig = crate::eigen::eigenvalues(a).map_err(Err)?;
    let ub = range_basis(b);
    let uq = range_basis(q);
    let at = a.transpose();
    let mut found = Existence {
        unobservable_unstable: Vec::new(),
        near_circle: Vec::new(),
    };
    for &l in eig.iter() {
        // Modes on or outside the unit circle (with a small band for rounding) must be
        // controllable; those unobservable through Q (PBH on (A^T, Q)) must not be on it.
        if l.norm() >= 1.0 - UNIT_CIRCLE_BAND {
            if pbh_margin(a, &ub, l) < PBH_TOL {
                return Err(Ok(Failure::Stabilizable(l)));
            }
            if pbh_margin(&at, &uq, l) < PBH_TOL {
                if l.norm() <= 1.0 + UNIT_CIRCLE_BAND {
                    return Err(Ok(Failure::UnitCircle(l)));
                }
                found.unobservable_unstable.push(l);
            }
        }
        if (l.norm() - 1.0).abs() <= UNIT_CIRCLE_BAND_DIAGNOSIS && pbh_margin(&at, &uq, l) < PBH_TOL
        {
            found.near_circle.push(l);
        }
    }
    Ok(found)
}

fn sda(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let (mut ak, mut gk, mut hk) = (a.clone(), g.clone(), q.clone());
    const MAX_ITER: usize = 100;
    for _ in 0..MAX_ITER {
        let w = &eye + &gk * &hk;
        let lu = w.lu();
        let winv_a = lu.solve(&ak).ok_or(LtiError::Singular {
            what: "I + G H in the doubling iteration",
        })?;
        let winv_g = lu.solve(&gk).ok_or(LtiError::Singular {
            what: "I + G H in the doubling iteration",
        })?;
        let a_next = &ak * &winv_a;
        let g_next = &gk + &ak * winv_g * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &winv_a;
        let g_next = (&g_next + g_next.transpose()) * 0.5;
        let h_next = (&h_next + h_next.transpose()) * 0.5;
        let change = (&h_next - &hk).norm();
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if change <= 1e-15 * hk.norm().max(f64::MIN_POSITIVE) || ak.norm() <= 1e-300 {
            return Ok(hk);
        }
        if hk.iter().any(|v| !v.is_finite()) {
            break;
        }
    }
    Err(LtiError::NoConvergence {
        algorithm: "structured doubling (DARE)",
        iterations: MAX_ITER,
    })
}

fn gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let s = r + b.transpose() * x * b;
    s.lu()
        .solve(&(b.transpose() * x * a))
        .ok_or(LtiError::Singular {
            what: "R + B^T X B",
        })
}

fn dare_impl(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> std::result::Result<DareSolution, std::result::Result<Failure, LtiError>> {
    let n = a.nrows();
    let m = b.ncols();
    check_dims("A", a, n, n).map_err(Err)?;
    check_dims("B", b, n, m).map_err(Err)?;
    check_dims("Q", q, n, n).map_err(Err)?;
    check_dims("R", r, m, m).map_err(Err)?;
    check_symmetric_psd(q, "Q", false).map_err(Err)?;
    check_symmetric_psd(r, "R", true).map_err(Err)?;
    let existence = check_existence(a, b, q)?;
    let rinv_bt = r.clone().cholesky().expect("checked").solve(&b.transpose());
    let g = b * rinv_bt;
    let g = (&g + g.transpose()) * 0.5;
    let attempt = if existence.unobservable_unstable.is_empty() {
        solve_by_doubling(a, b, q, r, &g)
    } else {
        // SDA keeps H = 0 on a mode Q does not see (it converges to the solution that
        // leaves that mode alone, not to the stabilizing one): go by Newton from a
        // stabilizing gain instead.
        solve_by_newton(a, b, q, r, &g)
    };
    let attempt = match attempt {
        Err(Err(
            e @ (LtiError::ResidualTooLarge { .. }
            | LtiError::ClosedLoopUnstable { .. }
            | LtiError::NoConvergence { .. }),
        )) if existence.unobservable_unstable.is_empty() => {
            solve_by_newton(a, b, q, r, &g).map_err(|_| Err(e))
        }
        other => other,
    };
    match (attempt, existence.near_circle.first()) {
        // A failed solve with a mode Q does not see next to the unit circle: that mode is
        // the reason (its eigenvalue was computed a little off the circle).
        (Err(Err(_)), Some(&l)) => Err(Ok(Failure::UnitCircle(l))),
        (done, _) => done,
    }
}

/// The doubling solve and its check. First pass with the historical residual evaluation
/// (bit-identical results for every problem it settles); if its check fails, the SDA
/// solution is polished again and checked with the stable evaluation (an ill-conditioned
/// R + B^T X B made the explicit inverse misjudge both the Newton steps and the final check).
fn solve_by_doubling(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    g: &DMatrix<f64>,
) -> std::result::Result<DareSolution, std::result::Result<Failure, LtiError>> {
    let x_sda = sda(a, g, q).map_err(Err)?;
    match finish(
        a,
        b,
        q,
        r,
        x_sda.clone(),
        dare_residual_explicit_inverse,
        false,
    ) {
        Err(Err(LtiError::ResidualTooLarge { .. } | LtiError::ClosedLoopUnstable { .. })) => {
            finish(a, b, q, r, x_sda, dare_residual, true)
        }
        done => done,
    }
}

/// Newton-Kleinman (Hewer 1971) from a stabilizing gain: the gain of the DARE with
/// `Q + c I` (`c = ||Q||_F`, or `1 / ||B R^-1 B^T||_F` when `Q = 0`, the scale of `X`),
/// whose stabilizing solution the doubling iteration finds because every mode is weighted.
/// Each step solves `Ac^T X+ Ac - X+ + Q + K^T R K = 0` with `Ac = A - B K`; the iterates
/// decrease monotonically to the stabilizing solution, each gain stabilizing
/// (Lancaster and Rodman 1995, Thm. 13.1.1).
fn solve_by_newton(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    g: &DMatrix<f64>,
) -> std::result::Result<DareSolution, std::result::Result<Failure, LtiError>> {
    let n = a.nrows();
    let c = if q.norm() > 0.0 {
        q.norm()
    } else if g.norm() > 0.0 {
        1.0 / g.norm()
    } else {
        1.0
    };
    let q_aux = q + DMatrix::<f64>::identity(n, n) * c;
    let mut x = sda(a, g, &q_aux).map_err(Err)?;
    const MAX_STEPS: usize = 200;
    let mut converged = false;
    for _ in 0..MAX_STEPS {
        let k = gain(a, b, r, &x).map_err(Err)?;
        let ac = a - b * &k;
        let rhs = q + k.transpose() * r * &k;
        let xn = lyap_discrete(&ac.transpose(), &rhs).map_err(Err)?;
        let xn = (&xn + xn.transpose()) * 0.5;
        let change = (&xn - &x).norm();
        x = xn;
        if change <= 1e-15 * x.norm() || dare_residual(a, b, q, r, &x) <= 1e-15 {
            converged = true;
            break;
        }
    }
    if !converged && dare_residual(a, b, q, r, &x) > RESIDUAL_TOL {
        return Err(Err(LtiError::NoConvergence {
            algorithm: "Newton-Kleinman (DARE)",
            iterations: MAX_STEPS,
        }));
    }
    finish(a, b, q, r, x, dare_residual, true)
}

type Residual =
    fn(&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>) -> f64;

/// Newton-Kleinman polishing of `x`, the gain, the closed-loop check and the residual check,
/// all judged by `residual`; with `confirm_by_newton`, a residual above the tolerance is
/// accepted when one more Newton step changes `x` by at most [`NEWTON_CHANGE_TOL`].
fn finish(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    mut x: DMatrix<f64>,
    residual: Residual,
    confirm_by_newton: bool,
) -> std::result::Result<DareSolution, std::result::Result<Failure, LtiError>> {
    // Newton-Kleinman polishing: X+ solves Ac^T X+ Ac - X+ + Q + K^T R K = 0.
    for _ in 0..3 {
        if residual(a, b, q, r, &x) <= 1e-15 {
            break;
        }
        let k = gain(a, b, r, &x).map_err(Err)?;
        let ac = a - b * &k;
        let rhs = q + k.transpose() * r * &k;
        let Ok(xn) = lyap_discrete(&ac.transpose(), &rhs) else {
            break;
        };
        let xn = (&xn + xn.transpose()) * 0.5;
        if residual(a, b, q, r, &xn) < residual(a, b, q, r, &x) {
            x = xn;
        } else {
            break;
        }
    }
    let k = gain(a, b, r, &x).map_err(Err)?;
    let ac = a - b * &k;
    let poles: Vec<Complex<f64>> = crate::eigen::eigenvalues(&ac).map_err(Err)?;
    let rho = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
    if rho >= 1.0 {
        return Err(Err(LtiError::ClosedLoopUnstable {
            spectral_radius: rho,
        }));
    }
    let res = residual(a, b, q, r, &x);
    // A residual above the tolerance is accepted only when one more Newton-Kleinman step
    // confirms `x` to NEWTON_CHANGE_TOL (see `dare`): the residual of a strongly non-normal
    // closed loop is limited by the rounding of `x` itself.
    // Only the final judgement (by `dare_residual`) does so: the first pass's explicit
    // inverse overstates the residual, and its refusal sends the problem to re-polishing.
    let confirmed = || {
        confirm_by_newton && newton_change(a, b, q, r, &x).is_some_and(|c| c <= NEWTON_CHANGE_TOL)
    };
    if res.is_nan() || (res > RESIDUAL_TOL && !confirmed()) {
        return Err(Err(LtiError::ResidualTooLarge {
            algorithm: "DARE (structured doubling)",
            relative_residual: res,
            tolerance: RESIDUAL_TOL,
        }));
    }
    Ok(DareSolution {
        x,
        k,
        closed_loop_poles: poles,
        relative_residual: res,
    })
}

/// Largest relative change `||X+ - X||_F / ||X||_F` of one Newton-Kleinman step for which
/// a solution whose residual exceeds [`RESIDUAL_TOL`] is still accepted (see [`dare`]):
/// 100 times the largest seen for a correct `X` (8.9e-9, where the 60-digit solution
/// differed by 8.1e-9), while the solution of the problem with `1.01 Q` shows 1e-2 as a
/// solution for `Q` (its residual, 1.5e-10, could not tell).
pub const NEWTON_CHANGE_TOL: f64 = 1e-6;

/// The relative change `||X+ - X||_F / ||X||_F` of one Newton-Kleinman step from `x`
/// (`X+` solves `Ac^T X+ Ac - X+ + Q + K^T R K = 0`, `K` the gain of `x`, `Ac = A - B K`):
/// to first order the forward error of `x`. `None` if the gain or the Lyapunov solve fails.
fn newton_change(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> Option<f64> {
    let k = gain(a, b, r, x).ok()?;
    let ac = a - b * &k;
    let rhs = q + k.transpose() * r * &k;
    let xn = lyap_discrete(&ac.transpose(), &rhs).ok()?;
    let xn = (&xn + xn.transpose()) * 0.5;
    let change = (&xn - x).norm() / x.norm().max(f64::MIN_POSITIVE);
    change.is_finite().then_some(change)
}

/// Solves the control DARE `X = A^T X A - A^T X B (R + B^T X B)^-1 B^T X A + Q` for its
/// stabilizing solution.
///
/// Requirements (checked, with the error named): `Q` symmetric positive semi-definite,
/// `R` symmetric positive definite ([`LtiError::NotPositiveDefinite`]); every mode of `A`
/// with `|l| >= 1` controllable from `B` ([`LtiError::NotStabilizable`]) and no mode on
/// the unit circle unobservable through `Q` ([`LtiError::UnweightedUnitCircleMode`]):
/// exactly the conditions under which the stabilizing solution exists. A mode outside the
/// circle that `Q` does not weight (`Q = 0` with an unstable `A`, say) is allowed: the
/// stabilizing solution then moves it to its mirror image `1 / conj(l)`, as scipy's
/// `solve_discrete_are` does. The existence tests are invariant to the scale of `B`, `Q`
/// and `R` (PBH tests on orthonormal bases of their ranges).
///
/// The result is residual-checked to [`RESIDUAL_TOL`] ([`dare_residual`]), or, where the
/// residual cannot get there, confirmed by one more Newton-Kleinman step that changes `X`
/// by at most [`NEWTON_CHANGE_TOL`] relative (to first order `X`'s relative error). A
/// residual relative to the terms is not scale-free in floating point: at the solution
/// its derivative is `dX -> Ac^T dX Ac - dX` (`Ac = A - B K`), so with a strongly
/// non-normal closed loop even the correctly rounded `X` leaves a relative residual of
/// order `u ||Ac||^2 / ||A||^2`. A nearly uncontrollable unstable mode (`||Ac||_F = 5.3e3`
/// against `||A||_F = 1.24`) left 1e-11 to 5e-10 depending only on the scale of `Q` and
/// `R`, and the same problem was solved or refused by the scale; the Newton step judges
/// it the same way at every scale (changes 4e-10 to 9e-9). [`DareSolution::relative_residual`]
/// may then exceed [`RESIDUAL_TOL`].
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DareSolution> {
    dare_impl(a, b, q, r).map_err(|e| match e {
        Ok(Failure::Stabilizable(l)) => LtiError::NotStabilizable {
            eigenvalue_re: l.re,
            eigenvalue_im: l.im,
        },
        Ok(Failure::UnitCircle(l)) => LtiError::UnweightedUnitCircleMode {
            eigenvalue_re: l.re,
            eigenvalue_im: l.im,
        },
        Err(e) => e,
    })
}

/// Steady-state discrete Kalman filter for `x[k+1] = A x[k] + w[k]`, `y[k] = C x[k] + v[k]`,
/// `cov w = Q` (e.g. from [`crate::discretize::van_loan`]), `cov v = R`.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanSteadyState {
    /// A-priori (predicted) error covariance `P = A P A^T - A P C^T (C P C^T + R)^-1 C P A^T + Q`.
    pub p_prior: DMatrix<f64>,
    /// A-posteriori (filtered) covariance `(I - K C) P`.
    pub p_posterior: DMatrix<f64>,
    /// Measurement-update gain `K = P C^T (C P C^T + R)^-1`: `x+ = x- + K (y - C x-)`.
    pub gain: DMatrix<f64>,
    /// Predictor gain `L = A K` (one-step predictor `x-[k+1] = A x-[k] + L (y - C x-)`).
    pub predictor_gain: DMatrix<f64>,
    /// Relative residual of the underlying DARE (see [`DareSolution::relative_residual`]).
    pub relative_residual: f64,
}

/// Steady-state Kalman filter by the dual DARE (`A -> A^T`, `B -> C^T`).
///
/// Errors: [`LtiError::NotDetectable`] if a mode with `|l| >= 1` is unobservable from `C`;
/// [`LtiError::UnexcitedUnitCircleMode`] if a mode on the unit circle is not excited by
/// the process noise `Q` (then no stabilizing filter exists); positive-definiteness errors
/// as in [`dare`]. A mode outside the unit circle that `Q` does not excite is fine. The
/// tests do not depend on the scale of `C`, `Q` or `R` (see [`dare`]): no rescaling of a
/// tiny `Q` is needed.
pub fn kalman_discrete(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<KalmanSteadyState> {
    let at = a.transpose();
    let ct = c.transpose();
    let sol = dare_impl(&at, &ct, q, r).map_err(|e| match e {
        // Dual: (A^T, C^T) stabilizable <=> (A, C) detectable.
        Ok(Failure::Stabilizable(l)) => LtiError::NotDetectable {
            eigenvalue_re: l.re,
            eigenvalue_im: l.im,
        },
        Ok(Failure::UnitCircle(l)) => LtiError::UnexcitedUnitCircleMode {
            eigenvalue_re: l.re,
            eigenvalue_im: l.im,
        },
        Err(e) => e,
    })?;
    let p = sol.x;
    let s = c * &p * &ct + r;
    let gain = s
        .lu()
        .solve(&(c * &p))
        .ok_or(LtiError::Singular {
            what: "C P C^T + R",
        })?
        .transpose();
    let n = a.nrows();
    let pp = (DMatrix::<f64>::identity(n, n) - &gain * c) * &p;
    let pp = (&pp + pp.transpose()) * 0.5;
    Ok(KalmanSteadyState {
        predictor_gain: a * &gain,
        p_prior: p,
        p_posterior: pp,
        gain,
        relative_residual: sol.relative_residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Newton correction tells a wrong answer that the residual cannot: on the strongly
    /// non-normal problem of `dare`'s documentation (`||A - B K||_F = 5.3e3`), the solution
    /// for `1.01 Q` has a residual of 1.5e-10 as a solution for `Q` (the correct one's is
    /// 1e-11 to 5e-10 depending on the scale), but a Newton correction of 1e-2.
    #[test]
    fn newton_correction_refuses_the_solution_of_a_neighbouring_problem() {
        let a0 = DMatrix::from_vec(
            2,
            2,
            vec![
                -0.8774727621772478,
                0.9129766742079929,
                0.802227207321647,
                -0.36781629876355026,
            ],
        );
        let rad = crate::eigen::eigenvalues(&a0)
            .unwrap()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        let a = &a0 * (1.2147798223952864 / rad);
        let b = DMatrix::from_vec(2, 1, vec![0.6377047943253534, 0.9125094757239437]);
        let q = DMatrix::from_vec(
            2,
            2,
            vec![
                0.039145040688100256,
                -0.14301603252687953,
                -0.14301603252687953,
                0.7117861384589022,
            ],
        );
        let r = DMatrix::from_element(1, 1, 0.014936969738596217);
        let right = dare(&a, &b, &q, &r).unwrap();
        let wrong = dare(&a, &b, &(&q * 1.01), &r).unwrap();
        let change = |x: &DMatrix<f64>| newton_change(&a, &b, &q, &r, x).unwrap();
        assert!(
            change(&right.x) < NEWTON_CHANGE_TOL / 100.0,
            "{:e}",
            change(&right.x)
        );
        assert!(change(&wrong.x) > 1e-3, "{:e}", change(&wrong.x));
        assert!(dare_residual(&a, &b, &q, &r, &wrong.x) < 1e-9);
    }

    #[test]
    fn scalar_dare_closed_form() {
        // a = 2, b = 1, q = 1, r = 1: x = a^2 x - a^2 x^2/(1 + x) + 1
        // -> x^2 - 4x - 1 = 0 (after simplification), x = 2 + sqrt(5).
        let one = DMatrix::from_element(1, 1, 1.0);
        let a = DMatrix::from_element(1, 1, 2.0);
        let s = dare(&a, &one, &one, &one).unwrap();
        assert!((s.x[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-13);
        assert!(s.closed_loop_poles[0].norm() < 1.0);
    }

    #[test]
    fn unstabilizable_and_undetectable() {
        let a = DMatrix::from_row_slice(2, 2, &[1.2, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(matches!(
            dare(&a, &b, &q, &r),
            Err(LtiError::NotStabilizable { .. })
        ));
        // Kalman: unstable mode 1.2 not seen by C = [0 1].
        let c = DMatrix::from_row_slice(1, 2, &[0.0, 1.0]);
        assert!(matches!(
            kalman_discrete(&a, &c, &q, &r),
            Err(LtiError::NotDetectable { .. })
        ));
        // Mode on the unit circle with no process noise: no stabilizing filter.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.5]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let q = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        assert!(matches!(
            kalman_discrete(&a, &c, &q, &r),
            Err(LtiError::UnexcitedUnitCircleMode { .. })
        ));
        let bad_r = DMatrix::from_element(1, 1, 0.0);
        assert!(matches!(
            dare(&a, &b, &q, &bad_r),
            Err(LtiError::NotPositiveDefinite { what: "R", .. })
        ));
    }

    #[test]
    fn kalman_random_walk_closed_form() {
        // x+ = x + w (var q), y = x + v (var r): P^2 - q P - q r = 0.
        let (q, r) = (0.3, 2.0);
        let k = kalman_discrete(
            &DMatrix::from_element(1, 1, 1.0),
            &DMatrix::from_element(1, 1, 1.0),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, r),
        )
        .unwrap();
        let p = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        assert!((k.p_prior[(0, 0)] - p).abs() < 1e-14);
        assert!((k.gain[(0, 0)] - p / (p + r)).abs() < 1e-14);
    }

    /// A badly scaled but well-posed filter: a random walk of variance 1e6 per step seen by
    /// three nearly noise-free outputs, each with its own unit-variance AR(1) state. The
    /// common random walk makes `C P C^T + R` ill-conditioned (condition 3e6), and the
    /// explicit (cofactor) inverse of it put the residual of the accurate solution at
    /// ~1e-5: the solve used to fail its check. The gain is the one the Kalman covariance
    /// recursion converges to.
    #[test]
    fn kalman_with_an_ill_conditioned_innovation_covariance() {
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.9, 0.9, 0.9]));
        #[rustfmt::skip]
        let c = DMatrix::from_row_slice(3, 4, &[
            1.0, 1.0, 0.0, 0.0,
            1.0, 0.0, 1.0, 0.0,
            1.0, 0.0, 0.0, 1.0,
        ]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e6, 1.0, 1.0, 1.0]));
        let r = DMatrix::identity(3, 3) * 1e-12;
        let kf = kalman_discrete(&a, &c, &q, &r).unwrap();
        let (at, ct) = (a.transpose(), c.transpose());
        assert!(dare_residual(&at, &ct, &q, &r, &kf.p_prior) < 1e-15);
        assert!(dare_residual_explicit_inverse(&at, &ct, &q, &r, &kf.p_prior) > RESIDUAL_TOL);
        assert!(kf.relative_residual < 1e-15);
        // Covariance recursion from P = Q (Joseph form), to convergence.
        let eye = DMatrix::<f64>::identity(4, 4);
        let mut p = q.clone();
        let mut k = DMatrix::zeros(4, 3);
        for _ in 0..2000 {
            let s = &c * &p * &ct + &r;
            k = s.cholesky().unwrap().solve(&(&c * &p)).transpose();
            let ikc = &eye - &k * &c;
            p = &a * (&ikc * &p * ikc.transpose() + &k * &r * k.transpose()) * &at + &q;
        }
        let rel = (&kf.gain - &k).norm() / k.norm();
        assert!(rel < 1e-10, "{rel:e}");
        let closed = &a - &a * &kf.gain * &c;
        let rho = closed
            .complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        assert!(rho < 1.0);
    }
}
