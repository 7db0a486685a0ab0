//! Designing a microphone layout: Table 7.1's point optima, and a layout on a sphere of 1 m
//! that is best (mean and worst case) over a circular trajectory of the sender (Sec. 7.1 and
//! beyond).
//!
//! `cargo run --release -p ultrapose-acoustics --example layout`

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::AcousticsError;
use ultrapose_acoustics::placement::{
    Aggregate, Mount, PlacementOptions, optimize_directions, optimize_for_region, region_costs,
};

fn main() -> Result<(), AcousticsError> {
    let opts = PlacementOptions::default();
    for n in 3..=6 {
        let free = optimize_directions(n, false, &opts)?;
        let cm = if n >= 4 {
            format!("{:.4}", optimize_directions(n, true, &opts)?.cost)
        } else {
            "-".into()
        };
        println!(
            "{n} microphones: J = {:.4} unconstrained, {cm} common-mode insensitive",
            free.cost
        );
    }
    // TC1 circle of Sec. 8.1.1: centre (0.5, 0.149, 0), radius 0.2 m, in the x-y plane.
    let centre = Point3::new(0.5, 0.149, 0.0);
    let circle: Vec<Point3<f64>> = (0..24)
        .map(|k| {
            let a = k as f64 / 24.0 * std::f64::consts::TAU;
            centre + Vector3::new(a.cos(), a.sin(), 0.0) * 0.2
        })
        .collect();
    let mounts = [Mount::Sphere {
        center_m: centre,
        radius_m: 1.0,
    }; 4];
    let tetra = optimize_directions(4, false, &opts)?;
    let point: Vec<Point3<f64>> = tetra
        .directions
        .iter()
        .map(|d| centre + d.into_inner())
        .collect();
    let pc = region_costs(&point, &circle);
    println!(
        "tetrahedron for the centre: mean {:.4}, worst {:.4} over the circle",
        pc.iter().sum::<f64>() / pc.len() as f64,
        pc.iter().cloned().fold(0.0, f64::max)
    );
    for agg in [Aggregate::Mean, Aggregate::Worst] {
        let r = optimize_for_region(
            &mounts,
            &circle,
            agg,
            0.2,
            &PlacementOptions { starts: 12, ..opts },
        )?;
        let worst = r.per_position.iter().cloned().fold(0.0, f64::max);
        let mean = r.per_position.iter().sum::<f64>() / r.per_position.len() as f64;
        println!("optimized for the circle ({agg:?}): mean {mean:.4}, worst {worst:.4}");
        for m in &r.mics_m {
            println!("    mic at ({:7.4}, {:7.4}, {:7.4}) m", m.x, m.y, m.z);
        }
    }
    Ok(())
}
