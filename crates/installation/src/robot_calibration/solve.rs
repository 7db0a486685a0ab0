//! Solving for a robot's kinematic parameters from a file of rows (thesis Sec. 7.3): the
//! parameter set for the robot ([`ModelKind`], optionally with the sensor frame), the rows
//! read with their warnings ([`parse_rows`]), the fit and its assessment, as a [`FitReport`].

use ultrapose_kinematics::calibration::{
    CalibrationModel, CalibrationOptions, DhCalibrationModel, Observation, PumaCalibrationModel,
    SensorFrameModel, calibrate,
};
use ultrapose_kinematics::{DhChain, JointKind, KinematicsError, OriginCalibrationModel};
use ultrapose_sim::robot_calibration::CalibrationRobot;

use super::assess::assess;
use super::fit_report::FitReport;
use super::rows_file::{RowsFileWarning, parse_rows};
use crate::calibration_error::CalibrationError;
use crate::error::{InstallationError, Result};

/// Which kinematic parameters a fit estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// `p1..p6` of thesis Table 8.2 (PUMA 600 only).
    Table82,
    /// Additive errors of all DH parameters (alpha, a, d, theta) of every link (of a URDF
    /// robot: of the DH form of its chain, `SerialChain::to_dh_chain`).
    Dh,
    /// Additive errors of every URDF joint origin's x, y, z (m) and roll, pitch, yaw (rad),
    /// six per joint, fixed joints included ([`OriginCalibrationModel`]): the parameters a
    /// simulation of a URDF robot perturbs (URDF robots only). Tool positions identify only
    /// some of them: fit with `fix_unidentifiable`.
    Origin,
}

impl ModelKind {
    /// Every kind, in the order the command line lists them.
    pub const ALL: [Self; 3] = [Self::Table82, Self::Dh, Self::Origin];

    /// The name of the command line: `table82`, `dh`, `origin`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Table82 => "table82",
            Self::Dh => "dh",
            Self::Origin => "origin",
        }
    }

    /// The default for `robot`: [`ModelKind::Table82`] for the PUMA 600, [`ModelKind::Dh`]
    /// for a DH table, [`ModelKind::Origin`] for a URDF chain (the parameters
    /// [`CalibrationRobot::with_errors`] perturbs, so that a fit recovers a simulation's
    /// errors).
    pub fn default_for(robot: &CalibrationRobot) -> Self {
        match robot {
            CalibrationRobot::Puma600(_) => Self::Table82,
            CalibrationRobot::Dh(_) => Self::Dh,
            CalibrationRobot::Urdf(_) => Self::Origin,
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;

    /// A kind by its [`name`](Self::name); the error lists the accepted names.
    fn from_str(name: &str) -> std::result::Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                format!("{name:?} is not a parameter set (accepted: table82, dh, origin)")
            })
    }
}

/// Options of [`solve_rows`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolveOptions {
    /// The parameter set; `None`: [`ModelKind::default_for`] the robot.
    pub model: Option<ModelKind>,
    /// Also estimate the sensor frame relative to the robot base (6 parameters).
    pub sensor_frame: bool,
    /// Fix parameters the rows cannot identify at 0 instead of failing (the free estimates
    /// confounded with them are then biased; status `fixed-unidentifiable`).
    pub fix_unidentifiable: bool,
    /// Scale the covariance by the reduced chi-square (row covariances known only up to a
    /// factor).
    pub scale_by_chi_square: bool,
}

/// |position| accepted for the PUMA 600 (reach about 0.9 m), m.
const PUMA_REACH_LIMIT_M: f64 = 2.0;
/// Added to the reach with the sensor frame (it may sit anywhere in the room), m.
const SENSOR_FRAME_SLACK_M: f64 = 10.0;

