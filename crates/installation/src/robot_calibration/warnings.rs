//! What turning a recorded run into calibration rows tells its user, as values: each
//! [`RowsWarning`]'s `Display` is the sentence the `calibrate-robot rows` command prints.

use ultrapose_acoustics::consistency::P_VALUE_THRESHOLD;
use ultrapose_ingest::setup::toml_number;
use ultrapose_sim::robot_calibration::AtmosphereHandling;

use super::diagnosis::{atmosphere_cause, short_list};
use super::report::{DRIFT_WARNING_S, GATED_SHARE_WARNING, ReferenceAtmosphere};

/// A warning about a recorded calibration run or one of its stand-stills.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum RowsWarning {
    /// A stand-still's fix was refitted without a microphone that disagreed.
    DroppedMicrophone {
        /// The stand-still (0-based).
        stand_still: usize,
        /// Its start, s.
        start_s: f64,
        /// Its end, s.
        end_s: f64,
        /// The microphone left out.
        microphone: String,
    },
    /// A stand-still gave no row: its fix failed.
    NoRow {
        /// The stand-still (0-based).
        stand_still: usize,
        /// Its start, s.
        start_s: f64,
        /// Its end, s.
        end_s: f64,
        /// Why the fix failed.
        reason: String,
        /// No reading of the moving sender in its window.
        heard_nothing: bool,
    },
    /// Stand-stills whose fix is far from their joints' nominal position, or whose readings
    /// move within the window, gave no row.
    FarFromNominal {
        /// The stand-stills, each with how far (shortened list).
        list: Vec<String>,
        /// The nominal tolerance, mm.
        tolerance_mm: f64,
        /// The clock offset they show, or empty.
        diagnosis: String,
    },
    /// The microphones' averages disagree (chi-square p-value below 1e-6) in stand-stills.
    Disagree {
        /// The stand-stills with their chi-square.
        list: Vec<String>,
        /// The atmosphere handling (names the likely cause).
        atmosphere: AtmosphereHandling,
    },
    /// The reference sender shows another atmosphere than `MICS.toml`'s.
    AtmosphereOff {
        /// What the reference sender shows against `MICS.toml`.
        reference: ReferenceAtmosphere,
        /// `MICS.toml`, as messages name it.
        mics_file: String,
        /// The atmosphere handling the rows were corrected with.
        atmosphere: AtmosphereHandling,
    },
    /// The moving sender's readings drift within windows.
    Drifting {
        /// `k (microphone +x us, ...)` per stand-still.
        list: Vec<String>,
    },
    /// The readings outside the gate bunch at one end of windows.
    OutliersAtAnEnd {
        /// `k (start|end)` per stand-still.
        list: Vec<String>,
    },
    /// Many readings of a microphone were outside the gate.
    Gated {
        /// `k (microphone share %, ...)` per stand-still.
        list: Vec<String>,
    },
    /// Stand-stills fixed from 3 microphones: nothing checks them.
    Unchecked {
        /// `k (without ...)` per stand-still.
        list: Vec<String>,
    },
    /// Stand-stills that match no pose of the plan.
    UnmatchedStandStills {
        /// The stand-stills (0-based).
        stand_stills: Vec<usize>,
    },
    /// Poses of the plan without a stand-still.
    MissingPoses {
        /// The poses (0-based).
        poses: Vec<usize>,
    },
}

