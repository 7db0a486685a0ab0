//! Runs one preset with the ideal measurement and prints its summary.
//!
//! `cargo run --release -p ultrapose-sim --example run_preset -- tc1-kp1`

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args().nth(1).unwrap_or_else(|| "tc1-kp1".into());
    let scenario = ultrapose_sim::preset(&name)?;
    let run =
        ultrapose_sim::Simulation::new(scenario)?.run(&mut ultrapose_sim::IdealMeasurement)?;
    println!("{}", serde_json::to_string_pretty(&run.summary)?);
    Ok(())
}
