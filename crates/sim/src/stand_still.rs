//! Stand-stills in recorded data, for the robot calibration of real measurements
//! (thesis Sec. 7.3; [`crate::robot_calibration::fix_stand_still`]): finding the intervals in
//! which the joints did not move, and the robust average of one channel's readings over such
//! an interval.
//!
//! A calibration run (`ultrapose calibrate-robot plan`) moves the arm to each pose and holds
//! it; the joint readings show when. A stand-still is a run of joint samples that all stay
//! within `tolerance_rad` of the run's first sample on every joint, without a gap in the
//! joint log longer than `max_gap_s`, lasting at least `min_dwell_s`. Its first `settle_s`
//! are discarded (vibrations decay, Sec. 7.3); the rest is the averaging window, and the
//! pose is the mean of the joint samples in it.
//!
//! The readings of one channel over a window are averaged after a median / MAD gate: a
//! reading farther than `max(gate_mad x 1.4826 MAD, gate_floor_s)` from the window's median is
//! an outlier (an echo, a wrong detection) and is left out and counted. Turbulence moves the
//! TOF by a fraction of a microsecond within a window, echoes by tens of microseconds or
//! more, so the default gate (5 MAD, at least 1 us) separates them.

use crate::{Result, SimError};

/// One sample of the joint log: time, s, and the joint values, rad (m for a prismatic
/// joint).
#[derive(Debug, Clone, PartialEq)]
pub struct JointSample {
    /// Time, s (the measurements' clock).
    pub time_s: f64,
    /// Joint values q1..qN, rad (m for a prismatic joint): the PUMA 600's three angles, or
    /// any robot's joints (every sample of a log has the same number).
    pub q_rad: Vec<f64>,
}

/// How stand-stills are found and averaged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandStillOptions {
    /// Largest deviation of any joint from the run's first sample, rad.
    pub tolerance_rad: f64,
    /// Shortest stand-still kept, s (including `settle_s`).
    pub min_dwell_s: f64,
    /// Time discarded at the start of each stand-still, s.
    pub settle_s: f64,
    /// Longest gap between joint samples inside a stand-still, s.
    pub max_gap_s: f64,
    /// Outlier gate in robust standard deviations (1.4826 MAD).
    pub gate_mad: f64,
    /// Smallest gate half-width, s (above the counter's tick and the turbulence's drift).
    pub gate_floor_s: f64,
}

impl Default for StandStillOptions {
    fn default() -> Self {
        Self {
            tolerance_rad: 1e-4,
            min_dwell_s: 5.0,
            settle_s: 2.0,
            max_gap_s: 1.0,
            gate_mad: 5.0,
            gate_floor_s: 1e-6,
        }
    }
}

impl StandStillOptions {
    /// Checks every value: `tolerance_rad` in (0, 0.1] rad, `settle_s` in [0, 3600) s,
    /// `min_dwell_s` in (`settle_s`, 3600] s, `max_gap_s` in (0, 60] s, `gate_mad` in
    /// [1, 100], `gate_floor_s` in (0, 1e-3] s.
    ///
    /// # Errors
    /// [`SimError::InvalidStandStill`] naming the field and the accepted range.
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, v: f64, ok: bool, range: &str| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(SimError::InvalidStandStill {
                    field: name.to_string(),
                    message: format!("{v} is outside the accepted range {range}"),
                })
            }
        };
        let t = self.tolerance_rad;
        check("tolerance_rad", t, t > 0.0 && t <= 0.1, "(0, 0.1] rad")?;
        let s = self.settle_s;
        check("settle_s", s, (0.0..3600.0).contains(&s), "[0, 3600) s")?;
        let d = self.min_dwell_s;
        check(
            "min_dwell_s",
            d,
            d > s && d <= 3600.0,
            &format!("(settle_s = {s}, 3600] s"),
        )?;
        let g = self.max_gap_s;
        check("max_gap_s", g, g > 0.0 && g <= 60.0, "(0, 60] s")?;
        let k = self.gate_mad;
        check("gate_mad", k, (1.0..=100.0).contains(&k), "[1, 100]")?;
        let f = self.gate_floor_s;
        check("gate_floor_s", f, f > 0.0 && f <= 1e-3, "(0, 1e-3] s")
    }
}

