//! `ultrapose montecarlo`: a scenario over many seeds, on all cores or sharded over machines,
//! and `ultrapose montecarlo merge` to combine shard files into the single-process result.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use ultrapose_sim::open_loop::{OpenLoopConfig, open_loop_preset, run_open_loop_with};
use ultrapose_sim::{
    MonteCarloResult, Scenario, Shard, Simulation, montecarlo::RESULT_FORMAT, preset, run_sweep,
};
use ultrapose_study::metrics::{
    CLOSED_LOOP_GROUPS, OPEN_LOOP_GROUPS, ThesisComparison, closed_loop_values, metric_names,
    open_loop_values, thesis_comparisons,
};

use crate::output::print_json;
use crate::output_file::{
    MAX_DATA_FILE_BYTES, check_not_an_input, read_text_file, write_atomically,
};
use crate::progress::Progress;
use crate::scenario_args::{CovarianceArg, load_scenario, unknown_preset};

/// Arguments of `ultrapose montecarlo`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
#[command(after_help = "Examples:\n  \
    ultrapose montecarlo --preset tc1-kp1-nc1 --runs 100\n  \
    ultrapose montecarlo my_scenario.toml --runs 1000 --threads 2 --json\n  \
    ultrapose montecarlo --preset tc1-kp1-nc1 --runs 1000 --shard 3/8 --out shard3.json\n  \
    ultrapose montecarlo merge shard*.json --json\n  \
    ultrapose montecarlo --preset ekf-tc1-kp1-nc1 --runs 300     (Table 8.4's seed spread)\n\n\
    The open-loop ekf-... presets (EKF outside the loop, Sec. 8.3.1) record the regular and the\n\
    compensated estimation error of each run on one noise realization, and compare the\n\
    thesis's Table 8.4 values with the spread of the runs.\n\n\
    Run r uses the seed run_seed(seed, r): results are identical for any --threads, and the\n\
    merge of all shards equals the single-process run bit for bit.")]
pub struct MonteCarloArgs {
    #[command(subcommand)]
    command: Option<MonteCarloCommand>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Debug, Subcommand)]
