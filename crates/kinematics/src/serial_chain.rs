//! Serial chains of general joints, as URDF describes them: each joint has a fixed origin
//! (translation `xyz` and roll-pitch-yaw `rpy` in its parent's frame) and a motion along or
//! about a unit axis given in its own frame.
//!
//! The frame of joint `k` (its child link's frame) in the base frame is
//!
//! ```text
//! F_k = F_{k-1} * Trans(xyz_k) * Rz(yaw_k) Ry(pitch_k) Rx(roll_k) * M_k(q_k)
//! ```
//!
//! with `M_k = Rot(axis_k, q_k)` for a revolute joint, `Trans(axis_k * q_k)` for a prismatic
//! one and the identity for a fixed one (URDF's conventions; `F_0` is the base). The tool
//! point is a point rigidly attached to the last frame.
//!
//! [`SerialChain::to_dh_chain`] rewrites such a chain exactly (to rounding) as a modified-DH
//! chain, so that every part of ultrapose that takes a [`crate::Robot`] takes a URDF robot.

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3xX, Point3, Rotation3, Translation3, Unit, UnitQuaternion,
    Vector3,
};

use crate::chain::{self, ChainLink};
use crate::dh::{DhChain, DhLink, IkOptions, JointKind};
use crate::error::{KinematicsError, Result};
use crate::limits::JointLimits;

/// One joint of a [`SerialChain`].
#[derive(Debug, Clone, PartialEq)]
pub struct SerialJoint {
    name: String,
    origin_xyz_m: Vector3<f64>,
    origin_rpy_rad: Vector3<f64>,
    axis: Unit<Vector3<f64>>,
    kind: JointKind,
    origin: Isometry3<f64>,
}

impl SerialJoint {
    /// A joint with origin translation `xyz_m` (m) and rotation `rpy_rad` (roll, pitch, yaw
    /// about the parent's x, y, z: `R = Rz(yaw) Ry(pitch) Rx(roll)`, rad) and motion axis
    /// `axis` in the joint's own frame (normalized here; ignored for a fixed joint).
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] for a non-finite value or a zero axis of a
    /// moving joint.
    pub fn new(
        name: impl Into<String>,
        kind: JointKind,
        xyz_m: Vector3<f64>,
        rpy_rad: Vector3<f64>,
        axis: Vector3<f64>,
    ) -> Result<Self> {
        let name = name.into();
        let bad = |message: &str| KinematicsError::InvalidParameter {
            field: format!("joint {name:?}"),
            message: message.into(),
        };
        if !xyz_m.iter().chain(rpy_rad.iter()).all(|v| v.is_finite()) {
            return Err(bad("origin xyz and rpy must be finite"));
        }
        if !axis.iter().all(|v| v.is_finite()) {
            return Err(bad("axis must be finite"));
        }
        let axis = match Unit::try_new(axis, 1e-12) {
            Some(a) => a,
            None if kind == JointKind::Fixed => Vector3::x_axis(),
            None => return Err(bad("axis must be a non-zero vector")),
        };
        let origin = Isometry3::from_parts(
            Translation3::from(xyz_m),
            UnitQuaternion::from_euler_angles(rpy_rad.x, rpy_rad.y, rpy_rad.z),
        );
        Ok(Self {
            name,
            origin_xyz_m: xyz_m,
            origin_rpy_rad: rpy_rad,
            axis,
            kind,
            origin,
        })
    }

    /// The joint's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Revolute, prismatic or fixed.
    pub fn kind(&self) -> JointKind {
        self.kind
    }

    /// Origin translation in the parent frame, m.
    pub fn origin_xyz_m(&self) -> Vector3<f64> {
        self.origin_xyz_m
    }

    /// Origin roll, pitch, yaw, rad.
    pub fn origin_rpy_rad(&self) -> Vector3<f64> {
        self.origin_rpy_rad
    }

    /// The unit motion axis in the joint's frame.
    pub fn axis(&self) -> Unit<Vector3<f64>> {
        self.axis
    }

    /// The origin transform `Trans(xyz) * R(rpy)`.
    pub fn origin(&self) -> &Isometry3<f64> {
        &self.origin
    }

    /// The transform from the parent frame to this joint's frame at joint value `q` (rad or m;
    /// ignored for a fixed joint).
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => self.origin * UnitQuaternion::from_axis_angle(&self.axis, q),
            JointKind::Prismatic => self.origin * Translation3::from(self.axis.into_inner() * q),
            JointKind::Fixed => self.origin,
        }
    }
}

