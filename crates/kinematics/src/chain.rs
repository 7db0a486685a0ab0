//! What the modified-DH chain (the `dh` module) and the URDF joint chain (`serial_chain`)
//! share: the joint-vector check, the frame recursion
//! `F_k = F_{k-1} T_k(q_k)` (thesis App. B for the DH form) and the damped least-squares
//! inverse kinematics of the tool position. One implementation, so that the two chains give
//! the same answers for the same transforms, bit for bit.

use nalgebra::{DVector, Isometry3, Matrix3, Matrix3xX, Point3};

use crate::error::{KinematicsError, Result, check_finite};
use crate::limits::JointLimits;

/// Options of the numerical inverse kinematics (`DhChain::inverse_position`,
/// `SerialChain::inverse_position`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Stop when the position residual is below this, m.
    pub tolerance_m: f64,
    /// Give up after this many iterations.
    pub max_iterations: usize,
    /// Initial damping of the damped least squares step, m.
    pub initial_damping_m: f64,
    /// Further starts tried when the descent from the given start stalls (0: none). Damped
    /// least squares stalls where the gradient `J^T e` vanishes with `e != 0`: on a singular
    /// surface (the PUMA's shoulder cylinder and stretched elbow) with the residual along the
    /// lost direction. Restart `k` of `n` starts from a deterministic point (a Halton
    /// sequence) in a box around the start whose half-width is `k / n` of each joint's half
    /// range (`pi` for an unlimited joint), so the nearer starts, and the solution branch of
    /// the start, come first.
    pub restarts: usize,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            tolerance_m: 1e-10,
            max_iterations: 200,
            initial_damping_m: 1e-3,
            restarts: 8,
        }
    }
}

/// One link or joint of a chain: whether it takes a joint variable, and its transform from
/// the previous frame at joint value `q` (rad or m; ignored without a variable).
pub(crate) trait ChainLink {
    /// Takes a joint variable (revolute or prismatic).
    fn moves(&self) -> bool;
    /// `T_k(q)`, previous frame to this one.
    fn transform(&self, q: f64) -> Isometry3<f64>;
}

/// `q` has `expected` values, all finite.
///
/// # Errors
/// [`KinematicsError::JointCount`] or [`KinematicsError::NonFinite`].
pub(crate) fn check_joint_vector(expected: usize, q: &[f64]) -> Result<()> {
    if q.len() != expected {
        return Err(KinematicsError::JointCount {
            expected,
            got: q.len(),
        });
    }
    check_finite("joint value", q)
}

/// The frame recursion: calls `each(k, F_k)` for every link `k` (base frame; fixed links take
/// no value of `q`) and returns the last frame, the identity for no links. No allocation.
/// `q` must have one value per moving link ([`check_joint_vector`]).
pub(crate) fn walk_frames<L: ChainLink>(
    links: &[L],
    q: &[f64],
    mut each: impl FnMut(usize, &Isometry3<f64>),
) -> Isometry3<f64> {
    let mut pose = Isometry3::identity();
    let mut j = 0;
    for (k, link) in links.iter().enumerate() {
        let qi = if link.moves() {
            j += 1;
            q[j - 1]
        } else {
            0.0
        };
        pose *= link.transform(qi);
        each(k, &pose);
    }
    pose
}

/// Writes `F_1 ..= F_n` into `out` after checking `q` (`joint_count` values) and `out`'s
/// length.
///
/// # Errors
/// As [`check_joint_vector`]; [`KinematicsError::InvalidParameter`] for a wrong `out`.
pub(crate) fn frames_into<L: ChainLink>(
    links: &[L],
    joint_count: usize,
    q: &[f64],
    out: &mut [Isometry3<f64>],
) -> Result<()> {
    check_joint_vector(joint_count, q)?;
    if out.len() != links.len() {
        return Err(KinematicsError::InvalidParameter {
            field: "out".into(),
            message: format!("needs {} frames, got {}", links.len(), out.len()),
        });
    }
    walk_frames(links, q, |k, pose| out[k] = *pose);
    Ok(())
}

