//! Findings of the newcomer walkthrough about `locate` (and the flag names it shares with
//! `track`) and `noise compensation`'s text output: `--drop-outlier` writes the refit without
//! the identified outlier, `--prior` / `--initial-guess` are aliases of each other, gains are
//! printed as numbers.

mod common;
use common::{temp_dir, ultrapose};

use nalgebra::Point3;

const MICS: &str = "sound_speed_m_per_s = 343.2\n\
    [[microphone]]\nname = \"A\"\nposition_m = [1.4, 0.2, 0.9]\n\
    [[microphone]]\nname = \"B\"\nposition_m = [0.5, 1.2, 1.0]\n\
    [[microphone]]\nname = \"C\"\nposition_m = [-0.3, 0.1, 1.1]\n\
    [[microphone]]\nname = \"D\"\nposition_m = [0.5, -0.8, 1.5]\n\
    [[microphone]]\nname = \"E\"\nposition_m = [0.6, 0.3, 1.8]\n";

fn setup(tag: &str) -> (String, String, Point3<f64>) {
    let dir = temp_dir(tag);
    let mics = [
        Point3::new(1.4, 0.2, 0.9),
        Point3::new(0.5, 1.2, 1.0),
        Point3::new(-0.3, 0.1, 1.1),
        Point3::new(0.5, -0.8, 1.5),
        Point3::new(0.6, 0.3, 1.8),
    ];
    let s = Point3::new(0.5, 0.2, 0.1);
    // Noise-free TOFs (12 digits), then the same with microphone C 20 us late (an echo).
    let row = |late: f64| -> String {
        mics.iter()
            .enumerate()
            .map(|(i, m)| {
                let extra = if i == 2 { late } else { 0.0 };
                format!("{:.12e}", (m - s).norm() / 343.2 + extra)
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    let tof = format!("time_s,A,B,C,D,E\n0,{}\n0.02,{}\n", row(0.0), row(2e-5));
    let mics_path = dir.join("mics.toml");
    let tof_path = dir.join("tof.csv");
    std::fs::write(&mics_path, MICS).unwrap();
    std::fs::write(&tof_path, tof).unwrap();
    (
        mics_path.display().to_string(),
        tof_path.display().to_string(),
        s,
    )
}

fn rows(out: &std::process::Output) -> Vec<Vec<String>> {
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn drop_outlier_writes_the_refit_without_the_identified_reading() {
    let (mics, tof, s) = setup("wt-locate-drop");
    let out = ultrapose(&["locate", "--mics", &mics, "--tof", &tof]);
    assert!(out.status.success());
    let r = rows(&out);
    assert_eq!(r[1][14], "inconsistent");
    let biased = Point3::new(
        r[1][1].parse::<f64>().unwrap(),
        r[1][2].parse().unwrap(),
        r[1][3].parse().unwrap(),
    );
    assert!((biased - s).norm() > 1e-3, "{biased}");
    let out = ultrapose(&["locate", "--mics", &mics, "--tof", &tof, "--drop-outlier"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let r = rows(&out);
    assert_eq!(r[0][14], "ok");
    assert_eq!(
        (r[1][13].as_str(), r[1][14].as_str()),
        ("C", "outlier_dropped")
    );
    assert_eq!(r[1][10], "4");
    let p = Point3::new(
        r[1][1].parse::<f64>().unwrap(),
        r[1][2].parse().unwrap(),
        r[1][3].parse().unwrap(),
    );
    // Noise-free readings to 12 digits (~1e-12 s, 1e-9 m): the refit is the true position.
    assert!((p - s).norm() < 1e-7, "{p}");
    assert!(
        stderr.contains(":3: outlier dropped: the reading of microphone C"),
        "{stderr}"
    );
    assert!(!stderr.contains("inconsistent fix"), "{stderr}");
}

#[test]
fn prior_and_initial_guess_name_the_same_flag_in_locate_and_track() {
    let (mics, tof, _) = setup("wt-locate-alias");
    let a = ultrapose(&[
        "locate",
        "--mics",
        &mics,
        "--tof",
        &tof,
        "--prior",
        "0.5,0.2,0.1",
    ]);
    let b = ultrapose(&[
        "locate",
        "--mics",
        &mics,
        "--tof",
        &tof,
        "--initial-guess",
        "0.5,0.2,0.1",
    ]);
    assert!(a.status.success() && b.status.success());
    assert_eq!(a.stdout, b.stdout);
    // One name in both helps (the older spellings are hidden aliases).
    for cmd in ["locate", "track"] {
        let help = String::from_utf8(ultrapose(&[cmd, "--help"]).stdout).unwrap();
        assert!(help.contains("--initial-guess-m <X,Y,Z>"), "{help}");
        assert!(!help.contains("--prior"), "{help}");
    }
    // track accepts --prior (it fails later, on the missing input file, not on the flag).
    let out = ultrapose(&[
        "track",
        "--mics",
        &mics,
        "--input",
        "no-such-file.csv",
        "--prior",
        "0.5,0.2,0.1",
    ]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no-such-file.csv") && !e.contains("unexpected argument"),
        "{e}"
    );
}

#[test]
fn compensation_gains_are_printed_as_numbers() {
    let (mics, _, _) = setup("wt-noise-gains");
    let out = ultrapose(&[
        "noise",
        "compensation",
        "--mics",
        &mics,
        "--sender",
        "0.6,0.3,0.1",
        "--reference",
        "0.5,0.2,0.0",
        "--reference",
        "0.4,0.1,0.0",
    ]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(out.status.success());
    assert!(!text.contains('['), "{text}");
    assert!(
        text.starts_with("microphone  correlation  residual STD ratio  gains (references 1..2)"),
        "{text}"
    );
    let a: Vec<&str> = text.lines().nth(1).unwrap().split_whitespace().collect();
    assert_eq!(a.len(), 5, "{text}");
    for g in &a[3..] {
        assert_eq!(g.split('.').nth(1).map(str::len), Some(4), "{text}");
        g.parse::<f64>().unwrap();
    }
}

/// With five microphones one outlier of 25-200 us is named when its refit is decisively the
/// best (chi-square 6 below every other consistent refit), and an outlier that two refits
/// explain equally well is reported with both names and nothing dropped; no healthy reading
/// is dropped. (Taking any single consistent refit, as before, left 29 % of 600 such rows
/// inconsistent; the margin rule leaves 22 %, with 0 wrong drops; 1 wrong at a margin of 4.)
#[test]
fn drop_outlier_names_one_reading_only_when_the_readings_single_it_out() {
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};
    let dir = temp_dir("wt-locate-margin");
    let mics = [
        Point3::new(1.5, 0.2, 0.8),
        Point3::new(0.5, 1.3, 0.9),
        Point3::new(-0.4, 0.1, 1.0),
        Point3::new(0.5, -0.9, 1.6),
        Point3::new(1.2, 1.0, 1.4),
    ];
    let names = ["M1", "M2", "M3", "M4", "M5"];
    let mut text = String::from("sound_speed_m_per_s = 345.0\ntof_std_s = 1.0e-6\n");
    for (n, m) in names.iter().zip(&mics) {
        text += &format!(
            "[[microphone]]\nname = \"{n}\"\nposition_m = [{}, {}, {}]\n",
            m.x, m.y, m.z
        );
    }
    let mics_path = dir.join("mics.toml");
    std::fs::write(&mics_path, text).unwrap();
    let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, 1e-6).unwrap();
    let mut tof = String::from("time_s,M1,M2,M3,M4,M5\n");
    let mut truth = Vec::new();
    for k in 0..150 {
        let s = Point3::new(
            0.6 + rng.random_range(-0.2..0.2),
            0.3 + rng.random_range(-0.2..0.2),
            0.1 + rng.random_range(-0.2..0.2),
        );
        let bad = k % 5;
        let late = [25e-6, 50e-6, 200e-6][k % 3];
        let cells: Vec<String> = mics
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let t = (m - s).norm() / 345.0
                    + noise.sample(&mut rng)
                    + if i == bad { late } else { 0.0 };
                format!("{t:.12e}")
            })
            .collect();
        tof += &format!("{},{}\n", k as f64 * 0.02, cells.join(","));
        truth.push(bad);
    }
    let tof_path = dir.join("tof.csv");
    std::fs::write(&tof_path, tof).unwrap();
    let out = ultrapose(&[
        "locate",
        "--mics",
        mics_path.to_str().unwrap(),
        "--tof",
        tof_path.to_str().unwrap(),
        "--drop-outlier",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let (mut right, mut wrong, mut ambiguous) = (0, 0, 0);
    for (r, bad) in rows(&out).iter().zip(&truth) {
        if r[14] == "outlier_dropped" {
            if r[13] == names[*bad] {
                right += 1;
            } else {
                wrong += 1;
            }
        }
    }
    for line in stderr.lines() {
        if line.contains("cannot tell which (nothing dropped)") {
            ambiguous += 1;
            assert!(line.contains("leaving out any one of M"), "{line}");
        }
    }
    eprintln!("right {right}, wrong {wrong}, ambiguous {ambiguous} of 150");
    // Seed 11 measured: 121 right, 0 wrong, 29 ambiguous. Asserted: never a healthy reading
    // dropped, and at least 70 % named (the old rule, any single consistent refit, named 71 %
    // of the 25-200 us outliers on 600 rows; the margin rule 78 %).
    assert_eq!(wrong, 0);
    assert!(right >= 105, "right {right} of 150");
    assert!(ambiguous >= 1);
}
