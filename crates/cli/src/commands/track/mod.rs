//! `ultrapose track`: the reference filter (7.7) and the EKF (7.8)-(7.10) on real
//! measurements, offline on a file or streaming from standard input, one JSON line per
//! sample of the moving sender.
//!
//! Formats: `docs/formats-measurements.md` (inputs, output lines, `REF.toml`, the joints
//! file), `docs/formats-acoustics.md` (`MICS.toml`). The work is done by
//! `ultrapose_installation::tracking` (a tracking run: counts to TOF, reference readings,
//! joints, channel faults, flags, warnings, summary); this module wires it to files and the
//! terminal.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::Point3;
use ultrapose_ingest::live::{
    LiveEvent, MARVELMIND_DEFAULT_BAUD, Reconnect, check_baud_rate, is_live, open_input,
};
use ultrapose_ingest::setup::References;
use ultrapose_ingest::{DistanceConversion, Format, PrototypeReader};
use ultrapose_installation::tracking::{Joints, Measurements, TrackingOptions, TrackingRun};
use ultrapose_installation::{Installation, RoomNoise, TrackWarning};

use ultrapose_mcap::TrackLog;

use crate::files::{read_mics, read_robot_nominal};
use crate::flag_names::flagged;
use crate::mcap_output::Outputs;
use crate::output::parse_vector;
use crate::output_file::{LineSink, check_not_an_input};

mod args;

pub use args::TrackArgs;

/// Reads and validates `REF.toml` (`ultrapose_ingest::setup::parse_references`: every error
/// names the file, the line and column of the offending value, the field and the accepted
/// range).
pub(crate) fn read_references(path: &Path) -> Result<References> {
    Ok(ultrapose_installation::description::read_references(path)?)
}

fn format_of(args: &TrackArgs) -> Result<Format> {
    if let Some(f) = &args.format {
        return Format::from_name(f).with_context(|| format!("unknown --format {f}"));
    }
    if args.input == "-" {
        return Ok(Format::Csv);
    }
    Format::from_extension(Path::new(&args.input)).with_context(|| {
        format!(
            "{}: cannot tell the format from the extension; give --format prototype|csv|jsonl",
            args.input
        )
    })
}

/// The installation of the arguments (MICS.toml, REF.toml, NOISE.toml) and the tracking
/// options, checked in the order the user reads them.
fn installation_and_options(args: &TrackArgs) -> Result<(Installation, TrackingOptions)> {
    let mut installation = Installation::new(read_mics(&args.mics)?);
    installation.mics_file = args.mics.display().to_string();
    if let Some(p) = &args.reference {
        installation = installation.with_references(read_references(p)?);
        installation.references_file = p.display().to_string();
    }
    let mut options = TrackingOptions {
        sender: args.sender.clone(),
        sample_period_s: args.sample_period_s,
        qa_m2_per_s3: args.qa_m2_per_s3,
        gate_sigma: args.gate_sigma,
        initial_guess_m: None,
        compensate: args.compensate,
        skip_invalid: args.skip_invalid,
        ignore_temperature: args.ignore_temperature,
        live: args.input == "-" || is_live(&args.input, args.reconnect),
    };
    installation.check_options(&options)?;
    if let Some(t) = &args.initial_guess {
        let v = parse_vector(t, 3, "--initial-guess-m")?;
        options.initial_guess_m = Some(Point3::new(v[0], v[1], v[2]));
    }
    if let Some(p) = &args.noise_model {
        installation = installation.with_noise_model(RoomNoise::read(p)?);
        installation.noise_file = p.display().to_string();
    }
    Ok((installation, options))
}

