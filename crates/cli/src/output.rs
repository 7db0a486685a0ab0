//! Shared helpers for printing results: JSON to stdout, numbers parsed from the command line.

use anyhow::{Context, Result, bail};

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
