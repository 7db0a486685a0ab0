//! A robot calibration run's log (thesis Sec. 7.3): per pose (a stand-still of a recorded
//! run, or a pose of a simulated plan) the arm at its joints, the dwell-averaged fix with its
//! covariance (pose, 3-sigma ellipsoid, plot row) and in simulations the true position; all
//! fixes at once on `/estimate/path`; a log line per pose, the warnings, and the summary.

use nalgebra::{Matrix3, Point3};
use serde::Serialize;
use ultrapose_installation::Installation;
use ultrapose_installation::robot_calibration::CalibrationRows;
use ultrapose_kinematics::Robot;
use ultrapose_sim::robot_calibration::{
    CalibrationRobot, RobotPlan, RobotPoseMeasurement, SensorLayout,
};

use crate::arm::ArmPositions;
use crate::channels::Channel;
use crate::error::Result;
use crate::foxglove::LogLevel;
use crate::frame::{Frame, RunLog, Scene};
use crate::track::installation_scene;
use crate::writer::Sink;

/// One pose of a calibration run.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationPose {
    /// When the robot reached the pose (the stand-still's start), s.
    pub start_s: f64,
    /// When its readings were averaged up to (the stand-still's end: the fix's time), s.
    pub end_s: f64,
    /// Its joints, rad (m for a prismatic joint).
    pub joints: Vec<f64>,
    /// The dwell-averaged fix, m (`None`: the stand-still gave no row).
    pub fix_m: Option<[f64; 3]>,
    /// The fix's covariance, m^2.
    pub covariance_m2: Option<Matrix3<f64>>,
    /// The true position (simulations), m.
    pub truth_m: Option<[f64; 3]>,
    /// What the log says of it (on `/log` at its end).
    pub note: String,
}

/// Writes the log of a calibration run on `scene` with poses `poses` (in time order) into
/// `sink`: the arm of `robot` at each pose's start and end (its joints' forward
/// kinematics), the fix with its covariance and the truth at its end, all fixes on
/// `/estimate/path`, each pose's note, the `warnings`, and the summary (`summary` as JSON on
/// `/summary`, `text` on `/log`). Returns the sink.
///
/// # Errors
/// As the sink's.
#[allow(clippy::too_many_arguments)]
pub fn calibration_log<S: Sink, T: Serialize>(
    sink: S,
    scene: Scene,
    name: &str,
    source: &str,
    robot: Option<&Robot>,
    poses: &[CalibrationPose],
    warnings: &[String],
    summary: &T,
    text: &str,
) -> Result<S> {
    let mut log = RunLog::new(sink, scene, name, source);
    let t0 = poses.first().map_or(0.0, |p| p.start_s);
    log.start(t0)?;
    let fixes: Vec<[f64; 3]> = poses.iter().filter_map(|p| p.fix_m).collect();
    log.path(Channel::EstimatePath, t0, &fixes)?;
    let mut arm = robot.map(ArmPositions::new);
    let mut joints_m = Vec::new();
    for p in poses {
        joints_m.clear();
        if let Some(a) = &mut arm {
            a.positions_into(&p.joints, &mut joints_m);
        }
        log.frame(&Frame {
            time_s: p.start_s,
            status: "moving",
            joints_m: &joints_m,
            ..Frame::default()
        })?;
        log.frame(&Frame {
            time_s: p.end_s,
            status: if p.fix_m.is_some() { "fix" } else { "no fix" },
            estimate_m: p.fix_m,
            covariance_m2: p.covariance_m2.filter(|_| p.fix_m.is_some()),
            truth_m: p.truth_m,
            joints_m: &joints_m,
            ..Frame::default()
        })?;
        let level = if p.fix_m.is_some() {
            LogLevel::Info
        } else {
            LogLevel::Warning
        };
        log.log(p.end_s, level, &p.note, 0)?;
    }
    for w in warnings {
        log.log(log.last_time_s(), LogLevel::Warning, w, 0)?;
    }
    log.summary(summary, text)?;
    Ok(log.into_sink())
}

