//! `ultrapose track`'s uncertainty on the documented rehearsal (docs/workflow.md step 2:
//! `simulate docs/examples/user-installation.toml --record`, then the README's track
//! command): `covariance_m2` is the error covariance (the filter's plus the slow turbulence
//! it cannot average out), `filter_covariance_m2` the EKF's own; the joints may be given in
//! degrees; warning times are printed without float noise.

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::{temp_dir, ultrapose};

fn example(name: &str) -> String {
    format!("{}/../../docs/examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Mean NEES of `field` (upper triangle xx, xy, xz, yy, yz, zz) against `truth.csv` for the
/// tracking lines at or after `from_s`.
fn mean_nees(dir: &Path, track: &Path, field: &str, from_s: f64) -> f64 {
    let truth_text = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    let mut truth = HashMap::new();
    let mut lines = truth_text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (ct, cx) = (col("emission_time_s"), col("x_m"));
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        let t: f64 = c[ct].parse().unwrap();
        let p: Vec<f64> = c[cx..cx + 3].iter().map(|v| v.parse().unwrap()).collect();
        truth.insert(t.to_bits(), nalgebra::Vector3::new(p[0], p[1], p[2]));
    }
    let text = std::fs::read_to_string(track).unwrap();
    let (mut sum, mut n) = (0.0, 0.0);
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let t = v["time_s"].as_f64().unwrap();
        if v["status"] != "tracking" || t < from_s {
            continue;
        }
        let p: Vec<f64> = common::floats(&v["position_m"]);
        let c: Vec<f64> = common::floats(&v[field]);
        let m = nalgebra::Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]);
        let e = nalgebra::Vector3::new(p[0], p[1], p[2]) - truth[&t.to_bits()];
        sum += (e.transpose() * m.try_inverse().unwrap() * e)[(0, 0)];
        n += 1.0;
    }
    assert!(n > 500.0, "{n} lines");
    sum / n
}

