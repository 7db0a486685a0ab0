//! One form for every located error, TOML or CSV: `file:line:column: field: message
//! (accepted range)`.

mod common;

use common::{repo, temp_dir};
use std::process::Command;

fn error_in(dir: &std::path::Path, args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{args:?}");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn toml_and_csv_errors_are_located_alike() {
    let d = temp_dir("error-locations");
    let mics = std::fs::read_to_string(repo().join("docs/examples/user-mics.toml")).unwrap();
    std::fs::write(d.join("mics.toml"), &mics).unwrap();
    // A TOML value out of range: line 4, column 13 is the value of tof_std_s.
    let bad = mics.replacen("tof_std_s = 2.6466585774215026e-7", "tof_std_s = -1", 1);
    std::fs::write(d.join("bad.toml"), bad).unwrap();
    std::fs::write(
        d.join("tof.csv"),
        "time_s,M1,M2,M3,M4\n0,0.003,0.003,x,0.003\n",
    )
    .unwrap();
    let e = error_in(&d, &["locate", "--mics", "bad.toml", "--input", "tof.csv"]);
    assert!(e.starts_with("error: bad.toml:4:13: tof_std_s: "), "{e}");
    assert!(e.contains("accepted"), "{e}");
    // A CSV cell of a setup file: line 2, the cell of M3 starting at character 15.
    let e = error_in(&d, &["locate", "--mics", "mics.toml", "--input", "tof.csv"]);
    assert!(
        e.starts_with("error: tof.csv:2:15: M3: \"x\" is not a number; accepted: "),
        "{e}"
    );
    // A measurement file's cell, read by `track`.
    std::fs::write(
        d.join("run.csv"),
        "# ultrapose-measurements v1 tof_s\ntime_s,sender,M1,M2,M3,M4\n0,S,0.003,0.003,-1,0.003\n",
    )
    .unwrap();
    let e = error_in(&d, &["track", "--mics", "mics.toml", "--input", "run.csv"]);
    assert!(
        e.contains("run.csv:3:17: M3: -1 is outside the accepted range [0, 0.1) s"),
        "{e}"
    );
    // A header error of the whole line has no column: `file:line: message`.
    std::fs::write(d.join("empty.csv"), "").unwrap();
    let e = error_in(
        &d,
        &["track", "--mics", "mics.toml", "--input", "empty.csv"],
    );
    assert!(e.contains("empty.csv:1: "), "{e}");
}
