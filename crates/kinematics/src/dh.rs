//! Serial chains described by a modified Denavit-Hartenberg table (Craig's convention).
//!
//! Link `i` carries the parameters `(alpha_{i-1}, a_{i-1}, d_i, theta_i)` and the transform
//! from frame `i-1` to frame `i` is
//!
//! ```text
//! T_{i-1,i} = RotX(alpha_{i-1}) * TransX(a_{i-1}) * RotZ(theta_i) * TransZ(d_i)
//! ```
//!
//! A revolute joint adds its variable to `theta_i`, a prismatic one to `d_i`; a fixed link has
//! no variable (use it for a tool or sensor frame). The axis of joint `i` is `z_i`, through the
//! origin of frame `i`.

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3xX, Point3, Translation3, UnitQuaternion, Vector3,
};

pub use crate::chain::IkOptions;
use crate::chain::{self, ChainLink};
use crate::error::{KinematicsError, Result};
use crate::limits::JointLimits;

/// What moves at a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// The joint variable (rad) is added to `theta_i`.
    Revolute,
    /// The joint variable (m) is added to `d_i`.
    Prismatic,
    /// No joint variable: a rigid offset (tool or sensor frame).
    Fixed,
}

/// One row of a modified-DH table.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DhLink {
    /// Twist `alpha_{i-1}` about `x_{i-1}`, rad.
    pub alpha_prev_rad: f64,
    /// Length `a_{i-1}` along `x_{i-1}`, m.
    pub a_prev_m: f64,
    /// Offset `d_i` along `z_i`, m (the joint variable is added for a prismatic joint).
    pub d_m: f64,
    /// Angle `theta_i` about `z_i`, rad (the joint variable is added for a revolute joint).
    pub theta_rad: f64,
    /// Which parameter is the joint variable.
    pub kind: JointKind,
}

impl DhLink {
    /// A revolute link.
    pub fn revolute(alpha_prev_rad: f64, a_prev_m: f64, d_m: f64, theta_offset_rad: f64) -> Self {
        Self {
            alpha_prev_rad,
            a_prev_m,
            d_m,
            theta_rad: theta_offset_rad,
            kind: JointKind::Revolute,
        }
    }

    /// A prismatic link.
    pub fn prismatic(alpha_prev_rad: f64, a_prev_m: f64, d_offset_m: f64, theta_rad: f64) -> Self {
        Self {
            alpha_prev_rad,
            a_prev_m,
            d_m: d_offset_m,
            theta_rad,
            kind: JointKind::Prismatic,
        }
    }

    /// A fixed link (no joint variable).
    pub fn fixed(alpha_prev_rad: f64, a_prev_m: f64, d_m: f64, theta_rad: f64) -> Self {
        Self {
            alpha_prev_rad,
            a_prev_m,
            d_m,
            theta_rad,
            kind: JointKind::Fixed,
        }
    }

    /// The transform `T_{i-1,i}` for joint value `q` (ignored for a fixed link).
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        let (theta, d) = match self.kind {
            JointKind::Revolute => (self.theta_rad + q, self.d_m),
            JointKind::Prismatic => (self.theta_rad, self.d_m + q),
            JointKind::Fixed => (self.theta_rad, self.d_m),
        };
        let rot_x = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.alpha_prev_rad);
        let rot_z = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
        // RotX(alpha) TransX(a) RotZ(theta) TransZ(d): translation = a x + RotX(alpha) d z.
        let translation = Vector3::new(self.a_prev_m, 0.0, 0.0) + rot_x * Vector3::new(0.0, 0.0, d);
        Isometry3::from_parts(Translation3::from(translation), rot_x * rot_z)
    }
}

/// Small additive errors of one link's DH parameters: the "true" robot has
/// `(alpha + d_alpha, a + d_a, d + d_d, theta + d_theta)`.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinkError {
    /// Added to `alpha_{i-1}`, rad.
    pub alpha_prev_rad: f64,
    /// Added to `a_{i-1}`, m.
    pub a_prev_m: f64,
    /// Added to `d_i`, m.
    pub d_m: f64,
    /// Added to `theta_i`, rad (for a revolute joint: an encoder offset).
    pub theta_rad: f64,
}

