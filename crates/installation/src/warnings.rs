//! What a tracking run tells its user beside the samples: one [`TrackWarning`] per finding,
//! whose `Display` is one sentence for a terminal (it names the [`TrackingOptions`] fields
//! and the summary fields where they help; a front end maps the option fields to its own
//! names, as the CLI does to its flags).
//!
//! [`TrackingOptions`]: crate::TrackingOptions

use nalgebra::{Point3, Vector3};
use ultrapose_estimation::{AtmosphereChange, AtmosphereWarning};
use ultrapose_ingest::SkipCounts;

use crate::text::{Secs, round_step};

/// A warning about single samples ([`TrackWarning::JointsInconsistent`]) is given for the
/// first this many samples; the summary counts them all.
pub const SAMPLE_WARNINGS_GIVEN: u64 = 10;

/// Why no sample was tracked (see [`TrackWarning::NothingTracked`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum NothingTracked {
    /// The recording has no records.
    NoRecords,
    /// The sender asked for does not appear.
    SenderAbsent {
        /// The sender asked for.
        sender: String,
    },
    /// Every record is of a reference sender.
    OnlyReferences,
    /// No record of the moving sender was usable.
    NoneUsable,
    /// Every record was refused as invalid (and skipped).
    AllRefused {
        /// Records refused.
        refused: u64,
        /// The last refused record: its line and the problem's kind.
        last: Option<(u64, &'static str)>,
    },
}

/// What happened to an excluded microphone after its exclusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readmission {
    /// Never readmitted.
    Never,
    /// Readmitted this many times, excluded again at the end.
    ExcludedAgain(u64),
    /// Readmitted (this many times) and included at the end.
    Included(u64),
}

impl std::fmt::Display for Readmission {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Never => write!(f, "it stayed excluded to the end"),
            Self::ExcludedAgain(n) => {
                write!(f, "readmitted {n} times, it was excluded again at the end")
            }
            Self::Included(n) => {
                write!(f, "readmitted after its readings agreed again ({n} times)")
            }
        }
    }
}

/// Since when the reference readings were stale at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaleSince {
    /// The first stale line.
    pub line: u64,
    /// Its time, s.
    pub time_s: f64,
    /// The time of the last reference reading used, s (`None`: none was used).
    pub last_used_s: Option<f64>,
}

