//! The ranging hardware (Ch. 4): 40 kHz carrier, 10 MHz 16-bit counters with half-period
//! correction, hardware delay HD, counter wraparound, carrier period-slip recovery (Sec. 4.3.3
//! and the `clean()` routine of App. E), pulse-rate ambiguity limits (Sec. 4.3.1), time
//! multiplexing of several senders, and the small error terms of Sec. 5.2.4 (reverberation
//! bound (5.10)) and Sec. 5.2.5 (Doppler).

use nalgebra::Vector3;

use crate::error::{AcousticsError, finite, positive};

/// Carrier frequency of the prototype, Hz (Sec. 4.2.1).
pub const CARRIER_FREQUENCY_HZ: f64 = 40e3;
/// Counter clock of the prototype, Hz (Sec. 4.2.2, App. D).
pub const COUNTER_CLOCK_HZ: f64 = 10e6;
/// Counter width of the prototype (Intel 8254 chips), bits (Sec. 4.3.2).
pub const COUNTER_BITS: u32 = 16;
/// Wavelength used by the thesis for the 40 kHz carrier, m (Sec. 4.2.1: "lambda = 8.5 mm").
pub const WAVELENGTH_M: f64 = 8.5e-3;

/// Moves `value` by a whole number of `period`s to the representative nearest `prior`;
/// returns the moved value and the number of periods added (`value + k period`).
///
/// This one operation is the carrier-slip recovery (period `T_c`), the counter unwrapping
/// (period `2^bits / f_clk`) and the pulse-rate ambiguity resolution (the pulse period). It is
/// unambiguous when `|truth - prior| < period / 2`.
pub fn nearest_to_prior(value: f64, period: f64, prior: f64) -> (f64, i64) {
    let k = ((prior - value) / period).round();
    (value + k * period, k as i64)
}

/// A prior is trusted to remove a carrier slip when the STD of a reading's difference from it
/// is at most this fraction of the carrier period: 1/6, so that half a period (where the
/// correction goes wrong) is three STDs away (4.2 us for the 25 us period of 40 kHz, 1.4 mm).
pub const SLIP_PRIOR_MAX_STD_PERIODS: f64 = 1.0 / 6.0;

/// The most carrier periods a slip correction removes: a trigger fires a few periods late on
/// a weak signal; a reading farther from the prior is a wrong reading (an echo, a stuck
/// receiver), not a slip, and is left for the filter's gate.
pub const MAX_SLIP_PERIODS: i64 = 5;

/// A corrected reading must lie within this many prior STDs of the prior (or within
/// [`SLIP_RESIDUAL_FLOOR_PERIODS`], whichever is wider): a reading that is no whole number of
/// periods from it (an echo of half a period, say) is not a slip, and moving it by a period
/// would only change the sign of its error.
pub const SLIP_RESIDUAL_MAX_STDS: f64 = 3.0;

/// The residual a corrected reading may always have, carrier periods (1/8: 3.1 us at 40 kHz):
/// for a prior stated with a tiny or zero STD (a reference sender's model TOF) the bound of
/// [`SLIP_RESIDUAL_MAX_STDS`] alone would refuse every correction.
pub const SLIP_RESIDUAL_FLOOR_PERIODS: f64 = 1.0 / 8.0;

/// The carrier-slip rule (Sec. 4.3.3) of `ultrapose track` and the simulator: the whole
/// number of carrier periods `k` to add to a reading that lies `offset_periods` periods below
/// the prior (`(prior - reading) / T_c`), given the STD of a good reading's difference from
/// the prior in periods, `prior_std_periods`. `k` is the nearest integer to the offset when
/// the prior is good enough (`prior_std_periods <= SLIP_PRIOR_MAX_STD_PERIODS`), the slip is
/// plausible (`|k| <= MAX_SLIP_PERIODS`) and the corrected reading agrees with the prior
/// (`|offset - k| <= max(SLIP_RESIDUAL_MAX_STDS * prior_std_periods,
/// SLIP_RESIDUAL_FLOOR_PERIODS)`); else 0 (also for non-finite input).
pub fn slip_periods(offset_periods: f64, prior_std_periods: f64) -> i64 {
    if !(offset_periods.is_finite()
        && prior_std_periods.is_finite()
        && prior_std_periods <= SLIP_PRIOR_MAX_STD_PERIODS)
    {
        return 0;
    }
    let k = offset_periods.round();
    if k.abs() > MAX_SLIP_PERIODS as f64
        || (offset_periods - k).abs()
            > (SLIP_RESIDUAL_MAX_STDS * prior_std_periods).max(SLIP_RESIDUAL_FLOOR_PERIODS)
    {
        return 0;
    }
    k as i64
}

