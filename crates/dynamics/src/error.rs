//! The one error type of the dynamics crate.

use ultrapose_kinematics::KinematicsError;

/// Everything that can go wrong in `ultrapose-dynamics`, with the values needed to say what
/// and where.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// An inertial parameter of a link is not acceptable (negative mass, a tensor that is not
    /// symmetric positive semi-definite, a broken triangle inequality, a value that is not
    /// finite).
    #[error("link {link}: {field} {message}")]
    InvalidInertia {
        /// Index of the link (row of the DH table, from 0).
        link: usize,
        /// The offending field (`mass_kg`, `com_m`, `inertia_kg_m2`).
        field: &'static str,
        /// What is wrong, with the values.
        message: String,
    },
    /// A per-joint or per-link parameter of the chain is not acceptable (friction not finite
    /// or negative, gravity not finite).
    #[error("{field}: {message}")]
    InvalidParameter {
        /// The offending field (`friction[2].viscous`, `gravity_m_per_s2`).
        field: String,
        /// What is wrong, with the values.
        message: String,
    },
    /// A slice or matrix has the wrong size.
    #[error("length mismatch: {what} has {found} entries, expected {expected}")]
    LengthMismatch {
        /// Which argument.
        what: &'static str,
        /// Its length.
        found: usize,
        /// The length it must have.
        expected: usize,
    },
    /// An input value is NaN or infinite.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// Which argument (`q`, `qd`, `qdd`, `tau`).
        what: &'static str,
        /// Index of the first offending entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The joint-space inertia matrix is not numerically positive definite (a massless
    /// sub-chain), so forward dynamics has no unique answer.
    #[error("the joint-space inertia matrix is not positive definite (pivot {pivot} = {value:e})")]
    SingularInertia {
        /// Index of the failing Cholesky pivot (joint, from 0).
        pivot: usize,
        /// The pivot's value before the square root, kg m^2 (or kg for a prismatic joint).
        value: f64,
    },
    /// A result overflowed (finite but huge inputs, such as rates of 1e200 rad/s): the
    /// output would hold infinities or NaN, so none is returned.
    #[error("{what} is not finite: the inputs are too large for double precision")]
    Overflow {
        /// Which output (`tau`, `inertia matrix`, `qdd`).
        what: &'static str,
    },
    /// The kinematic chain was refused.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

/// Result with [`DynamicsError`].
pub type Result<T> = std::result::Result<T, DynamicsError>;

/// Checks that `values` has `expected` finite entries.
pub(crate) fn check_vector(what: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(DynamicsError::LengthMismatch {
            what,
            found: values.len(),
            expected,
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(DynamicsError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// [`DynamicsError::Overflow`] unless every output value is finite.
pub(crate) fn check_output<'a>(
    what: &'static str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<()> {
    if values.into_iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(DynamicsError::Overflow { what })
    }
}

/// Checks that an output buffer has `expected` entries.
pub(crate) fn check_len(what: &'static str, found: usize, expected: usize) -> Result<()> {
    if found == expected {
        Ok(())
    } else {
        Err(DynamicsError::LengthMismatch {
            what,
            found,
            expected,
        })
    }
}
