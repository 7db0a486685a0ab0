//! End-to-end tests of `ultrapose simulate`: presets, JSON keys, output files, bad files.

mod common;
use common::{temp_dir, ultrapose};

#[test]
fn list_names_every_thesis_preset() {
    let out = ultrapose(&["simulate", "--list"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "ts1",
        "ts1-compensated",
        "tc1-kp1",
        "tc3-kp2",
        "tc4-kp2",
        "tc1-kp1-uncompensated-dynamics",
    ] {
        assert!(
            text.lines()
                .any(|l| l.split_whitespace().next() == Some(name)),
            "{name} missing:\n{text}"
        );
    }
}

#[test]
fn preset_json_has_the_tracking_error_keys_and_out_writes_files() {
    let dir = temp_dir("sim");
    let out = ultrapose(&[
        "simulate",
        "--preset",
        "ts1-nominal",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["max", "std", "rms"] {
        assert_eq!(
            v["tracking_error_mm"][key].as_array().unwrap().len(),
            3,
            "{key}"
        );
    }
    // The x arc of TS1 (Fig. 8.1), read as about 12 mm.
    let arc = v["tracking_error_mm"]["max"][0].as_f64().unwrap();
    assert!((8.0..16.0).contains(&arc), "{arc}");
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    // Every column carries its unit; the outer regulator's output of the double loop is the
    // joint set point q_ref (rad).
    assert_eq!(
        header,
        "t_s,y_d_x_m,y_d_y_m,y_d_z_m,y_c_x_m,y_c_y_m,y_c_z_m,y_fb_x_m,y_fb_y_m,y_fb_z_m,\
         q1_rad,q2_rad,q3_rad,outer1_rad,outer2_rad,outer3_rad,\
         accel1_rad_s2,accel2_rad_s2,accel3_rad_s2,e_x_mm,e_y_mm,e_z_mm"
    );
    assert_eq!(
        csv.lines().nth(1).unwrap().split(',').count(),
        header.split(',').count()
    );
    assert_eq!(
        csv.lines().count(),
        151,
        "3 s at the controller rate (50 Hz) plus the header"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["scenario"], "ts1-nominal");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn full_rate_writes_every_plant_sub_step_and_the_output_says_what_it_wrote() {
    let dir = temp_dir("simfull");
    let out = ultrapose(&[
        "simulate",
        "--preset",
        "ts1-nominal",
        "--full-rate",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3001, "3 s at 1 kHz plus the header");
    // The controller-rate rows are the full-rate rows at every 20th sub-step.
    let every_20th: Vec<&str> = csv.lines().skip(1).step_by(20).collect();
    assert_eq!(every_20th.len(), 150);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("timeseries.csv: 3000 rows at 1000 Hz"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_scenario_file_names_file_line_and_field() {
    let dir = temp_dir("badsim");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "duration_s = 5\n[controller]\nsubsteps = 0\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.149, 0]\n").unwrap();
    let out = ultrapose(&["simulate", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "bad.toml:3:12: controller.substeps: 0 is outside the accepted range [1, 1000]"
        ),
        "{stderr}"
    );
    let out = ultrapose(&["simulate", "--preset", "tc9"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown preset"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn timeseries_header_names_the_unit_of_each_scheme_outer_output() {
    // The outer regulator's output is Cartesian (m) in the position-linearized scheme and a
    // joint acceleration (rad/s^2) in the single loop; the header says which.
    let dir = temp_dir("csvunits");
    for (controller, outer) in [
        (
            "scheme = \"position-linearized\"",
            "outer_x_m,outer_y_m,outer_z_m",
        ),
        (
            "structure = \"single-loop\"\ncompensation = false",
            "outer1_rad_s2,outer2_rad_s2,outer3_rad_s2",
        ),
        (
            "scheme = \"rate-linearized\"",
            "outer1_rad,outer2_rad,outer3_rad",
        ),
    ] {
        let path = dir.join("s.toml");
        std::fs::write(
            &path,
            format!(
                "duration_s = 0.2\n[controller]\n{controller}\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.149, 0.0]\n"
            ),
        )
        .unwrap();
        let out_dir = dir.join("out");
        let out = ultrapose(&[
            "simulate",
            path.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{controller}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let csv = std::fs::read_to_string(out_dir.join("timeseries.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(
            header.contains(&format!(",q3_rad,{outer},accel1_rad_s2,")),
            "{controller}: {header}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn waypoint_scenarios_load_their_csv_beside_the_file() {
    let dir = temp_dir("wp");
    std::fs::write(
        dir.join("path.csv"),
        "t_s,x_m,y_m,z_m\n0,0.5,0.149,0\n1,0.5,0.2,0\n2,0.45,0.2,0.05\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("wp.toml"),
        "duration_s = 3\n[trajectory]\nkind = \"waypoints\"\nfile = \"path.csv\"\n",
    )
    .unwrap();
    let out = ultrapose(&["simulate", dir.join("wp.toml").to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn noisy_presets_take_seed_and_compensation() {
    let run = |args: &[&str]| -> serde_json::Value {
        let out = ultrapose(args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let a = run(&[
        "simulate",
        "--preset",
        "tc1-kp1-nc1",
        "--seed",
        "5",
        "--json",
    ]);
    let b = run(&[
        "simulate",
        "--preset",
        "tc1-kp1-nc1",
        "--seed",
        "5",
        "--compensated",
        "--json",
    ]);
    let std = |v: &serde_json::Value| v["estimation_error_mm"]["std"][1].as_f64().unwrap();
    assert!(std(&b) * 2.0 < std(&a), "{} vs {}", std(&b), std(&a));
    // The open-loop EKF experiment of Table 8.4.
    let e = run(&[
        "simulate",
        "--preset",
        "ekf-tc1-kp1-nc1",
        "--seed",
        "3",
        "--json",
    ]);
    assert_eq!(e["estimation_error_mm"]["std"].as_array().unwrap().len(), 3);
    // The noise realized with App. A's closed form: the same seed, another realization whose
    // compensation leaves more (the ideal residual rises 1.28x; on seed 3 every axis rises).
    let compensated = |covariance: &str| {
        run(&[
            "simulate",
            "--preset",
            "ekf-tc1-kp1-nc1",
            "--seed",
            "3",
            "--compensated",
            "--realization-covariance",
            covariance,
            "--json",
        ])
    };
    let (exact, app_a) = (compensated("exact"), compensated("appendix-a"));
    for ax in 0..3 {
        let s = |v: &serde_json::Value| v["estimation_error_mm"]["std"][ax].as_f64().unwrap();
        assert!(
            s(&app_a) > s(&exact),
            "axis {ax}: {} vs {}",
            s(&app_a),
            s(&exact)
        );
    }
    let out = ultrapose(&[
        "simulate",
        "--preset",
        "tc1-kp1",
        "--realization-covariance",
        "exact",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ultrasound sensor"));
    let out = ultrapose(&["simulate", "--preset", "tc1-kp1", "--compensated"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ultrasound sensor"));
}

#[test]
fn without_a_scenario_the_headline_experiment_writes_its_reports() {
    let dir = temp_dir("headline");
    let out = ultrapose(&["simulate", "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("regular") && text.contains("compensated"),
        "{text}"
    );
    // It fits 100 columns (with the output folder named DIR), labels the axes, names what
    // ran and explains its names.
    let text = text.replace(dir.to_str().unwrap(), "DIR");
    for line in text.lines() {
        assert!(
            line.chars().count() <= 100,
            "{} columns: {line}",
            line.chars().count()
        );
    }
    assert!(
        text.lines()
            .any(|l| l.split_whitespace().collect::<Vec<_>>()
                == ["x", "y", "z", "x", "y", "z", "x", "y", "z", "x", "y", "z"]),
        "{text}"
    );
    for needle in [
        "acceleration phase excluded",
        "reference-sender compensation",
        "thesis Table 8.4",
        "  TC1 ",
        "  KP1 ",
        "  NC1 ",
        "timeseries.csv (3100 rows at 50 Hz",
    ] {
        assert!(text.contains(needle), "{needle:?} missing:\n{text}");
    }
    for name in ["tc1-kp1-nc1", "tc1-kp1-nc1-compensated"] {
        for file in [
            "index.html",
            "error.svg",
            "path.svg",
            "joints.svg",
            "timeseries.csv",
            "summary.json",
        ] {
            assert!(dir.join(name).join(file).is_file(), "{name}/{file} missing");
        }
        let svg = std::fs::read_to_string(dir.join(name).join("error.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.len() > 10_000);
        // 62 s at the controller rate by default (the 1 kHz series is --full-rate's).
        let csv = std::fs::read_to_string(dir.join(name).join("timeseries.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3101, "{name}");
    }
    // The landing page: both runs linked, the thesis's Table 8.4 beside ours, the error plot.
    let index = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(index.contains("tc1-kp1-nc1-compensated/index.html"));
    assert!(index.contains("thesis Table 8.4, compensated"));
    assert!(index.contains("<img src=\"error.svg\""));
    assert!(dir.join("error.svg").is_file());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_documented_user_installation_runs_and_reports_its_faults() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/examples/user-installation.toml"
    );
    let out = ultrapose(&["simulate", path, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let faults = v["faults"].as_array().expect("a faults array");
    assert_eq!(faults.len(), 2);
    assert_eq!(faults[0]["kind"], "blocked");
    assert!(v["fault_counts"]["blocked"].as_u64().unwrap() >= 150);
    assert!(v["fault_counts"]["multipath"].as_u64().unwrap() >= 25);
    for axis in 0..3 {
        let max = v["tracking_error_mm"]["max"][axis].as_f64().unwrap();
        assert!(max > 0.0 && max < 2.0, "axis {axis}: {max} mm");
    }
}

#[test]
fn an_unreachable_trajectory_is_reported_once() {
    let dir = temp_dir("simulate-unreachable");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/examples/user-installation.toml"
    ))
    .unwrap();
    let text = text.replace("to_m = [0.60, 0.30, 0.10]", "to_m = [5.0, 0.30, 0.10]");
    assert!(text.contains("to_m = [5.0, 0.30, 0.10]"));
    let path = dir.join("far.toml");
    std::fs::write(&path, text).unwrap();
    let out = ultrapose(&["simulate", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("unreachable"), "{stderr}");
    assert_eq!(
        stderr.matches("outside the reach").count(),
        1,
        "the reason is printed once: {stderr}"
    );
    assert!(!stderr.contains("caused by"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}
