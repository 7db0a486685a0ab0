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

/// A prior TOF with its uncertainty, for [`CountConverter::convert_guarded`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TofPrior {
    /// Predicted TOF (without hardware delay), s.
    pub tof_s: f64,
    /// STD of the difference between a reading and `tof_s`, s.
    pub std_s: f64,
}

pub use ultrapose_acoustics::hardware::{
    MAX_SLIP_PERIODS, SLIP_PRIOR_MAX_STD_PERIODS, SLIP_RESIDUAL_MAX_STDS,
};

/// A prior is trusted to unwrap the counter when its STD is at most this fraction of the
/// counter's range (0.82 ms, 0.28 m, for 16 bits at 10 MHz).
pub const WRAP_PRIOR_MAX_STD_RANGES: f64 = 1.0 / 8.0;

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
    /// The counter's range, s: `2^bits / f_clk` (6.5536 ms for the prototype, 2.25 m of
    /// sound path): readings are known only modulo it.
    pub fn wrap_period_s(&self) -> f64 {
        self.modulus() as f64 / self.clock_hz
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

impl CountConverter {
    /// Converts a reading with a prior that states its uncertainty: the counter is unwrapped
    /// to the range nearest the prior when `std_s` is at most [`WRAP_PRIOR_MAX_STD_RANGES`]
    /// of the range (and the unwrapped reading is within a quarter range of the prior), and
    /// a carrier slip of at most [`MAX_SLIP_PERIODS`] removed only when `std_s` is at most
    /// [`SLIP_PRIOR_MAX_STD_PERIODS`] of the carrier period and the corrected reading lies
    /// within [`SLIP_RESIDUAL_MAX_STDS`] `std_s` of the prior (a reading between whole
    /// periods, an echo, is no slip): a prior whose error may
    /// approach half a period (a filter that has not seen the sender for a while, or has
    /// just started) would "correct" good readings by whole periods and lock the track onto
    /// them. Without a prior (or a non-finite one) only the half-period correction and HD
    /// are applied.
    pub fn convert_guarded(&self, reading: u64, prior: Option<TofPrior>) -> ConvertedTof {
        let raw = (reading % self.modulus()) as i64;
        let prior = prior.filter(|p| p.tof_s.is_finite() && p.std_s.is_finite());
        let range_s = self.wrap_period_s();
        let Some(p) = prior.filter(|p| p.std_s <= WRAP_PRIOR_MAX_STD_RANGES * range_s) else {
            return self.convert(reading, None);
        };
        let (unwrapped, wraps) = self.unwrap(raw, p.tof_s);
        // The slip rule of `ultrapose_acoustics::hardware::slip_periods`: a good enough prior,
        // at most a few periods, and the corrected reading agreeing with the prior; anything
        // else (an echo, a stuck receiver) is left as read for the tracker's gate.
        let prior_ticks =
            ((p.tof_s + self.hardware_delay_s) * self.clock_hz - 0.5).clamp(-9.0e15, 9.0e15);
        let slips = -ultrapose_acoustics::hardware::slip_periods(
            (prior_ticks - unwrapped as f64) / self.carrier_period_ticks as f64,
            p.std_s / self.carrier_period_s(),
        );
        let ticks = unwrapped - slips * self.carrier_period_ticks as i64;
        ConvertedTof {
            tof_s: self.tof_of_ticks(ticks),
            ticks,
            carrier_slips: slips,
            wraps,
        }
    }

    /// `raw` moved by the whole number of counter ranges that brings it nearest the prior
    /// TOF `prior_s`: (ticks, ranges added).
    /// A reading that is a quarter of the range or more from the prior however it is
    /// unwrapped is a wrong reading (a zero from a dead receiver, say): it is left as read.
    fn unwrap(&self, raw: i64, prior_s: f64) -> (i64, i64) {
        let prior_ticks =
            ((prior_s + self.hardware_delay_s) * self.clock_hz - 0.5).clamp(-9.0e15, 9.0e15);
        let m = self.modulus() as f64;
        let wraps = ((prior_ticks - raw as f64) / m).round() as i64;
        let unwrapped = raw + wraps * self.modulus() as i64;
        if (unwrapped as f64 - prior_ticks).abs() >= 0.25 * m {
            return (raw, 0);
        }
        (unwrapped, wraps)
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

    /// Converts the reading of channel `channel` with a prior that states its uncertainty
    /// ([`CountConverter::convert_guarded`]); without one, no slip is removed: unlike
    /// [`Self::convert`] the channel's previous TOF is not used as the prior, since a slip in
    /// it (the first reading, say) would be carried into every later reading.
    ///
    /// # Panics
    /// If `channel` is not below the channel count given to [`SlipRecovery::new`]
    /// (programmer error).
    pub fn convert_guarded(
        &mut self,
        converter: &CountConverter,
        channel: usize,
        reading: u64,
        prior: Option<TofPrior>,
    ) -> ConvertedTof {
        let c = converter.convert_guarded(reading, prior);
        self.last_tof_s[channel] = Some(c.tof_s);
        if c.carrier_slips != 0 {
            self.slips[channel] += 1;
        }
        c
    }

    /// Converts one reading of a sender at a known position (a reference sender): `readings`
    /// and `model_tof_s` per microphone (the model TOF without hardware delay from the known
    /// position and the current atmosphere estimate), results into `out`. The model is right
    /// up to the inverse sound speed, a common factor: with three or more readings it is
    /// scaled by the median over the channels of `reading / model` (each reading unwrapped
    /// to the model first), which a slipped minority does not move, so that a prior
    /// atmosphere degrees off does not shift long rays by a period; each reading's slip is
    /// then removed against the scaled model. Channel `offset + i` of this recovery counts
    /// microphone `i`'s slips. Returns the number of readings with a slip removed. Does not
    /// allocate (up to 64 microphones; beyond, the model is not scaled).
    ///
    /// # Panics
    /// If the slices differ in length or `offset + readings.len()` exceeds the channel count
    /// (programmer error).
    pub fn convert_known_sender(
        &mut self,
        converter: &CountConverter,
        offset: usize,
        readings: &[Option<u64>],
        model_tof_s: &[Option<f64>],
        out: &mut [Option<ConvertedTof>],
    ) -> u64 {
        assert!(readings.len() == model_tof_s.len() && readings.len() == out.len());
        let mut ratios = [0.0f64; 64];
        let mut n = 0;
        for (r, m) in readings.iter().zip(model_tof_s) {
            if let (Some(r), Some(m)) = (r, m.filter(|m| m.is_finite() && *m > 0.0))
                && n < ratios.len()
            {
                // Unwrapped only (no slip): the ratio of the reading as it is.
                let raw = (r % converter.modulus()) as i64;
                let (ticks, _) = converter.unwrap(raw, m);
                let ratio = converter.tof_of_ticks(ticks) / m;
                if ratio.is_finite() {
                    ratios[n] = ratio;
                    n += 1;
                }
            }
        }
        let scale = if n >= 3 && readings.len() <= ratios.len() {
            let r = &mut ratios[..n];
            r.sort_unstable_by(f64::total_cmp);
            let med = if n % 2 == 1 {
                r[n / 2]
            } else {
                0.5 * (r[n / 2 - 1] + r[n / 2])
            };
            // A common factor of more than 10 % is not the air (30 degC is 5 %).
            if (med - 1.0).abs() < 0.1 { med } else { 1.0 }
        } else {
            1.0
        };
        let mut removed = 0;
        for (i, ((r, m), o)) in readings
            .iter()
            .zip(model_tof_s)
            .zip(out.iter_mut())
            .enumerate()
        {
            *o = r.map(|r| {
                let prior = m.filter(|m| m.is_finite()).map(|m| TofPrior {
                    tof_s: m * scale,
                    std_s: 0.0,
                });
                let c = converter.convert_guarded(r, prior);
                self.last_tof_s[offset + i] = Some(c.tof_s);
                if c.carrier_slips != 0 {
                    self.slips[offset + i] += 1;
                    removed += 1;
                }
                c
            });
        }
        removed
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

    #[test]
    fn a_guarded_prior_removes_slips_only_when_it_is_precise() {
        let conv = CountConverter::prototype(1e-5).unwrap();
        let truth = 30_000i64;
        let tof = conv.tof_of_ticks(truth);
        let reading = conv.reading_of(truth, 1);
        let prior = |std_s| {
            Some(TofPrior {
                tof_s: tof + 1e-6,
                std_s,
            })
        };
        // 0.5 us: removed (the corrected reading 2 prior STDs from the prior).
        let c = conv.convert_guarded(reading, prior(5e-7));
        assert_eq!((c.ticks, c.carrier_slips), (truth, 1));
        // Corrected, it would still lie 8 prior STDs (and more than 1/8 period) from the
        // prior: no slip but a wrong reading (or a wrong prior), left as read for the gate.
        let far_prior = Some(TofPrior {
            tof_s: tof + 4e-6,
            std_s: 5e-7,
        });
        let c = conv.convert_guarded(reading, far_prior);
        assert_eq!((c.ticks, c.carrier_slips), (truth + 250, 0));
        // Half a period late (an echo of 12.5 us): not moved either way.
        let echo = conv.reading_of(truth + 125, 0);
        let c = conv.convert_guarded(echo, prior(5e-7));
        assert_eq!((c.ticks, c.carrier_slips), (truth + 125, 0));
        // 6 us (a filter just started, or blind for a while): the slip stays, the reading
        // is not moved by a guess.
        let c = conv.convert_guarded(reading, prior(6e-6));
        assert_eq!((c.ticks, c.carrier_slips), (truth + 250, 0));
        // No prior: as read (the previous reading is not a prior).
        assert_eq!(conv.convert_guarded(reading, None).ticks, truth + 250);
        // A reading 40 periods off is not a slip (a stuck receiver): left alone.
        let stuck = conv.reading_of(truth + 40 * 250, 0);
        let c = conv.convert_guarded(stuck, prior(5e-7));
        assert_eq!((c.ticks, c.carrier_slips), (truth + 40 * 250, 0));
        // Beyond the counter's range: unwrapped by an imprecise prior too.
        let far = 70_000i64;
        let c = conv.convert_guarded(
            conv.reading_of(far, 0),
            Some(TofPrior {
                tof_s: conv.tof_of_ticks(far) + 1e-4,
                std_s: 5e-5,
            }),
        );
        assert_eq!((c.ticks, c.wraps), (far, 1));
        assert!((conv.wrap_period_s() - 6.5536e-3).abs() < 1e-15);
    }

    #[test]
    fn a_known_sender_is_corrected_against_its_model_not_its_last_reading() {
        // A reference sender's first reading, M2 slipped by one period, the model 5 degC
        // off (0.9 %, 27 us on a 3 ms ray: more than half a period): the common factor of
        // the readings rescales the model, and the slip is removed exactly.
        let conv = CountConverter::prototype(0.0).unwrap();
        let truth = [30_511i64, 30_510, 20_487, 31_352];
        let readings: Vec<Option<u64>> = truth
            .iter()
            .enumerate()
            .map(|(i, &t)| Some(conv.reading_of(t, i64::from(i == 1))))
            .collect();
        let model: Vec<Option<f64>> = truth
            .iter()
            .map(|&t| Some(conv.tof_of_ticks(t) * 1.009))
            .collect();
        let mut rec = SlipRecovery::new(4);
        let mut out = vec![None; 4];
        assert_eq!(
            rec.convert_known_sender(&conv, 0, &readings, &model, &mut out),
            1
        );
        for (o, t) in out.iter().zip(truth) {
            assert_eq!(o.unwrap().ticks, t);
        }
        assert_eq!(rec.slips_per_channel(), &[0, 1, 0, 0]);
    }
}
