//! The one error type of the simulation crate.

/// Everything that can go wrong building or running a simulation.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario or data file is malformed or has a value outside its accepted range.
    #[error("{source_name}:{line}:{column}: {field}: {message}")]
    InvalidFile {
        /// File name (or another name for the text source).
        source_name: String,
        /// 1-based line (0 when unknown).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// Field path, e.g. `controller.sample_rate_hz`.
        field: String,
        /// What is wrong, including the accepted range.
        message: String,
    },
    /// A scenario built in code has a field outside its accepted range (files are checked
    /// where the field is written: [`SimError::InvalidFile`]).
    #[error("invalid scenario: {field}: {message}")]
    InvalidScenario {
        /// Field path, e.g. `controller.substeps`.
        field: &'static str,
        /// The value and the accepted range.
        message: String,
    },
    /// A trajectory description is inconsistent.
    #[error("invalid trajectory: {message}")]
    InvalidTrajectory {
        /// What is wrong.
        message: String,
    },
    /// The controller realization is inconsistent (polynomial degrees, non-monic `R`).
    #[error("invalid controller: {message}")]
    InvalidController {
        /// What is wrong.
        message: String,
    },
    /// A Monte Carlo result file is not what a sweep wrote: malformed, edited or damaged
    /// (its content hash differs), or holding a value outside its range.
    #[error("{source_name}: {message}")]
    InvalidResultFile {
        /// File name.
        source_name: String,
        /// What is wrong.
        message: String,
    },
    /// Monte Carlo result files cannot be merged.
    #[error("cannot merge Monte Carlo results: {message}")]
    Merge {
        /// What is wrong.
        message: String,
    },
    /// Worker threads could not be started.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// The reason.
        message: String,
    },
    /// The desired trajectory leaves the nominal robot's workspace.
    #[error("the trajectory is unreachable at t = {time_s:.3} s: {source}")]
    UnreachableTrajectory {
        /// First time at which it is unreachable, s.
        time_s: f64,
        /// Why.
        #[source]
        source: ultrapose_kinematics::KinematicsError,
    },
    /// No preset of that name.
    #[error("unknown preset {name:?}; see `ultrapose_sim::preset_list` (known: {known})")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known names, comma separated.
        known: String,
    },
    /// The controller design failed.
    #[error("controller design: {0}")]
    Design(#[from] ultrapose_control::ControlError),
    /// A linear-systems computation failed.
    #[error("linear systems: {0}")]
    Lti(#[from] ultrapose_lti::LtiError),
    /// A kinematics computation failed during the run (or, in the open-loop experiment, the
    /// desired trajectory has no nominal inverse).
    #[error("kinematics at t = {time_s:.3} s: {source}")]
    Kinematics {
        /// Simulated time, s.
        time_s: f64,
        /// The kinematics error.
        #[source]
        source: ultrapose_kinematics::KinematicsError,
    },
    /// The simulated ultrasound sensor or its estimators failed inside a closed-loop or
    /// robot-calibration simulation: the sensor's own error ([`SimError::OutOfRange`],
    /// [`SimError::Estimation`], ...), said to come from the sensor.
    #[error("ultrasound sensor: {0}")]
    Sensor(Box<SimError>),
    /// No open-loop preset of that name (`open_loop::open_loop_preset`).
    #[error("unknown open-loop preset {name:?} (known: {known})")]
    UnknownOpenLoopPreset {
        /// The name asked for.
        name: String,
        /// The known names, comma separated.
        known: String,
    },
    /// A parameter of the simulated sensor or the open-loop experiment is outside its
    /// accepted range.
    #[error("{name} = {value} is outside the accepted range {accepted}")]
    OutOfRange {
        /// Parameter name with unit.
        name: &'static str,
        /// Value received.
        value: f64,
        /// Accepted range.
        accepted: &'static str,
    },
    /// The sensor's estimators (reference filter, EKF, tracker) failed.
    #[error("estimation: {0}")]
    Estimation(#[from] ultrapose_estimation::EstimationError),
    /// The noise realization failed.
    #[error("noise realization: {0}")]
    Turbulence(#[from] ultrapose_turbulence::TurbulenceError),
    /// The closed loop diverged (a state became non-finite or huge).
    #[error("the closed loop diverged at t = {time_s:.3} s ({what})")]
    Diverged {
        /// Simulated time, s.
        time_s: f64,
        /// Which quantity.
        what: String,
    },
    /// Robot calibration (`robot_calibration`): the least squares or its identifiability check
    /// failed (the message names the parameters).
    #[error("robot calibration: {0}")]
    Calibration(#[from] ultrapose_kinematics::KinematicsError),
    /// A robot calibration plan or study has a value outside its accepted range.
    #[error("invalid calibration plan: {field}: {message}")]
    InvalidCalibrationPlan {
        /// The field, with unit (`dwell_s`, `poses[3]`).
        field: String,
        /// What is wrong, including the accepted range.
        message: String,
    },
    /// Recorded stand-still data (joint log, averaged readings) or their options are invalid.
    #[error("invalid stand-still data: {field}: {message}")]
    InvalidStandStill {
        /// The field (`joints[5]`, `tolerance_rad`, `moving[2]`).
        field: String,
        /// What is wrong, including the accepted range.
        message: String,
    },
}

impl SimError {
    /// This error, said to come from the simulated sensor of a larger simulation
    /// ([`SimError::Sensor`]).
    pub fn in_sensor(self) -> Self {
        Self::Sensor(Box::new(self))
    }
}

/// Result alias of this crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;
