//! Fixed-size dynamics of a chain of three revolute joints (a positioning arm: the PUMA's
//! joints 1-3 with the wrist locked, [`crate::puma560_positioning_arm`]), for the inner loop of
//! a simulation that evaluates them several thousand times per simulated second.
//!
//! The algorithms are those of [`DynamicChain`] (RNEA, Craig Sec. 6.5, (6.45)-(6.53); CRBA,
//! Featherstone 2008, Sec. 6.2), specialised to three links:
//!
//! * one `sin_cos` per joint per evaluation, shared by the bias torques and the inertia
//!   matrix of forward dynamics, and none for joint 1 when its angle cannot matter: the base
//!   is at rest, so link 1 sees only gravity, and when gravity lies along joint 1's axis
//!   (`alpha_0 = 0`, gravity along the base `z`, as for every arm standing on a floor) no
//!   result depends on `theta_1` (neither `M(q)` nor `c(q, qd) + g(q)`: the waist's angle is a
//!   symmetry of the arm);
//! * the outward pass starting from the base at rest (no products with its zero rates);
//! * the link rotation `R_{i-1,i} = RotX(alpha_{i-1}) RotZ(theta_i)` (Craig (3.6)) applied
//!   as two plane rotations (`R v`: 4 + 4 products instead of 9; `R I R^T` of a symmetric
//!   tensor: two plane similarities, 28 products instead of 54);
//! * `M(q) qdd = rhs` solved by the adjugate of `M(q)`, written out, with Cholesky's pivot
//!   test (Sylvester's minors).
//!
//! The results equal [`DynamicChain`]'s to rounding (`tests/arm3.rs`: 1e-12 relative on
//! random states). Units: rad, rad/s, rad/s^2, N m, kg m^2.

use nalgebra::{Matrix3, Vector3};
use ultrapose_kinematics::JointKind;

use crate::chain::{DynamicChain, JointFriction, LinkConst};
use crate::error::{DynamicsError, Result, check_vector};

/// As in [`DynamicChain::forward_dynamics`]: a Cholesky pivot at or below this fraction of
/// the largest diagonal entry of `M` counts as zero (a massless sub-chain).
const PIVOT_REL_TOL: f64 = 1e-13;

/// The dynamics of a [`DynamicChain`] of exactly three revolute joints, in fixed-size
/// arrays: no allocation, no workspace. Made by [`Arm3::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct Arm3 {
    links: [LinkConst; 3],
    /// `alpha_0 = 0` and gravity along the base `z`: `theta_1` does not enter (module docs).
    vertical_first: bool,
    friction: [JointFriction; 3],
    gravity_m_per_s2: Vector3<f64>,
}

/// `cos theta_i`, `sin theta_i` of the three joints at one `q`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Trig {
    c: [f64; 3],
    s: [f64; 3],
}

/// Largest joint step `|q_i - q0_i|` (rad) over which [`Arm3::angles_near`] moves the sines
/// and cosines by angle addition; a larger step takes `sin_cos`. Over 1/16 rad the Taylor
/// polynomials of `sin_cos_small` (to `d^9` and `d^10`) err by under `d^11 / 11! < 2e-21`.
pub const ANGLE_ADDITION_MAX_RAD: f64 = 0.0625;

/// `(sin d, cos d - 1)` for `|d| <=` [`ANGLE_ADDITION_MAX_RAD`], by their Taylor polynomials
/// to `d^9` and `d^10` (truncation error under 2e-21 there).
#[inline(always)]
fn sin_cos_small(d: f64) -> (f64, f64) {
    let d2 = d * d;
    let sin = d
        * (1.0
            + d2 * (-1.0 / 6.0
                + d2 * (1.0 / 120.0 + d2 * (-1.0 / 5040.0 + d2 * (1.0 / 362_880.0)))));
    let cos_m1 = d2
        * (-0.5
            + d2 * (1.0 / 24.0
                + d2 * (-1.0 / 720.0 + d2 * (1.0 / 40_320.0 - d2 * (1.0 / 3_628_800.0)))));
    (sin, cos_m1)
}

