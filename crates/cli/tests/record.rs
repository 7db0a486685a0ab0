//! `ultrapose simulate --record` then `ultrapose track` on the recording: the offline
//! tracker, fed the simulated readings through the files a real installation would give it,
//! reproduces the simulation's own estimation error (open-loop TC1-KP1-NC1 of Table 8.4,
//! regular and compensated). Links the simulator, the file formats, the readers and the
//! tracker end to end.

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::{json, temp_dir, ultrapose};

/// The STD and the mean per axis (mm) of `track.jsonl`'s positions minus `truth.csv`'s
/// emission-time positions, for pulses emitted at or after `from_s` (no reading gated unless
/// `faults`).
fn track_error_mm(dir: &Path, from_s: f64, faults: bool) -> ([f64; 3], [f64; 3]) {
    let truth_text = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    let mut truth = HashMap::new();
    for line in truth_text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let t: f64 = c[0].parse().unwrap();
        let p: Vec<f64> = c[1..4].iter().map(|v| v.parse().unwrap()).collect();
        // Times are written in shortest round-trip form: the bits are the key.
        truth.insert(t.to_bits(), [p[0], p[1], p[2]]);
    }
    let track = std::fs::read_to_string(dir.join("track.jsonl")).unwrap();
    let mut errors: Vec<[f64; 3]> = Vec::new();
    let mut lines = 0;
    for line in track.lines() {
        lines += 1;
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let t = v["time_s"].as_f64().unwrap();
        assert_ne!(v["status"], "initializing", "{line}");
        if !faults {
            assert_eq!(v["gated"].as_array().unwrap().len(), 0, "{line}");
        }
        if t < from_s {
            continue;
        }
        let y = common::floats(&v["position_m"]);
        let truth = truth.get(&t.to_bits()).expect("a truth row per pulse");
        errors.push([
            (y[0] - truth[0]) * 1e3,
            (y[1] - truth[1]) * 1e3,
            (y[2] - truth[2]) * 1e3,
        ]);
    }
    assert_eq!(lines, truth.len(), "one output line per moving pulse");
    let n = errors.len() as f64;
    let (mut std, mut mean) = ([0.0; 3], [0.0; 3]);
    for a in 0..3 {
        mean[a] = errors.iter().map(|e| e[a]).sum::<f64>() / n;
        std[a] = (errors.iter().map(|e| (e[a] - mean[a]).powi(2)).sum::<f64>() / n).sqrt();
    }
    (std, mean)
}

/// Each axis's tracker STD within `1 +- tolerance` of the simulation's.
fn assert_ratios_within(track: &[f64; 3], sim: &[f64], tolerance: f64, case: &str) {
    for a in 0..3 {
        let ratio = track[a] / sim[a];
        assert!(
            (ratio - 1.0).abs() < tolerance,
            "{case}, axis {a}: track {:.4} mm vs simulation {:.4} mm",
            track[a],
            sim[a]
        );
    }
}

/// The tracker's and the simulation's estimation error STD per axis, and the difference of
/// their means, mm.
fn record_and_track(
    tag: &str,
    compensated: bool,
    reference: bool,
) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let dir = temp_dir(tag);
    let d = dir.to_str().unwrap();
    let mut args = vec![
        "simulate",
        "--preset",
        "ekf-tc1-kp1-nc1",
        "--seed",
        "3",
        "--record",
        d,
        "--json",
    ];
    if compensated {
        args.push("--compensated");
    }
    let summary = json(&args);
    let sim: Vec<f64> = common::floats(&summary["estimation_error_mm"]["std"]);
    let sim_mean: Vec<f64> = common::floats(&summary["estimation_error_mm"]["mean"]);
    let qa = summary["qa_m2_per_s3"].as_f64().unwrap();
    for f in [
        "mics.toml",
        "ref.toml",
        "measurements.csv",
        "joints.csv",
        "truth.csv",
        "README.md",
    ] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    assert!(readme.contains("ultrapose track --mics"), "{readme}");
    let qa_arg = format!("{qa:e}");
    let p = |f: &str| dir.join(f).to_str().unwrap().to_string();
    let (mics, refs, input, joints, out) = (
        p("mics.toml"),
        p("ref.toml"),
        p("measurements.csv"),
        p("joints.csv"),
        p("track.jsonl"),
    );
    let mut track = vec!["track", "--mics", &mics];
    if reference {
        track.extend(["--reference", refs.as_str()]);
    }
    track.extend([
        "--input",
        &input,
        "--joints",
        &joints,
        "--sample-period-s",
        "0.02",
        "--qa-m2-per-s3",
        &qa_arg,
        "--out",
        &out,
    ]);
    if compensated {
        track.push("--compensate");
    }
    let o = ultrapose(&track);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The simulation reports from its 2 s warm-up on (ultrapose_sim::open_loop).
    let (ours, mean) = track_error_mm(&dir, 2.0, false);
    let _ = std::fs::remove_dir_all(&dir);
    let bias = [0, 1, 2].map(|a| mean[a] - sim_mean[a]);
    (ours, [sim[0], sim[1], sim[2]], bias)
}

