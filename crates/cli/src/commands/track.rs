//! `ultrapose track`: the reference filter (7.7) and the EKF (7.8)-(7.10) on real
//! measurements, offline on a file or streaming from standard input, one JSON line per
//! sample of the moving sender.
//!
//! Formats: `docs/formats-measurements.md` (inputs, output lines, `REF.toml`, the joints
//! file), `docs/formats-acoustics.md` (`MICS.toml`). The library work is done by
//! `ultrapose_ingest` (parsing, counts to TOF, slip recovery) and
//! `ultrapose_estimation::tracking` (the tracker); this module wires them to files.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::multilateration::TofModel;
use ultrapose_estimation::EstimationError;
use ultrapose_estimation::tracking::{
    InitFailure, InstallationError, InstallationSetup, TrackOutput, TrackStatus, Tracker,
    TrackerConfig, TrackerInput,
};
use ultrapose_ingest::counts::TofPrior;
use ultrapose_ingest::setup::{JointsReader, References};
use ultrapose_ingest::{
    ConvertedTof, CountConverter, Format, IngestError, InvalidPolicy, MeasurementSource, Problem,
    PrototypeReader, PrototypeTiming, ReaderOptions, SkipCounts, SlipRecovery, ValueKind,
};
use ultrapose_kinematics::puma::Puma600;

use super::locate::{Mics, read_mics, read_setup_file};
use crate::output::parse_vector;
use crate::output_file::{OutputFile, check_not_an_input};

/// Arguments of `ultrapose track`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose track --mics mics.toml --input run.csv --out track.jsonl\n  \
    ultrapose track --mics mics.toml --reference ref.toml --input run.jsonl --format jsonl\n  \
    ultrapose track --mics mics.toml --input sender1.dat --reference-input sender2.dat \\\n      \
      --reference ref.toml --format prototype --sample-period-s 0.02\n  \
    recorder | ultrapose track --mics mics.toml --input - --format jsonl\n\n\
    One JSON line per sample of the moving sender: position, velocity, covariance, gated and\n\
    missing channels, flags. Without --joints the sender is tracked with a constant-velocity\n\
    (double-integrator) model around its first fix; with --joints, around the PUMA 600's\n\
    nominal kinematics as in the thesis. A summary goes to standard error.\n\
    The TOF noise is MICS.toml's tof_std_s, the STD of one reading whatever the ray's length\n\
    (the reference filters and the compensation take it as turbulence of the thesis's\n\
    shape, 0.6 m kernel and time model, of that STD at 1 m), or, with --noise-model\n\
    NOISE.toml (from `noise fit --out`), the room's fitted model, which wins. covariance_m2\n\
    adds to the filter's covariance (filter_covariance_m2) the slow turbulence it cannot\n\
    average out.\n\
    Formats: docs/formats-measurements.md.")]
pub struct TrackArgs {
    /// Microphone positions and atmosphere (TOML, docs/formats-acoustics.md).
    #[arg(long, value_name = "MICS.toml")]
    mics: PathBuf,
    /// Reference senders (TOML): names in the input and fixed positions.
    #[arg(long, value_name = "REF.toml")]
    reference: Option<PathBuf>,
    /// Measurements: a file, or `-` for standard input (streamed).
    #[arg(long, value_name = "FILE|-")]
    input: String,
    /// Prototype format only: the reference sender's file (App. E's sender #2 file), read in
    /// step with --input.
    #[arg(long, value_name = "FILE")]
    reference_input: Option<PathBuf>,
    /// Input format (default: from the extension: .csv, .jsonl, .dat/.txt = prototype;
    /// standard input: csv).
    #[arg(long, value_parser = ["prototype", "csv", "jsonl"])]
    format: Option<String>,
    /// Output file (JSON lines, written to a temporary name and renamed when complete), or
    /// `-` for standard output (default).
    #[arg(long, value_name = "FILE|-")]
    out: Option<String>,
    /// Nominal joint angles per sample (CSV `time_s,q1_rad,q2_rad,q3_rad`, one row per sample
    /// of the moving sender): track the kinematic error of the PUMA 600 (Sec. 7.2.3). Each
    /// output line then has kinematic_error_m (position - nominal, m); one above 50 mm is
    /// flagged joints_inconsistent (with a warning and a summary count).
    #[arg(long, value_name = "FILE")]
    joints: Option<PathBuf>,
    /// Name of the moving sender in the input (default: the first sender that is not a
    /// reference).
    #[arg(long)]
    sender: Option<String>,
    /// Filter sample period Ts, s (the prototype's sampling period for prototype files).
    #[arg(long, default_value_t = 0.02)]
    sample_period_s: f64,
    /// Acceleration spectral density q_a of the double-integrator model (7.10), m^2/s^3.
    #[arg(long, default_value_t = 1e-2)]
    qa_m2_per_s3: f64,
    /// Innovation gate, standard deviations.
    #[arg(long, default_value_t = 5.0)]
    gate_sigma: f64,
    /// Prior position x,y,z (m) for the first fix (it chooses between the mirror fixes of
    /// coplanar microphones). Default: with --joints the robot's nominal position (which is
    /// used even when this is given), else the first reference sender of --reference, else
    /// (microphones that are not coplanar) the microphones' centroid; coplanar microphones
    /// without any of these are refused.
    #[arg(
        long = "initial-guess-m",
        aliases = ["prior", "initial-guess"],
        value_name = "X,Y,Z"
    )]
    initial_guess: Option<String>,
    /// Compensate the moving sender's turbulence with the reference filter's estimates
    /// (Sec. 7.2.4; needs --reference).
    #[arg(long)]
    compensate: bool,
    /// Skip invalid records (counted in the summary) instead of stopping at the first.
    #[arg(long)]
    skip_invalid: bool,
    /// Keep MICS.toml's atmosphere even when the input has temperature_c readings (without
    /// reference senders, each reading otherwise sets n_r = 1/c(T), (1.4)).
    #[arg(long)]
    ignore_temperature: bool,
    /// The room's turbulence model (NOISE.toml from `noise fit --out`,
    /// docs/formats-acoustics.md). It wins over MICS.toml's tof_std_s (then not used) and
    /// the thesis's defaults: the EKF's per-channel TOF noise (the turbulence STD following
    /// each ray's length by (6.13), plus the white background and reverberation), the
    /// reference filters' kernel, correlation distance and time model, and the first fix's
    /// TOF STD (the model's total STD of a 1 m ray).
    #[arg(long, value_name = "NOISE.toml")]
    noise_model: Option<PathBuf>,
}

/// Reads and validates `REF.toml` (`ultrapose_ingest::setup::parse_references`: every error
/// names the file, the line and column of the offending value, the field and the accepted
/// range).
pub(crate) fn read_references(path: &Path) -> Result<References> {
    let data = read_setup_file(path)?;
    Ok(ultrapose_ingest::setup::parse_references(
        &data,
        &path.display().to_string(),
    )?)
}

/// The tracker for the microphones, references and options.
fn build_tracker(
    args: &TrackArgs,
    mics: &Mics,
    refs: Option<&References>,
) -> Result<TrackerConfig> {
    let ts = args.sample_period_s;
    if !(ts.is_finite() && (MIN_SAMPLE_PERIOD_S..=10.0).contains(&ts)) {
        bail!(
            "--sample-period-s {ts} is outside the accepted range [{MIN_SAMPLE_PERIOD_S}, 10] s \
             (the pulses of one sender are at least the flight time of its longest ray apart, \
             6 ms for 2 m: a period below 0.1 ms is not a sample period of the sensor)"
        );
    }
    if !(args.qa_m2_per_s3.is_finite() && args.qa_m2_per_s3 >= 0.0) {
        bail!(
            "--qa-m2-per-s3 {} is outside the accepted range [0, inf)",
            args.qa_m2_per_s3
        );
    }
    if !(args.gate_sigma.is_finite() && args.gate_sigma > 0.0) {
        bail!(
            "--gate-sigma {} is outside the accepted range (0, inf)",
            args.gate_sigma
        );
    }
    if args.compensate && refs.is_none() {
        bail!("--compensate needs reference senders (--reference)");
    }
    let initial_guess_m = match &args.initial_guess {
        Some(t) => {
            let v = parse_vector(t, 3, "--initial-guess-m")?;
            Some(Point3::new(v[0], v[1], v[2]))
        }
        None => None,
    };
    let atmosphere = match mics.model {
        TofModel::ConstantSpeed {
            sound_speed_m_per_s,
            ..
        } => InverseSpeedModel::uniform(sound_speed_m_per_s),
        TofModel::InverseSpeed { model, .. } => model,
    };
    let mut setup = InstallationSetup::new(
        mics.positions_m.clone(),
        mics.sigmas_s.iter().copied().fold(0.0, f64::max),
        atmosphere,
    );
    if let Some(r) = refs {
        setup.references = r.positions.clone();
        setup.reference_period_s = r.period_s;
        setup.n_r_pseudo_noise = r.n_r_pseudo_noise;
    }
    setup.sample_period_s = ts;
    setup.qa_m2_per_s3 = args.qa_m2_per_s3;
    setup.gate_sigma = args.gate_sigma;
    setup.compensate = args.compensate;
    setup.initial_guess_m = initial_guess_m;
    // With --joints the nominal position is the prior of the first fix (see the tracker).
    setup.robot_nominals = args.joints.is_some();
    if let Some(path) = &args.noise_model {
        setup.noise_model = Some(
            super::noise::read_noise_model(path)?
                .installation()
                .with_context(|| format!("{}: the noise model", path.display()))?,
        );
    }
    let tc = match TrackerConfig::for_installation(setup) {
        Ok(tc) => tc,
        Err(InstallationError::CoplanarMicrophones { microphones }) => bail!(
            "the {microphones} microphones of {} lie on one plane, so every fix has a mirror \
             image on the other side of it; give --initial-guess-m X,Y,Z (a point on the \
             sender's side), --reference REF.toml or --joints FILE",
            args.mics.display()
        ),
        Err(e) => bail!("building the tracker: {e}"),
    };
    Ok(tc)
}