enum MonteCarloCommand {
    /// Combine shard result files (from --shard ... --out) into the result of the whole sweep.
    #[command(after_help = "Examples:\n  \
        ultrapose montecarlo merge shard1.json shard2.json shard3.json\n  \
        ultrapose montecarlo merge shard*.json --out all.json --json\n\n\
        The shards must come from the same scenario and run count; the merge equals the\n\
        single-process run bit for bit.")]
    Merge {
        /// Shard result files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Write the merged result file here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Args)]
struct RunArgs {
    /// Scenario TOML file.
    #[arg(conflicts_with = "preset")]
    scenario: Option<PathBuf>,
    /// A shipped preset (see `ultrapose simulate --list`), including the open-loop `ekf-...`
    /// presets.
    #[arg(long)]
    preset: Option<String>,
    /// Number of runs in the whole sweep (1..=1000000).
    #[arg(long, default_value_t = 100)]
    runs: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Base seed (default: the scenario's seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Run only slice I of N of the runs (1-based), e.g. 3/8; write it with --out and merge later.
    #[arg(long, value_parser = crate::flag_names::parse_shard)]
    shard: Option<Shard>,
    /// Write the result file (per-run metrics and the sweep's identity) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// How the noise realization evaluates the channel covariance (scenarios with an
    /// ultrasound sensor and the `ekf-...` presets; default: the scenario's, else exact).
    #[arg(long, value_enum)]
    realization_covariance: Option<CovarianceArg>,
}

/// The largest `--runs`: the per-run metrics of a sweep are held in memory (~0.3 kB a run)
/// and written to the result file.
const MAX_RUNS: u64 = 1_000_000;

/// Runs `ultrapose montecarlo ...`.
pub fn run(args: MonteCarloArgs) -> Result<()> {
    match args.command {
        Some(MonteCarloCommand::Merge { files, out, json }) => merge(&files, out.as_ref(), json),
        None => sweep(args.run),
    }
}

fn sweep(args: RunArgs) -> Result<()> {
    if !(1..=MAX_RUNS).contains(&args.runs) {
        bail!(
            "--runs {} is outside the accepted range 1..={MAX_RUNS}",
            args.runs
        );
    }
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    if let (Some(out), Some(scenario)) = (&args.out, &args.scenario) {
        check_not_an_input("--out", out, &[("SCENARIO", scenario)])?;
    }
    if let Some(name) = args.preset.as_deref().filter(|n| n.starts_with("ekf-")) {
        let mut config = open_loop_preset(name).map_err(|e| unknown_preset(name, e))?;
        if let Some(c) = args.realization_covariance {
            config.realization_covariance = c.into();
        }
        return sweep_open_loop(&args, config);
    }
    let mut scenario: Scenario = match (&args.scenario, &args.preset) {
        (Some(path), _) => load_scenario(path)?,
        (None, Some(name)) => preset(name).map_err(|e| unknown_preset(name, e))?,
        (None, None) => bail!("give a scenario file or --preset NAME"),
    };
    if let Some(c) = args.realization_covariance {
        match scenario.sensor.as_mut() {
            Some(sensor) => sensor.realization_covariance = c.into(),
            None => bail!(
                "--realization-covariance needs a scenario with an ultrasound sensor ([sensor] \
                 kind = \"ultrasound\") or an ekf-... preset"
            ),
        }
    }
    let base_seed = args.seed.unwrap_or(scenario.seed);
    let name = scenario.name.clone();
    let simulation = Simulation::new(scenario)?;
    sweep_runs(
        &args,
        name,
        base_seed,
        metric_names(&CLOSED_LOOP_GROUPS),
        |seed| {
            simulation
                .run_seeded(seed)
                .map(|out| closed_loop_values(&out))
        },
    )
}

/// The sweep of an open-loop `ekf-...` preset: each run realizes the noise once and runs the
/// regular and the compensated filter on it (as `ultrapose simulate` does for one seed).
fn sweep_open_loop(args: &RunArgs, config: OpenLoopConfig) -> Result<()> {
    let base_seed = args.seed.unwrap_or(config.seed);
    let name = match config.realization_covariance.name() {
        "exact" => config.name.clone(),
        other => format!("{} (realization {other})", config.name),
    };
    sweep_runs(
        args,
        name,
        base_seed,
        metric_names(&OPEN_LOOP_GROUPS),
        |seed| {
            let mut c = config.clone();
            c.seed = seed;
            let both = run_open_loop_with(&c, &[false, true], &[]).map_err(|e| {
                ultrapose_sim::SimError::InvalidScenario {
                    field: "open-loop preset",
                    message: e.to_string(),
                }
            })?;
            Ok(open_loop_values(&both[0], &both[1]))
        },
    )
}

/// Runs this process's runs of the sweep (all, or `--shard`'s) with a progress bar on a
/// terminal, then writes and reports the result.
fn sweep_runs<F>(
    args: &RunArgs,
    scenario: String,
    base_seed: u64,
    metric_names: Vec<String>,
    run: F,
) -> Result<()>
where
    F: Fn(u64) -> ultrapose_sim::Result<Vec<f64>> + Sync,
{
    let runs = args.shard.map_or(0..args.runs, |s| s.runs(args.runs));
    let bar = Progress::bar(
        runs.end - runs.start,
        "{bar:40} {pos}/{len} runs, {elapsed} elapsed, ~{eta} left",
    );
    let progress = || {
        if let Some(b) = &bar {
            b.inc();
        }
    };
    let records = run_sweep(
        runs.clone(),
        base_seed,
        args.threads,
        &progress,
        |_, seed| run(seed),
    )?;
    if let Some(b) = &bar {
        b.finish();
    }
    let result = MonteCarloResult {
        format: RESULT_FORMAT.into(),
        scenario,
        base_seed,
        total_runs: args.runs,
        metric_names,
        records,
    };
    if let Some(path) = &args.out {
        write_atomically(path, result.to_file_json()?.as_bytes())?;
        crate::output_file::report_written(path);
    }
    if args.shard.is_some() && args.out.is_none() {
        errln!("note: a shard's result is only useful with --out FILE, to merge later");
    }
    report(&result, args.json, runs.end - runs.start < args.runs)
}

fn merge(files: &[PathBuf], out: Option<&PathBuf>, json: bool) -> Result<()> {
    if let Some(out) = out {
        let inputs: Vec<(&str, &std::path::Path)> =
            files.iter().map(|f| ("FILES", f.as_path())).collect();
        check_not_an_input("--out", out, &inputs)?;
    }
    let mut parts = Vec::with_capacity(files.len());
    for f in files {
        let text = read_text_file(f, MAX_DATA_FILE_BYTES)?;
        parts.push(MonteCarloResult::from_file_json(
            &text,
            &f.display().to_string(),
        )?);
    }
    let merged = MonteCarloResult::merge(parts)?;
    if let Some(path) = out {
        write_atomically(path, merged.to_file_json()?.as_bytes())?;
        crate::output_file::report_written(path);
    }
    report(&merged, json, false)
}

#[derive(serde::Serialize)]
struct Report<'a> {
    scenario: &'a str,
    base_seed: u64,
    total_runs: u64,
    runs_here: usize,
    partial: bool,
    metrics: Vec<ultrapose_sim::MetricSummary>,
    /// Open-loop presets: the thesis's Table 8.4 values beside the runs' spread.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    thesis_table_8_4: Vec<ThesisComparison>,
}

fn report(result: &MonteCarloResult, json: bool, partial: bool) -> Result<()> {
    let metrics = result.summary();
    let thesis = thesis_comparisons(result);
    if json {
        return print_json(&Report {
            scenario: &result.scenario,
            base_seed: result.base_seed,
            total_runs: result.total_runs,
            runs_here: result.records.len(),
            partial,
            metrics,
            thesis_table_8_4: thesis,
        });
    }
    outln!(
        "{}: {} of {} runs, base seed {}{}",
        result.scenario,
        result.records.len(),
        result.total_runs,
        result.base_seed,
        if partial { " (one shard)" } else { "" }
    )?;
    outln!(
        "  {:<40} {:>10} {:>10} {:>10} {:>10} {:>23}",
        "metric",
        "mean",
        "std",
        "min",
        "max",
        "95% CI of the mean"
    )?;
    // A statistic the runs do not define (0 runs in a shard, 1 run for the spread) is "n/a".
    let cell = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.5}"));
    for m in &metrics {
        let ci = match (m.ci95_low, m.ci95_high) {
            (Some(lo), Some(hi)) => format!("[{lo:.5}, {hi:.5}]"),
            _ => "n/a".into(),
        };
        outln!(
            "  {:<40} {:>10} {:>10} {:>10} {:>10}   {ci}",
            m.name,
            cell(m.mean),
            cell(m.std),
            cell(m.min),
            cell(m.max)
        )?;
    }
    if !thesis.is_empty() {
        let inside = thesis
            .iter()
            .filter(|t| t.inside_min_max == Some(true))
            .count();
        outln!(
            "  thesis Table 8.4 (one realization each): {inside} of {} values inside the runs' [min, max]",
            thesis.len()
        )?;
        for t in &thesis {
            let place = match (t.inside_min_max, t.percentile) {
                (Some(true), Some(p)) => format!("inside, percentile {p:.1}"),
                (Some(false), Some(p)) if p >= 100.0 => "above the max".into(),
                (Some(false), _) => "below the min".into(),
                _ => "n/a".into(),
            };
            outln!("  {:<40} {:>10.3}   {place}", t.metric, t.thesis_mm)?;
        }
    }
    Ok(())
}
