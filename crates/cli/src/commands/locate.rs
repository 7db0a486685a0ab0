//! `ultrapose locate`: static position fixes with covariance, one per TOF sample.
//!
//! Formats (documented in `docs/formats-acoustics.md`): `MICS.toml` (microphones and
//! atmosphere), `TOF.csv` (a time column, one TOF column per microphone in seconds, empty for
//! a missing reading), `POSITIONS.csv` (the fixes).
use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, sound_speed_from_temperature};
use ultrapose_acoustics::multilateration::{NlsOptions, TofModel, locate};

use crate::output::parse_vector;

/// Arguments of `ultrapose locate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose locate --mics mics.toml --tof tof.csv\n  \
    ultrapose locate --mics mics.toml --tof tof.csv --out positions.csv --prior 0.5,0.149,0\n\n\
    Each row of TOF.csv gives one fix: the linear solution (1.2) for >= 4 non-coplanar\n\
    microphones (else the two-solution planar case, chosen by the prior: --prior for the first\n\
    fix, then the previous fix), refined by weighted least squares with its covariance (7.4).\n\
    Rows that cannot be fixed are written with empty position cells and a status.\n\
    File formats: docs/formats-acoustics.md.")]
pub struct LocateArgs {
    /// Microphone positions and atmosphere (TOML).
    #[arg(long, value_name = "MICS.toml")]
    mics: PathBuf,
    /// TOF samples (CSV: a time column then one column per microphone name, seconds).
    #[arg(long, value_name = "TOF.csv")]
    tof: PathBuf,
    /// Write the fixes here (written atomically); default: standard output.
    #[arg(long, value_name = "POSITIONS.csv")]
    out: Option<PathBuf>,
    /// Prior sender position x,y,z in m, used to choose between mirror solutions.
    #[arg(long, value_name = "X,Y,Z")]
    prior: Option<String>,
}

/// `MICS.toml`: the microphones and the atmosphere of a fix.
#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MicsFile {
    /// Speed of sound, m/s (one of this, `temperature_c` or `[inverse_speed]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sound_speed_m_per_s: Option<f64>,
    /// Air temperature, degC (converted with (1.4)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature_c: Option<f64>,
    /// Hardware delay HD contained in the TOFs, s (default 0).
    #[serde(default)]
    pub hardware_delay_s: f64,
    /// Standard deviation of one TOF reading, s (default 1e-7).
    #[serde(default = "default_std")]
    pub tof_std_s: f64,
    /// The (7.6) atmosphere, instead of a constant speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inverse_speed: Option<InverseSpeedSection>,
    /// The microphones.
    #[serde(default)]
    pub microphone: Vec<MicrophoneEntry>,
}

fn default_std() -> f64 {
    1e-7
}

/// `[inverse_speed]` of `MICS.toml`.
#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct InverseSpeedSection {
    /// Inverse speed at the reference, s/m.
    pub n_r_s_per_m: f64,
    /// Vertical gradient of the inverse speed, s/m^2.
    pub n_grad_s_per_m2: f64,
    /// Reference position, m.
    pub reference_m: [f64; 3],
}

/// `[[microphone]]` of `MICS.toml`.
#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MicrophoneEntry {
    /// Name, used as the CSV column header.
    pub name: String,
    /// Position, m.
    pub position_m: [f64; 3],
    /// Per-microphone TOF standard deviation, s (overrides the file's `tof_std_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tof_std_s: Option<f64>,
}

/// A validated `MICS.toml`.
#[derive(Debug)]
pub struct Mics {
    /// Names in file order.
    pub names: Vec<String>,
    /// Positions, m.
    pub positions_m: Vec<Point3<f64>>,
    /// Standard deviations, s.
    pub sigmas_s: Vec<f64>,
    /// The TOF model.
    pub model: TofModel,
}