/// The smallest --sample-period-s, s (see [`build_tracker`]).
const MIN_SAMPLE_PERIOD_S: f64 = 1e-4;

/// One output line.
#[derive(serde::Serialize)]
struct OutLine<'a> {
    line: u64,
    time_s: f64,
    sender: &'a str,
    tick: u64,
    status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    position_m: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    velocity_m_per_s: Option<[f64; 3]>,
    /// The covariance of the position error (TrackOutput::error_covariance_m2: the filter's
    /// plus the slow turbulence it cannot average out), upper triangle xx, xy, xz, yy, yz, zz.
    #[serde(skip_serializing_if = "Option::is_none")]
    covariance_m2: Option<[f64; 6]>,
    /// The EKF's own covariance (white-noise model, Sec. 7.2.3), same layout.
    #[serde(skip_serializing_if = "Option::is_none")]
    filter_covariance_m2: Option<[f64; 6]>,
    accepted: u32,
    /// While tracking (not at the first fix, `initialized`): the normalized innovation
    /// squared and its degrees of freedom.
    #[serde(skip_serializing_if = "Option::is_none")]
    nis: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    nis_dof: Option<u32>,
    gated: Vec<&'a str>,
    missing: Vec<&'a str>,
    /// Channels excluded by the tracker (their readings disagreed with the others').
    #[serde(skip_serializing_if = "Vec::is_empty")]
    excluded: Vec<&'a str>,
    flags: Vec<&'static str>,
    /// With the flag `mirror_ambiguous`: the mirror solution, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    mirror_m: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    carrier_slips: Option<&'a [i64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reference_age_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    temperature_c: Option<f64>,
    /// With --joints, while tracking: position - nominal position of the joints, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    kinematic_error_m: Option<[f64; 3]>,
}

/// With --joints: a kinematic error (measured minus nominal position) larger than this, m, is
/// flagged `joints_inconsistent`. The thesis's kinematic errors (KP1, KP2, Sec. 7.2.3) are
/// millimetres; 5 cm is far beyond any calibration error, so a larger one means the joints
/// file does not belong to the measurements (another run, a time shift, wrong units or robot).
pub const JOINTS_INCONSISTENT_M: f64 = 0.05;

/// Share of a microphone's readings rejected by the gate over the run above which it gets a
/// warning (and at least [`GATED_MIN_READINGS`] of them).
pub const GATED_SHARE_WARNING: f64 = 0.05;

/// See [`GATED_SHARE_WARNING`].
pub const GATED_MIN_READINGS: u64 = 10;

#[derive(Default, serde::Serialize)]
struct Summary {
    samples: u64,
    initializing: u64,
    degraded_observability: u64,
    gated_readings: u64,
    missing_readings: u64,
    reacquired: u64,
    reinitialized: u64,
    bridged_ticks: u64,
    carrier_slips_removed: u64,
    /// Readings of excluded channels (not used: they disagreed with the other channels).
    excluded_readings: u64,
    /// Microphones excluded at some point of the run.
    excluded_channels: Vec<String>,
    /// Lines flagged `mirror_ambiguous`.
    mirror_ambiguous: u64,
    /// Lines flagged `unverified`: a microphone is excluded and the estimate rests on three
    /// readings or fewer, which cannot check each other.
    unverified: u64,
    /// Whether the tracker started from fixes that disagree (noise scaled, see warnings).
    inconsistent_start: bool,
    /// The factor on MICS.toml's tof_std_s the tracker used (1 unless inconsistent_start).
    noise_scale: f64,
    /// Mean NIS per degree of freedom over the `tracking` lines (1 for a consistent
    /// filter; `null` without such lines).
    mean_nis_per_dof: Option<f64>,
    /// The share of the EKF's measurement variance taken as slow (time-correlated: the
    /// filter cannot average it) in covariance_m2 at the last tracking line (TrackOutput::
    /// slow_noise_fraction; `null` without such lines).
    slow_noise_fraction: Option<f64>,
    /// Lines with status `initializing`, by the reason: too few usable readings, failed
    /// fixes, readings that disagree.
    initializing_too_few_readings: u64,
    initializing_fix_failed: u64,
    initializing_inconsistent: u64,
    reference_samples: u64,
    /// Reference readings rejected by the reference filters' gate.
    reference_gated_readings: u64,
    /// Lines flagged `reference_stale`.
    reference_stale: u64,
    /// Changes of the air the reference filter detected (lines flagged
    /// `atmosphere_changed`).
    atmosphere_changes: u64,
    /// Lines flagged `atmosphere_changed`, `atmosphere_uncertain` or
    /// `all_readings_rejected`.
    atmosphere_flagged: u64,
    /// The first changes of the air (time, change), for the warnings.
    #[serde(skip)]
    atmosphere_first: Vec<(f64, ultrapose_estimation::AtmosphereChange)>,
    /// Times of the first and last line flagged about the air, s.
    #[serde(skip)]
    atmosphere_span_s: Option<(f64, f64)>,
    /// Temperature readings that set the atmosphere (no reference senders).
    temperature_readings_used: u64,
    other_sender_samples: u64,
    skipped: SkipCounts,
    skipped_not_advancing: u64,
    /// With --joints: samples whose |kinematic error| exceeds [`JOINTS_INCONSISTENT_M`].
    #[serde(skip_serializing_if = "Option::is_none")]
    joints_inconsistent: Option<u64>,
    /// The median time step between the moving sender's records, s (`None`: fewer than
    /// two records).
    median_time_step_s: Option<f64>,
    /// Warnings about the run as a whole (also printed on standard error): a
    /// --sample-period-s that does not fit the data, reference senders that never appeared.
    /// Left out when there are none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    warnings: Vec<String>,
}

/// An input error for the terminal: a record whose time equals the previous record's of the
/// same sender "repeats" it (the reader's wording, "goes backwards", is for earlier times).
fn describe_input_error(e: IngestError) -> anyhow::Error {
    if let IngestError::Invalid {
        source_name,
        line,
        column,
        field,
        problem: Problem::TimeBackwards { time_s, previous_s },
    } = &e
        && time_s == previous_s
    {
        return anyhow!(
            "{source_name}:{line}:{column}: {field}: time {time_s} s \
             repeats the time of the previous record of the same sender (a duplicated \
             record?); accepted: a later time (--skip-invalid skips such records)"
        );
    }
    anyhow!("{e}")
}

/// The STD given to the prior of an excluded channel's counter readings, s: above the
/// largest that removes a slip, below the largest that unwraps the counter
/// (`ultrapose_ingest::counts`).
const EXCLUDED_PRIOR_STD_S: f64 = 1e-4;

/// Mean NIS per degree of freedom above which the innovations are reported as persistently
/// inconsistent (over at least [`NIS_MIN_LINES`] lines of 4 readings): a consistent filter
/// has 1, and the mean of 200 chi-square(4) values exceeds 1.5 with probability below 1e-6.
const NIS_WARNING: f64 = 3.0;
/// See [`NIS_WARNING`].
const NIS_MIN_LINES: u64 = 50;

/// [`ultrapose_estimation::tracking::INCONSISTENT_FIXES_SKIPPED`] of the tracker.
fn crate_inconsistent_skipped() -> u32 {
    ultrapose_estimation::tracking::INCONSISTENT_FIXES_SKIPPED
}

/// Moving-sender time steps kept for the median (the first ones: bounded memory).
const MAX_TIME_STEPS: usize = 10_000;
/// Skipped (not advancing) samples above this share of the moving sender's samples, and at
/// least [`MIN_SUSPICIOUS_SAMPLES`] of them, get a --sample-period-s warning.
const SKIPPED_SHARE_WARNING: f64 = 0.01;
/// See [`SKIPPED_SHARE_WARNING`]; also the least bridged ticks that get a warning.
const MIN_SUSPICIOUS_SAMPLES: u64 = 3;
/// After this many moving-sender records a live stream (`--input -`) gets the
/// --sample-period-s warning at once (and again with the summary at the end).
const EARLY_CHECK_RECORDS: u64 = 200;

