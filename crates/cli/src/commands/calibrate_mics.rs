//! `ultrapose calibrate-mics`: microphone positions (and optionally the hardware delay and the
//! speed of sound) from TOFs measured at known sender positions (Sec. 7.3).
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::sound_speed_from_temperature;
use ultrapose_acoustics::calibration::{CalibrationSetup, calibrate};
use ultrapose_ingest::setup::read_calibration;

use super::locate::{MicrophoneEntry, MicsFile, open_csv};
use crate::output::print_json;
use crate::output_file::{check_not_an_input, write_atomically};

/// Arguments of `ultrapose calibrate-mics`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose calibrate-mics --data cal.csv > mics.toml\n  \
    ultrapose calibrate-mics --data cal.csv --sound-speed 343.2 --hardware-delay 0 --json\n\n\
    CAL.csv has columns x_m,y_m,z_m (the known sender position) then one column per microphone\n\
    (its averaged TOF in seconds, empty if missing). Without --sound-speed/--temperature-c the\n\
    speed of sound is estimated, without --hardware-delay the hardware delay: each needs one\n\
    more sender position (4 with both known, 6 with both estimated). The result is a MICS.toml\n\
    that `ultrapose locate` reads. Formats: docs/formats-acoustics.md.")]
pub struct CalibrateMicsArgs {
    /// Calibration data (CSV).
    #[arg(long, value_name = "CAL.csv")]
    data: PathBuf,
    /// Known speed of sound, m/s (else estimated).
    #[arg(long, conflicts_with = "temperature_c")]
    sound_speed: Option<f64>,
    /// Known air temperature, degC (speed of sound by (1.4); else estimated).
    #[arg(long)]
    temperature_c: Option<f64>,
    /// Known hardware delay, s (else estimated).
    #[arg(long)]
    hardware_delay: Option<f64>,
    /// Standard deviation of one (averaged) TOF, s.
    #[arg(long, default_value_t = 1e-7)]
    tof_std: f64,
    /// Write the MICS.toml here (atomically) instead of standard output.
    #[arg(long, value_name = "MICS.toml")]
    out: Option<PathBuf>,
    /// Print the result as JSON instead of MICS.toml.
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize)]
struct JsonMic {
    name: String,
    position_m: [f64; 3],
    std_m: [f64; 3],
    linear_position_m: [f64; 3],
}

#[derive(serde::Serialize)]
struct JsonOut {
    microphones: Vec<JsonMic>,
    sound_speed_m_per_s: f64,
    sound_speed_std_m_per_s: f64,
    hardware_delay_s: f64,
    hardware_delay_std_s: f64,
    residual_rms_s: f64,
    chi_square: f64,
    degrees_of_freedom: usize,
}

/// Runs the subcommand.
pub fn run(args: CalibrateMicsArgs) -> Result<()> {
    if let Some(out) = &args.out {
        check_not_an_input("--out", out, &[("--data", &args.data)])?;
    }
    if !(args.tof_std > 0.0 && args.tof_std < 1.0) {
        bail!(
            "--tof-std = {} is outside the accepted range (0, 1) s",
            args.tof_std
        );
    }
    let sound_speed = match (args.sound_speed, args.temperature_c) {
        (Some(c), _) => {
            if !(c > 0.0 && c < 1e4) {
                bail!("--sound-speed = {c} is outside the accepted range (0, 10000) m/s");
            }
            Some(c)
        }
        (None, Some(t)) => Some(sound_speed_from_temperature(t).context("--temperature-c")?),
        (None, None) => None,
    };
    if let Some(h) = args.hardware_delay
        && (!h.is_finite() || h.abs() >= 1.0)
    {
        bail!("--hardware-delay = {h} is outside the accepted range (-1, 1) s");
    }
    let path = &args.data;
    // CAL.csv is read by ultrapose_ingest::setup::read_calibration: every error names the
    // file, the line, the column and the character, and the accepted range.
    let data = read_calibration(open_csv(path)?, path.display().to_string())?;
    let names = data.microphones;
    let senders: Vec<Point3<f64>> = data.rows.iter().map(|r| Point3::from(r.sender_m)).collect();
    let tofs: Vec<Vec<Option<f64>>> = data.rows.into_iter().map(|r| r.tofs_s).collect();
    let setup = CalibrationSetup {
        sound_speed_m_per_s: sound_speed,
        hardware_delay_s: args.hardware_delay,
        tof_sigma_s: args.tof_std,
        ..Default::default()
    };
    let cal = calibrate(&senders, &tofs, &setup)
        .with_context(|| format!("calibrating from {}", path.display()))?;
    let std = |i: usize| {
        let c = &cal.mic_covariances_m2[i];
        [c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt()]
    };
    if args.json {
        let out = JsonOut {
            microphones: names
                .iter()
                .enumerate()
                .map(|(i, n)| JsonMic {
                    name: n.clone(),
                    position_m: cal.mics_m[i].coords.into(),
                    std_m: std(i),
                    linear_position_m: cal.linear_mics_m[i].coords.into(),
                })
                .collect(),
            sound_speed_m_per_s: cal.sound_speed_m_per_s,
            sound_speed_std_m_per_s: cal.sound_speed_std_m_per_s,
            hardware_delay_s: cal.hardware_delay_s,
            hardware_delay_std_s: cal.hardware_delay_std_s,
            residual_rms_s: cal.residual_rms_s,
            chi_square: cal.chi_square,
            degrees_of_freedom: cal.degrees_of_freedom,
        };
        return print_json(&out);
    }
    let file = MicsFile {
        sound_speed_m_per_s: Some(cal.sound_speed_m_per_s),
        temperature_c: None,
        hardware_delay_s: cal.hardware_delay_s,
        tof_std_s: args.tof_std,
        inverse_speed: None,
        microphone: names
            .iter()
            .enumerate()
            .map(|(i, n)| MicrophoneEntry {
                name: n.clone(),
                position_m: cal.mics_m[i].coords.into(),
                tof_std_s: None,
            })
            .collect(),
    };
    let mut text = format!(
        "# Calibrated by `ultrapose calibrate-mics` from {} ({} sender positions).\n\
         # sound speed {:.4} +- {:.4} m/s, hardware delay {:.4e} +- {:.1e} s, residual RMS {:.3e} s,\n\
         # chi-square {:.2} on {} degrees of freedom.\n",
        path.display(),
        senders.len(),
        cal.sound_speed_m_per_s,
        cal.sound_speed_std_m_per_s,
        cal.hardware_delay_s,
        cal.hardware_delay_std_s,
        cal.residual_rms_s,
        cal.chi_square,
        cal.degrees_of_freedom
    );
    for (i, n) in names.iter().enumerate() {
        let s = std(i);
        text.push_str(&format!(
            "# {n}: position std ({:.3e}, {:.3e}, {:.3e}) m\n",
            s[0], s[1], s[2]
        ));
    }
    text.push_str(&toml::to_string(&file).context("serializing the microphone file")?);
    match &args.out {
        Some(p) => write_atomically(p, text.as_bytes())
            .with_context(|| format!("writing --out {}", p.display())),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}
