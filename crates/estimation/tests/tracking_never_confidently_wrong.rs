//! The tracker never states a small covariance for a wrong answer: faults present from the
//! first sample (with the robot's nominal positions as the prior that tells which reading
//! lies) and faults that overlap (an echo while other microphones are blocked). In every
//! test the error of each tracked sample is within five standard deviations of its stated
//! error covariance (NEES below 25; 1.5e-5 of the samples of a consistent estimate exceed
//! it), or the sample is flagged.
//!
//! Every input is generated here: four microphones as in a room, white TOF noise of 0.2 us
//! (seeded), faults injected into the readings.

mod common;

use common::{flagged, nees, overconfident};
use nalgebra::{Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ultrapose_acoustics::atmosphere::{InverseSpeedModel, sound_speed_from_temperature};
use ultrapose_acoustics::tof::inverse_velocity_tof;
use ultrapose_estimation::{
    InstallationSetup, TrackOutput, TrackStatus, Tracker, TrackerConfig, TrackerInput,
};

const NOISE_S: f64 = 2e-7;
const TS: f64 = 0.02;

fn mics() -> Vec<Point3<f64>> {
    vec![
        Point3::new(1.5, 0.149, 0.0),
        Point3::new(0.5, 1.149, 0.0),
        Point3::new(0.5, 0.149, 1.0),
        Point3::new(-0.3, -0.5, 0.6),
    ]
}

fn air() -> InverseSpeedModel {
    InverseSpeedModel::uniform(sound_speed_from_temperature(20.0).unwrap())
}

/// A slow path through the working volume (2 cm/s), m.
fn slow(t: f64) -> Point3<f64> {
    Point3::new(0.6 + 0.01 * t, 0.3, 0.1 + 0.005 * t)
}

/// A kinematic error of a few millimetres (the nominal position less the sender's), m.
fn kinematic_error() -> Vector3<f64> {
    Vector3::new(2e-3, -3e-3, 1.5e-3)
}

/// Runs `n` samples of the slow path (with nominal positions `kinematic_error()` off when
/// `joints`); `fault(k, i, tof)` may change or drop channel `i`'s reading of sample `k`.
fn run(
    n: usize,
    joints: bool,
    fault: impl FnMut(usize, usize, f64) -> Option<f64>,
) -> Vec<(TrackOutput, Point3<f64>)> {
    run_path(n, joints, slow, fault)
}

/// As [`run`] along `path` (m, of the time in s).
fn run_path(
    n: usize,
    joints: bool,
    path: impl Fn(f64) -> Point3<f64>,
    mut fault: impl FnMut(usize, usize, f64) -> Option<f64>,
) -> Vec<(TrackOutput, Point3<f64>)> {
    let mut setup = InstallationSetup::new(mics(), NOISE_S, air());
    setup.robot_nominals = joints;
    if joints {
        // The state is the kinematic error, nearly constant.
        setup.qa_m2_per_s3 = 1e-6;
    }
    let mut tr = Tracker::new(TrackerConfig::for_installation(setup).unwrap()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, NOISE_S).unwrap();
    let mut tof = vec![None; 4];
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = TS * k as f64;
        let y = path(t);
        for (i, m) in mics().iter().enumerate() {
            let clean = inverse_velocity_tof(&air(), &y, m) + noise.sample(&mut rng);
            tof[i] = fault(k, i, clean);
        }
        let o = tr
            .step(&TrackerInput {
                time_s: t,
                tof_s: &tof,
                reference_tof_s: None,
                nominal_m: joints.then(|| y + kinematic_error()),
            })
            .unwrap();
        out.push((o, y));
    }
    out
}

fn max_error(r: &[(TrackOutput, Point3<f64>)]) -> f64 {
    r.iter()
        .filter(|(o, _)| o.status != TrackStatus::Initializing)
        .map(|(o, y)| (o.position_m - y).norm())
        .fold(0.0, f64::max)
}

