//! The closed-loop simulation (thesis Ch. 3, Sec. 8.2): presets, scenarios from TOML, one
//! run, Monte Carlo sweeps over seeds.

use std::path::Path;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use ultrapose_sim::{
    AxisSummary, MonteCarloResult, RunOutput, Scenario, SensorRecording, Simulation, preset,
    preset_list, run_sweep,
};

use nalgebra::Point3;
use ultrapose_installation::simulated_recording::{
    RecordingFileOptions, microphone_names, recorded_readings, recording_files,
};
use ultrapose_kinematics::Puma600;
use ultrapose_sim::open_loop::{open_loop_preset, open_loop_preset_names, run_open_loop_recorded};

use crate::arrays::{array1, array2, json_to_py};
use crate::to_py_err;

/// Largest scenario file read, bytes.
const MAX_SCENARIO_BYTES: u64 = 1 << 20;

fn read_text(path: &Path) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if meta.len() > MAX_SCENARIO_BYTES {
        return Err(format!(
            "{}: {} bytes, more than the {MAX_SCENARIO_BYTES} accepted",
            path.display(),
            meta.len()
        ));
    }
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// A scenario given as a dict (the tables and keys of a scenario file, as `tomllib.loads`
/// returns them) as TOML text: through JSON (`json.dumps`) to a TOML document. A value TOML
/// cannot hold (None, a non-string key) is refused, naming it.
fn dict_to_toml(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<String> {
    let json: String = py
        .import("json")?
        .call_method1("dumps", (scenario,))
        .map_err(|e| to_py_err(format!("a scenario dict must hold TOML values: {e}")))?
        .extract()?;
    let value: serde_json::Value = serde_json::from_str(&json).map_err(to_py_err)?;
    toml::to_string(&value).map_err(|e| {
        to_py_err(format!(
            "a scenario dict must hold TOML values (tables, arrays, strings, numbers, booleans; no None): {e}"
        ))
    })
}

/// The scenario of exactly one of `preset`, `toml` (text, or a dict of its tables) and
/// `path` (a file; files it names are relative to its directory, as for `ultrapose
/// simulate`).
fn scenario(
    py: Python<'_>,
    preset_name: Option<&str>,
    toml: Option<&Bound<'_, PyAny>>,
    path: Option<&str>,
) -> PyResult<Scenario> {
    let text = match toml {
        None => None,
        Some(t) => match t.extract::<String>() {
            Ok(s) => Some((s, "<scenario>")),
            Err(_) if t.is_instance_of::<PyDict>() => {
                Some((dict_to_toml(py, t)?, "<scenario dict>"))
            }
            Err(_) => {
                return Err(to_py_err(
                    "toml= takes the scenario's TOML text (str) or its tables as a dict",
                ));
            }
        },
    };
    match (preset_name, text, path) {
        (Some(name), None, None) => preset(name).map_err(to_py_err),
        (None, Some((text, source)), None) => Scenario::from_toml_str(&text, source, &|f| {
            Err(format!(
                "a scenario given as text cannot refer to files ({f}); give path= instead"
            ))
        })
        .map_err(to_py_err),
        (None, None, Some(p)) => {
            let path = Path::new(p);
            let text = read_text(path).map_err(to_py_err)?;
            let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
            Scenario::from_toml_str(&text, p, &|name| read_text(&base.join(name)))
                .map_err(to_py_err)
        }
        _ => Err(to_py_err(
            "give exactly one of preset=, toml= (scenario text or dict) or path= (scenario file)",
        )),
    }
}

/// The presets: a list of `(name, description)`: the closed-loop scenarios, then the
/// open-loop `ekf-...` presets (the EKF outside the loop, Sec. 8.3.1, Table 8.4).
#[pyfunction]
fn presets() -> Vec<(String, String)> {
    let mut list: Vec<(String, String)> = preset_list()
        .into_iter()
        .map(|(n, d)| (n.to_string(), d))
        .collect();
    list.extend(open_loop_preset_names().into_iter().map(|n| {
        (
            n.to_string(),
            "EKF outside the loop on the desired circle (Sec. 8.3.1, Table 8.4)".to_string(),
        )
    }));
    list
}

fn series_dict<'py>(py: Python<'py>, out: &RunOutput) -> PyResult<Bound<'py, PyDict>> {
    let s = &out.series;
    let d = PyDict::new(py);
    let flat = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<f64>>();
    let n = s.time_s.len();
    d.set_item("time_s", array1(py, s.time_s.clone()))?;
    d.set_item("desired_m", array2(py, flat(&s.desired_m), n, 3)?)?;
    d.set_item("actual_m", array2(py, flat(&s.actual_m), n, 3)?)?;
    d.set_item("measured_m", array2(py, flat(&s.measured_m), n, 3)?)?;
    d.set_item("joints_rad", array2(py, flat(&s.joints_rad), n, 3)?)?;
    d.set_item("outer_output", array2(py, flat(&s.outer_output), n, 3)?)?;
    d.set_item(
        "acceleration_rad_s2",
        array2(py, flat(&s.acceleration_rad_s2), n, 3)?,
    )?;
    Ok(d)
}

