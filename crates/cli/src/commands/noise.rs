//! `ultrapose noise`: the stochastic turbulence model of thesis Ch. 6 for a user's geometry.
//!
//! - `covariance`: P_II (6.10) between two rays (unit kernel amplitude) and their correlation;
//! - `compensation`: per microphone, the correlation with reference senders and the residual
//!   STD ratio of the optimal compensation of Sec. 7.2.4;
//! - `fit`: identification of the turbulence model from a recording of static rays.
//!
//! Formats: `MICS.toml` is the microphone file of `ultrapose locate`
//! (`docs/formats-acoustics.md`); `GEOMETRY.toml` and the recording CSV of `fit` are
//! described in the `fit` help text and in [`GeometryFile`].
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::{DMatrix, Point3};
use ultrapose_ingest::setup::read_noise_recording;
use ultrapose_turbulence::compensation::compensation;
use ultrapose_turbulence::identify::{IdentifyOptions, Recording, identify};
use ultrapose_turbulence::space::{
    KernelShape, Ray, SpaceKernel, correlation, p_ii_with_tolerance,
};

use super::locate::open_csv;
use crate::output::{parse_vector, print_json};

/// Arguments of `ultrapose noise`.
#[derive(Debug, clap::Args)]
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

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Kernel {
    /// exp(-|zeta|/D1), thesis (6.6).
    Exponential,
    /// exp(-(|zeta|/D2)^2), thesis (6.7).
    Gaussian,
}

impl Kernel {
    fn shape(self) -> KernelShape {
        match self {
            Kernel::Exponential => KernelShape::Exponential,
            Kernel::Gaussian => KernelShape::Gaussian,
        }
    }
}