/// A 370 us echo (127 mm) on M2 from the first sample on: any three of the four readings
/// agree, so the readings alone cannot tell which one lies, but the nominal position (a few
/// millimetres from the sender) can: M2 is excluded at the first fix, the error stays below
/// 0.6 mm (four or five channels of 0.2 us give about 0.1 mm per axis) and within its
/// covariance. Before, the tracker started on all four with the noise scaled up: about
/// 120 mm off. Without the joints it still starts on all four (an inconsistent start,
/// flagged), about 110 mm off, and its stated covariance spans the candidate fixes: NEES
/// below 25 in every sample (0.8 at most; 8.8 with the scaled noise alone on this white
/// noise: the recordings of crates/sim/tests/faults_from_start.rs, with turbulence, are
/// where the scaled noise alone failed).
#[test]
fn the_nominal_position_tells_which_reading_lies_at_the_first_fix() {
    let r = run(300, true, |_, i, t| {
        Some(if i == 1 { t + 370e-6 } else { t })
    });
    let (first, _) = &r[0];
    assert_eq!(first.status, TrackStatus::Initialized, "{first:?}");
    assert_eq!(first.excluded_mask, 0b10);
    assert!(r.iter().all(|(o, _)| o.excluded_mask == 0b10));
    assert!(max_error(&r) < 6e-4, "{} m", max_error(&r));
    let bad: Vec<_> = r
        .iter()
        .filter(|(o, y)| nees(o, y) >= 25.0)
        .map(|(o, y)| (o.tick, nees(o, y)))
        .collect();
    assert!(bad.is_empty(), "NEES >= 25 at {bad:?}");
    // Without the joints nothing tells: no estimate is given as if it were verified.
    let r = run(300, false, |_, i, t| {
        Some(if i == 1 { t + 370e-6 } else { t })
    });
    assert!(
        overconfident(&r, TS).is_empty(),
        "{:?}",
        overconfident(&r, TS)
    );
    assert!(
        r.iter()
            .all(|(o, _)| o.status == TrackStatus::Initializing || flagged(o))
    );
    let tracked: Vec<_> = r
        .iter()
        .filter(|(o, _)| o.status != TrackStatus::Initializing)
        .collect();
    assert!(tracked.len() > 250, "{}", tracked.len());
    assert!(tracked.iter().all(|(o, _)| o.inconsistent_start));
    let worst = tracked.iter().map(|(o, y)| nees(o, y)).fold(0.0, f64::max);
    println!(
        "without the joints: max error {} m, worst NEES {worst}",
        max_error(&r)
    );
    assert!(worst < 25.0, "NEES {worst}");
}

/// An echo of 370 us on M2 while M4 is blocked (from 1 s; the echo from 1.5 s to 5 s, M4
/// back at 4 s): M2 is gated against the two others, which cannot check it. Before, the
/// tracker re-fixed on the three readings (they always agree) including the echo: 0.15 m
/// off with a fix's covariance and no flag, and then readmitted the echo against the
/// decimetre-wide gate of a filter on two readings. Now the three readings are not trusted
/// (M2 is excluded and the position predicted on two, flagged `degraded_observability`),
/// and the echo is readmitted only after it ends. Bounds: 0.6 mm from 0.5 s after M4 is
/// back; while the position rests on two readings it is partly a prediction (flagged):
/// 5 mm with the joints (the kinematic error barely changes), 0.1 m without (the
/// constant-velocity model of `q_a` = 1e-2 m^2/s^3 drifting along the unobserved direction
/// for 2.5 s; 69 mm).
#[test]
fn an_echo_while_others_are_blocked_is_not_trusted() {
    for joints in [false, true] {
        let r = run(400, joints, |k, i, t| {
            let s = TS * k as f64;
            match i {
                3 if (1.0..4.0).contains(&s) => None,
                1 if (1.5..5.0).contains(&s) => Some(t + 370e-6),
                _ => Some(t),
            }
        });
        assert!(
            overconfident(&r, TS).is_empty(),
            "joints {joints}: {:?}",
            overconfident(&r, TS)
        );
        let after: Vec<_> = r[225..].to_vec();
        assert!(
            max_error(&after) < 6e-4,
            "joints {joints}: {}",
            max_error(&after)
        );
        let bound = if joints { 5e-3 } else { 0.1 };
        println!("joints {joints}: max error {} m", max_error(&r));
        assert!(max_error(&r) < bound, "joints {joints}: {}", max_error(&r));
        // Readmitted after the echo ended.
        assert_eq!(r.last().unwrap().0.excluded_mask, 0, "joints {joints}");
    }
}

/// The ratio of the inverse sound speed of air `dt_k` warmer than [`air`] to [`air`]'s: the
/// factor by which every TOF of the uniform air changes ((1.4)).
fn warmer(dt_k: f64) -> f64 {
    let c0 = sound_speed_from_temperature(20.0).unwrap();
    c0 / sound_speed_from_temperature(20.0 + dt_k).unwrap()
}

