//! `ultrapose calibrate-robot plan`: spread stand-still poses over the sensor's volume
//! (the PUMA 600, or any robot of `--robot FILE`) with their predicted accuracy, or tabulate
//! the accuracy / time trade-off (`--design`, PUMA 600); and reading a plan file back for
//! `simulate` and `rows`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use ultrapose_input::{MAX_FILE_BYTES, short_number};
use ultrapose_installation::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, CalibrationRobot, DESIGN_DWELLS_S, DesignReport, PlanOf,
    PlanReport, RobotPlan, RobotPlanReport, parse_robot_plan,
};
use ultrapose_kinematics::Puma600;
use ultrapose_sim::robot_calibration::{RobotSpreadOptions, SpreadOptions};

use super::sensor::{DEFAULT_HALF_EXTENT_M, Sensor, SensorArgs};
use crate::files::read_calibration_robot;
use crate::flag_names::flagged;
use crate::output::print_json_flagged;
use crate::output_file::{read_text_file, write_atomically};

#[derive(Debug, Args)]
pub(super) struct PlanArgs {
    /// Number of poses (1..=1000).
    #[arg(long, default_value_t = 20)]
    pub(super) poses: usize,
    /// Stand-still time per pose, 0.1..=3600 s (includes --settle-s).
    #[arg(long = "dwell-s", alias = "dwell", default_value_t = 40.0)]
    pub(super) dwell: f64,
    /// Time discarded at the start of each stand-still, s, in [0, --dwell-s) (with --design: in
    /// [0, 5) s, below the shortest tabulated stand-still).
    #[arg(long = "settle-s", alias = "settle", default_value_t = 2.0)]
    pub(super) settle: f64,
    /// Time to move between poses, 0..=3600 s.
    #[arg(long = "move-s", alias = "move", default_value_t = 5.0)]
    pub(super) move_s: f64,
    /// The robot: `puma600`, a URDF (e.g. docs/examples/ur5.urdf: its joints' origin offsets
    /// are the error parameters) or a robot TOML file (its DH parameters). A robot file's
    /// poses are spread over its joint limits (at most +-180 deg) and kept where the tool
    /// point lies in the box, away from singularities; the plan file names the robot.
    #[arg(long, default_value = "puma600")]
    pub(super) robot: String,
    /// Half-width of the box (about --centre-m) the wrist positions are spread in, 0.01..=2 m.
    #[arg(long = "half-extent-m", alias = "half-extent", default_value_t = DEFAULT_HALF_EXTENT_M)]
    pub(super) half_extent: f64,
    #[command(flatten)]
    pub(super) sensor: SensorArgs,
    /// Tabulate predicted accuracy over 8-40 poses x 5-160 s instead of writing one plan (with
    /// --settle-s, --move-s and the sensor options; --poses, --dwell-s and --out do not apply).
    #[arg(long, conflicts_with_all = ["poses", "dwell", "out"])]
    pub(super) design: bool,
    /// With --design: the largest acceptable sd of p1..p3, mm.
    #[arg(long, default_value_t = 0.067)]
    pub(super) target_std_length_mm: f64,
    /// With --design: the largest acceptable sd of p4..p6, deg.
    #[arg(long, default_value_t = 0.0067)]
    pub(super) target_std_angle_deg: f64,
    /// Write the plan (TOML) here, atomically.
    #[arg(long, value_name = "PLAN.toml")]
    pub(super) out: Option<PathBuf>,
    /// JSON output.
    #[arg(long)]
    pub(super) json: bool,
}

