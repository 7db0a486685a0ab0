//! `ultrapose calibrate-robot simulate`: execute a plan on a simulated robot (the PUMA 600 or
//! any robot of `--robot FILE`) with the full sensor model
//! (`ultrapose_sim::robot_calibration`), fit its error parameters (p1..p6 of the PUMA 600) and,
//! with `--record`, write the run as a real one would be recorded.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use ultrapose_installation::robot_calibration::joint_kinds;
use ultrapose_installation::robot_calibration::{
    AtmosphereHandling, CalibrationRobot, PlanOf, PlanRecording, PlanSensor, RobotPlan,
    RobotPoseMeasurement, SensorLayout, check_reference_mode, fit_simulation, rows_csv,
    simulate_poses,
};
use ultrapose_kinematics::JointKind;
use ultrapose_kinematics::calibration::{CalibrationOptions, Observation};

use super::errors::robot_errors;
use super::plan::{PlanArgs, read_robot_plan_file, spread_robot_plan};
use super::sensor::{DEFAULT_HALF_EXTENT_M, SensorArgs};
use crate::files::read_calibration_robot;
use crate::flag_names::flagged;
use crate::output::print_json_flagged;
use crate::output_file::{OutputDir, check_not_an_input, write_atomically};
use crate::progress::Progress;

#[derive(Debug, Args)]
pub(super) struct SimulateArgs {
    /// The plan (from `plan --out`); without it, a spread plan with the defaults of `plan`.
    /// The plan file holds its sensor, so --centre-m, --mics and --reference do not apply.
    #[arg(long, value_name = "PLAN.toml", conflicts_with_all = ["centre", "mics", "reference"])]
    plan: Option<PathBuf>,
    /// The robot: `puma600`, a URDF or a robot TOML file (as for `plan --robot`; a plan file
    /// made for a robot file needs the same --robot).
    #[arg(long, default_value = "puma600")]
    robot: String,
    /// Kinematic errors of the simulated robot. PUMA 600: kp1, kp2 (Table 8.2), none, or six
    /// numbers p1..p6 in mm, mm, mm, deg, deg, deg. A robot file: none, one number per error
    /// parameter (in the order `plan --robot FILE --json` lists them), or NAME=VALUE pairs
    /// (e.g. `joints[1].x=0.2,joints[2].yaw=-0.02`), lengths in mm and angles in deg, the
    /// others 0 [default: kp1 for the PUMA 600, none for a robot file].
    #[arg(long, allow_hyphen_values = true)]
    errors: Option<String>,
    /// Fix at 0 the error parameters the poses cannot identify instead of failing (as for
    /// `solve`; a URDF's six origin offsets per joint are more than tool positions identify).
    #[arg(long)]
    fix_unidentifiable: bool,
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
    /// Also write a log for 3-D viewers here (MCAP, for Foxglove and rerun): the poses with
    /// the arm at their joints, the measured fixes with their covariance, the true
    /// positions and the fit's report.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// JSON output.
    #[arg(long)]
    json: bool,
}

