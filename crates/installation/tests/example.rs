//! `examples/track_recording.rs` on a recording of the simulator: the user installation's
//! `docs/examples/user-mics.toml` and `user-ref.toml` (the files `simulate --record` writes
//! for it) and its CSV, written to a temporary directory. Every position printed is within
//! 1 mm of the truth (the simulated estimator's error is about 0.1 mm).

mod common;

#[allow(dead_code)]
#[path = "../examples/track_recording.rs"]
mod example;

use std::path::Path;

#[test]
fn the_example_tracks_a_recording_from_files() {
    let r = common::record("");
    let dir = std::env::temp_dir().join(format!(
        "ultrapose-installation-example-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/examples");
    let recording = dir.join("run.csv");
    std::fs::write(&recording, &r.csv).unwrap();
    let mut out = Vec::new();
    let summary = example::track_recording(
        &docs.join("user-mics.toml"),
        &docs.join("user-ref.toml"),
        &recording,
        &mut out,
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(summary.samples, r.truth.len() as u64);
    assert_eq!(lines.len() as u64, summary.samples - summary.initializing);
    assert!(lines.len() > 1000, "{}", lines.len());
    let times: Vec<f64> = r
        .recording
        .samples()
        .iter()
        .filter(|s| s.moving_pulse)
        .map(|s| s.emission_time_s)
        .collect();
    let mut worst: f64 = 0.0;
    for line in lines {
        let v: Vec<f64> = line.split(' ').map(|x| x.parse().unwrap()).collect();
        // The time is printed to 1 ms: the pulse at it.
        let t = *times
            .iter()
            .min_by(|a, b| (*a - v[0]).abs().total_cmp(&(*b - v[0]).abs()))
            .unwrap();
        let p = r.truth[&t.to_bits()];
        let e = (nalgebra::Point3::new(v[1], v[2], v[3]) - p).norm();
        worst = worst.max(e);
    }
    assert!(worst < 1e-3, "{worst} m");
}
