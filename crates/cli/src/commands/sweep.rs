//! `ultrapose sweep`: a design study over a grid of scenario fields, each point a Monte
//! Carlo; resumable, shardable over machines (`--shard`, `merge`), and submitted to Slurm
//! with `--slurm-script`. The logic is in `ultrapose-study`; this module reads and writes
//! the files.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use ultrapose_input::MAX_FILE_BYTES;
use ultrapose_sim::Shard;
use ultrapose_study::{Piece, PieceId, Sweep, SweepTable, merge, plan, report_files, run_pieces};

use crate::output_file::{
    MAX_DATA_FILE_BYTES, OutputDir, read_text_file, report_written, write_atomically,
};
use crate::progress::Progress;

/// Arguments of `ultrapose sweep`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
#[command(after_help = "Examples:\n  \
    ultrapose sweep docs/examples/sweep-turbulence.toml --out study\n  \
    ultrapose sweep SWEEP.toml --shard 2/4 --out study     (one of 4 shards)\n  \
    ultrapose sweep merge SWEEP.toml study                 (the report from all shards)\n  \
    ultrapose sweep SWEEP.toml --slurm-script --slurm-tasks 16 --out /scratch/study > submit.sh\n\n\
    DIR/shards/ keeps one file per finished piece (a point's runs in one shard): a rerun skips\n\
    them. DIR/report/ gets index.html, results.csv, results.json and one SVG per metric. The\n\
    merge of any set of shards equals the one-process result byte for byte.")]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Debug, Subcommand)]
enum SweepCommand {
    /// Combine the pieces of all shards (DIR/shards/ of each DIR) into the sweep's report.
    #[command(after_help = "Examples:\n  \
        ultrapose sweep merge SWEEP.toml study\n  \
        ultrapose sweep merge SWEEP.toml node1 node2 node3 --out study\n\n\
        Pieces of another sweep (another content hash), edited files and missing or duplicated\n\
        runs are refused.")]
    Merge {
        /// The sweep file the shards ran.
        sweep: PathBuf,
        /// Directories the shards wrote (--out of each shard).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Write the report into DIR/report (default: the first directory).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Debug, Args)]
struct RunArgs {
    /// The sweep file (SWEEP.toml).
    sweep: Option<PathBuf>,
    /// Output directory: DIR/shards/ (finished pieces) and DIR/report/ (default: NAME-sweep,
    /// NAME the sweep file's name without .toml).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only slice I of N of the sweep's runs (1-based), e.g. 3/8; merge later.
    #[arg(long, value_parser = crate::flag_names::parse_shard)]
    shard: Option<Shard>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Print a Slurm submission script (a job array of --slurm-tasks shards, then the merge
    /// as a job depending on them) instead of running.
    #[arg(long)]
    slurm_script: bool,
    /// Array tasks of the Slurm script.
    #[arg(long, default_value_t = 4, requires = "slurm_script")]
    slurm_tasks: u64,
    /// CPUs per array task of the Slurm script.
    #[arg(long, default_value_t = 2, requires = "slurm_script")]
    slurm_cpus: u32,
    /// Time limit per job of the Slurm script (Slurm's format, e.g. 01:00:00).
    #[arg(long, default_value = "01:00:00", requires = "slurm_script")]
    slurm_time: String,
}

/// Runs `ultrapose sweep ...`.
pub fn run(args: SweepArgs) -> Result<()> {
    match args.command {
        Some(SweepCommand::Merge { sweep, dirs, out }) => {
            let sweep_def = load_sweep(&sweep)?;
            let mut pieces = Vec::new();
            for d in &dirs {
                pieces.extend(read_pieces(&d.join("shards"), &sweep_def)?);
            }
            let out = out.unwrap_or_else(|| dirs[0].clone());
            write_report(&sweep_def, pieces, &out)
        }
        None => run_sweep(args.run),
    }
}

/// Reads and validates a sweep file; files it names are relative to its directory.
fn load_sweep(path: &Path) -> Result<Sweep> {
    let text = read_text_file(path, MAX_FILE_BYTES).context("reading the sweep file")?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let load =
        |name: &str| read_text_file(&base.join(name), MAX_FILE_BYTES).map_err(|e| format!("{e:#}"));
    Ok(Sweep::from_toml_str(
        &text,
        &path.display().to_string(),
        &load,
    )?)
}

/// Every piece file in `dir` (none when it does not exist), each checked against `sweep`.
fn read_pieces(dir: &Path, sweep: &Sweep) -> Result<Vec<Piece>> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(Vec::new());
    };
    let mut names: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with('p') && n.ends_with(".json"))
        })
        .collect();
    names.sort();
    names
        .iter()
        .map(|p| {
            let text = read_text_file(p, MAX_DATA_FILE_BYTES)?;
            Ok(Piece::from_file_json(
                &text,
                &p.display().to_string(),
                sweep,
            )?)
        })
        .collect()
}

