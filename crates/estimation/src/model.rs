//! Filter models with textbook names (`F`, `Q`, `H`, `R`) and the double-integrator process
//! model of the main filter, thesis eqs. (7.9), (7.10), with the two rules for `q_a` (Sec.
//! 7.2.3 bound, Sec. 8.3.1 RMS).
//!
//! # `q_a`: a spectral density
//!
//! In (7.10) `Q = [[I Ts^3/3, I Ts^2/2], [I Ts^2/2, I Ts]] q_a` is the exact sampling of a
//! continuous white acceleration of spectral density `q_a`, so `q_a` has units m^2/s^3; the
//! text calls it "a factor that can be associated with the variance of the kinematic error
//! acceleration" and sets `q_a = |e_ddot|^2` (m^2/s^4). We treat `q_a` as the spectral
//! density (m^2/s^3) and convert an acceleration variance `sigma_a^2` into it with the
//! thesis's numeric convention `q_a = sigma_a^2 * 1 s` ([`QA_CORRELATION_TIME_S`]). With this
//! convention the Sec. 7.2.3 bound (a2 = a0 = 0.005) and the RMS rule of Sec. 8.3.1 give
//! nearly the same value on TC1-KP1 (3.6e-10 vs about 3e-10 m^2/s^3), as the thesis implies.

use nalgebra::{Matrix6, SVector, Vector3};

use crate::error::{EstimationError, Result, non_negative, positive};

/// A linear process model `x[k+1] = F x[k] + w[k]`, `cov w = Q`.
pub trait ProcessModel<const N: usize> {
    /// State transition `F` over one sample.
    fn f(&self) -> nalgebra::SMatrix<f64, N, N>;
    /// Process noise covariance `Q` over one sample.
    fn q(&self) -> nalgebra::SMatrix<f64, N, N>;
}

/// A scalar (possibly nonlinear) measurement `z = h(x) + v`, `var v = R`, linearized as
/// `H = dh/dx` (an EKF channel).
pub trait ScalarMeasurementModel<const N: usize> {
    /// Predicted measurement `h(x)`.
    fn h(&self, x: &SVector<f64, N>) -> f64;
    /// Jacobian row `H = dh/dx` at `x`.
    fn h_jacobian(&self, x: &SVector<f64, N>) -> SVector<f64, N>;
    /// Measurement variance `R` at `x`.
    fn r(&self, x: &SVector<f64, N>) -> f64;
}

/// The thesis's numeric convention for converting an acceleration variance (m^2/s^4) into the
/// spectral density `q_a` (m^2/s^3): multiply by 1 s.
pub const QA_CORRELATION_TIME_S: f64 = 1.0;

/// Three decoupled double integrators for the kinematic error `e` and its rate, state
/// `x = [e (m); e_dot (m/s)]`, eqs. (7.9)-(7.10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoubleIntegrator {
    sample_period_s: f64,
    qa_m2_per_s3: f64,
}

impl DoubleIntegrator {
    /// Sample period `Ts` (s, > 0) and acceleration spectral density `q_a` (m^2/s^3, >= 0).
    pub fn new(sample_period_s: f64, qa_m2_per_s3: f64) -> Result<Self> {
        positive("sample_period_s", sample_period_s)?;
        non_negative("qa_m2_per_s3", qa_m2_per_s3)?;
        Ok(Self {
            sample_period_s,
            qa_m2_per_s3,
        })
    }
    /// `Ts`, s.
    pub fn sample_period_s(&self) -> f64 {
        self.sample_period_s
    }
    /// `q_a`, m^2/s^3.
    pub fn qa_m2_per_s3(&self) -> f64 {
        self.qa_m2_per_s3
    }
    /// `Q` of (7.10) for any `q_a` (m^2/s^3).
    pub fn q_for(&self, qa_m2_per_s3: f64) -> Matrix6<f64> {
        let t = self.sample_period_s;
        let (a, b, c) = (t * t * t / 3.0, t * t / 2.0, t);
        let mut q = Matrix6::zeros();
        for i in 0..3 {
            q[(i, i)] = a * qa_m2_per_s3;
            q[(i, i + 3)] = b * qa_m2_per_s3;
            q[(i + 3, i)] = b * qa_m2_per_s3;
            q[(i + 3, i + 3)] = c * qa_m2_per_s3;
        }
        q
    }
}

impl ProcessModel<6> for DoubleIntegrator {
    /// `F = [[I, Ts I], [0, I]]`, (7.9).
    fn f(&self) -> Matrix6<f64> {
        let mut f = Matrix6::identity();
        for i in 0..3 {
            f[(i, i + 3)] = self.sample_period_s;
        }
        f
    }
    /// (7.10).
    fn q(&self) -> Matrix6<f64> {
        self.q_for(self.qa_m2_per_s3)
    }
}

