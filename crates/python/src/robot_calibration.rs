//! Robot calibration rows from a recorded run (thesis Ch. 1, Sec. 7.3):
//! `ultrapose_installation::robot_calibration::rows_from_recording_of`, as `ultrapose
//! calibrate-robot rows`.

use std::path::Path;

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use ultrapose_installation::robot_calibration::{
    AtmosphereHandling, JointLog, RowsOptions, StandStillOptions, read_robot_plan, rows_csv,
    rows_from_recording_of,
};
use ultrapose_installation::{Measurements, TrackingOptions};
use ultrapose_turbulence::realize::NoiseSet;

use crate::arrays::{array2, array3, push_matrix3};
use crate::to_py_err;

/// A finite value for which `ok` holds, else an error naming it as in Python.
fn in_range(name: &str, v: f64, ok: bool, accepted: &str) -> PyResult<()> {
    if v.is_finite() && ok {
        Ok(())
    } else {
        Err(to_py_err(format!(
            "{name} = {v} is outside the accepted range {accepted}"
        )))
    }
}

/// `Installation.calibration_rows` (its docstring there).
#[allow(clippy::too_many_arguments)]
pub(crate) fn calibration_rows<'py>(
    py: Python<'py>,
    installation: &ultrapose_installation::Installation,
    path: &str,
    joints: &str,
    plan: Option<&str>,
    robot: Option<&str>,
    settle_s: f64,
    min_dwell_s: f64,
    joint_tolerance_deg: f64,
    noise: &str,
    atmosphere: &str,
    nominal_tolerance_m: f64,
    sender: Option<String>,
    sample_period_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let t = joint_tolerance_deg;
    in_range("joint_tolerance_deg", t, t > 0.0 && t <= 5.0, "(0, 5] deg")?;
    let d = min_dwell_s;
    in_range("min_dwell_s", d, d > 0.0 && d <= 3600.0, "(0, 3600] s")?;
    in_range(
        "settle_s",
        settle_s,
        settle_s >= 0.0 && settle_s < d,
        "[0, min_dwell_s) s",
    )?;
    let ts = sample_period_s;
    in_range("sample_period_s", ts, ts > 0.0 && ts <= 10.0, "(0, 10] s")?;
    let noise = NoiseSet::by_name(noise).ok_or_else(|| {
        to_py_err(format!(
            "noise {noise:?} is not a noise set (accepted: \"nc1\", \"nc2\"); a fitted room's model comes with the installation (NOISE.toml)"
        ))
    })?;
    let atmosphere = match atmosphere {
        "kriging" => AtmosphereHandling::ReferenceKriging,
        "inverse-speed" => AtmosphereHandling::ReferenceInverseSpeed,
        "known" => AtmosphereHandling::Known,
        other => {
            return Err(to_py_err(format!(
                "unknown atmosphere {other:?}; accepted: \"kriging\", \"inverse-speed\", \"known\""
            )));
        }
    };
    let options = RowsOptions {
        stand_still: StandStillOptions {
            tolerance_rad: t.to_radians(),
            min_dwell_s: d,
            settle_s,
            ..StandStillOptions::default()
        },
        nominal_tolerance_m,
        atmosphere,
        noise,
        sender: sender.clone(),
    };
    // The library's checks (nominal_tolerance_m, the stand-still options), as the CLI's.
    options.validate().map_err(to_py_err)?;
    let robot = calibration_robot(robot)?;
    let reading = TrackingOptions {
        sender,
        sample_period_s: ts,
        ..TrackingOptions::default()
    };
    let result = py
        .detach(|| -> Result<_, String> {
            let plan = plan
                .map(|p| read_robot_plan(Path::new(p), &robot).map_err(|e| e.to_string()))
                .transpose()?;
            let joints =
                JointLog::read_for(Path::new(joints), &robot).map_err(|e| e.to_string())?;
            let recording =
                Measurements::open(Path::new(path), None, &reading).map_err(|e| e.to_string())?;
            rows_from_recording_of(
                &robot,
                installation,
                recording,
                None,
                &joints,
                plan.as_ref().map(|p| &p.plan),
                &options,
            )
            .map_err(|e| e.to_string())
        })
        .map_err(to_py_err)?;
    let n = result.rows.len();
    let k = robot.joint_count();
    let mut q = Vec::with_capacity(n * k);
    let mut p = Vec::with_capacity(n * 3);
    let mut c = Vec::with_capacity(n * 9);
    for r in &result.rows {
        q.extend_from_slice(&r.joints);
        p.extend_from_slice(&[r.position_m.x, r.position_m.y, r.position_m.z]);
        push_matrix3(&mut c, &r.covariance_m2);
    }
    let out = PyDict::new(py);
    let q: Bound<'py, PyArray2<f64>> = array2(py, q, n, k)?;
    out.set_item("joints_rad", q)?;
    out.set_item("position_m", array2(py, p, n, 3)?)?;
    out.set_item("covariance_m2", array3(py, c, (n, 3, 3))?)?;
    out.set_item("rows_csv", rows_csv(&result.rows, k))?;
    out.set_item("stand_stills", result.stand_stills.len())?;
    out.set_item(
        "warnings",
        result
            .stand_still_warnings
            .iter()
            .chain(&result.warnings)
            .map(ToString::to_string)
            .collect::<Vec<_>>(),
    )?;
    Ok(out)
}

