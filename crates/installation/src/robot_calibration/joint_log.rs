//! The robot's joint log of a calibration run (CSV `time_s,q1_rad,q2_rad,q3_rad` for the
//! PUMA 600, `time_s,q1_rad,...,qN_rad` with `q<j>_m` for a prismatic joint for any robot, as
//! for tracking with joints), in which the stand-stills are found.

use std::io::BufRead;
use std::path::Path;

use ultrapose_ingest::setup::{DEFAULT_MAX_JOINTS_LINE_BYTES, JointVariable, JointsReader};
use ultrapose_kinematics::JointKind;
use ultrapose_sim::robot_calibration::CalibrationRobot;
use ultrapose_sim::stand_still::JointSample;

use super::solve::joint_kinds;

use crate::calibration_error::CalibrationError;
use crate::error::{InstallationError, Result};

/// The joint samples of a run, in time order, with the file's name for messages.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLog {
    /// The file, as messages name it.
    pub file: String,
    /// The samples (time, s; joints, rad), times not decreasing.
    pub samples: Vec<JointSample>,
}

impl JointLog {
    /// Reads the joint log at `path`.
    ///
    /// # Errors
    /// [`InstallationError::Read`]; as [`Self::from_reader`].
    pub fn read(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|source| InstallationError::Read {
            path: name.clone(),
            source,
        })?;
        Self::from_reader(std::io::BufReader::new(f), &name)
    }

    /// Reads the joint log at `path` of `robot`: one column per joint, `q<j>_rad` or
    /// `q<j>_deg` for a revolute joint, `q<j>_m` for a prismatic one.
    ///
    /// # Errors
    /// [`InstallationError::Read`]; as [`Self::from_reader_for`].
    pub fn read_for(path: &Path, robot: &CalibrationRobot) -> Result<Self> {
        let name = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|source| InstallationError::Read {
            path: name.clone(),
            source,
        })?;
        Self::from_reader_for(std::io::BufReader::new(f), &name, robot)
    }

    /// Reads a joint log of the PUMA 600's three angles from `input`, named `name` in
    /// messages.
    ///
    /// # Errors
    /// [`InstallationError::Ingest`] (a malformed header or row, located);
    /// [`CalibrationError::JointLogOutOfOrder`] (times that go back).
    pub fn from_reader(input: impl BufRead, name: &str) -> Result<Self> {
        Self::with_joints(input, name, &[JointVariable::Angle; 3])
    }

    /// Reads a joint log of `robot`'s joints from `input`, named `name` in messages.
    ///
    /// # Errors
    /// As [`Self::from_reader`] (a header of another joint count is refused, naming both).
    pub fn from_reader_for(
        input: impl BufRead,
        name: &str,
        robot: &CalibrationRobot,
    ) -> Result<Self> {
        let joints: Vec<JointVariable> = joint_kinds(robot)
            .into_iter()
            .map(|k| match k {
                JointKind::Prismatic => JointVariable::Length,
                _ => JointVariable::Angle,
            })
            .collect();
        Self::with_joints(input, name, &joints)
    }

    fn with_joints(input: impl BufRead, name: &str, joints: &[JointVariable]) -> Result<Self> {
        let mut reader = JointsReader::with_joints(
            input,
            name.to_string(),
            joints,
            DEFAULT_MAX_JOINTS_LINE_BYTES,
        )?;
        let mut samples = Vec::new();
        let mut previous: Option<(u64, f64)> = None;
        while let Some(row) = reader.next_joints()? {
            if let Some((line, t)) = previous
                && row.time_s < t
            {
                return Err(CalibrationError::JointLogOutOfOrder {
                    file: name.to_string(),
                    line: row.line,
                    time_s: row.time_s,
                    previous_line: line,
                    previous_s: t,
                }
                .into());
            }
            previous = Some((row.line, row.time_s));
            samples.push(JointSample {
                time_s: row.time_s,
                q_rad: row.q.to_vec(),
            });
        }
        Ok(Self {
            file: name.to_string(),
            samples,
        })
    }
}