/// A free-running binary counter clocked at `clock_hz` with `bits` bits (an 8254 channel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counter {
    /// Clock frequency, Hz.
    pub clock_hz: f64,
    /// Width, bits (1..=52 so that counts are exact in an f64).
    pub bits: u32,
}

impl Default for Counter {
    /// The prototype: 10 MHz, 16 bit.
    fn default() -> Self {
        Self {
            clock_hz: COUNTER_CLOCK_HZ,
            bits: COUNTER_BITS,
        }
    }
}

impl Counter {
    /// A counter; errors for a non-positive clock or a width outside 1..=52.
    pub fn new(clock_hz: f64, bits: u32) -> Result<Self, AcousticsError> {
        positive("clock_hz", clock_hz)?;
        if !(1..=52).contains(&bits) {
            return Err(AcousticsError::OutOfRange {
                name: "bits",
                value: bits as f64,
                accepted: "1..=52",
            });
        }
        Ok(Self { clock_hz, bits })
    }

    /// Clock period (the raw resolution), s. 0.1 us for the prototype.
    pub fn tick_s(&self) -> f64 {
        1.0 / self.clock_hz
    }

    /// Number of distinct readings, `2^bits`.
    pub fn modulus(&self) -> u64 {
        1u64 << self.bits
    }

    /// Time after which the counter wraps around, s (6.5536 ms for the prototype).
    pub fn wrap_period_s(&self) -> f64 {
        self.modulus() as f64 / self.clock_hz
    }

    /// The reading (whole ticks elapsed, modulo `2^bits`) after an elapsed time `elapsed_s >= 0`.
    pub fn read(&self, elapsed_s: f64) -> u64 {
        let ticks = (elapsed_s * self.clock_hz).floor().max(0.0) as u64;
        ticks % self.modulus()
    }

    /// Time for a reading with the half-period correction of Sec. 4.3.2: `(n + 1/2) / f_clk`,
    /// which makes the quantization error symmetric, within `+-1/(2 f_clk)`. The thesis
    /// "subtracts half a clock period" for its counter's convention; this counter model
    /// truncates (`floor`, [`Counter::read`]), so the symmetric correction adds half a
    /// period. The bound is the same, and a hardware-delay calibration absorbs the
    /// convention either way.
    pub fn time_of_reading_s(&self, reading: u64) -> f64 {
        (reading as f64 + 0.5) / self.clock_hz
    }

    /// Largest quantization error after the half-period correction, s (+-0.05 us for the prototype).
    pub fn max_quantization_error_s(&self) -> f64 {
        0.5 / self.clock_hz
    }

    /// The clock and width needed for a symmetric resolution `resolution_m` (total width of
    /// one count, i.e. +-resolution/2 after half-period correction) on `max_range_m`
    /// at `sound_speed_m_per_s` (Sec. 4.3.2: 25 um on 2 m needs ca. 13.5 MHz and 17 bits).
    pub fn required(
        resolution_m: f64,
        max_range_m: f64,
        sound_speed_m_per_s: f64,
    ) -> Result<Self, AcousticsError> {
        let c = positive("sound_speed_m_per_s", sound_speed_m_per_s)?;
        let clock_hz = c / positive("resolution_m", resolution_m)?;
        let ticks = positive("max_range_m", max_range_m)? / c * clock_hz;
        let bits = (ticks.log2().ceil() as u32).max(1);
        Self::new(clock_hz, bits)
    }
}

/// A TOF recovered from a counter reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveredTof {
    /// The time of flight, s.
    pub tof_s: f64,
    /// Carrier periods removed (positive: the receiver triggered that many periods late).
    pub carrier_slips: i64,
    /// Counter wraparounds added.
    pub wraps: i64,
}

/// One receiver channel: counter, carrier and hardware delay (Sec. 4.3.3).
///
/// A counter reading `CR` is the time from emission to the detected zero crossing:
/// `CR = TOF + HD + k T_c` + quantization, where `HD` (hardware delay) is the electronic delay
/// plus the nominal TOA, and `k` the number of carrier periods the trigger slipped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangingChannel {
    /// The counter.
    pub counter: Counter,
    /// Carrier period `T_c`, s (25 us at 40 kHz).
    pub carrier_period_s: f64,
    /// Hardware delay `HD` = electronic delay + nominal TOA, s.
    pub hardware_delay_s: f64,
}

