//! `ultrapose noise`: the stochastic turbulence model of thesis Ch. 6 for a user's geometry.
//!
//! - `covariance`: P_II (6.10) between two rays (unit kernel amplitude) and their correlation;
//! - `compensation`: per microphone, the correlation with reference senders and the residual
//!   STD ratio of the optimal compensation of Sec. 7.2.4;
//! - `fit`: identification of the turbulence model from a recording of static rays; `--out`
//!   writes it as `NOISE.toml` (`docs/formats-acoustics.md`), which [`ultrapose_installation::RoomNoise::read`]
//!   reads for `track --noise-model` and `calibrate-robot rows --noise-model`.
//!
//! Formats: `MICS.toml` is the microphone file of `ultrapose locate`
//! (`docs/formats-acoustics.md`); `GEOMETRY.toml` and the recording CSV of `fit` are
//! described in the `fit` help text and read by `ultrapose_ingest::setup::parse_noise_geometry`.
use std::path::PathBuf;

use anyhow::{Result, bail};
use nalgebra::Point3;
use ultrapose_installation::noise_fit::{NoiseFitOptions, NoiseGeometry, NoiseSamples, fit_noise};
use ultrapose_installation::ray_noise::{Compensation, CompensationError, RayCovariance};
use ultrapose_turbulence::identify::{CARRIER_PERIOD_S, OutlierPolicy};
use ultrapose_turbulence::space::{KernelShape, Ray, SpaceKernel};

use crate::files::{open_csv, parse_position, read_setup_file};
use crate::flag_names::{flagged, spelled, with_flags};
use crate::output::{parse_vector, print_json};
use crate::output_file::{check_not_an_input, write_atomically};

/// Arguments of `ultrapose noise`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose noise covariance --ray-a-m 0.5,0.149,0,1.5,0.149,0 --ray-b-m 0.5,0.149,0,0.5,1.149,0\n  \
    ultrapose noise compensation --mics docs/examples/user-mics.toml --sender-m 0.6,0.3,0.1 --reference-m 0.5,0.2,0.0\n  \
    ultrapose noise fit --input docs/examples/noise-recording.csv --geometry docs/examples/noise-geometry.toml --out NOISE.toml")]
pub struct NoiseArgs {
    #[command(subcommand)]
    command: NoiseCommand,
}

#[derive(Debug, clap::Subcommand)]
enum NoiseCommand {
    /// Covariance P_II (6.10) of the TOF fluctuations of two rays, and their correlation.
    Covariance(CovarianceArgs),
    /// Correlation with reference senders and residual STD ratio per microphone (Sec. 7.2.4).
    Compensation(CompensationArgs),
    /// Estimate STD at 1 m, correlation distance and time model from a recording.
    Fit(FitArgs),
}

/// `--kernel`: the library's [`KernelShape`] by its name, with a help line per value.
fn kernel_parser() -> impl clap::builder::TypedValueParser<Value = KernelShape> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new(KernelShape::Exponential.name()).help("exp(-|zeta|/D1), thesis (6.6)"),
        PossibleValue::new(KernelShape::Gaussian.name()).help("exp(-(|zeta|/D2)^2), thesis (6.7)"),
    ])
    .try_map(|s| s.parse::<KernelShape>())
}

/// `--outliers`: the library's [`OutlierPolicy`] by its name, with a help line per value.
fn outliers_parser() -> impl clap::builder::TypedValueParser<Value = OutlierPolicy> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new(OutlierPolicy::Repair.name())
            .help("Undo carrier slips, interpolate spikes"),
        PossibleValue::new(OutlierPolicy::Refuse.name())
            .help("Refuse a recording with any outlying sample"),
        PossibleValue::new(OutlierPolicy::Keep.name()).help("Fit the samples as they are"),
    ])
    .try_map(|s| s.parse::<OutlierPolicy>())
}

