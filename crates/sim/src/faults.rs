//! Faults of a real installation, injected into the simulated sensor of
//! [`crate::sensor`], and fault scenarios that measure how the estimator survives them.
//!
//! | fault | what the hardware does | what the estimator does |
//! | --- | --- | --- |
//! | [`Fault::Dropout`] | a microphone (receiver) delivers nothing, for every sender | channel missing (`None`), reference filter runs on the rest |
//! | [`Fault::BlockedLineOfSight`] | an obstacle between the moving sender and some microphones | those channels missing; fewer than three: degraded observability |
//! | [`Fault::Multipath`] | an echo via a longer path triggers first: `+extra_tof_s` | not a plausible slip, so left as read: the innovation gate rejects it; if it persists (25 rejections) the channel is excluded while three or more others update the filter (as `ultrapose track` does; [`FaultCounts::withheld`]), else the EKF re-acquires it |
//! | [`Fault::CarrierSlip`] | the trigger fires `periods` carrier periods late (Sec. 4.3.3) | a slip of at most [`MAX_SLIP_PERIODS`] removed with the filter's prior when the prior is certain enough ([`guarded_slip_correction`]), else gated |
//! | [`Fault::ReferenceLoss`] | the reference sender is not received | reference filter predicts; atmosphere held |
//! | [`Fault::TemperatureStep`], [`Fault::TemperatureDrift`] | the true air temperature changes ((1.4)) | the reference filter tracks `n_r` (7.7) |
//!
//! A [`FaultSchedule`] is attached to an [`crate::sensor::UltrasoundSensor`] with
//! [`crate::sensor::UltrasoundSensor::set_fault_schedule`]; [`run_fault_scenario`] runs an
//! open-loop experiment with it and reports the estimation error before, during and after
//! the fault ([`FaultRun`]).
//!
//! The fault types live with the sensor that injects them (re-exported here); this module
//! holds the scenarios and reports that measure them.

use nalgebra::Point3;

use crate::error::Result;
use crate::measurement::{MeasurementInput, PositionMeasurement};
use crate::open_loop::OpenLoopConfig;
use crate::sensor::{SensorConfig, UltrasoundSensor};
use crate::series::TimeSeries;

pub use crate::sensor::faults::{
    Fault, FaultCounts, FaultSchedule, MAX_SLIP_PERIODS, READMIT_SAMPLES,
    SLIP_PRIOR_MAX_STD_PERIODS, SLIP_RESIDUAL_MAX_STDS, guarded_slip_correction,
};

/// The estimation error of a fault scenario in three windows, mm, with the counts.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FaultRun {
    /// A label of the fault.
    pub label: String,
    /// The fault window `[from, to)`, s.
    pub window_s: (f64, f64),
    /// Norm of the estimation error before the fault (from the warm-up on): RMS, mm.
    pub before_rms_mm: f64,
    /// Before: maximum, mm.
    pub before_max_mm: f64,
    /// During the fault: RMS, mm.
    pub during_rms_mm: f64,
    /// During: maximum, mm.
    pub during_max_mm: f64,
    /// After the fault plus the settling time: RMS, mm.
    pub after_rms_mm: f64,
    /// After: maximum, mm.
    pub after_max_mm: f64,
    /// Readings affected by the faults.
    pub counts: FaultCounts,
    /// Readings the EKF's gate rejected.
    pub rejected: u64,
    /// Readings missing at the EKF.
    pub missing: u64,
    /// Channel re-acquisitions.
    pub reacquired: u64,
    /// Samples at which the estimator failed.
    pub estimator_errors: u64,
    /// Whether the stated error covariance covers the error, from the warm-up on.
    pub consistency: Consistency,
}

/// Whether an estimator's stated error covariance covers its error: the NEES
/// `e^T P^-1 e` of each sample's position error `e` with the error covariance `P` it
/// reports (the bare estimators' [`ultrapose_estimation::UltrasoundEstimator::error_covariance_m2`], or the
/// tracker's [`ultrapose_estimation::TrackOutput::error_covariance_m2`]), and the samples it flags
/// (the air distrusted; with the tracker also readings that disagree, an unverified
/// estimate, an inconsistent start, fewer than three readings). A sample is confidently
/// wrong when it is not flagged and its NEES is [`NEES_BOUND`] or more.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Consistency {
    /// Samples with an estimate.
    pub samples: u64,
    /// Samples flagged.
    pub flagged: u64,
    /// Unflagged samples whose NEES is [`NEES_BOUND`] or more.
    pub overconfident: u64,
    /// The largest NEES of an unflagged sample.
    pub worst_unflagged_nees: f64,
    /// The largest NEES of any sample.
    pub worst_nees: f64,
}

/// Five standard deviations: a consistent 3-D estimate's NEES exceeds it in 1.5e-5 of its
/// samples (chi-square of 3 degrees of freedom).
pub const NEES_BOUND: f64 = 25.0;