/// Without a reference sender nothing measures the air: a change of its temperature
/// scales every TOF by one factor, which a position explains only in part. With the joints,
/// a step of 2 K at 6 s (about 10 us/m, 14 us on these rays): every reading is rejected at
/// the step, the filter follows the readings over the next samples with a bias, and the
/// tracker's innovation test flags it (`atmosphere.uncertain`): no sample before the step is
/// flagged about the air, after the stretch of rejected readings the samples say that the
/// air is uncertain for at least the test's hold of 25 samples (measured: 84 samples flagged about the air,
/// 46 of them by this test alone), and every sample after it whose NEES is 25 or more is
/// flagged. Before, nothing said the air was uncertain without a reference sender (only the
/// samples whose readings were all rejected were flagged, 38 here).
#[test]
fn a_change_of_the_air_without_a_reference_sender_is_flagged() {
    let step = warmer(2.0);
    let r = run(500, true, |k, _, t| {
        Some(if TS * k as f64 >= 6.0 { t * step } else { t })
    });
    let air_flag = |o: &TrackOutput| o.atmosphere.flagged();
    let before = r[..300].iter().filter(|(o, _)| air_flag(o)).count();
    assert_eq!(before, 0);
    let over: Vec<_> = r[300..]
        .iter()
        .enumerate()
        .filter(|(_, (o, y))| {
            o.status != TrackStatus::Initializing
                && !flagged(o)
                && !air_flag(o)
                && nees(o, y) >= 25.0
        })
        .map(|(k, (o, y))| (6.0 + TS * k as f64, nees(o, y)))
        .collect();
    let flagged_n = r[300..].iter().filter(|(o, _)| air_flag(o)).count();
    println!(
        "2 K step: {flagged_n} of 200 flagged about the air, {} unflagged with NEES >= 25, max \
         error {:.3} mm",
        over.len(),
        max_error(&r[300..]) * 1e3
    );
    assert!(over.is_empty(), "{:?}", &over[..over.len().min(5)]);
    let uncertain: Vec<usize> = (300..500)
        .filter(|&k| r[k].0.atmosphere.uncertain)
        .collect();
    assert!(uncertain.len() >= 25, "{}", uncertain.len());
    // The readings are rejected at first (flagged `all_rejected`), then the filter follows
    // them with a bias that its innovations show: the flag says so from 7.02 s (sample 351).
    assert!(uncertain[0] <= 360, "{}", uncertain[0]);
}

/// A sender at rest that starts to move at 4 s, accelerating at 10 m/s^2 for 0.04 s (then
/// 0.4 m/s): without the joints the constant-velocity model (`q_a` = 1e-2 m^2/s^3) follows
/// the acceleration late and the readings disagree with it beyond the innovation test's
/// 5-sigma quantile, as at a change of the air, which the readings cannot tell apart from
/// it. The air is still, so the tracker says the readings disagree with the motion model
/// (`model_mismatch`) and never that the air is uncertain (before, the same alarm raised
/// `atmosphere.uncertain`); every sample whose NEES is 25 or more is flagged.
#[test]
fn the_start_of_a_motion_is_a_model_mismatch_not_a_change_of_the_air() {
    let start = |t: f64| {
        let p0 = Point3::new(0.6, 0.3, 0.1);
        let dir = Vector3::new(0.8, 0.0, 0.6);
        let s = if t < 4.0 {
            0.0
        } else if t < 4.04 {
            5.0 * (t - 4.0) * (t - 4.0)
        } else {
            0.008 + 0.4 * (t - 4.04)
        };
        p0 + dir * s
    };
    let r = run_path(400, false, start, |_, _, t| Some(t));
    let air = r.iter().filter(|(o, _)| o.atmosphere.flagged()).count();
    let model: Vec<usize> = (0..r.len()).filter(|&k| r[k].0.model_mismatch).collect();
    let over: Vec<_> = r
        .iter()
        .filter(|(o, y)| {
            o.status != TrackStatus::Initializing
                && !flagged(o)
                && !o.model_mismatch
                && !o.atmosphere.flagged()
                && nees(o, y) >= 25.0
        })
        .map(|(o, y)| (o.tick, nees(o, y)))
        .collect();
    let worst = r[200..].iter().map(|(o, y)| nees(o, y)).fold(0.0, f64::max);
    println!(
        "motion start: {} samples flagged model_mismatch (first {:?}), {air} about the air, \
         worst NEES after 4 s {worst:.1}, max error {:.3} mm",
        model.len(),
        model.first(),
        max_error(&r[200..]) * 1e3
    );
    assert_eq!(air, 0);
    assert!(!model.is_empty());
    assert!(model.iter().all(|&k| k >= 200), "{model:?}");
    assert!(over.is_empty(), "{:?}", &over[..over.len().min(5)]);
}

