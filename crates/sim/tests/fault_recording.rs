//! Faults of the simulated sensor on the shipped user installation
//! (`docs/examples/user-installation.toml`: four microphones, one reference sender): what the
//! simulated estimator makes of echoes and carrier slips (the slip recovery of Sec. 4.3.3
//! takes only plausible slips, as `ultrapose track` does), and what `simulate --record`
//! writes (the raw readings the sensor delivers, faults as injected), which an offline
//! tracker must survive.
//!
//! Tolerances: "fault-free" is the same scenario and seed without the fault under test (same
//! noise realization); on this installation its estimation error is below 0.1 mm. A fault
//! that is handled leaves the error within 1.5x + 0.05 mm of it; a mishandled echo gives
//! millimetres (a 12.5 us echo accepted on one microphone: 4 mm; one "corrected" to -12.5 us
//! half the time: 6.5 mm; a 375 us echo re-acquired after the gate's 25 rejections: 100 mm).
//! Recorded readings are compared with the noise-free TOF of the true sender position:
//! the noise of one reading is 0.2 us at 1 m (below 0.5 us at the installation's 1.2-1.8 m;
//! the turbulence part is correlated, so a reading's offset lasts seconds), the bound 2 us is
//! 4 such STDs and far below the faults' 12.5 us or more.
//!
//! In every run the simulated estimator is never confidently wrong: every sample whose NEES
//! (its error against the stated error covariance) is 25 or more is flagged (measured: no
//! sample flagged, NEES at most 6.0 in every run).

mod common;

use common::{installation, overconfident, run_logged, summary, track_recording};
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_sim::Simulation;
use ultrapose_sim::engine::RunOutput;
use ultrapose_sim::recording::SensorRecording;

/// Carrier period of the 40 kHz prototype, s.
const PERIOD_S: f64 = 25e-6;

/// Runs the installation with `faults` (seed 11) as `Simulation::run_seeded` does, and
/// asserts that the simulated estimator is never confidently wrong: every sample whose
/// NEES is 25 or more is flagged.
fn run(faults: &str) -> RunOutput {
    let r = run_logged(installation(faults), 11, false);
    println!("  {faults:?}: {:?}", summary(&r.samples, 0.0, 1e9));
    assert!(
        overconfident(&r.samples).is_empty(),
        "{faults}: {:?}",
        overconfident(&r.samples)
    );
    r.out
}

fn echo(mic: usize, from_s: f64, to_s: f64, extra_tof_s: f64) -> String {
    format!(
        "[[sensor.fault]]\nkind = \"multipath\"\nmicrophone = {mic}\nfrom_s = {from_s}\n\
         to_s = {to_s}\nextra_tof_s = {extra_tof_s}\n\n"
    )
}

fn slip(mic: usize, from_s: f64, to_s: f64, periods: i64) -> String {
    format!(
        "[[sensor.fault]]\nkind = \"carrier-slip\"\nmicrophone = {mic}\nfrom_s = {from_s}\n\
         to_s = {to_s}\nperiods = {periods}\n\n"
    )
}

fn dropout(mic: usize, from_s: f64, to_s: f64) -> String {
    format!(
        "[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = {mic}\nfrom_s = {from_s}\n\
         to_s = {to_s}\n\n"
    )
}

