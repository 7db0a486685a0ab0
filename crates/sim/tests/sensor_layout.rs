//! The simulated ultrasound sensor beyond the thesis's layout: a user's microphones,
//! reference senders and atmosphere, a path that is not a circle, and the time multiplexing of
//! the senders (Sec. 4.3.1).

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::atmosphere::InverseSpeedModel;
use ultrapose_sim::open_loop::{SensorConfig, SensorLayout, UltrasoundSensor};
use ultrapose_sim::trajectory::{Circle, Line};
use ultrapose_sim::{MeasurementInput, PositionMeasurement, Trajectory};
use ultrapose_turbulence::realize::{NoiseSet, VirtualPath};

/// Runs the sensor on the true path `truth(t)` (the nominal robot equals the truth: only the
/// measurement is tested) at period `ts` for `duration` s; returns the RMS position error
/// after 2 s (m) and the sensor.
fn run(
    mut config: SensorConfig,
    ts: f64,
    duration: f64,
    truth: impl Fn(f64) -> Point3<f64>,
) -> (f64, UltrasoundSensor) {
    config.set_sample_period(ts, None);
    let mut sensor = UltrasoundSensor::new(config).unwrap();
    let (mut sum, mut n) = (0.0, 0.0);
    let steps = (duration / ts).round() as u64;
    for k in 0..steps {
        let t = k as f64 * ts;
        let y = truth(t);
        let est = sensor.measure(&MeasurementInput {
            tick: k,
            time_s: t,
            true_position: y,
            joints: Vector3::zeros(),
            nominal_position: y,
        });
        if t >= 2.0 {
            let e = est.expect("an estimate every sample");
            sum += (e - y).norm_squared();
            n += 1.0;
        }
    }
    ((sum / n).sqrt(), sensor)
}

fn user_layout() -> SensorLayout {
    SensorLayout {
        microphones_m: vec![
            Point3::new(1.2, 0.0, 0.3),
            Point3::new(0.0, 1.1, 0.4),
            Point3::new(-0.9, -0.2, 0.5),
            Point3::new(0.1, -1.0, 1.2),
        ],
        references_m: vec![Point3::new(0.1, 0.1, 0.0), Point3::new(-0.2, 0.3, 0.1)],
        atmosphere: InverseSpeedModel {
            reference_m: Point3::origin(),
            n_r_s_per_m: 1.0 / 345.0,
            n_grad_s_per_m2: 2e-6,
        },
    }
}

#[test]
fn a_user_layout_on_a_straight_line_tracks_to_the_noise_level() {
    // Four microphones, two references, 345 m/s: the sender moves 40 cm in 4 s and holds.
    // The noise is realized along the line (virtual senders every 10 cm). The EKF error is
    // a few times the channel noise (NC1: 0.1 mm STD at 1 m; the microphones all sit above
    // the sender, which dilutes z), measured 0.32 mm RMS: below 0.5 mm. A wrong sound speed
    // (the thesis's 342 m/s instead of the layout's 345) would give about 1 % of a 1 m
    // range, millimetres: the reference filters start from the layout's air.
    let line = Line {
        from: Point3::new(-0.2, 0.0, 0.05),
        to: Point3::new(0.2, 0.1, 0.05),
        start_time_s: 1.0,
        duration_s: 4.0,
    };
    let traj = Trajectory::Line(line);
    let t2 = traj.clone();
    let path = VirtualPath::along_trajectory(move |t| t2.sample(t).position, 21.0, 0.1).unwrap();
    let layout = user_layout();
    let config = SensorConfig::new(
        &layout,
        traj.clone(),
        path,
        NoiseSet::NC1,
        3,
        1e-6,
        false,
        21.0,
    )
    .unwrap();
    assert_eq!(config.estimator.references.len(), 2);
    // The second filter's prior is the same air expressed at its own sender.
    let second = &config.estimator.references[1].prior;
    assert!((second.n_r_s_per_m - (1.0 / 345.0 + 2e-6 * 0.1)).abs() < 1e-15);
    let (rms, sensor) = run(config, 0.02, 20.0, |t| traj.sample(t).position);
    println!("user layout, line: RMS error {:.3} mm", rms * 1e3);
    assert!(rms < 0.5e-3, "{rms}");
    assert_eq!(sensor.errors(), 0);
    assert_eq!(
        sensor.yielded_samples(),
        0,
        "two references fit beside the sender at 20 ms"
    );
}

#[test]
fn senders_share_the_sample_period_by_time_slots() {
    // Slots of 6.03 ms: at 20 ms the moving sender and two references fit in one sample; at
    // 100 Hz (10 ms) one reference does not fit beside the moving sender, which then yields
    // its slot on every reference sample (2 Hz): 2 of every 100 samples carry no reading.
    let circle = Circle::TC1;
    let base =
        || SensorConfig::thesis_circle(&circle, NoiseSet::NC1, 0, 1e-8, false, 12.0).unwrap();
    let truth = |t: f64| Trajectory::Circle(circle).sample(t).position;
    let (rms50, s50) = run(base(), 0.02, 10.0, truth);
    assert_eq!(s50.yielded_samples(), 0);
    let (rms100, s100) = run(base(), 0.01, 10.0, truth);
    // Reference samples at ticks 0, 50, 100, ..., 950.
    assert_eq!(s100.yielded_samples(), 20);
    assert_eq!(
        s100.estimator().ekf_state().stats().missing,
        20 * 3,
        "the yielded samples reach the EKF as missing readings"
    );
    println!(
        "TC1 RMS error: 50 Hz {:.3} mm, 100 Hz {:.3} mm",
        rms50 * 1e3,
        rms100 * 1e3
    );
    assert!(rms100 < 0.5e-3 && rms50 < 0.5e-3);
    // More references than slots in a sample period are refused.
    let mut layout = SensorLayout::thesis(circle.centre);
    layout.references_m = (0..4)
        .map(|k| circle.centre + Vector3::new(0.05 * k as f64, 0.0, 0.0))
        .collect();
    let path = VirtualPath::circle(circle.centre, circle.radius_m, 12, 0.0).unwrap();
    let config = SensorConfig::new(
        &layout,
        Trajectory::Circle(circle),
        path,
        NoiseSet::NC1,
        0,
        1e-8,
        false,
        12.0,
    )
    .unwrap();
    let err = UltrasoundSensor::new(config).unwrap_err().to_string();
    assert!(err.contains("reference senders per sample period"), "{err}");
}