/// Without a reference sender and without the joints a step of the air of 2 K at 6 s
/// (14 us on these rays) makes the readings disagree with each other under the old air
/// (their static fix's chi-square), so every reading is rejected: before, the filter only
/// predicted from then on, 527 mm off after 10 s (flagged, but never back). Now after 25
/// samples in a row with every reading rejected the tracker estimates the air's inverse
/// speed from the readings (a fix of the position and `n_r`, four readings for four
/// unknowns) and re-fixes the position there (flagged `atmosphere.uncertain` until 25
/// samples with a NIS agree). Bounds: every sample from 11 s on (5 s after the step)
/// within 3x the mean stated STD before the step (root of the trace of the error
/// covariance, 0.114 mm; measured: re-fixed at 6.54 s, at most 0.26 mm after 11 s), every
/// sample with a NEES of 25 or more flagged, and every sample from the step to the re-fix
/// flagged. The estimated air's variance enters the stated covariance only after a re-fix
/// (0.127 mm at the end; fault-free runs never re-fix this way).
#[test]
fn a_change_of_the_air_without_a_reference_sender_or_joints_is_recovered() {
    let step = warmer(2.0);
    let r = run(800, false, |k, _, t| {
        Some(if TS * k as f64 >= 6.0 { t * step } else { t })
    });
    let std_mm = |o: &TrackOutput| o.error_covariance_m2.trace().sqrt() * 1e3;
    let pre: Vec<f64> = r[100..300].iter().map(|(o, _)| std_mm(o)).collect();
    let pre_std = pre.iter().sum::<f64>() / pre.len() as f64;
    let any_flag = |o: &TrackOutput| flagged(o) || o.atmosphere.flagged() || o.model_mismatch;
    let over: Vec<_> = r
        .iter()
        .filter(|(o, y)| {
            o.status != TrackStatus::Initializing && !any_flag(o) && nees(o, y) >= 25.0
        })
        .map(|(o, y)| (o.tick, nees(o, y)))
        .collect();
    let refix = (300..800).find(|&k| r[k].0.reacquired);
    let after = max_error(&r[550..]) * 1e3;
    println!(
        "2 K step, no reference, no joints: pre-step STD {pre_std:.3} mm, re-fix at {:?}, \
         max error after 11 s {after:.3} mm, STD after {:.3} mm, max error {:.1} mm",
        refix.map(|k| TS * k as f64),
        std_mm(&r[799].0),
        max_error(&r) * 1e3
    );
    assert!(over.is_empty(), "{:?}", &over[..over.len().min(5)]);
    assert!(after < 3.0 * pre_std, "{after} mm vs {pre_std} mm");
    // From the step to the re-fix every sample is flagged, and the re-fix is flagged about
    // the air.
    let refix = refix.expect("a re-fix");
    assert!(r[300..=refix].iter().all(|(o, _)| any_flag(o)));
    assert!(r[refix].0.atmosphere.uncertain);
    assert!(TS * refix as f64 <= 7.0, "{refix}");
}

/// Without a reference sender a drift of the air of 1 K/s from 6 s to 11 s (7 us/m per
/// second): with four microphones a common scale of the ranges cannot be told from a bias
/// of one reading (see `TrackOutput::unverified`), so the filter gates the reading the
/// drift moves most, follows the three others and then excludes the gated channel: about
/// 31 mm off at the end of the drift, which nothing in the readings can correct. Bound:
/// every sample whose NEES is 25 or more is flagged. Before, without the joints, 22 samples
/// at the onset (6.2-6.6 s: one reading gated, three updating the filter, before the
/// exclusion) were unflagged with NEES up to 617; now a gated reading with three or fewer
/// left flags `unverified`, as an exclusion does.
#[test]
fn a_drift_of_the_air_without_a_reference_sender_is_flagged() {
    for joints in [false, true] {
        let r = run(1000, joints, |k, _, t| {
            let dt = (TS * k as f64 - 6.0).clamp(0.0, 5.0);
            Some(t * warmer(dt))
        });
        let any_flag = |o: &TrackOutput| flagged(o) || o.atmosphere.flagged() || o.model_mismatch;
        let over: Vec<_> = r
            .iter()
            .filter(|(o, y)| {
                o.status != TrackStatus::Initializing && !any_flag(o) && nees(o, y) >= 25.0
            })
            .map(|(o, y)| (o.tick, nees(o, y)))
            .collect();
        let before = r[..300].iter().filter(|(o, _)| any_flag(o)).count();
        println!(
            "1 K/s drift, joints {joints}: {} samples flagged, {} of them before the drift, \
             max error {:.1} mm",
            r.iter().filter(|(o, _)| any_flag(o)).count(),
            before,
            max_error(&r) * 1e3
        );
        assert!(
            over.is_empty(),
            "joints {joints}: {:?}",
            &over[..over.len().min(5)]
        );
        assert_eq!(before, 0, "joints {joints}");
    }
}
