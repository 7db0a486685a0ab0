//! RST pole placement (Åström & Wittenmark, *Computer-Controlled Systems*, Ch. 5; the
//! "standard transfer function synthesis method" of thesis Sec. 3.2.3).
//!
//! For a plant `y = B/A u` the two-degree-of-freedom controller
//!
//! `R u = T r - S y`
//!
//! gives the closed loop `y = B T / (A R + B S) r`. The design solves the Diophantine
//! equation `A R + B S = Am Ao` for the minimal-degree solution (`deg S < deg A'`) with
//! optional fixed factors `R = Rf R'`, `S = Sf S'` (e.g. `Rf = z - 1` for an integrator), and
//! sets `T = t0 Ao` with `t0 = Am(1) / B(1)` (`Am(0)/B(0)` in continuous time) for unit DC
//! gain, so the reference response is `t0 B / Am`. The plant zeros are not cancelled (the
//! thesis's choice for the zero at `z = -1`).

use crate::error::{LtiError, Result};
use crate::poly::Poly;
use crate::tf::{TimeBase, TransferFunction};
use nalgebra::{DMatrix, DVector};

/// Specification of an RST design.
#[derive(Debug, Clone, PartialEq)]
pub struct RstSpec {
    /// Desired (model) closed-loop denominator `Am`.
    pub am: Poly,
    /// Observer polynomial `Ao` (closed-loop poles not seen from the reference).
    pub ao: Poly,
    /// Fixed factor of `R` (e.g. `z - 1`); `1` for none.
    pub r_fixed: Poly,
    /// Fixed factor of `S`; `1` for none.
    pub s_fixed: Poly,
}

impl RstSpec {
    /// A specification without fixed factors.
    pub fn new(am: Poly, ao: Poly) -> Self {
        RstSpec {
            am,
            ao,
            r_fixed: Poly::constant(1.0),
            s_fixed: Poly::constant(1.0),
        }
    }

    /// Requires `R` to contain the factor `f`.
    pub fn with_r_factor(mut self, f: Poly) -> Self {
        self.r_fixed = f;
        self
    }

    /// Requires `S` to contain the factor `f`.
    pub fn with_s_factor(mut self, f: Poly) -> Self {
        self.s_fixed = f;
        self
    }
}

/// The RST controller `R u = T r - S y`, with `R` monic.
#[derive(Debug, Clone, PartialEq)]
pub struct RstController {
    /// `R` (monic), includes the fixed factor.
    pub r: Poly,
    /// `S`, includes the fixed factor.
    pub s: Poly,
    /// `T = t0 Ao`.
    pub t: Poly,
    /// Time base of the controller (that of the plant).
    pub timebase: TimeBase,
}

impl RstController {
    /// Feedback part `S/R` (from the measured output, sign: `u = -S/R y`).
    pub fn feedback_tf(&self) -> Result<TransferFunction> {
        TransferFunction::new(self.s.clone(), self.r.clone(), self.timebase)
    }

    /// Feedforward part `T/R` (from the reference).
    pub fn feedforward_tf(&self) -> Result<TransferFunction> {
        TransferFunction::new(self.t.clone(), self.r.clone(), self.timebase)
    }

    /// Closed-loop characteristic polynomial `A R + B S` for the plant `B/A`.
    pub fn characteristic(&self, plant: &TransferFunction) -> Result<Poly> {
        self.timebase.check_same(&plant.timebase())?;
        Ok(&(plant.den() * &self.r) + &(plant.num() * &self.s))
    }

    /// Reference-to-output closed loop `B T / (A R + B S)`.
    pub fn closed_loop(&self, plant: &TransferFunction) -> Result<TransferFunction> {
        let den = self.characteristic(plant)?;
        TransferFunction::new(plant.num() * &self.t, den, self.timebase)
    }

    /// Sensitivity `A R / (A R + B S)` (output disturbance to output).
    pub fn sensitivity(&self, plant: &TransferFunction) -> Result<TransferFunction> {
        let den = self.characteristic(plant)?;
        TransferFunction::new(plant.den() * &self.r, den, self.timebase)
    }

    /// Complementary sensitivity `B S / (A R + B S)` (measurement to output).
    pub fn complementary_sensitivity(&self, plant: &TransferFunction) -> Result<TransferFunction> {
        let den = self.characteristic(plant)?;
        TransferFunction::new(plant.num() * &self.s, den, self.timebase)
    }

    /// Loop transfer function `B S / (A R)`.
    pub fn loop_tf(&self, plant: &TransferFunction) -> Result<TransferFunction> {
        self.timebase.check_same(&plant.timebase())?;
        TransferFunction::new(plant.num() * &self.s, plant.den() * &self.r, self.timebase)
    }
}

