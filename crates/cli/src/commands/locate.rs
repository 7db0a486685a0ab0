//! `ultrapose locate`: static position fixes with covariance, one per TOF sample.
//!
//! Formats (documented in `docs/formats-acoustics.md`): `MICS.toml` (microphones and
//! atmosphere), `TOF.csv` (a time column, one TOF column per microphone in seconds, empty for
//! a missing reading), `POSITIONS.csv` (the fixes).
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use ultrapose_acoustics::consistency::{ChiSquareTest, fix_residuals, largest_abs};
use ultrapose_acoustics::multilateration::{Fix, NlsOptions, TofModel, locate, nls_fix};
use ultrapose_ingest::setup::TofReader;

use crate::output::parse_vector;
use crate::output::{MAX_REPEATED_WARNINGS, RepeatedWarnings};
use crate::output_file::{OutputFile, check_not_an_input};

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

pub use ultrapose_ingest::setup::{MicrophoneEntry, Mics, MicsFile};

/// The first `MAX_SETUP_FILE_BYTES + 1` bytes of a setup file: enough for the parser to
/// refuse a longer one, without reading it whole.
pub fn read_setup_file(path: &Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let limit = ultrapose_ingest::setup::MAX_SETUP_FILE_BYTES as u64 + 1;
    let mut data = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit).read_to_end(&mut data))
        .with_context(|| format!("reading {}", path.display()))?;
    Ok(data)
}

/// A position `x,y,z` given on the command line, m: three finite numbers, each within
/// +-`ultrapose_ingest::setup::MAX_POSITION_M` (a larger one is refused as looking like
/// millimetres, as in `MICS.toml`). `what` names the option.
pub fn parse_position(text: &str, what: &str) -> Result<Point3<f64>> {
    let v = parse_vector(text, 3, what)?;
    for (i, x) in v.iter().enumerate() {
        if let Some(message) = ultrapose_ingest::setup::check_coordinate_m(*x) {
            bail!("{what}: component {} = {message}", i + 1);
        }
    }
    Ok(Point3::new(v[0], v[1], v[2]))
}

/// Reads and validates `MICS.toml` (`ultrapose_ingest::setup::parse_mics`: every error names
/// the file, the line and column of the offending value, the field and the accepted range).
pub fn read_mics(path: &Path) -> Result<Mics> {
    let data = read_setup_file(path)?;
    Ok(ultrapose_ingest::setup::parse_mics(
        &data,
        &path.display().to_string(),
    )?)
}

/// Opens a CSV input for an `ultrapose_ingest::setup` reader.
pub fn open_csv(path: &Path) -> Result<std::io::BufReader<std::fs::File>> {
    let f = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(std::io::BufReader::new(f))
}

/// Re-exported for the commands that import it from here; see [`crate::output_file`].
pub use crate::output_file::write_atomically;

fn status_of(e: &ultrapose_acoustics::AcousticsError) -> &'static str {
    use ultrapose_acoustics::AcousticsError as E;
    match e {
        E::TooFewChannels { .. } => "too_few_channels",
        E::CollinearPoints { .. } => "collinear_microphones",
        E::CoplanarPoints { .. } => "coplanar_microphones",
        E::AmbiguousSolution { .. } => "ambiguous",
        E::NoIntersection { .. } => "inconsistent_ranges",
        E::Singular { .. } => "singular",
        E::NoConvergence { .. } => "no_convergence",
        _ => "error",
    }
}

/// How much smaller (in chi-square) the refit without one reading must be than every other
/// consistent refit to name that reading the outlier: a likelihood ratio of e^3 = 20 between
/// the two explanations. (Any refit that is merely consistent, p > 1e-6, was taken before:
/// with 5 readings dropping a healthy microphone often still passes.)
const OUTLIER_CHI_SQUARE_MARGIN: f64 = 6.0;

/// What the residuals of an inconsistent fix say.
struct RowCheck {
    /// With 5 or more readings: the microphone of the largest standardized residual and that
    /// residual (in sigmas).
    worst: Option<(usize, f64)>,
    /// With 5 or more readings: the microphone without which the fix is consistent, and the
    /// chi-square test without it: the only one, or the one whose refit's chi-square is
    /// [`OUTLIER_CHI_SQUARE_MARGIN`] below every other consistent refit's.
    outlier: Option<(usize, ChiSquareTest)>,
    /// Consistent refits that do not single one microphone out (two or more within the
    /// margin), best first.
    ambiguous: Vec<(usize, ChiSquareTest)>,
    /// Whether leaving one reading out was tried (5 or more readings).
    tried_leave_one_out: bool,
}