fn kernel(shape: Kernel, d: f64) -> Result<SpaceKernel> {
    if !(d.is_finite() && d > 0.0 && d <= 1e3) {
        bail!("--correlation-distance-m = {d} is outside the accepted range (0, 1000] m");
    }
    Ok(SpaceKernel::new(shape.shape(), d)?)
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose noise covariance --ray-a 0.7,0.149,0,1.5,0.149,0 --ray-b 0.5,0.149,0,1.5,0.149,0\n  \
    ultrapose noise covariance --ray-a 0,0,0,1,0,0 --ray-b 0,0,0,0,1,0 --kernel gaussian --correlation-distance-m 0.38 --json\n\n\
    Prints P_II in m^2 for a kernel of unit amplitude (multiply by c1 in s^2/m^2 for s^2) and\n\
    C = P_II(a,b)/sqrt(P_II(a,a) P_II(b,b)). Accurate to 1e-10 relative for any ray length / D\n\
    (tested from 1e-3 to 1e8), also for rays sharing endpoints, collinear (closed form for the\n\
    exponential kernel) or nearly parallel; error_estimate bounds the error of the covariance,\n\
    including a bound on the rounding of the positions in units of D (about 1e-15 x the rays'\n\
    extent and offset / D: above 1e-10 relative once they span more than 1e5 D, e.g. 3e5 m rays\n\
    at D = 0.6 m). Default D = 0.6 m (Table 8.3).")]
struct CovarianceArgs {
    /// First ray: sender x,y,z then microphone x,y,z, m (each within +-1000 m).
    #[arg(long, value_name = "SX,SY,SZ,MX,MY,MZ", allow_hyphen_values = true)]
    ray_a: String,
    /// Second ray: sender x,y,z then microphone x,y,z, m (each within +-1000 m).
    #[arg(long, value_name = "SX,SY,SZ,MX,MY,MZ", allow_hyphen_values = true)]
    ray_b: String,
    /// Spatial kernel.
    #[arg(long, value_enum, default_value_t = Kernel::Exponential)]
    kernel: Kernel,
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

#[derive(serde::Serialize)]
struct CovarianceOut {
    covariance: f64,
    correlation: f64,
    variance_a: f64,
    variance_b: f64,
    error_estimate: f64,
    kernel: &'static str,
    correlation_distance_m: f64,
}

fn kernel_name(k: Kernel) -> &'static str {
    match k {
        Kernel::Exponential => "exponential",
        Kernel::Gaussian => "gaussian",
    }
}

fn run_covariance(args: CovarianceArgs) -> Result<()> {
    let a = parse_ray(&args.ray_a, "--ray-a")?;
    let b = parse_ray(&args.ray_b, "--ray-b")?;
    let k = kernel(args.kernel, args.correlation_distance_m)?;
    let est = p_ii_with_tolerance(&k, &a, &b, 1e-10);
    let va = p_ii_with_tolerance(&k, &a, &a, 1e-10).value_m2;
    let vb = p_ii_with_tolerance(&k, &b, &b, 1e-10).value_m2;
    let out = CovarianceOut {
        covariance: est.value_m2,
        correlation: correlation(&k, &a, &b),
        variance_a: va,
        variance_b: vb,
        error_estimate: est.error_m2,
        kernel: kernel_name(args.kernel),
        correlation_distance_m: args.correlation_distance_m,
    };
    if args.json {
        return print_json(&out);
    }
    println!(
        "P_II(a, b) = {:.10e} m^2 (unit kernel amplitude, {} kernel, D = {} m)",
        out.covariance, out.kernel, out.correlation_distance_m
    );
    println!("P_II(a, a) = {:.10e} m^2, P_II(b, b) = {:.10e} m^2", va, vb);
    println!("correlation C = {:.6}", out.correlation);
    Ok(())
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose noise compensation --sender 0.7,0.149,0 --reference 0.5,0.149,0 --mics mics.toml\n  \
    ultrapose noise compensation --sender 0.7,0.149,0 --reference 0.5,0.149,0 --reference 0.3,0.149,0 \\\n      \
    --mics mics.toml --kernel gaussian --correlation-distance-m 0.38 --json\n\n\
    For each microphone i: K = E{eta v^T} E{v v^T}^-1 with v the reference channels' noise,\n\
    C_r the (multiple) correlation and sqrt(1 - C_r^2) the residual STD over the\n\
    uncompensated STD (thesis Sec. 7.2.4; the reference noises are taken as known).\n\
    MICS.toml is the microphone file of `ultrapose locate` (docs/formats-acoustics.md).")]
struct CompensationArgs {
    /// Moving sender position x,y,z, m.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    sender: String,
    /// Reference sender position x,y,z, m (repeat for several).
    #[arg(
        long,
        value_name = "X,Y,Z",
        required = true,
        allow_hyphen_values = true
    )]
    reference: Vec<String>,
    /// Microphone file (TOML).
    #[arg(long, value_name = "MICS.toml")]
    mics: PathBuf,
    /// Spatial kernel.
    #[arg(long, value_enum, default_value_t = Kernel::Exponential)]
    kernel: Kernel,
    /// Correlation distance D1 (exponential) or D2 (gaussian), m.
    #[arg(long, default_value_t = 0.6, allow_hyphen_values = true)]
    correlation_distance_m: f64,
    /// Print {"microphones": [{"name", "correlation", "residual_std_ratio", "gain"}, ...]}.
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize)]
struct CompensationMic {
    name: String,
    correlation: f64,
    residual_std_ratio: f64,
    gain: Vec<f64>,
}

#[derive(serde::Serialize)]
struct CompensationOut {
    microphones: Vec<CompensationMic>,
}