impl Default for RangingChannel {
    /// The prototype: 10 MHz 16-bit counter, 40 kHz carrier, no hardware delay.
    fn default() -> Self {
        Self {
            counter: Counter::default(),
            carrier_period_s: 1.0 / CARRIER_FREQUENCY_HZ,
            hardware_delay_s: 0.0,
        }
    }
}

impl RangingChannel {
    /// The reading the hardware produces for a true `tof_s` when the trigger fires
    /// `slip_periods` carrier periods late (negative: early).
    pub fn simulate_reading(&self, tof_s: f64, slip_periods: i64) -> u64 {
        self.counter
            .read(tof_s + self.hardware_delay_s + slip_periods as f64 * self.carrier_period_s)
    }

    /// TOF from a reading with no prior: half-period correction and HD only (`CR - HD`).
    /// Valid when no slip occurred and the TOF + HD is shorter than one wrap period.
    pub fn tof_without_prior(&self, reading: u64) -> f64 {
        self.counter.time_of_reading_s(reading) - self.hardware_delay_s
    }

    /// TOF from a reading given a prior estimate `prior_tof_s` (Sec. 4.3.3):
    /// `TOF = CR - HD - round((CR - HD - TOF_e) / T_c) T_c`, after unwrapping the counter
    /// to the wrap period nearest the prior.
    ///
    /// The slip is recovered exactly when the prior is within a half carrier period of the
    /// truth (the thesis's "error better than +-T_c/2"); this is the printed formula of
    /// Sec. 4.3.3 with its garbled `mod` read as rounding to the nearest period. The counter
    /// unwrapping needs the prior within half a wrap period (3.3 ms for the prototype).
    pub fn tof_with_prior(
        &self,
        reading: u64,
        prior_tof_s: f64,
    ) -> Result<RecoveredTof, AcousticsError> {
        let prior = finite("prior_tof_s", prior_tof_s)?;
        let raw = self.counter.time_of_reading_s(reading);
        let (unwrapped, wraps) = nearest_to_prior(
            raw,
            self.counter.wrap_period_s(),
            prior + self.hardware_delay_s,
        );
        let (tof, k) = nearest_to_prior(
            unwrapped - self.hardware_delay_s,
            self.carrier_period_s,
            prior,
        );
        Ok(RecoveredTof {
            tof_s: tof,
            carrier_slips: -k,
            wraps,
        })
    }
}

/// The `clean()` routine of App. E, which removes carrier slips from a stream of readings of
/// one channel using the previous cleaned reading as the prior.
///
/// In counter ticks (the 8254 counts down from 0xFFFF; the program passes `0xFFFF - input`):
/// with `x = old - in`, if `x > threshold` the reading is moved up by
/// `(trunc((x - threshold) / period) + 1)` periods; if `x < -threshold` it is moved down by
/// `(1 - trunc((x + threshold) / period))` periods (the printed `mod.quot = 1` read as
/// `mod.quot - 1`, the only reading symmetric to the first branch); else it is kept. The first
/// two readings are taken as they are (`count < 3`). The thesis uses a period of 250 ticks
/// (25 us at 10 MHz) and a threshold of 200 ticks: a genuine change of the TOF of up to
/// 20 us per sample is kept, a slip of any number of periods is removed.
///
/// Note the windows are not centred: a reading corrected upwards ends in `(old - 200, old + 50]`
/// ticks, one corrected downwards in `[old - 50, old + 200)`. So unlike
/// [`RangingChannel::tof_with_prior`] it keeps fast genuine motion (up to 200 ticks per
/// sample), but a slip combined with a TOF change of more than 50 ticks (5 us, 1.7 mm) per
/// sample against the slip's direction is mis-corrected by one period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CleanFilter {
    /// Carrier period in counter ticks (250 in App. E).
    pub period_ticks: i64,
    /// Threshold beyond which a change is taken as a slip, ticks (200 in App. E).
    pub threshold_ticks: i64,
    old: i64,
    count: u64,
}

impl Default for CleanFilter {
    /// App. E's constants: `CARRIER_PERIOD 250`, threshold 200.
    fn default() -> Self {
        Self::new(250, 200)
    }
}

