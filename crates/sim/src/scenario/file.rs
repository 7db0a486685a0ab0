//! Reading a scenario file: the top-level fields, the robot, and each section by its own
//! reader; every error located (file, line, column, field, accepted range).

use ultrapose_input::TomlText;
use ultrapose_kinematics::{Configuration, Puma600, Robot, RobotDescription};

use crate::error::Result;

use super::controller::parse_controller;
use super::fields::Ctx;
use super::raw::RawScenario;
use super::robot::{parse_errors, parse_rigid_body, parse_uncertainty};
use super::sensor::parse_sensor;
use super::trajectory::parse_trajectory;
use super::{MAX_DURATION_S, Scenario};

impl Scenario {
    /// Parses and validates a scenario. `load` reads files the scenario refers to (waypoint
    /// CSVs) by the name written in the scenario; the library does no I/O itself.
    ///
    /// # Errors
    /// [`SimError::InvalidFile`](crate::SimError::InvalidFile) naming `source_name`, line, column, field and the accepted
    /// range for every syntax error, unknown field, missing field and out-of-range value.
    pub fn from_toml_str(
        text: &str,
        source_name: &str,
        load: &dyn Fn(&str) -> std::result::Result<String, String>,
    ) -> Result<Self> {
        let ctx = Ctx(TomlText::new(text, source_name));
        let raw: RawScenario = ctx.0.parse()?;
        let duration_s = ctx.positive(
            &Some(raw.duration_s.clone()),
            "duration_s",
            0.0,
            MAX_DURATION_S,
            "s",
        )?;
        let robot = raw.robot.as_ref();
        if let Some(model) = robot.and_then(|r| r.model.as_ref())
            && model.get_ref() != "puma600"
        {
            return Err(ctx.err(
                Some(model.span()),
                "robot.model",
                format!(
                    "unknown model {:?}; accepted: \"puma600\" (or robot.file = a puma600 robot file)",
                    model.get_ref()
                ),
            ));
        }
        // The nominal robot: App. B, or a robot file (its own geometry, limits and errors).
        let (nominal, file_truth) = match robot.and_then(|r| r.file.as_ref()) {
            None => (Puma600::nominal(), None),
            Some(file) => {
                if robot.is_some_and(|r| r.model.is_some()) {
                    return Err(ctx.err(
                        Some(file.span()),
                        "robot.file",
                        "give robot.model or robot.file, not both",
                    ));
                }
                let text = load(file.get_ref()).map_err(|e| {
                    ctx.err(
                        Some(file.span()),
                        "robot.file",
                        format!("cannot read {:?}: {e}", file.get_ref()),
                    )
                })?;
                let description = RobotDescription::from_toml_str(&text, file.get_ref())
                    .map_err(|e| ctx.err(Some(file.span()), "robot.file", e.to_string()))?;
                match (description.nominal, description.truth) {
                    (Robot::Puma600(n), Robot::Puma600(t)) => (n, Some(t)),
                    _ => {
                        return Err(ctx.err(
                            Some(file.span()),
                            "robot.file",
                            "the closed-loop simulation models the PUMA 600 positioning arm only (its closed-form inverse kinematics in four configurations, the joint loop and U1 of its three joints, the rigid-body plant of the PUMA 560), so this takes a kind = \"puma600\" robot file or model = \"puma600\"; a URDF or DH robot works with the kinematics, the robot calibration's solve and a tracking run's joints log",
                        ));
                    }
                }
            }
        };
        let configuration = match raw.robot.as_ref().and_then(|r| r.configuration.as_ref()) {
            None => Configuration::LEFT_UP,
            Some(c) => c
                .get_ref()
                .parse()
                .map_err(|e: String| ctx.err(Some(c.span()), "robot.configuration", e))?,
        };
        let truth = match (
            file_truth,
            robot.is_some_and(|r| r.errors.is_some() || r.error_params.is_some()),
        ) {
            (Some(t), false) => t,
            (_, _) => nominal.with_errors(&parse_errors(&ctx, robot)?),
        };
        let controller = parse_controller(&ctx, raw.controller.as_ref())?;
        let sensor = parse_sensor(
            &ctx,
            raw.sensor.as_ref(),
            controller.design.sample_period_s(),
            duration_s,
        )?;
        let uncertainty = parse_uncertainty(&ctx, raw.uncertainty.as_ref())?;
        let rigid_body = parse_rigid_body(&ctx, robot, raw.uncertainty.as_ref())?;
        let trajectory = parse_trajectory(&ctx, &raw.trajectory, load)?;
        let record_every_substeps = ctx.int(
            &raw.output
                .as_ref()
                .and_then(|o| o.record_every_substeps.clone()),
            "output.record_every_substeps",
            1,
            1,
            100_000,
        )?;
        Ok(Self {
            name: raw.name.unwrap_or_else(|| source_name.to_string()),
            description: raw.description.unwrap_or_default(),
            duration_s,
            nominal,
            truth,
            configuration,
            controller,
            uncertainty,
            rigid_body,
            trajectory,
            record_every_substeps,
            sensor,
            seed: raw.seed.as_ref().map_or(Ok(1), |v| {
                u64::try_from(*v.get_ref()).map_err(|_| {
                    ctx.err(
                        Some(v.span()),
                        "seed",
                        format!(
                            "{} is outside the accepted range [0, {}]",
                            v.get_ref(),
                            i64::MAX
                        ),
                    )
                })
            })?,
        })
    }
}