impl Consistency {
    /// Adds a sample of position error `err` (m) with the stated error covariance `cov`
    /// (m^2), `flagged` or not.
    pub fn push(
        &mut self,
        err: &nalgebra::Vector3<f64>,
        cov: &nalgebra::Matrix3<f64>,
        flagged: bool,
    ) {
        let nees = cov
            .try_inverse()
            .map_or(f64::INFINITY, |i| (err.transpose() * i * err)[(0, 0)]);
        self.samples += 1;
        self.worst_nees = self.worst_nees.max(nees);
        if flagged {
            self.flagged += 1;
        } else {
            self.worst_unflagged_nees = self.worst_unflagged_nees.max(nees);
            self.overconfident += u64::from(nees >= NEES_BOUND);
        }
    }

    /// Adds the last sample of `sensor` with position error `err` (m): its error covariance
    /// and flags (the tracker's with [`UltrasoundSensor::use_tracker`], else the bare
    /// estimators').
    pub fn push_sensor(&mut self, sensor: &UltrasoundSensor, err: &nalgebra::Vector3<f64>) {
        let (cov, flagged) = if let Some(o) = sensor.last_track_output() {
            let flagged = o.inconsistent_readings
                || o.unverified
                || o.inconsistent_start
                || o.degraded_observability
                || o.atmosphere.flagged();
            (o.error_covariance_m2, flagged)
        } else {
            let est = sensor.estimator();
            (est.error_covariance_m2(), est.atmosphere_status().flagged())
        };
        self.push(err, &cov, flagged);
    }
}

impl FaultRun {
    /// One line of a summary table.
    pub fn table_row(&self) -> String {
        format!(
            "{:<34} before rms {:.3} max {:.3} | during rms {:.3} max {:.3} | after rms {:.3} max {:.3} mm | rejected {} missing {} reacquired {} | {:?} | {:?}",
            self.label,
            self.before_rms_mm,
            self.before_max_mm,
            self.during_rms_mm,
            self.during_max_mm,
            self.after_rms_mm,
            self.after_max_mm,
            self.rejected,
            self.missing,
            self.reacquired,
            self.counts,
            self.consistency
        )
    }
}

#[derive(Default)]
struct Window {
    n: u64,
    sq: f64,
    max: f64,
}

impl Window {
    fn push(&mut self, e_mm: f64) {
        self.n += 1;
        self.sq += e_mm * e_mm;
        self.max = self.max.max(e_mm);
    }
    fn rms(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.sq / self.n as f64).sqrt()
        }
    }
}

/// Runs the open-loop experiment `config` (regular filter unless `config.compensated`) with
/// `schedule`, and reports the error norm before the fault window `window_s`, during it, and
/// after it once `settle_s` has passed. `adjust` may change the sensor (e.g. the reference
/// filter's `n_r` pseudo noise for a room whose temperature changes) before it is built.
///
/// # Errors
/// As [`crate::open_loop::run_open_loop`]; an invalid schedule.
pub fn run_fault_scenario(
    config: &OpenLoopConfig,
    label: &str,
    schedule: &FaultSchedule,
    window_s: (f64, f64),
    settle_s: f64,
    adjust: impl FnOnce(&mut SensorConfig),
) -> Result<FaultRun> {
    crate::open_loop::check(config)?;
    let path = crate::open_loop::path(config)?;
    let qa = crate::open_loop::qa_for(config, &path)?;
    let mut sc = crate::open_loop::sensor_config(config, qa, config.compensated)?;
    adjust(&mut sc);
    let mut sensor = UltrasoundSensor::new(sc)?;
    sensor.set_fault_schedule(schedule.clone())?;
    let (mut before, mut during, mut after) =
        (Window::default(), Window::default(), Window::default());
    let mut consistency = Consistency::default();
    for k in 0..path.time_s.len() {
        let t = path.time_s[k];
        let input = MeasurementInput {
            tick: k as u64,
            time_s: t,
            true_position: path.true_m[k],
            joints: path.joints[k],
            nominal_position: path.nominal_m[k],
        };
        let y: Option<Point3<f64>> = sensor.measure(&input);
        if t + 1e-9 < config.warmup_s {
            continue;
        }
        let Some(y) = y else { continue };
        let e_mm = (y - path.true_m[k]).norm() * 1e3;
        consistency.push_sensor(&sensor, &(y - path.true_m[k]));
        if t < window_s.0 {
            before.push(e_mm);
        } else if t < window_s.1.max(window_s.0 + 1e-9) {
            during.push(e_mm);
        } else if t >= window_s.1 + settle_s {
            after.push(e_mm);
        }
    }
    let stats = *sensor.estimator().ekf_state().stats();
    Ok(FaultRun {
        label: label.to_string(),
        window_s,
        before_rms_mm: before.rms(),
        before_max_mm: before.max,
        during_rms_mm: during.rms(),
        during_max_mm: during.max,
        after_rms_mm: after.rms(),
        after_max_mm: after.max,
        counts: sensor.fault_counts(),
        rejected: stats.rejected,
        missing: stats.missing,
        reacquired: stats.reacquired,
        estimator_errors: sensor.errors(),
        consistency,
    })
}