impl ChainLink for SerialJoint {
    fn moves(&self) -> bool {
        self.kind != JointKind::Fixed
    }

    fn transform(&self, q: f64) -> Isometry3<f64> {
        SerialJoint::transform(self, q)
    }
}

/// Small additive errors of one joint's origin: the "true" joint has origin
/// `xyz + xyz_m`, `rpy + rpy_rad` (the per-joint kinematic error parameters of a URDF robot).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OriginError {
    /// Added to the origin translation, m.
    pub xyz_m: Vector3<f64>,
    /// Added to the origin roll, pitch, yaw, rad.
    pub rpy_rad: Vector3<f64>,
}

/// A serial chain of general joints with joint limits and a tool point.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    joints: Vec<SerialJoint>,
    limits: JointLimits,
    tool_point_m: Point3<f64>,
    moving: Vec<usize>,
}

impl SerialChain {
    /// Builds a chain. `limits` has one interval per moving (revolute or prismatic) joint;
    /// `tool_point_m` is in the last joint's frame, m.
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] when no joint moves, the limits do not match the
    /// number of moving joints, or the tool point is not finite.
    pub fn new(
        joints: Vec<SerialJoint>,
        limits: JointLimits,
        tool_point_m: Point3<f64>,
    ) -> Result<Self> {
        let moving: Vec<usize> = joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.kind != JointKind::Fixed)
            .map(|(i, _)| i)
            .collect();
        if moving.is_empty() {
            return Err(KinematicsError::InvalidParameter {
                field: "joints".into(),
                message: format!(
                    "{} joints but none moves; a chain needs at least 1 revolute, continuous or prismatic joint",
                    joints.len()
                ),
            });
        }
        if limits.len() != moving.len() {
            return Err(KinematicsError::InvalidParameter {
                field: "limits".into(),
                message: format!(
                    "{} moving joints but {} limit intervals",
                    moving.len(),
                    limits.len()
                ),
            });
        }
        if !tool_point_m.coords.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::InvalidParameter {
                field: "tool_point_m".into(),
                message: "must be finite".into(),
            });
        }
        Ok(Self {
            joints,
            limits,
            tool_point_m,
            moving,
        })
    }

    /// All joints, fixed ones included, from the base out.
    pub fn joints(&self) -> &[SerialJoint] {
        &self.joints
    }

    /// Joint limits of the moving joints.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// The tool point in the last joint's frame, m.
    pub fn tool_point_m(&self) -> Point3<f64> {
        self.tool_point_m
    }

    /// Number of joint variables (moving joints).
    pub fn joint_count(&self) -> usize {
        self.moving.len()
    }

    /// Positions in [`SerialChain::joints`] of the moving joints, in joint-vector order.
    pub fn moving_joints(&self) -> &[usize] {
        &self.moving
    }

    /// Writes the frame of every joint (`F_1 ..= F_n`, base frame) into `out`, without
    /// allocating.
    ///
    /// # Errors
    /// [`KinematicsError::JointCount`] / [`KinematicsError::NonFinite`] for a bad `q`;
    /// [`KinematicsError::InvalidParameter`] when `out` has the wrong length.
    pub fn frames_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<()> {
        chain::frames_into(&self.joints, self.joint_count(), q, out)
    }

    /// The frame of every joint in the base frame.
    ///
    /// # Errors
    /// As [`SerialChain::frames_into`].
    pub fn frames(&self, q: &[f64]) -> Result<Vec<Isometry3<f64>>> {
        let mut out = vec![Isometry3::identity(); self.joints.len()];
        self.frames_into(q, &mut out)?;
        Ok(out)
    }

    /// The pose of the last frame in the base frame (no allocation).
    ///
    /// # Errors
    /// [`KinematicsError::JointCount`] / [`KinematicsError::NonFinite`] for a bad `q`.
    pub fn end_pose(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        chain::check_joint_vector(self.joint_count(), q)?;
        Ok(chain::walk_frames(&self.joints, q, |_, _| {}))
    }

    /// The tool point in the base frame, m (no allocation).
    ///
    /// # Errors
    /// As [`SerialChain::end_pose`].
    pub fn position(&self, q: &[f64]) -> Result<Point3<f64>> {
        Ok(self.end_pose(q)? * self.tool_point_m)
    }

    /// The geometric Jacobian of the tool point (6 x n: linear velocity on top, angular
    /// velocity below, base frame). Column `j` is `[w_j x (p - o_j); w_j]` for a revolute
    /// joint and `[w_j; 0]` for a prismatic one, `w_j` the joint's axis and `o_j` its frame's
    /// origin in the base frame (m/rad, m/m).
    ///
    /// # Errors
    /// As [`SerialChain::frames_into`].
    pub fn jacobian(&self, q: &[f64]) -> Result<DMatrix<f64>> {
        let frames = self.frames(q)?;
        let p = frames[frames.len() - 1] * self.tool_point_m;
        let mut jac = DMatrix::zeros(6, self.joint_count());
        for (col, &index) in self.moving.iter().enumerate() {
            let f = &frames[index];
            let joint = &self.joints[index];
            let w = f.rotation * joint.axis.into_inner();
            match joint.kind {
                JointKind::Revolute => {
                    let v = w.cross(&(p.coords - f.translation.vector));
                    jac.fixed_view_mut::<3, 1>(0, col).copy_from(&v);
                    jac.fixed_view_mut::<3, 1>(3, col).copy_from(&w);
                }
                JointKind::Prismatic => jac.fixed_view_mut::<3, 1>(0, col).copy_from(&w),
                JointKind::Fixed => unreachable!("moving holds only moving joints"),
            }
        }
        Ok(jac)
    }

    /// The 3 x n position Jacobian of the tool point, m/rad (m/m for prismatic joints).
    ///
    /// # Errors
    /// As [`SerialChain::frames_into`].
    pub fn position_jacobian(&self, q: &[f64]) -> Result<Matrix3xX<f64>> {
        Ok(self.jacobian(q)?.fixed_rows::<3>(0).into_owned())
    }

    /// Numerical inverse kinematics of the tool position by damped least squares
    /// (Levenberg-Marquardt with adaptive damping) from `q0`, every iterate kept inside the
    /// joint limits (projection by the limiter `L_Q`); the same iteration as
    /// [`DhChain::inverse_position`]: `dq = J^T (J J^T + lambda^2 I)^-1 e`, restarted near
    /// `q0` when it stalls ([`IkOptions::restarts`]).
    ///
    /// # Errors
    /// [`KinematicsError::NotConverged`] with the iterations of all starts and the smallest
    /// residual reached (the target is unreachable, or reachable only outside the limits, or
    /// from none of the starts);
    /// [`KinematicsError::JointLimit`] when `q0` is outside the limits; input errors as
    /// [`SerialChain::frames_into`].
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

    /// The "true" chain: each joint's origin plus its error (`errors[k]` for joint `k` of
    /// [`SerialChain::joints`], fixed joints included).
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] when `errors` has the wrong length or a value
    /// is not finite.
    pub fn with_origin_errors(&self, errors: &[OriginError]) -> Result<Self> {
        if errors.len() != self.joints.len() {
            return Err(KinematicsError::InvalidParameter {
                field: "errors".into(),
                message: format!(
                    "{} joints but {} origin errors",
                    self.joints.len(),
                    errors.len()
                ),
            });
        }
        let joints = self
            .joints
            .iter()
            .zip(errors)
            .map(|(j, e)| {
                let (xyz, rpy) = (j.origin_xyz_m + e.xyz_m, j.origin_rpy_rad + e.rpy_rad);
                if !xyz.iter().chain(rpy.iter()).all(|v| v.is_finite()) {
                    return Err(KinematicsError::InvalidParameter {
                        field: format!("errors of joint {:?}", j.name),
                        message: "origin errors must be finite".into(),
                    });
                }
                // The axis is kept as it is (not normalized again), so zero errors give
                // the same chain bit for bit.
                Ok(SerialJoint {
                    origin: Isometry3::from_parts(
                        Translation3::from(xyz),
                        UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z),
                    ),
                    origin_xyz_m: xyz,
                    origin_rpy_rad: rpy,
                    ..j.clone()
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Self::new(joints, self.limits.clone(), self.tool_point_m)
    }

    /// The same kinematics as a modified-DH chain (Craig), exact to rounding: the tool
    /// position and the position Jacobian agree for every joint vector, and the joint vector
    /// and limits are the same.
    ///
    /// Joint `k`'s motion is rewritten as `A_k RotZ(q) A_k^-1` (or `TransZ`), with `A_k` a
    /// rotation taking `z` onto the axis; the fixed transform between two motions,
    /// `A_{k-1}^-1 * (fixed joints) * origin_k * A_k`, becomes one fixed DH link where it is
    /// of DH form (rotation `RotX(alpha) RotZ(theta)` and translation `a x + d RotX(alpha) z`,
    /// as for a URDF written from a DH table) and three fixed links otherwise (a translation,
    /// then ZXZ Euler angles). The last transform goes into the tool point.
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] if the resulting table is rejected by
    /// [`DhChain::new`] (it is not for a valid chain).
    pub fn to_dh_chain(&self) -> Result<DhChain> {
        let mut links = Vec::with_capacity(4 * self.moving.len());
        // The fixed transform accumulated since the last motion, in that motion's DH frame.
        let mut pending = Isometry3::identity();
        for joint in &self.joints {
            pending *= joint.origin;
            if joint.kind == JointKind::Fixed {
                continue;
            }
            let align = rotation_z_onto(&joint.axis);
            push_fixed_links(&mut links, &(pending * align));
            links.push(match joint.kind {
                JointKind::Revolute => DhLink::revolute(0.0, 0.0, 0.0, 0.0),
                _ => DhLink::prismatic(0.0, 0.0, 0.0, 0.0),
            });
            pending = Isometry3::from_parts(Translation3::identity(), align.inverse());
        }
        DhChain::new(links, self.limits.clone(), pending * self.tool_point_m)
    }
}

/// A rotation taking `z` onto `axis` (the identity for `+z`, a half turn about `x` for `-z`).
fn rotation_z_onto(axis: &Unit<Vector3<f64>>) -> UnitQuaternion<f64> {
    let z = Vector3::z();
    let a = axis.into_inner();
    if a == z {
        return UnitQuaternion::identity();
    }
    if a == -z {
        return UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    }
    UnitQuaternion::rotation_between(&z, &a).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    })
}