/// Standardized residuals of `fix` and, with 5 or more readings, a leave-one-out refit per
/// reading: if exactly one reading's removal makes the chi-square plausible, it is the outlier.
fn check_row(mics: &Mics, tofs: &[Option<f64>], fix: &Fix, options: &NlsOptions) -> RowCheck {
    let model: &TofModel = &mics.model;
    // With 4 readings (1 degree of freedom) every standardized residual has the same size:
    // none is the worst.
    let tried = fix.channels >= 5;
    let residuals = fix_residuals(&mics.positions_m, tofs, &mics.sigmas_s, model, fix);
    let worst = largest_abs(&residuals).filter(|_| tried);
    let mut outlier = None;
    let mut ambiguous = Vec::new();
    if tried {
        let mut consistent = Vec::new();
        let mut without: Vec<Option<f64>> = tofs.to_vec();
        for i in 0..tofs.len() {
            let Some(t) = tofs[i].filter(|x| x.is_finite()) else {
                continue;
            };
            without[i] = None;
            if let Ok(f) = nls_fix(
                &mics.positions_m,
                &without,
                &mics.sigmas_s,
                model,
                fix.position_m,
                options,
            ) && let Some(test) = ChiSquareTest::new(f.chi_square, f.channels - 3)
                && test.is_consistent()
            {
                consistent.push((i, test));
            }
            without[i] = Some(t);
        }
        consistent.sort_by(|a, b| a.1.chi_square.total_cmp(&b.1.chi_square));
        match consistent.as_slice() {
            [one] => outlier = Some(*one),
            [best, next, ..]
                if next.1.chi_square - best.1.chi_square >= OUTLIER_CHI_SQUARE_MARGIN =>
            {
                outlier = Some(*best)
            }
            [_, _, ..] => ambiguous = consistent.clone(),
            [] => {}
        }
    }
    RowCheck {
        worst,
        outlier,
        ambiguous,
        tried_leave_one_out: tried,
    }
}

