//! `ultrapose calibrate-robot solve`: estimate kinematic parameters (Table 8.2's p1..p6 or
//! every DH parameter, optionally the sensor frame) from a file of rows
//! (`ultrapose_installation::robot_calibration::solve_rows`), with the fit's assessment.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use ultrapose_installation::robot_calibration::{
    ModelKind, ParsedRows, SolveOptions, calibration_model,
};

use crate::files::read_calibration_robot;
use crate::flag_names::flagged;
use crate::output::print_json_flagged;
use crate::output_file::{MAX_DATA_FILE_BYTES, read_text_file};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Model {
    /// p1..p6 of thesis Table 8.2 (PUMA 600 only).
    Table82,
    /// Additive errors of all DH parameters (alpha, a, d, theta) of every link.
    Dh,
    /// Offsets of every URDF joint origin (x, y, z, roll, pitch, yaw; URDF robots only): what
    /// `simulate --robot ROBOT.urdf` perturbs. Use with --fix-unidentifiable.
    Origin,
}

impl From<Model> for ModelKind {
    fn from(m: Model) -> Self {
        match m {
            Model::Table82 => ModelKind::Table82,
            Model::Dh => ModelKind::Dh,
            Model::Origin => ModelKind::Origin,
        }
    }
}

#[derive(Debug, Args)]
pub(super) struct SolveArgs {
    /// Measured rows (CSV, see the examples).
    #[arg(long = "input", alias = "data", value_name = "ROWS.csv")]
    data: PathBuf,
    /// `puma600`, a robot TOML file (its nominal model is calibrated; e.g.
    /// docs/examples/robot-dh-4link.toml, whose joint 3 is prismatic: column q3_m) or a URDF
    /// (e.g. docs/examples/ur5.urdf).
    #[arg(long, default_value = "puma600")]
    robot: String,
    /// Parameter set (default: table82 for puma600, dh for a robot TOML file, origin for a
    /// URDF).
    #[arg(long, value_enum)]
    model: Option<Model>,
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

pub(super) fn run(a: SolveArgs) -> Result<()> {
    let nominal = read_calibration_robot(&a.robot)?;
    let options = SolveOptions {
        model: a.model.map(ModelKind::from),
        sensor_frame: a.sensor_frame,
        fix_unidentifiable: a.fix_unidentifiable,
        scale_by_chi_square: a.scale_by_chi_square,
    };
    // The parameter set for the robot first: a wrong one fails before the rows are read.
    let kind = options.model.unwrap_or(ModelKind::default_for(&nominal));
    calibration_model(&nominal, &a.robot, kind, a.sensor_frame)?;
    // As the other readers do, a byte-order mark (a spreadsheet's "CSV UTF-8") is dropped.
    let text = read_text_file(&a.data, MAX_DATA_FILE_BYTES).context("reading --input")?;
    let rows = ParsedRows::parse(
        &text,
        &a.data.display().to_string(),
        &nominal,
        a.sensor_frame,
    )?;
    for w in &rows.warnings {
        errln!("warning: {}", flagged(w));
    }
    let report = rows.solve(&nominal, &a.robot, &options)?;
    for w in &report.assessment.warnings {
        errln!("warning: {}", flagged(w));
    }
    if a.json {
        return print_json_flagged(&report);
    }
    out!("{}", flagged(&report))?;
    Ok(())
}