pub(super) fn check_range(name: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<()> {
    if !(v.is_finite() && v >= lo && v <= hi) {
        bail!(
            "{name} = {} is outside the accepted range [{lo}, {hi}] {unit}",
            short_number(v)
        );
    }
    Ok(())
}

/// The checks of the plan's size and timing options.
fn check_plan_args(a: &PlanArgs) -> Result<()> {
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
    check_range("--move-s", a.move_s, 0.0, 3600.0, "s")
}

pub(super) fn spread_plan(a: &PlanArgs, sensor: &Sensor) -> Result<CalibrationPlan> {
    check_plan_args(a)?;
    Ok(CalibrationPlan::spread(
        &Puma600::nominal(),
        &sensor.layout,
        a.poses,
        a.dwell,
        &spread_options(a, sensor)?,
    )?)
}

/// A plan for any robot (`RobotPlan::spread` with the box and timing of the options).
pub(super) fn spread_robot_plan(
    a: &PlanArgs,
    robot: &CalibrationRobot,
    sensor: &Sensor,
) -> Result<RobotPlan> {
    if let CalibrationRobot::Puma600(_) = robot {
        return Ok(RobotPlan::from(spread_plan(a, sensor)?));
    }
    check_plan_args(a)?;
    let options = RobotSpreadOptions {
        spread: spread_options(a, sensor)?,
        ..RobotSpreadOptions::default()
    };
    Ok(RobotPlan::spread(
        robot,
        &sensor.layout,
        a.poses,
        a.dwell,
        &options,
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

pub(super) fn run(a: PlanArgs) -> Result<()> {
    let sensor = a.sensor.sensor()?;
    let layout = &sensor.layout;
    let handling: AtmosphereHandling = a.sensor.atmosphere();
    let robot = read_calibration_robot(&a.robot)?;
    if !matches!(robot, CalibrationRobot::Puma600(_)) {
        if a.design {
            bail!(
                "--design tabulates the PUMA 600's p1..p6; for --robot {} plan one --poses and \
                 --dwell-s at a time",
                a.robot
            );
        }
        return run_any(&a, &robot, &sensor, handling);
    }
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
        let shortest = DESIGN_DWELLS_S[0];
        if !(a.settle.is_finite() && a.settle >= 0.0 && a.settle < shortest) {
            bail!(
                "--settle-s = {} is outside the accepted range [0, {shortest}) s with --design \
                 (below the shortest tabulated stand-still)",
                a.settle,
            );
        }
        check_range("--move-s", a.move_s, 0.0, 3600.0, "s")?;
        let report = DesignReport::new(
            &nominal,
            layout,
            handling,
            &spread_options(&a, &sensor)?,
            a.target_std_length_mm,
            a.target_std_angle_deg,
        )?;
        if a.json {
            return print_json_flagged(&report);
        }
        out!("{}", flagged(&report))?;
        return Ok(());
    }
    let plan = spread_plan(&a, &sensor)?;
    let mut report = PlanReport::new(&nominal, layout, plan, handling)?;
    if let Some(path) = &a.out {
        let file = a.sensor.plan_file(report.plan.clone(), &sensor.recorded);
        let text = file.to_text().context("serializing the plan")?;
        write_atomically(path, text.as_bytes())?;
        crate::output_file::report_written(path);
        report.saved = true;
    }
    if a.json {
        return print_json_flagged(&report);
    }
    out!("{}", flagged(&report))?;
    Ok(())
}

/// `plan --robot FILE`: the plan of any robot with its identified parameters' predicted sd.
fn run_any(
    a: &PlanArgs,
    robot: &CalibrationRobot,
    sensor: &Sensor,
    handling: AtmosphereHandling,
) -> Result<()> {
    let plan = spread_robot_plan(a, robot, sensor)?;
    let report = RobotPlanReport::new(robot, &sensor.layout, plan, handling)?;
    if let Some(path) = &a.out {
        let file = a
            .sensor
            .plan_file(report.plan.clone(), &sensor.recorded)
            .for_robot(&a.robot);
        let text = file.to_text().context("serializing the plan")?;
        write_atomically(path, text.as_bytes())?;
        crate::output_file::report_written(path);
    }
    if a.json {
        return print_json_flagged(&report);
    }
    out!("{}", flagged(&report))?;
    if a.out.is_none() {
        outln!("(use --out PLAN.toml to save the poses)")?;
    }
    Ok(())
}

/// Reads the plan file at `path` for `robot` ([`parse_robot_plan`]: every error located).
pub(super) fn read_robot_plan_file(
    path: &Path,
    robot: &CalibrationRobot,
) -> Result<PlanOf<RobotPlan>> {
    let text = read_text_file(path, MAX_FILE_BYTES).context("reading the plan")?;
    Ok(parse_robot_plan(&text, &path.display().to_string(), robot)?)
}