fn check_finite(
    path: &Path,
    field: &str,
    v: f64,
    accepted: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<()> {
    if !v.is_finite() || !ok(v) {
        bail!(
            "{}: {field} = {v} is outside the accepted range {accepted}",
            path.display()
        );
    }
    Ok(())
}

/// Reads and validates `MICS.toml`.
pub fn read_mics(path: &Path) -> Result<Mics> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: MicsFile = toml::from_str(&text)
        .with_context(|| format!("{}: not a valid microphone file", path.display()))?;
    let hd = file.hardware_delay_s;
    check_finite(path, "hardware_delay_s", hd, "(-1, 1) s", |v| v.abs() < 1.0)?;
    check_finite(path, "tof_std_s", file.tof_std_s, "(0, 1) s", |v| {
        v > 0.0 && v < 1.0
    })?;
    let given = [
        file.sound_speed_m_per_s.is_some(),
        file.temperature_c.is_some(),
        file.inverse_speed.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        bail!(
            "{}: give exactly one of sound_speed_m_per_s, temperature_c or [inverse_speed]",
            path.display()
        );
    }
    let model = if let Some(c) = file.sound_speed_m_per_s {
        check_finite(path, "sound_speed_m_per_s", c, "(0, 10000) m/s", |v| {
            v > 0.0 && v < 1e4
        })?;
        TofModel::ConstantSpeed {
            sound_speed_m_per_s: c,
            hardware_delay_s: hd,
        }
    } else if let Some(t) = file.temperature_c {
        check_finite(path, "temperature_c", t, "(-273, 1000) degC", |v| {
            v > -273.0 && v < 1000.0
        })?;
        TofModel::ConstantSpeed {
            sound_speed_m_per_s: sound_speed_from_temperature(t)?,
            hardware_delay_s: hd,
        }
    } else {
        let s = file.inverse_speed.as_ref().expect("checked above");
        check_finite(
            path,
            "inverse_speed.n_r_s_per_m",
            s.n_r_s_per_m,
            "(0, 1) s/m",
            |v| v > 0.0 && v < 1.0,
        )?;
        check_finite(
            path,
            "inverse_speed.n_grad_s_per_m2",
            s.n_grad_s_per_m2,
            "(-1e-3, 1e-3) s/m^2",
            |v| v.abs() < 1e-3,
        )?;
        for (k, v) in s.reference_m.iter().enumerate() {
            check_finite(
                path,
                &format!("inverse_speed.reference_m[{k}]"),
                *v,
                "finite m",
                |_| true,
            )?;
        }
        TofModel::InverseSpeed {
            model: InverseSpeedModel {
                reference_m: Point3::from(s.reference_m),
                n_r_s_per_m: s.n_r_s_per_m,
                n_grad_s_per_m2: s.n_grad_s_per_m2,
            },
            hardware_delay_s: hd,
        }
    };
    if file.microphone.len() < 3 {
        bail!(
            "{}: {} [[microphone]] entries, at least 3 required",
            path.display(),
            file.microphone.len()
        );
    }
    let mut seen = HashSet::new();
    let mut mics = Mics {
        names: vec![],
        positions_m: vec![],
        sigmas_s: vec![],
        model,
    };
    for (i, m) in file.microphone.iter().enumerate() {
        let n = m.name.trim();
        if n.is_empty() || !seen.insert(n.to_string()) {
            bail!(
                "{}: microphone {} has an empty or duplicate name {:?}",
                path.display(),
                i + 1,
                m.name
            );
        }
        for (k, v) in m.position_m.iter().enumerate() {
            check_finite(
                path,
                &format!("microphone {n:?} position_m[{k}]"),
                *v,
                "finite m",
                |_| true,
            )?;
        }
        let s = m.tof_std_s.unwrap_or(file.tof_std_s);
        check_finite(
            path,
            &format!("microphone {n:?} tof_std_s"),
            s,
            "(0, 1) s",
            |v| v > 0.0 && v < 1.0,
        )?;
        mics.names.push(n.to_string());
        mics.positions_m.push(Point3::from(m.position_m));
        mics.sigmas_s.push(s);
    }
    Ok(mics)
}

/// Parses one TOF cell: empty is missing; else seconds in [0, 1).
pub fn parse_tof_cell(path: &Path, line: u64, column: &str, cell: &str) -> Result<Option<f64>> {
    let c = cell.trim();
    if c.is_empty() {
        return Ok(None);
    }
    let v: f64 = c.parse().map_err(|_| {
        anyhow::anyhow!("{}: line {line}, column {column}: {c:?} is not a number (a TOF in seconds in [0, 1), or empty for missing)", path.display())
    })?;
    if !v.is_finite() || !(0.0..1.0).contains(&v) {
        bail!(
            "{}: line {line}, column {column}: TOF {v} s is outside the accepted range [0, 1) s",
            path.display()
        );
    }
    Ok(Some(v))
}

/// Writes `contents` to `path` atomically: a temporary file in the same directory, then rename.
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(contents)
            .with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all()
            .with_context(|| format!("syncing {}", tmp.display()))?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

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