fn run_sweep(args: RunArgs) -> Result<()> {
    let Some(path) = &args.sweep else {
        bail!("give a sweep file: ultrapose sweep SWEEP.toml (see --help)");
    };
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let sweep = load_sweep(path)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = path
            .file_stem()
            .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from(format!("{stem}-sweep"))
    });
    errln!(
        "sweep {}: grid {} = {} points x {} seeds = {} runs (sweep hash {})",
        sweep.name,
        sweep
            .shape()
            .iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(" x "),
        sweep.points.len(),
        sweep.seeds,
        sweep.total_runs(),
        sweep.content_hash()
    );
    if args.slurm_script {
        return slurm_script(&args, path, &out);
    }
    let shards = out.join("shards");
    std::fs::create_dir_all(&shards).with_context(|| format!("creating {}", shards.display()))?;
    // Every piece already in the directory is checked: one of another sweep is refused.
    let mut done = read_pieces(&shards, &sweep)?;
    let ids = plan(&sweep, args.shard);
    let todo: Vec<_> = ids
        .iter()
        .filter(|id| !done.iter().any(|p| p.id() == **id))
        .collect();
    let runs: u64 = todo.iter().map(|id| id.runs.end - id.runs.start).sum();
    if todo.len() < ids.len() {
        errln!(
            "{} of {} pieces already done in {} (kept)",
            ids.len() - todo.len(),
            ids.len(),
            shards.display()
        );
    }
    let bar = Progress::bar(
        runs,
        "{bar:40} {pos}/{len} runs, {elapsed} elapsed, ~{eta} left",
    );
    let progress = || {
        if let Some(b) = &bar {
            b.inc();
        }
    };
    // In parallel across pieces and runs; each piece's file is written as soon as it is done,
    // so an interrupted sweep keeps what it finished.
    let todo: Vec<PieceId> = todo.into_iter().cloned().collect();
    let keep = |piece: &Piece| {
        write_atomically(
            &shards.join(piece.id().file_name()),
            piece.to_file_json(&sweep.name).as_bytes(),
        )
        .map_err(|e| format!("{e:#}"))
    };
    done.extend(run_pieces(&sweep, &todo, args.threads, &progress, &keep)?);
    if let Some(b) = &bar {
        b.finish();
    }
    if let Some(shard) = args.shard {
        report_written(&shards);
        errln!(
            "shard {}/{} done; when all shards are: ultrapose sweep merge {} {}",
            shard.index + 1,
            shard.count,
            path.display(),
            out.display()
        );
        return Ok(());
    }
    // Only this run's pieces: the directory may also hold pieces of a sharded run.
    done.retain(|p| ids.contains(&p.id()));
    write_report(&sweep, done, &out)
}

