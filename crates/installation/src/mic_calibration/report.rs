//! The calibration report's parts, its warnings, its `MICS.toml` text (`Display`) and its
//! JSON (`Serialize`).

use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD};
use ultrapose_ingest::setup::{InverseSpeedSection, MicrophoneEntry, MicsFile, toml_number};

use super::MicCalibrationReport;

/// The row of the calibration data that explains most of an implausible chi-square.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WorstRow {
    /// Its line, 1-based.
    pub line: u64,
    /// The microphone of that row with the largest normalized residual.
    pub microphone: String,
    /// That residual in TOF standard deviations (the prediction error of the calibration
    /// without the row, or the residual of the full calibration when it could not be redone).
    pub normalized_residual: f64,
    /// The calibration without the row: chi-square, degrees of freedom, p-value (None when
    /// the rest is too few rows).
    pub chi_square_without: Option<f64>,
    /// See `chi_square_without`.
    pub degrees_of_freedom_without: Option<usize>,
    /// See `chi_square_without`.
    pub p_value_without: Option<f64>,
}

/// Without `estimate_gradient`: the gradient fitted anyway, and whether the data need it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GradientCheck {
    /// The fitted gradient n_grad, s/m^2.
    pub n_grad_s_per_m2: f64,
    /// Its standard deviation, s/m^2.
    pub n_grad_std_s_per_m2: f64,
    /// Chi-square of the constant-speed fit minus that of the gradient fit, divided by the
    /// gradient fit's reduced chi-square when that is above 1 (a likelihood-ratio test with
    /// 1 degree of freedom that does not trust the stated noise).
    pub chi_square_drop: f64,
    /// Its p-value.
    pub p_value: f64,
    /// p-value below 1e-6: `MICS.toml`'s constant speed leaves out a real gradient.
    pub significant: bool,
}

/// What a calibration tells its user; `Display` is one paragraph naming the data file.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum MicCalibrationWarning {
    /// The data show a gradient that a constant speed leaves out.
    Gradient {
        /// The data.
        source_name: String,
        /// The test.
        check: GradientCheck,
    },
    /// The estimated gradient is poorly determined.
    GradientPoorlyDetermined {
        /// The data.
        source_name: String,
        /// n_grad, s/m^2.
        n_grad_s_per_m2: f64,
        /// Its standard deviation, s/m^2.
        n_grad_std_s_per_m2: f64,
        /// RMS spread of the sender heights, m.
        height_spread_m: f64,
    },
    /// The chi-square is implausible.
    Inconsistent {
        /// The data.
        source_name: String,
        /// The test.
        test: ChiSquareTest,
        /// The row that explains it best.
        worst_row: Option<WorstRow>,
    },
    /// The reading noise was estimated from an inconsistent calibration.
    ReadingNoiseFromInconsistent {
        /// The data.
        source_name: String,
        /// The estimate, s.
        tof_std_s: f64,
    },
    /// The stated noise of one averaged TOF and the residuals disagree by more than a
    /// factor 3 (reduced chi-square below 1/9 or above 9).
    StatedNoise {
        /// The data.
        source_name: String,
        /// The stated noise, s.
        tof_std_s: f64,
        /// The reduced chi-square.
        reduced_chi_square: f64,
        /// Its degrees of freedom.
        degrees_of_freedom: usize,
    },
}

impl MicCalibrationWarning {
    /// The label of its `MICS.toml` comment (`# WARNING (label): ...`), for those written
    /// there.
    pub fn file_label(&self) -> Option<&'static str> {
        match self {
            Self::Gradient { .. } => Some("gradient"),
            Self::Inconsistent { .. } => Some("status inconsistent"),
            Self::StatedNoise { .. } => Some("MicCalibrationOptions::tof_std_s"),
            _ => None,
        }
    }
}