/// Appends fixed DH links whose product is `t` (one link when `t` is of DH form).
fn push_fixed_links(links: &mut Vec<DhLink>, t: &Isometry3<f64>) {
    let r = t.rotation.to_rotation_matrix();
    let m = r.matrix();
    let p = t.translation.vector;
    let scale = 1.0 + p.norm();
    // DH form: R = RotX(alpha) RotZ(theta), so R's z column is (0, -sin alpha, cos alpha).
    if m[(0, 2)].abs() <= 1e-15 {
        let alpha = f64::atan2(-m[(1, 2)], m[(2, 2)]);
        let rz = Rotation3::from_axis_angle(&Vector3::x_axis(), -alpha) * r;
        let theta = f64::atan2(rz[(1, 0)], rz[(0, 0)]);
        let z_dir = Vector3::new(0.0, -alpha.sin(), alpha.cos());
        let d = p.dot(&z_dir);
        let link = DhLink::fixed(alpha, p.x, d, theta);
        let back = link.transform(0.0);
        let err_t = (back.translation.vector - p).norm();
        let err_r = back.rotation.angle_to(&t.rotation);
        if err_t <= 1e-15 * scale && err_r <= 1e-15 {
            links.push(link);
            return;
        }
    }
    // General: TransX(px) TransY(py) via RotX(-pi/2), back with RotX(pi/2) and TransZ(pz),
    // then R = RotZ(psi1) RotX(beta) RotZ(psi2) (ZXZ Euler angles).
    let (psi1, beta, psi2) = zxz_euler(&r);
    let half = std::f64::consts::FRAC_PI_2;
    links.push(DhLink::fixed(-half, p.x, p.y, 0.0));
    links.push(DhLink::fixed(half, 0.0, p.z, psi1));
    links.push(DhLink::fixed(beta, 0.0, 0.0, psi2));
}

