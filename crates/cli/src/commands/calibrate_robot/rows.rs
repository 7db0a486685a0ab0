//! `ultrapose calibrate-robot rows`: a recorded calibration run (the readings of the moving
//! and reference senders, and the robot's joint log) to the rows of `calibrate-robot solve`
//! (thesis Sec. 7.3), as `calibrate-robot simulate` makes them from a simulated run. The
//! work is `ultrapose_installation::robot_calibration::rows_from_recording` (its docs say
//! how); this file parses the arguments, opens the files and prints.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use ultrapose_ingest::setup::Mics;
use ultrapose_ingest::{Format, PrototypeReader, SkipCounts};
use ultrapose_installation::robot_calibration::{
    AtmosphereHandling, CalibrationRows, JointLog, ReferenceAtmosphere, RowsOptions,
    StandStillOptions, StandStillReport, check_reference_mode, rows_csv, rows_from_recording_of,
};
use ultrapose_installation::{Installation, InstallationError, Measurements, TrackingOptions};
use ultrapose_turbulence::realize::NoiseSet;

use super::plan::read_robot_plan_file;
use super::sensor::atmosphere_parser;
use crate::flag_names::flagged;
use crate::output::print_json_flagged;
use crate::output_file::{check_not_an_input, write_atomically};

/// Arguments of `ultrapose calibrate-robot rows`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    ultrapose calibrate-robot rows --mics mics.toml --reference ref.toml --input run.csv \\\n      \
      --joints joints.csv --plan plan.toml --out rows.csv\n  \
    ultrapose calibrate-robot solve --input rows.csv\n\n\
    The joint log (CSV time_s,q1_rad,q2_rad,q3_rad, as for `track --joints`, at any rate) and\n\
    the readings share one clock. A stand-still is a run of joint samples within\n\
    --joint-tolerance-deg of its first on every joint, without a gap above 1 s, lasting at\n\
    least --min-dwell-s; readings outside the stand-stills' windows are not used. The input's\n\
    temperature_c readings are not used (the atmosphere is MICS.toml's, corrected by the\n\
    reference senders). The covariance of each row is that of the dwell average under the\n\
    --noise model (Table 8.3's NC1 by default), or under the room's fitted model with\n\
    --noise-model NOISE.toml (from `noise fit --out`); if `solve` finds the rows' chi-square\n\
    implausible, the real noise differs (solve --scale-by-chi-square rescales it).")]
