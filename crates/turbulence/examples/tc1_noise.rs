//! Realizes the NC1 turbulence + white noise of a TC1 run (thesis Sec. 8.1): circle
//! c = (0.5, 0.149, 0) m, r = 0.2 m, f0 = 0.02 Hz, three microphones 1 m from the centre
//! along +x, +y, +z, one reference sender at the centre, 62 s, and prints it as CSV at 50 Hz
//! (TOF noise in microseconds per microphone, moving sender then reference sender).
//!
//! ```text
//! cargo run --release -p ultrapose-turbulence --example tc1_noise > tc1_noise.csv
//! ```

use nalgebra::{Point3, Vector3};
use ultrapose_turbulence::realize::{NoiseSet, PathNoise, VirtualPath};
use ultrapose_turbulence::rng::{Purpose, stream};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let set = NoiseSet::NC1;
    let config = set.realization_config()?;
    let white = set.white_noise()?;
    let c = Point3::new(0.5, 0.149, 0.0);
    let mics = [c + Vector3::x(), c + Vector3::y(), c + Vector3::z()];
    let omega = 2.0 * std::f64::consts::PI * 0.02;
    // Constant angular acceleration for Ta = 1 s, then constant rate (docs/reproduction.md).
    let trajectory = |t: f64| {
        let phi = if t < 1.0 {
            0.5 * omega * t * t
        } else {
            omega * (t - 0.5)
        };
        c + Vector3::new(0.2 * phi.cos(), 0.2 * phi.sin(), 0.0)
    };
    let path = VirtualPath::circle(c, 0.2, 12, 0.0)?; // Sec. 8.1.3 item 6
    let noise = PathNoise::realize(&config, &path, &[c], &mics, trajectory, 62.0, set.seed)?;
    let mut rngs: Vec<_> = (0..6)
        .map(|i| stream(set.seed, Purpose::WhiteNoise, i))
        .collect();
    let (mut moving, mut reference) = ([0.0; 3], [0.0; 3]);
    println!("time_s,m1_us,m2_us,m3_us,ref_m1_us,ref_m2_us,ref_m3_us");
    for k in 0..=3100 {
        let t = k as f64 * 0.02;
        noise.sample_into(t, &mut moving, &mut reference);
        let p = trajectory(t);
        let mut row = vec![format!("{t:.2}")];
        for (l, m) in mics.iter().enumerate() {
            let w = white.sample(&mut rngs[l], (m - p).norm());
            row.push(format!("{:.5}", (moving[l] + w) * 1e6));
        }
        for (l, m) in mics.iter().enumerate() {
            let w = white.sample(&mut rngs[3 + l], (m - c).norm());
            row.push(format!("{:.5}", (reference[l] + w) * 1e6));
        }
        println!("{}", row.join(","));
    }
    eprintln!(
        "min realized/model variance along the path: {:.4}",
        noise.min_variance_ratio()
    );
    Ok(())
}
