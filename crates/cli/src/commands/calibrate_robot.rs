//! `ultrapose calibrate-robot`: kinematic calibration of a robot with the ultrasound sensor
//! (thesis Ch. 1, Sec. 7.3): design a plan of stand-still poses, simulate it, or solve for
//! the kinematic parameters from a CSV of (joints, measured position, covariance) rows.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::{Matrix3, Point3};
use serde::{Deserialize, Serialize};
use toml::Spanned;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD};
use ultrapose_acoustics::multilateration::TofModel;
use ultrapose_kinematics::calibration::{
    CalibrationModel, CalibrationOptions, CalibrationResult, DhCalibrationModel, Observation,
    ParameterKind, PumaCalibrationModel, SensorFrameModel, calibrate,
};
use ultrapose_kinematics::{
    JointKind, KinematicErrorParams, KinematicsError, Puma600, Robot, RobotDescription,
};
use ultrapose_sim::SimError;
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, PlanRecording, PoseMeasurement, SensorLayout,
    SpreadOptions, calibrate_puma, cheapest_design, design_study, predicted_parameter_std,
    simulate_plan_recorded,
};
use ultrapose_turbulence::realize::NoiseSet;

use crate::output::{parse_vector, print_json};
use crate::output_file::{
    MAX_DATA_FILE_BYTES, OutputDir, check_not_an_input, read_text_file, write_atomically,
};
use ultrapose_input::MAX_FILE_BYTES;

/// Arguments of `ultrapose calibrate-robot`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    ultrapose calibrate-robot plan --poses 20 --dwell-s 40 --out plan.toml\n  \
    ultrapose calibrate-robot plan --design --target-std-length-mm 0.05 --target-std-angle-deg 0.005\n  \
    ultrapose calibrate-robot simulate --plan plan.toml --errors kp1 --seed 3 --out rows.csv --json\n  \
    ultrapose calibrate-robot plan --mics docs/examples/user-mics.toml --reference docs/examples/user-ref.toml --out plan.toml\n  \
    ultrapose calibrate-robot rows --mics mics.toml --reference ref.toml --input run.csv --joints joints.csv --out rows.csv\n  \
    ultrapose calibrate-robot solve --input rows.csv --json\n  \
    ultrapose calibrate-robot solve --input rows.csv --model dh --fix-unidentifiable\n  \
    ultrapose calibrate-robot solve --robot docs/examples/robot-dh-4link.toml --input dh-rows.csv\n\n\
    ROWS.csv: header q1_rad,...,qN_rad (or q1_deg,...; q<j>_m, metres, for a prismatic joint j:\n\
    the only unit it accepts, as _rad/_deg are refused for it and _m for a revolute joint),\n\
    x_m,y_m,z_m and the covariance as\n\
    cov_xx_m2,cov_xy_m2,cov_xz_m2,cov_yy_m2,cov_yz_m2,cov_zz_m2 or sigma_x_m,sigma_y_m,sigma_z_m\n\
    or sigma_m; '#' lines are comments. One row per stand-still pose. Positions farther than\n\
    2 m from the base (PUMA 600; a DH robot: max(1.5 x the sum of its |a| + |d| + 0.5 m, 2 m);\n\
    +10 m with --sensor-frame)\n\
    are refused (millimetres?), as are angles beyond +-360 deg (_deg) or +-2 pi (_rad) and\n\
    prismatic joint values beyond that distance (_m); a _deg\n\
    column whose values all lie within +-2 pi is warned about (radians?). A solution whose\n\
    chi-square is implausible (p-value < 1e-6) is reported: status inconsistent. With 0 degrees\n\
    of freedom (3 x rows = estimated parameters) the fit is exact and unchecked: reduced\n\
    chi-square and p-value are n/a (JSON null), --scale-by-chi-square cannot apply, status\n\
    unchecked.")]
pub struct CalibrateRobotArgs {
    #[command(subcommand)]
    command: CalibrateRobotCommand,
}

#[derive(Debug, Subcommand)]
enum CalibrateRobotCommand {
    /// Spread stand-still poses over the sensor's volume (PUMA 600), or tabulate the
    /// accuracy / time trade-off (--design).
    #[command(after_help = "Examples:\n  \
        ultrapose calibrate-robot plan --poses 20 --dwell-s 40 --out plan.toml\n  \
        ultrapose calibrate-robot plan --design --target-std-length-mm 0.05 --target-std-angle-deg 0.005\n  \
        ultrapose calibrate-robot plan --mics docs/examples/user-mics.toml --reference docs/examples/user-ref.toml --out plan.toml")]
    Plan(PlanArgs),
    /// Execute a plan on a simulated robot with the full sensor model and fit p1..p6.
    #[command(after_help = "Examples:\n  \
        ultrapose calibrate-robot simulate --plan plan.toml --errors kp1 --seed 3 --out rows.csv\n  \
        ultrapose calibrate-robot simulate --plan plan.toml --errors 0.1,0,0,0,0.01,0 --json\n  \
        ultrapose calibrate-robot simulate --plan plan.toml --errors kp1 --out rows.csv --record robot-rec")]
    Simulate(SimulateArgs),
    /// Estimate kinematic parameters from a CSV of measured rows.
    #[command(after_help = "Examples:\n  \
        ultrapose calibrate-robot solve --input rows.csv --json\n  \
        ultrapose calibrate-robot solve --input rows.csv --model dh --fix-unidentifiable\n  \
        ultrapose calibrate-robot solve --robot docs/examples/robot-dh-4link.toml --input dh-rows.csv\n\n\
        ROWS.csv: see `ultrapose calibrate-robot --help`.")]
    Solve(SolveArgs),
    /// Turn a recorded calibration run (readings and joint log) into the rows of `solve`:
    /// find the stand-stills, average each microphone's TOFs, fix the positions.
    Rows(crate::commands::calibrate_robot_rows::RowsArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Atmosphere {
    /// MICS.toml's atmosphere corrected per stand-still by the reference sender (its offset
    /// in n_r and n_grad estimated, the rest of the reference residuals predicting the moving
    /// sender's turbulence: universal kriging).
    Kriging,
    /// n_r (and n_grad when the microphones are at different heights) estimated per
    /// stand-still from the reference sender (follows sound-speed drift).
    InverseSpeed,
    /// Calibrated atmosphere, no reference sender.
    Known,
}

impl From<Atmosphere> for AtmosphereHandling {
    fn from(a: Atmosphere) -> Self {
        match a {
            Atmosphere::Kriging => AtmosphereHandling::ReferenceKriging,
            Atmosphere::InverseSpeed => AtmosphereHandling::ReferenceInverseSpeed,
            Atmosphere::Known => AtmosphereHandling::Known,
        }
    }
}

#[derive(Debug, Args)]
struct SensorArgs {
    /// Without --mics: centre of the thesis sensor layout (its reference sender; microphones
    /// 1 m along +x, +y, +z), m, default 0.5,0.149,0. With --mics: the middle of the box the
    /// poses are spread in (+-0.3 m), default the first reference sender of --reference.
    #[arg(long = "centre-m", alias = "centre", allow_hyphen_values = true)]
    centre: Option<String>,
    /// Your installation's microphones and atmosphere (MICS.toml, as for locate and track)
    /// instead of the thesis layout. Its hardware delay does not enter (the simulation is in
    /// the model's terms); its TOF noise is that of --noise.
    #[arg(long, value_name = "MICS.toml")]
    mics: Option<PathBuf>,
    /// Its reference senders (REF.toml, as for track): their positions, and period_s as the
    /// reference pulse period of the plan. Needed by --atmosphere kriging and inverse-speed.
    #[arg(long, value_name = "REF.toml", requires = "mics")]
    reference: Option<PathBuf>,
    /// Noise set of Table 8.3: nc1 or nc2 [default: the plan's (simulate --plan), else nc1].
    #[arg(long)]
    noise: Option<String>,
    /// Your room's noise model (NOISE.toml from `noise fit --out`) instead of a Table 8.3 set:
    /// its turbulence strength, kernel, time model and white parts in the simulation and the
    /// predicted accuracy [default: the plan's (simulate --plan)].
    #[arg(long, value_name = "NOISE.toml", conflicts_with = "noise")]
    noise_model: Option<PathBuf>,
    /// How the reference sender is used [default: the plan's (simulate --plan), else kriging].
    #[arg(long, value_enum)]
    atmosphere: Option<Atmosphere>,
}

impl Atmosphere {
    /// The command-line (and plan file) name.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Kriging => "kriging",
            Self::InverseSpeed => "inverse-speed",
            Self::Known => "known",
        }
    }

    fn by_name(name: &str) -> Option<Self> {
        [Self::Kriging, Self::InverseSpeed, Self::Known]
            .into_iter()
            .find(|a| a.name() == name)
    }
}

/// The estimation settings a plan was made for, as its file records them (absent in plans
/// written before they were recorded).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct PlanSettings {
    /// `--atmosphere` of `plan`.
    pub(crate) atmosphere: Option<Atmosphere>,
    /// `--noise` of `plan` (a Table 8.3 set's name).
    pub(crate) noise: Option<String>,
    /// `--noise-model` of `plan` (the path as given).
    pub(crate) noise_model: Option<PathBuf>,
}

/// Default half-width of the pose box, m ([`SpreadOptions`]'s).
const DEFAULT_HALF_EXTENT_M: f64 = 0.3;

