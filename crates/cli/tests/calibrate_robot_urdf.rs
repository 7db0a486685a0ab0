//! End-to-end tests of `ultrapose calibrate-robot` on a URDF robot (docs/examples/ur5.urdf):
//! plan -> simulate with known origin errors -> solve through files recovers the errors
//! within 4 reported standard deviations, with the standard deviations printed; the plan
//! file carries the robot's six joints and names the robot.

mod common;
use common::{TempDir, json, repo, ultrapose};

use serde_json::Value;

fn ur5() -> String {
    repo().join("docs/examples/ur5.urdf").display().to_string()
}

/// The plan the tests share: 30 poses x 40 s about a point the UR5's flange reaches from many
/// joint vectors (as the sim crate's URDF calibration test).
fn plan(dir: &TempDir) -> (String, Value) {
    let plan = dir.join("plan.toml").display().to_string();
    let robot = ur5();
    let report = json(&[
        "calibrate-robot",
        "plan",
        "--robot",
        &robot,
        "--centre-m",
        "0.3,0.3,0.3",
        "--poses",
        "30",
        "--dwell-s",
        "40",
        "--out",
        &plan,
        "--json",
    ]);
    (plan, report)
}

/// The parameters a plan report identifies (a predicted sd) with the error put on each: 0.2
/// mm and 0.02 deg alternating in sign (a real arm's size: the thesis's Table 8.2 errors
/// are of 0.1-1 mm and 0.01-0.1 deg), as `--errors NAME=VALUE` pairs and SI values.
fn errors_on_identified(report: &Value) -> (String, Vec<(String, f64)>) {
    let mut pairs = Vec::new();
    let mut truth = Vec::new();
    for (i, p) in report["parameters"].as_array().unwrap().iter().enumerate() {
        if p["predicted_std"].is_null() {
            continue;
        }
        let name = p["name"].as_str().unwrap().to_string();
        let sign: f64 = if i % 2 == 0 { 1.0 } else { -1.0 };
        let (shown, si) = match p["kind"].as_str().unwrap() {
            "length" => (0.2 * sign, 0.2e-3 * sign),
            "angle" => (0.02 * sign, (0.02 * sign).to_radians()),
            other => panic!("kind {other}"),
        };
        pairs.push(format!("{name}={shown}"));
        truth.push((name, si));
    }
    (pairs.join(","), truth)
}

/// Every parameter of `fit` (the CLI's FitReport JSON) with a true error in `truth` is
/// estimated within 4 of its reported sd (a normal error beyond 4 sd has probability 6e-5:
/// the reported sd must be honest for this to hold), resolves it (sd below the error), and
/// every other parameter is fixed (not estimated).
fn assert_recovered(fit: &Value, truth: &[(String, f64)]) {
    let params = fit["parameters"].as_array().unwrap();
    assert_eq!(
        params.len(),
        42,
        "six origin parameters for each of 7 joints"
    );
    for p in params {
        let name = p["name"].as_str().unwrap();
        let Some((_, t)) = truth.iter().find(|(n, _)| n == name) else {
            assert_eq!(
                p["estimated"], false,
                "{name} is fixed: the plan cannot identify it"
            );
            continue;
        };
        assert_eq!(p["estimated"], true, "{name}");
        let (est, sd) = (p["estimate"].as_f64().unwrap(), p["std"].as_f64().unwrap());
        assert!(sd.is_finite() && sd > 0.0, "{name}: sd {sd}");
        let z = (est - t) / sd;
        assert!(
            z.abs() < 4.0,
            "{name}: estimate {est:e}, truth {t:e}, sd {sd:e}: {z:.2} sd off"
        );
        assert!(
            sd < t.abs(),
            "{name}: sd {sd:e} is not below the error {t:e}"
        );
    }
}

