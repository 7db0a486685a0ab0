//! The plan file of a robot calibration (`PLAN.toml`): the stand-still poses and their timing
//! ([`CalibrationPlan`] of the PUMA 600, [`RobotPlan`] of any robot, thesis Sec. 7.3), the
//! sensor the plan was designed for and the estimation settings its predicted accuracy
//! assumes. [`PlanFile::to_text`] writes it, [`parse_plan`] and [`read_plan`] (PUMA 600),
//! [`parse_robot_plan`] and [`read_robot_plan`] (any robot) read it back with every error
//! located.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use toml::Spanned;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_input::{TomlText, short_number};
use ultrapose_kinematics::Puma600;
use ultrapose_sim::SimError;
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, CalibrationRobot, RobotPlan, SensorLayout,
};
use ultrapose_turbulence::realize::NoiseSet;

use crate::calibration_error::CalibrationError;
use crate::error::{InstallationError, Result};

/// Largest |coordinate| of a point of a plan file, m (as the other commands' coordinates).
pub const MAX_COORDINATE_M: f64 = 1000.0;

/// The estimation settings a plan was made for, as its file records them (absent in plans
/// written before they were recorded).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlanSettings {
    /// The atmosphere handling (`atmosphere`).
    pub atmosphere: Option<AtmosphereHandling>,
    /// A Table 8.3 noise set's name, lower case (`noise`).
    pub noise: Option<String>,
    /// The room's noise model file, as given (`noise_model`).
    pub noise_model: Option<PathBuf>,
    /// The robot file the plan was made for, as given (`robot`; absent: the PUMA 600).
    pub robot: Option<String>,
}

/// The sensor a plan was designed for, as the plan file records it.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanSensor {
    /// The thesis layout (Sec. 8.1.1) about this centre, m (`sensor_centre_m`).
    Thesis([f64; 3]),
    /// An installation (`[sensor]`).
    Installation(InstallationSensor),
}

impl PlanSensor {
    /// The simulated sensor of the plan with the noise set `noise` (no room noise model).
    pub fn layout(&self, noise: NoiseSet) -> SensorLayout {
        match self {
            PlanSensor::Thesis(c) => SensorLayout::thesis(Point3::from(*c), noise),
            PlanSensor::Installation(s) => SensorLayout {
                microphones: s.microphones_m.iter().map(|p| Point3::from(*p)).collect(),
                references: s.references_m.iter().map(|p| Point3::from(*p)).collect(),
                atmosphere: InverseSpeedModel {
                    reference_m: Point3::from(s.atmosphere_reference_m),
                    n_r_s_per_m: s.n_r_s_per_m,
                    n_grad_s_per_m2: s.n_grad_s_per_m2,
                },
                noise_set: noise,
                room_noise: None,
            },
        }
    }
}

/// `[sensor]` of a plan file: an installation's microphones, reference senders and the
/// (7.6) atmosphere.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InstallationSensor {
    /// Microphone positions, m.
    pub microphones_m: Vec<[f64; 3]>,
    /// Reference sender positions, m (may be empty).
    pub references_m: Vec<[f64; 3]>,
    /// Inverse sound speed at the reference point, s/m.
    pub n_r_s_per_m: f64,
    /// Its vertical gradient, s/m^2.
    pub n_grad_s_per_m2: f64,
    /// The atmosphere's reference point, m.
    pub atmosphere_reference_m: [f64; 3],
}

impl InstallationSensor {
    /// The sensor of `layout`, as a plan file records it.
    pub fn of(layout: &SensorLayout) -> Self {
        let xyz = |p: &Point3<f64>| [p.x, p.y, p.z];
        Self {
            microphones_m: layout.microphones.iter().map(xyz).collect(),
            references_m: layout.references.iter().map(xyz).collect(),
            n_r_s_per_m: layout.atmosphere.n_r_s_per_m,
            n_grad_s_per_m2: layout.atmosphere.n_grad_s_per_m2,
            atmosphere_reference_m: xyz(&layout.atmosphere.reference_m),
        }
    }
}