/// The series of an open-loop run: the recorded samples of the moving sender.
fn open_loop_series<'py>(py: Python<'py>, rec: &SensorRecording) -> PyResult<Bound<'py, PyDict>> {
    let s = rec.samples();
    let n = s.len();
    let d = PyDict::new(py);
    let xyz = |p: &Point3<f64>| [p.x, p.y, p.z];
    d.set_item("time_s", array1(py, s.iter().map(|r| r.time_s).collect()))?;
    d.set_item(
        "emission_time_s",
        array1(py, s.iter().map(|r| r.emission_time_s).collect()),
    )?;
    d.set_item(
        "actual_m",
        array2(
            py,
            s.iter()
                .flat_map(|r| xyz(&r.true_position_at_sample_m))
                .collect(),
            n,
            3,
        )?,
    )?;
    d.set_item(
        "estimate_m",
        array2(
            py,
            s.iter()
                .flat_map(|r| r.estimate_m.map_or([f64::NAN; 3], |p| xyz(&p)))
                .collect(),
            n,
            3,
        )?,
    )?;
    d.set_item(
        "joints_rad",
        array2(
            py,
            s.iter()
                .flat_map(|r| [r.joints_rad.x, r.joints_rad.y, r.joints_rad.z])
                .collect(),
            n,
            3,
        )?,
    )?;
    Ok(d)
}

/// Who wrote the files of a recording returned by `simulate(record=True)`.
const WRITTEN_BY: &str = "`ultrapose.simulate(record=True)`";

/// The readings of a recorded run as `simulate --record` writes them (`measurements.csv`):
/// `time_s` `(n,)` (emission times, s), `sender` (list of str: `S` the moving sender,
/// `R1`, ... the references), `tof_s` `(n, m)` (s, NaN: no reading), `microphones` (names
/// `M1`, ...), `microphones_m` `(m, 3)` and `references_m` `(k, 3)` (m), `sample_period_s`
/// (s), and `files` (dict: file name to text, the files of `ultrapose simulate --record`
/// but its README; `joints.csv` with `joints`).
fn recording_dict<'py>(
    py: Python<'py>,
    rec: &SensorRecording,
    joints: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let m = rec.microphones_m().len();
    let (mut time_s, mut sender, mut tof_s) = (Vec::new(), Vec::new(), Vec::new());
    for r in recorded_readings(rec) {
        time_s.push(r.time_s);
        sender.push(r.sender.to_string());
        tof_s.extend(r.tof_s.iter().map(|v| v.unwrap_or(f64::NAN)));
    }
    let n = time_s.len();
    let flat = |ps: &[Point3<f64>]| ps.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let d = PyDict::new(py);
    d.set_item("time_s", array1(py, time_s))?;
    d.set_item("sender", sender)?;
    d.set_item("tof_s", array2(py, tof_s, n, m)?)?;
    d.set_item("microphones", microphone_names(rec))?;
    d.set_item(
        "microphones_m",
        array2(py, flat(rec.microphones_m()), m, 3)?,
    )?;
    let k = rec.references_m().len();
    d.set_item("references_m", array2(py, flat(rec.references_m()), k, 3)?)?;
    d.set_item("sample_period_s", rec.sample_period_s())?;
    let options = RecordingFileOptions {
        written_by: WRITTEN_BY,
        joints,
    };
    let files = PyDict::new(py);
    for (name, bytes) in recording_files(rec, &options).map_err(to_py_err)? {
        files.set_item(name, String::from_utf8_lossy(&bytes))?;
    }
    d.set_item("files", files)?;
    Ok(d)
}

/// `(summary, series)`, with `record` also the recording's dict.
fn returned<'py>(
    py: Python<'py>,
    summary: Bound<'py, PyAny>,
    series: Bound<'py, PyDict>,
    recording: Option<Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyTuple>> {
    match recording {
        Some(r) => PyTuple::new(py, [summary, series.into_any(), r.into_any()]),
        None => PyTuple::new(py, [summary, series.into_any()]),
    }
}

