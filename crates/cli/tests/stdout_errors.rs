//! Every command that prints text ends with status 1 and says so when standard output cannot
//! be written (`> /dev/full`), and ends quietly when its reader closes the pipe (`| head`):
//! never a panic (status 101, "failed printing to stdout").

mod common;

use std::process::{Command, Stdio};

use common::{args_of, fixtures};

/// Every text-output command form, with `{docs}` and `{scenarios}` standing for the
/// repository's directories.
const FORMS: &[&str] = &[
    "--help",
    "--version",
    "design --help",
    "design",
    "design --json",
    "place-mics --count 4",
    "place-mics --count 4 --json",
    "kinematics fk --q 0.1,-0.4,0.2",
    "kinematics fk --q 0.1,-0.4,0.2 --json",
    "kinematics ik --position 0.5,0.149,0",
    "kinematics ik --position 0.5,0.149,0 --json",
    "kinematics jacobian --q 0.1,-0.4,0.2",
    "kinematics jacobian --q 0.1,-0.4,0.2 --json",
    "covariance-analysis --trajectory tc1",
    "covariance-analysis --trajectory tc1 --json",
    "noise covariance --ray-a 0.5,0.2,0,1.5,0.1,0 --ray-b 0.5,0.2,0,0.5,1.1,0",
    "noise covariance --ray-a 0.5,0.2,0,1.5,0.1,0 --ray-b 0.5,0.2,0,0.5,1.1,0 --json",
    "noise compensation --mics {docs}/user-mics.toml --sender 0.6,0.3,0.1 --reference 0.5,0.2,0.0",
    "noise fit --tof {docs}/noise-recording.csv --geometry {docs}/noise-geometry.toml",
    "noise fit --tof {docs}/noise-recording.csv --geometry {docs}/noise-geometry.toml --json",
    "simulate --list",
    "simulate {docs}/user-installation.toml",
    "simulate {docs}/user-installation.toml --json",
    "simulate {docs}/user-installation.toml --record rec-new",
    "montecarlo {scenarios}/tc1-kp1.toml --runs 2",
    "montecarlo {scenarios}/tc1-kp1.toml --runs 2 --json",
    "montecarlo merge s1.json s2.json",
    "montecarlo merge s1.json s2.json --json",
    "calibrate-robot plan",
    "calibrate-robot plan --design",
    "calibrate-robot simulate --plan plan.toml --errors kp1 --seed 2",
    "calibrate-robot simulate --plan plan.toml --errors kp1 --seed 2 --json",
    "calibrate-robot solve --data rows.csv",
    "calibrate-robot solve --data rows.csv --json",
    "calibrate-robot rows --mics robot-rec/mics.toml --reference robot-rec/ref.toml \
     --input robot-rec/run.csv --joints robot-rec/joints.csv --plan plan.toml --out rows-new.csv",
    "calibrate-mics --data {docs}/cal.csv --tof-std-s 2e-8 --readings-per-average 6000",
    "locate --mics {docs}/user-mics.toml --tof {docs}/tof.csv",
    "track --mics rec/mics.toml --reference rec/ref.toml --input rec/measurements.csv \
     --sample-period-s 0.02",
];

#[cfg(target_os = "linux")]
#[test]
fn a_full_standard_output_is_an_error_of_every_command() {
    let d = fixtures("stdout-full");
    let mut wrong = Vec::new();
    for form in FORMS {
        let args = args_of(form);
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
            .current_dir(&d)
            .args(&args)
            .stdout(full)
            .output()
            .expect("run ultrapose");
        let stderr = String::from_utf8_lossy(&out.stderr);
        if out.status.code() != Some(1)
            || !stderr.contains("error: writing to standard output")
            || !stderr.contains("No space left on device")
            || stderr.contains("panicked")
        {
            wrong.push(format!("{form}: {:?}: {stderr}", out.status.code()));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_closed_pipe_ends_every_command_quietly() {
    let d = fixtures("stdout-pipe");
    let mut wrong = Vec::new();
    for form in FORMS {
        let args = args_of(form);
        let mut child = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
            .current_dir(&d)
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("run ultrapose");
        // The reader goes away before reading anything (`| head -0`).
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        // 141 = 128 + SIGPIPE, as a shell reports for a C tool; 0 when the command finished
        // before it found the pipe closed.
        let quiet = matches!(out.status.code(), Some(0 | 141))
            && !stderr.contains("panicked")
            && !stderr.contains("error:");
        if !quiet {
            wrong.push(format!("{form}: {:?}: {stderr}", out.status.code()));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    std::fs::remove_dir_all(&d).unwrap();
}
