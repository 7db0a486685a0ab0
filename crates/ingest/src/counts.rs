//! Counter readings to TOFs: half-period correction, hardware delay, counter wraparound and
//! carrier-slip recovery from a prior (thesis Sec. 4.3.2, 4.3.3, App. E).
//!
//! The prototype derives the carrier, the sampling period and the counter clock from one
//! 10 MHz crystal (App. D), so the carrier period is exactly 250 counter ticks
//! (`CARRIER_PERIOD 250` of App. E). The recovery therefore works in integer ticks and is
//! exact: a reading `r = (n + k T_c) mod 2^bits` of `n` elapsed ticks slipped by `k` carrier
//! periods is mapped back to `n` whenever the prior is within half a carrier period
//! (12.5 us, 4.3 mm) of the truth. The TOF is then `(n + 1/2) / f_clk - HD`, as
//! [`ultrapose_acoustics::hardware::RangingChannel::tof_with_prior`] computes in floating
//! point (the tests check the two agree).

use ultrapose_acoustics::hardware::{CARRIER_FREQUENCY_HZ, COUNTER_BITS, COUNTER_CLOCK_HZ};

use crate::error::{IngestError, Result};

/// The conversion of one channel's readings (all channels of the prototype share it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountConverter {
    clock_hz: f64,
    bits: u32,
    carrier_period_ticks: u64,
    hardware_delay_s: f64,
}

/// A TOF recovered from a reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvertedTof {
    /// Time of flight, s.
    pub tof_s: f64,
    /// Elapsed counter ticks after unwrapping and slip removal.
    pub ticks: i64,
    /// Carrier periods removed (positive: the trigger fired that many periods late).
    pub carrier_slips: i64,
    /// Counter wraparounds added.
    pub wraps: i64,
}

impl CountConverter {
    /// The prototype (App. D/E): 10 MHz, 16-bit counters, 40 kHz carrier (250 ticks), with
    /// hardware delay `hardware_delay_s` (s, the electronic delay plus the nominal TOA).
    ///
    /// # Errors
    /// A non-finite hardware delay or one outside `(-1, 1)` s.
    pub fn prototype(hardware_delay_s: f64) -> Result<Self> {
        Self::new(
            COUNTER_CLOCK_HZ,
            COUNTER_BITS,
            (COUNTER_CLOCK_HZ / CARRIER_FREQUENCY_HZ).round() as u64,
            hardware_delay_s,
        )
    }

    /// A converter for a `bits`-bit counter at `clock_hz` with a carrier period of
    /// `carrier_period_ticks` ticks.
    ///
    /// # Errors
    /// `clock_hz` not in `(0, 1e12]`, `bits` not in `1..=52`, `carrier_period_ticks` not in
    /// `1..2^bits`, hardware delay not in `(-1, 1)` s.
    pub fn new(
        clock_hz: f64,
        bits: u32,
        carrier_period_ticks: u64,
        hardware_delay_s: f64,
    ) -> Result<Self> {
        if !(clock_hz.is_finite() && clock_hz > 0.0 && clock_hz <= 1e12) {
            return Err(IngestError::Parameter {
                name: "clock_hz",
                value: clock_hz,
                accepted: "(0, 1e12] Hz",
            });
        }
        if !(1..=52).contains(&bits) {
            return Err(IngestError::Parameter {
                name: "bits",
                value: bits as f64,
                accepted: "1..=52",
            });
        }
        if carrier_period_ticks == 0 || carrier_period_ticks >= 1u64 << bits {
            return Err(IngestError::Parameter {
                name: "carrier_period_ticks",
                value: carrier_period_ticks as f64,
                accepted: "[1, 2^bits)",
            });
        }
        if !(hardware_delay_s.is_finite() && hardware_delay_s.abs() < 1.0) {
            return Err(IngestError::Parameter {
                name: "hardware_delay_s",
                value: hardware_delay_s,
                accepted: "(-1, 1) s",
            });
        }
        Ok(Self {
            clock_hz,
            bits,
            carrier_period_ticks,
            hardware_delay_s,
        })
    }

    /// Number of distinct readings, `2^bits`.
    pub fn modulus(&self) -> u64 {
        1u64 << self.bits
    }
    /// Counter clock, Hz.
    pub fn clock_hz(&self) -> f64 {
        self.clock_hz
    }
    /// Carrier period, s.
    pub fn carrier_period_s(&self) -> f64 {
        self.carrier_period_ticks as f64 / self.clock_hz
    }
    /// Carrier period, ticks.
    pub fn carrier_period_ticks(&self) -> u64 {
        self.carrier_period_ticks
    }
    /// Hardware delay HD, s.
    pub fn hardware_delay_s(&self) -> f64 {
        self.hardware_delay_s
    }

    /// The TOF of `ticks` elapsed ticks: half-period correction and HD,
    /// `(ticks + 1/2) / f_clk - HD` (Sec. 4.3.2).
    pub fn tof_of_ticks(&self, ticks: i64) -> f64 {
        (ticks as f64 + 0.5) / self.clock_hz - self.hardware_delay_s
    }

