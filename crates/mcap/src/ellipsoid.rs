//! The k-sigma ellipsoid of a position covariance as a Foxglove sphere primitive.
//!
//! With the eigen-decomposition `P = R diag(l_1, l_2, l_3) R^T` (`R` a rotation, its
//! columns the principal axes), the ellipsoid `{x : x^T P^-1 x = k^2}` has semi-axes
//! `k sqrt(l_i)` along the columns of `R`: a `SpherePrimitive` with orientation `R` (as a
//! quaternion) and size (diameters) `2 k sqrt(l_i)`.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

use crate::foxglove::{Color, Pose, Quaternion, SpherePrimitive, Vector3};

/// The number of standard deviations of the drawn ellipsoid.
pub const SIGMAS: f64 = 3.0;

/// The `sigmas`-sigma ellipsoid of `covariance_m2` (m^2) centred on `centre_m` (m), or
/// `None` when the covariance is not finite or not symmetric positive semi-definite within
/// rounding (a negative eigenvalue beyond `1e-12` of the largest): a wrong ellipsoid is not
/// drawn. Eigenvalues within rounding of zero give a flat ellipsoid.
pub fn ellipsoid(
    centre_m: [f64; 3],
    covariance_m2: &Matrix3<f64>,
    sigmas: f64,
    color: Color,
) -> Option<SpherePrimitive> {
    ellipsoid_near(centre_m, covariance_m2, sigmas, color, &mut None)
}

/// [`ellipsoid()`], its eigen-decomposition started from `axes` (the principal axes of an
/// earlier, nearby covariance: the last sample's), which then become this one's (`None`
/// when there is no ellipsoid). From nearby axes the Jacobi iteration needs about half the
/// sweeps, and the axes keep their order from sample to sample.
pub(crate) fn ellipsoid_near(
    centre_m: [f64; 3],
    covariance_m2: &Matrix3<f64>,
    sigmas: f64,
    color: Color,
    axes: &mut Option<Matrix3<f64>>,
) -> Option<SpherePrimitive> {
    let start = axes.take();
    if !covariance_m2.iter().all(|v| v.is_finite()) || !sigmas.is_finite() || sigmas <= 0.0 {
        return None;
    }
    let sym = (covariance_m2 + covariance_m2.transpose()) * 0.5;
    let (eigenvalues, mut r) = match start {
        Some(v0) => {
            let b = v0.transpose() * sym * v0;
            let (l, vb) = jacobi_eigen((b + b.transpose()) * 0.5);
            (l, orthonormal(&(v0 * vb)))
        }
        None => jacobi_eigen(sym),
    };
    let largest = eigenvalues.iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
    if eigenvalues.iter().any(|&l| l < -1e-12 * largest) {
        return None;
    }
    if r.determinant() < 0.0 {
        r.column_mut(2).neg_mut();
    }
    if r.iter().all(|v| v.is_finite()) {
        *axes = Some(r);
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let d = |l: f64| 2.0 * sigmas * l.max(0.0).sqrt();
    let size = Vector3 {
        x: d(eigenvalues[0]),
        y: d(eigenvalues[1]),
        z: d(eigenvalues[2]),
    };
    let quat = Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    };
    let ok = [size.x, size.y, size.z, quat.x, quat.y, quat.z, quat.w]
        .iter()
        .all(|v| v.is_finite());
    ok.then_some(SpherePrimitive {
        pose: Pose {
            position: centre_m.into(),
            orientation: quat,
        },
        size,
        color,
    })
}

/// `m`'s columns made orthonormal (Gram-Schmidt on the first two, the third their cross
/// product: a rotation), against the rounding that products of rotations accumulate.
fn orthonormal(m: &Matrix3<f64>) -> Matrix3<f64> {
    let c0 = m.column(0).normalize();
    let c1 = m.column(1) - c0 * c0.dot(&m.column(1));
    let c1 = c1.normalize();
    let c2 = c0.cross(&c1);
    Matrix3::from_columns(&[c0, c1, c2])
}