/// The thesis layout's default centre (the TC1 circle centre), m.
const DEFAULT_CENTRE_M: [f64; 3] = [0.5, 0.149, 0.0];

/// The sensor of the options: the layout, the sensor as a plan file records it, the middle of
/// the pose box, and the reference pulse rate (REF.toml's 1 / period_s).
struct Sensor {
    layout: SensorLayout,
    recorded: PlanSensor,
    box_centre: Point3<f64>,
    reference_rate_hz: Option<f64>,
}

impl SensorArgs {
    fn noise_name(&self) -> &str {
        self.noise.as_deref().unwrap_or("nc1")
    }

    fn noise_set(&self) -> Result<NoiseSet> {
        let name = self.noise_name();
        NoiseSet::by_name(name)
            .with_context(|| format!("--noise {name:?} is not a noise set (accepted: nc1, nc2)"))
    }

    fn atmosphere(&self) -> Atmosphere {
        self.atmosphere.unwrap_or(Atmosphere::Kriging)
    }

    /// These options with `plan`'s settings where none are given; a warning on standard
    /// error for each given one that differs from the plan's.
    fn with_plan_settings(&self, plan: &PlanSettings, plan_path: &Path) -> Self {
        let p = plan_path.display();
        if let (Some(given), Some(planned)) = (self.atmosphere, plan.atmosphere)
            && given != planned
        {
            errln!(
                "warning: {p} was planned for --atmosphere {}; simulating with --atmosphere {} \
                 (the predicted sd of the plan does not apply)",
                planned.name(),
                given.name()
            );
        }
        let planned_noise = match (&plan.noise_model, &plan.noise) {
            (Some(m), _) => format!("--noise-model {}", m.display()),
            (None, Some(n)) => format!("--noise {n}"),
            (None, None) => "--noise nc1".to_string(),
        };
        let given_noise = match (&self.noise_model, &self.noise) {
            (Some(m), _) => Some(format!("--noise-model {}", m.display())),
            (None, Some(n)) => Some(format!("--noise {}", n.to_ascii_lowercase())),
            (None, None) => None,
        };
        if let Some(given) = &given_noise
            && *given != planned_noise
        {
            errln!("warning: {p} was planned for {planned_noise}; simulating with {given}");
        }
        let (noise, noise_model) = if given_noise.is_some() {
            (self.noise.clone(), self.noise_model.clone())
        } else {
            (plan.noise.clone(), plan.noise_model.clone())
        };
        Self {
            centre: self.centre.clone(),
            mics: self.mics.clone(),
            reference: self.reference.clone(),
            noise,
            noise_model,
            atmosphere: self.atmosphere.or(plan.atmosphere),
        }
    }

    /// `layout` with the room's noise model of `--noise-model`, if given.
    fn with_noise_model(&self, mut layout: SensorLayout) -> Result<SensorLayout> {
        if let Some(path) = &self.noise_model {
            layout.room_noise = Some(crate::commands::noise::read_noise_model(path)?.dwell()?);
        }
        Ok(layout)
    }

    fn centre(&self) -> Result<Option<Point3<f64>>> {
        let Some(text) = &self.centre else {
            return Ok(None);
        };
        // Within +-50 m, as every position (a larger one is refused as millimetres).
        Ok(Some(super::locate::parse_position(text, "--centre-m")?))
    }

    fn sensor(&self) -> Result<Sensor> {
        let noise = self.noise_set()?;
        let centre = self.centre()?;
        let Some(mics_path) = &self.mics else {
            let c = centre.unwrap_or(Point3::from(DEFAULT_CENTRE_M));
            return Ok(Sensor {
                layout: self.with_noise_model(SensorLayout::thesis(c, noise))?,
                recorded: PlanSensor::Thesis([c.x, c.y, c.z]),
                box_centre: c,
                reference_rate_hz: None,
            });
        };
        check_reference_mode(
            self.reference.is_some(),
            self.atmosphere(),
            "the sensor of --mics",
            "give its reference senders with --reference REF.toml",
        )?;
        let mics = crate::commands::locate::read_mics(mics_path)?;
        let refs = self
            .reference
            .as_deref()
            .map(crate::commands::track::read_references)
            .transpose()?;
        let first_reference = refs.as_ref().and_then(|r| r.positions.first().copied());
        let box_centre = match (centre, first_reference.as_ref()) {
            (Some(c), _) => c,
            (None, Some(r)) => *r,
            (None, None) => bail!(
                "--mics without --reference: give --centre-m X,Y,Z, the middle of the volume \
                 (m) to spread the poses in"
            ),
        };
        let layout =
            self.with_noise_model(installation_layout(&mics, refs.as_ref(), noise, box_centre))?;
        let recorded = PlanSensor::Installation(InstallationSensor::of(&layout));
        Ok(Sensor {
            layout,
            recorded,
            box_centre,
            reference_rate_hz: refs.map(|r| 1.0 / r.period_s),
        })
    }
}

/// The sensor of an installation's MICS.toml and REF.toml: `fallback_point` is the reference
/// point of a homogeneous atmosphere without a reference sender (it does not matter there).
pub(crate) fn installation_layout(
    mics: &ultrapose_ingest::setup::Mics,
    refs: Option<&ultrapose_ingest::setup::References>,
    noise: NoiseSet,
    fallback_point: Point3<f64>,
) -> SensorLayout {
    let references: Vec<Point3<f64>> = refs.map(|r| r.positions.clone()).unwrap_or_default();
    let atmosphere = match mics.model {
        TofModel::InverseSpeed { model, .. } => model,
        // A homogeneous atmosphere: no gradient, so the reference point does not matter.
        TofModel::ConstantSpeed {
            sound_speed_m_per_s,
            ..
        } => InverseSpeedModel {
            reference_m: references.first().copied().unwrap_or(fallback_point),
            n_r_s_per_m: 1.0 / sound_speed_m_per_s,
            n_grad_s_per_m2: 0.0,
        },
    };
    SensorLayout {
        microphones: mics.positions_m.clone(),
        references,
        atmosphere,
        noise_set: noise,
        room_noise: None,
    }
}

/// The reference modes need a reference sender: say what gives one.
pub(crate) fn check_reference_mode(
    has_references: bool,
    atmosphere: Atmosphere,
    whose: &str,
    remedy: &str,
) -> Result<()> {
    let name = match atmosphere {
        Atmosphere::Known => return Ok(()),
        Atmosphere::Kriging => "kriging (the default)",
        Atmosphere::InverseSpeed => "inverse-speed",
    };
    if !has_references {
        bail!(
            "--atmosphere {name} needs a reference sender and {whose} has none: {remedy}, or \
             --atmosphere known (a calibrated atmosphere, no reference sender)"
        );
    }
    Ok(())
}

/// The sensor a plan was designed for, as the plan file records it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PlanSensor {
    /// The thesis layout about this centre, m (`sensor_centre_m`).
    Thesis([f64; 3]),
    /// An installation (`[sensor]`, from --mics and --reference).
    Installation(InstallationSensor),
}

