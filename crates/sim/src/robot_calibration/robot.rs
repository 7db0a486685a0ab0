//! Parametric calibration of any serial robot (thesis Sec. 7.3 beyond the PUMA 600): the
//! robot with its kinematic error parameters ([`CalibrationRobot`]: the PUMA 600's p1..p6 of
//! Table 8.2, every DH parameter of a DH table, or the origin offsets of every joint of a
//! URDF chain), plans of joint vectors of any length ([`RobotPlan`]), their execution with
//! the full sensor model, the predicted accuracy and the fit.
//!
//! The sensor side is the PUMA path's, unchanged: [`RobotPlan::simulate`] computes the true
//! tool positions and hands them to the same dwell simulation as
//! [`simulate_plan`](super::simulate_plan) (same noise streams, same averaged fix and
//! covariance).

use nalgebra::{Matrix3, Point3};
use ultrapose_kinematics::calibration::{
    CalibrationModel, CalibrationOptions, CalibrationResult, DhCalibrationModel, Observation,
    PumaCalibrationModel, calibrate, predicted_covariance,
};
use ultrapose_kinematics::{
    DhChain, JointLimits, OriginCalibrationModel, Puma600, RobotDescription, SerialChain,
    UrdfOptions, parse_urdf,
};

use super::checks::invalid;
use super::dwell_covariance::pose_measurement_covariance;
use super::layout::{AtmosphereHandling, SensorLayout, check_layout};
use super::plan::{CalibrationPlan, SpreadOptions, radical_inverse};
use super::simulate::{PlanRecording, simulate_senders};
use crate::error::Result;
use crate::open_loop::MAX_RANGE_M;

/// A robot to calibrate, with the kinematic error parameters calibration estimates for it.
///
/// The parameter vector `p` of [`CalibrationRobot::model`] describes the robot
/// [`CalibrationRobot::with_errors`]`(p)`; `p = 0` is this robot.
#[derive(Debug, Clone, PartialEq)]
pub enum CalibrationRobot {
    /// The PUMA 600 (3 joints, wrist centre): p1..p6 of thesis Table 8.2 (m, m, m, rad,
    /// rad, rad).
    Puma600(Puma600),
    /// A modified-DH chain (a robot TOML file): additive errors of every link's alpha, a, d,
    /// theta (rad, m, m, rad).
    Dh(DhChain),
    /// A URDF chain: additive errors of every joint origin's x, y, z (m) and roll, pitch,
    /// yaw (rad), six per joint, fixed joints included.
    Urdf(SerialChain),
}

impl CalibrationRobot {
    /// The robot of a robot file's text: URDF (a `.urdf` name or a leading `<`) as a
    /// [`SerialChain`], else a robot TOML file's nominal model (`kind = "puma600"` or
    /// `"dh"`).
    ///
    /// # Errors
    /// [`SimError::Kinematics`](crate::SimError) naming `source_name`, line, column and field.
    pub fn from_text(text: &str, source_name: &str) -> Result<Self> {
        if ultrapose_kinematics::urdf::looks_like_urdf(text, source_name) {
            let urdf = parse_urdf(text, source_name, &UrdfOptions::default())?;
            return Ok(Self::Urdf(urdf.chain));
        }
        Ok(
            match RobotDescription::from_toml_str(text, source_name)?.nominal {
                ultrapose_kinematics::Robot::Puma600(p) => Self::Puma600(p),
                ultrapose_kinematics::Robot::Chain(c) => Self::Dh(c),
            },
        )
    }

    /// Number of joint variables.
    pub fn joint_count(&self) -> usize {
        match self {
            Self::Puma600(_) => 3,
            Self::Dh(c) => c.joint_count(),
            Self::Urdf(c) => c.joint_count(),
        }
    }

    /// The joint limits.
    pub fn limits(&self) -> &JointLimits {
        match self {
            Self::Puma600(p) => p.limits(),
            Self::Dh(c) => c.limits(),
            Self::Urdf(c) => c.limits(),
        }
    }

