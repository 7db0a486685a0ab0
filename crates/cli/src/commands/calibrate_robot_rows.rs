//! `ultrapose calibrate-robot rows`: a recorded calibration run (the readings of the moving
//! and reference senders, and the robot's joint log) to the rows of `calibrate-robot solve`
//! (thesis Sec. 7.3), as `calibrate-robot simulate` makes them from a simulated run:
//!
//! 1. the stand-stills are the intervals in which the joints did not move
//!    ([`ultrapose_sim::stand_still`]); the first `--settle-s` seconds of each are discarded;
//! 2. each channel's readings in a stand-still's window are averaged after a median / MAD gate
//!    (echoes and wrong detections are left out and counted); counter readings are first
//!    freed of carrier slips against the window's median;
//! 3. the position is fixed from the averages with the reference sender's correction and the
//!    covariance of the dwell average under the noise model
//!    ([`ultrapose_sim::robot_calibration::fix_stand_still`]); a stand-still whose averages
//!    disagree (chi-square p-value below 1e-6) is refitted without the microphone that
//!    explains it (five or more microphones: the consistent refit; four: the one 3-microphone
//!    fix within 5 cm of the joints' nominal position), else reported;
//! 4. the fix is compared with the nominal forward kinematics of the stand-still's joints: a
//!    fix farther than `--nominal-tolerance-mm` (50 mm) from it, or a window whose readings
//!    move by more than that range (the median of the last third minus the first: the sender
//!    was at two places, e.g. a joint log offset by part of a pose period), gives no row; when
//!    no stand-still is left the command fails and says which stand-still's joints the fixes
//!    match (a clock offset, a joint log of another run, a frame mismatch).
//!
//! Limitation (counter input): a reading off by a whole number of carrier periods (25 us) is
//! a slip and is corrected; an echo delayed by nearly a whole number of periods (within the
//! gate, about 5 sd of the readings) is corrected like one and averaged in. TOF input has no
//! such ambiguity.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use nalgebra::{Point3, Vector3};
use serde::Serialize;
use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD};
use ultrapose_ingest::setup::{JointsReader, Mics, References, toml_number};
use ultrapose_ingest::{
    CountConverter, Format, InvalidPolicy, MeasurementSource, PrototypeReader, PrototypeTiming,
    ReaderOptions, SkipCounts, ValueKind,
};
use ultrapose_kinematics::Puma600;
use ultrapose_kinematics::calibration::Observation;
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, ChannelAverage, DwellNoiseModel, SensorLayout, StandStillAverages,
    StandStillFix, fix_stand_still_with,
};
use ultrapose_sim::stand_still::{
    JointSample, StandStill, StandStillOptions, find_stand_stills, median, outliers_at_an_end,
    robust_mean,
};
use ultrapose_turbulence::realize::NoiseSet;

use super::calibrate_robot::{
    Atmosphere, check_reference_mode, installation_layout, read_plan, rows_csv,
};
use super::locate::read_mics;
use super::track::{channel_microphones, read_references};
use crate::output::print_json;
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
    /// The robot's joint log (CSV time_s,q1_rad,q2_rad,q3_rad).
    #[arg(long, value_name = "JOINTS.csv")]
    joints: PathBuf,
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
    #[arg(long, value_enum, default_value_t = Atmosphere::Kriging)]
    atmosphere: Atmosphere,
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
    /// JSON summary on standard output.
    #[arg(long)]
    json: bool,
}

/// Most readings kept in memory for the averages (8 bytes each: 160 MB).
const MAX_STORED_READINGS: usize = 20_000_000;

/// A stand-still's readings that change by more than this within its window (median of the
/// last third minus the first), s, say the sender moved: 2 us is 0.7 mm of range, well above
/// the turbulence's drift over a window and far below a move's.
const DRIFT_WARNING_S: f64 = 2e-6;

/// A microphone with more than this share of its readings outside the gate is warned about.
const GATED_SHARE_WARNING: f64 = 0.05;

/// `k (a, b)` per stand-still `k` of (stand-still, item) pairs in stand-still order.
fn by_stand_still(items: &[(usize, String)]) -> Vec<String> {
    let mut out: Vec<(usize, Vec<&str>)> = Vec::new();
    for (k, item) in items {
        match out.last_mut() {
            Some((last, list)) if last == k => list.push(item),
            _ => out.push((*k, vec![item])),
        }
    }
    out.into_iter()
        .map(|(k, list)| format!("{k} ({})", list.join(", ")))
        .collect()
}

/// At most 8 items of `list`, then how many there are in all.
fn short_list(list: &[String]) -> String {
    if list.len() <= 8 {
        list.join(", ")
    } else {
        format!("{}, ... ({} in all)", list[..8].join(", "), list.len())
    }
}

/// The median of the last third of `values` (in time order) minus that of the first third,
/// s; `None` with fewer than 9 readings.
fn drift_within_window(values: &[f64]) -> Option<f64> {
    let n = values.len();
    if n < 9 {
        return None;
    }
    let mut first: Vec<f64> = values[..n / 3].to_vec();
    let mut last: Vec<f64> = values[n - n / 3..].to_vec();
    Some(median(&mut last)? - median(&mut first)?)
}

