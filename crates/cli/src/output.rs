//! Shared helpers for printing results: text and JSON to stdout, warnings to stderr, numbers
//! parsed from the command line.
//!
//! Text reaches standard output only through `outln!` and `out!` (never `println!`, which
//! panics when the write fails): a failed write (`> /dev/full`) is an error that the command
//! returns, so the program ends with status 1 and says why; a closed pipe (`| head -1`) is
//! a [`std::io::ErrorKind::BrokenPipe`] in the chain, which `main` ends quietly on.
//! Standard error goes through `errln!`, which ignores a failed write: there is nowhere left
//! to report it, and a warning that cannot be shown is no reason to stop a run.

use anyhow::{Context, Result, bail};

/// Writes `args` to standard output (locked for the call).
///
/// # Errors
/// The write failed ("writing to standard output", with the I/O error as its cause).
pub fn write_stdout(args: std::fmt::Arguments<'_>) -> Result<()> {
    use std::io::Write;
    std::io::stdout()
        .lock()
        .write_fmt(args)
        .context("writing to standard output")
}

/// Writes `args` to standard error, ignoring a failed write (see the module documentation).
pub fn write_stderr(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let _ = std::io::stderr().lock().write_fmt(args);
}

/// Buffered standard output for a stream of records (`track`'s lines): every failed write is
/// "writing to standard output" with the I/O error as its cause.
pub struct StdoutWriter(std::io::BufWriter<std::io::Stdout>);

impl StdoutWriter {
    /// Standard output, buffered.
    pub fn new() -> Self {
        Self(std::io::BufWriter::new(std::io::stdout()))
    }

    /// Appends `bytes`.
    ///
    /// # Errors
    /// The write failed.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        use std::io::Write;
        self.0
            .write_all(bytes)
            .context("writing to standard output")
    }

    /// Writes what is buffered.
    ///
    /// # Errors
    /// The write failed.
    pub fn flush(&mut self) -> Result<()> {
        use std::io::Write;
        self.0.flush().context("writing to standard output")
    }
}

/// How many warnings of one kind are shown (then only counted; [`RepeatedWarnings::finish`]
/// says how many more there were).
pub const MAX_REPEATED_WARNINGS: u64 = 10;

/// A warning that can repeat for every row of an input (an inconsistent fix, a row without a
/// fix, a skipped record, a sample whose joints disagree): the first [`MAX_REPEATED_WARNINGS`]
/// are printed, the rest counted, so a file of a million bad rows gives a screenful of
/// stderr, not gigabytes. Every command prints its per-row warnings through this type.
pub struct RepeatedWarnings {
    what: &'static str,
    max: u64,
    count: u64,
}

impl RepeatedWarnings {
    /// Warnings about `what` (`"inconsistent fixes"`), the first `max` shown.
    pub fn new(what: &'static str, max: u64) -> Self {
        Self {
            what,
            max,
            count: 0,
        }
    }

    /// Warnings about `what`, the first [`MAX_REPEATED_WARNINGS`] shown.
    pub fn capped(what: &'static str) -> Self {
        Self::new(what, MAX_REPEATED_WARNINGS)
    }

    /// Counts one warning and returns whether it is to be shown.
    pub fn show(&mut self) -> bool {
        self.count += 1;
        self.count <= self.max
    }

    /// Counts one warning and prints `warning: <args>` if it is among the first shown.
    pub fn warn(&mut self, args: std::fmt::Arguments<'_>) {
        if self.show() {
            write_stderr(format_args!("warning: {args}\n"));
        }
    }

    /// How many were counted (shown or not).
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The closing line when some were not shown: `N more <what> not shown (...)`.
    pub fn finish(&self) -> Option<String> {
        (self.count > self.max).then(|| {
            format!(
                "{} more {} not shown (the first {} are above)",
                self.count - self.max,
                self.what,
                self.max
            )
        })
    }

    /// Prints the closing line of [`Self::finish`], prefixed by `source: `, if there is one.
    pub fn print_finish(&self, source: &str) {
        if let Some(text) = self.finish() {
            write_stderr(format_args!("{source}: {text}\n"));
        }
    }
}