/// A serial chain from a modified-DH table, with joint limits and a tool point.
#[derive(Debug, Clone, PartialEq)]
pub struct DhChain {
    links: Vec<DhLink>,
    limits: JointLimits,
    tool_point_m: Point3<f64>,
    joint_links: Vec<usize>,
}

impl DhChain {
    /// Builds a chain. `limits` has one interval per non-fixed link; `tool_point_m` is the point
    /// of interest in the last frame (the origin for the PUMA wrist centre).
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] when the chain has no joint (at least one
    /// revolute or prismatic link: a rigid chain cannot be moved, tracked or calibrated), the
    /// limits do not match the number of joints, or a parameter is not finite.
    pub fn new(links: Vec<DhLink>, limits: JointLimits, tool_point_m: Point3<f64>) -> Result<Self> {
        let joint_links: Vec<usize> = links
            .iter()
            .enumerate()
            .filter(|(_, l)| l.kind != JointKind::Fixed)
            .map(|(i, _)| i)
            .collect();
        if joint_links.is_empty() {
            return Err(KinematicsError::InvalidParameter {
                field: "links".into(),
                message: format!(
                    "{} links but no joint; a chain needs at least 1 revolute or prismatic link",
                    links.len()
                ),
            });
        }
        if limits.len() != joint_links.len() {
            return Err(KinematicsError::InvalidParameter {
                field: "limits".into(),
                message: format!(
                    "{} joints but {} limit intervals",
                    joint_links.len(),
                    limits.len()
                ),
            });
        }
        for (i, l) in links.iter().enumerate() {
            if ![l.alpha_prev_rad, l.a_prev_m, l.d_m, l.theta_rad]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(KinematicsError::InvalidParameter {
                    field: format!("links[{i}]"),
                    message: "DH parameters must be finite".into(),
                });
            }
        }
        if !tool_point_m.coords.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::InvalidParameter {
                field: "tool_point_m".into(),
                message: "must be finite".into(),
            });
        }
        Ok(Self {
            links,
            limits,
            tool_point_m,
            joint_links,
        })
    }

    /// The DH table.
    pub fn links(&self) -> &[DhLink] {
        &self.links
    }

    /// Joint limits.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// The tool point in the last frame, m.
    pub fn tool_point_m(&self) -> Point3<f64> {
        self.tool_point_m
    }

    /// Number of joint variables (non-fixed links).
    pub fn joint_count(&self) -> usize {
        self.joint_links.len()
    }

    /// The "true" chain: each link's parameters plus its error (`errors[i]` for link `i`).
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] when `errors` has the wrong length.
    pub fn with_link_errors(&self, errors: &[LinkError]) -> Result<Self> {
        if errors.len() != self.links.len() {
            return Err(KinematicsError::InvalidParameter {
                field: "errors".into(),
                message: format!(
                    "{} links but {} link errors",
                    self.links.len(),
                    errors.len()
                ),
            });
        }
        let links = self
            .links
            .iter()
            .zip(errors)
            .map(|(l, e)| DhLink {
                alpha_prev_rad: l.alpha_prev_rad + e.alpha_prev_rad,
                a_prev_m: l.a_prev_m + e.a_prev_m,
                d_m: l.d_m + e.d_m,
                theta_rad: l.theta_rad + e.theta_rad,
                kind: l.kind,
            })
            .collect();
        Self::new(links, self.limits.clone(), self.tool_point_m)
    }

    /// Writes the pose of every frame `1..=links.len()` in the base frame into `out`
    /// (no allocation).
    ///
    /// # Errors
    /// [`KinematicsError::JointCount`] / [`KinematicsError::NonFinite`] for a bad `q`;
    /// [`KinematicsError::InvalidParameter`] when `out` has the wrong length.
    pub fn frames_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<()> {
        chain::frames_into(&self.links, self.joint_count(), q, out)
    }

    /// The pose of every frame `1..=links.len()` in the base frame.
    ///
    /// # Errors
    /// As [`DhChain::frames_into`].
    pub fn frames(&self, q: &[f64]) -> Result<Vec<Isometry3<f64>>> {
        let mut out = vec![Isometry3::identity(); self.links.len()];
        self.frames_into(q, &mut out)?;
        Ok(out)
    }

    /// The tool point in the base frame, m.
    ///
    /// # Errors
    /// As [`DhChain::frames_into`].
    pub fn position(&self, q: &[f64]) -> Result<Point3<f64>> {
        chain::check_joint_vector(self.joint_count(), q)?;
        Ok(chain::walk_frames(&self.links, q, |_, _| {}) * self.tool_point_m)
    }

    /// The geometric Jacobian (6 x n: linear velocity on top, angular velocity below, base
    /// frame) of a point rigidly attached to frame `frame` (1-based; `point_in_frame_m` in that
    /// frame's coordinates). Columns of joints beyond that frame are zero.
    ///
    /// Column `j` is `[z_j x (p - o_j); z_j]` for a revolute joint and `[z_j; 0]` for a
    /// prismatic one, where `o_j`, `z_j` are the origin and z axis of the joint's frame.
    ///
    /// # Errors
    /// As [`DhChain::frames_into`], and [`KinematicsError::InvalidParameter`] for a frame
    /// index outside `1..=links.len()`.
    pub fn jacobian(
        &self,
        q: &[f64],
        frame: usize,
        point_in_frame_m: &Point3<f64>,
    ) -> Result<DMatrix<f64>> {
        if frame == 0 || frame > self.links.len() {
            return Err(KinematicsError::InvalidParameter {
                field: "frame".into(),
                message: format!("must be in 1..={}, got {frame}", self.links.len()),
            });
        }
        let frames = self.frames(q)?;
        let p = frames[frame - 1] * point_in_frame_m;
        let mut jac = DMatrix::zeros(6, self.joint_count());
        for (col, &link_index) in self.joint_links.iter().enumerate() {
            if link_index >= frame {
                break;
            }
            let f = &frames[link_index];
            let z = f.rotation * Vector3::z();
            let o = f.translation.vector;
            match self.links[link_index].kind {
                JointKind::Revolute => {
                    let v = z.cross(&(p.coords - o));
                    jac.fixed_view_mut::<3, 1>(0, col).copy_from(&v);
                    jac.fixed_view_mut::<3, 1>(3, col).copy_from(&z);
                }
                JointKind::Prismatic => jac.fixed_view_mut::<3, 1>(0, col).copy_from(&z),
                JointKind::Fixed => unreachable!("joint_links holds only moving links"),
            }
        }
        Ok(jac)
    }

    /// The 3 x n position Jacobian of the tool point.
    ///
    /// # Errors
    /// As [`DhChain::frames_into`].
    pub fn position_jacobian(&self, q: &[f64]) -> Result<Matrix3xX<f64>> {
        let full = self.jacobian(q, self.links.len(), &self.tool_point_m)?;
        Ok(full.fixed_rows::<3>(0).into_owned())
    }

    /// Numerical inverse kinematics of the tool position by damped least squares
    /// (Levenberg-Marquardt with adaptive damping), starting from `q0` and keeping every
    /// iterate inside the joint limits (projection by the limiter `L_Q`).
    ///
    /// Step: `dq = J^T (J J^T + lambda^2 I)^-1 e`, `e = target - p(q)`; lambda halves after an
    /// accepted step and doubles after a rejected one. A descent that stalls (on a singular
    /// surface) is restarted near `q0` ([`IkOptions::restarts`]).
    ///
    /// # Errors
    /// [`KinematicsError::NotConverged`] with the iterations of all starts and the smallest
    /// residual reached (the target may be unreachable, or only reachable outside the limits);
    /// [`KinematicsError::JointLimit`] when `q0` is outside the limits; input errors as
    /// [`DhChain::frames_into`].
    pub fn inverse_position(
        &self,
        target_m: &Point3<f64>,
        q0: &[f64],
        options: &IkOptions,
    ) -> Result<DVector<f64>> {
        chain::inverse_position(
            target_m,
            q0,
            &self.limits,
            options,
            |q| self.position(q),
            |q| self.position_jacobian(q),
        )
    }
}

impl ChainLink for DhLink {
    fn moves(&self) -> bool {
        self.kind != JointKind::Fixed
    }

    fn transform(&self, q: f64) -> Isometry3<f64> {
        DhLink::transform(self, q)
    }
}
