//! `ultrapose simulate`: run a closed-loop scenario (a TOML file or a shipped preset).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use ultrapose_kinematics::Puma600;
use ultrapose_sim::open_loop::{
    open_loop_preset, open_loop_preset_names, run_open_loop, run_open_loop_recorded,
};
use ultrapose_sim::{
    ControllerSetup, RunOutput, Scenario, Scheme, SensorRecording, Simulation, Structure, Summary,
    preset, preset_list,
};

use ultrapose_turbulence::realize::RealizationCovariance;

use crate::commands::locate::write_atomically;
use crate::commands::record::{RECORDING_FILES, RecordContext, track_command, write_recording};
use crate::output::print_json;
use crate::output_file::{OutputDir, check_not_an_input, read_text_file};
use ultrapose_input::MAX_FILE_BYTES;

/// The headline experiment `ultrapose simulate` runs without arguments (the README's main
/// job): the complete system on TC1-KP1-NC1, regular and compensated (thesis Sec. 8.4).
const HEADLINE: [&str; 2] = ["tc1-kp1-nc1", "tc1-kp1-nc1-compensated"];

/// Where the headline experiment writes its reports.
const HEADLINE_OUT: &str = "ultrapose-out";

/// Arguments of `ultrapose simulate`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    ultrapose simulate --list\n  \
    ultrapose simulate --preset tc1-kp1\n  \
    ultrapose simulate --preset ts1-compensated --out out/ts1c --json\n  \
    ultrapose simulate --preset tc1-kp1-nc1 --seed 7 --json        (loop closed through sensor and EKF)\n  \
    ultrapose simulate --preset ekf-tc1-kp1-nc1 --compensated       (EKF outside the loop, Table 8.4)\n  \
    ultrapose simulate --preset ekf-tc2-kp1-nc1 --compensated --realization-covariance appendix-a\n  \
    ultrapose simulate my_scenario.toml --out out/mine\n  \
    ultrapose simulate --preset ekf-tc1-kp1-nc1 --record rec      (readings for `ultrapose track`)\n\n\
    Scenario files are documented in the sim crate (`cargo doc -p ultrapose-sim`, module scenario);\n\
    the presets under scenarios/ are complete examples.")]
pub struct SimulateArgs {
    /// Scenario TOML file. Without one (and without --preset) runs the headline experiment:
    /// TC1-KP1-NC1 closed loop, regular and compensated, reports in ./ultrapose-out/.
    #[arg(conflicts_with_all = ["preset", "list"])]
    scenario: Option<PathBuf>,
    /// Run a shipped preset (see --list).
    #[arg(long)]
    preset: Option<String>,
    /// List the presets, one line each.
    #[arg(long)]
    list: bool,
    /// Write the run report (index.html with SVG plots), the time series (timeseries.csv) and
    /// the summary (summary.json) into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Seed of the noise realizations (default: the scenario's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Compensate the measurement noise with the reference sender (Sec. 7.2.4); for
    /// scenarios with an ultrasound sensor and the open-loop `ekf-...` presets.
    #[arg(long)]
    compensated: bool,
    /// How the noise realization evaluates the channel covariance P_vv (Sec. 8.1.3):
    /// `exact` (6.10) by quadrature, or `appendix-a`, App. A's closed form for channels
    /// sharing a microphone (others uncorrelated), a reading under which the thesis's
    /// compensated Table 8.4 values lie inside our seed spread (default: the scenario's
    /// `sensor.realization_covariance`, else exact).
    #[arg(long, value_enum)]
    realization_covariance: Option<CovarianceArg>,
    /// Write the run's ultrasound readings as the input files of `ultrapose track`
    /// (measurements.csv, mics.toml, ref.toml, joints.csv) with the truth (truth.csv) and the
    /// track command (README.md) into this directory; for scenarios with an ultrasound
    /// sensor and the `ekf-...` presets.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
}

/// `--realization-covariance` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum CovarianceArg {
    /// (6.10) by quadrature for every pair of channels.
    Exact,
    /// App. A's closed form for channels sharing a microphone, other pairs uncorrelated.
    AppendixA,
}

impl From<CovarianceArg> for RealizationCovariance {
    fn from(v: CovarianceArg) -> Self {
        match v {
            CovarianceArg::Exact => RealizationCovariance::Exact,
            CovarianceArg::AppendixA => RealizationCovariance::AppendixAPerMicrophone,
        }
    }
}

