//! Calibration rows from a recorded run (thesis Sec. 7.3), as the simulated run makes them:
//!
//! 1. the stand-stills are the intervals in which the joints did not move
//!    (`ultrapose_sim::stand_still`); the first `settle_s` seconds of each are discarded;
//! 2. each channel's readings in a stand-still's window are averaged after a median / MAD gate
//!    (echoes and wrong detections are left out and counted); counter readings are first
//!    freed of carrier slips against the window's median;
//! 3. the position is fixed from the averages with the reference sender's correction and the
//!    covariance of the dwell average under the noise model
//!    (`ultrapose_sim::robot_calibration::fix_stand_still_with`); a stand-still whose
//!    averages disagree (chi-square p-value below 1e-6) is refitted without the microphone
//!    that explains it ([`fix_with_drop_one`](super::fix_with_drop_one));
//! 4. the fix is compared with the nominal forward kinematics of the stand-still's joints: a
//!    fix farther than the nominal tolerance (50 mm) from it, or a window whose readings
//!    move by more than that range (the sender was at two places), gives no row; when most
//!    stand-stills are refused the run is misaligned and no row is given.
//!
//! Limitation (counter input): a reading off by a whole number of carrier periods (25 us) is
//! a slip and is corrected; an echo delayed by nearly a whole number of periods (within the
//! gate, about 5 sd of the readings) is corrected like one and averaged in. TOF input has no
//! such ambiguity.

use nalgebra::Point3;
use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD};
use ultrapose_ingest::{CountConverter, SkipCounts, ValueKind};
use ultrapose_kinematics::Puma600;
use ultrapose_kinematics::calibration::Observation;
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, CalibrationRobot, ChannelAverage, RobotPlan,
    StandStillAverages,
};
use ultrapose_sim::stand_still::{
    StandStillOptions, find_stand_stills, outliers_at_an_end, robust_mean,
};
use ultrapose_turbulence::realize::NoiseSet;

use super::collect::{Buffers, Collect, Routing, drift_within_window, free_of_slips};
use super::diagnosis::{by_stand_still, match_plan, offset_diagnosis, plan_mismatches};
use super::fix::fix_with_drop_one;
use super::joint_log::JointLog;
use super::plan::check_reference_mode;
use super::report::{
    DRIFT_WARNING_S, GATED_SHARE_WARNING, ReferenceAtmosphere, RowStatus, StandStillReport,
};
use super::warnings::{RowsWarning, far_what};
use crate::calibration_error::CalibrationError;
use crate::description::Installation;
use crate::error::{InstallationError, Result};
use crate::tracking::{Measurements, channel_microphones};

/// The settings of turning a recorded run into rows.
#[derive(Debug, Clone, PartialEq)]
pub struct RowsOptions {
    /// Finding the stand-stills and gating their readings (tolerance, shortest stand-still,
    /// settling time).
    pub stand_still: StandStillOptions,
    /// A fix farther than this from the nominal forward kinematics of its joints, or a window
    /// whose readings move by more than this range, gives no row, m, in (0, 1].
    pub nominal_tolerance_m: f64,
    /// How the reference senders are used.
    pub atmosphere: AtmosphereHandling,
    /// The noise set (Table 8.3) of the rows' covariance, unless the installation has a room
    /// noise model.
    pub noise: NoiseSet,
    /// The moving sender's name (default: the first sender that is not a reference).
    pub sender: Option<String>,
}

impl Default for RowsOptions {
    /// A joint tolerance of 0.005 deg, stand-stills of at least 5 s with 2 s of settling,
    /// 50 mm, kriging, NC1.
    fn default() -> Self {
        Self {
            stand_still: StandStillOptions {
                tolerance_rad: 0.005f64.to_radians(),
                min_dwell_s: 5.0,
                settle_s: 2.0,
                ..StandStillOptions::default()
            },
            nominal_tolerance_m: 0.05,
            atmosphere: AtmosphereHandling::ReferenceKriging,
            noise: NoiseSet::NC1,
            sender: None,
        }
    }
}