pub struct RowsArgs {
    /// Microphone positions and atmosphere (MICS.toml).
    #[arg(long, value_name = "MICS.toml")]
    mics: PathBuf,
    /// Reference senders (REF.toml): their names in the input and positions. Needed by
    /// --atmosphere kriging (the default) and inverse-speed.
    #[arg(long, value_name = "REF.toml")]
    reference: Option<PathBuf>,
    /// The readings of the calibration run (a file: CSV, JSON lines or prototype).
    #[arg(long, value_name = "FILE")]
    input: PathBuf,
    /// Prototype format only: the reference sender's file (the first sender of REF.toml).
    #[arg(long, value_name = "FILE")]
    reference_input: Option<PathBuf>,
    /// Input format (default: from the extension: .csv, .jsonl/.ndjson, .dat/.txt = prototype).
    #[arg(long, value_parser = ["prototype", "csv", "jsonl"])]
    format: Option<String>,
    /// Prototype files only: their sample period, s (their times are k x this).
    #[arg(long, default_value_t = 0.02)]
    sample_period_s: f64,
    /// Name of the moving sender in the input (default: the first sender that is not a
    /// reference).
    #[arg(long)]
    sender: Option<String>,
    /// The robot's joint log (CSV time_s,q1_rad,q2_rad,q3_rad; for a robot file one column
    /// per joint, `q<j>_m` for a prismatic joint).
    #[arg(long, value_name = "JOINTS.csv")]
    joints: PathBuf,
    /// The robot: `puma600`, a URDF or a robot TOML file (as for `plan --robot`): its joint
    /// count, the nominal positions the fixes are checked against and the plan's poses.
    #[arg(long, default_value = "puma600")]
    robot: String,
    /// The executed plan (from `calibrate-robot plan`): each stand-still is matched to its
    /// pose, and a pose without a stand-still (or the other way round) is warned about.
    #[arg(long, value_name = "PLAN.toml")]
    plan: Option<PathBuf>,
    /// Time discarded at the start of each stand-still, s, in [0, --min-dwell-s).
    #[arg(long = "settle-s", alias = "settle", default_value_t = 2.0)]
    settle: f64,
    /// Shortest stand-still used, s (including --settle-s), up to 3600 s.
    #[arg(long = "min-dwell-s", alias = "min-dwell", default_value_t = 5.0)]
    min_dwell: f64,
    /// Largest joint motion within a stand-still, deg, in (0, 5].
    #[arg(long, default_value_t = 0.005)]
    joint_tolerance_deg: f64,
    /// Noise model of the rows' covariance: nc1 or nc2 (Table 8.3) [default: nc1].
    #[arg(long)]
    noise: Option<String>,
    /// The room's turbulence model (NOISE.toml from `noise fit --out`,
    /// docs/formats-acoustics.md) for the rows' covariance instead of --noise: the averaging
    /// factor of its time model over each window, its space model and its white parts.
    /// Not together with --noise.
    #[arg(long, value_name = "NOISE.toml")]
    noise_model: Option<PathBuf>,
    /// How the reference senders are used (as for plan and simulate).
    #[arg(long, value_parser = atmosphere_parser(), default_value_t = AtmosphereHandling::ReferenceKriging)]
    atmosphere: AtmosphereHandling,
    /// A stand-still whose fix is farther than this from the nominal forward kinematics of
    /// its joints, or whose readings move by more than this (as a range) within its window,
    /// gives no row, mm, in (0, 1000]: the arm's kinematic errors are millimetres, so such a
    /// fix belongs to other joints (a clock offset between the readings and the joint log, a
    /// joint log of another run, microphones not in the robot's base frame).
    #[arg(long, default_value_t = 50.0, value_name = "MM")]
    nominal_tolerance_mm: f64,
    /// Skip invalid records (counted) instead of stopping at the first.
    #[arg(long)]
    skip_invalid: bool,
    /// Write the rows (CSV for `solve`) here, atomically.
    #[arg(long, value_name = "ROWS.csv")]
    out: PathBuf,
    /// Also write a log for 3-D viewers here (MCAP, for Foxglove and rerun): the
    /// stand-stills with the arm at their joints, the fixes with their covariance, the
    /// warnings and the summary.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// JSON summary on standard output.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    rows: usize,
    stand_stills: &'a [StandStillReport],
    /// Records of the moving sender outside every stand-still window.
    moving_records_outside: u64,
    /// Records of senders that are neither the moving one nor a reference.
    other_sender_records: u64,
    skipped: SkipCounts,
    /// The reference modes: the atmosphere the reference sender shows (mean over the rows)
    /// against MICS.toml's, at MICS.toml's atmosphere reference point.
    reference_atmosphere: Option<&'a ReferenceAtmosphere>,
    warnings: Vec<String>,
}