impl PlanSensor {
    fn layout(&self, noise: NoiseSet) -> SensorLayout {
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
pub(crate) struct InstallationSensor {
    /// Microphone positions, m.
    microphones_m: Vec<[f64; 3]>,
    /// Reference sender positions, m (may be empty).
    references_m: Vec<[f64; 3]>,
    /// Inverse sound speed at the reference point, s/m.
    n_r_s_per_m: f64,
    /// Its vertical gradient, s/m^2.
    n_grad_s_per_m2: f64,
    /// The atmosphere's reference point, m.
    atmosphere_reference_m: [f64; 3],
}

impl InstallationSensor {
    fn of(layout: &SensorLayout) -> Self {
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

#[derive(Debug, Args)]
struct PlanArgs {
    /// Number of poses (1..=1000).
    #[arg(long, default_value_t = 20)]
    poses: usize,
    /// Stand-still time per pose, 0.1..=3600 s (includes --settle-s).
    #[arg(long = "dwell-s", alias = "dwell", default_value_t = 40.0)]
    dwell: f64,
    /// Time discarded at the start of each stand-still, s, in [0, --dwell-s) (with --design: in
    /// [0, 5) s, below the shortest tabulated stand-still).
    #[arg(long = "settle-s", alias = "settle", default_value_t = 2.0)]
    settle: f64,
    /// Time to move between poses, 0..=3600 s.
    #[arg(long = "move-s", alias = "move", default_value_t = 5.0)]
    move_s: f64,
    /// Half-width of the box (about --centre-m) the wrist positions are spread in, 0.01..=2 m.
    #[arg(long = "half-extent-m", alias = "half-extent", default_value_t = DEFAULT_HALF_EXTENT_M)]
    half_extent: f64,
    #[command(flatten)]
    sensor: SensorArgs,
    /// Tabulate predicted accuracy over 8-40 poses x 5-160 s instead of writing one plan (with
    /// --settle-s, --move-s and the sensor options; --poses, --dwell-s and --out do not apply).
    #[arg(long, conflicts_with_all = ["poses", "dwell", "out"])]
    design: bool,
    /// With --design: the largest acceptable sd of p1..p3, mm.
    #[arg(long, default_value_t = 0.067)]
    target_std_length_mm: f64,
    /// With --design: the largest acceptable sd of p4..p6, deg.
    #[arg(long, default_value_t = 0.0067)]
    target_std_angle_deg: f64,
    /// Write the plan (TOML) here, atomically.
    #[arg(long, value_name = "PLAN.toml")]
    out: Option<PathBuf>,
    /// JSON output.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
struct SimulateArgs {
    /// The plan (from `plan --out`); without it, a spread plan with the defaults of `plan`.
    /// The plan file holds its sensor, so --centre-m, --mics and --reference do not apply.
    #[arg(long, value_name = "PLAN.toml", conflicts_with_all = ["centre", "mics", "reference"])]
    plan: Option<PathBuf>,
    /// Kinematic errors of the simulated robot: kp1, kp2 (Table 8.2), none, or six numbers
    /// p1..p6 in mm, mm, mm, deg, deg, deg.
    #[arg(long, default_value = "kp1", allow_hyphen_values = true)]
    errors: String,
    /// Seed of all random streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    sensor: SensorArgs,
    /// Write the measured rows (CSV for `solve`) here, atomically.
    #[arg(long, value_name = "ROWS.csv")]
    out: Option<PathBuf>,
    /// Also write the run as a real one would be recorded, for `calibrate-robot rows`: DIR/
    /// run.csv (every reading, TOF CSV), joints.csv (the joint log, moves included), mics.toml,
    /// ref.toml, plan.toml, truth.csv (the true position of each pose) and README.md (the
    /// commands).
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// JSON output.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModelKind {
    /// p1..p6 of thesis Table 8.2 (PUMA 600 only).
    Table82,
    /// Additive errors of all DH parameters (alpha, a, d, theta) of every link.
    Dh,
}

#[derive(Debug, Args)]
struct SolveArgs {
    /// Measured rows (CSV, see the examples).
    #[arg(long = "input", alias = "data", value_name = "ROWS.csv")]
    data: PathBuf,
    /// `puma600` or a robot TOML file (its nominal model is calibrated; e.g.
    /// docs/examples/robot-dh-4link.toml, whose joint 3 is prismatic: column q3_m).
    #[arg(long, default_value = "puma600")]
    robot: String,
    /// Parameter set (default: table82 for puma600, dh for a robot file).
    #[arg(long, value_enum)]
    model: Option<ModelKind>,
    /// Also estimate the sensor frame relative to the robot base (6 parameters).
    #[arg(long)]
    sensor_frame: bool,
    /// Fix parameters the data cannot identify (at 0) instead of failing. The fixed
    /// parameters' true values are then absorbed by the free ones they are confounded with:
    /// those estimates are biased (their sd does not include it) and the status is
    /// `fixed-unidentifiable`, with a warning naming them.
    #[arg(long)]
    fix_unidentifiable: bool,
    /// Scale the covariance by the reduced chi-square (row covariances known only up to a factor).
    #[arg(long)]
    scale_by_chi_square: bool,
    /// JSON output.
    #[arg(long)]
    json: bool,
}

/// The plan file: the plan and the sensor it was designed for (`sensor_centre_m` for the
/// thesis layout, or a `[sensor]` table for an installation).
#[derive(Debug, Serialize)]
struct PlanFile {
    /// The atmosphere handling the plan's predicted accuracy assumes (`--atmosphere`).
    atmosphere: &'static str,
    /// The noise set it assumes (`--noise`).
    noise: String,
    /// The room's noise model it assumes instead (`--noise-model`, the path as given).
    #[serde(skip_serializing_if = "Option::is_none")]
    noise_model: Option<String>,
    /// Centre of the thesis layout, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    sensor_centre_m: Option<[f64; 3]>,
    #[serde(flatten)]
    plan: CalibrationPlan,
    /// An installation's sensor.
    #[serde(skip_serializing_if = "Option::is_none")]
    sensor: Option<InstallationSensor>,
}

impl PlanFile {
    /// The file's text: a header comment saying what the fields are, then the TOML.
    fn to_text(&self) -> Result<String> {
        let body = toml::to_string(self).context("serializing the plan")?;
        Ok(format!(
            "# A robot calibration plan (ultrapose calibrate-robot plan; run it with \
             `calibrate-robot simulate --plan`,\n\
             # or on the robot, then `calibrate-robot rows --plan`). poses: PUMA 600 joint angles \
             [q1, q2, q3], rad,\n\
             # one stand-still each; dwell_s includes settle_s; move_s between poses; \
             sample_rate_hz: the sensor's;\n\
             # reference_rate_hz: the reference sender's pulses. atmosphere and noise: what the \
             predicted accuracy assumes.\n{body}"
        ))
    }

    fn new(plan: CalibrationPlan, sensor: &PlanSensor, settings: &SensorArgs) -> Self {
        let (sensor_centre_m, sensor) = match sensor {
            PlanSensor::Thesis(c) => (Some(*c), None),
            PlanSensor::Installation(s) => (None, Some(s.clone())),
        };
        Self {
            atmosphere: settings.atmosphere().name(),
            noise: settings.noise_name().to_ascii_lowercase(),
            noise_model: settings
                .noise_model
                .as_ref()
                .map(|p| p.display().to_string()),
            sensor_centre_m,
            plan,
            sensor,
        }
    }
}

type SpannedPoints = Spanned<Vec<Spanned<[f64; 3]>>>;

/// The plan file as read: every value with its location in the text (no `flatten`, which
/// would lose the spans), for errors that name the line, column and field.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFileIn {
    atmosphere: Option<Spanned<String>>,
    noise: Option<Spanned<String>>,
    noise_model: Option<Spanned<String>>,
    sensor_centre_m: Option<Spanned<[f64; 3]>>,
    poses: SpannedPoints,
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

/// Largest |coordinate| of the sensor centre, m (as the other commands' coordinates).
const MAX_COORDINATE_M: f64 = 1000.0;

/// Parses and checks a plan file; every error names `source`, line, column, field and the
/// accepted range.
fn parse_plan(text: &str, source: &str) -> Result<(CalibrationPlan, PlanSensor, PlanSettings)> {
    let toml_text = ultrapose_input::TomlText::new(text, source);
    let at = |span: std::ops::Range<usize>, field: &str, message: &str| {
        anyhow::Error::new(toml_text.error(Some(span), field, message))
    };
    let file: PlanFileIn = toml_text.parse().map_err(|mut e| {
        e.message.push_str(" (invalid plan file)");
        anyhow::Error::new(e)
    })?;
    let atmosphere = match &file.atmosphere {
        None => None,
        Some(a) => Some(Atmosphere::by_name(a.get_ref()).ok_or_else(|| {
            at(
                a.span(),
                "atmosphere",
                &format!(
                    "{:?} is not an atmosphere handling (accepted: kriging, inverse-speed, known)",
                    a.get_ref()
                ),
            )
        })?),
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
    };
    let point = |p: &Spanned<[f64; 3]>, field: &str| -> Result<[f64; 3]> {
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
            let points = |list: &SpannedPoints, field: &str| -> Result<Vec<[f64; 3]>> {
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
                 [sensor] table (an installation, from plan --mics)",
            ));
        }
    };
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
        let SimError::InvalidCalibrationPlan { field, message } = &e else {
            return Err(e).with_context(|| format!("{source}: invalid plan"));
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
        return Err(at(span, field, message));
    }
    Ok((plan, sensor, settings))
}

/// Runs the subcommand.
pub fn run(args: CalibrateRobotArgs) -> Result<()> {
    match args.command {
        CalibrateRobotCommand::Plan(a) => plan(a),
        CalibrateRobotCommand::Simulate(a) => simulate(a),
        CalibrateRobotCommand::Solve(a) => solve(a),
        CalibrateRobotCommand::Rows(a) => crate::commands::calibrate_robot_rows::run(a),
    }
}

/// A value for a message: plain decimals, scientific notation beyond 1e6.
fn short_number(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e6 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn check_range(name: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<()> {
    if !(v.is_finite() && v >= lo && v <= hi) {
        bail!(
            "{name} = {} is outside the accepted range [{lo}, {hi}] {unit}",
            short_number(v)
        );
    }
    Ok(())
}

fn spread_plan(a: &PlanArgs, sensor: &Sensor) -> Result<CalibrationPlan> {
    if !(1..=1000).contains(&a.poses) {
        bail!(
            "--poses = {} is outside the accepted range [1, 1000]",
            a.poses
        );
    }
    check_range("--dwell-s", a.dwell, 0.1, 3600.0, "s")?;
    if !(a.settle.is_finite() && a.settle >= 0.0 && a.settle < a.dwell) {
        bail!(
            "--settle-s = {} is outside the accepted range [0, --dwell-s = {}) s",
            a.settle,
            a.dwell
        );
    }
    check_range("--move-s", a.move_s, 0.0, 3600.0, "s")?;
    Ok(CalibrationPlan::spread(
        &Puma600::nominal(),
        &sensor.layout,
        a.poses,
        a.dwell,
        &spread_options(a, sensor)?,
    )?)
}

/// The pose search's defaults with the box, the timing and the reference rate of the options.
fn spread_options(a: &PlanArgs, sensor: &Sensor) -> Result<SpreadOptions> {
    check_range("--half-extent-m", a.half_extent, 0.01, 2.0, "m")?;
    let defaults = SpreadOptions::default();
    Ok(SpreadOptions {
        centre_m: Some(sensor.box_centre),
        half_extent_m: nalgebra::Vector3::repeat(a.half_extent),
        settle_s: a.settle,
        move_s: a.move_s,
        reference_rate_hz: sensor
            .reference_rate_hz
            .unwrap_or(defaults.reference_rate_hz),
        ..defaults
    })
}

#[derive(Serialize)]
struct Std6 {
    p1_m: f64,
    p2_m: f64,
    p3_m: f64,
    p4_rad: f64,
    p5_rad: f64,
    p6_rad: f64,
}

impl From<[f64; 6]> for Std6 {
    fn from(s: [f64; 6]) -> Self {
        Self {
            p1_m: s[0],
            p2_m: s[1],
            p3_m: s[2],
            p4_rad: s[3],
            p5_rad: s[4],
            p6_rad: s[5],
        }
    }
}

fn plan(a: PlanArgs) -> Result<()> {
    let sensor = a.sensor.sensor()?;
    let layout = &sensor.layout;
    let handling: AtmosphereHandling = a.sensor.atmosphere().into();
    let nominal = Puma600::nominal();
    if a.design {
        check_range(
            "--target-std-length-mm",
            a.target_std_length_mm,
            1e-6,
            100.0,
            "mm",
        )?;
        check_range(
            "--target-std-angle-deg",
            a.target_std_angle_deg,
            1e-7,
            10.0,
            "deg",
        )?;
        const DWELLS_S: [f64; 6] = [5.0, 10.0, 20.0, 40.0, 80.0, 160.0];
        if !(a.settle.is_finite() && a.settle >= 0.0 && a.settle < DWELLS_S[0]) {
            bail!(
                "--settle-s = {} is outside the accepted range [0, {}) s with --design (below \
                 the shortest tabulated stand-still)",
                a.settle,
                DWELLS_S[0]
            );
        }
        check_range("--move-s", a.move_s, 0.0, 3600.0, "s")?;
        let table = design_study(
            &nominal,
            layout,
            handling,
            &[8, 12, 20, 40],
            &DWELLS_S,
            &spread_options(&a, &sensor)?,
        )?;
        let best = cheapest_design(
            &table,
            a.target_std_length_mm * 1e-3,
            a.target_std_angle_deg.to_radians(),
        );
        if a.json {
            #[derive(Serialize)]
            struct Out<'a> {
                trade_off: &'a [ultrapose_sim::robot_calibration::DesignPoint],
                cheapest: Option<&'a ultrapose_sim::robot_calibration::DesignPoint>,
            }
            return print_json(&Out {
                trade_off: &table,
                cheapest: best,
            });
        }
        outln!("poses  dwell_s  total_s  max_length_sd_mm  max_angle_sd_deg")?;
        for p in &table {
            outln!(
                "{:5}  {:7.0}  {:7.0}  {:16.4}  {:16.5}",
                p.n_poses,
                p.dwell_s,
                p.total_time_s,
                p.max_length_std_m * 1e3,
                p.max_angle_std_rad.to_degrees()
            )?;
        }
        match best {
            Some(p) => outln!(
                "cheapest plan meeting {} mm / {} deg: {} poses x {} s = {} s",
                a.target_std_length_mm,
                a.target_std_angle_deg,
                p.n_poses,
                p.dwell_s,
                p.total_time_s
            )?,
            None => outln!(
                "no tabulated plan meets {} mm / {} deg; use more poses or longer stand-stills",
                a.target_std_length_mm,
                a.target_std_angle_deg
            )?,
        }
        return Ok(());
    }
    let plan = spread_plan(&a, &sensor)?;
    let std = predicted_parameter_std(&nominal, layout, &plan, handling)?;
    if let Some(path) = &a.out {
        let file = PlanFile::new(plan.clone(), &sensor.recorded, &a.sensor);
        write_atomically(path, file.to_text()?.as_bytes())?;
        crate::output_file::report_written(path);
    }
    if a.json {
        #[derive(Serialize)]
        struct Out {
            plan: CalibrationPlan,
            total_time_s: f64,
            predicted_std: Std6,
        }
        return print_json(&Out {
            total_time_s: plan.total_time_s(),
            plan,
            predicted_std: std.into(),
        });
    }
    outln!(
        "{} poses x {} s stand-still ({} s in all)",
        plan.poses.len(),
        plan.dwell_s,
        plan.total_time_s()
    )?;
    outln!(
        "predicted sd: p1..p3 {:.4} {:.4} {:.4} mm, p4..p6 {:.5} {:.5} {:.5} deg",
        std[0] * 1e3,
        std[1] * 1e3,
        std[2] * 1e3,
        std[3].to_degrees(),
        std[4].to_degrees(),
        std[5].to_degrees()
    )?;
    if a.out.is_none() {
        outln!("(use --out PLAN.toml to save the poses)")?;
    }
    Ok(())
}

pub(crate) fn read_plan(path: &Path) -> Result<(CalibrationPlan, PlanSensor)> {
    read_plan_with_settings(path).map(|(plan, sensor, _)| (plan, sensor))
}

/// [`read_plan`] with the estimation settings the plan records.
pub(crate) fn read_plan_with_settings(
    path: &Path,
) -> Result<(CalibrationPlan, PlanSensor, PlanSettings)> {
    let text = read_text_file(path, MAX_FILE_BYTES).context("reading the plan")?;
    parse_plan(&text, &path.display().to_string())
}

fn parse_errors(text: &str) -> Result<KinematicErrorParams> {
    Ok(match text {
        "kp1" => KinematicErrorParams::kp1(),
        "kp2" => KinematicErrorParams::kp2(),
        "none" => KinematicErrorParams::NONE,
        other if !other.contains(',') && other.parse::<f64>().is_err() => bail!(
            "--errors {other:?} is not kp1, kp2, none or six comma-separated numbers p1..p6 \
             (mm, deg){}",
            ultrapose_input::did_you_mean(other, ["kp1", "kp2", "none"])
        ),
        other => {
            let v = parse_vector(other, 6, "--errors (kp1, kp2, none or p1..p6 in mm/deg)")?;
            for (i, x) in v.iter().enumerate() {
                let (lim, unit) = if i < 3 { (50.0, "mm") } else { (5.0, "deg") };
                check_range(&format!("--errors p{}", i + 1), *x, -lim, lim, unit)?;
            }
            KinematicErrorParams::from_table(v[0], v[1], v[2], v[3], v[4], v[5])
        }
    })
}

fn simulate(mut a: SimulateArgs) -> Result<()> {
    if let (Some(out), Some(plan)) = (&a.out, &a.plan) {
        check_not_an_input("--out", out, &[("--plan", plan)])?;
    }
    let (plan, layout, recorded) = match a.plan.clone() {
        Some(p) => {
            let (plan, recorded, settings) = read_plan_with_settings(&p)?;
            a.sensor = a.sensor.with_plan_settings(&settings, &p);
            let layout = a
                .sensor
                .with_noise_model(recorded.layout(a.sensor.noise_set()?))?;
            (plan, layout, recorded)
        }
        None => {
            let sensor = a.sensor.sensor()?;
            let defaults = PlanArgs {
                poses: 20,
                dwell: 40.0,
                settle: 2.0,
                move_s: 5.0,
                half_extent: DEFAULT_HALF_EXTENT_M,
                sensor: SensorArgs {
                    centre: a.sensor.centre.clone(),
                    mics: a.sensor.mics.clone(),
                    reference: a.sensor.reference.clone(),
                    noise: a.sensor.noise.clone(),
                    noise_model: a.sensor.noise_model.clone(),
                    atmosphere: a.sensor.atmosphere,
                },
                design: false,
                target_std_length_mm: 0.0,
                target_std_angle_deg: 0.0,
                out: None,
                json: false,
            };
            (
                spread_plan(&defaults, &sensor)?,
                sensor.layout,
                sensor.recorded,
            )
        }
    };
    check_reference_mode(
        !layout.references.is_empty(),
        a.sensor.atmosphere(),
        "the plan's sensor",
        "plan again with --reference REF.toml",
    )?;
    let errors = parse_errors(&a.errors)?;
    let nominal = Puma600::nominal();
    let truth = nominal.with_errors(&errors);
    let handling: AtmosphereHandling = a.sensor.atmosphere().into();
    let mut recording = a.record.as_ref().map(|_| PlanRecording::default());
    let meas =
        simulate_plan_recorded(&truth, &layout, &plan, handling, a.seed, recording.as_mut())?;
    if let (Some(dir), Some(rec)) = (&a.record, &recording) {
        write_plan_recording(dir, &plan, &recorded, &layout, rec, &meas, &a)?;
        crate::output_file::report_written(dir);
    }
    if let Some(path) = &a.out {
        let rows: Vec<Observation> = meas.iter().map(|m| m.observation()).collect();
        write_atomically(path, rows_csv(&rows, 3).as_bytes())?;
        crate::output_file::report_written(path);
    }
    let fit = calibrate_puma(&nominal, &meas, &CalibrationOptions::default())?;
    let truth_p = errors.as_array();
    let assessment = assess(&fit, "the simulated rows", false);
    for w in &assessment.warnings {
        errln!("warning: {w}");
    }
    if a.json {
        #[derive(Serialize)]
        struct Out<'a> {
            seed: u64,
            total_time_s: f64,
            result: JsonResult<'a>,
            true_values: Vec<f64>,
            errors_over_std: Vec<f64>,
        }
        return print_json(&Out {
            seed: a.seed,
            total_time_s: plan.total_time_s(),
            result: JsonResult {
                p_value: assessment.p_value,
                status: assessment.status,
                warnings: assessment.warnings,
                ..JsonResult::new(&fit, meas.len())
            },
            true_values: truth_p.to_vec(),
            errors_over_std: (0..6)
                .map(|i| (fit.estimate[i] - truth_p[i]) / fit.std[i])
                .collect(),
        });
    }
    out!("{}", human(&fit, Some(&truth_p)))?;
    print_status(assessment.status)?;
    Ok(())
}

/// Writes the files of `simulate --record DIR` (see the option), each atomically.
fn write_plan_recording(
    dir: &Path,
    plan: &CalibrationPlan,
    recorded: &PlanSensor,
    layout: &SensorLayout,
    rec: &PlanRecording,
    meas: &[PoseMeasurement],
    a: &SimulateArgs,
) -> Result<()> {
    use ultrapose_ingest::ValueKind;
    use ultrapose_ingest::csv::{write_csv_header, write_csv_record};
    // One set: the old recording or this one, never a mix. The old README's rows command
    // wrote rows.csv into the directory: it came from the old run and goes with it.
    let out = OutputDir::create(dir, |name| {
        PLAN_RECORDING_FILES.contains(&name) || name == "rows.csv"
    })
    .context("the recording directory")?;
    let m = layout.microphones.len();
    let names: Vec<String> = (1..=m).map(|i| format!("M{i}")).collect();
    let at = layout.atmosphere;
    let mut mics = String::from(
        "# Written by `ultrapose calibrate-robot simulate --record`: the simulated run's \
         microphones and true atmosphere.\nhardware_delay_s = 0.0\n",
    );
    let _ = writeln!(
        mics,
        "\n[inverse_speed]\nn_r_s_per_m = {:?}\nn_grad_s_per_m2 = {:?}\nreference_m = [{:?}, {:?}, {:?}]",
        at.n_r_s_per_m, at.n_grad_s_per_m2, at.reference_m.x, at.reference_m.y, at.reference_m.z
    );
    for (name, p) in names.iter().zip(&layout.microphones) {
        let _ = writeln!(
            mics,
            "\n[[microphone]]\nname = \"{name}\"\nposition_m = [{:?}, {:?}, {:?}]",
            p.x, p.y, p.z
        );
    }
    write_atomically(&out.path().join("mics.toml"), mics.as_bytes())?;
    let have_refs = !layout.references.is_empty();
    if have_refs {
        let mut refs = format!(
            "# Written by `ultrapose calibrate-robot simulate --record`.\nperiod_s = {:?}\n",
            1.0 / plan.reference_rate_hz
        );
        for (j, p) in layout.references.iter().enumerate() {
            let _ = writeln!(
                refs,
                "\n[[reference]]\nsender = \"R{}\"\nposition_m = [{:?}, {:?}, {:?}]",
                j + 1,
                p.x,
                p.y,
                p.z
            );
        }
        write_atomically(&out.path().join("ref.toml"), refs.as_bytes())?;
    }
    // The readings in emission order.
    let cols: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut run = Vec::new();
    write_csv_header(&mut run, ValueKind::TofS, &cols, false)?;
    let mut order: Vec<(f64, Option<usize>, &[f64])> = rec
        .moving
        .iter()
        .map(|(t, v)| (*t, None, v.as_slice()))
        .chain(
            rec.references
                .iter()
                .map(|(t, j, v)| (*t, Some(*j), v.as_slice())),
        )
        .collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut values = vec![None; m];
    for (t, sender, tofs) in order {
        values.iter_mut().zip(tofs).for_each(|(o, v)| *o = Some(*v));
        let name = sender.map_or_else(|| "S".to_string(), |j| format!("R{}", j + 1));
        write_csv_record(&mut run, t, &name, &values, None)?;
    }
    write_atomically(&out.path().join("run.csv"), &run)?;
    let mut joints = String::from("time_s,q1_rad,q2_rad,q3_rad\n");
    for (t, q) in PlanRecording::joint_log(plan, plan.sample_rate_hz) {
        let _ = writeln!(joints, "{t:?},{:?},{:?},{:?}", q[0], q[1], q[2]);
    }
    write_atomically(&out.path().join("joints.csv"), joints.as_bytes())?;
    let plan_text = PlanFile::new(plan.clone(), recorded, &a.sensor).to_text()?;
    write_atomically(&out.path().join("plan.toml"), plan_text.as_bytes())?;
    let mut truth = String::from("pose,x_m,y_m,z_m\n");
    for (k, p) in meas.iter().enumerate() {
        let t = p.true_position_m;
        let _ = writeln!(truth, "{k},{:?},{:?},{:?}", t.x, t.y, t.z);
    }
    write_atomically(&out.path().join("truth.csv"), truth.as_bytes())?;
    let d = dir.display();
    let atmosphere = a.sensor.atmosphere().name();
    let reference = if have_refs {
        format!(" --reference {d}/ref.toml")
    } else {
        String::new()
    };
    let readme = format!(
        "# A simulated robot calibration run\n\n\
         Written by `ultrapose calibrate-robot simulate --record` (seed {seed}, errors {errors}, \
         noise {noise}): {poses} poses x {dwell} s. The readings are made in the averaging \
         windows (after {settle} s of settling); `truth.csv` holds each pose's true position.\n\n\
         ```sh\nultrapose calibrate-robot rows --mics {d}/mics.toml{reference} --input {d}/run.csv \\\n  \
         --joints {d}/joints.csv --plan {d}/plan.toml --settle-s {settle} {noise} \\\n  \
         --atmosphere {atmosphere} --out {d}/rows.csv\n\
         ultrapose calibrate-robot solve --input {d}/rows.csv\n```\n",
        seed = a.seed,
        errors = a.errors,
        noise = match &a.sensor.noise_model {
            Some(m) => format!("--noise-model {}", m.display()),
            None => format!("--noise {}", a.sensor.noise_name()),
        },
        poses = plan.poses.len(),
        dwell = plan.dwell_s,
        settle = plan.settle_s,
    );
    write_atomically(&out.path().join("README.md"), readme.as_bytes())?;
    out.finish()
}

/// The files of `calibrate-robot simulate --record DIR`.
const PLAN_RECORDING_FILES: &[&str] = &[
    "mics.toml",
    "ref.toml",
    "run.csv",
    "joints.csv",
    "plan.toml",
    "truth.csv",
    "README.md",
];

fn solve(a: SolveArgs) -> Result<()> {
    let (nominal, source) = if a.robot == "puma600" {
        (Robot::Puma600(Puma600::nominal()), "puma600".to_string())
    } else {
        let text = read_text_file(Path::new(&a.robot), MAX_FILE_BYTES)
            .context("reading the robot file (or use --robot puma600)")?;
        (
            RobotDescription::from_toml_str(&text, &a.robot)?.nominal,
            a.robot.clone(),
        )
    };
    let kind = match (a.model, &nominal) {
        (Some(ModelKind::Table82), Robot::Chain(_)) => {
            bail!("--model table82 applies to --robot puma600 only; use --model dh for {source}")
        }
        (Some(k), _) => k,
        (None, Robot::Puma600(_)) => ModelKind::Table82,
        (None, Robot::Chain(_)) => ModelKind::Dh,
    };
    // Each joint's kind: names the unit of its ROWS.csv column.
    let kinds: Vec<JointKind> = match &nominal {
        Robot::Puma600(_) => vec![JointKind::Revolute; 3],
        Robot::Chain(c) => c
            .links()
            .iter()
            .map(|l| l.kind)
            .filter(|k| *k != JointKind::Fixed)
            .collect(),
    };
    let source_robot_reach = match &nominal {
        Robot::Puma600(_) => None,
        Robot::Chain(c) => {
            let sum: f64 = c
                .links()
                .iter()
                .map(|l| l.a_prev_m.abs() + l.d_m.abs())
                .sum();
            Some((1.5 * sum + 0.5).max(PUMA_REACH_LIMIT_M))
        }
    };
    let model: Box<dyn CalibrationModel> = match (kind, nominal) {
        (ModelKind::Table82, Robot::Puma600(p)) => {
            boxed(PumaCalibrationModel::new(p), a.sensor_frame)
        }
        (ModelKind::Dh, Robot::Puma600(p)) => {
            boxed(DhCalibrationModel::all(p.to_dh_chain()), a.sensor_frame)
        }
        (ModelKind::Dh, Robot::Chain(c)) => boxed(DhCalibrationModel::all(c), a.sensor_frame),
        (ModelKind::Table82, Robot::Chain(_)) => unreachable!("refused above"),
    };
    // As the other readers do, a byte-order mark (a spreadsheet's "CSV UTF-8") is dropped.
    let text = read_text_file(&a.data, MAX_DATA_FILE_BYTES).context("reading --input")?;
    // Positions beyond this are not metres of this arm (mm under an x_m header, say).
    let reach_m = match &source_robot_reach {
        Some(r) => *r,
        None => PUMA_REACH_LIMIT_M,
    } + if a.sensor_frame {
        SENSOR_FRAME_SLACK_M
    } else {
        0.0
    };
    debug_assert_eq!(kinds.len(), model.joint_count());
    let (rows, row_lines, warnings) =
        parse_rows(&text, &a.data.display().to_string(), &kinds, reach_m)?;
    for w in &warnings {
        errln!("warning: {w}");
    }
    let options = CalibrationOptions {
        fix_unidentifiable: a.fix_unidentifiable,
        scale_by_reduced_chi_square: a.scale_by_chi_square,
        ..Default::default()
    };
    let n = model.parameters().len();
    let fit = match calibrate(model.as_ref(), &vec![0.0; n], &rows, &options) {
        Ok(fit) => fit,
        // A bad row: at its line of the file.
        Err(KinematicsError::InvalidObservation {
            index,
            field,
            message,
        }) => bail!(
            "{}:{}: {field}: {message}",
            a.data.display(),
            row_lines.get(index).copied().unwrap_or(0)
        ),
        Err(e) => {
            return Err(e).with_context(|| {
                format!(
                    "calibrating {source} from {} ({} rows)",
                    a.data.display(),
                    rows.len()
                )
            });
        }
    };
    let mut warnings = warnings;
    let assessment = assess(&fit, &a.data.display().to_string(), a.scale_by_chi_square);
    for w in &assessment.warnings {
        errln!("warning: {w}");
    }
    warnings.extend(assessment.warnings.iter().cloned());
    let status = assessment.status;
    if a.json {
        let mut out = JsonResult::new(&fit, rows.len());
        out.p_value = assessment.p_value;
        out.status = status;
        out.warnings = warnings;
        return print_json(&out);
    }
    out!("{}", human(&fit, None))?;
    print_status(status)?;
    Ok(())
}

/// The status line of the human output (none for `ok`).
fn print_status(status: &str) -> Result<()> {
    match status {
        "inconsistent" => outln!("status: inconsistent (see the warning on standard error)")?,
        "fixed-unidentifiable" => outln!(
            "status: fixed-unidentifiable (the free estimates absorb the fixed parameters; see \
             the warning on standard error)"
        )?,
        "unchecked" => {
            outln!("status: unchecked (0 degrees of freedom; see the warning on standard error)")?
        }
        _ => {}
    }
    Ok(())
}

/// The statistics of a fit, its status and the warnings about it: the same for `simulate`
/// and `solve`.
struct Assessment {
    /// P(X >= chi_square), None without a degree of freedom.
    p_value: Option<f64>,
    status: &'static str,
    warnings: Vec<String>,
}

/// Judges `fit` from the rows of `source`: the chi-square test (inconsistent when the
/// p-value is below [`P_VALUE_THRESHOLD`]), the parameters fixed as unidentifiable, and a fit
/// without a degree of freedom (exact, so unchecked; `scale_requested`: --scale-by-chi-square
/// was asked for and cannot apply).
fn assess(fit: &CalibrationResult, source: &str, scale_requested: bool) -> Assessment {
    let mut warnings = Vec::new();
    let test = ChiSquareTest::new(fit.chi_square, fit.degrees_of_freedom);
    let inconsistent = test.filter(|t| !t.is_consistent());
    if let Some(t) = &inconsistent {
        warnings.push(format!(
            "{source}: the solution is inconsistent with the rows' covariances: chi-square \
             {:.4e} on {} degrees of freedom (reduced {:.3e}, p-value {:.1e} < {P_VALUE_THRESHOLD:e}); \
             the standard deviations are not the uncertainty. Check the units (x_m,y_m,z_m in \
             metres, q<j>_rad in radians, q<j>_deg in degrees), the covariances, for gross \
             outliers, and, for rows from `calibrate-robot rows`, the sensor: the atmosphere \
             (a sound-speed gradient MICS.toml lacks: calibrate-mics --estimate-gradient, or a \
             reference sender with --atmosphere kriging) and the noise model (--noise-model)",
            t.chi_square,
            t.degrees_of_freedom,
            t.reduced(),
            t.p_value
        ));
    }
    if test.is_none() {
        let estimated = fit.estimated.iter().filter(|e| **e).count();
        warnings.push(format!(
            "{source}: 0 degrees of freedom ({estimated} measured coordinates for {estimated} \
             estimated parameters): the fit is unchecked: it passes exactly through the rows, which \
             cannot test it (no chi-square test), and the standard deviations rest on the rows' covariances alone{}; \
             add rows",
            if scale_requested {
                "; --scale-by-chi-square cannot apply (the reduced chi-square is undefined): \
                 the covariance is not scaled"
            } else {
                ""
            }
        ));
    }
    // Fixed parameters: the free ones confounded with them absorb their true values.
    let fixed = &fit.identifiability.unidentifiable;
    if !fixed.is_empty() {
        let each: Vec<String> = fixed
            .iter()
            .map(|u| {
                if u.confounded_with.is_empty() {
                    format!("{} (no effect at these poses)", u.name)
                } else {
                    format!("{} (absorbed by {})", u.name, u.confounded_with.join(", "))
                }
            })
            .collect();
        warnings.push(format!(
            "{source}: fixed at 0 as unidentifiable: {}; any true value of a fixed parameter is \
             absorbed by the free parameters it is confounded with, whose estimates are then \
             biased (their sd does not include it): they estimate the combination, not the \
             parameters; add poses that separate them",
            each.join("; ")
        ));
    }
    let status = if inconsistent.is_some() {
        "inconsistent"
    } else if !fixed.is_empty() {
        "fixed-unidentifiable"
    } else if test.is_none() {
        "unchecked"
    } else {
        "ok"
    };
    Assessment {
        p_value: test.map(|t| t.p_value),
        status,
        warnings,
    }
}

/// Smallest standard deviation accepted in ROWS.csv, m (1 nm; the solver refuses factors
/// below 1e-15 m or conditioned worse than 1e-8).
const MIN_SIGMA_M: f64 = 1e-9;

/// |position| accepted for the PUMA 600 (reach about 0.9 m), m.
const PUMA_REACH_LIMIT_M: f64 = 2.0;
/// Added to the reach with --sensor-frame (the sensor frame may sit anywhere in the room), m.
const SENSOR_FRAME_SLACK_M: f64 = 10.0;

fn boxed<M: CalibrationModel + 'static>(m: M, frame: bool) -> Box<dyn CalibrationModel> {
    if frame {
        Box::new(SensorFrameModel::new(m))
    } else {
        Box::new(m)
    }
}

#[derive(Serialize)]
struct JsonParameter<'a> {
    name: &'a str,
    description: &'a str,
    unit: &'static str,
    estimate: f64,
    std: f64,
    estimated: bool,
}

#[derive(Serialize)]
struct JsonResult<'a> {
    rows: usize,
    parameters: Vec<JsonParameter<'a>>,
    chi_square: f64,
    degrees_of_freedom: usize,
    /// chi_square / degrees_of_freedom (None without a dof).
    reduced_chi_square: Option<f64>,
    residual_rms_m: f64,
    iterations: usize,
    rank: usize,
    condition_number: Option<f64>,
    unidentifiable: Vec<&'a str>,
    /// P(X >= chi_square) for X chi-square on degrees_of_freedom (None without a dof).
    p_value: Option<f64>,
    /// `ok`; `inconsistent` when p_value < 1e-6 (wrong units, covariances or outliers);
    /// `fixed-unidentifiable` when --fix-unidentifiable fixed parameters (biased free ones);
    /// `unchecked` with 0 degrees of freedom (an exact fit the rows cannot check).
    status: &'static str,
    /// Warnings about the input (e.g. a _deg column whose values look like radians).
    warnings: Vec<String>,
}

