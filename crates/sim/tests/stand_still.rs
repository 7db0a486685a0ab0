//! Properties of the stand-still search and the gated average
//! (`ultrapose_sim::stand_still`) on arbitrary joint logs and readings.

use proptest::prelude::*;
use ultrapose_sim::stand_still::{JointSample, StandStillOptions, find_stand_stills, robust_mean};

/// A joint log of holds and ramps: (duration s, joint step rad) per segment, 10 Hz.
fn log(segments: &[(f64, [f64; 3], bool)]) -> Vec<JointSample> {
    let mut out = Vec::new();
    let mut t = 0.0;
    let mut q = [0.0; 3];
    for &(duration, step, ramp) in segments {
        let n = (duration * 10.0).round() as usize;
        for k in 0..n {
            if ramp {
                let f = 1.0 / n as f64;
                (0..3).for_each(|j| q[j] += step[j] * f);
            } else if k == 0 {
                (0..3).for_each(|j| q[j] += step[j]);
            }
            out.push(JointSample {
                time_s: t,
                q_rad: q.to_vec(),
            });
            t += 0.1;
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Stand-stills are in time order, do not overlap, last at least min_dwell_s, hold their
    /// joints within the tolerance, and their windows lie inside them.
    #[test]
    fn stand_stills_are_ordered_still_and_long_enough(
        segments in prop::collection::vec(
            (0.5f64..30.0, prop::array::uniform3(-0.2f64..0.2), any::<bool>()),
            1..12,
        ),
        tolerance in 1e-5f64..1e-2,
        min_dwell in 3.0f64..20.0,
    ) {
        let joints = log(&segments);
        let options = StandStillOptions {
            tolerance_rad: tolerance,
            min_dwell_s: min_dwell,
            ..StandStillOptions::default()
        };
        let found = find_stand_stills(&joints, &options).unwrap();
        for (k, s) in found.iter().enumerate() {
            prop_assert!(s.end_s - s.start_s >= min_dwell);
            prop_assert!(s.window_start_s >= s.start_s && s.window_start_s < s.end_s);
            prop_assert!(s.max_deviation_rad <= tolerance);
            prop_assert!(s.joint_samples >= 1);
            if k > 0 {
                prop_assert!(s.start_s > found[k - 1].end_s);
            }
            let inside: Vec<&JointSample> = joints
                .iter()
                .filter(|j| j.time_s >= s.start_s && j.time_s <= s.end_s)
                .collect();
            // The contract (module docs): every sample within the tolerance of the
            // stand-still's first one, so the mean pose too, and the mean within twice the
            // tolerance of any sample (a joint may swing to either side of the first sample:
            // the mean is not within one tolerance of every sample).
            for j in &inside {
                for i in 0..3 {
                    prop_assert!((j.q_rad[i] - inside[0].q_rad[i]).abs() <= tolerance);
                    prop_assert!((s.q_rad[i] - j.q_rad[i]).abs() <= 2.0 * tolerance * (1.0 + 1e-12));
                }
            }
            for i in 0..3 {
                prop_assert!((s.q_rad[i] - inside[0].q_rad[i]).abs() <= tolerance * (1.0 + 1e-12));
            }
        }
        // A hold longer than min_dwell + 0.2 s (ramps can add a step) is found.
        let mut t = 0.0;
        for &(duration, _, ramp) in &segments {
            if !ramp && duration > min_dwell + 0.2 {
                let covered = found.iter().any(|s| s.start_s <= t + 0.15 && s.end_s >= t + duration - 0.25);
                prop_assert!(covered, "hold at {t} s for {duration} s not found: {found:?}");
            }
            t += (duration * 10.0).round() / 10.0;
        }
    }

    /// The gated mean lies within the finite readings' range, counts every reading once, and
    /// equals the plain mean when nothing is far from the median.
    #[test]
    fn the_gated_mean_is_a_mean_of_readings(
        mut values in prop::collection::vec(prop_oneof![
            9 => 1e-3f64..1.001e-3,
            1 => 0.0f64..0.1,
            1 => Just(f64::NAN),
        ], 1..300),
    ) {
        let options = StandStillOptions::default();
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let n = values.len();
        match robust_mean(&mut values, &options) {
            None => prop_assert!(finite.is_empty()),
            Some(r) => {
                prop_assert_eq!(r.used + r.rejected, n);
                prop_assert!(r.used >= 1);
                let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(r.mean_s >= lo - 1e-18 && r.mean_s <= hi + 1e-18);
                let spread = hi - lo;
                if spread <= options.gate_floor_s {
                    let mean = finite.iter().sum::<f64>() / finite.len() as f64;
                    prop_assert_eq!(r.used, finite.len());
                    prop_assert!((r.mean_s - mean).abs() <= 1e-15);
                }
            }
        }
    }
}

/// A case exploration found: a slow ramp that turns back within one stand-still (joint 2 falls
/// by up to the tolerance, then rises): every sample stays within the tolerance of the first,
/// the mean pose within twice the tolerance of every sample (the property once asserted one).
#[test]
fn a_stand_still_may_swing_to_both_sides_of_its_first_sample() {
    let tolerance = 0.009967796612808505;
    let segments = [
        (0.5, [0.0, 0.0, 0.0], false),
        (11.84711764898507, [0.0, -0.16819390046119426, 0.0], true),
        (
            24.085389883154967,
            [0.042049799413714645, -0.033827703034505406, 0.0],
            true,
        ),
        (21.665680444354063, [0.0, 0.11529268954252875, 0.0], true),
    ];
    let joints = log(&segments);
    let options = StandStillOptions {
        tolerance_rad: tolerance,
        min_dwell_s: 3.0,
        ..StandStillOptions::default()
    };
    let found = find_stand_stills(&joints, &options).unwrap();
    assert!(!found.is_empty());
    for s in &found {
        let inside: Vec<&JointSample> = joints
            .iter()
            .filter(|j| j.time_s >= s.start_s && j.time_s <= s.end_s)
            .collect();
        for j in &inside {
            for i in 0..3 {
                assert!((j.q_rad[i] - inside[0].q_rad[i]).abs() <= tolerance);
                assert!((s.q_rad[i] - j.q_rad[i]).abs() <= 2.0 * tolerance);
            }
        }
    }
}
