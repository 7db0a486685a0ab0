//! What a calibration plan of any robot promises (thesis Sec. 7.3 beyond the PUMA 600): the
//! predicted standard deviation of each error parameter the plan's poses identify, and the
//! parameters they do not ([`RobotPlanReport`]; `Display`: what `calibrate-robot plan
//! --robot FILE` prints, `Serialize`: its JSON). The PUMA 600's report is [`PlanReport`].
//!
//! [`PlanReport`]: super::PlanReport

use std::fmt;

use serde::Serialize;
use ultrapose_kinematics::KinematicsError;
use ultrapose_kinematics::calibration::{
    CalibrationModel, CalibrationOptions, Parameter, ParameterKind,
};
use ultrapose_sim::SimError;
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationRobot, RobotPlan, SensorLayout,
};

use crate::error::Result;

/// A plan of any robot with the predicted standard deviation of each error parameter of
/// [`CalibrationRobot::model`] its poses identify under the sensor's noise model.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotPlanReport {
    /// The plan.
    pub plan: RobotPlan,
    /// The robot's error parameters, in the order of its parameter vector.
    pub parameters: Vec<Parameter>,
    /// The predicted sd of each parameter (m for a length, rad for an angle); `None` for one
    /// the poses cannot identify from tool positions (a fit that fixes the unidentifiable
    /// ones at 0 fixes it).
    pub predicted_std: Vec<Option<f64>>,
}

impl RobotPlanReport {
    /// The report of `plan` for the nominal `robot` and the sensor `layout` used with
    /// `handling`: the dwell covariance of each pose stacked into `(sum J^T C^-1 J)^-1`
    /// ([`RobotPlan::predicted_covariance`]) over the parameters the poses identify.
    ///
    /// # Errors
    /// An invalid plan, poses out of the limits or the sensor's range.
    pub fn new(
        robot: &CalibrationRobot,
        layout: &SensorLayout,
        plan: RobotPlan,
        handling: AtmosphereHandling,
    ) -> Result<Self> {
        let model = robot.model();
        let parameters = model.parameters().to_vec();
        let options = CalibrationOptions::default();
        let mut free: Vec<usize> = (0..parameters.len()).collect();
        // At most two rounds: the first names what the poses cannot identify; the rest is
        // identifiable on its own (a second refusal is reported as an error).
        for _ in 0..2 {
            let subset = Subset {
                model: model.as_ref(),
                free: &free,
                parameters: free.iter().map(|&i| parameters[i].clone()).collect(),
            };
            match plan.predicted_covariance(robot, &subset, layout, handling, &options) {
                Ok(cov) => {
                    let mut predicted_std = vec![None; parameters.len()];
                    for (k, &i) in free.iter().enumerate() {
                        predicted_std[i] = Some(cov[(k, k)].max(0.0).sqrt());
                    }
                    return Ok(Self {
                        plan,
                        parameters,
                        predicted_std,
                    });
                }
                Err(SimError::Calibration(KinematicsError::Unidentifiable {
                    parameters: names,
                    ..
                })) if free.len() > names.len() => {
                    free.retain(|&i| !names.contains(&parameters[i].name));
                }
                Err(e) => return Err(e.into()),
            }
        }
        Err(SimError::Calibration(KinematicsError::InvalidParameter {
            field: "parameters".into(),
            message: "the plan's poses identify no stable set of error parameters".into(),
        })
        .into())
    }

    /// The number of parameters the poses identify.
    pub fn identified(&self) -> usize {
        self.predicted_std.iter().flatten().count()
    }
}

/// The parameters `free` of `model`, the others held at 0.
struct Subset<'a> {
    model: &'a dyn CalibrationModel,
    free: &'a [usize],
    parameters: Vec<Parameter>,
}

impl CalibrationModel for Subset<'_> {
    fn parameters(&self) -> &[Parameter] {
        &self.parameters
    }

    fn joint_count(&self) -> usize {
        self.model.joint_count()
    }

    fn evaluate(
        &self,
        params: &[f64],
        q: &[f64],
        jacobian: Option<&mut nalgebra::Matrix3xX<f64>>,
    ) -> ultrapose_kinematics::Result<nalgebra::Point3<f64>> {
        let n = self.model.parameters().len();
        if params.len() != self.free.len() {
            return Err(KinematicsError::InvalidParameter {
                field: "params".into(),
                message: format!("expected {} values, got {}", self.free.len(), params.len()),
            });
        }
        let mut full = vec![0.0; n];
        for (&i, &v) in self.free.iter().zip(params) {
            full[i] = v;
        }
        let Some(jac) = jacobian else {
            return self.model.evaluate(&full, q, None);
        };
        let mut full_jac = nalgebra::Matrix3xX::zeros(n);
        let y = self.model.evaluate(&full, q, Some(&mut full_jac))?;
        for (k, &i) in self.free.iter().enumerate() {
            jac.set_column(k, &full_jac.column(i));
        }
        Ok(y)
    }
}

/// A parameter's sd in the unit the text shows: mm for a length, deg for an angle.
fn shown(kind: ParameterKind, v: f64) -> (f64, &'static str) {
    match kind {
        ParameterKind::Length => (v * 1e3, "mm"),
        ParameterKind::Angle => (v.to_degrees(), "deg"),
    }
}

impl fmt::Display for RobotPlanReport {
    /// The plan's size and time, the predicted sd of each identified parameter (mm, deg),
    /// and the parameters the poses do not identify.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let plan = &self.plan;
        writeln!(
            f,
            "{} poses x {} s stand-still ({} s in all)",
            plan.poses.len(),
            plan.dwell_s,
            plan.total_time_s()
        )?;
        writeln!(
            f,
            "predicted sd of the {} of {} error parameters these poses identify:",
            self.identified(),
            self.parameters.len()
        )?;
        for (p, sd) in self.parameters.iter().zip(&self.predicted_std) {
            if let Some(sd) = sd {
                let (v, unit) = shown(p.kind, *sd);
                writeln!(f, "  {:<18} {v:.5} {unit}", p.name)?;
            }
        }
        let fixed: Vec<&str> = self
            .parameters
            .iter()
            .zip(&self.predicted_std)
            .filter(|(_, sd)| sd.is_none())
            .map(|(p, _)| p.name.as_str())
            .collect();
        if !fixed.is_empty() {
            writeln!(
                f,
                "not identifiable from tool positions at these poses (a fit holds them at 0): {}",
                fixed.join(", ")
            )?;
        }
        Ok(())
    }
}

impl Serialize for RobotPlanReport {
    /// `plan` (poses and timing), `total_time_s` and `parameters`: each with `name`, `kind`
    /// (`length` or `angle`) and `predicted_std` (m or rad; null when not identifiable).
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Param<'a> {
            name: &'a str,
            kind: &'static str,
            predicted_std: Option<f64>,
        }
        #[derive(Serialize)]
        struct Out<'a> {
            plan: &'a RobotPlan,
            total_time_s: f64,
            parameters: Vec<Param<'a>>,
        }
        Out {
            plan: &self.plan,
            total_time_s: self.plan.total_time_s(),
            parameters: self
                .parameters
                .iter()
                .zip(&self.predicted_std)
                .map(|(p, sd)| Param {
                    name: &p.name,
                    kind: match p.kind {
                        ParameterKind::Length => "length",
                        ParameterKind::Angle => "angle",
                    },
                    predicted_std: *sd,
                })
                .collect(),
        }
        .serialize(s)
    }
}
