//! Microphone calibration from TOFs averaged at known sender positions (thesis Sec. 7.3):
//! the microphone positions, and optionally the hardware delay, the speed of sound and its
//! vertical gradient (7.6), with the report a person checks before using them (what
//! `ultrapose calibrate-mics` prints): the chi-square test of the fit and, for an
//! inconsistent one, the row whose removal explains it best (leave-one-row-out,
//! [`ultrapose_acoustics::consistency::leave_one_out`]); without `estimate_gradient` the
//! test whether the data need a gradient; the noise of one raw reading for `MICS.toml`; and
//! whether the stated noise of an averaged TOF agrees with the residuals.
//!
//! [`MicCalibrationReport`]'s `Display` is the `MICS.toml` text with its comments, its
//! `Serialize` the JSON of `calibrate-mics --json`.

mod report;

pub use report::{GradientCheck, MicCalibrationWarning, WorstRow};

use std::io::BufRead;

use nalgebra::Point3;
use ultrapose_acoustics::calibration::{
    Calibration, CalibrationSetup, MIN_GRADIENT_HEIGHT_SPREAD_M, calibrate,
};
use ultrapose_acoustics::consistency::{
    ChiSquareTest, P_VALUE_THRESHOLD, calibration_residuals, largest_abs, leave_one_out,
};
use ultrapose_ingest::setup::{CalData, DEFAULT_TOF_STD_S, read_calibration};

use crate::error::{InstallationError, Result};

/// Sender positions with a reading that each microphone needs (its 3 coordinates and its
/// range: thesis Sec. 7.3).
pub const MIN_POSITIONS_PER_MIC: usize = 4;

/// Rows of calibration data beyond which the worst row is not searched (each refit is one
/// small least-squares problem; bounded so a huge file stays fast).
pub const MAX_ROWS_SEARCHED: usize = 2000;

/// Fewest degrees of freedom for the check of the stated noise of an averaged TOF against
/// the residuals (`P(chi2(9) < 1) = 6e-4` under the stated noise).
pub const MIN_NOISE_CHECK_DEGREES_OF_FREEDOM: usize = 9;

/// Where `MICS.toml`'s `tof_std_s` (the noise of ONE raw reading, which `locate` and `track`
/// assume) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ReadingNoise {
    /// Given, s (`--reading-tof-std-s`).
    Given(f64),
    /// Estimated from the residuals: each TOF of the data averages this many raw readings
    /// (`sqrt(chi-square / dof) * tof_std_s * sqrt(N)`, white reading noise assumed).
    PerAverage(u64),
    /// `MICS.toml`'s default, 1e-7 s.
    #[default]
    Default,
}

/// The settings of a calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct MicCalibrationOptions {
    /// Known speed of sound, m/s (else estimated).
    pub sound_speed_m_per_s: Option<f64>,
    /// Known hardware delay, s (else estimated).
    pub hardware_delay_s: Option<f64>,
    /// Standard deviation of one averaged TOF of the data, s: weights the fit.
    pub tof_std_s: f64,
    /// Where the written `tof_std_s` comes from.
    pub reading_noise: ReadingNoise,
    /// Data lines (1-based) left out.
    pub exclude_lines: Vec<u64>,
    /// Estimate the vertical gradient of the inverse sound speed (7.6).
    pub estimate_gradient: bool,
    /// The reference point of the gradient, m (default: the senders' centroid).
    pub gradient_reference_m: Option<Point3<f64>>,
}

impl Default for MicCalibrationOptions {
    fn default() -> Self {
        Self {
            sound_speed_m_per_s: None,
            hardware_delay_s: None,
            tof_std_s: 1e-7,
            reading_noise: ReadingNoise::Default,
            exclude_lines: Vec::new(),
            estimate_gradient: false,
            gradient_reference_m: None,
        }
    }
}