// ---- plan, simulate, solve (`calibrate-robot plan | simulate | solve`) ----------------------

use numpy::{AllowTypeChange, PyArrayLike1};
use ultrapose_installation::RoomNoise;
use ultrapose_installation::robot_calibration::{
    CalibrationPlan, CalibrationRobot, ModelKind, PlanFile, PlanReport, PlanSensor, RobotPlan,
    RobotPlanReport, SensorLayout, SolveOptions, fit_simulation, simulate_poses, solve_rows,
};
use ultrapose_kinematics::calibration::{CalibrationOptions, Observation};
use ultrapose_kinematics::{KinematicErrorParams, Puma600};
use ultrapose_sim::robot_calibration::{RobotSpreadOptions, SpreadOptions};

use crate::arrays::{json_to_py, point};

/// The thesis layout's default centre (the TC1 circle centre), m (as `calibrate-robot`).
const DEFAULT_CENTRE_M: [f64; 3] = [0.5, 0.149, 0.0];

fn noise_set(name: &str) -> PyResult<NoiseSet> {
    NoiseSet::by_name(name).ok_or_else(|| {
        to_py_err(format!(
            "noise {name:?} is not a noise set (accepted: \"nc1\", \"nc2\")"
        ))
    })
}

fn handling(name: &str) -> PyResult<AtmosphereHandling> {
    name.parse::<AtmosphereHandling>().map_err(to_py_err)
}

fn read_text(path: &str, what: &str) -> PyResult<String> {
    std::fs::read_to_string(path).map_err(|e| to_py_err(format!("{what} {path}: {e}")))
}

/// The robot of `robot`: the PUMA 600 for `None` or `"puma600"`, else a robot file (URDF or
/// TOML).
fn calibration_robot(robot: Option<&str>) -> PyResult<CalibrationRobot> {
    match robot {
        None | Some("puma600") => Ok(CalibrationRobot::Puma600(Puma600::nominal())),
        Some(path) => {
            CalibrationRobot::from_text(&read_text(path, "reading the robot file")?, path)
                .map_err(to_py_err)
        }
    }
}

/// The thesis layout's centre of `centre_m` (m; None: [`DEFAULT_CENTRE_M`]).
fn centre_of(
    centre_m: Option<&PyArrayLike1<'_, f64, AllowTypeChange>>,
) -> PyResult<nalgebra::Point3<f64>> {
    match centre_m {
        Some(c) => point(c, "centre_m"),
        None => Ok(nalgebra::Point3::from(DEFAULT_CENTRE_M)),
    }
}

fn layout(
    centre_m: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
    noise: NoiseSet,
) -> PyResult<SensorLayout> {
    Ok(SensorLayout::thesis(centre_of(centre_m.as_ref())?, noise))
}

