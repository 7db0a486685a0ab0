//! `ultrapose reproduce`: run every experiment of the thesis the workspace implements and
//! write the reproduction report (`DIR/index.html` and the SVG figures beside it).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use ultrapose_report::check::fmt_sig;
use ultrapose_report::{Check, Figure, Missing, SECTIONS, build_with_progress};

use crate::output::print_json;
use crate::output_file::{OutputDir, write_atomically};
use crate::progress::Progress;

/// Arguments of `ultrapose reproduce`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    ultrapose reproduce --out report\n  \
    ultrapose reproduce --out report --check\n  \
    ultrapose reproduce --out report --json | jq '.checks[] | select(.status != \"pass\")'\n\n\
    Writes DIR/index.html (self-contained, inline CSS), DIR/checks.json and one SVG per figure.\n\
    Each line of the summary: status, check id, ours, thesis, tolerance. A `deviation` is a\n\
    thesis number we do not reproduce for a documented reason; `reported` is shown, not asserted.")]
pub struct ReproduceArgs {
    /// Directory to write the report into (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Exit with an error when any check fails (listing the failures).
    #[arg(long)]
    check: bool,
    /// Print the checks (and the missing experiments) as JSON on stdout instead of the summary.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, serde::Serialize)]
struct JsonReport<'a> {
    out_dir: String,
    elapsed_s: f64,
    failures: usize,
    checks: Vec<&'a Check>,
    figures: Vec<&'a Figure>,
    missing: Vec<&'a Missing>,
}

/// Runs `ultrapose reproduce`.
pub fn run(args: ReproduceArgs) -> Result<()> {
    let start = Instant::now();
    let bar = Progress::bar(
        SECTIONS as u64,
        "{bar:30} {pos}/{len} parts of the thesis done ({elapsed}); last: {wide_msg}",
    );
    let report = build_with_progress(&|title| {
        if let Some(b) = &bar {
            b.message(title.to_string());
            b.inc();
        }
    });
    if let Some(b) = &bar {
        b.finish();
    }
    let report = report.context("building the reproduction report")?;
    // One set of one run: the report, its figures and checks.
    let out = OutputDir::create(&args.out, |name| {
        [".svg", ".json", ".html"].iter().any(|e| name.ends_with(e))
    })
    .context("the report directory")?;
    let mut written = 0usize;
    for figure in report.figures() {
        write_atomically(&out.path().join(&figure.file_name), figure.svg.as_bytes())?;
        written += 1;
    }
    let checks: Vec<&Check> = report.checks().collect();
    let json = JsonReport {
        out_dir: args.out.display().to_string(),
        elapsed_s: start.elapsed().as_secs_f64(),
        failures: report.failures().len(),
        checks,
        figures: report.figures().collect(),
        missing: report.missing().collect(),
    };
    let text = serde_json::to_string_pretty(&json).context("serializing the checks")?;
    write_atomically(&out.path().join("checks.json"), text.as_bytes())?;
    write_atomically(&out.path().join("index.html"), report.html.as_bytes())?;
    written += 2;
    out.finish()?;
    let elapsed = start.elapsed().as_secs_f64();

    if args.json {
        print_json(&JsonReport {
            elapsed_s: elapsed,
            ..json.clone()
        })?;
    } else {
        for c in &json.checks {
            outln!(
                "{:<9} {:<40} ours {:<14} thesis {:<28} tol {}",
                c.status.label(),
                c.id,
                with_unit(&fmt_sig(c.ours, 5), &c.unit),
                c.thesis,
                c.tolerance.describe(&c.unit),
            )?;
        }
        for m in &json.missing {
            outln!("missing   {} ({}): {}", m.experiment, m.source, m.reason)?;
        }
    }
    let count = |label: &str| {
        json.checks
            .iter()
            .filter(|c| c.status.label() == label)
            .count()
    };
    errln!(
        "{} checks: {} pass, {} FAIL, {} deviation, {} reported; {} not reproduced; \
         wrote {written} files to {} in {elapsed:.2} s; open {}",
        json.checks.len(),
        count("pass"),
        count("FAIL"),
        count("deviation"),
        count("reported"),
        json.missing.len(),
        args.out.display(),
        args.out.join("index.html").display(),
    );
    let failures = report.failures();
    if args.check && !failures.is_empty() {
        for c in &failures {
            errln!(
                "FAIL {}: ours {} vs thesis {} (tolerance {}; {})",
                c.id,
                with_unit(&fmt_sig(c.ours, 5), &c.unit),
                c.thesis,
                c.tolerance.describe(&c.unit),
                c.tolerance_reason
            );
        }
        bail!("{} of {} checks failed", failures.len(), json.checks.len());
    }
    Ok(())
}

fn with_unit(v: &str, unit: &str) -> String {
    if unit.is_empty() {
        v.to_string()
    } else {
        format!("{v} {unit}")
    }
}
