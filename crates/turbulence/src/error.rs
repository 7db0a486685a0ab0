//! The crate's error type.

/// Everything that can go wrong in this crate. Each variant names the offending quantity,
/// the value received and the accepted range, so the CLI can report it to the user verbatim.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TurbulenceError {
    /// A scalar parameter lies outside its accepted range.
    #[error("{name} = {value} is outside the accepted range {accepted}")]
    OutOfRange {
        /// Name of the parameter (with unit), e.g. `correlation_distance_m`.
        name: &'static str,
        /// The value received.
        value: f64,
        /// Human-readable accepted range, e.g. `(0, inf)`.
        accepted: &'static str,
    },
    /// A pole or zero is not in the open left half plane, or a complex one lacks its conjugate.
    #[error("{what} {index} = {re} {im:+}j Hz: {reason}")]
    InvalidRoot {
        /// `"pole"` or `"zero"`.
        what: &'static str,
        /// Index in the list given.
        index: usize,
        /// Real part in Hz (s = 2 pi f).
        re: f64,
        /// Imaginary part in Hz.
        im: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// The transfer function is not strictly proper (needs fewer zeros than poles).
    #[error(
        "a Gauss-Markov model needs fewer zeros than poles, got {zeros} zeros and {poles} poles"
    )]
    NotStrictlyProper {
        /// Number of poles.
        poles: usize,
        /// Number of zeros.
        zeros: usize,
    },
    /// Inputs whose sizes must agree do not.
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// What was being sized.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Size received.
        got: usize,
    },
    /// A recording is too short or too degenerate for the requested estimate.
    #[error("recording too short for {what}: {got} samples, need at least {needed}")]
    RecordingTooShort {
        /// The estimate that could not be made.
        what: &'static str,
        /// Samples available.
        got: usize,
        /// Samples needed.
        needed: usize,
    },
    /// A channel of a recording has no variance (constant or non-finite data).
    #[error("channel {channel} has no usable variance (constant or non-finite samples)")]
    DegenerateChannel {
        /// Index of the channel.
        channel: usize,
    },
    /// A covariance matrix that should be positive (semi)definite is not.
    #[error(
        "covariance matrix of {what} is not positive semi-definite (smallest eigenvalue {min_eigenvalue})"
    )]
    NotPositiveSemiDefinite {
        /// Which matrix.
        what: &'static str,
        /// The smallest eigenvalue found (or the failing Cholesky pivot).
        min_eigenvalue: f64,
    },
    /// An iterative fit failed to produce a finite result.
    #[error("fit of {what} did not converge")]
    FitFailed {
        /// What was being fitted.
        what: &'static str,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, TurbulenceError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(TurbulenceError::OutOfRange {
            name,
            value,
            accepted: "(0, inf)",
        })
    }
}

/// Checks that `value` is finite and non-negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, TurbulenceError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(TurbulenceError::OutOfRange {
            name,
            value,
            accepted: "[0, inf)",
        })
    }
}
