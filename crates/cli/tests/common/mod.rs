//! Helpers shared by the end-to-end tests of the `ultrapose` binary.
// Each test file uses a subset of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the binary with `args` and returns its output.
pub fn ultrapose(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .args(args)
        .output()
        .expect("run ultrapose")
}

/// Runs the binary, asserts success and parses stdout as JSON.
pub fn json(args: &[&str]) -> serde_json::Value {
    let out = ultrapose(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// A JSON array of numbers.
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// A fresh directory for one test (`tag` keeps parallel tests apart).
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ultrapose-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The repository's root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The arguments of `form`, split at spaces, with `{docs}` and `{scenarios}` standing for the
/// repository's `docs/examples` and `scenarios` directories.
pub fn args_of(form: &str) -> Vec<String> {
    let docs = repo().join("docs/examples").display().to_string();
    let scenarios = repo().join("scenarios").display().to_string();
    form.split_whitespace()
        .map(|a| {
            a.replace("{docs}", &docs)
                .replace("{scenarios}", &scenarios)
        })
        .collect()
}

/// Runs the binary in `dir` with `args`.
pub fn run_in(dir: &Path, args: &[String]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run ultrapose")
}

/// A fresh directory with the inputs of every command form: a simulated recording (`rec/`),
/// a calibration plan (`plan.toml`), its rows (`rows.csv`) and recording (`robot-rec/`), and
/// two Monte Carlo shards (`s1.json`, `s2.json`).
pub fn fixtures(tag: &str) -> PathBuf {
    let d = temp_dir(tag);
    for form in [
        "simulate {docs}/user-installation.toml --record rec",
        "calibrate-robot plan --poses 6 --dwell 10 --out plan.toml",
        "calibrate-robot simulate --plan plan.toml --errors kp1 --seed 2 --out rows.csv \
         --record robot-rec",
        "montecarlo {scenarios}/tc1-kp1.toml --runs 2 --shard 1/2 --out s1.json",
        "montecarlo {scenarios}/tc1-kp1.toml --runs 2 --shard 2/2 --out s2.json",
    ] {
        let out = run_in(&d, &args_of(form));
        assert!(
            out.status.success(),
            "{form}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    d
}
