//! `ultrapose design`: the discrete double-loop RST design of thesis Sec. 3.2.3 with its
//! robustness margins (3.13)/(3.14).

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use ultrapose_control::robustness::{U1Model, analyze, log_grid};
use ultrapose_control::{DiscreteDesignParams, design};
use ultrapose_lti::{Poly, RstController, TransferFunction};

use crate::output::print_json;

/// Arguments of `ultrapose design`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    ultrapose design\n  \
    ultrapose design --sample-period-s 0.01 --bandwidth-hz 3 --json\n  \
    ultrapose design --inner-observer-rad-s 12 --outer-observer-rad-s 30 --g-n0 0.1\n\n\
    Polynomials are printed in descending powers of z with R monic. The defaults reproduce\n\
    thesis Sec. 3.2.3 (R1b = (296.89 z^2 - 278.63 z)/(z^2 - 0.4077 z + 0.0557), ...).")]
pub struct DesignArgs {
    /// Controller sample period, s, in [0.001, 1] [default: 0.02, the thesis's 50 Hz]. The
    /// period, as `track --sample-period-s` names the data's (a scenario file's
    /// `controller.sample_rate_hz` is its inverse).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "sample_rate_flag")]
    sample_period_s: Option<f64>,
    /// The sample rate, Hz, in [1, 1000]: the older spelling of --sample-period-s.
    #[arg(long = "sample-rate-hz", hide = true, allow_hyphen_values = true)]
    sample_rate_flag: Option<f64>,
    /// The sample rate in use, Hz (from either flag; set by [`run`]).
    #[arg(skip = 50.0)]
    sample_rate_hz: f64,
    /// Natural frequency of the critically damped closed-loop poles, Hz, in (0, Nyquist).
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    bandwidth_hz: f64,
    /// Inner observer pole, rad/s, in (0, 10000]: Ao = z (z - exp(-w Ts)).
    #[arg(long, default_value_t = 8.0, allow_hyphen_values = true)]
    inner_observer_rad_s: f64,
    /// Outer observer pole, rad/s, in (0, 10000]: Ao2 = z^2 (z - exp(-w Ts)).
    #[arg(long, default_value_t = 20.0, allow_hyphen_values = true)]
    outer_observer_rad_s: f64,
    /// Gain bound of the kinematic uncertainty g(N0) for the margins, in [0, 1) (thesis: < 0.06).
    #[arg(long, default_value_t = 0.06, allow_hyphen_values = true)]
    g_n0: f64,
    /// U1 diagonal inertia factor f, in [0.1, 10] (thesis Sec. 8.1.2: 1.2).
    #[arg(long, default_value_t = 1.2, allow_hyphen_values = true)]
    u1_f: f64,
    /// U1 cross coupling g, in [-1, 1] (thesis: 0.1 for circles, 0 for TS1).
    #[arg(long, default_value_t = 0.1, allow_hyphen_values = true)]
    u1_g: f64,
    /// Print JSON: {"inner": {"r", "s", "t"}, "outer": {...}, "hm", "robustness", ...}.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct RstJson {
    r: Vec<f64>,
    s: Vec<f64>,
    t: Vec<f64>,
}

impl From<&RstController> for RstJson {
    fn from(c: &RstController) -> Self {
        RstJson {
            r: c.r.descending(),
            s: c.s.descending(),
            t: c.t.descending(),
        }
    }
}

#[derive(Serialize)]
struct TfJson {
    num: Vec<f64>,
    den: Vec<f64>,
}

impl From<&TransferFunction> for TfJson {
    fn from(g: &TransferFunction) -> Self {
        TfJson {
            num: g.num().descending(),
            den: g.den().descending(),
        }
    }
}

#[derive(Serialize)]
struct MarginJson {
    freq_hz: f64,
    lm: f64,
    h_prime: f64,
    stability_bound: f64,
    stability_margin_db: f64,
    loop_gain_db: f64,
    guaranteed_reduction_db: Option<f64>,
}

#[derive(Serialize)]
struct RobustnessJson {
    g_n0: f64,
    u1_f: f64,
    u1_g: f64,
    u1_peak_db: f64,
    u1_peak_hz: f64,
    inner_channels_stable: bool,
    robustly_stable: bool,
    worst_stability_margin_db: f64,
    worst_stability_margin_hz: f64,
    points: Vec<MarginJson>,
}

#[derive(Serialize)]
struct DesignJson {
    sample_rate_hz: f64,
    sample_period_s: f64,
    bandwidth_hz: f64,
    inner_observer_rad_s: f64,
    outer_observer_rad_s: f64,
    zc: f64,
    inner_plant: TfJson,
    inner: RstJson,
    hm: TfJson,
    outer: RstJson,
    thesis_outer_scale: f64,
    compensated_forward: TfJson,
    compensated_forward_preview_samples: usize,
    robustness: RobustnessJson,
}

