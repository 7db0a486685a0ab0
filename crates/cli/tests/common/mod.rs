//! Helpers shared by the end-to-end tests of the `ultrapose` binary.
// Each test file uses a subset of these.
#![allow(dead_code)]

use std::path::PathBuf;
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
