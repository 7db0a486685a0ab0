//! Faults present from the first sample, and faults that overlap, on the shipped user
//! installation (`docs/examples/user-installation.toml`: four microphones, one reference
//! sender, the robot holding for 2 s and then moving its wrist along a line): what the
//! offline tracker (`ultrapose track`'s, on the readings `simulate --record` writes) makes of
//! them, with and without the robot's nominal positions (`track --joints`).
//!
//! The standard: the tracker may lose accuracy under a fault, but it never reports a small
//! covariance for a wrong answer. Every tracked sample's error is within five standard
//! deviations of its stated error covariance (NEES below 25; a consistent estimate exceeds
//! it in 1.5e-5 of the samples), or the sample is flagged (readings that disagree, an
//! unverified estimate, an inconsistent start, degraded observability).

mod common;

use common::{TrackedSample, flagged, installation, nees, track_recording, track_recording_with};
use ultrapose_sim::Simulation;
use ultrapose_sim::recording::SensorRecording;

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

/// What one tracking run of a recording gave.
#[derive(Debug)]
struct Tracked {
    /// RMS and largest error over the tracked samples, mm.
    rms_mm: f64,
    max_mm: f64,
    /// Tracked samples, and those whose NEES is 25 or more without a flag.
    tracked: usize,
    overconfident: usize,
    /// The worst NEES of an unflagged sample.
    worst_nees: f64,
    /// Samples flagged (see the module docs), and those whose NEES is 25 or more.
    flagged: usize,
    flagged_nees25: usize,
    /// The worst NEES of a flagged sample, and the largest stated error STD (root of the
    /// covariance's trace) of a tracked sample, mm.
    flagged_worst_nees: f64,
    max_std_mm: f64,
    /// Channels excluded at the first tracked sample and at the end.
    first_excluded_mask: u64,
    excluded_mask: u64,
}

/// Tracks `rec` as `ultrapose track` does (with `--joints` when `joints`).
fn track(sim: &Simulation, rec: &SensorRecording, joints: bool) -> Tracked {
    tracked(&track_recording(sim, rec, joints))
}

/// The [`Tracked`] summary of the tracked samples `r`.
fn tracked(r: &[TrackedSample]) -> Tracked {
    let mut t = Tracked {
        rms_mm: 0.0,
        max_mm: 0.0,
        tracked: 0,
        overconfident: 0,
        worst_nees: 0.0,
        flagged: 0,
        flagged_nees25: 0,
        flagged_worst_nees: 0.0,
        max_std_mm: 0.0,
        first_excluded_mask: r.first().map_or(0, |s| s.out.excluded_mask),
        excluded_mask: r.last().map_or(0, |s| s.out.excluded_mask),
    };
    let mut sum2 = 0.0;
    for s in r {
        let o = &s.out;
        let e_mm = (o.position_m - s.truth).norm() * 1e3;
        t.tracked += 1;
        sum2 += e_mm * e_mm;
        t.max_mm = t.max_mm.max(e_mm);
        let n = nees(o, &s.truth);
        t.max_std_mm = t.max_std_mm.max(o.error_covariance_m2.trace().sqrt() * 1e3);
        if flagged(o) {
            t.flagged += 1;
            t.flagged_nees25 += usize::from(n >= 25.0);
            t.flagged_worst_nees = t.flagged_worst_nees.max(n);
        } else {
            t.worst_nees = t.worst_nees.max(n);
            t.overconfident += usize::from(n >= 25.0);
        }
    }
    t.rms_mm = (sum2 / t.tracked.max(1) as f64).sqrt();
    t
}

fn recorded(faults: &str) -> (Simulation, SensorRecording, f64) {
    let sim = Simulation::new(installation(faults)).unwrap();
    let (out, rec) = sim.run_seeded_recorded(11).unwrap();
    let r = out.summary.estimation_error_mm.rms;
    let est_rms = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    (sim, rec.unwrap(), est_rms)
}