/// Runs the subcommand.
pub(super) fn run(a: RowsArgs) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![
        ("--mics", a.mics.as_path()),
        ("--input", a.input.as_path()),
        ("--joints", a.joints.as_path()),
    ];
    for (flag, p) in [
        ("--reference", &a.reference),
        ("--reference-input", &a.reference_input),
        ("--plan", &a.plan),
        ("--noise-model", &a.noise_model),
    ] {
        if let Some(p) = p {
            inputs.push((flag, p.as_path()));
        }
    }
    check_not_an_input("--out", &a.out, &inputs)?;
    if let Some(m) = &a.mcap {
        inputs.push(("--out", a.out.as_path()));
        check_not_an_input("--mcap", m, &inputs)?;
    }
    check_reference_mode(
        a.reference.is_some(),
        a.atmosphere,
        "this run",
        "give its reference senders with --reference REF.toml",
    )?;
    let stand_still = stand_still_options(&a)?;
    let t = a.nominal_tolerance_mm;
    if !(t.is_finite() && t > 0.0 && t <= 1000.0) {
        bail!("--nominal-tolerance-mm = {t} is outside the accepted range (0, 1000] mm");
    }
    if let (Some(n), Some(m)) = (&a.noise, &a.noise_model) {
        bail!(
            "--noise {n} and --noise-model {} both give the rows' noise model; give one: \
             --noise nc1|nc2 for a Table 8.3 set, --noise-model for a fitted room",
            m.display()
        );
    }
    let noise_name = a.noise.as_deref().unwrap_or("nc1");
    let noise = NoiseSet::by_name(noise_name).with_context(|| {
        format!("--noise {noise_name:?} is not a noise set (accepted: nc1, nc2)")
    })?;
    let installation =
        Installation::from_files(&a.mics, a.reference.as_deref(), a.noise_model.as_deref())?;
    let robot = crate::files::read_calibration_robot(&a.robot)?;
    let plan = a
        .plan
        .as_deref()
        .map(|p| read_robot_plan_file(p, &robot))
        .transpose()?;
    let joints = JointLog::read_for(&a.joints, &robot)?;
    let format = format_of(&a)?;
    if a.reference_input.is_some() && format != Format::Prototype {
        bail!("--reference-input is for prototype files; csv and jsonl name the sender per record");
    }
    let reading = TrackingOptions {
        sender: a.sender.clone(),
        sample_period_s: a.sample_period_s,
        skip_invalid: a.skip_invalid,
        ..TrackingOptions::default()
    };
    let recording = Measurements::open(&a.input, Some(format), &reading)?;
    let reference_recording = match &a.reference_input {
        None => None,
        Some(p) => {
            let r = installation
                .references
                .as_ref()
                .ok_or(InstallationError::ReferenceRecordingWithoutReferences)?;
            let f = File::open(p).with_context(|| format!("reading {}", p.display()))?;
            let source = PrototypeReader::new(
                BufReader::new(f),
                p.display().to_string(),
                r.names[0].clone(),
                0.0,
                a.sample_period_s,
                reading.reader_options(),
            )
            .map_err(|error| InstallationError::Input { error })?;
            Some(Measurements::from_source(
                Box::new(source),
                Format::Prototype,
            ))
        }
    };
    let options = RowsOptions {
        stand_still,
        nominal_tolerance_m: t * 1e-3,
        atmosphere: a.atmosphere,
        noise,
        sender: a.sender.clone(),
    };
    let result = rows_from_recording_of(
        &robot,
        &installation,
        recording,
        reference_recording,
        &joints,
        plan.as_ref().map(|p| &p.plan),
        &options,
    )?;
    write_atomically(&a.out, rows_text(&result, robot.joint_count()).as_bytes())?;
    crate::output_file::report_written(&a.out);
    let still_warnings: Vec<String> = result.stand_still_warnings.iter().map(flagged).collect();
    crate::output::print_warnings("stand-still warnings", &still_warnings);
    for w in &result.warnings {
        errln!("warning: {}", flagged(w));
    }
    // The summary keeps them all (it is one JSON document, not a screen).
    let warnings: Vec<String> = still_warnings
        .into_iter()
        .chain(result.warnings.iter().map(flagged))
        .collect();
    let summary = Summary {
        rows: result.rows.len(),
        stand_stills: &result.stand_stills,
        moving_records_outside: result.moving_records_outside,
        other_sender_records: result.other_sender_records,
        skipped: result.skipped,
        reference_atmosphere: result.reference_atmosphere.as_ref(),
        warnings,
    };
    if let Some(path) = &a.mcap {
        // The arm of --robot, drawn at the joint log's joints.
        let arm = ultrapose_mcap::calibration_arm(&robot);
        let (n, stills) = (summary.rows, summary.stand_stills.len());
        let text = format!("{n} rows from {stills} stand-stills");
        let source = a.input.display().to_string();
        crate::mcap_output::write_log(path, |file| {
            let (inst, sum) = (&installation, &summary);
            ultrapose_mcap::rows_log(file, inst, arm.as_ref(), &result, &source, sum, &text)
        })?;
    }
    if a.json {
        return print_json_flagged(&summary);
    }
    print_summary(&summary, &installation.microphones)?;
    Ok(())
}