impl<'a> JsonResult<'a> {
    fn new(fit: &'a CalibrationResult, rows: usize) -> Self {
        Self {
            rows,
            parameters: fit
                .parameters
                .iter()
                .enumerate()
                .map(|(i, p)| JsonParameter {
                    name: &p.name,
                    description: &p.description,
                    unit: p.kind.unit(),
                    estimate: fit.estimate[i],
                    std: fit.std[i],
                    estimated: fit.estimated[i],
                })
                .collect(),
            chi_square: fit.chi_square,
            degrees_of_freedom: fit.degrees_of_freedom,
            reduced_chi_square: fit.reduced_chi_square(),
            residual_rms_m: fit.residual_rms_m,
            iterations: fit.iterations,
            rank: fit.identifiability.rank,
            condition_number: fit
                .identifiability
                .condition_number
                .is_finite()
                .then_some(fit.identifiability.condition_number),
            unidentifiable: fit
                .identifiability
                .unidentifiable
                .iter()
                .map(|u| u.name.as_str())
                .collect(),
            p_value: None,
            status: "ok",
            warnings: Vec::new(),
        }
    }
}

fn human(fit: &CalibrationResult, truth: Option<&[f64; 6]>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<18} {:>12} {:>10} {}",
        "parameter",
        "estimate",
        "sd",
        if truth.is_some() {
            "  true       error/sd"
        } else {
            ""
        }
    );
    for (i, p) in fit.parameters.iter().enumerate() {
        let (scale, unit) = match p.kind {
            ParameterKind::Length => (1e3, "mm"),
            ParameterKind::Angle => (180.0 / std::f64::consts::PI, "deg"),
        };
        let mark = if fit.estimated[i] {
            ""
        } else {
            "  (fixed: unidentifiable)"
        };
        let _ = write!(
            s,
            "{:<18} {:>12.5} {:>10.5} {unit:<3}",
            p.name,
            fit.estimate[i] * scale,
            fit.std[i] * scale
        );
        if let Some(t) = truth.filter(|_| i < 6) {
            let _ = write!(
                s,
                " {:>9.5} {:>+8.2}",
                t[i] * scale,
                (fit.estimate[i] - t[i]) / fit.std[i]
            );
        }
        let _ = writeln!(s, "{mark}  {}", p.description);
    }
    let test = ChiSquareTest::new(fit.chi_square, fit.degrees_of_freedom);
    let _ = writeln!(
        s,
        "chi-square {:.2} on {} dof (reduced {}, p-value {}), residual RMS {:.4} mm",
        fit.chi_square,
        fit.degrees_of_freedom,
        fit.reduced_chi_square()
            .map_or_else(|| "n/a".to_string(), |r| format!("{r:.3}")),
        test.map_or_else(
            || "n/a".to_string(),
            // Small p-values in scientific notation: 4e-6 is not "0.000".
            |t| if t.p_value < 1e-3 {
                format!("{:.1e}", t.p_value)
            } else {
                format!("{:.3}", t.p_value)
            }
        ),
        fit.residual_rms_m * 1e3
    );
    s
}

