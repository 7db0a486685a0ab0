//! [`TrackingRun`]: the per-record work of a tracking run and its diagnostics.

use std::sync::Arc;

use nalgebra::Point3;
use ultrapose_estimation::EstimationError;
use ultrapose_estimation::tracking::{
    InitFailure, TrackOutput, TrackStatus, Tracker, TrackerConfig, TrackerInput,
};
use ultrapose_ingest::counts::TofPrior;
use ultrapose_ingest::setup::{Mics, References};
use ultrapose_ingest::{
    ConvertedTof, CountConverter, Format, IngestError, MeasurementSource, Problem, SkipCounts,
    SlipRecovery, ValueKind,
};

use super::sample::{TrackFlag, TrackFlags, TrackedSample};
use super::summary::TrackSummary;
use super::{
    EARLY_CHECK_RECORDS, GATED_MIN_READINGS, GATED_SHARE_WARNING, JOINTS_INCONSISTENT_M, Joints,
    Measurements, TrackingOptions,
};
use crate::description::Installation;
use crate::error::{InstallationError, Result, TrackerBuildError};
use crate::text::round_step;
use crate::warnings::{NothingTracked, Readmission, StaleSince, TrackWarning};

/// The STD given to the prior of an excluded channel's counter readings, s: above the
/// largest that removes a slip, below the largest that unwraps the counter
/// (`ultrapose_ingest::counts`).
const EXCLUDED_PRIOR_STD_S: f64 = 1e-4;

/// Mean NIS per degree of freedom above which the innovations are reported as persistently
/// inconsistent (over at least [`NIS_MIN_LINES`] lines of 4 readings): a consistent filter
/// has 1, and the mean of 200 chi-square(4) values exceeds 1.5 with probability below 1e-6.
const NIS_WARNING: f64 = 3.0;
/// See [`NIS_WARNING`].
const NIS_MIN_LINES: u64 = 50;

/// Moving-sender time steps kept for the median (the first ones: bounded memory).
const MAX_TIME_STEPS: usize = 10_000;
/// Skipped (not advancing) samples above this share of the moving sender's samples, and at
/// least [`MIN_SUSPICIOUS_SAMPLES`] of them, get a sample-period warning.
const SKIPPED_SHARE_WARNING: f64 = 0.01;
/// See [`SKIPPED_SHARE_WARNING`]; also the least bridged ticks that get a warning.
const MIN_SUSPICIOUS_SAMPLES: u64 = 3;

/// The first line of a run flagged `mirror_ambiguous`.
#[derive(Clone, Copy)]
struct MirrorNote {
    line: u64,
    time_s: f64,
    position_m: Point3<f64>,
    mirror_m: Point3<f64>,
    /// Channels not used (missing or excluded), mask.
    unused: u64,
}

/// Source channel -> microphone of the installation: by position for prototype files
/// (receiver `k` is the `k`-th microphone; unconnected receivers ignored), by name
/// otherwise.
///
/// # Errors
/// A channel that is not a microphone: [`InstallationError::Ingest`] at its header place
/// (or [`InstallationError::UnknownChannel`] for a source without places);
/// [`InstallationError::TooManyMicrophones`] for a prototype file.
pub fn channel_microphones(
    source: &dyn MeasurementSource,
    mics: &Mics,
    mics_file: &str,
    format: Format,
) -> Result<Vec<Option<usize>>> {
    let channels = source.channels();
    let m = mics.names.len();
    Ok(if format == Format::Prototype {
        if m > channels.len() {
            return Err(InstallationError::TooManyMicrophones {
                mics_file: mics_file.to_string(),
                microphones: m,
                channels: channels.len(),
            });
        }
        // Receiver k is the k-th microphone; unconnected receivers ignored.
        (0..channels.len()).map(|k| (k < m).then_some(k)).collect()
    } else {
        let mut map = Vec::with_capacity(channels.len());
        for c in channels {
            let Some(i) = mics.names.iter().position(|n| n == c) else {
                let k = map.len();
                let place = source.channel_place(k);
                // CSV: an air temperature is the column temperature_c, last.
                let csv = format == Format::Csv;
                let accepted = format!(
                    "accepted: the microphone names {}{}",
                    mics.names.join(", "),
                    if csv {
                        ", and temperature_c as the last column for the air temperature"
                    } else {
                        ""
                    }
                );
                let Some(place) = place else {
                    return Err(InstallationError::UnknownChannel {
                        source_name: source.source_name().to_string(),
                        channel: c.clone(),
                        mics_file: mics_file.to_string(),
                        accepted,
                    });
                };
                return Err(IngestError::Header {
                    source_name: source.source_name().to_string(),
                    line: place.line,
                    column: place.column,
                    field: c.clone(),
                    message: format!(
                        "{} {c:?} is not a microphone of {mics_file}; {accepted}",
                        place.label
                    ),
                }
                .into());
            };
            map.push(Some(i));
        }
        map
    })
}

/// An input error: a record whose time equals the previous record's of the same sender
/// "repeats" it (the reader's wording, "goes backwards", is for earlier times).
fn describe_input_error(e: IngestError) -> InstallationError {
    if let IngestError::Invalid {
        source_name,
        line,
        column,
        field,
        problem: Problem::TimeBackwards { time_s, previous_s },
    } = &e
        && time_s == previous_s
    {
        return InstallationError::RepeatedTime {
            source_name: source_name.clone(),
            line: *line,
            column: *column as u64,
            field: field.clone(),
            time_s: *time_s,
        };
    }
    InstallationError::Input { error: e }
}

