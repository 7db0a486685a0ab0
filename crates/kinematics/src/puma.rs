//! The PUMA 600 positioning arm (joints 1-3, wrist centre) in closed form.
//!
//! Frames are Craig's modified-DH frames of the PUMA (thesis App. B; docs/reproduction.md):
//!
//! | link | alpha_{i-1} | a_{i-1}       | d_i           | theta_i |
//! |------|-------------|---------------|---------------|---------|
//! | 1    | 0           | 0             | 0             | q1      |
//! | 2    | -90 deg     | 0             | 0             | q2      |
//! | 3    | 0           | a2 = 0.432 m  | d3 = 0.149 m  | q3      |
//! | 4    | -90 deg     | a3 = 0.020 m  | d4 = 0.432 m  | (q4)    |
//!
//! The moving sender is the origin of frame 4 (the wrist centre), whose position is
//!
//! ```text
//! r = a2 c2 + a3 c23 - d4 s23,  x = c1 r - d3 s1,  y = s1 r + d3 c1,  z = -a3 s23 - a2 s2 - d4 c23
//! ```
//!
//! `r` is the signed reach in the arm plane. In complex form, with `L = sqrt(a3^2 + d4^2)` and
//! `beta = atan2(d4, a3)`, the arm plane point `w = r - i z = e^{i q2} (a2 + L e^{i (q3 + beta)})`,
//! which gives the closed-form inverse below.
//!
//! ## Configurations (thesis Sec. 2.1.4)
//!
//! * **Arm**: looking along the reach direction with `z` up, the upper arm sits beside the
//!   shoulder at the offset `d3` (along `y_1`). *Left arm* is `r > 0` (the offset is on the
//!   left of the reach), *right arm* is `r < 0`. The boundary `r = 0`, the wrist on the
//!   cylinder `x^2 + y^2 = d3^2` (radius `|d3|`; a robot file may give `d3 < 0`, the offset
//!   on the other side), is the shoulder singularity.
//! * **Elbow**: *up* when the elbow (origin of frame 3) is above the shoulder-wrist line. The
//!   signed area of the triangle is `a2 L sin(q3 + beta)`, so elbow up is
//!   `sign(r) sin(q3 + beta) > 0`; `sin(q3 + beta) = 0` (arm stretched or folded) is the elbow
//!   singularity.
//!
//! ## Kinematic errors (thesis Table 8.2)
//!
//! `p1` is added to the shoulder offset `d3`, `p2` to the upper arm `a2`, `p3` to the lower arm
//! `d4`; `p4..p6` are offsets added to the measured `q1..q3`, so the true robot at measured
//! joints `q` is the nominal geometry plus `p1..p3` at the joint angles `q + (p4, p5, p6)`.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, Point3, Vector3};

pub use crate::configuration::{Arm, Configuration, Elbow};
use crate::dh::{DhChain, DhLink};
use crate::error::{KinematicsError, Result, check_finite, length, number};
use crate::limits::JointLimits;

/// Link lengths of the positioning arm, metres (Craig's names; thesis App. B names them
/// `b2 = d3`, `a3 = a2`, `a4 = a3`, `b4 = d4`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PumaGeometry {
    /// Upper arm length `a2`, m.
    pub a2_m: f64,
    /// Elbow offset `a3`, m.
    pub a3_m: f64,
    /// Shoulder offset `d3`, m.
    pub d3_m: f64,
    /// Lower arm length `d4`, m.
    pub d4_m: f64,
}

impl PumaGeometry {
    /// Nominal PUMA 600 values of thesis App. B: a2 = 432 mm, a3 = 20 mm, d3 = 149 mm, d4 = 432 mm.
    pub const NOMINAL: Self = Self {
        a2_m: 0.432,
        a3_m: 0.020,
        d3_m: 0.149,
        d4_m: 0.432,
    };

    /// Lower arm length from the elbow axis to the wrist centre, `L = sqrt(a3^2 + d4^2)`, m.
    pub fn lower_arm_m(&self) -> f64 {
        self.a3_m.hypot(self.d4_m)
    }

