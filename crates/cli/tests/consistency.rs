//! End-to-end tests of the chi-square consistency checks of `ultrapose locate` and
//! `ultrapose calibrate-mics`: a gross outlier (one TOF off by a fraction of a millisecond)
//! gives status `inconsistent` with the statistic and the outlying microphone/row, on stdout
//! and on stderr; consistent data stay `ok` with unchanged numbers.

mod common;
use common::{json, temp_dir, ultrapose};

use nalgebra::Point3;

const SOUND_SPEED: f64 = 343.2;

/// Five microphones, not coplanar.
const MICS5: [[f64; 3]; 5] = [
    [1.5, 0.149, 0.0],
    [0.5, 1.149, 0.0],
    [0.5, 0.149, 1.0],
    [-0.3, -0.5, 0.8],
    [1.2, 1.0, 0.9],
];

fn mics_toml(n: usize) -> String {
    let mut t = format!("sound_speed_m_per_s = {SOUND_SPEED}\n");
    for (i, m) in MICS5.iter().take(n).enumerate() {
        t += &format!(
            "[[microphone]]\nname = \"M{}\"\nposition_m = [{}, {}, {}]\n",
            i + 1,
            m[0],
            m[1],
            m[2]
        );
    }
    t
}

/// TOF.csv rows for sender `s` with `offset[i]` added to microphone i's TOF and a
/// deterministic sub-sigma perturbation.
fn tof_row(time: f64, s: [f64; 3], n: usize, offset: &[f64]) -> String {
    let cells: Vec<String> = MICS5
        .iter()
        .take(n)
        .enumerate()
        .map(|(i, m)| {
            let d = (Point3::from(*m) - Point3::from(s)).norm();
            let jitter = 0.5e-7 * [0.3, -0.8, 0.5, 1.1, -0.2][i];
            format!("{:.15e}", d / SOUND_SPEED + jitter + offset[i])
        })
        .collect();
    format!("{time},{}\n", cells.join(","))
}

fn header(n: usize) -> String {
    let names: Vec<String> = (1..=n).map(|i| format!("M{i}")).collect();
    format!("time_s,{}\n", names.join(","))
}