/// The joint angles `q` of an [`Arm3`] (rad) with the cosines and sines of `theta_i + q_i`
/// the recursions use: made by [`Arm3::angles`] (`sin_cos`) or, for a nearby `q`, by
/// [`Arm3::angles_near`] (angle addition), and passed to [`Arm3::rnea_at`] and
/// [`Arm3::forward_dynamics_at`]. A simulation whose integrator evaluates the dynamics at
/// several nearby `q` per step (the stages of Runge-Kutta) takes one `sin_cos` per joint per
/// step this way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm3Angles {
    q: [f64; 3],
    t: Trig,
    /// The joint offsets `theta_i` and `vertical_first` of the arm that made them: another
    /// arm's dynamics take `sin_cos` of `q` instead of using them.
    offsets: [f64; 3],
    vertical_first: bool,
}

impl Arm3Angles {
    /// The joint angles, rad.
    pub fn q(&self) -> [f64; 3] {
        self.q
    }
}

/// `R v` with `R = RotX(alpha) RotZ(theta)`.
#[inline(always)]
fn rot(l: &LinkConst, ct: f64, st: f64, v: &Vector3<f64>) -> Vector3<f64> {
    let (x, y) = (ct * v.x - st * v.y, st * v.x + ct * v.y);
    let (ca, sa) = (l.cos_alpha, l.sin_alpha);
    Vector3::new(x, ca * y - sa * v.z, sa * y + ca * v.z)
}

/// `R^T v` with `R = RotX(alpha) RotZ(theta)`.
#[inline(always)]
fn rot_t(l: &LinkConst, ct: f64, st: f64, v: &Vector3<f64>) -> Vector3<f64> {
    let (ca, sa) = (l.cos_alpha, l.sin_alpha);
    let (y, z) = (ca * v.y + sa * v.z, ca * v.z - sa * v.y);
    Vector3::new(ct * v.x + st * y, ct * y - st * v.x, z)
}

/// `R S R^T` for a symmetric `S` with `R = RotX(alpha) RotZ(theta)`: the similarity by
/// `RotZ(theta)` in the `xy` plane, then by `RotX(alpha)` in the `yz` plane (each: `xx' = c^2
/// xx - 2 c s xy + s^2 yy`, `yy' = s^2 xx + 2 c s xy + c^2 yy`, `xy' = c s (xx - yy) + (c^2 -
/// s^2) xy`, the third axis's column rotated as a vector).
#[inline(always)]
fn similarity(l: &LinkConst, ct: f64, st: f64, m: &Matrix3<f64>) -> Matrix3<f64> {
    let plane = |c: f64, s: f64, aa: f64, ab: f64, bb: f64| {
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let twice = 2.0 * cs * ab;
        (
            cc * aa - twice + ss * bb,
            ss * aa + twice + cc * bb,
            cs * (aa - bb) + (cc - ss) * ab,
        )
    };
    // RotZ(theta): (x, y) plane; z column (xz, yz) rotated as a vector.
    let (xx, yy, xy) = plane(ct, st, m[(0, 0)], m[(0, 1)], m[(1, 1)]);
    let (xz, yz) = (
        ct * m[(0, 2)] - st * m[(1, 2)],
        st * m[(0, 2)] + ct * m[(1, 2)],
    );
    let zz = m[(2, 2)];
    // RotX(alpha): (y, z) plane; x column (xy, xz) rotated as a vector.
    let (ca, sa) = (l.cos_alpha, l.sin_alpha);
    let (yy2, zz2, yz2) = plane(ca, sa, yy, yz, zz);
    let (xy2, xz2) = (ca * xy - sa * xz, sa * xy + ca * xz);
    Matrix3::new(xx, xy2, xz2, xy2, yy2, yz2, xz2, yz2, zz2)
}

/// Origin of frame `i` in frame `i-1`, m (Craig (3.6); revolute joint: `d` is constant).
#[inline(always)]
fn origin(l: &LinkConst) -> Vector3<f64> {
    Vector3::new(l.a_prev_m, -l.sin_alpha * l.d_m, l.cos_alpha * l.d_m)
}