/// The plan file: the plan and the sensor it was designed for (`sensor_centre_m` for the
/// thesis layout, or a `[sensor]` table for an installation); for a robot other than the PUMA
/// 600, its robot file (`robot`) and poses of its joint count.
#[derive(Debug, Clone, Serialize)]
pub struct PlanFile {
    /// The robot file the plan is for, as given (`None`: the PUMA 600).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
    /// The atmosphere handling the plan's predicted accuracy assumes.
    pub atmosphere: &'static str,
    /// The noise set it assumes, lower case.
    pub noise: String,
    /// The room's noise model it assumes instead (the path as given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_model: Option<String>,
    /// Centre of the thesis layout, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor_centre_m: Option<[f64; 3]>,
    /// The poses (rad; m for a prismatic joint) and their timing.
    #[serde(flatten)]
    pub plan: RobotPlan,
    /// An installation's sensor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor: Option<InstallationSensor>,
}

impl PlanFile {
    /// The file of `plan` (a PUMA 600 [`CalibrationPlan`] or a [`RobotPlan`]) for `sensor`,
    /// assuming `atmosphere` and the noise set `noise` (or the room's model `noise_model`);
    /// for the PUMA 600 (set the robot of another plan with [`PlanFile::for_robot`]).
    pub fn new(
        plan: impl Into<RobotPlan>,
        sensor: &PlanSensor,
        atmosphere: AtmosphereHandling,
        noise: &str,
        noise_model: Option<&Path>,
    ) -> Self {
        let (sensor_centre_m, sensor) = match sensor {
            PlanSensor::Thesis(c) => (Some(*c), None),
            PlanSensor::Installation(s) => (None, Some(s.clone())),
        };
        Self {
            robot: None,
            atmosphere: atmosphere.name(),
            noise: noise.to_ascii_lowercase(),
            noise_model: noise_model.map(|p| p.display().to_string()),
            sensor_centre_m,
            plan: plan.into(),
            sensor,
        }
    }

    /// This file for the robot file `robot` (as given; the plan's poses are its joints).
    #[must_use]
    pub fn for_robot(mut self, robot: impl Into<String>) -> Self {
        self.robot = Some(robot.into());
        self
    }

    /// The file's text: a header comment saying what the fields are, then the TOML.
    ///
    /// # Errors
    /// A value TOML cannot hold (a non-finite number).
    pub fn to_text(&self) -> std::result::Result<String, toml::ser::Error> {
        let body = toml::to_string(self)?;
        let poses = match &self.robot {
            None => "PUMA 600 joint angles [q1, q2, q3], rad".to_string(),
            Some(_) => format!(
                "the robot's joint values [q1, ..., q{}], rad (m for a prismatic joint)",
                self.plan.poses.first().map_or(0, Vec::len)
            ),
        };
        Ok(format!(
            "# A robot calibration plan (ultrapose's robot calibration: simulate it, or run it on \
             the robot\n\
             # and turn the recording into rows). poses: {poses},\n\
             # one stand-still each; dwell_s includes settle_s; move_s between poses; \
             sample_rate_hz: the sensor's;\n\
             # reference_rate_hz: the reference sender's pulses. atmosphere and noise: what the \
             predicted accuracy assumes.\n{body}"
        ))
    }
}

/// A plan as read: the poses and timing (a PUMA 600 [`CalibrationPlan`], or a [`RobotPlan`]
/// of any robot), the sensor and the settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOf<P = CalibrationPlan> {
    /// The poses and their timing.
    pub plan: P,
    /// The sensor it was designed for.
    pub sensor: PlanSensor,
    /// The settings its predicted accuracy assumes.
    pub settings: PlanSettings,
}

type SpannedPoints = Spanned<Vec<Spanned<[f64; 3]>>>;

/// The plan file as read: every value with its location in the text (no `flatten`, which
/// would lose the spans), for errors that name the line, column and field. `P` is a pose:
/// `[f64; 3]` for the PUMA 600, `Vec<f64>` for any robot.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[serde(bound(deserialize = "P: Deserialize<'de>"))]
struct PlanFileIn<P> {
    robot: Option<Spanned<String>>,
    atmosphere: Option<Spanned<String>>,
    noise: Option<Spanned<String>>,
    noise_model: Option<Spanned<String>>,
    sensor_centre_m: Option<Spanned<[f64; 3]>>,
    poses: Spanned<Vec<Spanned<P>>>,
    dwell_s: Spanned<f64>,
    settle_s: Spanned<f64>,
    move_s: Spanned<f64>,
    sample_rate_hz: Spanned<f64>,
    reference_rate_hz: Spanned<f64>,
    sensor: Option<Spanned<InstallationSensorIn>>,
}

