//! A scenario's `[robot] file` may name a URDF: read and checked like any robot file, and
//! refused where it is written because the closed-loop simulation is the PUMA 600's 3-joint
//! positioning model; the message says which parts of ultrapose take it.

use std::path::Path;

use ultrapose_sim::scenario::Scenario;

const SCENARIO: &str = "duration_s = 1\n[robot]\nfile = \"arm.urdf\"\n[trajectory]\nkind = \"hold\"\nposition_m = [0.5, 0.149, 0.0]\n";

fn example(name: &str) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/examples");
    std::fs::read_to_string(root.join(name)).unwrap()
}

fn error_with(urdf: String) -> String {
    Scenario::from_toml_str(SCENARIO, "r.toml", &move |f| {
        if f == "arm.urdf" {
            Ok(urdf.clone())
        } else {
            Err("no such file".into())
        }
    })
    .unwrap_err()
    .to_string()
}

#[test]
fn a_urdf_robot_is_refused_at_its_key_with_what_takes_it() {
    // Even the PUMA 600 written as a URDF: the simulation needs the closed-form arm (its
    // configurations, joint loop, U1 and rigid-body plant), not a chain.
    for file in ["puma600.urdf", "ur5.urdf"] {
        let e = error_with(example(file));
        assert!(e.contains("r.toml:3:8: robot.file: "), "{file}: {e}");
        assert!(
            e.contains("models the PUMA 600 positioning arm only")
                && e.contains("a tracking run's joints log")
                && e.contains("the robot calibration's solve"),
            "{file}: {e}"
        );
    }
}

#[test]
fn a_malformed_urdf_is_located_in_both_files() {
    let broken = example("ur5.urdf").replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 q\"/>", 1);
    let e = error_with(broken);
    assert!(e.contains("r.toml:3:8: robot.file: arm.urdf:"), "{e}");
}