impl Arm3 {
    /// The fixed-size dynamics of `chain`.
    ///
    /// # Errors
    /// [`DynamicsError::InvalidParameter`] unless `chain` has exactly three DH rows, all
    /// revolute joints.
    pub fn new(chain: &DynamicChain) -> Result<Self> {
        let ok = chain.links.len() == 3
            && chain
                .links
                .iter()
                .all(|l| l.kind == JointKind::Revolute && l.joint.is_some());
        if !ok {
            return Err(DynamicsError::InvalidParameter {
                field: "chain".into(),
                message: "must have exactly three rows, all revolute joints".into(),
            });
        }
        let f = chain.friction();
        let g = chain.gravity_m_per_s2();
        Ok(Self {
            links: [chain.links[0], chain.links[1], chain.links[2]],
            vertical_first: chain.links[0].sin_alpha == 0.0 && g.x == 0.0 && g.y == 0.0,
            friction: [f[0], f[1], f[2]],
            gravity_m_per_s2: chain.gravity_m_per_s2(),
        })
    }

    #[inline(always)]
    fn trig(&self, q: &[f64; 3]) -> Trig {
        let mut t = Trig {
            c: [0.0; 3],
            s: [0.0; 3],
        };
        let first = usize::from(self.vertical_first);
        // Joint 1 skipped: its rotation then acts only on gravity along its own axis.
        t.c[0] = 1.0;
        let cos_sin = t.c.iter_mut().zip(t.s.iter_mut());
        for ((l, &qi), (c, s)) in self.links.iter().zip(q).zip(cos_sin).skip(first) {
            (*s, *c) = (l.theta_rad + qi).sin_cos();
        }
        t
    }

    /// The cosines and sines at `q` (rad), one `sin_cos` per joint whose angle matters.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] for a non-finite `q`.
    pub fn angles(&self, q: &[f64; 3]) -> Result<Arm3Angles> {
        check_vector("q", q, 3)?;
        Ok(Arm3Angles {
            q: *q,
            t: self.trig(q),
            offsets: self.offsets(),
            vertical_first: self.vertical_first,
        })
    }

    /// The cosines and sines at `q` (rad) from those at a nearby `near`: per joint, with
    /// `d = q_i - near_i`, `sin(x + d) = sin x + (sin x (cos d - 1) + cos x sin d)` and
    /// `cos(x + d) = cos x + (cos x (cos d - 1) - sin x sin d)`, `sin d` and `cos d - 1` by
    /// their Taylor polynomials, when `|d| <=` [`ANGLE_ADDITION_MAX_RAD`]; `sin_cos` of
    /// `theta_i + q_i` otherwise. Equal to [`Arm3::angles`] to a few units in the last place
    /// (the addition's rounding; `tests/arm3.rs`): no `sin_cos` for the small joint steps of an
    /// integrator's stages.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] for a non-finite `q`.
    #[inline(always)]
    pub fn angles_near(&self, near: &Arm3Angles, q: &[f64; 3]) -> Result<Arm3Angles> {
        if !all_finite(q) {
            check_vector("q", q, 3)?;
        }
        if !self.made(near) {
            return self.angles(q);
        }
        let mut t = near.t;
        let first = usize::from(self.vertical_first);
        for (i, (&qi, &near_qi)) in q.iter().zip(&near.q).enumerate().skip(first) {
            let d = qi - near_qi;
            if d.abs() <= ANGLE_ADDITION_MAX_RAD {
                let (sd, cd_m1) = sin_cos_small(d);
                let (c, s) = (near.t.c[i], near.t.s[i]);
                t.s[i] = s + (s * cd_m1 + c * sd);
                t.c[i] = c + (c * cd_m1 - s * sd);
            } else {
                (t.s[i], t.c[i]) = (self.links[i].theta_rad + qi).sin_cos();
            }
        }
        Ok(Arm3Angles { q: *q, t, ..*near })
    }

    fn offsets(&self) -> [f64; 3] {
        self.links.map(|l| l.theta_rad)
    }

    /// True when `angles` were made by an arm with this one's joint offsets and first joint.
    #[inline(always)]
    fn made(&self, angles: &Arm3Angles) -> bool {
        angles.offsets == self.offsets() && angles.vertical_first == self.vertical_first
    }

    /// The cosines and sines of `angles`, recomputed when another arm made them.
    #[inline(always)]
    fn trig_of(&self, angles: &Arm3Angles) -> Trig {
        if self.made(angles) {
            angles.t
        } else {
            self.trig(&angles.q)
        }
    }

