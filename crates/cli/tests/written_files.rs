//! A command that writes files says what it wrote: `wrote PATH (SIZE)` for a file,
//! `wrote DIR/ (N files, SIZE)` for a directory.

mod common;

use common::{repo, temp_dir};
use std::process::Command;

fn stderr_of(dir: &std::path::Path, args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{args:?}: {e}");
    e
}

fn size(bytes: u64) -> String {
    if bytes < 1000 {
        format!("{bytes} B")
    } else if bytes < 1_000_000 {
        format!("{} kB", bytes.div_ceil(1000))
    } else {
        format!("{:.1} MB", bytes as f64 / 1e6)
    }
}

#[test]
fn file_and_directory_outputs_are_reported_with_their_size() {
    let d = temp_dir("written-files");
    let docs = repo().join("docs/examples");
    let (mics, tof, cal) = (
        docs.join("user-mics.toml"),
        docs.join("tof.csv"),
        docs.join("cal.csv"),
    );
    let e = stderr_of(
        &d,
        &[
            "locate",
            "--mics",
            mics.to_str().unwrap(),
            "--input",
            tof.to_str().unwrap(),
            "--out",
            "p.csv",
        ],
    );
    let len = std::fs::metadata(d.join("p.csv")).unwrap().len();
    assert!(e.contains(&format!("wrote p.csv ({})", size(len))), "{e}");
    let e = stderr_of(
        &d,
        &[
            "calibrate-mics",
            "--input",
            cal.to_str().unwrap(),
            "--out",
            "m.toml",
        ],
    );
    let len = std::fs::metadata(d.join("m.toml")).unwrap().len();
    assert!(e.contains(&format!("wrote m.toml ({})", size(len))), "{e}");
    let scenario = docs.join("user-installation.toml");
    let e = stderr_of(
        &d,
        &["simulate", scenario.to_str().unwrap(), "--record", "rec"],
    );
    let files: Vec<u64> = std::fs::read_dir(d.join("rec"))
        .unwrap()
        .map(|f| f.unwrap().metadata().unwrap().len())
        .collect();
    let total: u64 = files.iter().sum();
    assert!(
        e.contains(&format!(
            "wrote rec/ ({} files, {})",
            files.len(),
            size(total)
        )),
        "{e}"
    );
}