/// A plan pose matches a stand-still when every joint is within this, rad (0.5 deg).
const PLAN_MATCH_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// One stand-still's report.
#[derive(Debug, Serialize)]
struct StandStillReport {
    /// 0-based among the stand-stills found.
    index: usize,
    start_s: f64,
    end_s: f64,
    window_s: f64,
    q_rad: [f64; 3],
    /// The plan pose it matched (0-based), with --plan.
    plan_pose: Option<usize>,
    /// Readings averaged per microphone (moving sender).
    readings: Vec<usize>,
    /// Readings left out by the gate per microphone.
    rejected: Vec<usize>,
    /// Readings freed of a carrier slip per microphone (counter input).
    carrier_slips: Vec<usize>,
    /// Reference readings averaged (all channels).
    reference_readings: usize,
    /// `row` (written), or why not.
    status: String,
    position_m: Option<[f64; 3]>,
    std_m: Option<[f64; 3]>,
    chi_square: Option<f64>,
    degrees_of_freedom: Option<usize>,
    p_value: Option<f64>,
    /// A microphone left out because the fix was inconsistent with it (0-based).
    dropped_microphone: Option<usize>,
}

#[derive(Debug, Serialize)]
struct Summary {
    rows: usize,
    stand_stills: Vec<StandStillReport>,
    /// Records of the moving sender outside every stand-still window.
    moving_records_outside: u64,
    /// Records of senders that are neither the moving one nor a reference.
    other_sender_records: u64,
    skipped: SkipCounts,
    /// The reference modes: the atmosphere the reference sender shows (mean over the rows)
    /// against MICS.toml's, at MICS.toml's atmosphere reference point.
    reference_atmosphere: Option<ReferenceAtmosphere>,
    warnings: Vec<String>,
}

/// The atmosphere of the reference sender's readings against MICS.toml's.
#[derive(Debug, Serialize)]
struct ReferenceAtmosphere {
    reference_m: [f64; 3],
    /// Mean over the rows of the per-stand-still estimate.
    n_r_s_per_m: f64,
    n_grad_s_per_m2: f64,
    sound_speed_m_per_s: f64,
    mics_toml_n_r_s_per_m: f64,
    mics_toml_n_grad_s_per_m2: f64,
    mics_toml_sound_speed_m_per_s: f64,
}

/// MICS.toml's speed of sound is warned about when the reference sender's differs by more
/// than this, m/s (0.1 m/s is 0.17 degC; the per-stand-still estimate's noise is about
/// 0.01 m/s under NC1).
const SPEED_WARNING_M_PER_S: f64 = 0.1;
/// ... and its gradient by more than this, s/m^2 (0.09 1/s of speed per metre; the noise of
/// the per-stand-still estimate is about 2e-7 s/m^2).
const GRADIENT_WARNING_S_PER_M2: f64 = 1e-6;

/// The readings of one stand-still, per channel (moving sender: microphone `i`; reference
/// `j`: `m + j m + i`), as read (TOF without the hardware delay, or counter readings).
struct Buffers {
    values: Vec<Vec<f64>>,
}

