//! A directory output (`simulate --out DIR`, `simulate --record DIR`, `calibrate-robot
//! simulate --record DIR`) holds the files of one run: a run that fails leaves the old set
//! intact and no temporary directory; a run that succeeds replaces the whole set.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{args_of, run_in};

/// Every file of `dir` with its contents.
fn contents(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

/// Names in `dir` that look like temporary sets or files (`.NAME.tmp-PID`, `.NAME.old-PID`).
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-") || n.contains(".old-"))
        .collect()
}

fn check_one_set(form: &str, sub: &str, tag: &str) {
    let d = common::temp_dir(tag);
    let first = run_in(&d, &args_of(&format!("{form} --seed 1")));
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let target = d.join(sub);
    // A file of someone else in the directory: the second run fails after writing its whole
    // set, which must then go, leaving the first run's set untouched.
    std::fs::write(target.join("notes.txt"), "mine").unwrap();
    let old = contents(&target);
    let failed = run_in(&d, &args_of(&format!("{form} --seed 2")));
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert_eq!(failed.status.code(), Some(1), "{form}: {stderr}");
    assert!(
        stderr.contains("holds notes.txt, which this command does not write"),
        "{form}: {stderr}"
    );
    assert_eq!(contents(&target), old, "{form}: the old set changed");
    assert!(temporaries(&d).is_empty(), "{form}: {:?}", temporaries(&d));
    // Without it, the second run replaces the whole set.
    std::fs::remove_file(target.join("notes.txt")).unwrap();
    let second = run_in(&d, &args_of(&format!("{form} --seed 2")));
    assert!(
        second.status.success(),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    let new = contents(&target);
    let changed = new
        .iter()
        .filter(|(name, bytes)| old.get(*name) != Some(bytes))
        .count();
    assert!(changed > 0, "{form}: nothing changed");
    assert!(temporaries(&d).is_empty(), "{form}: {:?}", temporaries(&d));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_recording_is_of_one_run() {
    check_one_set(
        "simulate {docs}/user-installation.toml --record rec",
        "rec",
        "dir-record",
    );
}

#[test]
fn a_run_report_is_of_one_run() {
    check_one_set(
        "simulate {docs}/user-installation.toml --out report",
        "report",
        "dir-out",
    );
}

#[test]
fn a_calibration_recording_is_of_one_run() {
    let plans = common::temp_dir("dir-plan");
    let plan = run_in(
        &plans,
        &args_of("calibrate-robot plan --poses 6 --dwell 10 --out plan.toml"),
    );
    assert!(plan.status.success());
    check_one_set(
        &format!(
            "calibrate-robot simulate --plan {} --errors kp1 --record robot-rec",
            plans.join("plan.toml").display()
        ),
        "robot-rec",
        "dir-plan-run",
    );
    std::fs::remove_dir_all(&plans).unwrap();
}