fn run_compensation(args: CompensationArgs) -> Result<()> {
    let s = parse_coordinates(&args.sender, 3, "--sender")?;
    let sender = Point3::new(s[0], s[1], s[2]);
    let refs = args
        .reference
        .iter()
        .map(|t| parse_coordinates(t, 3, "--reference").map(|v| Point3::new(v[0], v[1], v[2])))
        .collect::<Result<Vec<_>>>()?;
    let k = kernel(args.kernel, args.correlation_distance_m)?;
    let mics = crate::commands::locate::read_mics(&args.mics)?;
    let mut out = CompensationOut {
        microphones: Vec::new(),
    };
    for (name, m) in mics.names.iter().zip(&mics.positions_m) {
        if (m - sender).norm() == 0.0 {
            bail!(
                "{}: microphone {name:?} coincides with --sender",
                args.mics.display()
            );
        }
        let c = compensation(&k, &sender, &refs, m)?;
        out.microphones.push(CompensationMic {
            name: name.clone(),
            correlation: c.correlation,
            residual_std_ratio: c.residual_std_ratio,
            gain: c.gain.iter().copied().collect(),
        });
    }
    if args.json {
        return print_json(&out);
    }
    // One gain per reference sender (the weight of its TOF deviation in the compensation).
    let header = if refs.len() == 1 {
        "gain".to_string()
    } else {
        format!("gains (references 1..{})", refs.len())
    };
    println!("microphone  correlation  residual STD ratio  {header}");
    for m in &out.microphones {
        let gains: Vec<String> = m.gain.iter().map(|g| format!("{g:.4}")).collect();
        println!(
            "{:<10}  {:>11.4}  {:>18.4}  {}",
            m.name,
            m.correlation,
            m.residual_std_ratio,
            gains.join("  ")
        );
    }
    Ok(())
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose noise fit --tof recording.csv --geometry geometry.toml\n  \
    ultrapose noise fit --tof recording.csv --geometry geometry.toml --order 2 --json\n\n\
    RECORDING.csv: a header line `time_s,<column>,...`, then one row per sample: the time in s\n\
    (uniformly spaced) and the TOF of each channel in s (constant offsets are removed; no\n\
    missing cells). Lines starting with # are comments.\n\
    GEOMETRY.toml:\n    \
    kernel = \"exponential\"              # optional: exponential | gaussian\n    \
    [[microphone]]\n    name = \"M1\"\n    position_m = [0.0, 0.0, 0.0]\n    \
    [[sender]]\n    name = \"S1\"\n    position_m = [-0.3, 0.0, 0.0]\n    \
    [[channel]]\n    column = \"S1M1\"\n    sender = \"S1\"\n    microphone = \"M1\"\n\n\
    Needs >= 256 samples; the correlation distance needs channels of different lengths or\n\
    directions (e.g. the layouts of thesis Figs. 6.6, 6.11). On synthetic recordings of the\n\
    thesis model at 2 Hz with the Fig. 6.6 layout, 4000 s recover the STD within 10 % and the\n\
    distance within 20 %; the time constant needs about 16000 s for 20 %.")]
struct FitArgs {
    /// Recording (CSV).
    #[arg(long, value_name = "RECORDING.csv")]
    tof: PathBuf,
    /// Geometry of the channels (TOML).
    #[arg(long, value_name = "GEOMETRY.toml")]
    geometry: PathBuf,
    /// Number of poles of the time model (1..=6); it has order - 1 zeros.
    #[arg(long, default_value_t = 3)]
    order: usize,
    /// Remove a least-squares line from each channel (slow drifts) instead of only the mean.
    #[arg(long)]
    detrend: bool,
    /// Print {"std_at_1m_s", "correlation_distance_m", "poles_hz", "zeros_hz", ...} as JSON.
    #[arg(long)]
    json: bool,
}

/// `GEOMETRY.toml` of `ultrapose noise fit`.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryFile {
    /// `exponential` (default) or `gaussian`.
    #[serde(default)]
    pub kernel: Option<String>,
    /// Microphones.
    #[serde(default)]
    pub microphone: Vec<NamedPoint>,
    /// Senders.
    #[serde(default)]
    pub sender: Vec<NamedPoint>,
    /// Channels: which CSV column is which sender-microphone ray.
    #[serde(default)]
    pub channel: Vec<ChannelEntry>,
}

/// A named position.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedPoint {
    /// Name.
    pub name: String,
    /// Position, m.
    pub position_m: [f64; 3],
}

/// `[[channel]]` of `GEOMETRY.toml`.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelEntry {
    /// CSV column header.
    pub column: String,
    /// Sender name.
    pub sender: String,
    /// Microphone name.
    pub microphone: String,
}

struct Geometry {
    kernel: KernelShape,
    columns: Vec<String>,
    rays: Vec<Ray>,
}