/// Something the user of a tracking run should know. Every variant names the recording
/// (`source`) or the file it is about.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum TrackWarning {
    /// Many samples were skipped as not advancing by a sample period.
    NotAdvancing {
        /// The recording.
        source: String,
        /// Samples skipped.
        skipped: u64,
        /// Samples tracked plus skipped.
        total: u64,
        /// The filter's sample period, s.
        sample_period_s: f64,
        /// The median time step of the moving sender, s.
        median_step_s: f64,
    },
    /// The filter predicted many ticks without a sample: the sample period is shorter than
    /// the data's.
    BridgedTicks {
        /// The recording.
        source: String,
        /// Ticks predicted without a sample.
        bridged: u64,
        /// Samples tracked.
        samples: u64,
        /// The filter's sample period, s.
        sample_period_s: f64,
        /// The median time step of the moving sender, s.
        median_step_s: f64,
    },
    /// A measured position is far (more than
    /// `tracking::JOINTS_INCONSISTENT_M`) from the joints' nominal one: the joints
    /// do not belong to the measurements (given for the first [`SAMPLE_WARNINGS_GIVEN`] such
    /// samples).
    JointsInconsistent {
        /// The recording.
        source: String,
        /// The line.
        line: u64,
        /// The joints file.
        joints_file: String,
        /// The kinematic error, m.
        error_m: Vector3<f64>,
    },
    /// The microphones' `tof_std_s` differ; the largest serves every channel.
    DifferentTofStd {
        /// The microphones' file.
        mics_file: String,
        /// The smallest, s.
        smallest_s: f64,
        /// The largest, s.
        largest_s: f64,
    },
    /// No sample was tracked.
    NothingTracked {
        /// The recording.
        source: String,
        /// The senders seen in it.
        seen: Vec<String>,
        /// The reference senders' file.
        references_file: String,
        /// Why.
        reason: NothingTracked,
    },
    /// The tracked sender was chosen as the first that is not a reference sender; the
    /// records of others were ignored.
    OtherSendersIgnored {
        /// The recording.
        source: String,
        /// The sender tracked.
        tracked: String,
        /// Records ignored.
        ignored: u64,
        /// The senders ignored.
        others: Vec<String>,
    },
    /// Many records were skipped as invalid.
    BulkSkipped {
        /// The recording.
        source: String,
        /// Records skipped, by kind.
        skipped: SkipCounts,
        /// Records in all.
        records: u64,
    },
    /// A microphone was excluded; the others agree with each other.
    ChannelExcluded {
        /// The recording.
        source: String,
        /// The microphone.
        microphone: String,
        /// Line of the first exclusion.
        line: u64,
        /// Its time, s.
        time_s: f64,
        /// What followed.
        then: Readmission,
        /// Readings of excluded channels in the run.
        excluded_readings: u64,
    },
    /// A microphone was excluded with three or fewer left, which cannot check each other.
    ChannelExcludedUnverified {
        /// The recording.
        source: String,
        /// The microphone.
        microphone: String,
        /// Microphones of the installation.
        microphones: usize,
        /// Line of the first exclusion.
        line: u64,
        /// Its time, s.
        time_s: f64,
        /// What followed.
        then: Readmission,
        /// Readings of excluded channels in the run.
        excluded_readings: u64,
    },
    /// Lines rest on three readings or fewer while a microphone is excluded.
    Unverified {
        /// The recording.
        source: String,
        /// Lines flagged.
        lines: u64,
        /// The first.
        line: u64,
        /// Its time, s.
        time_s: f64,
    },
    /// Many readings of one microphone were rejected by the gate.
    ChannelGated {
        /// The recording.
        source: String,
        /// The microphone.
        microphone: String,
        /// Readings gated.
        gated: u64,
        /// Readings present.
        readings: u64,
    },
    /// Lines rest on a fix from microphones on one plane: a mirror fix fits as well.
    MirrorAmbiguous {
        /// The recording.
        source: String,
        /// Lines flagged.
        lines: u64,
        /// The first.
        line: u64,
        /// Its time, s.
        time_s: f64,
        /// The last.
        last_line: u64,
        /// The microphones not used at the first.
        unused: Vec<String>,
        /// The position at the first, m.
        position_m: Point3<f64>,
        /// Its mirror image, m.
        mirror_m: Point3<f64>,
    },
    /// The tracker never had a position.
    NeverPositioned {
        /// The recording.
        source: String,
        /// The microphones' file.
        mics_file: String,
        /// Samples.
        samples: u64,
        /// Samples with fewer than three usable readings.
        too_few_readings: u64,
        /// Samples whose fix failed.
        fix_failed: u64,
        /// Samples whose readings disagree.
        inconsistent: u64,
        /// The largest chi-square per degree of freedom of those.
        worst_chi2_per_dof: f64,
    },
    /// The tracker started from fixes that disagree, with the noise scaled up.
    InconsistentStart {
        /// The recording.
        source: String,
        /// The microphones' file.
        mics_file: String,
        /// The factor on the TOF STD.
        noise_scale: f64,
        /// Fixes passed over.
        fixes_skipped: u32,
    },
    /// The innovations were persistently inconsistent.
    InconsistentInnovations {
        /// The recording.
        source: String,
        /// The microphones' file.
        mics_file: String,
        /// Mean NIS per degree of freedom.
        mean_nis_per_dof: f64,
    },
    /// Reference readings were rejected by the reference filters' gate.
    ReferenceGated {
        /// The recording.
        source: String,
        /// The reference senders' file.
        references_file: String,
        /// Readings rejected.
        readings: u64,
    },
    /// A change of the air (one of the first three).
    AtmosphereChanged {
        /// The recording.
        source: String,
        /// Time of the reference update that detected it, s.
        time_s: f64,
        /// The change.
        change: AtmosphereChange,
    },
    /// Lines were flagged about the air.
    AtmosphereFlagged {
        /// The recording.
        source: String,
        /// Lines flagged.
        samples: u64,
        /// The first's time, s.
        from_s: f64,
        /// The last's time, s.
        to_s: f64,
        /// Changes detected.
        changes: u64,
    },
    /// Lines had no recent reference reading.
    ReferenceStale {
        /// The recording.
        source: String,
        /// Lines flagged.
        lines: u64,
        /// Stale at the end: since when.
        at_end: Option<StaleSince>,
    },
    /// A reference sender never appears in the input.
    ReferenceNeverSeen {
        /// The reference senders' file.
        references_file: String,
        /// The sender.
        sender: String,
        /// The input that should have had it.
        input: String,
        /// The senders seen.
        seen: Vec<String>,
    },
    /// Compensation was asked for but no reference sender appeared.
    CompensateUnused {
        /// The reference senders' file.
        references_file: String,
        /// The input that should have had them.
        input: String,
    },
    /// The stream reports a receiver's position (a Marvelmind stationary beacon's) farther
    /// than `tracking::BEACON_POSITION_TOLERANCE_M` from its microphone in `MICS.toml`
    /// (once per beacon); the tracker keeps using `MICS.toml`'s.
    BeaconPosition {
        /// The recording.
        source: String,
        /// The channel (`B<address>`), also the microphone's name.
        channel: String,
        /// The microphones' file.
        mics_file: String,
        /// The position the stream reports, m (the device's frame).
        reported_m: [f64; 3],
        /// The microphone's position in `mics_file`, m.
        mics_m: [f64; 3],
        /// Their distance, m.
        distance_m: f64,
        /// The tolerance, m.
        tolerance_m: f64,
    },
}

