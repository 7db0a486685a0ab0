//! Every fault kind at once on the shipped user installation (four microphones), the
//! simulator's in-loop estimator with the tracker of `ultrapose track` in the loop
//! (`Simulation::set_tracker_in_loop(true)`, `UltrasoundSensor::use_tracker`: its first fix,
//! its screening, exclusion and readmission of faulty channels, its flags and error
//! covariance) and, for comparison, the bare estimators with the sensor's own channel
//! exclusion (the default). The sensor is built and driven as `Simulation::run_seeded` does it,
//! with each sample's flags and error covariance logged.
//!
//! The standard: an estimator may lose accuracy under a fault, but it never reports a small
//! covariance for a wrong answer. A sample is confidently wrong when its NEES `e^T P^-1 e`
//! with the reported error covariance `P` is 25 or more (5 sigma; a chi-square of 3 degrees
//! of freedom exceeds it with probability 1.6e-5) and it is not flagged.

mod common;

use common::{Sample, installation, run_logged, summary};
use ultrapose_sim::Simulation;

/// Every fault kind at once, overlapping from 14 s to 18 s while the robot holds after its
/// line: M4 silent, M1 blocked, a 370 us echo on M2, a one-period slip on M3, the reference
/// sender lost, a 2 K step and a 0.1 K/s drift of the air (as
/// crates/sim/tests/faults_from_start.rs).
const EVERYTHING: &str = "[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 4\nfrom_s = 14.0\nto_s = 16.5\n\n\
    [[sensor.fault]]\nkind = \"blocked\"\nmicrophones = [1]\nfrom_s = 15.0\nto_s = 16.0\n\n\
    [[sensor.fault]]\nkind = \"multipath\"\nmicrophone = 2\nfrom_s = 14.5\nto_s = 17.5\nextra_tof_s = 370e-6\n\n\
    [[sensor.fault]]\nkind = \"carrier-slip\"\nmicrophone = 3\nfrom_s = 16.0\nto_s = 17.0\nperiods = 1\n\n\
    [[sensor.fault]]\nkind = \"reference-loss\"\nfrom_s = 14.0\nto_s = 18.0\n\n\
    [[sensor.fault]]\nkind = \"temperature-step\"\nat_s = 15.0\ndelta_c = 2.0\n\n\
    [[sensor.fault]]\nkind = \"temperature-drift\"\nfrom_s = 16.0\nto_s = 18.0\nrate_c_per_s = 0.1\n\n";

/// Runs the installation with `faults` (seed 11) as `Simulation::run_seeded` does, with the
/// tracker in the loop when `tracked`.
fn run(faults: &str, tracked: bool) -> Vec<Sample> {
    run_logged(installation(faults), 11, tracked).samples
}

/// The bare estimators (the default) under all faults:
/// 5.1 mm RMS and 7.2 mm at most from 14 s to 18 s, 125 of the 200 samples confidently
/// wrong (NEES up to 8e4, nothing flagged). The tracker in the loop: 0.14 mm RMS, 0.24 mm at most (bounds 0.3 and 0.5 mm: five times the fault-free
/// 0.04 mm and its 0.1 mm maximum, for the two microphones that remain for 1 s), 175 samples
/// flagged, no sample confidently wrong; from 18 s on 0.03 mm RMS (the atmosphere stays
/// flagged uncertain after the reference sender's loss and the change of the air: the
/// reference filter's excess variance of `n_r` settles slowly). Without faults the two agree
/// (0.039 mm RMS) and neither flags a sample or is confidently wrong (NEES at most 17).
#[test]
fn overlapping_faults_in_the_loop_are_flagged_and_bounded() {
    for tracked in [false, true] {
        let clean = run("", tracked);
        let what = if tracked { "tracker" } else { "estimator" };
        let c = summary(&clean, 0.0, 1e9);
        println!("{what}, no fault: {c:?}");
        assert_eq!((c.flagged, c.overconfident), (0, 0), "{what}: {c:?}");
        assert!(c.rms_mm < 0.05 && c.max_mm < 0.15, "{what}: {c:?}");
    }
    let r = run(EVERYTHING, true);
    let during = summary(&r, 14.0, 18.0);
    let after = summary(&r, 18.0, 1e9);
    println!("tracker, all faults 14-18 s: {during:?}");
    println!("tracker, all faults, 18 s on: {after:?}");
    assert_eq!(during.samples, 200);
    assert_eq!(during.overconfident, 0, "{during:?}");
    assert!(during.worst_unflagged_nees < 25.0, "{during:?}");
    // The samples not flagged are those with three or more agreeing readings: fault-free
    // accuracy (0.04 mm).
    assert!(during.max_unflagged_mm < 0.1, "{during:?}");
    assert!(during.rms_mm < 0.3 && during.max_mm < 0.5, "{during:?}");
    assert_eq!(after.overconfident, 0, "{after:?}");
    assert!(after.rms_mm < 0.05 && after.max_mm < 0.2, "{after:?}");
    let bare = run(EVERYTHING, false);
    println!(
        "estimator, all faults 14-18 s: {:?}",
        summary(&bare, 14.0, 18.0)
    );
}