/// The poses of a recorded run's rows ([`CalibrationRows`]): one per stand-still, with its
/// fix and covariance where it gave a row (the rows are the stand-stills with a row, in
/// order) and its status otherwise.
pub fn rows_poses(rows: &CalibrationRows) -> Vec<CalibrationPose> {
    let mut next_row = rows.rows.iter();
    rows.stand_stills
        .iter()
        .map(|s| {
            let row = if s.status.is_row() {
                next_row.next()
            } else {
                None
            };
            let mm = |p: [f64; 3]| p.map(|v| v * 1e3);
            let note = match (row, s.position_m, s.std_m) {
                (Some(_), Some(p), Some(sd)) => format!(
                    "stand-still {}: {:.3}-{:.3} s, fix {:.3?} mm, sd {:.4?} mm",
                    s.index,
                    s.start_s,
                    s.end_s,
                    mm(p),
                    mm(sd)
                ),
                _ => format!(
                    "stand-still {}: {:.3}-{:.3} s, no row: {}",
                    s.index, s.start_s, s.end_s, s.status
                ),
            };
            CalibrationPose {
                start_s: s.start_s,
                end_s: s.end_s,
                joints: match row {
                    Some(r) => r.joints.clone(),
                    None => s.q_rad[..].to_vec(),
                },
                fix_m: row.map(|r| r.position_m.coords.into()),
                covariance_m2: row.map(|r| r.covariance_m2),
                truth_m: None,
                note,
            }
        })
        .collect()
}

/// The log of `calibrate-robot rows`: the stand-stills of `rows` on `installation`'s scene,
/// the arm of `robot` (the robot whose joint log it is), the warnings of `rows` and
/// `summary`/`text`. Returns the sink.
///
/// # Errors
/// As the sink's.
pub fn rows_log<S: Sink, T: Serialize>(
    sink: S,
    installation: &Installation,
    robot: Option<&Robot>,
    rows: &CalibrationRows,
    source: &str,
    summary: &T,
    text: &str,
) -> Result<S> {
    let warnings: Vec<String> = rows
        .stand_still_warnings
        .iter()
        .chain(&rows.warnings)
        .map(ToString::to_string)
        .collect();
    calibration_log(
        sink,
        installation_scene(installation),
        "ultrapose calibrate-robot rows",
        source,
        robot,
        &rows_poses(rows),
        &warnings,
        summary,
        text,
    )
}

/// The robot of a calibration model, for drawing it: the PUMA 600 in closed form, a DH
/// chain, a URDF chain as its DH chain (`None` if it has none).
pub fn calibration_arm(robot: &CalibrationRobot) -> Option<Robot> {
    match robot {
        CalibrationRobot::Puma600(p) => Some(Robot::Puma600(p.clone())),
        CalibrationRobot::Dh(c) => Some(Robot::Chain(c.clone())),
        CalibrationRobot::Urdf(s) => s.to_dh_chain().ok().map(Robot::Chain),
    }
}

/// The log of `calibrate-robot simulate`: the poses of `plan` as executed (each held
/// `dwell_s` after a move of `move_s`; the fix at the end of its dwell), with the measured
/// fixes and covariances and the true positions of `measurements`, on the scene of `layout`
/// (microphones `M1`.., reference senders `R1`..), the arm of `robot` (the nominal
/// kinematics), and the fit's `report` (JSON on `/summary`, its text on `/log`). Returns
/// the sink.
///
/// # Errors
/// As the sink's.
pub fn simulation_calibration_log<S: Sink, T: Serialize + std::fmt::Display>(
    sink: S,
    layout: &SensorLayout,
    robot: &CalibrationRobot,
    plan: &RobotPlan,
    measurements: &[RobotPoseMeasurement],
    report: &T,
) -> Result<S> {
    let named = |prefix: &str, points: &[Point3<f64>]| -> Vec<(String, [f64; 3])> {
        points
            .iter()
            .enumerate()
            .map(|(i, p)| (format!("{prefix}{}", i + 1), p.coords.into()))
            .collect()
    };
    let scene = Scene {
        microphones: named("M", &layout.microphones),
        references: named("R", &layout.references),
    };
    let period = plan.dwell_s + plan.move_s;
    let poses: Vec<CalibrationPose> = measurements
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let start_s = k as f64 * period;
            let end_s = start_s + plan.dwell_s;
            let p: [f64; 3] = m.position_m.coords.into();
            let e = (m.position_m - m.true_position_m) * 1e3;
            CalibrationPose {
                start_s,
                end_s,
                joints: m.joints.clone(),
                fix_m: Some(p),
                covariance_m2: Some(m.covariance_m2),
                truth_m: Some(m.true_position_m.coords.into()),
                note: format!(
                    "pose {k}: {start_s:.3}-{end_s:.3} s, fix minus truth [{:.4}, {:.4}, {:.4}] mm",
                    e.x, e.y, e.z
                ),
            }
        })
        .collect();
    let arm = calibration_arm(robot);
    calibration_log(
        sink,
        scene,
        "ultrapose calibrate-robot simulate",
        "simulation",
        arm.as_ref(),
        &poses,
        &[],
        report,
        &report.to_string(),
    )
}
