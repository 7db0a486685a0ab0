//! The crate's single error type.

use crate::timebase::TimeBase;
use nalgebra::DMatrix;

/// Everything that can go wrong in `ultrapose-lti`.
///
/// Variants carry the values that explain the failure so that callers (and ultimately a
/// user at the command line) can see *why* a computation was refused.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LtiError {
    /// Two systems with different time bases were combined (python-control semantics).
    #[error("cannot combine a {left} system with a {right} system")]
    TimebaseMismatch {
        /// Time base of the left operand.
        left: TimeBase,
        /// Time base of the right operand.
        right: TimeBase,
    },
    /// An operation needs a specific time base.
    #[error("{operation} needs a {expected} system, got a {found} one")]
    WrongTimebase {
        /// What was attempted.
        operation: &'static str,
        /// `"continuous"` or `"discrete"`.
        expected: &'static str,
        /// The time base of the argument.
        found: TimeBase,
    },
    /// A sample period must be finite and strictly positive.
    #[error("sample period must be finite and > 0 s, got {sample_period_s} s")]
    InvalidSamplePeriod {
        /// The rejected value in seconds.
        sample_period_s: f64,
    },
    /// A transfer function denominator (or a divisor polynomial) is identically zero.
    #[error("denominator polynomial is identically zero")]
    ZeroDenominator,
    /// A non-finite number (NaN or infinity) was passed in.
    #[error("{what} contains a non-finite value")]
    NonFinite {
        /// Which argument.
        what: &'static str,
    },
    /// The operation needs a proper transfer function (numerator degree <= denominator degree).
    #[error(
        "transfer function is improper: numerator degree {num_degree} > denominator degree {den_degree}"
    )]
    Improper {
        /// Degree of the numerator.
        num_degree: usize,
        /// Degree of the denominator.
        den_degree: usize,
    },
    /// Matrix dimensions do not fit together.
    #[error("{what}: expected a {expected_rows}x{expected_cols} matrix, got {rows}x{cols}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Required rows.
        expected_rows: usize,
        /// Required columns.
        expected_cols: usize,
        /// Actual rows.
        rows: usize,
        /// Actual columns.
        cols: usize,
    },
    /// A single-input single-output system was required.
    #[error("operation needs a SISO system, got {inputs} inputs and {outputs} outputs")]
    NotSiso {
        /// Number of inputs.
        inputs: usize,
        /// Number of outputs.
        outputs: usize,
    },
    /// The DC gain is infinite (a pole at s = 0 or z = 1 that is not cancelled).
    #[error("DC gain is infinite (uncancelled pole at the DC point)")]
    InfiniteDcGain,
    /// A matrix that must be inverted is singular (to working precision).
    #[error("{what} is singular to working precision")]
    Singular {
        /// Which matrix.
        what: &'static str,
    },
    /// The Lyapunov/Sylvester operator is singular: two eigenvalues satisfy
    /// `l_i + conj(l_j) = 0` (continuous) or `l_i conj(l_j) = 1` (discrete).
    #[error(
        "Lyapunov equation has no unique solution: eigenvalues {lambda_i_re}{lambda_i_im:+}i and {lambda_j_re}{lambda_j_im:+}i are in a forbidden pair"
    )]
    SingularLyapunov {
        /// Real part of the first eigenvalue.
        lambda_i_re: f64,
        /// Imaginary part of the first eigenvalue.
        lambda_i_im: f64,
        /// Real part of the second eigenvalue.
        lambda_j_re: f64,
        /// Imaginary part of the second eigenvalue.
        lambda_j_im: f64,
    },
    /// A system that must be asymptotically stable is not. `margin` is the spectral abscissa
    /// (continuous, must be < 0) or spectral radius (discrete, must be < 1).
    #[error("system is not asymptotically stable ({timebase}: worst eigenvalue measure {margin})")]
    NotStable {
        /// The time base that defines stability.
        timebase: TimeBase,
        /// Spectral abscissa (continuous) or spectral radius (discrete).
        margin: f64,
    },
    /// A computed feedback leaves the closed loop unstable (spectral radius >= 1); this
    /// means the Riccati iteration found a non-stabilizing solution.
    #[error("closed loop is not stable: spectral radius {spectral_radius}")]
    ClosedLoopUnstable {
        /// Spectral radius of the closed-loop matrix.
        spectral_radius: f64,
    },
    /// A plant has a zero at the DC point, so no feedforward gives unit DC gain.
    #[error("plant numerator vanishes at the DC point; unit DC gain is impossible")]
    ZeroDcGain,
    /// `(A, B)` is not stabilizable: an eigenvalue outside the stability region is uncontrollable.
    #[error("(A, B) is not stabilizable: mode {eigenvalue_re}{eigenvalue_im:+}i is uncontrollable")]
    NotStabilizable {
        /// Real part of the offending eigenvalue.
        eigenvalue_re: f64,
        /// Imaginary part of the offending eigenvalue.
        eigenvalue_im: f64,
    },
    /// `(A, C)` is not detectable: an eigenvalue outside the stability region is unobservable.
    #[error("(A, C) is not detectable: mode {eigenvalue_re}{eigenvalue_im:+}i is unobservable")]
    NotDetectable {
        /// Real part of the offending eigenvalue.
        eigenvalue_re: f64,
        /// Imaginary part of the offending eigenvalue.
        eigenvalue_im: f64,
    },
    /// DARE: a mode of `A` on the unit circle is not weighted by `Q` (unobservable through
    /// it), so no feedback both stabilizes it and is optimal: no stabilizing solution exists.
    #[error(
        "the Riccati equation has no stabilizing solution: mode {eigenvalue_re}{eigenvalue_im:+}i of A is on the unit circle and not weighted by Q"
    )]
    UnweightedUnitCircleMode {
        /// Real part of the offending eigenvalue.
        eigenvalue_re: f64,
        /// Imaginary part of the offending eigenvalue.
        eigenvalue_im: f64,
    },
    /// Kalman filter: a mode of `A` on the unit circle is not excited by the process noise
    /// `Q`, so no steady-state filter is stable.
    #[error(
        "no stable steady-state Kalman filter exists: mode {eigenvalue_re}{eigenvalue_im:+}i of A is on the unit circle and not excited by the process noise Q"
    )]
    UnexcitedUnitCircleMode {
        /// Real part of the offending eigenvalue.
        eigenvalue_re: f64,
        /// Imaginary part of the offending eigenvalue.
        eigenvalue_im: f64,
    },
    /// A matrix that must be symmetric positive (semi-)definite is not.
    #[error("{what} must be symmetric positive {kind}")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
        /// `"definite"` or `"semi-definite"`.
        kind: &'static str,
    },
    /// An iterative algorithm did not converge.
    #[error("{algorithm} did not converge in {iterations} iterations")]
    NoConvergence {
        /// Algorithm name.
        algorithm: &'static str,
        /// Iterations performed.
        iterations: usize,
    },
    /// The computed solution fails its residual check.
    #[error("{algorithm}: relative residual {relative_residual:e} exceeds tolerance {tolerance:e}")]
    ResidualTooLarge {
        /// Algorithm name.
        algorithm: &'static str,
        /// Achieved relative residual.
        relative_residual: f64,
        /// Required tolerance.
        tolerance: f64,
    },
    /// RST design: the (augmented) plant numerator and denominator share a root, so the
    /// Diophantine equation cannot assign arbitrary closed-loop poles.
    #[error(
        "RST design: plant numerator and denominator (with fixed factors) are not coprime (Sylvester matrix reciprocal condition {rcond:e})"
    )]
    NotCoprime {
        /// Reciprocal condition number of the Sylvester matrix.
        rcond: f64,
    },
    /// RST design: the desired closed-loop polynomial has too low a degree.
    #[error(
        "RST design: closed-loop polynomial degree {found} is below the minimum {required} for a causal controller"
    )]
    ClosedLoopDegree {
        /// Minimum degree required.
        required: usize,
        /// Degree supplied.
        found: usize,
    },
    /// RST design: the model polynomial `Am` has a lower degree than the plant denominator
    /// `A`, so the feedforward `T = t0 Ao` (degree `deg Ao`) would have a higher degree than
    /// `R` (degree `deg Am + deg Ao - deg A`): a non-causal controller.
    #[error(
        "RST design: model polynomial Am has degree {found}, below the plant denominator degree {required}, so T = t0 Ao would be non-causal (deg T > deg R)"
    )]
    ModelDegree {
        /// Minimum degree of `Am` (the plant denominator degree).
        required: usize,
        /// Degree of `Am` supplied.
        found: usize,
    },
    /// A polynomial's roots cannot be computed in `f64`: a root exceeds `f64::MAX`, or the
    /// coefficients (or the root magnitudes) span more than the exponent range even after
    /// scaling.
    #[error(
        "polynomial roots are outside the floating-point range (a root beyond f64::MAX, or coefficients or root magnitudes spanning more than the exponent range)"
    )]
    RootsOutOfRange,
    /// A polynomial argument that must not be zero is zero.
    #[error("{what} must not be the zero polynomial")]
    ZeroPolynomial {
        /// Which argument.
        what: &'static str,
    },
}

/// Short alias used throughout the crate.
pub type Result<T> = std::result::Result<T, LtiError>;

/// `Ok` when `m` is `rows x cols` with finite entries, else the error naming `what`
/// ([`LtiError::DimensionMismatch`], [`LtiError::NonFinite`]).
pub(crate) fn check_dims(
    what: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<()> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(LtiError::DimensionMismatch {
            what,
            expected_rows: rows,
            expected_cols: cols,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(LtiError::NonFinite { what });
    }
    Ok(())
}