impl RowsOptions {
    /// Checks every value (see the fields): `nominal_tolerance_m` in (0, 1] m and the
    /// stand-still options' ranges ([`StandStillOptions::validate`]). Made by
    /// [`rows_from_recording`] and [`rows_from_recording_of`] before they read anything.
    ///
    /// # Errors
    /// [`InstallationError::OptionOutOfRange`] naming the field
    /// (`RowsOptions::nominal_tolerance_m`, `RowsOptions::stand_still.settle_s`, ...), the
    /// value and the accepted range.
    pub fn validate(&self) -> Result<()> {
        let t = self.nominal_tolerance_m;
        if !(t.is_finite() && t > 0.0 && t <= 1.0) {
            return Err(InstallationError::OptionOutOfRange {
                option: "RowsOptions::nominal_tolerance_m",
                value: t.to_string(),
                accepted: "(0, 1] m".into(),
                note: "",
            });
        }
        self.stand_still
            .validate()
            .map_err(|error| self.stand_still_error(error))
    }

    /// The stand-still options' refusal `error` as an error naming this struct's field.
    fn stand_still_error(&self, error: ultrapose_sim::SimError) -> InstallationError {
        let s = &self.stand_still;
        let located = match &error {
            ultrapose_sim::SimError::InvalidStandStill { field, message } => {
                let option = match field.as_str() {
                    "tolerance_rad" => {
                        Some(("RowsOptions::stand_still.tolerance_rad", s.tolerance_rad))
                    }
                    "settle_s" => Some(("RowsOptions::stand_still.settle_s", s.settle_s)),
                    "min_dwell_s" => Some(("RowsOptions::stand_still.min_dwell_s", s.min_dwell_s)),
                    "max_gap_s" => Some(("RowsOptions::stand_still.max_gap_s", s.max_gap_s)),
                    "gate_mad" => Some(("RowsOptions::stand_still.gate_mad", s.gate_mad)),
                    "gate_floor_s" => {
                        Some(("RowsOptions::stand_still.gate_floor_s", s.gate_floor_s))
                    }
                    _ => None,
                };
                let accepted = message
                    .split_once("accepted range ")
                    .map(|(_, r)| r.to_string());
                option.zip(accepted)
            }
            _ => None,
        };
        match located {
            Some(((option, value), accepted)) => InstallationError::OptionOutOfRange {
                option,
                value: value.to_string(),
                accepted,
                note: "",
            },
            None => CalibrationError::StandStills {
                file: "RowsOptions::stand_still".into(),
                error: Box::new(error),
            }
            .into(),
        }
    }

    /// The nominal tolerance in mm, as messages give it.
    fn tolerance_mm(&self) -> f64 {
        (self.nominal_tolerance_m * 1e12).round() / 1e9
    }
}

/// The rows of a recorded run and what the run showed.
#[derive(Debug, Clone)]
pub struct CalibrationRows {
    /// One row per stand-still that gave one (joints, fix, covariance), for the fit.
    pub rows: Vec<Observation>,
    /// Every stand-still found, with or without a row.
    pub stand_stills: Vec<StandStillReport>,
    /// Records of the moving sender outside every stand-still window.
    pub moving_records_outside: u64,
    /// Records of senders that are neither the moving one nor a reference.
    pub other_sender_records: u64,
    /// Records the recording's reader skipped.
    pub skipped: SkipCounts,
    /// In the reference modes: the atmosphere the reference sender shows (mean over the
    /// rows) against `MICS.toml`'s.
    pub reference_atmosphere: Option<ReferenceAtmosphere>,
    /// Warnings about single stand-stills (as many as the joint log has stand-stills).
    pub stand_still_warnings: Vec<RowsWarning>,
    /// Warnings about the run.
    pub warnings: Vec<RowsWarning>,
}

/// Calibration rows from a recorded run on `installation`: the readings of `recording` (any
/// `ultrapose_ingest::MeasurementSource`) and, for prototype files, the reference sender's
/// `reference_recording`; the stand-stills of `joints`; with `plan`, each stand-still is
/// matched to its pose (module docs).
///
/// # Errors
/// [`CalibrationError::NeedsReference`] (a reference mode without reference senders),
/// [`InstallationError::ReferenceRecordingWithoutReferences`], the recording's and the
/// channels' errors, [`CalibrationError::NoStandStill`], [`CalibrationError::Misaligned`],
/// [`CalibrationError::NoReadingInStandStills`], [`CalibrationError::NoRows`].
pub fn rows_from_recording(
    installation: &Installation,
    recording: Measurements<'_>,
    reference_recording: Option<Measurements<'_>>,
    joints: &JointLog,
    plan: Option<&CalibrationPlan>,
    options: &RowsOptions,
) -> Result<CalibrationRows> {
    let plan = plan.map(|p| RobotPlan::from(p.clone()));
    rows_from_recording_of(
        &CalibrationRobot::Puma600(Puma600::nominal()),
        installation,
        recording,
        reference_recording,
        joints,
        plan.as_ref(),
        options,
    )
}