impl CleanFilter {
    /// A filter with the given carrier period and threshold, in ticks.
    ///
    /// # Panics
    /// If `period_ticks <= 0` or `threshold_ticks` is outside `0..period_ticks` (programmer error).
    pub fn new(period_ticks: i64, threshold_ticks: i64) -> Self {
        assert!(period_ticks > 0 && (0..period_ticks).contains(&threshold_ticks));
        Self {
            period_ticks,
            threshold_ticks,
            old: 0,
            count: 0,
        }
    }

    /// Cleans one reading `input_ticks` (elapsed ticks) and returns the cleaned value.
    pub fn clean(&mut self, input_ticks: i64) -> i64 {
        self.count += 1;
        let x = self.old - input_ticks;
        let (p, t) = (self.period_ticks, self.threshold_ticks);
        self.old = if self.count < 3 {
            input_ticks
        } else if x > t {
            // C's div() truncates toward zero; x - t > 0 here.
            input_ticks + ((x - t) / p + 1) * p
        } else if x < -t {
            input_ticks + ((x + t) / p - 1) * p
        } else {
            input_ticks
        };
        self.old
    }
}

/// Highest pulse rate without range ambiguity when nothing is known about the range, Hz:
/// `c / max_range` (Sec. 4.3.1: ca. 170 Hz for 2 m).
pub fn max_unambiguous_pulse_rate_hz(
    max_range_m: f64,
    sound_speed_m_per_s: f64,
) -> Result<f64, AcousticsError> {
    Ok(positive("sound_speed_m_per_s", sound_speed_m_per_s)?
        / positive("max_range_m", max_range_m)?)
}

/// Highest pulse rate at which a prior range known within `+-prior_error_m` still resolves
/// which pulse an arrival belongs to, Hz: `c / (2 e)`.
///
/// The arrival is ambiguous modulo the pulse period `T`; it is resolved when the prior's
/// uncertainty interval, `2 e / c` wide, is shorter than `T`. Sec. 4.3.1 states 3.4 kHz for
/// `e = 10 cm`, which is `c / e`: a factor 2 above this bound (the thesis seems to count the
/// interval's half width); we keep the bound that follows from the argument.
pub fn max_pulse_rate_with_prior_hz(
    prior_error_m: f64,
    sound_speed_m_per_s: f64,
) -> Result<f64, AcousticsError> {
    Ok(positive("sound_speed_m_per_s", sound_speed_m_per_s)?
        / (2.0 * positive("prior_error_m", prior_error_m)?))
}

/// Resolves a TOF measured modulo the pulse period (the arrival may belong to an earlier
/// pulse) with a prior: the representative `arrival_s + k T` nearest `prior_tof_s`.
pub fn resolve_pulse_ambiguity(arrival_s: f64, pulse_period_s: f64, prior_tof_s: f64) -> f64 {
    nearest_to_prior(arrival_s, pulse_period_s, prior_tof_s).0
}

/// Round-robin time multiplexing of several senders on one channel (Sec. 4.3.1):
/// sender `k` of `n` emits in slot `k` of each frame of `n` slots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeMultiplex {
    /// Slot length (one pulse period), s.
    pub slot_s: f64,
    /// Number of senders sharing the channel.
    pub senders: usize,
}

impl TimeMultiplex {
    /// A schedule; errors for a non-positive slot or no sender.
    pub fn new(slot_s: f64, senders: usize) -> Result<Self, AcousticsError> {
        positive("slot_s", slot_s)?;
        if senders == 0 {
            return Err(AcousticsError::TooFewChannels {
                what: "senders",
                available: 0,
                required: 1,
            });
        }
        Ok(Self { slot_s, senders })
    }

    /// The shortest slot that lets every pulse arrive before the next emission:
    /// `max_range / c + guard_s` (the guard leaves room for the reverberation to decay).
    pub fn min_slot_s(
        max_range_m: f64,
        sound_speed_m_per_s: f64,
        guard_s: f64,
    ) -> Result<f64, AcousticsError> {
        Ok(positive("max_range_m", max_range_m)?
            / positive("sound_speed_m_per_s", sound_speed_m_per_s)?
            + guard_s.max(0.0))
    }

    /// Emission time of `sender` in `frame`, s.
    pub fn emission_time_s(&self, frame: u64, sender: usize) -> f64 {
        (frame as f64 * self.senders as f64 + sender as f64) * self.slot_s
    }

