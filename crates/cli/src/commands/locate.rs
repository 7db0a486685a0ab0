//! `ultrapose locate`: static position fixes with covariance, one per TOF sample.
//!
//! Formats (documented in `docs/formats-acoustics.md`): `MICS.toml` (microphones and
//! atmosphere), `TOF.csv` (a time column, one TOF column per microphone in seconds, empty for
//! a missing reading), `POSITIONS.csv` (the fixes).
use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use ultrapose_ingest::setup::TofReader;
use ultrapose_installation::fixes::{FixDiagnosis, FixOptions, StaticFixes, TofRows};

use crate::files::{check_not_an_input, open_csv, report_written};
use crate::files::{parse_position, read_mics};
use crate::flag_names::flagged;
/// Re-exported for the robot-calibration and noise commands that still name them here; their
/// home is [`crate::files`].
use crate::output::{MAX_REPEATED_WARNINGS, RepeatedWarnings};
use crate::output_file::{HeldOutput, OutputFile, Sink};

/// Arguments of `ultrapose locate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose locate --mics mics.toml --input tof.csv\n  \
    ultrapose locate --mics mics.toml --input tof.csv --out positions.csv --initial-guess-m 0.5,0.149,0\n\n\
    Each row of TOF.csv gives one fix: the linear solution (1.2) for >= 4 non-coplanar\n\
    microphones (else the two-solution planar case, chosen by the prior: --initial-guess-m for the first\n\
    fix, then the previous fix), refined by weighted least squares with its covariance (7.4).\n\
    Rows that cannot be fixed are written with empty position cells and a status. A fix whose\n\
    chi-square is implausible for its degrees of freedom (p-value below 1e-6: a gross outlier,\n\
    a wrong tof_std_s or atmosphere) is written with status `inconsistent` (its covariance\n\
    assumes the stated noise and is then meaningless). With 5 or more readings the row also\n\
    names the microphone of the largest standardized residual (worst_microphone), and the\n\
    microphone without which the fix is consistent is reported as the likely outlier; with 4\n\
    readings (1 degree of freedom) all standardized residuals are equal and worst_microphone\n\
    is empty. --drop-outlier writes, for such a fix, the refit without the likely outlier when\n\
    it is consistent (status `outlier_dropped`, worst_microphone = the dropped reading).\n\
    File formats: docs/formats-acoustics.md.")]
pub struct LocateArgs {
    /// Microphone positions and atmosphere (TOML).
    #[arg(long, value_name = "MICS.toml")]
    mics: PathBuf,
    /// TOF samples (CSV: a time column then one column per microphone name, seconds).
    #[arg(long = "input", alias = "tof", value_name = "TOF.csv")]
    tof: PathBuf,
    /// Write the fixes here (written atomically); default: standard output.
    #[arg(long, value_name = "POSITIONS.csv")]
    out: Option<PathBuf>,
    /// Prior sender position x,y,z (m) for the first fix: it chooses between the mirror
    /// solutions of coplanar microphones (later rows use the previous fix).
    #[arg(
        long = "initial-guess-m",
        aliases = ["prior", "initial-guess"],
        value_name = "X,Y,Z"
    )]
    prior: Option<String>,
    /// For an inconsistent fix whose likely outlier is identified (5 or more readings; the one
    /// reading whose removal makes the fix consistent, or whose refit's chi-square is 6 below
    /// every other consistent refit's): write the fix without that reading, with status
    /// `outlier_dropped` and the dropped microphone in worst_microphone.
    #[arg(long)]
    drop_outlier: bool,
}

