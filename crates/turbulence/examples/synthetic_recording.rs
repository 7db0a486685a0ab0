//! Writes a synthetic recording of the longitudinal experiment of thesis Fig. 6.6 (four
//! microphones in a row 40 cm apart, senders 30 cm and 65 cm from M1, 2 Hz) under the NC1
//! noise set to standard output, in the CSV format of `ultrapose noise fit`; the matching
//! geometry is `examples/fig_6_6_geometry.toml`.
//!
//! ```text
//! cargo run --release -p ultrapose-turbulence --example synthetic_recording -- 8000 7 > rec.csv
//! ultrapose noise fit --tof rec.csv --geometry crates/turbulence/examples/fig_6_6_geometry.toml
//! ```
//! Arguments: number of samples (default 8000 = 4000 s), seed (default 0).

use nalgebra::Point3;
use ultrapose_turbulence::identify::synthetic_recording;
use ultrapose_turbulence::realize::NoiseSet;
use ultrapose_turbulence::space::Ray;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(8000);
    let seed: u64 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(0);
    let mics: Vec<Point3<f64>> = (0..4)
        .map(|i| Point3::new(0.4 * i as f64, 0.0, 0.0))
        .collect();
    let senders = [Point3::new(-0.3, 0.0, 0.0), Point3::new(-0.65, 0.0, 0.0)];
    let mut rays = Vec::new();
    let mut names = Vec::new();
    for (si, s) in senders.iter().enumerate() {
        for (mi, m) in mics.iter().enumerate() {
            rays.push(Ray::new(*s, *m));
            names.push(format!("S{}M{}", si + 1, mi + 1));
        }
    }
    let set = NoiseSet::NC1;
    let rec = synthetic_recording(
        &set.realization_config()?,
        &set.white_noise()?,
        &rays,
        n,
        0.5,
        seed,
    )?;
    println!("time_s,{}", names.join(","));
    for k in 0..n {
        let row: Vec<String> = (0..rays.len())
            // Add the nominal TOF at 343 m/s so the file looks like a real recording.
            .map(|j| format!("{:.12e}", rays[j].length_m() / 343.0 + rec.samples[(k, j)]))
            .collect();
        println!("{},{}", k as f64 * 0.5, row.join(","));
    }
    Ok(())
}
