//! Warnings that repeat for every row of an input are shown at most ten times, then counted
//! (one shared implementation in the command line); a command that produced nothing because
//! every input was refused fails with the reason.

mod common;

use common::{repo, temp_dir};
use std::path::Path;
use std::process::{Command, Output};

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run ultrapose")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A simulated recording of the example installation in `dir/rec`.
fn recording(dir: &Path) {
    let scenario = repo().join("docs/examples/user-installation.toml");
    let o = run(
        dir,
        &["simulate", scenario.to_str().unwrap(), "--record", "rec"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_joints_file_that_never_matches_warns_ten_times_then_counts() {
    let d = temp_dir("caps-joints");
    recording(&d);
    // q1 off by 0.3 rad in every row: every tracked sample is centimetres from its nominal
    // position.
    let joints = std::fs::read_to_string(d.join("rec/joints.csv")).unwrap();
    let mut shifted = String::new();
    for (i, line) in joints.lines().enumerate() {
        if i == 0 {
            shifted += line;
        } else {
            let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
            let q1: f64 = cells[1].parse().unwrap();
            cells[1] = format!("{}", q1 + 0.3);
            shifted += &cells.join(",");
        }
        shifted.push('\n');
    }
    std::fs::write(d.join("shifted.csv"), shifted).unwrap();
    let o = run(
        &d,
        &[
            "track",
            "--mics",
            "rec/mics.toml",
            "--reference",
            "rec/ref.toml",
            "--input",
            "rec/measurements.csv",
            "--joints",
            "shifted.csv",
        ],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let shown = err
        .lines()
        .filter(|l| l.contains("from the nominal position of --joints shifted.csv"))
        .count();
    assert_eq!(shown, 10, "{err}");
    let summary: serde_json::Value = err
        .lines()
        .find_map(|l| l.strip_prefix("{\"summary\":").map(|_| l))
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["summary"].clone())
        .expect("a summary");
    let flagged = summary["joints_inconsistent"].as_u64().unwrap();
    assert!(flagged > 1000, "{flagged}");
    let count_line = format!(
        "rec/measurements.csv: {} more samples far from the nominal position of --joints not \
         shown (the first 10 are above)",
        flagged - 10
    );
    assert!(err.contains(&count_line), "{err}");
    // Bounded: some lines of warnings, not one per sample.
    assert!(err.lines().count() < 40, "{err}");
}

#[test]
fn track_of_a_file_whose_every_record_is_skipped_fails_with_the_reason() {
    let d = temp_dir("caps-skip");
    recording(&d);
    let mut text = String::from("# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n");
    for i in 0..120 {
        text += &format!("{}.0,S,x,0.004,0.004,0.004\n", i);
    }
    std::fs::write(d.join("bad.csv"), text).unwrap();
    let o = run(
        &d,
        &[
            "track",
            "--mics",
            "rec/mics.toml",
            "--input",
            "bad.csv",
            "--skip-invalid",
            "--out",
            "t.jsonl",
        ],
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(
            "error: no sample was tracked: all 120 records of bad.csv were refused by \
             --skip-invalid (the last: bad.csv:122: not_a_number"
        ),
        "{err}"
    );
    assert!(err.lines().count() < 20, "{err}");
    // No empty output left behind.
    assert!(!d.join("t.jsonl").exists());
}

#[test]
fn track_and_locate_of_a_header_only_file_fail() {
    let d = temp_dir("caps-empty");
    recording(&d);
    std::fs::write(
        d.join("hdr.csv"),
        "# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n",
    )
    .unwrap();
    let o = run(
        &d,
        &["track", "--mics", "rec/mics.toml", "--input", "hdr.csv"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("error: no sample was tracked: hdr.csv has no records"),
        "{}",
        stderr(&o)
    );
    std::fs::write(d.join("tof.csv"), "time_s,M1,M2,M3,M4\n").unwrap();
    let o = run(
        &d,
        &[
            "locate",
            "--mics",
            "rec/mics.toml",
            "--tof",
            "tof.csv",
            "--out",
            "p.csv",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("error: tof.csv: no fix: the file has no data rows"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("p.csv").exists());
}

#[test]
fn locate_where_no_row_fixes_shows_ten_then_counts_and_fails() {
    let d = temp_dir("caps-locate");
    recording(&d);
    // Every row without readings: no fix anywhere.
    let mut text = String::from("time_s,M1,M2,M3,M4\n");
    for i in 0..200 {
        text += &format!("{i},,,,\n");
    }
    std::fs::write(d.join("tof.csv"), text).unwrap();
    let o = run(
        &d,
        &["locate", "--mics", "rec/mics.toml", "--tof", "tof.csv"],
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.matches(": no fix: ").count(), 10, "{err}");
    assert!(
        err.contains("tof.csv: 190 more rows without a fix not shown (the first 10 are above)"),
        "{err}"
    );
    assert!(err.contains("none of the 200 rows could be fixed"), "{err}");
    assert!(err.lines().count() < 20, "{err}");
}