/// Same readings, same filter: the tracker's error STD is the simulation's within 10 % and
/// its mean within 0.05 mm of the simulation's (seed 3, measured: regular 0.103 0.059 0.117
/// mm against 0.103 0.059 0.118; compensated 0.041 0.028 0.033 against 0.040 0.028 0.033).
/// Before the tracker aligned its reference ticks with the readings, a reference pulse sent
/// just after the moving one waited a whole reference period and the compensated error was
/// 1.6x the simulation's.
///
/// Without the reference sender the tracker keeps mics.toml's (true) atmosphere, referred to
/// a virtual reference at the microphones' centroid: the same error within 6 % (measured
/// 0.106 0.062 0.124 mm against 0.103 0.059 0.118). Before the reference filter moved a prior
/// referred elsewhere along its gradient, n_r was off by n_grad * 0.33 m and the positions
/// by -0.5 mm: the mean check catches that.
#[test]
fn track_reproduces_the_simulated_estimation_error() {
    for (compensated, reference) in [(false, true), (true, true), (false, false)] {
        let (track, sim, bias) = record_and_track(
            &format!("record-{compensated}-{reference}"),
            compensated,
            reference,
        );
        eprintln!(
            "compensated {compensated}, reference {reference}: track {track:.4?} mm, simulation {sim:.4?} mm, mean difference {bias:.4?} mm"
        );
        assert!(
            bias.iter().all(|b| b.abs() < 0.05),
            "compensated {compensated}, reference {reference}: mean differs by {bias:.4?} mm"
        );
        assert_ratios_within(
            &track,
            &sim,
            0.1,
            &format!("compensated {compensated}, reference {reference}"),
        );
    }
}

/// A fresh directory holding a recording of the open-loop TC1-KP1-NC1 preset.
fn recorded_open_loop(tag: &str) -> std::path::PathBuf {
    let dir = temp_dir(tag);
    json(&[
        "simulate",
        "--preset",
        "ekf-tc1-kp1-nc1",
        "--record",
        dir.to_str().unwrap(),
        "--json",
    ]);
    dir
}