/// A time step for a message and a flag: rounded to 1 ns (float differences of times written
/// with a few decimals otherwise print as 0.020000000000000018).
fn round_step(s: f64) -> f64 {
    (s * 1e9).round() / 1e9
}

/// A time in a message: rounded to 1 ns (the float noise of `t - delay` removed), printed
/// as the shortest decimal that reads back as that value (0.4742, not 0.47419999999999995).
struct Secs(f64);

impl std::fmt::Display for Secs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = round_step(self.0);
        if r.is_finite() && self.0.abs() < 1e9 {
            write!(f, "{r}")
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// Where the output goes: standard output, or a file ([`OutputFile`]: a temporary file
/// renamed at the end for a regular file or a new path, written straight through for a FIFO
/// or device, the target of a symbolic link).
enum Sink {
    Stdout(crate::output::StdoutWriter, bool),
    File(OutputFile, bool),
}

impl Sink {
    fn open(out: Option<&str>, flush_each: bool) -> Result<Self> {
        match out {
            None | Some("-") => Ok(Sink::Stdout(crate::output::StdoutWriter::new(), flush_each)),
            Some(p) => Ok(Sink::File(
                // Every line is a complete estimate: an interrupted live run keeps them.
                OutputFile::create(Path::new(p))
                    .with_context(|| format!("--out {p}"))?
                    .keep_complete_lines_on_interrupt(),
                flush_each,
            )),
        }
    }
    fn write_line(&mut self, text: &str) -> Result<()> {
        match self {
            Sink::Stdout(w, flush) => {
                w.write_all(text.as_bytes())?;
                w.write_all(b"\n")?;
                if *flush {
                    w.flush()?;
                }
            }
            Sink::File(f, flush) => {
                f.write_all(text.as_bytes())?;
                f.write_all(b"\n")?;
                // A FIFO fed from a stream is read as it is written.
                if *flush && f.is_streaming() {
                    f.flush()?;
                }
            }
        }
        Ok(())
    }
    fn finish(self) -> Result<()> {
        match self {
            Sink::Stdout(mut w, _) => Ok(w.flush()?),
            Sink::File(f, _) => f.finish(),
        }
    }
    /// Drops the output: a temporary file is removed, the target left as it was.
    fn abandon(self) {
        drop(self);
    }
}

/// The joints file: one row `time_s,q1_rad,q2_rad,q3_rad` per moving-sender sample, read by
/// `ultrapose_ingest::setup::JointsReader` (errors name the file, line and column). A joint's
/// column may be `q<j>_deg` instead (degrees, as `calibrate-robot solve` accepts): the header
/// is read here, handed to the reader with `_rad` names, and the angles converted.
struct Joints {
    reader: JointsReader<Box<dyn BufRead>>,
    name: String,
    robot: Puma600,
    /// Per joint: its column is in degrees.
    degrees: [bool; 3],
}

/// The header cells of a joints file whose angles are in degrees (`q<j>_deg`) for joint j.
fn joints_degree_columns(header: &str) -> Option<[bool; 3]> {
    let cells: Vec<&str> = header
        .trim_end_matches(['\r', '\n'])
        .split(',')
        .map(str::trim)
        .collect();
    if cells.len() != 4 || cells[0] != "time_s" {
        return None;
    }
    let mut deg = [false; 3];
    for (j, cell) in cells[1..].iter().enumerate() {
        let rad = format!("q{}_rad", j + 1);
        let dg = format!("q{}_deg", j + 1);
        if *cell == dg {
            deg[j] = true;
        } else if *cell != rad {
            return None;
        }
    }
    deg.iter().any(|d| *d).then_some(deg)
}

impl Joints {
    fn open(path: &Path) -> Result<Self> {
        let f = File::open(path).with_context(|| format!("reading {}", path.display()))?;
        let name = path.display().to_string();
        // The lines up to the header (comments, blank lines) are read here; a header with
        // `_deg` columns is passed on with `_rad` names (the line numbers stay the same).
        let mut inner = BufReader::new(f);
        let mut head = String::new();
        let mut degrees = [false; 3];
        loop {
            let mut line = String::new();
            let n = (&mut inner)
                .take(64 * 1024)
                .read_line(&mut line)
                .with_context(|| format!("reading {name}"))?;
            if n == 0 {
                break;
            }
            let t = line.trim();
            if t.is_empty() || t.starts_with('#') {
                head.push_str(&line);
                continue;
            }
            if let Some(d) = joints_degree_columns(&line) {
                degrees = d;
                let eol = &line[line.trim_end_matches(['\r', '\n']).len()..];
                head.push_str("time_s,q1_rad,q2_rad,q3_rad");
                head.push_str(eol);
            } else {
                head.push_str(&line);
            }
            break;
        }
        let input: Box<dyn BufRead> =
            Box::new(std::io::Cursor::new(head.into_bytes()).chain(inner));
        let reader = JointsReader::new(input, name.clone()).map_err(|e| {
            anyhow!(
                "{e} (or q<j>_deg for a joint in degrees: time_s,q1_deg,q2_deg,q3_deg; \
                 --joints takes the PUMA 600's first three joints)"
            )
        })?;
        Ok(Self {
            reader,
            name,
            robot: Puma600::nominal(),
            degrees,
        })
    }

    /// The nominal position for the sample at `time_s` (the next row, whose time must match
    /// within half a sample period).
    fn next_nominal(&mut self, time_s: f64, ts: f64) -> Result<Point3<f64>> {
        let row = self.reader.row_for(time_s, ts)?;
        let mut q = row.q_rad;
        for (v, d) in q.iter_mut().zip(self.degrees) {
            if d {
                *v = v.to_radians();
            }
        }
        self.robot
            .try_forward(&Vector3::from(q))
            .map_err(|e| anyhow!("{}:{}: {e}", self.name, row.line))
    }
}

fn format_of(args: &TrackArgs) -> Result<Format> {
    if let Some(f) = &args.format {
        return Format::from_name(f).with_context(|| format!("unknown --format {f}"));
    }
    if args.input == "-" {
        return Ok(Format::Csv);
    }
    Format::from_extension(Path::new(&args.input)).with_context(|| {
        format!(
            "{}: cannot tell the format from the extension; give --format prototype|csv|jsonl",
            args.input
        )
    })
}

/// Runs the subcommand.
pub fn run(args: TrackArgs) -> Result<()> {
    if let Some(out) = args.out.as_deref().filter(|o| *o != "-") {
        let mut inputs: Vec<(&str, &Path)> = vec![("--mics", args.mics.as_path())];
        if args.input != "-" {
            inputs.push(("--input", Path::new(&args.input)));
        }
        for (flag, p) in [
            ("--reference", &args.reference),
            ("--reference-input", &args.reference_input),
            ("--joints", &args.joints),
            ("--noise-model", &args.noise_model),
        ] {
            if let Some(p) = p {
                inputs.push((flag, p.as_path()));
            }
        }
        check_not_an_input("--out", Path::new(out), &inputs)?;
    }
    let mics = read_mics(&args.mics)?;
    let refs = args.reference.as_deref().map(read_references).transpose()?;
    let tracker_config = build_tracker(&args, &mics, refs.as_ref())?;
    let format = format_of(&args)?;
    if args.reference_input.is_some() && format != Format::Prototype {
        bail!("--reference-input is for prototype files; csv and jsonl name the sender per record");
    }
    let streaming = args.input == "-";
    let (input, name): (Box<dyn BufRead>, String) = if streaming {
        (Box::new(BufReader::new(std::io::stdin())), "<stdin>".into())
    } else {
        let f = File::open(&args.input).with_context(|| format!("reading {}", args.input))?;
        (
            Box::new(BufReader::with_capacity(1 << 16, f)),
            args.input.clone(),
        )
    };
    let options = ReaderOptions {
        policy: if args.skip_invalid {
            InvalidPolicy::Skip
        } else {
            InvalidPolicy::Reject
        },
        ..ReaderOptions::default()
    };
    let moving_name = args.sender.clone().unwrap_or_else(|| "S1".into());
    let timing = PrototypeTiming {
        sender: moving_name.clone(),
        start_time_s: 0.0,
        sample_period_s: args.sample_period_s,
    };
    let source = ultrapose_ingest::open(format, input, &name, options, &timing)
        .map_err(|e| anyhow!("{e}"))?;
    let reference_source = match &args.reference_input {
        None => None,
        Some(p) => {
            let r = refs
                .as_ref()
                .context("--reference-input needs --reference (its position)")?;
            let f = File::open(p).with_context(|| format!("reading {}", p.display()))?;
            Some(
                PrototypeReader::new(
                    BufReader::new(f),
                    p.display().to_string(),
                    r.names[0].clone(),
                    0.0,
                    args.sample_period_s,
                    options,
                )
                .map_err(|e| anyhow!("{e}"))?,
            )
        }
    };
    let joints = args.joints.as_deref().map(Joints::open).transpose()?;
    let mut tracker_config = tracker_config;
    if source.kind() == ValueKind::Counts {
        // Counter readings are known modulo the counter's range (a microphone beyond
        // 2.25 m): the tracker unwraps them at its first fix.
        tracker_config.tof_wrap_s = Some(
            CountConverter::prototype(0.0)
                .map_err(|e| anyhow!("{e}"))?
                .wrap_period_s(),
        );
    }
    let tracker = Tracker::new(tracker_config).map_err(|e| anyhow!("building the tracker: {e}"))?;
    let sink = Sink::open(args.out.as_deref(), streaming)?;
    let mut run = Run::new(
        args,
        mics,
        refs,
        tracker,
        source,
        reference_source,
        joints,
        sink,
        format,
    )?;
    let result = run.go();
    let Run {
        sink,
        summary,
        args,
        ..
    } = run;
    match result {
        Ok(()) if summary.samples == 0 => {
            // Nothing tracked: a failure, with the reason, and no empty output file left.
            sink.abandon();
            errln!(
                "{}",
                serde_json::json!({ "summary": serde_json::to_value(&summary)? })
            );
            let why = summary
                .warnings
                .iter()
                .find_map(|w| w.strip_prefix("no sample was tracked: "))
                .unwrap_or("no record of the moving sender");
            bail!("no sample was tracked: {why}")
        }
        Ok(()) => {
            sink.finish()?;
            errln!(
                "{}",
                serde_json::json!({ "summary": serde_json::to_value(&summary)? })
            );
            if let Some(p) = args.out.as_deref().filter(|p| *p != "-") {
                crate::output_file::report_written(Path::new(p));
            }
            Ok(())
        }
        Err(e) => {
            sink.abandon();
            Err(e)
        }
    }
}

/// The first line of a run flagged `mirror_ambiguous`.
#[derive(Clone, Copy)]
struct MirrorNote {
    line: u64,
    time_s: f64,
    position_m: Point3<f64>,
    mirror_m: Point3<f64>,
    /// Channels not used (missing or excluded), mask.
    unused: u64,
}

/// Source channel -> microphone of MICS.toml: by position for prototype files (receiver `k`
/// is the `k`-th microphone; unconnected receivers ignored), by name otherwise; a channel
/// that is not a microphone is an error at its header place.
pub(crate) fn channel_microphones(
    source: &dyn MeasurementSource,
    mics: &Mics,
    mics_path: &Path,
    format: Format,
) -> Result<Vec<Option<usize>>> {
    let channels = source.channels();
    let m = mics.names.len();
    Ok(if format == Format::Prototype {
        if m > channels.len() {
            bail!(
                "{}: {m} microphones but prototype files have {} receiver channels",
                mics_path.display(),
                channels.len()
            );
        }
        // Receiver k is the k-th microphone of MICS.toml; unconnected receivers ignored.
        (0..channels.len()).map(|k| (k < m).then_some(k)).collect()
    } else {
        let mut map = Vec::with_capacity(channels.len());
        for c in channels {
            let Some(i) = mics.names.iter().position(|n| n == c) else {
                let k = map.len();
                let place = source.channel_place(k);
                // CSV: an air temperature is the column temperature_c, last.
                let csv = format == Format::Csv;
                let accepted = format!(
                    "accepted: the microphone names {}{}",
                    mics.names.join(", "),
                    if csv {
                        ", and temperature_c as the last column for the air temperature"
                    } else {
                        ""
                    }
                );
                let Some(place) = place else {
                    bail!(
                        "{}: channel {c:?} is not a microphone of {}; {accepted}",
                        source.source_name(),
                        mics_path.display()
                    );
                };
                return Err(ultrapose_ingest::IngestError::Header {
                    source_name: source.source_name().to_string(),
                    line: place.line,
                    column: place.column,
                    field: c.clone(),
                    message: format!(
                        "{} {c:?} is not a microphone of {}; {accepted}",
                        place.label,
                        mics_path.display()
                    ),
                }
                .into());
            };
            map.push(Some(i));
        }
        map
    })
}

struct Run<'a> {
    args: TrackArgs,
    mics: Mics,
    refs: Option<References>,
    tracker: Tracker,
    source: Box<dyn MeasurementSource + 'a>,
    reference_source: Option<PrototypeReader<BufReader<File>>>,
    joints: Option<Joints>,
    /// The nominal position of the current sample's joints (with --joints).
    nominal: Option<Point3<f64>>,
    sink: Sink,
    summary: Summary,
    /// Source channel -> microphone.
    channel_mic: Vec<Option<usize>>,
    converter: CountConverter,
    recovery: SlipRecovery,
    reference_recovery: SlipRecovery,
    tof: Vec<Option<f64>>,
    /// The tracker's predicted TOF and its STD per microphone (the slip prior).
    prior: Vec<Option<(f64, f64)>>,
    /// A reference record's counter readings, model TOFs and conversions (microphone order).
    ref_counts: Vec<Option<u64>>,
    ref_model: Vec<Option<f64>>,
    ref_converted: Vec<Option<ConvertedTof>>,
    slips: Vec<i64>,
    /// One reference reading's TOFs (microphone order), handed to the tracker.
    reference_tof: Vec<Option<f64>>,
    pending_reference: Option<(f64, Vec<Option<f64>>)>,
    moving: Option<usize>,
    text: String,
    /// Time of the moving sender's previous record, s.
    last_moving_time_s: Option<f64>,
    /// The moving sender's first time steps, s (at most [`MAX_TIME_STEPS`]).
    time_steps_s: Vec<f64>,
    /// Records of the moving sender (processed or skipped).
    moving_records: u64,
    /// The --sample-period-s warning was printed during the run.
    warned_early: bool,
    skip_warnings: crate::output::SkipWarnings,
    /// The samples whose position is far from the nominal one of --joints (first shown).
    joints_warnings: crate::output::RepeatedWarnings,
    /// Readings of each reference sender of REF.toml.
    reference_readings: Vec<u64>,
    /// The input is a prototype file (times `k Ts`, from --sample-period-s).
    prototype: bool,
    /// Channels excluded at the previous line (mask); per channel: line and time of the
    /// first exclusion, readmissions.
    excluded_before: u64,
    excluded_at: Vec<Option<(u64, f64)>>,
    readmitted: Vec<u64>,
    /// Per channel: excluded at some point with three or fewer microphones left (which
    /// cannot check each other); gated readings; readings present (not missing).
    excluded_unchecked: Vec<bool>,
    gated_per_channel: Vec<u64>,
    present_per_channel: Vec<u64>,
    /// The first line flagged unverified (line, time).
    unverified_first: Option<(u64, f64)>,
    /// The first line flagged mirror_ambiguous: line, time, position, mirror, channels
    /// not used (mask); the last such line.
    mirror_first: Option<MirrorNote>,
    mirror_last_line: u64,
    /// Since when the reference readings are stale: line, time, time of the last reading used.
    stale_since: Option<(u64, f64, Option<f64>)>,
    /// Sums of the NIS and its degrees of freedom over the tracking lines.
    nis_sum: f64,
    nis_dof_sum: u64,
    /// The largest chi-square per degree of freedom of an inconsistent first fix.
    worst_init_chi2: f64,
}

