//! Each fault of a real installation in the TC1-KP1-NC1 open-loop scenario (Sec. 8.3.1):
//! the estimation error stays bounded during the fault and returns to its normal level
//! after it. The summary table (`cargo test -p ultrapose-sim --release --test faults --
//! --nocapture`) prints before/during/after RMS and maximum errors with the counts.
//!
//! Tolerances: "normal" is the fault-free run on the same noise realization over the same
//! windows (maxima of 0.1-0.3 mm on this scenario, Table 8.4's regular TC1 row). After the
//! settling time the RMS must be within 25 % + 0.02 mm and the maximum within 25 % + 0.05 mm
//! of the fault-free run's (the filter's state differs after a fault and the turbulence is
//! correlated over 20-30 s, so the error needs a while to become sample-identical again).
//! During the fault each test states its bound and why.
//!
//! In every run, with the fault and without, the estimator is never confidently wrong: from
//! the warm-up on, every sample whose NEES (its error against the error covariance the
//! estimator states) is 25 or more is flagged ([`FaultRun::consistency`], asserted by
//! [`assert_consistent`]); the table rows print the worst NEES. Measured: at most 10.2 in
//! every run (9.0 with the room's pseudo noise; the step with the thesis's flags 100
//! samples about the air). Before, the bare estimators' covariance dropped the turbulence's
//! slow part while fewer than three microphones had a reading: the dropout of M2 gave 82
//! samples with a NEES of 25 or more (30.5 at most, no flag), the blocked M3 6 (27.5).

use ultrapose_sim::faults::{Fault, FaultRun, FaultSchedule, NEES_BOUND, run_fault_scenario};
use ultrapose_sim::open_loop::{OpenLoopConfig, open_loop_preset};

fn scenario() -> OpenLoopConfig {
    let mut c = open_loop_preset("ekf-tc1-kp1-nc1").unwrap();
    c.duration_s = 50.0;
    c
}

const FROM: f64 = 20.0;
const TO: f64 = 25.0;

/// Random-walk density of `n_r` for a room whose temperature changes, (s/m)^2/s: the
/// thesis's 1e-16 is a one-sigma drift of about 0.12 K per hour (see
/// `ReferenceFilterConfig::thesis`); 1e-13 follows a 0.2 K step within seconds.
const ROOM_N_R_PSEUDO_NOISE: f64 = 1e-13;

fn run_with(
    label: &str,
    faults: Vec<Fault>,
    window: (f64, f64),
    settle_s: f64,
    n_r_pseudo_noise: Option<f64>,
) -> (FaultRun, FaultRun) {
    let go = |label: &str, faults: Vec<Fault>| {
        run_fault_scenario(
            &scenario(),
            label,
            &FaultSchedule::with_slip_recovery(faults),
            window,
            settle_s,
            |sc| {
                if let Some(q) = n_r_pseudo_noise {
                    sc.estimator
                        .references
                        .iter_mut()
                        .for_each(|r| r.n_r_pseudo_noise = q);
                }
            },
        )
        .unwrap()
    };
    let base = go("  (same windows, no fault)", vec![]);
    let r = go(label, faults);
    eprintln!("{}\n{}", r.table_row(), base.table_row());
    assert_consistent(&base);
    assert_consistent(&r);
    assert_recovers(&r, &base);
    (r, base)
}

fn run(label: &str, faults: Vec<Fault>, window: (f64, f64), settle_s: f64) -> (FaultRun, FaultRun) {
    run_with(label, faults, window, settle_s, None)
}

/// No sample of `r` states a covariance that its error exceeds by five standard deviations
/// (NEES of 25 or more) without a flag.
fn assert_consistent(r: &FaultRun) {
    let c = &r.consistency;
    assert!(c.samples > 0, "{}", r.label);
    assert_eq!(
        c.overconfident, 0,
        "{}: {} samples with a NEES of {NEES_BOUND} or more, unflagged: {c:?}",
        r.label, c.overconfident
    );
    assert!(c.worst_unflagged_nees < NEES_BOUND, "{}: {c:?}", r.label);
}

fn assert_recovers(r: &FaultRun, base: &FaultRun) {
    assert_eq!(r.estimator_errors, 0, "{}", r.label);
    assert!(
        r.after_rms_mm <= 1.25 * base.after_rms_mm + 0.02,
        "{}: after rms {} mm vs {} mm without the fault",
        r.label,
        r.after_rms_mm,
        base.after_rms_mm
    );
    assert!(
        r.after_max_mm <= 1.25 * base.after_max_mm + 0.05,
        "{}: after max {} mm vs {} mm without the fault",
        r.label,
        r.after_max_mm,
        base.after_max_mm
    );
}

fn assert_during(r: &FaultRun, during_bound_mm: f64) {
    assert_eq!(r.estimator_errors, 0, "{}", r.label);
    assert!(
        r.during_max_mm < during_bound_mm,
        "{}: during max {} mm >= {during_bound_mm} mm",
        r.label,
        r.during_max_mm
    );
}

#[test]
fn baseline_without_faults() {
    let (r, base) = run("none", vec![], (FROM, TO), 0.0);
    assert_eq!(
        base,
        FaultRun {
            label: base.label.clone(),
            ..r.clone()
        }
    );
    assert_eq!(r.counts, Default::default());
    assert!(r.before_max_mm < 0.5 && r.during_max_mm < 0.5 && r.after_max_mm < 0.5);
}

