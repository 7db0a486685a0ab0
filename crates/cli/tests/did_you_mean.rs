//! A misspelt name (a preset, a kinematic-error set, a robot, a sender, a TOML field or
//! value) is answered with the closest known one.

mod common;

use common::{repo, temp_dir, ultrapose};

fn error_of(args: &[&str]) -> String {
    let o = ultrapose(args);
    assert!(!o.status.success(), "{args:?} succeeded");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn misspelt_presets_and_names_get_a_suggestion() {
    let e = error_of(&["simulate", "--preset", "tc1-kp3"]);
    assert!(e.contains("did you mean \"tc1-kp1\"?"), "{e}");
    let e = error_of(&["simulate", "--preset", "ekf-tc1-kp1-nc"]);
    assert!(e.contains("did you mean \"ekf-tc1-kp1-nc1\"?"), "{e}");
    let e = error_of(&["montecarlo", "--preset", "ts1-compensatd", "--runs", "2"]);
    assert!(e.contains("did you mean \"ts1-compensated\"?"), "{e}");
    let e = error_of(&["kinematics", "fk", "--robot", "puma60", "--q", "0,0,0"]);
    assert!(e.contains("did you mean \"puma600\"?"), "{e}");
    let e = error_of(&["kinematics", "fk", "--errors", "kpl", "--q", "0,0,0"]);
    assert!(e.contains("did you mean \"kp1\"?"), "{e}");
    // Nothing close: no guess.
    let e = error_of(&["simulate", "--preset", "banana"]);
    assert!(!e.contains("did you mean"), "{e}");
}

#[test]
fn a_misspelt_scenario_field_or_value_gets_a_suggestion() {
    let d = temp_dir("did-you-mean");
    let text = std::fs::read_to_string(repo().join("docs/examples/user-installation.toml"))
        .unwrap()
        .replace("duration_s = 30.0", "duraton_s = 30.0");
    let path = d.join("s.toml");
    std::fs::write(&path, &text).unwrap();
    let e = error_of(&["simulate", path.to_str().unwrap()]);
    assert!(
        e.contains("s.toml:11:1: duraton_s: unknown field `duraton_s`"),
        "{e}"
    );
    assert!(e.contains("did you mean \"duration_s\"?"), "{e}");
    let text = std::fs::read_to_string(repo().join("docs/examples/user-installation.toml"))
        .unwrap()
        .replace(
            "scheme = \"resolved-position\"",
            "scheme = \"resolved-positon\"",
        );
    std::fs::write(&path, &text).unwrap();
    let e = error_of(&["simulate", path.to_str().unwrap()]);
    assert!(e.contains("did you mean \"resolved-position\"?"), "{e}");
    // The readers' own form (`unknown configuration "..."; accepted: ...`) too.
    let text = std::fs::read_to_string(repo().join("docs/examples/user-installation.toml"))
        .unwrap()
        .replace(
            "configuration = \"left-up\"",
            "configuration = \"left-upp\"",
        );
    std::fs::write(&path, &text).unwrap();
    let e = error_of(&["simulate", path.to_str().unwrap()]);
    assert!(e.contains("did you mean \"left-up\"?"), "{e}");
    let robot = std::fs::read_to_string(repo().join("docs/examples/robot-dh-4link.toml"))
        .unwrap()
        .replace("kind = \"dh\"", "kind = \"dhh\"");
    let path = d.join("r.toml");
    std::fs::write(&path, &robot).unwrap();
    let e = error_of(&[
        "kinematics",
        "fk",
        "--robot",
        path.to_str().unwrap(),
        "--q",
        "0,0,0,0",
    ]);
    assert!(e.contains("did you mean \"dh\"?"), "{e}");
}
