//! Static position fixes with their covariance and diagnosis, one per sample of a recording
//! (what `ultrapose locate` does): the linear solution (1.2) or the planar two-solution case,
//! refined by weighted least squares with the covariance (7.4)
//! ([`ultrapose_acoustics::multilateration::locate`]); a fix whose chi-square is implausible
//! for its degrees of freedom is diagnosed by leaving one reading out at a time
//! ([`ultrapose_acoustics::consistency::leave_one_out`]), and optionally refitted without its
//! likely outlier.
//!
//! [`StaticFixes`] streams: it reads one sample at a time from any
//! [`MeasurementSource`] (memory stays bounded for a recording of any size) and yields one
//! [`Fix`] per sample; [`StaticFixes::summary`] counts them and checks the stated TOF noise
//! against what the fixes show ([`check`]).
//!
//! ```
//! use nalgebra::Point3;
//! use ultrapose_acoustics::multilateration::TofModel;
//! use ultrapose_ingest::setup::{Mics, TofReader};
//! use ultrapose_installation::fixes::{FixOptions, StaticFixes, TofRows};
//!
//! let positions_m = vec![
//!     Point3::new(1.5, 0.149, 0.0),
//!     Point3::new(0.5, 1.149, 0.0),
//!     Point3::new(0.5, 0.149, 1.0),
//!     Point3::new(-0.3, -0.5, 0.8),
//! ];
//! let model = TofModel::constant(343.2);
//! let sender = Point3::new(0.6, 0.2, 0.05);
//! let mut csv = String::from("time_s,M1,M2,M3,M4\n0");
//! for m in &positions_m {
//!     csv.push_str(&format!(",{:.12e}", model.tof(&sender, m)));
//! }
//! let mics = Mics {
//!     names: ["M1", "M2", "M3", "M4"].map(String::from).to_vec(),
//!     positions_m,
//!     sigmas_s: vec![1e-7; 4],
//!     model,
//! };
//! let reader = TofReader::new(csv.as_bytes(), "tof.csv", &mics.names).unwrap();
//! let mut fixes = StaticFixes::new(&mics, TofRows::new(reader, "tof.csv", &mics.names),
//!     FixOptions::default()).unwrap();
//! let fix = fixes.next().unwrap().unwrap();
//! let p = fix.position().unwrap().position_m;
//! assert!((p - sender).norm() < 1e-8); // 12 digits of TOF: about 1e-9 m
//! assert_eq!(fix.diagnosis.status(), "ok");
//! assert_eq!(fixes.summary().fixes, 1);
//! ```

pub mod check;
mod diagnosis;
mod source;

pub use check::{NoiseCheck, UncertaintyCheck};
pub use diagnosis::{FixDiagnosis, Inconsistency, OUTLIER_CHI_SQUARE_MARGIN, OutlierVerdict};
pub use source::TofRows;

use nalgebra::Point3;
use ultrapose_acoustics::AcousticsError;
use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD};
use ultrapose_acoustics::multilateration::{self, NlsOptions};
use ultrapose_ingest::MeasurementSource;
use ultrapose_ingest::setup::Mics;

use crate::error::{InstallationError, Result};

/// Settings of a run of static fixes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FixOptions {
    /// Prior sender position, m, for the first fix: it chooses between the mirror solutions
    /// of coplanar microphones (later fixes use the previous fix).
    pub initial_guess_m: Option<Point3<f64>>,
    /// For an inconsistent fix whose likely outlier is identified: yield the refit without
    /// that reading ([`FixDiagnosis::OutlierDropped`]) when it is consistent.
    pub drop_outlier: bool,
    /// The least-squares settings.
    pub nls: NlsOptions,
}