/// Runs `ultrapose simulate`.
pub fn run(args: SimulateArgs) -> Result<()> {
    if args.list {
        for (name, description) in preset_list() {
            outln!("{name:<32} {description}")?;
        }
        for name in open_loop_preset_names() {
            outln!(
                "{name:<32} EKF outside the loop (Sec. 8.3.1, Table 8.4); --compensated, --seed N, --realization-covariance"
            )?;
        }
        return Ok(());
    }
    if let Some(name) = args.preset.as_deref().filter(|n| n.starts_with("ekf-")) {
        return run_open_loop_preset(name, &args);
    }
    let mut scenario = match (&args.scenario, &args.preset) {
        (Some(path), _) => {
            check_outputs_spare_the_scenario(&args, path)?;
            load_scenario(path)?
        }
        (None, Some(name)) => preset(name)?,
        (None, None) => return headline(&args),
    };
    if args.compensated {
        match scenario.sensor.as_mut() {
            Some(sensor) => sensor.compensated = true,
            None => bail!(
                "--compensated needs a scenario with an ultrasound sensor ([sensor] kind = \"ultrasound\"), e.g. --preset tc1-kp1-nc1"
            ),
        }
    }
    if let Some(c) = args.realization_covariance {
        match scenario.sensor.as_mut() {
            Some(sensor) => sensor.realization_covariance = c.into(),
            None => bail!(
                "--realization-covariance needs a scenario with an ultrasound sensor ([sensor] kind = \"ultrasound\"), e.g. --preset tc1-kp1-nc1"
            ),
        }
    }
    let seed = args.seed.unwrap_or(scenario.seed);
    let simulation = Simulation::new(scenario)?;
    let output = match &args.record {
        None => simulation.run_seeded(seed)?,
        Some(dir) => {
            let (output, recording) = simulation.run_seeded_recorded(seed)?;
            let Some(recording) = recording else {
                bail!(
                    "--record needs a scenario with an ultrasound sensor ([sensor] kind = \"ultrasound\"), e.g. --preset tc1-kp1-nc1"
                );
            };
            let sc = simulation.scenario();
            let ctx = RecordContext {
                name: &sc.name,
                seed,
                qa_m2_per_s3: simulation.qa_m2_per_s3().unwrap_or(0.0),
                compensated: sc.sensor.as_ref().is_some_and(|s| s.compensated),
                nominal_puma: sc.nominal == Puma600::nominal(),
            };
            write_and_announce_recording(dir, &recording, &ctx, args.json)?;
            output
        }
    };
    if let Some(dir) = &args.out {
        write_outputs(dir, simulation.scenario(), &output)?;
    }
    if args.json {
        print_json(&output.summary)
    } else {
        print_summary(&output.summary, simulation.scenario())?;
        if let Some(dir) = &args.out {
            outln!("wrote the run report {}", dir.join("index.html").display())?;
        }
        Ok(())
    }
}