/// Runs the subcommand.
pub fn run(a: RowsArgs) -> Result<()> {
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
    check_reference_mode(
        a.reference.is_some(),
        a.atmosphere,
        "this run",
        "give its reference senders with --reference REF.toml",
    )?;
    let options = stand_still_options(&a)?;
    let t = a.nominal_tolerance_mm;
    if !(t.is_finite() && t > 0.0 && t <= 1000.0) {
        bail!("--nominal-tolerance-mm = {t} is outside the accepted range (0, 1000] mm");
    }
    let nominal_tolerance_m = t * 1e-3;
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
    let room = a
        .noise_model
        .as_deref()
        .map(|p| {
            super::noise::read_noise_model(p)?
                .dwell()
                .with_context(|| format!("{}: the noise model", p.display()))
        })
        .transpose()?;
    let mics = read_mics(&a.mics)?;
    let refs = a.reference.as_deref().map(read_references).transpose()?;
    let centroid = Point3::from(
        mics.positions_m
            .iter()
            .fold(Vector3::zeros(), |s, p| s + p.coords)
            / mics.positions_m.len() as f64,
    );
    let layout = installation_layout(&mics, refs.as_ref(), noise, centroid);
    let handling: AtmosphereHandling = a.atmosphere.into();
    let plan = a
        .plan
        .as_deref()
        .map(read_plan)
        .transpose()?
        .map(|(p, _)| p);

    let joints = read_joints(&a.joints)?;
    let stills =
        find_stand_stills(&joints, &options).map_err(|e| anyhow!("{}: {e}", a.joints.display()))?;
    if stills.is_empty() {
        let span = joints
            .first()
            .zip(joints.last())
            .map(|(f, l)| format!(" over {} s to {} s", f.time_s, l.time_s))
            .unwrap_or_default();
        bail!(
            "{}: no stand-still in {} joint samples{span}: no run of samples stays within \
             --joint-tolerance-deg {} of its first for --min-dwell-s {} s (a coarser tolerance \
             or a shorter --min-dwell-s may find them)",
            a.joints.display(),
            joints.len(),
            a.joint_tolerance_deg,
            a.min_dwell
        );
    }

    let m = mics.names.len();
    let nref = refs.as_ref().map_or(0, |r| r.names.len());
    let mut buffers: Vec<Buffers> = stills
        .iter()
        .map(|_| Buffers {
            values: vec![Vec::new(); m * (1 + nref)],
        })
        .collect();
    let reader_options = ReaderOptions {
        policy: if a.skip_invalid {
            InvalidPolicy::Skip
        } else {
            InvalidPolicy::Reject
        },
        ..ReaderOptions::default()
    };
    let format = format_of(&a)?;
    if a.reference_input.is_some() && format != Format::Prototype {
        bail!("--reference-input is for prototype files; csv and jsonl name the sender per record");
    }
    let hd = mics.model.hardware_delay_s();
    let converter = CountConverter::prototype(hd).map_err(|e| anyhow!("{e}"))?;
    let mut collect = Collect {
        stills: &stills,
        buffers: &mut buffers,
        m,
        stored: 0,
        moving_outside: 0,
        other_senders: 0,
        moving: None,
        kind: ValueKind::TofS,
    };
    let skipped = {
        let f = File::open(&a.input).with_context(|| format!("reading {}", a.input.display()))?;
        let name = a.input.display().to_string();
        let timing = PrototypeTiming {
            sender: a.sender.clone().unwrap_or_else(|| "S1".into()),
            start_time_s: 0.0,
            sample_period_s: a.sample_period_s,
        };
        let mut source = ultrapose_ingest::open(
            format,
            BufReader::with_capacity(1 << 16, f),
            &name,
            reader_options,
            &timing,
        )
        .map_err(|e| anyhow!("{e}"))?;
        let channel_mic = channel_microphones(source.as_ref(), &mics, &a.mics, format)?;
        collect.read(
            source.as_mut(),
            &channel_mic,
            refs.as_ref(),
            a.sender.as_deref(),
            hd,
            None,
        )?;
        *source.skipped()
    };
    if let Some(p) = &a.reference_input {
        let r = refs
            .as_ref()
            .context("--reference-input needs --reference (its position)")?;
        let f = File::open(p).with_context(|| format!("reading {}", p.display()))?;
        let mut source = PrototypeReader::new(
            BufReader::new(f),
            p.display().to_string(),
            r.names[0].clone(),
            0.0,
            a.sample_period_s,
            reader_options,
        )
        .map_err(|e| anyhow!("{e}"))?;
        let channel_mic = channel_microphones(&source, &mics, &a.mics, Format::Prototype)?;
        collect.read(&mut source, &channel_mic, refs.as_ref(), None, hd, Some(0))?;
    }
    let kind = collect.kind;
    let (moving_outside, other_senders) = (collect.moving_outside, collect.other_senders);

    let nominal = Puma600::nominal();
    let mut warnings = Vec::new();
    // One per stand-still (a dropped microphone, no row): as many as the joint log has
    // stand-stills, so printed through the shared cap.
    let mut still_warnings: Vec<String> = Vec::new();
    let mut rows = Vec::new();
    let mut reports = Vec::new();
    let plan_match = plan.as_ref().map(|p| match_plan(p, &stills));
    // Signs of trouble collected over the stand-stills, warned about once each.
    let (mut drifting, mut gated) = (Vec::<(usize, String)>::new(), Vec::<(usize, String)>::new());
    let mut unchecked = Vec::new();
    let mut at_an_end: Vec<(usize, &str)> = Vec::new();
    let mut atmospheres: Vec<(f64, f64)> = Vec::new();
    // Stand-stills whose averages disagree (chi-square p-value below 1e-6).
    let mut disagree: Vec<String> = Vec::new();
    // Stand-stills refused against the nominal kinematics: (k, why), and for each fix that is
    // far from its own joints' nominal position the stand-still whose nominal position is
    // nearest to it.
    let mut far: Vec<(usize, String, Option<usize>)> = Vec::new();
    let nominal_positions: Vec<Point3<f64>> = stills
        .iter()
        .map(|s| nominal.forward(&Vector3::from(s.q_rad)))
        .collect();
    let range_tolerance_s = nominal_tolerance_m * layout.atmosphere.n_r_s_per_m;
    for (k, (still, buf)) in stills.iter().zip(&mut buffers).enumerate() {
        let mut largest_drift: Option<(usize, f64)> = None;
        let mut report = StandStillReport {
            index: k,
            start_s: still.start_s,
            end_s: still.end_s,
            window_s: still.window_s(),
            q_rad: still.q_rad,
            plan_pose: plan_match.as_ref().and_then(|m| m[k]),
            readings: vec![0; m],
            rejected: vec![0; m],
            carrier_slips: vec![0; m],
            reference_readings: 0,
            status: String::new(),
            position_m: None,
            std_m: None,
            chi_square: None,
            degrees_of_freedom: None,
            p_value: None,
            dropped_microphone: None,
        };
        let mut averages = StandStillAverages {
            window_s: still.window_s(),
            moving: vec![None; m],
            reference: vec![None; m * nref],
        };
        for (slot, values) in buf.values.iter_mut().enumerate() {
            let slips = if kind == ValueKind::Counts {
                free_of_slips(values, &converter)
            } else {
                0
            };
            if slot < m
                && let Some(d) = drift_within_window(values)
                && d.abs() > DRIFT_WARNING_S
            {
                drifting.push((k, format!("{} {:+.1} us", mics.names[slot], d * 1e6)));
                if largest_drift.is_none_or(|(_, l)| d.abs() > l.abs()) {
                    largest_drift = Some((slot, d));
                }
            }
            let ordered = (slot < m).then(|| values.clone());
            let Some(mean) = robust_mean(values, &options) else {
                continue;
            };
            let avg = ChannelAverage {
                tof_s: mean.mean_s,
                readings: mean.used,
            };
            if let Some(end) = ordered
                .as_deref()
                .and_then(|o| outliers_at_an_end(o, &mean))
            {
                at_an_end.push((k, end));
            }
            if slot < m
                && mean.rejected as f64 > GATED_SHARE_WARNING * (mean.used + mean.rejected) as f64
            {
                gated.push((
                    k,
                    format!(
                        "{} {:.0} %",
                        mics.names[slot],
                        100.0 * mean.rejected as f64 / (mean.used + mean.rejected) as f64
                    ),
                ));
            }
            if slot < m {
                report.readings[slot] = mean.used;
                report.rejected[slot] = mean.rejected;
                report.carrier_slips[slot] = slips;
                averages.moving[slot] = Some(avg);
            } else {
                report.reference_readings += mean.used;
                averages.reference[slot - m] = Some(avg);
            }
            values.clear();
            values.shrink_to_fit();
        }
        let prior = nominal_positions[k];
        if let Some((i, d)) = largest_drift.filter(|(_, d)| d.abs() > range_tolerance_s) {
            // The readings of one window at two places: the gate would average one of them
            // (the majority), which need not be this stand-still's.
            let why = format!(
                "its readings move within the window (microphone {} by {:+.1} us, {:.0} mm of \
                 range, above --nominal-tolerance-mm {}): the window holds readings of two \
                 places",
                mics.names[i],
                d * 1e6,
                d.abs() / layout.atmosphere.n_r_s_per_m * 1e3,
                a.nominal_tolerance_mm
            );
            report.status = format!("no row: {why}");
            far.push((
                k,
                format!(
                    "{k} (readings move {:.0} mm within the window)",
                    d.abs() / layout.atmosphere.n_r_s_per_m * 1e3
                ),
                None,
            ));
            reports.push(report);
            continue;
        }
        match fix_with_drop_one(
            &layout,
            handling,
            &averages,
            &prior,
            room.as_ref(),
            nominal_tolerance_m,
        ) {
            Ok((fix, _)) if (fix.position_m - prior).norm() > nominal_tolerance_m => {
                let distance = (fix.position_m - prior).norm();
                let nearest = nominal_positions
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != k)
                    .map(|(j, p)| (j, (fix.position_m - p).norm()))
                    .filter(|(_, d)| *d <= nominal_tolerance_m)
                    .min_by(|x, y| x.1.total_cmp(&y.1))
                    .map(|(j, _)| j);
                let why = format!(
                    "the fix ({:.1}, {:.1}, {:.1}) mm is {:.1} mm from the nominal position of \
                     its joints ({:.1}, {:.1}, {:.1}) mm, above --nominal-tolerance-mm {}{}",
                    fix.position_m.x * 1e3,
                    fix.position_m.y * 1e3,
                    fix.position_m.z * 1e3,
                    distance * 1e3,
                    prior.x * 1e3,
                    prior.y * 1e3,
                    prior.z * 1e3,
                    a.nominal_tolerance_mm,
                    nearest.map_or(String::new(), |j| format!(
                        "; it is at stand-still {j}'s nominal position"
                    ))
                );
                report.position_m = Some([fix.position_m.x, fix.position_m.y, fix.position_m.z]);
                report.status = format!("no row: {why}");
                far.push((
                    k,
                    match nearest {
                        Some(j) => format!("{k} ({:.0} mm off; at {j}'s)", distance * 1e3),
                        None => format!("{k} ({:.0} mm off)", distance * 1e3),
                    },
                    nearest,
                ));
            }
            Ok((fix, dropped)) => {
                let test = ChiSquareTest::new(fix.chi_square, fix.degrees_of_freedom);
                let c = fix.covariance_m2;
                report.position_m = Some([fix.position_m.x, fix.position_m.y, fix.position_m.z]);
                report.std_m = Some([c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt()]);
                report.chi_square = Some(fix.chi_square);
                report.degrees_of_freedom = Some(fix.degrees_of_freedom);
                report.p_value = test.map(|t| t.p_value);
                report.dropped_microphone = dropped;
                if let Some(i) = dropped {
                    still_warnings.push(format!(
                        "stand-still {k} ({:.1}-{:.1} s): microphone {} disagreed with the \
                         others (a dead, stuck or echoing receiver?); its average was left out",
                        still.start_s, still.end_s, mics.names[i]
                    ));
                }
                if fix.microphones.len() == 3 && m > 3 {
                    let silent: Vec<&str> = (0..m)
                        .filter(|i| !fix.microphones.contains(i))
                        .map(|i| mics.names[i].as_str())
                        .collect();
                    unchecked.push(format!("{k} (without {})", silent.join(", ")));
                }
                if test.is_some_and(|t| t.p_value < P_VALUE_THRESHOLD) {
                    disagree.push(format!(
                        "{k} (chi-square {:.1} on {} dof)",
                        fix.chi_square, fix.degrees_of_freedom
                    ));
                }
                report.status = "row".into();
                atmospheres.push((fix.n_r_s_per_m, fix.n_grad_s_per_m2));
                rows.push(Observation::new(
                    still.q_rad.to_vec(),
                    fix.position_m,
                    fix.covariance_m2,
                ));
            }
            Err(e) => {
                let heard = report.readings.iter().filter(|n| **n > 0).count();
                let hint = if heard == 0 {
                    " (no reading of the moving sender in its window: do the readings' and the \
                     joint log's clocks agree?)"
                } else {
                    ""
                };
                still_warnings.push(format!(
                    "stand-still {k} ({:.1}-{:.1} s): no row: {e}{hint}",
                    still.start_s, still.end_s
                ));
                report.status = format!("no row: {e}");
            }
        }
        reports.push(report);
    }
    if !far.is_empty() {
        let list: Vec<String> = far.iter().map(|(_, short, _)| short.clone()).collect();
        let diagnosis = offset_diagnosis(&far, &stills);
        let what = format!(
            "the fix is more than --nominal-tolerance-mm {} mm from the nominal forward \
             kinematics of the stand-still's joints, or its readings move more than that within \
             the window (\"at j's\": at stand-still j's nominal position)",
            a.nominal_tolerance_mm
        );
        // Most stand-stills at the wrong place: the run is misaligned, and the few rows
        // left are not to be trusted either.
        if 2 * far.len() > stills.len() {
            bail!(
                "{} of {} stand-stills are not where their joints put the sender: {}; {what}\
                 {diagnosis}. Check that the readings and the joint log share a clock (no \
                 offset between them), that --joints is this run's joint log, and that \
                 MICS.toml's microphones are in the robot's base frame; no rows written",
                far.len(),
                stills.len(),
                short_list(&list)
            );
        }
        warnings.push(format!(
            "stand-stills {} gave no row: {what}{diagnosis}",
            short_list(&list)
        ));
    }
    if !disagree.is_empty() {
        warnings.push(format!(
            "in stand-stills {} the microphones' averages disagree (p-value below \
             {P_VALUE_THRESHOLD:e}): a microphone position, an echo that lasted, a noise model \
             far from this room's, or {}; the rows are written",
            short_list(&disagree),
            atmosphere_cause(a.atmosphere)
        ));
    }
    let reference_atmosphere =
        (a.atmosphere != Atmosphere::Known && !atmospheres.is_empty()).then(|| {
            let n = atmospheres.len() as f64;
            let n_r = atmospheres.iter().map(|x| x.0).sum::<f64>() / n;
            let n_grad = atmospheres.iter().map(|x| x.1).sum::<f64>() / n;
            let prior = layout.atmosphere;
            ReferenceAtmosphere {
                reference_m: prior.reference_m.coords.into(),
                n_r_s_per_m: n_r,
                n_grad_s_per_m2: n_grad,
                sound_speed_m_per_s: 1.0 / n_r,
                mics_toml_n_r_s_per_m: prior.n_r_s_per_m,
                mics_toml_n_grad_s_per_m2: prior.n_grad_s_per_m2,
                mics_toml_sound_speed_m_per_s: 1.0 / prior.n_r_s_per_m,
            }
        });
    if let Some(r) = &reference_atmosphere {
        let dc = r.sound_speed_m_per_s - r.mics_toml_sound_speed_m_per_s;
        let dg = r.n_grad_s_per_m2 - r.mics_toml_n_grad_s_per_m2;
        if dc.abs() > SPEED_WARNING_M_PER_S || dg.abs() > GRADIENT_WARNING_S_PER_M2 {
            let p = r.reference_m;
            warnings.push(format!(
                "the reference sender's readings put the atmosphere at n_r = {:.6e} s/m \
                 ({:.3} m/s at height {} m), n_grad = {:.3e} s/m^2, but {} says {:.6e} s/m \
                 ({:.3} m/s), n_grad = {:.3e} s/m^2: the rows are corrected for it per \
                 stand-still (--atmosphere {}), but MICS.toml's atmosphere is off for \
                 --atmosphere known, `locate` and `track`; put the room's into MICS.toml \
                 ([inverse_speed] n_r_s_per_m = {}, n_grad_s_per_m2 = {}, reference_m = \
                 [{}, {}, {}]), or recalibrate with `calibrate-mics --estimate-gradient` \
                 (microphones calibrated with a constant speed in a room with a gradient are \
                 biased, which the reference sender does not correct)",
                r.n_r_s_per_m,
                r.sound_speed_m_per_s,
                p[2],
                r.n_grad_s_per_m2,
                a.mics.display(),
                r.mics_toml_n_r_s_per_m,
                r.mics_toml_sound_speed_m_per_s,
                r.mics_toml_n_grad_s_per_m2,
                match a.atmosphere {
                    Atmosphere::Kriging => "kriging",
                    Atmosphere::InverseSpeed => "inverse-speed",
                    Atmosphere::Known => "known",
                },
                toml_number(r.n_r_s_per_m),
                toml_number(r.n_grad_s_per_m2),
                toml_number(p[0]),
                toml_number(p[1]),
                toml_number(p[2])
            ));
        }
    }
    if !drifting.is_empty() {
        warnings.push(format!(
            "the moving sender's readings drift within the windows of stand-stills {} (median of \
             the last third minus the first, above {} us): the sender was not still, so the \
             readings' clock may be offset from the joint log's, or --settle-s is too short",
            short_list(&by_stand_still(&drifting)),
            DRIFT_WARNING_S * 1e6
        ));
    }
    at_an_end.dedup();
    if !at_an_end.is_empty() {
        let list: Vec<String> = at_an_end
            .iter()
            .map(|(k, e)| format!("{k} ({e})"))
            .collect();
        warnings.push(format!(
            "in stand-stills {} the readings outside the gate bunch at one end of the window: \
             the sender was still moving there, so the readings' clock is likely offset from \
             the joint log's (readings at the start: the readings' clock is ahead; at the end: \
             behind), or the arm settles longer than --settle-s",
            short_list(&list)
        ));
    }
    if !gated.is_empty() {
        warnings.push(format!(
            "more than {:.0} % of a microphone's readings were outside the gate in stand-stills \
             {} (echoes, or readings that move within the window)",
            GATED_SHARE_WARNING * 100.0,
            short_list(&by_stand_still(&gated))
        ));
    }
    if !unchecked.is_empty() {
        warnings.push(format!(
            "stand-stills {} are fixed from 3 microphones: nothing checks those rows (a \
             microphone heard nothing or was left out)",
            short_list(&unchecked)
        ));
    }
    if let (Some(p), Some(matched)) = (&plan, &plan_match) {
        plan_warnings(p.poses.len(), matched, &mut warnings);
    }
    let total_readings: usize = reports
        .iter()
        .map(|r| r.readings.iter().sum::<usize>())
        .sum();
    if total_readings == 0 {
        bail!(
            "{}: none of the moving sender's readings falls into the {} stand-stills of {} \
             ({:.1} s to {:.1} s): do the readings and the joint log share a clock?",
            a.input.display(),
            stills.len(),
            a.joints.display(),
            stills[0].start_s,
            stills[stills.len() - 1].end_s
        );
    }
    if rows.is_empty() {
        let shown = usize::try_from(crate::output::MAX_REPEATED_WARNINGS).unwrap_or(10);
        let mut why: Vec<String> = still_warnings
            .iter()
            .chain(&warnings)
            .take(shown)
            .cloned()
            .collect();
        let all = still_warnings.len() + warnings.len();
        if all > shown {
            why.push(format!("{} more not shown", all - shown));
        }
        bail!(
            "no stand-still gave a row (of {} in {}): {}",
            stills.len(),
            a.joints.display(),
            why.join("; ")
        );
    }
    write_atomically(&a.out, rows_text(&rows, &reports).as_bytes())?;
    crate::output_file::report_written(&a.out);
    crate::output::print_warnings("stand-still warnings", &still_warnings);
    for w in &warnings {
        errln!("warning: {w}");
    }
    // The summary keeps them all (it is one JSON document, not a screen).
    let warnings: Vec<String> = still_warnings.into_iter().chain(warnings).collect();
    let summary = Summary {
        rows: rows.len(),
        stand_stills: reports,
        moving_records_outside: moving_outside,
        other_sender_records: other_senders,
        skipped,
        reference_atmosphere,
        warnings,
    };
    if a.json {
        return print_json(&summary);
    }
    print_summary(&summary, &mics)?;
    Ok(())
}

