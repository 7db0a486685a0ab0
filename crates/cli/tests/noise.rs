//! End-to-end tests of `ultrapose noise compensation` and `ultrapose noise fit`: the
//! compensation gains and residuals against the library and against the formula of Sec.
//! 7.2.4 computed here from (6.10); the fit of the bundled synthetic recording against the
//! parameters that generated it; failures with exit status 1 that name the bad input.

mod common;
use common::{floats, json, temp_dir, ultrapose};

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector, Point3};
use ultrapose_turbulence::compensation::compensation;
use ultrapose_turbulence::identify::synthetic_recording;
use ultrapose_turbulence::realize::NoiseSet;
use ultrapose_turbulence::space::{Ray, SpaceKernel, p_ii};

/// Microphones of the compensation tests (the TC1 layout of the track tests), m.
const MICS: [[f64; 3]; 4] = [
    [1.5, 0.149, 0.0],
    [0.5, 1.149, 0.0],
    [0.5, 0.149, 1.0],
    [-0.2, -0.5, 0.6],
];

fn write_mics(dir: &Path) -> PathBuf {
    let mut text = String::from("sound_speed_m_per_s = 343.2\n");
    for (i, m) in MICS.iter().enumerate() {
        text += &format!(
            "[[microphone]]\nname = \"M{}\"\nposition_m = [{}, {}, {}]\n",
            i + 1,
            m[0],
            m[1],
            m[2]
        );
    }
    let path = dir.join("mics.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// K = E{eta v^T} E{v v^T}^-1 and sqrt(1 - K E{v eta} / E{eta^2}) from P_II (6.10),
/// thesis Sec. 7.2.4, by a plain linear solve (the library diagonalizes by Jacobi rotations).
fn sec_7_2_4(
    kernel: &SpaceKernel,
    sender: Point3<f64>,
    refs: &[Point3<f64>],
    mic: Point3<f64>,
) -> (Vec<f64>, f64) {
    let eta = Ray::new(sender, mic);
    let rays: Vec<Ray> = refs.iter().map(|r| Ray::new(*r, mic)).collect();
    let n = rays.len();
    let vv = DMatrix::from_fn(n, n, |i, j| p_ii(kernel, &rays[i], &rays[j]));
    let ve = DVector::from_fn(n, |i, _| p_ii(kernel, &rays[i], &eta));
    let k = vv.lu().solve(&ve).expect("distinct references");
    let explained = k.dot(&ve) / p_ii(kernel, &eta, &eta);
    (k.iter().copied().collect(), (1.0 - explained).sqrt())
}

#[test]
fn compensation_matches_the_library_and_the_sec_7_2_4_formula() {
    let dir = temp_dir("noise-compensation");
    let mics = write_mics(&dir);
    let sender = Point3::new(0.7, 0.149, 0.0);
    let refs = [Point3::new(0.5, 0.149, 0.0), Point3::new(0.5, 0.149, 0.3)];
    for (kernel_args, kernel) in [
        (vec![], SpaceKernel::exponential(0.6).unwrap()),
        (
            vec!["--kernel", "gaussian", "--correlation-distance-m", "0.38"],
            SpaceKernel::gaussian(0.38).unwrap(),
        ),
    ] {
        let mut args = vec![
            "noise",
            "compensation",
            "--sender",
            "0.7,0.149,0",
            "--reference",
            "0.5,0.149,0",
            "--reference",
            "0.5,0.149,0.3",
            "--mics",
            mics.to_str().unwrap(),
            "--json",
        ];
        args.extend(&kernel_args);
        let v = json(&args);
        let list = v["microphones"].as_array().unwrap();
        assert_eq!(list.len(), MICS.len());
        for (entry, m) in list.iter().zip(MICS) {
            let mic = Point3::from(m);
            let lib = compensation(&kernel, &sender, &refs, &mic).unwrap();
            let gain = floats(&entry["gain"]);
            let c = entry["correlation"].as_f64().unwrap();
            let ratio = entry["residual_std_ratio"].as_f64().unwrap();
            // The binary prints the library's numbers (shortest round-trip decimals).
            assert_eq!(gain, lib.gain.iter().copied().collect::<Vec<_>>());
            assert_eq!((c, ratio), (lib.correlation, lib.residual_std_ratio));
            // And they are Sec. 7.2.4's: P_II to 1e-10 relative and a 2x2 solve, so 1e-7.
            let (k, r) = sec_7_2_4(&kernel, sender, &refs, mic);
            for (a, b) in gain.iter().zip(&k) {
                assert!(
                    (a - b).abs() < 1e-7 * b.abs().max(1.0),
                    "{}: {gain:?} vs {k:?}",
                    entry["name"]
                );
            }
            assert!(
                (ratio - r).abs() < 1e-7,
                "{}: {ratio} vs {r}",
                entry["name"]
            );
            assert!((c * c + ratio * ratio - 1.0).abs() < 1e-12);
            assert!(ratio > 0.0 && ratio < 1.0);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compensation_bad_input_fails_with_status_1_naming_the_file_or_field() {
    let dir = temp_dir("noise-compensation-bad");
    let mics = write_mics(&dir);
    let mics_s = mics.to_str().unwrap();
    let base = |extra: &[&str], mics: &str| {
        let mut a = vec![
            "noise".to_string(),
            "compensation".into(),
            "--reference".into(),
            "0.5,0.149,0".into(),
            "--mics".into(),
            mics.into(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |a: Vec<String>| {
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        ultrapose(&refs)
    };
    let missing = dir.join("no-such-mics.toml");
    for (args, needle) in [
        (
            base(&["--sender", "0.7,0.149,0"], missing.to_str().unwrap()),
            "no-such-mics.toml",
        ),
        (
            base(
                &["--sender", "0.7,0.149,0", "--correlation-distance-m", "0"],
                mics_s,
            ),
            "--correlation-distance-m",
        ),
        (base(&["--sender", "0.7,0.149"], mics_s), "--sender"),
        (
            base(&["--sender", "0.7,0.149,2000"], mics_s),
            "--sender-m: component 3 = 2000 is outside the accepted range [-50, 50] m (positions are in metres: if this is 2000 mm, write 2)",
        ),
        // A microphone at the sender: the ray has no length.
        (base(&["--sender", "1.5,0.149,0"], mics_s), "\"M1\""),
    ] {
        let out = run(args.clone());
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty());
    }
    // A microphone file with a bad field names the file.
    let bad = dir.join("bad-mics.toml");
    std::fs::write(
        &bad,
        "sound_speed_m_per_s = -1\n[[microphone]]\nname = \"M1\"\nposition_m = [1, 0, 0]\n",
    )
    .unwrap();
    let out = run(base(&["--sender", "0.7,0.149,0"], bad.to_str().unwrap()));
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bad-mics.toml") && stderr.contains("sound_speed_m_per_s"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The geometry file that goes with the `synthetic_recording` example.
fn geometry() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../turbulence/examples/fig_6_6_geometry.toml")
}

/// The bundled synthetic recording: exactly what `cargo run -p ultrapose-turbulence
/// --example synthetic_recording` writes with its defaults (8000 samples = 4000 s at 2 Hz,
/// seed 0, NC1 on the Fig. 6.6 layout), written to `path`.
fn write_bundled_recording(path: &Path) {
    let mics: Vec<Point3<f64>> = (0..4)
        .map(|i| Point3::new(0.4 * i as f64, 0.0, 0.0))
        .collect();
    let senders = [Point3::new(-0.3, 0.0, 0.0), Point3::new(-0.65, 0.0, 0.0)];
    let mut rays = Vec::new();
    let mut names = Vec::new();
    for (si, s) in senders.iter().enumerate() {
        for (mi, m) in mics.iter().enumerate() {
            rays.push(Ray::new(*s, *m));
            names.push(format!("S{}M{}", si + 1, mi + 1));
        }
    }
    let set = NoiseSet::NC1;
    let n = 8000;
    let rec = synthetic_recording(
        &set.realization_config().unwrap(),
        &set.white_noise().unwrap(),
        &rays,
        n,
        0.5,
        0,
    )
    .unwrap();
    let mut text = format!("time_s,{}\n", names.join(","));
    for k in 0..n {
        let row: Vec<String> = (0..rays.len())
            .map(|j| format!("{:.12e}", rays[j].length_m() / 343.0 + rec.samples[(k, j)]))
            .collect();
        text += &format!("{},{}\n", k as f64 * 0.5, row.join(","));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn fit_of_the_bundled_recording_recovers_the_generating_model() {
    let dir = temp_dir("noise-fit");
    let rec = dir.join("recording.csv");
    write_bundled_recording(&rec);
    let geometry = geometry();
    let v = json(&[
        "noise",
        "fit",
        "--tof",
        rec.to_str().unwrap(),
        "--geometry",
        geometry.to_str().unwrap(),
        "--json",
    ]);
    // Generating values: Table 8.3 NC1 (0.29 us at 1 m, D1 = 600 mm) and the thesis's
    // 3rd-order time model (Sec. 6.2.1), principal time constant 5.31 s. Tolerances: the
    // acceptance of issue 6 for 4000 s, which the library meets for every seed tried
    // (crates/turbulence/tests/identify.rs): STD 10 %, D 20 %, time constant 20 %.
    // Measured on this recording: STD +2.4 % (the white part excluded, the line removed),
    // D +5.4 %, time constant +2.1 % (the band fit before the Whittle likelihood: +5.2 %,
    // +5.0 %, -0.3 %).
    let set = NoiseSet::NC1;
    let tau = set
        .realization_config()
        .unwrap()
        .time()
        .principal_time_constant_s();
    let std = v["std_at_1m_s"].as_f64().unwrap();
    let d = v["correlation_distance_m"].as_f64().unwrap();
    let t = v["dominant_time_constant_s"].as_f64().unwrap();
    assert!(
        (std / set.turbulence_std_at_1m_s - 1.0).abs() < 0.10,
        "STD {std}"
    );
    assert!((d / set.correlation_distance_m - 1.0).abs() < 0.20, "D {d}");
    assert!((t / tau - 1.0).abs() < 0.20, "tau {t} vs {tau}");
    // The interval printed for D contains the fit, and the true value here.
    let range = floats(&v["correlation_distance_range_m"]);
    assert!(range[0] <= d && d <= range[1] && range[0] <= 0.6 && 0.6 <= range[1]);
    // The kernel test of the 8 channels (28 cross-covariances, 26 degrees of freedom) accepts
    // the exponential kernel the recording was made with.
    let k = &v["kernel_test"];
    assert_eq!(k["degrees_of_freedom"].as_u64(), Some(26), "{k}");
    assert!(k["p_value"].as_f64().unwrap() > 1e-3, "{k}");
    // Shapes: --order 3 gives 3 poles and 2 zeros, all stable / minimum phase.
    let poles = v["poles_hz"].as_array().unwrap();
    let zeros = v["zeros_hz"].as_array().unwrap();
    assert_eq!((poles.len(), zeros.len()), (3, 2));
    assert!(poles.iter().chain(zeros).all(|p| floats(p)[0] < 0.0));
    assert_eq!(v["samples"].as_u64(), Some(8000));
    assert!((v["sample_period_s"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    // The slow complex pair (truth -0.03 +- j0.031 Hz) is the best-determined part of the
    // time model: within 20 % at 4000 s (measured here: 2.1 % and 1.6 %).
    let pair = poles
        .iter()
        .map(floats)
        .find(|p| p[1] > 0.0)
        .expect("a complex pair");
    assert!(
        (pair[0] / -0.03 - 1.0).abs() < 0.2 && (pair[1] / 0.031 - 1.0).abs() < 0.2,
        "{pair:?}"
    );
    // Uncertainties (joint Whittle likelihood of the eight channels): every root identified
    // on this collinear layout, also the fast zero beyond the 1 Hz Nyquist frequency (its
    // ln-spread 0.28 here), and each root within 3.5 of its ln-spreads of the truth
    // (Sec. 6.2.1); the white floor (1.4 % of the variance, NC1) likewise.
    assert_eq!(v["time_fit_method"], "joint");
    assert_eq!(v["correlated_component"], true);
    let pole_sd = floats(&v["poles_ln_sd"]);
    let zero_sd = floats(&v["zeros_ln_sd"]);
    assert!(
        v["poles_identified"]
            .as_array()
            .unwrap()
            .iter()
            .all(|b| b == true)
    );
    assert!(
        v["zeros_identified"]
            .as_array()
            .unwrap()
            .iter()
            .all(|b| b == true)
    );
    let real = floats(&poles[2]);
    assert!((real[0] / -0.73).ln().abs() < 3.5 * pole_sd[2], "{real:?}");
    let mut z: Vec<(f64, f64)> = zeros
        .iter()
        .map(floats)
        .zip(zero_sd)
        .map(|(z, sd)| (z[0], sd))
        .collect();
    z.sort_by(|a, b| b.0.total_cmp(&a.0));
    for ((zero, sd), truth) in z.iter().zip([-0.081, -1.5]) {
        assert!((zero / truth).ln().abs() < 3.5 * sd, "{zero} (sd {sd})");
    }
    let white = v["white_variance_fraction"].as_f64().unwrap();
    let white_sd = v["white_variance_fraction_ln_sd"].as_f64().unwrap();
    assert!((white / 0.014).ln().abs() < 3.5 * white_sd, "{white}");
    assert_eq!(v["fourier_frequencies"].as_u64(), Some(3999));
    assert_eq!(v["detrended"], true);
    assert!(
        v["warnings"].as_array().unwrap().is_empty(),
        "{}",
        v["warnings"]
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A one-channel geometry (a 1 m ray, column S1M1) in `dir`.
fn one_ray_geometry(dir: &Path) -> PathBuf {
    let path = dir.join("one.toml");
    std::fs::write(
        &path,
        "[[microphone]]\nname = \"M1\"\nposition_m = [1.0, 0.0, 0.0]\n\
         [[sender]]\nname = \"S1\"\nposition_m = [0.0, 0.0, 0.0]\n\
         [[channel]]\ncolumn = \"S1M1\"\nsender = \"S1\"\nmicrophone = \"M1\"\n",
    )
    .unwrap();
    path
}

/// Writes a one-channel recording (TOF of a 1 m ray plus `samples`) at period `t`.
fn write_one_channel(path: &Path, samples: &[f64], t: f64) {
    let mut text = String::from("time_s,S1M1\n");
    for (k, v) in samples.iter().enumerate() {
        text += &format!("{},{:.12e}\n", k as f64 * t, 1.0 / 343.0 + v);
    }
    std::fs::write(path, text).unwrap();
}

/// 1 h at 2 Hz of a 1 m ray under NC1 (the thesis's time model, Sec. 6.2.1).
fn one_ray_hour() -> Vec<f64> {
    let set = NoiseSet::NC1;
    let ray = Ray::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0));
    let rec = synthetic_recording(
        &set.realization_config().unwrap(),
        &set.white_noise().unwrap(),
        &[ray],
        7200,
        0.5,
        21,
    )
    .unwrap();
    rec.samples.column(0).iter().copied().collect()
}

#[test]
fn fit_of_one_channel_reports_what_it_cannot_determine() {
    // One 1 m ray at 2 Hz: the correlation distance is undetermined (null, Table 8.3's
    // 0.6 m assumed, a warning), and the fast zero (-1.5 Hz, beyond the 1 Hz Nyquist
    // frequency) is not identified (crates/turbulence/tests/identify_whittle.rs): the text
    // says so; the slow pair is.
    let dir = temp_dir("noise-fit-one");
    let geo = one_ray_geometry(&dir);
    let rec = dir.join("one.csv");
    write_one_channel(&rec, &one_ray_hour(), 0.5);
    let args = [
        "noise",
        "fit",
        "--tof",
        rec.to_str().unwrap(),
        "--geometry",
        geo.to_str().unwrap(),
    ];
    let v = json(&[&args[..], &["--json"]].concat());
    assert!(v["correlation_distance_m"].is_null());
    assert!(v["correlation_distance_range_m"].is_null());
    assert_eq!(v["correlation_distance_assumed_m"].as_f64(), Some(0.6));
    assert_eq!(v["time_fit_method"], "channel-average");
    let zeros = v["zeros_hz"].as_array().unwrap();
    let fast = (0..2)
        .max_by(|&a, &b| {
            floats(&zeros[a])[0]
                .abs()
                .total_cmp(&floats(&zeros[b])[0].abs())
        })
        .unwrap();
    assert_eq!(v["zeros_identified"][fast], false);
    assert_eq!(v["poles_identified"][0], true);
    let out = ultrapose(&args);
    assert_eq!(out.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stdout.contains("undetermined") && stdout.contains("not identified"),
        "{stdout}"
    );
    assert!(
        stderr.contains("do not determine the correlation distance"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fit_screens_slips_drifts_white_and_constant_recordings() {
    let dir = temp_dir("noise-fit-screen");
    let geo = one_ray_geometry(&dir);
    let geo = geo.to_str().unwrap();
    let base = one_ray_hour();
    let fit = |name: &str, samples: &[f64], extra: &[&str]| {
        let path = dir.join(name);
        write_one_channel(&path, samples, 0.5);
        let mut a = vec![
            "noise",
            "fit",
            "--tof",
            path.to_str().unwrap(),
            "--geometry",
            geo,
        ];
        a.extend(extra);
        let out = ultrapose(&a);
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        (out.status.code(), stdout, stderr)
    };
    let std_of = |stdout: &str| -> f64 {
        let v: serde_json::Value = serde_json::from_str(stdout).unwrap();
        v["std_at_1m_s"].as_f64().unwrap()
    };
    let (_, clean, _) = fit("clean.csv", &base, &["--json"]);
    let clean_std = std_of(&clean);
    // Five +25 us carrier slips (the audit's case): repaired, counted, named.
    let mut slips = base.clone();
    for k in [500, 1800, 3001, 4444, 6000] {
        slips[k] += 25e-6;
    }
    let (code, stdout, stderr) = fit("slips.csv", &slips, &["--json"]);
    assert_eq!(code, Some(0));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["screening"][0]["column"], "S1M1");
    assert_eq!(v["screening"][0]["slip_samples"].as_u64(), Some(5));
    assert_eq!(v["screening"][0]["slip_events"].as_u64(), Some(5));
    assert!((std_of(&stdout) / clean_std - 1.0).abs() < 1e-3);
    assert!(
        stderr.contains("channel S1M1: 5 samples in carrier slips"),
        "{stderr}"
    );
    let (code, _, stderr) = fit("slips2.csv", &slips, &["--outliers", "refuse"]);
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("slips2.csv") && stderr.contains("channel S1M1"),
        "{stderr}"
    );
    // A drift of 1 us per hour: removed by default (noted), kept and warned of otherwise.
    let drift: Vec<f64> = base
        .iter()
        .enumerate()
        .map(|(k, v)| v + 1e-6 * k as f64 / 7200.0)
        .collect();
    let (_, stdout, stderr) = fit("drift.csv", &drift, &["--json"]);
    assert!((std_of(&stdout) / clean_std - 1.0).abs() < 0.02);
    assert!(
        stderr.contains("note: channel S1M1: the line removed"),
        "{stderr}"
    );
    // Kept, the drift reads as a pole slower than the recording: refused (exit status 1)
    // with the line named, or fitted with an inflated STD and a warning.
    let (code, stdout, stderr) = fit("drift2.csv", &drift, &["--json", "--no-detrend"]);
    if code == Some(0) {
        assert!(std_of(&stdout) > 1.3 * clean_std);
        assert!(stderr.contains("a line explains"), "{stderr}");
    } else {
        assert_eq!(code, Some(1));
        assert!(
            stderr.contains("drop --no-detrend") && stderr.contains("channel S1M1"),
            "{stderr}"
        );
    }
    // White noise only: no correlated component.
    let mut state = 12345u64;
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let white: Vec<f64> = (0..4000)
        .map(|_| {
            let (a, b) = (uniform(), uniform());
            0.3e-6 * (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
        })
        .collect();
    let (code, stdout, _) = fit("white.csv", &white, &[]);
    assert_eq!(code, Some(0));
    assert!(stdout.contains("no correlated component"), "{stdout}");
    // A constant channel: exit status 1 naming the file and the column.
    let (code, stdout, stderr) = fit("const.csv", &vec![0.0; 1000], &[]);
    assert_eq!(code, Some(1));
    assert!(stdout.is_empty());
    assert!(
        stderr.contains("const.csv")
            && stderr.contains("channel S1M1")
            && stderr.contains("constant"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fit_bad_input_fails_with_status_1_naming_the_file_or_field() {
    let dir = temp_dir("noise-fit-bad");
    let geometry = geometry();
    let geo_s = geometry.to_str().unwrap();
    let fit = |tof: &Path, geo: &str, extra: &[&str]| {
        let mut a = vec![
            "noise",
            "fit",
            "--tof",
            tof.to_str().unwrap(),
            "--geometry",
            geo,
        ];
        a.extend(extra);
        ultrapose(&a)
    };
    let check = |out: std::process::Output, needles: &[&str]| {
        assert_eq!(out.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&out.stderr);
        for n in needles {
            assert!(stderr.contains(n), "{n:?} not in: {stderr}");
        }
        assert!(out.stdout.is_empty());
    };
    // Missing recording and missing geometry.
    let missing = dir.join("no-such-recording.csv");
    check(fit(&missing, geo_s, &[]), &["no-such-recording.csv"]);
    let rec = dir.join("rec.csv");
    write_bundled_recording(&rec);
    let no_geo = dir.join("no-such-geometry.toml");
    check(
        fit(&rec, no_geo.to_str().unwrap(), &[]),
        &["no-such-geometry.toml"],
    );
    // --order outside 1..=6.
    check(fit(&rec, geo_s, &["--order", "7"]), &["--order", "1..=6"]);
    // A TOF outside (-1, 1) s on file line 5, channel S1M3.
    let text = std::fs::read_to_string(&rec).unwrap();
    let mut lines: Vec<String> = text.lines().take(400).map(str::to_string).collect();
    let mut cells: Vec<String> = lines[4].split(',').map(str::to_string).collect();
    cells[3] = "2.5".into();
    lines[4] = cells.join(",");
    let bad = dir.join("bad-tof.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    check(fit(&bad, geo_s, &[]), &["bad-tof.csv:5:", ": S1M3: "]);
    // Too short: 100 samples.
    let short = dir.join("short.csv");
    std::fs::write(
        &short,
        text.lines().take(101).collect::<Vec<_>>().join("\n") + "\n",
    )
    .unwrap();
    check(fit(&short, geo_s, &[]), &["short.csv", "256"]);
    std::fs::remove_dir_all(&dir).ok();
}