/// `ultrapose simulate` without arguments: TC1-KP1-NC1 closed through the sensor and EKF,
/// regular and compensated, a Table 8.4-style summary, reports under `./ultrapose-out/`.
fn headline(args: &SimulateArgs) -> Result<()> {
    if args.record.is_some() {
        bail!(
            "--record needs one run: give a scenario or a preset, e.g. --preset tc1-kp1-nc1 --record DIR"
        );
    }
    if args.compensated {
        bail!(
            "without a scenario `simulate` runs both the regular and the compensated case; drop --compensated"
        );
    }
    let out_root = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(HEADLINE_OUT));
    let mut summaries = Vec::new();
    for name in HEADLINE {
        let mut scenario = preset(name)?;
        if let (Some(c), Some(sensor)) = (args.realization_covariance, scenario.sensor.as_mut()) {
            sensor.realization_covariance = c.into();
        }
        let seed = args.seed.unwrap_or(scenario.seed);
        let simulation = Simulation::new(scenario)?;
        let output = simulation.run_seeded(seed)?;
        write_outputs(&out_root.join(name), simulation.scenario(), &output)?;
        summaries.push(output.summary);
    }
    let mut page = String::from(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>ultrapose: TC1-KP1-NC1</title>\
         <style>body{font-family:sans-serif;max-width:900px;margin:2em auto}table{border-collapse:collapse}\
         td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}td:first-child{text-align:left}</style></head><body>\
         <h1>The complete system: TC1-KP1-NC1 (thesis Sec. 8.4)</h1>\
         <p>The taskspace loop closed through the simulated ultrasound sensor, the reference filter and the EKF.</p>\
         <table><tr><th>case (mm)</th><th colspan=3>tracking error max</th><th colspan=3>tracking error STD</th>\
         <th colspan=3>estimation error max</th><th colspan=3>estimation error STD</th></tr>",
    );
    if args.json {
        print_json(&summaries)?;
    } else {
        outln!(
            "The complete system, TC1-KP1-NC1 (thesis Sec. 8.4; compare Table 8.4), after the 1 s acceleration phase:"
        )?;
        outln!(
            "  {:<24} {:>26} {:>26} {:>26} {:>26}",
            "(mm, x y z)",
            "tracking error max",
            "tracking error STD",
            "estimation error max",
            "estimation error STD"
        )?;
    }
    for (name, s) in HEADLINE.iter().zip(&summaries) {
        let (t, e) = (
            &s.tracking_error_after_settle_mm,
            &s.estimation_error_after_settle_mm,
        );
        let cells = |v: [f64; 3]| format!("{:>8.3} {:>8.3} {:>8.3}", v[0], v[1], v[2]);
        if !args.json {
            let label = if name.ends_with("compensated") {
                "compensated"
            } else {
                "regular"
            };
            outln!(
                "  {label:<24} {:>26} {:>26} {:>26} {:>26}",
                cells(t.max),
                cells(t.std),
                cells(e.max),
                cells(e.std)
            )?;
        }
        page.push_str(&format!(
            "<tr><td><a href=\"{name}/index.html\">{name}</a></td>"
        ));
        for v in [t.max, t.std, e.max, e.std] {
            for x in v {
                page.push_str(&format!("<td>{x:.3}</td>"));
            }
        }
        page.push_str("</tr>");
    }
    page.push_str("</table><p>Thesis Table 8.4 (EKF outside the loop): STD 0.10 0.12 0.13 regular, 0.034 0.038 0.052 compensated; \
                   Ch. 9: max about 0.4 mm uncompensated, about 0.15 mm near a reference sender.</p></body></html>\n");
    write_atomically(&out_root.join("index.html"), page.as_bytes())?;
    if !args.json {
        outln!(
            "  thesis Table 8.4 STD: regular 0.10 0.12 0.13, compensated 0.034 0.038 0.052 (one realization each)"
        )?;
        outln!("wrote {}", out_root.join("index.html").display())?;
    }
    Ok(())
}

/// Runs an open-loop `ekf-...` preset of `ultrapose_sim::open_loop` (EKF outside the loop).
fn run_open_loop_preset(name: &str, args: &SimulateArgs) -> Result<()> {
    if args.out.is_some() {
        bail!("--out is not available for the open-loop ekf-... presets; use --json");
    }
    let mut config = open_loop_preset(name)?;
    config.compensated = args.compensated;
    if let Some(c) = args.realization_covariance {
        config.realization_covariance = c.into();
    }
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    let summary = match &args.record {
        None => run_open_loop(&config)?,
        Some(dir) => {
            let (summary, recording) = run_open_loop_recorded(&config)?;
            let ctx = RecordContext {
                name: &config.name,
                seed: config.seed,
                qa_m2_per_s3: summary.qa_m2_per_s3,
                compensated: config.compensated,
                nominal_puma: true,
            };
            write_and_announce_recording(dir, &recording, &ctx, args.json)?;
            summary
        }
    };
    if args.json {
        return print_json(&summary);
    }
    outln!(
        "{} ({}, seed {}, {:.0} s simulated, q_a = {:.3e} m^2/s^3, noise realization {})",
        summary.scenario,
        if summary.compensated {
            "compensated"
        } else {
            "regular"
        },
        summary.seed,
        summary.duration_s,
        summary.qa_m2_per_s3,
        summary.noise_realization
    )?;
    let row = |label: &str, v: [f64; 3]| {
        outln!("  {label:<34} {:>10.4} {:>10.4} {:>10.4}", v[0], v[1], v[2])
    };
    outln!("  {:<34} {:>10} {:>10} {:>10}", "(mm)", "x", "y", "z")?;
    row("estimation error max", summary.estimation_error_mm.max)?;
    row("estimation error std", summary.estimation_error_mm.std)?;
    row(
        "kinematic error T - T_hat rms",
        summary.kinematic_error_mm.rms,
    )?;
    outln!(
        "  gated readings: {}, missing: {}, estimator errors: {}",
        summary.rejected,
        summary.missing,
        summary.estimator_errors
    )?;
    Ok(())
}