/// Three microphones leave two mirror fixes: without a prior the tracker refuses to guess.
#[test]
fn three_microphones_without_a_prior_are_refused() {
    let dir = recorded_open_loop("record-mirror");
    let mics = dir.join("mics.toml");
    let input = dir.join("measurements.csv");
    let o = ultrapose(&[
        "track",
        "--mics",
        mics.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("--initial-guess"), "{err}");
    // With the true side given, it tracks.
    let o = ultrapose(&[
        "track",
        "--mics",
        mics.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--initial-guess",
        "0.7,0.15,0",
        "--out",
        dir.join("t.jsonl").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--record` needs a run with an ultrasound sensor.
#[test]
fn record_of_a_noise_free_scenario_is_refused() {
    let dir = temp_dir("record-ideal");
    let o = ultrapose(&[
        "simulate",
        "--preset",
        "tc1-kp1",
        "--record",
        dir.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("ultrasound sensor"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A recording never overwrites the scenario it runs (here a scenario named like a file the
/// recording writes, in the recording directory).
#[test]
fn record_refuses_to_overwrite_its_scenario() {
    let dir = temp_dir("record-self");
    let scenario = dir.join("mics.toml");
    let preset = format!(
        "{}/../../scenarios/tc1-kp1-nc1.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::copy(preset, &scenario).unwrap();
    let before = std::fs::read(&scenario).unwrap();
    let o = ultrapose(&[
        "simulate",
        scenario.to_str().unwrap(),
        "--record",
        dir.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("same file as SCENARIO"), "{err}");
    assert_eq!(std::fs::read(&scenario).unwrap(), before);
    assert!(!dir.join("measurements.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A user installation with faults (docs/examples/user-installation.toml: microphone 3
/// blocked for 3 s, a 370 us echo on microphone 1 for 0.5 s) recorded and tracked: the
/// tracker sees the blocked readings as missing, gates every echo, and its error matches the
/// simulation's (measured: STD 0.021 0.021 0.024 mm against 0.021 0.024 0.024).
#[test]
fn a_recording_with_faults_is_tracked_through_them() {
    let dir = temp_dir("record-faults");
    let d = dir.to_str().unwrap();
    let scenario = format!(
        "{}/../../docs/examples/user-installation.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let summary = json(&["simulate", &scenario, "--record", d, "--json"]);
    // docs/examples/user-mics.toml and user-ref.toml (docs/workflow.md) are this recording's
    // mics.toml and ref.toml.
    let body = |t: String| -> Vec<String> {
        t.lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_string)
            .collect()
    };
    let docs_mics = format!(
        "{}/../../docs/examples/user-mics.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    assert_eq!(
        body(std::fs::read_to_string(&docs_mics).unwrap()),
        body(std::fs::read_to_string(dir.join("mics.toml")).unwrap()),
        "docs/examples/user-mics.toml is stale: copy the recording's mics.toml"
    );
    let docs_ref = format!(
        "{}/../../docs/examples/user-ref.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    assert_eq!(
        body(std::fs::read_to_string(&docs_ref).unwrap()),
        body(std::fs::read_to_string(dir.join("ref.toml")).unwrap()),
        "docs/examples/user-ref.toml is stale: copy the recording's ref.toml"
    );
    let sim = common::floats(&summary["estimation_error_after_settle_mm"]["std"]);
    let settle = summary["settle_time_s"].as_f64().unwrap();
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let command = readme
        .lines()
        .find(|l| l.starts_with("ultrapose track "))
        .expect("the track command");
    let args: Vec<&str> = command.split_whitespace().skip(1).collect();
    let o = ultrapose(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let summary_line = stderr
        .lines()
        .find(|l| l.starts_with("{\"summary\""))
        .expect("a summary line");
    let s: serde_json::Value = serde_json::from_str(summary_line).unwrap();
    // 3 s at 50 Hz of microphone 3; 0.5 s of echoes on microphone 1.
    assert_eq!(s["summary"]["missing_readings"], 150, "{summary_line}");
    assert_eq!(s["summary"]["gated_readings"], 25, "{summary_line}");
    let (track, _) = track_error_mm(&dir, settle, true);
    assert_ratios_within(&track, &sim, 0.2, "faults");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A recording whose first sample has too few readings for a fix: the tracker reports it as
/// initializing and starts at the next sample (the estimators' tick count starts there;
/// before, every later sample was refused as a skipped tick).
#[test]
fn a_first_sample_without_a_fix_is_followed_by_tracking() {
    let dir = recorded_open_loop("record-first");
    let path = dir.join("measurements.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut done = false;
    let edited: Vec<String> = text
        .lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            if !done && cells.get(1) == Some(&"S") {
                done = true;
                cells[3] = "";
                cells[4] = "";
            }
            cells.join(",")
        })
        .collect();
    std::fs::write(&path, edited.join("\n") + "\n").unwrap();
    let out = dir.join("track.jsonl");
    let o = ultrapose(&[
        "track",
        "--mics",
        dir.join("mics.toml").to_str().unwrap(),
        "--reference",
        dir.join("ref.toml").to_str().unwrap(),
        "--input",
        path.to_str().unwrap(),
        "--joints",
        dir.join("joints.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines[0]["status"], "initializing");
    assert_eq!(lines[1]["status"], "initialized");
    assert!(lines[2..].iter().all(|v| v["status"] == "tracking"));
    let _ = std::fs::remove_dir_all(&dir);
}
