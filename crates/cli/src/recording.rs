//! `ultrapose simulate --record DIR`: a simulated run's sensor readings written as the input
//! files of `ultrapose track` by [`ultrapose_installation::simulated_recording`] (its docs
//! list the files), and `README.md` with the `ultrapose track` command that reads them. The
//! directory holds one set, the old recording or this one, never a mix.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use ultrapose_installation::simulated_recording::{RecordingFileOptions, write_recording_files};
use ultrapose_sim::SensorRecording;

use crate::files::write_atomically;
use crate::output_file::OutputDir;

/// The output of the README's track command, written into the recording directory.
pub const TRACKED_FILE: &str = "track.jsonl";

/// The files a recording writes: the library's and the README.
pub const RECORDING_FILES: &[&str] = &[
    "mics.toml",
    "ref.toml",
    "measurements.csv",
    "joints.csv",
    "truth.csv",
    "README.md",
];

/// Who wrote the files (their first comment line).
const WRITTEN_BY: &str = "`ultrapose simulate --record`";

/// What the files cannot know from the recording itself.
pub struct RecordContext<'a> {
    /// Scenario or preset name.
    pub name: &'a str,
    /// The seed of the run.
    pub seed: u64,
    /// The EKF's `q_a` in the simulation, m^2/s^3.
    pub qa_m2_per_s3: f64,
    /// Whether the simulation compensated the noise with the reference senders.
    pub compensated: bool,
    /// Whether the joints are those of the nominal PUMA 600 `ultrapose track --joints`
    /// assumes (false: no `joints.csv`).
    pub nominal_puma: bool,
}

/// The `ultrapose track` command for the files in `dir`.
pub fn track_command(dir: &Path, rec: &SensorRecording, ctx: &RecordContext<'_>) -> String {
    let d = dir.display();
    let mut cmd = format!(
        "ultrapose track --mics {d}/mics.toml --reference {d}/ref.toml --input {d}/measurements.csv"
    );
    if ctx.nominal_puma {
        let _ = write!(cmd, " --joints {d}/joints.csv");
    }
    let _ = write!(
        cmd,
        " --sample-period-s {} --qa-m2-per-s3 {:e}",
        rec.sample_period_s(),
        ctx.qa_m2_per_s3
    );
    if ctx.compensated {
        cmd.push_str(" --compensate");
    }
    let _ = write!(cmd, " --out {d}/{TRACKED_FILE}");
    cmd
}

/// Writes the files of the module docs into `dir` (created if needed): the library's
/// ([`write_recording_files`]) and the README, each written atomically.
///
/// # Errors
/// The directory cannot be created or a file cannot be written.
pub fn write_recording(dir: &Path, rec: &SensorRecording, ctx: &RecordContext<'_>) -> Result<()> {
    // One set: the old recording or this one, never a mix (a stale joints.csv of an earlier
    // recording with joints goes with the old set). The old README's track command wrote
    // [`TRACKED_FILE`] into the directory: it tracked the old recording and goes with it, so
    // that recording again into the same directory (docs/workflow.md run twice) works.
    let out = OutputDir::create(dir, |name| {
        RECORDING_FILES.contains(&name) || name == TRACKED_FILE
    })
    .context("the recording directory")?;
    if dir.join(TRACKED_FILE).is_file() {
        errln!(
            "note: {} tracked the previous recording: it is replaced with it",
            dir.join(TRACKED_FILE).display()
        );
    }
    let options = RecordingFileOptions {
        written_by: WRITTEN_BY,
        joints: ctx.nominal_puma,
    };
    write_recording_files(out.path(), rec, &options)?;
    write_atomically(
        &out.path().join("README.md"),
        readme(dir, rec, ctx).as_bytes(),
    )?;
    out.finish()
}

fn readme(dir: &Path, rec: &SensorRecording, ctx: &RecordContext<'_>) -> String {
    let pulses = rec.samples().iter().filter(|s| s.moving_pulse).count();
    format!(
        "# Simulated recording: {name}, seed {seed}\n\n\
         Written by `ultrapose simulate --record`. {pulses} pulses of the moving sender `S` and {refs} of \
         the reference senders, sample period {ts} s, acoustic delay {td} s, no hardware delay. \
         The simulation's EKF used q_a = {qa:e} m^2/s^3{comp}.\n\n\
         Track them as a real recording:\n\n```sh\n{cmd}\n```\n\n\
         and compare the tracked positions with the truth (error per axis, NEES, flagged and \
         unflagged samples):\n\n```sh\nultrapose compare --estimate {d}/{TRACKED_FILE} --truth {d}/truth.csv\n```\n\n\
         `ultrapose track` models every reading as white noise of `tof_std_s`; \
         the simulated turbulence is correlated in time and space (Sec. 6).\n",
        name = ctx.name,
        seed = ctx.seed,
        refs = rec.reference_pulses().len(),
        ts = rec.sample_period_s(),
        td = rec.acoustic_delay_s(),
        qa = ctx.qa_m2_per_s3,
        comp = if ctx.compensated {
            ", compensated with the reference senders (Sec. 7.2.4)"
        } else {
            ""
        },
        cmd = track_command(dir, rec, ctx),
        d = dir.display(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use ultrapose_installation::simulated_recording::RECORDING_DATA_FILES;

    #[test]
    fn the_recording_files_are_the_librarys_and_the_readme() {
        let mut library = RECORDING_DATA_FILES.to_vec();
        library.push("README.md");
        assert_eq!(RECORDING_FILES, library.as_slice());
    }
}