/// A tracking run over a recording: one [`TrackedSample`] per sample of the moving sender
/// ([`TrackingRun::next_sample`] without allocation, or as an [`Iterator`] of owned
/// samples), warnings as they arise ([`TrackingRun::take_warnings`]) and a
/// [`TrackSummary`] at the end.
///
/// ```no_run
/// # fn main() -> Result<(), ultrapose_installation::InstallationError> {
/// use std::path::Path;
/// use ultrapose_installation::{Installation, Measurements, TrackingOptions, TrackingRun};
///
/// let installation = Installation::from_files(Path::new("MICS.toml"), None, None)?;
/// let options = TrackingOptions::default();
/// let recording = Measurements::open(Path::new("run.csv"), None, &options)?;
/// let mut run = TrackingRun::new(&installation, options, recording)?;
/// while let Some(sample) = run.next_sample() {
///     let sample = sample?;
///     if sample.has_position() {
///         println!("{} {:?}", sample.time_s, sample.output.position_m);
///     }
/// }
/// println!("{}", run.summary());
/// # Ok(())
/// # }
/// ```
pub struct TrackingRun<'a> {
    options: TrackingOptions,
    mics: Mics,
    names: Arc<[String]>,
    refs: Option<References>,
    mics_file: String,
    references_file: String,
    noise_model: bool,
    tracker: Tracker,
    source: Box<dyn MeasurementSource + 'a>,
    prototype: bool,
    reference_source: Option<Box<dyn MeasurementSource + 'a>>,
    joints: Option<Joints>,
    joints_file: String,
    summary: TrackSummary,
    /// Source channel -> microphone.
    channel_mic: Vec<Option<usize>>,
    converter: CountConverter,
    recovery: SlipRecovery,
    reference_recovery: SlipRecovery,
    tof: Vec<Option<f64>>,
    /// The tracker's predicted TOF and its STD per microphone (the slip prior).
    prior: Vec<Option<(f64, f64)>>,
    /// A reference record's counter readings, model TOFs and conversions (microphone order).
    ref_counts: Vec<Option<u64>>,
    ref_model: Vec<Option<f64>>,
    ref_converted: Vec<Option<ConvertedTof>>,
    /// One reference reading's TOFs (microphone order), handed to the tracker.
    reference_tof: Vec<Option<f64>>,
    pending_reference: Option<(f64, Vec<Option<f64>>)>,
    /// The record being processed: values and sender.
    values: Vec<Option<f64>>,
    moving: Option<usize>,
    /// The sample handed out last (its buffers reused).
    sample: Option<TrackedSample>,
    /// The carrier slips removed from the current record's readings (microphone order).
    slips: Vec<i64>,
    /// The recording has counter readings.
    counts: bool,
    /// Time of the moving sender's previous record, s.
    last_moving_time_s: Option<f64>,
    /// The moving sender's first time steps, s (at most [`MAX_TIME_STEPS`]).
    time_steps_s: Vec<f64>,
    /// Records of the moving sender (processed or skipped).
    moving_records: u64,
    /// The sample-period warning was given during the run.
    warned_early: bool,
    /// Readings of each reference sender.
    reference_readings: Vec<u64>,
    /// Channels excluded at the previous line (mask); per channel: line and time of the
    /// first exclusion, readmissions.
    excluded_before: u64,
    excluded_at: Vec<Option<(u64, f64)>>,
    readmitted: Vec<u64>,
    /// Per channel: excluded at some point with three or fewer microphones left (which
    /// cannot check each other); gated readings; readings present (not missing).
    excluded_unchecked: Vec<bool>,
    gated_per_channel: Vec<u64>,
    present_per_channel: Vec<u64>,
    /// The first line flagged unverified (line, time).
    unverified_first: Option<(u64, f64)>,
    mirror_first: Option<MirrorNote>,
    mirror_last_line: u64,
    /// Since when the reference readings are stale: line, time, time of the last reading used.
    stale_since: Option<(u64, f64, Option<f64>)>,
    /// Sums of the NIS and its degrees of freedom over the tracking lines.
    nis_sum: f64,
    nis_dof_sum: u64,
    /// The degrees of freedom times the fast (not slow) share of the measurement variance,
    /// summed over the lines of `nis_sum`: the smallest expectation of `nis_sum` a right
    /// noise model gives ([`super::UncertaintyCheck`]).
    nis_expected_sum: f64,
    /// The largest chi-square per degree of freedom of an inconsistent first fix.
    worst_init_chi2: f64,
    /// The first changes of the air (time, change), for the warnings.
    atmosphere_first: Vec<(f64, ultrapose_estimation::AtmosphereChange)>,
    /// Times of the first and last line flagged about the air, s.
    atmosphere_span_s: Option<(f64, f64)>,
    /// The source's skip counts after the last record read.
    skipped_at_record: SkipCounts,
    /// The current sample's flags and reference age, s.
    flags: TrackFlags,
    reference_age_s: Option<f64>,
    /// Warnings not yet taken.
    pending: Vec<TrackWarning>,
    /// The stream's reported receiver positions against `MICS.toml`, and its warnings (also
    /// in the summary).
    beacons: super::beacons::BeaconCheck,
    beacon_warnings: Vec<TrackWarning>,
    /// The run has ended (at the end of the recording or at an error).
    done: bool,
}

impl std::fmt::Debug for TrackingRun<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrackingRun")
            .field("source", &self.source.source_name())
            .field("options", &self.options)
            .field("summary", &self.summary)
            .finish_non_exhaustive()
    }
}

impl<'a> TrackingRun<'a> {
    /// A run over `measurements` with `options` on `installation`.
    ///
    /// # Errors
    /// As [`Installation::tracker_config`] and [`TrackingRun::from_config`].
    pub fn new(
        installation: &Installation,
        options: TrackingOptions,
        measurements: Measurements<'a>,
    ) -> Result<Self> {
        Self::with_extras(installation, options, measurements, None, None)
    }

    /// A run with, optionally, the prototype reference file (App. E's sender #2 file, read
    /// in step with the measurements, of the first reference sender) and the joints file
    /// (the kinematic error of the PUMA 600 per sample, Sec. 7.2.3).
    ///
    /// # Errors
    /// As [`TrackingRun::new`].
    pub fn with_extras(
        installation: &Installation,
        options: TrackingOptions,
        measurements: Measurements<'a>,
        reference_recording: Option<Measurements<'a>>,
        joints: Option<Joints>,
    ) -> Result<Self> {
        let config = installation.tracker_config(&options, joints.is_some())?;
        Self::from_config(
            installation,
            options,
            config,
            measurements,
            reference_recording,
            joints,
        )
    }