/// Solves `A X + B Y = C` for the minimal-degree solution with `deg Y = deg A - 1` and
/// `deg X = deg C - deg A`. Returns `(X, Y)`.
///
/// The unknowns are the `deg C + 1` coefficients of `X` and `Y`; the equations are those of
/// the powers `0..=deg C`. Every term of `B Y` must fit in them, so the formulation needs
/// `deg C >= deg B + deg A - 1` (and `deg C >= deg A`, `deg A >= 1`); otherwise the system
/// would silently drop the high powers of `B Y` and the "solution" would not satisfy the
/// equation, so it is refused with [`LtiError::ClosedLoopDegree`] (`required` is the smallest
/// admissible `deg C`). `deg B > deg A` gives [`LtiError::Improper`].
///
/// The Sylvester (resultant-like) matrix is square; its reciprocal condition number (after
/// scaling `A`, `B`, `C` to unit coefficient norm) below `1e-12` is reported as
/// [`LtiError::NotCoprime`] since then `A` and `B` share a root (to working precision).
///
/// The solution is checked by its residual: `|A X + B Y - C|_inf` relative to
/// `|A|_inf |X|_inf + |B|_inf |Y|_inf + |C|_inf` (coefficient norms) must be at most
/// [`DIOPHANTINE_RESIDUAL_TOL`], else [`LtiError::ResidualTooLarge`]. A backward-stable solve
/// gives about `1e-16` whatever the conditioning, so a larger residual means the solve failed.
pub fn solve_diophantine(a: &Poly, b: &Poly, c: &Poly) -> Result<(Poly, Poly)> {
    if a.is_zero() {
        return Err(LtiError::ZeroPolynomial { what: "A" });
    }
    if b.is_zero() {
        return Err(LtiError::ZeroPolynomial { what: "B" });
    }
    let na = a.degree();
    let nb = b.degree();
    let nc = c.degree();
    if nb > na {
        return Err(LtiError::Improper {
            num_degree: nb,
            den_degree: na,
        });
    }
    // deg(B Y) = nb + na - 1 must not exceed deg C (see the doc comment).
    let required = na.max(1).max((nb + na).saturating_sub(1));
    if nc < required || na == 0 {
        return Err(LtiError::ClosedLoopDegree {
            required,
            found: nc,
        });
    }
    let nx = nc - na; // deg X
    let ny = na - 1; // deg Y
    let (sa, sb, sc) = (
        a.norm_inf(),
        b.norm_inf(),
        c.norm_inf().max(f64::MIN_POSITIVE),
    );
    let an = a.scale(1.0 / sa);
    let bn = b.scale(1.0 / sb);
    let cn = c.scale(1.0 / sc);
    let neq = nc + 1;
    let mut m = DMatrix::<f64>::zeros(neq, neq);
    for i in 0..=nx {
        for k in 0..=na {
            m[(i + k, i)] = an.coeff(k);
        }
    }
    for j in 0..=ny {
        for k in 0..=nb {
            // j + k <= ny + nb <= nc < neq by the degree check above.
            m[(j + k, nx + 1 + j)] = bn.coeff(k);
        }
    }
    let sv = m.clone().singular_values();
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
    let rcond = if smax > 0.0 { smin / smax } else { 0.0 };
    if rcond < 1e-12 {
        return Err(LtiError::NotCoprime { rcond });
    }
    let rhs = DVector::from_iterator(neq, (0..neq).map(|k| cn.coeff(k)));
    let lu = m.clone().lu();
    let mut sol = lu.solve(&rhs).ok_or(LtiError::NotCoprime { rcond })?;
    // One step of iterative refinement.
    let r = &rhs - &m * &sol;
    if let Some(d) = lu.solve(&r) {
        sol += d;
    }
    let x = Poly::from_ascending(&sol.as_slice()[..=nx]).scale(sc / sa);
    let y = Poly::from_ascending(&sol.as_slice()[nx + 1..]).scale(sc / sb);
    if !(x.is_finite() && y.is_finite()) {
        return Err(LtiError::NonFinite {
            what: "Diophantine solution",
        });
    }
    let residual = (&(&(a * &x) + &(b * &y)) - c).norm_inf();
    let scale = a.norm_inf() * x.norm_inf() + b.norm_inf() * y.norm_inf() + c.norm_inf();
    let relative_residual = if scale > 0.0 { residual / scale } else { 0.0 };
    if relative_residual.is_nan() || relative_residual > DIOPHANTINE_RESIDUAL_TOL {
        return Err(LtiError::ResidualTooLarge {
            algorithm: "Diophantine equation A X + B Y = C",
            relative_residual,
            tolerance: DIOPHANTINE_RESIDUAL_TOL,
        });
    }
    Ok((x, y))
}

