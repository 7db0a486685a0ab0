//! Continuous-to-discrete conversion: zero-order hold, Tustin, and Van Loan's method for
//! sampled continuous white noise.

use crate::error::{LtiError, Result, check_dims};
use crate::expm::expm;
use crate::poly::Poly;
use crate::ss::StateSpace;
use crate::tf::TransferFunction;
use crate::timebase::TimeBase;
use nalgebra::DMatrix;

/// Discretization method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Method {
    /// Zero-order hold on the input: exact at the sampling instants for piecewise-constant
    /// inputs. `Ad = exp(A Ts)`, `Bd = int_0^Ts exp(A t) dt B`, from one exponential of the
    /// block matrix `[[A, B], [0, 0]] Ts`.
    ZeroOrderHold,
    /// Bilinear (Tustin) map `s = (2/Ts)(z - 1)/(z + 1)`, no prewarping.
    Tustin,
}

fn require_continuous(tb: TimeBase, operation: &'static str) -> Result<()> {
    if tb.is_continuous() {
        Ok(())
    } else {
        Err(LtiError::WrongTimebase {
            operation,
            expected: "continuous",
            found: tb,
        })
    }
}

/// Discretizes a continuous state-space model with sample period `sample_period_s` (s).
///
/// Tustin uses the same realization as scipy's `cont2discrete(method="bilinear")`:
/// `M = (I - A Ts/2)^-1`, `Ad = M (I + A Ts/2)`, `Bd = M B Ts`, `Cd = C M`,
/// `Dd = D + C M B Ts/2`.
pub fn c2d_ss(sys: &StateSpace, sample_period_s: f64, method: Method) -> Result<StateSpace> {
    require_continuous(sys.timebase, "c2d")?;
    let tb = TimeBase::discrete(sample_period_s)?;
    let ts = sample_period_s;
    let n = sys.nstates();
    let m = sys.ninputs();
    match method {
        Method::ZeroOrderHold => {
            let mut blk = DMatrix::zeros(n + m, n + m);
            blk.view_mut((0, 0), (n, n)).copy_from(&(&sys.a * ts));
            blk.view_mut((0, n), (n, m)).copy_from(&(&sys.b * ts));
            let e = expm(&blk)?;
            StateSpace::new(
                e.view((0, 0), (n, n)).into_owned(),
                e.view((0, n), (n, m)).into_owned(),
                sys.c.clone(),
                sys.d.clone(),
                tb,
            )
        }
        Method::Tustin => {
            let eye = DMatrix::<f64>::identity(n, n);
            let ima = &eye - &sys.a * (ts / 2.0);
            let lu = ima.lu();
            let minv = lu.try_inverse().ok_or(LtiError::Singular {
                what: "I - A Ts/2 (a pole at s = 2/Ts)",
            })?;
            let ad = &minv * (&eye + &sys.a * (ts / 2.0));
            let bd = &minv * &sys.b * ts;
            let cd = &sys.c * &minv;
            let dd = &sys.d + &sys.c * &minv * &sys.b * (ts / 2.0);
            StateSpace::new(ad, bd, cd, dd, tb)
        }
    }
}

/// Discretizes a continuous transfer function.
///
/// ZOH goes through the controllable canonical realization ([`StateSpace::from_tf`]) and
/// back ([`StateSpace::to_tf`]); the result's denominator is `prod (z - exp(p_i Ts))`.
/// Tustin substitutes `s = (2/Ts)(z-1)/(z+1)` exactly in the coefficients (improper inputs
/// are allowed for Tustin).
pub fn c2d_tf(
    tf: &TransferFunction,
    sample_period_s: f64,
    method: Method,
) -> Result<TransferFunction> {
    require_continuous(tf.timebase(), "c2d")?;
    let tb = TimeBase::discrete(sample_period_s)?;
    match method {
        Method::ZeroOrderHold => StateSpace::from_tf(tf)?
            .c2d(sample_period_s, method)?
            .to_tf(),
        Method::Tustin => {
            let n = tf.num().degree().max(tf.den().degree());
            let s_num = Poly::from_descending(&[2.0 / sample_period_s, -2.0 / sample_period_s]);
            let s_den = Poly::from_descending(&[1.0, 1.0]);
            let num = tf.num().compose_rational(&s_num, &s_den, n);
            let den = tf.den().compose_rational(&s_num, &s_den, n);
            Ok(TransferFunction::new(num, den, tb)?.normalized())
        }
    }
}

/// Result of [`van_loan`]: the discrete transition matrix and process noise covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteNoise {
    /// `Ad = exp(A Ts)`.
    pub ad: DMatrix<f64>,
    /// `Qd = int_0^Ts exp(A t) Qc exp(A^T t) dt`, symmetrized.
    pub qd: DMatrix<f64>,
}

