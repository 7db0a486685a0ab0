//! The one error type of the crate.
//!
//! Every error names the file (or the source) and, where there is one, the line, the field
//! and the accepted range. A cause that is part of the message is not given again as a
//! [`std::error::Error::source`]; one that is not (an I/O error, a parser's located error)
//! is, so a front end can print the chain.

use ultrapose_estimation::EstimationError;
use ultrapose_ingest::IngestError;
use ultrapose_turbulence::TurbulenceError;
use ultrapose_turbulence::identify::{MAX_REPAIRED_FRACTION, OutlierPolicy};

/// Why an installation could not be read or a recording not be tracked.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InstallationError {
    /// A recording's format cannot be told from its extension.
    #[error(
        "{path}: cannot tell the format from the extension; give the recording's format (prototype|csv|jsonl)"
    )]
    UnknownFormat {
        /// The file, as given.
        path: String,
    },
    /// A file could not be opened or read.
    #[error("reading {path}")]
    Read {
        /// The file, as given.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written (nothing half-written is left under its name).
    #[error("writing {path}")]
    Write {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A setup file, a recording or the joints file is malformed: the parser's error (file,
    /// line, column, field, accepted range), with its own causes.
    #[error(transparent)]
    Ingest(#[from] IngestError),
    /// A recording or the prototype reference file failed to parse: the parser's located
    /// message alone.
    #[error("{error}")]
    Input {
        /// The parser's error.
        error: IngestError,
    },
    /// A value of `NOISE.toml` (or the models built from it) is not usable.
    #[error("{file}: {field}")]
    NoiseModel {
        /// The file.
        file: String,
        /// The field(s) at fault, or what was being built.
        field: &'static str,
        /// Why.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A field of an option struct (`TrackingOptions`, `MicCalibrationOptions`,
    /// `FixOptions`, `NoiseFitOptions`, `RowsOptions`) is outside its accepted range: their
    /// `validate()`.
    #[error("{option} = {value} is outside the accepted range {accepted}{note}")]
    OptionOutOfRange {
        /// The field, with its struct (`TrackingOptions::gate_sigma`).
        option: &'static str,
        /// The value given.
        value: String,
        /// The accepted range, with its unit.
        accepted: String,
        /// Why the range (empty, or starting with a space).
        note: &'static str,
    },
    /// Compensation was asked for without reference senders.
    #[error("TrackingOptions::compensate needs reference senders (REF.toml)")]
    CompensateWithoutReferences,
    /// The microphones lie on one plane and nothing chooses between the mirror fixes.
    #[error(
        "the {microphones} microphones of {mics_file} lie on one plane, so every fix has a \
         mirror image on the other side of it; give TrackingOptions::initial_guess_m (a point \
         on the sender's side), reference senders (REF.toml) or a joints log (Joints)"
    )]
    CoplanarMicrophones {
        /// Number of microphones.
        microphones: usize,
        /// The microphones' file.
        mics_file: String,
    },
    /// A prototype reference file was given for an installation without reference senders
    /// (its readings need the sender's known position).
    #[error("a reference recording needs reference senders (REF.toml: their positions)")]
    ReferenceRecordingWithoutReferences,
    /// The tracker refused the installation or the options.
    #[error("building the tracker: {error}")]
    Tracker {
        /// Why.
        error: TrackerBuildError,
    },
    /// The recording has more microphones than a prototype file has receivers.
    #[error(
        "{mics_file}: {microphones} microphones but prototype files have {channels} receiver channels"
    )]
    TooManyMicrophones {
        /// The microphones' file.
        mics_file: String,
        /// Microphones of the installation.
        microphones: usize,
        /// Receiver channels of the prototype format.
        channels: usize,
    },
    /// A channel of the recording is not a microphone of the installation (a source without
    /// header places; with one, the error is [`InstallationError::Ingest`] at the place).
    #[error("{source_name}: channel {channel:?} is not a microphone of {mics_file}; {accepted}")]
    UnknownChannel {
        /// The recording.
        source_name: String,
        /// The channel's name.
        channel: String,
        /// The microphones' file.
        mics_file: String,
        /// What is accepted.
        accepted: String,
    },
    /// A record repeats the time of the sender's previous record.
    #[error(
        "{source_name}:{line}:{column}: {field}: time {time_s} s repeats \
         the time of the previous record of the same sender (a duplicated record?); accepted: \
         a later time (TrackingOptions::skip_invalid skips such records)"
    )]
    RepeatedTime {
        /// The recording.
        source_name: String,
        /// Line, 1-based.
        line: u64,
        /// Column, 1-based.
        column: u64,
        /// The field.
        field: String,
        /// The time, s.
        time_s: f64,
    },
    /// A sample falls on the same filter tick as the previous one (the sample period is
    /// longer than the data's).
    #[error(
        "{source_name}:{line}: time_s: time {} s is {} s after the previous sample \
         of the moving sender ({} s) and falls on the same filter tick{} (tick = round((time_s \
         - t0) / Ts) with TrackingOptions::sample_period_s = {sample_period_s} s): each sample \
         must fall on a later tick; give the data's sample period \
         (TrackingOptions::sample_period_s = {}) or TrackingOptions::skip_invalid to skip such \
         samples",
        crate::text::Secs(*time_s),
        crate::text::round_step(*step_s),
        crate::text::Secs(*previous_s),
        tick.map_or(String::new(), |k| format!(" {k}")),
        crate::text::round_step(*step_s)
    )]
    SameTick {
        /// The recording.
        source_name: String,
        /// Line, 1-based.
        line: u64,
        /// The sample's time, s.
        time_s: f64,
        /// Time since the previous sample, s.
        step_s: f64,
        /// The previous sample's time, s.
        previous_s: f64,
        /// The tick both fall on.
        tick: Option<u64>,
        /// The filter's sample period, s.
        sample_period_s: f64,
    },
    /// A sample, reference reading or temperature reading was refused by the tracker.
    #[error("{place}: {error}")]
    Refused {
        /// Where: the source and line (and field).
        place: String,
        /// Why.
        error: EstimationError,
    },
    /// The joints file's header is not accepted (a column of another unit or a header of
    /// another joint count than the robot's included).
    #[error("{error}")]
    JointsHeader {
        /// The reader's error.
        error: IngestError,
    },
    /// A row of the joints file puts the robot outside its workspace.
    #[error("{file}:{line}: {error}")]
    Joints {
        /// The joints file.
        file: String,
        /// Line, 1-based.
        line: u64,
        /// Why.
        error: ultrapose_kinematics::KinematicsError,
    },
    /// `MicCalibrationOptions::exclude_lines` names a line of the calibration data that is no data row.
    #[error(
        "MicCalibrationOptions::exclude_lines {line}: {source_name} has no data row on line {line}; accepted: the \
         lines of its data rows ({lines})"
    )]
    ExcludedLineNotARow {
        /// The calibration data.
        source_name: String,
        /// The line asked for.
        line: u64,
        /// Its data rows' lines (the first ten).
        lines: String,
    },
    /// A microphone has a reading at too few calibration positions.
    #[error(
        "{source_name}: microphone {microphone} (header column {column}) has a reading at {seen} \
         calibration positions{excluded} ({at}); accepted: at least {minimum} non-coplanar \
         sender positions per microphone (add rows with a TOF of {microphone}, or drop its \
         column)",
        excluded = if *after_exclusion { " after MicCalibrationOptions::exclude_lines" } else { "" }
    )]
    TooFewCalibrationPositions {
        /// The calibration data.
        source_name: String,
        /// The microphone.
        microphone: String,
        /// Its header column, 1-based.
        column: usize,
        /// Positions with its reading.
        seen: usize,
        /// Where (`line 4`, `lines 2, 3`, `no data row`).
        at: String,
        /// Whether lines were excluded.
        after_exclusion: bool,
        /// The positions needed.
        minimum: usize,
    },
    /// The microphone calibration failed.
    #[error("{context}")]
    MicCalibration {
        /// What was calibrated from what.
        context: String,
        /// Why.
        #[source]
        error: ultrapose_acoustics::AcousticsError,
    },
    /// The reading noise cannot be estimated from the calibration.
    #[error(
        "ReadingNoise::PerAverage: {source_name} leaves no degrees of freedom to estimate the \
         reading noise from; give ReadingNoise::Given instead"
    )]
    NoDegreesOfFreedomForReadingNoise {
        /// The calibration data.
        source_name: String,
    },
    /// The estimated reading noise is not a usable `tof_std_s`.
    #[error(
        "ReadingNoise::PerAverage {readings}: the estimated reading noise {estimate_s:e} s is \
         outside the accepted range (0, 1) s of tof_std_s; give ReadingNoise::Given instead"
    )]
    ReadingNoiseOutOfRange {
        /// Readings per average.
        readings: u64,
        /// The estimate, s.
        estimate_s: f64,
    },
    /// Static fixes or a microphone calibration were given counter readings, not TOFs.
    #[error("{source_name}: static fixes need TOFs (values tof_s), not counter readings")]
    NotTofs {
        /// The source.
        source_name: String,
    },
    /// Robot calibration: a plan file, a recorded calibration run or a file of rows.
    #[error(transparent)]
    Calibration(#[from] crate::calibration_error::CalibrationError),
    /// A noise recording has too few samples for the identification.
    #[error("{file}: {samples} samples, at least {needed} needed for the identification")]
    TooFewNoiseSamples {
        /// The recording.
        file: String,
        /// Its samples.
        samples: usize,
        /// Fewest accepted (`noise_fit::MIN_NOISE_SAMPLES`).
        needed: usize,
    },
    /// A channel of a noise recording has more outlying samples than its outlier policy
    /// accepts.
    #[error(
        "{file}: channel {column}: {slip_events} carrier slips ({slip_samples} samples) and \
         {spikes} spikes: {:.2} % of {samples} samples; accepted: {} (NoiseFitOptions::outliers = {})",
        100.0 * fraction,
        if *policy == OutlierPolicy::Refuse { "none".to_string() } else { format!("at most {} %", 100.0 * MAX_REPAIRED_FRACTION) },
        policy
    )]
    TooManyOutliers {
        /// The recording.
        file: String,
        /// The channel's column.
        column: String,
        /// Carrier slips.
        slip_events: usize,
        /// Samples inside carrier slips.
        slip_samples: usize,
        /// Spikes.
        spikes: usize,
        /// Share of the channel's samples that are spikes or start a slip.
        fraction: f64,
        /// The channel's samples.
        samples: usize,
        /// The policy.
        policy: OutlierPolicy,
    },
    /// A channel of a noise recording is constant (or not finite).
    #[error(
        "{file}: channel {column}: the samples are constant (to the rounding of their values) \
         or not finite; a channel needs TOF fluctuations"
    )]
    ConstantNoiseChannel {
        /// The recording.
        file: String,
        /// The channel's column.
        column: String,
    },
    /// The identification of a noise model failed.
    #[error("identifying the model from {file}{}", drift_hint(drift))]
    NoiseIdentification {
        /// The recording.
        file: String,
        /// Without detrending: the channel whose line carries most of its variance (over
        /// `noise_fit::TREND_NOTE_FRACTION`), and that share.
        drift: Option<(String, f64)>,
        /// Why.
        #[source]
        source: TurbulenceError,
    },
    /// A noise model was asked for from a recording indistinguishable from white noise.
    #[error(
        "{file}: no noise model written: the recording is indistinguishable from white noise \
         (likelihood ratio {likelihood_ratio:.1} < {threshold}), so it determines no time model \
         for the turbulence; record longer, or at a higher rate, or keep the defaults \
         (MICS.toml's tof_std_s, the thesis's time model)"
    )]
    WhiteNoiseRecording {
        /// The file not written.
        file: String,
        /// Twice the log-likelihood gain over white noise.
        likelihood_ratio: f64,
        /// The ratio below which a recording counts as white.
        threshold: f64,
    },
}

/// "; channel C: a line carries 40 % of the variance (...)", or nothing.
fn drift_hint(drift: &Option<(String, f64)>) -> String {
    match drift {
        Some((column, fraction)) => format!(
            "; channel {column}: a line carries {:.0} % of the variance (NoiseFitOptions::detrend = true removes it)",
            100.0 * fraction
        ),
        None => String::new(),
    }
}

/// Why the tracker could not be built (see [`InstallationError::Tracker`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrackerBuildError {
    /// The installation's geometry or settings.
    #[error("{0}")]
    Installation(ultrapose_estimation::tracking::InstallationError),
    /// The filter's settings.
    #[error("{0}")]
    Estimation(EstimationError),
}

/// The result type of the crate.
pub type Result<T, E = InstallationError> = std::result::Result<T, E>;

/// A refused or failed simulation of a calibration run, as
/// [`CalibrationError::Simulation`](crate::calibration_error::CalibrationError::Simulation).
impl From<ultrapose_sim::SimError> for InstallationError {
    fn from(e: ultrapose_sim::SimError) -> Self {
        Self::Calibration(e.into())
    }
}