/// An open-loop `ekf-...` preset (the EKF outside the loop, Sec. 8.3.1, Table 8.4), as
/// `ultrapose simulate --preset ekf-... --json`.
fn simulate_open_loop<'py>(
    py: Python<'py>,
    name: &str,
    seed: Option<u64>,
    compensated: bool,
    duration_s: Option<f64>,
    record: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let mut config = open_loop_preset(name).map_err(to_py_err)?;
    config.compensated = compensated;
    if let Some(s) = seed {
        config.seed = s;
    }
    if let Some(d) = duration_s {
        config.duration_s = d;
    }
    let (summary, rec) = py
        .detach(|| run_open_loop_recorded(&config))
        .map_err(to_py_err)?;
    let summary = serde_json::to_string(&summary).map_err(to_py_err)?;
    // The open-loop presets move the nominal PUMA 600: their joints are a joints log's.
    let recording = record.then(|| recording_dict(py, &rec, true)).transpose()?;
    returned(
        py,
        json_to_py(py, &summary)?,
        open_loop_series(py, &rec)?,
        recording,
    )
}

/// Runs one closed-loop simulation of a preset (`preset="tc1-kp1"`, see `presets()`), a
/// scenario's TOML text or the same as a dict of its tables (`toml=`, e.g. from
/// `tomllib.loads`) or its file (`path=`), with the scenario's seed or `seed`, and
/// `duration_s` (s) to shorten or lengthen it. Returns `(summary, series)`: the summary as
/// a dict (as `ultrapose simulate --json`: errors in mm per axis), and the time series as
/// numpy arrays (`time_s` `(n,)`; `desired_m`, `actual_m`, `measured_m` `(n, 3)` m;
/// `joints_rad` `(n, 3)`; ...). Runs with the GIL released.
///
/// The open-loop presets `ekf-tc1-kp1-nc1`, ... (the EKF outside the loop on the desired
/// circle, Sec. 8.3.1, Table 8.4) return the summary of `ultrapose simulate --preset ekf-...
/// --json` (estimation error in mm per axis) and the series of the moving sender's samples:
/// `time_s`, `emission_time_s` `(n,)` s, `actual_m` (the true position at the sample time),
/// `estimate_m` (the EKF's, NaN where it failed) `(n, 3)` m, `joints_rad` `(n, 3)`;
/// `compensated=True` compensates with the reference sender (Sec. 7.2.4). `compensated` is
/// refused for other scenarios (set `[sensor] compensated` in their TOML).
///
/// `record=True` returns `(summary, series, recording)`: the sensor readings of the run as
/// `ultrapose simulate --record DIR` writes them into `DIR/measurements.csv` (the same
/// values), a dict of `time_s` `(n,)` (emission time of each pulse, s), `sender` (list of
/// str: `S` the moving sender, `R1`, ... the reference senders), `tof_s` `(n, m)` (the TOF
/// per microphone, s; NaN: no reading), `microphones` (their names), `microphones_m`
/// `(m, 3)`, `references_m` `(k, 3)` (m), `sample_period_s` (s), and `files` (the texts of
/// the files `simulate --record` writes but its README: `mics.toml`, `ref.toml`,
/// `measurements.csv`, `joints.csv` for the nominal PUMA 600, `truth.csv`). It needs a
/// scenario with an ultrasound sensor.
#[pyfunction]
#[pyo3(signature = (preset = None, *, toml = None, path = None, seed = None, duration_s = None, compensated = false, record = false))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    preset: Option<&str>,
    toml: Option<&Bound<'py, PyAny>>,
    path: Option<&str>,
    seed: Option<u64>,
    duration_s: Option<f64>,
    compensated: bool,
    record: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    if let (Some(name), None, None) = (preset, toml, path)
        && name.to_ascii_lowercase().starts_with("ekf-")
    {
        return simulate_open_loop(py, name, seed, compensated, duration_s, record);
    }
    if compensated {
        return Err(to_py_err(
            "compensated=True is for the open-loop ekf-... presets; a scenario sets [sensor] compensated = true",
        ));
    }
    let mut sc = scenario(py, preset, toml, path)?;
    if let Some(d) = duration_s {
        sc.duration_s = d;
        sc.validate().map_err(to_py_err)?;
    }
    let seed = seed.unwrap_or(sc.seed);
    // As `simulate --record`: joints.csv only for the nominal PUMA 600 a joints log assumes.
    let joints = sc.nominal == Puma600::nominal();
    let (out, rec) = py
        .detach(|| {
            let s = Simulation::new(sc)?;
            if record {
                s.run_seeded_recorded(seed)
            } else {
                s.run_seeded(seed).map(|o| (o, None))
            }
        })
        .map_err(to_py_err)?;
    let recording = match (record, rec) {
        (false, _) => None,
        (true, Some(rec)) => Some(recording_dict(py, &rec, joints)?),
        (true, None) => {
            return Err(to_py_err(
                "record=True needs a scenario with an ultrasound sensor ([sensor] kind = \"ultrasound\"), e.g. preset=\"tc1-kp1-nc1\"",
            ));
        }
    };
    let summary = serde_json::to_string(&out.summary).map_err(to_py_err)?;
    returned(
        py,
        json_to_py(py, &summary)?,
        series_dict(py, &out)?,
        recording,
    )
}

