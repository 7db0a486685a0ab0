//! Why a robot calibration plan, a recorded calibration run or a file of rows was refused
//! (`InstallationError::Calibration`).

use ultrapose_input::FieldError;
use ultrapose_sim::SimError;

/// Why robot calibration from an installation's files and recordings could not go on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// The plan file is malformed or a value is outside its range: file, line, column,
    /// field, accepted range.
    #[error(transparent)]
    PlanFile(#[from] FieldError),
    /// The plan's own checks failed where no location in the file names the cause.
    #[error("{source_name}: invalid plan")]
    InvalidPlan {
        /// The plan file.
        source_name: String,
        /// Why.
        #[source]
        error: Box<SimError>,
    },
    /// A reference mode of the atmosphere handling without a reference sender.
    #[error(
        "{name} needs a reference sender and {whose} has none: {remedy}, or \
         AtmosphereHandling::Known (a calibrated atmosphere, no reference sender)"
    )]
    NeedsReference {
        /// The handling (`AtmosphereHandling::ReferenceKriging (the default)`).
        name: &'static str,
        /// Whose sensor lacks one.
        whose: String,
        /// What gives one.
        remedy: String,
    },
    /// The joint log's times go back.
    #[error(
        "{file}:{line}: time_s {time_s} s is before line {previous_line}'s {previous_s} s; \
         accepted: times in order"
    )]
    JointLogOutOfOrder {
        /// The joint log.
        file: String,
        /// Line, 1-based.
        line: u64,
        /// Its time, s.
        time_s: f64,
        /// The line before it.
        previous_line: u64,
        /// That line's time, s.
        previous_s: f64,
    },
    /// The stand-still search refused the joint log.
    #[error("{file}: {error}")]
    StandStills {
        /// The joint log.
        file: String,
        /// Why.
        error: Box<SimError>,
    },
    /// No stand-still in the joint log.
    #[error(
        "{file}: no stand-still in {samples} joint samples{span}: no run of samples stays within \
         {tolerance_deg} deg (StandStillOptions::tolerance_rad) of its first for \
         StandStillOptions::min_dwell_s = {min_dwell_s} s (a coarser tolerance or a shorter \
         StandStillOptions::min_dwell_s may find them)"
    )]
    NoStandStill {
        /// The joint log.
        file: String,
        /// Its samples.
        samples: usize,
        /// ` over A s to B s`, or empty.
        span: String,
        /// The joint tolerance, deg.
        tolerance_deg: f64,
        /// The shortest stand-still, s.
        min_dwell_s: f64,
    },
    /// A reference recording's values are not of the moving sender's kind.
    #[error("{source_name}: its values are {kind} but the moving sender's are {moving}")]
    KindMismatch {
        /// The reference recording.
        source_name: String,
        /// Its kind.
        kind: &'static str,
        /// The moving sender's.
        moving: &'static str,
    },
    /// More readings in the windows than are kept in memory.
    #[error(
        "{source_name}: more than {limit} readings in the stand-stills' windows; split the run"
    )]
    TooManyReadings {
        /// The recording.
        source_name: String,
        /// The limit.
        limit: usize,
    },
    /// Most stand-stills are not where their joints put the sender: the run is misaligned.
    #[error(
        "{far} of {stand_stills} stand-stills are not where their joints put the sender: {list}; \
         {what}{diagnosis}. Check that the readings and the joint log share a clock (no offset \
         between them), that the joint log is this run's, and that MICS.toml's microphones \
         are in the robot's base frame; no rows written"
    )]
    Misaligned {
        /// Stand-stills refused.
        far: usize,
        /// Stand-stills found.
        stand_stills: usize,
        /// The refused ones, shortened.
        list: String,
        /// What the refusal means.
        what: String,
        /// The clock offset they show, or empty.
        diagnosis: String,
    },
    /// No reading of the moving sender in any window.
    #[error(
        "{source_name}: none of the moving sender's readings falls into the {stand_stills} \
         stand-stills of {joints_file} ({start_s:.1} s to {end_s:.1} s): do the readings and the \
         joint log share a clock?"
    )]
    NoReadingInStandStills {
        /// The recording.
        source_name: String,
        /// Stand-stills found.
        stand_stills: usize,
        /// The joint log.
        joints_file: String,
        /// The first stand-still's start, s.
        start_s: f64,
        /// The last one's end, s.
        end_s: f64,
    },
    /// No stand-still gave a row.
    #[error("no stand-still gave a row (of {stand_stills} in {joints_file}): {}", shown(.reasons))]
    NoRows {
        /// Stand-stills found.
        stand_stills: usize,
        /// The joint log.
        joints_file: String,
        /// Every reason (the message shows the first [`MAX_REASONS_SHOWN`]).
        reasons: Vec<String>,
    },
    /// A file of rows (`ROWS.csv`) is malformed: the message names the file, the line (and
    /// column) and what is accepted.
    #[error("{message}")]
    RowsFile {
        /// Where and why.
        message: String,
    },
    /// The simulation of a calibration run refused its plan, sensor or robot, or failed.
    #[error(transparent)]
    Simulation(Box<SimError>),
    /// Table 8.2's parameters were asked of a robot other than the PUMA 600.
    #[error("ModelKind::Table82 applies to the PUMA 600 only; use ModelKind::Dh for {robot}")]
    ModelForRobot {
        /// The robot, as given (its file).
        robot: String,
    },
    /// A row of a file of rows that the fit refuses.
    #[error("{file}:{line}: {field}: {message}")]
    Row {
        /// The file of rows.
        file: String,
        /// The row's line, 1-based.
        line: usize,
        /// The field refused.
        field: String,
        /// Why, with the accepted range.
        message: String,
    },
    /// The fit failed (e.g. parameters the rows cannot identify, named).
    #[error("calibrating {robot} from {file} ({rows} rows)")]
    Fit {
        /// The robot (`puma600` or its file).
        robot: String,
        /// The rows' source.
        file: String,
        /// The number of rows.
        rows: usize,
        /// Why.
        #[source]
        error: Box<ultrapose_kinematics::KinematicsError>,
    },
    /// The origin parameter set was asked of a robot that is not a URDF chain.
    #[error(
        "the origin parameter set (the joint origins' offsets) applies to a URDF robot only; \
         use the dh parameter set for {robot}"
    )]
    OriginModelForRobot {
        /// The robot, as given (its file).
        robot: String,
    },
}

impl From<SimError> for CalibrationError {
    fn from(e: SimError) -> Self {
        Self::Simulation(Box::new(e))
    }
}

/// Reasons [`CalibrationError::NoRows`] shows.
pub const MAX_REASONS_SHOWN: usize = 10;

fn shown(reasons: &[String]) -> String {
    let mut why: Vec<String> = reasons.iter().take(MAX_REASONS_SHOWN).cloned().collect();
    if reasons.len() > MAX_REASONS_SHOWN {
        why.push(format!(
            "{} more not shown",
            reasons.len() - MAX_REASONS_SHOWN
        ));
    }
    why.join("; ")
}
