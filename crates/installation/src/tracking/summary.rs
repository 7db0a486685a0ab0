//! The counters of a tracking run: `Serialize` is the summary of `ultrapose track`
//! (`docs/formats-measurements.md`), `Display` a short text for a person.

use ultrapose_ingest::SkipCounts;

use crate::warnings::TrackWarning;

/// What a tracking run counted. Filled as the run goes; complete (with
/// [`TrackSummary::warnings`]) when the run has ended.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct TrackSummary {
    /// Samples of the moving sender tracked (output lines).
    pub samples: u64,
    /// Lines with status `initializing`.
    pub initializing: u64,
    /// Lines flagged `degraded_observability`.
    pub degraded_observability: u64,
    /// Readings rejected by the gate.
    pub gated_readings: u64,
    /// Readings missing.
    pub missing_readings: u64,
    /// Lines flagged `reacquired`.
    pub reacquired: u64,
    /// Lines flagged `reinitialized`.
    pub reinitialized: u64,
    /// Filter ticks predicted without a sample.
    pub bridged_ticks: u64,
    /// Counter readings with a carrier slip removed.
    pub carrier_slips_removed: u64,
    /// Readings of excluded channels (not used: they disagreed with the other channels).
    pub excluded_readings: u64,
    /// Microphones excluded at some point of the run.
    pub excluded_channels: Vec<String>,
    /// Lines flagged `mirror_ambiguous`.
    pub mirror_ambiguous: u64,
    /// Lines flagged `unverified`: a microphone is excluded and the estimate rests on three
    /// readings or fewer, which cannot check each other.
    pub unverified: u64,
    /// Whether the tracker started from fixes that disagree (noise scaled, see warnings).
    pub inconsistent_start: bool,
    /// The factor on the TOF STD the tracker used (1 unless `inconsistent_start`).
    pub noise_scale: f64,
    /// Mean NIS per degree of freedom over the `tracking` lines (1 for a consistent
    /// filter; `None` without such lines).
    pub mean_nis_per_dof: Option<f64>,
    /// The share of the EKF's measurement variance taken as slow (time-correlated: the
    /// filter cannot average it) in covariance_m2 at the last tracking line (TrackOutput::
    /// slow_noise_fraction; `None` without such lines).
    pub slow_noise_fraction: Option<f64>,
    /// Lines with status `initializing` with too few usable readings.
    pub initializing_too_few_readings: u64,
    /// Lines with status `initializing` whose fix failed.
    pub initializing_fix_failed: u64,
    /// Lines with status `initializing` whose readings disagree.
    pub initializing_inconsistent: u64,
    /// Records of reference senders.
    pub reference_samples: u64,
    /// Reference readings rejected by the reference filters' gate.
    pub reference_gated_readings: u64,
    /// Lines flagged `reference_stale`.
    pub reference_stale: u64,
    /// Changes of the air the reference filter detected (lines flagged
    /// `atmosphere_changed`).
    pub atmosphere_changes: u64,
    /// Lines flagged `atmosphere_changed`, `atmosphere_uncertain` or
    /// `all_readings_rejected`.
    pub atmosphere_flagged: u64,
    /// Temperature readings that set the atmosphere (no reference senders).
    pub temperature_readings_used: u64,
    /// Records of senders other than the moving one and the references.
    pub other_sender_samples: u64,
    /// Records skipped as invalid, by kind.
    pub skipped: SkipCounts,
    /// Samples skipped as not advancing by a sample period.
    pub skipped_not_advancing: u64,
    /// With joints: samples whose |kinematic error| exceeds
    /// [`super::JOINTS_INCONSISTENT_M`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joints_inconsistent: Option<u64>,
    /// The median time step between the moving sender's records, s (`None`: fewer than
    /// two records).
    pub median_time_step_s: Option<f64>,
    /// Warnings about the run as a whole. Left out of the JSON when there are none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<TrackWarning>,
}

impl std::fmt::Display for TrackSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let tracked = self.samples.saturating_sub(self.initializing);
        write!(
            f,
            "{} samples ({tracked} with a position), {} gated and {} missing readings",
            self.samples, self.gated_readings, self.missing_readings
        )?;
        if !self.excluded_channels.is_empty() {
            write!(f, ", excluded: {}", self.excluded_channels.join(", "))?;
        }
        if let Some(n) = self.mean_nis_per_dof {
            write!(f, ", mean NIS {n:.2} per degree of freedom")?;
        }
        if self.reference_samples > 0 {
            write!(f, ", {} reference readings", self.reference_samples)?;
        }
        if !self.warnings.is_empty() {
            write!(f, "; {} warnings", self.warnings.len())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::TrackSummary;

    #[test]
    fn the_text_summary_names_the_counts() {
        let mut s = TrackSummary {
            samples: 10,
            initializing: 2,
            gated_readings: 3,
            missing_readings: 4,
            ..TrackSummary::default()
        };
        assert_eq!(
            s.to_string(),
            "10 samples (8 with a position), 3 gated and 4 missing readings"
        );
        s.excluded_channels = vec!["M2".into()];
        s.mean_nis_per_dof = Some(1.234);
        s.reference_samples = 5;
        assert_eq!(
            s.to_string(),
            "10 samples (8 with a position), 3 gated and 4 missing readings, excluded: M2, mean \
             NIS 1.23 per degree of freedom, 5 reference readings"
        );
    }
}
