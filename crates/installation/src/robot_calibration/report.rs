//! What a recorded calibration run gave, per stand-still ([`StandStillReport`]) and for the
//! atmosphere ([`ReferenceAtmosphere`]), and the thresholds of its warnings.

use serde::Serialize;

/// A stand-still's readings that change by more than this within its window (median of the
/// last third minus the first), s, say the sender moved: 2 us is 0.7 mm of range, well above
/// the turbulence's drift over a window and far below a move's.
pub const DRIFT_WARNING_S: f64 = 2e-6;

/// A microphone with more than this share of its readings outside the gate is warned about.
pub const GATED_SHARE_WARNING: f64 = 0.05;

/// `MICS.toml`'s speed of sound is warned about when the reference sender's differs by more
/// than this, m/s (0.1 m/s is 0.17 degC; the per-stand-still estimate's noise is about
/// 0.01 m/s under NC1).
pub const SPEED_WARNING_M_PER_S: f64 = 0.1;

/// ... and its gradient by more than this, s/m^2 (0.09 1/s of speed per metre; the noise of
/// the per-stand-still estimate is about 2e-7 s/m^2).
pub const GRADIENT_WARNING_S_PER_M2: f64 = 1e-6;

/// Whether a stand-still gave a row.
#[derive(Debug, Clone, PartialEq)]
pub enum RowStatus {
    /// Its row is written.
    Row,
    /// No row, and why.
    NoRow(String),
}

impl RowStatus {
    /// Whether the stand-still gave a row.
    pub fn is_row(&self) -> bool {
        *self == Self::Row
    }
}

impl std::fmt::Display for RowStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Row => f.write_str("row"),
            Self::NoRow(why) => write!(f, "no row: {why}"),
        }
    }
}

impl Serialize for RowStatus {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// One stand-still's report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StandStillReport {
    /// 0-based among the stand-stills found.
    pub index: usize,
    /// Start of the stand-still, s.
    pub start_s: f64,
    /// Its end, s.
    pub end_s: f64,
    /// The averaging window (after the settling time), s.
    pub window_s: f64,
    /// Its joints, rad (m for a prismatic joint).
    pub q_rad: Vec<f64>,
    /// The plan pose it matched (0-based), with a plan.
    pub plan_pose: Option<usize>,
    /// Readings averaged per microphone (moving sender).
    pub readings: Vec<usize>,
    /// Readings left out by the gate per microphone.
    pub rejected: Vec<usize>,
    /// Readings freed of a carrier slip per microphone (counter input).
    pub carrier_slips: Vec<usize>,
    /// Reference readings averaged (all channels).
    pub reference_readings: usize,
    /// A row, or why not.
    pub status: RowStatus,
    /// The fix, m.
    pub position_m: Option<[f64; 3]>,
    /// Its standard deviation per axis, m.
    pub std_m: Option<[f64; 3]>,
    /// Chi-square of the fix's corrected TOF residuals.
    pub chi_square: Option<f64>,
    /// Its degrees of freedom.
    pub degrees_of_freedom: Option<usize>,
    /// Its p-value (none without a degree of freedom).
    pub p_value: Option<f64>,
    /// A microphone left out because the fix was inconsistent with it (0-based).
    pub dropped_microphone: Option<usize>,
}

/// The atmosphere of the reference sender's readings against `MICS.toml`'s, at `MICS.toml`'s
/// atmosphere reference point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReferenceAtmosphere {
    /// The reference point, m.
    pub reference_m: [f64; 3],
    /// Mean over the rows of the per-stand-still estimate of `n_r`, s/m.
    pub n_r_s_per_m: f64,
    /// ... of `n_grad`, s/m^2.
    pub n_grad_s_per_m2: f64,
    /// `1 / n_r`, m/s.
    pub sound_speed_m_per_s: f64,
    /// `MICS.toml`'s `n_r`, s/m.
    pub mics_toml_n_r_s_per_m: f64,
    /// `MICS.toml`'s `n_grad`, s/m^2.
    pub mics_toml_n_grad_s_per_m2: f64,
    /// `MICS.toml`'s speed of sound, m/s.
    pub mics_toml_sound_speed_m_per_s: f64,
}

impl ReferenceAtmosphere {
    /// Whether it differs from `MICS.toml`'s by more than [`SPEED_WARNING_M_PER_S`] or
    /// [`GRADIENT_WARNING_S_PER_M2`].
    pub fn differs(&self) -> bool {
        let dc = self.sound_speed_m_per_s - self.mics_toml_sound_speed_m_per_s;
        let dg = self.n_grad_s_per_m2 - self.mics_toml_n_grad_s_per_m2;
        dc.abs() > SPEED_WARNING_M_PER_S || dg.abs() > GRADIENT_WARNING_S_PER_M2
    }
}