impl FixOptions {
    /// Checks the ranges: a prior position within 50 m of the origin, a positive finite
    /// step tolerance (m) and at least one iteration. Made by [`StaticFixes::new`].
    ///
    /// # Errors
    /// [`InstallationError::OptionOutOfRange`] naming the field
    /// (`FixOptions::initial_guess_m`) and the accepted range.
    pub fn validate(&self) -> Result<()> {
        if let Some(p) = &self.initial_guess_m {
            crate::options::check_position("FixOptions::initial_guess_m", p)?;
        }
        let tol = self.nls.step_tolerance_m;
        if !(tol.is_finite() && tol > 0.0) {
            return Err(InstallationError::OptionOutOfRange {
                option: "FixOptions::nls.step_tolerance_m",
                value: tol.to_string(),
                accepted: "(0, inf) m".into(),
                note: "",
            });
        }
        if self.nls.max_iterations == 0 {
            return Err(InstallationError::OptionOutOfRange {
                option: "FixOptions::nls.max_iterations",
                value: "0".into(),
                accepted: "[1, inf)".into(),
                note: "",
            });
        }
        Ok(())
    }
}

/// One sample's fix and its diagnosis.
#[derive(Debug, Clone, PartialEq)]
pub struct Fix {
    /// Line of the sample in its source, 1-based.
    pub line: u64,
    /// The sample time, s.
    pub time_s: f64,
    /// Readings of the sample (TOFs present).
    pub readings: usize,
    /// The fix (after dropping the outlier, for [`FixDiagnosis::OutlierDropped`]), or why
    /// there is none.
    pub result: std::result::Result<multilateration::Fix, AcousticsError>,
    /// The chi-square test of the fix given (`None`: no degree of freedom, or no fix).
    pub test: Option<ChiSquareTest>,
    /// What the residuals say.
    pub diagnosis: FixDiagnosis,
}

impl Fix {
    /// The position fix, when there is one.
    pub fn position(&self) -> Option<&multilateration::Fix> {
        self.result.as_ref().ok()
    }

    /// The microphone the diagnosis names (`worst_microphone` of POSITIONS.csv): the largest
    /// standardized residual of an inconsistent fix (5 or more readings), the dropped reading
    /// of [`FixDiagnosis::OutlierDropped`]; empty otherwise.
    pub fn worst_microphone(&self) -> &str {
        self.diagnosis.worst_microphone()
    }
}

/// Counts of a run of static fixes and the check of the stated noise against the fixes.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct FixSummary {
    /// Samples read.
    pub rows: u64,
    /// Samples with a fix.
    pub fixes: u64,
    /// Samples without a fix.
    pub failed: u64,
    /// Samples without a fix for want of a prior between mirror solutions (ambiguous, or
    /// coplanar microphones).
    pub ambiguous: u64,
    /// Fixes with status `inconsistent`.
    pub inconsistent: u64,
    /// Fixes with status `outlier_dropped`.
    pub dropped: u64,
    /// Whether an initial guess was given.
    #[serde(skip)]
    pub had_initial_guess: bool,
    /// The stated TOF noise against the fixes ([`check::UncertaintyCheck`]).
    pub uncertainty: UncertaintyCheck,
}

impl FixSummary {
    /// Why the run gave nothing to write: no fix at all. `None` when there is a fix.
    pub fn nothing_fixed(&self) -> Option<NoFixes> {
        if self.fixes > 0 {
            None
        } else if self.failed > 0 {
            Some(NoFixes::NoneFixed {
                failed: self.failed,
                needs_initial_guess: self.ambiguous > 0 && !self.had_initial_guess,
            })
        } else {
            Some(NoFixes::NoDataRows)
        }
    }

    /// What the user should hear about the run as a whole, in order: inconsistent fixes,
    /// dropped outliers, stated uncertainty against the fixes.
    pub fn warnings(&self) -> Vec<FixWarning> {
        let mut w = Vec::new();
        if self.inconsistent > 0 {
            w.push(FixWarning::Inconsistent {
                inconsistent: self.inconsistent,
                fixes: self.fixes,
            });
        }
        if self.dropped > 0 {
            w.push(FixWarning::OutliersDropped {
                dropped: self.dropped,
                fixes: self.fixes,
            });
        }
        w.extend(self.uncertainty.warnings().map(FixWarning::Uncertainty));
        w
    }
}