/// The rows as CSV with the full covariance (the format `solve` reads).
pub(crate) fn rows_csv(rows: &[Observation], joints: usize) -> String {
    let mut s =
        String::from("# ultrapose calibrate-robot rows: joints, measured position, covariance\n");
    for i in 1..=joints {
        let _ = write!(s, "q{i}_rad,");
    }
    s.push_str("x_m,y_m,z_m,cov_xx_m2,cov_xy_m2,cov_xz_m2,cov_yy_m2,cov_yz_m2,cov_zz_m2\n");
    for r in rows {
        for q in &r.joints {
            let _ = write!(s, "{q:.17e},");
        }
        let c = &r.covariance_m2;
        let _ = writeln!(
            s,
            "{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e}",
            r.position_m.x,
            r.position_m.y,
            r.position_m.z,
            c[(0, 0)],
            c[(0, 1)],
            c[(0, 2)],
            c[(1, 1)],
            c[(1, 2)],
            c[(2, 2)]
        );
    }
    s
}

/// Parses the rows CSV (see the command's help). Errors name the file, line and column.
/// Reads ROWS.csv for a robot whose joints are `kinds`: a revolute joint `j` in a `q<j>_rad`
/// or `q<j>_deg` column, a prismatic one in `q<j>_m` (metres; the other units are refused for
/// it, at the header's column). Positions farther than `reach_m` from the base are refused
/// (metres are expected; mm is the usual mistake), as are prismatic joint values beyond
/// `reach_m`; joint angles beyond +-360 deg (a `_deg` column) or +-2 pi (a `_rad` column) are
/// refused; a `_deg` column whose values all lie within +-2 pi (radians, probably) gives a
/// warning, returned with the rows and each row's 1-based line.
fn parse_rows(
    text: &str,
    source: &str,
    kinds: &[JointKind],
    reach_m: f64,
) -> Result<(Vec<Observation>, Vec<usize>, Vec<String>)> {
    let joints = kinds.len();
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        bail!("{source}: empty file (expected a header q1_rad,...,x_m,y_m,z_m,cov_xx_m2,...)");
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |name: &str| cols.iter().position(|c| *c == name);
    // Per joint: its column and unit.
    let mut joint_cols: Vec<(usize, JointUnit)> = Vec::with_capacity(joints);
    for (i, kind) in kinds.iter().enumerate() {
        let j = i + 1;
        let given: Vec<(usize, JointUnit)> = [JointUnit::Rad, JointUnit::Deg, JointUnit::M]
            .into_iter()
            .filter_map(|u| find(&format!("q{j}{}", u.suffix())).map(|c| (c, u)))
            .collect();
        let prismatic = *kind == JointKind::Prismatic;
        let wrong = given
            .iter()
            .find(|(_, u)| (*u == JointUnit::M) != prismatic);
        if let Some(&(c, _)) = wrong {
            let accepted = if prismatic {
                format!("joint {j} is prismatic: its column is q{j}_m (metres)")
            } else {
                format!("joint {j} is revolute: its column is q{j}_rad or q{j}_deg")
            };
            bail!(
                "{source}:{hline}:{}: column {} ({}): {accepted}",
                column_of(header, c),
                c + 1,
                cols[c]
            );
        }
        match given.as_slice() {
            [one] => joint_cols.push(*one),
            [] if prismatic => bail!(
                "{source}:{hline}: missing column q{j}_m (joint {j} is prismatic, metres); the \
                 robot has {joints} joints"
            ),
            [] => bail!(
                "{source}:{hline}: missing column q{j}_rad (or q{j}_deg); the robot has {joints} \
                 joints"
            ),
            _ => bail!("{source}:{hline}: both q{j}_rad and q{j}_deg given; keep one"),
        }
    }
    let pos_cols: Vec<usize> = ["x_m", "y_m", "z_m"]
        .iter()
        .map(|n| find(n).with_context(|| format!("{source}:{hline}: missing column {n}")))
        .collect::<Result<_>>()?;
    enum Cov {
        Full([usize; 6]),
        Axes([usize; 3]),
        One(usize),
    }
    let full = [
        "cov_xx_m2",
        "cov_xy_m2",
        "cov_xz_m2",
        "cov_yy_m2",
        "cov_yz_m2",
        "cov_zz_m2",
    ];
    let axes = ["sigma_x_m", "sigma_y_m", "sigma_z_m"];
    let cov = if let Some(c) = full.iter().map(|n| find(n)).collect::<Option<Vec<_>>>() {
        Cov::Full(c.try_into().expect("6"))
    } else if let Some(c) = axes.iter().map(|n| find(n)).collect::<Option<Vec<_>>>() {
        Cov::Axes(c.try_into().expect("3"))
    } else if let Some(c) = find("sigma_m") {
        Cov::One(c)
    } else {
        bail!(
            "{source}:{hline}: missing the covariance: give {} or {} or sigma_m",
            full.join(","),
            axes.join(",")
        );
    };
    let mut rows = Vec::new();
    let mut row_lines = Vec::new();
    // Largest |value| per joint column, in the column's unit.
    let mut max_abs_deg = vec![0.0f64; joints];
    for (line, l) in lines {
        let cells: Vec<&str> = l.split(',').map(str::trim).collect();
        if cells.len() != cols.len() {
            bail!(
                "{source}:{line}: {} fields, the header has {}",
                cells.len(),
                cols.len()
            );
        }
        let num = |c: usize| -> Result<f64> {
            let v: f64 = cells[c].parse().map_err(|_| {
                anyhow::anyhow!(
                    "{source}:{line}: column {} ({}): {:?} is not a number",
                    c + 1,
                    cols[c],
                    cells[c]
                )
            })?;
            if !v.is_finite() {
                bail!(
                    "{source}:{line}: column {} ({}): must be finite",
                    c + 1,
                    cols[c]
                );
            }
            Ok(v)
        };
        // Standard deviations the solver can whiten (its MIN_ROW_STD_M is 1e-15 m).
        let sigma = |c: usize| -> Result<f64> {
            let v = num(c)?;
            if !(MIN_SIGMA_M..=1.0).contains(&v) {
                bail!(
                    "{source}:{line}: column {} ({}): {v:e} is outside the accepted range \
                     [{MIN_SIGMA_M:e}, 1] m",
                    c + 1,
                    cols[c]
                );
            }
            Ok(v)
        };
        let q = joint_cols
            .iter()
            .enumerate()
            .map(|(j, &(c, unit))| {
                let v = num(c)?;
                let degrees = unit == JointUnit::Deg;
                if unit == JointUnit::M {
                    if v.abs() > reach_m {
                        bail!(
                            "{source}:{line}: column {} ({}): {v} m is outside the accepted range \
                             [-{reach_m}, {reach_m}] m; prismatic joint values are in metres: if \
                             these are millimetres, divide by 1000",
                            c + 1,
                            cols[c]
                        );
                    }
                    return Ok(v);
                }
                if degrees && v.abs() > 360.0 {
                    bail!(
                        "{source}:{line}: column {} ({}): {v} deg is outside the accepted range \
                         [-360, 360] deg",
                        c + 1,
                        cols[c]
                    );
                }
                if unit == JointUnit::Rad && v.abs() > 2.0 * std::f64::consts::PI {
                    bail!(
                        "{source}:{line}: column {} ({}): {v} rad is outside the accepted range \
                         [-6.2832, 6.2832] rad; if the angles are in degrees, name the column \
                         q{}_deg",
                        c + 1,
                        cols[c],
                        j + 1
                    );
                }
                max_abs_deg[j] = max_abs_deg[j].max(v.abs());
                Ok(if degrees { v.to_radians() } else { v })
            })
            .collect::<Result<Vec<f64>>>()?;
        let p = Point3::new(num(pos_cols[0])?, num(pos_cols[1])?, num(pos_cols[2])?);
        if p.coords.norm() > reach_m {
            let k = p.coords.iamax();
            bail!(
                "{source}:{line}: column {} ({}): the position ({}, {}, {}) m is {:.4} m from the \
                 robot base, beyond the arm's reach; accepted: |position| <= {reach_m} m; \
                 positions are in metres: if these are millimetres, divide by 1000",
                pos_cols[k] + 1,
                cols[pos_cols[k]],
                p.x,
                p.y,
                p.z,
                p.coords.norm()
            );
        }
        let c = match &cov {
            Cov::Full(c) => {
                let v: Vec<f64> = c.iter().map(|&i| num(i)).collect::<Result<_>>()?;
                for &d in &[0, 3, 5] {
                    let x = v[d];
                    if !(MIN_SIGMA_M * MIN_SIGMA_M..=1.0).contains(&x) {
                        bail!(
                            "{source}:{line}: column {} ({}): {x:e} is outside the accepted \
                             range [{:e}, 1] m^2",
                            c[d] + 1,
                            cols[c[d]],
                            MIN_SIGMA_M * MIN_SIGMA_M
                        );
                    }
                }
                Matrix3::new(v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5])
            }
            Cov::Axes(c) => {
                let s: Vec<f64> = c.iter().map(|&i| sigma(i)).collect::<Result<_>>()?;
                Matrix3::from_diagonal(&nalgebra::Vector3::new(
                    s[0] * s[0],
                    s[1] * s[1],
                    s[2] * s[2],
                ))
            }
            Cov::One(c) => {
                let s = sigma(*c)?;
                Matrix3::identity() * (s * s)
            }
        };
        if c.cholesky().is_none() {
            bail!(
                "{source}:{line}: the covariance is not symmetric positive definite (accepted: \
                 cov_xx_m2 > 0 and a positive definite 3 x 3 matrix, m^2)"
            );
        }
        rows.push(Observation::new(q, p, c));
        row_lines.push(line);
    }
    if rows.is_empty() {
        bail!("{source}: no data rows after the header");
    }
    let mut warnings = Vec::new();
    let radian_like: Vec<&str> = joint_cols
        .iter()
        .zip(&max_abs_deg)
        .filter(|&(&(_, u), &m)| u == JointUnit::Deg && m > 0.0 && m <= 2.0 * std::f64::consts::PI)
        .map(|(&(c, _), _)| cols[c])
        .collect();
    if !radian_like.is_empty() && rows.len() >= 3 {
        warnings.push(format!(
            "{source}: every value of column{} {} is within +-6.2832: these look like radians, \
             not degrees; if they are radians, name the column{} q<j>_rad",
            if radian_like.len() > 1 { "s" } else { "" },
            radian_like.join(", "),
            if radian_like.len() > 1 { "s" } else { "" },
        ));
    }
    Ok((rows, row_lines, warnings))
}