/// `[sensor]` as read.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InstallationSensorIn {
    microphones_m: SpannedPoints,
    #[serde(default)]
    references_m: Option<SpannedPoints>,
    n_r_s_per_m: Spanned<f64>,
    n_grad_s_per_m2: Spanned<f64>,
    atmosphere_reference_m: Spanned<[f64; 3]>,
}

/// Reads and checks the PUMA 600 plan file at `path` (at most
/// [`MAX_FILE_BYTES`](ultrapose_input::MAX_FILE_BYTES)); see [`parse_plan`].
///
/// # Errors
/// [`InstallationError::Read`]; the errors of [`parse_plan`].
pub fn read_plan(path: &Path) -> Result<PlanOf> {
    let name = path.display().to_string();
    let text = read_plan_text(path)?;
    parse_plan(&text, &name)
}

/// Reads and checks the plan file at `path` for `robot` (at most
/// [`MAX_FILE_BYTES`](ultrapose_input::MAX_FILE_BYTES)); see [`parse_robot_plan`].
///
/// # Errors
/// [`InstallationError::Read`]; the errors of [`parse_robot_plan`].
pub fn read_robot_plan(path: &Path, robot: &CalibrationRobot) -> Result<PlanOf<RobotPlan>> {
    let name = path.display().to_string();
    let text = read_plan_text(path)?;
    parse_robot_plan(&text, &name, robot)
}

/// The text of the plan file at `path`, without a byte-order mark.
fn read_plan_text(path: &Path) -> Result<String> {
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|source| InstallationError::Read {
        path: name.clone(),
        source,
    })?;
    let text = ultrapose_input::read_text(f, &name, ultrapose_input::MAX_FILE_BYTES)
        .map_err(CalibrationError::from)?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(t) => t.to_string(),
        None => text,
    })
}

/// Parses and checks a PUMA 600 plan file: the plan's own checks, its poses against the PUMA
/// 600's joint limits and the sensor's range; every error names `source`, line, column,
/// field and the accepted range. A plan for another robot (a `robot` key) is refused.
///
/// # Errors
/// [`CalibrationError::PlanFile`] (located), [`CalibrationError::InvalidPlan`].
pub fn parse_plan(text: &str, source: &str) -> Result<PlanOf> {
    parse(text, source).map_err(InstallationError::from)
}

/// Parses and checks a plan file for `robot`: as [`parse_plan`] for the PUMA 600; for another
/// robot, poses of its joint count (rad; m for a prismatic joint) within its joint limits
/// whose tool points are within the sensor's range ([`RobotPlan::check_poses`]). Every error
/// names `source`, line, column and field. The file's `robot` (its
/// [`PlanSettings::robot`]) is not compared with `robot`: the caller knows the names.
///
/// # Errors
/// [`CalibrationError::PlanFile`] (located), [`CalibrationError::InvalidPlan`].
pub fn parse_robot_plan(
    text: &str,
    source: &str,
    robot: &CalibrationRobot,
) -> Result<PlanOf<RobotPlan>> {
    if let CalibrationRobot::Puma600(_) = robot {
        let p = parse_plan(text, source)?;
        return Ok(PlanOf {
            plan: RobotPlan::from(p.plan),
            sensor: p.sensor,
            settings: p.settings,
        });
    }
    parse_any(text, source, robot).map_err(InstallationError::from)
}

type Located = std::result::Result<PlanOf, CalibrationError>;

/// A located error of the plan file `toml_text`.
fn at(
    toml_text: &TomlText<'_>,
    span: std::ops::Range<usize>,
    field: &str,
    message: &str,
) -> CalibrationError {
    CalibrationError::PlanFile(toml_text.error(Some(span), field, message))
}

/// Only the `robot` key of a plan file.
#[derive(Deserialize)]
struct RobotKey {
    robot: Option<Spanned<String>>,
}