impl std::fmt::Display for MicCalibrationWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Gradient { source_name, check } => write!(
                f,
                "{source_name}: the data show a vertical sound-speed gradient that MICS.toml's \
                 constant speed leaves out: n_grad = {:.3e} +- {:.1e} s/m^2 (chi-square {:.1} \
                 lower with it, p-value {:.1e} < {P_VALUE_THRESHOLD:e}); the microphone \
                 positions are biased by it. Rerun with MicCalibrationOptions::estimate_gradient \
                 (and MicCalibrationOptions::gradient_reference_m at the reference sender) to \
                 write the [inverse_speed] table",
                check.n_grad_s_per_m2,
                check.n_grad_std_s_per_m2,
                check.chi_square_drop,
                check.p_value
            ),
            Self::GradientPoorlyDetermined {
                source_name,
                n_grad_s_per_m2,
                n_grad_std_s_per_m2,
                height_spread_m,
            } => write!(
                f,
                "{source_name}: the gradient is poorly determined: n_grad = {n_grad_s_per_m2:.3e} \
                 +- {n_grad_std_s_per_m2:.1e} s/m^2 (sd above 1e-6 s/m^2, about 0.15 degC/m); \
                 spread the sender positions more in height (now {height_spread_m:.3} m RMS) or \
                 average longer"
            ),
            Self::Inconsistent {
                source_name,
                test,
                worst_row,
            } => {
                write!(
                    f,
                    "{source_name}: the calibration is inconsistent with \
                     MicCalibrationOptions::tof_std_s: chi-square \
                     {:.4e} on {} degrees of freedom (reduced {:.3e}, p-value {:.1e} < \
                     {P_VALUE_THRESHOLD:e}); the +- values assume the stated TOF noise and \
                     understate the uncertainty",
                    test.chi_square,
                    test.degrees_of_freedom,
                    test.reduced(),
                    test.p_value
                )?;
                if let Some(w) = worst_row {
                    write!(
                        f,
                        "; the worst row is line {} (microphone {}: {:.3e} sigma)",
                        w.line, w.microphone, w.normalized_residual
                    )?;
                    if let (Some(c), Some(d), Some(p)) = (
                        w.chi_square_without,
                        w.degrees_of_freedom_without,
                        w.p_value_without,
                    ) {
                        let verdict = if p >= P_VALUE_THRESHOLD {
                            "consistent"
                        } else {
                            "still inconsistent"
                        };
                        write!(
                            f,
                            "; without it the chi-square is {c:.4} on {d} ({verdict}, p-value \
                             {p:.1e}); to drop it: MicCalibrationOptions::exclude_lines += {}",
                            w.line
                        )?;
                    }
                }
                Ok(())
            }
            Self::ReadingNoiseFromInconsistent {
                source_name,
                tof_std_s,
            } => write!(
                f,
                "{source_name}: tof_std_s = {tof_std_s:.3e} s is estimated from an inconsistent \
                 calibration (its outlier inflates it); drop the outlier or give \
                 ReadingNoise::Given"
            ),
            Self::StatedNoise {
                source_name,
                tof_std_s,
                reduced_chi_square,
                degrees_of_freedom,
            } => {
                let r = reduced_chi_square.max(1e-300);
                let (factor, which, cause) = if r < 1.0 {
                    (
                        1.0 / r.sqrt(),
                        "large",
                        "the +- values overstate the uncertainty",
                    )
                } else {
                    (
                        r.sqrt(),
                        "small",
                        "the +- values understate the uncertainty (or the model misses more \
                         than one outlier or the atmosphere)",
                    )
                };
                write!(
                    f,
                    "{source_name}: MicCalibrationOptions::tof_std_s = {} s is about {factor:.1}x too \
                     {which} for the residuals (reduced chi-square {reduced_chi_square:.3e} on \
                     {degrees_of_freedom} degrees of freedom; 1 expected, beyond 1/9 or 9 the \
                     stated noise of an averaged TOF is more than 3x off): {cause}; an averaged \
                     TOF's noise is about {:.2e} s",
                    toml_number(*tof_std_s),
                    tof_std_s * reduced_chi_square.sqrt()
                )
            }
        }
    }
}

