//! The installation (`MICS.toml`, `REF.toml`, `NOISE.toml`), tracking a recording in one
//! call, and the incremental tracker (thesis Sec. 7.2: the reference filter (7.7) and the
//! EKF (7.8)-(7.10)).

use std::path::Path;

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use ultrapose_estimation::tracking::{TrackOutput, TrackStatus, Tracker, TrackerInput};
use ultrapose_ingest::Format;
use ultrapose_installation::Installation;

use crate::acoustics::{fixes_to_dict, locate_rows, sigmas};
use crate::arrays::{array1, array2, array3, json_to_py, point, push_matrix3, rows};
use crate::options::tracking_options;
use crate::recording::open_run;
use crate::to_py_err;
use crate::track_stream::{PyTrackStream, StreamSource};

fn status_name(s: TrackStatus) -> &'static str {
    match s {
        TrackStatus::Initializing => "initializing",
        TrackStatus::Initialized => "initialized",
        TrackStatus::Tracking => "tracking",
    }
}

/// A sensor installation: microphones (names, positions in m, TOF standard deviations in s,
/// the TOF model: atmosphere and hardware delay), optional reference senders and optional
/// room noise model. File formats: `docs/formats-acoustics.md`, `docs/formats-measurements.md`.
#[pyclass(name = "Installation", module = "ultrapose", frozen)]
pub struct PyInstallation {
    inner: Installation,
}

#[pymethods]
impl PyInstallation {
    /// Reads `MICS.toml` at `mics`, and optionally `REF.toml` (`references`) and
    /// `NOISE.toml` (`noise_model`). Errors name the file, line, column, field and range.
    #[staticmethod]
    #[pyo3(signature = (mics, references = None, noise_model = None))]
    fn from_files(
        mics: &str,
        references: Option<&str>,
        noise_model: Option<&str>,
    ) -> PyResult<Self> {
        let inner = Installation::from_files(
            Path::new(mics),
            references.map(Path::new),
            noise_model.map(Path::new),
        )
        .map_err(to_py_err)?;
        Ok(Self { inner })
    }

    /// Parses the text of `MICS.toml` (and of `REF.toml`, `NOISE.toml`); messages call them
    /// `MICS.toml`, `REF.toml` and `NOISE.toml`.
    #[staticmethod]
    #[pyo3(signature = (mics, references = None, noise_model = None))]
    fn from_toml(
        mics: &str,
        references: Option<&str>,
        noise_model: Option<&str>,
    ) -> PyResult<Self> {
        let m =
            ultrapose_ingest::setup::parse_mics(mics.as_bytes(), "MICS.toml").map_err(to_py_err)?;
        let mut inner = Installation::new(m);
        if let Some(r) = references {
            let r = ultrapose_ingest::setup::parse_references(r.as_bytes(), "REF.toml")
                .map_err(to_py_err)?;
            inner = inner.with_references(r);
        }
        if let Some(n) = noise_model {
            let n = ultrapose_installation::RoomNoise::parse(n.as_bytes(), "NOISE.toml")
                .map_err(to_py_err)?;
            inner = inner.with_noise_model(n);
        }
        Ok(Self { inner })
    }

    /// The microphones' names, in file order.
    #[getter]
    fn microphone_names(&self) -> Vec<String> {
        self.inner.microphones.names.clone()
    }