    /// Angle `beta = atan2(d4, a3)` of the lower arm in frame 3, rad.
    pub fn beta_rad(&self) -> f64 {
        self.d4_m.atan2(self.a3_m)
    }

    fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("a2_m", self.a2_m),
            ("a3_m", self.a3_m),
            ("d3_m", self.d3_m),
            ("d4_m", self.d4_m),
        ] {
            if !v.is_finite() {
                return Err(KinematicsError::InvalidParameter {
                    field: name.into(),
                    message: "must be finite".into(),
                });
            }
        }
        if self.a2_m <= 0.0 || self.lower_arm_m() <= 0.0 {
            return Err(KinematicsError::InvalidParameter {
                field: "a2_m, a3_m, d4_m".into(),
                message: "the upper arm a2 and the lower arm sqrt(a3^2 + d4^2) must be > 0 m"
                    .into(),
            });
        }
        Ok(())
    }
}

/// Kinematic error parameters `p1..p6` of thesis Table 8.2.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KinematicErrorParams {
    /// `p1`: added to the shoulder offset `d3`, m.
    pub shoulder_offset_m: f64,
    /// `p2`: added to the upper arm `a2`, m.
    pub upper_arm_m: f64,
    /// `p3`: added to the lower arm `d4`, m.
    pub lower_arm_m: f64,
    /// `p4..p6`: offsets added to the measured `q1..q3`, rad.
    pub joint_offsets_rad: [f64; 3],
}

impl KinematicErrorParams {
    /// No error: the true robot is the nominal one.
    pub const NONE: Self = Self {
        shoulder_offset_m: 0.0,
        upper_arm_m: 0.0,
        lower_arm_m: 0.0,
        joint_offsets_rad: [0.0; 3],
    };

    /// KP1 of thesis Table 8.2: (2.0 mm, 2.0 mm, 2.0 mm, 0.3 deg, 0.2 deg, 0.1 deg).
    pub fn kp1() -> Self {
        Self::from_table(2.0, 2.0, 2.0, 0.3, 0.2, 0.1)
    }

    /// KP2 of thesis Table 8.2: (-2.5 mm, 2.0 mm, 2.5 mm, 0.2 deg, -0.4 deg, -0.2 deg).
    pub fn kp2() -> Self {
        Self::from_table(-2.5, 2.0, 2.5, 0.2, -0.4, -0.2)
    }

    /// From the units of Table 8.2: `p1..p3` in mm, `p4..p6` in degrees.
    pub fn from_table(
        p1_mm: f64,
        p2_mm: f64,
        p3_mm: f64,
        p4_deg: f64,
        p5_deg: f64,
        p6_deg: f64,
    ) -> Self {
        Self {
            shoulder_offset_m: p1_mm * 1e-3,
            upper_arm_m: p2_mm * 1e-3,
            lower_arm_m: p3_mm * 1e-3,
            joint_offsets_rad: [
                p4_deg.to_radians(),
                p5_deg.to_radians(),
                p6_deg.to_radians(),
            ],
        }
    }

    /// The six values in the order `p1..p6` (m, m, m, rad, rad, rad).
    pub fn as_array(&self) -> [f64; 6] {
        let [p4, p5, p6] = self.joint_offsets_rad;
        [
            self.shoulder_offset_m,
            self.upper_arm_m,
            self.lower_arm_m,
            p4,
            p5,
            p6,
        ]
    }

    /// From `p1..p6` (m, m, m, rad, rad, rad).
    pub fn from_array(p: [f64; 6]) -> Self {
        Self {
            shoulder_offset_m: p[0],
            upper_arm_m: p[1],
            lower_arm_m: p[2],
            joint_offsets_rad: [p[3], p[4], p[5]],
        }
    }
}