/// The farthest a row's position may lie from the base for `robot`, m: 2 m for the PUMA 600,
/// `max(1.5 sum(|a| + |d|) + 0.5 m, 2 m)` for a chain, +10 m with the sensor frame.
/// Beyond it a position is not in metres of this arm (millimetres under an `x_m` header).
///
/// A URDF chain's reach is that of its DH form (`SerialChain::to_dh_chain`), else of the sum
/// of its joint origins' |xyz| and the tool point's distance.
pub fn reach_limit_m(robot: &CalibrationRobot, sensor_frame: bool) -> f64 {
    fn chain_reach(c: &DhChain) -> f64 {
        let sum: f64 = c
            .links()
            .iter()
            .map(|l| l.a_prev_m.abs() + l.d_m.abs())
            .sum();
        (1.5 * sum + 0.5).max(PUMA_REACH_LIMIT_M)
    }
    let reach = match robot {
        CalibrationRobot::Puma600(_) => PUMA_REACH_LIMIT_M,
        CalibrationRobot::Dh(c) => chain_reach(c),
        CalibrationRobot::Urdf(c) => match c.to_dh_chain() {
            Ok(dh) => chain_reach(&dh),
            Err(_) => {
                let sum: f64 = c
                    .joints()
                    .iter()
                    .map(|j| j.origin_xyz_m().norm())
                    .sum::<f64>()
                    + c.tool_point_m().coords.norm();
                (1.5 * sum + 0.5).max(PUMA_REACH_LIMIT_M)
            }
        },
    };
    reach
        + if sensor_frame {
            SENSOR_FRAME_SLACK_M
        } else {
            0.0
        }
}

/// Each moving joint's kind (the unit of its `ROWS.csv` column).
pub fn joint_kinds(robot: &CalibrationRobot) -> Vec<JointKind> {
    match robot {
        CalibrationRobot::Puma600(_) => vec![JointKind::Revolute; 3],
        CalibrationRobot::Dh(c) => c
            .links()
            .iter()
            .map(|l| l.kind)
            .filter(|k| *k != JointKind::Fixed)
            .collect(),
        CalibrationRobot::Urdf(c) => c
            .joints()
            .iter()
            .map(|j| j.kind())
            .filter(|k| *k != JointKind::Fixed)
            .collect(),
    }
}

/// The calibration model of `kind` for `robot` (nominal parameters 0), with the sensor
/// frame's six parameters when `sensor_frame`.
///
/// # Errors
/// [`CalibrationError::ModelForRobot`] for [`ModelKind::Table82`] of a chain;
/// [`CalibrationError::OriginModelForRobot`] for [`ModelKind::Origin`] of a robot that is
/// not a URDF chain.
pub fn calibration_model(
    robot: &CalibrationRobot,
    robot_name: &str,
    kind: ModelKind,
    sensor_frame: bool,
) -> Result<Box<dyn CalibrationModel + Send + Sync>> {
    fn boxed<M: CalibrationModel + Send + Sync + 'static>(
        m: M,
        frame: bool,
    ) -> Box<dyn CalibrationModel + Send + Sync> {
        if frame {
            Box::new(SensorFrameModel::new(m))
        } else {
            Box::new(m)
        }
    }
    Ok(match (kind, robot) {
        (ModelKind::Table82, CalibrationRobot::Puma600(p)) => {
            boxed(PumaCalibrationModel::new(p.clone()), sensor_frame)
        }
        (ModelKind::Dh, CalibrationRobot::Puma600(p)) => {
            boxed(DhCalibrationModel::all(p.to_dh_chain()), sensor_frame)
        }
        (ModelKind::Dh, CalibrationRobot::Dh(c)) => {
            boxed(DhCalibrationModel::all(c.clone()), sensor_frame)
        }
        (ModelKind::Dh, CalibrationRobot::Urdf(c)) => {
            // Not reached for a valid chain (`SerialChain::to_dh_chain`).
            let dh = c.to_dh_chain().map_err(|error| CalibrationError::Fit {
                robot: robot_name.to_string(),
                file: "the DH form of its chain".to_string(),
                rows: 0,
                error: Box::new(error),
            })?;
            boxed(DhCalibrationModel::all(dh), sensor_frame)
        }
        (ModelKind::Origin, CalibrationRobot::Urdf(c)) => {
            boxed(OriginCalibrationModel::all(c.clone()), sensor_frame)
        }
        (ModelKind::Table82, _) => {
            return Err(CalibrationError::ModelForRobot {
                robot: robot_name.to_string(),
            }
            .into());
        }
        (ModelKind::Origin, _) => {
            return Err(CalibrationError::OriginModelForRobot {
                robot: robot_name.to_string(),
            }
            .into());
        }
    })
}

