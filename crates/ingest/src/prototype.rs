//! The prototype's data files (thesis App. E, `exp_read.c`): one file per sender, one line
//! per sample, each line four counter readings printed with `%7u` (right-aligned in 7
//! characters), one per receiver channel, in receiver order 1-4.
//!
//! The values are `clean(0xFFFF - input(...))`: elapsed 10 MHz ticks from emission to the
//! detected zero crossing (the 8254 counts down from 0xFFFF), already passed through App. E's
//! slip filter, as 16-bit unsigned integers. The file has no timestamps: sample `k`
//! (0-based) is at `start_time_s + k * sample_period_s`, the program's sampling period.
//!
//! The printed program formats sender 1's line with five `%7u` for four values (a slip of
//! the listing: the fifth column is whatever the C varargs held). A fifth 7-character
//! column is therefore accepted and ignored.

use std::io::BufRead;

use crate::Format;
use crate::csv::{cut_off, other_format_hint, with_hint};
use crate::error::{IngestError, Problem, Result};
use crate::lines::{Line, LineReader, LineReaderDebug};
use crate::record::{
    Decoded, Measurement, MeasurementSource, ReaderOptions, SkipCounts, Validator, ValueKind,
    handle,
};

/// Width of one column, characters (`%7u`).
pub const COLUMN_WIDTH: usize = 7;
/// Receiver channels per line.
pub const CHANNELS: usize = 4;

/// Streams a prototype file as [`Measurement`]s of [`ValueKind::Counts`], sender 0.
#[derive(Debug)]
pub struct PrototypeReader<R> {
    lines: LineReaderDebug<R>,
    source_name: String,
    validator: Validator,
    channels: Vec<String>,
    senders: Vec<String>,
    skipped: SkipCounts,
    clock: SampleClock,
    index: u64,
    record: Measurement,
}

/// The time of sample `k`, `start + k * Ts`, computed so that it is the `f64` nearest the
/// decimal value a person reads: for `Ts = 0.02`, sample 251 is at 5.02 s, not at
/// `251.0 * 0.02` = 5.0200000000000005 s (the product rounds the representation error of
/// 0.02 up). When `start` and `Ts` are decimals of at most 15 digits after the point (`Ts`
/// the `f64` nearest `m / 10^d`), the time is the integer `s + k m` divided by `10^d`: one
/// correctly rounded division of exact operands, hence the `f64` nearest the exact decimal
/// time. Otherwise (or beyond 2^53) it is `start + k as f64 * Ts`.
#[derive(Debug, Clone, Copy)]
struct SampleClock {
    start_s: f64,
    period_s: f64,
    /// `(s, m, 10^d)`: start and period as integers of `10^-d` s.
    decimal: Option<(i64, i64, f64)>,
}

impl SampleClock {
    fn new(start_s: f64, period_s: f64) -> Self {
        let decimal = (0..=15).find_map(|d| {
            let scale = 10f64.powi(d);
            let as_integer = |x: f64| {
                let n = (x * scale).round();
                // Exact integers only, and `x` must be the f64 nearest `n / 10^d`.
                (n.abs() < 2f64.powi(53) && n / scale == x).then_some(n as i64)
            };
            Some((as_integer(start_s)?, as_integer(period_s)?, scale))
        });
        Self {
            start_s,
            period_s,
            decimal,
        }
    }

    fn time_s(&self, k: u64) -> f64 {
        if let Some((s, m, scale)) = self.decimal
            && let Ok(k) = i64::try_from(k)
            && let Some(n) = k.checked_mul(m).and_then(|km| km.checked_add(s))
            && n.unsigned_abs() < 1 << 53
        {
            return n as f64 / scale;
        }
        self.start_s + k as f64 * self.period_s
    }
}