/// Prints `warning: <w>` for each of `warnings` (about `what`), the first
/// [`MAX_REPEATED_WARNINGS`] of them, then the count of the others: the one way a command
/// prints a list of warnings that can grow with its input.
pub fn print_warnings<'a>(what: &'static str, warnings: impl IntoIterator<Item = &'a String>) {
    let mut cap = RepeatedWarnings::capped(what);
    for w in warnings {
        cap.warn(format_args!("{w}"));
    }
    if let Some(text) = cap.finish() {
        write_stderr(format_args!("warning: {text}\n"));
    }
}

/// How often a live session repeats the count of records `--skip-invalid` skipped.
pub const SKIP_REPORT_INTERVAL: std::time::Duration = std::time::Duration::from_secs(5);

/// The warnings of a session about records `--skip-invalid` skipped, as they happen: the
/// first [`MAX_REPEATED_WARNINGS`] times new skips are seen, at once with the line and problem
/// of the last of them (through [`RepeatedWarnings`]), then the count so far at most once every
/// `interval` while skips continue (the summary has the totals). A live stream thus shows a
/// problem when it starts, not when the input closes.
pub struct SkipWarnings {
    interval: std::time::Duration,
    reported: u64,
    last: Option<std::time::Instant>,
    named: RepeatedWarnings,
}

impl SkipWarnings {
    /// Reports at most once every `interval` after the first [`MAX_REPEATED_WARNINGS`].
    pub fn new(interval: std::time::Duration) -> Self {
        Self {
            interval,
            reported: 0,
            last: None,
            named: RepeatedWarnings::capped("skipped records"),
        }
    }

    /// The warning for `counts` of `source` now, if one is due (and marks it reported).
    pub fn due(
        &mut self,
        source: &str,
        counts: &ultrapose_ingest::SkipCounts,
        now: std::time::Instant,
    ) -> Option<String> {
        let total = counts.total();
        if total == self.reported {
            return None;
        }
        let at = counts
            .last
            .map_or(String::new(), |s| format!("line {} ({})", s.line, s.kind));
        let new = total - self.reported;
        let text = if self.named.count() < MAX_REPEATED_WARNINGS {
            self.named.show();
            // More than one skip since the last look: the last named, the others counted.
            let others = if new > 1 {
                format!(" and {} records before it", new - 1)
            } else {
                String::new()
            };
            if self.named.count() == MAX_REPEATED_WARNINGS {
                format!(
                    "{source}: --skip-invalid skipped {at}{others}; further skips are counted \
                     here every {} s and in the summary",
                    self.interval.as_secs()
                )
            } else {
                format!("{source}: --skip-invalid skipped {at}{others}")
            }
        } else {
            match self.last {
                Some(t) if now.duration_since(t) < self.interval => return None,
                _ => format!(
                    "{source}: --skip-invalid has skipped {total} records so far (the last: {at})"
                ),
            }
        };
        self.reported = total;
        self.last = Some(now);
        Some(text)
    }

    /// Prints the warning for `counts` of `source` if one is due.
    pub fn update(&mut self, source: &str, counts: &ultrapose_ingest::SkipCounts) {
        if let Some(w) = self.due(source, counts, std::time::Instant::now()) {
            write_stderr(format_args!("warning: {w}\n"));
        }
    }
}

