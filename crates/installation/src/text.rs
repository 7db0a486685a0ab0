//! Numbers in messages: times without float noise.

/// A time step for a message and a flag: rounded to 1 ns (float differences of times written
/// with a few decimals otherwise print as 0.020000000000000018).
pub(crate) fn round_step(s: f64) -> f64 {
    (s * 1e9).round() / 1e9
}

/// A time in a message: rounded to 1 ns (the float noise of `t - delay` removed), printed
/// as the shortest decimal that reads back as that value (0.4742, not 0.47419999999999995).
pub(crate) struct Secs(pub(crate) f64);

impl std::fmt::Display for Secs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = round_step(self.0);
        if r.is_finite() && self.0.abs() < 1e9 {
            write!(f, "{r}")
        } else {
            write!(f, "{}", self.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Secs;

    #[test]
    fn times_in_messages_have_no_float_noise() {
        // 20.4742 - 20.0 prints as 0.47419999999999973 with `{}`.
        assert_eq!(Secs(20.4742 - 20.0).to_string(), "0.4742");
        assert_eq!(Secs(0.47419999999999995).to_string(), "0.4742");
        assert_eq!(Secs(-0.0058).to_string(), "-0.0058");
        assert_eq!(Secs(12.0).to_string(), "12");
        assert_eq!(Secs(f64::NAN).to_string(), "NaN");
    }
}