    /// The RNEA's two passes (as `DynamicChain::rnea`, revolute joints only).
    #[inline(always)]
    fn recursion(&self, t: &Trig, qd: &[f64; 3], qdd: &[f64; 3]) -> [f64; 3] {
        let mut w = Vector3::zeros();
        let mut wd = Vector3::zeros();
        let mut vd = -self.gravity_m_per_s2;
        let mut force = [Vector3::zeros(); 3];
        let mut moment = [Vector3::zeros(); 3];
        for (i, l) in self.links.iter().enumerate() {
            let (ct, st) = (t.c[i], t.s[i]);
            if i == 0 {
                // The base is at rest: w_in = wd_in = 0, only gravity moves into frame 1.
                vd = rot_t(l, ct, st, &vd);
                w = Vector3::new(0.0, 0.0, qd[0]);
                wd = Vector3::new(0.0, 0.0, qdd[0]);
            } else {
                let p = origin(l);
                let vd_new = rot_t(l, ct, st, &(wd.cross(&p) + w.cross(&w.cross(&p)) + vd));
                let w_in = rot_t(l, ct, st, &w);
                let wd_in = rot_t(l, ct, st, &wd);
                w = Vector3::new(w_in.x, w_in.y, w_in.z + qd[i]);
                wd = Vector3::new(
                    wd_in.x + w_in.y * qd[i],
                    wd_in.y - w_in.x * qd[i],
                    wd_in.z + qdd[i],
                );
                vd = vd_new;
            }
            let c = l.com_m;
            let ic = l.inertia_c;
            let vc = wd.cross(&c) + w.cross(&w.cross(&c)) + vd;
            force[i] = vc * l.mass_kg;
            moment[i] = ic * wd + w.cross(&(ic * w));
        }
        let mut tau = [0.0; 3];
        let (mut f_next, mut n_next) = (Vector3::zeros(), Vector3::zeros());
        for i in (0..3).rev() {
            let (big_f, big_n) = (force[i], moment[i]);
            let c = self.links[i].com_m;
            let (f_child, n_child, p_child) = if i < 2 {
                let l = &self.links[i + 1];
                let (ct, st) = (t.c[i + 1], t.s[i + 1]);
                (rot(l, ct, st, &f_next), rot(l, ct, st, &n_next), origin(l))
            } else {
                (Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
            };
            let f = f_child + big_f;
            let m = big_n + n_child + c.cross(&big_f) + p_child.cross(&f_child);
            tau[i] = m.z;
            (f_next, n_next) = (f, m);
        }
        tau
    }

    /// The CRBA (as `DynamicChain::inertia_matrix`, revolute joints only), written out for
    /// three links: the composite body of links 2-3 enters only `M_11` (its inertia about
    /// joint 1's axis), so of its move into frame 1 only the `zz` entry is formed; the
    /// columns of `M` are the same operations as the general loop's.
    #[inline(always)]
    fn inertia(&self, t: &Trig) -> Matrix3<f64> {
        let [l0, l1, l2] = &self.links;
        let (c1, s1, c2, s2) = (t.c[1], t.s[1], t.c[2], t.s[2]);
        let (p1, p2) = (origin(l1), origin(l2));
        // Link 3 into frame 2: R I R^T - (rh p^T + p rh^T + m p p^T) + (2 p.rh + m p.p) 1.
        let m3 = l2.mass_kg;
        let rh = rot(l2, c2, s2, &l2.first_moment);
        let diag = 2.0 * p2.dot(&rh) + m3 * p2.norm_squared();
        let mp = p2 * m3;
        let sim = similarity(l2, c2, s2, &l2.inertia_origin);
        let moved = |k: usize, c: usize| {
            let v = sim[(k, c)] - (rh[k] * p2[c] + p2[k] * rh[c] + mp[k] * p2[c]);
            if k == c { v + diag } else { v }
        };
        let io = &l1.inertia_origin;
        // The composite of links 2-3 about the origin of frame 2 (symmetric).
        let (xx, xy, xz) = (
            io[(0, 0)] + moved(0, 0),
            io[(0, 1)] + moved(0, 1),
            io[(0, 2)] + moved(0, 2),
        );
        let (yy, yz, zz) = (
            io[(1, 1)] + moved(1, 1),
            io[(1, 2)] + moved(1, 2),
            io[(2, 2)] + moved(2, 2),
        );
        let first2 = l1.first_moment + (rh + mp);
        let m23 = l1.mass_kg + m3;
        // Links 2-3 into frame 1, the zz entry only (`similarity`'s two plane steps).
        let rh1 = rot(l1, c1, s1, &first2);
        let diag1 = 2.0 * p1.dot(&rh1) + m23 * p1.norm_squared();
        let mp1 = p1 * m23;
        let (cc, ss, cs) = (c1 * c1, s1 * s1, c1 * s1);
        let yy_z = ss * xx + 2.0 * cs * xy + cc * yy;
        let yz_z = s1 * xz + c1 * yz;
        let (ca, sa) = (l1.cos_alpha, l1.sin_alpha);
        let (cca, ssa, csa) = (ca * ca, sa * sa, ca * sa);
        let zz_sim = ssa * yy_z + 2.0 * csa * yz_z + cca * zz;
        let zz_moved = zz_sim - (rh1.z * p1.z + p1.z * rh1.z + mp1.z * p1.z) + diag1;
        let mut out = Matrix3::zeros();
        out[(0, 0)] = l0.inertia_origin[(2, 2)] + zz_moved;
        // Column 2: the composite of links 2-3 about joint 2's axis, moved into frame 1.
        out[(1, 1)] = zz;
        let f = Vector3::new(-first2.y, first2.x, 0.0);
        let nm = Vector3::new(xz, yz, zz);
        let f = rot(l1, c1, s1, &f);
        let nm = rot(l1, c1, s1, &nm) + p1.cross(&f);
        out[(1, 0)] = nm.z;
        out[(0, 1)] = nm.z;
        // Column 3: link 3 about joint 3's axis, moved into frames 2 and 1.
        let i3 = &l2.inertia_origin;
        out[(2, 2)] = i3[(2, 2)];
        let f = Vector3::new(-l2.first_moment.y, l2.first_moment.x, 0.0);
        let nm = Vector3::new(i3[(0, 2)], i3[(1, 2)], i3[(2, 2)]);
        let f = rot(l2, c2, s2, &f);
        let nm = rot(l2, c2, s2, &nm) + p2.cross(&f);
        out[(2, 1)] = nm.z;
        out[(1, 2)] = nm.z;
        let f = rot(l1, c1, s1, &f);
        let nm = rot(l1, c1, s1, &nm) + p1.cross(&f);
        out[(2, 0)] = nm.z;
        out[(0, 2)] = nm.z;
        out
    }

    /// Rigid-body inverse dynamics `tau = M(q) qdd + c(q, qd) + g(q)` (thesis (2.2), no
    /// friction), N m: [`DynamicChain::rnea`] for three revolute joints.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] for a non-finite argument; [`DynamicsError::Overflow`]
    /// when a torque is not finite.
    pub fn rnea(&self, q: &[f64; 3], qd: &[f64; 3], qdd: &[f64; 3]) -> Result<[f64; 3]> {
        let angles = self.angles(q)?;
        self.rnea_at(&angles, qd, qdd)
    }

    /// [`Arm3::rnea`] at the joint angles `angles` (made by [`Arm3::angles`] or
    /// [`Arm3::angles_near`]).
    ///
    /// # Errors
    /// As [`Arm3::rnea`].
    pub fn rnea_at(&self, angles: &Arm3Angles, qd: &[f64; 3], qdd: &[f64; 3]) -> Result<[f64; 3]> {
        if !all_finite(qd) || !all_finite(qdd) {
            check_vector("qd", qd, 3)?;
            check_vector("qdd", qdd, 3)?;
        }
        let tau = self.recursion(&self.trig_of(angles), qd, qdd);
        finite("tau", tau)
    }

    /// The joint-space inertia matrix `M(q)`, kg m^2: [`DynamicChain::inertia_matrix`] for
    /// three revolute joints.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] for a non-finite `q`; [`DynamicsError::Overflow`] when an
    /// entry is not finite.
    pub fn inertia_matrix(&self, q: &[f64; 3]) -> Result<Matrix3<f64>> {
        check_vector("q", q, 3)?;
        let m = self.inertia(&self.trig(q));
        if m.iter().all(|v| v.is_finite()) {
            Ok(m)
        } else {
            Err(DynamicsError::Overflow {
                what: "inertia matrix",
            })
        }
    }

    /// The joint accelerations `qdd = M(q)^-1 (tau - c(q, qd) - g(q) - tau_f(qd))`, rad/s^2,
    /// under the applied torques `tau` (N m), the chain's friction included:
    /// [`DynamicChain::forward_dynamics`] for three revolute joints. One `sin_cos` per joint
    /// serves the bias torques and `M(q)`.
    ///
    /// # Errors
    /// [`DynamicsError::SingularInertia`] when `M(q)` is not positive definite to working
    /// precision; [`DynamicsError::NonFinite`] for a non-finite argument;
    /// [`DynamicsError::Overflow`] when the result is not finite.
    pub fn forward_dynamics(
        &self,
        q: &[f64; 3],
        qd: &[f64; 3],
        tau: &[f64; 3],
    ) -> Result<[f64; 3]> {
        let angles = self.angles(q)?;
        self.forward_dynamics_at(&angles, qd, tau)
    }

    /// [`Arm3::forward_dynamics`] at the joint angles `angles` (made by [`Arm3::angles`] or
    /// [`Arm3::angles_near`]).
    ///
    /// # Errors
    /// As [`Arm3::forward_dynamics`].
    pub fn forward_dynamics_at(
        &self,
        angles: &Arm3Angles,
        qd: &[f64; 3],
        tau: &[f64; 3],
    ) -> Result<[f64; 3]> {
        if !all_finite(qd) || !all_finite(tau) {
            check_vector("qd", qd, 3)?;
            check_vector("tau", tau, 3)?;
        }
        let t = &self.trig_of(angles);
        let bias = self.recursion(t, qd, &[0.0; 3]);
        let mut rhs = [0.0; 3];
        for i in 0..3 {
            rhs[i] = tau[i] - bias[i] - self.friction[i].torque(qd[i]);
        }
        let m = self.inertia(t);
        finite("qdd", spd_solve3(&m, &rhs)?)
    }
}

/// True when every entry is finite (the fast path before [`check_vector`]'s error).
#[inline(always)]
fn all_finite(v: &[f64; 3]) -> bool {
    v[0].is_finite() && v[1].is_finite() && v[2].is_finite()
}

fn finite(what: &'static str, v: [f64; 3]) -> Result<[f64; 3]> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(DynamicsError::Overflow { what })
    }
}