    /// Which (frame, sender) emitted last before `time_s` (>= 0): the one whose echo a
    /// reception at `time_s` belongs to when slots are at least the longest TOF.
    pub fn emitter_before(&self, time_s: f64) -> (u64, usize) {
        let slot = (time_s / self.slot_s).floor().max(0.0) as u64;
        (
            slot / self.senders as u64,
            (slot % self.senders as u64) as usize,
        )
    }

    /// Update rate of each sender's position, Hz: the pulse rate divided by the number of
    /// senders (a third for orientation from three senders, Sec. 4.3.1).
    pub fn rate_per_sender_hz(&self) -> f64 {
        1.0 / (self.slot_s * self.senders as f64)
    }
}

/// Doppler error of a TOF, Sec. 5.2.5:
/// `Delta tof = -(k / f0) (v^T e) / (c + w^T e)`, s, where the TOA is taken at the zero crossing
/// after the `k`-th carrier period, `v` is the sender velocity, `w` the wind, `e` the unit
/// direction sender -> microphone (normalized here).
pub fn doppler_tof_error_s(
    periods_to_toa: f64,
    carrier_hz: f64,
    sender_velocity_m_per_s: &Vector3<f64>,
    wind_m_per_s: &Vector3<f64>,
    direction: &Vector3<f64>,
    sound_speed_m_per_s: f64,
) -> Result<f64, AcousticsError> {
    let f0 = positive("carrier_hz", carrier_hz)?;
    let c = positive("sound_speed_m_per_s", sound_speed_m_per_s)?;
    let n = positive("direction norm", direction.norm())?;
    let e = direction / n;
    let denom = c + wind_m_per_s.dot(&e);
    positive("c + w^T e", denom)?;
    Ok(-(finite("periods_to_toa", periods_to_toa)? / f0) * sender_velocity_m_per_s.dot(&e) / denom)
}

/// Extrapolates a measured SNR (dB) from `reference_distance_m` to `distance_m` as Sec. 5.2.4
/// does with Table 5.1: the noise level stays, the signal falls as `exp(-gamma d) / d`
/// (spherical spreading and the amplitude damping `gamma`, neper/m, Sec. 4.4.1). A
/// misalignment is a further loss read off the radiation chart (about 14 dB at 90 deg), which
/// Table 5.1's two angle columns already contain.
pub fn extrapolate_snr_db(
    snr_db: f64,
    reference_distance_m: f64,
    distance_m: f64,
    damping_np_per_m: f64,
) -> Result<f64, AcousticsError> {
    let r0 = positive("reference_distance_m", reference_distance_m)?;
    let r = positive("distance_m", distance_m)?;
    let db_per_np = 20.0 / std::f64::consts::LN_10;
    Ok(finite("snr_db", snr_db)?
        - 20.0 * (r / r0).log10()
        - db_per_np * finite("damping_np_per_m", damping_np_per_m)? * (r - r0))
}

/// Converts an SNR in dB to an amplitude ratio: `10^(dB/20)`.
pub fn snr_amplitude_from_db(snr_db: f64) -> f64 {
    10f64.powf(snr_db / 20.0)
}

/// Worst-case reverberation (or background-noise) error, eq. (5.10), read as in
/// docs/reproduction.md: a noise component of amplitude `1/SNR` (relative to the signal) in
/// quadrature with the carrier shifts the zero crossing by `arctan(1/SNR) / (2 pi)` periods,
/// i.e. a position error `(lambda / 2 pi) arctan(1 / SNR)`.
///
/// That is the thesis's bound, kept to reproduce its numbers; it is not the true worst case.
/// Over all phases of an interferer of relative amplitude `a = 1/SNR` the zero crossing moves
/// by at most `arcsin(a) / (2 pi)` periods (the quadrature interferer, which the thesis calls
/// the worst case, gives `arctan(a)`): at 6 dB 0.71 mm instead of 0.63 mm, at SNR = 1 a
/// quarter wavelength (2.1 mm) instead of 1.06 mm.
///
/// `snr_amplitude` is an amplitude ratio (>= 1 for a usable measurement, Sec. 5.2.4; any
/// positive value is accepted). Returns the position error in m; divide by `c` for seconds
/// (or use [`reverberation_tof_error_s`]).
pub fn reverberation_error_m(snr_amplitude: f64, wavelength_m: f64) -> Result<f64, AcousticsError> {
    let snr = positive("snr_amplitude", snr_amplitude)?;
    Ok(positive("wavelength_m", wavelength_m)? / (2.0 * std::f64::consts::PI) * (1.0 / snr).atan())
}