/// Every fault kind at once, overlapping from 14 s to 18 s while the robot holds after its
/// line: M4 silent, M1 blocked, a 370 us echo on M2, a one-period slip on M3, the reference
/// sender lost, a 2 K step and a 0.1 K/s drift of the air.
fn everything() -> String {
    format!(
        "[[sensor.fault]]\nkind = \"dropout\"\nmicrophone = 4\nfrom_s = 14.0\nto_s = 16.5\n\n\
         [[sensor.fault]]\nkind = \"blocked\"\nmicrophones = [1]\nfrom_s = 15.0\nto_s = 16.0\n\n\
         {}{}\
         [[sensor.fault]]\nkind = \"reference-loss\"\nfrom_s = 14.0\nto_s = 18.0\n\n\
         [[sensor.fault]]\nkind = \"temperature-step\"\nat_s = 15.0\ndelta_c = 2.0\n\n\
         [[sensor.fault]]\nkind = \"temperature-drift\"\nfrom_s = 16.0\nto_s = 18.0\nrate_c_per_s = 0.1\n\n",
        echo(2, 14.5, 17.5, 370e-6),
        slip(3, 16.0, 17.0, 1)
    )
}

/// Tracks `faults` with and without the joints; prints what it found.
fn both(name: &str, faults: &str) -> (Tracked, Tracked, f64) {
    let (sim, rec, in_loop) = recorded(faults);
    let without = track(&sim, &rec, false);
    let with = track(&sim, &rec, true);
    println!("{name}: simulated estimator {in_loop:.3} mm RMS");
    println!("  track:          {without:?}");
    println!("  track --joints: {with:?}");
    (without, with, in_loop)
}

/// Without faults nothing is flagged and the stated covariance covers the error (0.04 mm
/// RMS; the NEES stays below 25 in all 1500 samples).
#[test]
fn without_faults_nothing_is_flagged_and_the_covariance_covers_the_error() {
    let (without, with, _) = both("no fault", "");
    for t in [&without, &with] {
        assert_eq!(t.tracked, 1500);
        assert_eq!((t.flagged, t.overconfident), (0, 0), "{t:?}");
        assert!(t.rms_mm < 0.1 && t.max_mm < 0.3, "{t:?}");
    }
}

/// A 370 us echo (127 mm of extra path) on M2 from the first sample to the end: the four
/// readings of every sample disagree, and any three agree. The robot's nominal position
/// (within the KP1 kinematic error, about 6 mm) tells which one lies: M2 is excluded from
/// the first fix on and the error is the simulated estimator's (0.08 mm RMS; bound 0.2 mm
/// RMS, 0.5 mm at most), its covariance covering it in every sample. Before, `track
/// --joints` started from the four readings with their noise scaled up: 113 mm RMS.
/// Without the joints nothing tells: every sample is flagged (an inconsistent start), and its
/// stated covariance spans the candidate fixes, so the 113 mm error stays within five
/// standard deviations (NEES below 25 in every sample; before, 1470 of the 1476 samples
/// were at 25 or more).
#[test]
fn an_echo_from_the_first_sample_is_told_apart_by_the_joints() {
    let (without, with, in_loop) = both("echo M2 370 us", &echo(2, 0.0, 31.0, 370e-6));
    assert!(in_loop < 0.2, "{in_loop}");
    assert_eq!((with.first_excluded_mask, with.excluded_mask), (0b10, 0b10));
    assert_eq!(with.tracked, 1500, "the first sample starts");
    assert!(with.rms_mm < 0.2 && with.max_mm < 0.5, "{with:?}");
    assert_eq!(
        (with.overconfident, with.flagged_nees25),
        (0, 0),
        "{with:?}"
    );
    assert_eq!(without.flagged, without.tracked, "{without:?}");
    assert_eq!(
        (without.overconfident, without.flagged_nees25),
        (0, 0),
        "{without:?}"
    );
}