    /// The microphones' positions `(m, 3)`, m.
    #[getter]
    fn microphone_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = &self.inner.microphones.positions_m;
        array2(
            py,
            p.iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
            p.len(),
            3,
        )
    }

    /// The standard deviation of one TOF reading per microphone `(m,)`, s.
    #[getter]
    fn tof_std_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.inner.microphones.sigmas_s.clone())
    }

    /// The hardware delay HD contained in the readings, s.
    #[getter]
    fn hardware_delay_s(&self) -> f64 {
        self.inner.microphones.model.hardware_delay_s()
    }

    /// The reference senders' names (empty without `REF.toml`).
    #[getter]
    fn reference_names(&self) -> Vec<String> {
        self.inner
            .references
            .as_ref()
            .map(|r| r.names.clone())
            .unwrap_or_default()
    }

    /// Static fixes of rows of TOFs `(n, m)`, s, as recorded (with the hardware delay; NaN =
    /// missing), with the installation's TOF model (constant speed or the (7.6) atmosphere)
    /// and TOF standard deviations (or `tof_std_s`, s, one or one per microphone). Returns
    /// the dict of `ultrapose.locate`.
    #[pyo3(signature = (tofs, tof_std_s = None, prior = None, skip_failed = false))]
    fn locate<'py>(
        &self,
        py: Python<'py>,
        tofs: PyArrayLike2<'py, f64, AllowTypeChange>,
        tof_std_s: Option<&Bound<'py, PyAny>>,
        prior: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
        skip_failed: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mics = &self.inner.microphones;
        let (t, _, _) = rows(&tofs, "tofs", Some(mics.positions_m.len()))?;
        let sigma = match tof_std_s {
            Some(s) => sigmas(s, mics.positions_m.len())?,
            None => mics.sigmas_s.clone(),
        };
        let prior = prior.map(|p| point(&p, "prior")).transpose()?;
        let fixes = py
            .detach(|| {
                locate_rows(
                    &mics.positions_m,
                    &t,
                    &sigma,
                    &mics.model,
                    prior,
                    skip_failed,
                )
            })
            .map_err(to_py_err)?;
        fixes_to_dict(py, fixes)
    }

    /// Tracks the moving sender through a recording, as `ultrapose track` does: `path` of a
    /// measurement file (`.csv`, `.jsonl`, prototype `.dat`/`.txt`) or its `text` with
    /// `format` (`"csv"`, `"jsonl"`, `"prototype"`); `joints` the path of a joints file
    /// (the PUMA 600's kinematic error per sample, Sec. 7.2.3). Options as
    /// `ultrapose track`: `sample_period_s` (filter period Ts, s), `qa_m2_per_s3` (the
    /// acceleration density of (7.10)), `gate_sigma`, `sender`, `initial_guess_m` `(3,)`,
    /// `compensate` (Sec. 7.2.4, needs reference senders), `skip_invalid`,
    /// `ignore_temperature`.
    ///
    /// Returns a dict of the samples that have a position (status `initialized` or
    /// `tracking`; the summary counts the others): `line`, `time_s` `(n,)`, `position_m`,
    /// `velocity_m_per_s` `(n, 3)`, `covariance_m2` `(n, 3, 3)` (the position error's
    /// covariance: the filter's plus the slow turbulence it cannot average out),
    /// `filter_covariance_m2` `(n, 3, 3)` (the EKF's own), `nis`, `nis_dof`, `accepted`,
    /// `status` (list of str), `flags` (list of lists of str), with joints
    /// `kinematic_error_m` `(n, 3)`; `summary` (dict, the JSON summary of `ultrapose
    /// track`) and `warnings` (list of str). Runs with the GIL released.
    #[pyo3(signature = (path = None, *, text = None, format = None, joints = None, sample_period_s = 0.02, qa_m2_per_s3 = 1e-2, gate_sigma = 5.0, sender = None, initial_guess_m = None, compensate = false, skip_invalid = false, ignore_temperature = false))]
    #[allow(clippy::too_many_arguments)]
    fn track<'py>(
        &self,
        py: Python<'py>,
        path: Option<&str>,
        text: Option<&str>,
        format: Option<&str>,
        joints: Option<&str>,
        sample_period_s: f64,
        qa_m2_per_s3: f64,
        gate_sigma: f64,
        sender: Option<String>,
        initial_guess_m: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
        compensate: bool,
        skip_invalid: bool,
        ignore_temperature: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let options = tracking_options(
            sample_period_s,
            qa_m2_per_s3,
            gate_sigma,
            sender,
            initial_guess_m,
            compensate,
            skip_invalid,
            ignore_temperature,
        )?;
        let format = format_of(format)?;
        let installation = &self.inner;
        let text = text.map(str::to_owned);
        let out = py.detach(|| -> Result<Collected, String> {
            let (mut run, with_joints) =
                open_run(installation, path, text, format, joints, options)?;
            let mut c = Collected::default();
            while let Some(sample) = run.next_sample() {
                let s = sample.map_err(|e| e.to_string())?;
                if s.has_position() {
                    c.push(
                        s.line,
                        s.time_s,
                        &s.output,
                        s.flags.iter().map(|f| f.name().to_string()).collect(),
                    );
                    if with_joints {
                        let k = s.kinematic_error_m.unwrap_or_default();
                        c.kinematic_error.extend_from_slice(&[k.x, k.y, k.z]);
                    }
                }
                c.warnings
                    .extend(run.take_warnings().map(|w| w.to_string()));
            }
            c.warnings
                .extend(run.take_warnings().map(|w| w.to_string()));
            c.summary = serde_json::to_string(run.summary()).map_err(|e| e.to_string())?;
            c.with_joints = with_joints;
            Ok(c)
        });
        out.map_err(to_py_err)?.into_dict(py)
    }

    /// The samples of `track`, one at a time, while the recording is read (a file of any
    /// length in constant memory; same arguments as `track`). The stream may be made in one
    /// thread and read in another; each call waits with the GIL released. An iterator of dicts, one per
    /// sample of the moving sender (also while initializing), each the JSON line of
    /// `ultrapose track --out X.jsonl`: `line`, `time_s`, `sender`, `tick`, `status`, with a
    /// position `position_m`, `velocity_m_per_s` (lists, m, m/s), `covariance_m2`,
    /// `filter_covariance_m2` (the upper triangle xx, xy, xz, yy, yz, zz, m^2), `accepted`,
    /// `nis`, `nis_dof`, `gated`, `missing` (microphone names), `flags`, ... After the last
    /// sample, `summary` is the run's summary dict (before it, the summary so far) and
    /// `take_warnings()` the warnings given since the last call.
    #[pyo3(signature = (path = None, *, text = None, format = None, joints = None, sample_period_s = 0.02, qa_m2_per_s3 = 1e-2, gate_sigma = 5.0, sender = None, initial_guess_m = None, compensate = false, skip_invalid = false, ignore_temperature = false))]
    #[allow(clippy::too_many_arguments)]
    fn track_stream(
        &self,
        py: Python<'_>,
        path: Option<&str>,
        text: Option<String>,
        format: Option<&str>,
        joints: Option<&str>,
        sample_period_s: f64,
        qa_m2_per_s3: f64,
        gate_sigma: f64,
        sender: Option<String>,
        initial_guess_m: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        compensate: bool,
        skip_invalid: bool,
        ignore_temperature: bool,
    ) -> PyResult<PyTrackStream> {
        let options = tracking_options(
            sample_period_s,
            qa_m2_per_s3,
            gate_sigma,
            sender,
            initial_guess_m,
            compensate,
            skip_invalid,
            ignore_temperature,
        )?;
        let format = format_of(format)?;
        PyTrackStream::open(
            py,
            StreamSource {
                installation: self.inner.clone(),
                path: path.map(str::to_owned),
                text,
                format,
                joints: joints.map(str::to_owned),
                options,
            },
        )
    }

    /// The rows of a robot calibration from a recorded run on this installation, as
    /// `ultrapose calibrate-robot rows` (thesis Ch. 1, Sec. 7.3): `path` the recording of the
    /// sender on the robot (and the reference senders), `joints` the joint log (CSV), `plan`
    /// the plan file of `calibrate-robot plan` (matches each stand-still to its pose), `robot`
    /// None or `"puma600"` for the PUMA 600, else a robot file (URDF or robot TOML; its joint
    /// log has one column per joint, `q<j>_m` for a prismatic one). Finds the stand-stills
    /// (joints within `joint_tolerance_deg`, deg, for at least
    /// `min_dwell_s`, s, the first `settle_s`, s, left out), averages each microphone's TOFs
    /// and fixes the position with its covariance; `noise` (`"nc1"`, `"nc2"`, Table 8.3)
    /// unless the installation has a NOISE.toml; `atmosphere` `"kriging"`,
    /// `"inverse-speed"` (with reference senders) or `"known"`; a fix farther than
    /// `nominal_tolerance_m` (m) from the joints' nominal position gives no row.
    ///
    /// Returns a dict: `joints_rad` `(k, joints)` rad (m for a prismatic joint), `position_m`
    /// `(k, 3)` m, `covariance_m2` `(k, 3, 3)` m^2 (one row per stand-still that gave one),
    /// `rows_csv` (the rows as the ROWS.csv of `calibrate-robot solve`), `stand_stills` (how
    /// many were found) and `warnings` (list of str). Runs with the GIL released.
    #[pyo3(signature = (path, joints, *, plan = None, robot = None, settle_s = 2.0, min_dwell_s = 5.0, joint_tolerance_deg = 0.005, noise = "nc1", atmosphere = "kriging", nominal_tolerance_m = 0.05, sender = None, sample_period_s = 0.02))]
    #[allow(clippy::too_many_arguments)]
    fn calibration_rows<'py>(
        &self,
        py: Python<'py>,
        path: &str,
        joints: &str,
        plan: Option<&str>,
        robot: Option<&str>,
        settle_s: f64,
        min_dwell_s: f64,
        joint_tolerance_deg: f64,
        noise: &str,
        atmosphere: &str,
        nominal_tolerance_m: f64,
        sender: Option<String>,
        sample_period_s: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        crate::robot_calibration::calibration_rows(
            py,
            &self.inner,
            path,
            joints,
            plan,
            robot,
            settle_s,
            min_dwell_s,
            joint_tolerance_deg,
            noise,
            atmosphere,
            nominal_tolerance_m,
            sender,
            sample_period_s,
        )
    }

    /// An incremental tracker on this installation with the options of `track` (see
    /// `Tracker.step`; with reference senders, `Tracker.push_reference`; `compensate` the
    /// compensation of Sec. 7.2.4 with them).
    #[pyo3(signature = (*, sample_period_s = 0.02, qa_m2_per_s3 = 1e-2, gate_sigma = 5.0, initial_guess_m = None, compensate = false))]
    fn tracker(
        &self,
        sample_period_s: f64,
        qa_m2_per_s3: f64,
        gate_sigma: f64,
        initial_guess_m: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        compensate: bool,
    ) -> PyResult<PyTracker> {
        let options = tracking_options(
            sample_period_s,
            qa_m2_per_s3,
            gate_sigma,
            None,
            initial_guess_m,
            compensate,
            false,
            false,
        )?;
        let config = self
            .inner
            .tracker_config(&options, false)
            .map_err(to_py_err)?;
        let tracker = Tracker::new(config).map_err(to_py_err)?;
        let n = tracker.n_channels();
        let r = tracker.n_references();
        Ok(PyTracker {
            inner: tracker,
            hardware_delay_s: self.inner.microphones.model.hardware_delay_s(),
            tofs: vec![None; n],
            reference_tofs: vec![None; n * r],
        })
    }
}