/// Writes a recording (`--record DIR`) and, unless the output is JSON, says how to track it.
fn write_and_announce_recording(
    dir: &Path,
    recording: &SensorRecording,
    ctx: &RecordContext<'_>,
    json: bool,
) -> Result<()> {
    write_recording(dir, recording, ctx)?;
    if !json {
        outln!(
            "wrote the readings to {}; track them with\n  {}",
            dir.display(),
            track_command(dir, recording, ctx)
        )?;
    }
    Ok(())
}

/// Refuses `--out DIR` or `--record DIR` when a file they write is the scenario file itself.
fn check_outputs_spare_the_scenario(args: &SimulateArgs, scenario: &Path) -> Result<()> {
    let inputs = [("SCENARIO", scenario)];
    let sets: [(&str, &Option<PathBuf>, &[&str]); 2] = [
        (
            "--out",
            &args.out,
            &["index.html", "timeseries.csv", "summary.json"],
        ),
        ("--record", &args.record, RECORDING_FILES),
    ];
    for (flag, dir, names) in sets {
        if let Some(dir) = dir {
            for name in names {
                check_not_an_input(flag, &dir.join(name), &inputs)?;
            }
        }
    }
    Ok(())
}

/// Reads and validates a scenario file; files it names are relative to its directory.
pub fn load_scenario(path: &Path) -> Result<Scenario> {
    let text = read_text_file(path, MAX_FILE_BYTES).context("reading the scenario")?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    // Files a scenario refers to are relative to the scenario's directory.
    let load =
        |name: &str| read_text_file(&base.join(name), MAX_FILE_BYTES).map_err(|e| format!("{e:#}"));
    Ok(Scenario::from_toml_str(
        &text,
        &path.display().to_string(),
        &load,
    )?)
}

fn print_summary(s: &Summary, scenario: &Scenario) -> Result<()> {
    outln!(
        "scenario: {} ({:.1} s simulated, {} controller samples)",
        s.scenario,
        s.duration_s,
        s.controller_samples
    )?;
    if !scenario.description.is_empty() {
        outln!("  {}", scenario.description)?;
    }
    if let Some(r) = s.noise_realization {
        outln!("  noise realization: {r} (channel covariance, Sec. 8.1.3)")?;
    }
    let row = |label: &str, v: [f64; 3]| {
        outln!("  {label:<34} {:>10.4} {:>10.4} {:>10.4}", v[0], v[1], v[2])
    };
    outln!("  {:<34} {:>10} {:>10} {:>10}", "(mm)", "x", "y", "z")?;
    row("tracking error max", s.tracking_error_mm.max)?;
    row("tracking error std", s.tracking_error_mm.std)?;
    row("tracking error rms", s.tracking_error_mm.rms)?;
    row(
        &format!("tracking error max after {:.2} s", s.settle_time_s),
        s.tracking_error_after_settle_mm.max,
    )?;
    row(
        &format!("tracking error std after {:.2} s", s.settle_time_s),
        s.tracking_error_after_settle_mm.std,
    )?;
    row("kinematic error T - T_hat rms", s.kinematic_error_mm.rms)?;
    row("kinematic error T - T_hat max", s.kinematic_error_mm.max)?;
    if scenario.sensor.is_some() {
        row(
            "estimation error std after settle",
            s.estimation_error_after_settle_mm.std,
        )?;
        row(
            "estimation error max after settle",
            s.estimation_error_after_settle_mm.max,
        )?;
    }
    for f in &s.faults {
        outln!("  fault: {}", f.description)?;
        match fault_window_errors(&f.during) {
            Some(e) => outln!("    during: {e}")?,
            None => outln!("    during: no samples during the fault (it starts after the run)")?,
        }
        match fault_window_errors(&f.after) {
            Some(e) => outln!("    the {:.0} s after: {e}", f.after.to_s - f.after.from_s)?,
            None => {
                outln!("    after: no samples after the fault (the run ends with it or before)")?
            }
        }
    }
    if let Some(c) = s.fault_counts
        && !s.faults.is_empty()
    {
        outln!(
            "  readings affected: {} dropped, {} blocked, {} echoes, {} slipped, {} moved back \
             by the slip recovery, {} withheld from the filter (channel excluded), {} reference \
             readings lost",
            c.dropped,
            c.blocked,
            c.multipath,
            c.slipped,
            c.slips_recovered,
            c.withheld,
            c.reference_lost
        )?;
    }
    for w in &s.warnings {
        outln!("  warning: {w}")?;
    }
    Ok(())
}

