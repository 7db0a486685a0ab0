//! The sensor's error budget for one sender-microphone pair: how far off is a TOF at this
//! temperature, gradient and wind, and what do the counters, the Doppler effect, the
//! reverberation and the transducer misalignment cost (Ch. 1, 4, 5).
//!
//! `cargo run -p ultrapose-acoustics --example error_budget`

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::AcousticsError;
use ultrapose_acoustics::atmosphere::{
    LinearAtmosphere, sound_speed_from_temperature, sound_speed_with_wind,
};
use ultrapose_acoustics::hardware::{
    CARRIER_FREQUENCY_HZ, Counter, WAVELENGTH_M, doppler_tof_error_s,
    max_unambiguous_pulse_rate_hz, reverberation_error_m, snr_amplitude_from_db,
};
use ultrapose_acoustics::tof::{curved_ray_tof, straight_ray_tof};
use ultrapose_acoustics::transducer::DiskTransducer;

fn main() -> Result<(), AcousticsError> {
    let sender = Point3::new(0.5, 0.149, 0.0);
    let mic = Point3::new(1.5, 0.149, 1.0);
    let d = (mic - sender).norm();
    let c = sound_speed_from_temperature(20.0)?;
    let mm = |t_s: f64| t_s * c * 1e3;
    println!(
        "range {d:.3} m, c(20 C) = {c:.2} m/s, TOF {:.3} us",
        d / c * 1e6
    );

    let c_warm = sound_speed_from_temperature(20.1)?;
    println!(
        "0.1 C unaccounted:            {:8.4} mm",
        mm(d / c - d / c_warm)
    );
    let e = (mic - sender) / d;
    let c_wind = sound_speed_with_wind(c, &e, &Vector3::new(0.05, 0.0, 0.0))?;
    println!(
        "5 cm/s wind along x:          {:8.4} mm",
        mm(d / c - d / c_wind)
    );
    let atm = LinearAtmosphere::from_temperature(sender, 20.0, 1.0)?;
    println!(
        "1 C/m gradient vs uniform:    {:8.4} mm (refraction {:.2e} mm)",
        mm(d / c - straight_ray_tof(&atm, &sender, &mic)),
        mm(straight_ray_tof(&atm, &sender, &mic) - curved_ray_tof(&atm, &sender, &mic))
    );
    let counter = Counter::default();
    println!(
        "10 MHz counter quantization: +-{:8.4} mm",
        mm(counter.max_quantization_error_s())
    );
    println!(
        "pulse-rate limit for 2 m:     {:8.1} Hz",
        max_unambiguous_pulse_rate_hz(2.0, c)?
    );
    let v = e * 0.34;
    let dop = doppler_tof_error_s(5.0, CARRIER_FREQUENCY_HZ, &v, &Vector3::zeros(), &e, c)?;
    println!("Doppler, 0.34 m/s, k = 5:     {:8.4} mm", mm(dop.abs()));
    for db in [26.0, 6.0] {
        println!(
            "reverberation at {db:>2} dB SNR:  {:8.4} mm",
            reverberation_error_m(snr_amplitude_from_db(db), WAVELENGTH_M)? * 1e3
        );
    }
    let disk = DiskTransducer::with_diameter(7e-3);
    println!(
        "7 mm disk misalignment 0-90:  {:8.4} mm",
        disk.misalignment_variation_m(d, 90f64.to_radians(), 18)? * 1e3
    );
    Ok(())
}