/// Runs the subcommand.
pub fn run(args: LocateArgs) -> Result<()> {
    if let Some(out) = &args.out {
        check_not_an_input(
            "--out",
            out,
            &[("--mics", &args.mics), ("--input", &args.tof)],
        )?;
    }
    let mics = read_mics(&args.mics)?;
    let prior = match &args.prior {
        Some(t) => Some(parse_position(t, "--initial-guess-m")?),
        None => None,
    };
    // TOF.csv is read by ultrapose_ingest::setup::TofReader: every error names the file, the
    // line, the column and the character, and the accepted range (an unknown microphone
    // also names the microphone file); reading a row does not allocate.
    let tof_name = args.tof.display().to_string();
    let reader = TofReader::with_microphone_file(
        open_csv(&args.tof)?,
        tof_name.clone(),
        &mics.names,
        &args.mics.display().to_string(),
    )?;
    let options = FixOptions {
        initial_guess_m: prior,
        drop_outlier: args.drop_outlier,
        ..FixOptions::default()
    };
    let mut fixes = StaticFixes::new(&mics, TofRows::new(reader, &tof_name, &mics.names), options)?;
    // Streamed (memory stays bounded for a TOF file of any size); held back until the first
    // fix, so that an input without any fix writes nothing.
    let sink = match &args.out {
        Some(path) => Sink::File(
            OutputFile::create(path).with_context(|| format!("--out {}", path.display()))?,
        ),
        None => Sink::Stdout(std::io::stdout()),
    };
    let writing = match &args.out {
        Some(p) => format!("writing --out {}", p.display()),
        None => "writing to standard output".to_string(),
    };
    let release = std::rc::Rc::new(std::cell::Cell::new(false));
    let mut out = csv::Writer::from_writer(HeldOutput {
        held: Vec::new(),
        committed: false,
        release: std::rc::Rc::clone(&release),
        sink,
    });
    let mut inconsistent_warnings =
        RepeatedWarnings::new("inconsistent fixes", MAX_REPEATED_WARNINGS);
    let mut dropped_warnings = RepeatedWarnings::new("dropped outliers", MAX_REPEATED_WARNINGS);
    let mut failed_warnings = RepeatedWarnings::new("rows without a fix", MAX_REPEATED_WARNINGS);
    out.write_record([
        "time_s",
        "x_m",
        "y_m",
        "z_m",
        "cov_xx_m2",
        "cov_xy_m2",
        "cov_xz_m2",
        "cov_yy_m2",
        "cov_yz_m2",
        "cov_zz_m2",
        "channels",
        "chi_square",
        "p_value",
        "worst_microphone",
        "status",
    ])
    .context(writing.clone())?;
    let mut first = true;
    while let Some(fix) = fixes.next().transpose()? {
        let shown = match &fix.diagnosis {
            FixDiagnosis::Ok => false,
            FixDiagnosis::Inconsistent(_) => inconsistent_warnings.show(),
            FixDiagnosis::OutlierDropped { .. } => dropped_warnings.show(),
            _ => failed_warnings.show(),
        };
        if shown {
            errln!("{tof_name}:{}: {}", fix.line, flagged(&fix.diagnosis));
        }
        let mut row = vec![format!("{}", fix.time_s)];
        match fix.position() {
            Some(f) => {
                let (p, c) = (f.position_m, f.covariance_m2);
                let cells = [
                    p.x,
                    p.y,
                    p.z,
                    c[(0, 0)],
                    c[(0, 1)],
                    c[(0, 2)],
                    c[(1, 1)],
                    c[(1, 2)],
                    c[(2, 2)],
                ];
                row.extend(cells.iter().map(|v| format!("{v:e}")));
                row.push(f.channels.to_string());
                row.push(format!("{:e}", f.chi_square));
                row.push(
                    fix.test
                        .map_or(String::new(), |t| format!("{:e}", t.p_value)),
                );
            }
            None => {
                row.extend(std::iter::repeat_n(String::new(), 9));
                row.push(fix.readings.to_string());
                row.extend(std::iter::repeat_n(String::new(), 2));
            }
        }
        row.push(fix.worst_microphone().to_string());
        row.push(fix.diagnosis.status().into());
        out.write_record(&row).context(writing.clone())?;
        if first && fix.position().is_some() {
            first = false;
            release.set(true);
            out.flush().context(writing.clone())?;
        }
    }
    for w in [&dropped_warnings, &inconsistent_warnings, &failed_warnings] {
        w.print_finish(&tof_name);
    }
    let summary = fixes.summary();
    if let Some(e) = summary.nothing_fixed() {
        bail!("{tof_name}: {e}");
    }
    for w in summary.warnings() {
        if w.is_warning() {
            errln!("warning: {}", flagged(&w));
        } else {
            errln!("{}", flagged(&w));
        }
    }
    let mut deferred = out
        .into_inner()
        .map_err(|e| anyhow::Error::new(e.into_error()))
        .context(writing.clone())?;
    deferred.commit().context(writing.clone())?;
    match deferred.sink {
        Sink::File(f) => {
            f.finish()?;
            if let Some(path) = &args.out {
                errln!("{summary}");
                report_written(path);
            }
        }
        Sink::Stdout(mut o) => o.flush().context(writing)?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn tmp(name: &str, text: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("ultrapose-locate-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const MICS: &str = "sound_speed_m_per_s = 343.2\n\
        [[microphone]]\nname = \"M1\"\nposition_m = [1.5, 0.149, 0.0]\n\
        [[microphone]]\nname = \"M2\"\nposition_m = [0.5, 1.149, 0.0]\n\
        [[microphone]]\nname = \"M3\"\nposition_m = [0.5, 0.149, 1.0]\n\
        [[microphone]]\nname = \"M4\"\nposition_m = [-0.3, -0.5, 0.8]\n";

    #[test]
    fn tof_file_errors_are_located() {
        let mics = tmp("cells.toml", MICS);
        let run_on = |name: &str, text: &str| {
            run(LocateArgs {
                mics: mics.clone(),
                tof: tmp(name, text),
                out: None,
                prior: None,
                drop_outlier: false,
            })
            .unwrap_err()
            .to_string()
        };
        let e = run_on("bad-cell.csv", "time_s,M1,M2\n0,1e-3,x\n");
        assert!(
            e.ends_with(
                "bad-cell.csv:2:8: M2: \"x\" is not a number; accepted: a TOF in seconds in [0, 1), or an empty cell for a missing reading"
            ),
            "{e}"
        );
        let e = run_on("ms.csv", "time_s,M1\n0,2.9\n");
        assert!(
            e.contains("ms.csv:2:3: M1: ") && e.contains("2.9 ms"),
            "{e}"
        );
        // An unknown microphone: the message names the TOF file, the line, the column and
        // the microphone file given with --mics (not the format's name).
        let e = run_on("unknown.csv", "time_s,M1,M7\n");
        let expected = format!(
            "unknown.csv:1:11: M7: header column 3 \"M7\" is not a microphone of {}; accepted: the microphone names M1, M2, M3, M4",
            mics.display()
        );
        assert!(e.ends_with(&expected), "{e}");
        assert!(!e.contains("MICS.toml"), "{e}");
        let e = run_on("nan.csv", "time_s,M1\n0,NaN\n");
        assert!(e.contains("\"NaN\" is not finite"), "{e}");
        let e = run_on("one-column.csv", "time_s\n");
        assert!(
            e.contains("one-column.csv:1:7: after time_s: missing"),
            "{e}"
        );
        let e = run(LocateArgs {
            mics: mics.clone(),
            tof: mics.with_file_name("no-such-tof.csv"),
            out: None,
            prior: None,
            drop_outlier: false,
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("no-such-tof.csv"), "{e}");
    }

    #[test]
    fn end_to_end_with_missing_readings() {
        let mics = read_mics(&tmp("e2e.toml", MICS)).unwrap();
        let s = Point3::new(0.6, 0.2, 0.05);
        let mut csv_text = String::from("time_s,M4,M2,M1,M3\n");
        let order = [3usize, 1, 0, 2];
        for (k, drop) in [(0, None), (1, Some(0usize)), (2, Some(1))] {
            let cells: Vec<String> = order
                .iter()
                .enumerate()
                .map(|(j, &i)| {
                    if Some(j) == drop {
                        String::new()
                    } else {
                        format!("{:.12e}", mics.model.tof(&s, &mics.positions_m[i]))
                    }
                })
                .collect();
            csv_text.push_str(&format!("{k},{}\n", cells.join(",")));
        }
        csv_text.push_str("3,,,1e-3,\n");
        let tof = tmp("e2e.csv", &csv_text);
        let out = tof.with_file_name("pos.csv");
        run(LocateArgs {
            mics: tof.with_file_name("e2e.toml"),
            tof: tof.clone(),
            out: Some(out.clone()),
            prior: Some("0.5,0.149,0".into()),
            drop_outlier: false,
        })
        .unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows.len(), 5);
        for r in &rows[1..4] {
            let f: Vec<&str> = r.split(',').collect();
            let p = Point3::new(
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
            );
            // 12 significant digits in the TOFs: ~1e-12 s, i.e. ~1e-9 m
            assert!((p - s).norm() < 1e-8, "{r}");
            assert!(r.ends_with(",ok"));
        }
        assert!(rows[4].ends_with("too_few_channels"), "{}", rows[4]);
        // no temporary file left behind
        assert_eq!(
            crate::output_file::tests::leftovers(out.parent().unwrap()),
            0
        );
    }
}