/// [`rows_from_recording`] for any robot: the joint log of `robot`'s joints
/// ([`JointLog::read_for`]), each fix compared with `robot`'s nominal tool position at its
/// stand-still's joints, and with `plan` (poses of `robot`'s joints) each stand-still matched
/// to its pose.
///
/// # Errors
/// As [`rows_from_recording`]; a joint log of another joint count than `robot`'s
/// ([`CalibrationError::Simulation`], naming the robot's kinematics error).
pub fn rows_from_recording_of(
    robot: &CalibrationRobot,
    installation: &Installation,
    mut recording: Measurements<'_>,
    reference_recording: Option<Measurements<'_>>,
    joints: &JointLog,
    plan: Option<&RobotPlan>,
    options: &RowsOptions,
) -> Result<CalibrationRows> {
    options.validate()?;
    check_reference_mode(
        installation.references.is_some(),
        options.atmosphere,
        "this run",
        "give its reference senders (Installation::references, from a REF.toml)",
    )?;
    let mics = &installation.microphones;
    let refs = installation.references.as_ref();
    let layout =
        installation.calibration_layout(options.noise, installation.microphone_centroid())?;
    let room = layout.room_noise.clone();
    let ss = &options.stand_still;
    let stills =
        find_stand_stills(&joints.samples, ss).map_err(|error| CalibrationError::StandStills {
            file: joints.file.clone(),
            error: Box::new(error),
        })?;
    if stills.is_empty() {
        let span = joints
            .samples
            .first()
            .zip(joints.samples.last())
            .map(|(f, l)| format!(" over {} s to {} s", f.time_s, l.time_s))
            .unwrap_or_default();
        return Err(CalibrationError::NoStandStill {
            file: joints.file.clone(),
            samples: joints.samples.len(),
            span,
            tolerance_deg: (ss.tolerance_rad.to_degrees() * 1e9).round() / 1e9,
            min_dwell_s: ss.min_dwell_s,
        }
        .into());
    }

    let m = mics.names.len();
    let nref = refs.map_or(0, |r| r.names.len());
    let mut buffers: Vec<Buffers> = stills
        .iter()
        .map(|_| Buffers {
            values: vec![Vec::new(); m * (1 + nref)],
        })
        .collect();
    let hd = mics.model.hardware_delay_s();
    let converter =
        CountConverter::prototype(hd).map_err(|error| InstallationError::Input { error })?;
    let mut collect = Collect {
        stills: &stills,
        buffers: &mut buffers,
        m,
        stored: 0,
        moving_outside: 0,
        other_senders: 0,
        moving: None,
        kind: ValueKind::TofS,
    };
    let channel_mic = channel_microphones(
        recording.source.as_ref(),
        mics,
        &installation.mics_file,
        recording.format,
    )?;
    collect.read(
        recording.source.as_mut(),
        &Routing {
            channel_mic: &channel_mic,
            refs,
            sender: options.sender.as_deref(),
            hardware_delay_s: hd,
            reference: None,
        },
    )?;
    let skipped = *recording.source.skipped();
    if let Some(mut r) = reference_recording {
        if refs.is_none() {
            return Err(InstallationError::ReferenceRecordingWithoutReferences);
        }
        let channel_mic =
            channel_microphones(r.source.as_ref(), mics, &installation.mics_file, r.format)?;
        collect.read(
            r.source.as_mut(),
            &Routing {
                channel_mic: &channel_mic,
                refs,
                sender: None,
                hardware_delay_s: hd,
                reference: Some(0),
            },
        )?;
    }
    let kind = collect.kind;
    let (moving_outside, other_senders) = (collect.moving_outside, collect.other_senders);

    let tolerance_mm = options.tolerance_mm();
    let nominal_tolerance_m = options.nominal_tolerance_m;
    let mut warnings = Vec::new();
    // One per stand-still (a dropped microphone, no row).
    let mut still_warnings: Vec<RowsWarning> = Vec::new();
    let mut rows = Vec::new();
    let mut reports = Vec::new();
    let plan_match = plan.map(|p| match_plan(&p.poses, &stills));
    // Signs of trouble collected over the stand-stills, warned about once each.
    let (mut drifting, mut gated) = (Vec::<(usize, String)>::new(), Vec::<(usize, String)>::new());
    let mut unchecked = Vec::new();
    let mut at_an_end: Vec<(usize, &str)> = Vec::new();
    let mut atmospheres: Vec<(f64, f64)> = Vec::new();
    // Stand-stills whose averages disagree (chi-square p-value below 1e-6).
    let mut disagree: Vec<String> = Vec::new();
    // Stand-stills refused against the nominal kinematics: (k, why), and for each fix that is
    // far from its own joints' nominal position the stand-still whose nominal position is
    // nearest to it.
    let mut far: Vec<(usize, String, Option<usize>)> = Vec::new();
    let nominal_positions: Vec<Point3<f64>> = stills
        .iter()
        .map(|s| robot.position(&s.q_rad))
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| CalibrationError::Simulation(Box::new(e)))?;
    let range_tolerance_s = nominal_tolerance_m * layout.atmosphere.n_r_s_per_m;
    for (k, (still, buf)) in stills.iter().zip(&mut buffers).enumerate() {
        let mut largest_drift: Option<(usize, f64)> = None;
        let mut report = StandStillReport {
            index: k,
            start_s: still.start_s,
            end_s: still.end_s,
            window_s: still.window_s(),
            q_rad: still.q_rad.clone(),
            plan_pose: plan_match.as_ref().and_then(|m| m[k]),
            readings: vec![0; m],
            rejected: vec![0; m],
            carrier_slips: vec![0; m],
            reference_readings: 0,
            status: RowStatus::Row,
            position_m: None,
            std_m: None,
            chi_square: None,
            degrees_of_freedom: None,
            p_value: None,
            dropped_microphone: None,
        };
        let mut averages = StandStillAverages {
            window_s: still.window_s(),
            moving: vec![None; m],
            reference: vec![None; m * nref],
        };
        for (slot, values) in buf.values.iter_mut().enumerate() {
            let slips = if kind == ValueKind::Counts {
                free_of_slips(values, &converter)
            } else {
                0
            };
            if slot < m
                && let Some(d) = drift_within_window(values)
                && d.abs() > DRIFT_WARNING_S
            {
                drifting.push((k, format!("{} {:+.1} us", mics.names[slot], d * 1e6)));
                if largest_drift.is_none_or(|(_, l)| d.abs() > l.abs()) {
                    largest_drift = Some((slot, d));
                }
            }
            let ordered = (slot < m).then(|| values.clone());
            let Some(mean) = robust_mean(values, ss) else {
                continue;
            };
            let avg = ChannelAverage {
                tof_s: mean.mean_s,
                readings: mean.used,
            };
            if let Some(end) = ordered
                .as_deref()
                .and_then(|o| outliers_at_an_end(o, &mean))
            {
                at_an_end.push((k, end));
            }
            if slot < m
                && mean.rejected as f64 > GATED_SHARE_WARNING * (mean.used + mean.rejected) as f64
            {
                gated.push((
                    k,
                    format!(
                        "{} {:.0} %",
                        mics.names[slot],
                        100.0 * mean.rejected as f64 / (mean.used + mean.rejected) as f64
                    ),
                ));
            }
            if slot < m {
                report.readings[slot] = mean.used;
                report.rejected[slot] = mean.rejected;
                report.carrier_slips[slot] = slips;
                averages.moving[slot] = Some(avg);
            } else {
                report.reference_readings += mean.used;
                averages.reference[slot - m] = Some(avg);
            }
            values.clear();
            values.shrink_to_fit();
        }
        let prior = nominal_positions[k];
        if let Some((i, d)) = largest_drift.filter(|(_, d)| d.abs() > range_tolerance_s) {
            // The readings of one window at two places: the gate would average one of them
            // (the majority), which need not be this stand-still's.
            let range_mm = d.abs() / layout.atmosphere.n_r_s_per_m * 1e3;
            report.status = RowStatus::NoRow(format!(
                "its readings move within the window (microphone {} by {:+.1} us, {range_mm:.0} mm \
                 of range, above the nominal tolerance {tolerance_mm} mm (RowsOptions::nominal_tolerance_m)): the window holds \
                 readings of two places",
                mics.names[i],
                d * 1e6,
            ));
            far.push((
                k,
                format!("{k} (readings move {range_mm:.0} mm within the window)"),
                None,
            ));
            reports.push(report);
            continue;
        }
        match fix_with_drop_one(
            &layout,
            options.atmosphere,
            &averages,
            &prior,
            room.as_ref(),
            nominal_tolerance_m,
        ) {
            Ok((fix, _)) if (fix.position_m - prior).norm() > nominal_tolerance_m => {
                let distance = (fix.position_m - prior).norm();
                let nearest = nominal_positions
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != k)
                    .map(|(j, p)| (j, (fix.position_m - p).norm()))
                    .filter(|(_, d)| *d <= nominal_tolerance_m)
                    .min_by(|x, y| x.1.total_cmp(&y.1))
                    .map(|(j, _)| j);
                report.position_m = Some([fix.position_m.x, fix.position_m.y, fix.position_m.z]);
                report.status = RowStatus::NoRow(format!(
                    "the fix ({:.1}, {:.1}, {:.1}) mm is {:.1} mm from the nominal position of \
                     its joints ({:.1}, {:.1}, {:.1}) mm, above the nominal tolerance \
                     {tolerance_mm} mm (RowsOptions::nominal_tolerance_m){}",
                    fix.position_m.x * 1e3,
                    fix.position_m.y * 1e3,
                    fix.position_m.z * 1e3,
                    distance * 1e3,
                    prior.x * 1e3,
                    prior.y * 1e3,
                    prior.z * 1e3,
                    nearest.map_or(String::new(), |j| format!(
                        "; it is at stand-still {j}'s nominal position"
                    ))
                ));
                far.push((
                    k,
                    match nearest {
                        Some(j) => format!("{k} ({:.0} mm off; at {j}'s)", distance * 1e3),
                        None => format!("{k} ({:.0} mm off)", distance * 1e3),
                    },
                    nearest,
                ));
            }
            Ok((fix, dropped)) => {
                let test = ChiSquareTest::new(fix.chi_square, fix.degrees_of_freedom);
                let c = fix.covariance_m2;
                report.position_m = Some([fix.position_m.x, fix.position_m.y, fix.position_m.z]);
                report.std_m = Some([c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt()]);
                report.chi_square = Some(fix.chi_square);
                report.degrees_of_freedom = Some(fix.degrees_of_freedom);
                report.p_value = test.map(|t| t.p_value);
                report.dropped_microphone = dropped;
                if let Some(i) = dropped {
                    still_warnings.push(RowsWarning::DroppedMicrophone {
                        stand_still: k,
                        start_s: still.start_s,
                        end_s: still.end_s,
                        microphone: mics.names[i].clone(),
                    });
                }
                if fix.microphones.len() == 3 && m > 3 {
                    let silent: Vec<&str> = (0..m)
                        .filter(|i| !fix.microphones.contains(i))
                        .map(|i| mics.names[i].as_str())
                        .collect();
                    unchecked.push(format!("{k} (without {})", silent.join(", ")));
                }
                if test.is_some_and(|t| t.p_value < P_VALUE_THRESHOLD) {
                    disagree.push(format!(
                        "{k} (chi-square {:.1} on {} dof)",
                        fix.chi_square, fix.degrees_of_freedom
                    ));
                }
                report.status = RowStatus::Row;
                atmospheres.push((fix.n_r_s_per_m, fix.n_grad_s_per_m2));
                rows.push(Observation::new(
                    still.q_rad.to_vec(),
                    fix.position_m,
                    fix.covariance_m2,
                ));
            }
            Err(e) => {
                let heard = report.readings.iter().filter(|n| **n > 0).count();
                still_warnings.push(RowsWarning::NoRow {
                    stand_still: k,
                    start_s: still.start_s,
                    end_s: still.end_s,
                    reason: e.to_string(),
                    heard_nothing: heard == 0,
                });
                report.status = RowStatus::NoRow(e.to_string());
            }
        }
        reports.push(report);
    }
    if !far.is_empty() {
        let list: Vec<String> = far.iter().map(|(_, short, _)| short.clone()).collect();
        let diagnosis = offset_diagnosis(&far, &stills);
        // Most stand-stills at the wrong place: the run is misaligned, and the few rows
        // left are not to be trusted either.
        if 2 * far.len() > stills.len() {
            return Err(CalibrationError::Misaligned {
                far: far.len(),
                stand_stills: stills.len(),
                list: super::diagnosis::short_list(&list),
                what: far_what(tolerance_mm),
                diagnosis,
            }
            .into());
        }
        warnings.push(RowsWarning::FarFromNominal {
            list,
            tolerance_mm,
            diagnosis,
        });
    }
    if !disagree.is_empty() {
        warnings.push(RowsWarning::Disagree {
            list: disagree,
            atmosphere: options.atmosphere,
        });
    }
    let reference_atmosphere =
        (options.atmosphere != AtmosphereHandling::Known && !atmospheres.is_empty()).then(|| {
            let n = atmospheres.len() as f64;
            let n_r = atmospheres.iter().map(|x| x.0).sum::<f64>() / n;
            let n_grad = atmospheres.iter().map(|x| x.1).sum::<f64>() / n;
            let prior = layout.atmosphere;
            ReferenceAtmosphere {
                reference_m: prior.reference_m.coords.into(),
                n_r_s_per_m: n_r,
                n_grad_s_per_m2: n_grad,
                sound_speed_m_per_s: 1.0 / n_r,
                mics_toml_n_r_s_per_m: prior.n_r_s_per_m,
                mics_toml_n_grad_s_per_m2: prior.n_grad_s_per_m2,
                mics_toml_sound_speed_m_per_s: 1.0 / prior.n_r_s_per_m,
            }
        });
    if let Some(r) = reference_atmosphere.as_ref().filter(|r| r.differs()) {
        warnings.push(RowsWarning::AtmosphereOff {
            reference: r.clone(),
            mics_file: installation.mics_file.clone(),
            atmosphere: options.atmosphere,
        });
    }
    if !drifting.is_empty() {
        warnings.push(RowsWarning::Drifting {
            list: by_stand_still(&drifting),
        });
    }
    at_an_end.dedup();
    if !at_an_end.is_empty() {
        warnings.push(RowsWarning::OutliersAtAnEnd {
            list: at_an_end
                .iter()
                .map(|(k, e)| format!("{k} ({e})"))
                .collect(),
        });
    }
    if !gated.is_empty() {
        warnings.push(RowsWarning::Gated {
            list: by_stand_still(&gated),
        });
    }
    if !unchecked.is_empty() {
        warnings.push(RowsWarning::Unchecked { list: unchecked });
    }
    if let (Some(p), Some(matched)) = (plan, &plan_match) {
        let (unmatched, missing) = plan_mismatches(p.poses.len(), matched);
        if !unmatched.is_empty() {
            warnings.push(RowsWarning::UnmatchedStandStills {
                stand_stills: unmatched,
            });
        }
        if !missing.is_empty() {
            warnings.push(RowsWarning::MissingPoses { poses: missing });
        }
    }
    let total_readings: usize = reports
        .iter()
        .map(|r| r.readings.iter().sum::<usize>())
        .sum();
    if total_readings == 0 {
        return Err(CalibrationError::NoReadingInStandStills {
            source_name: recording.source_name().to_string(),
            stand_stills: stills.len(),
            joints_file: joints.file.clone(),
            start_s: stills[0].start_s,
            end_s: stills[stills.len() - 1].end_s,
        }
        .into());
    }
    if rows.is_empty() {
        return Err(CalibrationError::NoRows {
            stand_stills: stills.len(),
            joints_file: joints.file.clone(),
            reasons: still_warnings
                .iter()
                .chain(&warnings)
                .map(ToString::to_string)
                .collect(),
        }
        .into());
    }
    Ok(CalibrationRows {
        rows,
        stand_stills: reports,
        moving_records_outside: moving_outside,
        other_sender_records: other_senders,
        skipped,
        reference_atmosphere,
        stand_still_warnings: still_warnings,
        warnings,
    })
}
