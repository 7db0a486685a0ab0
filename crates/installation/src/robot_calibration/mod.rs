//! Robot kinematic calibration on a real installation (thesis Ch. 1, Sec. 7.3): the plan
//! file, calibration rows from a recorded run (stand-stills in the joint log, averaged
//! readings, the fix of each stand-still with its diagnosis), the file of rows, and the
//! assessment of the fit.
//!
//! Simulating a calibration run (plans, their execution with the full sensor model, plan
//! design) is `ultrapose_sim::robot_calibration`; this module takes an [`Installation`]
//! (`MICS.toml`, `REF.toml`, `NOISE.toml`) as the sensor and turns it into the simulation's
//! plain [`SensorLayout`] where the dwell
//! estimator needs one ([`Installation::calibration_layout`]).
//!
//! | file | concern |
//! | --- | --- |
//! | `plan` | the plan file: [`PlanFile`], [`parse_plan`], [`read_plan`], [`parse_robot_plan`], [`read_robot_plan`]; the reference modes' check |
//! | `plan_report` | a plan's predicted accuracy and the design trade-off: [`PlanReport`], [`DesignReport`] |
//! | `robot_plan_report` | a plan of any robot with its identified parameters' predicted accuracy: [`RobotPlanReport`] |
//! | `sensor` | the installation as the dwell estimator's sensor layout |
//! | `joint_log` | the robot's joint log ([`JointLog`]) |
//! | `collect` | sorting readings into the stand-stills' windows; carrier slips, drift |
//! | `fix` | a stand-still's fix with a bad microphone left out ([`fix_with_drop_one`]) |
//! | `diagnosis` | plan matching, clock offsets, the causes of an implausible chi-square |
//! | `report` | per-stand-still reports and the reference sender's atmosphere |
//! | `warnings` | [`RowsWarning`] |
//! | `rows` | [`rows_from_recording`]: the pipeline |
//! | `rows_file` | `ROWS.csv`: [`rows_csv`], [`parse_rows`] |
//! | `assess` | the fit's [`Assessment`] and its [`FitWarning`]s |
//! | `fit_report` | a fit with its assessment as a report: [`FitReport`] (`Display`, `Serialize`) |
//! | `solve` | [`solve_rows`]: the parameter set of a robot ([`ModelKind`]), the fit of a file of rows |
//! | `experiment` | [`simulate_calibration`]: a plan executed on a robot with known errors, fitted |
//!
//! [`Installation`]: crate::Installation
//! [`Installation::calibration_layout`]: crate::Installation::calibration_layout

mod assess;
mod collect;
mod diagnosis;
mod experiment;
mod fit_report;
mod fix;
mod joint_log;
mod plan;
mod plan_report;
mod report;
mod robot_plan_report;
mod rows;
mod rows_file;
mod sensor;
mod solve;
mod warnings;

pub use crate::calibration_error::{CalibrationError, MAX_REASONS_SHOWN};
pub use assess::{Assessment, FitAssessment, FitWarning, assess};
pub use collect::{MAX_STORED_READINGS, drift_within_window, free_of_slips};
pub use diagnosis::{PLAN_MATCH_RAD, match_plan, offset_diagnosis, plan_mismatches};
pub use experiment::{
    SimulatedCalibration, SimulationReport, fit_simulation, simulate_calibration, simulate_poses,
};
pub use fit_report::FitReport;
pub use fix::fix_with_drop_one;
pub use joint_log::JointLog;
pub use plan::{
    InstallationSensor, MAX_COORDINATE_M, PlanFile, PlanOf, PlanSensor, PlanSettings,
    check_reference_mode, parse_plan, parse_robot_plan, read_plan, read_robot_plan,
};
pub use plan_report::{DESIGN_DWELLS_S, DESIGN_POSE_COUNTS, DesignReport, PlanReport};
pub use report::{
    DRIFT_WARNING_S, GATED_SHARE_WARNING, GRADIENT_WARNING_S_PER_M2, ReferenceAtmosphere,
    RowStatus, SPEED_WARNING_M_PER_S, StandStillReport,
};
pub use robot_plan_report::RobotPlanReport;
pub use rows::{CalibrationRows, RowsOptions, rows_from_recording, rows_from_recording_of};
pub use rows_file::{MIN_SIGMA_M, RowsFileWarning, parse_rows, rows_csv};
pub use sensor::with_room_noise;
pub use solve::{
    ModelKind, ParsedRows, SolveOptions, calibration_model, joint_kinds, reach_limit_m, solve_rows,
};
pub use warnings::RowsWarning;
// The simulation's types the API takes and returns.
pub use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, CalibrationRobot, PlanRecording, RobotPlan,
    RobotPoseMeasurement, SensorLayout,
};
pub use ultrapose_sim::stand_still::{JointSample, StandStillOptions};