/// The rows of a file for a fit: the observations, each one's line in the file and the
/// warnings about the file ([`ParsedRows::parse`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedRows {
    /// The rows' source, as messages name it.
    pub source_name: String,
    /// The rows.
    pub rows: Vec<Observation>,
    /// Each row's 1-based line in the file.
    pub lines: Vec<usize>,
    /// Warnings about the file (e.g. a `_deg` column whose values look like radians).
    pub warnings: Vec<RowsFileWarning>,
}

impl ParsedRows {
    /// Reads the rows `text` of `source_name` for `robot` ([`parse_rows`] with the robot's
    /// [`joint_kinds`] and [`reach_limit_m`]).
    ///
    /// # Errors
    /// The errors of [`parse_rows`], located.
    pub fn parse(
        text: &str,
        source_name: &str,
        robot: &CalibrationRobot,
        sensor_frame: bool,
    ) -> Result<Self> {
        let kinds = joint_kinds(robot);
        let reach_m = reach_limit_m(robot, sensor_frame);
        let (rows, lines, warnings) = parse_rows(text, source_name, &kinds, reach_m)?;
        Ok(Self {
            source_name: source_name.to_string(),
            rows,
            lines,
            warnings,
        })
    }

    /// Fits the kinematic parameters of `robot` (named `robot_name` in messages, e.g.
    /// `puma600` or its file) to these rows, with the fit's assessment ([`assess`]). The
    /// report's warnings are the file's then the assessment's.
    ///
    /// # Errors
    /// [`CalibrationError::ModelForRobot`]; [`CalibrationError::Row`] for a row the fit
    /// refuses (at its line of the file); [`CalibrationError::Fit`] when the fit fails (e.g.
    /// unidentifiable parameters, named).
    pub fn solve(
        &self,
        robot: &CalibrationRobot,
        robot_name: &str,
        options: &SolveOptions,
    ) -> Result<FitReport> {
        let kind = options
            .model
            .unwrap_or_else(|| ModelKind::default_for(robot));
        let model = calibration_model(robot, robot_name, kind, options.sensor_frame)?;
        let fit_options = CalibrationOptions {
            fix_unidentifiable: options.fix_unidentifiable,
            scale_by_reduced_chi_square: options.scale_by_chi_square,
            ..Default::default()
        };
        let n = model.parameters().len();
        let fit = match calibrate(model.as_ref(), &vec![0.0; n], &self.rows, &fit_options) {
            Ok(fit) => fit,
            // A bad row: at its line of the file.
            Err(KinematicsError::InvalidObservation {
                index,
                field,
                message,
            }) => {
                return Err(CalibrationError::Row {
                    file: self.source_name.clone(),
                    line: self.lines.get(index).copied().unwrap_or(0),
                    field,
                    message,
                }
                .into());
            }
            Err(error) => {
                return Err(InstallationError::from(CalibrationError::Fit {
                    robot: robot_name.to_string(),
                    file: self.source_name.clone(),
                    rows: self.rows.len(),
                    error: Box::new(error),
                }));
            }
        };
        let assessment = assess(&fit, &self.source_name, options.scale_by_chi_square);
        Ok(FitReport::new(
            fit,
            self.rows.len(),
            assessment,
            self.warnings.iter().map(ToString::to_string).collect(),
        ))
    }
}

/// Solves for the kinematic parameters of `robot` (named `robot_name` in messages) from the
/// rows `text` of `source_name`: [`ParsedRows::parse`] then [`ParsedRows::solve`].
///
/// # Errors
/// As [`calibration_model`], [`ParsedRows::parse`] and [`ParsedRows::solve`].
pub fn solve_rows(
    text: &str,
    source_name: &str,
    robot: &CalibrationRobot,
    robot_name: &str,
    options: &SolveOptions,
) -> Result<FitReport> {
    let kind = options
        .model
        .unwrap_or_else(|| ModelKind::default_for(robot));
    calibration_model(robot, robot_name, kind, options.sensor_frame)?;
    ParsedRows::parse(text, source_name, robot, options.sensor_frame)?
        .solve(robot, robot_name, options)
}