fn parse(text: &str, source: &str) -> Located {
    let toml_text = TomlText::new(text, source);
    // A plan for another robot: its poses are not the PUMA's three joints.
    if let Ok(RobotKey { robot: Some(r) }) = toml::from_str::<RobotKey>(text) {
        return Err(at(
            &toml_text,
            r.span(),
            "robot",
            &format!(
                "the plan is for the robot {:?} (its poses are that robot's joints), not the \
                 PUMA 600; use the plan with that robot",
                r.get_ref()
            ),
        ));
    }
    let (file, settings, sensor) = parse_file::<[f64; 3]>(&toml_text)?;
    let plan = CalibrationPlan {
        poses: file.poses.get_ref().iter().map(|p| *p.get_ref()).collect(),
        dwell_s: *file.dwell_s.get_ref(),
        settle_s: *file.settle_s.get_ref(),
        move_s: *file.move_s.get_ref(),
        sample_rate_hz: *file.sample_rate_hz.get_ref(),
        reference_rate_hz: *file.reference_rate_hz.get_ref(),
    };
    // The plan's own checks, and the poses against the PUMA's limits and the sensor's range;
    // the field each error names locates it.
    let layout = sensor.layout(NoiseSet::NC1);
    let checked = plan
        .validate()
        .and_then(|()| plan.check_poses(&Puma600::nominal(), &layout));
    if let Err(e) = checked {
        return Err(locate(&toml_text, &file, source, e));
    }
    Ok(PlanOf {
        plan,
        sensor,
        settings,
    })
}

fn parse_any(
    text: &str,
    source: &str,
    robot: &CalibrationRobot,
) -> std::result::Result<PlanOf<RobotPlan>, CalibrationError> {
    let toml_text = TomlText::new(text, source);
    let (file, settings, sensor) = parse_file::<Vec<f64>>(&toml_text)?;
    let plan = RobotPlan {
        poses: file
            .poses
            .get_ref()
            .iter()
            .map(|p| p.get_ref().clone())
            .collect(),
        dwell_s: *file.dwell_s.get_ref(),
        settle_s: *file.settle_s.get_ref(),
        move_s: *file.move_s.get_ref(),
        sample_rate_hz: *file.sample_rate_hz.get_ref(),
        reference_rate_hz: *file.reference_rate_hz.get_ref(),
    };
    let layout = sensor.layout(NoiseSet::NC1);
    let checked = plan
        .validate()
        .and_then(|()| plan.check_poses(robot, &layout));
    if let Err(e) = checked {
        return Err(locate(&toml_text, &file, source, e));
    }
    Ok(PlanOf {
        plan,
        sensor,
        settings,
    })
}

/// The plan's check error `e` at the value of `file` its field names.
fn locate<P>(
    toml_text: &TomlText<'_>,
    file: &PlanFileIn<P>,
    source: &str,
    e: SimError,
) -> CalibrationError {
    let SimError::InvalidCalibrationPlan { field, message } = &e else {
        return CalibrationError::InvalidPlan {
            source_name: source.to_string(),
            error: Box::new(e),
        };
    };
    let pose = field
        .strip_prefix("poses[")
        .and_then(|r| r.strip_suffix(']'))
        .and_then(|k| k.parse::<usize>().ok())
        .and_then(|k| file.poses.get_ref().get(k));
    let span = match field.as_str() {
        _ if pose.is_some() => pose.map(Spanned::span).unwrap_or_default(),
        "dwell_s" => file.dwell_s.span(),
        "settle_s" => file.settle_s.span(),
        "move_s" => file.move_s.span(),
        "reference_rate_hz" => file.reference_rate_hz.span(),
        f if f.starts_with("sample_rate_hz") => file.sample_rate_hz.span(),
        _ => file.poses.span(),
    };
    at(toml_text, span, field, message)
}

