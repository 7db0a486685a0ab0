//! Findings of the newcomer walkthrough about `calibrate-mics` and its chaining with
//! `locate`: the written `tof_std_s` is the noise of one raw reading (not of one averaged
//! calibration TOF), readable numbers, unit-suffixed flag aliases, a microphone with too few
//! calibration positions named in the error.

mod common;
use common::{json, temp_dir, ultrapose};

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const C: f64 = 343.2;
const HD: f64 = 5e-6;
/// Raw reading noise, s.
const READING_STD: f64 = 1e-7;
/// Readings per averaged calibration TOF: the averaged noise is READING_STD / 5 = 2e-8 s.
const AVERAGED: u64 = 25;

fn mics() -> Vec<(&'static str, Point3<f64>)> {
    vec![
        ("A", Point3::new(1.4, 0.2, 0.9)),
        ("B", Point3::new(0.5, 1.2, 1.0)),
        ("C", Point3::new(-0.3, 0.1, 1.1)),
        ("D", Point3::new(0.5, -0.8, 1.5)),
        ("E", Point3::new(0.6, 0.3, 1.8)),
    ]
}

fn tof(p: &Point3<f64>, m: &Point3<f64>) -> f64 {
    (m - p).norm() / C + HD
}

/// CAL.csv (12 positions, averaged TOFs with noise 2e-8 s) and TOF.csv (raw readings with
/// noise 1e-7 s, 40 rows of a static sender) in `dir`.
fn write_data(dir: &std::path::Path) -> (String, String) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let avg = Normal::new(0.0, READING_STD / (AVERAGED as f64).sqrt()).unwrap();
    let raw = Normal::new(0.0, READING_STD).unwrap();
    let names: Vec<&str> = mics().iter().map(|m| m.0).collect();
    let mut cal = format!("x_m,y_m,z_m,{}\n", names.join(","));
    for x in [0.3, 0.7] {
        for y in [-0.05, 0.45] {
            for z in [-0.1, 0.1, 0.3] {
                let p = Point3::new(x, y, z);
                let cells: Vec<String> = mics()
                    .iter()
                    .map(|(_, m)| format!("{:.10e}", tof(&p, m) + avg.sample(&mut rng)))
                    .collect();
                cal.push_str(&format!("{x},{y},{z},{}\n", cells.join(",")));
            }
        }
    }
    let mut tofs = format!("time_s,{}\n", names.join(","));
    let p = Point3::new(0.5, 0.2, 0.1);
    for k in 0..40 {
        let cells: Vec<String> = mics()
            .iter()
            .map(|(_, m)| format!("{:.10e}", tof(&p, m) + raw.sample(&mut rng)))
            .collect();
        tofs.push_str(&format!("{},{}\n", k as f64 * 0.02, cells.join(",")));
    }
    let cal_path = dir.join("cal.csv");
    let tof_path = dir.join("tof.csv");
    std::fs::write(&cal_path, cal).unwrap();
    std::fs::write(&tof_path, tofs).unwrap();
    (
        cal_path.display().to_string(),
        tof_path.display().to_string(),
    )
}

fn toml_value(text: &str, key: &str) -> String {
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key} = ")))
        .unwrap_or_else(|| panic!("no {key} in {text}"))
        .to_string()
}

