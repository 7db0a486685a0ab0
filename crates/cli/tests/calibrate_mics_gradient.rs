//! `ultrapose calibrate-mics --estimate-gradient`: microphone calibration in a room with a
//! vertical sound-speed gradient (thesis (7.6), Sec. 7.3), and the chain calibrate-mics ->
//! calibrate-robot rows with the MICS.toml it writes.
//!
//! The CAL.csv is made here with the inverse-speed atmosphere of the example installation
//! (docs/examples/user-mics.toml: n_r = 1/345.08 s/m, n_grad = 3e-6 s/m^2, reference
//! (0.5, 0.2, 0) m), 27 positions on a 0.2 m grid with heights -0.2, 0, 0.2 m, TOFs with
//! 2e-8 s noise.

mod common;
use common::{floats, json, temp_dir, ultrapose};

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const MICS: [[f64; 3]; 4] = [
    [1.5, 0.2, 0.8],
    [0.5, 1.3, 0.9],
    [-0.4, 0.1, 1.0],
    [0.5, -0.9, 1.6],
];
const N_R: f64 = 0.0028978971243377215;
const N_GRAD: f64 = 3e-6;
const SIGMA: f64 = 2e-8;

/// CAL.csv with heights `k * height_step_m`, k = -1, 0, 1.
fn write_cal(dir: &Path, name: &str, height_step_m: f64, seed: u64) -> PathBuf {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, SIGMA).unwrap();
    let mut text = String::from("x_m,y_m,z_m,M1,M2,M3,M4\n");
    for i in -1..=1 {
        for j in -1..=1 {
            for k in -1..=1 {
                let s = Point3::new(
                    0.5 + 0.2 * i as f64,
                    0.2 + 0.2 * j as f64,
                    height_step_m * k as f64,
                );
                let cells: Vec<String> = MICS
                    .iter()
                    .map(|m| {
                        let m = Point3::from(*m);
                        // (7.6) with the reference at z = 0.
                        let t = (m - s).norm() * (N_R + 0.5 * (m.z + s.z) * N_GRAD)
                            + noise.sample(&mut rng);
                        format!("{t:.15e}")
                    })
                    .collect();
                text.push_str(&format!("{},{},{},{}\n", s.x, s.y, s.z, cells.join(",")));
            }
        }
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn worst_mic_error_m(v: &serde_json::Value) -> f64 {
    v["microphones"]
        .as_array()
        .unwrap()
        .iter()
        .zip(MICS)
        .map(|(m, t)| {
            let p = floats(&m["position_m"]);
            ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Measured (seed 5): without --estimate-gradient the constant-speed fit has a reduced
/// chi-square of 14.5 and microphones up to 1.98 mm off, and the gradient test warns
/// (n_grad 3.15e-6 +- 8.8e-8 s/m^2, chi-square 1287 lower with it); with it the reduced
/// chi-square is 0.98, n_grad 1.7 sd from the truth, every microphone coordinate within
/// 1.8 sd (worst 0.097 mm), and `locate` with the MICS.toml fixes a sender to 0.02 mm.
#[test]
fn the_gradient_is_estimated_and_written_to_mics_toml() {
    let dir = temp_dir("cal-gradient");
    let cal = write_cal(&dir, "cal.csv", 0.2, 5);
    let cal_s = cal.to_str().unwrap();
    let common = [
        "calibrate-mics",
        "--data",
        cal_s,
        "--tof-std-s",
        "2e-8",
        "--hardware-delay",
        "0",
    ];

    // Without --estimate-gradient: a constant speed, biased microphones, and a warning.
    let mut args = common.to_vec();
    args.push("--json");
    let out = ultrapose(&args);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("vertical sound-speed gradient") && stderr.contains("--estimate-gradient"),
        "{stderr}"
    );
    let check = &v["gradient_check"];
    assert_eq!(check["significant"], true, "{v}");
    assert!(
        (check["n_grad_s_per_m2"].as_f64().unwrap() - N_GRAD).abs() < 4e-7,
        "{check}"
    );
    assert!(v["gradient"].is_null());
    let constant_error = worst_mic_error_m(&v);
    assert!(constant_error > 0.5e-3, "{constant_error}");

    // With it: the [inverse_speed] table, n_grad within 4 sd, unbiased microphones.
    let toml_path = dir.join("mics.toml");
    let mut args = common.to_vec();
    args.extend([
        "--estimate-gradient",
        "--gradient-reference-m",
        "0.5,0.2,0",
        "--json",
    ]);
    let v = json(&args);
    let g = &v["gradient"];
    let (ng, sd) = (
        g["n_grad_s_per_m2"].as_f64().unwrap(),
        g["n_grad_std_s_per_m2"].as_f64().unwrap(),
    );
    assert!((ng - N_GRAD).abs() < 4.0 * sd && sd < 2e-7, "{g}");
    let (nr, nr_sd) = (
        g["n_r_s_per_m"].as_f64().unwrap(),
        g["n_r_std_s_per_m"].as_f64().unwrap(),
    );
    assert!((nr - N_R).abs() < 4.0 * nr_sd, "{g}");
    assert_eq!(floats(&g["reference_m"]), vec![0.5, 0.2, 0.0]);
    for (m, t) in v["microphones"].as_array().unwrap().iter().zip(MICS) {
        let (p, sd) = (floats(&m["position_m"]), floats(&m["std_m"]));
        for k in 0..3 {
            assert!((p[k] - t[k]).abs() < 4.0 * sd[k], "{m}");
        }
    }
    assert!(worst_mic_error_m(&v) < 0.3e-3, "{}", worst_mic_error_m(&v));
    let reduced = v["reduced_chi_square"].as_f64().unwrap();
    assert!(reduced < 1.5, "{reduced}");
    assert_eq!(v["status"], "ok");
    assert!(v["gradient_check"].is_null());

    let mut args = common.to_vec();
    args.extend([
        "--estimate-gradient",
        "--gradient-reference-m",
        "0.5,0.2,0",
        "--out",
        toml_path.to_str().unwrap(),
    ]);
    let out = ultrapose(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&toml_path).unwrap();
    let file: toml::Value = toml::from_str(&text).unwrap();
    assert!(file.get("sound_speed_m_per_s").is_none(), "{text}");
    let table = &file["inverse_speed"];
    assert!(
        (table["n_grad_s_per_m2"].as_float().unwrap() - ng).abs() < 1e-15,
        "{text}"
    );
    assert!(text.contains("# [inverse_speed] (7.6): n_r"), "{text}");
    // What `locate` reads: the file is a valid MICS.toml (one fix from exact TOFs).
    let s = Point3::new(0.45, 0.1, 0.1);
    let tofs: Vec<String> = MICS
        .iter()
        .map(|m| {
            let m = Point3::from(*m);
            format!("{:e}", (m - s).norm() * (N_R + 0.5 * (m.z + s.z) * N_GRAD))
        })
        .collect();
    let tof_csv = dir.join("tof.csv");
    std::fs::write(
        &tof_csv,
        format!("time_s,M1,M2,M3,M4\n0.0,{}\n", tofs.join(",")),
    )
    .unwrap();
    let out = ultrapose(&[
        "locate",
        "--mics",
        toml_path.to_str().unwrap(),
        "--tof",
        tof_csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let row: Vec<f64> = stdout
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .take(4)
        .map(|c| c.parse().unwrap())
        .collect();
    // The calibrated microphones are up to 0.1 mm off: the fix within 0.3 mm (measured
    // 0.02 mm).
    let e = ((row[1] - s.x).powi(2) + (row[2] - s.y).powi(2) + (row[3] - s.z).powi(2)).sqrt();
    assert!(e < 0.3e-3, "{stdout}");
}

/// Sender positions that do not span height cannot give the gradient: refused with the
/// criterion; without --estimate-gradient the same data calibrate, and no gradient check is
/// made (it would say nothing).
#[test]
fn a_gradient_needs_positions_that_span_height() {
    let dir = temp_dir("cal-gradient-flat");
    let cal = write_cal(&dir, "flat.csv", 0.02, 6);
    let cal_s = cal.to_str().unwrap();
    let out = ultrapose(&[
        "calibrate-mics",
        "--data",
        cal_s,
        "--tof-std-s",
        "2e-8",
        "--estimate-gradient",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("at least 0.05 m")
            && err.contains("spread the calibration positions in height"),
        "{err}"
    );
    let v = json(&[
        "calibrate-mics",
        "--data",
        cal_s,
        "--tof-std-s",
        "2e-8",
        "--json",
    ]);
    assert!(v["gradient_check"].is_null(), "{v}");
    // --gradient-reference-m needs --estimate-gradient; bad values are named.
    let out = ultrapose(&[
        "calibrate-mics",
        "--data",
        cal_s,
        "--gradient-reference-m",
        "0,0,0",
    ]);
    assert!(!out.status.success());
    let out = ultrapose(&[
        "calibrate-mics",
        "--data",
        cal_s,
        "--estimate-gradient",
        "--gradient-reference-m",
        "0,0",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--gradient-reference-m") && err.contains("x,y,z"),
        "{err}"
    );
}