/// The plan file's values with their locations, its settings and its sensor (checked).
fn parse_file<P: DeserializeOwned>(
    toml_text: &TomlText<'_>,
) -> std::result::Result<(PlanFileIn<P>, PlanSettings, PlanSensor), CalibrationError> {
    let at = |span: std::ops::Range<usize>, field: &str, message: &str| {
        at(toml_text, span, field, message)
    };
    let file: PlanFileIn<P> = toml_text.parse().map_err(|mut e| {
        e.message.push_str(" (invalid plan file)");
        CalibrationError::PlanFile(e)
    })?;
    let atmosphere = match &file.atmosphere {
        None => None,
        Some(a) => Some(
            a.get_ref()
                .parse::<AtmosphereHandling>()
                .map_err(|m| at(a.span(), "atmosphere", &m.to_string()))?,
        ),
    };
    let noise = match &file.noise {
        None => None,
        Some(n) => {
            NoiseSet::by_name(n.get_ref()).ok_or_else(|| {
                at(
                    n.span(),
                    "noise",
                    &format!("{:?} is not a noise set (accepted: nc1, nc2)", n.get_ref()),
                )
            })?;
            Some(n.get_ref().to_ascii_lowercase())
        }
    };
    let noise_model = file
        .noise_model
        .as_ref()
        .map(|p| PathBuf::from(p.get_ref()));
    let settings = PlanSettings {
        atmosphere,
        noise,
        noise_model,
        robot: file.robot.as_ref().map(|r| r.get_ref().clone()),
    };
    let point = |p: &Spanned<[f64; 3]>,
                 field: &str|
     -> std::result::Result<[f64; 3], CalibrationError> {
        let c = *p.get_ref();
        match c
            .iter()
            .find(|v| !(v.is_finite() && v.abs() <= MAX_COORDINATE_M))
        {
            Some(bad) => Err(at(
                p.span(),
                field,
                &format!(
                    "{} is outside the accepted range [-{MAX_COORDINATE_M}, {MAX_COORDINATE_M}] m",
                    short_number(*bad)
                ),
            )),
            None => Ok(c),
        }
    };
    let sensor = match (&file.sensor_centre_m, &file.sensor) {
        (Some(c), None) => PlanSensor::Thesis(point(c, "sensor_centre_m")?),
        (None, Some(s)) => {
            let s = s.get_ref();
            let points = |list: &SpannedPoints,
                          field: &str|
             -> std::result::Result<Vec<[f64; 3]>, CalibrationError> {
                list.get_ref()
                    .iter()
                    .enumerate()
                    .map(|(i, p)| point(p, &format!("sensor.{field}[{i}]")))
                    .collect()
            };
            let microphones_m = points(&s.microphones_m, "microphones_m")?;
            if microphones_m.len() < 3 {
                return Err(at(
                    s.microphones_m.span(),
                    "sensor.microphones_m",
                    &format!("{} microphones; accepted: at least 3", microphones_m.len()),
                ));
            }
            let references_m = match &s.references_m {
                Some(r) => points(r, "references_m")?,
                None => Vec::new(),
            };
            let n_r = *s.n_r_s_per_m.get_ref();
            if !(n_r.is_finite() && n_r > 0.0 && n_r < 1.0) {
                return Err(at(
                    s.n_r_s_per_m.span(),
                    "sensor.n_r_s_per_m",
                    &format!(
                        "{} is outside the accepted range (0, 1) s/m",
                        short_number(n_r)
                    ),
                ));
            }
            let n_grad = *s.n_grad_s_per_m2.get_ref();
            if !(n_grad.is_finite() && n_grad.abs() < 1e-3) {
                return Err(at(
                    s.n_grad_s_per_m2.span(),
                    "sensor.n_grad_s_per_m2",
                    &format!(
                        "{} is outside the accepted range (-1e-3, 1e-3) s/m^2",
                        short_number(n_grad)
                    ),
                ));
            }
            PlanSensor::Installation(InstallationSensor {
                microphones_m,
                references_m,
                n_r_s_per_m: n_r,
                n_grad_s_per_m2: n_grad,
                atmosphere_reference_m: point(
                    &s.atmosphere_reference_m,
                    "sensor.atmosphere_reference_m",
                )?,
            })
        }
        (Some(c), Some(_)) => {
            return Err(at(
                c.span(),
                "sensor_centre_m",
                "a plan names its sensor once: sensor_centre_m (the thesis layout) or a \
                 [sensor] table (an installation), not both",
            ));
        }
        (None, None) => {
            return Err(at(
                0..0,
                "sensor_centre_m",
                "missing; accepted: sensor_centre_m = [x, y, z] (the thesis layout) or a \
                 [sensor] table (an installation's microphones)",
            ));
        }
    };
    Ok((file, settings, sensor))
}

/// The reference modes need a reference sender: `has_references` says whether the sensor
/// (`whose`, e.g. "this run") has one; `remedy` says what gives one.
///
/// # Errors
/// [`CalibrationError::NeedsReference`].
pub fn check_reference_mode(
    has_references: bool,
    atmosphere: AtmosphereHandling,
    whose: &str,
    remedy: &str,
) -> Result<()> {
    let name = match atmosphere {
        AtmosphereHandling::Known => return Ok(()),
        AtmosphereHandling::ReferenceKriging => {
            "AtmosphereHandling::ReferenceKriging (the default)"
        }
        AtmosphereHandling::ReferenceInverseSpeed => "AtmosphereHandling::ReferenceInverseSpeed",
    };
    if !has_references {
        return Err(CalibrationError::NeedsReference {
            name,
            whose: whose.to_string(),
            remedy: remedy.to_string(),
        }
        .into());
    }
    Ok(())
}