/// Runs the subcommand.
pub fn run(args: LocateArgs) -> Result<()> {
    let mics = read_mics(&args.mics)?;
    let mut prior = match &args.prior {
        Some(t) => {
            let v = parse_vector(t, 3, "--prior")?;
            Some(Point3::new(v[0], v[1], v[2]))
        }
        None => None,
    };
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(false)
        .from_path(&args.tof)
        .with_context(|| format!("reading {}", args.tof.display()))?;
    let headers = reader
        .headers()
        .with_context(|| format!("{}: reading the header line", args.tof.display()))?
        .clone();
    if headers.len() < 2 {
        bail!(
            "{}: line 1: need a time column and at least one microphone column, got {} column(s)",
            args.tof.display(),
            headers.len()
        );
    }
    // column j (>= 1) -> microphone index
    let mut column_mic = Vec::with_capacity(headers.len() - 1);
    let mut used = HashSet::new();
    for (j, h) in headers.iter().enumerate().skip(1) {
        let Some(i) = mics.names.iter().position(|n| n == h) else {
            bail!(
                "{}: line 1, column {}: {h:?} is not a microphone of {} (known: {})",
                args.tof.display(),
                j + 1,
                args.mics.display(),
                mics.names.join(", ")
            );
        };
        if !used.insert(i) {
            bail!(
                "{}: line 1, column {}: microphone {h:?} appears twice",
                args.tof.display(),
                j + 1
            );
        }
        column_mic.push(i);
    }
    let mut out = csv::Writer::from_writer(Vec::new());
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
        "status",
    ])?;
    let mut tofs = vec![None; mics.names.len()];
    let options = NlsOptions::default();
    let (mut ok, mut failed) = (0usize, 0usize);
    for record in reader.records() {
        let record = record.with_context(|| format!("{}: malformed CSV", args.tof.display()))?;
        let line = record.position().map_or(0, |p| p.line());
        let time_cell = record.get(0).unwrap_or("");
        let time: f64 = time_cell
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .with_context(|| {
                format!(
                    "{}: line {line}, column {}: {time_cell:?} is not a finite time in seconds",
                    args.tof.display(),
                    &headers[0]
                )
            })?;
        tofs.iter_mut().for_each(|t| *t = None);
        for (j, &i) in column_mic.iter().enumerate() {
            tofs[i] = parse_tof_cell(
                &args.tof,
                line,
                &headers[j + 1],
                record.get(j + 1).unwrap_or(""),
            )?;
        }
        let n = tofs.iter().filter(|t| t.is_some()).count();
        let t = format!("{time}");
        match locate(
            &mics.positions_m,
            &tofs,
            &mics.sigmas_s,
            &mics.model,
            prior,
            &options,
        ) {
            Ok(fix) => {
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
                row.push("ok".into());
                out.write_record(&row)?;
                prior = Some(p);
                ok += 1;
            }
            Err(e) => {
                let mut row = vec![t];
                row.extend(std::iter::repeat_n(String::new(), 9));
                row.push(n.to_string());
                row.push(String::new());
                row.push(status_of(&e).into());
                out.write_record(&row)?;
                eprintln!("{}: line {line}: no fix: {e}", args.tof.display());
                failed += 1;
            }
        }
    }
    let bytes = out.into_inner().context("finishing the CSV output")?;
    match &args.out {
        Some(path) => {
            write_atomically(path, &bytes)
                .with_context(|| format!("writing --out {}", path.display()))?;
            eprintln!(
                "{ok} fixes, {failed} rows without a fix -> {}",
                path.display()
            );
        }
        None => std::io::stdout()
            .write_all(&bytes)
            .context("writing to standard output")?,
    }
    Ok(())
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
        assert!(e.contains("line"), "{e}");
    }

    #[test]
    fn tof_cells() {
        let p = Path::new("t.csv");
        assert_eq!(parse_tof_cell(p, 3, "M1", "").unwrap(), None);
        assert_eq!(parse_tof_cell(p, 3, "M1", " 1e-3 ").unwrap(), Some(1e-3));
        let e = parse_tof_cell(p, 3, "M1", "x").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("M1"), "{e}");
        assert!(parse_tof_cell(p, 3, "M1", "2").is_err());
        assert!(parse_tof_cell(p, 3, "M1", "NaN").is_err());
        assert!(parse_tof_cell(p, 3, "M1", "-1e-3").is_err());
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
        let leftovers = std::fs::read_dir(out.parent().unwrap())
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .contains(".tmp-")
            })
            .count();
        assert_eq!(leftovers, 0);
    }
}