/// One stand-still found in the joint log.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StandStill {
    /// First and last joint sample of the stand-still, s.
    pub start_s: f64,
    /// Last joint sample, s.
    pub end_s: f64,
    /// Start of the averaging window (`start_s + settle_s`), s; it ends at `end_s`.
    pub window_start_s: f64,
    /// Mean joint values over the window, rad (m for a prismatic joint).
    pub q_rad: Vec<f64>,
    /// Largest deviation of a joint from the stand-still's first sample, rad.
    pub max_deviation_rad: f64,
    /// Joint samples in the window.
    pub joint_samples: usize,
}

impl StandStill {
    /// Length of the averaging window, s.
    pub fn window_s(&self) -> f64 {
        self.end_s - self.window_start_s
    }

    /// Whether a reading at `time_s` falls into the averaging window.
    pub fn contains(&self, time_s: f64) -> bool {
        time_s >= self.window_start_s && time_s <= self.end_s
    }
}

/// The stand-stills of a joint log (module docs), in time order.
///
/// # Errors
/// Invalid options; a sample with a non-finite value, with another number of joints than
/// the first, or times going backwards ([`SimError::InvalidStandStill`] naming `joints[k]`,
/// 0-based).
pub fn find_stand_stills(
    joints: &[JointSample],
    options: &StandStillOptions,
) -> Result<Vec<StandStill>> {
    options.validate()?;
    let n_joints = joints.first().map_or(0, |s| s.q_rad.len());
    for (k, s) in joints.iter().enumerate() {
        if !(s.time_s.is_finite() && s.q_rad.iter().all(|q| q.is_finite())) {
            return Err(SimError::InvalidStandStill {
                field: format!("joints[{k}]"),
                message: "a value is not finite".to_string(),
            });
        }
        if s.q_rad.len() != n_joints {
            return Err(SimError::InvalidStandStill {
                field: format!("joints[{k}]"),
                message: format!(
                    "{} joint values; the first sample has {n_joints}",
                    s.q_rad.len()
                ),
            });
        }
        if k > 0 && s.time_s < joints[k - 1].time_s {
            return Err(SimError::InvalidStandStill {
                field: format!("joints[{k}]"),
                message: format!(
                    "time {} s is before the previous sample's {} s",
                    s.time_s,
                    joints[k - 1].time_s
                ),
            });
        }
    }
    let mut out = Vec::new();
    let mut first = 0;
    while first < joints.len() {
        let anchor = &joints[first].q_rad;
        let mut last = first;
        let mut deviation: f64 = 0.0;
        while last + 1 < joints.len() {
            let next = &joints[last + 1];
            let d = (0..n_joints)
                .map(|j| (next.q_rad[j] - anchor[j]).abs())
                .fold(0.0, f64::max);
            if d > options.tolerance_rad || next.time_s - joints[last].time_s > options.max_gap_s {
                break;
            }
            deviation = deviation.max(d);
            last += 1;
        }
        let (start_s, end_s) = (joints[first].time_s, joints[last].time_s);
        if end_s - start_s >= options.min_dwell_s {
            let window_start_s = start_s + options.settle_s;
            let mut sum = vec![0.0; n_joints];
            let mut n = 0usize;
            // Deviations from the anchor are summed: equal samples average exactly.
            for s in &joints[first..=last] {
                if s.time_s >= window_start_s {
                    (0..n_joints).for_each(|j| sum[j] += s.q_rad[j] - anchor[j]);
                    n += 1;
                }
            }
            out.push(StandStill {
                start_s,
                end_s,
                window_start_s,
                q_rad: (0..n_joints)
                    .map(|j| anchor[j] + sum[j] / n as f64)
                    .collect(),
                max_deviation_rad: deviation,
                joint_samples: n,
            });
        }
        first = last + 1;
    }
    Ok(out)
}

