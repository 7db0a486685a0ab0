//! `ultrapose place-mics`: optimal microphone directions for one sender position (Sec. 7.1).
use anyhow::{Result, bail};
use ultrapose_acoustics::placement::{PlacementOptions, optimize_directions};

use crate::output::print_json;

/// Arguments of `ultrapose place-mics`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    ultrapose place-mics --count 4 --common-mode\n  \
    ultrapose place-mics --count 5 --json\n\n\
    Minimizes J = trace(P_ss) (thesis (7.5), unit TOF noise, equidistant microphones) over the\n\
    unit directions from the sender to the microphones with Nelder-Mead from many random\n\
    starts. Table 7.1: J = 3.00, 2.25, 1.83 (common-mode), 1.50 for 3..6 microphones.")]
pub struct PlaceMicsArgs {
    /// Number of microphones (3..=64).
    #[arg(long)]
    count: usize,
    /// Require insensitivity to a delay common to all channels (directions sum to zero; >= 4 microphones).
    #[arg(long)]
    common_mode: bool,
    /// Number of random Nelder-Mead starts.
    #[arg(long, default_value_t = 40)]
    starts: usize,
    /// Seed of the random starts (the result is deterministic for a seed).
    #[arg(long, default_value_t = 1990)]
    seed: u64,
    /// Print {"cost": J, "directions": [[x, y, z], ...]} as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize)]
struct Output {
    cost: f64,
    directions: Vec<[f64; 3]>,
}

/// Runs the subcommand.
pub fn run(args: PlaceMicsArgs) -> Result<()> {
    if !(3..=64).contains(&args.count) {
        bail!("--count must be in 3..=64, got {}", args.count);
    }
    if args.common_mode && args.count < 4 {
        bail!(
            "--common-mode needs --count >= 4 (three unit directions summing to zero are coplanar), got {}",
            args.count
        );
    }
    if args.starts == 0 || args.starts > 100_000 {
        bail!("--starts must be in 1..=100000, got {}", args.starts);
    }
    let options = PlacementOptions {
        starts: args.starts,
        seed: args.seed,
        ..Default::default()
    };
    let p = optimize_directions(args.count, args.common_mode, &options)?;
    let out = Output {
        cost: p.cost,
        directions: p.directions.iter().map(|d| [d.x, d.y, d.z]).collect(),
    };
    if args.json {
        return print_json(&out);
    }
    outln!(
        "J = trace(P_ss) = {:.6} (unit TOF noise; lower bound 9/N = {:.6})",
        p.cost,
        9.0 / args.count as f64
    )?;
    if args.common_mode {
        outln!(
            "common-mode insensitive: |sum of directions| = {:.1e}",
            p.common_mode_residual()
        )?;
    }
    outln!(
        "{:>4} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "mic",
        "x",
        "y",
        "z",
        "phi_deg",
        "theta_deg"
    )?;
    for (i, d) in p.directions.iter().enumerate() {
        let phi = d.y.atan2(d.x).to_degrees();
        let theta = d.z.clamp(-1.0, 1.0).asin().to_degrees();
        outln!(
            "{:>4} {:>10.6} {:>10.6} {:>10.6} {:>10.3} {:>10.3}",
            format!("M{}", i + 1),
            d.x,
            d.y,
            d.z,
            phi,
            theta
        )?;
    }
    Ok(())
}
