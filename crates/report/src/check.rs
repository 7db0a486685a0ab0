//! One thesis number next to ours: [`Check`], its [`Tolerance`] and its [`Status`].
//!
//! How the thesis's wording becomes a tolerance (the project's reading, applied everywhere):
//!
//! - a number printed without qualifier that a closed computation should reproduce: half a
//!   unit in its last printed digit ([`Tolerance::printed_digits`]);
//! - "about", "ca.", "approximately" with an interval that `docs/reproduction.md` sets for
//!   that number: that interval ([`Tolerance::Within`]);
//! - "about" / "ca." otherwise: +-20 % ([`ABOUT`]), also applied to the thesis's
//!   covariance-analysis numbers;
//! - "of the order of": within a factor sqrt(10) (the same decade on a log scale);
//! - qualitative statements ("larger", "grows", "millimetres") as one-sided bounds.
//!
//! A number we do not reproduce is a [`Status::Deviation`] when the code says so explicitly,
//! with what we know about the cause in its note: listed, never hidden, and not a failure of
//! `--check`.
//! Numbers the thesis itself calls model-sensitive are [`Status::Reported`] side by side.

use serde::Serialize;

/// The relative tolerance we read into "about" / "ca." when no interval is given: 20 %.
pub const ABOUT: f64 = 0.2;

/// The factor we read into "of the order of": sqrt(10).
pub const ORDER_OF_MAGNITUDE: f64 = 3.162_277_660_168_379_5;

/// How close ours must be.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Tolerance {
    /// `|ours - thesis| <= value`, in the check's unit.
    Absolute {
        /// Allowed absolute difference.
        value: f64,
    },
    /// `|ours - thesis| <= fraction * |thesis|`.
    Relative {
        /// Allowed relative difference.
        fraction: f64,
    },
    /// `thesis / factor <= ours <= thesis * factor` (positive values).
    Factor {
        /// Allowed factor (> 1).
        factor: f64,
    },
    /// `low <= ours <= high`.
    Within {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// `ours <= limit`.
    AtMost {
        /// Upper bound.
        limit: f64,
    },
    /// `ours >= limit`.
    AtLeast {
        /// Lower bound.
        limit: f64,
    },
    /// Not asserted (a reported value or a documented deviation).
    None,
}

impl Tolerance {
    /// Half a unit in the last digit of `printed` (e.g. `"0.4077"` -> 0.00005).
    pub fn printed_digits(printed: &str) -> Self {
        let decimals = printed
            .split('.')
            .nth(1)
            .map_or(0, |d| d.chars().take_while(char::is_ascii_digit).count());
        Tolerance::Absolute {
            value: 0.5 * 10f64.powi(-(decimals as i32)) * (1.0 + 1e-9),
        }
    }

    /// "about" / "ca.": +-[`ABOUT`].
    pub fn about() -> Self {
        Tolerance::Relative { fraction: ABOUT }
    }

    /// "of the order of": within a factor [`ORDER_OF_MAGNITUDE`].
    pub fn order_of_magnitude() -> Self {
        Tolerance::Factor {
            factor: ORDER_OF_MAGNITUDE,
        }
    }

    /// Whether `ours` is accepted against `thesis` (`None`: not asserted, `Some(pass)`).
    pub fn accepts(&self, ours: f64, thesis: Option<f64>) -> Option<bool> {
        if !ours.is_finite() {
            return (!matches!(self, Tolerance::None)).then_some(false);
        }
        let t = thesis.unwrap_or(f64::NAN);
        Some(match *self {
            Tolerance::Absolute { value } => (ours - t).abs() <= value,
            Tolerance::Relative { fraction } => (ours - t).abs() <= fraction * t.abs(),
            Tolerance::Factor { factor } => ours >= t / factor && ours <= t * factor,
            Tolerance::Within { low, high } => (low..=high).contains(&ours),
            Tolerance::AtMost { limit } => ours <= limit,
            Tolerance::AtLeast { limit } => ours >= limit,
            Tolerance::None => return None,
        })
    }

    /// A short human-readable form in `unit`.
    pub fn describe(&self, unit: &str) -> String {
        let u = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        match *self {
            Tolerance::Absolute { value } => format!("± {}{u}", fmt_num(value)),
            Tolerance::Relative { fraction } => format!("± {} %", fmt_num(fraction * 100.0)),
            Tolerance::Factor { factor } => format!("within a factor {}", fmt_num(factor)),
            Tolerance::Within { low, high } => format!("[{}, {}]{u}", fmt_num(low), fmt_num(high)),
            Tolerance::AtMost { limit } => format!("≤ {}{u}", fmt_num(limit)),
            Tolerance::AtLeast { limit } => format!("≥ {}{u}", fmt_num(limit)),
            Tolerance::None => "not asserted".into(),
        }
    }
}

/// The outcome of a check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Ours is within the tolerance.
    Pass,
    /// Ours is outside the tolerance: a regression or an unexplained difference.
    Fail,
    /// We do not reproduce the thesis's number; the note says what we know about why.
    Deviation,
    /// Shown side by side, not asserted (the thesis calls the number model-sensitive).
    Reported,
}

impl Status {
    /// Whether `--check` counts this as a failure.
    pub fn is_failure(self) -> bool {
        self == Status::Fail
    }