/// An echo on microphone 1 for 3 s (longer than the gate's 25 rejections) is no slip,
/// whatever its delay modulo the carrier period: not moved by whole periods (12.5 us is
/// not turned into -12.5 us, 375 us not into 0), gated and then excluded; the estimate stays
/// the fault-free one. Before, the recovery moved every reading by any number of periods:
/// 0.04 mm for 375 us, 6.5 mm for 12.5 us (the reviewer's repro).
#[test]
fn echoes_are_not_taken_for_slips_whatever_their_delay() {
    let clean = run("");
    let clean_window = ultrapose_sim::faults::fault_reports(
        &[ultrapose_sim::faults::Fault::Multipath {
            mic: 0,
            from_s: 20.0,
            to_s: 23.0,
            extra_tof_s: 0.0,
        }],
        &clean.series,
        ultrapose_sim::engine::FAULT_AFTER_WINDOW_S,
        0.02,
    )
    .remove(0);
    let base_max = clean_window.during.estimation_max_mm.unwrap();
    for extra in [12.5e-6, 375e-6, 362.5e-6, 5e-6, 370e-6] {
        let out = run(&echo(1, 20.0, 23.0, extra));
        let f = &out.summary.faults[0];
        let c = out.summary.fault_counts.unwrap();
        let during = f.during.estimation_max_mm.unwrap();
        let after = f.after.estimation_max_mm.unwrap();
        println!(
            "echo {:5.1} us: during max {during:.4} mm, after max {after:.4} mm (fault-free \
             {base_max:.4}); {c:?}",
            extra * 1e6
        );
        assert_eq!(c.multipath, 150);
        assert_eq!(
            c.slips_recovered, 0,
            "{extra}: an echo moved by whole periods"
        );
        // Gated 25 times, then excluded until it agrees again (3 readings after the echo).
        assert_eq!(c.withheld, 150 - 25 + 3, "{extra}");
        assert!(
            during < 1.5 * base_max + 0.05,
            "{extra}: during the echo {during} mm vs {base_max} mm fault-free"
        );
        assert!(after < 1.5 * base_max + 0.05, "{extra}: after {after} mm");
    }
}

/// A genuine slip of 1 or 2 periods (and 5, the most a trigger slips) is still recovered:
/// every slipped reading moved back, none gated, the estimate the fault-free one.
#[test]
fn genuine_slips_are_recovered() {
    let clean = run("");
    for (periods, mic) in [(1, 2), (2, 2), (5, 4), (-1, 1)] {
        let out = run(&slip(mic, 25.0, 26.0, periods));
        let c = out.summary.fault_counts.unwrap();
        assert_eq!(c.slipped, 50, "{periods}");
        assert_eq!(c.slips_recovered, 50, "{periods}: {c:?}");
        assert_eq!(c.withheld, 0, "{periods}: {c:?}");
        let f = &out.summary.faults[0];
        let w = ultrapose_sim::faults::fault_reports(
            &[ultrapose_sim::faults::Fault::CarrierSlip {
                mic: mic - 1,
                from_s: 25.0,
                to_s: 26.0,
                periods,
            }],
            &clean.series,
            ultrapose_sim::engine::FAULT_AFTER_WINDOW_S,
            0.02,
        )
        .remove(0);
        // Recovered exactly: the readings the filter sees are the fault-free ones (to the
        // rounding of adding and removing whole periods).
        let same = |a: Option<f64>, b: Option<f64>| (a.unwrap() - b.unwrap()).abs() < 1e-9;
        assert!(
            same(f.during.estimation_max_mm, w.during.estimation_max_mm),
            "{periods}: {:?} vs {:?}",
            f.during,
            w.during
        );
        assert!(same(f.after.estimation_rms_mm, w.after.estimation_rms_mm));
    }
}

/// The faults of [`recorded`]: an echo of half a period on M1 for 3 s, a 2-period slip on
/// M2 for 1 s, M4 silent for 2 s.
const ECHO: (f64, f64, f64) = (20.0, 23.0, 12.5e-6);
const SLIP: (f64, f64, i64) = (25.0, 26.0, 2);
const DROPOUT: (f64, f64) = (15.0, 17.0);

fn recorded() -> (Simulation, RunOutput, SensorRecording) {
    let faults = format!(
        "{}{}{}",
        echo(1, ECHO.0, ECHO.1, ECHO.2),
        slip(2, SLIP.0, SLIP.1, SLIP.2),
        dropout(4, DROPOUT.0, DROPOUT.1)
    );
    let sim = Simulation::new(installation(&faults)).unwrap();
    let (out, rec) = sim.run_seeded_recorded(11).unwrap();
    (sim, out, rec.unwrap())
}

/// What the injected faults add to microphone `mic`'s reading at sample time `t`, s
/// (`None`: the reading is missing).
fn injected(mic: usize, t: f64) -> Option<f64> {
    let within = |a: f64, b: f64| t >= a && t < b;
    match mic {
        0 if within(ECHO.0, ECHO.1) => Some(ECHO.2),
        1 if within(SLIP.0, SLIP.1) => Some(SLIP.2 as f64 * PERIOD_S),
        3 if within(DROPOUT.0, DROPOUT.1) => None,
        _ => Some(0.0),
    }
}