fn kernel(shape: KernelShape, d: f64) -> Result<SpaceKernel> {
    if !(d.is_finite() && d > 0.0 && d <= 1e3) {
        bail!("--correlation-distance-m = {d} is outside the accepted range (0, 1000] m");
    }
    Ok(SpaceKernel::new(shape, d)?)
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose noise covariance --ray-a-m 0.7,0.149,0,1.5,0.149,0 --ray-b-m 0.5,0.149,0,1.5,0.149,0\n  \
    ultrapose noise covariance --ray-a-m 0,0,0,1,0,0 --ray-b-m 0,0,0,0,1,0 --kernel gaussian --correlation-distance-m 0.38 --json\n\n\
    Prints P_II in m^2 for a kernel of unit amplitude (multiply by c1 in s^2/m^2 for s^2) and\n\
    C = P_II(a,b)/sqrt(P_II(a,a) P_II(b,b)). Accurate to 1e-10 relative for any ray length / D\n\
    (tested from 1e-3 to 1e8), also for rays sharing endpoints, collinear (closed form for the\n\
    exponential kernel) or nearly parallel; error_estimate bounds the error of the covariance,\n\
    including a bound on the rounding of the positions in units of D (about 1e-15 x the rays'\n\
    extent and offset / D: above 1e-10 relative once they span more than 1e5 D, e.g. 3e5 m rays\n\
    at D = 0.6 m). Default D = 0.6 m (Table 8.3).")]
struct CovarianceArgs {
    /// First ray: sender x,y,z then microphone x,y,z, m (each within +-1000 m).
    #[arg(
        long = "ray-a-m",
        alias = "ray-a",
        value_name = "SX,SY,SZ,MX,MY,MZ",
        allow_hyphen_values = true
    )]
    ray_a: String,
    /// Second ray: sender x,y,z then microphone x,y,z, m (each within +-1000 m).
    #[arg(
        long = "ray-b-m",
        alias = "ray-b",
        value_name = "SX,SY,SZ,MX,MY,MZ",
        allow_hyphen_values = true
    )]
    ray_b: String,
    /// Spatial kernel.
    #[arg(long, value_parser = kernel_parser(), default_value_t = KernelShape::Exponential)]
    kernel: KernelShape,
    /// Correlation distance D1 (exponential) or D2 (gaussian), m.
    #[arg(long, default_value_t = 0.6, allow_hyphen_values = true)]
    correlation_distance_m: f64,
    /// Print {"covariance": .., "correlation": .., ...} as JSON.
    #[arg(long)]
    json: bool,
}

/// Largest coordinate accepted for a point, m (as the scenario and robot files' geometry;
/// beyond it squared distances lose the digits the quadrature needs).
const MAX_COORDINATE_M: f64 = 1000.0;

/// `n` comma-separated coordinates (m), each within +-[`MAX_COORDINATE_M`].
fn parse_coordinates(text: &str, n: usize, what: &str) -> Result<Vec<f64>> {
    let v = parse_vector(text, n, what)?;
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| x.abs() > MAX_COORDINATE_M)
    {
        bail!(
            "{what}: component {} = {x} m is outside the accepted range [-{MAX_COORDINATE_M}, {MAX_COORDINATE_M}] m",
            i + 1
        );
    }
    Ok(v)
}

fn parse_ray(text: &str, what: &str) -> Result<Ray> {
    let v = parse_coordinates(text, 6, what)?;
    let r = Ray::new(Point3::new(v[0], v[1], v[2]), Point3::new(v[3], v[4], v[5]));
    if r.length_m() == 0.0 {
        bail!("{what}: sender and microphone coincide (a ray needs a length > 0 m)");
    }
    Ok(r)
}

fn run_covariance(args: CovarianceArgs) -> Result<()> {
    let a = parse_ray(&args.ray_a, "--ray-a-m")?;
    let b = parse_ray(&args.ray_b, "--ray-b-m")?;
    let k = kernel(args.kernel, args.correlation_distance_m)?;
    let out = RayCovariance::new(&k, &a, &b);
    if args.json {
        return print_json(&out);
    }
    out!("{out}")?;
    Ok(())
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose noise compensation --sender-m 0.7,0.149,0 --reference-m 0.5,0.149,0 --mics mics.toml\n  \
    ultrapose noise compensation --sender-m 0.7,0.149,0 --reference-m 0.5,0.149,0 --reference-m 0.3,0.149,0 \\\n      \
    --mics mics.toml --kernel gaussian --correlation-distance-m 0.38 --json\n\n\
    For each microphone i: K = E{eta v^T} E{v v^T}^-1 with v the reference channels' noise,\n\
    C_r the (multiple) correlation and sqrt(1 - C_r^2) the residual STD over the\n\
    uncompensated STD (thesis Sec. 7.2.4; the reference noises are taken as known).\n\
    MICS.toml is the microphone file of `ultrapose locate` (docs/formats-acoustics.md).")]
struct CompensationArgs {
    /// Moving sender position x,y,z, m (each within +-50 m).
    #[arg(
        long = "sender-m",
        alias = "sender",
        value_name = "X,Y,Z",
        allow_hyphen_values = true
    )]
    sender: String,
    /// Reference sender position x,y,z, m, each within +-50 m (repeat for several).
    #[arg(
        long = "reference-m",
        alias = "reference",
        value_name = "X,Y,Z",
        required = true,
        allow_hyphen_values = true
    )]
    reference: Vec<String>,
    /// Microphone file (TOML).
    #[arg(long, value_name = "MICS.toml")]
    mics: PathBuf,
    /// Spatial kernel.
    #[arg(long, value_parser = kernel_parser(), default_value_t = KernelShape::Exponential)]
    kernel: KernelShape,
    /// Correlation distance D1 (exponential) or D2 (gaussian), m.
    #[arg(long, default_value_t = 0.6, allow_hyphen_values = true)]
    correlation_distance_m: f64,
    /// Print {"microphones": [{"name", "correlation", "residual_std_ratio", "gain"}, ...]}.
    #[arg(long)]
    json: bool,
}