#[test]
fn calibrated_mics_file_states_the_reading_noise_so_locate_accepts_clean_readings() {
    let dir = temp_dir("wt-cal-chain");
    let (cal, tof) = write_data(&dir);
    let mics_path = dir.join("mics.toml").display().to_string();
    // As docs/workflow.md chains them: the calibration data's (averaged) noise is 2e-8 s.
    let out = ultrapose(&[
        "calibrate-mics",
        "--data",
        &cal,
        "--tof-std",
        "2e-8",
        "--out",
        &mics_path,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&mics_path).unwrap();
    // Not the averaged 2e-8 s: the per-reading default, with a comment saying what it is.
    assert_eq!(toml_value(&text, "tof_std_s"), "1e-7", "{text}");
    assert!(
        text.contains("# tof_std_s = 1e-7 s: the standard deviation of ONE raw TOF reading"),
        "{text}"
    );
    assert!(text.contains("--tof-std-s = 2e-8 s"), "{text}");
    // Readable numbers that read back (exponent notation for the microseconds).
    let hd = toml_value(&text, "hardware_delay_s");
    assert!(hd.contains("e-") && !hd.starts_with("0.00"), "{hd}");
    let hd: f64 = hd.parse().unwrap();
    assert!((hd - HD).abs() < 2e-6, "{hd}");
    // 40 clean rows with readings of noise 1e-7 s: at p < 1e-6 none is expected to be
    // inconsistent (before the fix, tof_std_s = 2e-8 made most of them so).
    let out = ultrapose(&["locate", "--mics", &mics_path, "--tof", &tof]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("inconsistent"), "{stderr}");
}

#[test]
fn reading_noise_is_given_or_estimated_from_the_residuals() {
    let dir = temp_dir("wt-cal-reading");
    let (cal, _) = write_data(&dir);
    let v = json(&[
        "calibrate-mics",
        "--data",
        &cal,
        "--tof-std-s",
        "2e-8",
        "--readings-per-average",
        &AVERAGED.to_string(),
        "--json",
    ]);
    assert_eq!(v["tof_std_s_source"], "estimated");
    assert_eq!(v["calibration_tof_std_s"].as_f64(), Some(2e-8));
    let s = v["tof_std_s"].as_f64().unwrap();
    // sqrt(chi2/dof) on 60 readings - 17 unknowns = 43 degrees of freedom has a relative
    // standard deviation of about 1/sqrt(2 * 43) = 11 %: 35 % is 3 of them.
    assert!((s / READING_STD - 1.0).abs() < 0.35, "{s}");
    let text = String::from_utf8(
        ultrapose(&[
            "calibrate-mics",
            "--data",
            &cal,
            "--reading-tof-std-s",
            "1.5e-7",
        ])
        .stdout,
    )
    .unwrap();
    assert_eq!(toml_value(&text, "tof_std_s"), "1.5e-7", "{text}");
    assert!(text.contains("given by --reading-tof-std-s"), "{text}");
    let e = ultrapose(&["calibrate-mics", "--data", &cal, "--reading-tof-std-s", "2"]);
    let stderr = String::from_utf8_lossy(&e.stderr);
    assert!(
        !e.status.success()
            && stderr.contains("--reading-tof-std-s = 2 is outside the accepted range (0, 1) s"),
        "{stderr}"
    );
}

#[test]
fn unit_suffixed_aliases_are_accepted_and_shown() {
    let dir = temp_dir("wt-cal-alias");
    let (cal, _) = write_data(&dir);
    let a = json(&[
        "calibrate-mics",
        "--data",
        &cal,
        "--sound-speed-m-per-s",
        "343.2",
        "--hardware-delay-s",
        "5e-6",
        "--tof-std-s",
        "2e-8",
        "--json",
    ]);
    let b = json(&[
        "calibrate-mics",
        "--data",
        &cal,
        "--sound-speed",
        "343.2",
        "--hardware-delay",
        "5e-6",
        "--tof-std",
        "2e-8",
        "--json",
    ]);
    assert_eq!(a, b);
    assert_eq!(a["sound_speed_m_per_s"].as_f64(), Some(343.2));
    let help = String::from_utf8(ultrapose(&["calibrate-mics", "--help"]).stdout).unwrap();
    for alias in ["--sound-speed-m-per-s", "--hardware-delay-s", "--tof-std-s"] {
        assert!(help.contains(alias), "{alias} not in\n{help}");
    }
}

#[test]
fn a_microphone_with_too_few_positions_is_named() {
    let dir = temp_dir("wt-cal-few");
    let (cal, _) = write_data(&dir);
    // Microphone C (header column 6) keeps a reading in the first 3 data rows only.
    let text = std::fs::read_to_string(&cal).unwrap();
    let cut: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i <= 3 {
                return l.to_string();
            }
            let mut c: Vec<&str> = l.split(',').collect();
            c[5] = "";
            c.join(",")
        })
        .collect();
    let path = dir.join("calC.csv");
    std::fs::write(&path, cut.join("\n") + "\n").unwrap();
    let out = ultrapose(&["calibrate-mics", "--data", path.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(
            "calC.csv: microphone C (header column 6) has a reading at 3 calibration positions \
             (lines 2, 3, 4); accepted: at least 4 non-coplanar sender positions per microphone"
        ),
        "{stderr}"
    );
}
