//! The command line's one module for shared file handling: the setup files a command reads
//! (`MICS.toml` and the size limit of setup files), CSV inputs, positions given on the
//! command line, and (from [`crate::output_file`], which implements them) the guard against
//! overwriting an input, atomic writes and the `wrote PATH (SIZE)` line.
//!
//! The domain part lives in the libraries (`ultrapose_installation::description::read_mics`,
//! `ultrapose_ingest::setup`); this module adapts their errors to the command line's.
use std::path::Path;

use anyhow::{Context, Result, bail};
use nalgebra::Point3;

pub use crate::output_file::{check_not_an_input, report_written, write_atomically};
pub use ultrapose_ingest::setup::Mics;

/// The first `MAX_SETUP_FILE_BYTES + 1` bytes of a setup file: enough for the parser to
/// refuse a longer one, without reading it whole
/// (`ultrapose_installation::description::read_setup_file`).
pub fn read_setup_file(path: &Path) -> Result<Vec<u8>> {
    Ok(ultrapose_installation::description::read_setup_file(path)?)
}

/// Reads and validates `MICS.toml` (`ultrapose_installation::description::read_mics`: every
/// error names the file, the line and column of the offending value, the field and the
/// accepted range).
pub fn read_mics(path: &Path) -> Result<Mics> {
    Ok(ultrapose_installation::description::read_mics(path)?)
}

/// A position `x,y,z` given on the command line, m: three finite numbers, each within
/// +-`ultrapose_ingest::setup::MAX_POSITION_M` (a larger one is refused as looking like
/// millimetres, as in `MICS.toml`). `what` names the option.
pub fn parse_position(text: &str, what: &str) -> Result<Point3<f64>> {
    let v = crate::output::parse_vector(text, 3, what)?;
    for (i, x) in v.iter().enumerate() {
        if let Some(message) = ultrapose_ingest::setup::check_coordinate_m(*x) {
            bail!("{what}: component {} = {message}", i + 1);
        }
    }
    Ok(Point3::new(v[0], v[1], v[2]))
}

/// Opens a CSV input for an `ultrapose_ingest::setup` reader.
pub fn open_csv(path: &Path) -> Result<std::io::BufReader<std::fs::File>> {
    let f = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(std::io::BufReader::new(f))
}

/// The nominal kinematics of `--robot`: `puma600`, or a robot file (URDF or TOML).
pub fn read_robot_nominal(spec: &str) -> Result<ultrapose_kinematics::Robot> {
    if spec == "puma600" {
        return Ok(ultrapose_kinematics::Robot::Puma600(
            ultrapose_kinematics::Puma600::nominal(),
        ));
    }
    Ok(ultrapose_kinematics::RobotDescription::from_text(&read_robot_text(spec)?, spec)?.nominal)
}

/// The robot of `--robot` with its kinematic error parameters, for robot calibration:
/// `puma600`, or a robot file (a URDF as its joint chain with per-joint origin offsets, a
/// robot TOML file as its nominal model).
pub fn read_calibration_robot(
    spec: &str,
) -> Result<ultrapose_installation::robot_calibration::CalibrationRobot> {
    use ultrapose_installation::robot_calibration::CalibrationRobot;
    if spec == "puma600" {
        return Ok(CalibrationRobot::Puma600(
            ultrapose_kinematics::Puma600::nominal(),
        ));
    }
    Ok(CalibrationRobot::from_text(&read_robot_text(spec)?, spec)?)
}

/// The text of the robot file `spec` (at most `ultrapose_input::MAX_FILE_BYTES`).
fn read_robot_text(spec: &str) -> Result<String> {
    crate::output_file::read_text_file(Path::new(spec), ultrapose_input::MAX_FILE_BYTES)
        .context("reading --robot (or use --robot puma600)")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn tmp(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ultrapose-files-test-{}", std::process::id()));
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
        let e = format!(
            "{:#}",
            read_mics(Path::new("no-such-mics.toml")).unwrap_err()
        );
        assert!(e.starts_with("reading no-such-mics.toml: "), "{e}");
    }

    #[test]
    fn positions_are_metres_within_range() {
        let p = parse_position("0.5, 0.149,0", "--x").unwrap();
        assert_eq!(p, Point3::new(0.5, 0.149, 0.0));
        let e = parse_position("500,0,0", "--x").unwrap_err().to_string();
        assert!(e.starts_with("--x: component 1 = "), "{e}");
        assert!(parse_position("1,2", "--x").is_err());
    }
}