#[test]
fn locate_flags_a_gross_outlier_and_names_the_microphone_with_five_readings() {
    let dir = temp_dir("consistency-locate5");
    let mics = dir.join("mics.toml");
    std::fs::write(&mics, mics_toml(5)).unwrap();
    let tof = dir.join("tof.csv");
    let s = [0.6, 0.2, 0.05];
    let text = header(5)
        + &tof_row(0.0, s, 5, &[0.0; 5])
        + &tof_row(0.02, s, 5, &[0.0, 0.0, 5e-4, 0.0, 0.0]);
    std::fs::write(&tof, text).unwrap();
    let out = ultrapose(&[
        "locate",
        "--mics",
        mics.to_str().unwrap(),
        "--tof",
        tof.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    let rows: Vec<&str> = stdout.lines().collect();
    assert!(
        rows[0].ends_with(",channels,chi_square,p_value,worst_microphone,status"),
        "{}",
        rows[0]
    );
    assert!(rows[1].ends_with(",,ok"), "{}", rows[1]);
    assert!(rows[2].ends_with(",M3,inconsistent"), "{}", rows[2]);
    assert!(
        stderr.contains(":3: inconsistent fix: chi-square")
            && stderr.contains("on 2 degrees of freedom")
            && stderr.contains("largest standardized residual: microphone M3")
            && stderr.contains("without microphone M3 the fix is consistent"),
        "{stderr}"
    );
    assert!(stderr.contains("1 of 2 fixes are inconsistent"), "{stderr}");
    assert!(!stderr.contains(":2: "), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn locate_flags_a_gross_outlier_with_four_readings_without_guessing_the_microphone() {
    let dir = temp_dir("consistency-locate4");
    let mics = dir.join("mics.toml");
    std::fs::write(&mics, mics_toml(4)).unwrap();
    let tof = dir.join("tof.csv");
    let s = [0.6, 0.2, 0.05];
    let text =
        header(4) + &tof_row(0.0, s, 4, &[0.0; 4]) + &tof_row(0.02, s, 4, &[5e-4, 0.0, 0.0, 0.0]);
    std::fs::write(&tof, text).unwrap();
    let out = ultrapose(&[
        "locate",
        "--mics",
        mics.to_str().unwrap(),
        "--tof",
        tof.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    let rows: Vec<&str> = stdout.lines().collect();
    assert!(rows[1].ends_with(",,ok"), "{}", rows[1]);
    assert!(rows[2].ends_with(",,inconsistent"), "{}", rows[2]);
    let f: Vec<&str> = rows[2].split(',').collect();
    let chi: f64 = f[11].parse().unwrap();
    let p: f64 = f[12].parse().unwrap();
    assert!(chi > 1e5 && p < 1e-6, "{}", rows[2]);
    assert!(
        stderr.contains(":3: inconsistent fix")
            && stderr.contains("on 1 degrees of freedom")
            && stderr.contains("cannot be identified"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// CAL.csv for the first 4 microphones at 12 sender positions, TOF = |S - M| / c + HD plus a
/// deterministic jitter of about `jitter_s`, plus `outlier_s` on (row `bad_row`, mic 1).
fn write_cal(path: &std::path::Path, jitter_s: f64, bad_row: usize, outlier_s: f64) {
    let mut text = String::from("x_m,y_m,z_m,M1,M2,M3,M4\n");
    let mut k = 0usize;
    let mut row = 0usize;
    for x in [0.3, 0.5, 0.7] {
        for y in [-0.05, 0.35] {
            for z in [-0.1, 0.2] {
                let s = Point3::new(x, y, z);
                let cells: Vec<String> = MICS5
                    .iter()
                    .take(4)
                    .enumerate()
                    .map(|(i, m)| {
                        k += 1;
                        // a fixed pseudo-random sequence in [-1, 1]
                        let u = ((k * 7919) % 2001) as f64 / 1000.0 - 1.0;
                        let extra = if row == bad_row && i == 1 {
                            outlier_s
                        } else {
                            0.0
                        };
                        let tof = (Point3::from(*m) - s).norm() / SOUND_SPEED
                            + 2e-6
                            + jitter_s * u
                            + extra;
                        format!("{tof:.15e}")
                    })
                    .collect();
                text += &format!("{x},{y},{z},{}\n", cells.join(","));
                row += 1;
            }
        }
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn calibrate_mics_flags_a_gross_outlier_names_its_row_and_can_drop_it() {
    let dir = temp_dir("consistency-cal");
    let good = dir.join("good.csv");
    write_cal(&good, 1e-7, 99, 0.0);
    let v = json(&["calibrate-mics", "--data", good.to_str().unwrap(), "--json"]);
    assert_eq!(v["status"], "ok", "{v}");
    assert!(v["worst_row"].is_null(), "{v}");
    let p = v["p_value"].as_f64().unwrap();
    assert!(p > 1e-6 && p <= 1.0, "{v}");
    let good_out = ultrapose(&["calibrate-mics", "--data", good.to_str().unwrap()]);
    assert!(good_out.status.success());
    assert!(good_out.stderr.is_empty(), "{good_out:?}");

    // Row 5 (line 6 of the file), microphone M2: 0.3 ms too late, about 10 cm.
    let bad = dir.join("bad.csv");
    write_cal(&bad, 1e-7, 4, 3e-4);
    let v = json(&["calibrate-mics", "--data", bad.to_str().unwrap(), "--json"]);
    assert_eq!(v["status"], "inconsistent", "{v}");
    assert!(v["p_value"].as_f64().unwrap() < 1e-6, "{v}");
    assert!(v["reduced_chi_square"].as_f64().unwrap() > 1e3, "{v}");
    assert_eq!(v["worst_row"]["line"], 6, "{v}");
    assert_eq!(v["worst_row"]["microphone"], "M2", "{v}");
    assert!(
        v["worst_row"]["p_value_without"].as_f64().unwrap() > 1e-6,
        "{v}"
    );
    let out = ultrapose(&["calibrate-mics", "--data", bad.to_str().unwrap()]);
    assert!(out.status.success());
    let stderr = String::from_utf8(out.stderr).unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap();
    for text in [&stderr, &stdout] {
        assert!(
            text.contains("the calibration is inconsistent")
                && text.contains("on 34 degrees of freedom")
                && text.contains("the worst row is line 6 (microphone M2")
                && text.contains("--exclude-line 6"),
            "{text}"
        );
    }
    let v = json(&[
        "calibrate-mics",
        "--data",
        bad.to_str().unwrap(),
        "--json",
        "--exclude-line",
        "6",
    ]);
    assert_eq!(v["status"], "ok", "{v}");
    assert_eq!(v["excluded_lines"], serde_json::json!([6]), "{v}");
    assert!(
        (v["sound_speed_m_per_s"].as_f64().unwrap() - SOUND_SPEED).abs() < 0.1,
        "{v}"
    );
    let out = ultrapose(&[
        "calibrate-mics",
        "--data",
        bad.to_str().unwrap(),
        "--exclude-line",
        "1",
    ]);
    assert!(!out.status.success());
    let e = String::from_utf8(out.stderr).unwrap();
    assert!(
        e.contains("--exclude-line 1") && e.contains("no data row on line 1"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The help of `command`, whitespace collapsed (the text is wrapped by hand).
fn help(command: &str) -> String {
    let out = ultrapose(&[command, "--help"]);
    assert!(out.status.success(), "{out:?}");
    String::from_utf8(out.stdout)
        .unwrap()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn calibrate_mics_help_states_the_positions_the_calibration_needs() {
    let h = help("calibrate-mics");
    for part in [
        "Each microphone needs 4 non-coplanar sender positions",
        "one more reading per estimated shared unknown",
        "with both estimated, 5 positions seen by every one of 2 or more microphones suffice, \
         a single microphone needs 6",
    ] {
        assert!(h.contains(part), "{part:?} missing in {h}");
    }
    assert!(!h.contains("each needs one more sender position"), "{h}");
}

#[test]
fn locate_help_says_when_the_worst_microphone_is_named() {
    let h = help("locate");
    for part in [
        "With 5 or more readings the row also names the microphone of the largest standardized \
         residual (worst_microphone)",
        "with 4 readings (1 degree of freedom) all standardized residuals are equal and \
         worst_microphone is empty",
    ] {
        assert!(h.contains(part), "{part:?} missing in {h}");
    }
}

/// CAL.csv (sound speed 343.2 m/s, hardware delay 2 us known; white TOF noise of 1e-7 s):
/// microphone M2 is seen at 5 of the 9 positions; at line 7 its TOF is 4 us (40 sigma) late
/// and M3 is missing. Without line 7 the chi-square is 28.43 on 16 degrees of freedom
/// (p-value 0.028); without the complete line 3 it is lower, 27.91, but on 15 (p-value 0.022):
/// a raw chi-square ranking names line 3.
const CAL_OUTLIER_IN_A_ROW_WITH_A_MISSING_READING: &str = "x_m,y_m,z_m,M1,M2,M3,M4\n\
    0.22553942814954614,0.1948432252008269,-0.1422756754611254,3.740645026374702e-03,2.924436646939664e-03,3.427573926084369e-03,3.741507514166371e-03\n\
    0.581618703157078,0.3419935434236152,-0.14213174919478155,2.767556879766187e-03,2.401302733223937e-03,3.385357100289600e-03,4.491216827049725e-03\n\
    0.7861840312577626,0.2276383015588387,0.14023122365772164,2.133936074009697e-03,2.842567835478571e-03,2.652267961186789e-03,4.268852514035732e-03\n\
    0.5391623756700141,-0.030288134588561083,0.07252471743015618,2.857869555832396e-03,,2.756675367517949e-03,3.515586821164081e-03\n\
    0.5536839638530313,0.08252917221044362,0.05725452159475097,2.771208064784967e-03,3.118113844978479e-03,2.760247596903052e-03,3.710279525567291e-03\n\
    0.3305846977913589,0.12309960057153294,0.10532203453066755,3.423786736313845e-03,3.051287278179633e-03,,3.283679836658448e-03\n\
    0.5099921260511124,-0.07720913324744891,0.036515177926979864,2.962817715640117e-03,,2.885932994232393e-03,3.471379943166711e-03\n\
    0.42069576372805806,0.19740576336807372,-0.04416126901359098,3.152558431725482e-03,,3.056591166929966e-03,3.821609430139807e-03\n\
    0.3670054899313217,-0.019559605412166253,-0.046809253968357015,3.342337378020311e-03,,3.115587008205048e-03,3.440578083253727e-03\n";

#[test]
fn calibrate_mics_ranks_the_rows_by_p_value_so_a_row_with_a_missing_reading_is_named() {
    let dir = temp_dir("consistency-cal-missing");
    let cal = dir.join("cal.csv");
    std::fs::write(&cal, CAL_OUTLIER_IN_A_ROW_WITH_A_MISSING_READING).unwrap();
    let v = json(&[
        "calibrate-mics",
        "--data",
        cal.to_str().unwrap(),
        "--json",
        "--sound-speed",
        "343.2",
        "--hardware-delay",
        "2e-6",
    ]);
    assert_eq!(v["status"], "inconsistent", "{v}");
    let w = &v["worst_row"];
    assert_eq!(w["line"], 7, "{v}");
    assert_eq!(w["microphone"], "M2", "{v}");
    assert_eq!(w["degrees_of_freedom_without"], 16, "{v}");
    let chi = w["chi_square_without"].as_f64().unwrap();
    let p = w["p_value_without"].as_f64().unwrap();
    assert!(
        (chi - 28.43).abs() < 0.05 && (0.02..0.04).contains(&p),
        "{v}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