/// A robot calibration plan (thesis Sec. 7.3), as `ultrapose calibrate-robot plan --json`:
/// `poses` stand-still poses of `dwell_s` s each (including `settle_s` s of settling, then
/// `move_s` s to the next) spread over a box of half-width `half_extent_m` m about the
/// reference sender of the thesis sensor layout centred at `centre_m` (m, default
/// (0.5, 0.149, 0); microphones 1 m along +x, +y, +z, Sec. 8.1.1). `robot`: None or
/// "puma600" for the PUMA 600, else a robot file (URDF or robot TOML). `noise`: "nc1" or
/// "nc2" (Table 8.3); `atmosphere`: "kriging", "inverse-speed" or "known".
///
/// Returns a dict: `plan` (poses in rad, m for a prismatic joint, dwell_s, settle_s,
/// move_s, sample_rate_hz, reference_rate_hz), `total_time_s` (s), `poses_rad`, an
/// (n, joints) array, and the predicted accuracy, `(sum J^T C^-1 J)^-1` over the poses: for
/// the PUMA 600 `predicted_std` (p1_m..p3_m in m, p4_rad..p6_rad in rad); for another robot
/// `parameters`, one dict per error parameter (`name`, `kind` "length" or "angle",
/// `predicted_std` in m or rad, None for one the poses cannot identify), as `calibrate-robot
/// plan --robot FILE --json`; and `plan_toml`, the text of the plan file `calibrate-robot plan
/// --out PLAN.toml` writes (naming `robot` for a robot file; `simulate_calibration` and
/// `Installation.calibration_rows` read it back). Runs with the GIL released.
#[pyfunction]
#[pyo3(signature = (poses = 20, dwell_s = 40.0, *, robot = None, centre_m = None, noise = "nc1", atmosphere = "kriging", settle_s = 2.0, move_s = 5.0, half_extent_m = 0.3))]
#[allow(clippy::too_many_arguments)]
fn calibration_plan<'py>(
    py: Python<'py>,
    poses: usize,
    dwell_s: f64,
    robot: Option<&str>,
    centre_m: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
    noise: &str,
    atmosphere: &str,
    settle_s: f64,
    move_s: f64,
    half_extent_m: f64,
) -> PyResult<Bound<'py, PyDict>> {
    in_range(
        "half_extent_m",
        half_extent_m,
        (0.01..=2.0).contains(&half_extent_m),
        "[0.01, 2] m",
    )?;
    let robot_name = robot;
    let robot = calibration_robot(robot)?;
    let centre = centre_of(centre_m.as_ref())?;
    let layout = layout(centre_m, noise_set(noise)?)?;
    let handling = handling(atmosphere)?;
    let spread = SpreadOptions {
        centre_m: layout.references.first().copied(),
        half_extent_m: nalgebra::Vector3::repeat(half_extent_m),
        settle_s,
        move_s,
        ..SpreadOptions::default()
    };
    let (json, toml, poses_flat, n, k) = py
        .detach(|| -> Result<_, String> {
            let (json, plan) = match &robot {
                CalibrationRobot::Puma600(p) => {
                    let plan = CalibrationPlan::spread(p, &layout, poses, dwell_s, &spread)
                        .map_err(|e| e.to_string())?;
                    let report =
                        PlanReport::new(p, &layout, plan, handling).map_err(|e| e.to_string())?;
                    let json = serde_json::to_string(&report).map_err(|e| e.to_string())?;
                    (json, RobotPlan::from(report.plan))
                }
                other => {
                    let options = RobotSpreadOptions {
                        spread,
                        ..RobotSpreadOptions::default()
                    };
                    let plan = RobotPlan::spread(other, &layout, poses, dwell_s, &options)
                        .map_err(|e| e.to_string())?;
                    let report = RobotPlanReport::new(other, &layout, plan, handling)
                        .map_err(|e| e.to_string())?;
                    let json = serde_json::to_string(&report).map_err(|e| e.to_string())?;
                    (json, report.plan)
                }
            };
            let n = plan.poses.len();
            let k = plan.poses.first().map_or(0, Vec::len);
            // The plan file `calibrate-robot plan --out` writes for the same options.
            let sensor = PlanSensor::Thesis([centre.x, centre.y, centre.z]);
            let mut file = PlanFile::new(plan.clone(), &sensor, handling, noise, None);
            if let (Some(name), false) = (robot_name, matches!(robot, CalibrationRobot::Puma600(_)))
            {
                file = file.for_robot(name);
            }
            let toml = file.to_text().map_err(|e| e.to_string())?;
            Ok((json, toml, plan.poses.concat(), n, k))
        })
        .map_err(to_py_err)?;
    let out: Bound<'py, PyDict> = json_to_py(py, &json)?.cast_into()?;
    out.set_item("poses_rad", array2(py, poses_flat, n, k)?)?;
    out.set_item("plan_toml", toml)?;
    Ok(out)
}

