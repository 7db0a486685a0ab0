//! One tracked sample of the moving sender and its flags; serialized as one line of
//! `ultrapose track`'s output (`docs/formats-measurements.md`, "Output of track").

use std::sync::Arc;

use nalgebra::Vector3;
use ultrapose_estimation::Innovation;
use ultrapose_estimation::tracking::{TrackOutput, TrackStatus};

/// A flag of a tracked sample (the output line's `flags`, in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum TrackFlag {
    /// The kinematic error exceeds [`super::JOINTS_INCONSISTENT_M`].
    JointsInconsistent,
    /// The tracker started from fixes that disagree (noise scaled up).
    InconsistentStart,
    /// The fix rests on microphones on one plane: a mirror solution fits as well.
    MirrorAmbiguous,
    /// A microphone is excluded and three readings or fewer remain, which cannot check each
    /// other.
    Unverified,
    /// The readings disagree with each other.
    InconsistentReadings,
    /// The geometry of the used microphones observes the position poorly.
    DegradedObservability,
    /// The tracker lost and reacquired the sender.
    Reacquired,
    /// The tracker re-initialized from a new fix.
    Reinitialized,
    /// A carrier slip was removed from a counter reading of this sample.
    CarrierSlip,
    /// The reference filter detected a change of the air.
    AtmosphereChanged,
    /// The atmosphere is uncertain after a change.
    AtmosphereUncertain,
    /// Every reference reading was rejected.
    AllReadingsRejected,
    /// Without joints: the readings disagree with the motion model (an acceleration it does
    /// not follow, or a change of the air the readings cannot tell from one).
    ModelMismatch,
    /// No reference reading was used for more than two reference periods.
    ReferenceStale,
}

impl TrackFlag {
    /// Every flag, in output order.
    pub const ALL: [TrackFlag; 14] = [
        Self::JointsInconsistent,
        Self::InconsistentStart,
        Self::MirrorAmbiguous,
        Self::Unverified,
        Self::InconsistentReadings,
        Self::DegradedObservability,
        Self::Reacquired,
        Self::Reinitialized,
        Self::CarrierSlip,
        Self::AtmosphereChanged,
        Self::AtmosphereUncertain,
        Self::AllReadingsRejected,
        Self::ModelMismatch,
        Self::ReferenceStale,
    ];

    /// The flag's name in the output.
    pub fn name(self) -> &'static str {
        match self {
            Self::JointsInconsistent => "joints_inconsistent",
            Self::InconsistentStart => "inconsistent_start",
            Self::MirrorAmbiguous => "mirror_ambiguous",
            Self::Unverified => "unverified",
            Self::InconsistentReadings => "inconsistent_readings",
            Self::DegradedObservability => "degraded_observability",
            Self::Reacquired => "reacquired",
            Self::Reinitialized => "reinitialized",
            Self::CarrierSlip => "carrier_slip",
            Self::AtmosphereChanged => "atmosphere_changed",
            Self::AtmosphereUncertain => "atmosphere_uncertain",
            Self::AllReadingsRejected => "all_readings_rejected",
            Self::ModelMismatch => "model_mismatch",
            Self::ReferenceStale => "reference_stale",
        }
    }

    fn bit(self) -> u16 {
        1 << (self as u16)
    }
}

impl std::fmt::Display for TrackFlag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of [`TrackFlag`]s (no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct TrackFlags(u16);

impl TrackFlags {
    /// No flag.
    pub const fn empty() -> Self {
        Self(0)
    }
    /// Adds `flag`.
    pub fn insert(&mut self, flag: TrackFlag) {
        self.0 |= flag.bit();
    }
    /// Whether `flag` is set.
    pub fn contains(self, flag: TrackFlag) -> bool {
        self.0 & flag.bit() != 0
    }
    /// Whether no flag is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The flags set, in output order.
    pub fn iter(self) -> impl Iterator<Item = TrackFlag> {
        TrackFlag::ALL
            .into_iter()
            .filter(move |f| self.contains(*f))
    }
}

impl serde::Serialize for TrackFlags {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter().map(TrackFlag::name))
    }
}

/// One sample of the moving sender: the tracker's estimate and what the run found about it.
/// Its `Serialize` is one output line of `ultrapose track` (field names and order as
/// documented in `docs/formats-measurements.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedSample {
    /// Line of the recording, 1-based.
    pub line: u64,
    /// Time of the sample, s.
    pub time_s: f64,
    /// The moving sender's name.
    pub sender: String,
    /// The tracker's output: position (m), velocity (m/s), covariances (m^2), status,
    /// channels gated, missing and excluded (masks over the microphones), NIS.
    pub output: TrackOutput,
    /// The sample's flags.
    pub flags: TrackFlags,
    /// With joints, while tracking: position minus the joints' nominal position, m.
    pub kinematic_error_m: Option<Vector3<f64>>,
    /// Age of the reference readings the atmosphere rests on, s (with reference senders).
    pub reference_age_s: Option<f64>,
    /// The record's air temperature, degC.
    pub temperature_c: Option<f64>,
    /// Counter recordings: the carrier slips removed per microphone (empty otherwise).
    pub(crate) carrier_slips: Vec<i64>,
    /// Per microphone, the EKF's innovation of its reading ([`Self::innovations`]).
    pub(crate) innovations: Vec<Option<Innovation>>,
    /// With joints: the row's joint values ([`Self::joints`]).
    pub(crate) joints: Vec<f64>,
    pub(crate) counts: bool,
    /// The microphones' names (for the masks).
    pub(crate) microphones: Arc<[String]>,
}