impl MicCalibrationOptions {
    /// Checks the ranges: [`Self::tof_std_s`] and a given reading noise in (0, 1) s, a known
    /// sound speed in (0, 10000) m/s, a known hardware delay in (-1, 1) s, at least one
    /// reading per average, a gradient reference within 50 m of the origin. Made by
    /// [`calibrate_microphones`] (and so [`calibrate_from`]) before it reads anything else.
    ///
    /// # Errors
    /// [`InstallationError::OptionOutOfRange`] naming the field
    /// (`MicCalibrationOptions::tof_std_s`) and the accepted range.
    pub fn validate(&self) -> Result<()> {
        let out = |option, value: String, accepted: &str| {
            Err(InstallationError::OptionOutOfRange {
                option,
                value,
                accepted: accepted.into(),
                note: "",
            })
        };
        if !(self.tof_std_s > 0.0 && self.tof_std_s < 1.0) {
            return out(
                "MicCalibrationOptions::tof_std_s",
                self.tof_std_s.to_string(),
                "(0, 1) s",
            );
        }
        if let Some(c) = self.sound_speed_m_per_s
            && !(c > 0.0 && c < 1e4)
        {
            return out(
                "MicCalibrationOptions::sound_speed_m_per_s",
                c.to_string(),
                "(0, 10000) m/s",
            );
        }
        if let Some(h) = self.hardware_delay_s
            && !(h.is_finite() && h.abs() < 1.0)
        {
            return out(
                "MicCalibrationOptions::hardware_delay_s",
                h.to_string(),
                "(-1, 1) s",
            );
        }
        match self.reading_noise {
            ReadingNoise::Given(s) if !(s > 0.0 && s < 1.0) => {
                return out(
                    "ReadingNoise::Given reading_tof_std_s",
                    s.to_string(),
                    "(0, 1) s",
                );
            }
            ReadingNoise::PerAverage(0) => {
                return out(
                    "ReadingNoise::PerAverage readings_per_average",
                    "0".into(),
                    "[1, inf) readings",
                );
            }
            _ => {}
        }
        if let Some(p) = &self.gradient_reference_m {
            crate::options::check_position("MicCalibrationOptions::gradient_reference_m", p)?;
        }
        Ok(())
    }
}

/// The result of a calibration and what it says about itself.
#[derive(Debug, Clone)]
pub struct MicCalibrationReport {
    /// The calibration data, as messages name it.
    pub source_name: String,
    /// The microphones' names, in column order.
    pub names: Vec<String>,
    /// Sender positions used.
    pub positions: usize,
    /// The calibration.
    pub calibration: Calibration,
    /// Its chi-square test (`None`: no degree of freedom).
    pub test: Option<ChiSquareTest>,
    /// For an inconsistent calibration: the row that explains it best.
    pub worst_row: Option<WorstRow>,
    /// Without `estimate_gradient`: the gradient test (`None` when the positions do not span
    /// enough height).
    pub gradient_check: Option<GradientCheck>,
    /// The `tof_std_s` to write, s.
    pub tof_std_s: f64,
    /// Where it comes from: `given`, `estimated` or `default`.
    pub tof_std_s_source: &'static str,
    /// Its comment in `MICS.toml`.
    pub tof_std_s_note: String,
    /// The stated noise of one averaged TOF, s.
    pub calibration_tof_std_s: f64,
    /// Lines left out, sorted.
    pub excluded_lines: Vec<u64>,
    /// What the user should hear, in order.
    pub warnings: Vec<MicCalibrationWarning>,
}

impl MicCalibrationReport {
    /// Whether the chi-square is implausible (p-value below 1e-6).
    pub fn is_inconsistent(&self) -> bool {
        self.test.is_some_and(|t| !t.is_consistent())
    }
}

/// Reads calibration data (`CAL.csv`, `ultrapose_ingest::setup::read_calibration`) from
/// `input` (named `source_name` in messages) and calibrates.
///
/// # Errors
/// The reader's located errors, and those of [`calibrate_microphones`].
pub fn calibrate_from(
    input: impl BufRead,
    source_name: &str,
    options: &MicCalibrationOptions,
) -> Result<MicCalibrationReport> {
    options.validate()?;
    let data = read_calibration(input, source_name.to_string())?;
    calibrate_microphones(data, source_name, options)
}