/// The errors of a fault window, `None` when it has no samples (outside the run).
fn fault_window_errors(w: &ultrapose_sim::faults::ErrorWindow) -> Option<String> {
    let (Some(tr), Some(tm)) = (w.tracking_rms_mm, w.tracking_max_mm) else {
        return None;
    };
    let est = match (w.estimation_rms_mm, w.estimation_max_mm) {
        (Some(er), Some(em)) => format!("rms {er:.4} max {em:.4} mm"),
        _ => "no controller sample".to_string(),
    };
    Some(format!(
        "|e| rms {tr:.4} max {tm:.4} mm, |y_hat - y_c| {est}"
    ))
}

/// The three outer-regulator columns of `timeseries.csv` with their unit, as the engine
/// records `TimeSeries::outer_output`: the Cartesian regulator output of the
/// position-linearized scheme (m), the joint acceleration command of the single loop
/// (rad/s^2), otherwise the joint set point `q_ref` of the double loop (rad).
fn outer_columns(controller: &ControllerSetup) -> &'static str {
    match (controller.scheme, controller.structure) {
        (Scheme::PositionLinearized, _) => "outer_x_m,outer_y_m,outer_z_m",
        (_, Structure::SingleLoop) => "outer1_rad_s2,outer2_rad_s2,outer3_rad_s2",
        _ => "outer1_rad,outer2_rad,outer3_rad",
    }
}

/// The header of `timeseries.csv`: every column carries its unit.
fn timeseries_header(controller: &ControllerSetup) -> String {
    format!(
        "t_s,y_d_x_m,y_d_y_m,y_d_z_m,y_c_x_m,y_c_y_m,y_c_z_m,y_fb_x_m,y_fb_y_m,y_fb_z_m,\
         q1_rad,q2_rad,q3_rad,{},accel1_rad_s2,accel2_rad_s2,accel3_rad_s2,\
         e_x_mm,e_y_mm,e_z_mm\n",
        outer_columns(controller)
    )
}

fn write_outputs(dir: &Path, scenario: &Scenario, output: &RunOutput) -> Result<()> {
    // One set of one run (a report, its figures, series and summary).
    let out = OutputDir::create(dir, run_output_file).context("the output directory")?;
    let s = &output.series;
    let mut csv = String::with_capacity(s.time_s.len() * 200);
    csv.push_str(&timeseries_header(&scenario.controller));
    for i in 0..s.time_s.len() {
        let (d, a) = (s.desired_m[i], s.actual_m[i]);
        let _ = write!(csv, "{}", s.time_s[i]);
        for v in d
            .iter()
            .chain(&a)
            .chain(&s.measured_m[i])
            .chain(&s.joints_rad[i])
            .chain(&s.outer_output[i])
            .chain(&s.acceleration_rad_s2[i])
        {
            let _ = write!(csv, ",{v}");
        }
        for k in 0..3 {
            let _ = write!(csv, ",{}", (d[k] - a[k]) * 1e3);
        }
        csv.push('\n');
    }
    write_atomically(&out.path().join("timeseries.csv"), csv.as_bytes())?;
    let summary =
        serde_json::to_string_pretty(&output.summary).context("serializing the summary")?;
    write_atomically(&out.path().join("summary.json"), summary.as_bytes())?;
    let report = ultrapose_report::run::run_report(scenario, &output.summary, &output.series)?;
    for f in &report.figures {
        write_atomically(&out.path().join(&f.file_name), f.svg.as_bytes())?;
    }
    write_atomically(&out.path().join("index.html"), report.html.as_bytes())?;
    out.finish()
}

/// A file `simulate --out` writes (the figures' names vary with the scenario).
fn run_output_file(name: &str) -> bool {
    [".svg", ".csv", ".json", ".html"]
        .iter()
        .any(|e| name.ends_with(e))
}