/// The measurement format of its name.
fn format_of(format: Option<&str>) -> PyResult<Option<Format>> {
    format
        .map(|f| {
            Format::from_name(f).ok_or_else(|| {
                to_py_err(format!(
                    "unknown format {f:?}; accepted: \"csv\", \"jsonl\", \"prototype\""
                ))
            })
        })
        .transpose()
}

/// The samples of a run, as columns.
#[derive(Default)]
struct Collected {
    line: Vec<u64>,
    time_s: Vec<f64>,
    position: Vec<f64>,
    velocity: Vec<f64>,
    covariance: Vec<f64>,
    filter_covariance: Vec<f64>,
    nis: Vec<f64>,
    nis_dof: Vec<u32>,
    accepted: Vec<u32>,
    status: Vec<&'static str>,
    flags: Vec<Vec<String>>,
    kinematic_error: Vec<f64>,
    with_joints: bool,
    warnings: Vec<String>,
    summary: String,
}

impl Collected {
    fn push(&mut self, line: u64, time_s: f64, o: &TrackOutput, flags: Vec<String>) {
        self.line.push(line);
        self.time_s.push(time_s);
        let p = o.position_m;
        self.position.extend_from_slice(&[p.x, p.y, p.z]);
        let v = o.velocity_m_per_s;
        self.velocity.extend_from_slice(&[v.x, v.y, v.z]);
        push_matrix3(&mut self.covariance, &o.error_covariance_m2);
        push_matrix3(&mut self.filter_covariance, &o.position_covariance_m2);
        self.nis.push(o.nis);
        self.nis_dof.push(o.nis_dof);
        self.accepted.push(o.accepted);
        self.status.push(status_name(o.status));
        self.flags.push(flags);
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let n = self.time_s.len();
        let d = PyDict::new(py);
        d.set_item("line", array1(py, self.line))?;
        d.set_item("time_s", array1(py, self.time_s))?;
        d.set_item("position_m", array2(py, self.position, n, 3)?)?;
        d.set_item("velocity_m_per_s", array2(py, self.velocity, n, 3)?)?;
        d.set_item("covariance_m2", array3(py, self.covariance, (n, 3, 3))?)?;
        d.set_item(
            "filter_covariance_m2",
            array3(py, self.filter_covariance, (n, 3, 3))?,
        )?;
        d.set_item("nis", array1(py, self.nis))?;
        d.set_item("nis_dof", array1(py, self.nis_dof))?;
        d.set_item("accepted", array1(py, self.accepted))?;
        d.set_item("status", self.status)?;
        d.set_item("flags", self.flags)?;
        if self.with_joints {
            d.set_item("kinematic_error_m", array2(py, self.kinematic_error, n, 3)?)?;
        }
        d.set_item("warnings", self.warnings)?;
        d.set_item("summary", json_to_py(py, &self.summary)?)?;
        Ok(d)
    }
}