#[test]
fn plan_on_a_urdf_has_its_joints_and_the_identified_parameters_sd() {
    let dir = TempDir::new("calibrate-robot-urdf-plan");
    let (plan, report) = plan(&dir);
    let poses = report["plan"]["poses"].as_array().unwrap();
    assert_eq!(poses.len(), 30);
    assert!(poses.iter().all(|q| q.as_array().unwrap().len() == 6));
    assert_eq!(report["total_time_s"].as_f64().unwrap(), 30.0 * 45.0);
    let params = report["parameters"].as_array().unwrap();
    assert_eq!(params.len(), 42);
    assert_eq!(params[0]["name"], "joints[0].x");
    let identified: Vec<f64> = params
        .iter()
        .filter_map(|p| p["predicted_std"].as_f64())
        .collect();
    // Tool positions identify part of the six origin offsets per joint, not all of them.
    assert!(
        identified.len() > 6 && identified.len() < 42,
        "{} identified",
        identified.len()
    );
    // Of the size the thesis's plans give (0.01-0.1 mm, 0.001-0.01 deg), far from 0 or inf.
    assert!(
        identified.iter().all(|sd| *sd > 1e-8 && *sd < 1e-3),
        "{identified:?}"
    );
    let text = std::fs::read_to_string(&plan).unwrap();
    assert!(text.contains(&format!("robot = {:?}", ur5())), "{text}");
    assert!(text.contains("[q1, ..., q6]"), "{text}");
    // The text report lists the sd of each identified parameter and the others.
    let out = ultrapose(&[
        "calibrate-robot",
        "plan",
        "--robot",
        &ur5(),
        "--centre-m",
        "0.3,0.3,0.3",
        "--poses",
        "30",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(&format!(
            "predicted sd of the {} of 42 error parameters",
            identified.len()
        )),
        "{text}"
    );
    assert!(text.contains("  joints[0].x "), "{text}");
    assert!(
        text.contains("not identifiable from tool positions"),
        "{text}"
    );
    assert!(
        text.contains("(use --out PLAN.toml to save the poses)"),
        "{text}"
    );
}

#[test]
fn simulate_and_solve_on_a_urdf_recover_the_origin_errors_within_4_sd() {
    let dir = TempDir::new("calibrate-robot-urdf-solve");
    let (plan, report) = plan(&dir);
    let (errors, truth) = errors_on_identified(&report);
    let rows = dir.join("rows.csv").display().to_string();
    let robot = ur5();
    let sim = json(&[
        "calibrate-robot",
        "simulate",
        "--robot",
        &robot,
        "--plan",
        &plan,
        "--errors",
        &errors,
        "--fix-unidentifiable",
        "--seed",
        "7",
        "--out",
        &rows,
        "--json",
    ]);
    assert_recovered(&sim["result"], &truth);
    let true_values = sim["true_values"].as_array().unwrap();
    assert_eq!(true_values.len(), 42);
    // solve fits the model the simulation perturbed (origin, the default for a URDF).
    let solved = json(&[
        "calibrate-robot",
        "solve",
        "--robot",
        &robot,
        "--input",
        &rows,
        "--fix-unidentifiable",
        "--json",
    ]);
    assert_eq!(solved["rows"], 30);
    assert_recovered(&solved, &truth);
    // The same rows (written with 17 digits): the same fit as simulate's.
    for (a, b) in solved["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .zip(sim["result"]["parameters"].as_array().unwrap())
    {
        let (x, y) = (
            a["estimate"].as_f64().unwrap(),
            b["estimate"].as_f64().unwrap(),
        );
        assert!((x - y).abs() <= 1e-12, "{}: {x:e} vs {y:e}", a["name"]);
    }
    // The text output prints each estimate with its sd.
    let out = ultrapose(&[
        "calibrate-robot",
        "solve",
        "--robot",
        &robot,
        "--input",
        &rows,
        "--model",
        "origin",
        "--fix-unidentifiable",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("joints[1].x"), "{text}");
    assert!(text.contains("sd"), "{text}");
}

#[test]
fn the_origin_parameter_set_is_for_urdf_robots_and_a_urdf_plan_needs_its_robot() {
    let dir = TempDir::new("calibrate-robot-urdf-errors");
    let rows = dir.join("rows.csv");
    std::fs::write(
        &rows,
        "q1_rad,q2_rad,q3_rad,x_m,y_m,z_m,sigma_m\n0,0,0,0.5,0.1,0.2,1e-5\n",
    )
    .unwrap();
    let out = ultrapose(&[
        "calibrate-robot",
        "solve",
        "--input",
        rows.to_str().unwrap(),
        "--model",
        "origin",
    ]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("applies to a URDF robot only"), "{e}");
    // A URDF plan read as the PUMA 600's: refused at its robot line, naming the robot.
    let (plan, _) = plan(&dir);
    let out = ultrapose(&["calibrate-robot", "simulate", "--plan", &plan]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("robot"), "{e}");
    assert!(e.contains("ur5.urdf"), "{e}");
    assert!(e.contains("not the PUMA 600"), "{e}");
    // An unknown parameter name is refused with the closest one.
    let out = ultrapose(&[
        "calibrate-robot",
        "simulate",
        "--robot",
        &ur5(),
        "--plan",
        &plan,
        "--errors",
        "joints[1].z=0.1,joint[2].x=0.1",
    ]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("no error parameter \"joint[2].x\""), "{e}");
    assert!(e.contains("did you mean \"joints[2].x\""), "{e}");
}

/// `simulate --record` writes a run of the URDF robot (a joint log of its six joints) that
/// `rows --robot` turns into rows whose fit recovers the simulated errors.
#[test]
fn a_recorded_urdf_run_gives_rows_that_recover_the_errors() {
    let dir = TempDir::new("calibrate-robot-urdf-record");
    let (plan, report) = plan(&dir);
    let (errors, truth) = errors_on_identified(&report);
    let rec = dir.join("rec");
    let robot = ur5();
    let out = ultrapose(&[
        "calibrate-robot",
        "simulate",
        "--robot",
        &robot,
        "--plan",
        &plan,
        "--errors",
        &errors,
        "--fix-unidentifiable",
        "--seed",
        "3",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let joints = std::fs::read_to_string(rec.join("joints.csv")).unwrap();
    assert!(
        joints.starts_with("time_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n"),
        "{}",
        &joints[..200.min(joints.len())]
    );
    let readme = std::fs::read_to_string(rec.join("README.md")).unwrap();
    assert!(
        readme.contains(&format!("rows --robot {robot} ")),
        "{readme}"
    );
    let plan_text = std::fs::read_to_string(rec.join("plan.toml")).unwrap();
    assert!(
        plan_text.contains(&format!("robot = {robot:?}")),
        "{plan_text}"
    );
    let rows = dir.join("rows.csv");
    let r = |name: &str| rec.join(name).display().to_string();
    let summary = json(&[
        "calibrate-robot",
        "rows",
        "--robot",
        &robot,
        "--mics",
        &r("mics.toml"),
        "--reference",
        &r("ref.toml"),
        "--input",
        &r("run.csv"),
        "--joints",
        &r("joints.csv"),
        "--plan",
        &r("plan.toml"),
        "--out",
        rows.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(summary["rows"], 30);
    let stills = summary["stand_stills"].as_array().unwrap();
    assert!(
        stills
            .iter()
            .all(|s| s["q_rad"].as_array().unwrap().len() == 6)
    );
    // Each stand-still matched to its pose of the plan, in order.
    for (k, s) in stills.iter().enumerate() {
        assert_eq!(s["plan_pose"], k, "{s}");
    }
    let solved = json(&[
        "calibrate-robot",
        "solve",
        "--robot",
        &robot,
        "--input",
        rows.to_str().unwrap(),
        "--fix-unidentifiable",
        "--json",
    ]);
    assert_recovered(&solved, &truth);
    // The PUMA 600's joint log reader refuses the six-joint log, naming both counts.
    let out = ultrapose(&[
        "calibrate-robot",
        "rows",
        "--mics",
        &r("mics.toml"),
        "--reference",
        &r("ref.toml"),
        "--input",
        &r("run.csv"),
        "--joints",
        &r("joints.csv"),
        "--out",
        dir.join("rows2.csv").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("6 joint columns but the robot has 3"), "{e}");
}
