//! Faults of a real installation, injected into the simulated sensor of
//! [`crate::open_loop`], and fault scenarios that measure how the estimator survives them.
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
//! A [`FaultSchedule`] is attached to an [`crate::open_loop::UltrasoundSensor`] with
//! [`crate::open_loop::UltrasoundSensor::set_fault_schedule`]; [`run_fault_scenario`] runs an
//! open-loop experiment with it and reports the estimation error before, during and after
//! the fault ([`FaultRun`]).

use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, sound_speed_from_temperature};
use ultrapose_acoustics::hardware::CARRIER_FREQUENCY_HZ;

use crate::engine::{MeasurementInput, PositionMeasurement};
use crate::open_loop::{
    OpenLoopConfig, OpenLoopError, OpenLoopResult, SensorConfig, UltrasoundSensor,
};

/// Speed of sound at 0 degC of (1.4), m/s.
const C0_M_PER_S: f64 = 331.4;

/// One fault of the installation (times in s, `[from_s, to_s)`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Fault {
    /// Microphone `mic` delivers nothing, for the moving and the reference senders.
    Dropout {
        /// Microphone index.
        mic: usize,
        /// Start, s.
        from_s: f64,
        /// End, s.
        to_s: f64,
    },
    /// The moving sender's rays to the microphones in `mics_mask` (bit `i`: microphone `i`)
    /// are blocked; the reference sender is still heard.
    BlockedLineOfSight {
        /// Bit mask of blocked microphones.
        mics_mask: u64,
        /// Start, s.
        from_s: f64,
        /// End, s.
        to_s: f64,
    },
    /// An echo reaches microphone `mic` before the direct sound is detected: the moving
    /// sender's TOF is `extra_tof_s` too long.
    Multipath {
        /// Microphone index.
        mic: usize,
        /// Start, s.
        from_s: f64,
        /// End, s.
        to_s: f64,
        /// Extra TOF, s (> 0: a longer path).
        extra_tof_s: f64,
    },
    /// The trigger of microphone `mic` fires `periods` carrier periods (25 us) late for the
    /// moving sender.
    CarrierSlip {
        /// Microphone index.
        mic: usize,
        /// Start, s.
        from_s: f64,
        /// End, s.
        to_s: f64,
        /// Periods slipped.
        periods: i64,
    },
    /// The reference sender(s) are not received.
    ReferenceLoss {
        /// Start, s.
        from_s: f64,
        /// End, s.
        to_s: f64,
    },
    /// The true air temperature rises by `delta_c` at `at_s` (and stays).
    TemperatureStep {
        /// Time, s.
        at_s: f64,
        /// Step, K.
        delta_c: f64,
    },
    /// The true air temperature changes at `rate_c_per_s` during `[from_s, to_s)` (and stays).
    TemperatureDrift {
        /// Start, s.
        from_s: f64,
        /// End, s.
        to_s: f64,
        /// Rate, K/s.
        rate_c_per_s: f64,
    },
}

impl Fault {
    /// The fault's interval `[from, to)`, s (a step: from its time on, zero length).
    pub fn interval_s(&self) -> (f64, f64) {
        match *self {
            Fault::Dropout { from_s, to_s, .. }
            | Fault::BlockedLineOfSight { from_s, to_s, .. }
            | Fault::Multipath { from_s, to_s, .. }
            | Fault::CarrierSlip { from_s, to_s, .. }
            | Fault::ReferenceLoss { from_s, to_s }
            | Fault::TemperatureDrift { from_s, to_s, .. } => (from_s, to_s),
            Fault::TemperatureStep { at_s, .. } => (at_s, at_s),
        }
    }