impl TrackedSample {
    /// Whether the tracker has a position (status `initialized` or `tracking`): without one,
    /// the position, velocity and covariances of [`Self::output`] mean nothing.
    pub fn has_position(&self) -> bool {
        self.output.status != TrackStatus::Initializing
    }

    /// Counter recordings: the carrier slips removed per microphone, in microphone order.
    pub fn carrier_slips(&self) -> Option<&[i64]> {
        self.counts.then_some(&self.carrier_slips[..])
    }

    /// Per microphone (in microphone order), the innovation of its reading in the EKF's
    /// update (7.8): measured minus predicted TOF `nu` (s) and its predicted variance `S`
    /// (s^2), for readings accepted or gated by the innovation gate; `None` where the
    /// reading was missing, excluded, screened out or withheld before the EKF, or there is no
    /// fix ([`ultrapose_estimation::tracking::Tracker::innovations`]). While
    /// [`TrackOutput::nis_dof`] is positive the sum of `nu^2 / S` over the accepted readings
    /// is [`TrackOutput::nis`].
    pub fn innovations(&self) -> &[Option<Innovation>] {
        &self.innovations
    }

    /// With a joints file: the joint values of its row for this sample, in joint order (rad
    /// for an angle, m for a length), whose nominal forward kinematics
    /// (the run's `joints_robot`) give the position the kinematic
    /// error is taken from; empty without one.
    pub fn joints(&self) -> &[f64] {
        &self.joints
    }

    /// The names of the microphones in `mask` (bit `i`: microphone `i`).
    pub fn microphones_in(&self, mask: u64) -> impl Iterator<Item = &str> {
        self.microphones
            .iter()
            .enumerate()
            .filter(move |(i, _)| *i < 64 && mask & (1 << i) != 0)
            .map(|(_, n)| n.as_str())
    }

    /// The mirror solution of a fix from coplanar microphones, m (flag `mirror_ambiguous`).
    pub fn mirror_m(&self) -> Option<nalgebra::Point3<f64>> {
        self.output.mirror_m.filter(|_| self.has_position())
    }
}

/// One output line.
#[derive(serde::Serialize)]
struct OutLine<'a> {
    line: u64,
    time_s: f64,
    sender: &'a str,
    tick: u64,
    status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    position_m: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    velocity_m_per_s: Option<[f64; 3]>,
    /// The covariance of the position error (TrackOutput::error_covariance_m2: the filter's
    /// plus the slow turbulence it cannot average out), upper triangle xx, xy, xz, yy, yz, zz.
    #[serde(skip_serializing_if = "Option::is_none")]
    covariance_m2: Option<[f64; 6]>,
    /// The EKF's own covariance (white-noise model, Sec. 7.2.3), same layout.
    #[serde(skip_serializing_if = "Option::is_none")]
    filter_covariance_m2: Option<[f64; 6]>,
    accepted: u32,
    /// While tracking (not at the first fix, `initialized`): the normalized innovation
    /// squared and its degrees of freedom.
    #[serde(skip_serializing_if = "Option::is_none")]
    nis: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    nis_dof: Option<u32>,
    gated: Vec<&'a str>,
    missing: Vec<&'a str>,
    /// Channels excluded by the tracker (their readings disagreed with the others').
    #[serde(skip_serializing_if = "Vec::is_empty")]
    excluded: Vec<&'a str>,
    flags: TrackFlags,
    /// With the flag `mirror_ambiguous`: the mirror solution, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    mirror_m: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    carrier_slips: Option<&'a [i64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reference_age_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    temperature_c: Option<f64>,
    /// With joints, while tracking: position - nominal position of the joints, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    kinematic_error_m: Option<[f64; 3]>,
}

/// The upper triangle xx, xy, xz, yy, yz, zz.
fn upper(c: &nalgebra::Matrix3<f64>) -> [f64; 6] {
    [
        c[(0, 0)],
        c[(0, 1)],
        c[(0, 2)],
        c[(1, 1)],
        c[(1, 2)],
        c[(2, 2)],
    ]
}

impl serde::Serialize for TrackedSample {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let out = &self.output;
        let tracking = self.has_position();
        let names = |mask: u64| -> Vec<&str> { self.microphones_in(mask).collect() };
        OutLine {
            line: self.line,
            time_s: self.time_s,
            sender: &self.sender,
            tick: out.tick,
            status: match out.status {
                TrackStatus::Initializing => "initializing",
                TrackStatus::Initialized => "initialized",
                TrackStatus::Tracking => "tracking",
            },
            position_m: tracking.then(|| out.position_m.coords.into()),
            velocity_m_per_s: tracking.then(|| out.velocity_m_per_s.into()),
            covariance_m2: tracking.then(|| upper(&out.error_covariance_m2)),
            filter_covariance_m2: tracking.then(|| upper(&out.position_covariance_m2)),
            accepted: out.accepted,
            // Not at the first fix: the EKF updates with the fix's own readings there, so
            // the NIS would be biased low (TrackOutput::nis).
            nis: (out.status == TrackStatus::Tracking).then_some(out.nis),
            nis_dof: (out.status == TrackStatus::Tracking).then_some(out.nis_dof),
            gated: names(out.gated_mask),
            missing: names(out.missing_mask),
            excluded: names(out.excluded_mask),
            flags: self.flags,
            mirror_m: self.mirror_m().map(|m| m.coords.into()),
            carrier_slips: self.carrier_slips(),
            reference_age_s: self.reference_age_s,
            temperature_c: self.temperature_c,
            kinematic_error_m: self.kinematic_error_m.map(|e| e.into()),
        }
        .serialize(s)
    }
}