impl std::fmt::Display for FixSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} fixes, {} rows without a fix",
            self.fixes, self.failed
        )
    }
}

/// Why a run of static fixes has nothing to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoFixes {
    /// Every sample failed.
    NoneFixed {
        /// Samples read.
        failed: u64,
        /// Some failed for want of a prior between mirror solutions and none was given.
        needs_initial_guess: bool,
    },
    /// The source has no samples.
    NoDataRows,
}

impl std::fmt::Display for NoFixes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoneFixed {
                failed,
                needs_initial_guess,
            } => {
                let hint = if *needs_initial_guess {
                    "; with 3 microphones (or coplanar ones) give FixOptions::initial_guess_m (a \
                     point on the sender's side) to choose between the two mirror solutions"
                } else {
                    ""
                };
                write!(
                    f,
                    "none of the {failed} rows could be fixed (reasons above){hint}; nothing written"
                )
            }
            Self::NoDataRows => write!(
                f,
                "no fix: the file has no data rows (only its header); nothing written"
            ),
        }
    }
}

/// What a run of static fixes tells its user as a whole.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum FixWarning {
    /// Fixes inconsistent with the stated TOF noise.
    Inconsistent {
        /// Inconsistent fixes.
        inconsistent: u64,
        /// All fixes.
        fixes: u64,
    },
    /// Fixes written without their likely outlier (a note rather than a warning).
    OutliersDropped {
        /// Such fixes.
        dropped: u64,
        /// All fixes.
        fixes: u64,
    },
    /// The stated uncertainty and what the fixes show disagree by more than a factor 3.
    Uncertainty(NoiseCheck),
}

impl FixWarning {
    /// Whether a terminal shows it as a warning (`warning: ` before it) or as a note.
    pub fn is_warning(&self) -> bool {
        !matches!(self, Self::OutliersDropped { .. })
    }
}

impl std::fmt::Display for FixWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Inconsistent {
                inconsistent,
                fixes,
            } => write!(
                f,
                "{inconsistent} of {fixes} fixes are inconsistent with the stated TOF noise \
                 (chi-square p-value below {P_VALUE_THRESHOLD:e}; status `inconsistent`): their \
                 covariance is not their uncertainty"
            ),
            Self::OutliersDropped { dropped, fixes } => write!(
                f,
                "{dropped} of {fixes} fixes dropped their likely outlier (FixOptions::drop_outlier; status \
                 `outlier_dropped`, worst_microphone names the dropped reading)"
            ),
            Self::Uncertainty(c) => c.fmt(f),
        }
    }
}

/// Static fixes of the samples of a source, one [`Fix`] per sample (an iterator of
/// `Result<Fix>`: an error of the source ends it). The sample's channels are matched to
/// the microphones by name. Reading and fixing a consistent sample does not allocate; an
/// inconsistent one's diagnosis does (its leave-one-out refits and the names it gives).
pub struct StaticFixes<'m, S> {
    mics: &'m Mics,
    source: S,
    options: FixOptions,
    /// Microphone of each channel of the source.
    microphone_of_channel: Vec<usize>,
    /// The sample's TOFs, one per microphone.
    tofs_s: Vec<Option<f64>>,
    /// The prior of the next fix.
    prior: Option<Point3<f64>>,
    summary: FixSummary,
    check: check::Accumulator,
    done: bool,
}

