//! Helpers shared by the end-to-end tests of the `ultrapose` binary.
// Each test file uses a subset of these.
#![allow(dead_code)]

pub mod recording;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the binary with `args` and returns its output.
pub fn ultrapose(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .args(args)
        .output()
        .expect("run ultrapose")
}

/// Runs the binary with `args` and the environment variables `env` added.
pub fn ultrapose_with_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ultrapose"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("run ultrapose")
}

/// Runs the binary, asserts success and returns (stdout, stderr).
pub fn run(args: &[&str]) -> (String, String) {
    run_with_env(args, &[])
}

/// [`run`] with the environment variables `env` added.
pub fn run_with_env(args: &[&str], env: &[(&str, &str)]) -> (String, String) {
    let out = ultrapose_with_env(args, env);
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "{args:?}: {e}");
    (o, e)
}

/// The files of a directory (names and bytes), sorted by name.
pub fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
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

/// The prefix of every directory these tests create in the system's temporary directory:
/// `ultrapose-cli-{tag}-{pid}`.
const TEMP_PREFIX: &str = "ultrapose-cli-";

/// The directories [`temp_dir`] made, removed when the test process exits.
static AT_EXIT: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

#[allow(unsafe_code)] // C's atexit, the one way to run code at the harness's exit
unsafe extern "C" {
    /// C's `atexit`: runs `f` when the process exits (the test harness returns from `main`,
    /// or calls `exit` after failed tests).
    fn atexit(f: extern "C" fn()) -> std::os::raw::c_int;
}

extern "C" fn remove_at_exit() {
    // No unwinding out of an `extern "C"` function: a poisoned lock still holds the list.
    let dirs = std::mem::take(&mut *AT_EXIT.lock().unwrap_or_else(|e| e.into_inner()));
    for d in dirs {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Once per test process: registers the removal at exit, and removes the directories of
/// earlier test processes that are no longer running (killed, or aborted before their exit
/// handlers ran), so that directories do not pile up in the temporary directory.
fn first_use() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: `remove_at_exit` is a plain function that does not unwind.
        #[allow(unsafe_code)]
        unsafe {
            atexit(remove_at_exit);
        }
        remove_stale_dirs();
    });
}

/// Removes `ultrapose-cli-*-{pid}` directories of processes that no longer exist (Linux: no
/// `/proc/{pid}`; elsewhere nothing is removed).
fn remove_stale_dirs() {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(rest) = name.strip_prefix(TEMP_PREFIX) else {
            continue;
        };
        let Some(pid) = rest.rsplit('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        let ours = pid == std::process::id();
        if !ours
            && !Path::new(&format!("/proc/{pid}")).exists()
            && e.file_type().is_ok_and(|t| t.is_dir())
        {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// The path of the directory of `tag` for this process (`tag` keeps parallel tests apart).
fn temp_path(tag: &str) -> PathBuf {
    first_use();
    std::env::temp_dir().join(format!("{TEMP_PREFIX}{tag}-{}", std::process::id()))
}

/// A fresh directory for one test (`tag` keeps parallel tests apart), removed when the test
/// process exits. Prefer [`TempDir`], which removes it when the test ends.
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = temp_path(tag);
    std::fs::create_dir_all(&dir).unwrap();
    AT_EXIT
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(dir.clone());
    dir
}

/// An empty directory for one test, removed with its content when the guard is dropped (at
/// the end of the test, also when it fails: the panic unwinds through the drop). It derefs
/// to its [`Path`]. Keep the guard in a variable for as long as the directory is used
/// (`TempDir::new("x").join("f")` would remove it at once).
#[derive(Debug)]
pub struct TempDir {
    path: PathBuf,
}

impl TempDir {
    /// `ultrapose-cli-{tag}-{pid}` in the system's temporary directory, emptied first
    /// (`tag` keeps parallel tests apart).
    pub fn new(tag: &str) -> Self {
        let path = temp_path(tag);
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).unwrap();
        Self { path }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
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

/// The flags of `track`'s output lines that say the tracker distrusts the line's estimate
/// (the others: `reacquired`, `reinitialized`, `carrier_slip`, `mirror_ambiguous` and
/// `reference_stale` report events; a test that takes the mirror flag as distrust says so).
pub const DISTRUST_FLAGS: [&str; 9] = [
    "joints_inconsistent",
    "inconsistent_start",
    "unverified",
    "inconsistent_readings",
    "degraded_observability",
    "atmosphere_changed",
    "atmosphere_uncertain",
    "all_readings_rejected",
    "model_mismatch",
];

/// The NEES of `e` (m) under the upper triangle `c` (xx, xy, xz, yy, yz, zz, m^2) of a
/// covariance, as `track` writes `covariance_m2` (infinite for a singular one).
pub fn nees_upper(e: [f64; 3], c: &[f64]) -> f64 {
    let m = nalgebra::Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]);
    let e = nalgebra::Vector3::from(e);
    m.try_inverse()
        .map_or(f64::INFINITY, |mi| (e.transpose() * mi * e)[(0, 0)])
}

/// Whether a `track` output line carries one of [`DISTRUST_FLAGS`].
pub fn distrusted(line: &serde_json::Value) -> bool {
    line["flags"]
        .as_array()
        .is_some_and(|f| f.iter().any(|f| DISTRUST_FLAGS.iter().any(|d| f == d)))
}

/// The NEES of each `track` output line with a position and a covariance (not
/// initializing) against `truth(time_s)` (m): (time s, error m, NEES, distrusted).
pub fn line_nees(
    lines: &[serde_json::Value],
    truth: impl Fn(f64) -> [f64; 3],
) -> Vec<(f64, f64, f64, bool)> {
    lines
        .iter()
        .filter(|l| l["status"] != "initializing")
        .filter_map(|l| {
            let t = l["time_s"].as_f64()?;
            let p = l.get("position_m")?.as_array()?;
            let c = floats(l.get("covariance_m2")?);
            let y = truth(t);
            let e = [0, 1, 2].map(|a| p[a].as_f64().unwrap() - y[a]);
            let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            Some((t, norm, nees_upper(e, &c), distrusted(l)))
        })
        .collect()
}