/// The row (of `lines`) without which the rest is most plausible, and its worst microphone;
/// without a usable refit, the largest residual of the calibration itself.
fn find_worst_row(
    senders: &[Point3<f64>],
    tofs: &[Vec<Option<f64>>],
    lines: &[u64],
    names: &[String],
    cal: &Calibration,
    setup: &CalibrationSetup,
) -> Option<WorstRow> {
    let refit = |j: usize| {
        let s: Vec<Point3<f64>> = (senders.iter().enumerate())
            .filter(|(k, _)| *k != j)
            .map(|(_, p)| *p)
            .collect();
        let t: Vec<Vec<Option<f64>>> = (tofs.iter().enumerate())
            .filter(|(k, _)| *k != j)
            .map(|(_, r)| r.clone())
            .collect();
        calibrate(&s, &t, setup).ok()
    };
    // Ranked by the p-value of each refit's chi-square for its own degrees of freedom: a row
    // with missing readings removes fewer readings, so a raw chi-square would favour complete
    // rows ([`ultrapose_acoustics::consistency::more_plausible`]). Refits without degrees of
    // freedom say nothing and are skipped.
    let best = if senders.len() <= MAX_ROWS_SEARCHED {
        let mut tests = vec![None; senders.len()];
        leave_one_out(&mut tests, |j| {
            let c = refit(j)?;
            ChiSquareTest::new(c.chi_square, c.degrees_of_freedom)
        })
        .most_plausible
    } else {
        None
    };
    if let Some((j, test)) = best
        && let Some(without) = refit(j)
    {
        let r = calibration_residuals(&senders[j..=j], &tofs[j..=j], &without, setup.tof_sigma_s);
        let (i, v) = largest_abs(&r[0])?;
        return Some(WorstRow {
            line: lines[j],
            microphone: names[i].clone(),
            normalized_residual: v,
            chi_square_without: Some(test.chi_square),
            degrees_of_freedom_without: Some(test.degrees_of_freedom),
            p_value_without: Some(test.p_value),
        });
    }
    let r = calibration_residuals(senders, tofs, cal, setup.tof_sigma_s);
    let (j, (i, v)) = r
        .iter()
        .enumerate()
        .filter_map(|(j, row)| largest_abs(row).map(|x| (j, x)))
        .max_by(|a, b| a.1.1.abs().total_cmp(&b.1.1.abs()))?;
    Some(WorstRow {
        line: lines[j],
        microphone: names[i].clone(),
        normalized_residual: v,
        chi_square_without: None,
        degrees_of_freedom_without: None,
        p_value_without: None,
    })
}

/// Checks every microphone has [`MIN_POSITIONS_PER_MIC`] positions with its reading.
fn check_positions(
    source_name: &str,
    names: &[String],
    tofs: &[Vec<Option<f64>>],
    lines: &[u64],
    after_exclusion: bool,
) -> Result<()> {
    for (i, name) in names.iter().enumerate() {
        let seen: Vec<u64> = (tofs.iter().zip(lines))
            .filter(|(row, _)| row[i].is_some())
            .map(|(_, l)| *l)
            .collect();
        if seen.len() < MIN_POSITIONS_PER_MIC {
            let at = if seen.is_empty() {
                "no data row".to_string()
            } else {
                let l: Vec<String> = seen.iter().map(u64::to_string).collect();
                let s = if seen.len() == 1 { "" } else { "s" };
                format!("line{s} {}", l.join(", "))
            };
            return Err(InstallationError::TooFewCalibrationPositions {
                source_name: source_name.to_string(),
                microphone: name.clone(),
                column: i + 4,
                seen: seen.len(),
                at,
                after_exclusion,
                minimum: MIN_POSITIONS_PER_MIC,
            });
        }
    }
    Ok(())
}