/// The tracker of Sec. 7.2, fed one sample at a time (`Installation.tracker()`).
#[pyclass(name = "Tracker", module = "ultrapose")]
pub struct PyTracker {
    inner: Tracker,
    hardware_delay_s: f64,
    tofs: Vec<Option<f64>>,
    /// Explicit reference readings of `step`, reference-major.
    reference_tofs: Vec<Option<f64>>,
}

/// Copies a row of TOFs (NaN = missing) into `out`, which it must fill exactly.
fn copy_tofs(
    what: &str,
    t: numpy::ndarray::ArrayView1<'_, f64>,
    out: &mut [Option<f64>],
) -> PyResult<()> {
    if t.len() != out.len() {
        return Err(to_py_err(format!(
            "{what} must have shape ({},) (one per microphone); got ({},)",
            out.len(),
            t.len()
        )));
    }
    for (o, v) in out.iter_mut().zip(t.iter()) {
        *o = v.is_finite().then_some(*v);
    }
    Ok(())
}

#[pymethods]
impl PyTracker {
    /// Number of microphones (channels).
    #[getter]
    fn n_channels(&self) -> usize {
        self.inner.n_channels()
    }

    /// The hardware delay HD of the installation, s (`step` takes TOFs without it).
    #[getter]
    fn hardware_delay_s(&self) -> f64 {
        self.hardware_delay_s
    }