/// Damped least-squares (Levenberg-Marquardt with adaptive damping) inverse kinematics of the
/// tool position from `q0`, every iterate projected into `limits` (the limiter `L_Q`):
/// `dq = J^T (J J^T + lambda^2 I)^-1 e`, `e = target - p(q)`; lambda halves after an accepted
/// step and doubles after a rejected one. When the descent from `q0` stalls, up to
/// [`IkOptions::restarts`] further starts near `q0` are tried (see there); the first that
/// converges is returned. `position` and `jacobian` are the chain's tool position (m) and
/// 3 x n position Jacobian.
///
/// # Errors
/// [`KinematicsError::NotConverged`] with the iterations of all starts and the smallest
/// residual reached; [`KinematicsError::JointLimit`] when `q0` is outside the limits; input
/// errors of [`check_joint_vector`] and of `position` / `jacobian`.
pub(crate) fn inverse_position(
    target_m: &Point3<f64>,
    q0: &[f64],
    limits: &JointLimits,
    options: &IkOptions,
    position: impl Fn(&[f64]) -> Result<Point3<f64>>,
    jacobian: impl Fn(&[f64]) -> Result<Matrix3xX<f64>>,
) -> Result<DVector<f64>> {
    check_finite("target position", target_m.coords.as_slice())?;
    check_joint_vector(limits.len(), q0)?;
    limits.check(q0)?;
    let mut iterations = 0;
    let mut best_residual = f64::INFINITY;
    let mut start = DVector::from_column_slice(q0);
    for restart in 0..=options.restarts {
        if restart > 0 {
            restart_point(q0, limits, restart, options.restarts, start.as_mut_slice());
        }
        match descend(
            target_m,
            start.clone(),
            limits,
            options,
            &position,
            &jacobian,
        )? {
            Descent::Converged(q) => return Ok(q),
            Descent::Stalled {
                iterations: used,
                residual_m,
            } => {
                iterations += used;
                best_residual = best_residual.min(residual_m);
            }
        }
    }
    Err(KinematicsError::NotConverged {
        iterations,
        residual_m: best_residual,
        tolerance_m: options.tolerance_m,
    })
}

/// How one damped least-squares descent ended.
enum Descent {
    Converged(DVector<f64>),
    Stalled { iterations: usize, residual_m: f64 },
}

/// One damped least-squares descent from `q` (inside `limits`), see [`inverse_position`].
fn descend(
    target_m: &Point3<f64>,
    mut q: DVector<f64>,
    limits: &JointLimits,
    options: &IkOptions,
    position: &impl Fn(&[f64]) -> Result<Point3<f64>>,
    jacobian: &impl Fn(&[f64]) -> Result<Matrix3xX<f64>>,
) -> Result<Descent> {
    let mut residual = target_m - position(q.as_slice())?;
    let mut lambda = options.initial_damping_m;
    for iteration in 0..options.max_iterations {
        if residual.norm() <= options.tolerance_m {
            return Ok(Descent::Converged(q));
        }
        let jac = jacobian(q.as_slice())?;
        let jjt = &jac * jac.transpose() + Matrix3::identity() * (lambda * lambda);
        let Some(chol) = jjt.cholesky() else {
            lambda *= 2.0;
            continue;
        };
        let step = jac.transpose() * chol.solve(&residual);
        let mut candidate = &q + step;
        limits.limit_in_place(candidate.as_mut_slice());
        let candidate_residual = target_m - position(candidate.as_slice())?;
        if candidate_residual.norm() < residual.norm() {
            q = candidate;
            residual = candidate_residual;
            lambda = (lambda * 0.5).max(1e-12);
        } else {
            lambda *= 2.0;
            if lambda > 1e6 {
                return Ok(Descent::Stalled {
                    iterations: iteration + 1,
                    residual_m: residual.norm(),
                });
            }
        }
    }
    if residual.norm() <= options.tolerance_m {
        return Ok(Descent::Converged(q));
    }
    Ok(Descent::Stalled {
        iterations: options.max_iterations,
        residual_m: residual.norm(),
    })
}

/// Start `k` of `n` restarts: `q0 + (2 u - 1) w` limited to `limits`, with `u` the `k`-th
/// point of the Halton sequence (bases 2, 3, 5, ...; deterministic, evenly spread) and `w`
/// `k / n` of each joint's half range (`pi` where a limit is infinite).
fn restart_point(q0: &[f64], limits: &JointLimits, k: usize, n: usize, out: &mut [f64]) {
    const PRIMES: [usize; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];
    let fraction = k as f64 / n as f64;
    for (j, value) in out.iter_mut().enumerate() {
        let span = limits.upper()[j] - limits.lower()[j];
        let half_range = if span.is_finite() {
            0.5 * span
        } else {
            std::f64::consts::PI
        };
        let u = radical_inverse(k, PRIMES[j % PRIMES.len()]);
        *value = q0[j] + (2.0 * u - 1.0) * fraction * half_range;
    }
    limits.limit_in_place(out);
}

/// The van der Corput radical inverse of `k` in `base`, in [0, 1).
fn radical_inverse(mut k: usize, base: usize) -> f64 {
    let (mut value, mut scale) = (0.0, 1.0 / base as f64);
    while k > 0 {
        value += (k % base) as f64 * scale;
        k /= base;
        scale /= base as f64;
    }
    value
}