    /// A run with a tracker configuration already built by
    /// [`Installation::tracker_config`] (for the same options).
    ///
    /// # Errors
    /// [`InstallationError::ReferenceRecordingWithoutReferences`];
    /// [`InstallationError::Tracker`]; a channel of the recording that is not a microphone
    /// (see [`channel_microphones`]).
    pub fn from_config(
        installation: &Installation,
        options: TrackingOptions,
        mut config: TrackerConfig,
        measurements: Measurements<'a>,
        reference_recording: Option<Measurements<'a>>,
        joints: Option<Joints>,
    ) -> Result<Self> {
        if reference_recording.is_some() && installation.references.is_none() {
            return Err(InstallationError::ReferenceRecordingWithoutReferences);
        }
        let Measurements { source, format } = measurements;
        let tracker_error = |error| InstallationError::Tracker { error };
        if source.kind() == ValueKind::Counts {
            // Counter readings are known modulo the counter's range (a microphone beyond
            // 2.25 m): the tracker unwraps them at its first fix.
            config.tof_wrap_s = Some(
                CountConverter::prototype(0.0)
                    .map_err(|error| InstallationError::Input { error })?
                    .wrap_period_s(),
            );
        }
        let tracker =
            Tracker::new(config).map_err(|e| tracker_error(TrackerBuildError::Estimation(e)))?;
        let mics = installation.microphones.clone();
        let m = mics.names.len();
        let channel_mic =
            channel_microphones(source.as_ref(), &mics, &installation.mics_file, format)?;
        let hd = mics.model.hardware_delay_s();
        let refs = installation.references.clone();
        let nr = refs.as_ref().map_or(0, |r| r.names.len());
        let names: Arc<[String]> = mics.names.clone().into();
        let counts = source.kind() == ValueKind::Counts;
        let joints_file = joints.as_ref().map_or(String::new(), |j| j.name().into());
        Ok(Self {
            converter: CountConverter::prototype(hd)
                .map_err(|error| InstallationError::Input { error })?,
            recovery: SlipRecovery::new(m),
            reference_recovery: SlipRecovery::new(m * nr.max(1)),
            tof: vec![None; m],
            prior: vec![None; m],
            ref_counts: vec![None; m],
            ref_model: vec![None; m],
            ref_converted: vec![None; m],
            reference_tof: vec![None; m],
            pending_reference: None,
            values: Vec::with_capacity(channel_mic.len()),
            moving: None,
            sample: None,
            slips: vec![0; m],
            counts,
            options,
            names,
            mics_file: installation.mics_file.clone(),
            references_file: installation.references_file.clone(),
            noise_model: installation.noise.is_some(),
            mics,
            refs,
            tracker,
            source,
            prototype: format == Format::Prototype,
            reference_source: reference_recording.map(|r| r.source),
            joints,
            joints_file,
            summary: TrackSummary::default(),
            channel_mic,
            last_moving_time_s: None,
            time_steps_s: Vec::with_capacity(MAX_TIME_STEPS),
            moving_records: 0,
            warned_early: false,
            reference_readings: vec![0; nr],
            excluded_before: 0,
            excluded_at: vec![None; m],
            readmitted: vec![0; m],
            excluded_unchecked: vec![false; m],
            gated_per_channel: vec![0; m],
            present_per_channel: vec![0; m],
            unverified_first: None,
            mirror_first: None,
            mirror_last_line: 0,
            stale_since: None,
            nis_sum: 0.0,
            nis_dof_sum: 0,
            nis_expected_sum: 0.0,
            worst_init_chi2: 0.0,
            atmosphere_first: Vec::new(),
            atmosphere_span_s: None,
            skipped_at_record: SkipCounts::default(),
            flags: TrackFlags::empty(),
            reference_age_s: None,
            pending: Vec::new(),
            beacons: super::beacons::BeaconCheck::new(m),
            beacon_warnings: Vec::new(),
            done: false,
        })
    }

    /// The summary: the counters so far; complete, with the run's warnings, once the run
    /// has ended ([`TrackingRun::next_sample`] returned `None`).
    pub fn summary(&self) -> &TrackSummary {
        &self.summary
    }