/// The plan of `simulate_calibration`'s `plan` argument: a plan file's path, a dict of
/// `calibration_plan` (its `plan`), or `None`; with the sensor and settings a plan file
/// records.
fn plan_of(
    plan: Option<&Bound<'_, PyAny>>,
    robot: &CalibrationRobot,
) -> PyResult<(
    Option<RobotPlan>,
    Option<ultrapose_installation::robot_calibration::PlanOf<RobotPlan>>,
)> {
    let Some(plan) = plan else {
        return Ok((None, None));
    };
    if let Ok(path) = plan.extract::<String>() {
        let file = read_robot_plan(Path::new(&path), robot).map_err(to_py_err)?;
        return Ok((Some(file.plan.clone()), Some(file)));
    }
    let dict = plan.cast::<PyDict>().map_err(|_| {
        to_py_err("plan must be a plan file's path, a dict of calibration_plan or None")
    })?;
    let inner = match dict.get_item("plan")? {
        Some(p) => p,
        None => dict.clone().into_any(),
    };
    let text: String = py_json_dumps(&inner)?;
    let plan: RobotPlan = serde_json::from_str(&text)
        .map_err(|e| to_py_err(format!("plan: {e} (a dict of calibration_plan)")))?;
    Ok((Some(plan), None))
}

fn py_json_dumps(v: &Bound<'_, PyAny>) -> PyResult<String> {
    let py = v.py();
    // numpy arrays (poses_rad) to lists first.
    let v = if v.hasattr("tolist")? {
        v.call_method0("tolist")?
    } else {
        v.clone()
    };
    py.import("json")?.call_method1("dumps", (v,))?.extract()
}

/// The error parameters of `errors` for `robot`: for the PUMA 600 `"kp1"`, `"kp2"` (thesis
/// Table 8.2), `"none"` or six values; for another robot `"none"` or one value per
/// parameter; SI units (m, rad).
fn error_params(robot: &CalibrationRobot, errors: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let n = robot.model().parameters().len();
    if let Ok(name) = errors.extract::<String>() {
        return match (name.as_str(), robot) {
            ("none", _) => Ok(vec![0.0; n]),
            ("kp1", CalibrationRobot::Puma600(_)) => {
                Ok(KinematicErrorParams::kp1().as_array().to_vec())
            }
            ("kp2", CalibrationRobot::Puma600(_)) => {
                Ok(KinematicErrorParams::kp2().as_array().to_vec())
            }
            (other, CalibrationRobot::Puma600(_)) => Err(to_py_err(format!(
                "errors {other:?} is not \"kp1\", \"kp2\", \"none\" or an array of p1..p6 (m, m, m, rad, rad, rad)"
            ))),
            (other, _) => Err(to_py_err(format!(
                "errors {other:?} is not \"none\" or an array of the robot's {n} error parameters (m, rad)"
            ))),
        };
    }
    let v: Vec<f64> = errors.extract().map_err(|_| {
        to_py_err("errors must be a name (\"kp1\", \"kp2\", \"none\") or an array of error parameters (m, rad)")
    })?;
    if v.len() != n {
        return Err(to_py_err(format!(
            "errors has {} values; the robot has {n} error parameters",
            v.len()
        )));
    }
    Ok(v)
}