/// Distances of a wrist position to the singularities of the positioning arm, metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SingularityDistances {
    /// Distance from the wrist to the shoulder-singular cylinder `x^2 + y^2 = d3^2`, m.
    pub shoulder_m: f64,
    /// Distance in the arm plane to the nearer of the elbow-singular circles (arm stretched,
    /// radius `a2 + L`, or folded, radius `|a2 - L|`, about the shoulder), m.
    pub elbow_m: f64,
}

/// The PUMA 600 positioning arm: geometry, encoder offsets (kinematic errors) and joint limits.
///
/// Build the nominal model with [`Puma600::nominal`] and a "true" robot with
/// [`Puma600::with_errors`]. All methods take the *measured* joint angles `q` (rad).
#[derive(Debug, Clone, PartialEq)]
pub struct Puma600 {
    geometry: PumaGeometry,
    joint_offsets_rad: [f64; 3],
    limits: JointLimits,
    singularity_tolerance_m: f64,
    max_condition_number: f64,
}

/// Default joint limits, degrees. The thesis gives none; these are the ranges commonly quoted
/// for the Unimation PUMA 560/600 in Craig's frames (q1 +-160, q2 -225..45, q3 -45..225),
/// wide enough for all four configurations around the thesis's workspace.
pub const DEFAULT_LIMITS_DEG: [(f64, f64); 3] = [(-160.0, 160.0), (-225.0, 45.0), (-45.0, 225.0)];

/// Default distance to a singularity below which [`Puma600::inverse`] refuses to answer, m.
///
/// The closed form stays accurate to rounding arbitrarily close to a singularity (its
/// ill-conditioned angle only moves the wrist along the singular direction, to second
/// order): what is lost there is the *configuration*, which is undefined on the singular
/// surface and decided by the sign of a distance that is itself computed to a few ulps of
/// the reach. 1e-12 m (about 5000 ulps of a 1 m reach) keeps that decision clear of
/// rounding; a target 2.7e-9 m from the stretched-arm circle is solved (to 1e-15 m).
/// Set another band with [`Puma600::with_singularity_tolerance`].
pub const DEFAULT_SINGULARITY_TOLERANCE_M: f64 = 1e-12;

/// Default largest condition number `sigma_max / sigma_min` of the Jacobian at which
/// [`Puma600::solve_velocity`] still answers: the joint rates then carry a relative error
/// of at most about `1e8 eps = 2e-8`. (Near the elbow singularity the condition number
/// grows like `1 / sqrt(distance)`: 1e8 is reached some 1e-14 m from it.) Above the band
/// [`Puma600::solve_velocity_damped`] gives the damped least-squares rates with a flag.
/// Set another band with [`Puma600::with_max_condition_number`].
pub const DEFAULT_MAX_CONDITION_NUMBER: f64 = 1e8;

/// Joint rates from [`Puma600::solve_velocity_damped`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocitySolution {
    /// Joint rates, rad/s.
    pub qdot_rad_per_s: Vector3<f64>,
    /// Condition number `sigma_max / sigma_min` of the Jacobian (infinite when singular).
    pub condition_number: f64,
    /// `true` when the condition number exceeded the band and the rates are the damped
    /// least-squares ones (they then give only approximately the requested velocity).
    pub damped: bool,
    /// `|J qdot - v|`, m/s: zero to rounding unless damped.
    pub velocity_error_m_per_s: f64,
}

impl Puma600 {
    /// The nominal PUMA 600 of thesis App. B with [`DEFAULT_LIMITS_DEG`].
    pub fn nominal() -> Self {
        let (lower, upper) = DEFAULT_LIMITS_DEG
            .iter()
            .map(|(lo, hi)| (lo.to_radians(), hi.to_radians()))
            .unzip();
        Self {
            geometry: PumaGeometry::NOMINAL,
            joint_offsets_rad: [0.0; 3],
            limits: JointLimits::new(lower, upper).expect("default limits are ordered"),
            singularity_tolerance_m: DEFAULT_SINGULARITY_TOLERANCE_M,
            max_condition_number: DEFAULT_MAX_CONDITION_NUMBER,
        }
    }