fn read_geometry(path: &Path) -> Result<Geometry> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: GeometryFile = toml::from_str(&text)
        .with_context(|| format!("{}: not a valid geometry file", path.display()))?;
    let kernel = match file
        .kernel
        .as_deref()
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        None | Some("exponential") => KernelShape::Exponential,
        Some("gaussian") => KernelShape::Gaussian,
        Some(other) => bail!(
            "{}: kernel = {other:?} is not accepted (exponential | gaussian)",
            path.display()
        ),
    };
    let points = |list: &[NamedPoint], what: &str| -> Result<HashMap<String, Point3<f64>>> {
        let mut map = HashMap::new();
        for (i, p) in list.iter().enumerate() {
            if p.name.trim().is_empty() || map.contains_key(p.name.trim()) {
                bail!(
                    "{}: {what} {} has an empty or duplicate name {:?}",
                    path.display(),
                    i + 1,
                    p.name
                );
            }
            for (k, v) in p.position_m.iter().enumerate() {
                if !v.is_finite() || v.abs() > 1e3 {
                    bail!(
                        "{}: {what} {:?} position_m[{k}] = {v} is outside the accepted range [-1000, 1000] m",
                        path.display(),
                        p.name
                    );
                }
            }
            map.insert(p.name.trim().to_string(), Point3::from(p.position_m));
        }
        Ok(map)
    };
    let mics = points(&file.microphone, "microphone")?;
    let senders = points(&file.sender, "sender")?;
    if file.channel.is_empty() {
        bail!("{}: no [[channel]] entries", path.display());
    }
    let mut columns = Vec::new();
    let mut rays = Vec::new();
    let mut seen = HashSet::new();
    for (i, c) in file.channel.iter().enumerate() {
        let col = c.column.trim().to_string();
        if col.is_empty() || !seen.insert(col.clone()) {
            bail!(
                "{}: channel {} has an empty or duplicate column {:?}",
                path.display(),
                i + 1,
                c.column
            );
        }
        let s = senders.get(c.sender.trim()).with_context(|| {
            format!(
                "{}: channel {col:?}: sender {:?} is not defined in [[sender]]",
                path.display(),
                c.sender
            )
        })?;
        let m = mics.get(c.microphone.trim()).with_context(|| {
            format!(
                "{}: channel {col:?}: microphone {:?} is not defined in [[microphone]]",
                path.display(),
                c.microphone
            )
        })?;
        if (m - s).norm() == 0.0 {
            bail!(
                "{}: channel {col:?}: sender and microphone coincide (ray length must be > 0 m)",
                path.display()
            );
        }
        columns.push(col);
        rays.push(Ray::new(*s, *m));
    }
    Ok(Geometry {
        kernel,
        columns,
        rays,
    })
}

struct Samples {
    times: Vec<f64>,
    values: DMatrix<f64>,
    sample_period_s: f64,
}

/// Reads the recording with `ultrapose_ingest::setup::read_noise_recording`: every error
/// names the file, the line, the column and the character, and the accepted range; the
/// sampling is checked to be uniform.
fn read_recording(path: &Path, geometry: &Geometry) -> Result<Samples> {
    let rec = read_noise_recording(
        open_csv(path)?,
        path.display().to_string(),
        &geometry.columns,
    )?;
    let n = rec.len();
    if n < 256 {
        bail!(
            "{}: {n} samples, at least 256 needed for the identification",
            path.display()
        );
    }
    let sample_period_s = rec
        .sample_period_s()
        .with_context(|| format!("{}: no sample period", path.display()))?;
    let m = geometry.columns.len();
    Ok(Samples {
        values: DMatrix::from_row_slice(n, m, &rec.tofs_s),
        times: rec.times_s,
        sample_period_s,
    })
}

#[derive(serde::Serialize)]
struct FitOut {
    std_at_1m_s: f64,
    std_relative_standard_error: f64,
    correlation_distance_m: f64,
    correlation_distance_range_m: [f64; 2],
    kernel: &'static str,
    poles_hz: Vec<[f64; 2]>,
    zeros_hz: Vec<[f64; 2]>,
    dominant_time_constant_s: f64,
    spectrum_fit_rms_db: f64,
    /// Fraction of the variance the spectrum fit gives a white component.
    white_variance_fraction: f64,
    space_fit_rms: f64,
    effective_samples: f64,
    sample_period_s: f64,
    samples: usize,
    channel_std_s: Vec<f64>,
}

