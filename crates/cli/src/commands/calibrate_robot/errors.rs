//! The `--errors` option of `ultrapose calibrate-robot simulate`: the simulated robot's
//! kinematic errors, as names (`kp1`, `kp2`, `none`), numbers or `NAME=VALUE` pairs (mm for
//! a length, deg for an angle), turned into its error parameters in SI units (m, rad).

use anyhow::{Context, Result, bail};
use ultrapose_installation::robot_calibration::CalibrationRobot;
use ultrapose_kinematics::KinematicErrorParams;
use ultrapose_kinematics::calibration::ParameterKind;

use crate::output::parse_vector;

fn parse_errors(text: &str) -> Result<KinematicErrorParams> {
    Ok(match text {
        "kp1" => KinematicErrorParams::kp1(),
        "kp2" => KinematicErrorParams::kp2(),
        "none" => KinematicErrorParams::NONE,
        other if !other.contains(',') && other.parse::<f64>().is_err() => bail!(
            "--errors {other:?} is not kp1, kp2, none or six comma-separated numbers p1..p6 \
             (mm, deg){}",
            ultrapose_input::did_you_mean(other, ["kp1", "kp2", "none"])
        ),
        other => {
            let v = parse_vector(other, 6, "--errors (kp1, kp2, none or p1..p6 in mm/deg)")?;
            for (i, x) in v.iter().enumerate() {
                let (lim, unit) = if i < 3 { (50.0, "mm") } else { (5.0, "deg") };
                super::plan::check_range(&format!("--errors p{}", i + 1), *x, -lim, lim, unit)?;
            }
            KinematicErrorParams::from_table(v[0], v[1], v[2], v[3], v[4], v[5])
        }
    })
}

/// Largest |error| of `--errors`: 50 mm for a length, 5 deg for an angle.
fn check_error(name: &str, v: f64, kind: ParameterKind) -> Result<()> {
    let (lim, unit) = match kind {
        ParameterKind::Length => (50.0, "mm"),
        ParameterKind::Angle => (5.0, "deg"),
    };
    super::plan::check_range(&format!("--errors {name}"), v, -lim, lim, unit)
}

/// The error parameters of `--errors` for `robot`, SI (m, rad), in the order of its model.
pub(super) fn robot_errors(text: Option<&str>, robot: &CalibrationRobot) -> Result<Vec<f64>> {
    if let CalibrationRobot::Puma600(_) = robot {
        return Ok(parse_errors(text.unwrap_or("kp1"))?.as_array().to_vec());
    }
    let model = robot.model();
    let params = model.parameters();
    let si = |v: f64, kind: ParameterKind| match kind {
        ParameterKind::Length => v * 1e-3,
        ParameterKind::Angle => v.to_radians(),
    };
    let mut out = vec![0.0; params.len()];
    let text = text.unwrap_or("none");
    if text == "none" {
        return Ok(out);
    }
    if text.contains('=') {
        for pair in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((name, value)) = pair.split_once('=') else {
                bail!("--errors {pair:?} is not NAME=VALUE (mm for a length, deg for an angle)");
            };
            let name = name.trim();
            let Some(i) = params.iter().position(|p| p.name == name) else {
                bail!(
                    "--errors: the robot has no error parameter {name:?}{} (`plan --robot FILE \
                     --json` lists them)",
                    ultrapose_input::did_you_mean(name, params.iter().map(|p| p.name.as_str()))
                );
            };
            let v: f64 = value
                .trim()
                .parse()
                .with_context(|| format!("--errors {name}={value}: not a number"))?;
            check_error(name, v, params[i].kind)?;
            out[i] = si(v, params[i].kind);
        }
        return Ok(out);
    }
    let what = format!(
        "--errors (none, NAME=VALUE pairs or the robot's {} error parameters in mm/deg)",
        params.len()
    );
    let v = parse_vector(text, params.len(), &what)?;
    for ((o, x), p) in out.iter_mut().zip(&v).zip(params) {
        check_error(&p.name, *x, p.kind)?;
        *o = si(*x, p.kind);
    }
    Ok(out)
}
