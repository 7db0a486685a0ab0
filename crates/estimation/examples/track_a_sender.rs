//! Track a sender with four microphones of your own, without a robot or reference sender:
//! `TrackerConfig::for_installation` builds the tracker `ultrapose track` would, and each
//! sample's TOFs go to `Tracker::step`.
//!
//! The sender moves on a line at 5 cm/s; the TOFs carry 0.1 us of white noise; microphone 3
//! is blocked for one second and microphone 1 has one echo (an outlier of 20 us). Prints the
//! RMS position error after the first second and the flags seen.
//!
//! `cargo run --release -p ultrapose-estimation --example track_a_sender`

use nalgebra::Point3;
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::{InstallationSetup, TrackStatus, Tracker, TrackerConfig, TrackerInput};

/// A small deterministic normal generator (keeps the example free of extra dependencies).
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mics = vec![
        Point3::new(1.5, 0.15, 0.0),
        Point3::new(0.5, 1.15, 0.0),
        Point3::new(0.5, 0.15, 1.0),
        Point3::new(-0.3, -0.4, 0.8),
    ];
    let tof_std_s = 1e-7;
    let air = InverseSpeedModel::uniform(343.0); // homogeneous air, 343 m/s
    // Defaults of `ultrapose track`: 20 ms samples, q_a = 1e-2 m^2/s^3, a 5-sigma gate; the
    // microphones are not coplanar, so their centroid is the prior of the first fix.
    let setup = InstallationSetup::new(mics.clone(), tof_std_s, air);
    let mut tracker = Tracker::new(TrackerConfig::for_installation(setup)?)?;

    let mut noise = Noise(7);
    let mut tof = vec![None; mics.len()];
    let (mut sum_sq_m2, mut n) = (0.0, 0);
    let (mut missing, mut gated, mut degraded, mut reacquired) = (0, 0, 0, 0);
    for k in 0..500u64 {
        let t = 0.02 * k as f64;
        let truth = Point3::new(0.3 + 0.05 * t, 0.16, 0.05);
        for (o, m) in tof.iter_mut().zip(&mics) {
            *o = Some(inverse_velocity_tof(&air, &truth, m) + tof_std_s * noise.normal());
        }
        if (150..200).contains(&k) {
            tof[2] = None; // microphone 3 blocked
        }
        if k == 300 {
            tof[0] = tof[0].map(|v| v + 20e-6); // an echo on microphone 1
        }
        let out = tracker.step(&TrackerInput {
            time_s: t,
            tof_s: &tof,
            reference_tof_s: None,
            nominal_m: None,
        })?;
        missing += out.missing_mask.count_ones();
        gated += out.gated_mask.count_ones();
        degraded += u32::from(out.degraded_observability);
        reacquired += u32::from(out.reacquired);
        if out.gated_mask != 0 {
            println!(
                "t = {t:.2} s: gated channels {:#06b} (NIS {:.2} with {} degrees of freedom)",
                out.gated_mask, out.nis, out.nis_dof
            );
        }
        if out.status == TrackStatus::Tracking && k >= 50 {
            sum_sq_m2 += (out.position_m - truth).norm_squared();
            n += 1;
        }
    }
    println!(
        "RMS position error after 1 s: {:.1} um over {n} samples",
        (sum_sq_m2 / n as f64).sqrt() * 1e6
    );
    println!(
        "flags seen: {missing} missing readings, {gated} gated, {degraded} samples with degraded \
         observability, {reacquired} re-acquisitions"
    );
    Ok(())
}