/// The atmosphere as a cause of an implausible chi-square, with its remedy, by mode.
fn atmosphere_cause(atmosphere: Atmosphere) -> &'static str {
    match atmosphere {
        Atmosphere::Known => {
            "MICS.toml's atmosphere (a speed of sound that is off, a vertical gradient left \
             out: --atmosphere known corrects nothing; give the room's reference sender with \
             --reference and --atmosphere kriging, or calibrate the gradient with \
             `calibrate-mics --estimate-gradient`)"
        }
        Atmosphere::Kriging | Atmosphere::InverseSpeed => {
            "an atmosphere that (7.6) does not describe (the reference sender corrects the \
             speed of sound and its vertical gradient per stand-still, not a horizontal \
             gradient, wind or a heat source near the robot: check the room, or place the \
             reference sender nearer the poses)"
        }
    }
}

/// Which other stand-stills' nominal positions the far fixes are at, as a clock offset.
fn offset_diagnosis(far: &[(usize, String, Option<usize>)], stills: &[StandStill]) -> String {
    let shifts: Vec<(usize, usize)> = far
        .iter()
        .filter_map(|(k, _, j)| j.map(|j| (*k, j)))
        .collect();
    let Some(&(k0, j0)) = shifts.first() else {
        return String::new();
    };
    let step = j0 as i64 - k0 as i64;
    if shifts.iter().all(|(k, j)| *j as i64 - *k as i64 == step) {
        let dt: Vec<f64> = shifts
            .iter()
            .map(|(k, j)| stills[*j].start_s - stills[*k].start_s)
            .collect();
        let mean = dt.iter().sum::<f64>() / dt.len() as f64;
        let (ahead, verb) = if mean > 0.0 {
            ("ahead of", "subtract it from")
        } else {
            ("behind", "add it to")
        };
        format!(
            "; each of these {} fixes is at the nominal position of the stand-still {} {} in \
             the joint log: the joint log's clock is likely {ahead} the readings' by about \
             {:.1} s ({verb} the joint log's times; less when windows held readings of \
             two poses), or the joint log is another run's",
            shifts.len(),
            step.abs(),
            if step > 0 { "later" } else { "earlier" },
            mean.abs()
        )
    } else {
        String::new()
    }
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

fn read_joints(path: &Path) -> Result<Vec<JointSample>> {
    let f = File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let mut reader = JointsReader::new(BufReader::new(f), path.display().to_string())?;
    let mut out = Vec::new();
    let mut previous: Option<(u64, f64)> = None;
    while let Some(row) = reader.next_row()? {
        if let Some((line, t)) = previous
            && row.time_s < t
        {
            bail!(
                "{}:{}: time_s {} s is before line {line}'s {t} s; accepted: times in order",
                path.display(),
                row.line,
                row.time_s
            );
        }
        previous = Some((row.line, row.time_s));
        out.push(JointSample {
            time_s: row.time_s,
            q_rad: row.q_rad,
        });
    }
    Ok(out)
}

/// Sorting the readings into the stand-stills.
struct Collect<'a> {
    stills: &'a [StandStill],
    buffers: &'a mut [Buffers],
    m: usize,
    stored: usize,
    moving_outside: u64,
    other_senders: u64,
    /// The moving sender's index in the main source.
    moving: Option<usize>,
    kind: ValueKind,
}