/// The robust average of one channel over a window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RobustMean {
    /// Mean of the readings inside the gate, s.
    pub mean_s: f64,
    /// Readings averaged.
    pub used: usize,
    /// Readings outside the gate (outliers).
    pub rejected: usize,
    /// The window's median, s.
    pub median_s: f64,
    /// Half-width of the gate about the median, s.
    pub gate_s: f64,
}

/// The median of `values` (sorted in place); `None` when empty.
pub fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    })
}

/// The gated mean of `values` (module docs; reordered in place); `None` without readings.
/// Non-finite values are counted as rejected.
pub fn robust_mean(values: &mut [f64], options: &StandStillOptions) -> Option<RobustMean> {
    let finite = partition_finite(values);
    let (good, bad) = values.split_at_mut(finite);
    let med = median(good)?;
    let mut dev: Vec<f64> = good.iter().map(|v| (v - med).abs()).collect();
    let mad = median(&mut dev).unwrap_or(0.0);
    let gate = (options.gate_mad * 1.4826 * mad).max(options.gate_floor_s);
    let (mut sum, mut used) = (0.0, 0usize);
    for v in good.iter() {
        if (v - med).abs() <= gate {
            sum += v - med;
            used += 1;
        }
    }
    // The median is inside the gate, so at least one reading is used.
    Some(RobustMean {
        mean_s: med + sum / used as f64,
        used,
        rejected: good.len() - used + bad.len(),
        median_s: med,
        gate_s: gate,
    })
}

/// Where the readings outside a window's gate lie, for `values` in time order: `Some("start")`
/// or `Some("end")` when at least 2 % of the readings are outside and 70 % of those fall in
/// the first or the last fifth of the window (the sender moved at that end: a clock offset
/// between the readings and the joint log, or settling longer than the discarded time);
/// `None` otherwise (echoes fall anywhere).
pub fn outliers_at_an_end(values: &[f64], mean: &RobustMean) -> Option<&'static str> {
    let outside = |v: &f64| !v.is_finite() || (v - mean.median_s).abs() > mean.gate_s;
    let n = values.len();
    let total = values.iter().filter(|v| outside(v)).count();
    if n < 10 || total * 50 < n {
        return None;
    }
    let fifth = n / 5;
    let first = values[..fifth].iter().filter(|v| outside(v)).count();
    let last = values[n - fifth..].iter().filter(|v| outside(v)).count();
    if first * 10 >= total * 7 {
        Some("start")
    } else if last * 10 >= total * 7 {
        Some("end")
    } else {
        None
    }
}