/// How the main filter's `q_a` is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum QaRule {
    /// A given spectral density, m^2/s^3.
    Fixed(f64),
    /// The bound of Sec. 7.2.3, `|e_ddot| <= a2 |y_d_ddot| + a0 |y_d_dot|^2`, squared
    /// (thesis: a2 = a0 = 0.005 for its trajectories and kinematic errors).
    AccelerationBound {
        /// `a2` (dimensionless).
        a2: f64,
        /// `a0`, 1/m.
        a0: f64,
    },
    /// The RMS of the kinematic error acceleration along the run, squared (Sec. 8.3.1).
    KinematicErrorRms,
}

impl QaRule {
    /// The thesis's bound, a2 = a0 = 0.005 (Sec. 7.2.3).
    pub const THESIS_BOUND: QaRule = QaRule::AccelerationBound {
        a2: 0.005,
        a0: 0.005,
    };
}

/// `q_a` (m^2/s^3) from the bound of Sec. 7.2.3 for a desired acceleration `acc` (m/s^2) and
/// velocity `vel` (m/s): `(a2 |acc| + a0 |vel|^2)^2 * 1 s`.
pub fn qa_from_bound(acc: &Vector3<f64>, vel: &Vector3<f64>, a2: f64, a0: f64) -> Result<f64> {
    non_negative("a2", a2)?;
    non_negative("a0", a0)?;
    let b = a2 * acc.norm() + a0 * vel.norm_squared();
    if !b.is_finite() {
        return Err(EstimationError::OutOfRange {
            name: "trajectory acceleration/velocity",
            value: b,
            accepted: "finite",
        });
    }
    Ok(b * b * QA_CORRELATION_TIME_S)
}

/// `q_a` (m^2/s^3) from samples of the kinematic error acceleration (m/s^2, per axis): the
/// mean over axes of the mean square, times 1 s (Sec. 8.3.1 "the RMS value of the
/// acceleration of the kinematic error", per axis because the filter's axes are decoupled).
pub fn qa_from_rms(accelerations: &[Vector3<f64>]) -> Result<f64> {
    if accelerations.is_empty() {
        return Err(EstimationError::DimensionMismatch {
            what: "kinematic error acceleration samples (at least)",
            expected: 1,
            got: 0,
        });
    }
    let ms = accelerations.iter().map(|a| a.norm_squared()).sum::<f64>()
        / (3.0 * accelerations.len() as f64);
    if !ms.is_finite() {
        return Err(EstimationError::OutOfRange {
            name: "kinematic error acceleration",
            value: ms,
            accepted: "finite",
        });
    }
    Ok(ms * QA_CORRELATION_TIME_S)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    #[test]
    fn q_is_van_loan_of_white_acceleration() {
        // (7.10) is exact: compare with the Van Loan discretization of the continuous model.
        let di = DoubleIntegrator::new(0.02, 3e-10).unwrap();
        let mut a = DMatrix::zeros(6, 6);
        let mut qc = DMatrix::zeros(6, 6);
        for i in 0..3 {
            a[(i, i + 3)] = 1.0;
            qc[(i + 3, i + 3)] = 3e-10;
        }
        let vl = ultrapose_lti::van_loan(&a, &qc, 0.02).unwrap();
        let (f, q) = (di.f(), di.q());
        for i in 0..6 {
            for j in 0..6 {
                assert!((f[(i, j)] - vl.ad[(i, j)]).abs() < 1e-14);
                assert!((q[(i, j)] - vl.qd[(i, j)]).abs() < 1e-12 * 3e-10 + 1e-24);
            }
        }
    }

    #[test]
    fn thesis_bound_on_tc1() {
        // thesis Sec. 7.2.3 with TC1 (r = 0.2 m, f0 = 0.02 Hz): |y_dd| = r w^2, |y_d| = r w.
        let w = std::f64::consts::TAU * 0.02;
        let qa = qa_from_bound(
            &Vector3::new(0.2 * w * w, 0.0, 0.0),
            &Vector3::new(0.0, 0.2 * w, 0.0),
            0.005,
            0.005,
        )
        .unwrap();
        let b = 0.005 * 0.2 * w * w + 0.005 * (0.2 * w).powi(2);
        assert!((qa - b * b).abs() < 1e-24);
        assert!(qa_from_rms(&[]).is_err());
        assert!(DoubleIntegrator::new(0.0, 1.0).is_err());
        assert!(DoubleIntegrator::new(0.02, -1.0).is_err());
    }
}