fn record(tag: &str) -> std::path::PathBuf {
    let dir = temp_dir(tag);
    let rec = dir.join("rec");
    let out = ultrapose(&[
        "simulate",
        &example("user-installation.toml"),
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    rec
}

fn track(rec: &Path, extra: &[&str], out: &Path) -> String {
    let s = |p: &str| rec.join(p).to_str().unwrap().to_string();
    let (mics, refs, input) = (s("mics.toml"), s("ref.toml"), s("measurements.csv"));
    let mut args = vec![
        "track",
        "--mics",
        &mics,
        "--reference",
        &refs,
        "--input",
        &input,
        "--sample-period-s",
        "0.02",
        "--qa-m2-per-s3",
        "1.9192742185255716e-9",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = ultrapose(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn covariance_is_honest_on_the_rehearsal() {
    // The reviewer's check (python3 nees.py rec/track.jsonl rec/truth.csv: NEES from 10 s).
    // Before, covariance_m2 was the filter's: NEES 14.1 compensated, 50 regular (46 % of the
    // errors outside the 99 % ellipsoid). Now covariance_m2: 2.59 compensated, 4.63 regular;
    // filter_covariance_m2: 15.7 and 72. That was with the recording's tof_std_s the STD of a
    // 1 m ray (its rays are 1.1-1.9 m: over seeds 11-16 regular 2.5-6.6, compensated
    // 2.8-4.5); with one reading's STD at the rays' lengths (RMS over the microphones, as
    // `simulate --record` now writes it): 1.62 compensated, 2.53 regular; the filter's own
    // 11.5 and 51.8. One 30 s recording of turbulence that changes over seconds holds few
    // independent errors. Bounds: [1.5, 6] for covariance_m2, above 10 for the filter's.
    let rec = record("uncert");
    let joints = rec.join("joints.csv");
    for compensate in [true, false] {
        let out = rec.join(format!("track-{compensate}.jsonl"));
        let mut extra = vec!["--joints", joints.to_str().unwrap()];
        if compensate {
            extra.push("--compensate");
        }
        track(&rec, &extra, &out);
        let honest = mean_nees(&rec, &out, "covariance_m2", 10.0);
        let filter = mean_nees(&rec, &out, "filter_covariance_m2", 10.0);
        println!("compensate {compensate}: NEES covariance_m2 {honest:.2}, filter {filter:.2}");
        assert!(
            (1.5..6.0).contains(&honest),
            "compensate {compensate}: {honest}"
        );
        assert!(filter > 10.0, "compensate {compensate}: filter {filter}");
    }
    let _ = std::fs::remove_dir_all(rec.parent().unwrap());
}

#[test]
fn joints_in_degrees_are_converted() {
    // Before: 'found "q1_deg"; the header must be exactly time_s,q1_rad,...' and no hint.
    // Now the same track as with radians (angles converted; the positions agree to 1e-9 m:
    // the degrees are written with 17 digits).
    let rec = record("deg");
    let text = std::fs::read_to_string(rec.join("joints.csv")).unwrap();
    let mut deg = String::new();
    for (k, line) in text.lines().enumerate() {
        if line.starts_with('#') {
            deg.push_str(line);
        } else if k == 0 || line.starts_with("time_s") {
            deg.push_str("time_s,q1_deg,q2_deg,q3_deg");
        } else {
            let c: Vec<&str> = line.split(',').collect();
            deg.push_str(c[0]);
            for v in &c[1..] {
                let q: f64 = v.parse().unwrap();
                deg.push_str(&format!(",{:e}", q.to_degrees()));
            }
        }
        deg.push('\n');
    }
    let deg_path = rec.join("joints_deg.csv");
    std::fs::write(&deg_path, deg).unwrap();
    let (a, b) = (rec.join("rad.jsonl"), rec.join("deg.jsonl"));
    track(
        &rec,
        &["--joints", rec.join("joints.csv").to_str().unwrap()],
        &a,
    );
    track(&rec, &["--joints", deg_path.to_str().unwrap()], &b);
    let (ta, tb) = (
        std::fs::read_to_string(&a).unwrap(),
        std::fs::read_to_string(&b).unwrap(),
    );
    let (la, lb): (Vec<&str>, Vec<&str>) = (ta.lines().collect(), tb.lines().collect());
    assert_eq!(la.len(), lb.len());
    for (x, y) in la.iter().zip(&lb) {
        let (x, y): (serde_json::Value, serde_json::Value) = (
            serde_json::from_str(x).unwrap(),
            serde_json::from_str(y).unwrap(),
        );
        if x.get("position_m").is_none() {
            continue;
        }
        let (px, py) = (
            common::floats(&x["position_m"]),
            common::floats(&y["position_m"]),
        );
        for (u, v) in px.iter().zip(&py) {
            assert!((u - v).abs() < 1e-9, "{u} vs {v}");
        }
    }
    // A header that is neither names both forms.
    let bad = rec.join("bad.csv");
    std::fs::write(&bad, "time_s,q1_grad,q2_deg,q3_deg\n0,1,2,3\n").unwrap();
    let s = |p: &str| rec.join(p).to_str().unwrap().to_string();
    let o = ultrapose(&[
        "track",
        "--mics",
        &s("mics.toml"),
        "--input",
        &s("measurements.csv"),
        "--joints",
        bad.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("q1_grad") && err.contains("q<j>_deg"), "{err}");
    let _ = std::fs::remove_dir_all(rec.parent().unwrap());
}

#[test]
fn warning_times_have_no_float_noise() {
    // The blocked microphone's warning names a time: before it could read
    // "time 0.47419999999999995 s" (a time less a delay); now at most 9 decimals.
    let rec = record("times");
    let joints = rec.join("joints.csv");
    let err = track(
        &rec,
        &["--joints", joints.to_str().unwrap(), "--compensate"],
        &rec.join("t.jsonl"),
    );
    let mut seen = 0;
    for w in err.split("time ").skip(1) {
        let Some(num) = w.split(" s").next() else {
            continue;
        };
        if let Ok(v) = num.parse::<f64>() {
            seen += 1;
            let decimals = num.split('.').nth(1).map_or(0, str::len);
            assert!(decimals <= 9, "{num} ({v})");
        }
    }
    assert!(seen > 0, "no time in the warnings: {err}");
    let _ = std::fs::remove_dir_all(rec.parent().unwrap());
}