/// Moves the finite values to the front; returns their count.
fn partition_finite(values: &mut [f64]) -> usize {
    let mut k = 0;
    for i in 0..values.len() {
        if values[i].is_finite() {
            values.swap(i, k);
            k += 1;
        }
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(segments: &[(f64, f64, [f64; 3])], rate_hz: f64) -> Vec<JointSample> {
        let mut out = Vec::new();
        for &(t0, t1, q) in segments {
            let n = ((t1 - t0) * rate_hz).round() as usize;
            for k in 0..=n {
                out.push(JointSample {
                    time_s: t0 + k as f64 / rate_hz,
                    q_rad: q.to_vec(),
                });
            }
        }
        out
    }

    #[test]
    fn stand_stills_are_found_between_moves() {
        // Hold A 0..10 s, move 10..15 s (a ramp), hold B 15..40 s, hold C briefly (3 s).
        let a = [0.1, -0.5, 1.0];
        let b = [0.3, -0.2, 1.4];
        let mut joints = log(&[(0.0, 10.0, a)], 50.0);
        for k in 1..250 {
            let f = k as f64 / 250.0;
            joints.push(JointSample {
                time_s: 10.0 + k as f64 / 50.0,
                q_rad: (0..3).map(|j| a[j] + f * (b[j] - a[j])).collect(),
            });
        }
        joints.extend(log(&[(15.0, 40.0, b)], 50.0));
        joints.extend(log(&[(40.5, 43.5, [0.0, 0.0, 0.5])], 50.0));
        let found = find_stand_stills(&joints, &StandStillOptions::default()).unwrap();
        assert_eq!(found.len(), 2, "{found:?}");
        assert_eq!((found[0].start_s, found[0].end_s), (0.0, 10.0));
        assert_eq!(found[0].window_start_s, 2.0);
        assert_eq!(found[0].q_rad, a);
        assert_eq!(found[0].joint_samples, 401);
        assert!((found[1].start_s - 15.0).abs() < 1e-9, "{:?}", found[1]);
        assert!((found[1].window_s() - 23.0).abs() < 1e-9);
        assert!(found[1].contains(20.0) && !found[1].contains(16.0));
    }

    #[test]
    fn a_gap_in_the_joint_log_ends_a_stand_still() {
        let q = [0.1, -0.5, 1.0];
        let joints = log(&[(0.0, 10.0, q), (13.0, 30.0, q)], 10.0);
        let found = find_stand_stills(&joints, &StandStillOptions::default()).unwrap();
        assert_eq!(found.len(), 2);
        assert_eq!(found[1].start_s, 13.0);
    }

    #[test]
    fn bad_logs_and_options_are_refused() {
        let mut joints = log(&[(0.0, 10.0, [0.0; 3])], 10.0);
        joints[5].time_s = 0.1;
        let e = find_stand_stills(&joints, &StandStillOptions::default()).unwrap_err();
        assert!(e.to_string().contains("joints[5]"), "{e}");
        joints[5].time_s = f64::NAN;
        assert!(find_stand_stills(&joints, &StandStillOptions::default()).is_err());
        let bad = StandStillOptions {
            min_dwell_s: 1.0,
            settle_s: 2.0,
            ..StandStillOptions::default()
        };
        let e = find_stand_stills(&[], &bad).unwrap_err();
        assert!(e.to_string().contains("min_dwell_s"), "{e}");
    }

    #[test]
    fn outliers_bunched_at_an_end_are_told_from_echoes() {
        let options = StandStillOptions::default();
        // 1000 readings, the last 100 while the sender still moves (10 us away).
        let mut v: Vec<f64> = (0..1000)
            .map(|k| 3e-3 + if k >= 900 { 10e-6 } else { 0.0 })
            .collect();
        let ordered = v.clone();
        let r = robust_mean(&mut v, &options).unwrap();
        assert_eq!(outliers_at_an_end(&ordered, &r), Some("end"));
        let flipped: Vec<f64> = ordered.iter().rev().copied().collect();
        assert_eq!(outliers_at_an_end(&flipped, &r), Some("start"));
        // The same number of echoes spread over the window: no end.
        let spread: Vec<f64> = (0..1000)
            .map(|k| 3e-3 + if k % 10 == 3 { 10e-6 } else { 0.0 })
            .collect();
        let mut w = spread.clone();
        let r = robust_mean(&mut w, &options).unwrap();
        assert_eq!(outliers_at_an_end(&spread, &r), None);
    }

    #[test]
    fn the_gate_drops_echoes_and_keeps_the_turbulence() {
        // 1000 readings: a slow +-0.3 us drift, 1 % echoes 50 us late, a NaN.
        let mut v: Vec<f64> = (0..1000)
            .map(|k| 3e-3 + 0.3e-6 * (k as f64 * 0.01).sin())
            .collect();
        let clean_mean = v.iter().sum::<f64>() / v.len() as f64;
        for k in (0..1000).step_by(100) {
            v[k] += 50e-6;
        }
        v[7] = f64::NAN;
        let r = robust_mean(&mut v, &StandStillOptions::default()).unwrap();
        assert_eq!((r.used, r.rejected), (989, 11));
        assert!(
            (r.mean_s - clean_mean).abs() < 2e-9,
            "{r:?} vs {clean_mean}"
        );
        assert!(robust_mean(&mut [], &StandStillOptions::default()).is_none());
        assert!(robust_mean(&mut [f64::NAN], &StandStillOptions::default()).is_none());
    }
}
