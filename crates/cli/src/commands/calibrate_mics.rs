//! `ultrapose calibrate-mics`: microphone positions (and optionally the hardware delay, the
//! speed of sound and its vertical gradient, (7.6)) from TOFs measured at known sender
//! positions (Sec. 7.3).
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::sound_speed_from_temperature;
use ultrapose_installation::mic_calibration::{
    MicCalibrationOptions, ReadingNoise, calibrate_from,
};

use crate::files::{check_not_an_input, open_csv, report_written, write_atomically};
use crate::flag_names::flagged;
use crate::output::print_json;

/// Arguments of `ultrapose calibrate-mics`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose calibrate-mics --input cal.csv > mics.toml\n  \
    ultrapose calibrate-mics --input cal.csv --sound-speed-m-per-s 343.2 --hardware-delay-s 0 --json\n  \
    ultrapose calibrate-mics --input cal.csv --tof-std-s 2e-8 --readings-per-average 6000 --out mics.toml\n  \
    ultrapose calibrate-mics --input cal.csv --estimate-gradient --gradient-reference-m 0.5,0.2,0 --out mics.toml\n\n\
    CAL.csv has columns x_m,y_m,z_m (the known sender position) then one column per microphone\n\
    (its averaged TOF in seconds, empty if missing). Without --sound-speed-m-per-s/--temperature-c the\n\
    speed of sound is estimated, without --hardware-delay-s the hardware delay. Each microphone\n\
    needs 4 non-coplanar sender positions, and all microphones together one more reading per\n\
    estimated shared unknown (speed of sound, hardware delay): with both estimated, 5 positions\n\
    seen by every one of 2 or more microphones suffice, a single microphone needs 6. The result\n\
    is a MICS.toml that `ultrapose locate` reads. A chi-square that is implausible for its\n\
    degrees of freedom (p-value below 1e-6: a gross outlier, a wrong --tof-std-s) is reported on\n\
    standard error, in the MICS.toml comments and in the JSON (status `inconsistent`), with the\n\
    row whose removal leaves the most plausible chi-square (highest p-value for its degrees of\n\
    freedom) and its worst microphone; --exclude-line drops such a row.\n\
    --estimate-gradient also estimates the vertical gradient n_grad of the inverse sound speed\n\
    ((7.6): n(z) = n_r + n_grad (z - z_ref), the model of the filters and calibrate-robot) and\n\
    writes MICS.toml's [inverse_speed] table instead of a constant speed; the sender positions\n\
    must span height (RMS spread of their z at least 0.05 m). Without it, when the positions\n\
    span enough height, the gradient is tested and a significant one is warned about.\n\
    --tof-std-s is the noise of one averaged TOF of CAL.csv (it weights the fit); the tof_std_s\n\
    written into MICS.toml is the noise of ONE raw reading, which locate and track assume:\n\
    --reading-tof-std-s, or estimated with --readings-per-average N, else 1e-7 s.\n\
    Formats: docs/formats-acoustics.md.")]