/// Merges `pieces`, writes DIR/report as one set and prints the table's means.
fn write_report(sweep: &Sweep, pieces: Vec<Piece>, out: &Path) -> Result<()> {
    let results = merge(sweep, pieces)?;
    let table = SweepTable::new(sweep, &results);
    let files = report_files(sweep, &table)?;
    let target = out.join("report");
    let dir = OutputDir::create(&target, |name| {
        [".svg", ".json", ".html", ".csv"]
            .iter()
            .any(|e| name.ends_with(e))
    })?;
    for f in &files {
        write_atomically(&dir.path().join(&f.name), f.contents.as_bytes())?;
    }
    dir.finish()?;
    report_written(&target);
    let labels: Vec<String> = table
        .rows
        .iter()
        .map(|r| sweep.point_label(&sweep.points[r.point]))
        .collect();
    let w = labels.iter().map(|l| l.chars().count()).max().unwrap_or(4);
    outln!(
        "{:<6} {:<w$} {}",
        "point",
        "axes",
        sweep
            .metrics
            .iter()
            .map(|m| format!("{m:>40}"))
            .collect::<String>()
    )?;
    for (row, label) in table.rows.iter().zip(&labels) {
        let means: String = row
            .metrics
            .iter()
            .map(|m| match (m.mean, m.ci95_low, m.ci95_high) {
                (Some(mean), Some(lo), Some(hi)) => {
                    format!("{:>40}", format!("{mean:.4} [{lo:.4}, {hi:.4}]"))
                }
                (Some(mean), _, _) => format!("{mean:>40.4}"),
                _ => format!("{:>40}", "n/a"),
            })
            .collect();
        outln!("{:<6} {label:<w$} {means}", row.point)?;
    }
    Ok(())
}

/// A path for a single-quoted shell word: absolute, without characters that would need
/// escaping inside the script's quotes.
fn script_path(path: &Path) -> Result<String> {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()?.join(path)
    };
    let text = abs.display().to_string();
    if text.contains(['\'', '"', '$', '`', '\\', '\n']) {
        bail!("--slurm-script: the path {text:?} holds a quote, $, ` or \\; use a plainer path");
    }
    Ok(text)
}

/// Prints the submission script: the shards as a job array, the merge after all of them.
fn slurm_script(args: &RunArgs, sweep_path: &Path, out: &Path) -> Result<()> {
    let n = args.slurm_tasks;
    if n == 0 {
        bail!("--slurm-tasks must be at least 1");
    }
    if args
        .slurm_time
        .contains(|c: char| !(c.is_ascii_digit() || c == ':' || c == '-'))
    {
        bail!(
            "--slurm-time {:?}: accepted: Slurm's [D-]HH:MM:SS form, e.g. 01:00:00",
            args.slurm_time
        );
    }
    let exe = script_path(&std::env::current_exe().context("locating the ultrapose binary")?)?;
    let sweep = script_path(sweep_path)?;
    let out = script_path(out)?;
    let (c, t) = (args.slurm_cpus, &args.slurm_time);
    out!(
        "#!/bin/bash\n\
         # Submits the sweep {sweep} to Slurm: {n} shards as a job array, then the merge as a\n\
         # job that starts when every shard has succeeded. Run it with bash (it calls sbatch);\n\
         # set SBATCH_PARTITION, SBATCH_ACCOUNT etc. in the environment if your cluster needs them.\n\
         set -euo pipefail\n\
         mkdir -p '{out}'\n\
         array=$(sbatch --parsable --job-name=ultrapose-sweep --array=1-{n} --cpus-per-task={c} \\\n  \
           --time={t} --output='{out}/slurm-%A_%a.out' \\\n  \
           --wrap=\"'{exe}' sweep '{sweep}' --shard \\${{SLURM_ARRAY_TASK_ID}}/{n} --threads \\${{SLURM_CPUS_PER_TASK}} --out '{out}'\")\n\
         array=${{array%%;*}}\n\
         merge=$(sbatch --parsable --job-name=ultrapose-sweep-merge --dependency=afterok:$array \\\n  \
           --time={t} --output='{out}/slurm-merge-%j.out' \\\n  \
           --wrap=\"'{exe}' sweep merge '{sweep}' '{out}'\")\n\
         merge=${{merge%%;*}}\n\
         echo \"shards: job $array (array 1-{n}); merge: job $merge; report: {out}/report/index.html\"\n"
    )?;
    Ok(())
}
