//! The crate's single error type.

use nalgebra::Point3;

/// Everything that can go wrong in `ultrapose-acoustics`.
///
/// Every variant carries the values that caused it, so a caller (the CLI) can name the
/// offending quantity and the accepted range without parsing a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AcousticsError {
    /// A scalar argument is outside its accepted range (or not finite).
    #[error("{name} = {value} is outside the accepted range {accepted}")]
    OutOfRange {
        /// Name of the argument, with its unit (`temperature_c`, `sound_speed_m_per_s`).
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// Human-readable accepted range, e.g. `"> 0"` or `"[-273, 100]"`.
        accepted: &'static str,
    },
    /// Fewer usable channels (valid TOF readings, microphones, sender positions) than needed.
    #[error("{what}: {available} usable, at least {required} required")]
    TooFewChannels {
        /// What is counted (`"TOF readings"`, `"calibration positions"`).
        what: &'static str,
        /// How many were usable.
        available: usize,
        /// How many the method needs.
        required: usize,
    },
    /// Two slices that must have the same length do not.
    #[error("length mismatch: {what} has {found} entries, expected {expected}")]
    LengthMismatch {
        /// Which slice.
        what: &'static str,
        /// Its length.
        found: usize,
        /// The length it must have.
        expected: usize,
    },
    /// The points (microphones for a fix, sender positions for a calibration) lie on a
    /// plane, so the linear solution (1.2) is not unique.
    #[error(
        "the {count} points are coplanar (spread normal to the best plane {thickness_m:.3e} m, \
         in-plane spread {spread_m:.3e} m): the linear solution (1.2) needs 4 non-coplanar points"
    )]
    CoplanarPoints {
        /// Number of points used.
        count: usize,
        /// RMS distance of the points from their best-fit plane, m.
        thickness_m: f64,
        /// RMS spread of the points along their largest principal axis, m.
        spread_m: f64,
    },
    /// The points lie on a line (or coincide): the position is not determined even with a
    /// prior (only a circle or sphere of solutions, Sec. 1.2).
    #[error(
        "the {count} points are collinear (spread off the best line {thickness_m:.3e} m, \
         along it {spread_m:.3e} m): no unique position"
    )]
    CollinearPoints {
        /// Number of points used.
        count: usize,
        /// RMS distance of the points from their best-fit line, m.
        thickness_m: f64,
        /// RMS spread of the points along the line, m.
        spread_m: f64,
    },
    /// Three spheres do not intersect: the ranges are inconsistent with the geometry by
    /// more than the tolerated amount.
    #[error(
        "the three range spheres do not intersect (missing {deficit_m:.3e} m^2 of squared height \
         above the microphone plane)"
    )]
    NoIntersection {
        /// How negative the squared height of the solution above the microphone plane is, m^2.
        deficit_m: f64,
    },
    /// Three microphones give two mirror solutions and no prior was given to choose one.
    #[error(
        "three microphones give two solutions {first} and {second}; a prior position is needed \
         to choose (Sec. 1.2)"
    )]
    AmbiguousSolution {
        /// One solution, m.
        first: Point3<f64>,
        /// Its mirror image in the microphone plane, m.
        second: Point3<f64>,
    },
    /// The normal matrix of a least-squares problem is singular or not positive definite.
    #[error("{what}: the normal matrix is singular (reciprocal condition {rcond:.3e})")]
    Singular {
        /// Which problem.
        what: &'static str,
        /// Smallest over largest eigenvalue of the normal matrix.
        rcond: f64,
    },
    /// An iterative solver stopped without meeting its tolerance.
    #[error("{what} did not converge in {iterations} iterations (last step {last_step:.3e})")]
    NoConvergence {
        /// Which solver.
        what: &'static str,
        /// Iterations done.
        iterations: usize,
        /// Size of the last step (solver units).
        last_step: f64,
    },
    /// A prior is further from the truth than the method tolerates (e.g. a carrier-slip
    /// recovery whose prior is off by a half period or more cannot be checked, but a
    /// counter reading that is not even within a counter period is rejected).
    #[error(
        "{what}: value {value:.6e} s is not within {window_s:.3e} s of the prior {prior:.6e} s"
    )]
    PriorMismatch {
        /// Which quantity.
        what: &'static str,
        /// The value derived from the measurement, s.
        value: f64,
        /// The prior, s.
        prior: f64,
        /// The accepted distance, s.
        window_s: f64,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, AcousticsError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(AcousticsError::OutOfRange {
            name,
            value,
            accepted: "finite and > 0",
        })
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, AcousticsError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(AcousticsError::OutOfRange {
            name,
            value,
            accepted: "finite",
        })
    }
}
