//! A simulated run's sensor readings ([`SensorRecording`]) as the files of a real
//! installation (`docs/formats-measurements.md`, `docs/formats-acoustics.md`), with the truth
//! beside them, so that an offline tracking pipeline can be checked end to end against a run
//! whose truth is known.
//!
//! Files ([`RECORDING_DATA_FILES`]): `mics.toml` (the microphones `M1`, `M2`, ... and the
//! run's true atmosphere, the white-noise strength of one reading), `ref.toml` (the reference
//! senders `R1`, `R2`, ... and the reference filter period), `measurements.csv` (one row per
//! pulse in emission order: the moving sender [`MOVING_SENDER`] and the references, TOFs in
//! s), `joints.csv` (the measured joints of each moving pulse, rad; only for the nominal
//! PUMA 600, whose joints a tracking run's joints log takes) and `truth.csv` (the true
//! position of each moving pulse and the simulated estimator's output, m).
//! [`write_recording_files`] writes each file to a temporary name and renames it when
//! complete.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use ultrapose_ingest::ValueKind;
use ultrapose_ingest::csv::{write_csv_header, write_csv_record};
use ultrapose_sim::SensorRecording;

use crate::error::{InstallationError, Result};

/// The files [`recording_files`] gives, in order (`joints.csv` only with joints).
pub const RECORDING_DATA_FILES: &[&str] = &[
    "mics.toml",
    "ref.toml",
    "measurements.csv",
    "joints.csv",
    "truth.csv",
];

/// Name of the moving sender in `measurements.csv`.
pub const MOVING_SENDER: &str = "S";

/// What the files cannot know from the recording itself.
#[derive(Debug, Clone, Copy)]
pub struct RecordingFileOptions<'a> {
    /// Who wrote the files, for their first comment line (`# Written by {written_by}.`),
    /// e.g. "`ultrapose simulate --record`".
    pub written_by: &'a str,
    /// Write `joints.csv`: the joints are those of the nominal PUMA 600 that a tracking run's
    /// joints log assumes.
    pub joints: bool,
}

/// Who sent a recorded pulse.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordedSender {
    /// The moving sender ([`MOVING_SENDER`]).
    Moving,
    /// Reference sender `index` (0-based; `R{index + 1}` in the files).
    Reference(usize),
}

impl std::fmt::Display for RecordedSender {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Moving => f.write_str(MOVING_SENDER),
            Self::Reference(j) => write!(f, "R{}", j + 1),
        }
    }
}

/// One row of `measurements.csv`: a pulse and its TOF per microphone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedReading<'a> {
    /// Emission time of the pulse, s.
    pub time_s: f64,
    /// Its sender.
    pub sender: RecordedSender,
    /// TOF per microphone, s (`None`: no reading).
    pub tof_s: &'a [Option<f64>],
}

/// The microphones' names in the files: `M1`, `M2`, ...
pub fn microphone_names(rec: &SensorRecording) -> Vec<String> {
    (1..=rec.microphones_m().len())
        .map(|i| format!("M{i}"))
        .collect()
}

/// The pulses in emission order, as `measurements.csv` holds them: the moving sender's
/// (skipping the samples on which it yielded its slot to a reference sender) merged with
/// the references'.
pub fn recorded_readings(rec: &SensorRecording) -> impl Iterator<Item = RecordedReading<'_>> {
    let samples = rec.samples();
    let pulses = rec.reference_pulses();
    let (mut i, mut p) = (0, 0);
    std::iter::from_fn(move || {
        loop {
            let moving_first = match (samples.get(i), pulses.get(p)) {
                (Some(s), Some(r)) => s.emission_time_s <= r.emission_time_s,
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (None, None) => return None,
            };
            if moving_first {
                i += 1;
                if samples[i - 1].moving_pulse {
                    return Some(RecordedReading {
                        time_s: samples[i - 1].emission_time_s,
                        sender: RecordedSender::Moving,
                        tof_s: rec.moving_tof_s(i - 1),
                    });
                }
            } else {
                p += 1;
                return Some(RecordedReading {
                    time_s: pulses[p - 1].emission_time_s,
                    sender: RecordedSender::Reference(pulses[p - 1].reference),
                    tof_s: rec.reference_tof_s(p - 1),
                });
            }
        }
    })
}

/// The files of the module docs, as (name, contents) in the order of
/// [`RECORDING_DATA_FILES`].
///
/// # Errors
/// None in practice (the texts are written to memory); the CSV writer's error type is I/O.
pub fn recording_files(
    rec: &SensorRecording,
    options: &RecordingFileOptions<'_>,
) -> Result<Vec<(&'static str, Vec<u8>)>> {
    let names = microphone_names(rec);
    let mut files = vec![
        (
            "mics.toml",
            mics_toml(rec, &names, options.written_by).into_bytes(),
        ),
        ("ref.toml", ref_toml(rec, options.written_by).into_bytes()),
        (
            "measurements.csv",
            measurements_csv(rec, &names).map_err(|source| InstallationError::Write {
                path: "measurements.csv".into(),
                source,
            })?,
        ),
    ];
    if options.joints {
        files.push(("joints.csv", joints_csv(rec).into_bytes()));
    }
    files.push(("truth.csv", truth_csv(rec).into_bytes()));
    Ok(files)
}

