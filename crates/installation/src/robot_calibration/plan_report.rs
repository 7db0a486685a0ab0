//! What a calibration plan promises (thesis Sec. 7.3): a plan with its predicted parameter
//! standard deviations ([`PlanReport`]), and the accuracy / time trade-off of spread plans
//! with the cheapest one meeting a target ([`DesignReport`]), each with `Display` (what
//! `calibrate-robot plan` prints) and `Serialize` (its JSON).

use std::fmt;

use serde::Serialize;
use ultrapose_kinematics::Puma600;
use ultrapose_sim::robot_calibration::{
    AtmosphereHandling, CalibrationPlan, DesignPoint, SensorLayout, SpreadOptions, cheapest_design,
    design_study, predicted_parameter_std,
};

use crate::error::Result;

/// A PUMA 600 plan with the standard deviations of p1..p6 (Table 8.2) it would give.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanReport {
    /// The plan.
    pub plan: CalibrationPlan,
    /// Predicted standard deviations of p1..p6: m, m, m, rad, rad, rad.
    pub predicted_std: [f64; 6],
    /// Whether the plan is saved (else the text says how to save it).
    pub saved: bool,
}

impl PlanReport {
    /// The report of `plan` for the nominal PUMA 600 `nominal` and the sensor `layout` used
    /// with `handling` ([`predicted_parameter_std`]).
    ///
    /// # Errors
    /// An invalid plan, poses out of the limits or the sensor's range, unidentifiable
    /// parameters.
    pub fn new(
        nominal: &Puma600,
        layout: &SensorLayout,
        plan: CalibrationPlan,
        handling: AtmosphereHandling,
    ) -> Result<Self> {
        let predicted_std = predicted_parameter_std(nominal, layout, &plan, handling)?;
        Ok(Self {
            plan,
            predicted_std,
            saved: false,
        })
    }
}

impl fmt::Display for PlanReport {
    /// The plan's size and time, the predicted sd of p1..p3 (mm) and p4..p6 (deg), and a
    /// hint to save the poses when they are not.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (plan, std) = (&self.plan, &self.predicted_std);
        writeln!(
            f,
            "{} poses x {} s stand-still ({} s in all)",
            plan.poses.len(),
            plan.dwell_s,
            plan.total_time_s()
        )?;
        writeln!(
            f,
            "predicted sd: p1..p3 {:.4} {:.4} {:.4} mm, p4..p6 {:.5} {:.5} {:.5} deg",
            std[0] * 1e3,
            std[1] * 1e3,
            std[2] * 1e3,
            std[3].to_degrees(),
            std[4].to_degrees(),
            std[5].to_degrees()
        )?;
        if !self.saved {
            writeln!(
                f,
                "(the poses are not saved: write the plan file (PlanFile::to_text) to keep them)"
            )?;
        }
        Ok(())
    }
}

#[derive(Serialize)]
struct Std6 {
    p1_m: f64,
    p2_m: f64,
    p3_m: f64,
    p4_rad: f64,
    p5_rad: f64,
    p6_rad: f64,
}

impl Serialize for PlanReport {
    /// `plan` (poses and timing), `total_time_s`, `predicted_std` (`p1_m` ... `p6_rad`).
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Out<'a> {
            plan: &'a CalibrationPlan,
            total_time_s: f64,
            predicted_std: Std6,
        }
        let p = self.predicted_std;
        Out {
            plan: &self.plan,
            total_time_s: self.plan.total_time_s(),
            predicted_std: Std6 {
                p1_m: p[0],
                p2_m: p[1],
                p3_m: p[2],
                p4_rad: p[3],
                p5_rad: p[4],
                p6_rad: p[5],
            },
        }
        .serialize(s)
    }
}

/// The pose counts of the trade-off table.
pub const DESIGN_POSE_COUNTS: [usize; 4] = [8, 12, 20, 40];
/// The stand-still times of the trade-off table, s.
pub const DESIGN_DWELLS_S: [f64; 6] = [5.0, 10.0, 20.0, 40.0, 80.0, 160.0];

/// The accuracy / time trade-off of spread PUMA 600 plans ([`design_study`] over
/// [`DESIGN_POSE_COUNTS`] x [`DESIGN_DWELLS_S`]) and the cheapest meeting the targets.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignReport {
    /// Every tabulated plan.
    pub trade_off: Vec<DesignPoint>,
    /// The largest acceptable sd of p1..p3, m.
    pub target_length_std_m: f64,
    /// The largest acceptable sd of p4..p6, rad.
    pub target_angle_std_rad: f64,
    /// The targets as the user gave them: mm and deg (for the text).
    pub targets_shown: (f64, f64),
}

impl DesignReport {
    /// The table for `nominal`, `layout` and `handling`, spread with `spread` (its timing
    /// and box), with the targets `target_length_std_mm` (mm) and `target_angle_std_deg`
    /// (deg).
    ///
    /// # Errors
    /// As [`design_study`].
    pub fn new(
        nominal: &Puma600,
        layout: &SensorLayout,
        handling: AtmosphereHandling,
        spread: &SpreadOptions,
        target_length_std_mm: f64,
        target_angle_std_deg: f64,
    ) -> Result<Self> {
        let trade_off = design_study(
            nominal,
            layout,
            handling,
            &DESIGN_POSE_COUNTS,
            &DESIGN_DWELLS_S,
            spread,
        )?;
        Ok(Self {
            trade_off,
            target_length_std_m: target_length_std_mm * 1e-3,
            target_angle_std_rad: target_angle_std_deg.to_radians(),
            targets_shown: (target_length_std_mm, target_angle_std_deg),
        })
    }

    /// The plan of shortest total time meeting both targets, if any.
    pub fn cheapest(&self) -> Option<&DesignPoint> {
        cheapest_design(
            &self.trade_off,
            self.target_length_std_m,
            self.target_angle_std_rad,
        )
    }
}

impl fmt::Display for DesignReport {
    /// The table (poses, dwell, total time, largest sd of p1..p3 in mm and of p4..p6 in
    /// deg) and the cheapest plan meeting the targets.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "poses  dwell_s  total_s  max_length_sd_mm  max_angle_sd_deg"
        )?;
        for p in &self.trade_off {
            writeln!(
                f,
                "{:5}  {:7.0}  {:7.0}  {:16.4}  {:16.5}",
                p.n_poses,
                p.dwell_s,
                p.total_time_s,
                p.max_length_std_m * 1e3,
                p.max_angle_std_rad.to_degrees()
            )?;
        }
        let (mm, deg) = self.targets_shown;
        match self.cheapest() {
            Some(p) => writeln!(
                f,
                "cheapest plan meeting {mm} mm / {deg} deg: {} poses x {} s = {} s",
                p.n_poses, p.dwell_s, p.total_time_s
            ),
            None => writeln!(
                f,
                "no tabulated plan meets {mm} mm / {deg} deg; use more poses or longer stand-stills"
            ),
        }
    }
}

impl Serialize for DesignReport {
    /// `trade_off` (every tabulated plan) and `cheapest` (null when none meets the targets).
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Out<'a> {
            trade_off: &'a [DesignPoint],
            cheapest: Option<&'a DesignPoint>,
        }
        Out {
            trade_off: &self.trade_off,
            cheapest: self.cheapest(),
        }
        .serialize(s)
    }
}