/// `a, b, c`, or `none`.
fn list_or_none(v: &[String]) -> String {
    if v.is_empty() {
        "none".to_string()
    } else {
        v.join(", ")
    }
}

impl std::fmt::Display for TrackWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotAdvancing {
                source,
                skipped,
                total,
                sample_period_s: ts,
                median_step_s: median,
            } => {
                let m = round_step(*median);
                let why = if *median < 0.75 * ts {
                    format!(
                        "TrackingOptions::sample_period_s = {ts} s is longer than the data's \
                         typical time step {m} s (the median of the moving sender's steps); \
                         pass TrackingOptions::sample_period_s = {m}"
                    )
                } else {
                    format!(
                        "the moving sender's time steps are irregular (median {m} s, \
                         TrackingOptions::sample_period_s = {ts} s): samples less than half a \
                         period apart are \
                         dropped"
                    )
                };
                write!(
                    f,
                    "{source}: {skipped} of {total} samples ({:.1} %) were skipped as not \
                     advancing by a sample period (summary skipped_not_advancing): {why}",
                    100.0 * *skipped as f64 / (*total).max(1) as f64
                )
            }
            Self::BridgedTicks {
                source,
                bridged,
                samples,
                sample_period_s: ts,
                median_step_s,
            } => {
                let m = round_step(*median_step_s);
                write!(
                    f,
                    "{source}: the filter predicted {bridged} ticks without a sample (summary \
                     bridged_ticks) for {samples} samples: TrackingOptions::sample_period_s = \
                     {ts} s is shorter than the data's typical time step {m} s (the median of \
                     the moving sender's steps); pass TrackingOptions::sample_period_s = {m}"
                )
            }
            Self::JointsInconsistent {
                source,
                line,
                joints_file,
                error_m: e,
            } => write!(
                f,
                "{source}:{line}: the measured position is {:.1} mm from the nominal \
                 position of the joints log {joints_file} (kinematic error ({:.1}, {:.1}, {:.1}) mm; \
                 a calibration error is millimetres): the joints do not match the \
                 measurements (another run, a time offset, another robot?); such samples are \
                 flagged joints_inconsistent and counted in the summary",
                e.norm() * 1e3,
                e.x * 1e3,
                e.y * 1e3,
                e.z * 1e3,
            ),
            Self::DifferentTofStd {
                mics_file,
                smallest_s: lo,
                largest_s: hi,
            } => write!(
                f,
                "{mics_file}: the microphones' tof_std_s differ ({lo:.3e} to {hi:.3e} s); track \
                 uses the largest, {hi:.3e} s, for every channel (its covariance is \
                 conservative for the others); a room's model (Installation::with_noise_model) describes the \
                 noise by ray length"
            ),
            Self::NothingTracked {
                source: name,
                seen,
                references_file,
                reason,
            } => {
                let seen_list = list_or_none(seen);
                let why = match reason {
                    NothingTracked::NoRecords => format!("{name} has no records"),
                    NothingTracked::AllRefused { refused, last } => format!(
                        "all {refused} records of {name} were refused by TrackingOptions::skip_invalid{}",
                        last.map_or(String::new(), |(line, kind)| format!(
                            " (the last: {name}:{line}: {kind}; the counts by kind are in the \
                             summary)"
                        ))
                    ),
                    NothingTracked::SenderAbsent { sender: want } => format!(
                        "TrackingOptions::sender = {want} does not appear in {name} (senders seen: \
                         {seen_list}); pass one of them{}",
                        ultrapose_input::did_you_mean(want, seen.iter().map(String::as_str))
                    ),
                    NothingTracked::OnlyReferences => format!(
                        "every record of {name} is of a reference sender of \
                         {references_file} (senders seen: {seen_list}); the moving sender's \
                         records are missing, or pass TrackingOptions::sender"
                    ),
                    NothingTracked::NoneUsable => format!(
                        "{name}: no record of the moving sender was usable (senders seen: \
                         {seen_list})"
                    ),
                };
                write!(f, "no sample was tracked: {why}")
            }
            Self::OtherSendersIgnored {
                source,
                tracked,
                ignored,
                others,
            } => write!(
                f,
                "{source}: tracked sender {tracked:?}, the first sender of the input that is \
                 not a reference sender; the {ignored} records of {} were ignored (summary \
                 other_sender_samples): pass TrackingOptions::sender = NAME to track another, and \
                 give reference senders in a REF.toml",
                others.join(", ")
            ),
            Self::BulkSkipped {
                source,
                skipped,
                records,
            } => {
                let total = skipped.total();
                let mut kinds = Vec::new();
                for (k, n) in [
                    ("time_backwards", skipped.time_backwards),
                    ("malformed", skipped.malformed),
                    ("not_a_number", skipped.not_a_number),
                    ("non_finite", skipped.non_finite),
                    ("out_of_range", skipped.out_of_range),
                    ("line_too_long", skipped.line_too_long),
                    ("not_utf8", skipped.not_utf8),
                ] {
                    if n > 0 {
                        kinds.push(format!("{n} {k}"));
                    }
                }
                let hint = if skipped.time_backwards * 2 >= total {
                    ": records going back in time in bulk mean the clock restarted (a second \
                     recording appended?); track the parts separately"
                } else {
                    ""
                };
                write!(
                    f,
                    "{source}: TrackingOptions::skip_invalid skipped {total} of {records} records ({:.1} %; \
                     {}; summary skipped){hint}",
                    100.0 * total as f64 / (*records).max(1) as f64,
                    kinds.join(", ")
                )
            }
            Self::ChannelExcluded {
                source,
                microphone,
                line,
                time_s,
                then,
                excluded_readings,
            } => write!(
                f,
                "{source}: microphone {microphone} was excluded from line {line} (time {} s) \
                 on: its readings disagreed with those of the other microphones, which agree \
                 with each other (a stuck or dead receiver, an echo, a blocked path); {then} \
                 (summary excluded_readings {excluded_readings}, output field excluded)",
                Secs(*time_s)
            ),
            Self::ChannelExcludedUnverified {
                source,
                microphone,
                microphones,
                line,
                time_s,
                then,
                excluded_readings,
            } => write!(
                f,
                "{source}: microphone {microphone} was excluded from line {line} (time {} s) \
                 on: its readings disagreed with the estimate, which then rested on the three \
                 other microphones; three readings always agree with each other, so with \
                 {microphones} microphones the tracker cannot tell which one is faulty \
                 ({microphone} or one of the three it kept): the estimate is not verified \
                 (flag unverified, summary unverified); {then} (summary excluded_readings \
                 {excluded_readings}, output field excluded); a fifth microphone makes the \
                 faulty one identifiable",
                Secs(*time_s)
            ),
            Self::Unverified {
                source,
                lines,
                line,
                time_s,
            } => write!(
                f,
                "{source}: {lines} lines (from line {line}, time {} s) rest on three readings \
                 or fewer while a microphone is excluded: nothing checks that the excluded one \
                 was the faulty one (flag unverified, summary unverified)",
                Secs(*time_s)
            ),
            Self::ChannelGated {
                source,
                microphone,
                gated: g,
                readings: n,
            } => write!(
                f,
                "{source}: {g} of the {n} readings of microphone {microphone} ({:.1} %) were \
                 rejected by the gate (summary gated_readings, output field gated): they \
                 disagree with the estimate (echoes, a path blocked at times, a loose \
                 receiver; not enough in a row to exclude it)",
                100.0 * *g as f64 / *n as f64
            ),
            Self::MirrorAmbiguous {
                source,
                lines,
                line,
                time_s,
                last_line,
                unused,
                position_m: p,
                mirror_m: m,
            } => write!(
                f,
                "{source}: {lines} lines (from line {line}, time {} s, to line {last_line}) \
                 rest on a fix from microphones on one plane ({} not used): its mirror image \
                 across that plane, ({:.4}, {:.4}, {:.4}) m for the first, fits the readings as \
                 well as ({:.4}, {:.4}, {:.4}) m; the prior (TrackingOptions::initial_guess_m, else the first \
                 reference sender, else the microphones' centroid) chose; flag \
                 mirror_ambiguous, field mirror_m",
                Secs(*time_s),
                unused.join(", "),
                m.x,
                m.y,
                m.z,
                p.x,
                p.y,
                p.z
            ),
            Self::NeverPositioned {
                source,
                mics_file,
                samples,
                too_few_readings,
                fix_failed,
                inconsistent,
                worst_chi2_per_dof,
            } => {
                let mut why = Vec::new();
                if *too_few_readings > 0 {
                    why.push(format!(
                        "{too_few_readings} had fewer than three usable readings"
                    ));
                }
                if *fix_failed > 0 {
                    why.push(format!(
                        "{fix_failed} gave no fix (no intersection of the spheres, or no \
                         convergence)"
                    ));
                }
                if *inconsistent > 0 {
                    why.push(format!(
                        "{inconsistent} had four or more readings that disagree (chi-square \
                         per degree of freedom up to {worst_chi2_per_dof:.3e}) with no single \
                         reading to blame"
                    ));
                }
                write!(
                    f,
                    "{source}: the tracker never had a position: of the {samples} samples, {}; \
                     check the microphone positions and hardware_delay_s of {mics_file} and \
                     the receivers",
                    why.join(", ")
                )
            }
            Self::InconsistentStart {
                source,
                mics_file: mics,
                noise_scale,
                fixes_skipped,
            } => write!(
                f,
                "{source}: the first fixes' readings disagree with the TOF model by \
                 {noise_scale:.1} times tof_std_s of {mics} (chi-square test, {fixes_skipped} \
                 fixes passed over) with no single microphone to blame: the air temperature \
                 (temperature_c of {mics}, or a temperature_c column) or the microphone \
                 positions are off; the tracker started anyway with the measurement noise \
                 taken {noise_scale:.1} times larger (summary noise_scale); a reference sender \
                 (REF.toml) estimates the sound speed"
            ),
            Self::InconsistentInnovations {
                source,
                mics_file: mics,
                mean_nis_per_dof: nis,
            } => write!(
                f,
                "{source}: the innovations are persistently inconsistent: mean NIS {nis:.2} \
                 per degree of freedom (1 expected; summary mean_nis_per_dof): the TOF model \
                 does not fit the readings: the air temperature (temperature_c), the \
                 microphone positions or tof_std_s of {mics} are off, or TrackingOptions::qa_m2_per_s3 \
                 is too small for the motion; a reference sender (REF.toml) estimates the sound \
                 speed"
            ),
            Self::ReferenceGated {
                source,
                references_file,
                readings,
            } => write!(
                f,
                "{source}: {readings} reference readings were rejected by the gate (summary \
                 reference_gated_readings): they disagree with the reference sender's known \
                 position by more than TrackingOptions::gate_sigma standard deviations (missed echoes, \
                 carrier slips; many: the position in {references_file} or a microphone's is \
                 off)"
            ),
            Self::AtmosphereChanged {
                source,
                time_s,
                change,
            } => {
                let w = AtmosphereWarning::Changed {
                    time_s: *time_s,
                    change: *change,
                };
                write!(f, "{source}: {w} (lines flagged atmosphere_changed)")
            }
            Self::AtmosphereFlagged {
                source,
                samples,
                from_s,
                to_s,
                changes,
            } => {
                let w = AtmosphereWarning::Flagged {
                    samples: *samples,
                    from_s: *from_s,
                    to_s: *to_s,
                    changes: *changes,
                };
                write!(
                    f,
                    "{source}: {w} (flags atmosphere_changed, atmosphere_uncertain, \
                     all_readings_rejected; summary atmosphere_flagged)"
                )
            }
            Self::ReferenceStale {
                source,
                lines,
                at_end,
            } => {
                let since = match at_end {
                    Some(StaleSince {
                        line,
                        time_s,
                        last_used_s: Some(last),
                    }) => format!(
                        "; at the end no reference reading had been used since time {} s \
                         (stale from line {line}, time {} s, on): the reference sender stopped",
                        Secs(*last),
                        Secs(*time_s)
                    ),
                    Some(StaleSince {
                        line,
                        time_s,
                        last_used_s: None,
                    }) => format!(
                        "; no reference reading was used at all (stale from line {line}, time \
                         {} s, on): the reference senders' readings did not reach the filter",
                        Secs(*time_s)
                    ),
                    None => String::new(),
                };
                write!(
                    f,
                    "{source}: {lines} lines had no recent reference reading (flag \
                     reference_stale, summary reference_stale){since}; the atmosphere was held \
                     at its last estimate"
                )
            }
            Self::ReferenceNeverSeen {
                references_file: file,
                sender,
                input,
                seen,
            } => write!(
                f,
                "{file}: reference sender {sender:?} never appears in {input} (senders seen: \
                 {}); the sender names of the input must match `sender` in {file}",
                list_or_none(seen)
            ),
            Self::CompensateUnused {
                references_file: file,
                input,
            } => write!(
                f,
                "TrackingOptions::compensate had nothing to work with: no reference sender of {file} appeared \
                 in {input}, so the readings were neither compensated nor the atmosphere \
                 updated"
            ),
            Self::BeaconPosition {
                source,
                channel,
                mics_file,
                reported_m: r,
                mics_m: m,
                distance_m,
                tolerance_m,
            } => write!(
                f,
                "{source}: the device places beacon {channel} at ({:.3}, {:.3}, {:.3}) m, \
                 {:.1} mm from microphone {channel} of {mics_file} at ({:.3}, {:.3}, {:.3}) m \
                 (more than the {:.0} mm the device's own positions can be off); tracking uses \
                 {mics_file}'s position: check that the beacon has not moved and that its \
                 address names the right microphone (a device map in another frame moves \
                 every beacon)",
                r[0],
                r[1],
                r[2],
                distance_m * 1e3,
                m[0],
                m[1],
                m[2],
                tolerance_m * 1e3,
            ),
        }
    }
}

impl serde::Serialize for TrackWarning {
    /// As its text (the summary's `warnings`).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}