    /// The tool point (the sender) in the base frame, m.
    ///
    /// # Errors
    /// A wrong number of joints or a non-finite value.
    pub fn position(&self, q: &[f64]) -> Result<Point3<f64>> {
        Ok(match self {
            Self::Puma600(p) => ultrapose_kinematics::Robot::Puma600(p.clone()).position(q)?,
            Self::Dh(c) => c.position(q)?,
            Self::Urdf(c) => c.position(q)?,
        })
    }

    /// The calibration model of this robot's error parameters (nominal: parameters 0).
    pub fn model(&self) -> Box<dyn CalibrationModel + Send + Sync> {
        match self {
            Self::Puma600(p) => Box::new(PumaCalibrationModel::new(p.clone())),
            Self::Dh(c) => Box::new(DhCalibrationModel::all(c.clone())),
            Self::Urdf(c) => Box::new(OriginCalibrationModel::all(c.clone())),
        }
    }

    /// The robot with error parameters `params` (in the order and units of
    /// [`CalibrationRobot::model`]'s parameters): the "true" robot of a simulation.
    ///
    /// # Errors
    /// A wrong length or a non-finite value ([`SimError::Calibration`](crate::SimError)).
    pub fn with_errors(&self, params: &[f64]) -> Result<Self> {
        Ok(match self {
            Self::Puma600(p) => Self::Puma600(PumaCalibrationModel::new(p.clone()).robot(params)?),
            Self::Dh(c) => Self::Dh(DhCalibrationModel::all(c.clone()).chain(params)?),
            Self::Urdf(c) => Self::Urdf(OriginCalibrationModel::all(c.clone()).chain(params)?),
        })
    }
}

/// Options of [`RobotPlan::spread`]: the PUMA path's [`SpreadOptions`] (box, margins,
/// timing) with the joint ranges taken from the robot's limits, each clamped to
/// `[-max_joint_range_rad, max_joint_range_rad]` (revolute joints; a prismatic joint's range
/// is its limits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSpreadOptions {
    /// Box, margins and timing; its `joint_ranges_rad` do not apply.
    pub spread: SpreadOptions,
    /// Half-width of the sampled range of a joint with wider limits, rad (pi: one turn).
    pub max_joint_range_rad: f64,
    /// Smallest singular value of the 3 x n position Jacobian accepted, m/rad: poses where
    /// the tool cannot move in some direction (a singularity) are left out.
    pub min_singular_value_m: f64,
}

impl Default for RobotSpreadOptions {
    fn default() -> Self {
        Self {
            spread: SpreadOptions::default(),
            max_joint_range_rad: std::f64::consts::PI,
            min_singular_value_m: 0.05,
        }
    }
}

/// The first primes, the Halton bases of up to 16 joints.
const PRIMES: [u64; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// A calibration plan for any robot: joint vectors (one per stand-still, any length) and the
/// timing of each stand-still, as [`CalibrationPlan`]'s.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotPlan {
    /// Joint values of each pose, rad (m for a prismatic joint).
    pub poses: Vec<Vec<f64>>,
    /// Stand-still time per pose, s (includes `settle_s`).
    pub dwell_s: f64,
    /// Time discarded at the start of each stand-still, s.
    pub settle_s: f64,
    /// Time to move between poses, s.
    pub move_s: f64,
    /// Pulse rate of the moving sender, Hz.
    pub sample_rate_hz: f64,
    /// Pulse rate of each reference sender, Hz.
    pub reference_rate_hz: f64,
}

/// One executed pose of a [`RobotPlan`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobotPoseMeasurement {
    /// Measured joints, rad (m for a prismatic joint).
    pub joints: Vec<f64>,
    /// Measured (dwell-averaged, multilaterated) position, m.
    pub position_m: Point3<f64>,
    /// Its covariance under the noise model, m^2.
    pub covariance_m2: Matrix3<f64>,
    /// The true sender position (simulation only), m.
    pub true_position_m: Point3<f64>,
}