/// Frequencies shown in the human-readable margin table, Hz.
const TABLE_HZ: [f64; 10] = [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0];

fn poly_str(p: &Poly) -> String {
    // Reuse the library's formatting via a transfer-function-free Display of Poly.
    format!("{p:.5}").replace(" x", " z")
}

/// Refuses a flag value outside its range (NaN included), naming the flag and the range
/// (the same ranges as a scenario's `controller` and `uncertainty` sections).
fn check_flags(args: &DesignArgs) -> Result<()> {
    // (flag, value, low, low inclusive, high, high inclusive, unit)
    let nyquist = args.sample_rate_hz / 2.0;
    let rate = match args.sample_period_s {
        Some(p) => ("--sample-period-s", p, 0.001, true, 1.0, true, " s"),
        None => (
            "--sample-rate-hz",
            args.sample_rate_hz,
            1.0,
            true,
            1000.0,
            true,
            " Hz",
        ),
    };
    let checks: [(&str, f64, f64, bool, f64, bool, &str); 7] = [
        rate,
        (
            "--bandwidth-hz",
            args.bandwidth_hz,
            ultrapose_control::discrete::min_bandwidth_hz(args.sample_rate_hz),
            true,
            nyquist,
            false,
            " Hz (below the Nyquist frequency; the lowest keeps the closed-loop poles 1e-5 from \
             z = 1)",
        ),
        (
            "--inner-observer-rad-s",
            args.inner_observer_rad_s,
            0.0,
            false,
            1e4,
            true,
            " rad/s",
        ),
        (
            "--outer-observer-rad-s",
            args.outer_observer_rad_s,
            0.0,
            false,
            1e4,
            true,
            " rad/s",
        ),
        ("--g-n0", args.g_n0, 0.0, true, 1.0, false, ""),
        ("--u1-f", args.u1_f, 0.1, true, 10.0, true, ""),
        ("--u1-g", args.u1_g, -1.0, true, 1.0, true, ""),
    ];
    // A small computed bound reads better in exponent form (rounded outward).
    let low = |v: f64| {
        if v != 0.0 && v.abs() < 1e-3 {
            let e = v.abs().log10().floor();
            let m = (v / 10f64.powf(e) * 1e3).ceil() / 1e3;
            format!("{m}e{e}")
        } else {
            format!("{v}")
        }
    };
    for (flag, v, lo, lo_in, hi, hi_in, unit) in checks {
        let above = if lo_in { v >= lo } else { v > lo };
        let below = if hi_in { v <= hi } else { v < hi };
        if !(above && below) {
            anyhow::bail!(
                "{flag} {v} is outside the accepted range {}{}, {hi}{}{unit}",
                if lo_in { "[" } else { "(" },
                low(lo),
                if hi_in { "]" } else { ")" },
            );
        }
    }
    Ok(())
}