/// The unit of a joint column of ROWS.csv, named by its suffix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum JointUnit {
    /// `_rad`, a revolute joint.
    Rad,
    /// `_deg`, a revolute joint.
    Deg,
    /// `_m`, a prismatic joint.
    M,
}

impl JointUnit {
    fn suffix(self) -> &'static str {
        match self {
            Self::Rad => "_rad",
            Self::Deg => "_deg",
            Self::M => "_m",
        }
    }
}

/// 1-based character column where comma-separated field `index` starts in `line`.
fn column_of(line: &str, index: usize) -> usize {
    let start: usize = line
        .split(',')
        .take(index)
        .map(|f| f.chars().count() + 1)
        .sum();
    let field = line.split(',').nth(index).unwrap_or("");
    start + (field.chars().count() - field.trim_start().chars().count()) + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    const REVOLUTE3: [JointKind; 3] = [JointKind::Revolute; 3];

    /// A prismatic joint is read in metres from q<j>_m; the units of the other kind are
    /// refused at the header's line and column.
    #[test]
    fn prismatic_joints_are_read_in_metres() {
        use JointKind::{Prismatic, Revolute};
        let kinds = [Revolute, Revolute, Prismatic, Revolute];
        let text =
            "q1_rad,q2_deg,q3_m,q4_rad,x_m,y_m,z_m,sigma_m\n0.1,20,0.15,0.2,0.5,0.1,0,1e-4\n";
        let (rows, _, w) = parse_rows(text, "d.csv", &kinds, 2.0).unwrap();
        assert!(w.is_empty(), "{w:?}");
        assert_eq!(rows[0].joints[2], 0.15);
        assert!((rows[0].joints[1] - 20f64.to_radians()).abs() < 1e-15);
        // Radians or degrees for the prismatic joint: refused, naming the header column.
        for bad in ["q3_rad", "q3_deg"] {
            let text = format!(
                "q1_rad,q2_deg,{bad},q4_rad,x_m,y_m,z_m,sigma_m\n0.1,20,0.15,0.2,0.5,0.1,0,1e-4\n"
            );
            let e = parse_rows(&text, "d.csv", &kinds, 2.0)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!(
                    "d.csv:1:15: column 3 ({bad}): joint 3 is prismatic"
                )) && e.contains("q3_m"),
                "{e}"
            );
        }
        // Metres for a revolute joint.
        let text = "q1_m,q2_deg,q3_m,q4_rad,x_m,y_m,z_m,sigma_m\n0.1,20,0.15,0.2,0.5,0.1,0,1e-4\n";
        let e = parse_rows(text, "d.csv", &kinds, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv:1:1: column 1 (q1_m): joint 1 is revolute")
                && e.contains("q1_rad or q1_deg"),
            "{e}"
        );
        // A missing prismatic column names its unit; millimetres are refused.
        let text = "q1_rad,q2_deg,q4_rad,x_m,y_m,z_m,sigma_m\n0.1,20,0.2,0.5,0.1,0,1e-4\n";
        let e = parse_rows(text, "d.csv", &kinds, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("missing column q3_m (joint 3 is prismatic"),
            "{e}"
        );
        let text = "q1_rad,q2_deg,q3_m,q4_rad,x_m,y_m,z_m,sigma_m\n0.1,20,150,0.2,0.5,0.1,0,1e-4\n";
        let e = parse_rows(text, "d.csv", &kinds, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv:2: column 3 (q3_m)") && e.contains("[-2, 2] m"),
            "{e}"
        );
    }

    #[test]
    fn rows_round_trip_through_csv() {
        let rows = vec![
            Observation::new(
                vec![0.1, -0.4, 1.2],
                Point3::new(0.5, 0.1, -0.05),
                Matrix3::new(1e-8, 1e-9, 0.0, 1e-9, 2e-8, 0.0, 0.0, 0.0, 3e-8),
            ),
            Observation::new(
                vec![0.2, -0.3, 1.5],
                Point3::new(0.4, 0.2, 0.1),
                Matrix3::identity() * 4e-9,
            ),
        ];
        let back = parse_rows(&rows_csv(&rows, 3), "t.csv", &REVOLUTE3, 2.0)
            .unwrap()
            .0;
        assert_eq!(back, rows);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let text = "q1_deg,q2_deg,q3_deg,x_m,y_m,z_m,sigma_m\n10,20,30,0.5,0.1,0,1e-4\n10,20,30,0.5,abc,0,1e-4\n";
        let e = parse_rows(text, "d.csv", &REVOLUTE3, 2.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("d.csv:3: column 5 (y_m)"), "{e}");
        let text = "q1_rad,q2_rad,q3_rad,x_m,y_m,z_m,sigma_m\n0,0,0,0.5,0.1,0,-1\n";
        let e = parse_rows(text, "d.csv", &REVOLUTE3, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv:2: column 7 (sigma_m)") && e.contains("[1e-9, 1] m"),
            "{e}"
        );
        // A standard deviation the solver cannot whiten is refused by the reader.
        let text = "q1_rad,q2_rad,q3_rad,x_m,y_m,z_m,sigma_m\n0,0,0,0.5,0.1,0,1e-160\n";
        let e = parse_rows(text, "d.csv", &REVOLUTE3, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv:2: column 7 (sigma_m)") && e.contains("[1e-9, 1] m"),
            "{e}"
        );
        let text = "q1_rad,q2_rad,x_m,y_m,z_m,sigma_m\n";
        let e = parse_rows(text, "d.csv", &REVOLUTE3, 2.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing column q3_rad"), "{e}");
        // Degrees are converted.
        let (ok, _, warnings) = parse_rows(
            "q1_deg,q2_deg,q3_deg,x_m,y_m,z_m,sigma_m\n90,0,0,0,0,0,1e-4\n",
            "d",
            &REVOLUTE3,
            2.0,
        )
        .unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        assert!((ok[0].joints[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn wrong_units_are_refused_or_warned_about() {
        // Millimetres under x_m: beyond the reach, named with line, column and the unit.
        let text = "q1_rad,q2_rad,q3_rad,x_m,y_m,z_m,sigma_m\n0.1,-0.4,0.2,500,149.5,-20,1e-4\n";
        let e = parse_rows(text, "d.csv", &REVOLUTE3, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv:2: column 4 (x_m)")
                && e.contains("beyond the arm's reach")
                && e.contains("<= 2 m")
                && e.contains("millimetres"),
            "{e}"
        );
        // Degrees under q_rad, and values beyond a turn under q_deg.
        let text = "q1_rad,q2_rad,q3_rad,x_m,y_m,z_m,sigma_m\n10,-40,20,0.5,0.1,0,1e-4\n";
        let e = parse_rows(text, "d.csv", &REVOLUTE3, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv:2: column 1 (q1_rad)") && e.contains("name the column q1_deg"),
            "{e}"
        );
        let text = "q1_deg,q2_deg,q3_deg,x_m,y_m,z_m,sigma_m\n10,-400,20,0.5,0.1,0,1e-4\n";
        let e = parse_rows(text, "d.csv", &REVOLUTE3, 2.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv:2: column 2 (q2_deg)") && e.contains("[-360, 360] deg"),
            "{e}"
        );
        // Radians under q_deg: a warning naming the column.
        let text = "q1_deg,q2_deg,q3_deg,x_m,y_m,z_m,sigma_m\n\
            0.1,-40,20,0.5,0.1,0,1e-4\n0.3,-30,25,0.5,0.1,0,1e-4\n-0.2,-20,30,0.5,0.1,0,1e-4\n";
        let (_, _, w) = parse_rows(text, "d.csv", &REVOLUTE3, 2.0).unwrap();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].contains("column q1_deg") && w[0].contains("radians"),
            "{w:?}"
        );
    }
}