    /// The fault's kind as scenario files name it (`dropout`, `blocked`, `multipath`,
    /// `carrier-slip`, `reference-loss`, `temperature-step`, `temperature-drift`).
    pub fn kind(&self) -> &'static str {
        match self {
            Fault::Dropout { .. } => "dropout",
            Fault::BlockedLineOfSight { .. } => "blocked",
            Fault::Multipath { .. } => "multipath",
            Fault::CarrierSlip { .. } => "carrier-slip",
            Fault::ReferenceLoss { .. } => "reference-loss",
            Fault::TemperatureStep { .. } => "temperature-step",
            Fault::TemperatureDrift { .. } => "temperature-drift",
        }
    }

    /// One line saying what the fault does (microphones numbered from 1).
    pub fn describe(&self) -> String {
        let mics = |mask: u64| {
            (0..64)
                .filter(|i| mask & (1 << i) != 0)
                .map(|i| (i + 1).to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        match *self {
            Fault::Dropout { mic, from_s, to_s } => {
                format!("microphone {} silent from {from_s} s to {to_s} s", mic + 1)
            }
            Fault::BlockedLineOfSight {
                mics_mask,
                from_s,
                to_s,
            } => format!(
                "line of sight to microphone(s) {} blocked from {from_s} s to {to_s} s",
                mics(mics_mask)
            ),
            Fault::Multipath {
                mic,
                from_s,
                to_s,
                extra_tof_s,
            } => format!(
                "echo on microphone {}: TOF +{} us from {from_s} s to {to_s} s",
                mic + 1,
                extra_tof_s * 1e6
            ),
            Fault::CarrierSlip {
                mic,
                from_s,
                to_s,
                periods,
            } => format!(
                "microphone {} triggers {periods} carrier period(s) late from {from_s} s to {to_s} s",
                mic + 1
            ),
            Fault::ReferenceLoss { from_s, to_s } => {
                format!("reference sender(s) not received from {from_s} s to {to_s} s")
            }
            Fault::TemperatureStep { at_s, delta_c } => {
                format!("air temperature steps by {delta_c} K at {at_s} s")
            }
            Fault::TemperatureDrift {
                from_s,
                to_s,
                rate_c_per_s,
            } => format!("air temperature drifts {rate_c_per_s} K/s from {from_s} s to {to_s} s"),
        }
    }

    fn mic(&self) -> Option<usize> {
        match *self {
            Fault::Dropout { mic, .. }
            | Fault::Multipath { mic, .. }
            | Fault::CarrierSlip { mic, .. } => Some(mic),
            _ => None,
        }
    }
}

/// Readings affected so far, by fault kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct FaultCounts {
    /// Moving-sender and reference readings removed by dropouts.
    pub dropped: u64,
    /// Moving-sender readings blocked.
    pub blocked: u64,
    /// Moving-sender readings delayed by an echo.
    pub multipath: u64,
    /// Moving-sender readings slipped.
    pub slipped: u64,
    /// Slipped readings moved back by the slip recovery.
    pub slips_recovered: u64,
    /// Reference readings lost.
    pub reference_lost: u64,
    /// Moving-sender readings withheld from the EKF because their channel was excluded: its
    /// gate had rejected it `max_consecutive_rejections` times in a row while three or more
    /// other channels were accepted (a persistent echo, say), until its readings agree with
    /// the estimate again.
    pub withheld: u64,
}

/// The faults of a run, and whether the sensor recovers carrier slips from the filter's
/// prior (as the ranging hardware of Sec. 4.3.3 does before the filter sees a TOF).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultSchedule {
    /// The faults.
    pub faults: Vec<Fault>,
    /// Carrier period for slip recovery, s (`None`: readings go to the filter as they are,
    /// so slips meet only the innovation gate).
    pub slip_recovery_period_s: Option<f64>,
}

impl FaultSchedule {
    /// A schedule with slip recovery at the prototype's 40 kHz carrier.
    pub fn with_slip_recovery(faults: Vec<Fault>) -> Self {
        Self {
            faults,
            slip_recovery_period_s: Some(1.0 / CARRIER_FREQUENCY_HZ),
        }
    }