fn stand_still_options(a: &RowsArgs) -> Result<StandStillOptions> {
    let t = a.joint_tolerance_deg;
    if !(t.is_finite() && t > 0.0 && t <= 5.0) {
        bail!("--joint-tolerance-deg = {t} is outside the accepted range (0, 5] deg");
    }
    if !(a.min_dwell.is_finite() && a.min_dwell > 0.0 && a.min_dwell <= 3600.0) {
        bail!(
            "--min-dwell-s = {} is outside the accepted range (0, 3600] s",
            a.min_dwell
        );
    }
    if !(a.settle.is_finite() && a.settle >= 0.0 && a.settle < a.min_dwell) {
        bail!(
            "--settle-s = {} is outside the accepted range [0, --min-dwell-s = {}) s",
            a.settle,
            a.min_dwell
        );
    }
    if !(a.sample_period_s.is_finite() && a.sample_period_s > 0.0 && a.sample_period_s <= 10.0) {
        bail!(
            "--sample-period-s = {} is outside the accepted range (0, 10] s",
            a.sample_period_s
        );
    }
    Ok(StandStillOptions {
        tolerance_rad: t.to_radians(),
        min_dwell_s: a.min_dwell,
        settle_s: a.settle,
        ..StandStillOptions::default()
    })
}

fn format_of(a: &RowsArgs) -> Result<Format> {
    if let Some(f) = &a.format {
        return Format::from_name(f).with_context(|| format!("unknown --format {f}"));
    }
    Format::from_extension(&a.input).with_context(|| {
        format!(
            "{}: cannot tell the format from the extension; give --format prototype|csv|jsonl",
            a.input.display()
        )
    })
}

/// ROWS.csv with one comment line per row naming its stand-still.
fn rows_text(result: &CalibrationRows, joints: usize) -> String {
    let mut out = String::from(
        "# ultrapose calibrate-robot rows from a recorded run: one row per stand-still\n",
    );
    for r in result.stand_stills.iter().filter(|r| r.status.is_row()) {
        out.push_str(&format!(
            "# stand-still {}: {:.3}-{:.3} s, window {:.1} s, readings {:?}, rejected {:?}\n",
            r.index, r.start_s, r.end_s, r.window_s, r.readings, r.rejected
        ));
    }
    out.push_str(&rows_csv(&result.rows, joints));
    out
}

fn print_summary(s: &Summary<'_>, mics: &Mics) -> Result<()> {
    outln!(
        "{} rows from {} stand-stills (microphones {})",
        s.rows,
        s.stand_stills.len(),
        mics.names.join(", ")
    )?;
    outln!(
        "  k   start_s     end_s  window_s  readings  rejected  x_mm        y_mm        z_mm        sd_mm (x y z)"
    )?;
    for r in s.stand_stills {
        let readings: usize = r.readings.iter().sum();
        let rejected: usize = r.rejected.iter().sum();
        match (r.position_m, r.std_m) {
            (Some(p), Some(sd)) => outln!(
                "{:3}  {:8.2}  {:8.2}  {:8.1}  {:8}  {:8}  {:10.4}  {:10.4}  {:10.4}  {:.4} {:.4} {:.4}",
                r.index,
                r.start_s,
                r.end_s,
                r.window_s,
                readings,
                rejected,
                p[0] * 1e3,
                p[1] * 1e3,
                p[2] * 1e3,
                sd[0] * 1e3,
                sd[1] * 1e3,
                sd[2] * 1e3
            )?,
            _ => outln!(
                "{:3}  {:8.2}  {:8.2}  {:8.1}  {:8}  {:8}  {}",
                r.index,
                r.start_s,
                r.end_s,
                r.window_s,
                readings,
                rejected,
                flagged(&r.status)
            )?,
        }
    }
    if s.moving_records_outside > 0 {
        outln!(
            "{} readings of the moving sender fell outside the stand-stills (moves, settling)",
            s.moving_records_outside
        )?;
    }
    Ok(())
}