/// A simulated robot calibration (thesis Sec. 7.3 with the Sec. 8.1 sensor model), as
/// `ultrapose calibrate-robot simulate --json`: `plan` (a plan file's path, a dict of
/// `calibration_plan`, or None: 20 poses x 40 s) executed on `robot` (None: the PUMA 600,
/// else a URDF or robot TOML file) with the kinematic errors `errors` ("kp1", "kp2"
/// (Table 8.2, PUMA 600), "none", or an array of the robot's error parameters in m and
/// rad; default kp1 for the PUMA 600, none otherwise) from `seed`, then the error
/// parameters fitted (`fix_unidentifiable`: fix those the poses cannot identify at 0).
/// A plan file brings its sensor and its noise and atmosphere settings (`noise`,
/// `atmosphere` override them); otherwise the thesis layout about `centre_m` (m).
///
/// Returns a dict: `joints_rad` (n, joints), `position_m` (n, 3) m, `covariance_m2`
/// (n, 3, 3) m^2, `true_position_m` (n, 3) m, `rows_csv` (the ROWS.csv of
/// `solve_calibration`) and `report` (the CLI's JSON: seed, total_time_s, result,
/// true_values, errors_over_std). Runs with the GIL released.
#[pyfunction]
#[pyo3(signature = (plan = None, errors = None, *, seed = 0, robot = None, centre_m = None, noise = None, atmosphere = None, fix_unidentifiable = false))]
#[allow(clippy::too_many_arguments)]
fn simulate_calibration<'py>(
    py: Python<'py>,
    plan: Option<&Bound<'py, PyAny>>,
    errors: Option<&Bound<'py, PyAny>>,
    seed: u64,
    robot: Option<&str>,
    centre_m: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
    noise: Option<&str>,
    atmosphere: Option<&str>,
    fix_unidentifiable: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let robot = calibration_robot(robot)?;
    let true_errors = match errors {
        Some(e) => error_params(&robot, e)?,
        None => error_params(&robot, &pyo3::types::PyString::new(py, "kp1").into_any())
            .or_else(|_| Ok::<_, PyErr>(vec![0.0; robot.model().parameters().len()]))?,
    };
    let (plan, file) = plan_of(plan, &robot)?;
    let settings = file
        .as_ref()
        .map(|f| f.settings.clone())
        .unwrap_or_default();
    let noise_name = noise
        .map(str::to_string)
        .or(settings.noise.clone())
        .unwrap_or_else(|| "nc1".to_string());
    let set = noise_set(&noise_name)?;
    let handling = match atmosphere {
        Some(a) => handling(a)?,
        None => settings.atmosphere.unwrap_or_default(),
    };
    let mut layout = match &file {
        Some(f) => f.sensor.layout(set),
        None => layout(centre_m, set)?,
    };
    if noise.is_none()
        && let Some(m) = &settings.noise_model
    {
        layout.room_noise = Some(
            RoomNoise::read(m)
                .map_err(to_py_err)?
                .dwell()
                .map_err(to_py_err)?,
        );
    }
    let (json, meas) = py
        .detach(|| -> Result<_, String> {
            let plan = match plan {
                Some(p) => p,
                None => match &robot {
                    CalibrationRobot::Puma600(p) => RobotPlan::from(
                        CalibrationPlan::spread(p, &layout, 20, 40.0, &SpreadOptions::default())
                            .map_err(|e| e.to_string())?,
                    ),
                    other => {
                        RobotPlan::spread(other, &layout, 20, 40.0, &RobotSpreadOptions::default())
                            .map_err(|e| e.to_string())?
                    }
                },
            };
            let meas = simulate_poses(&robot, &true_errors, &layout, &plan, handling, seed, None)
                .map_err(|e| e.to_string())?;
            let options = CalibrationOptions {
                fix_unidentifiable,
                ..CalibrationOptions::default()
            };
            let report = fit_simulation(&robot, &true_errors, &meas, &plan, seed, &options)
                .map_err(|e| e.to_string())?;
            Ok((
                serde_json::to_string(&report).map_err(|e| e.to_string())?,
                meas,
            ))
        })
        .map_err(to_py_err)?;
    let n = meas.len();
    let k = meas.first().map_or(0, |m| m.joints.len());
    let (mut q, mut p, mut t, mut c) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for m in &meas {
        q.extend_from_slice(&m.joints);
        p.extend_from_slice(&[m.position_m.x, m.position_m.y, m.position_m.z]);
        t.extend_from_slice(&[
            m.true_position_m.x,
            m.true_position_m.y,
            m.true_position_m.z,
        ]);
        push_matrix3(&mut c, &m.covariance_m2);
    }
    let rows: Vec<Observation> = meas.iter().map(|m| m.observation()).collect();
    let out = PyDict::new(py);
    out.set_item("joints_rad", array2(py, q, n, k)?)?;
    out.set_item("position_m", array2(py, p, n, 3)?)?;
    out.set_item("covariance_m2", array3(py, c, (n, 3, 3))?)?;
    out.set_item("true_position_m", array2(py, t, n, 3)?)?;
    out.set_item("rows_csv", rows_csv(&rows, k))?;
    out.set_item("report", json_to_py(py, &json)?)?;
    Ok(out)
}

