//! Reading the signs of a misaligned or disturbed calibration run: which plan pose a
//! stand-still is, which stand-still's nominal position far fixes are at (a clock offset),
//! and what an implausible chi-square points to.

use ultrapose_sim::robot_calibration::AtmosphereHandling;
use ultrapose_sim::stand_still::StandStill;

/// A plan pose matches a stand-still when every joint is within this, rad (0.5 deg).
pub const PLAN_MATCH_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// `k (a, b)` per stand-still `k` of (stand-still, item) pairs in stand-still order.
pub(super) fn by_stand_still(items: &[(usize, String)]) -> Vec<String> {
    let mut out: Vec<(usize, Vec<&str>)> = Vec::new();
    for (k, item) in items {
        match out.last_mut() {
            Some((last, list)) if last == k => list.push(item),
            _ => out.push((*k, vec![item])),
        }
    }
    out.into_iter()
        .map(|(k, list)| format!("{k} ({})", list.join(", ")))
        .collect()
}

/// At most 8 items of `list`, then how many there are in all.
pub(super) fn short_list(list: &[String]) -> String {
    if list.len() <= 8 {
        list.join(", ")
    } else {
        format!("{}, ... ({} in all)", list[..8].join(", "), list.len())
    }
}

/// The atmosphere as a cause of an implausible chi-square, with its remedy, by mode.
pub(super) fn atmosphere_cause(atmosphere: AtmosphereHandling) -> &'static str {
    match atmosphere {
        AtmosphereHandling::Known => {
            "MICS.toml's atmosphere (a speed of sound that is off, a vertical gradient left \
             out: AtmosphereHandling::Known corrects nothing; give the room's reference sender \
             (Installation::references, from a REF.toml) and \
             AtmosphereHandling::ReferenceKriging, or calibrate the gradient by microphone \
             calibration with MicCalibrationOptions::estimate_gradient)"
        }
        AtmosphereHandling::ReferenceKriging | AtmosphereHandling::ReferenceInverseSpeed => {
            "an atmosphere that (7.6) does not describe (the reference sender corrects the \
             speed of sound and its vertical gradient per stand-still, not a horizontal \
             gradient, wind or a heat source near the robot: check the room, or place the \
             reference sender nearer the poses)"
        }
    }
}

/// Which other stand-stills' nominal positions the far fixes are at, as a clock offset:
/// `far` holds (stand-still, short text, the stand-still whose nominal position the fix is
/// at). Empty unless every such fix is the same number of stand-stills off.
pub fn offset_diagnosis(far: &[(usize, String, Option<usize>)], stills: &[StandStill]) -> String {
    let shifts: Vec<(usize, usize)> = far
        .iter()
        .filter_map(|(k, _, j)| j.map(|j| (*k, j)))
        .collect();
    let Some(&(k0, j0)) = shifts.first() else {
        return String::new();
    };
    let step = j0 as i64 - k0 as i64;
    if shifts.iter().all(|(k, j)| *j as i64 - *k as i64 == step) {
        let dt: Vec<f64> = shifts
            .iter()
            .map(|(k, j)| stills[*j].start_s - stills[*k].start_s)
            .collect();
        let mean = dt.iter().sum::<f64>() / dt.len() as f64;
        let (ahead, verb) = if mean > 0.0 {
            ("ahead of", "subtract it from")
        } else {
            ("behind", "add it to")
        };
        format!(
            "; each of these {} fixes is at the nominal position of the stand-still {} {} in \
             the joint log: the joint log's clock is likely {ahead} the readings' by about \
             {:.1} s ({verb} the joint log's times; less when windows held readings of \
             two poses), or the joint log is another run's",
            shifts.len(),
            step.abs(),
            if step > 0 { "later" } else { "earlier" },
            mean.abs()
        )
    } else {
        String::new()
    }
}

/// For each stand-still, the plan pose of `poses` (a plan's, e.g. `CalibrationPlan`'s or
/// `RobotPlan`'s) within [`PLAN_MATCH_RAD`] on every joint (the nearest), if any. A pose of
/// another joint count than the stand-still matches none.
pub fn match_plan<Q: AsRef<[f64]>>(poses: &[Q], stills: &[StandStill]) -> Vec<Option<usize>> {
    stills
        .iter()
        .map(|s| {
            poses
                .iter()
                .map(AsRef::as_ref)
                .enumerate()
                .filter(|(_, q)| q.len() == s.q_rad.len())
                .map(|(p, q)| {
                    (
                        p,
                        q.iter()
                            .zip(&s.q_rad)
                            .map(|(a, b)| (a - b).abs())
                            .fold(0.0, f64::max),
                    )
                })
                .filter(|(_, d)| *d <= PLAN_MATCH_RAD)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(p, _)| p)
        })
        .collect()
}

/// The stand-stills that match no pose and the poses of a plan of `poses` that no
/// stand-still matches (`matched` from [`match_plan`]).
pub fn plan_mismatches(poses: usize, matched: &[Option<usize>]) -> (Vec<usize>, Vec<usize>) {
    let unmatched = matched
        .iter()
        .enumerate()
        .filter(|(_, m)| m.is_none())
        .map(|(k, _)| k)
        .collect();
    let missing = (0..poses)
        .filter(|p| !matched.contains(&Some(*p)))
        .collect();
    (unmatched, missing)
}