impl<R: BufRead> PrototypeReader<R> {
    /// A reader of `input` named `source_name` (for errors), for the sender named `sender`,
    /// with samples every `sample_period_s` (s, > 0) from `start_time_s` (s).
    ///
    /// # Errors
    /// A non-positive or non-finite sample period, a non-finite start, invalid options.
    pub fn new(
        input: R,
        source_name: impl Into<String>,
        sender: impl Into<String>,
        start_time_s: f64,
        sample_period_s: f64,
        options: ReaderOptions,
    ) -> Result<Self> {
        options.check()?;
        if !(sample_period_s.is_finite() && sample_period_s > 0.0 && sample_period_s < 1e6) {
            return Err(IngestError::Parameter {
                name: "sample_period_s",
                value: sample_period_s,
                accepted: "(0, 1e6) s",
            });
        }
        if !start_time_s.is_finite() {
            return Err(IngestError::Parameter {
                name: "start_time_s",
                value: start_time_s,
                accepted: "finite s",
            });
        }
        Ok(Self {
            lines: LineReaderDebug(LineReader::new(input, options.max_line_bytes)),
            source_name: source_name.into(),
            validator: Validator::new(options, ValueKind::Counts),
            channels: (1..=CHANNELS).map(|k| format!("R{k}")).collect(),
            senders: vec![sender.into()],
            skipped: SkipCounts::default(),
            clock: SampleClock::new(start_time_s, sample_period_s),
            index: 0,
            record: Measurement {
                line: 0,
                time_s: 0.0,
                sender: 0,
                values: vec![None; CHANNELS],
                temperature_c: None,
            },
        })
    }

    /// Decodes a line of `n` bytes and `chars` characters whose first (at most 35) bytes are
    /// `bytes`.
    fn decode(&mut self, line_no: u64, n: usize, chars: usize, bytes: &[u8]) -> Result<Decoded> {
        let policy = self.validator.options.policy;
        let (name, sk) = (&self.source_name, &mut self.skipped);
        if !(n == CHANNELS * COLUMN_WIDTH || n == (CHANNELS + 1) * COLUMN_WIDTH) {
            return handle(
                policy,
                sk,
                name,
                line_no,
                1,
                "line",
                Problem::Malformed {
                    expected: format!(
                        "{CHANNELS} (or 5) right-aligned unsigned integers of {COLUMN_WIDTH} characters each ({} or {} characters), got {chars} characters",
                        CHANNELS * COLUMN_WIDTH,
                        (CHANNELS + 1) * COLUMN_WIDTH
                    ),
                },
            );
        }
        for k in 0..n / COLUMN_WIDTH {
            let col = k * COLUMN_WIDTH;
            let field = &bytes[col..col + COLUMN_WIDTH];
            let digits = field
                .iter()
                .position(|b| *b != b' ')
                .unwrap_or(COLUMN_WIDTH);
            let ok = digits < COLUMN_WIDTH && field[digits..].iter().all(u8::is_ascii_digit);
            if !ok {
                let fname = if k < CHANNELS {
                    self.channels[k].as_str()
                } else {
                    "column 5"
                };
                let shown = String::from_utf8_lossy(field).into_owned();
                return handle(
                    policy,
                    sk,
                    name,
                    line_no,
                    col + 1,
                    fname,
                    Problem::NotANumber {
                        text: shown,
                        expected: "a right-aligned unsigned integer (%7u)".into(),
                    },
                );
            }
            if k >= CHANNELS {
                continue; // the listing's fifth column: ignored
            }
            // At most 7 ASCII digits: fits a u64.
            let v: u64 = field[digits..]
                .iter()
                .fold(0u64, |a, d| a * 10 + u64::from(d - b'0'));
            match self.validator.check_count(v) {
                Ok(v) => self.record.values[k] = Some(v),
                Err(p) => {
                    return handle(policy, sk, name, line_no, col + 1, &self.channels[k], p);
                }
            }
        }
        Ok(Decoded::Record)
    }
}