/// Runs the subcommand.
pub fn run(args: TrackArgs) -> Result<()> {
    check_outputs_spare_the_inputs(&args)?;
    let (installation, options) = installation_and_options(&args)?;
    let tracker_config = installation.tracker_config(&options, args.joints.is_some())?;
    let format = format_of(&args)?;
    if args.reference_input.is_some() && format != Format::Prototype {
        bail!("--reference-input is for prototype files; csv and jsonl name the sender per record");
    }
    let streaming = options.live;
    let mut reconnect = Reconnect::after_loss(args.reconnect, args.reconnect_give_up_s)?;
    reconnect.baud_rate = match args.baud {
        Some(b) => Some(check_baud_rate(b).context("--baud")?),
        None => (format == Format::Marvelmind).then_some(MARVELMIND_DEFAULT_BAUD),
    };
    let (input, name): (Box<dyn BufRead>, String) = if args.input == "-" {
        (Box::new(BufReader::new(std::io::stdin())), "<stdin>".into())
    } else {
        let path = args.input.clone();
        let warn = move |e: &LiveEvent| errln!("warning: {path}: {e}");
        let input = open_input(Path::new(&args.input), format, reconnect, warn);
        let input = input.with_context(|| format!("reading {}", args.input))?;
        (input, args.input.clone())
    };
    let speed =
        DistanceConversion::from_setting(args.assumed_speed_m_s, args.assumed_temperature_c)?;
    let measurements = match speed {
        Some(s) if format == Format::Marvelmind => {
            Measurements::marvelmind(input, &name, &options, s, &installation.microphones.names)?
        }
        None if format == Format::Marvelmind => bail!(
            "--format marvelmind needs the sound speed the device assumed: --assumed-speed-m-s or --assumed-temperature-c (the temperature set on the device)"
        ),
        Some(_) => bail!(
            "--assumed-speed-m-s and --assumed-temperature-c are for --format marvelmind; a measurement file of distances names its speed in its header (docs/formats-measurements.md)"
        ),
        None => Measurements::from_reader(input, &name, format, &options)?,
    };
    let reference_recording = match &args.reference_input {
        None => None,
        Some(p) => {
            let r = installation
                .references
                .as_ref()
                .context("--reference-input needs --reference (its position)")?;
            let f = File::open(p).with_context(|| format!("reading {}", p.display()))?;
            let reader = PrototypeReader::new(
                BufReader::new(f),
                p.display().to_string(),
                r.names[0].clone(),
                0.0,
                args.sample_period_s,
                options.reader_options(),
            )
            .map_err(|e| anyhow!("{e}"))?;
            Some(Measurements::from_source(
                Box::new(reader),
                Format::Prototype,
            ))
        }
    };
    let joints = match args.joints.as_deref() {
        Some(p) => Some(Joints::open_with_robot(
            p,
            read_robot_nominal(&args.robot)?,
        )?),
        None => None,
    };
    let mut run = TrackingRun::from_config(
        &installation,
        options,
        tracker_config,
        measurements,
        reference_recording,
        joints,
    )?;
    let mut sink = LineSink::open(args.out.as_deref(), streaming)?;
    let outputs = Outputs::open(
        args.mcap.as_deref(),
        args.serve.as_deref(),
        "ultrapose track",
    )?;
    let mut log = outputs
        .any()
        .then(|| TrackLog::of_run(outputs, &installation, &run));
    let mut skip_warnings = crate::output::SkipWarnings::new(crate::output::SKIP_REPORT_INTERVAL);
    let mut joints_warnings = crate::output::RepeatedWarnings::capped(
        "samples far from the nominal position of --joints",
    );
    let mut line = Vec::with_capacity(512);
    let result = (|| -> Result<()> {
        loop {
            let next = run.next_sample();
            let mut logged = None;
            let written = match next {
                Some(Ok(sample)) => {
                    line.clear();
                    serde_json::to_writer(&mut line, sample)?;
                    if let Some(l) = &mut log {
                        l.sample(sample)?;
                        logged = Some((sample.time_s, sample.temperature_c));
                    }
                    true
                }
                Some(Err(e)) => {
                    report(&mut run, &mut skip_warnings, &mut joints_warnings, &mut log);
                    return Err(e.into());
                }
                None => false,
            };
            if let (Some(l), Some((t, temperature))) = (&mut log, logged)
                && run.tracker().n_references() > 0
            {
                l.atmosphere(t, &run.tracker().atmosphere(), temperature)?;
            }
            report(&mut run, &mut skip_warnings, &mut joints_warnings, &mut log);
            if !written {
                return Ok(());
            }
            sink.write_line(&line)?;
        }
    })();
    // The samples far from the joints' nominal position: the library warns about the first
    // few, the summary counts them all.
    let far = run.summary().joints_inconsistent.unwrap_or(0);
    if far > joints_warnings.count() {
        for _ in joints_warnings.count()..far {
            joints_warnings.show();
        }
        joints_warnings.print_finish(run.source_name());
    }
    match result {
        Ok(()) if run.summary().samples == 0 => {
            // Nothing tracked: a failure, with the reason, and no empty output file left.
            sink.abandon();
            print_summary(run.summary(), args.json)?;
            let why = run
                .summary()
                .warnings
                .iter()
                .find_map(|w| match w {
                    TrackWarning::NothingTracked { .. } => Some(w.to_string()),
                    _ => None,
                })
                .unwrap_or_else(|| "no sample was tracked: no record of the moving sender".into());
            bail!("{why}")
        }
        Ok(()) => {
            sink.finish()?;
            if let Some(l) = log {
                l.finish(run.summary())?.finish()?;
            }
            print_summary(run.summary(), args.json)?;
            if let Some(p) = args.out.as_deref().filter(|p| *p != "-") {
                crate::output_file::report_written(Path::new(p));
            }
            Ok(())
        }
        Err(e) => {
            sink.abandon();
            Err(e)
        }
    }
}