/// Errors over one window of a closed-loop run, mm. A window without samples (it lies
/// outside the run: the fault outlasts it, or ends with it) has `samples` 0 and no errors
/// (`None`, `null` in JSON), never zeros that read as a perfect run.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ErrorWindow {
    /// Window start, s.
    pub from_s: f64,
    /// Window end, s.
    pub to_s: f64,
    /// Recorded samples in the window.
    pub samples: usize,
    /// RMS of |y_d - y_c| (tracking error), mm (`None`: no samples).
    pub tracking_rms_mm: Option<f64>,
    /// Maximum of |y_d - y_c|, mm (`None`: no samples).
    pub tracking_max_mm: Option<f64>,
    /// RMS of |y_hat - y_c| (estimation error of the fed-back position) at the controller
    /// instants of the window (the estimate is held between them), mm (`None`: no
    /// controller instant in the window).
    pub estimation_rms_mm: Option<f64>,
    /// Maximum of |y_hat - y_c| at the controller instants, mm (`None`: none in the window).
    pub estimation_max_mm: Option<f64>,
}

impl ErrorWindow {
    fn over(series: &TimeSeries, from_s: f64, to_s: f64, ts: f64) -> Self {
        let mut w = ErrorWindow {
            from_s,
            to_s,
            ..Default::default()
        };
        let (mut st, mut mt, mut se, mut me, mut ne) = (0.0, 0.0f64, 0.0, 0.0f64, 0usize);
        for (k, &t) in series.time_s.iter().enumerate() {
            if t < from_s || t >= to_s {
                continue;
            }
            let norm = |a: &[f64; 3], b: &[f64; 3]| {
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() * 1e3
            };
            let et = norm(&series.desired_m[k], &series.actual_m[k]);
            st += et * et;
            mt = mt.max(et);
            w.samples += 1;
            // Between controller instants the sender moves while the estimate is held:
            // compare them where the estimate was made.
            let ticks = t / ts;
            if (ticks - ticks.round()).abs() < 1e-6 {
                let ee = norm(&series.measured_m[k], &series.actual_m[k]);
                se += ee * ee;
                me = me.max(ee);
                ne += 1;
            }
        }
        if w.samples > 0 {
            w.tracking_rms_mm = Some((st / w.samples as f64).sqrt());
            w.tracking_max_mm = Some(mt);
        }
        if ne > 0 {
            w.estimation_rms_mm = Some((se / ne as f64).sqrt());
            w.estimation_max_mm = Some(me);
        }
        w
    }
}

/// A fault of a closed-loop run and the errors while it lasts and after it: the summary
/// reports the counts and the error during and after each fault.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FaultReport {
    /// [`Fault::kind`].
    pub kind: &'static str,
    /// [`Fault::describe`].
    pub description: String,
    /// During `[from, to)` (a temperature step: the `after_s` following it), cut at the
    /// run's end.
    pub during: ErrorWindow,
    /// The `after_s` following the fault's end (a temperature step: the `after_s` after
    /// the `during` window), cut at the run's end: no samples when the fault outlasts the
    /// run.
    pub after: ErrorWindow,
}

/// The reports of `faults` from a run's recorded `series` (controller period
/// `sample_period_s`, s), with windows of `after_s` (s) after each fault.
pub fn fault_reports(
    faults: &[Fault],
    series: &TimeSeries,
    after_s: f64,
    sample_period_s: f64,
) -> Vec<FaultReport> {
    // Windows end with the run: a fault that outlasts it is reported up to the end, and its
    // "after" window has no samples.
    let end = series.time_s.last().copied().unwrap_or(0.0);
    faults
        .iter()
        .map(|f| {
            let (from, to) = f.interval_s();
            let (during_to, after_from) = if to > from {
                (to, to)
            } else {
                (from + after_s, from + after_s)
            };
            let clip = |t: f64| t.min(end);
            FaultReport {
                kind: f.kind(),
                description: f.describe(),
                during: ErrorWindow::over(series, clip(from), clip(during_to), sample_period_s),
                after: ErrorWindow::over(
                    series,
                    clip(after_from),
                    clip(after_from + after_s),
                    sample_period_s,
                ),
            }
        })
        .collect()
}

/// Warnings for the faults of a run of `duration_s` (s) that it does not contain: a fault
/// that starts at or after the end (it never acts), and one that outlasts the run (cut at
/// its end; nothing is known of the time after it). Faults numbered from 0 as the scenario
/// file's `sensor.fault[i]`.
pub fn fault_warnings(faults: &[Fault], duration_s: f64) -> Vec<String> {
    let mut out = Vec::new();
    for (i, f) in faults.iter().enumerate() {
        let (from, to) = f.interval_s();
        if from >= duration_s {
            out.push(format!(
                "sensor.fault[{i}] ({}) starts at {from} s, at or after the run's end at \
                 {duration_s} s: it never acts, and no samples are reported during or after it",
                f.describe()
            ));
        } else if to > duration_s {
            out.push(format!(
                "sensor.fault[{i}] ({}) lasts until {to} s, past the run's end at {duration_s} s: \
                 it is reported up to the end, and there are no samples after it (extend \
                 duration_s to see the recovery)",
                f.describe()
            ));
        }
    }
    out
}