impl<'a> Run<'a> {
    #[allow(clippy::too_many_arguments)]
    fn new(
        args: TrackArgs,
        mics: Mics,
        refs: Option<References>,
        tracker: Tracker,
        source: Box<dyn MeasurementSource + 'a>,
        reference_source: Option<PrototypeReader<BufReader<File>>>,
        joints: Option<Joints>,
        sink: Sink,
        format: Format,
    ) -> Result<Self> {
        let m = mics.names.len();
        let channel_mic = channel_microphones(source.as_ref(), &mics, &args.mics, format)?;
        let hd = mics.model.hardware_delay_s();
        let nr = refs.as_ref().map_or(0, |r| r.names.len());
        Ok(Self {
            converter: CountConverter::prototype(hd).map_err(|e| anyhow!("{e}"))?,
            recovery: SlipRecovery::new(m),
            reference_recovery: SlipRecovery::new(m * nr.max(1)),
            tof: vec![None; m],
            prior: vec![None; m],
            ref_counts: vec![None; m],
            ref_model: vec![None; m],
            ref_converted: vec![None; m],
            slips: vec![0; m],
            reference_tof: vec![None; m],
            pending_reference: None,
            moving: None,
            text: String::with_capacity(512),
            args,
            mics,
            refs,
            tracker,
            source,
            reference_source,
            joints,
            nominal: None,
            sink,
            summary: Summary::default(),
            channel_mic,
            last_moving_time_s: None,
            time_steps_s: Vec::new(),
            moving_records: 0,
            warned_early: false,
            skip_warnings: crate::output::SkipWarnings::new(crate::output::SKIP_REPORT_INTERVAL),
            joints_warnings: crate::output::RepeatedWarnings::capped(
                "samples far from the nominal position of --joints",
            ),
            reference_readings: vec![0; nr],
            prototype: format == Format::Prototype,
            excluded_before: 0,
            excluded_at: vec![None; m],
            readmitted: vec![0; m],
            excluded_unchecked: vec![false; m],
            gated_per_channel: vec![0; m],
            present_per_channel: vec![0; m],
            unverified_first: None,
            mirror_first: None,
            mirror_last_line: 0,
            stale_since: None,
            nis_sum: 0.0,
            nis_dof_sum: 0,
            worst_init_chi2: 0.0,
        })
    }