/// Refuses `--out` when it is one of the inputs, and `--mcap` when it is an input or `--out`.
fn check_outputs_spare_the_inputs(args: &TrackArgs) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![("--mics", args.mics.as_path())];
    if args.input != "-" {
        inputs.push(("--input", Path::new(&args.input)));
    }
    for (flag, p) in [
        ("--reference", &args.reference),
        ("--reference-input", &args.reference_input),
        ("--joints", &args.joints),
        ("--noise-model", &args.noise_model),
    ] {
        if let Some(p) = p {
            inputs.push((flag, p.as_path()));
        }
    }
    if let Some(out) = args.out.as_deref().filter(|o| *o != "-") {
        check_not_an_input("--out", Path::new(out), &inputs)?;
        inputs.push(("--out", Path::new(out)));
    }
    match &args.mcap {
        Some(mcap) => check_not_an_input("--mcap", mcap, &inputs),
        None => Ok(()),
    }
}

/// Prints the warnings of the run so far: records skipped as invalid (the first at once,
/// then a count at most every few seconds), then the run's own.
fn report(
    run: &mut TrackingRun<'_>,
    skip_warnings: &mut crate::output::SkipWarnings,
    joints_warnings: &mut crate::output::RepeatedWarnings,
    log: &mut Option<TrackLog<Outputs>>,
) {
    skip_warnings.update(run.source_name(), run.skipped_so_far());
    for w in run.take_warnings() {
        if let Some(l) = log {
            // The log is best effort here: an error writing it shows at its end.
            let _ = l.warning(&w);
        }
        if matches!(w, TrackWarning::JointsInconsistent { .. }) {
            joints_warnings.warn(format_args!("{}", flagged(&w)));
        } else {
            errln!("warning: {}", flagged(&w));
        }
    }
}

/// The summary on standard error: one JSON line `{"summary": {...}}` for programs (with
/// `--json`, or when standard error is not a terminal), else a line of text for a person.
fn print_summary(summary: &ultrapose_installation::TrackSummary, json: bool) -> Result<()> {
    use std::io::IsTerminal;
    if json || !std::io::stderr().is_terminal() {
        // Its warnings are the library's texts: spelled with the flags, as printed above.
        errln!(
            "{}",
            flagged(&serde_json::json!({ "summary": serde_json::to_value(summary)? }))
        );
    } else {
        errln!("summary: {summary} (--json for all the counts)");
    }
    Ok(())
}