    /// A robot with the given geometry and limits (3 intervals, rad), no encoder offsets.
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] for non-finite or non-positive lengths, or limits
    /// that are not 3 intervals.
    pub fn new(geometry: PumaGeometry, limits: JointLimits) -> Result<Self> {
        geometry.validate()?;
        if limits.len() != 3 {
            return Err(KinematicsError::InvalidParameter {
                field: "limits".into(),
                message: format!(
                    "the positioning arm has 3 joints, got {} intervals",
                    limits.len()
                ),
            });
        }
        Ok(Self {
            geometry,
            joint_offsets_rad: [0.0; 3],
            limits,
            singularity_tolerance_m: DEFAULT_SINGULARITY_TOLERANCE_M,
            max_condition_number: DEFAULT_MAX_CONDITION_NUMBER,
        })
    }

    /// As [`Puma600::with_errors`], with the true geometry validated like the nominal one
    /// (finite, `a2 > 0`, `sqrt(a3^2 + d4^2) > 0`): for errors from user input.
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] naming the error parameter (`p1`, `p2`, `p3`) that
    /// makes the true geometry invalid.
    pub fn try_with_errors(&self, errors: &KinematicErrorParams) -> Result<Self> {
        let truth = self.with_errors(errors);
        let g = truth.geometry;
        let bad = |field: &str, message: String| {
            Err(KinematicsError::InvalidParameter {
                field: field.into(),
                message,
            })
        };
        if !errors.as_array().iter().all(|v| v.is_finite()) {
            return bad("p1..p6", "the kinematic errors must be finite".into());
        }
        if g.a2_m <= 0.0 {
            return bad(
                "p2",
                format!("the true upper arm a2 + p2 = {} m must be > 0 m", g.a2_m),
            );
        }
        if g.lower_arm_m() <= 0.0 {
            return bad(
                "p3",
                "the true lower arm sqrt(a3^2 + (d4 + p3)^2) must be > 0 m".into(),
            );
        }
        Ok(truth)
    }

    /// The "true" robot: this one with the kinematic error parameters `p1..p6` added
    /// (thesis Table 8.2; see the module docs). The true geometry is not checked (a large
    /// negative `p2` gives `a2 <= 0`); use [`Puma600::try_with_errors`] for user input.
    pub fn with_errors(&self, errors: &KinematicErrorParams) -> Self {
        let g = self.geometry;
        let o = self.joint_offsets_rad;
        let p = errors.joint_offsets_rad;
        Self {
            geometry: PumaGeometry {
                a2_m: g.a2_m + errors.upper_arm_m,
                a3_m: g.a3_m,
                d3_m: g.d3_m + errors.shoulder_offset_m,
                d4_m: g.d4_m + errors.lower_arm_m,
            },
            joint_offsets_rad: [o[0] + p[0], o[1] + p[1], o[2] + p[2]],
            limits: self.limits.clone(),
            singularity_tolerance_m: self.singularity_tolerance_m,
            max_condition_number: self.max_condition_number,
        }
    }

    /// Sets the distance to a singularity below which inverse problems are refused, m.
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] unless `tolerance_m` is finite and >= 0.
    pub fn with_singularity_tolerance(mut self, tolerance_m: f64) -> Result<Self> {
        if !(tolerance_m.is_finite() && tolerance_m >= 0.0) {
            return Err(KinematicsError::InvalidParameter {
                field: "singularity_tolerance_m".into(),
                message: format!("must be finite and >= 0 m, got {tolerance_m}"),
            });
        }
        self.singularity_tolerance_m = tolerance_m;
        Ok(self)
    }

    /// The distance band of [`Puma600::inverse`], m (see
    /// [`DEFAULT_SINGULARITY_TOLERANCE_M`]).
    pub fn singularity_tolerance_m(&self) -> f64 {
        self.singularity_tolerance_m
    }

    /// Sets the largest Jacobian condition number at which [`Puma600::solve_velocity`]
    /// answers (see [`DEFAULT_MAX_CONDITION_NUMBER`]).
    ///
    /// # Errors
    /// [`KinematicsError::InvalidParameter`] unless `max_condition_number >= 1` (infinity:
    /// refuse only an exactly singular Jacobian).
    pub fn with_max_condition_number(mut self, max_condition_number: f64) -> Result<Self> {
        if max_condition_number.is_nan() || max_condition_number < 1.0 {
            return Err(KinematicsError::InvalidParameter {
                field: "max_condition_number".into(),
                message: format!("must be >= 1 (or infinite), got {max_condition_number}"),
            });
        }
        self.max_condition_number = max_condition_number;
        Ok(self)
    }

    /// The condition-number band of [`Puma600::solve_velocity`].
    pub fn max_condition_number(&self) -> f64 {
        self.max_condition_number
    }

    /// Link lengths, m.
    pub fn geometry(&self) -> &PumaGeometry {
        &self.geometry
    }

    /// Encoder offsets added to the measured joints, rad (`p4..p6` of the true robot).
    pub fn joint_offsets_rad(&self) -> [f64; 3] {
        self.joint_offsets_rad
    }

    /// Joint limits of the measured joints.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    fn true_angles(&self, q: &Vector3<f64>) -> Vector3<f64> {
        q + Vector3::from(self.joint_offsets_rad)
    }

    /// Wrist-centre position `T(q)` in the base frame, m (module docs; thesis App. B).
    /// No checks: NaN in gives NaN out. Use [`Puma600::try_forward`] for user input.
    pub fn forward(&self, q: &Vector3<f64>) -> Point3<f64> {
        let g = &self.geometry;
        let t = self.true_angles(q);
        let (s1, c1) = t.x.sin_cos();
        let (s2, c2) = t.y.sin_cos();
        let (s23, c23) = (t.y + t.z).sin_cos();
        let r = g.a2_m * c2 + g.a3_m * c23 - g.d4_m * s23;
        Point3::new(
            c1 * r - g.d3_m * s1,
            s1 * r + g.d3_m * c1,
            -g.a3_m * s23 - g.a2_m * s2 - g.d4_m * c23,
        )
    }

    /// [`Puma600::forward`] with input checks.
    ///
    /// # Errors
    /// [`KinematicsError::NonFinite`] for NaN or infinite joints.
    pub fn try_forward(&self, q: &Vector3<f64>) -> Result<Point3<f64>> {
        check_finite("joint angle", q.as_slice())?;
        Ok(self.forward(q))
    }

    /// Analytic Jacobian `J(q) = dT/dq` (3 x 3, m/rad) of the wrist centre.
    pub fn jacobian(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let g = &self.geometry;
        let t = self.true_angles(q);
        let (s1, c1) = t.x.sin_cos();
        let (s2, c2) = t.y.sin_cos();
        let (s23, c23) = (t.y + t.z).sin_cos();
        let r = g.a2_m * c2 + g.a3_m * c23 - g.d4_m * s23;
        let dr3 = -g.a3_m * s23 - g.d4_m * c23;
        let dr2 = -g.a2_m * s2 + dr3;
        let dz3 = -g.a3_m * c23 + g.d4_m * s23;
        let dz2 = -g.a2_m * c2 + dz3;
        #[rustfmt::skip]
        let j = Matrix3::new(
            -s1 * r - g.d3_m * c1, c1 * dr2, c1 * dr3,
            c1 * r - g.d3_m * s1, s1 * dr2, s1 * dr3,
            0.0, dz2, dz3,
        );
        j
    }

    /// Signed reach `r` in the arm plane, m (positive for the left arm).
    pub fn reach_m(&self, q: &Vector3<f64>) -> f64 {
        let g = &self.geometry;
        let t = self.true_angles(q);
        g.a2_m * t.y.cos() + g.a3_m * (t.y + t.z).cos() - g.d4_m * (t.y + t.z).sin()
    }

    /// The configuration of a joint vector, or `None` exactly on a singularity (where both
    /// neighbouring configurations apply).
    pub fn configuration(&self, q: &Vector3<f64>) -> Option<Configuration> {
        let r = self.reach_m(q);
        let elbow_sine = (self.true_angles(q).z + self.geometry.beta_rad()).sin();
        if r == 0.0 || elbow_sine == 0.0 || !r.is_finite() || !elbow_sine.is_finite() {
            return None;
        }
        let arm = if r > 0.0 { Arm::Left } else { Arm::Right };
        let elbow = if r.signum() * elbow_sine > 0.0 {
            Elbow::Up
        } else {
            Elbow::Down
        };
        Some(Configuration { arm, elbow })
    }

    /// Distances of a wrist position to the shoulder and elbow singularities, m.
    ///
    /// The shoulder-singular cylinder has radius `|d3|` (`d3` may be negative: the offset on
    /// the other side of the upper arm), so the shoulder distance is `| sqrt(x^2 + y^2) - |d3| |`.
    pub fn singularity_distances(&self, position: &Point3<f64>) -> SingularityDistances {
        let g = &self.geometry;
        let horizontal = position.x.hypot(position.y);
        let shoulder_m = (horizontal - g.d3_m.abs()).abs();
        let arm_plane_radius = (horizontal * horizontal - g.d3_m * g.d3_m)
            .max(0.0)
            .sqrt()
            .hypot(position.z);
        let l = g.lower_arm_m();
        let stretched = g.a2_m + l;
        let folded = (g.a2_m - l).abs();
        let elbow_m = (stretched - arm_plane_radius)
            .abs()
            .min((arm_plane_radius - folded).abs());
        SingularityDistances {
            shoulder_m,
            elbow_m,
        }
    }

    /// The closed-form solution without any wrapping (measured joints, rad).
    fn solve(&self, position: &Point3<f64>, configuration: Configuration) -> Result<Vector3<f64>> {
        check_finite("position", position.coords.as_slice())?;
        let g = &self.geometry;
        let (x, y, z) = (position.x, position.y, position.z);
        let unreachable = |reason: String| KinematicsError::Unreachable {
            position: *position,
            configuration,
            reason,
        };
        let horizontal_sq = x * x + y * y;
        let d3_sq = g.d3_m * g.d3_m;
        if horizontal_sq < d3_sq {
            return Err(unreachable(format!(
                "its distance {} m from the joint-1 axis is less than the shoulder offset |d3| = {} m \
                 (by {})",
                number(horizontal_sq.sqrt()),
                number(g.d3_m.abs()),
                length(g.d3_m.abs() - horizontal_sq.sqrt())
            )));
        }
        let distances = self.singularity_distances(position);
        let tol = self.singularity_tolerance_m;
        let reach_abs = (horizontal_sq - d3_sq).sqrt();
        if distances.shoulder_m < tol {
            return Err(KinematicsError::Singular {
                position: *position,
                kind: "shoulder",
                distance_m: distances.shoulder_m,
                tolerance_m: tol,
            });
        }
        let arm_sign = match configuration.arm {
            Arm::Left => 1.0,
            Arm::Right => -1.0,
        };
        let r = arm_sign * reach_abs;
        let l = g.lower_arm_m();
        let beta = g.beta_rad();
        let rho_sq = r * r + z * z;
        let kappa = (rho_sq - g.a2_m * g.a2_m - l * l) / (2.0 * g.a2_m * l);
        if kappa.abs() > 1.0 {
            let (rho, lo, hi) = (rho_sq.sqrt(), (g.a2_m - l).abs(), g.a2_m + l);
            let side = if kappa > 1.0 {
                format!("beyond the upper bound by {}", length(rho - hi))
            } else {
                format!("short of the lower bound by {}", length(lo - rho))
            };
            return Err(unreachable(format!(
                "its distance {} m from the shoulder in the arm plane is outside the reach [{}, {}] \
                 m: {side}",
                number(rho),
                number(lo),
                number(hi)
            )));
        }
        if distances.elbow_m < tol {
            return Err(KinematicsError::Singular {
                position: *position,
                kind: "elbow",
                distance_m: distances.elbow_m,
                tolerance_m: tol,
            });
        }
        let elbow_sign = match configuration.elbow {
            Elbow::Up => 1.0,
            Elbow::Down => -1.0,
        };
        // sign(r) sin(q3 + beta) > 0 for elbow up.
        let q3_plus_beta = arm_sign * elbow_sign * kappa.acos();
        let q3 = q3_plus_beta - beta;
        let (s, c) = q3_plus_beta.sin_cos();
        let q2 = (-z).atan2(r) - (l * s).atan2(g.a2_m + l * c);
        let q1 = y.atan2(x) - g.d3_m.atan2(r);
        Ok(Vector3::new(q1, q2, q3) - Vector3::from(self.joint_offsets_rad))
    }

    /// Closed-form inverse kinematics: the measured joints that put the wrist centre at
    /// `position` (m) in the given configuration, each wrapped by whole turns into its limits
    /// ([`JointLimits::wrap_into`]: an angle already inside is kept).
    ///
    /// # Errors
    /// * [`KinematicsError::NonFinite`] for a NaN or infinite position;
    /// * [`KinematicsError::Unreachable`] inside the shoulder cylinder or outside the reach annulus;
    /// * [`KinematicsError::Singular`] within the singularity tolerance of a singularity, where
    ///   the configuration is undefined;
    /// * [`KinematicsError::JointLimit`] when the solution violates a joint limit.
    pub fn inverse(
        &self,
        position: &Point3<f64>,
        configuration: Configuration,
    ) -> Result<Vector3<f64>> {
        let raw = self.solve(position, configuration)?;
        let mut q = Vector3::zeros();
        for i in 0..3 {
            q[i] = self.limits.wrap_into(i, raw[i])?;
        }
        Ok(q)
    }

    /// As [`Puma600::inverse`] but without the joint-limit check: each angle is the
    /// representative (modulo 2 pi) nearest to the middle of its interval, possibly outside it.
    /// A controller uses this to see a set point beyond the limits (and to avoid windup on it).
    ///
    /// # Errors
    /// As [`Puma600::inverse`], except [`KinematicsError::JointLimit`].
    pub fn inverse_ignoring_limits(
        &self,
        position: &Point3<f64>,
        configuration: Configuration,
    ) -> Result<Vector3<f64>> {
        let raw = self.solve(position, configuration)?;
        let mut q = Vector3::zeros();
        for i in 0..3 {
            let (lo, hi) = (self.limits.lower()[i], self.limits.upper()[i]);
            let centre = if lo.is_finite() && hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                0.0
            };
            q[i] = raw[i]
                + ((centre - raw[i]) / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        }
        Ok(q)
    }

    /// All configurations that reach `position` within the limits, with their joints.
    pub fn inverse_all(&self, position: &Point3<f64>) -> Vec<(Configuration, Vector3<f64>)> {
        Configuration::ALL
            .iter()
            .filter_map(|&c| self.inverse(position, c).ok().map(|q| (c, q)))
            .collect()
    }

    /// Solves `J(q) qdot = v` for the joint rates (rad/s) that give the Cartesian velocity `v`
    /// (m/s), refusing where the Jacobian's condition number exceeds the band
    /// ([`DEFAULT_MAX_CONDITION_NUMBER`], [`Puma600::with_max_condition_number`]).
    ///
    /// # Errors
    /// [`KinematicsError::IllConditioned`] beyond the band (with the condition number and
    /// the distances to the singularities); [`KinematicsError::NonFinite`] for bad input.
    pub fn solve_velocity(&self, q: &Vector3<f64>, v: &Vector3<f64>) -> Result<Vector3<f64>> {
        let sol = self.velocity(q, v, None)?;
        Ok(sol.qdot_rad_per_s)
    }

    /// As [`Puma600::solve_velocity`], but beyond the condition-number band it returns the
    /// damped least-squares rates `qdot = J^T (J J^T + lambda^2 I)^-1 v` with
    /// `damped = true` instead of refusing (the velocity is then met only approximately:
    /// see [`VelocitySolution::velocity_error_m_per_s`]). `damping_m_per_rad` is `lambda`,
    /// in the units of the Jacobian's singular values (m/rad); it bounds the rates by
    /// `|v| / (2 lambda)`.
    ///
    /// # Errors
    /// [`KinematicsError::NonFinite`] for bad input; [`KinematicsError::InvalidParameter`]
    /// unless `damping_m_per_rad` is finite and > 0.
    pub fn solve_velocity_damped(
        &self,
        q: &Vector3<f64>,
        v: &Vector3<f64>,
        damping_m_per_rad: f64,
    ) -> Result<VelocitySolution> {
        if !(damping_m_per_rad.is_finite() && damping_m_per_rad > 0.0) {
            return Err(KinematicsError::InvalidParameter {
                field: "damping_m_per_rad".into(),
                message: format!("must be finite and > 0 m/rad, got {damping_m_per_rad}"),
            });
        }
        self.velocity(q, v, Some(damping_m_per_rad))
    }

    fn velocity(
        &self,
        q: &Vector3<f64>,
        v: &Vector3<f64>,
        damping: Option<f64>,
    ) -> Result<VelocitySolution> {
        check_finite("joint angle", q.as_slice())?;
        check_finite("velocity", v.as_slice())?;
        let j = self.jacobian(q);
        let sv = j.singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        let condition_number = if smin > 0.0 {
            smax / smin
        } else {
            f64::INFINITY
        };
        let exact = if condition_number <= self.max_condition_number {
            j.lu().solve(v)
        } else {
            None
        };
        match (exact, damping) {
            (Some(qdot), _) => Ok(VelocitySolution {
                qdot_rad_per_s: qdot,
                condition_number,
                damped: false,
                velocity_error_m_per_s: (j * qdot - v).norm(),
            }),
            (None, Some(lambda)) => {
                let jjt = j * j.transpose() + Matrix3::identity() * (lambda * lambda);
                let w = jjt.cholesky().map(|c| c.solve(v)).ok_or(
                    KinematicsError::InvalidParameter {
                        field: "damping_m_per_rad".into(),
                        message: format!("{lambda} m/rad leaves J J^T + lambda^2 I singular"),
                    },
                )?;
                let qdot = j.transpose() * w;
                Ok(VelocitySolution {
                    qdot_rad_per_s: qdot,
                    condition_number,
                    damped: true,
                    velocity_error_m_per_s: (j * qdot - v).norm(),
                })
            }
            (None, None) => {
                let p = self.forward(q);
                let d = self.singularity_distances(&p);
                let (kind, distance_m) = if d.shoulder_m < d.elbow_m {
                    ("shoulder", d.shoulder_m)
                } else {
                    ("elbow", d.elbow_m)
                };
                Err(KinematicsError::IllConditioned {
                    position: p,
                    condition_number,
                    max_condition_number: self.max_condition_number,
                    kind,
                    distance_m,
                })
            }
        }
    }

    /// The same robot as a generic [`DhChain`] (three revolute links and the fixed wrist frame 4),
    /// with the encoder offsets as `theta` offsets.
    pub fn to_dh_chain(&self) -> DhChain {
        let g = &self.geometry;
        let o = self.joint_offsets_rad;
        let links = vec![
            DhLink::revolute(0.0, 0.0, 0.0, o[0]),
            DhLink::revolute(-FRAC_PI_2, 0.0, 0.0, o[1]),
            DhLink::revolute(0.0, g.a2_m, g.d3_m, o[2]),
            DhLink::fixed(-FRAC_PI_2, g.a3_m, g.d4_m, 0.0),
        ];
        DhChain::new(links, self.limits.clone(), Point3::origin())
            .expect("PUMA DH table is consistent")
    }
}