    /// Converts the values of a moving-sender record to TOFs without HD into `out`
    /// (microphone order). Counter readings are unwrapped and slip-corrected against the
    /// tracker's prediction only as far as its uncertainty allows
    /// ([`CountConverter::convert_guarded`]), never against the channel's previous reading.
    #[allow(clippy::too_many_arguments)]
    fn convert(
        kind: ValueKind,
        values: &[Option<f64>],
        channel_mic: &[Option<usize>],
        converter: &CountConverter,
        recovery: &mut SlipRecovery,
        prior: &[Option<(f64, f64)>],
        out: &mut [Option<f64>],
        slips: &mut [i64],
    ) -> u64 {
        out.iter_mut().for_each(|o| *o = None);
        slips.iter_mut().for_each(|s| *s = 0);
        let mut removed = 0;
        for (v, mic) in values.iter().zip(channel_mic) {
            let (Some(v), Some(i)) = (v, mic) else {
                continue;
            };
            match kind {
                ValueKind::TofS => out[*i] = Some(v - converter.hardware_delay_s()),
                ValueKind::Counts => {
                    let p = prior[*i].map(|(tof_s, std_s)| TofPrior { tof_s, std_s });
                    let c = recovery.convert_guarded(converter, *i, *v as u64, p);
                    out[*i] = Some(c.tof_s);
                    if let Some(s) = slips.get_mut(*i) {
                        *s = c.carrier_slips;
                    }
                    removed += u64::from(c.carrier_slips != 0);
                }
            }
        }
        removed
    }

    /// Converts a record of reference sender `j` into `self.reference_tof` (microphone
    /// order, without HD). Counter readings are slip-corrected against the model TOF of the
    /// sender's known position ([`Tracker::predicted_reference_tof_s`], scaled by the
    /// readings' common factor: [`SlipRecovery::convert_known_sender`]), not against its
    /// previous reading. Returns the readings with a slip removed.
    fn convert_reference(&mut self, j: usize, kind: ValueKind, values: &[Option<f64>]) -> u64 {
        let m = self.mics.names.len();
        self.reference_tof.iter_mut().for_each(|o| *o = None);
        self.ref_counts.iter_mut().for_each(|o| *o = None);
        for (v, mic) in values.iter().zip(&self.channel_mic) {
            let (Some(v), Some(i)) = (v, mic) else {
                continue;
            };
            match kind {
                ValueKind::TofS => {
                    self.reference_tof[*i] = Some(v - self.converter.hardware_delay_s())
                }
                ValueKind::Counts => self.ref_counts[*i] = Some(*v as u64),
            }
        }
        if kind != ValueKind::Counts {
            return 0;
        }
        self.tracker
            .predicted_reference_tof_s(j, &mut self.ref_model);
        let removed = self.reference_recovery.convert_known_sender(
            &self.converter,
            j * m,
            &self.ref_counts,
            &self.ref_model,
            &mut self.ref_converted,
        );
        for (o, c) in self.reference_tof.iter_mut().zip(&self.ref_converted) {
            *o = c.map(|c| c.tof_s);
        }
        removed
    }

    /// Reads the prototype reference file up to the moving sample at `time_s` (the files'
    /// sample times are both `k Ts`); the last reading at or before it becomes the latest.
    fn advance_reference_file(&mut self, time_s: f64) -> Result<()> {
        let eps = 0.25 * self.args.sample_period_s;
        loop {
            if self.pending_reference.is_none() {
                let Some(rs) = &mut self.reference_source else {
                    return Ok(());
                };
                match rs.next_measurement() {
                    Ok(Some(r)) => self.pending_reference = Some((r.time_s, r.values.clone())),
                    Ok(None) => return Ok(()),
                    Err(e) => return Err(anyhow!("{e}")),
                }
            }
            let Some((t, values)) = self.pending_reference.take() else {
                return Ok(());
            };
            if t > time_s + eps {
                self.pending_reference = Some((t, values));
                return Ok(());
            }
            self.summary.carrier_slips_removed +=
                self.convert_reference(0, ValueKind::Counts, &values);
            self.summary.reference_samples += 1;
            if let Some(n) = self.reference_readings.first_mut() {
                *n += 1;
            }
            self.tracker
                .push_reference(0, t, &self.reference_tof)
                .map_err(|e| anyhow!("--reference-input: {e}"))?;
        }
    }

    fn go(&mut self) -> Result<()> {
        let kind = self.source.kind();
        let mut values: Vec<Option<f64>> = Vec::with_capacity(self.channel_mic.len());
        let mut sender_name = String::new();
        loop {
            let (line, time_s, temperature_c, sender) = match self.source.next_measurement() {
                Ok(Some(r)) => {
                    values.clear();
                    values.extend_from_slice(&r.values);
                    (r.line, r.time_s, r.temperature_c, r.sender)
                }
                Ok(None) => break,
                Err(e) => return Err(describe_input_error(e)),
            };
            self.skip_warnings
                .update(self.source.source_name(), self.source.skipped());
            sender_name.clear();
            sender_name.push_str(&self.source.senders()[sender]);
            // A reference sender's record: keep its latest reading.
            if let Some(j) = self
                .refs
                .as_ref()
                .and_then(|r| r.names.iter().position(|n| *n == sender_name))
            {
                self.summary.carrier_slips_removed += self.convert_reference(j, kind, &values);
                self.summary.reference_samples += 1;
                self.reference_readings[j] += 1;
                self.tracker
                    .push_reference(j, time_s, &self.reference_tof)
                    .map_err(|e| anyhow!("{}:{line}: {e}", self.source.source_name()))?;
                continue;
            }
            match (&self.args.sender, self.moving) {
                (Some(s), _) if *s != sender_name => {
                    self.summary.other_sender_samples += 1;
                    continue;
                }
                (None, Some(i)) if i != sender => {
                    self.summary.other_sender_samples += 1;
                    continue;
                }
                _ => self.moving = Some(sender),
            }
            if let Some(prev) = self.last_moving_time_s
                && self.time_steps_s.len() < MAX_TIME_STEPS
            {
                self.time_steps_s.push(time_s - prev);
            }
            let step_s = self.last_moving_time_s.map(|p| time_s - p);
            let prev_time_s = self.last_moving_time_s;
            self.last_moving_time_s = Some(time_s);
            self.moving_records += 1;
            if self.moving_records == EARLY_CHECK_RECORDS
                && !self.warned_early
                && self.args.input == "-"
            {
                for w in self.timing_warnings() {
                    errln!("warning: {w}");
                    self.warned_early = true;
                }
            }
            let nominal = match &mut self.joints {
                Some(j) => Some(j.next_nominal(time_s, self.args.sample_period_s)?),
                None => None,
            };
            // Without a reference sender the thermometer is the only source of the sound
            // speed; with one, the reference filter's estimate is better and is kept.
            if let Some(t) = temperature_c
                && self.refs.is_none()
                && !self.args.ignore_temperature
            {
                self.tracker.set_air_temperature(t).map_err(|e| {
                    anyhow!("{}:{line}: temperature_c: {e}", self.source.source_name())
                })?;
                self.summary.temperature_readings_used += 1;
            }
            self.tracker
                .predicted_tof_with_std_s(time_s, nominal, &mut self.prior);
            // An excluded channel's readings disagree with the prediction: unwrapped, but
            // no "slip" is removed from them (that would pull a wrong reading to within a
            // period of the prediction).
            for (i, p) in self.prior.iter_mut().enumerate() {
                if self.tracker.is_excluded(i)
                    && let Some((_, s)) = p
                {
                    *s = s.max(EXCLUDED_PRIOR_STD_S);
                }
            }
            self.summary.carrier_slips_removed += Self::convert(
                kind,
                &values,
                &self.channel_mic,
                &self.converter,
                &mut self.recovery,
                &self.prior,
                &mut self.tof,
                &mut self.slips,
            );
            self.advance_reference_file(time_s)?;
            // The reference readings pushed since the last reference tick are used (and
            // consumed) by the tracker if this sample falls on one.
            let out = match self.tracker.step(&TrackerInput {
                time_s,
                tof_s: &self.tof,
                reference_tof_s: None,
                nominal_m: nominal,
            }) {
                Ok(o) => o,
                Err(_) if self.args.skip_invalid => {
                    self.summary.skipped_not_advancing += 1;
                    continue;
                }
                Err(e) => {
                    let ts = self.args.sample_period_s;
                    // A sample less than a period after the previous one can fall on its tick
                    // (tick = round((time_s - t0) / Ts)): exactly half a period does or does not
                    // depending on the rounding.
                    if let (Some(d), Some(prev), EstimationError::OutOfRange { .. }) =
                        (step_s, prev_time_s, &e)
                        && d < ts
                    {
                        let tick = self
                            .tracker
                            .tick_of(time_s)
                            .map_or(String::new(), |k| format!(" {k}"));
                        bail!(
                            "{}:{line}: time_s: time {} s is {} s after the \
                             previous sample of the moving sender ({} s) and falls on the \
                             same filter tick{tick} (tick = round((time_s - t0) / Ts) with \
                             --sample-period-s {ts} s): each sample must fall on a later tick; \
                             give the data's sample period (--sample-period-s {}) or \
                             --skip-invalid to skip such samples",
                            self.source.source_name(),
                            Secs(time_s),
                            round_step(d),
                            Secs(prev),
                            round_step(d)
                        )
                    }
                    bail!("{}:{line}: time_s: {e}", self.source.source_name())
                }
            };
            self.nominal = nominal;
            self.emit(line, time_s, &sender_name, &out, kind, temperature_c)?;
        }
        // Skips after the last record that was read (or of every record) are reported too.
        self.skip_warnings
            .update(self.source.source_name(), self.source.skipped());
        self.joints_warnings.print_finish(self.source.source_name());
        self.summary.skipped = *self.source.skipped();
        self.summary.median_time_step_s = self.median_time_step_s().map(round_step);
        self.summary.noise_scale = self.tracker.noise_scale();
        self.summary.mean_nis_per_dof =
            (self.nis_dof_sum > 0).then(|| self.nis_sum / self.nis_dof_sum as f64);
        let mut warnings = self.input_warnings();
        warnings.extend(self.timing_warnings());
        warnings.extend(self.reference_warnings());
        warnings.extend(self.fault_warnings());
        for w in &warnings {
            errln!("warning: {w}");
        }
        self.summary.warnings = warnings;
        Ok(())
    }