/// Van Loan's method (1978): discretizes `x' = A x + w` with continuous white noise `w` of
/// spectral density `qc` (units: state unit^2 per second; for `x' = A x + G v` pass
/// `G Qv G^T`) over a sample period `sample_period_s`.
///
/// Forms `M = [[-A, Qc], [0, A^T]] Ts`, `exp(M) = [[., F12], [0, F22]]`; then
/// `Ad = F22^T` and `Qd = Ad F12`. `Qd` is returned symmetrized (`(Qd + Qd^T)/2`) to remove
/// rounding asymmetry.
pub fn van_loan(
    a: &DMatrix<f64>,
    qc: &DMatrix<f64>,
    sample_period_s: f64,
) -> Result<DiscreteNoise> {
    TimeBase::discrete(sample_period_s)?;
    let n = a.nrows();
    check_dims("A", a, n, n)?;
    check_dims("Qc", qc, n, n)?;
    let ts = sample_period_s;
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&(-a * ts));
    m.view_mut((0, n), (n, n)).copy_from(&(qc * ts));
    m.view_mut((n, n), (n, n)).copy_from(&(a.transpose() * ts));
    let e = expm(&m)?;
    let ad = e.view((n, n), (n, n)).transpose();
    let qd = &ad * e.view((0, n), (n, n));
    let qd = (&qd + qd.transpose()) * 0.5;
    Ok(DiscreteNoise { ad, qd })
}

/// The discretization methods of the models (here, not in their modules, so that `ss` and
/// `tf` do not import this module, which builds on them).
impl StateSpace {
    /// Discretizes this (continuous) model, see [`crate::discretize`].
    pub fn c2d(&self, sample_period_s: f64, method: Method) -> Result<Self> {
        c2d_ss(self, sample_period_s, method)
    }
}

impl TransferFunction {
    /// Discretizes with the given method; see [`crate::discretize`].
    pub fn c2d(&self, sample_period_s: f64, method: Method) -> Result<Self> {
        c2d_tf(self, sample_period_s, method)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_of_first_order() {
        // a/(s+a) -> (1 - e^{-a T}) / (z - e^{-a T}).
        let (a, t) = (3.0, 0.1);
        let g = TransferFunction::continuous(&[a], &[1.0, a]).unwrap();
        let d = g.c2d(t, Method::ZeroOrderHold).unwrap();
        let p = (-a * t).exp();
        assert!(d.den().approx_eq(&Poly::from_descending(&[1.0, -p]), 1e-15));
        assert!(d.num().approx_eq(&Poly::from_descending(&[1.0 - p]), 1e-15));
    }

    #[test]
    fn tustin_tf_matches_ss() {
        let g = TransferFunction::continuous(&[1.0, 2.0], &[1.0, 0.4, 4.0]).unwrap();
        let t = 0.05;
        let d1 = g.c2d(t, Method::Tustin).unwrap();
        let d2 = StateSpace::from_tf(&g)
            .unwrap()
            .c2d(t, Method::Tustin)
            .unwrap()
            .to_tf()
            .unwrap();
        assert!(d1.den().approx_eq(d2.den(), 1e-12));
        assert!(d1.num().approx_eq(d2.num(), 1e-12));
        // Tustin maps DC to DC exactly.
        assert!((d1.dc_gain().unwrap() - 0.5).abs() < 1e-13);
    }

    #[test]
    fn van_loan_scalar() {
        // x' = -a x + w, E[w w] = q delta: Qd = q (1 - e^{-2 a T}) / (2 a).
        let (a, q, t) = (0.7, 2.5, 0.3);
        let r = van_loan(
            &DMatrix::from_element(1, 1, -a),
            &DMatrix::from_element(1, 1, q),
            t,
        )
        .unwrap();
        let expect = q * (1.0 - (-2.0 * a * t).exp()) / (2.0 * a);
        let err = (r.qd[(0, 0)] - expect).abs() / expect;
        assert!(err < 1e-15, "{err:e}");
        assert!((r.ad[(0, 0)] - (-a * t).exp()).abs() < 1e-15);
    }

    #[test]
    fn van_loan_double_integrator() {
        // x = (pos, vel), vel' = w: Qd = q [[T^3/3, T^2/2], [T^2/2, T]].
        let (q, t) = (0.2, 0.02);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let qc = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, q]);
        let r = van_loan(&a, &qc, t).unwrap();
        let e = DMatrix::from_row_slice(
            2,
            2,
            &[q * t.powi(3) / 3.0, q * t * t / 2.0, q * t * t / 2.0, q * t],
        );
        assert!((&r.qd - &e).norm() < 1e-15 * e.norm() * 10.0);
    }
}