fn run_compensation(args: CompensationArgs) -> Result<()> {
    let sender = parse_position(&args.sender, "--sender-m")?;
    let refs = args
        .reference
        .iter()
        .map(|t| parse_position(t, "--reference-m"))
        .collect::<Result<Vec<_>>>()?;
    let k = kernel(args.kernel, args.correlation_distance_m)?;
    let mics = crate::files::read_mics(&args.mics)?;
    let named = mics.names.iter().map(String::as_str).zip(&mics.positions_m);
    let out = match Compensation::new(&k, &sender, &refs, named) {
        Ok(out) => out,
        Err(CompensationError::MicrophoneAtSender(name)) => bail!(
            "{}: microphone {name:?} coincides with --sender-m",
            args.mics.display()
        ),
        Err(e) => return Err(e.into()),
    };
    if args.json {
        return print_json(&out);
    }
    out!("{out}")?;
    Ok(())
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose noise fit --input recording.csv --geometry geometry.toml\n  \
    ultrapose noise fit --input recording.csv --geometry geometry.toml --order 2 --json\n  \
    ultrapose noise fit --input recording.csv --geometry geometry.toml --out NOISE.toml\n\n\
    RECORDING.csv: a header line `time_s,<column>,...`, then one row per sample: the time in s\n\
    (uniformly spaced) and the TOF of each channel in s (constant offsets are removed; no\n\
    missing cells). Lines starting with # are comments.\n\
    GEOMETRY.toml:\n    \
    kernel = \"exponential\"              # optional: exponential | gaussian\n    \
    [[microphone]]\n    name = \"M1\"\n    position_m = [0.0, 0.0, 0.0]\n    \
    [[sender]]\n    name = \"S1\"\n    position_m = [-0.3, 0.0, 0.0]\n    \
    [[channel]]\n    column = \"S1M1\"\n    sender = \"S1\"\n    microphone = \"M1\"\n\
    Positions in metres, each coordinate within +-50 m; rays longer than 0 m and at most 5 m\n\
    (the sensor reaches about 2 m); names unique; unknown keys are refused. Every error names\n\
    the file, line, column, field and the accepted range (docs/examples/noise-geometry.toml\n\
    is an example).\n\n\
    Screening: carrier slips (jumps by whole 25 us periods) are undone and spikes (beyond 8\n\
    robust STDs of a running median) interpolated, and counted; a channel with spikes and\n\
    slip starts in more than 1 % of its samples is refused (--outliers). A least-squares\n\
    line is removed from each channel (--no-detrend keeps it, and warns when it carries\n\
    over 5 % of the variance).\n\
    Time model: maximum likelihood (Whittle) on the periodogram at every Fourier frequency\n\
    between 1/(duration) and the Nyquist frequency, with the exact spectrum of the sampled\n\
    continuous model plus a white floor; with several channels the joint likelihood of their\n\
    cross-spectra (a white level per channel) follows. Each pole and zero gets its ln-spread\n\
    (the standard deviation of ln|root| from the Fisher information): 'not identified' above\n\
    1 (a factor e). A recording indistinguishable from white noise (likelihood ratio below 30)\n\
    is reported as having no correlated component.\n\
    Needs >= 256 samples, and warns when the fitted time constant exceeds a tenth of the\n\
    recording (refuses above half of it: too short, or drifting). The correlation distance\n\
    needs channels of different lengths or directions (e.g. the layouts of thesis Figs. 6.6,\n\
    6.11); otherwise it is reported undetermined and the STD at 1 m assumes D = 0.6 m. With\n\
    three or more channels the distance and the STD come from a generalized least-squares\n\
    fit of the channels' cross-covariances (95 % interval of D, standard error of the STD),\n\
    whose chi-square tests the kernel shape (a warning when it does not fit: try the other).\n\
    On synthetic recordings of the thesis model at 2 Hz with the Fig. 6.6 layout, 4000 s\n\
    recover the STD within 10 %, the distance within 20 % (its ln-spread about 0.045) and\n\
    the time constant within 20 % (16 of 16 seeds), the fast zero identified for 11 of 16;\n\
    1000 s, the thesis's length, leave the time constant within 20 % for 13 of 16.")]