pub struct CalibrateMicsArgs {
    /// Calibration data (CSV).
    #[arg(long = "input", alias = "data", value_name = "CAL.csv")]
    data: PathBuf,
    /// Known speed of sound, m/s (else estimated).
    #[arg(
        long = "sound-speed-m-per-s",
        alias = "sound-speed",
        value_name = "M_PER_S",
        conflicts_with = "temperature_c"
    )]
    sound_speed: Option<f64>,
    /// Known air temperature, degC (speed of sound by (1.4); else estimated).
    #[arg(long, value_name = "DEGC")]
    temperature_c: Option<f64>,
    /// Known hardware delay, s (else estimated).
    #[arg(long = "hardware-delay-s", alias = "hardware-delay", value_name = "S")]
    hardware_delay: Option<f64>,
    /// Standard deviation of one averaged TOF of CAL.csv (a cell of the file), s: weights the
    /// fit and its chi-square. Not what MICS.toml's tof_std_s means (see --reading-tof-std-s).
    #[arg(
        long = "tof-std-s",
        alias = "tof-std",
        value_name = "S",
        default_value_t = 1e-7
    )]
    tof_std: f64,
    /// The tof_std_s to write into MICS.toml: the standard deviation of ONE raw TOF reading,
    /// s, as `locate` and `track` use it (default: 1e-7 s, MICS.toml's default, or the
    /// estimate of --readings-per-average).
    #[arg(long, value_name = "S", conflicts_with = "readings_per_average")]
    reading_tof_std_s: Option<f64>,
    /// How many raw readings each TOF of CAL.csv averages: MICS.toml's tof_std_s is then
    /// estimated from the calibration residuals, sqrt(chi-square / degrees of freedom) *
    /// --tof-std-s * sqrt(N) (white reading noise assumed).
    #[arg(long, value_name = "N")]
    readings_per_average: Option<u64>,
    /// Write the MICS.toml here (atomically) instead of standard output.
    #[arg(long, value_name = "MICS.toml")]
    out: Option<PathBuf>,
    /// Print the result as JSON instead of MICS.toml.
    #[arg(long)]
    json: bool,
    /// Leave out the data row on this line of CAL.csv (1-based, as in the messages); repeatable.
    #[arg(long, value_name = "LINE")]
    exclude_line: Vec<u64>,
    /// Also estimate the vertical gradient of the inverse sound speed, n_grad (thesis (7.6)),
    /// and write MICS.toml's `[inverse_speed]` (n_r, n_grad, reference_m) instead of a constant
    /// speed. Needs sender positions whose heights spread by at least 0.05 m (RMS).
    #[arg(long)]
    estimate_gradient: bool,
    /// The reference point of `[inverse_speed]`, m, "x,y,z" (only its height matters; e.g. the
    /// reference sender's position of REF.toml). Default: the centroid of the sender
    /// positions.
    #[arg(
        long,
        value_name = "X,Y,Z",
        requires = "estimate_gradient",
        allow_hyphen_values = true
    )]
    gradient_reference_m: Option<String>,
}

fn parse_point(flag: &str, text: &str) -> Result<Point3<f64>> {
    let v: Vec<f64> = text
        .split(',')
        .map(|c| c.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{flag} {text:?}: {e}; accepted: x,y,z in metres"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite() || x.abs() > 50.0) {
        bail!("{flag} {text:?}: accepted: three numbers x,y,z, each in [-50, 50] m");
    }
    Ok(Point3::new(v[0], v[1], v[2]))
}

/// Runs the subcommand.
pub fn run(args: CalibrateMicsArgs) -> Result<()> {
    if let Some(out) = &args.out {
        check_not_an_input("--out", out, &[("--input", &args.data)])?;
    }
    // The ranges are MicCalibrationOptions::validate's (called by calibrate_from).
    let sound_speed = match (args.sound_speed, args.temperature_c) {
        (Some(c), _) => Some(c),
        (None, Some(t)) => Some(sound_speed_from_temperature(t).context("--temperature-c")?),
        (None, None) => None,
    };
    let path = &args.data;
    let gradient_reference_m = args
        .gradient_reference_m
        .as_deref()
        .map(|t| parse_point("--gradient-reference-m", t))
        .transpose()?;
    let options = MicCalibrationOptions {
        sound_speed_m_per_s: sound_speed,
        hardware_delay_s: args.hardware_delay,
        tof_std_s: args.tof_std,
        reading_noise: match (args.reading_tof_std_s, args.readings_per_average) {
            (Some(s), _) => ReadingNoise::Given(s),
            (None, Some(n)) => ReadingNoise::PerAverage(n),
            (None, None) => ReadingNoise::Default,
        },
        exclude_lines: args.exclude_line.clone(),
        estimate_gradient: args.estimate_gradient,
        gradient_reference_m,
    };
    // CAL.csv is read by ultrapose_ingest::setup::read_calibration: every error names the
    // file, the line, the column and the character, and the accepted range.
    let report = calibrate_from(open_csv(path)?, &path.display().to_string(), &options)?;
    for w in &report.warnings {
        errln!("warning: {}", flagged(w));
    }
    if args.json {
        return print_json(&report);
    }
    let text = flagged(&report);
    match &args.out {
        Some(p) => {
            write_atomically(p, text.as_bytes())
                .with_context(|| format!("writing --out {}", p.display()))?;
            report_written(p);
            Ok(())
        }
        None => {
            out!("{text}")?;
            Ok(())
        }
    }
}
