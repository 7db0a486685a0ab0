//! A simulated run's readings as an installation's files: the readings the library gives
//! are the rows of the `measurements.csv` it writes (read back by the ingest reader), the
//! files are written whole, an error leaves no temporary file, and the files read back as
//! an installation.

use std::path::{Path, PathBuf};

use ultrapose_ingest::{CsvReader, MeasurementSource, ReaderOptions};
use ultrapose_installation::Installation;
use ultrapose_installation::simulated_recording::{
    MOVING_SENDER, RECORDING_DATA_FILES, RecordedSender, RecordingFileOptions, microphone_names,
    recorded_readings, recording_files, write_recording_files,
};
use ultrapose_sim::SensorRecording;
use ultrapose_sim::open_loop::{open_loop_preset, run_open_loop_recorded};

/// A fresh directory, removed when dropped (also when the test fails).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!(
            "ultrapose-installation-{tag}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Four seconds of the open-loop preset of Table 8.4 (moving sender and reference senders).
fn recording() -> SensorRecording {
    let mut config = open_loop_preset("ekf-tc1-kp1-nc1").unwrap();
    config.duration_s = 4.0;
    run_open_loop_recorded(&config).unwrap().1
}

const OPTIONS: RecordingFileOptions<'static> = RecordingFileOptions {
    written_by: "this test",
    joints: true,
};

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn the_readings_are_the_rows_of_the_measurements_file() {
    let rec = recording();
    let files = recording_files(&rec, &OPTIONS).unwrap();
    let order: Vec<&str> = files.iter().map(|f| f.0).collect();
    assert_eq!(order, RECORDING_DATA_FILES);
    let csv = &files.iter().find(|f| f.0 == "measurements.csv").unwrap().1;
    let mut reader =
        CsvReader::new(csv.as_slice(), "measurements.csv", ReaderOptions::default()).unwrap();
    assert_eq!(reader.channels(), microphone_names(&rec).as_slice());
    let readings: Vec<_> = recorded_readings(&rec).collect();
    let (mut moving, mut references) = (0, 0);
    for r in &readings {
        let row = reader
            .next_measurement()
            .unwrap()
            .expect("a row per reading")
            .clone();
        // The CSV holds the shortest round-trip text of each value: the same bits.
        assert_eq!(row.time_s.to_bits(), r.time_s.to_bits());
        assert_eq!(row.values.as_slice(), r.tof_s);
        let sender = reader.senders()[row.sender].clone();
        assert_eq!(sender, r.sender.to_string());
        match r.sender {
            RecordedSender::Moving => {
                assert_eq!(sender, MOVING_SENDER);
                moving += 1;
            }
            RecordedSender::Reference(_) => references += 1,
        }
    }
    assert!(reader.next_measurement().unwrap().is_none());
    // In emission order, with every moving pulse and every reference pulse.
    assert!(readings.windows(2).all(|w| w[0].time_s <= w[1].time_s));
    assert_eq!(
        moving,
        rec.samples().iter().filter(|s| s.moving_pulse).count()
    );
    assert_eq!(references, rec.reference_pulses().len());
    assert!(moving > 100 && references > 0, "{moving} {references}");
}

#[test]
fn the_written_files_are_the_texts_and_read_back_as_an_installation() {
    let rec = recording();
    let d = TempDir::new("sim-recording");
    let dir = d.0.join("rec");
    write_recording_files(&dir, &rec, &OPTIONS).unwrap();
    let mut expected: Vec<String> = RECORDING_DATA_FILES.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(names(&dir), expected);
    for (name, text) in recording_files(&rec, &OPTIONS).unwrap() {
        assert_eq!(std::fs::read(dir.join(name)).unwrap(), text, "{name}");
    }
    let mics = std::fs::read_to_string(dir.join("mics.toml")).unwrap();
    assert!(mics.starts_with("# Written by this test: "), "{mics}");
    Installation::from_files(&dir.join("mics.toml"), Some(&dir.join("ref.toml")), None).unwrap();
    // Without joints: no joints.csv.
    let no_joints = RecordingFileOptions {
        joints: false,
        ..OPTIONS
    };
    let files = recording_files(&rec, &no_joints).unwrap();
    assert!(files.iter().all(|f| f.0 != "joints.csv"));
}

#[test]
fn a_file_that_cannot_be_written_is_named_and_leaves_no_temporary_file() {
    let rec = recording();
    let d = TempDir::new("sim-recording-error");
    let dir = d.0.join("rec");
    // A non-empty directory where measurements.csv goes: the rename onto it fails.
    std::fs::create_dir_all(dir.join("measurements.csv").join("x")).unwrap();
    let e = write_recording_files(&dir, &rec, &OPTIONS).unwrap_err();
    assert!(e.to_string().contains("measurements.csv"), "{e}");
    assert!(
        names(&dir).iter().all(|n| !n.contains(".tmp-")),
        "{:?}",
        names(&dir)
    );
    // The files before it are whole; the directory in the way is untouched.
    let files = recording_files(&rec, &OPTIONS).unwrap();
    assert_eq!(std::fs::read(dir.join("mics.toml")).unwrap(), files[0].1);
    assert!(dir.join("measurements.csv").join("x").is_dir());
    // A file where the directory goes: refused, naming it.
    let file = d.0.join("file");
    std::fs::write(&file, "not a directory").unwrap();
    let e = write_recording_files(&file, &rec, &OPTIONS).unwrap_err();
    assert!(e.to_string().contains("file"), "{e}");
}