pub(super) fn run(mut a: SimulateArgs) -> Result<()> {
    if let (Some(out), Some(plan)) = (&a.out, &a.plan) {
        check_not_an_input("--out", out, &[("--plan", plan)])?;
    }
    if let Some(m) = &a.mcap {
        let mut inputs: Vec<(&str, &Path)> = Vec::new();
        if let Some(p) = &a.plan {
            inputs.push(("--plan", p));
        }
        if let Some(o) = &a.out {
            inputs.push(("--out", o));
        }
        check_not_an_input("--mcap", m, &inputs)?;
    }
    let nominal = read_calibration_robot(&a.robot)?;
    let (plan, layout, recorded) = match a.plan.clone() {
        Some(p) => {
            let PlanOf {
                plan,
                sensor: recorded,
                settings,
            } = read_robot_plan_file(&p, &nominal)?;
            if let Some(planned) = &settings.robot
                && *planned != a.robot
            {
                errln!(
                    "warning: {} was planned for --robot {planned}; simulating --robot {}",
                    p.display(),
                    a.robot
                );
            }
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
                robot: a.robot.clone(),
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
                spread_robot_plan(&defaults, &nominal, &sensor)?,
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
    let truth_p = robot_errors(a.errors.as_deref(), &nominal)?;
    let generic = plan;
    let handling: AtmosphereHandling = a.sensor.atmosphere();
    let mut recording = a.record.as_ref().map(|_| PlanRecording::default());
    let progress = Progress::spinner("simulating the calibration run");
    let meas = simulate_poses(
        &nominal,
        &truth_p,
        &layout,
        &generic,
        handling,
        a.seed,
        recording.as_mut(),
    );
    if let Some(p) = &progress {
        p.finish();
    }
    let meas = meas?;
    if let (Some(dir), Some(rec)) = (&a.record, &recording) {
        let files = RecordedRun {
            robot: &nominal,
            plan: &generic,
            recorded: &recorded,
            layout: &layout,
            rec,
            meas: &meas,
        };
        write_plan_recording(dir, &files, &a)?;
        crate::output_file::report_written(dir);
    }
    if let Some(path) = &a.out {
        let rows: Vec<Observation> = meas.iter().map(|m| m.observation()).collect();
        write_atomically(path, rows_csv(&rows, nominal.joint_count()).as_bytes())?;
        crate::output_file::report_written(path);
    }
    let options = CalibrationOptions {
        fix_unidentifiable: a.fix_unidentifiable,
        ..CalibrationOptions::default()
    };
    let report = fit_simulation(&nominal, &truth_p, &meas, &generic, a.seed, &options)?;
    for w in &report.fit.assessment.warnings {
        errln!("warning: {}", flagged(w));
    }
    if let Some(path) = &a.mcap {
        crate::mcap_output::write_log(path, |file| {
            ultrapose_mcap::simulation_calibration_log(
                file, &layout, &nominal, &generic, &meas, &report,
            )
        })?;
    }
    if a.json {
        return print_json_flagged(&report);
    }
    out!("{}", flagged(&report))?;
    Ok(())
}

/// What `simulate --record DIR` writes down: the robot, the plan and its sensor, the
/// readings and the executed poses.
struct RecordedRun<'a> {
    robot: &'a CalibrationRobot,
    plan: &'a RobotPlan,
    recorded: &'a PlanSensor,
    layout: &'a SensorLayout,
    rec: &'a PlanRecording,
    meas: &'a [RobotPoseMeasurement],
}

/// Writes the files of `simulate --record DIR` (see the option), each atomically.
fn write_plan_recording(dir: &Path, run_files: &RecordedRun<'_>, a: &SimulateArgs) -> Result<()> {
    let RecordedRun {
        robot,
        plan,
        recorded,
        layout,
        rec,
        meas,
    } = *run_files;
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
    let kinds = joint_kinds(robot);
    let mut joints = String::from("time_s");
    for (j, kind) in kinds.iter().enumerate() {
        let unit = if *kind == JointKind::Prismatic {
            "m"
        } else {
            "rad"
        };
        let _ = write!(joints, ",q{}_{unit}", j + 1);
    }
    joints.push('\n');
    for (t, q) in plan.joint_log(plan.sample_rate_hz) {
        let _ = write!(joints, "{t:?}");
        for v in &q {
            let _ = write!(joints, ",{v:?}");
        }
        joints.push('\n');
    }
    write_atomically(&out.path().join("joints.csv"), joints.as_bytes())?;
    let mut plan_file = a.sensor.plan_file(plan.clone(), recorded);
    if !matches!(robot, CalibrationRobot::Puma600(_)) {
        plan_file = plan_file.for_robot(&a.robot);
    }
    let plan_text = plan_file.to_text().context("serializing the plan")?;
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
    // A robot file: `rows` and `solve` need it too.
    let (robot_arg, fit_arg) = match robot {
        CalibrationRobot::Puma600(_) => (String::new(), ""),
        CalibrationRobot::Urdf(_) => (format!(" --robot {}", a.robot), " --fix-unidentifiable"),
        CalibrationRobot::Dh(_) => (format!(" --robot {}", a.robot), ""),
    };
    let readme = format!(
        "# A simulated robot calibration run\n\n\
         Written by `ultrapose calibrate-robot simulate --record` (seed {seed}, errors {errors}, \
         noise {noise}): {poses} poses x {dwell} s. The readings are made in the averaging \
         windows (after {settle} s of settling); `truth.csv` holds each pose's true position.\n\n\
         ```sh\nultrapose calibrate-robot rows{robot_arg} --mics {d}/mics.toml{reference} --input {d}/run.csv \\\n  \
         --joints {d}/joints.csv --plan {d}/plan.toml --settle-s {settle} {noise} \\\n  \
         --atmosphere {atmosphere} --out {d}/rows.csv\n\
         ultrapose calibrate-robot solve{robot_arg} --input {d}/rows.csv{fit_arg}\n```\n",
        seed = a.seed,
        errors = a.errors.as_deref().unwrap_or(match robot {
            CalibrationRobot::Puma600(_) => "kp1",
            _ => "none",
        }),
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
