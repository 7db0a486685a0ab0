//! Test-only helpers for the peer cross-checks (`tests/peers_*.rs` of lti, estimation,
//! acoustics, kinematics and turbulence): reading the committed JSON cases that
//! `tools/peers/generate.py` makes (pinned versions in `tools/peers/requirements.txt`;
//! `.ci/peers` regenerates them and fails if they changed) and decoding their numbers,
//! vectors and matrices. A dev-dependency only (`publish = false`): a malformed file is a
//! broken test fixture, so every helper panics with the offending value or path.
//!
//! ```no_run
//! let doc = ultrapose_peers_data::load!("locate.json"); // <crate>/tests/peers/locate.json
//! for c in ultrapose_peers_data::cases(&doc, &["normal_noise"]) {
//!     let sigma = ultrapose_peers_data::num(&c["sigma_s"]);
//!     let mic = ultrapose_peers_data::point(&c["microphones_m"][0]);
//!     # let _ = (sigma, mic);
//! }
//! ```

#![warn(missing_docs)]

use nalgebra::{DMatrix, Matrix3, Point3, Vector3};
use serde_json::Value;

/// Reads `tests/peers/<name>` of the crate whose tests call it (its `CARGO_MANIFEST_DIR` at
/// compile time) as JSON. Panics naming the path if the file is missing or not JSON.
#[macro_export]
macro_rules! load {
    ($name:expr) => {
        $crate::load_from(env!("CARGO_MANIFEST_DIR"), $name)
    };
}

/// Reads `<manifest_dir>/tests/peers/<name>` as JSON ([`load!`] passes the calling crate's
/// directory). Panics naming the path if the file is missing or not JSON.
pub fn load_from(manifest_dir: &str, name: &str) -> Value {
    let path = format!("{manifest_dir}/tests/peers/{name}");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The cases of `doc` (its `"cases"` array) whose `"group"` is one of `groups`. Panics if
/// there is none: a check over no case would pass without checking anything.
pub fn cases<'a>(doc: &'a Value, groups: &[&str]) -> Vec<&'a Value> {
    let all = doc["cases"].as_array().expect("cases");
    let out: Vec<&Value> = all
        .iter()
        .filter(|c| groups.contains(&c["group"].as_str().unwrap()))
        .collect();
    assert!(!out.is_empty(), "no case in groups {groups:?}");
    out
}

/// The `"name"` of a case.
pub fn name(c: &Value) -> &str {
    c["name"].as_str().unwrap()
}

/// A number. Panics on anything else.
pub fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// An array of numbers.
pub fn nums(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(num).collect()
}

/// A point from `[x, y, z]` (m where the file says so).
pub fn point(v: &Value) -> Point3<f64> {
    let p = nums(v);
    Point3::new(p[0], p[1], p[2])
}

/// A 3-vector from `[x, y, z]`.
pub fn vec3(v: &Value) -> Vector3<f64> {
    point(v).coords
}

/// A 3x3 matrix from three rows.
pub fn mat3(v: &Value) -> Matrix3<f64> {
    let r: Vec<Vector3<f64>> = v.as_array().expect("rows").iter().map(vec3).collect();
    Matrix3::from_fn(|i, j| r[i][j])
}

/// A matrix from an array of rows (an empty array is 0x0).
pub fn mat(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().expect("rows").iter().map(nums).collect();
    let (n, m) = (rows.len(), rows.first().map_or(0, Vec::len));
    DMatrix::from_fn(n, m, |i, j| rows[i][j])
}
