//! The kinematic error along the TC1 circle (thesis Table 8.1) for the KP1 and KP2 robots
//! (Table 8.2): what the taskspace loop has to remove.
//!
//! Run with `cargo run --release -p ultrapose-kinematics --example kinematic_error`.

use std::f64::consts::TAU;

use nalgebra::Point3;
use ultrapose_kinematics::{Configuration, KinematicErrorParams, Puma600};

fn main() -> Result<(), ultrapose_kinematics::KinematicsError> {
    let nominal = Puma600::nominal();
    for (name, params) in [
        ("KP1", KinematicErrorParams::kp1()),
        ("KP2", KinematicErrorParams::kp2()),
    ] {
        let truth = nominal.with_errors(&params);
        println!("{name}: phase_deg  e_x_mm  e_y_mm  e_z_mm  |e|_mm");
        for k in 0..12 {
            let phi = TAU * k as f64 / 12.0;
            let y_d = Point3::new(0.5 + 0.2 * phi.cos(), 0.149 + 0.2 * phi.sin(), 0.0);
            // The joints the nominal model commands for y_d, and where the true arm then is.
            let q = nominal.inverse(&y_d, Configuration::LEFT_UP)?;
            let e = (truth.forward(&q) - y_d) * 1e3;
            println!(
                "{:>8.0} {:>7.3} {:>7.3} {:>7.3} {:>7.3}",
                phi.to_degrees(),
                e.x,
                e.y,
                e.z,
                e.norm()
            );
        }
    }
    Ok(())
}
