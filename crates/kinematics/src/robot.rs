//! One type for "a robot": the closed-form PUMA 600 or a generic DH chain.

use nalgebra::{DVector, Matrix3xX, Point3, Vector3};

use crate::dh::{DhChain, IkOptions};
use crate::error::{KinematicsError, Result};
use crate::limits::JointLimits;
use crate::puma::{Configuration, Puma600};

/// A manipulator whose tool point (the ultrasound sender) we track.
#[derive(Debug, Clone, PartialEq)]
pub enum Robot {
    /// The PUMA 600 positioning arm in closed form (3 joints, wrist centre).
    Puma600(Puma600),
    /// Any serial chain from a modified-DH table.
    Chain(DhChain),
}

/// How to choose among the inverse kinematic solutions.
#[derive(Debug, Clone, PartialEq)]
pub enum IkBranch {
    /// A PUMA configuration (closed form).
    Configuration(Configuration),
    /// The solution nearest to (PUMA) or reached from (chain, numerical) these joints.
    Near(Vec<f64>),
}

impl Robot {
    /// Number of joint variables.
    pub fn joint_count(&self) -> usize {
        match self {
            Robot::Puma600(_) => 3,
            Robot::Chain(c) => c.joint_count(),
        }
    }

    /// Joint limits.
    pub fn limits(&self) -> &JointLimits {
        match self {
            Robot::Puma600(p) => p.limits(),
            Robot::Chain(c) => c.limits(),
        }
    }

    fn puma_q(q: &[f64]) -> Result<Vector3<f64>> {
        if q.len() != 3 {
            return Err(KinematicsError::JointCount {
                expected: 3,
                got: q.len(),
            });
        }
        Ok(Vector3::new(q[0], q[1], q[2]))
    }

    /// Tool-point position in the base frame, m.
    ///
    /// # Errors
    /// [`KinematicsError::JointCount`] or [`KinematicsError::NonFinite`] for a bad `q`.
    pub fn position(&self, q: &[f64]) -> Result<Point3<f64>> {
        match self {
            Robot::Puma600(p) => p.try_forward(&Self::puma_q(q)?),
            Robot::Chain(c) => c.position(q),
        }
    }

    /// The 3 x n position Jacobian of the tool point, m/rad (or m/m for prismatic joints).
    ///
    /// # Errors
    /// As [`Robot::position`].
    pub fn position_jacobian(&self, q: &[f64]) -> Result<Matrix3xX<f64>> {
        match self {
            Robot::Puma600(p) => {
                let q = Self::puma_q(q)?;
                crate::error::check_finite("joint angle", q.as_slice())?;
                let j = p.jacobian(&q);
                Ok(Matrix3xX::from_column_slice(j.as_slice()))
            }
            Robot::Chain(c) => c.position_jacobian(q),
        }
    }

    /// Inverse kinematics of the tool position.
    ///
    /// # Errors
    /// The errors of [`Puma600::inverse`] or [`DhChain::inverse_position`];
    /// [`KinematicsError::InvalidParameter`] for a configuration asked of a generic chain.
    pub fn inverse(&self, position: &Point3<f64>, branch: &IkBranch) -> Result<DVector<f64>> {
        match (self, branch) {
            (Robot::Puma600(p), IkBranch::Configuration(c)) => Ok(DVector::from_column_slice(
                p.inverse(position, *c)?.as_slice(),
            )),
            (Robot::Puma600(p), IkBranch::Near(q0)) => {
                let q0 = Self::puma_q(q0)?;
                let all = p.inverse_all(position);
                let best = all
                    .iter()
                    .min_by(|a, b| (a.1 - q0).norm().total_cmp(&(b.1 - q0).norm()));
                match best {
                    Some((_, q)) => Ok(DVector::from_column_slice(q.as_slice())),
                    // Report the reason for the configuration of the start point.
                    None => {
                        let c = p.configuration(&q0).unwrap_or(Configuration::LEFT_UP);
                        Err(p
                            .inverse(position, c)
                            .err()
                            .unwrap_or(KinematicsError::Unreachable {
                                position: *position,
                                configuration: c,
                                reason: "no configuration reaches it within the joint limits"
                                    .into(),
                            }))
                    }
                }
            }
            (Robot::Chain(c), IkBranch::Near(q0)) => {
                c.inverse_position(position, q0, &IkOptions::default())
            }
            (Robot::Chain(_), IkBranch::Configuration(c)) => {
                Err(KinematicsError::InvalidParameter {
                    field: "configuration".into(),
                    message: format!(
                        "configuration {c} is defined for the PUMA 600 only; give a start vector for a DH chain"
                    ),
                })
            }
        }
    }
}