fn joined(v: &[usize]) -> String {
    v.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

impl std::fmt::Display for RowsWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::DroppedMicrophone {
                stand_still,
                start_s,
                end_s,
                microphone,
            } => write!(
                f,
                "stand-still {stand_still} ({start_s:.1}-{end_s:.1} s): microphone {microphone} \
                 disagreed with the others (a dead, stuck or echoing receiver?); its average was \
                 left out"
            ),
            Self::NoRow {
                stand_still,
                start_s,
                end_s,
                reason,
                heard_nothing,
            } => write!(
                f,
                "stand-still {stand_still} ({start_s:.1}-{end_s:.1} s): no row: {reason}{}",
                if *heard_nothing {
                    " (no reading of the moving sender in its window: do the readings' and the \
                     joint log's clocks agree?)"
                } else {
                    ""
                }
            ),
            Self::FarFromNominal {
                list,
                tolerance_mm,
                diagnosis,
            } => write!(
                f,
                "stand-stills {} gave no row: {}{diagnosis}",
                short_list(list),
                far_what(*tolerance_mm)
            ),
            Self::Disagree { list, atmosphere } => write!(
                f,
                "in stand-stills {} the microphones' averages disagree (p-value below \
                 {P_VALUE_THRESHOLD:e}): a microphone position, an echo that lasted, a noise model \
                 far from this room's, or {}; the rows are written",
                short_list(list),
                atmosphere_cause(*atmosphere)
            ),
            Self::AtmosphereOff {
                reference: r,
                mics_file,
                atmosphere,
            } => {
                let p = r.reference_m;
                write!(
                    f,
                    "the reference sender's readings put the atmosphere at n_r = {:.6e} s/m \
                     ({:.3} m/s at height {} m), n_grad = {:.3e} s/m^2, but {} says {:.6e} s/m \
                     ({:.3} m/s), n_grad = {:.3e} s/m^2: the rows are corrected for it per \
                     stand-still (AtmosphereHandling::{:?}), but MICS.toml's atmosphere is off for \
                     AtmosphereHandling::Known, for static fixes and for tracking; put the \
                     room's into MICS.toml \
                     ([inverse_speed] n_r_s_per_m = {}, n_grad_s_per_m2 = {}, reference_m = \
                     [{}, {}, {}]), or recalibrate the microphones by microphone calibration \
                     with MicCalibrationOptions::estimate_gradient \
                     (microphones calibrated with a constant speed in a room with a gradient are \
                     biased, which the reference sender does not correct)",
                    r.n_r_s_per_m,
                    r.sound_speed_m_per_s,
                    p[2],
                    r.n_grad_s_per_m2,
                    mics_file,
                    r.mics_toml_n_r_s_per_m,
                    r.mics_toml_sound_speed_m_per_s,
                    r.mics_toml_n_grad_s_per_m2,
                    atmosphere,
                    toml_number(r.n_r_s_per_m),
                    toml_number(r.n_grad_s_per_m2),
                    toml_number(p[0]),
                    toml_number(p[1]),
                    toml_number(p[2])
                )
            }
            Self::Drifting { list } => write!(
                f,
                "the moving sender's readings drift within the windows of stand-stills {} (median of \
                 the last third minus the first, above {} us): the sender was not still, so the \
                 readings' clock may be offset from the joint log's, or StandStillOptions::settle_s is too short",
                short_list(list),
                DRIFT_WARNING_S * 1e6
            ),
            Self::OutliersAtAnEnd { list } => write!(
                f,
                "in stand-stills {} the readings outside the gate bunch at one end of the window: \
                 the sender was still moving there, so the readings' clock is likely offset from \
                 the joint log's (readings at the start: the readings' clock is ahead; at the end: \
                 behind), or the arm settles longer than StandStillOptions::settle_s",
                short_list(list)
            ),
            Self::Gated { list } => write!(
                f,
                "more than {:.0} % of a microphone's readings were outside the gate in stand-stills \
                 {} (echoes, or readings that move within the window)",
                GATED_SHARE_WARNING * 100.0,
                short_list(list)
            ),
            Self::Unchecked { list } => write!(
                f,
                "stand-stills {} are fixed from 3 microphones: nothing checks those rows (a \
                 microphone heard nothing or was left out)",
                short_list(list)
            ),
            Self::UnmatchedStandStills { stand_stills } => write!(
                f,
                "stand-stills {} match no pose of the plan (within 0.5 deg on every joint): the \
                 robot stopped elsewhere too; their rows are written (they are valid data)",
                joined(stand_stills)
            ),
            Self::MissingPoses { poses } => write!(
                f,
                "poses {} of the plan have no stand-still in the joint log (0-based; shorter than \
                 StandStillOptions::min_dwell_s, or not reached)",
                joined(poses)
            ),
        }
    }
}

/// What a refusal against the nominal kinematics means, with the tolerance in mm.
pub(super) fn far_what(tolerance_mm: f64) -> String {
    format!(
        "the fix is more than the nominal tolerance {tolerance_mm} mm \
         (RowsOptions::nominal_tolerance_m) from the nominal forward \
         kinematics of the stand-still's joints, or its readings move more than that within \
         the window (\"at j's\": at stand-still j's nominal position)"
    )
}