    /// Checks microphone indices against `n_mics` and the times and values for finiteness.
    ///
    /// # Errors
    /// [`OpenLoopError::OutOfRange`].
    pub fn validate(&self, n_mics: usize) -> OpenLoopResult<()> {
        for f in &self.faults {
            if let Some(m) = f.mic()
                && m >= n_mics
            {
                return Err(OpenLoopError::OutOfRange {
                    name: "fault microphone index",
                    value: m as f64,
                    accepted: "[0, n_mics)",
                });
            }
            let (a, b) = f.interval_s();
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return Err(OpenLoopError::OutOfRange {
                    name: "fault interval (from_s <= to_s, finite)",
                    value: a,
                    accepted: "finite, from <= to",
                });
            }
            let v = match *f {
                Fault::Multipath { extra_tof_s, .. } => extra_tof_s,
                Fault::TemperatureStep { delta_c, .. } => delta_c,
                Fault::TemperatureDrift { rate_c_per_s, .. } => rate_c_per_s,
                _ => 0.0,
            };
            if !v.is_finite() {
                return Err(OpenLoopError::OutOfRange {
                    name: "fault value",
                    value: v,
                    accepted: "finite",
                });
            }
        }
        if let Some(p) = self.slip_recovery_period_s
            && !(p.is_finite() && p > 0.0)
        {
            return Err(OpenLoopError::OutOfRange {
                name: "slip_recovery_period_s",
                value: p,
                accepted: "(0, inf) s",
            });
        }
        Ok(())
    }

    /// Temperature offset of the true air at `t_s` from the schedule's steps and drifts, K.
    pub fn temperature_offset_c(&self, t_s: f64) -> f64 {
        self.faults
            .iter()
            .map(|f| match *f {
                Fault::TemperatureStep { at_s, delta_c } if t_s >= at_s => delta_c,
                Fault::TemperatureDrift {
                    from_s,
                    to_s,
                    rate_c_per_s,
                } => rate_c_per_s * (t_s.min(to_s) - from_s).max(0.0),
                _ => 0.0,
            })
            .sum()
    }

    /// The true atmosphere at `t_s`: `base` with its reference-height temperature (from
    /// `n_r` by (1.4)) raised by [`FaultSchedule::temperature_offset_c`]; `n_grad` kept.
    pub fn atmosphere_at(&self, t_s: f64, base: &InverseSpeedModel) -> InverseSpeedModel {
        let dt = self.temperature_offset_c(t_s);
        if dt == 0.0 {
            return *base;
        }
        let c = 1.0 / base.n_r_s_per_m;
        let theta = 273.0 * ((c / C0_M_PER_S).powi(2) - 1.0);
        match sound_speed_from_temperature(theta + dt) {
            Ok(c_new) => InverseSpeedModel {
                n_r_s_per_m: 1.0 / c_new,
                ..*base
            },
            Err(_) => *base,
        }
    }

    /// The moving sender's reading of microphone `mic` at `t_s` after the faults.
    pub fn apply_moving(
        &self,
        t_s: f64,
        mic: usize,
        tof_s: Option<f64>,
        counts: &mut FaultCounts,
    ) -> Option<f64> {
        let mut tof = tof_s?;
        let within = |a: f64, b: f64| t_s >= a && t_s < b;
        for f in &self.faults {
            match *f {
                Fault::Dropout {
                    mic: m,
                    from_s,
                    to_s,
                } if m == mic && within(from_s, to_s) => {
                    counts.dropped += 1;
                    return None;
                }
                Fault::BlockedLineOfSight {
                    mics_mask,
                    from_s,
                    to_s,
                } if mic < 64 && mics_mask & (1 << mic) != 0 && within(from_s, to_s) => {
                    counts.blocked += 1;
                    return None;
                }
                Fault::Multipath {
                    mic: m,
                    from_s,
                    to_s,
                    extra_tof_s,
                } if m == mic && within(from_s, to_s) => {
                    counts.multipath += 1;
                    tof += extra_tof_s;
                }
                Fault::CarrierSlip {
                    mic: m,
                    from_s,
                    to_s,
                    periods,
                } if m == mic && within(from_s, to_s) => {
                    counts.slipped += 1;
                    tof += periods as f64 / CARRIER_FREQUENCY_HZ;
                }
                _ => {}
            }
        }
        Some(tof)
    }

    /// A reference reading of microphone `mic` at `t_s` after the faults.
    pub fn apply_reference(
        &self,
        t_s: f64,
        mic: usize,
        tof_s: Option<f64>,
        counts: &mut FaultCounts,
    ) -> Option<f64> {
        tof_s?;
        let within = |a: f64, b: f64| t_s >= a && t_s < b;
        for f in &self.faults {
            match *f {
                Fault::Dropout {
                    mic: m,
                    from_s,
                    to_s,
                } if m == mic && within(from_s, to_s) => {
                    counts.dropped += 1;
                    return None;
                }
                Fault::ReferenceLoss { from_s, to_s } if within(from_s, to_s) => {
                    counts.reference_lost += 1;
                    return None;
                }
                _ => {}
            }
        }
        tof_s
    }

    /// Slip recovery of one reading against the filter's predicted TOF `prior_tof_s` with
    /// the STD `prior_std_s` of a reading's difference from it (Sec. 4.3.3), by
    /// [`guarded_slip_correction`]: a plausible slip is moved back by whole carrier
    /// periods and counted, anything else (an echo, a prior too uncertain) is left as read
    /// for the EKF's gate.
    pub fn recover_slip(
        &self,
        tof_s: f64,
        prior_tof_s: f64,
        prior_std_s: f64,
        counts: &mut FaultCounts,
    ) -> f64 {
        match self.slip_recovery_period_s {
            Some(p) => {
                let (v, k) = guarded_slip_correction(tof_s, p, prior_tof_s, prior_std_s);
                if k != 0 {
                    counts.slips_recovered += 1;
                }
                v
            }
            None => tof_s,
        }
    }
}