    /// The warnings that arose since the last call, in order: during the run (the first
    /// sample far from its joints' position, a live stream's sample-period check), and
    /// after its end those of [`TrackSummary::warnings`].
    pub fn take_warnings(&mut self) -> std::vec::Drain<'_, TrackWarning> {
        self.pending.drain(..)
    }

    /// The recording's name (file name or `<stdin>`).
    pub fn source_name(&self) -> &str {
        self.source.source_name()
    }

    /// Records skipped as invalid up to the last record read (for a live report of skips).
    pub fn skipped_so_far(&self) -> &SkipCounts {
        &self.skipped_at_record
    }

    /// The tracker (its state after the last sample).
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// With a joints file: the nominal kinematics its rows are read with
    /// ([`TrackedSample::joints`]).
    pub fn joints_robot(&self) -> Option<&ultrapose_kinematics::Robot> {
        self.joints.as_ref().map(|j| j.robot())
    }

    /// The next sample of the moving sender (its buffers reused: no allocation), `None` at
    /// the end of the recording, when the summary is complete. After an error the run has
    /// ended.
    pub fn next_sample(&mut self) -> Option<Result<&TrackedSample>> {
        if self.done {
            return None;
        }
        match self.step() {
            Ok(true) => self.sample.as_ref().map(Ok),
            Ok(false) => {
                self.done = true;
                self.finish();
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }

    /// Converts the values of a moving-sender record to TOFs without HD into `out`
    /// (microphone order). Counter readings are unwrapped and slip-corrected against the
    /// tracker's prediction only as far as its uncertainty allows
    /// ([`CountConverter::convert_guarded`]), never against the channel's previous reading.
    #[allow(clippy::too_many_arguments)]
    fn convert(
        kind: ValueKind,
        values: &[Option<f64>],
        channel_mic: &[Option<usize>],
        converter: &CountConverter,
        recovery: &mut SlipRecovery,
        prior: &[Option<(f64, f64)>],
        out: &mut [Option<f64>],
        slips: &mut [i64],
    ) -> u64 {
        out.iter_mut().for_each(|o| *o = None);
        slips.iter_mut().for_each(|s| *s = 0);
        let mut removed = 0;
        for (v, mic) in values.iter().zip(channel_mic) {
            let (Some(v), Some(i)) = (v, mic) else {
                continue;
            };
            match kind {
                ValueKind::TofS => out[*i] = Some(v - converter.hardware_delay_s()),
                ValueKind::Counts => {
                    let p = prior[*i].map(|(tof_s, std_s)| TofPrior { tof_s, std_s });
                    let c = recovery.convert_guarded(converter, *i, *v as u64, p);
                    out[*i] = Some(c.tof_s);
                    if let Some(s) = slips.get_mut(*i) {
                        *s = c.carrier_slips;
                    }
                    removed += u64::from(c.carrier_slips != 0);
                }
            }
        }
        removed
    }

    /// Converts a record of reference sender `j` into `self.reference_tof` (microphone
    /// order, without HD). Counter readings are slip-corrected against the model TOF of the
    /// sender's known position ([`Tracker::predicted_reference_tof_s`], scaled by the
    /// readings' common factor: [`SlipRecovery::convert_known_sender`]), not against its
    /// previous reading. Returns the readings with a slip removed.
    fn convert_reference(&mut self, j: usize, kind: ValueKind, values: &[Option<f64>]) -> u64 {
        let m = self.mics.names.len();
        self.reference_tof.iter_mut().for_each(|o| *o = None);
        self.ref_counts.iter_mut().for_each(|o| *o = None);
        for (v, mic) in values.iter().zip(&self.channel_mic) {
            let (Some(v), Some(i)) = (v, mic) else {
                continue;
            };
            match kind {
                ValueKind::TofS => {
                    self.reference_tof[*i] = Some(v - self.converter.hardware_delay_s())
                }
                ValueKind::Counts => self.ref_counts[*i] = Some(*v as u64),
            }
        }
        if kind != ValueKind::Counts {
            return 0;
        }
        self.tracker
            .predicted_reference_tof_s(j, &mut self.ref_model);
        let removed = self.reference_recovery.convert_known_sender(
            &self.converter,
            j * m,
            &self.ref_counts,
            &self.ref_model,
            &mut self.ref_converted,
        );
        for (o, c) in self.reference_tof.iter_mut().zip(&self.ref_converted) {
            *o = c.map(|c| c.tof_s);
        }
        removed
    }

    /// Reads the prototype reference file up to the moving sample at `time_s` (the files'
    /// sample times are both `k Ts`); the last reading at or before it becomes the latest.
    fn advance_reference_file(&mut self, time_s: f64) -> Result<()> {
        let eps = 0.25 * self.options.sample_period_s;
        loop {
            if self.pending_reference.is_none() {
                let Some(rs) = &mut self.reference_source else {
                    return Ok(());
                };
                match rs.next_measurement() {
                    Ok(Some(r)) => self.pending_reference = Some((r.time_s, r.values.clone())),
                    Ok(None) => return Ok(()),
                    Err(error) => return Err(InstallationError::Input { error }),
                }
            }
            let Some((t, values)) = self.pending_reference.take() else {
                return Ok(());
            };
            if t > time_s + eps {
                self.pending_reference = Some((t, values));
                return Ok(());
            }
            self.summary.carrier_slips_removed +=
                self.convert_reference(0, ValueKind::Counts, &values);
            self.summary.reference_samples += 1;
            if let Some(n) = self.reference_readings.first_mut() {
                *n += 1;
            }
            self.tracker
                .push_reference(0, t, &self.reference_tof)
                .map_err(|error| InstallationError::Refused {
                    place: "the reference recording".into(),
                    error,
                })?;
        }
    }

    /// Reads records up to the next sample of the moving sender and tracks it into
    /// `self.sample`; `false` at the end of the recording.
    fn step(&mut self) -> Result<bool> {
        let kind = self.source.kind();
        loop {
            let (line, time_s, temperature_c, sender) = match self.source.next_measurement() {
                Ok(Some(r)) => {
                    self.values.clear();
                    self.values.extend_from_slice(&r.values);
                    (r.line, r.time_s, r.temperature_c, r.sender)
                }
                Ok(None) => return Ok(false),
                Err(e) => return Err(describe_input_error(e)),
            };
            self.skipped_at_record = *self.source.skipped();
            let before = self.beacon_warnings.len();
            self.beacons.check(
                self.source.as_ref(),
                &self.channel_mic,
                &self.mics,
                &self.mics_file,
                &mut self.beacon_warnings,
            );
            self.pending
                .extend(self.beacon_warnings[before..].iter().cloned());
            // A reference sender's record: keep its latest reading.
            let sender_name = &self.source.senders()[sender];
            if let Some(j) = self
                .refs
                .as_ref()
                .and_then(|r| r.names.iter().position(|n| n == sender_name))
            {
                let values = std::mem::take(&mut self.values);
                self.summary.carrier_slips_removed += self.convert_reference(j, kind, &values);
                self.values = values;
                self.summary.reference_samples += 1;
                self.reference_readings[j] += 1;
                self.tracker
                    .push_reference(j, time_s, &self.reference_tof)
                    .map_err(|error| InstallationError::Refused {
                        place: format!("{}:{line}", self.source.source_name()),
                        error,
                    })?;
                continue;
            }
            match (&self.options.sender, self.moving) {
                (Some(s), _) if s != sender_name => {
                    self.summary.other_sender_samples += 1;
                    continue;
                }
                (None, Some(i)) if i != sender => {
                    self.summary.other_sender_samples += 1;
                    continue;
                }
                _ => self.moving = Some(sender),
            }
            if let Some(prev) = self.last_moving_time_s
                && self.time_steps_s.len() < MAX_TIME_STEPS
            {
                self.time_steps_s.push(time_s - prev);
            }
            let step_s = self.last_moving_time_s.map(|p| time_s - p);
            let prev_time_s = self.last_moving_time_s;
            self.last_moving_time_s = Some(time_s);
            self.moving_records += 1;
            if self.moving_records == EARLY_CHECK_RECORDS && !self.warned_early && self.options.live
            {
                for w in self.timing_warnings() {
                    self.pending.push(w);
                    self.warned_early = true;
                }
            }
            let nominal = match &mut self.joints {
                Some(j) => Some(j.next_nominal(time_s, self.options.sample_period_s)?),
                None => None,
            };
            // Without a reference sender the thermometer is the only source of the sound
            // speed; with one, the reference filter's estimate is better and is kept.
            if let Some(t) = temperature_c
                && self.refs.is_none()
                && !self.options.ignore_temperature
            {
                self.tracker.set_air_temperature(t).map_err(|error| {
                    InstallationError::Refused {
                        place: format!("{}:{line}: temperature_c", self.source.source_name()),
                        error,
                    }
                })?;
                self.summary.temperature_readings_used += 1;
            }
            self.tracker
                .predicted_tof_with_std_s(time_s, nominal, &mut self.prior);
            // An excluded channel's readings disagree with the prediction: unwrapped, but
            // no "slip" is removed from them (that would pull a wrong reading to within a
            // period of the prediction).
            for (i, p) in self.prior.iter_mut().enumerate() {
                if self.tracker.is_excluded(i)
                    && let Some((_, s)) = p
                {
                    *s = s.max(EXCLUDED_PRIOR_STD_S);
                }
            }
            self.summary.carrier_slips_removed += Self::convert(
                kind,
                &self.values,
                &self.channel_mic,
                &self.converter,
                &mut self.recovery,
                &self.prior,
                &mut self.tof,
                &mut self.slips,
            );
            self.advance_reference_file(time_s)?;
            // The reference readings pushed since the last reference tick are used (and
            // consumed) by the tracker if this sample falls on one.
            let out = match self.tracker.step(&TrackerInput {
                time_s,
                tof_s: &self.tof,
                reference_tof_s: None,
                nominal_m: nominal,
            }) {
                Ok(o) => o,
                Err(_) if self.options.skip_invalid => {
                    self.summary.skipped_not_advancing += 1;
                    continue;
                }
                Err(e) => {
                    let ts = self.options.sample_period_s;
                    // A sample less than a period after the previous one can fall on its tick
                    // (tick = round((time_s - t0) / Ts)): exactly half a period does or does not
                    // depending on the rounding.
                    if let (Some(d), Some(prev), EstimationError::OutOfRange { .. }) =
                        (step_s, prev_time_s, &e)
                        && d < ts
                    {
                        return Err(InstallationError::SameTick {
                            source_name: self.source.source_name().to_string(),
                            line,
                            time_s,
                            step_s: d,
                            previous_s: prev,
                            tick: self.tracker.tick_of(time_s),
                            sample_period_s: ts,
                        });
                    }
                    return Err(InstallationError::Refused {
                        place: format!("{}:{line}: time_s", self.source.source_name()),
                        error: e,
                    });
                }
            };
            self.record(line, time_s, &out, kind, nominal);
            self.fill_sample(line, time_s, sender, &out, temperature_c, nominal);
            return Ok(true);
        }
    }

    /// The end of the recording: the summary's last fields and the run's warnings.
    fn finish(&mut self) {
        self.summary.skipped = *self.source.skipped();
        self.summary.median_time_step_s = self.median_time_step_s().map(round_step);
        self.summary.noise_scale = self.tracker.noise_scale();
        self.summary.mean_nis_per_dof =
            (self.nis_dof_sum > 0).then(|| self.nis_sum / self.nis_dof_sum as f64);
        self.summary.innovation_ratio = (self.nis_expected_sum > 0.0)
            .then(|| self.nis_sum / self.nis_expected_sum)
            .filter(|r| r.is_finite());
        // The innovation ratio bounds the noise scale from above only with a noise model
        // (the slow share of the variance is the model's); see `UncertaintyCheck`.
        self.summary.uncertainty_check = super::UncertaintyCheck::judge(
            self.summary.mean_nis_per_dof,
            self.summary.innovation_ratio.filter(|_| self.noise_model),
            self.nis_dof_sum,
        );
        let mut warnings = self.input_warnings();
        warnings.extend(self.timing_warnings());
        warnings.extend(self.reference_warnings());
        warnings.extend(self.fault_warnings());
        self.pending.extend(warnings.iter().cloned());
        // The beacons' warnings were given during the run; the summary has them too.
        let mut all = std::mem::take(&mut self.beacon_warnings);
        all.extend(warnings);
        self.summary.warnings = all;
    }

    /// Runs that tracked nothing, or another sender than the user may think, and records
    /// skipped in bulk.
    fn input_warnings(&self) -> Vec<TrackWarning> {
        let mut out = Vec::new();
        // One TOF STD serves every channel (the EKF's noise model): say so when the
        // microphones have different ones.
        let sigmas = &self.mics.sigmas_s;
        let (lo, hi) = sigmas
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        if !self.noise_model && hi > lo {
            out.push(TrackWarning::DifferentTofStd {
                mics_file: self.mics_file.clone(),
                smallest_s: lo,
                largest_s: hi,
            });
        }
        let name = self.source.source_name();
        let seen = self.source.senders();
        let s = &self.summary;
        if s.samples == 0 {
            let skipped = self.source.skipped();
            let refused = skipped.total();
            let all_refused = refused > 0
                && s.reference_samples == 0
                && s.other_sender_samples == 0
                && s.skipped_not_advancing == 0;
            let reason = match (&self.options.sender, self.refs.as_ref()) {
                _ if all_refused => NothingTracked::AllRefused {
                    refused,
                    last: skipped.last.map(|at| (at.line, at.kind)),
                },
                _ if seen.is_empty() => NothingTracked::NoRecords,
                (Some(want), _) if !seen.iter().any(|x| x == want) => {
                    NothingTracked::SenderAbsent {
                        sender: want.clone(),
                    }
                }
                (_, Some(r)) if seen.iter().all(|x| r.names.contains(x)) => {
                    NothingTracked::OnlyReferences
                }
                _ => NothingTracked::NoneUsable,
            };
            out.push(TrackWarning::NothingTracked {
                source: name.to_string(),
                seen: seen.to_vec(),
                references_file: self.references_file.clone(),
                reason,
            });
        } else if self.options.sender.is_none() && s.other_sender_samples > 0 {
            let tracked = self
                .moving
                .and_then(|i| seen.get(i))
                .map_or("?", |x| x.as_str());
            let others: Vec<String> = seen
                .iter()
                .filter(|x| {
                    *x != tracked
                        && self
                            .refs
                            .as_ref()
                            .is_none_or(|r| !r.names.iter().any(|n| n == *x))
                })
                .cloned()
                .collect();
            out.push(TrackWarning::OtherSendersIgnored {
                source: name.to_string(),
                tracked: tracked.to_string(),
                ignored: s.other_sender_samples,
                others,
            });
        }
        let skipped = self.source.skipped();
        let total_skipped = skipped.total();
        let records = s.samples + s.reference_samples + s.other_sender_samples + total_skipped;
        if total_skipped >= MIN_SUSPICIOUS_SAMPLES
            && total_skipped as f64 > SKIPPED_SHARE_WARNING * records as f64
        {
            out.push(TrackWarning::BulkSkipped {
                source: name.to_string(),
                skipped: *skipped,
                records,
            });
        }
        out
    }

    /// Excluded channels, mirror ambiguity, a run that never initialized or started from
    /// inconsistent fixes, persistently inconsistent innovations, reference readings that
    /// were gated or stopped.
    fn fault_warnings(&self) -> Vec<TrackWarning> {
        let mut out = Vec::new();
        let name = self.source.source_name();
        let s = &self.summary;
        for (i, at) in self.excluded_at.iter().enumerate() {
            let Some((line, time_s)) = *at else { continue };
            let then = match (self.tracker.is_excluded(i), self.readmitted[i]) {
                (true, 0) => Readmission::Never,
                (true, n) => Readmission::ExcludedAgain(n),
                (false, n) => Readmission::Included(n),
            };
            let microphone = self.mics.names[i].clone();
            if self.excluded_unchecked[i] {
                out.push(TrackWarning::ChannelExcludedUnverified {
                    source: name.to_string(),
                    microphone,
                    microphones: self.mics.names.len(),
                    line,
                    time_s,
                    then,
                    excluded_readings: s.excluded_readings,
                });
                continue;
            }
            out.push(TrackWarning::ChannelExcluded {
                source: name.to_string(),
                microphone,
                line,
                time_s,
                then,
                excluded_readings: s.excluded_readings,
            });
        }
        if let Some((line, time_s)) = self.unverified_first
            && !self.excluded_unchecked.iter().any(|u| *u)
        {
            out.push(TrackWarning::Unverified {
                source: name.to_string(),
                lines: s.unverified,
                line,
                time_s,
            });
        }
        for (i, (&g, &n)) in self
            .gated_per_channel
            .iter()
            .zip(&self.present_per_channel)
            .enumerate()
        {
            if n > 0 && g >= GATED_MIN_READINGS && g as f64 > GATED_SHARE_WARNING * n as f64 {
                out.push(TrackWarning::ChannelGated {
                    source: name.to_string(),
                    microphone: self.mics.names[i].clone(),
                    gated: g,
                    readings: n,
                });
            }
        }
        if let Some(MirrorNote {
            line,
            time_s,
            position_m,
            mirror_m,
            unused,
        }) = self.mirror_first
        {
            out.push(TrackWarning::MirrorAmbiguous {
                source: name.to_string(),
                lines: s.mirror_ambiguous,
                line,
                time_s,
                last_line: self.mirror_last_line,
                unused: self
                    .names
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i < 64 && unused & (1 << i) != 0)
                    .map(|(_, n)| n.clone())
                    .collect(),
                position_m,
                mirror_m,
            });
        }
        if s.samples > 0 && s.initializing == s.samples {
            out.push(TrackWarning::NeverPositioned {
                source: name.to_string(),
                mics_file: self.mics_file.clone(),
                samples: s.samples,
                too_few_readings: s.initializing_too_few_readings,
                fix_failed: s.initializing_fix_failed,
                inconsistent: s.initializing_inconsistent,
                worst_chi2_per_dof: self.worst_init_chi2,
            });
        }
        if s.inconsistent_start {
            out.push(TrackWarning::InconsistentStart {
                source: name.to_string(),
                mics_file: self.mics_file.clone(),
                noise_scale: self.tracker.noise_scale(),
                fixes_skipped: ultrapose_estimation::tracking::INCONSISTENT_FIXES_SKIPPED,
            });
        }
        if let Some(nis) = s.mean_nis_per_dof
            && nis > NIS_WARNING
            && self.nis_dof_sum >= 4 * NIS_MIN_LINES
        {
            out.push(TrackWarning::InconsistentInnovations {
                source: name.to_string(),
                mics_file: self.mics_file.clone(),
                mean_nis_per_dof: nis,
            });
        }
        if s.reference_gated_readings > 0 {
            out.push(TrackWarning::ReferenceGated {
                source: name.to_string(),
                references_file: self.references_file.clone(),
                readings: s.reference_gated_readings,
            });
        }
        for &(time_s, change) in &self.atmosphere_first {
            out.push(TrackWarning::AtmosphereChanged {
                source: name.to_string(),
                time_s,
                change,
            });
        }
        if let Some((from_s, to_s)) = self.atmosphere_span_s {
            out.push(TrackWarning::AtmosphereFlagged {
                source: name.to_string(),
                samples: s.atmosphere_flagged,
                from_s,
                to_s,
                changes: s.atmosphere_changes,
            });
        }
        if s.reference_stale > 0 {
            out.push(TrackWarning::ReferenceStale {
                source: name.to_string(),
                lines: s.reference_stale,
                at_end: self
                    .stale_since
                    .map(|(line, time_s, last_used_s)| StaleSince {
                        line,
                        time_s,
                        last_used_s,
                    }),
            });
        }
        out
    }

    /// The median of the moving sender's time steps, s.
    fn median_time_step_s(&self) -> Option<f64> {
        ultrapose_sim::stand_still::median(&mut self.time_steps_s.clone())
    }

    /// Whether the sample period fits the data: many samples skipped as not advancing (the
    /// period longer than the data's) or many ticks bridged without a sample (shorter).
    /// Prototype files have no times of their own (they are `k Ts`): nothing to check.
    fn timing_warnings(&self) -> Vec<TrackWarning> {
        let mut out = Vec::new();
        if self.prototype {
            return out;
        }
        let Some(median) = self.median_time_step_s() else {
            return out;
        };
        let ts = self.options.sample_period_s;
        let name = self.source.source_name();
        let skipped = self.summary.skipped_not_advancing;
        let total = self.summary.samples + skipped;
        if skipped >= MIN_SUSPICIOUS_SAMPLES
            && skipped as f64 > SKIPPED_SHARE_WARNING * total as f64
        {
            out.push(TrackWarning::NotAdvancing {
                source: name.to_string(),
                skipped,
                total,
                sample_period_s: ts,
                median_step_s: median,
            });
        }
        let bridged = self.summary.bridged_ticks;
        let samples = self.summary.samples;
        if median >= 1.5 * ts && bridged >= MIN_SUSPICIOUS_SAMPLES && 2 * bridged >= samples {
            out.push(TrackWarning::BridgedTicks {
                source: name.to_string(),
                bridged,
                samples,
                sample_period_s: ts,
                median_step_s: median,
            });
        }
        out
    }

    /// Reference senders that never appeared in the input.
    fn reference_warnings(&self) -> Vec<TrackWarning> {
        let Some(refs) = &self.refs else {
            return Vec::new();
        };
        let file = &self.references_file;
        let input = match &self.reference_source {
            Some(r) => format!("the reference recording {}", r.source_name()),
            None => self.source.source_name().to_string(),
        };
        let seen = self.source.senders();
        let unseen: Vec<&str> = refs
            .names
            .iter()
            .zip(&self.reference_readings)
            .filter(|(_, n)| **n == 0)
            .map(|(name, _)| name.as_str())
            .collect();
        let mut out = Vec::new();
        for name in &unseen {
            out.push(TrackWarning::ReferenceNeverSeen {
                references_file: file.clone(),
                sender: (*name).to_string(),
                input: input.clone(),
                seen: seen.to_vec(),
            });
        }
        if self.options.compensate && unseen.len() == refs.names.len() {
            out.push(TrackWarning::CompensateUnused {
                references_file: file.clone(),
                input,
            });
        }
        out
    }

    /// Counts the sample's findings and fills `self.sample`.
    fn record(
        &mut self,
        line: u64,
        time_s: f64,
        out: &TrackOutput,
        kind: ValueKind,
        nominal: Option<Point3<f64>>,
    ) {
        let tracking = out.status != TrackStatus::Initializing;
        let kinematic_error = nominal.filter(|_| tracking).map(|n| out.position_m - n);
        let too_far =
            kinematic_error.filter(|e| e.norm() > JOINTS_INCONSISTENT_M || e.norm().is_nan());
        let joints_inconsistent = too_far.is_some();
        if let Some(e) = too_far {
            let count = self.summary.joints_inconsistent.get_or_insert(0);
            if *count < crate::warnings::SAMPLE_WARNINGS_GIVEN {
                self.pending.push(TrackWarning::JointsInconsistent {
                    source: self.source.source_name().to_string(),
                    line,
                    joints_file: self.joints_file.clone(),
                    error_m: e,
                });
            }
            *count += 1;
        } else if nominal.is_some() {
            self.summary.joints_inconsistent.get_or_insert(0);
        }
        let s = &mut self.summary;
        s.samples += 1;
        s.bridged_ticks += out.bridged_ticks;
        let names = &self.names;
        s.gated_readings += u64::from(out.gated_mask.count_ones());
        s.missing_readings += u64::from(out.missing_mask.count_ones());
        s.excluded_readings += u64::from((out.excluded_mask & !out.missing_mask).count_ones());
        s.reference_gated_readings += u64::from(out.reference_gated);
        let newly = out.excluded_mask & !self.excluded_before;
        // Microphones left to check each other after the exclusion.
        let left = names.len() as u32 - out.excluded_mask.count_ones();
        for (i, name) in names.iter().enumerate().take(64) {
            if out.missing_mask & (1 << i) == 0 {
                self.present_per_channel[i] += 1;
            }
            if out.gated_mask & (1 << i) != 0 {
                self.gated_per_channel[i] += 1;
            }
            if newly & (1 << i) != 0 {
                if left <= 3 {
                    self.excluded_unchecked[i] = true;
                }
                if self.excluded_at[i].is_none() {
                    self.excluded_at[i] = Some((line, time_s));
                }
                if !s.excluded_channels.contains(name) {
                    s.excluded_channels.push(name.clone());
                }
            }
            if self.excluded_before & !out.excluded_mask & (1 << i) != 0 {
                self.readmitted[i] += 1;
            }
        }
        self.excluded_before = out.excluded_mask;
        let mut flags = TrackFlags::empty();
        if joints_inconsistent {
            flags.insert(TrackFlag::JointsInconsistent);
        }
        if !tracking {
            s.initializing += 1;
            match out.init_failure {
                Some(InitFailure::TooFewReadings { .. }) => s.initializing_too_few_readings += 1,
                Some(InitFailure::Untestable) => s.initializing_inconsistent += 1,
                Some(InitFailure::Inconsistent { chi_square, dof }) => {
                    s.initializing_inconsistent += 1;
                    self.worst_init_chi2 =
                        self.worst_init_chi2.max(chi_square / f64::from(dof.max(1)));
                }
                _ => s.initializing_fix_failed += 1,
            }
        }
        if out.status != TrackStatus::Initializing {
            s.slow_noise_fraction = Some(out.slow_noise_fraction);
        }
        if out.status == TrackStatus::Tracking && out.nis_dof > 0 {
            self.nis_sum += out.nis;
            self.nis_dof_sum += u64::from(out.nis_dof);
            self.nis_expected_sum +=
                f64::from(out.nis_dof) * (1.0 - out.slow_noise_fraction.clamp(0.0, 1.0));
        }
        if tracking && out.inconsistent_start {
            s.inconsistent_start = true;
            flags.insert(TrackFlag::InconsistentStart);
        }
        if let Some(mm) = out.mirror_m.filter(|_| tracking) {
            flags.insert(TrackFlag::MirrorAmbiguous);
            s.mirror_ambiguous += 1;
            if self.mirror_first.is_none() {
                self.mirror_first = Some(MirrorNote {
                    line,
                    time_s,
                    position_m: out.position_m,
                    mirror_m: mm,
                    unused: out.excluded_mask | out.missing_mask,
                });
            }
            self.mirror_last_line = line;
        }
        if tracking && out.unverified {
            flags.insert(TrackFlag::Unverified);
            s.unverified += 1;
            self.unverified_first.get_or_insert((line, time_s));
        }
        if out.inconsistent_readings {
            flags.insert(TrackFlag::InconsistentReadings);
        }
        if out.degraded_observability {
            flags.insert(TrackFlag::DegradedObservability);
            s.degraded_observability += 1;
        }
        if out.reacquired {
            flags.insert(TrackFlag::Reacquired);
            s.reacquired += 1;
        }
        if out.reinitialized {
            flags.insert(TrackFlag::Reinitialized);
            s.reinitialized += 1;
        }
        if self.slips.iter().any(|&k| k != 0) && kind == ValueKind::Counts {
            flags.insert(TrackFlag::CarrierSlip);
        }
        if tracking {
            let a = out.atmosphere;
            if let Some(c) = a.change {
                flags.insert(TrackFlag::AtmosphereChanged);
                s.atmosphere_changes += 1;
                if self.atmosphere_first.len() < 3 {
                    self.atmosphere_first.push((time_s, c));
                }
            }
            if a.uncertain {
                flags.insert(TrackFlag::AtmosphereUncertain);
            }
            if a.all_rejected {
                flags.insert(TrackFlag::AllReadingsRejected);
            }
            if out.model_mismatch {
                flags.insert(TrackFlag::ModelMismatch);
                s.model_mismatch += 1;
            }
            if a.flagged() {
                s.atmosphere_flagged += 1;
                let from = self.atmosphere_span_s.map_or(time_s, |v| v.0);
                self.atmosphere_span_s = Some((from, time_s));
            }
        }
        let ts = self.tracker.sample_period_s();
        let period = self.refs.as_ref().map(|r| r.period_s);
        let reference_age_s = match (period, out.reference_age_ticks) {
            (Some(_), Some(a)) => Some(a as f64 * ts),
            _ => None,
        };
        // Stale: no reference reading used for more than two reference periods (plus the
        // sample period of the tick grid); never used yet: counted from the clock's start
        // (tick 0, the first sample or a re-initialization), so the first samples, before
        // any reading was due, are not stale.
        let age_ticks = out.reference_age_ticks.unwrap_or(out.tick);
        if let Some(p) = period
            && tracking
            && age_ticks as f64 * ts > 2.0 * p + ts
        {
            flags.insert(TrackFlag::ReferenceStale);
            self.summary.reference_stale += 1;
            if self.stale_since.is_none() {
                self.stale_since = Some((
                    line,
                    time_s,
                    out.reference_age_ticks.map(|a| time_s - a as f64 * ts),
                ));
            }
        } else if tracking {
            self.stale_since = None;
        }
        self.flags = flags;
        self.reference_age_s = reference_age_s;
    }

    /// Fills the sample handed out (its buffers reused after the first).
    fn fill_sample(
        &mut self,
        line: u64,
        time_s: f64,
        sender: usize,
        out: &TrackOutput,
        temperature_c: Option<f64>,
        nominal: Option<Point3<f64>>,
    ) {
        let tracking = out.status != TrackStatus::Initializing;
        let kinematic_error_m = nominal.filter(|_| tracking).map(|n| out.position_m - n);
        let sender_name = &self.source.senders()[sender];
        match &mut self.sample {
            Some(s) => {
                s.line = line;
                s.time_s = time_s;
                if s.sender != *sender_name {
                    s.sender.clear();
                    s.sender.push_str(sender_name);
                }
                s.output = *out;
                s.flags = self.flags;
                s.kinematic_error_m = kinematic_error_m;
                s.reference_age_s = self.reference_age_s;
                s.temperature_c = temperature_c;
                s.carrier_slips.clear();
                s.carrier_slips.extend_from_slice(&self.slips);
                s.innovations.clear();
                s.innovations.extend_from_slice(self.tracker.innovations());
                s.joints.clear();
                if let Some(j) = &self.joints {
                    s.joints.extend_from_slice(j.last_q());
                }
            }
            None => {
                self.sample = Some(TrackedSample {
                    line,
                    time_s,
                    sender: sender_name.clone(),
                    output: *out,
                    flags: self.flags,
                    kinematic_error_m,
                    reference_age_s: self.reference_age_s,
                    temperature_c,
                    carrier_slips: self.slips.clone(),
                    innovations: self.tracker.innovations().to_vec(),
                    joints: self
                        .joints
                        .as_ref()
                        .map_or_else(Vec::new, |j| j.last_q().to_vec()),
                    counts: self.counts,
                    microphones: self.names.clone(),
                });
            }
        }
    }
}

impl Iterator for TrackingRun<'_> {
    type Item = Result<TrackedSample>;

    /// The next sample, owned (a copy of [`TrackingRun::next_sample`]'s).
    fn next(&mut self) -> Option<Self::Item> {
        self.next_sample().map(|r| r.cloned())
    }
}