impl<'m, S: MeasurementSource> StaticFixes<'m, S> {
    /// Fixes of `source`'s samples with the microphones `mics`.
    ///
    /// # Errors
    /// [`InstallationError::OptionOutOfRange`] ([`FixOptions::validate`]);
    /// [`InstallationError::UnknownChannel`] for a channel that is not a microphone;
    /// [`InstallationError::NotTofs`] for a source of counter readings (static fixes need
    /// TOFs: convert the counts first).
    pub fn new(mics: &'m Mics, source: S, options: FixOptions) -> Result<Self> {
        options.validate()?;
        if source.kind() != ultrapose_ingest::ValueKind::TofS {
            return Err(InstallationError::NotTofs {
                source_name: source.source_name().to_string(),
            });
        }
        let microphone_of_channel = source
            .channels()
            .iter()
            .map(|c| {
                mics.names.iter().position(|n| n == c).ok_or_else(|| {
                    InstallationError::UnknownChannel {
                        source_name: source.source_name().to_string(),
                        channel: c.clone(),
                        mics_file: "the microphones".into(),
                        accepted: format!("accepted: {}", mics.names.join(", ")),
                    }
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            mics,
            source,
            options,
            microphone_of_channel,
            tofs_s: vec![None; mics.names.len()],
            prior: options.initial_guess_m,
            summary: FixSummary {
                had_initial_guess: options.initial_guess_m.is_some(),
                ..FixSummary::default()
            },
            check: check::Accumulator::default(),
            done: false,
        })
    }

    /// The counts and checks so far (complete once the iterator has ended).
    pub fn summary(&self) -> FixSummary {
        let mut s = self.summary.clone();
        s.uncertainty = self.check.result();
        s
    }

    /// The source (e.g. for its skip counts).
    pub fn source(&self) -> &S {
        &self.source
    }

    /// The prior the next fix uses: the last fix, or the initial guess before the first.
    pub fn prior(&self) -> Option<Point3<f64>> {
        self.prior
    }

    fn fix_sample(&mut self, line: u64, time_s: f64) -> Fix {
        let mics = self.mics;
        let tofs = &self.tofs_s;
        let readings = tofs.iter().filter(|t| t.is_some()).count();
        self.summary.rows += 1;
        let located = multilateration::locate(
            &mics.positions_m,
            tofs,
            &mics.sigmas_s,
            &mics.model,
            self.prior,
            &self.options.nls,
        );
        let fix = match located {
            Ok(fix) => fix,
            Err(e) => {
                self.summary.failed += 1;
                if matches!(
                    e,
                    AcousticsError::AmbiguousSolution { .. }
                        | AcousticsError::CoplanarPoints { .. }
                ) {
                    self.summary.ambiguous += 1;
                }
                return Fix {
                    line,
                    time_s,
                    readings,
                    diagnosis: FixDiagnosis::NoFix(e.clone()),
                    result: Err(e),
                    test: None,
                };
            }
        };
        let (fix, test, diagnosis) = diagnosis::diagnose(
            mics,
            tofs,
            fix,
            self.options.drop_outlier,
            &self.options.nls,
        );
        match &diagnosis {
            FixDiagnosis::Inconsistent(_) => self.summary.inconsistent += 1,
            FixDiagnosis::OutlierDropped { .. } => self.summary.dropped += 1,
            _ => {}
        }
        self.summary.fixes += 1;
        self.check.add(&fix);
        self.prior = Some(fix.position_m);
        Fix {
            line,
            time_s,
            readings,
            result: Ok(fix),
            test,
            diagnosis,
        }
    }
}

impl<S: MeasurementSource> Iterator for StaticFixes<'_, S> {
    type Item = Result<Fix>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let (line, time_s) = match self.source.next_measurement() {
            Ok(Some(m)) => {
                self.tofs_s.fill(None);
                for (c, v) in m.values.iter().enumerate() {
                    if let Some(&i) = self.microphone_of_channel.get(c) {
                        self.tofs_s[i] = *v;
                    }
                }
                (m.line, m.time_s)
            }
            Ok(None) => {
                self.done = true;
                return None;
            }
            Err(e) => {
                self.done = true;
                return Some(Err(e.into()));
            }
        };
        Some(Ok(self.fix_sample(line, time_s)))
    }
}