impl Collect<'_> {
    /// The stand-still whose window holds `time_s`.
    fn still_at(&self, time_s: f64) -> Option<usize> {
        let k = self
            .stills
            .partition_point(|s| s.window_start_s <= time_s)
            .checked_sub(1)?;
        self.stills[k].contains(time_s).then_some(k)
    }

    /// Reads `source`; `reference` forces every record to be that reference sender's.
    fn read(
        &mut self,
        source: &mut dyn MeasurementSource,
        channel_mic: &[Option<usize>],
        refs: Option<&References>,
        sender: Option<&str>,
        hardware_delay_s: f64,
        reference: Option<usize>,
    ) -> Result<()> {
        let kind = source.kind();
        if reference.is_none() {
            self.kind = kind;
        } else if kind != self.kind {
            bail!(
                "{}: its values are {} but the moving sender's are {}",
                source.source_name(),
                kind.name(),
                self.kind.name()
            );
        }
        loop {
            let (time_s, sender_index, values) = match source.next_measurement() {
                Ok(Some(r)) => (r.time_s, r.sender, r.values.clone()),
                Ok(None) => return Ok(()),
                Err(e) => return Err(anyhow!("{e}")),
            };
            let name = &source.senders()[sender_index];
            let slot_base = match reference {
                Some(j) => Some(self.m * (1 + j)),
                None => refs
                    .and_then(|r| r.names.iter().position(|n| n == name))
                    .map(|j| self.m * (1 + j)),
            };
            let base = match slot_base {
                Some(b) => b,
                None => {
                    let is_moving = match (sender, self.moving) {
                        (Some(s), _) => s == name,
                        (None, Some(i)) => i == sender_index,
                        (None, None) => {
                            self.moving = Some(sender_index);
                            true
                        }
                    };
                    if !is_moving {
                        self.other_senders += 1;
                        continue;
                    }
                    0
                }
            };
            let Some(k) = self.still_at(time_s) else {
                if base == 0 {
                    self.moving_outside += 1;
                }
                continue;
            };
            for (v, mic) in values.iter().zip(channel_mic) {
                let (Some(v), Some(i)) = (v, mic) else {
                    continue;
                };
                if self.stored >= MAX_STORED_READINGS {
                    bail!(
                        "{}: more than {MAX_STORED_READINGS} readings in the stand-stills' \
                         windows; split the run",
                        source.source_name()
                    );
                }
                let value = match kind {
                    ValueKind::TofS => v - hardware_delay_s,
                    ValueKind::Counts => *v,
                };
                self.buffers[k].values[base + i].push(value);
                self.stored += 1;
            }
        }
    }
}