    /// The reading the hardware produces for `ticks` elapsed ticks slipped by
    /// `slip_periods` carrier periods (the inverse of [`CountConverter::convert`], for tests
    /// and simulations).
    pub fn reading_of(&self, ticks: i64, slip_periods: i64) -> u64 {
        let m = self.modulus() as i64;
        (ticks + slip_periods * self.carrier_period_ticks as i64).rem_euclid(m) as u64
    }

    /// Converts a reading (`reading < 2^bits`, checked by the parsers). With a prior TOF
    /// `prior_tof_s` (s; the filter's prediction or the previous TOF of the channel) the
    /// counter is unwrapped to the wrap period nearest the prior, then moved by the whole
    /// number of carrier periods that brings it nearest the prior (Sec. 4.3.3: exact when
    /// the prior is within half a carrier period of the truth). Without a prior (the first
    /// reading) only the half-period correction and HD are applied: no wrap, no slip assumed,
    /// like the first two readings of `clean()` (App. E). A non-finite prior counts as none.
    pub fn convert(&self, reading: u64, prior_tof_s: Option<f64>) -> ConvertedTof {
        let raw = (reading % self.modulus()) as i64;
        let Some(prior) = prior_tof_s.filter(|p| p.is_finite()) else {
            return ConvertedTof {
                tof_s: self.tof_of_ticks(raw),
                ticks: raw,
                carrier_slips: 0,
                wraps: 0,
            };
        };
        // The (continuous) reading the prior TOF would give.
        let prior_ticks =
            ((prior + self.hardware_delay_s) * self.clock_hz - 0.5).clamp(-9.0e15, 9.0e15);
        let m = self.modulus() as f64;
        let wraps = ((prior_ticks - raw as f64) / m).round();
        let unwrapped = raw + (wraps as i64) * self.modulus() as i64;
        let tc = self.carrier_period_ticks as f64;
        let k = ((prior_ticks - unwrapped as f64) / tc).round() as i64;
        let ticks = unwrapped + k * self.carrier_period_ticks as i64;
        ConvertedTof {
            tof_s: self.tof_of_ticks(ticks),
            ticks,
            carrier_slips: -k,
            wraps: wraps as i64,
        }
    }
}

/// Per-channel slip recovery for a stream of readings: uses the caller's prior when given
/// (the filter's predicted TOF), else the channel's previous recovered TOF (as `clean()`
/// of App. E uses the previous cleaned reading).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SlipRecovery {
    last_tof_s: Vec<Option<f64>>,
    slips: Vec<u64>,
}

impl SlipRecovery {
    /// Recovery state for `channels` channels.
    pub fn new(channels: usize) -> Self {
        Self {
            last_tof_s: vec![None; channels],
            slips: vec![0; channels],
        }
    }

    /// Converts the reading of channel `channel` (`prior_tof_s` overrides the previous TOF).
    ///
    /// # Panics
    /// If `channel` is not below the channel count given to [`SlipRecovery::new`]
    /// (programmer error).
    pub fn convert(
        &mut self,
        converter: &CountConverter,
        channel: usize,
        reading: u64,
        prior_tof_s: Option<f64>,
    ) -> ConvertedTof {
        let prior = prior_tof_s.or(self.last_tof_s[channel]);
        let c = converter.convert(reading, prior);
        self.last_tof_s[channel] = Some(c.tof_s);
        if c.carrier_slips != 0 {
            self.slips[channel] += 1;
        }
        c
    }

    /// Readings with a slip removed, per channel, since the start.
    pub fn slips_per_channel(&self) -> &[u64] {
        &self.slips
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ultrapose_acoustics::hardware::RangingChannel;

    #[test]
    fn agrees_with_the_acoustics_channel() {
        // The floating-point formula of ultrapose-acoustics and the integer one agree.
        let hd = 1.234e-4;
        let conv = CountConverter::prototype(hd).unwrap();
        let ch = RangingChannel {
            hardware_delay_s: hd,
            ..RangingChannel::default()
        };
        for (ticks, slip) in [
            (29_000i64, 0i64),
            (29_000, 2),
            (29_000, -3),
            (70_000, 1),
            (5, 0),
        ] {
            let reading = conv.reading_of(ticks, slip);
            let prior = conv.tof_of_ticks(ticks) + 3e-6;
            let mine = conv.convert(reading, Some(prior));
            let theirs = ch.tof_with_prior(reading, prior).unwrap();
            assert_eq!(mine.ticks, ticks);
            assert_eq!(mine.carrier_slips, slip);
            assert_eq!(mine.carrier_slips, theirs.carrier_slips);
            // Same value up to rounding of the two evaluation orders (1e-15 s).
            assert!((mine.tof_s - theirs.tof_s).abs() < 1e-15);
        }
    }

    #[test]
    fn prior_more_than_half_a_period_off_misses_by_one_period() {
        let conv = CountConverter::prototype(0.0).unwrap();
        let reading = conv.reading_of(30_000, 0);
        let prior = conv.tof_of_ticks(30_000 + 130); // 13 us off: more than T_c / 2
        assert_eq!(conv.convert(reading, Some(prior)).carrier_slips, -1);
        let prior = conv.tof_of_ticks(30_000 + 120); // 12 us off: recovered
        assert_eq!(conv.convert(reading, Some(prior)).carrier_slips, 0);
    }
}