pub use ultrapose_acoustics::hardware::{
    MAX_SLIP_PERIODS, SLIP_PRIOR_MAX_STD_PERIODS, SLIP_RESIDUAL_MAX_STDS,
};

/// Carrier-slip correction of one reading `tof_s` against a prior TOF `prior_tof_s` whose
/// difference from a good reading has the STD `prior_std_s` (carrier period `period_s`, all
/// in s): `(tof, periods added)`, the reading moved by the whole number of periods `k` that
/// brings it nearest the prior, only when
///
/// * the prior is good enough: `prior_std_s <= SLIP_PRIOR_MAX_STD_PERIODS * period_s`,
/// * the slip is plausible: `|k| <= MAX_SLIP_PERIODS`,
/// * the corrected reading agrees with the prior:
///   `|tof + k period - prior| <= SLIP_RESIDUAL_MAX_STDS * prior_std_s`;
///
/// otherwise the reading is returned as read (`k = 0`), an outlier for the filter's gate.
/// Non-finite inputs or a non-positive period: as read.
///
/// The rule is [`ultrapose_acoustics::hardware::slip_periods`], the one `ultrapose track`
/// applies to counter readings (`ultrapose_ingest::counts::CountConverter::convert_guarded`,
/// with `Tracker::predicted_tof_with_std_s` as the prior).
pub fn guarded_slip_correction(
    tof_s: f64,
    period_s: f64,
    prior_tof_s: f64,
    prior_std_s: f64,
) -> (f64, i64) {
    if !(period_s.is_finite() && period_s > 0.0 && tof_s.is_finite()) {
        return (tof_s, 0);
    }
    let k = ultrapose_acoustics::hardware::slip_periods(
        (prior_tof_s - tof_s) / period_s,
        prior_std_s / period_s,
    );
    (tof_s + k as f64 * period_s, k)
}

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
}