/// `Simulation::set_tracker_in_loop(true)` runs the tracker in `run_seeded`'s loop: the
/// fault windows' estimation error under every fault at once is that of the tracker above
/// (below 0.5 mm), where the default bare estimators are millimetres off.
#[test]
fn set_tracker_in_loop_puts_the_tracker_in_run_seeded() {
    let mut sim = Simulation::new(installation(EVERYTHING)).unwrap();
    let worst = |o: &ultrapose_sim::engine::RunOutput| {
        o.summary
            .faults
            .iter()
            .filter_map(|f| f.during.estimation_max_mm)
            .fold(0.0, f64::max)
    };
    let bare = worst(&sim.run_seeded(11).unwrap());
    sim.set_tracker_in_loop(true);
    let tracked = worst(&sim.run_seeded(11).unwrap());
    println!("worst fault-window estimation error: bare {bare:.3} mm, tracker {tracked:.3} mm");
    assert!(tracked < 0.5, "{tracked} mm");
    assert!(bare > 1.0, "{bare} mm");
}

/// Every fault kind at once ([`EVERYTHING`]) with a fifth microphone above the far corner
/// ([`common::FIVE_MICROPHONES`]), the tracker in the loop: from 14 s to 18 s 0.073 mm RMS
/// and 0.117 mm at most (bounds 0.2 and 0.3 mm: five and three times the fault-free 0.043
/// mm RMS and 0.095 mm maximum), 175 of the 200 samples flagged, every unflagged one within
/// its covariance (NEES at most 3.7; over the whole run 11.5) and within 0.1 mm (0.055 mm);
/// every sample beyond 0.1 mm is flagged; from 18 s on 0.038 mm RMS (0.077 mm at most,
/// flagged about the air). Without faults nothing is flagged (NEES at most 11.5). The bare
/// estimators on the same run: 5.7 mm RMS and 7.6 mm at most from 14 s to 18 s, 125 samples
/// confidently wrong (NEES up to 1.8e5, nothing flagged), as with four microphones.
#[test]
fn overlapping_faults_with_five_microphones_are_flagged_and_bounded() {
    use common::{FIVE_MICROPHONES, installation_with_microphones, overconfident};
    let five = |faults: &str, tracked: bool| {
        run_logged(
            installation_with_microphones(FIVE_MICROPHONES, faults),
            11,
            tracked,
        )
        .samples
    };
    let clean = five("", true);
    let c = summary(&clean, 0.0, 1e9);
    println!("tracker, 5 mics, no fault: {c:?}");
    assert_eq!((c.flagged, c.overconfident), (0, 0), "{c:?}");
    assert!(c.rms_mm < 0.05 && c.max_mm < 0.15, "{c:?}");
    let r = five(EVERYTHING, true);
    let during = summary(&r, 14.0, 18.0);
    let after = summary(&r, 18.0, 1e9);
    println!("tracker, 5 mics, all faults 14-18 s: {during:?}");
    println!("tracker, 5 mics, all faults, 18 s on: {after:?}");
    assert!(overconfident(&r).is_empty(), "{:?}", overconfident(&r));
    assert_eq!(during.samples, 200);
    assert!(during.worst_unflagged_nees < 25.0, "{during:?}");
    assert!(during.max_unflagged_mm < 0.1, "{during:?}");
    assert!(during.rms_mm < 0.2 && during.max_mm < 0.3, "{during:?}");
    let beyond: Vec<f64> = r
        .iter()
        .filter(|s| s.err.norm() > 1e-4 && !s.flagged)
        .map(|s| s.t)
        .collect();
    assert!(
        beyond.iter().all(|t| !(14.0..18.0).contains(t)),
        "{beyond:?}"
    );
    assert_eq!(after.overconfident, 0, "{after:?}");
    assert!(after.rms_mm < 0.05 && after.max_mm < 0.2, "{after:?}");
    let bare = five(EVERYTHING, false);
    println!(
        "estimator, 5 mics, all faults 14-18 s: {:?}",
        summary(&bare, 14.0, 18.0)
    );
}