/// A slip of two carrier periods (50 us, 17 mm) on M3 for the whole run: with the joints M3
/// is excluded from the first fix (0.05 mm RMS; bound 0.2 mm); the simulated estimator,
/// which starts on all four readings, is 20 mm off. A one-period slip (8.6 mm) moves the
/// wrong three-reading fixes only 8-15 mm from the nominal position, within what a
/// kinematic error of millimetres allows: ambiguous, so every sample is flagged and the
/// error stays that of the four readings together (bound 12 mm at most; 9.9 mm). Flagged or
/// not, every sample's error is within five standard deviations of its stated covariance
/// (before, 261 and 1470 samples of the two slips without the joints and 1469 of the
/// one-period slip with them had a NEES of 25 or more).
#[test]
fn a_slip_from_the_first_sample_is_excluded_or_flagged() {
    let (without, with, _) = both("slip M3 2 periods", &slip(3, 0.0, 31.0, 2));
    assert_eq!(
        (with.first_excluded_mask, with.excluded_mask),
        (0b100, 0b100)
    );
    assert!(with.rms_mm < 0.2 && with.max_mm < 0.5, "{with:?}");
    assert_eq!(
        (with.overconfident, with.flagged_nees25),
        (0, 0),
        "{with:?}"
    );
    assert_eq!(
        (
            without.flagged,
            without.overconfident,
            without.flagged_nees25
        ),
        (without.tracked, 0, 0),
        "{without:?}"
    );
    let (without, with, _) = both("slip M3 1 period", &slip(3, 0.0, 31.0, 1));
    for t in [&without, &with] {
        assert_eq!(
            (t.flagged, t.overconfident, t.flagged_nees25),
            (t.tracked, 0, 0),
            "{t:?}"
        );
        assert!(t.max_mm < 12.0, "{t:?}");
    }
}

/// Every fault kind at once ([`everything`]): with the joints the error stays below 1 mm
/// (0.18 mm RMS, 0.39 mm at most) and no sample states a covariance its error exceeds by 5
/// standard deviations without a flag; without them the position is partly a prediction
/// while fewer than three readings are usable (flagged), and bounded by 60 mm (42 mm).
/// Before, the tracker re-fixed from three untestable readings that included the echo, and
/// readmitted the echo against a decimetre-wide gate: 49 mm RMS, 232 mm at most, 26 samples
/// 150 mm off with a NEES up to 7e6 and no flag.
#[test]
fn overlapping_faults_are_flagged_and_bounded() {
    let (without, with, _) = both("all faults", &everything());
    assert_eq!(with.overconfident, 0, "{with:?}");
    assert!(with.rms_mm < 0.5 && with.max_mm < 1.0, "{with:?}");
    assert_eq!(without.overconfident, 0, "{without:?}");
    assert!(without.max_mm < 60.0, "{without:?}");
}

/// Per channel of the one-period slip on M3 from the first sample
/// (`a_slip_from_the_first_sample_is_excluded_or_flagged`): the tracker distrusts the
/// slipping M3 (gated or excluded at least at half of the tracked samples, the largest mean
/// `nu^2 / S` of its innovations), never the healthy M4. Fails today, as `track` did when the
/// defect was found (it excluded M4): of the 1476 tracked samples M4 is gated at 910 and
/// excluded at 72 (with the joints 1100 and 86), M3 never; the mean `nu^2 / S` is 27.9 on
/// M4 and 1.8 on M3 (with the joints 41.6 and 2.0); M4's innovations average -20 us.
#[test]
#[ignore = "known defect: the healthy M4 is gated and excluded instead of the slipping M3"]
fn a_slip_from_the_first_sample_distrusts_the_slipping_microphone() {
    let (sim, rec, _) = recorded(&slip(3, 0.0, 31.0, 1));
    for joints in [false, true] {
        let mut distrusted = [0usize; 4];
        let mut nis = [(0.0f64, 0usize); 4];
        let r = track_recording_with(&sim, &rec, joints, |tr, o| {
            for i in 0..4 {
                let bit = 1 << i;
                distrusted[i] += usize::from((o.excluded_mask | o.gated_mask) & bit != 0);
                if let Some(v) = tr.innovations()[i] {
                    nis[i].0 += v.nu_s * v.nu_s / v.variance_s2;
                    nis[i].1 += 1;
                }
            }
        });
        let mean: Vec<f64> = nis.iter().map(|(s, n)| s / (*n).max(1) as f64).collect();
        println!(
            "joints {joints}: {} tracked, gated or excluded {distrusted:?}, mean nu^2/S {mean:.2?}",
            r.len()
        );
        assert_eq!(
            distrusted[3], 0,
            "joints {joints}: the healthy M4 distrusted"
        );
        assert!(
            2 * distrusted[2] >= r.len(),
            "joints {joints}: {distrusted:?}"
        );
        assert!(
            (0..4).all(|i| mean[i] <= mean[2]),
            "joints {joints}: {mean:?}"
        );
    }
}
