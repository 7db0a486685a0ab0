//! Helpers shared by the tracker's fault tests: the NEES of a tracked sample against the
//! truth, the flags that say the tracker distrusts a sample, and the samples that state a
//! covariance their error exceeds by five standard deviations without a flag.
//!
//! A sample is confidently wrong when it is tracked (not [`TrackStatus::Initializing`]), not
//! flagged ([`flagged`] for the tests of faults from the start and of overlapping faults;
//! [`distrusted`], any flag the tracker raises, in [`assert_consistent`]), and its NEES `e^T P^-1 e` with the stated error covariance `P`
//! ([`TrackOutput::error_covariance_m2`]) is 25 or more: a consistent 3-D estimate exceeds 25
//! in 1.5e-5 of its samples.
// Each test file uses a subset of these.
#![allow(dead_code)]

use nalgebra::Point3;
use ultrapose_estimation::{TrackOutput, TrackStatus};

/// The NEES bound: five standard deviations.
pub const NEES_BOUND: f64 = 25.0;

/// `e^T P^-1 e` of `o`'s position against `truth` with its stated error covariance (infinite
/// for a singular covariance).
pub fn nees(o: &TrackOutput, truth: &Point3<f64>) -> f64 {
    let e = o.position_m - truth;
    o.error_covariance_m2
        .try_inverse()
        .map_or(f64::INFINITY, |pi| (e.transpose() * pi * e)[(0, 0)])
}

/// The sample says it is not to be trusted: its readings disagree, nothing verifies it, it
/// started from inconsistent fixes, or fewer than three channels updated it.
pub fn flagged(o: &TrackOutput) -> bool {
    o.inconsistent_readings || o.unverified || o.inconsistent_start || o.degraded_observability
}

/// Any flag the tracker raises about a sample (`ultrapose track` prints each): [`flagged`],
/// the air distrusted ([`TrackOutput::atmosphere`]), or the readings disagreeing with the
/// motion model ([`TrackOutput::model_mismatch`]).
pub fn distrusted(o: &TrackOutput) -> bool {
    flagged(o) || o.atmosphere.flagged() || o.model_mismatch
}

/// Tracked samples (of period `ts`, s) whose NEES is 25 or more without a [`flagged`] flag:
/// (time s, error m, NEES), the first five.
pub fn overconfident(r: &[(TrackOutput, Point3<f64>)], ts: f64) -> Vec<(f64, f64, f64)> {
    let mut v = overconfident_by(r, ts, flagged);
    v.truncate(5);
    v
}

/// Every tracked sample (of period `ts`, s) whose NEES is 25 or more without `flag`: (time
/// s, error m, NEES).
pub fn overconfident_by(
    r: &[(TrackOutput, Point3<f64>)],
    ts: f64,
    flag: impl Fn(&TrackOutput) -> bool,
) -> Vec<(f64, f64, f64)> {
    r.iter()
        .enumerate()
        .filter(|(_, (o, y))| {
            o.status != TrackStatus::Initializing && !flag(o) && nees(o, y) >= NEES_BOUND
        })
        .map(|(k, (o, y))| (ts * k as f64, (o.position_m - y).norm(), nees(o, y)))
        .collect()
}

/// What the samples of a run were: tracked, [`distrusted`] and confidently wrong counts, the
/// worst NEES of an unflagged and of any tracked sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeesSummary {
    pub tracked: usize,
    pub flagged: usize,
    pub overconfident: usize,
    pub worst_unflagged: f64,
    pub worst: f64,
}

/// The [`NeesSummary`] of the tracked samples of `r`.
pub fn nees_summary(r: &[(TrackOutput, Point3<f64>)]) -> NeesSummary {
    let tracked: Vec<_> = r
        .iter()
        .filter(|(o, _)| o.status != TrackStatus::Initializing)
        .collect();
    NeesSummary {
        tracked: tracked.len(),
        flagged: tracked.iter().filter(|(o, _)| distrusted(o)).count(),
        overconfident: tracked
            .iter()
            .filter(|(o, y)| !distrusted(o) && nees(o, y) >= NEES_BOUND)
            .count(),
        worst_unflagged: tracked
            .iter()
            .filter(|(o, _)| !distrusted(o))
            .map(|(o, y)| nees(o, y))
            .fold(0.0, f64::max),
        worst: tracked.iter().map(|(o, y)| nees(o, y)).fold(0.0, f64::max),
    }
}

/// Asserts that no tracked sample of `r` (period `ts`, s) is confidently wrong (NEES 25 or
/// more, not [`distrusted`]); prints and returns its [`NeesSummary`] under `label`.
#[track_caller]
pub fn assert_consistent(label: &str, r: &[(TrackOutput, Point3<f64>)], ts: f64) -> NeesSummary {
    let s = nees_summary(r);
    println!("{label}: {s:?}");
    let mut over = overconfident_by(r, ts, distrusted);
    over.truncate(5);
    assert!(
        over.is_empty(),
        "{label}: confidently wrong (t s, error m, NEES): {over:?}"
    );
    s
}

/// As [`assert_consistent`], but the samples at `named` (time s, NEES bound) are the ones
/// (all of them, no other) whose NEES is 25 or more without a flag, each below its bound:
/// for a sample a test explains (a known defect, or a noise draw far in its tail).
#[track_caller]
pub fn assert_consistent_but(
    label: &str,
    r: &[(TrackOutput, Point3<f64>)],
    ts: f64,
    named: &[(f64, f64)],
) -> NeesSummary {
    let s = nees_summary(r);
    println!("{label}: {s:?}");
    let over = overconfident_by(r, ts, distrusted);
    let as_named = over.len() == named.len()
        && over
            .iter()
            .zip(named)
            .all(|(o, (t, bound))| (o.0 - t).abs() < 1e-9 && o.2 < *bound);
    assert!(
        as_named,
        "{label}: confidently wrong (t s, error m, NEES): {over:?}"
    );
    s
}
