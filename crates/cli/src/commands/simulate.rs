//! `ultrapose simulate`: run a closed-loop scenario (a TOML file or a shipped preset).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use ultrapose_sim::{
    IdealMeasurement, RunOutput, Scenario, Simulation, Summary, preset, preset_list,
};

use crate::commands::locate::write_atomically;
use crate::output::print_json;

/// The preset `ultrapose simulate` runs without arguments: the README's main job.
const DEFAULT_PRESET: &str = "tc1-kp1";

/// Arguments of `ultrapose simulate`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    ultrapose simulate --list\n  \
    ultrapose simulate --preset tc1-kp1\n  \
    ultrapose simulate --preset ts1-compensated --out out/ts1c --json\n  \
    ultrapose simulate my_scenario.toml --out out/mine\n\n\
    Scenario files are documented in the sim crate (`cargo doc -p ultrapose-sim`, module scenario);\n\
    the presets under scenarios/ are complete examples.")]
pub struct SimulateArgs {
    /// Scenario TOML file (default: the preset tc1-kp1).
    #[arg(conflicts_with_all = ["preset", "list"])]
    scenario: Option<PathBuf>,
    /// Run a shipped preset (see --list).
    #[arg(long)]
    preset: Option<String>,
    /// List the presets, one line each.
    #[arg(long)]
    list: bool,
    /// Write the time series (timeseries.csv) and the summary (summary.json) into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `ultrapose simulate`.
pub fn run(args: SimulateArgs) -> Result<()> {
    if args.list {
        for (name, description) in preset_list() {
            println!("{name:<24} {description}");
        }
        return Ok(());
    }
    let scenario = match (&args.scenario, &args.preset) {
        (Some(path), _) => load_scenario(path)?,
        (None, Some(name)) => preset(name)?,
        (None, None) => {
            eprintln!(
                "no scenario given: running the preset {DEFAULT_PRESET} (see `ultrapose simulate --list`)"
            );
            preset(DEFAULT_PRESET)?
        }
    };
    let simulation = Simulation::new(scenario)?;
    let output = simulation.run(&mut IdealMeasurement)?;
    if let Some(dir) = &args.out {
        write_outputs(dir, &output)?;
    }
    if args.json {
        print_json(&output.summary)
    } else {
        print_summary(&output.summary, simulation.scenario());
        if let Some(dir) = &args.out {
            println!(
                "wrote {} and {}",
                dir.join("timeseries.csv").display(),
                dir.join("summary.json").display()
            );
        }
        Ok(())
    }
}

/// Reads and validates a scenario file; files it names are relative to its directory.
pub fn load_scenario(path: &Path) -> Result<Scenario> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading scenario {}", path.display()))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    // Files a scenario refers to are relative to the scenario's directory.
    let load = |name: &str| std::fs::read_to_string(base.join(name)).map_err(|e| e.to_string());
    Ok(Scenario::from_toml_str(
        &text,
        &path.display().to_string(),
        &load,
    )?)
}

fn print_summary(s: &Summary, scenario: &Scenario) {
    println!(
        "scenario: {} ({:.1} s simulated, {} controller samples)",
        s.scenario, s.duration_s, s.controller_samples
    );
    if !scenario.description.is_empty() {
        println!("  {}", scenario.description);
    }
    let row = |label: &str, v: [f64; 3]| {
        println!("  {label:<34} {:>10.4} {:>10.4} {:>10.4}", v[0], v[1], v[2])
    };
    println!("  {:<34} {:>10} {:>10} {:>10}", "(mm)", "x", "y", "z");
    row("tracking error max", s.tracking_error_mm.max);
    row("tracking error std", s.tracking_error_mm.std);
    row("tracking error rms", s.tracking_error_mm.rms);
    row(
        &format!("tracking error max after {:.2} s", s.settle_time_s),
        s.tracking_error_after_settle_mm.max,
    );
    row(
        &format!("tracking error std after {:.2} s", s.settle_time_s),
        s.tracking_error_after_settle_mm.std,
    );
    row("kinematic error T - T_hat rms", s.kinematic_error_mm.rms);
    row("kinematic error T - T_hat max", s.kinematic_error_mm.max);
    for w in &s.warnings {
        println!("  warning: {w}");
    }
}

fn write_outputs(dir: &Path, output: &RunOutput) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output directory {}", dir.display()))?;
    let s = &output.series;
    let mut csv = String::with_capacity(s.time_s.len() * 200);
    csv.push_str(
        "t_s,y_d_x_m,y_d_y_m,y_d_z_m,y_c_x_m,y_c_y_m,y_c_z_m,y_fb_x_m,y_fb_y_m,y_fb_z_m,\
         q1_rad,q2_rad,q3_rad,outer1,outer2,outer3,accel1_rad_s2,accel2_rad_s2,accel3_rad_s2,\
         e_x_mm,e_y_mm,e_z_mm\n",
    );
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
    write_atomically(&dir.join("timeseries.csv"), csv.as_bytes())?;
    let summary =
        serde_json::to_string_pretty(&output.summary).context("serializing the summary")?;
    write_atomically(&dir.join("summary.json"), summary.as_bytes())?;
    Ok(())
}