impl RobotPoseMeasurement {
    /// The calibration row.
    pub fn observation(&self) -> Observation {
        Observation::new(self.joints.clone(), self.position_m, self.covariance_m2)
    }
}

impl From<CalibrationPlan> for RobotPlan {
    fn from(p: CalibrationPlan) -> Self {
        Self {
            poses: p.poses.iter().map(|q| q.to_vec()).collect(),
            dwell_s: p.dwell_s,
            settle_s: p.settle_s,
            move_s: p.move_s,
            sample_rate_hz: p.sample_rate_hz,
            reference_rate_hz: p.reference_rate_hz,
        }
    }
}

impl RobotPlan {
    /// The timing of this plan as a [`CalibrationPlan`] with as many (zero) poses: what the
    /// dwell simulation and covariance use (they read the pose count and timing only).
    fn timing(&self) -> CalibrationPlan {
        CalibrationPlan {
            poses: vec![[0.0; 3]; self.poses.len()],
            dwell_s: self.dwell_s,
            settle_s: self.settle_s,
            move_s: self.move_s,
            sample_rate_hz: self.sample_rate_hz,
            reference_rate_hz: self.reference_rate_hz,
        }
    }

    /// Total time of the plan (all stand-stills and moves), s.
    pub fn total_time_s(&self) -> f64 {
        self.poses.len() as f64 * (self.dwell_s + self.move_s)
    }

    /// The joint log of the execution at `rate_hz`, as [`PlanRecording::joint_log`] (the
    /// same samples for a PUMA 600 plan): each pose held for `dwell_s`, then a linear move
    /// in joint space to the next over `move_s` (time s, joints rad or m), ending at the
    /// last stand-still's end. Empty for a plan without poses.
    pub fn joint_log(&self, rate_hz: f64) -> Vec<(f64, Vec<f64>)> {
        let Some(last) = self.poses.len().checked_sub(1) else {
            return Vec::new();
        };
        let period = self.dwell_s + self.move_s;
        let end = self.total_time_s() - self.move_s;
        let n = (end * rate_hz).round() as usize;
        (0..=n)
            .map(|k| {
                let t = (k as f64 / rate_hz).min(end);
                let pose = ((t / period) as usize).min(last);
                let tin = t - pose as f64 * period;
                let q = if tin <= self.dwell_s || pose == last {
                    self.poses[pose].clone()
                } else {
                    let f = (tin - self.dwell_s) / self.move_s;
                    let (a, b) = (&self.poses[pose], &self.poses[pose + 1]);
                    a.iter().zip(b).map(|(a, b)| a + f * (b - a)).collect()
                };
                (t, q)
            })
            .collect()
    }