/// One sentence about an inconsistent fix: the statistic, the worst residual, the outlier.
fn describe(names: &[String], test: &ChiSquareTest, check: &RowCheck) -> String {
    let mut text = format!(
        "chi-square {:.4e} on {} degrees of freedom (p-value {:.1e} < {:e}); the fix and its \
         covariance are not trustworthy",
        test.chi_square,
        test.degrees_of_freedom,
        test.p_value,
        ultrapose_acoustics::consistency::P_VALUE_THRESHOLD
    );
    if let Some((i, r)) = check.worst {
        text.push_str(&format!(
            "; largest standardized residual: microphone {} ({r:.3e} sigma)",
            names[i]
        ));
    }
    match (&check.outlier, check.tried_leave_one_out) {
        (Some((i, t)), _) => text.push_str(&format!(
            "; without microphone {} the fix is consistent (chi-square {:.3} on {}): its reading \
             is the likely outlier",
            names[*i], t.chi_square, t.degrees_of_freedom
        )),
        (None, true) if check.ambiguous.len() >= 2 => {
            let list: Vec<String> = check
                .ambiguous
                .iter()
                .map(|(i, t)| {
                    format!(
                        "{} (chi-square {:.3}, p-value {:.2})",
                        names[*i], t.chi_square, t.p_value
                    )
                })
                .collect();
            text.push_str(&format!(
                "; leaving out any one of {} makes it consistent: one of them is the likely \
                 outlier, but the readings cannot tell which (nothing dropped)",
                list.join(", ")
            ));
        }
        (None, true) => text.push_str(
            "; no single microphone's reading explains it (more than one outlier, or a wrong \
             tof_std_s or atmosphere)",
        ),
        (None, false) => text.push_str(
            "; with 4 readings (1 degree of freedom) all standardized residuals are equal and \
             the outlying microphone cannot be identified (5 or more readings can)",
        ),
    }
    text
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
    let mut prior = match &args.prior {
        Some(t) => Some(parse_position(t, "--initial-guess-m")?),
        None => None,
    };
    // TOF.csv is read by ultrapose_ingest::setup::TofReader: every error names the file, the
    // line, the column and the character, and the accepted range (an unknown microphone
    // also names the microphone file); reading a row does not allocate.
    let mut reader = TofReader::with_microphone_file(
        open_csv(&args.tof)?,
        args.tof.display().to_string(),
        &mics.names,
        &args.mics.display().to_string(),
    )?;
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
    let mut out = csv::Writer::from_writer(Deferred {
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
    let options = NlsOptions::default();
    let (mut ok, mut failed, mut ambiguous) = (0usize, 0usize, 0usize);
    let mut inconsistent = 0usize;
    let mut dropped = 0usize;
    while let Some(row) = reader.next_row()? {
        let (line, time, tofs) = (row.line, row.time_s, row.tofs_s);
        let n = tofs.iter().filter(|t| t.is_some()).count();
        let t = format!("{time}");
        match locate(
            &mics.positions_m,
            tofs,
            &mics.sigmas_s,
            &mics.model,
            prior,
            &options,
        ) {
            Ok(fix) => {
                let test = ChiSquareTest::new(fix.chi_square, fix.channels.saturating_sub(3));
                // An inconsistent fix: its check, and with --drop-outlier the refit without the
                // likely outlier (only when exactly one reading's removal makes it consistent).
                let mut fix = fix;
                let mut worst = String::new();
                let mut status = "ok";
                let mut test = test;
                if let Some(bad) = test.filter(|t| !t.is_consistent()) {
                    let check = check_row(&mics, tofs, &fix, &options);
                    worst = check
                        .worst
                        .map(|(i, _)| mics.names[i].clone())
                        .unwrap_or_default();
                    let refit = check
                        .outlier
                        .filter(|_| args.drop_outlier)
                        .and_then(|(i, _)| {
                            let mut without = tofs.to_vec();
                            without[i] = None;
                            let f = nls_fix(
                                &mics.positions_m,
                                &without,
                                &mics.sigmas_s,
                                &mics.model,
                                fix.position_m,
                                &options,
                            )
                            .ok()?;
                            let t = ChiSquareTest::new(f.chi_square, f.channels.saturating_sub(3))?;
                            t.is_consistent().then_some((i, f, t))
                        });
                    match refit {
                        Some((i, f, t)) => {
                            if dropped_warnings.show() {
                                errln!(
                                    "{}:{line}: outlier dropped: the reading of microphone {} \
                                 (the fix with it: {}); the fix without it is written (chi-square \
                                 {:.3} on {}, p-value {:.1e})",
                                    args.tof.display(),
                                    mics.names[i],
                                    describe(&mics.names, &bad, &check),
                                    t.chi_square,
                                    t.degrees_of_freedom,
                                    t.p_value
                                );
                            }
                            worst = mics.names[i].clone();
                            status = "outlier_dropped";
                            fix = f;
                            test = Some(t);
                            dropped += 1;
                        }
                        None => {
                            status = "inconsistent";
                            if inconsistent_warnings.show() {
                                errln!(
                                    "{}:{line}: inconsistent fix: {}",
                                    args.tof.display(),
                                    describe(&mics.names, &bad, &check)
                                );
                            }
                            inconsistent += 1;
                        }
                    }
                }
                let p = fix.position_m;
                let c = fix.covariance_m2;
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
                let mut row = vec![t];
                row.extend(cells.iter().map(|v| format!("{v:e}")));
                row.push(fix.channels.to_string());
                row.push(format!("{:e}", fix.chi_square));
                row.push(test.map_or(String::new(), |t| format!("{:e}", t.p_value)));
                row.push(worst);
                row.push(status.into());
                out.write_record(&row).context(writing.clone())?;
                if ok == 0 {
                    release.set(true);
                    out.flush().context(writing.clone())?;
                }
                prior = Some(p);
                ok += 1;
            }
            Err(e) => {
                let mut row = vec![t];
                row.extend(std::iter::repeat_n(String::new(), 9));
                row.push(n.to_string());
                row.extend(std::iter::repeat_n(String::new(), 3));
                row.push(status_of(&e).into());
                out.write_record(&row).context(writing.clone())?;
                if failed_warnings.show() {
                    errln!("{}:{line}: no fix: {e}", args.tof.display());
                }
                failed += 1;
                if matches!(
                    e,
                    ultrapose_acoustics::AcousticsError::AmbiguousSolution { .. }
                        | ultrapose_acoustics::AcousticsError::CoplanarPoints { .. }
                ) {
                    ambiguous += 1;
                }
            }
        }
    }
    for w in [&dropped_warnings, &inconsistent_warnings, &failed_warnings] {
        w.print_finish(&args.tof.display().to_string());
    }
    if ok == 0 && failed > 0 {
        let hint = if ambiguous > 0 && prior.is_none() {
            "; with 3 microphones (or coplanar ones) give --initial-guess-m X,Y,Z to choose between the two mirror solutions"
        } else {
            ""
        };
        bail!(
            "{}: none of the {failed} rows could be fixed (reasons above){hint}; nothing written",
            args.tof.display()
        );
    }
    if ok == 0 {
        bail!(
            "{}: no fix: the file has no data rows (only its header); nothing written",
            args.tof.display()
        );
    }
    if inconsistent > 0 {
        errln!(
            "warning: {inconsistent} of {ok} fixes are inconsistent with the stated TOF noise \
             (chi-square p-value below {:e}; status `inconsistent`): their covariance is not \
             their uncertainty",
            ultrapose_acoustics::consistency::P_VALUE_THRESHOLD
        );
    }
    if dropped > 0 {
        errln!(
            "{dropped} of {ok} fixes dropped their likely outlier (--drop-outlier; status \
             `outlier_dropped`, worst_microphone names the dropped reading)"
        );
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
                errln!("{ok} fixes, {failed} rows without a fix");
                crate::output_file::report_written(path);
            }
        }
        Sink::Stdout(mut o) => o.flush().context(writing)?,
    }
    Ok(())
}

