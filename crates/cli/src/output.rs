//! Shared helpers for printing results: text and JSON to stdout, warnings to stderr, numbers
//! parsed from the command line.
//!
//! Text reaches standard output only through [`outln!`] and [`out!`] (never `println!`, which
//! panics when the write fails): a failed write (`> /dev/full`) is an error that the command
//! returns, so the program ends with status 1 and says why; a closed pipe (`| head -1`) is
//! a [`std::io::ErrorKind::BrokenPipe`] in the chain, which `main` ends quietly on.
//! Standard error goes through [`errln!`], which ignores a failed write: there is nowhere left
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
    use std::io::Write;
    let text = serde_json::to_string(value).context("serializing the result as JSON")?;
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