/// Counter readings of one channel and window to TOFs (hardware delay removed), each freed of
/// carrier slips against the window's median (the sender stands still); returns the number
/// of readings a slip was removed from.
fn free_of_slips(values: &mut [f64], converter: &CountConverter) -> usize {
    let mut raw: Vec<f64> = values
        .iter()
        .map(|c| converter.convert(*c as u64, None).tof_s)
        .collect();
    let Some(med) = median(&mut raw) else {
        return 0;
    };
    let mut slips = 0;
    for v in values.iter_mut() {
        let c = converter.convert(*v as u64, Some(med));
        slips += usize::from(c.carrier_slips != 0);
        *v = c.tof_s;
    }
    slips
}

/// The fix, refitted without the microphone that makes it inconsistent: with five or more
/// microphones the refit that is consistent (one degree of freedom left to check it); with
/// four, the one 3-microphone fix within `nominal_tolerance_m` (--nominal-tolerance-mm: the
/// kinematic errors are millimetres, so a 3-microphone fix farther away has a bad channel)
/// of the nominal position
/// `prior` (a dead or stuck receiver's average is centimetres to metres off).
fn fix_with_drop_one(
    layout: &SensorLayout,
    handling: AtmosphereHandling,
    averages: &StandStillAverages,
    prior: &Point3<f64>,
    noise: Option<&DwellNoiseModel>,
    nominal_tolerance_m: f64,
) -> Result<(StandStillFix, Option<usize>)> {
    let fix = fix_stand_still_with(layout, handling, averages, prior, noise)?;
    let consistent = |f: &StandStillFix| {
        ChiSquareTest::new(f.chi_square, f.degrees_of_freedom)
            .is_none_or(|t| t.p_value >= P_VALUE_THRESHOLD)
    };
    if consistent(&fix) || fix.microphones.len() < 4 {
        return Ok((fix, None));
    }
    let refits: Vec<(StandStillFix, usize)> = fix
        .microphones
        .iter()
        .filter_map(|&i| {
            let mut fewer = averages.clone();
            fewer.moving[i] = None;
            fix_stand_still_with(layout, handling, &fewer, prior, noise)
                .ok()
                .map(|f| (f, i))
        })
        .collect();
    let chosen = if fix.microphones.len() >= 5 {
        refits
            .into_iter()
            .min_by(|a, b| a.0.chi_square.total_cmp(&b.0.chi_square))
            .filter(|(f, _)| consistent(f))
    } else {
        let mut near: Vec<(StandStillFix, usize)> = refits
            .into_iter()
            .filter(|(f, _)| (f.position_m - prior).norm() <= nominal_tolerance_m)
            .collect();
        if near.len() == 1 { near.pop() } else { None }
    };
    Ok(match chosen {
        Some((f, i)) => (f, Some(i)),
        None => (fix, None),
    })
}

