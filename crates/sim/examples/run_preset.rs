//! Runs one preset (with its sensor: ideal or ultrasound + EKF) and prints its summary.
//!
//! `cargo run --release -p ultrapose-sim --example run_preset -- tc1-kp1-nc1`

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args().nth(1).unwrap_or_else(|| "tc1-kp1".into());
    let scenario = ultrapose_sim::preset(&name)?;
    let seed = scenario.seed;
    let run = ultrapose_sim::Simulation::new(scenario)?.run_seeded(seed)?;
    println!("{}", serde_json::to_string_pretty(&run.summary)?);
    Ok(())
}