#[test]
fn microphone_dropout() {
    // Microphone 2 dead for 5 s: two channels left (degraded observability along one
    // direction, bridged by the double-integrator model).
    let (r, base) = run(
        "dropout M2 5 s",
        vec![Fault::Dropout {
            mic: 1,
            from_s: FROM,
            to_s: TO,
        }],
        (FROM, TO),
        3.0,
    );
    assert_eq!(r.counts.dropped, 250 + 10); // 250 moving + 10 reference readings (2 Hz)
    assert_eq!(r.missing, 250);
    // The kinematic error is slow (0.02 Hz): the model bridges the unobserved direction
    // within 3x the fault-free maximum.
    assert_during(&r, 3.0 * base.during_max_mm.max(0.1));
}

#[test]
fn blocked_line_of_sight() {
    let (r, base) = run(
        "blocked M3 2 s",
        vec![Fault::BlockedLineOfSight {
            mics_mask: 0b100,
            from_s: FROM,
            to_s: FROM + 2.0,
        }],
        (FROM, FROM + 2.0),
        3.0,
    );
    assert_eq!(r.counts.blocked, 100);
    assert_eq!(r.missing, 100);
    assert_during(&r, 3.0 * base.during_max_mm.max(0.1));
}

#[test]
fn multipath_outliers() {
    // An echo 0.31 ms (10.6 cm) late on microphone 1 for 0.2 s: 12.4 carrier periods, not a
    // slip (at most 5, and a whole number), so the slip recovery leaves it as read, far
    // outside the 5-sigma gate: all 10 readings are rejected and the error stays the
    // fault-free one.
    let (r, base) = run(
        "multipath M1 +0.31 ms 0.2 s",
        vec![Fault::Multipath {
            mic: 0,
            from_s: FROM,
            to_s: FROM + 0.2,
            extra_tof_s: 3.1e-4,
        }],
        (FROM, FROM + 0.2),
        3.0,
    );
    assert_eq!(r.counts.multipath, 10);
    assert_eq!(r.counts.slips_recovered, 0);
    assert_eq!(r.rejected, 10);
    assert_during(&r, 1.25 * base.during_max_mm + 0.05);
}

#[test]
fn carrier_slips_are_recovered() {
    let (r, base) = run(
        "carrier slip M2 +2 periods 5 s",
        vec![Fault::CarrierSlip {
            mic: 1,
            from_s: FROM,
            to_s: TO,
            periods: 2,
        }],
        (FROM, TO),
        1.0,
    );
    assert_eq!(r.counts.slipped, 250);
    assert_eq!(r.counts.slips_recovered, 250);
    assert_eq!(r.rejected, 0);
    // Recovered exactly: the run is the fault-free one.
    assert_eq!(r.during_max_mm, base.during_max_mm);
    assert_eq!(r.after_rms_mm, base.after_rms_mm);
}

#[test]
fn reference_sender_loss() {
    let (r, base) = run(
        "reference loss 10 s",
        vec![Fault::ReferenceLoss {
            from_s: FROM,
            to_s: FROM + 10.0,
        }],
        (FROM, FROM + 10.0),
        3.0,
    );
    assert_eq!(r.counts.reference_lost, 20 * 3);
    // The atmosphere is held; the turbulence estimate decays to zero: the error is about
    // the fault-free one (within 2x).
    assert_during(&r, 2.0 * base.during_max_mm.max(0.1));
}

#[test]
fn temperature_step() {
    // +0.2 K changes c by 0.12 m/s: 0.35 mm of range at 1 m if not tracked.
    let (r, base) = run_with(
        "temperature step +0.2 K",
        vec![Fault::TemperatureStep {
            at_s: FROM,
            delta_c: 0.2,
        }],
        (FROM, FROM + 10.0),
        5.0,
        Some(ROOM_N_R_PSEUDO_NOISE),
    );
    assert_during(&r, 1.5 * base.during_max_mm + 0.05);
    // With the thesis's pseudo noise alone the reference filter could not follow the step
    // (the error during it was 3.4 times larger and had not settled 10 s later); its change
    // detection now finds it on the reference readings, and the error is as with the room's
    // pseudo noise.
    let slow = run_fault_scenario(
        &scenario(),
        "temperature step, thesis pseudo noise",
        &FaultSchedule::with_slip_recovery(vec![Fault::TemperatureStep {
            at_s: FROM,
            delta_c: 0.2,
        }]),
        (FROM, FROM + 10.0),
        5.0,
        |_| {},
    )
    .unwrap();
    eprintln!("{}", slow.table_row());
    assert_consistent(&slow);
    assert_during(&slow, 1.5 * base.during_max_mm + 0.05);
    assert_recovers(&slow, &base);
}

#[test]
fn temperature_drift() {
    let (r, base) = run_with(
        "temperature drift 0.02 K/s 10 s",
        vec![Fault::TemperatureDrift {
            from_s: FROM,
            to_s: FROM + 10.0,
            rate_c_per_s: 0.02,
        }],
        (FROM, FROM + 10.0),
        5.0,
        Some(ROOM_N_R_PSEUDO_NOISE),
    );
    assert_during(&r, 1.5 * base.during_max_mm + 0.05);
}