struct FitArgs {
    /// Recording (CSV).
    #[arg(long = "input", alias = "tof", value_name = "RECORDING.csv")]
    tof: PathBuf,
    /// Geometry of the channels (TOML).
    #[arg(long, value_name = "GEOMETRY.toml")]
    geometry: PathBuf,
    /// Number of poles of the time model (1..=6); it has order - 1 zeros.
    #[arg(long, default_value_t = 3)]
    order: usize,
    /// Remove a least-squares line from each channel (the default; kept for compatibility).
    #[arg(long, overrides_with = "no_detrend")]
    detrend: bool,
    /// Keep slow drifts: remove only the mean of each channel.
    #[arg(long, overrides_with = "detrend")]
    no_detrend: bool,
    /// Outlying samples (carrier slips, spikes): repair (at most 1 % of a channel), refuse
    /// any, or keep them in the fit (counted either way).
    #[arg(long, value_parser = outliers_parser(), default_value_t = OutlierPolicy::Repair)]
    outliers: OutlierPolicy,
    /// Carrier period for the slip detection, s (0 disables it).
    #[arg(long, default_value_t = CARRIER_PERIOD_S)]
    carrier_period_s: f64,
    /// Fit the time model to the channel-averaged spectrum only (no joint likelihood).
    #[arg(long)]
    channel_average: bool,
    /// Print {"std_at_1m_s", "correlation_distance_m", "poles_hz", "zeros_hz", ...} as JSON.
    #[arg(long)]
    json: bool,
    /// Write the fitted model to this file (NOISE.toml, docs/formats-acoustics.md),
    /// atomically, for `track --noise-model` and `calibrate-robot rows --noise-model`. A
    /// recording without a correlated component writes no file (an error after the fit is
    /// printed).
    #[arg(long, value_name = "NOISE.toml")]
    out: Option<PathBuf>,
}

/// Removes the spinner when the fit ends, also on an early error return.
struct SpinnerGuard(Option<crate::progress::Progress>);

impl Drop for SpinnerGuard {
    fn drop(&mut self) {
        if let Some(p) = &self.0 {
            p.finish();
        }
    }
}

/// The flags of the [`NoiseFitOptions`] fields the library's messages name.
const FLAGS: [(&str, &str); 3] = [
    ("NoiseFitOptions::outliers = ", "--outliers "),
    (
        "(NoiseFitOptions::detrend = true removes it)",
        "(drop --no-detrend to remove it)",
    ),
    (
        "(NoiseFitOptions::detrend = false keeps it)",
        "(--no-detrend keeps it)",
    ),
];

fn run_fit(args: FitArgs) -> Result<()> {
    let options = NoiseFitOptions {
        order: args.order,
        detrend: !args.no_detrend,
        outliers: args.outliers,
        carrier_period_s: args.carrier_period_s,
        joint: !args.channel_average,
    };
    // Before the recording is read (fit_noise checks them too).
    options.validate()?;
    if let Some(out) = &args.out {
        check_not_an_input(
            "--out",
            out,
            &[("--input", &args.tof), ("--geometry", &args.geometry)],
        )?;
    }
    let geometry = NoiseGeometry::parse(
        &read_setup_file(&args.geometry)?,
        &args.geometry.display().to_string(),
    )?;
    // Long recordings (hours at several hertz) take seconds to read and fit: a spinner on a
    // terminal.
    let spinner = SpinnerGuard(crate::progress::Progress::spinner(&format!(
        "reading {} and fitting the noise model",
        args.tof.display()
    )));
    let recording = args.tof.display().to_string();
    let samples = NoiseSamples::read(open_csv(&args.tof)?, &recording, &geometry)?;
    let fitted = fit_noise(&geometry, samples, &options);
    drop(spinner);
    let report = fitted.map_err(|e| spelled(e, &FLAGS))?;
    for w in &report.warnings {
        errln!("warning: {}", flagged(w));
    }
    for n in report.notes() {
        errln!("note: {}", with_flags(n.to_string(), &FLAGS));
    }
    if args.json {
        print_json(&report)?;
    } else {
        out!("{report}")?;
    }
    if let Some(path) = &args.out {
        let file = report.model_file(&path.display().to_string())?;
        write_atomically(path, file.to_toml(&report.model_header()).as_bytes())?;
        crate::output_file::report_written(path);
    }
    Ok(())
}

/// Runs the subcommand.
pub fn run(args: NoiseArgs) -> Result<()> {
    match args.command {
        NoiseCommand::Covariance(a) => run_covariance(a),
        NoiseCommand::Compensation(a) => run_compensation(a),
        NoiseCommand::Fit(a) => run_fit(a),
    }
}
