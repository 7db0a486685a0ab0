//! `ultrapose calibrate-robot`: kinematic calibration of a robot with the ultrasound sensor
//! (thesis Ch. 1, Sec. 7.3): design a plan of stand-still poses, simulate it, solve for the
//! kinematic parameters from a CSV of (joints, measured position, covariance) rows, or turn a
//! recorded run into such rows. The work is `ultrapose_installation::robot_calibration` and
//! `ultrapose_sim::robot_calibration`; these files parse the arguments and print.
//!
//! | file | subcommand |
//! | --- | --- |
//! | `sensor` | the sensor options every subcommand shares (`--mics`, `--noise`, `--atmosphere`, ...) |
//! | `plan` | `plan` (and the plan file read back) |
//! | `simulate` | `simulate` |
//! | `errors` | `simulate --errors`: the simulated robot's kinematic errors |
//! | `solve` | `solve` |
//! | `rows` | `rows` |

use anyhow::Result;
use clap::{Args, Subcommand};

mod errors;
mod plan;
mod rows;
mod sensor;
mod simulate;
mod solve;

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
    Plan(plan::PlanArgs),
    /// Execute a plan on a simulated robot with the full sensor model and fit p1..p6.
    #[command(after_help = "Examples:\n  \
        ultrapose calibrate-robot simulate --plan plan.toml --errors kp1 --seed 3 --out rows.csv\n  \
        ultrapose calibrate-robot simulate --plan plan.toml --errors 0.1,0,0,0,0.01,0 --json\n  \
        ultrapose calibrate-robot simulate --plan plan.toml --errors kp1 --out rows.csv --record robot-rec")]
    Simulate(simulate::SimulateArgs),
    /// Estimate kinematic parameters from a CSV of measured rows.
    #[command(after_help = "Examples:\n  \
        ultrapose calibrate-robot solve --input rows.csv --json\n  \
        ultrapose calibrate-robot solve --input rows.csv --model dh --fix-unidentifiable\n  \
        ultrapose calibrate-robot solve --robot docs/examples/robot-dh-4link.toml --input dh-rows.csv\n\n\
        ROWS.csv: see `ultrapose calibrate-robot --help`.")]
    Solve(solve::SolveArgs),
    /// Turn a recorded calibration run (readings and joint log) into the rows of `solve`:
    /// find the stand-stills, average each microphone's TOFs, fix the positions.
    Rows(rows::RowsArgs),
}

/// Runs the subcommand.
pub fn run(args: CalibrateRobotArgs) -> Result<()> {
    match args.command {
        CalibrateRobotCommand::Plan(a) => plan::run(a),
        CalibrateRobotCommand::Simulate(a) => simulate::run(a),
        CalibrateRobotCommand::Solve(a) => solve::run(a),
        CalibrateRobotCommand::Rows(a) => rows::run(a),
    }
}
