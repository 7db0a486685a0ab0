//! End-effector orientation from three sender positions (Sec. 1.2).

use nalgebra::{Matrix3, Point3, Rotation3, Unit, UnitQuaternion, Vector3};

use crate::error::AcousticsError;

/// A frame attached to three senders: origin and orthonormal right-handed axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SenderFrame {
    /// Origin `P_o = (S1 + S2 + S3) / 3`, m.
    pub origin_m: Point3<f64>,
    /// Rotation whose columns are `o1, o2, o3` (frame axes in the base frame).
    pub rotation: Rotation3<f64>,
}

impl SenderFrame {
    /// The frame of Sec. 1.2 from sender positions `S1, S2, S3`:
    /// `P_o = (S1 + S2 + S3)/3`, `o1 = (S1 - S2)/|S1 - S2|`, `o2` the part of `S3 - S2`
    /// orthogonal to `o1`, normalized, and `o3 = o1 x o2`.
    ///
    /// The thesis prints `o2` from `S2 - (S2^T o1) o1`, which depends on where the base
    /// frame's origin is (it uses the position vector `S2` itself); Gram-Schmidt on the
    /// in-plane vector `S3 - S2` is the frame-independent form intended. Errors when the
    /// senders are (nearly) collinear.
    pub fn from_senders(
        s1: &Point3<f64>,
        s2: &Point3<f64>,
        s3: &Point3<f64>,
    ) -> Result<Self, AcousticsError> {
        let a = s1 - s2;
        let la = a.norm();
        let b = s3 - s2;
        let scale = la.max(b.norm());
        let o1 = a / la;
        let b_perp = b - o1 * b.dot(&o1);
        let lb = b_perp.norm();
        if !(la > 0.0) || !(lb > 1e-9 * scale) {
            return Err(AcousticsError::CollinearPoints {
                count: 3,
                thickness_m: if lb.is_finite() { lb } else { 0.0 },
                spread_m: scale,
            });
        }
        let o2 = b_perp / lb;
        let o3 = o1.cross(&o2);
        let m = Matrix3::from_columns(&[o1, o2, o3]);
        Ok(Self {
            origin_m: Point3::from((s1.coords + s2.coords + s3.coords) / 3.0),
            rotation: Rotation3::from_matrix_unchecked(m),
        })
    }

    /// The orientation as a unit quaternion (the four-number representation Sec. 1.2 suggests).
    pub fn quaternion(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_rotation_matrix(&self.rotation)
    }

    /// Axis `i` (0, 1, 2 for `o1, o2, o3`).
    ///
    /// # Panics
    /// If `i > 2`.
    pub fn axis(&self, i: usize) -> Unit<Vector3<f64>> {
        Unit::new_unchecked(self.rotation.matrix().column(i).into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_pose() {
        let body = [
            Point3::new(0.05, 0.0, 0.0),
            Point3::new(-0.05, 0.0, 0.0),
            Point3::new(0.0, 0.08, 0.0),
        ];
        let q = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.9);
        let t = Vector3::new(0.4, 0.15, -0.2);
        let w: Vec<Point3<f64>> = body.iter().map(|p| q * p + t).collect();
        let f = SenderFrame::from_senders(&w[0], &w[1], &w[2]).unwrap();
        let f0 = SenderFrame::from_senders(&body[0], &body[1], &body[2]).unwrap();
        // The frame moves with the body: R = q R0, origin = q o0 + t (to rounding, 1e-12).
        let r = q.to_rotation_matrix() * f0.rotation;
        assert!((r.matrix() - f.rotation.matrix()).abs().max() < 1e-12);
        assert!((f.origin_m - (q * f0.origin_m + t)).norm() < 1e-12);
        assert!((f.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
        assert!(f.quaternion().angle_to(&(q * f0.quaternion())) < 1e-9);
        assert!(SenderFrame::from_senders(&w[0], &w[1], &(w[0] + (w[1] - w[0]) * 2.0)).is_err());
    }
}