impl FaultRun {
    /// One line of a summary table.
    pub fn table_row(&self) -> String {
        format!(
            "{:<34} before rms {:.3} max {:.3} | during rms {:.3} max {:.3} | after rms {:.3} max {:.3} mm | rejected {} missing {} reacquired {} | {:?}",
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
            self.counts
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
) -> OpenLoopResult<FaultRun> {
    crate::open_loop::check(config)?;
    let path = crate::open_loop::path(config)?;
    let qa = crate::open_loop::qa_for(config, &path)?;
    let mut sc = crate::open_loop::sensor_config(config, qa, config.compensated)?;
    adjust(&mut sc);
    let mut sensor = UltrasoundSensor::new(sc)?;
    sensor.set_fault_schedule(schedule.clone())?;
    let (mut before, mut during, mut after) =
        (Window::default(), Window::default(), Window::default());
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
    fn over(series: &crate::engine::TimeSeries, from_s: f64, to_s: f64, ts: f64) -> Self {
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
    series: &crate::engine::TimeSeries,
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

/// Consecutive readings of an excluded channel that must agree with the estimate (within
/// the EKF's gate) before it is used again: the value of
/// `ultrapose_estimation::tracking::READMIT_SAMPLES`.
pub const READMIT_SAMPLES: u32 = 3;

/// Exclusion of a channel whose readings the EKF's gate keeps rejecting while three or more
/// other channels update the filter, as `ultrapose track`'s tracker does
/// (`ultrapose_estimation::tracking::Tracker`, "Faulty channels"; its drop-one checks with
/// five or more microphones are not replicated): without it, the EKF re-acquires the channel
/// after `max_consecutive_rejections` rejections and follows a persistent echo (a 3 s echo of
/// 375 us on one of four microphones: 100 mm). An excluded channel's readings are withheld
/// from the EKF (missing) until [`READMIT_SAMPLES`] in a row agree with the estimate.
///
/// Preallocated: the per-sample calls do not allocate.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct ChannelExclusion {
    excluded: Vec<bool>,
    agree_run: Vec<u32>,
    /// The readings withheld at the current sample.
    withheld: Vec<Option<f64>>,
}

impl ChannelExclusion {
    /// State for `channels` channels, none excluded.
    pub(crate) fn new(channels: usize) -> Self {
        Self {
            excluded: vec![false; channels],
            agree_run: vec![0; channels],
            withheld: vec![None; channels],
        }
    }

    /// Before the EKF's step: moves the readings of excluded channels out of `tof_s`
    /// (counted in `counts.withheld`).
    pub(crate) fn withhold(&mut self, tof_s: &mut [Option<f64>], counts: &mut FaultCounts) {
        for ((t, w), &e) in tof_s.iter_mut().zip(&mut self.withheld).zip(&self.excluded) {
            *w = if e { t.take() } else { None };
            if w.is_some() {
                counts.withheld += 1;
            }
        }
    }

    /// After the EKF's step on `tof_s` (what it was given) with the per-channel consecutive
    /// gate rejections `rejections` (the EKF's, after the step): an excluded channel whose
    /// withheld reading agrees with the estimate (`agrees(channel, reading)`) for
    /// [`READMIT_SAMPLES`] samples in a row is readmitted; a channel with a reading that
    /// has been rejected `max_rejections` times in a row (the next rejection would
    /// re-acquire it) while three or more others were accepted at this sample is excluded.
    pub(crate) fn update(
        &mut self,
        tof_s: &[Option<f64>],
        rejections: &[u32],
        max_rejections: u32,
        mut agrees: impl FnMut(usize, f64) -> bool,
    ) {
        for i in 0..self.excluded.len() {
            if !self.excluded[i] {
                continue;
            }
            let Some(z) = self.withheld[i] else {
                continue;
            };
            if agrees(i, z) {
                self.agree_run[i] += 1;
                if self.agree_run[i] >= READMIT_SAMPLES {
                    self.excluded[i] = false;
                    self.agree_run[i] = 0;
                }
            } else {
                self.agree_run[i] = 0;
            }
        }
        let accepted = |j: usize| tof_s[j].is_some() && rejections.get(j) == Some(&0);
        let n_accepted = (0..tof_s.len()).filter(|&j| accepted(j)).count();
        for (i, (t, (e, run))) in tof_s
            .iter()
            .zip(self.excluded.iter_mut().zip(&mut self.agree_run))
            .enumerate()
        {
            if t.is_some()
                && rejections.get(i).is_some_and(|&r| r >= max_rejections)
                && n_accepted >= 3
            {
                *e = true;
                *run = 0;
            }
        }
    }

    /// Whether channel `i` is excluded.
    #[cfg(test)]
    pub(crate) fn is_excluded(&self, i: usize) -> bool {
        self.excluded.get(i).copied().unwrap_or(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 25e-6;

    #[test]
    fn guarded_slip_correction_moves_only_plausible_slips() {
        let prior = 3.0e-3;
        let sd = 0.3e-6;
        // Slips of 1, 2 and 5 periods (with 0.4 us of noise): moved back.
        for k in [1i64, 2, 5, -1] {
            let (v, n) = guarded_slip_correction(prior + 0.4e-6 + k as f64 * T, T, prior, sd);
            assert_eq!(n, -k);
            assert!((v - prior - 0.4e-6).abs() < 1e-12);
        }
        // Six periods: beyond a slip, as read.
        let r = prior + 6.0 * T;
        assert_eq!(guarded_slip_correction(r, T, prior, sd), (r, 0));
        // An echo of half a period (either side of the rounding) and of 14.8 periods: as read.
        for e in [12.4e-6, 12.5e-6, 12.6e-6, 370e-6, 375e-6] {
            let r = prior + e;
            assert_eq!(guarded_slip_correction(r, T, prior, sd), (r, 0), "{e}");
        }
        // A prior too uncertain (STD above T/6 = 4.17 us): as read, even a clean slip.
        let r = prior + T;
        assert_eq!(guarded_slip_correction(r, T, prior, 4.3e-6), (r, 0));
        assert_eq!(guarded_slip_correction(r, T, prior, 4.1e-6).1, -1);
        // Non-finite prior: as read.
        assert_eq!(guarded_slip_correction(r, T, f64::NAN, sd), (r, 0));
    }

    #[test]
    fn a_channel_gated_while_three_others_agree_is_excluded_and_readmitted() {
        let mut ex = ChannelExclusion::new(4);
        let mut counts = FaultCounts::default();
        let mut tof = [Some(1.0), Some(1.0), Some(1.0), Some(1.0)];
        // Rejected 24 times: not yet.
        ex.update(&tof, &[24, 0, 0, 0], 25, |_, _| false);
        assert!(!ex.is_excluded(0));
        // Only two others accepted: the filter cannot check it.
        ex.update(&tof, &[25, 0, 0, 3], 25, |_, _| false);
        assert!(!ex.is_excluded(0));
        ex.update(&tof, &[25, 0, 0, 0], 25, |_, _| false);
        assert!(ex.is_excluded(0));
        // Withheld while excluded; readmitted after three agreeing readings in a row.
        for (n, agree) in [(1, true), (2, false), (3, true), (4, true)] {
            ex.withhold(&mut tof, &mut counts);
            assert_eq!(tof[0], None);
            assert_eq!(counts.withheld, n);
            ex.update(&tof, &[25, 0, 0, 0], 25, |_, _| agree);
            assert!(ex.is_excluded(0));
            tof[0] = Some(1.0);
        }
        ex.withhold(&mut tof, &mut counts);
        ex.update(&tof, &[25, 0, 0, 0], 25, |_, _| true);
        assert!(!ex.is_excluded(0));
        tof[0] = Some(1.0);
        ex.withhold(&mut tof, &mut counts);
        assert_eq!(tof[0], Some(1.0));
    }
}
