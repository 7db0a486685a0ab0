//! Track my recording: an installation's `MICS.toml` and `REF.toml` and a CSV recording in,
//! one position per sample of the moving sender out (`time_s x_m y_m z_m`), the run's
//! warnings and summary on standard error.
//!
//! ```text
//! cargo run --release -p ultrapose-installation --example track_recording -- \
//!     MICS.toml REF.toml run.csv
//! ```
//!
//! `tests/example.rs` runs [`track_recording`] on a simulated recording.

use std::error::Error;
use std::io::Write;
use std::path::Path;

use ultrapose_installation::{
    Installation, Measurements, TrackSummary, TrackingOptions, TrackingRun,
};

/// Tracks the moving sender of `recording` (CSV, `docs/formats-measurements.md`) on the
/// installation of `mics` and `references`, writing `time_s x_m y_m z_m` per position to
/// `out`; returns the run's summary.
pub fn track_recording(
    mics: &Path,
    references: &Path,
    recording: &Path,
    out: &mut impl Write,
) -> Result<TrackSummary, Box<dyn Error>> {
    let installation = Installation::from_files(mics, Some(references), None)?;
    let options = TrackingOptions::default();
    let measurements = Measurements::open(recording, None, &options)?;
    let mut run = TrackingRun::new(&installation, options, measurements)?;
    while let Some(sample) = run.next_sample() {
        let s = sample?;
        if s.has_position() {
            let p = s.output.position_m;
            writeln!(out, "{:.3} {:.6} {:.6} {:.6}", s.time_s, p.x, p.y, p.z)?;
        }
    }
    Ok(run.summary().clone())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [mics, references, recording] = &args[..] else {
        return Err("usage: track_recording MICS.toml REF.toml RECORDING.csv".into());
    };
    let mut out = std::io::stdout().lock();
    let summary = track_recording(
        Path::new(mics),
        Path::new(references),
        Path::new(recording),
        &mut out,
    )?;
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    eprintln!("{summary}");
    Ok(())
}