/// Kinematic parameters fitted to a file of rows (ROWS.csv: joints, positions in m,
/// covariances in m^2), as `ultrapose calibrate-robot solve --json`: `robot` "puma600" or a
/// robot file; `model` "table82" (p1..p6 of Table 8.2, PUMA 600) or "dh" (every DH
/// parameter), default by robot; `sensor_frame` also fits the sensor frame (6 parameters);
/// `fix_unidentifiable` fixes at 0 what the rows cannot identify; `scale_by_chi_square`
/// scales the covariance by the reduced chi-square.
///
/// Returns the report as a dict: rows, parameters (name, description, unit, estimate, std
/// in m or rad, estimated), chi_square, degrees_of_freedom, reduced_chi_square,
/// residual_rms_m, iterations, rank, condition_number, unidentifiable, p_value, status
/// ("ok", "inconsistent", "fixed-unidentifiable", "unchecked") and warnings. Runs with the
/// GIL released.
#[pyfunction]
#[pyo3(signature = (path, *, robot = "puma600", model = None, sensor_frame = false, fix_unidentifiable = false, scale_by_chi_square = false))]
fn solve_calibration<'py>(
    py: Python<'py>,
    path: &str,
    robot: &str,
    model: Option<&str>,
    sensor_frame: bool,
    fix_unidentifiable: bool,
    scale_by_chi_square: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let model = model
        .map(|m| m.parse::<ModelKind>())
        .transpose()
        .map_err(to_py_err)?;
    let json = py
        .detach(|| -> Result<String, String> {
            let nominal = match robot {
                "puma600" => CalibrationRobot::Puma600(Puma600::nominal()),
                file => {
                    let text = std::fs::read_to_string(file)
                        .map_err(|e| format!("reading the robot file {file}: {e}"))?;
                    CalibrationRobot::from_text(&text, file).map_err(|e| e.to_string())?
                }
            };
            let options = SolveOptions {
                model,
                sensor_frame,
                fix_unidentifiable,
                scale_by_chi_square,
            };
            let text = std::fs::read_to_string(path).map_err(|e| format!("reading {path}: {e}"))?;
            let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
            let report =
                solve_rows(text, path, &nominal, robot, &options).map_err(|e| e.to_string())?;
            serde_json::to_string(&report).map_err(|e| e.to_string())
        })
        .map_err(to_py_err)?;
    json_to_py(py, &json)
}

/// Registers `calibration_plan`, `simulate_calibration` and `solve_calibration`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(calibration_plan, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(solve_calibration, m)?)?;
    Ok(())
}