/// The vertical gradient, `--json`.
#[derive(serde::Serialize)]
struct JsonGradient {
    n_r_s_per_m: f64,
    n_r_std_s_per_m: f64,
    n_grad_s_per_m2: f64,
    n_grad_std_s_per_m2: f64,
    reference_m: [f64; 3],
    speed_gradient_per_s: f64,
    height_spread_m: f64,
}

#[derive(serde::Serialize)]
struct JsonMic<'a> {
    name: &'a str,
    position_m: [f64; 3],
    std_m: [f64; 3],
    linear_position_m: [f64; 3],
}

#[derive(serde::Serialize)]
struct JsonOut<'a> {
    microphones: Vec<JsonMic<'a>>,
    sound_speed_m_per_s: f64,
    sound_speed_std_m_per_s: f64,
    hardware_delay_s: f64,
    hardware_delay_std_s: f64,
    residual_rms_s: f64,
    chi_square: f64,
    degrees_of_freedom: usize,
    reduced_chi_square: Option<f64>,
    p_value: Option<f64>,
    status: &'static str,
    worst_row: &'a Option<WorstRow>,
    excluded_lines: &'a [u64],
    tof_std_s: f64,
    tof_std_s_source: &'static str,
    calibration_tof_std_s: f64,
    gradient: Option<JsonGradient>,
    gradient_check: Option<GradientCheck>,
}

impl MicCalibrationReport {
    /// The position standard deviations of microphone `i`, m.
    pub fn position_std_m(&self, i: usize) -> [f64; 3] {
        let c = &self.calibration.mic_covariances_m2[i];
        [c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt()]
    }

    /// The `MICS.toml` to write (without its comments).
    pub fn mics_file(&self) -> MicsFile {
        let cal = &self.calibration;
        MicsFile {
            sound_speed_m_per_s: cal.gradient.is_none().then_some(cal.sound_speed_m_per_s),
            temperature_c: None,
            hardware_delay_s: cal.hardware_delay_s,
            tof_std_s: self.tof_std_s,
            inverse_speed: cal.gradient.map(|g| InverseSpeedSection {
                n_r_s_per_m: g.model.n_r_s_per_m,
                n_grad_s_per_m2: g.model.n_grad_s_per_m2,
                reference_m: g.model.reference_m.coords.into(),
            }),
            microphone: (self.names.iter().enumerate())
                .map(|(i, n)| MicrophoneEntry {
                    name: n.clone(),
                    position_m: cal.mics_m[i].coords.into(),
                    tof_std_s: None,
                })
                .collect(),
        }
    }
}

impl serde::Serialize for MicCalibrationReport {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let cal = &self.calibration;
        JsonOut {
            microphones: (self.names.iter().enumerate())
                .map(|(i, n)| JsonMic {
                    name: n,
                    position_m: cal.mics_m[i].coords.into(),
                    std_m: self.position_std_m(i),
                    linear_position_m: cal.linear_mics_m[i].coords.into(),
                })
                .collect(),
            sound_speed_m_per_s: cal.sound_speed_m_per_s,
            sound_speed_std_m_per_s: cal.sound_speed_std_m_per_s,
            hardware_delay_s: cal.hardware_delay_s,
            hardware_delay_std_s: cal.hardware_delay_std_s,
            residual_rms_s: cal.residual_rms_s,
            chi_square: cal.chi_square,
            degrees_of_freedom: cal.degrees_of_freedom,
            reduced_chi_square: self.test.map(|t| t.reduced()),
            p_value: self.test.map(|t| t.p_value),
            status: if self.is_inconsistent() {
                "inconsistent"
            } else {
                "ok"
            },
            worst_row: &self.worst_row,
            excluded_lines: &self.excluded_lines,
            tof_std_s: self.tof_std_s,
            tof_std_s_source: self.tof_std_s_source,
            calibration_tof_std_s: self.calibration_tof_std_s,
            gradient: cal.gradient.map(|g| JsonGradient {
                n_r_s_per_m: g.model.n_r_s_per_m,
                n_r_std_s_per_m: g.n_r_std_s_per_m,
                n_grad_s_per_m2: g.model.n_grad_s_per_m2,
                n_grad_std_s_per_m2: g.n_grad_std_s_per_m2,
                reference_m: g.model.reference_m.coords.into(),
                speed_gradient_per_s: g.model.linear_atmosphere().speed_gradient_per_s,
                height_spread_m: g.height_spread_m,
            }),
            gradient_check: self.gradient_check,
        }
        .serialize(serializer)
    }
}