fn run_fit(args: FitArgs) -> Result<()> {
    if !(1..=6).contains(&args.order) {
        bail!("--order must be in 1..=6, got {}", args.order);
    }
    let geometry = read_geometry(&args.geometry)?;
    let mut samples = read_recording(&args.tof, &geometry)?;
    let n = samples.times.len();
    let period = samples.sample_period_s;
    if args.detrend {
        let t: Vec<f64> = samples.times.iter().map(|t| t - samples.times[0]).collect();
        let tm = t.iter().sum::<f64>() / n as f64;
        let stt: f64 = t.iter().map(|v| (v - tm).powi(2)).sum();
        for mut col in samples.values.column_iter_mut() {
            let ym = col.mean();
            let slope: f64 = t
                .iter()
                .zip(col.iter())
                .map(|(ti, y)| (ti - tm) * (y - ym))
                .sum::<f64>()
                / stt;
            for (y, ti) in col.iter_mut().zip(&t) {
                *y -= ym + slope * (ti - tm);
            }
        }
    }
    let rec = Recording {
        sample_period_s: period,
        rays: geometry.rays.clone(),
        samples: samples.values,
    };
    let opts = IdentifyOptions {
        kernel: geometry.kernel,
        n_poles: args.order,
        n_zeros: args.order - 1,
    };
    let id = identify(&rec, &opts)
        .with_context(|| format!("identifying the model from {}", args.tof.display()))?;
    let pair = |c: &nalgebra::Complex<f64>| [c.re, c.im];
    let out = FitOut {
        std_at_1m_s: id.std_at_1m_s,
        std_relative_standard_error: id.std_relative_standard_error,
        correlation_distance_m: id.correlation_distance_m,
        correlation_distance_range_m: [
            id.correlation_distance_range_m.0,
            id.correlation_distance_range_m.1,
        ],
        kernel: match geometry.kernel {
            KernelShape::Gaussian => "gaussian",
            _ => "exponential",
        },
        poles_hz: id.time_model.poles_hz().iter().map(pair).collect(),
        zeros_hz: id.time_model.zeros_hz().iter().map(pair).collect(),
        dominant_time_constant_s: id.dominant_time_constant_s,
        spectrum_fit_rms_db: id.spectrum_fit_rms_db,
        white_variance_fraction: id.white_variance_fraction,
        space_fit_rms: id.space_fit_rms,
        effective_samples: id.effective_samples,
        sample_period_s: period,
        samples: n,
        channel_std_s: id.channel_std_s.clone(),
    };
    if args.json {
        return print_json(&out);
    }
    println!(
        "turbulence STD at 1 m: {:.4} us (relative standard error {:.1} %)",
        out.std_at_1m_s * 1e6,
        100.0 * out.std_relative_standard_error
    );
    println!(
        "correlation distance ({} kernel): {:.3} m (misfit within 2x of its minimum for {:.3}..{:.3} m; rms misfit {:.3})",
        out.kernel,
        out.correlation_distance_m,
        out.correlation_distance_range_m[0],
        out.correlation_distance_range_m[1],
        out.space_fit_rms
    );
    println!("time model (s = 2 pi f):");
    for p in &out.poles_hz {
        println!("  pole {:+.5} {:+.5}j Hz", p[0], p[1]);
    }
    for z in &out.zeros_hz {
        println!("  zero {:+.5} {:+.5}j Hz", z[0], z[1]);
    }
    println!(
        "  dominant time constant {:.2} s, spectrum fit rms {:.2} dB, {:.0} effective samples",
        out.dominant_time_constant_s, out.spectrum_fit_rms_db, out.effective_samples
    );
    println!(
        "  white component (background, reverberation): {:.2} % of the variance",
        100.0 * out.white_variance_fraction
    );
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