/// Solves `M x = b` for a symmetric positive definite 3 x 3 `M` by its adjugate: `x = adj(M)
/// b / det M`, the six cofactors and the determinant independent products, one division.
/// The leading principal minors `m00`, `C22 = m00 m11 - m01^2` and `det M` give Cholesky's
/// pivots `m00`, `C22 / m00`, `det M / C22` (Sylvester), tested as by
/// [`DynamicChain::forward_dynamics`]. Chosen over the Cholesky factor for its latency (no chain
/// of square roots and divisions, a fifth of a forward dynamics); its error is that of
/// Cholesky's for a well-conditioned `M`, `cond(M)` units in the last place (`tests/arm3.rs`
/// checks the backward error against the general recursions to 1e-12).
///
/// # Errors
/// [`DynamicsError::SingularInertia`] for a pivot at or below [`PIVOT_REL_TOL`] of the
/// largest diagonal entry (or NaN), with the pivot's index and value.
#[inline(always)]
fn spd_solve3(m: &Matrix3<f64>, b: &[f64; 3]) -> Result<[f64; 3]> {
    let (a, ab, ac) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (d, e, f) = (m[(1, 1)], m[(1, 2)], m[(2, 2)]);
    let c00 = d * f - e * e;
    let c01 = ac * e - ab * f;
    let c02 = ab * e - ac * d;
    let c11 = a * f - ac * ac;
    let c12 = ab * ac - a * e;
    let c22 = a * d - ab * ab;
    let det = a * c00 + ab * c01 + ac * c02;
    let scale = a.abs().max(d.abs()).max(f.abs());
    let tol = PIVOT_REL_TOL * scale;
    // Cholesky's pivots s_j > tol, multiplied through by the positive minors before them.
    if !(a > tol) {
        return Err(DynamicsError::SingularInertia { pivot: 0, value: a });
    }
    if !(c22 > tol * a) {
        return Err(DynamicsError::SingularInertia {
            pivot: 1,
            value: c22 / a,
        });
    }
    if !(det > tol * c22) {
        return Err(DynamicsError::SingularInertia {
            pivot: 2,
            value: det / c22,
        });
    }
    let inv = 1.0 / det;
    let x0 = (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv;
    let x1 = (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv;
    let x2 = (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv;
    Ok([x0, x1, x2])
}