/// The metric groups a closed-loop sweep records (as `ultrapose montecarlo`).
const GROUPS: [&str; 3] = [
    "tracking_error_mm",
    "tracking_error_after_settle_mm",
    "estimation_error_after_settle_mm",
];

fn metric_names() -> Vec<String> {
    let mut names = Vec::new();
    for g in GROUPS {
        for stat in ["max", "std", "rms"] {
            for axis in ["x", "y", "z"] {
                names.push(format!("{g}.{stat}.{axis}"));
            }
        }
    }
    names
}

fn metric_values(out: &RunOutput) -> Vec<f64> {
    let s = &out.summary;
    let groups: [&AxisSummary; 3] = [
        &s.tracking_error_mm,
        &s.tracking_error_after_settle_mm,
        &s.estimation_error_after_settle_mm,
    ];
    groups
        .iter()
        .flat_map(|a| a.max.iter().chain(&a.std).chain(&a.rms).copied())
        .collect()
}

/// A Monte Carlo sweep of `runs` closed-loop runs of a scenario (as `simulate`), run `r`
/// with seed `run_seed(seed, r)` (the scenario's seed as the base unless `seed`), on
/// `threads` threads (all cores when None); the results are bit-identical for any thread
/// count. Runs with the GIL released. Returns a dict: `metric_names` (e.g.
/// `tracking_error_mm.std.y`, mm), `seeds` `(runs,)` uint64, `values` `(runs, k)` (row r:
/// run r), `summary` (list of dicts per metric: mean, std, min, max, 95 % confidence
/// interval of the mean), as `ultrapose montecarlo --json`.
#[pyfunction]
#[pyo3(signature = (preset = None, *, toml = None, path = None, runs = 10, seed = None, threads = None))]
#[allow(clippy::too_many_arguments)]
fn montecarlo<'py>(
    py: Python<'py>,
    preset: Option<&str>,
    toml: Option<&Bound<'py, PyAny>>,
    path: Option<&str>,
    runs: u64,
    seed: Option<u64>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    if !(1..=1_000_000).contains(&runs) {
        return Err(to_py_err(format!(
            "runs = {runs} is outside the accepted range 1..=1000000"
        )));
    }
    if threads == Some(0) {
        return Err(to_py_err("threads must be at least 1"));
    }
    let sc = scenario(py, preset, toml, path)?;
    let base_seed = seed.unwrap_or(sc.seed);
    let name = sc.name.clone();
    let result = py
        .detach(|| {
            let sim = Simulation::new(sc)?;
            run_sweep(0..runs, base_seed, threads, &|| {}, |_, s| {
                sim.run_seeded(s).map(|o| metric_values(&o))
            })
        })
        .map_err(to_py_err)?;
    let k = GROUPS.len() * 9;
    let seeds: Vec<u64> = result.iter().map(|r| r.seed).collect();
    let values: Vec<f64> = result
        .iter()
        .flat_map(|r| r.values.iter().copied())
        .collect();
    let mc = MonteCarloResult {
        format: ultrapose_sim::montecarlo::RESULT_FORMAT.into(),
        scenario: name.clone(),
        base_seed,
        total_runs: runs,
        metric_names: metric_names(),
        records: result,
    };
    let summary = serde_json::to_string(&mc.summary()).map_err(to_py_err)?;
    let d = PyDict::new(py);
    d.set_item("scenario", name)?;
    d.set_item("base_seed", base_seed)?;
    d.set_item("metric_names", mc.metric_names)?;
    d.set_item("seeds", array1(py, seeds))?;
    d.set_item("values", array2(py, values, runs as usize, k)?)?;
    d.set_item("summary", json_to_py(py, &summary)?)?;
    Ok(d)
}

/// The seed of run `run` of a sweep with base seed `base_seed` (the same as `ultrapose
/// montecarlo`'s).
#[pyfunction]
fn run_seed(base_seed: u64, run: u64) -> u64 {
    ultrapose_sim::run_seed(base_seed, run)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(montecarlo, m)?)?;
    m.add_function(wrap_pyfunction!(run_seed, m)?)?;
    Ok(())
}
