//! End-to-end tests of `ultrapose place-mics` and `ultrapose calibrate-mics`: thesis numbers
//! (Table 7.1) and independent recomputations of what the binary prints, recovery of known
//! microphones from synthetic TOFs, and failures with exit status 1 that name the bad input.

mod common;
use common::{floats, json, temp_dir, ultrapose};

use nalgebra::{Matrix3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ultrapose_acoustics::placement::trace_pss;

/// The unit directions of a `place-mics --json` output.
fn directions(v: &serde_json::Value) -> Vec<Vector3<f64>> {
    v["directions"]
        .as_array()
        .expect("directions")
        .iter()
        .map(|d| {
            let d = floats(d);
            assert_eq!(d.len(), 3);
            Vector3::new(d[0], d[1], d[2])
        })
        .collect()
}

/// trace((H^T H)^-1) for unit rows, computed here without the library (thesis (7.5)).
fn trace_of_pss(dirs: &[Vector3<f64>]) -> f64 {
    let mut hth = Matrix3::zeros();
    for d in dirs {
        hth += d * d.transpose();
    }
    hth.try_inverse().expect("non-singular layout").trace()
}

#[test]
fn place_mics_reaches_table_7_1_and_its_cost_recomputes() {
    // Table 7.1: J = 3.00 (3 microphones), 2.25 (4), 1.83 (5), 1.50 (6); all but the first
    // are also common-mode insensitive (Sec. 7.1). The table prints two decimals: tolerance
    // half a unit of the last digit.
    for (count, common_mode, thesis) in [
        ("3", false, 3.00),
        ("4", true, 2.25),
        ("5", true, 1.83),
        ("6", true, 1.50),
    ] {
        let mut args = vec!["place-mics", "--count", count, "--json"];
        if common_mode {
            args.push("--common-mode");
        }
        let v = json(&args);
        let cost = v["cost"].as_f64().unwrap();
        let dirs = directions(&v);
        assert_eq!(dirs.len(), count.parse::<usize>().unwrap());
        assert!((cost - thesis).abs() <= 0.005, "{count}: J = {cost}");
        for d in &dirs {
            assert!((d.norm() - 1.0).abs() < 1e-9, "{count}: |d| = {}", d.norm());
        }
        // The printed cost is the cost of the printed layout: recomputed here and by the
        // library (JSON keeps 17 significant digits; the optimum is flat, so 1e-9).
        let here = trace_of_pss(&dirs);
        let lib = trace_pss(&dirs).unwrap();
        assert!((here - cost).abs() < 1e-9 && (lib - cost).abs() < 1e-9);
        // AM-HM: trace of the inverse of a 3x3 with trace N is at least 9/N.
        assert!(cost >= 9.0 / dirs.len() as f64 - 1e-9);
        if common_mode {
            let sum: Vector3<f64> = dirs.iter().sum();
            assert!(sum.norm() < 1e-6, "{count}: |sum| = {}", sum.norm());
        }
    }
    // Without the constraint 5 microphones reach the bound 9/5 = 1.80 < 1.83.
    let v = json(&["place-mics", "--count", "5", "--json"]);
    assert!((v["cost"].as_f64().unwrap() - 1.8).abs() < 1e-6);
}

#[test]
fn four_microphones_form_the_table_7_1_tetrahedron() {
    // Table 7.1, 4 microphones: M1 at theta = 90 deg, M2..M4 at theta = -19.6 deg and
    // phi = 0, 120, -120 deg: a regular tetrahedron, every pair at cos = -1/3, and common-mode
    // insensitive. The printed angle (asin(1/3) = 19.47 deg, printed 19.6) allows 0.2 deg;
    // the optimizer stops near 1e-8 in the directions, hence 1e-6 on the cosines.
    let v = json(&["place-mics", "--count", "4", "--common-mode", "--json"]);
    let d = directions(&v);
    for i in 0..4 {
        for j in i + 1..4 {
            let c = d[i].dot(&d[j]);
            assert!(
                (c + 1.0 / 3.0).abs() < 1e-6,
                "M{} M{}: cos {c}",
                i + 1,
                j + 1
            );
        }
    }
    assert!((d[0].z - 1.0).abs() < 1e-9);
    for m in &d[1..] {
        let theta = m.z.asin().to_degrees();
        assert!((theta + 19.6).abs() < 0.2, "theta = {theta}");
    }
    // Without the constraint J only sees the lines of the directions (h and -h give the
    // same H^T H): the optimum is the tetrahedron up to signs, |cos| = 1/3, same J.
    let free = json(&["place-mics", "--count", "4", "--json"]);
    let f = directions(&free);
    for i in 0..4 {
        for j in i + 1..4 {
            assert!((f[i].dot(&f[j]).abs() - 1.0 / 3.0).abs() < 1e-6);
        }
    }
    assert!((free["cost"].as_f64().unwrap() - v["cost"].as_f64().unwrap()).abs() < 1e-9);
    // The same seed gives the same layout.
    assert_eq!(
        v,
        json(&["place-mics", "--count", "4", "--common-mode", "--json"])
    );
}

#[test]
fn place_mics_refuses_out_of_range_values_with_status_1() {
    for (args, field) in [
        (vec!["place-mics", "--count", "2"], "--count"),
        (vec!["place-mics", "--count", "65"], "--count"),
        (
            vec!["place-mics", "--count", "3", "--common-mode"],
            "--common-mode",
        ),
        (
            vec!["place-mics", "--count", "4", "--starts", "0"],
            "--starts",
        ),
    ] {
        let out = ultrapose(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(field), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty());
    }
}

/// Microphones of the calibration tests, m (around the TC1 workspace).
const MICS: [[f64; 3]; 4] = [
    [1.5, 0.149, 0.0],
    [0.5, 1.149, 0.0],
    [0.5, 0.149, 1.0],
    [-0.2, -0.5, 0.6],
];
const SOUND_SPEED: f64 = 343.2;
const HD_S: f64 = 1e-4;

/// 12 known sender positions on a 3 x 2 x 2 grid (non-coplanar), m.
fn senders() -> Vec<[f64; 3]> {
    let mut s = Vec::new();
    for x in [0.3, 0.5, 0.7] {
        for y in [-0.05, 0.35] {
            for z in [-0.1, 0.2] {
                s.push([x, y, z]);
            }
        }
    }
    s
}

/// Writes CAL.csv with TOF = |S - M| / c + HD + noise (std `noise_s`, seeded).
fn write_cal(path: &std::path::Path, noise_s: f64, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let mut text = String::from("x_m,y_m,z_m,M1,M2,M3,M4\n");
    for s in senders() {
        let sp = Point3::from(s);
        let row: Vec<String> = MICS
            .iter()
            .map(|m| {
                let d = (Point3::from(*m) - sp).norm();
                let tof = d / SOUND_SPEED + HD_S + noise_s * normal.sample(&mut rng);
                format!("{tof:.15e}")
            })
            .collect();
        text += &format!("{},{},{},{}\n", s[0], s[1], s[2], row.join(","));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn calibrate_mics_recovers_known_microphones_from_exact_tofs() {
    let dir = temp_dir("calibrate-exact");
    let cal = dir.join("cal.csv");
    write_cal(&cal, 0.0, 0);
    let cal_s = cal.to_str().unwrap();
    let v = json(&["calibrate-mics", "--data", cal_s, "--json"]);
    // Exact data, speed of sound and hardware delay both estimated: the refinement converges
    // to the truth; the CSV keeps 16 significant digits of each TOF (~1e-19 s), so 1e-9 m is
    // limited by the solver's stopping rule, not by the data.
    let mics = v["microphones"].as_array().unwrap();
    assert_eq!(mics.len(), 4);
    for (m, truth) in mics.iter().zip(MICS) {
        let p = floats(&m["position_m"]);
        for k in 0..3 {
            assert!((p[k] - truth[k]).abs() < 1e-9, "{}: {p:?}", m["name"]);
        }
    }
    assert!((v["sound_speed_m_per_s"].as_f64().unwrap() - SOUND_SPEED).abs() < 1e-6);
    assert!((v["hardware_delay_s"].as_f64().unwrap() - HD_S).abs() < 1e-12);
    assert_eq!(v["degrees_of_freedom"].as_u64(), Some(12 * 4 - (4 * 3 + 2)));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn calibrate_mics_recovers_microphones_from_noisy_tofs_within_its_stated_std() {
    // TOF noise 1e-7 s (the thesis's averaged readings, Sec. 7.3), told to the command.
    // Each coordinate must be within 4 of its reported standard deviations of the truth,
    // and within 2 mm (the reported stds are 0.05..0.45 mm for this layout). The residual RMS
    // must match the noise: chi-square within 4 sd of its degrees of freedom.
    let dir = temp_dir("calibrate-noisy");
    let cal = dir.join("cal.csv");
    write_cal(&cal, 1e-7, 7);
    let out_toml = dir.join("mics.toml");
    let (cal_s, toml_s) = (cal.to_str().unwrap(), out_toml.to_str().unwrap());
    let v = json(&[
        "calibrate-mics",
        "--data",
        cal_s,
        "--tof-std",
        "1e-7",
        "--json",
    ]);
    let mics = v["microphones"].as_array().unwrap();
    for (m, truth) in mics.iter().zip(MICS) {
        let (p, sd) = (floats(&m["position_m"]), floats(&m["std_m"]));
        eprintln!(
            "{}: error {:?} m, std {sd:?} m",
            m["name"],
            [p[0] - truth[0], p[1] - truth[1], p[2] - truth[2]]
        );
        for k in 0..3 {
            let err = (p[k] - truth[k]).abs();
            assert!(sd[k] > 0.0 && sd[k] < 1e-3, "{}: std {sd:?}", m["name"]);
            assert!(
                err < 4.0 * sd[k] && err < 2e-3,
                "{}: {p:?} +- {sd:?}",
                m["name"]
            );
        }
    }
    let c = v["sound_speed_m_per_s"].as_f64().unwrap();
    let c_sd = v["sound_speed_std_m_per_s"].as_f64().unwrap();
    assert!((c - SOUND_SPEED).abs() < 4.0 * c_sd, "{c} +- {c_sd}");
    let hd = v["hardware_delay_s"].as_f64().unwrap();
    let hd_sd = v["hardware_delay_std_s"].as_f64().unwrap();
    assert!((hd - HD_S).abs() < 4.0 * hd_sd, "{hd} +- {hd_sd}");
    let chi2 = v["chi_square"].as_f64().unwrap();
    let dof = v["degrees_of_freedom"].as_f64().unwrap();
    assert!(
        (chi2 - dof).abs() < 4.0 * (2.0 * dof).sqrt(),
        "{chi2} on {dof}"
    );
    // The MICS.toml output (written atomically with --out) holds the same positions.
    let out = ultrapose(&["calibrate-mics", "--data", cal_s, "--out", toml_s]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file: toml::Value = toml::from_str(&std::fs::read_to_string(&out_toml).unwrap()).unwrap();
    let listed = file["microphone"].as_array().unwrap();
    for (entry, m) in listed.iter().zip(mics) {
        assert_eq!(entry["name"].as_str(), m["name"].as_str());
        let p: Vec<f64> = entry["position_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_float().unwrap())
            .collect();
        assert_eq!(p, floats(&m["position_m"]));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn calibrate_mics_bad_input_fails_with_status_1_naming_the_file_or_field() {
    let dir = temp_dir("calibrate-bad");
    let missing = dir.join("no-such-cal.csv");
    let out = ultrapose(&["calibrate-mics", "--data", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no-such-cal.csv"), "{stderr}");

    // A TOF outside [0, 1) s on data line 3 (file line 4), microphone M2.
    let cal = dir.join("cal.csv");
    write_cal(&cal, 0.0, 0);
    let text = std::fs::read_to_string(&cal).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[3].split(',').map(str::to_string).collect();
    cells[4] = "1.5".into();
    lines[3] = cells.join(",");
    let bad = dir.join("bad-tof.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let out = ultrapose(&["calibrate-mics", "--data", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bad-tof.csv:4:") && stderr.contains(": M2: "),
        "{stderr}"
    );
    assert!(stderr.contains("[0, 1)"), "{stderr}");

    // Out-of-range options name the option.
    let cal_s = cal.to_str().unwrap();
    for (args, field) in [
        (vec!["--tof-std", "0"], "--tof-std"),
        (vec!["--sound-speed", "0"], "--sound-speed"),
        (vec!["--hardware-delay", "2"], "--hardware-delay"),
    ] {
        let mut all = vec!["calibrate-mics", "--data", cal_s];
        all.extend(&args);
        let out = ultrapose(&all);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(field),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
