//! `ultrapose covariance-analysis`: the covariance analysis of the linearized estimator
//! (thesis Sec. 8.3.2) and the sensor-fusion margin times of Sec. 8.3.3 (Fig. 8.12).

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use serde::Serialize;
use ultrapose_estimation::covariance::{
    CovarianceAnalysisConfig, FUSION_MARGIN_STD_M, FixKind, fusion_curve, optimal, suboptimal,
};

use crate::output::print_json;

/// Test trajectory (sets the kinematic error frequency f_s).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum TrajectoryName {
    /// TC1, 0.02 Hz.
    Tc1,
    /// TC2, 0.004 Hz.
    Tc2,
    /// TC3, 0.02 Hz (same frequency as TC1).
    Tc3,
    /// TC4, 0.1 Hz.
    Tc4,
}

impl TrajectoryName {
    fn name(self) -> &'static str {
        match self {
            TrajectoryName::Tc1 => "tc1",
            TrajectoryName::Tc2 => "tc2",
            TrajectoryName::Tc3 => "tc3",
            TrajectoryName::Tc4 => "tc4",
        }
    }
}

/// Arguments of `ultrapose covariance-analysis`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    ultrapose covariance-analysis --trajectory tc1\n  \
    ultrapose covariance-analysis --trajectory tc1 --qa-scale 10 --json\n  \
    ultrapose covariance-analysis --trajectory tc2 --optimal\n  \
    ultrapose covariance-analysis --trajectory tc1 --fusion --json\n\n\
    Static sender at the circle centre, axes decoupled, 3rd-order noise, kinematic error\n\
    acceleration from a 2nd-order model with a 30 dB peak at the trajectory frequency\n\
    (RMS of a 2 mm sinusoid). The filter's q_a is the RMS rule times --qa-scale.\n\
    Thesis: TC1 0.11 mm, TC2 0.095 mm, TC4 0.11 mm, q_a 10x 0.10 mm, noise 0.2 mm -> 0.23 mm.")]
pub struct CovarianceAnalysisArgs {
    /// Test trajectory.
    #[arg(long, value_enum)]
    trajectory: TrajectoryName,
    /// Factor on the filter's q_a relative to the RMS rule (> 0).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    qa_scale: f64,
    /// STD of the time-correlated measurement noise, mm (> 0).
    #[arg(long, default_value_t = 0.1, allow_hyphen_values = true)]
    noise_std_mm: f64,
    /// Also the full-state optimal Kalman filter.
    #[arg(long)]
    optimal: bool,
    /// Also the fusion margin times (Fig. 8.12): time until the error STD exceeds 0.033 mm
    /// after an exact fix of the position ('B') or of position and velocity ('A').
    #[arg(long)]
    fusion: bool,
    /// Horizon of the fusion curves, s: (0, 10000] (at most 500000 filter samples of 20 ms).
    #[arg(long, default_value_t = 200.0, allow_hyphen_values = true)]
    fusion_horizon_s: f64,
    /// Print JSON: {"std_mm": [x, y, z], ...}.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct FusionJson {
    /// Margin after an exact position fix, s (null: not reached within the horizon).
    position_only_s: Option<f64>,
    /// Margin after an exact position and velocity fix, s.
    position_and_velocity_s: Option<f64>,
    threshold_mm: f64,
}

#[derive(Serialize)]
struct Output {
    trajectory: &'static str,
    trajectory_frequency_hz: f64,
    /// Suboptimal (double integrator) filter: STD of the estimation error per axis, mm.
    std_mm: [f64; 3],
    /// What the filter itself believes, mm.
    filter_reported_std_mm: f64,
    qa_m2_per_s3: f64,
    qa_scale: f64,
    noise_std_mm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    optimal_std_mm: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fusion: Option<FusionJson>,
}

/// Runs the command.
pub fn run(args: CovarianceAnalysisArgs) -> Result<()> {
    let json = args.json;
    let out = compute(&args)?;
    if json {
        return print_json(&out);
    }
    print_text(&out)?;
    Ok(())
}