/// `simulate --record` writes the readings the sensor delivers: each one is the noise-free
/// TOF of the true sender position plus the injected fault, to the noise (the echo 12.5 us
/// late, the slip 50 us, the dropout missing, moving and reference readings), and the
/// healthy microphones are untouched, whatever the simulated estimator did. Before, the
/// readings were recorded after its slip recovery: the slip was absent, the echo read
/// -12.5 us half the time, and M1 and the healthy M2 stayed 25-50 us off for the rest of
/// the run.
#[test]
fn a_recording_holds_the_raw_readings_with_the_faults_as_injected() {
    let (_, out, rec) = recorded();
    let c = out.summary.fault_counts.unwrap();
    assert_eq!((c.multipath, c.slipped), (150, 50), "{c:?}");
    let atm = *rec.atmosphere();
    let mut worst = [0.0f64; 4];
    let mut seen = [0usize; 3];
    for (k, s) in rec.samples().iter().enumerate() {
        assert!(s.moving_pulse);
        for (i, (tof, mic)) in rec
            .moving_tof_s(k)
            .iter()
            .zip(rec.microphones_m())
            .enumerate()
        {
            match (injected(i, s.time_s), tof) {
                (None, None) => seen[2] += 1,
                (Some(extra), Some(tof)) => {
                    let r = tof - inverse_velocity_tof(&atm, &s.true_position_m, mic) - extra;
                    assert!(
                        r.abs() < 2e-6,
                        "t {} s M{}: recorded {tof} s, {} us from the truth plus the fault",
                        s.time_s,
                        i + 1,
                        r * 1e6
                    );
                    worst[i] = worst[i].max(r.abs() * 1e6);
                    seen[0] += usize::from(extra > 0.0);
                    seen[1] += 1;
                }
                (want, got) => panic!("t {} s M{}: {want:?} vs {got:?}", s.time_s, i + 1),
            }
        }
    }
    // 150 echoes + 50 slips, 100 dropped moving readings.
    assert_eq!(seen[0], 200);
    assert_eq!(seen[2], 100);
    println!("largest |reading - truth - fault| per microphone, us: {worst:.3?}");
    // Reference readings: M4's missing during the dropout (4 pulses at 2 Hz), all others
    // present.
    let mut dropped = 0;
    for (j, p) in rec.reference_pulses().iter().enumerate() {
        let t = p.tick as f64 * rec.sample_period_s();
        for (i, tof) in rec.reference_tof_s(j).iter().enumerate() {
            let gone = i == 3 && t >= DROPOUT.0 && t < DROPOUT.1;
            assert_eq!(tof.is_none(), gone, "reference pulse at {t} s M{}", i + 1);
            dropped += usize::from(gone);
        }
    }
    assert_eq!(dropped, 4);
}

/// `ultrapose_estimation`'s tracker (the `track` command's) on the recording: within 1 mm
/// of the truth from 0.5 s after the echo on, through the slip (which it recovers) and to
/// the end (before, the recording's corrupted readings left it 9.7 mm off), and every sample
/// within its stated covariance or flagged (204 flagged, NEES at most 24.4 unflagged).
#[test]
fn the_tracker_on_a_faulty_recording_stays_on_the_truth() {
    let (sim, _, rec) = recorded();
    let mut worst_after = 0.0f64;
    let mut worst_during = 0.0f64;
    let r = track_recording(&sim, &rec, true);
    for s in &r {
        let e_mm = (s.out.position_m - s.truth).norm() * 1e3;
        if s.t >= ECHO.1 + 0.5 {
            worst_after = worst_after.max(e_mm);
        } else if s.t >= ECHO.0 {
            worst_during = worst_during.max(e_mm);
        }
    }
    let samples: Vec<_> = r.iter().map(|s| s.sample(false)).collect();
    println!("tracker: {:?}", summary(&samples, 0.0, 1e9));
    assert_eq!(
        samples.len(),
        rec.samples().len(),
        "the first sample starts"
    );
    assert!(
        overconfident(&samples).is_empty(),
        "{:?}",
        overconfident(&samples)
    );
    println!("tracker: max error {worst_during:.3} mm during the echo, {worst_after:.3} mm after");
    assert!(worst_after < 1.0, "{worst_after} mm after the echo");
}