/// Where the fixes go.
enum Sink {
    File(OutputFile),
    Stdout(std::io::Stdout),
}

/// The CSV output, held in memory until `release` is set (at the first fix), then written
/// through to its sink.
struct Deferred {
    held: Vec<u8>,
    committed: bool,
    release: std::rc::Rc<std::cell::Cell<bool>>,
    sink: Sink,
}

impl Deferred {
    /// Writes what is held and everything after it through.
    fn commit(&mut self) -> std::io::Result<()> {
        if !self.committed {
            self.committed = true;
            let held = std::mem::take(&mut self.held);
            self.write_through(&held)?;
        }
        Ok(())
    }

    fn write_through(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        match &mut self.sink {
            // The file's error keeps its text (the path); a closed pipe keeps its kind.
            Sink::File(f) => f
                .write_all(bytes)
                .map_err(|e| std::io::Error::other(format!("{e:#}"))),
            Sink::Stdout(o) => o.write_all(bytes),
        }
    }
}

impl Write for Deferred {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.release.get() {
            self.commit()?;
        }
        if self.committed {
            self.write_through(buf)?;
        } else {
            self.held.extend_from_slice(buf);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.release.get() {
            self.commit()?;
        }
        match &mut self.sink {
            Sink::File(_) => Ok(()),
            Sink::Stdout(o) if self.committed => o.flush(),
            Sink::Stdout(_) => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn reads_mics_and_rejects_bad_values() {
        let m = read_mics(&tmp("ok.toml", MICS)).unwrap();
        assert_eq!(m.names, ["M1", "M2", "M3", "M4"]);
        assert_eq!(m.sigmas_s, [1e-7; 4]);
        let e = read_mics(&tmp("neg.toml", &MICS.replace("343.2", "-1")))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sound_speed_m_per_s") && e.contains("accepted range"),
            "{e}"
        );
        let e = read_mics(&tmp("dup.toml", &MICS.replace("\"M4\"", "\"M1\"")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("duplicate"), "{e}");
        let both = format!("temperature_c = 20.0\n{MICS}");
        assert!(read_mics(&tmp("both.toml", &both)).is_err());
        let e = format!(
            "{:#}",
            read_mics(&tmp(
                "typo.toml",
                &MICS.replace("position_m = [1.5", "positon_m = [1.5")
            ))
            .unwrap_err()
        );
        // Located at the misspelt key: line 4, column 1.
        assert!(e.contains("typo.toml:4:1: microphone[0].positon_m"), "{e}");
    }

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