/// Eq. (5.10) as a TOF error, s: `arctan(1/SNR) / (2 pi f0)`.
pub fn reverberation_tof_error_s(
    snr_amplitude: f64,
    carrier_hz: f64,
) -> Result<f64, AcousticsError> {
    let snr = positive("snr_amplitude", snr_amplitude)?;
    Ok((1.0 / snr).atan() / (2.0 * std::f64::consts::PI * positive("carrier_hz", carrier_hz)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_periods_follows_the_three_conditions() {
        // A 2-period slip with a good prior: corrected.
        assert_eq!(slip_periods(2.01, 0.05), 2);
        assert_eq!(slip_periods(-1.02, 0.05), -1);
        // A prior too uncertain, a slip too large, a reading between periods (an echo).
        assert_eq!(slip_periods(2.0, 0.2), 0);
        assert_eq!(slip_periods(6.0, 0.05), 0);
        assert_eq!(slip_periods(0.5, 0.05), 0);
        assert_eq!(slip_periods(1.4, 0.1), 0);
        // A prior with no stated spread (a known sender's model): residuals up to 1/8 period.
        assert_eq!(slip_periods(1.1, 0.0), 1);
        assert_eq!(slip_periods(1.2, 0.0), 0);
        assert_eq!(slip_periods(f64::NAN, 0.05), 0);
        assert_eq!(slip_periods(1.0, f64::NAN), 0);
        // No slip.
        assert_eq!(slip_periods(0.1, 0.05), 0);
    }

    #[test]
    fn nearest_to_prior_basics() {
        assert_eq!(nearest_to_prior(10.0, 3.0, 1.2), (1.0, -3));
        let (v, k) = nearest_to_prior(1.0, 3.0, 1.0);
        assert_eq!((v, k), (1.0, 0));
    }

    #[test]
    fn clean_filter_removes_slips() {
        let mut f = CleanFilter::default();
        let base = 40_000i64;
        assert_eq!(f.clean(base), base);
        assert_eq!(f.clean(base + 3), base + 3);
        for slip in [-3i64, -2, -1, 1, 2, 3] {
            // small genuine motion (+-20 ticks) plus a slip of `slip` periods
            let truth = base + 10;
            let got = f.clean(truth + slip * 250);
            assert_eq!(got, truth, "slip {slip}");
            assert_eq!(f.clean(truth), truth);
        }
        // a genuine change of 150 ticks is kept
        assert_eq!(f.clean(base + 160), base + 160);
    }

    #[test]
    fn time_multiplexing() {
        // Sec. 4.3.1: three senders time-multiplexed get a third of the pulse rate each.
        let slot = TimeMultiplex::min_slot_s(2.0, 343.0, 0.2e-3).unwrap();
        assert!((slot - (2.0 / 343.0 + 0.2e-3)).abs() < 1e-15);
        let tm = TimeMultiplex::new(slot, 3).unwrap();
        assert!((tm.rate_per_sender_hz() * 3.0 * slot - 1.0).abs() < 1e-12);
        // every arrival (emission + TOF < slot) is attributed to its emitter
        for frame in 0..4u64 {
            for sender in 0..3 {
                let t = tm.emission_time_s(frame, sender) + 0.99 * 2.0 / 343.0;
                assert_eq!(tm.emitter_before(t), (frame, sender));
            }
        }
        assert!(TimeMultiplex::new(slot, 0).is_err());
        assert!(TimeMultiplex::new(-1.0, 3).is_err());
    }

    #[test]
    fn counter_wraps_and_unwraps() {
        let ch = RangingChannel::default();
        let wrap = ch.counter.wrap_period_s();
        assert!((wrap - 65536e-7).abs() < 1e-15);
        // a 7 ms TOF (beyond the 6.55 ms wrap) reads small, and the prior unwraps it
        let r = ch.simulate_reading(7e-3, 0);
        assert!(r < 5000);
        let got = ch.tof_with_prior(r, 7.001e-3).unwrap();
        assert_eq!(got.wraps, 1);
        assert!((got.tof_s - 7e-3).abs() <= 0.05e-6 + 1e-12);
        assert!(Counter::new(10e6, 0).is_err());
        assert!(Counter::new(0.0, 16).is_err());
    }
}