    /// Runs that tracked nothing, or another sender than the user may think, and records
    /// skipped in bulk by --skip-invalid.
    fn input_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        // One TOF STD serves every channel (the EKF's noise model): say so when MICS.toml gives
        // the microphones different ones.
        let sigmas = &self.mics.sigmas_s;
        let (lo, hi) = sigmas
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        if self.args.noise_model.is_none() && hi > lo {
            out.push(format!(
                "{}: the microphones' tof_std_s differ ({:.3e} to {:.3e} s); track uses the \
                 largest, {hi:.3e} s, for every channel (its covariance is conservative for the \
                 others); a room's model (--noise-model) describes the noise by ray length",
                self.args.mics.display(),
                lo,
                hi
            ));
        }
        let name = self.source.source_name();
        let seen = self.source.senders();
        let seen_list = if seen.is_empty() {
            "none".to_string()
        } else {
            seen.join(", ")
        };
        let s = &self.summary;
        if s.samples == 0 {
            let skipped = self.source.skipped();
            let refused = skipped.total();
            let all_refused = refused > 0
                && s.reference_samples == 0
                && s.other_sender_samples == 0
                && s.skipped_not_advancing == 0;
            let why = match (&self.args.sender, self.refs.as_ref()) {
                _ if all_refused => format!(
                    "all {refused} records of {name} were refused by --skip-invalid{}",
                    skipped.last.map_or(String::new(), |f| format!(
                        " (the last: {name}:{}: {}; the counts by kind are in the summary)",
                        f.line, f.kind
                    ))
                ),
                _ if seen.is_empty() => format!("{name} has no records"),
                (Some(want), _) if !seen.iter().any(|x| x == want) => format!(
                    "--sender {want} does not appear in {name} (senders seen: {seen_list}); pass \
                     one of them{}",
                    ultrapose_input::did_you_mean(want, seen.iter().map(String::as_str))
                ),
                (_, Some(r)) if seen.iter().all(|x| r.names.contains(x)) => format!(
                    "every record of {name} is of a reference sender of {} (senders seen: \
                     {seen_list}); the moving sender's records are missing, or pass --sender",
                    self.args
                        .reference
                        .as_deref()
                        .map_or(String::new(), |p| p.display().to_string())
                ),
                _ => format!(
                    "{name}: no record of the moving sender was usable (senders seen: {seen_list})"
                ),
            };
            out.push(format!("no sample was tracked: {why}"));
        } else if self.args.sender.is_none() && s.other_sender_samples > 0 {
            let tracked = self
                .moving
                .and_then(|i| seen.get(i))
                .map_or("?", |x| x.as_str());
            let others: Vec<&str> = seen
                .iter()
                .map(String::as_str)
                .filter(|x| {
                    *x != tracked
                        && self
                            .refs
                            .as_ref()
                            .is_none_or(|r| !r.names.iter().any(|n| n == x))
                })
                .collect();
            out.push(format!(
                "{name}: tracked sender {tracked:?}, the first sender of the input that is not a \
                 reference sender; the {} records of {} were ignored (summary \
                 other_sender_samples): pass --sender NAME to track another, and give reference \
                 senders in --reference REF.toml",
                s.other_sender_samples,
                others.join(", ")
            ));
        }
        let skipped = self.source.skipped();
        let total_skipped = skipped.total();
        let records = s.samples + s.reference_samples + s.other_sender_samples + total_skipped;
        if total_skipped >= MIN_SUSPICIOUS_SAMPLES
            && total_skipped as f64 > SKIPPED_SHARE_WARNING * records as f64
        {
            let mut kinds = Vec::new();
            for (k, n) in [
                ("time_backwards", skipped.time_backwards),
                ("malformed", skipped.malformed),
                ("not_a_number", skipped.not_a_number),
                ("non_finite", skipped.non_finite),
                ("out_of_range", skipped.out_of_range),
                ("line_too_long", skipped.line_too_long),
                ("not_utf8", skipped.not_utf8),
            ] {
                if n > 0 {
                    kinds.push(format!("{n} {k}"));
                }
            }
            let hint = if skipped.time_backwards * 2 >= total_skipped {
                ": records going back in time in bulk mean the clock restarted (a second \
                 recording appended?); track the parts separately"
            } else {
                ""
            };
            out.push(format!(
                "{name}: --skip-invalid skipped {total_skipped} of {records} records ({:.1} %; \
                 {}; summary skipped){hint}",
                100.0 * total_skipped as f64 / records.max(1) as f64,
                kinds.join(", ")
            ));
        }
        out
    }

    /// Excluded channels, mirror ambiguity, a run that never initialized or started from
    /// inconsistent fixes, persistently inconsistent innovations, reference readings that
    /// were gated or stopped.
    fn fault_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let name = self.source.source_name();
        let mics = self.args.mics.display();
        let s = &self.summary;
        for (i, at) in self.excluded_at.iter().enumerate() {
            let Some((line, t)) = at else { continue };
            let t = Secs(*t);
            let still = self.tracker.is_excluded(i);
            let then = match (still, self.readmitted[i]) {
                (true, 0) => "it stayed excluded to the end".to_string(),
                (true, n) => format!("readmitted {n} times, it was excluded again at the end"),
                (false, n) => format!("readmitted after its readings agreed again ({n} times)"),
            };
            if self.excluded_unchecked[i] {
                out.push(format!(
                    "{name}: microphone {} was excluded from line {line} (time {t} s) on: its \
                     readings disagreed with the estimate, which then rested on the three \
                     other microphones; three readings always agree with each other, so with \
                     {} microphones the tracker cannot tell which one is faulty ({} or one of \
                     the three it kept): the estimate is not verified (flag unverified, \
                     summary unverified); {then} (summary excluded_readings {}, output field \
                     excluded); a fifth microphone makes the faulty one identifiable",
                    self.mics.names[i],
                    self.mics.names.len(),
                    self.mics.names[i],
                    s.excluded_readings
                ));
                continue;
            }
            out.push(format!(
                "{name}: microphone {} was excluded from line {line} (time {t} s) on: its \
                 readings disagreed with those of the other microphones, which agree with each \
                 other (a stuck or dead receiver, an echo, a blocked path); {then} (summary \
                 excluded_readings {}, output field excluded)",
                self.mics.names[i], s.excluded_readings
            ));
        }
        if let Some((line, t)) = self.unverified_first.map(|(l, t)| (l, Secs(t)))
            && !self.excluded_unchecked.iter().any(|u| *u)
        {
            out.push(format!(
                "{name}: {} lines (from line {line}, time {t} s) rest on three readings or \
                 fewer while a microphone is excluded: nothing checks that the excluded one was \
                 the faulty one (flag unverified, summary unverified)",
                s.unverified
            ));
        }
        for (i, (&g, &n)) in self
            .gated_per_channel
            .iter()
            .zip(&self.present_per_channel)
            .enumerate()
        {
            if n > 0 && g >= GATED_MIN_READINGS && g as f64 > GATED_SHARE_WARNING * n as f64 {
                out.push(format!(
                    "{name}: {g} of the {n} readings of microphone {} ({:.1} %) were rejected \
                     by the gate (summary gated_readings, output field gated): they disagree \
                     with the estimate (echoes, a path blocked at times, a loose receiver; \
                     not enough in a row to exclude it)",
                    self.mics.names[i],
                    100.0 * g as f64 / n as f64
                ));
            }
        }
        if let Some(MirrorNote {
            line,
            time_s: t,
            position_m: p,
            mirror_m: m,
            unused,
        }) = self.mirror_first
        {
            let missing: Vec<&str> = self
                .mics
                .names
                .iter()
                .enumerate()
                .filter(|(i, _)| *i < 64 && unused & (1 << i) != 0)
                .map(|(_, n)| n.as_str())
                .collect();
            out.push(format!(
                "{name}: {} lines (from line {line}, time {t} s, to line {}) rest on a fix from \
                 microphones on one plane ({} not used): its mirror image across that plane, \
                 ({:.4}, {:.4}, {:.4}) m for the first, fits the readings as well as \
                 ({:.4}, {:.4}, {:.4}) m; the prior (--initial-guess-m, else the first reference \
                 sender, else the microphones' centroid) chose; flag mirror_ambiguous, field \
                 mirror_m",
                s.mirror_ambiguous,
                self.mirror_last_line,
                missing.join(", "),
                m.x,
                m.y,
                m.z,
                p.x,
                p.y,
                p.z
            ));
        }
        if s.samples > 0 && s.initializing == s.samples {
            let mut why = Vec::new();
            if s.initializing_too_few_readings > 0 {
                why.push(format!(
                    "{} had fewer than three usable readings",
                    s.initializing_too_few_readings
                ));
            }
            if s.initializing_fix_failed > 0 {
                why.push(format!(
                    "{} gave no fix (no intersection of the spheres, or no convergence)",
                    s.initializing_fix_failed
                ));
            }
            if s.initializing_inconsistent > 0 {
                why.push(format!(
                    "{} had four or more readings that disagree (chi-square per degree of \
                     freedom up to {:.3e}) with no single reading to blame",
                    s.initializing_inconsistent, self.worst_init_chi2
                ));
            }
            out.push(format!(
                "{name}: the tracker never had a position: of the {} samples, {}; check the \
                 microphone positions and hardware_delay_s of {mics} and the receivers",
                s.samples,
                why.join(", ")
            ));
        }
        if s.inconsistent_start {
            out.push(format!(
                "{name}: the first fixes' readings disagree with the TOF model by {:.1} times \
                 tof_std_s of {mics} (chi-square test, {} fixes passed over) with no single \
                 microphone to blame: the air temperature (temperature_c of {mics}, or a \
                 temperature_c column) or the microphone positions are off; the tracker \
                 started anyway with the measurement noise taken {:.1} times larger (summary \
                 noise_scale); a reference sender (--reference) estimates the sound speed",
                self.tracker.noise_scale(),
                crate_inconsistent_skipped(),
                self.tracker.noise_scale()
            ));
        }
        if let Some(nis) = s.mean_nis_per_dof
            && nis > NIS_WARNING
            && self.nis_dof_sum >= 4 * NIS_MIN_LINES
        {
            out.push(format!(
                "{name}: the innovations are persistently inconsistent: mean NIS {nis:.2} per \
                 degree of freedom (1 expected; summary mean_nis_per_dof): the TOF model does \
                 not fit the readings: the air temperature (temperature_c), the microphone \
                 positions or tof_std_s of {mics} are off, or --qa-m2-per-s3 is too small for \
                 the motion; a reference sender (--reference) estimates the sound speed"
            ));
        }
        if s.reference_gated_readings > 0 {
            out.push(format!(
                "{name}: {} reference readings were rejected by the gate (summary \
                 reference_gated_readings): they disagree with the reference sender's known \
                 position by more than --gate-sigma standard deviations (missed echoes, \
                 carrier slips; many: the position in {} or a microphone's is off)",
                s.reference_gated_readings,
                self.args
                    .reference
                    .as_deref()
                    .map_or(String::new(), |p| p.display().to_string())
            ));
        }
        for &(time_s, change) in &s.atmosphere_first {
            let w = ultrapose_estimation::AtmosphereWarning::Changed { time_s, change };
            out.push(format!("{name}: {w} (lines flagged atmosphere_changed)"));
        }
        if let Some((from_s, to_s)) = s.atmosphere_span_s {
            let w = ultrapose_estimation::AtmosphereWarning::Flagged {
                samples: s.atmosphere_flagged,
                from_s,
                to_s,
                changes: s.atmosphere_changes,
            };
            out.push(format!(
                "{name}: {w} (flags atmosphere_changed, atmosphere_uncertain, \
                 all_readings_rejected; summary atmosphere_flagged)"
            ));
        }
        if s.reference_stale > 0 {
            let since = match self.stale_since {
                Some((line, t, Some(last))) => format!(
                    "; at the end no reference reading had been used since time {} s (stale \
                     from line {line}, time {} s, on): the reference sender stopped",
                    Secs(last),
                    Secs(t)
                ),
                Some((line, t, None)) => format!(
                    "; no reference reading was used at all (stale from line {line}, time {} \
                     s, on): the reference senders' readings did not reach the filter",
                    Secs(t)
                ),
                None => String::new(),
            };
            out.push(format!(
                "{name}: {} lines had no recent reference reading (flag reference_stale, \
                 summary reference_stale){since}; the atmosphere was held at its last estimate",
                s.reference_stale
            ));
        }
        out
    }

    /// The median of the moving sender's time steps, s.
    fn median_time_step_s(&self) -> Option<f64> {
        ultrapose_sim::stand_still::median(&mut self.time_steps_s.clone())
    }

    /// Whether --sample-period-s fits the data: many samples skipped as not advancing (the
    /// period longer than the data's) or many ticks bridged without a sample (shorter).
    /// Prototype files have no times of their own (they are `k Ts`): nothing to check.
    fn timing_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.prototype {
            return out;
        }
        let Some(median) = self.median_time_step_s() else {
            return out;
        };
        let ts = self.args.sample_period_s;
        let m = round_step(median);
        let name = self.source.source_name();
        let skipped = self.summary.skipped_not_advancing;
        let total = self.summary.samples + skipped;
        if skipped >= MIN_SUSPICIOUS_SAMPLES
            && skipped as f64 > SKIPPED_SHARE_WARNING * total as f64
        {
            let why = if median < 0.75 * ts {
                format!(
                    "--sample-period-s {ts} s is longer than the data's typical time step {m} s \
                     (the median of the moving sender's steps); pass --sample-period-s {m}"
                )
            } else {
                format!(
                    "the moving sender's time steps are irregular (median {m} s, \
                     --sample-period-s {ts} s): samples less than half a period apart are dropped"
                )
            };
            out.push(format!(
                "{name}: {skipped} of {total} samples ({:.1} %) were skipped as not advancing \
                 by a sample period (summary skipped_not_advancing): {why}",
                100.0 * skipped as f64 / total.max(1) as f64
            ));
        }
        let bridged = self.summary.bridged_ticks;
        let samples = self.summary.samples;
        if median >= 1.5 * ts && bridged >= MIN_SUSPICIOUS_SAMPLES && 2 * bridged >= samples {
            out.push(format!(
                "{name}: the filter predicted {bridged} ticks without a sample (summary \
                 bridged_ticks) for {samples} samples: --sample-period-s {ts} s is shorter than \
                 the data's typical time step {m} s (the median of the moving sender's steps); \
                 pass --sample-period-s {m}"
            ));
        }
        out
    }

    /// Reference senders of REF.toml that never appeared in the input.
    fn reference_warnings(&self) -> Vec<String> {
        let Some(refs) = &self.refs else {
            return Vec::new();
        };
        let file = self
            .args
            .reference
            .as_deref()
            .map_or(String::new(), |p| p.display().to_string());
        let input = match &self.args.reference_input {
            Some(p) => format!("--reference-input {}", p.display()),
            None => self.source.source_name().to_string(),
        };
        let seen = self.source.senders();
        let seen = if seen.is_empty() {
            "none".to_string()
        } else {
            seen.join(", ")
        };
        let unseen: Vec<&str> = refs
            .names
            .iter()
            .zip(&self.reference_readings)
            .filter(|(_, n)| **n == 0)
            .map(|(name, _)| name.as_str())
            .collect();
        let mut out = Vec::new();
        for name in &unseen {
            out.push(format!(
                "{file}: reference sender {name:?} never appears in {input} (senders seen: \
                 {seen}); the sender names of the input must match `sender` in {file}"
            ));
        }
        if self.args.compensate && unseen.len() == refs.names.len() {
            out.push(format!(
                "--compensate had nothing to work with: no reference sender of {file} appeared \
                 in {input}, so the readings were neither compensated nor the atmosphere \
                 updated"
            ));
        }
        out
    }

    fn emit(
        &mut self,
        line: u64,
        time_s: f64,
        sender: &str,
        out: &TrackOutput,
        kind: ValueKind,
        temperature_c: Option<f64>,
    ) -> Result<()> {
        let nominal = self.nominal;
        let tracking = out.status != TrackStatus::Initializing;
        let kinematic_error = nominal.filter(|_| tracking).map(|n| out.position_m - n);
        let too_far =
            kinematic_error.filter(|e| e.norm() > JOINTS_INCONSISTENT_M || e.norm().is_nan());
        let joints_inconsistent = too_far.is_some();
        if let Some(e) = too_far {
            let count = self.summary.joints_inconsistent.get_or_insert(0);
            if self.joints_warnings.show() {
                errln!(
                    "warning: {}:{line}: the measured position is {:.1} mm from the \
                     nominal position of --joints {} (kinematic error ({:.1}, {:.1}, {:.1}) mm; \
                     a calibration error is millimetres): the joints do not match the \
                     measurements (another run, a time offset, another robot?); such samples \
                     are flagged joints_inconsistent and counted in the summary",
                    self.source.source_name(),
                    e.norm() * 1e3,
                    self.args
                        .joints
                        .as_deref()
                        .map_or(String::new(), |p| p.display().to_string()),
                    e.x * 1e3,
                    e.y * 1e3,
                    e.z * 1e3,
                );
            }
            *count += 1;
        } else if nominal.is_some() {
            self.summary.joints_inconsistent.get_or_insert(0);
        }
        let s = &mut self.summary;
        s.samples += 1;
        s.bridged_ticks += out.bridged_ticks;
        let names = &self.mics.names;
        let mask_names = |mask: u64| -> Vec<&str> {
            names
                .iter()
                .enumerate()
                .filter(|(i, _)| *i < 64 && mask & (1 << i) != 0)
                .map(|(_, n)| n.as_str())
                .collect()
        };
        let gated = mask_names(out.gated_mask);
        let missing = mask_names(out.missing_mask);
        let excluded = mask_names(out.excluded_mask);
        s.gated_readings += gated.len() as u64;
        s.missing_readings += missing.len() as u64;
        s.excluded_readings += (out.excluded_mask & !out.missing_mask).count_ones() as u64;
        s.reference_gated_readings += u64::from(out.reference_gated);
        let newly = out.excluded_mask & !self.excluded_before;
        // Microphones left to check each other after the exclusion.
        let left = names.len() as u32 - out.excluded_mask.count_ones();
        for (i, name) in names.iter().enumerate().take(64) {
            if out.missing_mask & (1 << i) == 0 {
                self.present_per_channel[i] += 1;
            }
            if out.gated_mask & (1 << i) != 0 {
                self.gated_per_channel[i] += 1;
            }
            if newly & (1 << i) != 0 {
                if left <= 3 {
                    self.excluded_unchecked[i] = true;
                }
                if self.excluded_at[i].is_none() {
                    self.excluded_at[i] = Some((line, time_s));
                }
                if !s.excluded_channels.contains(name) {
                    s.excluded_channels.push(name.clone());
                }
            }
            if self.excluded_before & !out.excluded_mask & (1 << i) != 0 {
                self.readmitted[i] += 1;
            }
        }
        self.excluded_before = out.excluded_mask;
        let mut flags = Vec::new();
        if joints_inconsistent {
            flags.push("joints_inconsistent");
        }
        if !tracking {
            s.initializing += 1;
            match out.init_failure {
                Some(InitFailure::TooFewReadings { .. }) => s.initializing_too_few_readings += 1,
                Some(InitFailure::Untestable) => s.initializing_inconsistent += 1,
                Some(InitFailure::Inconsistent { chi_square, dof }) => {
                    s.initializing_inconsistent += 1;
                    self.worst_init_chi2 =
                        self.worst_init_chi2.max(chi_square / f64::from(dof.max(1)));
                }
                _ => s.initializing_fix_failed += 1,
            }
        }
        if out.status != TrackStatus::Initializing {
            s.slow_noise_fraction = Some(out.slow_noise_fraction);
        }
        if out.status == TrackStatus::Tracking && out.nis_dof > 0 {
            self.nis_sum += out.nis;
            self.nis_dof_sum += u64::from(out.nis_dof);
        }
        if tracking && out.inconsistent_start {
            s.inconsistent_start = true;
            flags.push("inconsistent_start");
        }
        let mirror = out.mirror_m.filter(|_| tracking);
        if let Some(mm) = mirror {
            flags.push("mirror_ambiguous");
            s.mirror_ambiguous += 1;
            if self.mirror_first.is_none() {
                self.mirror_first = Some(MirrorNote {
                    line,
                    time_s,
                    position_m: out.position_m,
                    mirror_m: mm,
                    unused: out.excluded_mask | out.missing_mask,
                });
            }
            self.mirror_last_line = line;
        }
        if tracking && out.unverified {
            flags.push("unverified");
            s.unverified += 1;
            self.unverified_first.get_or_insert((line, time_s));
        }
        if out.inconsistent_readings {
            flags.push("inconsistent_readings");
        }
        if out.degraded_observability {
            flags.push("degraded_observability");
            s.degraded_observability += 1;
        }
        if out.reacquired {
            flags.push("reacquired");
            s.reacquired += 1;
        }
        if out.reinitialized {
            flags.push("reinitialized");
            s.reinitialized += 1;
        }
        if self.slips.iter().any(|&k| k != 0) && kind == ValueKind::Counts {
            flags.push("carrier_slip");
        }
        if tracking {
            let a = out.atmosphere;
            if let Some(c) = a.change {
                flags.push("atmosphere_changed");
                s.atmosphere_changes += 1;
                if s.atmosphere_first.len() < 3 {
                    s.atmosphere_first.push((time_s, c));
                }
            }
            if a.uncertain {
                flags.push("atmosphere_uncertain");
            }
            if a.all_rejected {
                flags.push("all_readings_rejected");
            }
            if a.flagged() {
                s.atmosphere_flagged += 1;
                let from = s.atmosphere_span_s.map_or(time_s, |v| v.0);
                s.atmosphere_span_s = Some((from, time_s));
            }
        }
        let ts = self.tracker.sample_period_s();
        let period = self.refs.as_ref().map(|r| r.period_s);
        let reference_age_s = match (period, out.reference_age_ticks) {
            (Some(_), Some(a)) => Some(a as f64 * ts),
            _ => None,
        };
        // Stale: no reference reading used for more than two reference periods (plus the
        // sample period of the tick grid); never used yet: counted from the clock's start
        // (tick 0, the first sample or a re-initialization), so the first samples, before
        // any reading was due, are not stale.
        let age_ticks = out.reference_age_ticks.unwrap_or(out.tick);
        if let Some(p) = period
            && tracking
            && age_ticks as f64 * ts > 2.0 * p + ts
        {
            flags.push("reference_stale");
            self.summary.reference_stale += 1;
            if self.stale_since.is_none() {
                self.stale_since = Some((
                    line,
                    time_s,
                    out.reference_age_ticks.map(|a| time_s - a as f64 * ts),
                ));
            }
        } else if tracking {
            self.stale_since = None;
        }
        let upper = |c: &nalgebra::Matrix3<f64>| {
            [
                c[(0, 0)],
                c[(0, 1)],
                c[(0, 2)],
                c[(1, 1)],
                c[(1, 2)],
                c[(2, 2)],
            ]
        };
        let line_out = OutLine {
            line,
            time_s,
            sender,
            tick: out.tick,
            status: match out.status {
                TrackStatus::Initializing => "initializing",
                TrackStatus::Initialized => "initialized",
                TrackStatus::Tracking => "tracking",
            },
            position_m: tracking.then(|| out.position_m.coords.into()),
            velocity_m_per_s: tracking.then(|| out.velocity_m_per_s.into()),
            covariance_m2: tracking.then(|| upper(&out.error_covariance_m2)),
            filter_covariance_m2: tracking.then(|| upper(&out.position_covariance_m2)),
            accepted: out.accepted,
            // Not at the first fix: the EKF updates with the fix's own readings there, so
            // the NIS would be biased low (TrackOutput::nis).
            nis: (out.status == TrackStatus::Tracking).then_some(out.nis),
            nis_dof: (out.status == TrackStatus::Tracking).then_some(out.nis_dof),
            gated,
            missing,
            excluded,
            flags,
            mirror_m: mirror.map(|m| m.coords.into()),
            carrier_slips: (kind == ValueKind::Counts).then_some(&self.slips[..]),
            reference_age_s,
            temperature_c,
            kinematic_error_m: kinematic_error.map(|e| e.into()),
        };
        self.text.clear();
        let mut buf = std::mem::take(&mut self.text).into_bytes();
        serde_json::to_writer(&mut buf, &line_out)?;
        self.text = String::from_utf8(buf).context("serde_json writes UTF-8")?;
        self.sink.write_line(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::Secs;

    #[test]
    fn times_in_messages_have_no_float_noise() {
        // 20.4742 - 20.0 prints as 0.47419999999999973 with `{}`.
        assert_eq!(Secs(20.4742 - 20.0).to_string(), "0.4742");
        assert_eq!(Secs(0.47419999999999995).to_string(), "0.4742");
        assert_eq!(Secs(-0.0058).to_string(), "-0.0058");
        assert_eq!(Secs(12.0).to_string(), "12");
        assert_eq!(Secs(f64::NAN).to_string(), "NaN");
    }
}
