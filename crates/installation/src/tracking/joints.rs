//! The joints file of a tracking run: one row `time_s,q1_rad,...,qn_rad` per sample of the
//! moving sender (`docs/formats-measurements.md`), one column per joint variable of the
//! robot, and the nominal position `T_hat(q)` of each (Sec. 7.2.3) by the robot's nominal
//! kinematics (its whole chain's forward kinematics): the PUMA 600 by default, or any robot
//! (a URDF or DH robot file, [`Joints::from_reader_with_robot`]).

use std::io::{BufRead, BufReader};
use std::path::Path;

use nalgebra::Point3;
use ultrapose_ingest::setup::{DEFAULT_MAX_JOINTS_LINE_BYTES, JointVariable, JointsReader};
use ultrapose_kinematics::Robot;
use ultrapose_kinematics::puma::Puma600;

use crate::error::{InstallationError, Result};
use crate::robot_kinematics::prismatic_joints;

/// The joints file, read by `ultrapose_ingest::setup::JointsReader` (errors name the file,
/// line and column): a revolute joint's column is `q<j>_rad` or `q<j>_deg` (degrees,
/// converted), a prismatic joint's `q<j>_m`.
pub struct Joints {
    reader: JointsReader<Box<dyn BufRead>>,
    name: String,
    /// The nominal kinematics `T_hat`.
    robot: Robot,
    /// The joint values of the last row read (rad or m; empty before the first).
    q: Vec<f64>,
}

impl std::fmt::Debug for Joints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Joints")
            .field("name", &self.name)
            .field("columns", &self.reader.column_names())
            .finish_non_exhaustive()
    }
}

impl Joints {
    /// Opens the joints file at `path` for the nominal PUMA 600.
    ///
    /// # Errors
    /// [`InstallationError::Read`], [`InstallationError::JointsHeader`].
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with_robot(path, Robot::Puma600(Puma600::nominal()))
    }

    /// Opens the joints file at `path` for the nominal kinematics `robot` (e.g. a URDF
    /// robot's, `RobotDescription::from_text(..).nominal`).
    ///
    /// # Errors
    /// As [`Joints::open`]; [`InstallationError::JointsHeader`] also for a header whose joint
    /// count or units do not match the robot's joint variables.
    pub fn open_with_robot(path: &Path, robot: Robot) -> Result<Self> {
        let name = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|source| InstallationError::Read {
            path: name.clone(),
            source,
        })?;
        Self::from_reader_with_robot(BufReader::new(f), name, robot)
    }

    /// Reads joints from `input` for the nominal PUMA 600; `name` names it in errors.
    ///
    /// # Errors
    /// As [`Joints::open`].
    pub fn from_reader(input: impl BufRead + 'static, name: String) -> Result<Self> {
        Self::from_reader_with_robot(input, name, Robot::Puma600(Puma600::nominal()))
    }

    /// Reads joints from `input` for the nominal kinematics `robot`; `name` names it in
    /// errors.
    ///
    /// # Errors
    /// As [`Joints::open_with_robot`].
    pub fn from_reader_with_robot(
        input: impl BufRead + 'static,
        name: String,
        robot: Robot,
    ) -> Result<Self> {
        let joints: Vec<JointVariable> = prismatic_joints(&robot)
            .into_iter()
            .map(|p| {
                if p {
                    JointVariable::Length
                } else {
                    JointVariable::Angle
                }
            })
            .collect();
        let input: Box<dyn BufRead> = Box::new(input);
        let reader =
            JointsReader::with_joints(input, name.clone(), &joints, DEFAULT_MAX_JOINTS_LINE_BYTES)
                .map_err(|error| InstallationError::JointsHeader { error })?;
        let q = Vec::with_capacity(joints.len());
        Ok(Self {
            reader,
            name,
            robot,
            q,
        })
    }

    /// The file's name as messages give it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The nominal kinematics the positions are computed with.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The joint values of the last row read by [`Joints::next_nominal`], in joint order (rad
    /// for an angle, m for a length; empty before the first).
    pub fn last_q(&self) -> &[f64] {
        &self.q
    }

    /// The nominal position for the sample at `time_s` (the next row, whose time must match
    /// within half a sample period `ts`, s), m.
    ///
    /// # Errors
    /// [`InstallationError::Ingest`] (a row that is missing, malformed or at another time),
    /// [`InstallationError::Joints`] (angles the robot model refuses).
    pub fn next_nominal(&mut self, time_s: f64, ts: f64) -> Result<Point3<f64>> {
        let row = self.reader.joints_for(time_s, ts)?;
        self.q.clear();
        self.q.extend_from_slice(row.q);
        self.robot
            .position(row.q)
            .map_err(|error| InstallationError::Joints {
                file: self.name.clone(),
                line: row.line,
                error,
            })
    }
}