/// For each stand-still, the plan pose within [`PLAN_MATCH_RAD`] on every joint (the nearest).
fn match_plan(
    plan: &ultrapose_sim::robot_calibration::CalibrationPlan,
    stills: &[StandStill],
) -> Vec<Option<usize>> {
    stills
        .iter()
        .map(|s| {
            plan.poses
                .iter()
                .enumerate()
                .map(|(p, q)| {
                    (
                        p,
                        (0..3)
                            .map(|j| (q[j] - s.q_rad[j]).abs())
                            .fold(0.0, f64::max),
                    )
                })
                .filter(|(_, d)| *d <= PLAN_MATCH_RAD)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(p, _)| p)
        })
        .collect()
}

fn plan_warnings(poses: usize, matched: &[Option<usize>], warnings: &mut Vec<String>) {
    let unmatched: Vec<String> = matched
        .iter()
        .enumerate()
        .filter(|(_, m)| m.is_none())
        .map(|(k, _)| k.to_string())
        .collect();
    if !unmatched.is_empty() {
        warnings.push(format!(
            "stand-stills {} match no pose of --plan (within 0.5 deg on every joint): the \
             robot stopped elsewhere too; their rows are written (they are valid data)",
            unmatched.join(", ")
        ));
    }
    let missing: Vec<String> = (0..poses)
        .filter(|p| !matched.contains(&Some(*p)))
        .map(|p| p.to_string())
        .collect();
    if !missing.is_empty() {
        warnings.push(format!(
            "poses {} of --plan have no stand-still in the joint log (0-based; shorter than \
             --min-dwell-s, or not reached)",
            missing.join(", ")
        ));
    }
}

/// ROWS.csv with one comment line per row naming its stand-still.
fn rows_text(rows: &[Observation], reports: &[StandStillReport]) -> String {
    let mut out = String::from(
        "# ultrapose calibrate-robot rows from a recorded run: one row per stand-still\n",
    );
    for r in reports.iter().filter(|r| r.status == "row") {
        out.push_str(&format!(
            "# stand-still {}: {:.3}-{:.3} s, window {:.1} s, readings {:?}, rejected {:?}\n",
            r.index, r.start_s, r.end_s, r.window_s, r.readings, r.rejected
        ));
    }
    out.push_str(&rows_csv(rows, 3));
    out
}

fn print_summary(s: &Summary, mics: &Mics) -> Result<()> {
    outln!(
        "{} rows from {} stand-stills (microphones {})",
        s.rows,
        s.stand_stills.len(),
        mics.names.join(", ")
    )?;
    outln!(
        "  k   start_s     end_s  window_s  readings  rejected  x_mm        y_mm        z_mm        sd_mm (x y z)"
    )?;
    for r in &s.stand_stills {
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
                r.status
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