/// Largest accepted relative residual of [`solve_diophantine`] (see there).
pub const DIOPHANTINE_RESIDUAL_TOL: f64 = 1e-10;

/// Zeroes coefficients below `1e-13` of the largest one: rounding noise of the linear solve
/// where the exact coefficient vanishes (e.g. the constant term of `S` when `z` divides both
/// `A` and `Am Ao`).
fn clean(p: &Poly) -> Poly {
    let m = p.norm_inf();
    Poly::from_ascending(
        &p.ascending()
            .iter()
            .map(|&c| if c.abs() < 1e-13 * m { 0.0 } else { c })
            .collect::<Vec<_>>(),
    )
}

/// RST pole placement for the plant `B/A` (numerator/denominator of `plant`).
///
/// With `A' = A Rf`, `B' = B Sf` and `Acl = Am Ao`, solves `A' R' + B' S' = Acl`
/// ([`solve_diophantine`]), forms `R = Rf R'`, `S = Sf S'`, `T = t0 Ao`, and scales all three
/// so that `R` is monic. Coefficients below `1e-13` of the largest in `R` or `S` are rounding
/// noise and set to zero.
///
/// The controller is causal (`deg S <= deg R`, `deg T <= deg R`) by two degree conditions:
///
/// - `deg Acl >= 2 deg A' - 1 + deg Sf - deg Rf` (then `deg S <= deg R`), else
///   [`LtiError::ClosedLoopDegree`];
/// - `deg Am >= deg A` (`deg R = deg Am + deg Ao - deg A` and `deg T = deg Ao`), else
///   [`LtiError::ModelDegree`].
///
/// (The thesis designs of `ultrapose-control` have `deg Am = deg A = 3` in both loops. The
/// compensated forward filter `R2f'`, improper on purpose, is formed afterwards from `T`, not
/// by this function.) A plant zero at the DC point (to working precision, see
/// [`Poly::vanishes_at`]) gives [`LtiError::ZeroDcGain`].
pub fn rst_place(plant: &TransferFunction, spec: &RstSpec) -> Result<RstController> {
    let tb = plant.timebase();
    let a1 = plant.den() * &spec.r_fixed;
    let b1 = plant.num() * &spec.s_fixed;
    let acl = &spec.am * &spec.ao;
    let na = a1.degree();
    let required = (2 * na + spec.s_fixed.degree()).saturating_sub(1 + spec.r_fixed.degree());
    if acl.degree() < required || acl.degree() < na {
        return Err(LtiError::ClosedLoopDegree {
            required: required.max(na),
            found: acl.degree(),
        });
    }
    if spec.am.degree() < plant.den().degree() {
        return Err(LtiError::ModelDegree {
            required: plant.den().degree(),
            found: spec.am.degree(),
        });
    }
    let (rp, sp) = solve_diophantine(&a1, &b1, &acl)?;
    let r = clean(&(&spec.r_fixed * &rp));
    let s = clean(&(&spec.s_fixed * &sp));
    let x0 = tb.dc_point();
    let bdc = plant.num().eval(x0);
    if plant.num().vanishes_at(x0) {
        return Err(LtiError::ZeroDcGain);
    }
    let t0 = spec.am.eval(x0) / bdc;
    let t = spec.ao.scale(t0);
    let lead = r.leading();
    Ok(RstController {
        r: r.scale(1.0 / lead),
        s: s.scale(1.0 / lead),
        t: t.scale(1.0 / lead),
        timebase: tb,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diophantine_simple() {
        // (z - 0.5) X + 1 Y = (z - 0.1)(z - 0.2) with deg Y = 0, deg X = 1.
        let a = Poly::from_roots(&[0.5]);
        let b = Poly::constant(1.0);
        let c = Poly::from_roots(&[0.1, 0.2]);
        let (x, y) = solve_diophantine(&a, &b, &c).unwrap();
        let back = &(&a * &x) + &(&b * &y);
        assert!(back.approx_eq(&c, 1e-15));
    }

    #[test]
    fn diophantine_refuses_degrees_that_drop_terms_of_b_y() {
        // Reviewer's example: deg A = deg B = 2, deg C = 2 < deg B + deg A - 1 = 3. Before the
        // check, the z^3 term of B Y was dropped and A X + B Y = 2.667 z^3 + C was returned.
        let a = Poly::from_roots(&[0.5, 0.6]);
        let b = Poly::from_roots(&[-0.3, 0.2]);
        let c = Poly::from_roots(&[0.1, 0.2]);
        assert_eq!(
            solve_diophantine(&a, &b, &c),
            Err(LtiError::ClosedLoopDegree {
                required: 3,
                found: 2
            })
        );
        // Strictly proper B: deg A = 3, deg B = 2 needs deg C >= 4 (deg C = 3 dropped z^4).
        let a = Poly::from_roots(&[0.5, 0.6, 0.7]);
        let b = Poly::from_roots(&[-0.3, 0.2]);
        let c3 = Poly::from_roots(&[0.1, 0.2, 0.3]);
        assert_eq!(
            solve_diophantine(&a, &b, &c3),
            Err(LtiError::ClosedLoopDegree {
                required: 4,
                found: 3
            })
        );
        // At the minimum degree the solution is exact.
        for c in [
            Poly::from_roots(&[0.1, 0.2, 0.3, 0.4]),
            Poly::from_roots(&[0.1, 0.2, 0.3, 0.4, -0.5, 0.0]),
        ] {
            let (x, y) = solve_diophantine(&a, &b, &c).unwrap();
            assert!(y.degree() <= 2 && x.degree() == c.degree() - 3);
            let back = &(&a * &x) + &(&b * &y);
            assert!(back.approx_eq(&c, 1e-14), "{back} vs {c}");
        }
    }

    #[test]
    fn diophantine_solution_passes_its_residual_check_when_nearly_singular() {
        // A and B nearly share the root 0.5 (rcond above the NotCoprime threshold): the
        // solution is large but still satisfies the equation to the residual tolerance.
        let a = Poly::from_roots(&[0.5, 0.9]);
        let b = Poly::from_roots(&[0.5 + 1e-6]);
        let c = Poly::from_roots(&[0.1, 0.2, 0.3]);
        let (x, y) = solve_diophantine(&a, &b, &c).unwrap();
        let back = &(&a * &x) + &(&b * &y);
        let scale = a.norm_inf() * x.norm_inf() + b.norm_inf() * y.norm_inf() + c.norm_inf();
        assert!((&back - &c).norm_inf() <= DIOPHANTINE_RESIDUAL_TOL * scale);
    }

    #[test]
    fn common_factor_rejected() {
        let a = Poly::from_roots(&[0.5, 1.0]);
        let b = Poly::from_roots(&[0.5]);
        let c = Poly::from_roots(&[0.1, 0.2, 0.3]);
        assert!(matches!(
            solve_diophantine(&a, &b, &c),
            Err(LtiError::NotCoprime { .. })
        ));
    }

    #[test]
    fn model_of_lower_degree_than_the_plant_is_refused() {
        // Reviewer's example: the thesis plant H(z) = (Ts^2/2)(z + 1)/(z (z - 1)^2), Am = z - 0.5,
        // Ao = (z - 0.1)^4 satisfies the closed-loop degree condition but gave deg T = 4 >
        // deg R = 2.
        let ts: f64 = 0.02;
        let h = ts * ts / 2.0;
        let plant = TransferFunction::discrete(&[h, h], &[1.0, -2.0, 1.0, 0.0], ts).unwrap();
        let spec = RstSpec::new(Poly::from_roots(&[0.5]), Poly::from_roots(&[0.1; 4]));
        assert_eq!(
            rst_place(&plant, &spec),
            Err(LtiError::ModelDegree {
                required: 3,
                found: 1
            })
        );
        // Am of the plant's degree: causal, deg T = deg Ao = 2 = deg R.
        let spec = RstSpec::new(
            Poly::from_roots(&[0.0, 0.5, 0.5]),
            Poly::from_roots(&[0.1; 2]),
        );
        let c = rst_place(&plant, &spec).unwrap();
        assert!(c.t.degree() <= c.r.degree() && c.s.degree() <= c.r.degree());
    }

    #[test]
    fn integrator_in_r() {
        // Plant 1/(z - 0.8); R contains (z - 1).
        let plant = TransferFunction::discrete(&[1.0], &[1.0, -0.8], 0.1).unwrap();
        let spec = RstSpec::new(Poly::from_roots(&[0.5]), Poly::from_roots(&[0.2]))
            .with_r_factor(Poly::from_roots(&[1.0]));
        let c = rst_place(&plant, &spec).unwrap();
        assert!((c.r.eval(1.0)).abs() < 1e-14);
        let cl = c.closed_loop(&plant).unwrap();
        assert!((cl.dc_gain().unwrap() - 1.0).abs() < 1e-13);
        assert!(
            c.characteristic(&plant)
                .unwrap()
                .approx_eq(&(&spec.am * &spec.ao), 1e-14)
        );
    }
}