/// The `MICS.toml` text: comments (the fit, the atmosphere, the warnings, the position
/// standard deviations) and the file.
impl std::fmt::Display for MicCalibrationReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let cal = &self.calibration;
        write!(
            f,
            "# Calibrated by `ultrapose calibrate-mics` from {} ({} sender positions).\n\
             # sound speed {:.4} +- {:.4} m/s, hardware delay {:.4e} +- {:.1e} s, residual RMS \
             {:.3e} s,\n# chi-square {:.2} on {} degrees of freedom.\n",
            self.source_name,
            self.positions,
            cal.sound_speed_m_per_s,
            cal.sound_speed_std_m_per_s,
            cal.hardware_delay_s,
            cal.hardware_delay_std_s,
            cal.residual_rms_s,
            cal.chi_square,
            cal.degrees_of_freedom
        )?;
        if let Some(g) = &cal.gradient {
            write!(
                f,
                "# [inverse_speed] (7.6): n_r {:.6e} +- {:.1e} s/m (the sound speed above, at \
                 the reference height),\n\
                 # n_grad {:.4e} +- {:.1e} s/m^2 ({:+.3} 1/s of speed per metre of height), \
                 sender heights spread {:.3} m RMS.\n",
                g.model.n_r_s_per_m,
                g.n_r_std_s_per_m,
                g.model.n_grad_s_per_m2,
                g.n_grad_std_s_per_m2,
                g.model.linear_atmosphere().speed_gradient_per_s,
                g.height_spread_m
            )?;
        }
        let labelled = |f: &mut std::fmt::Formatter<'_>, label: &'static str| {
            for w in self
                .warnings
                .iter()
                .filter(|w| w.file_label() == Some(label))
            {
                writeln!(f, "# WARNING ({label}): {w}")?;
            }
            Ok(())
        };
        labelled(f, "gradient")?;
        write!(
            f,
            "# tof_std_s = {} s: the standard deviation of ONE raw TOF reading, as `locate` and\n\
             # `track` use it; {}.\n\
             # The fit assumed MicCalibrationOptions::tof_std_s = {} s for one averaged TOF of the calibration data.\n",
            toml_number(self.tof_std_s),
            self.tof_std_s_note,
            toml_number(self.calibration_tof_std_s)
        )?;
        if !self.excluded_lines.is_empty() {
            let l: Vec<String> = self.excluded_lines.iter().map(u64::to_string).collect();
            writeln!(
                f,
                "# Left out: {} {} of the data.",
                if l.len() == 1 { "line" } else { "lines" },
                l.join(", ")
            )?;
        }
        labelled(f, "status inconsistent")?;
        labelled(f, "MicCalibrationOptions::tof_std_s")?;
        for (i, n) in self.names.iter().enumerate() {
            let s = self.position_std_m(i);
            writeln!(
                f,
                "# {n}: position std ({:.3e}, {:.3e}, {:.3e}) m",
                s[0], s[1], s[2]
            )?;
        }
        f.write_str(&self.mics_file().to_toml())
    }
}