    /// Checks the timing as [`CalibrationPlan::validate`] does, and every pose finite.
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`](crate::SimError::InvalidCalibrationPlan) naming
    /// the field and the accepted range.
    pub fn validate(&self) -> Result<()> {
        self.timing().validate()?;
        for (k, q) in self.poses.iter().enumerate() {
            if !q.iter().all(|v| v.is_finite()) {
                return Err(invalid(
                    format!("poses[{k}]"),
                    "joint values must be finite",
                ));
            }
        }
        Ok(())
    }

    /// Checks the poses against `robot` and the sensor: each pose has the robot's joint
    /// count and lies within its limits, and its tool point is within [`MAX_RANGE_M`] of
    /// every microphone.
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`](crate::SimError::InvalidCalibrationPlan) naming
    /// `poses[k]` (0-based).
    pub fn check_poses(&self, robot: &CalibrationRobot, layout: &SensorLayout) -> Result<()> {
        for (k, q) in self.poses.iter().enumerate() {
            let field = || format!("poses[{k}]");
            if q.len() != robot.joint_count() {
                return Err(invalid(
                    field(),
                    format!(
                        "{} joint values for a robot of {} joints",
                        q.len(),
                        robot.joint_count()
                    ),
                ));
            }
            if let Err(e) = robot.limits().check(q) {
                return Err(invalid(
                    field(),
                    format!("{e}; the poses must lie within the robot's joint limits"),
                ));
            }
            let y = robot.position(q)?;
            for (i, mic) in layout.microphones.iter().enumerate() {
                let d = (mic - y).norm();
                if d.is_nan() || d > MAX_RANGE_M {
                    return Err(invalid(
                        field(),
                        format!(
                            "the tool point at ({:.4}, {:.4}, {:.4}) m is {d:.4} m from \
                             microphone {}, beyond the sensor's range {MAX_RANGE_M} m (the time \
                             slot, Sec. 7.2.3); accepted: distance <= {MAX_RANGE_M} m",
                            y.x,
                            y.y,
                            y.z,
                            i + 1
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `n_poses` poses spread over the joint ranges by a Halton sequence (one prime base per
    /// joint, up to 16 joints), keeping those whose nominal tool point lies in the box of
    /// `options` (by default around the layout's first reference sender), at least
    /// `min_mic_distance_m` from every microphone and within the sensor's range of each,
    /// and whose position Jacobian's smallest singular value is at least
    /// `min_singular_value_m` (away from singularities).
    ///
    /// # Errors
    /// [`SimError::InvalidCalibrationPlan`](crate::SimError::InvalidCalibrationPlan) for bad
    /// values or more than 16 joints, or when fewer than `n_poses` acceptable poses are found
    /// in 100 000 candidates.
    pub fn spread(
        robot: &CalibrationRobot,
        layout: &SensorLayout,
        n_poses: usize,
        dwell_s: f64,
        options: &RobotSpreadOptions,
    ) -> Result<Self> {
        let o = &options.spread;
        let n = robot.joint_count();
        if n > PRIMES.len() {
            return Err(invalid(
                "joints",
                format!("{n} joints; accepted: at most {}", PRIMES.len()),
            ));
        }
        let mut plan = Self {
            poses: vec![vec![0.0; n]; n_poses.max(1)],
            dwell_s,
            settle_s: o.settle_s,
            move_s: o.move_s,
            sample_rate_hz: o.sample_rate_hz,
            reference_rate_hz: o.reference_rate_hz,
        };
        // The timing and the pose count first: they fail before the pose search.
        if n_poses == 0 {
            plan.poses.clear();
        }
        plan.validate()?;
        let centre = o.centre_m.unwrap_or_else(|| {
            layout
                .references
                .first()
                .copied()
                .unwrap_or(layout.atmosphere.reference_m)
        });
        let r = options.max_joint_range_rad;
        let ranges: Vec<(f64, f64)> = (0..n)
            .map(|j| {
                let (lo, hi) = (robot.limits().lower()[j], robot.limits().upper()[j]);
                (lo.max(-r), hi.min(r))
            })
            .collect();
        let mut poses = Vec::with_capacity(n_poses);
        let mut q = vec![0.0; n];
        for i in 1..100_000u64 {
            for (j, v) in q.iter_mut().enumerate() {
                let (lo, hi) = ranges[j];
                *v = lo + (hi - lo) * radical_inverse(i, PRIMES[j]);
            }
            let Ok(y) = robot.position(&q) else {
                continue;
            };
            let d = y - centre;
            if (0..3).any(|j| d[j].abs() > o.half_extent_m[j]) {
                continue;
            }
            if layout.microphones.iter().any(|m| {
                let d = (m - y).norm();
                d < o.min_mic_distance_m || d > MAX_RANGE_M
            }) {
                continue;
            }
            let Ok(jac) = position_jacobian(robot, &q) else {
                continue;
            };
            let sv = jac.singular_values();
            if sv.iter().copied().fold(f64::INFINITY, f64::min) < options.min_singular_value_m {
                continue;
            }
            poses.push(q.clone());
            if poses.len() == n_poses {
                break;
            }
        }
        if poses.len() < n_poses {
            return Err(invalid(
                "n_poses",
                format!(
                    "only {} acceptable poses found in the box (asked {n_poses}); widen \
                     half_extent_m or the joint ranges",
                    poses.len()
                ),
            ));
        }
        plan.poses = poses;
        plan.validate()?;
        Ok(plan)
    }

    /// Executes the plan on the robot `truth` with the full sensor model (as
    /// [`simulate_plan_recorded`](super::simulate_plan_recorded): the same noise streams
    /// and dwell fix), recording every reading into `record` if given.
    ///
    /// # Errors
    /// Invalid plan or layout; a pose `truth` refuses; a failing realization; a position fix
    /// that does not converge.
    pub fn simulate(
        &self,
        truth: &CalibrationRobot,
        layout: &SensorLayout,
        handling: AtmosphereHandling,
        seed: u64,
        record: Option<&mut PlanRecording>,
    ) -> Result<Vec<RobotPoseMeasurement>> {
        self.validate()?;
        check_layout(layout, handling)?;
        self.check_poses(truth, layout)?;
        let senders = self
            .poses
            .iter()
            .map(|q| truth.position(q))
            .collect::<Result<Vec<_>>>()?;
        let fixes = simulate_senders(&senders, layout, &self.timing(), handling, seed, record)?;
        Ok(fixes
            .into_iter()
            .zip(self.poses.iter().zip(&senders))
            .map(
                |((position_m, covariance_m2), (q, s))| RobotPoseMeasurement {
                    joints: q.clone(),
                    position_m,
                    covariance_m2,
                    true_position_m: *s,
                },
            )
            .collect())
    }

    /// The covariance of the parameters of `model` (at parameters 0, the nominal robot)
    /// that this plan would give under the noise model, without simulating: the dwell
    /// covariance of each pose stacked into `(sum J^T C^-1 J)^-1`.
    ///
    /// # Errors
    /// Invalid plan; [`SimError::Calibration`](crate::SimError::Calibration) naming
    /// unidentifiable parameters.
    pub fn predicted_covariance(
        &self,
        nominal: &CalibrationRobot,
        model: &dyn CalibrationModel,
        layout: &SensorLayout,
        handling: AtmosphereHandling,
        options: &CalibrationOptions,
    ) -> Result<nalgebra::DMatrix<f64>> {
        self.validate()?;
        check_layout(layout, handling)?;
        self.check_poses(nominal, layout)?;
        let timing = self.timing();
        let rows = self
            .poses
            .iter()
            .map(|q| {
                let y = nominal.position(q)?;
                Ok(Observation::new(
                    q.clone(),
                    y,
                    pose_measurement_covariance(layout, &timing, handling, &y)?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        let zeros = vec![0.0; model.parameters().len()];
        Ok(predicted_covariance(model, &zeros, &rows, options)?)
    }
}

/// The 3 x n position Jacobian of the tool point of `robot` at `q`, m/rad (m/m prismatic).
fn position_jacobian(robot: &CalibrationRobot, q: &[f64]) -> Result<nalgebra::Matrix3xX<f64>> {
    Ok(match robot {
        CalibrationRobot::Puma600(p) => {
            ultrapose_kinematics::Robot::Puma600(p.clone()).position_jacobian(q)?
        }
        CalibrationRobot::Dh(c) => c.position_jacobian(q)?,
        CalibrationRobot::Urdf(c) => c.position_jacobian(q)?,
    })
}

/// Fits the parameters of `model` (from 0) to the executed poses `measurements`.
///
/// # Errors
/// [`SimError::Calibration`](crate::SimError::Calibration) (e.g. unidentifiable parameters,
/// named).
pub fn calibrate_robot(
    model: &dyn CalibrationModel,
    measurements: &[RobotPoseMeasurement],
    options: &CalibrationOptions,
) -> Result<CalibrationResult> {
    let rows: Vec<Observation> = measurements.iter().map(|m| m.observation()).collect();
    let zeros = vec![0.0; model.parameters().len()];
    Ok(calibrate(model, &zeros, &rows, options)?)
}
