//! The crate's single error type.

/// Everything that can go wrong in `ultrapose-estimation`.
///
/// Each variant carries the offending quantity, the value received and the accepted range,
/// so the CLI can report it verbatim.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EstimationError {
    /// A scalar parameter lies outside its accepted range (or is not finite).
    #[error("{name} = {value} is outside the accepted range {accepted}")]
    OutOfRange {
        /// Name of the parameter, with its unit (`sample_period_s`, `qa_m2_per_s3`).
        name: &'static str,
        /// The value received.
        value: f64,
        /// Human-readable accepted range, e.g. `(0, inf)`.
        accepted: &'static str,
    },
    /// Inputs whose sizes must agree do not.
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// What was being sized (`"TOF readings per microphone"`).
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Size received.
        got: usize,
    },
    /// A point (microphone, reference sender, position fix) is not finite.
    #[error("{what} {index} is not a finite point: {value:?}")]
    NonFinitePoint {
        /// What the point is.
        what: &'static str,
        /// Its index in the list given.
        index: usize,
        /// The coordinates received, m.
        value: [f64; 3],
    },
    /// A sender coincides with a microphone, so the TOF model has no gradient there.
    #[error(
        "sender at {sender:?} coincides with microphone {microphone} (distance {distance_m} m)"
    )]
    DegenerateGeometry {
        /// Sender position, m.
        sender: [f64; 3],
        /// Index of the microphone.
        microphone: usize,
        /// Sender-microphone distance, m.
        distance_m: f64,
    },
    /// A position fix refers to a sample older than the stored history.
    #[error("position fix is {age_samples} samples old, the history holds {history_samples}")]
    FixTooOld {
        /// Age of the fix in controller samples.
        age_samples: usize,
        /// Samples of history kept.
        history_samples: usize,
    },
    /// A covariance matrix given by the user is not symmetric positive semi-definite.
    #[error(
        "{what} is not symmetric positive semi-definite (smallest eigenvalue {min_eigenvalue})"
    )]
    NotPositiveSemiDefinite {
        /// Which matrix.
        what: &'static str,
        /// The smallest eigenvalue found.
        min_eigenvalue: f64,
    },
    /// A linear-systems computation (Riccati, Lyapunov, Van Loan) failed.
    #[error("{what}: {source}")]
    Lti {
        /// What was being computed.
        what: &'static str,
        /// The underlying error.
        source: ultrapose_lti::LtiError,
    },
    /// A turbulence-model computation failed.
    #[error("{what}: {source}")]
    Turbulence {
        /// What was being computed.
        what: &'static str,
        /// The underlying error.
        source: ultrapose_turbulence::TurbulenceError,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, EstimationError>;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(EstimationError::OutOfRange {
            name,
            value,
            accepted: "(0, inf)",
        })
    }
}

/// Checks that `value` is finite and non-negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(EstimationError::OutOfRange {
            name,
            value,
            accepted: "[0, inf)",
        })
    }
}

/// Checks that every point is finite.
pub(crate) fn finite_points(what: &'static str, points: &[nalgebra::Point3<f64>]) -> Result<()> {
    for (index, p) in points.iter().enumerate() {
        if !p.coords.iter().all(|v| v.is_finite()) {
            return Err(EstimationError::NonFinitePoint {
                what,
                index,
                value: [p.x, p.y, p.z],
            });
        }
    }
    Ok(())
}

pub(crate) fn lti(what: &'static str) -> impl FnOnce(ultrapose_lti::LtiError) -> EstimationError {
    move |source| EstimationError::Lti { what, source }
}

pub(crate) fn turb(
    what: &'static str,
) -> impl FnOnce(ultrapose_turbulence::TurbulenceError) -> EstimationError {
    move |source| EstimationError::Turbulence { what, source }
}