/// Runs `ultrapose design`.
pub fn run(mut args: DesignArgs) -> Result<()> {
    args.sample_rate_hz = match (args.sample_period_s, args.sample_rate_flag) {
        (Some(p), _) => 1.0 / p,
        (None, Some(r)) => r,
        (None, None) => 50.0,
    };
    check_flags(&args)?;
    let params = DiscreteDesignParams {
        sample_rate_hz: args.sample_rate_hz,
        bandwidth_hz: args.bandwidth_hz,
        inner_observer_rad_s: args.inner_observer_rad_s,
        outer_observer_rad_s: args.outer_observer_rad_s,
    };
    let d = design(&params).context(
        "invalid design parameters (--sample-period-s, --bandwidth-hz, --inner-observer-rad-s, --outer-observer-rad-s)",
    )?;
    let u1 = U1Model {
        f: args.u1_f,
        g: args.u1_g,
        ..U1Model::default()
    };
    let grid = log_grid(0.01, params.sample_rate_hz, 400);
    let rep = analyze(&d, &u1, args.g_n0, &grid)
        .context("robustness analysis (--g-n0, --u1-f, --u1-g)")?;
    let worst = *rep.worst_stability().context("empty frequency grid")?;

    if args.json {
        let points = rep
            .points
            .iter()
            .map(|p| MarginJson {
                freq_hz: p.freq_hz,
                lm: p.lm,
                h_prime: p.h_prime,
                stability_bound: p.stability_bound,
                stability_margin_db: p.stability_margin_db,
                loop_gain_db: 20.0 * p.l0.log10(),
                guaranteed_reduction_db: p.guaranteed_reduction_db,
            })
            .collect();
        return print_json(&DesignJson {
            sample_rate_hz: params.sample_rate_hz,
            sample_period_s: params.sample_period_s(),
            bandwidth_hz: params.bandwidth_hz,
            inner_observer_rad_s: params.inner_observer_rad_s,
            outer_observer_rad_s: params.outer_observer_rad_s,
            zc: d.zc,
            inner_plant: (&d.inner_plant).into(),
            inner: (&d.inner).into(),
            hm: (&d.hm).into(),
            outer: (&d.outer).into(),
            thesis_outer_scale: d.inner_t0(),
            compensated_forward: (&d.compensated_forward()).into(),
            compensated_forward_preview_samples: d.compensated_forward_preview(),
            robustness: RobustnessJson {
                g_n0: args.g_n0,
                u1_f: u1.f,
                u1_g: u1.g,
                u1_peak_db: u1.peak_db,
                u1_peak_hz: u1.peak_hz,
                inner_channels_stable: rep.inner_channels_stable,
                robustly_stable: rep.robustly_stable(),
                worst_stability_margin_db: worst.stability_margin_db,
                worst_stability_margin_hz: worst.freq_hz,
                points,
            },
        });
    }

    let ts = params.sample_period_s();
    outln!(
        "Discrete double-loop RST design (thesis Sec. 3.2.3): Ts = {:.6} s ({} Hz), \
         closed-loop poles critically damped at {} Hz (zc = {:.5}),\nobservers {} rad/s (inner) and {} rad/s (outer).",
        ts,
        params.sample_rate_hz,
        params.bandwidth_hz,
        d.zc,
        params.inner_observer_rad_s,
        params.outer_observer_rad_s
    )?;
    outln!("\nInner (joint) loop, plant = ZOH + 1/s^2 + one sample of computational delay:")?;
    outln!("  H(z)  = {:.7}", d.inner_plant)?;
    outln!(
        "  R1b   = S1/R1 = ({}) / ({})",
        poly_str(&d.inner.s),
        poly_str(&d.inner.r)
    )?;
    outln!(
        "  R1f   = T1/R1 = ({}) / ({})",
        poly_str(&d.inner.t),
        poly_str(&d.inner.r)
    )?;
    outln!("  Hm(z) = {:.6}", d.hm)?;
    outln!("\nOuter (Cartesian) loop, plant and model Hm, integrator in R2:")?;
    outln!(
        "  R2b   = S2/R2 = ({}) / ({})",
        poly_str(&d.outer.s),
        poly_str(&d.outer.r)
    )?;
    outln!(
        "  R2f   = T2/R2 = ({}) / ({})",
        poly_str(&d.outer.t),
        poly_str(&d.outer.r)
    )?;
    outln!(
        "  (the thesis prints R2b and R2f with numerator and denominator multiplied by t0 = {:.5})",
        d.inner_t0()
    )?;
    outln!(
        "\nCompensated forward filter R2f' = R2f Hm^-1 (z+1)^2/(4z): needs {} samples of y_d preview",
        d.compensated_forward_preview()
    )?;
    outln!("  R2f'  = {:.6}", d.compensated_forward())?;
    outln!(
        "\nRobustness (U1: f = {}, g = {}, {} dB peak at {} Hz; g(N0) = {}):",
        u1.f,
        u1.g,
        u1.peak_db,
        u1.peak_hz,
        args.g_n0
    )?;
    outln!(
        "  true inner loops stable: {}; robust stability (3.13): {}; worst margin {:.2} dB at {:.3} Hz",
        if rep.inner_channels_stable {
            "yes"
        } else {
            "NO"
        },
        if rep.robustly_stable() { "yes" } else { "NO" },
        worst.stability_margin_db,
        worst.freq_hz
    )?;
    outln!(
        "  {:>9} {:>9} {:>8} {:>9} {:>10} {:>9} {:>14}",
        "freq_Hz",
        "l_m",
        "|h'|",
        "bound",
        "margin_dB",
        "|l0|_dB",
        "guaranteed_dB"
    )?;
    for f in TABLE_HZ
        .iter()
        .filter(|&&f| f < params.sample_rate_hz / 2.0)
    {
        let Some(p) = rep.at(*f) else { continue };
        outln!(
            "  {:>9.3} {:>9.4} {:>8.4} {:>9.3} {:>10.2} {:>9.2} {:>14}",
            p.freq_hz,
            p.lm,
            p.h_prime,
            p.stability_bound,
            p.stability_margin_db,
            20.0 * p.l0.log10(),
            p.guaranteed_reduction_db
                .map_or("n/a (l_m>=1)".to_string(), |v| format!("{v:.2}"))
        )?;
    }
    outln!(
        "  guaranteed_dB: largest error reduction ps(w) that (3.14) guarantees, 20 log10(|l0| (1-g(N0)) (1-l_m))."
    )?;
    Ok(())
}