/// Calibrates the microphones from `data` (named `source_name` in messages).
///
/// # Errors
/// [`InstallationError::OptionOutOfRange`] ([`MicCalibrationOptions::validate`]),
/// [`InstallationError::ExcludedLineNotARow`], [`InstallationError::TooFewCalibrationPositions`],
/// [`InstallationError::MicCalibration`] (the solver's error, with what was calibrated),
/// [`InstallationError::NoDegreesOfFreedomForReadingNoise`],
/// [`InstallationError::ReadingNoiseOutOfRange`].
pub fn calibrate_microphones(
    data: CalData,
    source_name: &str,
    options: &MicCalibrationOptions,
) -> Result<MicCalibrationReport> {
    options.validate()?;
    let names = data.microphones;
    for &l in &options.exclude_lines {
        if !data.rows.iter().any(|r| r.line == l) {
            let mut lines: Vec<String> = data
                .rows
                .iter()
                .take(10)
                .map(|r| r.line.to_string())
                .collect();
            if data.rows.len() > 10 {
                lines.push("...".into());
            }
            return Err(InstallationError::ExcludedLineNotARow {
                source_name: source_name.to_string(),
                line: l,
                lines: lines.join(", "),
            });
        }
    }
    let rows: Vec<_> = (data.rows.into_iter())
        .filter(|r| !options.exclude_lines.contains(&r.line))
        .collect();
    let lines: Vec<u64> = rows.iter().map(|r| r.line).collect();
    let senders: Vec<Point3<f64>> = rows.iter().map(|r| Point3::from(r.sender_m)).collect();
    let tofs: Vec<Vec<Option<f64>>> = rows.into_iter().map(|r| r.tofs_s).collect();
    // Each microphone needs 4 sender positions with a reading of its own: say which one has
    // too few (the solver would only say that one has).
    let excluded = !options.exclude_lines.is_empty();
    check_positions(source_name, &names, &tofs, &lines, excluded)?;
    let setup = CalibrationSetup {
        sound_speed_m_per_s: options.sound_speed_m_per_s,
        hardware_delay_s: options.hardware_delay_s,
        tof_sigma_s: options.tof_std_s,
        estimate_gradient: options.estimate_gradient,
        gradient_reference_m: options.gradient_reference_m,
        ..Default::default()
    };
    let cal = calibrate(&senders, &tofs, &setup).map_err(|error| {
        let context = if options.estimate_gradient {
            format!(
                "calibrating from {source_name} with MicCalibrationOptions::estimate_gradient (the \
                 gradient needs \
                 sender positions whose heights spread by at least {MIN_GRADIENT_HEIGHT_SPREAD_M} \
                 m RMS; without MicCalibrationOptions::estimate_gradient a constant speed is \
                 estimated)"
            )
        } else {
            format!("calibrating from {source_name}")
        };
        InstallationError::MicCalibration { context, error }
    })?;
    let mut warnings = Vec::new();
    // Without --estimate-gradient: does the data need a gradient? (A constant speed in a room
    // with one biases the microphones, and every fix and robot calibration after them.)
    let with_gradient = (!options.estimate_gradient)
        .then(|| {
            let gradient_setup = CalibrationSetup {
                estimate_gradient: true,
                ..setup
            };
            calibrate(&senders, &tofs, &gradient_setup).ok()
        })
        .flatten();
    let gradient_check = with_gradient.as_ref().and_then(|with| {
        let g = with.gradient?;
        let scale = if with.degrees_of_freedom > 0 {
            (with.chi_square / with.degrees_of_freedom as f64).max(1.0)
        } else {
            1.0
        };
        let drop = ((cal.chi_square - with.chi_square) / scale).max(0.0);
        let p = ChiSquareTest::new(drop, 1)?.p_value;
        Some(GradientCheck {
            n_grad_s_per_m2: g.model.n_grad_s_per_m2,
            n_grad_std_s_per_m2: g.n_grad_std_s_per_m2,
            chi_square_drop: drop,
            p_value: p,
            significant: p < P_VALUE_THRESHOLD,
        })
    });
    let source = source_name.to_string();
    if let Some(check) = gradient_check.filter(|g| g.significant) {
        warnings.push(MicCalibrationWarning::Gradient {
            source_name: source.clone(),
            check,
        });
    }
    if let Some(g) = &cal.gradient
        && g.n_grad_std_s_per_m2 > 1e-6
    {
        warnings.push(MicCalibrationWarning::GradientPoorlyDetermined {
            source_name: source.clone(),
            n_grad_s_per_m2: g.model.n_grad_s_per_m2,
            n_grad_std_s_per_m2: g.n_grad_std_s_per_m2,
            height_spread_m: g.height_spread_m,
        });
    }
    let test = ChiSquareTest::new(cal.chi_square, cal.degrees_of_freedom);
    let inconsistent = test.filter(|t| !t.is_consistent());
    let worst_row =
        inconsistent.and_then(|_| find_worst_row(&senders, &tofs, &lines, &names, &cal, &setup));
    if let Some(test) = inconsistent {
        warnings.push(MicCalibrationWarning::Inconsistent {
            source_name: source.clone(),
            test,
            worst_row: worst_row.clone(),
        });
    }
    // MICS.toml's tof_std_s is the noise of one raw reading (what locate and track weight
    // each reading with), not tof_std_s here, the noise of one averaged calibration TOF.
    let (reading, reading_source, note) = match options.reading_noise {
        ReadingNoise::Given(s) => (s, "given", "given by ReadingNoise::Given".to_string()),
        ReadingNoise::PerAverage(n) => {
            if cal.degrees_of_freedom == 0 {
                return Err(InstallationError::NoDegreesOfFreedomForReadingNoise {
                    source_name: source,
                });
            }
            let averaged =
                (cal.chi_square / cal.degrees_of_freedom as f64).sqrt() * options.tof_std_s;
            let s = averaged * (n as f64).sqrt();
            if !(s > 0.0 && s < 1.0) {
                return Err(InstallationError::ReadingNoiseOutOfRange {
                    readings: n,
                    estimate_s: s,
                });
            }
            let mut note = format!(
                "estimated from the calibration residuals: one averaged TOF {averaged:.3e} s \
                 (sqrt(chi-square / degrees of freedom) * MicCalibrationOptions::tof_std_s) times sqrt({n}) readings \
                 per average"
            );
            if inconsistent.is_some() {
                note.push_str(
                    "; the calibration is inconsistent, so the estimate includes the outlier: \
                     check it",
                );
                warnings.push(MicCalibrationWarning::ReadingNoiseFromInconsistent {
                    source_name: source.clone(),
                    tof_std_s: s,
                });
            }
            (s, "estimated", note)
        }
        ReadingNoise::Default => (
            DEFAULT_TOF_STD_S,
            "default",
            "MICS.toml's default, not measured (give ReadingNoise::Given, or \
             ReadingNoise::PerAverage to estimate it)"
                .to_string(),
        ),
    };
    // The stated noise of an averaged TOF against the residuals: a reduced chi-square below
    // 1/9 says it is more than 3x too large; above 9 more than 3x too small, unless what the
    // other warnings name explains it: without the worst row, or with the gradient the data
    // need, the reduced chi-square is below 9 (one outlier or a missing gradient is not the
    // noise level).
    if let Some(t) = test.filter(|t| t.degrees_of_freedom >= MIN_NOISE_CHECK_DEGREES_OF_FREEDOM) {
        let without_worst = worst_row
            .as_ref()
            .and_then(|w| Some(w.chi_square_without? / w.degrees_of_freedom_without? as f64));
        let with_needed_gradient = with_gradient
            .as_ref()
            .filter(|_| gradient_check.is_some_and(|g| g.significant))
            .filter(|w| w.degrees_of_freedom > 0)
            .map(|w| w.chi_square / w.degrees_of_freedom as f64);
        let explained = [without_worst, with_needed_gradient]
            .into_iter()
            .flatten()
            .any(|r| r <= 9.0);
        if t.reduced() < 1.0 / 9.0 || (t.reduced() > 9.0 && !explained) {
            warnings.push(MicCalibrationWarning::StatedNoise {
                source_name: source.clone(),
                tof_std_s: options.tof_std_s,
                reduced_chi_square: t.reduced(),
                degrees_of_freedom: t.degrees_of_freedom,
            });
        }
    }
    let mut excluded_lines = options.exclude_lines.clone();
    excluded_lines.sort_unstable();
    excluded_lines.dedup();
    Ok(MicCalibrationReport {
        source_name: source,
        names,
        positions: senders.len(),
        calibration: cal,
        test,
        worst_row,
        gradient_check,
        tof_std_s: reading,
        tof_std_s_source: reading_source,
        tof_std_s_note: note,
        calibration_tof_std_s: options.tof_std_s,
        excluded_lines,
        warnings,
    })
}