/// The eigenvalues and eigenvectors (the columns, orthonormal) of the symmetric `a`, by
/// cyclic Jacobi rotations until the off-diagonal part is below rounding of the diagonal
/// (a few sweeps for a 3x3 matrix; faster than the general QR algorithm, and as accurate).
fn jacobi_eigen(mut a: Matrix3<f64>) -> ([f64; 3], Matrix3<f64>) {
    let mut v = Matrix3::identity();
    for _ in 0..50 {
        let off = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
        let diag = a[(0, 0)].powi(2) + a[(1, 1)].powi(2) + a[(2, 2)].powi(2);
        if off <= 1e-32 * diag || off == 0.0 || !off.is_finite() {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = a[(p, q)];
            if apq == 0.0 {
                continue;
            }
            // The rotation that zeroes a_pq: t = tan(phi), the smaller root of
            // t^2 + 2 theta t - 1 = 0.
            let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
            let t = if theta.abs() > 1e150 {
                0.5 / theta
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let r = 3 - p - q; // the third index
            let (app, aqq) = (a[(p, p)], a[(q, q)]);
            let (arp, arq) = (a[(r, p)], a[(r, q)]);
            a[(p, p)] = app - t * apq;
            a[(q, q)] = aqq + t * apq;
            a[(p, q)] = 0.0;
            a[(q, p)] = 0.0;
            a[(r, p)] = c * arp - s * arq;
            a[(p, r)] = a[(r, p)];
            a[(r, q)] = s * arp + c * arq;
            a[(q, r)] = a[(r, q)];
            for k in 0..3 {
                let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                v[(k, p)] = c * vkp - s * vkq;
                v[(k, q)] = s * vkp + c * vkq;
            }
        }
    }
    ([a[(0, 0)], a[(1, 1)], a[(2, 2)]], v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3 as V3};

    const C: Color = Color {
        r: 1.0,
        g: 0.0,
        b: 0.0,
        a: 0.3,
    };

    /// Rebuilds `R diag((size/2k)^2) R^T` from the primitive.
    fn covariance_of(s: &SpherePrimitive, k: f64) -> Matrix3<f64> {
        let o = s.pose.orientation;
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
        let r = q.to_rotation_matrix().into_inner();
        let l = V3::new(s.size.x, s.size.y, s.size.z).map(|d| (d / (2.0 * k)).powi(2));
        r * Matrix3::from_diagonal(&l) * r.transpose()
    }

    #[test]
    fn a_diagonal_covariance_gives_six_sigma_diameters() {
        let p = Matrix3::from_diagonal(&V3::new(1e-6, 4e-6, 9e-6));
        let s = ellipsoid([1.0, 2.0, 3.0], &p, 3.0, C).unwrap();
        let mut sizes = [s.size.x, s.size.y, s.size.z];
        sizes.sort_by(f64::total_cmp);
        // 6 sigma: 6 mm, 12 mm, 18 mm; rounding of the eigen-solver only.
        for (got, want) in sizes.iter().zip([6e-3, 12e-3, 18e-3]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert_eq!(s.pose.position.x, 1.0);
        assert!((covariance_of(&s, 3.0) - p).norm() < 1e-18);
    }

    #[test]
    fn a_rotated_covariance_is_rebuilt_from_the_primitive() {
        let r = Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let p = r * Matrix3::from_diagonal(&V3::new(2e-6, 5e-7, 1e-8)) * r.transpose();
        let s = ellipsoid([0.0; 3], &p, 3.0, C).unwrap();
        // Relative to the largest variance: rounding of the eigen-solver only.
        assert!((covariance_of(&s, 3.0) - p).norm() < 1e-12 * 2e-6);
    }

    #[test]
    fn jacobi_rebuilds_random_and_nearly_degenerate_matrices() {
        let mut x = 7_u64;
        let mut u = || {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (x >> 11) as f64 / (1_u64 << 53) as f64 - 0.5
        };
        for k in 0..200 {
            let r = Rotation3::from_euler_angles(6.0 * u(), 6.0 * u(), 6.0 * u()).into_inner();
            let l = match k % 4 {
                0 => V3::new(u().abs(), u().abs(), u().abs()) * 1e-6,
                1 => V3::new(1e-6, 1e-6 * (1.0 + 1e-12), 3e-6),
                2 => V3::new(2e-6, 2e-6, 2e-6),
                _ => V3::new(1e-4, 1e-10, 0.0),
            };
            let p = r * Matrix3::from_diagonal(&l) * r.transpose();
            let p = (p + p.transpose()) * 0.5;
            let (values, v) = jacobi_eigen(p);
            let back = v * Matrix3::from_diagonal(&V3::from(values)) * v.transpose();
            assert!(
                (back - p).norm() <= 1e-14 * p.norm(),
                "{k}: {}",
                (back - p).norm()
            );
            assert!((v.transpose() * v - Matrix3::identity()).norm() < 1e-14);
            let mut got = values;
            let mut want = [l.x, l.y, l.z];
            got.sort_by(f64::total_cmp);
            want.sort_by(f64::total_cmp);
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() <= 1e-14 * p.norm(), "{k}: {g} vs {w}");
            }
        }
    }

    #[test]
    fn started_from_the_last_axes_the_ellipsoid_is_the_cold_one() {
        let mut axes = None;
        for k in 0..500 {
            let a = 0.01 * k as f64;
            let r = Rotation3::from_euler_angles(a, 0.3 - a, 2.0 * a).into_inner();
            let l = V3::new(2e-6 + 1e-6 * a.sin(), 5e-7, 1e-8 + 1e-9 * k as f64);
            let p = r * Matrix3::from_diagonal(&l) * r.transpose();
            let warm = ellipsoid_near([0.0; 3], &p, 3.0, C, &mut axes).unwrap();
            assert!(axes.is_some());
            assert!((covariance_of(&warm, 3.0) - p).norm() < 1e-12 * 3e-6, "{k}");
            let mut a = [warm.size.x, warm.size.y, warm.size.z];
            let cold = ellipsoid([0.0; 3], &p, 3.0, C).unwrap();
            let mut b = [cold.size.x, cold.size.y, cold.size.z];
            a.sort_by(f64::total_cmp);
            b.sort_by(f64::total_cmp);
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-12 * 1e-2, "{k}: {x} vs {y}");
            }
        }
        let mut p = Matrix3::identity();
        p[(1, 1)] = -1.0;
        assert!(ellipsoid_near([0.0; 3], &p, 3.0, C, &mut axes).is_none());
        assert!(axes.is_none());
    }

    #[test]
    fn no_ellipsoid_for_a_covariance_that_is_not_one() {
        let mut p = Matrix3::identity() * 1e-6;
        p[(1, 1)] = -1e-6;
        assert!(ellipsoid([0.0; 3], &p, 3.0, C).is_none());
        p[(1, 1)] = f64::NAN;
        assert!(ellipsoid([0.0; 3], &p, 3.0, C).is_none());
        assert!(ellipsoid([0.0; 3], &Matrix3::identity(), f64::NAN, C).is_none());
        // A zero covariance (a flat, degenerate case) is a point, not an error.
        let s = ellipsoid([0.0; 3], &Matrix3::zeros(), 3.0, C).unwrap();
        assert_eq!([s.size.x, s.size.y, s.size.z], [0.0; 3]);
    }
}