/// `(psi1, beta, psi2)` with `R = RotZ(psi1) RotX(beta) RotZ(psi2)`.
fn zxz_euler(r: &Rotation3<f64>) -> (f64, f64, f64) {
    let m = r.matrix();
    // R = Rz(a) Rx(b) Rz(c): R[2][2] = cos b, R[0][2] = sin a sin b, R[1][2] = -cos a sin b,
    // R[2][0] = sin b sin c, R[2][1] = sin b cos c.
    let sb = (m[(0, 2)].powi(2) + m[(1, 2)].powi(2)).sqrt();
    let beta = f64::atan2(sb, m[(2, 2)]);
    if sb > 1e-12 {
        let a = f64::atan2(m[(0, 2)], -m[(1, 2)]);
        let c = f64::atan2(m[(2, 0)], m[(2, 1)]);
        (a, beta, c)
    } else if m[(2, 2)] > 0.0 {
        // beta = 0: R = Rz(a + c).
        (f64::atan2(m[(1, 0)], m[(0, 0)]), 0.0, 0.0)
    } else {
        // beta = pi: R = Rz(a) Rx(pi) Rz(c) = Rz(a - c) Rx(pi).
        (f64::atan2(m[(0, 1)], m[(0, 0)]), std::f64::consts::PI, 0.0)
    }
}