impl<R: BufRead> MeasurementSource for PrototypeReader<R> {
    fn next_measurement(&mut self) -> Result<Option<&Measurement>> {
        loop {
            let (line_no, line) = match self.lines.0.next_line() {
                Ok(Some(l)) => l,
                Ok(None) => return Ok(None),
                Err(error) => {
                    return Err(IngestError::Io {
                        source_name: self.source_name.clone(),
                        line: self.lines.0.line(),
                        error,
                    });
                }
            };
            // Every line is a sample: a skipped line still advances the sample clock.
            let index = self.index;
            self.index += 1;
            let max = self.validator.options.max_line_bytes;
            let decoded = match line {
                Line::TooLong => {
                    let policy = self.validator.options.policy;
                    handle(
                        policy,
                        &mut self.skipped,
                        &self.source_name,
                        line_no,
                        1,
                        "line",
                        Problem::LineTooLong { max_bytes: max },
                    )?
                }
                Line::NotUtf8 => {
                    let policy = self.validator.options.policy;
                    handle(
                        policy,
                        &mut self.skipped,
                        &self.source_name,
                        line_no,
                        1,
                        "line",
                        Problem::NotUtf8,
                    )?
                }
                Line::Text(t) => {
                    // Copy out of the line buffer's borrow (at most 35 bytes are used).
                    let mut buf = [0u8; (CHANNELS + 1) * COLUMN_WIDTH];
                    let n = t.len();
                    let used = n.min(buf.len());
                    buf[..used].copy_from_slice(&t.as_bytes()[..used]);
                    // Characters, for the message about a wrong width (counted only then).
                    let chars =
                        if n == CHANNELS * COLUMN_WIDTH || n == (CHANNELS + 1) * COLUMN_WIDTH {
                            n
                        } else {
                            t.chars().count()
                        };
                    // On the first line, a hint when it is another format's (a CSV file saved
                    // as .txt); a cut-off last line says so.
                    let other = if line_no == 1 {
                        other_format_hint(t, Format::Prototype)
                    } else {
                        ""
                    };
                    match self.decode(line_no, n, chars, &buf[..used]) {
                        Ok(d) => d,
                        Err(e) if !other.is_empty() => return Err(with_hint(e, other)),
                        Err(e) if self.lines.0.unterminated() => return Err(cut_off(e)),
                        Err(e) => return Err(e),
                    }
                }
            };
            if let Decoded::Record = decoded {
                self.record.line = line_no;
                self.record.time_s = self.clock.time_s(index);
                return Ok(Some(&self.record));
            }
        }
    }
    fn channels(&self) -> &[String] {
        &self.channels
    }
    fn senders(&self) -> &[String] {
        &self.senders
    }
    fn kind(&self) -> ValueKind {
        ValueKind::Counts
    }
    fn skipped(&self) -> &SkipCounts {
        &self.skipped
    }
    fn source_name(&self) -> &str {
        &self.source_name
    }
}

/// Writes one prototype line (`%7u` x 4 and a newline), for simulations and tests.
pub fn write_prototype_line(
    out: &mut impl std::io::Write,
    readings: &[u64; CHANNELS],
) -> std::io::Result<()> {
    writeln!(
        out,
        "{:>7}{:>7}{:>7}{:>7}",
        readings[0], readings[1], readings[2], readings[3]
    )
}

#[cfg(test)]
mod tests {
    use super::SampleClock;

    #[test]
    fn sample_times_are_the_nearest_f64_to_the_decimal_time() {
        let c = SampleClock::new(0.0, 0.02);
        assert_eq!(251.0 * 0.02, 5.0200000000000005);
        assert_eq!(c.time_s(251), 5.02);
        assert_eq!(c.time_s(0), 0.0);
        // A start: 0.1 + 2.0 * 0.1 = 0.30000000000000004 in floating point.
        assert_eq!(0.1 + 2.0 * 0.1, 0.30000000000000004);
        let c = SampleClock::new(0.1, 0.1);
        assert_eq!(c.time_s(2), 0.3);
        // A negative start: -1.5 + 3.0 * 0.3 = -0.6000000000000001.
        assert_eq!(-1.5 + 3.0 * 0.3, -0.6000000000000001);
        let c = SampleClock::new(-1.5, 0.3);
        assert_eq!(c.time_s(3), -0.6);
        // A period with no short decimal form: the product, as before.
        let ts = 1.0 / 3.0;
        let c = SampleClock::new(0.0, ts);
        assert_eq!(c.time_s(7), 7.0 * ts);
        // Beyond 2^53 units of the decimal: the product too.
        let c = SampleClock::new(0.0, 0.02);
        let k = u64::MAX;
        assert_eq!(c.time_s(k), k as f64 * 0.02);
    }
}