    /// Short label: `pass`, `FAIL`, `deviation`, `reported`.
    pub fn label(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Fail => "FAIL",
            Status::Deviation => "deviation",
            Status::Reported => "reported",
        }
    }
}

/// One thesis number next to ours.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// Stable identifier, e.g. `tc1-kp1-max-y-error`.
    pub id: String,
    /// Where the thesis states it: section, figure, table or equation.
    pub source: String,
    /// What is compared.
    pub quantity: String,
    /// The thesis's statement of the value, as printed or as `docs/reproduction.md` reads it.
    pub thesis: String,
    /// The thesis's value as a number when it is one (the reference of relative tolerances).
    pub thesis_value: Option<f64>,
    /// Our value, computed by the crates.
    pub ours: f64,
    /// Unit of `ours`, `thesis_value` and absolute tolerances ("" for dimensionless).
    pub unit: String,
    /// The tolerance.
    pub tolerance: Tolerance,
    /// Why this tolerance (the thesis's wording, or the reading of `docs/reproduction.md`).
    pub tolerance_reason: String,
    /// The outcome.
    pub status: Status,
    /// A documented reading or deviation, if any.
    pub note: Option<String>,
}

impl Check {
    /// A check whose status follows from the tolerance.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        id: &str,
        source: &str,
        quantity: &str,
        thesis: &str,
        thesis_value: Option<f64>,
        ours: f64,
        unit: &str,
        tolerance: Tolerance,
        tolerance_reason: &str,
    ) -> Self {
        let status = match tolerance.accepts(ours, thesis_value) {
            Some(true) => Status::Pass,
            Some(false) => Status::Fail,
            None => Status::Reported,
        };
        Self {
            id: id.into(),
            source: source.into(),
            quantity: quantity.into(),
            thesis: thesis.into(),
            thesis_value,
            ours,
            unit: unit.into(),
            tolerance,
            tolerance_reason: tolerance_reason.into(),
            status,
            note: None,
        }
    }

    /// Adds a note (a documented reading).
    pub fn with_note(mut self, note: &str) -> Self {
        self.note = Some(note.into());
        self
    }

    /// Marks a number we do not reproduce, for the reason given, unless it passes anyway.
    pub fn deviation(mut self, reason: &str) -> Self {
        if self.status != Status::Pass {
            self.status = Status::Deviation;
        }
        self.note = Some(reason.into());
        self
    }
}

/// Formats a number with 4 significant digits, in scientific notation outside [1e-3, 1e5).
pub fn fmt_num(v: f64) -> String {
    fmt_sig(v, 4)
}

/// Formats a number with `sig` significant digits (trailing zeros dropped), in scientific
/// notation outside [1e-3, 1e5).
pub fn fmt_sig(v: f64, sig: usize) -> String {
    let sig = sig.max(1);
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.prec$e}", prec = sig - 1);
        // 9.100e-9 -> 9.1e-9
        if let Some((m, e)) = s.split_once('e') {
            let m = if m.contains('.') {
                m.trim_end_matches('0').trim_end_matches('.')
            } else {
                m
            };
            return format!("{m}e{e}");
        }
        return s;
    }
    let digits = (sig as i32 - 1 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printed_digits_is_half_a_unit_in_the_last_digit() {
        let Tolerance::Absolute { value } = Tolerance::printed_digits("-0.4077") else {
            panic!()
        };
        assert!((value - 0.00005).abs() < 1e-12);
        assert_eq!(
            Tolerance::printed_digits("296.89").accepts(296.894, Some(296.89)),
            Some(true)
        );
        assert_eq!(
            Tolerance::printed_digits("296.89").accepts(296.896, Some(296.89)),
            Some(false)
        );
    }

    #[test]
    fn tolerances_accept_and_refuse() {
        assert_eq!(Tolerance::about().accepts(0.119, Some(0.1)), Some(true));
        assert_eq!(Tolerance::about().accepts(0.121, Some(0.1)), Some(false));
        assert_eq!(
            Tolerance::order_of_magnitude().accepts(3.0, Some(1.0)),
            Some(true)
        );
        assert_eq!(
            Tolerance::Within {
                low: 1.0,
                high: 2.0
            }
            .accepts(f64::NAN, None),
            Some(false)
        );
        assert_eq!(Tolerance::None.accepts(1.0, Some(2.0)), None);
    }

    #[test]
    fn deviation_keeps_a_pass() {
        let c = Check::new(
            "a",
            "s",
            "q",
            "1",
            Some(1.0),
            1.1,
            "mm",
            Tolerance::about(),
            "r",
        );
        assert_eq!(c.clone().deviation("why").status, Status::Pass);
        let c = Check::new(
            "a",
            "s",
            "q",
            "1",
            Some(1.0),
            2.0,
            "mm",
            Tolerance::about(),
            "r",
        );
        assert_eq!(c.deviation("why").status, Status::Deviation);
    }

    #[test]
    fn numbers_are_short() {
        assert_eq!(fmt_num(9.1e-9), "9.1e-9");
        assert_eq!(fmt_num(0.10512), "0.1051");
        assert_eq!(fmt_num(296.891), "296.9");
        assert_eq!(fmt_num(12.0), "12");
    }
}