/// Writes the files of [`recording_files`] into `dir` (created if needed), each to a
/// temporary name beside it that is renamed when complete: a file of `dir` is the old one or
/// the new one, never half written (a temporary file is removed on an error).
///
/// # Errors
/// [`InstallationError::Write`] naming the file that could not be written.
pub fn write_recording_files(
    dir: &Path,
    rec: &SensorRecording,
    options: &RecordingFileOptions<'_>,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| InstallationError::Write {
        path: dir.display().to_string(),
        source,
    })?;
    for (name, contents) in recording_files(rec, options)? {
        let path = dir.join(name);
        write_atomically(&path, &contents).map_err(|source| InstallationError::Write {
            path: path.display().to_string(),
            source,
        })?;
    }
    Ok(())
}

/// Writes `contents` to `.NAME.tmp-PID` beside `path`, flushes it to disk and renames it to
/// `path`; on an error the temporary file is removed.
fn write_atomically(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other("not a file name"))?
        .to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

fn mics_toml(rec: &SensorRecording, names: &[String], written_by: &str) -> String {
    let a = rec.atmosphere();
    let mut s = format!(
        "# Written by {written_by}: the simulated installation.\n\
         hardware_delay_s = 0.0\n",
    );
    // One reading's STD (what locate and track assume, one value for all channels): the RMS
    // over the microphones of the STD at each one's mean distance from the sender.
    let per_mic = rec.microphone_reading_std_s();
    let rms = (per_mic.iter().map(|v| v * v).sum::<f64>() / per_mic.len().max(1) as f64).sqrt();
    let _ = writeln!(
        s,
        "tof_std_s = {:e}   # one reading: turbulence, reverberation, background, RMS over the microphones\n\
         # at their mean distances from the sender over the run ({}; a 1 m ray: {:e} s)",
        rms,
        per_mic
            .iter()
            .map(|v| format!("{v:.3e}"))
            .collect::<Vec<_>>()
            .join(", "),
        rec.tof_std_at_1m_s()
    );
    let _ = writeln!(
        s,
        "\n[inverse_speed]   # the run's true atmosphere\nn_r_s_per_m = {:?}\nn_grad_s_per_m2 = {:?}\nreference_m = [{:?}, {:?}, {:?}]",
        a.n_r_s_per_m, a.n_grad_s_per_m2, a.reference_m.x, a.reference_m.y, a.reference_m.z
    );
    for (name, p) in names.iter().zip(rec.microphones_m()) {
        let _ = writeln!(
            s,
            "\n[[microphone]]\nname = \"{name}\"\nposition_m = [{:?}, {:?}, {:?}]",
            p.x, p.y, p.z
        );
    }
    s
}

fn ref_toml(rec: &SensorRecording, written_by: &str) -> String {
    let mut s = format!("# Written by {written_by}.\n");
    let _ = writeln!(
        s,
        "period_s = {:?}\nn_r_pseudo_noise = {:e}",
        rec.sample_period_s() * f64::from(rec.reference_period_samples()),
        rec.n_r_pseudo_noise()
    );
    for (j, p) in rec.references_m().iter().enumerate() {
        let _ = writeln!(
            s,
            "\n[[reference]]\nsender = \"R{}\"\nposition_m = [{:?}, {:?}, {:?}]",
            j + 1,
            p.x,
            p.y,
            p.z
        );
    }
    s
}

fn measurements_csv(rec: &SensorRecording, names: &[String]) -> std::io::Result<Vec<u8>> {
    let cols: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut out = Vec::new();
    write_csv_header(&mut out, ValueKind::TofS, &cols, false)?;
    let mut sender = String::new();
    for r in recorded_readings(rec) {
        sender.clear();
        let _ = write!(sender, "{}", r.sender);
        write_csv_record(&mut out, r.time_s, &sender, r.tof_s, None)?;
    }
    Ok(out)
}

fn joints_csv(rec: &SensorRecording) -> String {
    let mut s = String::from("time_s,q1_rad,q2_rad,q3_rad\n");
    for r in rec.samples().iter().filter(|r| r.moving_pulse) {
        let q = r.joints_rad;
        let _ = writeln!(s, "{:?},{:?},{:?},{:?}", r.emission_time_s, q.x, q.y, q.z);
    }
    s
}

fn truth_csv(rec: &SensorRecording) -> String {
    let mut s = String::from(
        "# emission_time_s and x_m..z_m: the moving pulse and the true sender position then (what\n\
         # `ultrapose track` estimates); sample_time_s, sample_x_m..: the controller sample and the\n\
         # true position then; estimate_x_m..: the simulated estimator's output for the sample\n\
         # (empty: none). moving_pulse 0: the sender yielded its slot (no row in measurements.csv).\n\
         emission_time_s,x_m,y_m,z_m,sample_time_s,sample_x_m,sample_y_m,sample_z_m,estimate_x_m,estimate_y_m,estimate_z_m,moving_pulse\n",
    );
    for r in rec.samples() {
        let (t, y) = (r.true_position_m, r.true_position_at_sample_m);
        let _ = write!(
            s,
            "{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},",
            r.emission_time_s, t.x, t.y, t.z, r.time_s, y.x, y.y, y.z
        );
        match r.estimate_m {
            Some(e) => {
                let _ = write!(s, "{:?},{:?},{:?}", e.x, e.y, e.z);
            }
            None => s.push_str(",,"),
        }
        let _ = writeln!(s, ",{}", u8::from(r.moving_pulse));
    }
    s
}
