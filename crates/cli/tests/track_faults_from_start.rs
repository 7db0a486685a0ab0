//! `ultrapose simulate --record` of the user installation (docs/examples/user-installation.toml,
//! four microphones) with a 370 us echo on microphone 2 from the first sample to the end,
//! then `ultrapose track` on the recording, as its README says (with `--joints`) and without
//! the joints. Any three of four readings agree, so the readings alone cannot tell which one
//! lies; the robot's nominal positions can. Before, `track` started on all four with the
//! noise scaled up: 113 mm RMS with or without `--joints`, though the simulated estimator
//! stayed at 0.08 mm on the same readings.
//!
//! Bounds: with `--joints` M2 is excluded from the first line on and the error is the
//! simulated estimator's (0.08 mm RMS; bound 0.2 mm RMS), each line's error within five
//! standard deviations of its `covariance_m2` (NEES below 25); without the joints every
//! line says its start is inconsistent (flag `inconsistent_start`), and its `covariance_m2`
//! spans the candidate fixes, so the 113 mm error is within five standard deviations too
//! (before, 1470 of 1476 lines had a NEES of 25 or more).

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::{json, temp_dir, ultrapose};

/// `truth.csv`'s emission-time positions by the bits of their time.
fn truth(dir: &Path) -> HashMap<u64, [f64; 3]> {
    let text = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    let mut truth = HashMap::new();
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let t: f64 = c[0].parse().unwrap();
        let p: Vec<f64> = c[1..4].iter().map(|v| v.parse().unwrap()).collect();
        truth.insert(t.to_bits(), [p[0], p[1], p[2]]);
    }
    truth
}

/// The NEES of `e` (m) under the upper triangle `c` (xx, xy, xz, yy, yz, zz) of a covariance.
fn nees(e: [f64; 3], c: &[f64]) -> f64 {
    let m = nalgebra::Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]);
    let e = nalgebra::Vector3::from(e);
    m.try_inverse()
        .map_or(f64::INFINITY, |mi| (e.transpose() * mi * e)[(0, 0)])
}

struct Lines {
    rms_mm: f64,
    lines: usize,
    tracked: usize,
    /// Lines whose NEES is 25 or more.
    nees25: usize,
    /// Lines with each flag or excluded channel.
    with: HashMap<String, usize>,
}

fn read(dir: &Path, out: &str) -> Lines {
    let truth = truth(dir);
    let text = std::fs::read_to_string(dir.join(out)).unwrap();
    let mut l = Lines {
        rms_mm: 0.0,
        lines: 0,
        tracked: 0,
        nees25: 0,
        with: HashMap::new(),
    };
    let mut sum2 = 0.0;
    for line in text.lines() {
        l.lines += 1;
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        for f in v["flags"].as_array().unwrap() {
            *l.with.entry(f.as_str().unwrap().into()).or_default() += 1;
        }
        for x in v["excluded"].as_array().map_or(&[][..], |a| &a[..]) {
            *l.with
                .entry(format!("excluded {}", x.as_str().unwrap()))
                .or_default() += 1;
        }
        if v["status"] == "initializing" {
            continue;
        }
        l.tracked += 1;
        let t = v["time_s"].as_f64().unwrap();
        let y = common::floats(&v["position_m"]);
        let c = common::floats(&v["covariance_m2"]);
        let p = truth.get(&t.to_bits()).expect("a truth row per pulse");
        let e = [y[0] - p[0], y[1] - p[1], y[2] - p[2]];
        sum2 += (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) * 1e6;
        l.nees25 += usize::from(nees(e, &c) >= 25.0);
    }
    l.rms_mm = (sum2 / l.tracked.max(1) as f64).sqrt();
    l
}

#[test]
fn an_echo_from_the_first_sample_is_excluded_with_the_joints_and_flagged_without() {
    let dir = temp_dir("faults-from-start");
    let base = std::fs::read_to_string(format!(
        "{}/../../docs/examples/user-installation.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let base = &base[..base.find("[[sensor.fault]]").unwrap()];
    let scenario = dir.join("echo.toml");
    std::fs::write(
        &scenario,
        format!(
            "{base}\n[[sensor.fault]]\nkind = \"multipath\"\nmicrophone = 2\nfrom_s = 0.0\n\
             to_s = 31.0\nextra_tof_s = 370e-6\n"
        ),
    )
    .unwrap();
    let rec = dir.join("rec");
    let r = rec.to_str().unwrap();
    let summary = json(&[
        "simulate",
        scenario.to_str().unwrap(),
        "--record",
        r,
        "--json",
    ]);
    let sim = common::floats(&summary["estimation_error_mm"]["rms"]);
    let sim_rms = sim.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(sim_rms < 0.2, "the simulated estimator: {sim_rms} mm");
    let readme = std::fs::read_to_string(rec.join("README.md")).unwrap();
    let command = readme
        .lines()
        .find(|l| l.starts_with("ultrapose track "))
        .expect("the track command");
    let args: Vec<&str> = command.split_whitespace().skip(1).collect();
    assert!(args.contains(&"--joints"), "{command}");
    let o = ultrapose(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = args[args.iter().position(|a| *a == "--out").unwrap() + 1];
    let with = read(&rec, Path::new(out).file_name().unwrap().to_str().unwrap());
    println!(
        "track --joints: {:.3} mm RMS, {} of {} lines NEES >= 25, {:?}",
        with.rms_mm, with.nees25, with.tracked, with.with
    );
    assert_eq!(with.tracked, with.lines, "the first line starts");
    assert_eq!(with.with.get("excluded M2"), Some(&with.lines));
    assert!(with.rms_mm < 0.2, "{} mm", with.rms_mm);
    assert_eq!(with.nees25, 0);
    // Without the joints (and their q_a): which of the four lies is not known, every line
    // says so, and its covariance covers the error.
    let mut plain: Vec<&str> = Vec::new();
    let mut skip = false;
    for a in &args {
        if skip {
            skip = false;
            continue;
        }
        match *a {
            "--joints" | "--qa-m2-per-s3" | "--out" => skip = true,
            _ => plain.push(a),
        }
    }
    let out2 = rec.join("plain.jsonl");
    plain.extend(["--out", out2.to_str().unwrap()]);
    let o = ultrapose(&plain);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let without = read(&rec, "plain.jsonl");
    println!(
        "track: {:.3} mm RMS, {} of {} lines NEES >= 25, {:?}",
        without.rms_mm, without.nees25, without.tracked, without.with
    );
    assert!(without.tracked > 0);
    assert_eq!(
        without.with.get("inconsistent_start"),
        Some(&without.tracked)
    );
    assert_eq!(without.nees25, 0, "{} lines", without.tracked);
    let _ = std::fs::remove_dir_all(&dir);
}