/// `println!` that returns `anyhow::Result<()>` instead of panicking on a failed write.
macro_rules! outln {
    () => {
        $crate::output::write_stdout(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::output::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that returns `anyhow::Result<()>` instead of panicking on a failed write.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::output::write_stdout(format_args!($($arg)*))
    };
}

/// `eprintln!` that ignores a failed write instead of panicking.
macro_rules! errln {
    () => {
        $crate::output::write_stderr(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::output::write_stderr(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// Prints a serializable value as one line of JSON on stdout.
///
/// # Errors
/// Serialization, or writing to standard output (a closed pipe is an
/// [`std::io::ErrorKind::BrokenPipe`] in the chain, which `main` ends quietly on).
pub fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    let text = serde_json::to_string(value).context("serializing the result as JSON")?;
    print_line(&text)
}

/// [`print_json`] of a value whose texts are the library's (warnings, statuses, reports):
/// spelled with the command line's flags ([`crate::flag_names::flagged`]).
///
/// # Errors
/// As [`print_json`].
pub fn print_json_flagged<T: serde::Serialize>(value: &T) -> Result<()> {
    let value = serde_json::to_value(value).context("serializing the result as JSON")?;
    print_line(&crate::flag_names::flagged(&value))
}

/// Writes `text` and a newline to standard output and flushes it.
fn print_line(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")
        .and_then(|()| out.flush())
        .context("writing to standard output")
}

/// Parses a comma-separated list of exactly `n` finite numbers, e.g. `0.5,0.149,0`.
///
/// `what` names the option in error messages (`--q`, `--position`).
pub fn parse_vector(text: &str, n: usize, what: &str) -> Result<Vec<f64>> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != n {
        bail!(
            "{what} needs {n} comma-separated numbers, got {} in {text:?}",
            parts.len()
        );
    }
    parts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let v: f64 = p
                .parse()
                .with_context(|| format!("{what}: component {} ({p:?}) is not a number", i + 1))?;
            if !v.is_finite() {
                bail!("{what}: component {} must be finite, got {p}", i + 1);
            }
            Ok(v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{RepeatedWarnings, SkipWarnings};
    use std::time::{Duration, Instant};
    use ultrapose_ingest::{SkipCounts, SkippedAt};

    #[test]
    fn skips_are_reported_one_by_one_then_rate_limited() {
        let mut w = SkipWarnings::new(Duration::from_secs(5));
        let t0 = Instant::now();
        let mut c = SkipCounts::default();
        assert_eq!(w.due("<stdin>", &c, t0), None);
        c.malformed = 1;
        c.last = Some(SkippedAt {
            line: 57,
            kind: "malformed",
        });
        assert_eq!(
            w.due("<stdin>", &c, t0).as_deref(),
            Some("<stdin>: --skip-invalid skipped line 57 (malformed)")
        );
        // Nothing new: quiet.
        assert_eq!(w.due("<stdin>", &c, t0 + Duration::from_secs(9)), None);
        // Eight more at once: the last named, the others counted.
        c.malformed = 9;
        c.last = Some(SkippedAt {
            line: 70,
            kind: "malformed",
        });
        assert_eq!(
            w.due("<stdin>", &c, t0).as_deref(),
            Some("<stdin>: --skip-invalid skipped line 70 (malformed) and 7 records before it")
        );
        // Up to the tenth warning: each shown, the tenth telling that only counts follow.
        for _ in 3..10 {
            c.malformed += 1;
            let text = w.due("<stdin>", &c, t0).unwrap();
            assert_eq!(text, "<stdin>: --skip-invalid skipped line 70 (malformed)");
        }
        c.malformed += 1;
        assert_eq!(
            w.due("<stdin>", &c, t0 + Duration::from_secs(1)).as_deref(),
            Some(
                "<stdin>: --skip-invalid skipped line 70 (malformed); further skips are \
                 counted here every 5 s and in the summary"
            )
        );
        // Then within the interval: quiet; after it, the count.
        c.malformed = 40;
        assert_eq!(w.due("<stdin>", &c, t0 + Duration::from_secs(2)), None);
        assert_eq!(
            w.due("<stdin>", &c, t0 + Duration::from_secs(7)).as_deref(),
            Some(
                "<stdin>: --skip-invalid has skipped 40 records so far (the last: line 70 (malformed))"
            )
        );
        c.malformed = 41;
        assert_eq!(w.due("<stdin>", &c, t0 + Duration::from_secs(8)), None);
    }

    #[test]
    fn repeated_warnings_show_the_first_ten_then_count() {
        let mut w = RepeatedWarnings::capped("rows without a fix");
        let shown = (0..25).filter(|_| w.show()).count();
        assert_eq!(shown, 10);
        assert_eq!(w.count(), 25);
        assert_eq!(
            w.finish().as_deref(),
            Some("15 more rows without a fix not shown (the first 10 are above)")
        );
        let mut few = RepeatedWarnings::capped("x");
        assert!(few.show());
        assert_eq!(few.finish(), None);
    }
}