fn compute(args: &CovarianceAnalysisArgs) -> Result<Output> {
    let mut c = CovarianceAnalysisConfig::for_trajectory(args.trajectory.name())?;
    c.qa_scale = args.qa_scale;
    c.noise_std_m = args.noise_std_mm * 1e-3;
    let sub = suboptimal(&c).context("suboptimal filter (--qa-scale, --noise-std-mm)")?;
    let s = sub.std_m * 1e3;
    let optimal_std_mm = if args.optimal {
        let o = optimal(&c).context("optimal filter")?.std_m * 1e3;
        Some([o; 3])
    } else {
        None
    };
    let fusion = if args.fusion {
        let margin = |kind| -> Result<Option<f64>> {
            Ok(
                fusion_curve(&c, kind, FUSION_MARGIN_STD_M, args.fusion_horizon_s)
                    .context("fusion margins (--fusion-horizon-s)")?
                    .margin_s,
            )
        };
        Some(FusionJson {
            position_only_s: margin(FixKind::Position)?,
            position_and_velocity_s: margin(FixKind::PositionAndVelocity)?,
            threshold_mm: FUSION_MARGIN_STD_M * 1e3,
        })
    } else {
        None
    };
    let out = Output {
        trajectory: args.trajectory.name(),
        trajectory_frequency_hz: c.trajectory_frequency_hz,
        std_mm: [s; 3],
        filter_reported_std_mm: sub.filter_reported_std_m * 1e3,
        qa_m2_per_s3: sub.qa_m2_per_s3,
        qa_scale: c.qa_scale,
        noise_std_mm: args.noise_std_mm,
        optimal_std_mm,
        fusion,
    };
    Ok(out)
}

fn print_text(out: &Output) -> Result<()> {
    let s = out.std_mm[0];
    outln!(
        "{} ({} Hz), q_a = {:.3e} m^2/s^3 (scale {}), noise {} mm",
        out.trajectory,
        out.trajectory_frequency_hz,
        out.qa_m2_per_s3,
        out.qa_scale,
        out.noise_std_mm
    )?;
    outln!(
        "suboptimal filter: estimation error STD {:.4} mm per axis (the filter believes {:.4} mm)",
        s,
        out.filter_reported_std_mm
    )?;
    if let Some(o) = out.optimal_std_mm {
        outln!(
            "optimal filter:    estimation error STD {:.4} mm per axis",
            o[0]
        )?;
    }
    if let Some(f) = &out.fusion {
        let show = |v: Option<f64>| v.map_or("not reached".to_string(), |t| format!("{t:.2} s"));
        outln!(
            "fusion margin (STD < {} mm): position fix {}, position and velocity fix {}",
            f.threshold_mm,
            show(f.position_only_s),
            show(f.position_and_velocity_s)
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: CovarianceAnalysisArgs,
    }

    fn parse(line: &str) -> CovarianceAnalysisArgs {
        Cli::try_parse_from(std::iter::once("x").chain(line.split_whitespace()))
            .unwrap()
            .args
    }

    #[test]
    fn tc1_with_fusion_and_optimal() {
        // thesis Sec. 8.3.2: TC1 0.11 mm (20 %); Sec. 8.3.3: margins of seconds.
        let out = compute(&parse("--trajectory tc1 --fusion --optimal")).unwrap();
        assert!((out.std_mm[0] / 0.11 - 1.0).abs() < 0.2);
        assert_eq!(out.std_mm[0], out.std_mm[2]);
        let f = out.fusion.unwrap();
        assert!(f.position_and_velocity_s.unwrap() > f.position_only_s.unwrap());
        assert!(out.optimal_std_mm.unwrap()[0] <= out.std_mm[0]);
        let json = serde_json::to_value(compute(&parse("--trajectory tc4")).unwrap()).unwrap();
        assert_eq!(json["std_mm"].as_array().unwrap().len(), 3);
        assert!(json.get("fusion").is_none());
    }

    #[test]
    fn bad_values_are_errors() {
        assert!(compute(&parse("--trajectory tc1 --qa-scale -1")).is_err());
        assert!(compute(&parse("--trajectory tc1 --noise-std-mm 0")).is_err());
        assert!(compute(&parse("--trajectory tc1 --fusion --fusion-horizon-s -1")).is_err());
        let e = format!(
            "{:#}",
            compute(&parse("--trajectory tc1 --fusion --fusion-horizon-s 1e9"))
                .err()
                .unwrap()
        );
        assert!(
            e.contains("--fusion-horizon-s") && e.contains("10000"),
            "{e}"
        );
        assert!(
            Cli::try_parse_from(["x", "--trajectory", "tc9"]).is_err(),
            "unknown trajectory"
        );
    }
}
