//! `calibrate-robot simulate|rows --mcap FILE` through the binary: the log is a complete MCAP
//! file (its magic at both ends, no temporary left), the command's own output is the same
//! with and without it, and a `--mcap` that is one of the command's files is refused before
//! anything is written. The log's content is checked by `python/tests/test_mcap.py` with the
//! PyPI `mcap` reader.

mod common;
use std::path::Path;
use std::process::{Command, Output};

/// The MCAP magic that opens and closes a file.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn in_dir(d: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .current_dir(d)
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn names(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn calibrate_robot_simulate_mcap_is_a_complete_file_and_leaves_the_report_unchanged() {
    let d = common::TempDir::new("cal-mcap-sim");
    let o = in_dir(
        &d,
        &[
            "calibrate-robot",
            "plan",
            "--poses",
            "6",
            "--dwell",
            "10",
            "--out",
            "plan.toml",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let run = |extra: &[&str]| {
        let mut args = vec![
            "calibrate-robot",
            "simulate",
            "--plan",
            "plan.toml",
            "--errors",
            "kp1",
            "--seed",
            "5",
            "--json",
        ];
        args.extend_from_slice(extra);
        let o = in_dir(&d, &args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        o
    };
    let plain = run(&[]);
    let logged = run(&["--mcap", "cal.mcap"]);
    assert_eq!(plain.stdout, logged.stdout);
    assert!(stderr(&logged).contains("cal.mcap"), "{}", stderr(&logged));
    let bytes = std::fs::read(d.join("cal.mcap")).unwrap();
    assert!(bytes.len() > 2 * MAGIC.len());
    assert_eq!(&bytes[..MAGIC.len()], MAGIC);
    assert_eq!(&bytes[bytes.len() - MAGIC.len()..], MAGIC);
    assert_eq!(names(&d), ["cal.mcap", "plan.toml"]);

    // A --mcap that is the plan or the rows is refused, and they are left as they were.
    let plan = std::fs::read(d.join("plan.toml")).unwrap();
    std::fs::write(d.join("rows.csv"), "old rows\n").unwrap();
    for (mcap, flag) in [("plan.toml", "--plan"), ("rows.csv", "--out")] {
        let o = in_dir(
            &d,
            &[
                "calibrate-robot",
                "simulate",
                "--plan",
                "plan.toml",
                "--out",
                "rows.csv",
                "--mcap",
                mcap,
            ],
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains("--mcap ") && e.contains(&format!("{flag} ")) && e.contains("same file"),
            "{e}"
        );
    }
    assert_eq!(std::fs::read(d.join("plan.toml")).unwrap(), plan);
    assert_eq!(std::fs::read(d.join("rows.csv")).unwrap(), b"old rows\n");
    assert_eq!(names(&d), ["cal.mcap", "plan.toml", "rows.csv"]);
}

#[test]
fn calibrate_robot_rows_mcap_refuses_an_input_before_reading_it() {
    let d = common::TempDir::new("cal-mcap-rows");
    for f in ["mics.toml", "run.csv", "joints.csv"] {
        std::fs::write(d.join(f), "unchanged\n").unwrap();
    }
    for (mcap, flag) in [
        ("joints.csv", "--joints"),
        ("run.csv", "--input"),
        ("mics.toml", "--mics"),
    ] {
        let o = in_dir(
            &d,
            &[
                "calibrate-robot",
                "rows",
                "--mics",
                "mics.toml",
                "--input",
                "run.csv",
                "--joints",
                "joints.csv",
                "--out",
                "rows.csv",
                "--mcap",
                mcap,
            ],
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains("--mcap ") && e.contains(&format!("{flag} ")) && e.contains("same file"),
            "{e}"
        );
    }
    for f in ["mics.toml", "run.csv", "joints.csv"] {
        assert_eq!(std::fs::read(d.join(f)).unwrap(), b"unchanged\n", "{f}");
    }
    assert_eq!(names(&d), ["joints.csv", "mics.toml", "run.csv"]);
}