    /// Number of reference senders (0 without `REF.toml`).
    #[getter]
    fn n_references(&self) -> usize {
        self.inner.n_references()
    }

    /// Hands the tracker a reading of reference sender `reference` (its index in
    /// `Installation.reference_names`) emitted at `time_s` (s, the moving sender's clock):
    /// `tofs_s` `(m,)` its TOFs per microphone WITHOUT the hardware delay, s (NaN =
    /// missing). The tracker keeps the latest reading of each reference sender and uses them
    /// at the next sample of `step` that falls on a reference tick (the reference filter
    /// (7.7), at the period of `REF.toml`), as `ultrapose track` does with the reference
    /// senders' lines of a recording.
    fn push_reference(
        &mut self,
        reference: usize,
        time_s: f64,
        tofs_s: PyArrayLike1<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        copy_tofs("tofs_s", tofs_s.as_array(), &mut self.tofs)?;
        self.inner
            .push_reference(reference, time_s, &self.tofs)
            .map_err(to_py_err)
    }

    /// Processes one sample of the moving sender: `time_s` the emission time, s (advancing by
    /// about a sample period per call), `tofs_s` `(m,)` the TOFs per microphone WITHOUT the
    /// hardware delay (subtract `hardware_delay_s`), s, NaN = missing; `nominal_m` `(3,)`
    /// the robot's nominal position, m (optional). Reference readings come from
    /// `push_reference` or, explicitly for this sample, `reference_tofs_s` `(r, m)` (one
    /// row per reference sender, s, without the hardware delay; used only if this sample
    /// falls on a reference tick).
    ///
    /// Returns a dict: `status` (`"initializing"`, `"initialized"`, `"tracking"`), `tick`,
    /// and with a position (not while initializing) `position_m` `(3,)`,
    /// `velocity_m_per_s` `(3,)`, `covariance_m2` `(3, 3)` (the position error's
    /// covariance), `filter_covariance_m2` `(3, 3)`, `nis`, `nis_dof`, `accepted`;
    /// `gated_mask`, `missing_mask`, `excluded_mask` (bit i: microphone i).
    #[pyo3(signature = (time_s, tofs_s, nominal_m = None, reference_tofs_s = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        time_s: f64,
        tofs_s: PyArrayLike1<'py, f64, AllowTypeChange>,
        nominal_m: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
        reference_tofs_s: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        copy_tofs("tofs_s", tofs_s.as_array(), &mut self.tofs)?;
        let nominal = nominal_m.map(|p| point(&p, "nominal_m")).transpose()?;
        let explicit = match &reference_tofs_s {
            Some(r) => {
                let v = r.as_array();
                let (k, m) = v.dim();
                let (want_k, want_m) = (self.inner.n_references(), self.tofs.len());
                if (k, m) != (want_k, want_m) {
                    return Err(to_py_err(format!(
                        "reference_tofs_s must have shape ({want_k}, {want_m}) (a row per reference sender); got ({k}, {m})"
                    )));
                }
                for (o, x) in self.reference_tofs.iter_mut().zip(v.iter()) {
                    *o = x.is_finite().then_some(*x);
                }
                true
            }
            None => false,
        };
        let out = self
            .inner
            .step(&TrackerInput {
                time_s,
                tof_s: &self.tofs,
                reference_tof_s: explicit.then_some(&self.reference_tofs[..]),
                nominal_m: nominal,
            })
            .map_err(to_py_err)?;
        let d = PyDict::new(py);
        d.set_item("status", status_name(out.status))?;
        d.set_item("tick", out.tick)?;
        d.set_item("gated_mask", out.gated_mask)?;
        d.set_item("missing_mask", out.missing_mask)?;
        d.set_item("excluded_mask", out.excluded_mask)?;
        if out.status != TrackStatus::Initializing {
            let p = out.position_m;
            let v = out.velocity_m_per_s;
            d.set_item("position_m", array1(py, vec![p.x, p.y, p.z]))?;
            d.set_item("velocity_m_per_s", array1(py, vec![v.x, v.y, v.z]))?;
            let mut c = Vec::with_capacity(9);
            push_matrix3(&mut c, &out.error_covariance_m2);
            d.set_item("covariance_m2", array2(py, c, 3, 3)?)?;
            let mut c = Vec::with_capacity(9);
            push_matrix3(&mut c, &out.position_covariance_m2);
            d.set_item("filter_covariance_m2", array2(py, c, 3, 3)?)?;
            d.set_item("nis", out.nis)?;
            d.set_item("nis_dof", out.nis_dof)?;
            d.set_item("accepted", out.accepted)?;
        }
        Ok(d)
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTrackStream>()?;
    m.add_class::<PyInstallation>()?;
    m.add_class::<PyTracker>()?;
    Ok(())
}
