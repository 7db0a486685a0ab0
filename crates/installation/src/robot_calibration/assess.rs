//! Judging a fit of kinematic parameters (`ultrapose_kinematics::calibration::calibrate`):
//! the chi-square test of the rows' covariances, the parameters fixed as unidentifiable, and
//! a fit without a degree of freedom. The same for simulated and recorded rows.

use serde::Serialize;
use ultrapose_acoustics::consistency::{ChiSquareTest, P_VALUE_THRESHOLD};
use ultrapose_kinematics::calibration::CalibrationResult;

/// What a fit's statistics say about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Assessment {
    /// Consistent with the rows' covariances (p-value at least [`P_VALUE_THRESHOLD`]).
    Ok,
    /// The chi-square is implausible (p-value below [`P_VALUE_THRESHOLD`]): wrong units,
    /// covariances or outliers; the standard deviations are not the uncertainty.
    Inconsistent,
    /// Parameters were fixed as unidentifiable: the free ones confounded with them absorb
    /// their true values (biased estimates).
    FixedUnidentifiable,
    /// Zero degrees of freedom: an exact fit the rows cannot check.
    Unchecked,
}

impl Assessment {
    /// The name of the command line's output (`ok`, `inconsistent`, `fixed-unidentifiable`,
    /// `unchecked`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Inconsistent => "inconsistent",
            Self::FixedUnidentifiable => "fixed-unidentifiable",
            Self::Unchecked => "unchecked",
        }
    }
}

impl std::fmt::Display for Assessment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A warning about a fit.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum FitWarning {
    /// The chi-square test failed.
    Inconsistent {
        /// The rows' source, as messages name it.
        source_name: String,
        /// The test.
        test: ChiSquareTest,
    },
    /// No degree of freedom.
    Unchecked {
        /// The rows' source.
        source_name: String,
        /// Estimated parameters (= measured coordinates).
        estimated: usize,
        /// Scaling by the reduced chi-square was asked for (and cannot apply).
        scale_requested: bool,
    },
    /// Parameters fixed at 0 as unidentifiable: (name, the free parameters it is confounded
    /// with).
    FixedUnidentifiable {
        /// The rows' source.
        source_name: String,
        /// The fixed parameters.
        fixed: Vec<(String, Vec<String>)>,
    },
}

impl std::fmt::Display for FitWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Inconsistent {
                source_name,
                test: t,
            } => write!(
                f,
                "{source_name}: the solution is inconsistent with the rows' covariances: chi-square \
                 {:.4e} on {} degrees of freedom (reduced {:.3e}, p-value {:.1e} < {P_VALUE_THRESHOLD:e}); \
                 the standard deviations are not the uncertainty. Check the units (x_m,y_m,z_m in \
                 metres, q<j>_rad in radians, q<j>_deg in degrees), the covariances, for gross \
                 outliers, and, for rows from a recorded run, the sensor: the atmosphere (a sound-speed \
                 gradient MICS.toml lacks: microphone calibration with \
                 MicCalibrationOptions::estimate_gradient, or a reference sender with \
                 AtmosphereHandling::ReferenceKriging) and the noise model \
                 (Installation::with_noise_model)",
                t.chi_square,
                t.degrees_of_freedom,
                t.reduced(),
                t.p_value
            ),
            Self::Unchecked {
                source_name,
                estimated,
                scale_requested,
            } => write!(
                f,
                "{source_name}: 0 degrees of freedom ({estimated} measured coordinates for {estimated} \
                 estimated parameters): the fit is unchecked: it passes exactly through the rows, which \
                 cannot test it (no chi-square test), and the standard deviations rest on the rows' covariances alone{}; \
                 add rows",
                if *scale_requested {
                    "; SolveOptions::scale_by_chi_square cannot apply (the reduced chi-square is undefined): \
                     the covariance is not scaled"
                } else {
                    ""
                }
            ),
            Self::FixedUnidentifiable { source_name, fixed } => {
                let each: Vec<String> = fixed
                    .iter()
                    .map(|(name, with)| {
                        if with.is_empty() {
                            format!("{name} (no effect at these poses)")
                        } else {
                            format!("{name} (absorbed by {})", with.join(", "))
                        }
                    })
                    .collect();
                write!(
                    f,
                    "{source_name}: fixed at 0 as unidentifiable: {}; any true value of a fixed \
                     parameter is absorbed by the free parameters it is confounded with, whose \
                     estimates are then biased (their sd does not include it): they estimate the \
                     combination, not the parameters; add poses that separate them",
                    each.join("; ")
                )
            }
        }
    }
}

/// A fit's assessment, its p-value and the warnings about it.
#[derive(Debug, Clone, PartialEq)]
pub struct FitAssessment {
    /// P(X >= chi_square), `None` without a degree of freedom.
    pub p_value: Option<f64>,
    /// The verdict.
    pub assessment: Assessment,
    /// Why, for each sign found (the inconsistent test, no degree of freedom, fixed
    /// parameters), in that order.
    pub warnings: Vec<FitWarning>,
}

/// Judges `fit` from the rows of `source_name`: the chi-square test (inconsistent when the
/// p-value is below [`P_VALUE_THRESHOLD`]), the parameters fixed as unidentifiable, and a fit
/// without a degree of freedom (exact, so unchecked; `scale_requested`: scaling by the
/// reduced chi-square was asked for and cannot apply). An inconsistent fit wins over fixed
/// parameters, which win over unchecked.
pub fn assess(fit: &CalibrationResult, source_name: &str, scale_requested: bool) -> FitAssessment {
    let mut warnings = Vec::new();
    let test = ChiSquareTest::new(fit.chi_square, fit.degrees_of_freedom);
    let inconsistent = test.filter(|t| !t.is_consistent());
    if let Some(t) = inconsistent {
        warnings.push(FitWarning::Inconsistent {
            source_name: source_name.to_string(),
            test: t,
        });
    }
    if test.is_none() {
        warnings.push(FitWarning::Unchecked {
            source_name: source_name.to_string(),
            estimated: fit.estimated.iter().filter(|e| **e).count(),
            scale_requested,
        });
    }
    let fixed = &fit.identifiability.unidentifiable;
    if !fixed.is_empty() {
        warnings.push(FitWarning::FixedUnidentifiable {
            source_name: source_name.to_string(),
            fixed: fixed
                .iter()
                .map(|u| (u.name.clone(), u.confounded_with.clone()))
                .collect(),
        });
    }
    let assessment = if inconsistent.is_some() {
        Assessment::Inconsistent
    } else if !fixed.is_empty() {
        Assessment::FixedUnidentifiable
    } else if test.is_none() {
        Assessment::Unchecked
    } else {
        Assessment::Ok
    };
    FitAssessment {
        p_value: test.map(|t| t.p_value),
        assessment,
        warnings,
    }
}
